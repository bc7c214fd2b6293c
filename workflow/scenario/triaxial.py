"""A virtual triaxial test (a cubical cell of six planes) on the particles, contact laws and
parameters of a run: the shear strength of the model soil at a confining stress.

The cell (SI, ``z`` up): the bed of the run's particles settled under gravity in a bin of the
cell's footprint (:func:`.bed.settled_bed`, cached), its floor ``z = 0``, its four side planes
and a top plane just above the highest sphere; every plane is frictionless (the stiffness of
the soil, friction angle 0), so that the stresses on them are principal stresses. Gravity is
off in the cell, as in a laboratory specimen, whose own weight is negligible against the
confining stress (in a cell of the model's size it would not be: ``rho g h`` is about 6 kPa).

Sequence: isotropic consolidation, the side planes and the top servo-controlled
(:class:`WallServo`) to the confining stress ``sigma_3`` until the specimen is at rest (the
settling criteria of the run); the cohesive model's bonds set on the contacts of the
consolidated specimen (Yade's setCohesionNow, as a run sets them on the settled bed); axial
compression, the top moving down at a constant speed (``strain_rate`` times the consolidated
height) to ``axial_strain`` while the side planes hold ``sigma_3``. Recorded: the axial stress
``sigma_1`` on the top, the mean ``sigma_3`` of the sides, the deviator ``q = sigma_1 -
sigma_3``, the axial and volumetric strains.

Peak strength: the largest deviator of the series smoothed over :data:`PEAK_WINDOW` samples
(with the stresses of that window); residual strength: the mean over the strains from
``residual_from`` on, with the standard error of :data:`RESIDUAL_BATCHES` batch means (at
large strain a granular specimen reaches its critical state).

Why not a direct shear box: a box of 10-15 particle diameters (the cost of a smoke-sized
test) is about one shear band thick, so no band forms at the plane between its halves; the
whole specimen shears, the walls compress it horizontally, and the stress ratio on the
horizontal plane keeps growing past ``tan(phi)`` with the displacement (as a prototype box
of this engine's facets showed). The cell's
stresses are the principal stresses of a nearly uniform state, whatever the specimen's size.
"""
import time
from dataclasses import dataclass, field

import numpy as np

from soilbin.engine import Material, Simulation
from soilbin.engine.materials import YOUNG
from soilbin.engine.state import ACTIVE, Walls

from .bed import surface_height
from .tool_pass import soil_model_material

CONTROL_STEPS = 10  # steps between two servo updates (and readings of the wall forces)
SERVO_GAIN = 0.3  # share of a wall's force error corrected per update, on its contact stiffness
SERVO_INTEGRAL = 0.03  # share of it added to the wall's steady motion per update
WALL_SPEED_LIMIT = 0.1  # m/s: fastest motion of a servo-controlled wall
# wall motion since the last rebuild that forces the next one, as a share of the smallest
# skin: half a skin less a margin for the walls moved during the steps before an update
REBUILD_SHARE = 0.4
STRESS_TOLERANCE = 0.02  # consolidated: every wall stress within 2 % of its target
PEAK_WINDOW = 5  # samples of the moving mean whose largest value is the peak strength
RESIDUAL_BATCHES = 5  # batch means of the residual window (its standard error)
FLOOR, X_LOW, X_HIGH, Y_LOW, Y_HIGH, TOP = range(6)  # wall rows: the bed's box, then the top
SIDES = (X_LOW, X_HIGH, Y_LOW, Y_HIGH)


def frictionless(material: Material) -> Material:
    """The cell's material: the stiffness of ``material``, friction angle 0."""
    return Material(young=material.young, poisson=material.poisson, friction_angle=0.0,
                    density=material.density)


def cell_size(walls):
    """Inner extent (3,) [m] of the cell along x, y, z."""
    p = walls.point
    return np.array([p[X_HIGH, 0] - p[X_LOW, 0], p[Y_HIGH, 1] - p[Y_LOW, 1],
                     p[TOP, 2] - p[FLOOR, 2]])


def wall_stresses(scene):
    """Normal stress [Pa] (6,) on each wall of the cell (compression positive), with the
    summed normal stiffness [N/m] (6,) of each wall's contacts (the wall side as a sphere of
    radius 2R, as Yade's facets)."""
    walls, lst, sp = scene.walls, scene.wall_contacts, scene.spheres
    n = int(lst.n[0])
    active = (lst.flags[:n] & ACTIVE) != 0
    a, b = lst.a[:n][active], lst.b[:n][active]
    on_sphere = lst.out[:n][active, :3]
    pressing = np.einsum("ij,ij->i", on_sphere, walls.normal[b])
    force = np.bincount(b, weights=pressing, minlength=len(walls.material))
    k_soil = scene.materials[sp.material[a], YOUNG] * sp.radius[a]
    k_wall = scene.materials[walls.material[b], YOUNG] * 2.0 * sp.radius[a]
    stiffness = np.bincount(b, weights=2.0 * k_soil * k_wall / (k_soil + k_wall),
                            minlength=len(walls.material))
    size = cell_size(walls)
    area = np.array([size[0] * size[1], size[1] * size[2], size[1] * size[2],
                     size[0] * size[2], size[0] * size[2], size[0] * size[1]])
    return force / area, stiffness


class WallServo:
    """Holds the stress on the walls ``rows`` at ``stress`` [Pa]: after every
    :data:`CONTROL_STEPS` steps each wall moves along its normal, proportionally and
    integrally to its force error over its contact stiffness (:data:`SERVO_GAIN`,
    :data:`SERVO_INTEGRAL`: the integral part carries the steady motion of a wall that a
    dilating specimen pushes, without the lag of a proportional servo), at most
    :data:`WALL_SPEED_LIMIT` (inwards at that speed while nothing touches it). Forces a
    neighbour rebuild whenever a wall has moved :data:`REBUILD_SHARE` of the smallest Verlet
    skin since the last rebuild, so that no contact with a wall is missed (a sphere moves at
    most half its skin between rebuilds; walls that the caller moves between two updates
    count too)."""

    def __init__(self, sim, rows, stress):
        self.sim, self.rows, self.stress = sim, list(rows), float(stress)
        self.reference = sim.scene.walls.point.copy()
        self.rebuilds = sim.rebuilds
        self.integral = np.zeros(len(sim.scene.walls.material))  # m per update

    def update(self):
        """Read the wall stresses (returned, (6,) [Pa]) and move the controlled walls."""
        walls = self.sim.scene.walls
        if self.sim.rebuilds != self.rebuilds:  # the lists were built with the walls here
            self.reference, self.rebuilds = walls.point.copy(), self.sim.rebuilds
        stress, stiffness = wall_stresses(self.sim.scene)
        size = cell_size(walls)
        limit = WALL_SPEED_LIMIT * CONTROL_STEPS * self.sim.dt
        for w in self.rows:
            area = size[0] * size[1] if w == TOP else size[2] * size[1 if w < Y_LOW else 0]
            if stiffness[w] == 0.0:
                self.integral[w], step = 0.0, -limit
            else:
                error = (stress[w] - self.stress) * area / stiffness[w]
                self.integral[w] = np.clip(self.integral[w] + SERVO_INTEGRAL * error,
                                           -limit, limit)
                step = float(np.clip(SERVO_GAIN * error + self.integral[w], -limit, limit))
            walls.point[w] -= step * walls.normal[w]  # pressed too hard: outwards
        if np.abs(walls.point - self.reference).max() > REBUILD_SHARE * self.sim.skin:
            self.sim.request_rebuild()
        return stress


@dataclass
class TriaxialResult:
    """One specimen's test (SI). Series have one value per sample of the axial compression,
    each the mean of the sample's readings."""

    axial_strain: np.ndarray  # (n,) [-] shortening over the consolidated height
    volumetric_strain: np.ndarray  # (n,) [-] decrease of the cell's volume over its start
    axial_stress: np.ndarray  # (n,) [Pa] on the top, sigma_1
    floor_stress: np.ndarray  # (n,) [Pa] on the floor (sigma_1 again: a check of balance)
    lateral_stress: np.ndarray  # (n,) [Pa] mean over the four sides, sigma_3
    bonds_broken: np.ndarray  # (n,)
    scalars: dict = field(default_factory=dict)

    @property
    def deviator(self):
        return self.axial_stress - self.lateral_stress


def prepare_cell(scene, base, model):
    """Turn the settled bed ``scene`` into the specimen in its cell: the soil model's material
    and the frictionless cell, the top plane above the highest sphere by half its radius."""
    soil = soil_model_material(base, model)
    scene.set_materials([soil, frictionless(soil)])
    top = float((scene.spheres.pos[:, 2] + 1.5 * scene.spheres.radius).max())
    w = scene.walls
    scene.walls = Walls(point=np.vstack([w.point, (0.0, 0.0, top)]),
                        normal=np.vstack([w.normal, (0.0, 0.0, -1.0)]),
                        material=np.full(len(w.material) + 1, 1))
    return scene


def consolidate(sim, servo, settling):
    """Run until the specimen is at rest under its confining stress: the unbalanced force
    below the settling target and every controlled wall's stress within
    :data:`STRESS_TOLERANCE` of its target at every update of a check interval; or the
    settling step cap. Returns ``(steps, unbalanced, converged)``."""
    steps, unbalanced = 0, float("nan")
    updates = max(1, settling.check_every // CONTROL_STEPS)
    while steps < settling.max_steps:
        worst = 0.0
        for _ in range(updates):
            sim.run(CONTROL_STEPS)
            stress = servo.update()
            worst = max(worst, float(np.abs(stress[servo.rows] / servo.stress - 1.0).max()))
        steps += updates * CONTROL_STEPS
        unbalanced = sim.unbalanced_force()
        if unbalanced < settling.unbalanced_force and worst < STRESS_TOLERANCE:
            return steps, unbalanced, True
    return steps, unbalanced, False


def peak_and_residual(strain, deviator, axial, lateral, residual_from):
    """Peak and residual strength of a series (SI): the peak is the largest moving mean of
    ``deviator`` over :data:`PEAK_WINDOW` samples, with the mean ``axial`` and ``lateral``
    stresses and strain of that window (``peak_at_end`` 1 when that window ends the series:
    the strength may still have been rising); the residual is the mean over ``strain >=
    residual_from``, with the standard error of :data:`RESIDUAL_BATCHES` batch means."""
    w = min(PEAK_WINDOW, len(deviator))
    smooth = np.convolve(deviator, np.ones(w) / w, mode="valid")
    i = int(np.argmax(smooth))
    window = slice(i, i + w)
    late = strain >= residual_from
    means = np.array([b.mean() for b in np.array_split(deviator[late], RESIDUAL_BATCHES)])
    return dict(peak_deviator=float(smooth[i]), peak_axial_stress=float(axial[window].mean()),
                peak_lateral_stress=float(lateral[window].mean()),
                peak_strain=float(strain[window].mean()), peak_at_end=int(i == len(smooth) - 1),
                residual_deviator=float(deviator[late].mean()),
                residual_deviator_se=float(means.std(ddof=1) / np.sqrt(len(means))),
                residual_axial_stress=float(axial[late].mean()),
                residual_lateral_stress=float(lateral[late].mean()),
                residual_samples=int(late.sum()))


def compress(sim, servo, strain_rate, axial_strain, sample_strain, progress=None):
    """Axial compression of a consolidated specimen: the top down at ``strain_rate`` [1/s]
    times the start height, to ``axial_strain`` (within half a sample), ``servo`` holding the
    sides; a sample every ``sample_strain`` (to a whole number of servo updates). Returns the
    series of a :class:`TriaxialResult` as a dict."""
    walls = sim.scene.walls
    height, volume = cell_size(walls)[2], float(np.prod(cell_size(walls)))
    speed = strain_rate * height
    per_sample = max(1, int(round(sample_strain / (strain_rate * sim.dt * CONTROL_STEPS))))
    n_samples = max(1, int(round(axial_strain
                                 / (strain_rate * sim.dt * CONTROL_STEPS * per_sample))))
    names = ("axial_strain", "volumetric_strain", "axial_stress", "floor_stress",
             "lateral_stress", "bonds_broken")
    out = {k: np.empty(n_samples) for k in names}
    for i in range(n_samples):
        acc = np.zeros(3)
        for _ in range(per_sample):
            sim.run(CONTROL_STEPS)
            walls.point[TOP, 2] -= speed * CONTROL_STEPS * sim.dt
            stress = servo.update()
            acc += (stress[TOP], stress[FLOOR], stress[list(SIDES)].mean())
        size = cell_size(walls)
        out["axial_strain"][i] = 1.0 - size[2] / height
        out["volumetric_strain"][i] = 1.0 - float(np.prod(size)) / volume
        out["axial_stress"][i], out["floor_stress"][i], out["lateral_stress"][i] = \
            acc / per_sample
        out["bonds_broken"][i] = sim.bonds_broken
        if progress is not None:
            progress((i + 1) / n_samples)
    return out


def run_triaxial(scene, base, model, confining_stress, strain_rate, axial_strain,
                 sample_strain, residual_from, damping, progress=None):
    """One triaxial test of the settled bed ``scene`` at ``confining_stress`` [Pa] (see the
    module docstring): axial compression at ``strain_rate`` [1/s] to ``axial_strain`` [-],
    a sample every ``sample_strain`` [-], the residual strength from ``residual_from`` [-]
    of axial strain on; local damping ``damping``. Returns a :class:`TriaxialResult`;
    ``progress(fraction)`` is called after every sample of the compression."""
    t0 = time.perf_counter()
    surface = surface_height(scene, base)
    scene = prepare_cell(scene, base, model)
    sim = Simulation(scene, timestep_factor=base.timestep_factor, gravity=(0.0, 0.0, 0.0),
                     damping=damping, always_use_moment_law=base.contact.rolling_on_frictional)
    servo = WallServo(sim, (*SIDES, TOP), confining_stress)
    steps, unbalanced, converged = consolidate(sim, servo, base.settling)
    size = cell_size(sim.scene.walls)
    solid = float(sim.scene.bodies.mass.sum() / base.particles.density)
    bonds = sim.set_cohesion_now() if model.law == "cohfrict" else 0
    servo.rows = list(SIDES)
    first = sim.iteration
    out = compress(sim, servo, strain_rate, axial_strain, sample_strain, progress)
    strength = peak_and_residual(out["axial_strain"], out["axial_stress"] - out["lateral_stress"],
                                 out["axial_stress"], out["lateral_stress"], residual_from)
    d_mean = 2.0 * float(np.cbrt(3.0 * solid / (4.0 * np.pi * sim.scene.n_bodies)))
    scalars = dict(
        confining_stress=float(confining_stress), strain_rate=float(strain_rate),
        surface_height=surface, n_clumps=sim.scene.n_bodies, n_spheres=sim.scene.n_spheres,
        consolidation_steps=steps, consolidation_unbalanced=float(unbalanced),
        consolidation_converged=bool(converged), cell_length=float(size[0]),
        cell_width=float(size[1]), cell_height=float(size[2]),
        porosity=1.0 - solid / float(np.prod(size)),
        bulk_density=base.particles.density * solid / float(np.prod(size)),
        # strain rate x mean diameter x sqrt(rho / sigma_3): quasi-static well below 1e-2
        inertial_number=float(strain_rate * d_mean
                              * np.sqrt(base.particles.density / confining_stress)),
        bonds_created=bonds, bonds_broken=sim.bonds_broken, dt=sim.dt,
        compression_steps=sim.iteration - first, wall_time=time.perf_counter() - t0,
        **strength)
    return TriaxialResult(**out, scalars=scalars)

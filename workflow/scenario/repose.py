"""The angle of repose of the model soil: a heap from a lifted cylinder, on the particles,
contact laws and parameters of a run.

Sequence (SI, ``z`` up): the bed of the run's particles settled under gravity in a bin of
``2 R x 2 R`` (:func:`.bed.settled_bed`, cached); a cylinder of radius ``R`` (a prism of
:data:`CYLINDER_SIDES` faces, frictionless) around the bin's axis, the clumps outside it and
those it cuts removed, the bin's side planes removed (the floor, of the bin's wall material,
stays and is infinite); the column at rest in the cylinder (the settling criteria of the
run); the cohesive model's bonds set on its contacts (Yade's setCohesionNow); the cylinder
lifted at a constant speed until its lower edge clears the highest sphere, then the heap at
rest (the settling criteria again).

Slope: :func:`heap_slope` on the heap's surface, the highest sphere top in square columns of
side ``2 r_max``.
"""
import math
import time
from dataclasses import dataclass

import numpy as np

from soilbin.engine import Simulation
from soilbin.engine.mesh import distances_to_mesh, make_mesh
from soilbin.engine.scene import remove_bodies
from soilbin.engine.state import Walls

from .bed import GRAVITY, wall_material
from .tool_pass import soil_model_material
from .triaxial import frictionless

CYLINDER_SIDES = 24
FLANK = (0.25, 0.75)  # the part of the heap's height whose surface gives the slope
MIN_CELLS = 3  # surface columns a sector needs for its own slope


def cylinder_mesh(radius, height, sides=CYLINDER_SIDES):
    """Vertices (2 sides, 3) [m] and triangles (2 sides, 3) of an open prism around the z
    axis from ``z = 0`` to ``height``, its faces ``radius`` from the axis."""
    corner = radius / math.cos(math.pi / sides)
    angle = 2.0 * math.pi * np.arange(sides) / sides
    ring = np.column_stack([corner * np.cos(angle), corner * np.sin(angle), np.zeros(sides)])
    vertices = np.vstack([ring, ring + (0.0, 0.0, height)])
    k = np.arange(sides)
    j = (k + 1) % sides
    triangles = np.vstack([np.column_stack([k, j, j + sides]),
                           np.column_stack([k, j + sides, k + sides])])
    return vertices, triangles


def surface_columns(x, y, top, cell):
    """Highest ``top`` [m] in each square column of side ``cell`` [m] that holds a point of
    ``(x, y)`` (n,) [m], with the column centres: ``(cx, cy, height)`` (m,)."""
    ix = np.floor(np.asarray(x) / cell).astype(np.int64)
    iy = np.floor(np.asarray(y) / cell).astype(np.int64)
    keys, inverse = np.unique(np.column_stack([ix, iy]), axis=0, return_inverse=True)
    height = np.full(len(keys), -np.inf)
    np.maximum.at(height, inverse.reshape(-1), np.asarray(top, float))
    return (keys[:, 0] + 0.5) * cell, (keys[:, 1] + 0.5) * cell, height


def heap_slope(x, y, top, centre, cell, sectors, flank=FLANK):
    """The slope angle of a heap on the floor ``z = 0`` from its surface points ``(x, y)``
    (n,) [m] with heights ``top`` (n,) [m] (sphere tops), around the axis ``centre`` (2,):
    the surface columns (:func:`surface_columns`) of the flank, fitted ``z = a - r
    tan(alpha)`` against the distance ``r`` from the axis in each of ``sectors`` equal
    azimuthal sectors. The flank is the band of distances where the fitted line runs through
    the ``flank`` shares of the heap's height (its highest column): selected on the distance,
    not on the height, which would bias the slope towards zero (a first line through the
    columns of those heights, then twice again through the band it gives).

    Returns ``dict(angle_deg, angle_se_deg, pooled_deg, pooled_se_deg, pooled_intercept,
    height, columns, sector_deg)``: the mean over the sectors with its standard error (the
    sectors' scatter: it holds the heap's irregularity, which one regression's error would
    not), and one fit over all the flank's columns with its regression error."""
    cx, cy, z = surface_columns(np.asarray(x) - centre[0], np.asarray(y) - centre[1], top, cell)
    height = float(z.max())
    r = np.hypot(cx, cy)
    keep = (z >= flank[0] * height) & (z <= flank[1] * height)
    for _ in range(3):
        if keep.sum() < MIN_CELLS:
            break
        slope, intercept = np.polyfit(r[keep], z[keep], 1)
        band = (intercept - np.array(flank)[::-1] * height) / -slope if slope < 0 else (0, 0)
        keep = (r >= band[0]) & (r <= band[1])
    sector = (np.floor((np.arctan2(cy, cx) + math.pi) / (2 * math.pi) * sectors)
              .astype(int) % sectors)
    angles = []
    for k in range(sectors):
        mine = keep & (sector == k)
        if mine.sum() >= MIN_CELLS and np.ptp(r[mine]) > 0:
            angles.append(math.degrees(math.atan(-np.polyfit(r[mine], z[mine], 1)[0])))
    if len(angles) < 2:
        raise ValueError(f"the heap's flank has too few surface columns: {len(angles)} of "
                         f"{sectors} sectors hold {MIN_CELLS} or more")
    (slope, intercept), cov = np.polyfit(r[keep], z[keep], 1, cov=True)
    angles = np.array(angles)
    return dict(angle_deg=float(angles.mean()),
                angle_se_deg=float(angles.std(ddof=1) / math.sqrt(len(angles))),
                pooled_deg=math.degrees(math.atan(-slope)),
                pooled_se_deg=math.degrees(math.sqrt(cov[0, 0]) / (1.0 + slope**2)),
                pooled_intercept=float(intercept), height=height, columns=int(keep.sum()),
                sector_deg=angles)


@dataclass
class ReposeResult:
    """One heap (SI): its surface columns (distance from the axis, height) and the slope."""

    radius: np.ndarray  # (m,) [m] distance of each surface column from the axis
    height: np.ndarray  # (m,) [m]
    sector_deg: np.ndarray  # (k,) slope angle of each sector [deg]
    scalars: dict


def prepare_column(scene, base, model, radius):
    """The settled bed ``scene`` (in a ``2 radius`` square bin) as a column in the cylinder:
    materials (soil model, the bin's floor, the frictionless cylinder), the side planes
    removed, the clumps outside the cylinder or cut by it removed. Returns ``(scene,
    removed)``."""
    soil = soil_model_material(base, model)
    scene.set_materials([soil, wall_material(base.walls, base.particles.density),
                         frictionless(soil)])
    top = float((scene.spheres.pos[:, 2] + scene.spheres.radius).max())
    vertices, triangles = cylinder_mesh(radius, top + 2.0 * float(scene.spheres.radius.max()))
    scene.mesh = make_mesh(vertices, triangles, material=2, origin=(radius, radius, 0.0))
    w = scene.walls
    scene.walls = Walls(point=w.point[:1].copy(), normal=w.normal[:1].copy(),
                        material=w.material[:1].copy())
    scene.wall_contacts.n[0] = 0  # the wall rows changed: the list is built again
    outside = np.hypot(scene.bodies.pos[:, 0] - radius, scene.bodies.pos[:, 1] - radius) > radius
    cut = distances_to_mesh(scene.mesh, scene.spheres.pos) < scene.spheres.radius
    remove = outside.copy()
    remove[scene.spheres.body[cut]] = True
    return remove_bodies(scene, remove), int(remove.sum())


def _rest(sim, settling):
    """Run until the unbalanced force is below the settling target (or its step cap)."""
    return sim.settle(settling.unbalanced_force, settling.check_every, settling.max_steps)


def run_repose(scene, base, model, radius, lift_speed, sectors, damping, progress=None):
    """One heap from the settled bed ``scene`` (see the module docstring): the cylinder of
    ``radius`` [m] lifted at ``lift_speed`` [m/s], the slope fitted in ``sectors`` sectors,
    local damping ``damping``. Returns a :class:`ReposeResult`; ``progress(fraction)`` is
    called while the cylinder rises."""
    t0 = time.perf_counter()
    scene, removed = prepare_column(scene, base, model, radius)
    sim = Simulation(scene, timestep_factor=base.timestep_factor, gravity=GRAVITY,
                     damping=damping, always_use_moment_law=base.contact.rolling_on_frictional)
    column_steps, _, column_rest = _rest(sim, base.settling)
    column_top = float((sim.scene.spheres.pos[:, 2] + sim.scene.spheres.radius).max())
    bonds = sim.set_cohesion_now() if model.law == "cohfrict" else 0
    mesh = sim.scene.mesh
    mesh.velocity[:] = (0.0, 0.0, lift_speed)
    r_max = float(sim.scene.spheres.radius.max())
    chunk = max(1, int(round(0.01 / (lift_speed * sim.dt))))  # 1 cm of lift
    lift_steps = 0
    while True:
        sim.run(chunk)
        lift_steps += chunk
        sp = sim.scene.spheres
        highest = float((sp.pos[:, 2] + sp.radius).max())
        if progress is not None:
            progress(min(1.0, sim.scene.mesh.origin[2] / column_top))
        if sim.scene.mesh.origin[2] > highest + r_max:
            break
    sim.scene.mesh.velocity[:] = 0.0
    heap_steps, unbalanced, heap_rest = _rest(sim, base.settling)
    sp = sim.scene.spheres
    top = sp.pos[:, 2] + sp.radius
    cell = 2.0 * r_max
    slope = heap_slope(sp.pos[:, 0], sp.pos[:, 1], top, (radius, radius), cell, sectors)
    cx, cy, z = surface_columns(sp.pos[:, 0] - radius, sp.pos[:, 1] - radius, top, cell)
    sector_deg = slope.pop("sector_deg")
    scalars = dict(
        cylinder_radius=float(radius), lift_speed=float(lift_speed), removed_clumps=removed,
        n_clumps=sim.scene.n_bodies, n_spheres=sim.scene.n_spheres, column_height=column_top,
        column_steps=column_steps, column_converged=bool(column_rest), lift_steps=lift_steps,
        heap_steps=heap_steps, heap_unbalanced=float(unbalanced),
        heap_converged=bool(heap_rest),
        # where the fitted line meets the floor
        heap_radius=slope["pooled_intercept"] / math.tan(math.radians(slope["pooled_deg"])),
        bonds_created=bonds, bonds_broken=sim.bonds_broken, dt=sim.dt,
        wall_time=time.perf_counter() - t0, **{f"slope_{k}": v for k, v in slope.items()})
    return ReposeResult(radius=np.hypot(cx, cy), height=z, sector_deg=sector_deg,
                        scalars=scalars)

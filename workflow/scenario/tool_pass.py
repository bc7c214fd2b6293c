"""One virtual soil-bin run: place the tool in the settled bed, drag it, record.

Sequence (DESIGN sec. 4, the study's Yade procedure):
1. surface height of the settled bed (:func:`.bed.surface_height`);
2. the tool's lowest point at ``depth`` below it, its rear end ``front_clearance`` from the
   start wall, centred across the bin; clumps that overlap the tool are removed (their number
   and mass are recorded);
3. the soil model: for the cohesive model the soil becomes a CohFrictMat and every existing
   sphere-sphere contact is bonded (Yade's setCohesionNow); rolling resistance (etaRoll) on
   both models, on unbonded contacts too (``rolling_on_frictional``); the tool and the walls
   with their own friction angles and, when set, their adhesion to the soil (bonds on every
   soil contact with them as it forms, and on the soil's wall contacts there already);
4. local damping 0; the tool moves at constant speed along +x until its nose is
   ``front_clearance`` from the far wall;
5. recorders: mean tool force over every sampling interval against time and travel (draught
   = -Fx, the force resisting the motion), the steady window between ``run_in`` and
   ``travel - end_margin`` and its stationarity (:mod:`.steady_window`), surface profiles
   across the bin before and after at fixed sections, vertical displacement of the clumps in
   the tool's path, bonds, energy terms, contact overlaps (:mod:`.contact_overlaps`).
"""
import time
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from soilbin.engine import Material, Simulation
from soilbin.engine.mesh import distances_to_mesh, make_mesh
from soilbin.engine.scene import remove_bodies

from .bed import GRAVITY, surface_height, wall_material
from .contact_overlaps import KINDS, OverlapHistogram, sample_p95
from .frames import FrameRecorder, coordination_numbers
from .pass_energy import ENERGY_SERIES, STATE_TERMS, energy_scalars
from .steady_window import in_window, stationarity
from .stl import read_stl
from .sweep import SweepGeometry, sweep_mesh


class RunDiverged(RuntimeError):
    """The pass went unphysical: a non-finite force or energy, particles that left the bin, or
    a kinetic energy the tool's work cannot explain."""


ENERGY_BLOWUP = 10.0  # soil kinetic energy above this multiple of (tool work + 1 J): diverged


def check_health(scene, base, force, kinetic_energy, tool_work):
    """Raise :class:`RunDiverged` if the state after a sample is unphysical (SI)."""
    if not (np.all(np.isfinite(force)) and np.isfinite(kinetic_energy)):
        raise RunDiverged(f"diverged: non-finite tool force {force} or kinetic energy "
                          f"{kinetic_energy} J")
    pos, margin = scene.bodies.pos, 4.0 * base.particles.scaled()[2]
    box = np.array([base.bin.length, base.bin.width, 2.0 * base.bin.height])
    escaped = int(np.count_nonzero(np.any((pos < -margin) | (pos > box + margin), axis=1)))
    if escaped:
        raise RunDiverged(f"diverged: {escaped} particles escaped the bin")
    if kinetic_energy > ENERGY_BLOWUP * (abs(tool_work) + 1.0):
        raise RunDiverged(f"diverged: soil kinetic energy {kinetic_energy:.3g} J exceeds "
                          f"{ENERGY_BLOWUP:g} x (tool work {tool_work:.3g} J + 1 J)")


def tool_geometry(tool, config_dir="."):
    """Vertices (nv, 3) and triangles (nt, 3) of a tool config in the tool frame (SI)."""
    if tool.type == "sweep":
        g = SweepGeometry(width=tool.width, wing_angle=np.radians(tool.wing_angle_deg),
                          rake_angle=np.radians(tool.rake_angle_deg), chord=tool.chord,
                          shank_thickness=tool.shank_thickness, shank_length=tool.shank_length)
        return sweep_mesh(g)
    return read_stl(Path(config_dir) / tool.file, units=tool.units, scale=tool.scale,
                    rotate_deg=tool.rotate_deg)


def tool_width(vertices):
    return float(vertices[:, 1].max() - vertices[:, 1].min())


def surface_material(m, density):
    """The pass material of the walls or the tool (a ``WallMaterial`` config): the bed's, with
    the adhesion keys (0 and fragile when unset) [SI]."""
    return replace(wall_material(m, density), adhesion_normal=m.adhesion_normal or 0.0,
                   adhesion_shear=m.adhesion_shear or 0.0,
                   fragile=m.adhesion_fragile is not False)


def has_adhesion(base):
    """Whether the walls or the tool of ``base`` adhere to the soil."""
    return any(m.adhesion_normal or m.adhesion_shear for m in (base.walls, base.tool_material))


def soil_model_material(base, model):
    """The soil material of a run's soil model (SI)."""
    c = base.contact
    common = dict(young=c.young, poisson=c.poisson, friction_angle=np.radians(c.friction_angle_deg),
                  density=base.particles.density, viscous_damping=c.viscous_damping or 0.0)
    if model.law == "cohfrict" or c.rolling_on_frictional:
        return Material(**common, kind="cohfrict", is_cohesive=model.law == "cohfrict",
                        normal_cohesion=model.cohesion_scale * model.normal_cohesion,
                        shear_cohesion=model.cohesion_scale * model.shear_cohesion,
                        cohesion_size_exponent=model.cohesion_size_exponent or 0.0,
                        cohesion_reference_radius=model.cohesion_reference_radius or 0.0,
                        eta_roll=c.eta_roll, eta_twist=c.eta_twist, moment_law=True)
    return Material(**common)


@dataclass
class PassResult:
    """What a run recorded (SI). Series have one value per sampling interval."""

    time: np.ndarray
    travel: np.ndarray
    force: np.ndarray  # (n, 3) mean force on the tool [N]
    torque: np.ndarray  # (n, 3) mean torque on the tool about its origin [N m]
    energy: dict  # ENERGY_SERIES name -> (n,) [J], cumulative from the start of the pass
    overlap_p95: dict  # KINDS -> (n,) 95th percentile of the relative overlaps at the sample
    bonds_broken: np.ndarray
    steady: np.ndarray  # (n,) bool
    profile_y: np.ndarray
    sections_x: np.ndarray
    profile_before: np.ndarray  # (n_sections, n_y)
    profile_after: np.ndarray
    # per clump after the pass: x, y, z, dz, radius (of the equal-volume sphere) [m], coordination
    particles: dict = field(default_factory=dict)
    scalars: dict = field(default_factory=dict)
    tool_vertices: np.ndarray = None  # (nv, 3) the tool mesh in its own frame [m]
    tool_triangles: np.ndarray = None  # (nt, 3) vertex indices
    tool_origin_start: np.ndarray = None  # (3,) the tool frame's origin at the start [m]
    tool_origin_end: np.ndarray = None  # (3,) and at the end of the pass [m]
    frames: dict = None  # run-file variables of the frames (:mod:`.frames`), if recorded

    @property
    def draught(self):
        return -self.force[:, 0]


def _profiles(scene, xs, y_edges, half_width):
    """Surface height [m] (highest sphere top) in y bins at sections x = xs (NaN if empty)."""
    pos, rad = scene.spheres.pos, scene.spheres.radius
    out = np.full((len(xs), len(y_edges) - 1), np.nan)
    for i, x in enumerate(xs):
        sel = np.abs(pos[:, 0] - x) < half_width
        j = np.digitize(pos[sel, 1], y_edges) - 1
        ok = (j >= 0) & (j < len(y_edges) - 1)
        tops = np.full(len(y_edges) - 1, -np.inf)
        np.maximum.at(tops, j[ok], (pos[sel, 2] + rad[sel])[ok])
        out[i] = np.where(np.isfinite(tops), tops, np.nan)
    return out


def pass_travel(vertices, base):
    """The tool's travel [m]: from its rear end ``front_clearance`` after the start wall to its
    nose ``front_clearance`` before the far wall (``vertices`` (nv, 3) in the tool frame)."""
    rec = base.recording
    start = rec.front_clearance - vertices[:, 0].min()
    return float((base.bin.length - rec.front_clearance) - (start + vertices[:, 0].max()))


def prepare_pass(scene, base, model, vertices, triangles, speed):
    """Place the tool, remove overlapping clumps, apply the soil model.

    Returns ``(scene, placement)`` where ``placement`` holds the surface height, the tool
    origin, the travel [m] and the removed clumps (count, mass [kg]).
    """
    surface = surface_height(scene, base)
    rec = base.recording
    origin = np.array([rec.front_clearance - vertices[:, 0].min(),
                       base.bin.width / 2.0 - 0.5 * (vertices[:, 1].max() + vertices[:, 1].min()),
                       surface - base.depth - vertices[:, 2].min()])
    travel = pass_travel(vertices, base)
    if travel <= rec.run_in + rec.end_margin:
        raise ValueError(f"the bin ({base.bin.length} m) leaves {travel:.3f} m of travel for "
                         f"this tool: not more than run_in + end_margin "
                         f"({rec.run_in + rec.end_margin} m)")
    # materials: soil (model), walls, tool
    density = base.particles.density
    mats = [soil_model_material(base, model), surface_material(base.walls, density),
            surface_material(base.tool_material, density)]
    scene.set_materials(mats)
    scene.mesh = make_mesh(vertices, triangles, material=2, origin=origin,
                           velocity=(speed, 0.0, 0.0))
    d = distances_to_mesh(scene.mesh, scene.spheres.pos)
    overlap_sphere = d < scene.spheres.radius
    remove = np.zeros(scene.n_bodies, bool)
    remove[scene.spheres.body[overlap_sphere]] = True
    removed_mass = float(scene.bodies.mass[remove].sum())
    scene = remove_bodies(scene, remove)
    placement = dict(surface_height=surface, tool_origin=origin, travel=float(travel),
                     removed_clumps=int(remove.sum()), removed_mass=removed_mass)
    return scene, placement


class PassLog:
    """What a pass has recorded so far, and the references it keeps (SI): the series per
    sample, the pooled overlaps, the frames, and the state before the first sample. Turns into
    arrays and back (:meth:`state`, :meth:`restored`) for the pass's checkpoints."""

    SERIES = ("time", "travel", "force", "torque", "broken")

    def __init__(self, refs, frames=None):
        self.refs = refs  # name -> array: placement, e0, profiles, start positions...
        self.series = {name: [] for name in self.SERIES}
        self.energy = {k: [] for k in ENERGY_SERIES}
        self.overlap_p95 = {kind: [] for kind in KINDS}
        self.overlaps = {kind: OverlapHistogram() for kind in KINDS}
        self.frames = frames

    @property
    def samples(self):
        return len(self.series["time"])

    def initial_energy(self):
        """The energy terms at the start of the pass (:meth:`Simulation.energy`) [J]."""
        return {k[3:]: float(v) for k, v in self.refs.items() if k.startswith("e0_")}

    def state(self, sim):
        out = {f"ref.{k}": np.asarray(v) for k, v in self.refs.items()}
        out.update({f"series.{k}": np.asarray(v, float) for k, v in self.series.items()})
        out.update({f"energy.{k}": np.asarray(v, float) for k, v in self.energy.items()})
        out.update({f"p95.{k}": np.asarray(v, float) for k, v in self.overlap_p95.items()})
        for kind, h in self.overlaps.items():
            out.update({f"hist.{kind}.{k}": np.asarray(v) for k, v in vars(h).items()})
        if self.frames is not None:
            out.update({f"frames.{k}": v for k, v in self.frames.state().items()})
        out["energy_totals"] = sim.energy_totals()
        return out

    @classmethod
    def restored(cls, state, frames=None):
        def group(prefix):
            return {k[len(prefix):]: v for k, v in state.items() if k.startswith(prefix)}

        log = cls({k: v[()] if v.ndim == 0 else v for k, v in group("ref.").items()}, frames)
        log.series = {k: list(v) for k, v in group("series.").items()}
        log.energy = {k: list(v) for k, v in group("energy.").items()}
        log.overlap_p95 = {k: list(v) for k, v in group("p95.").items()}
        for kind, h in log.overlaps.items():
            for name, value in group(f"hist.{kind}.").items():
                setattr(h, name, value if value.ndim else value[()].item())
        if frames is not None:
            frames.restore(group("frames."))
        return log


def _start_pass(sim, scene, base, model, vertices, place):
    """Bond the soil (cohesive model) and the adhesive surfaces, zero the energy ledger and
    take the references of the pass; returns its :class:`PassLog` references."""
    first_step = sim.iteration
    sim.run(1)  # lists, contacts with the placed tool
    bonds = sim.set_cohesion_now() if model.law == "cohfrict" else 0
    if has_adhesion(base):
        sim.set_adhesion_now()  # the soil's wall contacts (the tool's bonded as they formed)
    sim.reset_energy()
    e0 = sim.energy()
    start = scene.bodies.pos[scene.body_order()]
    return dict(place, first_step=first_step, bonds=bonds, x_start=scene.mesh.origin[0],
                profile_before=_profiles(scene, *_profile_axes(base)),
                start_position=start.copy(), **{f"e0_{k}": v for k, v in e0.items()},
                wall_time=0.0, resumes=0)


def _profile_axes(base):
    """``(sections x (n_sections,), y bin edges (n_y + 1,), half width)`` [m] of the surface
    profiles: bins and slabs of one largest radius."""
    half = base.particles.scaled()[2]
    return (np.asarray(base.recording.sections) * base.bin.length,
            np.arange(0.0, base.bin.width + 1e-12, 2.0 * half), half)


def run_pass(scene, base, model, vertices, triangles, speed, progress=None, checkpoint=None,
             resumed=None):
    """Drag the tool through the settled bed ``scene``; returns a :class:`PassResult`.

    ``progress(fraction_done, steps_done)`` is called after every sample. ``checkpoint``
    (``due()``, ``save(scene, state)``: the campaign's checkpoints) is asked after every
    sample but the last whether to save the pass's state; ``resumed``, ``(scene, state)`` of
    such a save, continues that pass instead (``scene`` is not used).
    """
    t0 = time.perf_counter()
    rec = base.recording
    if resumed is not None:
        scene, state = resumed
    else:
        scene, place = prepare_pass(scene, base, model, vertices, triangles, speed)
    c = base.contact
    sim = Simulation(scene, timestep_factor=base.timestep_factor, gravity=GRAVITY, damping=0.0,
                     always_use_moment_law=c.rolling_on_frictional)
    steps_per_sample = max(1, int(round(rec.sample_interval / sim.dt)))
    frames = None
    if resumed is not None:
        if rec.frames is not None:
            frames = FrameRecorder(scene, rec.frames, steps_per_sample * sim.dt)
        log = PassLog.restored(state, frames)
        log.refs["resumes"] = int(log.refs["resumes"]) + 1
        sim.restore_energy_totals(state["energy_totals"])
    else:
        log = PassLog(_start_pass(sim, scene, base, model, vertices, place))
        if rec.frames is not None:
            log.frames = frames = FrameRecorder(scene, rec.frames, steps_per_sample * sim.dt)
            frames.record(scene, sim.time)
    refs = log.refs
    e0 = log.initial_energy()
    n_samples = int(np.ceil(refs["travel"] / (speed * sim.dt * steps_per_sample)))
    window_end = refs["travel"] - rec.end_margin
    for i in range(log.samples, n_samples):
        _sample(sim, base, log, steps_per_sample, e0, window_end)
        if frames is not None and frames.due(i):
            frames.record(sim.scene, sim.time)
        if progress is not None:
            progress((i + 1) / n_samples, sim.iteration - int(refs["first_step"]))
        if checkpoint is not None and i + 1 < n_samples and checkpoint.due():
            refs["wall_time"] = float(refs["wall_time"]) + time.perf_counter() - t0
            t0 = time.perf_counter()
            checkpoint.save(sim.scene, log.state(sim))
    refs["wall_time"] = float(refs["wall_time"]) + time.perf_counter() - t0
    return _pass_result(sim, base, vertices, triangles, log, steps_per_sample)


def _sample(sim, base, log, steps_per_sample, e0, window_end):
    """Run one sampling interval and record it in ``log``."""
    rec = base.recording
    mesh = sim.scene.mesh
    mesh.impulse[:] = 0.0
    sim.run(steps_per_sample)
    mesh = sim.scene.mesh
    elapsed = steps_per_sample * sim.dt
    mean_load = mesh.impulse / elapsed
    e = sim.energy()
    check_health(sim.scene, base, mean_load[:3], e["kinetic"], e["tool_work"])
    travel = mesh.origin[0] - float(log.refs["x_start"])
    for name, value in zip(PassLog.SERIES, (sim.time, travel, mean_load[:3].copy(),
                                            mean_load[3:].copy(), sim.bonds_broken)):
        log.series[name].append(value)
    for name, term in ENERGY_SERIES.items():
        log.energy[name].append(e[term] - e0[term] if term in STATE_TERMS else e[term])
    soil, _, tool = sim.relative_overlaps()
    for kind, relative in zip(KINDS, (soil, tool)):
        log.overlap_p95[kind].append(sample_p95(relative))
        if in_window(travel, rec.run_in, window_end):
            log.overlaps[kind].add(relative)


def _pass_result(sim, base, vertices, triangles, log, steps_per_sample):
    """The :class:`PassResult` of a finished pass."""
    rec, scene, refs = base.recording, sim.scene, log.refs
    e0 = log.initial_energy()
    travel = np.array(log.series["travel"], float)
    force = np.array(log.series["force"], float)
    steady = in_window(travel, rec.run_in, float(refs["travel"]) - rec.end_margin)
    xs, y_edges, half = _profile_axes(base)
    after = _profiles(scene, xs, y_edges, half)
    order = scene.body_order()
    start = refs["start_position"]
    x0, y0, z0 = start[:, 0], start[:, 1], start[:, 2]
    final = scene.bodies.pos[order]
    dz = final[:, 2] - z0
    radius = np.cbrt(3.0 * scene.bodies.mass[order] / (4.0 * np.pi * base.particles.density))
    particles = dict(x=final[:, 0], y=final[:, 1], z=final[:, 2], dz=dz, radius=radius,
                     coordination=coordination_numbers(scene)[order])
    mesh = scene.mesh
    width = tool_width(vertices)
    cy = mesh.origin[1] + 0.5 * (vertices[:, 1].max() + vertices[:, 1].min())
    surface = float(refs["surface_height"])
    path = ((np.abs(y0 - cy) < width / 2) & (x0 > float(refs["x_start"])) & (x0 < mesh.origin[0])
            & (z0 > surface - base.depth - 2 * half))
    draught = -force[:, 0]
    energy = {k: np.array(v, float) for k, v in log.energy.items()}
    scalars = dict(
        surface_height=surface, travel_total=float(refs["travel"]),
        removed_clumps=int(refs["removed_clumps"]), removed_mass=float(refs["removed_mass"]),
        bonds_created=int(refs["bonds"]), bonds_broken=sim.bonds_broken,
        adhesions_formed=sim.adhesions_formed, adhesions_broken=sim.adhesions_broken,
        steps=sim.iteration - int(refs["first_step"]), dt=sim.dt,
        steps_per_sample=steps_per_sample, wall_time=float(refs["wall_time"]),
        resumes=int(refs["resumes"]),
        draught_mean=float(draught[steady].mean()) if steady.any() else np.nan,
        draught_std=float(draught[steady].std(ddof=1)) if steady.sum() > 1 else np.nan,
        draught_n=int(steady.sum()), tool_width=width,
        n_clumps=scene.n_bodies, n_spheres=scene.n_spheres,
        uplift_mean=float(dz[path].mean()) if path.any() else np.nan,
        uplift_max=float(dz[path].max()) if path.any() else np.nan,
        uplift_p95=float(np.percentile(dz[path], 95)) if path.any() else np.nan,
        uplift_n=int(path.sum()),
        **energy_scalars(energy, e0["kinetic"], float(travel[-1])),
        **stationarity([(travel[steady], draught[steady])]),
        **{k: v for kind in KINDS for k, v in log.overlaps[kind].summary(kind).items()},
    )
    return PassResult(time=np.array(log.series["time"], float), travel=travel, force=force,
                      torque=np.array(log.series["torque"], float),
                      energy=energy,
                      overlap_p95={k: np.array(v, float) for k, v in log.overlap_p95.items()},
                      bonds_broken=np.array(log.series["broken"], np.int64), steady=steady,
                      profile_y=0.5 * (y_edges[1:] + y_edges[:-1]), sections_x=xs,
                      profile_before=refs["profile_before"], profile_after=after,
                      particles=particles, scalars=scalars,
                      tool_vertices=np.asarray(vertices, float),
                      tool_triangles=np.asarray(triangles, np.int64),
                      tool_origin_start=np.asarray(refs["tool_origin"], float),
                      tool_origin_end=mesh.origin.copy(),
                      frames=log.frames.variables() if log.frames is not None else None)

"""The settled soil bed of a run: generation, settling, statistics and the on-disk cache.

A bed depends only on the bin, the particles, the contact stiffness and friction, the walls,
the settling criteria, the time-step factor, the seed and the engine version; its cache key
is the hash of exactly these, so every run that shares them (all tools, speeds and both soil
models of a campaign) reuses one bed. Beds settle with the frictional law (no bonds, no
moments); the soil model is applied afterwards, as in the study (bonds set after settling).

Surface height: the bin's central region (middle 60 % of length and width) is cut into square
columns of side ``2 r_max``; the top of a column is the highest sphere top in it; the surface
is the median of the column tops (robust to a few loose particles on top).
"""
import hashlib
import json
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.spatial import cKDTree

from soilbin.engine import ENGINE_VERSION, Material, SceneBuilder, Simulation
from soilbin.engine.packing import (
    SPHERE,
    ClumpTemplate,
    add_clumps_for_spheres,
    default_templates,
    sized_cloud,
)
from soilbin.engine.sizes import LogNormalRadii, SieveRadii, UniformRadii
from soilbin.engine.snapshot import FORMAT as SNAPSHOT_FORMAT
from soilbin.engine.snapshot import load_scene, save_scene

from . import CODE_DIGEST

GRAVITY = (0.0, 0.0, -9.81)
SOIL, WALL = 0, 1  # material rows of every soil-bin scene (the tool's is 2)


def templates_of(particles):
    """Clump templates (in ``ratios`` order) and their ratios for a ``Particles`` config."""
    builtin = {t.name: t for t in (SPHERE, *default_templates())}
    out, ratios = [], []
    for name, ratio in particles.ratios.items():
        if name in particles.templates:
            t = particles.templates[name]
            out.append(ClumpTemplate(name, tuple(t.radii), tuple(map(tuple, t.centers))))
        else:
            out.append(builtin[name])
        ratios.append(ratio)
    return out, ratios


def radius_distribution(particles):
    """The engine's size distribution (:mod:`soilbin.engine.sizes`) of a ``Particles`` config,
    after ``size_scale``: uniform in [radius_min, radius_max] when ``size_distribution`` is
    absent."""
    d = particles.size_distribution
    r_min, r_max = particles.radius_bounds()
    if d is None or d.kind == "uniform":
        law = UniformRadii(r_min, r_max)
    elif d.kind == "lognormal":
        law = LogNormalRadii(d.median, d.sigma, r_min, r_max, d.basis)
    else:
        law = SieveRadii(tuple(d.radii), tuple(d.passing), d.basis)
    return law.scaled(particles.size_scale or 1.0)


def soil_material(base, friction_angle_deg=None):
    """The frictional soil material of ``base`` (friction angle overridable) [SI]."""
    c = base.contact
    phi = c.friction_angle_deg if friction_angle_deg is None else friction_angle_deg
    return Material(young=c.young, poisson=c.poisson, friction_angle=np.radians(phi),
                    density=base.particles.density)


def wall_material(m, density):
    return Material(young=m.young, poisson=m.poisson,
                    friction_angle=np.radians(m.friction_angle_deg), density=density)


# wall keys that act in the tool pass only (the bed settles without adhesion)
PASS_ONLY_WALL_KEYS = {"adhesion_normal", "adhesion_shear", "adhesion_fragile"}


def bed_key(base) -> str:
    """Hash of everything the settled bed depends on."""
    c = base.contact
    relevant = dict(bin=base.bin.model_dump(),
                    particles=base.particles.model_dump(exclude_none=True),
                    contact=dict(young=c.young, poisson=c.poisson, phi=c.friction_angle_deg),
                    walls=base.walls.model_dump(exclude=PASS_ONLY_WALL_KEYS),
                    settling=base.settling.model_dump(exclude_none=True),
                    timestep_factor=base.timestep_factor, seed=base.seed, engine=ENGINE_VERSION,
                    scenario=CODE_DIGEST[:12],
                    snapshot_format=SNAPSHOT_FORMAT)
    text = json.dumps(relevant, sort_keys=True, default=str)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def build_loose_bed(base):
    """The loose cloud of clumps in the bin (not settled), with soil and wall materials; the
    soil has the deposition friction angle when ``settling.deposition_friction_deg`` is set."""
    b = SceneBuilder()
    soil = b.add_material(soil_material(base, base.settling.deposition_friction_deg))
    walls = b.add_material(wall_material(base.walls, base.particles.density))
    assert (soil, walls) == (SOIL, WALL)
    lo = np.zeros(3)
    hi = np.array([base.bin.length, base.bin.width, base.bin.height])
    b.add_box(lo, hi, walls)
    rng = np.random.default_rng(base.seed)
    p = base.particles
    centers, radii = sized_cloud(p.scaled()[0], radius_distribution(p), lo, hi, rng)
    templates, ratios = templates_of(p)
    add_clumps_for_spheres(b, centers, radii, soil, p.density, templates, ratios, rng, p.mass_rule)
    return b.build()


@dataclass
class BedInfo:
    """How a bed settled and what it is like (SI)."""

    key: str
    steps: int
    unbalanced_force: float
    converged: bool
    wall_time: float
    n_clumps: int
    n_spheres: int
    member_radius_min: float
    member_radius_max: float
    surface_height: float
    porosity: float
    bulk_density: float
    dt: float

    def as_attrs(self, prefix="bed_"):
        return {prefix + k: (int(v) if isinstance(v, bool) else v) for k, v in vars(self).items()}


def bed_path(cache_dir, key):
    """The cache file of the bed of key ``key`` in ``cache_dir``."""
    return Path(cache_dir) / f"bed-{key}.npz"


def settled_bed(base, cache_dir, progress=None):
    """The settled bed of ``base``: ``(scene, BedInfo)``, from the cache when present.

    ``progress(steps, unbalanced)`` is called during settling. The settling step cap is never
    silent: ``BedInfo.converged`` says whether the unbalanced-force target was reached.
    """
    key = bed_key(base)
    path = bed_path(cache_dir, key)
    if path.exists():
        scene, meta = load_scene(path)
        return scene, BedInfo(**json.loads(str(meta["info"])))
    t0 = time.perf_counter()
    scene = build_loose_bed(base)
    s = base.settling
    sim = Simulation(scene, timestep_factor=base.timestep_factor, gravity=GRAVITY,
                     damping=s.damping)
    steps, unbalanced, converged = sim.settle(s.unbalanced_force, s.check_every, s.max_steps,
                                              progress)
    surface = surface_height(scene, base)
    porosity = bed_porosity(scene, base, surface)
    info = BedInfo(key=key, steps=steps, unbalanced_force=float(unbalanced),
                   converged=bool(converged), wall_time=time.perf_counter() - t0,
                   n_clumps=scene.n_bodies, n_spheres=scene.n_spheres,
                   member_radius_min=float(scene.spheres.radius.min()),
                   member_radius_max=float(scene.spheres.radius.max()),
                   surface_height=surface, porosity=porosity,
                   bulk_density=(1.0 - porosity) * base.particles.density, dt=sim.dt)
    save_scene(path, scene, info=json.dumps(vars(info)))
    return scene, info


def central_region(base, fraction=0.6):
    """(x0, x1, y0, y1) [m] of the middle ``fraction`` of the bin's length and width."""
    m = (1.0 - fraction) / 2.0
    L, W = base.bin.length, base.bin.width
    return m * L, (1 - m) * L, m * W, (1 - m) * W


def surface_height(scene, base):
    """Median column top over the central region [m] (see the module docstring)."""
    x0, x1, y0, y1 = central_region(base)
    side = 2.0 * base.particles.scaled()[2]
    pos, rad = scene.spheres.pos, scene.spheres.radius
    inside = (pos[:, 0] >= x0) & (pos[:, 0] < x1) & (pos[:, 1] >= y0) & (pos[:, 1] < y1)
    ix = ((pos[inside, 0] - x0) // side).astype(int)
    iy = ((pos[inside, 1] - y0) // side).astype(int)
    ny = int((y1 - y0) // side) + 1
    col = ix * ny + iy
    tops = np.full(col.max() + 1, -np.inf)
    np.maximum.at(tops, col, pos[inside, 2] + rad[inside])
    return float(np.median(tops[np.isfinite(tops)]))


def bed_porosity(scene, base, surface, n_points=60_000, seed=0):
    """Void fraction of the central region between 0.1 and 0.8 of the surface height
    (Monte Carlo over ``n_points`` points; standard error about 0.002)."""
    x0, x1, y0, y1 = central_region(base)
    rng = np.random.default_rng(seed)
    pts = np.column_stack([rng.uniform(x0, x1, n_points), rng.uniform(y0, y1, n_points),
                           rng.uniform(0.1 * surface, 0.8 * surface, n_points)])
    pos, rad = scene.spheres.pos, scene.spheres.radius
    tree = cKDTree(pos)
    dist, idx = tree.query(pts, k=12, distance_upper_bound=2.0 * rad.max())
    valid = np.isfinite(dist)
    r_of = np.where(valid, rad[np.minimum(idx, len(rad) - 1)], 0.0)
    inside = np.any(valid & (dist <= r_of), axis=1)
    return float(1.0 - inside.mean())

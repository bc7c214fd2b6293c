"""Boxes of 500 clumps settled under gravity from the same loose states, against Yade.

Scene: the paper's particles (20-24 mm spheres replaced 5/90/5 by pair, triangle and
tetrahedron clumps of equal volume, union mass, E = 2e5 Pa, ks/kn = 0.4, 30 deg, 2600
kg/m3) in a 0.4 m x 0.4 m box; local damping 0.8 until the unbalanced force is below 0.01
(checked every 500 steps in both codes, Yade's ``unbalancedForce()``), as the beds settle.
Yade receives the engine's union masses and inertias (``clump_mass="engine"``), so both
integrate the same bodies from the same positions.

Compared: porosity (central region, between 0.1 and 0.8 of the surface height), mean
coordination number (sphere-sphere contacts per clump) and mean contact force (sphere-sphere
and sphere-wall): the mean over SEEDS of each loose state's relative difference, within TOL.
Why statistics, several boxes and these tolerances: thousands of collisions make granular
trajectories chaotic, so the two codes' round-off (different orders of the same
double-precision operations, and another CPU's instruction selection) separates the
particles completely within a few hundred steps; only the statistics of the packing are
reproducible, and one box of ~1,500 spheres is a small sample. Measured on an AMD EPYC host
(seeds 3-6): the per-box difference scatters by 2.0 % (porosity, standard deviation; seed 3
alone differs by +3.8 %), 1.1 % (coordination) and 1.9 % (mean force), the same whether both
codes stop at the threshold or run 16,000 steps; the four-box means differed by +1.0 %,
-1.5 % and +0.4 %. TOL is at least 3.5 standard errors of a four-box mean (1.0 %, 0.55 % and
0.95 %): a chance failure is rare, and a law that shifts a statistic by more than TOL fails.
"""
import math

import numpy as np
import pytest
from scipy.spatial import cKDTree

from parity_helpers import (
    Phase,
    Recording,
    contact_table,
    engine_contact_forces,
    run_engine,
    run_yade,
    yade_contact_forces,
)
from soilbin.engine import Material, SceneBuilder, Simulation
from soilbin.engine.packing import add_clumps_for_spheres, default_templates, sphere_cloud

pytestmark = pytest.mark.yade

N_CLUMPS = 500
BOX = np.array([0.4, 0.4, 0.6])
SOIL = Material(young=2e5, poisson=0.4, friction_angle=math.radians(30.0), density=2600.0)
THRESHOLD, CHECK, MAX_STEPS = 0.01, 500, 40_000
SEEDS = (3, 4, 5, 6)
TOL = 0.035


def loose_box(seed):
    b = SceneBuilder()
    m = b.add_material(SOIL)
    b.add_box((0, 0, 0), BOX, m)
    rng = np.random.default_rng(seed)
    centers, radii = sphere_cloud(N_CLUMPS, 0.020, 0.024, np.zeros(3), BOX, rng)
    add_clumps_for_spheres(b, centers, radii, m, SOIL.density, default_templates(),
                           [0.05, 0.90, 0.05], rng)
    return Simulation(b.build(), gravity=(0, 0, -9.81), damping=0.8, threads=2)


def surface(pos, rad):
    """Median top of the columns (side 2 r_max) over the central 60 % of the box."""
    lo, hi = 0.2 * BOX[:2], 0.8 * BOX[:2]
    inside = np.all((pos[:, :2] >= lo) & (pos[:, :2] < hi), axis=1)
    side = 0.048
    cols = ((pos[inside, :2] - lo) // side).astype(int)
    key = cols[:, 0] * 100 + cols[:, 1]
    tops = {}
    for k, z in zip(key, pos[inside, 2] + rad[inside]):
        tops[k] = max(tops.get(k, -np.inf), z)
    return float(np.median(list(tops.values())))


def porosity(pos, rad, n=100_000, seed=0):
    """Void fraction of the central region between 0.1 and 0.8 of the surface (Monte Carlo,
    the same points for both codes; standard error ~0.0016)."""
    h = surface(pos, rad)
    rng = np.random.default_rng(seed)
    lo, hi = 0.2 * BOX[:2], 0.8 * BOX[:2]
    pts = np.column_stack([rng.uniform(lo[0], hi[0], n), rng.uniform(lo[1], hi[1], n),
                           rng.uniform(0.1 * h, 0.8 * h, n)])
    dist, idx = cKDTree(pos).query(pts, k=8, distance_upper_bound=0.05)
    r = np.where(np.isfinite(dist), rad[np.minimum(idx, len(rad) - 1)], 0.0)
    return float(1.0 - np.mean(np.any(np.isfinite(dist) & (dist <= r), axis=1))), h


def statistics(pos, rad, contacts, body_of_sphere, n_bodies):
    """Porosity, surface, mean coordination, mean contact force of one packing."""
    phi, h = porosity(pos, rad)
    pairs = contacts[contacts[:, 1] == 0]
    a = body_of_sphere[pairs[:, 0].astype(int)]
    b = body_of_sphere[pairs[:, 2].astype(int)]
    assert np.all(a != b)
    return dict(porosity=phi, surface=h, coordination=2.0 * len(pairs) / n_bodies,
                mean_force=float(contacts[:, 3].mean()), contacts=len(contacts))


def settle_both(seed, tmp):
    """``(engine, yade)`` statistics of the box from loose state ``seed`` settled in both codes."""
    sim = loose_box(seed)
    sc = sim.scene
    order = sc.sphere_order()
    body_of_sphere = sc.bodies.ident[sc.spheres.body[order]]  # builder sphere id -> body id
    phase = Phase(MAX_STEPS, name="settled", settle_threshold=THRESHOLD, check_every=CHECK,
                  dump=True)
    yade = run_yade(sc, sim, [phase], Recording(every=0), tmp)
    _, info = run_engine(sim, [phase], Recording(every=0))
    sc = sim.scene
    order = sc.sphere_order()
    engine = statistics(sc.spheres.pos[order], sc.spheres.radius[order],
                        contact_table(engine_contact_forces(sc)), body_of_sphere, sc.n_bodies)
    engine.update(steps=info["settled"]["steps"], unbalanced=info["settled"]["unbalanced_force"])
    dump = yade.dumps["settled"]
    sp = dump["spheres"]
    y = statistics(sp[:, 1:4], sp[:, 4], contact_table(yade_contact_forces(dump)),
                   body_of_sphere, sc.n_bodies)
    meta = yade.phase("settled")
    y.update(steps=meta["steps"], unbalanced=meta["unbalanced_force"], seconds=meta["seconds"])
    print(f"\nPARITY settled box {seed} engine: {engine}\nPARITY settled box {seed} yade:   {y}")
    return engine, y


@pytest.fixture(scope="module")
def settled(tmp_path_factory):
    return [settle_both(seed, tmp_path_factory.mktemp(f"box_yade_{seed}")) for seed in SEEDS]


@pytest.mark.parametrize("name", ["porosity", "coordination", "mean_force"])
def test_settled_box_statistics(settled, name):
    for engine, yade in settled:
        assert yade["unbalanced"] < THRESHOLD and engine["unbalanced"] < THRESHOLD, (engine, yade)
    diffs = np.array([engine[name] / yade[name] - 1.0 for engine, yade in settled])
    print(f"\nPARITY settled box {name}: per box {np.round(100 * diffs, 2)} %, "
          f"mean {100 * diffs.mean():+.2f} %")
    assert abs(diffs.mean()) < TOL

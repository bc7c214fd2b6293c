"""Conservation laws of the contact forces and the determinism of the parallel kernels."""
import numba
import numpy as np
import pytest

from soilbin.engine import Material, SceneBuilder, Simulation
from soilbin.engine.packing import sphere_cloud
from soilbin.engine.state import ACTIVE

from beds import soft_clump_box

E = 1e7
RHO = 2600.0


def active_pairs(scene):
    """Set of (sphere id, sphere id) of the active sphere-sphere contacts."""
    p = scene.pairs
    n = int(p.n[0])
    act = (p.flags[:n] & ACTIVE) != 0
    ident = scene.spheres.ident
    a = ident[p.a[:n][act]]
    b = ident[p.b[:n][act]]
    return set(zip(np.minimum(a, b).tolist(), np.maximum(a, b).tolist()))


def momenta(scene):
    """Total linear momentum, total angular momentum about the origin, and the sums of the
    magnitudes of the terms (the scale for round-off)."""
    bd = scene.bodies
    m = bd.mass[:, None]
    p = m * bd.vel
    orbital = np.cross(bd.pos, p)
    spin = bd.inertia * bd.angvel  # lone spheres: isotropic inertia, world frame = body frame
    return (p.sum(axis=0), (orbital + spin).sum(axis=0),
            np.abs(p).sum(), np.abs(orbital).sum() + np.abs(spin).sum())


def sphere_gas(n, seed, gap, velocity):
    """``n`` frictional spheres of radius 4-5 mm, at least ``gap`` [m] apart in a 10 cm box,
    with the velocities ``velocity(rng)`` (3,) [m/s]; no walls."""
    rng = np.random.default_rng(seed)
    r = 0.005
    centers, radii = sphere_cloud(n, 0.8 * r, r, (0, 0, 0), (0.1, 0.1, 0.1), rng, gap=gap)
    b = SceneBuilder()
    m = b.add_material(Material(E, 0.3, np.radians(30), RHO))
    for c, rad in zip(centers, radii):
        b.add_sphere(c, rad, m, velocity=velocity(rng))
    return b.build()


def test_cloud_conserves_momentum_through_many_collisions():
    """500 frictional spheres, no walls, no gravity, no damping, random velocities: every
    contact force acts equally and oppositely on its pair, so sum m v is conserved.

    Angular momentum too: Yade's torque arms (R_i - un/2) along n sum to the centre distance,
    so the pair's forces and torques have zero total moment; and with the leapfrog's
    (x at t + dt, v at t + dt/2) pairing the discrete sum x x m v + I w is conserved exactly
    (x_{n+1} x v_{n+1/2} = x_n x v_{n+1/2}), friction and rotation included."""
    scene = sphere_gas(500, 20240501, 0.02, lambda rng: rng.normal(0.0, 1.0, 3))
    sim = Simulation(scene, damping=0.0, threads=1)
    p0, l0, p_scale, l_scale = momenta(scene)
    seen = set()
    collisions = 0
    chunk = 5  # a contact lasts ~40 steps: sampling every 5 steps sees every collision
    for _ in range(3000 // chunk):
        sim.run(chunk)
        now = active_pairs(scene)
        collisions += len(now - seen)
        seen = now
    p1, l1, _, _ = momenta(scene)
    assert collisions > 500  # more than one collision per sphere
    assert sim.rebuilds > 3
    # round-off: each step adds ~eps relative to every term; 1e-12 of the sum of magnitudes
    np.testing.assert_allclose(p1, p0, rtol=0, atol=1e-12 * p_scale)
    np.testing.assert_allclose(l1, l0, rtol=0, atol=1e-12 * l_scale)


def settling_box(threads):
    """300 clumps (pairs, triangles, tetrahedra) thrown at the floor of a box: a soft material
    (E = 1e5 Pa, dt = 29 us) so that 2000 steps (59 ms) compact a heap of some 300 pair and
    150 wall contacts, with some 40 neighbour rebuilds (bodies of different skins) and spatial
    sorts on the way."""
    scene, rng = soft_clump_box((0.08, 0.08, 0.3), seed=7, density=RHO)
    scene.bodies.vel[:] = rng.normal(0.0, 0.1, scene.bodies.vel.shape) + (0.0, 0.0, -1.0)
    scene.spheres.vel[:] = scene.bodies.vel[scene.spheres.body]
    return scene, Simulation(scene, gravity=(0, 0, -9.81), damping=0.5, threads=threads)


@pytest.mark.skipif(numba.config.NUMBA_NUM_THREADS < 2, reason="needs 2 Numba threads")
def test_threads_and_chunks_of_the_parallel_loops_do_not_change_a_bit(monkeypatch, exact_threads):
    """The force pass writes per-contact outputs and the integrator gathers them in a fixed
    (CSR) order, so neither the thread count nor the chunks the threads take (37 and 75
    iterations here, and 1 when MAX_CHUNK is 1) may change a single bit."""
    from soilbin.engine import simulation

    results = []
    previous = numba.get_num_threads()
    try:
        for threads, max_chunk in ((1, simulation.MAX_CHUNK), (2, simulation.MAX_CHUNK), (2, 1)):
            monkeypatch.setattr(simulation, "MAX_CHUNK", max_chunk)
            scene, sim = settling_box(threads)
            sim.run(2000)
            order = scene.body_order()
            results.append((scene.bodies.pos[order].copy(), scene.bodies.quat[order].copy(),
                            scene.bodies.vel[order].copy(), sim.n_contacts(), sim.rebuilds))
    finally:
        numba.set_num_threads(previous)  # Simulation(threads=...) sets it process-wide
    p1, q1, v1, c1, r1 = results[0]
    assert c1[0] > 200 and c1[1] > 100, "the scene should be a settling packing with contacts"
    # premise, not a tolerance: the run must exercise many rebuilds and sorts (about 100 with
    # one skin for all; 43 since fast bodies get wider skins, hence 30 rather than 50)
    assert r1 > 30
    for p2, q2, v2, c2, r2 in results[1:]:
        assert np.array_equal(p1, p2)
        assert np.array_equal(q1, q2)
        assert np.array_equal(v1, v2)
        assert c1 == c2 and r1 == r2


def test_contact_list_growth_keeps_history():
    """A settled heap gets a skin four times wider, so the next rebuild (with a spatial sort)
    overflows both Verlet lists while some 450 contacts carry shear history. The engine grows
    the lists and retries; the run must match, bit for bit, a twin whose lists were large
    enough from the start."""
    from soilbin.engine.state import empty_contacts

    def larger(old, capacity):  # a copy with more slots, independent of the engine's growth
        new = empty_contacts(capacity, old.row.shape[0] - 1, old.out.shape[1])
        n = int(old.n[0])
        for name in ("a", "b", "flags", "hist", "out", "out_row"):
            getattr(new, name)[:n] = getattr(old, name)[:n]
        for name in ("row", "tr_row", "n"):
            getattr(new, name)[:] = getattr(old, name)
        return new

    def run(pregrow):
        scene, sim = settling_box(1)
        sim.run(2000)
        assert sim.n_contacts()[0] > 200
        r_min = scene.spheres.radius.min()
        wide = Simulation(scene, dt=sim.dt, gravity=sim.gravity, damping=0.5, sort_interval=1,
                          threads=1, skin=8.0 * r_min)
        caps = (scene.pairs.a.shape[0], scene.wall_contacts.a.shape[0])
        if pregrow:
            scene.pairs = larger(scene.pairs, 100_000)
            scene.wall_contacts = larger(scene.wall_contacts, 5_000)
            scene.history_buffer = empty_contacts(100_000, scene.n_spheres)
        wide.request_rebuild()
        wide.run(1)
        if not pregrow:  # the premise: both lists overflowed and were grown
            assert scene.pairs.n[0] > caps[0] and scene.wall_contacts.n[0] > caps[1]
            assert scene.pairs.a.shape[0] > caps[0] and scene.wall_contacts.a.shape[0] > caps[1]
        wide.run(500)
        order = scene.body_order()
        return scene.bodies.pos[order], scene.bodies.vel[order], wide.n_contacts()

    grown, reference = run(False), run(True)
    assert np.array_equal(grown[0], reference[0])
    assert np.array_equal(grown[1], reference[1])
    assert grown[2] == reference[2]


@pytest.mark.parametrize("max_skin, skin_steps, every", [
    (1e-3, 60, (5, 6)),  # one skin for all: rebuilt each 0.5 mm
    (5e-3, 20, (20, 21)),  # 2 v (20 dt) = 4 mm of skin: rebuilt each 2 mm
    (5e-3, 100, (25, 26)),  # 2 v (100 dt) = 20 mm, capped at 5 mm: rebuilt each 2.5 mm
])
def test_lists_are_rebuilt_when_a_sphere_has_moved_half_its_skin(max_skin, skin_steps, every):
    """A lone sphere drifting 0.1 mm per step (1 m/s, dt 0.1 ms) with a skin of at least 1 mm:
    after the first rebuild the lists are rebuilt every time it has moved more than half its
    skin since the last one (round-off decides at exactly half), never more often."""
    b = SceneBuilder()
    m = b.add_material(Material(E, 0.3, 0.5, RHO))
    b.add_sphere((0.0, 0.0, 0.0), 0.01, m, velocity=(1.0, 0.0, 0.0))
    sim = Simulation(b.build(), dt=1e-4, damping=0.0, skin=1e-3, max_skin=max_skin,
                     skin_steps=skin_steps)
    sim.run(120)
    skin = sim.scene.bodies.skin[0]
    assert skin == pytest.approx(min(max_skin, max(1e-3, 2 * 1.0 * skin_steps * 1e-4)), rel=1e-12)
    assert 1 + 120 // every[1] <= sim.rebuilds <= 1 + 120 // every[0]
    assert np.abs(sim.scene.spheres.pos - sim.scene.spheres.pos_ref).max() <= 0.5 * skin + 1e-12


def test_a_falling_sphere_gets_room_for_its_speed_and_acceleration():
    """A lone sphere falling from rest (g = 9.81 m/s2, dt 0.1 ms, skin_steps 50): each rebuild
    gives it the skin ``2 (v H + g H^2 / 2)``, ``H`` = 50 dt: twice the distance it falls in
    50 steps, short of the leapfrog's fall by ``g dt H / 2``, so the 50th step, not an
    earlier one, crosses half the skin, and the lists are rebuilt every 50 steps from the
    start. A skin for the speed alone rebuilds after 32, 33, 39, 42, ... steps."""
    b = SceneBuilder()
    m = b.add_material(Material(E, 0.3, 0.5, RHO))
    b.add_sphere((0.0, 0.0, 0.0), 0.01, m)
    dt, steps, g = 1e-4, 50, 9.81
    sim = Simulation(b.build(), dt=dt, damping=0.0, skin=1e-4, max_skin=1.0, skin_steps=steps,
                     gravity=(0.0, 0.0, -g))
    rebuilt_at = []
    for n in range(400):
        before = sim.rebuilds
        sim.run(1)
        if sim.rebuilds > before:
            rebuilt_at.append(n)
            speed = abs(sim.scene.spheres.vel[0, 2]) - g * dt  # at the rebuild, before the step
            horizon = steps * dt
            assert sim.scene.bodies.skin[0] == pytest.approx(
                2.0 * (speed * horizon + 0.5 * g * horizon ** 2), rel=1e-9)
    assert rebuilt_at == list(range(0, 400, steps))


def listed_pairs(scene):
    """Set of (sphere id, sphere id) of every slot of the sphere-pair list."""
    p = scene.pairs
    n = int(p.n[0])
    ident = scene.spheres.ident
    a, b = ident[p.a[:n]], ident[p.b[:n]]
    return set(zip(np.minimum(a, b).tolist(), np.maximum(a, b).tolist()))


def touching_pairs(scene):
    """Set of (sphere id, sphere id) of every two spheres closer than the sum of their radii."""
    sp = scene.spheres
    d = np.linalg.norm(sp.pos[:, None, :] - sp.pos[None, :, :], axis=-1)
    i, j = np.nonzero(np.triu(d < sp.radius[:, None] + sp.radius[None, :], k=1))
    a, b = sp.ident[i], sp.ident[j]
    return set(zip(np.minimum(a, b).tolist(), np.maximum(a, b).tolist()))


@pytest.mark.parametrize("gap_ratio, listed", [(0.94, True), (1.06, False)])
def test_a_pair_is_listed_within_the_sum_of_its_reaches(gap_ratio, listed):
    """A sphere at 1 m/s (skin 2 v 20 dt = 4 mm) heads for one at rest (skin 1 mm): their
    pair is listed when the gap is below half the sum of the skins (2.5 mm), and not above.
    Either way the contact starts in the first step the two overlap."""
    r, dt = 0.01, 1e-4
    gap = gap_ratio * 0.5 * (4e-3 + 1e-3)
    b = SceneBuilder()
    m = b.add_material(Material(E, 0.3, 0.5, RHO))
    b.add_sphere((0.0, 0.0, 0.0), r, m, velocity=(1.0, 0.0, 0.0))
    b.add_sphere((2 * r + gap, 0.0, 0.0), r, m)
    scene = b.build()
    sim = Simulation(scene, dt=dt, damping=0.0, skin=1e-3, max_skin=5e-3, skin_steps=20)
    sim.run(1)
    assert scene.bodies.skin[0] == pytest.approx(4e-3) and scene.bodies.skin[1] == 1e-3
    assert (int(scene.pairs.n[0]) == 1) == listed
    touch = int(gap // (1.0 * dt)) + 1  # A moves 0.1 mm per step: they overlap after this many
    for step in range(2, touch + 3):
        sim.run(1)  # the force pass of step n sees the positions after n - 1 moves
        assert (sim.n_contacts()[0] == 1) == (step > touch), step


def test_bodies_of_different_skins_miss_no_contact():
    """300 spheres at speeds from 1 cm/s to 3 m/s get skins from one to 25 times the
    smallest (the default largest skin). Between two rebuilds, every two spheres that touch must be in the list: the
    Verlet guarantee with one skin per body."""
    from soilbin.engine.state import C_NEED_REBUILD

    def velocity(rng):
        return 10 ** rng.uniform(-2, 0.5) * rng.normal(0.0, 1.0, 3) / np.sqrt(3)

    scene = sphere_gas(300, 5, 0.003, velocity)
    sim = Simulation(scene, damping=0.0, threads=1, skin_steps=1000)  # wide skins from 0.2 m/s
    seen, collisions, checked = set(), 0, 0
    for _ in range(1000):
        sim.run(1)
        touching = touching_pairs(scene)
        collisions += len(touching - seen)
        seen = touching
        if not scene.counters[C_NEED_REBUILD]:
            missing = touching - listed_pairs(scene)
            assert not missing, f"touching pairs missing from the list: {sorted(missing)}"
            checked += 1
    assert collisions > 200
    assert np.median(scene.bodies.skin) > 2 * sim.skin
    assert checked > 0.9 * sim.iteration


@pytest.mark.parametrize("fast_share", [0.02, 0.3])
def test_the_list_holds_exactly_the_pairs_within_the_sum_of_their_reaches(fast_share):
    """Right after a rebuild the pair list holds each pair of spheres closer than the sum of
    their reaches ``r + skin/2`` once, and no other. With 2 % of the spheres fast, their
    wide reaches are searched apart from the bulk's cells (the premise is checked: some
    spheres, fewer than WIDE_SHARE, reach beyond the bulk's ``r_max + skin/2``); with 30 %
    the cells are sized for the widest reach."""
    from soilbin.engine.neighbours.skins import WIDE_SHARE

    def velocity(rng):
        speed = 3.0 if rng.random() < fast_share else 0.01
        return speed * rng.normal(0.0, 1.0, 3) / np.sqrt(3)

    scene = sphere_gas(1500, 11, 0.0005, velocity)
    sim = Simulation(scene, damping=0.0, threads=1)
    sim.run(1)
    sp, skins = scene.spheres, scene.bodies.skin
    reach = sp.radius + 0.5 * skins[sp.body]
    beyond = np.mean(reach > sp.radius.max() + 0.5 * sim.skin)
    if fast_share < WIDE_SHARE:
        assert 0.0 < beyond < WIDE_SHARE
    else:
        assert beyond > WIDE_SHARE
    d = np.linalg.norm(sp.pos_ref[:, None, :] - sp.pos_ref[None, :, :], axis=-1)
    i, j = np.nonzero(np.triu(d < reach[:, None] + reach[None, :], k=1))
    a, b = sp.ident[i], sp.ident[j]
    expected = set(zip(np.minimum(a, b).tolist(), np.maximum(a, b).tolist()))
    assert listed_pairs(scene) == expected
    assert int(scene.pairs.n[0]) == len(expected)  # no pair twice

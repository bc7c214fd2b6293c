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


def test_cloud_conserves_momentum_through_many_collisions():
    """500 frictional spheres, no walls, no gravity, no damping, random velocities: every
    contact force acts equally and oppositely on its pair, so sum m v is conserved.

    Angular momentum too: Yade's torque arms (R_i - un/2) along n sum to the centre distance,
    so the pair's forces and torques have zero total moment; and with the leapfrog's
    (x at t + dt, v at t + dt/2) pairing the discrete sum x x m v + I w is conserved exactly
    (x_{n+1} x v_{n+1/2} = x_n x v_{n+1/2}), friction and rotation included."""
    rng = np.random.default_rng(20240501)
    r = 0.005
    centers, radii = sphere_cloud(500, 0.8 * r, r, (0, 0, 0), (0.1, 0.1, 0.1), rng, gap=0.02)
    b = SceneBuilder()
    m = b.add_material(Material(E, 0.3, np.radians(30), RHO))
    for c, rad in zip(centers, radii):
        b.add_sphere(c, rad, m, velocity=rng.normal(0.0, 1.0, 3))
    scene = b.build()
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
    150 wall contacts, with ~100 neighbour rebuilds and spatial sorts on the way."""
    scene, rng = soft_clump_box((0.08, 0.08, 0.3), seed=7, density=RHO)
    scene.bodies.vel[:] = rng.normal(0.0, 0.1, scene.bodies.vel.shape) + (0.0, 0.0, -1.0)
    scene.spheres.vel[:] = scene.bodies.vel[scene.spheres.body]
    return scene, Simulation(scene, gravity=(0, 0, -9.81), damping=0.5, threads=threads)


@pytest.mark.skipif(numba.config.NUMBA_NUM_THREADS < 2, reason="needs 2 Numba threads")
def test_one_and_two_threads_give_identical_results():
    """The force pass writes per-contact outputs and the integrator gathers them in a fixed
    (CSR) order, so the thread count must not change a single bit."""
    results = []
    previous = numba.get_num_threads()
    try:
        for threads in (1, 2):
            scene, sim = settling_box(threads)
            sim.run(2000)
            order = scene.body_order()
            results.append((scene.bodies.pos[order].copy(), scene.bodies.quat[order].copy(),
                            scene.bodies.vel[order].copy(), sim.n_contacts(), sim.rebuilds))
    finally:
        numba.set_num_threads(previous)  # Simulation(threads=...) sets it process-wide
    (p1, q1, v1, c1, r1), (p2, q2, v2, c2, r2) = results
    assert c1[0] > 200 and c1[1] > 100, "the scene should be a settling packing with contacts"
    assert r1 > 50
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
        for name in ("a", "b", "flags", "hist", "out", "tr_slot"):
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


def test_lists_are_rebuilt_when_a_sphere_has_moved_half_the_skin():
    """A lone sphere drifting 0.1 mm per step with a 1 mm skin: after the first rebuild the
    lists are rebuilt every time it has moved more than 0.5 mm since the last one, that is
    every 5 or 6 steps (round-off decides at exactly 0.5 mm), never more often."""
    b = SceneBuilder()
    m = b.add_material(Material(E, 0.3, 0.5, RHO))
    b.add_sphere((0.0, 0.0, 0.0), 0.01, m, velocity=(1.0, 0.0, 0.0))
    sim = Simulation(b.build(), dt=1e-4, damping=0.0, skin=1e-3)
    sim.run(120)
    assert 1 + 120 // 6 <= sim.rebuilds <= 1 + 120 // 5
    assert np.abs(sim.scene.spheres.pos - sim.scene.spheres.pos_ref).max() <= 0.5e-3 + 1e-12

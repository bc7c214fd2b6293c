"""Physics verification of the frictional contact law and the integrator (Yade semantics).

Every test compares the engine against a closed-form result; each tolerance is defended where
it is set. Small scenes run with ``threads=1``: two threads only add scheduling overhead for a
handful of bodies (and physics does not depend on the thread count, see test_invariants.py).
"""
import numpy as np
import pytest

from soilbin.engine import Material, SceneBuilder, Simulation
from soilbin.engine.state import ACTIVE, H_SHEAR, O_FORCE

E = 1e7  # contact modulus [Pa]
RHO = 2600.0  # density [kg/m3]
R = 0.01  # radius [m]
G = 9.81  # gravity [m/s2]


def sphere_mass(r=R, rho=RHO):
    return rho * 4.0 / 3.0 * np.pi * r**3


def active_wall_forces(scene):
    """(shear force rows (k, 3) from the history, force on the sphere rows (k, 3) from out)
    of the active sphere-wall contacts."""
    wc = scene.wall_contacts
    n = int(wc.n[0])
    act = (wc.flags[:n] & ACTIVE) != 0
    return wc.hist[:n, H_SHEAR:H_SHEAR + 3][act], wc.out[:n, O_FORCE:O_FORCE + 3][act]


# --------------------------------------------------------------------------------------------
# normal elastic impact
# --------------------------------------------------------------------------------------------
def test_normal_impact_duration_peak_overlap_restitution():
    """Two equal spheres, head on, no damping: a linear spring kn = E R between them makes a
    half period of the reduced-mass oscillator, t_c = pi sqrt(m_eff/kn), with peak overlap
    v_rel sqrt(m_eff/kn) and an elastic rebound (restitution 1)."""
    v0 = 0.5  # speed of each sphere [m/s]; approach speed v_rel = 2 v0
    gap = 0.2 * R
    b = SceneBuilder()
    m = b.add_material(Material(E, 0.3, 0.5, RHO))
    b.add_sphere((-R - gap / 2, 0, 0), R, m, velocity=(v0, 0, 0))
    b.add_sphere((R + gap / 2, 0, 0), R, m, velocity=(-v0, 0, 0))
    scene = b.build()
    # dt = 0.01 r sqrt(rho/E): ~455 steps per contact, so the sampled peak and the
    # interpolated zero crossings are exact to ~1e-5 and leapfrog's phase error
    # ((w dt)^2 / 24 ~ 2e-6) is far inside the 1 % tolerance.
    sim = Simulation(scene, timestep_factor=0.01, damping=0.0, sort_interval=0, threads=1)
    kn = E * R  # 2 E R1 R2 / (R1 + R2)
    m_eff = sphere_mass() / 2.0
    t_contact = np.pi * np.sqrt(m_eff / kn)
    peak = 2.0 * v0 * np.sqrt(m_eff / kn)

    def overlap():
        return 2.0 * R - np.linalg.norm(scene.bodies.pos[1] - scene.bodies.pos[0])

    v_rel_before = scene.bodies.vel[1, 0] - scene.bodies.vel[0, 0]
    n_steps = int((gap / (2 * v0) + 1.3 * t_contact) / sim.dt)
    ts = [0.0]
    ov = [overlap()]
    contacts = []
    for _ in range(n_steps):
        sim.run(1)
        ts.append(sim.time)
        ov.append(overlap())
        contacts.append(sim.n_contacts()[0])
    ts = np.array(ts)
    ov = np.array(ov)
    inside = np.nonzero(ov >= 0.0)[0]
    i0, i1 = inside[0], inside[-1]
    assert i1 < len(ov) - 1, "the spheres did not separate"
    assert np.all(ov[i0:i1 + 1] >= 0.0), "a single contact expected"
    assert max(contacts) == 1 and contacts[-1] == 0

    def crossing(i_out, i_in):  # linear interpolation of overlap = 0 between two samples
        return ts[i_out] + (ts[i_in] - ts[i_out]) * (-ov[i_out]) / (ov[i_in] - ov[i_out])

    duration = crossing(i1 + 1, i1) - crossing(i0 - 1, i0)
    assert duration == pytest.approx(t_contact, rel=1e-2)
    assert ov.max() == pytest.approx(peak, rel=1e-2)
    v_rel_after = scene.bodies.vel[1, 0] - scene.bodies.vel[0, 0]
    # a linear elastic spring without damping conserves energy; the discrete switch-on/off of
    # the force costs O(dt/t_c) ~ 1e-5, well inside 1e-3
    assert abs(v_rel_after) / abs(v_rel_before) == pytest.approx(1.0, abs=1e-3)
    assert v_rel_after > 0.0  # separating
    # the spheres exchange momentum only along the line of centres
    assert np.all(scene.bodies.vel[:, 1:] == 0.0)


# --------------------------------------------------------------------------------------------
# static overlap on a floor
# --------------------------------------------------------------------------------------------
def test_sphere_resting_on_floor_overlap():
    """A damped sphere settles on the floor of a box with overlap m g / kn, where the wall
    side of the contact has reference radius 2R: kn = 2 (2ER)(ER) / (3ER) = (4/3) E R."""
    b = SceneBuilder()
    m = b.add_material(Material(E, 0.3, 0.5, RHO))
    b.add_box((0, 0, 0), (0.1, 0.1, 0.1), m)
    sid = b.add_sphere((0.05, 0.05, R), R, m)
    scene = b.build()
    sim = Simulation(scene, gravity=(0, 0, -G), damping=0.8, threads=1)
    sim.run(5000)  # ~45 periods sqrt(m/kn) 2 pi; damping 0.8 kills the bounce in a few
    i = scene.body_order()[sid]
    kn = 4.0 / 3.0 * E * R
    expected = sphere_mass() * G / kn
    overlap = R - scene.bodies.pos[i, 2]
    # the settled state is the exact spring equilibrium; 0.5 % covers any remaining ring-down
    assert overlap == pytest.approx(expected, rel=5e-3)
    assert sim.n_contacts()[:2] == (0, 1)  # the floor only, no side wall
    assert np.linalg.norm(scene.bodies.vel[i]) < 1e-6 * G * sim.time
    fs, f = active_wall_forces(scene)
    assert f[0, 2] == pytest.approx(sphere_mass() * G, rel=5e-3)


# --------------------------------------------------------------------------------------------
# free fall and Cundall damping of gravity
# --------------------------------------------------------------------------------------------
@pytest.mark.parametrize("damping, damp_gravity, factor", [
    (0.2, True, 0.8),  # Yade: gravity is damped with the contact forces, a = (1 - 0.2) g
    (0.0, True, 1.0),
    (0.2, False, 1.0),  # gravity added after damping: free fall is undamped
])
def test_free_fall_velocity(damping, damp_gravity, factor):
    b = SceneBuilder()
    m = b.add_material(Material(E, 0.3, 0.5, RHO))
    sid = b.add_sphere((0, 0, 1.0), R, m)
    scene = b.build()
    sim = Simulation(scene, gravity=(0, 0, -G), damping=damping, damp_gravity=damp_gravity,
                     threads=1)
    n = 3000
    z0 = scene.bodies.pos[sid, 2]
    sim.run(n)
    i = scene.body_order()[sid]
    dt = sim.dt
    # leapfrog: v_k = -f g k dt, x_n = x_0 + dt sum_{k=1..n} v_k; only summation round-off
    # (n eps ~ 1e-12) separates the engine from these sums
    assert scene.bodies.vel[i, 2] == pytest.approx(-factor * G * n * dt, rel=1e-12)
    assert scene.bodies.pos[i, 2] - z0 == pytest.approx(
        -factor * G * dt * dt * n * (n + 1) / 2.0, rel=1e-11)
    assert np.all(scene.bodies.vel[i, :2] == 0.0)
    assert sum(sim.n_contacts()) == 0


# --------------------------------------------------------------------------------------------
# inclined wall: rolling, sticking, Coulomb sliding
# --------------------------------------------------------------------------------------------
def incline_scene(theta, phi, shape, damping, sort_interval=0):
    """A body resting on the plane through the origin with normal tilted by ``theta`` about
    y, under vertical gravity, started at its static overlap and at rest.

    Shapes: ``sphere``; ``triangle``, three spheres at the corners of an equilateral triangle
    of side 4R lying flat on the plane, apex pointing downhill (symmetric about the fall line,
    so no yaw; the friction moment mu R is smaller than the inradius 1.15 R, so no tipping);
    ``dumbbell``, two spheres 4R apart along the fall line. A flat clump touching the plane
    with all members cannot roll: any rotation but a yaw lifts a member.

    Returns ``(scene, sim, body id, plane normal, downhill unit vector, member count)``.
    """
    n = np.array([-np.sin(theta), 0.0, np.cos(theta)])  # plane normal
    down = np.array([-np.cos(theta), 0.0, -np.sin(theta)])  # downhill direction in the plane
    e2 = np.array([0.0, 1.0, 0.0])
    if shape == "triangle":
        rc = 4.0 * R / np.sqrt(3.0)
        loc = [rc * np.array([np.cos(a), np.sin(a)]) for a in (0, 2 * np.pi / 3, 4 * np.pi / 3)]
    elif shape == "dumbbell":
        loc = [np.array([2.0 * R, 0.0]), np.array([-2.0 * R, 0.0])]
    else:
        loc = [np.zeros(2)]
    k = len(loc)
    kn = 4.0 / 3.0 * E * R
    un0 = sphere_mass() * G * np.cos(theta) / kn  # mean static overlap per member
    centers = [(R - un0) * n + p[0] * down + p[1] * e2 for p in loc]
    b = SceneBuilder()
    m = b.add_material(Material(E, 0.3, phi, RHO))
    b.add_wall((0, 0, 0), n, m)
    if k == 1:
        bid = b.add_sphere(centers[0], R, m)
    else:
        bid = b.add_clump(centers, [R] * k, m)
    scene = b.build()
    sim = Simulation(scene, gravity=(0, 0, -G), damping=damping, sort_interval=sort_interval,
                     threads=1)
    return scene, sim, bid, n, down, k


def incline_run(theta, phi, shape, damping, n_steps):
    """Runs :func:`incline_scene` step by step, checking the Coulomb cap at every step."""
    scene, sim, bid, n, down, k = incline_scene(theta, phi, shape, damping)
    e2 = np.array([0.0, 1.0, 0.0])
    x0 = scene.bodies.pos[bid].copy()
    tan_phi = np.tan(phi)
    ts, vs, ws = [], [], []
    worst = 0.0
    for _ in range(n_steps):
        sim.run(1)
        fs, f = active_wall_forces(scene)
        fn = f @ n  # out = Fn n + Fs on the sphere, Fs tangent to the plane
        assert len(fn) > 0, "the body lost contact with the plane"
        assert np.all(fn > 0.0)
        # Coulomb: |Fs| <= tan(phi) Fn at every contact and every step; 1e-9 is round-off
        ratio = np.linalg.norm(fs, axis=1) / (tan_phi * fn)
        assert np.all(ratio <= 1.0 + 1e-9), f"Coulomb cap exceeded: {ratio.max()!r}"
        worst = max(worst, ratio.max())
        ts.append(sim.time)
        vs.append(scene.bodies.vel[bid] @ down)
        ws.append(scene.bodies.angvel[bid] @ e2)
    return dict(t=np.array(ts), v=np.array(vs), w=np.array(ws), worst=worst, scene=scene,
                sim=sim, disp=scene.bodies.pos[bid] - x0, bid=bid, n=n, down=down, k=k)


def fitted_acceleration(res):
    """Slope of the downhill velocity over the second half of the run (the elastic
    ring-down of the start averages out over tens of periods)."""
    h = len(res["t"]) // 2
    return np.polyfit(res["t"][h:], res["v"][h:], 1)[0]


def test_sphere_rolls_down_incline_without_slip():
    """No rolling resistance in CundallStrack: a free sphere on an incline never sticks, it
    rolls. With tan(theta) < 7/2 tan(phi) friction allows rolling without slip:
    a = (5/7) g sin(theta), w = -v/R about y."""
    theta, phi = np.radians(20), np.radians(30)
    res = incline_run(theta, phi, "sphere", 0.0, 4000)
    a = fitted_acceleration(res)
    # the only deviations are the ring-down of the shear spring (zero mean) and the
    # lever arm R - un/2 (un/R ~ 1e-4): 0.5 % is generous
    assert a == pytest.approx(5.0 / 7.0 * G * np.sin(theta), rel=5e-3)
    # no slip on average: the contact-point velocity v + w R (w about +y is negative when
    # rolling downhill along -x) is a small oscillation around 0
    h = len(res["t"]) // 2
    slip = res["v"][h:] + res["w"][h:] * R
    assert abs(slip.mean()) < 0.01 * abs(res["v"][-1])
    assert res["worst"] < 1.0  # friction never saturated


def test_sphere_slips_on_steep_incline():
    """tan(theta) > 7/2 tan(phi): the sphere slides while spinning up, a = g (sin - tan(phi)
    cos) and angular acceleration 5 tan(phi) g cos(theta) / (2 R)."""
    theta, phi = np.radians(40), np.radians(10)
    res = incline_run(theta, phi, "sphere", 0.0, 4000)
    a = fitted_acceleration(res)
    # sliding contact: the friction force is exactly tan(phi) Fn, and Fn averages to
    # m g cos(theta) over the normal ring-down: 0.5 %
    assert a == pytest.approx(G * (np.sin(theta) - np.tan(phi) * np.cos(theta)), rel=5e-3)
    h = len(res["t"]) // 2
    alpha = -np.polyfit(res["t"][h:], res["w"][h:], 1)[0]
    assert alpha == pytest.approx(5.0 * np.tan(phi) * G * np.cos(theta) / (2.0 * R), rel=5e-3)
    assert res["worst"] == pytest.approx(1.0, abs=1e-9)  # saturated


@pytest.mark.parametrize("shape", ["triangle", "dumbbell"])
def test_clump_slides_with_coulomb_acceleration(shape):
    """A flat clump on a plane steeper than its friction angle slides (it cannot roll) with
    a = g (sin(theta) - tan(phi) cos(theta))."""
    theta, phi = np.radians(30), np.radians(20)
    res = incline_run(theta, phi, shape, 0.0, 3000)
    a = fitted_acceleration(res)
    # every contact slides at the cap and the normal forces sum to m g cos(theta) on average:
    # the fit is exact to the ring-down of the normal springs; 0.5 %
    assert a == pytest.approx(G * (np.sin(theta) - np.tan(phi) * np.cos(theta)), rel=5e-3)
    assert res["worst"] == pytest.approx(1.0, abs=1e-9)
    # translation only: the clump neither rolls nor tips
    w = res["scene"].bodies.angvel[res["bid"]]
    assert np.linalg.norm(w) * R < 0.01 * abs(res["v"][-1])
    assert res["sim"].n_contacts()[:2] == (0, res["k"])


@pytest.mark.parametrize("shape", ["triangle", "dumbbell"])
def test_clump_sticks_below_friction_angle(shape):
    """tan(theta) < tan(phi): the damped clump comes to rest on the plane, held by elastic
    shear springs; at rest the contact forces balance gravity, sum Fs / sum Fn = tan(theta)."""
    theta, phi = np.radians(20), np.radians(30)
    n_steps = 4000
    res = incline_run(theta, phi, shape, 0.3, n_steps)
    scene, sim, k = res["scene"], res["sim"], res["k"]
    mass = scene.bodies.mass[res["bid"]]
    # velocity scale if it slid: g sin(theta) t; at rest it is round-off of that
    assert np.linalg.norm(scene.bodies.vel[res["bid"]]) < 1e-6 * G * np.sin(theta) * sim.time
    # displacement bounded by the elastic shear deflection m g sin / (k ks), ks = 0.3 kn;
    # the undamped-start overshoot and transient micro-slip stay within 3 times that
    u_el = mass * G * np.sin(theta) / (k * 0.3 * 4.0 / 3.0 * E * R)
    assert abs(res["disp"] @ res["down"]) < 3.0 * u_el
    fs, f = active_wall_forces(scene)
    assert len(f) == k
    total = f.sum(axis=0)
    # static equilibrium; the slow shear-spring mode is still ringing down at ~1e-6 m g
    np.testing.assert_allclose(total, (0, 0, mass * G), atol=1e-5 * mass * G)
    n = res["n"]
    ratio = np.linalg.norm(total - (total @ n) * n) / (total @ n)
    assert ratio == pytest.approx(np.tan(theta), rel=5e-5)  # measured 5e-6 (ring-down)
    assert np.all(np.linalg.norm(fs, axis=1) < np.tan(phi) * (f @ n))  # strictly stuck


# --------------------------------------------------------------------------------------------
# shear spring increments (signs, stiffness, Yade's avoidGranularRatcheting factor)
# --------------------------------------------------------------------------------------------
def test_shear_spring_on_wall_accumulates_ks_v_dt_per_step():
    """A kinematic sphere sliding at constant overlap along a flat wall: the shear force
    grows by ks v dt every step, ks = (4/3) E nu R, against the motion (no frame rotation, no
    ratcheting factor with walls, as with Yade's facets). The mirror of the reference's run
    ("a facet translating +x under a fixed sphere: +ks v dt N along x")."""
    nu, un, v = 0.3, 1e-5, 0.01
    b = SceneBuilder()
    m = b.add_material(Material(E, nu, np.radians(60), RHO))
    b.add_wall((0, 0, 0), (0, 0, 1), m)
    b.add_sphere((0, 0, R - un), R, m, velocity=(v, 0, 0), dynamic=False)
    scene = b.build()
    sim = Simulation(scene, threads=1)
    ks = 4.0 / 3.0 * E * R * nu
    kn = 4.0 / 3.0 * E * R
    for n_steps in (1, 10, 100):
        sim.run(n_steps - sim.iteration)
        fs, f = active_wall_forces(scene)
        # Yade's Fs = -ks u_s, u_s = v dt N the sphere's (body 2's) slip on the wall; the
        # sphere receives +Fn n + Fs. One increment per force evaluation; a sum of N equal
        # increments against its closed form: round-off only
        expected = -ks * v * sim.dt * n_steps
        np.testing.assert_allclose(fs[0], (expected, 0, 0), rtol=1e-12, atol=1e-20)
        np.testing.assert_allclose(f[0], (expected, 0, kn * un), rtol=1e-12, atol=1e-20)


def test_pair_shear_increment_has_ratcheting_factor_and_drags_partner():
    """First step of a sphere pair touching with overlap un while B slides past A along +y:
    Yade's incident velocity alpha (v_B - v_A), alpha = (R1+R2)/(R1+R2-un), gives
    Fs = -ks alpha v dt y and the force on A is (-kn un, +ks alpha v dt, 0): A is pushed away
    from B and dragged along with it."""
    nu, un, v = 0.3, 0.04 * R, 0.01
    b = SceneBuilder()
    m = b.add_material(Material(E, nu, np.radians(60), RHO))
    a_id = b.add_sphere((0, 0, 0), R, m, dynamic=False)
    b.add_sphere((2 * R - un, 0, 0), R, m, velocity=(0, v, 0), dynamic=False)
    scene = b.build()
    sim = Simulation(scene, threads=1)
    sim.run(1)
    kn, ks = E * R, E * R * nu
    alpha = 2 * R / (2 * R - un)  # 1.02: a 2 % effect, resolved here to 1e-12
    f = scene.bodies.force[scene.body_order()[a_id]]
    np.testing.assert_allclose(f, (-kn * un, ks * alpha * v * sim.dt, 0), rtol=1e-12, atol=0)


# --------------------------------------------------------------------------------------------
# shear history across neighbour-list rebuilds
# --------------------------------------------------------------------------------------------
def sheared_pair(sort_interval):
    """Sphere A fixed, sphere B (prescribed velocity, not integrated) sliding past it along
    +y, plus a far fixed sphere C at the origin that pins the cell grid. With a skin of 0.3 R
    (the bodies are slow: none gets more) the cell size is h = 2.3 R; A sits in cell (1, 0) and B starts in (0, 0), then crosses into (0, 1) after
    0.05 R: Morton keys B < A before, A < B after, so a spatial sort at a later rebuild swaps
    the pair's (a, b) roles, which flips the sign of its vector history."""
    b = SceneBuilder()
    m = b.add_material(Material(E, 0.1, 0.5, RHO))
    v = 0.05  # [m/s]
    a_id = b.add_sphere((3.66 * R, 2.2 * R, 0), R, m, dynamic=False)
    b_id = b.add_sphere((1.70 * R, 2.25 * R, 0), R, m, velocity=(0, v, 0), dynamic=False)
    b.add_sphere((0, 0, 0), R, m, dynamic=False)
    scene = b.build()
    sim = Simulation(scene, damping=0.0, sort_interval=sort_interval, threads=1, skin=0.3 * R)
    return scene, sim, a_id, b_id


def force_on(scene, body_id):
    return scene.bodies.force[scene.body_order()[body_id]].copy()


@pytest.mark.parametrize("sort_interval", [0, 1])
def test_shear_history_survives_forced_rebuild(sort_interval):
    twin, twin_sim, a_id, b_id = sheared_pair(sort_interval)
    scene, sim, _, _ = sheared_pair(sort_interval)
    v = 0.05
    steps_to_cross = int(0.08 * R / v / sim.dt)  # B is 0.03 R inside cell row 1, A still below
    twin_sim.run(steps_to_cross)
    sim.run(steps_to_cross)
    assert sim.rebuilds == twin_sim.rebuilds == 1  # B moved less than skin/2 = 0.15 R so far
    f_before = force_on(scene, a_id)
    order_before = scene.body_order()[[a_id, b_id]]
    sim.request_rebuild()
    forces, twin_forces = [], []
    for _ in range(int(0.2 * R / v / sim.dt)):  # on through natural rebuilds as well
        sim.run(1)
        twin_sim.run(1)
        assert sim.n_contacts()[:2] == twin_sim.n_contacts()[:2] == (1, 0)
        forces.append(force_on(scene, a_id))
        twin_forces.append(force_on(twin, a_id))
    forces = np.array(forces)
    twin_forces = np.array(twin_forces)
    # the twin rebuilt naturally (B moved skin/2) as well: history survives those too
    assert twin_sim.rebuilds >= 2 and sim.rebuilds == twin_sim.rebuilds + 1
    if sort_interval:
        # the premise: the forced rebuild re-sorted and swapped A and B
        order_after = scene.body_order()[[a_id, b_id]]
        assert (order_before[0] < order_before[1]) != (order_after[0] < order_after[1])
    # the shear force is substantial (a reset history would be an O(1) change) ...
    sphere = scene.sphere_order()
    n = scene.spheres.pos[sphere[b_id]] - scene.spheres.pos[sphere[a_id]]
    n /= np.linalg.norm(n)
    shear = forces[-1] - (forces[-1] @ n) * n
    assert np.linalg.norm(shear) > 0.3 * np.linalg.norm(forces[-1])
    assert np.linalg.norm(forces[0] - f_before) < 0.01 * np.linalg.norm(f_before)
    # ... and continues exactly as in the twin without the forced rebuild: the bodies are
    # kinematic, so positions and velocities are identical and only the history could differ;
    # swapping a and b negates every vector exactly, so 1e-12 is pure round-off headroom
    np.testing.assert_allclose(forces, twin_forces, rtol=0,
                               atol=1e-12 * np.abs(twin_forces).max())


def test_wall_shear_history_survives_forced_rebuilds():
    """A clump stuck on an incline is held by the elastic shear springs of its wall
    contacts: forced rebuilds with spatial sorts must carry that history over unchanged
    (a lost history would let the clump slip by another elastic deflection)."""
    def stuck_clump():
        scene, sim, bid, *_ = incline_scene(np.radians(20), np.radians(30), "triangle", 0.3,
                                            sort_interval=1)
        return scene, sim, bid

    scene, sim, bid = stuck_clump()
    twin, twin_sim, _ = stuck_clump()
    sim.run(1000)
    twin_sim.run(1000)
    for _ in range(5):
        sim.request_rebuild()
        sim.run(200)
        twin_sim.run(200)
    assert sim.rebuilds == twin_sim.rebuilds + 5
    fs, _ = active_wall_forces(scene)
    assert len(fs) == 3 and np.all(np.linalg.norm(fs, axis=1) > 0.0)
    moved = np.linalg.norm(twin.bodies.pos[bid] - scene.bodies.pos[bid])
    # same arithmetic in both runs; 1e-12 of R is round-off headroom, an elastic slip after a
    # lost history would be ~1e-6 m = 1e-4 R
    assert moved < 1e-12 * R
    np.testing.assert_allclose(scene.bodies.force, twin.bodies.force, rtol=0,
                               atol=1e-12 * np.abs(twin.bodies.force).max())

"""Rigid clumps: mass properties of overlapping members and torque-free rotation.

References are independent of the engine: the union of two spheres is integrated with
scipy's adaptive quadrature over its axisymmetric cross-section, and free rigid-body rotation
is checked against its invariants and against Euler's equations solved by scipy.
"""
import numpy as np
import pytest
from scipy.integrate import quad, solve_ivp

from soilbin.engine import Material, SceneBuilder, Simulation
from soilbin.engine.massprops import clump_mass_properties, matrix_from_quaternion
from soilbin.engine.state import ASPHERICAL

RHO = 2600.0
E = 1e7


def union_of_two_spheres(r1, r2, dist, density):
    """Exact mass, COM position along the axis (sphere 1 at z = 0, sphere 2 at z = dist) and
    the principal inertia (axial, transverse about the COM) of the union of two spheres.

    Every cross-section z = const is a disc centred on the axis whose radius is the larger of
    the two spheres' sections: rho(z) = max(rho1, rho2)."""
    def rho2(z):
        a = r1 * r1 - z * z
        b = r2 * r2 - (z - dist) ** 2
        return max(a, b, 0.0)

    lo, hi = min(-r1, dist - r2), max(r1, dist + r2)
    # the two section radii are equal at this plane (kink of rho(z)): split the integrals
    z_eq = (r1 * r1 - r2 * r2 + dist * dist) / (2.0 * dist)
    points = [p for p in (z_eq, -r1, r1, dist - r2, dist + r2) if lo < p < hi]

    def integral(f):
        return quad(f, lo, hi, points=points, epsabs=0.0, epsrel=1e-11, limit=200)[0]

    vol = integral(lambda z: np.pi * rho2(z))
    zc = integral(lambda z: np.pi * rho2(z) * z) / vol
    i_axis = density * integral(lambda z: np.pi * rho2(z) ** 2 / 2.0)
    i_perp = density * integral(lambda z: np.pi * rho2(z) ** 2 / 4.0
                                + np.pi * rho2(z) * (z - zc) ** 2)
    return density * vol, zc, i_axis, i_perp


CASES = [
    # r1, r2, centre distance [m]
    (0.01, 0.01, 0.01),  # the equal pair of the Yade reference (union 0.0070686 kg at 1000)
    (0.01, 0.006, 0.011),  # unequal, overlapping
    (0.01, 0.004, 0.008),  # small member mostly inside the big one
]


@pytest.mark.parametrize("r1, r2, dist", CASES)
def test_union_mass_and_inertia_of_overlapping_pair(r1, r2, dist):
    mass, zc, i_axis, i_perp = union_of_two_spheres(r1, r2, dist, RHO)
    # an arbitrary axis direction and origin, so no coordinate alignment helps the engine
    axis = np.array([1.0, -2.0, 3.0]) / np.sqrt(14.0)
    origin = np.array([0.3, 0.1, -0.2])
    centers = np.array([origin, origin + dist * axis])
    radii = np.array([r1, r2])
    m_e, com_e, tensor = clump_mass_properties(radii, centers, RHO, "union")
    # tolerance 0.5 %, the brief's; the column integration is far better (see massprops)
    assert m_e == pytest.approx(mass, rel=5e-3)
    np.testing.assert_allclose(com_e, origin + zc * axis, rtol=0, atol=5e-3 * dist)
    moments, vectors = np.linalg.eigh(tensor)
    # the transverse pair is degenerate, the axial moment is the distinct one
    k_axis = int(np.argmax(np.abs(vectors.T @ axis)))
    assert abs(vectors[:, k_axis] @ axis) == pytest.approx(1.0, abs=1e-6)
    assert moments[k_axis] == pytest.approx(i_axis, rel=5e-3)
    for k in set(range(3)) - {k_axis}:
        assert moments[k] == pytest.approx(i_perp, rel=5e-3)

    # the same through the builder: a body at the COM with the principal moments
    b = SceneBuilder()
    mat = b.add_material(Material(E, 0.3, 0.5, RHO))
    bid = b.add_clump(centers, radii, mat)
    scene = b.build()
    assert scene.bodies.mass[bid] == pytest.approx(mass, rel=5e-3)
    np.testing.assert_allclose(scene.bodies.pos[bid], origin + zc * axis, atol=5e-3 * dist)
    np.testing.assert_allclose(np.sort(scene.bodies.inertia[bid]),
                               np.sort([i_axis, i_perp, i_perp]), rtol=5e-3)
    # the members sit where they were given (body frame + orientation reproduce them)
    np.testing.assert_allclose(scene.spheres.pos, centers, rtol=0, atol=1e-14)
    # a body that is a union of spheres of revolution: aspherical
    assert scene.bodies.flags[bid] & ASPHERICAL


def test_union_reference_matches_yade_run():
    """The quadrature reference against the number Yade printed for its grid run ([run] in
    the reference notes: exact union of two r = 0.01 spheres 0.01 apart, density 1000, is
    0.0070686 kg); 5 significant digits as printed."""
    mass, *_ = union_of_two_spheres(0.01, 0.01, 0.01, 1000.0)
    assert mass == pytest.approx(0.0070686, rel=1e-5)
    # closed form: two spheres minus the double-counted lens, 2 V - pi h^2 (3r - h) / 3 * 2
    h = 0.01 - 0.005
    lens = 2.0 * np.pi * h * h * (3 * 0.01 - h) / 3.0
    assert mass == pytest.approx(1000.0 * (2 * 4.0 / 3.0 * np.pi * 1e-6 - lens), rel=1e-12)


@pytest.mark.parametrize("r1, r2, dist", CASES)
def test_yade_mass_rule_counts_overlap_twice(r1, r2, dist):
    """Yade's Clump::updateProperties without discretisation: the members' masses and
    inertias (2/5 m r^2, moved by the parallel-axis theorem) are summed."""
    m1 = RHO * 4.0 / 3.0 * np.pi * r1**3
    m2 = RHO * 4.0 / 3.0 * np.pi * r2**3
    zc = m2 * dist / (m1 + m2)
    i_axis = 0.4 * (m1 * r1**2 + m2 * r2**2)
    i_perp = i_axis + m1 * zc**2 + m2 * (dist - zc) ** 2
    centers = np.array([[0.0, 0.0, 0.0], [dist, 0.0, 0.0]])
    b = SceneBuilder()
    mat = b.add_material(Material(E, 0.3, 0.5, RHO))
    bid = b.add_clump(centers, [r1, r2], mat, mass_rule="yade")
    scene = b.build()
    # closed form against the engine's sums: round-off only
    assert scene.bodies.mass[bid] == pytest.approx(m1 + m2, rel=1e-12)
    np.testing.assert_allclose(scene.bodies.pos[bid], (zc, 0, 0), rtol=0, atol=1e-15)
    np.testing.assert_allclose(np.sort(scene.bodies.inertia[bid]),
                               np.sort([i_axis, i_perp, i_perp]), rtol=1e-10)
    union_mass = union_of_two_spheres(r1, r2, dist, RHO)[0]
    assert scene.bodies.mass[bid] > union_mass * (1 + 1e-3)  # overlap counted twice


# --------------------------------------------------------------------------------------------
# torque-free rotation of an aspherical clump
# --------------------------------------------------------------------------------------------
# Yade's NewtonIntegrator::leapfrogAsphericalRotate (which the engine reproduces) evaluates the
# half-step body angular velocity with the rotation of time n, A(q_n) L_half / I, not A(q_half):
# the orientation update is first order, and the rotational energy drifts by about
# 0.03 (w dt)^2 N = 0.03 theta^2 / N after N steps and a total rotation theta (measured; the
# same scheme with A(q_half) stays at 1e-11). The invariant test therefore keeps theta ~ 0.3 rad
# in 10,000 steps; larger tumbles are checked against Euler's equations with the first-order
# tolerance and against a transcription of Yade's algorithm to round-off.
def spinning_clump(spin=1.0):
    """Three unequal, partly overlapping spheres (three distinct principal moments), spun
    about an axis that is not principal, at ``spin`` x (40, -25, 60) rad/s."""
    b = SceneBuilder()
    mat = b.add_material(Material(E, 0.3, 0.5, RHO))
    centers = [[0.0, 0.0, 0.0], [0.014, 0.002, 0.0], [0.003, 0.011, 0.006]]
    radii = [0.01, 0.007, 0.005]
    omega = spin * np.array([40.0, -25.0, 60.0])  # [rad/s]
    bid = b.add_clump(centers, radii, mat, angular_velocity=omega)
    scene = b.build()
    return scene, bid, omega


def body_frame_momentum(scene, bid):
    return matrix_from_quaternion(scene.bodies.quat[bid]).T @ scene.bodies.angmom[bid]


def test_torque_free_clump_conserves_momentum_and_energy():
    scene, bid, omega = spinning_clump(spin=0.05)
    inertia = scene.bodies.inertia[bid]
    assert len(set(np.round(inertia / inertia.max(), 6))) == 3, "need an asymmetric top"
    rot = matrix_from_quaternion(scene.bodies.quat[bid])
    w_body = rot.T @ omega
    assert np.max(np.abs(w_body)) < 0.95 * np.linalg.norm(w_body), "spin must not be principal"
    sim = Simulation(scene, damping=0.0, threads=1)
    l0 = scene.bodies.angmom[bid].copy()
    np.testing.assert_allclose(l0, rot @ (inertia * w_body), rtol=1e-14)
    e0 = 0.5 * np.sum(inertia * w_body**2)
    p0 = scene.bodies.pos[bid].copy()
    lb0 = body_frame_momentum(scene, bid)
    worst_e = 0.0
    for _ in range(100):
        sim.run(100)
        worst_e = max(worst_e, abs(sim.kinetic_energy() / e0 - 1.0))
    assert sim.iteration == 10_000
    # the body really tumbles: its body-frame angular momentum turns (by ~3 degrees)
    assert np.linalg.norm(body_frame_momentum(scene, bid) - lb0) > 0.03 * np.linalg.norm(lb0)
    # no torque: the leapfrog adds dt T = 0 to the world-frame L, exact up to round-off
    np.testing.assert_allclose(scene.bodies.angmom[bid], l0, rtol=1e-9, atol=0)
    # the brief's bound; Yade's scheme gives ~4e-7 here (see the note above)
    assert worst_e < 1e-6
    # a free body does not move its centre of mass
    np.testing.assert_array_equal(scene.bodies.pos[bid], p0)


def test_torque_free_clump_follows_euler_equations():
    """The body-frame angular momentum against Euler's equations, L_b' = L_b x (L_b / I)
    (world L constant), solved to 1e-12 by scipy: checks the orientation update (DotQ and
    frame conventions), not only invariants. A tumble of ~3 rad."""
    scene, bid, omega = spinning_clump()
    inertia = scene.bodies.inertia[bid]
    lb0 = body_frame_momentum(scene, bid)
    sim = Simulation(scene, damping=0.0, threads=1)
    n = 5000
    sim.run(n)
    lb_engine = body_frame_momentum(scene, bid)
    sol = solve_ivp(lambda _, lb: np.cross(lb, lb / inertia), (0.0, n * sim.dt), lb0,
                    method="DOP853", rtol=1e-12, atol=1e-14)
    lb_ref = sol.y[:, -1]
    theta = np.linalg.norm(omega) * sim.time
    assert theta > 3.0
    # the reference really moved: the body-frame L has turned by a large angle
    assert np.linalg.norm(lb_ref - lb0) > 0.5 * np.linalg.norm(lb0)
    # Yade's first-order update errs by at most ~ (w dt / 2) per radian turned:
    # theta w dt / 2 ~ 1e-3 (measured 3e-4); a wrong frame or sign convention gives O(0.5)
    err = np.linalg.norm(lb_engine - lb_ref) / np.linalg.norm(lb_ref)
    assert err < 1.0 * theta * np.linalg.norm(omega) * sim.dt


def _qmul(p, q):
    return np.array([
        p[0] * q[0] - p[1] * q[1] - p[2] * q[2] - p[3] * q[3],
        p[0] * q[1] + p[1] * q[0] + p[2] * q[3] - p[3] * q[2],
        p[0] * q[2] - p[1] * q[3] + p[2] * q[0] + p[3] * q[1],
        p[0] * q[3] + p[1] * q[2] - p[2] * q[1] + p[3] * q[0],
    ])


def yade_leapfrog_aspherical(q, angmom, torque, inertia, dt):
    """Transcription of Yade 2023.02a NewtonIntegrator::leapfrogAsphericalRotate (numpy)."""
    a = matrix_from_quaternion(q).T  # ori.conjugate().toRotationMatrix()
    l_n = angmom + dt / 2.0 * torque
    w_b_n = (a @ l_n) / inertia
    q_half = q + dt / 2.0 * 0.5 * _qmul(q, np.r_[0.0, w_b_n])  # DotQ = 1/2 q (0, w)
    angmom = angmom + dt * torque
    w_b_half = (a @ angmom) / inertia
    q = q + dt * 0.5 * _qmul(q_half, np.r_[0.0, w_b_half])
    uv = 2.0 * np.cross(q[1:], w_b_half)  # Eigen's q * v, q not yet normalised
    w = w_b_half + q[0] * uv + np.cross(q[1:], uv)
    return q / np.linalg.norm(q), angmom, w


def test_aspherical_rotation_reproduces_yade_algorithm():
    """10,000 steps of a fast tumble (~6 rad) against the transcription above: round-off."""
    scene, bid, omega = spinning_clump()
    inertia = scene.bodies.inertia[bid].copy()
    q = scene.bodies.quat[bid].copy()
    angmom = scene.bodies.angmom[bid].copy()
    sim = Simulation(scene, damping=0.0, threads=1)
    n = 10_000
    for _ in range(n):
        q, angmom, w = yade_leapfrog_aspherical(q, angmom, np.zeros(3), inertia, sim.dt)
    sim.run(n)
    # a different algorithm (A(q_half), exact exponential map, ...) differs by >= 1e-4 here;
    # two implementations of the same arithmetic differ by accumulated round-off, ~1e-14
    np.testing.assert_allclose(scene.bodies.quat[bid], q, rtol=0, atol=1e-11)
    np.testing.assert_allclose(scene.bodies.angvel[bid], w, rtol=0, atol=1e-11 * np.linalg.norm(w))

"""Contact dashpots (the viscous extension, engine/viscous.py) against the damped linear
oscillator, their energy against the kinetic energy they take, and the Coulomb limit."""
import math

import numpy as np
import pytest
from scipy.optimize import brentq

from soilbin.engine import Material, SceneBuilder, Simulation
from soilbin.engine.state import ACTIVE, H_VISCOUS_N, O_FORCE

E, R, RHO, G = 1e7, 0.01, 2600.0, 9.81


def clipped_restitution(beta):
    """Restitution of a linear spring-dashpot contact of damping ratio ``beta`` whose force
    may not pull: the contact ends when ``kn x + c x'`` reaches 0 (Schwager and Poschel's
    correction of ``exp(-pi beta / sqrt(1 - beta^2))``). Time in units of 1/omega."""
    wd = math.sqrt(1.0 - beta**2)

    def x(t):
        return math.exp(-beta * t) * math.sin(wd * t) / wd

    def v(t):
        return math.exp(-beta * t) * (math.cos(wd * t) - beta / wd * math.sin(wd * t))

    t_end = brentq(lambda t: x(t) + 2.0 * beta * v(t), 1e-9, math.pi / wd)
    return -v(t_end)


def head_on(beta, v0=0.5):
    """Two equal spheres meeting head on at 2 v0; returns (approach speed, separation speed,
    the energy readings before and after)."""
    b = SceneBuilder()
    m = b.add_material(Material(E, 0.3, 0.5, RHO, viscous_damping=beta))
    gap = 0.2 * R
    b.add_sphere((-R - gap / 2, 0, 0), R, m, velocity=(v0, 0, 0))
    b.add_sphere((R + gap / 2, 0, 0), R, m, velocity=(-v0, 0, 0))
    scene = b.build()
    # ~450 steps per contact (see test_contact_frictional): the dashpot reads velocities half a
    # step old, an error of order beta omega dt ~ 2e-3 in the restitution
    sim = Simulation(scene, timestep_factor=0.01, damping=0.0, sort_interval=0, threads=1)
    e0 = sim.energy()
    t_contact = math.pi * math.sqrt(scene.bodies.mass[0] / 2 / (E * R))
    sim.run(int((gap / (2 * v0) + 1.5 * t_contact) / sim.dt))
    assert sim.n_contacts()[0] == 0, "the spheres did not separate"
    v_out = scene.bodies.vel[1, 0] - scene.bodies.vel[0, 0]
    return 2 * v0, v_out, e0, sim.energy()


@pytest.mark.parametrize("beta", [0.05, 0.2, 0.5])
def test_head_on_restitution_is_the_damped_oscillator_s(beta):
    v_in, v_out, _, _ = head_on(beta)
    expected = clipped_restitution(beta)
    assert expected < 1.0
    assert v_out / v_in == pytest.approx(expected, rel=5e-3)
    # the classical value is farther: the no-tension rule matters and is the one implemented
    classical = math.exp(-math.pi * beta / math.sqrt(1 - beta**2))
    assert abs(v_out / v_in - expected) < abs(v_out / v_in - classical)


@pytest.mark.parametrize("beta", [0.05, 0.5])
def test_dashpot_dissipation_is_the_kinetic_energy_lost(beta):
    """After the rebound the springs are empty: the dashpots took all the kinetic energy
    lost. The dashpot's work is booked with the velocity half a step before the force, an
    error first order in dt: 3.5e-3 measured at ~450 steps per contact for beta 0.5 (7.0e-3
    at half as many steps, 1.7e-3 at twice as many), hence 5e-3."""
    _, _, e0, e = head_on(beta)
    lost = e0["kinetic"] - e["kinetic"]
    assert lost > 0.0
    assert e["viscous_dissipated"] == pytest.approx(lost, rel=5e-3)
    assert e["friction_dissipated"] == 0.0


def test_zero_damping_ratio_is_elastic():
    v_in, v_out, e0, e = head_on(0.0)
    # 5e-6 measured: the contact starts and ends inside a step
    assert v_out / v_in == pytest.approx(1.0, abs=1e-4)
    assert e["viscous_dissipated"] == 0.0


def test_sliding_is_governed_by_friction_with_dashpots():
    """A four-sphere block slides to rest on a floor with strongly damped contacts (beta 0.5):
    the shear force never exceeds tan(phi) times the elastic normal force, and the slide
    distance is Coulomb's v^2 / (2 mu g) (the shear dashpot has no room while the spring is
    at its cap; 1 % allowed for the first steps, before the spring saturates)."""
    phi = math.radians(30)
    b = SceneBuilder()
    m = b.add_material(Material(E, 0.3, phi, RHO, viscous_damping=0.5))
    b.add_wall((0, 0, 0), (0, 0, 1), m)
    b.add_clump([[x, y, R] for x in (-4 * R, 4 * R) for y in (-4 * R, 4 * R)], [R] * 4, m)
    scene = b.build()
    sim = Simulation(scene, gravity=(0, 0, -G), damping=0.8)
    sim.run(3000)
    sim.damping = 0.0
    v0 = 0.5
    scene.bodies.vel[0] = (v0, 0, 0)
    scene.spheres.vel[:] = scene.bodies.vel[scene.spheres.body]
    x0 = scene.bodies.pos[0, 0]
    worst = 0.0
    for _ in range(20_000):  # the block stops within ~6,000 steps
        if scene.bodies.vel[0, 0] <= 0:
            break
        sim.run(1)
        wc = scene.wall_contacts
        k = np.nonzero(wc.flags[:wc.n[0]] & ACTIVE)[0]
        f = wc.out[k, O_FORCE:O_FORCE + 3]
        fn_elastic = f[:, 2] - wc.hist[k, H_VISCOUS_N]
        ft = np.hypot(f[:, 0], f[:, 1])
        worst = max(worst, float(np.max(ft / (math.tan(phi) * fn_elastic))))
    assert scene.bodies.vel[0, 0] <= 0, "the block did not stop"
    assert worst <= 1.0 + 1e-9
    d = scene.bodies.pos[0, 0] - x0
    assert d == pytest.approx(v0**2 / (2 * math.tan(phi) * G), rel=1e-2)


@pytest.mark.parametrize("beta", [0.1, 0.6])
def test_dashpot_forces_are_cn_vn_and_cs_vt_at_first_touch(beta):
    """Two spheres of different sizes overlapping by 10 um, b moving against a along the normal
    and across it: after one step the force on a is the springs' plus ``cn v_n`` and
    ``cs v_t`` with ``c = 2 beta sqrt(m_eff k)`` (reduced mass, the pair's kn and ks), to
    round-off; friction is high so that the shear dashpot has room."""
    ra, rb = R, 0.7 * R
    b = SceneBuilder()
    m = b.add_material(Material(E, 0.3, math.radians(80), RHO, viscous_damping=beta))
    b.add_sphere((0, 0, 0), ra, m)
    v = (-0.02, 0.05, 0.0)  # b approaches (x) and slides (y)
    b.add_sphere((ra + rb - 1e-5, 0, 0), rb, m, velocity=v)
    scene = b.build()
    sim = Simulation(scene, timestep_factor=0.01, damping=0.0, sort_interval=0, threads=1)
    ma, mb = scene.bodies.mass
    m_eff = ma * mb / (ma + mb)
    kn = 2 * E * ra * E * rb / (E * ra + E * rb)
    ks = 0.3 * kn
    sim.run(1)
    k = np.nonzero(scene.pairs.flags[:scene.pairs.n[0]] & ACTIVE)[0]
    assert len(k) == 1
    f = scene.pairs.out[scene.pairs.out_row[k[0]], O_FORCE:O_FORCE + 3]
    if scene.spheres.body[scene.pairs.a[k[0]]] != 0:  # the force on the sphere at the origin
        f = -f
    un = ra + rb - (ra + rb - 1e-5)  # the overlap the force was computed at
    cn, cs = 2 * beta * math.sqrt(m_eff * kn), 2 * beta * math.sqrt(m_eff * ks)
    # the velocities at the force evaluation are the initial ones (t - dt/2 = 0 here);
    # on a: normal -(kn un + cn |v_n|) along x, shear from the spring (ks dt v_t, with the
    # ratcheting factor of the incident velocity) and the dashpot cs v_t, both along +y
    alpha = (ra + rb) / (ra + rb - un)
    assert f[0] == pytest.approx(-(kn * un + cn * abs(v[0])), rel=1e-9)
    assert f[1] == pytest.approx(ks * sim.dt * alpha * v[1] + cs * v[1], rel=1e-9)

"""Yade's scalar diagnostics: PWaveTimeStep() and unbalancedForce() (reference sections 4, 5)."""
import numpy as np
import pytest

from soilbin.engine import Material, SceneBuilder, Simulation

G = 9.81


def test_pwave_timestep_is_min_r_sqrt_rho_over_e():
    b = SceneBuilder()
    stiff = b.add_material(Material(1e9, 0.3, 0.5, 2000.0))
    soft = b.add_material(Material(1e6, 0.3, 0.5, 3000.0))
    b.add_sphere((0, 0, 0), 0.02, stiff)  # 0.02 sqrt(2000/1e9) = 2.83e-5 s: the minimum
    b.add_sphere((1, 0, 0), 0.005, soft)  # 0.005 sqrt(3000/1e6) = 2.74e-4 s
    b.add_clump([[2, 0, 0], [2.03, 0, 0]], [0.03, 0.025], stiff)  # members count too
    b.add_wall((0, 0, -1), (0, 0, 1), stiff)  # walls are ignored
    scene = b.build()
    sim = Simulation(scene, threads=1)
    expected = 0.02 * np.sqrt(2000.0 / 1e9)
    assert sim.pwave_timestep() == pytest.approx(expected, rel=1e-14)
    assert sim.dt == pytest.approx(0.1 * expected, rel=1e-14)  # default timestep_factor


def test_unbalanced_force_of_an_overlapping_pair_under_gravity():
    """Two spheres side by side overlapping by un, gravity -z. After one step the body
    forces are +-kn un along x, so |F_b + m_b g| = sqrt((kn un)^2 + (m g)^2) for each body,
    the mean contact force is kn un: unbalanced = sqrt(1 + (m g / (kn un))^2)."""
    E, rho, r, un = 1e7, 2600.0, 0.01, 1e-5
    b = SceneBuilder()
    m = b.add_material(Material(E, 0.3, 0.5, rho))
    b.add_sphere((0, 0, 0), r, m)
    b.add_sphere((2 * r - un, 0, 0), r, m)
    scene = b.build()
    sim = Simulation(scene, gravity=(0, 0, -G), threads=1)
    sim.run(1)
    kn = E * r
    mass = rho * 4.0 / 3.0 * np.pi * r**3
    # the force was computed at the initial positions: exact up to round-off in un
    assert sim.unbalanced_force() == pytest.approx(np.sqrt(1.0 + (mass * G / (kn * un)) ** 2),
                                                   rel=1e-9)


def test_unbalanced_force_ignores_fixed_bodies_and_vanishes_at_rest():
    """A sphere settled on a fixed sphere: only the dynamic body counts in the numerator,
    and at equilibrium F + m g = 0 so the ratio goes to 0."""
    E, rho, r = 1e7, 2600.0, 0.01
    b = SceneBuilder()
    m = b.add_material(Material(E, 0.3, 0.5, rho))
    b.add_sphere((0, 0, 0), r, m, dynamic=False)
    b.add_sphere((0, 0, 2 * r), r, m)
    scene = b.build()
    sim = Simulation(scene, gravity=(0, 0, -G), damping=0.8, threads=1)
    assert np.isnan(sim.unbalanced_force())  # no contact yet: NaN, as in Yade
    sim.run(5000)
    # settled: residual / m g is the ring-down, the fixed sphere's |F| = m g is excluded
    assert sim.unbalanced_force() < 1e-6


def test_relative_overlaps_of_pairs_placed_with_known_overlaps():
    """Separate pairs of spheres of random radii placed with random overlaps un (0 to 30 % of
    the smaller radius), no gravity: after one step (forces at the initial positions) every
    pair reports Fn / kn / min(R) = un / min(R); round-off only (un is a difference of
    centimetre lengths: 1e-9 relative is far above it)."""
    rng = np.random.default_rng(4)
    b = SceneBuilder()
    m = b.add_material(Material(2e5, 0.4, 0.5, 2600.0))
    n = 300
    r1, r2 = rng.uniform(0.01, 0.02, n), rng.uniform(0.01, 0.02, n)
    expected = rng.uniform(0.0, 0.3, n)
    for i in range(n):
        x = 0.1 * i  # pairs far apart: no other contact
        direction = rng.normal(size=3)
        direction /= np.linalg.norm(direction)
        gap = r1[i] + r2[i] - expected[i] * min(r1[i], r2[i])
        b.add_sphere((x, 0, 0), r1[i], m)
        b.add_sphere(np.array([x, 0, 0]) + gap * direction, r2[i], m)
    sim = Simulation(b.build(), threads=2)
    sim.run(1)
    pairs, walls, tool = sim.relative_overlaps()
    assert len(walls) == len(tool) == 0
    np.testing.assert_allclose(np.sort(pairs), np.sort(expected), rtol=1e-9, atol=1e-12)


@pytest.mark.parametrize("partner", ["wall", "tool"])
def test_a_sphere_resting_on_a_wall_or_the_tool_overlaps_by_m_g_over_kn(partner):
    """A sphere settled under gravity on a floor wall or on a fixed horizontal tool triangle
    carries its weight: Fn = m g, so the overlap relative to its radius is m g / (kn R) with
    kn = harmonic(E_partner 2R, E R) (the wall side counts 2R, as Yade does). Settled to an
    settled by local damping 0.8 over some 50 periods of the contact's oscillation, the force
    is m g to round-off (the unbalanced force does not count tool contacts, so the test runs a
    fixed number of steps)."""
    E, E_partner, rho, r = 2e5, 1e6, 2600.0, 0.015
    b = SceneBuilder()
    soil = b.add_material(Material(E, 0.4, 0.5, rho))
    other = b.add_material(Material(E_partner, 0.4, 0.5, rho))
    if partner == "wall":
        b.add_wall((0, 0, 0), (0, 0, 1), other)
    else:
        b.set_tool([[-0.1, -0.1, 0.0], [0.1, -0.1, 0.0], [0.0, 0.1, 0.0]], [[0, 1, 2]],
                   material=other)
    b.add_sphere((0, 0, r), r, soil)
    sim = Simulation(b.build(), gravity=(0, 0, -G), damping=0.8, threads=1)
    sim.run(5000)
    pairs, walls, tool = sim.relative_overlaps()
    found = walls if partner == "wall" else tool
    assert len(pairs) == 0 and len(found) == 1 and len(walls) + len(tool) == 1
    mass = rho * 4.0 / 3.0 * np.pi * r**3
    kn = 2.0 * (E_partner * 2 * r) * (E * r) / (E_partner * 2 * r + E * r)
    assert found[0] == pytest.approx(mass * G / (kn * r), rel=1e-7)

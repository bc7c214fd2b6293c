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

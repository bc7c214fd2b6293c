"""A falling two-sphere clump bouncing on the floor, against Yade 2023.02a.

The clump (two overlapping spheres, tilted, spinning) falls onto the floor of a box, hits it
with one member, rotates (Allen-Tildesley leapfrog of an aspherical body with Cundall damping
of the torque), hits with the other, bounces several times: 2,000 steps. The trajectory
(displacement of the centre of mass, velocity, angular velocity) and the contact force and
torque histories must agree to 1e-6 of their peak.

Clump mass: DESIGN sec. 3 gives clumps the mass and inertia of the *union* of their members
(overlaps counted once); Yade's default ``Clump::updateProperties`` (discretization 0) sums
the members, counting the lens twice. That is a deliberate difference (the union is the body
the template describes, and the paper's clumps of equal volume only keep the sphere's mass with
it), so parity needs Yade's rule switched on: ``mass_rule="yade"`` in the engine with Yade's
own mass. A further case shows the difference with the default rules (O(1) in the forces),
and that it is the mass rule alone: given the engine's union mass and inertia, Yade follows
the engine again, to the accuracy of the union's quadrature.
"""
import math

import numpy as np
import pytest

from parity_helpers import Phase, Recording, both, rel_err, run_engine, run_yade
from soilbin.engine import Material, SceneBuilder, Simulation

pytestmark = pytest.mark.yade

R = 0.01
STEPS = 2000
REC = Recording(every=1, bodies=(0,), contacts=True)


def clump_sim(mass_rule, damping=0.0):
    def make():
        b = SceneBuilder()
        m = b.add_material(Material(young=1e7, poisson=0.3, friction_angle=math.radians(25),
                                    density=2600.0))
        b.add_box((-0.1, -0.1, 0.0), (0.1, 0.1, 0.2), m)
        axis = np.array([np.cos(0.4), 0.3, np.sin(0.4)])
        axis /= np.linalg.norm(axis)
        c = np.array([0.0, 0.0, R + 0.6 * R * axis[2] + 2e-3])
        b.add_clump([c - 0.6 * R * axis, c + 0.6 * R * axis], [R, R], m,
                    velocity=(0.05, 0.0, -0.3), angular_velocity=(0.0, 3.0, 1.0),
                    mass_rule=mass_rule)
        return Simulation(b.build(), dt=4e-5, gravity=(0, 0, -9.81), damping=damping,
                          sort_interval=0, threads=1)
    return make


def trajectory_errors(engine, yade):
    y0 = yade.series["b0_pos"][0]
    return dict(
        pos=rel_err(engine["b0_pos"] - y0, yade.series["b0_pos"] - y0),
        vel=rel_err(engine["b0_vel"], yade.series["b0_vel"]),
        angvel=rel_err(engine["b0_angvel"], yade.series["b0_angvel"]),
        force=rel_err(engine["b0_force"], yade.series["b0_force"]),
        torque=rel_err(engine["b0_torque"], yade.series["b0_torque"]))


def test_falling_clump_bounces_like_yade_with_yade_mass_rule(yade_dir):
    """No local damping (the tool pass's setting): the whole 2,000-step trajectory to 1e-6."""
    engine, yade, sim = both(clump_sim("yade"), [Phase(STEPS)], REC, yade_dir, clump_mass="yade")
    impacts = np.count_nonzero(np.diff((yade.series["contacts"] > 0).astype(int)) == 1)
    assert impacts >= 2, "the clump should hit the floor more than once"
    assert np.abs(yade.series["b0_angvel"]).max() > 1.0
    errs = trajectory_errors(engine, yade)
    print(f"\nPARITY falling clump (mass_rule=yade, damping 0, {STEPS} steps, {impacts} "
          "impacts): " + ", ".join(f"{k}={v:.3g}" for k, v in errs.items()))
    np.testing.assert_array_equal(engine["contacts"], yade.series["contacts"])
    assert max(errs.values()) < 1e-6, errs


def test_falling_clump_with_local_damping(yade_dir):
    """Local damping 0.2 (Cundall damping of the clump's torque, first order, and of its
    acceleration): 1e-6 over the first 1,000 steps (two impacts), and 1e-4 over 2,000.

    Why not 1e-6 to the end: both compute in double (Yade 2023.02a's Debian build has 15
    digits), but not always in the same order of operations; at an impact the overlap ``R - distance`` cancels ~5 digits, so the two differ by
    ~1e-11 right after the first impact, and a rotating clump bouncing on its two members
    amplifies a perturbation by ~1e5 over 2,000 damped steps (measured here on the engine
    alone: a 1e-17 m shift of the start grows that much). A wrong damping rule would differ
    by O(lambda) = 0.2 at once."""
    engine, yade, sim = both(clump_sim("yade", damping=0.2), [Phase(STEPS)], REC, yade_dir,
                             clump_mass="yade")
    head = 1000
    early = trajectory_errors({k: v[:head] for k, v in engine.items()},
                              type(yade)(meta=yade.meta,
                                         series={k: v[:head] for k, v in yade.series.items()}))
    errs = trajectory_errors(engine, yade)
    runs = []
    for eps in (0.0, 1e-17):
        s = clump_sim("yade", damping=0.2)()
        s.scene.bodies.pos[0, 2] += eps
        s.scene.spheres.pos[:, 2] += eps
        runs.append(run_engine(s, [Phase(STEPS)], REC)[0])
    growth = rel_err(runs[1]["b0_angvel"], runs[0]["b0_angvel"]) / (1e-17 / R)
    print(f"\nPARITY falling clump (mass_rule=yade, damping 0.2): first {head} steps "
          + ", ".join(f"{k}={v:.3g}" for k, v in early.items()) + f"; {STEPS} steps "
          + ", ".join(f"{k}={v:.3g}" for k, v in errs.items())
          + f"; engine-only amplification of a 1e-17 m shift: {growth:.3g}")
    assert max(early.values()) < 1e-6, early
    assert max(errs.values()) < 1e-4, errs
    assert growth > 1e4


def test_union_mass_is_a_deliberate_difference(tmp_path):
    """Engine default (union) against Yade's default (sum): the mass differs by the lens
    counted twice and the bounce differs visibly; with Yade given the union mass and inertia
    the trajectories agree to 1e-4 (6e-5 measured: the engine integrates the union's centre
    and axes numerically, about 1e-6 r off the exact ones)."""
    make = clump_sim("union")
    sim = make()
    y_default = run_yade(sim.scene, sim, [Phase(STEPS, dump=True, name="end")], REC,
                         tmp_path / "yade_default", clump_mass="yade")
    engine, _ = run_engine(sim, [Phase(STEPS, dump=True, name="end")], REC)
    sum_mass = 2 * 2600.0 * 4 / 3 * math.pi * R**3
    union_mass = float(sim.scene.bodies.mass[0])
    yade_mass = float(y_default.dumps["end"]["bodies"][0, 7])
    assert yade_mass == pytest.approx(sum_mass, rel=1e-12)
    assert union_mass < 0.9 * sum_mass  # the lens of two spheres 1.2 R apart
    diff = trajectory_errors(engine, y_default)
    assert diff["pos"] > 1e-3, "the mass rules should give visibly different bounces"
    sim2 = make()
    y_engine = run_yade(sim2.scene, sim2, [Phase(STEPS)], REC, tmp_path / "yade_union",
                        clump_mass="engine")
    engine2, _ = run_engine(sim2, [Phase(STEPS)], REC)
    same = trajectory_errors(engine2, y_engine)
    # agreement limited by the union's quadrature (centre and axes ~1e-6 r off the exact
    # ones: 2e-6 after the first impact, ~6e-5 after the second): far below the O(1)
    # difference of the default rules
    print(f"\nPARITY clump mass rule: union/sum mass {union_mass / sum_mass:.4f}; default rules "
          f"differ by " + ", ".join(f"{k}={v:.3g}" for k, v in diff.items())
          + "; Yade given the union mass: " + ", ".join(f"{k}={v:.3g}" for k, v in same.items()))
    assert max(same.values()) < 1e-4, same

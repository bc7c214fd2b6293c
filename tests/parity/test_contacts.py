"""Single contacts, step by step, against Yade 2023.02a: force and moment histories to 1e-6.

Each scene is one contact loaded kinematically (bodies with ``dynamic=False`` move with their
prescribed velocity and spin, Yade's ``blockedDOFs='xyzXYZ'`` with ``state.vel``/``angVel``)
or, where the integrator matters too, a dynamic sphere. Unequal radii and materials are used
where they change a combination rule. What is compared, every step: the contact force and
torque on every body (Yade's ``O.forces.f/t`` after Newton, the engine's ``bodies.force`` and
``torque``: they include lever arms and the rolling/twisting moments), positions and
velocities of dynamic bodies, the number of contacts and of intact bonds.

Tolerance 1e-6 of the history's peak (``rel_err``): both codes evaluate the same formulas in
nearly the same order, both in double precision, so the histories differ by accumulated
round-off (~1e-13 here), far below 1e-6; a wrong rule (a
factor, a sign, a missed rotation of the shear spring, a step of delay) shows as 1e-3 or more.
"""
import math

import numpy as np
import pytest

from parity_helpers import Phase, Recording, both, rel_err
from soilbin.engine import Material, SceneBuilder, Simulation

pytestmark = pytest.mark.yade

TOL = 1e-6
E, NU, RHO = 1e7, 0.3, 2600.0
R = 0.01
DT = 1e-5

MEASURED = {}  # case -> measured differences (printed by the last test of the module)


def frict(**kw):
    base = dict(young=E, poisson=NU, friction_angle=math.radians(30.0), density=RHO)
    base.update(kw)
    return Material(**base)


def coh(**kw):
    base = dict(young=E, poisson=NU, friction_angle=math.radians(30.0), density=RHO,
                kind="cohfrict", normal_cohesion=1e5, shear_cohesion=1e5)
    base.update(kw)
    return Material(**base)


def pair_sim(mat_a, mat_b, r_b, distance, vel_b=(0, 0, 0), angvel_a=(0, 0, 0),
             angvel_b=(0, 0, 0), dynamic_b=False, **sim_kw):
    """Sphere a (radius R) at the origin, sphere b (radius r_b) at (distance, 0, 0)."""
    def make():
        b = SceneBuilder()
        ma = b.add_material(mat_a)
        mb = b.add_material(mat_b) if mat_b is not None else ma
        b.add_sphere((0, 0, 0), R, ma, angular_velocity=angvel_a, dynamic=False)
        b.add_sphere((distance, 0, 0), r_b, mb, velocity=vel_b, angular_velocity=angvel_b,
                     dynamic=dynamic_b)
        return Simulation(b.build(), dt=DT, damping=sim_kw.pop("damping", 0.0), sort_interval=0,
                          threads=1, **sim_kw)
    return make


REC = Recording(every=1, bodies=(0, 1), contacts=True)


def check_histories(case, engine, yade, bodies=(0, 1), dynamic=(), extra=None):
    """Compare force/torque of ``bodies`` (and pos/vel of ``dynamic`` bodies) and the
    contact and bond counts; store the measured errors under ``case``."""
    assert len(engine["step"]) == len(yade.series["step"]) and np.all(
        engine["step"] == yade.series["step"])
    errs = {}
    for bid in bodies:
        for q in ("force", "torque"):
            errs[f"b{bid}.{q}"] = rel_err(engine[f"b{bid}_{q}"], yade.series[f"b{bid}_{q}"])
    for bid in dynamic:
        for q in ("pos", "vel", "angvel"):
            y = yade.series[f"b{bid}_{q}"]
            e = engine[f"b{bid}_{q}"]
            ref = y - y[0] if q == "pos" else y  # displacement, not the absolute position
            errs[f"b{bid}.{q}"] = rel_err(e - y[0] if q == "pos" else e, ref)
    MEASURED[case] = dict(max_rel_err=max(errs.values()), steps=int(len(engine["step"])),
                          **(extra or {}))
    np.testing.assert_array_equal(engine["contacts"], yade.series["contacts"],
                                  err_msg=f"{case}: contact counts differ")
    np.testing.assert_array_equal(engine["bonds"], yade.series["bonds"],
                                  err_msg=f"{case}: bond counts differ")
    worst = max(errs, key=errs.get)
    assert errs[worst] < TOL, f"{case}: {worst} differs from Yade by {errs[worst]:.3g} " \
                              f"(all: {errs})"
    return errs


def test_sphere_sphere_normal_loading(yade_dir):
    """Unequal radii and moduli approach head-on: the contact forms mid-run (un >= 0) and
    loads linearly with Kn = 2 Ea Ra Eb Rb / (Ea Ra + Eb Rb); oblique approach so that the
    normal turns slightly and a shear spring builds too."""
    r_b = 0.015
    make = pair_sim(frict(), frict(young=3e7, poisson=0.2), r_b, R + r_b + 2e-6,
                    vel_b=(-0.02, 0.003, 0.0))
    engine, yade, _ = both(make, [Phase(400)], REC, yade_dir)
    assert yade.series["contacts"].max() == 1 and yade.series["contacts"][0] == 0
    check_histories("sphere-sphere normal loading", engine, yade)


def test_shear_with_rotation_of_the_contact_frame(yade_dir):
    """b slides sideways along y and both spheres spin (a about the normal: twist of the
    frame; b about z: rolling adds to the shear increment): the shear spring is carried by
    ScGeom::rotate's first-order rotation every step. High friction: no sliding."""
    make = pair_sim(frict(friction_angle=1.3), None, R, 2 * R - 2e-5, vel_b=(0, 0.05, 0),
                    angvel_a=(3.0, 0, 0), angvel_b=(0, 0, 2.0))
    engine, yade, _ = both(make, [Phase(600)], REC, yade_dir)
    fs = yade.series["first_fs"]
    assert np.abs(fs).max() > 0.1 * np.abs(yade.series["first_fn"]).max()  # shear matters
    check_histories("shear with frame rotation", engine, yade)


def test_coulomb_sliding(yade_dir):
    """A low friction angle (0.2 rad) and a long tangential slide: the shear spring caps at
    Fn tan(phi) after a few steps and slides with the normal force changing along."""
    make = pair_sim(frict(friction_angle=0.2), None, R, 2 * R - 1e-5, vel_b=(-0.002, 0.05, 0.02))
    engine, yade, _ = both(make, [Phase(500)], REC, yade_dir)
    fn = np.linalg.norm(yade.series["first_fn"], axis=1)
    fs = np.linalg.norm(yade.series["first_fs"], axis=1)
    sliding = np.isclose(fs, fn * math.tan(0.2), rtol=1e-9)
    assert sliding.sum() > 300  # most of the history is on the Coulomb cap
    check_histories("Coulomb sliding", engine, yade, extra=dict(steps_sliding=int(sliding.sum())))


def test_sphere_facet_face_contact(yade_dir):
    """A dynamic sphere dropped under gravity onto one triangle of a tool that moves along x
    (Yade: a fixed facet with state.vel): impact, dragging by friction, rolling. Face
    contact with the facet's reference radius 2R, Kn = (4/3) E R."""
    def make():
        b = SceneBuilder()
        m = b.add_material(frict())
        steel = b.add_material(frict(young=2e7, friction_angle=0.4))
        b.add_sphere((0.0, 0.0, R + 2e-5), R, m, velocity=(0, 0, -0.05))
        b.set_tool(np.array([[-0.2, -0.2, 0.0], [0.3, -0.1, 0.0], [-0.1, 0.25, 0.0]]),
                   [[0, 1, 2]], steel, velocity=(0.03, 0.0, 0.0))
        return Simulation(b.build(), dt=DT, gravity=(0, 0, -9.81), damping=0.1,
                          sort_interval=0, threads=1)
    rec = Recording(every=1, bodies=(0,), tool=True, contacts=True)
    engine, yade, _ = both(make, [Phase(2000)], rec, yade_dir)
    errs = check_histories("sphere-facet face contact", engine, yade, bodies=(0,), dynamic=(0,))
    err_tool = rel_err(engine["tool_force"], yade.series["tool_force"])
    MEASURED["sphere-facet face contact"]["tool_force"] = err_tool
    assert err_tool < TOL, errs


def test_bonded_pair_in_tension_to_rupture(yade_dir):
    """Bonded with setCohesionNow after the first step, then pulled apart: tension grows to
    the normal adhesion Cn min(R1, R2)^2 (no pi) and the fragile bond breaks, erasing the
    contact. Unequal radii and cohesions (the smaller of each is used)."""
    r_b = 0.013
    make = pair_sim(coh(normal_cohesion=3e4), coh(normal_cohesion=5e4, young=2e7), r_b,
                    R + r_b - 2e-6, vel_b=(0.01, 0.001, 0))
    phases = [Phase(1), Phase(1500, cohesion_now=True)]
    engine, yade, _ = both(make, phases, REC, yade_dir)
    assert yade.series["bonds"].max() == 1 and yade.series["bonds"][-1] == 0
    assert yade.series["contacts"][-1] == 0
    broke = int(np.argmax(np.diff(yade.series["bonds"]) < 0)) + 2
    check_histories("bonded pair tension to rupture", engine, yade,
                    extra=dict(rupture_step=broke))


def test_bonded_pair_in_shear(yade_dir):
    """Bonded, then sheared tangentially: the shear spring grows to Cs R^2 + Fn tan(phi),
    the bond breaks and the contact goes on under Coulomb friction; moment law on (bending
    and twisting springs while bonded, from the spins)."""
    make = pair_sim(coh(shear_cohesion=2e4, moment_law=True), None, R, 2 * R - 1e-5,
                    vel_b=(0, 0.02, -0.003), angvel_a=(0.5, 0, 0), angvel_b=(0, 0.0, 0.3))
    phases = [Phase(1), Phase(1200, cohesion_now=True)]
    engine, yade, _ = both(make, phases, REC, yade_dir)
    assert yade.series["bonds"][1] == 1 and yade.series["bonds"][-1] == 0
    assert yade.series["contacts"][-1] == 1  # frictional after the break
    broke = int(np.argmax(np.diff(yade.series["bonds"]) < 0)) + 2
    check_histories("bonded pair shear", engine, yade, extra=dict(rupture_step=broke))


@pytest.mark.parametrize("bonded", [False, True], ids=["unbonded-always-moment", "bonded"])
def test_rolling_moment_to_its_cap(yade_dir, bonded):
    """b rolls about z (bending) and twists about x: the incremental bending moment grows as
    -kr dt dw (kr = alpha ks R1 R2) and is capped at etaRoll R |Fn|; twist is elastic. The
    unbonded case needs always_use_moment_law (the paper's frictional model with rolling
    friction); the bonded case uses setCohesionNow."""
    mat = coh(eta_roll=0.1, eta_twist=-1.0, moment_law=True, is_cohesive=bonded)
    make = pair_sim(mat, None, 0.012, R + 0.012 - 5e-5, angvel_b=(0.2, 0.0, 0.4),
                    always_use_moment_law=not bonded)
    phases = [Phase(1), Phase(2000, cohesion_now=bonded)]
    engine, yade, _ = both(make, phases, REC, yade_dir)
    mb = np.linalg.norm(yade.series["first_mb"], axis=1)
    fn = np.linalg.norm(yade.series["first_fn"], axis=1)
    capped = np.isclose(mb, 0.1 * R * fn, rtol=1e-9)
    assert capped.sum() > 500, "the rolling moment never reached its cap"
    assert np.abs(yade.series["first_mt"]).max() > 0
    check_histories(f"rolling moment to cap ({'bonded' if bonded else 'unbonded'})", engine,
                    yade, extra=dict(steps_capped=int(capped.sum())))


EDGE_OFFSET = 5e-4


def _edge_scene(**sim_kw):
    """A fixed sphere pressed (1e-4 m) onto a flat square tool of two triangles, its centre
    0.5 mm from the shared diagonal (face region of one triangle, edge region of the
    other, within reach of both)."""
    def make():
        b = SceneBuilder()
        m = b.add_material(frict())
        b.add_sphere((EDGE_OFFSET / math.sqrt(2), -EDGE_OFFSET / math.sqrt(2), R - 1e-4), R, m,
                     dynamic=False)
        v = np.array([[-0.1, -0.1, 0.0], [0.1, -0.1, 0.0], [0.1, 0.1, 0.0], [-0.1, 0.1, 0.0]])
        b.set_tool(v, [[0, 1, 2], [0, 2, 3]], m)
        return Simulation(b.build(), dt=DT, damping=0.0, sort_interval=0, threads=1, **sim_kw)
    return make


def test_shared_mesh_edge_counted_per_triangle_like_yade(yade_dir):
    """Deliberate difference (DESIGN sec. 3): a sphere touching an edge or vertex shared by
    several triangles gets one contact in the engine, one per facet in Yade, which near the
    diagonal of a flat two-triangle face nearly doubles the force. The case measures the
    difference with the engine's rule, then matches Yade step by step with Yade's rule
    switched on (``Simulation(tool_contacts_per_triangle=True)``)."""
    rec = Recording(every=1, bodies=(0,), tool=True, contacts=True)
    engine, yade, _ = both(_edge_scene(), [Phase(5)], rec, yade_dir)
    ratio = float(yade.series["tool_force"][-1, 2] / engine["tool_force"][-1, 2])
    MEASURED["shared mesh edge (engine default)"] = dict(
        yade_contacts=int(yade.series["contacts"][-1]),
        engine_contacts=int(engine["contacts"][-1]), yade_over_engine_force=ratio)
    assert yade.series["contacts"][-1] == 2 and engine["contacts"][-1] == 1
    # Yade adds the edge contact of the second triangle: overlap R - sqrt(L^2 + offset^2)
    # along a normal tilted by cos = L / sqrt(L^2 + offset^2)
    dist = math.hypot(R - 1e-4, EDGE_OFFSET)
    assert ratio == pytest.approx(1.0 + (R - dist) / 1e-4 * (R - 1e-4) / dist, rel=1e-9)
    engine, yade, _ = both(_edge_scene(tool_contacts_per_triangle=True), [Phase(5)], rec,
                           yade_dir / "per_triangle")
    check_histories("shared mesh edge (per-triangle switch)", engine, yade, bodies=(0,))


def test_zz_report(capsys):
    """Prints the measured differences of this module (run with -s to see them)."""
    with capsys.disabled():
        for case, m in MEASURED.items():
            print(f"\nPARITY {case}: " + ", ".join(f"{k}={v:.3g}" if isinstance(v, float)
                                                 else f"{k}={v}" for k, v in m.items()))

"""The cohesive-frictional law (Yade's CohFrictPhys + CohesionMoment, incremental moments).

Contacts are loaded kinematically: bodies with ``dynamic=False`` move with their prescribed
velocity and angular velocity, so every displacement increment is known exactly and the
forces can be compared with the law's closed form.
"""
import math

import numpy as np
import pytest

from soilbin.engine import Material, SceneBuilder, Simulation
from soilbin.engine.contact.registry import (
    C_FRAGILE,
    P_ALPHA_KR,
    P_COHESION_REFERENCE_RADIUS,
    P_COHESION_SIZE_EXPONENT,
    P_NORMAL_COHESION,
    P_SHEAR_COHESION,
    P_TAN_PHI,
    SLOTS,
    model_names,
    pair_models,
)
from soilbin.engine.materials import material_table
from soilbin.engine.state import (ACTIVE, BONDED, C_REBUILDS, H_ADHESION_N, H_ADHESION_S, H_ROLL,
                                  H_SHEAR)

E, NU, PHI, RHO = 1e7, 0.3, math.radians(30.0), 1000.0
R = 0.01
DT = 1e-5


def coh(**kw):
    base = dict(young=E, poisson=NU, friction_angle=PHI, density=RHO, kind="cohfrict",
                normal_cohesion=1e5, shear_cohesion=1e5)
    base.update(kw)
    return Material(**base)


def kinematic_pair(material, gap, vel_b=(0, 0, 0), angvel_b=(0, 0, 0), r_b=R, material_b=None):
    """Sphere a fixed at the origin, sphere b at distance R + r_b - gap on +x, both moved only
    by their prescribed velocities."""
    b = SceneBuilder()
    ma = b.add_material(material)
    mb = ma if material_b is None else b.add_material(material_b)
    b.add_sphere((0, 0, 0), R, ma, dynamic=False)
    b.add_sphere((R + r_b - gap, 0, 0), r_b, mb, velocity=vel_b, angular_velocity=angvel_b,
                 dynamic=False)
    sim = Simulation(b.build(), dt=DT, damping=0.0, sort_interval=0)
    sim.run(1)  # contact forms
    return sim


def force_on_b(sim):
    return sim.scene.bodies.force[1].copy()


R_REF = 0.008  # m: reference radius of the size-dependent bonds below (factors above and below 1)
# (size exponent k, radius of sphere b): k = 0 is Yade's C r^2; b smaller than a (radius R)
# makes r = min(Ra, Rb) the other radius
SIZE_LAWS = [(k, r_b) for k in (0.0, 1.0, -1.0) for r_b in (R, 0.5 * R)]


def sized(k, **kw):
    """``coh`` with bond strengths C (r / R_REF)^k r^2."""
    return coh(cohesion_size_exponent=k, cohesion_reference_radius=R_REF if k else 0.0, **kw)


def pair_springs(r_b):
    """(kn, ks) [N/m] of sphere a (radius R) and sphere b (radius r_b), one material."""
    kn = 2 * E * R * E * r_b / (E * R + E * r_b)
    return kn, NU * kn


@pytest.mark.parametrize("k, r_b", SIZE_LAWS)
def test_bonded_pair_breaks_in_tension_at_normal_adhesion(k, r_b):
    v = 1e-3  # m/s: 1e-8 m per step, a force increment of kn * 1e-8 <= 1e-3 N per step
    sim = kinematic_pair(sized(k), gap=1e-6, vel_b=(v, 0, 0), r_b=r_b)
    assert sim.set_cohesion_now() == 1
    kn, _ = pair_springs(r_b)
    r = min(R, r_b)
    adhesion = 1e5 * (r / R_REF) ** k * r * r  # Cn (r/R_ref)^k min(R)^2, no pi
    assert sim.scene.pairs.hist[0, H_ADHESION_N] == pytest.approx(adhesion, rel=1e-12)
    if k == 0:  # Yade's strength, bit for bit
        assert sim.scene.pairs.hist[0, H_ADHESION_N] == 1e5 * r * r
    step_increment = kn * v * DT
    tension = []
    while sim.bonds_broken == 0 and sim.iteration < 40_000:
        sim.run(1)
        tension.append(-force_on_b(sim)[0])  # b is pulled back towards a: -x
    assert sim.bonds_broken == 1, "the bond never broke"
    peak = max(tension)
    # no rupture below the strength, rupture within one step's force increment above it
    assert adhesion - step_increment <= peak <= adhesion
    assert sum(sim.n_contacts()) == 0  # fragile: the contact is erased


def test_unbonded_cohesive_contact_has_no_tension():
    sim = kinematic_pair(coh(), gap=1e-5, vel_b=(1e-3, 0, 0))
    sim.run(1200)  # 1.2e-5 m: past separation
    assert sum(sim.n_contacts()) == 0
    assert sim.bonds_broken == 0


@pytest.mark.parametrize("k, r_b", SIZE_LAWS)
def test_bonded_pair_in_shear_breaks_at_adhesion_plus_friction(k, r_b):
    gap = 1e-4
    v = 1e-2  # shear increment ks v dt <= 3e-3 N per step; strength 0.3-2.5 N + friction
    sim = kinematic_pair(sized(k, shear_cohesion=2e4), gap=gap, vel_b=(0, v, 0), r_b=r_b)
    sim.set_cohesion_now()
    kn, ks = pair_springs(r_b)
    r = min(R, r_b)
    strength = 2e4 * (r / R_REF) ** k * r * r
    assert sim.scene.pairs.hist[0, H_ADHESION_S] == pytest.approx(strength, rel=1e-12)
    pos = sim.scene.bodies.pos
    shear = []
    broke_at = None
    for step in range(20_000):
        # normal force from the geometry the step sees (b slides, so the overlap shrinks a bit)
        fn = kn * (R + r_b - np.linalg.norm(pos[1] - pos[0]))
        sim.run(1)
        shear.append(np.linalg.norm(sim.scene.pairs.hist[0, H_SHEAR:H_SHEAR + 3]))
        if sim.bonds_broken and broke_at is None:
            broke_at = step
            # the breaking step caps the shear force at the frictional value
            assert shear[-1] == pytest.approx(fn * math.tan(PHI), rel=1e-9)
            # no rupture below the strength, rupture within one shear increment above it
            limit = strength + fn * math.tan(PHI)
            assert limit - ks * v * DT <= shear[-2] <= limit
        if broke_at is not None and step > broke_at + 100:
            break
    assert broke_at is not None
    # after breakage: Coulomb friction only
    assert shear[-1] == pytest.approx(fn * math.tan(PHI), rel=1e-9)
    assert sim.scene.pairs.flags[0] & BONDED == 0
    # separation erases the now frictional contact
    sim.scene.bodies.vel[1] = (1e-2, 0, 0)
    sim.run(2_000)
    assert sum(sim.n_contacts()) == 0


def test_size_laws_of_bonds_do_not_mix_and_need_a_reference_radius():
    with pytest.raises(ValueError, match="cohesion_reference_radius"):
        coh(cohesion_size_exponent=1.0)
    # the same law on both sides, or k = 0 on both whatever the reference radius: accepted
    same = pair_models(material_table([sized(1.0), sized(1.0)]))
    assert same.param[0, 1, P_COHESION_SIZE_EXPONENT] == 1.0
    assert same.param[0, 1, P_COHESION_REFERENCE_RADIUS] == R_REF
    plain = pair_models(material_table([coh(), coh(cohesion_reference_radius=0.5)]))
    assert plain.param[0, 1, P_COHESION_SIZE_EXPONENT] == 0.0
    with pytest.raises(ValueError, match="materials 0 and 1 bond with different size laws"):
        pair_models(material_table([sized(1.0), sized(-1.0)]))
    # a pair that cannot bond (a frictional partner) has no size law and no conflict
    frict = Material(young=E, poisson=NU, friction_angle=PHI, density=RHO)
    mixed = pair_models(material_table([sized(1.0), frict]))
    assert mixed.param[0, 1, P_COHESION_SIZE_EXPONENT] == 0.0


def test_rolling_moment_grows_with_kr_then_caps_at_eta_r_fn():
    eta = 0.1
    w = 0.2  # rad/s about z: bending, no twist; kr w dt = 1.2e-5 N m per step, cap 0.01
    gap = 1e-4
    sim = kinematic_pair(coh(eta_roll=eta, moment_law=True), gap=gap, angvel_b=(0, 0, w))
    sim.set_cohesion_now()
    ks = NU * E * R
    kr = 2.0 * ks * R * R  # alpha_kr = 2, equal radii
    fn = E * R * gap
    cap = eta * R * fn
    moments = []
    for _ in range(3000):
        sim.run(1)
        moments.append(sim.scene.pairs.hist[0, H_ROLL + 2])
    moments = np.array(moments)
    elastic = np.abs(moments) < cap * (1 - 1e-9)
    n_el = int(np.argmin(elastic))  # first capped step
    assert 10 < n_el < len(moments) - 10
    steps = np.arange(1, n_el + 1)
    # elastic part: M = -kr * (relative rotation); relative rotation = w dt per step
    np.testing.assert_allclose(moments[:n_el], -kr * w * DT * steps, rtol=1e-9)
    np.testing.assert_allclose(np.abs(moments[n_el:]), cap, rtol=1e-12)
    # unloading: reverse the rotation, the moment leaves the cap elastically
    sim.scene.bodies.angvel[1] = (0, 0, -w)
    after = []
    for _ in range(5):
        sim.run(1)
        after.append(sim.scene.pairs.hist[0, H_ROLL + 2])
    np.testing.assert_allclose(np.diff([moments[-1]] + after), kr * w * DT, rtol=1e-9)


def test_moment_law_off_for_unbonded_contacts_unless_always():
    mat = coh(eta_roll=0.1, moment_law=True)
    for always, expect_moment in ((False, False), (True, True)):
        sim = kinematic_pair(mat, gap=1e-4, angvel_b=(0, 0, 0.05))
        sim.always_use_moment_law = always
        sim.run(50)
        has = np.any(sim.scene.pairs.hist[0, H_ROLL:H_ROLL + 3] != 0)
        assert has == expect_moment


# Yade's two laws as the registry's slot choices (the other slots "none")
COHESION_MOMENT = {"normal": "hooke", "tangential": "adhesive_coulomb",
                   "rolling": "elastic_plastic", "twisting": "elastic_plastic", "damping": "none",
                   "cohesion": "bond"}
CUNDALL_STRACK = {"normal": "hooke", "tangential": "coulomb", "rolling": "none",
                  "twisting": "none", "damping": "none", "cohesion": "none"}


def slot_models(models, a, b):
    """``{slot: model name}`` of the pair (a, b)."""
    names = {}
    for s, slot in enumerate(SLOTS):
        by_id = {ident: name for name, ident in model_names(slot).items()}
        names[slot] = by_id[int(models.choice[a, b, s])]
    return names


def test_combination_rules_of_unequal_materials():
    a = coh(normal_cohesion=3e5, shear_cohesion=1e5, friction_angle=math.radians(20),
            alpha_kr=2.0, eta_roll=0.2, fragile=False, moment_law=True)
    b = coh(young=2e7, poisson=0.2, normal_cohesion=1e5, shear_cohesion=4e5,
            friction_angle=math.radians(35), alpha_kr=6.0, eta_roll=0.05, fragile=True,
            moment_law=True)
    models = pair_models(material_table([a, b]))
    assert slot_models(models, 0, 1) == COHESION_MOMENT
    param = models.param[0, 1]
    assert param[P_TAN_PHI] == pytest.approx(math.tan(math.radians(20)))
    assert param[P_NORMAL_COHESION] == 1e5 and param[P_SHEAR_COHESION] == 1e5
    assert param[P_ALPHA_KR] == pytest.approx(2 * 2.0 * 6.0 / 8.0)  # harmonic
    assert models.choice[0, 1, C_FRAGILE] == 1  # fragile if either is
    # radii matter for adhesion (smaller radius) and the rolling cap (smaller eta R)
    r_b = 0.02
    sim = kinematic_pair(a, gap=1e-4, r_b=r_b, material_b=b, angvel_b=(0, 0, 0.05))
    sim.set_cohesion_now()
    hist = sim.scene.pairs.hist[0]
    assert hist[H_ADHESION_N] == pytest.approx(1e5 * R**2)
    assert hist[H_ADHESION_S] == pytest.approx(1e5 * R**2)
    # a frictional partner makes the contact frictional (CundallStrack)
    frict = Material(young=E, poisson=NU, friction_angle=PHI, density=RHO)
    assert slot_models(pair_models(material_table([a, frict])), 0, 1) == CUNDALL_STRACK
    # the rolling cap uses min(eta_a R_a, eta_b R_b) = min(0.2*0.01, 0.05*0.02) = 0.001 m
    moments = []
    for _ in range(4000):
        sim.run(1)
        moments.append(np.linalg.norm(sim.scene.pairs.hist[0, H_ROLL:H_ROLL + 3]))
    ea, eb = E * R, 2e7 * r_b
    kn = 2 * ea * eb / (ea + eb)
    fn = kn * 1e-4
    assert max(moments) == pytest.approx(min(0.2 * R, 0.05 * r_b) * fn, rel=1e-6)


def test_negative_cohesion_is_a_configuration_error():
    with pytest.raises(ValueError, match="normal_cohesion"):
        coh(normal_cohesion=-1.0)
    with pytest.raises(ValueError, match="shear_cohesion"):
        coh(shear_cohesion=-1.0)


def _chain(shear_cohesion, n=5):
    """Horizontal chain of n bonded spheres along x, sphere 0 clamped, gravity -z."""
    mat = coh(normal_cohesion=1e9, shear_cohesion=shear_cohesion, moment_law=True,
              eta_roll=-1.0, eta_twist=-1.0, young=1e8)
    b = SceneBuilder()
    m = b.add_material(mat)
    d = 2 * R - 1e-9  # touching: a pre-load would ring through the chain into tension, and a
    # bond in tension loses shear strength (Cs R^2 + Fn tan(phi) with Fn < 0)
    for k in range(n):
        b.add_sphere((k * d, 0, 0), R, m, dynamic=(k > 0))
    sim = Simulation(b.build(), damping=0.8, sort_interval=0)
    sim.run(1)
    assert sim.set_cohesion_now() == n - 1
    return sim


def test_bonded_chain_holds_when_strong_and_breaks_at_the_clamp_when_weak():
    mass = RHO * 4 / 3 * math.pi * R**3
    n = 5
    # by hand: the clamp bond carries the weight of the 4 free spheres as shear (no normal
    # force in the cantilever), so it breaks when (n-1) m g > Cs R^2
    g_break_strong = 2.0 * 9.81
    strong = _chain(g_break_strong * (n - 1) * mass / R**2)
    strong.gravity = np.array([0, 0, -9.81])
    strong.run(20_000)
    assert strong.bonds_broken == 0
    assert strong.n_bonds()[0] == n - 1
    # weak chain: ramp gravity slowly and record the value at which the clamp breaks
    g_predicted = 5.0
    weak = _chain(g_predicted * (n - 1) * mass / R**2)
    g = 0.0
    while weak.bonds_broken == 0 and g < 2 * g_predicted:
        g += 0.02
        weak.gravity = np.array([0, 0, -g])
        weak.run(200)
    assert weak.bonds_broken >= 1
    # quasi-static ramp: the break happens within 5 % of the hand value (the chain sags a
    # little, which adds a small normal force at the clamp, and the ramp step is 0.4 %)
    assert g == pytest.approx(g_predicted, rel=0.05)
    pairs = weak.scene.pairs
    ident = weak.scene.spheres.ident
    intact = {tuple(sorted((int(ident[pairs.a[k]]), int(ident[pairs.b[k]]))))
              for k in range(pairs.n[0])
              if pairs.flags[k] & BONDED and pairs.flags[k] & ACTIVE}
    assert intact == {(1, 2), (2, 3), (3, 4)}  # only the clamp bond broke


def test_a_bond_stretched_beyond_the_verlet_skin_survives_neighbour_rebuilds():
    """A strong bond pulled apart by three skins: the neighbour search no longer finds the
    pair, but the contact is kept (the law decides when it ends, as in Yade) and its force
    is the spring's, kn (R1 + R2 - d), at every step."""
    r, young = 0.01, 1e7
    mat = Material(young, 0.3, math.radians(30), 1000.0, kind="cohfrict",
                   normal_cohesion=1e12, shear_cohesion=1e12)
    b = SceneBuilder()
    m = b.add_material(mat)
    b.add_sphere((0, 0, 0), r, m, dynamic=False)
    b.add_sphere((2 * r - 1e-5, 0, 0), r, m, velocity=(0.05, 0, 0), dynamic=False)
    sim = Simulation(b.build(), dt=1e-5, damping=0.0, sort_interval=0)
    sim.run(1)
    assert sim.set_cohesion_now() == 1
    kn = young * r  # 2 E R1 R2 / (R1 + R2), equal spheres
    rebuilds = sim.scene.counters[C_REBUILDS]
    for _ in range(int(3.5 * sim.skin / (0.05 * sim.dt)) // 100):
        sim.run(100)
        assert sim.n_contacts()[0] == 1
    assert sim.scene.counters[C_REBUILDS] > rebuilds + 2
    sc = sim.scene
    d = np.linalg.norm(sc.spheres.pos[1] - sc.spheres.pos[0])
    assert d > 2 * r + 3 * sim.skin
    k = np.nonzero(sc.pairs.flags[:sc.pairs.n[0]] & ACTIVE)[0][0]
    sign = 1 if sc.pairs.a[k] == 0 else -1  # for the force on the sphere at the origin
    fx = sign * sc.pairs.out[sc.pairs.out_row[k], 0]
    # the last force was computed before the last move of 0.05 dt
    assert fx == pytest.approx(kn * (d - 0.05 * sim.dt - 2 * r), rel=1e-6)

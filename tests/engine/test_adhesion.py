"""The tool-soil interface: the soil-metal friction of a tool facet and the adhesion of soil to
the tool and the walls (:mod:`soilbin.engine.contact.adhesion`).

Spheres are moved kinematically (``dynamic=False``: their prescribed velocities), so every
displacement increment is known exactly and the forces can be compared with the law's closed
form. The tool is body a of its contacts: the force on it along the normal is ``-Fn``
(compressive positive), so a sphere it holds in tension pulls it with ``+|Fn|``.
"""
import math

import numpy as np
import pytest

from soilbin.engine import Material, SceneBuilder, Simulation
from soilbin.engine.contact.registry import (
    C_BONDABLE,
    C_FRAGILE,
    P_ADHESION_NORMAL,
    P_ADHESION_SHEAR,
    P_TAN_PHI,
    SLOTS,
    model_names,
    pair_models,
)
from soilbin.engine.materials import material_table

E, NU, R, RHO, DT = 1e7, 0.3, 0.01, 1000.0, 1e-5
KN = 4.0 / 3.0 * E * R  # sphere-facet and sphere-wall: reference radius 2R on the surface side
KS = NU * KN
SOIL_PHI, STEEL_PHI = math.radians(30), math.radians(20)
TRIANGLE = np.array([[-1, -1, 0], [1, -1, 0], [0, 1, 0]], float)


def soil(**kw):
    return Material(E, NU, SOIL_PHI, RHO, **kw)


def steel(adhesion_normal=0.0, adhesion_shear=0.0, **kw):
    return Material(E, NU, STEEL_PHI, RHO, adhesion_normal=adhesion_normal,
                    adhesion_shear=adhesion_shear, **kw)


def on_surface(surface, overlap, sphere_velocity=(0, 0, 0), tool_velocity=(0, 0, 0),
               kind="tool", soil_material=None):
    """A kinematic soil sphere ``overlap`` [m] into a steel surface at z = 0 (the tool's one
    triangle, or a wall), after the step in which the contact formed."""
    b = SceneBuilder()
    ms = b.add_material(soil_material or soil())
    mt = b.add_material(surface)
    b.add_sphere((0, 0, R - overlap), R, ms, velocity=sphere_velocity, dynamic=False)
    if kind == "tool":
        b.set_tool(TRIANGLE, [[0, 1, 2]], mt, velocity=tool_velocity)
    else:
        b.add_wall((0, 0, 0), (0, 0, 1), mt)
    sim = Simulation(b.build(), dt=DT, damping=0.0, sort_interval=0)
    sim.run(1)
    return sim


def surface_force(sim, kind):
    """The force on the tool [N], or minus the force on the sphere from a wall."""
    if kind == "tool":
        return sim.scene.mesh.force.copy()
    return -sim.scene.bodies.force[0].copy()


def names(models, a, b):
    by_id = {slot: {i: n for n, i in model_names(slot).items()} for slot in SLOTS}
    return {slot: by_id[slot][int(models.choice[a, b, s])] for s, slot in enumerate(SLOTS)}


def test_an_adhesive_surface_gets_the_adhesion_law_and_the_soil_keeps_its_own():
    cohesive_soil = soil(kind="cohfrict", normal_cohesion=2e3, shear_cohesion=1e3,
                         fragile=False, moment_law=True)
    models = pair_models(material_table([cohesive_soil, steel(3e3, 2e3), steel(),
                                         Material(E, NU, SOIL_PHI, RHO, kind="cohfrict",
                                                  adhesion_normal=5e3),
                                         steel(3e3, 2e3, fragile=False), soil()]))
    adhesive = dict(normal="hooke", tangential="adhesive_coulomb", rolling="none",
                    twisting="none", damping="none", cohesion="adhesion")
    assert names(models, 0, 1) == names(models, 1, 0) == adhesive
    # adhesion bonds are not the soil's bonds; they are fragile if the surface is, whatever
    # the soil's material says
    assert models.choice[0, 1, C_BONDABLE] == 0
    assert models.choice[0, 1, C_FRAGILE] == 1 and models.choice[5, 4, C_FRAGILE] == 0
    assert models.param[0, 1, P_ADHESION_NORMAL] == 3e3
    assert models.param[0, 1, P_ADHESION_SHEAR] == 2e3
    assert models.param[0, 1, P_TAN_PHI] == pytest.approx(math.tan(STEEL_PHI), rel=1e-15)
    # a steel surface without adhesion: Cundall-Strack, as before
    assert names(models, 0, 2)["tangential"] == "coulomb"
    assert names(models, 0, 2)["cohesion"] == "none"
    # the soil's own pairs keep the cohesive law, and a pair the cohesive law bonds is not
    # also an adhesion pair
    assert names(models, 0, 0)["cohesion"] == names(models, 0, 3)["cohesion"] == "bond"
    assert models.choice[0, 0, C_FRAGILE] == 0


@pytest.mark.parametrize("adhesion", [0.0, 1e5])
def test_soil_metal_friction_caps_the_sliding_force_at_fn_tan_delta(adhesion):
    """A soil sphere (phi 30 deg) held 1e-5 m into a steel facet (delta 20 deg) that slides
    under it: the shear spring grows by ks v dt per step up to Fn tan(20 deg), the smaller
    friction angle, not tan(30 deg). With a shear adhesion the bond first holds more and
    breaks; the sliding cap afterwards is the same."""
    overlap, v = 1e-5, 0.05
    sim = on_surface(steel(adhesion, adhesion), overlap, tool_velocity=(v, 0, 0))
    sim.run(3000)  # 1.5e-3 m of sliding: shear adhesion 10 N / (ks v dt = 0.02 N) < 600 steps
    f = sim.scene.mesh.force
    fn = KN * overlap
    assert -f[2] == pytest.approx(fn, rel=1e-9)
    # the sphere holds the tool back: the tool feels the cap against its motion
    assert -f[0] == pytest.approx(fn * math.tan(STEEL_PHI), rel=1e-9)
    assert abs(f[1]) < 1e-12 * fn
    assert sim.n_contacts()[2] == 1 and sim.n_bonds()[2] == 0
    assert sim.adhesions_broken == (1 if adhesion else 0)
    assert sim.energy()["friction_dissipated"] > 0


@pytest.mark.parametrize("kind, fragile", [("tool", True), ("wall", True), ("tool", False)])
def test_a_sphere_pulled_off_an_adhesive_surface_ruptures_at_cn_r_squared(kind, fragile):
    """Pressed 1e-5 m into the surface, then pulled away at 1 mm/s: the bond that formed
    with the contact holds up to c_n R^2 = 10 N in tension and breaks in the first step
    beyond it, within one step's increment kn v dt (1.3e-3 N). It releases its normal spring,
    Fn^2 / (2 kn), as adhesion rupture (not as the soil's bond rupture). The shear adhesion
    is large enough that the shear cap c_s R^2 + Fn tan(delta) stays open in tension. A
    non-fragile bond yields at c_n R^2 and, with Yade's unp_max = 0, breaks there: it
    releases exactly (c_n R^2)^2 / (2 kn) and dissipates the step's excess."""
    c_n, c_s, v = 1e5, 1e5, 1e-3
    sim = on_surface(steel(c_n, c_s, fragile=fragile), 1e-5, sphere_velocity=(0, 0, v),
                     kind=kind)
    assert sim.adhesions_formed == 1 and sum(sim.n_bonds()) == 1
    strength, increment = c_n * R * R, KN * v * DT
    tension = []
    while sim.adhesions_broken == 0 and sim.iteration < 20_000:
        sim.run(1)
        tension.append(surface_force(sim, kind)[2])
    assert sim.adhesions_broken == 1, "the adhesion never broke"
    peak = max(tension)
    assert strength - increment <= peak <= strength
    assert sum(sim.n_contacts()) == 0  # broken in tension: the contact ends
    e = sim.energy()
    low, high = strength**2 / (2 * KN), (strength + increment) ** 2 / (2 * KN)
    assert low * (1 - 1e-12) <= e["adhesion_rupture"] <= high
    assert e["friction_dissipated"] <= (0.0 if fragile else strength * increment / KN)
    assert e["bond_rupture"] == e["erased_elastic"] == 0.0
    assert sim.bonds_broken == 0 and sim.bonds_created == 0  # the soil's bonds: none
    # pushed back, the sphere touches again: a new contact bonds again
    sim.scene.bodies.vel[0] = (0, 0, -v)
    sim.scene.spheres.vel[0] = (0, 0, -v)
    while sum(sim.n_contacts()) == 0 and sim.iteration < 40_000:
        sim.run(1)
    assert sim.adhesions_formed == 2 and sum(sim.n_bonds()) == 1


def test_sliding_on_an_adhesive_face_is_capped_at_cs_r_squared_plus_fn_tan_delta():
    """Yade's cap of a bonded contact: the shear force grows by ks v dt per step and the
    bond breaks in the first step beyond c_s R^2 + Fn tan(delta); it releases the shear
    spring's energy above the frictional cap Fn tan(delta), which then holds. The bond is
    fragile: it does not heal while the contact lasts."""
    overlap, v, c_s = 1e-5, 0.01, 2e4
    sim = on_surface(steel(1e5, c_s), overlap, tool_velocity=(v, 0, 0))
    fn = KN * overlap
    cap_bonded = c_s * R * R + fn * math.tan(STEEL_PHI)
    cap = fn * math.tan(STEEL_PHI)
    increment = KS * v * DT
    shear = []
    while sim.adhesions_broken == 0 and sim.iteration < 20_000:
        sim.run(1)
        shear.append(-sim.scene.mesh.force[0])
    assert sim.adhesions_broken == 1
    assert cap_bonded - increment <= max(shear) <= cap_bonded
    assert shear[-1] == pytest.approx(cap, rel=1e-9)  # the breaking step slides frictionally
    e = sim.energy()
    low = (cap_bonded**2 - cap**2) / (2 * KS)
    high = ((cap_bonded + increment) ** 2 - cap**2) / (2 * KS)
    assert low < e["adhesion_rupture"] <= high
    assert e["friction_dissipated"] == 0.0  # the breaking step's excess goes to the rupture
    sim.run(2000)
    assert sim.n_contacts()[2] == 1 and sim.n_bonds()[2] == 0 and sim.adhesions_formed == 1
    assert -sim.scene.mesh.force[0] == pytest.approx(cap, rel=1e-9)


def test_a_non_fragile_adhesion_slides_at_cs_r_squared_plus_fn_tan_delta():
    """Yade's fragile=False: the bond does not break in shear, the contact slides at the
    bonded cap c_s R^2 + Fn tan(delta) (a Mohr-Coulomb interface for as long as it lasts)
    and the slip dissipates the cap times the sliding distance."""
    overlap, v, c_s = 1e-5, 0.01, 2e4
    sim = on_surface(steel(1e5, c_s, fragile=False), overlap, tool_velocity=(v, 0, 0))
    cap_bonded = c_s * R * R + KN * overlap * math.tan(STEEL_PHI)
    sim.run(2000)  # 2e-4 m of sliding; the spring reaches the cap after about 1e-4 m
    assert -sim.scene.mesh.force[0] == pytest.approx(cap_bonded, rel=1e-9)
    assert sim.n_bonds()[2] == 1 and sim.adhesions_broken == 0
    e0 = sim.energy()
    steps = 1000
    sim.run(steps)
    assert -sim.scene.mesh.force[0] == pytest.approx(cap_bonded, rel=1e-9)
    slid = steps * v * DT
    friction = sim.energy()["friction_dissipated"] - e0["friction_dissipated"]
    assert friction == pytest.approx(cap_bonded * slid, rel=1e-6)
    assert sim.energy()["adhesion_rupture"] == 0.0


def test_a_sphere_sliding_onto_the_next_triangle_bonds_again_and_books_the_old_bond():
    """A handover between two coplanar triangles ends the contact (the engine's rule for
    every law): the bond on the first triangle ends and releases its shear spring as
    adhesion rupture, the contact on the second starts without history and bonds again."""
    overlap, v = 1e-5, 0.05
    square = np.array([[-1, -1, 0], [1, -1, 0], [1, 1, 0], [-1, 1, 0]], float)
    b = SceneBuilder()
    ms = b.add_material(soil())
    mt = b.add_material(steel(1e6, 1e6))  # strong: no break before the edge
    b.add_sphere((0, 0, R - overlap), R, ms, dynamic=False)
    # the diagonal from (-1, -1) to (1, 1) passes 1e-4 m beside the sphere's centre
    offset = 1e-4 / math.sqrt(2)  # the sphere 1e-4 m from the diagonal, on triangle 0
    b.set_tool(square, [[0, 1, 2], [0, 2, 3]], mt, origin=(-offset, offset, 0),
               velocity=(v, 0, 0))
    sim = Simulation(b.build(), dt=DT, damping=0.0, sort_interval=0)
    sim.run(1)
    assert sim.adhesions_formed == 1
    shear_energy = 0.0
    while sim.adhesions_formed == 1 and sim.iteration < 5000:  # ~2830 steps to the diagonal
        shear_energy = sim.scene.mesh.force[0] ** 2 / (2 * KS)  # the spring's, as stored
        sim.run(1)
    assert sim.adhesions_formed == 2 and sim.adhesions_broken == 1
    assert sim.n_contacts()[2] == 1 and sim.n_bonds()[2] == 1
    e = sim.energy()
    assert shear_energy > 0
    assert e["adhesion_rupture"] == pytest.approx(shear_energy, rel=1e-9)
    assert e["erased_elastic"] == 0.0


def test_set_adhesion_now_bonds_the_contacts_that_were_there_before():
    """A sphere resting on a wall before the wall became adhesive: its contact is bonded
    once by set_adhesion_now (a second call finds nothing to bond), a contact of a
    non-adhesive surface never."""
    sim = on_surface(steel(), 1e-5, kind="wall")
    assert sim.n_bonds() == (0, 0, 0)
    sim.scene.set_materials([soil(), steel(2e3, 2e3)])
    assert sim.set_adhesion_now() == 1 and sim.set_adhesion_now() == 0
    assert sim.adhesions_formed == 1 and sim.n_bonds()[1] == 1
    other = on_surface(steel(), 1e-5, kind="tool")
    assert other.set_adhesion_now() == 0

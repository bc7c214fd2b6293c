"""The Yade exporter's contact history, without Yade: what the script receives.

A scene with live sphere-sphere and sphere-wall contacts is exported; the script's
``CONTACTS``/``MOMENTS`` tables are read back (they are plain Python over numpy) and
compared bit for bit with the engine's history, in Yade's orientation of every contact.
Bonded contacts are refused with an error that says what to do instead. (Yade's own
reading of the tables is checked by ``tests/parity/test_history_export.py``.)
"""
import math

import numpy as np
import pytest

from soilbin.engine import Material, SceneBuilder, Simulation
from soilbin.engine.state import ACTIVE, H_NORMAL, H_ROLL, H_SHEAR, H_TWIST
from soilbin.workflow.interop.yade_export import Phase, drop_contact_history, export_script
from soilbin.workflow.interop.yade_records import SPHERE, WALL

SOIL = dict(young=1e6, poisson=0.3, friction_angle=math.radians(30), density=2600.0)


def resting_spheres(**soil):
    """Three spheres touching one another, the lower two on the floor, sliding a little."""
    b = SceneBuilder()
    m = b.add_material(Material(**SOIL, **soil))
    b.add_wall((0, 0, 0), (0, 0, 1), m)
    r = 0.01
    b.add_sphere((0.0, 0.0, r * 0.99), r, m, velocity=(0.01, 0, 0))
    b.add_sphere((1.98 * r, 0.0, r * 0.99), r, m, velocity=(-0.01, 0.002, 0))
    b.add_sphere((0.99 * r, 0.0, r * 2.7), r, m, angular_velocity=(0, 3.0, 0))
    sim = Simulation(b.build(), gravity=(0, 0, -9.81), damping=0.0, threads=1,
                     always_use_moment_law=soil.get("kind") == "cohfrict")
    sim.run(20)
    return sim


def script_tables(text):
    """The script's CONTACTS and MOMENTS, evaluated as the script evaluates them."""
    env = {"numpy": np}
    for line in text.splitlines():
        if line.startswith(("CONTACTS = ", "MOMENTS = ")):
            exec(line, env)
    return env["CONTACTS"], env["MOMENTS"]


def engine_rows(scene):
    """Rows the exporter must write: (kind, id1, id2) -> history (normal, shear, moments)."""
    ident = scene.spheres.ident
    rows = {}
    for kind, lst in ((SPHERE, scene.pairs), (WALL, scene.wall_contacts)):
        for k in np.flatnonzero(lst.flags[: lst.n[0]] & ACTIVE):
            a = int(ident[lst.a[k]])
            key = (kind, a, int(ident[lst.b[k]])) if kind == SPHERE else (kind, int(lst.b[k]), a)
            h = lst.hist[k]
            rows[key] = np.concatenate([h[H_NORMAL:H_NORMAL + 3], h[H_SHEAR:H_SHEAR + 3],
                                        h[H_ROLL:H_ROLL + 3], h[H_TWIST:H_TWIST + 3]])
    return rows


@pytest.mark.parametrize("kind", ["frict", "cohfrict"])
def test_live_contacts_reach_the_script_exactly_in_yades_orientation(kind, tmp_path):
    moment_law = dict(moment_law=True, eta_roll=0.5, eta_twist=0.5) if kind == "cohfrict" else {}
    sim = resting_spheres(kind=kind, **moment_law)
    expected = engine_rows(sim.scene)
    assert {k[0] for k in expected} == {SPHERE, WALL} and len(expected) >= 4
    contacts, moments = script_tables(export_script(sim.scene, sim, tmp_path, [Phase(1)]))
    got = {}
    for k, row in enumerate(contacts):
        m = moments[k] if moments is not None else np.zeros(6)
        got[(int(row[0]), int(row[1]), int(row[2]))] = np.concatenate([row[3:9], m])
    assert got.keys() == expected.keys()
    for key, h in expected.items():
        assert np.array_equal(got[key], h), key  # bit for bit
    shear = np.array([np.linalg.norm(h[3:6]) for h in expected.values()])
    assert np.all(shear > 0)
    assert (moments is not None) == (kind == "cohfrict")


def test_a_scene_without_contacts_exports_empty_tables(tmp_path):
    b = SceneBuilder()
    m = b.add_material(Material(**SOIL))
    b.add_sphere((0, 0, 1), 0.01, m)
    sim = Simulation(b.build(), damping=0.0)
    contacts, moments = script_tables(export_script(sim.scene, sim, tmp_path, [Phase(1)]))
    assert contacts.shape == (0, 9) and moments is None


def test_bonded_contacts_are_refused_with_what_to_do(tmp_path):
    sim = resting_spheres(kind="cohfrict", normal_cohesion=1e3, shear_cohesion=1e3)
    assert sim.set_cohesion_now() > 0
    with pytest.raises(ValueError, match="cohesion_now"):
        export_script(sim.scene, sim, tmp_path, [Phase(1)])
    drop_contact_history(sim.scene)  # the other way out: both codes start without contacts
    contacts, _ = script_tables(export_script(sim.scene, sim, tmp_path, [Phase(1)]))
    assert contacts.shape == (0, 9)


def test_size_dependent_bonds_are_refused_as_yade_has_none(tmp_path):
    b = SceneBuilder()
    m = b.add_material(Material(**SOIL, kind="cohfrict", normal_cohesion=1e3,
                                cohesion_size_exponent=-1.0, cohesion_reference_radius=0.01))
    b.add_sphere((0, 0, 1), 0.01, m)
    sim = Simulation(b.build(), damping=0.0)
    with pytest.raises(ValueError, match="size-dependent bonds"):
        export_script(sim.scene, sim, tmp_path, [Phase(1)])


def test_an_adhesive_wall_or_tool_is_refused(tmp_path):
    """Yade has no adhesion of particles to facets or walls: a scene with one is not exported
    rather than exported without it."""
    b = SceneBuilder()
    m = b.add_material(Material(**SOIL))
    b.add_material(Material(**SOIL, adhesion_shear=2e3))
    b.add_sphere((0, 0, 1), 0.01, m)
    sim = Simulation(b.build(), damping=0.0)
    with pytest.raises(ValueError, match="adhesion"):
        export_script(sim.scene, sim, tmp_path, [Phase(1)])

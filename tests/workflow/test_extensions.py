"""Model extensions of the cause catalogue that live in the scenario: each changes what it
claims, and leaves run identities alone when it is off."""
import numpy as np
import pytest

from soilbin.workflow.scenario.bed import bed_key, build_loose_bed, settled_bed
from soilbin.workflow.discrepancy.causes import CAUSES, EXTENSIONS
from soilbin.workflow.campaign.config import get_path, load_experiments, resolve_run
from soilbin.workflow.campaign.run import physics_parameters, run_id

from tiny import tiny_config


@pytest.fixture(scope="module")
def exp(tmp_path_factory):
    return load_experiments(tiny_config(tmp_path_factory.mktemp("ext")))


def _spec(exp, **overrides):
    return resolve_run(exp, "tiny", "medium", 2.0, "cohesion", overrides)


def test_every_catalogue_extension_is_a_parameter_of_a_run(exp):
    spec = _spec(exp).model_dump()
    for effect, entry in CAUSES.items():
        for name in entry["extensions"]:
            path = EXTENSIONS[name].parameter
            try:
                get_path(spec, path)
            except KeyError:
                pytest.fail(f"{effect}: extension {name}: {path} is not a run parameter")


ADHESION_KEYS = [f"base.{surface}.adhesion_{kind}" for surface in ("walls", "tool_material")
                 for kind in ("normal", "shear", "fragile")]


def test_options_that_are_off_do_not_change_run_or_bed_identity(exp):
    spec = _spec(exp)
    assert spec.base.particles.size_scale is None
    assert spec.base.settling.deposition_friction_deg is None
    same = _spec(exp, **{"base.particles.size_scale": None}, **dict.fromkeys(ADHESION_KEYS))
    assert run_id(same) == run_id(spec) and bed_key(same.base) == bed_key(spec.base)
    # the keys that are off are not among the parameters the run id hashes
    base = physics_parameters(spec)["base"]
    assert not {k.rsplit(".", 1)[1] for k in ADHESION_KEYS} & (set(base["walls"])
                                                                | set(base["tool_material"]))
    finer = _spec(exp, **{"base.particles.size_scale": 0.8})
    assert run_id(finer) != run_id(spec) and bed_key(finer.base) != bed_key(spec.base)


def test_particle_size_scale_gives_finer_clumps_of_the_same_solid_volume(exp):
    base, finer = _spec(exp).base, _spec(exp, **{"base.particles.size_scale": 0.8}).base
    a, b = build_loose_bed(base), build_loose_bed(finer)
    assert b.n_bodies == round(base.particles.count / 0.8**3)
    assert b.spheres.radius.max() == pytest.approx(0.8 * a.spheres.radius.max(), rel=0.05)
    assert b.bodies.mass.sum() == pytest.approx(a.bodies.mass.sum(), rel=0.05)


def test_low_deposition_friction_settles_a_denser_bed(exp, tmp_path):
    loose = settled_bed(_spec(exp).base, tmp_path)[1]
    dense = settled_bed(_spec(exp, **{"base.settling.deposition_friction_deg": 5.0}).base,
                        tmp_path)[1]
    assert dense.porosity < loose.porosity - 0.02
    assert dense.bulk_density > loose.bulk_density


def test_cohesion_scale_multiplies_both_cohesions(exp):
    from soilbin.workflow.scenario.tool_pass import soil_model_material

    spec = _spec(exp, **{"model.cohesion_scale": 3.0})
    m = soil_model_material(spec.base, spec.model)
    assert m.normal_cohesion == pytest.approx(3.0 * spec.model.normal_cohesion)
    assert m.shear_cohesion == pytest.approx(3.0 * spec.model.shear_cohesion)
    assert np.isfinite(m.normal_cohesion)


def test_contact_damping_reaches_the_pass_material_and_keeps_the_bed(exp):
    from soilbin.workflow.scenario.tool_pass import soil_model_material

    spec = _spec(exp)
    assert spec.base.contact.viscous_damping is None
    assert soil_model_material(spec.base, spec.model).viscous_damping == 0.0
    damped = _spec(exp, **{"base.contact.viscous_damping": 0.3})
    assert soil_model_material(damped.base, damped.model).viscous_damping == 0.3
    assert run_id(damped) != run_id(spec)
    assert bed_key(damped.base) == bed_key(spec.base)  # dashpots act in the pass only


def test_tool_adhesion_and_friction_reach_the_pass_materials_and_keep_the_bed(exp):
    """The tool's friction angle and the adhesion keys of the tool and the walls become the
    pass materials (rows 1 and 2 of the scene: walls, tool); they act in the pass only."""
    from soilbin.engine.contact.registry import (C_FRAGILE, COULOMB, P_ADHESION_NORMAL,
                                                 P_ADHESION_SHEAR,
                                                 P_TAN_PHI, S_COHESION, S_TANGENTIAL,
                                                 model_names, pair_models)
    from soilbin.engine.materials import material_table
    from soilbin.workflow.scenario.tool_pass import (has_adhesion, soil_model_material,
                                                     surface_material)

    spec = _spec(exp)
    sticky = _spec(exp, **{"base.tool_material.adhesion_normal": 2e3,
                           "base.tool_material.adhesion_shear": 1e3,
                           "base.tool_material.friction_angle_deg": 20.0})
    walls = _spec(exp, **{"base.walls.adhesion_shear": 5e2, "base.walls.adhesion_fragile": False})
    assert not has_adhesion(spec.base) and has_adhesion(sticky.base) and has_adhesion(walls.base)
    for other in (sticky, walls):
        assert run_id(other) != run_id(spec) and bed_key(other.base) == bed_key(spec.base)

    def pair(s):
        density = s.base.particles.density
        return pair_models(material_table([soil_model_material(s.base, s.model),
                                           surface_material(s.base.walls, density),
                                           surface_material(s.base.tool_material, density)]))

    adhesion = model_names("cohesion")["adhesion"]
    plain, models = pair(spec), pair(sticky)
    assert plain.choice[0, 2, S_TANGENTIAL] == COULOMB and plain.choice[0, 2, S_COHESION] == 0
    assert plain.param[0, 2, P_TAN_PHI] == pytest.approx(np.tan(np.radians(30.0)), rel=1e-15)
    assert models.choice[0, 2, S_COHESION] == adhesion and models.choice[0, 1, S_COHESION] == 0
    assert models.param[0, 2, P_TAN_PHI] == pytest.approx(np.tan(np.radians(20.0)), rel=1e-15)
    assert (models.param[0, 2, P_ADHESION_NORMAL], models.param[0, 2, P_ADHESION_SHEAR]) == (
        2e3, 1e3)
    assert pair(walls).choice[0, 1, S_COHESION] == adhesion
    assert pair(walls).param[0, 1, P_ADHESION_SHEAR] == 5e2
    # fragile unless the surface says otherwise
    assert models.choice[0, 2, C_FRAGILE] == 1 and pair(walls).choice[0, 1, C_FRAGILE] == 0

"""Model extensions of the cause catalogue that live in the scenario: each changes what it
claims, and leaves run identities alone when it is off."""
import numpy as np
import pytest

from soilbin.workflow.scenario.bed import bed_key, build_loose_bed, settled_bed
from soilbin.workflow.discrepancy.causes import CAUSES, EXTENSIONS
from soilbin.workflow.campaign.config import get_path, load_experiments, resolve_run
from soilbin.workflow.campaign.run import run_id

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


def test_options_that_are_off_do_not_change_run_or_bed_identity(exp):
    spec = _spec(exp)
    assert spec.base.particles.size_scale is None and spec.base.settling.deposition_friction_deg is None
    same = _spec(exp, **{"base.particles.size_scale": None})
    assert run_id(same) == run_id(spec) and bed_key(same.base) == bed_key(spec.base)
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

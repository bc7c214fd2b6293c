"""Model extensions of the cause catalogue that live in the scenario: each changes what it
claims, and leaves run identities alone when it is off."""
import hashlib
import json

import numpy as np
import pytest

from soilbin.engine.sizes import UniformRadii
from soilbin.workflow.scenario.bed import bed_key, build_loose_bed, radius_distribution, settled_bed
from soilbin.workflow.discrepancy.causes import CAUSES, MECHANISMS
from soilbin.workflow.campaign.config import (ConfigError, RunSpec, get_path, load_experiments,
                                             resolve_run)
from soilbin.workflow.campaign.run import physics_parameters, run_id

from tiny import ROOT, tiny_config


@pytest.fixture(scope="module")
def exp(tmp_path_factory):
    return load_experiments(tiny_config(tmp_path_factory.mktemp("ext")))


def _spec(exp, **overrides):
    return resolve_run(exp, "tiny", "medium", 2.0, "cohesion", overrides)


def test_every_catalogue_mechanism_sets_run_parameters_at_its_signature_levels(exp):
    models = {m: exp.models[m].law for m in exp.models}
    for effect, entry in CAUSES.items():
        assert set(entry["mechanisms"]) <= set(MECHANISMS), effect
    for name, mech in MECHANISMS.items():
        current = mech.off if mech.off is not None else get_path(_spec(exp).model_dump(),
                                                                 mech.parameter)
        for value in mech.levels(current):
            assert mech.lower <= value <= mech.upper and value != current, name
            for model, law in models.items():
                spec = resolve_run(exp, "tiny", "medium", 2.0, model,
                                   mech.overrides(value, models)).model_dump()
                got = [get_path(spec, k) for k in mech.keys]
                if mech.acts_on(law):
                    assert got == pytest.approx([value] * len(mech.keys)), (name, model)
                    assert all(get_path(spec, k) == v for k, v in mech.fixed.items()
                               if not isinstance(v, dict)), (name, model)
                else:  # a mechanism of the wet soil leaves the dry soil's runs as they were
                    assert run_id(RunSpec.model_validate(spec)) == run_id(
                        resolve_run(exp, "tiny", "medium", 2.0, model)), (name, model)


def test_tool_adhesion_acts_on_the_wet_soil_only_sliding_in_tension_and_shear_alike(exp):
    models = {m: exp.models[m].law for m in exp.models}
    overrides = MECHANISMS["tool_adhesion"].overrides(4000.0, models)
    assert set(overrides) == {f"models.cohesion.base.tool_material.adhesion_{k}"
                              for k in ("normal", "shear", "fragile")}
    wet = resolve_run(exp, "tiny", "small", 1.0, "cohesion", overrides).base.tool_material
    assert (wet.adhesion_normal, wet.adhesion_shear, wet.adhesion_fragile) == (4000.0, 4000.0,
                                                                               False)
    dry = resolve_run(exp, "tiny", "small", 1.0, "friction", overrides)
    assert run_id(dry) == run_id(resolve_run(exp, "tiny", "small", 1.0, "friction"))


def test_an_override_scoped_to_an_unknown_soil_model_names_the_allowed_ones(exp):
    with pytest.raises(ConfigError, match=r"no soil model 'wet'.*\['cohesion', 'friction'\]"):
        resolve_run(exp, "tiny", "small", 1.0, "friction", {"models.wet.base.contact.young": 1e6})
    with pytest.raises(ConfigError, match="must start with 'base.' or 'model.'"):
        resolve_run(exp, "tiny", "small", 1.0, "friction", {"models.cohesion.young": 1e6})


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


# physics_parameters of every run of the shipped experiments.yaml (both presets, the whole
# matrix), recorded before the size distributions and size-dependent bonds existed: options
# that are off must leave them, and so the run ids, unchanged
SHIPPED_PHYSICS_DIGEST = "068c0ddf5963220e91295f3c2c762f2c8e15288f04fcdd10b9dc5bd0d1be118f"


def test_physics_parameters_of_the_shipped_campaign_are_unchanged():
    shipped = load_experiments(ROOT / "experiments.yaml")
    params = [physics_parameters(resolve_run(shipped, p, t, v, m))
              for p in sorted(shipped.presets) for t in shipped.campaign.tools
              for v in shipped.campaign.speeds for m in shipped.campaign.models]
    text = json.dumps(params, sort_keys=True)
    assert hashlib.sha256(text.encode()).hexdigest() == SHIPPED_PHYSICS_DIGEST


SIZE_KEYS_OFF = {"base.particles.size_distribution": None,
                 "model.cohesion_size_exponent": None, "model.cohesion_reference_radius": None}
LOGNORMAL = {"kind": "lognormal", "median": 0.012, "sigma": 0.2, "basis": "number"}


def test_size_distribution_and_bond_size_keys_off_keep_run_and_bed_identity(exp):
    spec = _spec(exp)
    same = _spec(exp, **SIZE_KEYS_OFF)
    assert physics_parameters(same) == physics_parameters(spec)
    assert run_id(same) == run_id(spec) and bed_key(same.base) == bed_key(spec.base)
    graded = _spec(exp, **{"base.particles.size_distribution": LOGNORMAL})
    assert run_id(graded) != run_id(spec) and bed_key(graded.base) != bed_key(spec.base)
    sized = _spec(exp, **{"model.cohesion_size_exponent": -1.0,
                          "model.cohesion_reference_radius": 0.01})
    assert run_id(sized) != run_id(spec)
    assert bed_key(sized.base) == bed_key(spec.base)  # bonds are set after settling


def test_default_size_distribution_is_the_uniform_one_of_radius_min_and_max(exp):
    p = _spec(exp).base.particles
    assert radius_distribution(p) == UniformRadii(p.radius_min, p.radius_max)


def _equivalent_radii(scene, density):
    """Radius [m] of the sphere of each clump's volume (the clump volume rule), sorted."""
    return np.sort(np.cbrt(3.0 * scene.bodies.mass / (4.0 * np.pi * density)))


SIEVE = {"kind": "sieve", "radii": [0.008, 0.012, 0.02], "passing": [0.0, 0.4, 1.0]}
GRADED = pytest.mark.parametrize("sizes", [LOGNORMAL, SIEVE], ids=["lognormal", "sieve"])


@GRADED
@pytest.mark.parametrize("scale", [None, 0.8])
def test_the_bed_draws_its_clumps_from_the_size_distribution(exp, sizes, scale):
    spec = _spec(exp, **{"base.particles.size_distribution": sizes,
                         "base.particles.size_scale": scale})
    p = spec.base.particles
    scene = build_loose_bed(spec.base)
    assert scene.n_bodies == p.scaled()[0]
    # the clumps keep the volume of the spheres drawn first from the bed's seed (rtol: the
    # mass is density x volume, recomputed from the scaled template)
    drawn = np.sort(radius_distribution(p).sample(scene.n_bodies,
                                                  np.random.default_rng(spec.base.seed)))
    np.testing.assert_allclose(_equivalent_radii(scene, p.density), drawn, rtol=1e-9)


@GRADED
def test_size_scale_multiplies_the_radii_of_every_distribution(exp, sizes):
    plain = _spec(exp, **{"base.particles.size_distribution": sizes}).base.particles
    finer = _spec(exp, **{"base.particles.size_distribution": sizes,
                          "base.particles.size_scale": 0.8}).base.particles
    a, b = radius_distribution(plain), radius_distribution(finer)
    assert (b.lower, b.upper) == pytest.approx((0.8 * a.lower, 0.8 * a.upper), rel=1e-12)
    assert finer.scaled()[1:] == pytest.approx((b.lower, b.upper), rel=1e-12)
    np.testing.assert_allclose(b.sample(1000, np.random.default_rng(1)),
                               0.8 * a.sample(1000, np.random.default_rng(1)), rtol=1e-12)
    if sizes["kind"] == "lognormal":  # default truncation: median exp(-+3 sigma)
        assert (a.lower, a.upper) == pytest.approx((0.012 * np.exp(-0.6), 0.012 * np.exp(0.6)))


def test_bond_size_keys_reach_the_soil_material(exp):
    from soilbin.workflow.scenario.tool_pass import soil_model_material

    spec = _spec(exp)
    off = soil_model_material(spec.base, spec.model)
    assert (off.cohesion_size_exponent, off.cohesion_reference_radius) == (0.0, 0.0)
    sized = _spec(exp, **{"model.cohesion_size_exponent": -1.0,
                          "model.cohesion_reference_radius": 0.01})
    m = soil_model_material(sized.base, sized.model)
    assert (m.cohesion_size_exponent, m.cohesion_reference_radius) == (-1.0, 0.01)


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

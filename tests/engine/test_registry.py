"""The contact-model registry: slot names, model ids and Yade's combination rules."""
import math

import numpy as np
import pytest

from soilbin.engine import Material
from soilbin.engine.contact.registry import (
    C_BONDABLE,
    C_FRAGILE,
    MODELS,
    N_CHOICES,
    P_DAMPING_RATIO,
    SLOTS,
    model_names,
    pair_models,
)
from soilbin.engine.materials import material_table

FRICT = Material(1e7, 0.3, math.radians(30), 2600.0)
COH = Material(1e7, 0.3, math.radians(30), 2600.0, kind="cohfrict", normal_cohesion=1e3,
               shear_cohesion=1e3, moment_law=True)


def names(models, a, b):
    by_id = {slot: {i: n for n, i in model_names(slot).items()} for slot in SLOTS}
    return {slot: by_id[slot][int(models.choice[a, b, s])] for s, slot in enumerate(SLOTS)}


def test_every_slot_numbers_its_models_once_and_none_is_zero():
    for slot in SLOTS:
        ids = model_names(slot)
        assert ids["none"] == 0
        assert len(set(ids.values())) == len(ids)
    assert {m.slot for m in MODELS} <= set(SLOTS)
    with pytest.raises(ValueError, match="slots: normal, tangential"):
        model_names("adhesion")


def test_yades_two_laws_and_the_dashpots_are_rows_of_choices():
    models = pair_models(material_table([FRICT, COH, Material(1e7, 0.3, 0.5, 2600.0,
                                                              viscous_damping=0.2)]))
    assert models.choice.dtype == np.int64 and models.choice.shape == (3, 3, N_CHOICES)
    assert names(models, 0, 0) == dict(normal="hooke", tangential="coulomb", rolling="none",
                                       twisting="none", damping="none", cohesion="none")
    assert names(models, 1, 1) == dict(normal="hooke", tangential="adhesive_coulomb",
                                       rolling="elastic_plastic", twisting="elastic_plastic",
                                       damping="none", cohesion="bond")
    # a frict partner makes the pair frictional, whichever side it is on
    assert names(models, 0, 1) == names(models, 1, 0) == names(models, 0, 0)
    # the larger damping ratio: a steel tool without dashpots still meets the soil's
    assert names(models, 2, 0)["damping"] == "dashpot"
    assert models.param[0, 2, P_DAMPING_RATIO] == models.param[2, 0, P_DAMPING_RATIO] == 0.2
    assert models.choice[1, 1, C_BONDABLE] == 1 and models.choice[0, 1, C_BONDABLE] == 0
    assert models.choice[1, 1, C_FRAGILE] == 1


def test_moments_need_both_materials_to_carry_them():
    plain = Material(1e7, 0.3, math.radians(30), 2600.0, kind="cohfrict", moment_law=False)
    models = pair_models(material_table([COH, plain]))
    assert names(models, 0, 1)["rolling"] == names(models, 0, 1)["twisting"] == "none"
    assert names(models, 0, 1)["cohesion"] == "bond"

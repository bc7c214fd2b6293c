"""The study's own pattern (workflow.discrepancy.pattern): a signature shaped like Table 2's
wet width contrast reproduces it, a uniform one cannot, one of the opposite sign cannot."""
import numpy as np
import pandas as pd
import pytest

from soilbin.workflow.discrepancy.causes import MECHANISMS
from test_evidence import as_signatures
from soilbin.workflow.discrepancy.pattern import TABLE_2, pattern_table, table_residuals

LAWS = dict(friction="frict", cohesion="cohfrict")


def _conditions():
    return pd.DataFrame([dict(tool=t, speed_m_s=v, model=m) for m in LAWS
                         for t in ("small", "medium", "large") for v in (0.5, 1.0, 2.0)])


def _signatures(changes):
    """A signature file whose mechanisms change ln S linearly on the search axis by
    ``changes`` {mechanism: ln change per unit of u (N,)}, one bed."""
    c = _conditions()
    ln_s, u, centre = [], [], []
    for name, g in changes.items():
        mech = MECHANISMS[name]
        u0 = mech.to_unit(mech.lower) + 0.5 * (mech.to_unit(mech.upper) - mech.to_unit(mech.lower))
        points = u0 + mech.step * np.array([-1.0, 0.0, 1.0])
        ln_s.append([(6.0 + g * (p - u0))[:, None] for p in points])
        u.append(points)
        centre.append(1)
    return as_signatures(c, list(changes), ln_s, u, centre)


def test_table_residuals_are_the_studys_signed_errors():
    r = table_residuals(_conditions(), LAWS)
    assert np.exp(r[-1]) - 1 == pytest.approx(TABLE_2[("large", "cohfrict")][2] / 100)
    assert np.isnan(table_residuals(pd.DataFrame([dict(tool="tiny", speed_m_s=1.0,
                                                       model="friction")]), LAWS)).all()


def test_a_signature_of_the_tables_shape_can_a_uniform_or_opposite_one_cannot():
    c = _conditions()
    r = table_residuals(c, LAWS)
    wet_large = ((c.model == "cohesion") & (c.tool == "large")).to_numpy().astype(float)
    uniform = np.ones(len(c))
    table = pattern_table(_signatures(dict(
        tool_adhesion=-r / MECHANISMS["tool_adhesion"].step,  # the table itself, one step away
        friction_angle=0.02 * uniform, bond_strength=-0.3 * wet_large)), LAWS).set_index(
        "mechanism")
    assert table.loc["tool_adhesion", "verdict"] == "can"
    assert table.loc["tool_adhesion", "contrast"] == pytest.approx(1.0, abs=0.02)
    assert table.loc["tool_adhesion", "r2"] > 0.99
    assert table.loc["friction_angle", "verdict"] == "cannot"
    assert abs(table.loc["friction_angle", "contrast"]) < 1e-9
    # the wet large sweep's signature raises it: the best value raises it, reproducing the
    # contrast partly or fully but never with the wrong sign
    assert table.loc["bond_strength", "contrast"] > 0

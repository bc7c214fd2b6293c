"""Shapes a design cannot tell apart are one group, never decided by order.

With two speeds a linear and a quadratic speed trend take the same two values: the verdict
names the group and gives the causes and extensions of both. The truths here are plain
formulas of the factors, with replicate noise drawn per sample, independent of the
detector's regressors and of ``synth``; the effect sizes come from 10-40 % of draught."""
import numpy as np
import pandas as pd
import pytest

from soilbin.workflow.discrepancy.causes import CAUSES
from soilbin.workflow.discrepancy.diagnose import diagnose, explain

TOOLS = {"small": 0.10, "medium": 0.23, "large": 0.30}
SOILS = {"friction": 2.0, "cohesion": 15.0}


def _conditions(speeds, rng, truth, cv=0.08, n=5):
    """One row per condition: a DEM-like draught S, and M from ``truth(width, speed,
    moisture)`` = ln(M/S) with ``n`` replicate samples of relative scatter ``cv``."""
    rows = []
    for tool, w in TOOLS.items():
        for soil, moisture in SOILS.items():
            for v in speeds:
                s = 2000.0 * w * (1 + 0.15 * v) * (1.6 if soil == "cohesion" else 1.0)
                m = s * np.exp(truth(w, v, moisture)) * (1 + cv * rng.standard_normal(n))
                rows.append(dict(tool=tool, model=soil, width_m=w, speed_m_s=v,
                                 moisture_pct=moisture, simulated_N=s,
                                 simulated_se_N=0.01 * s, measured_N=m.mean(),
                                 measured_std_N=m.std(ddof=1), measured_n=n))
    return pd.DataFrame(rows)


def test_two_speeds_name_the_speed_group_with_the_causes_of_both():
    rng = np.random.default_rng(11)
    named = 0
    for trial in range(10):
        size = rng.uniform(0.10, 0.40)  # the measured draught grows by this much from 1 to 2 m/s
        d = diagnose(_conditions((1.0, 2.0), rng,
                                 lambda w, v, m: np.log1p(size) * (v == 2.0)), n_boot=199,
                     seed=trial)
        v = d.verdict
        assert v["ambiguous"] == [["speed_linear", "speed_quadratic"]]
        effects = v["effect"] if isinstance(v["effect"], list) else [v["effect"]]
        if "speed_linear" in effects:
            named += 1
            assert "speed_quadratic" not in effects  # tested once, under the group's first name
            for e in ("speed_linear", "speed_quadratic"):
                assert CAUSES[e]["cause"] in v["cause"]
                assert set(CAUSES[e]["mechanisms"]) <= set(v["mechanisms"])
            text = explain(d)
            assert "cannot tell speed_linear and speed_quadratic apart" in text
            assert "linearly" not in text and "square of the speed" not in text
    assert named >= 9


@pytest.mark.parametrize("speeds", [(0.5, 1.0, 2.0), (1.0, 2.0, 3.0)])
def test_three_speeds_tell_the_speed_shapes_apart(speeds):
    d = diagnose(_conditions(speeds, np.random.default_rng(3), lambda w, v, m: 0.0), n_boot=99)
    assert d.verdict["ambiguous"] == []
    scored = {e["name"] for e in d.effects}
    assert {"speed_linear", "speed_quadratic"} <= scored


def test_the_weights_of_every_candidate_sum_to_one_and_name_the_verdict_model():
    rng = np.random.default_rng(5)
    d = diagnose(_conditions((0.5, 1.0, 2.0), rng, lambda w, v, m: 0.3 * (w - 0.1) / 0.2),
                 n_boot=199)
    weights = d.verdict["weights"]
    assert set(weights) == {e["name"] for e in d.effects}
    assert sum(weights.values()) == pytest.approx(1.0)
    assert weights[d.verdict["model"]] == d.verdict["weight"]
    heaviest = max(weights, key=weights.get)
    text = explain(d)
    assert (f"the model of the largest BIC weight is {heaviest}" in text) == (
        heaviest != d.verdict["model"])

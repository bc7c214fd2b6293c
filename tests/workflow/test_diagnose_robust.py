"""The diagnosis on data a real soil bin gives: heavy-tailed and heteroscedastic replicates,
two replicates, a tool or a speed missing.

Truths are plain formulas of the factors, replicate noise drawn per sample here (normal, or
Student's t with 3 degrees of freedom scaled to unit variance), independent of the detector's
regressors and of ``synth``; effect sizes are changes of draught of 15-50 %. Measured over 20
trials per size (the closing note of the issue has the table): false alarms 0 of 200 in every
case; width and moisture at 30 % found in 14-20 of 20 (14 with two tools only), at 50 % in
18-20."""
import numpy as np
import pandas as pd
import pytest

from soilbin.workflow.discrepancy.diagnose import ALPHA, diagnose

TOOLS = {"small": 0.10, "medium": 0.23, "large": 0.30}
SOILS = {"friction": 2.0, "cohesion": 15.0}
CASES = dict(
    heavy_tails=dict(noise="t3"),
    heteroscedastic=dict(cv={"friction": 0.04, "cohesion": 0.15}),
    two_replicates=dict(n=2),
    two_tools=dict(tools={"small": 0.10, "medium": 0.23}),
    two_speeds=dict(speeds=(1.0, 2.0)),
)
EFFECTS = dict(width=lambda b: lambda w, v, m: b * (w - 0.1) / 0.2,
               moisture=lambda b: lambda w, v, m: b * (m == 15.0))


def _measured(rng, truth, noise="normal", n=5, speeds=(0.5, 1.0, 2.0), tools=None, cv=None):
    """One row per condition: a DEM-like S and the mean and std of n replicates of
    ``S exp(truth(w, v, moisture))`` with relative scatter ``cv[soil]`` (default 8 %)."""
    rows = []
    for tool, w in (tools or TOOLS).items():
        for soil, moisture in SOILS.items():
            for v in speeds:
                s = 2000.0 * w * (1 + 0.15 * v) * (1.6 if soil == "cohesion" else 1.0)
                z = (rng.standard_t(3, n) / np.sqrt(3) if noise == "t3"
                     else rng.standard_normal(n))
                m = s * np.exp(truth(w, v, moisture)) * (1 + (cv or {}).get(soil, 0.08) * z)
                rows.append(dict(tool=tool, model=soil, width_m=w, speed_m_s=v,
                                 moisture_pct=moisture, simulated_N=s, simulated_se_N=0.01 * s,
                                 measured_N=m.mean(), measured_std_N=m.std(ddof=1),
                                 measured_n=n))
    return pd.DataFrame(rows)


@pytest.mark.slow  # 200 data sets of pure noise per case
@pytest.mark.parametrize("case", sorted(CASES))
def test_false_alarms_stay_at_alpha(case):
    rng = np.random.default_rng(sorted(CASES).index(case))
    alarms = sum(diagnose(_measured(rng, lambda w, v, m: 0.0, **CASES[case]), n_boot=199,
                          seed=s).verdict["effect"] != [] for s in range(200))
    assert alarms / 200 <= ALPHA + 0.02


@pytest.mark.parametrize("effect", sorted(EFFECTS))
@pytest.mark.parametrize("case", sorted(CASES))
def test_a_50_percent_effect_is_found(case, effect):
    rng = np.random.default_rng(10 * sorted(CASES).index(case) + sorted(EFFECTS).index(effect))
    found = 0
    for trial in range(10):
        b = np.log(1.5) * rng.choice([-1.0, 1.0])
        v = diagnose(_measured(rng, EFFECTS[effect](b), **CASES[case]), n_boot=199,
                     seed=trial).verdict
        found += effect in v["effect"]
    assert found >= 8

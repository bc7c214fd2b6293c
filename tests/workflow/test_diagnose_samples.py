"""``n`` that counts the samples of a force series is never taken as independent replicates.

The measured means come from one AR(1) force series per condition (plain formulas here,
independent of ``synth``): 300 samples with lag-one correlation 0.98, so the mean's error is
about sqrt((1 + 0.98) / (1 - 0.98) / 300) = 0.57 of the series' standard deviation, not
1/sqrt(300) = 0.058 of it."""
import numpy as np
import pandas as pd
import pytest

from soilbin.workflow.analysis.measured import MeasuredDataError, load_measured
from soilbin.workflow.discrepancy.diagnose import ALPHA, diagnose

TOOLS = {"small": 0.10, "medium": 0.23, "large": 0.30}
SOILS = {"friction": 2.0, "cohesion": 15.0}
SPEEDS = (0.5, 1.0, 2.0)
N, RHO, CV = 300, 0.98, 0.15


def _series_conditions(rng, kind):
    rows = []
    for tool, w in TOOLS.items():
        for soil, moisture in SOILS.items():
            for v in SPEEDS:
                s = 2000.0 * w * (1 + 0.15 * v) * (1.6 if soil == "cohesion" else 1.0)
                z = np.empty(N)
                z[0] = rng.standard_normal()
                for i in range(1, N):
                    z[i] = RHO * z[i - 1] + np.sqrt(1 - RHO ** 2) * rng.standard_normal()
                force = s * (1 + CV * z)
                rows.append(dict(tool=tool, model=soil, width_m=w, speed_m_s=v,
                                 moisture_pct=moisture, simulated_N=s, simulated_se_N=0.0,
                                 measured_N=force.mean(), measured_std_N=force.std(ddof=1),
                                 measured_n=N, measured_n_kind=kind))
    return pd.DataFrame(rows)


def test_samples_are_not_replicates():
    rng = np.random.default_rng(3)
    data = _series_conditions(rng, "samples")
    d = diagnose(data, n_boot=199).verdict
    assert d["effect"] == [] and d["lack_of_fit"] == dict(
        detected=False, p_value=None, where=[], shares=[], alike={}, testable=False)
    # read as replicates, the same file claims a precision 10 times too high: a false misfit
    wrong = diagnose(data.assign(measured_n_kind="replicates"), n_boot=199).verdict
    assert wrong["lack_of_fit"]["detected"]


@pytest.mark.slow  # 200 data sets of pure noise
def test_false_alarms_with_samples_stay_at_alpha():
    rng = np.random.default_rng(4)
    alarms = sum(diagnose(_series_conditions(rng, "samples"), n_boot=199,
                          seed=s).verdict["effect"] != [] for s in range(200))
    assert alarms / 200 <= ALPHA + 0.02


def test_the_header_says_what_n_counts(tmp_path):
    rows = "tool,width_m,speed_m_s,moisture_pct,depth_m,draught_mean_N,draught_std_N,n\n" \
           "0.1,0.1,1,2,0.15,100,10,300\n"
    good = tmp_path / "good.csv"
    good.write_text("# n_kind: samples\n" + rows)
    assert load_measured(good).n_kind == "samples"
    plain = tmp_path / "plain.csv"
    plain.write_text(rows)
    assert load_measured(plain).n_kind == "replicates"
    bad = tmp_path / "bad.csv"
    bad.write_text("# source: a soil bin\n# n_kind: passes\n" + rows)
    with pytest.raises(MeasuredDataError) as e:
        load_measured(bad)
    assert str(e.value) == (f"{bad}: line 2: metadata n_kind 'passes'; allowed: replicates, "
                            f"samples (what the column n counts)")

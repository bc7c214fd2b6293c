"""Run validity: the overlap statistics of a pass and the stationarity of its steady window."""
import numpy as np
import pytest
import xarray as xr
from scipy import stats

from soilbin.workflow.campaign.dataset import _stationarity_variables
from soilbin.workflow.scenario.contact_overlaps import BIN_WIDTH, OverlapHistogram, sample_p95
from soilbin.workflow.scenario.steady_window import (
    ALPHA,
    BATCHES,
    DRIFT_LIMIT,
    batch_means,
    is_drifting,
    stationarity,
)


def _overlaps(rng, n):
    """A skewed set of relative overlaps like a pass's (most small, a tail to 0.3), with
    bonded contacts in tension (negative) among them."""
    return np.concatenate([rng.gamma(2.0, 0.02, n), -rng.uniform(0, 0.01, n // 20)])


def test_overlap_histogram_gives_the_mean_max_and_percentiles_of_the_pooled_samples():
    """Pooled over several samples, the mean and the maximum are exact and every percentile
    lies within one bin width of the sample quantile (the inverted CDF: an order statistic,
    which lies in the bin the histogram interpolates in). Negative values are left out."""
    rng = np.random.default_rng(3)
    samples = [_overlaps(rng, n) for n in (5000, 20000, 1, 12000)]
    h = OverlapHistogram()
    for s in samples:
        h.add(s)
    pooled = np.concatenate(samples)
    pooled = pooled[pooled >= 0]
    assert h.n == pooled.size
    assert h.mean() == pytest.approx(pooled.mean(), rel=1e-12)
    assert h.largest == pooled.max()
    for q in (5, 50, 95, 99, 99.9):
        exact = np.percentile(pooled, q, method="inverted_cdf")
        assert abs(h.percentile(q) - exact) <= BIN_WIDTH, q
    summary = h.summary("soil")
    assert summary["overlap_soil_p95"] == h.percentile(95) and summary["overlap_soil_n"] == h.n
    assert sample_p95(samples[0]) == pytest.approx(np.percentile(samples[0][samples[0] >= 0], 95))


def test_overlaps_beyond_the_radius_and_an_empty_histogram():
    h = OverlapHistogram()
    assert np.isnan(h.mean()) and np.isnan(h.percentile(95)) and np.isnan(h.largest)
    assert np.isnan(sample_p95(np.array([-0.01])))
    h.add(np.array([-0.2]))  # a bond in tension only: still empty
    assert h.n == 0
    h.add(np.concatenate([np.full(90, 0.05), np.linspace(1.2, 1.6, 10)]))
    assert h.largest == 1.6
    assert 1.0 <= h.percentile(95) <= 1.6  # in the overflow bin, between 1 and the maximum
    assert h.percentile(50) == pytest.approx(0.05, abs=BIN_WIDTH)


def _window(n=68, length=0.34, start=0.12):
    return start + np.linspace(0.0, length, n)


def test_a_noiseless_ramp_gives_its_slope_and_the_change_across_the_window():
    travel = _window()
    draught = 200.0 + 500.0 * (travel - travel[0])
    r = stationarity([(travel, draught)])
    assert r["draught_slope"] == pytest.approx(500.0, rel=1e-10)
    assert r["draught_slope_high"] - r["draught_slope_low"] == pytest.approx(0.0, abs=1e-6)
    assert r["draught_slope_dof"] == BATCHES - 2
    assert r["draught_window_change"] == pytest.approx(500.0 * 0.34 / draught.mean(), rel=1e-10)
    thirds = np.array_split(draught, 3)
    assert r["draught_thirds_ratio"] == pytest.approx(thirds[2].mean() / thirds[0].mean())
    assert r["non_stationary"] == 1


def test_a_noisy_ramp_is_flagged_and_its_interval_covers_the_true_slope_at_the_stated_rate():
    """A ramp of 600 N/m (the smoke campaign's order: 200 N to 400 N across a 0.34 m window)
    under white noise of 60 N per sample: the slope's interval holds the true slope in
    1 - ALPHA of 2000 seeds (binomial sd 0.005: +-0.016 is 3.2 sd), and the series are flagged
    at the power of the t test on 3 degrees of freedom (non-central t: 0.998; at least 0.99
    asked: 20 misses allowed where 3 are expected)."""
    rng = np.random.default_rng(11)
    travel = _window()
    slope, covered, flagged = 600.0, 0, 0
    for _ in range(2000):
        draught = 200.0 + slope * (travel - travel[0]) + rng.normal(0.0, 60.0, travel.size)
        r = stationarity([(travel, draught)])
        covered += r["draught_slope_low"] <= slope <= r["draught_slope_high"]
        flagged += r["non_stationary"]
    assert covered / 2000 == pytest.approx(1 - ALPHA, abs=0.016)
    assert flagged >= 0.99 * 2000


def test_a_stationary_noisy_series_is_flagged_at_the_nominal_rate():
    """White noise about 300 N with a spread like the smoke runs' (cv 0.5 per sample, 34
    samples: the batch means are independent, as the interval assumes): the slope's interval
    excludes 0 in ALPHA of 4000 seeds (binomial sd 0.0034: +-0.011 is 3.2 sd), and the flag,
    which also needs a change above DRIFT_LIMIT, fires at most that often (here nearly as
    often: at this noise a significant slope is a large one)."""
    rng = np.random.default_rng(5)
    travel = _window(n=34)
    significant = flagged = 0
    for _ in range(4000):
        r = stationarity([(travel, rng.normal(300.0, 150.0, travel.size))])
        significant += r["draught_slope_low"] > 0 or r["draught_slope_high"] < 0
        flagged += r["non_stationary"]
    assert significant / 4000 == pytest.approx(ALPHA, abs=0.011)
    assert flagged <= significant and flagged / 4000 == pytest.approx(ALPHA, abs=0.011)


def test_the_interval_is_the_t_interval_of_the_batch_means():
    """The slope and its interval from an independent least-squares fit of the batch means."""
    rng = np.random.default_rng(2)
    travel = _window(n=50)
    draught = 300.0 + rng.normal(0, 40.0, travel.size)
    r = stationarity([(travel, draught)])
    fit = stats.linregress(batch_means(travel), batch_means(draught))
    half = stats.t.ppf(1 - ALPHA / 2, BATCHES - 2) * fit.stderr
    assert r["draught_slope"] == pytest.approx(fit.slope, rel=1e-12)
    assert r["draught_slope_low"] == pytest.approx(fit.slope - half, rel=1e-12)


def test_a_small_significant_trend_is_not_flagged_and_short_windows_give_nan():
    """A quiet run whose draught changes by 5 % across the window: significant, not relevant."""
    travel = _window()
    draught = 300.0 * (1.0 + 0.05 * (travel - travel[0]) / 0.34)
    draught += np.random.default_rng(0).normal(0.0, 0.5, travel.size)
    r = stationarity([(travel, draught)])
    assert r["draught_slope_low"] > 0 and r["non_stationary"] == 0
    assert r["draught_window_change"] == pytest.approx(0.05, rel=0.05)
    assert not is_drifting(1.0, 2.0, DRIFT_LIMIT) and is_drifting(1.0, 2.0, 1.01 * DRIFT_LIMIT)
    assert not is_drifting(np.nan, np.nan, 1.0)
    short = stationarity([(travel, draught), (travel[:BATCHES - 1], draught[:BATCHES - 1])])
    assert np.isnan(short["draught_slope"]) and short["non_stationary"] == 0


def test_replicate_beds_share_one_slope_with_an_intercept_each():
    """Three beds at different levels (200, 300, 400 N) on a common ramp: the slope and its
    interval are those of a least-squares fit of every batch mean with one intercept per bed
    (solved here independently), on 3 x (5 - 1) - 1 = 11 dof; the thirds are the beds'
    means."""
    rng = np.random.default_rng(8)
    travel = _window()
    windows = [(travel, level + 400.0 * (travel - travel[0]) + rng.normal(0, 30.0, travel.size))
               for level in (200.0, 300.0, 400.0)]
    r = stationarity(windows)
    x = np.concatenate([batch_means(t) for t, _ in windows])
    y = np.concatenate([batch_means(d) for _, d in windows])
    design = np.column_stack([x] + [np.repeat(np.eye(3)[k], BATCHES) for k in range(3)])
    coef, residual, *_ = np.linalg.lstsq(design, y, rcond=None)
    dof = 3 * BATCHES - 4
    se = np.sqrt(residual[0] / dof * np.linalg.inv(design.T @ design)[0, 0])
    assert r["draught_slope_dof"] == dof == 11
    assert r["draught_slope"] == pytest.approx(coef[0], rel=1e-10)
    assert r["draught_slope_high"] - r["draught_slope"] == pytest.approx(
        stats.t.ppf(1 - ALPHA / 2, dof) * se, rel=1e-8)
    first = np.mean([np.array_split(d, 3)[0].mean() for _, d in windows])
    last = np.mean([np.array_split(d, 3)[2].mean() for _, d in windows])
    assert r["draught_thirds_ratio"] == pytest.approx(last / first, rel=1e-12)
    assert r["non_stationary"] == 1


def test_stationary_beds_at_different_levels_are_flagged_at_the_nominal_rate():
    """Three stationary beds whose levels differ as replicate beds do (sd 50 N about 300 N),
    white noise of cv 0.5: the bed intercepts take the levels out, and the pooled interval
    excludes 0 in ALPHA of 3000 conditions (binomial sd 0.004: +-0.013 is 3.2 sd)."""
    rng = np.random.default_rng(6)
    travel = _window(n=34)
    flagged = 0
    for _ in range(3000):
        levels = rng.normal(300.0, 50.0, 3)
        flagged += stationarity([(travel, rng.normal(level, 150.0, travel.size))
                                 for level in levels])["non_stationary"]
    assert flagged / 3000 == pytest.approx(ALPHA, abs=0.013)


def _run(travel, draught):
    """A run file's series as the campaign dataset reads them (all samples in the window)."""
    return xr.Dataset(dict(draught=("sample", draught), steady=("sample", np.ones_like(travel))),
                      coords=dict(travel=("sample", travel)))


def test_a_window_too_short_to_test_is_flagged_unknown_not_steady():
    """Two beds of one condition, the second with fewer samples than batches: that bed's flag
    and the condition's are -1 (unknown), not 0 (steady)."""
    travel = _window()
    ramp = 200.0 + 600.0 * (travel - travel[0])
    runs = {(0, 0, 0, 0): _run(travel, ramp), (0, 0, 0, 1): _run(travel[:3], ramp[:3])}
    own = [stationarity([(travel, ramp)]), stationarity([(travel[:3], ramp[:3])])]
    per_run = {k: np.array([[[[o[k] for o in own]]]], float)
               for k in ("draught_slope", "draught_thirds_ratio", "draught_window_change",
                         "non_stationary")}
    done = np.ones((1, 1, 1, 2), bool)
    out = _stationarity_variables(runs, per_run, done)
    assert out["non_stationary_replicate"][1].ravel().tolist() == [1, -1]
    assert out["non_stationary"][1].item() == -1 and np.isnan(out["draught_slope"][1].item())
    runs[(0, 0, 0, 1)] = _run(travel, ramp + 50.0)
    per_run["draught_slope"][..., 1] = 600.0
    out = _stationarity_variables(runs, per_run, done)
    assert out["non_stationary"][1].item() == 1
    assert out["draught_slope"][1].item() == pytest.approx(600.0, rel=1e-9)

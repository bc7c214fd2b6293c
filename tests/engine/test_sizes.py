"""Particle size distributions: the drawn radii follow the stated distribution.

Each kind is checked by a Kolmogorov-Smirnov test over N = 10,000 draws against a reference
CDF written here independently of the sampler (scipy's distributions, interpolation of the
curve, quadrature): a correct sampler passes at the 1 % level (p > 0.01), and the same test
rejects a plausible wrong distribution (p < 0.01). The seeds are fixed, so the tests are
deterministic; each wrong distribution differs from the right one by a largest CDF gap of at
least 0.04 (asserted), 2.5 times the 1 % critical value 1.63 / sqrt(N) = 0.016, so that it is
rejected with any seed, not by luck of this one.
"""
import numpy as np
import pytest
from scipy import stats
from scipy.spatial import cKDTree

from soilbin.engine.packing import sized_cloud, sphere_cloud
from soilbin.engine.sizes import LogNormalRadii, SieveRadii, UniformRadii

N = 10_000
LEVEL = 0.01
SIEVE = dict(radii=(0.005, 0.01, 0.02, 0.03), passing=(0.0, 0.2, 0.7, 1.0))


def ks_p(draws, cdf):
    return stats.kstest(draws, cdf).pvalue


def largest_gap(cdf_a, cdf_b, lo, hi):
    r = np.linspace(lo, hi, 20_001)
    return float(np.max(np.abs(cdf_a(r) - cdf_b(r))))


def truncated_lognormal_cdf(median, sigma, lo, hi):
    """CDF of ln r normal (median, sigma) truncated to [lo, hi], through scipy's truncnorm."""
    a, b = (np.log(lo) - np.log(median)) / sigma, (np.log(hi) - np.log(median)) / sigma
    law = stats.truncnorm(a, b, loc=np.log(median), scale=sigma)
    return lambda r: law.cdf(np.log(r))


def sieve_number_cdf(radii, passing):
    """Number CDF of a grading curve by number: passing interpolated linearly in ln r."""
    return lambda r: np.interp(np.log(r), np.log(radii), passing)


def sieve_mass_to_number_cdf(radii, passing, cells=200_000):
    """Number CDF of a grading curve by mass, by quadrature: dN = dM / r^3 on a fine ln r
    grid (midpoint rule; relative error far below the KS resolution)."""
    x = np.linspace(np.log(radii[0]), np.log(radii[-1]), cells + 1)
    mass = np.interp(x, np.log(radii), passing)
    number = np.concatenate([[0.0], np.cumsum(np.diff(mass) * np.exp(-3 * 0.5 * (x[1:] + x[:-1])))])
    number /= number[-1]
    return lambda r: np.interp(np.log(r), x, number)


def mass_passing(draws, sizes):
    """Mass fraction of the draws below each of ``sizes`` and its standard error (the ratio
    estimator sum(w 1[r <= s]) / sum(w), w = r^3, delta method)."""
    w = draws**3
    est, se = [], []
    for s in sizes:
        below = draws <= s
        p = w[below].sum() / w.sum()
        est.append(p)
        se.append(np.sqrt(np.mean((w * (below - p)) ** 2) / len(w)) / w.mean())
    return np.array(est), np.array(se)


def test_uniform_draws_are_the_original_generators_and_uniform():
    law = UniformRadii(0.020, 0.024)
    draws = law.sample(N, np.random.default_rng(5))
    assert np.array_equal(draws, np.random.default_rng(5).uniform(0.020, 0.024, N))
    right = stats.uniform(0.020, 0.004).cdf
    wrong = stats.uniform(0.020, 0.0044).cdf
    assert largest_gap(right, wrong, 0.02, 0.0244) >= 0.04
    assert ks_p(draws, right) > LEVEL
    assert ks_p(draws, wrong) < LEVEL


def test_sphere_cloud_is_the_uniform_sized_cloud_bit_for_bit():
    a = sphere_cloud(500, 0.02, 0.024, (0, 0, 0), (0.8, 0.5, 0.45), np.random.default_rng(2))
    b = sized_cloud(500, UniformRadii(0.02, 0.024), (0, 0, 0), (0.8, 0.5, 0.45),
                    np.random.default_rng(2))
    assert all(np.array_equal(x, y) for x, y in zip(a, b))


@pytest.mark.parametrize("sigma", [0.15, 0.4])
def test_lognormal_by_number_follows_the_truncated_lognormal(sigma):
    median, lo, hi = 0.01, 0.01 * np.exp(-2 * sigma), 0.01 * np.exp(2.5 * sigma)
    draws = LogNormalRadii(median, sigma, lo, hi, "number").sample(N, np.random.default_rng(7))
    assert draws.min() >= lo and draws.max() <= hi
    right = truncated_lognormal_cdf(median, sigma, lo, hi)
    wrong = truncated_lognormal_cdf(median, 1.25 * sigma, lo, hi)  # the spread 25 % too wide
    assert largest_gap(right, wrong, lo, hi) >= 0.04
    assert ks_p(draws, right) > LEVEL
    assert ks_p(draws, wrong) < LEVEL


def test_lognormal_by_mass_has_the_stated_mass_median_and_the_hatch_choate_number_law():
    median, sigma = 0.01, 0.3
    lo, hi = median * np.exp(-3 * sigma), median * np.exp(3 * sigma)
    draws = LogNormalRadii(median, sigma, lo, hi, "mass").sample(N, np.random.default_rng(8))
    # by number: ln r normal with median exp(ln m - 3 sigma^2), the same sigma and bounds
    right = truncated_lognormal_cdf(median * np.exp(-3 * sigma**2), sigma, lo, hi)
    wrong = truncated_lognormal_cdf(median, sigma, lo, hi)  # the mass law read as by number
    assert largest_gap(right, wrong, lo, hi) >= 0.04
    assert ks_p(draws, right) > LEVEL
    assert ks_p(draws, wrong) < LEVEL
    # by mass: half the mass below the median (4 standard errors: a 6e-5 false alarm)
    est, se = mass_passing(draws, [median])
    assert abs(est[0] - 0.5) < 4 * se[0]


def test_sieve_curve_by_number_is_interpolated_in_log_radius():
    law = SieveRadii(**SIEVE, basis="number")
    draws = law.sample(N, np.random.default_rng(9))
    assert draws.min() >= 0.005 and draws.max() <= 0.03
    right = sieve_number_cdf(SIEVE["radii"], SIEVE["passing"])
    wrong = lambda r: np.interp(r, SIEVE["radii"], SIEVE["passing"])  # noqa: E731 (linear in r)
    assert largest_gap(right, wrong, 0.005, 0.03) >= 0.04
    assert ks_p(draws, right) > LEVEL
    assert ks_p(draws, wrong) < LEVEL


def test_sieve_curve_by_mass_passes_its_fractions_by_mass():
    law = SieveRadii(**SIEVE, basis="mass")
    draws = law.sample(N, np.random.default_rng(10))
    right = sieve_mass_to_number_cdf(SIEVE["radii"], SIEVE["passing"])
    wrong = sieve_number_cdf(SIEVE["radii"], SIEVE["passing"])  # the mass curve read by number
    assert largest_gap(right, wrong, 0.005, 0.03) >= 0.04
    assert ks_p(draws, right) > LEVEL
    assert ks_p(draws, wrong) < LEVEL
    # the mass passing at the inner sieves is the curve's (4 standard errors each)
    est, se = mass_passing(draws, SIEVE["radii"][1:-1])
    np.testing.assert_array_less(np.abs(est - SIEVE["passing"][1:-1]), 4 * se)


def test_flat_stretches_of_a_sieve_curve_hold_no_particles():
    law = SieveRadii((0.01, 0.012, 0.02, 0.024), (0.0, 0.4, 0.4, 1.0), basis="number")
    draws = law.sample(N, np.random.default_rng(11))
    assert not np.any((draws > 0.012) & (draws < 0.02))
    assert np.mean(draws <= 0.012) == pytest.approx(0.4, abs=4 * np.sqrt(0.24 / N))


@pytest.mark.parametrize("law", [
    UniformRadii(0.02, 0.024), LogNormalRadii(0.01, 0.3, 0.005, 0.02),
    SieveRadii(**SIEVE)], ids=["uniform", "lognormal", "sieve"])
def test_scaling_multiplies_every_radius(law):
    base = law.sample(1000, np.random.default_rng(3))
    half = law.scaled(0.5)
    assert (half.lower, half.upper) == pytest.approx((0.5 * law.lower, 0.5 * law.upper))
    np.testing.assert_allclose(half.sample(1000, np.random.default_rng(3)), 0.5 * base,
                               rtol=1e-12)


def test_a_lognormal_cloud_has_no_overlaps_up_to_its_largest_radius():
    law = LogNormalRadii(0.01, 0.4, 0.004, 0.025, "number")
    centers, radii = sized_cloud(3000, law, (0, 0, 0), (0.8, 0.5, 0.45),
                                 np.random.default_rng(4))
    assert radii.max() > 0.9 * law.upper  # the tail reaches the bound the cells are sized for
    pairs = np.array(sorted(cKDTree(centers).query_pairs(2 * law.upper)))
    gaps = np.linalg.norm(centers[pairs[:, 0]] - centers[pairs[:, 1]], axis=1)
    assert np.all(gaps > radii[pairs[:, 0]] + radii[pairs[:, 1]])


@pytest.mark.parametrize("make, message", [
    (lambda: UniformRadii(0.03, 0.02), "need 0 < lower <= upper"),
    (lambda: LogNormalRadii(0.01, 0.0, 0.005, 0.02), "need sigma > 0"),
    (lambda: LogNormalRadii(0.01, 0.3, 0.011, 0.02), "need 0 < lower < median < upper"),
    (lambda: LogNormalRadii(0.01, 0.3, 0.005, 0.02, "volume"), "basis must be one of"),
    (lambda: SieveRadii((0.01, 0.02), (0.0, 0.9)), "from 0 to 1"),
    (lambda: SieveRadii((0.01, 0.02, 0.03), (0.0, 0.6, 0.5, 1.0)), "one passing fraction"),
    (lambda: SieveRadii((0.02, 0.01), (0.0, 1.0)), "strictly increasing"),
    (lambda: SieveRadii((0.01, 0.02, 0.03), (0.0, 0.6, 0.5)), "from 0 to 1"),
])
def test_invalid_distributions_are_refused(make, message):
    with pytest.raises(ValueError, match=message):
        make()

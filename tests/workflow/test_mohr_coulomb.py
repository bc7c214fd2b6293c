"""The Mohr-Coulomb fits: exact on exact data, and on noisy data the fitted c and phi fall
within one standard error of the truth at the nominal rate (68.3 % with known errors; the
Student-t rate with errors from the scatter)."""
import math

import numpy as np
import pytest
from scipy import stats

from soilbin.workflow.analysis.mohr_coulomb import (
    cohesion_difference,
    failure_plane,
    from_shear_tests,
    from_triaxial_tests,
    weighted_line,
)

C, PHI = 800.0, 33.0  # Pa, deg: the truth of the synthetic tests
TRIALS = 2000
# binomial standard deviation of a coverage over TRIALS is at most 0.0112; 4 of them
COVERAGE_TOLERANCE = 0.045


def test_a_line_through_exact_points_is_recovered_exactly():
    x = np.array([1.0, 2.0, 4.0, 7.0])
    fit = weighted_line(x, 3.0 + 0.5 * x, np.full(4, 0.1))
    assert fit.intercept == pytest.approx(3.0, abs=1e-12)
    assert fit.slope == pytest.approx(0.5, abs=1e-12)
    assert fit.chi2 == pytest.approx(0.0, abs=1e-20)


def test_shear_and_triaxial_fits_of_exact_data_give_c_and_phi():
    sigma = np.array([3e3, 6e3, 9e3])
    tau = C + sigma * math.tan(math.radians(PHI))
    shear = from_shear_tests(sigma, tau, 0.01 * tau)
    assert shear.c == pytest.approx(C, rel=1e-9)
    assert shear.phi_deg == pytest.approx(PHI, rel=1e-9)
    n_phi = (1 + math.sin(math.radians(PHI))) / (1 - math.sin(math.radians(PHI)))
    sigma_1 = n_phi * sigma + 2 * C * math.sqrt(n_phi)
    tri = from_triaxial_tests(sigma, sigma_1, sigma, absolute=False)
    assert tri.c == pytest.approx(C, rel=1e-9)
    assert tri.phi_deg == pytest.approx(PHI, rel=1e-9)


def test_failure_circles_of_the_envelope_touch_it_at_the_failure_plane_stresses():
    sigma_3 = np.array([2e3, 5e3, 11e3])
    n_phi = (1 + math.sin(math.radians(PHI))) / (1 - math.sin(math.radians(PHI)))
    sigma_1 = n_phi * sigma_3 + 2 * C * math.sqrt(n_phi)
    sigma_n, tau = failure_plane(sigma_3, sigma_1, PHI)
    assert tau == pytest.approx(C + sigma_n * math.tan(math.radians(PHI)), rel=1e-12)
    centre, radius = (sigma_1 + sigma_3) / 2, (sigma_1 - sigma_3) / 2
    assert np.hypot(sigma_n - centre, tau) == pytest.approx(radius, rel=1e-12)


def _coverage(fit_one, rng):
    """Shares of trials whose fitted c and phi lie within one standard error of the truth."""
    hits = np.zeros(2)
    for _ in range(TRIALS):
        f = fit_one(rng)
        hits += (abs(f.c - C) < f.c_se, abs(f.phi_deg - PHI) < f.phi_se_deg)
    return hits / TRIALS


def test_shear_fit_with_known_errors_covers_the_truth_at_the_nominal_rate():
    sigma = np.array([2e3, 4e3, 6e3, 8e3])
    se = 0.03 * (C + sigma * math.tan(math.radians(PHI)))  # 3 % of the strength

    def one(rng):
        tau = C + sigma * math.tan(math.radians(PHI)) + rng.normal(0, se)
        return from_shear_tests(sigma, tau, se, absolute=True)

    nominal = stats.norm.cdf(1) - stats.norm.cdf(-1)  # 0.683
    assert _coverage(one, np.random.default_rng(1)) == pytest.approx([nominal, nominal],
                                                                     abs=COVERAGE_TOLERANCE)


def test_triaxial_fit_with_errors_from_the_scatter_covers_at_the_student_t_rate():
    """Six tests at three confining stresses, a constant coefficient of variation (the
    error model of the virtual cell): dof = 4, the nominal rate of one standard error is
    P(|t_4| < 1) = 0.626."""
    sigma_3 = np.repeat([3e3, 6e3, 9e3], 2)
    n_phi = (1 + math.sin(math.radians(PHI))) / (1 - math.sin(math.radians(PHI)))
    sigma_1 = n_phi * sigma_3 + 2 * C * math.sqrt(n_phi)

    def one(rng):
        return from_triaxial_tests(sigma_3, sigma_1 * (1 + rng.normal(0, 0.02, 6)), sigma_3,
                                   absolute=False)

    nominal = stats.t.cdf(1, 4) - stats.t.cdf(-1, 4)
    assert _coverage(one, np.random.default_rng(2)) == pytest.approx([nominal, nominal],
                                                                     abs=COVERAGE_TOLERANCE)


def test_cohesion_difference_adds_the_variances():
    sigma = np.array([2e3, 4e3, 6e3])
    a = from_shear_tests(sigma, 100 + 0.6 * sigma + [5, -5, 3], np.full(3, 20.0))
    b = from_shear_tests(sigma, 400 + 0.6 * sigma + [-4, 6, 1], np.full(3, 30.0))
    dc, se = cohesion_difference(a, b)
    assert dc == pytest.approx(b.c - a.c)
    assert se == pytest.approx(math.sqrt(a.c_se**2 + b.c_se**2))


def test_fits_refuse_what_cannot_give_a_line_or_an_angle():
    with pytest.raises(ValueError, match="3 or more points"):
        weighted_line([1.0, 2.0], [1.0, 2.0], [0.1, 0.1])
    with pytest.raises(ValueError, match="2 or more distinct"):
        weighted_line([1.0, 1.0, 1.0], [1.0, 2.0, 3.0], [0.1, 0.1, 0.1])
    with pytest.raises(ValueError, match="finite and > 0"):
        weighted_line([1.0, 2.0, 3.0], [1.0, 2.0, 3.0], [0.1, 0.0, 0.1])
    with pytest.raises(ValueError, match="no positive friction angle"):
        from_triaxial_tests([1e3, 2e3, 3e3], [1.5e3, 2.4e3, 3.3e3], [1e3, 2e3, 3e3])

"""Mohr-Coulomb strength parameters (cohesion c [Pa], friction angle phi) from lab tests, with
their standard errors: weighted straight-line fits.

* Shear tests (a measured direct shear or ring shear: shear strength ``tau`` at normal stress
  ``sigma_n``): ``tau = c + sigma_n tan(phi)``, a straight line in ``sigma_n``.
* Triaxial tests (the virtual cell: axial stress ``sigma_1`` at failure under the confining
  stress ``sigma_3``): ``sigma_1 = N sigma_3 + 2 c sqrt(N)`` with ``N = (1 + sin phi) / (1 -
  sin phi)``, a straight line in the controlled ``sigma_3`` (the Mohr circles of failure
  touch the line ``tau = c + sigma tan(phi)``); ``phi = asin((N - 1) / (N + 1))``, ``c = q /
  (2 sqrt(N))`` for the intercept ``q``, their standard errors by the delta method.

Standard errors: with ``absolute=True`` the given errors of the responses are taken as known
(measured scatter: the covariance is ``(X^T W X)^-1``, and ``chi2`` tests the line against
them); with ``absolute=False`` they give only the relative weights and the scale comes from
the scatter about the line (``chi2 / dof`` times that, ``dof = n - 2``; the fitted values
then follow Student's t with ``dof`` degrees of freedom).
"""
import math
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class LineFit:
    """``y = intercept + slope x`` and the covariance (2, 2) of (intercept, slope)."""

    intercept: float
    slope: float
    cov: np.ndarray
    chi2: float
    dof: int
    absolute: bool


def weighted_line(x, y, se, absolute=True) -> LineFit:
    """Weighted least squares of ``y`` (n,) on ``x`` (n,) with errors ``se`` (n,) of ``y``
    (see the module docstring for ``absolute``); needs 3 or more points at 2 or more
    distinct ``x``."""
    x, y, se = (np.asarray(v, float) for v in (x, y, se))
    if len(x) < 3 or len(np.unique(x)) < 2:
        raise ValueError(f"a straight-line fit needs 3 or more points at 2 or more distinct "
                         f"values (got {len(x)} points at {len(np.unique(x))} values)")
    if not (np.all(np.isfinite(se)) and np.all(se > 0)):
        raise ValueError(f"errors of the responses must be finite and > 0 (got {se})")
    design = np.column_stack([np.ones_like(x), x])
    w = 1.0 / se**2
    normal = design.T @ (design * w[:, None])
    cov = np.linalg.inv(normal)
    intercept, slope = cov @ (design.T @ (w * y))
    chi2 = float(np.sum(w * (y - intercept - slope * x) ** 2))
    dof = len(x) - 2
    if not absolute:
        cov = cov * chi2 / dof
    return LineFit(float(intercept), float(slope), cov, chi2, dof, bool(absolute))


@dataclass(frozen=True)
class MohrCoulomb:
    """Cohesion ``c`` [Pa] and friction angle ``phi_deg`` [deg] with their standard errors,
    the fit behind them and how many tests it used."""

    c: float
    c_se: float
    phi_deg: float
    phi_se_deg: float
    fit: LineFit
    n: int

    def shear_strength(self, normal_stress):
        """``c + sigma_n tan(phi)`` [Pa] at ``normal_stress`` [Pa]."""
        return self.c + np.asarray(normal_stress, float) * math.tan(math.radians(self.phi_deg))

    def as_dict(self, prefix=""):
        """The values as a flat dict (for attributes and JSON), keys prefixed."""
        f = self.fit
        return {f"{prefix}c": self.c, f"{prefix}c_se": self.c_se, f"{prefix}phi_deg": self.phi_deg,
                f"{prefix}phi_se_deg": self.phi_se_deg, f"{prefix}n": self.n,
                f"{prefix}chi2": f.chi2, f"{prefix}dof": f.dof,
                f"{prefix}errors": "given" if f.absolute else "from the scatter"}


def from_shear_tests(normal_stress, shear_strength, se, absolute=True) -> MohrCoulomb:
    """Mohr-Coulomb parameters of shear tests: ``tau = c + sigma_n tan(phi)`` fitted to
    strengths ``shear_strength`` (n,) [Pa] at ``normal_stress`` (n,) [Pa] with errors ``se``
    (n,) [Pa]."""
    fit = weighted_line(normal_stress, shear_strength, se, absolute)
    var_a, var_b = fit.cov[0, 0], fit.cov[1, 1]
    return MohrCoulomb(c=fit.intercept, c_se=math.sqrt(var_a),
                       phi_deg=math.degrees(math.atan(fit.slope)),
                       phi_se_deg=math.degrees(math.sqrt(var_b) / (1.0 + fit.slope**2)),
                       fit=fit, n=len(np.asarray(normal_stress)))


def from_triaxial_tests(confining_stress, axial_stress, se, absolute=True) -> MohrCoulomb:
    """Mohr-Coulomb parameters of triaxial tests: ``sigma_1 = N sigma_3 + 2 c sqrt(N)`` fitted
    to axial stresses at failure ``axial_stress`` (n,) [Pa] under ``confining_stress`` (n,)
    [Pa] with errors ``se`` (n,) [Pa]; needs ``N > 1`` (a positive friction angle)."""
    fit = weighted_line(confining_stress, axial_stress, se, absolute)
    n_phi, q = fit.slope, fit.intercept
    if not n_phi > 1.0:
        raise ValueError(f"the axial stress at failure grows by {n_phi:.3g} times the "
                         f"confining stress: no positive friction angle (needs > 1)")
    root = math.sqrt(n_phi)
    # gradients of (c, phi) in (intercept q, slope N)
    grad_c = np.array([1.0 / (2.0 * root), -q / (4.0 * n_phi * root)])
    grad_phi = np.array([0.0, 1.0 / ((n_phi + 1.0) * root)])
    return MohrCoulomb(c=q / (2.0 * root), c_se=math.sqrt(grad_c @ fit.cov @ grad_c),
                       phi_deg=math.degrees(math.asin((n_phi - 1.0) / (n_phi + 1.0))),
                       phi_se_deg=math.degrees(math.sqrt(grad_phi @ fit.cov @ grad_phi)),
                       fit=fit, n=len(np.asarray(confining_stress)))


def failure_plane(confining_stress, axial_stress, phi_deg):
    """Normal and shear stress [Pa] on the failure plane of Mohr circles (sigma_3, sigma_1)
    [Pa] for a friction angle ``phi_deg``: the points where the circles touch a Mohr-Coulomb
    line of that angle, ``(s - t sin phi, t cos phi)`` with ``s, t`` the circle's centre and
    radius."""
    s = 0.5 * (np.asarray(axial_stress, float) + np.asarray(confining_stress, float))
    t = 0.5 * (np.asarray(axial_stress, float) - np.asarray(confining_stress, float))
    phi = math.radians(phi_deg)
    return s - t * math.sin(phi), t * math.cos(phi)


def cohesion_difference(first: MohrCoulomb, second: MohrCoulomb):
    """``second.c - first.c`` [Pa] and its standard error from the two fits as independent
    (an upper bound when the two models were tested on the same specimens, whose scatter
    then partly cancels)."""
    return second.c - first.c, math.hypot(first.c_se, second.c_se)

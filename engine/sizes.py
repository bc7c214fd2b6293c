"""Particle size distributions: the radii an initial packing draws (:mod:`.packing`).

A radius here is a particle's equivalent-volume radius: the radius of the sphere that a clump
replaces and whose volume it keeps, so that a particle of radius ``r`` has the mass
``density 4/3 pi r^3`` whatever its shape. Every distribution has finite bounds ``lower``,
``upper`` [m], ``sample(n, rng)`` (radii (n,) [m], one particle per draw: a distribution by
number) and ``scaled(s)`` (every radius times ``s``). Three kinds:

* :class:`UniformRadii`: uniform by number in [lower, upper], drawn as
  ``rng.uniform(lower, upper, n)`` (the project's original generator, bit for bit).
* :class:`LogNormalRadii`: ln r normal with standard deviation ``sigma`` (the geometric
  standard deviation is ``exp(sigma)``), truncated to [lower, upper]; ``median`` is that of
  the number distribution (``basis="number"``) or of the mass distribution (``"mass"``). By
  mass, a log-normal of median m is by number a log-normal of median ``m exp(-3 sigma^2)``
  and the same sigma (Hatch-Choate), truncated to the same bounds.
* :class:`SieveRadii`: a grading curve, the fraction passing at each radius (by mass, as a
  sieve analysis weighs it, or by number), from 0 at the smallest radius to 1 at the largest,
  interpolated linearly in ln r (the curve is a straight line between its points on the
  usual semi-log plot). By mass, the number of particles per unit of ln r is the mass
  fraction per unit of ln r divided by r^3.

The non-uniform kinds draw ``u = rng.random(n)`` and invert the number distribution's CDF.
"""
import math
from dataclasses import dataclass, replace

import numpy as np
from scipy import stats

BASES = ("mass", "number")


def _check(ok, what):
    if not ok:
        raise ValueError(what)


@dataclass(frozen=True)
class UniformRadii:
    """Radii uniform by number in [lower, upper] [m]."""

    lower: float
    upper: float

    def __post_init__(self):
        _check(0 < self.lower <= self.upper,
               f"uniform radii: need 0 < lower <= upper, got {self.lower}, {self.upper}")

    def sample(self, n, rng):
        return rng.uniform(self.lower, self.upper, n)

    def scaled(self, s):
        return replace(self, lower=s * self.lower, upper=s * self.upper)


@dataclass(frozen=True)
class LogNormalRadii:
    """ln r normal: ``median`` [m] of the ``basis`` distribution, ``sigma`` [-] the standard
    deviation of ln r, truncated to [lower, upper] [m] (see the module docstring)."""

    median: float
    sigma: float
    lower: float
    upper: float
    basis: str = "mass"

    def __post_init__(self):
        _check(self.basis in BASES, f"log-normal radii: basis must be one of {BASES}, "
                                    f"got {self.basis!r}")
        _check(self.sigma > 0, f"log-normal radii: need sigma > 0, got {self.sigma}")
        _check(0 < self.lower < self.median < self.upper,
               f"log-normal radii: need 0 < lower < median < upper, got {self.lower}, "
               f"{self.median}, {self.upper}")

    @property
    def number_median(self):
        """Median [m] of the number distribution before truncation."""
        shift = 3.0 * self.sigma**2 if self.basis == "mass" else 0.0
        return self.median * math.exp(-shift)

    def sample(self, n, rng):
        law = stats.lognorm(s=self.sigma, scale=self.number_median)
        f_lo, f_hi = law.cdf(self.lower), law.cdf(self.upper)
        r = law.ppf(f_lo + rng.random(n) * (f_hi - f_lo))
        return np.clip(r, self.lower, self.upper)

    def scaled(self, s):
        return replace(self, median=s * self.median, lower=s * self.lower, upper=s * self.upper)


def _exp_integral(a, b, q):
    """``int_a^b exp(-q x) dx`` (elementwise)."""
    return b - a if q == 0 else (np.exp(-q * a) - np.exp(-q * b)) / q


@dataclass(frozen=True)
class SieveRadii:
    """A grading curve: ``passing[i]`` [-] is the fraction (by ``basis``) of radius <=
    ``radii[i]`` [m]; radii strictly increasing, passing non-decreasing from 0 to 1."""

    radii: tuple
    passing: tuple
    basis: str = "mass"

    def __post_init__(self):
        r, p = np.asarray(self.radii, float), np.asarray(self.passing, float)
        _check(self.basis in BASES, f"sieve curve: basis must be one of {BASES}, "
                                    f"got {self.basis!r}")
        _check(r.ndim == 1 and len(r) >= 2 and r.shape == p.shape,
               "sieve curve: need one passing fraction per radius, at least two points")
        _check(r[0] > 0 and np.all(np.diff(r) > 0), "sieve curve: radii must be positive and "
                                                     "strictly increasing")
        _check(p[0] == 0 and p[-1] == 1 and np.all(np.diff(p) >= 0),
               "sieve curve: passing fractions must rise (non-decreasing) from 0 to 1")

    @property
    def lower(self):
        return float(self.radii[0])

    @property
    def upper(self):
        return float(self.radii[-1])

    def sample(self, n, rng):
        x = np.log(np.asarray(self.radii, float) / self.radii[0])  # ln(r / r_0) >= 0
        slope = np.diff(np.asarray(self.passing, float)) / np.diff(x)  # fraction per ln r
        live = slope > 0  # flat stretches of the curve hold no particles
        start, end, slope = x[:-1][live], x[1:][live], slope[live]
        q = 3.0 if self.basis == "mass" else 0.0  # number per ln r ~ slope exp(-q x)
        counts = slope * _exp_integral(start, end, q)  # particles per segment (relative)
        ends = np.cumsum(counts)
        target = rng.random(n) * ends[-1]
        seg = np.minimum(np.searchsorted(ends, target, side="right"), len(counts) - 1)
        rest = (target - (ends[seg] - counts[seg])) / slope[seg]  # int_{x_seg}^{y} e^(-qx) dx
        a = start[seg]
        y = a + rest if q == 0 else -np.log(np.exp(-q * a) - q * rest) / q
        return np.clip(self.radii[0] * np.exp(y), self.lower, self.upper)

    def scaled(self, s):
        return replace(self, radii=tuple(s * r for r in self.radii))

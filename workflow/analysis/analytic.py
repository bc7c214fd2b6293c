"""Analytic draught baseline (DESIGN sec. 6.4): McKyes-Ali wedge with inertia, and ASABE D497.

SI units throughout: forces in N, lengths in m, speeds in m/s, stresses (cohesion c, adhesion
c_a, surcharge q) in Pa, unit weight gamma in N/m3, density in kg/m3, angles in radians.

Wedge model (notation of the literature notes, ``reference/tillage-literature.md`` sec. 2):
a tool of width ``w`` works at depth ``d`` with its face at the rake angle ``alpha`` from the
horizontal; the soil fails on a plane from the tool tip to the surface at ``beta`` from the
horizontal. Reece's fundamental earthmoving equation gives the resultant of the normal and
friction forces on the tool face,

    P = w (gamma d^2 N_gamma + c d N_c + c_a d N_ca + q d N_q + rho v^2 d N_a),

with the 2-D wedge N-factors (McKyes 1985; notes sec. 2.2), the side crescents of McKyes & Ali
(1977) in N_gamma, N_c, N_q (notes sec. 2.3) and McKyes' (1985) acceleration term N_a (notes
sec. 2.4, rho = gamma / g). P acts at ``delta`` from the face normal; the adhesion c_a on the
face area ``w d / sin(alpha)`` is added explicitly (Godwin's split, notes sec. 2.1):

    H = P sin(alpha + delta) + c_a w d cot(alpha)     (draught)
    V = P cos(alpha + delta) - c_a w d                (vertical, positive = pulls the tool down)

``beta`` is the one that minimises H over the admissible failure planes,
``0 < beta <= min(pi/4 + phi/2, pi - alpha - delta - phi)``. The second bound is where the wedge
stops closing (``alpha + delta + beta + phi < pi``). The first, the Rankine active angle (the
steepest slip plane that meets a stress-free horizontal surface in a Mohr-Coulomb soil), is a
modelling choice of this module, not part of McKyes & Ali. Without it, the 3-D minimum for
narrow tools (``d / w`` of about 1 and more, e.g. the 100 mm sweep at 0.15 m) slides to
``beta -> pi/2``. There the crescents vanish (their reach ``r sin(rho')`` goes to zero like
``sqrt(cot beta)``) while the side faces of the centre wedge carry no shear, so the draught
falls towards the 2-D value. That is a flaw of the crescent geometry, not a failure mechanism.
The same bound is applied in 2-D, so that ``d / w -> 0`` is the exact 2-D limit
(:func:`reece_2d`); all N-factors depend on the tool only through ``d / w``. For the study's
soils (phi = 30 deg, delta = 22 deg) the 2-D optimum lies far below the bound. Soils of low
friction (phi of about 20 deg or less, or a smooth tool), cohesive ones above all, with flat
blades have steeper 2-D optima, and for those the bound raises the 2-D force. Pass ``beta``
to evaluate any plane. The acceleration term follows McKyes (1985): it accelerates the centre
wedge (mass flux rho v d w), not the crescents.

Sweeps. A V-sweep of working width W is mapped onto a straight blade of width ``w = W`` at
the sweep's rake angle measured perpendicular to its cutting edges (the ``rake_angle`` of
:class:`soilbin.workflow.scenario.sweep.SweepGeometry`, 20 deg by default). Rationale: in a section
normal to a wing's edge the soil fails as a 2-D wedge with that rake; each wing's edge is
``W / (2 sin theta)`` long (``theta``: wing angle to the travel direction) and its normal force
has the component ``sin theta`` along the travel direction, so the two wings together draw
exactly the 2-D force per unit edge length times ``W``. The swath cut is ``W x d``, and the side
crescents form at the two wing tips as at a straight blade's ends. Left out: friction of the soil
sliding along the edges (raises H), the smaller normal speed ``v sin theta`` at the edges (lowers
the inertia term, which is taken at the full ``v``) and the shank.
"""
import math
from dataclasses import dataclass
from functools import lru_cache
from typing import NamedTuple

import numpy as np
from scipy.optimize import minimize_scalar

G = 9.81  # m/s2, as the DEM scenario (workflow/scenario/bed.py)
DEFAULT_RAKE = math.radians(20.0)  # rad, the rake of the project's parametric sweeps
_EDGE = 1e-6  # rad kept away from beta = 0 and from the angle where the wedge stops closing
_GRID = 48  # coarse beta grid that brackets the minimum before Brent's bounded search


def _cot(x):
    return 1.0 / np.tan(x)


def rupture_distance(depth, alpha, beta):
    """Rupture distance r = d (cot alpha + cot beta) [m]: from where the tool face meets the
    surface to the failure line ahead of it (depth in m, angles in rad)."""
    return depth * (_cot(alpha) + _cot(beta))


def crescent_angle(alpha, beta):
    """Angle rho' [rad] each side crescent sweeps around the tool corner, measured from the
    travel direction: rho' = arccos(cot alpha / (cot alpha + cot beta)); pi/2 for alpha = pi/2.
    A crescent reaches ``r sin(rho')`` sideways of the tool edge."""
    return np.arccos(_cot(alpha) / (_cot(alpha) + _cot(beta)))


def _denominator(alpha, beta, phi, delta):
    """cos(alpha + delta) + sin(alpha + delta) cot(beta + phi), common to all N-factors."""
    return np.cos(alpha + delta) + np.sin(alpha + delta) * _cot(beta + phi)


def _side(alpha, beta, d_over_w):
    """(r / w) sin(rho'): the lateral reach of one crescent relative to the tool width."""
    return d_over_w * (_cot(alpha) + _cot(beta)) * np.sin(crescent_angle(alpha, beta))


def n_gamma(alpha, beta, phi, delta, d_over_w=0.0):
    """Weight factor N_gamma [-]; ``d_over_w`` = depth / width (0: the 2-D wedge)."""
    r_over_d = _cot(alpha) + _cot(beta)
    return r_over_d / 2.0 * (1.0 + 2.0 / 3.0 * _side(alpha, beta, d_over_w)) \
        / _denominator(alpha, beta, phi, delta)


def n_c(alpha, beta, phi, delta, d_over_w=0.0):
    """Cohesion factor N_c [-]; ``d_over_w`` = depth / width (0: the 2-D wedge)."""
    return (1.0 + _cot(beta) * _cot(beta + phi)) * (1.0 + _side(alpha, beta, d_over_w)) \
        / _denominator(alpha, beta, phi, delta)


def n_q(alpha, beta, phi, delta, d_over_w=0.0):
    """Surcharge factor N_q [-]; ``d_over_w`` = depth / width (0: the 2-D wedge)."""
    r_over_d = _cot(alpha) + _cot(beta)
    return r_over_d * (1.0 + _side(alpha, beta, d_over_w)) / _denominator(alpha, beta, phi, delta)


def n_ca(alpha, beta, phi, delta):
    """Adhesion factor N_ca [-] (the same in 2-D and 3-D: adhesion acts on the tool face)."""
    return (1.0 - _cot(alpha) * _cot(beta + phi)) / _denominator(alpha, beta, phi, delta)


def n_a(alpha, beta, phi, delta):
    """Acceleration factor N_a [-] of McKyes (1985), multiplying rho v^2 d w: the momentum
    flux rho v d w of the soil entering the centre wedge at v sin(alpha) / sin(alpha + beta)
    along the failure plane, resolved onto the tool face."""
    return (np.tan(beta) + _cot(beta + phi)) \
        / (_denominator(alpha, beta, phi, delta) * (1.0 + np.tan(beta) * _cot(alpha)))


class Wedge(NamedTuple):
    """Solution of the wedge model (SI)."""

    force: float  # P [N], resultant of the normal and friction forces on the tool face
    draught: float  # H [N], horizontal force resisting the motion
    vertical: float  # V [N], positive pulls the tool down
    beta: float  # failure-plane angle [rad] (the minimiser of H unless given)
    rupture_distance: float  # r [m]


def _require(ok, name, allowed, value):
    if not ok:
        raise ValueError(f"{name} must be {allowed}, got {value!r}")


def _check_wedge_inputs(width, depth, alpha, gamma, c, phi, delta, ca, q, speed, beta):
    finite = math.isfinite
    _require(finite(width) and width > 0, "width", "> 0 m", width)
    _require(finite(depth) and depth > 0, "depth", "> 0 m", depth)
    _require(0 < alpha <= math.pi / 2, "alpha", "in (0, pi/2] rad", alpha)
    _require(finite(gamma) and gamma >= 0, "gamma", ">= 0 N/m3", gamma)
    _require(finite(c) and c >= 0, "c", ">= 0 Pa", c)
    _require(0 <= phi < math.pi / 2, "phi", "in [0, pi/2) rad", phi)
    _require(0 <= delta < math.pi / 2, "delta", "in [0, pi/2) rad", delta)
    _require(finite(ca) and ca >= 0, "ca", ">= 0 Pa", ca)
    _require(finite(q) and q >= 0, "q", ">= 0 Pa", q)
    _require(finite(speed) and speed >= 0, "speed", ">= 0 m/s", speed)
    _require(alpha + delta + phi < math.pi - 2 * _EDGE, "alpha + delta + phi",
             "< pi rad (else no failure wedge exists)", alpha + delta + phi)
    if beta is not None:
        _require(0 < beta < math.pi / 2 and alpha + delta + beta + phi < math.pi, "beta",
                 "in (0, pi/2) rad with alpha + delta + beta + phi < pi", beta)


def beta_max(alpha, phi, delta):
    """Steepest admissible failure plane [rad]: min(pi/4 + phi/2, pi - alpha - delta - phi),
    the Rankine active angle, or just short of the angle at which the wedge no longer closes."""
    return min(math.pi / 4 + phi / 2, math.pi - alpha - delta - phi - _EDGE)


def _solve(width, depth, alpha, gamma, c, phi, delta, ca, q, speed, beta, d_over_w):
    """The wedge at ``beta``, or at the admissible beta that minimises H when it is None."""
    adhesion = ca * depth * width

    def face_force(b):
        return width * depth * (
            gamma * depth * n_gamma(alpha, b, phi, delta, d_over_w)
            + c * n_c(alpha, b, phi, delta, d_over_w)
            + ca * n_ca(alpha, b, phi, delta)
            + q * n_q(alpha, b, phi, delta, d_over_w)
            + gamma / G * speed ** 2 * n_a(alpha, b, phi, delta))

    def draught(b):
        return face_force(b) * np.sin(alpha + delta) + adhesion * _cot(alpha)

    if beta is None:
        grid = np.linspace(_EDGE, beta_max(alpha, phi, delta), _GRID)
        i = int(np.argmin(draught(grid)))
        found = minimize_scalar(lambda b: float(draught(b)), method="bounded",
                                bounds=(grid[max(i - 1, 0)], grid[min(i + 1, _GRID - 1)]),
                                options={"xatol": 1e-10})
        beta = float(found.x) if found.fun <= draught(grid[i]) else float(grid[i])
    p = float(face_force(beta))
    return Wedge(force=p, draught=float(draught(beta)),
                 vertical=p * math.cos(alpha + delta) - adhesion, beta=float(beta),
                 rupture_distance=float(rupture_distance(depth, alpha, beta)))


def mckyes_ali(width, depth, alpha, gamma, c, phi, delta, ca=0.0, q=0.0, speed=0.0, beta=None):
    """McKyes-Ali (1977) 3-D wedge with side crescents plus McKyes' (1985) inertia term.

    width, depth [m]; alpha (rake from the horizontal), phi (internal friction), delta
    (soil-tool friction) [rad]; gamma = rho g [N/m3]; c, ca, q [Pa]; speed [m/s]. ``beta``
    [rad] fixes the failure plane; by default it is the admissible one (up to :func:`beta_max`)
    that minimises the draught.
    Returns a :class:`Wedge` (P, H, V [N], beta [rad], rupture distance [m]).
    """
    _check_wedge_inputs(width, depth, alpha, gamma, c, phi, delta, ca, q, speed, beta)
    return _solve(width, depth, alpha, gamma, c, phi, delta, ca, q, speed, beta, depth / width)


def reece_2d(width, depth, alpha, gamma, c, phi, delta, ca=0.0, q=0.0, speed=0.0, beta=None):
    """2-D limit: Reece's fundamental earthmoving equation with the 2-D wedge N-factors (no side
    crescents) and the same inertia term; arguments and result as :func:`mckyes_ali`."""
    _check_wedge_inputs(width, depth, alpha, gamma, c, phi, delta, ca, q, speed, beta)
    return _solve(width, depth, alpha, gamma, c, phi, delta, ca, q, speed, beta, 0.0)


# ASABE D497 (Table 1, "sweep plow, primary tillage", a per-metre row). Coefficients
# A [N/(m cm)], B [N h/(km m cm)], C [N h2/(km2 m cm)]: as in the MathWorks Simscape implement
# block (notes sec. 2.6, [S]). Texture factors F_i for this row, 1.0 / 0.85 / 0.65 for fine /
# medium / coarse soil, are D497's sweep/chisel/cultivator column as the notes recall it ([M];
# the Simscape block's 1.0 / 0.70 / 0.45 is the moldboard/subsoiler column). The study's
# sand (93 % sand) is coarse: F = 0.65. D497 states an expected range for each row; for this
# row it is recalled as +-45 % (the project brief quotes +-50 %, the notes +-25 % [M]; none is
# checked against the standard's text): treat D497 as a band of about +-50 %, not a line.
D497_SWEEP_PLOW_PRIMARY = (390.0, 19.0, 0.0)
D497_TEXTURE_FACTORS = {"fine": 1.0, "medium": 0.85, "coarse": 0.65}
D497_RANGE = 0.45


def asabe_d497_draught(width_m, speed_m_s, depth_m, texture="coarse",
                       coefficients=D497_SWEEP_PLOW_PRIMARY):
    """ASABE D497 draught [N]: D = F_i (A + B S + C S^2) W T with S = 3.6 v [km/h],
    W = width [m], T = 100 depth [cm]. ``texture``: "fine", "medium" or "coarse".
    Scalars or arrays (broadcast); returns a float or an ndarray."""
    _require(texture in D497_TEXTURE_FACTORS, "texture", f"one of {sorted(D497_TEXTURE_FACTORS)}",
             texture)
    w, v, d = (np.asarray(x, float) for x in (width_m, speed_m_s, depth_m))
    _require(np.all(w > 0), "width_m", "> 0 m", width_m)
    _require(np.all(v >= 0), "speed_m_s", ">= 0 m/s", speed_m_s)
    _require(np.all(d > 0), "depth_m", "> 0 m", depth_m)
    a, b, c = coefficients
    s = 3.6 * v
    out = D497_TEXTURE_FACTORS[texture] * (a + b * s + c * s ** 2) * w * (100.0 * d)
    return float(out) if out.ndim == 0 else out


@dataclass(frozen=True)
class AnalyticSoil:
    """Soil for the wedge model (SI: rho [kg/m3], phi, delta [rad], c, ca, q [Pa]).

    Defaults: the study's dry sand. rho = 1424.12 kg/m3, the measured dry bulk density
    (DESIGN sec. 1); phi = 30 deg, the friction angle of the study's Table 1 (a DEM contact
    value taken as the bulk angle, for want of a measured one); delta = 22 deg, the typical
    soil-metal friction angle of coarse soil (notes sec. 2.6, [S]); c = 0 (dry sand);
    ca = q = 0 (no data; the notes' sec. 4.2 also sets them to 0).
    """

    rho: float = 1424.12
    phi: float = math.radians(30.0)
    delta: float = math.radians(22.0)
    c: float = 0.0
    ca: float = 0.0
    q: float = 0.0

    def __post_init__(self):
        def need(ok, name, allowed):
            _require(ok, f"AnalyticSoil.{name}", allowed, getattr(self, name))

        need(math.isfinite(self.rho) and self.rho > 0, "rho", "> 0 kg/m3")
        need(0 <= self.phi < math.pi / 2, "phi", "in [0, pi/2) rad")
        need(0 <= self.delta < math.pi / 2, "delta", "in [0, pi/2) rad")
        for name in ("c", "ca", "q"):
            need(math.isfinite(getattr(self, name)) and getattr(self, name) >= 0, name, ">= 0 Pa")

    @property
    def gamma(self):
        """Unit weight rho g [N/m3]."""
        return self.rho * G


DRY_SAND = AnalyticSoil()
# Wet sand (15 % volumetric moisture): the pore water adds 0.15 x 1000 kg/m3 to the dry bulk
# density (weight and inertia of the moving soil), and capillary forces give an apparent
# cohesion, here 3 kPa, the smaller of the two moist-sand values of the notes (sec. 4.2).
WET_SAND = AnalyticSoil(rho=1424.12 + 0.15 * 1000.0, c=3.0e3)


@lru_cache(maxsize=4096)
def _cached_draught(width, speed, depth, soil, rake):
    return mckyes_ali(width, depth, rake, soil.gamma, soil.c, soil.phi, soil.delta,
                      ca=soil.ca, q=soil.q, speed=speed).draught


def predict_draught(width_m, speed_m_s, depth_m, soil, rake_angle=DEFAULT_RAKE):
    """Draught [N] of a sweep of working width ``width_m`` [m] at ``speed_m_s`` [m/s] and
    ``depth_m`` [m] in ``soil`` (an :class:`AnalyticSoil`), by :func:`mckyes_ali` with the sweep
    mapped to a blade of width W at ``rake_angle`` [rad] (module docstring). Scalars or arrays
    (broadcast); returns a float or an ndarray. Results are cached per condition."""
    if not isinstance(soil, AnalyticSoil):
        raise TypeError(f"soil must be an AnalyticSoil, got {type(soil).__name__}")
    w, v, d, a = np.broadcast_arrays(
        *(np.asarray(x, float) for x in (width_m, speed_m_s, depth_m, rake_angle)))
    _require(np.all(w > 0) and np.all(np.isfinite(w)), "width_m", "> 0 m", width_m)
    _require(np.all(v >= 0) and np.all(np.isfinite(v)), "speed_m_s", ">= 0 m/s", speed_m_s)
    _require(np.all(d > 0) and np.all(np.isfinite(d)), "depth_m", "> 0 m", depth_m)
    _require(np.all((a > 0) & (a <= math.pi / 2)), "rake_angle", "in (0, pi/2] rad", rake_angle)
    out = np.array([_cached_draught(*map(float, (wi, vi, di)), soil, float(ai))
                    for wi, vi, di, ai in zip(w.ravel(), v.ravel(), d.ravel(), a.ravel())])
    out = out.reshape(w.shape)
    return float(out) if out.ndim == 0 else out

"""A contact's linear springs: their caps and what they hold (Yade's energy definitions).

A spring of stiffness ``k`` holding a force or moment ``F`` stores ``F^2 / (2 k)`` [J]; capped
at ``|F| <= L``, it dissipates ``L (|F_trial| - L) / k`` (the capped force times the slip). The
shear spring's force and the bending and twisting moments are in the contact's history row.
"""
import math

from numba import njit

from ..jit import INLINE, JIT
from ..state import H_ROLL, H_SHEAR, H_TWIST
from ..vec import dot, scale, sub
from .geometry import rotate_shear


@njit(**JIT)
def spring_energy(f2, k):
    """Energy [J] of a linear spring of stiffness ``k`` [N/m or N m/rad] holding a force or
    moment of squared magnitude ``f2`` (0 when ``k`` is 0)."""
    return 0.5 * f2 / k if k > 0.0 else 0.0


@njit(**JIT)
def _vector(hist, k, c):
    return (hist[k, c], hist[k, c + 1], hist[k, c + 2])


@njit(**JIT)
def stored_shear_energy(hist, k, ks):
    """Energy [J] of contact ``k``'s shear spring of stiffness ``ks`` [N/m]."""
    fs = _vector(hist, k, H_SHEAR)
    return spring_energy(dot(fs, fs), ks)


@njit(**JIT)
def stored_moment_energy(hist, k, kr, ktw):
    """Energy [J] of contact ``k``'s bending and twisting springs [N m/rad]."""
    bend = _vector(hist, k, H_ROLL)
    tw = _vector(hist, k, H_TWIST)
    return spring_energy(dot(bend, bend), kr) + spring_energy(dot(tw, tw), ktw)


@njit(**JIT)
def stored_energy(hist, k, ks, kr, ktw, with_moments):
    """Stored shear energy plus, ``with_moments``, the stored moment energy [J]."""
    e = stored_shear_energy(hist, k, ks)
    if with_moments:
        e += stored_moment_energy(hist, k, kr, ktw)
    return e


@njit(**JIT)
def capped(v, limit, k):
    """``(v, slip)``: ``v`` scaled down to magnitude ``limit`` if longer, and the energy [J] the
    slip of a spring of stiffness ``k`` dissipates (0 if not)."""
    m = math.sqrt(dot(v, v))
    if m > limit:
        return scale(limit / m, v), limit * (m - limit) / k
    return v, 0.0


@njit(**INLINE)
def moment_stiffness(mats, ma, ra, mb, rb, ks, alpha, eta_column):
    """``(k, lever)`` of a moment spring: stiffness ``alpha ks Ra Rb`` [N m/rad] and the lever
    arm of its cap ``min(eta_a Ra, eta_b Rb)`` [m] (< 0: no cap), ``eta`` the material-table
    column ``eta_column``."""
    return ra * rb * ks * alpha, min(mats[ma, eta_column] * ra, mats[mb, eta_column] * rb)


@njit(**INLINE)
def moment_step(hist, k, column, orth, twist, increment, lever, f_normal, stiffness):
    """Contact ``k``'s moment in history columns ``column .. column+2`` carried into the new
    frame, minus ``increment`` (3,) [N m], capped at ``lever |f_normal|`` when ``lever >= 0``
    and stored. Returns the moment [N m] and the energy [J] its cap dissipates."""
    old = (hist[k, column], hist[k, column + 1], hist[k, column + 2])
    m = sub(rotate_shear(old, orth, twist), increment)
    slip = 0.0
    if lever >= 0.0:
        m, slip = capped(m, lever * abs(f_normal), stiffness)
    for c in range(3):
        hist[k, column + c] = m[c]
    return m, slip

"""Twisting slot: ``elastic_plastic``, the twisting moment of CohFrictPhys (Yade's Law2 moment law).

``Mt <- rotate(Mt) - ktw dt (n . dw) n`` with ``dw`` b's angular velocity against a's,
stiffness ``ktw = alpha_ktw ks Ra Rb`` [N m/rad] and, when both materials' ``eta_twist >= 0``,
the cap ``|Mt| <= min(eta_a Ra, eta_b Rb) |Fn|``. Body a receives ``-Mt``, body b ``+Mt``; it
acts when the rolling moment does.
"""
from numba import njit

from ..jit import JIT
from ..materials import ETA_TWIST
from ..state import H_TWIST
from ..vec import dot, scale, sub
from .geometry import rotate_shear
from .registry import P_ALPHA_KTW
from .springs import capped


@njit(**JIT)
def twisting_spring(mats, models, ma, ra, mb, rb, ks):
    """``(ktw, max_twist)``: the stiffness [N m/rad] and the cap's lever arm [m] (< 0: none)."""
    ktw = ra * rb * ks * models.param[ma, mb, P_ALPHA_KTW]
    return ktw, min(mats[ma, ETA_TWIST] * ra, mats[mb, ETA_TWIST] * rb)


@njit(inline="always", **JIT)
def twisting_moment(hist, k, n, dw, orth, twist, ktw, max_twist, f_normal, dt):
    """Contact ``k``'s new twisting moment [N m] (stored in its history) and the energy [J]
    its cap dissipates."""
    old = (hist[k, H_TWIST], hist[k, H_TWIST + 1], hist[k, H_TWIST + 2])
    tw = sub(rotate_shear(old, orth, twist), scale(ktw * dt * dot(n, dw), n))
    slip = 0.0
    if max_twist >= 0.0:
        tw, slip = capped(tw, max_twist * abs(f_normal), ktw)
    for c in range(3):
        hist[k, H_TWIST + c] = tw[c]
    return tw, slip

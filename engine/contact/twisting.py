"""Twisting slot: ``elastic_plastic``, the twisting moment of CohFrictPhys (Yade's Law2 moment law).

``Mt <- rotate(Mt) - ktw dt (n . dw) n`` with ``dw`` b's angular velocity against a's,
stiffness ``ktw = alpha_ktw ks Ra Rb`` [N m/rad] and, when both materials' ``eta_twist >= 0``,
the cap ``|Mt| <= min(eta_a Ra, eta_b Rb) |Fn|``. Body a receives ``-Mt``, body b ``+Mt``; it
acts when the rolling moment does.
"""
from numba import njit

from ..jit import INLINE
from ..materials import ETA_TWIST
from ..state import H_TWIST
from ..vec import dot, scale
from .registry import P_ALPHA_KTW
from .springs import moment_step, moment_stiffness


@njit(**INLINE)
def twisting_spring(mats, models, ma, ra, mb, rb, ks):
    """``(ktw, max_twist)``: the stiffness [N m/rad] and the cap's lever arm [m] (< 0: none)."""
    return moment_stiffness(mats, ma, ra, mb, rb, ks, models.param[ma, mb, P_ALPHA_KTW],
                            ETA_TWIST)


@njit(**INLINE)
def twisting_moment(hist, k, n, dw, orth, twist, ktw, max_twist, f_normal, dt):
    """Contact ``k``'s new twisting moment [N m] (stored in its history) and the energy [J]
    its cap dissipates."""
    return moment_step(hist, k, H_TWIST, orth, twist, scale(ktw * dt * dot(n, dw), n), max_twist,
                       f_normal, ktw)

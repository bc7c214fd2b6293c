"""Rolling slot: ``elastic_plastic``, the bending moment of CohFrictPhys (Yade's Law2 moment law).

``Mb <- rotate(Mb) - kr dt w_bend`` with ``w_bend`` the part of b's angular velocity against
a's normal to the contact, stiffness ``kr = alpha_kr ks Ra Rb`` [N m/rad] and, when both
materials' ``eta_roll >= 0``, the cap ``|Mb| <= min(eta_a Ra, eta_b Rb) |Fn|``. Body a
receives ``-Mb``, body b ``+Mb``. The moment acts while the contact is bonded, or always with
``always_use_moment_law``.
"""
from numba import njit

from ..jit import INLINE
from ..materials import ETA_ROLL
from ..state import H_ROLL
from ..vec import dot, scale, sub
from .registry import P_ALPHA_KR
from .springs import moment_step, moment_stiffness


@njit(**INLINE)
def bending_spring(mats, models, ma, ra, mb, rb, ks):
    """``(kr, max_roll)``: the stiffness [N m/rad] and the cap's lever arm [m] (< 0: none)."""
    return moment_stiffness(mats, ma, ra, mb, rb, ks, models.param[ma, mb, P_ALPHA_KR], ETA_ROLL)


@njit(**INLINE)
def bending_moment(hist, k, n, dw, orth, twist, kr, max_roll, f_normal, dt):
    """Contact ``k``'s new bending moment [N m] (stored in its history) and the energy [J]
    its cap dissipates."""
    w_bend = sub(dw, scale(dot(n, dw), n))
    return moment_step(hist, k, H_ROLL, orth, twist, scale(kr * dt, w_bend), max_roll, f_normal,
                       kr)

"""Rolling slot: ``elastic_plastic``, the bending moment of CohFrictPhys (Yade's Law2 moment law).

``Mb <- rotate(Mb) - kr dt w_bend`` with ``w_bend`` the part of b's angular velocity against
a's normal to the contact, stiffness ``kr = alpha_kr ks Ra Rb`` [N m/rad] and, when both
materials' ``eta_roll >= 0``, the cap ``|Mb| <= min(eta_a Ra, eta_b Rb) |Fn|``. Body a
receives ``-Mb``, body b ``+Mb``. The moment acts while the contact is bonded, or always with
``always_use_moment_law``.
"""
from numba import njit

from ..jit import JIT
from ..materials import ETA_ROLL
from ..state import H_ROLL
from ..vec import dot, scale, sub
from .geometry import rotate_shear
from .registry import P_ALPHA_KR
from .springs import capped


@njit(**JIT)
def bending_spring(mats, models, ma, ra, mb, rb, ks):
    """``(kr, max_roll)``: the stiffness [N m/rad] and the cap's lever arm [m] (< 0: none)."""
    kr = ra * rb * ks * models.param[ma, mb, P_ALPHA_KR]
    return kr, min(mats[ma, ETA_ROLL] * ra, mats[mb, ETA_ROLL] * rb)


@njit(inline="always", **JIT)
def bending_moment(hist, k, n, dw, orth, twist, kr, max_roll, f_normal, dt):
    """Contact ``k``'s new bending moment [N m] (stored in its history) and the energy [J]
    its cap dissipates."""
    w_bend = sub(dw, scale(dot(n, dw), n))
    old = (hist[k, H_ROLL], hist[k, H_ROLL + 1], hist[k, H_ROLL + 2])
    bend = sub(rotate_shear(old, orth, twist), scale(kr * dt, w_bend))
    slip = 0.0
    if max_roll >= 0.0:
        bend, slip = capped(bend, max_roll * abs(f_normal), kr)
    for c in range(3):
        hist[k, H_ROLL + c] = bend[c]
    return bend, slip

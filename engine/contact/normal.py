"""Normal slot: ``hooke``, Yade's linear normal spring (FrictPhys).

``Fn = kn (un - unp)`` [N], compressive positive, with ``un`` the overlap [m] and ``unp`` the
plastic offset a yielding bond leaves (:mod:`.cohesion`; 0 otherwise). The stiffnesses are
Yade's: ``kn = 2 Ea Ra Eb Rb / (Ea Ra + Eb Rb)`` and ``ks`` likewise with ``E nu``, where
``Ra``, ``Rb`` are the sphere radii, or ``2 R`` on the side of a wall or facet.
"""
from numba import njit

from ..jit import JIT
from ..materials import POISSON, YOUNG


@njit(**JIT)
def harmonic_springs(ka, kb):
    """Two springs in series, ``2 ka kb / (ka + kb)`` (0 when either is 0)."""
    if ka <= 0.0 or kb <= 0.0:
        return 0.0
    return 2.0 * ka * kb / (ka + kb)


@njit(**JIT)
def contact_stiffness(mats, ma, ra, mb, rb):
    """Normal and shear stiffness ``(kn, ks)`` [N/m] of a contact between materials ``ma`` and
    ``mb`` with reference radii ``ra``, ``rb`` [m]."""
    kna = mats[ma, YOUNG] * ra
    knb = mats[mb, YOUNG] * rb
    kn = harmonic_springs(kna, knb)
    ks = harmonic_springs(kna * mats[ma, POISSON], knb * mats[mb, POISSON])
    return kn, ks


@njit(**JIT)
def hooke_force(kn, un, unp):
    """Normal force [N] of the spring: ``kn (un - unp)``."""
    return kn * (un - unp)

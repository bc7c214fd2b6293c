"""Materials and their combination rules (Yade's Ip2_FrictMat_FrictMat_FrictPhys semantics).

All quantities are SI. ``poisson`` follows Yade: it is the ratio ``ks/kn`` of one particle,
not an elastic Poisson ratio.

A material table is a ``(n_materials, N_MAT_COLUMNS)`` float64 array with the column indices
below; the pair table ``(n_materials, n_materials, N_MIX_COLUMNS)`` holds the per-pair values
that do not depend on radii (computed once, so kernels do no trigonometry).
"""
import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from .vec import JIT

# material table columns
YOUNG, POISSON, FRICTION_ANGLE, DENSITY = 0, 1, 2, 3
N_MAT_COLUMNS = 4
# pair table columns
MIX_TAN_PHI = 0
N_MIX_COLUMNS = 1


@dataclass(frozen=True)
class Material:
    """A frictional material (Yade ``FrictMat``).

    Attributes:
        young: contact modulus E [Pa]; a particle's normal spring is ``2 E R``.
        poisson: ratio ks/kn of the particle's springs [-] (Yade's ``poisson``).
        friction_angle: inter-particle friction angle [rad].
        density: particle density [kg/m3].
    """

    young: float
    poisson: float
    friction_angle: float
    density: float

    def __post_init__(self):
        for name in ("young", "density"):
            if not getattr(self, name) > 0:
                raise ValueError(f"Material.{name} must be > 0, got {getattr(self, name)!r}")
        if not self.poisson >= 0:
            raise ValueError(f"Material.poisson (ks/kn) must be >= 0, got {self.poisson!r}")
        if not 0 <= self.friction_angle < math.pi / 2:
            raise ValueError(
                f"Material.friction_angle must be in [0, pi/2) rad, got {self.friction_angle!r}"
            )

    def row(self):
        """This material as one row of the material table."""
        r = np.zeros(N_MAT_COLUMNS)
        r[YOUNG], r[POISSON] = self.young, self.poisson
        r[FRICTION_ANGLE], r[DENSITY] = self.friction_angle, self.density
        return r


def material_table(materials):
    """``(n, N_MAT_COLUMNS)`` table of a sequence of :class:`Material`."""
    return np.array([m.row() for m in materials], dtype=np.float64).reshape(-1, N_MAT_COLUMNS)


def mix_table(table):
    """``(n, n, N_MIX_COLUMNS)`` pair table: ``tan(min(phi_a, phi_b))``."""
    n = table.shape[0]
    mix = np.zeros((n, n, N_MIX_COLUMNS))
    for a in range(n):
        for b in range(n):
            mix[a, b, MIX_TAN_PHI] = math.tan(min(table[a, FRICTION_ANGLE], table[b, FRICTION_ANGLE]))
    return mix


@njit(**JIT)
def harmonic_springs(ka, kb):
    """Two springs in series, ``2 ka kb / (ka + kb)`` (0 when either is 0)."""
    if ka <= 0.0 or kb <= 0.0:
        return 0.0
    return 2.0 * ka * kb / (ka + kb)


@njit(**JIT)
def contact_stiffness(mats, ma, ra, mb, rb):
    """Normal and shear stiffness ``(kn, ks)`` [N/m] of a contact.

    ``ra``, ``rb`` are Yade's ``refR1``/``refR2``: the sphere radii, or ``2 R`` on the side of a
    wall or facet. ``kn = 2 Ea Ra Eb Rb / (Ea Ra + Eb Rb)``; ``ks`` likewise with ``E nu``.
    """
    kna = mats[ma, YOUNG] * ra
    knb = mats[mb, YOUNG] * rb
    kn = harmonic_springs(kna, knb)
    ks = harmonic_springs(kna * mats[ma, POISSON], knb * mats[mb, POISSON])
    return kn, ks

"""Materials: the parameters of each particle, wall or tool material (Yade's FrictMat, CohFrictMat).

Two kinds, as in Yade: ``"frict"`` (``FrictMat``) and ``"cohfrict"`` (``CohFrictMat``); a
contact between two ``cohfrict`` materials follows Yade's cohesive law with moments, any other
the Cundall-Strack law (:mod:`.contact.registry`), or, when one of the two materials has an
adhesion (a wall or tool surface), the adhesion law (:mod:`.contact.adhesion`).

All quantities are SI. ``poisson`` follows Yade: it is the ratio ``ks/kn`` of one particle,
not an elastic Poisson ratio.

A material table is a ``(n_materials, N_MAT_COLUMNS)`` float64 array with the column indices
below; the contact model of each pair of materials (:mod:`.contact.registry`) follows from it.
"""
import math
from dataclasses import dataclass

import numpy as np

MATERIAL_KINDS = ("frict", "cohfrict")

# material table columns
(YOUNG, POISSON, FRICTION_ANGLE, DENSITY, KIND, IS_COHESIVE, NORMAL_COHESION, SHEAR_COHESION,
 FRAGILE, ETA_ROLL, ETA_TWIST, ALPHA_KR, ALPHA_KTW, MOMENT_LAW, VISCOUS_DAMPING,
 COHESION_SIZE_EXPONENT, COHESION_REFERENCE_RADIUS, ADHESION_NORMAL, ADHESION_SHEAR) = range(19)
N_MAT_COLUMNS = 19


@dataclass(frozen=True)
class Material:
    """A particle or wall material.

    Attributes:
        young: contact modulus E [Pa]; a particle's normal spring is ``2 E R``.
        poisson: ratio ks/kn of the particle's springs [-] (Yade's ``poisson``).
        friction_angle: inter-particle friction angle [rad].
        density: particle density [kg/m3].
        kind: ``"frict"`` (FrictMat) or ``"cohfrict"`` (CohFrictMat).
        is_cohesive: (cohfrict) contacts of two cohesive materials can be bonded.
        normal_cohesion, shear_cohesion: (cohfrict) bond strengths Cn, Cs [Pa]; a bond holds
            ``Cn min(R1, R2)^2`` [N] in tension and ``Cs min(R1, R2)^2 + Fn tan(phi)`` in shear.
            Must be >= 0 (Yade's negative defaults are not accepted).
        cohesion_size_exponent, cohesion_reference_radius: (cohfrict) size-dependent bonds
            (an extension, see :mod:`.contact.cohesion`): the bond strengths become
            ``C (r / R_ref)^k r^2`` with ``r = min(R1, R2)``, ``k`` the exponent [-] and
            ``R_ref`` the reference radius [m] (needed when k != 0); k = 0: Yade's ``C r^2``.
        fragile: (cohfrict, or a surface with adhesion) a bond breaks at its strength (else
            shear is perfectly plastic: see :mod:`.contact.adhesion`).
        eta_roll, eta_twist: (cohfrict) rolling / twisting friction [-]: the moment is capped
            at ``eta R |Fn|``; a negative value means no cap (elastic moment, Yade's default).
        alpha_kr, alpha_ktw: (cohfrict) rolling / twisting stiffness factors [-]:
            ``kr = alpha ks R1 R2`` [N m/rad].
        moment_law: (cohfrict) carry rolling and twisting moments.
        viscous_damping: critical damping ratio beta of the contact dashpots [-] (an
            extension, see :mod:`.contact.damping`; 0: none, as in Yade's FrictPhys and
            CohFrictPhys).
        adhesion_normal, adhesion_shear: adhesion c_n, c_s [Pa] of a wall or tool surface to
            particles (an extension, see :mod:`.contact.adhesion`; 0: none): a sphere of
            radius R that touches it is bonded with ``c_n R^2`` [N] in tension and
            ``c_s R^2 + Fn tan(phi)`` in shear, fragile unless ``fragile`` is False. Set on
            the materials of walls and the tool; bonds of adhesion form at sphere-wall and
            sphere-tool contacts only.
    """

    young: float
    poisson: float
    friction_angle: float
    density: float
    kind: str = "frict"
    is_cohesive: bool = True
    normal_cohesion: float = 0.0
    shear_cohesion: float = 0.0
    fragile: bool = True
    eta_roll: float = -1.0
    eta_twist: float = -1.0
    alpha_kr: float = 2.0
    alpha_ktw: float = 2.0
    moment_law: bool = False
    viscous_damping: float = 0.0
    cohesion_size_exponent: float = 0.0
    cohesion_reference_radius: float = 0.0
    adhesion_normal: float = 0.0
    adhesion_shear: float = 0.0

    def __post_init__(self):
        def fail(name, allowed):
            raise ValueError(f"Material.{name} must be {allowed}, got {getattr(self, name)!r}")

        for name in ("young", "density"):
            if not getattr(self, name) > 0:
                fail(name, "> 0")
        if not self.poisson >= 0:
            fail("poisson", ">= 0 (it is the ratio ks/kn)")
        if not 0 <= self.friction_angle < math.pi / 2:
            fail("friction_angle", "in [0, pi/2) rad")
        if self.kind not in MATERIAL_KINDS:
            fail("kind", f"one of {MATERIAL_KINDS}")
        for name in ("normal_cohesion", "shear_cohesion", "alpha_kr", "alpha_ktw",
                     "viscous_damping", "cohesion_reference_radius", "adhesion_normal",
                     "adhesion_shear"):
            if not getattr(self, name) >= 0:
                fail(name, ">= 0")
        for name in ("eta_roll", "eta_twist", "cohesion_size_exponent"):
            if not math.isfinite(getattr(self, name)):
                fail(name, "finite (negative = no cap)" if name.startswith("eta") else "finite")
        if self.cohesion_size_exponent != 0 and not self.cohesion_reference_radius > 0:
            fail("cohesion_reference_radius", "> 0 [m] when cohesion_size_exponent != 0")

    def row(self):
        """This material as one row of the material table."""
        r = np.zeros(N_MAT_COLUMNS)
        r[YOUNG], r[POISSON] = self.young, self.poisson
        r[FRICTION_ANGLE], r[DENSITY] = self.friction_angle, self.density
        r[KIND] = MATERIAL_KINDS.index(self.kind)
        r[IS_COHESIVE] = float(self.is_cohesive)
        r[NORMAL_COHESION], r[SHEAR_COHESION] = self.normal_cohesion, self.shear_cohesion
        r[FRAGILE] = float(self.fragile)
        r[ETA_ROLL], r[ETA_TWIST] = self.eta_roll, self.eta_twist
        r[ALPHA_KR], r[ALPHA_KTW] = self.alpha_kr, self.alpha_ktw
        r[MOMENT_LAW] = float(self.moment_law)
        r[VISCOUS_DAMPING] = self.viscous_damping
        r[COHESION_SIZE_EXPONENT] = self.cohesion_size_exponent
        r[COHESION_REFERENCE_RADIUS] = self.cohesion_reference_radius
        r[ADHESION_NORMAL], r[ADHESION_SHEAR] = self.adhesion_normal, self.adhesion_shear
        return r


def material_table(materials):
    """``(n, N_MAT_COLUMNS)`` table of a sequence of :class:`Material`."""
    return np.array([m.row() for m in materials], dtype=np.float64).reshape(-1, N_MAT_COLUMNS)

"""Cohesion slot: ``bond``, the bonds of Yade's CohFrictPhys (Law2 ... CohesionMoment).

A bond (flag BONDED, set by :func:`bond_contact`) holds ``Cn min(Ra, Rb)^2`` [N] in tension and
adds ``Cs min(Ra, Rb)^2`` to the shear cap (:func:`.tangential.adhesive_coulomb`), times the
size factor below. Per step:

1. ``Fn = kn (un - unp)`` (:func:`tension`). A fragile contact in tension beyond its normal
   adhesion is erased (an unbonded contact is fragile with zero adhesion, so it is erased on
   separation); a non-fragile bond yields in tension (``Fn = -adhesion``, ``unp`` follows) and
   is erased when ``-unp > unp_max`` (``unp_max < 0``: never; Yade's default 0 erases at first
   yield).
2. A fragile bond whose shear force exceeds its cap breaks (:func:`break_in_shear`): the
   adhesions become 0, the cap ``max(0, Fn tan(phi))``; if ``Fn < 0`` the normal force is not
   applied in that step.

Size-dependent bonds (an extension; Yade has none): the strengths become
``C (r / R_ref)^k r^2``, r = min(Ra, Rb), with the pair's exponent k [-] and reference
radius R_ref [m] (the radius at which the bond holds ``C r^2``). The coarse-graining
argument: in a geometrically similar packing (the same porosity and coordination) a
cross-section cuts a number of bonds per unit area proportional to 1/r^2, so the macroscopic
tensile strength and cohesion scale as the bond force over r^2 (Rumpf's sigma_t ~ Z (1 - n)
F / d^2). With k = 0 (Yade's law, F = C r^2) they do not depend on the particle size: a finer
or coarser model of the same soil keeps its strength (the scale-invariant choice of Thakur
et al. and Feng & Owen). k is the exponent of the macroscopic strength in the particle size,
sigma ~ r^k: k = -1 is a bond force proportional to r, like a capillary bridge's
2 pi gamma r cos(theta), so that finer grains make a stronger soil, as in moist sand; k = 1 a
force proportional to r^3. k = 0 leaves the strengths bit for bit as Yade's.

Energy [J]: a yielding bond dissipates ``adhesion (|F_trial| - adhesion) / kn`` (to
``hist[k, H_DISSIPATED]``); a bond breaking in tension releases ``Fn^2/(2 kn)`` at the breaking
step plus its shear and moment springs (to the column ``rupture`` of ``lost``: E_RUPTURE, or
E_ADHESION for a bond of adhesion, :mod:`.adhesion`); a bond breaking in shear
releases the shear spring's energy above the frictional cap, the normal spring if in tension
and the moment springs if the moments stop with the bond; an unbonded contact erased on
separation loses its shear (and moment) springs (``lost[k, E_ERASED]``).
"""
from numba import njit

from ..jit import INLINE, JIT
from ..state import BONDED, E_ERASED, H_ADHESION_N, H_ADHESION_S, H_DISSIPATED, H_UNP
from .springs import spring_energy, stored_energy, stored_moment_energy
from .registry import (
    C_BONDABLE,
    P_COHESION_REFERENCE_RADIUS,
    P_COHESION_SIZE_EXPONENT,
    P_NORMAL_COHESION,
    P_SHEAR_COHESION,
)


@njit(**JIT)
def bond_contact(models, ma, ra, mb, rb, hist, flags, k):
    """Bond contact ``k`` if its materials are bondable: adhesions ``C (r/R_ref)^k r^2``,
    r = min(Ra, Rb), with the smaller cohesions (Yade's setCohesionNow; k = 0: ``C r^2``).
    Returns 1 if a bond was set."""
    if models.choice[ma, mb, C_BONDABLE] == 0:
        return 0
    r = min(ra, rb)
    cn = models.param[ma, mb, P_NORMAL_COHESION]
    cs = models.param[ma, mb, P_SHEAR_COHESION]
    exponent = models.param[ma, mb, P_COHESION_SIZE_EXPONENT]
    if exponent != 0.0:
        size_factor = (r / models.param[ma, mb, P_COHESION_REFERENCE_RADIUS]) ** exponent
        cn *= size_factor
        cs *= size_factor
    flags[k] |= BONDED
    hist[k, H_ADHESION_N] = cn * r * r
    hist[k, H_ADHESION_S] = cs * r * r
    return 1


@njit(**INLINE)
def tension(hist, k, un, kn, ks, kr, ktw, bonded, fragile, moments, always_moment, unp_max,
            lost, rupture):
    """Step 1 for contact ``k`` of overlap ``un`` [m]; ``moments``: its moment slots are on;
    ``rupture``: the column of ``lost`` for the energy of a breaking bond.

    Returns ``(keep, fn, broken)``: survival, the normal force [N] and 1 if a bond broke."""
    adh_n = hist[k, H_ADHESION_N]
    unp = 0.0 if fragile else hist[k, H_UNP]  # only non-fragile bonds yield: saves a load
    fn = kn * (un - unp)
    if -fn > adh_n:
        if fragile:
            released = stored_energy(hist, k, ks, kr, ktw, moments and (bonded or always_moment))
            if bonded:
                lost[k, rupture] += spring_energy(fn * fn, kn) + released
                return False, fn, 1
            lost[k, E_ERASED] += released
            return False, fn, 0
        hist[k, H_DISSIPATED] += adh_n * (-fn - adh_n) / kn
        fn = -adh_n
        unp = un + adh_n / kn
        hist[k, H_UNP] = unp
        if unp_max >= 0.0 and -unp > unp_max:
            lost[k, rupture] += spring_energy(fn * fn, kn) + stored_energy(hist, k, ks, kr, ktw,
                                                                           moments)
            return False, fn, 1
    return True, fn, 0


@njit(**JIT)
def break_in_shear(hist, flags, k, fs_mag, fn, kn, ks, kr, ktw, tan_phi, moments_stop, lost,
                   rupture):
    """Step 2: break contact ``k``'s bond, whose trial shear force is ``fs_mag`` [N] under the
    normal force ``fn`` [N]; ``moments_stop``: its moment springs stop with the bond; the
    released energy goes to column ``rupture`` of ``lost``. Returns the frictional cap [N]."""
    flags[k] &= ~BONDED
    hist[k, H_ADHESION_N] = 0.0
    hist[k, H_ADHESION_S] = 0.0
    max_fs = max(0.0, fn * tan_phi)
    released = spring_energy(fs_mag * fs_mag - max_fs * max_fs, ks)
    if fn < 0.0:
        released += spring_energy(fn * fn, kn)
    if moments_stop:
        released += stored_moment_energy(hist, k, kr, ktw)
    lost[k, rupture] += released
    return max_fs

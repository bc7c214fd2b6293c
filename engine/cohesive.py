"""The cohesive-frictional law: Yade's CohFrictPhys with Law2_ScGeom6D_CohFrictPhys_CohesionMoment.

Per step, for contact ``k`` (``Fn`` scalar, compressive positive; ``n`` from a to b):

1. ``Fn = kn (un - unp)``. A fragile contact in tension beyond its normal adhesion is erased
   (an unbonded contact is always fragile with zero adhesion, so it is erased on separation);
   a non-fragile bond yields in tension (``Fn = -adhesion``, ``unp`` follows) and is erased
   when ``-unp > unp_max`` (``unp_max < 0``: never; Yade's default 0 erases at first yield).
2. ``Fs <- rotate(Fs) - ks du_s``, capped at ``shear_adhesion + Fn tan(phi)`` (>= 0). When a
   fragile bond exceeds it, the bond breaks (adhesions become 0), the cap becomes
   ``max(0, Fn tan(phi))`` and the contact goes on as frictional; if ``Fn < 0`` the normal
   force is not applied in that step.
3. Moments (incremental form), if the moment law is on and the contact is bonded or
   ``always_moment``: ``Mb <- rotate(Mb) - kr dt dw_bend``, ``Mt <- rotate(Mt) - ktw dt dw_twist``
   (``dw = w_b - w_a``), capped at ``max_roll |F_normal|`` and ``max_twist |F_normal|`` when
   these are >= 0. Body a receives ``-(Mb + Mt)``, body b ``+(Mb + Mt)``.

Energy [J]:
    * ``hist[k, H_DISSIPATED]``: every capped spring (shear, bending, twist, and the normal
      spring of a yielding non-fragile bond) dissipates ``|F_capped| (|F_trial| -
      |F_capped|) / k``;
    * ``lost[k, E_RUPTURE]``: a bond breaking in tension releases its springs, ``Fn^2/(2 kn)``
      at the breaking step plus the shear and moment springs as the history holds them; a
      bond breaking in shear releases the shear spring's energy above the frictional cap, the
      normal spring if in tension (its force is dropped) and the moment springs if the
      moments stop with the bond;
    * ``lost[k, E_ERASED]``: an unbonded contact erased on separation loses its shear (and
      moment) springs.
"""
import math

from numba import njit

from .frictional import rotate_shear, spring_energy, stored_shear_energy
from .materials import ETA_ROLL, ETA_TWIST, MIX_ALPHA_KR, MIX_ALPHA_KTW
from .state import (
    BONDED,
    E_ERASED,
    E_RUPTURE,
    H_ADHESION_N,
    H_ADHESION_S,
    H_DISSIPATED,
    H_NORMAL,
    H_ROLL,
    H_SHEAR,
    H_TWIST,
    H_UNP,
)
from .vec import JIT, add, dot, scale, sub


@njit(**JIT)
def _load(hist, k, c):
    return (hist[k, c], hist[k, c + 1], hist[k, c + 2])


@njit(**JIT)
def _store(hist, k, c, v):
    hist[k, c] = v[0]
    hist[k, c + 1] = v[1]
    hist[k, c + 2] = v[2]


@njit(**JIT)
def moment_springs(mats, mix, ma, ra, mb, rb, ks):
    """``(kr, ktw, max_roll, max_twist)``: rolling and twisting stiffness ``alpha ks Ra Rb``
    [N m/rad] and the lever arms of their caps ``min(eta_a Ra, eta_b Rb)`` [m] (< 0: no cap)."""
    kr = ra * rb * ks * mix[ma, mb, MIX_ALPHA_KR]
    ktw = ra * rb * ks * mix[ma, mb, MIX_ALPHA_KTW]
    max_roll = min(mats[ma, ETA_ROLL] * ra, mats[mb, ETA_ROLL] * rb)
    max_twist = min(mats[ma, ETA_TWIST] * ra, mats[mb, ETA_TWIST] * rb)
    return kr, ktw, max_roll, max_twist


@njit(**JIT)
def stored_moment_energy(hist, k, kr, ktw):
    """Energy [J] of contact ``k``'s bending and twisting springs as the history holds them."""
    bend = _load(hist, k, H_ROLL)
    tw = _load(hist, k, H_TWIST)
    return spring_energy(dot(bend, bend), kr) + spring_energy(dot(tw, tw), ktw)


@njit(**JIT)
def _cap(v, limit, stiffness):
    """``(v, slip)``: ``v`` scaled down to magnitude ``limit`` if longer, and the energy
    ``limit (|v| - limit) / stiffness`` [J] the slip dissipates (0 if not)."""
    m = math.sqrt(dot(v, v))
    if m > limit:
        return scale(limit / m, v), limit * (m - limit) / stiffness
    return v, 0.0


@njit(**JIT)
def _released(hist, k, ks, kr, ktw, with_moments):
    """Stored shear energy plus, ``with_moments``, the stored moment energy [J]."""
    e = stored_shear_energy(hist, k, ks)
    if with_moments:
        e += stored_moment_energy(hist, k, kr, ktw)
    return e


@njit(inline="always", **JIT)
def cohesion_moment_force(hist, flags, k, fresh, kn, ks, tan_phi, kr, ktw, max_roll, max_twist,
                          moment_law, fragile_bond, always_moment, unp_max, un, n, shear_inc,
                          orth, twist, dw, dt, lost):
    """Apply the law to contact ``k``; the energies of ruptures and erasures go to ``lost[k]``
    (see the module docstring).

    Returns ``(keep, f, m, broken)``: whether the contact survives, the force on body a [N],
    the moment ``Mb + Mt`` [N m] (body a receives ``-m``) and 1 if a bond broke in this step.
    Inlined into the force loops: LLVM keeps a function this large out of line, and the call
    passed its arrays' fields through the stack (12 % of the pair loop on the paper bed).
    """
    bonded = (flags[k] & BONDED) != 0
    fragile = (not bonded) or fragile_bond
    adh_n = hist[k, H_ADHESION_N]
    unp = 0.0 if fragile else hist[k, H_UNP]  # only non-fragile bonds yield: saves a load
    fn = kn * (un - unp)
    if -fn > adh_n:
        if fragile:
            released = _released(hist, k, ks, kr, ktw, moment_law and (bonded or always_moment))
            if bonded:
                lost[k, E_RUPTURE] += spring_energy(fn * fn, kn) + released
                return False, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), 1
            lost[k, E_ERASED] += released
            return False, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), 0
        hist[k, H_DISSIPATED] += adh_n * (-fn - adh_n) / kn
        fn = -adh_n
        unp = un + adh_n / kn
        hist[k, H_UNP] = unp
        if unp_max >= 0.0 and -unp > unp_max:
            lost[k, E_RUPTURE] += spring_energy(fn * fn, kn) + _released(hist, k, ks, kr, ktw,
                                                                         moment_law)
            return False, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), 1
    fs = (0.0, 0.0, 0.0) if fresh else _load(hist, k, H_SHEAR)
    fs = rotate_shear(fs, orth, twist)
    fs = sub(fs, scale(ks, shear_inc))
    max_fs = max(0.0, hist[k, H_ADHESION_S] + fn * tan_phi)
    f_normal = fn
    broken = 0
    slip = 0.0  # summed and stored once: a store under the caps' branches would keep the
    # compiler from making them branch-free (the rolling cap is hit at random)
    fs_mag = math.sqrt(dot(fs, fs))
    if fs_mag > max_fs:
        if fragile and bonded:
            bonded = False
            broken = 1
            flags[k] &= ~BONDED
            hist[k, H_ADHESION_N] = 0.0
            hist[k, H_ADHESION_S] = 0.0
            max_fs = max(0.0, fn * tan_phi)
            released = spring_energy(fs_mag * fs_mag - max_fs * max_fs, ks)
            if fn < 0.0:
                released += spring_energy(fn * fn, kn)
            if moment_law and not always_moment:
                released += stored_moment_energy(hist, k, kr, ktw)
            lost[k, E_RUPTURE] += released
        else:
            slip = max_fs * (fs_mag - max_fs) / ks
        fs = scale(max_fs / fs_mag, fs)
        if fn < 0.0:
            f_normal = 0.0
    _store(hist, k, H_SHEAR, fs)
    _store(hist, k, H_NORMAL, n)
    moment = (0.0, 0.0, 0.0)
    if moment_law and (bonded or always_moment):
        w_twist = dot(n, dw)
        w_bend = sub(dw, scale(w_twist, n))
        bend = sub(rotate_shear(_load(hist, k, H_ROLL), orth, twist), scale(kr * dt, w_bend))
        tw = sub(rotate_shear(_load(hist, k, H_TWIST), orth, twist), scale(ktw * dt * w_twist, n))
        if max_roll >= 0.0:
            bend, slip_bend = _cap(bend, max_roll * abs(f_normal), kr)
            slip += slip_bend
        if max_twist >= 0.0:
            tw, slip_twist = _cap(tw, max_twist * abs(f_normal), ktw)
            slip += slip_twist
        _store(hist, k, H_ROLL, bend)
        _store(hist, k, H_TWIST, tw)
        moment = add(bend, tw)
    hist[k, H_DISSIPATED] += slip
    f = (-f_normal * n[0] - fs[0], -f_normal * n[1] - fs[1], -f_normal * n[2] - fs[2])
    return True, f, moment, broken

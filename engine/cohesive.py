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
"""
import math

from numba import njit

from .frictional import rotate_shear
from .state import BONDED, H_ADHESION_N, H_ADHESION_S, H_NORMAL, H_ROLL, H_SHEAR, H_TWIST, H_UNP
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
def _cap(v, limit):
    """``v`` scaled down to magnitude ``limit`` if longer."""
    m = math.sqrt(dot(v, v))
    if m > limit:
        return scale(limit / m, v)
    return v


@njit(**JIT)
def cohesion_moment_force(hist, flags, k, fresh, kn, ks, tan_phi, kr, ktw, max_roll, max_twist,
                          moment_law, fragile_bond, always_moment, unp_max, un, n, shear_inc,
                          orth, twist, dw, dt):
    """Apply the law to contact ``k``.

    Returns ``(keep, f, m, broken)``: whether the contact survives, the force on body a [N],
    the moment ``Mb + Mt`` [N m] (body a receives ``-m``) and 1 if a bond broke in this step.
    """
    bonded = (flags[k] & BONDED) != 0
    fragile = (not bonded) or fragile_bond
    adh_n = hist[k, H_ADHESION_N]
    unp = hist[k, H_UNP]
    fn = kn * (un - unp)
    if -fn > adh_n:
        if fragile:
            return False, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), 1 if bonded else 0
        fn = -adh_n
        unp = un + adh_n / kn
        hist[k, H_UNP] = unp
        if unp_max >= 0.0 and -unp > unp_max:
            return False, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), 1
    fs = (0.0, 0.0, 0.0) if fresh else _load(hist, k, H_SHEAR)
    fs = rotate_shear(fs, orth, twist)
    fs = sub(fs, scale(ks, shear_inc))
    max_fs = max(0.0, hist[k, H_ADHESION_S] + fn * tan_phi)
    f_normal = fn
    broken = 0
    fs_mag = math.sqrt(dot(fs, fs))
    if fs_mag > max_fs:
        if fragile and bonded:
            bonded = False
            broken = 1
            flags[k] &= ~BONDED
            hist[k, H_ADHESION_N] = 0.0
            hist[k, H_ADHESION_S] = 0.0
            max_fs = max(0.0, fn * tan_phi)
        fs = scale(max_fs / fs_mag, fs)
        if fn < 0.0:
            f_normal = 0.0
    _store(hist, k, H_SHEAR, fs)
    _store(hist, k, H_NORMAL, n)
    moment = (0.0, 0.0, 0.0)
    if moment_law and (bonded or always_moment):
        w_twist = dot(n, dw)
        w_bend = sub(dw, scale(w_twist, n))
        mb = sub(rotate_shear(_load(hist, k, H_ROLL), orth, twist), scale(kr * dt, w_bend))
        mt = sub(rotate_shear(_load(hist, k, H_TWIST), orth, twist), scale(ktw * dt * w_twist, n))
        if max_roll >= 0.0:
            mb = _cap(mb, max_roll * abs(f_normal))
        if max_twist >= 0.0:
            mt = _cap(mt, max_twist * abs(f_normal))
        _store(hist, k, H_ROLL, mb)
        _store(hist, k, H_TWIST, mt)
        moment = add(mb, mt)
    f = (-f_normal * n[0] - fs[0], -f_normal * n[1] - fs[1], -f_normal * n[2] - fs[2])
    return True, f, moment, broken

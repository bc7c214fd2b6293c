"""Tangential slot: the incremental shear spring with a Coulomb cap.

The trial force ``Fs <- rotate(Fs) - ks du_s`` (:func:`trial_shear`) is capped by one of:
    * ``coulomb`` (Law2_ScGeom_FrictPhys_CundallStrack): ``|Fs| <= Fn tan(phi)``;
    * ``adhesive_coulomb`` (Law2_ScGeom6D_CohFrictPhys_CohesionMoment):
      ``|Fs| <= max(0, shear_adhesion + Fn tan(phi))``; a fragile bond that exceeds it breaks
      (:func:`.cohesion.break_in_shear`) and the contact goes on as frictional.
The sign convention is Yade's: the force on body a is ``-Fn n - Fs``. A capped spring
dissipates ``|F_capped| (|F_trial| - |F_capped|) / k`` [J] (the capped force times the slip).
"""
import math

from numba import njit

from ..jit import INLINE, JIT
from ..state import H_ADHESION_S, H_SHEAR
from ..vec import dot, scale, sub
from .cohesion import break_in_shear
from .geometry import ZERO, rotate_shear


@njit(**INLINE)
def trial_shear(hist, k, fresh, orth, twist, ks, shear_inc):
    """The last step's shear force [N] carried into the new frame, minus ``ks shear_inc``."""
    if fresh:
        fs = ZERO
    else:
        fs = (hist[k, H_SHEAR], hist[k, H_SHEAR + 1], hist[k, H_SHEAR + 2])
    fs = rotate_shear(fs, orth, twist)
    return sub(fs, scale(ks, shear_inc))


@njit(**JIT)
def coulomb(fs, fn, tan_phi, ks):
    """CundallStrack's cap ``Fn tan(phi)`` on the trial force ``fs``; returns ``(fs, slip)``,
    ``slip`` the dissipated energy [J]."""
    fs2 = dot(fs, fs)
    cap = fn * tan_phi
    if fs2 > cap * cap:
        trial = fs2**0.5
        r = cap / trial
        return (fs[0] * r, fs[1] * r, fs[2] * r), cap * (trial - cap) / ks
    return fs, 0.0


@njit(**INLINE)
def adhesive_coulomb(hist, flags, k, fs, fn, kn, ks, kr, ktw, tan_phi, bonded, fragile,
                     moments_stop, lost, rupture):
    """CohesionMoment's cap on the trial force ``fs`` with the contact's shear adhesion; a
    fragile bond beyond it breaks (``moments_stop``: its moment springs ``kr``, ``ktw`` stop with
    it; ``rupture``: the column of ``lost`` for the energy it releases).

    Returns ``(fs, slip, f_normal, broken)``: the capped force, the dissipated energy [J],
    the normal force to apply [N] (0 in the step a bond in tension breaks in shear) and 1 if a
    bond broke."""
    max_fs = max(0.0, hist[k, H_ADHESION_S] + fn * tan_phi)
    f_normal = fn
    broken = 0
    slip = 0.0
    fs_mag = math.sqrt(dot(fs, fs))
    if fs_mag > max_fs:
        if fragile and bonded:
            broken = 1
            max_fs = break_in_shear(hist, flags, k, fs_mag, fn, kn, ks, kr, ktw, tan_phi,
                                    moments_stop, lost, rupture)
        else:
            slip = max_fs * (fs_mag - max_fs) / ks
        fs = scale(max_fs / fs_mag, fs)
        if fn < 0.0:
            f_normal = 0.0
    return fs, slip, f_normal, broken

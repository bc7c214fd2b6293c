"""Damping slot: ``dashpot``, viscous damping in parallel with the springs of either law.

A model extension (not in the paper's Yade setup): a rate-dependent soil response. A contact
of critical damping ratio ``beta`` and effective mass ``m`` [kg] (the two bodies' reduced
mass; a body's own mass against a wall or the tool) has the dashpots

    ``cn = 2 beta sqrt(m kn)``, ``cs = 2 beta sqrt(m ks)`` [N s/m],

which add ``-cn v_n`` to the compressive normal force and ``-cs v_t`` to the shear force, with
``v_n``, ``v_t`` the normal and tangential relative velocity of b against a at the contact
point [m/s]. For a head-on linear contact this is the damped oscillator of damping ratio
``beta``: restitution ``exp(-pi beta / sqrt(1 - beta^2))`` if the force could pull, higher
when (as here, and as in Yade's ViscElPhys) it may not (0.298 instead of 0.163 at beta 0.5).
``beta`` is the damping ratio of the normal mode; the tangential mode's effective mass also
involves the rotational inertia (2/7 m for a rolling sphere), so its damping ratio differs.

Limits: the normal dashpot never makes the normal force of an unbonded contact tensile (a
bonded contact's dashpot does resist separation; the bond's strength applies to its spring
force, as the law defines it); the shear dashpot only uses the room the Coulomb cap
``shear_adhesion + Fn tan(phi)`` leaves above the spring force (a sliding contact is governed
by friction). The work the dashpots take out, ``-dt (F_v . v)``, is the contact's viscous
dissipation [J].
"""
import math

from numba import njit

from ..jit import JIT
from ..vec import dot, scale, sub


@njit(**JIT)
def dashpot_coefficients(beta, m_eff, kn, ks):
    """``(cn, cs)`` [N s/m] of damping ratio ``beta`` for effective mass ``m_eff`` [kg]."""
    return 2.0 * beta * math.sqrt(m_eff * kn), 2.0 * beta * math.sqrt(m_eff * ks)


@njit(**JIT)
def add_dashpots(f, n, v_contact, cn, cs, shear_cap_base, tan_phi, bonded, dt):
    """Force on body a [N] with the dashpots added to the law's force ``f`` (``f = -Fn n - Fs``).

    ``v_contact`` (3,) [m/s] is the velocity of b against a at the contact point,
    ``shear_cap_base`` [N] the shear adhesion of the contact.
    Returns ``(f, fn_visc, dissipated)``: the force, the dashpot's normal force [N]
    (compressive positive) and the energy [J] the dashpots take out in this step (>= 0).
    """
    v_n = dot(n, v_contact)  # separation speed
    shear_vel = sub(v_contact, scale(v_n, n))
    fn = -dot(f, n)
    fs = sub(scale(-1.0, f), scale(fn, n))
    fn_visc = -cn * v_n
    if not bonded and fn + fn_visc < 0.0:
        fn_visc = -max(fn, 0.0)
    fs_visc = scale(-cs, shear_vel)
    room = max(0.0, shear_cap_base + fn * tan_phi - math.sqrt(dot(fs, fs)))
    mag = math.sqrt(dot(fs_visc, fs_visc))
    if mag > room:
        fs_visc = scale(room / mag, fs_visc)
    dissipated = -dt * (fn_visc * v_n + dot(fs_visc, shear_vel))
    out = (f[0] - fn_visc * n[0] - fs_visc[0], f[1] - fn_visc * n[1] - fs_visc[1],
           f[2] - fn_visc * n[2] - fs_visc[2])
    return out, fn_visc, dissipated

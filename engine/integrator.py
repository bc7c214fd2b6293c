"""Yade's NewtonIntegrator: leapfrog with Cundall local damping, rigid clumps.

One parallel pass over bodies does, per body and in a fixed order:
1. the sum of its member spheres' contact forces and torques (each sphere's own pair row,
   wall and tool slots summed by the force passes, then the outputs of the pair slots where
   it is b, which the pair list stores in the order of b; the sum order does not depend on
   the thread count):
   ``F = sum f_s``, ``T = sum t_s + (x_s - x_b) x f_s``;
2. the translation ``v += dt a`` with ``a = F/m + g`` damped per component
   (``a_i *= 1 - lambda sign(a_i (v_i + a_i dt/2))``, gravity damped when ``damp_gravity``);
3. the rotation: for spherical bodies ``w += dt T/I`` damped likewise, ``q <- dq(w dt) q``;
   for aspherical bodies the torque is damped (``T_i *= 1 - lambda sign(T_i w_i)``) and the
   Allen-Tildesley leapfrog on the angular momentum advances ``q``;
4. ``x += v dt`` and the rigid motion of the members (positions and velocities).
Bodies without the DYNAMIC flag keep their velocities and only move.

The energy the damping takes out of a body in a step is ``-dt F_damp . (v_old + v_new)/2``
(translation and spherical rotation: the leapfrog's exact change of kinetic energy; for
aspherical bodies ``-dt (T_damped - T) . (w_old + w_new)/2``).
"""
import math

from numba import njit, prange

from .jit import INLINE
from .state import ASPHERICAL, DYNAMIC, O_FORCE, O_PAIR_TORQUE_B
from .vec import (
    JIT,
    add,
    cross,
    load3,
    load4,
    qmul,
    qnormalize,
    quat_from_rotation_vector,
    rotate,
    rotation_matrix_apply,
    store3,
    store4,
    sub,
)

@njit(**JIT)
def sphere_force(s, spheres, pairs):
    """Total contact force and torque ``(f, t)`` on sphere ``s`` from the last force pass:
    the sums of the force passes (its pair slots where it is a, its wall and tool slots:
    ``spheres.pair_load``), then the pair slots where it is b (force reversed).

    The loads of the slots where ``s`` is b are the rows ``tr_row[s]`` to ``tr_row[s + 1]``
    of ``pairs.out`` (see ContactList), read in turn whatever their flags: an inactive
    slot's row is zero, and adding a zero leaves the bits of the sums unchanged (they start
    at +0 and so are never -0)."""
    load, out = spheres.pair_load, pairs.out
    f = (load[s, 0], load[s, 1], load[s, 2])
    t = (load[s, 3], load[s, 4], load[s, 5])
    b = O_PAIR_TORQUE_B
    for q in range(pairs.tr_row[s], pairs.tr_row[s + 1]):
        f = (f[0] - out[q, O_FORCE], f[1] - out[q, O_FORCE + 1], f[2] - out[q, O_FORCE + 2])
        t = (t[0] + out[q, b], t[1] + out[q, b + 1], t[2] + out[q, b + 2])
    return f, t


@njit(**JIT)
def _sign(x):
    return 1.0 if x > 0.0 else (-1.0 if x < 0.0 else 0.0)


@njit(**JIT)
def damp_second_order(acc, vel, damping, dt):
    """Yade's cundallDamp2nd: ``a_i *= 1 - lambda sign(a_i (v_i + a_i dt/2))``."""
    return (
        acc[0] * (1.0 - damping * _sign(acc[0] * (vel[0] + 0.5 * dt * acc[0]))),
        acc[1] * (1.0 - damping * _sign(acc[1] * (vel[1] + 0.5 * dt * acc[1]))),
        acc[2] * (1.0 - damping * _sign(acc[2] * (vel[2] + 0.5 * dt * acc[2]))),
    )


@njit(**JIT)
def damp_first_order(torque, angvel, damping):
    """Yade's cundallDamp1st: ``T_i *= 1 - lambda sign(T_i w_i)``."""
    return (
        torque[0] * (1.0 - damping * _sign(torque[0] * angvel[0])),
        torque[1] * (1.0 - damping * _sign(torque[1] * angvel[1])),
        torque[2] * (1.0 - damping * _sign(torque[2] * angvel[2])),
    )


@njit(**JIT)
def _damping_loss(weight, raw, damped, u_old, u_new, dt):
    """``-dt sum_i weight_i (damped_i - raw_i) (u_old_i + u_new_i) / 2`` [J]: the work taken
    by the damping of an acceleration (``weight`` mass or inertia) or torque (``weight`` 1)."""
    e = 0.0
    for i in range(3):
        e -= weight[i] * (damped[i] - raw[i]) * 0.5 * (u_old[i] + u_new[i])
    return dt * e


@njit(**JIT)
def rotate_spherical(q, w, dt):
    """``q <- AngleAxis(|w| dt, w/|w|) q``, normalised."""
    wn = math.sqrt(w[0] * w[0] + w[1] * w[1] + w[2] * w[2])
    if wn > 0.0:
        q = qmul(quat_from_rotation_vector(wn * dt, (w[0] / wn, w[1] / wn, w[2] / wn)), q)
    return qnormalize(q)


@njit(**JIT)
def _dot_q(w, q):
    """Yade's DotQ: ``1/2 q (0, w)``, ``w`` in the body frame."""
    return (
        0.5 * (-q[1] * w[0] - q[2] * w[1] - q[3] * w[2]),
        0.5 * (q[0] * w[0] - q[3] * w[1] + q[2] * w[2]),
        0.5 * (q[3] * w[0] + q[0] * w[1] - q[1] * w[2]),
        0.5 * (-q[2] * w[0] + q[1] * w[1] + q[0] * w[2]),
    )


@njit(**INLINE)
def leapfrog_aspherical(q, angmom, torque, inertia, dt):
    """Allen & Tildesley (1989) leapfrog for a free rigid body, as Yade implements it.

    ``angmom`` is the world-frame angular momentum at t - dt/2, ``torque`` at t. Returns the
    new ``(q, angmom, angvel)`` with ``angvel`` the world-frame angular velocity at t + dt/2.
    """
    qc = (q[0], -q[1], -q[2], -q[3])  # world -> body
    l_n = (angmom[0] + 0.5 * dt * torque[0], angmom[1] + 0.5 * dt * torque[1],
           angmom[2] + 0.5 * dt * torque[2])
    lb = rotation_matrix_apply(qc, l_n)
    wb = (lb[0] / inertia[0], lb[1] / inertia[1], lb[2] / inertia[2])
    dq = _dot_q(wb, q)
    q_half = (q[0] + 0.5 * dt * dq[0], q[1] + 0.5 * dt * dq[1], q[2] + 0.5 * dt * dq[2],
              q[3] + 0.5 * dt * dq[3])
    angmom = (angmom[0] + dt * torque[0], angmom[1] + dt * torque[1], angmom[2] + dt * torque[2])
    lb = rotation_matrix_apply(qc, angmom)
    wb = (lb[0] / inertia[0], lb[1] / inertia[1], lb[2] / inertia[2])
    dq = _dot_q(wb, q_half)
    q = (q[0] + dt * dq[0], q[1] + dt * dq[1], q[2] + dt * dq[2], q[3] + dt * dq[3])
    angvel = rotate(q, wb)
    return qnormalize(q), angmom, angvel


@njit(parallel=True, **JIT)
def integrate(bodies, spheres, pairs, settings, damped):
    """Advance every body by one step and move its member spheres; fills ``bodies.disp`` and
    adds the energy each body lost to local damping [J] to ``damped`` (nb,)."""
    dt = settings.dt
    lam = settings.damping
    g = (settings.gx, settings.gy, settings.gz)
    damp_gravity = settings.damp_gravity
    pos, quat, vel, angvel, angmom = bodies.pos, bodies.quat, bodies.vel, bodies.angvel, bodies.angmom
    mass, inertia_all, body_flags = bodies.mass, bodies.inertia, bodies.flags
    first_all, count_all = bodies.first, bodies.count
    force, torque, disp_all = bodies.force, bodies.torque, bodies.disp
    spos, svel, soffset, sref = spheres.pos, spheres.vel, spheres.offset, spheres.pos_ref
    for b in prange(mass.shape[0]):
        xb = load3(pos, b)
        f = (0.0, 0.0, 0.0)
        t = (0.0, 0.0, 0.0)
        first = first_all[b]
        last = first + count_all[b]
        for s in range(first, last):
            fs, ts = sphere_force(s, spheres, pairs)
            f = add(f, fs)
            t = add(add(t, ts), cross(sub(load3(spos, s), xb), fs))
        store3(force, b, f)
        store3(torque, b, t)
        v = load3(vel, b)
        w = load3(angvel, b)
        q = load4(quat, b)
        flags = body_flags[b]
        if flags & DYNAMIC:
            m = mass[b]
            a = (f[0] / m, f[1] / m, f[2] / m)
            a_raw = add(a, g)
            if damp_gravity:
                a = damp_second_order(a_raw, v, lam, dt)
            else:
                a = add(damp_second_order(a, v, lam, dt), g)
            v_old = v
            v = (v[0] + dt * a[0], v[1] + dt * a[1], v[2] + dt * a[2])
            inertia = load3(inertia_all, b)
            w_old = w
            if flags & ASPHERICAL:
                t_damped = damp_first_order(t, w, lam)
                q, lb, w = leapfrog_aspherical(q, load3(angmom, b), t_damped, inertia, dt)
                store3(angmom, b, lb)
                spin_weight, spin_raw, spin_damped = (1.0, 1.0, 1.0), t, t_damped
            else:
                wdot_raw = (t[0] / inertia[0], t[1] / inertia[1], t[2] / inertia[2])
                wdot = damp_second_order(wdot_raw, w, lam, dt)
                w = (w[0] + dt * wdot[0], w[1] + dt * wdot[1], w[2] + dt * wdot[2])
                q = rotate_spherical(q, w, dt)
                spin_weight, spin_raw, spin_damped = inertia, wdot_raw, wdot
            if lam != 0.0:
                damped[b] += (_damping_loss((m, m, m), a_raw, a, v_old, v, dt)
                              + _damping_loss(spin_weight, spin_raw, spin_damped, w_old, w, dt))
            store3(vel, b, v)
            store3(angvel, b, w)
        else:
            q = rotate_spherical(q, w, dt)
        xb = (xb[0] + dt * v[0], xb[1] + dt * v[1], xb[2] + dt * v[2])
        store3(pos, b, xb)
        store4(quat, b, q)
        disp = 0.0
        for s in range(first, last):
            arm = rotate(q, load3(soffset, s))
            xs = add(xb, arm)
            store3(spos, s, xs)
            store3(svel, s, add(v, cross(w, arm)))
            d = sub(xs, load3(sref, s))
            disp = max(disp, d[0] * d[0] + d[1] * d[1] + d[2] * d[2])
        disp_all[b] = disp

"""Contact force loops: one parallel pass over sphere pairs, one over sphere-wall pairs.

Each slot computes its geometry (Yade's Ig2_Sphere_Sphere_ScGeom / Ig2_Facet_Sphere_ScGeom),
applies the contact law and writes its force and torques to ``out``; nothing is accumulated
here, so the loops are race-free and the per-body sums (in the integrator) happen in a fixed
order whatever the thread count.

Contact life cycle (Yade's): a pair becomes a contact when the overlap ``un >= 0``; it stays
one while ``un >= 0`` and is erased, with its history, as soon as ``un < 0``.
"""
import math

from numba import njit, prange

from .frictional import frame_motion, frictional_force
from .materials import MIX_TAN_PHI, contact_stiffness
from .state import ACTIVE, O_FORCE, O_TORQUE_A, O_TORQUE_B
from .vec import JIT, add, cross, dot, load3, scale, sub


@njit(**JIT)
def _store_out(out, k, f, ta, tb):
    for c in range(3):
        out[k, O_FORCE + c] = f[c]
        out[k, O_TORQUE_A + c] = ta[c]
        out[k, O_TORQUE_B + c] = tb[c]


@njit(parallel=True, **JIT)
def sphere_pair_forces(bodies, spheres, mats, mix, pairs, dt):
    """Forces of every sphere-sphere slot of ``pairs`` (velocities at t - dt/2, positions at t)."""
    pos = spheres.pos
    rad = spheres.radius
    flags = pairs.flags
    hist = pairs.hist
    for k in prange(pairs.n[0]):
        i = pairs.a[k]
        j = pairs.b[k]
        d = sub(load3(pos, j), load3(pos, i))
        dist2 = dot(d, d)
        ri = rad[i]
        rj = rad[j]
        active = flags[k] & ACTIVE
        if not active and dist2 > (ri + rj) * (ri + rj):
            continue
        dist = math.sqrt(dist2)
        un = ri + rj - dist
        if un < 0.0:
            flags[k] = 0
            continue
        fresh = not active
        if fresh:
            flags[k] = ACTIVE
        n = scale(1.0 / dist, d)
        wi = load3(bodies.angvel, spheres.body[i])
        wj = load3(bodies.angvel, spheres.body[j])
        orth, twist = frame_motion(hist, k, fresh, n, add(wi, wj), dt)
        # incident velocity with Yade's avoidGranularRatcheting correction
        alpha = (ri + rj) / (ri + rj - un)
        dv = sub(load3(spheres.vel, j), load3(spheres.vel, i))
        v_rel = sub(sub(scale(alpha, dv), cross(wj, scale(rj, n))), cross(wi, scale(ri, n)))
        vt = sub(v_rel, scale(dot(n, v_rel), n))
        mi = spheres.material[i]
        mj = spheres.material[j]
        kn, ks = contact_stiffness(mats, mi, ri, mj, rj)
        fn, fs = frictional_force(
            hist, k, fresh, kn, ks, mix[mi, mj, MIX_TAN_PHI], un, n, scale(dt, vt), orth, twist
        )
        f = (-fn * n[0] - fs[0], -fn * n[1] - fs[1], -fn * n[2] - fs[2])
        nf = cross(n, f)
        _store_out(pairs.out, k, f, scale(ri - 0.5 * un, nf), scale(rj - 0.5 * un, nf))


@njit(parallel=True, **JIT)
def sphere_wall_forces(bodies, spheres, walls, mats, mix, wall_contacts, dt):
    """Forces of every sphere-wall slot. The wall is Yade's body 1 with reference radius 2R;
    ``out`` holds the force and torque on the sphere."""
    flags = wall_contacts.flags
    hist = wall_contacts.hist
    for k in prange(wall_contacts.n[0]):
        s = wall_contacts.a[k]
        w = wall_contacts.b[k]
        nw = load3(walls.normal, w)
        dist = dot(sub(load3(spheres.pos, s), load3(walls.point, w)), nw)
        if dist < 0.0:  # two-sided: the normal points from the plane to the sphere
            nw = scale(-1.0, nw)
            dist = -dist
        r = spheres.radius[s]
        active = flags[k] & ACTIVE
        if not active and dist > r:
            continue
        un = r - dist
        if un < 0.0:
            flags[k] = 0
            continue
        fresh = not active
        if fresh:
            flags[k] = ACTIVE
        ws = load3(bodies.angvel, spheres.body[s])
        orth, twist = frame_motion(hist, k, fresh, nw, ws, dt)
        arm = r - 0.5 * un
        v_rel = sub(load3(spheres.vel, s), cross(ws, scale(arm, nw)))
        vt = sub(v_rel, scale(dot(nw, v_rel), nw))
        mw = walls.material[w]
        ms = spheres.material[s]
        kn, ks = contact_stiffness(mats, mw, 2.0 * r, ms, r)
        fn, fs = frictional_force(
            hist, k, fresh, kn, ks, mix[mw, ms, MIX_TAN_PHI], un, nw,
            scale(dt, vt), orth, twist,
        )
        f_wall = (-fn * nw[0] - fs[0], -fn * nw[1] - fs[1], -fn * nw[2] - fs[2])
        _store_out(wall_contacts.out, k, scale(-1.0, f_wall), scale(arm, cross(nw, f_wall)),
                   (0.0, 0.0, 0.0))

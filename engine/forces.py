"""Contact force loops: one parallel pass over sphere pairs, one over sphere-wall pairs.

Each slot computes its geometry (Yade's Ig2_Sphere_Sphere_ScGeom(6D) /
Ig2_Facet_Sphere_ScGeom(6D)), applies the contact law of its material pair and writes its
force and torques to ``out``, and the pair pass sums the loads of each sphere's own row (the
slots where it is a) too; every write has one owner, so the loops are race-free, and the
per-body sums (in the integrator) run in an order fixed by the lists whatever the thread
count.

Contact life cycle (Yade's): a pair becomes a contact when the overlap ``un >= 0``; the law
decides when it ends (CundallStrack: as soon as ``un < 0``; CohesionMoment: see
:mod:`.cohesive`). A contact's history is erased with it.

Energy: the laws add what a contact dissipates by sliding and capped moments to its history
row (H_DISSIPATED, moved to the slot's row of a per-slot array when the contact ends) and what
ruptures and erasures release to that per-slot row, race-free like ``out``; the elastic
energy is not tracked per step but recomputed on demand from ``out`` and the history
(:func:`contact_elastic_energy`).
"""
import math

import numpy as np
from numba import njit, prange

from .cohesive import cohesion_moment_force, moment_springs, stored_moment_energy
from .frictional import frame_motion, frictional_force, spring_energy, stored_shear_energy
from .materials import (
    LAW_CUNDALL_STRACK,
    MIX_BONDABLE,
    MIX_FRAGILE,
    MIX_LAW,
    MIX_MOMENT_LAW,
    MIX_NORMAL_COHESION,
    MIX_SHEAR_COHESION,
    MIX_TAN_PHI,
    MIX_VISCOUS_DAMPING,
    contact_stiffness,
)
from .state import (
    ACTIVE,
    DYNAMIC,
    BONDED,
    E_ERASED,
    E_FRICTION,
    E_VISCOUS,
    H_ADHESION_N,
    H_ADHESION_S,
    H_DISSIPATED,
    H_NORMAL,
    H_ROLL,
    H_SHEAR,
    H_VISCOUS_N,
    N_HIST,
    O_FORCE,
    O_PAIR_TORQUE_B,
    O_TORQUE_A,
    O_TORQUE_B,
)
from .prefetch import prefetch_elem, prefetch_row
from .vec import JIT, add, cross, dot, load3, scale, sub
from .viscous import add_dashpots, dashpot_coefficients

# slots between the prefetch of a pair's data and its use (8, 16 and 32 measured alike)
PREFETCH_AHEAD = 16


@njit(**JIT)
def bond_contact(mats, mix, ma, ra, mb, rb, hist, flags, k):
    """Bond contact ``k`` if both materials are cohesive: adhesions ``C min(Ra, Rb)^2`` with
    the smaller cohesions (Yade's setCohesionNow). Returns 1 if a bond was set."""
    if mix[ma, mb, MIX_BONDABLE] == 0.0:
        return 0
    r = min(ra, rb)
    flags[k] |= BONDED
    hist[k, H_ADHESION_N] = mix[ma, mb, MIX_NORMAL_COHESION] * r * r
    hist[k, H_ADHESION_S] = mix[ma, mb, MIX_SHEAR_COHESION] * r * r
    return 1


@njit(**JIT)
def open_contact(hist, flags, k):
    """A fresh contact: ACTIVE, no history."""
    flags[k] = ACTIVE
    for c in range(H_ROLL, N_HIST):
        hist[k, c] = 0.0


@njit(**JIT)
def end_contact(hist, flags, out, out_k, lost, k):
    """Erase contact ``k``: its output row ``out_k`` becomes zero (the integrator sums slots
    without looking at their flags) and its pending dissipation moves to the slot's ``lost``
    row (a rebuild carries the history of live contacts only)."""
    flags[k] = 0
    for c in range(out.shape[1]):
        out[out_k, c] = 0.0
    lost[k, E_FRICTION] += hist[k, H_DISSIPATED]


@njit(inline="always", **JIT)
def contact_law(mats, mix, ma, ra, mb, rb, hist, flags, k, fresh, un, n, shear_inc, orth,
                twist, dw, v_contact, m_eff, settings, lost):
    """Apply the law of the material pair (ma, mb) with reference radii (ra, rb) [m], then the
    pair's dashpots (:mod:`.viscous`) if its damping ratio is not 0 (:func:`has_dashpots`:
    the callers compute the dashpots' inputs only then, and pass zeros otherwise).
    ``v_contact`` (3,) [m/s] is the velocity of b against a at the contact point (the arms of
    the forces, no ratcheting correction: the dashpots' work is then exact to O(dt)),
    ``m_eff`` [kg] the contact's effective mass. The slot's plastic dissipation [J] goes to
    ``hist[k, H_DISSIPATED]``, the energy of ruptures, erasures and dashpots [J] to
    ``lost[k]`` (columns E_RUPTURE, E_ERASED, E_VISCOUS). Inlined into the force loops: a
    call per contact would cost a quarter of the loop's time.

    Returns ``(keep, f, m, broken)``: survival, force on body a [N], moment ``m`` [N m]
    (a receives ``-m``, b ``+m``), bonds broken (0 or 1).
    """
    kn, ks = contact_stiffness(mats, ma, ra, mb, rb)
    tan_phi = mix[ma, mb, MIX_TAN_PHI]
    if mix[ma, mb, MIX_LAW] == LAW_CUNDALL_STRACK:
        if un < 0.0:
            lost[k, E_ERASED] += stored_shear_energy(hist, k, ks)
            return False, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), 0
        fn, fs = frictional_force(hist, k, fresh, kn, ks, tan_phi, un, n, shear_inc, orth, twist)
        f = (-fn * n[0] - fs[0], -fn * n[1] - fs[1], -fn * n[2] - fs[2])
        keep = True
        m = (0.0, 0.0, 0.0)
        b = 0
    else:
        kr, ktw, max_roll, max_twist = moment_springs(mats, mix, ma, ra, mb, rb, ks)
        keep, f, m, b = cohesion_moment_force(
            hist, flags, k, fresh, kn, ks, tan_phi, kr, ktw, max_roll, max_twist,
            mix[ma, mb, MIX_MOMENT_LAW] > 0.0, mix[ma, mb, MIX_FRAGILE] > 0.0,
            settings.always_moment, settings.unp_max, un, n, shear_inc, orth, twist, dw,
            settings.dt, lost)
    beta = mix[ma, mb, MIX_VISCOUS_DAMPING]
    if keep and beta > 0.0:
        cn, cs = dashpot_coefficients(beta, m_eff, kn, ks)
        f, fn_visc, dissipated = add_dashpots(f, n, v_contact, cn, cs, hist[k, H_ADHESION_S],
                                              tan_phi, (flags[k] & BONDED) != 0, settings.dt)
        hist[k, H_VISCOUS_N] = fn_visc
        lost[k, E_VISCOUS] += dissipated
    return keep, f, m, b


@njit(**JIT)
def has_dashpots(mix, ma, mb):
    """Whether contacts between materials ``ma`` and ``mb`` have dashpots."""
    return mix[ma, mb, MIX_VISCOUS_DAMPING] > 0.0


@njit(**JIT)
def reduced_mass(bodies, ba, bb):
    """Effective mass [kg] of a contact between bodies ``ba`` and ``bb``: the reduced mass,
    or the dynamic body's own mass against a body that moves as prescribed (infinite mass,
    like a wall or the tool); 0 if neither is dynamic."""
    da = (bodies.flags[ba] & DYNAMIC) != 0
    db = (bodies.flags[bb] & DYNAMIC) != 0
    ma, mb = bodies.mass[ba], bodies.mass[bb]
    if da and db:
        return ma * mb / (ma + mb)
    return ma if da else (mb if db else 0.0)


@njit(**JIT)
def history_energy(mats, mix, ma, ra, mb, rb, hist, flags, k, always_moment):
    """Energy [J] of contact ``k``'s shear spring and, where the moment law acts, its bending
    and twisting springs, as its history holds them."""
    _, ks = contact_stiffness(mats, ma, ra, mb, rb)
    e = stored_shear_energy(hist, k, ks)
    # MIX_MOMENT_LAW is set only for pairs under the cohesive law
    if mix[ma, mb, MIX_MOMENT_LAW] > 0.0 and ((flags[k] & BONDED) != 0 or always_moment):
        kr, ktw, _, _ = moment_springs(mats, mix, ma, ra, mb, rb, ks)
        e += stored_moment_energy(hist, k, kr, ktw)
    return e


@njit(**JIT)
def contact_elastic_energy(mats, mix, ma, ra, mb, rb, hist, flags, k, f_a, always_moment):
    """Energy [J] stored in the springs of active contact ``k`` after the last force pass,
    ``f_a`` being the force on body a [N]: ``Fn^2/(2 kn)`` plus :func:`history_energy`."""
    kn, _ = contact_stiffness(mats, ma, ra, mb, rb)
    n = (hist[k, H_NORMAL], hist[k, H_NORMAL + 1], hist[k, H_NORMAL + 2])
    fs = (hist[k, H_SHEAR], hist[k, H_SHEAR + 1], hist[k, H_SHEAR + 2])
    # f_a = -(Fn + Fn_visc) n - Fs - Fs_visc, the shear dashpot being normal to n
    fn = -dot(add(f_a, fs), n) - hist[k, H_VISCOUS_N]
    return spring_energy(fn * fn, kn) + history_energy(mats, mix, ma, ra, mb, rb, hist, flags,
                                                       k, always_moment)


@njit(**JIT)
def _store_out(out, k, f, ta, tb):
    for c in range(3):
        out[k, O_FORCE + c] = f[c]
        out[k, O_TORQUE_A + c] = ta[c]
        out[k, O_TORQUE_B + c] = tb[c]


@njit(inline="always", **JIT)
def prefetch_partner(spheres, angvel, pairs, slot, last):
    """Prefetch what the pair pass will read or write of slot ``min(slot, last)``: its
    history row, its row of ``out``, and its sphere b's position, velocity, radius, material
    and body's angular velocity (the body index itself was prefetched ``PREFETCH_AHEAD``
    slots earlier, with the slot's sphere b).

    At the paper's scale (60,000 spheres, about 35 MB touched per step) the scene does not
    stay in cache from one step to the next, and the partners ahead of the row being computed
    are gathered in an order that the hardware prefetchers cannot guess: without this, the
    pass waited on memory for them. Prefetching the first line of each row, the pass took
    0.66-0.74 of its time on a settled 60,000-sphere bed (1 thread) and 0.86-0.88 on the
    paper's tool pass (2 threads); every line of the rows, 0.82-0.91 of that again. The rows
    of ``out`` are in the order of sphere b (see ContactList), so the pass writes them in no
    order either: without their prefetch the step took 1.09-1.11 of the time it had when they
    were in slot order, with it 0.90-0.94 (the integrator then reads them in turn).
    """
    k = min(slot, last)
    j = pairs.b[k]
    prefetch_row(spheres.pos, j)
    prefetch_row(spheres.vel, j)
    prefetch_elem(spheres.radius, j)
    prefetch_elem(spheres.material, j)
    prefetch_elem(spheres.body, pairs.b[min(slot + PREFETCH_AHEAD, last)])
    prefetch_row(angvel, spheres.body[j])
    prefetch_row(pairs.hist, k)
    prefetch_row(pairs.out, pairs.out_row[k])


@njit(parallel=True, **JIT)
def sphere_pair_forces(bodies, spheres, mats, mix, pairs, settings, lost):
    """Forces of every sphere-sphere slot of ``pairs`` (velocities at t - dt/2, positions at t);
    ``lost`` (capacity, N_SLOT_ENERGY) [J] accumulates each slot's ruptures, erasures and the
    dissipation of its contacts that ended.

    The rows of the list (the slots where a sphere is a) run in parallel. Each sums the loads
    of its slots on its sphere a into ``spheres.pair_load``, in slot order, and leaves every
    active slot's force on a and torque on b in its row of ``out`` (``out_row``), where
    the integrator reads the loads on each sphere b in turn.

    Returns ``(bonds_broken, bonds_created)`` in this step.
    """
    dt = settings.dt
    pos, rad, vel, mat, owner = spheres.pos, spheres.radius, spheres.vel, spheres.material, spheres.body
    angvel, load = bodies.angvel, spheres.pair_load
    flags, hist, out, out_row, row = pairs.flags, pairs.hist, pairs.out, pairs.out_row, pairs.row
    sb = pairs.b
    broken = 0
    created = 0
    last = max(pairs.n[0] - 1, 0)
    for i in prange(rad.shape[0]):
        f_i = (0.0, 0.0, 0.0)
        t_i = (0.0, 0.0, 0.0)
        xi = load3(pos, i)
        ri = rad[i]
        for slot in range(row[i], row[i + 1]):
            # unsigned indices: Numba then skips the negative-index wrap-around of every
            # access (3-6 % of this loop)
            k = np.uint64(slot)
            prefetch_partner(spheres, angvel, pairs, slot + PREFETCH_AHEAD, last)
            j = np.uint64(sb[k])
            d = sub(load3(pos, j), xi)
            dist2 = dot(d, d)
            rj = rad[j]
            fresh = (flags[k] & ACTIVE) == 0
            if fresh and dist2 > (ri + rj) * (ri + rj):
                continue
            mi = mat[i]
            mj = mat[j]
            if fresh:
                open_contact(hist, flags, k)
                if settings.bond_new_contacts:
                    created += bond_contact(mats, mix, mi, ri, mj, rj, hist, flags, k)
            dist = math.sqrt(dist2)
            un = ri + rj - dist
            n = scale(1.0 / dist, d)
            wi = load3(angvel, np.uint64(owner[i]))
            wj = load3(angvel, np.uint64(owner[j]))
            orth, twist = frame_motion(hist, k, fresh, n, add(wi, wj), dt)
            # incident velocity with Yade's avoidGranularRatcheting correction
            alpha = (ri + rj) / (ri + rj - un)
            dv = sub(load3(vel, j), load3(vel, i))
            v_rel = sub(sub(scale(alpha, dv), cross(wj, scale(rj, n))), cross(wi, scale(ri, n)))
            shear_inc = scale(dt, sub(v_rel, scale(dot(n, v_rel), n)))
            v_contact = (0.0, 0.0, 0.0)
            m_eff = 0.0
            if has_dashpots(mix, mi, mj):
                v_contact = sub(sub(dv, cross(wj, scale(rj - 0.5 * un, n))),
                                cross(wi, scale(ri - 0.5 * un, n)))
                m_eff = reduced_mass(bodies, owner[i], owner[j])
            keep, f, m, b = contact_law(mats, mix, mi, ri, mj, rj, hist, flags, k, fresh, un, n,
                                        shear_inc, orth, twist, sub(wj, wi), v_contact, m_eff,
                                        settings, lost)
            broken += b
            o = out_row[k]
            if not keep:
                end_contact(hist, flags, out, o, lost, k)
                continue
            nf = cross(n, f)
            f_i = add(f_i, f)
            t_i = add(t_i, sub(scale(ri - 0.5 * un, nf), m))
            t_j = add(scale(rj - 0.5 * un, nf), m)
            for c in range(3):
                out[o, O_FORCE + c] = f[c]
                out[o, O_PAIR_TORQUE_B + c] = t_j[c]
        for c in range(3):
            load[i, c] = f_i[c]
            load[i, 3 + c] = t_i[c]
    return broken, created


@njit(parallel=True, **JIT)
def sphere_wall_forces(bodies, spheres, walls, mats, mix, wall_contacts, settings, lost):
    """Forces of every sphere-wall slot. The wall is Yade's body 1 with reference radius 2R;
    ``out`` holds the force and torque on the sphere; ``lost`` as in
    :func:`sphere_pair_forces`. Returns ``(bonds_broken, 0)``."""
    dt = settings.dt
    pos, rad, vel, mat, owner = spheres.pos, spheres.radius, spheres.vel, spheres.material, spheres.body
    angvel, mass = bodies.angvel, bodies.mass
    flags, hist, out = wall_contacts.flags, wall_contacts.hist, wall_contacts.out
    sa, sb = wall_contacts.a, wall_contacts.b
    broken = 0
    for k in prange(wall_contacts.n[0]):
        s = sa[k]
        w = sb[k]
        nw = load3(walls.normal, w)
        dist = dot(sub(load3(pos, s), load3(walls.point, w)), nw)
        if dist < 0.0:  # two-sided: the normal points from the plane to the sphere
            nw = scale(-1.0, nw)
            dist = -dist
        r = rad[s]
        fresh = (flags[k] & ACTIVE) == 0
        if fresh and dist > r:
            continue
        if fresh:
            open_contact(hist, flags, k)
        un = r - dist
        ws = load3(angvel, owner[s])
        orth, twist = frame_motion(hist, k, fresh, nw, ws, dt)
        arm = r - 0.5 * un
        v_rel = sub(load3(vel, s), cross(ws, scale(arm, nw)))
        shear_inc = scale(dt, sub(v_rel, scale(dot(nw, v_rel), nw)))
        keep, f_wall, m, b = contact_law(mats, mix, walls.material[w], 2.0 * r, mat[s], r, hist,
                                         flags, k, fresh, un, nw, shear_inc, orth, twist, ws,
                                         v_rel, mass[owner[s]], settings, lost)
        broken += b
        if not keep:
            end_contact(hist, flags, out, k, lost, k)
            continue
        _store_out(out, k, scale(-1.0, f_wall), add(scale(arm, cross(nw, f_wall)), m),
                   (0.0, 0.0, 0.0))
    return broken, 0


@njit(parallel=True, **JIT)
def add_row_loads(lst, load):
    """Add to ``load`` (ns, 6) each sphere's force [N] and torque [N m] from its slots of the
    wall or tool list ``lst`` (rows by sphere, output zero in idle slots), in slot order: the
    integrator then sums only the pair slots where a sphere is b."""
    sa, row, out = lst.a, lst.row, lst.out
    for first in prange(lst.n[0]):
        s = sa[first]
        if first > 0 and sa[first - 1] == s:
            continue  # the row's first slot sums the row
        for k in range(first, row[s + 1]):
            for c in range(3):
                load[s, c] += out[k, O_FORCE + c]
                load[s, 3 + c] += out[k, O_TORQUE_A + c]


PARTNER_SPHERE, PARTNER_FEATURE = 0, 1


@njit(parallel=True, **JIT)
def bond_existing_contacts(spheres, mats, mix, lst, partner_material, partner_kind):
    """Bond every active contact of ``lst`` whose materials are both cohesive (Yade's
    setCohesionNow). ``partner_material`` gives the material of ``b`` (a sphere with
    PARTNER_SPHERE, a wall or triangle with PARTNER_FEATURE, whose reference radius is 2R).
    Returns the bonds set."""
    rad = spheres.radius
    flags, hist, sa, sb = lst.flags, lst.hist, lst.a, lst.b
    count = 0
    for k in prange(lst.n[0]):
        if flags[k] & ACTIVE:
            s = sa[k]
            ma = spheres.material[s]
            mb = partner_material[sb[k]]
            rb = rad[sb[k]] if partner_kind == PARTNER_SPHERE else 2.0 * rad[s]
            count += bond_contact(mats, mix, mb, rb, ma, rad[s], hist, flags, k)
    return count


@njit(**JIT)
def count_bonds(lst):
    """Number of bonded contacts in ``lst``."""
    c = 0
    for k in range(lst.n[0]):
        if lst.flags[k] & BONDED:
            c += 1
    return c


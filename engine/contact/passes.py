"""The three force passes: sphere pairs, sphere-wall pairs and sphere-triangle pairs (the tool).

Each computes its contacts' frames (:mod:`.geometry`), hands them to the one contact kernel
(:func:`.kernel.resolve`) and writes the loads to the list's ``out`` rows; the pair pass sums
the loads of each sphere's own row (the slots where it is a) too. Every write has one owner,
so the loops are race-free, and the per-body sums (in the integrator) run in an order fixed by
the lists whatever the thread count. ``lost`` (capacity, N_SLOT_ENERGY) [J] accumulates each
slot's ruptures, erasures and the dissipation of its contacts that ended.

Bonds of adhesion (:mod:`.adhesion`) form on fresh contacts of the wall and tool passes only;
these passes count them apart from the soil's bonds.
"""
import math

import numpy as np
from numba import njit, prange

from ..jit import INLINE, JIT
from ..mesh import owns_contact, triangle_closest
from ..prefetch import prefetch_elem, prefetch_row
from ..state import ACTIVE, BONDED, O_FORCE, O_PAIR_TORQUE_B, O_TORQUE_A, O_TORQUE_B
from ..vec import add, cross, dot, load3, scale, sub
from .adhesion import adhere_contact, is_adhesion
from .cohesion import bond_contact
from .geometry import ZERO, sphere_on_feature, sphere_sphere, sphere_sphere_contact_velocity
from .kernel import end_handed_over, has_dashpots, reduced_mass, resolve

# slots between the prefetch of a pair's data and its use
PREFETCH_AHEAD = 16


@njit(**INLINE)
def prefetch_partner(spheres, angvel, pairs, slot, last):
    """Prefetch what the pair pass will read or write of slot ``min(slot, last)``: its
    history row, its row of ``out``, and its sphere b's position, velocity, radius, material
    and body's angular velocity (the body index itself was prefetched ``PREFETCH_AHEAD``
    slots earlier, with the slot's sphere b).

    At the paper's scale the scene does not stay in cache from one step to the next, and the
    partners ahead of the row being computed are gathered in an order that the hardware
    prefetchers cannot guess; the rows of ``out`` are in the order of sphere b (see
    ContactList), so the pass writes them in no order either (the integrator then reads them
    in turn). ``benchmarks/engine_throughput.py --paper --phases`` measures the pass.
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
def sphere_pair_forces(bodies, spheres, mats, models, pairs, settings, lost):
    """Forces of every sphere-sphere slot of ``pairs`` (velocities at t - dt/2, positions at t).

    The rows of the list (the slots where a sphere is a) run in parallel. Each sums the loads
    of its slots on its sphere a into ``spheres.pair_load``, in slot order, and leaves every
    active slot's force on a and torque on b in its row of ``out`` (``out_row``), where
    the integrator reads the loads on each sphere b in turn.

    Returns ``(bonds_broken, bonds_created)`` in this step.
    """
    pos, rad, vel = spheres.pos, spheres.radius, spheres.vel
    mat, owner = spheres.material, spheres.body
    angvel, load = bodies.angvel, spheres.pair_load
    flags, hist, out, out_row, row = pairs.flags, pairs.hist, pairs.out, pairs.out_row, pairs.row
    sb = pairs.b
    broken = 0
    created = 0
    last = max(pairs.n[0] - 1, 0)
    for i in prange(rad.shape[0]):
        f_i = ZERO
        t_i = ZERO
        xi = load3(pos, i)
        ri = rad[i]
        for slot in range(row[i], row[i + 1]):
            # unsigned indices: Numba then skips the negative-index wrap-around of every access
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
            wi = load3(angvel, np.uint64(owner[i]))
            wj = load3(angvel, np.uint64(owner[j]))
            vi = load3(vel, i)
            vj = load3(vel, j)
            un, n, v_rel, w_sum, dw = sphere_sphere(d, dist2, ri, rj, vi, vj, wi, wj)
            v_contact = ZERO
            m_eff = 0.0
            if has_dashpots(models, mi, mj):
                v_contact = sphere_sphere_contact_velocity(un, n, ri, rj, vi, vj, wi, wj)
                m_eff = reduced_mass(bodies, owner[i], owner[j])
            o = out_row[k]
            keep, f, m, b, new_bond = resolve(mats, models, mi, ri, mj, rj, hist, flags, out, o,
                                              lost, k, fresh, settings.bond_new_contacts, False,
                                              un, n, v_rel, w_sum, dw, v_contact, m_eff,
                                              settings)
            broken += b
            created += new_bond
            if not keep:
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


@njit(**JIT)
def broken_kinds(models, ma, mb, broken):
    """``(bonds, adhesions)``: ``broken`` bonds that ended on a contact of materials ``ma``,
    ``mb``, counted as the soil's bonds or as adhesion (:mod:`.adhesion`)."""
    if broken and is_adhesion(models, ma, mb):
        return 0, broken
    return broken, 0


@njit(**JIT)
def store_feature_load(out, k, f, arm, n, m, torque_b):
    """Output row ``k`` of a sphere touching a wall or triangle (body a) that receives ``f``
    [N]: the force on the sphere ``-f``, its torque ``arm (n x f) + m`` [N m] and the
    feature's ``torque_b``."""
    ts = add(scale(arm, cross(n, f)), m)
    for c in range(3):
        out[k, O_FORCE + c] = -f[c]
        out[k, O_TORQUE_A + c] = ts[c]
        out[k, O_TORQUE_B + c] = torque_b[c]


@njit(parallel=True, **JIT)
def sphere_wall_forces(bodies, spheres, walls, mats, models, wall_contacts, settings, lost):
    """Forces of every sphere-wall slot. The wall is Yade's body 1 with reference radius 2R;
    ``out`` holds the force and torque on the sphere. Returns ``(bonds_broken,
    adhesions_broken, adhesions_formed)`` in this step."""
    pos, rad, vel = spheres.pos, spheres.radius, spheres.vel
    mat, owner = spheres.material, spheres.body
    angvel, mass = bodies.angvel, bodies.mass
    flags, hist, out = wall_contacts.flags, wall_contacts.hist, wall_contacts.out
    sa, sb = wall_contacts.a, wall_contacts.b
    broken = 0
    adhesions_broken = 0
    adhesions_formed = 0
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
        ws = load3(angvel, owner[s])
        un, arm, v_rel = sphere_on_feature(nw, dist, r, load3(vel, s), ws, ZERO)
        mw = walls.material[w]
        keep, f, m, b, formed = resolve(mats, models, mw, 2.0 * r, mat[s], r, hist, flags, out,
                                        k, lost, k, fresh, False, True, un, nw, v_rel, ws, ws,
                                        v_rel, mass[owner[s]], settings)
        adhesions_formed += formed
        bonds, adhesions = broken_kinds(models, mw, mat[s], b)
        broken += bonds
        adhesions_broken += adhesions
        if keep:
            store_feature_load(out, k, f, arm, nw, m, ZERO)
    return broken, adhesions_broken, adhesions_formed


@njit(parallel=True, **JIT)
def sphere_tool_forces(bodies, spheres, mats, models, mesh, tool_contacts, settings, lost):
    """Forces of every sphere-triangle slot; ``out`` holds the force and torque on the sphere
    and the torque on the tool about its origin. A contact that another triangle of the mesh
    owns (:func:`~..mesh.owns_contact`) is handed over: it ends here, and starts there without
    history (:func:`.kernel.end_handed_over`). Returns ``(bonds_broken, adhesions_broken,
    adhesions_formed)`` in this step."""
    pos, rad, vel = spheres.pos, spheres.radius, spheres.vel
    mat, owner = spheres.material, spheres.body
    angvel = bodies.angvel
    flags, hist, out = tool_contacts.flags, tool_contacts.hist, tool_contacts.out
    sa, sb = tool_contacts.a, tool_contacts.b
    origin = (mesh.origin[0], mesh.origin[1], mesh.origin[2])
    v_tool = (mesh.velocity[0], mesh.velocity[1], mesh.velocity[2])
    m_tool = mesh.material[0]
    broken = 0
    adhesions_broken = 0
    adhesions_formed = 0
    for k in prange(tool_contacts.n[0]):
        s = sa[k]
        t = sb[k]
        xs = load3(pos, s)
        p = sub(xs, origin)
        closest, region = triangle_closest(mesh, t, p)
        d = sub(p, closest)
        dist = math.sqrt(dot(d, d))
        r = rad[s]
        fresh = (flags[k] & ACTIVE) == 0
        if fresh and dist > r:  # most candidates: no contact, and no owner to look for
            flags[k] = 0
            continue
        if dist == 0.0 or (settings.per_triangle == 0 and not owns_contact(mesh, t, region, p)):
            if fresh:
                flags[k] = 0
            else:
                ended = end_handed_over(mats, models, m_tool, 2.0 * r, mat[s], r, hist, flags,
                                        out, lost, k, r - dist, settings.always_moment)
                bonds, adhesions = broken_kinds(models, m_tool, mat[s], ended)
                broken += bonds
                adhesions_broken += adhesions
            continue
        n = scale(1.0 / dist, d)  # from the tool to the sphere
        ws = load3(angvel, owner[s])
        un, arm, v_rel = sphere_on_feature(n, dist, r, load3(vel, s), ws, v_tool)
        keep, f, m, b, formed = resolve(mats, models, m_tool, 2.0 * r, mat[s], r, hist, flags, out,
                                        k, lost, k, fresh, False, True, un, n, v_rel, ws, ws,
                                        v_rel, bodies.mass[owner[s]], settings)
        adhesions_formed += formed
        bonds, adhesions = broken_kinds(models, m_tool, mat[s], b)
        broken += bonds
        adhesions_broken += adhesions
        if keep:
            arm_b = sub(sub(xs, scale(arm, n)), origin)  # contact point about the origin
            store_feature_load(out, k, f, arm, n, m, sub(cross(arm_b, f), m))
    return broken, adhesions_broken, adhesions_formed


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


@njit(**JIT)
def sum_tool_load(mesh, tool_contacts, dt):
    """Force and torque (about the origin) on the tool, summed in slot order; returns the work
    [J] the tool does on the soil in this step, ``-dt F . v``."""
    for c in range(3):
        mesh.force[c] = 0.0
        mesh.torque[c] = 0.0
    for k in range(tool_contacts.n[0]):
        if tool_contacts.flags[k] & ACTIVE:
            for c in range(3):
                mesh.force[c] -= tool_contacts.out[k, O_FORCE + c]
                mesh.torque[c] += tool_contacts.out[k, O_TORQUE_B + c]
    return -dt * (mesh.force[0] * mesh.velocity[0] + mesh.force[1] * mesh.velocity[1]
                  + mesh.force[2] * mesh.velocity[2])


PARTNER_SPHERE, PARTNER_FEATURE = 0, 1


@njit(parallel=True, **JIT)
def bond_existing_contacts(spheres, models, lst, partner_material, partner_kind):
    """Bond every active contact of ``lst`` whose materials are bondable (Yade's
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
            count += bond_contact(models, mb, rb, ma, rad[s], hist, flags, k)
    return count


@njit(parallel=True, **JIT)
def adhere_existing_contacts(spheres, models, lst, partner_material):
    """Bond every active, unbonded contact of the wall or tool list ``lst`` whose materials
    adhere (:mod:`.adhesion`; ``partner_material`` gives the material of each wall or
    triangle ``b``). Returns the bonds set."""
    rad = spheres.radius
    flags, hist, sa, sb = lst.flags, lst.hist, lst.a, lst.b
    count = 0
    for k in prange(lst.n[0]):
        if (flags[k] & ACTIVE) and not (flags[k] & BONDED):
            s = sa[k]
            count += adhere_contact(models, partner_material[sb[k]], spheres.material[s],
                                    rad[s], hist, flags, k)
    return count


@njit(**JIT)
def count_bonds(lst):
    """Number of bonded contacts in ``lst``."""
    c = 0
    for k in range(lst.n[0]):
        if lst.flags[k] & BONDED:
            c += 1
    return c

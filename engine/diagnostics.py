"""Scalar diagnostics with Yade's definitions (unbalanced force, P-wave time step), the
energy terms of the state (kinetic, gravitational, elastic) and the contacts' overlaps."""
import math

import numpy as np
from numba import njit, prange

from .contact.kernel import contact_elastic_energy, spring_normal_force
from .contact.normal import contact_stiffness
from .materials import DENSITY, YOUNG
from .state import ACTIVE, DYNAMIC, O_FORCE
from .vec import JIT, dot, load3, load4, rotation_matrix_apply


@njit(**JIT)
def _out_force(lst, k, sign):
    """``sign`` times the force on sphere a [N] of slot ``k`` of ``lst`` in the last step."""
    o = lst.out_row[k]
    return (sign * lst.out[o, O_FORCE], sign * lst.out[o, O_FORCE + 1],
            sign * lst.out[o, O_FORCE + 2])


@njit(**JIT)
def _mean_contact_force(lst):
    total = 0.0
    n = 0
    for k in range(lst.n[0]):
        if lst.flags[k] & ACTIVE:
            fx, fy, fz = _out_force(lst, k, 1.0)
            total += math.sqrt(fx * fx + fy * fy + fz * fz)
            n += 1
    return total, n


@njit(**JIT)
def unbalanced_force(bodies, pairs, wall_contacts, gx, gy, gz):
    """Yade's ``unbalancedForce()``: mean over dynamic bodies of ``|F + m g|`` divided by the
    mean magnitude of the contact forces (sphere pairs and walls). NaN without contacts."""
    num = 0.0
    nb = 0
    for b in range(bodies.mass.shape[0]):
        if bodies.flags[b] & DYNAMIC:
            m = bodies.mass[b]
            fx = bodies.force[b, 0] + m * gx
            fy = bodies.force[b, 1] + m * gy
            fz = bodies.force[b, 2] + m * gz
            num += math.sqrt(fx * fx + fy * fy + fz * fz)
            nb += 1
    t1, n1 = _mean_contact_force(pairs)
    t2, n2 = _mean_contact_force(wall_contacts)
    if nb == 0 or n1 + n2 == 0:
        return np.nan
    return (num / nb) / ((t1 + t2) / (n1 + n2))


def pwave_timestep(radius, material, mats):
    """Yade's ``PWaveTimeStep()``: ``min_i r_i sqrt(rho_i / E_i)`` over spheres [s]."""
    rho = mats[material, DENSITY]
    young = mats[material, YOUNG]
    return float(np.min(radius * np.sqrt(rho / young)))


@njit(**JIT)
def _body_kinetic_energy(bodies, b):
    """``m v^2 / 2 + sum_i I_i w_i^2 / 2`` of body ``b`` [J], ``w`` in its principal frame."""
    q = load4(bodies.quat, b)
    w = rotation_matrix_apply((q[0], -q[1], -q[2], -q[3]), load3(bodies.angvel, b))
    v = load3(bodies.vel, b)
    i = bodies.inertia
    return 0.5 * (bodies.mass[b] * dot(v, v) + i[b, 0] * w[0] * w[0] + i[b, 1] * w[1] * w[1]
                  + i[b, 2] * w[2] * w[2])


@njit(**JIT)
def kinetic_energy(bodies):
    """Translational plus rotational kinetic energy of the dynamic bodies [J]."""
    e = 0.0
    for b in range(bodies.mass.shape[0]):
        if bodies.flags[b] & DYNAMIC:
            e += _body_kinetic_energy(bodies, b)
    return e


@njit(**JIT)
def body_energies(bodies, mesh, gx, gy, gz, dt):
    """Energy terms of the bodies after a step, at the time of the velocities (t - dt/2, with
    positions at t and contact forces from t - dt): ``(kinetic [J], gravity [J], power [W])``.

    ``gravity = -sum m g . (x - v dt/2)`` over dynamic bodies (zero at the origin); ``power``
    [W] is the rate at which the contact springs do work on the bodies and the tool,
    ``sum F . v + T . w + F_tool . v_tool``, so that the springs' energy at t - dt/2 is their
    energy at t - dt minus ``power dt/2``.
    """
    kinetic = 0.0
    gravity = 0.0
    power = 0.0
    for b in range(bodies.mass.shape[0]):
        v = load3(bodies.vel, b)
        power += dot(load3(bodies.force, b), v) + dot(load3(bodies.torque, b),
                                                      load3(bodies.angvel, b))
        if bodies.flags[b] & DYNAMIC:
            kinetic += _body_kinetic_energy(bodies, b)
            x = load3(bodies.pos, b)  # at t; (x - v dt/2) at t - dt/2
            gravity -= bodies.mass[b] * (gx * (x[0] - 0.5 * dt * v[0])
                                         + gy * (x[1] - 0.5 * dt * v[1])
                                         + gz * (x[2] - 0.5 * dt * v[2]))
    for c in range(3):
        power += mesh.force[c] * mesh.velocity[c]
    return kinetic, gravity, power


@njit(parallel=True, **JIT)
def _slot_elastic_energies(spheres, walls, mesh, mats, models, lst, on_sphere, on_wall,
                           always_moment, out):
    """Spring energy [J] of every active slot ``k`` of ``lst`` into ``out[k]`` (idle slots are
    not written). ``on_sphere``: ``b`` is a sphere; otherwise ``b`` is a wall (``on_wall``) or
    a tool triangle, the law's body a, whose ``out`` holds the force on the sphere."""
    mat, rad = spheres.material, spheres.radius
    for k in prange(lst.n[0]):
        if lst.flags[k] & ACTIVE:
            s = lst.a[k]
            if on_sphere:
                j = lst.b[k]
                out[k] = contact_elastic_energy(mats, models, mat[s], rad[s], mat[j], rad[j],
                                                lst.hist, lst.flags, k, _out_force(lst, k, 1.0),
                                                always_moment)
            else:
                m_feature = walls.material[lst.b[k]] if on_wall else mesh.material[0]
                out[k] = contact_elastic_energy(mats, models, m_feature, 2.0 * rad[s], mat[s],
                                                rad[s], lst.hist, lst.flags, k,
                                                _out_force(lst, k, -1.0), always_moment)


@njit(**JIT)
def elastic_energy(spheres, walls, mesh, mats, models, pairs, wall_contacts, tool_contacts,
                   always_moment):
    """Energy stored in the springs of all active contacts after the last force pass [J]:
    computed per slot in parallel, summed in slot order (pairs, walls, tool), so the thread
    count does not matter."""
    per_slot = np.empty(max(pairs.n[0], wall_contacts.n[0], tool_contacts.n[0], 1))
    e = 0.0
    for lst, on_sphere, on_wall in ((pairs, True, False), (wall_contacts, False, True),
                                    (tool_contacts, False, False)):
        _slot_elastic_energies(spheres, walls, mesh, mats, models, lst, on_sphere, on_wall,
                               always_moment, per_slot)
        for k in range(lst.n[0]):
            if lst.flags[k] & ACTIVE:
                e += per_slot[k]
    return e


@njit(parallel=True, **JIT)
def _slot_relative_overlaps(spheres, walls, mesh, mats, lst, on_sphere, on_wall, out):
    """Relative overlap of every slot ``k`` of ``lst`` into ``out[k]`` (NaN for idle slots);
    the lists' conventions as in :func:`_slot_elastic_energies`."""
    mat, rad = spheres.material, spheres.radius
    for k in prange(lst.n[0]):
        out[k] = np.nan
        if lst.flags[k] & ACTIVE:
            s = lst.a[k]
            if on_sphere:
                j = lst.b[k]
                kn, _ = contact_stiffness(mats, mat[s], rad[s], mat[j], rad[j])
                fn = spring_normal_force(lst.hist, k, _out_force(lst, k, 1.0))
                out[k] = fn / (kn * min(rad[s], rad[j]))
            else:
                m_feature = walls.material[lst.b[k]] if on_wall else mesh.material[0]
                kn, _ = contact_stiffness(mats, m_feature, 2.0 * rad[s], mat[s], rad[s])
                fn = spring_normal_force(lst.hist, k, _out_force(lst, k, -1.0))
                out[k] = fn / (kn * rad[s])


def relative_overlaps(spheres, walls, mesh, mats, lst, on_sphere, on_wall):
    """Overlaps of the active contacts of ``lst`` in the last force pass over the smaller
    radius (the sphere's against a wall or the tool), ``(n_active,)`` in slot order: the normal
    spring's compression ``Fn / kn`` (the overlap ``un`` but for the plastic offset of a
    yielded non-fragile bond; negative: a bond in tension)."""
    out = np.empty(lst.n[0])
    _slot_relative_overlaps(spheres, walls, mesh, mats, lst, on_sphere, on_wall, out)
    return out[~np.isnan(out)]

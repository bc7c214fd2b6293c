"""Scalar diagnostics with Yade's definitions (unbalanced force, P-wave time step, energy)."""
import math

import numpy as np
from numba import njit

from .massprops import matrix_from_quaternion
from .materials import DENSITY, YOUNG
from .state import ACTIVE, DYNAMIC, O_FORCE
from .vec import JIT


@njit(**JIT)
def _mean_contact_force(lst):
    total = 0.0
    n = 0
    for k in range(lst.n[0]):
        if lst.flags[k] & ACTIVE:
            fx, fy, fz = lst.out[k, O_FORCE], lst.out[k, O_FORCE + 1], lst.out[k, O_FORCE + 2]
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


def kinetic_energy(bodies):
    """Translational plus rotational kinetic energy of the dynamic bodies [J]."""
    dyn = (bodies.flags & DYNAMIC) != 0
    trans = 0.5 * np.sum(bodies.mass[dyn] * np.sum(bodies.vel[dyn] ** 2, axis=1))
    rot = 0.0
    for b in np.nonzero(dyn)[0]:
        w_body = matrix_from_quaternion(bodies.quat[b]).T @ bodies.angvel[b]
        rot += 0.5 * float(np.sum(bodies.inertia[b] * w_body**2))
    return float(trans + rot)


"""Mass, centre of mass and principal inertia of a rigid clump of spheres.

Two rules:
    * ``"union"`` (default): the body is the union of its member spheres, overlaps counted
      once. Without overlaps this is exact; with overlaps the union is integrated by columns:
      a square grid in (x, y) with the exact union of the members' z-intervals in each column,
      so only the in-plane boundary is discretised (error well below 1e-4 at the default
      resolution; tests check 0.5 %).
    * ``"yade"``: Yade's default ``Clump::updateProperties`` without discretisation: the sum of
      the members' masses and inertias, overlaps counted twice (for parity tests only).
"""
import math

import numpy as np
from numba import njit

from .vec import JIT

MASS_RULES = ("union", "yade")


@njit(**JIT)
def _union_moments(radii, centers, dx):
    """Volume moments of a union of spheres: ``(V, S (3,), Q (3, 3))`` with ``S = int x dV``
    and ``Q = int x x^T dV`` (coordinates as given) [m3, m4, m5]."""
    m = radii.shape[0]
    lo_x = np.min(centers[:, 0] - radii)
    hi_x = np.max(centers[:, 0] + radii)
    lo_y = np.min(centers[:, 1] - radii)
    hi_y = np.max(centers[:, 1] + radii)
    nx = int(math.ceil((hi_x - lo_x) / dx))
    ny = int(math.ceil((hi_y - lo_y) / dx))
    z0 = np.empty(m)
    z1 = np.empty(m)
    vol = 0.0
    s = np.zeros(3)
    q = np.zeros((3, 3))
    da = dx * dx
    for ix in range(nx):
        x = lo_x + (ix + 0.5) * dx
        for iy in range(ny):
            y = lo_y + (iy + 0.5) * dx
            k = 0
            for i in range(m):
                rho2 = (x - centers[i, 0]) ** 2 + (y - centers[i, 1]) ** 2
                if rho2 < radii[i] * radii[i]:
                    h = math.sqrt(radii[i] * radii[i] - rho2)
                    # insertion by interval start
                    j = k
                    while j > 0 and z0[j - 1] > centers[i, 2] - h:
                        z0[j] = z0[j - 1]
                        z1[j] = z1[j - 1]
                        j -= 1
                    z0[j] = centers[i, 2] - h
                    z1[j] = centers[i, 2] + h
                    k += 1
            if k == 0:
                continue
            a = z0[0]
            b = z1[0]
            for j in range(1, k + 1):
                if j < k and z0[j] <= b:
                    b = max(b, z1[j])
                    continue
                length = b - a
                zm1 = 0.5 * (b * b - a * a)
                zm2 = (b * b * b - a * a * a) / 3.0
                vol += length * da
                s[0] += x * length * da
                s[1] += y * length * da
                s[2] += zm1 * da
                q[0, 0] += (x * x + dx * dx / 12.0) * length * da
                q[1, 1] += (y * y + dx * dx / 12.0) * length * da
                q[2, 2] += zm2 * da
                q[0, 1] += x * y * length * da
                q[0, 2] += x * zm1 * da
                q[1, 2] += y * zm1 * da
                if j < k:
                    a = z0[j]
                    b = z1[j]
    q[1, 0] = q[0, 1]
    q[2, 0] = q[0, 2]
    q[2, 1] = q[1, 2]
    return vol, s, q


def _overlapping(radii, centers):
    for i in range(len(radii)):
        for j in range(i + 1, len(radii)):
            if np.linalg.norm(centers[i] - centers[j]) < radii[i] + radii[j]:
                return True
    return False


def _sum_of_spheres(radii, centers):
    """Moments of the spheres counted separately (exact when they do not overlap)."""
    vols = 4.0 / 3.0 * math.pi * radii**3
    vol = float(vols.sum())
    s = (vols[:, None] * centers).sum(axis=0)
    q = np.zeros((3, 3))
    for v, r, c in zip(vols, radii, centers):
        q += v * (np.outer(c, c) + 0.2 * r * r * np.eye(3))
    return vol, s, q


def clump_mass_properties(radii, centers, density, rule="union", resolution=400):
    """Mass [kg], centre of mass (3,) [m] and inertia tensor about it (3, 3) [kg m2].

    Args:
        radii: (m,) member radii [m].
        centers: (m, 3) member centres [m].
        density: [kg/m3].
        rule: ``"union"`` or ``"yade"`` (see the module docstring).
        resolution: grid cells per smallest member diameter for overlapping unions.
    """
    radii = np.asarray(radii, dtype=np.float64)
    centers = np.asarray(centers, dtype=np.float64).reshape(-1, 3)
    if rule not in MASS_RULES:
        raise ValueError(f"mass rule must be one of {MASS_RULES}, got {rule!r}")
    if rule == "union" and _overlapping(radii, centers):
        vol, s, q = _union_moments(radii, centers, 2.0 * radii.min() / resolution)
    else:
        vol, s, q = _sum_of_spheres(radii, centers)
    mass = density * vol
    com = s / vol
    second = density * q - mass * np.outer(com, com)  # int (x-c)(x-c)^T dm
    inertia = np.trace(second) * np.eye(3) - second
    return mass, com, inertia


def principal_frame(inertia):
    """Principal moments (3,) and the body-to-world rotation as a quaternion (w, x, y, z)."""
    moments, axes = np.linalg.eigh(inertia)
    if np.linalg.det(axes) < 0:
        axes[:, 2] = -axes[:, 2]
    return moments, quaternion_from_matrix(axes)


def quaternion_from_matrix(rot):
    """Unit quaternion (w, x, y, z) of a proper rotation matrix (3, 3)."""
    m = np.asarray(rot, dtype=np.float64)
    tr = np.trace(m)
    if tr > 0:
        s = 2.0 * math.sqrt(1.0 + tr)
        q = (0.25 * s, (m[2, 1] - m[1, 2]) / s, (m[0, 2] - m[2, 0]) / s, (m[1, 0] - m[0, 1]) / s)
    elif m[0, 0] > m[1, 1] and m[0, 0] > m[2, 2]:
        s = 2.0 * math.sqrt(1.0 + m[0, 0] - m[1, 1] - m[2, 2])
        q = ((m[2, 1] - m[1, 2]) / s, 0.25 * s, (m[0, 1] + m[1, 0]) / s, (m[0, 2] + m[2, 0]) / s)
    elif m[1, 1] > m[2, 2]:
        s = 2.0 * math.sqrt(1.0 + m[1, 1] - m[0, 0] - m[2, 2])
        q = ((m[0, 2] - m[2, 0]) / s, (m[0, 1] + m[1, 0]) / s, 0.25 * s, (m[1, 2] + m[2, 1]) / s)
    else:
        s = 2.0 * math.sqrt(1.0 + m[2, 2] - m[0, 0] - m[1, 1])
        q = ((m[1, 0] - m[0, 1]) / s, (m[0, 2] + m[2, 0]) / s, (m[1, 2] + m[2, 1]) / s, 0.25 * s)
    q = np.array(q)
    return q / np.linalg.norm(q)


def matrix_from_quaternion(q):
    """Rotation matrix (3, 3) of a unit quaternion (w, x, y, z)."""
    w, x, y, z = q
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
    ])

"""Small 3-vector and quaternion helpers for compiled kernels.

Vectors are ``UniTuple(float64, 3)`` and quaternions ``UniTuple(float64, 4)`` in the order
``(w, x, y, z)``. Tuples live on the stack, so kernels that use them allocate nothing.
The quaternion conventions are Eigen's (and hence Yade's): ``rotate(q, v)`` is ``q * v``.
"""
import math

from numba import njit

from .jit import JIT


@njit(**JIT)
def load3(a, i):
    """Row ``i`` of an ``(n, 3)`` array as a tuple."""
    return (a[i, 0], a[i, 1], a[i, 2])


@njit(**JIT)
def store3(a, i, v):
    """Write tuple ``v`` into row ``i`` of an ``(n, 3)`` array."""
    a[i, 0] = v[0]
    a[i, 1] = v[1]
    a[i, 2] = v[2]


@njit(**JIT)
def add(a, b):
    return (a[0] + b[0], a[1] + b[1], a[2] + b[2])


@njit(**JIT)
def sub(a, b):
    return (a[0] - b[0], a[1] - b[1], a[2] - b[2])


@njit(**JIT)
def scale(s, a):
    return (s * a[0], s * a[1], s * a[2])


@njit(**JIT)
def dot(a, b):
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


@njit(**JIT)
def cross(a, b):
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


@njit(**JIT)
def norm(a):
    return math.sqrt(a[0] * a[0] + a[1] * a[1] + a[2] * a[2])


@njit(**JIT)
def load4(a, i):
    return (a[i, 0], a[i, 1], a[i, 2], a[i, 3])


@njit(**JIT)
def store4(a, i, q):
    a[i, 0] = q[0]
    a[i, 1] = q[1]
    a[i, 2] = q[2]
    a[i, 3] = q[3]


@njit(**JIT)
def qmul(p, q):
    """Hamilton product ``p * q``."""
    return (
        p[0] * q[0] - p[1] * q[1] - p[2] * q[2] - p[3] * q[3],
        p[0] * q[1] + p[1] * q[0] + p[2] * q[3] - p[3] * q[2],
        p[0] * q[2] - p[1] * q[3] + p[2] * q[0] + p[3] * q[1],
        p[0] * q[3] + p[1] * q[2] - p[2] * q[1] + p[3] * q[0],
    )


@njit(**JIT)
def qnormalize(q):
    s = 1.0 / math.sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3])
    return (q[0] * s, q[1] * s, q[2] * s, q[3] * s)


@njit(**JIT)
def rotate(q, v):
    """Rotate ``v`` by the unit quaternion ``q`` (Eigen's ``q * v`` formula)."""
    u = (q[1], q[2], q[3])
    uv = cross(u, v)
    uv = (2.0 * uv[0], 2.0 * uv[1], 2.0 * uv[2])
    w = cross(u, uv)
    return (v[0] + q[0] * uv[0] + w[0], v[1] + q[0] * uv[1] + w[1], v[2] + q[0] * uv[2] + w[2])


@njit(**JIT)
def rotation_matrix_apply(q, v):
    """Rotate ``v`` with the rotation matrix of ``q``.

    For a unit ``q`` this equals :func:`rotate`; for a slightly non-unit ``q`` it reproduces
    Eigen's ``q.toRotationMatrix() * v``, which Yade uses in the aspherical integrator.
    """
    w, x, y, z = q
    tx, ty, tz = 2.0 * x, 2.0 * y, 2.0 * z
    twx, twy, twz = tx * w, ty * w, tz * w
    txx, txy, txz = tx * x, ty * x, tz * x
    tyy, tyz, tzz = ty * y, tz * y, tz * z
    return (
        (1.0 - (tyy + tzz)) * v[0] + (txy - twz) * v[1] + (txz + twy) * v[2],
        (txy + twz) * v[0] + (1.0 - (txx + tzz)) * v[1] + (tyz - twx) * v[2],
        (txz - twy) * v[0] + (tyz + twx) * v[1] + (1.0 - (txx + tyy)) * v[2],
    )


@njit(**JIT)
def quat_from_rotation_vector(angle, axis):
    """Quaternion of a rotation by ``angle`` [rad] about the unit ``axis``."""
    h = 0.5 * angle
    s = math.sin(h)
    return (math.cos(h), axis[0] * s, axis[1] * s, axis[2] * s)

"""Contact geometry: the frame of one contact, whatever touches what.

Yade's Ig2_Sphere_Sphere_ScGeom(6D), Ig2_Wall/Facet_Sphere_ScGeom(6D): a contact has an overlap
``un`` [m], a unit normal ``n`` pointing from body a to body b, and the velocities the slots
need: ``v_rel`` (3,) [m/s], b's velocity against a's that shears the contact (for two spheres
with Yade's avoidGranularRatcheting correction), ``w_sum`` (3,) [rad/s] the sum of the two
angular velocities (the frame's spin), ``dw`` (3,) [rad/s] b's angular velocity against a's
(bending and twisting) and ``v_contact`` (3,) [m/s] b's velocity against a's at the contact
point (the dashpots). A wall or the tool is body a, a sphere against it is body b.

The shear history is carried in the frame with ScGeom's first-order rotation
(:func:`frame_motion`, :func:`rotate_shear`).
"""
import math

from numba import njit

from ..jit import JIT
from ..state import H_NORMAL
from ..vec import cross, dot, scale, sub

ZERO = (0.0, 0.0, 0.0)


@njit(**JIT)
def rotate_shear(fs, orth, twist):
    """ScGeom::rotate: ``F -= F x orth; F -= F x twist`` (first order, no re-projection)."""
    fs = sub(fs, cross(fs, orth))
    return sub(fs, cross(fs, twist))


@njit(**JIT)
def frame_motion(hist, k, fresh, n, w_sum, dt):
    """Rotation of the contact frame since the last step.

    Returns ``(orth, twist)``: ``n_old x n`` and ``dt/2 (n_old . w_sum) n_old`` (both zero for a
    fresh contact), ``w_sum`` being the sum of the two bodies' angular velocities [rad/s].
    """
    if fresh:
        return ZERO, ZERO
    n_old = (hist[k, H_NORMAL], hist[k, H_NORMAL + 1], hist[k, H_NORMAL + 2])
    s = 0.5 * dt * dot(n_old, w_sum)
    return cross(n_old, n), (s * n_old[0], s * n_old[1], s * n_old[2])


@njit(**JIT)
def shear_increment(n, v_rel, dt):
    """Tangential displacement [m] of b against a in a step: ``dt (v_rel - (n . v_rel) n)``."""
    return scale(dt, sub(v_rel, scale(dot(n, v_rel), n)))


@njit(**JIT)
def sphere_sphere(d, dist2, ri, rj, vi, vj, wi, wj):
    """Frame of spheres i (a) and j (b) [m] with ``d = xj - xi`` and ``dist2 = |d|^2``.

    Returns ``(un, n, v_rel, w_sum, dw)``; :func:`sphere_sphere_contact_velocity` gives
    ``v_contact`` where the dashpots need it."""
    dist = math.sqrt(dist2)
    un = ri + rj - dist
    n = scale(1.0 / dist, d)
    alpha = (ri + rj) / (ri + rj - un)
    dv = sub(vj, vi)
    v_rel = sub(sub(scale(alpha, dv), cross(wj, scale(rj, n))), cross(wi, scale(ri, n)))
    return un, n, v_rel, (wi[0] + wj[0], wi[1] + wj[1], wi[2] + wj[2]), sub(wj, wi)


@njit(**JIT)
def sphere_sphere_contact_velocity(un, n, ri, rj, vi, vj, wi, wj):
    """``v_contact`` (3,) [m/s] of spheres i (a) and j (b): j's velocity against i's at the
    contact point, without the ratcheting correction."""
    return sub(sub(sub(vj, vi), cross(wj, scale(rj - 0.5 * un, n))),
               cross(wi, scale(ri - 0.5 * un, n)))


@njit(**JIT)
def sphere_on_feature(n, dist, r, v, w, v_feature):
    """Frame of a sphere (b) of radius ``r`` at distance ``dist`` [m] along ``n`` from a wall
    or triangle (a) moving at ``v_feature`` (3,) without spin; ``v``, ``w`` the sphere's
    velocity and angular velocity. Returns ``(un, arm, v_rel)``: the overlap, the lever arm
    ``r - un/2`` [m] of the contact point and the sphere's velocity there against the feature
    (also its ``v_contact``); ``w_sum`` and ``dw`` are the sphere's ``w``."""
    un = r - dist
    arm = r - 0.5 * un
    v_rel = sub(sub(v, cross(w, scale(arm, n))), v_feature)
    return un, arm, v_rel

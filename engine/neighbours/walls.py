"""Sphere-wall list: the walls within ``r + skin`` of every sphere."""
from numba import njit, prange

from ..jit import JIT


@njit(**JIT)
def _wall_distance(spheres, walls, s, w):
    """Signed distance [m] of sphere ``s``'s centre from the plane of wall ``w``."""
    return (
        (spheres.pos[s, 0] - walls.point[w, 0]) * walls.normal[w, 0]
        + (spheres.pos[s, 1] - walls.point[w, 1]) * walls.normal[w, 1]
        + (spheres.pos[s, 2] - walls.point[w, 2]) * walls.normal[w, 2]
    )


@njit(parallel=True, **JIT)
def wall_pass(spheres, walls, body_skin, row, wb, fill):
    """Count or write the walls within ``r + skin`` of every sphere (its body's skin)."""
    n = spheres.radius.shape[0]
    nw = walls.normal.shape[0]
    rad, body = spheres.radius, spheres.body
    for s in prange(n):
        k = row[s] if fill else 0
        for w in range(nw):
            if abs(_wall_distance(spheres, walls, s, w)) < rad[s] + body_skin[body[s]]:
                if fill:
                    wb[k] = w
                k += 1
        if not fill:
            row[s + 1] = k

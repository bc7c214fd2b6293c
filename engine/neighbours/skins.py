"""Verlet skins: every body's own skin and the search radius (reach) of every sphere.

A body's skin is sized at each rebuild for its speed and acceleration, so that the few fast
bodies the tool pushes get room to move while the slow bulk keeps short lists; a sphere's reach
is its radius plus half its body's skin.
"""
import numpy as np
from numba import njit, prange

from ..jit import JIT
from ..state import DYNAMIC


# a search in cells sized for the bulk pays off while few spheres reach farther than the bulk:
# each of them searches a full stencil of its own, 27 to 64 cells against the bulk's 14 with
# the default skins, where cells sized for the widest reach would make every sphere test about
# twice as many candidates. Above this share of all spheres (a conservative bound, not tuned;
# a tool pass has far fewer) the cells are sized for the widest reach instead
WIDE_SHARE = 0.05


@njit(parallel=True, **JIT)
def assign_skins(bodies, spheres, skin, max_skin, horizon, gravity):
    """Give every body the skin [m] ``2 (v H + a H^2 / 2)`` clamped to ``[skin, max_skin]``:
    room to travel for ``H = horizon`` [s] at the speed ``v`` [m/s] of its fastest member
    sphere and its acceleration ``a = |F/m + g|`` [m/s2] in the last step (``gravity`` (3,);
    ``a = 0`` for a body that is not DYNAMIC), so that neither a fast body nor one the tool
    has just started to push forces the next rebuild early. Then choose the search's cells.

    Returns ``(cell_size, wide, widest)`` [m]: spheres whose reach exceeds ``wide`` search a
    full stencil of their own (:func:`.pairs.pair_search`), the others a half stencil of cells of
    ``cell_size = 2 wide``; ``widest`` is the largest reach. ``wide`` is the bulk's reach
    ``r_max + skin/2``, or the widest reach when more than WIDE_SHARE of the spheres reach
    farther than that."""
    vel, first, count, body_skin = spheres.vel, bodies.first, bodies.count, bodies.skin
    force, mass, flags = bodies.force, bodies.mass, bodies.flags
    for b in prange(first.shape[0]):
        v2 = 0.0
        for s in range(first[b], first[b] + count[b]):
            v2 = max(v2, vel[s, 0] * vel[s, 0] + vel[s, 1] * vel[s, 1] + vel[s, 2] * vel[s, 2])
        a2 = 0.0
        if flags[b] & DYNAMIC:
            for c in range(3):
                a2 += (force[b, c] / mass[b] + gravity[c]) ** 2
        travel = horizon * (np.sqrt(v2) + 0.5 * horizon * np.sqrt(a2))
        body_skin[b] = min(max_skin, max(skin, 2.0 * travel))
    n = spheres.radius.shape[0]
    bulk = 0.0
    for s in range(n):
        bulk = max(bulk, spheres.radius[s])
    bulk += 0.5 * skin
    widest = bulk
    n_wide = 0
    for s in range(n):
        r = reach(spheres.radius, spheres.body, body_skin, s)
        widest = max(widest, r)
        n_wide += r > bulk
    wide = bulk if n_wide <= WIDE_SHARE * n else widest
    return 2.0 * wide, wide, widest


@njit(**JIT)
def reach(rad, body, body_skin, s):
    """Search radius [m] of sphere ``s``: its radius plus half its body's skin."""
    return rad[s] + 0.5 * body_skin[body[s]]

"""The rebuild of the sphere-pair and sphere-wall lists, when a sphere moved more than half its
body's skin: a pair missing from the list was then farther apart than the sum of the reaches,
and each of the two has moved less than half its skin, so neither can touch the other yet.

Overflow is reported as a status, never raised: the caller grows the lists and calls again.
"""
from numba import njit, prange

from ..jit import JIT
from ..state import (
    C_NEED_REBUILD,
    C_NEED_TOOL_REBUILD,
    C_REBUILDS,
    C_REQUIRED,
    C_SORTS,
    CANDIDATE_OVERFLOW,
    OK,
    PAIR_OVERFLOW,
    WALL_OVERFLOW,
)
from .cells import bin_spheres, prefix_sum, sphere_grid
from .history import copy_pair_list, history_lost, restore_history, restore_pair_history, save_history
from .morton import spatial_sort
from .pairs import keep_stretched, pack_cells, pair_fill, pair_search, transpose_pairs
from .skins import assign_skins
from .walls import wall_pass


@njit(parallel=True, **JIT)
def reset_displacements(bodies, spheres):
    """Positions at this rebuild become the reference of the displacement check."""
    pos, ref, disp = spheres.pos, spheres.pos_ref, bodies.disp  # (see pairs.keep_stretched)
    for s in prange(pos.shape[0]):
        for c in range(3):
            ref[s, c] = pos[s, c]
    for b in prange(disp.shape[0]):
        disp[b] = 0.0


@njit(**JIT)
def rebuild(bodies, spheres, walls, pairs, wall_contacts, tool_contacts, hbuf, work, settings,
            counters):
    """Rebuild the sphere-pair and sphere-wall Verlet lists (and sort spatially when due;
    the sphere-tool list is then remapped and must be rebuilt next). Returns a status code."""
    ns = spheres.radius.shape[0]
    max_cells = work.cell_start.shape[0] - 1
    cell_size, wide, widest = assign_skins(bodies, spheres, settings.skin, settings.max_skin,
                                           settings.skin_horizon,
                                           (settings.gx, settings.gy, settings.gz))
    lo, h, nx, ny, nz = sphere_grid(spheres.pos, ns, cell_size, max_cells)
    sort = settings.sort_interval > 0 and counters[C_REBUILDS] % settings.sort_interval == 0
    if sort:
        spatial_sort(bodies, spheres, lo, h, work)
        inv = work.inv
        for k in range(pairs.n[0]):
            pairs.a[k] = inv[pairs.a[k]]
            pairs.b[k] = inv[pairs.b[k]]
        for k in range(wall_contacts.n[0]):
            wall_contacts.a[k] = inv[wall_contacts.a[k]]
        for k in range(tool_contacts.n[0]):
            tool_contacts.a[k] = inv[tool_contacts.a[k]]
        counters[C_SORTS] += 1
    bin_spheres(spheres.pos, ns, lo, h, nx, ny, nz, work)
    for c in range(3):
        work.grid[c] = lo[c]
    work.grid[3] = h
    work.dims[0], work.dims[1], work.dims[2] = nx, ny, nz
    # candidates (one search, buffered per sphere)
    body_skin = bodies.skin
    pack_cells(spheres, body_skin, ns, work)
    pair_search(lo, h, nx, ny, nz, wide, widest, work, work.counts)
    keep_stretched(spheres, body_skin, pairs, work, work.counts)
    widest = 0
    for i in range(ns):
        widest = max(widest, work.counts[i + 1])
    if widest > work.candidates.shape[1]:
        counters[C_REQUIRED] = widest
        return CANDIDATE_OVERFLOW
    prefix_sum(work.counts, ns)
    n_pairs = work.counts[ns]
    if n_pairs > pairs.a.shape[0] or n_pairs > hbuf.a.shape[0]:
        counters[C_REQUIRED] = n_pairs
        return PAIR_OVERFLOW
    wall_pass(spheres, walls, body_skin, wall_contacts.row, wall_contacts.b, False)
    prefix_sum(wall_contacts.row, ns)
    n_walls = wall_contacts.row[ns]
    if n_walls > wall_contacts.a.shape[0]:
        counters[C_REQUIRED] = n_walls
        return WALL_OVERFLOW
    # sphere pairs: save history, fill, restore (slot for slot through the old rows, or, after
    # a sort has renamed the spheres, by a counting sort on the new names)
    if sort:
        save_history(pairs, hbuf, ns, True, work.ibuf)
    else:
        hbuf.n[0] = copy_pair_list(pairs, hbuf, ns)
    for i in range(ns + 1):
        pairs.row[i] = work.counts[i]
    pairs.n[0] = n_pairs
    pair_fill(work, pairs.row, pairs.b, ns)
    if sort:
        restore_history(pairs, hbuf, ns, True)
    else:
        restore_pair_history(pairs, hbuf, ns)
    lost = history_lost(pairs, hbuf)
    transpose_pairs(pairs, ns, work.ibuf)
    # sphere-wall pairs
    save_history(wall_contacts, hbuf, ns, False, work.ibuf)
    wall_contacts.n[0] = n_walls
    wall_pass(spheres, walls, body_skin, wall_contacts.row, wall_contacts.b, True)
    restore_history(wall_contacts, hbuf, ns, False)
    lost += history_lost(wall_contacts, hbuf)
    if lost != 0:
        raise RuntimeError("neighbour rebuild lost active contacts (skin too small?)")
    reset_displacements(bodies, spheres)
    counters[C_REBUILDS] += 1
    counters[C_NEED_REBUILD] = 0
    counters[C_NEED_TOOL_REBUILD] = 1
    return OK

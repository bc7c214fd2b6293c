"""Neighbour search: cell list, Verlet lists of sphere pairs and sphere-wall pairs, history.

Every body has a skin (Verlet distance) of its own, sized at each rebuild for its speed and
acceleration (:func:`assign_skins`): the few fast bodies that the tool pushes get room to move,
the slow bulk keeps short lists. A sphere's reach is ``r + skin/2`` of its body. A rebuild
(``rebuild``) runs when a sphere has moved more than half its body's skin since the last one: a
pair missing from the list was then farther apart than the sum of the reaches, and each of the
two has moved less than half its skin, so neither can touch the other yet. The rebuild
optionally reorders particles in Morton order, bins spheres into cells of twice the bulk's
reach (:func:`assign_skins`), lists every pair of spheres of different bodies closer than the
sum of their reaches once (in the CSR row of the sphere whose search found it, so ``a`` may be
larger than ``b``: the bulk searches a half stencil of cells, each of the few fast spheres that
reach farther a full stencil of its own, so that they do not widen everyone's cells), lists
sphere-wall pairs closer than ``r + skin``, and carries the history of every active contact
over to its new slot (found through the rows of the old list, which a copy keeps; after a
spatial sort, through a counting sort of the old list by the spheres' new names). The lists are
built by a per-sphere search into a buffer, a prefix sum and a copy, so that slots are
deterministic whatever the thread count; overflow is reported, never raised, and the caller
grows the lists.
"""
import math

import numpy as np
from numba import njit, prange

from .sorting import spatial_sort
from .state import (
    ACTIVE,
    C_NEED_REBUILD,
    C_NEED_TOOL_REBUILD,
    C_REBUILDS,
    C_REQUIRED,
    C_SORTS,
    DYNAMIC,
    H_VECTOR_END,
    N_HIST,
    CANDIDATE_OVERFLOW,
    OK,
    PAIR_OVERFLOW,
    WALL_OVERFLOW,
)
from .vec import JIT


@njit(**JIT)
def _grid(pos, n, cell_size, max_cells):
    """Origin ``lo`` (a 3-tuple) and dimensions of a cell grid over ``pos[:n]``; the cell size
    grows when the bounding box would need more than ``max_cells`` cells."""
    x0 = y0 = z0 = np.inf
    x1 = y1 = z1 = -np.inf
    for i in range(n):
        x0 = min(x0, pos[i, 0])
        y0 = min(y0, pos[i, 1])
        z0 = min(z0, pos[i, 2])
        x1 = max(x1, pos[i, 0])
        y1 = max(y1, pos[i, 1])
        z1 = max(z1, pos[i, 2])
    h = cell_size
    while True:
        nx = int((x1 - x0) / h) + 1
        ny = int((y1 - y0) / h) + 1
        nz = int((z1 - z0) / h) + 1
        if nx * ny * nz <= max_cells:
            return (x0, y0, z0), h, nx, ny, nz
        h *= 1.25


# a search in cells sized for the bulk pays off while few spheres reach farther than the bulk:
# each of them searches a full stencil of its own, 27 to 64 cells against the bulk's 14 with
# the default skins, where cells sized for the widest reach would make every sphere test about
# twice as many candidates. Above this share of all spheres (a conservative bound, not tuned;
# the paper's pass has about 0.2 %) the cells are sized for the widest reach instead
WIDE_SHARE = 0.05


@njit(parallel=True, **JIT)
def assign_skins(bodies, spheres, skin, max_skin, horizon, gravity):
    """Give every body the skin [m] ``2 (v H + a H^2 / 2)`` clamped to ``[skin, max_skin]``:
    room to travel for ``H = horizon`` [s] at the speed ``v`` [m/s] of its fastest member
    sphere and its acceleration ``a = |F/m + g|`` [m/s2] in the last step (``gravity`` (3,);
    ``a = 0`` for a body that is not DYNAMIC), so that neither a fast body nor one the tool
    has just started to push forces the next rebuild early. Then choose the search's cells.

    Returns ``(cell_size, wide, widest)`` [m]: spheres whose reach exceeds ``wide`` search a
    full stencil of their own (:func:`_pair_search`), the others a half stencil of cells of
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
        reach = _reach(spheres.radius, spheres.body, body_skin, s)
        widest = max(widest, reach)
        n_wide += reach > bulk
    wide = bulk if n_wide <= WIDE_SHARE * n else widest
    return 2.0 * wide, wide, widest


@njit(**JIT)
def _reach(rad, body, body_skin, s):
    """Search radius [m] of sphere ``s``: its radius plus half its body's skin."""
    return rad[s] + 0.5 * body_skin[body[s]]


@njit(**JIT)
def _bin_spheres(pos, n, lo, h, nx, ny, nz, work):
    """Counting sort of spheres into cells: cell ``c`` holds
    ``cell_items[cell_start[c]:cell_start[c+1]]``, in increasing sphere order."""
    ncell = nx * ny * nz
    start = work.cell_start
    for c in range(ncell + 1):
        start[c] = 0
    for i in range(n):
        ix = min(nx - 1, int((pos[i, 0] - lo[0]) / h))
        iy = min(ny - 1, int((pos[i, 1] - lo[1]) / h))
        iz = min(nz - 1, int((pos[i, 2] - lo[2]) / h))
        c = ix + nx * (iy + ny * iz)
        work.sphere_cell[i] = c
        start[c] += 1
    for c in range(1, ncell):
        start[c] += start[c - 1]
    start[ncell] = n
    for i in range(n - 1, -1, -1):
        c = work.sphere_cell[i]
        start[c] -= 1
        work.cell_items[start[c]] = i


# the 13 neighbour cells "after" a cell (lexicographic in z, y, x): with the cell itself
# (partners of higher index only) every pair of neighbouring cells is visited once. Cells
# x-1, x, x+1 of a row are contiguous in the cell order, so the stencil is the cell (1, 0, 0)
# and four rows (dy, dz) of three cells, searched in this order
_FORWARD_ROWS = ((1, 0), (-1, 1), (0, 1), (1, 1))


@njit(parallel=True, **JIT)
def _pack_cells(spheres, body_skin, n, work):
    """Copy every sphere's centre and reach into ``work.fbuf`` and its body into
    ``work.ibuf`` in cell order (row ``q`` is sphere ``cell_items[q]``), so that the pair
    search reads the spheres of a cell contiguously."""
    pos, rad, body, items = spheres.pos, spheres.radius, spheres.body, work.cell_items
    packed, packed_body = work.fbuf, work.ibuf
    for q in prange(n):
        i = items[q]
        packed[q, 0] = pos[i, 0]
        packed[q, 1] = pos[i, 1]
        packed[q, 2] = pos[i, 2]
        packed[q, 3] = _reach(rad, body, body_skin, i)
        packed_body[q] = body[i]


@njit(inline="always", **JIT)
def _closer_than(dx, dy, dz, cut):
    """``|d| < cut``, as ``d.d < cut^2``: the search's test and its complement in
    :func:`_keep_stretched` share this one expression, so that under fused multiply-adds
    (``vec.FASTMATH``) they round alike and a pair is found by exactly one of them."""
    return dx * dx + dy * dy + dz * dz < cut * cut


@njit(inline="always", **JIT)
def _offer_range(q0, q1, i, xi, yi, zi, ri, bi, wide, i_wide, work, k):
    """Append to ``candidates[i]`` (up to its width) every sphere of the cell-ordered rows
    ``q0 .. q1-1`` (:func:`_pack_cells`) that is a candidate partner of ``i``: another body,
    closer than the sum of the reaches (``ri`` is that of ``i``), and found by ``i``'s search:
    a partner of reach up to ``wide``, or, when ``i`` is wide itself (``i_wide``), a wide
    partner of higher index. Returns the new count (branch-free: a slot past the count is
    written and then overwritten or ignored)."""
    packed, packed_body, items, out = work.fbuf, work.ibuf, work.cell_items, work.candidates
    cap = out.shape[1]
    for q in range(q0, q1):
        dx = packed[q, 0] - xi
        dy = packed[q, 1] - yi
        dz = packed[q, 2] - zi
        hit = (_closer_than(dx, dy, dz, ri + packed[q, 3]) & (packed_body[q] != bi)
               & ((packed[q, 3] <= wide) | (i_wide & (items[q] > i))))
        if k < cap:
            out[i, k] = items[q]
        k += hit
    return k


@njit(**JIT)
def cell_range(x0, x1, lo, h, n):
    """First and last cell index along one axis (cells of size ``h`` [m] from ``lo``, clamped
    to ``0 .. n-1``; empty when the interval misses the grid) of the interval ``[x0, x1]``."""
    return max(0, int(math.floor((x0 - lo) / h))), min(n - 1, int(math.floor((x1 - lo) / h)))


@njit(**JIT)
def _wide_search(i, xi, yi, zi, ri, bi, lo, h, nx, ny, nz, wide, widest, work):
    """Candidates of a wide sphere ``i`` (reach ``ri > wide``): every cell within
    ``ri + widest`` of its centre. Returns their number."""
    start = work.cell_start
    span = ri + widest
    x0, x1 = cell_range(xi - span, xi + span, lo[0], h, nx)
    y0, y1 = cell_range(yi - span, yi + span, lo[1], h, ny)
    z0, z1 = cell_range(zi - span, zi + span, lo[2], h, nz)
    k = 0
    for z in range(z0, z1 + 1):
        for y in range(y0, y1 + 1):
            cc = nx * (y + ny * z)
            k = _offer_range(start[cc + x0], start[cc + x1 + 1], i, xi, yi, zi, ri, bi, wide,
                             True, work, k)
    return k


@njit(parallel=True, **JIT)
def _pair_search(lo, h, nx, ny, nz, wide, widest, work, counts):
    """Candidate partners of every sphere ``i`` into ``work.candidates[i]``, their number into
    ``counts[i + 1]`` (it may exceed the buffer: the caller then grows it and searches again).

    A sphere of reach up to ``wide`` (cells are ``h >= 2 wide``) searches a half stencil (same
    cell with a higher index, and the 13 forward cells) for partners of reach up to ``wide``;
    a wider one searches every cell within its reach plus ``widest`` (:func:`_wide_search`)
    for all its partners but the wide ones of lower index. A pair is so stored once, in the
    row of the sphere that found it. Needs the cell-ordered copies of :func:`_pack_cells`.

    The search runs cell by cell, in the cell order of those copies, so that the spheres of
    consecutive searches share their stencil and find it in cache (in sphere order, the
    stencils' rows were gathered from memory: 2.6 times the time on the paper's bed).
    """
    start, items, packed, packed_body = work.cell_start, work.cell_items, work.fbuf, work.ibuf
    for c in prange(nx * ny * nz):
        iz = c // (nx * ny)
        iy = (c - iz * nx * ny) // nx
        ix = c - nx * (iy + ny * iz)
        x0, x1 = max(ix - 1, 0), min(ix + 1, nx - 1)
        for q in range(start[c], start[c + 1]):
            i = items[q]
            xi, yi, zi, ri = packed[q, 0], packed[q, 1], packed[q, 2], packed[q, 3]
            bi = packed_body[q]
            if ri > wide:
                counts[i + 1] = _wide_search(i, xi, yi, zi, ri, bi, lo, h, nx, ny, nz, wide,
                                             widest, work)
                continue
            # partners of higher index in the same cell (its spheres are in increasing order)
            k = _offer_range(q + 1, start[c + 1], i, xi, yi, zi, ri, bi, wide, False, work, 0)
            if ix + 1 < nx:
                k = _offer_range(start[c + 1], start[c + 2], i, xi, yi, zi, ri, bi, wide,
                                 False, work, k)
            for row in _FORWARD_ROWS:
                y, z = iy + row[0], iz + row[1]
                if y < 0 or y >= ny or z >= nz:
                    continue
                cc = nx * (y + ny * z)
                k = _offer_range(start[cc + x0], start[cc + x1 + 1], i, xi, yi, zi, ri, bi,
                                 wide, False, work, k)
            counts[i + 1] = k


@njit(parallel=True, **JIT)
def _keep_stretched(spheres, body_skin, pairs, work, counts):
    """Append to ``work.candidates`` the active contacts of the current ``pairs`` whose spheres
    are farther apart than the sum of their reaches (bonds stretched in tension: the search
    cannot find them, and the law, not the list, decides when a contact ends, as in Yade).
    Counts as :func:`_pair_search` (an overflow is grown and retried by the caller). The rows
    of ``pairs`` group its slots by ``a`` (a spatial sort renames ``a`` but keeps the groups),
    so the rows run in parallel, each appending to the candidates of its own sphere."""
    # (arrays are taken out of the tuples before every parallel loop: numba drops writes made
    # through a named tuple's attribute inside prange, numba issues #5872 and #7135)
    pos, rad, body = spheres.pos, spheres.radius, spheres.body
    row, sa, sb, flags, candidates = pairs.row, pairs.a, pairs.b, pairs.flags, work.candidates
    cap = candidates.shape[1]
    for r in prange(row.shape[0] - 1):
        for k in range(row[r], row[r + 1]):
            if flags[k] & ACTIVE:
                a, b = sa[k], sb[k]
                cut = _reach(rad, body, body_skin, a) + _reach(rad, body, body_skin, b)
                if not _closer_than(pos[b, 0] - pos[a, 0], pos[b, 1] - pos[a, 1],
                                    pos[b, 2] - pos[a, 2], cut):  # the search's complement
                    j = counts[a + 1]
                    if j < cap:
                        candidates[a, j] = b
                    counts[a + 1] = j + 1


@njit(parallel=True, **JIT)
def _pair_fill(work, row, pairs_b, n):
    """Copy the candidates found by :func:`_pair_search` into their CSR rows."""
    cand = work.candidates
    for i in prange(n):
        for k in range(row[i], row[i + 1]):
            pairs_b[k] = cand[i, k - row[i]]


@njit(**JIT)
def prefix_sum(row, n):
    row[0] = 0
    for i in range(n):
        row[i + 1] += row[i]


@njit(**JIT)
def _wall_distance(spheres, walls, s, w):
    """Signed distance [m] of sphere ``s``'s centre from the plane of wall ``w``."""
    return (
        (spheres.pos[s, 0] - walls.point[w, 0]) * walls.normal[w, 0]
        + (spheres.pos[s, 1] - walls.point[w, 1]) * walls.normal[w, 1]
        + (spheres.pos[s, 2] - walls.point[w, 2]) * walls.normal[w, 2]
    )


@njit(parallel=True, **JIT)
def _wall_pass(spheres, walls, body_skin, row, wb, fill):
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


@njit(**JIT)
def _copy_history_row(dst, k, src, q, sign):
    """``dst[k] = src[q]``, the vector columns times ``sign`` (-1 when the two bodies of the
    contact swap roles)."""
    for c in range(H_VECTOR_END):
        dst[k, c] = sign * src[q, c]
    for c in range(H_VECTOR_END, N_HIST):
        dst[k, c] = src[q, c]


@njit(**JIT)
def _clear_slot(a, flags, out, k, i):
    """Slot ``k`` of a new list, in the row of sphere ``i``: no contact, and row ``k`` of
    ``out`` zero (each slot of the list clears one row, so all of its output starts at zero
    whatever ``out_row`` will say)."""
    a[k] = i
    flags[k] = 0
    for c in range(out.shape[1]):  # zero unless the contact is live (see ContactList)
        out[k, c] = 0.0


@njit(parallel=True, **JIT)
def _copy_saved_history(lst, hbuf, m):
    """Copy the history rows of the ``m`` saved slots (``hbuf.out_row[j]`` is the slot of
    ``lst`` saved as entry ``j``), flipping the vector columns of entries keyed by ``b``."""
    src, hist, saved = hbuf.out_row, lst.hist, hbuf.hist
    for j in prange(m):
        k = src[j]
        _copy_history_row(saved, j, hist, k, -1.0 if hbuf.a[j] != lst.a[k] else 1.0)


@njit(**JIT)
def save_history(lst, hbuf, n_keys, symmetric, counts):
    """Copy the active slots of ``lst`` into ``hbuf``, in CSR rows by the smaller index.

    With ``symmetric`` (sphere pairs) a slot stored as (a, b) with a > b (after a spatial
    sort) is keyed by b and its vector history flips sign, as it does when the two bodies of
    an interaction swap roles. The slots are placed serially (a counting sort) and their
    history rows copied in parallel (``hbuf.out_row`` holds each entry's source slot).
    """
    n = lst.n[0]
    for i in range(n_keys + 1):
        counts[i] = 0
    for k in range(n):
        if lst.flags[k] & ACTIVE:
            a, b = lst.a[k], lst.b[k]
            key = min(a, b) if symmetric else a
            counts[key + 1] += 1
    for i in range(n_keys):
        counts[i + 1] += counts[i]
    for i in range(n_keys + 1):
        hbuf.row[i] = counts[i]
    m = 0
    for k in range(n):
        if lst.flags[k] & ACTIVE:
            a, b = lst.a[k], lst.b[k]
            flip = symmetric and a > b
            key = b if flip else a
            other = a if flip else b
            j = counts[key]
            counts[key] = j + 1
            hbuf.a[j] = key
            hbuf.b[j] = other
            hbuf.flags[j] = lst.flags[k]
            hbuf.out_row[j] = k
            m += 1
    _copy_saved_history(lst, hbuf, m)
    hbuf.n[0] = m


@njit(parallel=True, **JIT)
def restore_history(lst, hbuf, n_keys, symmetric):
    """Give every new slot of ``lst`` (rows by ``a``) the history its pair had, or none.

    With ``symmetric`` a slot (a, b) with a > b finds its history under key b and takes it
    with the vector columns' signs flipped (see :func:`save_history`).
    """
    row, a, b, flags, hist, out = lst.row, lst.a, lst.b, lst.flags, lst.hist, lst.out
    hrow, hb, hflags, hhist = hbuf.row, hbuf.b, hbuf.flags, hbuf.hist
    for i in prange(n_keys):
        for k in range(row[i], row[i + 1]):
            _clear_slot(a, flags, out, k, i)
            ai = a[k]  # (int64: the prange index may be unsigned)
            flip = symmetric and b[k] < ai
            key = b[k] if flip else ai
            other = ai if flip else b[k]
            for q in range(hrow[key], hrow[key + 1]):
                if hb[q] == other:
                    flags[k] = hflags[q]
                    _copy_history_row(hist, k, hhist, q, -1.0 if flip else 1.0)
                    break


@njit(parallel=True, **JIT)
def copy_pair_list(pairs, hbuf, ns):
    """Copy the pair list into ``hbuf`` slot for slot (its rows, pairs, flags, and the history
    of active slots), for :func:`restore_pair_history`; returns the number of active slots.
    Needs rows by ``a``, which every rebuild leaves (no spatial sort since)."""
    n = pairs.n[0]
    row, b, flags, hist = pairs.row, pairs.b, pairs.flags, pairs.hist  # (see _keep_stretched)
    saved_row, saved_b, saved_flags, saved_hist = hbuf.row, hbuf.b, hbuf.flags, hbuf.hist
    saved_row[:ns + 1] = row[:ns + 1]
    saved_b[:n] = b[:n]
    saved_flags[:n] = flags[:n]
    active = 0
    for k in prange(n):
        if flags[k] & ACTIVE:
            active += 1
            for c in range(N_HIST):
                saved_hist[k, c] = hist[k, c]
    return active


@njit(**JIT)
def _find_active(hbuf, i, j):
    """Slot of the active pair (i, j) in row ``i`` of the copied list, or -1."""
    for q in range(hbuf.row[i], hbuf.row[i + 1]):
        if hbuf.b[q] == j and hbuf.flags[q] & ACTIVE:
            return q
    return -1


@njit(parallel=True, **JIT)
def restore_pair_history(pairs, hbuf, ns):
    """Give every new slot of ``pairs`` (rows by ``a``) the history its pair had in the list
    copied by :func:`copy_pair_list`, where it was (a, b) in row a or (b, a) in row b (then
    with the vector columns' signs flipped, as the two bodies swap roles), or none."""
    row, a, b, flags, hist, out = pairs.row, pairs.a, pairs.b, pairs.flags, pairs.hist, pairs.out
    for i in prange(ns):
        for k in range(row[i], row[i + 1]):
            _clear_slot(a, flags, out, k, i)
            ai = a[k]  # (int64: the prange index may be unsigned)
            q = _find_active(hbuf, ai, b[k])
            sign = 1.0
            if q < 0:
                q = _find_active(hbuf, b[k], ai)
                sign = -1.0
            if q >= 0:
                flags[k] = hbuf.flags[q]
                _copy_history_row(hist, k, hbuf.hist, q, sign)


@njit(**JIT)
def history_lost(lst, hbuf):
    """Number of saved active contacts that found no slot in the new list (must be 0)."""
    found = 0
    for k in range(lst.n[0]):
        if lst.flags[k] & ACTIVE:
            found += 1
    return hbuf.n[0] - found


@njit(**JIT)
def _transpose(pairs, ns, counts):
    """CSR ``tr_row`` of the pair slots by their second sphere ``b`` (slots in increasing
    order), and each slot's row of ``out`` in that order (``out_row``)."""
    n = pairs.n[0]
    for i in range(ns + 1):
        counts[i] = 0
    for k in range(n):
        counts[pairs.b[k] + 1] += 1
    for i in range(ns):
        counts[i + 1] += counts[i]
    for i in range(ns + 1):
        pairs.tr_row[i] = counts[i]
    for k in range(n):
        b = pairs.b[k]
        pairs.out_row[k] = counts[b]
        counts[b] += 1


@njit(parallel=True, **JIT)
def _reset_displacements(bodies, spheres):
    """Positions at this rebuild become the reference of the displacement check."""
    pos, ref, disp = spheres.pos, spheres.pos_ref, bodies.disp  # (see _keep_stretched)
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
    lo, h, nx, ny, nz = _grid(spheres.pos, ns, cell_size, max_cells)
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
    _bin_spheres(spheres.pos, ns, lo, h, nx, ny, nz, work)
    for c in range(3):
        work.grid[c] = lo[c]
    work.grid[3] = h
    work.dims[0], work.dims[1], work.dims[2] = nx, ny, nz
    # candidates (one search, buffered per sphere)
    body_skin = bodies.skin
    _pack_cells(spheres, body_skin, ns, work)
    _pair_search(lo, h, nx, ny, nz, wide, widest, work, work.counts)
    _keep_stretched(spheres, body_skin, pairs, work, work.counts)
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
    _wall_pass(spheres, walls, body_skin, wall_contacts.row, wall_contacts.b, False)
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
    _pair_fill(work, pairs.row, pairs.b, ns)
    if sort:
        restore_history(pairs, hbuf, ns, True)
    else:
        restore_pair_history(pairs, hbuf, ns)
    lost = history_lost(pairs, hbuf)
    _transpose(pairs, ns, work.ibuf)
    # sphere-wall pairs
    save_history(wall_contacts, hbuf, ns, False, work.ibuf)
    wall_contacts.n[0] = n_walls
    _wall_pass(spheres, walls, body_skin, wall_contacts.row, wall_contacts.b, True)
    restore_history(wall_contacts, hbuf, ns, False)
    lost += history_lost(wall_contacts, hbuf)
    if lost != 0:
        raise RuntimeError("neighbour rebuild lost active contacts (skin too small?)")
    _reset_displacements(bodies, spheres)
    counters[C_REBUILDS] += 1
    counters[C_NEED_REBUILD] = 0
    counters[C_NEED_TOOL_REBUILD] = 1
    return OK

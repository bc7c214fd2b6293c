"""Sphere-pair search: candidates per sphere from the cell grid, the CSR list and its transpose.

Every pair of spheres of different bodies closer than the sum of their reaches is listed once,
in the CSR row of the sphere whose search found it (so ``a`` may be larger than ``b``): the
bulk searches a half stencil of cells, each of the few fast spheres that reach farther a full
stencil of its own, so that they do not widen everyone's cells. The search writes into a
buffer per sphere, then a prefix sum and a copy make the list, so that slots are deterministic
whatever the thread count.
"""
from numba import njit, prange

from ..jit import INLINE, JIT
from ..state import ACTIVE
from .cells import cell_range
from .skins import reach


# the 13 neighbour cells "after" a cell (lexicographic in z, y, x): with the cell itself
# (partners of higher index only) every pair of neighbouring cells is visited once. Cells
# x-1, x, x+1 of a row are contiguous in the cell order, so the stencil is the cell (1, 0, 0)
# and four rows (dy, dz) of three cells, searched in this order
_FORWARD_ROWS = ((1, 0), (-1, 1), (0, 1), (1, 1))


@njit(parallel=True, **JIT)
def pack_cells(spheres, body_skin, n, work):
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
        packed[q, 3] = reach(rad, body, body_skin, i)
        packed_body[q] = body[i]


@njit(**JIT)
def _closer_than(dx, dy, dz, cut):
    """``|d| < cut``, as ``d.d < cut^2``: the search's test and its complement in
    :func:`keep_stretched` share this one expression, so that under fused multiply-adds
    (``jit.FASTMATH``) they round alike and a pair is found by exactly one of them."""
    return dx * dx + dy * dy + dz * dz < cut * cut


@njit(**INLINE)
def _offer_range(q0, q1, i, xi, yi, zi, ri, bi, wide, i_wide, work, k):
    """Append to ``candidates[i]`` (up to its width) every sphere of the cell-ordered rows
    ``q0 .. q1-1`` (:func:`pack_cells`) that is a candidate partner of ``i``: another body,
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
def pair_search(lo, h, nx, ny, nz, wide, widest, work, counts):
    """Candidate partners of every sphere ``i`` into ``work.candidates[i]``, their number into
    ``counts[i + 1]`` (it may exceed the buffer: the caller then grows it and searches again).

    A sphere of reach up to ``wide`` (cells are ``h >= 2 wide``) searches a half stencil (same
    cell with a higher index, and the 13 forward cells) for partners of reach up to ``wide``;
    a wider one searches every cell within its reach plus ``widest`` (:func:`_wide_search`)
    for all its partners but the wide ones of lower index. A pair is so stored once, in the
    row of the sphere that found it. Needs the cell-ordered copies of :func:`pack_cells`.

    The search runs cell by cell, in the cell order of those copies, so that the spheres of
    consecutive searches share their stencil and find it in cache (in sphere order, the
    stencils' rows would be gathered from memory).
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
def keep_stretched(spheres, body_skin, pairs, work, counts):
    """Append to ``work.candidates`` the active contacts of the current ``pairs`` whose spheres
    are farther apart than the sum of their reaches (bonds stretched in tension: the search
    cannot find them, and the law, not the list, decides when a contact ends, as in Yade).
    Counts as :func:`pair_search` (an overflow is grown and retried by the caller). The rows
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
                cut = reach(rad, body, body_skin, a) + reach(rad, body, body_skin, b)
                if not _closer_than(pos[b, 0] - pos[a, 0], pos[b, 1] - pos[a, 1],
                                    pos[b, 2] - pos[a, 2], cut):  # the search's complement
                    j = counts[a + 1]
                    if j < cap:
                        candidates[a, j] = b
                    counts[a + 1] = j + 1


@njit(parallel=True, **JIT)
def pair_fill(work, row, pairs_b, n):
    """Copy the candidates found by :func:`pair_search` into their CSR rows."""
    cand = work.candidates
    for i in prange(n):
        for k in range(row[i], row[i + 1]):
            pairs_b[k] = cand[i, k - row[i]]


@njit(**JIT)
def transpose_pairs(pairs, ns, counts):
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

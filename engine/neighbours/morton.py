"""Spatial (Morton-order) reordering of bodies and their member spheres.

Sorting puts bodies that are close in space close in memory, so the contact kernel gathers
from cache. It runs at neighbour rebuilds, allocates nothing (stable LSD radix sort into the
workspace) and is deterministic. Member spheres stay contiguous in their body's new order.
"""
from numba import njit, prange

from ..state import RADIX
from ..jit import JIT

MORTON_BITS = 21  # bits per axis: 3 x 21 = 63 bits


@njit(**JIT)
def _spread_bits(v):
    """Insert two zero bits between the low 21 bits of ``v``."""
    v &= 0x1FFFFF
    v = (v | (v << 32)) & 0x1F00000000FFFF
    v = (v | (v << 16)) & 0x1F0000FF0000FF
    v = (v | (v << 8)) & 0x100F00F00F00F00F
    v = (v | (v << 4)) & 0x10C30C30C30C30C3
    v = (v | (v << 2)) & 0x1249249249249249
    return v


@njit(**JIT)
def morton_key(ix, iy, iz):
    """Morton (Z-order) code of non-negative integer cell coordinates."""
    return _spread_bits(ix) | (_spread_bits(iy) << 1) | (_spread_bits(iz) << 2)


@njit(**JIT)
def radix_argsort(key, n, perm, key2, perm2, count):
    """Stable argsort of ``key[:n]`` (non-negative int64 < 2**64) into ``perm[:n]``.

    ``key2``, ``perm2`` (n,) and ``count`` (RADIX + 1,) are scratch. ``key`` is left permuted.
    """
    kmax = 0
    for i in range(n):
        perm[i] = i
        kmax = max(kmax, key[i])
    shift = 0
    while shift < 64 and (shift == 0 or (kmax >> shift) > 0):
        for d in range(RADIX + 1):
            count[d] = 0
        for i in range(n):
            count[((key[i] >> shift) & (RADIX - 1)) + 1] += 1
        for d in range(RADIX):
            count[d + 1] += count[d]
        for i in range(n):
            d = (key[i] >> shift) & (RADIX - 1)
            j = count[d]
            count[d] += 1
            key2[j] = key[i]
            perm2[j] = perm[i]
        for i in range(n):
            key[i] = key2[i]
            perm[i] = perm2[i]
        shift += 16


@njit(parallel=True, **JIT)
def _permute_rows(a, perm, n, buf):
    """``a[:n] = a[perm[:n]]`` for a 2-D array of at most 4 columns, through ``buf``."""
    cols = a.shape[1]
    for i in prange(n):
        for c in range(cols):
            buf[i, c] = a[perm[i], c]
    for i in prange(n):
        for c in range(cols):
            a[i, c] = buf[i, c]


@njit(parallel=True, **JIT)
def _permute_vector(a, perm, n, buf):
    """``a[:n] = a[perm[:n]]`` for a 1-D array, through ``buf``."""
    for i in prange(n):
        buf[i] = a[perm[i]]
    for i in prange(n):
        a[i] = buf[i]


@njit(**JIT)
def spatial_sort(bodies, spheres, lo, h, work):
    """Reorder bodies by the Morton code of their cell (origin ``lo``, cell size ``h`` [m]).

    Returns nothing; fills ``work.inv[:ns]`` with the new index of every old sphere index so
    that the caller can remap contact lists.
    """
    nb = bodies.mass.shape[0]
    ns = spheres.radius.shape[0]
    for b in range(nb):
        ix = max(0, int((bodies.pos[b, 0] - lo[0]) / h))
        iy = max(0, int((bodies.pos[b, 1] - lo[1]) / h))
        iz = max(0, int((bodies.pos[b, 2] - lo[2]) / h))
        work.key[b] = morton_key(ix, iy, iz)
    radix_argsort(work.key, nb, work.perm, work.key2, work.perm2, work.radix)
    perm = work.perm
    # sphere order: members of new body 0, then new body 1, ...
    m = 0
    for nbi in range(nb):
        old = perm[nbi]
        for s in range(bodies.first[old], bodies.first[old] + bodies.count[old]):
            work.perm2[m] = s
            work.inv[s] = m
            m += 1
    # body arrays
    fb = work.fbuf
    ib = work.ibuf
    _permute_rows(bodies.pos, perm, nb, fb)
    _permute_rows(bodies.quat, perm, nb, fb)
    _permute_rows(bodies.vel, perm, nb, fb)
    _permute_rows(bodies.angvel, perm, nb, fb)
    _permute_rows(bodies.angmom, perm, nb, fb)
    _permute_rows(bodies.inertia, perm, nb, fb)
    _permute_rows(bodies.force, perm, nb, fb)
    _permute_rows(bodies.torque, perm, nb, fb)
    _permute_vector(bodies.mass, perm, nb, fb[:, 0])
    _permute_vector(bodies.disp, perm, nb, fb[:, 0])
    _permute_vector(bodies.skin, perm, nb, fb[:, 0])
    _permute_vector(bodies.flags, perm, nb, ib)
    _permute_vector(bodies.count, perm, nb, ib)
    _permute_vector(bodies.ident, perm, nb, ib)
    first = 0
    for b in range(nb):
        bodies.first[b] = first
        first += bodies.count[b]
    # sphere arrays (perm2 holds the old sphere index of every new slot)
    sp = work.perm2
    _permute_rows(spheres.offset, sp, ns, fb)
    _permute_rows(spheres.pos, sp, ns, fb)
    _permute_rows(spheres.vel, sp, ns, fb)
    _permute_rows(spheres.pos_ref, sp, ns, fb)
    _permute_vector(spheres.radius, sp, ns, fb[:, 0])
    _permute_vector(spheres.material, sp, ns, ib)
    _permute_vector(spheres.ident, sp, ns, ib)
    for b in range(nb):
        for s in range(bodies.first[b], bodies.first[b] + bodies.count[b]):
            spheres.body[s] = b

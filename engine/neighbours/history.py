"""Contact history carried over a rebuild: every active contact keeps its history row.

Without a spatial sort, the old pair list is copied slot for slot and each new slot finds its
pair through the old rows (:func:`copy_pair_list`, :func:`restore_pair_history`); after a sort
has renamed the spheres, and for the wall and tool lists, the active slots are saved in CSR rows
by key (a counting sort, :func:`save_history`) and looked up by the new slots
(:func:`restore_history`). When the two bodies of a pair swap roles, the vector columns of its
history flip sign.
"""
from numba import njit, prange

from ..jit import JIT
from ..state import ACTIVE, H_VECTOR_END, N_HIST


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
    row, b, flags, hist = pairs.row, pairs.b, pairs.flags, pairs.hist  # (see pairs.keep_stretched)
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

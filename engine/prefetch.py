"""Software prefetch for compiled kernels: ask the CPU to start loading an element early.

Numba has no prefetch of its own; :func:`prefetch_item` and :func:`prefetch_elem` emit
LLVM's ``llvm.prefetch`` (read, high locality, data cache) for one element of a 2-D or 1-D
array, :func:`prefetch_row` for every cache line of a row. A prefetch is a hint: it never
faults and changes no result, whatever the address (the callers still clamp the index to the
array). It pays where a loop reads or writes rows in an order that the hardware prefetchers
cannot guess and whose body is too long for out-of-order execution to reach the next loads
on its own: the pair pass's reads of each pair's partner and its writes of the slot's output
(:func:`~.forces.prefetch_partner`).
"""
from llvmlite import ir
from numba import njit, types
from numba.core import cgutils
from numba.extending import intrinsic

from .jit import INLINE

_READ, _KEEP_IN_ALL_CACHES, _DATA_CACHE = 0, 3, 1


def _emit_prefetch(context, builder, array_type, array, index):
    """Emit ``llvm.prefetch`` of the element of ``array`` at ``index`` (a list of intp)."""
    arr = context.make_array(array_type)(context, builder, array)
    ptr = cgutils.get_item_pointer2(
        context, builder, arr.data, cgutils.unpack_tuple(builder, arr.shape),
        cgutils.unpack_tuple(builder, arr.strides), array_type.layout, index,
        wraparound=False, boundscheck=False)
    byte_ptr = ir.IntType(8).as_pointer()
    i32 = ir.IntType(32)
    fn = cgutils.get_or_insert_function(
        builder.module, ir.FunctionType(ir.VoidType(), [byte_ptr, i32, i32, i32]),
        "llvm.prefetch.p0")
    builder.call(fn, [builder.bitcast(ptr, byte_ptr), ir.Constant(i32, _READ),
                      ir.Constant(i32, _KEEP_IN_ALL_CACHES), ir.Constant(i32, _DATA_CACHE)])


def _prefetch_typer(ndim):
    """The typer of an intrinsic ``f(array, *indices)`` that prefetches ``array[indices]`` of
    an ``ndim``-D array."""

    def typer(typingctx, array, *indices):
        if not (isinstance(array, types.Array) and array.ndim == ndim
                and len(indices) == ndim
                and all(isinstance(i, types.Integer) for i in indices)):
            return None
        sig = types.void(array, *indices)

        def codegen(context, builder, signature, args):
            index = [context.cast(builder, v, t, types.intp)
                     for v, t in zip(args[1:], signature.args[1:])]
            _emit_prefetch(context, builder, signature.args[0], args[0], index)
            return context.get_dummy_value()

        return sig, codegen

    return typer


@intrinsic
def prefetch_item(typingctx, array, i, j):
    """Prefetch the cache line of ``array[i, j]`` of the 2-D ``array``."""
    return _prefetch_typer(2)(typingctx, array, i, j)


@intrinsic
def prefetch_elem(typingctx, array, i):
    """Prefetch the cache line of ``array[i]`` of the 1-D ``array``."""
    return _prefetch_typer(1)(typingctx, array, i)


@njit(**INLINE)
def prefetch_row(array, i):
    """Prefetch every cache line of row ``i`` of the 2-D C-ordered ``array`` of 8-byte
    elements (its elements 0, 8, 16, ... and the last: rows of 48 bytes straddle two lines
    every other row, and prefetching only the first line left the second to a demand miss)."""
    m = array.shape[1]
    for c in range(0, m - 1, 8):
        prefetch_item(array, i, c)
    prefetch_item(array, i, m - 1)

"""Software prefetch for compiled kernels: ask the CPU to start loading a row early.

Numba has no prefetch of its own; :func:`prefetch_row` emits LLVM's ``llvm.prefetch`` (read,
high locality, data cache) for the first element of row ``i`` of a 2-D array. A prefetch is a
hint: it never faults and changes no result, whatever the address (the callers still clamp
the row to the array). It pays where a loop reads rows in an order that the hardware
prefetchers cannot guess and whose body is too long for out-of-order execution to reach the
next loads on its own: the integrator's gather of the pair slots where a sphere is ``b``
(60 % of the integration on the paper bed before the prefetch, which takes 18-21 % off the
integration).
"""
from llvmlite import ir
from numba import types
from numba.core import cgutils
from numba.extending import intrinsic

_READ, _KEEP_IN_ALL_CACHES, _DATA_CACHE = 0, 3, 1


@intrinsic
def prefetch_row(typingctx, array, i):
    """Prefetch row ``i`` of the 2-D ``array`` (no bounds check, no effect on results)."""
    if not (isinstance(array, types.Array) and array.ndim == 2 and isinstance(i, types.Integer)):
        return None
    sig = types.void(array, i)

    def codegen(context, builder, signature, args):
        array_type, index_type = signature.args
        arr = context.make_array(array_type)(context, builder, args[0])
        row = context.cast(builder, args[1], index_type, types.intp)
        ptr = cgutils.get_item_pointer2(
            context, builder, arr.data, cgutils.unpack_tuple(builder, arr.shape),
            cgutils.unpack_tuple(builder, arr.strides), array_type.layout,
            [row, context.get_constant(types.intp, 0)], wraparound=False, boundscheck=False)
        byte_ptr = ir.IntType(8).as_pointer()
        i32 = ir.IntType(32)
        fn = cgutils.get_or_insert_function(
            builder.module, ir.FunctionType(ir.VoidType(), [byte_ptr, i32, i32, i32]),
            "llvm.prefetch.p0")
        builder.call(fn, [builder.bitcast(ptr, byte_ptr), ir.Constant(i32, _READ),
                          ir.Constant(i32, _KEEP_IN_ALL_CACHES), ir.Constant(i32, _DATA_CACHE)])
        return context.get_dummy_value()

    return sig, codegen

"""The compile policy of every kernel: Numba's options, cached, and the floating-point mode.

``SOILBIN_STRICT_MATH=1`` (read once, at import) keeps strict IEEE order; the engine's digest
(:mod:`.version`) includes the mode, so the two modes never share a cache or a run id.
"""
import os

# LLVM may fuse multiply-adds and multiply by a shared reciprocal instead of dividing (both
# local to one expression): a faster step, with results that change in the last bits against
# strict IEEE order and stay the same whatever the thread count; a CPU without FMA computes
# other last bits, hence SOILBIN_STRICT_MATH=1 (on every worker) for bit-identical results
# across CPUs. Not "reassoc" and "nsz": a freshly compiled kernel then computed other bits than
# the same kernel loaded from the cache. Not "nnan"/"ninf": the divergence check tests for NaN
STRICT_MATH = os.environ.get("SOILBIN_STRICT_MATH", "") == "1"
FASTMATH = set() if STRICT_MATH else {"contract", "arcp"}
# INLINE: a kernel piece that must not be a call in its loop (a call passes its arrays' fields
# through the stack) but is compiled once, as a function of its own, and inlined by LLVM
# (``alwaysinline``) where it is called. Numba's inline="always" inlines and types the
# callee's IR again at every call site, and inside a prange loop the parfor passes then work on
# the whole body: far slower to compile. forceinline=False is explicit in JIT, since Numba
# otherwise copies the flag from the caller to a callee compiled on the caller's behalf, so
# that whether a helper is alwaysinline would depend on the order of compilation. INLINE
# pieces run without NRT (they allocate no arrays): the reference counts they took of the
# arrays in their arguments stayed in the inlined loop (atomic operations per contact: the
# paper pass 1.36x slower); _nrt=True is explicit in JIT for the same reason as forceinline
JIT = dict(cache=True, nogil=True, error_model="numpy", fastmath=FASTMATH, forceinline=False,
           _nrt=True)
INLINE = dict(JIT, forceinline=True, _nrt=False)

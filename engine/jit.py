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
JIT = dict(cache=True, nogil=True, error_model="numpy", fastmath=FASTMATH)

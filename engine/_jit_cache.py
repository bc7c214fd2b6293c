"""Invalidate Numba's on-disk cache when any engine source file changes.

Numba keys a cached function on its own source file only: a kernel that calls into an edited
module would keep running stale machine code. At import the engine hashes all of its sources
(and the compiler's floating-point flags, ``vec.FASTMATH``, which SOILBIN_STRICT_MATH changes)
and clears its cache entries when the hash differs from the one recorded beside them.
"""
import hashlib
import os
from pathlib import Path

from .vec import FASTMATH  # (importing compiles nothing: kernels compile at their first call)

_HERE = Path(__file__).resolve().parent


def _sources_digest():
    h = hashlib.sha256()
    h.update(repr(sorted(FASTMATH)).encode())
    for path in sorted(_HERE.glob("*.py")):
        h.update(path.name.encode())
        h.update(path.read_bytes())
    return h.hexdigest()


def clear_stale_cache():
    """Remove this package's ``*.nbi``/``*.nbc`` files if the sources changed since they were
    written (only the default in-tree cache location is managed)."""
    if os.environ.get("NUMBA_CACHE_DIR"):
        return
    cache = _HERE / "__pycache__"
    stamp = cache / "soilbin-sources.sha256"
    digest = _sources_digest()
    try:
        if stamp.read_text() == digest:
            return
    except OSError:
        pass
    try:
        cache.mkdir(exist_ok=True)
        for f in list(cache.glob("*.nbi")) + list(cache.glob("*.nbc")):
            f.unlink(missing_ok=True)
        tmp = stamp.with_suffix(f".{os.getpid()}.tmp")
        tmp.write_text(digest)
        os.replace(tmp, stamp)
    except OSError:
        pass  # read-only install: Numba then caches elsewhere or not at all

"""Invalidate Numba's on-disk cache when the engine's code changes.

Numba keys a cached function on its own source file only: a kernel that calls into an edited
module would keep running stale machine code. At import the engine compares the digest of
its code (:data:`.version.CODE_DIGEST`, which also covers the compiler's floating-point
flags) with the one recorded beside the cache and clears the cache entries when they differ.
"""
import os
from pathlib import Path

from .version import CODE_DIGEST

_HERE = Path(__file__).resolve().parent


def clear_stale_cache():
    """Remove this package's ``*.nbi``/``*.nbc`` files if the code changed since they were
    written (only the default in-tree cache location is managed)."""
    if os.environ.get("NUMBA_CACHE_DIR"):
        return
    cache = _HERE / "__pycache__"
    stamp = cache / "soilbin-sources.sha256"
    digest = CODE_DIGEST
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

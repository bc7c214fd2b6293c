"""Invalidate Numba's on-disk cache when the engine's code changes.

Numba keys a cached function on its own source file only: a kernel that calls into an edited
module would keep running stale machine code. At import the engine compares the digest of
its code (:data:`.version.CODE_DIGEST`, which also covers the compiler's floating-point
flags) with the one recorded beside the cache and clears the cache entries when they differ:
in the package's ``__pycache__`` and, when ``NUMBA_CACHE_DIR`` is set, in the folder Numba
uses for this package there.
"""
import os
from pathlib import Path

from numba.core.caching import UserProvidedCacheLocator

from .version import CODE_DIGEST

_HERE = Path(__file__).resolve().parent
STAMP = "soilbin-sources.sha256"


def cache_folders(here=None):
    """Where Numba may keep the compiled kernels of this package and its sub-packages."""
    here = Path(here or _HERE)
    packages = [here] + sorted(p.parent for p in here.rglob("__init__.py") if p.parent != here)
    folders = [package / "__pycache__" for package in packages]
    base = os.environ.get("NUMBA_CACHE_DIR")
    if base:
        for package in packages:
            sub = UserProvidedCacheLocator.get_suitable_cache_subpath(str(package / "x.py"))
            folders.append(Path(base) / sub)
    return folders


def clear_stale_cache():
    """Remove this package's ``*.nbi``/``*.nbc`` files from every cache folder whose stamp is
    not the current code digest, then stamp it."""
    for cache in cache_folders(_HERE):
        stamp = cache / STAMP
        try:
            if stamp.read_text() == CODE_DIGEST:
                continue
        except OSError:
            pass
        try:
            cache.mkdir(parents=True, exist_ok=True)
            for f in list(cache.glob("*.nbi")) + list(cache.glob("*.nbc")):
                f.unlink(missing_ok=True)
            tmp = stamp.with_suffix(f".{os.getpid()}.tmp")
            tmp.write_text(CODE_DIGEST)
            os.replace(tmp, stamp)
        except OSError:
            pass  # read-only install: Numba then caches elsewhere or not at all

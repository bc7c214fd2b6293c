"""Numba's threading layer: chosen before the first parallel loop, and reported after it.

Numba's ``tbbpool`` extension names ``libtbb.so.12`` without a run path, so the dynamic loader
takes the first library of that name it finds. In a virtual environment that is often the
system's (Debian's ``libtbb12``, which Yade depends on) rather than the ``tbb`` wheel that
this package installs. With that older oneTBB every parallel loop launched from a compiled
time loop is many times slower, and the blocking ``tbb::finalize`` that ``tbbpool`` runs as
the interpreter exits can spin without end (numba issues 5983 and 10556).

:func:`choose` therefore loads the wheel's ``libtbb.so.12`` by its full path before Numba
loads ``tbbpool``: the loader then resolves ``tbbpool``'s dependency to the copy already in
the process, since it matches libraries by their soname. Without the wheel the OpenMP layer
goes first, so that no system TBB of unknown version runs the engine. A layer the user names
in ``NUMBA_THREADING_LAYER`` (or its priority list) is respected, with the wheel's TBB
preloaded when TBB may be chosen. :func:`report` says what the process really loaded.
"""
import ctypes
import os
from importlib import metadata
from pathlib import Path

import numba
from numba.np.ufunc import parallel as _parallel

TBB_SONAME = "libtbb.so.12"
# Numba's own names for "let Numba choose" and for the layers that may pick TBB
_TBB_CANDIDATES = {"default", "tbb", "safe", "threadsafe"}


def wheel_tbb() -> Path | None:
    """The ``libtbb.so.12`` of the ``tbb`` distribution in this environment, or None."""
    try:
        files = metadata.distribution("tbb").files or []
    except metadata.PackageNotFoundError:
        return None
    for f in files:
        if Path(str(f)).name == TBB_SONAME:
            path = Path(f.locate()).resolve()
            if path.is_file():
                return path
    return None


def choose() -> str:
    """Set up the threading layer before Numba launches its threads; returns what was done
    (``"tbb wheel preloaded"``, ``"omp first"``, ``"user's choice"`` or ``"already
    launched"``: then nothing can change and :func:`report` tells what is in use)."""
    if _parallel._is_initialized:
        return "already launched"
    layer = str(numba.config.THREADING_LAYER).lower()
    if layer not in _TBB_CANDIDATES:
        return "user's choice"
    path = wheel_tbb()
    if path is not None:
        try:
            ctypes.CDLL(str(path), mode=os.RTLD_GLOBAL)
            return "tbb wheel preloaded"
        except OSError:
            pass
    if layer == "default" and "NUMBA_THREADING_LAYER_PRIORITY" not in os.environ:
        numba.config.THREADING_LAYER_PRIORITY = ["omp", "tbb", "workqueue"]
        return "omp first"
    return "user's choice"


class _DlInfo(ctypes.Structure):
    _fields_ = [("dli_fname", ctypes.c_char_p), ("dli_fbase", ctypes.c_void_p),
                ("dli_sname", ctypes.c_char_p), ("dli_saddr", ctypes.c_void_p)]


def tbb_in_use() -> tuple[str, str]:
    """(path, version) of the TBB library that Numba's ``tbbpool`` is bound to, or ('', '')
    when the TBB layer is not loaded (Linux and glibc; elsewhere ('', ''))."""
    import sys

    tbbpool = sys.modules.get("numba.np.ufunc.tbbpool")
    if tbbpool is None:
        return "", ""
    try:
        version = ctypes.CDLL(tbbpool.__file__).TBB_runtime_version  # found where tbbpool binds
        version.restype = ctypes.c_char_p
        info = _DlInfo()
        dladdr = ctypes.CDLL(None).dladdr
        dladdr.argtypes = [ctypes.c_void_p, ctypes.POINTER(_DlInfo)]
        if not dladdr(ctypes.cast(version, ctypes.c_void_p), ctypes.byref(info)):
            return "unknown", version().decode()
        return str(Path(info.dli_fname.decode()).resolve()), version().decode()
    except (OSError, AttributeError):
        return "unknown", "unknown"


def report() -> dict:
    """The threading layer in use (``"not launched"`` before the first parallel loop) and the
    TBB library it runs on, for the provenance of results."""
    try:
        layer = numba.threading_layer()
    except ValueError:
        layer = "not launched"
    path, version = tbb_in_use()
    return dict(threading_layer=layer, tbb_library=path, tbb_version=version)

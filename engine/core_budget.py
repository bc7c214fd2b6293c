"""A machine-wide budget of cores that every soilbin process running a time loop shares.

Two processes whose parallel loops each use all the cores (a test suite beside a campaign, two
paper campaigns) can slow each other beyond their share: at the end of every loop the threads
of one wait for a thread that the other process holds off its core. With the budget, each
time loop
(:meth:`~.simulation.Simulation.run`) first takes its share of the machine: it announces
itself by a lock file in a folder shared by every process of the user on this machine, counts
the live announcements of the others with their wishes, and runs on its max-min fair share of
the cores (at least one thread). The file stays between calls, unlocked; the share is taken
again at every call, so a process speeds up again as soon as the others end; the results do
not depend on it (the engine's results do not depend on the thread count). A file whose
process has ended is removed by the next process that looks.

The budget is opt-in: ``SOILBIN_CORE_BUDGET=on`` shares the cores this process may run on,
``SOILBIN_CORE_BUDGET=N`` shares N cores; unset, ``0`` or ``off`` leaves every loop on its own
thread count (with the wheel's TBB the layer's waits yield, and processes side by side stayed
within their fair share without it: ``benchmarks/results/sharing.jsonl``).
``SOILBIN_CORE_BUDGET_DIR`` moves the folder.
"""
import contextlib
import fcntl
import functools
import os
import tempfile
import threading
from pathlib import Path

ENV, ENV_DIR = "SOILBIN_CORE_BUDGET", "SOILBIN_CORE_BUDGET_DIR"


def machine_cores() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except (AttributeError, OSError):
        return os.cpu_count() or 1


def budget_cores() -> int:
    """Cores to share (0: no budget), from ``SOILBIN_CORE_BUDGET``."""
    value = os.environ.get(ENV, "").strip().lower()
    if value in ("on", "yes", "true"):
        return machine_cores()
    if value in ("", "0", "off", "no", "false"):
        return 0
    try:
        return max(0, int(value))
    except ValueError:
        raise ValueError(f"{ENV}={value!r}: allowed: a number of cores, 0 or off") from None


def folder() -> Path:
    """The shared folder of the announcements (``SOILBIN_CORE_BUDGET_DIR``, else one per user
    in ``/dev/shm`` or the temporary folder)."""
    return _folder(os.environ.get(ENV_DIR, ""))


@functools.lru_cache(maxsize=8)
def _folder(base):
    if base:
        return Path(base)
    shm = Path("/dev/shm")
    root = shm if shm.is_dir() and os.access(shm, os.W_OK) else Path(tempfile.gettempdir())
    return root / f"soilbin-cores-{os.getuid() if hasattr(os, 'getuid') else 'user'}"


def fair_shares(cores, wants):
    """Max-min fair split of ``cores`` over processes wanting ``wants`` threads each: nobody
    gets more than it wants, the rest is shared evenly, everybody gets at least one."""
    shares = [0] * len(wants)
    left = cores
    order = sorted(range(len(wants)), key=lambda i: (wants[i], i))  # ties: in list order
    for k, i in enumerate(order):
        shares[i] = max(1, min(wants[i], left // (len(wants) - k)))
        left -= shares[i]
    return shares


def _alive(pid):
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except OSError:  # another user's process: alive
        return True
    return True


def _holders(where, mine, wanted):
    """(name, wish) of every holder inside a time loop, this one included, in the order of
    their names (the same order in every process, so that their shares add up). A file
    nobody holds belongs to a process between two loops, or to one that ended: then it is
    removed."""
    holders = []
    with os.scandir(where) as entries:
        names = sorted(e.name for e in entries if e.name.endswith(".lock"))
    for entry in names:
        if entry == mine:
            holders.append((mine, wanted))
            continue
        try:
            fd = os.open(where / entry, os.O_RDONLY)
        except OSError:
            continue
        try:
            fcntl.flock(fd, fcntl.LOCK_SH | fcntl.LOCK_NB)
        except BlockingIOError:  # held: its process is inside a time loop
            holders.append((entry, int(entry[:-5].rsplit("-w", 1)[1])))
            continue
        finally:
            os.close(fd)
        if not _alive(int(entry.split("-", 1)[0])):
            with contextlib.suppress(OSError):
                (where / entry).unlink()
    return holders


_OWN = {}  # (folder, thread id, wish) -> (name, fd, pid) of this process's announcements


def _announcement(where, wanted):
    """This thread's lock file for ``wanted`` threads (made once, kept between loops)."""
    key = (where, threading.get_ident(), wanted)
    own = _OWN.get(key)
    if own is not None and own[2] == os.getpid():  # not a file inherited through fork
        return own[0], own[1]
    name = f"{os.getpid()}-{threading.get_ident()}-w{wanted}.lock"
    where.mkdir(mode=0o700, exist_ok=True)
    fd = os.open(where / name, os.O_RDWR | os.O_CREAT, 0o600)
    _OWN[key] = (name, fd, os.getpid())
    return name, fd


@contextlib.contextmanager
def share(wanted):
    """Context yielding the number of threads to run on (``wanted`` when there is no budget
    or the folder cannot be used); the announcement is withdrawn on exit."""
    cores = budget_cores()
    wanted = max(1, int(wanted))
    if cores == 0:
        yield wanted
        return
    where = folder()
    try:
        name, fd = _announcement(where, wanted)
        fcntl.flock(fd, fcntl.LOCK_EX)
    except OSError:
        yield wanted
        return
    try:
        holders = _holders(where, name, wanted)
        shares = fair_shares(cores, [w for _, w in holders])
        yield next((s for (n, _), s in zip(holders, shares) if n == name), 1)
    finally:
        fcntl.flock(fd, fcntl.LOCK_UN)

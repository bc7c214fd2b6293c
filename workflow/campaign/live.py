"""Live progress of the runs in flight: a small JSON record per run, written by the process
that runs it and read by the campaign display and ``soilbin status``.

A record holds the run's label, the process id and host, the fraction of the travel done, the
engine's steps per second and the estimated seconds left (from the rate since the process
took up the run); it is replaced atomically at most every :data:`WRITE_EVERY` seconds and
removed when the run ends, finished or failed.
"""
import json
import os
import socket
import time
from pathlib import Path

from .storage import write_text_atomic

WRITE_EVERY = 1.0  # s of wall time between two writes of a record
STALE_AFTER = 120.0  # s: a record older than this belongs to a run that no longer runs


class RunProgress:
    """The record ``path`` of the run ``label``: call it with ``(fraction, steps)`` after
    each sample of the pass (fraction of the travel done, engine steps done)."""

    def __init__(self, path, label):
        self.path, self.label = Path(path), label
        self.start = self.last = None
        self.first = (0.0, 0)

    def __call__(self, fraction, steps):
        now = time.time()
        if self.start is None:
            self.start, self.first = now, (fraction, steps)
        if self.last is not None and now - self.last < WRITE_EVERY and fraction < 1.0:
            return
        self.last = now
        elapsed = now - self.start
        done = fraction - self.first[0]
        rate = (steps - self.first[1]) / elapsed if elapsed > 0 else float("nan")
        eta = elapsed * (1.0 - fraction) / done if done > 0 else float("nan")
        record = dict(run=self.label, pid=os.getpid(), host=socket.gethostname(),
                      fraction=float(fraction), steps=int(steps), steps_per_second=rate,
                      eta_seconds=eta, updated=now)
        write_text_atomic(self.path, json.dumps(record))

    def remove(self):
        self.path.unlink(missing_ok=True)


def read_progress(path, now=None):
    """The record at ``path`` as a dict, or None when there is none, it is unreadable or
    stale (not updated for :data:`STALE_AFTER` s, or its process is gone on this host)."""
    try:
        record = json.loads(Path(path).read_text())
        fresh = (now or time.time()) - float(record["updated"]) < STALE_AFTER
    except (OSError, ValueError, KeyError, TypeError):
        return None
    if not fresh:
        return None
    if record.get("host") == socket.gethostname():
        try:
            os.kill(int(record["pid"]), 0)
        except ProcessLookupError:
            return None
        except (PermissionError, ValueError, KeyError):
            pass
    return record


def describe(record):
    """One line: ``43 % of the travel, 1.2e+06 steps/s, 1 min 20 s left``."""
    eta = record.get("eta_seconds")
    left = "time left unknown" if eta is None or eta != eta else f"{duration(eta)} left"
    return (f"{100 * record['fraction']:.0f} % of the travel, "
            f"{record['steps_per_second']:.3g} steps/s, {left}")


def duration(seconds):
    """``seconds`` as ``42 s``, ``3 min 5 s`` or ``2 h 10 min``."""
    seconds = int(round(seconds))
    if seconds < 60:
        return f"{seconds} s"
    minutes, seconds = divmod(seconds, 60)
    if minutes < 60:
        return f"{minutes} min {seconds} s"
    hours, minutes = divmod(minutes, 60)
    return f"{hours} h {minutes} min"

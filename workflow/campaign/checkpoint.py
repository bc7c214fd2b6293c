"""Checkpoints of a pass in progress: the whole state, so that a killed pass resumes exactly.

A checkpoint is one ``.npz`` file beside the run file: the engine's scene (bodies, contacts
with their history, counters and clock, :func:`~soilbin.engine.snapshot.save_scene`), the
cumulative energy terms of the simulation, the pass's own record so far (series, frames, the
reference positions, :class:`~..scenario.tool_pass.PassLog`) and the settled bed's record,
under the run's identity. The pass draws no random numbers, so no
random state is stored. A resumed pass computes the same steps on the same arrays as an
uninterrupted one and its run file is identical in every array. A checkpoint is written every
``every`` seconds of wall time (0: after every sample) and at the next sample after SIGTERM,
then the process ends as SIGTERM would have ended it (also when the pass ends or fails
before that sample). A checkpoint that cannot be written (a full disk) is reported and the
pass goes on.
"""
import logging
import signal
import threading
import time
import zipfile
from pathlib import Path

import numpy as np

from soilbin.engine.snapshot import SnapshotFormatError, load_scene, save_scene

log = logging.getLogger("soilbin.checkpoint")


class Checkpoint:
    """The checkpoint file ``path`` of the run ``identity`` (its run id), written every
    ``every`` [s] of wall time; ``keep`` ({name: str or array}) is written with every
    checkpoint and read back with it (the settled bed's record)."""

    def __init__(self, path, identity, every=60.0, keep=None):
        self.path = Path(path)
        self.identity = str(identity)
        self.every = float(every)
        self.keep = dict(keep or {})
        self.last = time.monotonic()
        self.terminated = False
        self._previous = None

    def load(self):
        """``(scene, state)`` of the checkpoint, or None when there is none or it is refused
        (unreadable, or of another run): a refused file is reported and removed."""
        if not self.path.exists():
            return None
        try:
            scene, meta = load_scene(self.path)
            found = str(meta.get("identity", ""))
            if found != self.identity:
                raise ValueError(f"it belongs to run {found or '(none)'}, not {self.identity}")
            state = {k[6:]: np.asarray(v) for k, v in meta.items() if k.startswith("state.")}
        except (OSError, ValueError, KeyError, EOFError, zipfile.BadZipFile,
                SnapshotFormatError) as e:
            log.warning("checkpoint %s refused (%s): the pass starts over", self.path, e)
            self.remove()
            return None
        log.info("resuming the pass from %s (%d samples done)", self.path,
                 len(state.get("series.time", ())))
        return scene, state

    def due(self):
        """Whether a checkpoint should be written now (time's up, or SIGTERM arrived)."""
        return self.terminated or time.monotonic() - self.last >= self.every

    def save(self, scene, state):
        """Write the checkpoint atomically: ``scene`` and ``state`` (``{name: array}``); ends
        the process after a SIGTERM."""
        try:
            save_scene(self.path, scene, identity=self.identity,
                       **{f"state.{k}": v for k, v in {**self.keep, **state}.items()})
        except OSError as e:
            log.warning("checkpoint %s not written (%s): the pass goes on", self.path, e)
            for tmp in self.path.parent.glob(f".{self.path.name}.*.tmp"):
                tmp.unlink(missing_ok=True)
        self.last = time.monotonic()
        if self.terminated:
            self.release()

    def remove(self):
        self.path.unlink(missing_ok=True)

    def watch(self):
        """Catch SIGTERM until :meth:`release` (main thread only: elsewhere signals go to the
        main thread, and the checkpoints on the clock still apply)."""
        if threading.current_thread() is threading.main_thread():
            self._previous = signal.signal(signal.SIGTERM, self._on_sigterm)

    def release(self):
        """Restore the SIGTERM handler; a SIGTERM caught meanwhile is delivered now."""
        if self._previous is not None:
            signal.signal(signal.SIGTERM, self._previous)
            self._previous = None
            if self.terminated:
                self.terminated = False
                signal.raise_signal(signal.SIGTERM)

    def _on_sigterm(self, signum, frame):
        self.terminated = True

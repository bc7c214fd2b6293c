"""The progress display of campaign-like executions, and the job count of --jobs."""
import threading

from tqdm import tqdm

from .executor import FAILED
from .live import read_progress

POLL_EVERY = 1.0  # s between two readings of the runs' live progress records


class Progress:
    """A tqdm bar per phase of a campaign (beds, runs) that shows failures as they happen.

    In a phase given the live progress records of its runs (``watch``), the bar also moves
    within runs: it shows the finished runs plus the fractions done of those in flight, so
    its rate and time left follow the engine, not whole runs.
    """

    disable = False  # no bars (the command line's -q)

    def __init__(self):
        self.bar = None
        self.failures = []
        self.finished = 0
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._poller = None

    def phase(self, name, n, watch=()):
        self.close()
        self.finished = 0
        self.bar = tqdm(total=n, desc=name, unit="run" if name == "runs" else "bed",
                        disable=self.disable)
        if watch:
            self._stop.clear()
            self._poller = threading.Thread(target=self._poll, args=(list(watch),), daemon=True)
            self._poller.start()

    def outcome(self, outcome):
        if outcome is not None and outcome.status == FAILED:
            self.failures.append(outcome)
            tqdm.write(f"FAILED {outcome.label}: {outcome.reason}")
        with self._lock:
            self.finished += 1
            self._show(0.0)
            self.bar.set_postfix(failed=len(self.failures))

    def _show(self, in_flight):
        self.bar.n = round(min(self.bar.total, self.finished + in_flight), 2)
        self.bar.refresh()

    def _poll(self, paths):
        while not self._stop.wait(POLL_EVERY):
            records = [r for r in map(read_progress, paths) if r is not None]
            with self._lock:
                if self.bar is not None:
                    self._show(sum(r["fraction"] for r in records if r["fraction"] < 1.0))

    def close(self):
        self._stop.set()
        if self._poller is not None:
            self._poller.join()
            self._poller = None
        if self.bar is not None:
            self.bar.close()
            self.bar = None


def job_count(jobs, scheduler=None):
    """Parallel runs for ``--jobs``: the count given; -1 for all Dask workers; None (not given
    or < 0, on this machine) lets :func:`~.campaign.execute_campaign` choose by bed size."""
    if jobs == 0:
        raise ValueError("--jobs: 0; allowed: a positive count, or -1 for all cores/workers")
    if jobs is None or jobs < 0:
        return -1 if scheduler else None
    return jobs

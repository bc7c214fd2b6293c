"""The progress display of campaign-like executions, and the job count of --jobs."""

from tqdm import tqdm

from .executor import FAILED


class Progress:
    """A tqdm bar per phase of a campaign (beds, runs) that shows failures as they happen."""

    def __init__(self):
        self.bar = None
        self.failures = []

    def phase(self, name, n):
        self.close()
        self.bar = tqdm(total=n, desc=name, unit="run" if name == "runs" else "bed")

    def outcome(self, outcome):
        if outcome is not None and outcome.status == FAILED:
            self.failures.append(outcome)
            tqdm.write(f"FAILED {outcome.label}: {outcome.reason}")
        self.bar.update(1)
        self.bar.set_postfix(failed=len(self.failures))

    def close(self):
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

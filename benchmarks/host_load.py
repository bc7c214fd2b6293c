"""How much CPU time the hypervisor took from this machine while a benchmark ran.

On a virtual machine, "steal" is the time the host gave this machine's virtual CPUs to
others: a run that suffers it is slower for reasons outside the code (a 2-thread run waits at
every parallel loop for the thread that is not running). The benchmarks print it beside their
timings, so that runs in a spell of steal can be told apart from slow code.
"""
from pathlib import Path

PROC_STAT = Path("/proc/stat")
STEAL = 7  # column of the "cpu" line: user nice system idle iowait irq softirq steal ...


def cpu_ticks():
    """The machine's "cpu" counters of ``/proc/stat`` (clock ticks since boot), or None
    where there is none (not Linux)."""
    try:
        fields = PROC_STAT.read_text().split("\n", 1)[0].split()
    except OSError:
        return None
    return [int(x) for x in fields[1:]] if fields and fields[0] == "cpu" else None


class StealMeter:
    """Context manager: ``percent`` is the share of all CPU ticks [%] that were stolen while
    the block ran (None where ``/proc/stat`` is missing or no tick passed)."""

    def __enter__(self):
        self._start = cpu_ticks()
        self.percent = None
        return self

    def __exit__(self, *exc):
        end = cpu_ticks()
        if self._start is not None and end is not None:
            delta = [b - a for a, b in zip(self._start, end)]
            total = sum(delta[:STEAL + 1])  # guest time is also counted in user and nice
            if total > 0:
                self.percent = round(100.0 * delta[STEAL] / total, 1)
        return False

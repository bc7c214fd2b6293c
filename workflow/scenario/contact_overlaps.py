"""How deep the contacts of a tool pass went: overlap statistics relative to the smaller radius.

The engine gives the overlap of every active contact over the smaller radius of its two
spheres (a sphere's own radius against the tool): ``Fn / (kn min(Ra, Rb))``
(:meth:`~soilbin.engine.simulation.Simulation.relative_overlaps`). A pass samples them at the
end of every recording interval inside the steady window and pools the samples of each kind
of contact (soil-soil: sphere pairs of different clumps; soil-tool) in a histogram of
:data:`BIN_WIDTH` bins, so that the percentiles of a paper-scale pass need no list of every
overlap it saw: the mean and the maximum are exact, a percentile is exact to one bin width.
Contacts in compression count (a bonded pair held in tension has no overlap).

A 95th percentile above :data:`SOFT_LIMIT` is the soft-contact regime: the force chains carry
the load through overlaps that are a sizeable part of a particle, so the packing in front of
the tool is compressed by the springs rather than rearranged, and the draught depends on the
contact stiffness (Young's modulus) and, through the overlaps a faster tool drives, on speed,
instead of being a property of the soil.
"""
import numpy as np

BIN_WIDTH = 1e-4  # relative overlap per histogram bin
N_BINS = 10_000  # bins over [0, 1); one more holds the overlaps beyond the radius
SOFT_LIMIT = 0.10  # 95th percentile above this: the soft-contact regime
KINDS = ("soil", "tool")  # soil-soil and soil-tool contacts


class OverlapHistogram:
    """Pooled relative overlaps (dimensionless) of one kind of contact."""

    def __init__(self):
        self.counts = np.zeros(N_BINS + 1, np.int64)
        self.total = 0.0
        self.n = 0
        self.largest = np.nan

    def add(self, relative):
        """Pool the relative overlaps ``relative`` (m,) of one sample (negatives are left out)."""
        r = np.asarray(relative, float)
        r = r[r >= 0.0]
        if not r.size:
            return
        bins = np.minimum((r / BIN_WIDTH).astype(np.int64), N_BINS)
        self.counts += np.bincount(bins, minlength=N_BINS + 1)
        self.total += float(r.sum())
        self.n += int(r.size)
        self.largest = float(np.fmax(self.largest, r.max()))  # fmax passes over the NaN

    def mean(self):
        return self.total / self.n if self.n else np.nan

    def percentile(self, q):
        """The ``q``-th percentile (0..100), interpolated inside its bin: within one bin width
        of every sample quantile that falls in that bin; NaN when empty."""
        if not self.n:
            return np.nan
        cumulative = np.cumsum(self.counts)
        target = q / 100.0 * self.n
        i = int(np.searchsorted(cumulative, target, side="left"))
        i = min(i, N_BINS)
        below = cumulative[i - 1] if i else 0
        low = i * BIN_WIDTH
        high = self.largest if i == N_BINS else (i + 1) * BIN_WIDTH
        fraction = (target - below) / self.counts[i] if self.counts[i] else 0.0
        return float(min(low + fraction * (high - low), self.largest))

    def summary(self, kind):
        """Run-file attributes ``overlap_<kind>_{mean,p95,max,n}``."""
        return {f"overlap_{kind}_mean": self.mean(), f"overlap_{kind}_p95": self.percentile(95.0),
                f"overlap_{kind}_max": self.largest, f"overlap_{kind}_n": self.n}


def sample_p95(relative):
    """95th percentile of one sample's relative overlaps in compression; NaN without any."""
    r = np.asarray(relative, float)
    r = r[r >= 0.0]
    return float(np.percentile(r, 95.0)) if r.size else np.nan

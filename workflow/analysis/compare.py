"""Two campaign datasets compared condition by condition: a regression gate for CI sweeps.

For every condition (tool, speed, model) of the baseline ``A``, the difference of the mean
draughts ``d = B - A`` [N] is set against its standard error and against the baseline's
level. When both ran the condition on the same K >= 2 beds (the same seeds: a rerun, or the
same campaign after a change of code) the beds' own differences ``B_r - A_r`` give it,
``se = sd(B_r - A_r) / sqrt(K)``: the realisation of the beds cancels, as it should, and a
rerun that changed nothing has ``se = 0``; otherwise the two means are independent estimates
and ``se = sqrt(se_A^2 + se_B^2)`` of their ``draught_se``. A
condition *differs* when ``|d|`` exceeds both ``rtol |A|`` and ``sigma se``; a condition of A
that B lacks or did not finish differs too; conditions A did not finish (a campaign of a
subset of the matrix) are not compared. With ``rtol = sigma = 0`` any difference counts
(a bit-identical rerun is expected).
"""
from dataclasses import dataclass

import numpy as np
import pandas as pd
import xarray as xr

CONDITION = ("tool", "speed", "model")


@dataclass
class Comparison:
    """The table of a comparison (one row per condition of the baseline) and its verdict."""

    table: pd.DataFrame
    rtol: float
    sigma: float
    skipped: int = 0  # conditions of the matrix the baseline did not finish (not compared)

    @property
    def differs(self):
        return bool(self.table["differs"].any())

    def text(self):
        t = self.table
        lines = [f"{'tool':8s} {'speed':>5s} {'model':10s} {'A [N]':>16s} {'B [N]':>16s} "
                 f"{'B - A [N]':>20s} {'z':>7s}  verdict"]
        for _, r in t.iterrows():
            z = ">1000" if r.z > 1000 else f"{r.z:.2f}"
            how = " (same beds)" if r.get("paired") is True else ""
            lines.append(f"{r.tool:8s} {r.speed:5g} {r.model:10s} "
                         f"{r.a:8.2f} +- {r.a_se:5.2f} {r.b:8.2f} +- {r.b_se:5.2f} "
                         f"{r['diff']:9.3f} +- {r.se:7.3f} {z:>7s}  {r.verdict}{how}")
        n = int(t["differs"].sum())
        lines.append(f"{n} of {len(t)} conditions differ beyond rtol {self.rtol:g} and "
                     f"{self.sigma:g} standard errors" if n else
                     f"all {len(t)} conditions agree within rtol {self.rtol:g} or "
                     f"{self.sigma:g} standard errors")
        if self.skipped:
            lines[-1] += f" ({self.skipped} conditions of the matrix not in the baseline)"
        return "\n".join(lines)


def _conditions(ds):
    """``DataFrame`` indexed by (tool, speed, model) with the mean draught and its standard
    error [N]."""
    frame = ds[["draught_mean", "draught_se"]].to_dataframe()
    return frame.reorder_levels(list(CONDITION))


def _bed_differences(a, b, key):
    """``B_r - A_r`` [N] (K,) of the condition ``key`` when both campaigns ran it on the same
    K >= 2 seeds, all finished; else None."""
    if not all("draught_mean_replicate" in d and "replicate_seed" in d for d in (a, b)):
        return None
    at = dict(zip(CONDITION, key))
    try:
        seeds_a, seeds_b = a.replicate_seed.sel(at).values, b.replicate_seed.sel(at).values
        d = (b.draught_mean_replicate.sel(at).values - a.draught_mean_replicate.sel(at).values)
    except KeyError:
        return None
    if seeds_a.size < 2 or not np.array_equal(seeds_a, seeds_b) or not np.all(np.isfinite(d)):
        return None
    return d


def compare_campaigns(a: xr.Dataset, b: xr.Dataset, rtol=0.0, sigma=2.0) -> Comparison:
    """Compare campaign ``b`` with the baseline ``a`` (see the module docstring)."""
    if rtol < 0 or sigma < 0:
        raise ValueError(f"rtol {rtol}, sigma {sigma}: allowed values are >= 0")
    left, right = _conditions(a), _conditions(b)
    rows, skipped = [], 0
    for key, base in left.iterrows():
        row = dict(zip(CONDITION, key), a=base.draught_mean, a_se=base.draught_se)
        other = right.loc[key] if key in right.index else None
        if not np.isfinite(base.draught_mean):
            skipped += 1  # not in the baseline (a campaign of a subset of the matrix)
            continue
        if other is None or not np.isfinite(other.draught_mean):
            row.update(b=np.nan, b_se=np.nan, diff=np.nan, se=np.nan, z=np.nan, differs=True,
                       verdict="missing in B" if other is None else "not finished in B")
            rows.append(row)
            continue
        diff = float(other.draught_mean - base.draught_mean)
        beds = _bed_differences(a, b, key)
        if beds is not None:
            se = float(np.std(beds, ddof=1) / np.sqrt(len(beds)))
        else:
            se = float(np.hypot(base.draught_se, other.draught_se))
        z = abs(diff) / se if se > 0 else (0.0 if diff == 0 else np.inf)
        differs = abs(diff) > rtol * abs(base.draught_mean) and abs(diff) > sigma * se
        if not np.isfinite(se):
            differs, z = abs(diff) > rtol * abs(base.draught_mean), np.nan  # no error known
        row.update(b=other.draught_mean, b_se=other.draught_se, diff=diff, se=se, z=z,
                   differs=bool(differs), paired=beds is not None,
                   verdict="DIFFERS" if differs else "ok")
        rows.append(row)
    if not rows:
        raise ValueError("the baseline has no finished condition to compare")
    return Comparison(pd.DataFrame(rows), float(rtol), float(sigma), skipped)

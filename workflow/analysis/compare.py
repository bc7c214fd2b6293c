"""Two campaign datasets compared condition by condition: a regression gate for CI sweeps.

For every condition (tool, speed, model) of the baseline ``A``, the difference of the mean
draughts ``d = B - A`` [N] is set against its standard error ``se = sqrt(se_A^2 + se_B^2)``
(the two means' ``draught_se``, independent estimates) and against the baseline's level. A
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
                 f"{'B - A [N]':>10s} {'z':>6s}  verdict"]
        for _, r in t.iterrows():
            lines.append(f"{r.tool:8s} {r.speed:5g} {r.model:10s} "
                         f"{r.a:8.2f} +- {r.a_se:5.2f} {r.b:8.2f} +- {r.b_se:5.2f} "
                         f"{r['diff']:10.3f} {r.z:6.2f}  {r.verdict}")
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
            row.update(b=np.nan, b_se=np.nan, diff=np.nan, z=np.nan, differs=True,
                       verdict="missing in B" if other is None else "not finished in B")
            rows.append(row)
            continue
        diff = float(other.draught_mean - base.draught_mean)
        se = float(np.hypot(np.nan_to_num(base.draught_se), np.nan_to_num(other.draught_se)))
        z = abs(diff) / se if se > 0 else (0.0 if diff == 0 else np.inf)
        differs = abs(diff) > rtol * abs(base.draught_mean) and abs(diff) > sigma * se
        row.update(b=other.draught_mean, b_se=other.draught_se, diff=diff, z=z,
                   differs=bool(differs), verdict="DIFFERS" if differs else "ok")
        rows.append(row)
    if not rows:
        raise ValueError("the baseline has no finished condition to compare")
    return Comparison(pd.DataFrame(rows), float(rtol), float(sigma), skipped)

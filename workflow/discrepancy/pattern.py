"""The study's own pattern: which mechanisms' signatures can produce it.

Table 2 of the study gives the signed error 100 (S - M) / M of its Yade model per tool, soil
model and speed. Its finding is a width x moisture pattern: in the wet soil the cohesive model
is near the measurement for the small and medium sweeps (+3 % and -2 % over the speeds) and
25-29 % below it for the large one, while the frictional model in the dry soil is above it by
up to 18 % for the small sweep and near it for the large one.

Read as residuals ``r = ln(S / M) = ln(1 + e / 100)`` on the conditions of a campaign (matched
by tool, speed and the soil model's contact law), each mechanism of the signature file is
moved to the value on its trust range that best removes them (least squares over the
conditions, on a grid of the signature curve: the study gives no uncertainties), and judged
by two numbers:

* ``r2``: the share of the table's sum of squares that the mechanism removes;
* ``contrast``: the part of the wet soil's width pattern it reproduces, the change it makes
  to ``ln S`` of the large sweep less the mean over the small and medium ones (cohesive model,
  mean over the speeds), over the contrast the table asks for (about +0.30: the large sweep
  must rise against the others): 1 reproduces it, 0 or less cannot. A uniform change (a
  bias, a friction angle that acts alike on every tool) has 0.

The least-squares value weighs every condition of the table, and a mechanism that helps
the large sweep but hurts the others stays near its campaign value there; so ``reachable``
is the largest contrast the mechanism makes anywhere on its trust range (and
``reachable_at`` where). A mechanism *can* produce the pattern when its reachable contrast is
at least :data:`CAN`, *partly* from :data:`PARTLY`, and *cannot* below.
"""
import numpy as np
import pandas as pd

from .causes import MECHANISMS
from .curves import curves, signature_conditions
from .evidence import GRID

SPEEDS = (0.5, 1.0, 2.0)
# signed relative errors [%] of Table 2 at 0.5, 1 and 2 m/s, by tool and contact law
TABLE_2 = {("small", "frict"): (17.52, 4.23, 15.92), ("small", "cohfrict"): (5.25, -2.70, 7.36),
           ("medium", "frict"): (14.30, 5.82, -1.73),
           ("medium", "cohfrict"): (-3.82, -5.82, 2.47),
           ("large", "frict"): (-1.75, -5.49, -2.84),
           ("large", "cohfrict"): (-24.65, -28.82, -24.59)}
WET = "cohfrict"
CAN, PARTLY = 0.5, 0.1


def table_residuals(conditions: pd.DataFrame, laws: dict) -> np.ndarray:
    """``ln(1 + e / 100)`` of Table 2 on ``conditions`` (columns tool, speed_m_s, model;
    ``laws`` {model: contact law}); NaN where the study has no such condition."""
    out = np.full(len(conditions), np.nan)
    for i, row in enumerate(conditions.itertuples()):
        errors = TABLE_2.get((row.tool, laws.get(row.model)))
        speed = [j for j, v in enumerate(SPEEDS) if abs(v - row.speed_m_s) < 1e-6]
        if errors is not None and speed:
            out[i] = np.log1p(errors[speed[0]] / 100.0)
    return out


def _contrast(change, conditions, laws):
    """ln S of the large sweep less the mean of the small and medium ones, in the wet soil
    (mean over the speeds); NaN without them."""
    wet = np.array([laws.get(m) == WET for m in conditions.model])
    means = {t: change[wet & (conditions.tool.to_numpy() == t)] for t in ("small", "medium",
                                                                         "large")}
    if any(len(v) == 0 for v in means.values()):
        return np.nan
    return float(means["large"].mean() - 0.5 * (means["small"].mean() + means["medium"].mean()))


def pattern_table(signatures, laws: dict) -> pd.DataFrame:
    """One row per mechanism of the signature file (see the module docstring): ``mechanism``,
    its least-squares ``value``, whether that is at an end of its trust range (``at_bound``),
    ``r2`` and ``contrast`` there (a share of the table's), the ``reachable`` contrast and
    where (``reachable_at``), and the ``verdict`` (can, partly, cannot). Raises
    ValueError when no condition of the signatures is one of the study's."""
    conditions = signature_conditions(signatures)
    r = table_residuals(conditions, laws)
    keep = np.isfinite(r)
    if not keep.any():
        raise ValueError("pattern: no condition of the signatures is one of the study's "
                         f"(tools {sorted({t for t, _ in TABLE_2})}, speeds {list(SPEEDS)})")
    conditions, r = conditions[keep].reset_index(drop=True), r[keep]
    target = _contrast(-r, conditions, laws)  # the change of ln S the table asks for
    found, _ = curves(signatures, conditions)
    rows = []
    for name, curve in found.items():
        grid = curve.grid(GRID)
        change, _ = curve.change(grid)
        sse = np.sum((r + change) ** 2, axis=1)
        k = int(np.argmin(sse))
        shares = np.array([_contrast(x, conditions, laws) for x in change]) / target
        j = int(np.nanargmax(shares))
        verdict = ("can" if shares[j] >= CAN else "partly" if shares[j] >= PARTLY
                   else "cannot")
        mech = MECHANISMS[name]
        rows.append(dict(mechanism=name, value=mech.from_unit(grid[k]),
                         at_bound=k in (0, len(grid) - 1), r2=1.0 - sse[k] / np.sum(r**2),
                         contrast=shares[k], reachable=shares[j],
                         reachable_at=mech.from_unit(grid[j]), verdict=verdict))
    return pd.DataFrame(rows).sort_values("reachable", ascending=False, ignore_index=True)


def pattern_summary() -> str:
    """What the pattern table shows, in plain words for the report."""
    return ("Table 2 of the study: in the wet soil the cohesive model is near the measurement "
            "for the small and medium sweeps and 25-29 % below it for the large one. Each "
            "mechanism is moved to the value on its signature's trust range that best "
            "removes the table's residuals ln(1 + e/100) on this campaign's conditions "
            "(least squares). *Contrast reproduced*: the change it then makes to ln S of "
            "the wet large sweep less the mean of the wet small and medium ones, over the "
            "table's own contrast (1: all of it; 0 or less: none; a uniform change has 0), "
            "at the least-squares value and at most anywhere on the trust range "
            f"(*reachable*); *can* from {CAN:g} reachable, *partly* from {PARTLY:g}, *cannot* "
            "below. *r2*: the share of the table's sum of squares it removes.")


def explain_pattern(table: pd.DataFrame) -> str:
    """The pattern table in words, one line per mechanism."""
    lines = ["The study's pattern (Table 2: the wet soil's large sweep 25-29 % low, the small "
             "and medium near): share of its wet width contrast each mechanism reproduces at "
             "its best value, and share of the table it removes (r2):"]
    for row in table.itertuples():
        lines.append(f"- {row.mechanism}: {row.verdict} (at most {row.reachable:+.2f} of the "
                     f"contrast, at {row.reachable_at:.4g}; least squares: {row.contrast:+.2f}"
                     f" and r2 {row.r2:.2f} at {row.value:.4g}"
                     + (", the end of its trust range)" if row.at_bound else ")"))
    return "\n".join(lines)

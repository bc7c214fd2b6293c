"""Synthetic measurements (``soilbin synth``, DESIGN 6.3).

The project has no published measured draughts for the study, so example and test data are
made here and say so in their own header. From a *truth* (a campaign, a variant of it with an
extension switched on, or the analytic model) the measured mean of every condition is::

    true_N = truth_N * exp(a * x_effect)   (workflow/discrepancy/effects.py; a = 0: no effect;
                                            for "offset", true_N = truth_N + a, a in N)
    replicate_i = true_N * (1 + cv * z_i),  z_i ~ N(0, 1),  i = 1..n
    draught_mean_N = mean(replicate), draught_std_N = std(replicate, ddof=1)

so the hidden effect and the replicate noise are known exactly; the seed makes it repeatable.
With ``vertical_cv`` the vertical force is measured too, from the truth's (the hidden effect
acts on the draught alone): ``vertical_i = truth_vertical_N + vertical_cv * true_N * w_i``,
``w_i ~ N(0, 1)`` (a dynamometer's error scales with the force it carries).
"""
import time

import numpy as np
import pandas as pd

from .effects import EFFECTS, TOOL_LEVEL, apply_effect
from ..analysis.measured import VERTICAL, write_measured

MEASURED_COLUMNS = ("tool", "width_m", "speed_m_s", "moisture_pct", "depth_m", "draught_mean_N",
                    "draught_std_N", "n")


def synthesize(truth: pd.DataFrame, effects=None, cv=0.10, n=5, seed=1, vertical_cv=None):
    """Measured-data rows from ``truth`` (condition columns and ``draught_mean_N`` [N], with
    ``vertical_mean_N`` [N] for ``vertical_cv``).

    ``effects`` maps hidden effects to their magnitudes (None: no effect). Returns a
    DataFrame with the measured-data columns (plus ``model``). ``cv`` is the replicate
    coefficient of variation, ``n`` >= 2 the replicates per condition; ``vertical_cv`` (None:
    not measured) the vertical force's error per replicate as a fraction of the draught.
    """
    effects = effects or {}
    levels = [f"{TOOL_LEVEL}{t}" for t in dict.fromkeys(truth["tool"])]
    unknown = [e for e in effects if e not in EFFECTS + tuple(levels)]
    if unknown:
        raise ValueError(f"effect: unknown {unknown}; allowed: {list(EFFECTS) + levels}")
    if not (cv >= 0 and n >= 2):
        raise ValueError(f"cv must be >= 0 and n >= 2 (got cv={cv}, n={n})")
    if truth["moisture_pct"].isna().any():
        raise ValueError("every model needs a moisture_pct in the experiments file to be measured")
    rng = np.random.default_rng(seed)
    true = truth["draught_mean_N"].to_numpy()
    for effect, magnitude in effects.items():
        true = apply_effect(true, truth, effect, magnitude)
    replicates = true[:, None] * (1.0 + cv * rng.standard_normal((len(true), n)))
    out = truth[["tool", "model", "width_m", "speed_m_s", "moisture_pct", "depth_m"]].copy()
    out["draught_mean_N"] = replicates.mean(axis=1)
    out["draught_std_N"] = replicates.std(axis=1, ddof=1)
    out["n"] = n
    if np.any(out.draught_mean_N <= 0):
        raise ValueError(f"cv = {cv} makes some measured means non-positive; allowed: a smaller cv")
    if vertical_cv is not None:
        if not vertical_cv > 0 or "vertical_mean_N" not in truth:
            raise ValueError(f"vertical cv {vertical_cv}: allowed: > 0, with a truth that has "
                             f"the vertical force (a campaign)")
        v = (truth["vertical_mean_N"].to_numpy()[:, None]
             + vertical_cv * true[:, None] * rng.standard_normal((len(true), n)))
        out["vertical_mean_N"] = v.mean(axis=1)
        out["vertical_std_N"] = v.std(axis=1, ddof=1)
    return out


def write_synthetic(rows: pd.DataFrame, path, source: str, effect, magnitude, cv, n, seed):
    """Write ``rows`` as a measured-data CSV whose header says how it was made."""
    metadata = dict(synthetic="true", generator="soilbin synth", source=source,
                    hidden_effect=effect, hidden_magnitude=f"{magnitude:g}",
                    replicate_cv=f"{cv:g}", replicates=str(n), seed=str(seed),
                    created=time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
                    note="not a measurement: made by the project to test and demonstrate "
                         "the analysis")
    vertical = [c for c in VERTICAL if c in rows.columns]
    if vertical:
        metadata["vertical_force"] = "the truth's, with a normal error per replicate"
    write_measured(rows[list(MEASURED_COLUMNS) + vertical], path, metadata)

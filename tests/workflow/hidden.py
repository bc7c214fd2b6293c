"""Effects hidden in synthetic measurements: the trials of the diagnose tests.

A truth table (the study's conditions with ``simulated_N`` and ``simulated_se_N``) is turned
into measured means by ``soilbin synth`` (:func:`.synth.synthesize`, the effect applied as
``apply_effect(S, conditions, effect, a)``) with n = 5 replicates at 10 % noise, so
``ln(S/M) = -a x``: the diagnosis should estimate -a.
"""
import numpy as np
import pandas as pd

from soilbin.workflow.discrepancy.diagnose import diagnose
from soilbin.workflow.discrepancy.effects import EFFECTS
from soilbin.workflow.discrepancy.synth import synthesize

DEPTH = 0.15  # m
CV, REPLICATES, TRIALS = 0.10, 5, 10
# |a| [ln per unit range of the factor] is drawn uniformly from [lo, 2 lo]: lo is the smallest
# |a| of the power curves (analytic truth; 200 trials per |a| at n = 5, a grid of 0.01 for
# scale and 0.025 for the other shapes up to 0.3, 0.1 for the speed shapes) at which the
# verdict is right in >= 95 % of trials; detection falls off fast below it (e.g. width: 0.90
# at 0.15, 0.47 at 0.1). The speed shapes need the largest effects: on three speed levels
# linear and quadratic differ only in their curvature (correlation 0.99): a speed effect of
# 0.2 is found in 99 % of trials, but a quarter of them name the wrong one of the two.
RANGES = dict(none=(0.0, 0.0), scale=(0.07, 0.14), speed_linear=(0.6, 1.2),
              speed_quadratic=(0.7, 1.4), width=(0.175, 0.35), moisture=(0.15, 0.3),
              width_x_moisture=(0.175, 0.35), speed_x_moisture=(0.35, 0.7),
              offset=(60.0, 120.0))


def measure(hidden, rng, conditions, n=REPLICATES):
    """Synthetic measurements of the truth ``conditions.simulated_N`` times the ``hidden``
    effects {name: a}: n replicates ~ true (1 + CV z), z ~ N(0, 1); their mean, sample std
    [N] and number (the seed drawn from ``rng``)."""
    truth = conditions.assign(draught_mean_N=conditions.simulated_N, depth_m=DEPTH)
    rows = synthesize(truth, hidden, CV, n, seed=int(rng.integers(2**31)))
    return conditions.assign(measured_N=rows.draught_mean_N.to_numpy(),
                             measured_std_N=rows.draught_std_N.to_numpy(),
                             measured_n=rows.n.to_numpy())


def named(verdict):
    """The verdict's effects as one string, e.g. "width" or "width+moisture" ("none")."""
    return "+".join(verdict["effect"]) or "none"


def run_trials(conditions):
    """{hidden effect: [(magnitude, Diagnosis)] * TRIALS}, seeded, |a| from RANGES."""
    out = {}
    for k, effect in enumerate(EFFECTS):
        rng = np.random.default_rng(2024 + k)
        out[effect] = []
        for seed in range(TRIALS):
            a = rng.uniform(*RANGES[effect]) * rng.choice((-1.0, 1.0))
            data = measure({} if effect == "none" else {effect: a}, rng, conditions)
            out[effect].append((a, diagnose(data, seed=seed)))
    return out


def confusion(trials):
    """Counts of the diagnosed (columns) against the hidden effect (rows)."""
    counts = pd.DataFrame([(hidden, named(d.verdict)) for hidden, runs in trials.items()
                           for _, d in runs], columns=["hidden", "diagnosed"])
    return pd.crosstab(counts.hidden, counts.diagnosed).reindex(list(EFFECTS))

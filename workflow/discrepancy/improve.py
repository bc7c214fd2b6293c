"""``soilbin improve``: the protocol of :mod:`.protocol` on DEM runs.

The campaign's runs against the measurement give the residuals; the signature file
(``soilbin signatures``) gives the surrogate. A candidate's calibrated values are verified by
re-running the whole campaign matrix as a variant with the mechanisms set (their overrides,
:meth:`.causes.Mechanism.overrides`; runs cached by run id like every run); a condition with
a run not done in the variant (failed) makes the candidate failed.
"""
import numpy as np
import pandas as pd

from ..analysis.conditions import diagnosis_input, matrix_conditions, simulated_from_campaign
from ..campaign.dataset import campaign_dataset
from ..campaign.executor import DONE, campaign_specs, execute_campaign, run_state
from .causes import MECHANISMS
from .protocol import N_CANDIDATES, assess, condition_keys


def mechanism_overrides(values, models):
    """The run overrides that set each mechanism of ``values`` {mechanism: value} in a
    campaign of ``models`` {name: contact law}."""
    out = {}
    for name, value in values.items():
        out.update(MECHANISMS[name].overrides(value, models))
    return out


def dem_model(exp, preset, results, widths, config_dir=".", jobs=1, threads=None,
              on_outcome=None, on_phase=None, where="experiments.yaml", keys=None,
              scheduler=None):
    """The model of the protocol: ``simulate({mechanism: value})`` runs the campaign variant
    and returns its draught per condition of ``keys`` [(tool, speed, model)] (columns
    ``simulated_N``, ``simulated_se_N``; NaN where a replicate's run is not done)."""
    models = {m: exp.models[m].law for m in exp.campaign.models}

    def simulate(values):
        specs = campaign_specs(exp, preset, where, mechanism_overrides(values, models))
        execute_campaign(specs, results, config_dir, jobs, threads, scheduler, on_outcome,
                         on_phase)
        bad = {(s.tool_name, round(s.speed, 6), s.model_name) for s in specs
               if run_state(s, results) != DONE}
        sim = simulated_from_campaign(campaign_dataset(specs, results),
                                      matrix_conditions(specs, widths))
        at = dict(zip(condition_keys(sim), sim.itertuples()))
        rows = [at.get(k) if k not in bad else None for k in keys]
        return pd.DataFrame(dict(
            simulated_N=[np.nan if r is None else r.draught_mean_N for r in rows],
            simulated_se_N=[np.nan if r is None else r.draught_se_N for r in rows]))

    return simulate


def improve(exp, preset, measured, signatures, results, widths, config_dir=".", jobs=1,
            threads=None, on_outcome=None, on_phase=None, where="experiments.yaml",
            extensions=None, n_candidates=N_CANDIDATES, seed=0, scheduler=None, lab=None):
    """The protocol on the campaign's runs against ``measured`` and the lab block ``lab``
    (:mod:`.lab_evidence`, or None): see :func:`.protocol.assess`; ``extensions`` (tuples of
    mechanism names, each calibrated jointly) replace the evidence's candidates."""
    base = campaign_specs(exp, preset, where)
    table = diagnosis_input(simulated_from_campaign(campaign_dataset(base, results),
                                                    matrix_conditions(base, widths)), measured)
    keys = condition_keys(table)
    simulate = dem_model(exp, preset, results, widths, config_dir, jobs, threads, on_outcome,
                         on_phase, where, keys, scheduler)
    return assess(table, signatures, simulate, extensions, n_candidates, seed=seed, lab=lab)

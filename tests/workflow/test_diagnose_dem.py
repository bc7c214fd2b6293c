"""soilbin diagnose on DEM-made truth: the trials of :mod:`hidden` with the paper campaign's
DEM draughts as the simulation (data/paper_dem_draught.csv: steady-window means and their
batch-means standard errors, 2-6 % of the mean, which the diagnosis must take into account).
The DEM's own scatter between conditions (the medium sweep pulls less at 1 m/s than at 0.5)
is common to the truth and the simulation here; what is tested is that the simulated
uncertainties do not mask the hidden effects nor make noise look like one. Run with ``-s`` to
see the confusion table.
"""
from pathlib import Path

import pandas as pd
import pytest

from soilbin.workflow.effects import EFFECTS

from hidden import REPLICATES, TRIALS, confusion, named, run_trials

DEM = pd.read_csv(Path(__file__).parent / "data" / "paper_dem_draught.csv", comment="#")


@pytest.fixture(scope="module")
def trials():
    return run_trials(DEM)


def test_dem_truth_has_the_study_matrix_and_its_uncertainties():
    assert len(DEM) == 18 and (DEM.simulated_se_N > 0).all()
    assert set(DEM.speed_m_s) == {0.5, 1.0, 2.0} and set(DEM.moisture_pct) == {2.0, 15.0}


def test_confusion_table_on_dem_truth(trials):
    table = confusion(trials)
    print(f"\nconfusion on DEM truth over {TRIALS} trials per hidden effect (n = {REPLICATES}):")
    print(table.to_string())
    assert table.sum(axis=1).eq(TRIALS).all()


@pytest.mark.parametrize("effect", EFFECTS)
def test_verdict_names_the_hidden_effect_in_9_of_10_on_dem_truth(trials, effect):
    verdicts = [named(d.verdict) for _, d in trials[effect]]
    assert verdicts.count(effect) >= 9, verdicts

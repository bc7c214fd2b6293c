"""The conditions of a campaign as tables: factors, simulated draught, analytic predictions.

Every table has one row per condition with columns ``tool``, ``model``, ``width_m`` [m],
``speed_m_s`` [m/s], ``moisture_pct`` [%], ``depth_m`` [m]; simulated tables add
``draught_mean_N``, ``draught_std_N`` and ``draught_se_N`` [N] (the standard error of the
mean; 0 for a deterministic model) and ``draught_common_var`` (the variance of ln of the mean
that every condition shares through the common replicate beds: :func:`common_bed_variance`).
"""
import math

import numpy as np
import pandas as pd

from .analytic import DRY_SAND, WET_SAND, predict_draught
from .measured import KEY_DECIMALS
from .relerror import check_depths, measured_conditions, measured_only
from ..scenario.tool_pass import tool_geometry, tool_width

CONDITION_COLUMNS = ("tool", "model", "width_m", "speed_m_s", "moisture_pct", "depth_m")


def tool_widths(exp, config_dir=".") -> dict:
    """Width [m] of every tool of ``exp``: the declared width, else the mesh's lateral extent."""
    widths = {}
    for name, tool in exp.tools.items():
        if tool.width is not None:
            widths[name] = float(tool.width)
        else:
            widths[name] = tool_width(tool_geometry(tool, config_dir)[0])
    return widths


def matrix_conditions(specs, widths) -> pd.DataFrame:
    """The factors of the conditions of the runs ``specs``, one row per condition (its first
    replicate; the model's moisture is NaN when not declared)."""
    rows = [dict(tool=s.tool_name, model=s.model_name, width_m=widths[s.tool_name],
                 speed_m_s=s.speed,
                 moisture_pct=math.nan if s.model.moisture_pct is None else s.model.moisture_pct,
                 depth_m=s.base.depth) for s in specs if s.replicate == 0]
    return pd.DataFrame(rows, columns=list(CONDITION_COLUMNS))


def simulated_from_campaign(ds, conditions: pd.DataFrame) -> pd.DataFrame:
    """``conditions`` with the campaign dataset's draught (rows of runs not done dropped),
    vertical force (NaN in a dataset without it), ``non_stationary`` flag (-1 unknown, 0
    steady, 1 not steady; -1 in a dataset without it) and the common bed variance of the
    conditions done on every bed."""
    out = conditions.copy()
    for column, var, missing in (
            ("draught_mean_N", "draught_mean", -1.0), ("draught_std_N", "draught_std", -1.0),
            ("draught_se_N", "draught_se", -1.0), ("draught_se_dof", "draught_se_dof", -1.0),
            ("non_stationary", "non_stationary", -1.0),
            ("vertical_mean_N", "vertical_mean", np.nan), ("vertical_se_N", "vertical_se", np.nan)):
        out[column] = [float(ds[var].sel(tool=r.tool, speed=r.speed_m_s, model=r.model))
                       if var in ds else missing for r in conditions.itertuples()]
    out["draught_common_var"] = 0.0
    if "draught_mean_replicate" in ds:
        beds = np.array([ds.draught_mean_replicate.sel(tool=r.tool, speed=r.speed_m_s,
                                                        model=r.model).to_numpy()
                         for r in conditions.itertuples()], float).reshape(len(conditions), -1)
        whole = np.all(np.isfinite(beds) & (beds > 0), axis=1)
        out["draught_common_var"] = common_bed_variance(np.log(beds[whole]))
    return out[np.isfinite(out.draught_mean_N)].reset_index(drop=True)


def common_bed_variance(ln_beds: np.ndarray) -> float:
    """The variance of ln of a K-bed mean draught that every condition shares, from ``ln_beds``
    (N, K): ln draught of N conditions on the same K beds. The two-way model ``ln S_ib = mu_i +
    a_b + e_ib`` (a bed effect a_b ~ N(0, tau^2) common to the conditions, e_ib independent) by
    the method of moments, ``tau^2 = max(0, (MS_beds - MS_error) / N)``; returns ``tau^2 / K``
    (0 with fewer than 2 beds or 2 conditions)."""
    n, k = ln_beds.shape
    if n < 2 or k < 2:
        return 0.0
    d = ln_beds - ln_beds.mean(axis=1, keepdims=True)
    bed = d.mean(axis=0)  # (K,) the beds' effects, less their mean
    ms_beds = n * np.sum(bed**2) / (k - 1)
    ms_error = np.sum((d - bed) ** 2) / ((n - 1) * (k - 1))
    return float(max(0.0, (ms_beds - ms_error) / n) / k)


def analytic_soil(model):
    """The analytic model's soil for a soil model: dry sand for the frictional law, wet sand
    (cohesive, heavier) for the cohesive law."""
    return WET_SAND if model.law == "cohfrict" else DRY_SAND


def analytic_from_conditions(conditions: pd.DataFrame, exp) -> pd.DataFrame:
    """``conditions`` with the McKyes-Ali draught of each (std NaN, se 0)."""
    out = conditions.copy()
    rake = {name: math.radians(getattr(t, "rake_angle_deg", 20.0)) for name, t in exp.tools.items()}
    out["draught_mean_N"] = [
        float(predict_draught(r.width_m, r.speed_m_s, r.depth_m, analytic_soil(exp.models[r.model]),
                              rake[r.tool])) for r in conditions.itertuples()]
    out["draught_std_N"] = math.nan  # a deterministic model has no scatter
    out["draught_se_N"] = 0.0
    return out


def diagnosis_input(simulated: pd.DataFrame, measured) -> pd.DataFrame:
    """The conditions found in both ``simulated`` (a table of this module) and ``measured``
    (a :class:`MeasuredData` with models), in the columns :func:`.diagnose.diagnose` takes.
    The rules are the relative-error table's: one measured row per tool, model and speed,
    measured at the simulated depth (ValueError naming the file and rows otherwise); the
    measured conditions without a simulation are :func:`measured_without_simulation`."""
    meas = measured_conditions(measured)
    check_depths(simulated, meas, measured.path)
    _check_scatter(meas, measured.path)
    s = simulated.assign(speed_key=simulated.speed_m_s.round(KEY_DECIMALS))
    joined = s.merge(meas.rename(columns={"speed_m_s": "speed_key"}),
                     on=["tool", "model", "speed_key"])
    return pd.DataFrame(dict(
        tool=joined.tool, model=joined.model, width_m=joined.width_m,
        speed_m_s=joined.speed_m_s, moisture_pct=joined.moisture_pct,
        simulated_N=joined.draught_mean_N, simulated_se_N=joined.draught_se_N.fillna(0.0),
        simulated_se_dof=joined.get("draught_se_dof", np.inf),
        simulated_non_stationary=joined.get("non_stationary", -1.0),
        simulated_common_var=joined.get("draught_common_var", 0.0),
        measured_N=joined.measured_N, measured_std_N=joined.measured_std_N,
        measured_n=joined.measured_n, measured_n_kind=joined.measured_n_kind,
        simulated_vertical_N=joined.get("vertical_mean_N", np.nan),
        simulated_vertical_se_N=joined.get("vertical_se_N", np.nan),
        measured_vertical_N=joined.get("measured_vertical_N", np.nan),
        measured_vertical_std_N=joined.get("measured_vertical_std_N", np.nan)))


def _check_scatter(meas, path):
    """The diagnosis weighs each condition by its replicates' scatter: refuse, naming the
    file's rows, a std of 0 or a single sample (the relative-error table does not need them)."""
    problems = [f"{path}: row {r.measured_row}, column 'draught_std_N': 0 N; the diagnosis "
                f"needs the replicates' scatter: allowed: > 0 N" for r in meas.itertuples()
                if not r.measured_std_N > 0]
    problems += [f"{path}: row {r.measured_row}, column 'n': {r.measured_n}; the diagnosis "
                 f"needs the replicates' scatter: allowed: n >= 2" for r in meas.itertuples()
                 if r.measured_n < 2]
    if problems:
        raise ValueError("\n".join(problems))


def measured_without_simulation(simulated: pd.DataFrame, measured) -> pd.DataFrame:
    """The measured conditions (rows of :func:`.relerror.measured_conditions`) that
    ``simulated`` lacks: they take no part in a comparison, and the verbs list them."""
    return measured_only(simulated.assign(speed_m_s=simulated.speed_m_s.round(KEY_DECIMALS)),
                         measured_conditions(measured))

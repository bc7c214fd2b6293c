"""Signatures of the catalogue's mechanisms: how each changes the simulated draught over the
conditions of a campaign, measured by DEM runs.

For a mechanism with parameter theta (on its search axis u: log10 theta for a log-scale
parameter, theta otherwise) the campaign is run at three points: its own value u0 and the two
levels of :meth:`.causes.Mechanism.levels` (one step to each side, or one and two steps to
one side where the campaign sits at a bound of what the mechanism can do). Every point runs
the whole matrix on the campaign's replicate beds, so that each bed seed gives one response
curve per condition (a mechanism that acts in the pass only, such as the tool's friction, is
then compared on the very same bed: common random numbers). Per condition i and bed k the
quadratic through the three ln S_ik gives the signature ``g_ik = d ln S / du`` at u0 and the
curvature; the signature is their mean over the beds with the standard error of that mean
(NaN with one bed). A mechanism that does not act on a soil model (the wet soil's adhesion)
leaves its runs as they were: they are the campaign's own runs, and its signature there is 0.

Runs are cached by run id like every run; the signature dataset (``signatures.nc`` beside
the campaign file) is rebuilt from them. Dataset (SI; u on the search axis): coordinates
``mechanism``, ``point`` (0..2, ascending u), ``condition`` (with ``tool``, ``model``,
``speed_m_s``, ``width_m``, ``moisture_pct``) and ``replicate``; variables ``value`` and
``u`` (mechanism, point), ``centre`` (mechanism: the point of the campaign's value),
``ln_draught`` and ``vertical`` [N] (mechanism, point, condition, replicate; NaN where a run
failed),
``signature``, ``signature_se`` and ``curvature`` (mechanism, condition).
"""
import json
import time
import warnings
from pathlib import Path

import numpy as np
import xarray as xr

from ..analysis.conditions import matrix_conditions
from ..campaign.config import get_path
from ..campaign.executor import DONE, campaign_specs, execute_campaign, run_state
from ..campaign.run import run_id, run_path
from ..campaign.storage import provenance, write_atomic
from .causes import MECHANISMS

FORMAT = 2  # of the signature file (2: the vertical force beside the draught)


def current_value(mechanism, specs):
    """The value the mechanism's parameter has in the runs ``specs`` (the first run of a soil
    model it acts on; an unset parameter has the mechanism's ``off`` value); None when no
    run is of a model it acts on or the value is not a number."""
    spec = next((s for s in specs if mechanism.acts_on(s.model.law)), None)
    if spec is None:
        return None
    try:
        value = get_path(spec.model_dump(), mechanism.parameter)
    except (KeyError, TypeError):  # a path inside an option that is off
        value = None
    value = mechanism.off if value is None else value
    return float(value) if isinstance(value, (int, float)) else None


def signature_points(mechanism, current):
    """``(values (3,), centre)``: the mechanism's values at the three points in ascending
    order on its search axis, and the index of ``current`` among them."""
    values = sorted((float(current),) + mechanism.levels(current), key=mechanism.to_unit)
    return values, values.index(float(current))


def point_overrides(exp, preset, names=None, where="experiments.yaml"):
    """``(base specs, {mechanism: (values, centre, [overrides of each point])})`` for the
    mechanisms ``names`` (default: the whole catalogue) in the campaign of ``exp``, the
    centre's overrides empty; a mechanism whose value cannot be read from the runs is left
    out."""
    base = campaign_specs(exp, preset, where)
    models = {m: exp.models[m].law for m in exp.campaign.models}
    out = {}
    for name in names or list(MECHANISMS):
        mech = MECHANISMS[name]
        current = current_value(mech, base)
        if current is None:
            continue
        values, centre = signature_points(mech, current)
        out[name] = (values, centre, [{} if i == centre else mech.overrides(v, models)
                                      for i, v in enumerate(values)])
    return base, out


def plan(exp, preset, names=None, where="experiments.yaml"):
    """``(base specs, {mechanism: (values, centre, [specs of each point])})`` for the
    mechanisms ``names`` (default: the whole catalogue) in the campaign of ``exp``; a
    mechanism whose value cannot be read from the runs is left out."""
    base, points = point_overrides(exp, preset, names, where)
    return base, {name: (values, centre, [
        base if i == centre else campaign_specs(exp, preset, where, o)
        for i, o in enumerate(overrides)]) for name, (values, centre, overrides) in points.items()}


def _forces(spec, results):
    """Steady-window mean draught and vertical force [N] of a done run, NaN otherwise."""
    if run_state(spec, results) != DONE:
        return np.nan, np.nan
    with xr.open_dataset(run_path(spec, results), engine="netcdf4") as ds:
        steady = ds.steady.values.astype(bool)
        return (float(ds.attrs["draught_mean"]),
                float(ds.vertical_force.values[steady].mean()))


def quadratic_slopes(u, y, at):
    """Slope and second derivative at ``at`` of the quadratic through the points ``u`` (..., 3)
    with values ``y`` (..., 3) (Lagrange form; ``u`` and ``at`` broadcast against ``y``), each
    of shape ``y.shape[:-1]``."""
    u = np.asarray(u, float)
    slope = np.zeros(y.shape[:-1])
    second = np.zeros(y.shape[:-1])
    for j in range(3):
        a, b = (u[..., k] for k in range(3) if k != j)
        denom = (u[..., j] - a) * (u[..., j] - b)
        slope = slope + y[..., j] * ((at - a) + (at - b)) / denom
        second = second + y[..., j] * 2.0 / denom
    return slope, second


def signature_dataset(exp, preset, results, widths, names=None, where="experiments.yaml"):
    """The signature dataset of the mechanisms ``names`` from the runs under ``results``
    (see the module docstring); runs not done are NaN."""
    base, plans = plan(exp, preset, names, where)
    conditions = matrix_conditions(base, widths)
    keys = list(zip(conditions.tool, conditions.speed_m_s, conditions.model))
    replicates = sorted({s.replicate for s in base})
    names = list(plans)
    shape = (len(names), 3, len(keys), len(replicates))
    ln_s, vertical = np.full(shape, np.nan), np.full(shape, np.nan)
    if not names:
        raise ValueError("signatures: no mechanism of the catalogue has a value in these runs")
    values, units, centres = np.zeros((len(names), 3)), np.zeros((len(names), 3)), []
    for m, name in enumerate(names):
        mech = MECHANISMS[name]
        vals, centre, point_specs = plans[name]
        values[m], units[m] = vals, [mech.to_unit(v) for v in vals]
        centres.append(centre)
        for p, specs in enumerate(point_specs):
            for s in specs:
                at = (m, p, keys.index((s.tool_name, s.speed, s.model_name)),
                      replicates.index(s.replicate))
                draught, vertical[at] = _forces(s, results)
                ln_s[at] = np.log(draught)
    at = units[np.arange(len(names)), centres][:, None, None]
    curves = np.moveaxis(ln_s, 1, -1)  # (mechanism, condition, replicate, point)
    # differences from the centre point: runs left as they were give a slope of exactly 0
    curves = curves - np.take_along_axis(curves, np.array(centres)[:, None, None, None], -1)
    slope, second = quadratic_slopes(units[:, None, None, :], curves, at)
    finite = np.isfinite(slope).sum(axis=-1)
    with np.errstate(invalid="ignore", divide="ignore"), warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # all beds failed: NaN
        g = np.nanmean(slope, axis=-1)
        se = np.where(finite >= 2, np.nanstd(slope, axis=-1, ddof=1) / np.sqrt(finite), np.nan)
        curvature = np.nanmean(second, axis=-1)
    condition = np.arange(len(keys))
    ds = xr.Dataset(
        dict(value=(("mechanism", "point"), values, dict(long_name="parameter value")),
             u=(("mechanism", "point"), units,
                dict(long_name="position on the search axis (log10 of a log-scale value)")),
             centre=(("mechanism",), np.array(centres, np.int64),
                     dict(long_name="point of the campaign's own value")),
             ln_draught=(("mechanism", "point", "condition", "replicate"), ln_s,
                         dict(long_name="ln of the steady-window mean draught [N]")),
             vertical=(("mechanism", "point", "condition", "replicate"), vertical,
                       dict(units="N", long_name="steady-window mean vertical force on the "
                                                 "tool (+ up)")),
             signature=(("mechanism", "condition"), g,
                        dict(long_name="d ln(draught) / du at the campaign's value, mean "
                                       "over the replicate beds")),
             signature_se=(("mechanism", "condition"), se,
                           dict(long_name="standard error of the signature (scatter between "
                                          "beds)")),
             curvature=(("mechanism", "condition"), curvature,
                        dict(long_name="d2 ln(draught) / du2, mean over the beds"))),
        coords=dict(mechanism=("mechanism", names), point=("point", np.arange(3)),
                    condition=("condition", condition),
                    tool=("condition", conditions.tool.to_numpy().astype(str)),
                    model=("condition", conditions.model.to_numpy().astype(str)),
                    speed_m_s=("condition", conditions.speed_m_s.to_numpy(float)),
                    width_m=("condition", conditions.width_m.to_numpy(float)),
                    moisture_pct=("condition", conditions.moisture_pct.to_numpy(float)),
                    replicate=("replicate", np.array(replicates, np.int64))))
    ds.attrs.update(provenance())
    ds.attrs.update(
        signatures_format=FORMAT, campaign=base[0].campaign, preset=preset,
        mechanisms=json.dumps({n: dict(parameter=MECHANISMS[n].parameter,
                                       keys=list(MECHANISMS[n].keys),
                                       log=MECHANISMS[n].log, lower=MECHANISMS[n].lower,
                                       upper=MECHANISMS[n].upper, step=MECHANISMS[n].step,
                                       cohesive_only=MECHANISMS[n].cohesive_only)
                               for n in names}, sort_keys=True),
        runs_done=int(np.isfinite(ln_s).sum()), runs_total=int(ln_s.size),
        history=f"{time.strftime('%Y-%m-%dT%H:%M:%SZ', time.gmtime())} soilbin signatures")
    return ds


def signature_file(results, exp, preset):
    """``results/<campaign>/<preset>/signatures.nc``."""
    return Path(results) / exp.name / preset / "signatures.nc"


def read_signatures(results, exp, preset):
    """The signature dataset of the campaign (loaded), or None when it was not made."""
    path = signature_file(results, exp, preset)
    if not path.is_file():
        return None
    with xr.open_dataset(path, engine="netcdf4") as ds:
        return ds.load()


def compute_signatures(exp, preset, results, widths, config_dir=".", jobs=1, threads=None,
                       names=None, on_outcome=None, on_phase=None, where="experiments.yaml",
                       scheduler=None):
    """Run what the signatures of ``names`` (default: the catalogue) lack, write the signature
    file atomically (with the mechanisms it held before, rebuilt from their cached runs) and
    return the dataset."""
    _, plans = plan(exp, preset, names, where)
    specs = {run_id(s): s for _, _, points in plans.values() for ss in points for s in ss}
    execute_campaign(list(specs.values()), results, config_dir, jobs, threads, scheduler,
                     on_outcome, on_phase)
    before = read_signatures(results, exp, preset)
    kept = [] if before is None else [n for n in before.mechanism.to_numpy().astype(str)
                                      if n in MECHANISMS and n not in plans]
    ds = signature_dataset(exp, preset, results, widths, list(plans) + kept, where)
    write_atomic(ds, signature_file(results, exp, preset))
    return ds

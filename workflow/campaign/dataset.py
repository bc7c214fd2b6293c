"""The campaign dataset: every run of a campaign in one netCDF, by condition (tool, speed,
model) and replicate bed.

Scalars per condition (draught statistics, forces, counts, costs, run id, status) are
variables on (tool, speed, model): the mean over the condition's replicate beds, NaN until
every replicate is done, with ``status`` saying why. With K >= 2 replicates the standard
error of the draught is the scatter of the K beds' steady means over sqrt(K) (K - 1 degrees
of freedom: it holds the bed's realisation noise and the noise within the runs); with one it
is the batch-means error of that run (BATCHES - 1 degrees of freedom), and the realisation
noise is unknown (the ``realisation_noise`` attribute says so). ``draught_se_dof`` holds the
degrees of freedom; ``*_replicate`` variables, ``replicate_status``, ``replicate_run_id`` and
``replicate_seed`` are per run, on (tool, speed, model, replicate). The
force series go on a common travel axis: sampling is fixed in time, so the travel between
samples differs with speed; every series is averaged into travel bins of the coarsest
spacing among the runs (each sample is itself an interval mean, so the bin mean is the mean
force over that stretch of travel). Bins a run did not reach are NaN. SI units.

Run validity (:mod:`..scenario.steady_window`, :mod:`..scenario.contact_overlaps`): per run
(``*_replicate``) the slope of draught against travel in the steady window, the ratio of its
last to its first third, the fitted change across it and the flag ``non_stationary_replicate``
(1: not steady, 0: steady, -1: not run), each on the run's own window; per condition the same
from the windows of all its beds, one slope with an intercept per bed (K (batches - 1) - 1
degrees of freedom), and the flag ``non_stationary`` by the same rule, which the diagnosis
reads. Overlaps: the replicates' mean of each run's mean and 95th percentile, the largest
maximum.
"""
import json
import time

import numpy as np
import xarray as xr

from ..scenario.steady_window import ALPHA, BATCHES, DRIFT_LIMIT, batch_mean_se, stationarity
from .executor import DONE, failure_reason, run_state
from .run import run_id, run_path
from .storage import provenance, write_atomic

SCALARS = dict(
    draught_mean=("N", "steady-window mean draught"),
    draught_std=("N", "steady-window standard deviation of the sampled draught"),
    draught_se=("N", "standard error of the steady-window mean (batch means)"),
    draught_n=("1", "samples in the steady window"),
    vertical_mean=("N", "steady-window mean vertical force on the tool (Fz)"),
    vertical_se=("N", "standard error of the steady-window mean vertical force (batch means)"),
    lateral_mean=("N", "steady-window mean lateral force on the tool (Fy)"),
    work_per_metre=("J m-1", "work done by the tool per metre of travel"),
    dissipated_per_metre=("J m-1", "energy dissipated per metre of travel (friction, bond "
                                   "rupture, erased springs, dashpots)"),
    energy_imbalance=("1", "relative imbalance of the pass's energy ledger"),
    bonds_created=("1", "cohesive bonds set before the pass"),
    bonds_broken=("1", "cohesive bonds broken during the pass"),
    removed_clumps=("1", "clumps removed at tool placement"),
    n_clumps=("1", "clumps in the bin during the pass"),
    steps=("1", "time steps of the pass"),
    dt=("s", "time step"),
    tool_width=("m", "tool width"),
    travel_total=("m", "tool travel of the pass"),
    steady_start=("m", "travel where the steady window starts"),
    steady_end=("m", "travel where the steady window ends"),
    run_wall_time=("s", "wall time of the run (settling included when it was not cached)"),
    **{f"overlap_{kind}_{stat}": ("1", f"{words} {what} contact overlap over the {radius} "
                                       "(steady window samples)")
       for kind, what, radius in (("soil", "soil-soil", "smaller radius"),
                                  ("tool", "soil-tool", "sphere's radius"))
       for stat, words in (("mean", "mean"), ("p95", "95th percentile of the"),
                           ("max", "largest"))},
)
FORMAT = 7  # of the campaign file; a file of another format is rebuilt (7: vertical_se)
REALISATION_UNKNOWN = ("unknown: one bed per condition, so the standard errors are of the "
                       "noise within each run only (set base.replicates, or --replicates, "
                       ">= 2 to measure the scatter between beds)")
# per-run stationarity attributes kept per replicate (:func:`..scenario.steady_window.stationarity`)
RUN_VALIDITY = ("draught_slope", "draught_thirds_ratio", "draught_window_change",
                "non_stationary")
FLAG = dict(flag_values=np.array([-1, 0, 1], np.int8),
            flag_meanings="unknown steady non_stationary")
SERIES = dict(draught=("N", "draught against travel (bin means)"),
              vertical_force=("N", "vertical force against travel (bin means)"),
              lateral_force=("N", "lateral force against travel (bin means)"))


def _bin_means(travel, values, edges):
    """Mean of ``values`` (n,) in travel bins ``edges`` (m+1,); NaN where a bin is empty."""
    idx = np.digitize(travel, edges) - 1
    ok = (idx >= 0) & (idx < len(edges) - 1)
    sums = np.bincount(idx[ok], values[ok], len(edges) - 1)
    counts = np.bincount(idx[ok], minlength=len(edges) - 1)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(counts > 0, sums / np.maximum(counts, 1), np.nan)


def _axes(specs):
    def unique(values):
        return list(dict.fromkeys(values))

    return (unique(s.tool_name for s in specs), unique(s.speed for s in specs),
            unique(s.model_name for s in specs), sorted(unique(s.replicate for s in specs)))


def _replicate_mean(per_run, done):
    """The mean over the replicate axis (last) of ``per_run`` where every replicate of the
    condition is done (``done``: bool, same shape), else NaN."""
    return np.where(done.all(axis=-1), per_run.mean(axis=-1), np.nan)


def _condition_status(states):
    """One condition's status from its replicates' (list of str): done when all are, else the
    first failure, else pending."""
    if all(x == DONE for x in states):
        return DONE
    return next((x for x in states if x.startswith("failed")), "pending")


def _flags(flagged, known):
    """The CF flag variable's values: 1 where ``flagged``, 0 where not, -1 where not ``known``
    (a run not done, or a window too short for the test)."""
    return np.where(known, np.asarray(flagged, bool).astype(np.int8), np.int8(-1)).astype(np.int8)


def _window(ds):
    """``(travel, draught)`` of a run file's steady window [m, N]."""
    steady = ds.steady.values.astype(bool)
    return ds.travel.values[steady], ds.draught.values[steady]


def _stationarity_variables(runs, per_run, done):
    """The stationarity variables of the campaign dataset, ``{name: (dims, values, attrs)}``:
    per replicate from the run files (``per_run``), per condition from the windows of all its
    beds (``runs``: index -> run dataset) with one common slope (module docstring)."""
    dims, bed = ("tool", "speed", "model"), ("tool", "speed", "model", "replicate")
    keys = ("draught_slope", "draught_slope_low", "draught_slope_high", "draught_slope_dof",
            "draught_thirds_ratio", "draught_window_change", "non_stationary")
    cond = {key: np.full(done.shape[:-1], np.nan) for key in keys}
    for at in np.ndindex(*done.shape[:-1]):
        if done[at].all():
            windows = [_window(runs[at + (r,)]) for r in range(done.shape[-1])]
            for key, value in stationarity(windows).items():
                if key in cond:
                    cond[key][at] = value
    level = f"{100 * (1 - ALPHA):g} %"
    rule = (f"1 where the slope's {level} interval excludes 0 and the fitted change across the "
            f"steady window exceeds {DRIFT_LIMIT:g} of the mean in magnitude")
    ratio_words = "mean draught of the last third of the steady window over the first third"
    change_words = ("fitted change of draught across the steady window over its mean (slope x "
                    "window length / mean), signed")
    complete = done.all(axis=-1)
    return dict(
        draught_slope=(dims, cond["draught_slope"], dict(units="N m-1", long_name=(
            "slope of draught against travel in the steady window: one line through the batch "
            "means of every replicate bed, an intercept per bed"))),
        draught_slope_low=(dims, cond["draught_slope_low"], dict(units="N m-1", long_name=(
            f"lower end of the slope's {level} interval (draught_slope_dof)"))),
        draught_slope_high=(dims, cond["draught_slope_high"], dict(units="N m-1", long_name=(
            f"upper end of the slope's {level} interval"))),
        draught_slope_dof=(dims, np.where(complete, cond["draught_slope_dof"], 0).astype(
            np.int64), dict(units="1", long_name=(
                "degrees of freedom of the slope's interval, replicates x (batches - 1) - 1"))),
        draught_thirds_ratio=(dims, cond["draught_thirds_ratio"], dict(
            units="1", long_name=f"{ratio_words} (means over the replicate beds)")),
        draught_window_change=(dims, cond["draught_window_change"], dict(
            units="1", long_name=change_words)),
        non_stationary=(dims, _flags(cond["non_stationary"] == 1,
                                     complete & np.isfinite(cond["draught_slope"])),
                        dict(long_name=f"steady window not steady: {rule}", **FLAG)),
        draught_slope_replicate=(bed, per_run["draught_slope"], dict(
            units="N m-1", long_name="slope of draught against travel, per replicate bed")),
        draught_thirds_ratio_replicate=(bed, per_run["draught_thirds_ratio"], dict(
            units="1", long_name=f"{ratio_words}, per replicate bed")),
        draught_window_change_replicate=(bed, per_run["draught_window_change"], dict(
            units="1", long_name=f"{change_words}, per replicate bed")),
        non_stationary_replicate=(bed, _flags(per_run["non_stationary"] == 1,
                                              done & np.isfinite(per_run["draught_slope"])), dict(
            long_name="steady window not steady (the run's own interval, batches - 2 degrees "
                      "of freedom), per replicate bed", **FLAG)),
    )


def campaign_dataset(specs, results, experiments_text="") -> xr.Dataset:
    """Gather the runs of ``specs`` under ``results`` into the campaign dataset: per run on
    (tool, speed, model, replicate), per condition on (tool, speed, model) (see the module
    docstring for how the replicates combine)."""
    tools, speeds, models, replicates = _axes(specs)
    shape = (len(tools), len(speeds), len(models), len(replicates))
    per_run = {k: np.full(shape, np.nan) for k in (*SCALARS, *RUN_VALIDITY)}
    status = np.full(shape, "", dtype=object)
    ids = np.full(shape, "", dtype=object)
    seeds = np.full(shape, -1, dtype=np.int64)
    params = np.full(shape[:3], "", dtype=object)
    runs, spacing = {}, 0.0
    for s in specs:
        at = (tools.index(s.tool_name), speeds.index(s.speed), models.index(s.model_name),
              replicates.index(s.replicate))
        ids[at], seeds[at] = run_id(s), s.base.seed
        if s.replicate == replicates[0]:
            params[at[:3]] = json.dumps(s.model_dump(mode="json"), sort_keys=True)
        state = run_state(s, results)
        status[at] = state if state != "failed" else f"failed: {failure_reason(s, results)}"
        if state != DONE:
            continue
        with xr.open_dataset(run_path(s, results), engine="netcdf4") as ds:
            ds = ds.load()
        steady = ds.steady.values.astype(bool)
        a = ds.attrs
        for k in per_run:
            if k in a:
                per_run[k][at] = a[k]
        per_run["draught_se"][at] = batch_mean_se(ds.draught.values[steady])
        per_run["steady_start"][at] = float(ds.travel.values[steady].min())
        per_run["steady_end"][at] = float(ds.travel.values[steady].max())
        per_run["vertical_mean"][at] = float(ds.vertical_force.values[steady].mean())
        per_run["vertical_se"][at] = batch_mean_se(ds.vertical_force.values[steady])
        per_run["lateral_mean"][at] = float(ds.lateral_force.values[steady].mean())
        runs[at] = ds
        spacing = max(spacing, float(np.median(np.diff(ds.travel.values))))
    done = status == DONE
    scalars = {k: _replicate_mean(per_run[k], done) for k in SCALARS}
    for kind in ("soil", "tool"):
        largest = per_run[f"overlap_{kind}_max"]
        scalars[f"overlap_{kind}_max"] = np.where(done.all(axis=-1), largest.max(axis=-1), np.nan)
    scalars["run_wall_time"] = np.where(done.all(axis=-1), np.nansum(
        np.where(done, per_run["run_wall_time"], 0.0), axis=-1), np.nan)
    k = len(replicates)
    if k > 1:  # the scatter between beds: the realisation noise and the noise within runs
        for name in ("draught", "vertical"):
            between = per_run[f"{name}_mean"].std(axis=-1, ddof=1) / np.sqrt(k)
            scalars[f"{name}_se"] = np.where(done.all(axis=-1), between, np.nan)
    dof = np.where(np.isfinite(scalars["draught_se"]), k - 1 if k > 1 else BATCHES - 1, 0)
    longest = max((float(ds.travel.values.max()) for ds in runs.values()), default=0.0)
    edges = np.arange(0.0, longest + 2 * spacing, spacing) if runs else np.zeros(1)
    series = {name: np.full(shape + (len(edges) - 1,), np.nan) for name in SERIES}
    for at, ds in runs.items():
        for name in SERIES:
            series[name][at] = _bin_means(ds.travel.values, ds[name].values, edges)
    dims = ("tool", "speed", "model")
    out = xr.Dataset(
        {name: (dims, v, dict(units=SCALARS[name][0], long_name=SCALARS[name][1]))
         for name, v in scalars.items()},
        coords=dict(tool=("tool", tools, dict(long_name="tool name")),
                    speed=("speed", np.array(speeds, float),
                           dict(units="m s-1", long_name="tool speed")),
                    model=("model", models, dict(long_name="soil model name")),
                    replicate=("replicate", np.array(replicates, np.int64),
                               dict(long_name="replicate bed (its seed: the first + this)")),
                    travel=("travel", 0.5 * (edges[1:] + edges[:-1]),
                            dict(units="m", long_name="tool travel (bin centre)"))),
    )
    for name, variable in _stationarity_variables(runs, per_run, done).items():
        out[name] = variable
    out["draught_se_dof"] = (dims, dof.astype(np.int64), dict(
        units="1", long_name="degrees of freedom of draught_se (replicates - 1, or batches - 1 "
                             "with one replicate)"))
    for name in ("draught_mean", "draught_se", "vertical_mean"):
        out[f"{name}_replicate"] = (dims + ("replicate",), per_run[name], dict(
            units="N", long_name=f"{SCALARS[name][1]}, per replicate bed"))
    for name, v in series.items():  # bins a replicate did not reach are NaN
        out[f"{name}_series"] = (dims + ("travel",), v.mean(axis=3), dict(
            units=SERIES[name][0], long_name=f"{SERIES[name][1]}, mean of the replicates"))
    cond_status = np.array([[[_condition_status(list(status[i, j, m]))
                              for m in range(shape[2])] for j in range(shape[1])]
                            for i in range(shape[0])], dtype=object)
    out["status"] = (dims, cond_status.astype(str),
                     dict(long_name="done (every replicate), pending or failed: reason"))
    out["run_id"] = (dims, ids[..., 0].astype(str),
                     dict(long_name="run identity hash (the first replicate)"))
    out["replicate_status"] = (dims + ("replicate",), status.astype(str),
                               dict(long_name="done, pending or failed: reason, per run"))
    out["replicate_run_id"] = (dims + ("replicate",), ids.astype(str),
                               dict(long_name="run identity hash, per run"))
    out["replicate_seed"] = (dims + ("replicate",), seeds,
                             dict(long_name="seed of the run's bed"))
    out["parameters"] = (dims, params.astype(str), dict(long_name="run parameters (JSON)"))
    first = specs[0]
    out.attrs.update(provenance())
    out.attrs.update(
        Conventions="CF-1.8", campaign_format=FORMAT,
        title=f"soilbin campaign {first.campaign!r}, preset {first.preset!r}",
        campaign=first.campaign, preset=first.preset, seed=first.base.seed, replicates=k,
        realisation_noise=("measured: the standard errors are from the scatter between "
                           f"{k} beds" if k > 1 else REALISATION_UNKNOWN),
        runs_total=len(specs), runs_done=len(runs), travel_bin=spacing,
        run_ids=",".join(sorted(ids.ravel().astype(str))),
        run_wall_time_total=float(np.nansum(per_run["run_wall_time"])),
        experiments=experiments_text,
        history=f"{time.strftime('%Y-%m-%dT%H:%M:%SZ', time.gmtime())} soilbin run",
    )
    return out


def campaign_file(results, specs, variant=""):
    """``results/<campaign>/<preset>/campaign[-<variant>].nc``."""
    s = specs[0]
    return run_path(s, results).parent.parent / (f"campaign-{variant}.nc" if variant
                                                 else "campaign.nc")


def campaign_is_current(path, specs, results) -> bool:
    """Whether the campaign file exists and was built from exactly the done runs of ``specs``."""
    try:
        with xr.open_dataset(path, engine="netcdf4") as ds:
            status = ds.status.values
            ids = ds.attrs.get("run_ids", "")
            if ds.attrs.get("campaign_format") != FORMAT:
                return False
    except (OSError, ValueError, AttributeError):
        return False
    if ids != ",".join(sorted(run_id(s) for s in specs)):
        return False
    return int(np.sum(status == DONE)) == sum(run_state(s, results) == DONE for s in specs)


def write_campaign_dataset(specs, results, experiments_text="", variant="", overrides=None):
    """Write the campaign dataset (:func:`campaign_file`) atomically; returns its path."""
    path = campaign_file(results, specs, variant)
    ds = campaign_dataset(specs, results, experiments_text)
    ds.attrs.update(variant=variant, overrides=json.dumps(overrides or {}, sort_keys=True))
    write_atomic(ds, path)
    return path

"""Sensitivity studies (``soilbin study NAME``): one-at-a-time sweeps and Morris screening.

A study is a set of *points* (overrides of a run's parameters) evaluated on the study's
conditions (tools x speeds x models). Every point-condition is an ordinary run with its own id,
so studies reuse and resume like campaigns. The result is a dataset with dimensions
(point, tool, speed, model) and, for Morris, the elementary-effect statistics per factor
(SALib: mu, mu*, sigma and the bootstrap confidence of mu*) of every response. Because the
time step depends on the parameters (dt ~ 1/sqrt(E)), each point also reports what it cost:
dt, steps, settling and pass wall time.
"""
import json
from dataclasses import dataclass

import numpy as np
import xarray as xr

from ..campaign.executor import DONE, run_state
from ..campaign.dataset import SCALARS, batch_mean_se
from ..campaign.config import Study, resolve_run
from ..campaign.run import run_path

# (units, long name) of the responses: the campaign dataset's definitions
RESPONSES = {k: SCALARS[k] for k in ("draught_mean", "draught_std", "draught_se",
                                     "work_per_metre", "dissipated_per_metre")}
COSTS = dict(dt=("s", "time step"), steps=("1", "time steps of the pass"),
             wall_time=("s", "wall time of the pass"),
             bed_wall_time=("s", "wall time of settling the point's bed"),
             bed_steps=("1", "settling steps of the point's bed"),
             run_wall_time=("s", "wall time of the point: settling its bed plus the pass"))
PARAMETER_UNITS = {"young": "Pa", "_deg": "deg", "cohesion": "Pa", "density": "kg m-3",
                   "radius": "m", "depth": "m"}  # by the end of the key path; else "1"


def parameter_units(path) -> str:
    """The units of a study parameter from its key path (SI; '1' when dimensionless)."""
    last = path.rsplit(".", 1)[-1]
    if last == "cohesion_scale":
        return "1"
    return next((u for end, u in PARAMETER_UNITS.items() if last.endswith(end)), "1")


@dataclass(frozen=True)
class Point:
    """One study point: its overrides, a numeric value for axes, a label for tables."""

    overrides: dict
    value: float
    label: str


def _label(value) -> str:
    if isinstance(value, dict):
        return " ".join(f"{k} {v:.2f}" for k, v in value.items() if v)
    return f"{value:g}" if isinstance(value, (int, float)) else str(value)


def morris_problem(study: Study) -> dict:
    """The SALib problem of a Morris study (log factors sampled in log10)."""
    names = list(study.factors)
    bounds = [[np.log10(f.lower), np.log10(f.upper)] if f.log else [f.lower, f.upper]
              for f in study.factors.values()]
    return dict(num_vars=len(names), names=names, bounds=bounds)


def morris_samples(study: Study) -> np.ndarray:
    """The Morris trajectories (trajectories x (factors + 1), factors) in SALib's units."""
    from SALib.sample import morris

    return morris.sample(morris_problem(study), N=study.trajectories, num_levels=study.levels,
                         seed=study.seed)


def study_points(study: Study) -> list[Point]:
    """The points of a study, in order."""
    if study.method == "oat":
        numeric = all(isinstance(v, (int, float)) for v in study.values)
        return [Point({study.parameter: v}, float(v) if numeric else float(i), _label(v))
                for i, v in enumerate(study.values)]
    factors = list(study.factors.values())
    points = []
    for i, row in enumerate(morris_samples(study)):
        values = [10.0**x if f.log else float(x) for f, x in zip(factors, row)]
        overrides = {f.parameter: f.run_value(x) for f, x in zip(factors, values)}
        label = ", ".join(f"{name} {x:.3g}" for name, x in zip(study.factors, values))
        points.append(Point(overrides, float(i), label))
    return points


def study_specs(exp, study: Study, preset, where="experiments.yaml"):
    """``[(point index, RunSpec)]`` of every point on every condition of the study, on the
    first bed only (``base.replicates`` does not apply): every point meets the same bed
    (common random numbers), so the bed's realisation error cancels from the differences
    between points that the study measures."""
    return [(i, resolve_run(exp, preset, tool, speed, model, p.overrides, where=where))
            for i, p in enumerate(study_points(study))
            for tool in study.tools for speed in study.speeds for model in study.models]


def study_dataset(name, study: Study, specs, results) -> xr.Dataset:
    """Gather the study's finished runs; responses of runs not done are NaN."""
    points = study_points(study)
    shape = (len(points), len(study.tools), len(study.speeds), len(study.models))
    data = {k: np.full(shape, np.nan) for k in (*RESPONSES, *COSTS)}
    status = np.full(shape, "pending", dtype=object)
    for i, spec in specs:
        at = (i, study.tools.index(spec.tool_name), study.speeds.index(spec.speed),
              study.models.index(spec.model_name))
        status[at] = run_state(spec, results)
        if status[at] != DONE:
            continue
        with xr.open_dataset(run_path(spec, results), engine="netcdf4") as ds:
            a = ds.attrs
            steady = ds.steady.values.astype(bool)
            data["draught_se"][at] = batch_mean_se(ds.draught.values[steady])
        for k in ("draught_mean", "draught_std", "work_per_metre", "dissipated_per_metre", "dt",
                  "steps", "wall_time"):
            data[k][at] = a[k]
        data["bed_wall_time"][at] = a["bed_wall_time"]
        data["bed_steps"][at] = a["bed_steps"]
        data["run_wall_time"][at] = a["wall_time"] + a["bed_wall_time"]
    dims = ("point", "tool", "speed", "model")
    units = {**RESPONSES, **COSTS}
    ds = xr.Dataset(
        {k: (dims, v, dict(units=units[k][0], long_name=units[k][1])) for k, v in data.items()},
        coords=dict(point=np.arange(len(points)), tool=study.tools,
                    speed=("speed", np.array(study.speeds, float), dict(units="m s-1")),
                    model=study.models,
                    value=("point", [p.value for p in points],
                           dict(units=parameter_units(study.parameter or ""),
                                long_name=study.parameter or "Morris point")),
                    value_label=("point", [p.label for p in points])),
    )
    ds["status"] = (dims, status.astype(str))
    ds.attrs.update(study=name, method=study.method, parameter=study.parameter or "",
                    definition=json.dumps(study.model_dump(mode="json"), sort_keys=True))
    if study.method == "morris":
        ds = ds.merge(morris_indices(study, ds))
    return ds


def morris_indices(study: Study, ds: xr.Dataset) -> xr.Dataset:
    """SALib Morris statistics of ``draught_mean`` for every condition (factor, tool, speed,
    model): mu, mu_star, sigma [N] and the 95 % confidence half-width of mu_star."""
    from SALib.analyze import morris

    problem = morris_problem(study)
    x = morris_samples(study)
    names = ("mu", "mu_star", "sigma", "mu_star_conf")
    out = {k: np.full((len(study.factors),) + ds.draught_mean.shape[1:], np.nan) for k in names}
    for index in np.ndindex(*ds.draught_mean.shape[1:]):
        y = ds.draught_mean.values[(slice(None),) + index]
        if not np.all(np.isfinite(y)):
            continue
        res = morris.analyze(problem, x, y, num_levels=study.levels, seed=study.seed)
        for k in names:
            out[k][(slice(None),) + index] = res[k]
    dims = ("factor", "tool", "speed", "model")
    return xr.Dataset(
        {k: (dims, v, dict(units="N", long_name=f"Morris {k} of the mean draught"))
         for k, v in out.items()},
        coords=dict(factor=list(study.factors),
                    factor_value=(("point", "factor"), _factor_values(study, x))))


def _factor_values(study, x):
    """The factor values (point, factor) in the factors' own units (log factors undone)."""
    return np.column_stack([10.0**x[:, j] if f.log else x[:, j]
                            for j, f in enumerate(study.factors.values())])

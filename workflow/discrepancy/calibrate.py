"""Calibration of one or two chosen parameters of a run on chosen conditions (``soilbin
calibrate``, by hand; ``improve`` calibrates on the likelihood, :mod:`.protocol`).

Objective: the mean squared log residual over the chosen conditions,
``J = mean_i ln(S_i / M_i)^2``, the quantity the diagnosis works on (a relative error that
treats over- and under-estimation alike).

Search, built for expensive, noisy DEM evaluations that can run in parallel:
1. a grid over the bounds (5 points for one parameter, 3 x 3 for two; log-spaced for a
   log-scale parameter), every point evaluated at once (one parallel batch of runs);
2. one parameter: where the mean log residual ``mean_i ln(S_i/M_i)`` changes sign between
   neighbouring grid points, its root is sought by regula falsi inside that bracket (linear
   interpolation on the search axis, the bracket kept around the root), up to REFINEMENTS
   evaluations. The DEM's response need not be monotone (the draught rises with the contact
   modulus up to about 1e6 Pa and falls beyond), so several brackets can hold roots: the one
   nearest the parameter's current value (``start``; without it, the grid's best point) is
   refined, the smallest change of the model that explains the data, and the value taken is
   the point of lowest ``J`` in that bracket (its ends and refinements). Otherwise, and for
   two parameters, a quadratic in the (log-)parameter(s) fitted to ``J`` around the grid's
   best point (the best point and its grid neighbours) gives the estimate (its vertex, kept
   inside that neighbourhood), which is then evaluated (the verification); the value taken
   is the vertex if its ``J`` is not worse than the best grid point's.
The result carries every evaluated point (the error surface the search saw) and says which
value was taken and how. At most 5 + REFINEMENTS (one parameter) or 10 (two) evaluations
of the conditions.
"""
from dataclasses import dataclass, field
from itertools import product
from typing import Optional

import numpy as np
import pandas as pd
import xarray as xr

from ..campaign.config import replicate_specs, resolve_run
from ..campaign.executor import DONE, execute_campaign, run_state
from ..campaign.run import run_path
from .causes import Mechanism, SearchAxis

GRID_1D, GRID_2D = 5, 3
REFINEMENTS = 2  # regula falsi steps of a one-parameter search


@dataclass(frozen=True)
class Parameter(SearchAxis):
    """A parameter to calibrate: key path of a run, bounds, log scale; a parameter of a
    catalogue ``mechanism`` sets what the mechanism sets (its tied and fixed keys, on the
    soil models of ``models``, ((name, contact law), ...), it acts on)."""

    path: str
    lower: float
    upper: float
    log: bool = False
    mechanism: Optional[Mechanism] = None
    models: tuple = ()

    def overrides(self, value):
        """The run overrides that set the parameter to ``value``."""
        if self.mechanism is None:
            return {self.path: value}
        return self.mechanism.overrides(value, dict(self.models))

    def grid(self, n):
        if self.log:
            return list(np.geomspace(self.lower, self.upper, n))
        return list(np.linspace(self.lower, self.upper, n))


@dataclass
class Calibration:
    """A calibration: the values taken, how, and every point evaluated."""

    parameters: list
    values: list
    objective: float
    how: str
    surface: pd.DataFrame = field(repr=False)  # one row per evaluated point
    conditions: list = field(default_factory=list)

    def to_json(self):
        return dict(parameters=[p.path for p in self.parameters], values=self.values,
                    objective=self.objective, how=self.how,
                    conditions=[list(c) for c in self.conditions],
                    surface=self.surface.to_dict(orient="records"))


def measured_lookup(measured):
    """``{(tool, speed, model): measured mean [N]}`` of a :class:`MeasuredData`."""
    d = measured.data
    return {(r.tool, round(float(r.speed_m_s), 6), r.model): float(r.draught_mean_N)
            for r in d.itertuples()}


def point_specs(exp, preset, points, conditions, base_overrides=None, where="experiments.yaml"):
    """``{(point, condition): [specs of its beds]}`` of every point (a dict of overrides) on
    every condition ``(tool, speed, model)`` (``where``: the experiments file, whose folder
    holds STL tools)."""
    return {(i, j): replicate_specs(resolve_run(exp, preset, tool, speed, model,
                                                {**(base_overrides or {}), **point},
                                                where=where))
            for i, point in enumerate(points) for j, (tool, speed, model) in enumerate(conditions)}


def point_overrides(parameters, values):
    """The run overrides of one point: ``values`` of the :class:`Parameter` ``parameters``."""
    return {k: x for p, v in zip(parameters, values) for k, x in p.overrides(v).items()}


def grid_values(parameters):
    """The values of the grid stage's points, the first evaluations of a calibration."""
    n = GRID_1D if len(parameters) == 1 else GRID_2D
    return [list(v) for v in product(*(p.grid(n) for p in parameters))]


def evaluate(exp, preset, points, conditions, results, config_dir=".", jobs=1, threads=None,
             base_overrides=None, on_outcome=None, on_phase=None, scheduler=None,
             where="experiments.yaml"):
    """Simulated mean draught [N] (points, conditions) of every point (a dict of overrides)
    on every condition, the mean over its ``base.replicates`` beds; NaN where a run failed."""
    specs = point_specs(exp, preset, points, conditions, base_overrides, where)
    execute_campaign([s for beds in specs.values() for s in beds], results, config_dir, jobs,
                     threads, scheduler, on_outcome, on_phase)
    out = np.full((len(points), len(conditions)), np.nan)
    for (i, j), beds in specs.items():
        if all(run_state(s, results) == DONE for s in beds):
            out[i, j] = np.mean([_draught_mean(s, results) for s in beds])
    return out


def _draught_mean(spec, results):
    with xr.open_dataset(run_path(spec, results), engine="netcdf4") as ds:
        return ds.attrs["draught_mean"]


def _objective(simulated, measured):
    """``(J, mean residual)`` per row of ``simulated`` (points, conditions): the mean squared
    and the mean ln(S/M); inf and NaN where a run failed."""
    r = np.log(simulated / measured[None, :])
    ok = np.all(np.isfinite(r), axis=1)
    return np.where(ok, np.mean(r**2, axis=1), np.inf), np.where(ok, np.mean(r, axis=1), np.nan)


def _linear_root(ua, ra, ub, rb):
    return ua - ra * (ub - ua) / (rb - ra)


def _bracket(u, mean_r, near):
    """Index ``i`` of the neighbouring grid points ``i, i + 1`` (``u`` ascending) whose mean
    residuals have opposite signs and whose linear root is nearest ``near`` on the search
    axis; None if the sign never changes."""
    brackets = [i for i in range(len(u) - 1) if mean_r[i] * mean_r[i + 1] < 0]
    if not brackets:
        return None
    return min(brackets, key=lambda i: abs(_linear_root(u[i], mean_r[i], u[i + 1],
                                                        mean_r[i + 1]) - near))


def _quadratic_vertex(u, j):
    """Vertex of the least-squares quadratic through points ``u`` (n, d) with values ``j``,
    or None when the fit is not convex."""
    d = u.shape[1]
    cols = [np.ones(len(u))] + [u[:, a] for a in range(d)]
    pairs = [(a, b) for a in range(d) for b in range(a, d)]
    cols += [u[:, a] * u[:, b] for a, b in pairs]
    coef, *_ = np.linalg.lstsq(np.column_stack(cols), j, rcond=None)
    g = coef[1:1 + d]
    h = np.zeros((d, d))
    for (a, b), c in zip(pairs, coef[1 + d:]):
        h[a, b] += c if a != b else 2 * c
        h[b, a] = h[a, b]
    if np.any(np.linalg.eigvalsh(h) <= 0):
        return None
    return np.linalg.solve(h, -g)


def _row(stage, parameters, values, objective, conditions, simulated):
    """One row of the error surface: the stage, the values, J and the simulated draughts."""
    return dict(stage=stage, **{p.path: v for p, v in zip(parameters, values)},
                objective=float(objective),
                **{f"S {c[0]}/{c[1]:g}/{c[2]}": s for c, s in zip(conditions, simulated)})


def calibrate(exp, preset, parameters, conditions, measured, results, config_dir=".", jobs=1,
              threads=None, base_overrides=None, on_outcome=None, on_phase=None,
              start=None, scheduler=None, where="experiments.yaml") -> Calibration:
    """Fit one or two :class:`Parameter` to the measured draught of ``conditions``
    (``[(tool, speed, model)]``) of ``measured`` (see the module docstring); ``start`` is the
    current value of a single parameter (None: unknown)."""
    if not 1 <= len(parameters) <= 2:
        raise ValueError(f"calibrate fits one or two parameters (got {len(parameters)})")
    if not conditions:
        raise ValueError("calibrate needs at least one condition")
    lookup = measured_lookup(measured)
    missing = [c for c in conditions if (c[0], round(c[1], 6), c[2]) not in lookup]
    if missing:
        raise ValueError(f"{measured.path}: no measurement for the conditions {missing}")
    m = np.array([lookup[c[0], round(c[1], 6), c[2]] for c in conditions])
    n = GRID_1D if len(parameters) == 1 else GRID_2D
    grid = grid_values(parameters)

    def run(values_list):
        points = [point_overrides(parameters, values) for values in values_list]
        sim = evaluate(exp, preset, points, conditions, results, config_dir, jobs, threads,
                       base_overrides, on_outcome, on_phase, scheduler, where)
        return sim, _objective(sim, m)

    sim, (j, mean_r) = run(grid)
    u = np.array([[p.to_unit(v) for p, v in zip(parameters, values)] for values in grid])
    best = int(np.argmin(j))
    rows = [_row("grid", parameters, values, o, conditions, sims)
            for values, o, sims in zip(grid, j, sim)]
    near = u[best, 0] if start is None else parameters[0].to_unit(start)
    i = _bracket(u[:, 0], mean_r, near) if len(parameters) == 1 else None
    if i is not None:
        end = i if j[i] <= j[i + 1] else i + 1
        values, objective = grid[end], float(j[end])
        how = "grid point at the end of the bracket (the refinements verified worse)"
        ua, ra, ub, rb = u[i, 0], mean_r[i], u[i + 1, 0], mean_r[i + 1]
        for _ in range(REFINEMENTS):
            target = _linear_root(ua, ra, ub, rb)
            candidate = [parameters[0].from_unit(target)]
            sim_c, (j_c, r_c) = run([candidate])
            rows.append(_row("regula falsi", parameters, candidate, j_c[0], conditions, sim_c[0]))
            if j_c[0] <= objective:
                values, objective = candidate, float(j_c[0])
                how = "regula falsi on the mean log residual"
            if not np.isfinite(r_c[0]) or r_c[0] == 0.0:
                break
            if r_c[0] * ra > 0:
                ua, ra = target, r_c[0]
            else:
                ub, rb = target, r_c[0]
    else:
        values, objective = grid[best], float(j[best])
        how = "best grid point (no convex fit)"
        steps = np.array([(p.to_unit(p.upper) - p.to_unit(p.lower)) / (n - 1)
                          for p in parameters])
        around = np.all(np.abs(u - u[best]) <= steps * 1.0001, axis=1) & np.isfinite(j)
        vertex = None
        if around.sum() > 2 * len(parameters):
            vertex = _quadratic_vertex(u[around] - u[best], j[around])
        else:
            how = "best grid point (too few finite neighbours to fit)"
        if vertex is not None:
            target = u[best] + np.clip(vertex, -steps, steps)
            candidate = [p.from_unit(t) for p, t in zip(parameters, target)]
            sim_v, (j_v, _) = run([candidate])
            rows.append(_row("vertex", parameters, candidate, j_v[0], conditions, sim_v[0]))
            if j_v[0] <= j[best]:
                values, objective, how = candidate, float(j_v[0]), "vertex of the quadratic fit"
            else:
                how = "best grid point (the fitted vertex verified worse)"
    return Calibration(list(parameters), [float(v) for v in values], objective, how,
                       pd.DataFrame(rows), list(conditions))

"""Relative error of simulated against measured draught: the study's Table 2 and eq. (1).

S is a simulated mean draught [N], M the measured mean draught [N] of the same condition
(tool, soil model, speed; the measured moisture names the model). Two numbers, never mixed:

* signed per-condition error  ``e = 100 (S - M) / M``  [%]; negative: the simulation
  underestimates (the values of the study's Table 2);
* unsigned relative error of eq. (1)  ``RE = 100/n * sum |S - M| / M``  [%] over a set of n
  conditions (a tool and model over its speeds, a model, or everything).

Simulated inputs are DataFrames with columns ``tool``, ``model``, ``speed_m_s`` [m/s],
``draught_mean_N`` [N] and optionally ``draught_std_N`` [N]; a second source (e.g. an
analytic model) can be compared beside the DEM. Speeds match after rounding to
:data:`~soilbin.workflow.analysis.measured.KEY_DECIMALS` decimals [m/s]. Conditions found on
one side only are listed in :attr:`RelativeErrors.unmatched`.
"""
import csv
import io
import json
import math
from dataclasses import dataclass

import numpy as np
import pandas as pd
import xarray as xr

from .measured import KEY_DECIMALS, MeasuredData
from ..campaign.storage import write_atomic, write_text_atomic

SIMULATED_REQUIRED = ("tool", "model", "speed_m_s", "draught_mean_N")
KEYS = ("tool", "model", "speed_m_s")
DEPTH_TOLERANCE_M = 1e-3  # a measured depth within 1 mm of the simulated one is the same
CAPTION = ("Relative error of the draught force [%]. Speed columns: signed per-condition error "
           "100 (S - M)/M (negative: the simulation underestimates). RE column and summary: "
           "unsigned relative error of eq. (1), RE = 100/n sum |S - M|/M over the n conditions "
           "of the row, the model or all. S: simulated, M: measured.")


def signed_error(simulated, measured) -> np.ndarray:
    """Signed relative error ``100 (S - M) / M`` [%] per condition (M > 0)."""
    s, m = np.asarray(simulated, float), np.asarray(measured, float)
    if np.any(~(m > 0)):
        raise ValueError(f"measured values must be > 0 (got {m[~(m > 0)].tolist()})")
    return 100.0 * (s - m) / m


def unsigned_error(simulated, measured) -> float:
    """Unsigned relative error of eq. (1), ``100/n * sum |S - M| / M`` [%] (n >= 1)."""
    e = signed_error(simulated, measured)
    if e.size == 0:
        raise ValueError("the relative error of no conditions is undefined; allowed: n >= 1")
    return float(np.mean(np.abs(e)))


@dataclass(frozen=True)
class RelativeErrors:
    """The comparison of one or two simulated sources with measured data.

    ``conditions``: one row per matched (source, condition) with columns ``source``, ``tool``,
    ``model``, ``speed_m_s`` [m/s], ``simulated_N``, ``simulated_std_N`` (NaN if not given),
    ``measured_N``, ``measured_std_N`` [N], ``measured_n``, ``measured_row`` (row in the
    measured file) and ``signed_re_pct`` [%]. ``unmatched``: columns ``source``, ``side``
    (``"simulated only"`` or ``"measured only"``), ``tool``, ``model``, ``speed_m_s``,
    ``measured_row`` (<NA> for simulated-only). ``tools``, ``models``, ``speeds``: the orders
    of the table (tools and models as first given, speeds ascending).
    """

    conditions: pd.DataFrame
    unmatched: pd.DataFrame
    sources: tuple
    tools: tuple
    models: tuple
    speeds: tuple
    measured: MeasuredData

    def unsigned(self, by=("tool", "model")) -> pd.DataFrame:
        """Unsigned RE of eq. (1) [%] per source and group ``by`` (a tuple of ``tool``,
        ``model``; ``()`` for all): columns ``source``, *by, ``n``, ``unsigned_re_pct``."""
        rows = []
        for key, g in self.conditions.groupby(["source", *by], sort=False):
            rows.append(dict(zip(["source", *by], key), n=len(g),
                             unsigned_re_pct=unsigned_error(g.simulated_N, g.measured_N)))
        return pd.DataFrame(rows, columns=["source", *by, "n", "unsigned_re_pct"])


def _simulated(df, label):
    missing = [c for c in SIMULATED_REQUIRED if c not in df.columns]
    if missing:
        raise ValueError(f"{label} simulated conditions: missing columns {missing}; "
                         f"required: {list(SIMULATED_REQUIRED)}, optional: ['draught_std_N']")
    out = pd.DataFrame({"tool": df["tool"].astype(str), "model": df["model"].astype(str),
                        "speed_m_s": pd.to_numeric(df["speed_m_s"], errors="coerce").astype(float),
                        "simulated_N": pd.to_numeric(df["draught_mean_N"],
                                                     errors="coerce").astype(float),
                        "simulated_std_N": pd.to_numeric(df.get("draught_std_N", math.nan),
                                                         errors="coerce")}, index=df.index)
    bad = out[~(np.isfinite(out.speed_m_s) & (out.speed_m_s > 0) & np.isfinite(out.simulated_N))]
    if len(bad):
        raise ValueError(f"{label} simulated conditions: rows {bad.index.tolist()}: speed_m_s "
                         f"and draught_mean_N must be finite numbers, the speed > 0 (got "
                         f"{df.loc[bad.index, ['speed_m_s', 'draught_mean_N']].values.tolist()})")
    out["speed_m_s"] = out.speed_m_s.round(KEY_DECIMALS)
    if "depth_m" in df.columns:
        out["depth_m"] = pd.to_numeric(df["depth_m"], errors="coerce").astype(float)
    dup = out[out.duplicated(list(KEYS), keep=False)]
    if len(dup):
        raise ValueError(f"{label} simulated conditions: rows {dup.index.tolist()} repeat a "
                         f"condition (tool, model, speed); allowed: one row per condition")
    return out


def measured_conditions(measured: MeasuredData) -> pd.DataFrame:
    """The measured conditions keyed for the comparison (``KEYS``), with ``measured_N``,
    ``measured_std_N``, ``measured_vertical_N`` and ``_std_N`` (NaN where not measured),
    ``measured_n``, ``measured_n_kind``, ``measured_depth_m`` and
    ``measured_row``; raises
    ValueError when two rows are one condition (they differ in depth or moisture only)."""
    d = measured.data
    if d["model"].isna().any():
        raise ValueError(f"{measured.path}: rows {d.loc[d.model.isna(), 'row'].tolist()} have no "
                         f"model; load the data with load_measured(..., moisture_to_model=...)")
    out = pd.DataFrame({"tool": d.tool, "model": d.model,
                        "speed_m_s": d.speed_m_s.round(KEY_DECIMALS),
                        "measured_N": d.draught_mean_N, "measured_std_N": d.draught_std_N,
                        "measured_vertical_N": d.get("vertical_mean_N", np.nan),
                        "measured_vertical_std_N": d.get("vertical_std_N", np.nan),
                        "measured_n": d.n, "measured_n_kind": measured.n_kind,
                        "measured_depth_m": d.depth_m,
                        "measured_row": d.row})
    dup = out[out.duplicated(list(KEYS), keep=False)]
    if len(dup):
        raise ValueError(f"{measured.path}: rows {dup.measured_row.tolist()} are one condition "
                         f"for the comparison (same tool, model and speed; they differ in depth "
                         f"or moisture); allowed: one row per tool, model and speed (select a "
                         f"depth first)")
    return out


def check_depths(simulated: pd.DataFrame, meas: pd.DataFrame, path) -> None:
    """Raise ValueError, one line per row of the measured file ``path``, when a measured
    condition (:func:`measured_conditions`) was measured at another depth than the simulated
    one (``simulated`` with ``depth_m``; without it nothing is checked)."""
    if "depth_m" not in simulated.columns:
        return
    j = simulated[list(KEYS) + ["depth_m"]].merge(meas, on=list(KEYS))
    bad = j[~(abs(j.depth_m - j.measured_depth_m) <= DEPTH_TOLERANCE_M)]
    if len(bad):
        raise ValueError("\n".join(
            f"{path}: row {r.measured_row}, column 'depth_m': measured at {r.measured_depth_m:g} "
            f"m, but the campaign simulates {r.tool}, {r.model}, {r.speed_m_s:g} m/s at "
            f"{r.depth_m:g} m; allowed: the simulated depth within {1e3 * DEPTH_TOLERANCE_M:g} "
            f"mm (or a campaign at that depth)" for r in bad.itertuples()))


def measured_only(simulated: pd.DataFrame, meas: pd.DataFrame) -> pd.DataFrame:
    """The rows of ``meas`` (:func:`measured_conditions`) that no simulated condition has."""
    j = meas.merge(simulated[list(KEYS)], on=list(KEYS), how="left", indicator=True)
    return j.loc[j._merge == "left_only", list(meas.columns)].reset_index(drop=True)


def compare(simulated: pd.DataFrame, measured: MeasuredData, second: pd.DataFrame = None,
            labels=("DEM", "analytic")) -> RelativeErrors:
    """Join simulated conditions (and an optional second source) with the measured data.

    ``labels`` names the sources (the first for ``simulated``, the second for ``second``).
    """
    sources = {labels[0]: _simulated(simulated, labels[0])}
    if second is not None:
        if labels[1] == labels[0]:
            raise ValueError(f"the two sources need different labels (got {labels!r})")
        sources[labels[1]] = _simulated(second, labels[1])
    meas = measured_conditions(measured)
    for sim in sources.values():
        check_depths(sim, meas, measured.path)
    meas = meas.drop(columns="measured_depth_m")
    matched, unmatched = [], []
    for label, sim in sources.items():
        sim = sim.drop(columns="depth_m", errors="ignore")
        left = sim.merge(meas, on=list(KEYS), how="left", indicator=True)  # in given order
        right = meas.merge(sim[list(KEYS)], on=list(KEYS), how="left", indicator=True)
        matched.append(left[left._merge == "both"].assign(source=label))
        for side, j in (("simulated only", left), ("measured only", right)):
            unmatched.append(j.loc[j._merge == "left_only", list(KEYS) + ["measured_row"]]
                             .assign(source=label, side=side))
    conditions = pd.concat(matched, ignore_index=True)
    conditions["signed_re_pct"] = signed_error(conditions.simulated_N, conditions.measured_N)
    tools = tuple(dict.fromkeys(t for s in sources.values() for t in s.tool
                                if t in set(conditions.tool)))
    models = tuple(dict.fromkeys(m for s in sources.values() for m in s.model
                                 if m in set(conditions.model)))
    speeds = tuple(sorted(set(conditions.speed_m_s)))
    order = dict(source=list(sources), tool=list(tools), model=list(models))
    conditions = conditions.sort_values(
        ["source", "tool", "model", "speed_m_s"],
        key=lambda c: c.map(order[c.name].index) if c.name in order else c, ignore_index=True)
    columns = ["source", "tool", "model", "speed_m_s", "simulated_N", "simulated_std_N",
               "measured_N", "measured_std_N", "measured_n", "measured_row", "signed_re_pct"]
    conditions = conditions[columns].astype({"measured_n": int, "measured_row": int})
    unmatched = pd.concat(unmatched, ignore_index=True)[
        ["source", "side", "tool", "model", "speed_m_s", "measured_row"]]
    unmatched = unmatched.astype({"measured_row": "Int64"})
    return RelativeErrors(conditions, unmatched, tuple(sources), tools, models, speeds, measured)


def speed_label(speed) -> str:
    """Column label of a speed [m/s] in :func:`table`: ``%g`` of the value (``'0.5'``)."""
    return f"{speed:g}"


def table(errors: RelativeErrors) -> pd.DataFrame:
    """The Table 2 layout: rows (tool, model); columns (source, label) with label the speed
    [m/s] as text (:func:`speed_label`; signed error [%]) and ``'RE'`` (the row's unsigned RE
    of eq. (1) [%]). Missing cells are NaN."""
    index = pd.MultiIndex.from_tuples(
        [(t, m) for t in errors.tools for m in errors.models
         if ((errors.conditions.tool == t) & (errors.conditions.model == m)).any()],
        names=["tool", "model"])
    labels = [speed_label(v) for v in errors.speeds]
    blocks = {}
    for source in errors.sources:
        c = errors.conditions[errors.conditions.source == source]
        block = c.pivot(index=["tool", "model"], columns="speed_m_s", values="signed_re_pct")
        block = block.reindex(index=index, columns=list(errors.speeds))
        block.columns = labels
        re = errors.unsigned().query("source == @source").set_index(["tool", "model"])
        block["RE"] = re.unsigned_re_pct.reindex(index)
        blocks[source] = block
    return pd.concat(blocks, axis=1, names=["source", "label"])


def _fmt(value, digits):
    return "n/a" if pd.isna(value) else f"{value:.{digits}f}"


def _measured_line(measured: MeasuredData):
    flag = " (SYNTHETIC: the file says synthetic: true; not measurements)" if measured.synthetic \
        else ""
    return f"M: {measured.path}{flag}."


def to_markdown(errors: RelativeErrors, digits=2) -> str:
    """The table as Markdown: a caption line saying which numbers are signed and which
    unsigned, the Table 2 layout, the unsigned RE per model and overall, and the unmatched
    conditions."""
    t = table(errors)
    head = ["tool", "model"] + [f"{s} {lab}" + (" m/s" if lab != "RE" else " (unsigned)")
                                for s, lab in t.columns]
    lines = [f"{CAPTION} {_measured_line(errors.measured)}", "",
             "| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for (tool, model), row in t.iterrows():
        lines.append("| " + " | ".join([tool, model] + [_fmt(v, digits) for v in row]) + " |")
    lines += ["", "Unsigned RE [%] of eq. (1) per model and overall:", "",
              "| source | model | n | RE |", "|---|---|---|---|"]
    for by, name in ((("model",), None), ((), "all")):
        for _, r in errors.unsigned(by).iterrows():
            lines.append(f"| {r.source} | {name or r.model} | {r.n} | "
                         f"{_fmt(r.unsigned_re_pct, digits)} |")
    if len(errors.unmatched):
        lines += ["", "Unmatched conditions (not in the table):", ""]
        for _, u in errors.unmatched.iterrows():
            where = f" (measured row {u.measured_row})" if not pd.isna(u.measured_row) else ""
            lines.append(f"- {u.side} ({u.source}): {u.tool} / {u.model} at "
                         f"{u.speed_m_s:g} m/s{where}")
    return "\n".join(lines) + "\n"


def write_csv(errors: RelativeErrors, path):
    """Write the table as CSV, one row per (tool, model, source), atomically: columns
    ``tool``, ``model``, ``source``, ``signed_re_pct_at_<speed>_m_s`` [%] per speed and
    ``unsigned_re_pct`` [%] (eq. (1) over the row); empty cells where no value exists."""
    t = table(errors)
    header = ["tool", "model", "source"] + [f"signed_re_pct_at_{speed_label(v)}_m_s"
                                            for v in errors.speeds] + ["unsigned_re_pct"]
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(header)
    for (tool, model), row in t.iterrows():
        for source in errors.sources:
            w.writerow([tool, model, source] + ["" if pd.isna(v) else repr(float(v))
                                                for v in row[source]])
    write_text_atomic(path, buf.getvalue())


def _attrs(units, long_name):
    return dict(units=units, long_name=long_name)


# the per-condition variables of the comparison: (name, column of the conditions, measured
# (then one value per condition, whatever the source), units, long name)
_PER_CONDITION = (
    ("simulated_draught", "simulated_N", False, "N", "simulated mean draught force"),
    ("simulated_draught_std", "simulated_std_N", False, "N",
     "standard deviation of the simulated draught force"),
    ("measured_draught", "measured_N", True, "N", "measured mean draught force"),
    ("measured_draught_std", "measured_std_N", True, "N",
     "standard deviation of the measured draught force"),
    ("measured_samples", "measured_n", True, "1", "number of measured samples"),
    ("signed_relative_error", "signed_re_pct", False, "percent",
     "signed relative error 100 (S - M)/M (negative: underestimation)"),
)


def to_dataset(errors: RelativeErrors) -> xr.Dataset:
    """The comparison as an xarray Dataset with dims ``source``, ``tool``, ``model``,
    ``speed`` [m/s] (CF-style ``units`` and ``long_name``; NaN where no value exists)."""
    c = errors.conditions.set_index(["source", "tool", "model", "speed_m_s"])
    full = pd.MultiIndex.from_product(
        [errors.sources, errors.tools, errors.models, errors.speeds],
        names=["source", "tool", "model", "speed"])
    shape = (len(errors.sources), len(errors.tools), len(errors.models), len(errors.speeds))

    def cube(column):
        return c[column].reindex(full).to_numpy(float).reshape(shape)

    def measured_cube(column):  # the same under every source that has the condition
        return np.fmax.reduce(cube(column), axis=0)

    dims4, dims3 = ("source", "tool", "model", "speed"), ("tool", "model", "speed")
    re_tm = errors.unsigned().set_index(["source", "tool", "model"]).unsigned_re_pct
    re_m = errors.unsigned(("model",)).set_index(["source", "model"]).unsigned_re_pct
    re_all = errors.unsigned(()).set_index("source").unsigned_re_pct
    tm = pd.MultiIndex.from_product([errors.sources, errors.tools, errors.models])
    sm = pd.MultiIndex.from_product([errors.sources, errors.models])
    per_condition = {
        name: (dims3, measured_cube(column), _attrs(units, long_name)) if measured
        else (dims4, cube(column), _attrs(units, long_name))
        for name, column, measured, units, long_name in _PER_CONDITION}
    ds = xr.Dataset(
        dict(
            **per_condition,
            unsigned_relative_error=(
                ("source", "tool", "model"),
                re_tm.reindex(tm).to_numpy(float).reshape(shape[:3]),
                _attrs("percent", "unsigned relative error of eq. (1), "
                                  "100/n sum |S - M|/M, over the speeds of a tool and model")),
            unsigned_relative_error_model=(
                ("source", "model"), re_m.reindex(sm).to_numpy(float).reshape(shape[0], shape[2]),
                _attrs("percent", "unsigned relative error of eq. (1) over a model's conditions")),
            unsigned_relative_error_overall=(
                ("source",), re_all.reindex(list(errors.sources)).to_numpy(float),
                _attrs("percent", "unsigned relative error of eq. (1) over all conditions")),
        ),
        coords=dict(
            source=("source", list(errors.sources), dict(long_name="simulated source")),
            tool=("tool", list(errors.tools), dict(long_name="tool name")),
            model=("model", list(errors.models), dict(long_name="soil model name")),
            speed=("speed", np.array(errors.speeds, float), _attrs("m s-1", "travel speed")),
        ),
    )
    m = errors.measured
    ds.attrs.update(
        Conventions="CF-1.8", title="relative error of the simulated draught force",
        comment=CAPTION, measured_file=str(m.path), measured_synthetic=int(m.synthetic),
        measured_metadata=json.dumps(m.metadata, sort_keys=True),
        unmatched_conditions=json.dumps(
            errors.unmatched.astype({"measured_row": object}).where(
                errors.unmatched.notna(), None).to_dict("records")))
    return ds


def write_netcdf(errors: RelativeErrors, path):
    """Write :func:`to_dataset` to ``path`` (netCDF4) through a temporary file and a rename."""
    write_atomic(to_dataset(errors), path)

"""Measured soil-bin data (DESIGN sec. 6): one CSV row per measured condition.

File format::

    # synthetic: true
    # generator: soilbin synth 0.1.0
    tool,width_m,speed_m_s,moisture_pct,depth_m,draught_mean_N,draught_std_N,n,series
    medium,0.23,2,15,0.15,512.3,40.1,120,series/medium_v2_w15.csv
    0.3,0.3,0.5,2,0.15,300.8,22.5,110,

* Metadata: the lines before the header that start with ``#``; each ``# key: value`` line gives
  ``metadata[key] = value`` (both stripped strings; a key may appear once). Other ``#`` lines
  are free comments and are not kept. Blank lines before the header are skipped.
* ``# n_kind: replicates`` (the default) or ``# n_kind: samples`` says what ``n`` counts:
  independent passes (replicates), or the points of one force series (samples, correlated in
  time: they are never taken as independent replicates; see :mod:`..discrepancy.diagnose`).
* Columns (SI; every column but ``series`` and the vertical force's two is required, no
  others are allowed):

  ================  ===============================================  =============  ==============
  column            meaning                                          allowed        sidecar units
  ================  ===============================================  =============  ==============
  tool              a tool's name, or its width (unit of width_m)    text / > 0     (of width_m)
  width_m           working width of the tool                        > 0            m, cm, mm, in
  speed_m_s         travel speed                                     > 0            m/s, km/h
  moisture_pct      volumetric moisture of the soil                  0 to 100 %     %, fraction
  depth_m           working depth                                    > 0            m, cm, mm, in
  draught_mean_N    mean draught force                               > 0            N, daN, kN, lbf
  draught_std_N     standard deviation of the draught force          >= 0           N, daN, kN, lbf
  n                 number of samples behind the mean and std        integer >= 1   (none)
  vertical_mean_N   mean vertical force on the tool (+ up)           any, or empty  N, daN, kN, lbf
  vertical_std_N    its standard deviation (same n)                  > 0, or empty  N, daN, kN, lbf
  series            force time series CSV, relative to this file     path or empty  (none)
  ================  ===============================================  =============  ==============

  The vertical force is optional row by row: both of its cells given, or both empty (not
  measured); ``soilbin diagnose`` and ``improve`` weigh it where it was measured.

* Units: the optional sidecar ``<file>.units.yaml`` (e.g. ``measured.csv.units.yaml``) maps
  column names to units, e.g. ``{draught_mean_N: kN, draught_std_N: kN, speed_m_s: km/h}``;
  columns it does not name are SI. The loader converts to SI (``fraction`` is moisture as a
  fraction of 1, converted to %).
* A series file has the header ``travel_m,draught_N`` or ``time_s,draught_N`` and finite
  numbers, SI only.
* Row numbers in messages count as a spreadsheet does with the ``#`` lines removed: the header
  is row 1, the first data row is row 2 (blank lines count); ``line`` is the line in the file.
* Two rows are the same condition when tool, speed, moisture and depth agree after rounding to
  :data:`KEY_DECIMALS` decimals (SI units).
"""
import csv
import hashlib
import io
import math
import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd
import yaml

from ..campaign.storage import write_text_atomic

REQUIRED = ("tool", "width_m", "speed_m_s", "moisture_pct", "depth_m", "draught_mean_N",
            "draught_std_N", "n")
VERTICAL = ("vertical_mean_N", "vertical_std_N")  # optional, row by row
COLUMNS = REQUIRED + VERTICAL + ("series",)
DERIVED = ("model", "row")  # added by the loader; not written to files
WIDTH_TOLERANCE_M = 1e-3  # a width within 1 mm of a named tool's width names that tool
MOISTURE_TOLERANCE_PCT = 1e-6  # a moisture matches a mapping key within this
KEY_DECIMALS = 6  # conditions are compared after rounding (SI) to this many decimals
SERIES_AXES = ("travel_m", "time_s")
N_KINDS = ("replicates", "samples")  # what the column n counts (metadata key n_kind)

# unit -> (multiplier, divisor): SI value = value * multiplier / divisor (a divisor keeps
# decimal inputs exact: 230 mm / 1000 is the same float as 0.23)
_LENGTH = {"m": (1.0, 1.0), "cm": (1.0, 100.0), "mm": (1.0, 1000.0), "in": (0.0254, 1.0)}
_FORCE = {"N": (1.0, 1.0), "daN": (10.0, 1.0), "kN": (1000.0, 1.0), "lbf": (4.4482216152605, 1.0)}
UNITS = {
    "width_m": _LENGTH,
    "speed_m_s": {"m/s": (1.0, 1.0), "km/h": (1.0, 3.6)},
    "moisture_pct": {"%": (1.0, 1.0), "fraction": (100.0, 1.0)},
    "depth_m": _LENGTH,
    "draught_mean_N": _FORCE,
    "draught_std_N": _FORCE,
    "vertical_mean_N": _FORCE,
    "vertical_std_N": _FORCE,
}
SI_UNITS = {"width_m": "m", "speed_m_s": "m/s", "moisture_pct": "%", "depth_m": "m",
            "draught_mean_N": "N", "draught_std_N": "N", "vertical_mean_N": "N",
            "vertical_std_N": "N"}
# column -> (lower bound, lower bound allowed, upper bound), SI
_BOUNDS = {"width_m": (0.0, False, math.inf), "speed_m_s": (0.0, False, math.inf),
           "moisture_pct": (0.0, True, 100.0), "depth_m": (0.0, False, math.inf),
           "draught_mean_N": (0.0, False, math.inf), "draught_std_N": (0.0, True, math.inf)}


class MeasuredDataError(ValueError):
    """A measured-data file is invalid; the message names the file, row, column, value and
    what is allowed (one problem per line)."""


@dataclass(frozen=True)
class MeasuredData:
    """Validated measured data.

    ``data`` columns: ``tool`` (name; a width without a tool list is labelled by its width in
    m, ``%g``), ``width_m``, ``speed_m_s`` [m/s], ``moisture_pct`` [%], ``depth_m`` [m],
    ``draught_mean_N``, ``draught_std_N`` [N], ``n`` (int), ``series`` (absolute path, or
    missing: test with ``pd.isna``), ``row`` (the row in the file), ``model`` (from
    ``moisture_to_model``, else missing).
    ``metadata``: the ``# key: value`` lines; ``units``: the sidecar's units as given.
    """

    data: pd.DataFrame
    metadata: dict
    path: Path
    units: dict = field(default_factory=dict)

    @property
    def n_kind(self) -> str:
        """What ``n`` counts: ``replicates`` (default) or ``samples`` (validated at load)."""
        return self.metadata.get("n_kind", "replicates")

    @property
    def synthetic(self) -> bool:
        """Whether the file says ``# synthetic: true``."""
        return self.metadata.get("synthetic", "").strip().lower() == "true"

    def provenance(self) -> dict:
        """``{"file", "sha256"}`` of the file (its path and the digest of its bytes): what a
        result made from it records, so that a report can tell whether it is this file's."""
        return dict(file=str(self.path),
                    sha256=hashlib.sha256(Path(self.path).read_bytes()).hexdigest())


class _Problem(Exception):
    def __init__(self, column, problem, value, allowed):
        super().__init__(problem)
        self.column, self.problem, self.value, self.allowed = column, problem, value, allowed


def units_path(path) -> Path:
    """The sidecar units file of ``path``: ``<path>.units.yaml``."""
    path = Path(path)
    return path.with_name(path.name + ".units.yaml")


def load_measured(path, tools=None, moisture_to_model=None) -> MeasuredData:
    """Read and validate a measured-data CSV (raises :class:`MeasuredDataError`).

    ``tools`` maps tool names to widths [m]: tool names must be among them and widths in the
    ``tool`` column are replaced by the name of the tool within 1 mm; ``width_m`` must agree
    with the tool's width within 1 mm. ``moisture_to_model`` maps moisture [%] to a model name;
    every row's moisture must have one. Row numbers: the header is row 1 (``#`` lines not
    counted), the first data row is row 2.
    """
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8-sig")  # a spreadsheet's BOM is not a header
    except FileNotFoundError:
        raise MeasuredDataError(f"{path}: file not found") from None
    except UnicodeDecodeError as e:
        raise MeasuredDataError(f"{path}: not UTF-8 text (byte {e.object[e.start]:#04x} at "
                                f"offset {e.start}); allowed: a CSV text file in UTF-8 (a "
                                f"spreadsheet saved as 'CSV UTF-8', not as a workbook)") from None
    if "\0" in text:
        line = text.count("\n", 0, text.index("\0")) + 1
        raise MeasuredDataError(f"{path}: line {line}: a NUL byte: a binary file, not text; "
                                f"allowed: a CSV text file in UTF-8")
    lines = text.splitlines(keepends=True)
    skip = 0
    metadata = {}
    while skip < len(lines) and (not lines[skip].strip() or lines[skip].startswith("#")):
        key, sep, value = lines[skip].lstrip("#").partition(":")
        if lines[skip].startswith("#") and sep and key.strip():
            if key.strip() in metadata:
                raise MeasuredDataError(f"{path}: line {skip + 1}: metadata key {key.strip()!r} "
                                        f"given twice; allowed: each key once")
            metadata[key.strip()] = value.strip()
        skip += 1
    kind = metadata.get("n_kind", "replicates")
    if kind not in N_KINDS:
        line = next(i + 1 for i in range(skip) if lines[i].lstrip("#").partition(":")[0].strip()
                    == "n_kind")
        raise MeasuredDataError(f"{path}: line {line}: metadata n_kind {kind!r}; allowed: "
                                f"{', '.join(N_KINDS)} (what the column n counts)")
    reader = csv.reader(io.StringIO("".join(lines[skip:])))
    records = [(reader.line_num, rec) for rec in reader if any(c.strip() for c in rec)]
    if not records:
        raise MeasuredDataError(f"{path}: no header row; required columns: {list(REQUIRED)}")
    units = _read_units(path)
    data = _validate(path, records, skip, units, tools, moisture_to_model)
    return MeasuredData(data, metadata, path, units)


def _read_units(path):
    sidecar = units_path(path)
    if not sidecar.is_file():
        return {}
    try:
        raw = yaml.safe_load(sidecar.read_text())
    except yaml.YAMLError as e:
        raise MeasuredDataError(f"{sidecar}: not valid YAML: {e}") from None
    if not isinstance(raw, dict):
        raise MeasuredDataError(f"{sidecar}: must map column names to units, e.g. "
                                f"{{draught_mean_N: kN}} (got {raw!r})")
    problems = []
    for column, unit in raw.items():
        if column not in UNITS:
            problems.append(f"{sidecar}: column {column!r}: takes no unit (got {unit!r}); "
                            f"allowed columns: {list(UNITS)}")
        elif unit not in UNITS[column]:
            problems.append(f"{sidecar}: column {column!r}: unknown unit (got {unit!r}); "
                            f"allowed: {', '.join(UNITS[column])}")
    if problems:
        raise MeasuredDataError("\n".join(problems))
    return dict(raw)


def _validate(path, records, skip, units, tools, moisture_to_model) -> pd.DataFrame:
    """The normalised DataFrame of ``records`` [(row, cells)], the first being the header."""
    header_row, header = records[0]
    header = [h.strip() for h in header]
    where = f"{path}: row {header_row} (line {header_row + skip}, header)"
    missing = [c for c in REQUIRED if c not in header]
    unknown = [c for c in header if c not in COLUMNS]
    twice = sorted({c for c in header if header.count(c) > 1})
    problems = [f"{where}, column {c!r}: missing required column; required: {list(REQUIRED)}"
                for c in missing]
    problems += [f"{where}, column {c!r}: unknown column; allowed: {list(COLUMNS)}"
                 for c in unknown]
    problems += [f"{where}, column {c!r}: given twice; allowed: each column once" for c in twice]
    half = [c for c in VERTICAL if c not in header]
    if len(half) == 1:
        problems.append(f"{where}, column {half[0]!r}: missing beside its pair; allowed: both "
                        f"{' and '.join(VERTICAL)}, or neither")
    if problems:
        raise MeasuredDataError("\n".join(problems))
    if len(records) == 1:
        raise MeasuredDataError(f"{path}: no data rows after the header (row {header_row})")
    rows, seen = [], {}
    for row, cells in records[1:]:
        where = f"{path}: row {row} (line {row + skip})"
        if len(cells) != len(header):
            problems.append(f"{where}: {len(cells)} cells (got {cells!r}); allowed: "
                            f"{len(header)} cells, one per header column")
            continue
        cell = dict(zip(header, (c.strip() for c in cells)))
        try:
            rec = _record(cell, units, tools, moisture_to_model, path.parent)
        except _Problem as p:
            problems.append(f"{where}, column {p.column!r}: {p.problem} (got {p.value!r}); "
                            f"allowed: {p.allowed}")
            continue
        key = (rec["tool"],) + tuple(round(rec[c], KEY_DECIMALS)
                                     for c in ("speed_m_s", "moisture_pct", "depth_m"))
        if key in seen:
            problems.append(
                f"{where}, columns 'tool', 'speed_m_s', 'moisture_pct', 'depth_m': duplicate "
                f"condition of row {seen[key]} (got tool {key[0]!r}, {key[1]:g} m/s, "
                f"{key[2]:g} %, {key[3]:g} m); allowed: one row per condition")
            continue
        seen[key] = row
        rows.append(dict(rec, row=row))
    if problems:
        raise MeasuredDataError("\n".join(problems))
    return pd.DataFrame(rows, columns=list(COLUMNS) + ["row", "model"])


def _record(cell, units, tools, moisture_to_model, base) -> dict:
    """One validated row in SI units (raises :class:`_Problem`)."""
    rec = {c: _quantity(c, cell[c], units.get(c, SI_UNITS[c])) for c in _BOUNDS}
    rec["n"] = _count(cell["n"])
    rec["tool"] = _tool(cell["tool"], rec["width_m"], cell["width_m"], units, tools)
    rec["model"] = _model(cell["moisture_pct"], rec["moisture_pct"], moisture_to_model)
    rec["series"] = _series(cell.get("series", ""), base)
    rec.update(_vertical(cell, units))
    return rec


def _vertical(cell, units):
    """The vertical force's mean and std [N] of a row, NaN where it was not measured."""
    given = [bool(cell.get(c, "")) for c in VERTICAL]
    if not any(given):
        return dict.fromkeys(VERTICAL, math.nan)
    if not all(given):
        column = VERTICAL[given.index(False)]
        raise _Problem(column, "empty cell beside its pair", "",
                       f"both {' and '.join(VERTICAL)} given, or both empty (not measured)")
    mean = _number(VERTICAL[0], cell[VERTICAL[0]], units.get(VERTICAL[0], "N"))
    std = _number(VERTICAL[1], cell[VERTICAL[1]], units.get(VERTICAL[1], "N"))
    if not std > 0:
        raise _Problem(VERTICAL[1], "zero or negative value", cell[VERTICAL[1]],
                       "a number > 0 N")
    return {VERTICAL[0]: mean, VERTICAL[1]: std}


def _number(column, text, unit):
    """``text`` as a float in ``unit`` converted to SI (finite)."""
    if not text:
        raise _Problem(column, "empty cell", text, f"a number in {unit}")
    try:
        value = float(text)
    except ValueError:
        raise _Problem(column, "not a number", text, f"a number in {unit}") from None
    if not math.isfinite(value):
        raise _Problem(column, "NaN or infinite", text, f"a finite number in {unit}")
    mul, div = UNITS[column][unit]
    return value * mul / div


def _quantity(column, text, unit):
    value = _number(column, text, unit)
    lo, inclusive, hi = _BOUNDS[column]
    si = SI_UNITS[column]
    allowed = f"a number {'>=' if inclusive else '>'} {lo:g} {si}" + (
        f" and <= {hi:g} {si}" if math.isfinite(hi) else "") + (
        f" (values in {unit}, converted to {si})" if unit != si else "")
    if value < lo or (value == lo and not inclusive) or value > hi:
        problem = ("zero value" if value == lo else
                   "negative value" if value < lo else "value too large")
        raise _Problem(column, problem, text, allowed)
    return value


def _count(text):
    allowed = "a whole number >= 1"
    try:
        value = float(text)
    except ValueError:
        raise _Problem("n", "not a number" if text else "empty cell", text, allowed) from None
    if not math.isfinite(value) or value != int(value) or value < 1:
        raise _Problem("n", "not a whole number >= 1", text, allowed)
    return int(value)


def _tool(text, width, width_text, units, tools):
    """The tool's name; checks ``width`` [m] (the cell ``width_text``) against it."""
    unit = units.get("width_m", "m")
    if not text:
        raise _Problem("tool", "empty cell", text, "a tool name or a width")
    try:
        given = _number("width_m", text, unit)
    except _Problem:
        given = None
    if given is not None and given <= 0:
        raise _Problem("tool", "a width must be > 0", text, f"a tool name or a width > 0 {unit}")
    if tools is None:
        name, expected = (text, None) if given is None else (f"{given:g}", given)
    else:
        known = ", ".join(f"{n} ({w:g} m)" for n, w in tools.items()) or "none"
        if given is None:
            if text not in tools:
                raise _Problem("tool", "unknown tool", text,
                               f"one of {known}, or one of their widths within 1 mm")
            name = text
        else:
            name = min(tools, key=lambda n: abs(tools[n] - given), default=None)
            if name is None or abs(tools[name] - given) > WIDTH_TOLERANCE_M + 1e-12:
                raise _Problem("tool", f"width {given:g} m matches no tool within 1 mm", text,
                               f"one of {known}, or one of their widths within 1 mm")
        expected = tools[name]
    if expected is not None and abs(width - expected) > WIDTH_TOLERANCE_M + 1e-12:
        raise _Problem("width_m", f"{width:g} m contradicts tool {name!r} ({expected:g} m)",
                       width_text, f"{expected:g} m within 1 mm")
    return name


def _model(text, moisture, moisture_to_model):
    if moisture_to_model is None:
        return None
    for key, model in moisture_to_model.items():
        if abs(float(key) - moisture) <= MOISTURE_TOLERANCE_PCT:
            return model
    known = ", ".join(f"{float(k):g} % ({m})" for k, m in moisture_to_model.items()) or "none"
    raise _Problem("moisture_pct", f"no model for moisture {moisture:g} %", text,
                   f"a mapped moisture: {known}")


def _series(text, base):
    """Absolute path of the series file (validated), or None (missing) for an empty cell."""
    if not text:
        return None
    path = Path(os.path.abspath(Path(base) / text))
    if not path.is_file():
        raise _Problem("series", f"series file not found: {path}", text,
                       "a path relative to the measured-data file, or an empty cell")
    try:
        load_series(path)
    except MeasuredDataError as e:
        raise _Problem("series", f"invalid series file: {e}", text,
                       "a CSV with columns travel_m,draught_N or time_s,draught_N") from None
    return str(path)


def load_series(path) -> pd.DataFrame:
    """A force time series: columns ``travel_m`` [m] or ``time_s`` [s], then ``draught_N`` [N]
    (raises :class:`MeasuredDataError`; rows counted with the header as row 1)."""
    path = Path(path)
    try:
        df = pd.read_csv(path, dtype=str, keep_default_na=False, skipinitialspace=True)
    except (OSError, pd.errors.ParserError, pd.errors.EmptyDataError) as e:
        raise MeasuredDataError(f"{path}: not a readable CSV: {e}") from None
    columns = [c.strip() for c in df.columns]
    if len(columns) != 2 or columns[0] not in SERIES_AXES or columns[1] != "draught_N":
        raise MeasuredDataError(f"{path}: row 1 (header): columns {columns}; allowed: "
                                f"travel_m,draught_N or time_s,draught_N")
    if df.empty:
        raise MeasuredDataError(f"{path}: no samples after the header; allowed: at least one row")
    df.columns = columns
    out = df.apply(pd.to_numeric, errors="coerce")
    bad = ~out.map(math.isfinite)
    if bad.to_numpy().any():
        i, j = next(zip(*bad.to_numpy().nonzero()))
        raise MeasuredDataError(f"{path}: row {i + 2}, column {columns[j]!r}: not a finite "
                                f"number (got {df.iat[i, j]!r}); allowed: a finite number")
    return out


def write_measured(df: pd.DataFrame, path, metadata=None):
    """Write measured data (SI units) in the format :func:`load_measured` reads, atomically.

    ``df`` has the :data:`REQUIRED` columns, optionally the :data:`VERTICAL` ones (NaN where
    not measured) and ``series`` (absolute paths or paths
    relative to the current folder, written relative to ``path``; None or empty for none) and
    the loader's ``row``/``model`` columns (not written). ``metadata`` values are written as
    ``# key: value`` lines (booleans as ``true``/``false``). The rows are validated as the
    loader would (without tool or moisture mappings) before anything is written.
    """
    path = Path(path)
    extra = [c for c in df.columns if c not in COLUMNS + DERIVED]
    missing = [c for c in REQUIRED if c not in df.columns]
    if extra or missing:
        raise MeasuredDataError(f"{path}: cannot write columns {list(df.columns)}: missing "
                                f"{missing}, unknown {extra}; allowed: {list(COLUMNS + DERIVED)}")
    if units_path(path).exists():
        raise MeasuredDataError(f"{path}: a units sidecar {units_path(path)} exists, but "
                                f"write_measured writes SI values; remove it or write elsewhere")
    lines = []
    for key, value in (metadata or {}).items():
        key = str(key).strip()
        value = str(value).lower() if isinstance(value, bool) else str(value).strip()
        if not key or ":" in key or "\n" in key or "\n" in value:
            raise MeasuredDataError(f"{path}: metadata {key!r}: {value!r}; allowed: a key "
                                    f"without ':' or line breaks, a value on one line")
        lines.append(f"# {key}: {value}\n")
    series = [_relative_series(s, path.parent) for s in df.get("series", [None] * len(df))]
    if sum(c in df.columns for c in VERTICAL) == 1:
        raise MeasuredDataError(f"{path}: cannot write one of {list(VERTICAL)} without the "
                                f"other; allowed: both, or neither")
    vertical = all(c in df.columns for c in VERTICAL) and bool(
        np.isfinite(df[VERTICAL[0]].to_numpy(float)).any())
    columns = (list(REQUIRED) + (list(VERTICAL) if vertical else [])
               + (["series"] if any(series) else []))
    records = [columns]
    for i, rec in enumerate(df[list(REQUIRED)].itertuples(index=False)):
        cells = [str(rec.tool)] + [_cell(x, float) for x in rec[1:-1]] + [_cell(rec.n, int)]
        if vertical:
            cells += [_cell(x, float) if np.isfinite(x) else ""
                      for x in df[list(VERTICAL)].iloc[i].to_numpy(float)]
        records.append(cells + ([series[i]] if any(series) else []))
    _validate(path, list(enumerate(records, start=1)), len(lines), {}, None, None)
    buf = io.StringIO()
    csv.writer(buf, lineterminator="\n").writerows(records)
    write_text_atomic(path, "".join(lines) + buf.getvalue())


def _relative_series(value, folder):
    if value is None or (isinstance(value, float) and math.isnan(value)) or value == "":
        return ""
    return os.path.relpath(os.path.abspath(value), os.path.abspath(folder))


def _cell(value, kind):
    """``value`` as written: ``repr`` of the float (exact round trip) or the whole number;
    anything else as text, which the validation then names."""
    try:
        x = float(value)
        return repr(x) if kind is float else (str(int(x)) if x == int(x) else str(value))
    except (TypeError, ValueError, OverflowError):
        return str(value)

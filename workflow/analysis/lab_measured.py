"""Measured lab shear strengths (the second kind of measurement, beside the draught forces of
:mod:`.measured`): one CSV row per tested normal stress.

File format::

    # source: direct shear box 60 x 60 mm, sandy soil, 15 % moisture
    moisture_pct,normal_stress_Pa,shear_strength_Pa,shear_strength_std_Pa,n,strength
    15,3000,2710,180,3,peak
    15,6000,4350,240,3,peak

* Metadata: the ``# key: value`` lines before the header (each key once), as in
  :mod:`.measured`; other lines before the header that start with ``#`` and blank lines are
  skipped.
* Columns (SI; ``strength`` is optional, no other column is allowed):

  =====================  ==========================================  ==============  ============
  column                 meaning                                     allowed         sidecar units
  =====================  ==========================================  ==============  ============
  moisture_pct           volumetric moisture of the soil             0 to 100 %      %, fraction
  normal_stress_Pa       normal stress on the shear plane            > 0             Pa, kPa, MPa
  shear_strength_Pa      mean shear strength at that stress          > 0             Pa, kPa, MPa
  shear_strength_std_Pa  standard deviation of the tests' strengths  > 0             Pa, kPa, MPa
  n                      tests behind the mean and std               integer >= 1    (none)
  strength               ``peak`` or ``residual`` (empty: peak)      peak, residual  (none)
  =====================  ==========================================  ==============  ============

* Units: the optional sidecar ``<file>.units.yaml`` maps columns to units, e.g.
  ``{normal_stress_Pa: kPa, shear_strength_Pa: kPa, shear_strength_std_Pa: kPa}``.
* Rows are counted as in :mod:`.measured`: the header is row 1 (``#`` lines not counted).
  Two rows of the same moisture, normal stress and strength are refused, as is a moisture
  without a soil model when a mapping is given.
"""
import csv
import io
import math
from dataclasses import dataclass
from pathlib import Path

import pandas as pd
import yaml

from .measured import KEY_DECIMALS, MeasuredDataError, _model, _Problem, units_path

REQUIRED = ("moisture_pct", "normal_stress_Pa", "shear_strength_Pa", "shear_strength_std_Pa",
            "n")
COLUMNS = REQUIRED + ("strength",)
STRENGTHS = ("peak", "residual")
_STRESS = {"Pa": 1.0, "kPa": 1e3, "MPa": 1e6}
UNITS = {"moisture_pct": {"%": 1.0, "fraction": 100.0}, "normal_stress_Pa": _STRESS,
         "shear_strength_Pa": _STRESS, "shear_strength_std_Pa": _STRESS}
SI_UNITS = {"moisture_pct": "%", "normal_stress_Pa": "Pa", "shear_strength_Pa": "Pa",
            "shear_strength_std_Pa": "Pa"}


@dataclass(frozen=True)
class LabData:
    """Validated lab strengths: ``data`` with the :data:`COLUMNS` (SI), ``row`` (in the file)
    and ``model`` (from the moisture mapping, else missing); the metadata lines."""

    data: pd.DataFrame
    metadata: dict
    path: Path


def load_lab_measured(path, moisture_to_model=None) -> LabData:
    """Read and validate a lab strength CSV (raises :class:`~.measured.MeasuredDataError`
    naming the file, the row, the column, the value and what is allowed)."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8-sig")
    except FileNotFoundError:
        raise MeasuredDataError(f"{path}: file not found") from None
    except UnicodeDecodeError as e:
        raise MeasuredDataError(f"{path}: not UTF-8 text (byte {e.object[e.start]:#04x} at "
                                f"offset {e.start}); allowed: a CSV text file in UTF-8") from None
    lines = text.splitlines(keepends=True)
    head = 0
    metadata = {}
    for head, line in enumerate(lines):
        if line.strip() and not line.startswith("#"):
            break
        key, colon, value = line.lstrip("#").partition(":")
        if line.startswith("#") and colon and key.strip():
            if key.strip() in metadata:
                raise MeasuredDataError(f"{path}: line {head + 1}: metadata key "
                                        f"{key.strip()!r} given twice; allowed: each key once")
            metadata[key.strip()] = value.strip()
    else:
        raise MeasuredDataError(f"{path}: no header row; required columns: {list(REQUIRED)}")
    reader = csv.reader(io.StringIO("".join(lines[head:])))
    records = [(reader.line_num, cells) for cells in reader if any(c.strip() for c in cells)]
    data = _rows(path, records, head, _units(path), moisture_to_model)
    return LabData(data, metadata, path)


def _units(path):
    """The units the sidecar of ``path`` gives its columns (validated; {} without one)."""
    sidecar = units_path(path)
    try:
        given = yaml.safe_load(sidecar.read_text()) if sidecar.is_file() else {}
    except yaml.YAMLError as e:
        raise MeasuredDataError(f"{sidecar}: not valid YAML: {e}") from None
    if not isinstance(given, dict):
        raise MeasuredDataError(f"{sidecar}: must map column names to units, e.g. "
                                f"{{normal_stress_Pa: kPa}} (got {given!r})")
    wrong = [f"{sidecar}: column {c!r}: " + (
        f"unknown unit (got {u!r}); allowed: {', '.join(UNITS[c])}" if c in UNITS else
        f"takes no unit (got {u!r}); allowed columns: {list(UNITS)}")
        for c, u in given.items() if u not in UNITS.get(c, {})]
    if wrong:
        raise MeasuredDataError("\n".join(wrong))
    return given


def _rows(path, records, head, units, moisture_to_model) -> pd.DataFrame:
    """The validated rows of ``records`` [(row, cells)], the header first."""
    header_row, header = records[0]
    header = [h.strip() for h in header]
    where = f"{path}: row {header_row} (line {head + header_row}, header)"
    problems = [f"{where}, column {c!r}: missing required column; required: {list(REQUIRED)}"
                for c in REQUIRED if c not in header]
    problems += [f"{where}, column {c!r}: unknown column; allowed: {list(COLUMNS)}"
                 for c in header if c not in COLUMNS]
    problems += [f"{where}, column {c!r}: given twice; allowed: each column once"
                 for c in sorted({c for c in header if header.count(c) > 1})]
    if not problems and len(records) == 1:
        problems.append(f"{path}: no data rows after the header (row {header_row})")
    if problems:
        raise MeasuredDataError("\n".join(problems))
    parsed = [(row, f"{path}: row {row} (line {head + row})",
               _parsed(header, cells, units, moisture_to_model)) for row, cells in records[1:]]
    problems = [f"{where}{rec}" for _, where, rec in parsed if isinstance(rec, str)]
    first = {}
    for row, where, rec in parsed:
        if isinstance(rec, dict):
            key = (round(rec["moisture_pct"], KEY_DECIMALS),
                   round(rec["normal_stress_Pa"], KEY_DECIMALS), rec["strength"])
            if key in first:
                problems.append(
                    f"{where}, columns 'moisture_pct', 'normal_stress_Pa', 'strength': duplicate "
                    f"of row {first[key]} (got {key[0]:g} %, {key[1]:g} Pa, {key[2]}); allowed: "
                    f"one row per moisture, stress and strength")
            first.setdefault(key, row)
            rec["row"] = row
    if problems:
        raise MeasuredDataError("\n".join(problems))
    return pd.DataFrame([rec for _, _, rec in parsed], columns=list(COLUMNS) + ["model", "row"])


def _parsed(header, cells, units, moisture_to_model):
    """One row as a record in SI units, or what is wrong with it (the text after the row's
    place in the file)."""
    if len(cells) != len(header):
        return (f": {len(cells)} cells (got {cells!r}); allowed: {len(header)} cells, one per "
                f"header column")
    try:
        return _record(dict(zip(header, (c.strip() for c in cells))), units, moisture_to_model)
    except _Problem as p:
        return f", column {p.column!r}: {p.problem} (got {p.value!r}); allowed: {p.allowed}"


def _positive(column, text, unit, lowest=0.0, upper=math.inf):
    """``text`` in ``unit`` as SI, finite and in ``(lowest, upper]`` (``[0, upper]`` for the
    moisture)."""
    si = SI_UNITS[column]
    inclusive = column == "moisture_pct"
    allowed = (f"a number {'>=' if inclusive else '>'} {lowest:g} {si}"
               + (f" and <= {upper:g} {si}" if math.isfinite(upper) else "")
               + (f" (values in {unit}, converted to {si})" if unit != si else ""))
    try:
        value = float(text) * UNITS[column][unit]
    except ValueError:
        raise _Problem(column, "empty cell" if not text else "not a number", text,
                       allowed) from None
    if not math.isfinite(value):
        raise _Problem(column, "NaN or infinite", text, allowed)
    if value < lowest or (value == lowest and not inclusive) or value > upper:
        problem = ("value too large" if value > upper else
                   "zero value" if value == lowest else "negative value")
        raise _Problem(column, problem, text, allowed)
    return value


def _record(cell, units, moisture_to_model) -> dict:
    """One row in SI units (raises :class:`~.measured._Problem`)."""
    rec = {c: _positive(c, cell[c], units.get(c, SI_UNITS[c]),
                        upper=100.0 if c == "moisture_pct" else math.inf) for c in SI_UNITS}
    text = cell["n"]
    try:
        count = float(text)
    except ValueError:
        count = math.nan
    if not (math.isfinite(count) and count == int(count) and count >= 1):
        raise _Problem("n", "not a whole number >= 1", text, "a whole number >= 1")
    rec["n"] = int(count)
    rec["strength"] = cell.get("strength", "") or "peak"
    if rec["strength"] not in STRENGTHS:
        raise _Problem("strength", "unknown strength", cell["strength"],
                       f"{', '.join(STRENGTHS)} or an empty cell (peak)")
    rec["model"] = _model(cell["moisture_pct"], rec["moisture_pct"], moisture_to_model)
    return rec

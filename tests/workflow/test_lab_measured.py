"""Measured lab strengths: a valid file loads in SI units; every broken rule is named with the
file, the row, the column and what is allowed; a bad file stops `soilbin labtest` before it
runs or writes anything."""
import math

import pytest

from soilbin.workflow.analysis.lab_measured import load_lab_measured
from soilbin.workflow.analysis.labtest import measured_fits
from soilbin.workflow.analysis.measured import MeasuredDataError
from soilbin.workflow.cli import main

from tiny import tiny_config

HEADER = "moisture_pct,normal_stress_Pa,shear_strength_Pa,shear_strength_std_Pa,n,strength\n"
GOOD = HEADER + "15,3000,2900,150,3,peak\n15,6000,4650,200,3,\n15,9000,6390,260,3,peak\n" \
    "15,6000,3900,180,3,residual\n2,6000,3500,150,2,peak\n"
MAPPING = {2.0: "friction", 15.0: "cohesion"}


def _write(tmp_path, text, units=None):
    path = tmp_path / "lab.csv"
    path.write_text(text)
    if units is not None:
        (tmp_path / "lab.csv.units.yaml").write_text(units)
    return path


def test_a_valid_file_loads_with_models_strengths_and_si_units(tmp_path):
    text = "# source: synthetic test data\n" + GOOD.replace("3000,2900,150", "3,2.9,0.15")
    lab = load_lab_measured(_write(tmp_path, text, "{normal_stress_Pa: kPa}\n"), MAPPING)
    d = lab.data
    assert lab.metadata == {"source": "synthetic test data"}
    assert d.normal_stress_Pa.tolist()[0] == 3000.0  # kPa converted
    assert d.shear_strength_Pa.tolist()[0] == 2.9  # no unit given: Pa as written
    assert d.strength.tolist() == ["peak", "peak", "peak", "residual", "peak"]  # empty: peak
    assert d.model.tolist() == ["cohesion"] * 4 + ["friction"]
    assert d.row.tolist() == [2, 3, 4, 5, 6]


def test_measured_fits_use_the_given_errors(tmp_path):
    fits = measured_fits(load_lab_measured(_write(tmp_path, GOOD), MAPPING), "cohesion")
    assert set(fits) == {"peak"}  # one residual row only: no fit
    peak = fits["peak"]
    assert peak.fit.absolute and peak.n == 3
    assert peak.phi_deg == pytest.approx(math.degrees(math.atan((6390 - 2900) / 6000)), abs=0.5)


@pytest.mark.parametrize("text, expected", [
    (HEADER.replace(",n,", ",count,"), "row 1 (line 1, header), column 'n': missing required "
                                       "column"),
    (HEADER.replace("strength\n", "strength,depth_m\n") + "15,3000,2900,150,3,peak,0.1\n",
     "column 'depth_m': unknown column; allowed:"),
    (HEADER, "no data rows after the header (row 1)"),
    (HEADER + "15,abc,2900,150,3,peak\n", "row 2 (line 2), column 'normal_stress_Pa': not a "
                                          "number (got 'abc'); allowed: a number > 0 Pa"),
    (HEADER + "15,-3000,2900,150,3,peak\n", "column 'normal_stress_Pa': negative value"),
    (HEADER + "15,3000,2900,0,3,peak\n", "column 'shear_strength_std_Pa': zero value (got '0')"),
    (HEADER + "150,3000,2900,10,3,peak\n", "column 'moisture_pct': value too large (got '150');"
                                           " allowed: a number >= 0 % and <= 100 %"),
    (HEADER + "15,3000,2900,10,2.5,peak\n", "column 'n': not a whole number >= 1 (got '2.5')"),
    (HEADER + "15,3000,2900,10,3,ultimate\n", "column 'strength': unknown strength (got "
                                              "'ultimate'); allowed: peak, residual"),
    (HEADER + "15,3000,2900,10,3,peak\n15,3000,2800,10,3,\n",
     "row 3 (line 3), columns 'moisture_pct', 'normal_stress_Pa', 'strength': duplicate of row 2"),
    (HEADER + "7,3000,2900,10,3,peak\n", "column 'moisture_pct': no model for moisture 7 %"),
    (HEADER + "15,3000,2900,10,3\n", "row 2 (line 2): 5 cells"),
    ("# note\n" + HEADER + "15,3000,nan,10,3,peak\n",
     "row 2 (line 3), column 'shear_strength_Pa': NaN or infinite"),
])
def test_every_broken_rule_names_file_row_column_and_what_is_allowed(tmp_path, text, expected):
    path = _write(tmp_path, text)
    with pytest.raises(MeasuredDataError) as e:
        load_lab_measured(path, MAPPING)
    assert str(e.value).startswith(str(path))
    assert expected in str(e.value)


def test_a_bad_units_sidecar_names_its_column_and_the_allowed_units(tmp_path):
    path = _write(tmp_path, GOOD, "{normal_stress_Pa: psi, n: kPa}\n")
    with pytest.raises(MeasuredDataError) as e:
        load_lab_measured(path, MAPPING)
    assert "column 'normal_stress_Pa': unknown unit (got 'psi'); allowed: Pa, kPa, MPa" in \
        str(e.value)
    assert "column 'n': takes no unit" in str(e.value)


def test_a_bad_lab_file_stops_the_labtest_verb_before_anything_is_written(tmp_path, capsys):
    config = tiny_config(tmp_path)
    bad = _write(tmp_path, HEADER + "15,3000,2900,150,3,ultimate\n")
    results = tmp_path / "results"
    status = main(["labtest", "shear", "--config", str(config), "--preset", "tiny",
                   "--results", str(results), "--measured-lab", str(bad)])
    assert status == 2
    err = capsys.readouterr().err
    assert f"error: {bad}: row 2 (line 2), column 'strength': unknown strength" in err
    assert not results.exists()

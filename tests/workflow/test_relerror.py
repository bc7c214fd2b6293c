"""Relative error tables: signed and unsigned values, joins, Markdown, CSV and netCDF."""
import json

import numpy as np
import pandas as pd
import pytest
import xarray as xr

from soilbin.workflow.analysis.measured import load_measured, write_measured
from soilbin.workflow.analysis.relerror import (
    compare,
    signed_error,
    table,
    to_markdown,
    unsigned_error,
    write_csv,
    write_netcdf,
)

TOOLS = {"small": 0.100, "medium": 0.230, "large": 0.300}
MOISTURE = {2.0: "friction", 15.0: "cohesion"}
SPEEDS = (0.5, 1.0, 2.0)
# Table 2 of the study: signed relative errors [%] per tool, model and speed
TABLE2 = {("small", "friction"): (17.52, 4.23, 15.92), ("small", "cohesion"): (5.25, -2.70, 7.36),
          ("medium", "friction"): (14.30, 5.82, -1.73),
          ("medium", "cohesion"): (-3.82, -5.82, 2.47),
          ("large", "friction"): (-1.75, -5.49, -2.84),
          ("large", "cohesion"): (-24.65, -28.82, -24.59)}
MODEL_MOISTURE = {"friction": 2.0, "cohesion": 15.0}


def measured_file(tmp_path, draught, metadata=None):
    """A measured file with ``draught[(tool, model, speed)]`` [N] (std 10 N, n 50)."""
    rows = [dict(tool=t, width_m=TOOLS[t], speed_m_s=v, moisture_pct=MODEL_MOISTURE[m],
                 depth_m=0.15, draught_mean_N=f, draught_std_N=10.0, n=50)
            for (t, m, v), f in draught.items()]
    path = tmp_path / "measured.csv"
    write_measured(pd.DataFrame(rows), path, metadata or {"synthetic": True})
    return load_measured(path, TOOLS, MOISTURE)


def simulated(draught):
    return pd.DataFrame([dict(tool=t, model=m, speed_m_s=v, draught_mean_N=f)
                         for (t, m, v), f in draught.items()])


def table2_case(tmp_path):
    """Measured 1000 N (x a factor per tool) and simulated values giving Table 2 exactly."""
    base = {"small": 400.0, "medium": 1000.0, "large": 1600.0}
    meas, sim = {}, {}
    for (t, m), errors in TABLE2.items():
        for v, e in zip(SPEEDS, errors):
            meas[t, m, v] = base[t]
            sim[t, m, v] = base[t] * (1 + e / 100)
    return simulated(sim), measured_file(tmp_path, meas)


def test_signed_and_unsigned_by_hand():
    s, m = [110.0, 90.0, 150.0, 100.0], [100.0, 100.0, 100.0, 150.0]
    assert signed_error(s, m) == pytest.approx([10.0, -10.0, 50.0, -100 / 3])
    assert unsigned_error(s, m) == pytest.approx((10 + 10 + 50 + 100 / 3) / 4)
    assert unsigned_error([90.0, 110.0], [100.0, 100.0]) == pytest.approx(10.0)  # no cancelling
    with pytest.raises(ValueError, match="> 0"):
        signed_error([1.0], [0.0])
    with pytest.raises(ValueError, match="n >= 1"):
        unsigned_error([], [])


def test_table2_layout_signs_and_unsigned_aggregates(tmp_path):
    sim, meas = table2_case(tmp_path)
    errors = compare(sim, meas)
    t = table(errors)
    assert t.index.tolist() == list(TABLE2)
    assert t.columns.tolist() == [("DEM", "0.5"), ("DEM", "1"), ("DEM", "2"), ("DEM", "RE")]
    for key, expected in TABLE2.items():
        assert t.loc[key, "DEM"][["0.5", "1", "2"]].tolist() == pytest.approx(expected)
    assert t.loc[("small", "friction"), ("DEM", "RE")] == pytest.approx((17.52 + 4.23 + 15.92) / 3)
    assert t.loc[("large", "cohesion"), ("DEM", "RE")] == pytest.approx((24.65 + 28.82 + 24.59) / 3)
    per_model = errors.unsigned(("model",)).set_index("model").unsigned_re_pct
    assert per_model["friction"] == pytest.approx(69.60 / 9)
    assert per_model["cohesion"] == pytest.approx(105.48 / 9)
    overall = errors.unsigned(())
    assert overall.n.tolist() == [18]
    assert overall.unsigned_re_pct.tolist() == pytest.approx([175.08 / 18])
    assert errors.unmatched.empty


def test_simulated_equal_to_measured_gives_zero_everywhere(tmp_path):
    draught = {(t, m, v): 100.0 + 10 * v for t in TOOLS for m in MODEL_MOISTURE for v in SPEEDS}
    errors = compare(simulated(draught), measured_file(tmp_path, draught))
    assert (table(errors).to_numpy() == 0).all()
    assert (errors.conditions.signed_re_pct == 0).all()
    assert (errors.unsigned(("model",)).unsigned_re_pct == 0).all()
    ds = write_and_open(errors, tmp_path / "zero.nc")
    assert float(np.abs(ds.signed_relative_error).max()) == 0.0
    assert float(ds.unsigned_relative_error_overall.sel(source="DEM")) == 0.0


def test_unmatched_conditions_are_reported_not_dropped(tmp_path):
    meas = {("small", "friction", 0.5): 100.0, ("medium", "friction", 1.0): 200.0,
            ("large", "cohesion", 2.0): 300.0}
    sim = {("small", "friction", 0.5): 110.0, ("medium", "friction", 1.0): 180.0,
           ("medium", "cohesion", 1.0): 999.0}
    errors = compare(simulated(sim), measured_file(tmp_path, meas))
    assert len(errors.conditions) == 2
    u = errors.unmatched
    assert u[["source", "side", "tool", "model", "speed_m_s"]].values.tolist() == [
        ["DEM", "simulated only", "medium", "cohesion", 1.0],
        ["DEM", "measured only", "large", "cohesion", 2.0]]
    assert pd.isna(u.measured_row[0]) and u.measured_row[1] == 4
    md = to_markdown(errors)
    assert "- simulated only (DEM): medium / cohesion at 1 m/s" in md
    assert "- measured only (DEM): large / cohesion at 2 m/s (measured row 4)" in md
    ds = write_and_open(errors, tmp_path / "u.nc")
    assert json.loads(ds.attrs["unmatched_conditions"]) == [
        dict(source="DEM", side="simulated only", tool="medium", model="cohesion", speed_m_s=1.0,
             measured_row=None),
        dict(source="DEM", side="measured only", tool="large", model="cohesion", speed_m_s=2.0,
             measured_row=4)]


def test_speeds_join_after_unit_conversion(tmp_path):
    path = tmp_path / "kmh.csv"
    path.write_text("tool,width_m,speed_m_s,moisture_pct,depth_m,draught_mean_N,draught_std_N,n\n"
                    "medium,0.23,1.8,15,0.15,0.2,0.01,10\n")
    (tmp_path / "kmh.csv.units.yaml").write_text("speed_m_s: km/h\ndraught_mean_N: kN\n"
                                                 "draught_std_N: kN\n")
    meas = load_measured(path, TOOLS, MOISTURE)
    errors = compare(simulated({("medium", "cohesion", 0.5): 250}), meas)  # ints are fine
    assert errors.conditions.signed_re_pct.tolist() == pytest.approx([25.0])
    assert errors.unmatched.empty


def test_second_source_is_shown_beside_the_dem(tmp_path):
    meas = {("medium", "cohesion", 1.0): 200.0, ("medium", "cohesion", 2.0): 400.0}
    dem = simulated({("medium", "cohesion", 1.0): 220.0, ("medium", "cohesion", 2.0): 300.0})
    ana = simulated({("medium", "cohesion", 1.0): 190.0})
    errors = compare(dem, measured_file(tmp_path, meas), second=ana, labels=("DEM", "McKyes"))
    t = table(errors)
    assert t.loc[("medium", "cohesion"), "DEM"].tolist() == pytest.approx([10.0, -25.0, 17.5])
    row = t.loc[("medium", "cohesion"), "McKyes"]
    assert row["1"] == pytest.approx(-5.0) and np.isnan(row["2"]) and row["RE"] == 5.0
    assert errors.unmatched.values.tolist()[0][:2] == ["McKyes", "measured only"]
    md = to_markdown(errors)
    assert "| medium | cohesion | 10.00 | -25.00 | 17.50 | -5.00 | n/a | 5.00 |" in md
    assert "McKyes 1 m/s" in md and "DEM RE (unsigned)" in md
    with pytest.raises(ValueError, match="different labels"):
        compare(dem, errors.measured, second=ana, labels=("DEM", "DEM"))


def test_invalid_inputs(tmp_path):
    meas = measured_file(tmp_path, {("small", "friction", 0.5): 100.0})
    dup = simulated({("small", "friction", 0.5): 1.0}).pipe(lambda d: pd.concat([d, d]))
    with pytest.raises(ValueError, match="repeat a condition"):
        compare(dup, meas)
    with pytest.raises(ValueError, match=r"missing columns \['draught_mean_N'\]"):
        compare(pd.DataFrame(dict(tool=["small"], model=["friction"], speed_m_s=[0.5])), meas)
    with pytest.raises(ValueError, match="finite"):
        compare(simulated({("small", "friction", 0.5): np.nan}), meas)
    no_models = load_measured(meas.path)
    with pytest.raises(ValueError, match="moisture_to_model"):
        compare(simulated({("small", "friction", 0.5): 1.0}), no_models)


def test_markdown_caption_and_values(tmp_path):
    sim, meas = table2_case(tmp_path)
    md = to_markdown(compare(sim, meas))
    caption = md.splitlines()[0]
    assert "signed per-condition error 100 (S - M)/M" in caption
    assert "unsigned relative error of eq. (1)" in caption and "SYNTHETIC" in caption
    assert "| small | friction | 17.52 | 4.23 | 15.92 | 12.56 |" in md
    assert "| large | cohesion | -24.65 | -28.82 | -24.59 | 26.02 |" in md
    assert "| DEM | friction | 9 | 7.73 |" in md and "| DEM | all | 18 | 9.73 |" in md


def test_csv_output(tmp_path):
    sim, meas = table2_case(tmp_path)
    write_csv(compare(sim, meas), tmp_path / "re.csv")
    df = pd.read_csv(tmp_path / "re.csv")
    assert list(df.columns) == ["tool", "model", "source", "signed_re_pct_at_0.5_m_s",
                                "signed_re_pct_at_1_m_s", "signed_re_pct_at_2_m_s",
                                "unsigned_re_pct"]
    row = df[(df.tool == "medium") & (df.model == "friction")].iloc[0]
    assert row.source == "DEM"
    assert row.iloc[3:6].tolist() == pytest.approx([14.30, 5.82, -1.73])
    assert row.unsigned_re_pct == pytest.approx((14.30 + 5.82 + 1.73) / 3)


def write_and_open(errors, path):
    write_netcdf(errors, path)
    with xr.open_dataset(path, engine="netcdf4") as ds:
        return ds.load()


def test_netcdf_output(tmp_path):
    sim, meas = table2_case(tmp_path)
    meas_small = {k: v for k, v in meas.data.set_index(["tool", "model", "speed_m_s"])
                  .draught_mean_N.items() if k[0] == "small"}
    ds = write_and_open(compare(sim, meas), tmp_path / "re.nc")
    assert ds.signed_relative_error.dims == ("source", "tool", "model", "speed")
    assert ds.tool.values.tolist() == ["small", "medium", "large"]
    assert ds.model.values.tolist() == ["friction", "cohesion"]
    assert ds.speed.values.tolist() == list(SPEEDS) and ds.speed.attrs["units"] == "m s-1"
    e = ds.signed_relative_error.sel(source="DEM", tool="large", model="cohesion")
    assert e.values.tolist() == pytest.approx([-24.65, -28.82, -24.59])
    assert e.attrs["units"] == "percent" and "signed" in e.attrs["long_name"]
    assert ds.measured_draught.attrs["units"] == "N"
    assert ds.measured_draught.sel(tool="small", model="friction", speed=0.5) == \
        meas_small["small", "friction", 0.5]
    assert float(ds.unsigned_relative_error.sel(source="DEM", tool="medium", model="cohesion")) \
        == pytest.approx((3.82 + 5.82 + 2.47) / 3)
    assert ds.unsigned_relative_error_model.sel(source="DEM").values.tolist() == \
        pytest.approx([69.60 / 9, 105.48 / 9])
    assert "unsigned" in ds.unsigned_relative_error.attrs["long_name"]
    assert ds.attrs["measured_synthetic"] == 1 and ds.attrs["Conventions"] == "CF-1.8"
    assert json.loads(ds.attrs["measured_metadata"]) == {"synthetic": "true"}
    assert json.loads(ds.attrs["unmatched_conditions"]) == []
    assert not [p for p in tmp_path.iterdir() if p.name.endswith(".tmp")]

"""Measured-data files: loading, validation messages, units, writing."""
import os

import pandas as pd
import pytest

from soilbin.workflow.analysis.measured import (
    MeasuredDataError,
    load_measured,
    load_series,
    units_path,
    write_measured,
)

TOOLS = {"small": 0.100, "medium": 0.230, "large": 0.300}
MOISTURE = {2.0: "friction", 15.0: "cohesion"}
HEADER = "tool,width_m,speed_m_s,moisture_pct,depth_m,draught_mean_N,draught_std_N,n"
META = "# synthetic: true\n# generator: soilbin synth (test)\n"
ROWS = ["small,0.1,0.5,2,0.15,120.5,10.2,100",
        "0.23,0.23,1,15,0.15,410,30,80",
        "large,0.3,2,2,0.15,650,45.5,60"]


def write(tmp_path, rows, header=HEADER, meta=META, units=None, name="m.csv"):
    path = tmp_path / name
    path.write_text(meta + header + "\n" + "\n".join(rows) + "\n")
    if units is not None:
        units_path(path).write_text(units)
    return path


def load(path, **kw):
    return load_measured(path, tools=TOOLS, moisture_to_model=MOISTURE, **kw)


def test_load_normalises_tools_models_and_reads_metadata(tmp_path):
    md = load(write(tmp_path, ROWS))
    d = md.data
    assert list(d.columns) == ["tool", "width_m", "speed_m_s", "moisture_pct", "depth_m",
                               "draught_mean_N", "draught_std_N", "n", "vertical_mean_N",
                               "vertical_std_N", "series", "row", "model"]
    assert d.vertical_mean_N.isna().all()  # not measured
    assert d.tool.tolist() == ["small", "medium", "large"]  # 0.23 m names the medium sweep
    assert d.model.tolist() == ["friction", "cohesion", "friction"]
    assert d.row.tolist() == [2, 3, 4]
    assert d.n.tolist() == [100, 80, 60] and d.n.dtype.kind == "i"
    assert d.draught_mean_N.tolist() == [120.5, 410.0, 650.0]
    assert d.series.isna().all()
    assert md.metadata == {"synthetic": "true", "generator": "soilbin synth (test)"}
    assert md.synthetic and md.units == {}


def test_without_mappings_widths_label_tools_and_models_are_none(tmp_path):
    d = load_measured(write(tmp_path, ROWS, meta="")).data
    assert d.tool.tolist() == ["small", "0.23", "large"]
    assert d.model.isna().all()


def expect(path, text, **kw):
    with pytest.raises(MeasuredDataError) as e:
        load(path, **kw)
    assert text in str(e.value), str(e.value)
    return str(e.value)


def test_missing_column_names_the_header_row(tmp_path):
    path = write(tmp_path, [r.rsplit(",", 1)[0] for r in ROWS], header=HEADER.rsplit(",", 1)[0])
    expect(path, f"{path}: row 1 (line 3, header), column 'n': missing required column; "
                 f"required: ['tool', ")


def test_unknown_column(tmp_path):
    path = write(tmp_path, [r + ",x" for r in ROWS], header=HEADER + ",notes")
    expect(path, "row 1 (line 3, header), column 'notes': unknown column; allowed: ['tool'")


def test_negative_force(tmp_path):
    rows = [ROWS[0], ROWS[1].replace(",410,", ",-410,"), ROWS[2]]
    path = write(tmp_path, rows)
    expect(path, f"{path}: row 3 (line 5), column 'draught_mean_N': negative value "
                 f"(got '-410'); allowed: a number > 0 N")


@pytest.mark.parametrize("column, old, new, text", [
    ("draught_mean_N", ",120.5,", ",0,", "zero value (got '0'); allowed: a number > 0 N"),
    ("draught_std_N", ",10.2,", ",-1,", "negative value (got '-1'); allowed: a number >= 0 N"),
    ("draught_std_N", ",10.2,", ",nan,", "NaN or infinite (got 'nan'); allowed: a finite number"),
    ("speed_m_s", ",0.5,", ",fast,", "not a number (got 'fast'); allowed: a number in m/s"),
    ("depth_m", ",0.15,", ",,", "empty cell (got ''); allowed: a number in m"),
    ("moisture_pct", ",2,", ",120,", "value too large (got '120')"),
    ("n", ",100", ",0", "not a whole number >= 1 (got '0'); allowed: a whole number >= 1"),
    ("n", ",100", ",2.5", "not a whole number >= 1 (got '2.5')"),
])
def test_bad_cells_name_row_column_value_and_allowed(tmp_path, column, old, new, text):
    path = write(tmp_path, [ROWS[0].replace(old, new, 1)] + ROWS[1:])
    expect(path, f"{path}: row 2 (line 4), column '{column}': {text}")


def test_unknown_tool_lists_the_tools(tmp_path):
    path = write(tmp_path, ROWS[:2] + ["huge,0.5,2,2,0.15,650,45.5,60"])
    expect(path, "row 4 (line 6), column 'tool': unknown tool (got 'huge'); allowed: one of "
                 "small (0.1 m), medium (0.23 m), large (0.3 m), or one of their widths "
                 "within 1 mm")


def test_width_matching_no_tool(tmp_path):
    path = write(tmp_path, ["0.25,0.25,2,2,0.15,650,45.5,60"], meta="")
    expect(path, "row 2 (line 2), column 'tool': width 0.25 m matches no tool within 1 mm "
                 "(got '0.25')")


def test_width_within_1_mm_names_the_tool(tmp_path):
    md = load(write(tmp_path, ["0.2309,0.2309,2,2,0.15,650,45.5,60"]))
    assert md.data.tool.tolist() == ["medium"] and md.data.width_m.tolist() == [0.2309]


def test_width_contradicting_the_named_tool(tmp_path):
    path = write(tmp_path, ["medium,0.3,2,2,0.15,650,45.5,60"])
    expect(path, "row 2 (line 4), column 'width_m': 0.3 m contradicts tool 'medium' (0.23 m) "
                 "(got '0.3'); allowed: 0.23 m within 1 mm")


def test_moisture_without_model(tmp_path):
    path = write(tmp_path, ["small,0.1,0.5,7,0.15,120.5,10.2,100"])
    expect(path, "row 2 (line 4), column 'moisture_pct': no model for moisture 7 % (got '7'); "
                 "allowed: a mapped moisture: 2 % (friction), 15 % (cohesion)")


def test_duplicate_condition_also_through_a_width(tmp_path):
    path = write(tmp_path, ROWS + ["medium,0.23,1.0,15.0,0.150,400,30,80"])
    expect(path, "row 5 (line 7), columns 'tool', 'speed_m_s', 'moisture_pct', 'depth_m': "
                 "duplicate condition of row 3 (got tool 'medium', 1 m/s, 15 %, 0.15 m); "
                 "allowed: one row per condition")


def test_wrong_cell_count(tmp_path):
    path = write(tmp_path, ROWS + ["small,0.1,2"])
    expect(path, "row 5 (line 7): 3 cells (got ['small', '0.1', '2']); allowed: 8 cells")


def test_all_problems_are_reported_one_per_line(tmp_path):
    rows = [ROWS[0].replace(",120.5,", ",-1,"), ROWS[1].replace(",1,", ",x,"), ROWS[2]]
    message = expect(write(tmp_path, rows), "row 2 (line 4), column 'draught_mean_N'")
    assert "row 3 (line 5), column 'speed_m_s'" in message
    assert len(message.splitlines()) == 2


def test_blank_lines_count_as_rows(tmp_path):
    path = write(tmp_path, [ROWS[0], "", ROWS[1].replace(",410,", ",-410,")], meta="")
    expect(path, "row 4 (line 4), column 'draught_mean_N'")


def test_series_files(tmp_path):
    (tmp_path / "series").mkdir()
    (tmp_path / "series" / "a.csv").write_text("travel_m,draught_N\n0.0,10\n0.1,12.5\n")
    path = write(tmp_path, [ROWS[0] + ",series/a.csv", ROWS[1] + ","], header=HEADER + ",series")
    d = load(path).data
    assert d.series[0] == os.path.abspath(tmp_path / "series" / "a.csv")
    assert pd.isna(d.series[1])
    s = load_series(d.series[0])
    assert list(s.columns) == ["travel_m", "draught_N"] and s.draught_N.tolist() == [10.0, 12.5]


def test_missing_series_file(tmp_path):
    path = write(tmp_path, [ROWS[0] + ",series/none.csv"], header=HEADER + ",series")
    expect(path, f"{path}: row 2 (line 4), column 'series': series file not found: "
                 f"{os.path.abspath(tmp_path / 'series' / 'none.csv')} (got 'series/none.csv')")


def test_invalid_series_file(tmp_path):
    (tmp_path / "b.csv").write_text("time_s,force\n0,1\n")
    path = write(tmp_path, [ROWS[0] + ",b.csv"], header=HEADER + ",series")
    expect(path, "row 2 (line 4), column 'series': invalid series file: ")
    (tmp_path / "b.csv").write_text("time_s,draught_N\n0,1\n0.1,oops\n")
    with pytest.raises(MeasuredDataError, match=r"row 3, column 'draught_N': not a finite number "
                                                r"\(got 'oops'\)"):
        load_series(tmp_path / "b.csv")


def test_sidecar_units_are_converted_to_si(tmp_path):
    rows = ["230,230,7.2,0.15,150,0.41,0.03,80",  # medium by its width in mm, 2 m/s, 15 %
            "small,100,1.8,0.02,150,0.1205,0.0102,100"]
    units = ("width_m: mm\ndepth_m: mm\nspeed_m_s: km/h\nmoisture_pct: fraction\n"
             "draught_mean_N: kN\ndraught_std_N: kN\n")
    md = load(write(tmp_path, rows, units=units))
    d = md.data
    assert d.tool.tolist() == ["medium", "small"]
    assert d.width_m.tolist() == [0.23, 0.1] and d.depth_m.tolist() == [0.15, 0.15]
    assert d.speed_m_s.tolist() == [2.0, 0.5]
    assert d.moisture_pct.tolist() == [15.0, 2.0]
    assert d.model.tolist() == ["cohesion", "friction"]
    assert d.draught_mean_N.tolist() == pytest.approx([410.0, 120.5], rel=1e-12)
    assert d.draught_std_N.tolist() == pytest.approx([30.0, 10.2], rel=1e-12)
    assert md.units["draught_mean_N"] == "kN"


def test_sidecar_unknown_unit_or_column(tmp_path):
    path = write(tmp_path, ROWS, units="draught_mean_N: MN\nn: dozen\n")
    message = expect(path, f"{units_path(path)}: column 'draught_mean_N': unknown unit "
                           f"(got 'MN'); allowed: N, daN, kN, lbf")
    assert f"{units_path(path)}: column 'n': takes no unit (got 'dozen')" in message


def test_metadata_round_trip_and_relative_series(tmp_path):
    (tmp_path / "a.csv").write_text("time_s,draught_N\n0,10\n")
    src = write(tmp_path, [ROWS[0] + ",a.csv", ROWS[1] + ",", ROWS[2] + ","],
                header=HEADER + ",series")
    md = load(src)
    out = tmp_path / "sub" / "copy.csv"
    write_measured(md.data, out, dict(md.metadata, seed=3, noise=True))
    text = out.read_text()
    assert text.startswith("# synthetic: true\n# generator: soilbin synth (test)\n# seed: 3\n"
                           "# noise: true\ntool,width_m,")
    assert ",../a.csv\n" in text
    back = load(out)
    assert back.metadata == {"synthetic": "true", "generator": "soilbin synth (test)",
                             "seed": "3", "noise": "true"}
    cols = ["tool", "width_m", "speed_m_s", "moisture_pct", "depth_m", "draught_mean_N",
            "draught_std_N", "n", "series", "row", "model"]
    assert back.data[cols].equals(md.data[cols])
    assert not [p for p in out.parent.iterdir() if p.name.endswith(".tmp")]


def test_round_trip_keeps_floats_exactly(tmp_path):
    md = load(write(tmp_path, ROWS))
    data = md.data.assign(draught_mean_N=md.data.draught_mean_N / 3.0)
    write_measured(data, tmp_path / "x.csv", {})
    assert load(tmp_path / "x.csv").data.draught_mean_N.tolist() == data.draught_mean_N.tolist()


def test_write_validates_before_writing(tmp_path):
    md = load(write(tmp_path, ROWS))
    bad = md.data.assign(draught_std_N=[1.0, -2.0, 3.0])
    target = tmp_path / "bad.csv"
    with pytest.raises(MeasuredDataError, match=r"bad.csv: row 3 \(line 3\), column "
                                                r"'draught_std_N': negative value"):
        write_measured(bad, target, {})
    assert not target.exists()
    with pytest.raises(MeasuredDataError, match="unknown \\['extra'\\]"):
        write_measured(md.data.assign(extra=1), target, {})
    with pytest.raises(MeasuredDataError, match="metadata"):
        write_measured(md.data, target, {"a:b": "c"})


def test_write_refuses_a_target_with_a_units_sidecar(tmp_path):
    md = load(write(tmp_path, ROWS))
    target = tmp_path / "t.csv"
    units_path(target).write_text("draught_mean_N: kN\n")
    with pytest.raises(MeasuredDataError, match="sidecar"):
        write_measured(md.data, target, {})


def test_spreadsheet_byte_order_mark_is_ignored(tmp_path):
    path = tmp_path / "bom.csv"
    path.write_bytes(("\ufeff" + HEADER + "\n" + ROWS[0] + "\n").encode("utf-8"))
    assert load(path).data.tool.tolist() == ["small"]


def test_file_not_found_and_empty_files(tmp_path):
    with pytest.raises(MeasuredDataError, match="file not found"):
        load(tmp_path / "none.csv")
    (tmp_path / "e.csv").write_text("# synthetic: true\n")
    with pytest.raises(MeasuredDataError, match="no header row"):
        load(tmp_path / "e.csv")
    with pytest.raises(MeasuredDataError, match=r"no data rows after the header \(row 1\)"):
        load(write(tmp_path, []))


def test_the_vertical_force_is_read_row_by_row_in_its_units(tmp_path):
    rows = ["small,0.1,0.5,2,0.15,120.5,10.2,100,-0.012,0.004",
            "0.23,0.23,1,15,0.15,410,30,80,,",
            "large,0.3,2,2,0.15,650,45.5,60,0.03,0.01"]
    md = load(write(tmp_path, rows, header=HEADER + ",vertical_mean_N,vertical_std_N",
                    units="{vertical_mean_N: kN, vertical_std_N: kN}"))
    d = md.data
    assert d.vertical_mean_N.tolist()[0] == pytest.approx(-12.0)
    assert d.vertical_std_N.tolist()[2] == pytest.approx(10.0)
    assert d.vertical_mean_N.isna().tolist() == [False, True, False]
    out = tmp_path / "out.csv"
    write_measured(load(write(tmp_path, rows, header=HEADER + ",vertical_mean_N,vertical_std_N",
                              name="si.csv")).data, out, {})
    back = load(out).data
    assert back.vertical_mean_N.tolist()[0] == -0.012 and back.vertical_std_N.isna().tolist() \
        == [False, True, False]


@pytest.mark.parametrize("cells, column, problem", [
    (",0.004", "vertical_mean_N", "empty cell beside its pair"),
    ("-12,", "vertical_std_N", "empty cell beside its pair"),
    ("-12,0", "vertical_std_N", "zero or negative value"),
    ("x,1", "vertical_mean_N", "not a number")])
def test_a_half_or_bad_vertical_force_names_its_column(tmp_path, cells, column, problem):
    rows = [ROWS[0] + "," + cells]
    with pytest.raises(MeasuredDataError) as e:
        load(write(tmp_path, rows, header=HEADER + ",vertical_mean_N,vertical_std_N"))
    assert f"row 2 (line 4), column {column!r}: {problem}" in str(e.value)


def test_one_vertical_column_without_the_other_is_refused_in_the_header(tmp_path):
    with pytest.raises(MeasuredDataError, match="'vertical_std_N': missing beside its pair"):
        load(write(tmp_path, [ROWS[0] + ",-12"], header=HEADER + ",vertical_mean_N"))


def test_synthetic_vertical_forces_scatter_as_stated_and_survive_the_file(tmp_path):
    from soilbin.workflow.discrepancy.synth import synthesize, write_synthetic

    truth = pd.DataFrame(dict(tool=["small", "large"], model=["friction", "cohesion"],
                              width_m=[0.1, 0.3], speed_m_s=[1.0, 2.0],
                              moisture_pct=[2.0, 15.0], depth_m=[0.15, 0.15],
                              draught_mean_N=[200.0, 500.0], vertical_mean_N=[12.0, -30.0]))
    rows = synthesize(truth, cv=0.05, n=4000, seed=3, vertical_cv=0.02)
    assert rows.vertical_mean_N.tolist() == pytest.approx([12.0, -30.0], abs=0.5)
    assert rows.vertical_std_N.tolist() == pytest.approx([4.0, 10.0], rel=0.05)
    out = tmp_path / "s.csv"
    write_synthetic(rows.assign(n=5), out, "test", "none", 0.0, 0.05, 5, 3)
    back = load(out).data
    assert back.vertical_mean_N.tolist() == rows.vertical_mean_N.tolist()
    with pytest.raises(ValueError, match="vertical cv 0"):
        synthesize(truth, vertical_cv=0.0)
    with pytest.raises(ValueError, match="with a truth that has the vertical force"):
        synthesize(truth.drop(columns="vertical_mean_N"), vertical_cv=0.02)

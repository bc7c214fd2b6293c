"""The measured data against the campaign: the same rules and messages in `table` and
`diagnose` (the honest-diagnosis issue's data checks), and nothing written when they refuse."""
import json

import pandas as pd
import pytest

from soilbin.workflow.analysis.measured import load_measured, write_measured
from soilbin.workflow.cli import main

VERBS = ("table", "diagnose")


def _args(config, results, *extra):
    return ["--config", str(config), "--preset", "tiny", "--results", str(results), *extra]


@pytest.fixture(scope="module")
def exact(tiny_campaign, tmp_path_factory):
    """Noise-free synthetic data of the tiny campaign (8 conditions, n = 5, 10 % std)."""
    config, results = tiny_campaign
    path = tmp_path_factory.mktemp("measured") / "exact.csv"
    assert main(["synth", *_args(config, results, "--out", str(path), "--cv", "0.1",
                                 "--seed", "3")]) == 0
    return path


def _variant(source, path, edit):
    """``source`` with ``edit(DataFrame) -> DataFrame`` applied, written to ``path``."""
    m = load_measured(source)
    write_measured(edit(m.data.copy()), path, m.metadata)
    return path


def _written(folder):
    """Every file below ``folder`` with its modification time."""
    return {p: p.stat().st_mtime_ns for p in folder.rglob("*") if p.is_file()}


def _refused(tiny_campaign, measured, capsys, tmp_path):
    """Run both verbs on ``measured``: each must exit 2 and write nothing; their messages."""
    config, results = tiny_campaign
    messages = []
    for verb in VERBS:
        before = _written(results)
        out = tmp_path / f"{verb}.json"
        extra = ["--json", str(out)] if verb == "diagnose" else []
        assert main([verb, *_args(config, results, "--measured", str(measured), *extra)]) == 2
        assert _written(results) == before and not out.exists()
        messages.append(capsys.readouterr().err)
    return messages


def test_a_file_that_is_not_utf8_text_gets_the_same_message_in_every_verb(
        tiny_campaign, tmp_path, capsys):
    workbook = tmp_path / "measured.csv"
    workbook.write_bytes(b"PK\x03\x04\x14\x00\x06\x00\x08\x00\x00\x00!\x00\xff\xfe\x9c")
    for err in _refused(tiny_campaign, workbook, capsys, tmp_path):
        assert f"{workbook}: not UTF-8 text (byte 0xff at offset 14)" in err
        assert "Traceback" not in err and "CSV UTF-8" in err


def test_a_binary_file_with_nul_bytes_is_refused_with_its_line(tiny_campaign, tmp_path, capsys):
    binary = tmp_path / "measured.csv"
    binary.write_bytes(b"tool,width_m\n\x00\x00\x00,1\n")
    for err in _refused(tiny_campaign, binary, capsys, tmp_path):
        assert f"{binary}: line 2: a NUL byte" in err


def test_a_condition_measured_at_another_depth_is_refused_with_its_row(
        tiny_campaign, exact, tmp_path, capsys):
    def shallower(d):
        d.loc[d.index[2], "depth_m"] = 0.05  # the tiny preset simulates 0.08 m
        return d

    measured = _variant(exact, tmp_path / "depth.csv", shallower)
    row = int(load_measured(measured).data.row.iloc[2])
    for err in _refused(tiny_campaign, measured, capsys, tmp_path):
        assert f"{measured}: row {row}, column 'depth_m': measured at 0.05 m" in err
        assert "at 0.08 m; allowed: the simulated depth within 1 mm" in err


def test_two_depths_of_one_condition_are_refused_by_diagnose_as_by_table(
        tiny_campaign, exact, tmp_path, capsys):
    def twice(d):
        extra = d.iloc[[0]].assign(depth_m=0.12)
        return pd.concat([d, extra], ignore_index=True)

    measured = _variant(exact, tmp_path / "twice.csv", twice)
    for err in _refused(tiny_campaign, measured, capsys, tmp_path):
        assert "are one condition for the comparison" in err and "select a depth" in err


def test_a_measured_condition_the_campaign_lacks_is_listed_not_dropped(
        tiny_campaign, exact, tmp_path, capsys):
    def faster(d):
        extra = d.iloc[[0]].assign(speed_m_s=3.0)
        return pd.concat([d, extra], ignore_index=True)

    config, results = tiny_campaign
    measured = _variant(exact, tmp_path / "faster.csv", faster)
    data = load_measured(measured).data
    row, tool = int(data.row.iloc[-1]), data.tool.iloc[-1]
    out = tmp_path / "diagnosis.json"
    assert main(["diagnose", *_args(config, results, "--measured", str(measured),
                                    "--json", str(out))]) == 0
    screen = capsys.readouterr().out
    assert f"not diagnosed, the campaign lacks them: 1 measured conditions of {measured}" in screen
    assert f"row {row} ({tool}, " in screen and "3 m/s)" in screen
    listed = json.loads(out.read_text())["measured_without_simulation"]
    assert [(r["row"], r["speed_m_s"]) for r in listed] == [(row, 3.0)]
    # the preset's folder keeps its copy too, where the report reads it
    kept = [f for f in results.rglob("diagnosis.json") if f != out]
    assert len(kept) == 1 and kept[0].read_text() == out.read_text()
    # the table lists it too, with the same row
    assert main(["table", *_args(config, results, "--measured", str(measured))]) == 0
    assert f"- measured only (DEM): {tool} / " in capsys.readouterr().out
    text = (results / "paper" / "tiny" / "table.md").read_text()
    assert f"at 3 m/s (measured row {row})" in text


def test_diagnose_names_the_rows_without_scatter_and_table_still_works(
        tiny_campaign, exact, tmp_path, capsys):
    def single(d):
        d.loc[d.index[1], "n"] = 1
        d.loc[d.index[4], "draught_std_N"] = 0.0
        return d

    config, results = tiny_campaign
    measured = _variant(exact, tmp_path / "single.csv", single)
    rows = load_measured(measured).data.row
    out = tmp_path / "d.json"
    assert main(["diagnose", *_args(config, results, "--measured", str(measured),
                                    "--json", str(out))]) == 2
    err = capsys.readouterr().err
    assert f"{measured}: row {rows.iloc[4]}, column 'draught_std_N': 0 N" in err
    assert f"{measured}: row {rows.iloc[1]}, column 'n': 1" in err and not out.exists()
    assert main(["table", *_args(config, results, "--measured", str(measured))]) == 0

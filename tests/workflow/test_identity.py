"""Run identity: a run's id follows everything its result depends on (its parameters, the
engine's and the scenario's code, the bytes of its tool mesh) and nothing else."""
import shutil
from pathlib import Path

import numpy as np
import yaml

from soilbin.engine.version import code_digest
from soilbin.workflow import scenario
from soilbin.workflow.campaign import run as run_module
from soilbin.workflow.campaign.config import load_experiments, resolve_run
from soilbin.workflow.campaign.run import run_id
from soilbin.workflow.scenario import bed as bed_module
from soilbin.workflow.scenario.bed import bed_key
from soilbin.workflow.scenario.stl import write_stl
from soilbin.workflow.scenario.sweep import SweepGeometry, sweep_mesh

from tiny import tiny_config

SCENARIO = Path(scenario.__file__).resolve().parent


def _stl_spec(tmp_path):
    """The tiny campaign's medium-sweep run with the sweep read from an STL file."""
    config = tiny_config(tmp_path)
    raw = yaml.safe_load(config.read_text())
    raw["tools"]["scanned"] = dict(type="stl", file="scanned.stl")
    raw["campaign"]["tools"] = ["scanned"]
    config.write_text(yaml.safe_dump(raw))
    return config


def _resolve(config):
    exp = load_experiments(config)
    return resolve_run(exp, "tiny", "scanned", 2.0, "friction", where=config)


def test_the_run_id_follows_the_bytes_of_the_stl_file_not_its_name(tmp_path):
    config = _stl_spec(tmp_path)
    v, t = sweep_mesh(SweepGeometry(width=0.23, wing_angle=np.radians(35),
                                    rake_angle=np.radians(20), chord=0.06,
                                    shank_thickness=0.025, shank_length=0.05))
    write_stl(tmp_path / "scanned.stl", v, t)
    first = run_id(_resolve(config))
    assert run_id(_resolve(config)) == first  # the same bytes: the same run
    write_stl(tmp_path / "scanned.stl", v * 1.01, t)  # a rescanned tool, same file name
    assert run_id(_resolve(config)) != first


def _copy(tmp_path):
    folder = tmp_path / "scenario"
    shutil.copytree(SCENARIO, folder, ignore=shutil.ignore_patterns("__pycache__"))
    return folder


def _edit(path, old, new):
    text = path.read_text()
    assert old in text
    path.write_text(text.replace(old, new, 1))


def test_scenario_code_digest_ignores_docstrings_and_comments_not_code(tmp_path):
    folder = _copy(tmp_path)
    before = code_digest(folder)
    _edit(folder / "bed.py", '"""The settled soil bed', '"""The settled (edited) soil bed')
    _edit(folder / "bed.py", "GRAVITY = (0.0, 0.0, -9.81)",
          "GRAVITY = (0.0, 0.0, -9.81)  # a comment")
    assert code_digest(folder) == before
    _edit(folder / "bed.py", "GRAVITY = (0.0, 0.0, -9.81)", "GRAVITY = (0.0, 0.0, -9.80)")
    assert code_digest(folder) != before


def test_run_and_bed_identity_include_the_scenario_code(tmp_path, monkeypatch):
    exp = load_experiments(tiny_config(tmp_path))
    spec = resolve_run(exp, "tiny", "medium", 2.0, "friction")
    rid, key = run_id(spec), bed_key(spec.base)
    monkeypatch.setattr(run_module, "SCENARIO_DIGEST", "0" * 64)
    monkeypatch.setattr(bed_module, "CODE_DIGEST", "0" * 64)
    assert run_id(spec) != rid and bed_key(spec.base) != key

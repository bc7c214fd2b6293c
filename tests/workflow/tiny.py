"""A tiny preset of the real experiments file, for fast end-to-end tests."""
from pathlib import Path

import yaml

ROOT = Path(__file__).resolve().parents[2]


def tiny_config(tmp_path, extra_models=None, studies=None, **campaign):
    """``experiments.yaml`` plus a preset ``tiny`` (500 clumps), written to ``tmp_path``;
    ``extra_models`` adds soil models, ``studies`` replaces the studies, ``campaign`` replaces
    entries of the campaign matrix (tools, speeds, models)."""
    raw = yaml.safe_load((ROOT / "experiments.yaml").read_text())
    raw["presets"]["tiny"] = {
        "bin": {"length": 0.6, "width": 0.35, "height": 0.35},
        "particles": {"count": 500},
        "settling": {"unbalanced_force": 0.05, "max_steps": 20000, "check_every": 500},
        "depth": 0.08,
        "recording": {"run_in": 0.05, "end_margin": 0.02, "sample_interval": 0.004},
    }
    raw["campaign"]["tools"] = ["small", "medium"]
    raw["campaign"].update(campaign)
    raw["models"].update(extra_models or {})
    if studies is not None:
        raw["studies"] = studies
    path = tmp_path / "experiments.yaml"
    path.write_text(yaml.safe_dump(raw))
    return path




def run_tiny(tmp_path, *options, speeds=(1.0, 2.0)):
    """``(config, results)`` of a tiny campaign at ``speeds`` run under ``tmp_path`` through
    the CLI on two jobs of one thread each, with the extra command-line ``options``."""
    from soilbin.workflow.cli import main

    config = tiny_config(tmp_path, speeds=list(speeds))
    results = tmp_path / "results"
    assert main(["run", "--config", str(config), "--preset", "tiny", "--results", str(results),
                 "--jobs", "2", "--threads", "1", *options]) == 0
    return config, results

"""The planning verbs and global options: show-config, schema, completion, --version, -q, -v,
--log-file."""
import json
import typing

import pytest
from pydantic import BaseModel

import soilbin.workflow.campaign.config as config
from soilbin.workflow.campaign.config import load_experiments, resolve_run
from soilbin.workflow.campaign.run import run_id
from soilbin.workflow.cli import main
from tiny import ROOT


def _numeric(annotation):
    if annotation in (int, float):
        return True
    return any(_numeric(a) for a in typing.get_args(annotation))


def test_every_numeric_parameter_has_units():
    """The units table (units.toml) is complete: no number of the schema without units."""
    missing = [f"{name}.{field}" for name, cls in vars(config).items()
               if isinstance(cls, type) and issubclass(cls, BaseModel)
               and cls.__module__ == config.__name__
               for field, info in cls.model_fields.items()
               if _numeric(info.annotation) and config.field_units(cls, field) is None]
    assert not missing, f"add their units to workflow/campaign/units.toml: {missing}"


def test_show_config_of_a_run_with_units_ids_and_caches(tiny_campaign, capsys):
    cfg, results = tiny_campaign
    common = ["--config", str(cfg), "--preset", "tiny", "--results", str(results)]
    assert main(["show-config", *common, "--run", "medium/2/cohesion", "--set",
                 "recording.frames.interval=0.05"]) == 0
    out = capsys.readouterr().out
    assert "base.contact.young" in out and "= 200000.0 Pa" in out
    assert "base.recording.frames.interval" in out and "= 0.05 s" in out
    assert "model.normal_cohesion" in out and "Pa" in out
    assert "(to settle)" not in out  # the tiny campaign's bed is cached (frames: same bed)
    assert main(["show-config", *common, "--json"]) == 0
    shown = json.loads(capsys.readouterr().out)
    assert shown["parameters"]["contact.young"] == dict(value=200000.0, units="Pa")
    exp = load_experiments(cfg)
    spec = resolve_run(exp, "tiny", "small", 1.0, "friction")
    record = [r for r in shown["runs"] if r["run"] == "small 1 m/s friction"][0]
    assert record["run_id"] == run_id(spec) and record["state"] == "done"
    assert record["bed_cached"] is True
    assert len(shown["runs"]) == 8


def test_show_config_errors_name_the_option(tiny_campaign, capsys, tmp_path):
    cfg, results = tiny_campaign
    common = ["--config", str(cfg), "--preset", "tiny", "--results", str(tmp_path / "r")]
    assert main(["show-config", *common, "--run", "medium/fast/cohesion"]) == 2
    assert "--run 'medium/fast/cohesion'" in capsys.readouterr().err
    assert main(["show-config", *common, "--run", "wide/2/cohesion"]) == 2
    assert "tools ['large', 'medium', 'small']" in capsys.readouterr().err
    assert main(["show-config", *common, "--set", "contact.yung=1"]) == 2
    assert "no key 'yung'" in capsys.readouterr().err
    assert not (tmp_path / "r").exists()


def test_schema_has_units_and_describes_the_experiments_file(tmp_path, capsys):
    jsonschema = pytest.importorskip("jsonschema")
    import yaml

    out = tmp_path / "experiments.schema.json"
    assert main(["schema", "--out", str(out)]) == 0
    schema = json.loads(out.read_text())
    assert schema["$defs"]["Contact"]["properties"]["young"]["units"] == "Pa"
    assert schema["$defs"]["SweepTool"]["properties"]["width"]["units"] == "m"
    raw = yaml.safe_load((ROOT / "experiments.yaml").read_text())
    jsonschema.validate(raw, schema)  # the project's own file is valid
    raw["base"]["contact"]["young"] = -1.0
    with pytest.raises(jsonschema.ValidationError):
        jsonschema.validate(raw, schema)


def test_completion_version_and_log_options(tiny_campaign, tmp_path, capsys):
    assert main(["completion", "bash"]) == 0
    script = capsys.readouterr().out
    assert "show-config" in script and "--checkpoint-every" in script
    with pytest.raises(SystemExit) as stop:
        main(["--version"])
    assert stop.value.code == 0
    assert "engine 0." in capsys.readouterr().out
    cfg, results = tiny_campaign
    run = ["run", "--config", str(cfg), "--preset", "tiny", "--results", str(results),
           "--jobs", "2", "--threads", "1", "--no-report"]
    assert main(run) == 0
    assert "campaign 'paper', preset 'tiny'" in capsys.readouterr().err  # a message
    log_file = tmp_path / "soilbin.log"
    assert main(["-q", "--log-file", str(log_file), *run]) == 0
    assert capsys.readouterr() == ("", "")  # quiet: no messages, no bars
    assert "INFO soilbin: campaign 'paper'" in log_file.read_text()
    assert main(["-v", *run]) == 0
    assert "small 1 m/s friction, bed 0: run " in capsys.readouterr().err  # a debug message
    assert main(run) == 0
    assert "bed 0: run " not in capsys.readouterr().err
    assert main(["-q", "--log-level", "warning", *run]) == 0
    with pytest.raises(SystemExit):
        main(["--log-level", "chatty", *run])
    assert "invalid choice" in capsys.readouterr().err


def test_the_committed_schema_is_current():
    """experiments.schema.json (the editor's schema of experiments.yaml) matches the models;
    after a change of the schema: soilbin schema --out experiments.schema.json."""
    from soilbin.workflow.campaign.config import Experiments

    committed = json.loads((ROOT / "experiments.schema.json").read_text())
    assert committed == json.loads(json.dumps(Experiments.model_json_schema()))
    assert (ROOT / "experiments.yaml").read_text().startswith(
        "# yaml-language-server: $schema=experiments.schema.json")


def test_dry_run_predicts_the_steps_of_the_runs_and_writes_nothing(tiny_campaign, tmp_path,
                                                                   capsys):
    """On a fresh results folder the plan lists every run with the dt and the step count that
    the tiny campaign's runs recorded, and writes nothing; on the finished campaign every run
    is skipped and its runs' measured rate is used."""
    import xarray as xr

    from soilbin.workflow.campaign.executor import campaign_specs
    from soilbin.workflow.campaign.plan import measured_rates, plan_runs
    from soilbin.workflow.campaign.run import run_path

    cfg, results = tiny_campaign
    specs = campaign_specs(load_experiments(cfg), "tiny", str(cfg))
    fresh = tmp_path / "fresh"
    plans = plan_runs(specs, fresh, cfg.parent)
    for plan, spec in zip(plans, specs):
        with xr.open_dataset(run_path(spec, results)) as ds:
            assert plan.dt == ds.attrs["dt"]
            assert plan.steps == ds.attrs["steps"]
            assert abs(plan.spheres - ds.attrs["n_spheres"]) <= 0.1 * plan.spheres  # removed
        assert plan.state == "pending" and not plan.bed_cached
    run = ["run", "--config", str(cfg), "--preset", "tiny", "--dry-run"]
    assert main([*run, "--results", str(fresh)]) == 0
    out = capsys.readouterr().out
    assert "8 runs to do, 0 done (skipped), 1 beds to settle" in out
    assert "from the default rate" in out
    assert not fresh.exists()
    assert main([*run, "--results", str(results)]) == 0
    out = capsys.readouterr().out
    assert "0 runs to do, 8 done (skipped)" in out
    rates = measured_rates(results)
    assert rates.runs >= 8 and rates.core_seconds > 0  # (other tests add runs to the folder)
    assert rates.settle_steps  # the cached bed's settling steps, by clump count


def test_dry_run_of_studies_calibrations_and_improvements(tiny_campaign, tmp_path, capsys):
    cfg, results = tiny_campaign
    fresh = tmp_path / "fresh"
    common = ["--config", str(cfg), "--preset", "tiny", "--results", str(fresh), "--dry-run"]
    assert main(["study", "young_modulus", *common]) == 0
    assert "runs to do" in capsys.readouterr().out
    assert main(["signatures", "--mechanism", "contact_stiffness", *common]) == 0
    assert "runs to do" in capsys.readouterr().out
    measured = ROOT / "data" / "example_measured_smoke.csv"
    assert main(["calibrate", *common, "--measured", str(measured), "--param",
                 "base.contact.young", "--on", "medium/2/cohesion"]) == 0
    out = capsys.readouterr().out
    assert "5 runs to do" in out and "then: the grid's 5 points above" in out
    assert not fresh.exists()

"""The lab tests' keys: the runs' parameters and ids do not depend on them; a specimen's id
follows what its result depends on; bad values are refused with the file and key path."""
import hashlib
import json
from pathlib import Path

import pytest
import yaml

from soilbin.workflow.campaign.config import ConfigError, load_experiments, resolve_run
from soilbin.workflow.campaign.executor import campaign_specs
from soilbin.workflow.campaign.labtest import lab_specimens, specimen_id, specimen_path
from soilbin.workflow.campaign.run import physics_parameters, run_id

ROOT = Path(__file__).resolve().parents[2]
# sha256 of the JSON physics parameters of experiments.yaml's medium sweep at 2 m/s, cohesive
# model, before the lab tests existed (computed at main 396e901): the run identity of the
# shipped configuration is unchanged by them
PINNED = {"paper": "ebd1a887f5807227", "smoke": "c1133487e1a64139"}


def _config(tmp_path, labtests=None, lab_file=None):
    raw = yaml.safe_load((ROOT / "experiments.yaml").read_text())
    if labtests is not None:
        raw["labtests"] = labtests
    if lab_file is not None:
        raw["measured"]["lab_file"] = lab_file
    path = tmp_path / "experiments.yaml"
    path.write_text(yaml.safe_dump(raw))
    return path


def _digest(spec):
    text = json.dumps(physics_parameters(spec), sort_keys=True)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


@pytest.mark.parametrize("preset", sorted(PINNED))
def test_the_physics_parameters_of_the_shipped_runs_are_unchanged(preset):
    exp = load_experiments(ROOT / "experiments.yaml")
    assert _digest(resolve_run(exp, preset, "medium", 2.0, "cohesion")) == PINNED[preset]


def test_lab_test_keys_change_no_run_parameters_and_no_run_id(tmp_path):
    plain = load_experiments(_config(tmp_path))
    (tmp_path / "lab").mkdir()
    lab = load_experiments(_config(tmp_path / "lab", labtests=dict(
        damping=0.3, shear=dict(size=0.3, confining_stresses=[1e3, 2e3, 5e3, 8e3]),
        repose=dict(radius=0.15)), lab_file="lab_{preset}.csv"))
    for preset in ("paper", "smoke"):
        before, after = campaign_specs(plain, preset), campaign_specs(lab, preset)
        assert [physics_parameters(s) for s in before] == [physics_parameters(s) for s in after]
        assert [run_id(s) for s in before] == [run_id(s) for s in after]


def test_a_specimen_id_follows_its_physics_not_its_labels(tmp_path):
    exp = load_experiments(_config(tmp_path))
    shear = lab_specimens(exp, "smoke", "shear", ["friction", "cohesion"])
    assert len(shear) == 2 * 3 * 2  # models x confining stresses x replicates
    ids = {specimen_id(s) for s in shear}
    assert len(ids) == len(shear)
    raw = yaml.safe_load((tmp_path / "experiments.yaml").read_text())
    raw["models"]["friction"]["moisture_pct"] = 3  # a label
    raw["labtests"] = dict(shear=dict(strain_rate=0.05))  # physics of the test
    (tmp_path / "b").mkdir()
    (tmp_path / "b" / "experiments.yaml").write_text(yaml.safe_dump(raw))
    other = lab_specimens(load_experiments(tmp_path / "b" / "experiments.yaml"), "smoke",
                          "shear", ["friction"])
    assert {specimen_id(s) for s in other}.isdisjoint(ids)
    raw["labtests"] = {}
    (tmp_path / "b" / "experiments.yaml").write_text(yaml.safe_dump(raw))
    same = lab_specimens(load_experiments(tmp_path / "b" / "experiments.yaml"), "smoke",
                         "shear", ["friction"])
    assert [specimen_id(s) for s in same] == [specimen_id(s) for s in shear[:6]]
    assert specimen_path(shear[0], "results").parts[-3:-1] == ("labtests", "shear")
    heaps = lab_specimens(exp, "smoke", "repose", ["friction"])
    assert [h.replicate for h in heaps] == [0, 1, 2]
    assert [h.base.seed for h in heaps] == [1, 2, 3]


@pytest.mark.parametrize("labtests, expected", [
    (dict(shear=dict(confining_stresses=[3e3, 3e3, 6e3])),
     "labtests.shear: Value error, confining_stresses: need at least 3 different values"),
    (dict(shear=dict(axial_strain=0.8)), "labtests.shear.axial_strain: Input should be less "
                                         "than 0.6"),
    (dict(repose=dict(replicates=1)), "labtests.repose.replicates: Input should be greater "
                                      "than or equal to 2"),
    (dict(damping=1.5), "labtests.damping: Input should be less than 1"),
    (dict(shear=dict(box=0.3)), "labtests.shear.box: Extra inputs are not permitted"),
])
def test_bad_lab_test_values_name_the_file_and_the_key(tmp_path, labtests, expected):
    path = _config(tmp_path, labtests=labtests)
    with pytest.raises(ConfigError) as e:
        load_experiments(path)
    assert str(e.value).startswith(str(path))
    assert expected in str(e.value)

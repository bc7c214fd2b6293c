"""Bad experiments files fail before anything runs, naming the file, key path and value."""
import copy
from pathlib import Path

import pytest
import yaml

from soilbin.workflow.cli import main

ROOT = Path(__file__).resolve().parents[2]
BASE = yaml.safe_load((ROOT / "experiments.yaml").read_text())


def _set(tree, path, value):
    *parents, last = path.split(".")
    for p in parents:
        tree = tree[p]
    tree[last] = value


def _delete(tree, path):
    *parents, last = path.split(".")
    for p in parents:
        tree = tree[p]
    del tree[last]


SIZES = "base.particles.size_distribution"


def _sieve(radii, passing):
    return {"kind": "sieve", "radii": radii, "passing": passing}


# (id, edit of the parsed file, text the message must contain: file-relative key path + why)
CASES = [
    ("unknown key", lambda r: _set(r, "base.contact.youngs_modulus", 1e5),
     "base.contact.youngs_modulus: Extra inputs are not permitted"),
    ("wrong type", lambda r: _set(r, "base.particles.count", "many"),
     "base.particles.count: Input should be a valid integer"),
    ("negative speed", lambda r: _set(r, "campaign.speeds", [0.5, -1.0]),
     "campaign.speeds.1: Input should be greater than 0 (got -1.0)"),
    ("depth below the floor", lambda r: _set(r, "presets.smoke.depth", 0.5),
     "presets.smoke.depth: 0.5 m reaches below the bin floor"),
    ("ratios not summing to 1", lambda r: _set(r, "base.particles.ratios.triangle", 0.5),
     "base.particles: Value error, ratios must sum to 1, they sum to 0.6"),
    ("tool wider than the bin", lambda r: _set(r, "tools.large.width", 0.6),
     "tools.large.width: 0.6 m is not narrower than the bin (0.5 m, preset 'smoke')"),
    ("missing STL file", lambda r: _set(r, "tools.scanned", {"type": "stl", "file": "no.stl"}),
     "tools.scanned.file: STL file not found"),
    ("unknown tool in the matrix", lambda r: _set(r, "campaign.tools", ["small", "huge"]),
     "campaign.tools.1: unknown tool 'huge'; allowed: ['large', 'medium', 'small']"),
    ("unknown model in a study", lambda r: _set(r, "studies.young_modulus.models", ["wet"]),
     "studies.young_modulus.models: unknown model 'wet'; allowed: ['cohesion', 'friction']"),
    ("unknown template", lambda r: _set(r, "base.particles.ratios",
                                        {"pair": 0.5, "pentagon": 0.5}),
     "unknown clump templates ['pentagon']"),
    ("cohesion on the frictional law", lambda r: _set(r, "models.friction.normal_cohesion", 5.0),
     "models.friction: Value error, cohesion values need law: cohfrict"),
    ("negative cohesion", lambda r: _set(r, "models.cohesion.shear_cohesion", -1.0),
     "models.cohesion.shear_cohesion: Input should be greater than or equal to 0"),
    ("negative adhesion", lambda r: _set(r, "base.tool_material.adhesion_normal", -2e3),
     "base.tool_material.adhesion_normal: Input should be greater than or equal to 0 "
     "(got -2000.0)"),
    ("adhesion as text", lambda r: _set(r, "base.walls.adhesion_shear", "sticky"),
     "base.walls.adhesion_shear: Input should be a valid number"),
    ("bad study path", lambda r: _set(r, "studies.young_modulus.parameter", "base.contact.E"),
     "studies.young_modulus.values.0: override base.contact.E: parameter path "
     "'base.contact.E': no key 'E'"),
    ("bad study value", lambda r: _set(r, "studies.young_modulus.values", [1e5, -2.0]),
     "base.contact.young: Input should be greater than 0 (got -2.0)"),
    ("wrong discriminator", lambda r: _set(r, "tools.small.type", "plough"),
     "tools.small: Input tag 'plough' found using 'type' does not match any of the expected "
     "tags: 'sweep', 'stl'"),
    ("missing section", lambda r: _delete(r, "campaign"), "campaign: Field required"),
    ("unknown default preset", lambda r: _set(r, "default_preset", "fast"),
     "default_preset: unknown preset 'fast'; allowed: ['paper', 'smoke']"),
    ("radius bounds", lambda r: _set(r, "base.particles.radius_min", 0.03),
     "radius_min 0.03 > radius_max 0.024"),
    ("unknown size distribution", lambda r: _set(r, SIZES, {"kind": "gamma"}),
     f"{SIZES}: Input tag 'gamma' found using 'kind' does not match any of the expected "
     "tags: 'uniform', 'lognormal', 'sieve'"),
    ("sieve fraction above 1", lambda r: _set(r, SIZES, _sieve([0.01, 0.02, 0.03], [0, 1.2, 1])),
     f"{SIZES}.passing.1: Input should be less than or equal to 1 (got 1.2)"),
    ("sieve fractions decreasing", lambda r: _set(r, SIZES, _sieve([0.01, 0.015, 0.02, 0.03],
                                                                   [0, 0.6, 0.5, 1])),
     f"{SIZES}.passing: Value error, passing fractions must not decrease"),
    ("sieve not reaching 1", lambda r: _set(r, SIZES, _sieve([0.01, 0.02, 0.03], [0, 0.5, 0.9])),
     f"{SIZES}.passing: Value error, passing fractions must start at 0 (the smallest radius) "
     "and reach 1 (the largest)"),
    ("sieve radii not increasing", lambda r: _set(r, SIZES, _sieve([0.01, 0.03, 0.02],
                                                                   [0, 0.5, 1])),
     f"{SIZES}.radii: Value error, radii must be strictly increasing"),
    ("sieve lengths", lambda r: _set(r, SIZES, _sieve([0.01, 0.02, 0.03], [0, 1])),
     f"{SIZES}: Value error, need one passing fraction per radius: 3 radii, 2 fractions"),
    ("lognormal without sigma", lambda r: _set(r, SIZES, {"kind": "lognormal", "median": 0.02}),
     f"{SIZES}.sigma: Field required"),
    ("lognormal bounds", lambda r: _set(r, SIZES, {"kind": "lognormal", "median": 0.02,
                                                   "sigma": 0.1, "radius_max": 0.015}),
     f"{SIZES}: Value error, the truncation bounds must bracket the median"),
    ("bond size exponent alone", lambda r: _set(r, "models.cohesion.cohesion_size_exponent", 1),
     "models.cohesion: Value error, cohesion_size_exponent 1 needs cohesion_reference_radius"),
    ("bond reference radius alone",
     lambda r: _set(r, "models.cohesion.cohesion_reference_radius", 0.01),
     "models.cohesion: Value error, cohesion_reference_radius needs cohesion_size_exponent"),
    ("bond size on the frictional law",
     lambda r: _set(r, "models.friction.cohesion_size_exponent", 0.5),
     "models.friction: Value error, cohesion_size_exponent and cohesion_reference_radius need "
     "law: cohfrict"),
    ("bond size exponent range", lambda r: _set(r, "models.cohesion.cohesion_size_exponent", 5),
     "models.cohesion.cohesion_size_exponent: Input should be less than or equal to 3"),
]


def _snapshot(folder: Path):
    return sorted((p.relative_to(folder).as_posix(), p.stat().st_mtime_ns, p.stat().st_size)
                  for p in folder.rglob("*"))


@pytest.fixture()
def results(tmp_path):
    """A results folder holding a previous result that must survive every failure."""
    folder = tmp_path / "results"
    (folder / "paper" / "smoke" / "runs").mkdir(parents=True)
    (folder / "paper" / "smoke" / "runs" / "earlier.nc").write_bytes(b"a finished run")
    return folder


@pytest.mark.parametrize("edit, expected", [c[1:] for c in CASES], ids=[c[0] for c in CASES])
@pytest.mark.parametrize("command", ["validate", "run"])
def test_bad_configuration_is_refused_with_its_key_path(tmp_path, results, capsys, edit,
                                                         expected, command):
    raw = copy.deepcopy(BASE)
    edit(raw)
    path = tmp_path / "experiments.yaml"
    path.write_text(yaml.safe_dump(raw))
    before = _snapshot(results)
    argv = ([command, str(path)] if command == "validate" else
            [command, "--config", str(path), "--preset", "smoke", "--results", str(results)])
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert f"{path}" in err
    assert expected in err, err
    assert _snapshot(results) == before


def test_invalid_yaml_names_the_file(tmp_path, capsys):
    path = tmp_path / "experiments.yaml"
    path.write_text("base: {bin: [1, 2\n")
    assert main(["validate", str(path)]) == 2
    assert f"{path}: not valid YAML" in capsys.readouterr().err


def test_unknown_preset_on_the_command_line(tmp_path, results, capsys):
    before = _snapshot(results)
    assert main(["run", "--config", str(ROOT / "experiments.yaml"), "--preset", "huge",
                 "--results", str(results)]) == 2
    assert "presets: unknown preset 'huge'; allowed: ['paper', 'smoke']" in capsys.readouterr().err
    assert _snapshot(results) == before

"""`soilbin list` and `soilbin gc` on a copy of the tiny campaign with a variant, a stale run
(another code's run id) and an unused bed."""
import shutil

import xarray as xr

from soilbin.workflow.cli import main


def _setup(tiny_campaign, tmp_path):
    config, done = tiny_campaign
    results = tmp_path / "results"
    shutil.copytree(done, results)
    runs = results / "paper" / "tiny" / "runs"
    original = sorted(runs.glob("*.nc"))[0]
    stale = runs / "small_v1_friction_00000000.nc"
    with xr.open_dataset(original) as ds:
        ds = ds.load()
    ds.attrs["run_id"] = "0" * 16  # as another engine's code would have named it
    ds.to_netcdf(stale)
    stale.with_suffix(".log").write_text("a log")
    unused = results / ".beds" / "bed-0123456789abcdef.npz"
    shutil.copy(next((results / ".beds").glob("bed-*.npz")), unused)
    return config, results, stale, unused


def test_list_and_gc(tiny_campaign, tmp_path, capsys):
    config, results, stale, unused = _setup(tiny_campaign, tmp_path)
    common = ["--config", str(config), "--preset", "tiny", "--results", str(results)]
    variant = ["run", *common, "--tools", "small", "--speeds", "1", "--models", "friction",
               "--set", "base.recording.run_in=0.06", "--no-report"]
    assert main(variant) == 0
    capsys.readouterr()
    assert main(["list", *common]) == 0
    out = capsys.readouterr().out
    assert "paper/tiny  the campaign\n    campaign.nc: 8 runs (8 done, 0 failed, 0 pending)" in out
    assert "{'base.recording.run_in': 0.06}" in out
    assert "8 runs (1 done, 0 failed, 7 pending)" in out  # the variant's one run
    beds = len(list((results / ".beds").glob("bed-*.npz")))  # the copy's, and the unused one
    assert f"settled beds: {beds} (" in out and beds >= 2

    before = sorted(p for p in results.rglob("*") if p.is_file())
    assert main(["gc", *common, "--dry-run"]) == 0
    out = capsys.readouterr().out
    doomed = sorted(line.split(" ", 2)[-1] for line in out.splitlines()
                    if line.startswith("would remove"))
    assert doomed == sorted(map(str, [stale, stale.with_suffix(".log"), unused]))
    assert sorted(p for p in results.rglob("*") if p.is_file()) == before
    assert main(["gc", *common]) == 0
    after = sorted(p for p in results.rglob("*") if p.is_file())
    assert sorted(set(before) - set(after)) == sorted([stale, stale.with_suffix(".log"), unused])
    assert main(["run", *common, "--no-report"]) == 0  # every kept run is reused
    assert "8 already done, 0 run now" in capsys.readouterr().err
    assert main(variant) == 0
    assert "1 already done, 0 run now" in capsys.readouterr().err

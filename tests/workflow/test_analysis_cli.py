"""soilbin synth and soilbin table on a finished tiny campaign."""
import numpy as np
import pandas as pd
import pytest
import xarray as xr

from soilbin.workflow.cli import main
from soilbin.workflow.analysis.measured import load_measured


def _args(config, results, *extra):
    return ["--config", str(config), "--preset", "tiny", "--results", str(results), *extra]


def test_synthetic_data_say_what_they_are(tiny_campaign, tmp_path):
    config, results = tiny_campaign
    out = tmp_path / "m.csv"
    assert main(["synth", *_args(config, results, "--out", str(out), "--effect", "width",
                                 "--magnitude", "0.4", "--seed", "7")]) == 0
    m = load_measured(out)
    assert m.synthetic
    assert m.metadata["hidden_effect"] == "width" and m.metadata["seed"] == "7"
    assert "DEM campaign" in m.metadata["source"]
    assert len(m.data) == 8 and set(m.data.n) == {5}


def test_same_seed_same_file_other_seed_other_noise(tiny_campaign, tmp_path):
    config, results = tiny_campaign
    files = []
    for i, seed in enumerate(["3", "3", "4"]):
        files.append(tmp_path / f"{i}.csv")
        assert main(["synth", *_args(config, results, "--out", str(files[-1]),
                                     "--seed", seed)]) == 0
    a, b, c = (load_measured(f).data.draught_mean_N.to_numpy() for f in files)
    np.testing.assert_array_equal(a, b)
    assert not np.allclose(a, c)


def test_table_of_noise_free_synthetic_data_is_zero(tiny_campaign, tmp_path, capsys):
    config, results = tiny_campaign
    out = tmp_path / "exact.csv"
    assert main(["synth", *_args(config, results, "--out", str(out), "--cv", "0")]) == 0
    capsys.readouterr()
    assert main(["table", *_args(config, results, "--measured", str(out))]) == 0
    screen = capsys.readouterr().out
    assert "| small | friction |" in screen and "SYNTHETIC" in screen
    folder = results / "paper" / "tiny"
    with xr.open_dataset(folder / "table.nc") as ds:
        dem = ds.signed_relative_error.sel(source="DEM").values
        assert np.allclose(dem[np.isfinite(dem)], 0.0, atol=1e-9)
        assert np.isfinite(dem).sum() == 8
        assert float(ds.unsigned_relative_error_overall.sel(source="DEM")) == pytest.approx(0, abs=1e-9)
        analytic = ds.signed_relative_error.sel(source="analytic").values
        assert np.all(np.abs(analytic) > 0)
    csv = pd.read_csv(folder / "table.csv")
    assert set(csv.source) == {"DEM", "analytic"}
    assert (folder / "table.md").read_text().startswith("Relative error")


def test_table_with_a_scale_error_gives_its_relative_error(tiny_campaign, tmp_path, capsys):
    config, results = tiny_campaign
    out = tmp_path / "scaled.csv"
    # measured = simulated x e^0.2, so every signed error is 100 (e^-0.2 - 1) = -18.13 %
    assert main(["synth", *_args(config, results, "--out", str(out), "--cv", "0",
                                 "--effect", "scale", "--magnitude", "0.2")]) == 0
    assert main(["table", *_args(config, results, "--measured", str(out))]) == 0
    with xr.open_dataset(results / "paper" / "tiny" / "table.nc") as ds:
        dem = ds.signed_relative_error.sel(source="DEM").values
        np.testing.assert_allclose(dem[np.isfinite(dem)], 100 * (np.exp(-0.2) - 1), rtol=1e-9)
        assert float(ds.unsigned_relative_error_overall.sel(source="DEM")) == pytest.approx(
            100 * (1 - np.exp(-0.2)), rel=1e-9)


def test_table_without_a_campaign_says_what_to_run(tmp_path, capsys):
    from tiny import tiny_config

    config = tiny_config(tmp_path)
    assert main(["table", *_args(config, tmp_path / "none", "--measured", "x.csv")]) == 2
    assert "run `soilbin run --preset tiny` first" in capsys.readouterr().err

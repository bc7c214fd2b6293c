"""soilbin improve end to end on DEM runs: a physically hidden effect is found, named, fixed.

The measured data are made (10 % replicate noise, n = 5) by the engine with the soil's contact
modulus at a hidden 6e4 Pa instead of the model's 2e5 Pa (a softer soil: on the tiny bed the
draught falls by about 30 %). The diagnosis must find the effect; `improve`, calibrating on
the three sweeps at 0.5 and 2 m/s (``--on``, 12 conditions; the 6 at 1 m/s are held out),
must bring the contact stiffness back to within 25 % and halve the held-out relative error
with it, and the variant must leave no effect behind. Measured: diagnosis scale; contact
modulus 6.6e4 Pa (+11 %), held-out RE 33.6 % -> 8.4 %, re-diagnosis none. The friction angle,
also tried, went to 17 deg (near its 15 deg bound) and reached 6.7 %, but left a speed trend
behind (speed_linear, p = 0.003), so it ranks second (an earlier engine's run: 14.8 %).

Why the contact modulus, and why this subset: on the tiny bed (500 clumps of the study's
20-24 mm particles, 80 mm deep) the steady-window draught scatters by 5-10 % from run to run,
and only a parameter with a strong, monotone response is recoverable against that. Below 2e5
Pa the draught follows about E^0.44 (5e4 Pa halves it on four probed conditions; it rises up
to about 1e6 Pa and falls beyond, which is why the search refines the root nearest the
current value). The friction angle between 24 and 42 deg, or the bond strength up to 10
times, move it by less than the scatter (a hidden friction angle of 40 deg is diagnosed as
none). With the default subset (the medium sweep at 2 m/s) the modulus came back at 5e4 for a
hidden 7e4, and calibrating at 2 m/s only left the slow runs 20-30 % low: the soft bed's
draught depends on speed differently, so both speeds are needed.
"""
import json

import pytest

from soilbin.workflow.analysis.context import Context
from soilbin.workflow.cli import main
from soilbin.workflow.discrepancy.synth import synthesize, write_synthetic

from tiny import tiny_config

HIDDEN = 6.0e4
PARAMETER = "base.contact.young"


class _Args:
    def __init__(self, config, results, overrides):
        self.config, self.preset, self.results = str(config), "tiny", str(results)
        self.set = [f"{k}={v}" for k, v in overrides.items()]


@pytest.mark.slow
def test_improve_recovers_a_hidden_contact_stiffness_and_halves_the_heldout_error(tmp_path):
    config = tiny_config(tmp_path, speeds=[0.5, 1.0, 2.0], tools=["small", "medium", "large"])
    results = tmp_path / "results"
    common = ["--config", str(config), "--preset", "tiny", "--results", str(results)]
    hidden = {PARAMETER: HIDDEN}
    assert main(["run", *common, "--set", f"{PARAMETER}={HIDDEN}",
                 "--no-report"]) == 0
    truth = Context(_Args(config, results, hidden)).simulated()
    measured = tmp_path / "measured.csv"
    write_synthetic(synthesize(truth, cv=0.10, n=5, seed=11), measured,
                    "tiny DEM variant (hidden)", "none", 0.0, 0.10, 5, 11)
    assert main(["run", *common, "--no-report"]) == 0
    assert main(["diagnose", *common, "--measured", str(measured)]) == 0
    diagnosis = json.loads((results / "paper" / "tiny" / "diagnosis.json").read_text())
    assert diagnosis["verdict"]["effect"] != []
    out = tmp_path / "improve.json"
    on = [f"{tool}/{speed}/{model}" for tool in ("small", "medium", "large")
          for speed in (0.5, 2) for model in ("friction", "cohesion")]
    assert main(["improve", *common, "--measured", str(measured), "--json", str(out),
                 *[x for c in on for x in ("--on", c)]]) == 0
    result = json.loads(out.read_text())
    trial = next(t for t in result["trials"] if t["extension"] == "contact_stiffness")
    assert trial["parameter"] == PARAMETER
    assert trial["value"] == pytest.approx(HIDDEN, rel=0.25)
    assert trial["re_after"] <= 0.5 * trial["re_before"] and trial["rediagnosis"]["effect"] == []
    # the ranking by held-out error cannot tell two extensions apart within the noise: measured
    # 9.5 % for the stiffness, 6.0 % for a friction angle of 20 deg, both leaving no effect
    # (the out-of-sample ranking is the causes issue's); the best leaves no effect
    assert result["extension"] in {"contact_stiffness", "friction_angle"}
    assert result["rediagnosis"]["effect"] == []
    assert set(map(tuple, trial["heldout_conditions"])).isdisjoint(
        map(tuple, trial["calibration_conditions"]))

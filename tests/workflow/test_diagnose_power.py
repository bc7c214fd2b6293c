"""The diagnosis says how large an effect this design and this noise detect (``power``).

At the stated magnitude the first step must reject noise in a fair share of data sets, and at
twice it nearly always; the truths are plain formulas (``_conditions`` of the ambiguity tests)."""
import numpy as np
import pytest

from soilbin.workflow.discrepancy.diagnose import diagnose

from test_diagnose_ambiguous import _conditions

SPEEDS = (0.5, 1.0, 2.0)
SHAPES = {"scale": lambda b: lambda w, v, m: b,
          "width": lambda b: lambda w, v, m: b * (w - 0.1) / 0.2,
          "speed_linear": lambda b: lambda w, v, m: b * (v - 0.5) / 1.5}


@pytest.mark.slow  # 180 diagnoses
@pytest.mark.parametrize("effect", sorted(SHAPES))
def test_the_stated_magnitude_is_detected_often_and_twice_it_nearly_always(effect):
    rng = np.random.default_rng(12)
    power = diagnose(_conditions(SPEEDS, rng, lambda w, v, m: 0.0), n_boot=399).verdict["power"]
    assert set(power) >= {"scale", "speed_linear", "speed_quadratic", "width", "moisture"}
    b = power[effect]["magnitude"]
    assert power[effect]["percent"] == pytest.approx(100 * np.expm1(b))
    rates = []
    for factor in (1.0, 2.0):
        found = sum(diagnose(_conditions(SPEEDS, rng, SHAPES[effect](-factor * b)), n_boot=399,
                             seed=s).verdict["effect"] != [] for s in range(30))
        rates.append(found / 30)
    # measured with these seeds: 1.0 / 1.0 for all three (stated 6.1 %, 15.3 %, 15.5 %); with
    # another noise realisation (seed 2: stated 4.3 %, 10.6 %, 10.6 %) 0.68, 0.95 and 0.97 at
    # the stated magnitude: the estimate follows the data set's own stated variances
    assert rates[0] >= 0.5 and rates[1] >= 0.9

"""Refactors prove themselves here: four golden scenes (``golden.py``) run again and compared
with the arrays recorded before, bit for bit (``np.array_equal``), on 1 and 2 threads.

The arrays were recorded with fused multiply-adds (the default math mode): a CPU without FMA,
or ``SOILBIN_STRICT_MATH=1``, computes other last bits, so the comparison is skipped there
with the reason. A deliberate change of the physics records them again
(``python tests/engine/golden.py``) in its own commit, which says why. Terms the energy
ledger gained after a recording (a new mechanism, off in these scenes) must be exactly zero.
"""
import numba
import numpy as np
import pytest

from soilbin.engine.jit import FASTMATH

from golden import SCENES, THREADS, path, record, scene_run


def _has_fma():
    try:
        with open("/proc/cpuinfo") as f:
            return " fma " in next(line for line in f if line.startswith("flags")) + " "
    except (OSError, StopIteration):
        return False


pytestmark = pytest.mark.skipif(not (FASTMATH and _has_fma()),
                                reason="golden arrays were recorded with FMA contraction")


@pytest.mark.parametrize("threads", THREADS)
@pytest.mark.parametrize("name", SCENES)
def test_golden_scene_is_bit_identical(name, threads, exact_threads):
    if threads > numba.config.NUMBA_NUM_THREADS:
        pytest.skip(f"needs {threads} Numba threads")
    previous = numba.get_num_threads()
    try:
        got = record(scene_run(name, threads))
    finally:
        numba.set_num_threads(previous)
    with np.load(path(name)) as want:
        assert sorted(got) == sorted(want.files)
        different = [k for k in want.files if not k.startswith("energy")
                     and not np.array_equal(got[k], want[k])]
        energy = dict(zip(got["energy_names"], got["energy"]))
        recorded = dict(zip(want["energy_names"], want["energy"]))
    # energy terms the ledger gained since the recording (mechanisms that are off) are zero
    assert set(recorded) <= set(energy)
    assert all(energy[k] == 0.0 for k in set(energy) - set(recorded))
    different += [f"energy.{k}" for k, v in recorded.items() if not np.array_equal(energy[k], v)]
    assert not different, f"{name} on {threads} threads differs in {different}"

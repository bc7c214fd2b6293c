"""The engine's compiler flags: fused multiply-adds by default, strict IEEE order on request."""
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

# a * b + c with a * b = 1 - 2^-60 exactly: rounded to 1 before the addition (strict order,
# result 0) or kept exact by a fused multiply-add (result -2^-60)
_PROBE = """
import json
from numba import njit
from soilbin.engine import jit

@njit(**dict(jit.JIT, cache=False))
def mul_add(a, b, c):
    return a * b + c

e = 2.0 ** -30
print(json.dumps({"strict": jit.STRICT_MATH, "value": mul_add(1.0 + e, 1.0 - e, -1.0)}))
"""


def _cpu_has_fma():
    try:
        return " fma " in f" {Path('/proc/cpuinfo').read_text()} ".replace("\n", " ")
    except OSError:
        return False


def _probe(tmp_path, strict):
    env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path))  # leaves the engine's cache alone
    env.pop("SOILBIN_STRICT_MATH", None)
    if strict:
        env["SOILBIN_STRICT_MATH"] = "1"
    out = subprocess.run([sys.executable, "-c", _PROBE], env=env, capture_output=True, text=True,
                         check=True, timeout=300)
    return json.loads(out.stdout.strip().splitlines()[-1])


def test_strict_math_keeps_the_ieee_order_of_a_multiply_add(tmp_path):
    found = _probe(tmp_path, strict=True)
    assert found == {"strict": True, "value": 0.0}


@pytest.mark.skipif(not _cpu_has_fma(), reason="the CPU has no fused multiply-add")
def test_by_default_the_kernels_fuse_multiply_adds(tmp_path):
    found = _probe(tmp_path, strict=False)
    assert found == {"strict": False, "value": -(2.0 ** -60)}

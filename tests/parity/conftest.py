"""Parity suite (pytest marker ``yade``): skipped, with the reason, when Yade is absent;
with ``SOILBIN_REQUIRE_YADE=1`` (CI) a missing Yade fails instead, so the step cannot pass
by skipping everything.

Helpers live in ``parity_helpers.py``; every module sets ``pytestmark = pytest.mark.yade``
(the default ``pytest`` run excludes the marker through ``addopts``).
"""
import os

import pytest

from parity_helpers import YADE_REASON
from soilbin.workflow.interop.yade_records import yade_executable


@pytest.fixture(autouse=True)
def _needs_yade():
    if yade_executable() is None:
        if os.environ.get("SOILBIN_REQUIRE_YADE") == "1":
            pytest.fail(YADE_REASON + " (SOILBIN_REQUIRE_YADE=1)")
        pytest.skip(YADE_REASON)


@pytest.fixture
def yade_dir(tmp_path):
    """Where a case's Yade script runs and records (a temporary directory)."""
    d = tmp_path / "yade"
    d.mkdir()
    return d

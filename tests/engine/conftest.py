"""Shared fixtures of the engine tests."""
import pytest

from soilbin.engine import core_budget


@pytest.fixture
def exact_threads(monkeypatch):
    """Time loops run on the thread counts the test names, whatever else runs on the machine
    (the core budget would otherwise share the cores with other soilbin processes)."""
    monkeypatch.setenv(core_budget.ENV, "off")

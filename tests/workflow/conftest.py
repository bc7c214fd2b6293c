"""Shared fixtures: one tiny finished campaign for the analysis tests."""
import pytest

from tiny import run_tiny


@pytest.fixture(scope="session")
def tiny_campaign(tmp_path_factory):
    """``(config, results)`` of a finished tiny campaign: 2 tools x 2 speeds x 2 models."""
    return run_tiny(tmp_path_factory.mktemp("tiny_campaign"))

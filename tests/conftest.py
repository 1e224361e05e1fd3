"""Shared fixtures: built FMUs (built once per session, only if stale) and short scenarios."""
from __future__ import annotations

import pytest


@pytest.fixture(scope="session")
def built_fmus():
    """name -> path of every built-in FMU, built if stale."""
    from fmus.build import ensure_built

    return {name: path for name, (path, _) in ensure_built().items()}


@pytest.fixture
def short_scenario():
    """The default scenario cut to a few milliseconds, without a log unless a test asks for one."""
    from orchestrator.scenario import load_scenario

    def make(stop_time=0.005, overrides=(), **kwargs):
        return load_scenario(stop_time=stop_time, overrides=["log.enabled=false", *overrides], **kwargs)

    return make

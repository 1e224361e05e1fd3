"""Shared fixtures: built FMUs (built once per session, only if stale) and short scenarios."""
from __future__ import annotations

import os

# Small dense matrices everywhere: BLAS threads only add contention on 2 cores (seen 10-60x slower
# model builds while another process ran). Set before numpy is imported; subprocesses inherit it.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")

import pytest


@pytest.fixture(scope="session", autouse=True)
def isolated_compliance_cache(tmp_path_factory):
    """The Part I compliance cache of this session: a fresh folder, never the user's ~/.cache."""
    root = tmp_path_factory.mktemp("railcosim_cache")
    old = os.environ.get("RAILCOSIM_CACHE_DIR")
    os.environ["RAILCOSIM_CACHE_DIR"] = str(root)
    yield root
    if old is None:
        os.environ.pop("RAILCOSIM_CACHE_DIR", None)
    else:
        os.environ["RAILCOSIM_CACHE_DIR"] = old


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

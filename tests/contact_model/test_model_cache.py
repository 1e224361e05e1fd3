"""The models cache (contact_model.array_cache.memoized): scipy's set-up solves of the co-simulation models
stored on disk, so a warm run neither repeats them nor imports scipy.

References: for the unit tests, the function's own result computed without a cache (a cache may only
return what the computation gives, bit for bit); for the run, the same scenario in a fresh interpreter with
RAILCOSIM_NO_CACHE=1, whose every logged value the warm run must reproduce exactly, and Python's own
sys.modules for what a process imported.
"""

import json
import os
import subprocess
import sys

import numpy as np
import pytest

from contact_model import array_cache
from contact_model.hertz import HertzGeometry, hertz_contact


@pytest.fixture
def cache_dir(tmp_path, monkeypatch):
    monkeypatch.setenv("RAILCOSIM_CACHE_DIR", str(tmp_path))
    monkeypatch.delenv("RAILCOSIM_NO_CACHE", raising=False)
    return tmp_path / array_cache.MODELS_FOLDER


def test_a_computed_entry_is_stored_and_returned_bit_for_bit_without_computing(cache_dir):
    calls = []
    M = np.random.default_rng(1).normal(size=(6, 6))

    def compute():
        calls.append(1)
        return {"E": np.linalg.matrix_power(M, 3)}

    first = array_cache.memoized("cube", (M,), compute, library="numpy")
    second = array_cache.memoized("cube", (M,), compute, library="numpy")
    assert calls == [1] and np.array_equal(first["E"], second["E"])
    assert first["E"].tobytes() == np.linalg.matrix_power(M, 3).tobytes()
    M[0, 0] = np.nextafter(M[0, 0], np.inf)  # one ulp: another key
    array_cache.memoized("cube", (M,), compute, library="numpy")
    assert calls == [1, 1] and len(list(cache_dir.glob("cube-*.npz"))) == 2


def test_disabled_or_unwritable_cache_computes_every_time(tmp_path, monkeypatch):
    calls = []

    def compute():
        calls.append(1)
        return {"x": np.arange(3.0)}

    monkeypatch.setenv("RAILCOSIM_NO_CACHE", "1")
    array_cache.memoized("k", (1.0,), compute, library="numpy")
    array_cache.memoized("k", (1.0,), compute, library="numpy")
    assert calls == [1, 1]
    monkeypatch.delenv("RAILCOSIM_NO_CACHE")
    blocker = tmp_path / "file"
    blocker.write_text("")
    monkeypatch.setenv("RAILCOSIM_CACHE_DIR", str(blocker))  # models/ cannot be made under a file
    with pytest.warns(UserWarning, match="not written"):
        got = array_cache.memoized("k", (1.0,), compute, library="numpy")
    assert calls == [1, 1, 1] and np.array_equal(got["x"], np.arange(3.0))


def test_the_models_folder_keeps_its_most_recently_used_entries_within_its_size(cache_dir, monkeypatch):
    """With room for three entries, storing a fourth deletes the one used least recently (by modification time,
    which a load refreshes), not the one stored first."""
    calls = []

    def entry(n):
        def compute():
            calls.append(n)
            return {"x": np.full(1024, float(n))}
        return array_cache.memoized("block", (float(n),), compute, library="numpy")

    paths = []
    for n in range(3):
        before = set(cache_dir.glob("block-*.npz"))
        entry(n)
        (path,) = set(cache_dir.glob("block-*.npz")) - before
        paths.append(path)
    for path, age_s in zip(paths, (40, 30, 20)):  # stored in order 0, 1, 2, distinct ages
        os.utime(path, (path.stat().st_atime - age_s, path.stat().st_mtime - age_s))
    monkeypatch.setattr(array_cache, "MODELS_MAX_BYTES", int(3.5 * paths[0].stat().st_size))
    assert np.array_equal(entry(0)["x"], np.zeros(1024))  # a hit: entry 0 is now the most recently used
    entry(3)  # a fourth: entry 1, used longest ago, goes
    assert calls == [0, 1, 2, 3] and not paths[1].exists() and paths[0].exists() and paths[2].exists()
    entry(1)
    assert calls == [0, 1, 2, 3, 1] and len(list(cache_dir.glob("block-*.npz"))) == 3


def test_a_damaged_entry_is_recomputed(cache_dir):
    geometry = HertzGeometry()
    cold = hertz_contact(geometry, 1e5)
    (entry,) = cache_dir.glob("hertz_shape-*.npz")
    entry.write_bytes(entry.read_bytes()[:40])
    with pytest.warns(UserWarning, match="ignored and deleted"):
        warm = hertz_contact(geometry, 1e5)
    assert warm == cold and len(list(cache_dir.glob("hertz_shape-*.npz"))) == 1


_RUN = """
import hashlib, json, sys
from orchestrator.execution import run_scenario
from orchestrator.observers import Observer
from orchestrator.validation import validate_scenario

class Digest(Observer):
    def __init__(self):
        self.h = hashlib.sha256()
    def on_step(self, t, values, report):
        for name in sorted(values):
            for a in values[name]:
                self.h.update(a.tobytes())

digest = Digest()
v = validate_scenario(None, overrides=["log.enabled=false"], stop_time=0.01)
run_scenario(v.scenario, [digest], checked=v.paths)
print(json.dumps({"digest": digest.h.hexdigest(), "scipy": sorted(m for m in sys.modules if m.split(".")[0] == "scipy")[:3]}))
"""


def test_a_warm_run_imports_no_scipy_and_reproduces_an_uncached_run(tmp_path, built_fmus):
    def run(**env):
        environment = {k: v for k, v in os.environ.items() if k not in ("RAILCOSIM_CACHE_DIR", "RAILCOSIM_NO_CACHE")}
        proc = subprocess.run([sys.executable, "-c", _RUN], capture_output=True, text=True, timeout=300,
                              env=environment | env)
        assert proc.returncode == 0, proc.stderr
        return json.loads(proc.stdout.splitlines()[-1])

    uncached = run(RAILCOSIM_NO_CACHE="1")
    cold = run(RAILCOSIM_CACHE_DIR=str(tmp_path))
    warm = run(RAILCOSIM_CACHE_DIR=str(tmp_path))
    assert uncached["scipy"] and cold["scipy"]  # without the entries, scipy computes them
    assert warm["scipy"] == []
    assert warm["digest"] == cold["digest"] == uncached["digest"]
    kinds = sorted(p.name.split("-")[0] for p in (tmp_path / array_cache.MODELS_FOLDER).glob("*.npz"))
    assert kinds == ["eigh", "expm", "hertz_shape"]

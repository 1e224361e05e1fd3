"""The compliance cache: location, keys, atomic verified entries, and that a warm run equals a cold one.

Reference for the warm run: the cold run's own models and results in the same session, which must be
reproduced bit for bit (a cache that returns anything else is wrong, whatever the physics).
"""

import subprocess
import sys
import warnings

import numpy as np
import pytest

from contact_model import array_cache
from contact_model.array_cache import ArrayCache
from contact_model.crack import cache, rolling

ARRAYS = {"C": np.arange(12.0).reshape(3, 4), "x": np.linspace(0, 1, 5), "name": np.array("cholmod")}


def test_default_location_and_switches(monkeypatch, tmp_path):
    monkeypatch.delenv("RAILCOSIM_CACHE_DIR", raising=False)
    monkeypatch.delenv("RAILCOSIM_NO_CACHE", raising=False)
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    assert cache.default_root() == tmp_path / "xdg" / "railcosim" / "crack"
    monkeypatch.setenv("RAILCOSIM_CACHE_DIR", str(tmp_path / "mine"))
    assert cache.resolve("auto").root == tmp_path / "mine" / "crack"
    assert cache.resolve(tmp_path / "here").root == tmp_path / "here"
    assert cache.resolve(None) is None
    monkeypatch.setenv("RAILCOSIM_NO_CACHE", "1")
    assert cache.resolve("auto") is None


def test_round_trip_and_key_parts(tmp_path):
    store = ArrayCache(tmp_path)
    k = array_cache.key("rail", np.arange(3), 2.1e11, 0.3)
    assert k != array_cache.key("rail", np.arange(3), 2.1e11, 0.31)
    assert k != array_cache.key("rail", np.arange(3.0), 2.1e11, 0.3)  # dtype is part of the key
    assert store.load("rail", k) is None
    store.store("rail", k, ARRAYS)
    got = store.load("rail", k)
    assert set(got) == set(ARRAYS) and all(np.array_equal(got[n], ARRAYS[n]) for n in ARRAYS)
    assert not list(tmp_path.glob("*.tmp"))


def corrupt(path, how):
    data = path.read_bytes()
    if how == "truncated":
        path.write_bytes(data[: len(data) // 2])
    elif how == "flipped":
        i = data.index(np.arange(12.0).tobytes()) + 8  # one value of C, inside the stored array
        path.write_bytes(data[:i] + bytes([data[i] ^ 0x40]) + data[i + 1:])


@pytest.mark.parametrize("how", ["truncated", "flipped"])
def test_damaged_entry_is_rejected_and_deleted(tmp_path, how):
    store = ArrayCache(tmp_path)
    path = store.store("rail", "abc", ARRAYS)
    corrupt(path, how)
    with pytest.warns(UserWarning, match="ignored and deleted"):
        assert store.load("rail", "abc") is None
    assert not path.exists()


def test_entry_under_another_key_is_rejected(tmp_path):
    store = ArrayCache(tmp_path)
    store.store("rail", "abc", ARRAYS).rename(store.path("rail", "xyz"))
    with pytest.warns(UserWarning, match="another key"):
        assert store.load("rail", "xyz") is None


def test_killed_writer_leaves_no_entry(tmp_path):
    """A writer killed inside np.savez leaves only its temporary file, which no reader takes for an entry."""
    code = ("import os, numpy as np, signal\n"
            "from contact_model.array_cache import ArrayCache\n"
            "real = np.savez\n"
            "def savez(fh, **a):\n"
            "    fh.write(b'PK partial')\n"
            "    fh.flush()\n"
            "    os.kill(os.getpid(), signal.SIGKILL)\n"
            "np.savez = savez\n"
            f"ArrayCache({str(tmp_path)!r}).store('rail', 'abc', {{'C': np.ones(3)}})\n")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, check=False)
    assert proc.returncode == -9
    assert len(list(tmp_path.glob(".rail-abc-*.tmp"))) == 1
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert ArrayCache(tmp_path).load("rail", "abc") is None


def test_unwritable_cache_warns_and_the_run_goes_on(tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("")
    with pytest.warns(UserWarning, match="not written"):
        assert ArrayCache(blocker / "sub").store("rail", "abc", ARRAYS) is None


def test_warm_build_equals_cold_and_friction_reuses_the_entries(coarse_cfg, tmp_path):
    cfg = coarse_cfg.with_(x_end=-5e-3)  # a short window: the models are the point here
    cold = rolling.build_models(cfg, cache_dir=tmp_path)
    assert "cache" not in cold.tied.seconds and len(list(tmp_path.glob("*.npz"))) == 3
    warm = rolling.build_models(cfg.with_(mu=0.3, load=8e6), cache_dir=tmp_path)  # not part of the key
    for part in ("tied", "cracked", "wheel"):
        assert "cache" in getattr(warm, part).seconds
    assert np.array_equal(warm.tied.C, cold.tied.C) and np.array_equal(warm.cracked.C, cold.cracked.C)
    assert np.array_equal(warm.wheel.G, cold.wheel.G) and np.array_equal(warm.cracked.crack_r, cold.cracked.crack_r)
    assert warm.cracked.factorisation == cold.cracked.factorisation
    assert any("read from the cache" in line for line in warm.summary())
    warm.cfg = cold.cfg
    a, b = rolling.run_variants(cold, ("gap",)), rolling.run_variants(warm, ("gap",))
    assert np.array_equal(a.dz["gap"], b.dz["gap"]) and np.array_equal(a.KI["gap"], b.KI["gap"])
    other = rolling.build_models(cfg.with_(E=200e9), cache_dir=tmp_path, with_crack=False)  # material is
    assert "cache" not in other.tied.seconds and len(list(tmp_path.glob("*.npz"))) == 5


def test_reproduce_part1_reuses_the_cache(tmp_path, monkeypatch):
    """`railcosim reproduce` runs Part I through run_part1 -> build_models: a second study at the same
    resolution must not compute any compliance again (fe.rail_compliance and rim_kernel are not called)."""
    from contact_model.crack import fe, wheel
    from railway.study_part1 import run_part1

    monkeypatch.setenv("RAILCOSIM_CACHE_DIR", str(tmp_path / "cache"))
    monkeypatch.delenv("RAILCOSIM_NO_CACHE", raising=False)
    tiny = {"surface_size": 1e-3, "step": 1e-3, "x_start": -5e-3, "x_end": 0.0, "contact_halfwidth": 9e-3,
            "face_size": 0.5e-3, "tip_size": 0.02e-3}
    first = run_part1(tiny, None, tmp_path / "a", progress=False)

    def not_again(*args, **kwargs):
        raise AssertionError("compliance computed again despite the cache")

    monkeypatch.setattr(fe, "rail_compliance", not_again)
    monkeypatch.setattr(wheel, "rim_kernel", not_again)
    second = run_part1(tiny, None, tmp_path / "b", progress=False)
    for v in rolling.VARIANTS:
        assert np.array_equal(first.dz[v], second.dz[v]) and np.array_equal(first.KII[v], second.KII[v])

"""Configuration validation and the `railcosim crack` sub-command end to end (tiny model)."""

import argparse
import dataclasses
import math

import numpy as np
import pytest

from contact_model.crack import cli
from contact_model.crack.config import CrackConfig, default_toml, load_config


def test_defaults_are_the_paper_case():
    cfg = load_config(None)
    assert cfg == CrackConfig()
    assert cfg.crack_length == 20.3e-3 and math.degrees(cfg.crack_angle) == pytest.approx(25.0)
    assert cfg.load == 9e6 and cfg.mu == 0.4 and cfg.mu_faces == 0.0 and cfg.gap_mouth == 15e-6
    assert cfg.step == 0.125e-3 and cfg.E == 210e9 and cfg.nu == 0.3


def test_default_toml_round_trips(tmp_path):
    path = tmp_path / "crack.toml"
    path.write_text(default_toml())
    got, want = dataclasses.asdict(load_config(path)), dataclasses.asdict(CrackConfig())
    assert got == pytest.approx(want, rel=1e-12)


def test_all_problems_reported_with_file_and_key(tmp_path):
    path = tmp_path / "bad.toml"
    path.write_text('[wheel]\nradius_mm = -1\nload_kn = 3\n[crack]\nangle_deg = "steep"\n[pitch]\nx = 1\n')
    with pytest.raises(ValueError) as err:
        load_config(path)
    text = str(err.value)
    assert str(path) in text
    assert "wheel.radius_mm = -1: must be > 0" in text
    assert "unknown key wheel.load_kn; valid keys: radius_mm, hub_radius_mm, load_kN_per_mm, mu" in text
    assert "crack.angle_deg = 'steep': expected a number" in text
    assert "unknown section [pitch]; valid sections: material, crack, wheel" in text


def test_cross_field_checks(tmp_path):
    path = tmp_path / "step.toml"
    path.write_text("[rolling]\nstep_mm = 0.1\n")
    with pytest.raises(ValueError, match="rolling.step_mm=0.1 must be a positive integer multiple"):
        load_config(path)


def test_missing_file_and_bad_toml(tmp_path):
    with pytest.raises(FileNotFoundError, match="omit --config for the defaults"):
        load_config(tmp_path / "nope.toml")
    bad = tmp_path / "broken.toml"
    bad.write_text("[wheel\n")
    with pytest.raises(ValueError, match="not valid TOML"):
        load_config(bad)


def run_cli(argv):
    parser = argparse.ArgumentParser()
    cli.add_arguments(parser)
    return cli.run(parser.parse_args(argv))


def test_cli_end_to_end(tmp_path):
    cfg = tmp_path / "tiny.toml"
    cfg.write_text("[rolling]\nsurface_size_mm = 1.0\nx_start_mm = -5.0\nx_end_mm = 25.0\ncontact_halfwidth_mm = 9.0\n"
                   "[crack]\nface_size_mm = 0.5\ntip_size_mm = 0.02\n")
    out = tmp_path / "out"
    assert run_cli(["--variant", "both", "--config", str(cfg), "--out", str(out), "--step", "1.0"]) == 0
    for v in ("closed", "gap"):
        assert (out / v / "dz.csv").read_text().splitlines()[0] == "x_m,dz_m"
        assert (out / v / "sif.csv").read_text().splitlines()[0] == "x_m,KI_Pa_sqrt_m,KII_Pa_sqrt_m"
        data = np.loadtxt(out / v / "dz.csv", delimiter=",", skiprows=1)
        assert data.shape == (31, 2) and data[0, 0] == pytest.approx(-5e-3) and data[:, 1].max() > 1e-6
    hist = np.load(out / "history.npz")
    assert {"tied/delta", "closed/p", "gap/opening", "gap/dz", "config/load", "gap/pressure"} <= set(hist.files)
    assert hist["gap/pressure"].shape == hist["gap/p"].shape and hist["gap/pressure"].max() > 5e8
    assert (out / "dz.png").stat().st_size > 10_000 and (out / "sif.png").stat().st_size > 10_000


def test_cli_user_mistakes(tmp_path):
    with pytest.raises(ValueError, match="--step -1"):
        run_cli(["--step", "-1"])
    with pytest.raises(ValueError, match="positive integer multiple"):
        run_cli(["--step", "0.1"])
    f = tmp_path / "file"
    f.write_text("")
    with pytest.raises(ValueError, match="is not a directory"):
        run_cli(["--out", str(f)])
    with pytest.raises(FileNotFoundError):
        run_cli(["--config", str(tmp_path / "missing.toml")])


def test_cli_reports_the_factorisation_and_reuses_the_cache(tmp_path, capsys):
    cfg = tmp_path / "tiny.toml"
    cfg.write_text("[rolling]\nsurface_size_mm = 1.0\nx_start_mm = -5.0\nx_end_mm = 0.0\ncontact_halfwidth_mm = 9.0\n"
                   "[crack]\nface_size_mm = 0.5\ntip_size_mm = 0.02\n")
    store = tmp_path / "cache"
    common = ["--variant", "gap", "--config", str(cfg), "--out", str(tmp_path / "out"), "--step", "1.0"]
    assert run_cli([*common, "--factorisation", "superlu", "--cache-dir", str(store)]) == 0
    first = capsys.readouterr().out
    assert "cracked rail: " in first and "SuperLU sparse LU" in first and f"compliance cache: {store}" in first
    assert "read from the cache" not in first
    assert run_cli([*common, "--cache-dir", str(store)]) == 0
    second = capsys.readouterr().out
    assert second.count("read from the cache") == 3 and "(computed by SuperLU" in second
    results = [[line for line in out.splitlines() if line.startswith("gap: max dz")] for out in (first, second)]
    assert len(results[0]) == 1 and results[0] == results[1]
    assert run_cli([*common, "--no-cache"]) == 0
    third = capsys.readouterr().out
    assert "compliance cache: disabled" in third and "read from the cache" not in third
    with pytest.raises(ValueError, match="--cache-dir .* is not a directory"):
        run_cli([*common, "--cache-dir", str(cfg)])

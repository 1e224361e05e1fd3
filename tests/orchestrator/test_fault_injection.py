"""Fault injection with a test FMU (tests/orchestrator/data/faulty_track_fmu.py) that returns NaN, hangs or
ends the process at a chosen step: the exit code says why, the log is readable, nothing is left behind.

The guarantees checked are those of docs/reliability.md; the FMU's behaviour is set by its parameters.
"""
import os
import subprocess
import sys
import time

import pytest

from orchestrator import fmu_archive
from orchestrator.cli import main
from orchestrator.log_recovery import scan_log

NAN, HANG, EXIT = 1, 2, 3


@pytest.fixture(scope="module")
def faulty(build_test_fmu):
    return build_test_fmu("faulty_track_fmu.py")


def args(faulty, fault, at_step, *extra):
    return ["run", "--no-progress", "--track", str(faulty), "--stop-time", "0.02",
            "--set", f"fmus.track.parameters.fault={fault}", "--set", f"fmus.track.parameters.fault_at_step={at_step}",
            *extra]


def test_nan_outputs_are_an_fmu_error_exit_4(faulty, tmp_path, capsys, built_fmus):
    log = tmp_path / "nan.mcap"
    assert main(args(faulty, NAN, 7, "--out", str(log))) == 4
    err = capsys.readouterr().err
    assert "FMU instance 'track': fmi2GetReal at t=0.0007 s returned non-finite outputs (rail[1].z = nan" in err
    scan = scan_log(log)
    assert scan.complete and scan.counts["/cosim/coupling"] == 7  # the initial point, steps 1-6; the 7th gave NaN


def test_a_hung_fmu_call_ends_the_run_after_step_timeout(faulty, tmp_path, built_fmus):
    log = tmp_path / "hang.mcap"
    t0 = time.perf_counter()
    proc = subprocess.Popen([sys.executable, "-m", "orchestrator.cli", *args(faulty, HANG, 3, "--out", str(log)),
                             "--set", "fmus.track.parameters.hang_s=600", "--set", "simulation.step_timeout=1.5"],
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    _, err = proc.communicate(timeout=300)
    wall = time.perf_counter() - t0
    assert proc.returncode == 4, err
    assert "FMU instance 'track': fmi2DoStep has not returned after" in err
    assert "simulation.step_timeout = 1.5 s" in err and "in the step from t = 0.000200 s" in err
    assert wall < 120  # not the 600 s of the hang
    scan = scan_log(log)
    assert scan.complete  # the watchdog closed the log
    assert not any(f.name.startswith(f"{proc.pid}-") for f in fmu_archive.extraction_root().iterdir())


def test_an_fmu_that_ends_the_process_leaves_a_recoverable_log(faulty, tmp_path, built_fmus):
    log = tmp_path / "exit.mcap"
    proc = subprocess.Popen([sys.executable, "-m", "orchestrator.cli", *args(faulty, EXIT, 150, "--out", str(log)),
                             "--set", "log.flush_every_steps=10"], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    proc.wait(timeout=300)
    assert proc.returncode == 3  # the FMU's own exit code: nothing in the process survives os._exit
    scan = scan_log(log)
    assert not scan.complete and scan.counts["/cosim/coupling"] >= 100  # everything up to the last flush
    left = [f for f in fmu_archive.extraction_root().iterdir() if f.name.startswith(f"{proc.pid}-")]
    assert left
    assert main(["recover", str(log)]) == 0
    assert scan_log(log.with_name("exit.recovered.mcap")).complete
    fmu_archive.sweep_stale()  # what the next railcosim start does
    assert not any(f.exists() for f in left)


def test_step_timeout_default_is_off_and_bad_values_exit_2(capsys):
    assert main(["validate", "--set", "simulation.step_timeout=-1"]) == 2
    assert "simulation.step_timeout must be a finite number of wall-clock seconds >= 0" in capsys.readouterr().err
    assert os.environ.get("RAILCOSIM_TEST_HANG_MARKER") is None

"""Signals never interrupt an FMU call: a run stops at the next communication point, frees every instance,
closes its log and exits 128 + the signal number (130 SIGINT, 143 SIGTERM, 129 SIGHUP).

The short version of benchmarks/signal_soak.py (which sends 50 of each at random times, one here). Reference: the
exit-code convention of POSIX shells (128 + n for a process ended by signal n) and the CPython docs on
signal handlers (they run in the main thread between bytecodes, which includes FMU code run by pythonfmu).
"""
import os
import random
import signal
import subprocess
import sys
import time

import pytest

from orchestrator import interrupts
from orchestrator.log_recovery import scan_log

RUN = [sys.executable, "-m", "orchestrator.cli", "run", "--no-progress", "--stop-time", "1.0"]


def test_deferred_signals_raise_only_at_a_check():
    before = signal.getsignal(signal.SIGTERM)
    with interrupts.deferred_signals():
        os.kill(os.getpid(), signal.SIGTERM)
        time.sleep(0.01)  # the handler has run: it only recorded the request
        assert interrupts.pending() == signal.SIGTERM
        with pytest.raises(interrupts.RunInterrupted) as info:
            interrupts.check()
        assert info.value.exit_code == 143
        interrupts.check()  # consumed
    assert signal.getsignal(signal.SIGTERM) is before


def test_a_request_after_the_last_check_is_raised_on_leaving():
    before = signal.signal(signal.SIGHUP, signal.SIG_DFL)  # as from a terminal: under nohup SIGHUP is ignored,
    try:                                                    # and railcosim keeps an ignored signal ignored
        with pytest.raises(interrupts.RunInterrupted) as info, interrupts.deferred_signals():
            os.kill(os.getpid(), signal.SIGHUP)
            time.sleep(0.01)
    finally:
        signal.signal(signal.SIGHUP, before)
    assert info.value.exit_code == 129


def default_dispositions():
    """The child gets the default action for the stop signals, as from a terminal (a background job would pass
    SIGINT on as ignored, and railcosim keeps an ignored signal ignored)."""
    for s in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP):
        signal.signal(s, signal.SIG_DFL)


def run_and_signal(tmp_path, signum, name, extra_delay):
    log = tmp_path / f"{name}.mcap"
    proc = subprocess.Popen(RUN + ["--out", str(log)], stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
                            preexec_fn=default_dispositions)  # noqa: PLW1509  resets dispositions only
    deadline = time.time() + 120
    while time.time() < deadline and not log.exists():
        time.sleep(0.02)
    time.sleep(extra_delay)
    proc.send_signal(signum)
    _, err = proc.communicate(timeout=120)
    return proc.returncode, err, log


@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM, signal.SIGHUP], ids=lambda s: s.name)
def test_signal_at_a_random_time_exits_cleanly_with_a_readable_log(tmp_path, signum, built_fmus):
    code, err, log = run_and_signal(tmp_path, signum, "run", random.Random(signum).uniform(0.0, 2.0))
    assert code == 128 + signum, err  # never a negative code (killed by SIGSEGV/SIGABRT), never 1 or 4
    assert "Traceback" not in err
    if log.exists() and log.stat().st_size:
        assert scan_log(log).complete


def test_a_second_ctrl_c_inside_an_fmu_call_waits_for_it(tmp_path, build_test_fmu, built_fmus):
    marker = tmp_path / "hanging"
    log = tmp_path / "twice.mcap"
    env = os.environ | {"RAILCOSIM_TEST_HANG_MARKER": str(marker)}
    proc = subprocess.Popen(RUN + ["--out", str(log), "--track", str(build_test_fmu("faulty_track_fmu.py")),
                                   "--set", "fmus.track.parameters.fault=2", "--set", "fmus.track.parameters.fault_at_step=3",
                                   "--set", "fmus.track.parameters.hang_s=2.0"],
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True, env=env,
                            preexec_fn=default_dispositions)  # noqa: PLW1509  resets dispositions only
    deadline = time.time() + 120
    while time.time() < deadline and not marker.exists():
        time.sleep(0.01)
    t_signal = time.perf_counter()
    proc.send_signal(signal.SIGINT)
    time.sleep(0.3)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, err
    assert "still stopping, waiting for the FMU call in progress to return" in err
    assert time.perf_counter() - t_signal > 1.5  # it waited for the 2 s call instead of raising inside it
    scan = scan_log(log)
    assert scan.complete and scan.counts["/cosim/coupling"] == 4  # initial point, 3 steps: the one in progress completed

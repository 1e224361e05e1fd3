"""Log files: exclusive creation, no silent overwrite, write failures that stop the run, and logs of runs
that died unclosed read and recovered.

The recovered files are checked with a reader that is not ours: the official TypeScript MCAP library
(@mcap/core, tests/js) with CRC validation, the one Foxglove-style viewers use (conftest.independent_mcap_reader).
"""
import resource
import signal
import subprocess
import sys
import time

import pytest

from orchestrator.cli import main
from orchestrator.errors import OutputError
from orchestrator.log_recovery import scan_log
from orchestrator.mcap_log import open_exclusive

RUN = [sys.executable, "-m", "orchestrator.cli", "run", "--no-progress"]


def test_a_second_writer_gets_a_clear_error(tmp_path):
    path = tmp_path / "run.mcap"
    first = open_exclusive(path)
    try:
        with pytest.raises(OutputError, match="run.mcap exists; pass --force"):
            open_exclusive(path)
        with pytest.raises(OutputError, match="run.mcap is being written by another railcosim run"):
            open_exclusive(path, overwrite=True)
    finally:
        first.close()
    open_exclusive(path, overwrite=True).close()  # released: now it may be replaced


@pytest.mark.parametrize("make, expected", [
    (lambda p: p.mkdir(), "is a folder"),
    (lambda p: p.write_text("notes"), "exists; pass --force"),
])
def test_log_path_problems_exit_2(tmp_path, capsys, make, expected, built_fmus):
    target = tmp_path / "x.mcap"
    make(target)
    assert main(["run", "--no-progress", "--stop-time", "0.001", "--out", str(target)]) == 2
    err = capsys.readouterr().err
    assert expected in err and str(target) in err and "Traceback" not in err


def test_devices_and_unwritable_places_are_refused(capsys, built_fmus):
    for target, expected in (("/dev/full", "/dev/full is not a folder"), ("/proc/railcosim/x.mcap", "/proc")):
        assert main(["run", "--no-progress", "--stop-time", "0.001", "--out", target, "--force"]) == 2
        err = capsys.readouterr().err
        assert expected in err and "Traceback" not in err, err


def test_existing_log_replaced_only_with_force(tmp_path, built_fmus):
    target = tmp_path / "run.mcap"
    target.write_bytes(b"an earlier run")
    proc = subprocess.run(RUN + ["--stop-time", "0.002", "--out", str(target)], capture_output=True, text=True, check=False)
    assert proc.returncode == 2 and target.read_bytes() == b"an earlier run"
    proc = subprocess.run(RUN + ["--stop-time", "0.002", "--out", str(target), "--force"], capture_output=True, text=True, check=False)
    assert proc.returncode == 0, proc.stderr
    assert scan_log(target).complete


def test_two_runs_on_one_path_never_mix(tmp_path, built_fmus):
    """Two writers of the same --out: one writes a complete log, the other exits 2 and touches nothing."""
    target = tmp_path / "shared.mcap"
    procs = [subprocess.Popen(RUN + ["--stop-time", "0.05", "--out", str(target)], stdout=subprocess.PIPE,
                              stderr=subprocess.PIPE, text=True) for _ in range(2)]
    results = [(p.wait(), p.stderr.read()) for p in procs]
    codes = sorted(code for code, _ in results)
    assert codes == [0, 2], results
    loser = next(err for code, err in results if code == 2)
    assert "shared.mcap" in loser and ("exists" in loser or "another" in loser)
    scan = scan_log(target)
    assert scan.complete and scan.counts["/cosim/coupling"] == 501  # the initial point and 500 steps


def _limit_file_size(limit):
    def preexec():
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)  # writes past the limit fail with EFBIG, like a full disk
        resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit))
    return preexec


def test_disk_full_stops_the_run_at_once_with_exit_2(tmp_path, built_fmus):
    target = tmp_path / "full.mcap"
    t0 = time.perf_counter()
    proc = subprocess.run(RUN + ["--stop-time", "1.0", "--out", str(target), "--set", "log.flush_every_steps=50"],
                          capture_output=True, text=True, check=False,
                          preexec_fn=_limit_file_size(600_000))
    wall = time.perf_counter() - t0
    assert proc.returncode == 2, proc.stderr
    assert f"writing the log {target} failed" in proc.stderr and "railcosim recover" in proc.stderr
    assert "Traceback" not in proc.stderr and proc.stderr.count("\n") < 10
    scan = scan_log(target)
    steps = scan.counts["/cosim/coupling"]
    assert 0 < steps < 10_000  # stopped long before the 10,000 steps of the run
    assert wall < 120


def test_inspect_and_plot_refuse_non_mcap_and_empty_files(tmp_path, capsys):
    text = tmp_path / "notes.mcap"
    text.write_text("hello")
    empty = tmp_path / "empty.mcap"
    empty.touch()
    for args, expected in ((["inspect", str(text)], "not an MCAP file"), (["inspect", str(empty)], "the file is empty"),
                           (["plot", str(text), "wheel_rail.wheel[1].Fz"], "not an MCAP file"),
                           (["recover", str(empty)], "the file is empty"),
                           (["inspect", str(tmp_path / "none.mcap")], "log file not found")):
        assert main(args) == 2, args
        err = capsys.readouterr().err
        assert expected in err and "Traceback" not in err


def test_sigkilled_run_is_inspected_plotted_and_recovered(tmp_path, independent_mcap_reader, built_fmus):
    log = tmp_path / "killed.mcap"
    proc = subprocess.Popen(RUN + ["--out", str(log), "--set", "log.flush_every_steps=20", "--stop-time", "30"],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        deadline = time.time() + 120
        while time.time() < deadline and (not log.exists() or log.stat().st_size < 300_000):
            time.sleep(0.1)
    finally:
        proc.kill()
        proc.wait()
    from orchestrator import fmu_archive

    leftover = [f for f in fmu_archive.extraction_root().iterdir() if f.name.startswith(f"{proc.pid}-")]
    assert leftover  # the killed process could not clean up; the next start does:

    scan = scan_log(log)
    assert not scan.complete and scan.messages > 500  # 300 kB: hundreds of steps' records, however dense
    with pytest.raises(AssertionError):
        independent_mcap_reader(log)  # viewers refuse the unfinished file ...
    out = tmp_path / "fixed.mcap"
    assert main(["recover", str(log), "--out", str(out)]) == 0
    fixed = independent_mcap_reader(out)  # ... and open the recovered one
    assert fixed["messages"] == scan.messages and fixed["statisticsMessageCount"] == scan.messages
    assert fixed["topics"]["/cosim/coupling"] == scan.counts["/cosim/coupling"]
    assert main(["recover", str(log), "--out", str(out)]) == 2  # never overwritten without --force
    assert main(["plot", str(log), "wheel_rail.wheel[1].Fz", "--out", str(tmp_path / "f.png")]) == 0
    assert (tmp_path / "f.png").stat().st_size > 1000

    fmu_archive.sweep_stale()
    assert not any(f.exists() for f in leftover)

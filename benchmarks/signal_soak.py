"""Signal soak: runs of the default scenario stopped by SIGINT, SIGTERM or SIGHUP at random times.

Each trial starts `railcosim run --stop-time 1.0` in a fresh process, waits until its log file exists
(in two thirds of the trials: until the run has started writing it), waits a random 0-3 s more
(loading, initialisation or stepping), sends the signal and, in a third of the trials, a second random
signal 0.05-0.5 s later. Expected every time: exit code 128 + the signal, no
crash (a negative return code is death by a signal's default action, e.g. SIGSEGV) and a complete,
readable log (or none, if the signal came before the run began writing it). Prints one
row per signal with the counts. tests/orchestrator/test_signals.py is the short version in the suite.

    python benchmarks/signal_soak.py [--per-signal 50] [--seed 1]
"""
from __future__ import annotations

import argparse
import random
import signal
import subprocess
import sys
import tempfile
import time
from collections import Counter
from pathlib import Path

SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)


def default_dispositions() -> None:
    """In the child: the default action for the stop signals, as a terminal gives it (a script started in
    the background, or under nohup, passes SIGINT/SIGHUP on as ignored, and railcosim keeps them ignored)."""
    for s in SIGNALS:
        signal.signal(s, signal.SIG_DFL)


def trial(folder: Path, k: int, first: int, second: int | None, delay: float, gap: float, stepping: bool) -> dict:
    from orchestrator.log_recovery import scan_log

    log = folder / f"trial{k}.mcap"
    proc = subprocess.Popen([sys.executable, "-m", "orchestrator.cli", "run", "--no-progress", "--stop-time", "1.0",
                             "--out", str(log)], stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
                            preexec_fn=default_dispositions)  # noqa: PLW1509  resets dispositions only
    deadline = time.time() + 120
    while time.time() < deadline and proc.poll() is None and not (
            log.exists() and (not stepping or log.stat().st_size > 0)):
        time.sleep(0.01)
    time.sleep(delay)
    proc.send_signal(first)
    if second is not None:
        time.sleep(gap)
        if proc.poll() is None:
            proc.send_signal(second)
    _, err = proc.communicate(timeout=300)
    result = {"code": proc.returncode, "traceback": "Traceback" in err, "log": "none"}
    if log.exists():
        try:
            result["log"] = "complete" if scan_log(log).complete else "unfinished"
        except Exception:  # noqa: BLE001  counted as unreadable
            result["log"] = "unreadable"
        log.unlink()
    return result


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--per-signal", type=int, default=50)
    parser.add_argument("--seed", type=int, default=1)
    args = parser.parse_args()
    rng = random.Random(args.seed)
    rows = {s: Counter() for s in SIGNALS}
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix="railcosim_signal_soak_") as tmp:
        plan = [s for s in SIGNALS for _ in range(args.per_signal)]
        rng.shuffle(plan)
        for k, first in enumerate(plan):
            second = rng.choice(SIGNALS) if rng.random() < 1 / 3 else None
            stepping = rng.random() < 2 / 3
            r = trial(Path(tmp), k, first, second, rng.uniform(0.0, 3.0), rng.uniform(0.05, 0.5), stepping)
            c = rows[first]
            c["trials"] += 1
            c["second signal"] += second is not None
            expected = {128 + first} | ({128 + second} if second else set())
            c["exit 128+n"] += r["code"] in expected
            c["other exit"] += r["code"] >= 0 and r["code"] not in expected
            c["crash (<0)"] += r["code"] < 0
            c["traceback"] += r["traceback"]
            c[f"log {r['log']}"] += 1
            if r["code"] not in expected or r["log"] not in ("complete", "none"):
                print(f"  trial {k}: {first.name} then {second.name if second else '-'}: exit {r['code']}, "
                      f"log {r['log']}", flush=True)
    cols = ["trials", "second signal", "exit 128+n", "other exit", "crash (<0)", "traceback", "log complete",
            "log unfinished", "log unreadable", "log none"]
    print(f"signal soak: {len(plan)} trials in {time.perf_counter() - t0:.0f} s (seed {args.seed})")
    print("| signal | " + " | ".join(cols) + " |")
    print("|---|" + "---|" * len(cols))
    for s, c in rows.items():
        print(f"| {s.name} | " + " | ".join(str(c[col]) for col in cols) + " |")
    bad = sum(c["other exit"] + c["crash (<0)"] + c["traceback"] + c["log unfinished"] + c["log unreadable"]
              for c in rows.values())
    print("exit 128+n: 128 + the number of the first signal (or of the second, if it came while the first was "
          "being reported); log none: the signal came before the run wrote its log (nothing to lose)")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())

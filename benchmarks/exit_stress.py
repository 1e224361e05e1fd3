"""Clean exits: many short runs of the default scenario in fresh processes, counting abnormal exits.

The pythonfmu 0.7.0 stolen-reference bug (fmus/fmu_runtime.py) showed as sporadic heap corruption at
interpreter exit. This script runs N short runs with the fix (must be 0 failures) and, with
--compare, N runs with the balance switched off (RAILCOSIM_UNBALANCED_PYTHONFMU=1) to show the
failure it prevents. --load keeps the other core busy, as the crash was more frequent under load.

    python benchmarks/exit_stress.py [--runs 100] [--compare] [--load]
"""
from __future__ import annotations

import argparse
import multiprocessing
import os
import subprocess
import sys
import time


def burn(stop):
    while not stop.is_set():
        sum(i * i for i in range(10000))


def run_many(runs: int, env_extra: dict[str, str]) -> tuple[int, dict[int, int], float]:
    env = os.environ | env_extra
    failures, codes = 0, {}
    t0 = time.perf_counter()
    for k in range(runs):
        env["PYTHONHASHSEED"] = str(k)
        proc = subprocess.run([sys.executable, "-m", "orchestrator.cli", "run", "--stop-time", "0.003", "--no-progress",
                               "--set", "log.enabled=false"], env=env, capture_output=True, text=True)
        codes[proc.returncode] = codes.get(proc.returncode, 0) + 1
        failures += proc.returncode != 0
    return failures, codes, time.perf_counter() - t0


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=100)
    parser.add_argument("--compare", action="store_true", help="also run without the fix")
    parser.add_argument("--load", action="store_true", help="keep one core busy meanwhile")
    args = parser.parse_args()
    stop = multiprocessing.Event()
    loader = multiprocessing.Process(target=burn, args=(stop,)) if args.load else None
    if loader:
        loader.start()
    try:
        rows = [("with fix", *run_many(args.runs, {}))]
        if args.compare:
            rows.append(("without fix", *run_many(args.runs, {"RAILCOSIM_UNBALANCED_PYTHONFMU": "1"})))
    finally:
        if loader:
            stop.set()
            loader.join()
    print(f"{'variant':<12} {'runs':>5} {'failures':>9} {'exit codes':<24} {'wall s':>7}  (load: {args.load})")
    for name, failures, codes, wall in rows:
        print(f"{name:<12} {args.runs:>5} {failures:>9} {str(codes):<24} {wall:>7.1f}")
    return 1 if rows[0][1] else 0


if __name__ == "__main__":
    sys.exit(main())

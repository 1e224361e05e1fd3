"""Runs exit cleanly every time (pythonfmu 0.7.0 heap-corruption regression; see fmus/fmu_runtime.py).

benchmarks/exit_stress.py does 100 runs (optionally under load); the suite does a few with different
hash seeds, each a fresh interpreter loading three numpy-using pythonfmu FMUs.
"""
import os
import subprocess
import sys


def test_short_runs_exit_cleanly(built_fmus):
    codes = []
    for seed in range(8):
        env = os.environ | {"PYTHONHASHSEED": str(seed)}
        proc = subprocess.run([sys.executable, "-m", "orchestrator.cli", "run", "--stop-time", "0.003", "--no-progress",
                               "--set", "log.enabled=false"], env=env, capture_output=True, text=True)
        codes.append(proc.returncode)
    assert codes == [0] * 8

"""Coupling benchmark on the default scenario: accuracy, iterations, cost and stability per scheme and step.

For macro steps {1e-5, 2e-5, 5e-5, 1e-4, 2e-4} s and schemes {jacobi, implicit/none, implicit/aitken,
implicit/iqn-ils}: RMS and max contact-force error against the monolithic reference (relative to
the static wheel load), mean and max iterations, wall seconds per simulated second, and stability.
Then the cost of MCAP logging and the master's overhead (wall time minus time inside FMU calls).

    python benchmarks/coupling.py [--stop-time 0.15] [--steps 1e-5,2e-5,5e-5,1e-4,2e-4] [--repeats 3]
"""
from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from orchestrator.errors import CouplingError
from orchestrator.execution import run_scenario
from orchestrator.mcap_log import McapObserver
from railway.monolithic import solve_reference
from orchestrator.observers import MemoryObserver
from orchestrator.scenario import load_scenario

SCHEMES = (("jacobi", "none"), ("implicit", "none"), ("implicit", "aitken"), ("implicit", "iqn-ils"))
UNSTABLE = 0.5  # a force error above half the static load: the run has blown up


def scenario(h, algorithm, acceleration, stop):
    return load_scenario(stop_time=stop, overrides=[f"simulation.step={h}", f'coupling.algorithm="{algorithm}"',
                                                    f'coupling.acceleration="{acceleration}"', "log.enabled=false",
                                                    "coupling.max_iterations=50"])


def accuracy_table(steps, stop):
    print(f"\nAccuracy vs monolithic reference (DOP853, rtol 1e-9), stop time {stop} s")
    print(f"{'step s':>8} {'scheme':<18} {'rms err':>9} {'max err':>9} {'mean it':>8} {'max it':>7} {'wall/sim':>9} {'stable':>7}")
    for h in steps:
        reference = solve_reference(scenario(h, "implicit", "iqn-ils", stop))
        F0 = reference.static_loads.mean()
        for algorithm, acceleration in SCHEMES:
            s = scenario(h, algorithm, acceleration, stop)
            memory = MemoryObserver()
            t0 = time.perf_counter()
            try:
                run_scenario(s, [memory])
            except CouplingError:
                print(f"{h:>8.0e} {algorithm + '/' + acceleration:<18} {'did not converge':>36}")
                continue
            wall = time.perf_counter() - t0
            F = np.column_stack([memory.series("wheel_rail", f"wheel[{i}].Fz") for i in range(1, 5)])
            err = (F - reference.forces) / F0
            rms, mx = float(np.sqrt(np.mean(err**2))), float(np.max(np.abs(err)))
            its = [r.iterations for r in memory.reports]
            stable = mx < UNSTABLE and np.all(np.isfinite(F))
            print(f"{h:>8.0e} {algorithm + '/' + acceleration:<18} {rms:>9.2e} {mx:>9.2e} {np.mean(its):>8.2f} "
                  f"{max(its):>7d} {wall / stop:>9.2f} {'yes' if stable else 'NO':>7}")


def logging_table(stop, repeats):
    print(f"\nLogging cost and master overhead (default scenario, implicit/iqn-ils, stop {stop} s, median of {repeats})")
    rows = {}
    for label in ("no log", "MCAP log"):
        walls, inside = [], []
        for _ in range(repeats):
            s = load_scenario(stop_time=stop, overrides=["log.enabled=false"])
            observers = []
            with tempfile.TemporaryDirectory() as tmp:
                if label == "MCAP log":
                    observers.append(McapObserver(Path(tmp) / "bench.mcap"))
                t0 = time.perf_counter()
                summary = run_scenario(s, observers)
                walls.append(time.perf_counter() - t0)
                inside.append(summary.seconds_inside_fmus)
        rows[label] = (statistics.median(walls), statistics.median(inside))
    steps = int(round(stop / 1e-4))
    print(f"{'variant':<10} {'wall s':>8} {'in FMUs s':>10} {'master s':>9} {'us/step (master)':>17}")
    for label, (wall, inside) in rows.items():
        print(f"{label:<10} {wall:>8.3f} {inside:>10.3f} {wall - inside:>9.3f} {(wall - inside) / steps * 1e6:>17.1f}")
    print(f"MCAP logging adds {rows['MCAP log'][0] - rows['no log'][0]:.3f} s "
          f"({(rows['MCAP log'][0] - rows['no log'][0]) / steps * 1e6:.1f} us per step)")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--stop-time", type=float, default=0.15)
    parser.add_argument("--steps", default="1e-5,2e-5,5e-5,1e-4,2e-4")
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    accuracy_table([float(h) for h in args.steps.split(",")], args.stop_time)
    logging_table(0.3, args.repeats)
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""Contact-force ripple of the unbalance scenario (orchestrator/scenarios/unbalance.toml) at the wheel rotation frequency.

Runs the scenario through the master and fits, over whole revolutions after the start-up transient, the
rotation frequency together with the sleeper-passing harmonics (which would otherwise leak into it). Prints
per wheel the unbalance, its force U (V/R)^2, the measured ripple amplitude and phase, and the sleeper-passing
amplitude for comparison.

    python benchmarks/unbalance_ripple.py [--stop-time 0.6] [--revolutions 4]
"""
from __future__ import annotations

import argparse

import numpy as np

from orchestrator.execution import run_scenario
from orchestrator.observers import MemoryObserver
from orchestrator.scenario import DEFAULT_SCENARIO, load_scenario
from railway.harmonics import fit_harmonics


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--stop-time", type=float, default=0.6)
    ap.add_argument("--revolutions", type=int, default=4)
    args = ap.parse_args()
    scenario = load_scenario(DEFAULT_SCENARIO.parent / "unbalance.toml", stop_time=args.stop_time,
                             overrides=["log.enabled=false"])
    memory = MemoryObserver()
    run_scenario(scenario, [memory])
    p = scenario.fmus["vehicle"].parameters
    V, R, h = p["speed_m_per_s"], 0.46, scenario.step_ns * 1e-9
    Omega = V / R
    F = np.column_stack([memory.series("wheel_rail", f"wheel[{i}].Fz") for i in range(1, 5)])
    t = scenario.start_ns * 1e-9 + np.arange(len(F)) * h
    window = t >= t[-1] - args.revolutions * 2 * np.pi / Omega
    fit = fit_harmonics(t[window], F[window], [Omega] + [2 * np.pi * k * V / 0.6 for k in (1, 2, 3)])
    print(f"unbalance scenario: V = {V * 3.6:.0f} km/h, rotation {Omega / (2 * np.pi):.2f} Hz, sleeper passing "
          f"{V / 0.6:.1f} Hz; fit over the last {args.revolutions} revolutions to t = {t[-1]:.3f} s")
    print(f"{'wheel':>5} {'U kg m':>7} {'phase deg':>9} {'U W^2 N':>8} {'ripple N':>9} {'ratio':>6} {'ripple phase':>12} {'sleeper N':>9}")
    for i in range(4):
        U, ph = p[f"wheel[{i + 1}].unbalance_kg_m"], p[f"wheel[{i + 1}].unbalance_phase_rad"]
        print(f"{i + 1:>5} {U:>7.3f} {np.degrees(ph):>9.1f} {U * Omega ** 2:>8.1f} {fit.amplitude[0, i]:>9.1f} "
              f"{fit.amplitude[0, i] / (U * Omega ** 2):>6.3f} {np.degrees(fit.phase[0, i]):>12.1f} {fit.amplitude[1, i]:>9.0f}")


if __name__ == "__main__":
    main()

"""Cost of each track model against the distance the vehicle has to travel (20, 100, 500 m at 120 km/h).

A fixed rail (discrete_beam, winkler) must be modelled over the whole distance plus margins
(discrete_beam: from -9 m to 7 m beyond the distance, as its default 36 m rail is for 20 m; winkler:
the same extent), so its model grows with the distance; lumped_periodic has no rail length and
discrete_beam_window models a window that moves with the vehicle. Every track FMU of the role
"track" is measured (a new one is picked up by itself).

For each track and distance: the default scenario at 120 km/h with the leading wheelset placed so
that it ends the run at that distance (log disabled, implicit/IQN-ILS, 1e-4 s), run in a fresh
interpreter (FMUs built beforehand, never timed) with an observer that reads the clocks at every
step: the stepping cost per simulated s from the median CPU time per step (robust to the other work
on a shared machine; the mean, which includes every window shift, beside it) and from the median wall
time per step; the fixed cost (CPU time up to the first step: instantiation with the model build,
initialisation). A run of the full distance costs about the mean stepping cost times distance /
speed plus the fixed cost. A fixed rail whose dense FE model would exceed ``--max-dofs`` degrees of
freedom per rail is reported as not run, with its size.

    python benchmarks/track_distance.py [--stop-time T] [--repeat R] [--max-dofs N]

Medians of ``--repeat`` runs (default 1); about 3 minutes of CPU time, most of it building the 100 m discrete_beam.
"""
from __future__ import annotations

import argparse
import json
import math
import statistics
import subprocess
import sys
from pathlib import Path

sys.path[0] = str(Path(__file__).resolve().parents[1])  # the repository, not benchmarks/

SPEED = 120 / 3.6  # m/s
STEP = 1e-4  # s, the default scenario's macro step
DISTANCES = (20.0, 100.0, 500.0)
REAR_START = -9.0  # m: the fixed rails start where the default 36 m rails do
FRONT_MARGIN = 7.0  # m of rail beyond the leading wheel at the end of the run (the default rails' margin)

_RUNS = r"""
import json, statistics, sys, time
from orchestrator.execution import run_scenario
from orchestrator.observers import Observer
from orchestrator.scenario import load_scenario

class StepClock(Observer):
    def __init__(self):
        self.cpu, self.wall = [], []
    def on_step(self, t_ns, values, report):
        self.cpu.append(time.process_time())
        self.wall.append(time.perf_counter())

stop_time, repeat, overrides = float(sys.argv[1]), int(sys.argv[2]), sys.argv[3:]
rows = []
for _ in range(repeat):
    scenario = load_scenario(stop_time=stop_time, overrides=["log.enabled=false", *overrides])
    clock = StepClock()
    c0 = time.process_time()
    summary = run_scenario(scenario, [clock])
    dc = [b - a for a, b in zip(clock.cpu, clock.cpu[1:])]
    dw = [b - a for a, b in zip(clock.wall, clock.wall[1:])]
    rows.append([clock.cpu[0] - c0, statistics.median(dc), sum(dc) / len(dc), statistics.median(dw),
                 summary.total_iterations / summary.steps])
print(json.dumps(rows))
"""


def extent(track: str, distance: float) -> tuple[dict, int]:
    """Parameters that make a fixed rail reach ``distance`` (with the margins), and its DOFs per rail (0: no rail length)."""
    length = distance + FRONT_MARGIN - REAR_START
    if track == "discrete_beam":
        bays = math.ceil(length / 0.6)
        return {"track_start_x_m": REAR_START, "n_bays": bays}, 2 * (8 * bays + 1) + bays + 1
    if track == "winkler":
        return {"track_start_x_m": REAR_START, "track_length_m": length}, 2 * (math.ceil(length / 0.15) + 1)
    return {}, 0


def cost(track: str, params: dict, x0: float, stop_time: float, repeat: int) -> dict[str, float]:
    """Per simulated s: CPU s of stepping (from the median and from the mean CPU time per step), wall s
    (median per step); fixed CPU s (up to the first step: instantiation with the model build,
    initialisation); coupling iterations per step. Medians over ``repeat`` runs."""
    overrides = [f'fmus.track.fmu="{track}"', f"fmus.vehicle.parameters.speed_m_per_s={SPEED!r}",
                 f"fmus.vehicle.parameters.leading_wheelset_x0_m={x0!r}"]
    overrides += [f"fmus.track.parameters.{k}={v!r}" for k, v in params.items()]
    proc = subprocess.run([sys.executable, "-c", _RUNS, str(stop_time), str(repeat), *overrides],
                          cwd=Path(__file__).resolve().parents[1], capture_output=True, text=True)
    if proc.returncode != 0:
        raise RuntimeError(f"{track} run failed:\n{proc.stderr[-2000:]}")
    rows = json.loads(proc.stdout.strip().splitlines()[-1])
    per_s = 1.0 / STEP
    med = [statistics.median(r[k] for r in rows) for k in range(5)]
    return {"fixed_cpu": med[0], "cpu": med[1] * per_s, "cpu_mean": med[2] * per_s, "wall": med[3] * per_s,
            "iterations": med[4]}


def main(argv=None) -> int:
    from fmus.build import FMU_SPECS, ensure_built

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--stop-time", type=float, default=0.03, help="simulated s per run (default 0.03: 300 steps)")
    ap.add_argument("--repeat", type=int, default=1)
    ap.add_argument("--max-dofs", type=int, default=4000, help="largest dense FE model per rail to build")
    args = ap.parse_args(argv)
    tracks = sorted(name for name, spec in FMU_SPECS.items() if spec.role == "track")
    ensure_built(tracks)
    print(f"120 km/h, step {STEP:g} s, implicit/IQN-ILS, runs of {args.stop_time:g} s ending at the distance, "
          f"median of {args.repeat}; per simulated s from the CPU (wall) time per step")
    print(f"{'track':<22} {'distance m':>10} {'DOFs/rail':>10} {'CPU s/sim s':>12} {'(mean)':>7} {'wall s/sim s':>13} "
          f"{'fixed CPU s':>12} {'iter/step':>10} {'full run CPU s':>15}")
    for track in tracks:
        for distance in DISTANCES:
            params, dofs = extent(track, distance)
            head = f"{track:<22} {distance:>10.0f} {dofs or '-':>10}"
            if dofs > args.max_dofs:
                print(f"{head}   not run: a dense FE model of {dofs} DOFs per rail", flush=True)
                continue
            x0 = distance - args.stop_time * SPEED
            c = cost(track, params, x0, args.stop_time, args.repeat)
            full = c["cpu_mean"] * distance / SPEED + c["fixed_cpu"]
            print(f"{head} {c['cpu']:>12.1f} {c['cpu_mean']:>7.1f} {c['wall']:>13.1f} {c['fixed_cpu']:>12.2f} "
                  f"{c['iterations']:>10.2f} {full:>15.0f}", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

"""How the co-simulation's cost grows: wall time per simulated second against the number of wheels (4: one
bogie, 8: one wagon, 16: two wagons), the track model, the macro step and the travelled distance, each row
with its error against the monolithic reference of the same models.

Every run is a fresh interpreter (``railcosim run``'s code path, log disabled; FMUs built beforehand, never
timed) with an observer reading the wall clock at every step: "stepping" is the median wall time per step
times the steps per simulated second (robust to other work on a shared machine), "total" the whole run's
wall time per simulated second including instantiation and initialisation. Medians of ``--repeat`` runs,
the cases interleaved round by round so that a change of machine load touches them all alike.

The error column is ``railcosim verify`` (co-simulation against the monolithic reference, DOP853 at rtol
1e-9, on the same scenario cut to ``--error-time``; a distance row over its whole distance): the largest normal-force error relative to the static
wheel load. A reference that takes longer than ``--error-timeout`` is reported as not run.

    python benchmarks/growth.py [--repeat R] [--stop-time T] [--error-time TE] [--error-timeout S] [--only SECTION]
                                [--error run|skip|only]

``--error skip`` prints the timings alone and ``--error only`` the error column alone (no timed runs), so that
the monolithic references can run at another time than the clocks.

About 10 minutes for the timings (--error skip) and an hour for the errors on a 2-core machine: the
monolithic references, the 3 s one alone about half an hour.
"""
from __future__ import annotations

import argparse
import json
import re
import statistics
import subprocess
import sys
from dataclasses import dataclass, field
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path[0] = str(ROOT)  # the repository, not benchmarks/

SCENARIOS = ROOT / "orchestrator" / "scenarios"
SECTIONS = ("wheels", "track", "step", "distance")

_RUN = r"""
import json, statistics, sys, time
from orchestrator.execution import run_scenario
from orchestrator.observers import Observer
from orchestrator.scenario import load_scenario

class StepClock(Observer):
    def __init__(self):
        self.wall = []
    def on_step(self, t_ns, values, report):
        self.wall.append(time.perf_counter())

scenario_file, stop_time, overrides = sys.argv[1], float(sys.argv[2]), sys.argv[3:]
scenario = load_scenario(scenario_file, stop_time=stop_time, overrides=["log.enabled=false", *overrides])
clock = StepClock()
w0 = time.perf_counter()
summary = run_scenario(scenario, [clock])
total = time.perf_counter() - w0
dw = [b - a for a, b in zip(clock.wall, clock.wall[1:])]
print(json.dumps({"step_wall": statistics.median(dw), "total": total, "steps": summary.steps,
                  "iterations": summary.total_iterations / summary.steps, "h": scenario.step_ns * 1e-9}))
"""


@dataclass
class Case:
    """One row: a scenario file with overrides, its simulated time and whether its error is computed."""

    section: str
    label: str
    scenario: Path
    overrides: list[str] = field(default_factory=list)
    stop_time: float | None = None  # None: --stop-time
    error_time: float | None = None  # simulated s of its verify; None: --error-time


def structure(wheels: int) -> list[str]:
    return [f"fmus.{name}.structure.wheels={wheels}" for name in ("vehicle", "track", "wheel_rail")]


def cases(only: str | None) -> list[Case]:
    from fmus.build import FMU_SPECS

    default, wagon = SCENARIOS / "default.toml", SCENARIOS / "wagon.toml"
    rows = [Case("wheels", "4 (one bogie)", default), Case("wheels", "8 (one wagon)", wagon),
            Case("wheels", "16 (two wagons)", wagon, structure(16))]
    rows += [Case("track", name, default, [f'fmus.track.fmu="{name}"'])
             for name in sorted(n for n, s in FMU_SPECS.items() if s.role == "track")]
    rows += [Case("step", f"h = {h:g} s", default, [f"simulation.step={h!r}"]) for h in (5e-5, 1e-4, 2e-4, 4e-4)]
    rows += [Case("distance", f"{t:g} s = {t * 60 / 3.6:.0f} m", default, stop_time=t, error_time=t)
             for t in (0.3, 1.0, 3.0)]
    return [c for c in rows if only in (None, c.section)]


def timed(case: Case, stop_time: float) -> dict:
    proc = subprocess.run([sys.executable, "-c", _RUN, str(case.scenario), str(stop_time), *case.overrides],
                          cwd=ROOT, capture_output=True, text=True)
    if proc.returncode != 0:
        raise RuntimeError(f"{case.section} {case.label}: run failed:\n{proc.stderr[-2000:]}")
    return json.loads(proc.stdout.strip().splitlines()[-1])


def error(case: Case, error_time: float, timeout: float) -> str:
    """max normal-force error / static load of ``railcosim verify`` on the case cut to its error time (the
    distance rows: their whole distance), else to ``error_time``."""
    args = [sys.executable, "-m", "orchestrator.cli", "verify", str(case.scenario), "--stop-time",
            str(case.error_time or error_time), "--tol", "1"]
    for o in case.overrides:
        args += ["--set", o]
    try:
        proc = subprocess.run(args, cwd=ROOT, capture_output=True, text=True, timeout=timeout)
    except subprocess.TimeoutExpired:
        return f"not run (> {timeout:.0f} s)"
    m = re.search(r"max_force_error=(\S+)", proc.stdout)
    if proc.returncode != 0 or not m:
        return f"failed: {(proc.stderr.strip().splitlines() or ['?'])[-1][:60]}"
    return f"{float(m.group(1)):.2e}"


def main(argv=None) -> int:
    from fmus.build import ensure_built, structured
    from orchestrator.scenario import load_scenario

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--stop-time", type=float, default=0.3, help="simulated s per timed run (default 0.3)")
    ap.add_argument("--error-time", type=float, default=0.1, help="simulated s of each verify (default 0.1)")
    ap.add_argument("--error-timeout", type=float, default=900.0, help="wall s allowed per verify (default 900)")
    ap.add_argument("--only", choices=SECTIONS)
    ap.add_argument("--error", choices=("run", "skip", "only"), default="run",
                    help="the error column: with the timings (default), without it, or it alone")
    args = ap.parse_args(argv)
    rows = cases(args.only)
    if args.error == "only":
        print(f"railcosim verify over {args.error_time:g} s (distance rows: their own time): max |Fz - Fz_ref| / "
              "static load")
        print("| section | case | max force error |\n|---|---|---|")
        for c in rows:
            print(f"| {c.section} | {c.label} | {error(c, args.error_time, args.error_timeout)} |", flush=True)
        return 0
    specs = {}
    for c in rows:  # every FMU the cases use, built here, before any clock runs
        scenario = load_scenario(c.scenario, overrides=c.overrides)
        specs |= {(s := structured(e.builtin, e.structure)).stem: s for e in scenario.fmus.values() if e.builtin}
    ensure_built(list(specs.values()))

    runs: dict[int, list[dict]] = {k: [] for k in range(len(rows))}
    for _ in range(args.repeat):
        for k, c in enumerate(rows):
            runs[k].append(timed(c, c.stop_time or args.stop_time))
    print(f"implicit/IQN-ILS, log off; wall s per simulated s, medians of {args.repeat} interleaved runs of "
          f"{args.stop_time:g} s (distance rows: their own time); error: railcosim verify over {args.error_time:g} s "
          "(distance rows: their own time), "
          "max |Fz - Fz_ref| / static load")
    print(f"| section | case | stepping s/sim s | total s/sim s | iterations/step | ratio to first | max force error |")
    print("|---|---|---|---|---|---|---|")
    first: dict[str, float] = {}
    for k, c in enumerate(rows):
        r = runs[k]
        stepping = statistics.median(x["step_wall"] for x in r) / r[0]["h"]
        total = statistics.median(x["total"] for x in r) / (c.stop_time or args.stop_time)
        iters = statistics.median(x["iterations"] for x in r)
        base = first.setdefault(c.section, stepping)
        err = error(c, args.error_time, args.error_timeout) if args.error == "run" else "skipped"
        print(f"| {c.section} | {c.label} | {stepping:.2f} | {total:.2f} | {iters:.2f} | {stepping / base:.2f} | "
              f"{err} |", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

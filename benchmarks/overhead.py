"""Where the wall time of a run goes: model work, FMI layers, master, observers (issue 15).

For the default scenario (or SCENARIO) the stepping phase of a run (from the initial point to the last
step) is split into

* model work: time inside each model's outputs/advance, measured inside the FMU
  (fmus.fmu_runtime.MODEL_SECONDS of every FMU's own copy of that module; 0 for revisions before it);
* FMI layers: time inside FMI calls as the master measures them (FmuSlave.seconds_inside) minus the
  model work: fmpy's wrappers, ctypes, pythonfmu's C++ and Python layers, the adapter's bookkeeping;
* observers: time inside observer events (progress, MCAP, scene), measured around each call;
* master: the rest (coupling, acceleration, state save/restore bookkeeping, interpolation on the
  master's side, the stepping loop).

Set-up is reported apart: what `railcosim run` does before its first step, from the first import of
railcosim in a fresh interpreter (numpy, scipy, fmpy), through validation (the FMU archives checked, the
built-in parameters checked against their models), loading, unpacking and instantiating the FMUs, to the
initial point. Runs use Python's bytecode cache, as a user's Python does (PYTHONDONTWRITEBYTECODE is removed
from their environment), and the models cache (contact_model/array_cache.py) as the warm-up run left it;
--cold gives every run an empty one. On a loaded machine wall times
are noisy; the CPU time of the stepping thread (which runs the master, the FMI layers and the Python
FMUs alike) is the steadier measure and is printed too. Each configuration runs in a
fresh interpreter, configurations alternate (A B A B ...), and medians of --runs runs are printed.
--compare REV [REV ...] also measures git revisions (each in its own worktree and FMU build) side by side,
and a last table puts the medians of every configuration next to each other.

    python benchmarks/overhead.py [SCENARIO] [--runs 5] [--stop-time 0.3] [--compare REV ...] [--log] [--set K=V]
                                  [--cold]

The default scenario's track changed after f41d12b (lumped_periodic then, lumped_modal now): compare the two
on the same models with --set 'fmus.track.fmu="lumped_periodic"'.
"""
from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]

MEASURE = r"""
import time
t_wall, t_cpu = time.perf_counter(), time.thread_time()  # set-up as in `railcosim run`: imports, validation, run
import json, sys
from orchestrator.execution import run_scenario
from orchestrator.observers import Observer

scenario_path, stop, with_log, out = sys.argv[1] or None, float(sys.argv[2]), sys.argv[3] == "1", sys.argv[4]
overrides = ([] if with_log else ["log.enabled=false"]) + json.loads(sys.argv[5])
try:
    from orchestrator.validation import validate_scenario
except ImportError:  # a revision before orchestrator/validation.py (e.g. f41d12b): its run loaded the scenario so
    from orchestrator.scenario import load_scenario
    scenario = load_scenario(scenario_path, overrides=overrides, stop_time=stop, out=out if with_log else None)
    run_options = {}
else:
    validated = validate_scenario(scenario_path, overrides=overrides, stop_time=stop, out=out if with_log else None)
    scenario, run_options = validated.scenario, {"checked": validated.paths}


class Timed(Observer):
    # wraps an observer and adds up the time spent in its events
    def __init__(self, inner):
        self.inner, self.seconds, self.cpu = inner, 0.0, 0.0
    def _t(self, name, *a):
        t0, c0 = time.perf_counter(), time.thread_time()
        getattr(self.inner, name)(*a)
        self.seconds += time.perf_counter() - t0
        self.cpu += time.thread_time() - c0
    def on_start(self, info): self._t("on_start", info)
    def on_step(self, t, v, r): self._t("on_step", t, v, r)
    def on_iteration(self, *a): self._t("on_iteration", *a)
    def on_log(self, *a): self._t("on_log", *a)
    def on_end(self, s): self._t("on_end", s)
    def close(self): self._t("close")


import orchestrator.slave as slave_module
slaves = []  # every FmuSlave of the run; their time inside FMI calls is read at both ends of the stepping phase
original_init = slave_module.FmuSlave.__init__
def init(self, *a, **k):
    original_init(self, *a, **k)
    slaves.append(self)
slave_module.FmuSlave.__init__ = init


def model_seconds():
    return sum(sum(m.MODEL_SECONDS.values()) for n, m in list(sys.modules.items())
               if n.endswith("fmus.fmu_runtime") and hasattr(m, "MODEL_SECONDS"))


class Phases(Observer):
    # the stepping phase: from the initial point to the end; FMI and model time counted within it only
    def on_step(self, t, v, r):
        if r is None:
            self.start, self.cpu0, self.process0 = time.perf_counter(), time.thread_time(), time.process_time()
            self.inside0, self.model0 = sum(getattr(s, "seconds_inside", 0.0) for s in slaves), model_seconds()
    def on_end(self, s):
        self.end, self.cpu, self.process = time.perf_counter(), time.thread_time(), time.process_time()
        self.inside, self.model = sum(getattr(s, "seconds_inside", 0.0) for s in slaves) - self.inside0, model_seconds() - self.model0


observers = []  # the log's observers (and their imports) count, as in a run
if with_log:
    from pathlib import Path
    from orchestrator.mcap_log import McapObserver
    from railway.scene import scene_observers
    mcap = McapObserver(Path(out), scenario.log.flush_every_steps, scenario.log.iterations)
    observers = [Timed(mcap)] + [Timed(o) for o in scene_observers(mcap, scenario)]
phases = Phases()
summary = run_scenario(scenario, [phases, *observers], **run_options)
wall, cpu = time.perf_counter() - t_wall, time.thread_time() - t_cpu
print(json.dumps({"wall": wall, "stepping": phases.end - phases.start, "cpu": cpu,
                  "stepping_cpu": phases.cpu - phases.cpu0, "stepping_process_cpu": phases.process - phases.process0, "inside": phases.inside,
                  "model": phases.model, "observers": sum(o.seconds for o in observers),
                  "observers_cpu": sum(o.cpu for o in observers), "steps": summary.steps,
                  "iterations": summary.total_iterations}))
"""


def measure(tree: Path, scenario: str, stop: float, with_log: bool, overrides: list[str] = (), cold: bool = False) -> dict:
    # as a user's Python runs: bytecode cached (PYTHONDONTWRITEBYTECODE, set in some shells, would compile every
    # module of every run); cold: an empty models cache (contact_model/array_cache.py), as a first run
    env = {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}
    env |= {"PYTHONPATH": str(tree), "OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1"}
    with tempfile.TemporaryDirectory() as tmp:
        if cold:
            env |= {"RAILCOSIM_CACHE_DIR": str(Path(tmp) / "cache")}
        proc = subprocess.run([sys.executable, "-c", MEASURE, scenario, str(stop), "1" if with_log else "0",
                               str(Path(tmp) / "run.mcap"), json.dumps(list(overrides))],
                              capture_output=True, text=True, env=env, cwd=tmp)
    if proc.returncode != 0:
        raise SystemExit(f"measurement in {tree} failed:\n{proc.stderr[-3000:]}")
    return json.loads(proc.stdout.strip().splitlines()[-1])


def split(m: dict) -> dict:
    """Seconds of the stepping phase by part (set-up apart)."""
    fmi = m["inside"] - m["model"]
    master = m["stepping"] - m["inside"] - m["observers"]
    return {"model": m["model"], "fmi": fmi, "master": master, "observers": m["observers"],
            "stepping": m["stepping"], "setup": m["wall"] - m["stepping"], "wall": m["wall"],
            "stepping CPU": m["stepping_cpu"], "stepping process CPU": m["stepping_process_cpu"], "run CPU": m["cpu"]}


def medians(rows: list[dict]) -> dict:
    parts = [split(r) for r in rows]
    return {k: statistics.median(p[k] for p in parts) for k in parts[0]}


def table(label: str, rows: list[dict]) -> None:
    med = medians(rows)
    s = med["stepping"]
    print(f"\n{label}: medians of {len(rows)} runs, {rows[0]['steps']} steps, "
          f"{statistics.median(r['iterations'] for r in rows) / rows[0]['steps']:.2f} iterations/step")
    print(f"{'part':<12} {'seconds':>9} {'share of stepping':>18}")
    for key in ("model", "fmi", "master", "observers"):
        print(f"{key:<12} {med[key]:>9.3f} {100 * med[key] / s:>17.1f}%")
    print(f"{'stepping':<12} {s:>9.3f}\n{'set-up':<12} {med['setup']:>9.3f}\n{'wall':<12} {med['wall']:>9.3f}")
    print(f"CPU of the stepping thread: stepping {med['stepping CPU']:.3f} s, whole run {med['run CPU']:.3f} s; "
          f"process CPU while stepping {med['stepping process CPU']:.3f} s")
    print(f"master + FMI layers: {100 * (med['master'] + med['fmi']) / s:.1f}% of stepping, "
          f"{100 * (med['master'] + med['fmi']) / med['wall']:.1f}% of wall")


def side_by_side(results: dict) -> None:
    """Medians of every configuration in one table (seconds; shares of wall for master + FMI)."""
    labels = [f"{label}{' +log' if log else ''}" for label, _, log in results]
    meds = [medians(rows) for rows in results.values()]
    width = max(14, *(len(x) for x in labels))
    print("\nside by side (medians, s):\n" + f"{'part':<22}" + "".join(f"{x:>{width + 2}}" for x in labels))
    for key in ("model", "fmi", "master", "observers", "stepping", "setup", "wall", "stepping CPU", "run CPU"):
        print(f"{key:<22}" + "".join(f"{m[key]:>{width + 2}.3f}" for m in meds))
    print(f"{'master + FMI % of wall':<22}" + "".join(
        f"{100 * (m['master'] + m['fmi']) / m['wall']:>{width + 1}.1f}%" for m in meds))


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("scenario", nargs="?", default="")
    p.add_argument("--runs", type=int, default=5)
    p.add_argument("--stop-time", type=float, default=0.3)
    p.add_argument("--compare", metavar="REV", nargs="+", default=[],
                   help="also measure these git revisions, alternating with the tree")
    p.add_argument("--log", action="store_true", help="also measure with the MCAP log and scene on")
    p.add_argument("--set", metavar="KEY=VALUE", action="append", default=[],
                   help="scenario override for every tree, e.g. fmus.track.fmu='\"lumped_periodic\"' to run "
                        "revisions whose default scenarios differ on the same models (repeatable)")
    p.add_argument("--cold", action="store_true",
                   help="every run with an empty models cache (the first run after an install or a parameter change)")
    args = p.parse_args()
    trees = {"this tree": REPO}
    worktrees = {}
    for rev in args.compare:
        worktrees[rev] = Path(tempfile.mkdtemp(prefix="railcosim_bench_")) / "tree"
        subprocess.run(["git", "-C", str(REPO), "worktree", "add", "--detach", str(worktrees[rev]), rev],
                       check=True, capture_output=True)
    trees = {**{f"revision {rev}": tree for rev, tree in worktrees.items()}, **trees}
    try:
        configs = [(label, tree, log) for label, tree in trees.items() for log in ((False, True) if args.log else (False,))]
        for label, tree, log in configs:  # warm-up: builds the FMUs of each tree
            measure(tree, args.scenario, 0.002, log, args.set)
        results = {c: [] for c in configs}
        for _ in range(args.runs):
            for c in configs:
                results[c].append(measure(c[1], args.scenario, args.stop_time, c[2], args.set, args.cold))
        for (label, _, log), rows in results.items():
            table(f"{label}, {'with' if log else 'without'} MCAP log", rows)
        side_by_side(results)
        if args.log:
            for label in trees:
                off, on = results[(label, trees[label], False)], results[(label, trees[label], True)]
                for key, what in (("wall", "wall time"), ("cpu", "CPU time of the run's thread"),
                                  ("stepping_cpu", "CPU time of the stepping")):
                    a, b = statistics.median(r[key] for r in off), statistics.median(r[key] for r in on)
                    print(f"{label}: logging adds {100 * (b - a) / a:.1f}% to the {what} ({a:.2f} s -> {b:.2f} s)")
                for key, step_key, what in (("observers", "stepping", "wall"), ("observers_cpu", "stepping_cpu", "CPU")):
                    observers = statistics.median(r[key] for r in on)
                    stepping = statistics.median(r[step_key] for r in off)
                    print(f"{label}: {what} time in observer events {observers:.3f} s = "
                          f"{100 * observers / stepping:.1f}% of the stepping {what} time without a log")
    finally:
        for worktree in worktrees.values():
            subprocess.run(["git", "-C", str(REPO), "worktree", "remove", "--force", str(worktree)], capture_output=True)


if __name__ == "__main__":
    main()

"""Logging benchmark on the default scenario: what the MCAP log (signals, coupling, log, 3D scene) costs.

For this tree and, with ``--baseline REV``, a git revision checked out into a temporary worktree (e.g.
``main`` before the compact format), each round runs the default scenario once without a log and
once with the log as ``railcosim run`` writes it, every variant in a fresh process, interleaved so
that all variants share the machine's load. Per run: wall time (run_scenario's, set-up included), the
stepping phase (initial point to end), time inside FMU calls, time spent in observer events (each
observer wrapped in a timer, the same measure as the "observers" share of benchmarks/overhead.py),
file size; the stepping and observer times also in CPU time of the stepping thread. "obs/stepping w/o log" is the observers' time over the stepping time of the run without a
log: what logging adds, measured directly rather than as a difference of two noisy walls. Then the logs are read once by the
TypeScript reader (tests/js/read_log.mjs, a proxy for a viewer's load: decode every message) with
its wall time and peak memory. Medians of ``--runs`` rounds.

    python benchmarks/log_cost.py [--runs 5] [--stop-time 0.3] [--baseline main]
"""
from __future__ import annotations

import argparse
import json
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

CHILD = r"""
import json, sys, time
from pathlib import Path
from orchestrator.execution import run_scenario
from orchestrator.mcap_log import McapObserver
from orchestrator.scenario import load_scenario
from railway.scene import scene_observers

stop, log_path, timed, extra = float(sys.argv[1]), sys.argv[2], sys.argv[3] == "timed", sys.argv[4:]
EVENTS = ("on_start", "on_step", "on_iteration", "on_log", "on_end", "close")

class Timed:
    spent = cpu = 0.0
    def __init__(self, inner):
        self.inner = inner
    def __getattr__(self, name):
        fn = getattr(self.inner, name)
        if name not in EVENTS:
            return fn
        def timed(*args):
            t, c = time.perf_counter(), time.thread_time()
            try:
                return fn(*args)
            finally:
                Timed.spent += time.perf_counter() - t
                Timed.cpu += time.thread_time() - c
        return timed

class Phases:  # the stepping phase: from the initial point to the end (set-up apart), wall and CPU
    first = end = None
    def on_start(self, info): pass
    def on_step(self, t_ns, values, report):
        if Phases.first is None:
            Phases.first = (time.perf_counter(), time.thread_time())
    def on_iteration(self, *a): pass
    def on_log(self, *a): pass
    def on_end(self, summary):
        Phases.end = (time.perf_counter(), time.thread_time())
    def close(self): pass

scenario = load_scenario(stop_time=stop, overrides=["log.enabled=" + ("true" if log_path else "false"), *extra])
observers = []
if log_path:
    mcap = McapObserver(Path(log_path), scenario.log.flush_every_steps, scenario.log.iterations)
    observers = [mcap, *scene_observers(mcap, scenario)]
s = run_scenario(scenario, [Phases(), *[Timed(o) if timed else o for o in observers]])
size = Path(log_path).stat().st_size if log_path else 0
print(json.dumps({"wall": s.wall_seconds, "stepping": Phases.end[0] - Phases.first[0], "inside": s.seconds_inside_fmus,
                  "observers": Timed.spent, "stepping_cpu": Phases.end[1] - Phases.first[1], "observers_cpu": Timed.cpu,
                  "bytes": size}))
"""


def _child(tree: Path, stop: float, log: Path | None, timed: bool = False, *overrides: str) -> dict:
    env = dict(os.environ, PYTHONPATH=str(tree), OPENBLAS_NUM_THREADS="1", OMP_NUM_THREADS="1")
    proc = subprocess.run([sys.executable, "-c", CHILD, str(stop), str(log) if log else "", "timed" if timed else "",
                           *overrides], cwd=tree, env=env, capture_output=True, text=True, check=False)
    if proc.returncode != 0:
        raise RuntimeError(f"run in {tree} failed:\n{proc.stderr[-3000:]}")
    return json.loads(proc.stdout.strip().splitlines()[-1])


def _viewer_load(log: Path) -> tuple[float, float] | None:
    """(seconds, peak MB) for tests/js/read_log.mjs to decode every message of a log; None without node."""
    script = ROOT / "tests" / "js" / "read_log.mjs"
    if not (shutil.which("node") and (ROOT / "tests" / "js" / "node_modules").is_dir() and Path("/usr/bin/time").exists()):
        return None
    t = time.perf_counter()
    proc = subprocess.run(["/usr/bin/time", "-f", "%M", "node", str(script), str(log)], capture_output=True, text=True,
                          check=False)
    seconds = time.perf_counter() - t
    if proc.returncode != 0:
        return None
    return seconds, int(proc.stderr.strip().splitlines()[-1]) / 1024


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--runs", type=int, default=5)
    ap.add_argument("--stop-time", type=float, default=0.3)
    ap.add_argument("--baseline", help="a git revision to measure side by side (checked out in a temporary worktree)")
    args = ap.parse_args(argv)
    work = Path(tempfile.mkdtemp(prefix="railcosim_logbench_"))
    trees = {"this tree": ROOT}
    try:
        if args.baseline:
            base = work / "baseline"
            subprocess.run(["git", "-C", str(ROOT), "worktree", "add", "--detach", str(base), args.baseline], check=True,
                           capture_output=True)
            trees[f"baseline {args.baseline}"] = base
            for tree in trees.values():  # build the FMUs once, outside the timed runs
                _child(tree, 0.001, None)
        variants = ("off", "on", "timed")  # no log; the log; the log with every observer event timed
        results = {(name, v): [] for name in trees for v in variants}
        for r in range(args.runs):
            for name, tree in trees.items():
                for v in variants:
                    path = work / f"{name.replace(' ', '_')}_{r}_{v}.mcap" if v != "off" else None
                    results[(name, v)].append(_child(tree, args.stop_time, path, v == "timed"))
                    if path is not None and not (r == args.runs - 1 and v == "on"):
                        path.unlink()
        med = {k: {q: statistics.median(x[q] for x in v) for q in v[0]} for k, v in results.items()}
        print(f"default scenario, {args.stop_time} s simulated, medians of {args.runs} runs "
              f"(each variant in a fresh process, interleaved)")
        print(f"{'tree':<22} {'log':<4} {'wall s':>7} {'stepping s':>10} {'+%':>6} {'stepping CPU s':>14} {'+%':>6} "
              f"{'in FMUs s':>9} {'MB/sim s':>9}")
        for name in trees:
            off = med[(name, "off")]
            for v in ("off", "on"):
                m = med[(name, v)]
                plus = (f"{100 * (m['stepping'] / off['stepping'] - 1):6.1f}", f"{100 * (m['stepping_cpu'] / off['stepping_cpu'] - 1):6.1f}") if v == "on" else ("", "")
                print(f"{name:<22} {v:<4} {m['wall']:7.2f} {m['stepping']:10.2f} {plus[0]:>6} {m['stepping_cpu']:14.2f} "
                      f"{plus[1]:>6} {m['inside']:9.2f} {m['bytes'] / args.stop_time / 1e6 if v == 'on' else 0:9.2f}")
        print("\ntime inside observer events (each event timed; the timers themselves add a few us per event)")
        print(f"{'tree':<22} {'observers s':>11} {'% of stepping w/o log':>21} {'observers CPU s':>15} "
              f"{'% of stepping CPU':>17}")
        for name in trees:
            off, m = med[(name, "off")], med[(name, "timed")]
            print(f"{name:<22} {m['observers']:11.3f} {100 * m['observers'] / off['stepping']:21.1f} "
                  f"{m['observers_cpu']:15.3f} {100 * m['observers_cpu'] / off['stepping_cpu']:17.1f}")
        print("\nsize with decimation (this tree, one run each; log.every = N logs every N-th step)")
        print(f"{'log.every':>9} {'file MB':>8} {'MB/sim s':>9} {'wall s':>7} {'observers s':>11}")
        for every in (1, 10):
            path = work / f"every_{every}.mcap"
            m = _child(ROOT, args.stop_time, path, True, f"log.every={every}")
            print(f"{every:9d} {m['bytes'] / 1e6:8.2f} {m['bytes'] / args.stop_time / 1e6:9.2f} {m['wall']:7.2f} "
                  f"{m['observers']:11.3f}")
        print("\nreading a log with the TypeScript reader (decode every message; a viewer's load, roughly)")
        print(f"{'tree':<22} {'file MB':>8} {'read s':>7} {'peak MB':>8}")
        for name in trees:
            log = work / f"{name.replace(' ', '_')}_{args.runs - 1}_on.mcap"
            load = _viewer_load(log)
            size = log.stat().st_size / 1e6
            print(f"{name:<22} {size:8.2f} " + (f"{load[0]:7.2f} {load[1]:8.0f}" if load else "   (no node)"))
    finally:
        if args.baseline:
            subprocess.run(["git", "-C", str(ROOT), "worktree", "remove", "--force", str(work / "baseline")],
                           capture_output=True, check=False)
        shutil.rmtree(work, ignore_errors=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

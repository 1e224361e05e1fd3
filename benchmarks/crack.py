"""Benchmark of `railcosim crack --variant both`: before and after the CHOLMOD compliance and the cache.

Usage: python benchmarks/crack.py [--repeats N] [--config FILE] [--before REV]

Runs the whole Part I computation (models, the tied reference and both variants, every output file) in a
fresh interpreter per run, N times (median quoted) for each setup, interleaved so that the machine's load
falls on all of them alike:

  before  the code at REV (default: the commit before contact_model/crack/cache.py was added): SuperLU
  superlu this tree with the SuperLU fallback and no cache
  cold    this tree with CHOLMOD (when installed) and an empty cache folder, which the run fills
  warm    this tree again, reading the compliances from that cache
  floor   the `before` code with both rail compliances perturbed by relative noise of one machine epsilon
          (symmetric, seeded): how far round-off alone moves the results, the yardstick for "unchanged"

Prints one table (seconds per stage, iterations per position, the factorisation used, the wall time and
the CPU time of each run: on a machine loaded by other jobs the CPU time is the better estimate of a quiet
machine's wall time, since every stage runs on one thread), the largest difference of Δz, K_I, K_II from
the `before` run relative to each one's peak, and the load average.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
SETUPS = ("before", "floor", "superlu", "cold", "warm")


def run_one(spec: dict) -> dict:
    """One `railcosim crack --variant both` in this interpreter; stage seconds as a dict (old or new code)."""
    t_start = time.perf_counter()
    import inspect

    from contact_model.crack import outputs, rolling
    from contact_model.crack.config import load_config

    cfg = load_config(spec["config"])
    kwargs = {}
    if "factorisation" in inspect.signature(rolling.build_models).parameters:
        kwargs = {"factorisation": spec["factorisation"], "cache_dir": spec["cache_dir"]}
    t0 = time.perf_counter()
    models = rolling.build_models(cfg, **kwargs)
    t_build = time.perf_counter() - t0
    if spec.get("perturb"):
        rng = np.random.default_rng(20260101)
        for rc in (models.tied, models.cracked):
            noise = rng.standard_normal(rc.C.shape) * np.finfo(float).eps
            rc.C = rc.C * (1.0 + 0.5 * (noise + noise.T))
    result = rolling.run_variants(models, rolling.VARIANTS)
    t0 = time.perf_counter()
    out = Path(spec["out"])
    outputs.write_csvs(out, result)
    outputs.write_history(out / "history.npz", result, cfg)
    outputs.plot(out, result, cfg)
    t_out = time.perf_counter() - t0
    np.savez(out / "profiles.npz", **{f"{k}/{v}": getattr(result, k)[v] for k in ("dz", "KI", "KII")
                                      for v in rolling.VARIANTS})

    def rail_seconds(rc):
        return sum(rc.seconds.values())

    method = getattr(models.tied, "factorisation", "superlu")
    if "cache" in models.tied.seconds:
        method = f"cache ({method})"
    return {"mesh": models.mesh_seconds, "tied rail": rail_seconds(models.tied),
            "cracked rail": rail_seconds(models.cracked), "wheel": sum(
                v for k, v in models.wheel.seconds.items() if k != "dofs"),
            "models (all)": t_build, **{f"rolling {k}": v for k, v in result.seconds.items()},
            **{f"iterations {k}": float(np.mean(h.iterations)) for k, h in result.histories.items()},
            "outputs": t_out, "in-process total": time.perf_counter() - t_start, "factorisation": method}


def before_tree(rev: str | None, dest: Path) -> str:
    """Extract contact_model/ at ``rev`` (default: the parent of the commit adding cache.py) into dest."""
    if rev is None:
        added = subprocess.run(["git", "log", "--diff-filter=A", "--format=%H", "--", "contact_model/crack/cache.py"],
                               cwd=ROOT, capture_output=True, text=True, check=True).stdout.split()
        if not added:
            raise SystemExit("no commit adds contact_model/crack/cache.py; pass --before REV")
        rev = added[-1] + "^"
    archive = subprocess.run(["git", "archive", rev, "contact_model"], cwd=ROOT, capture_output=True, check=True)
    subprocess.run(["tar", "-x", "-C", str(dest)], input=archive.stdout, check=True)
    return subprocess.run(["git", "rev-parse", "--short", rev], cwd=ROOT, capture_output=True, text=True,
                          check=True).stdout.strip()


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=3, help="runs per setup (median quoted; default 3)")
    ap.add_argument("--config", default=None, help="TOML config (default: the paper case)")
    ap.add_argument("--before", default=None, metavar="REV", help="git revision of the 'before' code")
    ap.add_argument("--run-one", default=None, help=argparse.SUPPRESS)  # internal: one run, JSON spec
    args = ap.parse_args()
    if args.run_one:
        print(json.dumps(run_one(json.loads(args.run_one))))
        return

    sys.path.insert(0, str(ROOT))
    from contact_model.crack.fe import cholmod_available

    fast = "cholmod" if cholmod_available() else "superlu"
    with tempfile.TemporaryDirectory(prefix="crack-bench-") as tmp:
        tmp = Path(tmp)
        old = tmp / "before"
        old.mkdir()
        rev = before_tree(args.before, old)
        env = {**os.environ, "OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1"}
        env.pop("RAILCOSIM_NO_CACHE", None)
        times: dict[str, list[dict]] = {s: [] for s in SETUPS}
        walls: dict[str, list[float]] = {s: [] for s in SETUPS}
        cpus: dict[str, list[float]] = {s: [] for s in SETUPS}
        loads = [os.getloadavg()[0]]
        for r in range(args.repeats):
            cache = tmp / f"cache{r}"
            for setup in SETUPS:
                spec = {"config": args.config, "out": str(tmp / f"{setup}{r}"), "cache_dir": str(cache),
                        "factorisation": "superlu" if setup == "superlu" else fast, "perturb": setup == "floor"}
                if setup == "superlu":
                    spec["cache_dir"] = None
                path = str(old) if setup in ("before", "floor") else str(ROOT)
                t0, r0 = time.perf_counter(), resource.getrusage(resource.RUSAGE_CHILDREN)
                proc = subprocess.run([sys.executable, __file__, "--run-one", json.dumps(spec)], cwd=tmp, check=False,
                                      env={**env, "PYTHONPATH": path}, capture_output=True, text=True)
                walls[setup].append(time.perf_counter() - t0)
                r1 = resource.getrusage(resource.RUSAGE_CHILDREN)
                cpus[setup].append(r1.ru_utime + r1.ru_stime - r0.ru_utime - r0.ru_stime)
                if proc.returncode:
                    raise SystemExit(f"{setup} run failed:\n{proc.stderr[-3000:]}")
                times[setup].append(json.loads(proc.stdout.strip().splitlines()[-1]))
                loads.append(os.getloadavg()[0])
                print(f"  repeat {r + 1}/{args.repeats} {setup:<8} {walls[setup][-1]:6.1f} s wall, "
                      f"load {loads[-1]:.1f}", file=sys.stderr, flush=True)
        diffs = {s: compare(tmp, "before", s, args.repeats) for s in SETUPS[1:]}

    stages = [k for k in times["before"][0] if k != "factorisation"]
    head = {"before": f"before ({rev})", "floor": "before, C ± 1 eps", "superlu": "SuperLU, no cache", "cold": f"{fast}, cold cache",
            "warm": f"{fast}, warm cache"}
    print(f"Part I `railcosim crack --variant both` ({args.config or 'paper defaults'}), "
          f"median of {args.repeats} runs per setup, seconds")
    print(f"{'stage':<22}" + "".join(f"{head[s]:>22}" for s in SETUPS))
    for k in stages:
        fmt = "{:22.2f}" if k.startswith("iterations") else "{:22.1f}"
        print(f"{k:<22}" + "".join(fmt.format(statistics.median(t[k] for t in times[s])) for s in SETUPS))
    print(f"{'wall (subprocess)':<22}" + "".join(f"{statistics.median(walls[s]):22.1f}" for s in SETUPS))
    print(f"{'CPU (user + system)':<22}" + "".join(f"{statistics.median(cpus[s]):22.1f}" for s in SETUPS))
    print(f"{'factorisation':<22}" + "".join(f"{times[s][0]['factorisation']:>22}" for s in SETUPS))
    for s in SETUPS[1:]:
        print(f"max |difference| from before, relative to the peak, {head[s]}: "
              + ", ".join(f"{k} {v:.1e}" for k, v in diffs[s].items()))
    print(f"load average (1 min) during the runs: min {min(loads):.1f}, median {statistics.median(loads):.1f}, "
          f"max {max(loads):.1f} on {os.cpu_count()} cores")


def compare(tmp: Path, ref: str, setup: str, repeats: int) -> dict:
    """Largest difference of each profile from the reference's, over all repeats, relative to its peak."""
    worst: dict[str, float] = {}
    for r in range(repeats):
        a = np.load(tmp / f"{ref}{r}" / "profiles.npz")
        b = np.load(tmp / f"{setup}{r}" / "profiles.npz")
        for name in a.files:
            rel = float(np.max(np.abs(b[name] - a[name])) / np.max(np.abs(a[name])))
            worst[name] = max(worst.get(name, 0.0), rel)
    return worst


if __name__ == "__main__":
    main()

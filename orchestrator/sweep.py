"""Parameter sweeps: a grid of scenario variants run on Dask, one MCAP per case, one summary table.

Sweep file (TOML; paths relative to it)::

    scenario = "my_scenario.toml"        # optional; default: the shipped default scenario
    stop_time = 0.3                      # optional, s, for every case
    out = "sweep_out"                    # optional; default: sweep_<file stem> next to the file
    set = ['coupling.rel_tol=1e-7']      # optional overrides for every case (KEY=VALUE as in --set)
    scene = true                         # optional: also write the application's 3D scene into each MCAP

    [grid]                               # cartesian product of the axes, in the order written
    "fmus.vehicle.parameters.speed_m_per_s" = [11.11, 16.67, 22.22]   # any scenario key
    track = ["lumped_periodic", "winkler"]                              # special: the track model
    crack = ["closed", "gap"]                                           # a named choice, see below

    [choices.crack.closed]               # a named choice: several overrides under one label
    "fmus.wheel_rail.parameters.irregularity.right.kind" = "file"
    "fmus.wheel_rail.parameters.irregularity.right.file" = "part1/closed/dz.csv"

    [[cases]]                            # optional explicit cases, run in addition to the grid
    name = "slow_even"
    set = {"fmus.vehicle.parameters.speed_m_per_s" = 5.0}

Special axis/case keys: ``track`` (built-in name or .fmu path), ``stop_time`` (s). A case that fails
(bad parameter, FMU error, no convergence, a crashed worker) gets status ``failed`` and its error text
in the table; the others go on. Table columns: case, status, error, one column per axis, wall_s,
steps, iterations_total/mean/max, nonconverged_steps, ``<instance>.<output>_min``, ``_max`` and ``_range``
of every output on the coupling loop's cut (the contact forces in a railway scenario), and ``log``.
Written as ``summary.csv`` and ``summary.parquet`` in the output folder; MCAPs in ``cases/``.

Dask: a LocalCluster of process workers, one thread each (FMUs run in the worker's interpreter,
and pythonfmu is not made for concurrent instances in threads), unless ``scheduler`` names an
existing cluster (whose workers need railcosim installed). Built-in FMUs are built once here,
before any task starts, so workers never rebuild them concurrently.
"""
from __future__ import annotations

import math
import re
import time
import tomllib
import traceback
from dataclasses import dataclass, field
from itertools import product
from pathlib import Path
from typing import Any, Callable

import numpy as np

from orchestrator.errors import ScenarioError

LogExtras = Callable[[Any, Any], list]  # (McapObserver, Scenario) -> observers writing into that MCAP
SWEEP_KEYS = {"scenario", "stop_time", "out", "set", "grid", "choices", "cases", "scene"}
CASE_KEYS = {"name", "set", "track", "stop_time"}
SPECIAL_AXES = ("track", "stop_time")


@dataclass
class Case:
    """One scenario variant: overrides on a base scenario. ``labels``: axis -> value shown in the table."""

    name: str
    scenario: str | None = None
    overrides: list[str] = field(default_factory=list)
    track: str | None = None
    stop_time: float | None = None
    labels: dict[str, Any] = field(default_factory=dict)
    origin: str | None = None  # how messages about this case's overrides name them: the sweep file and case


@dataclass
class CaseResult:
    """What a worker returns: the table row, and the recorded series if asked for."""

    case: Case
    row: dict[str, Any]
    series: dict[str, np.ndarray] | None = None

    @property
    def ok(self) -> bool:
        return self.row["status"] == "ok"


@dataclass
class Sweep:
    cases: list[Case]
    out: Path
    scene: bool = False
    file: Path | None = None


def _toml_value(value: Any) -> str:
    """A Python value as the VALUE of a KEY=VALUE override (TOML syntax)."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        return '"' + value.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(value, float):
        return repr(value)
    if isinstance(value, (int,)):
        return str(value)
    if isinstance(value, list):
        return "[" + ", ".join(_toml_value(v) for v in value) + "]"
    raise ScenarioError([f"sweep value {value!r}: only numbers, strings, booleans and lists are supported"])


def override(key: str, value: Any) -> str:
    return f"{key}={_toml_value(value)}"


def _token(value: Any) -> str:
    text = f"{value:.6g}" if isinstance(value, float) else str(value)
    return re.sub(r"[^0-9A-Za-z.+-]+", "-", Path(text).stem if "/" in text else text).strip("-")[:40]


def case_name(labels: dict[str, Any]) -> str:
    parts = [f"{key.split('.')[-1]}={_token(v)}" for key, v in labels.items()]
    return "_".join(parts) or "case"


def _resolve_file_values(base: Path, key: str, value: Any) -> Any:
    """Relative paths in *file parameters and the track are relative to the sweep file."""
    if isinstance(value, str) and (key.endswith("file") or key == "track") and value.endswith((".csv", ".fmu")):
        p = Path(value)
        return str(p if p.is_absolute() else (base / p).resolve())
    return value


def load_sweep(path: str | Path, out: str | Path | None = None) -> Sweep:
    """Read and check a sweep file; every problem reported at once (ScenarioError)."""
    file = Path(path)
    if not file.is_file():
        raise ScenarioError([f"{file}: sweep file not found"])
    try:
        data = tomllib.loads(file.read_text())
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError([f"{file}: not valid TOML: {exc}"]) from None
    base = file.parent
    problems = [f"{file}: unknown key {k!r}; valid: {', '.join(sorted(SWEEP_KEYS))}" for k in data if k not in SWEEP_KEYS]
    scenario = data.get("scenario")
    if scenario is not None:
        scenario = str((base / scenario).resolve()) if not Path(scenario).is_absolute() else scenario
        if not Path(scenario).is_file():
            problems.append(f"{file}: scenario = {data['scenario']!r}: file not found")
    common = data.get("set", [])
    if not isinstance(common, list) or not all(isinstance(s, str) and "=" in s for s in common):
        problems.append(f"{file}: set must be a list of 'KEY=VALUE' strings")
        common = []
    stop_time = data.get("stop_time")
    choices = data.get("choices", {})
    grid = data.get("grid", {})
    axes: list[tuple[str, list]] = []
    for key, values in grid.items():
        if not isinstance(values, list) or not values:
            problems.append(f"{file}: grid.{key} must be a non-empty list of values")
            continue
        if key in choices:
            for v in values:
                if str(v) not in choices[key]:
                    problems.append(f"{file}: grid.{key} value {v!r} has no [choices.{key}.{v}] table; "
                                    f"defined: {', '.join(choices[key])}")
        elif "." not in key and key not in SPECIAL_AXES:
            problems.append(f"{file}: grid.{key}: neither a dotted scenario key, nor track/stop_time, "
                            f"nor a [choices.{key}] table")
        axes.append((key, values))
    cases: list[Case] = []
    for combo in product(*[values for _, values in axes]) if axes else []:
        c = Case(name="", scenario=scenario, overrides=list(common), stop_time=stop_time)
        for (key, _), value in zip(axes, combo):
            c.labels[key] = value
            if key == "track":
                c.track = _resolve_file_values(base, "track", value)
            elif key == "stop_time":
                c.stop_time = float(value)
            elif key in choices:
                for k, v in choices[key][str(value)].items():
                    c.overrides.append(override(k, _resolve_file_values(base, k, v)))
            else:
                c.overrides.append(override(key, _resolve_file_values(base, key, value)))
        c.name = case_name(c.labels)
        cases.append(c)
    for k, table in enumerate(data.get("cases", [])):
        bad = set(table) - CASE_KEYS
        if bad:
            problems.append(f"{file}: cases[{k}]: unknown keys {sorted(bad)}; valid: {', '.join(sorted(CASE_KEYS))}")
            continue
        sets = table.get("set", {})
        c = Case(name=str(table.get("name", f"case{k}")), scenario=scenario, overrides=list(common),
                 track=_resolve_file_values(base, "track", table["track"]) if "track" in table else None,
                 stop_time=table.get("stop_time", stop_time), labels={"name": table.get("name", f"case{k}")})
        for key, v in sets.items():
            c.overrides.append(override(key, _resolve_file_values(base, key, v)))
            c.labels[key] = v
        cases.append(c)
    if not cases and not problems:
        problems.append(f"{file}: no cases: add a [grid] table or [[cases]]")
    names = [c.name for c in cases]
    for c in cases:  # make names unique
        if names.count(c.name) > 1:
            c.name = f"{c.name}_{cases.index(c)}"
        c.origin = f"{file} (case {c.name})"
    if problems:
        raise ScenarioError(problems)
    out_dir = Path(out) if out is not None else (base / data["out"] if "out" in data else base / f"sweep_{file.stem}")
    return Sweep(cases=cases, out=out_dir.resolve(), scene=bool(data.get("scene", False)), file=file)


# ---------------------------------------------------------------------------------------------------
# one case (runs in a worker)


def _peak_stats(peaks: dict[str, float]) -> dict[str, float]:
    """``<signal>_min``, ``_max``, ``_range`` columns from RunSummary.peak_outputs ("<signal> min"/"max")."""
    row = {}
    for key, value in peaks.items():
        signal, _, kind = key.rpartition(" ")
        row[f"{signal}_{kind}"] = value
        if kind == "max":
            row[f"{signal}_range"] = value - peaks[f"{signal} min"]
    return row


def _all_series(memory) -> dict[str, np.ndarray]:
    out = {"t_s": memory.times}
    for name, inst in memory.info.instances.items():
        for p in inst.inputs + inst.outputs:
            key = f"{name}.{p.name}"
            if key not in out:
                out[key] = memory.series(name, p.name)
    return out


def run_case(case: Case, out_dir: str | Path | None, log_extras: LogExtras | None = None,
             keep_series: bool = False) -> CaseResult:
    """Run one case (in this process); never raises for a failure of the case itself.

    ``log_extras(mcap, scenario)`` gives observers that write into the case's MCAP beside the signals
    (an application's 3D scene); it must be picklable (a module-level function) to reach Dask workers."""
    from orchestrator.execution import run_scenario
    from orchestrator.mcap_log import McapObserver
    from orchestrator.observers import MemoryObserver
    from orchestrator.scenario import load_scenario

    row: dict[str, Any] = {"case": case.name, "status": "ok", "error": ""} | {k: v for k, v in case.labels.items()}
    log_path = None
    t0 = time.perf_counter()
    try:
        scenario = load_scenario(case.scenario, overrides=case.overrides, track=case.track, stop_time=case.stop_time,
                                 origin=case.origin)
        memory = MemoryObserver()
        observers = [memory]
        if out_dir is not None and scenario.log.enabled:
            log_path = Path(out_dir) / f"{case.name}.mcap"
            mcap = McapObserver(log_path, scenario.log.flush_every_steps, scenario.log.iterations,
                                overwrite=scenario.log.overwrite)
            observers.insert(0, mcap)
            if log_extras is not None:
                observers[1:1] = log_extras(mcap, scenario)
        summary = run_scenario(scenario, observers)
        row |= {"wall_s": summary.wall_seconds, "steps": summary.steps, "iterations_total": summary.total_iterations,
                "iterations_mean": summary.total_iterations / max(summary.steps, 1),
                "iterations_max": summary.max_iterations, "nonconverged_steps": summary.nonconverged_steps}
        row |= _peak_stats(summary.peak_outputs)
        row["log"] = str(log_path) if log_path else ""
        return CaseResult(case, row, _all_series(memory) if keep_series else None)
    except Exception as exc:  # a failed case is a row, not the end of the sweep
        text = str(exc) if not isinstance(exc, (KeyError, AttributeError, TypeError)) else repr(exc)
        row |= {"status": "failed", "error": f"{type(exc).__name__}: {text}".strip()[:2000],
                "wall_s": time.perf_counter() - t0, "log": str(log_path) if log_path else ""}
        if not isinstance(exc, ScenarioError) and type(exc).__module__.split(".")[0] != "orchestrator":
            row["error"] += "\n" + traceback.format_exc(limit=3)[-1500:]
        return CaseResult(case, row, None)


# ---------------------------------------------------------------------------------------------------
# the sweep


def _prebuild(cases: list[Case]) -> None:
    """Build every built-in FMU the cases use, once, here (workers must not rebuild concurrently)."""
    from fmus.build import ensure_built, structured
    from orchestrator.scenario import load_scenario

    specs = {}
    for c in cases:
        try:
            scenario = load_scenario(c.scenario, overrides=c.overrides, track=c.track, stop_time=c.stop_time)
        except Exception:  # reported by the case itself
            continue
        specs |= {(spec := structured(e.builtin, e.structure)).stem: spec for e in scenario.fmus.values() if e.builtin}
    if specs:
        ensure_built([specs[stem] for stem in sorted(specs)])


def _failed_row(case: Case, exc: BaseException) -> dict[str, Any]:
    return {"case": case.name, "status": "failed", "error": f"{type(exc).__name__}: {exc}"[:2000]} | dict(case.labels)


def run_cases(cases: list[Case], out_dir: str | Path | None, scheduler: str | None = None, workers: int | None = None,
              log_extras: LogExtras | None = None, keep_series: bool = False, progress: bool = True,
              on_result: Callable[[CaseResult], None] | None = None) -> list[CaseResult]:
    """Run the cases on Dask (LocalCluster unless ``scheduler``); results in the order of ``cases``."""
    import os

    from dask.distributed import Client, LocalCluster, as_completed

    if out_dir is not None:
        Path(out_dir).mkdir(parents=True, exist_ok=True)
    _prebuild(cases)
    cluster = None
    if scheduler:
        client = Client(scheduler)
    else:
        n = workers or max(1, min(len(cases), os.cpu_count() or 1))
        cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True, dashboard_address=":0",
                               silence_logs=40)
        client = Client(cluster)
    results: dict[int, CaseResult] = {}
    bar = None
    try:
        futures = {client.submit(run_case, c, str(out_dir) if out_dir is not None else None, log_extras, keep_series,
                                 key=f"railcosim-case-{k}-{c.name}", pure=False, retries=0): k
                   for k, c in enumerate(cases)}
        if progress:
            from tqdm import tqdm

            bar = tqdm(total=len(cases), unit="case", desc="sweep", dynamic_ncols=True)
        failed = 0
        for fut in as_completed(futures):
            k = futures[fut]
            try:
                res = fut.result()
            except Exception as exc:  # the worker died (e.g. a crash inside an FMU)
                res = CaseResult(cases[k], _failed_row(cases[k], exc))
            results[k] = res
            failed += not res.ok
            if bar is not None:
                bar.update(1)
                bar.set_postfix_str(f"{failed} failed" if failed else "")
                if not res.ok:
                    bar.write(f"case {res.case.name} failed: {res.row['error'].splitlines()[0]}")
            if on_result is not None:
                on_result(res)
    finally:
        if bar is not None:
            bar.close()
        client.close()
        if cluster is not None:
            cluster.close()
    return [results[k] for k in range(len(cases))]


def summary_table(results: list[CaseResult]):
    """The results as a pandas DataFrame, one row per case in case order."""
    import pandas as pd

    rows = [r.row for r in results]
    df = pd.DataFrame(rows)
    first = ["case", "status", "error"]
    return df[first + [c for c in df.columns if c not in first]]


def write_table(df, out_dir: str | Path) -> tuple[Path, Path]:
    """summary.csv and summary.parquet in out_dir."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    csv, parquet = out_dir / "summary.csv", out_dir / "summary.parquet"
    df.to_csv(csv, index=False)
    table = df.copy()
    for col in table.columns:  # axis columns may mix types (e.g. a track name and a path): store as text
        if table[col].dtype == object:
            table[col] = table[col].map(lambda v: "" if v is None or (isinstance(v, float) and math.isnan(v)) else str(v))
    table.to_parquet(parquet, index=False)
    return csv, parquet


def run_sweep(sweep: Sweep, scheduler: str | None = None, workers: int | None = None, progress: bool = True,
              log_extras: LogExtras | None = None, force: bool = False):
    """Run a loaded sweep; returns (DataFrame, csv path, parquet path). ``log_extras`` as in run_case, used
    when the sweep file asks for the scene. Case logs that exist already are an error (before any case
    runs) unless ``force``, which replaces them."""
    existing = [c.name for c in sweep.cases if (sweep.out / "cases" / f"{c.name}.mcap").exists()]
    if existing and not force:
        listed = ", ".join(existing[:3]) + (", ..." if len(existing) > 3 else "")
        raise ScenarioError([f"{sweep.file}: {len(existing)} case logs exist already in {sweep.out / 'cases'} "
                             f"({listed}); pass --force to replace them, or --out for another folder"])
    if force:
        for c in sweep.cases:
            c.overrides.append("log.overwrite=true")
    results = run_cases(sweep.cases, sweep.out / "cases", scheduler=scheduler, workers=workers,
                        log_extras=log_extras if sweep.scene else None, progress=progress)
    df = summary_table(results)
    csv, parquet = write_table(df, sweep.out)
    return df, csv, parquet

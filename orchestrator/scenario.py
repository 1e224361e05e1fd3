"""Scenario files (TOML): parsed and validated in one place, every problem reported at once.

A scenario names FMU instances (a built-in FMU name or a path to any FMI 2.0 co-simulation
.fmu), their parameters, connections by variable name, the time grid, the coupling algorithm and
logging. See orchestrator/scenarios/default.toml for a commented example. Times are converted to
integer nanoseconds here and nowhere else.
"""
from __future__ import annotations

import difflib
import math
import tomllib
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from orchestrator.errors import ScenarioError

DEFAULT_SCENARIO = Path(__file__).resolve().parent / "scenarios" / "default.toml"
ALGORITHMS = ("jacobi", "gauss-seidel", "implicit")
ACCELERATIONS = ("none", "constant", "aitken", "iqn-ils")
PREDICTORS = ("linear", "constant")
NONCONVERGENCE_POLICIES = ("error", "warn")
T0_MODES = ("wallclock", "zero")
SECTIONS = {"simulation", "coupling", "fmus", "connections", "log"}
SIMULATION_KEYS = {"start_time", "stop_time", "step"}
FMU_KEYS = {"fmu", "parameters"}
CONNECTION_KEYS = {"from", "to", "tolerance"}
LOG_KEYS = {"enabled", "path", "t0", "iterations", "flush_every_steps", "every"}
COUPLING_DEFAULTS: dict[str, Any] = {
    "algorithm": "implicit", "acceleration": "iqn-ils", "relaxation": 0.5, "nominal_tol": 1e-5, "abs_tol": None,
    "rel_tol": 1e-6,
    "max_iterations": 30, "on_nonconvergence": "error", "order": None, "predictor": "linear", "iqn_reuse": 8,
}
NS_PER_S = 1_000_000_000


def seconds_to_ns(t: float) -> int:
    """Integer nanoseconds nearest to t seconds."""
    return round(float(t) * NS_PER_S)


@dataclass
class FmuEntry:
    """One FMU instance: its source as written (built-in name or path), resolved path, parameters."""

    name: str
    source: str
    path: Path | None
    builtin: str | None
    parameters: dict[str, Any] = field(default_factory=dict)


@dataclass
class CouplingConfig:
    """Coupling settings. A cut variable converges when |residual| <= tol_abs + rel_tol |value|, where
    tol_abs is the connection's own ``tolerance``, else ``abs_tol`` if set (in the variable's unit), else
    ``nominal_tol`` times the variable's nominal (modelDescription.xml; 1 when it declares none)."""

    algorithm: str
    acceleration: str
    relaxation: float
    nominal_tol: float
    abs_tol: float | None
    rel_tol: float
    max_iterations: int
    on_nonconvergence: str
    order: list[str] | None
    predictor: str
    iqn_reuse: int


@dataclass
class LogConfig:
    enabled: bool = True
    path: Path | None = None
    t0: str = "zero"  # log_time = T0 + simulation time: "zero" shows simulation time in a viewer
    iterations: bool = True
    flush_every_steps: int = 500
    every: int = 1  # log every N-th accepted step (and the initial and last points)


@dataclass
class Scenario:
    """A validated scenario; ``connections`` are (from, to, tolerance or None) as written, with patterns."""

    name: str
    file: Path | None
    start_ns: int
    stop_ns: int
    step_ns: int
    fmus: dict[str, FmuEntry]
    connections: list[tuple[str, str, float | None]]
    coupling: CouplingConfig
    log: LogConfig
    text: str = ""
    data: dict = field(default_factory=dict)

    @property
    def n_steps(self) -> int:
        return (self.stop_ns - self.start_ns) // self.step_ns


def _suggest(name: str, valid) -> str:
    valid = sorted(valid)
    close = difflib.get_close_matches(name, valid, n=1)
    hint = f" (did you mean '{close[0]}'?)" if close else ""
    return f"{hint}; valid: {', '.join(valid)}" if len(valid) <= 20 else hint


def _parse_value(text: str) -> Any:
    """A --set value: a TOML value if it parses as one, else the plain string."""
    try:
        return tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        return text


def apply_override(data: dict, assignment: str, origin: str = "--set") -> None:
    """Apply ``KEY=VALUE`` with a dotted key; after ``fmus.NAME.parameters.`` the rest is one parameter name."""
    if "=" not in assignment:
        raise ScenarioError([f"{origin} {assignment!r}: expected KEY=VALUE, e.g. coupling.algorithm=jacobi"])
    key, value = assignment.split("=", 1)
    parts = key.strip().split(".")
    if len(parts) > 3 and parts[0] == "fmus" and parts[2] == "parameters":
        parts = parts[:3] + [".".join(parts[3:])]
    node = data
    for p in parts[:-1]:
        node = node.setdefault(p, {})
        if not isinstance(node, dict):
            raise ScenarioError([f"{origin} {assignment!r}: '{p}' is not a table"])
    node[parts[-1]] = _parse_value(value.strip())


def load_scenario(path: str | Path | None = None, overrides: list[str] = (), track: str | None = None,
                  stop_time: float | None = None, out: str | Path | None = None) -> Scenario:
    """Read, override and validate a TOML scenario (default: the shipped default scenario)."""
    file = Path(path) if path is not None else DEFAULT_SCENARIO
    if file.suffix.lower() == ".ssp":
        raise ScenarioError([f"{file}: an SSP archive, not a TOML scenario: open it with orchestrator.scenario."
                             + "open_scenario (railcosim run, validate and export-ssp read it)"])
    if not file.is_file():
        raise ScenarioError([f"{file}: scenario file not found"])
    text = file.read_text()
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError([f"{file}: not valid TOML: {exc}"]) from None
    apply_overrides(data, file, overrides, track, stop_time, out)
    return parse_scenario(data, file, text)


@contextmanager
def open_scenario(path: str | Path | None = None, **options) -> Iterator[Scenario]:
    """The scenario of a TOML file or of an SSP archive (.ssp, unpacked for the duration of the block);
    ``options`` as for load_scenario."""
    if path is not None and Path(path).suffix.lower() == ".ssp":
        from orchestrator.ssp import open_ssp

        with open_ssp(path, **options) as scenario:
            yield scenario
    else:
        yield load_scenario(path, **options)


def apply_overrides(data: dict, file: Path, overrides: list[str] = (), track: str | None = None,
                    stop_time: float | None = None, out: str | Path | None = None) -> None:
    """The command-line overrides applied to scenario ``data`` read from ``file``, in place. --track comes
    first, so that --set can give parameters of the new track model."""
    if track is not None:
        fmus = data.setdefault("fmus", {})
        if "track" not in fmus:
            raise ScenarioError([f"{file}: --track given but the scenario has no [fmus.track] instance to replace"])
        # a different track model: its own defaults, not the old parameters; a path is relative to the working directory
        fmus["track"] = {"fmu": str(Path(track).resolve()) if track.endswith(".fmu") else track}
    for assignment in overrides:
        apply_override(data, assignment)
    if stop_time is not None:
        data.setdefault("simulation", {})["stop_time"] = stop_time
    if out is not None:
        data.setdefault("log", {})["path"] = str(out)


def parse_scenario(data: dict, file: Path, text: str = "") -> Scenario:
    """Validate the structure of scenario ``data`` read from ``file``; raises ScenarioError with all problems."""
    from fmus.build import FMU_SPECS

    problems: list[str] = []
    where = str(file)
    base = file.parent

    for key in data:
        if key not in SECTIONS:
            problems.append(f"{where}: unknown section [{key}]{_suggest(key, SECTIONS)}")

    sim = data.get("simulation", {})
    for key in sim:
        if key not in SIMULATION_KEYS:
            problems.append(f"{where}: unknown key simulation.{key}{_suggest(key, SIMULATION_KEYS)}")
    times = {}
    for key, default in (("start_time", 0.0), ("stop_time", None), ("step", None)):
        value = sim.get(key, default)
        if value is None:
            problems.append(f"{where}: simulation.{key} is required (seconds)")
        elif isinstance(value, bool) or not isinstance(value, (int, float)):
            problems.append(f"{where}: simulation.{key} must be a number of seconds, got {value!r}")
        else:
            times[key] = seconds_to_ns(value)
    start_ns, stop_ns, step_ns = times.get("start_time", 0), times.get("stop_time"), times.get("step")
    if step_ns is not None and step_ns <= 0:
        problems.append(f"{where}: simulation.step must be positive, got {sim.get('step')!r}")
    if stop_ns is not None and stop_ns <= start_ns:
        problems.append(f"{where}: simulation.stop_time ({sim.get('stop_time')!r}) must be after start_time ({sim.get('start_time', 0.0)!r})")
    if step_ns and stop_ns and step_ns > 0 and stop_ns > start_ns and (stop_ns - start_ns) % step_ns:
        problems.append(f"{where}: simulation.stop_time - start_time must be a whole number of steps "
                        f"({(stop_ns - start_ns) / step_ns:.4f} steps of {sim.get('step')!r} s)")

    coupling_data = dict(COUPLING_DEFAULTS)
    for key, value in data.get("coupling", {}).items():
        if key not in COUPLING_DEFAULTS:
            problems.append(f"{where}: unknown key coupling.{key}{_suggest(key, COUPLING_DEFAULTS)}")
        coupling_data[key] = value
    for key, valid in (("algorithm", ALGORITHMS), ("acceleration", ACCELERATIONS), ("predictor", PREDICTORS),
                       ("on_nonconvergence", NONCONVERGENCE_POLICIES)):
        if coupling_data[key] not in valid:
            problems.append(f"{where}: coupling.{key} = {coupling_data[key]!r} is not one of {', '.join(valid)}")
    for key in ("relaxation", "nominal_tol", "abs_tol", "rel_tol"):
        v = coupling_data[key]
        if key == "abs_tol" and v is None:
            continue
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or v < 0 \
                or (key == "relaxation" and not 0 < v <= 1):
            expect = "a number in (0, 1]" if key == "relaxation" else "a finite non-negative number"
            problems.append(f"{where}: coupling.{key} must be {expect}, got {v!r}")
    absolute = coupling_data["nominal_tol"] if coupling_data["abs_tol"] is None else coupling_data["abs_tol"]
    if absolute == 0 and coupling_data["rel_tol"] == 0:
        problems.append(f"{where}: coupling.rel_tol and the absolute tolerance (coupling.nominal_tol, or abs_tol "
                        "where set) cannot both be 0")
    for key in ("max_iterations", "iqn_reuse"):
        v = coupling_data[key]
        if isinstance(v, bool) or not isinstance(v, int) or v < (1 if key == "max_iterations" else 0):
            problems.append(f"{where}: coupling.{key} must be a whole number >= {1 if key == 'max_iterations' else 0}, got {v!r}")

    fmus: dict[str, FmuEntry] = {}
    fmu_tables = data.get("fmus", {})
    if not fmu_tables:
        problems.append(f"{where}: no FMUs: add [fmus.NAME] tables with fmu = \"<built-in name or path>\"")
    for name, table in fmu_tables.items():
        if not isinstance(table, dict):
            problems.append(f"{where}: fmus.{name} must be a table")
            continue
        for key in table:
            if key not in FMU_KEYS:
                problems.append(f"{where}: unknown key fmus.{name}.{key}{_suggest(key, FMU_KEYS)}")
        source = table.get("fmu")
        params = table.get("parameters", {})
        if not isinstance(params, dict):
            problems.append(f"{where}: fmus.{name}.parameters must be a table")
            params = {}
        if not isinstance(source, str) or not source:
            problems.append(f"{where}: fmus.{name}.fmu must name a built-in FMU ({', '.join(FMU_SPECS)}) or a .fmu path")
            continue
        if source in FMU_SPECS:
            fmus[name] = FmuEntry(name, source, None, source, params)
        else:
            p = Path(source)
            p = p if p.is_absolute() else (base / p)
            if p.suffix != ".fmu" or not p.is_file():
                problems.append(f"{where}: fmus.{name}.fmu = {source!r} is neither a built-in FMU "
                                f"({', '.join(FMU_SPECS)}) nor an existing .fmu file")
                continue
            fmus[name] = FmuEntry(name, source, p.resolve(), None, params)
        for pname, pvalue in params.items():  # file parameters are relative to the scenario
            if isinstance(pvalue, str) and pname.endswith("file") and pvalue and not Path(pvalue).is_absolute():
                params[pname] = str((base / pvalue).resolve())

    connections: list[tuple[str, str, float | None]] = []
    for k, conn in enumerate(data.get("connections", [])):
        if not isinstance(conn, dict) or set(conn) - CONNECTION_KEYS or "from" not in conn or "to" not in conn:
            problems.append(f"{where}: connections[{k}] must have the keys 'from' and 'to' (and optionally "
                            "'tolerance', the absolute coupling tolerance of its source in the source's unit)")
            continue
        tolerance = conn.get("tolerance")
        if tolerance is not None and (isinstance(tolerance, bool) or not isinstance(tolerance, (int, float))
                                      or not math.isfinite(tolerance) or tolerance <= 0):
            problems.append(f"{where}: connections[{k}].tolerance must be a positive number, got {tolerance!r}")
            tolerance = None
        targets = conn["to"] if isinstance(conn["to"], list) else [conn["to"]]
        for target in targets:
            for end, ref in (("from", conn["from"]), ("to", target)):
                inst = ref.split(".", 1)[0] if isinstance(ref, str) else None
                if not isinstance(ref, str) or "." not in ref:
                    problems.append(f"{where}: connections[{k}].{end} = {ref!r} must read 'instance.variable'")
                elif inst not in fmu_tables:
                    problems.append(f"{where}: connections[{k}].{end} = {ref!r}: unknown FMU instance '{inst}'{_suggest(inst, fmu_tables)}")
            connections.append((conn["from"], target, tolerance))

    order = coupling_data["order"]
    if order is not None and (not isinstance(order, list) or sorted(order) != sorted(fmu_tables)):
        problems.append(f"{where}: coupling.order must list every FMU instance once: {', '.join(fmu_tables)}; got {order!r}")

    log_data = data.get("log", {})
    for key in log_data:
        if key not in LOG_KEYS:
            problems.append(f"{where}: unknown key log.{key}{_suggest(key, LOG_KEYS)}")
    log = LogConfig()
    log.enabled = bool(log_data.get("enabled", True))
    log.iterations = bool(log_data.get("iterations", True))
    log.t0 = log_data.get("t0", "zero")
    if log.t0 not in T0_MODES:
        problems.append(f"{where}: log.t0 = {log.t0!r} is not one of {', '.join(T0_MODES)}")
    flush = log_data.get("flush_every_steps", 500)
    if isinstance(flush, bool) or not isinstance(flush, int) or flush < 1:
        problems.append(f"{where}: log.flush_every_steps must be a whole number >= 1, got {flush!r}")
    else:
        log.flush_every_steps = flush
    every = log_data.get("every", 1)
    if isinstance(every, bool) or not isinstance(every, int) or every < 1:
        problems.append(f"{where}: log.every must be a whole number of steps >= 1, got {every!r}")
    else:
        log.every = every
    if "path" in log_data:
        p = Path(log_data["path"])
        log.path = p if p.is_absolute() else Path.cwd() / p

    if problems:
        raise ScenarioError(problems)
    coupling = CouplingConfig(**{k: coupling_data[k] for k in COUPLING_DEFAULTS})
    coupling.relaxation = float(coupling.relaxation)
    coupling.abs_tol = None if coupling.abs_tol is None else float(coupling.abs_tol)
    return Scenario(name=file.stem, file=file, start_ns=start_ns, stop_ns=stop_ns, step_ns=step_ns, fmus=fmus,
                    connections=connections, coupling=coupling, log=log, text=text, data=data)

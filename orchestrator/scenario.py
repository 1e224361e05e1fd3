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
PREDICTORS = ("quadratic", "linear", "constant")  # extrapolation of the accepted cut outputs (orchestrator.coupling)
NONCONVERGENCE_POLICIES = ("error", "warn")
T0_MODES = ("wallclock", "zero")
SECTIONS = {"simulation", "coupling", "fmus", "connections", "log"}
SIMULATION_KEYS = {"start_time", "stop_time", "step", "step_timeout"}
FMU_KEYS = {"fmu", "parameters", "unconnected_inputs", "structure"}
CONNECTION_KEYS = {"from", "to", "tolerance"}
LOG_KEYS = {"enabled", "path", "t0", "iterations", "flush_every_steps", "every", "overwrite"}
MAX_TIME_S = 1e9  # MCAP log times are unsigned 64-bit ns after T0 (a wall-clock T0 is ~1.8e9 s)
COUPLING_DEFAULTS: dict[str, Any] = {
    "algorithm": "implicit", "acceleration": "iqn-ils", "relaxation": 0.5, "nominal_tol": 1e-5, "abs_tol": None,
    "rel_tol": 1e-6,
    "max_iterations": 30, "on_nonconvergence": "error", "order": None, "predictor": "quadratic", "iqn_reuse": 8,
}
NS_PER_S = 1_000_000_000


def seconds_to_ns(t: float) -> int:
    """Integer nanoseconds nearest to t seconds (t finite)."""
    return round(float(t) * NS_PER_S)


@dataclass
class FmuEntry:
    """One FMU instance: its source as written (built-in name or path), resolved path, parameters."""

    name: str
    source: str
    path: Path | None
    builtin: str | None
    parameters: dict[str, Any] = field(default_factory=dict)
    unconnected_inputs: list[str] = field(default_factory=list)  # patterns of inputs left at their start value
    structure: dict[str, Any] = field(default_factory=dict)  # a built-in FMU's structural parameters, e.g. wheels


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
    overwrite: bool = False


@dataclass
class Origins:
    """Where each value came from: the scenario file, or an override (``--set``, ``--track``, a sweep case).
    Messages name the origin of the key they are about; relative paths are resolved against its folder
    (the scenario's folder for the file, the working directory for the command line)."""

    file: Path
    overrides: dict[str, tuple[str, Path]] = field(default_factory=dict)  # dotted key -> (label, base folder)

    def _find(self, key: str) -> tuple[str, Path] | None:
        """The override of this key, of a table holding it (the longest such key), or of a key inside it."""
        above = [k for k in self.overrides if key == k or key.startswith(k + ".")]
        if above:
            return self.overrides[max(above, key=len)]
        return next((o for k, o in self.overrides.items() if k.startswith(key + ".")), None)

    def label(self, key: str) -> str:
        found = self._find(key)
        return found[0] if found else str(self.file)

    def base(self, key: str) -> Path:
        found = self._find(key)
        return found[1] if found else self.file.parent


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
    step_timeout_s: float = 0.0  # wall-clock limit of one FMU call while stepping; 0 = none
    origins: Origins | None = None

    @property
    def n_steps(self) -> int:
        return (self.stop_ns - self.start_ns) // self.step_ns

    def where(self, key: str) -> str:
        """The file (or override) that set ``key``, for messages."""
        return self.origins.label(key) if self.origins else str(self.file)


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


def _override_key(key: str) -> list[str]:
    """Dotted key -> path of table keys; after ``fmus.NAME.parameters.`` the rest is one parameter name."""
    parts = key.strip().split(".")
    if len(parts) > 3 and parts[0] == "fmus" and parts[2] == "parameters":
        parts = parts[:3] + [".".join(parts[3:])]
    return parts


def apply_override(data: dict, assignment: str, origin: str = "--set") -> str:
    """Apply ``KEY=VALUE`` to the scenario data; returns the dotted key."""
    if "=" not in assignment:
        raise ScenarioError([f"{origin} {assignment!r}: expected KEY=VALUE, e.g. coupling.algorithm=jacobi"])
    key, value = assignment.split("=", 1)
    parts = _override_key(key)
    if not all(parts):
        raise ScenarioError([f"{origin} {assignment!r}: empty part in the key {key.strip()!r}"])
    node = data
    for p in parts[:-1]:
        node = node.setdefault(p, {})
        if not isinstance(node, dict):
            raise ScenarioError([f"{origin} {assignment!r}: '{p}' is not a table"])
    node[parts[-1]] = _parse_value(value.strip())
    return ".".join(parts)


def _read_toml(file: Path) -> tuple[str, dict]:
    try:
        raw = file.read_bytes()
    except OSError as exc:
        raise ScenarioError([f"{file}: cannot read the scenario file: {exc.strerror or exc}"]) from None
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ScenarioError([(f"{file}: not UTF-8 text (TOML files are UTF-8): byte 0x{raw[exc.start]:02x} at "
                              f"offset {exc.start}")]) from None
    try:
        return text, tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError([f"{file}: not valid TOML: {exc}"]) from None


def load_scenario(path: str | Path | None = None, overrides: list[str] = (), track: str | None = None,
                  stop_time: float | None = None, out: str | Path | None = None, origin: str | None = None,
                  problems: list[str] | None = None) -> Scenario | None:
    """Read, override and validate a TOML scenario (default: the shipped default scenario).

    Overrides are labelled ``origin`` in messages (default: the command-line option that gave them)
    and their relative paths are taken from the working directory. With a ``problems`` list, every
    problem is appended to it and a best-effort Scenario returned (None if the file cannot be read)
    instead of raising ScenarioError, so that later checks can still run (orchestrator.validation).
    """
    try:
        file = Path(path) if path is not None else DEFAULT_SCENARIO
        if file.suffix.lower() == ".ssp":
            raise ScenarioError([f"{file}: an SSP archive, not a TOML scenario: open it with orchestrator.scenario."
                                 + "open_scenario (railcosim run, validate and export-ssp read it)"])
        if not file.is_file():
            raise ScenarioError([f"{file}: scenario file not found"])
        text, data = _read_toml(file)
        origins = apply_overrides(data, file, overrides, track, stop_time, out, origin)
    except ScenarioError as exc:
        if problems is None:
            raise
        problems += exc.problems
        return None
    return parse_scenario(data, file, text, origins, problems)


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
                    stop_time: float | None = None, out: str | Path | None = None,
                    origin: str | None = None) -> Origins:
    """The command-line overrides applied to scenario ``data`` read from ``file``, in place; returns where
    each overridden key came from. --track comes first, so that --set can give parameters of the new track
    model. ``origin`` labels every override (a sweep case) instead of the option that gave it."""
    origins = Origins(file)
    cwd = Path.cwd()
    if track is not None:
        fmus = _section(data, "fmus", file)
        if "track" not in fmus:
            raise ScenarioError([f"{file}: --track given but the scenario has no [fmus.track] instance to replace"])
        old = fmus["track"]
        fmus["track"] = {"fmu": track}  # a different track model: its own defaults, not the old parameters
        for kept in ("unconnected_inputs", "structure"):  # the slot's open inputs stay open (a pattern the new
            if isinstance(old, dict) and kept in old:      # track lacks matches nothing), its wheel count the same
                fmus["track"][kept] = old[kept]
        origins.overrides["fmus.track"] = (origin or f"--track {track}", cwd)
    for assignment in overrides:
        key = apply_override(data, assignment, origin or "--set")
        origins.overrides[key] = (origin or f"--set {assignment}", cwd)
    if stop_time is not None:
        _section(data, "simulation", file)["stop_time"] = stop_time
        origins.overrides["simulation.stop_time"] = (origin or "--stop-time", cwd)
    if out is not None:
        _section(data, "log", file)["path"] = str(out)
        origins.overrides["log.path"] = (origin or "--out", cwd)
    return origins


def _section(data: dict, name: str, file: Path) -> dict:
    node = data.setdefault(name, {})
    if not isinstance(node, dict):
        raise ScenarioError([f"{file}: [{name}] must be a table, got {node!r}"])
    return node


def _is_number(v: Any) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def _flatten(table: dict, prefix: str = "") -> dict[str, Any]:
    """Nested parameter tables (TOML dotted keys) -> structured FMI names ``a.b.c``."""
    out = {}
    for k, v in table.items():
        if isinstance(v, dict):
            out |= _flatten(v, f"{prefix}{k}.")
        else:
            out[f"{prefix}{k}"] = v
    return out


def parse_scenario(data: dict, file: Path, text: str = "", origins: Origins | None = None,
                   problems: list[str] | None = None) -> Scenario:
    """Validate the structure of scenario ``data`` read from ``file``; raises ScenarioError with all problems
    (or, given a ``problems`` list, appends them there and returns what could be parsed)."""
    from fmus.build import FMU_SPECS, structured

    collect = problems is not None
    problems = problems if problems is not None else []
    origins = origins or Origins(file)
    at = origins.label

    for key in data:
        if key not in SECTIONS:
            problems.append(f"{at(key)}: unknown section [{key}]{_suggest(key, SECTIONS)}")

    def table(name: str) -> dict:
        value = data.get(name, {})
        if not isinstance(value, dict):
            problems.append(f"{at(name)}: [{name}] must be a table, got {value!r}")
            return {}
        return value

    sim = table("simulation")
    for key in sim:
        if key not in SIMULATION_KEYS:
            problems.append(f"{at('simulation.' + key)}: unknown key simulation.{key}{_suggest(key, SIMULATION_KEYS)}")
    times = {}
    for key, default in (("start_time", 0.0), ("stop_time", None), ("step", None)):
        value = sim.get(key, default)
        where = at(f"simulation.{key}")
        if value is None:
            problems.append(f"{where}: simulation.{key} is required (seconds)")
        elif not _is_number(value) or not math.isfinite(value):
            problems.append(f"{where}: simulation.{key} must be a finite number of seconds, got {value!r}")
        elif value > MAX_TIME_S or (key == "start_time" and value < 0):
            problems.append(f"{where}: simulation.{key} must lie in [0, {MAX_TIME_S:g}] s (MCAP log times are "
                            f"unsigned nanoseconds), got {value!r}")
        else:
            times[key] = seconds_to_ns(value)
    start_ns, stop_ns, step_ns = times.get("start_time", 0), times.get("stop_time"), times.get("step")
    if step_ns is not None and step_ns <= 0:
        problems.append(f"{at('simulation.step')}: simulation.step must be positive (at least 1 ns), got {sim.get('step')!r}")
    if stop_ns is not None and stop_ns <= start_ns:
        problems.append(f"{at('simulation.stop_time')}: simulation.stop_time ({sim.get('stop_time')!r}) must be after "
                        f"start_time ({sim.get('start_time', 0.0)!r})")
    if step_ns and stop_ns and step_ns > 0 and stop_ns > start_ns and (stop_ns - start_ns) % step_ns:
        problems.append(f"{at('simulation.step')}: simulation.stop_time - start_time must be a whole number of steps "
                        f"({(stop_ns - start_ns) / step_ns:.4f} steps of {sim.get('step')!r} s)")
    step_timeout = sim.get("step_timeout", 0.0)
    if not _is_number(step_timeout) or not math.isfinite(step_timeout) or step_timeout < 0:
        problems.append(f"{at('simulation.step_timeout')}: simulation.step_timeout must be a finite number of "
                        f"wall-clock seconds >= 0 (0: no limit), got {step_timeout!r}")
        step_timeout = 0.0

    coupling_data = dict(COUPLING_DEFAULTS)
    for key, value in table("coupling").items():
        if key not in COUPLING_DEFAULTS:
            problems.append(f"{at('coupling.' + key)}: unknown key coupling.{key}{_suggest(key, COUPLING_DEFAULTS)}")
        coupling_data[key] = value
    for key, valid in (("algorithm", ALGORITHMS), ("acceleration", ACCELERATIONS), ("predictor", PREDICTORS),
                       ("on_nonconvergence", NONCONVERGENCE_POLICIES)):
        if not isinstance(coupling_data[key], str) or coupling_data[key] not in valid:
            problems.append(f"{at('coupling.' + key)}: coupling.{key} = {coupling_data[key]!r} is not one of {', '.join(valid)}")
    for key in ("relaxation", "nominal_tol", "abs_tol", "rel_tol"):
        v = coupling_data[key]
        if key == "abs_tol" and v is None:
            continue
        if not _is_number(v) or not math.isfinite(v) or v < 0 or (key == "relaxation" and not 0 < v <= 1):
            expect = "a number in (0, 1]" if key == "relaxation" else "a finite non-negative number"
            problems.append(f"{at('coupling.' + key)}: coupling.{key} must be {expect}, got {v!r}")
    absolute = coupling_data["nominal_tol"] if coupling_data["abs_tol"] is None else coupling_data["abs_tol"]
    if _is_number(absolute) and absolute == 0 and _is_number(coupling_data["rel_tol"]) and coupling_data["rel_tol"] == 0:
        problems.append(f"{at('coupling.rel_tol')}: coupling.rel_tol and the absolute tolerance (coupling.nominal_tol, "
                        "or abs_tol where set) cannot both be 0")
    for key in ("max_iterations", "iqn_reuse"):
        v = coupling_data[key]
        lowest = 1 if key == "max_iterations" else 0
        if isinstance(v, bool) or not isinstance(v, int) or v < lowest:
            problems.append(f"{at('coupling.' + key)}: coupling.{key} must be a whole number >= {lowest}, got {v!r}")

    fmus: dict[str, FmuEntry] = {}
    fmu_tables = table("fmus")
    if not fmu_tables and isinstance(data.get("fmus", {}), dict):
        problems.append(f"{at('fmus')}: no FMUs: add [fmus.NAME] tables with fmu = \"<built-in name or path>\"")
    for name, entry_table in fmu_tables.items():
        key = f"fmus.{name}"
        if not isinstance(entry_table, dict):
            problems.append(f"{at(key)}: {key} must be a table with fmu = \"<built-in name or path>\", got {entry_table!r}")
            continue
        for k in entry_table:
            if k not in FMU_KEYS:
                problems.append(f"{at(key + '.' + k)}: unknown key {key}.{k}{_suggest(k, FMU_KEYS)}")
        source = entry_table.get("fmu")
        params = entry_table.get("parameters", {})
        if not isinstance(params, dict):
            problems.append(f"{at(key + '.parameters')}: {key}.parameters must be a table, got {params!r}")
            params = {}
        params = _flatten(params)
        unconnected = entry_table.get("unconnected_inputs", [])
        if not isinstance(unconnected, list) or not all(isinstance(u, str) and u for u in unconnected):
            problems.append(f"{at(key + '.unconnected_inputs')}: {key}.unconnected_inputs must be a list of input "
                            f"names or [*] patterns, got {unconnected!r}")
            unconnected = []
        if not isinstance(source, str) or not source:
            problems.append(f"{at(key + '.fmu')}: {key}.fmu must name a built-in FMU ({', '.join(FMU_SPECS)}) "
                            f"or a .fmu path, got {source!r}")
            continue
        structure = entry_table.get("structure", {})
        if not isinstance(structure, dict):
            problems.append(f"{at(key + '.structure')}: {key}.structure must be a table, e.g. {{ wheels = 8 }}, "
                            f"got {structure!r}")
            structure = {}
        if structure and source not in FMU_SPECS:
            problems.append(f"{at(key + '.structure')}: {key}.structure applies to built-in FMUs (built for it); "
                            f"{source!r} is a file, whose structure is fixed")
        if source in FMU_SPECS:
            try:
                structured(source, structure)
            except ValueError as exc:
                problems.append(f"{at(key + '.structure')}: {key}.structure: {exc}")
                structure = {}
            fmus[name] = FmuEntry(name, source, None, source, params, unconnected, structure)
        else:
            p = Path(source)
            p = p if p.is_absolute() else origins.base(key + ".fmu") / p
            if p.suffix != ".fmu" or not p.is_file():
                problems.append(f"{at(key + '.fmu')}: {key}.fmu = {source!r} is neither a built-in FMU "
                                f"({', '.join(FMU_SPECS)}) nor an existing .fmu file")
                continue
            fmus[name] = FmuEntry(name, source, p.resolve(), None, params, unconnected)
        for pname, pvalue in params.items():  # file parameters are relative to where they were given
            if isinstance(pvalue, str) and pname.endswith("file") and pvalue and not Path(pvalue).is_absolute():
                params[pname] = str((origins.base(f"{key}.parameters.{pname}") / pvalue).resolve())

    connections: list[tuple[str, str, float | None]] = []
    raw_connections = data.get("connections", [])
    if not isinstance(raw_connections, list):
        problems.append(f"{at('connections')}: connections must be an array of tables ([[connections]] with from "
                        f"and to), got {raw_connections!r}")
        raw_connections = []
    if not raw_connections and fmu_tables:
        problems.append(f"{at('connections')}: no connections: add [[connections]] tables with from = "
                        "\"instance.output\" and to = \"instance.input\"")
    for k, conn in enumerate(raw_connections):
        where = at(f"connections.{k}")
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
        if not targets:
            problems.append(f"{where}: connections[{k}].to is an empty list")
        for target in targets:
            ok = True
            for end, ref in (("from", conn["from"]), ("to", target)):
                inst = ref.split(".", 1)[0] if isinstance(ref, str) else None
                if not isinstance(ref, str) or "." not in ref or not ref.split(".", 1)[1]:
                    problems.append(f"{where}: connections[{k}].{end} = {ref!r} must read 'instance.variable'")
                    ok = False
                elif inst not in fmu_tables:
                    problems.append(f"{where}: connections[{k}].{end} = {ref!r}: unknown FMU instance '{inst}'"
                                    f"{_suggest(inst, fmu_tables)}")
                    ok = False
            if ok:
                connections.append((conn["from"], target, tolerance))

    order = coupling_data["order"]
    if order is not None and (not isinstance(order, list) or not all(isinstance(o, str) for o in order)
                              or sorted(order) != sorted(fmu_tables)):
        problems.append(f"{at('coupling.order')}: coupling.order must list every FMU instance once: "
                        f"{', '.join(fmu_tables)}; got {order!r}")
        coupling_data["order"] = None

    log_data = table("log")
    for key in log_data:
        if key not in LOG_KEYS:
            problems.append(f"{at('log.' + key)}: unknown key log.{key}{_suggest(key, LOG_KEYS)}")
    log = LogConfig()
    for key in ("enabled", "iterations", "overwrite"):
        value = log_data.get(key, getattr(log, key))
        if not isinstance(value, bool):
            problems.append(f"{at('log.' + key)}: log.{key} must be true or false (a TOML boolean, not a string), "
                            f"got {value!r}")
        else:
            setattr(log, key, value)
    t0 = log_data.get("t0", "zero")
    if not isinstance(t0, str) or t0 not in T0_MODES:
        problems.append(f"{at('log.t0')}: log.t0 = {t0!r} is not one of {', '.join(T0_MODES)}")
    else:
        log.t0 = t0
    flush = log_data.get("flush_every_steps", 500)
    if isinstance(flush, bool) or not isinstance(flush, int) or flush < 1:
        problems.append(f"{at('log.flush_every_steps')}: log.flush_every_steps must be a whole number >= 1, got {flush!r}")
    else:
        log.flush_every_steps = flush
    every = log_data.get("every", 1)
    if isinstance(every, bool) or not isinstance(every, int) or every < 1:
        problems.append(f"{at('log.every')}: log.every must be a whole number of steps >= 1, got {every!r}")
    else:
        log.every = every
    if "path" in log_data:
        raw_path = log_data["path"]
        if not isinstance(raw_path, str) or not raw_path or "\0" in raw_path:
            problems.append(f"{at('log.path')}: log.path must be a folder or a .mcap file name, got {raw_path!r}")
        else:
            p = Path(raw_path)
            log.path = p if p.is_absolute() else Path.cwd() / p  # relative to the working directory

    if problems and not collect:
        raise ScenarioError(problems)
    coupling = CouplingConfig(**{k: coupling_data[k] for k in COUPLING_DEFAULTS})
    if _is_number(coupling.relaxation):
        coupling.relaxation = float(coupling.relaxation)
    coupling.abs_tol = float(coupling.abs_tol) if _is_number(coupling.abs_tol) else None
    return Scenario(name=file.stem, file=file, start_ns=start_ns, stop_ns=stop_ns or 0, step_ns=step_ns or 1,
                    fmus=fmus, connections=connections, coupling=coupling, log=log, text=text, data=data,
                    step_timeout_s=float(step_timeout), origins=origins)

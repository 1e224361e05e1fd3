"""Execution of a scenario: FMUs loaded and wired, initialised together, stepped, always freed.

``prepare`` loads the FMUs, resolves the wiring and makes the coupling scheme: everything that can
refuse a scenario before a run (``railcosim validate`` calls it too, so the two agree). ``run_scenario``
is the glue between the pieces: slaves (orchestrator.slave), wiring (orchestrator.wiring), the
coupling scheme (orchestrator.coupling) and observers. Every FMU instance is terminated and freed on
every path (success, error, SIGINT/SIGTERM/SIGHUP), and observers are closed after that, so the MCAP
log is complete up to the failure. Signals never interrupt an FMU call: they are deferred to the next
communication point (orchestrator.interrupts). With ``simulation.step_timeout`` a watchdog ends the
process if one FMU call hangs (orchestrator.watchdog). An FMU that requests the end of the simulation
(fmi2Discard + fmi2Terminated) ends the run there, as a success.
"""
from __future__ import annotations

import contextlib
import datetime
import platform
import re
import subprocess
import time
from importlib import metadata
from pathlib import Path

import numpy as np

from orchestrator.slave import FmuSlave, demote_fmu_resource_paths

demote_fmu_resource_paths()  # a process spawned from one that ran FMUs inherits their sys.path entries
from dataclasses import dataclass  # noqa: E402

from orchestrator import fmu_archive, interrupts  # noqa: E402
from orchestrator.coupling import CouplingScheme, make_scheme  # noqa: E402
from orchestrator.errors import RailcosimError, ScenarioError, SimulationTerminated  # noqa: E402
from orchestrator.observers import InstanceInfo, Observer, PortInfo, RunInfo, RunSummary  # noqa: E402
from orchestrator.scenario import Scenario  # noqa: E402
from orchestrator.watchdog import CallWatchdog  # noqa: E402
from orchestrator.wiring import Wiring, resolve_wiring  # noqa: E402

MAX_INIT_PASSES = 10
_UNIT_IN_DESCRIPTION = re.compile(r"^\[([^\]]*)\]\s*(.*)$")


def resolve_fmu_paths(scenario: Scenario) -> dict[str, Path]:
    """Path of each instance's FMU; built-in FMUs are (re)built here if stale."""
    from fmus.build import ensure_built, structured

    specs = {name: structured(e.builtin, e.structure) for name, e in scenario.fmus.items() if e.builtin}
    built = ensure_built(sorted(set(specs.values()), key=lambda spec: spec.stem)) if specs else {}
    return {name: (built[specs[name].stem][0] if e.builtin else e.path) for name, e in scenario.fmus.items()}


def check_builtin_parameters(scenario: Scenario) -> None:
    """Check each built-in FMU's scenario parameters against its ParameterSpecs (type, finiteness, bounds,
    choices), then build its FMI-free model from the values that passed, so that a bad value or a bad
    combination (a missing profile file, a mesh longer than the track) is reported before the run with
    file and key. Unknown names are left to the wiring check. Raises ScenarioError with every problem."""
    from fmus.build import adapter_module, structured, wheel_count
    from fmus.fmu_runtime import single_threaded_blas
    from fmus.parameters import parameter_problems

    problems = []
    for name, entry in scenario.fmus.items():
        if entry.builtin is None:
            continue
        module = adapter_module(entry.builtin)
        n_wheels = wheel_count(structured(entry.builtin, entry.structure))
        bad = parameter_problems(entry.parameters, module.parameter_specs())
        problems += [f"{scenario.where(f'fmus.{name}.parameters')}: fmus.{name}.parameters.{text}" for text in bad]
        if bad:
            continue
        try:
            with single_threaded_blas():
                module.make_model(module.default_parameters() | entry.parameters, n_wheels)
        except (ValueError, KeyError, OSError, TypeError, ArithmeticError) as exc:  # a value the model cannot use
            problems.append(f"{scenario.where(f'fmus.{name}.parameters')}: fmus.{name}.parameters: {exc}")
    if problems:
        raise ScenarioError(problems)


def check_against_fmus(scenario: Scenario, model_descriptions: dict) -> Wiring:
    """Wiring and parameter names against the FMUs' model descriptions, and the built-in FMUs' parameter
    values (check_builtin_parameters), in one list: raises ScenarioError with every problem."""
    problems = []
    wiring = None
    try:
        wiring = resolve_wiring(scenario, model_descriptions)
    except ScenarioError as exc:
        problems += exc.problems
    try:
        check_builtin_parameters(scenario)
    except ScenarioError as exc:
        problems += exc.problems
    if problems:
        raise ScenarioError(problems)
    return wiring


def _port(var) -> PortInfo:
    """Name, description and unit of a variable: the unit from modelDescription.xml (its own or its
    declared type's), or a leading '[unit]' of the description as some FMUs write it."""
    desc = var.description or ""
    unit = getattr(var, "unit", None) or getattr(getattr(var, "declaredType", None), "unit", None) or ""
    m = _UNIT_IN_DESCRIPTION.match(desc)
    if m:
        unit, desc = unit or m.group(1), m.group(2)
    return PortInfo(var.name, desc, unit, var.type)


def _versions() -> dict[str, str]:
    out = {"python": platform.python_version()}
    for dist in ("railcosim", "fmpy", "pythonfmu", "numpy", "scipy", "foxglove-sdk", "mcap"):
        try:
            out[dist] = metadata.version(dist)
        except metadata.PackageNotFoundError:
            out[dist] = "not installed"
    try:
        repo = Path(__file__).resolve().parent.parent
        rev = subprocess.run(["git", "-C", str(repo), "rev-parse", "HEAD"], capture_output=True, text=True, timeout=5)
        dirty = subprocess.run(["git", "-C", str(repo), "status", "--porcelain"], capture_output=True, text=True, timeout=5)
        if rev.returncode == 0:
            out["git_revision"] = rev.stdout.strip() + ("-dirty" if dirty.stdout.strip() else "")
    except (OSError, subprocess.SubprocessError):
        pass
    return out


def default_log_path(scenario: Scenario) -> Path:
    """The MCAP file of this run: log.path if it names a .mcap file, else a timestamped file in that folder."""
    target = scenario.log.path or Path.cwd() / "logs"
    if target.suffix == ".mcap":
        return target
    stamp = datetime.datetime.now().strftime("%Y%m%d-%H%M%S-%f")
    return target / f"{scenario.name}_{stamp}.mcap"


def _run_info(scenario: Scenario, slaves: dict[str, FmuSlave], wiring: Wiring, scheme: CouplingScheme,
              t0_ns: int) -> RunInfo:
    instances = {}
    for name, s in slaves.items():
        md = s.model_description
        instances[name] = InstanceInfo(
            name=name, path=str(s.path), guid=md.guid, sha256=s.sha256, model_name=md.modelName,
            generation_tool=md.generationTool or "", can_get_set_state=s.can_get_set_state,
            model_description_xml=s.archive.model_description_xml,
            inputs=[_port(s.variables[n]) for n in s.input_names],
            outputs=[_port(s.variables[n]) for n in s.output_names])
    return RunInfo(scenario_name=scenario.name, scenario_file=str(scenario.file or ""), scenario_text=scenario.text,
                   t0_ns=t0_ns, start_ns=scenario.start_ns, stop_ns=scenario.stop_ns, step_ns=scenario.step_ns,
                   algorithm=scenario.coupling.algorithm, acceleration=scenario.coupling.acceleration,
                   instances=instances, versions=_versions(), connections=list(wiring.connections),
                   input_timing=scheme.input_timing(), log_every=scenario.log.every)


def _initialize(slaves: dict[str, FmuSlave], wiring: Wiring, Y: np.ndarray) -> None:
    """Solve the initial algebraic loop in initialization mode (Gauss-Seidel passes), then exit it."""
    for _ in range(MAX_INIT_PASSES):
        Y_before = Y.copy()
        for name in wiring.order:
            slaves[name].set_inputs(Y[wiring.gather[name]])
            off = wiring.offsets[name]
            Y[off:off + len(wiring.outputs[name])] = slaves[name].get_outputs()
        if np.array_equal(Y, Y_before):
            break
    for name in wiring.order:
        slaves[name].exit_initialization()
    for name in wiring.order:
        off = wiring.offsets[name]
        Y[off:off + len(wiring.outputs[name])] = slaves[name].get_outputs()


@dataclass
class Prepared:
    """A scenario ready to run: its FMUs loaded (not instantiated), the wiring and the coupling scheme."""

    slaves: dict[str, FmuSlave]
    wiring: Wiring
    scheme: CouplingScheme


def prepare(scenario: Scenario, slaves: dict[str, FmuSlave], checked: dict[str, Path] | None = None) -> Prepared:
    """Load the FMUs into ``slaves`` (the caller closes them, also on failure), resolve the wiring, check
    the built-in parameters and make the coupling scheme; raises ScenarioError with every problem.

    ``checked``: the FMU paths of a scenario that orchestrator.validation has just checked in full (built
    FMUs up to date, built-in parameters accepted by their models); those two slow steps are not repeated."""
    paths = checked if checked is not None else resolve_fmu_paths(scenario)
    for name, entry in scenario.fmus.items():
        slaves[name] = FmuSlave(name, paths[name], entry.parameters)
    if checked is None:
        wiring = check_against_fmus(scenario, {n: s.model_description for n, s in slaves.items()})
    else:
        wiring = resolve_wiring(scenario, {n: s.model_description for n, s in slaves.items()})
    for name in wiring.order:
        slaves[name].select_ports(wiring.inputs[name], wiring.outputs[name])
    scheme = make_scheme({n: slaves[n] for n in wiring.order}, wiring, scenario.coupling)
    return Prepared(slaves, wiring, scheme)


def run_scenario(scenario: Scenario, observers: list[Observer] = (), checked: dict[str, Path] | None = None
                 ) -> RunSummary:
    """Run a validated scenario; raises a RailcosimError subclass on any failure after telling the observers,
    and interrupts.RunInterrupted (a KeyboardInterrupt) when a stop signal arrived. ``checked`` as for prepare."""
    with interrupts.deferred_signals():
        return _run(scenario, observers, checked)


def _run(scenario: Scenario, observers: list[Observer], checked: dict[str, Path] | None) -> RunSummary:
    wall0 = time.perf_counter()
    slaves: dict[str, FmuSlave] = {}
    started: list[Observer] = []
    t_ns = scenario.start_ns
    failed = False

    def log(level: str, text: str) -> None:
        for o in started:
            o.on_log(t_ns, level, text)

    def abandon(message: str) -> None:
        """The watchdog's last act (its thread; the main thread is stuck in an FMU call)."""
        log("fatal", message)
        for o in started:
            with contextlib.suppress(Exception):
                o.close()
        fmu_archive.remove_session()

    try:
        wiring, scheme = (ready := prepare(scenario, slaves, checked)).wiring, ready.scheme
        interrupts.check()
        t0_ns = time.time_ns() // 1_000_000 * 1_000_000 if scenario.log.t0 == "wallclock" else 0
        info = _run_info(scenario, slaves, wiring, scheme, t0_ns)
        for o in observers:
            o.on_start(info)
            started.append(o)
        def on_iteration(t, k, norm, ratio):
            for o in started:
                o.on_iteration(t_ns, k, norm, ratio)

        scheme.on_iteration = on_iteration if started else None
        log("info", f"start: scenario {scenario.name}, {scenario.n_steps} steps of {scenario.step_ns * 1e-9:g} s, "
                    f"{scenario.coupling.algorithm}/{scenario.coupling.acceleration}")
        for name in wiring.order:
            slaves[name].instantiate(scenario.start_ns * 1e-9)
            interrupts.check()
        _initialize(slaves, wiring, scheme.Y)
        for name in wiring.order:
            scheme.inputs[name] = scheme.Y[wiring.gather[name]]

        def values():
            return {n: (scheme.inputs[n], scheme.outputs_of(n)) for n in wiring.order}

        for o in started:
            o.on_step(t_ns, values(), None)
        interrupts.check()
        cut = wiring.backward_sources()
        peaks_lo, peaks_hi = scheme.Y[cut].copy(), scheme.Y[cut].copy()
        total_iter = max_iter = nonconverged = steps = 0
        terminated = None
        h = scenario.step_ns * 1e-9
        watchdog = contextlib.nullcontext() if not scenario.step_timeout_s else CallWatchdog(
            scenario.step_timeout_s, lambda: FmuSlave.current_call, abandon,
            lambda: f" in the step from t = {t_ns * 1e-9:.6f} s")
        with watchdog:
            for n in range(scenario.n_steps):
                t_ns = scenario.start_ns + n * scenario.step_ns
                try:
                    report = scheme.step(t_ns * 1e-9, h)
                except SimulationTerminated as exc:
                    terminated = exc
                    break
                t_ns = scenario.start_ns + (n + 1) * scenario.step_ns
                steps += 1
                total_iter += report.iterations
                max_iter = max(max_iter, report.iterations)
                if not report.converged:
                    nonconverged += 1
                    log("warning", f"coupling not converged at t={t_ns * 1e-9:.6f} s after {report.iterations} "
                                   f"iterations (residual/tolerance {report.residual_max_ratio:.3g}); step accepted")
                np.minimum(peaks_lo, scheme.Y[cut], out=peaks_lo)
                np.maximum(peaks_hi, scheme.Y[cut], out=peaks_hi)
                if started:
                    point = values()  # observers see, never change, the values
                    for o in started:
                        o.on_step(t_ns, point, report)
                interrupts.check()  # a communication point: no FMU call in progress
        if terminated is not None:
            log("info", f"terminated: {terminated}; the run ends at t={t_ns * 1e-9:.9g} s")
        names = [wiring.output_label(i) for i in cut]
        summary = RunSummary(
            wall_seconds=time.perf_counter() - wall0, steps=steps, total_iterations=total_iter,
            max_iterations=max_iter, seconds_inside_fmus=sum(s.seconds_inside for s in slaves.values()),
            peak_outputs={f"{k} min": float(lo) for k, lo in zip(names, peaks_lo)}
            | {f"{k} max": float(hi) for k, hi in zip(names, peaks_hi)},
            nonconverged_steps=nonconverged, terminated_by=terminated.instance if terminated else None,
            end_ns=t_ns)
        log("info", f"end: {summary.steps} steps, {summary.total_iterations} iterations, "
                    f"{summary.wall_seconds:.2f} s wall")
        for o in started:
            o.on_end(summary)
        return summary
    except KeyboardInterrupt as exc:
        failed = True
        log("error", f"interrupted at t={t_ns * 1e-9:.6f} s{f' ({exc})' if str(exc) else ''}")
        raise
    except RailcosimError as exc:
        failed = True
        log("error", f"failed at t={t_ns * 1e-9:.6f} s: {exc}")
        raise
    except Exception as exc:
        failed = True
        log("fatal", f"internal error at t={t_ns * 1e-9:.6f} s: {type(exc).__name__}: {exc}")
        raise
    finally:
        for s in slaves.values():
            s.close()
        close_errors = []
        for o in started:
            try:
                o.close()
            except RailcosimError as exc:  # e.g. the log cannot be finished: every observer is still closed
                close_errors.append(exc)
        if close_errors and not failed:
            raise close_errors[0]

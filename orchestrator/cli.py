"""The railcosim command line. User mistakes print a message and exit 2; internal faults show a traceback.

Exit codes: 0 success, 1 internal fault, 2 scenario/input/output problem, 3 coupling did not
converge, 4 an FMU failed (an error status, non-finite outputs, a call over simulation.step_timeout),
5 verification above tolerance, 128 + signal number when stopped by a signal: 130 SIGINT (Ctrl-C),
143 SIGTERM, 129 SIGHUP (docs/reliability.md).
"""
from __future__ import annotations

import argparse
import contextlib
import os
import signal
import sys
import warnings
from contextlib import contextmanager
from pathlib import Path

from orchestrator import interrupts
from orchestrator.errors import (
    CouplingError,
    FmuError,
    InputWarning,
    OutputError,
    RailcosimError,
    ScenarioError,
)
from orchestrator.interrupts import RunInterrupted

EXIT_CODES = ((ScenarioError, 2), (OutputError, 2), (CouplingError, 3), (FmuError, 4))


def add_scenario_overrides(p: argparse.ArgumentParser) -> None:
    p.add_argument("scenario", nargs="?", help="scenario TOML file or SSP archive (.ssp) (default: the shipped "
                                               "default scenario)")
    p.add_argument("--stop-time", type=float, help="override simulation.stop_time (s)")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="override any scenario key, e.g. coupling.algorithm=jacobi or "
                        "fmus.vehicle.parameters.speed_m_per_s=33.3 (repeatable)")
    p.add_argument("--track", metavar="NAME|PATH", help="replace the track FMU by a built-in name or a .fmu path")


def _load_args(args, out=None) -> dict:
    return {"overrides": args.set, "track": args.track, "stop_time": args.stop_time, "out": out}


@contextmanager
def open_from_args(args, out=None):
    """The scenario named by the arguments of add_scenario_overrides, structure checked, for a ``with`` block
    (an SSP stays unpacked until the block exits)."""
    from orchestrator.scenario import open_scenario

    with open_scenario(args.scenario, **_load_args(args, out)) as scenario:
        yield scenario


@contextmanager
def validated_from_args(args, out=None):
    """Like open_from_args, with every check of every phase done at once (orchestrator.validation)."""
    from orchestrator.validation import open_validated

    with open_validated(args.scenario, **_load_args(args, out)) as checked:
        yield checked


def cmd_run(args) -> int:
    args.set = list(args.set) + (["log.overwrite=true"] if args.force else [])
    with validated_from_args(args, out=args.out) as checked:
        return _run(checked.scenario, progress=not args.no_progress, checked=checked.paths)


def _run(scenario, progress: bool, checked=None) -> int:
    from orchestrator.execution import default_log_path, run_scenario
    from orchestrator.observers import ProgressObserver

    observers = []
    mcap = None
    if scenario.log.enabled:  # the log's modules (MCAP, foxglove, the scene) are imported only for a log
        from orchestrator.mcap_log import McapObserver
        from railway.scene import scene_observers

        mcap = McapObserver(default_log_path(scenario), scenario.log.flush_every_steps, scenario.log.iterations,
                            overwrite=scenario.log.overwrite)
        mcap.open()  # now, before the FMUs load: a log path that cannot be written fails at once
        observers += [mcap, *scene_observers(mcap, scenario)]  # the 3D scene rides on the same writer
    if progress:
        observers.append(ProgressObserver())
    try:
        s = run_scenario(scenario, observers, checked)
    except BaseException:
        if mcap is not None:
            with contextlib.suppress(RailcosimError):
                mcap.close()  # idempotent; the run closed it already unless it failed before starting
            if mcap.started and mcap.path.is_file():
                _report(f"partial log written to {mcap.path}")
        raise
    if s.terminated_by:
        print(f"FMU instance '{s.terminated_by}' ended the simulation at t={s.end_ns * 1e-9:.9g} s")
    print(f"run finished: {s.steps} steps of {scenario.step_ns * 1e-9:g} s in {s.wall_seconds:.2f} s wall "
          f"({s.seconds_inside_fmus:.2f} s inside FMUs); iterations total {s.total_iterations}, "
          f"mean {s.total_iterations / max(s.steps, 1):.2f}, max {s.max_iterations}")
    if s.nonconverged_steps:
        print(f"warning: {s.nonconverged_steps} steps accepted without convergence")
    for key, value in s.peak_outputs.items():
        print(f"  {key}: {value:.6g}")
    print(f"log: {mcap.path}" if mcap else "log: disabled (log.enabled = false)")
    return 0


def cmd_validate(args) -> int:
    """Every check `run` makes before it instantiates an FMU (orchestrator.validation)."""
    with validated_from_args(args) as checked:
        return _validate(checked)


def _validate(checked) -> int:
    scenario = checked.scenario
    print(f"{scenario.file}: valid: {len(scenario.fmus)} FMUs, {len(checked.wiring.connections)} connections, "
          f"{scenario.n_steps} steps of {scenario.step_ns * 1e-9:g} s, {scenario.coupling.algorithm}/"
          f"{scenario.coupling.acceleration}")
    return 0


def cmd_export_ssp(args) -> int:
    from orchestrator.ssp import export_ssp

    with open_from_args(args) as scenario:
        out = Path(args.out) if args.out else Path.cwd() / f"{scenario.name}.ssp"
        s = export_ssp(scenario, out)
    print(f"SSP written to {s.path}: {s.components} components, {s.connections} connections, "
          f"{s.parameters} parameters, {s.files} packed parameter files")
    return 0


def cmd_build(args) -> int:
    from fmus.build import FMU_SPECS, ensure_built, structured
    from fmus.host_loader import build_environment, describe_binary

    names = args.names or list(FMU_SPECS)
    unknown = [n for n in names if n not in FMU_SPECS]
    if unknown:
        raise ScenarioError([f"unknown FMU {n!r}; built-in FMUs: {', '.join(FMU_SPECS)}" for n in unknown])
    structure = {} if args.wheels is None else {"wheels": args.wheels}
    specs, problems = [], []
    for name in names:
        try:
            specs.append(structured(name, structure))
        except ValueError as exc:
            problems.append(f"--wheels: {exc}")
    if problems:
        raise ScenarioError(problems)
    env = build_environment()
    for name, (path, rebuilt) in ensure_built(specs, force=args.force).items():
        print(f"{name}: {path} ({'built' if rebuilt else 'up to date'}; linux64: {describe_binary(path, env)})")
    return 0


def cmd_inspect(args) -> int:
    from orchestrator.log_reader import inspect_log

    print(inspect_log(Path(args.log)))
    return 0


def cmd_recover(args) -> int:
    from orchestrator.log_recovery import recover

    log = Path(args.log)
    out = Path(args.out) if args.out else log.with_name(f"{log.stem}.recovered.mcap")
    scan = recover(log, out, overwrite=args.force)
    print(f"{log}: {scan.describe()}")
    print(f"recovered {scan.messages} messages on {len(scan.counts)} topics into {out} (complete and indexed)")
    return 0


def cmd_sweep(args) -> int:
    from orchestrator.sweep import load_sweep, run_sweep
    from railway.scene import scene_observers

    sweep = load_sweep(args.sweep_file, out=args.out)
    print(f"sweep {sweep.file}: {len(sweep.cases)} cases -> {sweep.out}")
    df, csv, parquet = run_sweep(sweep, scheduler=args.scheduler, workers=args.workers, progress=not args.no_progress,
                                 log_extras=scene_observers, force=args.force)
    failed = df[df.status != "ok"]
    peaks = [c for c in df.columns if c.endswith(("_min", "_max", "_range"))][:3]
    cols = [c for c in ("case", "status", *peaks, "iterations_mean", "wall_s") if c in df.columns]
    print(df[cols].to_string(index=False, float_format=lambda v: f"{v:.6g}"))
    for _, row in failed.iterrows():
        print(f"FAILED {row['case']}: {row['error']}")
    print(f"summary: {csv} and {parquet}; {len(df) - len(failed)} ok, {len(failed)} failed")
    return 0 if failed.empty else 1


def cmd_plot(args) -> int:
    from orchestrator.log_reader import plot_signals

    out = plot_signals(Path(args.log), args.signals, Path(args.out) if args.out else None)
    print(f"plot written to {out}")
    return 0


# Subcommands whose implementation lives with its physics: (name, module, add-arguments, run, help)
FEATURE_COMMANDS = (
    ("crack", "contact_model.crack.cli", "add_arguments", "run",
     "Part I: quasi-static rolling over the cracked rail: dz(x), K_I(x), K_II(x)"),
    ("contact", "contact_model.cli", "add_arguments", "run", "Hertz contact data and creep-force curves"),
    ("modes vehicle", "fmus.vehicle.cli", "add_arguments", "run",
     "natural frequencies and mode shapes of a vehicle model"),
    ("receptance", "fmus.track.cli", "add_receptance_arguments", "run_receptance",
     "point receptance, static stiffness and resonances of a track model"),
    ("fit-lumped", "fmus.track.cli", "add_fit_arguments", "run_fit",
     "fit a lumped track (lumped_modal, or lumped_periodic) to the receptance of another track model"),
    ("verify", "railway.cli", "add_verify_arguments", "run_verify",
     "compare the co-simulation with the monolithic reference solution of the built-in models"),
    ("reproduce", "railway.cli", "add_reproduce_arguments", "run_reproduce",
     "reproduce the source paper's study: Part I, dynamic runs over the crack, figures and report"),
    ("layout", "railway.cli", "add_layout_arguments", "run_layout",
     "write the Foxglove layout for replaying railcosim MCAP logs"),
)


def _add_feature_commands(sub) -> None:
    import importlib
    import importlib.util

    groups = {}
    for name, module_name, add, run, text in FEATURE_COMMANDS:
        if importlib.util.find_spec(module_name) is None:
            continue  # that part of the product is not installed in this tree
        module = importlib.import_module(module_name)
        parent, _, child = name.partition(" ")
        if child:  # "modes vehicle": a command group with sub-commands
            if parent not in groups:
                groups[parent] = sub.add_parser(parent, help=text).add_subparsers(dest=f"{parent}_of", required=True)
            p = groups[parent].add_parser(child, help=text)
        else:
            p = sub.add_parser(name, help=text)
        getattr(module, add)(p)
        p.set_defaults(func=getattr(module, run))


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="railcosim", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command")

    p = sub.add_parser("run", help="run a scenario (default: the shipped default scenario) and log it to MCAP")
    add_scenario_overrides(p)
    p.add_argument("--out", help="MCAP file or folder (overrides log.path)")
    p.add_argument("--force", action="store_true", help="replace an existing log file (log.overwrite = true)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(func=cmd_run)

    p = sub.add_parser("validate", help="check a scenario against its FMUs without running it")
    add_scenario_overrides(p)
    p.set_defaults(func=cmd_validate)

    p = sub.add_parser("export-ssp", help="write a scenario as an SSP 1.0 archive (SystemStructure.ssd, parameter "
                                          "sets, the FMUs) that other SSP tools open")
    add_scenario_overrides(p)
    p.add_argument("--out", metavar="FILE.ssp", help="the archive (default: <scenario name>.ssp here)")
    p.set_defaults(func=cmd_export_ssp)

    p = sub.add_parser("build", help="build the built-in FMUs into fmus/build/ (only stale ones unless --force)")
    p.add_argument("names", nargs="*", help="FMU names (default: all)")
    p.add_argument("--force", action="store_true")
    p.add_argument("--wheels", type=int, help="build for this many wheels (structural parameter; files "
                                              "fmus/build/<name>_<N>wheels.fmu unless N is the FMU's default)")
    p.set_defaults(func=cmd_build)


    p = sub.add_parser("inspect", help="print topics, message counts, time range and metadata of an MCAP log "
                                       "(an unfinished one up to its last complete chunk)")
    p.add_argument("log")
    p.set_defaults(func=cmd_inspect)

    p = sub.add_parser("recover", help="rewrite an unfinished MCAP log (a killed run) as a complete, indexed file")
    p.add_argument("log")
    p.add_argument("--out", metavar="FIXED.mcap", help="the new file (default: LOG with .recovered.mcap)")
    p.add_argument("--force", action="store_true", help="replace an existing output file")
    p.set_defaults(func=cmd_recover)

    p = sub.add_parser("plot", help="plot signals of an MCAP log, e.g. wheel_rail.wheel[1].Fz")
    p.add_argument("log")
    p.add_argument("signals", nargs="+", help="INSTANCE.VARIABLE (FMI name) or /topic.field")
    p.add_argument("--out", help="PNG file (default: next to the log)")
    p.set_defaults(func=cmd_plot)

    p = sub.add_parser("sweep", help="run a grid of scenarios on Dask: one MCAP per case and a summary table")
    p.add_argument("sweep_file", metavar="SWEEP_FILE", help="sweep TOML (grid, choices, cases: see docs/reproduction.md)")
    p.add_argument("--out", metavar="DIR", help="output folder (default: the file's 'out' or sweep_<name>)")
    p.add_argument("--scheduler", metavar="ADDRESS", help="Dask scheduler address of an existing cluster")
    p.add_argument("--workers", type=int, help="local Dask workers (default: one per core)")
    p.add_argument("--force", action="store_true", help="replace case logs left by an earlier run in the same folder")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(func=cmd_sweep)

    _add_feature_commands(sub)
    return parser


def _stop(signum, frame):
    """A stop signal outside a run (no FMU call can be in progress): raise RunInterrupted, once; a later
    signal while that stop (or a run's deferred one) is under way only says so, since raising again could
    escape the code that is reporting the first. During a run orchestrator.interrupts defers signals to
    the next communication point instead."""
    if not interrupts.request_stop(signum):
        interrupts.notice_repeat(signum)
        return
    raise RunInterrupted(signum)


def _detach_streams() -> None:
    """Point stdout and stderr at /dev/null: the terminal is gone (SIGHUP), and a failing flush would
    otherwise become a traceback or Python's exit code 120 at shutdown."""
    devnull = os.open(os.devnull, os.O_WRONLY)
    os.dup2(devnull, 1)
    os.dup2(devnull, 2)


def _report(text: str) -> None:
    """Print to stderr, detaching the streams if the terminal is gone."""
    try:
        print(text, file=sys.stderr, flush=True)
    except OSError:
        _detach_streams()


@contextmanager
def _input_warnings_as_lines():
    """Input warnings print as one line for the user; other warnings as Python shows them."""
    with warnings.catch_warnings():
        show_other = warnings.showwarning

        def show(message, category, filename, lineno, file=None, line=None):
            if issubclass(category, InputWarning):
                print(f"railcosim: warning: {message}", file=sys.stderr)
            else:
                show_other(message, category, filename, lineno, file, line)

        warnings.showwarning = show
        yield



def main(argv: list[str] | None = None) -> int:
    """Run a command; returns its exit code. Called without ``argv`` it is the program: once the command has
    returned (its log closed, its FMUs freed), further stop signals are blocked until the process exits with
    that code; otherwise one arriving while the interpreter shuts down (which resets the handlers) would kill
    it by the default action. Called with ``argv`` (tests, scripts) it restores the previous handlers."""
    # the models use small dense matrices: BLAS threads only add contention (set before numpy loads)
    os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.command is None:
        parser.print_help()
        return 2
    interrupts.reset()
    previous = {signum: signal.getsignal(signum) for signum in interrupts.STOP_SIGNALS}
    for signum, handler in previous.items():
        if handler is not signal.SIG_IGN:  # nohup: stay ignored
            signal.signal(signum, _stop)
    try:
        with _input_warnings_as_lines():
            return args.func(args)
    except BrokenPipeError:  # the reader of our output went away (e.g. `| head`)
        _detach_streams()
        return 128 + signal.SIGPIPE
    except RunInterrupted as exc:
        _report(f"railcosim {args.command}: interrupted ({exc})")
        return exc.exit_code
    except KeyboardInterrupt:
        _report(f"railcosim {args.command}: interrupted")
        return 130
    except (RailcosimError, FileNotFoundError, ValueError) as exc:
        code = next((c for cls, c in EXIT_CODES if isinstance(exc, cls)), 2)
        _report(f"railcosim {args.command}: error: {exc}")
        return code
    finally:
        if argv is None:
            signal.pthread_sigmask(signal.SIG_BLOCK, set(previous))
        else:
            for signum, handler in previous.items():
                signal.signal(signum, handler if handler is not None else signal.SIG_DFL)
        try:
            sys.stdout.flush()
        except OSError:
            _detach_streams()


if __name__ == "__main__":
    sys.exit(main())

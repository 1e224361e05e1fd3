"""Observers of a run: they see events, never drive it (libcosim's observer idea).

Events, in order: ``on_start(info)``; ``on_step(t_ns, values, report)`` at the initial point
(report None) and after every accepted macro step; ``on_iteration(t_ns, k, norm, ratio)`` for
every coupling iteration (implicit scheme only); ``on_log(t_ns, level, text)`` at any time;
``on_end(summary)`` or nothing if the run failed; ``close()`` always, last.
``values`` maps instance name -> (inputs as set, outputs) arrays, ordered as in RunInfo.ports.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from orchestrator.coupling import StepReport


@dataclass
class PortInfo:
    """Name, description, unit and FMI type of an FMU variable the master reads or sets (values are
    float64 in every event; Booleans 0/1)."""

    name: str
    description: str
    unit: str
    type: str = "Real"


@dataclass
class InstanceInfo:
    name: str
    path: str
    guid: str
    sha256: str
    model_name: str
    generation_tool: str
    can_get_set_state: bool
    model_description_xml: bytes
    inputs: list[PortInfo]
    outputs: list[PortInfo]


@dataclass
class RunInfo:
    scenario_name: str
    scenario_file: str
    scenario_text: str
    t0_ns: int
    start_ns: int
    stop_ns: int
    step_ns: int
    algorithm: str
    acceleration: str
    instances: dict[str, InstanceInfo]
    versions: dict[str, str]
    connections: list[tuple[str, str, str, str]] = field(default_factory=list)  # (source, output, target, input)
    # (target, input) -> orchestrator.coupling SAME | ITERATE | PREVIOUS: how the input set relates to its
    # source output at a communication point, so that a log need not repeat inputs that copy an output
    input_timing: dict[tuple[str, str], str] = field(default_factory=dict)
    log_every: int = 1  # observers that write a log sample every log_every-th accepted step (log.every)


@dataclass
class RunSummary:
    wall_seconds: float
    steps: int
    total_iterations: int
    max_iterations: int
    seconds_inside_fmus: float
    log_path: str | None = None
    peak_outputs: dict[str, float] = field(default_factory=dict)
    nonconverged_steps: int = 0
    terminated_by: str | None = None  # instance that ended the run early (fmi2Terminated), if any
    end_ns: int | None = None  # simulation time reached


class Observer:
    """No-op base; override the events of interest."""

    def on_start(self, info: RunInfo) -> None: ...
    def on_step(self, t_ns: int, values: dict[str, tuple[np.ndarray, np.ndarray]], report: StepReport | None) -> None: ...
    def on_iteration(self, t_ns: int, k: int, norm: float, ratio: float) -> None: ...
    def on_log(self, t_ns: int, level: str, text: str) -> None: ...
    def on_end(self, summary: RunSummary) -> None: ...
    def close(self) -> None: ...


class MemoryObserver(Observer):
    """Keeps every accepted step in memory: ``times_ns``, ``series[instance][port] -> array``, reports."""

    def __init__(self):
        self.times_ns: list[int] = []
        self._rows: dict[str, list[np.ndarray]] = {}
        self.reports: list[StepReport] = []
        self.logs: list[tuple[int, str, str]] = []
        self.info: RunInfo | None = None
        self.summary: RunSummary | None = None

    def on_start(self, info):
        self.info = info

    def on_step(self, t_ns, values, report):
        self.times_ns.append(t_ns)
        for name, (u, y) in values.items():
            self._rows.setdefault(name, []).append(np.concatenate([u, y]))
        if report is not None:
            self.reports.append(report)

    def on_log(self, t_ns, level, text):
        self.logs.append((t_ns, level, text))

    def on_end(self, summary):
        self.summary = summary

    @property
    def times(self) -> np.ndarray:
        return np.array(self.times_ns) * 1e-9

    def series(self, instance: str, port: str) -> np.ndarray:
        """Time history of an input or output of an instance (inputs first, as set)."""
        inst = self.info.instances[instance]
        names = [p.name for p in inst.inputs] + [p.name for p in inst.outputs]
        if port not in names:
            raise KeyError(f"instance {instance} has no logged port {port}; ports: {', '.join(names)}")
        return np.array([row[names.index(port)] for row in self._rows[instance]])


class ProgressObserver(Observer):
    """A tqdm progress bar over the macro steps: simulated time, speed, iterations per step."""

    def __init__(self, refresh_every_steps: int = 50):
        self.refresh_every_steps = refresh_every_steps
        self._bar = None
        self._iters = 0
        self._count = 0

    def on_start(self, info):
        from tqdm import tqdm

        self._bar = tqdm(total=(info.stop_ns - info.start_ns) // info.step_ns, unit="step", dynamic_ncols=True,
                         desc=info.scenario_name, leave=True)

    def on_step(self, t_ns, values, report):
        if report is None or self._bar is None:
            return
        self._iters += report.iterations
        self._count += 1
        if self._count % self.refresh_every_steps == 0:
            try:
                self._bar.update(self.refresh_every_steps)
                self._bar.set_postfix_str(f"t={t_ns * 1e-9:.4f} s, {self._iters / self._count:.2f} it/step")
            except OSError:  # the terminal went away (SIGHUP): a progress bar never stops a run
                self._bar = None

    def close(self):
        bar, self._bar = self._bar, None
        if bar is not None:
            try:
                bar.update(self._count % self.refresh_every_steps)
                bar.close()
            except OSError:
                pass

"""MCAP logging of a run for Foxglove, written with foxglove-sdk's writer.

Conventions (docs/logging.md): log_time = publish_time = T0 + simulation time (ns), T0 in the
``run`` metadata (0 by default, so a viewer shows simulation time). Each value is logged once,
where it is produced, at every ``log.every``-th accepted step and at the initial and last points:

- ``/cosim/fmu/<instance>/outputs``: one flat typed protobuf record per point with every output
  (orchestrator.flat_record); field names are the FMI names sanitised, with the unit appended
  (``wheel[1].Fz`` [N] -> ``wheel_1_Fz_N``).
- ``/cosim/coupling``: per point, the step's iterations, convergence, final residual, relaxation, the
  running count of non-converged steps, optionally the residuals of its earlier iterations, and the
  values the master set on inputs that are not a same-point copy of an output (implicit coupling:
  the accepted iterate of each cut variable, once per source output).
- ``/cosim/fmu/<instance>/inputs``: only for inputs whose timing the master did not state.
- ``/cosim/log`` (foxglove.Log) and ``/cosim/log/history`` (JSON: every line so far, so that a
  viewer shows the run's whole log after a seek).

Metadata ``run``, ``fmu/<instance>``, ``fields/<topic>`` (field -> FMI name [unit] description) and
``wiring`` (input -> its source and timing, from which every input can be rebuilt); attachments:
the scenario file (of an SSP, its SystemStructure.ssd) and each modelDescription.xml. Chunks are flushed every few hundred steps so a
killed run leaves a readable file up to the last flush; close() finishes the file.

Files: ``open_exclusive`` creates the file with O_EXCL and holds an flock on it while it is
written, so a second run writing the same path gets a clear error instead of mixing two runs in
one file, and an existing file is replaced only with ``overwrite`` (``--force``,
``log.overwrite = true``) and never while another run holds it. A write failure (disk full) is
noticed at the failing write and stops the run at the next step with OutputError naming the path.
"""
from __future__ import annotations

import errno
import fcntl
import io
import json
import os
import re
import stat
import time
from pathlib import Path

import numpy as np

from orchestrator.coupling import SAME, StepReport
from orchestrator.errors import OutputError
from orchestrator.flat_record import Field, FlatRecord
from orchestrator.observers import Observer, PortInfo, RunInfo, RunSummary

LEVELS = ("debug", "info", "warning", "error", "fatal")
HISTORY_LINES = 1000  # /cosim/log/history keeps the first and the latest lines up to this many
BATCH_STEPS = 100  # records encoded and written together (at most flush_every_steps)


def sanitize(name: str) -> str:
    """FMI name -> lowercase-safe field/topic token: wheel[1].Fz -> wheel_1_Fz."""
    return re.sub(r"_+", "_", re.sub(r"[^0-9A-Za-z]+", "_", name)).strip("_")


def unit_suffix(unit: str) -> str:
    """'m/s' -> '_m_per_s', 'N' -> '_N', '' or '1' -> '' (dimensionless)."""
    token = sanitize(unit.replace("/", "_per_")) if unit not in ("", "1") else ""
    return f"_{token}" if token else ""


def field_names(ports: list[PortInfo]) -> list[str]:
    """Unique protobuf field names of ports: sanitised FMI name plus unit (``wheel_1_Fz_N``)."""
    out, seen = [], set()
    for p in ports:
        base = sanitize(p.name + unit_suffix(p.unit)) or "value"
        base = base if not base[0].isdigit() else f"v_{base}"
        name, k = base, 2
        while name in seen:
            name, k = f"{base}_{k}", k + 1
        seen.add(name)
        out.append(name)
    return out


def instance_topic(instance: str, kind: str) -> str:
    return f"/cosim/fmu/{sanitize(instance).lower()}/{kind}"


def _port_text(p: PortInfo) -> str:
    return f"{p.name} [{p.unit}] {p.description}".strip()


COUPLING_PORTS = [PortInfo("iterations", "coupling iterations in the step", "1", "Integer"),
                  PortInfo("converged", "1 if the step converged", "1", "Boolean"),
                  PortInfo("residual_norm", "2-norm of the last coupling residual (cut variables' units)", "", "Real"),
                  PortInfo("residual_ratio", "largest |residual|/tolerance", "1", "Real"),
                  PortInfo("relaxation", "last relaxation factor", "1", "Real"),
                  PortInfo("nonconverged_steps", "steps accepted without convergence so far", "1", "Integer")]
HISTORY_FIELDS = ("earlier_residual_norm", "earlier_residual_ratio")  # the step's iterations before the last


def split_inputs(info: RunInfo) -> tuple[dict[tuple[str, str], tuple[str, int]], dict[str, list[int]]]:
    """Which inputs the log must carry. ``coupled``: source output -> (target instance, input index) of
    the first input fed by it whose value is not the same-point output (ITERATE, PREVIOUS): logged once,
    in /cosim/coupling. ``untimed``: instance -> indices of inputs with no stated timing: logged on the
    instance's inputs topic. Inputs with timing SAME are not logged at all."""
    sources = {(dst, inp): (src, out) for src, out, dst, inp in info.connections}
    coupled: dict[tuple[str, str], tuple[str, int]] = {}
    untimed: dict[str, list[int]] = {}
    for name, inst in info.instances.items():
        for k, p in enumerate(inst.inputs):
            timing = info.input_timing.get((name, p.name))
            if timing is None or (name, p.name) not in sources:
                untimed.setdefault(name, []).append(k)
            elif timing != SAME:
                coupled.setdefault(sources[(name, p.name)], (name, k))
    return coupled, untimed


def _coupling_port(info: RunInfo, src: str, out: str) -> PortInfo:
    """The /cosim/coupling field of the value set on the inputs fed by ``src.out`` (its unit and type)."""
    port = next((p for p in info.instances[src].outputs if p.name == out), PortInfo(out, "", ""))
    timings = sorted({info.input_timing[(d, i)] for s, o, d, i in info.connections if (s, o) == (src, out)
                      and (d, i) in info.input_timing} - {SAME})
    return PortInfo(f"{src}.{out}", f"value set on the inputs fed by {src}.{out} ({', '.join(timings)})", port.unit,
                    port.type)


class RecordChannel:
    """One flat-record channel. Records are collected ``batch`` at a time and then encoded together and
    written (``write``), so that the stepping loop only copies values; the observer writes what is
    pending before every flush and at close."""

    def __init__(self, ctx, topic: str, full_name: str, ports: list[PortInfo], repeated=(), batch: int = 100):
        import foxglove

        self.names = field_names(ports)
        self.record = FlatRecord(full_name, [Field(n, p.type if p.type in ("Integer", "Boolean") else "Real")
                                             for n, p in zip(self.names, ports)], repeated)
        self.topic, self.ports = topic, ports
        self.channel = foxglove.Channel(topic, schema=foxglove.Schema(name=full_name, encoding="protobuf",
                                                                      data=self.record.schema_data()),
                                        message_encoding="protobuf", context=ctx)
        base = getattr(self.channel, "base", None)  # the SDK's native channel: bytes in, no Python checks
        self._log = base.log if base is not None else (lambda data, lt, sink: self.channel.log(data, log_time=lt))
        self._rows = np.empty((max(batch, 1), len(ports)))
        self._times: list[int] = []
        self._series: list[list] = []

    def add(self, values, log_time: int, series: list | None = None) -> None:
        """Queue one record (values in field order; the repeated fields' arrays in ``series``)."""
        self._rows[len(self._times)] = values
        self._times.append(log_time)
        self._series.append(series or [])
        if len(self._times) == len(self._rows):
            self.write()

    def write(self) -> None:
        """Encode and log every queued record."""
        if self._times:
            log = self._log
            for data, lt in zip(self.record.encode_many(self._rows[:len(self._times)], self._series), self._times):
                log(data, lt, None)
            self._times, self._series = [], []

    def field_metadata(self) -> dict[str, str]:
        return {n: _port_text(p) for n, p in zip(self.names, self.ports)}


OVERWRITE_HINT = "pass --force (or set log.overwrite = true) to replace it"


def log_target_problems(path: Path, overwrite: bool) -> list[str]:
    """What would stop ``open_exclusive(path, overwrite)``, found without creating anything."""
    path = Path(path)
    if path.is_dir():
        return [f"{path} is a folder; give a folder without the .mcap suffix or a .mcap file name"]
    if path.exists() or path.is_symlink():
        if not path.is_file():
            return [f"{path} exists and is not a regular file"]
        if not overwrite:
            return [f"{path} exists; {OVERWRITE_HINT}"]
        if _locked_by_another(path):
            return [f"{path} is being written by another railcosim run"]
        return []
    folder = path.parent
    while not folder.exists():
        folder = folder.parent
    if not folder.is_dir():
        return [f"{folder} is not a folder, so {path} cannot be created there"]
    if not os.access(folder, os.W_OK | os.X_OK):
        return [f"the folder {folder} is not writable"]
    return []


def _locked_by_another(path: Path) -> bool:
    try:
        fd = os.open(path, os.O_RDONLY)
    except OSError:
        return False
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        return False
    except BlockingIOError:
        return True
    except OSError:
        return False  # no locking on this file system
    finally:
        os.close(fd)


class _Sink(io.RawIOBase):
    """The log file as the writer sees it: remembers the first write failure (e.g. ENOSPC)."""

    def __init__(self, fh, path: Path):
        self._fh, self.path = fh, path
        self.error: OSError | None = None

    def writable(self):
        return True

    def seekable(self):
        return True

    def write(self, b):
        try:
            return self._fh.write(b)
        except OSError as exc:
            self.error = self.error or exc
            raise

    def seek(self, offset, whence=0):
        return self._fh.seek(offset, whence)

    def tell(self):
        return self._fh.tell()

    def flush(self):
        try:
            self._fh.flush()
        except OSError as exc:
            self.error = self.error or exc
            raise

    def close(self):
        try:
            super().close()  # flushes through self.flush()
        except OSError:
            pass  # already recorded in self.error
        finally:
            self._fh.close()


def open_exclusive(path: Path, overwrite: bool = False):
    """Create ``path`` for writing, exclusively: raises OutputError (naming the path) if it exists and
    ``overwrite`` is false, if another run holds it, or if it cannot be created. The returned unbuffered
    binary file holds an flock on the file until it is closed."""
    path = Path(path)
    problems = log_target_problems(path, overwrite)
    if problems:
        raise OutputError(problems[0])
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        if overwrite and path.is_file():
            path.unlink()
        fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o644)
    except FileExistsError:
        raise OutputError(f"{path} was just created by another process; {OVERWRITE_HINT}") from None
    except OSError as exc:
        raise OutputError(f"cannot create {path}: {exc.strerror or exc}") from None
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        os.close(fd)
        raise OutputError(f"{path} is being written by another railcosim run") from None
    except OSError as exc:
        if exc.errno not in (errno.ENOLCK, errno.EOPNOTSUPP, errno.EINVAL):
            os.close(fd)
            raise OutputError(f"cannot lock {path}: {exc.strerror or exc}") from None
    if not stat.S_ISREG(os.fstat(fd).st_mode):
        os.close(fd)
        raise OutputError(f"{path} is not a regular file")
    return os.fdopen(fd, "wb", buffering=0)


class McapObserver(Observer):
    """Writes every logged point, the coupling, log lines, the metadata and attachments to one MCAP file.

    ``open()`` creates the file (exclusively, see ``open_exclusive``); the CLI calls it before the FMUs
    load, so a bad log path fails at once; ``on_start`` opens it if nobody did. If the run ends before
    ``on_start``, ``close()`` removes the still empty file again.
    """

    def __init__(self, path: Path, flush_every_steps: int = 500, iterations: bool = True, overwrite: bool = False):
        self.path = Path(path)
        self.flush_every_steps = flush_every_steps
        self.log_iterations = iterations
        self.overwrite = overwrite
        self._writer = None
        self._sink: _Sink | None = None
        self.started = False  # the file holds an MCAP stream (possibly unfinished)
        self._steps = 0
        self._iterations: list[tuple[float, float]] = []
        self._history: list[dict] = []
        self._dropped_lines = 0

    def open(self) -> None:
        """Create the log file now (OutputError naming the path if that is impossible)."""
        if self._sink is None:
            self._sink = _Sink(open_exclusive(self.path, self.overwrite), self.path)

    def _write_failed(self) -> OutputError:
        exc = self._sink.error
        return OutputError(f"writing the log {self.path} failed: {exc.strerror or exc}; the run stops here. "
                           f"The file is readable up to its last complete chunk (railcosim recover {self.path})")

    @property
    def context(self):
        """The run's foxglove.Context (None before on_start): other observers (railway.scene) create
        their channels on it so that their messages go into this observer's MCAP file."""
        return getattr(self, "_ctx", None)

    def on_start(self, info: RunInfo) -> None:
        import foxglove
        from foxglove.channels import LogChannel

        self.open()
        self._ctx = foxglove.Context()
        self._writer = foxglove.open_mcap(self._sink, context=self._ctx)
        self.started = True
        self.t0, self.every, self.stop_ns, self.step_ns = info.t0_ns, max(int(info.log_every), 1), info.stop_ns, info.step_ns
        batch = min(BATCH_STEPS, self.flush_every_steps)
        self._outputs = {name: RecordChannel(self._ctx, instance_topic(name, "outputs"),
                                             f"railcosim.{sanitize(name)}.outputs", inst.outputs, batch=batch)
                         for name, inst in info.instances.items()}
        coupled, untimed = split_inputs(info)
        self._coupled = list(coupled.values())
        self._coupling = RecordChannel(self._ctx, "/cosim/coupling", "railcosim.coupling",
                                       COUPLING_PORTS + [_coupling_port(info, src, out) for src, out in coupled],
                                       HISTORY_FIELDS if self.log_iterations else (), batch=batch)
        self._inputs = {name: (RecordChannel(self._ctx, instance_topic(name, "inputs"),
                                             f"railcosim.{sanitize(name)}.inputs",
                                             [info.instances[name].inputs[k] for k in idx], batch=batch), np.array(idx))
                        for name, idx in untimed.items()}
        self._topics = [*self._outputs.values(), self._coupling, *(t for t, _ in self._inputs.values())]
        self._nonconverged = 0
        self._coupling_values = np.zeros(len(COUPLING_PORTS) + len(self._coupled))
        self._log = LogChannel("/cosim/log", context=self._ctx)
        self._history_channel = foxglove.Channel("/cosim/log/history", schema=foxglove.Schema(
            name="railcosim.log_history", encoding="jsonschema", data=json.dumps(_HISTORY_SCHEMA).encode()),
            message_encoding="json", context=self._ctx)
        self._write_metadata(info)

    def _write_metadata(self, info: RunInfo) -> None:
        w = self._writer
        now = time.time_ns()
        w.write_metadata("run", {
            "scenario": info.scenario_name, "scenario_file": info.scenario_file, "t0_ns": str(info.t0_ns),
            "start_time_s": f"{info.start_ns * 1e-9:.9g}", "stop_time_s": f"{info.stop_ns * 1e-9:.9g}",
            "step_s": f"{info.step_ns * 1e-9:.9g}", "algorithm": info.algorithm, "acceleration": info.acceleration,
            "log_every_steps": str(self.every),
            **{f"version.{k}": v for k, v in info.versions.items()},
        })
        w.write_metadata("wiring", {f"{dst}.{inp}": f"{src}.{out} {info.input_timing.get((dst, inp), 'untimed')}"
                                    for src, out, dst, inp in info.connections})
        for t in self._topics:
            w.write_metadata(f"fields{t.topic}", t.field_metadata())
        name = Path(info.scenario_file).name or "scenario.toml"
        if name.endswith(".ssp"):  # the scenario text of an SSP is its SystemStructure.ssd
            name, media_type = f"{name}/SystemStructure.ssd", "application/x-ssp-definition"
        else:
            media_type = "application/toml"
        w.attach(log_time=info.t0_ns, create_time=now, name=name, media_type=media_type,
                 data=info.scenario_text.encode())
        for name, inst in info.instances.items():
            w.write_metadata(f"fmu/{name}", {"file": inst.path, "guid": inst.guid, "sha256": inst.sha256,
                                             "model_name": inst.model_name, "generation_tool": inst.generation_tool,
                                             "can_get_set_state": str(inst.can_get_set_state).lower()})
            w.attach(log_time=info.t0_ns, create_time=now, name=f"{name}/modelDescription.xml",
                     media_type="application/xml", data=inst.model_description_xml)

    def record_channel(self, topic: str, full_name: str, ports: list[PortInfo], batch: int = BATCH_STEPS) -> RecordChannel:
        """A flat-record channel for another observer writing into this file (railway.scene's display): its
        ``fields<topic>`` metadata is written now, its queued records before every flush and at close."""
        channel = RecordChannel(self._ctx, topic, full_name, ports, batch=min(batch, self.flush_every_steps))
        self._writer.write_metadata(f"fields{topic}", channel.field_metadata())
        self._topics.append(channel)
        return channel

    def logs_step(self, t_ns: int, initial: bool) -> bool:
        """Whether the point at t_ns is logged: the initial point, every ``every``-th step, the last one."""
        return initial or self._steps % self.every == 0 or t_ns + self.step_ns > self.stop_ns

    def on_step(self, t_ns, values, report):
        if report is not None:
            self._steps += 1
            self._nonconverged += not report.converged
        if self.logs_step(t_ns, report is None):
            lt = self.t0 + t_ns
            for name, topic in self._outputs.items():
                topic.add(values[name][1], lt)
            for name, (topic, idx) in self._inputs.items():
                topic.add(values[name][0][idx], lt)
            self._write_coupling(lt, report, [values[dst][0][k] for dst, k in self._coupled])
        self._iterations = []
        if report is not None and self._steps % self.flush_every_steps == 0 and self._sink.error is None:
            self._write_pending()
            try:
                self._writer.flush()
            except RuntimeError:  # the writer's report of the failed write the sink recorded
                if self._sink.error is None:
                    raise
        if self._sink.error is not None:
            raise self._write_failed()

    def _write_pending(self) -> None:
        for topic in self._topics:
            topic.write()

    def _write_coupling(self, lt: int, report, coupled_values) -> None:
        v = self._coupling_values
        if report is None:  # the initial point: initialisation, no coupling step
            v[:6] = (0, 1, 0.0, 0.0, 1.0, self._nonconverged)
        else:
            v[:6] = (report.iterations, report.converged, report.residual_norm, report.residual_max_ratio,
                     report.relaxation, self._nonconverged)
        v[6:] = coupled_values
        earlier = self._iterations[:-1]  # the last iteration's residual is residual_norm / residual_ratio
        history = [[n for n, _ in earlier], [r for _, r in earlier]] if self.log_iterations and earlier else None
        self._coupling.add(v, lt, history)

    def on_iteration(self, t_ns, k, norm, ratio):
        self._iterations.append((norm, ratio))
        self._iteration_step_ns = t_ns

    def on_log(self, t_ns, level, text):
        from foxglove.messages import Log, LogLevel, Timestamp

        if self._writer is None or self._sink.error is not None:
            return
        lt = self.t0 + t_ns
        lvl = {"debug": LogLevel.Debug, "info": LogLevel.Info, "warning": LogLevel.Warning,
               "error": LogLevel.Error, "fatal": LogLevel.Fatal}[level]
        self._log.log(Log(timestamp=Timestamp(sec=lt // 1_000_000_000, nsec=lt % 1_000_000_000), level=lvl,
                          message=text, name="railcosim", file="", line=0), log_time=lt)
        self._history.append({"time_s": round(t_ns * 1e-9, 9), "level": level, "text": text})
        if len(self._history) > HISTORY_LINES:  # keep the first lines (the start) and the latest ones
            del self._history[HISTORY_LINES // 10]
            self._dropped_lines += 1
        self._history_channel.log(json.dumps({"lines": self._history, "lines_left_out": self._dropped_lines}).encode(),
                                  log_time=lt)

    def on_end(self, summary: RunSummary) -> None:
        summary.log_path = str(self.path)

    def _write_failed_step(self) -> None:
        """The iterations of a step that was not accepted (the run failed in it), as a last coupling record."""
        if self._writer is None or not self._iterations:
            return
        n, (norm, ratio) = len(self._iterations), self._iterations[-1]
        report = StepReport(iterations=n, converged=False, residual_norm=norm, residual_max_ratio=ratio,
                            relaxation=float("nan"))
        self._nonconverged += 1
        self._write_coupling(self.t0 + self._iteration_step_ns + self.step_ns, report,
                             [float("nan")] * len(self._coupled))
        self._iterations = []

    def close(self) -> None:
        """Finish the file (summary, footer) and release it; raises OutputError if that write fails."""
        if self._writer is not None and self._sink.error is None:
            self._write_failed_step()
            self._write_pending()
        writer, self._writer = self._writer, None
        sink, self._sink = self._sink, None
        if sink is None:
            return
        failed_before = sink.error is not None
        try:
            if writer is not None:
                writer.close()
        except RuntimeError:
            if sink.error is None:
                raise
        finally:
            sink.close()
            if not self.started:
                self.path.unlink(missing_ok=True)  # reserved by open(), never written: leave nothing behind
        if sink.error is not None and not failed_before:
            raise OutputError(f"finishing the log {self.path} failed: {sink.error.strerror or sink.error}; "
                              f"it is readable up to its last complete chunk (railcosim recover {self.path})")


_HISTORY_SCHEMA = {
    "title": "railcosim.log_history", "type": "object",
    "properties": {
        "lines": {"type": "array", "description": "every log line of the run so far",
                  "items": {"type": "object", "properties": {
                      "time_s": {"type": "number", "description": "simulation time [s]"},
                      "level": {"type": "string", "enum": list(LEVELS)},
                      "text": {"type": "string"}}}},
        "lines_left_out": {"type": "integer", "description": "lines dropped between the first and the latest"},
    },
}

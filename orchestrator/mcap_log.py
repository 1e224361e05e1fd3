"""MCAP logging of a run for Foxglove, written with foxglove-sdk's writer.

Conventions (docs/logging.md): log_time = publish_time = T0 + simulation time (ns), T0 in the
``run`` metadata. Topics: ``/cosim/fmu/<instance>/inputs`` and ``.../outputs`` (flat JSON objects
of numbers, field names sanitised from the FMI names, which are kept with units and descriptions
in the JSON schema), ``/cosim/coupling`` (per accepted step), ``/cosim/coupling/iterations`` (every
iteration), ``/cosim/log`` (foxglove.Log). Metadata ``run`` and ``fmu/<instance>``; attachments:
the scenario file (of an SSP, its SystemStructure.ssd) and each modelDescription.xml. Chunks are
flushed every few hundred steps so a killed run leaves a readable file up to the last flush;
close() finishes the file.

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
import math
import os
import re
import stat
import time
from pathlib import Path

import numpy as np

from orchestrator.errors import OutputError
from orchestrator.observers import Observer, PortInfo, RunInfo, RunSummary

LEVELS = ("debug", "info", "warning", "error", "fatal")


def sanitize(name: str) -> str:
    """FMI name -> lowercase-safe field/topic token: wheel[1].Fz -> wheel_1_Fz."""
    return re.sub(r"_+", "_", re.sub(r"[^0-9A-Za-z]+", "_", name)).strip("_")


def _schema(title: str, ports: list[PortInfo]):
    import foxglove

    props = {sanitize(p.name): {"type": "number", "description": f"{p.name} [{p.unit}] {p.description}".strip()}
             for p in ports}
    data = json.dumps({"title": title, "type": "object", "properties": props}).encode()
    return foxglove.Schema(name=title, encoding="jsonschema", data=data)


def _json(keys: list[str], values: np.ndarray) -> bytes:
    return json.dumps({k: (v if math.isfinite(v) else None) for k, v in zip(keys, values.tolist())}).encode()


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
    """Writes every step, iteration, log line, the metadata and attachments to one MCAP file.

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
        self._steps = 0
        self.started = False  # the file holds an MCAP stream (possibly unfinished)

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
        self.t0 = info.t0_ns
        self._channels = {}
        self._keys = {}
        for name, inst in info.instances.items():
            for kind, ports in (("inputs", inst.inputs), ("outputs", inst.outputs)):
                topic = f"/cosim/fmu/{sanitize(name).lower()}/{kind}"
                self._channels[(name, kind)] = foxglove.Channel(
                    topic, schema=_schema(f"railcosim.{sanitize(name)}.{kind}", ports), message_encoding="json",
                    context=self._ctx)
                self._keys[(name, kind)] = [sanitize(p.name) for p in ports]
        coupling_ports = [PortInfo("iterations", "coupling iterations in the step", "1"),
                          PortInfo("converged", "1 if the step converged", "1"),
                          PortInfo("residual_norm", "2-norm of the last coupling residual", "N"),
                          PortInfo("residual_ratio", "largest |residual|/tolerance", "1"),
                          PortInfo("relaxation", "last relaxation factor", "1")]
        self._coupling = foxglove.Channel("/cosim/coupling", schema=_schema("railcosim.coupling", coupling_ports),
                                          message_encoding="json", context=self._ctx)
        iteration_ports = [PortInfo("step_time", "start of the macro step", "s"),
                           PortInfo("iteration", "iteration number", "1"),
                           PortInfo("residual_norm", "2-norm of the residual", "N"),
                           PortInfo("residual_ratio", "largest |residual|/tolerance", "1")]
        self._iterations = foxglove.Channel("/cosim/coupling/iterations",
                                            schema=_schema("railcosim.coupling_iteration", iteration_ports),
                                            message_encoding="json", context=self._ctx)
        self._log = LogChannel("/cosim/log", context=self._ctx)
        self._write_metadata(info)

    def _write_metadata(self, info: RunInfo) -> None:
        w = self._writer
        now = time.time_ns()
        w.write_metadata("run", {
            "scenario": info.scenario_name, "scenario_file": info.scenario_file, "t0_ns": str(info.t0_ns),
            "start_time_s": f"{info.start_ns * 1e-9:.9g}", "stop_time_s": f"{info.stop_ns * 1e-9:.9g}",
            "step_s": f"{info.step_ns * 1e-9:.9g}", "algorithm": info.algorithm, "acceleration": info.acceleration,
            **{f"version.{k}": v for k, v in info.versions.items()},
        })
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

    def on_step(self, t_ns, values, report):
        lt = self.t0 + t_ns
        for name, (u, y) in values.items():
            self._channels[(name, "inputs")].log(_json(self._keys[(name, "inputs")], u), log_time=lt)
            self._channels[(name, "outputs")].log(_json(self._keys[(name, "outputs")], y), log_time=lt)
        if report is not None:
            self._coupling.log(json.dumps({
                "iterations": report.iterations, "converged": int(report.converged),
                "residual_norm": report.residual_norm, "residual_ratio": report.residual_max_ratio,
                "relaxation": report.relaxation}).encode(), log_time=lt)
        self._steps += 1
        if self._steps % self.flush_every_steps == 0 and self._sink.error is None:
            try:
                self._writer.flush()
            except RuntimeError:  # the writer's report of the failed write recorded by the sink
                if self._sink.error is None:
                    raise
        if self._sink.error is not None:
            raise self._write_failed()

    def on_iteration(self, t_ns, k, norm, ratio):
        if self.log_iterations:
            self._iterations.log(json.dumps({"step_time": t_ns * 1e-9, "iteration": k, "residual_norm": norm,
                                             "residual_ratio": ratio}).encode(), log_time=self.t0 + t_ns)

    def on_log(self, t_ns, level, text):
        from foxglove.messages import Log, LogLevel, Timestamp

        if self._writer is None or self._sink.error is not None:
            return
        lt = self.t0 + t_ns
        lvl = {"debug": LogLevel.Debug, "info": LogLevel.Info, "warning": LogLevel.Warning,
               "error": LogLevel.Error, "fatal": LogLevel.Fatal}[level]
        self._log.log(Log(timestamp=Timestamp(sec=lt // 1_000_000_000, nsec=lt % 1_000_000_000), level=lvl,
                          message=text, name="railcosim", file="", line=0), log_time=lt)

    def on_end(self, summary: RunSummary) -> None:
        summary.log_path = str(self.path)

    def close(self) -> None:
        """Finish the file (summary, footer) and release it; raises OutputError if that write fails."""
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

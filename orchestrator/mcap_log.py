"""MCAP logging of a run for Foxglove, written with foxglove-sdk's writer.

Conventions (docs/logging.md): log_time = publish_time = T0 + simulation time (ns), T0 in the
``run`` metadata. Topics: ``/cosim/fmu/<instance>/inputs`` and ``.../outputs`` (flat JSON objects
of numbers, field names sanitised from the FMI names, which are kept with units and descriptions
in the JSON schema), ``/cosim/coupling`` (per accepted step), ``/cosim/coupling/iterations`` (every
iteration), ``/cosim/log`` (foxglove.Log). Metadata ``run`` and ``fmu/<instance>``; attachments:
the scenario file (of an SSP, its SystemStructure.ssd) and each modelDescription.xml. Chunks are
flushed every few hundred steps so a killed run leaves a readable file up to the last flush;
close() finishes the file.
"""
from __future__ import annotations

import json
import math
import re
import time
from pathlib import Path

import numpy as np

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


class McapObserver(Observer):
    """Writes every step, iteration, log line, the metadata and attachments to one MCAP file."""

    def __init__(self, path: Path, flush_every_steps: int = 500, iterations: bool = True):
        self.path = Path(path)
        self.flush_every_steps = flush_every_steps
        self.log_iterations = iterations
        self._writer = None
        self._steps = 0

    @property
    def context(self):
        """The run's foxglove.Context (None before on_start): other observers (railway.scene) create
        their channels on it so that their messages go into this observer's MCAP file."""
        return getattr(self, "_ctx", None)

    def on_start(self, info: RunInfo) -> None:
        import foxglove
        from foxglove.channels import LogChannel

        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._ctx = foxglove.Context()
        self._writer = foxglove.open_mcap(str(self.path), allow_overwrite=True, context=self._ctx)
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
        if self._steps % self.flush_every_steps == 0:
            self._writer.flush()

    def on_iteration(self, t_ns, k, norm, ratio):
        if self.log_iterations:
            self._iterations.log(json.dumps({"step_time": t_ns * 1e-9, "iteration": k, "residual_norm": norm,
                                             "residual_ratio": ratio}).encode(), log_time=self.t0 + t_ns)

    def on_log(self, t_ns, level, text):
        from foxglove.messages import Log, LogLevel, Timestamp

        if self._writer is None:
            return
        lt = self.t0 + t_ns
        lvl = {"debug": LogLevel.Debug, "info": LogLevel.Info, "warning": LogLevel.Warning,
               "error": LogLevel.Error, "fatal": LogLevel.Fatal}[level]
        self._log.log(Log(timestamp=Timestamp(sec=lt // 1_000_000_000, nsec=lt % 1_000_000_000), level=lvl,
                          message=text, name="railcosim", file="", line=0), log_time=lt)

    def on_end(self, summary: RunSummary) -> None:
        summary.log_path = str(self.path)

    def close(self) -> None:
        writer, self._writer = self._writer, None
        if writer is not None:
            writer.close()

"""FMU slaves: the one place where the master talks to fmpy.

Lifecycle (enforced; a call out of order raises RuntimeError):
``FmuSlave(...)`` checks the FMU archive (orchestrator.fmu_archive) -> ``select_ports`` -> ``instantiate(start)``
(unpack, instantiate, parameters, setupExperiment, enterInitializationMode) -> any number of
``set_inputs``/``get_outputs`` in initialization mode -> ``exit_initialization`` -> repeated
``do_step`` with ``set_inputs``/``get_outputs``/state calls -> ``close`` (terminate and
freeInstance; idempotent, safe on every path). Any mock with the same methods serves the
coupling algorithms.
"""
from __future__ import annotations

import sys
import time
from ctypes import byref
from pathlib import Path
from typing import Protocol

import numpy as np

from orchestrator import fmu_archive
from orchestrator.errors import FmuError

FMI_STATUS = {0: "fmi2OK", 1: "fmi2Warning", 2: "fmi2Discard", 3: "fmi2Error", 4: "fmi2Fatal", 5: "fmi2Pending"}


def demote_fmu_resource_paths() -> None:
    """Move pythonfmu resources folders (they hold slavemodule.txt) to the end of sys.path.

    pythonfmu prepends each FMU's resources folder to sys.path and never removes it. First in line,
    such a folder shadows installed packages, here and in subprocesses that inherit sys.path (Dask
    workers); at the end it still serves the FMU's own modules.
    """
    resources = [p for p in sys.path if p and (Path(p) / "slavemodule.txt").is_file()]
    for entry in resources:
        sys.path.remove(entry)
        sys.path.append(entry)


class CoSimSlave(Protocol):
    """What the coupling algorithms need of a slave (FMU or mock)."""

    name: str
    can_get_set_state: bool

    def set_inputs(self, values: np.ndarray) -> None: ...
    def get_outputs(self) -> np.ndarray: ...
    def do_step(self, t: float, h: float, rollback_possible: bool) -> None: ...
    def get_state(self) -> object: ...
    def set_state(self, state: object) -> None: ...
    def free_state(self, state: object) -> None: ...


class FmuSlave:
    """An FMI 2.0 co-simulation FMU driven through fmpy, with timing of the time spent inside it."""

    # pythonfmu FMUs in one process may call the logger callback of another instance; messages are
    # routed by the instance name the FMU passes
    _instances: dict[str, "FmuSlave"] = {}
    # (instance, FMI function, perf_counter at its start) of the FMU call in progress, for the watchdog
    current_call: tuple[str, str, float] | None = None

    def __init__(self, name: str, path: Path, parameters: dict | None = None):
        self.name = name
        self.path = Path(path)
        self.parameters = dict(parameters or {})
        self.archive = fmu_archive.check_fmu(self.path)  # nothing runs or is unpacked before this passes
        md = self.model_description = self.archive.model_description
        self.can_get_set_state = bool(md.coSimulation.canGetAndSetFMUstate)
        self.variables = {v.name: v for v in md.modelVariables}
        self.sha256 = self.archive.sha256
        self._unzip_dir = None  # unpacked at instantiate
        self._fmu = None
        self._phase = "loaded"
        self.messages: list[str] = []
        self.seconds_inside = 0.0
        self._in_vrs = self._out_vrs = None
        self.input_names: list[str] = []
        self.output_names: list[str] = []

    # ------------------------------------------------------------ set-up
    def select_ports(self, inputs: list[str], outputs: list[str]) -> None:
        """The Real inputs the master sets and the outputs it reads, in this order."""
        self.input_names, self.output_names = list(inputs), list(outputs)
        self._in_vrs = [self.variables[n].valueReference for n in inputs]
        self._out_vrs = [self.variables[n].valueReference for n in outputs]

    def _logger(self, component, instance_name, status, category, message):
        text = message.decode("utf-8", "replace") if isinstance(message, bytes) else str(message)
        name = instance_name.decode("utf-8", "replace") if isinstance(instance_name, bytes) else str(instance_name)
        target = self._instances.get(name, self)
        target.messages.append(f"[{FMI_STATUS.get(status, status)}] {text}")
        del target.messages[:-50]

    def _call(self, function: str, fn, *args, **kwargs):
        from fmpy.fmi1 import FMICallException

        t0 = time.perf_counter()
        FmuSlave.current_call = (self.name, function, t0)
        try:
            return fn(*args, **kwargs)
        except FMICallException as exc:
            raise FmuError(self.name, function, FMI_STATUS.get(exc.status, str(exc.status)), self.messages) from None
        except Exception as exc:
            raise FmuError(self.name, function, f"failure ({exc})", self.messages) from None
        finally:
            FmuSlave.current_call = None
            self.seconds_inside += time.perf_counter() - t0

    def instantiate(self, start_time: float) -> None:
        """Instantiate, apply parameters, set up the experiment and enter initialization mode."""
        from fmpy.fmi2 import (FMU2Slave, calloc, fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE,
                               fmi2CallbackFunctions, fmi2CallbackLoggerTYPE, free)
        from fmpy.logging import addLoggerProxy

        if self._phase != "loaded":
            raise RuntimeError(f"{self.name}: instantiate called in phase {self._phase}")
        md = self.model_description
        self._unzip_dir = str(fmu_archive.unpack(self.archive))
        self._callbacks = fmi2CallbackFunctions()
        self._callbacks.logger = fmi2CallbackLoggerTYPE(self._logger)
        self._callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
        self._callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
        addLoggerProxy(byref(self._callbacks))
        self._fmu = FMU2Slave(guid=md.guid, unzipDirectory=self._unzip_dir,
                              modelIdentifier=md.coSimulation.modelIdentifier, instanceName=self.name)
        self._instances[self.name] = self
        self._call("fmi2Instantiate", self._fmu.instantiate, callbacks=self._callbacks, loggingOn=True)
        demote_fmu_resource_paths()
        self._phase = "instantiated"
        self._apply_parameters()
        self._call("fmi2SetupExperiment", self._fmu.setupExperiment, startTime=start_time)
        self._call("fmi2EnterInitializationMode", self._fmu.enterInitializationMode)
        self._phase = "initialization"

    def _apply_parameters(self) -> None:
        for name, value in self.parameters.items():
            var = self.variables[name]
            vr = [var.valueReference]
            if var.type == "Real":
                self._call(f"fmi2SetReal({name})", self._fmu.setReal, vr, [float(value)])
            elif var.type in ("Integer", "Enumeration"):
                self._call(f"fmi2SetInteger({name})", self._fmu.setInteger, vr, [int(value)])
            elif var.type == "Boolean":
                self._call(f"fmi2SetBoolean({name})", self._fmu.setBoolean, vr, [bool(value)])
            else:
                self._call(f"fmi2SetString({name})", self._fmu.setString, vr, [str(value)])

    def exit_initialization(self) -> None:
        self._require("initialization")
        self._call("fmi2ExitInitializationMode", self._fmu.exitInitializationMode)
        self._phase = "stepping"

    def _require(self, *phases: str) -> None:
        if self._phase not in phases:
            raise RuntimeError(f"{self.name}: call not allowed in phase {self._phase} (needs {' or '.join(phases)})")

    # ------------------------------------------------------------ exchange
    def set_inputs(self, values: np.ndarray) -> None:
        self._require("initialization", "stepping")
        if self._in_vrs:
            self._call("fmi2SetReal", self._fmu.setReal, self._in_vrs, list(map(float, values)))

    def get_outputs(self) -> np.ndarray:
        self._require("initialization", "stepping")
        if not self._out_vrs:
            return np.zeros(0)
        y = np.array(self._call("fmi2GetReal", self._fmu.getReal, self._out_vrs))
        if not np.isfinite(y).all():  # a NaN would poison the coupling and every later step
            bad = ", ".join(f"{self.output_names[i]} = {y[i]}" for i in np.flatnonzero(~np.isfinite(y))[:4])
            raise FmuError(self.name, "fmi2GetReal", f"non-finite outputs ({bad})", self.messages)
        return y

    def do_step(self, t: float, h: float, rollback_possible: bool) -> None:
        self._require("stepping")
        self._call("fmi2DoStep", self._fmu.doStep, t, h, noSetFMUStatePriorToCurrentPoint=not rollback_possible)

    def get_state(self):
        self._require("stepping")
        return self._call("fmi2GetFMUstate", self._fmu.getFMUState)

    def set_state(self, state) -> None:
        self._call("fmi2SetFMUstate", self._fmu.setFMUState, state)

    def free_state(self, state) -> None:
        self._call("fmi2FreeFMUstate", self._fmu.freeFMUState, state)

    # ------------------------------------------------------------ tear-down
    def close(self) -> None:
        """Terminate (if initialised) and free the instance, then remove the unpacked files. Idempotent."""
        fmu, self._fmu = self._fmu, None
        phase, self._phase = self._phase, "closed"
        if self._instances.get(self.name) is self:
            del self._instances[self.name]
        try:
            if fmu is not None:
                if phase in ("initialization", "stepping"):
                    try:
                        fmu.terminate()
                    except Exception:
                        pass  # an instance in error state may refuse to terminate; it is still freed
                fmu.freeInstance()
        finally:
            fmu_archive.remove(self._unzip_dir)
            self._unzip_dir = None

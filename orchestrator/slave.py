"""FMU slaves: the one place where the master talks to fmpy.

Lifecycle (enforced; a call out of order raises RuntimeError):
``FmuSlave(...)`` checks the FMU archive (orchestrator.fmu_archive) -> ``select_ports`` -> ``instantiate(start)``
(unpack, instantiate, parameters, setupExperiment, enterInitializationMode) -> any number of
``set_inputs``/``get_outputs`` in initialization mode -> ``exit_initialization`` -> repeated
``do_step`` with ``set_inputs``/``get_outputs``/state calls -> ``close`` (terminate and
freeInstance; idempotent, safe on every path). Any mock with the same methods serves the
coupling algorithms.

Ports are Real, Integer, Enumeration or Boolean variables; the master holds all of them as float64
(Booleans 0/1) and converts at this boundary. The per-step calls (get/set, doStep, FMU state) go
straight to the FMU's C functions on preallocated buffers, their status checked here; fmpy serves the
rest (loading, instantiation, setup). A ``doStep`` that returns fmi2Discard is asked for
``fmi2Terminated``: a termination the FMU requests ends the run (SimulationTerminated), anything else
is an FmuError with the FMU's own messages.
"""
from __future__ import annotations

import ctypes
import sys
import time
import xml.etree.ElementTree as ET
from ctypes import byref
from pathlib import Path
from typing import Protocol

import numpy as np

from orchestrator import fmu_archive
from orchestrator.errors import FmuError, SimulationTerminated

FMI_STATUS = {0: "fmi2OK", 1: "fmi2Warning", 2: "fmi2Discard", 3: "fmi2Error", 4: "fmi2Fatal", 5: "fmi2Pending"}
FMI2_DISCARD = 2
FMI2_ERROR = 3
FMI2_TERMINATED = 3  # fmi2StatusKind fmi2Terminated
PORT_TYPES = ("Real", "Integer", "Enumeration", "Boolean")  # what the master can connect and log
_EXCHANGE_PHASES = ("initialization", "stepping")  # where inputs are set and outputs read


def end_of_step_interpolation(model_description_xml: bytes) -> tuple[str, str] | None:
    """(parameter, value) that makes an FMU take end-of-step input values with interpolation, from its
    railcosim vendor annotation (``<Tool name="railcosim"><InputInterpolation parameter=… endOfStep=…/>``),
    or None when it has none (then inputs are held over the step, as FMI says)."""
    try:
        root = ET.fromstring(model_description_xml)
    except ET.ParseError:
        return None
    node = root.find("VendorAnnotations/Tool[@name='railcosim']/InputInterpolation")
    if node is None or not node.get("parameter") or not node.get("endOfStep"):
        return None
    return node.get("parameter"), node.get("endOfStep")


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


class _PortGroup:
    """Ports of one FMI type: their positions in the master's vector, value references, and a C buffer."""

    CTYPES = {"Real": (ctypes.c_double, np.float64), "Integer": (ctypes.c_int, np.int32),
              "Boolean": (ctypes.c_int, np.int32)}

    def __init__(self, kind: str, positions: np.ndarray, vrs: list[int], n_ports: int):
        ctype, dtype = self.CTYPES[kind]
        self.kind, self.positions, self.n = kind, positions, len(vrs)
        self.getter, self.setter = f"fmi2Get{kind}", f"fmi2Set{kind}"
        self.vrs = (ctypes.c_uint * self.n)(*vrs)
        self.buffer = np.zeros(self.n, dtype=dtype)
        self.pointer = self.buffer.ctypes.data_as(ctypes.POINTER(ctype))
        # all n_ports ports, in order: the master's vector is the buffer's content, no gather or scatter
        self.everything = kind == "Real" and np.array_equal(positions, np.arange(n_ports))

    def store(self, values: np.ndarray) -> None:
        """Master values (float64) into the buffer: Integers rounded, Booleans 0/1."""
        if self.everything:
            self.buffer[:] = values
            return
        v = values[self.positions]
        self.buffer[:] = v if self.kind == "Real" else (np.rint(v) if self.kind == "Integer" else v != 0)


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
        self.end_of_step_interpolation = end_of_step_interpolation(self.archive.model_description_xml)
        self._fmu = None
        self._phase = "loaded"
        self.messages: list[str] = []
        self.errors_logged = 0  # messages with status fmi2Error or fmi2Fatal so far
        self.seconds_inside = 0.0
        self._inputs: list[_PortGroup] = []
        self._outputs: list[_PortGroup] = []
        self.input_names: list[str] = []
        self.output_names: list[str] = []
        self.time = 0.0

    # ------------------------------------------------------------ set-up
    def request_end_of_step_inputs(self) -> bool:
        """Ask the FMU to take inputs as end-of-step values, interpolated (implicit coupling), if its vendor
        annotation offers it and the scenario does not set that parameter itself; True if it does so now."""
        if self.end_of_step_interpolation is None:
            return False
        parameter, value = self.end_of_step_interpolation
        self.parameters.setdefault(parameter, value)
        return self.parameters[parameter] == value

    def _groups(self, names: list[str]) -> list[_PortGroup]:
        groups: dict[str, list[int]] = {}
        for k, n in enumerate(names):
            kind = "Integer" if self.variables[n].type == "Enumeration" else self.variables[n].type
            groups.setdefault(kind, []).append(k)
        return [_PortGroup(kind, np.array(pos, dtype=int), [self.variables[names[k]].valueReference for k in pos],
                           len(names)) for kind, pos in groups.items()]

    def select_ports(self, inputs: list[str], outputs: list[str]) -> None:
        """The inputs the master sets and the outputs it reads (of PORT_TYPES), in this order."""
        self.input_names, self.output_names = list(inputs), list(outputs)
        self._inputs, self._outputs = self._groups(self.input_names), self._groups(self.output_names)

    def _logger(self, component, instance_name, status, category, message):
        text = message.decode("utf-8", "replace") if isinstance(message, bytes) else str(message)
        name = instance_name.decode("utf-8", "replace") if isinstance(instance_name, bytes) else str(instance_name)
        target = self._instances.get(name, self)
        target.messages.append(f"[{FMI_STATUS.get(status, status)}] {text}")
        del target.messages[:-50]
        if status >= FMI2_ERROR:
            target.errors_logged += 1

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
    # Every fmi2Get*/fmi2Set* goes straight to the FMU's C function on the group's preallocated buffers
    # (fmpy's per-call wrapper and list conversions cost more than the call itself).
    def set_inputs(self, values: np.ndarray) -> None:
        if self._phase not in _EXCHANGE_PHASES:
            self._require(*_EXCHANGE_PHASES)
        for group in self._inputs:
            group.store(values)
            status = self._c(group.setter, group.vrs, group.n, group.pointer)
            if status > 1:
                self._check(group.setter, status, self.time)

    def get_outputs(self) -> np.ndarray:
        """The outputs, in select_ports order (a new array each call)."""
        if self._phase not in _EXCHANGE_PHASES:
            self._require(*_EXCHANGE_PHASES)
        for group in self._outputs:
            status = self._c(group.getter, group.vrs, group.n, group.pointer)
            if status > 1:
                self._check(group.getter, status, self.time)
        if self._outputs and self._outputs[0].everything:
            out = self._outputs[0].buffer.copy()
        else:
            out = np.empty(len(self.output_names))
            for group in self._outputs:
                out[group.positions] = group.buffer
        if not np.isfinite(out).all():  # a NaN would poison the coupling and every later step
            bad = ", ".join(f"{self.output_names[i]} = {out[i]}" for i in np.flatnonzero(~np.isfinite(out))[:4])
            raise FmuError(self.name, "fmi2GetReal", f"non-finite outputs ({bad})", self.messages, self.time)
        return out

    def _c(self, function: str, *args) -> int:
        """Call the FMU's C function directly (timed, watched by the watchdog); returns its status."""
        t0 = time.perf_counter()
        FmuSlave.current_call = (self.name, function, t0)
        try:
            return self._fmu._functions[function](self._fmu.component, *args)
        finally:
            FmuSlave.current_call = None
            self.seconds_inside += time.perf_counter() - t0

    def _check(self, function: str, status: int, t: float | None = None) -> None:
        if status > 1:
            raise FmuError(self.name, function, FMI_STATUS.get(status, str(status)), self.messages, t)

    def do_step(self, t: float, h: float, rollback_possible: bool) -> None:
        """One communication step; a requested termination raises SimulationTerminated."""
        if self._phase != "stepping":
            self._require("stepping")
        errors_before = self.errors_logged
        status = self._c("fmi2DoStep", t, h, 0 if rollback_possible else 1)
        if status <= 1:
            self.time = t + h
            return
        if status != FMI2_DISCARD:
            self._check("fmi2DoStep", status, t)
        terminated = ctypes.c_int(0)
        if self._c("fmi2GetBooleanStatus", FMI2_TERMINATED, ctypes.byref(terminated)) > 1 or not terminated.value:
            raise FmuError(self.name, "fmi2DoStep", "fmi2Discard (fmi2Terminated not set)", self.messages, t)
        if self.errors_logged > errors_before:  # pythonfmu reports every failed step this way
            raise FmuError(self.name, "fmi2DoStep", "fmi2Discard with an error logged", self.messages, t)
        raise SimulationTerminated(self.name, t, self.messages)

    def get_state(self):
        if self._phase != "stepping":
            self._require("stepping")
        state = ctypes.c_void_p()
        self._check("fmi2GetFMUstate", self._c("fmi2GetFMUstate", ctypes.byref(state)), self.time)
        return state

    def set_state(self, state) -> None:
        self._check("fmi2SetFMUstate", self._c("fmi2SetFMUstate", state), self.time)

    def free_state(self, state) -> None:
        self._check("fmi2FreeFMUstate", self._c("fmi2FreeFMUstate", ctypes.byref(state)), self.time)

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

"""The pythonfmu adapter base shared by every railcosim FMU.

Contract of a ``RailcosimSlave`` subclass (the FMI 2.0 co-simulation lifecycle is enforced by the
importer; this class supplies the semantics):

* ``__init__`` declares parameters, inputs and outputs with ``add_parameter``/``add_input``/
  ``add_output`` (value references follow declaration order; importers resolve names from
  modelDescription.xml, which fmus/model_description.py writes from these declarations: units,
  nominal values and each output's dependencies on the inputs, at communication points and in
  initialization mode). A parameter is declared by its fmus.parameters.ParameterSpec, kept in
  ``self.parameter_specs`` (unit, bounds, choices).
* ``build_model()`` makes the FMI-free model from ``self.params`` (called lazily once the
  parameters are final, at the first output request in initialization mode or at exit), after
  every parameter value has passed its spec: a bad value set by any importer fails initialization
  with a logged error naming the parameter.
* ``initial_outputs(u)`` gives outputs in initialization mode from the parameters and the current
  inputs (recomputed at every get, so a master that follows the InitialUnknowns dependencies reaches
  the static equilibrium in one pass, and one that iterates converges to it).
* ``initialize(u)`` puts the model in its initial (static-equilibrium) state at exit from
  initialization mode and returns the outputs.
* ``advance(t, h, u_start, u_end)`` integrates one communication step. With the parameter
  ``input_interpolation = "hold"`` (default, the FMI standard) the inputs set before ``doStep(t, h)``
  are held over the step (u_start = u_end). With ``"linear"`` (what railcosim's implicit coupling
  asks for through the vendor annotation) they are the values at ``t + h`` and the model sees them
  vary linearly from those accepted at the previous step, kept in the FMU state (second order in h).
* ``current_outputs(u)``: models with direct feedthrough recompute their outputs when inputs are set
  at a communication point (a get after a set, without doStep).
* Each of these hooks returns a new array (or the runtime's own ``y``), never one the model changes later:
  saved FMU states share it.

No Python exception ever leaves an FMI entry point: pythonfmu 0.7.0's C++ error path for an
exception raised into it corrupts the heap (a segmentation fault in a later garbage collection, in
4 of 5 runs here). Errors are logged with status error instead and fail the step: ``doStep``
returns false (fmi2Discard), and an error during initialization fails every later ``doStep``.

The FMU state (``canGetAndSetFMUstate``) is complete: the model's ``state`` dict, current and
previous inputs, outputs, parameters and time. What is changed in place (the inputs, the model state) is
copied on get and again on set, so a saved state can be restored any number of times; what is only ever
replaced (outputs, previous inputs, the parameter dict: a set makes a new one) is shared.
"""
from __future__ import annotations

import copy
import os
import pickle
import re
import sys
import time
from abc import abstractmethod
from dataclasses import dataclass
from typing import Any, Callable, Iterable

import numpy as np
from pythonfmu import Boolean, Fmi2Causality, Fmi2Initial, Fmi2Slave, Fmi2Variability, Integer, Real, String
from pythonfmu.enums import Fmi2Status

from fmus.parameters import ParameterSpec, choice, parameter_problems

# pythonfmu 0.7.0's findClass (PySlaveInstance.cpp) calls Py_DECREF on the dict returned by
# PyModule_GetDict, a *borrowed* reference, once per fmi2Instantiate. Each instantiation thus
# steals one reference from the slave module's globals dict, which is eventually freed while still
# in use: the heap corruption seen at interpreter exit. Every instantiation adds one reference here
# to balance it; the dicts live until the interpreter ends, as module dicts do anyway.
_BALANCING_REFERENCES: list[dict] = []

# Seconds each FMU instance spent in its model (outputs, advance), by instance name: the "model work" of
# benchmarks/overhead.py, which finds this dict in every loaded copy of this module (each FMU has its own).
MODEL_SECONDS: dict[str, float] = {}

INTERPOLATION_MODES = ("hold", "linear")
COMMON_PARAMETER_SPECS = {  # declared by every railcosim FMU
    "input_interpolation": choice(
        "hold", INTERPOLATION_MODES,
        "how inputs vary across a step: 'hold' (FMI standard: the values set before doStep(t, h) are those at t, "
        "held) or 'linear' (railcosim's implicit coupling: they are the values at t + h, reached linearly from the "
        "last accepted ones; second order in h)")}
_VARIABLE_TYPES = {"Real": (Real, float), "Integer": (Integer, int), "Boolean": (Boolean, bool), "String": (String, str)}
_UNIT_PREFIX = re.compile(r"^\[([^\]]*)\]\s*(.*)$", re.S)
DEFAULT_WHEELS = 4  # the interface contract's wheels of one bogie: 1 = wheelset 1 right, 2 = wheelset 1 left, 3, 4 likewise
STRUCTURE_FILE = "railcosim_structure.json"  # in an FMU's resources: its build-time structural parameters, {"wheels": N}


def read_structure(resources: str | os.PathLike | None) -> dict[str, Any]:
    """The structural parameters an FMU was built with (its resources' STRUCTURE_FILE), {} without one."""
    if not resources:
        return {}
    path = os.path.join(os.fspath(resources), STRUCTURE_FILE)
    if not os.path.isfile(path):
        return {}
    import json

    with open(path, encoding="utf-8") as fh:
        return json.load(fh)


def balance_pythonfmu_module_dict(module_name: str) -> None:
    """Add the reference that pythonfmu 0.7.0 will wrongly release from ``module_name``'s dict.

    RAILCOSIM_UNBALANCED_PYTHONFMU=1 turns the balance off, only to reproduce the crash
    (benchmarks/exit_stress.py).
    """
    if os.environ.get("RAILCOSIM_UNBALANCED_PYTHONFMU") == "1":
        return
    module = sys.modules.get(module_name)
    if module is not None:
        _BALANCING_REFERENCES.append(module.__dict__)


def single_threaded_blas():
    """Context limiting BLAS to one thread: the models' matrices are small (at most a few hundred
    rows), and worker threads made model builds 10-60x slower on a loaded 2-core machine."""
    from threadpoolctl import threadpool_limits

    return threadpool_limits(limits=1, user_api="blas")


def copy_state(state: dict[str, Any]) -> dict[str, Any]:
    """An independent copy of a model state dict (numpy arrays and plain values)."""
    return {k: (v.copy() if isinstance(v, np.ndarray) else copy.deepcopy(v)) for k, v in state.items()}


@dataclass(frozen=True)
class PortDeclaration:
    """What the model description says of an input or output beyond pythonfmu's variable.

    ``unit`` is an FMI unit name ('' when dimensionless); ``nominal`` the typical magnitude (the master
    scales coupling tolerances by it); ``step_dependencies`` the inputs an output depends on directly at a
    communication point (direct feedthrough: the output changes when they are set, without a doStep),
    ``initial_dependencies`` those it depends on in initialization mode (every output also depends on the
    parameters there).
    """

    name: str
    causality: str  # "input" | "output"
    unit: str
    description: str
    start: float | None = None
    nominal: float | None = None
    step_dependencies: tuple[str, ...] = ()
    initial_dependencies: tuple[str, ...] = ()


def split_unit(text: str) -> tuple[str, str]:
    """'[N/m] what it is' -> ('N/m', 'what it is'); the unit '1' means dimensionless ('')."""
    m = _UNIT_PREFIX.match(text)
    if not m:
        return "", text
    unit = m.group(1).strip()
    return ("" if unit == "1" else unit), m.group(2).strip()


Dependencies = Callable[[int], Iterable[str]]  # wheel index i (1..n_wheels) -> input names


class RailcosimSlave(Fmi2Slave):
    """Base adapter: named scalar ports over numpy vectors, first-order-hold inputs, full state."""

    author = "railcosim"
    license = "Apache-2.0"
    default_wheels = DEFAULT_WHEELS  # the wheel count of an FMU built without a structure (or instantiated directly)

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        balance_pythonfmu_module_dict(type(self).__module__)
        structure = read_structure(kwargs.get("resources"))
        self.n_wheels = int(structure.get("wheels", type(self).default_wheels))  # ports wheel[1..n_wheels]
        self.params: dict[str, Any] = {}
        self.parameter_specs: dict[str, ParameterSpec] = {}
        self.ports: dict[str, PortDeclaration] = {}
        self._input_names: list[str] = []
        self._output_names: list[str] = []
        self.u = np.zeros(0)
        self.u_prev = np.zeros(0)
        self.y = np.zeros(0)
        self._input_at: dict[int, int] = {}  # value reference -> index in u
        self._output_at: dict[int, int] = {}  # value reference -> index in y
        self._gathers: dict[tuple[int, ...], tuple[str, np.ndarray] | None] = {}
        self.time = 0.0
        self.model = None
        self._initializing = True
        self._inputs_changed = False
        self._failure: str | None = None
        for name, spec in COMMON_PARAMETER_SPECS.items():
            self.add_parameter(name, spec)

    @property
    def has_feedthrough(self) -> bool:
        """True if some output depends directly on an input at a communication point."""
        return any(p.step_dependencies for p in self.ports.values())

    # ----------------------------------------------------------------- declarations
    def add_parameter(self, name: str, spec: ParameterSpec) -> None:
        """A fixed parameter of the spec's FMI type (Real, Integer, Boolean, String), starting at its default."""
        self.params[name] = spec.default
        self.parameter_specs[name] = spec
        kind, convert = _VARIABLE_TYPES[spec.fmi_type]

        def getter():
            return self.params[name]

        def setter(value):
            self.params = self.params | {name: convert(value)}  # a new dict: saved FMU states share the old one
            self.model = None  # rebuilt from the new parameters

        self.register_variable(kind(name, causality=Fmi2Causality.parameter, variability=Fmi2Variability.fixed,
                                    description=spec.description, getter=getter, setter=setter))

    def add_input(self, name: str, start: float, description: str, nominal: float | None = None) -> None:
        """A continuous Real input with its start value; ``description`` may begin with '[unit]'."""
        j = len(self._input_names)
        self._input_names.append(name)
        self.u = np.append(self.u, float(start))
        self.u_prev = self.u.copy()
        unit, text = split_unit(description)
        self.ports[name] = PortDeclaration(name, "input", unit, text, start=float(start), nominal=nominal)

        def setter(value):
            self.u[j] = value
            self._inputs_changed = True

        self.register_variable(Real(name, causality=Fmi2Causality.input, variability=Fmi2Variability.continuous,
                                    description=text, getter=lambda: self.u[j], setter=setter))
        self._input_at[len(self.vars) - 1] = j

    def add_output(self, name: str, description: str, step_dependencies: Iterable[str] = (),
                   initial_dependencies: Iterable[str] = (), nominal: float | None = None) -> None:
        """A continuous Real output, computed in initialization mode (initial calculated); dependencies as in
        PortDeclaration, by input name."""
        j = len(self._output_names)
        self._output_names.append(name)
        self.y = np.append(self.y, 0.0)
        unit, text = split_unit(description)
        self.ports[name] = PortDeclaration(name, "output", unit, text, nominal=nominal,
                                           step_dependencies=tuple(step_dependencies),
                                           initial_dependencies=tuple(initial_dependencies))
        self.register_variable(Real(name, causality=Fmi2Causality.output, variability=Fmi2Variability.continuous,
                                    initial=Fmi2Initial.calculated, description=text, getter=lambda: self.y[j]))
        self._output_at[len(self.vars) - 1] = j

    def add_wheel_inputs(self, table, body: str = "wheel") -> None:
        """Inputs ``body[i].key`` for every wheel i from rows (key, start, description with {i}[, nominal])."""
        for key, start, text, *nominal in table:
            for i in range(1, self.n_wheels + 1):
                self.add_input(f"{body}[{i}].{key}", start, text.format(i=i), *nominal)

    def add_wheel_outputs(self, table, body: str = "wheel", step_dependencies: Dependencies | None = None,
                          initial_dependencies: Dependencies | None = None) -> None:
        """Outputs ``body[i].key`` for every wheel i from rows (key, description with {i}[, nominal]); the
        dependency callables give, per wheel, the inputs every output of the table depends on."""
        for key, text, *nominal in table:
            for i in range(1, self.n_wheels + 1):
                self.add_output(f"{body}[{i}].{key}", text.format(i=i),
                                step_dependencies(i) if step_dependencies else (),
                                initial_dependencies(i) if initial_dependencies else (), *nominal)

    # ----------------------------------------------------------------- subclass hooks
    @abstractmethod
    def build_model(self):
        """See the class docstring."""

    @abstractmethod
    def initial_outputs(self, u: np.ndarray) -> np.ndarray:
        """See the class docstring."""

    @abstractmethod
    def initialize(self, u: np.ndarray) -> np.ndarray:
        """See the class docstring."""

    @abstractmethod
    def advance(self, t: float, h: float, u_start: np.ndarray, u_end: np.ndarray) -> np.ndarray:
        """See the class docstring."""

    def current_outputs(self, u: np.ndarray) -> np.ndarray:
        """Outputs at the present communication point for inputs ``u`` just set (models with direct
        feedthrough override this; the others' outputs are states, unchanged by a set)."""
        return self.y

    # ----------------------------------------------------------------- FMI semantics
    def _fail(self, where: str, exc: Exception) -> None:
        """Record and log an error; every later doStep fails with it."""
        self._failure = f"{type(self).__name__}.{where}: {type(exc).__name__}: {exc}"
        self.log(self._failure, Fmi2Status.error)

    def _count_model_time(self, t0: float) -> None:
        MODEL_SECONDS[self.instance_name] = MODEL_SECONDS.get(self.instance_name, 0.0) + time.perf_counter() - t0

    def _model(self):
        if self.model is None:
            problems = parameter_problems(self.params, self.parameter_specs)
            if problems:
                raise ValueError("parameter " + "; ".join(problems))
            with single_threaded_blas():
                self.model = self.build_model()
        return self.model

    def _gather(self, vrs) -> tuple[str, np.ndarray] | None:
        """('u' or 'y', indices) when every value reference is an input, or every one an output; else None."""
        key = tuple(vrs)
        if key not in self._gathers:
            for kind, table in (("y", self._output_at), ("u", self._input_at)):
                if all(vr in table for vr in key):
                    self._gathers[key] = (kind, np.array([table[vr] for vr in key], dtype=int))
                    break
            else:
                self._gathers[key] = None
        return self._gathers[key]

    def _per_variable(self, vrs, values=None):
        """pythonfmu's per-variable path (parameters, mixed lists); a bad reference is logged, never raised
        (an exception raised into pythonfmu corrupts the heap): NaN is returned for it, a set is ignored."""
        out = []
        for k, vr in enumerate(vrs):
            var = self.vars.get(vr)
            if not isinstance(var, Real):
                self.log(f"value reference {vr} is not a Real variable of this FMU", Fmi2Status.error)
                out.append(float("nan"))
            elif values is None:
                out.append(float(var.getter()))
            elif var.setter is not None:
                var.setter(values[k])
        return out

    def _guarded(self, method: str, vrs, *values):
        """pythonfmu's typed get/set, with a wrong-type reference logged instead of raised into pythonfmu
        (which corrupts the heap): a get returns the type's zero for it, a set ignores it."""
        try:
            return getattr(super(), method)(vrs, *values)
        except Exception as exc:
            self.log(f"{method}({list(vrs)}): {type(exc).__name__}: {exc}", Fmi2Status.error)
            zero = {"get_integer": 0, "get_boolean": False, "get_string": ""}.get(method)
            return [zero] * len(vrs) if method.startswith("get") else None

    def get_integer(self, vrs):
        return self._guarded("get_integer", vrs)

    def get_boolean(self, vrs):
        return self._guarded("get_boolean", vrs)

    def get_string(self, vrs):
        return self._guarded("get_string", vrs)

    def set_integer(self, vrs, values):
        self._guarded("set_integer", vrs, values)

    def set_boolean(self, vrs, values):
        self._guarded("set_boolean", vrs, values)

    def set_string(self, vrs, values):
        self._guarded("set_string", vrs, values)

    def set_real(self, vrs, values):
        where = self._gather(vrs)
        if where is not None and where[0] == "u":
            self.u[where[1]] = values
            self._inputs_changed = True
        else:
            self._per_variable(vrs, values)

    def get_real(self, vrs):
        if self._failure is None and self._output_names and (self._initializing or self._inputs_changed):
            try:
                self._model()
                t0 = time.perf_counter()
                if self._initializing:
                    self.y = np.asarray(self.initial_outputs(self.u.copy()), dtype=float)
                elif self.has_feedthrough:
                    self.y = np.asarray(self.current_outputs(self.u.copy()), dtype=float)
                self._count_model_time(t0)
                self._inputs_changed = False
            except Exception as exc:
                self._fail("outputs", exc)
        where = self._gather(vrs)
        if where is None:
            return self._per_variable(vrs)
        return (self.y if where[0] == "y" else self.u)[where[1]].tolist()

    def setup_experiment(self, start_time, stop_time, tolerance):
        self.time = float(start_time)

    def exit_initialization_mode(self):
        self._initializing = False
        if self._failure is not None:
            return
        try:
            self._model()
            self.y = np.asarray(self.initialize(self.u.copy()), dtype=float)
            self.u_prev = self.u.copy()
            self._inputs_changed = False
        except Exception as exc:
            self._fail("exit_initialization_mode", exc)

    def do_step(self, current_time, step_size):
        if self._failure is not None:
            self.log(self._failure, Fmi2Status.error)
            return False
        u_end = self.u.copy()
        u_start = self.u_prev if self.params["input_interpolation"] == "linear" else u_end
        try:
            t0 = time.perf_counter()
            self.y = np.asarray(self.advance(current_time, step_size, u_start, u_end), dtype=float)
            self._count_model_time(t0)
        except Exception as exc:
            self._fail(f"do_step at t={current_time:.9g} s", exc)
            return False
        self.u_prev = u_end
        self.time = current_time + step_size
        self._inputs_changed = False
        return True

    def _get_fmu_state(self):
        return {
            "model_state": copy_state(self.model.state) if self.model is not None else None,
            "u": self.u.copy(), "u_prev": self.u_prev, "y": self.y,  # u_prev and y are replaced, never changed
            "time": self.time, "initializing": self._initializing, "params": self.params,  # a set makes a new dict
            "failure": self._failure, "inputs_changed": self._inputs_changed,
        }

    def _set_fmu_state(self, state):
        self.params = state["params"]
        self.u = state["u"].copy()
        self.u_prev = state["u_prev"]
        self.y = state["y"]
        self.time = state["time"]
        self._initializing = state["initializing"]
        self._failure = state["failure"]
        self._inputs_changed = state["inputs_changed"]
        if state["model_state"] is not None:
            self._model().state = copy_state(state["model_state"])

    # pythonfmu calls these on the class for fmi2SerializeFMUstate / fmi2DeSerializeFMUstate; the state is
    # plain data (numpy arrays, numbers, strings), so pickle keeps it complete and bit-exact
    @classmethod
    def _fmu_state_to_bytes(cls, state) -> bytes:
        return pickle.dumps(state, protocol=pickle.HIGHEST_PROTOCOL)

    @classmethod
    def _fmu_state_from_bytes(cls, data: bytes):
        return pickle.loads(data)

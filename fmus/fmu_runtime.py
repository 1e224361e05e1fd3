"""The pythonfmu adapter base shared by every railcosim FMU.

Contract of a ``RailcosimSlave`` subclass (the FMI 2.0 co-simulation lifecycle is enforced by the
importer; this class supplies the semantics):

* ``__init__`` declares parameters, inputs and outputs with ``add_parameter``/``add_input``/
  ``add_output`` (value references follow declaration order; importers resolve names from
  modelDescription.xml). A parameter is declared by its fmus.parameters.ParameterSpec, kept in
  ``self.parameter_specs`` (unit, bounds, choices for the model description).
* ``build_model()`` makes the FMI-free model from ``self.params`` (called lazily once the
  parameters are final, at the first output request in initialization mode or at exit), after
  every parameter value has passed its spec: a bad value set by any importer fails initialization
  with a logged error naming the parameter.
* ``initial_outputs(u)`` gives outputs in initialization mode from the current inputs (outputs may
  depend on inputs there, so an importer can iterate the initial algebraic loop).
* ``initialize(u)`` puts the model in its initial (static-equilibrium) state at exit from
  initialization mode and returns the outputs.
* ``advance(t, h, u_start, u_end)`` integrates one communication step. Inputs set before
  ``doStep(t, h)`` are the values at ``t + h``; the values at ``t`` are those accepted at the
  previous step, kept in the FMU state. With the parameter ``input_interpolation = "linear"``
  (default) the model sees inputs varying linearly across the step (second order in h), with
  ``"hold"`` it sees the new values over the whole step (zero-order hold, first order).

No Python exception ever leaves an FMI entry point: pythonfmu 0.7.0's C++ error path for an
exception raised into it corrupts the heap (a segmentation fault in a later garbage collection, in
4 of 5 runs here). Errors are logged with status error instead and fail the step: ``doStep``
returns false (fmi2Discard), and an error during initialization fails every later ``doStep``.

The FMU state (``canGetAndSetFMUstate``) is complete: the model's ``state`` dict, current and
previous inputs, outputs and time are copied on get and again on set, so a saved state can be
restored any number of times.
"""
from __future__ import annotations

import copy
import hashlib
import json
import os
import sys
from abc import abstractmethod
from pathlib import Path
from typing import Any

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

_LOADED_DIGESTS: dict[str, str] = {}  # module name -> sha256 of the source it was loaded from

INTERPOLATION_MODES = ("linear", "hold")
COMMON_PARAMETER_SPECS = {  # declared by every railcosim FMU
    "input_interpolation": choice("linear", INTERPOLATION_MODES, "how inputs vary across a step: 'linear' from the "
                                  "last accepted values (2nd order) or 'hold' (zero-order hold)")}
_VARIABLE_TYPES = {"Real": (Real, float), "Integer": (Integer, int), "Boolean": (Boolean, bool), "String": (String, str)}
N_WHEELS = 4  # the interface contract's wheels: 1 = wheelset 1 right, 2 = wheelset 1 left, 3, 4 likewise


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


class RailcosimSlave(Fmi2Slave):
    """Base adapter: named scalar ports over numpy vectors, first-order-hold inputs, full state."""

    author = "railcosim"
    license = "Apache-2.0"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        balance_pythonfmu_module_dict(type(self).__module__)
        verify_shipped_sources(self.resources)
        self.params: dict[str, Any] = {}
        self.parameter_specs: dict[str, ParameterSpec] = {}
        self._input_names: list[str] = []
        self._output_names: list[str] = []
        self.u = np.zeros(0)
        self.u_prev = np.zeros(0)
        self.y = np.zeros(0)
        self.time = 0.0
        self.model = None
        self._initializing = True
        self._failure: str | None = None
        for name, spec in COMMON_PARAMETER_SPECS.items():
            self.add_parameter(name, spec)

    # ----------------------------------------------------------------- declarations
    def add_parameter(self, name: str, spec: ParameterSpec) -> None:
        """A fixed parameter of the spec's FMI type (Real, Integer, Boolean, String), starting at its default."""
        self.params[name] = spec.default
        self.parameter_specs[name] = spec
        kind, convert = _VARIABLE_TYPES[spec.fmi_type]

        def getter():
            return self.params[name]

        def setter(value):
            self.params[name] = convert(value)
            self.model = None  # rebuilt from the new parameters

        self.register_variable(kind(name, causality=Fmi2Causality.parameter, variability=Fmi2Variability.fixed,
                                    description=spec.description, getter=getter, setter=setter))

    def add_input(self, name: str, start: float, description: str) -> None:
        """A continuous Real input with its start value."""
        j = len(self._input_names)
        self._input_names.append(name)
        self.u = np.append(self.u, float(start))
        self.u_prev = self.u.copy()

        def setter(value):
            self.u[j] = value

        self.register_variable(Real(name, causality=Fmi2Causality.input, variability=Fmi2Variability.continuous,
                                    description=description, getter=lambda: self.u[j], setter=setter))

    def add_output(self, name: str, description: str) -> None:
        """A continuous Real output (initial exact, start 0)."""
        j = len(self._output_names)
        self._output_names.append(name)
        self.y = np.append(self.y, 0.0)
        self.register_variable(Real(name, causality=Fmi2Causality.output, variability=Fmi2Variability.continuous,
                                    initial=Fmi2Initial.exact, description=description, getter=lambda: self.y[j]))

    def add_wheel_inputs(self, table, body: str = "wheel") -> None:
        """Inputs ``body[i].key`` for every wheel i from rows (key, start, description with {i})."""
        for key, start, text in table:
            for i in range(1, N_WHEELS + 1):
                self.add_input(f"{body}[{i}].{key}", start, text.format(i=i))

    def add_wheel_outputs(self, table, body: str = "wheel") -> None:
        """Outputs ``body[i].key`` for every wheel i from rows (key, description with {i})."""
        for key, text in table:
            for i in range(1, N_WHEELS + 1):
                self.add_output(f"{body}[{i}].{key}", text.format(i=i))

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

    # ----------------------------------------------------------------- FMI semantics
    def _fail(self, where: str, exc: Exception) -> None:
        """Record and log an error; every later doStep fails with it."""
        self._failure = f"{type(self).__name__}.{where}: {type(exc).__name__}: {exc}"
        self.log(self._failure, Fmi2Status.error)

    def _model(self):
        if self.model is None:
            problems = parameter_problems(self.params, self.parameter_specs)
            if problems:
                raise ValueError("parameter " + "; ".join(problems))
            with single_threaded_blas():
                self.model = self.build_model()
        return self.model

    def get_real(self, vrs):
        if self._initializing and self._output_names and self._failure is None:
            try:
                self._model()
                self.y = np.asarray(self.initial_outputs(self.u.copy()), dtype=float)
            except Exception as exc:
                self._fail("initial outputs", exc)
        return super().get_real(vrs)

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
        except Exception as exc:
            self._fail("exit_initialization_mode", exc)

    def do_step(self, current_time, step_size):
        if self._failure is not None:
            self.log(self._failure, Fmi2Status.error)
            return False
        u_end = self.u.copy()
        u_start = self.u_prev if self.params["input_interpolation"] == "linear" else u_end
        try:
            self.y = np.asarray(self.advance(current_time, step_size, u_start, u_end), dtype=float)
        except Exception as exc:
            self._fail(f"do_step at t={current_time:.9g} s", exc)
            return False
        self.u_prev = u_end
        self.time = current_time + step_size
        return True

    def _get_fmu_state(self):
        return {
            "model_state": copy_state(self.model.state) if self.model is not None else None,
            "u": self.u.copy(), "u_prev": self.u_prev.copy(), "y": self.y.copy(),
            "time": self.time, "initializing": self._initializing, "params": dict(self.params),
            "failure": self._failure,
        }

    def _set_fmu_state(self, state):
        self.params = dict(state["params"])
        self.u = state["u"].copy()
        self.u_prev = state["u_prev"].copy()
        self.y = state["y"].copy()
        self.time = state["time"]
        self._initializing = state["initializing"]
        self._failure = state["failure"]
        if state["model_state"] is not None:
            self._model().state = copy_state(state["model_state"])


def verify_shipped_sources(resources: str | None) -> None:
    """Refuse to run if this process already loaded railcosim modules other than the ones shipped.

    pythonfmu imports FMU code into the host interpreter, so two FMUs built from different railcosim
    sources would silently share whichever module was imported first. A module's digest is taken
    when first verified (its file may be gone later, e.g. an FMU unpacked to a temporary folder).
    """
    if not resources:
        return
    manifest_path = Path(resources) / "railcosim_manifest.json"
    if not manifest_path.is_file():
        return
    for rel, digest in json.loads(manifest_path.read_text()).items():
        module_name = rel[:-3].replace("/", ".").removesuffix(".__init__")
        module = sys.modules.get(module_name)
        if module is None:
            continue
        if module_name not in _LOADED_DIGESTS:
            source = Path(getattr(module, "__file__", "") or "")
            if not source.is_file():
                continue
            _LOADED_DIGESTS[module_name] = hashlib.sha256(source.read_bytes()).hexdigest()
        if _LOADED_DIGESTS[module_name] != digest:
            raise RuntimeError(
                f"FMU resources {resources} ship {rel} with another content than the module {module_name} "
                f"already loaded in this process: rebuild the FMU (railcosim build) or run it in its own process")

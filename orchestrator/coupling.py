"""Coupling algorithms: explicit Jacobi and Gauss-Seidel, and implicit fixed-point coupling.

All schemes keep the vector Y of every instance's outputs at the last accepted communication
point and step from t to t + h. Inputs set before a doStep are the coupling values for t + h
(railcosim FMUs interpolate from their previous inputs, see fmus/fmu_runtime.py).

* ``Jacobi``: every instance reads Y(t), all step in parallel.
* ``GaussSeidel``: instances step in order; each reads the fresh outputs of instances earlier in
  the order and Y(t) of later ones.
* ``Implicit``: the Gauss-Seidel sweep is a map x -> H(x) of the values on the backward (cut)
  connections; every step saves all FMU states, then repeats restore -> sweep until the residual
  H(x) - x satisfies |r| <= tol_abs + rel_tol |H(x)| componentwise (tol_abs per cut variable, see
  CouplingConfig: scaled by its nominal unless set absolutely), with an acceleration scheme proposing
  each new x. Non-convergence raises CouplingError or, on request, is accepted with a warning. The
  inputs set are end-of-step values: FMUs that offer it (a railcosim vendor annotation) interpolate
  them linearly from the last accepted ones, the others hold them over the step.
"""
from __future__ import annotations

import math
from abc import ABC, abstractmethod
from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from orchestrator.acceleration import make_acceleration
from orchestrator.errors import CouplingError, ScenarioError
from orchestrator.scenario import CouplingConfig
from orchestrator.slave import CoSimSlave
from orchestrator.wiring import Wiring

IterationCallback = Callable[[float, int, float, float], None]  # (t, iteration, residual norm, max ratio)

# What a connected input holds at an accepted communication point (CouplingScheme.input_timing):
SAME = "same"  # the source's output at the same point, bit for bit (a forward connection, sequential schemes)
ITERATE = "iterate"  # the accepted coupling iterate of the source output (a cut connection, implicit scheme)
PREVIOUS = "previous"  # the source's output at the previous point (explicit schemes, backward or parallel)


@dataclass
class StepReport:
    """Diagnostics of one macro step."""

    iterations: int = 1
    converged: bool = True
    residual_norm: float = 0.0
    residual_max_ratio: float = 0.0
    relaxation: float = 1.0
    residual_history: list[float] = field(default_factory=list)


class CouplingScheme(ABC):
    """Shared machinery: the accepted output vector, the inputs last set, one ordered sweep."""

    def __init__(self, slaves: dict[str, CoSimSlave], wiring: Wiring, config: CouplingConfig):
        self.slaves, self.wiring, self.config = slaves, wiring, config
        self.Y = np.zeros(wiring.n_outputs)
        self.inputs = {name: np.zeros(len(wiring.inputs[name])) for name in wiring.order}
        self.on_iteration: IterationCallback | None = None
        self._output_slices = {name: slice(wiring.offsets[name], wiring.offsets[name] + len(wiring.outputs[name]))
                               for name in wiring.order}  # each instance's outputs in Y

    forward_timing, backward_timing = SAME, PREVIOUS

    def input_timing(self) -> dict[tuple[str, str], str]:
        """(target instance, input) -> SAME, ITERATE or PREVIOUS: what the input set before the last
        doStep holds relative to its source output, both seen at an accepted communication point."""
        rank = {name: k for k, name in enumerate(self.wiring.order)}
        return {(dst, inp): self.forward_timing if rank[src] < rank[dst] else self.backward_timing
                for src, _, dst, inp in self.wiring.connections}

    def outputs_of(self, name: str, Y: np.ndarray | None = None) -> np.ndarray:
        return (self.Y if Y is None else Y)[self._output_slices[name]]

    def _run(self, name: str, u: np.ndarray, t: float, h: float, rollback: bool, Y_out: np.ndarray) -> None:
        slave = self.slaves[name]
        slave.set_inputs(u)
        self.inputs[name] = u
        slave.do_step(t, h, rollback)
        Y_out[self._output_slices[name]] = slave.get_outputs()

    def sweep(self, t: float, h: float, Y_work: np.ndarray, rollback: bool) -> None:
        """Step all instances in order, each reading Y_work as it stands, writing its outputs into it."""
        for name in self.wiring.order:
            self._run(name, Y_work[self.wiring.gather[name]], t, h, rollback, Y_work)

    @abstractmethod
    def step(self, t: float, h: float) -> StepReport:
        """Advance every instance from t to t + h (s) and update Y."""


class Jacobi(CouplingScheme):
    forward_timing = PREVIOUS

    def step(self, t, h):
        Y_new = self.Y.copy()
        for name in self.wiring.order:
            self._run(name, self.Y[self.wiring.gather[name]], t, h, False, Y_new)
        self.Y = Y_new
        return StepReport()


class GaussSeidel(CouplingScheme):
    def step(self, t, h):
        Y_work = self.Y.copy()
        self.sweep(t, h, Y_work, rollback=False)
        self.Y = Y_work
        return StepReport()


class Implicit(CouplingScheme):
    backward_timing = ITERATE

    def __init__(self, slaves, wiring, config):
        super().__init__(slaves, wiring, config)
        missing = [name for name, s in slaves.items() if not s.can_get_set_state]
        if missing:
            raise ScenarioError([f"coupling.algorithm = 'implicit' rolls every FMU back with get/set FMU state, but "
                                 f"{', '.join(repr(m) for m in missing)} cannot (canGetAndSetFMUstate is false); "
                                 "use coupling.algorithm = 'gauss-seidel' or 'jacobi' with such FMUs"])
        self.cut = wiring.backward_sources()
        self.abs_tol = absolute_tolerances(self.cut, wiring, config)
        for s in slaves.values():
            if hasattr(s, "request_end_of_step_inputs"):
                s.request_end_of_step_inputs()
        self.acceleration = make_acceleration(config.acceleration, config.relaxation, config.iqn_reuse)
        self._history: list[np.ndarray] = []  # the cut outputs H(x) of the last three accepted steps

    def _predict(self) -> np.ndarray:
        """The first iterate of a step: the accepted cut outputs H(x) of the last steps, extrapolated with the
        order of coupling.predictor (as far as the history reaches). H(x) rather than the iterate x: an
        accepted x carries the acceleration's last correction, up to the tolerance off the fixed point, which
        extrapolation amplifies, where H(x) follows the FMUs' states: over lumped_periodic, 45 % of the default
        run's steps converged in one sweep from x (linear), 86 % from H(x) (linear), 92 % (quadratic)."""
        h = self._history
        order = min(PREDICTOR_ORDERS[self.config.predictor], len(h) - 1)
        if order == 2:  # the parabola through the last three, one step on: (1, -3, 3) oldest first
            return 3.0 * (h[-1] - h[-2]) + h[-3]
        if order == 1:
            return 2.0 * h[-1] - h[-2]
        return self.Y[self.cut].copy()

    def step(self, t, h):
        cfg = self.config
        states = {name: s.get_state() for name, s in self.slaves.items()}
        try:
            x = self._predict()
            self.acceleration.begin_step()
            report = StepReport(iterations=0)
            for k in range(1, cfg.max_iterations + 1):
                if k > 1:
                    for name, s in self.slaves.items():
                        s.set_state(states[name])
                Y_work = self.Y.copy()
                Y_work[self.cut] = x
                self.sweep(t, h, Y_work, rollback=True)
                Hx = Y_work[self.cut]
                r = Hx - x
                tol = self.abs_tol + cfg.rel_tol * np.abs(Hx)
                ratio = float((np.abs(r) / tol).max()) if len(r) else 0.0
                norm = math.sqrt(r @ r)  # what np.linalg.norm computes for a vector, without its dispatch
                report.iterations, report.residual_norm, report.residual_max_ratio = k, norm, ratio
                report.residual_history.append(norm)
                report.relaxation = self.acceleration.relaxation
                if self.on_iteration is not None:
                    self.on_iteration(t, k, norm, ratio)
                if ratio <= 1.0:
                    break
                if k == cfg.max_iterations:
                    report.converged = False
                    if cfg.on_nonconvergence == "error":
                        raise CouplingError(t, k, ratio * float(np.max(tol)), float(np.max(tol)))
                    break
                x = self.acceleration.update(x, Hx)
            self.acceleration.end_step()
        finally:
            for name, s in self.slaves.items():
                s.free_state(states[name])
        self.Y = Y_work
        self._history = (self._history + [Hx])[-3:]
        return report


PREDICTOR_ORDERS = {"constant": 0, "linear": 1, "quadratic": 2}  # coupling.predictor -> extrapolation order


def absolute_tolerances(cut: np.ndarray, wiring: Wiring, config: CouplingConfig) -> np.ndarray:
    """Absolute tolerance of each cut variable: its connection's own, else coupling.abs_tol, else
    coupling.nominal_tol times its nominal."""
    nominal = wiring.nominal[cut] if wiring.nominal is not None else np.ones(len(cut))
    default = config.nominal_tol * nominal if config.abs_tol is None else np.full(len(cut), config.abs_tol)
    per_connection = wiring.tolerance or {}
    return np.array([per_connection.get(int(i), d) for i, d in zip(cut, default)], dtype=float)


SCHEMES = {"jacobi": Jacobi, "gauss-seidel": GaussSeidel, "implicit": Implicit}


def make_scheme(slaves: dict[str, CoSimSlave], wiring: Wiring, config: CouplingConfig) -> CouplingScheme:
    """The coupling scheme named in coupling.algorithm."""
    return SCHEMES[config.algorithm](slaves, wiring, config)

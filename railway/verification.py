"""``railcosim verify``: the co-simulation against the monolithic reference of the same models."""
from __future__ import annotations

import copy
from dataclasses import dataclass

import numpy as np

from orchestrator.execution import run_scenario
from railway.monolithic import N_WHEELS, _roles, check_contract_wiring, solve_reference
from orchestrator.observers import MemoryObserver
from orchestrator.scenario import Scenario


@dataclass
class VerificationResult:
    """Force errors relative to the static wheel load, and coupling iteration counts."""

    rms_force_error: float
    max_force_error: float
    mean_iterations: float
    max_iterations: int
    cosim_forces: np.ndarray
    reference_forces: np.ndarray
    times: np.ndarray

    def line(self) -> str:
        return (f"rms_force_error={self.rms_force_error:.3e} max_force_error={self.max_force_error:.3e} "
                f"mean_iterations={self.mean_iterations:.2f} max_iterations={self.max_iterations}")


def cosimulate(scenario: Scenario) -> MemoryObserver:
    """Run the scenario without an MCAP log, keeping every step in memory."""
    scenario = copy.copy(scenario)
    scenario.log = copy.copy(scenario.log)
    scenario.log.enabled = False
    memory = MemoryObserver()
    run_scenario(scenario, [memory])
    return memory


def verify(scenario: Scenario) -> VerificationResult:
    """Run co-simulation and reference; errors = |F_cosim - F_ref| / static wheel load."""
    roles = _roles(scenario)
    memory = cosimulate(scenario)
    wr = roles["wheel_rail"]
    check_contract_wiring(scenario, roles, memory.info.connections)
    reference = solve_reference(scenario)
    F_co = np.column_stack([memory.series(wr, f"wheel[{i}].Fz") for i in range(1, N_WHEELS + 1)])
    err = (F_co - reference.forces) / reference.static_loads.mean()
    iters = [r.iterations for r in memory.reports]
    return VerificationResult(rms_force_error=float(np.sqrt(np.mean(err**2))), max_force_error=float(np.max(np.abs(err))),
                              mean_iterations=float(np.mean(iters)), max_iterations=int(max(iters)),
                              cosim_forces=F_co, reference_forces=reference.forces, times=reference.times)


"""``railcosim verify``: the co-simulation against the monolithic reference of the same models.

Errors: the normal forces relative to the static wheel load; each creep force or moment the scenario
couples (Fx, Fy, Mz) relative to its largest reference value over all wheels and times.
"""
from __future__ import annotations

import copy
from dataclasses import dataclass, field

import numpy as np

from orchestrator.errors import ScenarioError
from orchestrator.execution import run_scenario
from orchestrator.observers import MemoryObserver
from orchestrator.scenario import Scenario
from railway.monolithic import scenario_roles, solve_reference

CREEP_OUTPUTS = ("Fx", "Fy", "Mz")


@dataclass
class VerificationResult:
    """Force errors (normal: of the static wheel load; creep: of each component's peak) and coupling iterations."""

    rms_force_error: float
    max_force_error: float
    mean_iterations: float
    max_iterations: int
    cosim_forces: np.ndarray
    reference_forces: np.ndarray
    times: np.ndarray
    creep_errors: dict[str, float] = field(default_factory=dict)  # max |cosim - reference| / max |reference|
    creep_peaks: dict[str, float] = field(default_factory=dict)  # max |reference| (N, N m for Mz)

    def line(self) -> str:
        creep = "".join(f"max_{k}_error={v:.3e} peak_{k}={self.creep_peaks[k]:.4g} " for k, v in self.creep_errors.items())
        return (f"rms_force_error={self.rms_force_error:.3e} max_force_error={self.max_force_error:.3e} {creep}"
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
    """Run co-simulation and reference on the same wiring; errors of every coupled contact force."""
    wr = scenario_roles(scenario)["wheel_rail"]
    memory = cosimulate(scenario)
    reference = solve_reference(scenario)
    if set(reference.connections) != set(memory.info.connections):
        problem = (f"{scenario.file}: the monolithic reference wired {len(reference.connections)} ports, the "
                   f"co-simulation {len(memory.info.connections)}: a built-in FMU and its reference block differ")
        raise ScenarioError([problem])
    n = reference.forces.shape[1]

    def series(name):
        return np.column_stack([memory.series(wr, f"wheel[{i}].{name}") for i in range(1, n + 1)])

    F_co = series("Fz")
    err = (F_co - reference.forces) / reference.static_loads.mean()
    creep_errors, creep_peaks = {}, {}
    for name in CREEP_OUTPUTS:
        if name in reference.contact:
            peak = float(np.max(np.abs(reference.contact[name])))
            creep_peaks[name] = peak
            creep_errors[name] = float(np.max(np.abs(series(name) - reference.contact[name]))) / peak if peak > 0 else 0.0
    iters = [r.iterations for r in memory.reports]
    return VerificationResult(rms_force_error=float(np.sqrt(np.mean(err**2))), max_force_error=float(np.max(np.abs(err))),
                              mean_iterations=float(np.mean(iters)), max_iterations=int(max(iters)),
                              cosim_forces=F_co, reference_forces=reference.forces, times=reference.times,
                              creep_errors=creep_errors, creep_peaks=creep_peaks)

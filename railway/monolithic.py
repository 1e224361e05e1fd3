"""Monolithic reference: the FMI-free models of a built-in scenario as one ODE, solved by scipy.

Vehicle, track and wheel-rail contact are assembled from the same modules the FMUs ship
(``make_model`` of each adapter module, with the scenario's parameters over the defaults) and
initialised exactly as the co-simulation initialises them; the contact force is an algebraic
function of the states, so the whole system is y' = f(t, y) with no coupling error. Solved with
DOP853 at tight tolerances, it is the reference the coupling algorithms are verified against.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.integrate import solve_ivp

from orchestrator.errors import ScenarioError
from orchestrator.scenario import Scenario

ROLES = ("vehicle", "track", "wheel_rail")
CONTRACT_CONNECTIONS = {  # (source role, output, target role, input), for each wheel index
    ("vehicle", "wheel[{i}].x", "track", "wheel[{i}].x"), ("vehicle", "wheel[{i}].x", "wheel_rail", "wheel[{i}].x"),
    ("vehicle", "wheel[{i}].z", "wheel_rail", "wheel[{i}].z"), ("vehicle", "wheel[{i}].vz", "wheel_rail", "wheel[{i}].vz"),
    ("vehicle", "wheel[{i}].Fz_static", "wheel_rail", "wheel[{i}].Fz_static"),
    ("track", "rail[{i}].z", "wheel_rail", "rail[{i}].z"), ("track", "rail[{i}].vz", "wheel_rail", "rail[{i}].vz"),
    ("wheel_rail", "wheel[{i}].Fz", "vehicle", "wheel[{i}].Fz"), ("wheel_rail", "wheel[{i}].Fz", "track", "wheel[{i}].Fz"),
}
N_WHEELS = 4
SPEED_PROBE_S = 1e-6
MAX_LOOP_PASSES = 60
LOOP_TOLERANCE_N = 1e-7


@dataclass
class ReferenceSolution:
    """Contact forces (N, shape steps+1 x 4) at the communication points times (s)."""

    times: np.ndarray
    forces: np.ndarray
    static_loads: np.ndarray


def _roles(scenario: Scenario) -> dict[str, str]:
    """instance name per role; ScenarioError unless the scenario is one built-in vehicle, track and contact."""
    from fmus.build import FMU_SPECS

    roles: dict[str, str] = {}
    problems = []
    for name, entry in scenario.fmus.items():
        if entry.builtin is None:
            problems.append(f"{scenario.file}: fmus.{name} is an external FMU ({entry.source}); the monolithic "
                            "reference needs the built-in FMI-free models")
            continue
        role = FMU_SPECS[entry.builtin].role
        if role in roles:
            problems.append(f"{scenario.file}: two {role} FMUs ({roles[role]}, {name}); the reference needs one of each")
        roles[role] = name
    missing = [r for r in ROLES if r not in roles]
    if missing:
        problems.append(f"{scenario.file}: the monolithic reference needs a vehicle, a track and a wheel_rail FMU; missing: {', '.join(missing)}")
    if problems:
        raise ScenarioError(problems)
    return roles


def check_contract_wiring(scenario: Scenario, roles: dict[str, str], wired: list[tuple[str, str, str, str]]) -> None:
    """The reference assembles the contract's wiring; refuse a scenario wired differently."""
    expected = {(roles[a], o.format(i=i), roles[b], n.format(i=i))
                for a, o, b, n in CONTRACT_CONNECTIONS for i in range(1, N_WHEELS + 1)}
    got = set(wired)
    if got != expected:
        extra, missing = sorted(got - expected), sorted(expected - got)
        raise ScenarioError([f"{scenario.file}: the monolithic reference assumes the interface contract's wiring; "
                             f"missing {missing[:4]}{'...' if len(missing) > 4 else ''}, extra {extra[:4]}"])


def solve_reference(scenario: Scenario, rtol: float = 1e-9, atol: float = 1e-13) -> ReferenceSolution:
    """Solve the monolithic system of the scenario; forces at every communication point."""
    roles = _roles(scenario)
    models = {}
    for role, name in roles.items():
        from fmus.build import adapter_module
        from fmus.fmu_runtime import single_threaded_blas

        module = adapter_module(scenario.fmus[name].builtin)
        with single_threaded_blas():
            models[role] = module.make_model(module.default_parameters() | scenario.fmus[name].parameters)
    vehicle, track, contact = models["vehicle"], models["track"], models["wheel_rail"]
    t0 = scenario.start_ns * 1e-9
    yv0 = vehicle.state["x"].copy()
    out0 = vehicle.outputs(t0, yv0)
    track.initialize(out0["x"], out0["Fz_static"])
    yt0 = track.state["x"].copy()
    z_r0, _ = track.rail(yt0, out0["x"])
    contact.initialize(out0["z"], z_r0, out0["x"], out0["Fz_static"])
    nv = len(yv0)
    last_forces = [np.asarray(out0["Fz_static"], float)]  # starting guess of the loop at the next call

    def forces(t, y, strict=False):
        """Contact forces at (t, y). The rail deflection may depend on the loads (a track's quasi-static
        correction), so the algebraic loop F = contact(rail(F)) is solved by fixed-point passes.
        Inside the integrator a trial state can be far off (the step is then rejected), so only the
        accepted states at the communication points insist on convergence (strict)."""
        out = vehicle.outputs(t, y[:nv])
        speed = (vehicle.outputs(t + SPEED_PROBE_S, y[:nv])["x"] - out["x"]) / SPEED_PROBE_S
        F = last_forces[0]
        with np.errstate(over="ignore", invalid="ignore"):  # a rejected trial state may overflow
            for _ in range(MAX_LOOP_PASSES):
                z_r, vz_r = track.rail(y[nv:], out["x"], F, speed)
                F_new = contact.evaluate(out["z"], out["vz"], z_r, vz_r, out["x"], speed).force
                change = np.max(np.abs(F_new - F))
                F = F_new
                if change <= LOOP_TOLERANCE_N:
                    break
        if not change <= LOOP_TOLERANCE_N:
            if strict:
                raise RuntimeError(f"monolithic reference: the rail-contact loop did not settle at t={t:.6f} s")
            return F, out["x"]
        last_forces[0] = F
        return F, out["x"]

    def rhs(t, y):
        F, x = forces(t, y)
        return np.concatenate([vehicle.derivative(t, y[:nv], F), track.derivative(t, y[nv:], x, F)])

    times = (scenario.start_ns + np.arange(scenario.n_steps + 1) * scenario.step_ns) * 1e-9
    sol = solve_ivp(rhs, (times[0], times[-1]), np.concatenate([yv0, yt0]), method="DOP853", t_eval=times,
                    rtol=rtol, atol=atol)
    if not sol.success:
        raise RuntimeError(f"monolithic reference failed: {sol.message}")
    F = np.array([forces(t, sol.y[:, k], strict=True)[0] for k, t in enumerate(sol.t)])
    return ReferenceSolution(times=sol.t, forces=F, static_loads=np.asarray(out0["Fz_static"], float))

"""Monolithic reference: the FMI-free models of a built-in scenario as one ODE, solved by scipy.

The blocks (:mod:`railway.reference_blocks`: the vehicle, track and wheel-rail models the FMUs ship,
with the scenario's parameters) are wired by the scenario's own connections, resolved against the
blocks' port tables by the master's ``resolve_wiring``: whatever contract ports a scenario connects
(normal contact only, creep forces both ways, ...) are assembled from that table, not from a fixed
variant. Unconnected inputs keep their start values, as in the co-simulation. The blocks are
initialised as the master initialises the FMUs (initial-output passes until the values repeat, then
``initialize`` in order).

The outputs that depend on inputs directly (the contact forces on the kinematics, a beam track's
quasi-static rail deflection on the loads) form an algebraic loop. It is torn at the contact
block's connected outputs and solved by fixed-point passes at every evaluation, so the states obey
y' = f(t, y) with no coupling error; DOP853 at tight tolerances solves that ODE.
"""
from __future__ import annotations

from dataclasses import dataclass
from types import SimpleNamespace

import numpy as np
from scipy.integrate import solve_ivp

from orchestrator.errors import ScenarioError
from orchestrator.scenario import Scenario
from railway.reference_blocks import Block, make_block

ROLES = ("vehicle", "track", "wheel_rail")
SPEED_PROBE_S = 1e-6
MAX_LOOP_PASSES = 60
MAX_INIT_PASSES = 20
LOOP_TOLERANCE = 1e-7  # N (N m for moments) on the torn contact outputs


@dataclass
class ReferenceSolution:
    """The contact block's connected outputs at the communication points ``times`` (s).

    ``contact`` maps an output name ("Fz", "Fx", ...) to an array (steps + 1, wheels) in its unit.
    """

    times: np.ndarray
    contact: dict[str, np.ndarray]
    static_loads: np.ndarray
    connections: list[tuple[str, str, str, str]]  # as resolved from the scenario: (source, output, target, input)

    @property
    def forces(self) -> np.ndarray:
        """Normal contact forces (N), shape (steps + 1, wheels)."""
        return self.contact["Fz"]


def scenario_roles(scenario: Scenario) -> dict[str, str]:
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


def fmu_parameters(builtin: str) -> dict:
    """Every parameter of a built-in FMU with its default: its model's and the runtime's (input_interpolation)."""
    from fmus.build import adapter_module

    return adapter_module(builtin).default_parameters()


def _description(block: Block, parameters: dict) -> SimpleNamespace:
    """A stand-in for the FMU's modelDescription: the block's ports and the FMU's parameters."""
    variables = [SimpleNamespace(name=n, causality="input", type="Real") for n in block.input_names]
    variables += [SimpleNamespace(name=n, causality="output", type="Real") for n in block.output_names]
    variables += [SimpleNamespace(name=n, causality="parameter", type="String" if isinstance(v, str) else "Real")
                  for n, v in parameters.items()]
    return SimpleNamespace(modelVariables=variables)


def _wheel_port(name: str) -> tuple[str, int, str]:
    """'wheel[3].x' -> ('wheel', 3, 'x')."""
    body, rest = name.split("[", 1)
    index, key = rest.split("].", 1)
    return body, int(index), key


class MonolithicSystem:
    """The scenario's blocks, their wiring and the torn algebraic loop; ``rhs`` is the ODE of all states.

    Signals live in one vector Y of every block's outputs (blocks in the master's order); each block's
    inputs are its start values with the connected entries gathered from Y, as the master gathers them.
    """

    def __init__(self, scenario: Scenario):
        from fmus.build import structured, wheel_count
        from orchestrator.wiring import resolve_wiring

        roles = scenario_roles(scenario)
        role_of = {name: role for role, name in roles.items()}
        self.blocks = {role: make_block(role, (e := scenario.fmus[name]).builtin, e.parameters,
                                        wheel_count(structured(e.builtin, e.structure)))
                       for role, name in roles.items()}
        self.n_wheels = self.blocks["wheel_rail"].n_wheels
        descriptions = {name: _description(self.blocks[role], fmu_parameters(scenario.fmus[name].builtin))
                        for role, name in roles.items()}
        try:
            wiring = resolve_wiring(scenario, descriptions)
        except ScenarioError as exc:
            raise ScenarioError([f"monolithic reference: {p}" for p in exc.problems]) from None
        self.connections = wiring.connections
        self.order = [role_of[name] for name in wiring.order]
        self.offsets, total = {}, 0
        for role in self.order:
            self.offsets[role] = total
            total += len(self.blocks[role].output_names)
        self.n_outputs = total
        self.dst: dict[str, list[int]] = {role: [] for role in ROLES}  # connected input positions per block
        self.src: dict[str, list[int]] = {role: [] for role in ROLES}  # their sources in Y
        tear = set()
        for src, out, dst, inp in wiring.connections:
            s_role, d_role = role_of[src], role_of[dst]
            g = self.offsets[s_role] + self.blocks[s_role].output_names.index(out)
            self.dst[d_role].append(self.blocks[d_role].input_names.index(inp))
            self.src[d_role].append(g)
            if s_role == "wheel_rail" and d_role != "wheel_rail":
                tear.add(g)
        self.tear = np.array(sorted(tear), dtype=int)
        # the connected wheel[i].x inputs of each block: their rates are the wheel speeds it gets
        self.x_inputs = {}
        for role in ROLES:
            ports = [(_wheel_port(self.blocks[role].input_names[k]), g) for k, g in zip(self.dst[role], self.src[role])]
            pairs = [(i, g) for (body, i, key), g in ports if (body, key) == ("wheel", "x")]
            if pairs:
                self.x_inputs[role] = (np.array([i - 1 for i, _ in pairs]), np.array([g for _, g in pairs]))

    # ------------------------------------------------------------------ signals
    def inputs(self, role: str, Y: np.ndarray) -> np.ndarray:
        """Inputs of ``role``'s block from the outputs Y (unconnected inputs: their start values)."""
        u = self.blocks[role].start.copy()
        u[self.dst[role]] = Y[self.src[role]]
        return u

    def _place(self, Y: np.ndarray, role: str, values: np.ndarray) -> None:
        Y[self.offsets[role]:self.offsets[role] + len(values)] = values

    def output_of(self, role: str, name: str, Y: np.ndarray) -> np.ndarray:
        """One output of a block over the wheels: ``name`` 'Fz' gives wheel[1..N].Fz."""
        names = self.blocks[role].output_names
        return Y[[self.offsets[role] + names.index(f"wheel[{i}].{name}") for i in range(1, self.n_wheels + 1)]]

    def input_of(self, role: str, name: str, Y: np.ndarray) -> np.ndarray:
        """One input of a block over the wheels, as gathered from Y."""
        names = self.blocks[role].input_names
        return self.inputs(role, Y)[[names.index(f"wheel[{i}].{name}") for i in range(1, self.n_wheels + 1)]]

    def _states(self, y: np.ndarray) -> dict[str, np.ndarray]:
        return {role: y[a:b] for role, (a, b) in self.slices.items()}

    def _speeds(self, t: float, ys: dict[str, np.ndarray], Y: np.ndarray) -> dict[str, np.ndarray]:
        """Rates of the wheel[i].x inputs of every block: the sources evaluated a probe time later, same state."""
        later = Y.copy()
        for role in self.order:
            if not self.blocks[role].feedthrough:
                self._place(later, role, self.blocks[role].outputs(t + SPEED_PROBE_S, ys[role], self.inputs(role, Y)))
        speeds = {}
        for role, (wheels, g) in self.x_inputs.items():
            v = np.zeros(self.n_wheels)
            v[wheels] = (later[g] - Y[g]) / SPEED_PROBE_S
            speeds[role] = v
        return speeds

    def initialize(self, t0: float) -> None:
        """Initial outputs and states as the master gets them: Gauss-Seidel passes, then initialize in order."""
        Y = np.zeros(self.n_outputs)
        for _ in range(MAX_INIT_PASSES):
            before = Y.copy()
            for role in self.order:
                self._place(Y, role, self.blocks[role].initial_outputs(t0, self.inputs(role, Y)))
            if np.array_equal(Y, before):
                break
        frozen = {role: self.inputs(role, Y) for role in self.order}
        for role in self.order:
            self._place(Y, role, self.blocks[role].initialize(t0, frozen[role]))
        self.guess = Y
        sizes = [self.blocks[role].state0.size for role in ROLES]
        ends = np.cumsum(sizes)
        self.slices = {role: (int(e - n), int(e)) for role, n, e in zip(ROLES, sizes, ends)}
        self.y0 = np.concatenate([self.blocks[role].state0 for role in ROLES])

    def evaluate(self, t: float, y: np.ndarray, strict: bool = False) -> np.ndarray:
        """All outputs Y at (t, y), the loop torn at the contact outputs solved by passes from the last solution.

        A block without feedthrough is evaluated once; a block whose inputs did not change since the
        last pass keeps its outputs. Inside the integrator a trial state can be far off (the step is
        then rejected), so only the accepted states at the communication points insist on
        convergence (strict)."""
        ys = self._states(y)
        Y = self.guess.copy()
        for role in self.order:
            if not self.blocks[role].feedthrough:
                self._place(Y, role, self.blocks[role].outputs(t, ys[role], self.inputs(role, Y)))
        speeds = self._speeds(t, ys, Y)
        last: dict[str, np.ndarray] = {}
        change = np.inf
        with np.errstate(over="ignore", invalid="ignore"):  # a rejected trial state may overflow
            for _ in range(MAX_LOOP_PASSES):
                torn = Y[self.tear]
                for role in self.order:
                    block = self.blocks[role]
                    if not block.feedthrough:
                        continue
                    u = self.inputs(role, Y)
                    if role in last and np.array_equal(u, last[role]):
                        continue
                    self._place(Y, role, block.outputs(t, ys[role], u, speeds.get(role)))
                    last[role] = u
                change = float(np.max(np.abs(Y[self.tear] - torn), initial=0.0))
                if change <= LOOP_TOLERANCE:
                    break
        if change <= LOOP_TOLERANCE:
            self.guess = Y
        elif strict:
            raise RuntimeError(f"monolithic reference: the algebraic loop did not settle at t={t:.6f} s")
        return Y

    def rhs(self, t: float, y: np.ndarray) -> np.ndarray:
        Y = self.evaluate(t, y)
        ys = self._states(y)
        return np.concatenate([self.blocks[role].derivative(t, ys[role], self.inputs(role, Y)) for role in ROLES])


def solve_reference(scenario: Scenario, rtol: float = 1e-9, atol: float = 1e-13) -> ReferenceSolution:
    """Solve the monolithic system of the scenario; the connected contact outputs at every communication point."""
    system = MonolithicSystem(scenario)
    t0 = scenario.start_ns * 1e-9
    system.initialize(t0)
    static_loads = system.input_of("wheel_rail", "Fz_static", system.guess)
    times = (scenario.start_ns + np.arange(scenario.n_steps + 1) * scenario.step_ns) * 1e-9
    # steps no longer than the macro step: the scale on which the co-simulation resolves its inputs (the rail
    # irregularity under a moving wheel), and a bound on the explicit trial steps, which far past DOP853's
    # stability limit overflowed (RuntimeWarnings in the wagon's steady running; 0 with the bound, no dearer)
    sol = solve_ivp(system.rhs, (times[0], times[-1]), system.y0, method="DOP853", t_eval=times, rtol=rtol, atol=atol,
                    max_step=scenario.step_ns * 1e-9)
    if not sol.success:
        raise RuntimeError(f"monolithic reference failed: {sol.message}")
    Ys = [system.evaluate(t, sol.y[:, k], strict=True) for k, t in enumerate(sol.t)]
    contact_names = system.blocks["wheel_rail"].output_names
    coupled = sorted({contact_names[g - system.offsets["wheel_rail"]].split(".", 1)[1] for g in system.tear} or {"Fz"})
    contact = {name: np.array([system.output_of("wheel_rail", name, Y) for Y in Ys]) for name in coupled}
    return ReferenceSolution(times=sol.t, contact=contact, static_loads=static_loads, connections=system.connections)

"""Connections resolved by name against each FMU's modelDescription.xml, checked once before the run.

Patterns: ``instance.wheel[*].z`` pairs with ``instance.wheel[*].Fz`` index by index. Checks:
instance and variable exist (close names suggested), source is an output, target an input, both of
the same connectable type (Real, Integer/Enumeration, Boolean), no input fed twice, every input fed
unless listed in ``fmus.NAME.unconnected_inputs``; parameters exist, and for FMUs from other tools
their values have the declared type and are finite (built-in FMUs' values are checked in full against
their ParameterSpecs by orchestrator.execution.check_builtin_parameters). The master
only works with the index arrays made here, never with value references. Every output of those types
is read and logged, connected or not.
"""
from __future__ import annotations

import difflib
import math
import re
from dataclasses import dataclass

import numpy as np

from fmus.parameters import type_problem
from orchestrator.errors import ScenarioError
from orchestrator.scenario import Scenario

CONNECTABLE = {"Real": "Real", "Integer": "Integer", "Enumeration": "Integer", "Boolean": "Boolean"}


@dataclass
class Wiring:
    """Execution order, ports per instance and the gather indices into the global output vector."""

    order: list[str]
    inputs: dict[str, list[str]]
    outputs: dict[str, list[str]]
    connections: list[tuple[str, str, str, str]]  # (source instance, output, target instance, input)
    offsets: dict[str, int]  # start of each instance's outputs in the global output vector
    gather: dict[str, np.ndarray]  # per instance: global output index feeding each input
    nominal: np.ndarray | None = None  # per global output: its nominal magnitude (FMI default 1)
    tolerance: dict[int, float] | None = None  # global output index -> absolute coupling tolerance set per connection

    @property
    def n_outputs(self) -> int:
        return sum(len(v) for v in self.outputs.values())

    def output_label(self, index: int) -> str:
        """'instance.variable' of a global output index."""
        for name in self.order:
            if self.offsets[name] <= index < self.offsets[name] + len(self.outputs[name]):
                return f"{name}.{self.outputs[name][index - self.offsets[name]]}"
        raise IndexError(index)

    def backward_sources(self) -> np.ndarray:
        """Global output indices read by an instance that runs before (or is) the source: the cut of the loop."""
        rank = {name: k for k, name in enumerate(self.order)}
        cut = set()
        for src, out, dst, _ in self.connections:
            if rank[src] >= rank[dst]:
                cut.add(self.offsets[src] + self.outputs[src].index(out))
        return np.array(sorted(cut), dtype=int)


def _expand(pattern: str, names: list[str]) -> dict[str, str]:
    """Map index -> variable name for a pattern with at most one [*]; '' -> name without wildcard."""
    if "[*]" not in pattern:
        return {"": pattern}
    regex = re.compile(re.escape(pattern).replace(re.escape("[*]"), r"\[(\d+)\]") + "$")
    return {m.group(1): n for n in names if (m := regex.match(n))}


def _indices(names: dict[str, str]) -> str:
    """'[1..8]' for the indices of an expanded [*] pattern that run 1..n, else their sorted list."""
    keys = sorted(names, key=lambda k: (len(k), k))
    if keys and keys == [str(i) for i in range(1, len(keys) + 1)]:
        return f"[1..{len(keys)}]"
    return "[" + ", ".join(keys) + "]"


def _problem_unknown(where: str, ref: str, inst: str, var: str, names) -> str:
    close = difflib.get_close_matches(var, list(names), n=3)
    hint = f"; close: {', '.join(close)}" if close else ""
    return f"{where}: {ref}: FMU instance '{inst}' has no variable '{var}'{hint}"


def _finite_problem(value) -> str | None:
    """A NaN or infinite number where an FMU from another tool expects a parameter value."""
    if isinstance(value, float) and not math.isfinite(value):
        return f"expected a finite number, got {value!r}"
    return None


def _unconnected_input_problems(scenario: Scenario, variables: dict, fed: dict, attempted: set) -> list[str]:
    """Inputs no connection feeds, unless the scenario lists them in fmus.NAME.unconnected_inputs (or a
    connection meant to feed them, ``attempted``, has a problem of its own, reported already)."""
    problems = []
    for name, entry in scenario.fmus.items():
        names = list(variables[name])
        allowed = {var for pattern in entry.unconnected_inputs for var in _expand(pattern, names).values()}
        missing = [v for v, sv in variables[name].items()
                   if sv.causality == "input" and (name, v) not in fed and (name, v) not in attempted
                   and v not in allowed]
        if missing:
            problems.append(f"{scenario.where(f'fmus.{name}')}: input{'s' if len(missing) > 1 else ''} of '{name}' "
                            f"not connected: {', '.join(missing)}; connect them in [[connections]], or list them in "
                            f"fmus.{name}.unconnected_inputs (names or [*] patterns) to leave them at their start values")
    return problems


def resolve_wiring(scenario: Scenario, model_descriptions: dict) -> Wiring:
    """Resolve and check all connections and parameters; raises ScenarioError listing every problem."""
    where = scenario.where("connections")
    problems: list[str] = []
    variables = {name: {v.name: v for v in md.modelVariables} for name, md in model_descriptions.items()}

    for name, entry in scenario.fmus.items():
        vars_ = variables[name]
        for pname, value in entry.parameters.items():
            where = scenario.where(f"fmus.{name}.parameters.{pname}")
            var = vars_.get(pname)
            params = [v for v, sv in vars_.items() if sv.causality == "parameter"]
            if var is None or var.causality != "parameter":
                close = difflib.get_close_matches(pname, params, n=3)
                hint = f"; close: {', '.join(close)}" if close else f"; parameters: {', '.join(sorted(params))}"
                problems.append(f"{where}: fmus.{name}.parameters.{pname}: FMU '{entry.source}' has no parameter '{pname}'{hint}")
            elif entry.builtin is None and (problem := type_problem(value, var.type) or _finite_problem(value)):
                problems.append(f"{where}: fmus.{name}.parameters.{pname}: {problem}")

    where = scenario.where("connections")
    connections: list[tuple[str, str, str, str]] = []
    fed: dict[tuple[str, str], str] = {}
    attempted: set[tuple[str, str]] = set()  # inputs a connection names, whether or not it resolves
    tolerances: dict[tuple[str, str], float] = {}
    for k, (src_ref, dst_ref, *tol) in enumerate(scenario.connections):
        src_inst, src_pat = src_ref.split(".", 1)
        dst_inst, dst_pat = dst_ref.split(".", 1)
        src_names, dst_names = _expand(src_pat, list(variables[src_inst])), _expand(dst_pat, list(variables[dst_inst]))
        attempted.update((dst_inst, d) for d in dst_names.values())
        label = f"connection {src_ref} -> {dst_ref}"
        if not src_names:
            problems.append(f"{where}: {label}: no variable of '{src_inst}' matches {src_pat}")
            continue
        if not dst_names:
            problems.append(f"{where}: {label}: no variable of '{dst_inst}' matches {dst_pat}")
            continue
        if set(src_names) != set(dst_names):
            problems.append(f"{where}: {label}: the [*] indices differ: {src_inst} has {_indices(src_names)}, "
                            f"{dst_inst} has {_indices(dst_names)} (FMUs built for different counts?)")
            continue
        for idx in sorted(src_names):
            s, d = src_names[idx], dst_names[idx]
            sv, dv = variables[src_inst].get(s), variables[dst_inst].get(d)
            if sv is None:
                problems.append(_problem_unknown(where, label, src_inst, s, variables[src_inst]))
                continue
            if dv is None:
                problems.append(_problem_unknown(where, label, dst_inst, d, variables[dst_inst]))
                continue
            if sv.causality != "output":
                problems.append(f"{where}: {label}: source {src_inst}.{s} is an {sv.causality}, not an output")
            if dv.causality != "input":
                problems.append(f"{where}: {label}: target {dst_inst}.{d} is an {dv.causality}, not an input")
            if sv.type not in CONNECTABLE or CONNECTABLE.get(sv.type) != CONNECTABLE.get(dv.type):
                problems.append(f"{where}: {label}: {src_inst}.{s} ({sv.type}) -> {dst_inst}.{d} ({dv.type}): "
                                "a connection joins two variables of one type: Real, Integer (or Enumeration) or Boolean")
            if (dst_inst, d) in fed:
                problems.append(f"{where}: {label}: input {dst_inst}.{d} is already fed by {fed[(dst_inst, d)]}")
            fed[(dst_inst, d)] = f"{src_inst}.{s}"
            connections.append((src_inst, s, dst_inst, d))
            if tol and tol[0] is not None:
                tolerances[(src_inst, s)] = float(tol[0])

    problems += _unconnected_input_problems(scenario, variables, fed, attempted)
    order = scenario.coupling.order or list(scenario.fmus)
    if problems:
        raise ScenarioError(problems)

    outputs = {name: [v for v, sv in variables[name].items() if sv.causality == "output" and sv.type in CONNECTABLE]
               for name in order}
    offsets, total = {}, 0
    for name in order:
        offsets[name] = total
        total += len(outputs[name])
    inputs = {name: [] for name in order}
    gather = {name: [] for name in order}
    for src, out, dst, inp in connections:
        inputs[dst].append(inp)
        gather[dst].append(offsets[src] + outputs[src].index(out))
    nominal = np.array([_nominal(variables[name][v]) for name in order for v in outputs[name]])
    return Wiring(order=order, inputs=inputs, outputs=outputs, connections=connections, offsets=offsets,
                  gather={k: np.array(v, dtype=int) for k, v in gather.items()}, nominal=nominal,
                  tolerance={offsets[i] + outputs[i].index(v): t for (i, v), t in tolerances.items()})


def _nominal(var) -> float:
    """|nominal| of a model variable, 1 where it declares none (the FMI default) or zero."""
    value = getattr(var, "nominal", None)
    try:
        value = abs(float(value))
    except (TypeError, ValueError):
        return 1.0
    return value if np.isfinite(value) and value > 0 else 1.0

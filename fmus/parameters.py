"""Declared FMU parameters: one ``ParameterSpec`` per parameter, and the check of values against them.

A spec carries the default, the SI unit as an FMI unit name ('m', 'kg', 'N/m', 'N.s/m', 'kg.m2',
'Pa', 'Hz', 'rad', ...; '' for dimensionless numbers and text), a description, and what a value
must be. The FMI type follows the default's Python type: bool -> Boolean, int -> Integer,
float -> Real, str -> String. Numbers are always finite; bounds may be open or closed at either
end; strings may be limited to a tuple of choices. Every built-in FMU declares its parameters this
way (``parameter_specs()`` of its adapter module); the master checks scenario values with
``parameter_problems`` before a run, and the FMU checks them again before it builds its model.
"""
from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

FMI_TYPES = {bool: "Boolean", int: "Integer", float: "Real", str: "String"}
_EXPECTED_TYPE = {"Boolean": "a Boolean (true or false)", "Integer": "an Integer (a whole number, no decimal point)",
                  "Enumeration": "an Enumeration value (a whole number)", "Real": "a Real (a number)",
                  "String": "a String (text in quotes)"}


def type_problem(value: Any, fmi_type: str) -> str | None:
    """What is wrong with ``value`` as a value of the FMI type, or None (Reals accept ints, not booleans)."""
    whole = isinstance(value, int) and not isinstance(value, bool)
    ok = {"Boolean": isinstance(value, bool), "Integer": whole, "Enumeration": whole,
          "Real": whole or isinstance(value, float), "String": isinstance(value, str)}[fmi_type]
    return None if ok else f"expected {_EXPECTED_TYPE[fmi_type]}, got {value!r}"


@dataclass(frozen=True)
class ParameterSpec:
    """One FMU parameter: default, unit, description and the values it accepts.

    ``low``/``high`` bound numbers (None: unbounded), inclusive unless ``low_open``/``high_open``;
    ``choices`` lists the accepted strings (empty: any string). A spec whose own default it would
    reject is a programming error (ValueError at declaration).
    """

    default: bool | int | float | str
    unit: str
    description: str
    low: float | None = None
    high: float | None = None
    low_open: bool = False
    high_open: bool = False
    choices: tuple[str, ...] = ()

    def __post_init__(self):
        if type(self.default) not in FMI_TYPES:
            raise ValueError(f"parameter default {self.default!r}: expected bool, int, float or str")
        if not self.description.strip():
            raise ValueError(f"parameter with default {self.default!r} has no description")
        if self.choices and self.fmi_type != "String":
            raise ValueError(f"choices {self.choices} given for a {self.fmi_type} parameter")
        if (self.low is not None or self.high is not None) and self.fmi_type not in ("Real", "Integer"):
            raise ValueError(f"bounds given for a {self.fmi_type} parameter")
        problem = self.problem(self.default)
        if problem:
            raise ValueError(f"parameter default {self.default!r} violates its own spec: {problem}")

    @property
    def fmi_type(self) -> str:
        return FMI_TYPES[type(self.default)]

    def expected(self) -> str:
        """The accepted values in words, e.g. 'a number in (0, inf) kg'."""
        if self.choices:
            return "one of " + ", ".join(repr(c) for c in self.choices)
        if self.fmi_type not in ("Real", "Integer"):
            return _EXPECTED_TYPE[self.fmi_type]
        kind = "a finite number" if self.fmi_type == "Real" else "a whole number"
        if self.low is None and self.high is None:
            return f"{kind}{' ' + self.unit if self.unit else ''}"
        lo = "(-inf" if self.low is None else f"{'(' if self.low_open else '['}{self.low:g}"
        hi = "inf)" if self.high is None else f"{self.high:g}{')' if self.high_open else ']'}"
        return f"{kind} in {lo}, {hi}{' ' + self.unit if self.unit else ''}"

    def problem(self, value: Any) -> str | None:
        """What is wrong with ``value`` for this parameter ('expected ..., got ...'), or None."""
        wrong_type = type_problem(value, self.fmi_type)
        if wrong_type:
            return wrong_type
        if self.fmi_type in ("Real", "Integer"):
            x = float(value)
            if not (math.isfinite(x)
                    and (self.low is None or (x > self.low if self.low_open else x >= self.low))
                    and (self.high is None or (x < self.high if self.high_open else x <= self.high))):
                return f"expected {self.expected()}, got {value!r}"
        if self.choices and value not in self.choices:
            return f"expected {self.expected()}, got {value!r}"
        return None


def parameter_problems(values: Mapping[str, Any], specs: Mapping[str, ParameterSpec]) -> list[str]:
    """Every problem of ``values`` against ``specs`` as 'name: expected ..., got ...'.

    Names without a spec are not checked here: the caller reports unknown names with its context.
    """
    out = []
    for name, value in values.items():
        spec = specs.get(name)
        problem = spec.problem(value) if spec is not None else None
        if problem:
            out.append(f"{name}: {problem}")
    return out


def require_valid(values: Mapping[str, Any], specs: Mapping[str, ParameterSpec], model: str) -> None:
    """Raise ValueError listing every problem of ``values`` (named ``model`` in the message)."""
    problems = parameter_problems(values, specs)
    if problems:
        raise ValueError(f"{model} parameter " + "; ".join(problems))


def defaults(specs: Mapping[str, ParameterSpec]) -> dict[str, Any]:
    """Parameter name -> default value."""
    return {name: spec.default for name, spec in specs.items()}


def positive(default: float, unit: str, description: str) -> ParameterSpec:
    """A Real that must be > 0."""
    return ParameterSpec(float(default), unit, description, low=0.0, low_open=True)


def non_negative(default: float, unit: str, description: str) -> ParameterSpec:
    """A Real that must be >= 0."""
    return ParameterSpec(float(default), unit, description, low=0.0)


def real(default: float, unit: str, description: str) -> ParameterSpec:
    """A finite Real of either sign (a position, an offset)."""
    return ParameterSpec(float(default), unit, description)


def count(default: int, description: str, low: int = 1) -> ParameterSpec:
    """An Integer count, at least ``low``."""
    return ParameterSpec(int(default), "", description, low=low)


def flag(default: bool, description: str) -> ParameterSpec:
    """A Boolean switch."""
    return ParameterSpec(bool(default), "", description)


def choice(default: str, choices: tuple[str, ...], description: str) -> ParameterSpec:
    """A String limited to named options."""
    return ParameterSpec(default, "", description, choices=tuple(choices))

"""The error hierarchy of the master; every boundary translates its failures into one of these once."""
from __future__ import annotations


class RailcosimError(Exception):
    """Base of every error the user can act on."""


class ScenarioError(RailcosimError):
    """Problems found before the run: each names the file, the key and what was expected."""

    def __init__(self, problems: list[str]):
        self.problems = list(problems)
        super().__init__("\n".join(f"  - {p}" for p in self.problems))

    def __str__(self) -> str:
        n = len(self.problems)
        return f"{n} problem{'s' if n != 1 else ''} in the scenario:\n" + super().__str__()


class FmuError(RailcosimError):
    """An FMI call that returned an error status."""

    def __init__(self, instance: str, function: str, status: str, messages: list[str] | None = None,
                 time_s: float | None = None):
        self.instance, self.function, self.status, self.time_s = instance, function, status, time_s
        self.messages = list(messages or [])
        detail = "".join(f"\n    {m}" for m in self.messages[-5:])
        at = f" at t={time_s:.9g} s" if time_s is not None else ""
        super().__init__(f"FMU instance '{instance}': {function}{at} returned {status}{detail}")


class CouplingError(RailcosimError):
    """The coupling iteration did not converge within its iteration limit."""

    def __init__(self, time_s: float, iterations: int, residual: float, tolerance: float):
        self.time_s, self.iterations, self.residual, self.tolerance = time_s, iterations, residual, tolerance
        super().__init__(
            f"coupling did not converge in the step starting at t={time_s:.6f} s: after {iterations} iterations "
            f"the largest residual/tolerance ratio is {residual / tolerance:.3g}; try a smaller step, another "
            "acceleration (coupling.acceleration = \"iqn-ils\"), more iterations, or coupling.on_nonconvergence = \"warn\"")


class SimulationTerminated(RailcosimError):
    """An FMU ended the simulation (fmi2Discard with fmi2Terminated): the run stops cleanly at that time."""

    def __init__(self, instance: str, time_s: float, messages: list[str] | None = None):
        self.instance, self.time_s = instance, time_s
        self.messages = list(messages or [])
        detail = f": {self.messages[-1]}" if self.messages else ""
        super().__init__(f"FMU instance '{instance}' requested the end of the simulation in the step from "
                         f"t={time_s:.9g} s{detail}")


class InputWarning(UserWarning):
    """Something in the input that is ignored as its standard specifies (e.g. an SSP parameter that matches
    no FMU variable); the CLI prints it as one line and the run goes on."""

"""Test FMU: a static-spring track (interface contract ports) whose doStep fails at a chosen step."""
from pythonfmu import Fmi2Causality, Fmi2Initial, Fmi2Slave, Fmi2Variability, Integer, Real
from pythonfmu.enums import Fmi2Status

from fmus.fmu_runtime import balance_pythonfmu_module_dict


class FailingTrack(Fmi2Slave):
    """rail[i].z = wheel[i].Fz / stiffness; the doStep number fail_at_step (1-based) fails.

    It fails the FMI way (error logged, doStep returns false): an exception raised into pythonfmu
    0.7.0 corrupts the host's heap (see fmus/fmu_runtime.py).
    """

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        balance_pythonfmu_module_dict(__name__)
        self.fail_at_step = 5
        self.steps_done = 0
        self.stiffness = 2.03e8
        self.register_variable(Integer("fail_at_step", causality=Fmi2Causality.parameter, variability=Fmi2Variability.fixed))
        self.register_variable(Integer("steps_done", causality=Fmi2Causality.local, variability=Fmi2Variability.discrete))
        self.register_variable(Real("stiffness", causality=Fmi2Causality.parameter, variability=Fmi2Variability.fixed))
        self.F = [115e3] * 4
        self.x = [0.0] * 4
        for i in range(4):
            self.register_variable(Real(f"wheel[{i + 1}].x", causality=Fmi2Causality.input, start=0.0,
                                        getter=lambda i=i: self.x[i], setter=lambda v, i=i: self.x.__setitem__(i, v)))
        for i in range(4):
            self.register_variable(Real(f"wheel[{i + 1}].Fz", causality=Fmi2Causality.input, start=115e3,
                                        getter=lambda i=i: self.F[i], setter=lambda v, i=i: self.F.__setitem__(i, v)))
        for i in range(4):
            self.register_variable(Real(f"rail[{i + 1}].z", causality=Fmi2Causality.output, initial=Fmi2Initial.exact,
                                        getter=lambda i=i: self.F[i] / self.stiffness))
        for i in range(4):
            self.register_variable(Real(f"rail[{i + 1}].vz", causality=Fmi2Causality.output, initial=Fmi2Initial.exact,
                                        getter=lambda: 0.0))

    def do_step(self, current_time, step_size):
        self.steps_done += 1
        if self.steps_done == self.fail_at_step:
            self.log(f"deliberate failure in step {self.steps_done}", Fmi2Status.error)
            return False
        return True

    def _get_fmu_state(self):
        return {"F": list(self.F), "x": list(self.x), "steps_done": self.steps_done}

    def _set_fmu_state(self, state):
        self.F, self.x, self.steps_done = list(state["F"]), list(state["x"]), state["steps_done"]

"""Test FMU for fault injection: a static-spring track (interface contract ports) that misbehaves at a chosen step.

rail[i].z = wheel[i].Fz / stiffness. At doStep number ``fault_at_step`` (1-based) it does what
``fault`` says: 0 nothing, 1 return NaN outputs from then on, 2 hang (sleep for ``hang_s``, after
creating the file named by $RAILCOSIM_TEST_HANG_MARKER if set), 3 end the whole process with exit
code 3 (os._exit, as a crashing native FMU would), 4 fail the FMI way (an error logged, doStep
returns false). It never raises into pythonfmu: an exception raised into pythonfmu 0.7.0 corrupts
the host's heap (see fmus/fmu_runtime.py).
"""
import math
import os
import time

from pythonfmu import Fmi2Causality, Fmi2Initial, Fmi2Slave, Fmi2Variability, Integer, Real
from pythonfmu.enums import Fmi2Status

from fmus.fmu_runtime import balance_pythonfmu_module_dict

NONE, NAN, HANG, EXIT, ERROR = 0, 1, 2, 3, 4


class FaultyTrack(Fmi2Slave):
    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        balance_pythonfmu_module_dict(__name__)
        self.fault = NONE
        self.fault_at_step = 5
        self.hang_s = 3600.0
        self.steps_done = 0
        self.stiffness = 2.03e8
        self.broken = False
        self.register_variable(Integer("fault", causality=Fmi2Causality.parameter, variability=Fmi2Variability.fixed))
        self.register_variable(Integer("fault_at_step", causality=Fmi2Causality.parameter, variability=Fmi2Variability.fixed))
        self.register_variable(Real("hang_s", causality=Fmi2Causality.parameter, variability=Fmi2Variability.fixed))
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
                                        getter=lambda i=i: math.nan if self.broken else self.F[i] / self.stiffness))
        for i in range(4):
            self.register_variable(Real(f"rail[{i + 1}].vz", causality=Fmi2Causality.output, initial=Fmi2Initial.exact,
                                        getter=lambda: 0.0))

    def do_step(self, current_time, step_size):
        self.steps_done += 1
        if self.steps_done == self.fault_at_step:
            if self.fault == NAN:
                self.broken = True
            elif self.fault == HANG:
                marker = os.environ.get("RAILCOSIM_TEST_HANG_MARKER")
                if marker:  # lets a test send signals while this call is in progress
                    open(marker, "w").close()
                time.sleep(self.hang_s)
            elif self.fault == EXIT:
                os._exit(3)
            elif self.fault == ERROR:
                self.log(f"deliberate failure in step {self.steps_done}", Fmi2Status.error)
                return False
        return True

    def _get_fmu_state(self):
        return {"F": list(self.F), "x": list(self.x), "steps_done": self.steps_done, "broken": self.broken}

    def _set_fmu_state(self, state):
        self.F, self.x = list(state["F"]), list(state["x"])
        self.steps_done, self.broken = state["steps_done"], state["broken"]

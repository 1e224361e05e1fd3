"""FMU adapter of the rail on a continuous Winkler foundation (track model ``winkler``)."""
from __future__ import annotations

import numpy as np

from fmus.fmu_runtime import RailcosimSlave
from fmus.track.winkler_model import N_WHEELS, WinklerTrack, winkler_parameters


FMU_NAME = "winkler"
FMU_ROLE = "track"
FMU_SUMMARY = "Euler-Bernoulli rails on a continuous Winkler foundation (analytical check), modal with static correction"


def default_parameters() -> dict:
    return winkler_parameters()


def make_model(params: dict) -> WinklerTrack:
    return WinklerTrack({k: float(v) for k, v in params.items() if k in winkler_parameters()})


class WinklerTrackFmu(RailcosimSlave):
    """Two Euler-Bernoulli rails on a Winkler foundation (modal), loaded by four moving wheels."""

    description = "railcosim winkler: Euler-Bernoulli rails on a continuous Winkler foundation, modal, vertical"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        for name, value in default_parameters().items():
            self.add_parameter(name, value, f"winkler track parameter {name}")
        for i in range(1, N_WHEELS + 1):
            self.add_input(f"wheel[{i}].x", 0.0, f"[m] position of wheel {i} along the track")
        for i in range(1, N_WHEELS + 1):
            self.add_input(f"wheel[{i}].Fz", 115e3, f"[N] load of wheel {i} on the rail, compression positive")
        for i in range(1, N_WHEELS + 1):
            self.add_output(f"rail[{i}].z", f"[m] rail displacement under wheel {i}, positive downward")
        for i in range(1, N_WHEELS + 1):
            self.add_output(f"rail[{i}].vz", f"[m/s] rate of the rail displacement under wheel {i}, positive downward")

    def build_model(self):
        return make_model(self.params)

    def _outputs(self) -> np.ndarray:
        return np.concatenate(self.model.rail(self.model.state["x"], self.u[:N_WHEELS]))

    def initial_outputs(self, u):
        self.model.initialize(u[:N_WHEELS], u[N_WHEELS:])
        return self._outputs()

    def initialize(self, u):
        return self.initial_outputs(u)

    def advance(self, t, h, u_start, u_end):
        self.model.advance(t, h, u_start[:N_WHEELS], u_end[:N_WHEELS], u_start[N_WHEELS:], u_end[N_WHEELS:])
        return self._outputs()

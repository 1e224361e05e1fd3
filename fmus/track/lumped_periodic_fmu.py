"""FMU adapter of the lumped periodic track (track model ``lumped_periodic``)."""
from __future__ import annotations

import numpy as np

from fmus.fmu_runtime import RailcosimSlave
from fmus.track.lumped_periodic_model import N_WHEELS, LumpedPeriodicTrack, lumped_periodic_parameters


FMU_NAME = "lumped_periodic"
FMU_ROLE = "track"
FMU_SUMMARY = "lumped rail-pad-sleeper-ballast track with support varying over the sleepers"


def default_parameters() -> dict:
    return lumped_periodic_parameters()


def make_model(params: dict) -> LumpedPeriodicTrack:
    return LumpedPeriodicTrack({k: float(v) for k, v in params.items() if k in lumped_periodic_parameters()})


class LumpedPeriodicTrackFmu(RailcosimSlave):
    """Rail-pad-sleeper-ballast oscillator under each wheel, support varying over the sleepers."""

    description = "railcosim lumped_periodic: lumped track with periodically varying support, vertical"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        for name, value in default_parameters().items():
            self.add_parameter(name, value, f"lumped track parameter {name}")
        for i in range(1, N_WHEELS + 1):
            self.add_input(f"wheel[{i}].x", 0.0, f"[m] position of wheel {i} along the track")
        for i in range(1, N_WHEELS + 1):
            self.add_input(f"wheel[{i}].Fz", 115e3, f"[N] load of wheel {i} on the rail, compression positive")
        for i in range(1, N_WHEELS + 1):
            self.add_output(f"rail[{i}].z", f"[m] rail displacement under wheel {i}, positive downward")
        for i in range(1, N_WHEELS + 1):
            self.add_output(f"rail[{i}].vz", f"[m/s] rail velocity under wheel {i}, positive downward")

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

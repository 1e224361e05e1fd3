"""FMU adapter of the rail on a continuous Winkler foundation (track model ``winkler``)."""
from __future__ import annotations

from fmus.fmu_runtime import COMMON_PARAMETER_SPECS, DEFAULT_WHEELS
from fmus.parameters import defaults
from fmus.track.track_adapter import TrackAdapter, require_default_wheels
from fmus.track.winkler_model import WinklerTrack, winkler_parameter_specs

FMU_NAME = "winkler"
FMU_ROLE = "track"
FMU_SUMMARY = "Euler-Bernoulli rails on a continuous Winkler foundation (analytical check), modal with static correction"


def parameter_specs() -> dict:
    """Every FMU parameter: the runtime's plus the model's."""
    return COMMON_PARAMETER_SPECS | winkler_parameter_specs()


def default_parameters() -> dict:
    return defaults(parameter_specs())


def make_model(params: dict, n_wheels: int = DEFAULT_WHEELS) -> WinklerTrack:
    require_default_wheels(n_wheels)
    specs = winkler_parameter_specs()
    return WinklerTrack({k: v for k, v in params.items() if k in specs})


class WinklerTrackFmu(TrackAdapter):
    """Two Euler-Bernoulli rails on a Winkler foundation (modal), loaded by four moving wheels."""

    description = "railcosim winkler: Euler-Bernoulli rails on a continuous Winkler foundation, modal, vertical"
    direct_feedthrough = True  # static correction: the rail deflection follows the present loads
    model_factory = staticmethod(make_model)
    model_parameter_specs = staticmethod(winkler_parameter_specs)

"""FMU adapter of the rail on a continuous Winkler foundation (track model ``winkler``)."""
from __future__ import annotations

from fmus.track.track_adapter import TrackAdapter
from fmus.track.winkler_model import WinklerTrack, winkler_parameters


FMU_NAME = "winkler"
FMU_ROLE = "track"
FMU_SUMMARY = "Euler-Bernoulli rails on a continuous Winkler foundation (analytical check), modal with static correction"


def default_parameters() -> dict:
    return winkler_parameters()


def make_model(params: dict) -> WinklerTrack:
    return WinklerTrack({k: float(v) for k, v in params.items() if k in winkler_parameters()})


class WinklerTrackFmu(TrackAdapter):
    """Two Euler-Bernoulli rails on a Winkler foundation (modal), loaded by four moving wheels."""

    description = "railcosim winkler: Euler-Bernoulli rails on a continuous Winkler foundation, modal, vertical"
    direct_feedthrough = True  # static correction: the rail deflection follows the present loads
    model_factory = staticmethod(make_model)
    parameter_defaults = staticmethod(default_parameters)

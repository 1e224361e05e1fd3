"""FMU adapter of the lumped periodic track (track model ``lumped_periodic``)."""
from __future__ import annotations

from fmus.track.track_adapter import TrackAdapter
from fmus.track.lumped_periodic_model import LumpedPeriodicTrack, lumped_periodic_parameters


FMU_NAME = "lumped_periodic"
FMU_ROLE = "track"
FMU_SUMMARY = "lumped rail-pad-sleeper-ballast track with support varying over the sleepers"


def default_parameters() -> dict:
    return lumped_periodic_parameters()


def make_model(params: dict) -> LumpedPeriodicTrack:
    return LumpedPeriodicTrack({k: float(v) for k, v in params.items() if k in lumped_periodic_parameters()})


class LumpedPeriodicTrackFmu(TrackAdapter):
    """Rail-pad-sleeper-ballast oscillator under each wheel, support varying over the sleepers."""

    description = "railcosim lumped_periodic: lumped track with periodically varying support, vertical"
    model_factory = staticmethod(make_model)
    parameter_defaults = staticmethod(default_parameters)

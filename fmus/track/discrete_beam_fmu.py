"""FMU adapter of the discretely supported Timoshenko rail (track model ``discrete_beam``)."""
from __future__ import annotations

from fmus.track.track_adapter import TrackAdapter
from fmus.track.discrete_beam_model import DiscreteBeamTrack, discrete_beam_parameters


FMU_NAME = "discrete_beam"
FMU_ROLE = "track"
FMU_SUMMARY = "Timoshenko rails on discrete pad-sleeper-ballast supports, modal superposition with static correction"


def default_parameters() -> dict:
    return discrete_beam_parameters()


def make_model(params: dict) -> DiscreteBeamTrack:
    return DiscreteBeamTrack({k: float(v) for k, v in params.items() if k in discrete_beam_parameters()})


class DiscreteBeamTrackFmu(TrackAdapter):
    """Two discretely supported Timoshenko rails (modal), loaded by four moving wheels."""

    description = "railcosim discrete_beam: Timoshenko rails on discrete supports, modal, vertical"
    direct_feedthrough = True  # static correction: the rail deflection follows the present loads
    model_factory = staticmethod(make_model)
    parameter_defaults = staticmethod(default_parameters)

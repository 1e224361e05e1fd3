"""FMU adapter of the discretely supported Timoshenko rail (track model ``discrete_beam``)."""
from __future__ import annotations

from fmus.fmu_runtime import COMMON_PARAMETER_SPECS, DEFAULT_WHEELS
from fmus.parameters import defaults
from fmus.track.discrete_beam_model import DiscreteBeamTrack, discrete_beam_parameter_specs
from fmus.track.lateral_track import beam_lateral_parameter_specs, lateral_parameters
from fmus.track.track_adapter import TrackAdapter, require_default_wheels

FMU_NAME = "discrete_beam"
FMU_ROLE = "track"
FMU_SUMMARY = "Timoshenko rails on discrete pad-sleeper-ballast supports, modal superposition with static correction"


def parameter_specs() -> dict:
    """Every FMU parameter: the runtime's plus the model's."""
    return COMMON_PARAMETER_SPECS | model_parameter_specs()


def model_parameter_specs() -> dict:
    """The model's parameters: the vertical rail and supports', then the lateral ones."""
    return discrete_beam_parameter_specs() | beam_lateral_parameter_specs()


def default_parameters() -> dict:
    return defaults(parameter_specs())


def make_model(params: dict, n_wheels: int = DEFAULT_WHEELS) -> DiscreteBeamTrack:
    require_default_wheels(n_wheels)
    specs = discrete_beam_parameter_specs()
    return DiscreteBeamTrack({k: v for k, v in params.items() if k in specs})


def make_lateral_model(params: dict) -> DiscreteBeamTrack:
    """The lateral rail: the same beam model with the rail's lateral bending properties and lateral supports."""
    specs = model_parameter_specs()
    return DiscreteBeamTrack(lateral_parameters({k: v for k, v in params.items() if k in specs},
                                                beam_lateral_parameter_specs()))


class DiscreteBeamTrackFmu(TrackAdapter):
    """Two discretely supported Timoshenko rails (modal), loaded by four moving wheels."""

    description = "railcosim discrete_beam: Timoshenko rails on discrete supports, modal, vertical and lateral"
    direct_feedthrough = True  # static correction: the rail deflection follows the present loads
    model_factory = staticmethod(make_model)
    lateral_factory = staticmethod(make_lateral_model)
    model_parameter_specs = staticmethod(model_parameter_specs)

"""FMU adapter of the lumped periodic track (track model ``lumped_periodic``)."""
from __future__ import annotations

from fmus.fmu_runtime import COMMON_PARAMETER_SPECS, DEFAULT_WHEELS
from fmus.parameters import defaults
from fmus.track.lateral_track import lateral_parameters, lumped_lateral_parameter_specs
from fmus.track.lumped_periodic_model import LumpedPeriodicTrack, lumped_periodic_parameter_specs
from fmus.track.track_adapter import TrackAdapter, require_default_wheels

FMU_NAME = "lumped_periodic"
FMU_ROLE = "track"
FMU_SUMMARY = "lumped rail-pad-sleeper-ballast track with support varying over the sleepers"


def parameter_specs() -> dict:
    """Every FMU parameter: the runtime's plus the model's."""
    return COMMON_PARAMETER_SPECS | model_parameter_specs()


def model_parameter_specs() -> dict:
    """The model's parameters: the vertical oscillators', then the lateral ones."""
    return lumped_periodic_parameter_specs() | lumped_lateral_parameter_specs()


def default_parameters() -> dict:
    return defaults(parameter_specs())


def make_model(params: dict, n_wheels: int = DEFAULT_WHEELS) -> LumpedPeriodicTrack:
    require_default_wheels(n_wheels)
    specs = lumped_periodic_parameter_specs()
    return LumpedPeriodicTrack({k: v for k, v in params.items() if k in specs})


def make_lateral_model(params: dict) -> LumpedPeriodicTrack:
    """The lateral oscillator under each wheel: the same model with the lateral effective rail and supports."""
    specs = model_parameter_specs()
    return LumpedPeriodicTrack(lateral_parameters({k: v for k, v in params.items() if k in specs},
                                                  lumped_lateral_parameter_specs()))


class LumpedPeriodicTrackFmu(TrackAdapter):
    """Rail-pad-sleeper-ballast oscillator under each wheel, support varying over the sleepers."""

    description = "railcosim lumped_periodic: lumped track with periodically varying support, vertical and lateral"
    model_factory = staticmethod(make_model)
    lateral_factory = staticmethod(make_lateral_model)
    model_parameter_specs = staticmethod(model_parameter_specs)

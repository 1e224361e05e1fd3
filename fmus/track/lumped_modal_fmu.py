"""FMU adapter of the lumped track with the discrete rail's position dependence (track model ``lumped_modal``)."""
from __future__ import annotations

from fmus.fmu_runtime import COMMON_PARAMETER_SPECS, DEFAULT_WHEELS
from fmus.parameters import defaults
from fmus.track.lumped_modal_model import LumpedModalTrack, lumped_modal_parameter_specs
from fmus.track.track_adapter import TrackAdapter, require_default_wheels

FMU_NAME = "lumped_modal"
FMU_ROLE = "track"
FMU_SUMMARY = "lumped modal track under each wheel, fitted to the discretely supported rail across a bay"


def parameter_specs() -> dict:
    """Every FMU parameter: the runtime's plus the model's."""
    return COMMON_PARAMETER_SPECS | lumped_modal_parameter_specs()


def default_parameters() -> dict:
    return defaults(parameter_specs())


def make_model(params: dict, n_wheels: int = DEFAULT_WHEELS) -> LumpedModalTrack:
    require_default_wheels(n_wheels)
    specs = lumped_modal_parameter_specs()
    return LumpedModalTrack({k: v for k, v in params.items() if k in specs})


class LumpedModalTrackFmu(TrackAdapter):
    """A small modal model under each wheel whose participation varies along the bay as the beam's does."""

    description = "railcosim lumped_modal: lumped modal track fitted to the discrete rail across a bay, vertical"
    direct_feedthrough = True  # the residual compliance: the rail deflection follows the present load
    model_factory = staticmethod(make_model)
    model_parameter_specs = staticmethod(lumped_modal_parameter_specs)

"""FMU adapter of the discretely supported rail over a window that moves with the vehicle (``discrete_beam_window``)."""
from __future__ import annotations

from fmus.fmu_runtime import COMMON_PARAMETER_SPECS, DEFAULT_WHEELS
from fmus.parameters import defaults
from fmus.track.discrete_beam_window_model import WindowedDiscreteBeamTrack, discrete_beam_window_parameter_specs
from fmus.track.track_adapter import TrackAdapter, require_default_wheels

FMU_NAME = "discrete_beam_window"
FMU_ROLE = "track"
FMU_SUMMARY = "discrete_beam over a window of bays that moves with the vehicle: constant cost at any distance"

#: bays added at each end of the fixed rail of the monolithic reference (railway.reference_blocks)
REFERENCE_EXTRA_BAYS = 20


def parameter_specs() -> dict:
    """Every FMU parameter: the runtime's plus the model's."""
    return COMMON_PARAMETER_SPECS | discrete_beam_window_parameter_specs()


def default_parameters() -> dict:
    return defaults(parameter_specs())


def _model_parameters(params: dict) -> dict:
    specs = discrete_beam_window_parameter_specs()
    return {k: v for k, v in params.items() if k in specs}


def make_model(params: dict, n_wheels: int = DEFAULT_WHEELS) -> WindowedDiscreteBeamTrack:
    require_default_wheels(n_wheels)
    return WindowedDiscreteBeamTrack(_model_parameters(params))


def make_reference_model(params: dict) -> WindowedDiscreteBeamTrack:
    """The monolithic reference's track: the same rail held fixed where the window starts, with
    REFERENCE_EXTRA_BAYS more bays at each end (a fixed rail that the moving window must reproduce)."""
    p = _model_parameters(params)
    n_bays = int(p.get("n_bays", discrete_beam_window_parameter_specs()["n_bays"].default))
    return WindowedDiscreteBeamTrack(p | {"n_bays": n_bays + 2 * REFERENCE_EXTRA_BAYS, "window_moves": False})


class DiscreteBeamWindowTrackFmu(TrackAdapter):
    """Two discretely supported Timoshenko rails (modal) over a moving window, loaded by four moving wheels."""

    description = "railcosim discrete_beam_window: discrete_beam over a window moving with the vehicle, vertical"
    direct_feedthrough = True  # static correction: the rail deflection follows the present loads
    model_factory = staticmethod(make_model)
    model_parameter_specs = staticmethod(discrete_beam_window_parameter_specs)

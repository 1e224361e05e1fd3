"""Every track model under a wagon's 8 wheels (issue 15: the wheel count is a structural parameter).

References: Hetenyi (1946), the infinite beam on a Winkler foundation, for the static line under 8 loads by
superposition; the same line's decay, w(12.4 m) / w(0) < 1e-8 (beta = 1.58 / m), for the independence of a
wagon's two bogies, whose nearest wheels are 12.4 m apart on each rail: under any loads, wheels 1-4 of an
8-wheel track must move as a 4-wheel track under the front bogie alone, and wheels 5-8 as one under the rear
bogie alone (exactly for the lumped tracks, whose wheels each have their own oscillators).
"""
import numpy as np
import pytest

from fmus.build import adapter_module, slave_class
from fmus.track.track_adapter import build_track_model
from fmus.track.winkler_model import hetenyi_deflection

WAGON_X = np.array([0.0, 0.0, -1.8, -1.8, -14.2, -14.2, -16.0, -16.0])  # Sgns-type wagon, docs/vehicle_models.md
SPEED, H, STEPS = 16.7, 1e-4, 300
# rails that hold the wagon over the test's 5 cm of travel with 7 m to spare at each end
LONG_RAIL = {"winkler": {"track_start_x_m": -23.0, "track_length_m": 31.0},
             "discrete_beam": {"track_start_x_m": -23.4, "n_bays": 52}}


def _track(name: str, n_wheels: int, overrides: dict | None = None):
    module = adapter_module(name)
    adapter = slave_class(module)
    params = module.default_parameters() | LONG_RAIL.get(name, {}) | (overrides or {})
    return build_track_model(adapter, params, n_wheels), adapter.lateral_factory is not None


def _rolled(name: str, x0: np.ndarray, F: np.ndarray, overrides: dict | None = None) -> np.ndarray:
    """Rail heights under the wheels (steps + 1, n) of a track rolled from x0 at SPEED under loads F (steps + 1, n)."""
    n = len(x0)
    model, lateral = _track(name, n, overrides)
    loads = (lambda k: np.concatenate([F[k], np.zeros(n)])) if lateral else (lambda k: F[k])
    model.initialize(x0, loads(0))
    out = [model.rail(model.state["x"], x0, loads(0))[0]]
    for k in range(STEPS):
        x_start, x_end = x0 + SPEED * k * H, x0 + SPEED * (k + 1) * H
        model.advance(k * H, H, x_start, x_end, loads(k), loads(k + 1))
        out.append(model.rail(model.state["x"], x_end, loads(k + 1))[0])
    return np.array(out)


@pytest.fixture(scope="module")
def loads():
    """Random wheel loads: 115 kN plus a 20 kN random walk per wheel (steps + 1, 8)."""
    rng = np.random.default_rng(15)
    return 115e3 + np.cumsum(rng.normal(0.0, 1.5e3, size=(STEPS + 1, 8)), axis=0).clip(-20e3, 20e3)


@pytest.fixture(scope="module")
def slow_loads():
    """Wheel loads below the rail's cut-on (~150 Hz) and the sleeper passing: 115 kN + 10 kN sin(2 pi 10 Hz t + a
    random phase per wheel). Above it bending waves carry a load's effect along the rail (0.14 um over 12 m
    under the random walk above: physics, not a defect), below it the static line's decay holds."""
    phase = np.random.default_rng(16).uniform(0, 2 * np.pi, 8)
    t = np.arange(STEPS + 1)[:, None] * H
    return 115e3 + 10e3 * np.sin(2 * np.pi * 10.0 * t + phase)


def test_winkler_static_line_under_a_wagon_is_hetenyis_superposition():
    model, _ = _track("winkler", 8)
    p = adapter_module("winkler").default_parameters()
    k, EI = p["foundation_stiffness_N_per_m2"], p["rail_EI_N_m2"]
    F = np.full(8, 115e3)
    model.initialize(WAGON_X, F)
    z = model.rail(model.state["x"], WAGON_X, F)[0]
    for i in range(8):
        same_rail = np.arange(i % 2, 8, 2)
        expected = sum(hetenyi_deflection(WAGON_X[i] - WAGON_X[j], F[j], k, EI) for j in same_rail)
        assert z[i] == pytest.approx(expected, abs=5e-3 * hetenyi_deflection(0.0, F[i], k, EI))


@pytest.mark.parametrize("name", ["lumped_periodic", "lumped_modal", "winkler", "discrete_beam"])
def test_a_wagons_bogies_load_the_track_independently(name, loads, slow_loads):
    F = loads if name.startswith("lumped") else slow_loads
    eight = _rolled(name, WAGON_X, F)
    front = _rolled(name, WAGON_X[:4], F[:, :4])
    rear = _rolled(name, WAGON_X[4:], F[:, 4:])
    scale = np.abs(eight).max()
    # own oscillators: exact. Beams: the static line's 1e-8 decay, plus the dynamic part, which the modal
    # truncation carries by modes spanning the whole rail: 5e-6 (winkler) and 1.2e-5 (discrete_beam) of the
    # deflection leak 12 m, i.e. about 10 N of contact force (linearised Hertz, 1.4e9 N/m)
    tol = 1e-12 if name.startswith("lumped") else 3e-5
    assert np.abs(eight[:, :4] - front).max() <= tol * scale
    assert np.abs(eight[:, 4:] - rear).max() <= tol * scale


def test_the_moving_window_under_a_wagon_follows_the_fixed_rail(loads):
    """discrete_beam_window with the 52 bays its refusal asks for (test below) against its monolithic reference,
    the same rail held fixed and longer (make_reference_model): within 0.2 um (the window's truncation, as
    measured with 4 wheels in docs/track_models.md, is of that order)."""
    module = adapter_module("discrete_beam_window")
    params = module.default_parameters() | {"n_bays": 52}
    window = _rolled("discrete_beam_window", WAGON_X, loads, {"n_bays": 52})
    fixed = module.make_reference_model(params, 8)
    F = loads
    fixed.initialize(WAGON_X, F[0])
    ref = [fixed.rail(fixed.state["x"], WAGON_X, F[0])[0]]
    for k in range(STEPS):
        x_start, x_end = WAGON_X + SPEED * k * H, WAGON_X + SPEED * (k + 1) * H
        fixed.advance(k * H, H, x_start, x_end, F[k], F[k + 1])
        ref.append(fixed.rail(fixed.state["x"], x_end, F[k + 1])[0])
    assert np.abs(window - np.array(ref)).max() < 0.2e-6


@pytest.mark.parametrize("name, parameter, needed", [("winkler", "track_length_m", "43"),
                                                     ("discrete_beam", "n_bays", "72"),
                                                     ("discrete_beam_window", "n_bays", "52")])
def test_a_rail_too_short_for_the_wagon_is_refused_naming_the_parameter(name, parameter, needed):
    module = adapter_module(name)
    model, lateral = _track(name, 8, {k: v.default for k, v in module.parameter_specs().items()
                                      if k in LONG_RAIL.get(name, {})})
    F = np.full(16 if lateral else 8, 115e3)
    with pytest.raises(ValueError, match=rf"{parameter} >= {needed}\b"):
        model.initialize(WAGON_X, F)

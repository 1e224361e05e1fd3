"""wagon model (FMI-free) against independent references.

References named per test: the weight of the wagon summed by hand from its parameters (cylinders and annuli
of the wheelset geometry, the lumped masses); the lumped car body on the secondary springs in series with the
primary springs (f = sqrt(k_eff / m) / 2 pi for bounce, sqrt(k_eff a^2 / I_pitch) / 2 pi for pitch); the
flexible_bogie model under its fixed car body (tests/fmus/vehicle/test_flexible_bogie.py verifies it); the
superposition of two independent wagons; the wheel positions of the Sgns-type geometry by hand; for the FMU,
fmpy's validator and the FMI-free model it wraps.
"""
import fmpy
import numpy as np
import pytest
from fmpy.fmi2 import FMU2Slave
from fmpy.validation import validate_fmu

from fmus.vehicle.flexible_bogie_model import GRAVITY_M_PER_S2, FlexibleBogie, parameter_set
from fmus.vehicle.modes import wagon_supported_modes
from fmus.vehicle.wagon_fmu import default_parameters, make_model, wheel_count_problem
from fmus.vehicle.wagon_model import Wagon, resolve_wagon_parameters


@pytest.fixture(scope="module")
def params():
    return resolve_wagon_parameters({})


@pytest.fixture(scope="module")
def wagon(params):
    return Wagon(params)


def _ring(rho, r_in, r_out, width):
    return rho * np.pi * (r_out ** 2 - r_in ** 2) * width


def hand_total_mass(p) -> float:
    """kg: car body + 2 bogies of (frame + 4 axle boxes + 2 wheelsets of an axle of stepped cylinders and two
    wheels of rim, web and hub annuli)."""
    rho = p["density_kg_per_m3"]
    cyl = lambda d, length: rho * np.pi * d ** 2 / 4 * length
    half = 0.5 * p["axle_length_m"]
    body = half - p["journal_length_m"] - p["axle_transition_length_m"] - p["wheel_seat_length_m"]
    axle = 2 * (cyl(p["axle_body_diameter_m"], body) + cyl(p["wheel_seat_diameter_m"], p["wheel_seat_length_m"])
                + cyl(p["axle_transition_diameter_m"], p["axle_transition_length_m"])
                + cyl(p["journal_diameter_m"], p["journal_length_m"]))
    wheel = (_ring(rho, p["rim_inner_radius_m"], p["wheel_radius_m"], p["rim_width_m"])
             + _ring(rho, p["hub_outer_radius_m"], p["rim_inner_radius_m"], p["web_thickness_m"])
             + _ring(rho, 0.5 * p["wheel_seat_diameter_m"], p["hub_outer_radius_m"], p["hub_length_m"]))
    bogie = p["frame_mass_kg"] + 4 * p["axlebox_mass_kg"] + 2 * (axle + 2 * wheel)
    return p["car_body_mass_kg"] + 2 * bogie


def test_static_wheel_loads_carry_the_weight_equally(wagon, params):
    """Sum of the static wheel loads (direct solve of the unreduced FE on rigid rails) = g x the hand-summed mass;
    all eight equal by the wagon's fore-aft and left-right symmetry; the default gives the paper's 115 kN."""
    F = wagon.F_static
    assert F.shape == (8,)
    np.testing.assert_allclose(F.sum(), GRAVITY_M_PER_S2 * hand_total_mass(params), rtol=1e-9)
    np.testing.assert_allclose(F, F.mean(), rtol=1e-10)
    assert abs(F.mean() - 115e3) < 5.0  # car_body_mass_kg is rounded to the kg


def test_car_body_bounce_and_pitch_match_the_lumped_estimate(params):
    """Car body on rigid rails: per bogie 2 secondary springs in series with 4 primary springs,
    k_b = 1 / (1 / 2k_s + 1 / 4k_p); bounce sqrt(2 k_b / m), pitch sqrt(2 k_b a^2 / I_pitch), a = half the pivot
    spacing. The frames' and wheelsets' masses and flexibility lower them by well under 2 %."""
    k_b = 1 / (1 / (2 * params["secondary_vertical_stiffness_N_per_m"])
               + 1 / (4 * params["primary_vertical_stiffness_N_per_m"]))
    a = 0.5 * params["bogie_pivot_spacing_m"]
    bounce = np.sqrt(2 * k_b / params["car_body_mass_kg"]) / (2 * np.pi)
    pitch = np.sqrt(2 * k_b * a ** 2 / params["car_body_pitch_inertia_kg_m2"]) / (2 * np.pi)
    modes = wagon_supported_modes(params, max_frequency=20.0)

    def dominant(name):
        return next(m for m in modes if m.description.startswith(f"car body {name}"))

    for name, ref in (("bounce", bounce), ("pitch", pitch)):
        f = dominant(name).frequency_Hz
        assert 0.98 * ref <= f <= ref, (name, f, ref)
    # the bogie frames keep their own modes (flexible_bogie on rigid supports: pitch 7.5, bounce 9.5, roll 10.0 Hz)
    frame = [m.frequency_Hz for m in modes if m.description.startswith("bogie")]
    assert any(abs(f - 7.53) < 0.05 for f in frame) and any(abs(f - 9.51) < 0.05 for f in frame)


def _receptance(model, wheel, freqs):
    """z_wheel / Fz_wheel (m/N) of the state-space model at the frequencies (Hz)."""
    b = model.B[:, wheel]
    c = model.O["z"][wheel]
    n = model.A.shape[0]
    return np.array([c @ np.linalg.solve(2j * np.pi * f * np.eye(n) - model.A, b) for f in freqs])


def test_with_a_huge_car_body_each_bogie_is_the_flexible_bogie(params):
    """A car body with 1e4 times the mass and inertias is a fixed body above a few hundredths of a Hz: the direct
    receptance at a wheel of either bogie is then flexible_bogie's (fixed car body) from 5 Hz up (brief: < 1 %)."""
    heavy = dict(params)
    for key in ("car_body_mass_kg", "car_body_roll_inertia_kg_m2", "car_body_pitch_inertia_kg_m2"):
        heavy[key] = 1e4 * params[key]
    wagon = Wagon(heavy)
    bogie = FlexibleBogie(parameter_set("default"))
    freqs = np.geomspace(5.0, 800.0, 60)
    ref = _receptance(bogie, 0, freqs)
    for wheel in (0, 4):  # wheel 1 (leading bogie) and wheel 5 (trailing bogie)
        h = _receptance(wagon, wheel, freqs)
        assert np.max(np.abs(h - ref) / np.abs(ref)) < 1e-4, wheel  # measured 1.7e-6
    # the loaded car body (85 t) moves: far from the fixed body around its modes (0.5-0.9 Hz), close above 20 Hz
    low, high = np.array([0.7, 1.0]), freqs[freqs >= 20.0]
    loaded = Wagon(params)
    assert np.min(np.abs(_receptance(loaded, 0, low) / _receptance(bogie, 0, low) - 1)) > 0.1
    assert np.max(np.abs(_receptance(loaded, 0, high) / _receptance(bogie, 0, high) - 1)) < 1e-3


def test_two_wagons_are_two_independent_copies_of_one(params, wagon):
    """16 wheels = two uncoupled wagons: under the same random loads (all four contact inputs, varying linearly
    over each step) wheels 9-16 move as wheels 1-8 of one wagon, and forces on one wagon do not move the other."""
    two = Wagon(params, 16)
    assert two.n_wheels == 16 and two.n_coordinates == 2 * wagon.n_coordinates
    np.testing.assert_allclose(two.F_static, np.tile(wagon.F_static, 2), rtol=1e-10)
    rng = np.random.default_rng(7)
    h, steps = 2e-4, 300
    loads = rng.normal(0.0, 2e3, (steps + 1, 4, 16))  # [step, (Fz, Fx, Fy, Mz), wheel] deviations
    one = Wagon(params)

    def absolute(model, dev):
        return model.u_static + dev.reshape(-1)

    for lead in (True, False):  # loads on the leading wagon only, then on the trailing one only
        two.state["x"][:] = 0.0
        one.state["x"][:] = 0.0
        mine = slice(0, 8) if lead else slice(8, 16)
        other = slice(8, 16) if lead else slice(0, 8)
        z_two, z_one = [], []
        for k in range(steps):
            d0, d1 = loads[k].copy(), loads[k + 1].copy()
            d0[:, other], d1[:, other] = 0.0, 0.0
            two.advance(k * h, h, absolute(two, d0), absolute(two, d1))
            one.advance(k * h, h, absolute(one, d0[:, mine]), absolute(one, d1[:, mine]))
            out2, out1 = two.outputs((k + 1) * h, two.state["x"]), one.outputs((k + 1) * h, one.state["x"])
            z_two.append(np.concatenate([out2[q] for q in ("z", "vz", "vx_slip", "vy", "omega_z")]).reshape(5, 16))
            z_one.append(np.concatenate([out1[q] for q in ("z", "vz", "vx_slip", "vy", "omega_z")]).reshape(5, 8))
        z_two, z_one = np.array(z_two), np.array(z_one)
        scale = np.max(np.abs(z_one), axis=(0, 2), keepdims=True)
        # measured 4e-10 and 2e-11 (the reduction of the 16-wheel FE mixes the two wagons' equal modes)
        assert np.max(np.abs(z_two[:, :, mine] - z_one) / scale) < 1e-8
        assert np.max(np.abs(z_two[:, :, other]) / scale) < 1e-8


def test_wheel_positions_follow_the_sgns_geometry(params):
    """Wheel x at t (hand, Sgns-type: wheelbase 1.8 m, bogie centres 14.2 m, length over buffers 19.74 m)."""
    p = dict(params) | {"leading_wheelset_x0_m": 3.0}
    model = Wagon(p, 16)
    t = 0.25
    one = np.array([0.0, 0.0, -1.8, -1.8, -14.2, -14.2, -16.0, -16.0])
    ref = 3.0 + p["speed_m_per_s"] * t + np.concatenate([one, one - 19.74])
    np.testing.assert_allclose(model.outputs(t, model.state["x"])["x"], ref, rtol=0, atol=1e-12)


def test_bad_wheel_counts_and_geometry_are_refused(params):
    assert wheel_count_problem(8) is None and wheel_count_problem(24) is None
    for n in (0, 4, 7, 12, -8, 8.0, True):
        assert "multiple of 8" in wheel_count_problem(n)
    with pytest.raises(ValueError, match="multiple of 8"):
        Wagon(params, 12)
    with pytest.raises(ValueError, match="bogies would overlap"):
        Wagon(dict(params) | {"bogie_pivot_spacing_m": 1.5})
    with pytest.raises(ValueError, match="wheelsets would overlap"):
        Wagon(dict(params) | {"length_over_buffers_m": 15.0})
    with pytest.raises(ValueError, match="car_body_mass_kg"):
        Wagon(dict(params) | {"car_body_mass_kg": -1.0})


def test_adapter_factory_takes_the_wheel_count_and_the_bogie_parameter_sets():
    """make_model(params, n_wheels) as the contract; a bogie parameter set reaches the bogies (the manchester
    frame is 815 kg heavier: two of them add 2 x 815 x g / 8 to every static wheel load)."""
    base = make_model(default_parameters())
    assert base.n_wheels == 8
    assert make_model(default_parameters(), 16).n_wheels == 16
    manchester = make_model(default_parameters() | {"parameter_set": "manchester"})
    np.testing.assert_allclose(manchester.F_static - base.F_static, 2 * 815.0 * GRAVITY_M_PER_S2 / 8, rtol=1e-9)


def test_fmu_has_eight_wheels_validates_and_steps_as_the_model():
    """The built FMU (default structure: 8 wheels) passes fmpy's validator, declares wheel[1..8] ports only, and
    its outputs after steps with random inputs are the FMI-free model's (held inputs, the FMI default)."""
    from fmus.build import ensure_built

    path = ensure_built(["wagon"])["wagon"][0]
    assert validate_fmu(str(path)) == []
    md = fmpy.read_model_description(str(path))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    assert {f"wheel[{i}].{k}" for i in range(1, 9) for k in ("Fz", "Fx", "Fy", "Mz", "x", "z", "omega_z")} <= set(vr)
    assert not any(name.startswith("wheel[9]") for name in vr)
    model = make_model(default_parameters())
    inputs = [vr[f"wheel[{i}].{k}"] for k in ("Fz", "Fx", "Fy", "Mz") for i in range(1, 9)]
    names = [v.name for v in md.modelVariables if v.causality == "output"]
    outputs = [vr[n] for n in names]
    fmu = FMU2Slave(guid=md.guid, unzipDirectory=fmpy.extract(str(path)),
                    modelIdentifier=md.coSimulation.modelIdentifier, instanceName="wagon")
    fmu.instantiate()
    try:
        fmu.setupExperiment(startTime=0.0)
        fmu.enterInitializationMode()
        fmu.exitInitializationMode()
        rest = dict(zip(names, fmu.getReal(outputs)))
        np.testing.assert_allclose([rest[f"wheel[{i}].Fz_static"] for i in range(1, 9)], model.F_static, rtol=1e-12)
        rng = np.random.default_rng(3)
        h = 1e-4
        for k in range(20):
            u = model.u_static + rng.normal(0.0, 1e3, 32)
            fmu.setReal(inputs, list(u))
            fmu.doStep(k * h, h)
            model.advance(k * h, h, u, u)
        got = dict(zip(names, fmu.getReal(outputs)))
        out = model.outputs(20 * h, model.state["x"])
        for key in ("x", "z", "vz", "vy", "omega_z"):
            np.testing.assert_allclose([got[f"wheel[{i}].{key}"] for i in range(1, 9)], out[key], rtol=1e-12,
                                       atol=1e-12 * np.max(np.abs(out[key])))
        fmu.terminate()
    finally:
        fmu.freeInstance()

"""lumped_modal: the fitted lumped track against discrete_beam (its reference) and its own exactness.

References: discrete_beam's full FE (static flexibility by Cholesky, receptance by banded solves, no modal
truncation; tested against the closed forms in test_discrete_beam_track.py) for the statics and the
receptance across a bay; Van Loan's augmented exponential (fmus.lti_integrator) for the exact step;
scipy's DOP853 on the model's own ODE for moving loads; the fit re-run for the shipped parameter set.
"""
import math

import numpy as np
import pytest

from fmus.fmu_runtime import copy_state
from fmus.lti_integrator import FirstOrderHoldIntegrator
from fmus.track.lumped_modal_model import LumpedModalTrack, load_table, lumped_modal_parameters
from fmus.track.receptance import compute_receptance, frozen_position, make_track, static_stiffness


@pytest.fixture(scope="module")
def beam():
    return make_track("discrete_beam")


@pytest.fixture()
def track():
    return LumpedModalTrack(lumped_modal_parameters())


def test_static_stiffness_along_the_bay_is_the_beams(beam, track):
    """At the tabulated positions the fit holds the static point to 1e-6; between them (linear interpolation
    of the mode shapes) within 5e-4. Over a sleeper 2.03e8 N/m (source paper), mid-span 8.5 % lower."""
    xs = frozen_position(beam, "sleeper")
    xi = np.linspace(0.0, 0.6, 49)  # every 12.5 mm: nodes and midpoints of the 25 mm table
    k_beam = np.array([static_stiffness(beam, xs + x) for x in xi])
    k_lumped = track.static_stiffness(xi)
    err = np.abs(k_lumped / k_beam - 1)
    assert err[::2].max() < 1e-6 and err.max() < 5e-4
    assert k_lumped[0] == pytest.approx(2.03e8, rel=0.02)
    assert k_lumped[24] / k_lumped[0] == pytest.approx(k_beam[24] / k_beam[0], rel=1e-6)


@pytest.mark.parametrize("xi", [0.0, 0.0625, 0.15, 0.2375, 0.3, 0.45])
def test_receptance_across_the_bay_is_the_beams(beam, track, xi):
    """Complex point receptance within 3 % of the beam's over 10-2000 Hz, at and between the table positions
    (0.45 m: the mirror of 0.15 m, the bay is symmetric)."""
    f = np.geomspace(10, 2000, 300)
    H_beam = beam.receptance(frozen_position(beam, "sleeper") + xi, f)
    H = track.receptance(xi, f)
    assert np.max(np.abs(H / H_beam - 1)) < 0.03


def test_resonances_are_the_beams():
    """The labelled peaks (full track, rail on pad) of both models within 1 %, at sleeper and mid-span."""
    for position in ("sleeper", "midspan"):
        lumped = dict(compute_receptance("lumped_modal", position).resonances)
        beam = dict(compute_receptance("discrete_beam", position).resonances)
        for label in ("full_track_resonance", "rail_on_pad_resonance"):
            assert lumped[label] == pytest.approx(beam[label], rel=0.01)


def test_exact_step_matches_van_loan(track):
    """At a fixed position the step of each wheel equals the augmented exponential of its real first-order
    form with the modal force linear across the step (x' = A x + B F, F first-order hold)."""
    x = np.array([0.1, 0.1, 0.25, 0.25])
    psi, _ = track.readout(x)
    n = track.n_modes
    lam = track.lam
    # real form of s' = lam s + psi F for wheel 0: [Re s, Im s]
    A = np.block([[np.diag(lam.real), -np.diag(lam.imag)], [np.diag(lam.imag), np.diag(lam.real)]])
    B = np.concatenate([psi[0].real, psi[0].imag])[:, None]
    ref = FirstOrderHoldIntegrator(A, B)
    F0, F1 = np.full(4, 100e3), np.full(4, 130e3)
    track.initialize(x, F0)
    y = track.state["x"].reshape(4, 2, n)[0].ravel().copy()
    for k in range(20):
        Fa, Fb = F0 + (F1 - F0) * k / 20, F0 + (F1 - F0) * (k + 1) / 20
        track.advance(k * 2e-4, 2e-4, x, x, Fa, Fb)
        y = ref.step(y, Fa[:1], Fb[:1], 2e-4)
    got = track.state["x"].reshape(4, 2, n)[0].ravel()
    assert np.max(np.abs(got - y)) < 1e-9 * np.max(np.abs(y))


def test_moving_load_converges_to_the_ode(track):
    """Moving wheels at 30 m/s with a varying load: the stepped rail displacement converges at second order
    to the model's own ODE (DOP853, rtol 1e-10) and is within 1e-3 of the dynamic range at h = 1e-4 s."""
    from scipy.integrate import solve_ivp

    v, T = 30.0, 0.03
    x0 = np.array([0.0, 0.05, -1.8, -1.75])
    F = lambda t: 115e3 + 10e3 * np.sin(2 * np.pi * 90 * t + np.arange(4))  # noqa: E731
    track.initialize(x0, F(0.0))
    y0 = track.state["x"].copy()
    sol = solve_ivp(lambda t, y: track.derivative(t, y, x0 + v * t, F(t)), (0, T), y0, method="DOP853",
                    rtol=1e-10, atol=1e-16, dense_output=True)
    errors = []
    for h in (2e-4, 1e-4):
        track.initialize(x0, F(0.0))
        n = round(T / h)
        zs, zr = [], []
        for k in range(n):
            t0, t1 = k * h, (k + 1) * h
            track.advance(t0, h, x0 + v * t0, x0 + v * t1, F(t0), F(t1))
            zs.append(track.rail(track.state["x"], x0 + v * t1, F(t1))[0])
            zr.append(track.rail(sol.sol(t1), x0 + v * t1, F(t1))[0])
        zs, zr = np.array(zs), np.array(zr)
        errors.append(np.abs(zs - zr).max() / np.ptp(zr))
    assert errors[1] < 1e-3
    assert errors[0] / errors[1] > 3.0  # second order: 4 ideally


def test_rate_output_is_the_rate_along_the_moving_wheel(track):
    """The rail rate at each step end matches the change of the displacement under the moving wheel
    (sleeper passing at 60 km/h under a constant load: the rate is all convective)."""
    h, v = 1e-4, 16.6667
    x0 = np.array([0.0, 0.0, -1.8, -1.8])
    F = np.full(4, 115e3)
    track.initialize(x0, F)
    Z, V = [], []
    for k in range(400):
        track.advance(k * h, h, x0 + v * k * h, x0 + v * (k + 1) * h, F, F)
        z, vz = track.rail(track.state["x"], x0 + v * (k + 1) * h)
        Z.append(z)
        V.append(vz)
    Z, V = np.array(Z), np.array(V)
    backward = (Z[1:] - Z[:-1]) / h
    assert np.abs(V).max() > 4e-3  # the bay's static deflection varies by 8.5 %: a few mm/s
    # away from the sleeper at x = 0.6 m: there the deflection line has its kink (the rate jumps within a
    # step and the fast modes ring for about 2 ms), so a one-sided difference cannot match any rate
    x_end = x0[0] + v * h * np.arange(2, 401)
    smooth = (x_end < 0.6) | (x_end > 0.6 + v * 2.5e-3)
    err = np.abs(backward[:, 0] - V[1:, 0])
    assert err[smooth][50:].max() < 0.03 * np.abs(V).max()
    assert err.max() < 0.15 * np.abs(V).max()


def test_end_of_step_outputs_equal_the_general_rail_formulas(track):
    """The outputs at a step's end come from the step's cached geometry (kept across the coupling iterations)
    as affine functions of the loads; they equal rail()'s general formulas, evaluated from a copy of the state
    (so no cache applies), at every step of a moving, randomly loaded run, for the step's own loads and others,
    and again after a rollback repeats a step with other loads (the iterations of the implicit coupling)."""
    rng = np.random.default_rng(7)
    h, v = 1e-4, 16.6667
    x = np.array([0.31, 0.31, -1.49, -1.49])
    F = np.full(4, 115e3)
    track.initialize(x, F)
    for k in range(60):
        x1, F1 = x + v * h, 115e3 + 3e3 * rng.normal(size=4)
        saved = copy_state(track.state)
        track.advance(k * h, h, x, x1, F, 115e3 + 3e3 * rng.normal(size=4))
        track.state = copy_state(saved)  # rolled back; the step again with the accepted loads
        track.advance(k * h, h, x, x1, F, F1)
        for loads in (F1, F1 + 500.0):
            fast = track.rail(track.state["x"], x1, loads)
            general = track.rail(track.state["x"].copy(), x1, loads)
            for a, b in zip(fast, general):
                np.testing.assert_allclose(a, b, rtol=1e-12, atol=1e-12 * np.abs(b).max())
        x, F = x1, F1


def test_static_equilibrium_holds(track):
    x = np.array([0.3, 0.3, 0.1, 0.1])
    F = np.full(4, 115e3)
    track.initialize(x, F)
    z0 = track.rail(track.state["x"], x)[0]
    np.testing.assert_allclose(z0, F / track.static_stiffness(x), rtol=1e-12)
    for k in range(50):
        track.advance(k * 1e-4, 1e-4, x, x, F, F)
    z, vz = track.rail(track.state["x"], x)
    assert np.max(np.abs(z - z0)) < 1e-12 * z0.max() and np.max(np.abs(vz)) < 1e-12


def test_model_state_is_complete_for_rollback(track):
    """Restoring a copy of model.state (what the FMU saves) reproduces the following steps bit for bit."""
    x0 = np.array([1.0, 1.0, -0.8, -0.8])
    F = np.full(4, 110e3)
    track.initialize(x0, F)
    for k in range(5):
        track.advance(k * 1e-4, 1e-4, x0 + k * 1e-3, x0 + (k + 1) * 1e-3, F, F * 1.01)
    saved = copy_state(track.state)

    def steps():
        out = []
        for k in range(5, 10):
            track.advance(k * 1e-4, 1e-4, x0 + k * 1e-3, x0 + (k + 1) * 1e-3, F * (1 + 0.01 * k), F * (1.01 + 0.01 * k))
            out.append(np.concatenate(track.rail(track.state["x"], x0 + (k + 1) * 1e-3)))
        return np.array(out)

    first = steps()
    track.state = copy_state(saved)
    assert np.array_equal(first, steps())


def test_sleeper_passing_off_is_the_bay_average(track):
    """sleeper_passing = false: the same at every position, with the bay-averaged receptance (residues are
    linear in the receptance, so this is the trapezoid average of the fitted receptances over the table)."""
    flat = LumpedModalTrack(lumped_modal_parameters() | {"sleeper_passing": False})
    xi = np.linspace(0, 0.6, 25)
    k = flat.static_stiffness(xi)
    assert np.ptp(k) == 0.0
    g = 1 / track.static_stiffness(np.linspace(0, 0.3, 13))
    w = np.full(13, 1.0)
    w[[0, -1]] = 0.5
    assert 1 / k[0] == pytest.approx(np.average(g, weights=w), rel=1e-12)
    f = np.geomspace(10, 2000, 50)
    H = np.average([track.receptance(x, f) for x in np.linspace(0, 0.3, 13)], axis=0, weights=w)
    np.testing.assert_allclose(flat.receptance(0.17, f), H, rtol=1e-10)


def test_first_sleeper_shifts_the_bay(track):
    shifted = LumpedModalTrack(lumped_modal_parameters() | {"first_sleeper_x_m": 0.2})
    x = np.array([0.05, 0.2, 0.31, 1.0])
    np.testing.assert_allclose(shifted.static_stiffness(x + 0.2), track.static_stiffness(x), rtol=1e-12)


def test_refit_reproduces_the_shipped_parameter_set(tmp_path, capsys):
    """railcosim fit-lumped with its defaults writes the shipped table (a deterministic fit, to the printed
    digits), prints its error, and the model takes the file."""
    import argparse

    from fmus.track.cli import add_fit_arguments, run_fit

    parser = argparse.ArgumentParser()
    add_fit_arguments(parser)
    out = tmp_path / "fit.toml"
    assert run_fit(parser.parse_args(["--out", str(out)])) == 0
    assert "fit error (relative complex receptance, 10-2500 Hz): rms" in capsys.readouterr().err
    shipped = load_table("")
    fresh = load_table(str(out))
    np.testing.assert_allclose(fresh.poles, shipped.poles, rtol=1e-9)
    f = np.geomspace(10, 2500, 100)
    np.testing.assert_allclose(fresh.receptance(f), shipped.receptance(f), rtol=1e-8)
    x = np.linspace(0, 0.6, 7)
    np.testing.assert_allclose(LumpedModalTrack({"fit_file": str(out)}).static_stiffness(x),
                               LumpedModalTrack({}).static_stiffness(x), rtol=1e-9)


def test_a_written_parameter_set_is_taken_by_the_model(tmp_path):
    from fmus.track.lumped_modal_default import DEFAULT_FIT_TOML

    path = tmp_path / "fit.toml"
    path.write_text(DEFAULT_FIT_TOML.replace("sleeper_spacing_m = 0.6", "sleeper_spacing_m = 0.65"))
    with pytest.raises(ValueError, match=r"fit.toml: lumped_modal.positions_m: expected uniform positions"):
        LumpedModalTrack({"fit_file": str(path)})
    path.write_text(DEFAULT_FIT_TOML)
    m = LumpedModalTrack({"fit_file": str(path)})
    assert m.static_stiffness(np.zeros(1))[0] == pytest.approx(2.0289e8, rel=1e-4)


@pytest.mark.parametrize("text, message", [
    ("x = 1", "expected a [lumped_modal] table"),
    ("[lumped_modal]\nsleeper_spacing_m = 0.6", "missing key lumped_modal.positions_m"),
    ("[lumped_modal", "not a TOML file"),
])
def test_bad_parameter_set_names_the_file_and_key(tmp_path, text, message):
    path = tmp_path / "bad.toml"
    path.write_text(text)
    with pytest.raises(ValueError, match="bad.toml") as err:
        LumpedModalTrack({"fit_file": str(path)})
    assert message in str(err.value)
    with pytest.raises(ValueError, match="fit_file .*missing.toml: cannot read"):
        LumpedModalTrack({"fit_file": str(tmp_path / "missing.toml")})


def test_modal_orders_and_static_of_the_table():
    t = load_table("")
    assert np.all(t.poles.real < 0)
    assert np.all(np.diff(np.abs(t.poles)) != 0)
    g = t.static_flexibility()
    assert 1 / g[0] == pytest.approx(2.0289e8, rel=1e-4) and g[-1] > g[0]
    assert math.isclose(t.positions_m[-1], 0.3)


def test_fmu_validates_and_simulates_alone():
    """fmpy's validator is clean; alone, with the inputs at their start values (115 kN at x = 0 on every wheel,
    each wheel on its own oscillator), the rail stays at F / K over a sleeper."""
    import fmpy
    from fmpy.validation import validate_fmu

    from fmus.build import ensure_built

    path = str(ensure_built(["lumped_modal"])["lumped_modal"][0])
    assert validate_fmu(path) == []
    result = fmpy.simulate_fmu(path, stop_time=0.002, step_size=1e-4)
    for i in range(1, 5):
        np.testing.assert_allclose(result[f"rail[{i}].z"], 115e3 / 2.0289e8, rtol=1e-4)


def test_verify_against_the_monolithic_reference_within_one_percent():
    """railcosim verify on the default scenario with this track, over the dip and its transient: the
    co-simulation at the default step against the monolithic reference (DOP853 on the same models)."""
    from orchestrator.scenario import load_scenario
    from railway.verification import verify

    result = verify(load_scenario(track="lumped_modal", stop_time=0.04,
                                  overrides=["fmus.vehicle.parameters.leading_wheelset_x0_m=1.5"]))
    print(result.line())
    assert result.max_force_error < 0.01
    assert np.min(result.reference_forces[:, 0]) < 114e3  # the dip is passed

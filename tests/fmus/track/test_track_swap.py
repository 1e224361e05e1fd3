"""The track models are interchangeable behind the contract, as built FMUs.

References: fmpy's own validator; bit-identity of a rolled-back FMU; the static rail deflection F/K of
each model (computed from its FMI-free static stiffness) as the level the coupled run must hold.
"""
import re
import shutil

import fmpy
import numpy as np
import pytest
from fmpy.fmi2 import FMU2Slave
from fmpy.validation import validate_fmu

from fmus.build import ensure_built

TRACKS = ("lumped_periodic", "lumped_modal", "discrete_beam", "discrete_beam_window", "winkler")
NEW = ("discrete_beam", "winkler")


@pytest.fixture(scope="module")
def fmu_paths():
    return {name: path for name, (path, _) in ensure_built(list(TRACKS)).items()}


@pytest.mark.parametrize("name", NEW)
def test_fmpy_validate_and_simulate_alone(fmu_paths, name):
    assert validate_fmu(str(fmu_paths[name])) == []
    md = fmpy.read_model_description(str(fmu_paths[name]))
    names = {v.name: v.causality for v in md.modelVariables}
    for i in range(1, 5):
        assert names[f"wheel[{i}].x"] == names[f"wheel[{i}].Fz"] == "input"
        assert names[f"rail[{i}].z"] == names[f"rail[{i}].vz"] == "output"
    result = fmpy.simulate_fmu(str(fmu_paths[name]), stop_time=0.002, step_size=1e-4)
    z = result["rail[1].z"]
    # inputs at their start values: both wheels of a rail at x = 0 with 115 kN each, ~2e8 N/m
    assert np.all(np.isfinite(z)) and np.all(np.abs(z / (2 * 115e3 / 2.03e8) - 1) < 0.1)


@pytest.mark.parametrize("name", (*NEW, "lumped_modal"))
def test_rollback_through_fmpy_is_bit_identical(fmu_paths, name):
    path = fmu_paths[name]
    md = fmpy.read_model_description(str(path))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    xs = [vr[f"wheel[{i}].x"] for i in range(1, 5)]
    Fs = [vr[f"wheel[{i}].Fz"] for i in range(1, 5)]
    outs = [vr[f"rail[{i}].{q}"] for q in ("z", "vz") for i in range(1, 5)]
    fmu = FMU2Slave(guid=md.guid, unzipDirectory=fmpy.extract(str(path)),
                    modelIdentifier=md.coSimulation.modelIdentifier, instanceName=f"swap_rollback_{name}")
    h, v = 1e-4, 16.6667
    x0 = np.array([0.0, 0.0, -1.8, -1.8])

    def drive(k0, n):
        rows = []
        for k in range(k0, k0 + n):
            t = k * h
            fmu.setReal(xs, list(x0 + v * (t + h)))
            fmu.setReal(Fs, list(115e3 + 5e3 * np.sin(2 * np.pi * 120 * (t + h) + np.arange(4))))
            fmu.doStep(t, h, noSetFMUStatePriorToCurrentPoint=False)
            rows.append(fmu.getReal(outs))
        return np.array(rows)

    fmu.instantiate()
    try:
        fmu.setupExperiment(startTime=0.0)
        fmu.enterInitializationMode()
        fmu.setReal(xs, list(x0))
        fmu.setReal(Fs, [115e3] * 4)
        fmu.exitInitializationMode()
        drive(0, 10)
        state = fmu.getFMUState()
        first = drive(10, 10)
        fmu.setFMUState(state)
        second = drive(10, 10)
        fmu.freeFMUState(state)
        assert np.array_equal(first, second)
        assert np.ptp(first[:, 0]) > 0  # the outputs do move
    finally:
        fmu.terminate()
        fmu.freeInstance()


def _run(track):
    from orchestrator.execution import run_scenario
    from orchestrator.observers import MemoryObserver
    from orchestrator.scenario import load_scenario

    scenario = load_scenario(track=track, stop_time=0.02, overrides=["log.enabled=false"])
    obs = MemoryObserver()
    summary = run_scenario(scenario, [obs])
    return summary, obs


@pytest.mark.parametrize("track", TRACKS)
def test_default_scenario_runs_with_each_track(fmu_paths, track):
    """Only the track entry changes; the contact forces stay near the static 115 kN and the rail under each
    wheel near the static deflection of that model."""
    from fmus.track.receptance import frozen_position, make_track, static_stiffness

    summary, obs = _run(track)
    assert summary.steps == 200 and summary.nonconverged_steps == 0
    F = np.column_stack([obs.series("wheel_rail", f"wheel[{i}].Fz") for i in range(1, 5)])
    z = np.column_stack([obs.series("track", f"rail[{i}].z") for i in range(1, 5)])
    assert np.all(np.isfinite(F)) and np.all(np.abs(F / 115e3 - 1) < 0.05)
    model = make_track(track)
    w_static = 115e3 / static_stiffness(model, frozen_position(model, "sleeper"))  # inside a (window) model
    assert np.all(np.abs(z / w_static - 1) < 0.12)  # incl. sleeper passing and the neighbouring wheel


def test_track_fmu_given_by_path_runs_the_same(fmu_paths, tmp_path):
    copy = tmp_path / "my_track.fmu"
    shutil.copy(fmu_paths["discrete_beam"], copy)
    _, by_name = _run("discrete_beam")
    _, by_path = _run(str(copy))
    for port in ("rail[1].z", "rail[3].vz"):
        assert np.array_equal(by_name.series("track", port), by_path.series("track", port))
    assert np.array_equal(by_name.series("wheel_rail", "wheel[1].Fz"), by_path.series("wheel_rail", "wheel[1].Fz"))


# what a wagon (16 m long) needs of each beam track over 0.02 s, as their refusals name it (docs/track_models.md)
WAGON_TRACK_SETTINGS = {"discrete_beam": ["track_start_x_m=-23.4", "n_bays=52"],
                        "winkler": ["track_start_x_m=-23", "track_length_m=31"],
                        "discrete_beam_window": ["n_bays=52"]}


@pytest.mark.parametrize("track", TRACKS)
def test_wagon_scenario_runs_with_each_track_from_the_cli(track, capsys):
    """railcosim run wagon.toml --track NAME: the slot keeps its 8 wheels; every wheel's force near the static
    load (wheel 5 too: the trailing bogie is coupled, not left at its start value)."""
    from orchestrator.cli import main
    from orchestrator.scenario import DEFAULT_SCENARIO

    sets = [f"fmus.track.parameters.{s}" for s in WAGON_TRACK_SETTINGS.get(track, [])]
    args = ["run", str(DEFAULT_SCENARIO.parent / "wagon.toml"), "--track", track, "--stop-time", "0.02",
            "--set", "log.enabled=false", "--no-progress"] + [a for s in sets for a in ("--set", s)]
    assert main(args) == 0
    out = capsys.readouterr().out
    assert "200 steps" in out
    for i in (1, 5, 8):
        low = float(re.search(rf"wheel_rail\.wheel\[{i}\]\.Fz min: (\S+)", out).group(1))
        high = float(re.search(rf"wheel_rail\.wheel\[{i}\]\.Fz max: (\S+)", out).group(1))
        assert 105e3 < low <= high < 125e3


def test_wagon_on_a_beam_too_short_is_refused_naming_the_parameter(capsys):
    from orchestrator.cli import main
    from orchestrator.scenario import DEFAULT_SCENARIO

    code = main(["run", str(DEFAULT_SCENARIO.parent / "wagon.toml"), "--track", "discrete_beam", "--stop-time",
                 "0.001", "--set", "log.enabled=false", "--no-progress"])
    err = capsys.readouterr().err
    # the wheels' positions reach the track at its first step: an FMU's refusal (exit 4), named and explained
    assert code == 4 and "n_bays >= 72" in err and "track_start_x_m = -23.4" in err and "Traceback" not in err

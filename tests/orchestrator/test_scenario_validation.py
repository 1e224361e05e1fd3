"""Bad scenarios: every problem reported at once, with file, key and what was expected."""
import subprocess
import sys

import pytest

from orchestrator.errors import ScenarioError
from orchestrator.execution import resolve_fmu_paths
from orchestrator.scenario import DEFAULT_SCENARIO, load_scenario
from orchestrator.slave import FmuSlave
from orchestrator.wiring import resolve_wiring


def write(tmp_path, text):
    f = tmp_path / "bad.toml"
    f.write_text(text)
    return f


def wiring_problems(scenario):
    slaves = {n: FmuSlave(n, p) for n, p in resolve_fmu_paths(scenario).items()}
    try:
        resolve_wiring(scenario, {n: s.model_description for n, s in slaves.items()})
    finally:
        for s in slaves.values():
            s.close()


def default_text():
    return DEFAULT_SCENARIO.read_text()


def test_structural_problems_are_all_reported(tmp_path):
    text = default_text().replace("step = 1e-4", "step = -1e-4").replace("stop_time = 0.30", "stop_time = -1.0")
    text = text.replace('fmu = "lumped_periodic"', 'fmu = "lumped_periodc"').replace('algorithm = "implicit"', 'algorithm = "newton"')
    with pytest.raises(ScenarioError) as info:
        load_scenario(write(tmp_path, text))
    msg = str(info.value)
    assert "bad.toml" in msg
    assert "simulation.step must be positive" in msg
    assert "stop_time" in msg and "must be after start_time" in msg
    assert "'lumped_periodc' is neither a built-in FMU" in msg and "lumped_periodic" in msg
    assert "coupling.algorithm = 'newton' is not one of jacobi, gauss-seidel, implicit" in msg
    assert len(info.value.problems) >= 4


def test_unknown_keys_suggest_the_valid_ones(tmp_path):
    text = default_text().replace("max_iterations = 30", "max_iteration = 30")
    with pytest.raises(ScenarioError, match="did you mean 'max_iterations'"):
        load_scenario(write(tmp_path, text))


def test_misspelled_variable_output_to_output_and_bad_parameter(tmp_path, built_fmus):
    text = default_text().replace('from = "vehicle.wheel[*].vz"', 'from = "vehicle.wheel[*].vzz"')
    text = text.replace('to = "wheel_rail.wheel[*].z"', 'to = "track.rail[*].z"')  # output -> output
    text = text.replace("leading_wheelset_x0_m = 0.0", "leading_wheelset_x0 = 0.0\nwheelbase_m = \"long\"")
    scenario = load_scenario(write(tmp_path, text))
    with pytest.raises(ScenarioError) as info:
        wiring_problems(scenario)
    msg = str(info.value)
    assert "no variable of 'vehicle' matches wheel[*].vzz" in msg
    assert "target track.rail[1].z is an output, not an input" in msg
    assert "has no parameter 'leading_wheelset_x0'" in msg and "leading_wheelset_x0_m" in msg
    assert "wheelbase_m must be a finite number (Real)" in msg


def test_input_fed_twice(tmp_path, built_fmus):
    text = default_text() + '\n[[connections]]\nfrom = "vehicle.wheel[*].z"\nto = "wheel_rail.rail[*].vz"\n'
    with pytest.raises(ScenarioError, match="already fed by"):
        wiring_problems(load_scenario(write(tmp_path, text)))


def test_steps_must_divide_the_interval(tmp_path):
    with pytest.raises(ScenarioError, match="whole number of steps"):
        load_scenario(overrides=["simulation.step=7e-5"])


def test_set_and_track_overrides():
    s = load_scenario(overrides=["coupling.algorithm=\"jacobi\"", "fmus.wheel_rail.parameters.irregularity.right.depth_m=1e-5"],
                      track="lumped_periodic", stop_time=0.01)
    assert s.coupling.algorithm == "jacobi"
    assert s.fmus["wheel_rail"].parameters["irregularity.right.depth_m"] == 1e-5
    assert s.fmus["track"].parameters == {}
    assert s.n_steps == 100


def test_cli_reports_user_errors_without_traceback(tmp_path):
    bad = write(tmp_path, "[simulation]\nstop_time = 0.1\nstep = 0\n")
    proc = subprocess.run([sys.executable, "-m", "orchestrator.cli", "validate", str(bad)],
                          check=False, capture_output=True, text=True)
    assert proc.returncode == 2
    assert "Traceback" not in proc.stderr
    assert "simulation.step must be positive" in proc.stderr and "no FMUs" in proc.stderr


def test_validate_command_accepts_the_default_scenario(built_fmus):
    proc = subprocess.run([sys.executable, "-m", "orchestrator.cli", "validate"], check=False, capture_output=True,
                          text=True)
    assert proc.returncode == 0, proc.stderr
    assert "valid: 3 FMUs, 36 connections, 3000 steps" in proc.stdout


def test_track_path_is_relative_to_the_working_directory_and_set_parametrises_it(tmp_path, monkeypatch, built_fmus):
    import shutil

    shutil.copy(built_fmus["winkler"], tmp_path / "my_track.fmu")
    monkeypatch.chdir(tmp_path)
    scenario = load_scenario(track="my_track.fmu", overrides=["fmus.track.parameters.rail_mass_per_m_kg=60.0"])
    assert scenario.fmus["track"].path == tmp_path / "my_track.fmu"
    assert scenario.fmus["track"].parameters == {"rail_mass_per_m_kg": 60.0}  # --set applies after --track

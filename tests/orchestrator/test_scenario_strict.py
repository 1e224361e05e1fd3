"""Bad scenarios that were accepted silently or crashed with a traceback: each exits 2 with the file and key.

The expected behaviour comes from the TOML 1.0 specification (booleans are true/false, not strings;
nan and inf are floats) and from the scenario contract in docs/cosimulation.md and docs/reliability.md.
"""
import shutil

import pytest

from orchestrator.cli import main
from orchestrator.errors import ScenarioError
from orchestrator.scenario import DEFAULT_SCENARIO, load_scenario
from orchestrator.validation import validate_scenario

DEFAULT = DEFAULT_SCENARIO.read_text()


def write(tmp_path, text, name="bad.toml"):
    f = tmp_path / name
    f.write_text(text) if isinstance(text, str) else f.write_bytes(text)
    return f


def problems(path=None, **kwargs):
    with pytest.raises(ScenarioError) as info:
        load_scenario(path, **kwargs)
    return str(info.value)


@pytest.mark.parametrize("edit, expected", [
    (("enabled = true", 'enabled = "false"'), "log.enabled must be true or false (a TOML boolean, not a string), got 'false'"),
    (('path = "logs"', "path = 5"), "log.path must be a folder or a .mcap file name, got 5"),
    (("stop_time = 0.30", "stop_time = inf"), "simulation.stop_time must be a finite number of seconds, got inf"),
    (("step = 1e-4", "step = nan"), "simulation.step must be a finite number of seconds, got nan"),
    (("start_time = 0.0", "start_time = -0.1"), "simulation.start_time must lie in [0, 1e+09] s"),
    (("nominal_tol = 1e-5", "nominal_tol = nan"), "coupling.nominal_tol must be a finite non-negative number, got nan"),
    (("rel_tol = 1e-6", "rel_tol = 1e-6\nabs_tol = -inf"), "coupling.abs_tol must be a finite non-negative number, got -inf"),
    (("rel_tol = 1e-6", "rel_tol = inf"), "coupling.rel_tol must be a finite non-negative number, got inf"),
    (("max_iterations = 30", "max_iterations = 30.5"), "coupling.max_iterations must be a whole number >= 1"),
    (('algorithm = "implicit"', "algorithm = 3"), "coupling.algorithm = 3 is not one of"),
    (("overwrite = false", "overwrite = 1"), "log.overwrite must be true or false"),
])
def test_wrong_types_are_named(tmp_path, edit, expected):
    msg = problems(write(tmp_path, DEFAULT.replace(*edit)))
    assert expected in msg and "bad.toml" in msg


def test_sections_of_the_wrong_type(tmp_path):
    text = 'simulation = 3\ncoupling = [1]\nconnections = 7\n[fmus.track]\nfmu = "winkler"\n[log]\npath = "x"\n'
    msg = problems(write(tmp_path, text))
    assert "[simulation] must be a table, got 3" in msg
    assert "[coupling] must be a table, got [1]" in msg
    assert "connections must be an array of tables" in msg


def test_override_of_a_section_and_unparseable_times(tmp_path):
    assert "[fmus] must be a table" in problems(overrides=["fmus=3"])
    assert "simulation.stop_time must be a finite number of seconds, got inf" in problems(stop_time=float("inf"))


def test_non_utf8_scenario(tmp_path):
    msg = problems(write(tmp_path, b"[simulation]\nstop_time = 0.1 # \xff\xfe\n"))
    assert "bad.toml: not UTF-8 text (TOML files are UTF-8): byte 0xff at offset" in msg


def test_no_connections_and_unconnected_inputs(tmp_path, built_fmus):
    no_connections = DEFAULT.split("# Connections")[0] + "\n[log]\nenabled = false\n"
    assert "no connections: add [[connections]]" in problems(write(tmp_path, no_connections))
    dropped = DEFAULT.replace('[[connections]]\nfrom = "vehicle.wheel[*].vz"\nto = "wheel_rail.wheel[*].vz"\n', "")
    with pytest.raises(ScenarioError) as info:
        validate_scenario(write(tmp_path, dropped, "unconnected.toml"), overrides=["log.enabled=false"])
    msg = str(info.value)
    assert "unconnected.toml: inputs of 'wheel_rail' not connected: wheel[1].vz, wheel[2].vz, wheel[3].vz, wheel[4].vz" in msg
    assert "fmus.wheel_rail.unconnected_inputs" in msg


def test_every_phase_is_reported_in_one_pass(tmp_path, built_fmus):
    """Structure (a negative step), names (a misspelled variable), values (a missing profile file) and the
    log target (an existing file without --force), in one ScenarioError."""
    existing = tmp_path / "exists.mcap"
    existing.write_bytes(b"not a log")
    text = DEFAULT.replace("step = 1e-4", "step = -1e-4").replace('from = "vehicle.wheel[*].vz"', 'from = "vehicle.wheel[*].vzz"')
    text = text.replace('"irregularity.right.kind" = "cosine"', '"irregularity.right.kind" = "file"\n'
                        '"irregularity.right.file" = "missing_profile.csv"')
    with pytest.raises(ScenarioError) as info:
        validate_scenario(write(tmp_path, text), out=existing)
    msg = str(info.value)
    assert "simulation.step must be positive" in msg  # structure
    assert "no variable of 'vehicle' matches wheel[*].vzz" in msg  # names
    assert "missing_profile.csv: rail profile file not found" in msg and "irregularity.right.file" in msg  # values
    assert "exists.mcap exists; pass --force" in msg and "--out" in msg  # log target, blamed on the option


@pytest.mark.parametrize("rows, expected", [
    ("x_m,dz_m,extra\n0,0,1\n1,0,1\n", ":1: header must be 'x_m,z_m' or 'x_m,dz_m'"),
    ("x_m,dz_m\n0,0\n0.5,1e-5,7\n1,0\n", ":3: expected exactly two columns (x_m,dz_m), got 3"),
    ("x_m,dz_m\n0,0\n# a comment\n\n1,nan\n", ":5: values must be finite"),
    ("x_m,dz_m\n0,0\n1,1e-5\n0.5,0\n", ":4: x_m = 0.5 does not increase"),
    ("x_m,dz_m\n0,0\n", "a profile needs at least two rows, got 1"),
    ("", "empty file"),
])
def test_profile_csv_checks_name_the_file_line_and_key(tmp_path, built_fmus, rows, expected):
    csv = tmp_path / "profile.csv"
    csv.write_text(rows)
    overrides = ['fmus.wheel_rail.parameters.irregularity.right.kind="file"',
                 f'fmus.wheel_rail.parameters.irregularity.right.file="{csv}"']
    with pytest.raises(ScenarioError) as info:
        validate_scenario(overrides=overrides + ["log.enabled=false"])
    msg = str(info.value)
    assert f"{csv}{expected}" in msg or (expected in msg and str(csv) in msg), msg
    assert "fmus.wheel_rail.parameters" in msg and "irregularity.right.file" in msg


def test_relative_track_and_file_overrides_are_taken_from_the_working_directory(tmp_path, monkeypatch, build_test_fmu,
                                                                             built_fmus):
    """A relative --track path was resolved against the scenario's folder, not where the user typed it."""
    work = tmp_path / "work"
    (work / "models").mkdir(parents=True)
    shutil.copy(build_test_fmu("faulty_track_fmu.py"), work / "models" / "track.fmu")
    (work / "dz.csv").write_text("x_m,dz_m\n0,0\n0.1,1e-5\n0.2,0\n")
    monkeypatch.chdir(work)
    s = load_scenario(track="models/track.fmu", overrides=['fmus.wheel_rail.parameters.irregularity.right.file="dz.csv"'])
    assert s.fmus["track"].path == (work / "models" / "track.fmu").resolve()
    assert s.fmus["wheel_rail"].parameters["irregularity.right.file"] == str((work / "dz.csv").resolve())
    msg = problems(track="models/nothere.fmu")
    assert "--track models/nothere.fmu: fmus.track.fmu = 'models/nothere.fmu' is neither" in msg


def test_override_problems_name_the_override_not_the_file():
    msg = problems(overrides=['coupling.algorithm="newton"'])
    assert "--set coupling.algorithm=\"newton\": coupling.algorithm = 'newton' is not one of" in msg
    assert str(DEFAULT_SCENARIO) not in msg


def test_a_bad_sweep_case_is_blamed_on_the_sweep_file(tmp_path, built_fmus):
    from orchestrator.sweep import load_sweep, run_case

    f = write(tmp_path, 'stop_time = 0.002\n[[cases]]\nname = "bad"\nset = {"coupling.acceleration" = "magic"}\n',
              "my_sweep.toml")
    (case,) = load_sweep(f).cases
    row = run_case(case, None).row
    assert row["status"] == "failed"
    assert "my_sweep.toml (case bad): coupling.acceleration = 'magic' is not one of" in row["error"]
    assert "default.toml" not in row["error"]


def test_cli_exit_2_without_traceback_and_no_log_left(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    bad = write(tmp_path, DEFAULT.replace("enabled = true", 'enabled = "false"'))
    assert main(["run", str(bad), "--no-progress", "--out", str(tmp_path / "run.mcap")]) == 2
    err = capsys.readouterr().err
    assert "log.enabled must be true or false" in err and "Traceback" not in err
    assert "partial log" not in err and not (tmp_path / "run.mcap").exists()


def test_fmu_parameters_get_their_declared_type(build_test_fmu, built_fmus):
    """Parameters are checked against the type the model description declares (FMI 2.0 section 2.2.7):
    NaN gave 'cannot convert float NaN to integer', a string "false" became True."""
    fmu = str(build_test_fmu("faulty_track_fmu.py"))
    with pytest.raises(ScenarioError) as info:
        validate_scenario(track=fmu, overrides=["fmus.track.parameters.fault=nan", 'fmus.track.parameters.hang_s="1"',
                                                "fmus.track.parameters.stiffness=inf", "log.enabled=false"])
    msg = str(info.value)
    assert "--set fmus.track.parameters.fault=nan: fmus.track.parameters.fault: expected an Integer" in msg
    assert "fmus.track.parameters.hang_s: expected a Real (a number), got '1'" in msg
    assert "fmus.track.parameters.stiffness: expected a finite number, got inf" in msg

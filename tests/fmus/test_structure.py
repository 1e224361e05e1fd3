"""The wheel count as a structural (build-time) parameter, seen from outside: the CLI in a fresh process, fmpy's
validator and model-description reader, a scenario that names it, and the errors a user meets.

References: the interface contract (docs/interface.md: wheels i = 1..N in pairs per wheelset, ports
body[i].key); FMI 2.0 section 2.2 (a model description fixes its variables, so a different count is a
different FMU with another GUID); the scenario contract (exit 2 naming file and key, docs/reliability.md).
"""
from __future__ import annotations

import subprocess
import sys
import zipfile

import fmpy
import pytest
from fmpy.validation import validate_fmu

from fmus.build import FMU_SPECS, fmu_path, structured
from fmus.fmu_runtime import STRUCTURE_FILE
from orchestrator.cli import main
from orchestrator.errors import ScenarioError
from orchestrator.scenario import DEFAULT_SCENARIO, load_scenario

DEFAULT = DEFAULT_SCENARIO.read_text()


def railcosim(*args):
    return subprocess.run([sys.executable, "-m", "orchestrator.cli", *args], capture_output=True, text=True, timeout=600)


@pytest.fixture(scope="module")
def hertz_8():
    proc = railcosim("build", "hertz", "--wheels", "8")
    assert proc.returncode == 0, proc.stderr
    return fmu_path("hertz_8wheels")


def test_an_eight_wheel_build_is_its_own_valid_fmu(hertz_8, built_fmus):
    assert validate_fmu(str(hertz_8)) == []
    md8, md4 = fmpy.read_model_description(str(hertz_8)), fmpy.read_model_description(str(built_fmus["hertz"]))
    assert md8.guid != md4.guid
    inputs8 = [v.name for v in md8.modelVariables if v.causality == "input"]
    inputs4 = [v.name for v in md4.modelVariables if v.causality == "input"]
    assert len(inputs8) == 2 * len(inputs4)
    assert {f"wheel[{i}].z" for i in range(1, 9)} <= set(inputs8) and "wheel[9].z" not in inputs8
    # every output's dependencies stay within its own wheel (the contact is per wheel), for wheels 5..8 too
    for out in md8.outputs:
        wheel = out.variable.name.split("[")[1].split("]")[0]
        assert out.dependencies and all(dep.name.split("[")[1].split("]")[0] == wheel for dep in out.dependencies), \
            out.variable.name
    with zipfile.ZipFile(hertz_8) as z:
        assert f"resources/{STRUCTURE_FILE}" in z.namelist()
    with zipfile.ZipFile(built_fmus["hertz"]) as z:  # the default count needs no structure: the plain FMU
        assert f"resources/{STRUCTURE_FILE}" not in z.namelist()


@pytest.mark.parametrize("name, wheels, expected", [
    ("rigid_bogie", 8, "a bogie has 4 wheels, not 8"),
    ("hertz", 3, "an even number >= 2, not 3"),
])
def test_cli_refuses_a_count_the_model_cannot_have(name, wheels, expected):
    proc = railcosim("build", name, "--wheels", str(wheels))
    assert proc.returncode == 2 and expected in proc.stderr and "Traceback" not in proc.stderr


def test_the_default_count_is_the_plain_fmu():
    assert structured("hertz", {"wheels": 4}) is FMU_SPECS["hertz"]
    assert structured("hertz", {"wheels": 8}).stem == "hertz_8wheels"


def _scenario(tmp_path, section, line):
    f = tmp_path / "s.toml"
    f.write_text(DEFAULT.replace(f'[fmus.{section}]\n', f'[fmus.{section}]\n{line}\n', 1))
    return f


@pytest.mark.parametrize("line, expected", [
    ("structure = { wheels = 7 }", "fmus.wheel_rail.structure: wheels = 7: hertz: wheels come in pairs"),
    ("structure = { axles = 4 }", "fmus.wheel_rail.structure: unknown structural parameter 'axles'; known: wheels"),
    ('structure = { wheels = "8" }', "fmus.wheel_rail.structure: wheels must be a whole number, got '8'"),
    ("structure = 8", "fmus.wheel_rail.structure must be a table, e.g. { wheels = 8 }, got 8"),
])
def test_bad_structures_are_named_with_file_and_key(tmp_path, line, expected):
    with pytest.raises(ScenarioError) as info:
        load_scenario(_scenario(tmp_path, "wheel_rail", line))
    assert expected in str(info.value) and "s.toml" in str(info.value)


def test_fmus_of_different_counts_cannot_be_wired_pair_by_pair(tmp_path, capsys, hertz_8):
    """A bogie (4 wheels) on an 8-wheel contact: validate exits 2 naming the counts, before any run."""
    f = _scenario(tmp_path, "wheel_rail", "structure = { wheels = 8 }")
    assert main(["validate", str(f)]) == 2
    err = capsys.readouterr().err
    assert "the [*] indices differ: vehicle has [1..4], wheel_rail has [1..8]" in err and "Traceback" not in err

"""The master is generic: a C FMU compiled at test time (not made by pythonfmu) stands in for the track."""
import shutil
import subprocess
import zipfile
from pathlib import Path

import fmpy
import numpy as np
import pytest
from fmpy.validation import validate_fmu

from orchestrator.errors import ScenarioError
from orchestrator.execution import run_scenario
from orchestrator.observers import MemoryObserver

SOURCE = Path(__file__).parent / "data" / "static_track.c"
K = 2.03e8


def _variables() -> str:
    rows = []
    for i in range(4):
        rows.append(f'<ScalarVariable name="wheel[{i + 1}].x" valueReference="{i}" causality="input" variability="continuous" description="[m] wheel position"><Real start="0"/></ScalarVariable>')
    for i in range(4):
        rows.append(f'<ScalarVariable name="wheel[{i + 1}].Fz" valueReference="{4 + i}" causality="input" variability="continuous" description="[N] wheel load"><Real start="115000"/></ScalarVariable>')
    for i in range(4):
        rows.append(f'<ScalarVariable name="rail[{i + 1}].z" valueReference="{8 + i}" causality="output" variability="continuous" initial="exact" description="[m] rail displacement"><Real start="0"/></ScalarVariable>')
    for i in range(4):
        rows.append(f'<ScalarVariable name="rail[{i + 1}].vz" valueReference="{12 + i}" causality="output" variability="continuous" initial="exact" description="[m/s] rail velocity"><Real start="0"/></ScalarVariable>')
    rows.append('<ScalarVariable name="stiffness" valueReference="16" causality="parameter" variability="fixed" description="[N/m] support stiffness"><Real start="2.03e8"/></ScalarVariable>')
    return "\n".join(rows)


@pytest.fixture(scope="module")
def c_track_fmu(tmp_path_factory):
    if shutil.which("gcc") is None:
        pytest.fail("gcc is needed to compile the test FMU (.ci/run installs it)")
    work = tmp_path_factory.mktemp("c_fmu")
    include = Path(fmpy.__file__).parent / "c-code"
    lib = work / "static_track.so"
    subprocess.run(["gcc", "-shared", "-fPIC", "-O2", f"-I{include}", str(SOURCE), "-o", str(lib)], check=True)
    outputs = "".join(f'<Unknown index="{9 + i}"/>' for i in range(8))
    md = f'''<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="static_track" guid="{{8c4e810f-3df3-4a00-8276-176fa3c9f000}}" generationTool="hand-written C" variableNamingConvention="structured">
<CoSimulation modelIdentifier="static_track" canGetAndSetFMUstate="false" canHandleVariableCommunicationStepSize="true"/>
<ModelVariables>
{_variables()}
</ModelVariables>
<ModelStructure><Outputs>{outputs}</Outputs></ModelStructure>
</fmiModelDescription>'''
    fmu = work / "static_track.fmu"
    with zipfile.ZipFile(fmu, "w") as z:
        z.writestr("modelDescription.xml", md)
        z.write(lib, "binaries/linux64/static_track.so")
    assert validate_fmu(str(fmu)) == []
    return fmu


def test_foreign_fmu_runs_as_the_track_under_gauss_seidel(c_track_fmu, short_scenario, built_fmus):
    scenario = short_scenario(stop_time=0.01, track=str(c_track_fmu),
                              overrides=['coupling.algorithm="gauss-seidel"'])
    memory = MemoryObserver()
    run_scenario(scenario, [memory])
    F = memory.series("track", "wheel[1].Fz")
    z = memory.series("track", "rail[1].z")
    # the static spring holds the static load: rail deflection F/k at every step (the rail input lags a step)
    assert np.allclose(z[1:], F[1:] / K, rtol=1e-12)
    assert memory.series("wheel_rail", "wheel[1].Fz")[0] == pytest.approx(115e3)
    assert memory.info.instances["track"].generation_tool == "hand-written C"


def test_implicit_coupling_refuses_a_stateless_fmu(c_track_fmu, short_scenario, built_fmus):
    scenario = short_scenario(track=str(c_track_fmu))
    with pytest.raises(ScenarioError, match="'track' cannot .*canGetAndSetFMUstate"):
        run_scenario(scenario, [MemoryObserver()])


def test_validate_refuses_what_run_refuses(c_track_fmu, tmp_path, built_fmus):
    """`validate` prepares the run as `run` does: the implicit scheme's need for FMU state is checked there."""
    import sys

    proc = subprocess.run([sys.executable, "-m", "orchestrator.cli", "validate", "--track", str(c_track_fmu)],
                          capture_output=True, text=True, cwd=tmp_path)
    assert proc.returncode == 2 and "canGetAndSetFMUstate" in proc.stderr and "Traceback" not in proc.stderr

"""The master with foreign FMUs beyond the railway contract: Integer and Boolean signals, an FMU that ends
the simulation itself (fmi2Discard + fmi2Terminated, as the Modelica Reference FMU Stair does), and a
cut loop of non-force signals whose tolerance must follow the signals' own scale.

The FMUs are C sources compiled at test time (tests/orchestrator/data/toy_fmus.c); the expected values
are closed forms of their equations (a stair counter, x = n + flag/2, the fixed point of two gains).
"""
from __future__ import annotations

import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import fmpy
import numpy as np
import pytest
from fmpy.validation import validate_fmu
from mcap.reader import make_reader

from orchestrator.execution import run_scenario
from orchestrator.observers import MemoryObserver
from orchestrator.scenario import load_scenario

SOURCE = Path(__file__).parent / "data" / "toy_fmus.c"
VARIABLES = {
    "STAIR": [("counter", 0, "output", "discrete", "Integer", None), ("odd", 1, "output", "discrete", "Boolean", None),
              ("period", 2, "parameter", "fixed", "Real", "0.1"), ("stop", 3, "parameter", "fixed", "Real", "1e300")],
    "LISTENER": [("n", 0, "input", "discrete", "Integer", "0"), ("flag", 1, "input", "discrete", "Boolean", "false"),
                 ("x", 2, "output", "continuous", "Real", None)],
    "GAIN": [("u", 0, "input", "continuous", "Real", "0"), ("y", 1, "output", "continuous", "Real", None),
             ("k", 2, "parameter", "fixed", "Real", "1"), ("b", 3, "parameter", "fixed", "Real", "0")],
}


def _model_description(model: str) -> str:
    rows, outputs, inputs = [], [], []
    for k, (name, vr, causality, variability, kind, start) in enumerate(VARIABLES[model], start=1):
        initial = ' initial="calculated"' if causality == "output" else ""
        value = f' start="{start}"' if start is not None else ""
        rows.append(f'<ScalarVariable name="{name}" valueReference="{vr}" causality="{causality}" '
                    f'variability="{variability}"{initial}><{kind}{value}/></ScalarVariable>')
        (outputs if causality == "output" else inputs if causality == "input" else []).append(k)
    deps = " ".join(map(str, inputs))
    unknowns = "".join(f'<Unknown index="{k}" dependencies="{deps}"/>' for k in outputs)
    return f'''<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="{model.lower()}" guid="{{5e1f2c3a-0000-4000-8000-00000000000{len(model)}}}"
 generationTool="hand-written C" variableNamingConvention="flat">
<CoSimulation modelIdentifier="{model.lower()}" canGetAndSetFMUstate="true" canHandleVariableCommunicationStepSize="true"/>
<ModelVariables>{"".join(rows)}</ModelVariables>
<ModelStructure><Outputs>{unknowns}</Outputs><InitialUnknowns>{unknowns}</InitialUnknowns></ModelStructure>
</fmiModelDescription>'''


@pytest.fixture(scope="module")
def toy_fmus(tmp_path_factory) -> dict[str, Path]:
    if shutil.which("gcc") is None:
        pytest.fail("gcc is needed to compile the test FMUs (.ci/run installs it)")
    work = tmp_path_factory.mktemp("toy_fmus")
    include = Path(fmpy.__file__).parent / "c-code"
    out = {}
    for model in VARIABLES:
        lib = work / f"{model.lower()}.so"
        subprocess.run(["gcc", "-shared", "-fPIC", "-O2", f"-DMODEL_{model}", f"-I{include}", str(SOURCE), "-o",
                        str(lib), "-lm"], check=True)
        fmu = work / f"{model.lower()}.fmu"
        with zipfile.ZipFile(fmu, "w") as z:
            z.writestr("modelDescription.xml", _model_description(model))
            z.write(lib, f"binaries/linux64/{model.lower()}.so")
        assert validate_fmu(str(fmu)) == [], model
        out[model.lower()] = fmu
    return out


def _scenario(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "toy.toml"
    path.write_text(text)
    return path


def _stair_scenario(tmp_path, toy_fmus, stop: float) -> Path:
    return _scenario(tmp_path, f'''
[simulation]
stop_time = 1.0
step = 0.05
[coupling]
algorithm = "implicit"
[fmus.stair]
fmu = "{toy_fmus["stair"]}"
parameters = {{ period = 0.1, stop = {stop} }}
[fmus.listener]
fmu = "{toy_fmus["listener"]}"
[[connections]]
from = "stair.counter"
to = "listener.n"
[[connections]]
from = "stair.odd"
to = "listener.flag"
[log]
t0 = "zero"
''')


def test_integer_and_boolean_signals_are_connected_and_logged(toy_fmus, tmp_path, decode_mcap):
    from orchestrator.mcap_log import McapObserver

    scenario = load_scenario(_stair_scenario(tmp_path, toy_fmus, stop=10.0), out=tmp_path / "stair.mcap")
    memory = MemoryObserver()
    run_scenario(scenario, [memory, McapObserver(tmp_path / "stair.mcap")])
    t = memory.times
    counter = np.floor(t / 0.1 + 1e-9)
    assert np.array_equal(memory.series("stair", "counter"), counter)
    assert np.array_equal(memory.series("listener", "n"), counter)
    assert np.array_equal(memory.series("listener", "x"), counter + 0.5 * (counter % 2))
    # read back with the mcap and protobuf libraries, not our reader: typed fields (sfixed32, bool), and the
    # listener's inputs are not repeated: the wiring metadata says they are the stair's outputs
    rows = [r for _, _, _, r in decode_mcap(tmp_path / "stair.mcap", topics=["/cosim/fmu/stair/outputs"])]
    assert [r["counter"] for r in rows] == counter.astype(int).tolist()
    assert [r["odd"] for r in rows] == (counter % 2 == 1).tolist()
    with open(tmp_path / "stair.mcap", "rb") as f:
        reader = make_reader(f)
        wiring = next(m.metadata for m in reader.iter_metadata() if m.name == "wiring")
        f.seek(0)
        topics = {c.topic for c in make_reader(f).get_summary().channels.values()}
    assert wiring == {"listener.n": "stair.counter same", "listener.flag": "stair.odd same"}
    assert "/cosim/fmu/listener/inputs" not in topics


def test_an_fmu_that_ends_the_simulation_stops_the_run_cleanly_at_that_time(toy_fmus, tmp_path):
    scenario = load_scenario(_stair_scenario(tmp_path, toy_fmus, stop=0.55), overrides=["log.enabled=false"])
    memory = MemoryObserver()
    summary = run_scenario(scenario, [memory])
    assert summary.terminated_by == "stair" and summary.end_ns == 550_000_000
    assert memory.times[-1] == pytest.approx(0.55) and summary.steps == 11
    assert any("requested the end of the simulation" in text for _, _, text in memory.logs)


def test_the_cli_reports_the_termination_and_exits_0(toy_fmus, tmp_path):
    path = _stair_scenario(tmp_path, toy_fmus, stop=0.55)
    proc = subprocess.run([sys.executable, "-m", "orchestrator.cli", "run", str(path), "--no-progress",
                           "--out", str(tmp_path / "cli.mcap")], capture_output=True, text=True, cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert "'stair' ended the simulation at t=0.55 s" in proc.stdout


def _loop_scenario(tmp_path, toy_fmus, coupling: str) -> Path:
    return _scenario(tmp_path, f'''
[simulation]
stop_time = 0.01
step = 0.001
[coupling]
algorithm = "implicit"
acceleration = "none"
max_iterations = 100
{coupling}
[fmus.a]
fmu = "{toy_fmus["gain"]}"
parameters = {{ k = 0.9, b = 0.2 }}
[fmus.b]
fmu = "{toy_fmus["gain"]}"
parameters = {{ k = 1.0, b = 0.0 }}
[[connections]]
from = "a.y"
to = "b.u"
[[connections]]
from = "b.y"
to = "a.u"
[log]
enabled = false
''')


@pytest.mark.parametrize("coupling, bound", [("", 2e-4), ("abs_tol = 1.0", None)])
def test_a_cut_loop_of_signals_of_order_one_converges_to_their_scale(toy_fmus, tmp_path, coupling, bound):
    """y = 0.9 y + 0.2: fixed point 2, a contraction of 0.9 per pass. The default tolerance scales with
    the signals' nominal (1 here): plain fixed-point iteration stops at a residual of 1e-5, an error of
    at most 1e-5 / (1 - 0.9). An absolute 1.0 (the old default, in newtons for forces) stops while the
    error is still of the order of the signal."""
    memory = MemoryObserver()
    run_scenario(load_scenario(_loop_scenario(tmp_path, toy_fmus, coupling)), [memory])
    error = abs(memory.series("b", "y")[-1] - 2.0)
    if bound is not None:
        assert error < bound
    else:
        assert error > 1e-2

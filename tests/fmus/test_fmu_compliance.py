"""Every built FMU: fmpy validate clean, runs alone, rollback through FMU state is bit-identical."""
import gc
import sys
import types
import zipfile

import fmpy
import numpy as np
import pytest
from fmpy.fmi2 import FMU2Slave
from fmpy.validation import validate_fmu

from fmus.build import FMU_SPECS, is_stale, shipped_sources

NAMES = sorted(FMU_SPECS)


@pytest.mark.parametrize("name", NAMES)
def test_fmpy_validate_reports_no_problems(built_fmus, name):
    assert validate_fmu(str(built_fmus[name])) == []


@pytest.mark.parametrize("name", NAMES)
def test_runs_alone_under_simulate_fmu(built_fmus, name):
    result = fmpy.simulate_fmu(str(built_fmus[name]), stop_time=0.002, step_size=1e-4)
    assert len(result) >= 20
    for field in result.dtype.names:
        assert np.all(np.isfinite(result[field])), field


def _open(path, instance):
    md = fmpy.read_model_description(str(path))
    fmu = FMU2Slave(guid=md.guid, unzipDirectory=fmpy.extract(str(path)),
                    modelIdentifier=md.coSimulation.modelIdentifier, instanceName=instance)
    fmu.instantiate()
    fmu.setupExperiment(startTime=0.0)
    fmu.enterInitializationMode()
    fmu.exitInitializationMode()
    ins = [v for v in md.modelVariables if v.causality == "input" and v.type == "Real"]
    outs = [v.valueReference for v in md.modelVariables if v.causality == "output" and v.type == "Real"]
    return md, fmu, ins, outs


def _drive(fmu, ins, outs, t0, n, h=1e-4):
    """Step n times with inputs varying around their start values; returns the outputs of every step."""
    rows = []
    for k in range(n):
        t = t0 + k * h
        values = [float(v.start or 0.0) * (1 + 0.01 * np.sin(300 * t + j)) + 1e-6 * np.cos(500 * t + j)
                  for j, v in enumerate(ins)]
        fmu.setReal([v.valueReference for v in ins], values)
        fmu.doStep(t, h, noSetFMUStatePriorToCurrentPoint=False)
        rows.append(fmu.getReal(outs))
    return np.array(rows)


@pytest.mark.parametrize("name", NAMES)
def test_rollback_is_bit_identical(built_fmus, name):
    md, fmu, ins, outs = _open(built_fmus[name], f"rollback_{name}")
    try:
        _drive(fmu, ins, outs, 0.0, 20)
        state = fmu.getFMUState()
        first = _drive(fmu, ins, outs, 20e-4, 15)
        fmu.setFMUState(state)
        second = _drive(fmu, ins, outs, 20e-4, 15)
        fmu.setFMUState(state)  # a saved state can be restored again
        third = _drive(fmu, ins, outs, 20e-4, 15)
        fmu.freeFMUState(state)
        assert np.array_equal(first, second) and np.array_equal(first, third)
        assert md.coSimulation.canGetAndSetFMUstate
    finally:
        fmu.terminate()
        fmu.freeInstance()


def test_pythonfmu_stolen_module_reference_is_balanced(built_fmus):
    """pythonfmu 0.7.0 findClass Py_DECREFs the borrowed module dict once per fmi2Instantiate.

    Each instantiation re-executes the adapter module into the same dict, creating new function
    objects that own references to it. Our base class adds one balancing reference per instance,
    which cancels the stolen one: the dict's reference count then grows by exactly the number of new
    owners. (Without the balance it grows by one less each time, until the dict is freed in use.)
    """
    path = built_fmus["hertz"]
    with zipfile.ZipFile(path) as z:
        slave_module = z.read("resources/slavemodule.txt").decode().strip()
    rows = []
    for k in range(4):
        _, fmu, _, _ = _open(path, f"refcount_{k}")
        d = sys.modules[slave_module].__dict__
        gc.collect()
        owners = sum(1 for o in gc.get_objects() if isinstance(o, types.FunctionType) and o.__globals__ is d)
        rows.append((sys.getrefcount(d), owners))
        fmu.terminate()
        fmu.freeInstance()
    growth = [(b[0] - a[0]) - (b[1] - a[1]) for a, b in zip(rows, rows[1:])]
    assert growth == [0, 0, 0]


def test_built_fmus_are_up_to_date_and_ship_their_imports(built_fmus):
    for name, spec in FMU_SPECS.items():
        assert not is_stale(spec)
        shipped = {p.name for p in shipped_sources(spec.script)}
        assert "fmu_runtime.py" in shipped
    assert "hertz.py" in {p.name for p in shipped_sources(FMU_SPECS["hertz"].script)}


def test_the_imports_of_a_source_are_parsed_once_per_content(tmp_path, monkeypatch):
    """The staleness check follows the shipped sources' imports from a cache keyed by each file's sha256:
    the names are those of the statements (Python reference, 7.11: ``from m import n`` names the module m
    and maybe a submodule m.n), nested ones included; an edited file is parsed again."""
    import fmus.build as build

    monkeypatch.setattr(build, "BUILD_DIR", tmp_path / "build")
    monkeypatch.setattr(build, "_import_cache", None)
    source = tmp_path / "adapter.py"
    source.write_text("import fmus.parameters as p\n\ndef f():\n    from contact_model.hertz import hertz_contact\n")
    expected = ["fmus.parameters", "contact_model.hertz", "contact_model.hertz.hertz_contact"]
    assert build.imported_names(source) == expected
    parsed = []
    monkeypatch.setattr(build, "_names_in", lambda path, inner=build._names_in: parsed.append(path) or inner(path))
    monkeypatch.setattr(build, "_import_cache", None)  # a new process: read back from the cache file
    assert build.imported_names(source) == expected and parsed == []
    source.write_text("from fmus import fmu_runtime\n")
    assert build.imported_names(source) == ["fmus", "fmus.fmu_runtime"] and parsed == [source]


def test_rebuilds_are_byte_identical_with_a_stable_content_guid(built_fmus, tmp_path, monkeypatch):
    """Identical sources give identical .fmu bytes and GUID (fixed zip timestamps and order, no build time,
    a GUID digested from the content), as issue 10 asks of FMUs exchanged with other tools."""
    import fmus.build as build

    monkeypatch.setattr(build, "BUILD_DIR", tmp_path)
    first = build.build_fmu(FMU_SPECS["hertz"]).read_bytes()
    second = build.build_fmu(FMU_SPECS["hertz"]).read_bytes()
    assert first == second == built_fmus["hertz"].read_bytes()
    guids = {fmpy.read_model_description(str(p)).guid for p in built_fmus.values()}
    assert len(guids) == len(built_fmus)
    with zipfile.ZipFile(tmp_path / "hertz.fmu") as z:
        assert {i.date_time for i in z.infolist()} == {build.ZIP_DATE}


_IMPORT_COUNTING_COMPILES = """
import builtins, importlib, sys
sys.path.insert(0, sys.argv[1])
compiled, compile_ = [], builtins.compile
builtins.compile = lambda source, filename, *a, **k: compiled.append(filename) or compile_(source, filename, *a, **k)
importlib.import_module(open(sys.argv[1] + "/slavemodule.txt").read().strip())
print(len([f for f in compiled if f.startswith(sys.argv[1])]), len([m for m in sys.modules if m.startswith("railcosim_")]))
"""


@pytest.mark.parametrize("name", ["hertz", "flexible_bogie"])
def test_a_fresh_unpack_imports_its_modules_without_compiling_them(built_fmus, name, tmp_path):
    """The FMU ships its sources byte-compiled for the building Python, checked against each source's hash
    (PEP 552), so a host on that Python compiles nothing from an FMU unpacked for this run (the import
    system itself decides, in a fresh interpreter, by the stdlib's rules; the reference is the same import
    with the .pyc files removed, which compiles every module)."""
    import subprocess

    with zipfile.ZipFile(built_fmus[name]) as z:
        z.extractall(tmp_path / "with")
        z.extractall(tmp_path / "without", [n for n in z.namelist() if not n.endswith(".pyc")])
    counts = {}
    for variant in ("with", "without"):
        proc = subprocess.run([sys.executable, "-B", "-c", _IMPORT_COUNTING_COMPILES, str(tmp_path / variant / "resources")],
                              capture_output=True, text=True, timeout=120)
        assert proc.returncode == 0, proc.stderr
        counts[variant] = [int(v) for v in proc.stdout.split()]
    compiled_with, modules = counts["with"]
    compiled_without, _ = counts["without"]
    assert modules > 5 and compiled_without >= modules and compiled_with == 0


def test_shipped_sources_live_under_a_private_package(built_fmus):
    """No FMU ships a top-level fmus/ or contact_model/ package that would shadow the installed ones."""
    for path in built_fmus.values():
        with zipfile.ZipFile(path) as z:
            names = z.namelist()
            slave = z.read("resources/slavemodule.txt").decode()
        tops = {n.split("/")[1] for n in names if n.startswith("resources/") and n.count("/") >= 2}
        assert not tops & {"fmus", "contact_model"}
        assert any(t.startswith("railcosim_") for t in tops) and f"resources/{slave}.py" in names


def test_fmu_state_serializes_and_restores_bit_identically(built_fmus):
    md, fmu, ins, outs = _open(built_fmus["hertz"], "serialize")
    try:
        _drive(fmu, ins, outs, 0.0, 5)
        blob = fmu.serializeFMUstate(fmu.getFMUState())
        first = _drive(fmu, ins, outs, 5e-4, 5)
        fmu.setFMUState(fmu.deSerializeFMUstate(blob))
        assert np.array_equal(first, _drive(fmu, ins, outs, 5e-4, 5))
        assert md.coSimulation.canSerializeFMUstate
    finally:
        fmu.terminate()
        fmu.freeInstance()


def test_a_wrong_type_value_reference_is_an_error_message_not_a_crash(built_fmus):
    """An importer that asks a Real through fmi2GetInteger (or sets it by fmi2SetBoolean, or names a value
    reference that does not exist) gets an error logged, never a Python exception raised into pythonfmu
    (which corrupts the heap); the instance goes on working."""
    from orchestrator.slave import FmuSlave

    slave = FmuSlave("wrong_type", built_fmus["hertz"])
    try:
        slave.select_ports([], ["wheel[1].Fz"])
        slave.instantiate(0.0)
        vr = slave.variables["wheel[1].Fz"].valueReference
        slave._fmu.getInteger([vr])
        slave._fmu.setBoolean([vr], [True])
        slave._fmu.getReal([10_000])
        assert slave.get_outputs()[0] == pytest.approx(115e3)
        text = "\n".join(slave.messages)
        assert "get_integer" in text and "set_boolean" in text and "10000" in text
    finally:
        slave.close()

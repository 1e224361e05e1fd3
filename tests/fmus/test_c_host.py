"""railcosim FMUs in a non-Python host: a minimal C master (data/c_host.c), compiled here, dlopens each
built FMU in a fresh process with a clean environment (no LD_PRELOAD, PYTHONPATH or VIRTUAL_ENV, PATH
/usr/bin:/bin), steps it 100 times and must exit 0; its outputs are checked against closed-form values
and must equal those of the same run in the Python host (fmpy, in this process).
"""
import dataclasses
import os
import re
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import fmpy
import numpy as np
import pytest
from fmpy.fmi2 import FMU2Slave

from fmus import build, host_loader
from fmus.build import FMU_SPECS

SOURCE = Path(__file__).parent / "data" / "c_host.c"
# OpenBLAS's kernel choice (OPENBLAS_CORETYPE, cache sizes) is a setting of the machine, not of Python: the C
# host gets this process's, so that both hosts run the same BLAS kernels and the numbers can be compared bit for bit
CLEAN_ENV = {"PATH": "/usr/bin:/bin"} | {k: v for k, v in os.environ.items() if k.startswith("OPENBLAS_")}
N_STEPS, H = 100, 1e-4
F_STATIC = 115e3  # [N] the paper's static wheel load (reference data §1), every FMU's start load
K_SLEEPER = 2.03e8  # [N/m] the paper's track stiffness over a sleeper (reference data §1)
# wheels 1, 2 over the sleeper at x = 0 and 3, 4 twenty sleepers on, far enough (1/beta = 0.63 m) not to
# add to the deflection under 1, 2: each rail then carries one static load at each place
TRACK_INPUTS = {"wheel[1].x": 0.0, "wheel[2].x": 0.0, "wheel[3].x": 12.0, "wheel[4].x": 12.0}
# the moving window (24 m) keeps 7 m of rail beyond the outermost wheels: 12 sleepers apart (w(7.2 m) ~ 1e-5 w0)
WINDOW_INPUTS = TRACK_INPUTS | {"wheel[3].x": 7.2, "wheel[4].x": 7.2}


@pytest.fixture(scope="module")
def c_host(tmp_path_factory):
    if shutil.which("gcc") is None:
        pytest.fail("gcc is needed to compile the C host (.ci/run installs it)")
    exe = tmp_path_factory.mktemp("c_host") / "c_host"
    include = Path(fmpy.__file__).parent / "c-code"
    subprocess.run(["gcc", "-O2", "-Wall", "-Werror", f"-I{include}", str(SOURCE), "-o", str(exe), "-ldl", "-lm", "-pthread"],
                   check=True)
    return exe


@dataclasses.dataclass
class Run:
    returncode: int
    stderr: str
    outputs: list[str]
    rows: np.ndarray  # [time, output...] per communication point

    def series(self, name: str) -> np.ndarray:
        return self.rows[:, 1 + self.outputs.index(name)]


def run_in_c_host(c_host, fmu: Path, unzip: Path, inputs=None, env=CLEAN_ENV) -> Run:
    """The C host's run of ``fmu`` (unzipped into ``unzip``) with Real ``inputs`` by name."""
    md = fmpy.read_model_description(str(fmu))
    refs = {v.name: v.valueReference for v in md.modelVariables}
    outputs = [v.name for v in md.modelVariables if v.causality == "output"]
    if not unzip.exists():
        fmpy.extract(str(fmu), unzipdir=str(unzip))
    args = [f"{refs[k]}={v!r}" for k, v in (inputs or {}).items()] + [str(refs[o]) for o in outputs]
    proc = subprocess.run([str(c_host), str(unzip), md.coSimulation.modelIdentifier, md.guid, str(N_STEPS), repr(H),
                           *args], check=False, env=env, cwd=unzip.parent, capture_output=True, text=True, timeout=600)
    rows = np.array([[float(x) for x in line.split()] for line in proc.stdout.splitlines()])
    return Run(proc.returncode, proc.stderr, outputs, rows)


def run_in_fmpy(fmu: Path, inputs=None) -> np.ndarray:
    """The same calls as c_host.c, made by fmpy in this (Python) process: rows [time, output...]."""
    md = fmpy.read_model_description(str(fmu))
    refs = {v.name: v.valueReference for v in md.modelVariables}
    out_refs = [v.valueReference for v in md.modelVariables if v.causality == "output"]
    slave = FMU2Slave(guid=md.guid, unzipDirectory=fmpy.extract(str(fmu)),
                      modelIdentifier=md.coSimulation.modelIdentifier, instanceName="fmpy_host")
    slave.instantiate()
    try:
        slave.setupExperiment(startTime=0.0)
        slave.enterInitializationMode()
        if inputs:
            slave.setReal([refs[k] for k in inputs], list(inputs.values()))
        slave.exitInitializationMode()
        rows = [[0.0, *slave.getReal(out_refs)]]
        for k in range(N_STEPS):
            slave.doStep(k * H, H)
            rows.append([(k + 1) * H, *slave.getReal(out_refs)])
        slave.terminate()
    finally:
        slave.freeInstance()
    return np.array(rows)


def check_vehicle(run: Run, params):
    """Kinematics: wheel x = x0 + v t, wheelset 2 one wheelbase behind; statics: at rest under its static
    load the vehicle stays in equilibrium (z, vz zero) and reports that load."""
    t = run.rows[:, 0]
    v, wheelbase = params["speed_m_per_s"], params["wheelbase_m"]
    for i, x0 in ((1, 0.0), (2, 0.0), (3, -wheelbase), (4, -wheelbase)):
        np.testing.assert_allclose(run.series(f"wheel[{i}].x"), x0 + v * t, rtol=0, atol=1e-12)
        np.testing.assert_allclose(run.series(f"wheel[{i}].Fz_static"), F_STATIC, rtol=1e-12)
        assert np.max(np.abs(run.series(f"wheel[{i}].z"))) < 1e-12
        assert np.max(np.abs(run.series(f"wheel[{i}].vz"))) < 1e-9


def check_wagon(run: Run, params):
    """Kinematics of a Sgns-type wagon (task data: wheelbase 1.8 m, bogie centres 14.2 m apart): wheelsets at
    x0, x0 - 1.8, x0 - 14.2, x0 - 16.0 m moving at v; statics: its static loads are the paper's 230 kN axle load
    (the default car-body mass is derived from it, to 10 g: 1e-6), and at rest under them it stays in equilibrium."""
    t = run.rows[:, 0]
    v = params["speed_m_per_s"]
    for i, x0 in enumerate((0.0, 0.0, -1.8, -1.8, -14.2, -14.2, -16.0, -16.0), start=1):
        np.testing.assert_allclose(run.series(f"wheel[{i}].x"), x0 + v * t, rtol=0, atol=1e-12)
        np.testing.assert_allclose(run.series(f"wheel[{i}].Fz_static"), F_STATIC, rtol=1e-6)
        assert np.max(np.abs(run.series(f"wheel[{i}].z"))) < 1e-12
        assert np.max(np.abs(run.series(f"wheel[{i}].vz"))) < 1e-9


def wagon_static_inputs() -> dict[str, float]:
    """wheel[i].Fz at the wagon's own static loads (its inputs' start value is the paper's 115 kN, which its
    default mass, given to 10 g, meets to 0.01 N), so that check_wagon can ask for rest to 1e-12 m."""
    from fmus.vehicle.wagon_fmu import default_parameters, make_model

    return {f"wheel[{i}].Fz": float(F) for i, F in enumerate(make_model(default_parameters()).F_static, start=1)}


def wheels_of(run: Run, port: str) -> range:
    """1..N: the wheel indices of the FMU's ``port`` outputs (e.g. "rail[{i}].z")."""
    n = 0
    while port.format(i=n + 1) in run.outputs:
        n += 1
    return range(1, n + 1)


def track_deflection(name, params) -> float:
    """Static rail deflection under one wheel load: F/k over a sleeper for the lumped and discrete tracks
    (reference data §1 and §3: the support sets are chosen to give 2.03e8 N/m there), and for the beam on
    a Winkler foundation Hetényi's w0 = F beta / (2 k), beta = (k / 4EI)^(1/4) (reference data §3)."""
    if name == "winkler":
        k, ei = params["foundation_stiffness_N_per_m2"], params["rail_EI_N_m2"]
        return F_STATIC * (k / (4 * ei)) ** 0.25 / (2 * k)
    return F_STATIC / K_SLEEPER


TRACK_RTOL = {"lumped_periodic": 1e-9, "winkler": 1e-3, "discrete_beam": 5e-3, "lumped_modal": 5e-3,
              "discrete_beam_window": 5e-3}  # closed form; FE; [calc] design


def check_track(name):
    def check(run: Run, params):
        for i in wheels_of(run, "rail[{i}].z"):
            np.testing.assert_allclose(run.series(f"rail[{i}].z"), track_deflection(name, params),
                                       rtol=TRACK_RTOL[name])
            assert np.max(np.abs(run.series(f"rail[{i}].vz"))) < 1e-9  # at rest
    return check


def check_contact(run: Run, params):
    """At rest the contact force equals the static load (the closure is fixed at initialisation, interface
    contract), and the Hertz peak pressure is p0 = 3F / (2 pi a b) (Johnson, Contact Mechanics, eq. 4.48)."""
    for i in wheels_of(run, "wheel[{i}].Fz"):
        f = run.series(f"wheel[{i}].Fz")
        np.testing.assert_allclose(f, F_STATIC, rtol=1e-12)
        a, b = run.series(f"wheel[{i}].a"), run.series(f"wheel[{i}].b")
        np.testing.assert_allclose(run.series(f"wheel[{i}].p0"), 3 * f / (2 * np.pi * a * b), rtol=1e-9)
        assert np.all(run.series(f"wheel[{i}].penetration") > 0)


CASES = {
    "flexible_bogie": (None, check_vehicle),
    "rigid_bogie": (None, check_vehicle),
    "wagon": (wagon_static_inputs, check_wagon),
    "lumped_periodic": (TRACK_INPUTS, check_track("lumped_periodic")),
    "discrete_beam": (TRACK_INPUTS, check_track("discrete_beam")),
    "lumped_modal": (TRACK_INPUTS, check_track("lumped_modal")),
    "discrete_beam_window": (WINDOW_INPUTS, check_track("discrete_beam_window")),
    "winkler": (TRACK_INPUTS, check_track("winkler")),
    "hertz": (None, check_contact),
}


def test_every_builtin_fmu_has_a_case():
    assert set(CASES) == set(FMU_SPECS)


@pytest.mark.parametrize("name", sorted(CASES))
def test_runs_in_a_c_host_with_a_clean_environment(c_host, built_fmus, tmp_path, name):
    assert host_loader.has_loader(built_fmus[name]), "the build did not give this FMU the host loader"
    inputs, check = CASES[name]
    inputs = inputs() if callable(inputs) else inputs
    run = run_in_c_host(c_host, built_fmus[name], tmp_path / name, inputs)
    assert run.returncode == 0, run.stderr  # every call returned fmi2OK, every output finite, clean exit
    assert run.rows.shape == (N_STEPS + 1, 1 + len(run.outputs))
    check(run, build.adapter_module(name).default_parameters())
    # the loader forwards: the Python host computes the same numbers, bit for bit (one BLAS thread in both:
    # the loader sets it where the host did not, as this process has)
    np.testing.assert_array_equal(run.rows, run_in_fmpy(built_fmus[name], inputs))


@pytest.mark.parametrize("name", ["lumped_modal", "hertz"])
def test_eight_wheel_builds_run_in_a_c_host(c_host, tmp_path, name):
    """The same checks for FMUs built for 8 wheels (a wagon's): wheel pairs 12 m apart, each alone on its rail."""
    (fmu, _), = build.ensure_built([build.structured(name, {"wheels": 8})]).values()
    inputs = {f"wheel[{i}].x": 12.0 * ((i - 1) // 2) for i in range(1, 9)} if name != "hertz" else None
    run = run_in_c_host(c_host, fmu, tmp_path / name, inputs)
    assert run.returncode == 0, run.stderr
    assert len(wheels_of(run, "rail[{i}].z" if inputs else "wheel[{i}].Fz")) == 8
    CASES[name][1](run, build.adapter_module(name).default_parameters())
    np.testing.assert_array_equal(run.rows, run_in_fmpy(fmu, inputs))


def test_environment_variable_chooses_the_interpreter(c_host, built_fmus, tmp_path):
    fmu, unzip = built_fmus["hertz"], tmp_path / "hertz"
    # another name for the build environment's python (the loader asks it for its libpython): runs
    venv_python = Path(sys.prefix, "bin", "python")
    ok = run_in_c_host(c_host, fmu, unzip, env=CLEAN_ENV | {"RAILCOSIM_FMU_PYTHON": str(venv_python)})
    assert ok.returncode == 0, ok.stderr
    # an environment without numpy: the model's import fails there, so that environment was used
    bare = tmp_path / "bare"
    subprocess.run([sys._base_executable, "-m", "venv", "--without-pip", str(bare)], check=True)
    failed = run_in_c_host(c_host, fmu, unzip, env=CLEAN_ENV | {"RAILCOSIM_FMU_PYTHON": str(bare / "bin" / "python")})
    assert failed.returncode == 1 and "No module named 'numpy'" in failed.stderr
    missing = run_in_c_host(c_host, fmu, unzip, env=CLEAN_ENV | {"RAILCOSIM_FMU_PYTHON": "/no/such/python"})
    assert missing.returncode == 1
    assert "railcosim-loader" in missing.stderr and "RAILCOSIM_FMU_PYTHON=/no/such/python: no such executable" \
        in missing.stderr


def test_python_of_another_version_is_refused(c_host, built_fmus, tmp_path):
    this = f"python{sys.version_info.major}.{sys.version_info.minor}"
    installed = [*Path("/usr/bin").glob("python3.*"), *Path("/usr/local/bin").glob("python3.*"),
                 *Path.home().glob(".pyenv/versions/3.*/bin/python3.*")]  # real interpreters, not pyenv's shims
    others = [str(p) for p in installed if re.fullmatch(r"python3\.\d+", p.name) and p.name != this]
    if not others:
        pytest.skip("no CPython of another minor version on this machine")
    run = run_in_c_host(c_host, built_fmus["hertz"], tmp_path / "hertz",
                        env=CLEAN_ENV | {"RAILCOSIM_FMU_PYTHON": others[0]})
    assert run.returncode == 1
    assert f"; this FMU was built for Python {sys.version_info.major}.{sys.version_info.minor}" in run.stderr


def test_fmu_whose_build_environment_is_gone_names_the_remedy(c_host, built_fmus, tmp_path):
    """A loader that recorded a python that no longer exists says so, and runs with the variable set."""
    fmu, unzip = built_fmus["hertz"], tmp_path / "hertz"
    fmpy.extract(str(fmu), unzipdir=str(unzip))
    gone = dataclasses.replace(host_loader.build_environment(), python=str(tmp_path / "gone" / "bin" / "python3"))
    model_identifier = fmpy.read_model_description(str(fmu)).coSimulation.modelIdentifier
    (unzip / "binaries" / "linux64" / f"{model_identifier}.so").write_bytes(host_loader.compile_loader(gone))
    failed = run_in_c_host(c_host, fmu, unzip)
    assert failed.returncode == 1
    assert f"{gone.python}, the python of the environment this FMU was built from, is gone: set " \
           "RAILCOSIM_FMU_PYTHON" in failed.stderr
    ok = run_in_c_host(c_host, fmu, unzip, env=CLEAN_ENV | {"RAILCOSIM_FMU_PYTHON": host_loader.environment_python()})
    assert ok.returncode == 0, ok.stderr


def test_loader_compiles_deterministically():
    env = host_loader.build_environment()
    assert host_loader.compile_loader(env) == host_loader.compile_loader(env)


def test_rebuilds_are_byte_identical(built_fmus, tmp_path, monkeypatch):
    copies = []
    for k in range(2):
        monkeypatch.setattr(build, "BUILD_DIR", tmp_path / str(k))
        copies.append(build.build_fmu(FMU_SPECS["hertz"]).read_bytes())
    assert copies[0] == copies[1]
    assert copies[0] == built_fmus["hertz"].read_bytes()  # and equal to the session's build


def test_without_a_compiler_the_fmu_gets_the_plain_pythonfmu_binary(built_fmus, tmp_path, monkeypatch):
    import pythonfmu

    monkeypatch.setattr(host_loader.shutil, "which", lambda name: None)
    env = host_loader.build_environment()
    assert env.missing == "no C compiler (gcc or cc) on PATH"
    monkeypatch.setattr(build, "BUILD_DIR", tmp_path)
    fmu = build.build_fmu(FMU_SPECS["hertz"])
    plain = next((Path(pythonfmu.__file__).parent / "resources" / "binaries" / "linux64").glob("*.so")).read_bytes()
    with zipfile.ZipFile(fmu) as z:
        linux = sorted(n for n in z.namelist() if n.startswith("binaries/linux64/"))
        assert linux == ["binaries/linux64/WheelRailInterface.so"]
        assert z.read(linux[0]) == plain
        documentation = " ".join(z.read("documentation/index.html").decode().split())
        assert "built without railcosim's host loader (no C compiler" in documentation
    assert host_loader.describe_binary(fmu, env) == "plain pythonfmu binary: Python hosts only, no C compiler (gcc " \
                                                    "or cc) on PATH"
    result = fmpy.simulate_fmu(str(fmu), stop_time=2e-4, step_size=1e-4)  # a Python host still runs it
    assert np.allclose(result["wheel[1].Fz"], F_STATIC)


def test_build_command_says_which_binary_each_fmu_got(built_fmus, capsys):
    from orchestrator.cli import main

    assert main(["build", "hertz"]) == 0
    line = capsys.readouterr().out.strip()
    assert line.startswith(f"hertz: {built_fmus['hertz']} (up to date; linux64: host loader: any FMI host, "
                           f"Python of {host_loader.environment_python()})")

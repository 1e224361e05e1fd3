"""What the host loader costs: a railcosim FMU in a C host (fresh process, clean environment) and in fmpy
with the loader in front of pythonfmu's library or with that library alone.

Per FMU, medians of --repeats runs:
  c_host_s     wall time of one C-host process (tests/fmus/data/c_host.c): start Python, import the
               model, build it, initialise, 100 steps, exit; and its exit codes
  fmpy_*_ms    fmpy in this process, instantiate to free with 100 steps, with the loader and with the
               plain pythonfmu library (the loader removed from a copy of the unzipped FMU)
  step_*_us    the mean doStep of those runs

    python benchmarks/host_loader.py [--repeats 5] [NAME...]
"""
from __future__ import annotations

import argparse
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # as railcosim's own host runs them

import fmpy
from fmpy.fmi2 import FMU2Slave

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))
from fmus.build import ensure_built
from fmus.host_loader import REAL_LIBRARY_SUFFIX

N_STEPS, H = 100, 1e-4


def compile_c_host(work: Path) -> Path:
    exe = work / "c_host"
    include = Path(fmpy.__file__).parent / "c-code"
    subprocess.run(["gcc", "-O2", f"-I{include}", str(REPO / "tests" / "fmus" / "data" / "c_host.c"), "-o", str(exe),
                    "-ldl", "-lm", "-pthread"], check=True)
    return exe


def c_host_run(exe: Path, unzip: Path, md) -> tuple[float, int]:
    outputs = [str(v.valueReference) for v in md.modelVariables if v.causality == "output"]
    t0 = time.perf_counter()
    proc = subprocess.run([str(exe), str(unzip), md.coSimulation.modelIdentifier, md.guid, str(N_STEPS), repr(H),
                           *outputs], env={"PATH": "/usr/bin:/bin"}, capture_output=True, check=False)
    return time.perf_counter() - t0, proc.returncode


def fmpy_run(unzip: Path, md) -> tuple[float, float]:
    """(instantiate-to-free seconds, mean doStep seconds) in this process."""
    outputs = [v.valueReference for v in md.modelVariables if v.causality == "output"]
    t0 = time.perf_counter()
    slave = FMU2Slave(guid=md.guid, unzipDirectory=str(unzip), modelIdentifier=md.coSimulation.modelIdentifier,
                      instanceName="bench")
    slave.instantiate()
    slave.setupExperiment(startTime=0.0)
    slave.enterInitializationMode()
    slave.exitInitializationMode()
    t1 = time.perf_counter()
    for k in range(N_STEPS):
        slave.doStep(k * H, H)
        slave.getReal(outputs)
    t2 = time.perf_counter()
    slave.terminate()
    slave.freeInstance()
    return time.perf_counter() - t0, (t2 - t1) / N_STEPS


def plain_copy(unzip: Path, model_identifier: str, target: Path) -> Path:
    """A copy of the unzipped FMU whose linux64 binary is pythonfmu's library alone."""
    shutil.copytree(unzip, target)
    linux = target / "binaries" / "linux64"
    (linux / f"{model_identifier}{REAL_LIBRARY_SUFFIX}").replace(linux / f"{model_identifier}.so")
    return target


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("names", nargs="*", default=["hertz", "rigid_bogie", "lumped_periodic"])
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()
    built = ensure_built(args.names)
    rows = []
    with tempfile.TemporaryDirectory(prefix="railcosim_loader_bench_") as tmp:
        work = Path(tmp)
        exe = compile_c_host(work)
        for name in args.names:
            fmu = built[name][0]
            md = fmpy.read_model_description(str(fmu))
            loader = Path(fmpy.extract(str(fmu), unzipdir=str(work / name)))
            plain = plain_copy(loader, md.coSimulation.modelIdentifier, work / f"{name}_plain")
            c_runs = [c_host_run(exe, loader, md) for _ in range(args.repeats)]
            with_loader = [fmpy_run(loader, md) for _ in range(args.repeats)]
            without = [fmpy_run(plain, md) for _ in range(args.repeats)]
            codes = sorted({code for _, code in c_runs})
            rows.append((name, statistics.median(t for t, _ in c_runs), codes,
                         statistics.median(t for t, _ in with_loader), statistics.median(t for t, _ in without),
                         statistics.median(s for _, s in with_loader), statistics.median(s for _, s in without)))
    print(f"{'FMU':<16} {'c_host_s':>9} {'exit codes':<11} {'fmpy_loader_ms':>14} {'fmpy_plain_ms':>13} "
          f"{'step_loader_us':>14} {'step_plain_us':>13}   (medians of {args.repeats}, {N_STEPS} steps of {H:g} s)")
    for name, c_s, codes, fl, fp, sl, sp in rows:
        print(f"{name:<16} {c_s:>9.2f} {codes!s:<11} {fl * 1e3:>14.1f} {fp * 1e3:>13.1f} {sl * 1e6:>14.1f} "
              f"{sp * 1e6:>13.1f}")
    return 0 if all(codes == [0] for _, _, codes, *_ in rows) else 1


if __name__ == "__main__":
    sys.exit(main())

"""Cost of the vehicle FMUs: flexible_bogie (at several mode cut-offs) against rigid_bogie, through fmpy.

For each configuration: retained normal modes and state size, time to instantiate and initialise
(model build: FE assembly, eigen-solve, reduction, first matrix exponential), the median over
repeats of one co-simulation cycle (setReal of all inputs, doStep, getReal of all outputs) in
microseconds, what that costs per simulated second at macro steps of 1e-4 s (the default
scenario's) and 2e-5 s, and the FMI-free ``advance`` alone. The cost per step does not depend on
the step size (the exact step matrices are cached per step size).

BLAS runs single-threaded unless --blas-threads is given: at these sizes (state of 100-300)
threads only add overhead, and on a loaded 2-core machine they made the model build 10-25x slower.

Usage: python benchmarks/vehicle.py [--repeat R] [--steps N] [--cutoffs 500,1000,2000,4000] [--blas-threads T]
"""
from __future__ import annotations

import argparse
import os
import statistics
import sys
import time
from pathlib import Path


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--steps", type=int, default=2000, help="doStep calls per repeat")
    ap.add_argument("--cutoffs", default="500,1000,2000,4000", help="flexible_bogie mode_cutoff_Hz values")
    ap.add_argument("--blas-threads", type=int, default=1)
    args = ap.parse_args()
    for var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
        os.environ[var] = str(args.blas_threads)
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

    import fmpy
    import numpy as np
    from fmpy.fmi2 import FMU2Slave

    from fmus.build import ensure_built
    from fmus.vehicle import flexible_bogie_fmu, rigid_bogie_fmu

    paths = {name: path for name, (path, _) in ensure_built(["flexible_bogie", "rigid_bogie"]).items()}
    configs = [("rigid_bogie", {}, None)] + [("flexible_bogie", {"mode_cutoff_Hz": float(c)}, float(c))
                                              for c in args.cutoffs.split(",")]
    h = 1e-4
    rows = []
    for name, params, cutoff in configs:
        path = paths[name]
        md = fmpy.read_model_description(str(path))
        vr = {v.name: v.valueReference for v in md.modelVariables}
        ins = [v for v in md.modelVariables if v.causality == "input"]
        in_vrs = [v.valueReference for v in ins]
        out_vrs = [v.valueReference for v in md.modelVariables if v.causality == "output"]
        u0 = np.array([float(v.start or 0.0) for v in ins])
        unzip = fmpy.extract(str(path))
        t0 = time.perf_counter()
        fmu = FMU2Slave(guid=md.guid, unzipDirectory=unzip, modelIdentifier=md.coSimulation.modelIdentifier,
                        instanceName=f"bench_{name}")
        fmu.instantiate()
        for k, v in params.items():
            fmu.setReal([vr[k]], [v])
        fmu.setupExperiment(startTime=0.0)
        fmu.enterInitializationMode()
        fmu.exitInitializationMode()
        fmu.setReal(in_vrs, list(u0))
        fmu.doStep(0.0, h)  # first step: matrix exponential for this h
        build = time.perf_counter() - t0
        try:
            per_step = []
            t = h
            for _ in range(args.repeat):
                s = time.perf_counter()
                for k in range(args.steps):
                    u = u0 * (1 + 1e-3 * np.sin(k)) + 1.0
                    fmu.setReal(in_vrs, list(u))
                    fmu.doStep(t, h, noSetFMUStatePriorToCurrentPoint=False)
                    fmu.getReal(out_vrs)
                    t += h
                per_step.append((time.perf_counter() - s) / args.steps)
        finally:
            fmu.terminate()
            fmu.freeInstance()
        adapter = flexible_bogie_fmu if name == "flexible_bogie" else rigid_bogie_fmu
        model = adapter.make_model(adapter.default_parameters() | params)
        if name == "flexible_bogie":
            F = np.concatenate([np.full(4, 115e3), np.zeros(12)])
            modes, n_state = model.reduction.n_modes, len(model.state["x"])
        else:
            F = np.full(4, 115e3)
            modes, n_state = "-", len(model.state["x"])
        model.advance(0.0, h, F, F)
        adv = []
        for _ in range(args.repeat):
            s = time.perf_counter()
            for _ in range(args.steps):
                model.advance(0.0, h, F, F)
            adv.append((time.perf_counter() - s) / args.steps)
        med = statistics.median(per_step)
        rows.append((name if cutoff is None else f"{name} {cutoff:g} Hz", modes, n_state, build, med * 1e6,
                     med / 1e-4, med / 2e-5, statistics.median(adv) * 1e6))

    print(f"vehicle FMU cost through fmpy, median of {args.repeat} x {args.steps} steps, BLAS threads {args.blas_threads}")
    head = ("model", "modes", "state", "build s", "us/doStep", "s per sim s @1e-4", "s per sim s @2e-5", "advance us")
    print(f"{head[0]:<24} {head[1]:>5} {head[2]:>5} {head[3]:>8} {head[4]:>10} {head[5]:>17} {head[6]:>17} {head[7]:>10}")
    for r in rows:
        print(f"{r[0]:<24} {r[1]!s:>5} {r[2]:>5} {r[3]:>8.3f} {r[4]:>10.1f} {r[5]:>17.3f} {r[6]:>17.3f} {r[7]:>10.1f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

"""Benchmark of the Part I crack solver: set-up stages and the full rolling histories.

Usage: python benchmarks/crack.py [--config FILE] [--repeats N]

Prints one table: meshing, assembly, factorisation and compliance times (tied and cracked rail, FE wheel)
as medians over N repeats, the median per-position contact solve time, and the wall time of the full
rolling history of the tied reference and of each crack variant (one run each).
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np


def main() -> None:
    from contact_model.crack import fe, geometry, rolling
    from contact_model.crack.config import load_config
    from contact_model.crack.wheel import rim_kernel

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--config", default=None, help="TOML config (default: the paper case)")
    ap.add_argument("--repeats", type=int, default=3, help="repeats of the set-up stages (median quoted)")
    args = ap.parse_args()
    cfg = load_config(args.config)

    stages: dict[str, list[float]] = {}

    def record(name, seconds):
        stages.setdefault(name, []).append(seconds)

    sizes = {}
    for _ in range(args.repeats):
        t0 = time.perf_counter()
        tied_mesh, cracked_mesh = geometry.mesh_rail(cfg)
        record("mesh (rail, tied + cracked)", time.perf_counter() - t0)
        for name, mesh in (("tied", tied_mesh), ("cracked", cracked_mesh)):
            with fe.single_threaded_blas():
                rc = rolling.rail_compliance(cfg, mesh)
            for stage in ("assembly", "factorisation", "compliance"):
                record(f"{stage} ({name} rail)", rc.seconds[stage])
            sizes[name] = (rc.n_dofs, rc.C.shape[0])
        window = int(np.ceil(cfg.contact_halfwidth / cfg.node_spacing))
        with fe.single_threaded_blas():
            wk = rim_kernel(cfg, 2 * window + int(round(cfg.step / cfg.node_spacing)) + 2)
        for stage in ("mesh", "assembly", "factorisation", "compliance"):
            record(f"{stage} (wheel)", wk.seconds[stage])
        sizes["wheel"] = (wk.seconds["dofs"], 4)

    t0 = time.perf_counter()
    models = rolling.build_models(cfg)
    t_build = time.perf_counter() - t0
    rows = [(k, statistics.median(v), f"median of {len(v)}") for k, v in stages.items()]
    rows.append(("build_models (all of the above, once)", t_build, "1 run"))
    per_pos = {}
    for variant in (None, *rolling.VARIANTS):
        t0 = time.perf_counter()
        hist = rolling.roll(models, variant)
        wall = time.perf_counter() - t0
        name = variant or "tied"
        per_pos[name] = (float(np.median(hist.solve_seconds)), float(np.mean(hist.iterations)), len(hist.x))
        rows.append((f"rolling history, {name} ({len(hist.x)} positions)", wall, "1 run"))

    print(f"Part I crack benchmark: surface element {cfg.surface_size * 1e3:g} mm, step {cfg.step * 1e3:g} mm, "
          f"x in [{cfg.x_start * 1e3:g}, {cfg.x_end * 1e3:g}] mm")
    for name, (dofs, cols) in sizes.items():
        print(f"  {name}: {dofs} dofs, {cols} compliance columns")
    print(f"{'stage':<52} {'seconds':>9}  note")
    for name, sec, note in rows:
        print(f"{name:<52} {sec:9.3f}  {note}")
    for name, (med, it, n) in per_pos.items():
        print(f"{'per-position contact solve, ' + name:<52} {med * 1e3:8.2f}m  median over {n}, {it:.2f} iterations")


if __name__ == "__main__":
    main()

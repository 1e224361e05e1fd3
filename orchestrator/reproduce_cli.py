"""Front ends of ``railcosim reproduce``, ``railcosim layout`` and ``railcosim sweep`` (FEATURE_COMMANDS rows).

Each pair ``add_*_arguments(parser)`` / ``run_*(args) -> int`` follows the FEATURE_COMMANDS contract of
orchestrator/cli.py: user mistakes raise ScenarioError / ValueError / FileNotFoundError with actionable text.
"""
from __future__ import annotations

import argparse
from pathlib import Path


def add_reproduce_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--out", default="out/reproduce", metavar="DIR", help="output folder (default: out/reproduce)")
    p.add_argument("--quick", action="store_true",
                   help="60/80/120 km/h only, coarser Part I and macro step (a few minutes)")
    p.add_argument("--speeds", metavar="KMH", type=float, nargs="+", help="speeds in km/h (default 40 60 80 100 120; "
                   "quick 60 80 120)")
    p.add_argument("--part1", metavar="DIR", help="reuse the Part I results written by 'railcosim crack --out DIR'")
    p.add_argument("--scheduler", metavar="ADDRESS", help="Dask scheduler of an existing cluster (default: local)")
    p.add_argument("--workers", type=int, help="local Dask workers (default: one per core, at most one per run)")
    p.add_argument("--no-scene", action="store_true", help="no 3D scene in the run MCAPs")
    p.add_argument("--no-progress", action="store_true", help="no progress bars")


def run_reproduce(args) -> int:
    from orchestrator.reproduce import StudyConfig, reproduce

    changes = {}
    if args.speeds:
        if any(not v > 0 for v in args.speeds):
            raise ValueError(f"--speeds {args.speeds}: speeds must be positive km/h")
        changes["speeds_kmh"] = tuple(float(v) for v in args.speeds)
    if args.part1:
        if not (Path(args.part1) / "gap" / "dz.csv").is_file():
            raise FileNotFoundError(f"--part1 {args.part1}: no gap/dz.csv there; write it with "
                                    f"'railcosim crack --out {args.part1}'")
        changes["part1_dir"] = args.part1
    changes |= {"scheduler": args.scheduler, "workers": args.workers, "scene": not args.no_scene}
    cfg = StudyConfig.quick_config(**changes) if args.quick else StudyConfig(**changes)
    res = reproduce(args.out, cfg, progress=not args.no_progress)
    for m in res.measures:
        print(f"{m.speed_kmh:g} km/h: negative peak {m.negative_peak_N / 1e3:.2f} kN vs sleeper amplitude "
              f"{m.sleeper_amplitude_N / 1e3:.2f} kN; first exceedance {m.first_exceedance_mm:.1f} mm "
              f"({m.first_exceedance_lowpass_mm:.1f} mm low-passed); K_II region below static "
              f"{100 * m.kii_region_below_fraction:.0f} %; left/right influence "
              f"{m.left_influence_N / m.right_influence_N:.3f}")
    if res.failed:
        print("failed runs: " + "; ".join(res.failed))
    print(f"report: {res.report_md} and {res.report_html} ({res.wall_s:.1f} s wall)")
    return 0 if not res.failed else 1


def add_layout_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--out", default="railcosim_foxglove_layout.json", metavar="FILE",
                   help="where to write the Foxglove layout JSON (a folder takes the default name)")


def run_layout(args) -> int:
    from orchestrator.layout import write_layout

    path = write_layout(args.out)
    print(f"Foxglove layout written to {path}; in Foxglove: Layouts > Import from file..., then open a "
          f".mcap from 'railcosim run' (File > Open local file)")
    return 0


def add_sweep_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("sweep_file", metavar="SWEEP_FILE", help="sweep TOML (grid, choices, cases: see docs/reproduction.md)")
    p.add_argument("--out", metavar="DIR", help="output folder (default: the file's 'out' or sweep_<name>)")
    p.add_argument("--scheduler", metavar="ADDRESS", help="Dask scheduler address of an existing cluster")
    p.add_argument("--workers", type=int, help="local Dask workers (default: one per core)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")


def run_sweep(args) -> int:
    from orchestrator.sweep import load_sweep, run_sweep as _run

    sweep = load_sweep(args.sweep_file, out=args.out)
    print(f"sweep {sweep.file}: {len(sweep.cases)} cases -> {sweep.out}")
    df, csv, parquet = _run(sweep, scheduler=args.scheduler, workers=args.workers, progress=not args.no_progress)
    failed = df[df.status != "ok"]
    cols = [c for c in ("case", "status", "Fz1_min_N", "Fz1_max_N", "Fz1_range_N", "iterations_mean", "wall_s")
            if c in df.columns]
    print(df[cols].to_string(index=False, float_format=lambda v: f"{v:.6g}"))
    for _, row in failed.iterrows():
        print(f"FAILED {row['case']}: {row['error']}")
    print(f"summary: {csv} and {parquet}; {len(df) - len(failed)} ok, {len(failed)} failed")
    return 0 if failed.empty else 1

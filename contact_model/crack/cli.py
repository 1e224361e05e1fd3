"""``railcosim crack``: quasi-static rolling over the cracked rail, writes Δz(x), K(x), history, plots.

Contract for the main CLI: :func:`add_arguments` fills a sub-parser, :func:`run` executes it and returns
the exit code 0; user mistakes (bad config file or value, bad --step, --out naming a file) raise
ValueError / FileNotFoundError with text saying what to change.
"""

from __future__ import annotations

import argparse
from pathlib import Path


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options: --variant closed|gap|both, --config FILE, --out DIR, --step MM, --factorisation,
    --cache-dir DIR | --no-cache."""
    parser.add_argument("--variant", choices=("closed", "gap", "both"), default="both",
                        help="crack variant: faces closed, or the 15 µm mouth gap falling linearly to the tip "
                             "(default: both)")
    parser.add_argument("--config", metavar="FILE", default=None,
                        help="TOML parameter file (sections material, crack, wheel, prism, rolling, solver; "
                             "lengths in mm); omitted keys keep the paper's defaults")
    parser.add_argument("--out", metavar="DIR", default="out/crack",
                        help="output directory (default: out/crack)")
    parser.add_argument("--step", metavar="MM", type=float, default=None,
                        help="wheel travel between positions in mm (overrides rolling.step_mm; a multiple of "
                             "half the surface element size, default 0.125)")
    parser.add_argument("--factorisation", choices=("auto", "cholmod", "superlu"), default="auto",
                        help="sparse factorisation for the rail compliances: CHOLMOD (scikit-sparse, optional "
                             "extra 'cholmod') or SuperLU (scipy); auto = CHOLMOD when installed")
    where = parser.add_mutually_exclusive_group()
    where.add_argument("--cache-dir", metavar="DIR", default=None,
                       help="compliance cache folder (default: $RAILCOSIM_CACHE_DIR/crack or "
                            "~/.cache/railcosim/crack); entries are keyed by mesh, material and FE code")
    where.add_argument("--no-cache", action="store_true",
                       help="compute the compliances without reading or writing the cache "
                            "(also: RAILCOSIM_NO_CACHE=1)")


def run(args: argparse.Namespace) -> int:
    """Build the models, roll the tied reference and the variant(s), write the results under --out."""
    from tqdm import tqdm

    from . import outputs, rolling
    from .config import load_config

    overrides = {}
    if args.step is not None:
        if not args.step > 0:
            raise ValueError(f"--step {args.step}: the step must be a positive length in mm (e.g. 0.125)")
        overrides["step"] = args.step * 1e-3
    cfg = load_config(args.config, **overrides)
    out = Path(args.out)
    if out.exists() and not out.is_dir():
        raise ValueError(f"--out {out}: exists and is not a directory; pass a directory path")
    if args.cache_dir is not None and Path(args.cache_dir).exists() and not Path(args.cache_dir).is_dir():
        raise ValueError(f"--cache-dir {args.cache_dir}: exists and is not a directory; pass a directory path")
    out.mkdir(parents=True, exist_ok=True)
    variants = rolling.VARIANTS if args.variant == "both" else (args.variant,)

    print(f"railcosim crack: R = {cfg.wheel_radius * 1e3:g} mm, P = {cfg.load / 1e6:g} kN/mm, "
          f"a = {cfg.crack_length * 1e3:g} mm at {cfg.crack_angle * 57.29577951308232:g} deg, "
          f"{len(cfg.positions)} positions of {cfg.step * 1e3:g} mm, variants: {', '.join(variants)}")
    cache_dir = None if args.no_cache else (args.cache_dir or "auto")
    models = rolling.build_models(cfg, factorisation=args.factorisation, cache_dir=cache_dir)
    for line in models.summary():
        print(line)
    with tqdm(total=len(cfg.positions) * (1 + len(variants)), unit="pos", desc="rolling") as bar:
        result = rolling.run_variants(models, variants, bar.update)
    written = outputs.write_csvs(out, result)
    written.append(outputs.write_history(out / "history.npz", result, cfg))
    written += outputs.plot(out, result, cfg)
    for v in variants:
        i = int(result.dz[v].argmax())
        print(f"{v}: max dz = {result.dz[v][i] * 1e6:.2f} um at x = {result.x[i] * 1e3:.3f} mm; "
              f"K_I in [{result.KI[v].min() / 1e6:.2f}, {result.KI[v].max() / 1e6:.2f}] MPa√m, "
              f"K_II in [{result.KII[v].min() / 1e6:.2f}, {result.KII[v].max() / 1e6:.2f}] MPa√m")
    for p in written:
        print(f"wrote {p}")
    return 0

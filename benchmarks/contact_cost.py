"""Cost of one contact evaluation: normal models (Hertz, Hertz + patch filter, Winkler strips) and
the tangential laws (Kalker linear, Shen-Hedrick-Elkins, FASTSIM).

The normal models are timed as the wheel-rail FMU calls them: all four wheels at once, with the
default scenario's cosine dip on the right rail.

Prints the median (over repeats) wall time per call in microseconds, for the reference sheet's
contact (115 kN, a = 7.50 mm, b = 5.64 mm, G = 81 GPa, nu = 0.3, mu = 0.4) at a combined creepage
in the partial-slip range (xi = 1e-3, eta = 5e-4, phi = 0.1 1/m). Two columns: with the
coefficient table look-up inside each call (what a caller pays by default) and with (C11, C22, C23)
passed in precomputed.

Usage: python benchmarks/contact_cost.py [--repeat R] [--min-time SECONDS]
"""
from __future__ import annotations

import argparse
import statistics
import sys
import timeit
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from contact_model.creep_linear import kalker_linear  # noqa: E402
from contact_model.fastsim import fastsim  # noqa: E402
from contact_model.kalker_coefficients import creep_coefficients  # noqa: E402
from contact_model.shen_hedrick_elkins import shen_hedrick_elkins  # noqa: E402

A, B, N, G, NU, MU = 7.50e-3, 5.64e-3, 115e3, 81e9, 0.3, 0.4
XI, ETA, PHI = 1e-3, 5e-4, 0.1


def _median_us(fn, repeat: int, min_time: float) -> float:
    """Median time per call (µs) over ``repeat`` timeit runs of an auto-sized number of calls."""
    timer = timeit.Timer(fn)
    number, _ = timer.autorange()
    number = max(1, int(number * min_time / 0.2))
    runs = timer.repeat(repeat=repeat, number=number)
    return statistics.median(runs) / number * 1e6


def normal_table(repeat: int, min_time: float) -> None:
    """Median cost (µs) of one four-wheel normal-contact evaluation per model."""
    import numpy as np

    from contact_model.hertz import HertzGeometry
    from contact_model.irregularity import cosine_dip, no_irregularity
    from contact_model.normal_contact import NORMAL_MODELS, WheelRailNormalContact

    z, x = np.zeros(4), np.full(4, 1.79)
    print(f"normal contact, four wheels per call, median of {repeat} repeats (µs)")
    for model in NORMAL_MODELS:
        c = WheelRailNormalContact(HertzGeometry(), cosine_dip(20e-6, 0.06, 1.8), no_irregularity(), model=model)
        c.initialize(z, z, z, np.full(4, N))
        print(f"{model:<22}{_median_us(lambda c=c: c.evaluate(z, z, z, z, x, z), repeat, min_time):20.1f}")
    print()


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=7, help="timeit repeats (median taken), default 7")
    parser.add_argument("--min-time", type=float, default=0.2, help="seconds per repeat, default 0.2")
    args = parser.parse_args(argv)

    coeffs = creep_coefficients(A, B, NU)
    cases = [
        ("table look-up only", lambda: creep_coefficients(A, B, NU), None),
        ("Kalker linear", lambda: kalker_linear(A, B, N, XI, ETA, PHI, G, NU, MU),
         lambda: kalker_linear(A, B, N, XI, ETA, PHI, G, NU, MU, coefficients=coeffs)),
        ("Shen-Hedrick-Elkins", lambda: shen_hedrick_elkins(A, B, N, XI, ETA, PHI, G, NU, MU),
         lambda: shen_hedrick_elkins(A, B, N, XI, ETA, PHI, G, NU, MU, coefficients=coeffs)),
    ]
    for n in (10, 20, 40):
        cases.append((f"FASTSIM {n}x{n}",
                      lambda n=n: fastsim(A, B, N, XI, ETA, PHI, G, NU, MU, nx=n, ny=n),
                      lambda n=n: fastsim(A, B, N, XI, ETA, PHI, G, NU, MU, nx=n, ny=n, coefficients=coeffs)))

    normal_table(args.repeat, args.min_time)
    print(f"cost per contact evaluation, median of {args.repeat} repeats (µs); "
          f"xi={XI:g}, eta={ETA:g}, phi={PHI:g} 1/m, mu={MU:g}")
    print(f"{'law':<22}{'with table look-up':>20}{'coefficients given':>20}")
    for name, full, given in cases:
        t_full = _median_us(full, args.repeat, args.min_time)
        t_given = f"{_median_us(given, args.repeat, args.min_time):20.1f}" if given else f"{'-':>20}"
        print(f"{name:<22}{t_full:20.1f}{t_given}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

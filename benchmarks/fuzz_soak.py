"""Fuzz soak: the scenario-mutation property over many hypothesis examples (default 2,000).

Property (tests/orchestrator/scenario_mutations.py): for any mutation of the valid default scenario,
`railcosim validate` exits 0 or 2 and, when valid and short, `railcosim run` exits 0, 2, 3, 4 or 5; never
1, never a traceback. Runs in this process (in-process `orchestrator.cli.main`), prints the counts of the
exit codes and the first counterexample hypothesis finds, shrunk.

    python benchmarks/fuzz_soak.py [--examples 2000] [--seed 0] [--minutes M]

A progress line every 100 examples; with --minutes the soak stops after that time and prints the counts
of the examples run so far.
"""
from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from collections import Counter
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "tests" / "orchestrator"))


class TimeUp(BaseException):
    """Raised inside the property when --minutes has passed (a BaseException, so hypothesis does not treat
    it as a counterexample to shrink)."""


def main() -> int:
    from hypothesis import HealthCheck, given, seed, settings
    from scenario_mutations import check_property, mutated_scenarios

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--examples", type=int, default=2000)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--minutes", type=float, default=None, help="stop after this long")
    args = parser.parse_args()
    counts: Counter = Counter()
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix="railcosim_fuzz_soak_") as tmp:
        folder = Path(tmp)

        @seed(args.seed)
        @settings(max_examples=args.examples, deadline=None, database=None, print_blob=True,
                  suppress_health_check=list(HealthCheck))
        @given(data=mutated_scenarios())
        def prop(data):
            if args.minutes is not None and time.perf_counter() - t0 > 60 * args.minutes:
                raise TimeUp
            validate, run = check_property(data, folder, f"case{counts['examples']}")
            counts["examples"] += 1
            if counts["examples"] % 100 == 0:
                print(f"  {counts['examples']} examples, {time.perf_counter() - t0:.0f} s", flush=True)
            counts[f"validate exit {validate}"] += 1
            if run is not None:
                counts[f"run exit {run}"] += 1

        failure = None
        try:
            prop()
        except TimeUp:
            print(f"stopped after the time budget of {args.minutes:g} min")
        except Exception as exc:  # noqa: BLE001  the property failed: report it after the counts
            failure = exc
    print(f"fuzz soak: {counts['examples']} examples in {time.perf_counter() - t0:.0f} s (seed {args.seed})")
    print("| outcome | count |")
    print("|---|---|")
    for key in sorted(k for k in counts if k != "examples"):
        print(f"| {key} | {counts[key]} |")
    if failure is not None:
        print(f"PROPERTY FAILED:\n{failure}")
        return 1
    print("property held for every example: no exit 1, no traceback")
    return 0


if __name__ == "__main__":
    sys.exit(main())

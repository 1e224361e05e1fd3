"""Scenario fuzzing with hypothesis: any mutation of a valid scenario exits 0, 2, 3, 4 or 5, never 1 and never
with a traceback (the property of issue 11; benchmarks/fuzz_soak.py runs it over thousands of examples).

The reference is the exit-code contract itself (orchestrator/cli.py, docs/reliability.md), not earlier output.
"""
import itertools

from hypothesis import HealthCheck, given, settings
from scenario_mutations import base_scenario, check_property, mutated_scenarios

_labels = itertools.count()


def test_the_unmutated_base_scenario_runs(tmp_path, built_fmus):
    assert check_property(base_scenario(), tmp_path) == (0, 0)


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture,
                                                                  HealthCheck.too_slow], derandomize=True)
@given(data=mutated_scenarios())
def test_any_mutation_exits_with_a_documented_code(tmp_path, built_fmus, data):
    check_property(data, tmp_path, f"case{next(_labels)}")

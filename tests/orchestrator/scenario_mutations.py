"""Hypothesis strategies that mutate a valid scenario, and the property every mutation must satisfy.

Shared by tests/orchestrator/test_scenario_fuzz.py (a few dozen examples in the suite) and
benchmarks/fuzz_soak.py (thousands). The property (issue 11, docs/reliability.md): for any mutation of
a valid scenario, ``railcosim validate`` and ``railcosim run`` exit with 0, 2, 3, 4 or 5, never 1 and
never with a traceback.
"""
from __future__ import annotations

import contextlib
import copy
import io
import math
import tomllib
from pathlib import Path

from hypothesis import strategies as st

from orchestrator.scenario import DEFAULT_SCENARIO

ALLOWED_EXIT_CODES = {0, 2, 3, 4, 5}
MAX_RUN_STEPS = 30  # mutations that make runs longer are validated only

KEY_NAMES = st.sampled_from(["enabled", "path", "step", "stop_time", "fmu", "parameters", "from", "to", "x", "order",
                             "algorithm", "t0", "unconnected_inputs", "overwrite", "step_timeout", "speed_m_per_s"])
SCALARS = st.one_of(
    st.booleans(),
    st.integers(min_value=-(10 ** 20), max_value=10 ** 20),
    st.sampled_from([0, 1, -1, 0.0, -0.0, 1e-12, 1e300, -1e300, math.nan, math.inf, -math.inf]),
    st.floats(allow_nan=True, allow_infinity=True),
    st.text(max_size=12),
    st.sampled_from(["false", "true", "implicit", "jacobi", "none", "winkler", "logs", "x.mcap", "vehicle.wheel[*].z",
                     "wheel_rail.wheel[*].Fz", "/dev/full", "..", "", "file", "rigid_bogie"]),
)
VALUES = st.recursive(SCALARS, lambda inner: st.one_of(st.lists(inner, max_size=3),
                                                         st.dictionaries(KEY_NAMES, inner, max_size=3)), max_leaves=6)


def base_scenario() -> dict:
    """The shipped default scenario cut to 20 steps, as data."""
    data = tomllib.loads(DEFAULT_SCENARIO.read_text())
    data["simulation"]["stop_time"] = 0.002
    data["coupling"]["max_iterations"] = 30
    return data


def _paths(node, prefix=()):
    """Every key path into nested tables and arrays."""
    items = node.items() if isinstance(node, dict) else enumerate(node) if isinstance(node, list) else ()
    for k, v in items:
        yield (*prefix, k)
        yield from _paths(v, (*prefix, k))


def _parent(data, path):
    node = data
    for k in path[:-1]:
        node = node[k]
    return node


@st.composite
def mutated_scenarios(draw) -> dict:
    """The base scenario with 1 to 3 mutations: a number scaled (often still valid, so the run is exercised),
    a value replaced by one of any type, a key deleted, or an unknown key added."""
    data = base_scenario()
    for _ in range(draw(st.integers(1, 3))):
        paths = list(_paths(data))
        numbers = [p for p in paths if isinstance(_parent(data, p)[p[-1]], (int, float))
                   and not isinstance(_parent(data, p)[p[-1]], bool)]
        kind = draw(st.sampled_from(["scale", "scale", "replace", "replace", "delete", "add"]))
        if kind == "scale" and numbers:
            path = draw(st.sampled_from(numbers))
            parent = _parent(data, path)
            parent[path[-1]] = parent[path[-1]] * draw(st.sampled_from([0, -1, 0.5, 2, 10, 1e-3, 1e3]))
            continue
        if kind == "scale":
            kind = "replace"
        if not paths:
            kind = "add"
        if kind == "add":
            tables = [()] + [p for p in paths if isinstance(_parent(data, p)[p[-1]], dict)]
            where = draw(st.sampled_from(tables))
            table = _parent(data, (*where, None)) if where else data
            table[draw(st.one_of(KEY_NAMES, st.text(min_size=1, max_size=8)))] = draw(VALUES)
            continue
        path = draw(st.sampled_from(paths))
        parent = _parent(data, path)
        if kind == "delete":
            del parent[path[-1]]
        else:
            parent[path[-1]] = draw(VALUES)
    return data


def check_property(data: dict, folder: Path, label: str = "case") -> tuple[int, int | None]:
    """Write the mutated scenario, run ``railcosim validate`` and (if valid and short) ``railcosim run``
    in this process; assert the property. Returns (validate exit code, run exit code or None)."""
    import tomli_w

    from orchestrator.cli import main
    from orchestrator.scenario import load_scenario

    data = copy.deepcopy(data)
    log = data.get("log")
    if isinstance(log, dict) and log.get("path") == "logs":
        log["path"] = str(folder / f"{label}_logs")  # keep the default's folder inside the test's tmp folder
    file = folder / f"{label}.toml"
    file.write_text(tomli_w.dumps(data))
    codes = []
    for argv in (["validate", str(file)], ["run", str(file), "--no-progress"]):
        if argv[0] == "run" and (codes[0] != 0 or load_scenario(file).n_steps > MAX_RUN_STEPS):
            return codes[0], None
        err = io.StringIO()
        with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
            code = main(argv)
        text = err.getvalue()
        assert code in ALLOWED_EXIT_CODES, f"{argv[0]} exited {code}:\n{text}\n{file.read_text()}"
        assert "Traceback" not in text, f"{argv[0]}: traceback:\n{text}\n{file.read_text()}"
        if argv[0] == "validate":
            assert code in (0, 2), f"validate exited {code}:\n{text}"
        codes.append(code)
    return codes[0], codes[1]

"""A default run's log (signals, coupling, log, 3D scene) read by the TypeScript MCAP reader.

tests/js/read_log.mjs decodes every message with @mcap/core (CRCs checked), @mcap/support (chunks,
protobuf from the schemas in the file) and checks every foxglove.* message against its definition in
@foxglove/schemas. The values are compared with what the run really produced (an in-memory observer),
and every series of the shipped layout must be found by that reader. Where node or tests/js/node_modules
is missing (`.ci/run` installs both), the Python mcap reader with google.protobuf stands in, with a note.
"""
import json
import shutil
import subprocess
import warnings
from pathlib import Path

import numpy as np
import pytest

from orchestrator.execution import run_scenario
from orchestrator.mcap_log import McapObserver
from orchestrator.observers import MemoryObserver
from orchestrator.scenario import load_scenario
from railway.layout import layout_signals, layout_topics
from railway.scene import scene_observers

JS = Path(__file__).resolve().parents[1] / "js"


def _node_summary(path: Path) -> dict:
    proc = subprocess.run(["node", str(JS / "read_log.mjs"), str(path)], capture_output=True, text=True, timeout=300,
                          check=False)
    assert proc.returncode == 0, proc.stderr
    return json.loads(proc.stdout)


def _python_summary(path: Path, decode_mcap) -> dict:
    from mcap.reader import make_reader

    topics = {}
    for topic, log_time, publish_time, value in decode_mcap(path):
        assert publish_time == log_time
        e = topics.setdefault(topic, {"count": 0, "fields": list(value), "first": value, "sums": {},
                                      "schema_differences": []})
        e["count"] += 1
        e["last"] = value
        for k, v in value.items():
            if isinstance(v, (int, float)):
                e["sums"][k] = e["sums"].get(k, 0) + float(v)
    with open(path, "rb") as fh:
        metadata = {m.name: dict(m.metadata) for m in make_reader(fh).iter_metadata()}
    return {"topics": topics, "metadata": metadata}


@pytest.fixture(scope="module")
def independent_read(tmp_path_factory, built_fmus, decode_mcap):
    path = tmp_path_factory.mktemp("independent") / "default.mcap"
    scenario = load_scenario(stop_time=0.02)
    memory = MemoryObserver()
    mcap = McapObserver(path)
    run_scenario(scenario, [mcap, *scene_observers(mcap, scenario), memory])
    if shutil.which("node") and (JS / "node_modules" / "@mcap" / "core").is_dir():
        return _node_summary(path), memory, "node"
    warnings.warn("node or tests/js/node_modules missing (`.ci/run` installs them): the log is read with the Python "
                  "mcap reader and google.protobuf instead of @mcap/core", stacklevel=1)
    return _python_summary(path, decode_mcap), memory, "python"


def test_every_message_decodes_and_signals_equal_what_the_run_produced(independent_read):
    summary, memory, _ = independent_read
    topics, metadata = summary["topics"], summary["metadata"]
    n = len(memory.times)
    for instance, inst in memory.info.instances.items():
        entry = topics[f"/cosim/fmu/{instance}/outputs"]
        assert entry["count"] == n
        fmi = {f: text.split(" [", 1)[0] for f, text in metadata[f"fields/cosim/fmu/{instance}/outputs"].items()}
        assert sorted(fmi.values()) == sorted(p.name for p in inst.outputs)
        for field, name in fmi.items():
            series = memory.series(instance, name)
            assert entry["first"][field] == series[0] and entry["last"][field] == series[-1], (instance, name)
            assert entry["sums"][field] == pytest.approx(float(np.sum(series)), rel=1e-12, abs=1e-300)
    assert topics["/cosim/coupling"]["count"] == n
    assert topics["/cosim/coupling"]["sums"]["iterations"] == sum(r.iterations for r in memory.reports)
    assert topics["/scene/track"]["count"] == topics["/scene/vehicle"]["count"] == 1
    assert topics["/tf"]["count"] == topics["/scene/contact"]["count"] == 21  # every 1 ms of 0.02 s
    assert topics["/cosim/log"]["count"] == topics["/cosim/log/history"]["count"] >= 2


def test_well_known_messages_match_their_foxglove_definitions(independent_read):
    summary, _, reader = independent_read
    if reader != "node":
        pytest.skip("the @foxglove/schemas definitions need node (tests/js); the Python fallback read the messages")
    for topic, entry in summary["topics"].items():
        if entry["schema"].startswith("foxglove."):
            assert entry["schema_differences"] == [], topic


def test_every_layout_series_is_in_the_log_as_the_independent_reader_sees_it(independent_read):
    summary, _, _ = independent_read
    topics = summary["topics"]
    assert layout_topics() <= set(topics)
    for topic, field in layout_signals():
        assert field in topics[topic]["fields"], (topic, field)

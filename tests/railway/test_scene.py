"""3D scene in the MCAP log (railway.scene) and the shipped Foxglove layout (railway.layout).

Every scene message is decoded with the protobuf schema stored in the file and checked field by field:
every singular sub-message (timestamp, pose, size, colour, ...) must be set, as Foxglove needs them.
"""
import json
import math

import numpy as np
import pytest
from mcap.reader import make_reader

from orchestrator.execution import run_scenario
from railway.layout import check_layout, layout_signals, layout_topics, load_layout, write_layout
from orchestrator.mcap_log import McapObserver
from orchestrator.observers import MemoryObserver
from orchestrator.scenario import load_scenario
from railway.scene import SceneObserver

STOP = 0.03


@pytest.fixture(scope="module")
def scene_log(tmp_path_factory, built_fmus):
    path = tmp_path_factory.mktemp("scene") / "run.mcap"
    scenario = load_scenario(stop_time=STOP, overrides=['log.t0="zero"'])
    mcap = McapObserver(path)
    memory = MemoryObserver()
    scene = SceneObserver(mcap, scenario, every_s=1e-3)
    run_scenario(scenario, [mcap, scene, memory])
    return path, scenario, memory, scene


def _decoder():
    pb = pytest.importorskip("google.protobuf")
    from google.protobuf import descriptor_pb2, descriptor_pool, message_factory

    classes = {}

    def decode(schema, data):
        if schema.name not in classes:
            fds = descriptor_pb2.FileDescriptorSet.FromString(schema.data)
            pool = descriptor_pool.DescriptorPool()
            for f in fds.file:
                pool.Add(f)
            classes[schema.name] = message_factory.GetMessageClass(pool.FindMessageTypeByName(schema.name))
        return classes[schema.name].FromString(data)

    return decode


def _missing(msg, where=""):
    """Paths of singular message-typed fields that are not set, recursively."""
    out = []
    for f in msg.DESCRIPTOR.fields:
        repeated = f.is_repeated if hasattr(f, "is_repeated") else f.label == f.LABEL_REPEATED
        if f.message_type is None:
            continue
        if repeated:
            for k, item in enumerate(getattr(msg, f.name)):
                out += _missing(item, f"{where}{f.name}[{k}].")
        elif not msg.HasField(f.name):
            out.append(where + f.name)
        else:
            out += _missing(getattr(msg, f.name), f"{where}{f.name}.")
    return out


def _scene_messages(path):
    decode = _decoder()
    msgs = {"/scene/track": [], "/scene/bogie": [], "/tf": []}
    with open(path, "rb") as fh:
        for schema, channel, m in make_reader(fh).iter_messages(topics=list(msgs)):
            assert schema.encoding == "protobuf"
            assert m.publish_time == m.log_time
            msgs[channel.topic].append((schema.name, m.log_time, decode(schema, m.data)))
    return msgs


def test_scene_topics_schemas_counts_and_required_fields(scene_log):
    path, scenario, _, scene = scene_log
    msgs = _scene_messages(path)
    assert len(msgs["/scene/track"]) == 1
    n = round(STOP / 1e-3) + 1  # every 1 ms of simulated time, from the initial point
    assert len(msgs["/tf"]) == len(msgs["/scene/bogie"]) == n
    assert {s for s, _, _ in msgs["/scene/track"] + msgs["/scene/bogie"]} == {"foxglove.SceneUpdate"}
    assert {s for s, _, _ in msgs["/tf"]} == {"foxglove.FrameTransforms"}
    for topic, items in msgs.items():
        for _, log_time, msg in items:
            assert _missing(msg) == [], (topic, log_time)
            stamps = [e.timestamp for e in getattr(msg, "entities", [])] + [t.timestamp for t in getattr(msg, "transforms", [])]
            assert stamps and all(s.seconds * 1_000_000_000 + s.nanos == log_time for s in stamps)
    times = [lt for _, lt, _ in msgs["/tf"]]
    assert times == [k * 1_000_000 for k in range(n)]


def test_track_scene_has_rails_sleepers_and_crack_marker(scene_log):
    path, *_ = scene_log
    (_, _, track), = _scene_messages(path)["/scene/track"]
    ents = {e.id: e for e in track.entities}
    assert len(ents["rails"].cubes) == 2
    sleepers = sorted(c.pose.position.x for c in ents["sleepers"].cubes)
    assert np.allclose(np.diff(sleepers), 0.6) and any(abs(x - 1.8) < 1e-9 for x in sleepers)
    crack = ents["crack_0"]
    marker = crack.cubes[0].pose.position
    assert abs(marker.x - 1.8) < 1e-3 and marker.y < 0  # right rail (y < 0), over the dip centre
    assert crack.texts and "crack" in crack.texts[0].text


def test_transforms_and_arrows_follow_the_run(scene_log):
    path, scenario, memory, scene = scene_log
    msgs = _scene_messages(path)
    t = np.array(memory.times_ns)
    x1 = memory.series("vehicle", "wheel[1].x")
    z1, z2 = memory.series("vehicle", "wheel[1].z"), memory.series("vehicle", "wheel[2].z")
    F = [memory.series("wheel_rail", f"wheel[{i}].Fz") for i in range(1, 5)]
    for (_, lt, tf), (_, lt2, bogie) in zip(msgs["/tf"], msgs["/scene/bogie"]):
        k = int(np.flatnonzero(t == lt)[0])
        frames = {f.child_frame_id: f for f in tf.transforms}
        assert set(frames) == {"wheelset_1", "wheelset_2", "bogie"}
        ws1 = frames["wheelset_1"]
        assert ws1.parent_frame_id == "world"
        assert ws1.translation.x == pytest.approx(x1[k])
        expected_z = 0.46 - 0.5 * (z1[k] + z2[k]) * scene.vertical_scale
        assert ws1.translation.z == pytest.approx(expected_z, abs=1e-9)
        # spin angle about +y is x / r (forward rolling): the quaternion's angle, roll being tiny
        q = ws1.rotation
        assert 2 * math.atan2(q.y, q.w) == pytest.approx(math.remainder(x1[k] / 0.46, 2 * math.pi), abs=1e-3)
        arrows = {e.id: e for e in bogie.entities}["contact_forces"].arrows
        lengths = [a.shaft_length + a.head_length for a in arrows]
        assert lengths == pytest.approx([F[i][k] * scene.arrow_m_per_N for i in range(4)])
        assert arrows[0].pose.position.y < 0 < arrows[1].pose.position.y  # wheel 1 right, wheel 2 left
    frame_locked = {e.id: e.frame_locked for e in msgs["/scene/bogie"][0][2].entities}
    assert frame_locked == {"bogie_frame": True, "wheelset_1": True, "wheelset_2": True, "contact_forces": False}


def test_shipped_layout_is_consistent_and_reads_what_a_run_logs(scene_log, tmp_path):
    path, *_ = scene_log
    doc = load_layout()
    assert check_layout(doc) == []
    kinds = {pid.split("!")[0] for pid in doc["configById"]}
    assert {"3D", "Plot", "RosOut"} <= kinds
    fields = {}
    with open(path, "rb") as fh:
        reader = make_reader(fh)
        summary = reader.get_summary()
        topics = {ch.topic for ch in summary.channels.values()}
        for schema, channel, m in reader.iter_messages():
            if schema.encoding == "jsonschema" and channel.topic not in fields:
                fields[channel.topic] = set(json.loads(m.data))
    assert layout_topics(doc) <= topics
    for topic, field in layout_signals(doc):
        assert field in fields[topic], (topic, field)
    out = write_layout(tmp_path)
    assert json.loads(out.read_text()) == doc

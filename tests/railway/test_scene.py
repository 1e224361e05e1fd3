"""3D scene in the MCAP log (railway.scene) and the shipped Foxglove layout (railway.layout).

Every scene message is decoded with the protobuf schema stored in the file and checked field by field:
every singular sub-message (timestamp, pose, size, colour, ...) must be set, as Foxglove needs them.
"""
import json
import math
import re

import numpy as np
import pytest
from mcap.reader import make_reader

from orchestrator.execution import run_scenario
from railway.layout import check_layout, layout_signals, layout_topics, load_layout, write_layout
from orchestrator.mcap_log import McapObserver
from orchestrator.observers import MemoryObserver
from orchestrator.scenario import DEFAULT_SCENARIO, load_scenario
from railway.scene import SceneObserver

STOP = 0.03


@pytest.fixture(scope="module")
def scene_log(tmp_path_factory, built_fmus):
    path = tmp_path_factory.mktemp("scene") / "run.mcap"
    # wheelset 1 starts 0.3 m before the dip (x = 1.8 m), so it passes it at 0.018 s, within the run
    scenario = load_scenario(stop_time=STOP, overrides=["fmus.vehicle.parameters.leading_wheelset_x0_m=1.5"])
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
    msgs = {"/scene/track": [], "/scene/vehicle": [], "/scene/contact": [], "/tf": []}
    with open(path, "rb") as fh:
        for schema, channel, m in make_reader(fh).iter_messages(topics=list(msgs)):
            assert schema.encoding == "protobuf"
            assert m.publish_time == m.log_time
            msgs[channel.topic].append((schema.name, m.log_time, decode(schema, m.data)))
    return msgs


def test_scene_topics_schemas_counts_and_required_fields(scene_log):
    path, scenario, _, scene = scene_log
    msgs = _scene_messages(path)
    assert len(msgs["/scene/track"]) == len(msgs["/scene/vehicle"]) == 1
    n = round(STOP / 1e-3) + 1  # every 1 ms of simulated time, from the initial point
    assert len(msgs["/tf"]) == len(msgs["/scene/contact"]) == n
    assert {s for t in ("/scene/track", "/scene/vehicle", "/scene/contact") for s, _, _ in msgs[t]} == {"foxglove.SceneUpdate"}
    assert {s for s, _, _ in msgs["/tf"]} == {"foxglove.FrameTransforms"}
    for topic, items in msgs.items():
        for _, log_time, msg in items:
            assert _missing(msg) == [], (topic, log_time)
            stamps = [e.timestamp for e in getattr(msg, "entities", [])] + [t.timestamp for t in getattr(msg, "transforms", [])]
            assert stamps and all(s.seconds * 1_000_000_000 + s.nanos == log_time for s in stamps)
    times = [lt for _, lt, _ in msgs["/tf"]]
    assert times == [k * 1_000_000 for k in range(n)]


def test_track_scene_has_rails_sleepers_grid_and_a_crack_label_above_everything(scene_log):
    path, *_ = scene_log
    msgs = _scene_messages(path)
    (_, _, track), = msgs["/scene/track"]
    ents = {e.id: e for e in track.entities}
    assert len(ents["rails"].cubes) == 2
    sleepers = sorted(c.pose.position.x for c in ents["sleepers"].cubes)
    assert np.allclose(np.diff(sleepers), 0.6) and any(abs(x - 1.8) < 1e-9 for x in sleepers)
    crack = ents["crack_0"]
    marker = crack.cubes[0].pose.position
    assert abs(marker.x - 1.8) < 1e-3 and marker.y < 0  # right rail (y < 0), over the dip centre
    label = crack.texts[0]
    assert "crack" in label.text and "20.0 µm" in label.text and label.scale_invariant and label.billboard
    # readable: higher than anything the vehicle draws (frame, wheels, legend are frame-locked to the bogie, whose
    # origin is at most wheel radius + 0.25 m + a few cm of magnified bounce above the rail)
    (_, _, vehicle), = msgs["/scene/vehicle"]
    highest = max(c.pose.position.z + c.size.z / 2 for e in vehicle.entities for c in e.cubes) + 0.46 + 0.25 + 0.1
    assert label.pose.position.z > highest
    # beside the cracked rail, outward (more negative y than the right rail), so that its leader, which starts at
    # the marker on the rail head, does not run along the force arrow of the wheel standing on the crack
    leader = crack.lines[0].points
    assert label.pose.position.y < marker.y - 0.2 and (leader[0].x, leader[0].y) == pytest.approx((marker.x, marker.y))
    assert leader[-1].y == pytest.approx(label.pose.position.y)
    # the ground grid covers the whole travelled track
    xs = [p.x for p in ents["ground_grid"].lines[0].points]
    assert min(xs) <= min(sleepers) and max(xs) >= max(sleepers)


def test_transforms_and_arrows_follow_the_run(scene_log):
    """Wheelset poses from the vehicle's contact-point heights; every arrow starts within 1 cm of its rail head
    in the magnified scene: the rail head is drawn under the wheel at the rail's height from the initial static
    equilibrium x vertical_scale (the reference here: the track's rail[i].z in memory minus its initial value)."""
    path, scenario, memory, scene = scene_log
    msgs = _scene_messages(path)
    t = np.array(memory.times_ns)
    x = [memory.series("vehicle", f"wheel[{i}].x") for i in range(1, 5)]
    z1, z2 = memory.series("vehicle", "wheel[1].z"), memory.series("vehicle", "wheel[2].z")
    F = [memory.series("wheel_rail", f"wheel[{i}].Fz") for i in range(1, 5)]
    rail = [memory.series("track", f"rail[{i}].z") for i in range(1, 5)]
    for (_, lt, tf), (_, lt2, contact) in zip(msgs["/tf"], msgs["/scene/contact"]):
        k = int(np.flatnonzero(t == lt)[0])
        frames = {f.child_frame_id: f for f in tf.transforms}
        assert set(frames) == {"wheelset_1", "wheelset_2", "bogie"}
        ws1 = frames["wheelset_1"]
        assert ws1.parent_frame_id == "world"
        assert ws1.translation.x == pytest.approx(x[0][k])
        expected_z = 0.46 - 0.5 * (z1[k] + z2[k]) * scene.vertical_scale
        assert ws1.translation.z == pytest.approx(expected_z, abs=1e-9)
        # spin angle about +y is x / r (forward rolling): the quaternion's angle, roll being tiny
        q = ws1.rotation
        assert math.remainder(2 * math.atan2(q.y, q.w) - x[0][k] / 0.46, 2 * math.pi) == pytest.approx(0, abs=1e-3)
        (entity,) = contact.entities
        for i, (arrow, head) in enumerate(zip(entity.arrows, entity.cubes)):
            rail_head_z = -(rail[i][k] - rail[i][0]) * scene.vertical_scale
            base = arrow.pose.position
            assert abs(base.z - rail_head_z) < 0.01 and abs(head.pose.position.z + head.size.z / 2 - base.z) < 0.01
            assert base.x == pytest.approx(x[i][k]) and abs(abs(base.y) - 0.75) < 0.01
            assert (base.y < 0) == (i % 2 == 0)  # odd wheels on the right rail (y < 0)
            # length: 0.35 m at the static load, 0.3 m per 10 kN off it (a +-10 kN change moves the tip by 0.3 m)
            assert arrow.shaft_length + arrow.head_length == pytest.approx(0.35 + (F[i][k] - 115e3) * 0.3 / 10e3)
    frame_locked = {e.id: e.frame_locked for e in msgs["/scene/vehicle"][0][2].entities}
    assert frame_locked == {"bogie_frame": True, "legend": True, "wheelset_1": True, "wheelset_2": True}
    legend = {e.id: e for e in msgs["/scene/vehicle"][0][2].entities}["legend"].texts[0].text
    assert "red above" in legend and "blue below" in legend and "10 kN" in legend


def test_display_heights_share_one_reference_and_show_the_dip(scene_log, decode_mcap):
    """/railway/display: wheel and rail heights both from the initial static equilibrium (both start at 0), in um,
    and the forces in N, rounded to what a legend should print; reference: the FMU outputs held in memory,
    converted here, and the master's exact /cosim/coupling record for the residual ratio."""
    path, scenario, memory, _ = scene_log
    rows = decode_mcap(path, topics=["/railway/display"])
    t = np.array(memory.times_ns)
    assert [lt for _, lt, _, _ in rows] == [k * 500_000 for k in range(round(STOP / 5e-4) + 1)]  # every 0.5 ms
    k = np.searchsorted(t, [lt for _, lt, _, _ in rows])
    wheel = memory.series("vehicle", "wheel[1].z")[k] * 1e6
    rail = memory.series("track", "rail[1].z")
    pen = memory.series("wheel_rail", "wheel[1].penetration")
    got = {f: np.array([r[f] for _, _, _, r in rows]) for f in rows[0][3]}
    assert got["wheel_1_height_um"][0] == 0 and got["rail_1_height_um"][0] == 0
    assert np.allclose(got["wheel_1_height_um"], wheel, atol=6e-4)  # rounded to 1 nm
    assert np.allclose(got["rail_1_height_um"], (rail[k] - rail[0]) * 1e6, atol=6e-4)
    assert np.allclose(got["wheel_1_penetration_change_um"], (pen[k] - pen[0]) * 1e6, atol=6e-4)
    for i in range(1, 5):  # to 1 N: integers, within half a newton of the exact force
        Fz = got[f"wheel_{i}_Fz_N"]
        assert np.all(Fz == np.round(Fz)) and np.allclose(Fz, memory.series("wheel_rail", f"wheel[{i}].Fz")[k], atol=0.5)
    # legend precision: at most 3 decimals in every height (what a viewer prints is the shortest repr of the double)
    assert all(len(repr(float(v)).split(".")[1]) <= 3 for v in got["wheel_1_height_um"])
    coupling = {lt: r["residual_ratio"] for _, lt, _, r in decode_mcap(path, topics=["/cosim/coupling"])}
    exact = np.array([coupling[lt] for _, lt, _, _ in rows])
    assert np.allclose(got["coupling_residual_ratio"], exact, atol=5e-4 + 1e-12) and got["coupling_residual_ratio"].max() > 0
    assert got["wheel_1_dip_um"].max() > 15  # wheel 1 passes the 20 um dip at 0.018 s
    dip = got["wheel_1_dip_um"] > 1
    # one reference: the wheel sits lower than its rail by the dip depth plus the extra compression, from the
    # contract's penetration (docs/interface.md): delta = d + z_wheel - z_rail - r, d fixed at the start
    gap = got["wheel_1_minus_rail_um"]
    assert np.allclose(gap, got["wheel_1_height_um"] - got["rail_1_height_um"], atol=2e-3)
    assert np.allclose(gap, got["wheel_1_dip_um"] + got["wheel_1_penetration_change_um"], atol=2e-3)
    assert gap[dip].max() > 5


# The keys Lichtblick 1.10.8 (commit 9554e1e, packages/suite-base/src/panels/Plot/utils/config.ts: PlotConfig,
# PlotPath) reads; the viewer ignores any other, so a layout key outside them is a setting nobody sees.
PLOT_KEYS = {"paths", "minXValue", "maxXValue", "minYValue", "maxYValue", "showLegend", "legendDisplay",
             "showPlotValuesInLegend", "showXAxisLabels", "showYAxisLabels", "isSynced", "xAxisVal", "xAxisPath",
             "followingViewWidth", "sidebarDimension", "foxglovePanelTitle"}
PLOT_PATH_KEYS = {"value", "enabled", "color", "label", "timestampMethod", "showLine", "lineSize"}


def test_shipped_layout_is_consistent_and_reads_what_a_run_logs(scene_log, tmp_path, decode_mcap):
    """Every topic and every plotted field of the layout exists in a run's log (decoded by mcap + protobuf/json
    from the schemas in the file), every series' label names a unit, and the 3D panel hides the frame axes."""
    path, *_ = scene_log
    doc = load_layout()
    assert check_layout(doc) == []
    kinds = {pid.split("!")[0] for pid in doc["configById"]}
    assert {"3D", "Plot", "Table"} <= kinds
    fields, records = {}, {}
    for topic, _, _, record in decode_mcap(path):
        fields.setdefault(topic, set(record))
        records.setdefault(topic, []).append(record)
    assert layout_topics(doc) <= set(fields)
    for topic, field in layout_signals(doc):
        assert field in fields[topic], (topic, field)
        # Lichtblick's legend prints a value with every digit the message holds (a math modifier such as .@round
        # changes the curve, not the legend), so every plotted field must be rounded at the source: <= 3 decimals
        assert all(len(repr(float(r[field])).split(".")[1]) <= 3 for r in records[topic]), (topic, field)
    for pid, cfg in doc["configById"].items():
        if pid.startswith("Plot!"):
            assert all(re.search(r"\((N|µm|count|1)[,)]", p["label"]) for p in cfg["paths"]), pid
            assert set(cfg) <= PLOT_KEYS and all(set(p) <= PLOT_PATH_KEYS for p in cfg["paths"]), pid
        if pid.startswith("3D!"):
            assert all(not v["visible"] for v in cfg["transforms"].values()) and "grid" not in cfg["layers"]
            assert set(cfg["topics"]) == {"/scene/track", "/scene/vehicle", "/scene/contact"}
    table = doc["configById"]["Table!log"]["topicPath"]
    assert table == "/cosim/log/history.lines" and "lines" in fields["/cosim/log/history"]
    out = write_layout(tmp_path)
    assert json.loads(out.read_text()) == doc


def test_a_wagon_has_a_frame_per_bogie_and_ground_under_its_whole_length(tmp_path, built_fmus):
    """wagon.toml (8 wheels): TF frames bogie (wheelsets 1, 2) and bogie_2 (wheelsets 3, 4), each at the mean x
    of its wheelsets as the vehicle outputs them; reference for the positions: the wagon's documented layout,
    wheelsets at 0, -1.8, -14.2, -16.0 m at t = 0 (Sgns-type: wheelbase 1.8 m, bogie centres 14.2 m apart).
    The rails reach 3 m behind the rear wheelset."""
    path = tmp_path / "wagon.mcap"
    scenario = load_scenario(DEFAULT_SCENARIO.parent / "wagon.toml", stop_time=0.004)
    mcap = McapObserver(path)
    memory = MemoryObserver()
    run_scenario(scenario, [mcap, SceneObserver(mcap, scenario, every_s=1e-3), memory])
    msgs = _scene_messages(path)
    x = np.array([memory.series("vehicle", f"wheel[{i}].x")[0] for i in range(1, 9)])
    np.testing.assert_allclose(x, [0, 0, -1.8, -1.8, -14.2, -14.2, -16.0, -16.0], atol=1e-12)
    frames = {f.child_frame_id: f for f in msgs["/tf"][0][2].transforms}
    assert set(frames) == {"bogie", "bogie_2"} | {f"wheelset_{k}" for k in range(1, 5)}
    assert frames["bogie"].translation.x == pytest.approx(-0.9)
    assert frames["bogie_2"].translation.x == pytest.approx(-15.1)
    ids = {e.id: e.frame_id for e in msgs["/scene/vehicle"][0][2].entities}
    assert ids["bogie_frame"] == "bogie" and ids["bogie_frame_2"] == "bogie_2"
    rails = [c for e in msgs["/scene/track"][0][2].entities for c in e.cubes if c.size.x > 10]
    assert rails and min(c.pose.position.x - c.size.x / 2 for c in rails) <= -19.0 + 1e-9

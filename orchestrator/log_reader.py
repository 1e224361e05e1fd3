"""Reading railcosim MCAP logs (with the mcap package): ``railcosim inspect`` and ``railcosim plot``.

A signal is named ``INSTANCE.VARIABLE`` with the FMI name (``wheel_rail.wheel[1].Fz``), looked up
in the instance's outputs, then, for an input, in what the ``wiring`` metadata says it was set to
(a source output or a coupling value); or ``/topic.field`` for any protobuf or JSON topic.
"""
from __future__ import annotations

import json
from collections import Counter
from pathlib import Path

import numpy as np

from orchestrator.coupling import SAME
from orchestrator.errors import ScenarioError
from orchestrator.flat_record import FlatRecord
from orchestrator.mcap_log import instance_topic, sanitize


def _reader(fh):
    from mcap.reader import make_reader

    return make_reader(fh)


def _open(path: Path):
    if not path.is_file():
        raise ScenarioError([f"{path}: log file not found"])
    return path.open("rb")


def inspect_log(path: Path) -> str:
    """Topics with message counts and schemas, time range, metadata and attachments of a log, as text."""
    with _open(path) as fh:
        reader = _reader(fh)
        counts: Counter = Counter()
        schemas: dict[str, str] = {}
        t_min = t_max = None
        try:
            for schema, channel, message in reader.iter_messages():
                counts[channel.topic] += 1
                schemas[channel.topic] = schema.name if schema else ""
                t_min = message.log_time if t_min is None else min(t_min, message.log_time)
                t_max = message.log_time if t_max is None else max(t_max, message.log_time)
        except Exception as exc:  # a truncated file: report what was readable
            counts["<truncated: read stopped>"] = 0
            schemas["<truncated: read stopped>"] = str(exc)
        fh.seek(0)
        try:
            metadata = list(_reader(fh).iter_metadata())
            fh.seek(0)
            attachments = [a.name for a in _reader(fh).iter_attachments()]
        except Exception:
            metadata, attachments = [], []
    lines = [f"log: {path}"]
    t0 = next((int(m.metadata.get("t0_ns", 0)) for m in metadata if m.name == "run"), 0)
    if t_min is not None:
        lines.append(f"time range: {(t_min - t0) * 1e-9:.6f} s .. {(t_max - t0) * 1e-9:.6f} s simulation time "
                     f"({(t_max - t_min) * 1e-9:.6f} s, log_time {t_min} .. {t_max} ns)")
    lines.append(f"topics ({len(counts)}):")
    for topic in sorted(counts):
        lines.append(f"  {topic}  {counts[topic]} messages  [{schemas[topic]}]")
    lines.append("metadata:")
    for m in metadata:
        lines.append(f"  {m.name}:")
        for k, v in sorted(m.metadata.items()):
            lines.append(f"    {k} = {v}")
    lines.append(f"attachments: {', '.join(attachments) if attachments else '(none)'}")
    return "\n".join(lines)


def _decode_all(schema, messages: list[bytes]) -> tuple[list[str], np.ndarray | list[dict]]:
    """(field names, rows) of a topic's messages: flat records as one array, other protobuf and JSON
    messages as dicts."""
    if schema is not None and schema.encoding == "protobuf":
        record = FlatRecord.from_schema(schema.name, schema.data)
        if record is not None:
            try:
                return [f.name for f in record.fields], record.decode_many(messages)
            except ValueError:
                pass
        from google.protobuf import descriptor_pb2, descriptor_pool, json_format, message_factory  # noqa: I001

        pool = descriptor_pool.DescriptorPool()
        for f in descriptor_pb2.FileDescriptorSet.FromString(schema.data).file:
            pool.Add(f)
        cls = message_factory.GetMessageClass(pool.FindMessageTypeByName(schema.name))
        rows = [json_format.MessageToDict(cls.FromString(m), preserving_proto_field_name=True,
                                          always_print_fields_with_no_presence=True) for m in messages]
        return (list(rows[0]) if rows else []), rows
    rows = [json.loads(m) for m in messages]
    return (list(rows[0]) if rows else []), rows


def _locate(metadata: dict[str, dict[str, str]], instance: str, variable: str) -> list[tuple[str, str]]:
    """(topic, field) candidates of INSTANCE.VARIABLE: its output, or the value its input was set to
    (the source's output, or the coupling value, as the ``wiring`` metadata says)."""
    def field_of(topic: str, fmi_name: str) -> list[tuple[str, str]]:
        fields = metadata.get(f"fields{topic}", {})
        return [(topic, f) for f, text in fields.items() if text.split(" [", 1)[0] == fmi_name]

    found = field_of(instance_topic(instance, "outputs"), variable)
    wired = metadata.get("wiring", {}).get(f"{instance}.{variable}")
    if not found and wired:
        source, timing = wired.rsplit(" ", 1)
        if timing == SAME:
            src_instance, _, src_output = source.partition(".")
            found = field_of(instance_topic(src_instance, "outputs"), src_output)
        else:
            found = field_of("/cosim/coupling", source)
    found = found or field_of(instance_topic(instance, "inputs"), variable)
    if found:
        return found
    field = sanitize(variable)  # logs of railcosim before flat records: JSON with sanitised names
    return [(instance_topic(instance, kind), field) for kind in ("outputs", "inputs")]


def read_signal(path: Path, signal: str) -> tuple[np.ndarray, np.ndarray]:
    """(simulation time s, values) of one signal of a log: ``INSTANCE.VARIABLE`` (an output, or an
    input rebuilt from the wiring metadata) or ``/topic.field``."""
    with _open(path) as fh:
        metadata = {m.name: dict(m.metadata) for m in _reader(fh).iter_metadata()}
        t0 = int(metadata.get("run", {}).get("t0_ns", 0))
        if signal.startswith("/"):
            topic, _, field = signal.rpartition(".")
            candidates = [(topic, field)]
        else:
            instance, _, variable = signal.partition(".")
            if not variable:
                raise ScenarioError([f"signal {signal!r}: expected INSTANCE.VARIABLE or /topic.field"])
            candidates = _locate(metadata, instance, variable)
        fh.seek(0)
        summary = _reader(fh).get_summary()
        topics = {c.topic for c in summary.channels.values()} if summary else set()
        for topic, fld in candidates:
            if topic not in topics:
                continue
            fh.seek(0)
            schema, times, messages = None, [], []
            for schema, _, message in _reader(fh).iter_messages(topics=[topic]):
                times.append((message.log_time - t0) * 1e-9)
                messages.append(message.data)
            names, rows = _decode_all(schema, messages)
            if fld not in names:
                continue
            if isinstance(rows, np.ndarray):
                return np.array(times), rows[:, names.index(fld)]
            out_t, out_v = [], []  # a repeated field (e.g. a step's residual history): every element at its time
            for t, r in zip(times, rows):
                value = r.get(fld)
                items = value if isinstance(value, list) else [value]
                out_t += [t] * len(items)
                out_v += [np.nan if v is None else float(v) for v in items]
            return np.array(out_t), np.array(out_v)
    looked = ", ".join(t + "." + f for t, f in candidates)
    raise ScenarioError([f"{path}: no signal {signal!r} (looked for {looked}); `railcosim inspect` lists the topics"])


def plot_signals(path: Path, signals: list[str], out: Path | None = None) -> Path:
    """Plot signals against simulation time into a PNG; returns its path."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    data = [(s, *read_signal(path, s)) for s in signals]
    fig, ax = plt.subplots(figsize=(9, 4.5))
    for name, t, v in data:
        ax.plot(t, v, label=name, lw=1.0)
    ax.set_xlabel("simulation time (s)")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    ax.set_title(path.name, fontsize=9)
    out = out or path.with_suffix(".png")
    fig.tight_layout()
    fig.savefig(out, dpi=120)
    plt.close(fig)
    return out

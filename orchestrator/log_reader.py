"""Reading railcosim MCAP logs (with the mcap package): ``railcosim inspect`` and ``railcosim plot``.

A signal is named ``INSTANCE.VARIABLE`` with the FMI name (``wheel_rail.wheel[1].Fz``), looked up
in the instance's outputs, then, for an input, in what the ``wiring`` metadata says it was set to
(a source output or a coupling value); or ``/topic.field`` for any protobuf or JSON topic. Both
commands read unfinished logs (a killed run) up to the last complete chunk (orchestrator.log_recovery).
"""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from orchestrator.coupling import SAME
from orchestrator.errors import OutputError, ScenarioError
from orchestrator.flat_record import FlatRecord
from orchestrator.log_recovery import iter_records, scan_log
from orchestrator.mcap_log import instance_topic, sanitize


def inspect_log(path: Path) -> str:
    """Topics with message counts and schemas, time range, metadata and attachments of a log, as text.
    An unfinished log (a killed run) is read up to its last complete chunk, and the text says so."""
    scan = scan_log(path)
    lines = [f"log: {path}", f"status: {scan.describe()}"]
    t0 = next((int(m.metadata.get("t0_ns", 0)) for m in scan.metadata if m.name == "run"), 0)
    if scan.t_min is not None:
        lines.append(f"time range: {(scan.t_min - t0) * 1e-9:.6f} s .. {(scan.t_max - t0) * 1e-9:.6f} s simulation time "
                     f"({(scan.t_max - scan.t_min) * 1e-9:.6f} s, log_time {scan.t_min} .. {scan.t_max} ns)")
    lines.append(f"topics ({len(scan.counts)}):")
    for topic in sorted(scan.counts):
        lines.append(f"  {topic}  {scan.counts[topic]} messages  [{scan.schema_names.get(topic, '')}]")
    lines.append("metadata:")
    for m in scan.metadata:
        lines.append(f"  {m.name}:")
        for k, v in sorted(m.metadata.items()):
            lines.append(f"    {k} = {v}")
    lines.append(f"attachments: {', '.join(scan.attachments) if scan.attachments else '(none)'}")
    if not scan.complete:
        lines.append(f"to get a complete, indexed copy: railcosim recover {path}")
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
    from mcap.records import Channel, Message, Metadata, Schema

    path = Path(path)
    metadata, schemas, channels = {}, {}, {}  # name -> dict; schema id -> Schema; channel id -> (topic, schema id)
    for record in iter_records(path):  # first pass: what the log holds (it may be unfinished)
        if isinstance(record, Metadata):
            metadata[record.name] = dict(record.metadata)
        elif isinstance(record, Schema):
            schemas[record.id] = record
        elif isinstance(record, Channel):
            channels[record.id] = (record.topic, record.schema_id)
    t0 = int(metadata.get("run", {}).get("t0_ns", 0))
    if signal.startswith("/"):
        topic, _, field = signal.rpartition(".")
        candidates = [(topic, field)]
    else:
        instance, _, variable = signal.partition(".")
        if not variable:
            raise ScenarioError([f"signal {signal!r}: expected INSTANCE.VARIABLE or /topic.field"])
        candidates = _locate(metadata, instance, variable)
    topics = {topic for topic, _ in channels.values()}
    for topic, fld in candidates:
        if topic not in topics:
            continue
        ids = {cid: sid for cid, (t, sid) in channels.items() if t == topic}
        schema = schemas.get(next(iter(ids.values())))
        times, messages = [], []
        for record in iter_records(path):
            if isinstance(record, Message) and record.channel_id in ids:
                times.append((record.log_time - t0) * 1e-9)
                messages.append(record.data)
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
    try:
        fig.savefig(out, dpi=120)
    except OSError as exc:
        raise OutputError(f"cannot write the plot {out}: {exc.strerror or exc}") from None
    finally:
        plt.close(fig)
    return out

"""Reading railcosim MCAP logs (with the mcap package): ``railcosim inspect`` and ``railcosim plot``.

A signal is named ``INSTANCE.VARIABLE`` with the FMI name (``wheel_rail.wheel[1].Fz``), looked up
in the instance's outputs, then inputs; or ``/topic.field`` for any JSON topic.
"""
from __future__ import annotations

import json
from collections import Counter
from pathlib import Path

import numpy as np

from orchestrator.errors import ScenarioError
from orchestrator.mcap_log import sanitize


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


def read_signal(path: Path, signal: str) -> tuple[np.ndarray, np.ndarray]:
    """(simulation time s, values) of one signal of a log."""
    if signal.startswith("/"):
        topic, _, field = signal.rpartition(".")
        candidates = [(topic, field)]
    else:
        instance, _, variable = signal.partition(".")
        if not variable:
            raise ScenarioError([f"signal {signal!r}: expected INSTANCE.VARIABLE or /topic.field"])
        field = sanitize(variable)
        candidates = [(f"/cosim/fmu/{sanitize(instance).lower()}/{kind}", field) for kind in ("outputs", "inputs")]
    with _open(path) as fh:
        reader = _reader(fh)
        t0 = next((int(m.metadata.get("t0_ns", 0)) for m in reader.iter_metadata() if m.name == "run"), 0)
        fh.seek(0)
        summary = _reader(fh).get_summary()
        topics = {c.topic for c in summary.channels.values()} if summary else set()
        for topic, fld in candidates:
            if topic not in topics:
                continue
            fh.seek(0)
            times, values = [], []
            for _, _, message in _reader(fh).iter_messages(topics=[topic]):
                record = json.loads(message.data)
                if fld not in record:
                    break
                times.append((message.log_time - t0) * 1e-9)
                values.append(np.nan if record[fld] is None else record[fld])
            if times:
                return np.array(times), np.array(values, dtype=float)
    raise ScenarioError([f"{path}: no signal {signal!r} (looked for {', '.join(t + '.' + f for t, f in candidates)}); "
                         "`railcosim inspect` lists the topics"])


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

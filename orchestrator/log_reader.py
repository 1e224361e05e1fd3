"""Reading railcosim MCAP logs (with the mcap package): ``railcosim inspect`` and ``railcosim plot``.

A signal is named ``INSTANCE.VARIABLE`` with the FMI name (``wheel_rail.wheel[1].Fz``), looked up
in the instance's outputs, then inputs; or ``/topic.field`` for any JSON topic. Both commands read
unfinished logs (a killed run) up to the last complete chunk (orchestrator.log_recovery).
"""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from orchestrator.errors import OutputError, ScenarioError
from orchestrator.log_recovery import iter_records, scan_log
from orchestrator.mcap_log import sanitize

_MISSING = object()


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


def read_signal(path: Path, signal: str) -> tuple[np.ndarray, np.ndarray]:
    """(simulation time s, values) of one signal of a log (finished or not)."""
    from mcap.records import Channel, Message, Metadata

    if signal.startswith("/"):
        topic, _, field = signal.rpartition(".")
        candidates = [(topic, field)]
    else:
        instance, _, variable = signal.partition(".")
        if not variable:
            raise ScenarioError([f"signal {signal!r}: expected INSTANCE.VARIABLE or /topic.field"])
        field = sanitize(variable)
        candidates = [(f"/cosim/fmu/{sanitize(instance).lower()}/{kind}", field) for kind in ("outputs", "inputs")]
    wanted = dict(candidates)
    t0 = 0
    channel_topic: dict[int, str] = {}
    series: dict[str, tuple[list, list]] = {t: ([], []) for t in wanted}
    missing_field: set[str] = set()
    for record in iter_records(Path(path)):
        if isinstance(record, Metadata) and record.name == "run":
            t0 = int(record.metadata.get("t0_ns", 0))
        elif isinstance(record, Channel):
            channel_topic[record.id] = record.topic
        elif isinstance(record, Message):
            topic = channel_topic.get(record.channel_id)
            if topic not in wanted or topic in missing_field:
                continue
            try:
                value = json.loads(record.data).get(wanted[topic], _MISSING)
            except (ValueError, AttributeError):
                value = _MISSING
            if value is _MISSING:
                missing_field.add(topic)
                continue
            times, values = series[topic]
            times.append(record.log_time)
            values.append(np.nan if value is None else value)
    for topic, _ in candidates:
        times, values = series[topic]
        if times and topic not in missing_field:
            return (np.array(times) - t0) * 1e-9, np.array(values, dtype=float)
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

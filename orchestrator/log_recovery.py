"""Reading MCAP logs record by record, finished or not, and rewriting an unfinished one complete.

A run that was killed (SIGKILL, a crash, a full disk) leaves an MCAP file without its summary and
footer, and its last chunk may be cut off. Indexed readers refuse such files; ``scan`` streams
the records from the start (CRCs checked) up to the first one that cannot be read, which is
everything up to the last complete chunk. ``recover`` writes those records to a new, complete and
indexed MCAP file (chunked, with CRCs, summary and footer) that any MCAP reader opens.
"""
from __future__ import annotations

import io
from collections import Counter
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path

from orchestrator.errors import ScenarioError

MAGIC = b"\x89MCAP0\r\n"


@dataclass
class LogScan:
    """What streaming a log found: records by kind, and where and why reading stopped."""

    path: Path
    size: int
    complete: bool = False  # the footer and closing magic were read
    readable_bytes: int = 0  # end of the last record read
    stopped_by: str = ""  # why reading stopped early ('' if complete)
    messages: int = 0
    counts: Counter = field(default_factory=Counter)  # topic -> messages
    schema_names: dict[str, str] = field(default_factory=dict)  # topic -> schema name
    t_min: int | None = None
    t_max: int | None = None
    metadata: list = field(default_factory=list)  # mcap.records.Metadata
    attachments: list[str] = field(default_factory=list)

    def describe(self) -> str:
        """One line: complete, or how much of an unfinished log was recovered."""
        if self.complete:
            return f"complete MCAP file ({self.size} bytes, {self.messages} messages)"
        return (f"unfinished MCAP file (the run did not close it): recovered {self.messages} messages from the first "
                f"{self.readable_bytes} of {self.size} bytes, up to the last complete chunk; reading stopped: "
                f"{self.stopped_by}")


def _open(path: Path):
    if not path.is_file():
        raise ScenarioError([f"{path}: log file not found" if not path.exists() else f"{path}: not a regular file"])
    fh = path.open("rb")
    head = fh.read(len(MAGIC))
    fh.seek(0)
    if not head:
        fh.close()
        raise ScenarioError([f"{path}: the file is empty (a run killed before its first write leaves no log)"])
    if head != MAGIC[:len(head)] or len(head) < len(MAGIC):
        fh.close()
        raise ScenarioError([f"{path}: not an MCAP file (it does not start with the MCAP magic bytes)"])
    return fh


def _why(exc: Exception) -> str:
    kind = type(exc).__name__
    if kind == "EndOfFile":
        return "the file ends inside a record (cut off while it was being written)"
    if kind == "RecordLengthLimitExceeded":
        return "a chunk whose length was never written (the chunk in progress when the run stopped)"
    return f"{kind}: {exc}" if str(exc) else kind


def iter_records(path: Path, scan: LogScan | None = None) -> Iterator:
    """Every readable record of the log in file order (chunks opened, CRCs checked); ``scan``, if
    given, is filled in as reading goes."""
    from mcap.records import Footer
    from mcap.stream_reader import StreamReader

    path = Path(path)
    with _open(path) as fh:
        if scan is not None:
            scan.size = path.stat().st_size
        reader = StreamReader(fh, skip_magic=False, emit_chunks=False, validate_crcs=True)
        records = reader.records
        while True:
            try:
                record = next(records)
            except StopIteration:
                if scan is not None and not scan.complete:
                    scan.stopped_by = scan.stopped_by or "end of file before the footer"
                return
            except Exception as exc:  # noqa: BLE001  truncated chunk, bad CRC, garbage: the end of what is readable
                if scan is not None:
                    scan.stopped_by = _why(exc)
                return
            if scan is not None:
                scan.readable_bytes = fh.tell()
                if isinstance(record, Footer):
                    scan.complete = True
            yield record


def scan_log(path: Path) -> LogScan:
    """Stream the whole log and summarise it (topics, counts, time range, metadata, attachments)."""
    from mcap.records import Attachment, Channel, Message, Metadata, Schema

    path = Path(path)
    scan = LogScan(path=path, size=0)
    schemas: dict[int, str] = {}
    channels: dict[int, str] = {}
    for record in iter_records(path, scan):
        if isinstance(record, Message):
            topic = channels.get(record.channel_id, f"<channel {record.channel_id}>")
            scan.counts[topic] += 1
            scan.messages += 1
            t = record.log_time
            scan.t_min = t if scan.t_min is None else min(scan.t_min, t)
            scan.t_max = t if scan.t_max is None else max(scan.t_max, t)
        elif isinstance(record, Schema):
            schemas[record.id] = record.name
        elif isinstance(record, Channel) and record.id not in channels:
            channels[record.id] = record.topic
            scan.schema_names[record.topic] = schemas.get(record.schema_id, "")
        elif isinstance(record, Metadata):
            scan.metadata.append(record)
        elif isinstance(record, Attachment):
            scan.attachments.append(record.name)
    return scan


def recover(path: Path, out: Path, overwrite: bool = False) -> LogScan:
    """Write every readable record of the log at ``path`` into a complete, indexed MCAP file ``out``."""
    from mcap.records import Attachment, Channel, Header, Message, Metadata, Schema
    from mcap.writer import CompressionType, Writer

    from orchestrator.errors import OutputError
    from orchestrator.mcap_log import open_exclusive

    path, out = Path(path), Path(out)
    if out.resolve() == path.resolve():
        raise ScenarioError([f"{out}: the recovered log must be a new file, not the log being recovered"])
    scan = LogScan(path=path, size=0)
    records = iter_records(path, scan)
    first = next(records, None)
    if not isinstance(first, Header):
        raise ScenarioError([f"{path}: no readable MCAP header: {scan.stopped_by or 'nothing after the magic'}"])
    fh = io.BufferedWriter(open_exclusive(out, overwrite))  # the mcap writer ignores short writes of a raw file
    try:
        writer = Writer(fh, compression=CompressionType.ZSTD, enable_crcs=True, use_chunking=True)
        writer.start(profile=first.profile, library=f"railcosim recover ({first.library})")
        schema_ids: dict[int, int] = {}
        channel_ids: dict[int, int] = {}
        topics: dict[int, str] = {}
        seen_metadata = set()
        seen_attachments = set()
        for record in records:
            if isinstance(record, Schema) and record.id not in schema_ids:
                schema_ids[record.id] = writer.register_schema(record.name, record.encoding, record.data)
            elif isinstance(record, Channel) and record.id not in channel_ids:
                channel_ids[record.id] = writer.register_channel(
                    record.topic, record.message_encoding, schema_ids.get(record.schema_id, 0), dict(record.metadata))
                topics[record.id] = record.topic
            elif isinstance(record, Message) and record.channel_id in channel_ids:
                writer.add_message(channel_ids[record.channel_id], record.log_time, record.data, record.publish_time,
                                   record.sequence)
                scan.messages += 1
                scan.counts[topics[record.channel_id]] += 1
            elif isinstance(record, Metadata) and (record.name, tuple(record.metadata.items())) not in seen_metadata:
                seen_metadata.add((record.name, tuple(record.metadata.items())))
                writer.add_metadata(record.name, dict(record.metadata))
            elif isinstance(record, Attachment) and (record.name, record.log_time) not in seen_attachments:
                seen_attachments.add((record.name, record.log_time))
                writer.add_attachment(record.create_time, record.log_time, record.name, record.media_type, record.data)
        writer.finish()
    except OSError as exc:
        fh.close()
        raise OutputError(f"writing {out} failed: {exc.strerror or exc}") from None
    fh.close()
    return scan

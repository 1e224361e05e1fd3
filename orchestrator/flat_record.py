"""Flat typed records: one protobuf message of named scalar fields, encoded by a single numpy copy.

A record is a proto3 message whose fields are all scalars of fixed wire size: ``double`` for FMI
Real, ``sfixed32`` for Integer, ``bool`` for Boolean (0/1). Every field is written every time, in a
fixed order, so the bytes of a message are a template in which only the values change: encoding is
one strided assignment per type and a copy (a few microseconds for a hundred fields), and a reader
can decode a whole topic at once with ``numpy.frombuffer``. Any protobuf decoder reads the messages
with the schema (a FileDescriptorSet, made with the protobuf package), so Foxglove plots every field
by name. Field numbers start at 16 so that every tag is two bytes up to 2032 fields (three beyond).
Optional ``repeated`` fields (packed ``repeated double``, after the scalars) carry variable-length
series such as the residual history of a step; a record with them is decoded field by field.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

FIRST_FIELD_NUMBER = 16
# FMI type -> (protobuf FieldDescriptorProto type name, wire type, value dtype)
WIRE = {"Real": ("TYPE_DOUBLE", 1, "<f8"), "Integer": ("TYPE_SFIXED32", 5, "<i4"), "Boolean": ("TYPE_BOOL", 0, "u1")}


def _varint(n: int) -> bytes:
    out = bytearray()
    while True:
        byte, n = n & 0x7F, n >> 7
        out.append(byte | (0x80 if n else 0))
        if not n:
            return bytes(out)


@dataclass(frozen=True)
class Field:
    name: str  # a protobuf identifier: [A-Za-z_][A-Za-z0-9_]*
    type: str = "Real"  # FMI type: Real, Integer or Boolean


class FlatRecord:
    """Schema and fixed-layout codec of one record type ``full_name`` (``package.Message``)."""

    def __init__(self, full_name: str, fields: list[Field], repeated: tuple[str, ...] = ()):
        names = [f.name for f in fields] + list(repeated)
        if len(set(names)) != len(names):
            raise ValueError(f"record {full_name}: duplicate field names")
        for f in fields:
            if f.type not in WIRE:
                raise ValueError(f"record {full_name}: field {f.name} has type {f.type!r}; expected Real, Integer or Boolean")
        self.full_name, self.fields = full_name, list(fields)
        numbers = [FIRST_FIELD_NUMBER + k for k in range(len(fields))]
        tags = [_varint((n << 3) | WIRE[f.type][1]) for n, f in zip(numbers, fields)]
        # wire order: grouped by (type, tag length), so that each group is one strided array
        order = sorted(range(len(fields)), key=lambda k: (fields[k].type, len(tags[k]), k))
        template = bytearray()
        offsets = np.zeros(len(fields), dtype=np.int64)
        self._groups: list[tuple[np.ndarray, int, int, int, str]] = []  # (indices, start, count, stride, dtype)
        k = 0
        while k < len(order):
            kind, taglen = fields[order[k]].type, len(tags[order[k]])
            end = k
            while end < len(order) and (fields[order[end]].type, len(tags[order[end]])) == (kind, taglen):
                end += 1
            group = order[k:end]
            dtype = WIRE[kind][2]
            stride = taglen + np.dtype(dtype).itemsize
            self._groups.append((np.array(group), len(template) + taglen, len(group), stride, dtype))
            for i in group:
                offsets[i] = len(template) + taglen
                template += tags[i] + bytes(np.dtype(dtype).itemsize)
            k += len(group)
        self.template = bytes(template)
        self.size = len(template)
        self._offsets = offsets
        self._buffer = bytearray(template)
        # where a group's fields are consecutive in field order, a slice reads them without a gather
        self._views = [(slice(int(idx[0]), int(idx[-1]) + 1) if np.array_equal(idx, np.arange(idx[0], idx[-1] + 1)) else idx,
                        np.ndarray((n,), dtype=dt, buffer=self._buffer, offset=start, strides=(stride,)))
                       for idx, start, n, stride, dt in self._groups]
        self.numbers = numbers
        self.repeated = tuple(repeated)
        self._repeated_tags = [_varint(((FIRST_FIELD_NUMBER + len(fields) + j) << 3) | 2) for j in range(len(repeated))]

    # -- writing --------------------------------------------------------------------------------------
    def encode(self, values: np.ndarray, *series: np.ndarray) -> bytes:
        """The message bytes for ``values`` (float64, one per field in field order; Integer values are
        truncated to int32, Boolean ones are written as 0/1) and one array per repeated field."""
        for idx, view in self._views:
            if view.dtype == np.uint8:
                view[:] = values[idx] != 0
            else:
                view[:] = values[idx]
        if not self.repeated:
            return bytes(self._buffer)
        parts = [bytes(self._buffer)]
        for tag, seq in zip(self._repeated_tags, series):
            if len(seq):
                data = np.asarray(seq, dtype="<f8").tobytes()
                parts += [tag, _varint(len(data)), data]
        return b"".join(parts)

    def encode_many(self, rows: np.ndarray, series: list[list] | None = None) -> list[bytes]:
        """The messages of many records at once: ``rows`` (n records, n fields) as for ``encode``, and per
        record one list of arrays for the repeated fields (``series[k]``, or none)."""
        k = len(rows)
        out = np.empty((k, self.size), dtype=np.uint8)
        out[:] = np.frombuffer(self.template, dtype=np.uint8)
        for (idx, _), (_, start, n, stride, dt) in zip(self._views, self._groups):
            view = np.ndarray((k, n), dtype=dt, buffer=out, offset=start, strides=(self.size, stride))
            view[:] = rows[:, idx] != 0 if dt == "u1" else rows[:, idx]
        data, size = out.tobytes(), self.size
        messages = [data[j * size:(j + 1) * size] for j in range(k)]
        if self.repeated and series is not None:
            for j, lists in enumerate(series):
                extra = [part for tag, seq in zip(self._repeated_tags, lists) if len(seq)
                         for part in (tag, _varint(8 * len(seq)), np.asarray(seq, dtype="<f8").tobytes())]
                if extra:
                    messages[j] = b"".join([messages[j], *extra])
        return messages

    def schema_data(self) -> bytes:
        """The serialised google.protobuf.FileDescriptorSet that describes the record."""
        from google.protobuf import descriptor_pb2

        package, _, message = self.full_name.rpartition(".")
        fds = descriptor_pb2.FileDescriptorSet()
        file = fds.file.add(name=f"{self.full_name}.proto", package=package, syntax="proto3")
        msg = file.message_type.add(name=message)
        for number, f in zip(self.numbers, self.fields):
            msg.field.add(name=f.name, number=number, label=descriptor_pb2.FieldDescriptorProto.LABEL_OPTIONAL,
                          type=getattr(descriptor_pb2.FieldDescriptorProto, WIRE[f.type][0]))
        for j, name in enumerate(self.repeated):
            msg.field.add(name=name, number=FIRST_FIELD_NUMBER + len(self.fields) + j,
                          label=descriptor_pb2.FieldDescriptorProto.LABEL_REPEATED,
                          type=descriptor_pb2.FieldDescriptorProto.TYPE_DOUBLE)
        return fds.SerializeToString()

    # -- reading --------------------------------------------------------------------------------------
    def decode_many(self, messages: list[bytes]) -> np.ndarray:
        """(n messages, n fields) float64 array; ValueError if a message is not this record's layout."""
        if self.repeated:
            raise ValueError(f"{self.full_name} has repeated fields; decode it with a protobuf decoder")
        if not messages:
            return np.zeros((0, len(self.fields)))
        raw = np.frombuffer(b"".join(messages), dtype=np.uint8)
        if raw.size != self.size * len(messages):
            raise ValueError(f"{self.full_name}: messages are not {self.size} bytes each")
        rows = raw.reshape(len(messages), self.size)
        tag_mask = np.ones(self.size, dtype=bool)
        for idx, start, n, stride, dt in self._groups:
            width = np.dtype(dt).itemsize
            for j in range(n):
                tag_mask[start + j * stride:start + j * stride + width] = False
        template = np.frombuffer(self.template, dtype=np.uint8)
        if not np.array_equal(rows[:, tag_mask], np.broadcast_to(template[tag_mask], (len(messages), tag_mask.sum()))):
            raise ValueError(f"{self.full_name}: field tags differ from the record layout")
        out = np.empty((len(messages), len(self.fields)))
        for idx, start, n, stride, dt in self._groups:
            width = np.dtype(dt).itemsize
            cols = (start + stride * np.arange(n))[:, None] + np.arange(width)[None, :]
            out[:, idx] = rows[:, cols].copy().view(dt).reshape(len(messages), n)
        return out

    @classmethod
    def from_schema(cls, full_name: str, data: bytes) -> FlatRecord | None:
        """The record described by a FileDescriptorSet written by ``schema_data`` (None if the schema
        is not a flat record of this kind, e.g. a foxglove well-known type)."""
        from google.protobuf import descriptor_pb2

        fds = descriptor_pb2.FileDescriptorSet.FromString(data)
        package, _, message = full_name.rpartition(".")
        types = {getattr(descriptor_pb2.FieldDescriptorProto, t): fmi for fmi, (t, _, _) in WIRE.items()}
        for file in fds.file:
            if file.package != package:
                continue
            for msg in file.message_type:
                if msg.name != message:
                    continue
                numbers = [f.number for f in msg.field]
                if numbers != list(range(FIRST_FIELD_NUMBER, FIRST_FIELD_NUMBER + len(numbers))) or any(
                        f.type not in types or f.label == descriptor_pb2.FieldDescriptorProto.LABEL_REPEATED
                        for f in msg.field):
                    return None
                return cls(full_name, [Field(f.name, types[f.type]) for f in msg.field])
        return None

"""A forward scan of an MCAP file that keeps what precedes damage: for bags whose end is lost.

A bag whose recorder was killed (a robot's power cut, a full disk) ends inside a record and has
no summary or footer; ``rosbags`` (rightly) refuses to open it. :func:`scan` walks the records
from the start instead, as the MCAP specification lays them out (https://mcap.dev/spec: the
magic, then ``opcode u8, length u64, content`` records; schemas, channels and messages either at
the top level or inside zstd- or lz4-compressed chunks), yielding every complete message, and
stops with :class:`ScanTruncated` at the first record that is cut short or does not
decompress. Only the records a reader needs are parsed (Schema 0x03, Channel 0x04, Message 0x05,
Chunk 0x06); the rest are skipped by their length.
"""

from __future__ import annotations

import struct
import sys
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import BinaryIO

__all__ = ["MAGIC", "ScanChannel", "ScanTruncated", "scan"]

MAGIC = b"\x89MCAP0\r\n"
_SCHEMA, _CHANNEL, _MESSAGE, _CHUNK = 0x03, 0x04, 0x05, 0x06


class ScanTruncated(Exception):
    """The file ends, or a record is damaged, at ``offset`` bytes."""

    def __init__(self, offset: int, why: str) -> None:
        super().__init__(f"at byte {offset}: {why}")
        self.offset, self.why = offset, why


@dataclass(frozen=True)
class ScanChannel:
    """A channel: its topic, message type (the schema's name) and message encoding."""

    topic: str
    msgtype: str
    encoding: str


def _decompress(kind: str, data: bytes, size: int) -> bytes:
    if kind == "":
        return data
    if kind == "zstd":
        if sys.version_info >= (3, 14):
            from compression import zstd
        else:
            from backports import zstd
        return bytes(zstd.decompress(data))
    if kind == "lz4":
        from lz4.frame import decompress  # type: ignore[import-untyped]

        return bytes(decompress(data))
    raise ValueError(f"unknown chunk compression {kind!r} (accepted: zstd, lz4, none)")


class _View:
    """Little-endian fields of one record's bytes."""

    def __init__(self, data: bytes) -> None:
        self.data, self.at = data, 0

    def u16(self) -> int:
        (v,) = struct.unpack_from("<H", self.data, self.at)
        self.at += 2
        return int(v)

    def u32(self) -> int:
        (v,) = struct.unpack_from("<I", self.data, self.at)
        self.at += 4
        return int(v)

    def u64(self) -> int:
        (v,) = struct.unpack_from("<Q", self.data, self.at)
        self.at += 8
        return int(v)

    def string(self) -> str:
        n = self.u32()
        s = self.data[self.at : self.at + n]
        if len(s) != n:
            raise struct.error("string past the record's end")
        self.at += n
        return s.decode()

    def rest(self) -> bytes:
        return self.data[self.at :]


def _records(bio: BinaryIO | _View, base: int) -> Iterator[tuple[int, bytes, int]]:
    """(opcode, content, offset) of each record; ScanTruncated on a short one."""
    while True:
        offset = base + (bio.at if isinstance(bio, _View) else bio.tell())
        if isinstance(bio, _View):
            head = bio.data[bio.at : bio.at + 9]
            bio.at += len(head)
        else:
            head = bio.read(9)
        if not head:
            return
        if len(head) < 9:
            raise ScanTruncated(offset, "the file ends inside a record header")
        op, length = struct.unpack("<BQ", head)
        if isinstance(bio, _View):
            content = bio.data[bio.at : bio.at + length]
            bio.at += len(content)
        else:
            content = bio.read(length)
        if len(content) < length:
            raise ScanTruncated(offset, f"the file ends inside a record of {length} bytes")
        yield op, content, offset


def scan(path: Path | str) -> Iterator[tuple[ScanChannel, int, bytes]]:
    """(channel, log time [ns], serialized message) of every complete message, in file order.

    Raises:
        ValueError: the file does not start with the MCAP magic.
        ScanTruncated: after the last complete message, where the damage starts.
    """
    schemas: dict[int, str] = {}
    channels: dict[int, ScanChannel] = {}
    pending: dict[int, tuple[int, str, str]] = {}  # channel id -> (schema id, topic, encoding)

    def handle(op: int, content: bytes, offset: int) -> Iterator[tuple[ScanChannel, int, bytes]]:
        v = _View(content)
        if op == _SCHEMA:
            sid = v.u16()
            schemas[sid] = v.string()
            for cid, (s, topic, enc) in list(pending.items()):
                if s == sid:
                    channels[cid] = ScanChannel(topic, schemas[sid], enc)
                    del pending[cid]
        elif op == _CHANNEL:
            cid, sid = v.u16(), v.u16()
            topic, enc = v.string(), v.string()
            if sid in schemas:
                channels[cid] = ScanChannel(topic, schemas[sid], enc)
            else:
                pending[cid] = (sid, topic, enc)
        elif op == _MESSAGE:
            cid = v.u16()
            v.u32()  # sequence
            log_time = v.u64()
            v.u64()  # publish time
            if cid in channels:
                yield channels[cid], log_time, v.rest()
        elif op == _CHUNK:
            v.u64(), v.u64()  # message start and end time
            size = v.u64()
            v.u32()  # crc
            kind = v.string()
            n = v.u64()
            data = v.rest()[:n]
            if len(data) < n:
                raise ScanTruncated(offset, "a chunk is cut short")
            try:
                records = _decompress(kind, data, size)
            except Exception as exc:
                raise ScanTruncated(offset, f"a chunk does not decompress ({exc})") from None
            for op2, content2, off2 in _records(_View(records), offset):
                yield from handle(op2, content2, off2)

    with Path(path).open("rb") as bio:
        if bio.read(8) != MAGIC:
            raise ValueError(f"{path} does not start with the MCAP magic")
        for op, content, offset in _records(bio, 0):
            try:
                yield from handle(op, content, offset)
            except struct.error as exc:
                raise ScanTruncated(offset, f"a damaged record ({exc})") from None

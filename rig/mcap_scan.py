"""Streaming scan of an MCAP file, finished or not: the records one at a time, never the whole file.

:func:`scan_records` walks the top-level records from the start and stops at the
first truncated one, so an unfinished (crashed) file reads like a finished one up
to its last complete record. A chunk is decompressed (zstd, lz4 or none) and its
CRC checked by :func:`chunk_payload`; :func:`chunk_messages` then walks the
messages inside it with :mod:`struct` only, skipping the channels not asked for
without decoding them. Memory is bounded by the largest record (a chunk of about
one second of data), whatever the size of the file.

The layout of the records is the MCAP specification's (version 0): every record is
``opcode u8, length u64, body``; a Message body is ``channel_id u16, sequence u32,
log_time u64, publish_time u64, data``; a Chunk body is ``message_start_time u64,
message_end_time u64, uncompressed_size u64, uncompressed_crc u32, compression
string, records bytes`` (strings and byte fields prefixed by their u32/u64 length).
"""

from __future__ import annotations

import os
import stat
import struct
import zlib
from dataclasses import dataclass
from typing import BinaryIO, Iterator

__all__ = ["MAGIC", "Op", "RawRecord", "ScanError", "open_regular", "scan_records", "chunk_payload",
           "chunk_messages", "inner_records"]

MAGIC = b"\x89MCAP0\r\n"


class Op:
    """Record opcodes (MCAP specification)."""

    HEADER = 0x01
    FOOTER = 0x02
    SCHEMA = 0x03
    CHANNEL = 0x04
    MESSAGE = 0x05
    CHUNK = 0x06
    ATTACHMENT = 0x09
    METADATA = 0x0C
    DATA_END = 0x0F


class ScanError(ValueError):
    """A record that cannot be decoded (damaged chunk, bad CRC, unknown compression)."""


@dataclass(frozen=True)
class RawRecord:
    """One top-level record: its opcode, where its body starts in the file and how long it is."""

    opcode: int
    offset: int
    length: int

    @property
    def end(self) -> int:
        return self.offset + self.length


_HEAD = struct.Struct("<BQ")
_MSG = struct.Struct("<HIQQ")          # channel_id, sequence, log_time, publish_time (22 bytes)
_CHUNK = struct.Struct("<QQQI")        # message_start, message_end, uncompressed_size, uncompressed_crc
#: Largest decompressed chunk believed [bytes] (the recorder writes chunks of a few MB).
_MAX_CHUNK_BYTES = 1 << 30


def open_regular(path: str | os.PathLike) -> tuple[BinaryIO, int]:
    """Open a regular file for reading: ``(file, size_bytes)``.

    Raises
    ------
    OSError
        Cannot open it.
    ValueError
        Not a regular file (a device such as ``/dev/zero``, a FIFO, a folder): such a "file" has
        no end, so it is refused before a byte is read.
    """
    f = open(path, "rb")  # noqa: SIM115 - handed to the caller, who closes it
    try:
        st = os.fstat(f.fileno())
        if not stat.S_ISREG(st.st_mode):
            raise ValueError("not a regular file")
    except BaseException:
        f.close()
        raise
    return f, int(st.st_size)


def scan_records(f: BinaryIO, size: int, problems: list) -> Iterator[RawRecord]:
    """The complete top-level records after the magic, in file order (``f`` positioned after it).

    Stops at the first record whose length runs past ``size`` (a truncated file), noting it in
    ``problems``; the body of each record is not read (the caller seeks and reads what it needs).
    """
    pos = f.tell()
    while pos + _HEAD.size <= size:
        f.seek(pos)
        head = f.read(_HEAD.size)
        if len(head) < _HEAD.size:
            break
        opcode, length = _HEAD.unpack(head)
        body = pos + _HEAD.size
        if length > size - body:
            problems.append(f"truncated record (opcode 0x{opcode:02x}, {length} bytes) at offset {pos}")
            return
        yield RawRecord(opcode, body, length)
        pos = body + length
    if pos < size:
        problems.append(f"truncated record header at offset {pos}")


def read_body(f: BinaryIO, rec: RawRecord) -> bytes:
    f.seek(rec.offset)
    return f.read(rec.length)


def chunk_payload(body: bytes, validate_crc: bool = True) -> tuple[int, bytes]:
    """``(message_start_time, decompressed records)`` of a Chunk record body.

    Raises
    ------
    ScanError
        A field runs past the record, the compression is unknown, the decompressed size or the
        CRC does not match.
    """
    try:
        start, _end, usize, crc = _CHUNK.unpack_from(body, 0)
        (clen,) = struct.unpack_from("<I", body, _CHUNK.size)
        p = _CHUNK.size + 4
        compression = body[p:p + clen].decode("ascii")
        p += clen
        (rlen,) = struct.unpack_from("<Q", body, p)
        p += 8
    except (struct.error, UnicodeDecodeError) as err:
        raise ScanError(f"chunk header unreadable: {err}") from err
    data = body[p:p + rlen]
    if len(data) != rlen:
        raise ScanError("chunk records run past the record")
    if usize > min(_MAX_CHUNK_BYTES, 1024 * rlen + (1 << 20)):      # a damaged size field, not data
        raise ScanError(f"chunk claims {usize} bytes uncompressed from {rlen}")
    out = _decompress(compression, data, usize)
    if len(out) != usize:
        raise ScanError(f"chunk decompressed to {len(out)} bytes, expected {usize}")
    if validate_crc and crc != 0 and zlib.crc32(out) != crc:
        raise ScanError(f"chunk CRC mismatch (expected {crc:#010x}, got {zlib.crc32(out):#010x})")
    return start, out


def _decompress(compression: str, data: bytes, usize: int) -> bytes:
    if compression == "":
        return bytes(data)
    try:
        if compression == "zstd":
            import zstandard

            return zstandard.ZstdDecompressor().decompress(data, max_output_size=usize)
        if compression == "lz4":
            import lz4.frame

            return lz4.frame.decompress(data)
    except ImportError as err:  # pragma: no cover - both ship with the mcap package's dependencies
        raise ScanError(f"no decompressor for '{compression}': {err}") from err
    except Exception as err:  # noqa: BLE001 - zstd/lz4 raise their own error types on corrupt frames
        raise ScanError(f"{compression} decompression failed: {type(err).__name__}: {err}") from err
    raise ScanError(f"unknown chunk compression '{compression}'")


def inner_records(buf: bytes) -> Iterator[tuple[int, int, int]]:
    """``(opcode, start, end)`` of every record inside a decompressed chunk."""
    n, pos = len(buf), 0
    while pos + _HEAD.size <= n:
        op, ln = _HEAD.unpack_from(buf, pos)
        start = pos + _HEAD.size
        end = start + ln
        if end > n:
            raise ScanError(f"record inside a chunk runs past it (opcode 0x{op:02x})")
        yield op, start, end
        pos = end


def message_fields(buf: bytes, start: int, end: int) -> tuple[int, int, int, int, bytes]:
    """``(channel_id, sequence, log_time, publish_time, data)`` of a Message record body."""
    if end - start < _MSG.size:
        raise ScanError("message record too short")
    cid, seq, lt, pt = _MSG.unpack_from(buf, start)
    return cid, seq, lt, pt, buf[start + _MSG.size:end]


def chunk_messages(buf: bytes, wanted: frozenset | None) -> Iterator[tuple[int, int, int, int, bytes]]:
    """The messages of a decompressed chunk on the channels ``wanted`` (all with None), in order."""
    n, pos = len(buf), 0
    head, msg = _HEAD.unpack_from, _MSG.unpack_from
    while pos + 9 <= n:
        op, ln = head(buf, pos)
        start = pos + 9
        pos = start + ln
        if op != Op.MESSAGE or pos > n or ln < 22:
            continue
        cid, seq, lt, pt = msg(buf, start)
        if wanted is None or cid in wanted:
            yield cid, seq, lt, pt, buf[start + 22:pos]

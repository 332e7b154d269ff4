"""MCAP recording of a run: one file, JSON-schema channels, crash-safe; and its reader.

Writing (:class:`Recorder`)
    Every sample channel of the acquisition bus becomes an MCAP channel with a
    JSON schema (``jsonschema`` / ``json`` encoding, so Foxglove opens and plots
    it): ``accel`` -> ``/accel`` with arrays ``t_ns``, ``seq`` and one array per
    value name (one message per driver batch: device timestamps and sample
    counters kept); ``tach.rpm`` -> ``/tach/rpm`` with ``t_ns``, ``seq``,
    ``rpm``. Procedure states, events, windows and identification results go on
    ``/procedure/...`` channels; the resolved rig, the plan, the prediction and
    the software version are attachments and metadata.

Crash safety
    The ``mcap`` writer keeps its open chunk in memory until it is finalised.
    The recorder finalises the chunk and flushes the file (``Writer.flush``)
    whenever the open chunk holds ``chunk_period_s`` (1 s) of data, and on
    :meth:`Recorder.tick` when a chunk has been open for that long on the
    run's clock, so a killed process loses at most about one second. Only
    whole records are ever behind the last flush: the file of a killed run is
    a valid MCAP prefix without summary.

Reading (:class:`RecordingReader`, :func:`read_channels`, :func:`recover`)
    The reader does not need the summary or the index: it walks the records
    from the start, keeps every complete one, validates every chunk's CRC,
    and stops at the first truncated record. So it reads a finished file and an
    unfinished (crashed) file the same way; :func:`recover` rewrites what it
    found as a complete, indexed MCAP (``whirl recover``).
"""

from __future__ import annotations

import io
import json
import os
import struct
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterable, Iterator

import numpy as np

from ..base.clock import NS_PER_S
from ..base.errors import RigError
from ..base.bus import PROCEDURE_TOPICS
from ..base.samples import Sample, SampleBatch

__all__ = [
    "Recorder", "RecordingReader", "RecoveryReport", "StepWindow", "read_channels", "read_steps", "recover",
    "topic_for", "RecordingError", "TUNNEL_OFF_M_S", "ROTOR_STILL_RPM",
]

#: Below this measured tunnel speed a step counts as "tunnel off" [m/s] (ground test).
TUNNEL_OFF_M_S = 1.0
#: Below this rotor speed the rotor counts as still [rpm] (no whirl, no aerodynamics).
ROTOR_STILL_RPM = 1.0

MAGIC = b"\x89MCAP0\r\n"

class RecordingError(RigError):
    """A recording cannot be written or read (names the file and what is wrong)."""

    def __init__(self, path: str | os.PathLike, message: str):
        self.path = str(path)
        super().__init__(f"recording '{self.path}': {message}")


def topic_for(channel: str) -> str:
    """MCAP topic of a bus channel: ``tach.rpm`` -> ``/tach/rpm``."""
    return "/" + channel.strip("/").replace(".", "/")


def _batch_schema(channel: str, names: tuple) -> dict:
    props: dict[str, Any] = {
        "t_ns": {"type": "array", "items": {"type": "integer"}, "description": "device timestamps [ns]"},
        "seq": {"type": "array", "items": {"type": "integer"}, "description": "device sample counter"},
    }
    for n in names:
        props[n] = {"type": "array", "items": {"type": "number"}}
    return {"title": f"whirlrig.{channel}", "type": "object", "properties": props,
            "required": ["t_ns", "seq", *names]}


def _sample_schema(channel: str, names: tuple) -> dict:
    props: dict[str, Any] = {"t_ns": {"type": "integer", "description": "device timestamp [ns]"},
                             "seq": {"type": "integer"}}
    for n in names:
        props[n] = {"type": ["number", "boolean", "null"]}
    return {"title": f"whirlrig.{channel}", "type": "object", "properties": props, "required": ["t_ns", "seq"]}


def _json_default(o):
    if isinstance(o, np.generic):
        return o.item()
    if isinstance(o, np.ndarray):
        return o.tolist()
    if hasattr(o, "to_json"):
        return o.to_json()
    if isinstance(o, (set, frozenset, tuple)):
        return list(o)
    return str(o)


def _dumps(obj) -> bytes:
    return json.dumps(obj, default=_json_default, allow_nan=True, separators=(",", ":")).encode()


class Recorder:
    """Write one run to an MCAP file (a bus consumer: ``bus.subscribe(recorder, name="recorder")``).

    Parameters
    ----------
    path : str or Path
        Output file (parent folders are created).
    fields : callable, optional
        ``fields(channel, n) -> names`` for :class:`Sample` channels (the bus's ``fields``).
    chunk_period_s : float
        Finalise the open chunk and flush the file once it holds this much data [s].
    chunk_size : int
        Upper bound of a chunk [bytes] (the writer also finalises on size).
    compression : "zstd" | "lz4" | "none"
    fsync : bool
        Also ``os.fsync`` at every flush (survives power loss; slower).
    """

    def __init__(self, path: str | os.PathLike, *, fields=None, chunk_period_s: float = 1.0,
                 chunk_size: int = 4 * 1024 * 1024, compression: str = "zstd", fsync: bool = False,
                 profile: str = "", library: str = "whirl-rig"):
        from mcap.writer import CompressionType, Writer

        if not chunk_period_s > 0:
            raise ValueError(f"chunk_period_s must be positive, got {chunk_period_s}")
        comp = {"zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4, "none": CompressionType.NONE}.get(compression)
        if comp is None:
            raise ValueError(f"compression must be 'zstd', 'lz4' or 'none', got {compression!r}")
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        try:
            self._file = open(self.path, "wb")  # noqa: SIM115 - closed in close()
        except OSError as err:
            raise RecordingError(self.path, f"cannot create: {err.strerror}") from err
        self._writer = Writer(self._file, chunk_size=chunk_size, compression=comp)
        self._writer.start(profile=profile, library=library)
        self._fields = fields
        self._period_ns = int(round(chunk_period_s * NS_PER_S))
        self._fsync = bool(fsync)
        self._schemas: dict[str, int] = {}
        self._channels: dict[str, int] = {}
        self._chunk_t0: int | None = None       # log time of the first message of the open chunk
        self._latest_ns = 0
        self._open = True
        self.messages = 0
        self.samples = 0
        self.flushes = 0
        self._file.flush()

    def set_fields(self, fields) -> None:
        """Set ``fields(channel, n) -> names`` for Sample channels (unless one was given)."""
        if self._fields is None:
            self._fields = fields

    # -- context manager / lifecycle ---------------------------------------------------
    def __enter__(self) -> "Recorder":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    @property
    def is_open(self) -> bool:
        return self._open

    def close(self) -> None:
        """Finish the file (summary and indexes). Safe to call twice."""
        if not self._open:
            return
        self._open = False
        try:
            self._writer.finish()
            self._file.flush()
            if self._fsync:
                os.fsync(self._file.fileno())
        finally:
            self._file.close()

    def __del__(self):  # pragma: no cover - warning path
        if getattr(self, "_open", False):
            warnings.warn(f"recording {self.path} was not closed; call Recorder.close()", ResourceWarning, stacklevel=1)

    # -- channels ------------------------------------------------------------------------
    def _channel(self, topic: str, schema: dict, metadata: dict | None = None) -> int:
        cid = self._channels.get(topic)
        if cid is not None:
            return cid
        sid = self._writer.register_schema(name=schema.get("title", topic), encoding="jsonschema",
                                           data=json.dumps(schema).encode())
        cid = self._writer.register_channel(topic=topic, message_encoding="json", schema_id=sid,
                                            metadata={k: str(v) for k, v in (metadata or {}).items()})
        self._schemas[topic] = sid
        self._channels[topic] = cid
        return cid

    def _check_open(self) -> None:
        if not self._open:
            raise RecordingError(self.path, "already closed")

    def _add(self, cid: int, log_ns: int, data: bytes, publish_ns: int | None = None, seq: int = 0) -> None:
        log_ns = max(int(log_ns), 0)
        self._writer.add_message(channel_id=cid, log_time=log_ns, data=data,
                                 publish_time=max(int(publish_ns if publish_ns is not None else log_ns), 0),
                                 sequence=int(seq) & 0xFFFFFFFF)
        self.messages += 1
        self._latest_ns = max(self._latest_ns, log_ns)
        if self._chunk_t0 is None:
            self._chunk_t0 = log_ns
        elif self._latest_ns - self._chunk_t0 >= self._period_ns:
            self.flush()

    def flush(self) -> None:
        """Finalise the open chunk and push everything to the OS (and the disk with ``fsync``)."""
        self._check_open()
        self._writer.flush()
        if self._fsync:
            os.fsync(self._file.fileno())
        self._chunk_t0 = None
        self.flushes += 1

    def tick(self, now_ns: int) -> None:
        """Flush when the open chunk has been open for ``chunk_period_s`` on the run's clock."""
        if self._open and self._chunk_t0 is not None and int(now_ns) - self._chunk_t0 >= self._period_ns:
            self.flush()

    # -- samples (bus consumer) ------------------------------------------------------------
    def __call__(self, item: Sample | SampleBatch) -> None:
        self.write_item(item)

    def write_item(self, item: Sample | SampleBatch) -> None:
        self._check_open()
        topic = topic_for(item.channel)
        if isinstance(item, SampleBatch):
            if len(item) == 0:
                return
            k = np.asarray(item.values).reshape(len(item), -1).shape[1]
            names = tuple(item.names) or tuple(f"value_{i}" for i in range(k))
            cid = self._channel(topic, _batch_schema(item.channel, names), {"kind": "batch", "fields": ",".join(names)})
            t = np.asarray(item.t_ns, dtype=np.int64)
            v = np.asarray(item.values, dtype=float).reshape(len(t), -1)
            msg = {"t_ns": t.tolist(), "seq": np.asarray(item.seq, dtype=np.int64).tolist()}
            for j, n in enumerate(names):
                msg[n] = v[:, j].tolist()
            self._add(cid, int(t[0]), _dumps(msg), int(t[-1]), int(np.asarray(item.seq)[0]))
            self.samples += len(t)
        else:
            vals = tuple(item.values)
            names = self._fields(item.channel, len(vals)) if self._fields else (
                ("value",) if len(vals) == 1 else tuple(f"value_{i}" for i in range(len(vals))))
            cid = self._channel(topic, _sample_schema(item.channel, names), {"kind": "sample", "fields": ",".join(names)})
            msg = {"t_ns": int(item.t_ns), "seq": int(item.seq)}
            msg.update(zip(names, vals))
            self._add(cid, int(item.t_ns), _dumps(msg), seq=int(item.seq))
            self.samples += 1

    # -- procedure messages, metadata, attachments --------------------------------------------
    def write_json(self, topic: str, t_ns: int, obj: dict, schema: dict | None = None) -> None:
        """Write one JSON message on ``topic`` (a permissive object schema unless one is given)."""
        self._check_open()
        sch = schema or {"title": "whirlrig" + topic.replace("/", "."), "type": "object"}
        cid = self._channel(topic, sch, {"kind": "json"})
        self._add(cid, int(t_ns), _dumps(obj))

    def add_metadata(self, name: str, data: dict) -> None:
        self._check_open()
        self._writer.add_metadata(name, {str(k): (v if isinstance(v, str) else json.dumps(v, default=_json_default))
                                         for k, v in data.items()})

    def add_attachment(self, name: str, data: bytes | str, media_type: str = "application/octet-stream",
                       t_ns: int = 0) -> None:
        self._check_open()
        if isinstance(data, str):
            data = data.encode()
        self._writer.add_attachment(create_time=max(int(t_ns), 0), log_time=max(int(t_ns), 0), name=name,
                                    media_type=media_type, data=bytes(data))


# ====================================================================================== reading

@dataclass
class RecoveryReport:
    """What a scan of a recording found."""

    path: str
    complete: bool = False          # footer found: the writer finished the file
    records: int = 0
    chunks: int = 0
    bad_chunks: int = 0             # chunks whose CRC or decompression failed (skipped)
    messages: int = 0
    orphan_messages: int = 0        # messages of a channel never defined (skipped)
    file_bytes: int = 0
    used_bytes: int = 0             # up to the end of the last complete record
    problems: list = field(default_factory=list)

    @property
    def truncated_bytes(self) -> int:
        return self.file_bytes - self.used_bytes

    def to_json(self) -> dict:
        return {k: getattr(self, k) for k in ("path", "complete", "records", "chunks", "bad_chunks", "messages",
                                                "orphan_messages", "file_bytes", "used_bytes", "problems")} | {
            "truncated_bytes": self.truncated_bytes}


@dataclass(frozen=True)
class StepWindow:
    """One acquisition window of the procedure (from ``/procedure/windows``)."""

    request_id: int
    step_index: int
    v_set_m_s: float
    t0_s: float
    t1_s: float


def _record_errors() -> tuple:
    from mcap.exceptions import McapError
    from mcap.stream_reader import CRCValidationError

    errs = [McapError, CRCValidationError, struct.error, ValueError, UnicodeDecodeError, EOFError, KeyError]
    try:
        import zstandard

        errs.append(zstandard.ZstdError)
    except ImportError:  # pragma: no cover - zstandard ships with mcap's extras
        pass
    errs.append(RuntimeError)          # lz4.frame raises RuntimeError on corrupt frames
    return tuple(errs)


_RECORD_ERRORS = _record_errors()


@dataclass
class _Msg:
    channel_id: int
    log_time: int
    publish_time: int
    sequence: int
    data: bytes


class RecordingReader:
    """Every complete record of an MCAP file, finished or not.

    Attributes
    ----------
    report : RecoveryReport
    schemas : dict[int, mcap.records.Schema]
    channels : dict[int, mcap.records.Channel]
    metadata : dict[str, dict[str, str]]
    attachments : dict[str, (media_type, bytes)]
    """

    def __init__(self, path: str | os.PathLike):
        self.path = Path(path)
        self.report = RecoveryReport(str(self.path))
        self.schemas: dict = {}
        self.channels: dict = {}
        self.metadata: dict[str, dict] = {}
        self.attachments: dict[str, tuple] = {}
        self._messages: list[_Msg] = []
        self._decoded: dict[str, list] = {}
        self._scan()

    # -- the scan ------------------------------------------------------------------------
    def _scan(self) -> None:
        from mcap.data_stream import ReadDataStream
        from mcap.opcode import Opcode
        from mcap.records import (Attachment, Channel, Chunk, DataEnd, Footer, Message, Metadata, Schema)
        from mcap.stream_reader import breakup_chunk

        try:
            raw = self.path.read_bytes()
        except OSError as err:
            raise RecordingError(self.path, f"cannot read: {err.strerror}") from err
        rep = self.report
        rep.file_bytes = len(raw)
        if raw[:8] != MAGIC:
            raise RecordingError(self.path, "not an MCAP file (bad magic)")
        pos = 8
        rep.used_bytes = 8
        readers = {Opcode.SCHEMA: Schema, Opcode.CHANNEL: Channel, Opcode.METADATA: Metadata,
                   Opcode.ATTACHMENT: Attachment, Opcode.CHUNK: Chunk, Opcode.DATA_END: DataEnd,
                   Opcode.FOOTER: Footer}
        in_summary = False
        while pos + 9 <= len(raw):
            opcode, length = struct.unpack_from("<BQ", raw, pos)
            end = pos + 9 + length
            if end > len(raw):
                rep.problems.append(f"truncated record (opcode 0x{opcode:02x}, {length} bytes) at offset {pos}")
                break
            body = raw[pos + 9:end]
            pos = end
            rep.records += 1
            rep.used_bytes = end
            if opcode == Opcode.FOOTER:
                rep.complete = raw[end:end + 8] == MAGIC
                rep.used_bytes = min(end + 8, len(raw)) if rep.complete else end
                break
            if opcode == Opcode.DATA_END:
                in_summary = True          # the summary repeats schemas and channels: nothing new there
                continue
            if in_summary:
                continue
            if opcode == Opcode.MESSAGE:
                m = Message.read(ReadDataStream(io.BytesIO(body)), length)
                self._add_message(m)
                continue
            cls = readers.get(opcode)
            if cls is None:
                continue                   # indexes, statistics, header: not needed to read the data
            try:
                rec = cls.read(ReadDataStream(io.BytesIO(body)))
            except _RECORD_ERRORS as err:
                rep.problems.append(f"unreadable record (opcode 0x{opcode:02x}) at offset {end - length - 9}: "
                                    f"{type(err).__name__}: {err}")
                continue
            if isinstance(rec, Chunk):
                rep.chunks += 1
                try:
                    inner = breakup_chunk(rec, validate_crc=True)
                except _RECORD_ERRORS as err:          # CRC, zstd or lz4 errors of a damaged chunk
                    rep.bad_chunks += 1
                    rep.problems.append(f"chunk at {rec.message_start_time} ns skipped: {type(err).__name__}: {err}")
                    continue
                for r in inner:
                    self._add_record(r)
            else:
                self._add_record(rec)
        if not rep.complete:
            rep.problems.append("no footer: the file was not finished (recovered every complete record)")

    def _add_record(self, rec) -> None:
        from mcap.records import Attachment, Channel, Message, Metadata, Schema

        if isinstance(rec, Schema):
            self.schemas[rec.id] = rec
        elif isinstance(rec, Channel):
            self.channels[rec.id] = rec
        elif isinstance(rec, Message):
            self._add_message(rec)
        elif isinstance(rec, Metadata):
            self.metadata[rec.name] = dict(rec.metadata)
        elif isinstance(rec, Attachment):
            self.attachments[rec.name] = (rec.media_type, bytes(rec.data))

    def _add_message(self, m) -> None:
        if m.channel_id not in self.channels:
            self.report.orphan_messages += 1
            return
        self._messages.append(_Msg(m.channel_id, m.log_time, m.publish_time, m.sequence, bytes(m.data)))
        self.report.messages += 1

    # -- access ----------------------------------------------------------------------------
    @property
    def complete(self) -> bool:
        return self.report.complete

    def topics(self) -> list[str]:
        return sorted({c.topic for c in self.channels.values()})

    def channel_fields(self, topic: str) -> tuple:
        """Value names of a sample topic (from the channel metadata)."""
        for c in self.channels.values():
            if c.topic == topic:
                f = c.metadata.get("fields", "")
                return tuple(x for x in f.split(",") if x)
        return ()

    def topic_kind(self, topic: str) -> str:
        for c in self.channels.values():
            if c.topic == topic:
                return c.metadata.get("kind", "json")
        return ""

    def raw_messages(self, topics: Iterable[str] | None = None) -> Iterator[tuple]:
        """``(topic, log_time_ns, data_bytes)`` in file order."""
        wanted = None if topics is None else set(topics)
        for m in self._messages:
            t = self.channels[m.channel_id].topic
            if wanted is None or t in wanted:
                yield t, m.log_time, m.data

    def messages(self, topic: str) -> list[dict]:
        """Decoded JSON messages of ``topic`` in file order."""
        if topic not in self._decoded:
            self._decoded[topic] = [json.loads(d) for _, _, d in self.raw_messages([topic])]
        return self._decoded[topic]

    def attachment_text(self, name: str) -> str | None:
        a = self.attachments.get(name)
        return None if a is None else a[1].decode("utf-8", errors="replace")

    def events(self) -> list[dict]:
        return self.messages(PROCEDURE_TOPICS["events"])

    def steps(self) -> list[StepWindow]:
        return [StepWindow(int(m["request_id"]), int(m["step_index"]), float(m["v_set_m_s"]),
                           m["t0_ns"] / NS_PER_S, m["t1_ns"] / NS_PER_S)
                for m in self.messages(PROCEDURE_TOPICS["windows"])]

    def assessments(self) -> list[dict]:
        return self.messages(PROCEDURE_TOPICS["assessment"])

    def batch(self, topic: str) -> tuple[np.ndarray, dict]:
        """All samples of a batch or sample topic: ``(t_ns, {field: ndarray})`` in time order."""
        msgs = self.messages(topic)
        names = self.channel_fields(topic)
        if not msgs:
            return np.zeros(0, dtype=np.int64), {n: np.zeros(0) for n in names}
        if self.topic_kind(topic) == "batch":
            t = np.concatenate([np.asarray(m["t_ns"], dtype=np.int64) for m in msgs])
            cols = {n: np.concatenate([np.asarray(m[n], dtype=float) for m in msgs]) for n in names}
            cols["seq"] = np.concatenate([np.asarray(m["seq"], dtype=np.int64) for m in msgs])
        else:
            t = np.array([m["t_ns"] for m in msgs], dtype=np.int64)
            cols = {n: np.array([np.nan if m.get(n) is None else float(m.get(n)) for m in msgs]) for n in names}
            cols["seq"] = np.array([m.get("seq", 0) for m in msgs], dtype=np.int64)
        order = np.argsort(t, kind="stable")
        return t[order], {k: v[order] for k, v in cols.items()}


def _resolve(reader: RecordingReader, name: str) -> tuple[str, str]:
    """(topic, field) of a channel name: ``field``, ``topic.field``/``topic/field``, or a field prefix."""
    sample_topics = [t for t in reader.topics() if reader.topic_kind(t) in ("batch", "sample")]
    norm = name.strip().lstrip("/")
    for sep in ("/", "."):
        if sep in norm:
            head, _, fld = norm.rpartition(sep)
            topic = topic_for(head)
            if topic in sample_topics and fld in reader.channel_fields(topic):
                return topic, fld
    exact = [(t, f) for t in sample_topics for f in reader.channel_fields(t) if f == norm]
    if len(exact) == 1:
        return exact[0]
    if not exact:      # "rpm" names the single value of topic /tach/rpm
        exact = [(t, reader.channel_fields(t)[0]) for t in sample_topics
                 if t.rsplit("/", 1)[-1] == norm and len(reader.channel_fields(t)) == 1]
    prefix = [(t, f) for t in sample_topics for f in reader.channel_fields(t) if f.startswith(norm + "_")]
    # prefer batch (raw, high-rate) topics for a short name such as "pitch"
    batch = [p for p in (exact or prefix) if reader.topic_kind(p[0]) == "batch"]
    cands = batch if len(batch) == 1 else (exact or prefix)
    if len(cands) == 1:
        return cands[0]
    avail = ", ".join(f"{t}.{f}" for t in sample_topics for f in reader.channel_fields(t))
    what = "ambiguous" if cands else "not found"
    raise RecordingError(reader.path, f"channel '{name}' {what}; available: {avail}")


def read_steps(path: str | os.PathLike) -> list[StepWindow]:
    """The acquisition windows of the procedure's steps in a recording."""
    return RecordingReader(path).steps()


def read_channels(path: str | os.PathLike | RecordingReader, channels: Iterable[str], step: int | None = None,
                  window: tuple | None = None) -> tuple[np.ndarray, dict]:
    """Read sample channels of a recording (finished or crashed) as arrays.

    Parameters
    ----------
    path : path or RecordingReader
    channels : iterable of str
        Value names: ``"pitch_acc_rad_s2"``, a unique prefix such as ``"pitch"``, or
        ``"accel.pitch_acc_rad_s2"`` / ``"/tach/rpm.rpm"`` to name the topic too.
    step : int, optional
        Only the acquisition window of step ``step`` (its last window if the step was held).
    window : (t0_s, t1_s), optional
        Only ``t0_s <= t < t1_s`` [s, recording time base]; intersected with the step window.

    Returns
    -------
    t_s : ndarray (n,)
        Time [s] of the first channel's samples (device time base).
    values : dict[str, ndarray (n,)]
        One array per requested name. Channels of another topic are interpolated
        linearly onto ``t_s``.
    """
    reader = path if isinstance(path, RecordingReader) else RecordingReader(path)
    names = list(channels)
    if not names:
        raise ValueError("channels must name at least one channel")
    resolved = [_resolve(reader, n) for n in names]
    lo, hi = -np.inf, np.inf
    if step is not None:
        wins = [w for w in reader.steps() if w.step_index == int(step)]
        if not wins:
            have = sorted({w.step_index for w in reader.steps()})
            raise RecordingError(reader.path, f"no acquisition window for step {step} (steps recorded: {have})")
        lo, hi = wins[-1].t0_s, wins[-1].t1_s
    if window is not None:
        lo, hi = max(lo, float(window[0])), min(hi, float(window[1]))
    t0_ns, cols0 = reader.batch(resolved[0][0])
    t_s = t0_ns / NS_PER_S
    m = (t_s >= lo) & (t_s < hi)
    t_out = t_s[m]
    out: dict[str, np.ndarray] = {}
    for name, (topic, fld) in zip(names, resolved):
        if topic == resolved[0][0]:
            out[name] = cols0[fld][m]
        else:
            tt, cc = reader.batch(topic)
            out[name] = np.interp(t_out, tt / NS_PER_S, cc[fld]) if tt.size else np.full(t_out.shape, np.nan)
    return t_out, out


def recover(path_in: str | os.PathLike, path_out: str | os.PathLike) -> RecoveryReport:
    """Rewrite every complete record of ``path_in`` (finished or crashed) as a complete, indexed MCAP."""
    from mcap.writer import CompressionType, Writer

    path_in, path_out = Path(path_in), Path(path_out)
    if path_in.resolve() == path_out.resolve():
        raise RecordingError(path_out, "the output must be a different file from the input")
    reader = RecordingReader(path_in)
    path_out.parent.mkdir(parents=True, exist_ok=True)
    with open(path_out, "wb") as f:
        w = Writer(f, compression=CompressionType.ZSTD)
        w.start(library="whirl-rig recover")
        sid_map, cid_map = {}, {}
        for sid, s in sorted(reader.schemas.items()):
            sid_map[sid] = w.register_schema(s.name, s.encoding, s.data)
        for cid, c in sorted(reader.channels.items()):
            cid_map[cid] = w.register_channel(c.topic, c.message_encoding, sid_map.get(c.schema_id, 0), dict(c.metadata))
        for m in reader._messages:
            w.add_message(cid_map[m.channel_id], m.log_time, m.data, m.publish_time, m.sequence)
        for name, md in reader.metadata.items():
            w.add_metadata(name, md)
        for name, (media, data) in reader.attachments.items():
            w.add_attachment(0, 0, name, media, data)
        w.add_metadata("recovery", {"source": str(path_in), "source_complete": str(reader.report.complete).lower(),
                                    "messages": str(reader.report.messages),
                                    "truncated_bytes": str(reader.report.truncated_bytes)})
        w.finish()
    return reader.report

"""MCAP recording of a run: one file that Foxglove opens natively, crash-safe; and its streaming reader.

Channels (JSON schema, JSON messages)
    ========================  =============================================================  ==========
    topic                     what                                                           for
    ========================  =============================================================  ==========
    ``/accel``, ``/tach/rpm``  one message per driver batch: arrays ``t_ns``, ``seq`` and one  analysis
                              array per value (full float64 precision)                        (batched)
    ``/plot/accel``,          one message per sample: ``t_ns`` and one number per value (6     Foxglove's
    ``/plot/tach/rpm``        significant digits), log time = the sample's time, MCAP         Plot panel
                              sequence = the device sample counter
    ``/tunnel``,              one message per sample (these devices report one at a time)     both
    ``/pwm/status``,
    ``/pwm/command``
    ``/procedure/log``        every event as a ``foxglove.Log`` message (the well-known       Log panel
                              schema, ``rig/schemas/foxglove.Log.json``), level = the
                              event's :class:`~whirlrig.procedures.events.EventLevel`
    ``/procedure/events``     every event with its machine-readable data                     analysis
    ``/procedure/state``,     state changes, acquisition windows, step assessments           both
    ``/procedure/windows``,
    ``/procedure/assessment``
    ========================  =============================================================  ==========

    The resolved rig, the plan, the prediction and the software version are
    attachments and metadata.

Time
    ``log_time`` is Unix-epoch nanoseconds: the run clock's time plus the clock's
    epoch (:meth:`~whirlrig.base.clock.MonotonicClock.epoch_ns`: the host's
    calendar clock at the start of a real run; the fixed 2025-01-01T00:00:00Z of
    :data:`~whirlrig.base.clock.SIM_EPOCH_NS` for a simulated one), so recordings
    of two runs or two machines line up. The epoch is stored in the metadata
    record ``clock``; every sample keeps its own device time in ``t_ns``, and the
    reader gives times back on the run's clock.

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
    from the start (:mod:`whirlrig.rig.mcap_scan`), keeps every complete one,
    validates every chunk's CRC, and stops at the first truncated record. So it
    reads a finished file and an unfinished (crashed) file the same way. It
    streams: the first scan keeps the channels, metadata, attachments and the
    small procedure topics; sample topics are read from the file when asked
    for, one chunk at a time. :func:`recover` rewrites what it finds as a
    complete, indexed MCAP (``whirl recover``).
"""

from __future__ import annotations

import json
import math
import os
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterable, Iterator

import numpy as np

from ..base.bus import PROCEDURE_TOPICS
from ..base.clock import NS_PER_S, SIM_EPOCH_NS
from ..base.errors import RigError
from ..base.samples import Sample, SampleBatch
from ..procedures.events import EventLevel
from . import mcap_scan as ms

__all__ = [
    "Recorder", "RecordingReader", "RecoveryReport", "StepWindow", "read_channels", "read_steps", "recover",
    "topic_for", "plot_topic_for", "RecordingError", "TUNNEL_OFF_M_S", "ROTOR_STILL_RPM", "LOG_TOPIC",
    "foxglove_log_schema",
]

#: Below this measured tunnel speed a step counts as "tunnel off" [m/s] (ground test).
TUNNEL_OFF_M_S = 1.0
#: Below this rotor speed the rotor counts as still [rpm] (no whirl, no aerodynamics).
ROTOR_STILL_RPM = 1.0

#: The foxglove.Log channel of the procedure's events (and, later, the operator's notes).
LOG_TOPIC = "/procedure/log"
#: Significant digits of the per-sample (Plot) channels; the batched channels keep float64.
PLOT_DIGITS = 6

MAGIC = ms.MAGIC
_SCHEMA_DIR = Path(__file__).resolve().parent / "schemas"


class RecordingError(RigError):
    """A recording cannot be written or read (names the file and what is wrong)."""

    def __init__(self, path: str | os.PathLike, message: str):
        self.path = str(path)
        super().__init__(f"recording '{self.path}': {message}")


def topic_for(channel: str) -> str:
    """MCAP topic of a bus channel: ``tach.rpm`` -> ``/tach/rpm``."""
    return "/" + channel.strip("/").replace(".", "/")


def plot_topic_for(channel: str) -> str:
    """Per-sample (Plot) topic of a batch channel: ``accel`` -> ``/plot/accel``."""
    return "/plot" + topic_for(channel)


def foxglove_log_schema() -> bytes:
    """Foxglove's well-known ``foxglove.Log`` JSON schema, as published (``rig/schemas``)."""
    return (_SCHEMA_DIR / "foxglove.Log.json").read_bytes()


# ====================================================================================== schemas

def _batch_schema(channel: str, names: tuple) -> dict:
    props: dict[str, Any] = {
        "t_ns": {"type": "array", "items": {"type": "integer"}, "description": "device timestamps [ns]"},
        "seq": {"type": "array", "items": {"type": "integer"}, "description": "device sample counter"},
    }
    for n in names:
        props[n] = {"type": "array", "items": {"type": "number"}}
    return {"title": f"whirlrig.{channel}", "type": "object", "properties": props,
            "required": ["t_ns", "seq", *names]}


def _plot_schema(channel: str, names: tuple) -> dict:
    props: dict[str, Any] = {"t_ns": {"type": "integer", "description": "device timestamp [ns] (the run clock)"}}
    for n in names:
        props[n] = {"type": ["number", "null"], "description": f"{PLOT_DIGITS} significant digits"}
    return {"title": f"whirlrig.plot.{channel}",
            "description": "one sample of a batched channel, for plotting (the device sample counter is the "
                           "message's MCAP sequence number)",
            "type": "object", "properties": props, "required": ["t_ns", *names]}


def _sample_schema(channel: str, names: tuple) -> dict:
    props: dict[str, Any] = {"t_ns": {"type": "integer", "description": "device timestamp [ns]"},
                             "seq": {"type": "integer"}}
    for n in names:
        props[n] = {"type": ["number", "boolean", "null"]}
    return {"title": f"whirlrig.{channel}", "type": "object", "properties": props, "required": ["t_ns", "seq"]}


_EVENT_SCHEMA = {
    "title": "whirlrig.procedure.Event", "type": "object",
    "properties": {
        "t_ns": {"type": "integer", "description": "run clock [ns]"},
        "kind": {"type": "string"}, "state": {"type": "string"},
        "step": {"type": "integer", "description": "index into the plan's steps (0-based, -1 before the first); "
                                                   "a person reads step number step + 1"},
        "message": {"type": "string"}, "data": {"type": "object"},
        "level": {"type": "string", "enum": [lv.name for lv in EventLevel]},
    },
    "required": ["t_ns", "kind", "state", "step", "message", "level"],
}

_WINDOW_SCHEMA = {
    "title": "whirlrig.procedure.windows", "type": "object",
    "properties": {"request_id": {"type": "integer"}, "step_index": {"type": "integer", "description": "0-based"},
                   "v_set_m_s": {"type": "number"}, "t0_ns": {"type": "integer"}, "t1_ns": {"type": "integer"}},
    "required": ["request_id", "step_index", "v_set_m_s", "t0_ns", "t1_ns"],
}

_KNOWN_SCHEMAS = {PROCEDURE_TOPICS["events"]: _EVENT_SCHEMA, PROCEDURE_TOPICS["windows"]: _WINDOW_SCHEMA}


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


def _log_level(level) -> int:
    """foxglove.Log level number of an event's level (a name, a number or an EventLevel)."""
    if isinstance(level, str):
        return int(EventLevel[level]) if level in EventLevel.__members__ else int(EventLevel.UNKNOWN)
    try:
        return int(EventLevel(int(level)))
    except (TypeError, ValueError):
        return int(EventLevel.UNKNOWN)


# ====================================================================================== writing

class Recorder:
    """Write one run to an MCAP file (a bus consumer: ``bus.subscribe(recorder, name="recorder")``).

    Parameters
    ----------
    path : str or Path
        Output file (parent folders are created).
    fields : callable, optional
        ``fields(channel, n) -> names`` for :class:`Sample` channels (the bus's ``fields``).
    clock : Clock, optional
        The run's clock: its ``epoch_ns()`` dates the log times (Unix-epoch ns). Default: the
        fixed simulation epoch (a simulated run, a test).
    epoch_ns : int, optional
        The Unix time of the run clock's zero [ns], overriding ``clock``.
    plot_channels : bool
        Also write every sample of a batch channel as its own message (``/plot/...``).
    chunk_period_s : float
        Finalise the open chunk and flush the file once it holds this much data [s].
    chunk_size : int
        Upper bound of a chunk [bytes] (the writer also finalises on size).
    compression : "zstd" | "lz4" | "none"
    fsync : bool
        Also ``os.fsync`` at every flush (survives power loss; slower).
    """

    def __init__(self, path: str | os.PathLike, *, fields=None, clock=None, epoch_ns: int | None = None,
                 plot_channels: bool = True, chunk_period_s: float = 1.0, chunk_size: int = 4 * 1024 * 1024,
                 compression: str = "zstd", fsync: bool = False, profile: str = "", library: str = "whirl-rig"):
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
        if epoch_ns is None:
            epoch_ns = clock.epoch_ns() if hasattr(clock, "epoch_ns") else SIM_EPOCH_NS
        self.epoch_ns = int(epoch_ns)
        self.plot_channels = bool(plot_channels)
        self._period_ns = int(round(chunk_period_s * NS_PER_S))
        self._fsync = bool(fsync)
        self._channels: dict[str, int] = {}
        self._plot_fmt: dict[str, tuple[int, str]] = {}
        self._chunk_t0: int | None = None       # run-clock time of the first message of the open chunk
        self._latest_ns = 0
        self._open = True
        self.messages = 0
        self.samples = 0
        self.flushes = 0
        self._writer.add_metadata("clock", {
            "epoch_ns": str(self.epoch_ns), "log_time": "Unix-epoch ns = epoch_ns + run clock ns",
            "source": "fixed simulation epoch" if self.epoch_ns == SIM_EPOCH_NS else "host calendar clock at start"})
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
    def _channel(self, topic: str, schema: dict | bytes, metadata: dict | None = None, name: str = "") -> int:
        cid = self._channels.get(topic)
        if cid is not None:
            return cid
        data = schema if isinstance(schema, bytes) else json.dumps(schema).encode()
        sid = self._writer.register_schema(name=name or schema.get("title", topic), encoding="jsonschema", data=data)
        cid = self._writer.register_channel(topic=topic, message_encoding="json", schema_id=sid,
                                            metadata={k: str(v) for k, v in (metadata or {}).items()})
        self._channels[topic] = cid
        return cid

    def _check_open(self) -> None:
        if not self._open:
            raise RecordingError(self.path, "already closed")

    def _add(self, cid: int, t_ns: int, data: bytes, publish_ns: int | None = None, seq: int = 0) -> None:
        """One message at run-clock time ``t_ns`` (log time: the epoch plus that)."""
        t_ns = max(int(t_ns), 0)
        pub = max(int(publish_ns if publish_ns is not None else t_ns), 0)
        self._writer.add_message(channel_id=cid, log_time=self.epoch_ns + t_ns, data=data,
                                 publish_time=self.epoch_ns + pub, sequence=int(seq) & 0xFFFFFFFF)
        self.messages += 1
        self._after_add(t_ns)

    def _after_add(self, t_ns: int) -> None:
        self._latest_ns = max(self._latest_ns, t_ns)
        if self._chunk_t0 is None:
            self._chunk_t0 = t_ns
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
        """Record a sample or a batch (a batch: on its batched channel and, per sample, on its Plot channel)."""
        self._check_open()
        if isinstance(item, SampleBatch):
            if len(item) == 0:
                return
            self._write_batch(item)
        else:
            self._write_sample(item)

    def _write_batch(self, item: SampleBatch) -> None:
        topic = topic_for(item.channel)
        t = np.asarray(item.t_ns, dtype=np.int64)
        v = np.asarray(item.values, dtype=float).reshape(len(t), -1)
        seq = np.asarray(item.seq, dtype=np.int64)
        names = tuple(item.names) or tuple(f"value_{i}" for i in range(v.shape[1]))
        cid = self._channel(topic, _batch_schema(item.channel, names), {"kind": "batch", "fields": ",".join(names)})
        msg = {"t_ns": t.tolist(), "seq": seq.tolist()}
        for j, n in enumerate(names):
            msg[n] = v[:, j].tolist()
        self._add(cid, int(t[0]), _dumps(msg), int(t[-1]), int(seq[0]))
        self.samples += len(t)
        if self.plot_channels:
            self._write_plot(item.channel, names, t, seq, v)

    def _write_plot(self, channel: str, names: tuple, t: np.ndarray, seq: np.ndarray, v: np.ndarray) -> None:
        """One message per sample, log time = the sample's time (what Foxglove's Plot draws)."""
        topic = plot_topic_for(channel)
        cid_fmt = self._plot_fmt.get(topic)
        if cid_fmt is None:
            cid = self._channel(topic, _plot_schema(channel, names), {"kind": "plot", "fields": ",".join(names)})
            fmt = '{"t_ns":%d' + "".join(f',"{n}":%.{PLOT_DIGITS}g' for n in names) + "}"
            cid_fmt = self._plot_fmt[topic] = (cid, fmt)
        cid, fmt = cid_fmt
        rows = v.tolist()
        finite = bool(np.isfinite(v).all())
        add, epoch = self._writer.add_message, self.epoch_ns
        for ti, si, row in zip(t.tolist(), seq.tolist(), rows):
            ti = max(ti, 0)
            if finite:
                data = (fmt % (ti, *row)).encode()
            else:                          # NaN/inf are not JSON numbers: null
                data = _dumps({"t_ns": ti, **{n: (float(f"{x:.{PLOT_DIGITS}g}") if math.isfinite(x) else None)
                                              for n, x in zip(names, row)}})
            add(cid, epoch + ti, data, epoch + ti, si & 0xFFFFFFFF)
        self.messages += len(rows)
        self._after_add(int(t[-1]))

    def _write_sample(self, item: Sample) -> None:
        topic = topic_for(item.channel)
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
        """Write one JSON message on ``topic`` at run-clock time ``t_ns``.

        The schema is ``schema``, the recorder's own for the procedure topics it knows, or a
        permissive object schema. An event (on ``/procedure/events``) also goes to the
        ``foxglove.Log`` channel ``/procedure/log``.
        """
        self._check_open()
        sch = schema or _KNOWN_SCHEMAS.get(topic) or {"title": "whirlrig" + topic.replace("/", "."), "type": "object"}
        cid = self._channel(topic, sch, {"kind": "json"})
        self._add(cid, int(t_ns), _dumps(obj))
        if topic == PROCEDURE_TOPICS["events"]:
            self._write_log(int(t_ns), obj)

    def on_event(self, event) -> None:
        """Record a procedure :class:`~whirlrig.procedures.events.Event` (events and Log channels)."""
        self.write_json(PROCEDURE_TOPICS["events"], event.t_ns, event.to_json())

    def _write_log(self, t_ns: int, ev: dict) -> None:
        cid = self._channel(LOG_TOPIC, foxglove_log_schema(), {"kind": "log"}, name="foxglove.Log")
        stamp = self.epoch_ns + max(t_ns, 0)
        state = str(ev.get("state", ""))
        msg = {"timestamp": {"sec": stamp // NS_PER_S, "nsec": stamp % NS_PER_S},
               "level": _log_level(ev.get("level", "INFO")),
               "message": (f"[{state}] " if state else "") + str(ev.get("message", "")),
               "name": f"procedure.{ev.get('kind', 'event')}", "file": "", "line": 0}
        self._add(cid, t_ns, _dumps(msg))

    def add_metadata(self, name: str, data: dict) -> None:
        self._check_open()
        self._writer.add_metadata(name, {str(k): (v if isinstance(v, str) else json.dumps(v, default=_json_default))
                                         for k, v in data.items()})

    def add_attachment(self, name: str, data: bytes | str, media_type: str = "application/octet-stream",
                       t_ns: int = 0) -> None:
        self._check_open()
        if isinstance(data, str):
            data = data.encode()
        stamp = self.epoch_ns + max(int(t_ns), 0)
        self._writer.add_attachment(create_time=stamp, log_time=stamp, name=name, media_type=media_type,
                                    data=bytes(data))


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


#: Channel kinds the first scan keeps in memory (small: the procedure's messages).
_KEPT_KINDS = frozenset({"json", "log"})


class RecordingReader:
    """Every complete record of an MCAP file, finished or not, read as a stream.

    Attributes
    ----------
    report : RecoveryReport
    schemas : dict[int, mcap.records.Schema]
    channels : dict[int, mcap.records.Channel]
    metadata : dict[str, dict[str, str]]
    attachments : dict[str, (media_type, bytes)]
    epoch_ns : int
        Unix time of the run clock's zero (metadata ``clock``; 0 for recordings without it):
        the reader's times are on the run's clock.
    """

    def __init__(self, path: str | os.PathLike):
        self.path = Path(path)
        self.report = RecoveryReport(str(self.path))
        self.schemas: dict = {}
        self.channels: dict = {}
        self.metadata: dict[str, dict] = {}
        self.attachments: dict[str, tuple] = {}
        self.epoch_ns = 0
        self._data_records: list[ms.RawRecord] = []         # chunks that decoded, and loose messages
        self._kept: dict[int, list] = {}                     # channel id -> [(order, log time, id, data)]
        self._decoded: dict[str, list] = {}
        self._batches: dict[str, tuple] = {}
        self._scan()

    # -- the first scan --------------------------------------------------------------------
    def _open(self):
        try:
            return ms.open_regular(self.path)
        except OSError as err:
            raise RecordingError(self.path, f"cannot read: {err.strerror or err}") from err
        except ValueError as err:
            raise RecordingError(self.path, f"{err} (a recording is an .mcap file)") from err

    def _scan(self) -> None:
        f, size = self._open()
        rep = self.report
        rep.file_bytes = size
        with f:
            if f.read(8) != MAGIC:
                raise RecordingError(self.path, "not an MCAP file (bad magic)")
            rep.used_bytes = 8
            in_summary = False
            for rec in ms.scan_records(f, size, rep.problems):
                rep.records += 1
                rep.used_bytes = rec.end
                if rec.opcode == ms.Op.FOOTER:
                    f.seek(rec.end)
                    rep.complete = f.read(8) == MAGIC
                    rep.used_bytes = min(rec.end + 8, size) if rep.complete else rec.end
                    break
                if rec.opcode == ms.Op.DATA_END:
                    in_summary = True          # the summary repeats schemas and channels: nothing new there
                elif not in_summary:
                    self._scan_record(f, rec)
        epoch = (self.metadata.get("clock") or {}).get("epoch_ns", "0")
        try:
            self.epoch_ns = int(epoch)
        except ValueError:
            rep.problems.append(f"metadata 'clock': epoch_ns {epoch[:40]!r} is not an integer (log times used as they are)")
        if not rep.complete:
            rep.problems.append("no footer: the file was not finished (recovered every complete record)")

    def _scan_record(self, f, rec: ms.RawRecord) -> None:
        op = rec.opcode
        if op not in (ms.Op.SCHEMA, ms.Op.CHANNEL, ms.Op.METADATA, ms.Op.ATTACHMENT, ms.Op.CHUNK, ms.Op.MESSAGE):
            return                     # header, indexes, statistics: not needed to read the data
        body = ms.read_body(f, rec)
        if op == ms.Op.CHUNK:
            self.report.chunks += 1
            try:
                _, buf = ms.chunk_payload(body)
                inner = list(ms.inner_records(buf))
            except ms.ScanError as err:        # CRC, zstd or lz4 errors of a damaged chunk: all of it skipped
                self.report.bad_chunks += 1
                self.report.problems.append(f"chunk at offset {rec.offset} skipped: {err}")
                return
            self._data_records.append(rec)
            for iop, a, b in inner:
                self._inner_record_or_note(iop, buf, a, b, rec.offset)
            return
        if self._inner_record_or_note(op, body, 0, len(body), rec.offset) and op == ms.Op.MESSAGE:
            self._data_records.append(rec)

    def _inner_record_or_note(self, op: int, buf: bytes, a: int, b: int, offset: int) -> bool:
        try:
            self._inner_record(op, buf, a, b)
        except ms.ScanError as err:
            self.report.problems.append(f"unreadable record (opcode 0x{op:02x}) at offset {offset}: {err}")
            return False
        return True

    def _inner_record(self, op: int, buf: bytes, a: int, b: int) -> None:
        if op == ms.Op.MESSAGE:
            cid, seq, lt, pt, data = ms.message_fields(buf, a, b)
            ch = self.channels.get(cid)
            if ch is None:
                self.report.orphan_messages += 1
                return
            self.report.messages += 1
            if ch.metadata.get("kind", "json") in _KEPT_KINDS:
                self._kept.setdefault(cid, []).append((self.report.messages, lt, cid, bytes(data)))
            return
        rec = _read_record(op, buf[a:b])
        if rec is None:
            return
        from mcap.records import Attachment, Channel, Metadata, Schema

        if isinstance(rec, Schema):
            self.schemas[rec.id] = rec
        elif isinstance(rec, Channel):
            self.channels[rec.id] = rec
        elif isinstance(rec, Metadata):
            self.metadata[rec.name] = dict(rec.metadata)
        elif isinstance(rec, Attachment):
            self.attachments[rec.name] = (rec.media_type, bytes(rec.data))

    # -- streaming the messages --------------------------------------------------------------
    def _iter(self, cids: frozenset | None) -> Iterator[tuple[int, int, int, int, bytes]]:
        """``(channel_id, sequence, log_time, publish_time, data)`` of the wanted channels, file order."""
        known = frozenset(self.channels)
        wanted = known if cids is None else frozenset(cids) & known
        if not wanted:
            return
        f, _ = self._open()
        with f:
            for rec in self._data_records:
                body = ms.read_body(f, rec)
                if rec.opcode == ms.Op.CHUNK:
                    _, buf = ms.chunk_payload(body, validate_crc=False)      # checked by the first scan
                    yield from ms.chunk_messages(buf, wanted)
                else:
                    m = ms.message_fields(body, 0, len(body))
                    if m[0] in wanted:
                        yield m

    def _cids(self, topics: Iterable[str]) -> frozenset:
        want = set(topics)
        return frozenset(cid for cid, c in self.channels.items() if c.topic in want)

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
        """``(topic, time_ns, data_bytes)`` in file order; ``time_ns`` is the log time on the run's clock."""
        cids = None if topics is None else self._cids(topics)
        if cids is not None and all(c in self._kept for c in cids):
            rows = sorted(row for c in cids for row in self._kept[c])     # (file order, log time, channel, data)
            for _, lt, cid, data in rows:
                yield self.channels[cid].topic, lt - self.epoch_ns, data
            return
        for cid, _seq, lt, _pt, data in self._iter(cids):
            yield self.channels[cid].topic, lt - self.epoch_ns, data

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
        """All samples of a batch, plot or sample topic: ``(t_ns, {field: ndarray})`` in time order."""
        if topic not in self._batches:
            self._batches[topic] = self._read_batch(topic)
        return self._batches[topic]

    def _read_batch(self, topic: str) -> tuple[np.ndarray, dict]:
        names = self.channel_fields(topic)
        batched = self.topic_kind(topic) == "batch"
        t: list = []
        seq: list = []
        cols: dict[str, list] = {n: [] for n in names}
        for _, _, data in self.raw_messages([topic]):
            m = json.loads(data)
            if batched:
                t.extend(m["t_ns"])
                seq.extend(m["seq"])
                for n in names:
                    cols[n].extend(m[n])
            else:
                t.append(m["t_ns"])
                seq.append(m.get("seq", 0))
                for n in names:
                    cols[n].append(m.get(n))
        tt = np.asarray(t, dtype=np.int64)
        out = {n: np.asarray(c, dtype=float) for n, c in cols.items()}         # a null is NaN
        out["seq"] = np.asarray(seq, dtype=np.int64)
        order = np.argsort(tt, kind="stable")
        return tt[order], {k: v[order] for k, v in out.items()}


def _record_errors() -> tuple:
    import struct

    from mcap.exceptions import McapError

    return (McapError, struct.error, ValueError, UnicodeDecodeError, EOFError, KeyError)


_RECORD_ERRORS = _record_errors()


def _read_record(op: int, body: bytes):
    """A Schema, Channel, Metadata or Attachment record (mcap's parsers), None for anything else."""
    import io

    from mcap.data_stream import ReadDataStream
    from mcap.records import Attachment, Channel, Metadata, Schema

    cls = {ms.Op.SCHEMA: Schema, ms.Op.CHANNEL: Channel, ms.Op.METADATA: Metadata,
           ms.Op.ATTACHMENT: Attachment}.get(op)
    if cls is None:
        return None
    try:
        return cls.read(ReadDataStream(io.BytesIO(body)))
    except _RECORD_ERRORS as err:
        raise ms.ScanError(f"{cls.__name__} record unreadable: {type(err).__name__}: {err}") from err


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
            have = sorted({w.step_index + 1 for w in reader.steps()})
            raise RecordingError(reader.path, f"no acquisition window for step {int(step) + 1} (step_index {step}; "
                                              f"steps recorded: {have})")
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
    """Rewrite every complete record of ``path_in`` (finished or crashed) as a complete, indexed MCAP.

    The messages are streamed from the input chunk by chunk (log times kept as recorded).
    """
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
        for cid, seq, log_time, publish_time, data in reader._iter(None):
            w.add_message(cid_map[cid], log_time, data, publish_time, seq)
        for name, md in reader.metadata.items():
            w.add_metadata(name, md)
        for name, (media, data) in reader.attachments.items():
            w.add_attachment(reader.epoch_ns, reader.epoch_ns, name, media, data)
        w.add_metadata("recovery", {"source": str(path_in), "source_complete": str(reader.report.complete).lower(),
                                    "messages": str(reader.report.messages),
                                    "truncated_bytes": str(reader.report.truncated_bytes)})
        w.finish()
    return reader.report

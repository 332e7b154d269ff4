"""The acquisition bus: one fan-out of typed samples to every consumer.

Drivers create :class:`~whirlrig.base.samples.Sample` and
:class:`~whirlrig.base.samples.SampleBatch`; the runner publishes them on one
:class:`AcquisitionBus`; the recorder, the live view, the procedure's
:class:`SignalMonitor` (interlock figures) and the :class:`WindowBuffer`
(the analysis windows of ASSESS) subscribe. Nothing else moves samples around.

The fan-out is synchronous and in publication order: a sample is handed to
every consumer before ``publish`` returns, so nothing can be dropped between
the drivers and the file (the benchmark ``benchmarks/acquisition.py`` measures
the sustained rate). A consumer marked ``critical=False`` (the live view) that
raises is counted and, after ``max_errors``, detached, so a dead viewer can
never stop the safety loop; a critical consumer's error propagates.

Sample-counter gaps are counted per channel described ``contiguous`` (the
accelerometers: their ``seq`` is the device sample counter; a tachometer's
``seq`` counts pulses and may skip): they are samples lost upstream (on the
wire or in the driver), reported by the ``accel_stale`` interlock and by the
benchmark.

Everything the procedure produces goes through the same door: events, state
changes, analysis windows, assessments, the prediction and the run's outcome
are :class:`Record` items on the bus, so a recorder subscribed to the bus sees
the whole run. Sinks that do I/O (the recorder, the live view, the console)
subscribe behind a :class:`ThreadedSink`: a bounded queue and a worker thread,
so a slow disk or a blocked terminal never stalls the safety loop; a full queue
is counted and reported, a failing consumer is kept as ``error`` for the
runner to act on (a recording failure trips the rig).
"""

from __future__ import annotations

import math
import queue
import threading
from collections import deque
from dataclasses import dataclass, field
from typing import Any, Callable, Iterable, Mapping

import numpy as np

from .clock import NS_PER_S
from .samples import Sample, SampleBatch

__all__ = ["AcquisitionBus", "Subscription", "BusStats", "WindowBuffer", "SignalMonitor", "item_count", "PROCEDURE_TOPICS",
           "Record", "ThreadedSink", "RecorderSink"]


#: The procedure's own channels.
PROCEDURE_TOPICS = {
    "state": "/procedure/state",
    "events": "/procedure/events",
    "windows": "/procedure/windows",
    "assessment": "/procedure/assessment",
    "status": "/procedure/status",
}


@dataclass(frozen=True)
class Record:
    """A document on the bus (not a sample): what the procedure tells the recorder and the viewers.

    Attributes
    ----------
    kind : "message" | "attachment" | "metadata"
        A JSON message on the MCAP topic ``topic``; a named file (``topic`` is its name,
        ``data`` bytes or text); a named map of texts (``topic`` is its name).
    topic : str
        ``/procedure/events`` and the other :data:`PROCEDURE_TOPICS`, or the attachment's or
        metadata's name.
    t_ns : int
        Run-clock time [ns].
    data : JSON-able mapping (message, metadata) or bytes/text (attachment)
    schema : JSON schema of a message, optional
    media_type : of an attachment
    payload : the typed object behind the document (an ``Event``, ``Assessment``,
        ``PredictionSummary``, ``RunStatus``) for in-process sinks; never serialised.
    """

    kind: str
    topic: str
    t_ns: int
    data: Any
    schema: Mapping | None = None
    media_type: str = "application/json"
    payload: Any = None

    @property
    def channel(self) -> str:
        return self.topic


Item = Sample | SampleBatch | Record


def item_count(item: Item) -> int:
    """Number of samples in an item (1 for a Sample, 0 for a Record)."""
    if isinstance(item, Record):
        return 0
    return len(item) if isinstance(item, SampleBatch) else 1


@dataclass
class Subscription:
    name: str
    consumer: Callable[[Item], object]
    channels: frozenset | None = None          # None: every channel
    prefixes: tuple = ()                       # channel prefixes ("accel" matches "accel.raw")
    critical: bool = True
    max_errors: int = 10
    delivered: int = 0                         # samples handed over
    errors: int = 0
    last_error: str = ""
    detached: bool = False

    def wants(self, channel: str) -> bool:
        if self.channels is None and not self.prefixes:
            return True
        if self.channels is not None and channel in self.channels:
            return True
        return any(channel == p or channel.startswith(p + ".") for p in self.prefixes)


@dataclass
class BusStats:
    """Counters of one bus (plain data, JSON-able with ``vars``)."""

    published: dict = field(default_factory=dict)      # channel -> samples published
    gaps: dict = field(default_factory=dict)           # channel -> samples missing by the sequence counter
    consumers: dict = field(default_factory=dict)      # name -> {delivered, errors, detached, last_error}
    records: dict = field(default_factory=dict)        # topic -> records published

    @property
    def total_published(self) -> int:
        return int(sum(self.published.values()))

    @property
    def total_lost(self) -> int:
        return int(sum(self.gaps.values()))


class AcquisitionBus:
    """Synchronous fan-out of samples to subscribed consumers.

    Examples
    --------
    >>> bus = AcquisitionBus()
    >>> got = []
    >>> _ = bus.subscribe(got.append, name="test")
    >>> bus.publish(Sample("tach.rpm", 0, (2000.0,), 1))
    >>> len(got)
    1
    """

    def __init__(self) -> None:
        self._subs: list[Subscription] = []
        self._fields: dict[str, tuple] = {}
        self._contiguous: dict[str, bool] = {}
        self._last_seq: dict[str, int] = {}
        self._published: dict[str, int] = {}
        self._gaps: dict[str, int] = {}
        self._records: dict[str, int] = {}

    # -- consumers ---------------------------------------------------------------------
    def subscribe(self, consumer: Callable[[Item], object], *, name: str, channels: Iterable[str] | None = None,
                  prefixes: Iterable[str] = (), critical: bool = True, max_errors: int = 10) -> Subscription:
        """Hand every published item (of ``channels`` / ``prefixes`` if given) to ``consumer``."""
        if any(s.name == name for s in self._subs):
            raise ValueError(f"a consumer named {name!r} is already subscribed")
        sub = Subscription(name, consumer, None if channels is None else frozenset(channels), tuple(prefixes),
                           critical, max_errors)
        self._subs.append(sub)
        return sub

    def unsubscribe(self, sub: Subscription) -> None:
        if sub in self._subs:
            self._subs.remove(sub)

    # -- channel descriptions ------------------------------------------------------------
    def describe(self, channel: str, names: Iterable[str] | None = None, *, contiguous: bool | None = None) -> None:
        """Name the values of a :class:`Sample` channel (``("rpm",)``) and say whether its ``seq``
        must count up by one (loss detection; default no). Batches carry their own names."""
        if names is not None:
            self._fields[channel] = tuple(names)
        if contiguous is not None:
            self._contiguous[channel] = bool(contiguous)

    def fields(self, channel: str, n: int) -> tuple:
        """Value names of ``channel`` (``value_0..`` when not described)."""
        names = self._fields.get(channel)
        if names is not None and len(names) == n:
            return names
        return ("value",) if n == 1 else tuple(f"value_{i}" for i in range(n))

    # -- publishing ----------------------------------------------------------------------
    def _check_seq(self, item: Item) -> None:
        ch = item.channel
        if isinstance(item, Record) or not self._contiguous.get(ch, False):
            return
        if isinstance(item, SampleBatch):
            if len(item) == 0:
                return
            seq = np.asarray(item.seq, dtype=np.int64)
            first, last = int(seq[0]), int(seq[-1])
            inner = int(np.sum(np.maximum(np.diff(seq) - 1, 0))) if seq.size > 1 else 0
        else:
            first = last = int(item.seq)
            inner = 0
        prev = self._last_seq.get(ch)
        gap = inner + (max(first - prev - 1, 0) if prev is not None else 0)
        if gap:
            self._gaps[ch] = self._gaps.get(ch, 0) + gap
        self._last_seq[ch] = last

    def publish(self, item: Item) -> None:
        """Hand ``item`` to every consumer that wants its channel, in subscription order."""
        n = item_count(item)
        ch = item.channel
        if isinstance(item, Record):
            self._records[ch] = self._records.get(ch, 0) + 1
        else:
            self._published[ch] = self._published.get(ch, 0) + n
            self._check_seq(item)
        for sub in self._subs:
            if sub.detached or not sub.wants(ch):
                continue
            if sub.critical:
                sub.consumer(item)
                sub.delivered += n
                continue
            try:
                sub.consumer(item)
            except Exception as err:  # noqa: BLE001 - a non-critical consumer (viewer) must not stop the run
                sub.errors += 1
                sub.last_error = f"{type(err).__name__}: {err}"
                if sub.errors >= sub.max_errors:
                    sub.detached = True
            else:
                sub.delivered += n

    def publish_many(self, items: Iterable[Item]) -> None:
        for it in items:
            self.publish(it)

    def stats(self) -> BusStats:
        consumers = {}
        for s in self._subs:
            c = {"delivered": s.delivered, "errors": s.errors, "detached": s.detached, "last_error": s.last_error}
            stats = getattr(s.consumer, "stats", None)
            if isinstance(s.consumer, ThreadedSink) and callable(stats):
                c.update(stats())
            consumers[s.name] = c
        return BusStats(dict(self._published), dict(self._gaps), consumers, dict(self._records))

    def lost(self, channel_prefix: str = "") -> int:
        """Samples missing by the sequence counters, over channels starting with ``channel_prefix``."""
        return int(sum(v for k, v in self._gaps.items() if k.startswith(channel_prefix)))


class WindowBuffer:
    """The last ``horizon_s`` seconds of chosen channels, for the analysis windows of ASSESS.

    Subscribe it to the bus; ``window(channel, t0_ns, t1_ns)`` returns the
    samples with ``t0 <= t < t1``.
    """

    def __init__(self, horizon_s: float = 120.0, channels: Iterable[str] | None = None):
        if not horizon_s > 0:
            raise ValueError(f"horizon_s must be positive, got {horizon_s}")
        self.horizon_ns = int(round(horizon_s * NS_PER_S))
        self.channels = None if channels is None else frozenset(channels)
        self._chunks: dict[str, deque] = {}
        self._names: dict[str, tuple] = {}

    def __call__(self, item: Item) -> None:
        if isinstance(item, Record):
            return
        ch = item.channel
        if self.channels is not None and ch not in self.channels:
            return
        if isinstance(item, SampleBatch):
            if len(item) == 0:
                return
            t = np.asarray(item.t_ns, dtype=np.int64)
            v = np.asarray(item.values, dtype=float).reshape(len(t), -1)
            self._names[ch] = tuple(item.names)
        else:
            t = np.array([item.t_ns], dtype=np.int64)
            v = np.asarray(item.values, dtype=float).reshape(1, -1)
        dq = self._chunks.setdefault(ch, deque())
        dq.append((t, v))
        cutoff = int(t[-1]) - self.horizon_ns
        while dq and int(dq[0][0][-1]) < cutoff:
            dq.popleft()

    def names(self, channel: str) -> tuple:
        return self._names.get(channel, ())

    def snapshot(self, t0_ns: int, t1_ns: int) -> "WindowBuffer":
        """A new buffer holding only ``[t0, t1)`` of every channel (a copy a worker thread can read)."""
        out = WindowBuffer(max(self.horizon_ns / NS_PER_S, 1e-9), self.channels)
        for ch in self._chunks:
            t, v = self.window(ch, t0_ns, t1_ns)
            if t.size:
                out._chunks[ch] = deque([(t.copy(), v.copy())])
                out._names[ch] = self._names.get(ch, ())
        return out

    def channels_held(self) -> list[str]:
        return sorted(self._chunks)

    def window(self, channel: str, t0_ns: int, t1_ns: int) -> tuple[np.ndarray, np.ndarray]:
        """``(t_ns (n,), values (n, k))`` of ``channel`` in ``[t0_ns, t1_ns)`` (empty arrays if none)."""
        dq = self._chunks.get(channel)
        if not dq:
            return np.zeros(0, dtype=np.int64), np.zeros((0, 0))
        parts = [(t, v) for t, v in dq if int(t[-1]) >= t0_ns and int(t[0]) < t1_ns]
        if not parts:
            return np.zeros(0, dtype=np.int64), np.zeros((0, dq[0][1].shape[1]))
        t = np.concatenate([p[0] for p in parts])
        v = np.concatenate([p[1] for p in parts])
        m = (t >= t0_ns) & (t < t1_ns)
        return t[m], v[m]


def _default_accel_columns(channel: str, names: tuple) -> list[int]:
    """Pylon angular accelerations: columns named ``*_rad_s2`` of any batch channel."""
    return [i for i, n in enumerate(names) if str(n).endswith("rad_s2")]


class SignalMonitor:
    """The figures the interlocks need, computed as samples arrive (a bus consumer).

    * ``accel_rms`` / ``accel_peak``: over the last ``window_s`` (chunk granular), of the
      pylon angular accelerations band-passed to ``band_hz`` (a causal 2nd-order Butterworth,
      so the 1P/3P rotor lines do not trip the flutter-onset limit), the largest over channels
      (broadband: the RMS about the window mean, the peak of the raw values);
    * ``accel_last_ns``: device time of the newest accelerometer sample;
    * lost samples come from the bus's counter-gap count (``bus.lost("accel")``).

    Parameters
    ----------
    window_s : float
        RMS/peak window [s].
    band_hz : (low, high) or None
        Pass band [Hz]; None: broadband (only the mean of the window is removed).
    select : callable, optional
        ``select(channel, names) -> column indices`` of the accelerations to watch;
        default: columns whose name ends in ``rad_s2``.
    """

    def __init__(self, window_s: float = 1.0, band_hz: tuple | None = (0.5, 8.0),
                 select: Callable[[str, tuple], list[int]] | None = None):
        if not window_s > 0:
            raise ValueError(f"window_s must be positive, got {window_s}")
        if band_hz is not None and not (0 < band_hz[0] < band_hz[1]):
            raise ValueError(f"band_hz must be (low, high) with 0 < low < high, got {band_hz}")
        self.window_ns = int(round(window_s * NS_PER_S))
        self.band_hz = None if band_hz is None else (float(band_hz[0]), float(band_hz[1]))
        self.select = select or _default_accel_columns
        self.accel_last_ns = -1
        self._cols: dict[str, list[int]] = {}
        self._filters: dict[str, tuple] = {}               # channel -> (sos, zi)
        self._chunks: dict[str, deque] = {}                 # channel -> (t_end_ns, n, sumsq (k,), peak (k,), sum (k,))
        self.samples_seen = 0
        self._sosfilt = None
        if self.band_hz is not None:
            # imported here, not at the first batch: scipy.signal takes seconds to import, which
            # must not stall the safety loop once samples flow
            from scipy.signal import butter, sosfilt, sosfilt_zi

            self._sosfilt, self._butter, self._sosfilt_zi = sosfilt, butter, sosfilt_zi

    def _filter(self, channel: str, t: np.ndarray, v: np.ndarray) -> np.ndarray:
        if self.band_hz is None:
            return v
        st = self._filters.get(channel)
        if st is None:
            if t.size < 2:
                return v - v.mean(axis=0)
            fs = NS_PER_S / float(np.median(np.diff(t)))
            hi = min(self.band_hz[1], 0.45 * fs)
            sos = self._butter(2, [self.band_hz[0], hi], btype="bandpass", fs=fs, output="sos")
            zi = self._sosfilt_zi(sos)[:, :, None] * v[0][None, None, :]       # start at rest on the first value
            st = (sos, zi)
        y, zi = self._sosfilt(st[0], v, axis=0, zi=st[1])
        self._filters[channel] = (st[0], zi)
        return y

    def __call__(self, item: Item) -> None:
        if not isinstance(item, SampleBatch) or len(item) == 0:
            return
        ch = item.channel
        cols = self._cols.get(ch)
        if cols is None:
            cols = self._cols[ch] = list(self.select(ch, tuple(item.names)))
        if not cols:
            return
        t = np.asarray(item.t_ns, dtype=np.int64)
        v = np.asarray(item.values, dtype=float).reshape(len(t), -1)[:, cols]
        y = self._filter(ch, t, v)
        self.samples_seen += len(t)
        self.accel_last_ns = max(self.accel_last_ns, int(t[-1]))
        dq = self._chunks.setdefault(ch, deque())
        dq.append((int(t[-1]), len(t), np.sum(y * y, axis=0), np.max(np.abs(y), axis=0), np.sum(y, axis=0)))
        cutoff = int(t[-1]) - self.window_ns
        while dq and dq[0][0] <= cutoff:
            dq.popleft()

    def figures(self) -> tuple[float | None, float | None]:
        """``(rms, peak)`` [rad/s2] over the window, the largest over channels; ``(None, None)`` before data."""
        rms = peak = None
        for dq in self._chunks.values():
            if not dq:
                continue
            n = sum(c[1] for c in dq)
            ssq = sum(c[2] for c in dq)
            s = sum(c[4] for c in dq)
            mean = s / n
            # broadband: remove the window mean (the offset), band-passed: mean is ~0 anyway
            var = np.maximum(ssq / n - (mean * mean if self.band_hz is None else 0.0), 0.0)
            r = float(np.max(np.sqrt(var)))
            pk = float(np.max(np.maximum.reduce([c[3] for c in dq])))     # broadband: of |value| as it is
            rms = r if rms is None else max(rms, r)
            peak = pk if peak is None else max(peak, pk)
        if rms is not None and not math.isfinite(rms):
            rms = float("inf")
        return rms, peak


_STOP = object()


class ThreadedSink:
    """A bus consumer run in its own thread behind a bounded queue.

    ``sink(item)`` never blocks and never raises: the item is queued, or, when
    the queue is full, counted in ``dropped`` (and ``on_overflow(self)`` is
    called, from the publishing thread). The worker hands items to ``consumer``
    in order; the first exception it raises is kept in ``error`` (the consumer
    is not called again: its items are counted in ``discarded``). The owner
    checks ``error`` and ``dropped`` (the runner trips the rig on a recording
    failure and reports both as events); nothing is lost silently.

    Parameters
    ----------
    consumer : callable(item)
    name : str
        Thread and report name.
    maxsize : int
        Queue bound [items]. At 50 ticks/s with ~8 items per tick, 4096 items are ~10 s
        of a stalled consumer.
    on_overflow : callable(ThreadedSink), optional
    close : callable(), optional
        Called in the worker thread after the last item (default: the consumer's own ``close``,
        if it has one: the recorder's).
    block_s : float, optional
        Wait up to this long for room in a full queue instead of dropping at once: for
        simulated time, where the loop may wait for its sinks (the run stays lossless and
        deterministic). None (real time): never wait.
    """

    def __init__(self, consumer: Callable[[Any], object], *, name: str, maxsize: int = 4096,
                 on_overflow: Callable[["ThreadedSink"], object] | None = None,
                 close: Callable[[], object] | None = None, block_s: float | None = None):
        if maxsize < 1:
            raise ValueError(f"maxsize must be >= 1, got {maxsize}")
        self.consumer = consumer
        self.name = name
        self.maxsize = int(maxsize)
        self.on_overflow = on_overflow
        self._close_fn = close if close is not None else getattr(consumer, "close", None)
        self.block_s = block_s
        self._q: queue.Queue = queue.Queue(maxsize=self.maxsize)
        self.delivered = 0
        self.dropped = 0
        self.discarded = 0
        self.high_water = 0
        self.error: BaseException | None = None
        self.error_text = ""
        self.close_error = ""
        self.closed = False
        self._thread = threading.Thread(target=self._run, name=f"whirl-sink-{name}", daemon=True)
        self._thread.start()

    def __call__(self, item: Any) -> None:
        if self.closed:
            self.dropped += 1
            return
        try:
            if self.block_s is None:
                self._q.put_nowait(item)
            else:
                self._q.put(item, timeout=self.block_s)
        except queue.Full:
            self.dropped += 1
            if self.on_overflow is not None:
                self.on_overflow(self)
            return
        n = self._q.qsize()
        if n > self.high_water:
            self.high_water = n

    @property
    def failed(self) -> bool:
        return self.error is not None

    def _run(self) -> None:
        while True:
            item = self._q.get()
            if item is _STOP:
                break
            if self.error is not None:
                self.discarded += 1
                continue
            try:
                self.consumer(item)
            except Exception as err:  # noqa: BLE001 - kept for the owner (a recording failure trips the rig)
                self.error = err
                self.error_text = f"{type(err).__name__}: {err}"
                self.discarded += 1
            else:
                self.delivered += 1
        if self._close_fn is not None:
            try:
                self._close_fn()
            except Exception as err:  # noqa: BLE001 - reported; the caller goes on closing the devices
                self.close_error = f"{type(err).__name__}: {err}"

    def close(self, timeout_s: float = 10.0) -> bool:
        """Deliver what is queued, then close the consumer; True if the worker finished in time.

        Safe to call twice. On a timeout (a consumer stuck on a dead disk) the worker is left
        behind (a daemon thread) and ``close_error`` says so: the caller goes on.
        """
        if not self.closed:
            self.closed = True
            try:
                self._q.put(_STOP, timeout=timeout_s)
            except queue.Full:
                self.close_error = self.close_error or f"queue still full after {timeout_s:g} s"
                return False
        self._thread.join(timeout_s)
        if self._thread.is_alive():
            self.close_error = self.close_error or f"consumer still busy after {timeout_s:g} s"
            return False
        return True

    def stats(self) -> dict:
        return {"queued": self._q.qsize(), "high_water": self.high_water, "maxsize": self.maxsize,
                "dropped": self.dropped, "discarded": self.discarded, "sink_error": self.error_text,
                "close_error": self.close_error}


class RecorderSink:
    """Route bus items to a recorder's public methods (``write_item``, ``write_json``,
    ``add_attachment``, ``add_metadata``, ``tick``, ``close``; :class:`whirlrig.rig.recording.Recorder`).

    Samples go to ``write_item``; :class:`Record` messages to ``write_json`` (the status topic
    at most once per ``status_period_s``), attachments and metadata to their methods. After each
    item the recorder's ``tick`` gets the newest time seen, so its chunk flush (crash safety:
    at most ``chunk_period_s`` lost) runs here, in the sink's thread, never in the safety loop.
    """

    def __init__(self, recorder, fields: Callable | None = None, status_period_s: float = 1.0):
        self.recorder = recorder
        if fields is not None and hasattr(recorder, "set_fields"):
            recorder.set_fields(fields)
        self._status_ns = int(round(status_period_s * NS_PER_S))
        self._last_status_ns: int | None = None
        self._latest_ns = 0

    def __call__(self, item: Any) -> None:
        rec = self.recorder
        if isinstance(item, Record):
            t = int(item.t_ns)
            if item.kind == "attachment":
                rec.add_attachment(item.topic, item.data, item.media_type, t)
            elif item.kind == "metadata":
                rec.add_metadata(item.topic, dict(item.data))
            else:
                if item.topic == PROCEDURE_TOPICS["status"]:
                    if self._last_status_ns is not None and t - self._last_status_ns < self._status_ns:
                        return
                    self._last_status_ns = t
                rec.write_json(item.topic, t, dict(item.data), schema=item.schema)
        else:
            rec.write_item(item)
            t = int(item.t_ns[-1]) if isinstance(item, SampleBatch) and len(item) else int(getattr(item, "t_ns", 0) or 0)
        if t > self._latest_ns:
            self._latest_ns = t
        rec.tick(self._latest_ns)

    def close(self) -> None:
        self.recorder.close()

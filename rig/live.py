"""Live view of a run in the rerun viewer (rerun-sdk 0.41), or an ``.rrd`` file headless.

Layout (a blueprint, so the viewer is right on first open):

* left, time series on the ``time`` timeline (device time, s): pylon
  accelerations, rotor speed measured and targeted, tunnel speed measured and
  set, PWM duty, and the procedure state (a state timeline);
* right, the campaign: damping ratio and frequency of the backward and forward
  whirl modes against tunnel speed, the measured points with their error bars
  (±1 std) over the predicted curves, and V_crit predicted and extrapolated as
  vertical lines; and the event log.

A time-series view plots against a timeline, not against tunnel speed, so the
campaign plots are drawn in 2-D views as a small x-y chart (frame, ticks with
labels, curves, points, error bars); their entity coordinates are chart
pixels and every point carries its values in its label.

The stream is batched: samples of one sensor are gathered for ``batch_s``
(0.5 s) of device time and sent as one set of columns, and the values of a
channel that share a unit are one multi-series entity
(``/timeseries/accel/rad_s2`` holds pitch and yaw, ``/timeseries/tunnel/m_s``
the measured and set speeds). The live view can never hurt the run: every
rerun call goes through a :class:`~whirlrig.rig.live_link.RerunLink` (a worker
thread, bounded queue, flushes with timeouts, a watchdog that notices a dead or
silent viewer); on a failure it reports once through ``notify`` and the run
goes on without it.

Samples arrive as a bus consumer (``bus.subscribe(live, name="live", critical=False)``);
procedure events through :meth:`LiveView.on_event`.

Reading an ``.rrd`` back needs only rerun-sdk (its chunk reader,
:func:`read_rrd_series`); rerun's DataFrame queries (``rerun.server``,
``rerun.catalog``) need the extra ``rerun-sdk[catalog]`` (datafusion, pandas).
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Callable, Iterable

import numpy as np

from ..base.clock import NS_PER_S
from ..base.samples import Sample, SampleBatch
from .live_link import DEFAULT_BIND, DEFAULT_PORT, RerunLink, ViewerProcess

__all__ = ["LiveView", "blueprint", "TIMELINE", "read_rrd_series", "series_entity", "STREAMED_UNITS"]

TIMELINE = "time"

_BACKWARD = (220, 60, 50)
_FORWARD = (40, 110, 220)
_GREY = (150, 150, 150)
_EXTRAP = (230, 150, 0)
#: Unit suffixes of value names (the unit is in every name): values of one channel sharing one are one entity.
_UNITS = ("rad_s2", "m_s2", "m_s", "rpm", "percent", "kg_m3", "Pa", "V", "A", "Hz", "N_m", "deg", "rad")
#: Units of the values the live view streams (what its blueprint shows); the rest stays in the recording.
STREAMED_UNITS = frozenset({"rad_s2", "rpm", "m_s", "percent"})
_LEVELS = {0: "TRACE", 1: "DEBUG", 2: "INFO", 3: "WARN", 4: "ERROR", 5: "CRITICAL"}


def _path(channel: str) -> str:
    return channel.strip("/").replace(".", "/")


def _unit(name: str) -> str:
    return next((u for u in _UNITS if name == u or name.endswith("_" + u)), "")


def series_entity(channel: str, name: str) -> str:
    """Entity of a value: ``timeseries/<channel>/<unit>`` (``timeseries/tach/rpm`` for ``tach.rpm``)."""
    base = "timeseries/" + _path(channel)
    unit = _unit(name) or "value"
    return base if base.rsplit("/", 1)[-1] == unit else f"{base}/{unit}"


def blueprint():
    """The viewer layout of a run."""
    import rerun.blueprint as rrb

    series = rrb.Vertical(
        rrb.TimeSeriesView(origin="/timeseries/accel/rad_s2", name="Pylon accelerations [rad/s2]"),
        rrb.TimeSeriesView(origin="/timeseries", name="Rotor speed measured / target [rpm]",
                           contents=["/timeseries/tach/rpm", "/timeseries/speed_loop/rpm"]),
        rrb.TimeSeriesView(origin="/timeseries/tunnel/m_s", name="Tunnel speed measured / set [m/s]"),
        rrb.TimeSeriesView(origin="/timeseries/pwm", name="PWM duty applied / commanded [%]",
                           contents=["/timeseries/pwm/status/percent", "/timeseries/pwm/command/percent"]),
        rrb.StateTimelineView(origin="/procedure/state", name="Procedure state"),
        row_shares=[3, 2, 2, 2, 1],
    )
    campaign = rrb.Vertical(
        rrb.Spatial2DView(origin="/campaign/damping", name="Damping ratio vs tunnel speed"),
        rrb.Spatial2DView(origin="/campaign/frequency", name="Frequency vs tunnel speed"),
        rrb.TextLogView(origin="/procedure/log", name="Events"),
        row_shares=[3, 3, 2],
    )
    return rrb.Blueprint(rrb.Horizontal(series, campaign, column_shares=[3, 2]), collapse_panels=True)



def _end(x, unbounded: str) -> str:
    """One end of a V_crit interval: two decimals, or ``unbounded`` for None or an infinite end."""
    return unbounded if x is None or not np.isfinite(x) else f"{x:.2f}"

class _Chart:
    """A small x-y chart drawn in a 2-D view: chart pixels, y up, labelled ticks."""

    W, H = 800.0, 450.0

    def __init__(self, entity: str, x_range, y_range, x_label: str, y_label: str, y_scale: float = 1.0,
                 y_fmt: str = "{:.1f}"):
        self.entity = entity
        self.x0, self.x1 = float(x_range[0]), float(x_range[1])
        self.y0, self.y1 = float(y_range[0]), float(y_range[1])
        self.x_label, self.y_label = x_label, y_label
        self.y_scale, self.y_fmt = y_scale, y_fmt

    def xy(self, x, y) -> np.ndarray:
        x = np.asarray(x, dtype=float)
        y = np.asarray(y, dtype=float) * self.y_scale
        px = (x - self.x0) / (self.x1 - self.x0) * self.W
        py = self.H - (y - self.y0) / (self.y1 - self.y0) * self.H
        return np.column_stack([px, py])

    def draw_axes(self, rec) -> None:
        import rerun as rr

        frame = [[0, 0], [self.W, 0], [self.W, self.H], [0, self.H], [0, 0]]
        rec.log(f"{self.entity}/axes/frame", rr.LineStrips2D([frame], colors=[_GREY], radii=[0.8]), static=True)
        xt = _ticks(self.x0, self.x1)
        yt = _ticks(self.y0, self.y1)
        grid = [[[(x - self.x0) / (self.x1 - self.x0) * self.W, 0],
                 [(x - self.x0) / (self.x1 - self.x0) * self.W, self.H]] for x in xt]
        grid += [[[0, self.H - (y - self.y0) / (self.y1 - self.y0) * self.H],
                  [self.W, self.H - (y - self.y0) / (self.y1 - self.y0) * self.H]] for y in yt]
        rec.log(f"{self.entity}/axes/grid", rr.LineStrips2D(grid, colors=[(60, 60, 60)], radii=[0.3]), static=True)
        xpos = [[(x - self.x0) / (self.x1 - self.x0) * self.W, self.H + 18] for x in xt]
        ypos = [[-30, self.H - (y - self.y0) / (self.y1 - self.y0) * self.H] for y in yt]
        rec.log(f"{self.entity}/axes/x_ticks", rr.Points2D(xpos, labels=[f"{x:g}" for x in xt], radii=[0.5],
                                                              colors=[_GREY], show_labels=True), static=True)
        rec.log(f"{self.entity}/axes/y_ticks", rr.Points2D(ypos, labels=[self.y_fmt.format(y) for y in yt],
                                                              radii=[0.5], colors=[_GREY], show_labels=True), static=True)
        rec.log(f"{self.entity}/axes/labels",
                rr.Points2D([[self.W / 2, self.H + 40], [-70, -20]], labels=[self.x_label, self.y_label],
                            radii=[0.5], colors=[_GREY], show_labels=True), static=True)


def _ticks(a: float, b: float, n: int = 6) -> list[float]:
    span = b - a
    if not span > 0:
        return [a]
    raw = span / n
    mag = 10 ** math.floor(math.log10(raw))
    step = min((m * mag for m in (1, 2, 2.5, 5, 10) if m * mag >= raw), default=10 * mag)
    first = math.ceil(a / step) * step
    return [round(first + i * step, 10) for i in range(int((b - first) / step + 1e-9) + 1)]


class _Series:
    """The columns of one entity gathered until they span ``batch_s`` of device time.

    Batches arrive as arrays, single samples as rows (Python lists: a small array per sample
    would cost more than the sample)."""

    __slots__ = ("names", "t", "v", "rows_t", "rows_v", "t0", "t1", "sent")

    def __init__(self, names: tuple):
        self.names = names
        self.t: list = []
        self.v: list = []
        self.rows_t: list = []
        self.rows_v: list = []
        self.t0: float | None = None
        self.t1 = 0.0
        self.sent = False

    def add(self, t: np.ndarray, v: np.ndarray) -> None:
        self._rows_to_arrays()
        if self.t0 is None:
            self.t0 = float(t[0])
        self.t.append(t)
        self.v.append(v)
        self.t1 = float(t[-1])

    def add_row(self, t: float, row: list) -> None:
        if self.t0 is None:
            self.t0 = t
        self.rows_t.append(t)
        self.rows_v.append(row)
        self.t1 = t

    def _rows_to_arrays(self) -> None:
        if self.rows_t:
            self.t.append(np.asarray(self.rows_t, dtype=float))
            self.v.append(np.asarray(self.rows_v, dtype=float))
            self.rows_t, self.rows_v = [], []

    def span_s(self) -> float:
        return self.t1 - self.t0 if self.t0 is not None else 0.0

    def take(self) -> tuple[np.ndarray, np.ndarray] | None:
        self._rows_to_arrays()
        if not self.t:
            return None
        t, v = np.concatenate(self.t), np.concatenate(self.v)
        self.t, self.v, self.t0 = [], [], None
        return t, v


class LiveView:
    """Stream a run to rerun. Build with :meth:`spawn` (a viewer) or :meth:`to_rrd` (a file, headless).

    Parameters
    ----------
    rec : rerun.RecordingStream
    fields : callable, optional
        ``fields(channel, n) -> names`` for :class:`Sample` channels (the bus's ``fields``).
    v_range_m_s : (low, high)
        Tunnel-speed axis of the campaign charts.
    batch_s : float
        Device time gathered per sensor before one ``send_columns`` [s] (0.25-1 s keeps the
        stream small; the viewer lags by as much).
    viewer : ViewerProcess, optional
        The spawned viewer (watched for its exit).
    notify : callable, optional
        ``notify(reason)`` once when the live view fails (the run records a WARNING event).
    units : iterable of str
        Units of the values streamed (default :data:`STREAMED_UNITS`: pylon accelerations, rotor
        speeds, tunnel speeds, duties: what the blueprint shows). Every other value (the raw
        sensor axes in m/s2, pressures, supply voltage, flags) is in the recording, batched and
        per sample; each streamed entity costs the worker about 0.3 ms per batch.
    link_options : dict, optional
        Watchdog figures for :class:`~whirlrig.rig.live_link.RerunLink`.
    """

    def __init__(self, rec, *, fields=None, v_range_m_s=(6.0, 14.0), batch_s: float = 0.5,
                 viewer: ViewerProcess | None = None, notify: Callable[[str], object] | None = None,
                 units: Iterable[str] = STREAMED_UNITS, link_options: dict | None = None):
        if not 0 < batch_s <= 5:
            raise ValueError(f"batch_s must be in (0, 5] s, got {batch_s}")
        self.link = RerunLink(rec, viewer=viewer, notify=notify, **(link_options or {}))
        self._fields = fields
        self.v_range = (float(v_range_m_s[0]), float(v_range_m_s[1]))
        self.batch_s = float(batch_s)
        self.units = frozenset(units)
        self.prediction = None
        self.points: dict[str, list] = {"backward": [], "forward": []}
        self.v_crit_extrapolated: tuple | None = None
        self._charts: dict[str, _Chart] = {}
        self._series: dict[str, _Series] = {}
        self._routes: dict[tuple, list] = {}
        self.batches = 0
        self.samples = 0
        self._closed = False
        self._make_charts(y_damping=(-1.0, 4.0), y_freq=(0.0, 5.0))
        self.link.submit(lambda r: r.send_blueprint(blueprint()))

    def set_fields(self, fields) -> None:
        """Set ``fields(channel, n) -> names`` for Sample channels (unless one was given)."""
        if self._fields is None:
            self._fields = fields

    def set_notify(self, notify: Callable[[str], object]) -> None:
        """Where a failure is reported (``notify(reason)``), unless one was given."""
        if self.link.notify is None:
            self.link.set_notify(notify)

    @property
    def failed(self) -> str | None:
        """Why the live view stopped (None while it streams)."""
        return self.link.failed

    @property
    def holds_exit(self) -> bool:
        """True when the process's exit may wait on the stream (see :attr:`RerunLink.holds_exit`)."""
        return self.link.holds_exit

    # -- construction ----------------------------------------------------------------------
    @classmethod
    def spawn(cls, application_id: str = "whirl-rig", recording_id: str | None = None, *,
              port: int = DEFAULT_PORT, bind: str = DEFAULT_BIND, executable: str | None = None,
              **kw) -> "LiveView":
        """Start a rerun viewer listening on ``bind:port`` (localhost by default), or use the one
        already listening there, and stream to it. Neither step waits for the viewer."""
        import rerun as rr

        viewer = ViewerProcess(port, bind, executable)
        rec = rr.RecordingStream(application_id, recording_id=recording_id)
        rec.connect_grpc(viewer.url, default_blueprint=blueprint())
        return cls(rec, viewer=viewer, **kw)

    @classmethod
    def to_rrd(cls, path: str | Path, application_id: str = "whirl-rig", recording_id: str | None = None,
               **kw) -> "LiveView":
        """Save the stream to an ``.rrd`` file (open later with ``rerun FILE.rrd``)."""
        import rerun as rr

        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        rec = rr.RecordingStream(application_id, recording_id=recording_id)
        rec.save(str(path), default_blueprint=blueprint())
        # a file never stops answering: it only needs the time to take a backlog at the end
        kw["link_options"] = {"close_timeout_s": 10.0} | dict(kw.get("link_options") or {})
        return cls(rec, **kw)

    def close(self) -> None:
        """Send what is gathered, flush and disconnect, within the link's close timeout. Safe twice."""
        if self._closed:
            return
        self._closed = True
        for entity in list(self._series):
            self._send(entity)
        self.link.close()

    # -- charts ------------------------------------------------------------------------------
    def _make_charts(self, y_damping, y_freq) -> None:
        self._charts["damping"] = _Chart("campaign/damping", self.v_range, y_damping, "tunnel speed [m/s]",
                                         "damping ratio [%]", y_scale=100.0, y_fmt="{:.1f}")
        self._charts["frequency"] = _Chart("campaign/frequency", self.v_range, y_freq, "tunnel speed [m/s]",
                                           "frequency [Hz]", y_fmt="{:.1f}")
        charts = list(self._charts.values())
        self.link.submit(lambda r: [c.draw_axes(r) for c in charts])

    def set_prediction(self, prediction) -> None:
        """Draw the predicted curves and V_crit (a PredictionSummary)."""
        self.prediction = prediction
        zs = np.concatenate([m.damping_ratio for m in prediction.modes]) if prediction.modes else np.zeros(1)
        fs = np.concatenate([m.frequency_hz for m in prediction.modes]) if prediction.modes else np.ones(1)
        zs, fs = zs[np.isfinite(zs)], fs[np.isfinite(fs)]
        y_d = (min(-1.0, 100 * float(zs.min()) - 0.5) if zs.size else -1.0,
               max(1.0, 100 * float(zs.max()) * 1.15) if zs.size else 4.0)
        y_f = (0.0, max(1.0, float(fs.max()) * 1.2) if fs.size else 5.0)
        self._make_charts(y_d, y_f)
        curves = []
        for m in prediction.modes:
            color = _BACKWARD if m.name == "backward" else _FORWARD
            sel = (m.v_m_s >= self.v_range[0]) & (m.v_m_s <= self.v_range[1])
            for key, y in (("damping", m.damping_ratio), ("frequency", m.frequency_hz)):
                ch = self._charts[key]
                curves.append((f"{ch.entity}/predicted/{m.name}", ch.xy(m.v_m_s[sel], y[sel]), color,
                               f"{m.name} (predicted)"))
        vc = prediction.v_crit_m_s
        text = "prediction: V_crit " + (f"{vc:.2f} m/s" if vc else "none in range")

        def draw(rec) -> None:
            import rerun as rr

            for entity, xy, color, label in curves:
                rec.log(entity, rr.LineStrips2D([xy], colors=[color], radii=[1.2], labels=[label]), static=True)
            rec.log("procedure/log", rr.TextLog(text, level="INFO"), static=True)

        self.link.submit(draw)
        if vc is not None:
            self._vline("v_crit_predicted", vc, f"V_crit predicted {vc:.2f} m/s", _BACKWARD)
        self._redraw_points()

    def _vline(self, name: str, v: float, label: str, color) -> None:
        lines = []
        for ch in self._charts.values():
            x = (v - ch.x0) / (ch.x1 - ch.x0) * ch.W
            lines.append((f"{ch.entity}/{name}", [[x, 0], [x, ch.H]]))

        def draw(rec) -> None:
            import rerun as rr

            for entity, xy in lines:
                rec.log(entity, rr.LineStrips2D([xy], colors=[color], radii=[0.8], labels=[label], show_labels=True),
                        static=True)

        self.link.submit(draw)

    def add_assessment(self, assessment) -> None:
        """Add a step's identified modes (an Assessment) to the campaign charts (tunnel steps only: a ground-test
        step, tunnel off, is no point of the damping-against-speed chart)."""
        if getattr(assessment, "phase", "tunnel") == "ground":
            return
        for m in assessment.modes:
            if m.name in self.points:
                self.points[m.name].append((assessment.v_m_s, m.frequency_hz, m.frequency_std_hz,
                                            m.damping_ratio, m.damping_ratio_std))
        if assessment.v_crit_extrapolated_m_s is not None:
            self.v_crit_extrapolated = (assessment.v_crit_extrapolated_m_s, assessment.v_crit_interval_m_s)
            lo_hi = assessment.v_crit_interval_m_s
            extra = f" [{_end(lo_hi[0], '-inf')}, {_end(lo_hi[1], 'inf')}]" if lo_hi else ""   # an end may be unbounded
            self._vline("v_crit_extrapolated", assessment.v_crit_extrapolated_m_s,
                        f"V_crit extrapolated {assessment.v_crit_extrapolated_m_s:.2f}{extra} m/s", _EXTRAP)
        elif getattr(assessment, "v_crit_above_m_s", None) is not None:
            # no crossing in range: the line moves to what the steps exclude, so that an earlier step's
            # crossing is not left standing on the chart
            above = assessment.v_crit_above_m_s
            self.v_crit_extrapolated = (None, assessment.v_crit_interval_m_s)
            self._vline("v_crit_extrapolated", above, f"V_crit extrapolated: no crossing in range, above {above:.2f} m/s",
                        _EXTRAP)
        self._redraw_points()

    def _redraw_points(self) -> None:
        draws = []
        for name, pts in self.points.items():
            if not pts:
                continue
            color = _BACKWARD if name == "backward" else _FORWARD
            a = np.array([[np.nan if x is None else x for x in p] for p in pts], dtype=float)
            v, f, fstd, z, zstd = a.T
            for key, y, ystd, unit in (("damping", z, zstd, "%"), ("frequency", f, fstd, "Hz")):
                ch = self._charts[key]
                scale = 100.0 if key == "damping" else 1.0
                labels = [f"{vi:.2f} m/s: {scale * yi:.3g}" + (f" ± {scale * si:.2g}" if np.isfinite(si) else "")
                          + f" {unit}" for vi, yi, si in zip(v, y, ystd)]
                bars = [np.vstack([ch.xy(vi, yi - si)[0], ch.xy(vi, yi + si)[0]])
                        for vi, yi, si in zip(v, y, ystd) if np.isfinite(si)]
                draws.append((f"{ch.entity}/measured/{name}", ch.xy(v, y), color, labels, bars))

        def draw(rec) -> None:
            import rerun as rr

            for entity, xy, color, labels, bars in draws:
                rec.log(entity, rr.Points2D(xy, colors=[color], radii=[4.0], labels=labels), static=True)
                if bars:
                    rec.log(f"{entity}_std", rr.LineStrips2D(bars, colors=[color], radii=[1.0]), static=True)

        if draws:
            self.link.submit(draw)

    # -- time series -------------------------------------------------------------------------
    def _route(self, channel: str, names: tuple) -> list:
        """``[(entity, column indices, names)]`` of a channel: its values grouped by unit."""
        key = (channel, names)
        r = self._routes.get(key)
        if r is None:
            groups: dict[str, list] = {}
            for j, n in enumerate(names):
                if _unit(str(n)) in self.units:
                    groups.setdefault(series_entity(channel, str(n)), []).append(j)
            r = self._routes[key] = [(e, idx, tuple(names[j] for j in idx)) for e, idx in groups.items()]
        return r

    def _series_of(self, entity: str, names: tuple) -> _Series:
        s = self._series.get(entity)
        if s is None:
            s = self._series[entity] = _Series(names)
        return s

    def _gather(self, channel: str, names: tuple, t_s: np.ndarray, v: np.ndarray) -> None:
        for entity, idx, sub in self._route(channel, names):
            s = self._series_of(entity, sub)
            s.add(t_s, v[:, idx])
            if s.span_s() >= self.batch_s:
                self._send(entity)

    def _gather_row(self, channel: str, names: tuple, t_s: float, row: list) -> None:
        for entity, idx, sub in self._route(channel, names):
            s = self._series_of(entity, sub)
            s.add_row(t_s, [row[j] for j in idx])
            if s.span_s() >= self.batch_s:
                self._send(entity)

    def _send(self, entity: str) -> None:
        s = self._series.get(entity)
        tv = None if s is None else s.take()
        if tv is None:
            return
        t, v = tv
        names, first = s.names, not s.sent
        s.sent = True

        def send(rec) -> None:
            import rerun as rr

            if first:
                rec.log(entity, rr.SeriesLines(names=list(names)), static=True)
            # flat values partitioned into rows: ten times cheaper than handing rerun a 2-D array
            rec.send_columns(entity, indexes=[rr.TimeColumn(TIMELINE, duration=t)],
                             columns=rr.Scalars.columns(scalars=v.ravel()).partition(np.full(len(t), v.shape[1])))

        if self.link.submit(send):
            self.batches += 1

    def __call__(self, item: Sample | SampleBatch) -> None:
        if self._closed:
            return
        if not self.link.alive:
            self.link.check()                 # reports a failure once, then nothing more is done
            return
        if isinstance(item, SampleBatch):
            n = len(item)
            if n == 0:
                return
            v = np.asarray(item.values, dtype=float).reshape(n, -1)
            names = tuple(item.names) or tuple(f"value_{i}" for i in range(v.shape[1]))
            self._gather(item.channel, names, np.asarray(item.t_ns, dtype=np.int64) / NS_PER_S, v)
            self.samples += n
            return
        vals = tuple(item.values)
        names = self._fields(item.channel, len(vals)) if self._fields else tuple(f"value_{i}" for i in range(len(vals)))
        row = [math.nan if x is None else float(x) for x in vals]
        self._gather_row(item.channel, tuple(names), item.t_ns / NS_PER_S, row)
        self.samples += 1

    def on_event(self, event) -> None:
        """Procedure events: state changes to the state timeline, everything but commands to the log."""
        kind = getattr(event.kind, "value", str(event.kind))
        if kind == "command" or self.link.failed is not None:
            return                         # the commands are in the recording; the log shows what matters
        t_s = event.t_ns / NS_PER_S
        state = event.data.get("to", event.state) if kind == "transition" else None
        level = _LEVELS.get(int(getattr(event, "level", 2)), "INFO")
        text = f"[{event.state}] {event.message}"

        def log(rec) -> None:
            import rerun as rr

            rec.set_time(TIMELINE, duration=t_s)
            if state is not None:
                rec.log("procedure/state", rr.StateChange(state=[state]))
            rec.log("procedure/log", rr.TextLog(text, level=level))

        self.link.submit(log)

    def log_text(self, t_ns: int, text: str, level: str = "INFO") -> None:
        def log(rec) -> None:
            import rerun as rr

            rec.set_time(TIMELINE, duration=t_ns / NS_PER_S)
            rec.log("procedure/log", rr.TextLog(text, level=level))

        self.link.submit(log)

    def feed(self, items: Iterable[Sample | SampleBatch]) -> None:
        for it in items:
            self(it)


def read_rrd_series(path: str | Path) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """The time series of an ``.rrd`` file: ``{entity: (t_s (n,), values (n, k))}``.

    Uses rerun-sdk's chunk reader (``rerun.chunk.RrdReader``), which needs nothing beyond
    rerun-sdk itself (pyarrow); rerun's DataFrame queries need ``rerun-sdk[catalog]``.
    """
    import pyarrow as pa
    from rerun.chunk import RrdReader

    parts: dict[str, list] = {}
    for chunk in RrdReader(str(path)).stream():
        if chunk.is_static:
            continue
        rb = chunk.to_record_batch()
        names = rb.schema.names
        if TIMELINE not in names or "Scalars:scalars" not in names:
            continue
        t = rb.column(TIMELINE).cast(pa.int64()).to_numpy(zero_copy_only=False) / NS_PER_S
        col = rb.column("Scalars:scalars")
        flat = col.flatten().to_numpy(zero_copy_only=False).astype(float)
        parts.setdefault(chunk.entity_path, []).append((t, flat.reshape(len(t), -1)))
    out = {}
    for entity, ps in parts.items():
        t = np.concatenate([p[0] for p in ps])
        v = np.concatenate([p[1] for p in ps])
        order = np.argsort(t, kind="stable")
        out[entity] = (t[order], v[order])
    return out

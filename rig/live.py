"""Live view of a run in the rerun viewer (rerun-sdk 0.41), or an ``.rrd`` file headless.

Layout (a blueprint, so the viewer is right on first open):

* left, time series on the ``time`` timeline (device time, s): pylon
  accelerations, rotor speed, tunnel speed measured and set, PWM duty, and the
  procedure state (a state timeline) with its event log;
* right, the campaign: damping ratio and frequency of the backward and forward
  whirl modes against tunnel speed, the measured points with their error bars
  (±1 std) over the predicted curves, and V_crit predicted and extrapolated as
  vertical lines.

A time-series view plots against a timeline, not against tunnel speed, so the
campaign plots are drawn in 2-D views as a small x-y chart (frame, ticks with
labels, curves, points, error bars); their entity coordinates are chart
pixels and every point carries its values in its label.

Samples arrive as a bus consumer (``bus.subscribe(live, name="live", critical=False)``):
batches go in with ``send_columns`` (one call per batch, not one ``log`` per sample).
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Iterable

import numpy as np

from ..base.clock import NS_PER_S
from ..base.samples import Sample, SampleBatch

__all__ = ["LiveView", "blueprint", "TIMELINE"]

TIMELINE = "time"

_BACKWARD = (220, 60, 50)
_FORWARD = (40, 110, 220)
_GREY = (150, 150, 150)
_EXTRAP = (230, 150, 0)


def _path(channel: str) -> str:
    return channel.strip("/").replace(".", "/")


def blueprint():
    """The viewer layout of a run."""
    import rerun.blueprint as rrb

    series = rrb.Vertical(
        rrb.TimeSeriesView(origin="/timeseries/accel", name="Pylon accelerations [rad/s2]"),
        rrb.TimeSeriesView(origin="/timeseries/tach", name="Rotor speed [rpm]"),
        rrb.TimeSeriesView(origin="/timeseries/tunnel", name="Tunnel speed measured / set [m/s]",
                           contents=["$origin/speed_m_s", "$origin/setpoint_m_s", "$origin/speed/**"]),
        rrb.TimeSeriesView(origin="/timeseries/pwm", name="PWM duty [%]",
                           contents=["$origin/status/duty_percent", "$origin/command/duty_percent"]),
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


class LiveView:
    """Stream a run to rerun. Build with :meth:`spawn` (a viewer) or :meth:`to_rrd` (a file, headless).

    Parameters
    ----------
    rec : rerun.RecordingStream
    fields : callable, optional
        ``fields(channel, n) -> names`` for :class:`Sample` channels (the bus's ``fields``).
    v_range_m_s : (low, high)
        Tunnel-speed axis of the campaign charts.
    """

    def __init__(self, rec, *, fields=None, v_range_m_s=(6.0, 14.0)):
        self.rec = rec
        self._fields = fields
        self.v_range = (float(v_range_m_s[0]), float(v_range_m_s[1]))
        self.prediction = None
        self.points: dict[str, list] = {"backward": [], "forward": []}
        self.v_crit_extrapolated: tuple | None = None
        self._charts: dict[str, _Chart] = {}
        self.batches = 0
        self.samples = 0
        self._closed = False
        self._make_charts(y_damping=(-1.0, 4.0), y_freq=(0.0, 5.0))
        rec.send_blueprint(blueprint())

    def set_fields(self, fields) -> None:
        """Set ``fields(channel, n) -> names`` for Sample channels (unless one was given)."""
        if self._fields is None:
            self._fields = fields

    # -- construction ----------------------------------------------------------------------
    @classmethod
    def spawn(cls, application_id: str = "whirl-rig", recording_id: str | None = None, **kw) -> "LiveView":
        """Start (or connect to) a rerun viewer and stream to it."""
        import rerun as rr

        rec = rr.RecordingStream(application_id, recording_id=recording_id)
        rec.spawn(default_blueprint=blueprint())
        return cls(rec, **kw)

    @classmethod
    def to_rrd(cls, path: str | Path, application_id: str = "whirl-rig", recording_id: str | None = None,
               **kw) -> "LiveView":
        """Save the stream to an ``.rrd`` file (open later with ``rerun FILE.rrd``)."""
        import rerun as rr

        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        rec = rr.RecordingStream(application_id, recording_id=recording_id)
        rec.save(str(path), default_blueprint=blueprint())
        return cls(rec, **kw)

    def close(self) -> None:
        """Flush and disconnect. Safe to call twice."""
        if self._closed:
            return
        self._closed = True
        self.rec.flush()
        self.rec.disconnect()

    # -- charts ------------------------------------------------------------------------------
    def _make_charts(self, y_damping, y_freq) -> None:
        self._charts["damping"] = _Chart("campaign/damping", self.v_range, y_damping, "tunnel speed [m/s]",
                                         "damping ratio [%]", y_scale=100.0, y_fmt="{:.1f}")
        self._charts["frequency"] = _Chart("campaign/frequency", self.v_range, y_freq, "tunnel speed [m/s]",
                                           "frequency [Hz]", y_fmt="{:.1f}")
        for c in self._charts.values():
            c.draw_axes(self.rec)

    def set_prediction(self, prediction) -> None:
        """Draw the predicted curves and V_crit (a PredictionSummary)."""
        import rerun as rr

        self.prediction = prediction
        zs = np.concatenate([m.damping_ratio for m in prediction.modes]) if prediction.modes else np.zeros(1)
        fs = np.concatenate([m.frequency_hz for m in prediction.modes]) if prediction.modes else np.ones(1)
        zs, fs = zs[np.isfinite(zs)], fs[np.isfinite(fs)]
        y_d = (min(-1.0, 100 * float(zs.min()) - 0.5) if zs.size else -1.0,
               max(1.0, 100 * float(zs.max()) * 1.15) if zs.size else 4.0)
        y_f = (0.0, max(1.0, float(fs.max()) * 1.2) if fs.size else 5.0)
        self._make_charts(y_d, y_f)
        for m in prediction.modes:
            color = _BACKWARD if m.name == "backward" else _FORWARD
            sel = (m.v_m_s >= self.v_range[0]) & (m.v_m_s <= self.v_range[1])
            for key, y in (("damping", m.damping_ratio), ("frequency", m.frequency_hz)):
                ch = self._charts[key]
                self.rec.log(f"{ch.entity}/predicted/{m.name}",
                             rr.LineStrips2D([ch.xy(m.v_m_s[sel], y[sel])], colors=[color], radii=[1.2],
                                             labels=[f"{m.name} (predicted)"]), static=True)
        if prediction.v_crit_m_s is not None:
            self._vline("v_crit_predicted", prediction.v_crit_m_s, f"V_crit predicted {prediction.v_crit_m_s:.2f} m/s",
                        _BACKWARD)
        self.rec.log("procedure/log", rr.TextLog(
            "prediction: V_crit " + (f"{prediction.v_crit_m_s:.2f} m/s" if prediction.v_crit_m_s else "none in range"),
            level="INFO"), static=True)
        self._redraw_points()

    def _vline(self, name: str, v: float, label: str, color) -> None:
        import rerun as rr

        for ch in self._charts.values():
            x = (v - ch.x0) / (ch.x1 - ch.x0) * ch.W
            self.rec.log(f"{ch.entity}/{name}", rr.LineStrips2D([[[x, 0], [x, ch.H]]], colors=[color], radii=[0.8],
                                                                 labels=[label], show_labels=True), static=True)

    def add_assessment(self, assessment) -> None:
        """Add a step's identified modes (an Assessment) to the campaign charts."""
        for m in assessment.modes:
            if m.name in self.points:
                self.points[m.name].append((assessment.v_m_s, m.frequency_hz, m.frequency_std_hz,
                                            m.damping_ratio, m.damping_ratio_std))
        if assessment.v_crit_extrapolated_m_s is not None:
            self.v_crit_extrapolated = (assessment.v_crit_extrapolated_m_s, assessment.v_crit_interval_m_s)
            lo_hi = assessment.v_crit_interval_m_s
            extra = f" [{lo_hi[0]:.2f}, {lo_hi[1]:.2f}]" if lo_hi else ""
            self._vline("v_crit_extrapolated", assessment.v_crit_extrapolated_m_s,
                        f"V_crit extrapolated {assessment.v_crit_extrapolated_m_s:.2f}{extra} m/s", _EXTRAP)
        self._redraw_points()

    def _redraw_points(self) -> None:
        import rerun as rr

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
                self.rec.log(f"{ch.entity}/measured/{name}",
                             rr.Points2D(ch.xy(v, y), colors=[color], radii=[4.0], labels=labels), static=True)
                bars = [np.vstack([ch.xy(vi, yi - si)[0], ch.xy(vi, yi + si)[0]])
                        for vi, yi, si in zip(v, y, ystd) if np.isfinite(si)]
                if bars:
                    self.rec.log(f"{ch.entity}/measured/{name}_std",
                                 rr.LineStrips2D(bars, colors=[color], radii=[1.0]), static=True)

    # -- time series -------------------------------------------------------------------------
    def __call__(self, item: Sample | SampleBatch) -> None:
        import rerun as rr

        if isinstance(item, SampleBatch):
            n = len(item)
            if n == 0:
                return
            t = np.asarray(item.t_ns, dtype=np.int64) / NS_PER_S
            v = np.asarray(item.values, dtype=float).reshape(n, -1)
            names = tuple(item.names) or tuple(f"value_{i}" for i in range(v.shape[1]))
            base = "timeseries/" + _path(item.channel)
            for j, name in enumerate(names):
                # the pylon's angular accelerations in the main view; raw sensor axes (m/s2) beside it
                path = f"{base}/{name}" if not str(name).endswith("_m_s2") else f"{base}_raw/{name}"
                self.rec.send_columns(path, indexes=[rr.TimeColumn(TIMELINE, duration=t)],
                                      columns=rr.Scalars.columns(scalars=v[:, j]))
            self.batches += 1
            self.samples += n
            return
        vals = tuple(item.values)
        names = self._fields(item.channel, len(vals)) if self._fields else tuple(f"value_{i}" for i in range(len(vals)))
        self.rec.set_time(TIMELINE, duration=item.t_ns / NS_PER_S)
        for name, x in zip(names, vals):
            if x is None or isinstance(x, bool):
                continue
            x = float(x)
            if math.isfinite(x):
                self.rec.log(f"timeseries/{_path(item.channel)}/{name}", rr.Scalars([x]))
        self.samples += 1

    def on_event(self, event) -> None:
        """Procedure events: state changes to the state timeline, everything to the log."""
        import rerun as rr

        self.rec.set_time(TIMELINE, duration=event.t_ns / NS_PER_S)
        kind = getattr(event.kind, "value", str(event.kind))
        if kind == "transition":
            self.rec.log("procedure/state", rr.StateChange(state=[event.data.get("to", event.state)]))
        if kind == "command":
            return                         # the commands are in the recording; the log shows what matters
        level = {"interlock": "ERROR", "device": "WARN", "operator": "WARN", "prompt": "WARN"}.get(kind, "INFO")
        self.rec.log("procedure/log", rr.TextLog(f"[{event.state}] {event.message}", level=level))

    def log_text(self, t_ns: int, text: str, level: str = "INFO") -> None:
        import rerun as rr

        self.rec.set_time(TIMELINE, duration=t_ns / NS_PER_S)
        self.rec.log("procedure/log", rr.TextLog(text, level=level))

    def feed(self, items: Iterable[Sample | SampleBatch]) -> None:
        for it in items:
            self(it)

"""``whirl analyze``: post-process a tunnel-run recording (MCAP), finished or crashed.

For every acquisition window of the recording (one per tunnel-speed step, more
when a step was held) this command

1. reads the pylon pitch and yaw accelerations, the tunnel speed and the rotor
   speed of the window (:class:`~whirlrig.rig.recording.RecordingReader`, which
   reads an unfinished file the same way as a finished one);
2. re-identifies the whirl modes from the raw signals
   (:func:`whirlrig.analysis.identify.identify`) and shows the run's own result
   of that window next to it when the recording holds one
   (``/procedure/assessment``);
3. predicts the whirl modes at the measured speed and rpm from the rig
   description stored in the recording (``rig.yaml`` attachment; ``--rig``
   overrides it) and compares (:func:`whirlrig.analysis.compare.compare_with_prediction`);
4. extrapolates the flutter speed from the steps
   (:func:`whirlrig.analysis.extrapolate.extrapolate_flutter`: decay-rate trend
   and Zimmerman-Weissenburger margin, bootstrap interval);
5. writes figures and a report (``--report DIR``, :mod:`whirlrig.rig.report`)
   and prints a table or one JSON object (``--json``).

The reading and analysis functions (:func:`load_recording`, :func:`step_records`,
:func:`analyze_recording`, :func:`predicted_modes_at`) are also used by
``whirl calibrate``.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from ...analysis.compare import pick_mode
from ...predictions.updating import ModePoint
from ...base.clock import NS_PER_S
from ...base.errors import ConfigError, ModelError, RigError
from ...base.bus import PROCEDURE_TOPICS
from ..recording import TUNNEL_OFF_M_S, ROTOR_STILL_RPM, RecordingError, RecordingReader

__all__ = [
    "RecordingData", "StepRecord", "PredictedPoint", "StepAnalysis", "RecordingAnalysis",
    "load_recording", "step_records", "rig_from_recording", "plan_from_recording", "identify_step",
    "predicted_modes_at", "pylon_modes", "pick_mode", "band_from_predictions", "analyze_recording", "clean_json", "configure", "run",
]

#: Shortest acquisition window worth identifying [s].
MIN_WINDOW_S = 4.0


# ============================================================================ reading a recording

@dataclass
class RecordingData:
    """The sample channels of a recording that the analysis needs, as arrays (time base: the run's clock).

    Attributes
    ----------
    path : str
    reader : RecordingReader
    accel_t_s : ndarray
        Accelerometer sample times [s].
    pitch, yaw : ndarray
        Pylon pitch and yaw angular accelerations [rad/s^2] (the ``pitch*``/``yaw*`` values of the
        accelerometer topic).
    tunnel_t_s, tunnel_v_m_s, tunnel_setpoint_m_s, tunnel_density_kg_m3 : ndarray
        Tunnel readings (empty without a tunnel channel).
    tach_t_s, rpm : ndarray
        Rotor speed readings [rpm] (empty while the rotor is still: the tachometer only reports
        when pulses arrive).
    t_origin_s : float
        First accelerometer time [s]; the figures count time from here.
    """

    path: str
    reader: RecordingReader
    accel_topic: str
    pitch_name: str
    yaw_name: str
    accel_t_s: np.ndarray
    pitch: np.ndarray
    yaw: np.ndarray
    tunnel_t_s: np.ndarray
    tunnel_v_m_s: np.ndarray
    tunnel_setpoint_m_s: np.ndarray
    tunnel_density_kg_m3: np.ndarray
    tach_t_s: np.ndarray
    rpm: np.ndarray
    notes: list = field(default_factory=list)

    @property
    def t_origin_s(self) -> float:
        return float(self.accel_t_s[0]) if self.accel_t_s.size else 0.0

    @property
    def complete(self) -> bool:
        return self.reader.complete


def _find_topic(reader: RecordingReader, *names: str, prefix: bool = False, kinds=("batch", "sample")):
    """(topic, {wanted: field}) of the first sample topic holding all ``names`` (or fields starting with them)."""
    for topic in reader.topics():
        if reader.topic_kind(topic) not in kinds:
            continue
        fields = reader.channel_fields(topic)
        got = {}
        for n in names:
            hit = next((f for f in fields if (f.startswith(n) if prefix else f == n)), None)
            if hit is None:
                break
            got[n] = hit
        if len(got) == len(names):
            return topic, got
    return None, {}


def load_recording(path: str | Path) -> RecordingData:
    """Read the accelerometer, tunnel and tachometer channels of a recording (finished or crashed).

    Raises
    ------
    RecordingError
        The file cannot be read, is not MCAP, or holds no accelerometer channel with pitch and yaw.
    """
    reader = RecordingReader(path)
    topic, f = _find_topic(reader, "pitch", "yaw", prefix=True, kinds=("batch",))
    if topic is None:
        topic, f = _find_topic(reader, "pitch", "yaw", prefix=True)
    if topic is None:
        have = ", ".join(f"{t}({','.join(reader.channel_fields(t))})" for t in reader.topics()) or "no topics"
        raise RecordingError(path, f"no accelerometer channel with pitch and yaw values (found: {have})")
    t_ns, cols = reader.batch(topic)
    notes = []
    if not reader.complete:
        rep = reader.report
        notes.append(f"the recording was not finished (crash or kill): read {rep.messages} messages, "
                     f"{rep.truncated_bytes} trailing bytes dropped")
    ttopic, tf = _find_topic(reader, "speed_m_s")
    if ttopic is not None:
        tt, tc = reader.batch(ttopic)
        tun = (tt / NS_PER_S, tc["speed_m_s"], tc.get("setpoint_m_s", np.full(tt.shape, np.nan)),
               tc.get("density_kg_m3", np.full(tt.shape, np.nan)))
    else:
        tun = (np.zeros(0), np.zeros(0), np.zeros(0), np.zeros(0))
        notes.append("no tunnel channel: the step speeds are the plan's set points")
    rtopic, rf = _find_topic(reader, "rotor_speed_rpm")
    if rtopic is None:
        rtopic, rf = _find_topic(reader, "rpm")
    if rtopic is not None:
        rt, rc = reader.batch(rtopic)
        tach = (rt / NS_PER_S, rc[next(iter(rf.values()))])
    else:
        tach = (np.zeros(0), np.zeros(0))
        notes.append("no tachometer channel: rotor speed unknown (taken as 0 rpm)")
    return RecordingData(str(path), reader, topic, f["pitch"], f["yaw"], t_ns / NS_PER_S,
                         np.asarray(cols[f["pitch"]], float), np.asarray(cols[f["yaw"]], float),
                         *tun, *tach, notes=notes)


@dataclass(frozen=True)
class StepRecord:
    """One acquisition window of a recording with its samples and operating point.

    Attributes
    ----------
    step_index : int
        The plan's step (0-based).
    request_id : int
        The window's id (a held step has several windows).
    v_set_m_s : float
        Tunnel speed set point of the step [m/s].
    t0_s, t1_s : float
        Window [s] (the run's clock).
    v_m_s : float
        Mean measured tunnel speed over the window [m/s] (the set point without a tunnel channel).
    rpm : float
        Mean measured rotor speed [rpm] (0 when no tachometer reading fell in the window).
    air_density_kg_m3 : float or None
    t_s, pitch, yaw : ndarray
        The window's accelerations [s], [rad/s^2].
    source : {"window", "unfinished", "plateau"}
        A ``/procedure/windows`` entry; the window being acquired when the recording stopped;
        or a plateau of constant speed and rpm found in a recording without windows.
    """

    step_index: int
    request_id: int
    v_set_m_s: float
    t0_s: float
    t1_s: float
    v_m_s: float
    rpm: float
    air_density_kg_m3: float | None
    t_s: np.ndarray = field(repr=False)
    pitch: np.ndarray = field(repr=False)
    yaw: np.ndarray = field(repr=False)
    source: str = "window"
    held: bool = False               # a later window of the same step exists (this one was repeated)

    @property
    def duration_s(self) -> float:
        return self.t1_s - self.t0_s


def _mean_in(t: np.ndarray, x: np.ndarray, t0: float, t1: float) -> float | None:
    if t.size == 0:
        return None
    m = (t >= t0) & (t < t1)
    v = x[m]
    v = v[np.isfinite(v)]
    return float(np.mean(v)) if v.size else None


def _state_entries(reader: RecordingReader) -> list[tuple[float, dict]]:
    out = []
    for topic, log_ns, data in reader.raw_messages([PROCEDURE_TOPICS["state"]]):
        try:
            out.append((log_ns / NS_PER_S, json.loads(data)))
        except (ValueError, UnicodeDecodeError):
            continue
    return out


def _plateaus(data: RecordingData, min_s: float = 10.0) -> list[tuple[float, float, float]]:
    """(t0, t1, v) of the stretches of constant tunnel speed and rpm (recordings without windows).

    One-second blocks are grouped while the mean speed stays within 0.2 m/s and the rpm within
    1 % (20 rpm at least) of the group's first block; the first block of a group (the end of the
    transition) is dropped and groups shorter than ``min_s`` after that are ignored.
    """
    t = data.accel_t_s
    if t.size < 2:
        return []
    edges = np.arange(t[0], t[-1], 1.0)
    blocks = []
    for a in edges:
        v = _mean_in(data.tunnel_t_s, data.tunnel_v_m_s, a, a + 1.0)
        r = _mean_in(data.tach_t_s, data.rpm, a, a + 1.0)
        blocks.append((a, 0.0 if v is None else v, 0.0 if r is None else r))
    groups, cur = [], None
    for a, v, r in blocks:
        if cur is not None and abs(v - cur[2]) <= 0.2 and abs(r - cur[3]) <= max(20.0, 0.01 * cur[3]):
            cur[1] = a + 1.0
        else:
            if cur is not None:
                groups.append(cur)
            cur = [a, a + 1.0, v, r]
    if cur is not None:
        groups.append(cur)
    out = []
    for a, b, v, r in groups:
        a2 = a + 1.0
        if b - a2 >= min_s:
            out.append((a2, b, v))
    return out


def step_records(data: RecordingData, min_window_s: float = MIN_WINDOW_S) -> list[StepRecord]:
    """The acquisition windows of the recording with their samples, speed and rpm.

    Windows come from ``/procedure/windows``. When the recording stopped during an acquisition
    (a crash, or Ctrl-C), the last ``ACQUIRE`` state that has no window yet becomes a window up to
    the last sample (``source="unfinished"``) if it is at least ``min_window_s`` long. A recording
    without any window (not written by ``whirl run``) is cut at its plateaus of constant speed and
    rpm (``source="plateau"``).
    """
    wins = [(w.step_index, w.request_id, w.v_set_m_s, w.t0_s, w.t1_s, "window") for w in data.reader.steps()]
    t_end = float(data.accel_t_s[-1]) if data.accel_t_s.size else 0.0
    states = _state_entries(data.reader)
    if states and states[-1][1].get("state") == "ACQUIRE":
        # the machine's window starts when EXCITE is entered (before the tap), ACQUIRE follows
        t_start, st = states[-1]
        if len(states) > 1 and states[-2][1].get("state") == "EXCITE" and states[-2][1].get("step") == st.get("step"):
            t_start = states[-2][0]
        if not any(w[3] >= t_start - 1e-6 for w in wins) and t_end - t_start >= min_window_s:
            step = int(st.get("step") if st.get("step") is not None else -1)
            v_set = next((w[2] for w in wins if w[0] == step), float("nan"))
            wins.append((step, -1, v_set, t_start, t_end + 1e-9, "unfinished"))
    if not wins:
        for i, (a, b, v) in enumerate(_plateaus(data)):
            wins.append((i, i, round(v, 2), a, b, "plateau"))
        if wins:
            data.notes.append("no acquisition windows in the recording: steps taken from the plateaus of "
                              "constant tunnel speed and rotor speed")
    last_of_step = {}
    for w in wins:
        last_of_step[w[0]] = w[1]
    out = []
    for step, rid, v_set, t0, t1, src in wins:
        m = (data.accel_t_s >= t0) & (data.accel_t_s < t1)
        if t1 - t0 < min_window_s or np.count_nonzero(m) < 64:
            data.notes.append(f"step {step + 1} window {rid}: {t1 - t0:.1f} s, {np.count_nonzero(m)} samples: too short, skipped")
            continue
        v = _mean_in(data.tunnel_t_s, data.tunnel_v_m_s, t0, t1)
        if v is None:
            v = v_set
        rpm = _mean_in(data.tach_t_s, data.rpm, t0, t1)
        rho = _mean_in(data.tunnel_t_s, data.tunnel_density_kg_m3, t0, t1)
        out.append(StepRecord(int(step), int(rid), float(v_set), float(t0), float(t1), float(v),
                              0.0 if rpm is None else float(rpm), rho,
                              data.accel_t_s[m], data.pitch[m], data.yaw[m], src, held=last_of_step.get(step) != rid))
    return out


# ============================================================================ rig, plan and prediction

def _drop_none(x):
    if isinstance(x, dict):
        return {k: _drop_none(v) for k, v in x.items() if v is not None}
    if isinstance(x, list):
        return [_drop_none(v) for v in x]
    return x


def _parse_errors() -> tuple:
    import yaml

    return (ValueError, yaml.YAMLError)


_PARSE_ERRORS = _parse_errors()


def _parse_text(name: str, text: str):
    from ...base.config import parse_yaml

    if name.endswith(".json"):
        return json.loads(text)
    return parse_yaml(text)


def rig_dict_from_recording(reader: RecordingReader) -> tuple[dict | None, str]:
    """The rig description stored in a recording: (data, where) or (None, why not).

    Looked up, in order: an attachment ``rig.yaml`` / ``rig.json`` (or any attachment whose name
    contains ``rig`` and ends in .yaml/.yml/.json), then a metadata record ``rig`` with a ``yaml``
    or ``json`` entry.
    """
    names = sorted(reader.attachments)
    order = [n for n in ("rig.yaml", "rig.yml", "rig.json") if n in reader.attachments]
    order += [n for n in names if n not in order and "rig" in n.lower()
              and n.lower().endswith((".yaml", ".yml", ".json"))]
    problems = []
    for n in order:
        try:
            d = _parse_text(n.lower(), reader.attachment_text(n))
        except _PARSE_ERRORS as err:
            problems.append(f"attachment {n}: {type(err).__name__}: {err}")
            continue
        if isinstance(d, dict):
            return d, f"attachment {n}"
    md = reader.metadata.get("rig")
    if md:
        for k in ("yaml", "json"):
            if k in md:
                try:
                    d = _parse_text("." + k, md[k])
                except _PARSE_ERRORS as err:
                    problems.append(f"metadata rig.{k}: {type(err).__name__}: {err}")
                    continue
                if isinstance(d, dict):
                    return d, f"metadata rig.{k}"
    why = "no rig description in the recording (attachment rig.yaml)"
    return None, why + (f"; {'; '.join(problems)}" if problems else "")


def rig_from_recording(reader: RecordingReader, overrides: Sequence[str] = ()):
    """The validated rig stored in the recording, or raise :class:`ConfigError` saying why not."""
    from ...base.config import rig_from_dict

    d, where = rig_dict_from_recording(reader)
    if d is None:
        raise ConfigError(str(reader.path), "rig.yaml", "a rig description attached to the recording "
                          "(or give one with --rig RIG.yaml)", where)
    d = dict(d)
    d.pop("_source", None)
    d.pop("_dir", None)
    source = f"{reader.path} [{where}]"
    try:
        return rig_from_dict(d, source, overrides)
    except ConfigError as first:
        # a dump of a validated rig carries None for absent optional sections: drop them
        try:
            return rig_from_dict(_drop_none(d), source, overrides)
        except ConfigError:
            pass
        # a recording made with an older schema of the devices/sim sections: the prediction does not
        # need them (only the physical description), so try without
        phys = {k: v for k, v in _drop_none(d).items() if k not in ("devices", "sim")}
        try:
            rig = rig_from_dict(phys, source + " (devices and sim sections dropped)", overrides)
        except ConfigError:
            raise first from None
        return rig


def plan_from_recording(reader: RecordingReader) -> dict | None:
    """The plan data stored in the recording (attachment ``plan.yaml``/``plan.json``), or None."""
    for n in sorted(reader.attachments):
        if "plan" in n.lower() and n.lower().endswith((".yaml", ".yml", ".json")):
            try:
                d = _parse_text(n.lower(), reader.attachment_text(n))
            except _PARSE_ERRORS:       # a plan we cannot parse is simply not used
                continue
            if isinstance(d, dict):
                return d
    md = reader.metadata.get("plan")
    if md:
        for k in ("yaml", "json"):
            if k in md:
                try:
                    d = _parse_text("." + k, md[k])
                except _PARSE_ERRORS:
                    continue
                if isinstance(d, dict):
                    return d
    return None


@dataclass(frozen=True)
class PredictedPoint(ModePoint):
    """A predicted pylon mode at one operating point (eigenvalue of ``model.state_space(V, Omega)``).

    ``name`` is ``backward``/``forward`` (the larger whirl phase Delta is the backward mode, as in
    :func:`whirlrig.predictions.predict.predict`), or ``unknown`` with the rotor still (no whirl).
    Fields: ``predictions.updating.ModePoint``.
    """

    def to_json(self) -> dict:
        return {"frequency_hz": self.frequency_hz, "damping_ratio": self.damping_ratio,
                "real_part_1_s": self.real_part_1_s, "phase_deg": _num(self.phase_deg)}


def pylon_modes(ss, rotor_still: bool) -> list[PredictedPoint]:
    """The two pylon modes of a state-space model (``predictions.updating.zero_wind_modes``)."""
    from ...predictions.updating import zero_wind_modes

    return [PredictedPoint(m.name, m.frequency_hz, m.damping_ratio, m.real_part_1_s, m.phase_deg)
            for m in zero_wind_modes(ss, rotor_still)]


def predicted_modes_at(model, v_m_s: float, rpm: float) -> list[PredictedPoint]:
    """Predicted pylon modes at tunnel speed ``v_m_s`` [m/s] and rotor speed ``rpm``.

    With the rotor still (``rpm < 1``) only the structure counts (no aerodynamics of a
    propeller that does not turn, as in the digital twin); a model that cannot evaluate its
    aerodynamics at this point (e.g. the BEMT at zero wind) falls back to the structure too.
    """
    from ...predictions.model import rpm_to_rad_s

    still = rpm < ROTOR_STILL_RPM
    omega = rpm_to_rad_s(max(rpm, 0.0))
    if still:
        ss = model.state_space(float(v_m_s), omega, aero=False)
    else:
        try:
            ss = model.state_space(float(v_m_s), omega)
        except (ModelError, ValueError, ArithmeticError, np.linalg.LinAlgError):
            ss = model.state_space(float(v_m_s), omega, aero=False)
    return pylon_modes(ss, still)


def _num(x):
    if x is None:
        return None
    try:
        x = float(x)
    except (TypeError, ValueError):
        return None
    return x if math.isfinite(x) else None


# ============================================================================ analysis

@dataclass(frozen=True)
class StepAnalysis:
    """One window: what was identified, what was predicted, and what the run itself found."""

    record: StepRecord
    identification: Any = None                   # IdentificationResult or None
    error: str = ""
    predicted: tuple = ()                        # PredictedPoint at the measured V and rpm
    selected: dict = field(default_factory=dict)  # "backward"/"forward" -> Mode used for the extrapolation
    comparison: Any = None                       # analysis.compare.Comparison or None
    run: dict | None = None                      # the run's own assessment (JSON of procedures Assessment)

    @property
    def modes(self) -> tuple:
        return () if self.identification is None else tuple(self.identification.modes)

    def predicted_mode(self, name: str) -> PredictedPoint | None:
        return next((p for p in self.predicted if p.name == name), None)

    def to_json(self) -> dict:
        r = self.record
        ident = self.identification
        return {
            "step": r.step_index, "step_number": r.step_index + 1, "request_id": r.request_id, "source": r.source, "held": r.held,
            "v_set_m_s": _num(r.v_set_m_s), "v_m_s": _num(r.v_m_s), "rpm": _num(r.rpm),
            "air_density_kg_m3": _num(r.air_density_kg_m3), "t0_s": r.t0_s, "t1_s": r.t1_s,
            "method": None if ident is None else ident.method,
            "excitation": None if ident is None else ident.excitation,
            "modes": [m.to_dict() for m in self.modes],
            "selected": {k: (None if m is None else {"frequency_hz": float(m.frequency_hz),
                                                     "damping_ratio": float(m.damping_ratio)})
                         for k, m in self.selected.items()},
            "predicted": {p.name if p.name != "unknown" else f"mode_{i + 1}": p.to_json()
                          for i, p in enumerate(self.predicted)},
            "comparison": None if self.comparison is None else self.comparison.to_dict(),
            "run": self.run,
            "error": self.error,
        }


@dataclass
class RecordingAnalysis:
    """Everything ``whirl analyze`` found in one recording."""

    path: str
    data: RecordingData
    steps: list
    rig: Any = None
    rig_source: str = ""
    model_name: str = ""
    prediction: Any = None                      # predictions.predict.Prediction over V at prediction_rpm
    prediction_rpm: float | None = None
    extrapolation: Any = None                   # analysis.extrapolate.FlutterExtrapolation
    extrapolation_steps: list = field(default_factory=list)   # the StepAnalysis used
    band_hz: tuple = ()
    method: str = "auto"
    notes: list = field(default_factory=list)
    outcome: dict = field(default_factory=dict)

    @property
    def predicted_v_crit_m_s(self) -> float | None:
        return None if self.prediction is None else self.prediction.v_crit_m_s

    @property
    def run_v_crit(self) -> tuple[float | None, tuple | None]:
        """The run's own last extrapolated V_crit and interval (from its assessments)."""
        for a in reversed(self.data.reader.assessments()):
            if a.get("v_crit_extrapolated_m_s") is not None:
                iv = a.get("v_crit_interval_m_s")
                return float(a["v_crit_extrapolated_m_s"]), (None if iv is None else tuple(iv))
        return None, None

    def to_json(self) -> dict:
        ex = self.extrapolation
        run_vc, run_iv = self.run_v_crit

        def fit(t):
            if t is None:
                return None
            return {"v_crit_m_s": _num(t.v_crit_m_s), "interval_m_s": [_num(x) for x in t.interval_m_s],
                    "coefficients": [float(c) for c in t.coefficients], "variable": t.variable, "note": t.note}

        rep = self.data.reader.report
        return {
            "recording": self.path,
            "complete": rep.complete,
            "recovery": {"messages": rep.messages, "truncated_bytes": rep.truncated_bytes,
                         "bad_chunks": rep.bad_chunks, "problems": list(rep.problems)},
            "rig": None if self.rig is None else self.rig.name, "rig_source": self.rig_source,
            "model": self.model_name, "method": self.method, "band_hz": list(self.band_hz),
            "outcome": self.outcome or None,
            "steps": [s.to_json() for s in self.steps],
            "v_crit": {
                "extrapolated_m_s": None if ex is None else _num(ex.v_crit_m_s),
                "interval_m_s": None if ex is None else [_num(x) for x in ex.interval_m_s],
                "method": None if ex is None else ex.method,
                "confidence": None if ex is None else ex.confidence,
                "message": None if ex is None else ex.message,
                "decay_rate": None if ex is None else fit(ex.decay_rate),
                "zimmerman_weissenburger": None if ex is None else fit(ex.flutter_margin),
                "steps_used": [s.record.request_id for s in self.extrapolation_steps],
                "predicted_m_s": _num(self.predicted_v_crit_m_s),
                "predicted_mode": None if self.prediction is None else self.prediction.critical_mode,
                "prediction_rpm": _num(self.prediction_rpm),
                "run_extrapolated_m_s": _num(run_vc),
                "run_interval_m_s": None if run_iv is None else [_num(x) for x in run_iv],
            },
            "notes": list(self.notes),
        }


def identify_step(rec: StepRecord, *, method: str = "auto", band_hz: tuple | None = None,
                  rotation: str = "ccw_from_front", predicted: Sequence = (), taps_s: Sequence | None = None):
    """Identify the modes of one window: ``(IdentificationResult, "")`` or ``(None, why not)``.

    The window's channels are the accelerometers' pitch and yaw angular accelerations; the mean
    measured rotor speed has its orders removed; ``predicted`` (the modes predicted at the
    window's speed) makes ``result.backward``/``.forward`` the modes nearest them.
    """
    from ...analysis.identify import identify

    kw = {"method": method, "rotation": rotation, "channel_kinds": {"pitch": "acceleration", "yaw": "acceleration"},
          "prediction": [dict(frequency_hz=p.frequency_hz, damping_ratio=p.damping_ratio, whirl=p.name)
                         for p in predicted if p.name in ("backward", "forward")]}
    if rec.rpm >= ROTOR_STILL_RPM:
        kw["rpm"] = float(rec.rpm)
    if taps_s:
        kw["taps_s"] = list(taps_s)
    if band_hz is not None:
        kw["band_hz"] = tuple(band_hz)
    try:
        return identify(rec.t_s, {"pitch": rec.pitch, "yaw": rec.yaw}, **kw), ""
    except (ValueError, RigError, np.linalg.LinAlgError, FloatingPointError, ArithmeticError) as err:
        return None, f"identification failed: {err}"


def _select(ident, predicted: Sequence[PredictedPoint], rpm: float) -> dict:
    """The backward and forward estimate of a window (:func:`pick_mode` per whirl tag). Without
    tags (rotor still, or a classification that failed) the lowest mode is called ``backward``
    and the next ``forward``, as :meth:`StepModes.from_modes` does."""
    out = {"backward": None, "forward": None}
    if ident is None or not ident.modes:
        return out
    modes = ident.modes
    free = ident.excitation == "free_decay"
    for tag in out:
        p = next((x for x in predicted if x.name == tag), None)
        if ident.prediction:        # the mode nearest the prediction (IdentificationResult.pick)
            out[tag] = ident.pick(tag)
        else:
            out[tag] = pick_mode([m for m in modes if m.whirl == tag], None if p is None else p.frequency_hz, free)
    if out["backward"] is None and out["forward"] is None and rpm >= ROTOR_STILL_RPM:
        from ...analysis.extrapolate import StepModes

        sm = StepModes.from_modes(0.0, rpm, modes)
        out = {"backward": sm.backward, "forward": sm.forward}
    return out


def _critical_curve(model, steps, rpm: float, step_m_s: float = 0.1):
    """The predicted backward mode over speed, from the slowest step to well past the fastest
    (the model-informed extrapolation's curve), or None without a model."""
    if model is None or not steps:
        return None
    from ...predictions.model import rpm_to_rad_s
    from ...predictions.predict import predict

    v = [s.record.v_m_s for s in steps]
    grid = np.arange(max(0.0, min(v) - 1.0), 1.6 * max(v) + step_m_s, step_m_s)
    try:
        pred = predict(model, grid, rpm_to_rad_s(rpm), rpm=rpm)
    except (ModelError, ValueError, ArithmeticError, np.linalg.LinAlgError):
        return None
    return next((m for m in pred.modes if m.name == "backward"), None)


def band_from_predictions(points: Sequence, lo_factor: float = 0.6, hi_factor: float = 1.5,
                          floor_hz: float = 0.3) -> tuple | None:
    """An identification band [Hz] around the predicted pylon modes: ``[0.6 f_min, 1.5 f_max]``.

    Wide enough for a model that is off by ~30 % in stiffness (15 % in frequency), narrow enough
    to keep the rotor lines (1P = rpm / 60, 33 Hz at 2000 rpm) and low-frequency drift out. None
    without predicted modes.
    """
    f = [float(p.frequency_hz) for p in points if p.frequency_hz and math.isfinite(p.frequency_hz)]
    if not f:
        return None
    return (round(max(floor_hz, lo_factor * min(f)), 2), round(hi_factor * max(f), 2))


def _sim_tap_times(plan: dict | None, rec: StepRecord) -> list[float] | None:
    """The twin's exciter taps at the window start, then every ``interval_s`` (the procedure's
    ``sim_tap``); None for other excitations (the identification finds operator taps)."""
    exc = ((plan or {}).get("acquisition") or {}).get("excitation") or {}
    if exc.get("kind") != "sim_tap" or rec.source != "window":
        return None
    n = int(exc.get("taps") or 1)
    dt = float(exc.get("interval_s") or 0.0)
    return [rec.t0_s + k * dt for k in range(n)]


def _plan_settings(plan: dict | None) -> tuple[str | None, tuple | None]:
    if not plan:
        return None, None
    acq = plan.get("acquisition") or {}
    band = acq.get("band_hz")
    return acq.get("method"), (tuple(float(x) for x in band) if band else None)


def analyze_recording(path: str | Path, *, rig=None, overrides: Sequence[str] = (), method: str | None = None,
                      band_hz: tuple | None = None, flexible: bool | None = None, predict_curves: bool = True,
                      v_step_m_s: float = 0.25, n_bootstrap: int = 1000, with_prediction: bool = True,
                      min_window_s: float = MIN_WINDOW_S) -> RecordingAnalysis:
    """Analyse a tunnel-run recording (module docstring).

    Parameters
    ----------
    path : recording (MCAP, finished or unfinished)
    rig : validated rig, optional
        Overrides the rig description stored in the recording.
    overrides : ``KEY=VALUE`` strings applied to the recording's rig (ignored with ``rig``).
    method, band_hz : identification method and band [Hz] (default: the plan's, else ``auto``
        and the identification's default band).
    flexible : blade model of the prediction (None: the rig's choice; False: rigid blades).
    predict_curves : also predict the modes over a speed range at the run's rotor speed.
    v_step_m_s : speed step of that range [m/s].
    with_prediction : False skips every prediction (no rig needed).
    """
    from ...analysis.compare import compare_with_prediction
    from ...analysis.extrapolate import StepModes, extrapolate_flutter

    data = load_recording(path)
    res = RecordingAnalysis(str(path), data, [], notes=data.notes)
    res.outcome = dict(data.reader.metadata.get("outcome", {}))
    plan = plan_from_recording(data.reader)
    plan_method, plan_band = _plan_settings(plan)
    res.method = method or plan_method or "auto"
    res.band_hz = tuple(band_hz) if band_hz is not None else (plan_band or ())

    # --- rig and model
    model = None
    rotation = "ccw_from_front"
    if with_prediction:
        if rig is None:
            try:
                rig = rig_from_recording(data.reader, overrides)
                res.rig_source = f"recording ({rig_dict_from_recording(data.reader)[1]})"
            except ConfigError as err:
                res.notes.append(f"no prediction: {err}")
                rig = None
        else:
            res.rig_source = str(rig.get("_source", "--rig"))
        if rig is not None:
            from ...predictions.model import build_model

            try:
                model = build_model(rig, flexible=flexible)
                res.model_name = model.name
            except (ModelError, ValueError, ArithmeticError, ImportError) as err:
                res.notes.append(f"no prediction: the model cannot be built: {err}")
                model = None
    res.rig = rig
    if rig is not None:
        rotation = str(rig.operating.rotation)

    # --- every window: predict at the measured point, identify, compare
    assessments = {int(a.get("request_id", -1)): a for a in data.reader.assessments()}
    records = step_records(data, min_window_s)
    predicted_of = []
    for rec in records:
        predicted: list = []
        if model is not None:
            try:
                predicted = predicted_modes_at(model, rec.v_m_s, rec.rpm)
            except (ModelError, ValueError, ArithmeticError, np.linalg.LinAlgError) as e:
                res.notes.append(f"step {rec.step_index + 1}: no prediction at {rec.v_m_s:.2f} m/s, "
                                 f"{rec.rpm:.0f} rpm: {e}")
        predicted_of.append(predicted)
    if not res.band_hz:
        auto = band_from_predictions([p for ps in predicted_of for p in ps])
        if auto is not None:
            res.band_hz = auto
            res.notes.append(f"identification band {auto[0]:.2f}-{auto[1]:.2f} Hz from the predicted pylon "
                             f"modes (no band in the recording's plan; --band to choose)")
    from ..progress import tracked

    for rec, predicted in tracked(list(zip(records, predicted_of)), "whirl analyze: identifying steps"):
        ident, err = identify_step(rec, method=res.method, band_hz=res.band_hz or None, rotation=rotation,
                                   predicted=predicted, taps_s=_sim_tap_times(plan, rec))
        modes = () if ident is None else ident.modes
        sel = _select(ident, predicted, rec.rpm)
        comp = None
        if modes and predicted:
            try:
                comp = compare_with_prediction(modes, predicted)
            except ValueError as e:
                res.notes.append(f"step {rec.step_index + 1}: comparison failed: {e}")
        res.steps.append(StepAnalysis(rec, ident, err, tuple(predicted), sel, comp, assessments.get(rec.request_id)))

    # --- extrapolation: the last window of each step in the tunnel, at the run's main rotor speed
    wind = [s for s in res.steps if s.record.v_m_s >= TUNNEL_OFF_M_S and not s.record.held
            and s.selected.get("backward") is not None]
    rpm_main = float(np.median([s.record.rpm for s in wind])) if wind else None
    if rpm_main is not None:
        keep = [s for s in wind if abs(s.record.rpm - rpm_main) <= max(0.02 * rpm_main, 20.0)]
        if len(keep) < len(wind):
            res.notes.append(f"extrapolation at {rpm_main:.0f} rpm only: {len(wind) - len(keep)} step(s) at "
                             f"another rotor speed left out")
        wind = keep
    res.extrapolation_steps = wind
    if len({round(s.record.v_m_s, 1) for s in wind}) >= 2:
        rho = [s.record.air_density_kg_m3 for s in wind if s.record.air_density_kg_m3]
        sm = [StepModes(s.record.v_m_s, s.record.rpm, s.selected.get("backward"), s.selected.get("forward"),
                        s.record.air_density_kg_m3 or None) for s in wind]
        kw = {"n_bootstrap": n_bootstrap}
        if rho:
            kw["air_density_kg_m3"] = float(np.mean(rho))
        curve = _critical_curve(model, wind, rpm_main)
        if curve is not None:        # model-informed extrapolation on the prediction's own curve
            kw["prediction"] = curve
        try:
            res.extrapolation = extrapolate_flutter(sm, **kw)
        except ValueError as e:
            res.notes.append(f"no extrapolation: {e}")
    else:
        res.notes.append("no extrapolation: fewer than two tunnel speeds with an identified backward mode")

    # --- predicted curves over the speed range at the run's rotor speed
    if model is not None and predict_curves:
        from ...predictions.model import rpm_to_rad_s
        from ...predictions.predict import predict

        rpm = rpm_main if rpm_main is not None else float(rig.operating.rotor_speed_rpm)
        vs = [s.record.v_m_s for s in res.steps if s.record.v_m_s >= TUNNEL_OFF_M_S]
        op = rig.operating
        lo = min([float(op.free_stream_min_m_s)] + vs)
        hi = max([float(op.free_stream_max_m_s)] + [v + 1.0 for v in vs])
        ex = res.extrapolation
        if ex is not None and ex.v_crit_m_s is not None and math.isfinite(ex.v_crit_m_s):
            hi = max(hi, min(ex.v_crit_m_s + 1.0, 2.0 * hi))
        lo = max(0.0, math.floor(lo / v_step_m_s) * v_step_m_s - v_step_m_s)
        grid = np.arange(lo, hi + 0.5 * v_step_m_s, v_step_m_s)
        try:
            res.prediction = predict(model, grid, rpm_to_rad_s(rpm), rpm=rpm)
            res.prediction_rpm = rpm
        except (ModelError, ValueError, ArithmeticError, np.linalg.LinAlgError) as e:
            res.notes.append(f"no predicted curves at {rpm:.0f} rpm: {e}")
    return res


# ============================================================================ CLI

def configure(p):
    p.description = ("Post-process a tunnel-run recording (MCAP; also one that was never closed): per "
                     "acquisition window the modes re-identified from the raw pitch and yaw accelerations "
                     "(and the run's own result) against the prediction at the measured speed and rpm, "
                     "the extrapolated flutter speed with its interval, figures and a report.")
    p.add_argument("recording", metavar="RECORDING.mcap", help="recording written by 'whirl run --record'")
    p.add_argument("--rig", dest="config", metavar="RIG.yaml",
                   help="rig description for the prediction (default: the one stored in the recording)")
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                   help="override one rig value (repeatable), e.g. --set pylon.length_m=0.12")
    p.add_argument("--report", metavar="DIR", help="write the figures (PNG) and report.md to DIR")
    p.add_argument("--html", action="store_true", help="with --report: also write report.html")
    p.add_argument("--json", action="store_true", help="print one JSON object instead of the table")
    p.add_argument("--method", choices=("auto", "era", "logdec", "ssi", "rdt"),
                   help="identification method (default: the plan's, else auto)")
    p.add_argument("--band", nargs=2, type=float, metavar=("LO", "HI"),
                   help="identification band in Hz (default: the plan's band)")
    p.add_argument("--rigid-blades", action="store_true",
                   help="predict with the rigid-blade model (fast) instead of the rig's model")
    p.add_argument("--no-prediction", action="store_true", help="identification and extrapolation only")
    p.add_argument("--v-step", type=float, default=0.25, metavar="M_S",
                   help="speed step of the predicted curves in m/s (default 0.25)")


def _fmt(x, spec=".3f", none="-"):
    return none if x is None or (isinstance(x, float) and not math.isfinite(x)) else format(x, spec)


def print_table(res: RecordingAnalysis) -> None:
    rep = res.data.reader.report
    state = "complete" if rep.complete else f"UNFINISHED (recovered {rep.messages} messages)"
    print(f"recording {res.path}: {state}; {len(res.steps)} windows")
    if res.rig is not None:
        print(f"rig {res.rig.name} from {res.rig_source}; {res.model_name} model")
    print(f"{'step':>4} {'V m/s':>6} {'rpm':>6} | {'mode':>8} {'f Hz':>7} {'+-':>6} {'zeta %':>7} {'+-':>6} |"
          f" {'pred f':>7} {'pred z%':>7} | {'run f':>7} {'run z%':>7}")
    for s in res.steps:
        r = s.record
        head = f"{r.step_index + 1:>4} {r.v_m_s:6.2f} {r.rpm:6.0f}"
        if s.error or not s.modes:
            print(f"{head} | {s.error or 'no mode identified'}")
            continue
        run_modes = {m.get("name"): m for m in (s.run or {}).get("modes", [])}
        for m in s.modes:
            chosen = s.selected.get(m.whirl) is m
            p = s.predicted_mode(m.whirl) if chosen else None
            rm = run_modes.get(m.whirl) if chosen else None
            print(f"{head} | {m.whirl if chosen else 'other':>8} {m.frequency_hz:7.3f} {_fmt(m.frequency_std_hz, '6.4f'):>6} "
                  f"{100 * m.damping_ratio:7.3f} {_fmt(None if m.damping_ratio_std is None else 100 * m.damping_ratio_std, '6.3f'):>6} |"
                  f" {_fmt(None if p is None else p.frequency_hz, '7.3f'):>7} "
                  f"{_fmt(None if p is None else 100 * p.damping_ratio, '7.3f'):>7} |"
                  f" {_fmt(None if rm is None else rm.get('frequency_hz'), '7.3f'):>7} "
                  f"{_fmt(None if rm is None or rm.get('damping_ratio') is None else 100 * rm['damping_ratio'], '7.3f'):>7}")
            head = " " * len(head)
    ex = res.extrapolation
    print()
    if ex is not None and ex.v_crit_m_s is not None:
        lo, hi = ex.interval_m_s
        print(f"extrapolated V_crit = {ex.v_crit_m_s:.2f} m/s, {100 * ex.confidence:.0f} % interval "
              f"[{_fmt(lo, '.2f')}, {_fmt(hi, '.2f', 'inf')}] ({ex.message})")
    elif ex is not None:
        print(f"extrapolated V_crit: none ({ex.message})")
    if res.prediction is not None:
        vc = res.prediction.v_crit_m_s
        print(f"predicted V_crit = {_fmt(vc, '.2f', 'none in range')} m/s at {res.prediction_rpm:.0f} rpm "
              f"({res.model_name})")
    run_vc, run_iv = res.run_v_crit
    if run_vc is not None:
        print(f"the run's own extrapolation: V_crit = {run_vc:.2f} m/s")
    for n in res.notes:
        print(f"note: {n}")


def run(args) -> int:
    from ._common import option_number
    from ._paths import input_file, output_dir

    input_file(args.recording, "recording")
    if args.report:
        output_dir(args.report, "--report")
    rig = None
    if args.config and not args.no_prediction:
        from ...base.config import load_rig

        rig = load_rig(args.config, args.overrides)
    if args.band is not None and not (0 < args.band[0] < args.band[1] < math.inf):
        raise ConfigError("--band", "band", "0 < LO < HI in Hz", args.band)
    option_number(args.v_step, "--v-step", "m_s", minimum=0.01, maximum=10.0,
                  why="the speed step of the predicted curves")
    res = analyze_recording(args.recording, rig=rig, overrides=args.overrides, method=args.method,
                            band_hz=tuple(args.band) if args.band else None,
                            flexible=False if args.rigid_blades else None, v_step_m_s=args.v_step,
                            with_prediction=not args.no_prediction)
    files = []
    if args.report:
        from ..report import write_analysis_report

        files = write_analysis_report(res, args.report, html=args.html)
    if args.json:
        out = res.to_json()
        out["report"] = None if not args.report else {"dir": str(args.report), "files": [str(f) for f in files]}
        print(json.dumps(clean_json(out), indent=1, allow_nan=False))
        return 0
    print_table(res)
    if files:
        print("report: " + ", ".join(str(f) for f in files))
    return 0


def clean_json(o):
    """``o`` with numpy scalars and arrays made plain and non-finite floats made ``None`` (strict JSON)."""
    if isinstance(o, dict):
        return {str(k): clean_json(v) for k, v in o.items()}
    if isinstance(o, (list, tuple)):
        return [clean_json(v) for v in o]
    if isinstance(o, np.ndarray):
        return [clean_json(v) for v in o.tolist()]
    if isinstance(o, np.generic):
        o = o.item()
    if isinstance(o, float):
        return o if math.isfinite(o) else None
    if o is None or isinstance(o, (str, int, bool)):
        return o
    return str(o)

"""A recorded run, opened for reading: :class:`Recording` (finished or crashed).

``Recording.open(path)`` reads the file the way :class:`~whirlrig.rig.recording.RecordingReader`
does (every complete record; a killed run's file reads like a finished one) and gives, on the
run's clock:

* the acquisition windows of the procedure's steps with their samples, speed and rpm
  (:meth:`Recording.steps`, :class:`StepRecord`);
* any sample channel as numpy arrays (:meth:`Recording.channels`) or a topic as a pandas
  DataFrame (:meth:`Recording.frame`, if pandas is installed);
* the rig (:meth:`Recording.rig`), the plan (:attr:`Recording.plan_data`, :meth:`Recording.plan`)
  and the run's predictions (:attr:`Recording.prediction`, the prior; :attr:`Recording.updated_prediction`
  and :meth:`Recording.rig` with ``updated=True``, what the ground test updated) stored in it;
* the events, the run's own step assessments, its metadata and its outcome.

:func:`whirlrig.rig.offline.analyze` and :func:`whirlrig.rig.calibration.calibrate` work on it.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path
from typing import Sequence

import numpy as np

from ..base.bus import PROCEDURE_TOPICS
from ..base.clock import NS_PER_S
from ..base.errors import ConfigError
from ..base.schema import plain_data
from .recording import RecordingError, RecordingReader, read_channels

__all__ = ["Recording", "StepRecord", "MIN_WINDOW_S"]

#: Shortest acquisition window worth identifying [s].
MIN_WINDOW_S = 4.0
#: The prediction the run computed (``procedures.sinks.PREDICTION_ATTACHMENT``).
_PREDICTION = "prediction.json"
#: The ground test's updated prediction and rig (``procedures.sinks.UPDATED_*_ATTACHMENT``).
_UPDATED_PREDICTION = "prediction.updated.json"
_UPDATED_RIG = "rig.updated.yaml"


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


def _mean_in(t: np.ndarray, x: np.ndarray, t0: float, t1: float) -> float | None:
    if t.size == 0:
        return None
    m = (t >= t0) & (t < t1)
    v = x[m]
    v = v[np.isfinite(v)]
    return float(np.mean(v)) if v.size else None


def _parse_errors() -> tuple:
    import yaml

    return (ValueError, yaml.YAMLError)


_PARSE_ERRORS = _parse_errors()


def _parse_text(name: str, text: str):
    from ..base.config import parse_yaml

    if name.endswith(".json"):
        return json.loads(text)
    return parse_yaml(text)


class Recording:
    """A recording of a run, finished or crashed (module docstring). Open it with :meth:`open`.

    Attributes
    ----------
    path : str
    reader : RecordingReader
        The file's records (topics, metadata, attachments, raw messages).
    notes : list of str
        What reading the analysis channels found missing or unusual (an unfinished file, no
        tunnel or tachometer channel), filled when they are first read.
    """

    def __init__(self, reader: RecordingReader):
        self.reader = reader
        self.path = str(reader.path)
        self.notes: list = []
        self._steps: dict = {}

    @classmethod
    def open(cls, path: str | os.PathLike) -> "Recording":
        """Read ``path`` (MCAP, finished or unfinished). Raises RecordingError if it cannot be read."""
        return cls(RecordingReader(path))

    # ------------------------------------------------------------------ what the file holds
    @property
    def complete(self) -> bool:
        """The writer finished the file (a crashed run's file is read all the same)."""
        return self.reader.complete

    @property
    def metadata(self) -> dict:
        return self.reader.metadata

    @property
    def outcome(self) -> dict:
        """How the run ended (metadata ``outcome``: outcome, exit_code, reason, final_state, ...); {} if unknown."""
        return dict(self.reader.metadata.get("outcome", {}))

    def topics(self) -> list[str]:
        return self.reader.topics()

    def events(self) -> list[dict]:
        """The procedure's events (JSON), in order."""
        return self.reader.events()

    def assessments(self) -> list[dict]:
        """The run's own step assessments (JSON of ``procedures.commands.Assessment``), in order."""
        return self.reader.assessments()

    # ------------------------------------------------------------------ channels as arrays
    def channels(self, *names: str, step: int | None = None, window: tuple | None = None) -> tuple[np.ndarray, dict]:
        """Sample channels as arrays: ``(t_s, {name: values})`` (:func:`~whirlrig.rig.recording.read_channels`:
        a value name, a unique prefix such as ``"pitch"``, or ``"accel.pitch_acc_rad_s2"``; ``step`` its
        acquisition window; other topics interpolated onto the first one's times)."""
        return read_channels(self.reader, names, step=step, window=window)

    def arrays(self, topic: str) -> tuple[np.ndarray, dict]:
        """Every sample of a topic (``/accel``, ``/tach/rpm``, ``/tunnel``, ...): ``(t_s, {field: values})``."""
        t_ns, cols = self.reader.batch(topic)
        return t_ns / NS_PER_S, dict(cols)

    def frame(self, topic: str):
        """A topic's samples as a pandas DataFrame indexed by time [s] (needs pandas, not a dependency)."""
        try:
            import pandas as pd
        except ImportError as err:
            raise ImportError("Recording.frame needs pandas (pip install pandas); Recording.arrays gives numpy "
                              "arrays") from err
        t_s, cols = self.arrays(topic)
        return pd.DataFrame(cols, index=pd.Index(t_s, name="t_s"))

    # ------------------------------------------------------------------ the analysis channels
    @cached_property
    def _accel(self) -> tuple:
        r = self.reader
        topic, f = _find_topic(r, "pitch", "yaw", prefix=True, kinds=("batch",))
        if topic is None:
            topic, f = _find_topic(r, "pitch", "yaw", prefix=True)
        if topic is None:
            have = ", ".join(f"{t}({','.join(r.channel_fields(t))})" for t in r.topics()) or "no topics"
            raise RecordingError(self.path, f"no accelerometer channel with pitch and yaw values (found: {have})")
        t_ns, cols = r.batch(topic)
        if not r.complete:
            rep = r.report
            self.notes.append(f"the recording was not finished (crash or kill): read {rep.messages} messages, "
                              f"{rep.truncated_bytes} trailing bytes dropped")
        return (topic, f["pitch"], f["yaw"], t_ns / NS_PER_S, np.asarray(cols[f["pitch"]], float),
                np.asarray(cols[f["yaw"]], float))

    @cached_property
    def _tunnel(self) -> tuple:
        ttopic, _ = _find_topic(self.reader, "speed_m_s")
        if ttopic is None:
            self.notes.append("no tunnel channel: the step speeds are the plan's set points")
            return np.zeros(0), np.zeros(0), np.zeros(0), np.zeros(0)
        tt, tc = self.reader.batch(ttopic)
        return (tt / NS_PER_S, tc["speed_m_s"], tc.get("setpoint_m_s", np.full(tt.shape, np.nan)),
                tc.get("density_kg_m3", np.full(tt.shape, np.nan)))

    @cached_property
    def _tach(self) -> tuple:
        rtopic, rf = _find_topic(self.reader, "rotor_speed_rpm")
        if rtopic is None:
            rtopic, rf = _find_topic(self.reader, "rpm")
        if rtopic is None:
            self.notes.append("no tachometer channel: rotor speed unknown (taken as 0 rpm)")
            return np.zeros(0), np.zeros(0)
        rt, rc = self.reader.batch(rtopic)
        return rt / NS_PER_S, rc[next(iter(rf.values()))]

    def load(self) -> "Recording":
        """Read the channels the analysis needs (pylon accelerations, tunnel, rotor speed) now; raises
        RecordingError without an accelerometer channel holding pitch and yaw values."""
        self._accel, self._tunnel, self._tach       # noqa: B018 - cached on first access
        return self

    accel_topic = property(lambda self: self._accel[0], doc="topic of the pylon accelerations")
    pitch_name = property(lambda self: self._accel[1])
    yaw_name = property(lambda self: self._accel[2])
    accel_t_s = property(lambda self: self._accel[3], doc="accelerometer sample times [s]")
    pitch = property(lambda self: self._accel[4], doc="pylon pitch angular acceleration [rad/s^2]")
    yaw = property(lambda self: self._accel[5], doc="pylon yaw angular acceleration [rad/s^2]")
    tunnel_t_s = property(lambda self: self._tunnel[0])
    tunnel_v_m_s = property(lambda self: self._tunnel[1], doc="measured tunnel speed [m/s]")
    tunnel_setpoint_m_s = property(lambda self: self._tunnel[2])
    tunnel_density_kg_m3 = property(lambda self: self._tunnel[3])
    tach_t_s = property(lambda self: self._tach[0])
    rpm = property(lambda self: self._tach[1], doc="rotor speed [rpm] (empty while the rotor is still)")

    @property
    def t_origin_s(self) -> float:
        """First accelerometer time [s]; the figures count time from here."""
        return float(self.accel_t_s[0]) if self.accel_t_s.size else 0.0

    # ------------------------------------------------------------------ the steps
    def steps(self, min_window_s: float = MIN_WINDOW_S) -> list[StepRecord]:
        """The acquisition windows with their samples, speed and rpm (:meth:`step_notes` says what was skipped).

        Windows come from ``/procedure/windows``. When the recording stopped during an acquisition
        (a crash, or Ctrl-C), the last ``ACQUIRE`` state that has no window yet becomes a window up
        to the last sample (``source="unfinished"``) if it is at least ``min_window_s`` long. A
        recording without any window (not written by ``whirl run``) is cut at its plateaus of
        constant speed and rpm (``source="plateau"``).
        """
        return self._windows(min_window_s)[0]

    def step_notes(self, min_window_s: float = MIN_WINDOW_S) -> list[str]:
        """What :meth:`steps` noted: windows too short, steps taken from plateaus."""
        return self._windows(min_window_s)[1]

    def _windows(self, min_window_s: float) -> tuple[list, list]:
        key = float(min_window_s)
        if key not in self._steps:
            self._steps[key] = self._cut(key)
        return self._steps[key]

    def _state_entries(self) -> list[tuple[float, dict]]:
        out = []
        for _topic, log_ns, data in self.reader.raw_messages([PROCEDURE_TOPICS["state"]]):
            try:
                out.append((log_ns / NS_PER_S, json.loads(data)))
            except (ValueError, UnicodeDecodeError):
                continue
        return out

    def _plateaus(self, min_s: float = 10.0) -> list[tuple[float, float, float]]:
        """(t0, t1, v) of the stretches of constant tunnel speed and rpm (recordings without windows).

        One-second blocks are grouped while the mean speed stays within 0.2 m/s and the rpm within
        1 % (20 rpm at least) of the group's first block; the first block of a group (the end of the
        transition) is dropped and groups shorter than ``min_s`` after that are ignored.
        """
        t = self.accel_t_s
        if t.size < 2:
            return []
        groups, cur = [], None
        for a in np.arange(t[0], t[-1], 1.0):
            v = _mean_in(self.tunnel_t_s, self.tunnel_v_m_s, a, a + 1.0)
            r = _mean_in(self.tach_t_s, self.rpm, a, a + 1.0)
            v, r = 0.0 if v is None else v, 0.0 if r is None else r
            if cur is not None and abs(v - cur[2]) <= 0.2 and abs(r - cur[3]) <= max(20.0, 0.01 * cur[3]):
                cur[1] = a + 1.0
            else:
                if cur is not None:
                    groups.append(cur)
                cur = [a, a + 1.0, v, r]
        if cur is not None:
            groups.append(cur)
        return [(a + 1.0, b, v) for a, b, v, _ in groups if b - (a + 1.0) >= min_s]

    def _unfinished(self, wins: list, min_window_s: float) -> list:
        """The window being acquired when the recording stopped, if long enough."""
        t_end = float(self.accel_t_s[-1]) if self.accel_t_s.size else 0.0
        states = self._state_entries()
        if not states or states[-1][1].get("state") != "ACQUIRE":
            return []
        # the machine's window starts when EXCITE is entered (before the tap), ACQUIRE follows
        t_start, st = states[-1]
        if len(states) > 1 and states[-2][1].get("state") == "EXCITE" and states[-2][1].get("step") == st.get("step"):
            t_start = states[-2][0]
        if any(w[3] >= t_start - 1e-6 for w in wins) or t_end - t_start < min_window_s:
            return []
        step = int(st.get("step") if st.get("step") is not None else -1)
        v_set = next((w[2] for w in wins if w[0] == step), float("nan"))
        return [(step, -1, v_set, t_start, t_end + 1e-9, "unfinished")]

    def _cut(self, min_window_s: float) -> tuple[list, list]:
        notes: list = []
        wins = [(w.step_index, w.request_id, w.v_set_m_s, w.t0_s, w.t1_s, "window") for w in self.reader.steps()]
        wins += self._unfinished(wins, min_window_s)
        if not wins:
            wins = [(i, i, round(v, 2), a, b, "plateau") for i, (a, b, v) in enumerate(self._plateaus())]
            if wins:
                notes.append("no acquisition windows in the recording: steps taken from the plateaus of "
                             "constant tunnel speed and rotor speed")
        last_of_step = {w[0]: w[1] for w in wins}
        out = []
        for step, rid, v_set, t0, t1, src in wins:
            m = (self.accel_t_s >= t0) & (self.accel_t_s < t1)
            if t1 - t0 < min_window_s or np.count_nonzero(m) < 64:
                notes.append(f"step {step + 1} window {rid}: {t1 - t0:.1f} s, {np.count_nonzero(m)} samples: "
                             "too short, skipped")
                continue
            v = _mean_in(self.tunnel_t_s, self.tunnel_v_m_s, t0, t1)
            rpm = _mean_in(self.tach_t_s, self.rpm, t0, t1)
            rho = _mean_in(self.tunnel_t_s, self.tunnel_density_kg_m3, t0, t1)
            out.append(StepRecord(int(step), int(rid), float(v_set), float(t0), float(t1),
                                  float(v_set if v is None else v), 0.0 if rpm is None else float(rpm), rho,
                                  self.accel_t_s[m], self.pitch[m], self.yaw[m], src,
                                  held=last_of_step.get(step) != rid))
        return out, notes

    # ------------------------------------------------------------------ rig, plan, prediction
    def rig_data(self, updated: bool = False) -> tuple[dict | None, str]:
        """The rig description stored in the recording: (data, where) or (None, why not).

        Looked up, in order: an attachment ``rig.yaml`` / ``rig.json`` (or any attachment whose
        name contains ``rig`` and ends in .yaml/.yml/.json, except the updated one), then a metadata
        record ``rig`` with a ``yaml`` or ``json`` entry. ``updated``: the rig the campaign's ground
        test updated (attachment ``rig.updated.yaml``) instead.
        """
        r = self.reader
        if updated:
            if _UPDATED_RIG not in r.attachments:
                return None, f"no {_UPDATED_RIG} in the recording (no ground test updated the model)"
            try:
                d = _parse_text(_UPDATED_RIG, r.attachment_text(_UPDATED_RIG))
            except _PARSE_ERRORS as err:
                return None, f"attachment {_UPDATED_RIG}: {type(err).__name__}: {err}"
            return (d, f"attachment {_UPDATED_RIG}") if isinstance(d, dict) else \
                (None, f"attachment {_UPDATED_RIG}: not a mapping")
        order = [n for n in ("rig.yaml", "rig.yml", "rig.json") if n in r.attachments]
        order += [n for n in sorted(r.attachments) if n not in order and n != _UPDATED_RIG and "rig" in n.lower()
                  and n.lower().endswith((".yaml", ".yml", ".json"))]
        problems = []
        for n in order:
            try:
                d = _parse_text(n.lower(), r.attachment_text(n))
            except _PARSE_ERRORS as err:
                problems.append(f"attachment {n}: {type(err).__name__}: {err}")
                continue
            if isinstance(d, dict):
                return d, f"attachment {n}"
        d, problems2 = _from_metadata(r.metadata.get("rig"), "rig")
        if d is not None:
            return d, problems2[0]
        why = "no rig description in the recording (attachment rig.yaml)"
        problems += problems2
        return None, why + (f"; {'; '.join(problems)}" if problems else "")

    @property
    def has_updated_rig(self) -> bool:
        """The campaign's ground test updated the model (attachment ``rig.updated.yaml``)."""
        return _UPDATED_RIG in self.reader.attachments

    def rig(self, overrides: Sequence[str] = (), updated: bool = False):
        """The validated rig stored in the recording (``updated``: the one the ground test updated), or
        raise :class:`ConfigError` saying why not."""
        from ..base.config import rig_from_dict

        d, where = self.rig_data(updated)
        if d is None and updated:
            raise ConfigError(self.path, _UPDATED_RIG, "the model a ground test updated (else use the prior rig.yaml)",
                              where.replace(f"no {_UPDATED_RIG} in the recording ", "none "))
        if d is None:
            raise ConfigError(self.path, "rig.yaml", "a rig description attached to the recording "
                              "(or give one with --rig RIG.yaml)", where)
        d = {k: v for k, v in d.items() if k not in ("_source", "_dir")}
        source = f"{self.path} [{where}]"
        try:
            return rig_from_dict(d, source, overrides)
        except ConfigError as first:
            # a dump of a validated rig carries None for absent optional sections: drop them
            try:
                return rig_from_dict(plain_data(d), source, overrides)
            except ConfigError:
                pass
            # a recording made with an older schema of the devices/sim sections: the prediction does not
            # need them (only the physical description), so try without
            phys = {k: v for k, v in plain_data(d).items() if k not in ("devices", "sim")}
            try:
                return rig_from_dict(phys, source + " (devices and sim sections dropped)", overrides)
            except ConfigError:
                raise first from None

    @cached_property
    def plan_data(self) -> dict | None:
        """The plan data stored in the recording (attachment ``plan.yaml``/``plan.json``), or None."""
        r = self.reader
        for n in sorted(r.attachments):
            if "plan" in n.lower() and n.lower().endswith((".yaml", ".yml", ".json")):
                try:
                    d = _parse_text(n.lower(), r.attachment_text(n))
                except _PARSE_ERRORS:       # a plan we cannot parse is simply not used
                    continue
                if isinstance(d, dict):
                    return d
        return _from_metadata(r.metadata.get("plan"), "plan")[0]

    def plan(self, rig=None):
        """The validated :class:`~whirlrig.procedures.plan.Plan` stored in the recording (raises
        :class:`ConfigError` if there is none or it does not validate)."""
        from ..procedures.plan import plan_from_dict

        if self.plan_data is None:
            raise ConfigError(self.path, "plan.yaml", "a plan attached to the recording", None, missing=True)
        source = f"{self.path} [attachment plan]"
        try:
            return plan_from_dict(self.plan_data, source, rig=rig)
        except ConfigError as first:
            try:       # a dump of a validated plan carries None for absent optional keys: drop them
                return plan_from_dict(plain_data(self.plan_data), source, rig=rig)
            except ConfigError:
                raise first from None

    @cached_property
    def prediction(self):
        """The prior prediction the run computed (:class:`~whirlrig.procedures.commands.PredictionSummary`), or None."""
        return self._summary(_PREDICTION)

    @cached_property
    def updated_prediction(self):
        """The prediction of the model the campaign's ground test updated (with its V_crit interval), or None."""
        return self._summary(_UPDATED_PREDICTION)

    def _summary(self, name: str):
        from ..procedures.commands import PredictionSummary

        text = self.reader.attachment_text(name)
        if text is None:
            return None
        try:
            return PredictionSummary.from_json(json.loads(text))
        except (ValueError, KeyError, TypeError) as err:
            self.notes.append(f"the recording's {name} is unreadable ({type(err).__name__}: {err})")
            return None


def _from_metadata(md: dict | None, name: str) -> tuple[dict | None, list]:
    """A mapping stored as metadata record ``name``'s ``yaml`` or ``json`` entry: (data or None, [where] or problems)."""
    problems = []
    for k in ("yaml", "json"):
        if md and k in md:
            try:
                d = _parse_text("." + k, md[k])
            except _PARSE_ERRORS as err:
                problems.append(f"metadata {name}.{k}: {type(err).__name__}: {err}")
                continue
            if isinstance(d, dict):
                return d, [f"metadata {name}.{k}"]
    return None, problems

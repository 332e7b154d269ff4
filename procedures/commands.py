"""Messages between the procedure machine and the runner.

The machine yields :class:`Command` objects (like Bluesky's ``Msg``) and reads
:class:`Observations`; it never touches a device. The runner executes the
commands (it is the only code that calls drivers) and fills the observations
from the devices and the acquisition bus. Both are plain frozen dataclasses,
so a test checks a tick as ``machine.tick(t, obs) == [SetRotorSpeed(2000.0)]``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Mapping

import numpy as np

from ..analysis.mismatch import MISMATCH_SIGMA
from ..analysis.mismatch import diff_sigma as _diff_sigma
from ..analysis.mismatch import is_mismatch as _is_mismatch

__all__ = [
    "Command", "SetRotorSpeed", "MotorOff", "StopHeartbeat", "SetTunnelSpeed", "TunnelStop",
    "Excite", "Prompt", "ComputePrediction", "RequestAssessment", "UpdateModel", "Finish",
    "Observations", "ModeEstimate", "Assessment", "PredictedMode", "PredictionSummary",
    "ModelUpdate", "PredictedTap", "MISMATCH_SIGMA",
]

# MISMATCH_SIGMA (re-exported): a measured whirl mode whose frequency or damping differs from the prediction
# by more than this many std of the difference (and materially) flags a model mismatch (issue 10: the operator
# must see it; the one test is ``analysis.mismatch.is_mismatch``).


# --------------------------------------------------------------------------- commands (machine -> runner)

@dataclass(frozen=True)
class Command:
    """Base class of the machine's commands."""

    @property
    def name(self) -> str:
        return type(self).__name__


@dataclass(frozen=True)
class SetRotorSpeed(Command):
    """Close the rotor-speed loop (PI on the tachometer) on ``rpm``."""

    rpm: float


@dataclass(frozen=True)
class MotorOff(Command):
    """Open the speed loop and take the duty to 0 %: STOP at once (``ramp_s`` 0), or along a
    linear ramp of ``ramp_s`` (at most 2 s, ``safety.motor_ramp_down_s``) ended by
    :class:`StopHeartbeat`."""

    reason: str
    ramp_s: float = 0.0


@dataclass(frozen=True)
class StopHeartbeat(Command):
    """End of the motor-off ramp: STOP at once, then no frame to the controller, so its
    heartbeat watchdog drops the PWM too (the second line of defence)."""

    reason: str


@dataclass(frozen=True)
class SetTunnelSpeed(Command):
    v_m_s: float


@dataclass(frozen=True)
class TunnelStop(Command):
    """Tunnel set-point to zero: the tunnel stops (manual tunnels: tell the operator to).

    Zero, not the tunnel's minimum running speed: at 2 m/s the unpowered propeller would go
    on windmilling, and SAFE needs it at rest."""

    reason: str


@dataclass(frozen=True)
class Excite(Command):
    """One automatic tap on the pylon tip (the twin's or an exciter's ``tap``)."""

    impulse_N_m_s: float
    axis: str = "both"


@dataclass(frozen=True)
class Prompt(Command):
    """Ask the operator something; ``expects`` is the operator word that answers it (``ack``)."""

    text: str
    expects: str = "ack"


@dataclass(frozen=True)
class ComputePrediction(Command):
    """Compute the whirl prediction of this rig over ``v_m_s`` at ``rpm`` (PREFLIGHT).

    A predictor that knows the plan also predicts the response of a tap at its test points
    (:attr:`PredictionSummary.taps`), so that the machine can size its taps in force."""

    v_m_s: tuple
    rpm: float


@dataclass(frozen=True)
class RequestAssessment(Command):
    """Identify the modes on the window [t0, t1] of step ``step_index`` and extrapolate V_crit."""

    request_id: int
    step_index: int
    v_set_m_s: float
    t0_ns: int
    t1_ns: int
    phase: str = "tunnel"                      # "ground" (tunnel off, ground test) | "tunnel"
    rpm_set: float | None = None               # the step's rotor-speed set-point [rpm]
    tap_times_ns: tuple = ()                   # when the automatic exciter tapped in the window (run clock)
    band_hz: tuple | None = None               # identification band (None: the plan's); from the prediction
    extension: int = 0                         # 0: the step's first window; k: the window extended k times


@dataclass(frozen=True)
class UpdateModel(Command):
    """Update the structural model from the ground test's assessments (tunnel off, rotor-speed steps),
    re-predict V_crit with its interval, and hand back a :class:`ModelUpdate` (issue 11)."""

    assessments: tuple                         # the ground test's Assessment of each rotor speed
    v_m_s: tuple                               # speed range of the re-prediction (low, high)
    rpm: float                                 # rotor speed of the tunnel steps
    request_id: int = 0                        # the answer's ModelUpdate.request


@dataclass(frozen=True)
class Finish(Command):
    """The run is over: close the recording and exit with ``exit_code``."""

    exit_code: int
    outcome: str
    reason: str


# --------------------------------------------------------------------------- results (runner -> machine)

@dataclass(frozen=True)
class ModeEstimate:
    """One identified mode of a step, with its prediction at the measured speed."""

    name: str                                 # "backward" | "forward" | "unknown"
    frequency_hz: float
    damping_ratio: float
    frequency_std_hz: float | None = None
    damping_ratio_std: float | None = None
    predicted_frequency_hz: float | None = None
    predicted_damping_ratio: float | None = None
    mismatch: bool | None = None              # set by an assessor that checked it; None: see is_mismatch()
    predicted_frequency_std_hz: float | None = None      # the prediction's own std (an updated model)
    predicted_damping_std: float | None = None

    def diff_sigma(self) -> tuple[float | None, float | None]:
        """(frequency, damping) measured minus predicted, in the std of the difference (None: not known)."""
        def d(x, s, p, ps):
            v = _diff_sigma(x, s, p, ps)
            return v if math.isfinite(v) else None
        return (d(self.frequency_hz, self.frequency_std_hz, self.predicted_frequency_hz, self.predicted_frequency_std_hz),
                d(self.damping_ratio, self.damping_ratio_std, self.predicted_damping_ratio, self.predicted_damping_std))

    def is_mismatch(self, sigma: float = MISMATCH_SIGMA) -> bool:
        """The model-mismatch flag (``analysis.mismatch.is_mismatch``: more than ``sigma`` std of the difference
        and more than 0.5 % in frequency or 0.05 % in damping ratio); the assessor's own verdict when it gave one."""
        if self.mismatch is not None:
            return bool(self.mismatch)
        return _is_mismatch(self.frequency_hz, self.frequency_std_hz, self.predicted_frequency_hz,
                            self.damping_ratio, self.damping_ratio_std, self.predicted_damping_ratio,
                            predicted_frequency_std_hz=self.predicted_frequency_std_hz,
                            predicted_damping_std=self.predicted_damping_std, sigma=sigma)

    def to_json(self) -> dict:
        out = {k: (None if v is None else (v if isinstance(v, (str, bool)) else float(v)))
               for k, v in self.__dict__.items()}
        out["mismatch"] = self.is_mismatch()
        return out


@dataclass(frozen=True)
class Assessment:
    """What ASSESS learned at one step (filled by the runner's assessor)."""

    request_id: int
    step_index: int
    v_m_s: float                               # mean measured tunnel speed over the window
    rpm: float | None                          # mean rotor speed over the window
    t0_ns: int
    t1_ns: int
    modes: tuple = ()
    v_crit_extrapolated_m_s: float | None = None
    #: the extrapolation's interval; with no crossing in range, ``(lower end, None)``: the steps still
    #: exclude V_crit below the lower end (:attr:`v_crit_above_m_s`)
    v_crit_interval_m_s: tuple | None = None
    error: str = ""                            # why identification failed, "" if it did not
    phase: str = "tunnel"                      # "ground" (tunnel off) | "tunnel" (RequestAssessment.phase)
    warnings: tuple = ()                       # the identification's warnings (a limit cycle, a method misused)
    oscillations: tuple = ()                   # sustained whirling lines, not modes (Oscillation.to_dict records)

    def mode(self, name: str) -> ModeEstimate | None:
        for m in self.modes:
            if m.name == name:
                return m
        return None

    def oscillation_at(self, name: str) -> dict | None:
        """The strongest sustained oscillation at the predicted ``name`` whirl mode (a limit cycle, or a
        mode too lightly damped for the window to tell from a line: :mod:`whirlrig.analysis.oscillation`)."""
        return next((o for o in self.oscillations if o.get("near_mode") == name), None)

    @property
    def v_crit_above_m_s(self) -> float | None:
        """With no crossing extrapolated in range, the interval's lower end: V_crit is above it (None
        when a crossing was extrapolated or nothing was excluded). The operator sees "no crossing, above
        14.97 m/s" rather than nothing (issue 10: say what the steps verified)."""
        iv = self.v_crit_interval_m_s
        if self.v_crit_extrapolated_m_s is not None or not iv or iv[0] is None or not math.isfinite(float(iv[0])):
            return None
        return float(iv[0])

    @property
    def mismatch(self) -> bool:
        """Any identified mode flags a model mismatch (:meth:`ModeEstimate.is_mismatch`)."""
        return any(m.is_mismatch() for m in self.modes)

    def to_json(self) -> dict:
        return {
            "request_id": self.request_id, "step_index": self.step_index, "v_m_s": float(self.v_m_s),
            "rpm": None if self.rpm is None else float(self.rpm), "t0_ns": int(self.t0_ns), "t1_ns": int(self.t1_ns),
            "modes": [m.to_json() for m in self.modes],
            "v_crit_extrapolated_m_s": None if self.v_crit_extrapolated_m_s is None else float(self.v_crit_extrapolated_m_s),
            "v_crit_interval_m_s": None if self.v_crit_interval_m_s is None else
            [None if x is None or not math.isfinite(float(x)) else float(x) for x in self.v_crit_interval_m_s],
            "error": self.error, "phase": self.phase, "mismatch": self.mismatch, "warnings": list(self.warnings),
            "oscillations": [dict(o) for o in self.oscillations],
        }


@dataclass(frozen=True)
class PredictedMode:
    """A predicted whirl mode over tunnel speed (from ``whirlrig.predictions.predict``).

    ``frequency_std_hz`` and ``damping_std`` (same grid) are the prediction's own std where the model was
    updated from measurements (propagated from the fit's covariance); None for a prior prediction."""

    name: str
    v_m_s: np.ndarray
    frequency_hz: np.ndarray
    damping_ratio: np.ndarray
    frequency_std_hz: np.ndarray | None = None
    damping_std: np.ndarray | None = None

    def at(self, v_m_s: float) -> tuple[float, float]:
        """(frequency [Hz], damping ratio) interpolated at ``v_m_s``."""
        return (float(np.interp(v_m_s, self.v_m_s, self.frequency_hz)),
                float(np.interp(v_m_s, self.v_m_s, self.damping_ratio)))


@dataclass(frozen=True)
class PredictedTap:
    """The predicted response of a tap of 1 N.m.s at one test point, as the acceleration interlock sees it
    (band-passed, ``predictions.taps.predicted_tap_peak``); the response is linear in the impulse."""

    v_m_s: float                               # tunnel speed (0: the ground test, tunnel off)
    rpm: float
    peak_per_N_m_s: float                      # largest |pitch/yaw acceleration| [rad/s2 per N.m.s]
    rms_per_N_m_s: float                       # largest RMS over the interlock's window [rad/s2 per N.m.s]
    frequencies_hz: tuple = ()                 # the predicted pylon (whirl) mode frequencies there

    def to_json(self) -> dict:
        return {"v_m_s": float(self.v_m_s), "rpm": float(self.rpm), "peak_per_N_m_s": float(self.peak_per_N_m_s),
                "rms_per_N_m_s": float(self.rms_per_N_m_s), "frequencies_hz": [float(f) for f in self.frequencies_hz]}


@dataclass(frozen=True)
class PredictionSummary:
    """The part of the prediction the procedure uses: V_crit and the two tracked whirl modes.

    ``v_crit_interval_m_s`` is the 90 % interval of V_crit when the model was updated from measurements
    (``updated``; propagated from the fitted parameters' covariance); a prior prediction has none.
    ``taps`` are the predicted tap responses at the planned points (:class:`PredictedTap`)."""

    rpm: float
    v_crit_m_s: float | None
    critical_mode: str | None
    modes: tuple = ()
    model: str = ""
    v_crit_interval_m_s: tuple | None = None
    updated: bool = False
    taps: tuple = ()

    def mode(self, name: str) -> PredictedMode | None:
        for m in self.modes:
            if m.name == name:
                return m
        return None

    def tap(self, v_m_s: float, rpm: float) -> PredictedTap | None:
        """The predicted tap response nearest the point (same rotor speed within 2 %, speed within 0.5 m/s)."""
        near = [t for t in self.taps if abs(t.rpm - rpm) <= max(0.02 * rpm, 20.0)]
        if not near:
            return None
        best = min(near, key=lambda t: abs(t.v_m_s - v_m_s))
        if abs(best.v_m_s - v_m_s) <= 0.5:
            return best
        # between planned points (an inserted step): the larger response of the two neighbours
        lo = [t for t in near if t.v_m_s <= v_m_s]
        hi = [t for t in near if t.v_m_s >= v_m_s]
        if lo and hi:
            a, b = max(lo, key=lambda t: t.v_m_s), min(hi, key=lambda t: t.v_m_s)
            return a if a.peak_per_N_m_s >= b.peak_per_N_m_s else b
        return None

    def to_json(self) -> dict:
        return {"rpm": self.rpm, "v_crit_m_s": self.v_crit_m_s, "critical_mode": self.critical_mode,
                "model": self.model, "updated": self.updated,
                "v_crit_interval_m_s": None if self.v_crit_interval_m_s is None else
                [float(x) for x in self.v_crit_interval_m_s],
                "taps": [t.to_json() for t in self.taps],
                "modes": [_mode_json(m) for m in self.modes]}

    @classmethod
    def from_json(cls, d: dict) -> "PredictionSummary":
        """The inverse of :meth:`to_json` (a recording's ``prediction.json``); KeyError/TypeError/ValueError
        on a malformed mapping."""
        def std(m, k):
            return None if m.get(k) is None else np.asarray([np.nan if x is None else x for x in m[k]], float)

        modes = tuple(PredictedMode(str(m["name"]), np.asarray(m["v_m_s"], float),
                                    np.asarray(m["frequency_hz"], float), np.asarray(m["damping_ratio"], float),
                                    std(m, "frequency_std_hz"), std(m, "damping_std"))
                      for m in d.get("modes", ()))
        taps = tuple(PredictedTap(float(t["v_m_s"]), float(t["rpm"]), float(t["peak_per_N_m_s"]),
                                  float(t["rms_per_N_m_s"]), tuple(float(f) for f in t.get("frequencies_hz", ())))
                     for t in d.get("taps", ()))
        interval = d.get("v_crit_interval_m_s")
        return cls(float(d["rpm"]), None if d.get("v_crit_m_s") is None else float(d["v_crit_m_s"]),
                   d.get("critical_mode"), modes, str(d.get("model", "")),
                   None if interval is None else tuple(float(x) for x in interval), bool(d.get("updated", False)),
                   taps)


def _mode_json(m: PredictedMode) -> dict:
    out = {"name": m.name, "v_m_s": [float(x) for x in m.v_m_s], "frequency_hz": [float(x) for x in m.frequency_hz],
           "damping_ratio": [float(x) for x in m.damping_ratio]}
    for k in ("frequency_std_hz", "damping_std"):
        a = getattr(m, k)
        if a is not None:          # strict JSON: a std the linearisation could not give is null
            out[k] = [float(x) if math.isfinite(x) else None for x in a]
    return out


@dataclass(frozen=True)
class ModelUpdate:
    """What the ground test did to the structural model (the runner's answer to :class:`UpdateModel`).

    ``prior`` is the prediction the campaign started from, ``updated`` the one from the updated model
    (None when the update failed: ``error`` says why); ``reason`` says in words what the ground test
    measured against the prior model and what was fitted. ``points`` compare, per rotor speed, the
    measured modes with the prior and the updated model's; ``rig_yaml`` is the updated rig description.
    """

    request: int
    prior: PredictionSummary | None
    updated: PredictionSummary | None
    reason: str = ""
    error: str = ""
    parameters: Mapping = field(default_factory=dict)
    parameters_std: Mapping = field(default_factory=dict)
    points: tuple = ()
    reduced_chi2: float | None = None
    rig_yaml: str = ""

    def to_json(self) -> dict:
        def pred(p):
            return None if p is None else {"model": p.model, "v_crit_m_s": p.v_crit_m_s, "updated": p.updated,
                                           "v_crit_interval_m_s": None if p.v_crit_interval_m_s is None
                                           else [float(x) for x in p.v_crit_interval_m_s]}
        return {"request": self.request, "prior": pred(self.prior), "updated": pred(self.updated),
                "reason": self.reason, "error": self.error,
                "parameters": {k: float(v) for k, v in self.parameters.items()},
                "parameters_std": {k: float(v) for k, v in self.parameters_std.items()},
                "points": list(self.points), "reduced_chi2": self.reduced_chi2}


@dataclass(frozen=True)
class Observations:
    """What the runner saw this tick. ``None`` means "no reading" (never a stale value)."""

    rpm: float | None = None
    tach_state: str = "lost"                   # "ok" | "lost" | "starting"
    tach_last_ns: int = -1                     # device time of the last good tach reading
    duty_percent: float = 0.0
    pwm_enabled: bool = False
    heartbeat_ok: bool = True
    tunnel_speed_m_s: float | None = None
    tunnel_setpoint_m_s: float | None = None
    tunnel_minimum_m_s: float = 0.0
    accel_rms: float | None = None             # largest channel RMS in the interlock band [rad/s2]
    accel_peak: float | None = None            # largest |value| in the window [rad/s2]
    accel_last_ns: int = -1                    # device time of the newest accelerometer sample
    accel_lost_samples: int = 0                # total over the run (counter gaps + driver's count)
    device_errors: tuple = ()                  # new device errors/timeouts since the last tick
    devices_alive: Mapping = field(default_factory=dict)
    recording_open: bool = False
    prediction: PredictionSummary | None = None
    prediction_error: str = ""
    assessment: Assessment | None = None       # the newest assessment the runner has computed
    operator: tuple = ()                       # operator words since the last tick
    interrupted: bool = False                  # Ctrl-C or another stop signal
    # added with issue 9 (safety): see procedures/machine.py "SAFE means at rest"
    rpm_bound: float | None = None             # upper bound of the rotor speed the tachometer proves (None: unknown)
    pwm_output_off: bool | None = None         # the controller's read-back after the STOP: off / on / not read
    signals: int = 0                           # stop signals received (SIGINT, SIGTERM, SIGHUP, SIGQUIT)
    signal_number: int = 0                     # the first of them (0: none, or a Ctrl-C from the keyboard handler)
    accel_flagged: int = 0                     # samples with fault / FIFO-overflow / unsync status bits since the last tick
    accel_flags: str = ""                      # which bits
    accel_activity: Mapping | None = None      # newest window's standard deviation per accelerometer channel
    accel_activity_ns: int = -1                # end of that window (device time)
    accel_constant: tuple = ()                 # channels whose value did not change at all over that window
    recording_error: str = ""                  # the recording failed (disk full, permissions, queue overflow)
    internal_errors: tuple = ()                # software faults (a thread died, a sink failed) since the last tick
    # added with issues 10, 11, 13 (the campaign): the ground test's model update
    model_update: ModelUpdate | None = None    # the newest answer to UpdateModel

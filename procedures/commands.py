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

__all__ = [
    "Command", "SetRotorSpeed", "MotorOff", "StopHeartbeat", "SetTunnelSpeed", "TunnelStop",
    "Excite", "Prompt", "ComputePrediction", "RequestAssessment", "Finish",
    "Observations", "ModeEstimate", "Assessment", "PredictedMode", "PredictionSummary",
]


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
    """Compute the whirl prediction of this rig over ``v_m_s`` at ``rpm`` (PREFLIGHT)."""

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

    def to_json(self) -> dict:
        return {k: (None if v is None else (float(v) if not isinstance(v, str) else v))
                for k, v in self.__dict__.items()}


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
    v_crit_interval_m_s: tuple | None = None
    error: str = ""                            # why identification failed, "" if it did not

    def mode(self, name: str) -> ModeEstimate | None:
        for m in self.modes:
            if m.name == name:
                return m
        return None

    def to_json(self) -> dict:
        return {
            "request_id": self.request_id, "step_index": self.step_index, "v_m_s": float(self.v_m_s),
            "rpm": None if self.rpm is None else float(self.rpm), "t0_ns": int(self.t0_ns), "t1_ns": int(self.t1_ns),
            "modes": [m.to_json() for m in self.modes],
            "v_crit_extrapolated_m_s": None if self.v_crit_extrapolated_m_s is None else float(self.v_crit_extrapolated_m_s),
            "v_crit_interval_m_s": None if self.v_crit_interval_m_s is None else
            [None if x is None or not math.isfinite(float(x)) else float(x) for x in self.v_crit_interval_m_s],
            "error": self.error,
        }


@dataclass(frozen=True)
class PredictedMode:
    """A predicted whirl mode over tunnel speed (from ``whirlrig.predictions.predict``)."""

    name: str
    v_m_s: np.ndarray
    frequency_hz: np.ndarray
    damping_ratio: np.ndarray

    def at(self, v_m_s: float) -> tuple[float, float]:
        """(frequency [Hz], damping ratio) interpolated at ``v_m_s``."""
        return (float(np.interp(v_m_s, self.v_m_s, self.frequency_hz)),
                float(np.interp(v_m_s, self.v_m_s, self.damping_ratio)))


@dataclass(frozen=True)
class PredictionSummary:
    """The part of the prediction the procedure uses: V_crit and the two tracked whirl modes."""

    rpm: float
    v_crit_m_s: float | None
    critical_mode: str | None
    modes: tuple = ()
    model: str = ""

    def mode(self, name: str) -> PredictedMode | None:
        for m in self.modes:
            if m.name == name:
                return m
        return None

    def to_json(self) -> dict:
        return {"rpm": self.rpm, "v_crit_m_s": self.v_crit_m_s, "critical_mode": self.critical_mode,
                "model": self.model,
                "modes": [{"name": m.name, "v_m_s": [float(x) for x in m.v_m_s],
                           "frequency_hz": [float(x) for x in m.frequency_hz],
                           "damping_ratio": [float(x) for x in m.damping_ratio]} for m in self.modes]}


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

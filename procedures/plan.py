"""The test plan: a YAML file that *is* the campaign (STYLE.md house rule 5: plans are data).

A plan names the rotor speed, the tunnel-speed steps (a list or a range), how
to settle, excite and acquire at each step, and the limits the interlocks
enforce. It never touches hardware: :mod:`whirlrig.procedures.machine` turns
it into commands and :mod:`whirlrig.procedures.runner` executes them.

The plan is validated with the same declarative schema as the rig file
(:mod:`whirlrig.base.schema`), so a mistake is reported as
``plan.yaml: key 'limits.accel_peak_rad_s2': expected a positive number ..., got -3``.

>>> plan = load_plan("demonstrator")
>>> [s.v_m_s for s in plan.steps][:3]
[7.0, 7.5, 8.0]

Command-line overrides use the rig's dotted-key syntax on the plan's keys
(``limits.min_damping_ratio=0.002``); :func:`load_plan` takes them as a list.
"""

from __future__ import annotations

import copy
import math
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, Iterable, Mapping

from ..analysis.methods import METHODS
from ..base.config import ROTOR_SPEED_RANGE, apply_overrides, load_yaml, overrides_label, packaged_file
from ..base.device_schema import device_settings
from ..base.errors import ConfigError
from ..base.schema import Field, ListOf, Section, validate
from .interlocks import INTERLOCK_NAMES

__all__ = [
    "PLAN_SCHEMA",
    "ACCEL_LIMIT_MAX_RAD_S2",
    "OVERSPEED_MAX_FACTOR",
    "EXCITATION_KINDS",
    "Excitation",
    "Step",
    "StepRule",
    "HoldPoints",
    "GroundTest",
    "Limits",
    "Plan",
    "load_plan",
    "plan_from_dict",
    "plan_path",
]

F, S = Field, Section

#: Largest acceleration limit [rad/s2] (the limits section's comment says why).
ACCEL_LIMIT_MAX_RAD_S2 = 50.0
#: The overspeed limit stays within this factor of the plan's rotor speed: the blades' centrifugal
#: load goes with rpm^2, so 1.25 x rpm is 1.56 x the design load; above that the interlock no
#: longer protects the propeller.
OVERSPEED_MAX_FACTOR = 1.25


#: ``ambient``: no excitation, turbulence only; ``operator_tap``: the operator is prompted to tap
#: the pylon tip and confirms; ``sim_tap``: an automatic exciter (the digital twin's tap hook, or a
#: hardware exciter driver that offers ``tap()``).
EXCITATION_KINDS = ("ambient", "operator_tap", "sim_tap")

# ranges shared by several keys (each says why: base/schema.py, "Limits with physical sense")
_WAIT = dict(minimum=1.0, maximum=3600.0, why="seconds to an hour: longer is a hung run, not a wait")
_SETTLE = dict(nonneg=True, maximum=600.0, why="a tunnel or a rotor settles within minutes")
_DWELL = dict(minimum=1.0, maximum=3600.0, why="a few cycles of the 2 Hz whirl modes to an hour; thesis-style 30 s")
_BAND = dict(minimum=0.01, maximum=2000.0, why="whirl modes of tunnel models: 0.1-100 Hz; the accelerometers sample "
                                               "at up to 4 kHz")
_ACCEL = dict(minimum=0.01, maximum=ACCEL_LIMIT_MAX_RAD_S2,
              why="50 rad/s2 at the ~2 Hz backward whirl is a pylon-tip swing of 0.3 rad (18 deg), far past any "
                  "safe deflection of the clamped PVC tube: a higher limit would switch the interlock off")
_PERSIST = dict(nonneg=True, maximum=5.0, why="a fault persisting this long trips; beyond 5 s the rig runs unsupervised")
_STALE = dict(minimum=0.01, maximum=5.0, why="a sensor silent this long trips; beyond 5 s the rig runs unsupervised")
_DAMPING = dict(minimum=-0.05, maximum=0.2,
                why="at -5 % the whirl mode's amplitude doubles every 2.2 cycles (ln 2 / (2 pi zeta)); 20 % is a "
                    "heavily damped pylon")
_MARGIN = dict(minimum=-2.0, maximum=10.0,
               why="past V_crit: at the demonstrator's damping slope (about -0.27 %/(m/s)) "
                   "2 m/s past V_crit the backward mode doubles every ~9 s; 10 m/s keeps the whole range")
_PLAN_SPEED = dict(positive=True, maximum=300.0, why="subsonic tunnels; the rig's operating range is cross-checked")

_excitation = S({
    "kind": F("enum", choices=EXCITATION_KINDS, required=False, default="sim_tap"),
    "taps": F("int", minimum=1, maximum=20, required=False, default=1,
              doc="number of taps in one acquisition window", why="each tap needs a free decay of a few seconds"),
    "interval_s": F("float", minimum=0.5, maximum=600.0, required=False, default=15.0, doc="time between taps",
                    why="a free decay of the 2 Hz whirl modes needs a few seconds; taps must fit in the dwell"),
    "impulse_N_m_s": F("float", minimum=1e-5, maximum=1.0, required=False, default=0.004,
                       doc="angular impulse of one automatic tap on the pylon tip",
                       why="0.004 N.m.s gives about 1 deg at the demonstrator's tip; 1 N.m.s is 250 times that"),
    "axis": F("enum", choices=("pitch", "yaw", "both"), required=False, default="both"),
    "prompt_timeout_s": F("float", required=False, default=120.0,
                          doc="how long to wait for the operator to confirm a tap", **_WAIT),
    "max_response_fraction": F("float", minimum=0.05, maximum=1.0, required=False, nullable=True, default=0.5,
                               doc="taps sized in force: an automatic tap's impulse is lowered, step by step, "
                                   "until its predicted band-passed response stays below this fraction of the "
                                   "acceleration limits (peak and RMS); null: the impulse as given",
                               why="1 would let a tap reach the trip level; near V_crit a tap's ring hardly decays "
                                   "and its RMS approaches peak / sqrt(2)"),
}, required=False, doc="how each step is excited")

_step_override = S({
    "v_m_s": F("float", doc="the step (tunnel speed in m/s) this override applies to", **_PLAN_SPEED),
    "dwell_s": F("float", required=False, nullable=True, **_DWELL),
    "settle_time_s": F("float", required=False, nullable=True, **_SETTLE),
    # every key optional and None when absent, so only what the step names overrides the plan's
    "excitation": S({k: replace(f, required=False, nullable=True, default=None)
                     for k, f in _excitation.fields.items()}, required=False, doc="excitation of this step"),
})

_range = S({
    "start_m_s": F("float", nonneg=True, maximum=300.0, why=_PLAN_SPEED["why"]),
    "stop_m_s": F("float", doc="last step, included", **_PLAN_SPEED),
    "step_m_s": F("float", minimum=0.01, maximum=50.0, why="a step below the pitot's resolution is no step; at most 1000 steps (cross-checked)"),
}, required=False, doc="tunnel speed steps as a range")


def _plan_name(v: str) -> str | None:
    """The plan's name names its recording file: no path separators, no control characters."""
    bad = [c for c in v if c in "/\\" or ord(c) < 32 or ord(c) == 127]
    if bad or v.strip().startswith(".") or len(v) > 100:
        return ("a plan name of at most 100 characters without '/', '\\', control characters or a leading '.' "
                "(it names the recording file, recordings/<name>-<time>.mcap)")
    return None


_ground_test = S({
    "enabled": F("bool", required=False, default=True,
                 doc="run the ground test (false: the campaign starts with the tunnel steps, on the prior "
                     "prediction; --set plan.ground_test.enabled=false)"),
    "rotor_speeds_rpm": F("float_list", nonneg=True, maximum=ROTOR_SPEED_RANGE["maximum"], required=False,
                          nullable=True, default=None,
                          doc="rotor speeds of the ground test, tunnel off (0: rotor still), in order (null: 0, "
                              "0.5, 0.75 and 1 x rotor.speed_rpm)",
                          why="0 (the rotor still: the pitch and yaw modes) up to the test speed: the backward / "
                              "forward split against rpm separates the spin from the transverse inertia (issue 11); "
                              "a positive speed is cross-checked against the rotor-speed range and the overspeed"),
    "settle_time_s": F("float", required=False, default=3.0,
                       doc="time in the rotor's band before the tap", **_SETTLE),
    "dwell_s": F("float", required=False, default=15.0, doc="acquisition window at each rotor speed", **_DWELL),
    "excitation": S({k: replace(f, required=False, nullable=True, default=None)
                     for k, f in _excitation.fields.items()}, required=False,
                    doc="excitation of the ground test (default: the acquisition's)"),
    "update_model": F("bool", required=False, default=True,
                      doc="update the structural model from the ground test before the tunnel steps (the beam "
                          "pylon with the rig file's tip bodies, fitted: predictions/updating.py)"),
    "on_update_failure": F("enum", choices=("trip", "keep_prior"), required=False, default="trip",
                           doc="trip: the rig goes SAFE; keep_prior: go on with the prior prediction (a WARNING)"),
}, required=False, doc="a ground test before the tunnel steps (tunnel off, rotor-speed steps, taps)")

_step_rule = S({
    "enabled": F("bool", required=False, default=True, doc="false: the planned steps as they are"),
    "fraction_of_margin": F("float", minimum=0.05, maximum=1.0, required=False, default=0.5,
                            doc="a step up is at most this fraction of the margin to the lower of the predicted "
                                "and the extrapolated V_crit",
                            why="1 would step onto the lower V_crit in one go; 0.05 needs twenty steps to halve "
                                "the margin"),
    "min_step_m_s": F("float", minimum=0.05, maximum=5.0, required=False, default=0.2,
                      doc="the smallest step (also at or past V_crit, where the margin limits govern)",
                      why="above the tunnel's settle band (0.15 m/s) a step is measurable; 5 m/s is the whole "
                          "range of a small tunnel"),
}, required=False, doc="the step size shrinks as the margin to V_crit falls")

_hold_points = S({
    "above_fraction_of_v_crit": F("float", nonneg=True, maximum=1.5, required=False, default=0.0,
                                  doc="hold before each new tunnel speed at or above this fraction of the "
                                      "predicted V_crit (0: before every speed)",
                                  why="1.5 x V_crit is beyond any planned step; 0 holds everywhere"),
    "timeout_s": F("float", required=False, default=600.0,
                   doc="no answer within this: the rig stays at the current speed (never steps up), acquires "
                       "again and asks again", **_WAIT),
}, required=False, doc="go/no-go hold points: the operator clears each new speed with 'go' (or ends with 'stop')")

_checklist = S({
    "items": ListOf(F("str"), min_items=1, doc="the checks, in order, each acknowledged with 'ack'"),
    "timeout_s": F("float", required=False, default=900.0,
                   doc="the whole checklist acknowledged within this, or the run ends before spin-up", **_WAIT),
}, required=False, doc="pre-run checklist, acknowledged item by item and recorded")

PLAN_SCHEMA = S({
    "name": F("str", check=_plan_name),
    "description": F("str", required=False, default=""),
    "rotor": S({
        "speed_rpm": F("float", required=False, nullable=True,
                       doc="rotor speed; null: the rig's operating.rotor_speed_rpm", **ROTOR_SPEED_RANGE),
        "tolerance_rpm": F("float", minimum=1.0, maximum=500.0, doc="settle band |rpm - target|",
                           why="the speed controller's steady-state band: thesis +-10 rpm"),
        "settle_time_s": F("float", required=False, default=3.0,
                           doc="time in band before the rotor counts as settled", **_SETTLE),
        "spin_up_timeout_s": F("float", required=False, default=60.0, **_WAIT),
    }),
    "tunnel": S({
        "steps": S({
            "speeds_m_s": F("float_list", required=False, nullable=True, doc="explicit list of steps", **_PLAN_SPEED),
            "range": _range,
        }, doc="the tunnel speed steps: either speeds_m_s (a list) or range"),
        "tolerance_m_s": F("float", minimum=0.01, maximum=5.0, doc="settle band |V - V_set|",
                           why="the pitot resolves a few mm/s at 10 m/s; 5 m/s is no settling at all"),
        "settle_time_s": F("float", doc="time in band before acquiring", **_SETTLE),
        "settle_average_s": F("float", required=False, default=0.0, minimum=0.0, maximum=10.0,
                              doc="the settle band is judged on the mean pitot reading over this time (0: the "
                                  "latest reading)",
                              why="the pitot reads the turbulence u' too (0.07 m/s rms at 12 m/s and 4 times "
                                  "Table 5.1's intensity); a mean over 1 s averages it and still follows the "
                                  "tunnel's lag (a time constant of seconds); 10 s would hide it"),
        "settle_timeout_s": F("float", required=False, default=120.0,
                              doc="from the setpoint to settled; beyond it the rig goes SAFE", **_WAIT),
        "step_rule": _step_rule,
    }),
    "ground_test": _ground_test,
    "hold_points": _hold_points,
    "checklist": _checklist,
    "acquisition": S({
        "dwell_s": F("float", doc="length of the acquisition window of one step", **_DWELL),
        "excitation": _excitation,
        "max_holds": F("int", nonneg=True, maximum=10, required=False, default=1,
                       doc="repeats of a step whose identification was not good enough: a fresh window after a "
                           "failed identification, the window extended by one more dwell (one more tap) when the "
                           "damping is too uncertain to decide",
                       why="each hold repeats a whole dwell near V_crit"),
        "max_damping_std": F("float", positive=True, maximum=0.5, required=False, default=0.01,
                             doc="hold (repeat the step) when the backward mode's damping-ratio std is above",
                             why="a damping-ratio std; 0.5 would accept any estimate"),
        "method": F("enum", choices=METHODS, required=False, default="auto",
                    doc="identification method (whirl identify --method)"),
        "identification_failures_max": F("int", minimum=1, maximum=10, required=False, default=3,
                                         doc="this many failed identifications in a row stop the stepping up "
                                             "(the campaign would otherwise go on on predictions alone)",
                                         why="one failure can be bad luck; beyond 10 the campaign runs blind"),
        "on_identification_failure": F("enum", choices=("trip", "hold"), required=False, default="trip",
                                       doc="trip: the rig goes SAFE; hold: repeat the step until it identifies "
                                           "(the operator may skip or abort)"),
        "band_hz": F("float_list", required=False, nullable=True,
                     doc="[low, high] identification band (null: from the prediction, 0.6 x the lowest to 1.5 x "
                         "the highest predicted whirl frequency; updated with the model)", **_BAND),
        "undecided_std_fraction": F("float", minimum=0.1, maximum=1.0, required=False, default=0.5,
                                    doc="a step's damping estimate is too uncertain to decide when its std exceeds "
                                        "this fraction of its distance to min_damping_ratio: the dwell is extended "
                                        "(at most max_holds times)",
                                    why="0.5: the estimate must stand two std clear of the limit (flight-flutter "
                                        "practice); 1 decides on one std"),
        "on_undecided": F("enum", choices=("go", "stop"), required=False, default="go",
                          doc="still undecided after max_holds extensions: go (step up; the damping interlock "
                              "trips on the first significant violation) or stop (end the campaign, spin down)"),
    }),
    "steps": ListOf(_step_override, required=False, doc="per-step overrides (dwell, settle, excitation)"),
    "limits": S({
        # upper bounds: an interlock cannot be switched off by a huge number (interlocks.<name>.enabled
        # does that, recorded in the run)
        "accel_rms_rad_s2": F("float", doc="trip: RMS of the pylon angular acceleration", **_ACCEL),
        "accel_peak_rad_s2": F("float", doc="trip: peak of the pylon angular acceleration", **_ACCEL),
        "accel_window_s": F("float", minimum=0.05, maximum=5.0, required=False, default=1.0, doc="RMS/peak window",
                            why="a tenth of a whirl cycle to 10 cycles; a longer window reacts too late"),
        "accel_band_hz": F("float_list", required=False, nullable=True,
                           doc="[low, high] band the RMS/peak are taken in (whirl band, rotor lines out)", **_BAND),
        "accel_reset_fraction": F("float", positive=True, maximum=1.0, required=False, default=0.7,
                                  doc="hysteresis: clear below this fraction of the trip level",
                                  why="the reset level lies below the trip level"),
        "rpm_band_rpm": F("float_list", nonneg=True, maximum=ROTOR_SPEED_RANGE["maximum"],
                          doc="[low, high] allowed rotor speed once spun up", why=ROTOR_SPEED_RANGE["why"]),
        # also within OVERSPEED_MAX_FACTOR of the rotor speed and the tachometer's max_rpm (plan_from_dict)
        "overspeed_rpm": F("float", minimum=ROTOR_SPEED_RANGE["minimum"], maximum=ROTOR_SPEED_RANGE["maximum"],
                           doc="trip in every state",
                           why="the rig's rotor-speed range; at most the tachometer's max_rpm and 1.25 x the rotor "
                               "speed (cross-checked): a higher limit could never trip"),
        "rpm_persistence_s": F("float", required=False, default=0.5, doc="out of band this long before tripping",
                               **_PERSIST),
        "tach_timeout_s": F("float", minimum=0.01, maximum=2.0, required=False, default=0.5,
                            doc="tachometer lost this long while spinning trips",
                            why="a few revolutions at 2000 rpm; beyond 2 s a runaway rotor is unsupervised"),
        "accel_stale_s": F("float", minimum=0.01, maximum=1.0, required=False, default=0.25,
                           doc="no accelerometer frame for this long trips",
                           why="at most two whirl cycles without a pylon measurement"),
        "accel_lost_samples_max": F("int", nonneg=True, maximum=1000, required=False, default=0,
                                    doc="lost accelerometer samples tolerated over the run",
                                    why="half a second of samples at 2 kHz: more switches the check off"),
        "accel_status_persistence_s": F("float", nonneg=True, maximum=2.0, required=False, default=0.1,
                                        doc="accelerometer samples flagged faulty (sensor fault, FIFO overflow, "
                                            "not synchronised) in every tick for this long trip",
                                        why="one FIFO hiccup must not stop a run; 2 s is four whirl cycles"),
        "frozen_window_s": F("float", minimum=0.2, maximum=5.0, required=False, default=1.0,
                             doc="window of the frozen-sensor check (activity of each accelerometer channel)",
                             why="several 1P periods (30 ms) to 10 whirl cycles"),
        "frozen_ratio": F("float", minimum=0.01, maximum=0.5, required=False, default=0.1,
                          doc="a channel whose activity falls below this fraction of its level at speed "
                              "is frozen (the rotor lines alone keep it well above)",
                          why="the rotor lines keep a live sensor well above a tenth of its level at speed"),
        "tunnel_over_plan_m_s": F("float", nonneg=True, maximum=3.0, required=False, default=0.5,
                                  doc="trip when the measured speed exceeds the highest step by this",
                                  why="beyond 3 m/s the tunnel could run far past V_crit before a trip"),
        "tunnel_persistence_s": F("float", nonneg=True, maximum=10.0, required=False, default=1.0,
                                  why="the tunnel's time constant is about 4 s; beyond 10 s an overspeed is unsupervised"),
        "min_damping_ratio": F("float", doc="trip when a tracked whirl mode's identified damping ratio is below "
                                            "(at the confidence damping_confidence)", **_DAMPING),
        "damping_confidence": F("float", minimum=0.5, maximum=0.999, required=False, default=0.95,
                                doc="the damping interlock trips when the damping is below min_damping_ratio, or "
                                    "a mode grows (damping below 0), at this one-sided confidence",
                                why="0.5 trips on the point estimate; above 0.999 (3.1 std) a violation could go "
                                    "unreported for several dwells"),
        "damping_reset_ratio": F("float", required=False, nullable=True,
                                 doc="clear above this (default min_damping_ratio + 0.002)", **_DAMPING),
        "margin_predicted_v_crit_m_s": F("float", required=False, nullable=True,
                                         doc="trip when V_crit(predicted) - V_tunnel falls below; "
                                             "negative lets the run go that far past V_crit; null: off "
                                             "(recorded in the run)", **_MARGIN),
        "margin_extrapolated_v_crit_m_s": F("float", required=False, nullable=True,
                                            doc="as margin_predicted_v_crit_m_s, for the extrapolated V_crit",
                                            **_MARGIN),
    }),
    "interlocks": S({name: S({"enabled": F("bool", required=False, default=True,
                                           doc="false switches the interlock off (recorded in the run)")},
                             required=False) for name in INTERLOCK_NAMES},
                    required=False, doc="switch an interlock off explicitly: interlocks.<name>.enabled: false"),
    "safety": S({
        "tick_s": F("float", minimum=0.005, maximum=0.1, required=False, default=0.02,
                    doc="procedure tick period; with the persistence it bounds trip-to-motor time",
                    why="the loop's own work is 1-3 ms per tick; at most half the PWM heartbeat period (0.2 s), "
                        "so every heartbeat is sent on time and the trip-to-motor bound stays short"),
        "motor_ramp_down_s": F("float", nonneg=True, maximum=2.0, required=False, default=0.0,
                               doc="duty ramp to 0 on a stop (0: STOP at once)",
                               why="the rotor's inertia already makes the thrust fade; a stop reaches zero within 2 s"),
        "stopped_rpm": F("float", minimum=5.0, maximum=120.0, required=False, default=60.0,
                         doc="the rotor counts as at rest below this, proven by the tachometer",
                         why="at 60 rpm the propeller holds 0.02 J and its tips move at 1.3 m/s; below 5 rpm the "
                             "proof would need 4 s of pulse silence"),
        "rest_tunnel_m_s": F("float", minimum=0.3, maximum=2.0, required=False, default=1.0,
                             doc="the tunnel counts as at rest below this, read by the pitot",
                             why="above the pitot's 0.3 m/s noise floor, too slow to windmill the propeller"),
        "rest_timeout_s": F("float", minimum=5.0, maximum=600.0, required=False, default=60.0,
                            doc="longest wait for the rig to come to rest after a stop; beyond it the "
                                "state is UNSAFE_UNCONFIRMED",
                            why="the coast-down from 2000 rpm takes about 10 s on the twin"),
        "preflight_timeout_s": F("float", minimum=0.1, maximum=120.0, required=False, default=5.0,
                                 doc="devices alive and plausible, recording open within this time",
                                 why="devices answer within seconds"),
        "prediction_timeout_s": F("float", required=False, default=300.0,
                                  doc="longest wait for the prediction in PREFLIGHT", **_WAIT),
        "assess_timeout_s": F("float", required=False, default=60.0, **_WAIT),
    }, required=False),
}, doc="a test plan")

_SAFETY_DEFAULTS = {k: f.default for k, f in PLAN_SCHEMA.fields["safety"].fields.items()}


@dataclass(frozen=True)
class Excitation:
    """How one step is excited (see :data:`EXCITATION_KINDS`)."""

    kind: str = "sim_tap"
    taps: int = 1
    interval_s: float = 15.0
    impulse_N_m_s: float = 0.004
    axis: str = "both"
    prompt_timeout_s: float = 120.0
    max_response_fraction: float | None = 0.5


@dataclass(frozen=True)
class Step:
    """One step of the campaign: a tunnel speed, or (``phase`` "ground") a rotor speed with the tunnel off.

    ``rpm`` is the step's rotor speed (None: the plan's ``rotor.speed_rpm``)."""

    index: int
    v_m_s: float
    dwell_s: float
    settle_time_s: float
    excitation: Excitation
    phase: str = "tunnel"
    rpm: float | None = None


@dataclass(frozen=True)
class StepRule:
    """The step size shrinks as the margin to the lower V_crit falls (``tunnel.step_rule``)."""

    fraction_of_margin: float
    min_step_m_s: float = 0.2

    def next_speed(self, v_now: float, v_planned: float, margin_m_s: float | None) -> float:
        """The next tunnel speed: the planned one, or closer when the margin is small."""
        if margin_m_s is None or not math.isfinite(margin_m_s) or v_planned <= v_now:
            return v_planned
        step = max(self.min_step_m_s, self.fraction_of_margin * margin_m_s)
        return v_planned if v_now + step >= v_planned - 1e-9 else round(v_now + step, 3)


@dataclass(frozen=True)
class HoldPoints:
    """Go/no-go holds before new tunnel speeds (``hold_points``)."""

    above_fraction_of_v_crit: float = 0.0
    timeout_s: float = 600.0

    def applies(self, v_next_m_s: float, v_crit_m_s: float | None) -> bool:
        """A hold before ``v_next``: every speed at fraction 0, and without a predicted V_crit."""
        if self.above_fraction_of_v_crit <= 0 or v_crit_m_s is None or not math.isfinite(v_crit_m_s):
            return True
        return v_next_m_s >= self.above_fraction_of_v_crit * v_crit_m_s - 1e-9


@dataclass(frozen=True)
class GroundTest:
    """The ground test before the tunnel steps (``ground_test``): its steps are :attr:`Plan.ground_steps`."""

    update_model: bool = True
    on_update_failure: str = "trip"


@dataclass(frozen=True)
class Limits:
    """The limits the interlocks enforce (all SI, units in the names)."""

    accel_rms_rad_s2: float
    accel_peak_rad_s2: float
    accel_window_s: float
    accel_band_hz: tuple | None
    accel_reset_fraction: float
    rpm_band_rpm: tuple
    overspeed_rpm: float
    rpm_persistence_s: float
    tach_timeout_s: float
    accel_stale_s: float
    accel_lost_samples_max: int
    tunnel_over_plan_m_s: float
    tunnel_persistence_s: float
    min_damping_ratio: float
    damping_reset_ratio: float
    margin_predicted_v_crit_m_s: float | None
    margin_extrapolated_v_crit_m_s: float | None
    accel_status_persistence_s: float = 0.1
    frozen_window_s: float = 1.0
    frozen_ratio: float = 0.1
    damping_confidence: float = 0.95


@dataclass(frozen=True)
class Plan:
    """A validated test plan. ``steps`` is the resolved list (ranges expanded, overrides applied)."""

    name: str
    description: str
    rotor_speed_rpm: float
    rotor_tolerance_rpm: float
    rotor_settle_time_s: float
    spin_up_timeout_s: float
    steps: tuple
    tunnel_tolerance_m_s: float
    settle_timeout_s: float
    max_holds: int
    max_damping_std: float
    method: str
    band_hz: tuple | None
    limits: Limits
    tick_s: float = 0.02
    motor_ramp_down_s: float = 0.0
    stopped_rpm: float = 60.0
    rest_tunnel_m_s: float = 1.0
    rest_timeout_s: float = 60.0
    identification_failures_max: int = 3
    on_identification_failure: str = "trip"
    disabled_interlocks: tuple = ()
    tunnel_settle_average_s: float = 0.0
    preflight_timeout_s: float = 5.0
    prediction_timeout_s: float = 300.0
    assess_timeout_s: float = 60.0
    undecided_std_fraction: float = 0.5
    on_undecided: str = "go"
    step_rule: StepRule | None = None
    ground_steps: tuple = ()
    ground_test: GroundTest | None = None
    hold_points: HoldPoints | None = None
    checklist: tuple = ()
    checklist_timeout_s: float = 900.0
    source: str = "<dict>"
    raw: Mapping = field(default_factory=dict, repr=False, compare=False)

    @property
    def max_speed_m_s(self) -> float:
        """Highest planned tunnel speed [m/s]."""
        return max(s.v_m_s for s in self.steps)

    @property
    def speeds_m_s(self) -> list[float]:
        """The planned tunnel speeds, in order (the ground test's steps are :attr:`ground_steps`)."""
        return [s.v_m_s for s in self.steps]

    @property
    def max_dwell_s(self) -> float:
        """The longest acquisition window a step can take, its extensions included [s]."""
        return max(s.dwell_s for s in self.steps + self.ground_steps) * (1 + self.max_holds)

    def to_dict(self) -> dict:
        """The validated plan as plain data (for the recording's attachments)."""
        return dict(self.raw)

    def with_changes(self, **kw) -> "Plan":
        return replace(self, **kw)


def plan_path(name: str | Path) -> Path:
    """Resolve a plan file: an existing path, or a name in the packaged ``procedures/plans``."""
    return packaged_file(name, "whirlrig.procedures", "plans", "test plan")


def _range_steps(r: Mapping, file: str) -> list[float]:
    start, stop, step = r["start_m_s"], r["stop_m_s"], r["step_m_s"]
    if stop < start:
        raise ConfigError(file, "tunnel.steps.range.stop_m_s", f"a speed >= start_m_s ({start})", stop)
    n = int(math.floor((stop - start) / step + 1e-9)) + 1
    if n > 1000:
        raise ConfigError(file, "tunnel.steps.range.step_m_s", "at most 1000 steps in the range", step)
    # rounded to 1e-9 m/s so 7 + 12 * 0.5 prints as 13.0, not 12.999999999
    return [round(start + i * step, 9) for i in range(n)]


def _excitation(d: Mapping | None, base: Excitation | None = None) -> Excitation:
    if not d:
        return base or Excitation()
    return Excitation(**{k: d[k] for k in Excitation.__dataclass_fields__ if k in d and d[k] is not None})


def plan_from_dict(data: Any, source: str = "<dict>", overrides: Iterable[str] = (), rig=None) -> Plan:
    """Validate a raw plan mapping and resolve it into a :class:`Plan`.

    Parameters
    ----------
    data : mapping
        Parsed YAML.
    source : str
        File name used in error messages.
    overrides : iterable of str
        ``KEY=VALUE`` with dotted plan keys (``limits.min_damping_ratio=0.002``).
    rig : validated rig, optional
        Fills ``rotor.speed_rpm: null`` from ``operating.rotor_speed_rpm`` and checks the
        steps against the rig's ``operating.free_stream_min_m_s`` / ``max``.
    """
    overrides = list(overrides)
    if overrides:
        if not isinstance(data, dict):
            raise ConfigError(source, "<top level>", "a mapping of keys", data)
        data = apply_overrides(data, overrides)
        source = overrides_label(source, overrides, prefix="plan.")
    try:                      # "range: null" (e.g. --set plan.tunnel.steps.range=null) means no range
        if data["tunnel"]["steps"].get("range", "") is None:
            data = copy.deepcopy(data)
            del data["tunnel"]["steps"]["range"]
    except (KeyError, TypeError, AttributeError):
        pass                  # validation names what is missing
    d = validate(PLAN_SCHEMA, data, source)
    file = source

    # -- tunnel steps: exactly one of a list or a range
    st = d["tunnel"]["steps"]
    if (st["speeds_m_s"] is None) == (st["range"] is None):
        raise ConfigError(file, "tunnel.steps", "exactly one of 'speeds_m_s' (a list) or 'range'",
                          "both" if st["speeds_m_s"] is not None else "neither")
    speeds = list(st["speeds_m_s"]) if st["speeds_m_s"] is not None else _range_steps(st["range"], file)
    if not speeds:
        raise ConfigError(file, "tunnel.steps.speeds_m_s", "at least one speed", speeds)
    for i, v in enumerate(speeds):
        if not v > 0:
            raise ConfigError(file, f"tunnel.steps.speeds_m_s[{i}]", "a positive speed in m/s", v)
    if rig is not None:
        op = rig.operating
        lo, hi = float(op.free_stream_min_m_s), float(op.free_stream_max_m_s)
        for i, v in enumerate(speeds):
            if v > hi + 1e-9:
                raise ConfigError(file, f"tunnel.steps[{i}]",
                                  f"a speed within the rig's operating range ({lo}-{hi} m/s, "
                                  f"{rig.get('_source', 'rig file')}: operating.free_stream_max_m_s)", v)

    # -- rotor speed
    rotor = d["rotor"]
    rpm = rotor["speed_rpm"]
    if rpm is None:
        if rig is None:
            raise ConfigError(file, "rotor.speed_rpm", "a rotor speed in rpm (or a rig to take it from)", None)
        rpm = float(rig.operating.rotor_speed_rpm)
    lim = dict(d["limits"])
    band = lim["rpm_band_rpm"]
    if len(band) != 2 or not band[0] < band[1]:
        raise ConfigError(file, "limits.rpm_band_rpm", "[low, high] with low < high", band)
    if not band[0] <= rpm <= band[1]:
        raise ConfigError(file, "limits.rpm_band_rpm", f"a band containing the rotor speed {rpm} rpm", band)
    if rotor["tolerance_rpm"] >= min(rpm - band[0], band[1] - rpm):
        raise ConfigError(file, "rotor.tolerance_rpm",
                          f"a tolerance inside the rpm band {band} around {rpm} rpm", rotor["tolerance_rpm"])
    if rig is not None:
        tach_max = float(device_settings(rig, "tach").max_rpm)
        if lim["overspeed_rpm"] > tach_max:
            raise ConfigError(file, "limits.overspeed_rpm",
                              f"a speed the tachometer can read (devices.tach.max_rpm = {tach_max:g} rpm in "
                              f"{rig.get('_source', 'the rig file')}): above it the interlock could never trip",
                              lim["overspeed_rpm"])
    if lim["overspeed_rpm"] <= band[1]:
        raise ConfigError(file, "limits.overspeed_rpm", f"a speed above the rpm band's top ({band[1]} rpm)",
                          lim["overspeed_rpm"])
    if lim["overspeed_rpm"] > OVERSPEED_MAX_FACTOR * rpm:
        raise ConfigError(file, "limits.overspeed_rpm",
                          f"a speed within {OVERSPEED_MAX_FACTOR:g} x the rotor speed ({OVERSPEED_MAX_FACTOR * rpm:g} rpm): "
                          "above it the interlock no longer protects the blades (switch it off explicitly with "
                          "interlocks.overspeed.enabled: false)", lim["overspeed_rpm"])
    if lim["accel_peak_rad_s2"] < lim["accel_rms_rad_s2"]:
        raise ConfigError(file, "limits.accel_peak_rad_s2",
                          f"a peak >= accel_rms_rad_s2 ({lim['accel_rms_rad_s2']})", lim["accel_peak_rad_s2"])
    for key in ("accel_band_hz",):
        b = lim[key]
        if b is not None and (len(b) != 2 or not 0 < b[0] < b[1]):
            raise ConfigError(file, f"limits.{key}", "[low, high] in Hz with 0 < low < high", b)
    acq = d["acquisition"]
    if acq["band_hz"] is not None and (len(acq["band_hz"]) != 2 or not 0 < acq["band_hz"][0] < acq["band_hz"][1]):
        raise ConfigError(file, "acquisition.band_hz", "[low, high] in Hz with 0 < low < high", acq["band_hz"])
    reset = lim["damping_reset_ratio"]
    if reset is None:
        reset = lim["min_damping_ratio"] + 0.002
    elif reset < lim["min_damping_ratio"]:
        raise ConfigError(file, "limits.damping_reset_ratio",
                          f"a ratio >= min_damping_ratio ({lim['min_damping_ratio']})", reset)

    limits = Limits(
        accel_rms_rad_s2=lim["accel_rms_rad_s2"], accel_peak_rad_s2=lim["accel_peak_rad_s2"],
        accel_window_s=lim["accel_window_s"],
        accel_band_hz=tuple(lim["accel_band_hz"]) if lim["accel_band_hz"] else None,
        accel_reset_fraction=lim["accel_reset_fraction"], rpm_band_rpm=(float(band[0]), float(band[1])),
        overspeed_rpm=lim["overspeed_rpm"], rpm_persistence_s=lim["rpm_persistence_s"],
        tach_timeout_s=lim["tach_timeout_s"], accel_stale_s=lim["accel_stale_s"],
        accel_lost_samples_max=lim["accel_lost_samples_max"], tunnel_over_plan_m_s=lim["tunnel_over_plan_m_s"],
        tunnel_persistence_s=lim["tunnel_persistence_s"], min_damping_ratio=lim["min_damping_ratio"],
        damping_reset_ratio=float(reset),
        margin_predicted_v_crit_m_s=lim["margin_predicted_v_crit_m_s"],
        margin_extrapolated_v_crit_m_s=lim["margin_extrapolated_v_crit_m_s"],
        accel_status_persistence_s=lim["accel_status_persistence_s"], frozen_window_s=lim["frozen_window_s"],
        frozen_ratio=lim["frozen_ratio"], damping_confidence=lim["damping_confidence"],
    )
    disabled = tuple(name for name, sec in (d["interlocks"] or {}).items() if sec is not None and not sec["enabled"])

    # -- steps with their overrides
    base_exc = _excitation(acq["excitation"])
    overrides_by_v: dict[float, dict] = {}
    for i, o in enumerate(d["steps"] or []):
        key = round(o["v_m_s"], 6)
        if key not in {round(v, 6) for v in speeds}:
            raise ConfigError(file, f"steps[{i}].v_m_s", "one of the tunnel steps " + ", ".join(f"{v:g}" for v in speeds),
                              o["v_m_s"])
        overrides_by_v[key] = o
    steps = []
    for i, v in enumerate(speeds):
        o = overrides_by_v.get(round(v, 6), {})
        exc = base_exc
        if o.get("excitation"):
            exc = replace(base_exc, **{k: val for k, val in o["excitation"].items() if val is not None})
        steps.append(Step(index=i, v_m_s=float(v),
                          dwell_s=float(o.get("dwell_s") or acq["dwell_s"]),
                          settle_time_s=float(o["settle_time_s"]) if o.get("settle_time_s") is not None
                          else float(d["tunnel"]["settle_time_s"]),
                          excitation=exc))
    _check_taps_fit(steps, file, "acquisition.excitation.interval_s")
    ground_steps, ground = _ground_steps(d, file, float(rpm), base_exc, limits, rig)
    rule = d["tunnel"]["step_rule"]
    holds = d["hold_points"]
    checklist = d["checklist"] or {}
    safety = d["safety"] or dict(_SAFETY_DEFAULTS)
    return Plan(
        name=d["name"], description=d["description"], rotor_speed_rpm=float(rpm),
        rotor_tolerance_rpm=rotor["tolerance_rpm"], rotor_settle_time_s=rotor["settle_time_s"],
        spin_up_timeout_s=rotor["spin_up_timeout_s"], steps=tuple(steps),
        tunnel_tolerance_m_s=d["tunnel"]["tolerance_m_s"], settle_timeout_s=d["tunnel"]["settle_timeout_s"],
        tunnel_settle_average_s=d["tunnel"]["settle_average_s"],
        max_holds=acq["max_holds"], max_damping_std=acq["max_damping_std"], method=acq["method"],
        band_hz=tuple(acq["band_hz"]) if acq["band_hz"] else None, limits=limits,
        tick_s=safety["tick_s"], motor_ramp_down_s=safety["motor_ramp_down_s"], stopped_rpm=safety["stopped_rpm"],
        rest_tunnel_m_s=safety["rest_tunnel_m_s"],
        rest_timeout_s=safety["rest_timeout_s"], preflight_timeout_s=safety["preflight_timeout_s"],
        prediction_timeout_s=safety["prediction_timeout_s"],
        assess_timeout_s=safety["assess_timeout_s"],
        identification_failures_max=acq["identification_failures_max"],
        on_identification_failure=acq["on_identification_failure"], disabled_interlocks=disabled,
        undecided_std_fraction=acq["undecided_std_fraction"], on_undecided=acq["on_undecided"],
        step_rule=None if rule is None or not rule["enabled"] else StepRule(rule["fraction_of_margin"],
                                                                            rule["min_step_m_s"]),
        ground_steps=ground_steps, ground_test=ground,
        hold_points=None if holds is None else HoldPoints(holds["above_fraction_of_v_crit"], holds["timeout_s"]),
        checklist=tuple(checklist.get("items") or ()), checklist_timeout_s=float(checklist.get("timeout_s") or 900.0),
        source=source, raw=d,
    )



def _check_taps_fit(steps, file, key: str) -> None:
    """Every step's taps fit in its dwell (``key`` names the interval in the error)."""
    for s in steps:
        e = s.excitation
        if e.taps > 1 and (e.taps - 1) * e.interval_s >= s.dwell_s:
            raise ConfigError(file, key, f"taps that fit in the dwell ({e.taps} taps every {e.interval_s} s in "
                                         f"{s.dwell_s} s)", e.interval_s)

def _ground_steps(d: Mapping, file: str, rpm: float, base_exc: Excitation, limits: Limits,
                  rig) -> tuple[tuple, GroundTest | None]:
    """The ground test's steps (tunnel off, one per rotor speed), checked against the rotor's limits."""
    g = d["ground_test"]
    if g is None or not g["enabled"]:
        return (), None
    speeds = list(g["rotor_speeds_rpm"] if g["rotor_speeds_rpm"] is not None
                  else (0.0, round(0.5 * rpm), round(0.75 * rpm), rpm))
    key = "ground_test.rotor_speeds_rpm"
    if not any(r > 0 for r in speeds) or len(speeds) < 2:
        raise ConfigError(file, key, "at least two rotor speeds, one of them turning (a ground test needs "
                                     "rotor-speed steps: the split against rpm separates the inertias)", speeds)
    lo_band, hi_band = rpm - limits.rpm_band_rpm[0], limits.rpm_band_rpm[1] - rpm
    tach_min = float(device_settings(rig, "tach").min_rpm) if rig is not None else 0.0
    for i, r in enumerate(speeds):
        if r == 0:
            continue
        if r < max(ROTOR_SPEED_RANGE["minimum"], tach_min, lo_band + 1.0):
            raise ConfigError(file, f"{key}[{i}]", f"0 (rotor still) or a speed the tachometer reads and the speed "
                                                   f"loop holds (at least {max(ROTOR_SPEED_RANGE['minimum'], tach_min):g} "
                                                   f"rpm)", r)
        if r + hi_band >= limits.overspeed_rpm:
            raise ConfigError(file, f"{key}[{i}]", f"a speed whose rpm band (+{hi_band:g} rpm) stays below the "
                                                   f"overspeed limit {limits.overspeed_rpm:g} rpm", r)
    exc = base_exc
    if g["excitation"]:
        exc = replace(base_exc, **{k: v for k, v in g["excitation"].items() if v is not None})
    steps = tuple(Step(index=i, v_m_s=0.0, dwell_s=float(g["dwell_s"]), settle_time_s=float(g["settle_time_s"]),
                       excitation=exc, phase="ground", rpm=float(r)) for i, r in enumerate(speeds))
    _check_taps_fit(steps, file, "ground_test.excitation.interval_s")
    return steps, GroundTest(bool(g["update_model"]), g["on_update_failure"])


def load_plan(path: str | Path, overrides: Iterable[str] = (), rig=None) -> Plan:
    """Load, override and validate a plan file (a path or a packaged name such as ``demonstrator``)."""
    p = plan_path(path)
    return plan_from_dict(load_yaml(p, "plan file"), str(p), overrides, rig=rig)

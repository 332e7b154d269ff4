"""Safety interlocks: objects with a trip condition, a reset condition and a readable reason.

In the spirit of Bluesky's suspenders (STYLE.md house rule 6), an interlock is
installed once on the machine and checked on every tick, in every state; no
step of the plan has to remember it. Each one has

* a **trip condition** that returns the reason in words ("pylon acceleration
  peak 18.2 rad/s2 above the limit 15 rad/s2") or ``None``;
* a **persistence**: the condition must hold this long before it trips
  (0 for the fast ones; a tunnel gust must not stop a run);
* a **reset condition** with hysteresis (``cleared``): once tripped, an
  interlock only counts as clear again below a lower threshold. Every trip
  sends the rig SAFE (terminal), so the reset matters for PREFLIGHT (a run
  cannot start while any interlock is tripped) and for the status display.

The bound on trip-to-motor time is ``persistence + tick_s``: the machine
issues :class:`~whirlrig.procedures.commands.MotorOff` in the very tick the
interlock trips, first in its command list, and the runner executes commands
in order before anything else.
"""

from __future__ import annotations

import math
import signal
import statistics
from collections import deque
from dataclasses import dataclass
from typing import Iterable

from ..base.clock import NS_PER_S
from .commands import Assessment, Observations, PredictionSummary

__all__ = [
    "Trip", "InterlockContext", "Interlock", "AccelerationLimit", "Overspeed", "RpmBand", "TachLost",
    "AccelStale", "DeviceFault", "TunnelOverspeed", "DampingLimit", "VcritMargin", "OperatorInterrupt",
    "AccelStatus", "FrozenSensor", "RecordingFailure", "InternalFault",
    "default_interlocks", "WHIRL_MODES", "INTERLOCK_NAMES", "distinct", "damping_verdict", "one_sided_z",
]

#: The tracked whirl modes the damping limit applies to.
WHIRL_MODES = ("backward", "forward")

# states in which the rotor is held at speed (the rpm band and tach loss are armed)
_AT_SPEED = frozenset({"SET_SPEED", "SETTLE", "EXCITE", "ACQUIRE", "ASSESS", "PAUSED", "HOLD_POINT", "UPDATE_MODEL"})


def distinct(value: float, limit: float, digits: int = 2, scale: float = 1.0, limit_g: bool = False) -> tuple[str, str]:
    """``value`` and ``limit`` (times ``scale``) printed with ``digits`` decimals, or with as many more as
    it takes for them to differ (a trip message never reads "0.20 % below the limit 0.20 %").
    ``limit_g``: the limit as the plan wrote it (``:g``, exact for a plan's number)."""
    v, lim = scale * float(value), scale * float(limit)
    for d in range(digits, 10):
        a, b = f"{v:.{d}f}", f"{lim:.{d}f}"
        if a != b:
            return a, (f"{lim:g}" if limit_g and float(f"{lim:g}") == lim else b)
    return f"{v:.10g}", f"{lim:.10g}"


def one_sided_z(confidence: float) -> float:
    """The one-sided normal quantile of ``confidence`` (1.645 at 0.95)."""
    from statistics import NormalDist

    return float(NormalDist().inv_cdf(float(confidence)))
_TERMINAL = frozenset({"SAFE", "DONE", "UNSAFE_UNCONFIRMED"})


@dataclass(frozen=True)
class Trip:
    """An interlock tripping: which, why, when the condition began and when it tripped [ns]."""

    interlock: str
    reason: str
    t_ns: int
    since_ns: int


@dataclass(frozen=True)
class InterlockContext:
    """What an interlock may know besides the observations (given by the machine each tick)."""

    state: str
    spun_up: bool = False                       # the rotor reached its band once (SPIN_UP done)
    heartbeat_on: bool = False                  # the runner is sending heartbeats
    prediction: PredictionSummary | None = None
    assessment: Assessment | None = None        # newest assessment of the run, None before the first
    rpm_target: float | None = None             # the rotor-speed set-point (the ground test steps it); None: the plan's


class Interlock:
    """Base class. Subclasses implement :meth:`condition`, optionally :meth:`cleared` and :meth:`armed`."""

    name: str = "interlock"
    description: str = ""

    def __init__(self, persistence_s: float = 0.0):
        if persistence_s < 0:
            raise ValueError(f"persistence_s must be >= 0, got {persistence_s}")
        self.persistence_s = float(persistence_s)
        self.tripped = False
        self.trip: Trip | None = None
        self._since_ns: int | None = None

    # -- the three hooks -------------------------------------------------------------------
    def armed(self, ctx: InterlockContext) -> bool:
        """Whether the condition applies in this context (default: every non-terminal state)."""
        return ctx.state not in _TERMINAL

    def condition(self, now_ns: int, obs: Observations, ctx: InterlockContext) -> str | None:
        """The trip condition: a reason in words when it holds, else ``None``."""
        raise NotImplementedError

    def cleared(self, now_ns: int, obs: Observations, ctx: InterlockContext) -> bool:
        """The reset condition (with hysteresis); default: the trip condition no longer holds."""
        return self.condition(now_ns, obs, ctx) is None

    # -- bookkeeping ---------------------------------------------------------------------
    def check(self, now_ns: int, obs: Observations, ctx: InterlockContext) -> Trip | None:
        """Evaluate once; return a :class:`Trip` the tick it trips, else ``None``."""
        if not self.armed(ctx):
            self._since_ns = None
            return None
        if self.tripped:
            if self.cleared(now_ns, obs, ctx):
                self.tripped = False
                self._since_ns = None
            return None
        reason = self.condition(now_ns, obs, ctx)
        if reason is None:
            self._since_ns = None
            return None
        if self._since_ns is None:
            self._since_ns = now_ns
        if now_ns - self._since_ns >= int(round(self.persistence_s * NS_PER_S)):
            self.tripped = True
            held = (now_ns - self._since_ns) / NS_PER_S
            if self.persistence_s > 0:
                reason = f"{reason} (for {held:.2f} s)"
            self.trip = Trip(self.name, reason, now_ns, self._since_ns)
            return self.trip
        return None

    def is_clear(self, now_ns: int, obs: Observations, ctx: InterlockContext) -> bool:
        """Clear = not tripped, or tripped and the reset condition holds now."""
        if self.tripped and self.cleared(now_ns, obs, ctx):
            self.tripped = False
        return not self.tripped

    def __repr__(self) -> str:
        return f"{type(self).__name__}(name={self.name!r}, tripped={self.tripped})"


class AccelerationLimit(Interlock):
    """Pylon angular acceleration (whirl band) above the RMS or peak limit: flutter onset."""

    name = "acceleration"
    description = "pylon acceleration RMS or peak above the limit (flutter onset)"

    def __init__(self, rms_rad_s2: float, peak_rad_s2: float, reset_fraction: float = 0.7):
        super().__init__(0.0)
        self.rms, self.peak, self.reset_fraction = float(rms_rad_s2), float(peak_rad_s2), float(reset_fraction)

    def condition(self, now_ns, obs, ctx):
        if obs.accel_peak is not None and obs.accel_peak > self.peak:
            a, b = distinct(obs.accel_peak, self.peak, limit_g=True)
            return f"pylon acceleration peak {a} rad/s2 above the limit {b} rad/s2 (flutter onset)"
        if obs.accel_rms is not None and obs.accel_rms > self.rms:
            a, b = distinct(obs.accel_rms, self.rms, limit_g=True)
            return f"pylon acceleration RMS {a} rad/s2 above the limit {b} rad/s2 (flutter onset)"
        return None

    def cleared(self, now_ns, obs, ctx):
        f = self.reset_fraction
        return ((obs.accel_peak is None or obs.accel_peak < f * self.peak)
                and (obs.accel_rms is None or obs.accel_rms < f * self.rms))


class Overspeed(Interlock):
    """Rotor above the overspeed limit, in every state (no persistence)."""

    name = "overspeed"
    description = "rotor speed above the overspeed limit"

    def __init__(self, overspeed_rpm: float, reset_rpm: float | None = None):
        super().__init__(0.0)
        self.limit = float(overspeed_rpm)
        self.reset = float(reset_rpm if reset_rpm is not None else 0.95 * overspeed_rpm)

    def condition(self, now_ns, obs, ctx):
        if obs.rpm is not None and obs.rpm > self.limit:
            a, b = distinct(obs.rpm, self.limit, 0, limit_g=True)
            return f"rotor overspeed: {a} rpm above {b} rpm"
        return None

    def cleared(self, now_ns, obs, ctx):
        return obs.rpm is None or obs.rpm < self.reset


class RpmBand(Interlock):
    """Rotor speed out of the plan's band once spun up (the speed loop lost control).

    The band is the plan's ``[low, high]`` around ``rotor.speed_rpm``; at another set-point (a ground-test
    step, ``InterlockContext.rpm_target``) the same band is shifted to it (``nominal_rpm`` the plan's speed).
    """

    name = "rpm_band"
    description = "rotor speed out of the plan's band"

    def __init__(self, low_rpm: float, high_rpm: float, persistence_s: float = 0.5, nominal_rpm: float | None = None):
        super().__init__(persistence_s)
        self.low, self.high = float(low_rpm), float(high_rpm)
        self.nominal = None if nominal_rpm is None else float(nominal_rpm)
        margin = 0.25 * (self.high - self.low)
        self.reset_band = (self.low + margin / 2, self.high - margin / 2)

    def _shift(self, ctx) -> float:
        if self.nominal is None or ctx.rpm_target is None:
            return 0.0
        return float(ctx.rpm_target) - self.nominal

    def armed(self, ctx):
        return ctx.spun_up and ctx.state in _AT_SPEED and (ctx.rpm_target is None or ctx.rpm_target > 0)

    def condition(self, now_ns, obs, ctx):
        if obs.rpm is None:
            return None                     # that is TachLost's business
        d = self._shift(ctx)
        lo, hi = self.low + d, self.high + d
        if not lo <= obs.rpm <= hi:
            near = lo if obs.rpm < lo else hi
            a, b = distinct(obs.rpm, near, 0)
            return f"rotor speed {a} rpm out of the band [{lo:g}, {hi:g}] rpm (edge {b})"
        return None

    def cleared(self, now_ns, obs, ctx):
        d = self._shift(ctx)
        return obs.rpm is not None and self.reset_band[0] + d <= obs.rpm <= self.reset_band[1] + d


class TachLost(Interlock):
    """No tachometer reading while the rotor should be turning."""

    name = "tach_lost"
    description = "tachometer signal lost while spinning"

    def __init__(self, timeout_s: float = 0.5):
        super().__init__(timeout_s)

    def armed(self, ctx):
        return ctx.spun_up and ctx.state in _AT_SPEED and (ctx.rpm_target is None or ctx.rpm_target > 0)

    def condition(self, now_ns, obs, ctx):
        if obs.tach_state != "ok" or obs.rpm is None:
            return f"tachometer signal lost (state '{obs.tach_state}')"
        return None


class AccelStale(Interlock):
    """Accelerometer frames stale (no new sample) or lost (counter gaps)."""

    name = "accel_stale"
    description = "accelerometer frames lost or stale"

    def __init__(self, max_age_s: float = 0.25, max_lost_samples: int = 0):
        super().__init__(0.0)
        self.max_age_ns = int(round(max_age_s * NS_PER_S))
        self.max_lost = int(max_lost_samples)

    def armed(self, ctx):
        return ctx.state not in _TERMINAL | {"IDLE", "PREFLIGHT"}

    def condition(self, now_ns, obs, ctx):
        if obs.accel_lost_samples > self.max_lost:
            return (f"{obs.accel_lost_samples} accelerometer samples lost "
                    f"(at most {self.max_lost} tolerated)")
        if obs.accel_last_ns < 0:
            return "no accelerometer frame received"
        age = now_ns - obs.accel_last_ns
        if age > self.max_age_ns:
            return (f"accelerometer frames stale: newest is {age / NS_PER_S:.3f} s old "
                    f"(limit {self.max_age_ns / NS_PER_S:g} s)")
        return None

    def cleared(self, now_ns, obs, ctx):
        return False if obs.accel_lost_samples > self.max_lost else self.condition(now_ns, obs, ctx) is None


class DeviceFault(Interlock):
    """A driver error or timeout, a device no longer alive, or the controller's watchdog dropping PWM."""

    name = "device_fault"
    description = "driver error or timeout"

    def armed(self, ctx):
        return ctx.state not in _TERMINAL | {"IDLE"}

    def condition(self, now_ns, obs, ctx):
        if obs.device_errors:
            return "device error: " + "; ".join(str(e) for e in obs.device_errors)
        dead = sorted(k for k, alive in obs.devices_alive.items() if not alive)
        if dead and ctx.state != "PREFLIGHT":
            return "device not alive: " + ", ".join(dead)
        if ctx.heartbeat_on and not obs.heartbeat_ok:
            return "speed controller's heartbeat watchdog dropped the PWM"
        return None


class TunnelOverspeed(Interlock):
    """Measured tunnel speed above the plan's highest step plus a margin."""

    name = "tunnel_overspeed"
    description = "tunnel speed above the plan"

    def __init__(self, max_m_s: float, persistence_s: float = 1.0, reset_margin_m_s: float = 0.2):
        super().__init__(persistence_s)
        self.limit = float(max_m_s)
        self.reset = self.limit - float(reset_margin_m_s)

    def condition(self, now_ns, obs, ctx):
        v = obs.tunnel_speed_m_s
        if v is not None and v > self.limit:
            a, b = distinct(v, self.limit)
            return f"tunnel speed {a} m/s above the plan's limit {b} m/s"
        return None

    def cleared(self, now_ns, obs, ctx):
        return obs.tunnel_speed_m_s is None or obs.tunnel_speed_m_s < self.reset


def damping_verdict(zeta: float, std: float | None, limit: float, z: float, std_fraction: float = 0.5) -> str:
    """What one damping estimate says against the limit, as flight-flutter practice decides.

    With ``s`` the estimate's std (0 when it has none) and ``z`` the one-sided normal quantile of the
    confidence (1.645 at 95 %):

    * ``"growing"``: ``zeta + z s < 0``, a significantly growing mode (trips at once, whatever the limit);
    * ``"violated"``: ``zeta + z s < limit``, significantly below the limit (trips);
    * ``"undecided"``: ``s > std_fraction |zeta - limit|``, too uncertain to decide (the dwell is extended);
    * ``"clear"`` otherwise.
    """
    s = 0.0 if std is None or not math.isfinite(std) else max(float(std), 0.0)
    if not math.isfinite(zeta):
        return "undecided"
    if zeta + z * s < 0.0:
        return "growing"
    if zeta + z * s < limit:
        return "violated"
    if s > std_fraction * abs(zeta - limit):
        return "undecided"
    return "clear"


class DampingLimit(Interlock):
    """Identified damping ratio of a tracked whirl mode significantly below the plan's minimum, or any
    identified mode significantly growing (:func:`damping_verdict`), checked on the newest assessment.

    The decision uses the estimate *and* its standard deviation: an estimate whose std leaves it
    undecided never trips (ASSESS extends the dwell instead); a statistically significant violation
    trips, and a significantly growing mode trips at once, at whichever step it is found. A mode that
    was not identified at a step cannot trip it (the acceleration limit still guards that step).
    The reset (hysteresis) needs the least-damped whirl mode above ``reset_damping_ratio``, with a std
    of at most ``max_std`` (the plan's ``max_damping_std``) when one is given.
    """

    name = "damping"
    description = "damping of a tracked whirl mode significantly below the limit, or a growing mode"

    def __init__(self, min_damping_ratio: float, reset_damping_ratio: float | None = None,
                 modes: Iterable[str] = WHIRL_MODES, max_std: float | None = None, confidence: float = 0.95):
        super().__init__(0.0)
        self.limit = float(min_damping_ratio)
        self.reset = float(reset_damping_ratio if reset_damping_ratio is not None else min_damping_ratio + 0.002)
        self.modes = tuple(modes)
        self.max_std = max_std
        self.confidence = float(confidence)
        self.z = one_sided_z(confidence)

    def _verdicts(self, ctx):
        a = ctx.assessment
        if a is None:
            return []
        out = []
        for m in a.modes:
            if not math.isfinite(m.damping_ratio):
                continue
            v = damping_verdict(m.damping_ratio, m.damping_ratio_std, self.limit, self.z)
            if v == "growing" or (v == "violated" and m.name in self.modes):
                out.append((v, m))
        return out

    def _describe(self, verdict: str, m, v_m_s: float) -> str:
        s = m.damping_ratio_std or 0.0
        upper = m.damping_ratio + self.z * s
        std = f"std {100 * s:.3f} %, " if m.damping_ratio_std is not None else "no std, "
        conf = f"{100 * self.confidence:g} %"
        if verdict == "growing":
            return (f"{m.name} mode growing: damping ratio {100 * m.damping_ratio:.3f} % at {v_m_s:.2f} m/s "
                    f"({std}{conf} upper bound {100 * upper:.3f} % < 0)")
        a, b = distinct(m.damping_ratio, self.limit, 2, 100.0)
        ua, ub = distinct(upper, self.limit, 3, 100.0)
        return (f"{m.name} whirl mode damping ratio {a} % below the limit {b} % at {v_m_s:.2f} m/s "
                f"({std}{conf} upper bound {ua} % < {ub} %)")

    def condition(self, now_ns, obs, ctx):
        found = self._verdicts(ctx)
        if not found:
            return None
        # a growing mode first, then the lowest damping
        verdict, m = min(found, key=lambda vm: (vm[0] != "growing", vm[1].damping_ratio))
        return self._describe(verdict, m, ctx.assessment.v_m_s)

    def cleared(self, now_ns, obs, ctx):
        a = ctx.assessment
        if a is None:
            return True
        whirl = [m for m in a.modes if m.name in self.modes and math.isfinite(m.damping_ratio)]
        if not whirl:
            return True
        m = min(whirl, key=lambda x: x.damping_ratio)
        credible = self.max_std is None or m.damping_ratio_std is None or m.damping_ratio_std <= self.max_std
        return credible and m.damping_ratio > self.reset and not self._verdicts(ctx)


class VcritMargin(Interlock):
    """Margin V_crit - V_tunnel below the plan's limit (``source``: predicted or extrapolated V_crit).

    A negative limit lets the run go that far past V_crit, which is what a
    demonstrator built to show the onset needs; the acceleration limit then
    stops it once the oscillation grows.
    """

    description = "margin to V_crit below the limit"

    def __init__(self, source: str, min_margin_m_s: float, persistence_s: float = 1.0, reset_m_s: float = 0.2):
        if source not in ("predicted", "extrapolated"):
            raise ValueError(f"source must be 'predicted' or 'extrapolated', got {source!r}")
        super().__init__(persistence_s)
        self.source = source
        self.name = f"margin_{source}_v_crit"
        self.limit = float(min_margin_m_s)
        self.reset = self.limit + float(reset_m_s)

    def armed(self, ctx):
        """Not while the tunnel comes down (SPIN_DOWN, STOPPING) nor after: a margin against a falling
        tunnel speed protects no flight point (issue 10)."""
        return ctx.state not in _TERMINAL and ctx.state not in ("STOPPING", "SPIN_DOWN")

    def _v_crit(self, ctx):
        if self.source == "predicted":
            return None if ctx.prediction is None else ctx.prediction.v_crit_m_s
        return None if ctx.assessment is None else ctx.assessment.v_crit_extrapolated_m_s

    def _margin(self, obs, ctx):
        vc = self._v_crit(ctx)
        if vc is None or obs.tunnel_speed_m_s is None or not math.isfinite(vc):
            return None, vc
        return vc - obs.tunnel_speed_m_s, vc

    def condition(self, now_ns, obs, ctx):
        margin, vc = self._margin(obs, ctx)
        if margin is not None and margin < self.limit:
            a, b = distinct(margin, self.limit)
            return (f"margin to the {self.source} V_crit {vc:.2f} m/s is {'+' if margin >= 0 else ''}{a} m/s at "
                    f"{obs.tunnel_speed_m_s:.2f} m/s, below the limit {'+' if self.limit >= 0 else ''}{b} m/s")
        return None

    def cleared(self, now_ns, obs, ctx):
        margin, _ = self._margin(obs, ctx)
        return margin is None or margin > self.reset


class OperatorInterrupt(Interlock):
    """Ctrl-C or another stop signal (SIGINT, SIGTERM, SIGHUP, SIGQUIT): the rig goes safe now."""

    name = "interrupt"
    description = "Ctrl-C or a stop signal"

    def condition(self, now_ns, obs, ctx):
        if not (obs.interrupted or obs.signals):
            return None
        if obs.signal_number:
            try:
                what = signal.Signals(obs.signal_number).name
            except ValueError:
                what = f"signal {obs.signal_number}"
            return f"stop signal {what} received" + (" (Ctrl-C)" if what == "SIGINT" else "")
        return "interrupted by the operator (Ctrl-C)"

    def cleared(self, now_ns, obs, ctx):
        return not (obs.interrupted or obs.signals)


class AccelStatus(Interlock):
    """Accelerometer samples flagged by their own status bits (sensor fault, FIFO overflow,
    not synchronised) in every tick for ``persistence_s``: the sensor says it cannot be believed."""

    name = "accel_status"
    description = "accelerometer status bits (fault, FIFO overflow, not synchronised)"

    def armed(self, ctx):
        return ctx.state not in _TERMINAL | {"IDLE"}

    def condition(self, now_ns, obs, ctx):
        if obs.accel_flagged > 0:
            return (f"{obs.accel_flagged} accelerometer samples flagged by the sensors ({obs.accel_flags or 'status'}) "
                    "in the last tick")
        return None


class FrozenSensor(Interlock):
    """A frozen or dead accelerometer channel while the rotor turns.

    Judged once per window of :class:`~whirlrig.procedures.health.ActivityMonitor`:

    * a channel whose value did not change at all over the window is frozen;
    * a sensor axis moving less than ``ratio`` times the same axis of another node (both
      carry the support's rotor vibration) has collapsed (the cross-check between channels);
    * a channel moving less than ``ratio`` times its own level over the first windows at
      this rotor speed has collapsed: the rotor's 1P/3P lines scale with rpm^2 and the rpm is
      held in its band, so at an unchanged rpm the level cannot fall tenfold (the cross-check
      against the rpm lines; the reference restarts if the rpm moves by more than 5 %).
    """

    name = "frozen_sensor"
    description = "frozen or dead accelerometer channel while the rotor turns"

    def __init__(self, ratio: float = 0.1, min_windows: int = 3, history: int = 10):
        super().__init__(0.0)
        if not 0 < ratio < 1:
            raise ValueError(f"ratio must be in (0, 1), got {ratio}")
        self.ratio = float(ratio)
        self.min_windows = int(min_windows)
        self._ref: dict[str, deque] = {}
        self._ref_rpm: float | None = None
        self._history = int(history)
        self._seen_ns = -1
        self._verdict: str | None = None

    def armed(self, ctx):
        return ctx.spun_up and ctx.state in _AT_SPEED

    def condition(self, now_ns, obs, ctx):
        if obs.accel_activity_ns != self._seen_ns:
            self._seen_ns = obs.accel_activity_ns
            self._verdict = self._judge(obs)
        return self._verdict

    def _judge(self, obs) -> str | None:
        act = dict(obs.accel_activity or {})
        rpm = obs.rpm
        if not act or rpm is None:
            return None                         # no data (accel_stale) or no rpm (tach_lost)
        at = f"while the rotor turns at {rpm:.0f} rpm"
        if obs.accel_constant:
            return f"accelerometer channel(s) {', '.join(obs.accel_constant)} constant over the last window {at}: frozen"
        low = self._cross_node(act)
        if low is not None:
            return low + f" {at}: frozen or dead sensor"
        if self._ref_rpm is None or abs(rpm - self._ref_rpm) > 0.05 * self._ref_rpm:
            self._ref.clear()
            self._ref_rpm = float(rpm)
        if all(len(self._ref.get(c, ())) >= self.min_windows for c in act):
            ref = {c: statistics.median(self._ref[c]) for c in act}
            low = [c for c in act if ref[c] > 0 and act[c] < self.ratio * ref[c]]
            if low:
                alive = [c for c in act if c not in low]
                cross = (f"; {', '.join(alive[:3])}{' ...' if len(alive) > 3 else ''} kept their level" if alive
                         else "; every channel collapsed together")
                c = low[0]
                return (f"accelerometer activity of {c} collapsed to {act[c]:.3g} from {ref[c]:.3g} {at}{cross}: "
                        "frozen or dead sensor")
        for c, v in act.items():
            self._ref.setdefault(c, deque(maxlen=self._history)).append(v)
        return None

    def _cross_node(self, act: dict) -> str | None:
        """Same axis on different nodes: ``node<i>_<ax>_m_s2``."""
        by_axis: dict[str, list] = {}
        for c, v in act.items():
            parts = c.split("_")
            if len(parts) == 4 and parts[0].startswith("node") and parts[2:] == ["m", "s2"]:
                by_axis.setdefault(parts[1], []).append((c, v))
        for ax, chans in sorted(by_axis.items()):
            if len(chans) < 2:
                continue
            top = max(v for _, v in chans)
            for c, v in chans:
                if top > 0 and v < self.ratio * top:
                    other = next(o for o, w in chans if w == top)
                    return f"accelerometer {c} moves {v:.3g} m/s2, less than {self.ratio:g} x {other} ({top:.3g} m/s2)"
        return None


class RecordingFailure(Interlock):
    """The recording failed (disk full, permissions, its queue overflowed): the run stops,
    what was recorded stays readable (``whirl recover``)."""

    name = "recording"
    description = "recording failed"

    def condition(self, now_ns, obs, ctx):
        return f"recording failed: {obs.recording_error}" if obs.recording_error else None


class InternalFault(Interlock):
    """A software fault outside the loop: a thread died, a sink failed. Cannot be switched off."""

    name = "internal_fault"
    description = "a thread or sink of the run failed"

    def condition(self, now_ns, obs, ctx):
        if obs.internal_errors:
            return "software fault: " + "; ".join(str(e) for e in obs.internal_errors)
        return None


#: Interlocks a plan may switch off explicitly (``interlocks.<name>.enabled: false``, recorded in the
#: run); the operator's stop and the software-fault interlock cannot be switched off.
INTERLOCK_NAMES = ("acceleration", "overspeed", "rpm_band", "tach_lost", "accel_stale", "device_fault",
                   "tunnel_overspeed", "damping", "margin_predicted_v_crit", "margin_extrapolated_v_crit",
                   "accel_status", "frozen_sensor", "recording")


def default_interlocks(plan) -> list[Interlock]:
    """The interlocks every run installs, with the plan's limits (order = priority in a tick),
    less those the plan switched off (``plan.disabled_interlocks``)."""
    lim = plan.limits
    locks: list[Interlock] = [
        OperatorInterrupt(),
        AccelerationLimit(lim.accel_rms_rad_s2, lim.accel_peak_rad_s2, lim.accel_reset_fraction),
        Overspeed(lim.overspeed_rpm),
        RpmBand(lim.rpm_band_rpm[0], lim.rpm_band_rpm[1], lim.rpm_persistence_s, nominal_rpm=plan.rotor_speed_rpm),
        TachLost(lim.tach_timeout_s),
        AccelStale(lim.accel_stale_s, lim.accel_lost_samples_max),
        DeviceFault(),
        TunnelOverspeed(plan.max_speed_m_s + lim.tunnel_over_plan_m_s, lim.tunnel_persistence_s),
        DampingLimit(lim.min_damping_ratio, lim.damping_reset_ratio, max_std=plan.max_damping_std,
                     confidence=getattr(lim, "damping_confidence", 0.95)),
    ]
    if lim.margin_predicted_v_crit_m_s is not None:
        locks.append(VcritMargin("predicted", lim.margin_predicted_v_crit_m_s, lim.tunnel_persistence_s))
    if lim.margin_extrapolated_v_crit_m_s is not None:
        locks.append(VcritMargin("extrapolated", lim.margin_extrapolated_v_crit_m_s, lim.tunnel_persistence_s))
    locks += [AccelStatus(getattr(lim, "accel_status_persistence_s", 0.1)),
              FrozenSensor(getattr(lim, "frozen_ratio", 0.1)), RecordingFailure(), InternalFault()]
    off = set(getattr(plan, "disabled_interlocks", ()))
    return [lk for lk in locks if lk.name not in off]

"""The procedure state machine: deterministic, tick-driven, hardware-free.

``machine.tick(now_ns, observations) -> list[Command]`` is the only entry
point. The machine keeps no threads, never sleeps and never calls a device;
a test drives it with hand-made :class:`~whirlrig.procedures.commands.Observations`
and checks the commands it returns (STYLE.md house rule 5, Bluesky's
plans-as-messages). The legal transitions are data (:data:`TRANSITIONS`); any
other transition raises :class:`IllegalTransition`.

The campaign::

    IDLE -> PREFLIGHT -> SPIN_UP -> [ SET_SPEED -> SETTLE -> EXCITE -> ACQUIRE -> ASSESS ]* -> SPIN_DOWN -> DONE
                                      ^____________________ go (next step) ______________|
                                                                  hold: ASSESS -> EXCITE (same step)
    PAUSE / RESUME from the at-speed states (the rig holds its condition), SKIP to the next step,
    ABORT from any state, and STOPPING on any interlock trip, abort or stop signal.

    With the plan's optional phases (issues 10, 11, 13):

    PREFLIGHT -> CHECKLIST (each item acknowledged) -> GROUND_TEST (tunnel off) ->
        [ (SPIN_UP to the step's rpm ->) SET_SPEED -> SETTLE -> EXCITE -> ACQUIRE -> ASSESS ]* ground steps
        -> UPDATE_MODEL (the ground test updates the structural model) -> SPIN_UP -> the tunnel steps;
    ASSESS -> HOLD_POINT (the operator's 'go' / 'stop') -> SET_SPEED, before each new speed the plan holds;
    ASSESS -> EXCITE with the window kept: the dwell extended while the damping is too uncertain to decide
    (:mod:`whirlrig.procedures.decisions`).

    Steps are numbered in the order the run takes them (the ground test's first, then the tunnel's,
    with any step the step rule inserts); :attr:`ProcedureMachine.steps` holds them.

    STOPPING -> SAFE                  the rig confirmed at rest (terminal)
             -> UNSAFE_UNCONFIRMED    not confirmed within safety.rest_timeout_s (terminal)

SAFE means at rest
------------------
STOPPING commands the motor off first (:class:`~whirlrig.procedures.commands.MotorOff`:
STOP at once, or a ramp of ``safety.motor_ramp_down_s`` <= 2 s ended by
:class:`~whirlrig.procedures.commands.StopHeartbeat`, after which the runner stops
talking to the controller so its watchdog drops the PWM too), then the tunnel to
zero. It then waits for the rig to come to rest, and only then is the state SAFE:

* the rotor below ``safety.stopped_rpm``, *proven by the tachometer*: its estimate,
  or its bound from a silence after a slowing revolution
  (:attr:`Observations.rpm_bound`); a missing reading is unknown, never at rest;
* the tunnel below ``safety.rest_tunnel_m_s``, read by the pitot (a stale or
  missing reading is unknown);
* the controller not reporting its output on (when it can be read back).

If that is not confirmed within ``safety.rest_timeout_s`` (a stuck output stage, a
propeller windmilling in a tunnel that stays up, a lost tachometer), or the operator
stops the wait (a third stop signal), the state is UNSAFE_UNCONFIRMED, with exit
code 5 and the reason, and nothing claims the rig is safe. DONE (the end of the
campaign) needs the same confirmation. A second stop signal skips the ramp.

Each tick does, in this order:

1. take the new prediction / assessment from the observations;
2. check every interlock (in every state); a trip sends the machine SAFE and
   the :class:`~whirlrig.procedures.commands.MotorOff` command is the first
   command of that very tick;
3. apply the operator's words (pause, resume, skip, abort, ack);
4. run the current state's logic (timers, tolerances, decisions).
"""

from __future__ import annotations

import enum
import math
from collections import deque
from dataclasses import asdict
from typing import Callable, Iterable, Mapping

from ..base.clock import NS_PER_S
from ..base.errors import RigError
from dataclasses import replace

from .commands import (Assessment, Command, ComputePrediction, Excite, Finish, ModelUpdate, MotorOff, Observations,
                       PredictionSummary, Prompt, RequestAssessment, SetRotorSpeed, SetTunnelSpeed,
                       StopHeartbeat, TunnelStop, UpdateModel)
from .decisions import Decision, band_for, governing_margin, hold_text, step_decision, tap_impulse
from .events import Event, EventKind, EventLevel, EventLog, ExitCode, signal_exit_code
from .interlocks import Interlock, InterlockContext, Trip, default_interlocks
from .plan import Plan, Step

__all__ = ["State", "TRANSITIONS", "RESUME_TARGET", "SKIPPABLE", "OPERATOR_WORDS", "Decision",
           "IllegalTransition", "check_transition", "ProcedureMachine", "rest_state"]


class State(str, enum.Enum):
    IDLE = "IDLE"
    PREFLIGHT = "PREFLIGHT"
    SPIN_UP = "SPIN_UP"
    SET_SPEED = "SET_SPEED"
    SETTLE = "SETTLE"
    EXCITE = "EXCITE"
    ACQUIRE = "ACQUIRE"
    ASSESS = "ASSESS"
    PAUSED = "PAUSED"
    CHECKLIST = "CHECKLIST"
    GROUND_TEST = "GROUND_TEST"
    UPDATE_MODEL = "UPDATE_MODEL"
    HOLD_POINT = "HOLD_POINT"
    SPIN_DOWN = "SPIN_DOWN"
    DONE = "DONE"
    STOPPING = "STOPPING"
    SAFE = "SAFE"
    UNSAFE_UNCONFIRMED = "UNSAFE_UNCONFIRMED"

    def __str__(self) -> str:
        return self.value


S = State

#: The legal transitions, as data. STOPPING is reachable from every state but the terminal ones
#: (trip, abort, stop signal); it ends SAFE (confirmed at rest) or UNSAFE_UNCONFIRMED.
TRANSITIONS: Mapping[State, frozenset] = {
    S.IDLE: frozenset({S.PREFLIGHT, S.STOPPING}),
    S.PREFLIGHT: frozenset({S.SPIN_UP, S.CHECKLIST, S.GROUND_TEST, S.STOPPING}),
    S.CHECKLIST: frozenset({S.SPIN_UP, S.GROUND_TEST, S.STOPPING}),
    S.GROUND_TEST: frozenset({S.SET_SPEED, S.SPIN_UP, S.STOPPING}),             # rotor still first, or spin up
    S.SPIN_UP: frozenset({S.SET_SPEED, S.HOLD_POINT, S.PAUSED, S.STOPPING}),
    S.SET_SPEED: frozenset({S.SETTLE, S.SET_SPEED, S.PAUSED, S.SPIN_DOWN, S.STOPPING}),   # SET_SPEED->SET_SPEED: skip
    S.SETTLE: frozenset({S.EXCITE, S.SET_SPEED, S.PAUSED, S.SPIN_DOWN, S.STOPPING}),
    S.EXCITE: frozenset({S.ACQUIRE, S.SET_SPEED, S.PAUSED, S.SPIN_DOWN, S.STOPPING}),
    S.ACQUIRE: frozenset({S.ASSESS, S.SET_SPEED, S.PAUSED, S.SPIN_DOWN, S.STOPPING}),
    S.ASSESS: frozenset({S.SET_SPEED, S.EXCITE, S.SPIN_DOWN, S.PAUSED, S.STOPPING,
                         S.SPIN_UP, S.UPDATE_MODEL, S.HOLD_POINT}),        # next ground rpm, model update, hold
    S.UPDATE_MODEL: frozenset({S.SPIN_UP, S.STOPPING}),
    S.HOLD_POINT: frozenset({S.SET_SPEED, S.SPIN_DOWN, S.EXCITE, S.HOLD_POINT, S.STOPPING}),   # go, stop, timeout
    S.PAUSED: frozenset({S.SPIN_UP, S.SET_SPEED, S.SETTLE, S.ASSESS, S.SPIN_DOWN, S.STOPPING}),
    S.SPIN_DOWN: frozenset({S.DONE, S.STOPPING}),
    S.STOPPING: frozenset({S.SAFE, S.UNSAFE_UNCONFIRMED}),
    S.DONE: frozenset(),
    S.SAFE: frozenset(),
    S.UNSAFE_UNCONFIRMED: frozenset(),
}

#: Where RESUME goes, by the state PAUSE interrupted. A step interrupted while settling, exciting or
#: acquiring starts again from SETTLE: its window must not straddle the pause.
RESUME_TARGET: Mapping[State, State] = {
    S.SPIN_UP: S.SPIN_UP,
    S.SET_SPEED: S.SET_SPEED,
    S.SETTLE: S.SETTLE,
    S.EXCITE: S.SETTLE,
    S.ACQUIRE: S.SETTLE,
    S.ASSESS: S.ASSESS,
}

#: States SKIP (go to the next step) is accepted in.
SKIPPABLE = frozenset({S.SET_SPEED, S.SETTLE, S.EXCITE, S.ACQUIRE, S.ASSESS, S.PAUSED})

#: The operator's words. ``ack`` answers a prompt (tap done, tunnel set, a checklist item); ``go`` and
#: ``stop`` answer a hold point (``stop`` elsewhere means ``abort``); ``note TEXT`` records a note.
OPERATOR_WORDS = ("pause", "resume", "skip", "abort", "ack", "go", "stop", "note")
_ALIASES = {"p": "pause", "r": "resume", "s": "skip", "a": "abort", "ok": "ack", "tap": "ack",
            "tapped": "ack", "y": "ack", "yes": "ack", "continue": "resume", "q": "abort"}

_TERMINAL = frozenset({S.DONE, S.SAFE, S.UNSAFE_UNCONFIRMED})


class IllegalTransition(RigError):
    """A transition not in :data:`TRANSITIONS` was attempted (a programming error, never an operator's)."""

    def __init__(self, source: State, target: State):
        self.source, self.target = State(source), State(target)
        legal = ", ".join(sorted(s.value for s in TRANSITIONS[self.source])) or "none (terminal)"
        super().__init__(f"illegal transition {self.source.value} -> {self.target.value} (legal from "
                         f"{self.source.value}: {legal})")


def check_transition(source: State | str, target: State | str) -> None:
    """Raise :class:`IllegalTransition` unless ``source -> target`` is in :data:`TRANSITIONS`."""
    source, target = State(source), State(target)
    if target not in TRANSITIONS[source]:
        raise IllegalTransition(source, target)


def rest_state(plan: Plan, o: Observations) -> tuple[bool, str]:
    """(at rest, why) from one tick's observations (module docstring, "SAFE means at rest")."""
    speed = o.rpm if o.rpm is not None else o.rpm_bound
    if speed is None:
        return False, "rotor speed unknown (the tachometer proves nothing: no reading, or its signal was lost)"
    if not speed < plan.stopped_rpm:
        return False, f"rotor at {speed:.0f} rpm (at rest below {plan.stopped_rpm:g} rpm)"
    v = o.tunnel_speed_m_s
    if v is None or not math.isfinite(v):
        return False, "tunnel speed unknown (no fresh pitot reading)"
    if not v < plan.rest_tunnel_m_s:
        return False, f"tunnel at {v:.2f} m/s (at rest below {plan.rest_tunnel_m_s:g} m/s)"
    if o.pwm_output_off is False:
        return False, "the speed controller reports its output still on"
    how = f"below {speed:.0f} rpm" if o.rpm is None else f"at {speed:.0f} rpm"
    return True, f"rotor {how} (tachometer), tunnel at {v:.2f} m/s (pitot)"


def _s(ns: int) -> float:
    return ns / NS_PER_S


def _fmt(x, spec: str = ".2f") -> str:
    return "--" if x is None or not math.isfinite(x) else format(x, spec)


def _ns(seconds: float) -> int:
    return int(round(seconds * NS_PER_S))


class ProcedureMachine:
    """The campaign of one :class:`~whirlrig.procedures.plan.Plan` as a tick-driven state machine.

    Parameters
    ----------
    plan : Plan
    interlocks : list of Interlock, optional
        Default :func:`~whirlrig.procedures.interlocks.default_interlocks` of the plan.
    events : EventLog, optional
        Where events go (a new log by default); subscribe sinks to it.
    manual_tunnel : bool
        The tunnel is set by the operator: SET_SPEED and SAFE also prompt.
    decide : callable, optional
        ``decide(machine, assessment) -> (Decision, reason)`` replaces the default go/hold/stop rule.
    """

    def __init__(self, plan: Plan, interlocks: Iterable[Interlock] | None = None, events: EventLog | None = None,
                 *, manual_tunnel: bool = False,
                 decide: Callable[["ProcedureMachine", Assessment], tuple] | None = None):
        self.plan = plan
        self.interlocks: list[Interlock] = list(default_interlocks(plan) if interlocks is None else interlocks)
        names = [lk.name for lk in self.interlocks]
        if len(set(names)) != len(names):
            raise ValueError(f"interlock names must be unique, got {names}")
        self.events = events if events is not None else EventLog()
        self.manual_tunnel = bool(manual_tunnel)
        self._decide = decide or ProcedureMachine.default_decision
        self.state = S.IDLE
        self.step_index = -1
        self.steps: list[Step] = []                       # the steps taken so far, in order (the current last)
        self.holds = 0
        self.prediction: PredictionSummary | None = None
        self.prior_prediction: PredictionSummary | None = None    # before the ground test updated the model
        self.model_update: ModelUpdate | None = None
        self.assessments: list[Assessment] = []           # one per ASSESS, in order
        self.last_assessment: Assessment | None = None
        self.spun_up = False
        self.heartbeat_on = True
        self.finished = False
        self.exit_code: int | None = None
        self.outcome = ""
        self.reason = ""
        self.trip: Trip | None = None
        self.safe_since_ns: int | None = None         # STOPPING entered (trip, abort, signal, end of campaign)
        self.rest_ns: int | None = None               # the rig confirmed at rest
        self.rest_reason = ""                         # what was confirmed, or why it could not be
        self.failed_identifications = 0               # in a row
        self._now = 0
        self._obs = Observations()
        self._entered_ns = 0
        self._step_started_ns = 0
        self._band_since_ns: int | None = None
        self._in_band = False
        self._tunnel_readings: deque = deque()        # (t_ns, V) over the plan's tunnel.settle_average_s
        self._paused_from: State | None = None
        self._resuming = False
        self._phase_ns = 0
        self._acked = False
        self._window_t0_ns = 0
        self._taps_done = 0
        self._request_id = 0
        self._pending_request: RequestAssessment | None = None
        self._spin_down_phase = 0
        self._heartbeat_stop_ns: int | None = None
        self._exit_on_safe = ExitCode.TRIPPED
        self._out: list[Command] = []
        # issues 10, 11, 13: steps as taken, the ground test, extended dwells, hold points, the checklist
        self._planned = 0                             # index of the next planned tunnel step (plan.steps)
        self._next: Step | None = None                # the step SET_SPEED enters next
        self._rpm_target = 0.0                        # the rotor-speed set-point
        self._segment_t0_ns = 0                       # start of the current dwell of the window
        self._extensions = 0                          # dwells appended to the current window
        self._extend = False                          # the next EXCITE extends the window
        self._tap_times: list[int] = []
        self._go_word = ""                            # 'go' or 'stop' answering a hold point
        self._check_item = 0
        self._update_request = 0
        self._ground_done = False                     # the ground test's last step assessed
        self._decision_data: dict = {}

    # ------------------------------------------------------------------ public API
    @property
    def step(self) -> Step | None:
        """The current step (``steps[step_index]``), None before the first."""
        if 0 <= self.step_index < len(self.steps):
            return self.steps[self.step_index]
        return None

    @property
    def n_steps(self) -> int:
        """Steps taken plus those still planned (grows when the step rule inserts one)."""
        ground_left = len(self.plan.ground_steps) - sum(st.phase == "ground" for st in self.steps)
        return len(self.steps) + max(ground_left, 0) + max(len(self.plan.steps) - self._planned, 0)

    @property
    def in_ground_test(self) -> bool:
        st = self.step
        return st is not None and st.phase == "ground"

    def can(self, target: State | str) -> bool:
        return State(target) in TRANSITIONS[self.state]

    def context(self) -> InterlockContext:
        return InterlockContext(state=self.state.value, spun_up=self.spun_up, heartbeat_on=self.heartbeat_on,
                                prediction=self.prediction, assessment=self.last_assessment,
                                rpm_target=self._rpm_target)

    def tick(self, now_ns: int, obs: Observations) -> list[Command]:
        """Advance the machine to ``now_ns`` given ``obs``; return the commands to execute, in order."""
        if now_ns < self._now:
            raise ValueError(f"time went backwards: tick at {now_ns} ns after {self._now} ns")
        self._now = int(now_ns)
        self._obs = obs
        self._keep_tunnel_reading()
        self._out = []
        if self.finished:
            return []
        # 1. new results
        if obs.prediction is not None and self.prediction is None:
            self.prediction = obs.prediction
            vc = obs.prediction.v_crit_m_s
            self._event(EventKind.INFO, "prediction: V_crit " + (f"{vc:.2f} m/s ({obs.prediction.critical_mode} mode)"
                                                                 if vc is not None else "none in range"),
                        obs.prediction.to_json() | {"modes": None})
        a = obs.assessment
        if (a is not None and self._pending_request is not None and a.request_id == self._pending_request.request_id
                and (self.last_assessment is None or self.last_assessment.request_id != a.request_id)):
            req = self._pending_request
            if a.phase != req.phase:                        # an assessor that does not know the phases
                a = replace(a, phase=req.phase)
            if req.phase == "ground":
                # tunnel off: no flutter speed to extrapolate (a V_crit "extrapolated" over rotor speeds at zero
                # wind would arm the margin interlocks on nonsense); the rotor held still (no tach pulses, rpm 0)
                # is the assessor's to say (procedures/assess.py), from the window it measured
                a = replace(a, v_crit_extrapolated_m_s=None, v_crit_interval_m_s=None)
            self._record_assessment(a)
        u = obs.model_update
        if u is not None and u.request == self._update_request and self.model_update is None and self._update_request:
            self.model_update = u
        # 2. interlocks, every tick in every non-terminal state
        if self.state not in _TERMINAL:
            ctx = self.context()
            trips = [t for t in (lk.check(self._now, obs, ctx) for lk in self.interlocks) if t is not None]
            for t in trips:
                self._event(EventKind.INTERLOCK, f"interlock '{t.interlock}' tripped: {t.reason}",
                            {"interlock": t.interlock, "tripped": True, "reason": t.reason,
                             "since_ns": t.since_ns}, level=EventLevel.ERROR)
            if trips:
                first = trips[0]
                code = ExitCode.TRIPPED
                if first.interlock == "interrupt":
                    code = signal_exit_code(obs.signal_number) if obs.signal_number else ExitCode.INTERRUPTED
                self._go_safe(f"interlock '{first.interlock}': {first.reason}", code, first)
        # 3. operator
        for word in obs.operator:
            self._operator(str(word))
        # 4. the state's own logic
        handler = getattr(self, f"_tick_{self.state.value.lower()}")
        handler()
        return self._out

    def external_trip(self, now_ns: int, name: str, reason: str) -> list[Command]:
        """Trip from outside the tick (e.g. a run watchdog); returns the SAFE commands to execute."""
        if self.state in _TERMINAL:
            return []
        self._now = max(self._now, int(now_ns))
        self._out = []
        self._fail(name, reason)
        return self._out

    # ------------------------------------------------------------------ helpers
    def _event(self, kind: EventKind, message: str, data: dict | None = None,
               level: EventLevel = EventLevel.INFO) -> Event:
        return self.events.append(Event(self._now, kind, self.state.value, self.step_index, message, data or {},
                                        level))

    def _emit(self, cmd: Command) -> None:
        self._out.append(cmd)
        if isinstance(cmd, UpdateModel):          # its assessments are events already: name them only
            data = {"assessments": [a.request_id for a in cmd.assessments], "v_m_s": list(cmd.v_m_s), "rpm": cmd.rpm,
                    "request_id": cmd.request_id}
        else:
            data = {k: (list(v) if isinstance(v, tuple) else v) for k, v in asdict(cmd).items()}
        self._event(EventKind.COMMAND, f"{cmd.name} " + ", ".join(f"{k}={v}" for k, v in data.items()),
                    {"command": cmd.name, **data})

    def _go(self, target: State, reason: str) -> None:
        check_transition(self.state, target)
        source = self.state
        self.state = target
        self._entered_ns = self._now
        level = {S.STOPPING: EventLevel.ERROR if self._exit_on_safe != ExitCode.DONE else EventLevel.INFO,
                 S.UNSAFE_UNCONFIRMED: EventLevel.FATAL, S.SAFE: EventLevel.WARNING}.get(target, EventLevel.INFO)
        self._event(EventKind.TRANSITION, f"{source.value} -> {target.value}: {reason}",
                    {"from": source.value, "to": target.value, "reason": reason}, level=level)
        try:
            getattr(self, f"_enter_{target.value.lower()}")()
        finally:
            self._resuming = False

    def _elapsed(self, since_ns: int) -> float:
        return _s(self._now - since_ns)

    def _rpm_ok(self) -> bool:
        """The rotor at its set-point: within the tolerance, or (set-point 0) proven at rest."""
        if self._rpm_target <= 0:
            speed = self._obs.rpm if self._obs.rpm is not None else self._obs.rpm_bound
            return speed is not None and speed < self.plan.stopped_rpm
        rpm = self._obs.rpm
        return rpm is not None and abs(rpm - self._rpm_target) <= self.plan.rotor_tolerance_rpm

    def _tunnel_off(self) -> bool:
        v = self._obs.tunnel_speed_m_s
        return v is not None and math.isfinite(v) and v < self.plan.rest_tunnel_m_s

    def _keep_tunnel_reading(self) -> None:
        keep = self.plan.tunnel_settle_average_s * NS_PER_S
        r = self._tunnel_readings
        v = self._obs.tunnel_speed_m_s
        if v is None or not math.isfinite(v):
            r.clear()                                 # a stale or missing reading: no mean across the gap
        elif keep > 0:
            r.append((self._now, float(v)))
        while r and r[0][0] <= self._now - keep:
            r.popleft()

    def _band_speed(self) -> float | None:
        """The tunnel speed the settle band is judged on: the mean reading over the plan's
        ``tunnel.settle_average_s`` (the pitot reads the turbulence too: at 4 times Table 5.1's
        intensity its 0.07 m/s rms at 12 m/s left a 0.15 m/s band often enough that the demonstrator
        campaign timed out settling at 11.8 m/s), or the latest reading when that is 0. The mean
        needs readings over most of the averaging time: right after a gap it is no mean yet."""
        v = self._obs.tunnel_speed_m_s
        avg = self.plan.tunnel_settle_average_s
        if avg <= 0 or v is None:
            return v
        r = self._tunnel_readings
        if not r or self._now - r[0][0] < 0.9 * avg * NS_PER_S - self.plan.tick_s * NS_PER_S:
            return None
        return sum(x for _, x in r) / len(r)

    def _tunnel_ok(self) -> bool:
        st = self.step
        if st is not None and st.phase == "ground":
            return self._tunnel_off()
        v = self._band_speed()
        return v is not None and st is not None and abs(v - st.v_m_s) <= self.plan.tunnel_tolerance_m_s

    def rest_state(self) -> tuple[bool, str]:
        """(at rest, why): the confirmation SAFE and DONE need (module docstring)."""
        return rest_state(self.plan, self._obs)

    def _go_safe(self, reason: str, exit_code: int, trip: Trip | None = None) -> None:
        """Stop the rig (STOPPING); it ends SAFE once confirmed at rest, else UNSAFE_UNCONFIRMED."""
        if self.state in _TERMINAL or self.state is S.STOPPING:
            return
        self.trip = trip
        self.reason = reason
        self._exit_on_safe = exit_code
        self._go(S.STOPPING, reason)

    def _fail(self, name: str, reason: str, interlock: bool = False) -> None:
        """A procedural failure (timeout, preflight) trips like an interlock named ``name``; ``interlock``:
        it is that interlock's own criterion (the damping limit decided at ASSESS), and says so."""
        trip = Trip(name, reason, self._now, self._now)
        what = f"interlock '{name}'" if interlock else f"'{name}'"
        self._event(EventKind.INTERLOCK, f"{what} tripped: {reason}",
                    {"interlock": name, "tripped": True, "reason": reason, "since_ns": self._now},
                    level=EventLevel.ERROR)
        self._go_safe(f"interlock '{name}': {reason}" if interlock else f"{name}: {reason}", ExitCode.TRIPPED, trip)

    # ------------------------------------------------------------------ the steps, as the run takes them
    def _take(self, step: Step) -> None:
        """Make ``step`` the current one (numbered in the order the run takes the steps)."""
        step = replace(step, index=len(self.steps))
        self.steps.append(step)
        self.step_index = step.index
        self.holds = 0
        self._extensions = 0
        self._extend = False

    def _step_rpm(self, step: Step) -> float:
        return self.plan.rotor_speed_rpm if step.rpm is None else float(step.rpm)

    def _next_step(self) -> Step | None:
        """The step after the current one: the next ground step, else the next tunnel speed (the planned
        one, or closer when the step rule shrinks the step as the margin to V_crit falls)."""
        cur = self.step
        taken_ground = sum(st.phase == "ground" for st in self.steps)
        if taken_ground < len(self.plan.ground_steps) and (cur is None or cur.phase == "ground"):
            return self.plan.ground_steps[taken_ground]
        if self._planned >= len(self.plan.steps):
            return None
        planned = self.plan.steps[self._planned]
        rule = self.plan.step_rule
        if rule is None or cur is None or cur.phase != "tunnel":
            return planned
        a = self.last_assessment
        g = governing_margin(cur.v_m_s, self.prediction, None if a is None else a.v_crit_extrapolated_m_s)
        v = rule.next_speed(cur.v_m_s, planned.v_m_s, None if g is None else g[0])
        return planned if v == planned.v_m_s else replace(planned, v_m_s=v)

    def _enter_next(self, step: Step, reason: str) -> None:
        """Go to ``step``: the ground test's via SPIN_UP when its rotor speed changes, a tunnel step's via a
        hold point when the plan holds there."""
        if self._planned < len(self.plan.steps) and step is self.plan.steps[self._planned]:
            self._planned += 1                        # a planned step (an inserted one leaves it ahead)
        self._take(step)
        rpm = self._step_rpm(step)
        if step.phase == "ground" and rpm != self._rpm_target and rpm > 0:
            self._rpm_target = rpm
            return self._go(S.SPIN_UP, reason + f"; spinning to {rpm:g} rpm (ground test, tunnel off)")
        self._go(S.SET_SPEED, reason)

    def _next_step_or_spin_down(self, reason: str) -> None:
        nxt = self._next_step()
        cur = self.step
        if (cur is not None and cur.phase == "ground" and (nxt is None or nxt.phase != "ground")
                and not self._ground_done):
            return self._end_ground_test(reason)
        if nxt is None:
            return self._go(S.SPIN_DOWN, reason + "; that was the last step")
        if nxt.phase == "tunnel" and self._holds_before(nxt):
            self._next = nxt
            return self._go(S.HOLD_POINT, reason)
        self._enter_next(nxt, reason)

    def _holds_before(self, step: Step) -> bool:
        hp = self.plan.hold_points
        if hp is None:
            return False
        vc = None if self.prediction is None else self.prediction.v_crit_m_s
        return hp.applies(step.v_m_s, vc)

    def _end_ground_test(self, reason: str) -> None:
        """After the last ground step: update the model (UPDATE_MODEL), then spin up for the tunnel steps."""
        self._ground_done = True
        g = self.plan.ground_test
        if g is not None and g.update_model:
            return self._go(S.UPDATE_MODEL, reason + "; ground test done")
        self._rpm_target = self.plan.rotor_speed_rpm
        self._go(S.SPIN_UP, reason + "; ground test done (the model is not updated: ground_test.update_model false)")

    # ------------------------------------------------------------------ operator
    def _operator(self, raw: str) -> None:
        text = raw.strip()
        head = text.split(None, 1)[0].lower() if text else ""
        word = _ALIASES.get(head, head)

        def reject(why: str) -> None:
            self._event(EventKind.OPERATOR, f"operator '{raw}' rejected: {why}",
                        {"word": word, "accepted": False, "why": why})

        def accept(what: str) -> None:
            self._event(EventKind.OPERATOR, f"operator '{word}': {what}", {"word": word, "accepted": True})

        if word == "note":
            return self._note(text[len(head):].strip())
        if word not in OPERATOR_WORDS or (word != head and len(text.split()) > 1):
            return reject("unknown command; use one of " + ", ".join(OPERATOR_WORDS))
        if self.state in _TERMINAL:
            return reject(f"the run is over ({self.state.value})")
        if self.state is S.STOPPING:
            return reject("the rig is stopping (waiting for it to come to rest)")
        if word in ("go", "stop") and self.state is S.HOLD_POINT:
            self._go_word = word
            return accept("step up cleared" if word == "go" else "no-go: end the campaign (spin down)")
        if word == "go":
            return reject(f"no hold point to clear in {self.state.value}")
        if word in ("abort", "stop"):
            accept("abort: rig to SAFE" + (" ('stop' outside a hold point means abort)" if word == "stop" else ""))
            return self._go_safe("operator abort", ExitCode.ABORTED)
        if word == "pause":
            if self.state not in RESUME_TARGET:
                return reject(f"cannot pause in {self.state.value}")
            accept(f"pause in {self.state.value}: the rig holds its condition")
            self._paused_from = self.state
            return self._go(S.PAUSED, "operator pause")
        if word == "resume":
            if self.state is not S.PAUSED:
                return reject(f"not paused ({self.state.value})")
            target = RESUME_TARGET[self._paused_from]
            accept(f"resume to {target.value}")
            self._resuming = True
            paused_in, self._paused_from = self._paused_from, None
            return self._go(target, f"operator resume (paused in {paused_in.value})")
        if word == "skip":
            if self.state not in SKIPPABLE:
                return reject(f"no step to skip in {self.state.value}")
            if self.in_ground_test:
                return reject("the ground test's steps are not skipped (the model update needs them); "
                              "'abort' ends the run")
            accept(f"skip step {self.step_index + 1} ({self.step.v_m_s:g} m/s)")
            self._pending_request = None
            self._paused_from = None
            return self._next_step_or_spin_down(f"operator skipped step {self.step_index + 1}")
        if word == "ack":
            if (self.state is S.EXCITE and self.step.excitation.kind == "operator_tap") or self.state is S.SET_SPEED \
                    or self.state is S.CHECKLIST:
                self._acked = True
                return accept(f"confirmed in {self.state.value}")
            return reject(f"nothing to confirm in {self.state.value}")

    def _note(self, text: str) -> None:
        """``note TEXT``: a timestamped operator note, recorded as an event (the recording's Log channel)."""
        if not text:
            self._event(EventKind.OPERATOR, "operator 'note' rejected: no text (type: note TEXT)",
                        {"word": "note", "accepted": False, "why": "no text"})
            return
        st = self.step
        where = "" if st is None else (f" (step {self.step_index + 1}, " + (f"ground {self._step_rpm(st):g} rpm)"
                                       if st.phase == "ground" else f"{st.v_m_s:g} m/s)"))
        self._event(EventKind.NOTE, f"operator note{where}: {text}", {"note": text, "word": "note"})

    # ------------------------------------------------------------------ state entry and tick
    # IDLE
    def _enter_idle(self) -> None:  # pragma: no cover - IDLE is only the initial state
        pass

    def _tick_idle(self) -> None:
        self._go(S.PREFLIGHT, "run started")

    # PREFLIGHT
    def _enter_preflight(self) -> None:
        lo = min(s.v_m_s for s in self.plan.steps)
        for name in getattr(self.plan, "disabled_interlocks", ()):
            self._event(EventKind.INTERLOCK, f"interlock '{name}' switched off by the plan "
                                             f"(interlocks.{name}.enabled: false)",
                        {"interlock": name, "enabled": False}, level=EventLevel.WARNING)
        self._emit(ComputePrediction(v_m_s=(max(0.5, lo - 1.0), self.plan.max_speed_m_s + 1.0),
                                     rpm=self.plan.rotor_speed_rpm))

    def preflight_problems(self) -> list[str]:
        """Why the run cannot start yet (empty when every check passes)."""
        o, p = self._obs, []
        if not o.devices_alive:
            p.append("no device reported alive")
        p += [f"device '{name}' not alive" for name, ok in sorted(o.devices_alive.items()) if not ok]
        if not o.recording_open:
            p.append("recording not open")
        if self.prediction is None:
            p.append("prediction not computed" + (f" ({o.prediction_error})" if o.prediction_error else ""))
        speed = o.rpm if o.rpm is not None else o.rpm_bound
        if speed is None:
            p.append("rotor not proven at rest (the tachometer proves nothing yet)")
        elif speed >= self.plan.stopped_rpm:
            p.append(f"rotor already turning at {speed:.0f} rpm")
        if o.duty_percent > 0.5:
            p.append(f"PWM duty {o.duty_percent:.1f} %, expected 0 before spin-up")
        if not o.heartbeat_ok:
            p.append("speed controller reports its heartbeat watchdog tripped")
        v = o.tunnel_speed_m_s
        if v is None or not math.isfinite(v):
            p.append("no tunnel speed reading")
        elif v < -0.5 or v > self.plan.max_speed_m_s + self.plan.limits.tunnel_over_plan_m_s:
            p.append(f"tunnel speed reading {v:.2f} m/s implausible before the run")
        if o.accel_last_ns < 0:
            p.append("no accelerometer frames")
        elif _s(self._now - o.accel_last_ns) > self.plan.limits.accel_stale_s:
            p.append(f"accelerometer frames stale ({_s(self._now - o.accel_last_ns):.2f} s old)")
        if o.accel_lost_samples > self.plan.limits.accel_lost_samples_max:
            p.append(f"{o.accel_lost_samples} accelerometer samples already lost")
        ctx = self.context()
        p += [f"interlock '{lk.name}' not clear" for lk in self.interlocks if not lk.is_clear(self._now, o, ctx)]
        return p

    def _tick_preflight(self) -> None:
        if self._obs.prediction_error and self.prediction is None:
            return self._fail("preflight", f"prediction failed: {self._obs.prediction_error}")
        problems = self.preflight_problems()
        if not problems:
            return self._start(S.CHECKLIST if self.plan.checklist else None,
                               "preflight passed: devices alive, recording open, prediction computed")
        # waiting for the prediction alone (it may take a while on the flexible-blade model) has its own limit
        only_prediction = all(p.startswith("prediction not computed") for p in problems)
        limit = self.plan.prediction_timeout_s if only_prediction else self.plan.preflight_timeout_s
        if self._elapsed(self._entered_ns) > limit:
            self._fail("preflight", "; ".join(problems))

    def _start(self, first: State | None, reason: str) -> None:
        """After the preflight (and the checklist): the ground test, or the spin-up for the tunnel steps."""
        if first is not None:
            return self._go(first, reason)
        if self.plan.ground_steps:
            return self._go(S.GROUND_TEST, reason)
        self._rpm_target = self.plan.rotor_speed_rpm
        self._go(S.SPIN_UP, reason)

    # CHECKLIST: each item prompted, acknowledged with 'ack' and recorded
    def _enter_checklist(self) -> None:
        self._check_item = 0
        self._acked = False
        self._prompt_check_item()

    def _prompt_check_item(self) -> None:
        items = self.plan.checklist
        self._emit(Prompt(f"Checklist {self._check_item + 1}/{len(items)}: {items[self._check_item]} - "
                          f"type 'ack' when done", expects="ack"))

    def _tick_checklist(self) -> None:
        items = self.plan.checklist
        if self._acked:
            self._acked = False
            k = self._check_item
            self._event(EventKind.OPERATOR, f"checklist {k + 1}/{len(items)} acknowledged: {items[k]}",
                        {"word": "ack", "accepted": True, "checklist_item": k + 1, "checklist_items": len(items),
                         "text": items[k]}, level=EventLevel.WARNING)
            self._check_item += 1
            if self._check_item >= len(items):
                return self._start(None, f"checklist of {len(items)} items acknowledged")
            self._prompt_check_item()
        if self._elapsed(self._entered_ns) > self.plan.checklist_timeout_s:
            k = self._check_item
            self._fail("checklist", f"checklist item {k + 1}/{len(items)} ({items[k]}) not acknowledged within "
                                    f"{self.plan.checklist_timeout_s:g} s")

    # GROUND_TEST: the tunnel confirmed off, then the ground steps (rotor-speed steps with taps)
    def _enter_ground_test(self) -> None:
        rpms = ", ".join(f"{self._step_rpm(st):g}" for st in self.plan.ground_steps)
        self._event(EventKind.INFO, f"ground test: tunnel off, rotor speeds {rpms} rpm, a tap and "
                                    f"{self.plan.ground_steps[0].dwell_s:g} s at each; then the model update",
                    {"rotor_speeds_rpm": [self._step_rpm(st) for st in self.plan.ground_steps]})

    def _tick_ground_test(self) -> None:
        if self._tunnel_off():
            return self._enter_next(self._next_step(), f"tunnel off ({self._obs.tunnel_speed_m_s:.2f} m/s)")
        if self._elapsed(self._entered_ns) > self.plan.settle_timeout_s:
            v = self._obs.tunnel_speed_m_s
            self._fail("ground_test", f"the tunnel is not off for the ground test within {self.plan.settle_timeout_s:g}"
                                      f" s (reads {'nothing' if v is None else f'{v:.2f} m/s'}, off below "
                                      f"{self.plan.rest_tunnel_m_s:g} m/s)")

    # SPIN_UP: to the plan's rotor speed (or a ground step's)
    def _enter_spin_up(self) -> None:
        self._band_since_ns = None
        self._emit(SetRotorSpeed(self._rpm_target))

    def _tick_spin_up(self) -> None:
        if self._rpm_ok():
            if self._band_since_ns is None:
                self._band_since_ns = self._now
            if self._elapsed(self._band_since_ns) >= self.plan.rotor_settle_time_s:
                self.spun_up = True
                why = f"rotor at {self._obs.rpm:.0f} rpm for {self.plan.rotor_settle_time_s:g} s"
                st = self.step
                if st is not None and st.phase == "ground" and self._step_rpm(st) == self._rpm_target \
                        and not self.assessments_of(st.index):
                    return self._go(S.SET_SPEED, why)          # the ground step this spin-up was for
                return self._next_step_or_spin_down(why)
        else:
            self._band_since_ns = None
        if self._elapsed(self._entered_ns) > self.plan.spin_up_timeout_s:
            rpm = "no reading" if self._obs.rpm is None else f"{self._obs.rpm:.0f} rpm"
            self._fail("spin_up_timeout", f"rotor did not reach {self._rpm_target:g} +- "
                                          f"{self.plan.rotor_tolerance_rpm:g} rpm within "
                                          f"{self.plan.spin_up_timeout_s:g} s ({rpm})")

    def assessments_of(self, step_index: int) -> list[Assessment]:
        return [a for a in self.assessments if a.step_index == step_index]

    # SET_SPEED: the tunnel's set-point (a ground step: the tunnel stays off)
    def _enter_set_speed(self) -> None:
        self._step_started_ns = self._now
        self._acked = False
        st = self.step
        if st.phase == "ground":
            return
        self._rpm_target = self._step_rpm(st)
        self._emit(SetTunnelSpeed(st.v_m_s))
        if self.manual_tunnel:
            self._emit(Prompt(f"Set the tunnel to {st.v_m_s:.2f} m/s (step {self.step_index + 1}/"
                              f"{self.n_steps}); the run goes on once the pitot reads it"))

    def _tick_set_speed(self) -> None:
        if self._tunnel_ok():
            st = self.step
            if st.phase == "ground":
                return self._go(S.SETTLE, f"ground step at {self._step_rpm(st):g} rpm, tunnel off "
                                          f"({self._obs.tunnel_speed_m_s:.2f} m/s)")
            return self._go(S.SETTLE, f"tunnel at {self._obs.tunnel_speed_m_s:.2f} m/s, within "
                                      f"{self.plan.tunnel_tolerance_m_s:g} m/s of {st.v_m_s:g} m/s")
        self._check_settle_timeout()

    def _check_settle_timeout(self) -> None:
        if self._elapsed(self._step_started_ns) > self.plan.settle_timeout_s:
            v = self._obs.tunnel_speed_m_s
            st = self.step
            what = (f"the rig did not settle for the ground step at {self._step_rpm(st):g} rpm with the tunnel off"
                    if st.phase == "ground" else f"tunnel did not settle at {st.v_m_s:g} m/s")
            self._fail("settle_timeout", f"{what} within {self.plan.settle_timeout_s:g} s (reads "
                                         + ("nothing" if v is None else f"{v:.2f} m/s") + ")")

    # SETTLE
    def _enter_settle(self) -> None:
        self._band_since_ns = self._now if (self._tunnel_ok() and self._rpm_ok()) else None
        self._in_band = self._band_since_ns is not None
        if self._resuming:
            self._step_started_ns = self._now        # resumed: the settle timeout starts again

    def _tick_settle(self) -> None:
        ok = self._tunnel_ok() and self._rpm_ok()
        if ok and self._band_since_ns is None:
            self._band_since_ns = self._now
        if not ok:
            if self._in_band:
                v, rpm = self._band_speed(), self._obs.rpm
                self._event(EventKind.INFO, "settle restarted: " + ("tunnel" if not self._tunnel_ok() else "rotor")
                            + f" left its band (V {v if v is None else round(v, 3)} m/s, rpm "
                            f"{rpm if rpm is None else round(rpm, 1)})")
            self._band_since_ns = None
        self._in_band = ok
        if ok and self._elapsed(self._band_since_ns) >= self.step.settle_time_s:
            return self._go(S.EXCITE, f"settled for {self.step.settle_time_s:g} s")
        self._check_settle_timeout()

    # EXCITE: a tap (or the operator's); an extended window keeps its start and adds one more dwell
    def _enter_excite(self) -> None:
        self._acked = False
        if self._extend:
            self._extend = False
            self._extensions += 1
        else:
            self._window_t0_ns = self._now
            self._extensions = 0
            self._tap_times = []
        self._segment_t0_ns = self._now
        self._taps_done = 0
        exc = self.step.excitation
        if exc.kind == "sim_tap":
            self._tap()
        elif exc.kind == "operator_tap":
            self._emit(Prompt(f"Tap the pylon tip now (step {self.step_index + 1}, {self.step.v_m_s:g} m/s), "
                              f"then type 'ack'", expects="ack"))

    def _tap(self) -> None:
        """One automatic tap, sized in force for this test point (:func:`decisions.tap_impulse`)."""
        st = self.step
        impulse, why = tap_impulse(st, self.prediction, self.plan.limits, self._step_rpm(st))
        if why and self._taps_done == 0 and self._extensions == 0:
            self._event(EventKind.INFO, why, {"impulse_N_m_s": impulse, "planned_N_m_s": st.excitation.impulse_N_m_s})
        self._emit(Excite(impulse, st.excitation.axis))
        self._tap_times.append(self._now)
        self._taps_done += 1

    def _tick_excite(self) -> None:
        exc = self.step.excitation
        if exc.kind != "operator_tap":
            return self._go(S.ACQUIRE, f"excitation '{exc.kind}' done")
        if self._acked:
            self._taps_done = 1
            return self._go(S.ACQUIRE, "operator confirmed the tap")
        if self._elapsed(self._entered_ns) > exc.prompt_timeout_s:
            self._event(EventKind.INFO, f"no tap confirmed within {exc.prompt_timeout_s:g} s: acquiring ambient data")
            self._go(S.ACQUIRE, "tap prompt timed out")

    # ACQUIRE
    def _enter_acquire(self) -> None:
        pass

    def _tick_acquire(self) -> None:
        exc = self.step.excitation
        if exc.kind in ("sim_tap", "operator_tap") and 0 < self._taps_done < exc.taps:
            due = self._segment_t0_ns + _ns(self._taps_done * exc.interval_s)
            if self._now >= due:
                if exc.kind == "sim_tap":
                    self._tap()
                else:
                    self._emit(Prompt(f"Tap the pylon tip again (tap {self._taps_done + 1}/{exc.taps})"))
                    self._taps_done += 1
        if self._elapsed(self._segment_t0_ns) >= self.step.dwell_s:
            total = self._elapsed(self._window_t0_ns)
            self._go(S.ASSESS, f"acquired {self.step.dwell_s:g} s" +
                     (f" ({total:.0f} s in the extended window)" if self._extensions else ""))

    # ASSESS
    def _enter_assess(self) -> None:
        if self._resuming and self._pending_request is not None:
            return                      # resumed: the request stands (its result may have arrived while paused)
        self._request_id += 1
        st = self.step
        rpm = self._step_rpm(st)
        req = RequestAssessment(self._request_id, self.step_index, st.v_m_s, self._window_t0_ns, self._now,
                                phase=st.phase, rpm_set=rpm, tap_times_ns=tuple(self._tap_times),
                                band_hz=band_for(self.plan, st, self.prediction, rpm), extension=self._extensions)
        self._pending_request = req
        self._emit(req)

    def _record_assessment(self, a: Assessment) -> None:
        self.last_assessment = a
        self.assessments.append(a)
        lim = self.plan.limits.min_damping_ratio
        parts = []
        for m in a.modes:
            pm = "" if m.damping_ratio_std is None else f"±{100 * m.damping_ratio_std:.2f}"
            s = f"{m.name} {m.frequency_hz:.3f} Hz {100 * m.damping_ratio:.2f}{pm} %"
            if m.predicted_damping_ratio is not None:
                s += f" (pred {m.predicted_frequency_hz:.3f} Hz {100 * m.predicted_damping_ratio:.2f} %)"
            if m.name in ("backward", "forward") and a.phase == "tunnel":
                s += f" [{100 * (m.damping_ratio - lim):+.2f} % from the limit]"
            parts.append(s)
        if a.v_crit_extrapolated_m_s is not None:
            iv = a.v_crit_interval_m_s
            parts.append(f"V_crit extrapolated {a.v_crit_extrapolated_m_s:.2f} m/s" +
                         (f" [{_fmt(iv[0])}, {_fmt(iv[1])}]" if iv else ""))
        elif a.v_crit_above_m_s is not None:
            parts.append(f"V_crit extrapolated: no crossing in range, above {a.v_crit_above_m_s:.2f} m/s")
        p = self.prediction
        if a.phase == "tunnel" and p is not None and p.v_crit_m_s is not None:
            piv = p.v_crit_interval_m_s
            parts.append(f"V_crit predicted {p.v_crit_m_s:.2f} m/s ("
                         + (f"updated model [{_fmt(piv[0])}, {_fmt(piv[1])}]" if p.updated and piv else
                            "updated model" if p.updated else "prior model") + ")")
        g = governing_margin(a.v_m_s, p, a.v_crit_extrapolated_m_s) if a.phase == "tunnel" else None
        if g is not None:
            parts.append(f"margin {g[0]:+.2f} m/s to the {g[1]} V_crit")
        if a.mismatch:
            parts.append("MODEL MISMATCH (measured and predicted differ by more than 3 std of the difference and by more "
                         "than 0.5 % in frequency or 0.05 % in damping)")
        where = "ground" if a.phase == "ground" else "at"
        v = f"{a.rpm:.0f} rpm" if a.phase == "ground" and a.rpm is not None else f"{a.v_m_s:.2f} m/s"
        msg = f"step {a.step_index + 1} {where} {v}: " + ("; ".join(parts) if parts else "no mode identified")
        if a.error:
            msg += f" ({a.error})"
        msg += "".join(f"; {w}" for w in a.warnings)
        self._event(EventKind.ASSESSMENT, msg, a.to_json() | {"step_number": a.step_index + 1},
                    level=EventLevel.WARNING if a.mismatch or a.warnings else EventLevel.INFO)

    def _tick_assess(self) -> None:
        req = self._pending_request
        a = self.last_assessment
        if req is None:                                  # pragma: no cover - defensive
            return self._next_step_or_spin_down("no assessment pending")
        if a is None or a.request_id != req.request_id:
            if self._elapsed(self._entered_ns) > self.plan.assess_timeout_s:
                a = Assessment(req.request_id, req.step_index, self.step.v_m_s, None, req.t0_ns, req.t1_ns,
                               error=f"no assessment within {self.plan.assess_timeout_s:g} s", phase=req.phase)
                self._record_assessment(a)
            else:
                return
        self._pending_request = None
        if self.step.phase == "ground":
            return self._assess_ground(a)
        failed = bool(a.error) or a.mode("backward") is None
        self.failed_identifications = self.failed_identifications + 1 if failed else 0
        n, limit = self.failed_identifications, self.plan.identification_failures_max
        self._decision_data = {}
        if n >= limit:
            why = (f"identification failed at {n} consecutive assessments (last: "
                   f"{a.error or 'backward mode not identified'}); not stepping up on predictions alone")
            if self.plan.on_identification_failure == "trip":
                return self._fail("identification", why)
            decision, self._decision_data = Decision.HOLD, {"window": "fresh"}
        else:
            decision, why = self._decide(self, a)
            decision = Decision(decision)
        data = {"decision": decision.value, "reason": why, "step_number": self.step_index + 1} | self._decision_data
        self._event(EventKind.DECISION, f"{decision.value}: {why}", data,
                    level=EventLevel.WARNING if n >= limit or decision in (Decision.STOP, Decision.TRIP)
                    else EventLevel.INFO)
        if decision is Decision.HOLD:
            self.holds += 1
            self._extend = self._decision_data.get("window") == "extended"
            return self._go(S.EXCITE, f"hold {self.holds}/{self.plan.max_holds}"
                                      + (" (dwell extended)" if self._extend else "") + f": {why}")
        if decision is Decision.TRIP:
            return self._fail("damping", why, interlock=True)
        if decision is Decision.STOP:
            self.reason = f"campaign stopped at step {self.step_index + 1} ({self.step.v_m_s:g} m/s): {why}"
            return self._go(S.SPIN_DOWN, f"stop: {why}")
        self._next_step_or_spin_down(f"go: {why}")

    def _assess_ground(self, a: Assessment) -> None:
        """A ground step: repeat it (a fresh window) when nothing was identified, else the next one."""
        if (a.error or not a.modes) and self.holds < self.plan.max_holds:
            self.holds += 1
            why = a.error or "no mode identified"
            self._event(EventKind.DECISION, f"hold: {why}", {"decision": "hold", "reason": why, "window": "fresh",
                                                             "step_number": self.step_index + 1})
            return self._go(S.EXCITE, f"hold {self.holds}/{self.plan.max_holds}: {why}")
        self._next_step_or_spin_down(f"ground step at {self._step_rpm(self.step):g} rpm assessed")

    @staticmethod
    def default_decision(machine: "ProcedureMachine", a: Assessment) -> tuple:
        """Go / hold / stop after a tunnel step (:func:`whirlrig.procedures.decisions.step_decision`):

        * hold with a fresh window (at most ``max_holds`` times) when the backward mode was not identified;
        * hold with the window extended (one more dwell and tap) while a whirl mode's damping is too
          uncertain to decide against the limit; still undecided after ``max_holds``: stop (or go, as
          ``acquisition.on_undecided`` says);
        * stop (normal SPIN_DOWN) when the next step would violate a V_crit margin;
        * otherwise go to the next step (or SPIN_DOWN after the last).
        """
        nxt = machine._next_step()
        decision, why, data = step_decision(machine.plan, a, machine.prediction,
                                            None if nxt is None else nxt.v_m_s, machine.holds)
        machine._decision_data = data
        return decision, why

    # UPDATE_MODEL: the ground test's modes update the structural model; the updated prediction then governs
    def _enter_update_model(self) -> None:
        ground = []
        for st in self.steps:
            if st.phase == "ground":
                got = self.assessments_of(st.index)
                if got:
                    ground.append(got[-1])
        self._update_request += 1
        self.model_update = None
        lo = min(self.plan.speeds_m_s)
        self._emit(UpdateModel(tuple(ground), (max(0.5, lo - 1.0), self.plan.max_speed_m_s + 1.0),
                               self.plan.rotor_speed_rpm, self._update_request))

    def _tick_update_model(self) -> None:
        u = self.model_update
        if u is None:
            if self._elapsed(self._entered_ns) > self.plan.prediction_timeout_s:
                return self._update_failed(f"no model update within {self.plan.prediction_timeout_s:g} s")
            return
        if u.updated is None or u.error:
            return self._update_failed(u.error or "the update gave no prediction")
        self.prior_prediction, self.prediction = self.prediction, u.updated
        p, q = self.prior_prediction, u.updated
        iv = q.v_crit_interval_m_s
        self._event(EventKind.MODEL, f"model updated from the ground test: V_crit {_fmt(None if p is None else p.v_crit_m_s)}"
                                     f" m/s (prior, {'' if p is None else p.model}) -> {_fmt(q.v_crit_m_s)} m/s"
                                     + (f" [{_fmt(iv[0])}, {_fmt(iv[1])}] (90 %)" if iv else "")
                                     + f" ({q.model}): {u.reason}", u.to_json(), level=EventLevel.WARNING)
        self._rpm_target = self.plan.rotor_speed_rpm
        self._go(S.SPIN_UP, "the updated model governs the tunnel steps")

    def _update_failed(self, why: str) -> None:
        g = self.plan.ground_test
        if g is None or g.on_update_failure == "trip":
            return self._fail("model_update", f"the ground test could not update the model: {why}")
        self._event(EventKind.MODEL, f"the ground test could not update the model ({why}): the prior prediction "
                                     f"stays (ground_test.on_update_failure: keep_prior)", {"error": why},
                    level=EventLevel.WARNING)
        self._rpm_target = self.plan.rotor_speed_rpm
        self._go(S.SPIN_UP, "prior prediction kept")

    # HOLD_POINT: before a new speed the operator clears the step ('go') or ends the campaign ('stop')
    def _enter_hold_point(self) -> None:
        self._go_word = ""
        nxt = self._next
        a = self.last_assessment if (self.last_assessment is not None and self.last_assessment.phase == "tunnel") else None
        self._emit(Prompt(hold_text(len(self.steps) + 1, nxt.v_m_s, a, self.plan, self.prediction), expects="go"))

    def _tick_hold_point(self) -> None:
        word, self._go_word = self._go_word, ""
        if word == "go":
            return self._enter_next(self._next, f"operator cleared {self._next.v_m_s:g} m/s")
        if word == "stop":
            self.reason = f"operator no-go at the hold point before {self._next.v_m_s:g} m/s"
            return self._go(S.SPIN_DOWN, self.reason)
        hp = self.plan.hold_points
        if self._elapsed(self._entered_ns) > hp.timeout_s:
            st = self.step
            here = "the tunnel off" if st is None or st.phase != "tunnel" else f"{st.v_m_s:g} m/s"
            self._event(EventKind.INFO, f"hold point: no answer within {hp.timeout_s:g} s: staying at {here} "
                                        f"(never stepping up without 'go')", {"timeout_s": hp.timeout_s},
                        level=EventLevel.WARNING)
            if st is not None and st.phase == "tunnel":
                return self._go(S.EXCITE, "hold point timed out: acquiring again at the same speed")
            return self._go(S.HOLD_POINT, "hold point timed out: asking again")

    # PAUSED
    def _enter_paused(self) -> None:
        pass

    def _tick_paused(self) -> None:
        pass

    # SPIN_DOWN
    def _enter_spin_down(self) -> None:
        self._spin_down_phase = 1
        self._emit(TunnelStop("end of the campaign"))
        if self.manual_tunnel:
            self._emit(Prompt("Stop the tunnel (set-point zero)"))

    def _tick_spin_down(self) -> None:
        o = self._obs
        if self._spin_down_phase == 1:
            # the rotor stays under speed control while the tunnel comes down, so it never windmills
            v = o.tunnel_speed_m_s
            down = v is not None and v < self.plan.rest_tunnel_m_s
            if down or self._elapsed(self._entered_ns) > self.plan.rest_timeout_s:
                if not down:
                    self._event(EventKind.INFO, f"tunnel still at {'?' if v is None else f'{v:.2f}'} m/s after "
                                                f"{self.plan.rest_timeout_s:g} s; stopping the rotor anyway",
                                level=EventLevel.WARNING)
                self._spin_down_phase = 2
                self._phase_ns = self._now
                self._start_motor_off("end of the campaign")
            return
        self._stop_heartbeat_when_due("end of the campaign")
        if self.heartbeat_on:
            return
        rest, why = self.rest_state()
        if rest:
            self.rest_ns, self.rest_reason = self._now, why
            return self._go(S.DONE, f"rig at rest: {why}")
        if self._elapsed(self._phase_ns) > self.plan.rest_timeout_s:
            self._fail("spin_down_timeout", f"not at rest {self.plan.rest_timeout_s:g} s after the motor was "
                                            f"switched off: {why}")

    def _start_motor_off(self, reason: str) -> None:
        """MotorOff first; the heartbeat stops at the end of the ramp (at once without one)."""
        self._emit(MotorOff(reason, self.plan.motor_ramp_down_s))
        self._heartbeat_stop_ns = self._now + _ns(self.plan.motor_ramp_down_s)

    def _stop_heartbeat_when_due(self, reason: str) -> None:
        """StopHeartbeat at the end of the ramp, or at once on a second stop signal."""
        if not self.heartbeat_on or self._heartbeat_stop_ns is None:
            return
        skip = self._obs.signals >= 2 and self._now < self._heartbeat_stop_ns
        if self._now >= self._heartbeat_stop_ns or skip:
            self.heartbeat_on = False
            self._emit(StopHeartbeat(("second stop signal, ramp skipped: " if skip else "") + reason))

    # DONE
    def _enter_done(self) -> None:
        self.outcome = "done"
        self.reason = self.reason or "campaign complete"
        self.exit_code = int(ExitCode.DONE)
        self._emit(Finish(self.exit_code, self.outcome, self.reason))
        self.finished = True

    def _tick_done(self) -> None:
        pass

    # STOPPING: the motor first, then the tunnel; then wait for the rig to come to rest
    def _enter_stopping(self) -> None:
        self.safe_since_ns = self._now
        # the motor first: nothing may come between a trip and the motor command
        self._start_motor_off(self.reason)
        self._emit(TunnelStop(self.reason))
        if self.manual_tunnel:
            self._emit(Prompt(f"STOPPING: stop the tunnel now (set-point zero) ({self.reason})"))
        self.outcome = {ExitCode.ABORTED: "aborted", ExitCode.INTERRUPTED: "interrupted"}.get(
            self._exit_on_safe, "interrupted" if self._exit_on_safe > 128 else "safe")

    def _tick_stopping(self) -> None:
        self._stop_heartbeat_when_due(self.reason)
        rest, why = self.rest_state()
        if rest and not self.heartbeat_on:
            self.rest_ns, self.rest_reason = self._now, why
            return self._go(S.SAFE, f"rig at rest: {why}")
        waited = self._elapsed(self.safe_since_ns)
        if self._obs.signals >= 3:
            self.rest_reason = f"the operator stopped the wait after {waited:.1f} s (third stop signal); {why}"
            return self._go(S.UNSAFE_UNCONFIRMED, self.rest_reason)
        if waited > self.plan.rest_timeout_s:
            self.rest_reason = f"not confirmed at rest {self.plan.rest_timeout_s:g} s after the stop: {why}"
            self._go(S.UNSAFE_UNCONFIRMED, self.rest_reason)

    # SAFE (terminal): the rig confirmed at rest
    def _enter_safe(self) -> None:
        self.exit_code = int(self._exit_on_safe)
        self._emit(Finish(self.exit_code, self.outcome, self.reason))
        self.finished = True

    def _tick_safe(self) -> None:
        pass

    # UNSAFE_UNCONFIRMED (terminal): nothing claims the rig is safe
    def _enter_unsafe_unconfirmed(self) -> None:
        self._event(EventKind.INFO, f"UNSAFE_UNCONFIRMED: the rig is NOT confirmed at rest ({self.rest_reason}); "
                                    f"stopped because {self.reason}", {"reason": self.rest_reason},
                    level=EventLevel.FATAL)
        self.outcome = "unconfirmed"
        self.exit_code = int(ExitCode.UNCONFIRMED)
        self._emit(Finish(self.exit_code, self.outcome, self.reason))
        self.finished = True

    def _tick_unsafe_unconfirmed(self) -> None:
        pass

"""The runner: drives the devices from the machine's commands (the only code that touches devices).

One loop, one tick every ``plan.tick_s`` on the run's clock:

1. poll every device and publish what arrived on the acquisition bus
   (recorder, live view, signal monitor, analysis window buffer);
2. read the tachometer, tunnel and PWM states into
   :class:`~whirlrig.procedures.commands.Observations` (plus the monitor's
   acceleration figures, the operator's words, Ctrl-C);
3. ``machine.tick(now, observations)``;
4. execute the commands **in order** (``MotorOff`` is always first on a trip);
5. update the rotor-speed loop (PI on the tachometer) while it is engaged;
6. flush the recording's chunk if it is a second old; show the status.

With a :class:`~whirlrig.base.clock.SimClock` the sleep between ticks advances
simulated time at once (the digital twin steps with it): a whole campaign runs
in seconds (``whirl run --fast``). With a real clock the loop sleeps to the
next tick deadline.

Safety paths
------------
* Interlock trip: the machine goes SAFE and returns ``MotorOff`` first; the
  runner opens the speed loop and commands duty 0 (the driver's slew limit
  ramps it) in the same tick, then the tunnel to its minimum. After
  ``motor_ramp_down_s`` it sends ``stop()`` and stops talking to the
  controller, whose heartbeat watchdog then latches the PWM off (second line).
* If the duty command fails, ``pwm.stop()`` is tried at once, and the
  heartbeat stops regardless.
* Ctrl-C: the motor is commanded to 0 immediately in the handler, then the
  ``interrupt`` interlock takes the machine SAFE on the next tick. A second
  Ctrl-C stops waiting for the rig to come to rest.
* Any unexpected exception: motor off, heartbeat off, recording closed, then re-raised.
"""

from __future__ import annotations

import math
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from typing import Any, Callable, Protocol

from ..base.bus import PROCEDURE_TOPICS, AcquisitionBus, BusStats, SignalMonitor, WindowBuffer
from ..base.clock import NS_PER_S, Clock, MonotonicClock, SimClock
from ..base.errors import DeviceError, RigError
from ..base.samples import Sample
from .commands import (Assessment, Command, ComputePrediction, Excite, Finish, MotorOff, Observations,
                       PredictionSummary, Prompt, RequestAssessment, SetRotorSpeed, SetTunnelSpeed, StopHeartbeat,
                       TunnelToMinimum)
from .display import RunStatus, StatusDisplay
from .events import Event, EventKind, EventLog
from .interlocks import Trip
from .machine import ProcedureMachine
from .operator import NullOperator, Operator

__all__ = ["SpeedLoop", "Runner", "RunResult"]

#: Read-back period of the speed controller's status (duty applied, enabled, watchdog) [ns].
_PWM_STATUS_PERIOD_NS = 100_000_000


class SpeedLoop(Protocol):
    """Closed-loop rotor speed (PI on the tachometer) that commands the PWM itself, e.g.
    :class:`whirlrig.drivers.speed_control.RotorSpeedControl`."""

    def start(self, target_rpm: float) -> None:
        """Enable the output and spin up to ``target_rpm``."""
        ...

    def update(self):
        """One control step (reads the tachometer, commands the duty); returns a status with
        ``duty_percent`` and ``state``."""
        ...


@dataclass
class RunResult:
    """How a run ended, and the figures worth reporting."""

    outcome: str                     # done | safe | aborted | interrupted
    exit_code: int
    reason: str
    final_state: str
    trip: Trip | None
    trip_to_motor_s: float | None    # run clock: interlock trip -> duty-0 command at the driver [s]
    trip_to_motor_wall_s: float | None   # host time of the same path (machine tick + command execution) [s]
    duration_s: float                # run clock [s]
    wall_s: float
    ticks: int
    assessments: list
    events: EventLog
    recording: str | None
    bus: BusStats
    max_abs_accel: float | None = None    # largest |pylon acceleration| seen (monitor band) [rad/s2]
    messages: list = field(default_factory=list)

    @property
    def sim_speedup(self) -> float:
        return self.duration_s / self.wall_s if self.wall_s > 0 else float("inf")

    def summary(self) -> dict:
        last = self.assessments[-1] if self.assessments else None
        return {"outcome": self.outcome, "exit_code": self.exit_code, "reason": self.reason,
                "final_state": self.final_state, "trip": None if self.trip is None else self.trip.interlock,
                "trip_to_motor_s": self.trip_to_motor_s, "trip_to_motor_wall_s": self.trip_to_motor_wall_s,
                "duration_s": self.duration_s, "wall_s": self.wall_s, "ticks": self.ticks,
                "steps_assessed": len(self.assessments),
                "last_v_m_s": None if last is None else last.v_m_s,
                "recording": self.recording, "samples": self.bus.total_published, "lost": self.bus.total_lost}


def _health_alive(dev) -> bool:
    try:
        return bool(dev.health().connected)
    except DeviceError:
        return False


class Runner:
    """Execute a :class:`~whirlrig.procedures.machine.ProcedureMachine` on a set of devices.

    Parameters
    ----------
    machine : ProcedureMachine
    devices : object with ``pwm``, ``tach``, ``accel``, ``tunnel`` (and optionally ``twin`` /
        ``exciter`` offering ``tap``): the Protocols of :mod:`whirlrig.drivers.api`.
    clock : Clock
        The run's clock (a SimClock for rehearsals).
    speed_loop : SpeedLoop
    bus : AcquisitionBus, optional
    recorder : whirlrig.rig.recording.Recorder, optional
    live : whirlrig.rig.live.LiveView, optional
    assessor : callable ``(RequestAssessment, WindowBuffer, PredictionSummary|None) -> Assessment``
    predictor : callable ``(ComputePrediction) -> PredictionSummary``
    operator : Operator, optional
    display : StatusDisplay, optional
    pace : Clock, optional
        With a SimClock, also sleep on this (real) clock so simulated time runs at wall speed.
    max_duration_s : float, optional
        Safety net for tests: trip to SAFE ("watchdog") after this much run time.
    background : bool, optional
        Run the prediction and the identifications in a worker thread so the loop keeps
        ticking (heartbeat, interlocks) while they compute. Default: yes with a real clock,
        no with a SimClock (simulated time stands still while they compute: deterministic).
    """

    def __init__(self, machine: ProcedureMachine, devices: Any, *, clock: Clock, speed_loop: SpeedLoop,
                 bus: AcquisitionBus | None = None, recorder=None, live=None,
                 assessor: Callable | None = None, predictor: Callable | None = None,
                 operator: Operator | None = None, display: StatusDisplay | None = None,
                 pace: Clock | None = None, wall: Clock | None = None, max_duration_s: float | None = None,
                 window_horizon_s: float | None = None, background: bool | None = None):
        self.machine = machine
        self.plan = machine.plan
        self.devices = devices
        self.pwm, self.tach, self.accel, self.tunnel = devices.pwm, devices.tach, devices.accel, devices.tunnel
        self.exciter = getattr(devices, "exciter", None) or getattr(devices, "twin", None)
        self.clock = clock
        self.speed_loop = speed_loop
        self.bus = bus if bus is not None else AcquisitionBus()
        self.recorder = recorder
        self.live = live
        self.assessor = assessor
        self.predictor = predictor
        self.operator = operator if operator is not None else NullOperator()
        self.display = display
        self.pace = pace
        self.wall = wall if wall is not None else MonotonicClock()
        self.max_duration_s = max_duration_s
        lim = self.plan.limits
        self.monitor = SignalMonitor(lim.accel_window_s, lim.accel_band_hz)
        horizon = window_horizon_s or (max(s.dwell_s for s in self.plan.steps) + 30.0)
        self.windows = WindowBuffer(horizon)
        # run state
        self._loop_engaged = False
        self._target_rpm = 0.0
        self._pwm_talk = True                 # False after StopHeartbeat: the watchdog takes over
        self._prediction: PredictionSummary | None = None
        self._prediction_error = ""
        self._assessment: Assessment | None = None
        self._new_errors: list[str] = []
        self._interrupts = 0
        self._interrupted = False
        self._trip_wall_ns: int | None = None
        self._motor_cmd_ns: int | None = None
        self._motor_cmd_wall_ns: int | None = None
        self._tach_reading = None
        self._tunnel_reading = None
        self._pwm_status = None
        self._pwm_status_ns = -(1 << 62)
        self._duty_cmd = 0.0
        self._tunnel_min = 0.0
        self._max_abs_accel: float | None = None
        self._seq = 0
        self.messages: list[str] = []
        self._t_start_ns = 0
        self._pace0_ns = 0
        self._ticks = 0
        # prediction and identification off the loop in real time; inline (deterministic) in simulated time
        if background is None:
            background = not isinstance(clock, SimClock)
        self._executor = ThreadPoolExecutor(max_workers=1, thread_name_prefix="whirl-assess") if background else None
        self._pending_prediction = None
        self._pending_assessment = None

    # ------------------------------------------------------------------ setup
    def _describe_channels(self) -> None:
        """Name the values of the drivers' Sample channels from their class constants."""
        for dev in (self.pwm, self.tach, self.accel, self.tunnel):
            for attr, channel in (("STATUS_NAMES", "pwm.status"), ("NAMES", None)):
                names = getattr(dev, attr, None)
                if not names:
                    continue
                ch = channel or {"tach": "tach.rpm", "tunnel": "tunnel"}.get(getattr(dev, "name", ""), None)
                if ch:
                    self.bus.describe(ch, names)
        self.bus.describe("pwm.command", ("duty_percent", "target_rpm", "loop_engaged"))
        # the accelerometers' seq is the device sample counter: a gap is a lost sample
        self.bus.describe(getattr(self.accel, "CHANNEL", "accel"), contiguous=True)

    def _wire(self) -> None:
        self._describe_channels()
        if self.recorder is not None:
            if hasattr(self.recorder, "set_fields"):
                self.recorder.set_fields(self.bus.fields)
            self.bus.subscribe(self.recorder, name="recorder")
        self.bus.subscribe(self.windows, name="windows")
        self.bus.subscribe(self.monitor, name="monitor")
        if self.live is not None:
            if hasattr(self.live, "set_fields"):
                self.live.set_fields(self.bus.fields)
            self.bus.subscribe(self.live, name="live", critical=False)
            self.machine.events.subscribe(self._live_event)
        self.machine.events.subscribe(self._record_event)
        if self.display is not None:
            self.machine.events.subscribe(self.display.on_event)

    def _live_event(self, e: Event) -> None:
        try:
            self.live.on_event(e)
        except Exception as err:  # noqa: BLE001 - the viewer must never stop the safety loop
            self.messages.append(f"live view: {type(err).__name__}: {err}")

    def _record_event(self, e: Event) -> None:
        if self.recorder is None or not self.recorder.is_open:
            return
        self.recorder.write_json(PROCEDURE_TOPICS["events"], e.t_ns, e.to_json())
        if e.kind is EventKind.TRANSITION:
            self.recorder.write_json(PROCEDURE_TOPICS["state"], e.t_ns,
                                     {"state": e.data.get("to"), "from": e.data.get("from"), "step": e.step,
                                      "reason": e.data.get("reason", "")},
                                     schema={"title": "whirlrig.procedure.state", "type": "object",
                                             "properties": {"state": {"type": "string"}, "from": {"type": "string"},
                                                            "step": {"type": "integer"},
                                                            "reason": {"type": "string"}}})

    def _event(self, kind: EventKind, message: str, data: dict | None = None) -> None:
        m = self.machine
        self.machine.events.append(Event(self.clock.now_ns(), kind, m.state.value, m.step_index, message, data or {}))

    # ------------------------------------------------------------------ device access
    def _guard(self, what: str, fn, *args):
        """Call a device method; a DeviceError becomes an observation (device_fault interlock), not a crash."""
        try:
            return fn(*args)
        except DeviceError as err:
            msg = f"{what}: {err}"
            self._new_errors.append(msg)
            self._event(EventKind.DEVICE, msg, {"what": what, "error": str(err)})
            return None

    def _poll_devices(self) -> None:
        for dev in (self.accel, self.tach, self.tunnel, self.pwm):
            if dev is self.pwm and not self._pwm_talk:
                continue
            items = self._guard(f"{getattr(dev, 'name', 'device')}.poll", dev.poll)
            if items:
                self.bus.publish_many(items)
        # a reading that failed is no reading (never a stale one); the device error trips device_fault
        self._tach_reading = self._guard("tach.reading", self.tach.reading)
        self._tunnel_reading = self._guard("tunnel.reading", self.tunnel.reading)
        now = self.clock.now_ns()
        if self._pwm_talk and now - self._pwm_status_ns >= _PWM_STATUS_PERIOD_NS:
            # STAT is a request/reply on the controller's serial line: not every tick
            self._pwm_status_ns = now
            r = self._guard("pwm.status", self.pwm.status)
            self._pwm_status = r if r is not None else self._pwm_status

    def _observations(self, now: int) -> Observations:
        tr, tu, st = self._tach_reading, self._tunnel_reading, self._pwm_status
        rms, peak = self.monitor.figures()
        if peak is not None and math.isfinite(peak):
            self._max_abs_accel = peak if self._max_abs_accel is None else max(self._max_abs_accel, peak)
        lost = self.bus.lost("accel")
        try:
            lost = max(lost, int(self.accel.health().lost_samples))
        except DeviceError:
            pass
        words = tuple(self.operator.poll())
        alive = {"pwm": _health_alive(self.pwm) if self._pwm_talk else True, "tach": _health_alive(self.tach),
                 "accel": _health_alive(self.accel), "tunnel": _health_alive(self.tunnel)}
        errors, self._new_errors = tuple(self._new_errors), []
        rpm = None
        if tr is not None and tr.state == "ok" and tr.rpm is not None and math.isfinite(tr.rpm):
            rpm = float(tr.rpm)
        return Observations(
            rpm=rpm, tach_state="lost" if tr is None else tr.state, tach_last_ns=-1 if tr is None else tr.t_ns,
            duty_percent=self._duty_cmd if st is None else float(st.duty_percent),
            pwm_enabled=False if st is None else bool(st.enabled),
            heartbeat_ok=True if (st is None or not self._pwm_talk) else bool(st.heartbeat_ok),
            tunnel_speed_m_s=None if tu is None else float(tu.speed_m_s),
            tunnel_setpoint_m_s=None if tu is None else float(tu.setpoint_m_s),
            tunnel_minimum_m_s=self._tunnel_min,
            accel_rms=rms, accel_peak=peak, accel_last_ns=self.monitor.accel_last_ns, accel_lost_samples=lost,
            device_errors=errors, devices_alive=alive,
            recording_open=self.recorder is None or self.recorder.is_open,
            prediction=self._prediction, prediction_error=self._prediction_error,
            assessment=self._assessment, operator=words, interrupted=self._interrupted)

    # ------------------------------------------------------------------ commands
    def _set_duty(self, duty: float, now: int, target_rpm: float) -> None:
        duty = min(max(float(duty), 0.0), 100.0)
        ok = self._guard("pwm.set_duty", self.pwm.set_duty, duty)
        self._duty_cmd = duty
        self._seq += 1
        self.bus.publish(Sample("pwm.command", now, (duty, float(target_rpm), float(self._loop_engaged)), self._seq))
        return ok

    def _motor_off(self, now: int, why: str) -> None:
        """Open the loop and command duty 0 (slew-limited by the driver); fall back to stop()."""
        self._loop_engaged = False
        if self._motor_cmd_ns is None:
            self._motor_cmd_ns = now
            self._motor_cmd_wall_ns = self.wall.now_ns()
        if not self._pwm_talk:
            return
        n_err = len(self._new_errors)
        self._set_duty(0.0, now, 0.0)
        if len(self._new_errors) > n_err:              # the duty command failed: immediate stop, then the watchdog
            n_err = len(self._new_errors)
            self._guard("pwm.stop", self.pwm.stop)
            if len(self._new_errors) > n_err:
                self._pwm_talk = False
                self._event(EventKind.DEVICE, "PWM unreachable: heartbeat stopped, the controller's watchdog "
                                              "drops the PWM", {"why": why})

    def _execute(self, cmd: Command, now: int) -> None:
        if isinstance(cmd, MotorOff):
            self._motor_off(now, cmd.reason)
        elif isinstance(cmd, SetRotorSpeed):
            self._target_rpm = float(cmd.rpm)
            n = len(self._new_errors)
            self._guard("speed_loop.start", self.speed_loop.start, self._target_rpm)
            self._loop_engaged = len(self._new_errors) == n
        elif isinstance(cmd, StopHeartbeat):
            if self._pwm_talk:
                n = len(self._new_errors)
                self._guard("pwm.stop", self.pwm.stop)
                if len(self._new_errors) == n:         # stopped: the duty is 0 now, whatever the last status said
                    self._duty_cmd = 0.0
                    self._pwm_status = None
            self._pwm_talk = False
        elif isinstance(cmd, SetTunnelSpeed):
            self._guard("tunnel.set_speed", self.tunnel.set_speed, float(cmd.v_m_s))
        elif isinstance(cmd, TunnelToMinimum):
            self._guard("tunnel.set_speed", self.tunnel.set_speed, float(self._tunnel_min))
        elif isinstance(cmd, Excite):
            self._excite(cmd)
        elif isinstance(cmd, Prompt):
            self.operator.prompt(cmd.text)
            self._event(EventKind.PROMPT, cmd.text, {"expects": cmd.expects})
        elif isinstance(cmd, ComputePrediction):
            self._compute_prediction(cmd, now)
        elif isinstance(cmd, RequestAssessment):
            self._assess(cmd, now)
        elif isinstance(cmd, Finish):
            pass
        else:  # pragma: no cover - a new command type without a handler is a programming error
            raise RigError(f"runner has no handler for command {cmd!r}")

    def _excite(self, cmd: Excite) -> None:
        tap = getattr(self.exciter, "tap", None)
        if tap is None:
            self._event(EventKind.DEVICE, "no automatic exciter on this rig: tap skipped (ambient data)", {})
            return
        pitch = cmd.impulse_N_m_s if cmd.axis in ("pitch", "both") else 0.0
        yaw = cmd.impulse_N_m_s if cmd.axis in ("yaw", "both") else 0.0
        try:
            _tap(tap, pitch, yaw, cmd)
        except (RigError, TypeError, ValueError) as err:
            self._event(EventKind.DEVICE, f"exciter tap failed: {err}", {})

    # -- PREFLIGHT's prediction and ASSESS's identification: inline in simulated time (deterministic),
    # -- in a worker thread in real time (the loop keeps ticking: heartbeat, interlocks, recording)
    def _compute_prediction(self, cmd: ComputePrediction, now: int) -> None:
        if self.predictor is None:
            self._prediction_error = "no predictor configured"
            return
        if self._executor is not None:
            self._pending_prediction = self._executor.submit(self.predictor, cmd)
            return
        try:
            self._prediction_done(self.predictor(cmd), now)
        except (RigError, ValueError, ArithmeticError, ImportError) as err:
            self._prediction_error = f"{type(err).__name__}: {err}"

    def _prediction_done(self, prediction: PredictionSummary, now: int) -> None:
        self._prediction = prediction
        if self.recorder is not None and self.recorder.is_open:
            self.recorder.add_attachment("prediction.json", _json_bytes(prediction.to_json()), "application/json", now)
        if self.live is not None:
            try:
                self.live.set_prediction(prediction)
            except Exception as err:  # noqa: BLE001 - the viewer must never stop the safety loop
                self.messages.append(f"live view: {type(err).__name__}: {err}")

    def _assess(self, req: RequestAssessment, now: int) -> None:
        if self.recorder is not None and self.recorder.is_open:
            self.recorder.write_json(PROCEDURE_TOPICS["windows"], now,
                                     {"request_id": req.request_id, "step_index": req.step_index,
                                      "v_set_m_s": req.v_set_m_s, "t0_ns": req.t0_ns, "t1_ns": req.t1_ns})
        if self.assessor is None:
            return self._assessment_done(Assessment(req.request_id, req.step_index, req.v_set_m_s, None, req.t0_ns,
                                                    req.t1_ns, error="no assessor configured"), now)
        if self._executor is not None:
            window = self.windows.snapshot(req.t0_ns, req.t1_ns)      # the worker gets its own copy
            self._pending_assessment = (req, self._executor.submit(self._safe_assess, req, window, self._prediction))
            return
        self._assessment_done(self._safe_assess(req, self.windows, self._prediction), now)

    def _safe_assess(self, req: RequestAssessment, window, prediction) -> Assessment:
        try:
            return self.assessor(req, window, prediction)
        except Exception as err:  # noqa: BLE001 - an analysis bug must not kill the safety loop
            return Assessment(req.request_id, req.step_index, req.v_set_m_s, None, req.t0_ns, req.t1_ns,
                              error=f"assessment failed: {type(err).__name__}: {err}")

    def _assessment_done(self, a: Assessment, now: int) -> None:
        if a.error.startswith("assessment failed"):
            self._event(EventKind.INFO, a.error, {})
        self._assessment = a
        if self.recorder is not None and self.recorder.is_open:
            self.recorder.write_json(PROCEDURE_TOPICS["assessment"], now, a.to_json())
        if self.live is not None:
            try:
                self.live.add_assessment(a)
            except Exception as err:  # noqa: BLE001 - the viewer must never stop the safety loop
                self.messages.append(f"live view: {type(err).__name__}: {err}")

    def _collect_background(self, now: int) -> None:
        f = self._pending_prediction
        if f is not None and f.done():
            self._pending_prediction = None
            try:
                self._prediction_done(f.result(), now)
            except (RigError, ValueError, ArithmeticError, ImportError) as err:
                self._prediction_error = f"{type(err).__name__}: {err}"
        if self._pending_assessment is not None and self._pending_assessment[1].done():
            _, fut = self._pending_assessment
            self._pending_assessment = None
            self._assessment_done(fut.result(), now)

    # ------------------------------------------------------------------ the loop
    def _tick(self) -> None:
        now = self.clock.now_ns()
        if self._executor is not None:
            self._collect_background(now)
        self._poll_devices()
        obs = self._observations(now)
        t_wall = self.wall.now_ns()
        cmds = self.machine.tick(now, obs)
        if self.machine.trip is not None and self._trip_wall_ns is None:
            self._trip_wall_ns = t_wall
        for c in cmds:
            self._execute(c, now)
        if self._loop_engaged and self._pwm_talk:
            st = self._guard("speed_loop.update", self.speed_loop.update)
            if st is not None:
                self._duty_cmd = float(getattr(st, "duty_percent", self._duty_cmd))
                self._seq += 1
                self.bus.publish(Sample("pwm.command", now, (self._duty_cmd, self._target_rpm, 1.0), self._seq))
        if self.recorder is not None and self.recorder.is_open:
            self.recorder.tick(now)
        if self.display is not None:
            self.display.update(self.status(now, obs))
        self._ticks += 1

    def status(self, now: int, obs: Observations) -> RunStatus:
        m = self.machine
        st = m.step
        return RunStatus(now, m.state.value, m.step_index, len(self.plan.steps), obs.tunnel_speed_m_s,
                         None if st is None else st.v_m_s, obs.rpm, obs.duty_percent, obs.accel_rms,
                         m.last_assessment, None if m.prediction is None else m.prediction.v_crit_m_s)

    def _on_interrupt(self) -> None:
        self._interrupts += 1
        now = self.clock.now_ns()
        self._interrupted = True
        # the motor first, right here: the machine's SAFE entry follows on the next tick
        self._motor_off(now, "Ctrl-C")
        if self._interrupts == 1:
            self._event(EventKind.OPERATOR, "Ctrl-C: motor commanded to 0, rig going SAFE "
                                            "(Ctrl-C again to stop waiting for the rig to come to rest)",
                        {"word": "interrupt", "accepted": True})

    def _sleep(self, deadline_ns: int) -> int:
        """Sleep to the next tick deadline; returns the deadline actually used.

        A tick that overran by more than a whole period (a slow disk, a busy computer) does not
        make the loop race to catch up: the schedule restarts from now.
        """
        tick_ns = int(round(self.plan.tick_s * NS_PER_S))
        now = self.clock.now_ns()
        if now > deadline_ns + tick_ns:
            deadline_ns = now
        if deadline_ns > now:
            self.clock.sleep((deadline_ns - now) / NS_PER_S)
        if self.pace is not None:                  # simulated time at wall-clock speed
            target = self._pace0_ns + (deadline_ns - self._t_start_ns)
            w = self.pace.now_ns()
            if target > w:
                self.pace.sleep((target - w) / NS_PER_S)
        return deadline_ns

    def run(self) -> RunResult:
        """Run the plan to its end (DONE or SAFE) and return how it ended."""
        self._wire()
        wall0 = self.wall.now_ns()
        for dev in (self.pwm, self.tach, self.accel, self.tunnel):
            self._guard(f"{getattr(dev, 'name', 'device')}.open", dev.open)
        mn = self._guard("tunnel.minimum_speed_m_s", self.tunnel.minimum_speed_m_s)
        self._tunnel_min = float(mn) if mn is not None else 0.0
        self._t_start_ns = self.clock.now_ns()
        self._pace0_ns = self.pace.now_ns() if self.pace is not None else 0
        tick_ns = int(round(self.plan.tick_s * NS_PER_S))
        deadline = self._t_start_ns
        clean = False
        try:
            while not self.machine.finished:
                try:
                    self._tick()
                    if (self.max_duration_s is not None and not self._interrupted
                            and self.clock.now_ns() - self._t_start_ns > self.max_duration_s * NS_PER_S
                            and self.machine.state.value not in ("SAFE", "DONE")):
                        for c in self.machine.external_trip(self.clock.now_ns(), "run_watchdog",
                                                            f"run longer than {self.max_duration_s:g} s"):
                            self._execute(c, self.clock.now_ns())
                    deadline = self._sleep(deadline + tick_ns)
                except KeyboardInterrupt:
                    if self._interrupts >= 1 and self.machine.state.value == "SAFE":
                        self._on_interrupt()
                        self._event(EventKind.OPERATOR, "second Ctrl-C: not waiting for the rig to come to rest",
                                    {"word": "interrupt", "accepted": True})
                        break
                    self._on_interrupt()
            clean = True
        finally:
            self._shutdown(clean)
        return self._result(wall0)

    def _shutdown(self, clean: bool) -> None:
        now = self.clock.now_ns()
        if not clean or not self.machine.finished:
            self._motor_off(now, "run ended abnormally" if not clean else "run ended")
        if self._pwm_talk:
            self._guard("pwm.stop", self.pwm.stop)
            self._pwm_talk = False
        if self.recorder is not None and self.recorder.is_open:
            m = self.machine
            self.recorder.add_metadata("outcome", {
                "outcome": m.outcome or "unfinished", "exit_code": str(m.exit_code), "reason": m.reason,
                "final_state": m.state.value, "trip": "" if m.trip is None else m.trip.interlock,
                "trip_to_motor_s": "" if self._trip_to_motor() is None else f"{self._trip_to_motor():.6f}",
                "steps_assessed": str(len(m.assessments)), "lost_samples": str(self.bus.lost())})
            self.recorder.close()
        if self.live is not None:
            try:
                self.live.close()
            except Exception as err:  # noqa: BLE001 - closing the viewer must not hide the run's result
                self.messages.append(f"live view close: {type(err).__name__}: {err}")
        self.operator.close()
        if self._executor is not None:
            self._executor.shutdown(wait=False, cancel_futures=True)

    def _trip_to_motor(self) -> float | None:
        t = self.machine.trip
        if t is None or self._motor_cmd_ns is None:
            return None
        return max(self._motor_cmd_ns - t.t_ns, 0) / NS_PER_S

    def _result(self, wall0: int) -> RunResult:
        m = self.machine
        wall = (self.wall.now_ns() - wall0) / NS_PER_S
        tw = None
        if self._trip_wall_ns is not None and self._motor_cmd_wall_ns is not None:
            tw = max(self._motor_cmd_wall_ns - self._trip_wall_ns, 0) / NS_PER_S
        return RunResult(
            outcome=m.outcome or ("interrupted" if self._interrupted else "unfinished"),
            exit_code=m.exit_code if m.exit_code is not None else (130 if self._interrupted else 3),
            reason=m.reason, final_state=m.state.value, trip=m.trip, trip_to_motor_s=self._trip_to_motor(),
            trip_to_motor_wall_s=tw, duration_s=(self.clock.now_ns() - self._t_start_ns) / NS_PER_S, wall_s=wall,
            ticks=self._ticks, assessments=list(m.assessments), events=m.events,
            recording=None if self.recorder is None else str(self.recorder.path), bus=self.bus.stats(),
            max_abs_accel=self._max_abs_accel, messages=list(self.messages))


def _tap(tap, pitch: float, yaw: float, cmd: Excite) -> None:
    """Call an exciter's ``tap`` whichever way it names its arguments."""
    import inspect

    try:
        params = inspect.signature(tap).parameters
    except (TypeError, ValueError):
        params = {}
    if "impulse_N_m_s" in params:
        kw = {"impulse_N_m_s": cmd.impulse_N_m_s}
        if "axis" in params:
            kw["axis"] = cmd.axis
        tap(**kw)
        return
    pk = next((p for p in params if p.startswith("pitch")), None)
    yk = next((p for p in params if p.startswith("yaw")), None)
    if pk or yk:
        kw = {}
        if pk:
            kw[pk] = pitch
        if yk:
            kw[yk] = yaw
        tap(**kw)
    else:
        tap(cmd.impulse_N_m_s)


def _json_bytes(obj) -> bytes:
    import json

    return json.dumps(obj, default=lambda o: o.tolist() if hasattr(o, "tolist") else str(o)).encode()

"""The runner: drives the devices from the machine's commands (the only code that touches devices).

One loop, one tick every ``plan.tick_s`` on the run's clock:

1. a stop signal received since the last tick starts the motor-off sequence at once;
2. poll every device and publish what arrived on the acquisition bus;
3. read the tachometer, tunnel and PWM states into
   :class:`~whirlrig.procedures.commands.Observations` (plus the monitors' figures,
   the operator's words, the signals, the sinks' and threads' failures);
4. ``machine.tick(now, observations)`` and the commands it returns, **in order**
   through a dispatch table (command type -> handler), with the event delivery held:
   on a trip the motor-off sequence (:mod:`whirlrig.procedures.safestop`) runs first
   and alone, and only then do the sinks see the events;
5. the rotor-speed loop (PI on the tachometer) while it is engaged.

Sinks subscribe; the runner pushes into none of them. Samples come from the drivers
(the PWM driver's ``pwm.command``, the speed loop's ``speed_loop``), and everything
the procedure produces (events, states, windows, assessments, the prediction, the
outcome) goes on the same bus as :class:`~whirlrig.base.bus.Record` items, so the
recorder sees the whole run through one door. The recorder, the live view and the
console sit behind a :class:`~whirlrig.base.bus.ThreadedSink` (their I/O never runs
in the safety loop); a recording failure or overflow trips the rig (``recording``),
a viewer or console failure is reported and the run goes on.

With a :class:`~whirlrig.base.clock.SimClock` the sleep between ticks advances
simulated time at once (the digital twin steps with it): a whole campaign runs in
seconds (``whirl run --fast``); there the threaded sinks apply back-pressure instead
of dropping (simulated time waits for them: deterministic, lossless). With a real
clock the loop sleeps to the next tick deadline.

Every way out goes through the motor-off sequence: a trip, an abort, the end of the
campaign (the machine's commands); a stop signal (the latch of
:mod:`whirlrig.base.signals`, or a ``KeyboardInterrupt``); an exception anywhere in
the tick (the sequence at once, then the machine is tripped ``internal_fault`` and
waits for rest; a loop that keeps failing falls back to a bare rest watch); an
exception in another thread (``threading.excepthook``: ``internal_fault``); and the
interpreter's exit (``atexit``).
"""

from __future__ import annotations

import atexit
import math
import signal as _signal
import threading
from collections import deque
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field, replace
from typing import Any, Callable, Protocol

from ..base.bus import (PROCEDURE_TOPICS, AcquisitionBus, BusStats, Record, RecorderSink, SignalMonitor,
                        ThreadedSink, WindowBuffer)
from ..base.clock import NS_PER_S, Clock, MonotonicClock, SimClock
from ..base.errors import DeviceError, RigError
from .commands import (Assessment, Command, ComputePrediction, Excite, Finish, ModelUpdate, MotorOff, Observations,
                       PredictionSummary, Prompt, RequestAssessment, SetRotorSpeed, SetTunnelSpeed, StopHeartbeat,
                       TunnelStop, UpdateModel)
from .display import RunStatus, StatusDisplay
from .events import Event, EventKind, EventLevel, ExitCode
from .health import ActivityMonitor
from .interlocks import Trip
from .machine import ProcedureMachine, rest_state
from .operator import NullOperator, Operator
from .safestop import MotorOffSequence
from .sinks import PREDICTION_ATTACHMENT, UPDATED_PREDICTION_ATTACHMENT, UPDATED_RIG_ATTACHMENT, DisplaySink, LiveSink

__all__ = ["SpeedLoop", "Runner", "RunResult"]

#: Read-back period of the speed controller's status for devices without their own [ns].
_PWM_STATUS_PERIOD_NS = 100_000_000
#: A tunnel reading older than this is no reading [ns] (the pitot is read every 0.1 s).
_TUNNEL_STALE_NS = 1_000_000_000
#: Status records on the bus at most this often [ns] (the console prints every second or more).
_STATUS_PERIOD_NS = 100_000_000
#: Accelerometer status bits that make a sample unbelievable (drivers/accel.py STATUS_BITS).
_FAULT_BITS = ("sensor_fault", "fifo_overflow", "not_synchronised")
#: Fraction of the tick a blocked device request may wait (PWM, tunnel): together below one tick.
_PWM_BUDGET, _TUNNEL_BUDGET = 0.55, 0.25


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

    outcome: str                     # done | safe | aborted | interrupted | unconfirmed
    exit_code: int
    reason: str
    final_state: str
    trip: Trip | None
    trip_to_motor_s: float | None    # run clock: stop request -> first motor command (reduced, or STOP) [s]
    trip_to_motor_wall_s: float | None   # host time of the same path (machine tick + command execution) [s]
    duration_s: float                # run clock [s]
    wall_s: float
    ticks: int
    assessments: list
    events: Any
    recording: str | None
    bus: BusStats
    max_abs_accel: float | None = None    # largest |pylon acceleration| seen (monitor band) [rad/s2]
    messages: list = field(default_factory=list)
    stop: dict = field(default_factory=dict)     # StopTimeline.seconds(): first_reduced_s, zero_s, rest_s, ...
    rest_reason: str = ""                        # what confirmed the rest, or why it could not be

    @property
    def sim_speedup(self) -> float:
        return self.duration_s / self.wall_s if self.wall_s > 0 else float("inf")

    @property
    def at_rest(self) -> bool:
        return self.final_state in ("SAFE", "DONE")

    @property
    def trip_to_zero_s(self) -> float | None:
        return self.stop.get("zero_s")

    @property
    def trip_to_rest_s(self) -> float | None:
        return self.stop.get("rest_s")

    def summary(self) -> dict:
        last = self.assessments[-1] if self.assessments else None
        return {"outcome": self.outcome, "exit_code": self.exit_code, "reason": self.reason,
                "final_state": self.final_state, "trip": None if self.trip is None else self.trip.interlock,
                "trip_to_motor_s": self.trip_to_motor_s, "trip_to_motor_wall_s": self.trip_to_motor_wall_s,
                "stop": dict(self.stop), "rest": self.rest_reason,
                "duration_s": self.duration_s, "wall_s": self.wall_s, "ticks": self.ticks,
                "steps_assessed": len(self.assessments),
                "last_v_m_s": None if last is None else last.v_m_s,
                "recording": self.recording, "samples": self.bus.total_published, "lost": self.bus.total_lost}


def _describe_error(what: str, err: BaseException) -> str:
    if isinstance(err, DeviceError):
        return f"{what}: {err}"
    return f"{what}: {type(err).__name__}: {err} (a driver fault)"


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
        Subscribed to the bus behind a ThreadedSink (its chunk flush never runs in the loop).
    live : whirlrig.rig.live.LiveView, optional
    assessor : callable ``(RequestAssessment, WindowBuffer, PredictionSummary|None) -> Assessment``
    predictor : callable ``(ComputePrediction) -> PredictionSummary``
        A predictor with an ``update(UpdateModel, PredictionSummary) -> ModelUpdate`` method (e.g.
        :class:`whirlrig.procedures.campaign_model.CampaignModel`) also answers the ground test's model
        update, unless ``model_updater`` is given.
    model_updater : callable ``(UpdateModel, PredictionSummary|None) -> ModelUpdate``, optional
    operator : Operator, optional
    display : StatusDisplay, optional
    pace : Clock, optional
        With a SimClock, also sleep on this (real) clock so simulated time runs at wall speed.
    max_duration_s : float, optional
        Safety net for tests: trip ("run_watchdog") after this much run time.
    background : bool, optional
        Run the prediction and the identifications in a worker thread so the loop keeps
        ticking (heartbeat, interlocks) while they compute. Default: yes with a real clock,
        no with a SimClock (simulated time stands still while they compute: deterministic).
    signals : object with ``count`` and ``first`` (:class:`whirlrig.base.signals.SignalLatch`), optional
        The stop signals received (the CLI installs the latch before the devices open).
    sinks : iterable of (name, callable), optional
        More bus consumers (each behind its own ThreadedSink; a failure is reported, not fatal).
    """

    def __init__(self, machine: ProcedureMachine, devices: Any, *, clock: Clock, speed_loop: SpeedLoop,
                 bus: AcquisitionBus | None = None, recorder=None, live=None,
                 assessor: Callable | None = None, predictor: Callable | None = None,
                 model_updater: Callable | None = None, operator: Operator | None = None, display: StatusDisplay | None = None,
                 pace: Clock | None = None, wall: Clock | None = None, max_duration_s: float | None = None,
                 window_horizon_s: float | None = None, background: bool | None = None,
                 signals: Any = None, sinks=()):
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
        self.model_updater = model_updater if model_updater is not None else getattr(predictor, "update", None)
        self.operator = operator if operator is not None else NullOperator()
        self.display = display
        self.pace = pace
        self.wall = wall if wall is not None else MonotonicClock()
        self.max_duration_s = max_duration_s
        self.signals = signals
        self.extra_sinks = list(sinks)
        lim = self.plan.limits
        self.monitor = SignalMonitor(lim.accel_window_s, lim.accel_band_hz)
        self.activity = ActivityMonitor(getattr(lim, "frozen_window_s", 1.0))
        horizon = window_horizon_s or (getattr(self.plan, "max_dwell_s", max(s.dwell_s for s in self.plan.steps))
                                       + 30.0)
        self.windows = WindowBuffer(horizon)
        self.safestop = MotorOffSequence(self.pwm, self._call, self._report, tick_s=self.plan.tick_s,
                                         heartbeat_timeout_s=float(getattr(self.pwm, "heartbeat_timeout_s", 1.0)))
        self._simulated = isinstance(clock, SimClock)
        self._handlers: dict[type, Callable[[Any, int], None]] = {
            MotorOff: self._do_motor_off, StopHeartbeat: self._do_stop_heartbeat, TunnelStop: self._do_tunnel_stop,
            SetRotorSpeed: self._do_set_rotor_speed, SetTunnelSpeed: self._do_set_tunnel_speed,
            Excite: self._do_excite, Prompt: self._do_prompt, ComputePrediction: self._do_compute_prediction,
            RequestAssessment: self._do_request_assessment, UpdateModel: self._do_update_model,
            Finish: self._do_finish,
        }
        # run state
        self._loop_engaged = False
        self._target_rpm = 0.0
        self._prediction: PredictionSummary | None = None
        self._prediction_error = ""
        self._assessment: Assessment | None = None
        self._model_update: ModelUpdate | None = None
        self._ground_assessor = None
        self._pending_update = None
        self._new_errors: list[str] = []
        self._thread_errors: deque = deque()
        self._reported: set = set()
        self._kbd_interrupts = 0
        self._signals_seen = 0
        self._trip_wall_ns: int | None = None
        self._motor_cmd_wall_ns: int | None = None
        self._tach_reading = None
        self._tunnel_reading = None
        self._pwm_status = None
        self._pwm_status_ns = -(1 << 62)
        self._status_ns = -(1 << 62)
        self._duty_cmd = 0.0
        self._tunnel_stop_tries = 0
        self._tunnel_stopped = False
        self._flag_total = 0
        self._max_abs_accel: float | None = None
        self._crashes = 0
        self._forced: tuple | None = None       # (state, exit code, outcome, reason) when the machine could not finish
        self.messages: list[str] = []
        self._t_start_ns = 0
        self._pace0_ns = 0
        self._ticks = 0
        self._running = False
        self._threaded: dict[str, ThreadedSink] = {}
        # prediction and identification off the loop in real time; inline (deterministic) in simulated time
        if background is None:
            background = not self._simulated
        self._executor = ThreadPoolExecutor(max_workers=1, thread_name_prefix="whirl-assess") if background else None
        self._pending_prediction = None
        self._pending_assessment = None

    # ------------------------------------------------------------------ wiring: sinks subscribe
    def _describe_channels(self) -> None:
        """Name the values of the drivers' Sample channels from their class constants."""
        for dev in (self.pwm, self.tach, self.accel, self.tunnel, self.speed_loop):
            for attr, channel in (("STATUS_NAMES", "pwm.status"), ("COMMAND_NAMES", "pwm.command"), ("NAMES", None)):
                names = getattr(dev, attr, None)
                if not names or not isinstance(names, tuple):
                    continue
                ch = channel or {"tach": "tach.rpm", "tunnel": "tunnel"}.get(getattr(dev, "name", ""), None)
                if ch is None and dev is self.speed_loop:
                    ch = "speed_loop"
                if ch:
                    self.bus.describe(ch, names)
        # the accelerometers' seq is the device sample counter: a gap is a lost sample
        self.bus.describe(getattr(self.accel, "CHANNEL", "accel"), contiguous=True)

    def _threaded_sink(self, name: str, consumer, close=None) -> ThreadedSink:
        sink = ThreadedSink(consumer, name=name, close=close, block_s=30.0 if self._simulated else None)
        self._threaded[name] = sink
        self.bus.subscribe(sink, name=name)
        return sink

    def _wire(self) -> None:
        self._describe_channels()
        self.bus.subscribe(self.windows, name="windows")
        self.bus.subscribe(self.monitor, name="monitor")
        self.bus.subscribe(self.activity, name="activity")
        if self.recorder is not None:
            self._threaded_sink("recorder", RecorderSink(self.recorder, fields=self.bus.fields))
        if self.live is not None:
            self._threaded_sink("live", LiveSink(self.live, fields=self.bus.fields))
        if self.display is not None:
            self._threaded_sink("display", DisplaySink(self.display))
        for name, consumer in self.extra_sinks:
            self._threaded_sink(name, consumer)
        self.machine.events.subscribe(self._event_to_bus)

    def _publish(self, record: Record) -> None:
        self.bus.publish(record)

    def _event_to_bus(self, e: Event) -> None:
        self._publish(Record("message", PROCEDURE_TOPICS["events"], e.t_ns, e.to_json(), payload=e))
        if e.kind is EventKind.TRANSITION:
            self._publish(Record("message", PROCEDURE_TOPICS["state"], e.t_ns,
                                 {"state": e.data.get("to"), "from": e.data.get("from"), "step": e.step,
                                  "reason": e.data.get("reason", "")},
                                 schema={"title": "whirlrig.procedure.state", "type": "object",
                                         "properties": {"state": {"type": "string"}, "from": {"type": "string"},
                                                        "step": {"type": "integer"},
                                                        "reason": {"type": "string"}}}))

    def _event(self, kind: EventKind, message: str, data: dict | None = None,
               level: EventLevel = EventLevel.INFO) -> None:
        m = self.machine
        m.events.append(Event(self.clock.now_ns(), kind, m.state.value, m.step_index, message, data or {}, level))

    def _report(self, message: str, data: dict, level: str) -> None:
        self._event(EventKind.DEVICE, message, data, EventLevel[level])

    def _report_once(self, key: str, message: str, level: EventLevel = EventLevel.WARNING) -> None:
        if key not in self._reported:
            self._reported.add(key)
            self.messages.append(message)
            self._event(EventKind.INFO, message, {"key": key}, level)

    # ------------------------------------------------------------------ device access
    def _call(self, what: str, fn, *args) -> tuple[bool, Any]:
        """Call a device method; any exception (a DeviceError, or a driver's bug) becomes a device
        error observation (the ``device_fault`` interlock trips), never a crash of the loop."""
        try:
            return True, fn(*args)
        except Exception as err:  # noqa: BLE001 - a driver's bug must trip the rig, not end the safety loop
            msg = _describe_error(what, err)
            self._new_errors.append(msg)
            self._event(EventKind.DEVICE, msg, {"what": what, "error": f"{type(err).__name__}: {err}"},
                        EventLevel.WARNING)
            return False, None

    def _guard(self, what: str, fn, *args):
        ok, value = self._call(what, fn, *args)
        return value if ok else None

    def _poll_devices(self, now: int, publish: bool = True) -> None:
        for dev in (self.accel, self.tach, self.tunnel, self.pwm):
            if dev is self.pwm and not self.safestop.talking:
                continue
            items = self._guard(f"{getattr(dev, 'name', 'device')}.poll", dev.poll)
            if items and publish:
                self.bus.publish_many(items)
        # a reading that failed is no reading (never a stale one); the device error trips device_fault
        self._tach_reading = self._guard("tach.reading", self.tach.reading)
        self._tunnel_reading = self._guard("tunnel.reading", self.tunnel.reading)
        if not self.safestop.talking:
            return
        if hasattr(self.pwm, "last_status"):
            self._pwm_status = self.pwm.last_status or self._pwm_status       # read by the driver's poll
        elif now - self._pwm_status_ns >= _PWM_STATUS_PERIOD_NS:
            # STAT is a request/reply on the controller's serial line: not every tick
            self._pwm_status_ns = now
            self._pwm_status = self._guard("pwm.status", self.pwm.status) or self._pwm_status

    def _accel_flags(self) -> tuple[int, str]:
        """Samples flagged by the accelerometers' own status bits since the last tick."""
        try:
            c = self.accel.health().counters
        except Exception:  # noqa: BLE001 - a health read never stops the loop (the poll reports the device)
            return 0, ""
        total = sum(int(c.get(k, 0)) for k in _FAULT_BITS)
        new, self._flag_total = max(total - self._flag_total, 0), total
        return new, ", ".join(k for k in _FAULT_BITS if c.get(k, 0)) if new else ""

    def _sink_faults(self) -> tuple[str, list[str]]:
        """(recording error, internal errors) from the threaded sinks, the threads and the event log."""
        rec_err = ""
        rs = self._threaded.get("recorder")
        if rs is not None:
            if rs.failed:
                rec_err = rs.error_text
            elif rs.dropped:
                rec_err = f"recording queue full: {rs.dropped} items dropped (the disk cannot keep up)"
            if rec_err:
                self._report_once("recording", f"recording failed: {rec_err}", EventLevel.ERROR)
        for name, sink in self._threaded.items():
            if name == "recorder":
                continue
            if sink.failed:
                self._report_once(f"sink:{name}", f"{name} failed ({sink.error_text}): the run goes on without it")
            if sink.dropped:
                self._report_once(f"drop:{name}", f"{name} cannot keep up: {sink.dropped} items dropped so far")
        ev = self.machine.events
        if ev.sink_errors:
            self._report_once(f"events:{ev.sink_errors}", f"an event sink failed: {ev.last_sink_error}")
        internal = []
        while self._thread_errors:
            internal.append(self._thread_errors.popleft())
        return rec_err, internal

    def _signal_state(self) -> tuple[int, int]:
        n = self._kbd_interrupts + (int(self.signals.count) if self.signals is not None else 0)
        first = int(getattr(self.signals, "first", 0) or 0) if self.signals is not None else 0
        if not first and self._kbd_interrupts:
            first = int(_signal.SIGINT)
        return n, first

    def _observations(self, now: int) -> Observations:
        tr, tu, st = self._tach_reading, self._tunnel_reading, self._pwm_status
        if not self.safestop.talking:
            st = None                  # nothing read since the STOP: show the duty commanded (0 once acknowledged)
            if self.safestop.timeline.zero_acked:
                self._duty_cmd = 0.0
        rms, peak = self.monitor.figures()
        if peak is not None and math.isfinite(peak):
            self._max_abs_accel = peak if self._max_abs_accel is None else max(self._max_abs_accel, peak)
        lost = self.bus.lost("accel")
        try:
            lost = max(lost, int(self.accel.health().lost_samples))
        except Exception:  # noqa: BLE001 - the poll reports the device; a health read never stops the loop
            pass
        words = tuple(self._guard("operator.poll", self.operator.poll) or ())
        talking = self.safestop.talking
        alive = {"pwm": _health_alive(self.pwm) if talking else True, "tach": _health_alive(self.tach),
                 "accel": _health_alive(self.accel), "tunnel": _health_alive(self.tunnel)}
        errors, self._new_errors = tuple(self._new_errors), []
        rpm = None
        if tr is not None and tr.state == "ok" and tr.rpm is not None and math.isfinite(tr.rpm):
            rpm = float(tr.rpm)
        bound = getattr(tr, "rpm_bound", None) if tr is not None else None
        v = None
        if tu is not None and tu.t_ns >= 0 and now - tu.t_ns <= _TUNNEL_STALE_NS and math.isfinite(tu.speed_m_s):
            v = float(tu.speed_m_s)
        flagged, flags = self._accel_flags()
        rec_err, internal = self._sink_faults()
        n_sig, sig = self._signal_state()
        return Observations(
            rpm=rpm, tach_state="lost" if tr is None else tr.state, tach_last_ns=-1 if tr is None else tr.t_ns,
            duty_percent=self._duty_cmd if st is None else float(st.duty_percent),
            pwm_enabled=False if st is None else bool(st.enabled),
            heartbeat_ok=True if (st is None or not talking) else bool(st.heartbeat_ok),
            tunnel_speed_m_s=v, tunnel_setpoint_m_s=None if tu is None else float(tu.setpoint_m_s),
            tunnel_minimum_m_s=0.0,
            accel_rms=rms, accel_peak=peak, accel_last_ns=self.monitor.accel_last_ns, accel_lost_samples=lost,
            device_errors=errors, devices_alive=alive,
            recording_open=self.recorder is None or bool(getattr(self.recorder, "is_open", True)),
            prediction=self._prediction, prediction_error=self._prediction_error,
            assessment=self._assessment, model_update=self._model_update, operator=words, interrupted=n_sig > 0,
            rpm_bound=None if bound is None else float(bound), pwm_output_off=self.safestop.output_off,
            signals=n_sig, signal_number=sig, accel_flagged=flagged, accel_flags=flags,
            accel_activity=dict(self.activity.activity), accel_activity_ns=self.activity.window_end_ns,
            accel_constant=self.activity.constant, recording_error=rec_err, internal_errors=tuple(internal))

    # ------------------------------------------------------------------ commands: the dispatch table
    def _execute(self, cmd: Command, now: int) -> None:
        for cls in type(cmd).__mro__:
            handler = self._handlers.get(cls)
            if handler is not None:
                return handler(cmd, now)
        raise RigError(f"runner has no handler for command {cmd!r}")     # a programming error

    def _duty_now(self) -> float:
        c = getattr(self.pwm, "commanded_percent", None)
        if isinstance(c, (int, float)):
            return float(c)
        return float(self._duty_cmd if self._pwm_status is None else self._pwm_status.duty_percent)

    def _do_motor_off(self, cmd: MotorOff, now: int) -> None:
        self._loop_engaged = False
        if self._motor_cmd_wall_ns is None:
            self._motor_cmd_wall_ns = self.wall.now_ns()
        self.safestop.motor_off(now, cmd.reason, cmd.ramp_s, self._duty_now())

    def _do_stop_heartbeat(self, cmd: StopHeartbeat, now: int) -> None:
        self._loop_engaged = False
        self.safestop.end_ramp(now, cmd.reason)

    def _do_tunnel_stop(self, cmd: TunnelStop | None, now: int) -> None:
        self._tunnel_stop_tries += 1
        ok, _ = self._call("tunnel.set_speed", self.tunnel.set_speed, 0.0)
        self._tunnel_stopped = ok

    def _do_set_rotor_speed(self, cmd: SetRotorSpeed, now: int) -> None:
        if self.safestop.engaged:                  # never again once the motor was switched off
            return
        self._target_rpm = float(cmd.rpm)
        ok, _ = self._call("speed_loop.start", self.speed_loop.start, self._target_rpm)
        self._loop_engaged = ok

    def _do_set_tunnel_speed(self, cmd: SetTunnelSpeed, now: int) -> None:
        self._tunnel_stopped = False
        self._guard("tunnel.set_speed", self.tunnel.set_speed, float(cmd.v_m_s))

    def _do_excite(self, cmd: Excite, now: int) -> None:
        tap = getattr(self.exciter, "tap", None)
        if tap is None:
            self._event(EventKind.DEVICE, "no automatic exciter on this rig: tap skipped (ambient data)", {})
            return
        pitch = cmd.impulse_N_m_s if cmd.axis in ("pitch", "both") else 0.0
        yaw = cmd.impulse_N_m_s if cmd.axis in ("yaw", "both") else 0.0
        try:
            _tap(tap, pitch, yaw, cmd)
        except (RigError, TypeError, ValueError) as err:
            self._event(EventKind.DEVICE, f"exciter tap failed: {err}", {}, EventLevel.WARNING)

    def _do_prompt(self, cmd: Prompt, now: int) -> None:
        self._guard("operator.prompt", self.operator.prompt, cmd.text)
        self._event(EventKind.PROMPT, cmd.text, {"expects": cmd.expects}, EventLevel.WARNING)

    def _do_finish(self, cmd: Finish, now: int) -> None:
        pass                                    # the loop ends; the shutdown closes the sinks

    # -- PREFLIGHT's prediction and ASSESS's identification: inline in simulated time (deterministic),
    # -- in a worker thread in real time (the loop keeps ticking: heartbeat, interlocks, recording)
    def _do_compute_prediction(self, cmd: ComputePrediction, now: int) -> None:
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
        self._publish(Record("attachment", PREDICTION_ATTACHMENT, now, _json_bytes(prediction.to_json()),
                             payload=prediction))

    def _do_request_assessment(self, req: RequestAssessment, now: int) -> None:
        self._publish(Record("message", PROCEDURE_TOPICS["windows"], now,
                             {"request_id": req.request_id, "step_index": req.step_index,
                              "v_set_m_s": req.v_set_m_s, "t0_ns": req.t0_ns, "t1_ns": req.t1_ns}, payload=req))
        if self.assessor is None:
            return self._assessment_done(Assessment(req.request_id, req.step_index, req.v_set_m_s, None, req.t0_ns,
                                                    req.t1_ns, error="no assessor configured"), now)
        if self._executor is not None:
            window = self.windows.snapshot(req.t0_ns, req.t1_ns)      # the worker gets its own copy
            self._pending_assessment = (req, self._executor.submit(self._safe_assess, req, window, self._prediction))
            return
        self._assessment_done(self._safe_assess(req, self.windows, self._prediction), now)

    def _assessor_for(self, req: RequestAssessment):
        """The assessor of ``req``'s phase. A ground-test step (tunnel off) has its own copy of the assessor
        (an assessor that keeps a ``history`` for the V_crit extrapolation must not mix tunnel-off points
        into it) and no tunnel prediction to pick modes by. An extended window replaces its step's earlier
        point in the history (the same step, a longer record: one point, not two)."""
        a = self.assessor
        hist = getattr(a, "history", None)
        if req.phase == "ground":
            if self._ground_assessor is None:
                import copy

                self._ground_assessor = copy.copy(a)
                if isinstance(hist, list):
                    self._ground_assessor.history = []
            return self._ground_assessor
        if req.extension and isinstance(hist, list):
            hist[:] = [h for h in hist if getattr(h, "step_index", None) != req.step_index]
        return a

    def _safe_assess(self, req: RequestAssessment, window, prediction) -> Assessment:
        try:
            fn = self._assessor_for(req)
            return fn(req, window, None if req.phase == "ground" else prediction)
        except Exception as err:  # noqa: BLE001 - an analysis bug must not kill the safety loop
            return Assessment(req.request_id, req.step_index, req.v_set_m_s, None, req.t0_ns, req.t1_ns,
                              error=f"assessment failed: {type(err).__name__}: {err}")

    def _assessment_done(self, a: Assessment, now: int) -> None:
        if a.error.startswith("assessment failed"):
            self._event(EventKind.INFO, a.error, {}, EventLevel.WARNING)
        self._assessment = a
        self._publish(Record("message", PROCEDURE_TOPICS["assessment"], now, a.to_json(), payload=a))

    # -- the ground test's model update (UPDATE_MODEL): like an assessment, inline or in the worker
    def _do_update_model(self, cmd: UpdateModel, now: int) -> None:
        if self.model_updater is None:
            return self._update_done(ModelUpdate(cmd.request_id, self._prediction, None,
                                                 error="no model updater configured"), now)
        if self._executor is not None:
            self._pending_update = self._executor.submit(self._safe_update, cmd, self._prediction)
            return
        self._update_done(self._safe_update(cmd, self._prediction), now)

    def _safe_update(self, cmd: UpdateModel, prediction) -> ModelUpdate:
        try:
            u = self.model_updater(cmd, prediction)
        except Exception as err:  # noqa: BLE001 - an updating bug must not kill the safety loop
            return ModelUpdate(cmd.request_id, prediction, None, error=f"model update failed: {type(err).__name__}: {err}")
        return u if u.request == cmd.request_id else replace(u, request=cmd.request_id)

    def _update_done(self, u: ModelUpdate, now: int) -> None:
        self._model_update = u
        if u.updated is not None:
            self._prediction = u.updated            # the tunnel steps' bands, mode picking and comparisons
            self._publish(Record("attachment", UPDATED_PREDICTION_ATTACHMENT, now, _json_bytes(u.updated.to_json()),
                                 payload=u.updated))
        if u.rig_yaml:
            self._publish(Record("attachment", UPDATED_RIG_ATTACHMENT, now, u.rig_yaml, media_type="application/yaml"))

    def _collect_background(self, now: int) -> None:
        f = self._pending_update
        if f is not None and f.done():
            self._pending_update = None
            self._update_done(f.result(), now)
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
    def _check_signals(self, now: int) -> None:
        """A stop signal starts the motor-off sequence here, before anything else of the tick
        (the machine follows in the same tick: ``interrupt`` trips, a second signal ends the ramp)."""
        n, first = self._signal_state()
        if n <= self._signals_seen:
            return
        self._signals_seen, prev = n, self._signals_seen
        name = _signal.Signals(first).name if first else "signal"
        if name == "SIGINT":
            name = "Ctrl-C (SIGINT)"
        if prev == 0:
            self._loop_engaged = False
            self.safestop.motor_off(now, f"{name}: stop", self.plan.motor_ramp_down_s, self._duty_now())
            self._event(EventKind.OPERATOR, f"{name}: motor off, rig STOPPING (a second signal sends STOP at once; "
                                            "a third stops the wait for the rig to come to rest)",
                        {"word": "interrupt", "accepted": True, "signal": first}, EventLevel.WARNING)
        if n >= 2 and prev < 2:
            self.safestop.end_ramp(now, f"second {name}")
            self._event(EventKind.OPERATOR, f"second {name}: STOP at once (any ramp skipped); still waiting for the "
                                            "rig to come to rest", {"word": "interrupt", "accepted": True},
                        EventLevel.WARNING)
        if n >= 3 and prev < 3:
            self._event(EventKind.OPERATOR, "third stop signal: not waiting for the rig to come to rest "
                                            "(it will be reported UNSAFE_UNCONFIRMED unless already at rest)",
                        {"word": "interrupt", "accepted": True}, EventLevel.ERROR)

    def _tick(self) -> None:
        now = self.clock.now_ns()
        self._check_signals(now)
        if self._executor is not None:
            self._collect_background(now)
        self._poll_devices(now)
        obs = self._observations(now)
        t_wall = self.wall.now_ns()
        m = self.machine
        with m.events.held():                  # the motor-off sequence first and alone; sinks after
            cmds = m.tick(now, obs)
            if m.safe_since_ns is not None and self._trip_wall_ns is None:
                self._trip_wall_ns = t_wall
            for c in cmds:
                self._execute(c, now)
            self.safestop.tick(now)
            if self.safestop.engaged and not self._tunnel_stopped and 0 < self._tunnel_stop_tries < 3:
                self._do_tunnel_stop(None, now)                     # retry the tunnel's zero set-point
            if self._loop_engaged and not self.safestop.engaged and self.safestop.talking:
                st = self._guard("speed_loop.update", self.speed_loop.update)
                if st is not None:
                    self._duty_cmd = float(getattr(st, "duty_percent", self._duty_cmd))
            drain = getattr(self.speed_loop, "samples", None)
            if callable(drain):
                self.bus.publish_many(drain())
        if m.rest_ns is not None and self.safestop.timeline.rest_ns is None:
            self.safestop.timeline.rest_ns = m.rest_ns
        if now - self._status_ns >= _STATUS_PERIOD_NS or m.finished:
            self._status_ns = now
            self._publish_status(now, obs)
        self._ticks += 1

    def status(self, now: int, obs: Observations) -> RunStatus:
        m = self.machine
        st = m.step
        p = m.prediction
        return RunStatus(now, m.state.value, m.step_index, m.n_steps, obs.tunnel_speed_m_s,
                         None if st is None else st.v_m_s, obs.rpm, obs.duty_percent, obs.accel_rms,
                         m.last_assessment, None if p is None else p.v_crit_m_s,
                         min_damping_ratio=self.plan.limits.min_damping_ratio,
                         v_crit_predicted_interval_m_s=None if p is None else p.v_crit_interval_m_s,
                         prediction_updated=bool(p is not None and p.updated),
                         phase="tunnel" if st is None else st.phase)

    def _publish_status(self, now: int, obs: Observations) -> None:
        s = self.status(now, obs)
        data = {"state": s.state, "step": s.step_index, "v_m_s": s.v_m_s, "v_set_m_s": s.v_set_m_s, "rpm": s.rpm,
                "rpm_bound": obs.rpm_bound, "duty_percent": s.duty_percent, "accel_rms_rad_s2": s.accel_rms,
                "v_crit_predicted_m_s": s.v_crit_predicted_m_s}
        self._publish(Record("message", PROCEDURE_TOPICS["status"], now, data, payload=s))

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

    def _watchdog(self) -> None:
        if (self.max_duration_s is not None and self._signals_seen == 0
                and self.clock.now_ns() - self._t_start_ns > self.max_duration_s * NS_PER_S):
            now = self.clock.now_ns()
            with self.machine.events.held():
                for c in self.machine.external_trip(now, "run_watchdog", f"run longer than {self.max_duration_s:g} s"):
                    self._execute(c, now)

    def _crash(self, err: BaseException) -> bool:
        """An exception in the tick: the motor-off sequence at once, then the machine trips and
        waits for rest. Returns False when the loop keeps failing (the rest watch takes over)."""
        now = self.clock.now_ns()
        msg = f"software fault in the safety loop: {type(err).__name__}: {err}"
        self.safestop.emergency(now, msg)
        if not self._tunnel_stopped:
            self._do_tunnel_stop(None, now)
        self._loop_engaged = False
        self._crashes += 1
        self.messages.append(msg)
        try:
            with self.machine.events.held():
                self._event(EventKind.INFO, msg, {"error": f"{type(err).__name__}: {err}"}, EventLevel.FATAL)
                for c in self.machine.external_trip(now, "internal_fault", msg):
                    self._execute(c, now)
        except Exception as err2:  # noqa: BLE001 - the motor is already off; the rest watch decides
            self.messages.append(f"after the fault: {type(err2).__name__}: {err2}")
            return False
        return self._crashes < 3

    def _rest_watch(self) -> None:
        """The loop failed for good: poll only what proves rest, until rest or the plan's timeout."""
        t_end = self.clock.now_ns() + int(self.plan.rest_timeout_s * NS_PER_S)
        tick_ns = int(round(self.plan.tick_s * NS_PER_S))
        why = "rest not checked"
        while True:
            now = self.clock.now_ns()
            self.safestop.tick(now)
            self._poll_devices(now, publish=False)         # the bus's consumers are what failed
            try:
                rest, why = rest_state(self.plan, self._observations(now))
            except Exception as err:  # noqa: BLE001 - nothing can be confirmed then
                rest, why = False, f"rest cannot be checked: {type(err).__name__}: {err}"
            if rest and not self.safestop.talking:
                self.safestop.timeline.rest_ns = now
                self._forced = ("SAFE", int(ExitCode.TRIPPED), "safe", why)
                return
            if now >= t_end:
                self._forced = ("UNSAFE_UNCONFIRMED", int(ExitCode.UNCONFIRMED), "unconfirmed",
                                f"not confirmed at rest {self.plan.rest_timeout_s:g} s after the stop: {why}")
                return
            self.clock.sleep(tick_ns / NS_PER_S)

    def _set_asynchronous(self, on: bool) -> None:
        """Device requests that fit in one tick, retried across ticks (drivers/pwm.py).

        In real time a request may wait its share of the tick; in simulated time the tick is not
        wall time, so a request waits its device's own per-attempt timeout (the wire emulators
        answer in wall time, a few ms late on a busy machine) and the retries work the same way.
        """
        for dev, share in ((self.pwm, _PWM_BUDGET), (self.tunnel, _TUNNEL_BUDGET)):
            if hasattr(dev, "asynchronous") and hasattr(dev, "request_budget_s"):
                dev.asynchronous = bool(on)
                if on:
                    own = getattr(getattr(dev, "link", None), "timeout_s", None)
                    dev.request_budget_s = (own or 0.05) if self._simulated else share * self.plan.tick_s
                    if hasattr(dev, "budget_period_s"):
                        dev.budget_period_s = self.plan.tick_s

    def _thread_hook(self, args) -> None:
        self._thread_errors.append(f"thread {getattr(args.thread, 'name', '?')}: "
                                   f"{getattr(args.exc_type, '__name__', args.exc_type)}: {args.exc_value}")
        prev = self._prev_hook
        if prev is not None:
            prev(args)

    def _atexit(self) -> None:
        """The interpreter is exiting with the run still going: the motor-off sequence first."""
        if self._running:
            now = self.clock.now_ns()
            self.safestop.emergency(now, "interpreter exit")
            if not self._tunnel_stopped:
                self._do_tunnel_stop(None, now)

    def run(self) -> RunResult:
        """Run the plan to its end (DONE, SAFE or UNSAFE_UNCONFIRMED) and return how it ended."""
        self._wire()
        self._prev_hook = threading.excepthook
        threading.excepthook = self._thread_hook
        atexit.register(self._atexit)
        self._running = True
        wall0 = self.wall.now_ns()
        try:
            for dev in (self.pwm, self.tach, self.accel, self.tunnel):
                self._guard(f"{getattr(dev, 'name', 'device')}.open", dev.open)
            self._set_asynchronous(True)
            self._t_start_ns = self.clock.now_ns()
            self._pace0_ns = self.pace.now_ns() if self.pace is not None else 0
            tick_ns = int(round(self.plan.tick_s * NS_PER_S))
            deadline = self._t_start_ns
            while not self.machine.finished:
                try:
                    self._tick()
                    self._watchdog()
                    deadline = self._sleep(deadline + tick_ns)
                except KeyboardInterrupt:
                    self._kbd_interrupts += 1          # a Ctrl-C without the signal latch (tests, notebooks)
                    self._check_signals(self.clock.now_ns())
                except Exception as err:  # noqa: BLE001 - every exit goes through the motor-off sequence
                    if not self._crash(err):
                        self._rest_watch()
                        break
        except BaseException as err:
            # anything else (SystemExit, an error opening the devices): the motor first, then re-raise
            self.safestop.emergency(self.clock.now_ns(), f"{type(err).__name__}: {err}")
            raise
        finally:
            self._shutdown()
        return self._result(wall0)

    def _shutdown(self) -> None:
        """The motor and the tunnel first; then the sinks, each wrapped; the devices stay the caller's."""
        now = self.clock.now_ns()
        if not self.safestop.engaged:
            self.safestop.emergency(now, "run ended")
        if not self._tunnel_stopped and self.safestop.timeline.requested_ns is not None:
            self._do_tunnel_stop(None, now)
        self._set_asynchronous(False)
        self._running = False
        try:
            self._publish(Record("metadata", "outcome", now, self._outcome_metadata()))
        except Exception as err:  # noqa: BLE001 - the outcome is also in the RunResult
            self.messages.append(f"outcome metadata: {type(err).__name__}: {err}")
        for name, sink in self._threaded.items():
            if not sink.close():
                self.messages.append(f"{name} did not finish closing: {sink.close_error}")
            elif sink.close_error:
                self.messages.append(f"{name} close: {sink.close_error}")
        try:
            self.operator.close()
        except Exception as err:  # noqa: BLE001 - closing the operator input must not hide the result
            self.messages.append(f"operator close: {type(err).__name__}: {err}")
        if self._executor is not None:
            self._executor.shutdown(wait=False, cancel_futures=True)
        if threading.excepthook == self._thread_hook:
            threading.excepthook = self._prev_hook
        atexit.unregister(self._atexit)

    def _final(self) -> tuple[str, int, str, str]:
        """(state, exit code, outcome, reason) of the run."""
        m = self.machine
        if self._forced is not None:
            state, code, outcome, rest = self._forced
            return state, code, outcome, m.reason or rest
        code = m.exit_code
        if code is None:                     # the loop ended without the machine's verdict
            code = int(ExitCode.UNCONFIRMED)
        return m.state.value, int(code), m.outcome or "unconfirmed", m.reason

    def _outcome_metadata(self) -> dict:
        m = self.machine
        state, code, outcome, reason = self._final()
        t = self.safestop.timeline.seconds()
        return {"outcome": outcome, "exit_code": str(code), "reason": reason, "final_state": state,
                "trip": "" if m.trip is None else m.trip.interlock,
                "trip_to_motor_s": "" if t["first_reduced_s"] is None else f"{t['first_reduced_s']:.6f}",
                "trip_to_zero_s": "" if t["zero_s"] is None else f"{t['zero_s']:.6f}",
                "zero_acknowledged": str(bool(t["zero_acked"])).lower(),
                "trip_to_rest_s": "" if t["rest_s"] is None else f"{t['rest_s']:.6f}",
                "rest": m.rest_reason or (self._forced[3] if self._forced else ""),
                "interlocks_disabled": ",".join(getattr(self.plan, "disabled_interlocks", ())),
                "steps_assessed": str(len(m.assessments)), "lost_samples": str(self.bus.lost())}

    def _result(self, wall0: int) -> RunResult:
        m = self.machine
        state, code, outcome, reason = self._final()
        wall = (self.wall.now_ns() - wall0) / NS_PER_S
        tw = None
        if self._trip_wall_ns is not None and self._motor_cmd_wall_ns is not None:
            tw = max(self._motor_cmd_wall_ns - self._trip_wall_ns, 0) / NS_PER_S
        stop = self.safestop.timeline.seconds()
        return RunResult(
            outcome=outcome, exit_code=code, reason=reason, final_state=state, trip=m.trip,
            trip_to_motor_s=stop["first_reduced_s"] if m.trip is not None or m.safe_since_ns is not None else None,
            trip_to_motor_wall_s=tw, duration_s=(self.clock.now_ns() - self._t_start_ns) / NS_PER_S, wall_s=wall,
            ticks=self._ticks, assessments=list(m.assessments), events=m.events,
            recording=None if self.recorder is None else str(getattr(self.recorder, "path", "")), bus=self.bus.stats(),
            max_abs_accel=self._max_abs_accel, messages=list(self.messages), stop=stop,
            rest_reason=m.rest_reason or (self._forced[3] if self._forced else ""))


def _health_alive(dev) -> bool:
    try:
        return bool(dev.health().connected)
    except Exception:  # noqa: BLE001 - a failing health read means not alive
        return False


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

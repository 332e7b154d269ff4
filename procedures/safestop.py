"""The motor-off sequence: first and alone, and nothing can interrupt it.

When the machine stops the rig (a trip, an abort, a stop signal, the end of the
campaign) the runner hands the motor to :class:`MotorOffSequence` before anything
else of that tick (recording, display and logging come after, each wrapped):

1. the speed loop is opened (it no longer commands the PWM);
2. **STOP** to the controller at once, or, with a plan ramp (``safety.motor_ramp_down_s``,
   at most 2 s), the duty along a straight line to 0 first, one command per tick, then
   STOP. STOP is retried (the driver's retries, then up to ``stop_attempts`` calls);
3. **silence**: once STOP is acknowledged, or given up on, not one frame goes to the
   controller for its heartbeat timeout plus a margin, so its watchdog drops the PWM
   too (the second line, in the controller's firmware, independent of the host);
4. one **read-back** of the controller's status after the silence: the output must
   be off (``output_off``; a controller that says otherwise keeps the rig from SAFE);
5. the tunnel set-point to zero (the runner's ``TunnelStop`` right after, retried).

Every call is wrapped: an exception of a driver is reported and the sequence goes
on with the next step. The :class:`StopTimeline` keeps the times reported to the
operator (CLI, ``RunResult``, recording metadata): trip -> first reduced command ->
zero command (STOP) -> rotor at rest.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Callable

from ..base.clock import NS_PER_S

__all__ = ["StopTimeline", "MotorOffSequence"]


@dataclass
class StopTimeline:
    """When the stop happened, on the run's clock [ns] (None: not (yet))."""

    requested_ns: int | None = None        # the trip (or abort, signal, end of campaign) that stopped the rig
    reason: str = ""
    first_reduced_ns: int | None = None    # first motor command below the running duty (STOP without a ramp)
    zero_ns: int | None = None             # STOP sent (duty 0, output off)
    zero_acked: bool = False               # ... and acknowledged by the controller
    silent_from_ns: int | None = None      # no frame to the controller from then on (its watchdog's turn)
    readback_ns: int | None = None         # the controller's status read back after the silence
    rest_ns: int | None = None             # the rig confirmed at rest (the machine's SAFE or DONE)

    def seconds(self) -> dict:
        """The times relative to the request [s] (None when not reached)."""
        t0 = self.requested_ns

        def rel(t):
            return None if t is None or t0 is None else round((t - t0) / NS_PER_S, 6)

        return {"first_reduced_s": rel(self.first_reduced_ns), "zero_s": rel(self.zero_ns),
                "zero_acked": self.zero_acked, "silent_from_s": rel(self.silent_from_ns),
                "readback_s": rel(self.readback_ns), "rest_s": rel(self.rest_ns)}


class MotorOffSequence:
    """Steps 1-4 of the module docstring for one run.

    Parameters
    ----------
    pwm : SpeedController
    call : callable ``(what, fn, *args) -> (ok, value)``
        The runner's wrapped device call (an exception becomes a reported device error).
    report : callable ``(message, data, level_name)``
        An event for the operator.
    heartbeat_timeout_s : float
        The controller's watchdog timeout; the silence lasts this times 1.25 plus 0.1 s.
    stop_attempts : int
        Calls of ``stop()`` before the controller is given up on (each retries inside the driver).
    """

    def __init__(self, pwm: Any, call: Callable, report: Callable, *, heartbeat_timeout_s: float = 1.0,
                 stop_attempts: int = 4, readback_attempts: int = 5, tick_s: float = 0.02):
        self.pwm = pwm
        self._call = call
        self._report = report
        self.silence_s = 1.25 * float(heartbeat_timeout_s) + 0.1
        self.stop_attempts = int(stop_attempts)
        self.readback_attempts = int(readback_attempts)
        self.ramp_lead_s = float(tick_s)
        self._last_ramp_ns: int | None = None
        self.phase = "running"          # running | ramp | stopping | silent | readback | done
        self.timeline = StopTimeline()
        self.output_off: bool | None = None
        self._ramp_t0 = 0
        self._ramp_s = 0.0
        self._duty0 = 0.0
        self._tries = 0
        self._silent_until = 0

    @property
    def engaged(self) -> bool:
        """The sequence has started: the speed loop must stay open."""
        return self.phase != "running"

    @property
    def talking(self) -> bool:
        """The runner may poll the controller (heartbeats, status): not once STOP was sent (the
        silence, then one read-back, and no frame after it)."""
        return self.phase in ("running", "ramp")

    # -- the machine's commands ----------------------------------------------------------------
    def motor_off(self, now: int, reason: str, ramp_s: float, duty_now: float) -> None:
        """``MotorOff``: STOP at once (``ramp_s`` 0), or start the ramp from ``duty_now``."""
        if self.timeline.requested_ns is None:
            self.timeline.requested_ns, self.timeline.reason = int(now), reason
        if self.phase != "running":
            return
        if ramp_s <= 0 or duty_now <= 0:
            return self._stop(now, reason)
        self.phase = "ramp"
        self._ramp_t0, self._ramp_s, self._duty0 = int(now), float(ramp_s), float(duty_now)
        self._last_ramp_ns = None
        self._ramp_step(now)

    def end_ramp(self, now: int, reason: str) -> None:
        """``StopHeartbeat``: the ramp is over (or skipped by a second signal): STOP, then silence."""
        if self.phase in ("running", "ramp"):
            self._stop(now, reason)

    def emergency(self, now: int, reason: str) -> None:
        """Any other way out (an exception, interpreter exit): STOP now, whatever the phase."""
        if self.timeline.requested_ns is None:
            self.timeline.requested_ns, self.timeline.reason = int(now), reason
        if self.phase in ("running", "ramp"):
            self._stop(now, reason)
        elif self.phase == "stopping":
            self._try_stop(now)

    # -- every tick --------------------------------------------------------------------------------
    def tick(self, now: int) -> None:
        if self.phase == "ramp":
            self._ramp_step(now)
        elif self.phase == "stopping":
            self._try_stop(now)
        elif self.phase == "silent" and now >= self._silent_until:
            self.phase, self._tries = "readback", 0
            self._readback(now)
        elif self.phase == "readback":
            self._readback(now)

    def _ramp_step(self, now: int) -> None:
        """One command per tick of the straight line duty0 -> 0 over the ramp, one tick
        (``ramp_lead_s``) ahead, so the very first command is already a reduced one."""
        if now == self._last_ramp_ns:
            return
        self._last_ramp_ns = now
        frac = 1.0 - ((now - self._ramp_t0) / NS_PER_S + self.ramp_lead_s) / self._ramp_s
        duty = max(self._duty0 * frac, 0.0)
        if duty <= 0.0:
            return                                   # at zero: STOP comes with StopHeartbeat
        ok, _ = self._call("pwm.set_duty", self.pwm.set_duty, duty)
        if ok and self.timeline.first_reduced_ns is None:
            self.timeline.first_reduced_ns = int(now)
        if not ok:
            self._stop(now, "the ramp's duty command failed")

    def _stop(self, now: int, reason: str) -> None:
        self.phase = "stopping"
        self._tries = 0
        if self.timeline.zero_ns is None:
            self.timeline.zero_ns = int(now)
        if self.timeline.first_reduced_ns is None:
            self.timeline.first_reduced_ns = int(now)
        self._try_stop(now)

    def _try_stop(self, now: int) -> None:
        self._tries += 1
        ok, acked = self._call("pwm.stop", self.pwm.stop)
        if ok and acked is not False:
            self.timeline.zero_acked = True
            return self._go_silent(now)
        if self._tries >= self.stop_attempts:
            self._report(f"PWM unreachable: STOP not acknowledged after {self._tries} attempts; no more frames to "
                         f"the speed controller, its heartbeat watchdog drops the PWM within {self.silence_s:.1f} s",
                         {"attempts": self._tries}, "ERROR")
            self._go_silent(now)

    def _go_silent(self, now: int) -> None:
        self.phase = "silent"
        self.timeline.silent_from_ns = int(now)
        self._silent_until = int(now) + int(round(self.silence_s * NS_PER_S))

    def _readback(self, now: int) -> None:
        """After the silence: the output must be off. One fresh status, tried in successive ticks
        (it feeds the watchdog, which no longer matters: the output is off, or the controller is
        beyond the host's reach)."""
        self._tries += 1
        ok, st = self._call("pwm.status", self.pwm.status)
        if not ok or st is None:
            if self._tries < self.readback_attempts:
                return
            self.phase = "done"
            self.output_off = None
            self._report("speed controller not read back after the STOP (unreachable): the rotor and the "
                         "tunnel decide whether the rig is at rest", {}, "WARNING")
            return
        self.phase = "done"
        self.timeline.readback_ns = int(now)
        self.output_off = (not st.enabled) and st.duty_percent <= 0.0
        if not self.output_off:
            self._report(f"speed controller still reports its output on after the STOP (duty {st.duty_percent:.2f} %, "
                         f"enabled {st.enabled}): its output stage may be stuck", {"duty_percent": st.duty_percent},
                         "FATAL")

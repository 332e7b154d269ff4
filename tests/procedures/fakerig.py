"""A small fake rig for the procedure tests: the device Protocols on a toy twin.

Not the digital twin (that is ``whirlrig.drivers.sim``): just enough physics
to make the procedure's logic observable in simulated time, with knobs to
inject every fault an interlock must catch.

* motor: first order, 50 rpm per % duty, tau 0.6 s, heartbeat watchdog 1 s;
* tunnel: first order towards the setpoint (tau 1.5 s) with turbulence;
* pylon: a backward whirl mode (1.74 Hz + 0.06 Hz per m/s above 7 m/s) whose
  damping ratio falls linearly from 1.2 % at 7 m/s to 0 at ``v_crit`` and goes
  negative beyond, and a forward mode (3.6 Hz, 2 %); taps kick both modes,
  turbulence drives them; the response saturates at ``amplitude_limit_rad``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from whirlrig.drivers.api import DeviceHealth, PwmStatus, TachReading, TunnelReading
from whirlrig.procedures.commands import Assessment, ModeEstimate
from whirlrig.base.clock import NS_PER_S, SimClock
from whirlrig.base.errors import DeviceIOError, DeviceTimeout
from whirlrig.base.samples import Sample, SampleBatch

TIP_INERTIA = 0.0173     # kg.m2, thesis_values.yaml note on the flexible pylon


class ToyTwin:
    def __init__(self, clock: SimClock, *, v_crit: float = 11.2, fs_hz: float = 200.0, seed: int = 1,
                 turbulence: float = 1.0, amplitude_limit_rad: float = 0.15):
        self.clock = clock
        self.v_crit = v_crit
        self.dt = 1.0 / fs_hz
        self.dt_ns = int(round(self.dt * NS_PER_S))
        self.rng = np.random.default_rng(seed)
        self.turbulence = turbulence
        self.limit = amplitude_limit_rad
        self.t_ns = clock.now_ns()
        self.rpm = 0.0
        self.duty = 0.0             # applied by the controller
        self.v = 0.0
        self.v_set = 0.0
        self.qb = 0j
        self.qf = 0j
        self.samples: list[tuple[int, float, float]] = []
        self.seq = 0
        self.taps: list[int] = []
        self.extra_accel = 0.0      # fault injection: added to pitch acceleration [rad/s2]
        self.tunnel_runaway_m_s: float | None = None
        clock.on_advance(self._advance)

    # modal properties
    def backward(self, v: float) -> tuple[float, float]:
        f = 1.74 + 0.06 * (v - 7.0)
        z = 0.012 * (self.v_crit - v) / (self.v_crit - 7.0)
        return f, z

    def forward(self, v: float) -> tuple[float, float]:
        return 3.6, 0.02

    def tap(self, impulse_N_m_s: float = 0.004, axis: str = "both") -> None:
        self.taps.append(self.clock.now_ns())
        dv = impulse_N_m_s / TIP_INERTIA           # rad/s
        fb, _ = self.backward(self.v)
        ff, _ = self.forward(self.v)
        self.qb += 0.5 * dv / (2 * math.pi * fb) * (-1j)          # half the kick in each whirl mode
        self.qf += 0.5 * dv / (2 * math.pi * ff) * (-1j)

    def _advance(self, now_ns: int) -> None:
        while self.t_ns + self.dt_ns <= now_ns:
            self.t_ns += self.dt_ns
            self._step()

    def _step(self) -> None:
        dt = self.dt
        self.rpm += (50.0 * self.duty - self.rpm) * dt / 0.6
        target = self.v_set if self.tunnel_runaway_m_s is None else self.tunnel_runaway_m_s
        self.v += (target - self.v) * dt / 1.5 + 0.01 * self.turbulence * math.sqrt(dt) * self.rng.standard_normal()
        self.v = max(self.v, 0.0)
        spinning = self.rpm > 500
        for which in ("b", "f"):
            f, z = (self.backward(self.v) if which == "b" else self.forward(self.v)) if spinning else (5.2, 0.015)
            w = 2 * math.pi * f
            lam = complex(-z * w, w)
            q = self.qb if which == "b" else self.qf
            sigma = 2e-4 * self.turbulence * (self.v / 10.0) ** 2
            q = q * np.exp(lam * dt) + sigma * math.sqrt(dt) * complex(*self.rng.standard_normal(2))
            if abs(q) > self.limit:
                q *= self.limit / abs(q)
            if which == "b":
                self.qb = q
            else:
                self.qf = q
        wb = 2 * math.pi * self.backward(self.v)[0]
        wf = 2 * math.pi * self.forward(self.v)[0]
        # backward: yaw leads pitch by +90 deg (thesis convention for its rotation sense)
        pitch = -(wb ** 2) * self.qb.real - (wf ** 2) * self.qf.real + self.extra_accel
        yaw = (wb ** 2) * self.qb.imag - (wf ** 2) * self.qf.imag
        self.seq += 1
        self.samples.append((self.t_ns, pitch, yaw))


@dataclass
class Faults:
    pwm_fail: bool = False          # every pwm call raises DeviceIOError
    pwm_set_duty_fail: bool = False
    tach_lost: bool = False
    tach_rpm_offset: float = 0.0
    accel_stall: bool = False       # no new frames
    accel_drop_every: int = 0       # drop one sample in N (counter gaps)
    accel_drop_next: int = 0        # drop the next N samples (a burst of lost CAN frames)
    accel_timeout: bool = False     # poll raises DeviceTimeout
    interrupt_at_ns: int | None = None   # accel.poll raises KeyboardInterrupt once at this time


class _Dev:
    name = "device"

    def __init__(self, twin: ToyTwin, faults: Faults):
        self.twin, self.faults = twin, faults
        self.opened = False
        self.calls: list[tuple[int, str, tuple]] = []

    def open(self):
        self.opened = True

    def close(self):
        self.opened = False

    def health(self):
        return DeviceHealth(self.name, connected=self.opened)


class FakePwm(_Dev):
    name = "pwm"
    STATUS_NAMES = ("duty_percent", "enabled", "supply_V", "current_A", "commanded_percent")
    COMMAND_NAMES = ("duty_percent", "enabled", "target_percent")

    def __init__(self, twin, faults, slew_percent_s: float = 100.0, watchdog_s: float = 1.0):
        super().__init__(twin, faults)
        self.target = 0.0
        self.enabled = False
        self.slew = slew_percent_s
        self.watchdog_ns = int(watchdog_s * NS_PER_S)
        self.last_rx = twin.clock.now_ns()
        self.watchdog_tripped = False
        self._t = twin.clock.now_ns()
        self.seq = 0
        self.cmd_seq = 0
        self.commands: list = []           # pwm.command samples since the last poll (as the real driver makes them)
        twin.clock.on_advance(lambda now: self._service())      # the controller runs on its own

    def _command(self):
        self.cmd_seq += 1
        self.commands.append(Sample("pwm.command", self.twin.clock.now_ns(),
                                    (self.target if self.enabled else 0.0, float(self.enabled), self.target),
                                    self.cmd_seq))

    def _rx(self, what, *args):
        now = self.twin.clock.now_ns()
        self.calls.append((now, what, args))
        if self.faults.pwm_fail:
            raise DeviceIOError(self.name, f"{what}: no reply (injected)")
        self.last_rx = now

    def _service(self):
        now = self.twin.clock.now_ns()
        if now - self.last_rx > self.watchdog_ns and not self.watchdog_tripped:
            self.watchdog_tripped = True
        dt = (now - self._t) / NS_PER_S
        self._t = now
        if self.watchdog_tripped or not self.enabled:
            self.twin.duty = 0.0
            return
        step = self.slew * dt
        d = self.twin.duty
        self.twin.duty = min(self.target, d + step) if self.target > d else max(self.target, d - step)

    def set_duty(self, duty):
        self._rx("set_duty", duty)
        if self.faults.pwm_set_duty_fail:
            raise DeviceTimeout(self.name, "set_duty: timeout (injected)")
        self.target = float(duty)
        self._command()

    def enable(self, on):
        self._rx("enable", on)
        self.enabled = bool(on)
        if on:
            self.watchdog_tripped = False
        self._command()

    def heartbeat(self):
        self._rx("heartbeat")

    def stop(self):
        self._rx("stop")
        self.target = 0.0
        self.enabled = False
        self.twin.duty = 0.0
        self._command()

    def status(self):
        self._rx("status")
        self._service()
        return PwmStatus(self.twin.clock.now_ns(), self.twin.duty, self.enabled, 24.0, 1.0,
                         heartbeat_ok=not self.watchdog_tripped)

    def poll(self):
        self._rx("poll")       # the real driver sends its heartbeat from poll()
        self._service()
        self.seq += 1
        out, self.commands = self.commands, []
        return out + [Sample("pwm.status", self.twin.clock.now_ns(),
                             (self.twin.duty, float(self.enabled), 24.0, 1.0, self.target), self.seq)]

    def duty_zero_commanded_at(self) -> int | None:
        """Clock time of the first set_duty(0) or stop() after a non-zero duty."""
        seen_nonzero = False
        for t, what, args in self.calls:
            if what == "set_duty" and args[0] > 0:
                seen_nonzero = True
            elif seen_nonzero and (what == "stop" or (what == "set_duty" and args[0] == 0.0)):
                return t
        return None


class FakeTach(_Dev):
    name = "tach"
    NAMES = ("rotor_speed_rpm",)

    def __init__(self, twin, faults):
        super().__init__(twin, faults)
        self.seq = 0

    def reading(self):
        now = self.twin.clock.now_ns()
        rpm = self.twin.rpm + self.faults.tach_rpm_offset
        if self.faults.tach_lost:
            return TachReading(now, None, "lost")             # a lost signal proves nothing (rpm_bound None)
        if rpm < 100:
            # below its range the fake proves an upper bound, as the real one does after a slowing revolution
            return TachReading(now, None, "lost", rpm_bound=max(rpm, 0.0) + 1.0)
        r = rpm + 0.3 * self.twin.rng.standard_normal()
        return TachReading(now, r, "ok", rpm_bound=r)

    def poll(self):
        r = self.reading()
        if r.rpm is None:
            return []
        self.seq += 1
        return [SampleBatch("tach.rpm", np.array([r.t_ns]), np.array([[r.rpm]]), np.array([self.seq]), self.NAMES)]


class FakeAccel(_Dev):
    name = "accel"
    NAMES = ("pitch_acc_rad_s2", "yaw_acc_rad_s2")

    def __init__(self, twin, faults):
        super().__init__(twin, faults)
        self.k = 0

    def channels(self):
        return self.NAMES

    def poll(self):
        f = self.faults
        if f.interrupt_at_ns is not None and self.twin.clock.now_ns() >= f.interrupt_at_ns:
            f.interrupt_at_ns = None
            raise KeyboardInterrupt
        if f.accel_timeout:
            raise DeviceTimeout(self.name, "no CAN frame for 0.2 s (injected)")
        if f.accel_stall:
            self.twin.samples.clear()
            return []
        s = self.twin.samples
        self.twin.samples = []
        if not s:
            return []
        a = np.array(s)
        seq = np.arange(self.k, self.k + len(a))
        self.k += len(a)
        if f.accel_drop_every:
            keep = (seq % f.accel_drop_every) != 0
            a, seq = a[keep], seq[keep]
        if f.accel_drop_next and len(a) > 1:
            n = min(f.accel_drop_next, len(a) - 1)      # keep the last one, so the gap shows at once
            f.accel_drop_next -= n
            a, seq = a[n:], seq[n:]
        return [SampleBatch("accel", a[:, 0].astype(np.int64), a[:, 1:3], seq, self.NAMES)]


class FakeTunnel(_Dev):
    name = "tunnel"
    NAMES = ("speed_m_s", "setpoint_m_s", "dp_Pa", "density_kg_m3")

    def __init__(self, twin, faults):
        super().__init__(twin, faults)
        self.seq = 0

    def set_speed(self, v):
        self.calls.append((self.twin.clock.now_ns(), "set_speed", (v,)))
        self.twin.v_set = float(v)

    def reading(self):
        return TunnelReading(self.twin.clock.now_ns(), self.twin.v, self.twin.v_set)

    def minimum_speed_m_s(self):
        return 0.0

    def poll(self):
        self.seq += 1
        v = self.twin.v
        return [Sample("tunnel", self.twin.clock.now_ns(), (v, self.twin.v_set, 0.5 * 1.225 * v * v, 1.225), self.seq)]


@dataclass
class FakeRig:
    clock: SimClock
    twin: ToyTwin
    faults: Faults
    pwm: FakePwm
    tach: FakeTach
    accel: FakeAccel
    tunnel: FakeTunnel


def make_rig(seed: int = 1, v_crit: float = 11.2, **twin_kw) -> FakeRig:
    clock = SimClock()
    twin = ToyTwin(clock, v_crit=v_crit, seed=seed, **twin_kw)
    faults = Faults()
    return FakeRig(clock, twin, faults, FakePwm(twin, faults), FakeTach(twin, faults), FakeAccel(twin, faults),
                   FakeTunnel(twin, faults))


class FakeSpeedLoop:
    """PI with feed-forward (50 rpm per %) commanding the PWM itself (as RotorSpeedControl does)."""

    def __init__(self, pwm, tach, clock, kp: float = 0.01, ki: float = 0.02):
        self.pwm, self.tach, self.clock = pwm, tach, clock
        self.kp, self.ki = kp, ki
        self.target = 0.0
        self.i = 0.0
        self.t = None
        self.state = "idle"
        self.duty_percent = 0.0

    def start(self, rpm):
        self.target = float(rpm)
        self.i = 0.0
        self.t = None
        self.pwm.enable(True)
        self.state = "running"

    def update(self):
        t_ns = self.clock.now_ns()
        rpm = self.tach.reading().rpm
        dt = 0.0 if self.t is None else (t_ns - self.t) / NS_PER_S
        self.t = t_ns
        ff = self.target / 50.0
        if rpm is None:
            u = min(ff, 20.0)            # no reading while starting: open loop, gently
        else:
            e = self.target - rpm
            self.i = min(max(self.i + e * dt, -500.0), 500.0)
            u = min(max(ff + self.kp * e + self.ki * self.i, 0.0), 100.0)
        self.pwm.set_duty(u)
        self.duty_percent = u
        return self


class TruthAssessor:
    """Reports the toy twin's true modes at the measured speed (std 0.1 %), and V_crit from a line fit."""

    def __init__(self, twin: ToyTwin, damping_std: float = 0.001):
        self.twin = twin
        self.std = damping_std
        self.history: list = []
        self.requests: list = []

    def __call__(self, req, buffer, prediction):
        self.requests.append(req)
        t, v = buffer.window("tunnel", req.t0_ns, req.t1_ns)
        vm = float(np.mean(v[:, 0])) if t.size else req.v_set_m_s
        fb, zb = self.twin.backward(vm)
        ff, zf = self.twin.forward(vm)
        pb = prediction.mode("backward").at(vm) if prediction is not None and prediction.mode("backward") else (None, None)
        modes = (ModeEstimate("backward", fb, zb, 0.005, self.std, *pb), ModeEstimate("forward", ff, zf, 0.01, self.std))
        self.history.append((vm, zb))
        vc = None
        if len(self.history) >= 2:
            x, y = np.array(self.history).T
            k, c = np.polyfit(x, y, 1)
            vc = float(-c / k) if k < 0 else None
        return Assessment(req.request_id, req.step_index, vm, self.twin.rpm, req.t0_ns, req.t1_ns, modes,
                          vc, None if vc is None else (vc - 0.3, vc + 0.3))


def fake_prediction(v_crit: float = 11.4):
    from whirlrig.procedures.commands import PredictedMode, PredictionSummary

    v = np.linspace(6.0, 14.0, 81)
    zb = 0.012 * (v_crit - v) / (v_crit - 7.0)
    return PredictionSummary(2000.0, v_crit, "backward",
                             (PredictedMode("backward", v, 1.74 + 0.06 * (v - 7.0), zb),
                              PredictedMode("forward", v, np.full_like(v, 3.6), np.full_like(v, 0.02))), "fake")

"""An ideal world for machine-only tests: observations that follow the machine's commands.

No devices, no threads, no sleeps: ``drive(machine, world, until_s)`` ticks the
machine every ``dt`` of simulated time, applies its commands to the world and
builds the next observations from it.
"""

from __future__ import annotations

from dataclasses import replace

from fakerig import fake_prediction

from whirlrig.procedures.commands import (Assessment, ComputePrediction, Excite, Finish, ModeEstimate, ModelUpdate,
                                          MotorOff, Observations, Prompt, RequestAssessment, SetRotorSpeed,
                                          SetTunnelSpeed, StopHeartbeat, TunnelStop, UpdateModel)
from whirlrig.procedures.plan import load_plan, plan_from_dict, plan_path
from whirlrig.base.clock import NS_PER_S

SMALL = ["ground_test.enabled=false", "tunnel.step_rule.enabled=false", "tunnel.steps.range.start_m_s=9.0", "tunnel.steps.range.stop_m_s=10.0", "acquisition.dwell_s=4",
         "tunnel.settle_time_s=1", "rotor.settle_time_s=1", "safety.motor_ramp_down_s=0.5"]


def small_plan(*extra: str):
    """The demonstrator plan cut to 3 steps (9, 9.5, 10 m/s) with short windows, without its ground test
    and its step rule (the scenarios of the machine tests are on the planned steps)."""
    return load_plan("demonstrator", SMALL + list(extra))


def campaign_plan(sections: dict, *extra: str):
    """:func:`small_plan` with whole plan sections added or replaced (``ground_test``, ``hold_points``,
    ``checklist``, ``tunnel.step_rule`` as ``{"tunnel": {"step_rule": ...}}`` merged one level deep)."""
    import yaml

    d = yaml.safe_load(plan_path("demonstrator").read_text())
    for k, v in sections.items():
        if isinstance(v, dict) and isinstance(d.get(k), dict):
            d[k] = {**d[k], **v}
        else:
            d[k] = v
    given = (set(sections) - {"tunnel"}) | {f"tunnel.{k}" for k in sections.get("tunnel", {})}
    small = [o for o in SMALL if not any(o.startswith(g + ".") for g in given)]
    return plan_from_dict(d, "demonstrator (test)", small + list(extra))


class World:
    """Rotor and tunnel reach their setpoints ``lag_s`` after the command; data always fresh."""

    def __init__(self, plan, *, lag_s: float = 0.5, zeta=lambda v: 0.01, zeta_std: float = 0.0005,
                 v_crit_extrapolated=None, prediction=None, assess_delay_ticks: int = 1,
                 updated_prediction=None, update_error: str = "", modes=None, warnings=lambda v: (),
                 oscillations=lambda v, window_s: ()):
        self.plan = plan
        self.lag_ns = int(lag_s * NS_PER_S)
        self.zeta = zeta
        self.zeta_std = zeta_std
        self.v_crit_extrapolated = v_crit_extrapolated
        self.prediction_obj = prediction if prediction is not None else fake_prediction()
        self.assess_delay = assess_delay_ticks
        self.updated_prediction = updated_prediction          # the ground test's answer (None: no answer)
        self.update_error = update_error
        self.modes = modes                                      # modes(v, rpm, phase) -> ModeEstimate tuple
        self.warnings = warnings                                # warnings(v) -> the identification's warnings
        self.oscillations = oscillations                        # (v, window s) -> Oscillation.to_dict records
        self.model_update = None
        self.update_requests: list = []
        self.rpm_target = 0.0
        self.rpm_since = 0
        self.rpm_from = 0.0
        self.v_target = 0.0
        self.v_since = 0
        self.v_from = 0.0
        self.duty = 0.0
        self.prediction = None
        self.pending = []             # (ready_tick, Assessment)
        self.assessment = None
        self.operator: list[tuple[float, str]] = []
        self.interrupt_at_s = None
        self.overrides: dict = {}      # Observations fields forced from a time on: {field: (t_s, value)}
        self.commands: list[tuple[int, object]] = []
        self.tick_count = 0
        self.recording_open = True
        self.last_ns = None

    def _ramp(self, frm, to, since, now):
        return to if now - since >= self.lag_ns else frm

    def apply(self, now, cmds):
        for c in cmds:
            self.commands.append((now, c))
            if isinstance(c, SetRotorSpeed):
                self.rpm_from, self.rpm_target, self.rpm_since = self.rpm(now), c.rpm, now
                self.duty = 40.0
            elif isinstance(c, MotorOff):
                self.rpm_from, self.rpm_target, self.rpm_since = self.rpm(now), 0.0, now
                self.duty = 0.0
            elif isinstance(c, SetTunnelSpeed):
                self.v_from, self.v_target, self.v_since = self.v(now), c.v_m_s, now
            elif isinstance(c, TunnelStop):
                self.v_from, self.v_target, self.v_since = self.v(now), 0.0, now
            elif isinstance(c, ComputePrediction):
                self.prediction = self.prediction_obj
            elif isinstance(c, RequestAssessment):
                v = self.v(now)
                vc = self.v_crit_extrapolated
                modes = (self.modes(v, self.rpm(now), c.phase) if self.modes is not None else
                         (ModeEstimate("backward", 1.9, self.zeta(v), 0.01, self.zeta_std),
                          ModeEstimate("forward", 3.6, 0.02, 0.01, self.zeta_std)))
                vc = vc(v) if callable(vc) else vc
                a = Assessment(c.request_id, c.step_index, v, self.rpm(now), c.t0_ns, c.t1_ns, modes, vc,
                               None if vc is None else (vc - 0.3, vc + 0.3), phase=c.phase,
                               warnings=tuple(self.warnings(v)),
                               oscillations=tuple(self.oscillations(v, (c.t1_ns - c.t0_ns) / NS_PER_S)))
                self.pending.append((self.tick_count + self.assess_delay, a))
            elif isinstance(c, UpdateModel):
                self.update_requests.append(c)
                if self.updated_prediction is not None or self.update_error:
                    self.model_update = ModelUpdate(c.request_id, self.prediction, self.updated_prediction,
                                                    reason="test: the ground test moved the model",
                                                    error=self.update_error)

    def rpm(self, now):
        return self._ramp(self.rpm_from, self.rpm_target, self.rpm_since, now)

    def v(self, now):
        return self._ramp(self.v_from, self.v_target, self.v_since, now)

    def obs(self, now) -> Observations:
        self.tick_count += 1
        self.last_ns = now
        for ready, a in list(self.pending):
            if self.tick_count >= ready:
                self.assessment = a
                self.pending.remove((ready, a))
        t_s = now / NS_PER_S
        words = tuple(w for t, w in self.operator if t <= t_s)
        self.operator = [(t, w) for t, w in self.operator if t > t_s]
        rpm = self.rpm(now)
        o = Observations(
            rpm=rpm if rpm >= 100 else None, tach_state="ok" if rpm >= 100 else "lost", tach_last_ns=now,
            rpm_bound=rpm,                                       # an ideal tachometer proves the true speed
            duty_percent=self.duty, pwm_enabled=self.duty > 0, tunnel_speed_m_s=self.v(now),
            tunnel_setpoint_m_s=self.v_target, accel_rms=0.2, accel_peak=0.6, accel_last_ns=now,
            devices_alive={"pwm": True, "tach": True, "accel": True, "tunnel": True},
            recording_open=self.recording_open, prediction=self.prediction, assessment=self.assessment,
            model_update=self.model_update,
            operator=words, interrupted=self.interrupt_at_s is not None and t_s >= self.interrupt_at_s)
        forced = {k: v for k, (t0, v) in self.overrides.items() if t_s >= t0}
        return replace(o, **forced) if forced else o


def drive(machine, world, until_s: float = 600.0, dt: float = 0.02, stop=None):
    """Tick until the machine finishes (or ``until_s``, or ``stop(machine)``); return [(t_ns, commands)]."""
    out = []
    step = int(round(dt * NS_PER_S))
    now = 0 if world.last_ns is None else world.last_ns + step      # carry on where the last drive stopped
    while now <= until_s * NS_PER_S:
        cmds = machine.tick(now, world.obs(now))
        world.apply(now, cmds)
        if cmds:
            out.append((now, cmds))
        if machine.finished or (stop is not None and stop(machine)):
            break
        now += step
    return out


def transitions(machine) -> list[tuple[str, str]]:
    return [(e.data["from"], e.data["to"]) for e in machine.events if e.kind.value == "transition"]


__all__ = ["World", "drive", "transitions", "small_plan", "campaign_plan", "SMALL", "Finish", "StopHeartbeat", "Excite", "Prompt"]

"""The settle band on the pitot's mean reading (plan key ``tunnel.settle_average_s``).

The pitot reads the turbulence u' with the mean speed. At 4 times Table 5.1's intensity (0.6 %) that
is 0.07 m/s rms at 12 m/s, and the latest reading left the demonstrator's 0.15 m/s band often enough
that ``whirl run`` on the twin timed out settling at 11.8 m/s. The demonstrator plan judges the band
on the mean over 1 s; these scenarios inject the noise, a real excursion and a lost reading.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
from world import World, drive, small_plan

from whirlrig.base.clock import NS_PER_S
from whirlrig.procedures.machine import ProcedureMachine, State
from whirlrig.procedures.plan import load_plan

S = State
RMS_M_S = 0.07                   # u' at 12 m/s and 0.6 % intensity


class TurbulentWorld(World):
    """The pitot reading with white turbulence on it (and optional changes of the mean speed)."""

    def __init__(self, plan, *, rms=RMS_M_S, seed=3, **kw):
        super().__init__(plan, **kw)
        self.rng = np.random.default_rng(seed)
        self.rms = rms
        self.offset = lambda t_s: 0.0       # a change of the true mean speed [m/s] at time t_s
        self.lost = lambda t_s: False

    def obs(self, now):
        o = super().obs(now)
        t_s = now / NS_PER_S
        if o.tunnel_speed_m_s is None or self.v_target <= 0:
            return o
        v = None if self.lost(t_s) else o.tunnel_speed_m_s + self.offset(t_s) + self.rms * self.rng.standard_normal()
        return replace(o, tunnel_speed_m_s=v)


def _settle_entry(m):
    return next(e.t_ns for e in m.events if "-> SETTLE" in e.message and "tunnel at" in e.message) / NS_PER_S


def _excite_entry(m):
    return next(e.t_ns for e in m.events if "SETTLE -> EXCITE" in e.message) / NS_PER_S


def test_the_demonstrator_plan_judges_the_band_on_a_one_second_mean():
    assert load_plan("demonstrator").tunnel_settle_average_s == 1.0


def test_on_the_latest_reading_a_turbulent_pitot_never_settles_and_the_run_stops_safe():
    plan = small_plan("tunnel.settle_time_s=5", "tunnel.settle_timeout_s=40", "tunnel.settle_average_s=0")
    m = ProcedureMachine(plan)
    drive(m, TurbulentWorld(plan), 200)
    assert m.trip is not None and m.trip.interlock == "settle_timeout"
    assert m.state is S.SAFE


def test_on_the_mean_reading_a_turbulent_pitot_settles_in_the_settle_time():
    plan = small_plan("tunnel.settle_time_s=5", "tunnel.settle_timeout_s=40", "tunnel.settle_average_s=1")
    m = ProcedureMachine(plan)
    drive(m, TurbulentWorld(plan), 600, stop=lambda mm: mm.state is S.EXCITE)
    assert m.trip is None and m.state is S.EXCITE
    # in band from the first mean of 1 s (0.9 s of readings) on, and 5 s in band
    assert _excite_entry(m) - _settle_entry(m) <= 5.0 + 1.0 + 0.05
    assert not any("settle restarted" in e.message for e in m.events)


def _settling():
    """A machine in SETTLE on the mean reading, its turbulent world, and a time 2 s into the settle."""
    plan = small_plan("tunnel.settle_time_s=5", "tunnel.settle_average_s=1")
    m = ProcedureMachine(plan)
    w = TurbulentWorld(plan)
    drive(m, w, 600, stop=lambda mm: mm.state is S.SETTLE)
    return m, w, m._now / NS_PER_S + 2.0


def test_a_real_drop_of_the_mean_speed_restarts_the_settle_on_the_mean_reading():
    m, w, t0 = _settling()
    w.offset = lambda t_s: -0.4 if t0 <= t_s < t0 + 2.0 else 0.0       # the tunnel sags 0.4 m/s for 2 s
    drive(m, w, 600, stop=lambda mm: mm.state is S.EXCITE)
    assert any("settle restarted: tunnel" in e.message for e in m.events)
    # back in band once the 1 s mean has left the sag (at most 1 s after it), then 5 s in band
    assert t0 + 2.0 + 5.0 <= _excite_entry(m) <= t0 + 2.0 + 1.0 + 5.0 + 0.05


def test_after_a_lost_reading_the_mean_needs_a_second_of_readings_again():
    m, w, t0 = _settling()
    w.lost = lambda t_s: t0 <= t_s < t0 + 0.1                            # the pitot silent for 0.1 s
    drive(m, w, 600, stop=lambda mm: mm.state is S.EXCITE)
    assert any("settle restarted: tunnel" in e.message for e in m.events)
    assert t0 + 0.1 + 0.9 + 5.0 - 0.05 <= _excite_entry(m) <= t0 + 0.1 + 1.0 + 5.0 + 0.05

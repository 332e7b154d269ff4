"""The runner's ASSESS handler is a thin adapter of analysis.step.assess_step (issue 12: one step assessment).

Synthetic whirl records (``analysis.simulate``, known damping) go through a WindowBuffer as the bus would
fill it; the Assessor's answer is compared with ``assess_step`` called directly on the same arrays, and its
V_crit with ``assess_identified`` on the steps of its history.
"""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from whirlrig.analysis.extrapolate import StepModes
from whirlrig.analysis.simulate import Forcing, LinearPylon, Lines, Tap, simulate
from whirlrig.analysis.step import assess_identified, assess_step
from whirlrig.base.bus import WindowBuffer
from whirlrig.base.samples import SampleBatch
from whirlrig.procedures import assess as assess_mod
from whirlrig.procedures.assess import ACCEL_KINDS, Assessor, prediction_curves, sim_tap_times
from whirlrig.procedures.commands import PredictedMode, PredictionSummary, RequestAssessment

TAP_S = 1.0
BAND = (0.8, 6.0)
#: the demonstrator's two whirl modes, backward damping falling 0.25 %/(m/s) to zero at 13.4 m/s
SPEEDS, DAMPING = (7.0, 8.0, 9.0), (0.016, 0.0135, 0.011)


def _plan(n=3):
    step = SimpleNamespace(excitation=SimpleNamespace(kind="sim_tap", taps=1, interval_s=15.0))
    return SimpleNamespace(method="auto", band_hz=BAND, steps=[step] * n)


def _prediction() -> PredictionSummary:
    v = np.arange(6.0, 14.01, 0.25)
    return PredictionSummary(2000.0, 14.0, "backward", (
        PredictedMode("backward", v, np.full(v.size, 2.2), 0.02 - 0.0025 * (v - 6.0)),
        PredictedMode("forward", v, np.full(v.size, 3.9), np.full(v.size, 0.03))))


def _window(zb, v_m_s, seed, rpm=2000.0, with_tach=True):
    """A WindowBuffer holding one tapped record, the tunnel at ``v_m_s`` and the tachometer."""
    rec = simulate(LinearPylon.whirl((2.2, zb), (3.9, 0.03)), kind="acceleration", fs_hz=200, duration_s=25,
                   forcing=Forcing(0, "none"), taps=[Tap(TAP_S, (0.004, 0.004))], snr_db=30,
                   lines=Lines(rpm=rpm, orders=((1, 0.3),)), seed=seed)
    t_ns = np.round(rec.t_s * 1e9).astype(np.int64)
    pitch = next(v for k, v in rec.signals.items() if k.startswith("pitch"))
    yaw = next(v for k, v in rec.signals.items() if k.startswith("yaw"))
    buf = WindowBuffer(60.0)
    n = t_ns.size
    buf(SampleBatch("accel", t_ns, np.column_stack([pitch, yaw]), np.arange(n), ("pitch_acc_rad_s2", "yaw_acc_rad_s2")))
    buf(SampleBatch("tunnel", t_ns, np.full((n, 1), v_m_s), np.arange(n), ("speed_m_s",)))
    if with_tach:
        buf(SampleBatch("tach.rpm", t_ns, np.full((n, 1), rpm), np.arange(n), ("rpm",)))
    return buf, int(round(TAP_S * 1e9)), int(t_ns[-1]) + 1


def _request(i, t0, t1, v):
    return RequestAssessment(i + 1, i, v, t0, t1)


def test_the_assessor_answers_what_assess_step_answers_on_the_same_window():
    assessor, pred = Assessor(_plan(), rotation="ccw_from_front"), _prediction()
    buf, t0, t1 = _window(DAMPING[0], SPEEDS[0], seed=10)
    a = assessor(_request(0, t0, t1, SPEEDS[0]), buf, pred)
    t, v = buf.window("accel", t0, t1)
    direct = assess_step(t / 1e9, {"pitch": v[:, 0], "yaw": v[:, 1]}, speed_m_s=SPEEDS[0], rpm=2000.0,
                         prediction=prediction_curves(pred), taps_s=[TAP_S], channel_kinds=ACCEL_KINDS,
                         method="auto", band_hz=BAND, rotation="ccw_from_front")
    assert a.error == "" and [m.name for m in a.modes] == ["backward", "forward"]
    for m in a.modes:
        c = direct.check(m.name)
        assert (m.frequency_hz, m.damping_ratio, m.damping_ratio_std) == (
            c.measured.frequency_hz, c.measured.damping_ratio, c.measured.damping_ratio_std)
        assert (m.predicted_frequency_hz, m.predicted_damping_ratio) == (c.predicted_frequency_hz,
                                                                         c.predicted_damping_ratio)
    assert a.mode("backward").damping_ratio == pytest.approx(DAMPING[0], abs=5e-4)     # the truth, within its std
    assert a.v_crit_extrapolated_m_s is None and a.rpm == 2000.0 and a.v_m_s == SPEEDS[0]


def test_v_crit_is_extrapolated_from_the_steps_of_its_history():
    assessor, pred = Assessor(_plan(), air_density_kg_m3=1.2), _prediction()
    for i, (v, zb) in enumerate(zip(SPEEDS, DAMPING)):
        buf, t0, t1 = _window(zb, v, seed=20 + i)
        a = assessor(_request(i, t0, t1, v), buf, pred)
    steps = [StepModes(h.v_m_s, h.rpm, h.mode("backward"), h.mode("forward")) for h in assessor.history[:2]]
    last = assessor.history[-1]
    ex = assess_identified(None, speed_m_s=0.0, rpm=2000.0, previous=steps + [
        StepModes(last.v_m_s, last.rpm, last.mode("backward"), last.mode("forward"))],
        prediction=prediction_curves(pred), air_density_kg_m3=1.2).extrapolation
    assert a.v_crit_extrapolated_m_s == pytest.approx(ex.v_crit_m_s, rel=1e-12)
    assert a.v_crit_interval_m_s == pytest.approx(tuple(ex.interval_m_s), rel=1e-12)
    assert a.v_crit_interval_m_s[0] < 13.4 < a.v_crit_interval_m_s[1]
    assessor.history.clear()              # the runner's ground-test copy starts with an empty history
    buf, t0, t1 = _window(DAMPING[2], SPEEDS[2], seed=30)
    assert assessor(_request(2, t0, t1, SPEEDS[2]), buf, pred).v_crit_extrapolated_m_s is None


def test_a_failed_extrapolation_keeps_the_steps_modes(monkeypatch):
    def broken(*args, **kwargs):
        raise ValueError("singular fit")

    monkeypatch.setattr(assess_mod, "assess_identified", broken)
    buf, t0, t1 = _window(DAMPING[0], SPEEDS[0], seed=10)
    a = Assessor(_plan())(_request(0, t0, t1, SPEEDS[0]), buf, _prediction())
    assert a.mode("backward") is not None and a.error == "extrapolation failed: singular fit"
    assert a.v_crit_extrapolated_m_s is None


def test_a_window_without_rotor_speed_or_samples_is_an_error_not_an_exception():
    assessor = Assessor(_plan())
    buf, t0, t1 = _window(DAMPING[0], SPEEDS[0], seed=10, with_tach=False)
    a = assessor(_request(0, t0, t1, SPEEDS[0]), buf, None)
    assert a.modes == () and a.error == "no rotor speed measured in the window (tachometer)"
    b = assessor(_request(1, t0, t0 + 10_000_000, SPEEDS[0]), buf, None)
    assert b.modes == () and b.error == "only 2 samples in the window"
    c = assessor(_request(2, t0, t1, SPEEDS[0]), WindowBuffer(1.0), None)
    assert c.modes == () and "no accelerometer channel" in c.error and c.v_m_s == SPEEDS[0]
    assert len(assessor.history) == 3


def test_sim_tap_times_come_from_the_plans_step():
    plan = SimpleNamespace(steps=[SimpleNamespace(excitation=SimpleNamespace(kind="sim_tap", taps=3, interval_s=10.0)),
                                  SimpleNamespace(excitation=SimpleNamespace(kind="operator_tap", taps=1, interval_s=15.0))])
    assert sim_tap_times(plan, 0, 100.0) == [100.0, 110.0, 120.0]
    assert sim_tap_times(plan, 1, 100.0) is None and sim_tap_times(plan, 2, 100.0) is None
    assert sim_tap_times(SimpleNamespace(method="auto"), 0, 100.0) is None      # a plan without steps

"""Sustained oscillations at a whirl mode (issue 10): a limit cycle is a stationary line, which the line
test removes; it must be reported where a whirl mode is predicted, never dropped silently."""

from __future__ import annotations

import numpy as np
import pytest

from whirlrig.analysis.identify import identify
from whirlrig.analysis.oscillation import MAX_RELATIVE_OFFSET, sustained_oscillations
from whirlrig.analysis.simulate import Forcing, LinearPylon, simulate

PRED = [dict(frequency_hz=2.1, damping_ratio=0.004, whirl="backward"),
        dict(frequency_hz=3.9, damping_ratio=0.03, whirl="forward")]


@pytest.fixture(scope="module")
def with_lines():
    """Ambient response of a backward (2.0 Hz, 1.5 %) and a forward (3.8 Hz, 2 %) mode, 120 s at 200 Hz,
    plus a backward-whirling line at 2.2 Hz (yaw = sin when pitch = cos: Delta = +90 deg, backward
    for the ccw rotor) and a planar one at 5.0 Hz (in phase), each 3x the response RMS."""
    rec = simulate(LinearPylon.whirl((2.0, 0.015), (3.8, 0.02)), duration_s=120.0, forcing=Forcing(psd=1.0), seed=7)
    t = rec.t_s
    p, y = (np.asarray(rec.signals[k], float) for k in ("pitch_rad", "yaw_rad"))
    a = 3.0 * np.sqrt(2.0) * np.array([p.std(), y.std()])
    w1, w2 = 2 * np.pi * 2.2, 2 * np.pi * 5.0
    sig = {"pitch_rad": p + a[0] * (np.cos(w1 * t) + np.cos(w2 * t)),
           "yaw_rad": y + a[1] * (np.sin(w1 * t) + np.cos(w2 * t))}
    return t, sig


def test_a_backward_whirling_line_at_the_backward_mode_is_reported_with_a_warning(with_lines):
    t, sig = with_lines
    res = identify(t, sig, band_hz=(1.0, 6.0), prediction=PRED)
    osc = [o for o in res.oscillations if abs(o.frequency_hz - 2.2) < 0.01]
    assert len(osc) == 1 and osc[0].whirl == "backward" and osc[0].near_mode == "backward"
    assert osc[0].predicted_frequency_hz == 2.1 and 80 < osc[0].whirl_phase_deg < 100
    assert not any(abs(o.frequency_hz - 5.0) < 0.05 for o in res.oscillations)      # planar: no whirl
    assert any(w.startswith("sustained backward-whirl oscillation at 2.200 Hz") and "backward mode is predicted "
               "(2.100 Hz)" in w for w in res.warnings)
    assert not any(abs(m.frequency_hz - 2.2) < 0.02 for m in res.modes)             # a line is no mode
    assert res.to_dict()["oscillations"][0]["near_mode"] == "backward"
    # without a prediction: still reported and warned of, with no mode named
    bare = identify(t, sig, band_hz=(1.0, 6.0))
    assert [o.near_mode for o in bare.oscillations if abs(o.frequency_hz - 2.2) < 0.01] == [None]
    assert any(w.startswith("sustained backward-whirl oscillation at 2.200 Hz") for w in bare.warnings)


def test_only_a_line_of_the_same_whirl_within_the_offset_is_at_a_predicted_mode():
    rec = dict(frequency_hz=2.2, is_line=True, power_over_background=40.0, amplitude=[1.0, 1.0],
               phase_deg=[0.0, -90.0])                                           # backward
    chans = ("pitch_rad", "yaw_rad")
    (o,) = sustained_oscillations([rec], chans, "ccw_from_front", PRED)
    assert (o.whirl, o.near_mode) == ("backward", "backward")
    # the other spin sense makes it a forward whirl: not at the backward mode, and 3.9 Hz is too far
    (o,) = sustained_oscillations([rec], chans, "cw_from_front", PRED)
    assert (o.whirl, o.near_mode) == ("forward", None)
    far = dict(rec, frequency_hz=2.1 * (1 + MAX_RELATIVE_OFFSET) + 0.01)
    assert sustained_oscillations([far], chans, "ccw_from_front", PRED)[0].near_mode is None
    # not a line, or the same line tested twice within the resolution: one report at most
    assert sustained_oscillations([dict(rec, is_line=False)], chans, "ccw_from_front", PRED) == ()
    twice = [rec, dict(rec, frequency_hz=2.205, power_over_background=30.0)]
    assert len(sustained_oscillations(twice, chans, "ccw_from_front", PRED, resolution_hz=0.02)) == 1

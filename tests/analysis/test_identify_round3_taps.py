"""Third identification round (issue 10): taps and releases anywhere in a record, its first samples too.

* The rise a tap in the first 0.05 s makes on the envelope and the rise the filters' edge effect
  makes there are one or two decimated samples apart: the samples before the rise decide, against
  the free response fitted on the record and extrapolated back
  (:func:`whirlrig.analysis.decay_detect.head_follows_decay`). A tap: the window starts after it
  (development records DEV2 ``sample_rate`` 2033, tapped 0.064 s in, and DEV3 ``acceleration``
  3003, released 0.035 s in, whose damping was 29-146 times its bound off with the tap inside
  the window). The edge effect: the window stays at the record's start (the calibration's ground
  test, ``tests/rig/test_calibrate_cli.py``, depends on it).
* A pole that is not stable over the window's halves is not a mode: an undamped-looking pole next to
  a stronger mode whose response does not carry over from the first half to the second (a
  turbulence pole 5-12 % off the forward mode of a tap on ambient, DEV3 ``acceleration`` 3014).
* The stabilization diagram on the window's first 4 s: a 5 %-damped forward mode under a growing
  backward one (DEV2 ``low_negative_damping`` 2028) is lost over the 8 s head.
"""

from __future__ import annotations

import numpy as np
import pytest

from whirlrig.analysis.decay_detect import HEAD_MISFIT, SETTLE_S, head_follows_decay
from _near_flutter import identified, misses
from whirlrig.analysis.free_response import half_coherence
from whirlrig.analysis.identify import identify
from whirlrig.analysis.signals import SyntheticMode, free_decay

MODES = (SyntheticMode(2.1, 0.01, "backward"), SyntheticMode(4.3, 0.02, "forward", 0.6))


def test_head_follows_decay_closed_forms():
    rng = np.random.default_rng(1)
    model = rng.standard_normal((2, 3))
    noise = 1e-3 * rng.standard_normal((2, 3))
    assert not head_follows_decay(model + noise, model)[0]                     # on the decay: a release before
    tapped, st = head_follows_decay(noise, model)                               # nothing there yet: a tap
    assert tapped and st["misfit_over_model"] == pytest.approx(1.0, abs=0.01)
    assert not head_follows_decay(model + 2 * model[::-1], model)[0]           # more energy (a mode the fit lacks)
    half = np.sqrt(HEAD_MISFIT) * 0.9 * model                                  # misfit just under the threshold
    assert not head_follows_decay(model - half, model)[0]


@pytest.mark.parametrize("skip", [0, 4, 44, 52])
def test_the_filters_edge_effect_is_no_tap(skip):
    """A release before the first sample (the record cut ``skip`` samples into a free decay): the
    envelope rises within 0.05 s by the filters' edge effect, the samples follow the fitted decay."""
    rec = free_decay(list(MODES), duration_s=40.0, seed=3)
    t = rec.t_s[skip:]
    res = identify(t, {k: np.asarray(v)[skip:] for k, v in rec.signals.items()})
    head = res.diagnostics["early_tap_test"]
    assert head["tapped"] is False and head["misfit_over_model"] < 0.05 * HEAD_MISFIT
    (w,) = res.diagnostics["decay_windows"]
    assert w["start_s"] == pytest.approx(t[0])
    assert [round(m.damping_ratio, 3) for m in res.modes] == [0.01, 0.02]


@pytest.mark.parametrize("tap_s", [0.035, 0.065])
def test_a_tap_in_the_first_samples_starts_the_window_after_it(tap_s):
    rec = free_decay(list(MODES), duration_s=40.0, seed=3, taps_s=(tap_s,))
    res = identify(rec.t_s, rec.signals)
    assert res.diagnostics["early_tap_test"]["tapped"] in (True, None)   # None: nothing fitted from the start
    (w,) = res.diagnostics["decay_windows"]
    assert tap_s < w["start_s"] <= tap_s + SETTLE_S["displacement"] + 0.1
    assert res.excitation == "free_decay"
    for m, true in zip(res.modes, MODES):
        assert abs(m.damping_ratio - true.damping_ratio) < 3 * m.damping_ratio_std + 2e-4


@pytest.mark.parametrize("category, seed", [("sample_rate", 2033), ("acceleration", 3003)])
def test_development_records_tapped_in_their_first_samples_meet_their_targets(category, seed):
    case, res, s = identified(category, seed)
    tap = case.record.taps[0]
    # no early-tap test: the detection's early rise found the tap itself (sample_rate 2033 since the
    # envelope's analytic signal is that of the zero-padded record, decay_detect.envelope)
    assert res.diagnostics.get("early_tap_test", {"tapped": True})["tapped"]
    (w,) = res.diagnostics["decay_windows"]
    assert w["start_s"] >= tap.time_s + tap.duration_s
    assert s.ok, [(m.frequency_hz, m.error, m.tolerance) for m in s.modes]


def test_half_coherence_of_a_free_decay_and_of_a_wandering_response():
    """A damped exponential carries over between the halves (to the noise); a narrow-band response
    whose phase wanders (a random walk of 1 rad/sqrt(s)) at the same pole does not."""
    rng = np.random.default_rng(4)
    t = np.arange(0.0, 40.0, 0.03)
    lam = np.array([complex(-0.1, 2 * np.pi * 2.0)])
    decay = np.real(np.outer([1.0, 1j], np.exp(lam[0] * t))) + 1e-3 * rng.standard_normal((2, t.size))
    assert half_coherence(t, decay, lam, True)[0] < 1e-3
    phase = np.cumsum(rng.standard_normal(t.size)) * np.sqrt(0.03)
    wander = np.real(np.outer([1.0, 1j], np.exp(1j * (2 * np.pi * 2.0 * t + phase))))
    assert half_coherence(t, wander, lam, True)[0] > 0.5


def test_a_turbulence_pole_next_to_the_forward_mode_is_no_mode():
    _, res, s = identified("acceleration", 3014)
    reasons = [r["reason"] for r in res.diagnostics["rejected"] if abs(r["frequency_hz"] - 4.56) < 0.01]
    assert any("carried over" in r for r in reasons)
    assert s.ok and not s.spurious, (s.spurious, [(m.frequency_hz, m.damping_ratio) for m in res.modes])


def test_a_strongly_damped_mode_under_a_growing_one_is_found_on_the_window_head():
    _, res, s = identified("low_negative_damping", 2028)
    assert s.ok and all(m.found for m in s.modes), [(m.frequency_hz, m.damping_ratio) for m in res.modes]

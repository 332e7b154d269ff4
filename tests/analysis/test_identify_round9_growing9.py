"""Ninth identification round, the forward mode beside a growing backward one (DEV9 low_negative_damping).

* the envelope of the event detection is the analytic signal of the zero-padded record: the FFT's
  Hilbert transform is circular, and a mode grown 50-fold by the record's end leaked into its first
  seconds and hid a tap there (9008: tapped at 5.1 s, windowed from 0, the 4.1 % forward mode read
  6.2 % by the subspace method);
* in a growing record's window a decaying pole whose damping the window determines (4 stds) is kept
  from half the detection threshold on a white residual
  (:data:`whirlrig.analysis.free_path.GROWTH_DAMPED_SNR`): the growth sets the record's range and the
  released forward mode reaches statistics of 100-150 only (9035, 9050: lost);
* a mode growing under turbulence is the pair of its pole and its mirror (the conditional mean of its
  stationary part, :mod:`whirlrig.analysis.growth_pair`): the growth alone came out fast (9041:
  -1.041 % for -1.000 %) and what it left made the subspace method's forward mode 2.9 % off in
  frequency (spurious and missed).

Each pinned record failed on main abb887a (DEV9 development records).
"""

import functools

import numpy as np
import pytest

from _near_flutter import identified as _identified
from _near_flutter import misses
from whirlrig.analysis.decay_detect import envelope

identified = functools.lru_cache(maxsize=4)(_identified)


@pytest.mark.parametrize("seed", [
    9008,   # free decay, tap at 5.1 s under a -1 % growth: forward 4.14 % read 6.23 % (3.5 tolerances)
    9035,   # release at 0, 61 s: forward 2.62 % lost (statistic 101 < 200)
    9050,   # release at 0.08 s, 31 s: forward 1.69 % lost (148 < 200)
    9041,   # ambient, 31 s: backward -1.0 % fitted -1.041 %, forward 3.774 Hz read 3.883 Hz (spurious)
])
def test_ninth_round_growing_records_meet_every_target(seed):
    _, res, s = identified("low_negative_damping", seed)
    assert s.ok, misses(s, res)


def test_a_tap_under_a_growing_mode_starts_the_window():
    _, res, _ = identified("low_negative_damping", 9008)
    (w,) = res.diagnostics["decay_windows"]
    assert w["kind"] == "tap" and 5.0 < w["tap_s"] < 5.3


def test_the_growth_under_turbulence_is_fitted_with_its_mirror():
    _, res, _ = identified("low_negative_damping", 9041)
    (g,) = res.diagnostics["mirrored_growth"]
    assert g["used"] and g["rss_over_single"] < 0.9
    assert abs(g["damping_ratio"] + 0.0100) < abs(g["single_damping_ratio"] + 0.0100)


def test_the_envelope_head_is_not_raised_by_a_growing_end():
    fs, T = 33.0, 30.0
    t = np.arange(int(fs * T)) / fs
    rng = np.random.default_rng(3)
    y = 1e-3 * rng.standard_normal((2, t.size))
    grow = np.where(t > 5.0, np.exp(0.15 * (t - 5.0)), 0.0)
    y = y + grow * np.vstack([np.cos(2 * np.pi * 2.5 * t), np.sin(2 * np.pi * 2.5 * t)]) * 2e-3
    env = envelope(y, fs, (0.5, 10.0))
    noise = np.median(envelope(y[:, t < 5.0], fs, (0.5, 10.0)))
    head = (t > 0.25) & (t < 1.5)       # the circular transform put 2-5 times the noise level there
    assert np.mean(env[head]) < 1.5 * noise


def test_an_empty_stabilisation_diagram_still_searches_for_a_damped_mode():
    """DEV8 low_negative_damping 8030 (lead, after the merge): with the -0.5 % growth and its mirror
    subtracted the residual's stabilisation diagram has no column, and the 2.5 % forward mode was lost;
    the likelihood-ratio search for a damped mode runs on an empty diagram too (``ambient._ambient_modes``)."""
    _, res, s = identified("low_negative_damping", 8030)
    assert s.ok, misses(s, res)
    fwd = [m for m in res.modes if m.whirl == "forward"]
    assert len(fwd) == 1 and abs(fwd[0].damping_ratio - 0.0249) < 3 * fwd[0].damping_ratio_std

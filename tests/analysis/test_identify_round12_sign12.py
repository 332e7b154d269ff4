"""Twelfth identification round (sign12): a slightly growing mode read as stable.

The Whittle model of an ambient mode's peak has no growing pole: for a mode near the stability boundary
(``|sigma| T`` about 1) the fitted width is the record's, and a slightly growing mode came back positive
(DEV12 low_negative_damping 12020: the 2.448 Hz backward mode at -0.050 % read +0.178 +- 0.117 %, the
unsafe side). The one-step prediction of the mode's demodulated component
(:func:`whirlrig.analysis.ambient_growth.one_step_damping`) assumes no stationarity; where it finds the mode
growing and the stationary fit is within 2 of its stds of zero, its estimate and std are reported
(:func:`whirlrig.analysis.ambient._signed_near_zero`).

The pinned record fails on main ed8ff0d.
"""

import functools
import math

import numpy as np
import pytest

from _near_flutter import identified as _identified
from _near_flutter import misses
from whirlrig.analysis.ambient_growth import one_step_damping

identified = functools.lru_cache(maxsize=2)(_identified)


@pytest.mark.parametrize("seed, growing", [
    (12020, True),     # 120 s: -0.050 % read +0.178 +- 0.117 % on main (1.19 tolerances), now -0.048 +- 0.066 %
    (12037, False),    # 300 s: -0.047 % read +0.115 +- 0.063 % (1.44 tolerances), now +0.031 +- 0.049 %
])
def test_a_slightly_growing_backward_mode_is_read_within_its_tolerance(seed, growing):
    """DEV12 low_negative_damping ambient records: the backward mode at -0.05 % within its tolerance, the
    truth within 2 of the reported stds; the one-step estimate reported."""
    _, res, s = identified("low_negative_damping", seed)
    assert s.ok, misses(s, res)
    b = next(m for m in s.modes if m.whirl == "backward")
    m = min(res.modes, key=lambda x: abs(x.frequency_hz - b.frequency_hz))
    assert (m.damping_ratio < 0) == growing
    assert abs(m.damping_ratio - b.damping_ratio) <= 2 * m.damping_ratio_std
    assert res.diagnostics.get("one_step_sign")


def _circular_mode(f_hz, zeta, fs_hz, n, seed, noise=0.02):
    """A circular whirl mode driven by white noise: its complex coordinate the exact discrete complex
    first-order process at ``lambda`` (growing for ``zeta < 0``), started from rest; the two channels
    its real and imaginary parts over white measurement noise."""
    rng = np.random.default_rng(seed)
    w = 2 * math.pi * f_hz
    lam = complex(-zeta * w, w * math.sqrt(1 - zeta * zeta))
    a = np.exp(lam / fs_hz)
    e = rng.standard_normal(n) + 1j * rng.standard_normal(n)
    z = np.zeros(n, complex)
    for i in range(1, n):
        z[i] = a * z[i - 1] + e[i]
    y = np.vstack([z.real, z.imag])
    return y + noise * np.std(y) * rng.standard_normal(y.shape), lam


@pytest.mark.parametrize("zeta", [-0.0005, 0.0005, 0.002])
def test_the_one_step_estimate_is_unbiased_on_both_sides_of_zero_with_an_honest_std(zeta):
    """30 realisations of a 2.4 Hz circular mode over 120 s (from rest) at the decimated rate: growing or
    decaying, the mean estimate is within 0.6 of the estimates' scatter of the truth (the least-squares
    rate's small-sample bias, towards decay: +0.03-0.06 % here, about 1 / (w T)), the reported std within
    a factor 1.6 of that scatter, and the growing mode reads growing in most realisations (a stationary
    fit could not return it below zero)."""
    fs = 100 / 3
    est, std = [], []
    for seed in range(30):
        y, lam = _circular_mode(2.4, zeta, fs, int(120 * fs), seed)
        r = one_step_damping(y, fs, lam, (1.0, -1j))
        assert r is not None
        est.append(r[0])
        std.append(r[1])
    est, std = np.array(est), np.array(std)
    scatter = float(np.std(est, ddof=1))
    assert abs(est.mean() - zeta) <= 0.6 * scatter, (est.mean(), scatter)
    assert 1 / 1.6 <= float(np.sqrt(np.mean(std ** 2))) / scatter <= 1.6, (np.sqrt(np.mean(std ** 2)), scatter)
    if zeta < 0:
        assert np.mean(est < 0) >= 0.65


def test_a_tap_in_the_first_second_of_a_growing_record_starts_the_window():
    """DEV12 low_negative_damping 12048: tapped at 0.49 s, the backward mode growing at -0.198 %, the
    envelope above half its peak from the first sample (the zero-phase band-pass spreads the tap back).
    Fitted from the record's start the 1.662 % forward mode read 1.025 +- 0.089 % (-1.7 tolerances); the
    tap placed on the samples, the window starts after it."""
    _, res, s = identified("low_negative_damping", 12048)
    assert s.ok, misses(s, res)
    head = res.diagnostics["early_tap_test"]
    assert head["tapped"] and 0.45 <= head["rise_s"] <= 0.65


@pytest.mark.parametrize("tap_s, placed", [(0.0, False), (0.5, True), (1.2, True)])
def test_the_sample_rise_places_a_tap_not_a_release(tap_s, placed):
    """A 2.1 Hz circular mode at 0.5 % released at ``tap_s`` over white noise 40 dB down, at the decimated
    rate: a release at the first sample rises within ``SAMPLE_RISE_S``, a tap later in the first 2 s is
    placed within a quarter period after it."""
    from whirlrig.analysis.decay_detect import SAMPLE_RISE_S, sample_rise

    fs = 100 / 3
    t = np.arange(int(20 * fs)) / fs
    w = 2 * math.pi * 2.1
    on = t >= tap_s
    z = np.where(on, np.exp((-0.005 * w + 1j * w) * (t - tap_s)), 0)
    rng = np.random.default_rng(1)
    y = np.vstack([z.real, z.imag]) + 0.01 * rng.standard_normal((2, t.size))
    rise = sample_rise(y, fs) / fs
    if placed:
        assert tap_s <= rise <= tap_s + 0.25 / 2.1
    else:
        assert rise < SAMPLE_RISE_S

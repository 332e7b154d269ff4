"""Fifth identification round (issue 10), taps and free decays: no spurious near-zero pole, close modes kept.

Pinned DEV5 development records (each failed on main 77444cc), the boundary a true lightly damped
mode must pass (a 0.1 % mode under a weak tap on turbulence is never dropped by the new tests) and
the detection statistic against the residual at a pole's own frequency
(:func:`whirlrig.analysis.free_response.local_detection`).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from whirlrig.analysis.evaluation import make_case, score
from whirlrig.analysis.free_response import local_detection
from whirlrig.analysis.identify import identify
from whirlrig.analysis.simulate import Forcing, Lines, LinearPylon, Tap, simulate


def _identified(category, seed):
    case = make_case(category, seed)
    res = identify(case.record.t_s, case.record.signals, **case.kwargs)
    return case, res, score(case, res.modes)


@pytest.mark.parametrize("category, seed, pole_hz", [
    ("coloured_forcing", 5007, 3.316),   # tap on ambient: a pole on the turbulence response between the modes
    ("sample_rate", 5015, 3.837),        # tap on ambient: the same beside the forward mode
    ("rotor_lines_drift", 5012, 1.634),  # released 0.2 s in: a line the release transient hid from its test
])
def test_no_spurious_near_zero_pole(category, seed, pole_hz):
    case, res, s = _identified(category, seed)
    assert not any(abs(m.frequency_hz - pole_hz) < 0.02 for m in res.modes), [m.frequency_hz for m in res.modes]
    assert s.ok, (s.spurious, [(m.frequency_hz, m.damping_ratio, m.found, m.error, m.tolerance) for m in s.modes])


def test_close_modes_in_a_free_decay_are_both_kept():
    # 1.830 Hz at 1.79 % beside 1.895 Hz at 0.50 %: 1.97 half-power bandwidths apart, each a free response
    case, res, s = _identified("close_modes", 5014)
    assert s.ok, [(m.frequency_hz, m.damping_ratio, m.found, m.error, m.tolerance) for m in s.modes]
    near = sorted((m for m in res.modes if 1.8 < m.frequency_hz < 1.92), key=lambda m: m.frequency_hz)
    assert len(near) == 2
    for m, z in zip(near, (0.01787, 0.00502)):
        assert abs(m.damping_ratio - z) <= 4 * m.damping_ratio_std, (m.frequency_hz, m.damping_ratio, m.damping_ratio_std)


def _weak_tap_on_turbulence(seed, zeta_b=0.001, ratio=5.0, dur=60.0, fs=200.0):
    """A 2.1 Hz backward mode at ``zeta_b`` and a 3.9 Hz forward one at 3 % under white turbulence,
    tapped at 15 s with ``ratio`` times the ambient RMS (the evaluation set's weakest tap)."""
    sysm = LinearPylon.whirl((2.1, zeta_b), (3.9, 0.03))
    taps = [Tap(15.0, (0.01, 0.004), duration_s=0.01)]
    amb = simulate(sysm, fs_hz=fs, duration_s=dur, forcing=Forcing(psd=1e-6), snr_db=30.0,
                   lines=Lines(rpm=2000.0, orders=((1, 0.3),)), seed=seed)
    tap = simulate(sysm, fs_hz=fs, duration_s=dur, forcing=Forcing(psd=0.0, spectrum="none"), taps=taps,
                   snr_db=200.0, lines=Lines(), seed=0)
    i0 = int(15.0 * fs)
    gain = ratio * math.sqrt(float(np.mean(amb.clean ** 2))) / math.sqrt(float(np.mean(tap.clean[:, i0:i0 + int(5 * fs)] ** 2)))
    return amb.t_s, {k: amb.signals[k] + gain * tap.clean[i] for i, k in enumerate(amb.signals)}, amb.rpm


PREDICTION = ({"frequency_hz": 2.1, "damping_ratio": 0.001, "whirl": "backward"},
              {"frequency_hz": 3.9, "damping_ratio": 0.03, "whirl": "forward"})


@pytest.mark.parametrize("seed", [2, 4, 8])
def test_a_true_lightly_damped_mode_is_never_dropped(seed):
    # the boundary: a 0.1 % backward mode under the weakest tap of the set on white turbulence, as the
    # campaign identifies it (with its prediction); seed 2 also holds a 0.41 % pole on the turbulence at
    # 2.06 Hz that main reported and the detection against the residual drops (statistic 66)
    t, sig, rpm = _weak_tap_on_turbulence(seed)
    res = identify(t, sig, rpm=rpm, prediction=PREDICTION)
    near = [m for m in res.modes if abs(m.frequency_hz - 2.1) < 0.06]
    assert len(near) == 1, [(m.frequency_hz, m.damping_ratio) for m in near]
    m = near[0]
    assert abs(m.damping_ratio - 0.001) <= 4 * m.damping_ratio_std, (m.damping_ratio, m.damping_ratio_std)
    assert not any("residual at its frequency" in r["reason"] and abs(r["frequency_hz"] - 2.1) < 0.01
                   for r in res.diagnostics.get("rejected", []))


def test_local_detection_is_the_white_statistic_on_white_noise_and_small_on_a_noise_pole():
    fs, n = 25.0, 1500
    t = np.arange(n) / fs
    rng = np.random.default_rng(1)
    sigma = 0.01
    lam = np.array([complex(-0.05, 2 * np.pi * 2.0), complex(-0.01, 2 * np.pi * 3.0)])
    amps = np.array([[1.0, -1.0j], [0.0, 0.0]])
    y = np.real(amps.T @ np.exp(np.outer(lam, t))) + sigma * rng.standard_normal((2, n))
    # the first pole: its energy over the white floor; the second (no response there): noise, near zero
    a_noise = np.array([[0.3 * sigma, 0.3j * sigma]])
    stat = local_detection(t, y, lam, np.vstack([amps[:1], a_noise]), np.full(2, sigma ** 2))
    energy = float(np.sum(np.real(amps[0][:, None] * np.exp(lam[0] * t)[None, :]) ** 2)) / sigma ** 2
    assert 0.6 * energy <= stat[0] <= energy    # the white floor, or the residual's scatter just above it
    assert stat[1] < 200

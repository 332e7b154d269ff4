"""Eleventh identification round (forward11): a reported ambient mode's Whittle fit finished.

The Fisher scoring of :func:`whirlrig.analysis.whittle.fit_ambient_mode` stops short on a strongly
damped mode's broad peak (a step that takes a parameter across its bound is halved ten times, then the
fit is called converged), 2-5 % off in frequency and 1-2 % in damping from the likelihood's maximum on
the same bins. :mod:`whirlrig.analysis.stalled_fit` finishes the fits of the modes the pipeline reports
by projected Fisher scoring in the peak's own scales, the background held positive at both ends of the
window; which modes are reported is not touched.

Each pinned record fails on main ec12c6f (DEV11 development records).
"""

import functools
import math

import numpy as np
import pytest

from _near_flutter import identified as _identified
from _near_flutter import misses
from whirlrig.analysis.stalled_fit import bounded_fit
from whirlrig.analysis.whittle import fit_ambient_mode

identified = functools.lru_cache(maxsize=2)(_identified)


@pytest.mark.parametrize("category, seed", [
    ("low_negative_damping", 11073),   # forward 3.836 Hz 4.18 % read 3.980 Hz 6.90 % (lost + spurious)
    ("record_length", 11083),          # forward 3.936 Hz 5.44 % read 3.816 Hz 5.21 % over 117 s (lost + spurious)
    ("record_length", 11060),          # forward 4.505 Hz 2.58 % read at 3.33 %, 1.3 tolerances off (530 s)
])
def test_eleventh_round_finished_forward_fits_meet_every_target(category, seed):
    _, res, s = identified(category, seed)
    assert s.ok, misses(s, res)
    assert res.diagnostics.get("stalled_fits"), "the forward mode's fit was finished"


def _ambient_ar2(f_hz, zeta, fs_hz, n, noise, seed):
    """One channel of a mode driven by white noise (its exact discrete AR(2)) over white measurement noise."""
    rng = np.random.default_rng(seed)
    w = 2 * math.pi * f_hz
    lam = complex(-zeta * w, w * math.sqrt(1 - zeta * zeta))
    r = np.exp(lam / fs_hz)
    a1, a2 = 2 * r.real, -abs(r) ** 2
    e = rng.standard_normal(n + 500)
    x = np.zeros(n + 500)
    for i in range(2, n + 500):
        x[i] = a1 * x[i - 1] + a2 * x[i - 2] + e[i]
    return x[500:] + noise * rng.standard_normal(n)


@pytest.mark.parametrize("seed", range(5))
def test_the_bounded_fit_reaches_the_likelihood_maximum_of_a_broad_peak(seed):
    """A 4.5 %-damped 3.8 Hz mode over 120 s at the decimated rate, started at 4.0 Hz 3 % as a subspace
    pole often is: the bounded fit on the scoring's bins is within 3 of its stds of the truth, as likely
    as the scoring's fit where that one found the maximum (less by at most a unit: its background is held
    positive at the window's ends, the scoring's only at the centre; seed 0) and far more likely where
    the scoring stalled (seed 3: stopped at 4.04 Hz 9.1 %, 44 below in log-likelihood)."""
    fs = 100 / 3
    y = _ambient_ar2(3.8, 0.045, fs, 4000, 3.0, seed)[None]
    w = 2 * math.pi * 4.0
    fit = fit_ambient_mode(y, fs, complex(-0.03 * w, w), [1.0])
    b = bounded_fit(y, fs, fit.lam, [1.0], [], fit.centre)
    assert b.nll <= fit.nll + 1.0
    if seed == 3:
        assert fit.nll - b.nll > 40
    assert abs(b.lam.imag / (2 * math.pi) - 3.8) < 3 * b.frequency_std_hz
    assert abs(-b.lam.real / abs(b.lam) - 0.045) < 3 * b.damping_ratio_std

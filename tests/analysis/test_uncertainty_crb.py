"""Cramer-Rao bound of damped sinusoids: closed-form limit, Monte-Carlo efficiency of the fit."""

import math

import numpy as np
import pytest

from whirlrig.analysis.refine import fit_damped_sinusoids
from whirlrig.analysis.uncertainty import crb_damped_sinusoids, modal_std_from_covariance, multi_window_std


def test_crb_of_an_undamped_sinusoid_matches_the_classical_bound():
    """Kay (1993), eq. 3.41: var(omega) >= 24 s^2 / (A^2 N (N^2 - 1)) rad^2/sample^2."""
    fs, N, A, s = 100.0, 2000, 1.3, 0.2
    t = np.arange(N) / fs
    lam = complex(-1e-9, 2 * np.pi * 7.3)
    crb = crb_damped_sinusoids(t, [lam], np.array([[A * np.exp(0.4j)]]), s)
    var_w = 24 * s**2 / (A**2 * N * (N**2 - 1)) * fs**2
    assert crb[0].frequency_std_hz == pytest.approx(math.sqrt(var_w) / (2 * np.pi), rel=0.02)


def test_least_squares_fit_reaches_the_crb_monte_carlo():
    fs, N = 25.0, 600
    t = np.arange(N) / fs
    lams = [complex(-0.15, 2 * np.pi * 1.8), complex(-0.5, 2 * np.pi * 3.4)]
    amps = np.array([[1.0, -1.0j], [0.6j, 0.6]])
    s = 0.05
    crb = crb_damped_sinusoids(t, lams, amps, s)
    rng = np.random.default_rng(3)
    est = []
    clean = sum(np.real(np.outer(amps[k], np.exp(lams[k] * t))) for k in range(2)) + np.array([[0.3], [-0.2]])
    for _ in range(150):
        y = clean + s * rng.standard_normal(clean.shape)
        start = [l * (1 + 0.01 * rng.standard_normal()) for l in lams]
        fit = fit_damped_sinusoids(t, y, start, band_hz=(0.5, 10.0))
        est.append([-l.real / abs(l) for l in fit.lambdas] + [l.imag / (2 * np.pi) for l in fit.lambdas])
    est = np.array(est)
    for k in range(2):
        zr = est[:, k].std(ddof=1) / crb[k].damping_ratio_std
        fr = est[:, 2 + k].std(ddof=1) / crb[k].frequency_std_hz
        assert 0.8 < zr < 1.25, zr
        assert 0.8 < fr < 1.25, fr
    # and the fit's own std (noise from the residual spectrum) is the bound
    assert fit.std[0].damping_ratio_std == pytest.approx(crb[0].damping_ratio_std, rel=0.25)


def test_delta_method_against_finite_differences():
    lam = complex(-0.3, 12.0)
    cov = np.array([[4e-4, 1e-5], [1e-5, 9e-4]])
    std = modal_std_from_covariance([lam], cov)[0]

    def zeta(s, w):
        return -s / math.hypot(s, w)

    h = 1e-6
    g = np.array([(zeta(lam.real + h, lam.imag) - zeta(lam.real - h, lam.imag)) / (2 * h),
                  (zeta(lam.real, lam.imag + h) - zeta(lam.real, lam.imag - h)) / (2 * h)])
    assert std.damping_ratio_std == pytest.approx(math.sqrt(g @ cov @ g), rel=1e-6)
    assert std.frequency_std_hz == pytest.approx(0.03 / (2 * np.pi), rel=1e-12)


def test_multi_window_std():
    full = [(2.0, 0.01), (3.5, 0.02)]
    windows = [[(2.01, 0.011), (3.49, 0.018)], [(1.99, 0.009)], [(2.0, 0.012), (3.52, 0.022)]]
    out = multi_window_std(full, windows)
    assert out[0][2] == 3 and out[1][2] == 2
    assert out[0][1] == pytest.approx(np.std([0.011, 0.009, 0.012], ddof=1) / math.sqrt(3))


def test_bad_noise_rejected():
    with pytest.raises(ValueError, match="noise_std"):
        crb_damped_sinusoids(np.arange(10.0), [complex(-1, 5)], np.array([[1.0]]), 0.0)

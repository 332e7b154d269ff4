"""Seventh identification round, damping errors near the tolerance: the ambient estimate around a tap.

Around a tap the fitted tap response is subtracted from the window's start on, and the fit took up part
of each mode's ambient response with it: the modal state at the window's start (the amplitudes cannot
tell it from the tap's) and the innovations' projection on the pole's derivative (the decay rate and
frequency). What is left has a broader peak than the stationary response, and its Whittle fit returned
the lightly damped backward mode's damping 0.6 of its std high on DEV7 (91 records; 0.2 on DEV6).
:func:`whirlrig.analysis.whittle.state_removal_bias` is that change of the expected periodogram in
closed form; the fit takes its first-order effect off the pole. Checked here against a Monte-Carlo of
the removal on a complex Ornstein-Uhlenbeck (AR(1)) modal coordinate.
"""

import numpy as np
from scipy.signal import lfilter

from whirlrig.analysis.whittle import state_removal_bias


def _removal_mc(rho: complex, q: float, N: int, n0: int, n1: int, reps: int, seed: int):
    """Mean periodogram change of ``r = z - rho^m z_n0 - s m rho^m`` (``m = n - n0 >= 0``, ``s`` the
    innovations' projection on ``rho^m`` over the window) against ``z``, and its standard error."""
    rng = np.random.default_rng(seed)
    s2 = q * (1 - abs(rho) ** 2)
    e = np.sqrt(s2 / 2) * (rng.standard_normal((reps, N)) + 1j * rng.standard_normal((reps, N)))
    z0 = np.sqrt(q / 2) * (rng.standard_normal(reps) + 1j * rng.standard_normal(reps))
    z, _ = lfilter([1.0], [1.0, -rho], e, axis=1, zi=(rho * z0)[:, None])
    m = np.arange(N - n0)
    w = np.arange(1, n1 - n0)
    G = np.sum(np.abs(rho) ** (2 * w))
    s = (e[:, n0 + w] @ np.conj(rho) ** w) / G
    r = z.copy()
    r[:, n0:] -= z[:, n0:n0 + 1] * rho ** m + s[:, None] * (m * rho ** m)
    d = np.abs(np.fft.fft(r, axis=1)) ** 2 - np.abs(np.fft.fft(z, axis=1)) ** 2
    return d.mean(axis=0), d.std(axis=0) / np.sqrt(reps)


def test_state_removal_bias_matches_monte_carlo():
    """The closed form of the periodogram change (both parts) against 4000 realisations: within 4
    standard errors at every bin of the peak, and the peak lowered at its centre, raised on its skirts
    (the broadening that biased the damping high)."""
    N, dt, n0, n1 = 1024, 0.05, 200, 700
    f0, zeta, q = 2.0, 0.01, 1.0
    w0 = 2 * np.pi * f0
    lam = complex(-zeta * w0, w0 * np.sqrt(1 - zeta ** 2))
    rho = np.exp(lam * dt)
    j0 = int(round(f0 * N * dt))
    bins = np.arange(j0 - 25, j0 + 26)
    th = np.array([lam.real, lam.imag, q, 0.0, 1e-3, 0.0])
    dE = state_removal_bias(th, 1, N, dt, bins, n0, n1)
    mc, se = _removal_mc(rho, q, N, n0, n1, reps=4000, seed=7)
    assert np.all(np.abs(dE - mc[bins]) <= 4 * se[bins] + 1e-9 * np.abs(dE).max())
    assert dE[25] < 0 and dE[0] > 0 and dE[-1] > 0


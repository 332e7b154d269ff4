"""Does an ambient record hold the growth a subspace pole says? The mode's component over the record.

A mode growing at ``sigma > 0`` under turbulence is, over the record (:mod:`whirlrig.analysis.growth_pair`),

    x(t) = c e^{(sigma + i w) t} + u(t),

``u`` stationary at the mirrored pole and ``c`` (the initial state plus the forcing's converging sum) of the
stationary level or above: the mode's component rises by ``e^{sigma T}`` over the record, and by
``e^{2 sigma T / 3}`` from its first third to its last. A stationary mode's component does not rise: the
log of its amplitude's ratio between the thirds scatters about zero by about ``1 / sqrt(|sigma| T / 3)``
(the thirds hold that many correlation times each). Covariance-driven SSI cannot tell the two apart
by itself (the covariances of a growing sinusoid decay at its mirrored rate, and those of a stationary
peak wander across zero decay on a short record): the growth it reports is a claim on the record's
envelope, which :func:`log_growth` measures.

:func:`log_growth`: the record projected on the mode's shape (``z = phi^H y / |phi|``, which separates a
forward from a backward whirl of a circular rotor), demodulated at the mode's frequency and low-passed
(zero phase) at three half-power bandwidths (at least two resolution bins), the log of the RMS amplitude
of the last third over the first.
"""

from __future__ import annotations

import math

import numpy as np
from scipy import signal as _sig

__all__ = ["log_growth", "growth_contradicted", "MIN_GROWTH_SIGMA_T", "one_step_damping", "STEP_S"]

#: a pole whose growth over the record (``sigma T``) is below this is not judged: a stationary peak's
#: envelope wanders as far (the mirrored pair's limit of :data:`whirlrig.analysis.growth_pair.MIN_SIGMA_T`)
MIN_GROWTH_SIGMA_T = 3.0


def log_growth(y: np.ndarray, fs_hz: float, lam: complex, shape) -> float:
    """Log of the ratio of the RMS amplitude of the mode's component over the record's last third to that
    over its first (module docstring); nan if it cannot be measured."""
    y = np.atleast_2d(np.asarray(y, float))
    L, N = y.shape
    phi = np.asarray(shape, complex).ravel()
    if phi.size != L or N < 30 or not np.all(np.isfinite(phi)) or np.linalg.norm(phi) == 0:
        return math.nan
    T = N / fs_hz
    f = abs(lam.imag) / (2 * math.pi)
    fc = max(3 * abs(lam.real) / (2 * math.pi), 2.0 / T)
    if not 0 < fc < 0.45 * fs_hz:
        return math.nan
    z = (phi.conj() / np.linalg.norm(phi)) @ y
    d = z * np.exp(-2j * math.pi * f * np.arange(N) / fs_hz)
    sos = _sig.butter(2, fc, fs=fs_hz, output="sos")
    e = _sig.sosfiltfilt(sos, d.real) + 1j * _sig.sosfiltfilt(sos, d.imag)
    k = N // 3
    first, last = float(np.mean(np.abs(e[:k]) ** 2)), float(np.mean(np.abs(e[-k:]) ** 2))
    if not (first > 0 and last > 0):
        return math.nan
    return 0.5 * math.log(last / first)


def growth_contradicted(y: np.ndarray, fs_hz: float, lam: complex, shape) -> bool:
    """A growing pole (``Re lam > 0``) whose growth over the record is at least ``e^MIN_GROWTH_SIGMA_T``
    while its component rises from the first third to the last by less than half the ``e^{2 sigma T / 3}``
    the growth implies (``log_growth < sigma T / 3``): the record does not hold that growth.

    Decision: half the predicted log-growth is ``sigma T / 3 >= 1``, beyond which a stationary
    component's thirds rarely differ (a scatter of ``1 / sqrt(sigma T / 3)``, at most 1 there), while a
    growing one's ``c`` would have to start ``e^{-sigma T / 3}`` or more below the stationary level
    (DEV10 record_length 10079: the 2.69 %-damped forward mode at 4.478 Hz over 42 s, its subspace pole at
    -1.107 %, ``sigma T`` 13.2 and so a predicted log-growth of 8.8 between the thirds; measured -0.38,
    and reported growing, the spurious growth an interlock trips on). On synthetic circular modes (OU at
    the mirrored pole plus ``c e^{lambda t}`` with ``c`` at the stationary level, 200 seeds each, the test
    file's ``_narrowband``) a true growth was never contradicted at ``sigma T`` 3-18; a stationary
    component was contradicted 92 % of the time at ``sigma T = 3``, 99-100 % at 6 and above."""
    if not lam.real > 0:
        return False
    y = np.atleast_2d(np.asarray(y, float))
    sigma_t = lam.real * y.shape[1] / fs_hz
    if sigma_t < MIN_GROWTH_SIGMA_T:
        return False
    g = log_growth(y, fs_hz, lam, shape)
    return bool(math.isfinite(g) and g < sigma_t / 3.0)


#: low-pass of the demodulated component in :func:`one_step_damping` [Hz]: far wider than the half-power
#: bandwidth of a mode near zero damping (0.012 Hz at 0.5 % and 2.4 Hz), far narrower than the distance to
#: the other whirl mode or a rotor order
STEP_LOWPASS_HZ = 0.15
#: ... and the other modes must lie this many times farther away for the component to be the mode's alone
STEP_CLEARANCE = 3.0
#: the prediction step [s]: long against the low-pass's memory
STEP_S = 2.0 / STEP_LOWPASS_HZ


def one_step_damping(y: np.ndarray, fs_hz: float, lam: complex, shape) -> tuple[float, float] | None:
    """The mode's damping ratio from the one-step prediction of its component, and its std; None when the
    record is too short for it.

    Physics: the mode's component ``z = phi^H y / |phi|``, demodulated at the mode's frequency, is a
    complex first-order (Ornstein-Uhlenbeck) process ``z(t + D) = e^{lambda D} z(t) + e`` with ``e`` the
    forcing's contribution after ``t``, independent of ``z(t)`` whatever the sign of ``Re lambda``: the
    least-squares ratio ``sum z(t + D) conj z(t) / sum |z(t)|^2`` estimates ``e^{lambda D}`` for a growing
    mode as for a decaying one (the conditional likelihood assumes no stationarity). The Whittle fit of the
    peak does: its model has no growing pole, and at ``|sigma| T`` about 1 its width is the record's, so a
    slightly growing mode comes back positive (DEV12 low_negative_damping 12020: -0.050 % read
    +0.178 +- 0.117 %; this estimate -0.048 %).

    The low-pass is causal (a zero-phase one would put forcing from after ``t`` into ``z(t)``), its
    transient (3 / ``STEP_LOWPASS_HZ``) skipped, and the step ``D = 2 / STEP_LOWPASS_HZ`` long against its
    memory. The std is that of the least-squares ratio, its residuals correlated over the ``D / dt``
    samples of a step (the overlapping regressions count once per step), the real part's share of the
    complex ratio's scatter."""
    y = np.atleast_2d(np.asarray(y, float))
    L, N = y.shape
    phi = np.asarray(shape, complex).ravel()
    if phi.size != L or not np.all(np.isfinite(phi)) or np.linalg.norm(phi) == 0:
        return None
    fc = STEP_LOWPASS_HZ
    k, s0 = int(round(STEP_S * fs_hz)), int(round(3.0 / fc * fs_hz))
    if fc >= 0.45 * fs_hz or N - s0 - k < 4 * k:      # fewer than 4 independent steps
        return None
    f = abs(lam.imag) / (2 * math.pi)
    z = (phi.conj() / np.linalg.norm(phi)) @ y
    d = z * np.exp(-2j * math.pi * f * np.arange(N) / fs_hz)
    sos = _sig.butter(4, fc, fs=fs_hz, output="sos")
    e = (_sig.sosfilt(sos, d.real) + 1j * _sig.sosfilt(sos, d.imag))[s0:]
    a, b = e[k:], e[:-k]
    bb = float(np.vdot(b, b).real)
    if not bb > 0:
        return None
    r = complex(np.vdot(b, a)) / bb
    if not abs(r) > 0:
        return None
    D = k / fs_hz
    step = np.log(r) / D + 2j * math.pi * f
    s2 = float(np.mean(np.abs(a - r * b) ** 2))
    std_r = math.sqrt(s2 * k / bb / 2.0)
    w = abs(step)
    return float(-step.real / w), float(std_r / abs(r) / D / w)

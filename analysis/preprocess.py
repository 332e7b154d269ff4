"""Preprocessing shared by the identification methods: validation, offset removal,
zero-phase filtering, decimation and a white-noise floor estimate.

The whirl modes of the rig sit below about 6 Hz while the accelerometers sample
at hundreds of Hz and see the 1P/3P rotor lines (33.3 and 100 Hz at 2000 rpm).
Every method therefore first low-passes (zero phase, so the modal phases and
the pitch-yaw phase difference are untouched) and decimates: the
identification then works on a few samples per cycle of the highest mode, with
the out-of-band noise and the rotor lines removed.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Mapping

import numpy as np
from scipy import signal as _sig

__all__ = [
    "Prepared",
    "sample_rate_from_times",
    "channel_matrix",
    "validate_band",
    "lowpass_decimate",
    "bandpass",
    "noise_psd_level",
    "remove_lines",
    "prepare",
]


def sample_rate_from_times(t_s, *, name: str = "t_s", rtol: float = 0.01) -> float:
    """Sample rate [Hz] of a uniformly sampled time vector, validated.

    Raises
    ------
    ValueError
        If ``t_s`` is not 1-D, has fewer than 16 samples, contains non-finite
        values, is not strictly increasing, or if a step deviates from the
        median step by more than ``rtol`` (relative); the message names the
        first offending index.
    """
    t = np.asarray(t_s, dtype=float)
    if t.ndim != 1:
        raise ValueError(f"{name} must be a 1-D array of times in seconds, got shape {t.shape}")
    if t.size < 16:
        raise ValueError(f"{name} must have at least 16 samples, got {t.size}")
    if not np.all(np.isfinite(t)):
        i = int(np.flatnonzero(~np.isfinite(t))[0])
        raise ValueError(f"{name}[{i}] is not finite ({float(t[i])!r})")
    dt = np.diff(t)
    if np.any(dt <= 0):
        i = int(np.flatnonzero(dt <= 0)[0]) + 1
        raise ValueError(f"{name} must be strictly increasing: {name}[{i}] = {t[i]:.9g} after {t[i - 1]:.9g}")
    med = float(np.median(dt))
    bad = np.abs(dt - med) > rtol * med
    if np.any(bad):
        i = int(np.flatnonzero(bad)[0]) + 1
        raise ValueError(
            f"{name} must be uniformly sampled (steps within {rtol:.0%} of {med:.6g} s): "
            f"step {dt[i - 1]:.6g} s before {name}[{i}] = {t[i]:.9g}"
        )
    return 1.0 / med


def channel_matrix(signals: Mapping[str, object], n_samples: int | None = None) -> tuple[tuple[str, ...], np.ndarray]:
    """Names and the ``(n_channels, n_samples)`` float matrix of a ``{name: 1-D array}`` mapping."""
    if not isinstance(signals, Mapping) or not signals:
        raise ValueError("signals must be a non-empty mapping {channel name: 1-D array}")
    names = tuple(str(k) for k in signals)
    rows = []
    for name in names:
        y = np.asarray(signals[name], dtype=float)
        if y.ndim != 1:
            raise ValueError(f"signal '{name}' must be 1-D, got shape {y.shape}")
        if n_samples is not None and y.size != n_samples:
            raise ValueError(f"signal '{name}' has {y.size} samples, expected {n_samples} (as the time vector)")
        if not np.all(np.isfinite(y)):
            i = int(np.flatnonzero(~np.isfinite(y))[0])
            raise ValueError(f"signal '{name}' sample {i} is not finite ({float(y[i])!r})")
        rows.append(y)
    if len({r.size for r in rows}) != 1:
        raise ValueError("all signals must have the same length")
    return names, np.vstack(rows)


def validate_band(band_hz, fs_hz: float) -> tuple[float, float]:
    """``(lo, hi)`` in Hz with ``0 <= lo < hi < fs/2``."""
    try:
        lo, hi = (float(x) for x in band_hz)
    except (TypeError, ValueError) as err:
        raise ValueError(f"band_hz must be two numbers (lo, hi) in Hz, got {band_hz!r}") from err
    if not (math.isfinite(lo) and math.isfinite(hi) and 0.0 <= lo < hi):
        raise ValueError(f"band_hz must satisfy 0 <= lo < hi, got {band_hz!r}")
    if hi >= fs_hz / 2:
        raise ValueError(f"band_hz upper edge {hi} Hz must be below the Nyquist frequency {fs_hz / 2:g} Hz")
    return lo, hi


def lowpass_decimate(y: np.ndarray, fs_hz: float, f_max_hz: float, *, order: int = 8,
                     samples_per_cycle: float = 2.5) -> tuple[np.ndarray, float, int]:
    """Zero-phase low-pass at ``1.25 f_max`` and integer decimation.

    Parameters
    ----------
    y : ndarray (n_channels, n)
    fs_hz : float
        Sample rate [Hz].
    f_max_hz : float
        Highest frequency of interest [Hz] (kept flat to better than 1e-3).
    order : int
        Butterworth order of the anti-alias filter (applied forward and
        backward, so the magnitude is squared and the phase is zero).
    samples_per_cycle : float
        The decimated rate is at least ``samples_per_cycle`` times the cut-off.

    Returns
    -------
    y_dec : ndarray
    fs_dec_hz : float
    factor : int
    """
    fc = 1.25 * f_max_hz
    q = max(1, int(math.floor(fs_hz / (samples_per_cycle * fc))))
    if fc < 0.45 * fs_hz:
        sos = _sig.butter(order, fc, btype="low", fs=fs_hz, output="sos")
        y = _sig.sosfiltfilt(sos, y, axis=-1)
    return np.ascontiguousarray(y[..., ::q]), fs_hz / q, q


def bandpass(y: np.ndarray, fs_hz: float, lo_hz: float, hi_hz: float, *, order: int = 4) -> np.ndarray:
    """Zero-phase Butterworth band-pass (``lo = 0``: low-pass) along the last axis."""
    if lo_hz <= 0:
        sos = _sig.butter(order, hi_hz, btype="low", fs=fs_hz, output="sos")
    else:
        sos = _sig.butter(order, [lo_hz, hi_hz], btype="band", fs=fs_hz, output="sos")
    return _sig.sosfiltfilt(sos, y, axis=-1)


def noise_psd_level(y: np.ndarray, fs_hz: float, *, above_hz: float, nperseg: int | None = None) -> np.ndarray | None:
    """White-noise floor of each channel: median one-sided PSD above ``above_hz`` [unit^2/Hz].

    One Hann-windowed periodogram of the whole record (``2 |X_j|^2 / (fs sum w^2)``; the window
    keeps the leakage of strong lines off the floor); the median of its ordinates, exponential
    variables for white noise, is ``ln 2`` times their mean, hence the division.
    The median over frequency ignores narrow rotor lines; the estimate assumes the measurement
    noise is white (accelerometer and quantisation noise). ``nperseg`` is accepted for
    compatibility and ignored. Returns None when there is no usable band above ``above_hz``.
    """
    y = np.atleast_2d(y)
    n = y.shape[-1]
    f = np.fft.rfftfreq(n, 1.0 / fs_hz)
    sel = (f > above_hz) & (f < 0.9 * fs_hz / 2)
    if np.count_nonzero(sel) < 64:
        return None
    w = np.hanning(n)
    yw = (y - y.mean(axis=-1, keepdims=True)) * w
    p = 2.0 * np.abs(np.fft.rfft(yw, axis=-1)[:, sel]) ** 2 / (fs_hz * float(w @ w))
    return np.median(p, axis=1) / math.log(2.0)


def remove_lines(y: np.ndarray, fs_hz: float, *, above_hz: float, max_lines: int = 6,
                 min_prominence_db: float = 15.0) -> tuple[np.ndarray, list[float]]:
    """Subtract the strongest narrow spectral lines above ``above_hz`` (rotor 1P, 3P, ...).

    A zero-phase low-pass cannot remove a line near the ends of a record: the
    filter has to "explain" the line's value at the first and last sample, and
    rings there for a few tenths of a second - right where a free decay is
    largest. Subtracting the lines first removes that edge transient.

    Steps: peaks of the channel-summed, Hann-windowed, 2x zero-padded spectrum
    above ``above_hz`` rising ``min_prominence_db`` above its median over +-64
    bins, each frequency refined by parabolic interpolation of the log spectrum;
    then one joint least-squares fit of a cosine and a sine per line and
    channel, subtracted.

    Returns
    -------
    y_clean : ndarray
    line_frequencies_hz : list of float
    """
    y = np.atleast_2d(y)
    L, N = y.shape
    nfft = 2 * N
    spec = np.sum(np.abs(np.fft.rfft(y * np.hanning(N)[None, :], nfft, axis=1)) ** 2, axis=0)
    df = fs_hz / nfft
    i0, i1 = int(math.ceil(above_hz / df)), int(0.98 * (spec.size - 1))
    if i1 - i0 < 32:
        return y, []
    seg = np.log10(spec[i0:i1] + 1e-300) * 10
    base = _sig.medfilt(seg, 129) if seg.size > 129 else np.full(seg.size, np.median(seg))
    pk, props = _sig.find_peaks(seg - base, height=min_prominence_db, distance=8)
    if pk.size == 0:
        return y, []
    pk = pk[np.argsort(props["peak_heights"])[::-1][:max_lines]]
    freqs = []
    for j in pk:
        i = i0 + int(j)
        a, b, c = np.log(spec[i - 1:i + 2] + 1e-300)
        den = a - 2 * b + c
        d = 0.5 * (a - c) / den if den != 0 else 0.0
        freqs.append(float((i + d) * df))
    t = np.arange(N) / fs_hz
    B = np.column_stack([g(2 * np.pi * fl * t) for fl in freqs for g in (np.cos, np.sin)])
    coef, *_ = np.linalg.lstsq(B, y.T, rcond=None)
    return y - (B @ coef).T, freqs


@dataclass(frozen=True, eq=False)
class Prepared:
    """Signals ready for identification.

    Attributes
    ----------
    t_s : ndarray
        Times of the decimated samples [s].
    y : ndarray (n_channels, n)
        Offset-free, line-free, low-passed, decimated signals.
    fs_hz : float
        Decimated sample rate [Hz].
    factor : int
        Decimation factor.
    band_hz : (float, float)
        Band of interest.
    offsets : ndarray (n_channels,)
        Removed means.
    noise_psd : ndarray (n_channels,) or None
        White-noise PSD level of the raw channels [unit^2/Hz] (None if unknown).
    fs_raw_hz : float
        Raw sample rate [Hz].
    lines_hz : tuple of float
        Spectral lines above the band subtracted before the low-pass (:func:`remove_lines`).
    rotor_orders : tuple of (int, float)
        Rotor orders (order, mean frequency [Hz]) subtracted with the measured rotor speed.
    line_tests : tuple of LineTest
        Narrow peaks in the band and the stationarity test of each
        (:func:`whirlrig.analysis.lines.stationary_line_test`); those that are lines were subtracted.
    tap_window_s : (float, float) or None
        The window [s] over which a tap response was fitted that is (or will be) subtracted from
        the window's start on (the ambient record around a tap,
        :func:`whirlrig.analysis.tap_and_ambient.ambient_residual`): the ambient fit corrects for
        what that fit took of the ambient response (:func:`whirlrig.analysis.whittle.state_removal_bias`).
    """

    t_s: np.ndarray
    y: np.ndarray
    fs_hz: float
    factor: int
    band_hz: tuple
    offsets: np.ndarray
    noise_psd: np.ndarray | None
    fs_raw_hz: float
    lines_hz: tuple = ()
    rotor_orders: tuple = ()
    line_tests: tuple = ()
    tap_window_s: tuple | None = None

    @property
    def noise_floor(self) -> float | None:
        """In-band envelope of the white measurement noise, ``sqrt(2 sum_c P_c (hi - lo))`` [unit]."""
        if self.noise_psd is None:
            return None
        lo, hi = self.band_hz
        return math.sqrt(2.0 * float(np.sum(self.noise_psd)) * (hi - lo))


def prepare(t_s: np.ndarray, y: np.ndarray, fs_hz: float, band_hz: tuple[float, float], *,
            highpass: bool = False, strip_lines: bool = True, samples_per_cycle: float = 2.5,
            rpm=None, in_band_lines: bool = True) -> Prepared:
    """Remove the mean and the lines, low-pass and decimate to the band.

    Steps: the mean; the white floor above the band (:func:`noise_psd_level`); with the measured
    rotor speed ``rpm`` (a number or one value per sample) the rotor orders above the band, then
    (after decimation) those in and near the band with an amplitude that may drift
    (:func:`whirlrig.analysis.lines.remove_rotor_orders`); the other lines above the band
    (:func:`remove_lines`); the zero-phase low-pass and decimation; the stationary narrow lines in
    the band (:func:`whirlrig.analysis.lines.remove_stationary_lines`). Optionally a high-pass at
    the band's lower edge: off by default, since on a free decay it would add a filter transient at
    the start of the decay, where the signal is largest (the free-response fit models a drift).
    """
    from .lines import remove_rotor_orders, remove_stationary_lines

    lo, hi = band_hz
    offsets = y.mean(axis=-1)
    yc = y - offsets[:, None]
    noise = noise_psd_level(yc, fs_hz, above_hz=1.5 * hi)
    orders: list = []
    if rpm is not None:
        yc, orders = remove_rotor_orders(t_s, yc, fs_hz, rpm, f_range_hz=(1.5 * hi, 0.45 * fs_hz))
    lines: list[float] = []
    if strip_lines:
        yc, lines = remove_lines(yc, fs_hz, above_hz=1.5 * hi)
    yd, fsd, q = lowpass_decimate(yc, fs_hz, hi, samples_per_cycle=samples_per_cycle)
    td = t_s[::q][: yd.shape[-1]]
    if rpm is not None:
        r = np.asarray(rpm, float)
        r = r[::q][: yd.shape[-1]] if r.ndim else r
        yd, near = remove_rotor_orders(td, yd, fsd, r, f_range_hz=(0.3 * lo, 1.5 * hi), amplitude_degree=2)
        orders = sorted(orders + near, key=lambda o: o[1])
    tests: list = []
    if in_band_lines:
        yd, tests = remove_stationary_lines(yd, fsd, (lo, hi))
    if highpass and lo > 0:
        sos = _sig.butter(4, lo, btype="high", fs=fsd, output="sos")
        yd = _sig.sosfiltfilt(sos, yd, axis=-1)
    return Prepared(td, yd, fsd, q, (lo, hi), offsets, noise, fs_hz, tuple(lines), tuple(orders), tuple(tests))

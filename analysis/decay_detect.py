"""Find the taps (or releases) in a recording and the free-decay window after each.

Algorithm
---------
1. Band-limit every channel to the modal band (zero phase) and take the
   Hilbert envelope; the record's envelope is the root-sum-square over the
   channels, smoothed over ``smooth_s``.
2. Noise floor: the in-band level of the white measurement noise, from the
   raw record's PSD above the band (:func:`~whirlrig.analysis.preprocess.noise_psd_level`);
   without a usable band above, the 5th percentile of the envelope.
3. A tap is a rise of the envelope by a factor ``rise_factor`` within
   ``rise_time_s`` to above ``min_snr`` times the floor. A record that starts
   at its largest envelope and then decays (a release at t = 0, or a record
   cut at the tap) counts as a tap at its first sample.
4. The decay window runs from the envelope peak after the tap plus
   ``settle_s`` (the tap's impulse and the filter's smearing of it; from
   ``start_skip_s`` for a record that starts decaying) to the earliest of: the envelope falling below ``stop_snr`` times the floor, the
   next tap, the end of the record.
5. A window is kept only if it decays, and exponentially: the mean envelope
   over its first tenth is at least ``min_decay_factor`` times that over its
   last tenth (or it ends on the noise floor), and the log of the smoothed
   envelope fits a falling straight line with ``R^2 >= min_r2``. A
   stationary (ambient) record gives no window.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy import signal as _sig

from .preprocess import bandpass, noise_psd_level

__all__ = ["DecayWindow", "envelope", "find_decays"]


@dataclass(frozen=True)
class DecayWindow:
    """One free decay in a record (times in the record's time base) [s].

    Attributes
    ----------
    tap_s : float
        Time of the tap (start of the envelope rise; the first sample for a
        record that starts decaying).
    peak_s : float
        Envelope peak after the tap.
    start_s, stop_s : float
        The window to identify on.
    peak_snr : float
        Envelope peak over the noise floor (amplitude ratio).
    decay_factor : float
        Envelope at the window start over envelope at its end.
    """

    tap_s: float
    peak_s: float
    start_s: float
    stop_s: float
    peak_snr: float
    decay_factor: float

    @property
    def duration_s(self) -> float:
        return self.stop_s - self.start_s


def envelope(y: np.ndarray, fs_hz: float, band_hz: tuple[float, float], *, smooth_s: float = 0.25) -> np.ndarray:
    """Root-sum-square Hilbert envelope of the band-passed channels, smoothed [signal unit]."""
    y = np.atleast_2d(y)
    lo, hi = band_hz
    yb = bandpass(y - y.mean(axis=1, keepdims=True), fs_hz, lo, hi, order=4)
    env = np.sqrt(np.sum(np.abs(_sig.hilbert(yb, axis=-1)) ** 2, axis=0))
    n = min(max(1, int(round(smooth_s * fs_hz))), env.size)
    if n > 1:
        env = np.convolve(env, np.ones(n) / n, mode="same")
    return env


def find_decays(t_s: np.ndarray, y: np.ndarray, fs_hz: float, band_hz: tuple[float, float], *,
                rise_factor: float = 4.0, rise_time_s: float = 0.5, min_snr: float = 10.0,
                stop_snr: float = 3.0, settle_s: float = 0.3, min_duration_s: float = 2.0,
                min_decay_factor: float = 2.0, tap_over_median: float = 3.0,
                start_skip_s: float = 0.0, min_r2: float = 0.8) -> list[DecayWindow]:
    """Free decays in a record (see the module docstring for the steps).

    Parameters
    ----------
    t_s : ndarray (N,)
        Sample times [s].
    y : ndarray (L, N)
        Raw channels (offsets and rotor lines allowed).
    fs_hz : float
        Sample rate [Hz].
    band_hz : (float, float)
        Modal band [Hz].
    rise_factor, rise_time_s : float
        A tap raises the envelope by ``rise_factor`` within ``rise_time_s``.
    min_snr : float
        Minimum envelope peak over the noise floor for a tap.
    stop_snr : float
        The window ends where the envelope falls below ``stop_snr`` x floor.
    settle_s : float
        Skipped after the envelope peak [s].
    min_duration_s : float
        Shorter windows are dropped [s].
    min_decay_factor : float
        Minimum drop of the mean envelope from the first to the last tenth of
        the window (unless the window ends on the noise floor).
    start_skip_s : float
        Skipped at the start of a record that starts decaying [s] (the identification
        itself drops the filtered edge samples).
    min_r2 : float
        Minimum coefficient of determination of a straight-line fit to the log
        of the (2 s smoothed) envelope over the window: a free decay is an
        exponential, an ambient response is not.
    tap_over_median : float
        A tap must also exceed this multiple of the record's median envelope
        (so that fades of an ambient response are not taken for taps).

    Returns
    -------
    list of DecayWindow in time order (empty for an ambient record).
    """
    y = np.atleast_2d(np.asarray(y, float))
    N = y.shape[1]
    lo, hi = band_hz
    env = envelope(y, fs_hz, band_hz, smooth_s=0.25)
    psd = noise_psd_level(y - y.mean(axis=1, keepdims=True), fs_hz, above_hz=1.5 * hi)
    if psd is not None:
        # narrow-band noise of variance v per channel has E[envelope^2] = 2 v; v = P (hi - lo)
        floor = float(math.sqrt(2.0 * np.sum(psd) * (hi - lo)))
    else:
        floor = float(np.percentile(env, 5))
    floor = max(floor, 1e-300)
    median_env = float(np.median(env))
    # --- 3. tap candidates: envelope rising by rise_factor within rise_time_s
    lag = max(1, int(round(rise_time_s * fs_hz)))
    ref = np.full(N, np.inf)
    if N > lag:
        run_min = np.lib.stride_tricks.sliding_window_view(env, lag).min(axis=1)  # min(env[j:j+lag])
        ref[lag:] = run_min[: N - lag]
    rising = (env > rise_factor * ref) & (env > min_snr * floor) & (env > tap_over_median * median_env)
    taps = []
    i = lag
    while i < N:
        if rising[i]:
            j0 = max(0, i - lag)
            k = i  # climb to the peak of this event
            while k + 1 < N and env[k + 1] >= env[k]:
                k += 1
            # tap: where the rise passes 10 % of its height (the centred smoothing
            # makes the envelope start rising half a window early, so this is close)
            base = float(env[j0:i + 1].min())
            pre = np.flatnonzero(env[j0:k + 1] < base + 0.1 * (env[k] - base))
            cross = j0 + (int(pre[-1]) if pre.size else 0)
            taps.append(cross)
            i = k + lag
        else:
            i += 1
    head = max(1, int(round(1.0 * fs_hz)))
    taps_found_at_start = bool(taps) and taps[0] == 0
    if (not taps or taps[0] > head) and env[:head].max() > min_snr * floor:
        taps.insert(0, 0)  # a record that starts decaying (release at t = 0)
    # --- 4. windows
    windows = []
    for n_tap, tap_i in enumerate(taps):
        end_i = taps[n_tap + 1] if n_tap + 1 < len(taps) else N
        seg = env[tap_i:end_i]
        if seg.size < 2:
            continue
        peak_i = tap_i + int(np.argmax(seg[: max(2, min(seg.size, int(2.0 * fs_hz)))]))
        if tap_i == 0 and not (n_tap == 0 and taps_found_at_start):
            # the record starts decaying: no impulse to skip, only the filters' edge
            start_i = min(end_i - 1, int(round(start_skip_s * fs_hz)))
        else:
            start_i = min(end_i - 1, peak_i + int(round(settle_s * fs_hz)))
        below = np.flatnonzero(env[start_i:end_i] < stop_snr * floor)
        stop_i = start_i + int(below[0]) if below.size else end_i - 1
        if n_tap + 1 < len(taps):  # leave the next tap's rise out
            stop_i = min(stop_i, end_i - lag)
        if stop_i - start_i < min_duration_s * fs_hz:
            continue
        # --- 5. decaying, not stationary: mean envelope over the first and last tenth (>= 1 s)
        m = max(int(0.1 * (stop_i - start_i)), int(fs_hz))
        m = min(m, (stop_i - start_i) // 2)
        decay = float(env[start_i:start_i + m].mean() / max(env[stop_i - m:stop_i].mean(), 1e-300))
        if not (decay >= min_decay_factor or below.size > 0):
            continue
        # ... and decaying like an exponential: the log of the envelope, smoothed over the beats of
        # neighbouring modes, follows a straight line (an ambient response's envelope wanders
        # randomly and can drop by 2 between two stretches by chance; it does not follow a line)
        seg_env = env[start_i:stop_i]
        ns = max(1, int(min(2.0, 0.125 * (stop_i - start_i) / fs_hz) * fs_hz))
        sm = np.convolve(seg_env, np.ones(ns) / ns, mode="valid")
        if sm.size >= 8:
            x = np.arange(sm.size, dtype=float)
            ly = np.log(np.maximum(sm, 1e-300))
            if below.size:  # stop the straight-line test where the envelope reaches the noise floor
                keep = sm > 2 * stop_snr * floor
                if keep.sum() >= 8:
                    x, ly = x[keep], ly[keep]
            cf = np.polyfit(x, ly, 1)
            res = ly - np.polyval(cf, x)
            r2 = 1.0 - float(np.var(res) / max(np.var(ly), 1e-300))
            if not (cf[0] < 0 and r2 >= min_r2):
                continue
        windows.append(DecayWindow(
            tap_s=float(t_s[tap_i]), peak_s=float(t_s[peak_i]), start_s=float(t_s[start_i]),
            stop_s=float(t_s[stop_i]), peak_snr=float(env[peak_i] / floor), decay_factor=decay,
        ))
    return windows

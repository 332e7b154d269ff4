"""Find the free responses in a record: taps and releases anywhere, records that start decaying,
records that grow, and the window to identify each on.

A free response is recognised by what starts it or by its shape, never by how fast it decays: a
0.05 %-damped tap response hardly decays in a minute, and a growing mode does not decay at all.

Algorithm (:func:`find_events`, on the prepared, decimated and line-free channels)
-----------------------------------------------------------------------------------
1. Envelope: the channels band-passed to the modal band (zero phase), the root-sum-square of
   their Hilbert envelopes, smoothed over ``smooth_s``. Floors: the white measurement noise's
   in-band envelope ``sqrt(2 sum_c P_c (hi - lo))`` from the raw record's PSD above the band;
   the ambient level before an event is the median envelope over the ``pre_s`` before it.
2. Onsets (taps, releases inside the record, including its first samples): the envelope rises by
   ``rise_factor`` within ``rise_time_s`` over its running minimum, to above ``min_snr`` times the
   noise floor and ``tap_over_ambient`` times the ambient level before. The tap time is where the
   rise passes 10 % of its height on the smoothed envelope, refined to where the unsmoothed
   envelope first reaches half the peak that follows.
3. Window: from the tap plus ``settle_s[kind]`` (the filters smear the tap over a few tenths of a
   second; an accelerometer sees the force itself, a spike or a jump, hence the longer settling)
   to the earliest of the next onset, the envelope falling to the noise floor (``stop_snr``) or to
   ``stop_over_ambient`` times the ambient level before the tap, and the record's end.
4. No onset: the record is a free response from its start (a release at or before the first
   sample) when it starts well above its later level and decays, or when it grows (the log of
   the envelope rises along a straight line by a factor ``min_growth``), or when its envelope is
   smooth (a straight line in log with a scatter below ``max_log_scatter``, which a turbulence
   response's wandering envelope is not) and above the noise. Otherwise: no free response (an
   ambient record). A record that starts decaying onto an ambient level (a tap in its first
   samples on a turbulence response) is judged and windowed until it reaches that level
   (:func:`_settled_level`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy import fft as _fft
from scipy import signal as _sig
from scipy import stats as _stats

from .preprocess import bandpass, lowpass_decimate, noise_psd_level

__all__ = ["DecayWindow", "envelope", "early_rise", "sample_rise", "find_events", "find_decays", "head_follows_decay",
           "SETTLE_S", "SAMPLE_RISE_S"]

#: settling after a tap [s] by channel kind (displacement is continuous through a tap; an
#: accelerometer sees the force pulse, which the decimation filter spreads over ~0.25 s)
SETTLE_S = {"displacement": 0.2, "unknown": 0.2, "velocity": 0.3, "acceleration": 0.45}


@dataclass(frozen=True)
class DecayWindow:
    """One free response in a record (times in the record's time base) [s].

    Attributes
    ----------
    tap_s : float
        Time of the tap (start of the envelope rise; the first sample for a record that is a free
        response from its start).
    peak_s : float
        Envelope peak after the tap.
    start_s, stop_s : float
        The window to identify on.
    peak_snr : float
        Envelope peak over the noise floor (amplitude ratio).
    decay_factor : float
        Envelope at the window start over envelope at its end (< 1: growing).
    kind : {"tap", "start", "growth", "smooth"}
        What starts it: an onset inside the record, a record that starts decaying, grows, or has a
        smooth (deterministic) envelope from its start.
    ambient_before_s : (float, float) or None
        The stretch of ambient response before the tap (None if too short to use).
    """

    tap_s: float
    peak_s: float
    start_s: float
    stop_s: float
    peak_snr: float
    decay_factor: float
    kind: str = "tap"
    ambient_before_s: tuple | None = None

    @property
    def duration_s(self) -> float:
        return self.stop_s - self.start_s


def envelope(y: np.ndarray, fs_hz: float, band_hz: tuple[float, float], *, smooth_s: float = 0.25) -> np.ndarray:
    """Root-sum-square Hilbert envelope of the band-passed channels, smoothed [signal unit]."""
    y = np.atleast_2d(y)
    lo, hi = band_hz
    hi = min(hi, 0.45 * fs_hz)
    yb = bandpass(y - y.mean(axis=1, keepdims=True), fs_hz, lo, hi, order=4)
    # the analytic signal of the zero-padded record: the FFT's Hilbert transform is circular, and
    # without the padding the end of the record leaks into its start through the transform's 1/t
    # tails (DEV9 low_negative_damping 9008: a mode tapped at 5.1 s growing 50-fold by 30 s raised the
    # envelope of the first 5 s of noise to 3-160 times the noise floor, which hid the tap)
    n_fft = _fft.next_fast_len(2 * yb.shape[-1])
    env = np.sqrt(np.sum(np.abs(_sig.hilbert(yb, N=n_fft, axis=-1)[..., :yb.shape[-1]]) ** 2, axis=0))
    n = min(max(1, int(round(smooth_s * fs_hz))), env.size)
    if n > 1:   # a moving mean that averages only the samples it has at the ends
        k = np.ones(n)
        env = np.convolve(env, k, mode="same") / np.convolve(np.ones(env.size), k, mode="same")
    return env


def _onsets(env: np.ndarray, fs: float, floor: float, rise_factor: float, rise_time_s: float, min_snr: float,
            tap_over_ambient: float, pre_s: float) -> list[int]:
    """Sample indices of the taps (step 2)."""
    N = env.size
    lag = max(1, int(round(rise_time_s * fs)))
    pre = max(lag + 1, int(round(pre_s * fs)))
    cm = np.minimum.accumulate(env)
    ref = np.empty(N)
    ref[0] = np.inf
    if N > lag:
        run_min = np.lib.stride_tricks.sliding_window_view(env, lag).min(axis=1)   # min(env[j:j+lag])
        ref[lag:] = run_min[: N - lag]
    ref[1:lag] = cm[: min(lag, N) - 1]        # the first samples: the minimum so far
    taps: list[int] = []
    i = 2
    while i < N:
        if env[i] > rise_factor * ref[i] and env[i] > min_snr * floor:
            j0 = max(0, i - lag)
            amb = float(np.median(env[max(0, i - pre):max(j0, 1)]))
            if env[i] > tap_over_ambient * amb:
                k = i
                while k + 1 < N and env[k + 1] >= env[k]:
                    k += 1
                base = float(env[j0:i + 1].min())
                below = np.flatnonzero(env[j0:k + 1] < base + 0.1 * (env[k] - base))
                taps.append(j0 + (int(below[-1]) if below.size else 0))
                i = k + lag
                continue
        i += 1
    return taps


def _refined_onset(y, fs, band_hz, i, lag) -> int:
    """The tap time from the unsmoothed envelope: its first passage through half the peak that
    follows the coarse onset ``i`` (the smoothed envelope starts rising up to 0.3 s early)."""
    lo, hi = max(0, i - lag), min(y.shape[1], i + 4 * lag)
    raw = envelope(y[:, max(0, lo - 4 * lag):hi], fs, band_hz, smooth_s=0.0)[lo - max(0, lo - 4 * lag):]
    if raw.size < 3:
        return i
    k = int(np.argmax(raw))
    cross = np.flatnonzero(raw[:k + 1] >= 0.5 * raw[k])
    return lo + int(cross[0]) if cross.size else i


def _log_line(env: np.ndarray, fs: float, keep_above: float) -> tuple[float, float, float] | None:
    """Straight line through log(envelope) smoothed over 1 s: (slope [1/s], r^2, residual std)."""
    ns = max(1, int(round(1.0 * fs)))
    sm = np.convolve(env, np.ones(ns) / ns, mode="valid")
    x = (np.arange(sm.size) + 0.5 * ns) / fs
    keep = sm > keep_above
    if np.count_nonzero(keep) < max(8, int(2 * fs)):
        return None
    ly = np.log(sm[keep])
    cf = np.polyfit(x[keep], ly, 1)
    r = ly - np.polyval(cf, x[keep])
    var = float(np.var(ly))
    r2 = 1.0 - float(np.var(r)) / var if var > 0 else 0.0
    return float(cf[0]), r2, float(np.std(r))


def _window(t, env, fs, tap_i, end_i, floor, settle, stop_snr, stop_over_ambient, amb, min_duration_s, lag):
    """(start, stop, peak) indices of the window after a tap, or None."""
    seg = env[tap_i:end_i]
    if seg.size < 2:
        return None
    peak_i = tap_i + int(np.argmax(seg[: max(2, min(seg.size, int(2.0 * fs)))]))
    start_i = min(end_i - 1, tap_i + int(round(settle * fs)))
    stop_level = max(stop_snr * floor, stop_over_ambient * amb)
    below = np.flatnonzero(env[start_i:end_i] < stop_level)
    stop_i = start_i + int(below[0]) if below.size else end_i - 1
    if end_i < env.size:
        stop_i = min(stop_i, end_i - lag)
    if stop_i - start_i < min_duration_s * fs:
        return None
    return start_i, stop_i, peak_i


def find_events(t_s: np.ndarray, y: np.ndarray, fs_hz: float, band_hz: tuple[float, float], floor: float, *,
                kind: str = "displacement", rise_factor: float = 3.0, rise_time_s: float = 0.5,
                min_snr: float = 10.0, tap_over_ambient: float = 3.0, pre_s: float = 10.0, stop_snr: float = 2.5,
                stop_over_ambient: float = 1.5, min_duration_s: float = 2.0, min_growth: float = 3.0,
                max_log_scatter: float = 0.08, min_ambient_s: float = 20.0,
                taps_s=None) -> list[DecayWindow]:
    """Free responses in a prepared record (module docstring for the steps).

    Parameters
    ----------
    t_s : ndarray (N,)
        Times of the (decimated) samples [s].
    y : ndarray (L, N)
        Line-free, low-passed channels.
    fs_hz : float
        Their sample rate [Hz].
    band_hz : (float, float)
        Modal band [Hz].
    floor : float
        In-band envelope of the white measurement noise (step 1) [signal unit].
    kind : str
        Channel kind (:mod:`whirlrig.analysis.channels`), for the settling after a tap.
    taps_s : sequence of float, optional
        Known tap times [s] (the procedure's excitation): used instead of detecting onsets, and
        a tap weaker than the ambient response is still a free response.

    Returns
    -------
    list of DecayWindow in time order (empty for an ambient record).
    """
    env = envelope(y, fs_hz, band_hz, smooth_s=0.25)
    N = env.size
    floor = max(float(floor), 1e-300)
    lag = max(1, int(round(rise_time_s * fs_hz)))
    settle = SETTLE_S.get(kind, 0.2)
    if taps_s is None:
        taps = _onsets(env, fs_hz, floor, rise_factor, rise_time_s, min_snr, tap_over_ambient, pre_s)
        taps = [_refined_onset(y, fs_hz, band_hz, i, lag) for i in taps]
    else:           # known excitation times (the procedure tapped): no detection, no rise required
        taps = sorted(int(np.searchsorted(t_s, x)) for x in taps_s if t_s[0] - 1.0 <= x < t_s[-1])
        tap_over_ambient = 0.0
    out = []
    for n_tap, tap_i in enumerate(taps):
        end_i = taps[n_tap + 1] if n_tap + 1 < len(taps) else N
        pre_lo = int(max(0, tap_i - pre_s * fs_hz))
        amb = float(np.median(env[pre_lo:tap_i])) if tap_i - pre_lo >= 2 else 0.0
        w = _window(t_s, env, fs_hz, tap_i, end_i, floor, settle, stop_snr, stop_over_ambient, amb, min_duration_s, lag)
        if w is None and taps_s is not None and amb > 0:
            # a known tap after another: the "ambient" level before it is the earlier tap's free response,
            # which this one may partly cancel; its window is its dwell however that level compares (an
            # extended dwell's second tap was lost so: coverage variant 2024#4 at 11.0 m/s)
            w = _window(t_s, env, fs_hz, tap_i, end_i, floor, settle, stop_snr, 0.0, 0.0, min_duration_s, lag)
        if w is None:
            continue
        start_i, stop_i, peak_i = w
        first = env[start_i:min(start_i + int(2 * fs_hz), stop_i)].mean()
        if amb > 0 and first < tap_over_ambient * amb:
            continue
        if taps_s is not None and amb > 0:
            # a known tap barely above the ambient level: the window is the dwell after it
            stop_i = max(stop_i, min(end_i - 1, start_i + int(round(min_duration_s * 5 * fs_hz))))
        prev_end = 0 if n_tap == 0 else taps[n_tap - 1]
        amb_win = None
        if t_s[tap_i] - t_s[prev_end] - 0.5 >= min_ambient_s and n_tap == 0:
            amb_win = (float(t_s[prev_end]), float(t_s[max(tap_i - lag, 0)]))
        m = max(1, min(int(fs_hz), (stop_i - start_i) // 4))
        decay = float(env[start_i:start_i + m].mean() / max(env[stop_i - m:stop_i].mean(), 1e-300))
        out.append(DecayWindow(float(t_s[tap_i]), float(t_s[peak_i]), float(t_s[start_i]), float(t_s[stop_i]),
                               float(env[peak_i] / floor), decay, "tap", amb_win))
    if out:
        return out
    rise_i = early_rise(y, fs_hz, band_hz) if N > 4 * fs_hz else 0
    return _from_start(t_s, env, fs_hz, floor, settle, stop_snr, min_snr, min_growth, max_log_scatter,
                       min_duration_s, rise_i, stop_over_ambient, min_ambient_s)


def early_rise(y: np.ndarray, fs_hz: float, band_hz: tuple[float, float]) -> int:
    """Sample where the unsmoothed envelope of the first 2 s first reaches half its peak there
    (0: it starts above half). A tap in the first second shows there; so does the band-pass and
    Hilbert transform's edge effect on the first one or two samples (:func:`head_follows_decay`)."""
    raw = envelope(y[:, : int(round(2.0 * fs_hz))], fs_hz, band_hz, smooth_s=0.0)
    if raw.size <= 2:
        return 0
    k = int(np.argmax(raw))
    return int(np.flatnonzero(raw[:k + 1] >= 0.5 * raw[k])[0])


#: a tap this far into a record (and within its first 2 s) shows on the samples themselves
#: (:func:`sample_rise`): later than any release's first quarter period at the rig's lowest whirl mode
#: (1 / (4 x 1.5 Hz) = 0.17 s)
SAMPLE_RISE_S = 0.2
#: decimated samples at the record's start that the filters' edge effect may raise (:func:`sample_rise`)
EDGE_SAMPLES = 2


def sample_rise(y: np.ndarray, fs_hz: float) -> int:
    """Sample where the channels' root-sum-square amplitude first reaches half its peak over the first
    2 s, the first ``EDGE_SAMPLES`` left out (0: too short).

    The band-passed envelope of :func:`early_rise` cannot place a tap in the first second: the zero-phase
    band-pass (its high-pass at the band's lower edge rings for about a second) spreads the tap's response
    backwards, so the envelope before the tap already stands at half its peak (DEV12
    low_negative_damping 12048: a tap at 0.49 s, the envelope at 0.54-0.75 of its peak from the first
    sample). The prepared samples are only low-passed (about 0.1 s of spread at the decimated rate): before
    the tap they hold the noise, and reach half the peak within a quarter period after it (0.54 s there)."""
    y = np.atleast_2d(np.asarray(y, float))
    n = int(round(2.0 * fs_hz))
    if y.shape[1] < n or n <= EDGE_SAMPLES + 2:
        return 0
    a = np.sqrt(np.sum(y[:, EDGE_SAMPLES:n] ** 2, axis=0))
    if not a.max() > 0:
        return 0
    return EDGE_SAMPLES + int(np.flatnonzero(a >= 0.5 * a.max())[0])


#: the samples before an early rise are a tap's (not the filters' edge) when the free response
#: fitted after it, extrapolated back, misses them by more than half its own energy there while
#: they hold less energy than it (:func:`head_follows_decay`)
HEAD_MISFIT = 0.5


def head_follows_decay(y_head: np.ndarray, model_head: np.ndarray) -> tuple[bool, dict]:
    """Whether the first samples of a record (up to its early rise) belong to the free response
    fitted on the record, i.e. whether the record was released before its first sample.

    Physics: a free response that began before the record only loses energy, so back in time the
    fitted decay ``model_head`` (its poles and amplitudes extrapolated to these samples, phase
    and all) is what the record held there. The filters' edge effect lowers the *envelope* of the
    first samples (a band-pass and Hilbert transform of the record's head), not the samples
    themselves: they still follow the decay, to the noise. A tap or a release in these samples
    put the energy in later: before it the record holds only the ambient response and the noise,
    well below the extrapolated decay, which it then misses by about all of that decay's energy.
    At the decimated rate (~33 Hz) a tap 0.06 s in is one or two samples from the edge, so the
    test is on the samples' misfit, not on where the envelope rises.

    Returns (tapped, statistics): tapped when the misfit ``sum |y - m|^2`` exceeds
    ``HEAD_MISFIT`` times the model's energy ``sum |m|^2`` there and the samples hold less energy
    than the model (a mode the fit lacks adds energy instead: no tap).
    """
    y_head, model_head = np.atleast_2d(y_head), np.atleast_2d(model_head)
    e_model = float(np.sum(model_head**2))
    e_data = float(np.sum(y_head**2))
    misfit = float(np.sum((y_head - model_head) ** 2))
    ratio = misfit / e_model if e_model > 0 else 0.0
    tapped = e_model > 0 and ratio > HEAD_MISFIT and e_data < e_model
    return tapped, dict(n_samples=int(y_head.shape[1]), misfit_over_model=ratio,
                        data_over_model=e_data / e_model if e_model > 0 else None, tapped=bool(tapped))


#: the medians of a settled ambient stretch's two halves agree within this factor (:func:`_settled_level`).
#: A lightly damped mode's stationary envelope is correlated over 1 / sigma (26 s for a 0.38 % mode at
#: 1.62 Hz): halves of 110 s hold four such times each, and their medians differ by 1.5 as a matter of
#: course (DEV8 coloured_forcing 8009: 1.51, so the tap at 0.07 s was windowed over the whole 300 s
#: record, its mode split in two by the turbulence response; 1.5 was the limit). That the stretch is
#: a random process's envelope is the scatter criterion's job (a free decay with no ambient response:
#: halves 1.47, scatter far below it). Measured on the detections of DEV-DEV8 (1890 records): four
#: records change, all true early taps on the ambient response (two found that were not, DEV6
#: tap_on_ambient 6011 and DEV5 5027), and no ambient or free-decay record
SETTLED_HALVES = 2.0


def _settled_level(env, sm, head, fs, stop_over_ambient, min_ambient_s, max_log_scatter, noise_level):
    """Where a record's head decays onto a stationary ambient level, the first sample of ``env``
    below ``stop_over_ambient`` times that level (the median of the record's second half), or None.

    A tap in a record's first samples on an ambient response (DEV6 close_modes 6000: a tap 0.09 s
    into 300 s of turbulence response, 19 times its level) decays in seconds onto the ambient
    level and stays there; the decay then lasts only until that level, not until the noise floor,
    which the turbulence response never reaches. Settled means: the stretch from that sample on
    lasts at least ``min_ambient_s`` and at least as long as the decay before it, the medians
    of its two halves agree within :data:`SETTLED_HALVES`, and it is a random process's envelope:
    the log of its 1 s mean scatters about a straight line by more than ``max_log_scatter`` (the
    smooth-envelope criterion of step 4). A slow free decay with no ambient response can meet the
    first three (a 0.2 % mode at 2 Hz over 60 s: its envelope crosses 1.5 times its second half's
    median at 29 s, the halves after it differ by 1.47), never the last: its envelope is
    deterministic, a straight line in log (but for the band-pass and Hilbert transform's edge in the
    record's last 2 s, left out) - unless it is near the measurement noise, whose
    envelope scatters too (the same decay under a 20 times stronger 3 % mode at 30 dB: 0.24): the
    level must exceed ``noise_level`` (``min_snr`` times the noise floor, what an event must reach;
    6000's ambient level is 71 times its floor)."""
    level = float(np.median(sm[sm.size // 2:]))
    if level <= noise_level:
        return None
    below = np.flatnonzero(env[head:] < stop_over_ambient * level)
    if not below.size:
        return None
    k = head + int(below[0])
    rest = env[k:]
    if rest.size < max(k, min_ambient_s * fs):
        return None
    a, b = float(np.median(rest[: rest.size // 2])), float(np.median(rest[rest.size // 2:]))
    if not (a <= SETTLED_HALVES * b and b <= SETTLED_HALVES * a):
        return None
    line = _log_line(rest[: rest.size - int(round(2.0 * fs))], fs, 0.0)     # not the filters' edge at the end
    return k if line is not None and line[2] > max_log_scatter else None


#: head of a record that decays onto an ambient level (:func:`_settled_level`) over the median envelope
#: after it, for a tap at its start: the issue's weakest tap is 5 times the ambient RMS, whose envelope
#: (sqrt 2 times its RMS, plus the ambient power) is ~6 times the median ambient envelope (1.18 sigma);
#: a stationary record's start needs this much only as a rare excursion of a lightly damped mode, whose
#: envelope's median over a record of few correlation times is itself uncertain. Measured on the
#: detections of DEV-DEV8 (1890 records): true taps settling onto the ambient 4.73 (DEV6 record_length
#: 6021) and above, the one ambient record so detected 3.79 (DEV8 sample_rate 8024: a 0.23 % mode, its
#: envelope correlation time 36 s in 75 s, starting 3.8 times the rest's median); free decays with no
#: ambient level (3.3 and above) keep the threshold 3
TAP_HEAD_OVER_AMBIENT = 4.25


def _from_start(t_s, env, fs, floor, settle, stop_snr, min_snr, min_growth, max_log_scatter, min_duration_s,
                rise_i=0, stop_over_ambient=1.5, min_ambient_s=20.0):
    """Step 4: the whole record as a free response from its start, or nothing.

    Decaying and growing are judged by the rank correlation of the (1 s smoothed) envelope with
    time, which a sum of modes decaying at different rates keeps near -1 although its log is not
    a straight line; a turbulence response's wandering envelope does not. A decay onto an ambient
    level (:func:`_settled_level`) is judged, and windowed, until it reaches that level.
    """
    N = env.size
    head = max(1, int(round(1.0 * fs)))
    if N < 4 * head or env.max() < min_snr * floor:
        return []
    line = _log_line(env, fs, 2 * stop_snr * floor)
    if line is None:
        return []
    _slope, _r2, scatter = line
    ns = max(1, int(round(1.0 * fs)))
    sm = np.convolve(env, np.ones(ns) / ns, mode="valid")
    low = np.flatnonzero(sm < 2 * stop_snr * floor)
    n_dec = int(low[0]) if low.size else sm.size          # the decay until it first reaches the noise
    settled = _settled_level(env, sm, head, fs, stop_over_ambient, min_ambient_s, max_log_scatter, min_snr * floor)
    if settled is not None:
        n_dec = min(n_dec, max(settled - ns // 2, 0))       # ... or the ambient level it settles on
    rho_dec = float(_stats.spearmanr(np.arange(n_dec), sm[:n_dec])[0]) if n_dec > 8 else 0.0
    rho = float(_stats.spearmanr(np.arange(sm.size), sm)[0]) if sm.size > 8 else 0.0
    m = max(1, sm.size // 10)
    change = float(sm[-m:].mean() / max(sm[:m].mean(), 1e-300))
    head_ratio = env[:head].mean() / max(float(np.median(env[head:])), 1e-300)
    # a decay onto an ambient level is a tap on that ambient response, which the issue sizes at 5 times
    # its level and above: its head must stand out by TAP_HEAD_OVER_AMBIENT, not 3 (a lightly damped
    # mode's stationary envelope wanders that far; DEV8 sample_rate 8024, module constant)
    starts_high = head_ratio > (TAP_HEAD_OVER_AMBIENT if settled is not None else 3.0)
    if starts_high and rho_dec <= -0.7:
        kind = "start"
    elif rho >= 0.7 and change >= min_growth:
        kind = "growth"
    elif scatter <= max_log_scatter and float(np.median(env)) > min_snr * floor:
        kind = "smooth"
    else:
        return []
    below = np.flatnonzero(env < stop_snr * floor)
    below = below[below > head]
    stop_i = int(below[0]) if (kind == "start" and below.size) else N - 1
    if kind == "start" and settled is not None:
        stop_i = min(stop_i, settled)
    peak_i = int(np.argmax(env[:head]))
    # a tap in the first second: its rise shows on the unsmoothed envelope, which reaches half its
    # early peak only after the tap (the filters lower the first samples of both a little); a rise
    # within 0.05 s may be that edge effect, and is judged on the fitted decay by identify
    # (:func:`head_follows_decay`), the window starting at the record's start until then
    start_i = 0
    if rise_i > int(round(0.05 * fs)):
        start_i = min(stop_i, rise_i + int(round(settle * fs)))
    if stop_i - start_i < min_duration_s * fs:
        return []
    m = max(1, min(int(fs), (stop_i - start_i) // 4))
    decay = float(env[start_i:start_i + m].mean() / max(env[stop_i - m:stop_i].mean(), 1e-300))
    return [DecayWindow(float(t_s[0]), float(t_s[peak_i]), float(t_s[start_i]), float(t_s[stop_i]),
                        float(env.max() / floor), decay, kind, None)]


def find_decays(t_s: np.ndarray, y: np.ndarray, fs_hz: float, band_hz: tuple[float, float], *,
                kind: str = "displacement", **kwargs) -> list[DecayWindow]:
    """Free responses in a raw record: :func:`find_events` after removing the mean, estimating
    the noise floor above the band and decimating to about 8 samples per cycle of the band's top."""
    y = np.atleast_2d(np.asarray(y, float))
    lo, hi = band_hz
    yc = y - y.mean(axis=1, keepdims=True)
    psd = noise_psd_level(yc, fs_hz, above_hz=1.5 * hi)
    yd, fsd, q = lowpass_decimate(yc, fs_hz, hi, samples_per_cycle=6.0)
    td = np.asarray(t_s, float)[::q][: yd.shape[1]]
    if psd is not None:
        floor = math.sqrt(2.0 * float(np.sum(psd)) * (hi - lo))
    else:
        floor = float(np.percentile(envelope(yd, fsd, band_hz), 5))
    return find_events(td, yd, fsd, band_hz, floor, kind=kind, **kwargs)

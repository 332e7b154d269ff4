"""Spectral lines are never modes: rotor orders from the measured rpm, other narrow lines by a test.

Rotor orders
------------
The rotor's unbalance (1P), the blade passage (3P for the thesis's 3-bladed propeller) and their
harmonics are sinusoids locked to the rotor angle. With the measured rotor speed ``rpm(t)`` the
angle is ``phi(t) = 2 pi int rpm / 60 dt``, and each order ``n`` is ``Re(c_n(t) e^{i n phi(t)})``
with a slowly varying complex amplitude. :func:`remove_rotor_orders` fits and subtracts
``cos(n phi) P_k(t)``, ``sin(n phi) P_k(t)`` (``P_k`` Legendre polynomials over the record, degree
``amplitude_degree``) for every order whose line stands out of the spectrum, by linear least
squares: a drifting rotor speed moves the line, the model follows it.

Other narrow lines: a stationary sinusoid against a mode
--------------------------------------------------------
A line (an electrical pickup, a fan, a forcing at a fixed frequency) is a sinusoid of constant
amplitude and phase over the record. A lightly damped mode's spectral peak can be just as narrow,
but the mode is not stationary in that sense: in ambient data its complex amplitude diffuses (the
modal coordinate is an Ornstein-Uhlenbeck process with correlation time ``1 / |sigma|``), after a
tap it decays (or grows), and it jumps at the tap. :func:`stationary_line_test` asks exactly that:

1. the record is cut into ``J`` segments of length ``T_s``; on each, the complex amplitude
   ``a_jc`` at the candidate frequency ``f0`` (its least-squares sinusoid, the DFT at ``f0``) on
   each channel ``c``; a common frequency error is removed by de-rotating the segments by the mean
   phase step between neighbours;
2. the scatter a stationary background would give: the same amplitudes at ``f0 +- k / T_s``,
   k = 2..5 (where a line at ``f0`` has exactly no leakage), ``v_c`` the median over these eight
   frequencies of the mean ``|a|^2`` (the median: one of them may fall on another line or mode);
3. ``Q = sum_jc |a_jc - mean_j a_jc|^2 / v_c``; for a line in a smooth stationary background
   ``2 Q`` is chi-square with ``2 L (J - 1) - 1`` degrees of freedom. The candidate is a line when
   ``Q`` is below the ``1 - alpha`` quantile (``alpha = 1e-3``) and it stands out of the background.

Where the boundary lies. For a mode driven by turbulence, with segment amplitude variance ``q``
(the peak) over the background ``v``, ``E[Q] ~ L (J - 1) + J q / v (1 - rho)`` with ``rho`` the
mean correlation of the modal amplitude between segments, ``~ 1 - |sigma| T / 3`` for
``|sigma| T << 1``. A 0.1 % mode at 2 Hz in 60 s (``|sigma| T = 0.75``, ``1 - rho ~ 0.25``) with
its peak 20 dB above the background gives ``Q ~ 200`` against a threshold of 28.5 (L = 2, J = 8):
a mode. Measured on 40 seeds at 30 dB: the smallest ``Q`` of a 0.1 % mode at 2 Hz is 26 times the
threshold over 60 s and 9.7 times over 30 s (median 97 and 32 times); none was called a line. After a tap the amplitude decays by ``e^{sigma T}`` (0.05 % at 2 Hz over 60 s: by 32 %),
far beyond the noise of a tap response. The test cannot tell a line from a mode whose amplitude
does not change over the record: exactly zero damping, no turbulence and no tap inside the record
(a release at the first sample of an undamped mode), which a tunnel does not produce.
``tests/analysis/test_lines.py`` pins both sides.

Next to a mode. A line on the skirt of a mode's peak, inside the segment bin around it, takes that
mode's scatter for its own (the references 2-5 bins out see less of it) and passes for a mode. An
undamped-looking ambient mode is tested again once the modes are known
(:mod:`whirlrig.analysis.ambient`, step 7), with segments long enough (fewer) for every identified
neighbour to be 3 segment bins away; where fewer than 3 segments are left the record cannot tell.
A 0.1 % (0.05 %) mode 2-10 % from a stronger 0.4-0.6 % one over 60-300 s is never a line that way (10 seeds
each, smallest Q 2.2 times the threshold, ``tests/analysis/test_identify_round4_peaks.py``).

In the preparation (:func:`remove_stationary_lines`) a candidate that fails is tested twice more, and is
a line if either retest says so: with segments long enough for every stronger candidate that failed
(a lightly damped mode) to be 3 segment bins away (:func:`_beside_stronger_peaks`), and on
Hann-weighted segments, whose sidelobes fall off as ``1 / k^3`` against the rectangular window's ``1 / k``
(:func:`_hann_retest`). Both only ever turn a failed test into a line; a 0.1 % and a 0.05 % mode in
turbulence over 30 s stay modes on Hann segments (20 seeds: smallest Q 2.3 times the threshold,
``tests/analysis/test_identify_round11_lines11.py``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy import optimize as _opt
from scipy import signal as _sig
from scipy import stats as _stats

__all__ = ["rotor_angle", "remove_rotor_orders", "LineTest", "stationary_line_test", "line_candidates",
           "remove_stationary_lines"]


def rotor_angle(t_s: np.ndarray, rpm) -> np.ndarray:
    """Rotor angle [rad] at ``t_s`` from a constant or sampled rotor speed [rpm] (trapezoidal integral)."""
    t = np.asarray(t_s, float)
    r = np.broadcast_to(np.asarray(rpm, float), t.shape)
    w = r * (2 * math.pi / 60.0)
    return np.concatenate([[0.0], np.cumsum(0.5 * (w[1:] + w[:-1]) * np.diff(t))])


def _legendre_basis(n: int, degree: int) -> np.ndarray:
    x = np.linspace(-1.0, 1.0, n)
    return np.polynomial.legendre.legvander(x, degree)       # (n, degree + 1)


def _order_present(spec: np.ndarray, df: float, f: float, spread_hz: float, min_db: float) -> bool:
    """A rotor order at ``f`` [Hz] stands ``min_db`` above the spectrum's local median."""
    i0 = int(round(f / df))
    w = max(2, int(math.ceil(spread_hz / df)))
    lo, hi = max(i0 - 40 * w, 1), min(i0 + 40 * w, spec.size - 1)
    if hi - lo < 8 or i0 >= spec.size - 1:
        return False
    peak = float(np.max(spec[max(i0 - w, 1):min(i0 + w + 1, spec.size)]))
    return peak > 10 ** (min_db / 10) * float(np.median(spec[lo:hi]))


def remove_rotor_orders(t_s: np.ndarray, y: np.ndarray, fs_hz: float, rpm, *, f_range_hz: tuple[float, float],
                        max_order: int = 40, amplitude_degree: int = 0, min_db: float = 8.0):
    """Subtract the rotor orders ``n rpm / 60`` inside ``f_range_hz`` that stand out (module docstring).

    Returns
    -------
    y_clean : ndarray (L, N)
    orders : list of (order, mean frequency [Hz])
    """
    y = np.atleast_2d(np.asarray(y, float))
    L, N = y.shape
    phi = rotor_angle(t_s, rpm)
    rpm_arr = np.broadcast_to(np.asarray(rpm, float), (N,))
    f1 = float(np.mean(rpm_arr)) / 60.0
    if not (f1 > 0):
        return y, []
    spread = (float(np.max(rpm_arr)) - float(np.min(rpm_arr))) / 60.0 + fs_hz / N
    spec = np.sum(np.abs(np.fft.rfft(y * np.hanning(N)[None, :], axis=1)) ** 2, axis=0)
    df = fs_hz / N
    found = []
    for n in range(1, max_order + 1):
        f = n * f1
        if f > min(f_range_hz[1], 0.45 * fs_hz):
            break
        if f >= f_range_hz[0] and _order_present(spec, df, f, n * spread, min_db):
            found.append(n)
    if not found:
        return y, []
    P = _legendre_basis(N, amplitude_degree)
    cols = [g(n * phi)[:, None] * P for n in found for g in (np.cos, np.sin)]
    B = np.hstack(cols)
    k = B.shape[1]
    if amplitude_degree > 0:
        half = (float(np.max(rpm_arr)) - float(np.min(rpm_arr))) / 120.0      # 1P's swept half-range [Hz]
        B = np.hstack([B] + _protected_columns(y, fs_hz, f_range_hz, [n * f1 for n in found],
                                               [n * half for n in found], N))
    coef, *_ = np.linalg.lstsq(B, y.T, rcond=None)
    return y - (B[:, :k] @ coef[:k]).T, [(n, n * f1) for n in found]


#: a narrow peak within this many bins of 1 / T of a drifting order (beyond its swept range) is fitted
#: with it (:func:`_protected_columns`)
PROTECT_REACH = 20.0


def _protected_columns(y: np.ndarray, fs_hz: float, f_range_hz, orders_hz, spreads_hz, n: int) -> list:
    """Constant-amplitude sinusoids at the record's other narrow peaks in ``f_range_hz``, fitted with the
    orders and not subtracted (:func:`remove_rotor_orders`).

    An order whose amplitude may drift (``cos(n phi) P_k(t)``, k <= degree) is no longer orthogonal to
    a stationary line a few bins of 1 / T away: the least squares lend part of the line to the order's
    envelope, and what is subtracted with the order is a slowly modulated piece of the line, which leaves
    the line's segment amplitudes scattered (DEV10 rotor_lines_drift 10073: a 4.946 Hz line 0.136 Hz =
    8 / T from a drifting 1P at 4.810 Hz over 60 s; after the quadratic-envelope order subtraction its
    line-test statistic was 109 against 27.7, with degree 0 23, and the line was reported as a mode at
    -0.012 %). Fitted jointly as its own constant sinusoid the line keeps what is its own (statistic
    14.7). A narrow peak within an order's swept range (``spreads_hz`` either side, 2 / T more) is that
    order itself and is not protected."""
    T = n / fs_hz
    cands = line_candidates(y, fs_hz, f_range_hz, max_lines=12)
    keep = [f for f in cands if all(abs(f - fo) > s + 2.0 / T for fo, s in zip(orders_hz, spreads_hz))
            and any(abs(f - fo) <= s + PROTECT_REACH / T for fo, s in zip(orders_hz, spreads_hz))]
    t = np.arange(n) / fs_hz
    return [np.column_stack([np.cos(2 * np.pi * f * t), np.sin(2 * np.pi * f * t)]) for f in keep]


@dataclass(frozen=True)
class LineTest:
    """Result of :func:`stationary_line_test` (module docstring).

    ``statistic`` Q, ``threshold`` its critical value, ``dof``; ``is_line``: stationary and above
    the background (``power_over_background`` = |mean amplitude|^2 / v summed over channels);
    ``amplitude``: the mean complex amplitude per channel (``y ~ Re(a e^{i w t})``, phases at the
    segments' starts), from which the line's whirl sense follows.
    """

    frequency_hz: float
    statistic: float
    threshold: float
    dof: int
    power_over_background: float
    n_segments: int
    is_line: bool
    amplitude: tuple = ()

    def to_dict(self) -> dict:
        out = {k: (float(v) if isinstance(v, (float, np.floating)) else v) for k, v in self.__dict__.items()
               if k != "amplitude"}
        out["amplitude"] = [float(abs(a)) for a in self.amplitude]
        out["phase_deg"] = [float(np.degrees(np.angle(a))) for a in self.amplitude]
        return out


def _segment_amplitudes(y: np.ndarray, fs: float, f: np.ndarray, J: int, hann: bool = False) -> np.ndarray:
    """Complex amplitudes (len(f), J, L) of the sinusoids at ``f`` on J equal segments (``hann``: each
    segment weighted by the periodic Hann window, normalised so that a line's amplitude is kept)."""
    L, N = y.shape
    ns = N // J
    seg = y[:, : ns * J].reshape(L, J, ns)
    seg = seg - seg.mean(axis=2, keepdims=True)
    t = np.arange(ns * J).reshape(J, ns) / fs
    w = 0.5 - 0.5 * np.cos(2 * np.pi * np.arange(ns) / ns) if hann else np.ones(ns)
    E = np.exp(-2j * np.pi * f[:, None, None] * t[None, :, :]) * w[None, None, :]     # (F, J, ns)
    return (2.0 / float(np.sum(w))) * np.einsum("ljn,fjn->fjl", seg, E)


def stationary_line_test(y: np.ndarray, fs_hz: float, f0_hz: float, *, n_segments: int = 8,
                         alpha: float = 1e-3, min_power_over_background: float = 10.0,
                         neighbours=(), hann: bool = False) -> LineTest | None:
    """Is the component at ``f0_hz`` a stationary line? (module docstring). None: too short to test.

    ``neighbours``: frequencies [Hz] of identified modes near ``f0_hz``. A neighbour's peak inside
    the candidate's segment bin is scatter at ``f0_hz`` that the references farther out do not see
    (a line on a mode's skirt passes for a mode): the segments are made long enough for every
    neighbour to be 3 segment bins (``3 / T_s``) away, fewer of them; None if fewer than 3 are left
    (the record cannot tell a line there from a mode).

    ``hann``: the segments' amplitudes through the periodic Hann window instead of the rectangular one
    (:func:`_hann_retest`); a line still has no leakage at the references, 2-5 segment bins out."""
    y = np.atleast_2d(np.asarray(y, float))
    L, N = y.shape
    T = N / fs_hz
    J = int(min(n_segments, math.floor(T / max(4.0, 10.0 / f0_hz)),
                *(math.floor(T * abs(f - f0_hz) / 3.0) for f in neighbours)))
    if J < 3:
        return None
    Ts = (N // J) / fs_hz
    offs = np.array([0.0, -5.0, -4.0, -3.0, -2.0, 2.0, 3.0, 4.0, 5.0]) / Ts
    a = _segment_amplitudes(y, fs_hz, f0_hz + offs, J, hann)              # (9, J, L)
    keep = _quiet_segments(a[1:])
    if keep.size < 3:
        return None
    a = a[:, keep]
    J = int(keep.size)
    a0 = a[0]
    # the common frequency error from the phase steps between neighbouring kept segments (a left-out
    # segment between two kept ones: their step spans two segments)
    gaps = np.diff(keep)
    step = np.sum(a0[1:] * np.conj(a0[:-1]) * (gaps == 1)[:, None])
    rot = np.angle(step) if abs(step) > 0 else 0.0
    a0 = a0 * np.exp(-1j * rot * keep)[:, None]
    ref = a[1:] - a[1:].mean(axis=1, keepdims=True)
    # the median over the reference frequencies: one of them may sit on another line or mode;
    # the median of a mean of J exponential ordinates is close to its mean for J >= 3
    v = np.median(np.mean(np.abs(ref) ** 2, axis=1), axis=0) * J / (J - 1)
    v = np.maximum(v, 1e-300)
    mean = a0.mean(axis=0)
    Q = float(np.sum(np.abs(a0 - mean[None, :]) ** 2 / v[None, :]))
    dof = 2 * L * (J - 1) - 1
    thr = float(_stats.chi2.ppf(1 - alpha, dof) / 2)
    pob = float(np.sum(np.abs(mean) ** 2 / v))
    rot = _phase_slope(a[0], keep, rot)
    return LineTest(float(f0_hz + rot / (2 * np.pi * Ts)), Q, thr, dof, pob, J,
                    bool(Q <= thr and pob >= min_power_over_background), tuple(complex(x) for x in mean))


def _phase_slope(a0: np.ndarray, keep: np.ndarray, rot0: float) -> float:
    """The line's phase advance per segment [rad]: the least-squares linear phase over all kept segments.

    ``rot0``, the angle of the summed steps between neighbouring segments, telescopes for a line of
    constant amplitude to ``(phi_J - phi_1) / (J - 1)``: it rests on the first and last segments alone.
    The least-squares fit ``max_d sum_c |sum_j a_jc e^{-i d j}|^2`` (the periodogram of the segment
    sequence, the maximum-likelihood slope for equal noise in every segment) weighs every segment; the
    segments left out as transients (:func:`_quiet_segments`) stay out. A line's frequency enters its
    subtraction: an error ``df`` leaves the beat ``2 A sin(pi df T)``, ``A pi df T`` over the record,
    which an ERA/SSI fit reads as an undamped pole beside the line (DEV8 rotor_lines_drift 8019: a
    5.3234 Hz line 1046 times its background over 120 s, 7 segments, the summed steps 0.020 / T high,
    left 6 % of its amplitude, 1.8 times the background's, reported as a 5.30 Hz mode at 0.004 %; the fit
    is 0.001 / T off). On the DEV10 rotor_lines_drift records' lines above 50 times their background the
    rms error fell 0.014 -> 0.007 / T (the whole record's Hann-windowed periodogram maximum: 0.014 / T,
    biased by a tap's or release's response in the middle of the record). The search stays within
    +-0.5 rad of ``rot0``, inside the main lobe of the segment sequence's periodogram (2 pi / J)."""
    if keep.size < 3:
        return rot0
    idx = keep.astype(float)

    def neg_power(d: float) -> float:
        return -float(np.sum(np.abs(np.sum(a0 * np.exp(-1j * d * idx)[:, None], axis=0)) ** 2))

    res = _opt.minimize_scalar(neg_power, bounds=(rot0 - 0.5, rot0 + 0.5), method="bounded",
                               options={"xatol": 1e-6})
    return float(res.x) if res.fun <= neg_power(rot0) else rot0


#: a segment whose reference power exceeds the median segment's this many times at every reference
#: frequency holds a broadband transient (:func:`_quiet_segments`)
TRANSIENT_OVER_BACKGROUND = 10.0


def _quiet_segments(ref: np.ndarray) -> np.ndarray:
    """Indices of the segments whose reference amplitudes ``ref`` (F, J, L) show no broadband transient.

    A stationary background has the same variance in every segment. A transient - a tap's impulse
    in an accelerometer record, broadband - raises the reference amplitudes of the one segment that
    holds it at every offset; in the mean over segments it stands for the background of all of them,
    and ``Q`` (the scatter at ``f0`` over that background) shrinks by the factor it is inflated.
    Measured on the coverage study's settled 30 s windows of the twin at 11.5 m/s (2.5 x turbulence,
    the window starting at the tap): the tap's segment held 900-1300 times the others' reference power,
    the 0.45 % backward mode's Q came out 13-23 against a threshold of 21.9 and 2 of 40 windows
    reported it as a line; without that segment its Q is 390-700. That segment tells nothing about
    stationarity against a background it does not share, and is left out (of the mode's scatter and
    of the reference).

    Broadband means at every reference frequency (each of them ``TRANSIENT_OVER_BACKGROUND`` times
    that frequency's median segment; by chance, for exponential ordinates, ~(e^-7)^8). The head of a
    free decay is not: it raises the references on its mode's side, its skirt falling off with the
    distance, and the segments after it still hold some of it; left out, the line beside it was
    tested against a background its scatter does not share (DEV8 rotor_lines_drift 8027: the 1.452 Hz
    line 0.6 Hz from a released 1.34 % mode, its head segment 12.5 times the median reference power,
    Q 12.8 -> 25.1 against 24.9 with the head left out; the record then lost its free decay)."""
    pw = np.sum(np.abs(ref) ** 2, axis=2)                               # (F, J)
    med = np.median(pw, axis=1, keepdims=True)
    if not np.all(med > 0):
        return np.arange(pw.shape[1])
    return np.flatnonzero(~np.all(pw > TRANSIENT_OVER_BACKGROUND * med, axis=0))


def line_candidates(y: np.ndarray, fs_hz: float, band_hz: tuple[float, float], *, max_lines: int = 6,
                    min_prominence_db: float = 12.0, max_width_bins: float = 3.0) -> list[float]:
    """Narrow peaks of the channel-summed spectrum in the band [Hz] (Hann window, 4x zero padding).

    A candidate rises ``min_prominence_db`` above the median of the spectrum within +-40 bins and
    falls to half its height within ``max_width_bins`` bins of the record (1 / T) on both sides.
    """
    y = np.atleast_2d(np.asarray(y, float))
    L, N = y.shape
    pad = 4
    nfft = pad * N
    spec = np.sum(np.abs(np.fft.rfft((y - y.mean(axis=1, keepdims=True)) * np.hanning(N)[None, :], nfft, axis=1)) ** 2,
                  axis=0)
    df = fs_hz / nfft
    i_lo, i_hi = max(int(band_hz[0] / df), 2), min(int(band_hz[1] / df), spec.size - 2)
    if i_hi - i_lo < 16:
        return []
    seg = 10 * np.log10(spec[i_lo:i_hi] + 1e-300)
    # a first cut on the peaks' topographic prominence (cheap), the median test on the survivors
    pk, _props = _sig.find_peaks(seg, distance=2 * pad, prominence=0.5 * min_prominence_db)
    peaks = pk + i_lo
    out = []
    w = int(math.ceil(max_width_bins * pad))
    for i in peaks:
        lo, hi = max(i - 40 * pad, 1), min(i + 40 * pad, spec.size - 1)
        med = float(np.median(spec[lo:hi]))
        if spec[i] < 10 ** (min_prominence_db / 10) * med:
            continue
        left, right = spec[max(i - w, 1):i], spec[i + 1:i + w + 1]
        if left.size == 0 or right.size == 0 or left.min() > 0.5 * spec[i] or right.min() > 0.5 * spec[i]:
            continue
        a, b, c = np.log(spec[i - 1:i + 2] + 1e-300)
        den = a - 2 * b + c
        d = 0.5 * (a - c) / den if den != 0 else 0.0
        out.append((float(spec[i] / med), float((i + d) * df)))
    out.sort(reverse=True)
    kept: list[float] = []
    for _p, f in out:               # a weaker peak within 8 / T of a stronger one is its sidelobe
        if all(abs(f - g) > 8.0 * fs_hz / N for g in kept):
            kept.append(f)
    return kept[:max_lines]


#: a stronger peak that failed the line test is a neighbour whose leakage can make a line fail
#: (:func:`_beside_stronger_peaks`) when its segments' power is this many times the background
NEIGHBOUR_OVER_BACKGROUND = 100.0


def _segment_power(r: LineTest) -> float:
    """The mean power of a tested peak's segment amplitudes over the background, summed over channels:
    the mean amplitude's (``power_over_background``) and the scatter's (``statistic / n_segments``)."""
    return r.power_over_background + r.statistic / r.n_segments


def _beside_stronger_peaks(y: np.ndarray, fs_hz: float, f0: float, res: LineTest, stronger: list,
                           alpha: float) -> LineTest:
    """The line test of ``f0`` again with longer segments where a stronger narrow peak that is no line
    (a lightly damped mode) lies within 3 segment bins of it (``neighbours``, module docstring "Next to
    a mode"); the first test ``res`` where there is none, where the record is too short for 3 such
    segments, or where the retest does not find a line either.

    A line 1-2 segment bins from a mode 20-30 dB stronger takes the mode's leakage through the
    rectangular window's sidelobes (-13 dB at 1.5 bins) for scatter of its own, which the references
    2-5 bins out see less of. Left in the data, that line hid the free decay's start from the detection
    and biased the backward mode's fit (DEV11 rotor_lines_drift 11076: the 1.819 Hz line 0.19 Hz =
    1.4 bins of 7.5 s from the 0.27 % mode at 2.010 Hz, Q 142 against 27.7, the record identified as
    ambient and the mode read at 0.144 %; 11087: the 2.178 Hz line 0.235 Hz from the 0.29 % mode at
    2.414 Hz, Q 58 against 27.7, read 0.73 %). Both records pass with the lines subtracted at their
    true frequencies. The neighbour is only a stronger peak that failed the test itself: a line beside
    a weaker peak does not take that peak's leakage for its own, and a peak that is a line leaves
    nothing (it is subtracted).

    And only a peak 20 dB above the background (:data:`NEIGHBOUR_OVER_BACKGROUND`, its segments' power
    :func:`_segment_power`): the rectangular window leaks -13 to -18 dB of it 1-2 bins out, which is then
    above the background; a weaker one's leakage is not what made the candidate fail. Two spikes of one
    broad peak are not a mode and a line beside it: over 300 s the 0.67 % backward mode's periodogram
    (0.012 Hz half-wide, 3.6 bins of 1 / T) held candidates at 1.756 and 1.786 Hz, 26 times the
    background (DEV9 acceleration 9023); tested with 100 s segments the weaker one had the mode's peak
    in its references, passed as a line, was subtracted and the mode read at 1.34 %."""
    T = y.shape[1] / fs_hz
    J0 = res.n_segments
    near = [g for g in stronger if math.floor(T * abs(g - f0) / 3.0) < J0]
    if not near:
        return res
    again = stationary_line_test(y, fs_hz, f0, alpha=alpha, neighbours=near)
    return again if again is not None and again.is_line else res


def _hann_retest(y: np.ndarray, fs_hz: float, f0: float, res: LineTest, alpha: float) -> LineTest:
    """The line test of ``f0`` again on Hann-weighted segments; the first test ``res`` unless it finds a line.

    The rectangular window's sidelobes fall off as ``1 / k`` (k segment bins): a strong response a few
    bins away that changes from segment to segment (a tap's or release's decay, in a free decay over the
    measurement noise alone) leaks into the candidate's segment amplitudes and into the references on
    its side more than into those on the other, and the scatter at ``f0`` can exceed the references'
    median; a strong line's ``Q`` then lands just above the threshold (DEV11 rotor_lines_drift 11086:
    the 5.967 Hz line 1300 times its background, Q 27.9 against 24.9, reported as a mode at -0.000 %;
    DEV10 10092: the 2.594 Hz line 19000 times its background, Q 43 against 18.8, 0.6 Hz from the tapped
    1.49 % mode, left in the data with both modes lost; both pass with the lines subtracted at their true
    frequencies). The Hann window's sidelobes fall off as ``1 / k^3`` and a line at ``f0`` still leaks
    nothing into the references (2-5 bins out: the periodic window's transform vanishes at every integer
    bin beyond the first), so the statistic has the same chi-square law; with it these lines' Q are 17.6
    and 8.6. Its main lobe is twice as wide (+-2 bins): a neighbour 1-2 bins away leaks more (the
    DEV10 10073 line 1 bin from a drifting 1P: Q 16 rectangular, 669 Hann), which is why the rectangular
    test comes first and is kept unless this one finds a line. A mode is not made a line: its own
    segment amplitudes diffuse (or decay) whatever the weighting, and the references, farther from its
    peak in Hann terms, see less of it (a 0.27 % backward mode: Q 1960 rectangular, 282000 Hann)."""
    again = stationary_line_test(y, fs_hz, f0, alpha=alpha, hann=True)
    return again if again is not None and again.is_line else res


def remove_stationary_lines(y: np.ndarray, fs_hz: float, band_hz: tuple[float, float], *,
                            alpha: float = 1e-3) -> tuple[np.ndarray, list[LineTest]]:
    """Test each narrow peak in the band; subtract those that are stationary lines (least squares).

    Returns the cleaned signals and every test made (lines and modes).
    """
    y = np.atleast_2d(np.asarray(y, float))
    cands = line_candidates(y, fs_hz, band_hz)
    first = [stationary_line_test(y, fs_hz, f0, alpha=alpha) for f0 in cands]
    tests = []
    for i, (f0, res) in enumerate(zip(cands, first)):
        if res is None:
            continue
        if not res.is_line:
            res = _beside_stronger_peaks(y, fs_hz, f0, res, [g for g, r in zip(cands[:i], first[:i])
                                                               if r is not None and not r.is_line
                                                               and _segment_power(r) >= NEIGHBOUR_OVER_BACKGROUND],
                                         alpha)
        if not res.is_line:
            res = _hann_retest(y, fs_hz, f0, res, alpha)
        tests.append(res)
    lines = [r.frequency_hz for r in tests if r.is_line]
    if lines:
        t = np.arange(y.shape[1]) / fs_hz
        B = np.column_stack([g(2 * np.pi * f * t) for f in lines for g in (np.cos, np.sin)] + [np.ones(t.size)])
        coef, *_ = np.linalg.lstsq(B, y.T, rcond=None)
        y = y - (B[:, :-1] @ coef[:-1]).T
    return y, tests


"""Logarithmic decrement of free decays: peak and Hilbert-envelope fits per mode.

For each mode (a starting frequency from the spectrum or from another method)
and each channel:

1. zero-phase Butterworth band-pass around the mode, half-width
   ``bandwidth_rel * f`` but at most 45 % of the distance to a neighbour mode;
2. trim at both ends by the filter's settling time (``settle_cycles`` / half
   bandwidth);
3. stop where the envelope falls below ``stop_snr`` times the in-band noise
   level (the noise bias of the log of the peaks grows as the SNR drops);
4. least-squares fit of ``ln |peak|`` against the peak times (every extremum
   of both signs, parabolically interpolated), weighted by the peak height
   squared (``var ln(a + n) ~ var n / a^2``): the slope is the decay rate
   ``sigma``; the same fit on the log of the Hilbert envelope is kept as a
   cross-check;
5. frequency from the slope of the unwrapped phase of the analytic signal;
6. the channels are combined by inverse-variance weighting; ``zeta =
   -sigma / sqrt(sigma^2 + omega^2)``.

The std of each fit is the least-squares one, inflated for the correlation of
neighbouring peaks (the band-pass makes the noise on successive peaks
correlated) by ``sqrt(1 + 2 sum rho_k)`` from the residual autocorrelation.

References
----------
Inman, D. J. (2014). Engineering Vibration, 4th ed., Pearson (logarithmic
decrement, Section 1.6).
Feldman, M. (2011). Hilbert transform in vibration analysis. Mech. Syst.
Signal Process. 25(3), 735-802 (envelope and instantaneous frequency).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Sequence

import numpy as np
from scipy import signal as _sig

from .preprocess import bandpass

__all__ = ["LogdecEstimate", "spectral_peaks", "logdec"]


@dataclass(frozen=True, eq=False)
class LogdecEstimate:
    """Log-decrement estimate of one mode.

    Attributes
    ----------
    frequency_hz, damping_ratio : float
        Damped frequency [Hz] and damping ratio [-] (peak fit).
    frequency_std_hz, damping_ratio_std : float
        Their std from the fits, combined over channels.
    decay_rate_1_s : float
        ``sigma`` [1/s] (negative when decaying).
    envelope_damping_ratio : float
        Damping ratio from the Hilbert-envelope fit (cross-check).
    window_s : (float, float)
        Fitted window [s].
    n_peaks : int
        Peaks used (all channels).
    shape : ndarray complex (L,)
        Complex amplitude of each channel at the window start, from the
        analytic signals (for the whirl direction).
    lam : complex
        ``sigma + i omega`` [1/s].
    """

    frequency_hz: float
    damping_ratio: float
    frequency_std_hz: float
    damping_ratio_std: float
    decay_rate_1_s: float
    envelope_damping_ratio: float
    window_s: tuple
    n_peaks: int
    shape: np.ndarray = field(repr=False)
    lam: complex = 0j


def spectral_peaks(y: np.ndarray, fs_hz: float, band_hz: tuple[float, float], *, max_peaks: int = 4,
                   min_prominence_db: float = 10.0) -> list[float]:
    """Frequencies [Hz] of the strongest peaks of the summed channel PSD in ``band_hz``.

    Welch PSD with segments of a quarter of the record (at least 8 s), peaks
    with at least ``min_prominence_db`` prominence over their surroundings,
    refined by parabolic interpolation of the log PSD, strongest first.
    """
    y = np.atleast_2d(y)
    n = y.shape[1]
    nper = int(min(n, max(n // 4, 8 * fs_hz)))
    f, p = _sig.welch(y, fs=fs_hz, nperseg=nper, nfft=max(nper, 4 * nper), axis=-1)
    ps = 10 * np.log10(np.sum(p, axis=0) + 1e-300)
    sel = (f >= band_hz[0]) & (f <= band_hz[1])
    idx0 = np.flatnonzero(sel)
    if idx0.size < 3:
        return []
    pk, props = _sig.find_peaks(ps[idx0], prominence=min_prominence_db)
    out = []
    for j in np.argsort(props["prominences"])[::-1][:max_peaks]:
        i = idx0[pk[j]]
        if 0 < i < f.size - 1:
            a, b, c = ps[i - 1], ps[i], ps[i + 1]
            den = a - 2 * b + c
            d = 0.5 * (a - c) / den if den != 0 else 0.0
            out.append(float(f[i] + d * (f[1] - f[0])))
        else:
            out.append(float(f[i]))
    return out


def _wls_line(x, y, w):
    """Weighted least-squares line; returns slope, intercept, slope std (residual-scaled, correlation-inflated)."""
    W = w / w.sum()
    xm = np.sum(W * x)
    ym = np.sum(W * y)
    sxx = np.sum(W * (x - xm) ** 2)
    slope = np.sum(W * (x - xm) * (y - ym)) / sxx
    icpt = ym - slope * xm
    r = y - (icpt + slope * x)
    n = x.size
    if n <= 2:
        return slope, icpt, float("inf")
    s2 = np.sum(w * r**2) / (n - 2)
    var = s2 / np.sum(w * (x - xm) ** 2)
    # inflation for correlated residuals (successive peaks share band-passed noise)
    rw = r * np.sqrt(w)
    rw = rw - rw.mean()
    c0 = np.dot(rw, rw)
    infl = 1.0
    if c0 > 0:
        rho = [np.dot(rw[:-k], rw[k:]) / c0 for k in range(1, min(4, n - 1))]
        infl = max(1.0, 1.0 + 2.0 * sum(rho))
    return float(slope), float(icpt), float(math.sqrt(var * infl))


def _peaks(x, t, min_dist):
    """Extrema of both signs with parabolic interpolation: times and |heights|."""
    out_t, out_a = [], []
    for s in (1.0, -1.0):
        idx, _ = _sig.find_peaks(s * x, distance=max(1, min_dist))
        for i in idx:
            if 0 < i < x.size - 1:
                a, b, c = s * x[i - 1], s * x[i], s * x[i + 1]
                den = a - 2 * b + c
                d = 0.5 * (a - c) / den if den != 0 else 0.0
                out_t.append(t[i] + d * (t[1] - t[0]))
                out_a.append(b - 0.25 * (a - c) * d)
    order = np.argsort(out_t)
    return np.asarray(out_t)[order], np.abs(np.asarray(out_a))[order]


def logdec(t_s: np.ndarray, y: np.ndarray, fs_hz: float, frequencies_hz: Sequence[float], *,
           noise_psd: np.ndarray | None = None, bandwidth_rel: float = 0.25, settle_cycles: float = 1.5,
           stop_snr: float = 6.0, min_peaks: int = 8) -> list[LogdecEstimate]:
    """Log-decrement estimate of each mode of a free decay (steps in the module docstring).

    Parameters
    ----------
    t_s : ndarray (N,)
        Sample times [s] of the free-decay window.
    y : ndarray (L, N)
        Channels (offset removed). At least ~20 samples per cycle of the
        highest mode give accurate peak heights.
    fs_hz : float
        Sample rate [Hz].
    frequencies_hz : sequence of float
        Starting frequency of each mode [Hz].
    noise_psd : ndarray (L,), optional
        One-sided white-noise PSD of each channel [unit^2/Hz] for the stop
        criterion; default: estimated from the last 20 % of the band-passed
        window.
    bandwidth_rel : float
        Half-width of the band-pass relative to the mode frequency.
    settle_cycles : float
        Trim at each end, in units of ``1 / half-bandwidth`` [s].
    stop_snr : float
        Envelope over in-band noise rms where the fit stops.
    min_peaks : int
        Channels with fewer usable peaks are skipped.

    Returns
    -------
    list of LogdecEstimate (modes where no channel had enough peaks are left out).
    """
    t = np.asarray(t_s, float)
    y = np.atleast_2d(np.asarray(y, float))
    L, N = y.shape
    freqs = sorted(float(f) for f in frequencies_hz)
    out = []
    for k, f0 in enumerate(freqs):
        gaps = [abs(f0 - g) for j, g in enumerate(freqs) if j != k]
        hb = bandwidth_rel * f0
        if gaps:
            hb = min(hb, 0.45 * min(gaps))
        lo, hi = max(f0 - hb, 0.05 * f0), f0 + hb
        xb = bandpass(y, fs_hz, lo, hi, order=3)
        xa = _sig.hilbert(xb, axis=-1)
        env = np.abs(xa)
        trim = int(round(settle_cycles / hb * fs_hz))
        i0, i1 = trim, N - trim
        if i1 - i0 < 4 * fs_hz / f0:
            continue
        sig_est, sig_std, om_est, om_std, env_sig, npk = [], [], [], [], [], 0
        i_stop_all = i0
        ncyc = max(1, int(round(fs_hz / f0)))
        for c in range(L):
            if noise_psd is not None:
                nrms = math.sqrt(max(noise_psd[c], 0.0) * 2 * hb)
            else:
                tail = xb[c, int(0.8 * N):i1]
                nrms = float(np.std(tail)) if tail.size else 0.0
            es = np.convolve(env[c], np.ones(ncyc) / ncyc, mode="same")
            thr = stop_snr * math.sqrt(2) * nrms
            below = np.flatnonzero(es[i0:i1] < thr)
            i_stop = i0 + int(below[0]) if below.size else i1
            if i_stop - i0 < min_peaks * ncyc / 2:
                continue
            i_stop_all = max(i_stop_all, i_stop)
            tt = t[i0:i_stop]
            pt, pa = _peaks(xb[c, i0:i_stop], tt, int(0.35 * fs_hz / f0))
            ok = pa > 0
            pt, pa = pt[ok], pa[ok]
            if pt.size < min_peaks:
                continue
            s, _b, s_std = _wls_line(pt - t[0], np.log(pa), pa**2)
            # Hilbert envelope, about 4 samples per cycle
            step = max(1, ncyc // 4)
            te = tt[::step] - t[0]
            ee = env[c, i0:i_stop:step]
            se, _be, _se_std = _wls_line(te, np.log(ee), ee**2)
            ph = np.unwrap(np.angle(xa[c, i0:i_stop:step]))
            w_, _p, w_std = _wls_line(te, ph, ee**2)
            sig_est.append(s)
            sig_std.append(s_std)
            om_est.append(w_)
            om_std.append(w_std)
            env_sig.append(se)
            npk += pt.size
        if not sig_est:
            continue
        ws = 1.0 / np.maximum(np.square(sig_std), 1e-300)
        sigma = float(np.sum(ws * np.array(sig_est)) / ws.sum())
        sigma_std = float(1.0 / math.sqrt(ws.sum()))
        wo = 1.0 / np.maximum(np.square(om_std), 1e-300)
        omega = float(np.sum(wo * np.array(om_est)) / wo.sum())
        omega_std = float(1.0 / math.sqrt(wo.sum()))
        lam = complex(sigma, omega)
        zeta = -sigma / abs(lam)
        r3 = abs(lam) ** 3
        zeta_std = math.sqrt((omega**2 / r3 * sigma_std) ** 2 + (sigma * omega / r3 * omega_std) ** 2)
        se_m = float(np.mean(env_sig))
        zeta_env = -se_m / abs(complex(se_m, omega))
        # complex amplitude per channel at the window start: analytic signal de-rotated by the pole
        tw = t[i0:i_stop_all] - t[0]
        rot = np.exp(-lam * tw)
        shape = np.array([np.mean(xa[c, i0:i_stop_all] * rot) for c in range(L)])
        out.append(LogdecEstimate(
            frequency_hz=omega / (2 * math.pi), damping_ratio=float(zeta),
            frequency_std_hz=omega_std / (2 * math.pi), damping_ratio_std=float(zeta_std),
            decay_rate_1_s=sigma, envelope_damping_ratio=float(zeta_env),
            window_s=(float(t[i0]), float(t[i_stop_all - 1])), n_peaks=int(npk), shape=shape, lam=lam,
        ))
    return out

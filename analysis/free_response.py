"""Free responses (taps, releases, growing modes): ERA, a least-squares polish, an honest std.

Steps of :func:`free_response_modes` on one window of the prepared (decimated, line-free) record:

1. Drift: ``k`` cosines over the window (:func:`~whirlrig.analysis.uncertainty.poly_columns`;
   a constant and enough to span the frequencies below a quarter of the band's lower edge, at most
   24) are removed before ERA and fitted jointly in the polish: a sensor drift left in the
   window leaks into the band (in the fit and in the test of the residual for a forced part).
   Only a constant is kept when the cosines explain no more than 10 times the white noise's
   share of the window.
2. ERA stabilization diagram (orders 2 .. ``max_order``), persistent clusters with damping in the
   plausible range ``damping_limits`` (signed: a growing mode is a free response too), on the
   whole window and on its first 8 s (for the strongly damped modes), merged.
3. A cheap screen: the energy of each cluster's pole over the white noise floor (linear
   amplitudes at the ERA poles) above a quarter of ``min_energy_snr``.
4. Polish: the variable-projection least-squares fit of the damped exponentials
   (:mod:`whirlrig.analysis.refine`), repeated after dropping what the fit does not support:
   outside the band or the damping range, growth at the fit's bound, detection statistic below
   ``min_energy_snr``, damping std above half the damping (plus 2e-4) - or, within 10 % of a
   predicted whirl mode, above both that and 0.5 % (a mode at the flutter onset has a damping
   small against its std and must be reported with it; elsewhere such a pole is the turbulence
   response the coloured residual holds, not a mode the tap excited) -, a weaker pole
   within twice the wider one's half-power bandwidth (the turbulence response of a mode in the
   window, which an extra pole would fit; an undamped-looking one is left to the line test of
   :func:`whirlrig.analysis.identify.identify`, which drops it after that test if it is no line).
5. Std: the white-noise Fisher std, or - when the residual is coloured by turbulence (a Whittle
   likelihood-ratio test) - the larger of it and the sandwich std of the same fit with the
   fitted forced levels (:func:`whirlrig.analysis.uncertainty.forced_decay_std`); the Cramer-Rao
   bound from the raw record's white floor for ``crb_ratio``.

6. A weak tap on turbulence (a mode's tap response under 5 times its fitted turbulence response):
   the least-squares fit's second-order bias (the turbulence response looks like a slower decay,
   the damping comes out low) and its scatter are measured by a parametric bootstrap - 12 records
   of the fitted decay plus the fitted turbulence response of each mode (an Ornstein-Uhlenbeck
   process at its level) and white noise, refitted - and the estimate is corrected by the mean
   offset, its std the larger of the sandwich std and the bootstrap scatter.

7. A decay forced by turbulence (coloured residual, every pole decaying by more than 2 std): the
   generalised least squares with the fitted noise model - each mode's Ornstein-Uhlenbeck forced
   response on its shape plus the white floor (:mod:`whirlrig.analysis.whitened_fit`) - reported
   with its Fisher std, instead of step 6, when the model holds (:func:`_generalised_ls`).

:func:`refit_modes` repeats steps 5-7 on modes whose fit had poles dropped afterwards.
Without ``refine`` the ERA cluster poles are reported with their spread over the orders (floored
at the bound). :func:`logdec_modes` is the logarithmic-decrement alternative.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Sequence

import numpy as np
from scipy import signal as _sig

from .decay_detect import SAMPLE_RISE_S, SETTLE_S, early_rise, head_follows_decay, sample_rise
from .era import era
from .logdec import logdec, spectral_peaks
from .modes import Mode, modal_response, whirl_fields
from .preprocess import Prepared
from .refine import basis, fit_damped_sinusoids, fixed_pole_amplitudes
from .stabilization import Cluster, cluster_poles
from .uncertainty import ModalStd, crb_damped_sinusoids, forced_decay_std, poly_columns
from .whitened_fit import whitened_fit

__all__ = ["crop", "drift_terms", "early_tap_window", "free_response_modes", "half_coherence", "local_detection",
           "logdec_modes", "refit_modes", "selected_order"]


def crop(p: Prepared, window: tuple[float, float]) -> Prepared:
    """The decimated samples inside ``window``, never the first or last sample of the record (filter edge)."""
    m = (p.t_s >= window[0]) & (p.t_s <= window[1])
    m[0] = m[-1] = False
    return dataclasses.replace(p, t_s=p.t_s[m], y=p.y[:, m])


def drift_terms(duration_s: float, band_lo_hz: float) -> int:
    """Drift terms over a window of this length (module docstring, step 1)."""
    return int(min(24, 1 + math.ceil(2 * 0.25 * band_lo_hz * duration_s)))


def _drift_model(tt, y, k_max, noise_psd, fs) -> tuple[int, np.ndarray]:
    """(k, basis): the drift terms kept - all ``k_max`` when they explain more than 10 times the
    white noise's share of the window (an F-like test on the cosines beyond the constant), else
    a constant only (a drift basis the record does not need costs precision and time)."""
    P = poly_columns(tt, k_max)
    if k_max <= 1 or noise_psd is None:
        return k_max, P
    coef = np.linalg.lstsq(P, y.T, rcond=None)[0]
    explained = float(np.sum((P[:, 1:] @ coef[1:]) ** 2))
    white = float(np.sum(np.asarray(noise_psd) * fs / 2)) * (k_max - 1)
    if explained > 10.0 * white:
        return k_max, P
    return 1, P[:, :1]


def selected_order(clusters: Sequence[Cluster]) -> int | None:
    """The lowest model order at which every cluster has a member (the median order if none)."""
    if not clusters:
        return None
    common = set.intersection(*[{ps.order for ps, _ in c.members} for c in clusters])
    if common:
        return min(common)
    return int(np.median([ps.order for c in clusters for ps, _ in c.members]))


# ------------------------------------------------------------------------------------------------
# the honest std of a fit (step 5)


def _forced_std(t_s, y, fit):
    """:func:`forced_decay_std` of a fit, or None on a window too short for the whiteness test."""
    L = y.shape[0]
    n_par = 2 * fit.lambdas.size * (L + 1) + L
    if y.shape[1] < 16 or y.size < 4 * n_par:
        return None
    return forced_decay_std(t_s, y, fit.lambdas, fit.amplitudes, fit.offsets, fit.noise_var)


def honest_std(own: Sequence[tuple[float, float]], forced) -> tuple[list[tuple[float, float]], dict]:
    """The std to report for each free-decay mode, and the ``diagnostics["uncertainty"]`` entry.

    ``own`` are the method's (frequency_std_hz, damping_ratio_std) under the white-noise
    assumption, ``forced`` the :func:`forced_decay_std` of the same poles. A white residual keeps
    the method's std; a coloured one (Whittle likelihood-ratio test; 0.5 % false alarms measured
    on white-noise decays) gets per mode the larger of the two, frequency and damping separately
    (with a small forced part the white floor still dominates, and the two differ only by the
    sandwich's unweighted channel average). ``forced`` None (window too short): the method's std.
    """
    if forced is None:
        return list(own), dict(residual="white", test="not applied (window too short)", lr_statistic=None,
                               lr_threshold=None, n_bins=0,
                               modes=[dict(white_damping_ratio_std=float(z), forced_damping_ratio_std=None,
                                           forced_variance=None, forced_to_white=None, used="white")
                                      for _f, z in own])
    out, modes = [], []
    for (fs_own, zs_own), c, q, r in zip(own, forced.std, forced.forced_variance, forced.forced_to_white):
        use = forced.coloured and c.damping_ratio_std > zs_own
        if forced.coloured:
            out.append((max(fs_own, c.frequency_std_hz), max(zs_own, c.damping_ratio_std)))
        else:
            out.append((fs_own, zs_own))
        modes.append(dict(white_damping_ratio_std=float(zs_own), forced_damping_ratio_std=float(c.damping_ratio_std),
                          forced_variance=q, forced_to_white=r, used="forced" if use else "white"))
    unc = dict(residual="coloured" if forced.coloured else "white", test="whittle likelihood ratio",
               lr_statistic=forced.lr_statistic, lr_threshold=forced.lr_threshold, n_bins=forced.n_bins,
               modes=modes)
    return out, unc


def _fit_with_honest_std(p, lambdas, band, k_poly):
    """Least-squares polish of the poles and the std of each (step 5); (fit, [ModalStd], diagnostics)."""
    fit = fit_damped_sinusoids(p.t_s, p.y, lambdas, band_hz=band, offset=k_poly)
    forced = _forced_std(p.t_s, p.y, fit)
    got, unc = honest_std([(w.frequency_std_hz, w.damping_ratio_std) for w in fit.std], forced)
    if forced is None or not forced.coloured:
        stds = list(fit.std)
    else:
        stds = [ModalStd(fs_, zs_, max(w.decay_rate_std_1_s, c.decay_rate_std_1_s))
                for (fs_, zs_), w, c in zip(got, fit.std, forced.std)]
    for m, lam in zip(unc["modes"], fit.lambdas):
        m["frequency_hz"] = float(lam.imag / (2 * np.pi))
    return fit, stds, unc


# ------------------------------------------------------------------------------------------------
# ERA + polish


def _prescreen(p, clusters, noise_var, min_energy_snr, k_poly, rejected):
    """Step 3: clusters whose pole carries energy above a quarter of ``min_energy_snr``."""
    tt = p.t_s - p.t_s[0]
    lams = np.array([c.lam for c in clusters])
    amps, coef, B = fixed_pole_amplitudes(tt, p.y, lams, k_poly)   # unit columns: detection statistic 0 otherwise
    nv = noise_var if noise_var is not None else (p.y.T - B @ coef).var(axis=0)
    E = np.exp(np.outer(tt, lams))
    energy = np.sum(np.real(amps[:, None, :] * E.T[:, :, None]) ** 2, axis=1) / nv[None, :]
    energy = energy.sum(axis=1)
    keep = []
    for c, e in zip(clusters, energy):
        if e >= 0.25 * min_energy_snr:
            keep.append(c)
        else:
            rejected.append(dict(frequency_hz=c.frequency_hz, damping_ratio=c.damping_ratio,
                                 reason=f"detection statistic {e:.0f} at the ERA pole"))
    return keep


#: a pole is kept with a damping std up to this (whatever its damping): near flutter a real mode's
#: damping is small against its std, and that is what the procedure must see
MAX_ABS_DAMPING_STD = 0.005


SAME_PEAK = "the same peak as a stronger pole (the forced response of that mode)"


#: a pole whose damping is at least this many stds is one whose damping the window determines (the
#: issue's criterion for a mode a record determines: its bound below a quarter of its damping)
DETERMINED_STDS = 4.0


def _why_not(k, f, z, zs_all, snr, band, zlim, min_energy_snr, sigma, sigma_max, predicted_hz=(), hosts=None,
             damped_snr=None):
    """Why pole ``k`` of the fit is not kept (None: kept). ``hosts``: the poles that may host ``k`` on
    their peak (default all; :func:`_polish` leaves out those failing for a reason of their own).
    ``damped_snr``: the detection threshold of a pole whose damping is determined
    (:data:`DETERMINED_STDS`), where it is lower than ``min_energy_snr`` (:func:`free_response_modes`)."""
    zs = zs_all[k]
    if not (band[0] <= f[k] <= band[1]):
        return "outside the band after the fit"
    if not (math.isfinite(zs) and zs > 0):
        return "no std (the fit's information is singular for this pole)"
    if sigma[k] >= 0.95 * sigma_max:
        return "growth at the limit of the fit (e^10 over the window): not a physical response"
    if not (zlim[0] <= z[k] <= zlim[1]):
        return f"damping ratio {z[k]:.4f} outside the plausible range {zlim}"
    thr = min_energy_snr
    if damped_snr is not None and z[k] >= DETERMINED_STDS * zs:
        thr = min(thr, damped_snr)
    if snr[k] < thr:
        return f"detection statistic {snr[k]:.0f} < {thr:g}"
    near = any(abs(f[k] / fp - 1) <= 0.1 for fp in predicted_hz)
    if not (zs <= (max(0.5 * abs(z[k]) + 2e-4, MAX_ABS_DAMPING_STD) if near else 0.5 * abs(z[k]) + 2e-4)):
        return f"damping std {zs:.2g} too large for zeta {z[k]:.4f}"
    bw = np.abs(sigma) / (2 * np.pi)
    line_like = np.abs(z) <= 3 * np.asarray(zs_all) + 1e-4    # left to the line test (identify), not dropped here
    if any(abs(f[k] - f[j]) < max(0.005 * f[k], 0.0 if line_like[k] else 2 * max(bw[k], bw[j])) and snr[j] > snr[k]
           and not line_like[j] for j in (range(f.size) if hosts is None else hosts) if j != k):
        return SAME_PEAK
    return None


def _to_drop(why, snr, f) -> list[int]:
    """Step 4's choice of the poles to drop this round: every pole that fails for a reason of its
    own (band, damping range, growth at the limit, detection statistic, the peak of a stronger
    pole); when the only failures are damping stds too large, each such pole except those with a
    weaker such pole within 10 % in frequency and no stronger supported pole there. A spurious
    pole fitted to the turbulence next to a true mode (or a second pole on its peak) shares the
    peak and inflates the true mode's std (their Fisher information is nearly collinear):
    dropping both at once lost the true mode, dropping the weaker one and refitting keeps it. A
    failing pole next to a stronger supported one is that mode's shadow and goes at once."""
    bad = [k for k, w in enumerate(why) if w is not None]
    own = [k for k in bad if not why[k].startswith("damping std")]
    if own:
        return own

    def near(j, k):
        return j != k and abs(f[j] / f[k] - 1) <= 0.1

    keep = [k for k in bad if any(near(j, k) and snr[j] < snr[k] for j in bad)
            and not any(near(j, k) and snr[j] > snr[k] and why[j] is None for j in range(len(why)))]
    return [k for k in bad if k not in keep]


def half_coherence(t_s: np.ndarray, y: np.ndarray, lambdas: np.ndarray, k_poly) -> np.ndarray:
    """Per pole, how far its free response fails to carry over from the window's first half to its
    second: ``|A2 - A1 e^{lambda T}|^2 / |A1|^2`` with ``A1``, ``A2`` the pole's complex amplitudes
    (all channels) fitted on each half with the poles fixed, ``T`` the second half's start."""
    n = t_s.size // 2
    a1, a2 = (fixed_pole_amplitudes(tt - tt[0], yy, lambdas, k_poly)[0]
              for tt, yy in ((t_s[:n], y[:, :n]), (t_s[n:], y[:, n:])))
    pred = a1 * np.exp(lambdas * (t_s[n] - t_s[0]))[:, None]
    return np.sum(np.abs(a2 - pred) ** 2, axis=1) / np.maximum(np.sum(np.abs(a1) ** 2, axis=1), 1e-300)


#: segment of the residual's Welch spectrum in :func:`local_detection` [s]
LOCAL_SEGMENT_S = 4.0


def local_detection(t_s: np.ndarray, y: np.ndarray, lambdas: np.ndarray, amplitudes: np.ndarray, noise_var) -> np.ndarray:
    """Per pole, the detection statistic against the residual's noise at its own frequency.

    The fit's detection statistic is a pole's free-response energy over the white floor, the
    log-likelihood gain of the pole if the residual is white. A residual coloured by a turbulence
    response is not: near a pole its level is the local spectral density of the residual (the
    poles' fitted responses subtracted from the window), and the likelihood gain of a deterministic
    component is its energy over that level (Whittle: ``sum |S(f)|^2 / P(f)``, locally white).
    Here: ``sum_c E_kc / max(P_c(f_k) fs / 2, noise_var_c)`` with ``E_kc`` the energy of pole k's
    fitted response on channel c over the window and ``P_c`` the residual's one-sided Welch
    density (segments of :data:`LOCAL_SEGMENT_S`, linear detrend, the 3 bins around ``f_k``). On
    a white residual it is the fit's statistic. ``amplitudes`` (K, L) refer to ``t_s[0]``.
    """
    lambdas = np.asarray(lambdas, complex)
    if lambdas.size == 0:
        return np.zeros(0)
    tt = t_s - t_s[0]
    fs = 1.0 / float(np.median(np.diff(t_s)))
    resp = [np.real(np.outer(np.asarray(a, complex), np.exp(lam * tt))) for lam, a in zip(lambdas, amplitudes)]
    r = y - sum(resp)
    f, P = _sig.welch(r, fs, nperseg=min(r.shape[1], int(round(LOCAL_SEGMENT_S * fs))), detrend="linear")
    nv = np.asarray(noise_var, float) if noise_var is not None else r.var(axis=1)
    out = []
    for lam, s in zip(lambdas, resp):
        i = int(np.argmin(np.abs(f - lam.imag / (2 * np.pi))))
        level = P[:, max(i - 1, 0):i + 2].mean(axis=1) * fs / 2
        out.append(float(np.sum(np.sum(s ** 2, axis=1) / np.maximum(level, nv))))
    return np.array(out)


#: a pole on a stronger one's peak whose free response misses its carry-over between the window's
#: halves by at most this (:func:`half_coherence`) is a free response (:func:`_close_free_responses`)
COHERENT_PEAK = 0.1


def _close_free_responses(p, fit, why, min_energy_snr, k_poly) -> list:
    """``why`` with the poles kept that step 4 would drop as the same peak as a stronger pole but
    that are a second mode there: a free response of their own, its amplitudes on the window's
    second half those of its first half carried over (misfit at most :data:`COHERENT_PEAK`), and
    detected against the residual at its frequency (:func:`local_detection` at least
    ``min_energy_snr``). The forced (turbulence) response of a mode that an extra pole fits on its
    peak does neither: it wanders in amplitude and phase, and it is what the residual holds there.
    Two modes closer than twice the wider half-power bandwidth are a mode of the structure too (DEV5
    close_modes 5014: 1.830 Hz at 1.79 % and 1.895 Hz at 0.50 % in a free decay, 1.97 bandwidths
    apart; the second was dropped and the first's damping came out 1.0 tolerance off)."""
    same = [k for k, w in enumerate(why) if w == SAME_PEAK]
    if not same:
        return why
    hc = half_coherence(p.t_s, p.y, fit.lambdas, k_poly)
    det = local_detection(p.t_s, p.y, fit.lambdas, fit.amplitudes, fit.noise_var)
    return [None if k in same and hc[k] <= COHERENT_PEAK and det[k] >= min_energy_snr else w
            for k, w in enumerate(why)]


#: refits of step 4 at most
MAX_POLISH_ROUNDS = 8


def _polish(p, cand, band, zlim, min_energy_snr, k_poly, rejected, predicted_hz=(), damped_snr=None):
    """Step 4: refit until every pole is supported; (fit, stds, unc, cand) or None. ``damped_snr``
    applies on a white residual only (:func:`free_response_modes`)."""
    for _ in range(MAX_POLISH_ROUNDS):
        fit, stds, unc = _fit_with_honest_std(p, [c.lam for c in cand], band, k_poly)
        f = fit.lambdas.imag / (2 * np.pi)
        z = -fit.lambdas.real / np.abs(fit.lambdas)
        sigma_max = 10.0 / float(p.t_s[-1] - p.t_s[0])
        zs_all = [s.damping_ratio_std for s in stds]
        args = (f, z, zs_all, fit.energy_snr, band, zlim, min_energy_snr, fit.lambdas.real, sigma_max, predicted_hz)
        low = damped_snr if unc.get("residual") != "coloured" else None
        why = [_why_not(k, *args, damped_snr=low) for k in range(len(cand))]
        # a pole is the shadow only of a host that stays: a host failing for a reason of its own (a fitted
        # pole gone out of the band with a bandwidth of hertz, say) is dropped this round, and the pole on
        # its "peak" is judged again on the refit without it (dropping both lost a clean free decay's mode)
        failing = {k for k, w in enumerate(why) if w is not None and w != SAME_PEAK}
        if failing:
            hosts = [j for j in range(len(cand)) if j not in failing]
            why = [_why_not(k, *args, hosts=hosts, damped_snr=low) if w == SAME_PEAK else w for k, w in enumerate(why)]
        why = _close_free_responses(p, fit, why, min_energy_snr, k_poly)
        if all(w is None for w in why):
            return fit, stds, unc, cand
        drop = set(_to_drop(why, fit.energy_snr, f))
        for k in sorted(drop):
            rejected.append(dict(frequency_hz=cand[k].frequency_hz, damping_ratio=cand[k].damping_ratio,
                                 reason=why[k]))
        cand = [c for k, c in enumerate(cand) if k not in drop]
        if not cand:
            return None
    fit, stds, unc = _fit_with_honest_std(p, [c.lam for c in cand], band, k_poly)
    return fit, stds, unc, cand


#: the heads of the window with a diagram of their own [s] (step 2)
HEADS_S = (8.0, 4.0)


def _era_clusters(y, fs, band, max_order, damping_limits) -> list[Cluster]:
    """Step 2 on the whole window and on its first 8 and 4 s (a strongly damped mode has decayed into
    the noise long before a lightly damped one: over a long window the diagram loses it; a 5 %-damped
    forward mode at 4.6 Hz, time constant 0.7 s, under a growing backward one is lost over 8 s and
    found over 4), merged."""
    orders = list(range(2, max_order + 1, 2))
    clusters = cluster_poles(era(y, fs, orders), band_hz=band, damping_limits=damping_limits)
    head = [o for o in orders if o <= 24]
    for head_s in HEADS_S:
        n_head = int(round(head_s * fs))
        if y.shape[1] < 2 * n_head:
            continue
        for c in cluster_poles(era(y[:, :n_head], fs, head), band_hz=band, damping_limits=damping_limits):
            if all(abs(c.frequency_hz - d.frequency_hz) > 0.01 * c.frequency_hz for d in clusters):
                clusters.append(c)
    return sorted(clusters, key=lambda c: c.frequency_hz)


#: below this ratio of a mode's tap response (RMS over its first 5 s) to its turbulence response
#: the least-squares fit's second-order bias matters (module docstring, step 6)
WEAK_TAP_RATIO = 5.0


def _weak_tap_correction(p, fit, stds, unc, band, k_poly, diag, n_boot: int = 12):
    """Step 6: the parametric-bootstrap bias correction and std of a weak tap on turbulence."""
    if unc.get("residual") != "coloured":
        return fit.lambdas, stds
    tt = p.t_s - p.t_s[0]
    q = np.array([m.get("forced_variance") or 0.0 for m in unc["modes"]], float)
    head = tt <= min(5.0, float(tt[-1]))
    E = np.exp(np.outer(tt[head], fit.lambdas))
    tap_pow = np.array([np.mean(np.sum(np.real(fit.amplitudes[k][:, None] * E[:, k][None, :]) ** 2, axis=0))
                        for k in range(fit.lambdas.size)])
    ratio = np.sqrt(tap_pow / np.maximum(q / 2, 1e-300))
    if not np.any((q > 0) & (ratio < WEAK_TAP_RATIO)) or np.any(fit.lambdas.real >= 0):
        return fit.lambdas, stds
    rng = np.random.default_rng(20240617)          # deterministic: the same record gives the same answer
    dt = float(np.median(np.diff(tt)))
    K, L, N = fit.lambdas.size, p.y.shape[0], tt.size
    model = np.real(np.einsum("kl,kn->ln", fit.amplitudes, np.exp(np.outer(fit.lambdas, tt))))
    shapes = fit.amplitudes / np.maximum(np.linalg.norm(fit.amplitudes, axis=1, keepdims=True), 1e-300)
    z_hat = -fit.lambdas.real / np.abs(fit.lambdas)
    zb, fb = [], []
    for _ in range(n_boot):
        y = model + np.sqrt(fit.noise_var)[:, None] * rng.standard_normal((L, N))
        for k in range(K):
            if q[k] <= 0:
                continue
            rho = np.exp(complex(-abs(fit.lambdas[k].real), fit.lambdas[k].imag) * dt)
            e = math.sqrt(q[k] * (1 - abs(rho) ** 2) / 2) * (rng.standard_normal(N) + 1j * rng.standard_normal(N))
            e[0] = math.sqrt(q[k] / 2) * (rng.standard_normal() + 1j * rng.standard_normal())
            zeta = _sig.lfilter([1.0], [1.0, -rho], e)
            y = y + np.real(np.outer(shapes[k], zeta))
        b = fit_damped_sinusoids(p.t_s, y, fit.lambdas, band_hz=band, offset=k_poly)
        zb.append(-b.lambdas.real / np.abs(b.lambdas))
        fb.append(b.lambdas.imag / (2 * np.pi))
    zb, fb = np.array(zb), np.array(fb)
    z_new = z_hat - (zb.mean(axis=0) - z_hat)
    f_hat = fit.lambdas.imag / (2 * np.pi)
    f_new = f_hat - (fb.mean(axis=0) - f_hat)
    infl = math.sqrt(1 + 1 / n_boot)
    new = []
    for k in range(K):
        zs = max(stds[k].damping_ratio_std, float(np.std(zb[:, k], ddof=1)) * infl)
        fs = max(stds[k].frequency_std_hz, float(np.std(fb[:, k], ddof=1)) * infl)
        new.append(ModalStd(fs, zs, stds[k].decay_rate_std_1_s * zs / max(stds[k].damping_ratio_std, 1e-300)))
    wd = 2 * np.pi * f_new
    lam = (-z_new * wd / np.sqrt(1 - z_new**2)) + 1j * wd
    diag["weak_tap_correction"] = dict(ratio=[float(x) for x in ratio], n_bootstrap=n_boot,
                                       damping_bias=[float(x) for x in zb.mean(axis=0) - z_hat],
                                       bootstrap_damping_std=[float(x) for x in np.std(zb, axis=0, ddof=1)])
    return lam, new


#: largest weighted residual over its expectation for the generalised least squares to be used
MAX_GLS_COST = 3.0


def _generalised_ls(p, fit, stds, unc, k_poly, diag):
    """Step 7: the generalised least squares of a decay forced by turbulence, or None.

    A coloured residual (step 5) is the modes' forced responses: the fit is redone weighted by the
    inverse of that noise's covariance (:func:`whirlrig.analysis.whitened_fit.whitened_fit`, the
    fitted forced levels), and its poles, amplitudes and Fisher std are reported. Measured on 40
    simulated taps on ambient response (white forcing, tap 5-20 times the ambient RMS) for the
    forward mode (1.5-6 %): error over the bound rms 2.27 -> 1.50 (unweighted -> weighted), std over
    the bound median 1.71 -> 1.31, error over its std rms 1.21 -> 1.09, no error beyond 4 bounds
    (4 before). It replaces step 6 (the bootstrap measured the unweighted fit's bias). Only when
    every pole decays significantly (damping above 2 unweighted stds): a growing pole's forced
    response is no stationary process and the noise model does not hold - on simulated taps of a
    mode growing at -0.2 % the unweighted fit came out at +0.12 +- 0.075 %, the weighted one
    at +0.12 +- 0.041 %, twice as far off in its std.
    """
    z = -fit.lambdas.real / np.abs(fit.lambdas)
    if unc.get("residual") != "coloured" or np.any(z <= 2 * np.array([s.damping_ratio_std for s in stds])):
        return None
    q = np.array([m.get("forced_variance") or 0.0 for m in unc["modes"]], float)
    if not np.any(q > 0):
        return None
    lam, amps, new, info = whitened_fit(p.t_s, p.y, fit.lambdas, fit.amplitudes, fit.offsets, q, fit.noise_var,
                                        k_poly)
    ok = (np.all(lam.real < 0) and np.all(np.isfinite(lam))
          and all(math.isfinite(s.damping_ratio_std) and s.damping_ratio_std > 0 for s in new)
          and np.all(np.abs(lam.imag / fit.lambdas.imag - 1) < 0.02)
          # the noise model holds (the weighted residual about its expectation, 0.3-0.5 on taps on
          # turbulence; a misfit the model does not hold - a high-SNR decay's residual is "coloured"
          # by the filters and the feed-through - runs to 10-100) and the weighted fit refines the
          # unweighted one (two consistent estimates differ by less than the unweighted std)
          and info["cost_per_dof"] < MAX_GLS_COST
          and all(abs(-l.real / abs(l) + l0.real / abs(l0)) <= 3 * s0.damping_ratio_std
                  for l, l0, s0 in zip(lam, fit.lambdas, stds)))
    diag["generalised_ls"] = dict(info, used=bool(ok), modes=[
        dict(frequency_hz=float(l.imag / (2 * np.pi)), damping_ratio=float(-l.real / abs(l)),
             damping_ratio_std=float(w.damping_ratio_std), ls_damping_ratio=float(-l0.real / abs(l0)),
             ls_damping_ratio_std=float(s0.damping_ratio_std)) for l, w, l0, s0 in zip(lam, new, fit.lambdas, stds)])
    if not ok:
        return None
    # the std entry of each mode describes what is reported: the estimate and std in the forced noise
    for m, l, w in zip(unc["modes"], lam, new):
        m.update(ls_frequency_hz=m.get("frequency_hz"), ls_forced_damping_ratio_std=m.get("forced_damping_ratio_std"),
                 frequency_hz=float(l.imag / (2 * np.pi)), forced_damping_ratio_std=float(w.damping_ratio_std),
                 used="forced", estimator="generalised least squares")
    return lam, amps, new


def free_response_modes(p: Prepared, window: tuple[float, float], names: Sequence[str], rotation: str,
                        noise_psd, *, max_order: int, refine: bool, min_energy_snr: float,
                        damping_limits: tuple[float, float], diag: dict,
                        predicted_hz: Sequence[float] = (), damped_snr: float | None = None
                        ) -> tuple[list[Mode], int | None]:
    """Modes of the free response in ``window`` (module docstring); fills ``diag``. ``predicted_hz``:
    the predicted whirl modes' frequencies (the std floor of step 4 applies within 10 % of them).
    ``damped_snr``: a lower detection threshold for the poles whose damping the window determines,
    on a white residual (a growing record's window, :func:`whirlrig.analysis.free_path.free_decay_modes`)."""
    band = p.band_hz
    p = crop(p, window)
    tt = p.t_s - p.t_s[0]
    k_poly, P = _drift_model(tt, p.y, drift_terms(float(tt[-1]), band[0]), noise_psd, p.fs_hz)
    y_era = p.y - (P @ np.linalg.lstsq(P, p.y.T, rcond=None)[0]).T
    clusters = _era_clusters(y_era, p.fs_hz, band, max_order, damping_limits)
    diag.update(fs_dec_hz=p.fs_hz, n_clusters=len(clusters), drift_terms=k_poly)
    rejected: list = []
    diag["rejected"] = rejected
    noise_var = None if noise_psd is None else np.asarray(noise_psd) * p.fs_hz / 2
    cand = _prescreen(p, clusters, noise_var, min_energy_snr, k_poly, rejected) if clusters else []
    if not cand:
        return [], None
    order = selected_order(cand)
    if refine:
        got = _polish(p, cand, band, damping_limits, min_energy_snr, k_poly, rejected, predicted_hz, damped_snr)
        if got is None:
            return [], order
        fit, stds, unc, cand = got
        lam, amps = fit.lambdas, fit.amplitudes
        diag.update(energy_snr=[float(x) for x in fit.energy_snr], refined=True, uncertainty=unc)
        lam, amps, stds = _final_estimates(p, fit, stds, unc, band, k_poly, diag)
    else:
        lam = np.array([c.lam for c in cand])
        B = basis(tt, lam, k_poly)
        coef, *_ = np.linalg.lstsq(B, p.y.T, rcond=None)
        amps = coef[0:2 * lam.size:2] + 1j * coef[1:2 * lam.size:2]
        stds = None
        diag["refined"] = False
    return _modes(tt, lam, amps, stds, cand, noise_var, k_poly, names, rotation), order


def _final_estimates(p, fit, stds, unc, band, k_poly, diag):
    """Steps 6-7 on a polished fit: (poles, amplitudes, stds) - the generalised least squares where
    it applies, else the weak-tap bootstrap correction of the unweighted fit."""
    gls = _generalised_ls(p, fit, stds, unc, k_poly, diag)
    if gls is not None:
        return gls
    lam, stds = _weak_tap_correction(p, fit, stds, unc, band, k_poly, diag)
    return lam, fit.amplitudes, stds


def refit_modes(p: Prepared, window: tuple[float, float], modes: Sequence[Mode], names: Sequence[str], rotation: str,
                noise_psd, diag: dict) -> list[Mode]:
    """``modes`` fitted again on ``window`` without the poles dropped after their fit (steps 5-7 from
    their poles): a pole fitted to the turbulence next to a mode shares its peak and pulls its
    damping, which the fit without it no longer has (DEV4 tap_on_ambient 4022: a 3.71 Hz pole next
    to the 3.94 Hz forward mode). ``modes`` unchanged if a pole leaves the band or moves by 2 %."""
    if not modes:
        return list(modes)
    band = p.band_hz
    p = crop(p, window)
    tt = p.t_s - p.t_s[0]
    k_poly, _P = _drift_model(tt, p.y, drift_terms(float(tt[-1]), band[0]), noise_psd, p.fs_hz)
    lam0 = np.array([m.lam for m in modes])
    fit, stds, unc = _fit_with_honest_std(p, lam0, band, k_poly)
    if not (np.all(np.abs(fit.lambdas.imag / lam0.imag - 1) < 0.02) and all(
            math.isfinite(s.damping_ratio_std) and s.damping_ratio_std > 0 for s in stds)):
        return list(modes)
    diag.update(uncertainty=unc, refit_after_drop=True)
    lam, amps, stds = _final_estimates(p, fit, stds, unc, band, k_poly, diag)
    noise_var = None if noise_psd is None else np.asarray(noise_psd) * p.fs_hz / 2
    return _modes(tt, lam, amps, stds, None, noise_var, k_poly, names, rotation)


def _modes(tt, lam, amps, stds, cand, noise_var, k_poly, names, rotation) -> list[Mode]:
    """The fitted poles as modes, each with its Cramer-Rao ratio from the white floor ``noise_var``."""
    crb = None if noise_var is None else crb_damped_sinusoids(tt, lam, amps, np.sqrt(noise_var), offset=k_poly)
    return [_mode(k, lam, amps, stds, cand, crb, names, rotation) for k in range(lam.size)]


def _mode(k, lam, amps, stds, cand, crb, names, rotation) -> Mode:
    f = lam[k].imag / (2 * np.pi)
    z = -lam[k].real / abs(lam[k])
    if stds is not None:
        fstd, zstd = stds[k].frequency_std_hz, stds[k].damping_ratio_std
    else:  # raw ERA: the spread over the orders, floored at the CRB
        n = max(cand[k].n_orders, 1)
        fstd = cand[k].frequency_spread_hz / math.sqrt(n)
        zstd = cand[k].damping_spread / math.sqrt(n)
        if crb is not None:
            fstd = max(fstd, crb[k].frequency_std_hz)
            zstd = max(zstd, crb[k].damping_ratio_std)
    ratio = None if crb is None or crb[k].damping_ratio_std <= 0 else zstd / crb[k].damping_ratio_std
    whirl, ph, rr = whirl_fields(amps[k], names, rotation)
    return Mode(float(f), float(z), tuple(complex(x) for x in amps[k]), tuple(names), whirl, "era",
                float(fstd), float(zstd), None if ratio is None else float(ratio), ph, rr)


def early_tap_window(p: Prepared, window: tuple[float, float], modes: Sequence[Mode], kind: str
                     ) -> tuple[tuple[float, float] | None, dict | None]:
    """The window after a tap in the first 0.05 s of a record taken as a free response from its
    start, or None (and the test's statistics, None if not applied). A tap later in the first 2 s
    that the envelope does not place (it stands above half its peak from the first sample) is placed on
    the samples and judged the same way (DEV12 low_negative_damping 12048: tapped at 0.49 s, a growing
    -0.198 % backward mode; the 1.662 % forward mode, fitted from the record's start, read 1.025 %,
    from after the tap 1.631 %).

    The envelope of the record's head rises within 0.05 s both after such a tap and by the
    filters' edge effect, one or two decimated samples apart. ``modes`` (fitted on ``window``,
    which starts at the record's start) decide: when the samples up to the rise do not follow
    their decay extrapolated back (:func:`~whirlrig.analysis.decay_detect.head_follows_decay`),
    the window starts after the rise plus the settling time of the channel ``kind``. No mode
    fitted from the start (the samples before a tap break the ERA's Hankel structure): nothing to
    extrapolate, and the window after the rise is the one to try.
    """
    rise = early_rise(p.y, p.fs_hz, p.band_hz) if p.t_s.size > 4 * p.fs_hz else 0
    if window[0] > p.t_s[0]:
        return None, None
    if rise == 0 and modes:
        # the envelope of the head stands above half its peak from the first sample: a tap later in the
        # first 2 s shows on the samples (:func:`~whirlrig.analysis.decay_detect.sample_rise`); the same
        # test decides, on the samples up to that rise
        later = sample_rise(p.y, p.fs_hz) if p.t_s.size > 4 * p.fs_hz else 0
        rise = later if later >= int(round(SAMPLE_RISE_S * p.fs_hz)) else 0
    elif not 0 < rise <= int(round(0.05 * p.fs_hz)):
        return None, None
    if rise == 0:
        return None, None
    if modes:
        t0 = float(crop(p, window).t_s[0])
        tt = p.t_s[:rise + 1] - t0
        model = modal_response(modes, tt)
        tapped, stats = head_follows_decay(p.y[:, :rise + 1], model)
    else:
        tapped, stats = True, dict(n_samples=rise + 1, tapped=None, why="no free response fitted from the start")
    stats["rise_s"] = float(p.t_s[rise])
    if not tapped:
        return None, stats
    start = float(p.t_s[rise]) + SETTLE_S.get(kind, 0.2)
    return ((start, window[1]) if window[1] - start >= 2.0 else None), stats


# ------------------------------------------------------------------------------------------------
# log decrement


def _logdec_honest_std(td, yd, est, band):
    """The log-decrement std, widened like the ERA fit's when the residual is forced.

    The log decrement's own std comes from the scatter of the log peaks about their line. Under
    a forced response the peaks wander together and that scatter says little. The noise model is
    therefore taken from a least-squares fit of the whole window started at the logdec poles (its
    residual and white floor; the logdec estimates themselves are reported), and
    :func:`honest_std` decides with the forced-residual std of that fit. The log decrement is less
    efficient than the fit and its stop criterion, set on the white floor, keeps fitting peaks into
    the forced tail (a bias towards low damping), so under forcing its errors still run above this
    std: normalised rms 2.7 on the synthetic forced records, against 11-13 before (its white-noise
    std gives 1.9 on white records).
    """
    est = list(est)
    if not est:
        return est, None
    fit = fit_damped_sinusoids(td, yd, [e.lam for e in est], band_hz=band)
    forced = _forced_std(td, yd, fit)
    got, unc = honest_std([(e.frequency_std_hz, e.damping_ratio_std) for e in est], forced)
    out = [dataclasses.replace(e, frequency_std_hz=fs_, damping_ratio_std=zs_) for e, (fs_, zs_) in zip(est, got)]
    for m, e in zip(unc["modes"], est):
        m["frequency_hz"] = float(e.frequency_hz)
    return out, unc


def logdec_modes(p: Prepared, window: tuple[float, float], names: Sequence[str], rotation: str, noise_psd,
                 damping_limits: tuple[float, float], diag: dict) -> tuple[list[Mode], None]:
    """Log-decrement modes of the free decay in ``window`` (``p`` prepared at 8 samples per cycle)."""
    band = p.band_hz
    p = crop(p, window)
    td, yd, fsd = p.t_s, p.y, p.fs_hz
    diag["fs_dec_hz"] = fsd
    peaks = spectral_peaks(yd, fsd, band)
    diag["spectral_peaks_hz"] = peaks
    est, unc = _logdec_honest_std(td, yd, logdec(td, yd, fsd, peaks, noise_psd=noise_psd), band)
    if unc is not None:
        diag["uncertainty"] = unc
    rejected, good = [], []
    for e in est:
        if not (damping_limits[0] <= e.damping_ratio <= damping_limits[1]):
            rejected.append(dict(frequency_hz=e.frequency_hz, damping_ratio=e.damping_ratio,
                                 reason="damping outside the plausible range"))
        elif not (e.damping_ratio_std <= 0.5 * abs(e.damping_ratio) + 2e-4):
            rejected.append(dict(frequency_hz=e.frequency_hz, damping_ratio=e.damping_ratio, reason="damping std too large"))
        else:
            good.append(e)
    crb = None
    if good and noise_psd is not None:
        crb = crb_damped_sinusoids(td - td[0], [e.lam for e in good], np.array([e.shape for e in good]),
                                   np.sqrt(np.asarray(noise_psd) * fsd / 2))
    modes = []
    for k, e in enumerate(good):
        whirl, ph, rr = whirl_fields(e.shape, names, rotation)
        ratio = None if crb is None else e.damping_ratio_std / crb[k].damping_ratio_std
        modes.append(Mode(e.frequency_hz, e.damping_ratio, tuple(complex(x) for x in e.shape), tuple(names), whirl,
                          "logdec", e.frequency_std_hz, e.damping_ratio_std, ratio, ph, rr))
    diag["rejected"] = rejected
    return modes, None

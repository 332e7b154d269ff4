"""Ambient (turbulence-driven) records: SSI-cov, NExT-ERA or random decrement, checked over halves.

Steps of :func:`ambient_modes` on the prepared (decimated, line-free) record:

1. Drift: a zero-phase high-pass at the band's lower edge (a stationary response needs no
   transient at its start).
2. Stabilization diagram of the chosen method (orders 2 .. ``max_order``); clusters present at
   30 % of the orders with the ambient tolerances (damping within 20 %), damping signed: a
   slightly growing mode that the event detection did not call a free response comes back
   negative, nothing is clipped at zero. SSI uses 2 s of lags (block rows): with 1 s a weakly
   excited, strongly damped forward mode was often missed.
3. Record halves: where each half holds at least 20 s and 40 periods of a mode, the same diagram
   on one half at least must find it (frequency within 3 % and 4 times its std), unless its
   fitted spectral peak is clear: 10 times above its background, or a likelihood ratio over the
   same neighbourhood without the pole beyond the 0.1 % point of chi-square(4) shared among the
   neighbourhood's resolution cells (a strongly damped, weakly excited forward mode has a low,
   broad peak that no record half may show and that still stands far out of the noise over its
   many bins). A pole of the whole record that neither half shows and that has no clear peak is
   an artefact of the realisation, not of the structure. (Both halves would be too strict: a
   weakly excited, strongly damped forward mode that the whole record determines is often missed
   in one half, or in both.)
4. Polish and std: the Whittle fit of each mode's spectral peak along its shape, and its inverse
   Fisher information (:func:`whirlrig.analysis.whittle.fit_ambient_mode`), jointly with the
   poles of the other clusters in its neighbourhood (a close planar mode on the skirt of the
   backward one came out biased by that skirt when fitted alone; jointly it is unbiased with an
   honest std, ``tests/analysis/test_identify_round3_colour.py``). On the synthetic
   ambient records it took the damping error from 1.3-2.1 to 1.1-1.5 times the bound in rms (the
   subspace estimate of a strongly damped, weakly excited forward mode runs low). A mode the
   subspace method finds growing keeps that signed estimate (the stationary fit cannot grow),
   unless its fitted peak is 3 stds broader than the growing pole's or its component does not rise
   over the record as the growth would (:func:`_reported`, :mod:`whirlrig.analysis.ambient_growth`). A fit
   that is not clear is started again at 3 % damping and the more likely of the two kept
   (:func:`_broad_start`: a strongly damped mode's subspace pole near zero damping left the fit on
   a bump of its broad peak); a fit that runs towards zero decay on a peak narrower than the
   resolution says nothing about the damping: where the component is clearly no line (its
   amplitude diffuses, :func:`_diffusing`) the subspace pole's stands, with the Fisher std at it
   (:func:`_below_resolution`), taken no nearer zero decay than ``|sigma| T = 1``
   (:func:`_at_pole_resolved_std`). On the record around a tap (its fitted response subtracted from the
   tap window's start, :attr:`~whirlrig.analysis.preprocess.Prepared.tap_window_s`) the fit corrects
   for what the tap fit took of the ambient response (:func:`whirlrig.analysis.whittle.state_removal_bias`).
5. One mode per peak: two clusters closer than twice the narrower one's half-power bandwidth (of
   the cluster's pole or of its fitted peak, whichever is wider) are one spectral peak split by
   the diagram; the one present at more model orders is kept. Farther apart the data decide
   (:func:`_split_peak`): a pole that one neighbour's pole fits as well - twice the log-likelihood
   gain under the 0.1 % point of chi-square(4) shared among the neighbourhood's resolution cells -
   is the split of that peak (with twice the wider bandwidth, a 4.5 %-damped forward mode 15 %
   from the backward one was taken for a split of it).
6. Screen: a mode needs a damping std below its (reported) damping (and 0.5 %), a fitted peak twice its
   background (the other modes' peaks counted as background), a likelihood ratio of its pole beyond
   :func:`_lr_limit` and, on a peak that is not clear (under 10 times its background), a damping at
   least twice its std (:func:`_unsupported`); the fits are made again without
   the clusters dropped in their neighbourhood (the weakest of failing neighbours first), and a
   kept fit may move to where a dropped neighbour was (it stood for that peak).
7. Lines: an undamped-looking mode is tested as a stationary line with its neighbours fitted; one whose
   amplitude hardly diffuses over the record (``|sigma| T < 0.1`` from the scatter of its segment
   amplitudes, ``Q`` within 3 times the threshold: a misjudged background's excess, not a mode's) on a
   mean amplitude significant over the noise is a line too (:func:`_weak_line`), and so is one that does
   not diffuse and whose damping the record does not determine (:func:`_stationary_undetermined`).
8. One more mode? On a whole ambient record, the likelihood-ratio search for a strongly damped mode
   the diagram missed (:mod:`whirlrig.analysis.damped_search`, :func:`_with_damped_modes`); a weak
   subspace pole on the broad peak it finds gives way to it.
   Then the split test of each mode's peak: a second lightly damped mode the diagram merged into it
   (:mod:`whirlrig.analysis.ambient_split`). Last, a mode whose Whittle fit is within 2 stds of zero (the
   stationary model cannot say it grows) takes the one-step prediction estimate of its component where that
   one is at least as precise (:func:`_signed_near_zero`).
9. Lines among the modes: on a whole record, the lines step 7 found are subtracted and the record
   identified again, once (:func:`ambient_modes`): the mode under a line is found.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Sequence

import numpy as np
from scipy import signal as _sig
from scipy.stats import chi2 as _chi2

from .era import era, next_era
from .free_response import selected_order
from .lines import stationary_line_test
from .modes import Mode, undamped_looking, whirl_fields
from .preprocess import Prepared
from .rdt import random_decrement
from .ssi import ssi_cov
from .stabilization import Cluster, cluster_poles
from .ambient_growth import STEP_CLEARANCE, STEP_LOWPASS_HZ, STEP_S, growth_contradicted, log_growth, one_step_damping
from .ambient_split import split_peaks
from .broad_peak import within_own_peak
from .damped_search import MIN_SEARCHED_PEAK, damped_candidates
from .whittle import fit_ambient_mode, neighbourhood_hz, neighbourhood_lr_limit

__all__ = ["ambient_clusters", "ambient_modes", "highpassed"]

LABEL = {"ssi": "ssi", "era": "next-era", "rdt": "rdt"}
#: a mode's fitted spectral peak must stand this far above its background (power ratio)
MIN_PEAK = 2.0
#: ... and a peak this clear needs no confirmation by a record half
CLEAR_PEAK = 10.0
#: false-alarm level of the likelihood-ratio test of a pole sharing a neighbour's peak (:func:`_split_peak`)
SPLIT_P = 1e-3
#: time lags of the SSI block rows [s] (1.5-9 periods of the rig's modes)
LAGS_S = 2.0


def highpassed(p: Prepared) -> Prepared:
    """Step 1: the record high-passed at the band's lower edge (zero phase, 4th order)."""
    lo = p.band_hz[0]
    if lo <= 0:
        return p
    sos = _sig.butter(4, lo, btype="high", fs=p.fs_hz, output="sos")
    return dataclasses.replace(p, y=_sig.sosfiltfilt(sos, p.y, axis=-1))


def ambient_clusters(y: np.ndarray, fs: float, band: tuple[float, float], method: str, orders: Sequence[int],
                     damping_limits: tuple[float, float]) -> list[Cluster]:
    """Step 2: the persistent clusters of the method's stabilization diagram."""
    if method == "ssi":
        # about 1 s of lags (1.5-4.5 periods of the rig's modes), enough rows for the largest order
        n_rows = int(max(np.ceil(max(orders) / y.shape[0]) + 1, round(LAGS_S * fs)))
        n_rows = min(n_rows, max(2, (y.shape[1] // 4 - 2) // 2))
        orders = [o for o in orders if o <= n_rows * y.shape[0]]
        ps = ssi_cov(y, fs, orders, n_block_rows=n_rows)
    elif method == "era":  # NExT-ERA
        ps = next_era(y, fs, orders, n_lags=int(round(2.0 * fs)))
    else:  # rdt
        rd = random_decrement(y, fs, length_s=min(3.0, y.shape[1] / fs / 8))
        ps = era(rd.signature, fs, orders)
    # ambient estimates wander more from order to order than free-decay ones: looser damping
    # tolerance, and a cluster needs 30 % of the orders (no missed and no spurious mode in 80
    # whirl modes of the synthetic ambient records)
    return cluster_poles(ps, band_hz=band, damping_limits=damping_limits, tol_damping=0.2, min_fraction=0.3)


def _halves_check(p: Prepared, clusters, method, orders, damping_limits, stds, clear, rejected) -> list[int]:
    """Step 3: indices of the clusters kept (present in a half where the halves can tell, or a
    clear peak)."""
    N = p.y.shape[1]
    half = N // 2
    T_half = half / p.fs_hz
    found = []
    for part in (p.y[:, :half], p.y[:, half:2 * half]):
        try:
            found.append([c.frequency_hz for c in ambient_clusters(part, p.fs_hz, p.band_hz, method, orders,
                                                                    damping_limits)])
        except ValueError:           # a half too short for the method
            return list(range(len(clusters)))
    keep = []
    for i, c in enumerate(clusters):
        if clear[i] or T_half < max(20.0, 40.0 / c.frequency_hz):
            keep.append(i)
            continue
        tol = max(0.03 * c.frequency_hz, min(4 * stds[i], 0.05 * c.frequency_hz))
        if any(any(abs(f - c.frequency_hz) <= tol for f in fl) for fl in found):
            keep.append(i)
        else:
            rejected.append(dict(frequency_hz=c.frequency_hz, damping_ratio=c.damping_ratio,
                                 reason="found in neither half of the record"))
    return keep


def _polished(p: Prepared, c: Cluster, others=(), span=()):
    """Step 4: the Whittle fit of the cluster's peak (jointly with the ``others`` poles sharing its
    neighbourhood), or its std at the cluster's pole when the fit wanders off (more than 2 % in
    frequency from the cluster and from the ``span`` [Hz] of the clusters it stands for: those
    dropped as the same peak); None if there are too few bins."""
    fit = fit_ambient_mode(p.y, p.fs_hz, c.lam, c.shape, others=others, tap_window=_tap_window(p))
    if fit is not None and not _clear(p, fit):
        fit = _broad_start(p, c, others, fit)
    f = [c.frequency_hz, *span]
    if fit is not None and (0.98 * min(f) <= fit.lam.imag / (2 * math.pi) <= 1.02 * max(f)
                            or within_own_peak(fit.lam, _clear(p, fit), f, fit.std.frequency_std_hz)):
        if not (_below_resolution(p, fit) and _diffusing(p, c, others)):
            return fit
        return _at_pole_resolved_std(p, c, others)
    return fit_ambient_mode(p.y, p.fs_hz, c.lam, c.shape, max_iter=0, others=others, tap_window=_tap_window(p))


def _at_pole_resolved_std(p: Prepared, c: Cluster, others):
    """The fit at the subspace pole of a diffusing component whose fit ran below the resolution
    (:func:`_below_resolution`), its std that at the pole but evaluated no nearer zero decay than the
    record's resolution (``|sigma| T = 1``).

    Below the resolution the Whittle likelihood is flat in the decay rate from zero to about ``1 / T``
    (the peak's width is the record's), and the local curvature at a pole inside that flat stretch
    measures nothing: the Fisher std at the pole grows like ``1 / |zeta|`` towards zero (DEV10
    low_negative_damping 10017, the 0.051 % backward mode at 2.277 Hz over 120 s, its subspace pole at
    -0.0005 %: 10.6 % at 0.0001 %, 1.1 % at 0.001 %, 2.2 % at the pole, 0.14 % at 0.01 %, a minimum of
    0.078 % about ``|sigma| T = 1``, the likelihood within 1 of its best over 0-0.06 %). That 2.2 %
    dropped the mode (std above 0.5 %), the worst failure of all. What the record says about such a
    mode's damping is the flat stretch's width: the std at ``|sigma| T = 1`` (0.078 % there; the bound
    of the whole record, 0.092 %). Above the resolution the pole's own std stands (DEV4 4014 and 4023)."""
    fit = fit_ambient_mode(p.y, p.fs_hz, c.lam, c.shape, max_iter=0, others=others, tap_window=_tap_window(p))
    T = p.y.shape[1] / p.fs_hz
    if fit is None or abs(c.lam.real) * T >= 1.0:
        return fit
    w = abs(c.lam)
    sigma = 1.0 / T
    at = fit_ambient_mode(p.y, p.fs_hz, complex(-sigma, math.sqrt(max(w * w - sigma * sigma, 0.0))), c.shape,
                          max_iter=0, others=others, tap_window=_tap_window(p))
    if at is None or not at.std.damping_ratio_std < fit.std.damping_ratio_std:
        return fit
    return dataclasses.replace(fit, std=at.std)


def _tap_window(p: Prepared) -> tuple[int, int] | None:
    """The samples of the window whose fitted tap response was subtracted from its start on (the
    record around a tap, :attr:`Prepared.tap_window_s`), or None."""
    if p.tap_window_s is None:
        return None
    return int(np.searchsorted(p.t_s, p.tap_window_s[0])), int(np.searchsorted(p.t_s, p.tap_window_s[1]))


def _below_resolution(p: Prepared, fit) -> bool:
    """The fit ran towards zero decay on a peak narrower than the record's resolution (fitted
    ``|sigma| T < 1``) and its damping std is more than 10 times its damping: over a record shorter
    than the mode's correlation time the likelihood of the peak is flat in the decay rate near zero
    (the peak's width is the record's, not the mode's), so the fit says nothing about the damping.
    The subspace pole's damping (from the decay of the covariances over the lags) is kept, with the
    Fisher std at that pole (DEV4 low_negative_damping 4014 and 4023: +-0.05 % backward modes in 120 s,
    fitted at 0.002-0.003 % with a std of 1-1.3 %, so dropped; their subspace poles at 0.027 and 0.036 %
    have stds of 0.06 and 0.10 %, the bounds 0.05 and 0.06 %)."""
    T = p.y.shape[1] / p.fs_hz
    z = -fit.lam.real / abs(fit.lam)
    return abs(fit.lam.real) * T < 1.0 and fit.std.damping_ratio_std > 10 * z


#: a component whose segment amplitudes scatter this many times the stationary threshold is no line
DIFFUSING = 10.0


def _diffusing(p: Prepared, c: Cluster, others) -> bool:
    """The cluster's component is clearly no line: its complex amplitude over the record's segments
    scatters ``DIFFUSING`` times beyond the stationarity test's threshold
    (:func:`whirlrig.analysis.lines.stationary_line_test`, the other clusters within 20 % as its
    neighbours). A peak narrower than the resolution is a mode near zero damping or a line, and its
    fit tells neither damping nor which: only the mode's diffusing amplitude does (a 0.1 % mode at
    30 dB gives 10-26 times, DEV4 low_negative_damping 4014 and 4023 62 and 63 times; lines next to a
    mode that the plain test let through 0.8-4 times, DEV2 rotor_lines_drift 2012, DEV3 3007: those
    keep their fit, whose std drops them)."""
    near = [abs(o.imag) / (2 * math.pi) for o in others if abs(abs(o.imag) / (2 * math.pi) / c.frequency_hz - 1) < 0.2]
    res = stationary_line_test(p.y, p.fs_hz, c.frequency_hz, neighbours=near)
    return res is not None and res.statistic > DIFFUSING * res.threshold


#: damping ratio of the second start of an unclear fit (:func:`_broad_start`): the rig's forward modes
#: are predicted at 1.5-7.5 %
BROAD_START = 0.03


def _clear(p: Prepared, fit) -> bool:
    """The fitted peak is clear: 10 times its background, or a likelihood ratio beyond :func:`_lr_limit`."""
    return fit.peak_ratio >= CLEAR_PEAK or fit.likelihood_ratio >= _lr_limit(p, fit)


def _broad_start(p: Prepared, c: Cluster, others, fit):
    """An unclear fit started at a lightly damped subspace pole may be stuck on a bump of a strongly
    damped mode's broad peak (the likelihood is multimodal in the decay rate: a narrow window around a
    narrow start never sees the broad peak). Started again at ``BROAD_START`` damping at the cluster's
    frequency, the two fits are compared on the same bins (the second's neighbourhood, the wider):
    the more likely one is kept (DEV4 sample_rate 4024: a 5.4 %-damped forward mode, its subspace pole
    at -0.16 %, fitted at 0.02 % from it with a likelihood ratio 12 against 6.4 % and 123 from 3 %)."""
    w = 2 * math.pi * c.frequency_hz
    alt = fit_ambient_mode(p.y, p.fs_hz, complex(-BROAD_START * w, w * math.sqrt(1 - BROAD_START ** 2)), c.shape,
                           others=others, tap_window=_tap_window(p))
    if alt is None or neighbourhood_hz(alt.centre, p.y.shape[1] / p.fs_hz) <= neighbourhood_hz(fit.centre,
                                                                                               p.y.shape[1] / p.fs_hz):
        return fit
    same_bins = fit_ambient_mode(p.y, p.fs_hz, c.lam, c.shape, others=others, window_pole=alt.centre)
    return alt if same_bins is None or alt.nll < same_bins.nll else fit


def _joint_fits(p: Prepared, clusters, idx, fits=None, dropped=(), merged=None) -> list:
    """Step 4 for the clusters ``idx``, each fitted with the other clusters of ``idx`` as the poles
    sharing its neighbourhood; with ``fits`` given, only those that had a ``dropped`` cluster in
    their neighbourhood are fitted again (``merged``: the clusters each stands for, step 5)."""
    T = p.y.shape[1] / p.fs_hz
    merged = merged or {}
    out = list(fits) if fits is not None else [None] * len(clusters)
    for i in idx:
        W = neighbourhood_hz(clusters[i].lam, T)
        if fits is None or any(abs(clusters[j].frequency_hz - clusters[i].frequency_hz) < W for j in dropped):
            out[i] = _polished(p, clusters[i], [clusters[j].lam for j in idx if j != i],
                               [clusters[j].frequency_hz for j in merged.get(i, ())])
    return out


def _one_per_peak(clusters, fits, keep, rejected, merged) -> list[int]:
    """Step 5: two clusters closer than twice the narrower one's half-power bandwidth (each the wider
    of its pole's and its fitted peak's) are one peak; the one present at more model orders stays
    (then the stronger peak over its background); ``merged`` records what each kept one stands for."""
    def strength(i):
        return (clusters[i].n_orders, fits[i].peak_over_background if fits[i] is not None else 0.0)

    def bw(i):   # half-power bandwidth [Hz]: the wider of the cluster's pole and the fitted peak's
        return max(abs(clusters[i].lam.real), abs(fits[i].lam.real) if fits[i] is not None else 0.0) / (2 * math.pi)

    out = sorted(keep, key=strength, reverse=True)
    kept: list[int] = []
    for i in out:
        ci = clusters[i]
        dup = next((j for j in kept if abs(clusters[j].frequency_hz - ci.frequency_hz) < 2 * min(bw(i), bw(j))), None)
        if dup is None:
            kept.append(i)
        else:
            merged.setdefault(dup, []).append(i)
            rejected.append(dict(frequency_hz=ci.frequency_hz, damping_ratio=ci.damping_ratio,
                                 reason=f"the same spectral peak as the mode at {clusters[dup].frequency_hz:.3f} Hz"))
    return sorted(kept)


def _lr_limit(p: Prepared, fit) -> float:
    """The likelihood ratio a pole must reach on its neighbourhood: the ``SPLIT_P`` point of
    chi-square(4) shared among the neighbourhood's resolution cells (its width over the pole's
    half-power bandwidth, at least a bin: Bonferroni over where the pole could sit)."""
    return neighbourhood_lr_limit(fit.lam, fit.lam, p.y.shape[1] / p.fs_hz, SPLIT_P)


def _weakest_first(p: Prepared, clusters, fits, failing) -> list[int]:
    """Of failing clusters that share a neighbourhood only the weakest (smallest likelihood ratio)
    goes this round: the others were fitted with it and are judged again without it."""
    T = p.y.shape[1] / p.fs_hz

    def lr(i):
        return fits[i].likelihood_ratio if fits[i] is not None else -math.inf

    return [i for i in failing if not any(
        lr(j) < lr(i) and abs(clusters[j].frequency_hz - clusters[i].frequency_hz) < neighbourhood_hz(clusters[i].lam, T)
        for j in failing if j != i)]


def _merge_into_neighbours(p: Prepared, clusters, keep, dropped, merged) -> None:
    """A dropped cluster in a kept one's neighbourhood was part of that peak: the kept one's fit may
    move to it (the span of :func:`_polished`)."""
    T = p.y.shape[1] / p.fs_hz
    for j in dropped:
        near = [i for i in keep if abs(clusters[i].frequency_hz - clusters[j].frequency_hz)
                < neighbourhood_hz(clusters[i].lam, T)]
        if near:
            i = min(near, key=lambda i: abs(clusters[i].frequency_hz - clusters[j].frequency_hz))
            if j not in merged.get(i, []):
                merged.setdefault(i, []).append(j)


#: a growing subspace pole stands unless its peak is broader than the pole by this many fit stds
BROAD_PEAK_STDS = 3.0


def _reported(c: Cluster, fit, p: Prepared | None = None) -> tuple[float, float]:
    """Frequency [Hz] and damping ratio reported for a cluster: its Whittle fit's, except for a pole the
    subspace method finds growing: the stationary fit cannot say that a mode grows, the subspace sign
    stands - unless the fitted peak is broader than the pole's by ``BROAD_PEAK_STDS`` of the fit's damping
    std. A mode at the stability boundary, growing or decaying at ``|sigma|``, has a peak of that half-width;
    a peak 3 stds broader is not its peak but a strongly damped mode's whose subspace pole wandered past
    zero (DEV4 sample_rate 4024: a 5.4 %-damped forward mode's pole at -0.16 %, its peak fitted at
    6.4 +- 1.4 %). Nor does it stand where the record (``p``) does not hold the growth: a pole growing by
    ``e^3`` or more over the record whose component does not rise by half as much in log
    (:func:`whirlrig.analysis.ambient_growth.growth_contradicted`; DEV10 record_length 10079: a 2.69 %
    forward mode's pole at -1.107 % over 42 s, its fit 2.39 %)."""
    f, z = fit.lam.imag / (2 * math.pi), -fit.lam.real / abs(fit.lam)
    if c.damping_ratio < 0 and not (z - abs(c.damping_ratio) > BROAD_PEAK_STDS * fit.std.damping_ratio_std) \
            and not (p is not None and growth_contradicted(p.y, p.fs_hz, c.lam, c.shape)):
        return c.frequency_hz, c.damping_ratio
    return f, z


def _unsupported(p: Prepared, c: Cluster, fit) -> str | None:
    """Why the fitted peak does not support the cluster as a mode (None: it does).

    Besides the std and the peak over its background, the pole must raise the Whittle likelihood of
    its neighbourhood beyond :func:`_lr_limit` (the test a split pole and a searched mode pass): a
    subspace pole on a bump of the realisation whose fit wanders off once the poles split next to it are
    dropped is left with the std at its own pole and no significant likelihood gain there (DEV5
    close_modes 5022: 2.615 Hz at -3.7 +- 2.6 %, ratio 8.7 against 25.2; CONFIRM5 non_circular
    12000005: 3.458 Hz at -3.7 +- 2.1 %, 17.5 against 24.5; both on peaks 2.1-2.3 times their
    background). Every mode reported on DEV5 and DEV6 that is a true one passes it (the smallest ratio
    over the limit: see ``tests/analysis/test_identify_round6_ambient.py``)."""
    if fit is None:
        return "too few bins around the peak for a std"
    limit = _lr_limit(p, fit)
    if fit.likelihood_ratio < limit:
        return (f"likelihood ratio {fit.likelihood_ratio:.3g} of its pole < {limit:.3g} "
                "(no significant peak there)")
    # the std against the damping the peak says (the fit's, or the subspace pole's where that one
    # stands): a strongly damped mode's subspace pole often comes back near zero damping
    if not (fit.std.damping_ratio_std <= max(abs(_reported(c, fit, p)[1]), 0.005)):
        return f"damping std {fit.std.damping_ratio_std:.2g} larger than the damping (and 0.5 %)"
    if not (fit.peak_ratio >= MIN_PEAK):
        return f"its spectral peak is {fit.peak_ratio:.2g} times its background (< {MIN_PEAK:g})"
    # a peak that is not clear stands for a mode only with a damping the record determines, at least
    # twice its std (what a searched mode and a mode the ambient response around a tap reports on its own
    # need): a forcing's broad bump under a mode's skirt is fitted as a pole of undetermined damping (DEV6
    # coloured_forcing 6028: the 8.3 %-damped forcing bump at 3.70 Hz fitted at 3.1 +- 1.6 % on a peak 3.8
    # times its background); no true mode of DEV4-DEV6 on a peak under 30 times its background had a
    # std above 0.4 of its damping
    if fit.peak_ratio < CLEAR_PEAK and fit.std.damping_ratio_std > 0.5 * abs(_reported(c, fit, p)[1]):
        return (f"damping std {fit.std.damping_ratio_std:.2g} more than half its damping on a peak "
                f"{fit.peak_ratio:.2g} times its background (< {CLEAR_PEAK:g})")
    return None


def _split_peak(p: Prepared, clusters, fits, keep, j, merged) -> str | None:
    """Why cluster ``j`` is the split of a neighbour's peak (None: it is not). Along ``j``'s shape,
    on the bins of ``j``'s fit, the joint fit with ``j`` is compared with the fit without it, the
    neighbour's pole then free to move: a pole of the structure raises the Whittle log-likelihood
    by far more than its 4 parameters do on noise. Twice the gain is chi-square with 4 degrees of
    freedom for a pole at a given frequency; the diagram's pole sits wherever the realisation put
    a bump, so the level (``SPLIT_P``) is shared among the neighbourhood's resolution cells (its
    width over the pole's half-power bandwidth, at least a bin: Bonferroni). A pole the neighbour's
    alone fits as well, the neighbour's staying where it was, is the diagram's split of that peak."""
    fj, cj = fits[j], clusters[j]
    if fj is None:
        return None
    W = neighbourhood_hz(cj.lam, p.y.shape[1] / p.fs_hz)
    for i in sorted((i for i in keep if i != j and abs(clusters[i].frequency_hz - cj.frequency_hz) < W),
                    key=lambda i: abs(clusters[i].frequency_hz - cj.frequency_hz)):
        rest = [clusters[k].lam for k in keep if k not in (i, j)]
        null = fit_ambient_mode(p.y, p.fs_hz, clusters[i].lam, cj.shape, others=rest, window_pole=fj.centre)
        if null is None:
            continue
        lr = 2 * (null.nll - fj.nll)
        f_null = null.lam.imag / (2 * math.pi)
        limit = _lr_limit(p, fj)
        if lr < limit and abs(f_null - clusters[i].frequency_hz) < abs(f_null - cj.frequency_hz):
            merged.setdefault(i, []).append(j)
            return (f"one pole with the mode at {clusters[i].frequency_hz:.3f} Hz fits its neighbourhood as well "
                    f"(likelihood ratio {lr:.3g} < {limit:.3g})")
    return None


#: false-alarm level of the test that a stationary component's mean amplitude stands out of the noise
WEAK_LINE_P = 1e-3
#: a component whose amplitude diffusion implies a decay over the record below this (``|sigma| T``) is a line
LINE_SIGMA_T = 0.1
#: ... and whose scatter a misjudged background explains: ``Q`` within this many times the threshold
LINE_Q_FACTOR = 3.0


def _weak_line(res, n_channels: int) -> bool:
    """An undamped-looking mode whose component hardly changes over the record (its amplitude's scatter
    over the segments, beyond the noise's threshold, implies ``|sigma| T`` below ``LINE_SIGMA_T``) on a
    mean amplitude that stands out of the noise is a line, though the line removal (which asks a
    power 10 times the background and Q within the threshold) left it.

    A mode that looks undamped has a peak narrower than the resolution, its damping undetermined by
    the fit: only its diffusing amplitude tells it from a line. Its segment amplitudes scatter about
    their mean by ``E[Q] ~ L (J - 1) + J pob |sigma| T / 3`` (``|sigma| T << 1``, lines module
    docstring), so ``3 (Q - threshold) / (J pob)`` bounds ``|sigma| T`` from above. Over the noise
    alone the mean of ``J`` segment amplitudes has ``2 J pob ~ chi-square(2 L)``; above its
    ``WEAK_LINE_P`` point there is a component. (A mode within ``|sigma| T < 0.1`` of the stability
    boundary over the whole record is a limit cycle until shown otherwise, which is how a line at a
    whirl mode is reported: ``oscillations``.) CONFIRM5 rotor_lines_drift 12000003: a 0.18-amplitude line
    at 3.828 Hz, Q = 17 against 27.7, 4.3 times its background, reported at 0.005 +- 0.17 %; DEV2
    rotor_lines_drift 2023: a line at 3.660 Hz, Q = 35 against 27.7 at 976 times its background
    (``|sigma| T <= 0.003``), reported at 0.0001 +- 0.06 %. A 0.1 % mode over 300 s at 3.8 Hz has
    ``|sigma| T ~ 7``; a 0.05 % one at 2 Hz over 120 s 0.75.

    The scatter alone does not bound ``|sigma| T`` well: the de-rotation takes the mode's slow phase
    drift for a frequency error and ``|mean|^2`` of a diffusing amplitude is exponentially distributed,
    so the bound comes out 5-90 times below the true ``|sigma| T`` in a tenth of the records (0.05 % and
    0.1 % modes at 1.6-2.6 Hz over 30 and 120 s, 180 records at 25-40 dB: the smallest ratio 0.011). What
    tells the two apart is where the excess scatter comes from: a line's can only come from a background
    misjudged at its frequency (a mode's skirt under it), by a factor on ``Q`` whatever the line's
    strength - ``Q`` within ``LINE_Q_FACTOR`` times the threshold (the lines of DEV5-DEV8's ambient
    records: at most 1.63 times, but for two on a mode's peak, 4.4 and 5.3 times, whose bound is above
    ``LINE_SIGMA_T`` anyway) -, a mode's grows with its peak (those 180 modes: ``Q`` at least 5.2 times
    the threshold wherever the bound fell under ``LINE_SIGMA_T``). DEV8 low_negative_damping 8010: the
    0.05 % backward mode at 1.857 Hz over 120 s (``|sigma| T`` 0.70), ``Q`` 967 = 35 times the threshold
    at 4449 times its background, bound 0.079: a mode."""
    limit = float(_chi2.isf(WEAK_LINE_P, 2 * n_channels)) / (2 * res.n_segments)
    if not (res.power_over_background >= limit and res.statistic <= LINE_Q_FACTOR * res.threshold):
        return False
    sigma_t = 3.0 * max(res.statistic - res.threshold, 0.0) / (res.n_segments * res.power_over_background)
    return sigma_t < LINE_SIGMA_T


def _mode_line_test(p: Prepared, m: Mode, neighbours_hz, diag):
    """The stationary line test of mode ``m`` of the record ``p`` against a background that holds the
    peaks at ``neighbours_hz`` (:func:`not_lines`), recorded in ``diag["line_tests"]``; None: the
    record is too short to test."""
    res = stationary_line_test(p.y, p.fs_hz, m.frequency_hz, neighbours=list(neighbours_hz))
    if res is not None:
        diag.setdefault("line_tests", []).append(dict(res.to_dict(), where="ambient mode, its neighbours fitted"))
    return res


def _is_line(res, n_channels: int, weak: bool) -> bool:
    """The line test ``res`` says line (or, with ``weak``, the weak-line rule does)."""
    return bool(res.is_line or (weak and _weak_line(res, n_channels)))


def line_like(p: Prepared, m: Mode, neighbours_hz, diag, *, weak: bool = True) -> bool:
    """Mode ``m`` of the record ``p`` passes the stationary line test (or, with ``weak``, the weak-line
    rule) against a background that holds the peaks at ``neighbours_hz`` (:func:`not_lines`); the
    test goes to ``diag["line_tests"]``."""
    res = _mode_line_test(p, m, neighbours_hz, diag)
    return res is not None and _is_line(res, p.y.shape[0], weak)


def _stationary_undetermined(m: Mode, test) -> bool:
    """An undamped-looking mode whose component shows no diffusion over the record (the line test's ``Q``
    within its threshold) and whose damping the record does not determine (its std more than half of
    it): nothing in the record says it is a mode - a weak line, whose mean amplitude the segments are
    too short to call out of the noise (:func:`_weak_line`), while the whole record's peak is clear.
    A mode narrow enough to look undamped and strong enough for a damping twice its std diffuses far
    beyond the threshold (``Q`` at least 5.2 times it in the 180 records of :func:`_weak_line`); the
    ambient screen asks a damping twice its std of every mode on a peak that is not clear
    (:func:`_unsupported`). DEV7 rotor_lines_drift 7032: a 0.15-amplitude line at 1.705 Hz, ``Q`` 9.4
    against 27.7 at 0.82 times its background, reported at 0.17 +- 0.15 %."""
    return test.statistic <= test.threshold and m.damping_ratio_std > 0.5 * abs(m.damping_ratio)


def not_lines(p: Prepared, modes, diag, found_hz: list | None = None) -> list[Mode]:
    """Step 7: an undamped-looking mode (damping within 3 std and 0.01 % of zero) is tested as a
    stationary line (:func:`whirlrig.analysis.lines.stationary_line_test`) against a background that
    holds the peaks of the other modes fitted within 20 % of it. The test of the prepared record runs
    before any mode is known: a line on the skirt of a mode's peak sees that skirt as its own scatter
    (the references farther out see less of it) and passes for a mode (DEV4 rotor_lines_drift 4013:
    a line 1.7 % above a 0.63 %-damped backward mode, Q = 62 against 27.7, reported at 0.0002 %)."""
    out = []
    for m in modes:
        if undamped_looking(m):
            near = [o.frequency_hz for o in modes if o is not m and abs(o.frequency_hz / m.frequency_hz - 1) < 0.2]
            res = _mode_line_test(p, m, near, diag)
            if res is not None and (_is_line(res, p.y.shape[0], weak=True) or _stationary_undetermined(m, res)):
                if found_hz is not None:
                    found_hz.append(float(res.frequency_hz))
                diag.setdefault("rejected", []).append(dict(
                    frequency_hz=m.frequency_hz, damping_ratio=m.damping_ratio,
                    reason="a stationary narrow line (constant amplitude and phase over the record, the "
                           "neighbouring modes' peaks in its background)"))
                continue
        out.append(m)
    return out


def ambient_modes(p: Prepared, names: Sequence[str], rotation: str, method: str, *, max_order: int,
                  damping_limits: tuple[float, float], diag: dict, halves: bool = True,
                  clusters_out: list | None = None) -> tuple[list[Mode], int | None]:
    """Modes of an ambient record (module docstring); fills ``diag``, and ``clusters_out`` (without
    ``halves`` only) with the stabilization diagram's clusters (step 3) the modes came from.

    Step 9, lines among the modes: on a whole record (``halves``), a pole step 7 finds to be a line was
    a line the preparation's test missed (a line on a mode's peak sees that peak as its own scatter):
    while in the record it stood in the diagram for the mode under it, kept the search for a strongly
    damped mode off its peak (the own band of :func:`_own_band`) and fitted into its neighbours' peaks.
    Those lines are subtracted (:func:`subtract_lines`) and the record identified again, once (DEV8
    rotor_lines_drift 8013: the 5.97 % forward mode at 4.059 Hz under a line at 4.016 Hz, lost; found
    at 6.06 % without the line). ``diag["lines_among_modes_hz"]`` lists them."""
    if not halves:
        return _ambient_modes(p, names, rotation, method, max_order=max_order, damping_limits=damping_limits,
                              diag=diag, halves=False, clusters_out=clusters_out)
    before = {k: (list(v) if isinstance(v, list) else v) for k, v in diag.items()}
    found: list = []
    modes, order = _ambient_modes(p, names, rotation, method, max_order=max_order, damping_limits=damping_limits,
                                  diag=diag, found_lines=found)
    if not found:
        return modes, order
    diag.clear()
    diag.update(before)
    diag["lines_among_modes_hz"] = found
    return _ambient_modes(subtract_lines(p, found), names, rotation, method, max_order=max_order,
                          damping_limits=damping_limits, diag=diag)


def subtract_lines(p: Prepared, lines_hz) -> Prepared:
    """The record without the sinusoids at ``lines_hz`` [Hz] (one least-squares cosine and sine per line
    and channel, as the preparation removes the lines it finds)."""
    t = p.t_s - p.t_s[0]
    B = np.column_stack([g(2 * np.pi * f * t) for f in lines_hz for g in (np.cos, np.sin)] + [np.ones(t.size)])
    coef, *_ = np.linalg.lstsq(B, p.y.T, rcond=None)
    return dataclasses.replace(p, y=p.y - (B[:, :-1] @ coef[:-1]).T)


def _ambient_modes(p: Prepared, names, rotation, method, *, max_order, damping_limits, diag, halves=True,
                   found_lines=None, clusters_out=None):
    """Steps 1-8 of the module docstring (:func:`ambient_modes`); the lines step 7 finds go to
    ``found_lines``, the diagram's clusters to ``clusters_out``."""
    p = highpassed(p)
    diag["fs_dec_hz"] = p.fs_hz
    orders = list(range(2, max_order + 1, 2))
    clusters = ambient_clusters(p.y, p.fs_hz, p.band_hz, method, orders, damping_limits)
    if clusters_out is not None:
        clusters_out.extend(clusters)
    diag["n_clusters"] = len(clusters)
    rejected: list = diag.setdefault("rejected", [])
    if not clusters:
        # an empty stabilisation diagram is no proof of an empty band: a strongly damped mode makes no
        # stable column (step 8's case), so a whole record is still searched (DEV8 low_negative_damping
        # 8030: the 2.5 % forward mode under a -0.5 % growth, the growth and its mirror subtracted)
        if not halves:
            return [], None
        return not_lines(p, _with_damped_modes(p, [], names, rotation, damping_limits, diag), diag, found_lines), None
    every = list(range(len(clusters)))
    fits = _joint_fits(p, clusters, every)
    f_std = [f.std.frequency_std_hz if f is not None else math.inf for f in fits]
    clear = [f is not None and _clear(p, f) for f in fits]
    keep = _halves_check(p, clusters, method, orders, damping_limits, f_std, clear, rejected) if halves else every
    merged: dict = {}
    keep = _one_per_peak(clusters, fits, keep, rejected, merged)
    dropped = [i for i in every if i not in keep]
    for _ in range(4):     # the survivors fitted again without the poles dropped next to them
        fits = _joint_fits(p, clusters, keep, fits, dropped, merged)
        why = {i: _unsupported(p, clusters[i], fits[i]) or _split_peak(p, clusters, fits, keep, i, merged)
               for i in keep}
        dropped = _weakest_first(p, clusters, fits, [i for i in keep if why[i] is not None])
        if not dropped:
            break
        keep = [i for i in keep if i not in dropped]
        _merge_into_neighbours(p, clusters, keep, dropped, merged)
        rejected.extend(dict(frequency_hz=clusters[i].frequency_hz, damping_ratio=clusters[i].damping_ratio,
                             reason=why[i]) for i in dropped)
    modes = []
    for i in keep:
        c, fit = clusters[i], fits[i]
        why = _unsupported(p, c, fit)
        if why is not None:
            rejected.append(dict(frequency_hz=c.frequency_hz, damping_ratio=c.damping_ratio, reason=why))
            continue
        diag.setdefault("peak_ratios", []).append((float(c.frequency_hz), float(fit.peak_ratio)))
        whirl, ph, rr = whirl_fields(c.shape, names, rotation)
        f, z = _reported(c, fit, p)
        if c.damping_ratio < 0 and z != c.damping_ratio:
            broad = z - abs(c.damping_ratio) > BROAD_PEAK_STDS * fit.std.damping_ratio_std
            diag.setdefault("growth_unsupported", []).append(dict(
                frequency_hz=float(c.frequency_hz), damping_ratio=float(c.damping_ratio),
                why=f"its fitted spectral peak is broader ({100 * z:.2f} +- {100 * fit.std.damping_ratio_std:.2f} %) "
                    "than a growing mode's" if broad else
                    "its component does not rise over the record as that growth would (log-growth "
                    f"{log_growth(p.y, p.fs_hz, c.lam, c.shape):.2f} between the record's thirds)"))
        if c.damping_ratio < 0 and z == c.damping_ratio:      # the subspace sign stands (:func:`_reported`)
            diag.setdefault("stationary_fits", []).append(dict(
                frequency_hz=float(c.frequency_hz), damping_ratio=float(c.damping_ratio),
                fit_frequency_hz=float(fit.lam.imag / (2 * math.pi)), fit_damping_ratio=float(-fit.lam.real / abs(fit.lam))))
        modes.append(Mode(float(f), float(z), tuple(complex(x) for x in c.shape), tuple(names), whirl,
                          LABEL[method], float(fit.std.frequency_std_hz), float(fit.std.damping_ratio_std), None, ph,
                          rr))
    if halves:     # a whole ambient record (around a tap, the tap window holds the modes)
        modes = _with_damped_modes(p, modes, names, rotation, damping_limits, diag)
        # step 8, continued: a second mode on a mode's peak that the diagram merged into it
        # (:mod:`whirlrig.analysis.ambient_split`)
        modes = split_peaks(p, modes, names, rotation, damping_limits, diag)
        modes = _signed_near_zero(p, modes, diag)
    return not_lines(p, modes, diag, found_lines), selected_order([clusters[i] for i in keep])


def _signed_near_zero(p: Prepared, modes, diag) -> list[Mode]:
    """Step 8, last: the damping of a mode whose stationary fit cannot give its sign. The Whittle model has no
    growing pole: for a mode near the stability boundary (``|sigma| T`` about 1) the fitted peak's width
    is the record's and its damping comes back positive whatever the mode does, within 2 of its stds of
    zero. The one-step prediction of the mode's component (:func:`whirlrig.analysis.ambient_growth.one_step_damping`)
    assumes no stationarity, and its estimate and std are reported there (a growing mode read as stable is
    what lets a flutter test step on; DEV12 low_negative_damping 12020: -0.050 % read +0.178 +- 0.117 %, the
    one-step estimate -0.048 +- 0.066 %; 12037: -0.047 % over 300 s read +0.115 +- 0.063 %, one-step
    +0.031 +- 0.049 %). On the 19 ambient backward modes at -0.05 to +0.5 % of DEV12 low_negative_damping
    12010-12099 the one-step error was 1.3 bounds rms against the Whittle fit's 2.3 on the 14 where the
    fit is within about 2 stds of zero (the fit 0.2-0.9 bounds off on the positive ones, 2.6-5.8 on the growing
    ones). Only for a step short against the mode's correlation time (``zeta w D <= 1``, the fit's
    damping): over a longer one the ratio holds only the noise (a 1.5 % forward mode's came out at 0.4-0.8 %).
    And only where its std is at most the fit's: both are honest, and where the record's few steps make
    the one-step estimate the less precise (CONFIRM12 record_length 19000027, 88 s: 1.32 +- 1.37 % against
    the fit's 0.497 +- 0.266 %, the truth 0.518 %) the fit says more. Not where another mode lies within
    ``STEP_CLEARANCE`` times the component's low-pass (the component would not be the mode's alone), nor
    for a mode the subspace method already finds growing (its sign stands, :func:`_reported`)."""
    out = []
    for m in modes:
        new = m
        clear = all(abs(o.frequency_hz - m.frequency_hz) > STEP_CLEARANCE * STEP_LOWPASS_HZ for o in modes if o is not m)
        # the step must be short against the mode's correlation time (``zeta w D <= 1``) for the ratio
        # to hold more than the noise
        short = m.damping_ratio * abs(m.lam) * STEP_S <= 1.0
        if clear and short and 0 <= m.damping_ratio < 2 * m.damping_ratio_std:
            r = one_step_damping(p.y, p.fs_hz, m.lam, m.shape)
            if r is not None and math.isfinite(r[1]) and 0 < r[1] <= m.damping_ratio_std:
                diag.setdefault("one_step_sign", []).append(dict(
                    frequency_hz=m.frequency_hz, damping_ratio=m.damping_ratio, damping_ratio_std=m.damping_ratio_std,
                    one_step_damping_ratio=r[0], one_step_std=r[1]))
                new = dataclasses.replace(m, damping_ratio=r[0], damping_ratio_std=r[1])
        out.append(new)
    return out


#: at most this many modes the search adds to one record (:func:`_with_damped_modes`)
MAX_SEARCHED = 2


def _own_band(m: Mode) -> tuple[float, float]:
    """Frequencies [Hz] on a mode's own peak: within 3 % and twice its half-power bandwidth."""
    d = max(0.03 * m.frequency_hz, 2 * abs(m.lam.real) / (2 * math.pi))
    return m.frequency_hz - d, m.frequency_hz + d


def _replaced(c, modes):
    """The mode the candidate ``c`` replaces (its pole moved to ``c``'s peak when refitted), or None."""
    return None if c.replaces is None else next((m for m in modes if m.lam == c.replaces), None)


def _peak_ratio(m, diag) -> float:
    """The fitted peak over background of an ambient mode (``diag["peak_ratios"]``)."""
    return min(diag.get("peak_ratios", []), key=lambda fr: abs(fr[0] - m.frequency_hz), default=(0.0, math.inf))[1]


def _searched_mode(c, limits, replaced=None, diag=None) -> str | None:
    """Why the search's best pole is no mode (None: it is one): the likelihood-ratio test, then a
    damping the record determines (std at most half of it) in the plausible range, on a peak
    ``MIN_SEARCHED_PEAK`` times its background (:mod:`whirlrig.analysis.damped_search`, step 4); a mode
    it replaces must have no clear peak of its own."""
    z, s = c.damping_ratio, c.fit.std.damping_ratio_std
    if replaced is not None and _peak_ratio(replaced, diag or {}) >= CLEAR_PEAK:
        return f"its peak is that of the mode at {replaced.frequency_hz:.3f} Hz, whose peak is clear"
    if c.likelihood_ratio < c.limit:
        return f"likelihood ratio {c.likelihood_ratio:.3g} < {c.limit:.3g}"
    if not (max(limits[0], 0.0) < z <= limits[1]):
        return f"damping ratio {z:.4f} outside (0, {limits[1]:g}]"
    if not s <= 0.5 * z:
        return f"damping std {s:.2g} more than half its damping"
    if not c.fit.peak_ratio >= MIN_SEARCHED_PEAK:
        return f"its spectral peak is {c.fit.peak_ratio:.2g} times its background (< {MIN_SEARCHED_PEAK:g})"
    return None


def _with_damped_modes(p: Prepared, modes, names, rotation, limits, diag) -> list[Mode]:
    """Step 8: the strongly damped modes the diagram missed, from the likelihood-ratio search for one
    more mode (:mod:`whirlrig.analysis.damped_search`); each found one is added to the model and the
    search made again. A weak mode (peak under ``CLEAR_PEAK``) next to an added one is then tested
    again with it in the model (:func:`_still_a_mode`): the diagram's pole on a bump of the broad peak
    the search found is no mode of its own."""
    out = list(modes)
    tried = diag.setdefault("damped_search", [])
    for _ in range(MAX_SEARCHED):
        cands = damped_candidates(p.y, p.fs_hz, p.band_hz, [m.lam for m in out], [_own_band(m) for m in out])
        why_not = [_searched_mode(c, limits, _replaced(c, out), diag) for c in cands]
        best = next((c for c, w in zip(cands, why_not) if w is None), None)
        for c, w in zip(cands[:3], why_not):
            tried.append(dict(frequency_hz=c.frequency_hz, damping_ratio=c.damping_ratio,
                              damping_ratio_std=c.fit.std.damping_ratio_std, likelihood_ratio=c.likelihood_ratio,
                              limit=c.limit, peak_ratio=c.fit.peak_ratio, why_not=w))
        if best is None:
            break
        whirl, ph, rr = whirl_fields(best.shape, names, rotation)
        new = Mode(best.frequency_hz, best.damping_ratio, tuple(complex(x) for x in best.shape), tuple(names), whirl,
                   "ssi+whittle search", float(best.fit.std.frequency_std_hz), float(best.fit.std.damping_ratio_std),
                   None, ph, rr)
        gone = _replaced(best, out)
        if gone is not None:
            diag.setdefault("rejected", []).append(dict(
                frequency_hz=gone.frequency_hz, damping_ratio=gone.damping_ratio,
                reason=f"its pole, refitted, moves to the broad peak at {new.frequency_hz:.3f} Hz the search found"))
        kept = [m for m in out if m is not gone and _still_a_mode(p, m, new, out, diag)]
        if len(kept) < len(out):        # the searched pole fitted again without the poles it replaced
            fit = fit_ambient_mode(p.y, p.fs_hz, new.lam, best.shape, others=[m.lam for m in kept])
            if fit is not None:
                new = dataclasses.replace(new, frequency_hz=fit.lam.imag / (2 * math.pi),
                                          damping_ratio=-fit.lam.real / abs(fit.lam),
                                          frequency_std_hz=float(fit.std.frequency_std_hz),
                                          damping_ratio_std=float(fit.std.damping_ratio_std))
        out = kept + [new]
    return out


def _still_a_mode(p: Prepared, m: Mode, new: Mode, modes, diag) -> bool:
    """Mode ``m`` stays next to the searched mode ``new`` if its peak is clear or if, along its shape and
    on its bins, the model with its pole beats the one where ``new``'s pole alone (free to move) fits
    the peak by the likelihood ratio of :func:`_lr_limit` (the nested test of :func:`_split_peak`)."""
    T = p.y.shape[1] / p.fs_hz
    if _peak_ratio(m, diag) >= CLEAR_PEAK or abs(m.frequency_hz - new.frequency_hz) >= neighbourhood_hz(new.lam, T):
        return True
    rest = [o.lam for o in modes if o is not m]
    fit = fit_ambient_mode(p.y, p.fs_hz, m.lam, m.shape, others=rest + [new.lam])
    if fit is None:
        return True
    null = fit_ambient_mode(p.y, p.fs_hz, new.lam, m.shape, others=rest, window_pole=fit.centre)
    lr, limit = (math.inf if null is None else 2 * (null.nll - fit.nll)), _lr_limit(p, fit)
    if lr >= limit:
        return True
    diag.setdefault("rejected", []).append(dict(
        frequency_hz=m.frequency_hz, damping_ratio=m.damping_ratio,
        reason=f"the strongly damped mode at {new.frequency_hz:.3f} Hz alone fits its peak as well (likelihood "
               f"ratio {lr:.3g} < {limit:.3g})"))
    return False

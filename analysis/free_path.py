"""The free-response path of :func:`whirlrig.analysis.identify.identify`: a tap, a release, a record that grows.

:func:`free_decay_modes` runs the method on the event's window (``era``: the stabilization diagram
and its least-squares polish, :mod:`whirlrig.analysis.free_response`; ``logdec``; ``ssi`` with its
warning), then keeps only what it stands behind, in this order:

1. a tap in the window's first 0.05 s: the window starts after it
   (:func:`~whirlrig.analysis.free_response.early_tap_window`);
2. a mode that grew into a limit cycle: the window is cut to its growth
   (:func:`_growth_before_limit_cycle`);
3. stationary lines among the undamped-looking poles subtracted and the window refitted
   (:func:`_lines_among_free_modes`; a close pair of them tested on segments an integer number of
   their beat periods long, :func:`_line_pairs`);
4. undamped-looking poles that are no free response dropped: not carried over between the window's halves
   next to a stronger mode (:func:`_coherent_free_responses`), below the detection threshold against the
   residual at their own frequency (:func:`_detected_over_local_noise`), on a stronger mode's peak
   (:func:`_one_per_peak`), in a range a drifting rotor order swept (:func:`_off_swept_rotor_orders`);
   the rest refitted without them;
5. a growing record: the growing mode from the vector autoregression if the fit lost it, and the
   stationary modes under it (:func:`whirlrig.analysis.tap_and_ambient.with_stationary_modes`); a
   record with a smooth envelope from its start (a lightly damped or slowly growing mode's free
   response) whose residual is a turbulence response: its stationary modes the same way (DEV6
   low_negative_damping 6013: the 5.7 % forward mode is a stationary response there, no free one);
   under turbulence each growing pole refitted with its mirror, the conditional mean of its stationary
   part (:mod:`whirlrig.analysis.growth_pair`), and that term subtracted with it; on a white residual (a
   tapped or released record that grows) the strongly damped modes whose free response lasts only the
   window's first seconds fitted on its head (:mod:`whirlrig.analysis.growth_head`);
6. a tap on ambient response: each mode combined with the record's ambient estimate
   (:func:`whirlrig.analysis.tap_and_ambient.with_ambient`).

``opts`` is the dict :func:`~whirlrig.analysis.identify.identify` builds (names, rotation, max_order,
refine, min_energy_snr, damping_limits, known_taps, predicted_hz, rpm_range); ``diag`` collects what each step
decided.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Mapping

import numpy as np

from .ambient import ambient_modes
from .arx import var_poles
from .channels import dominant_kind
from .decay_detect import DecayWindow
from .free_response import (crop, early_tap_window, free_response_modes, half_coherence, local_detection, logdec_modes,
                            refit_modes)
from .growth_head import with_head_free_response
from .growth_pair import with_mirrored_growth
from .limit_cycle import find_limit_cycle
from .line_pairs import line_pair_test
from .modes import Mode, modal_response, undamped_looking, whirl_fields
from .multi_tap import several_taps
from .preprocess import prepare
from .refine import fixed_pole_amplitudes
from .rotor_orders import line_leftover, order_leftover
from .tap_and_ambient import turbulence_in_window, with_ambient, with_stationary_modes

__all__ = ["free_decay_modes", "SSI_ON_FREE_DECAY", "INCOHERENT", "VAR_ORDER"]


SSI_ON_FREE_DECAY = ("method 'ssi' on a free decay: covariance-driven SSI assumes a stationary response and "
                     "is biased on a decaying one (damping too low); use 'era' or 'auto'")


def _best_window(events, t) -> tuple[tuple[float, float], DecayWindow | None]:
    if not events:
        return (float(t[0]), float(t[-1])), None
    best = max(events, key=lambda d: d.peak_snr**2 * min(d.duration_s, 10.0))
    return (best.start_s, best.stop_s), best


#: a growing record's detection threshold for a decaying pole whose damping the window determines, on
#: a white residual, as a fraction of ``min_energy_snr`` (:func:`_era_modes`)
GROWTH_DAMPED_SNR = 0.3
#: ... of any other free-response window (:func:`_era_modes`)
FREE_DAMPED_SNR = 0.5


def _era_modes(p, window, opts, diag):
    """The free-response fit of ``window``. In a growing record (``opts["growth_window"]``) a decaying pole
    whose damping the window determines is kept from half the detection threshold on a white residual.

    Decision: the growing mode sets the record's range (it rises 20-100 fold over the record, the white
    floor is fixed against its end), so the other modes' released or tapped free responses reach a
    detection statistic of only 70-150 while the record determines their damping (bound under a quarter
    of it: DEV9 low_negative_damping 9035, 4.10 Hz at 2.6 %, statistic 101; 9050, 3.98 Hz at 1.7 %, 148;
    DEV5 5038, DEV4 4027 the same). The threshold 200 guards against the turbulence response (a coloured
    residual, where this does not apply) and what lines and rotor orders leave (undamped-looking poles,
    to which it does not apply either); the white floor itself gives statistics of 20-50. On the free
    decays of DEV4-DEV9 (40 seeds per category) every damped pole rejected between 100 and 200 on a
    white residual was a true mode, all in growth windows (two spurious damped ones, 48 on a white tap
    window, 148 on a coloured one, stay out). Half the threshold was not low enough: over the growing
    free decays of DEV-DEV10 (low_negative_damping) every pole so determined that a growth window rejected
    had a statistic of 65-91, and every one was a true required mode (DEV10 10061, 3.82 Hz at 2.9 %,
    statistic 80, lost; 10188 65; DEV8 8039 68; DEV6 6157 91; DEV2 2057 69; DEV3 3023 77); the one spurious
    pole rejected in those windows had 41 and a damping it does not determine. Hence 0.3 (60).

    Any other window on a white residual: from ``FREE_DAMPED_SNR`` of the threshold (the argument is the
    same, the margin over the white floor's 20-50 wider): a weak mode of a close pair released with a
    stronger one (DEV12 close_modes 12064, 2.113 Hz at 1.60 % beside 1.945 Hz at 0.48 %: statistic 185,
    damping 1.46 +- 0.22 %, lost)."""
    low = (GROWTH_DAMPED_SNR if opts.get("growth_window") else FREE_DAMPED_SNR) * opts["min_energy_snr"]
    return free_response_modes(p, window, opts["names"], opts["rotation"], p.noise_psd,
                               max_order=opts["max_order"] or 40, refine=opts["refine"],
                               min_energy_snr=opts["min_energy_snr"], damping_limits=opts["damping_limits"],
                               diag=diag, predicted_hz=opts["predicted_hz"], damped_snr=low)


#: an undamped-looking pole that is no line, next to a stronger mode, whose free response misses its
#: carry-over between the window's halves by more than this (:func:`half_coherence`) is no mode
INCOHERENT = 0.1


def _off_swept_rotor_orders(p, window, modes, t, rpm, diag) -> list[Mode]:
    """The modes outside the frequency ranges the removed rotor orders swept in ``window``.

    The screen (:func:`whirlrig.analysis.identify._screen`) drops a pole at a rotor order's mean
    frequency; a drifting rotor speed sweeps each order over the range of the measured rpm in the
    window (``rpm`` at the raw sample times ``t``) times the order, and what the order's removal
    leaves there (its amplitude follows the speed) fits poles anywhere in that range that no test can tell from a mode there
    (DEV5 rotor_lines_drift 5023: 2P swept 5.91-6.02 Hz over the free decay, a pole at 5.925 Hz
    and 0.28 +- 0.10 %; 1P swept 2.96-3.01 Hz, a pole at 2.967 Hz). The range is widened by the
    screen's tolerance. Dropped after the fit, not before its refit: the pole is the fit's model of
    that leftover, without it the leftover pulls a mode nearby (DEV5 rotor_lines_drift 5006: the
    3.61 Hz forward mode came out 0.19 % low, 1.4 tolerances, without the 3.396 Hz pole in 1P's
    3.371-3.398 Hz)."""
    if rpm is None or not p.rotor_orders or not modes:
        return list(modes)
    r = np.atleast_1d(np.asarray(rpm, float))
    if r.size == np.size(t):
        sel = (t >= window[0]) & (t <= window[1])
        r = r[sel] if np.any(sel) else r
    rpm_range = (float(np.min(r)), float(np.max(r)))
    lo, hi = rpm_range[0] / 60.0, rpm_range[1] / 60.0
    T = float(p.t_s[-1] - p.t_s[0])    # the screen's: the record's resolution, not the window's
    why = {}
    for k, m in enumerate(modes):
        # only a pole as narrow as the swept range: a broad one there is a mode on the order (rotor_orders.py)
        o = order_leftover(m, p.rotor_orders, rpm_range, T)
        if o is not None:
            why[k] = (f"in the range rotor order {o}P swept in the window ({o * lo:.3f}-{o * hi:.3f} Hz, the measured "
                      "rotor speed's range)")
    return _dropped(modes, why, diag)


def _coherent_free_responses(p, window, modes, diag) -> list[Mode]:
    """The modes without the undamped-looking poles (not lines: those went before) next to a stronger
    mode (within 15 %) that are not free responses: a free response is deterministic, the amplitudes
    fitted on the window's second half are those of its first half carried over by ``e^{lambda T}``;
    a pole fitted to the turbulence response a few per cent off a mode's peak wanders in amplitude
    and phase and does not carry over (the issue: a pole not stable over the record's halves is not
    a mode)."""
    suspects = [k for k, m in enumerate(modes) if undamped_looking(m)
                and any(abs(o.frequency_hz / m.frequency_hz - 1) <= 0.15 and np.linalg.norm(o.shape) > np.linalg.norm(m.shape)
                        for o in modes if o is not m)]
    if not suspects:
        return list(modes)
    pw = crop(p, window)
    hc = half_coherence(pw.t_s, pw.y, np.array([m.lam for m in modes]), True)
    out = []
    for k, m in enumerate(modes):
        if k in suspects and hc[k] > INCOHERENT:
            diag.setdefault("rejected", []).append(dict(
                frequency_hz=m.frequency_hz, damping_ratio=m.damping_ratio,
                reason=f"undamped-looking next to a stronger mode, its response not carried over between the "
                       f"window's halves (misfit {hc[k]:.2f} of its amplitude): a forced response, no mode"))
        else:
            out.append(m)
    return out


def _detected_over_local_noise(p, window, modes, opts, diag) -> list[Mode]:
    """The modes without the undamped-looking poles that the window's residual does not support at
    their own frequency (:func:`whirlrig.analysis.free_response.local_detection` below
    ``min_energy_snr``, the detection threshold of every free-decay pole).

    The fit's detection statistic counts a pole's energy against the white floor; in a tap on
    ambient response the residual is the turbulence response, whose level near the modes is tens
    to thousands of times that floor, and a pole fitted to it between or beside the modes passes
    the white statistic by far (DEV5 coloured_forcing 5007: 3.316 Hz at 0.52 +- 0.19 %, white
    statistic 99560, 36 against the residual there; sample_rate 5015: 3.837 Hz, 301774 and 31).
    A damped pole is left alone (its decay is what the fit determines, and a strongly damped
    mode's short free response carries little energy against a turbulence peak: DEV4 acceleration
    4014's 6.8 % forward mode, 90); an undamped-looking one is what the turbulence response fits.
    Measured on the free responses of DEV3-5 (taps and decays): spurious undamped-looking poles at
    14-75, true ones at 328 and above (DEV4 tap_on_ambient 4018, 2.54 Hz)."""
    suspects = [k for k, m in enumerate(modes) if undamped_looking(m)]
    if not suspects:
        return list(modes)
    pw = crop(p, window)
    nv = None if p.noise_psd is None else np.asarray(p.noise_psd) * pw.fs_hz / 2
    stat = local_detection(pw.t_s, pw.y, np.array([m.lam for m in modes]), np.array([m.shape for m in modes]), nv)
    thr = opts["min_energy_snr"]
    return _dropped(modes, {k: f"undamped-looking, detection statistic {stat[k]:.0f} < {thr:g} against the residual at its "
                               "frequency (the turbulence response there, not a free response)"
                            for k in suspects if stat[k] < thr}, diag)


def _dropped(modes, why: Mapping[int, str], diag) -> list[Mode]:
    """``modes`` without those indexed in ``why``, each recorded in ``diag["rejected"]`` with its reason."""
    for k, reason in why.items():
        diag.setdefault("rejected", []).append(dict(frequency_hz=modes[k].frequency_hz,
                                                    damping_ratio=modes[k].damping_ratio, reason=reason))
    return [m for k, m in enumerate(modes) if k not in why]


def free_decay_modes(t, Y, fs, p, events, method, rpm, opts, warnings, diag):
    """A free decay: the method on its window (and the ambient stretch before a tap); several known taps
    (an extended dwell): each tap's window on its own, combined (:mod:`whirlrig.analysis.multi_tap`). Of
    several detected taps the strongest is used: a detected second event may be a turbulence burst, or
    a start-of-record transient (DEV5 sample_rate 5023: 0.09 s beside the tap at 44.6 s)."""
    taps = [e for e in events if e.kind == "tap"]
    if method == "era" and opts.get("known_taps") and len(taps) >= 2:
        ref = taps.index(_best_window(taps, t)[1])
        return several_taps(p, taps, ref, lambda ps, ev, sub: free_decay_modes(t, Y, fs, ps, [ev], method, rpm, opts,
                                                                                warnings, sub), diag)
    window, best = _best_window(events, t)
    opts = dict(opts, growth_window=best is not None and best.kind == "growth")
    if method == "logdec":
        p8 = prepare(t, Y, fs, p.band_hz, samples_per_cycle=8.0, rpm=rpm)
        modes, order = logdec_modes(p8, window, opts["names"], opts["rotation"], p.noise_psd,
                                    opts["damping_limits"], diag)
    elif method == "era":
        modes, order = _era_modes(p, window, opts, diag)
        later, head = early_tap_window(p, window, modes, dominant_kind(diag["channel_kinds"]))
        if head is not None:
            diag["early_tap_test"] = head
        if later is not None:      # tapped in the first 0.05 s: the window starts after it
            window = later
            diag["decay_windows"] = [dict(w, start_s=later[0]) if w["start_s"] == best.start_s else w
                                     for w in diag.get("decay_windows", [])]
            modes, order = _era_modes(p, window, opts, diag)
        window, modes, order = _growth_before_limit_cycle(p, window, modes, order, opts, warnings, diag)
        p_clean = _lines_among_free_modes(p, window, modes, diag, best)
        if p_clean is not None:
            p = p_clean
            modes, order = _era_modes(p, window, opts, diag)
        coherent = _coherent_free_responses(p, window, modes, diag)
        coherent = _detected_over_local_noise(p, window, coherent, opts, diag)
        if len(coherent) < len(modes) and opts["refine"]:   # the rest without the dropped poles' pull
            coherent = refit_modes(p, window, coherent, opts["names"], opts["rotation"], p.noise_psd, diag)
        modes = _off_swept_rotor_orders(p, window, _one_per_peak(coherent, diag), t, rpm, diag)
        single = _unresolved_splits(modes, diag)
        if len(single) < len(modes) and opts["refine"]:   # the mode without its split's pull
            single = refit_modes(p, window, single, opts["names"], opts["rotation"], p.noise_psd, diag)
        modes = single
        _release_lines_beside_decays(p, window, modes, diag)
        if best is not None and best.kind == "growth":
            modes = _with_var_growth(p, window, modes, opts, diag)
            if not turbulence_in_window(diag):   # a tap or release: the strongly damped modes' free response
                modes = with_head_free_response(p, window, modes, opts, GROWTH_DAMPED_SNR * opts["min_energy_snr"],
                                                diag)
        smooth_on_turbulence = best is not None and best.kind == "smooth" and modes and turbulence_in_window(diag)
        if best is not None and (best.kind == "growth" or smooth_on_turbulence):   # no tap: the others are stationary
            mirrors = []
            if turbulence_in_window(diag):   # a growth under turbulence: the growing pole and its mirror
                modes, mirrors = with_mirrored_growth(p, window, modes, diag.get("drift_terms", 1), diag)
            modes = [m for m in with_stationary_modes(p, window, modes + mirrors, opts, diag)
                     if not any(m is x for x in mirrors)]
        # a record that starts decaying onto an ambient level ("start") is a tap at its first sample on that
        # ambient response: the same (DEV9 tap_on_ambient 9032: the 0.43 % backward mode, tau 14 s, dropped
        # from the 12 s window for its damping std, is determined by the 108 s of ambient response after it)
        # (only where the record's kind was detected: a record given as a free decay is identified as one)
        tapped = best is not None and (best.kind == "tap" or (best.kind == "start" and opts.get("detected", False)))
        if tapped and modes and turbulence_in_window(diag) and "limit_cycle" not in diag:
            # the fitted tap response is subtracted from the window's start: the fit took up part of
            # the ambient response, which the ambient fit corrects for (Prepared.tap_window_s)
            w_s = crop(p, window).t_s
            modes = with_ambient(dataclasses.replace(p, tap_window_s=(float(w_s[0]), float(w_s[-1]))), best, window,
                                 modes, opts, diag)
    else:  # ssi on a free decay: what was asked, with the warning
        warnings.append(SSI_ON_FREE_DECAY)
        modes, order = ambient_modes(crop(p, window), opts["names"], opts["rotation"], "ssi",
                                     max_order=opts["max_order"] or 24, damping_limits=opts["damping_limits"],
                                     diag=diag, halves=False)
    pw = crop(p, window)
    return modes, order, (float(pw.t_s[0]), float(pw.t_s[-1]))


def _growth_before_limit_cycle(p, window, modes, order, opts, warnings, diag):
    """A mode that grows into a limit cycle (:mod:`whirlrig.analysis.limit_cycle`): the window is cut
    to its growth phase and refitted, if the growth phase's damping is significantly negative and
    significantly below the plateau's (a Chow test: a linear mode's fits on two disjoint parts of its
    window agree within their std; the whole window's fit is no reference, the plateau's misfit
    inflates its std); ``(window, modes, order)``, unchanged otherwise. The plateau is no ambient
    response either, so no ambient estimate is combined with this window's."""
    pw = crop(p, window)
    for m in sorted((m for m in modes if m.damping_ratio < 3 * m.damping_ratio_std + 1e-4),
                    key=lambda m: -np.linalg.norm(m.shape)):
        lc = find_limit_cycle(pw.t_s, pw.y, pw.fs_hz, m.frequency_hz)
        if lc is None:
            continue
        test = dict(lc.to_dict(), window_damping_ratio=m.damping_ratio, window_damping_std=m.damping_ratio_std)
        sub: dict = dict(channel_kinds=diag["channel_kinds"])
        grown, order_g = _era_modes(p, (window[0], lc.growth_end_s), opts, sub)
        g = _nearest(grown, m.frequency_hz)
        held = _nearest(_era_modes(p, (lc.plateau_start_s, window[1]), opts, dict(sub))[0], m.frequency_hz)
        if g is not None and held is not None:
            test.update(growth_damping_ratio=g.damping_ratio, growth_damping_std=g.damping_ratio_std,
                        plateau_damping_ratio=held.damping_ratio, plateau_damping_std=held.damping_ratio_std)
            if (g.damping_ratio + 3 * g.damping_ratio_std < 0 and held.damping_ratio - g.damping_ratio
                    > 3 * math.hypot(held.damping_ratio_std, g.damping_ratio_std)):
                diag.update({k: v for k, v in sub.items() if k != "channel_kinds"})
                diag["limit_cycle"] = test
                warnings.append(
                    f"limit cycle: the mode at {m.frequency_hz:.3f} Hz grew into a constant amplitude "
                    f"({lc.amplitude:.3g}, channels in quadrature) from {lc.plateau_start_s:.2f} s; its damping "
                    f"{100 * g.damping_ratio:+.3f} +- {100 * g.damping_ratio_std:.3f} % is from the growth before "
                    f"{lc.growth_end_s:.2f} s (the plateau holds {100 * held.damping_ratio:+.3f} +- "
                    f"{100 * held.damping_ratio_std:.3f} %, the whole window {100 * m.damping_ratio:+.3f} %)")
                return (window[0], lc.growth_end_s), grown, order_g
        diag.setdefault("limit_cycle_tests", []).append(test)
    return window, modes, order


def _nearest(modes, f_hz: float, rel: float = 0.02):
    """The mode of ``modes`` nearest ``f_hz`` if within ``rel`` of it, else None."""
    m = min(modes, key=lambda x: abs(x.frequency_hz - f_hz), default=None)
    return m if m is not None and abs(m.frequency_hz - f_hz) < rel * f_hz else None


@dataclasses.dataclass(frozen=True)
class _Suspect:
    """A frequency the line test looks at that is no reported pole (a dropped one)."""

    frequency_hz: float


#: a dropped pole this close to zero damping [-] is tested as a line (:func:`_lines_among_free_modes`)
NEAR_ZERO_REJECTED = 1e-3


def _lines_among_free_modes(p, window, modes, diag, event=None):
    """The record without the stationary lines among the undamped-looking free-response poles, or None.

    A pole whose damping is within 3 std (and 1e-4) of zero may be a line the tap did not touch.
    The other modes' fitted responses are subtracted from the window and the stationarity test
    (:func:`whirlrig.analysis.lines.stationary_line_test`) is run at the pole's frequency on the
    whole record: a line keeps its amplitude and phase through the tap, a mode of the structure
    jumps at it (a release at the first sample of an undamped mode is the one case it cannot tell).

    Between a tap (``event``) and the window's start (the detection's guard, ~0.2 s) the tap's
    response is there and not subtracted: it is set to zero. Its leakage into the one segment that
    holds it moved that segment's amplitude of a line 500x its background enough to fail the test
    (DEV7 rotor_lines_drift 7075: lines at 2.540 and 2.600 Hz, statistics 121 and 78 against 28, both
    reported as modes at 0.001 %); the zeroed 0.2 s change a line's amplitude in a 15 s segment by ~1 %.
    """
    from .lines import stationary_line_test

    suspects = [m for m in modes if undamped_looking(m)]
    kept = [m for m in modes if m not in suspects]
    # a near-zero pole the fit dropped for its std is tested too: a line left in the record biases every
    # mode's fit (DEV7 rotor_lines_drift 7067: lines at 2.179 and 2.887 Hz, 0.002 +- 0.07 % and 0.02 +- 0.06 %,
    # dropped and not modelled; the 1.22 % backward mode between them came out 0.165 % low, 2.7 tolerances)
    suspects += [_Suspect(x["frequency_hz"]) for x in diag.get("rejected", ())
                 if abs(x["damping_ratio"]) <= NEAR_ZERO_REJECTED
                 and all(abs(x["frequency_hz"] - m.frequency_hz) > 0.01 * m.frequency_hz for m in modes)]
    if not suspects:
        return None
    pw = crop(p, window)
    t0 = float(pw.t_s[0])
    on = p.t_s >= t0
    r = p.y.copy()
    r[:, on] -= modal_response(kept, p.t_s[on] - t0)
    if event is not None and event.kind == "tap" and event.tap_s < t0:
        r[:, (p.t_s >= event.tap_s - 0.05) & ~on] = 0.0
    lines, tests, failed = [], [], []
    for m in suspects:
        # a head before the window shorter than the test's segment holds no stretch before the tap
        # to compare with, only the tap's or release's transient, unsubtracted: its leakage over the
        # first segment hid a line behind a released mode (DEV5 rotor_lines_drift 5012: a 1.634 Hz
        # line, released 0.2 s into the record, 8.7 times its background with the head, 10 needed)
        head = t0 - float(p.t_s[0]) < max(4.0, 10.0 / m.frequency_hz)
        res = stationary_line_test(r[:, on] if head else r, p.fs_hz, m.frequency_hz)
        if res is not None:
            tests.append(dict(res.to_dict(), where="free-response residual"))
            if res.is_line:
                lines.append(res.frequency_hz)
            else:
                failed.append((m, head, res))
    lines += _line_pairs(r, on, p.fs_hz, failed, tests)
    diag.setdefault("line_tests", []).extend(tests)
    if not lines:
        return None
    tt = p.t_s - p.t_s[0]
    B = np.column_stack([g(2 * np.pi * f * tt) for f in lines for g in (np.cos, np.sin)])
    coef, *_ = np.linalg.lstsq(B, r.T, rcond=None)
    diag.setdefault("residual_lines_hz", []).extend(lines)
    return dataclasses.replace(p, y=p.y - (B @ coef).T)


#: a pole whose free response falls by e^-8 over its window, with its damping beyond 3 std, is a
#: decaying mode, not what a stationary line's subtraction left (:func:`_release_lines_beside_decays`)
DECAY_OVER_WINDOW = 8.0


def _release_lines_beside_decays(p, window, modes, diag) -> None:
    """Take out of ``diag["residual_lines_hz"]`` the lines subtracted by :func:`_lines_among_free_modes`
    whose only poles within the screen's reach (:func:`whirlrig.analysis.identify._screen`: within its
    frequency tolerance and as narrow as it) are decaying modes.

    What the subtraction of a stationary line leaves is stationary too: a pole fitted to it keeps
    its amplitude over the window, ``|sigma| T`` of order one (measured on DEV-DEV8 rotor_lines_drift,
    220 records: the poles the screen dropped at these lines had ``|sigma| T`` 0.05-1.22; at the lines
    the preparation removed, which this leaves alone, up to 6.6, DEV2 2010: 1.562 Hz at 1.66 % over
    40 s). A free response that falls by e^-8 over the window, its damping determined, is none
    (DEV8 rotor_lines_drift 8022: the
    2.032 Hz backward mode at 0.711 % over 120 s, ``sigma T`` 10.9, 0.011 Hz from a line at 2.020 Hz, was
    dropped as that line's leftover: the screen's tolerance is 2 / T = 0.017 Hz, its half-power
    bandwidth 0.014 Hz). Such a line stays subtracted; only the screen no longer looks for leftovers
    at it, for there is none among the poles."""
    lines = diag.get("residual_lines_hz")
    if not lines or not modes:
        return
    T = float(p.t_s[-1] - p.t_s[0])
    Tw = float(window[1] - window[0])
    released = []
    for f in lines:
        near = [m for m in modes if line_leftover(m, f, T)]
        if near and all(-m.lam.real * Tw >= DECAY_OVER_WINDOW and m.damping_ratio > 3 * m.damping_ratio_std
                        for m in near):
            released.append(f)
    if released:
        diag["residual_lines_hz"] = [f for f in lines if f not in released]
        diag["lines_beside_decaying_modes_hz"] = released


def _line_pairs(r, on, fs, failed, tests) -> list[float]:
    """The lines among pairs of undamped-looking poles that failed the line test within 3 of its
    segment bins of each other (a pair of lines beats within a segment and passes for two modes):
    each pair tested again on segments an integer number of their beat periods long
    (:func:`whirlrig.analysis.line_pairs.line_pair_test`); the frequencies found lines."""
    out: list[float] = []
    for i, (m1, head1, res1) in enumerate(failed):
        for m2, head2, _res2 in failed[i + 1:]:
            y = r[:, on] if (head1 or head2) else r
            bins = abs(m1.frequency_hz - m2.frequency_hz) * y.shape[1] / fs / res1.n_segments
            if bins > 3.0:
                continue
            pair = line_pair_test(y, fs, m1.frequency_hz, m2.frequency_hz)
            for res in pair or ():
                tests.append(dict(res.to_dict(), where="free-response residual, line pair"))
                if res.is_line and all(abs(res.frequency_hz - f) > 1e-6 for f in out):
                    out.append(res.frequency_hz)
    return out


#: order of the vector autoregression of a growing record (:func:`_with_var_growth`)
VAR_ORDER = 8


def _with_var_growth(p, window, modes, opts, diag) -> list[Mode]:
    """A growing record whose free-response fit lost its growing mode gets it from the vector
    autoregression of the window (:func:`whirlrig.analysis.arx.var_poles`).

    The fit's forced std assumes a stationary forced response; a slowly growing mode's forced part
    grows with it (the record is mostly its stirred response, not a free decay), the std comes out
    far too large and the pole is dropped (DEV4 low_negative_damping 4022: -0.20 % over 120 s,
    std 0.25 % against a bound of 0.008 %; the subspace method then reported it at +0.14 %). The
    autoregression's least squares is the conditional likelihood given the window's first samples,
    right for a growth under turbulence: -0.209 +- 0.009 % there, and within 1.5 bounds of the truth
    on the other eight growing DEV4 low_negative_damping records. A pole growing by more than 3 std,
    in the damping range, more than 3 % (and 3 frequency stds) from every fitted mode, is added with
    its amplitudes fitted on the window with the other modes' poles fixed; the fit's own modes are
    kept as they are.
    """
    pw = crop(p, window)
    try:
        poles = var_poles(pw.y, pw.fs_hz, VAR_ORDER, band_hz=p.band_hz)
    except ValueError:
        return modes
    lo, hi = opts["damping_limits"]
    new = [a for a in poles if a.damping_ratio < -3 * a.damping_ratio_std and lo <= a.damping_ratio <= hi
           and all(abs(a.frequency_hz / m.frequency_hz - 1) > 0.03
                   and abs(a.frequency_hz - m.frequency_hz) > 3 * a.frequency_std_hz for m in modes)]
    if not new:
        return modes
    lams = np.array([m.lam for m in modes] + [a.lam for a in new])
    amps = fixed_pole_amplitudes(pw.t_s - pw.t_s[0], pw.y, lams, True)[0]
    out = list(modes)
    for a, shape in zip(new, amps[len(modes):]):
        whirl, ph, rr = whirl_fields(shape, opts["names"], opts["rotation"])
        out.append(Mode(float(a.frequency_hz), float(a.damping_ratio), tuple(complex(x) for x in shape),
                        tuple(opts["names"]), whirl, "var", float(a.frequency_std_hz), float(a.damping_ratio_std),
                        None, ph, rr))
    diag["var_growth"] = [dict(frequency_hz=a.frequency_hz, damping_ratio=a.damping_ratio,
                               damping_ratio_std=a.damping_ratio_std, order=VAR_ORDER) for a in new]
    return out


def _unresolved_splits(modes, diag) -> list[Mode]:
    """Two poles of the window whose frequencies differ by less than twice their combined frequency
    std and less than the wider one's half-power bandwidth are one mode split by the fit (the
    window does not resolve two frequencies there; a turbulence-stirred beat of the envelope): the
    weaker (smaller shape) is dropped. A close pair of the structure (0.05-0.1 Hz apart, fitted to
    0.005-0.01 Hz) stays (DEV7 record_length 7013: 2.4646 +- 0.0079 and 2.4597 +- 0.0097 Hz in a
    33 s window, one 2.471 Hz mode)."""
    drop: dict[int, str] = {}
    for i, a in enumerate(modes):
        for j, b in enumerate(modes):
            df = abs(a.frequency_hz - b.frequency_hz)
            bw = max(abs(a.lam.real), abs(b.lam.real)) / (2 * math.pi)
            if i != j and j not in drop and np.linalg.norm(a.shape) < np.linalg.norm(b.shape) \
                    and df < min(2 * math.hypot(a.frequency_std_hz, b.frequency_std_hz), bw):
                drop[i] = (f"within {df:.4f} Hz of the stronger pole at {b.frequency_hz:.3f} Hz (less than twice "
                           "their frequency std and the half-power bandwidth): one mode split by the fit")
                break
    return _dropped(modes, drop, diag)


def _one_per_peak(modes, diag) -> list[Mode]:
    """An undamped-looking pole (not a line) on the peak of a stronger, damped mode (within twice the
    wider half-power bandwidth, or 0.5 % as in :mod:`whirlrig.analysis.free_response`, step 4) is
    that mode's turbulence response in the window (or a growing mode's stationary part): dropped."""
    out = []
    for m in modes:
        bw = abs(m.lam.real) / (2 * math.pi)
        host = next((o for o in modes if o is not m and abs(o.damping_ratio) > 3 * o.damping_ratio_std
                     and abs(o.frequency_hz - m.frequency_hz) < max(2 * max(bw, abs(o.lam.real) / (2 * math.pi)),
                                                                    0.005 * o.frequency_hz)
                     and np.linalg.norm(o.shape) > np.linalg.norm(m.shape)), None)
        if host is not None and undamped_looking(m):
            diag.setdefault("rejected", []).append(dict(
                frequency_hz=m.frequency_hz, damping_ratio=m.damping_ratio,
                reason=f"undamped-looking, on the peak of the mode at {host.frequency_hz:.3f} Hz (its turbulence "
                       "response in the window, or a line the test could not separate from it)"))
        else:
            out.append(m)
    return out

"""The stationary part of a record with a free response, and an ambient record that grows.

A tap on the ambient response
-----------------------------
When the tap window's residual holds a turbulence response and the record holds at least 20 s of
ambient response outside the window, the whole record is identified as an ambient one too: the
fitted tap response subtracted from the tap on and the settling after the tap zeroed
(:func:`ambient_residual`), so the stationary information of the stretches before and after the
tap is used, not only of the one before. Each mode's two estimates are combined by their inverse
variances (the tap's dominates for a lightly damped mode: its std is several times smaller; a
strongly damped, weakly excited forward mode's information is mostly in the ambient response);
the combination is kept only when the two agree within 3 times the std of their difference. Two
tap modes of one shape that agree with one ambient mode are the tap fit's split of that mode: the
ambient estimate is reported (:func:`_split_in_window`). A
mode that only the ambient response determines (its damping at least twice its std, on a clear
spectral peak of its own - 10 times its background, which stands in for the record halves the
ambient step skips here - and either more than 10 % from every tap mode or with a pole of the tap
window's diagram there) is reported from it (:func:`with_ambient`). (The ambient estimate also uses
the turbulence response inside the tap window, which the tap estimate's forced std accounts for:
where the window spans most of the record the combined std is optimistic by up to sqrt(2).)

A growing mode in an ambient record
-----------------------------------
A mode that grows during an ambient record is a free response out of its initial state (plus a
part the forcing stirs, which decays backwards in time at the mirrored rate), not a stationary
process. The event detection catches a clear growth; if the subspace method finds a mode with a
damping significantly below zero (2 std), the whole record is identified as a free response
(:func:`ambient_or_growing`), and the modes it does not hold (a stationary forward mode under the
growing one) are taken from the subspace method on the record with the fitted growing response
subtracted (:func:`with_stationary_modes`).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from .ambient import CLEAR_PEAK, ambient_modes, highpassed, subtract_lines
from .close_neighbour import hidden_neighbours
from .free_response import crop, free_response_modes
from .modes import Mode, modal_response
from .rotor_orders import order_leftover
from .stabilization import mac
from .stalled_fit import finish_stalled

__all__ = ["MIN_AMBIENT_S", "ambient_residual", "with_ambient", "with_stationary_modes", "ambient_or_growing",
           "turbulence_in_window"]


#: ambient response needed around a tap (the record outside the tap window) to use it [s]
MIN_AMBIENT_S = 20.0
#: tap modes of shapes this alike that agree with one ambient mode are that mode split (:func:`_split_in_window`)
SPLIT_MAC = 0.9


def turbulence_in_window(diag) -> bool:
    """The tap window's residual is coloured by a turbulence response (no ambient response: nothing
    to gain from the record around the tap, whose subspace poles would be noise)."""
    return (diag.get("uncertainty") or {}).get("residual") == "coloured"


def ambient_residual(p, tap_s: float, window, modes):
    """The record around a tap as a stationary record: the fitted tap response of ``modes`` (their
    complex amplitudes refer to the window's first sample) subtracted from the tap on, and the
    settling between the tap and the window (the pulse itself, an accelerometer's feed-through)
    zeroed; ``(prepared, seconds of ambient response outside the window)``."""
    t0 = float(crop(p, window).t_s[0])
    on = p.t_s >= tap_s
    r = p.y.copy()
    r[:, on] -= modal_response(modes, p.t_s[on] - t0)
    r[:, (p.t_s >= tap_s - 0.1) & (p.t_s < t0)] = 0.0
    outside = float(p.t_s[-1] - p.t_s[0]) - (window[1] - tap_s)
    return dataclasses.replace(p, y=r), outside


def with_ambient(p, best, window, modes, opts, diag) -> list[Mode]:
    """Combine each tap mode with its estimate from the whole record as an ambient one (module
    docstring); a strongly damped mode the tap window lost is reported from it when it is determined."""
    pa, outside = ambient_residual(p, best.tap_s, window, modes)
    if outside < MIN_AMBIENT_S:
        return modes
    sub: dict = {}
    clusters: list = []    # the diagram the ambient modes came from (_order_unstable)
    try:   # no record halves: a combined estimate must agree with the tap's, a reported one needs a clear peak
        amb, _ = ambient_modes(pa, opts["names"], opts["rotation"], "ssi", max_order=24,
                               damping_limits=opts["damping_limits"], diag=sub, halves=False, clusters_out=clusters)
    except ValueError as err:
        diag["ambient_around_tap"] = {"ambient_s": outside, "error": str(err)}
        return modes
    # what a removed rotor order left is no estimate of a mode on it (rotor_orders.py; DEV7 rotor_lines_drift
    # 7067: the 1P leftover at 3.626 Hz, 0.45 %, outweighed the tap's 4.9 +- 1.7 % forward mode on 1P)
    T = float(p.t_s[-1] - p.t_s[0])
    amb = [a for a in amb if order_leftover(a, p.rotor_orders, opts.get("rpm_range"), T) is None]
    out, used = [], []
    match = [_agreeing(amb, m) for m in modes]
    for m, a in zip(modes, match):
        split = _split_in_window(a, modes, match)
        if split:
            if m is split[0]:
                out.append(dataclasses.replace(a, method="ssi (around the tap)"))
                used.append(dict(frequency_hz=a.frequency_hz, damping_ratio=a.damping_ratio,
                                 damping_ratio_std=a.damping_ratio_std, combined=False, split_in_window=True))
                diag.setdefault("rejected", []).extend(dict(
                    frequency_hz=x.frequency_hz, damping_ratio=x.damping_ratio,
                    reason=f"the tap window's split of the one mode at {a.frequency_hz:.3f} Hz of the ambient "
                           "response around the tap (the same shape), reported from that") for x in split)
        elif a is not None:
            w1, w2 = m.damping_ratio_std ** -2, a.damping_ratio_std ** -2
            v1, v2 = m.frequency_std_hz ** -2, a.frequency_std_hz ** -2
            out.append(dataclasses.replace(
                m, damping_ratio=(w1 * m.damping_ratio + w2 * a.damping_ratio) / (w1 + w2),
                damping_ratio_std=(w1 + w2) ** -0.5, frequency_hz=(v1 * m.frequency_hz + v2 * a.frequency_hz) / (v1 + v2),
                frequency_std_hz=(v1 + v2) ** -0.5, method="era+ssi", crb_ratio=None))
            used.append(dict(frequency_hz=a.frequency_hz, damping_ratio=a.damping_ratio,
                             damping_ratio_std=a.damping_ratio_std, combined=True))
        else:
            out.append(m)
    # a close neighbour of a tap mode that the tap cannot resolve and the subspace diagram merges
    # (:mod:`whirlrig.analysis.close_neighbour`), reported from the ambient stretch with its std
    near = hidden_neighbours(p, highpassed(pa), window, modes, opts["names"], opts["rotation"], opts["damping_limits"],
                             diag.get("rejected", []),
                             lambda a, ms, poles: _determined_elsewhere(a, ms, poles, tested=True), diag)
    out += near
    paired = {round(u["frequency_hz"], 9) for u in used}
    for a in amb:
        if round(a.frequency_hz, 9) in paired:
            continue
        peak = min(sub.get("peak_ratios", []), key=lambda fr: abs(fr[0] - a.frequency_hz), default=(0.0, 0.0))[1]
        if peak >= CLEAR_PEAK and _determined_elsewhere(a, modes + near, diag.get("rejected", [])):
            if (why := _order_unstable(a, clusters, T) or _beyond_plausible(a, opts["damping_limits"])) is not None:
                diag.setdefault("rejected", []).append(dict(frequency_hz=a.frequency_hz,
                                                            damping_ratio=a.damping_ratio, reason=why))
                continue
            out.append(dataclasses.replace(a, method="ssi (around the tap)"))
            used.append(dict(frequency_hz=a.frequency_hz, damping_ratio=a.damping_ratio,
                             damping_ratio_std=a.damping_ratio_std, combined=False, reported=True))
    diag["ambient_around_tap"] = {"ambient_s": outside, "modes": used, "n_ambient_modes": len(amb),
                                  "peak_ratios": sub.get("peak_ratios", [])}
    return out


def _agreeing(amb, m):
    """The ambient mode that tap mode ``m`` is combined with (module docstring): the nearest one, when
    it agrees in frequency (within 2 % and 4 stds of the difference) and in damping (3 stds), or None."""
    a = min(amb, key=lambda x: abs(x.frequency_hz - m.frequency_hz), default=None)
    ok = a is not None and abs(a.frequency_hz - m.frequency_hz) <= max(0.02 * m.frequency_hz,
                                                                        4 * math.hypot(a.frequency_std_hz,
                                                                                       m.frequency_std_hz))
    ok = ok and all(math.isfinite(x) and x > 0 for x in (a.damping_ratio_std, m.damping_ratio_std,
                                                           a.frequency_std_hz, m.frequency_std_hz))
    ok = ok and abs(a.damping_ratio - m.damping_ratio) <= 3 * math.hypot(a.damping_ratio_std, m.damping_ratio_std)
    return a if ok else None


def _split_in_window(a, modes, match) -> list[Mode]:
    """The tap ``modes`` that are the split of ambient mode ``a`` (``match``: the ambient mode each is
    combined with, :func:`_agreeing`), or none. Two tap modes of one shape (MAC at least ``SPLIT_MAC``) that both agree with one ambient mode
    are the tap fit's split of that mode, not two modes: the ambient response around the tap, which
    resolves the band far finer (1 / T over the record, against the window's decay), holds one mode
    there on a clear peak, and a second mode of the structure beside a whirl mode would not share its
    shape (on the two channels the whirl modes are circular and orthogonal, a planar neighbour is
    linear: MAC 0.5 with a circular mode). Neither split pole is that mode's estimate (each is
    narrower than the peak they share), so the ambient estimate is reported (DEV12 non_circular
    12050: the 3.487 Hz 1.65 % forward mode fitted in the tap window as 3.385 Hz 1.29 % and 3.504 Hz
    1.30 %, MAC 0.999, both combined with the one 3.490 Hz 1.72 +- 0.34 % ambient mode and reported
    as two; DEV11 sample_rate 11023: 4.473 Hz 4.31 % as 4.417 Hz 2.71 % and 4.543 Hz 1.81 %, MAC 1.000,
    the ambient mode 4.503 Hz 4.23 +- 0.96 %)."""
    split = [m for m, b in zip(modes, match) if a is not None and b is a]
    if len(split) > 1 and all(mac(np.asarray(x.shape), np.asarray(y.shape)) >= SPLIT_MAC for x in split for y in split):
        return split
    return []


def _order_unstable(a, clusters, T: float) -> str | None:
    """Why the ambient mode ``a`` (reported on its own from the record around a tap) is no stable pole
    of one resonance (None: it is). Around a tap no record half confirms a pole (``halves=False``), and a
    clear peak stands in for that; a broad hump of the forcing spectrum makes a clear peak too, and the
    diagram's poles on it sit wherever the order puts them on its flanks. A structural pole's frequency
    over the model orders scatters far less than its own half-power half-width ``f |zeta|`` (at least
    the record's resolution ``1 / T``); poles that scatter by more are not one resonance (DEV12
    acceleration 12088: a 3.523 Hz cluster at 0.41 %, spread 0.026 Hz against a half-width of
    0.014 Hz, the hump the 3.2 Hz turbulence corner makes in an accelerometer's spectrum, reported at
    2.97 % beside the true 4.10 Hz forward mode. The eleven true modes this step reported on DEV9-DEV12
    spread by at most 0.25 of that width)."""
    c = min(clusters, key=lambda c: abs(c.frequency_hz - a.frequency_hz), default=None)
    if c is None or abs(c.frequency_hz / a.frequency_hz - 1) > 0.02:
        return None
    width = max(c.frequency_hz * abs(c.damping_ratio), 1.0 / T)
    if c.frequency_spread_hz > width:
        return (f"its diagram's poles scatter over the orders by {c.frequency_spread_hz:.3g} Hz, more than their "
                f"half-power half-width {width:.3g} Hz (no stable pole; around a tap, no record half confirms it)")
    return None


def _beyond_plausible(a, limits) -> str | None:
    """Why the ambient mode ``a`` (reported on its own from the record around a tap) may be a hump of
    the forcing rather than a mode (None: it is placed in the structure's range). The ambient response
    alone stands for it - no tap mode is near, though a tap excites every mode of the structure - and a
    broad bump of the turbulence spectrum comes back as a pole at 10-20 % (:mod:`whirlrig.analysis.identify`,
    ``damping_limits``): the record must place its damping inside the plausible range, 2 stds below the
    upper limit, not only its estimate (DEV12 coloured_forcing 12085: a 9.0 %-damped forcing bump at
    1.54 Hz reported at 1.602 Hz, 9.92 +- 2.41 %; the eleven true modes this step reported on
    DEV9-DEV12 reach at most 6.27 + 2 x 1.15 = 8.57 %)."""
    hi = a.damping_ratio + 2 * a.damping_ratio_std
    if hi > limits[1]:
        return (f"damping {100 * a.damping_ratio:.2f} +- {100 * a.damping_ratio_std:.2f} %, not placed 2 stds inside the "
                f"plausible range (upper limit {100 * limits[1]:g} %): a forcing bump's as well as a mode's")
    return None


def _own_peak(a, modes) -> bool:
    """Mode ``a`` is on a spectral peak of its own: farther from each of ``modes`` than twice the
    wider half-power bandwidth, 3 % and 3 frequency stds (nearer, it is the same peak split by a
    realisation, or the stationary part of a growing mode)."""
    bw_a = abs(a.lam.real) / (2 * math.pi)
    return all(abs(a.frequency_hz - m.frequency_hz) > max(0.03 * a.frequency_hz, 3 * a.frequency_std_hz,
                                                         2 * max(bw_a, abs(m.lam.real) / (2 * math.pi)))
               for m in modes)


def _determined_elsewhere(a, modes, tap_poles, tested: bool = False) -> bool:
    """An ambient mode the tap window did not report is reported when the record determines it: a
    damping at least twice its std (a subspace pole whose damping is not determined is no mode to
    report on its own), on a spectral peak of its own (farther from every tap mode than twice the
    wider half-power bandwidth, and 3 %: nearer, it is the same peak split by the realisation),
    and either more than 10 % from every tap mode (a separate part of the spectrum) or with a pole
    of the tap window's stabilization diagram at its frequency (``tap_poles``: the candidates the
    tap fit rejected - a tap excites every mode, so a mode of the structure next to a tap mode has
    its pole there; a split of that mode's ambient peak does not).

    A damping within 2 std of zero is reported too when the tap window holds the mode as well,
    fitted and dropped only for its damping std: two independent records of one mode (a pole
    of the tap's fit, a clear peak of the ambient response) establish it, and near flutter a real
    mode's damping is small against its std - which is what the procedure must see, not "no mode"
    (CONFIRM6 acceleration 13000010: the 0.211 % backward mode, dropped from the tap at 0.07 +- 0.064 %,
    on an ambient peak thousands of times its background at 0.149 +- 0.109 %). A significantly
    negative ambient damping is not: the tap, which would show a growth, holds none (DEV4 close_modes
    4001: -1.71 +- 0.10 % around a tap, no such mode).

    ``tested``: a close neighbour's pole that passed the likelihood-ratio test of a second pole
    beside a tap mode, fitted jointly with it (:mod:`whirlrig.analysis.close_neighbour`): that test,
    not a tap pole, tells it from a split of the tap mode's peak (DEV7 close_modes 7027: 2.459 Hz
    at 1.36 +- 0.48 %, the truth 2.457 Hz at 0.95 %, no tap pole there)."""
    if not _own_peak(a, modes):
        return False
    tol = max(0.02 * a.frequency_hz, 3 * a.frequency_std_hz)
    poles = [r for r in tap_poles if abs(r["frequency_hz"] - a.frequency_hz) <= tol]
    if not (a.damping_ratio > 0 and a.damping_ratio_std <= 0.5 * a.damping_ratio):   # not determined away from zero
        return a.damping_ratio >= -2 * a.damping_ratio_std and any(r["reason"].startswith("damping std") for r in poles)
    return tested or all(abs(a.frequency_hz / m.frequency_hz - 1) > 0.1 for m in modes) or bool(poles)


def _finished(p, modes, diag, limits) -> list[Mode]:
    """The ambient ``modes`` of ``p`` with their Whittle fits stalled at the background's floor finished
    (:mod:`whirlrig.analysis.stalled_fit`), on the record they were identified on (the lines among the
    modes subtracted, high-passed: :func:`whirlrig.analysis.ambient.ambient_modes`); which modes are
    reported stays as it was."""
    lines = diag.get("lines_among_modes_hz")
    return finish_stalled(highpassed(subtract_lines(p, lines) if lines else p), modes, diag, limits)


def ambient_or_growing(p, method, opts, diag):
    """An ambient record; a significantly growing mode makes it a free response (module docstring)."""
    modes, order = ambient_modes(p, opts["names"], opts["rotation"], method, max_order=opts["max_order"] or 24,
                                 damping_limits=opts["damping_limits"], diag=diag)
    modes = _finished(p, modes, diag, opts["damping_limits"])
    window = (float(p.t_s[0]), float(p.t_s[-1]))
    if method == "ssi" and any(m.damping_ratio < -2 * m.damping_ratio_std for m in modes):
        sub: dict = {}
        grown, g_order = free_response_modes(p, window, opts["names"], opts["rotation"], p.noise_psd,
                                             max_order=opts["max_order"] or 40, refine=True,
                                             min_energy_snr=opts["min_energy_snr"],
                                             damping_limits=opts["damping_limits"], diag=sub,
                                             predicted_hz=opts["predicted_hz"])
        if grown:
            # the growing modes from the free response, the others (stationary, e.g. the forward
            # mode under a growing backward one) from the subspace method on the rest
            diag["growing"] = {"subspace_modes": [m.to_dict() for m in modes], "free_response": sub}
            return with_stationary_modes(p, window, grown, opts, diag), g_order, window
        modes = _growth_unsupported(modes, diag)
    return modes, order, window


def with_stationary_modes(p, window, grown, opts, diag) -> list[Mode]:
    """A record that grows is a free response of its growing mode; the other modes stay a
    stationary response there (a forward mode under a growing backward one): the subspace method's
    modes the free response does not hold are added, identified on the record with the fitted
    free response subtracted (the growing mode would dominate its covariances). The same for a
    record taken as a free response from its start with a smooth envelope and no tap
    (:func:`whirlrig.analysis.free_path.free_decay_modes`): a near-zero mode dominating an ambient
    record has an envelope that hardly wanders, and the modes under it are stationary (DEV6
    low_negative_damping 6013: the 5.7 % forward mode under a -0.05 % backward one)."""
    if not grown:
        # no free response in the record: the detected growth (or smooth envelope) is a stationary
        # response's wander - over 300 s a 0.1 % mode's envelope (correlation time 1 / (zeta w) = 86 s
        # at 1.85 Hz) rises with rank correlation 0.7 often enough. Nothing grows for the stationary
        # modes to be "under": none is reported here, and identify takes the record as an ambient one,
        # whose modes are not held to the |zeta| >= 2 std below, which a 0.1 % mode rarely meets
        # (DEV9 low_negative_damping 9030: 0.103 +- 0.065 % as an ambient record, lost here)
        diag["stationary_modes_added"] = []
        return []
    sub: dict = {}
    pa, _ = ambient_residual(p, window[0], window, grown)
    try:
        amb, _ = ambient_modes(pa, opts["names"], opts["rotation"], "ssi", max_order=24,
                               damping_limits=opts["damping_limits"], diag=sub)
    except ValueError:
        return grown
    # a stationary mode is one the record determines (damping at least twice its std, as a mode the
    # ambient response around a tap reports on its own: :func:`_determined_elsewhere`); a subspace pole
    # whose damping it does not determine is the residual's noise (DEV4 low_negative_damping 4004: a
    # 1.41 Hz pole at 4.9 +- 3.0 % in a 30 s record, no mode there)
    kept = [f for m, f in zip(amb, _finished(pa, amb, sub, opts["damping_limits"])) if m.damping_ratio >= -2 * m.damping_ratio_std
            and _own_peak(m, grown) and m.damping_ratio_std <= 0.5 * abs(m.damping_ratio)]
    diag["stationary_modes_added"] = [m.to_dict() for m in kept]
    return list(grown) + kept


def _growth_unsupported(modes, diag) -> list[Mode]:
    """The subspace method found a mode growing that the free-response fit of the whole record does
    not hold (no growing response there): its sign is the subspace method's wander over a stationary
    peak, not a growth; the mode's stationary (Whittle) estimate is reported instead, with a warning
    (:func:`identify`)."""
    fits = {round(x["frequency_hz"], 9): x for x in diag.get("stationary_fits", [])}
    out = []
    for m in modes:
        x = fits.get(round(m.frequency_hz, 9))
        if x is not None and m.damping_ratio < -2 * m.damping_ratio_std:
            diag.setdefault("growth_unsupported", []).append(dict(
                frequency_hz=m.frequency_hz, damping_ratio=m.damping_ratio,
                why="the free-response fit of the record holds no growth"))
            m = dataclasses.replace(m, frequency_hz=x["fit_frequency_hz"], damping_ratio=x["fit_damping_ratio"])
        out.append(m)
    return out

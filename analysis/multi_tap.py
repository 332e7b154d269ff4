"""Several taps in one record: each tap's window identified on its own, the estimates combined.

An extended dwell (:func:`whirlrig.procedures.decisions.step_decision`: the std too large to
decide, or an oscillation to look at longer) taps again at the same speed, so that the step's
estimate is made from more information. One window (the strongest tap's) would throw the rest
away, and worse: the record around it, identified as an ambient one to combine with the tap
(:func:`whirlrig.analysis.tap_and_ambient.with_ambient`), holds the other taps' free responses,
which are no stationary response. On the twin at 11.0 m/s (coverage variant 2024#4, 3.9x
turbulence, true backward damping 0.373 %) that gave 0.083 +- 0.072 %: 4 std low; the two taps
alone give no backward mode and 0.18 +- 0.26 %.

The steps, for the free-response path (:func:`whirlrig.analysis.free_path.free_decay_modes`):

1. :func:`tap_segments`: tap ``k``'s segment runs from it to the next tap (the first from the
   record's start, so the stretch before it stays its ambient head); each is identified as a
   record of its own. A tap's free response goes on after the next tap, but the next window's
   fitted amplitudes include what is left of it (superposition: the same poles), so the segments
   need nothing subtracted.
2. :func:`combine_windows`: the modes of the windows matched by frequency (within 2 % and 4
   stds) and whirl tag, and combined by inverse variance. Free responses of separate taps are
   separate realisations of the same poles; their estimates' errors (the turbulence response in
   each window) are independent when the mode's correlation time ``1/(zeta omega)`` is short
   against a window and correlated otherwise, which the combined std does not know. So the
   scatter is checked: when the estimates disagree by more than their stds say (reduced
   chi-square above 1), the std is scaled by its square root (the Birge ratio, as
   particle-data averages are). A mode found in one window only is reported from it: it passed
   that window's own screens, and a mode near flutter that one tap misses (the other tap excited
   it above the turbulence response) is what an extended dwell is for.
3. :func:`others_removed`: for the ambient estimate around the taps, every tap's fitted response
   but the reference's is subtracted from its segment, and the settling after it zeroed, so that
   the record is the stationary response plus the reference tap's free response, which
   :func:`~whirlrig.analysis.tap_and_ambient.with_ambient` subtracts itself.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Sequence

import numpy as np

from .free_response import crop
from .modes import Mode, modal_response
from .refine import fixed_pole_amplitudes
from .tap_and_ambient import with_ambient

__all__ = ["MATCH_REL", "tap_segments", "combine_windows", "others_removed", "several_taps"]

#: modes of two windows within this fraction of each other's frequency (and 4 frequency stds) are one mode
MATCH_REL = 0.02


def tap_segments(t_s: np.ndarray, taps_s: Sequence[float]) -> list[tuple[float, float]]:
    """``[(start_s, stop_s)]`` of each tap's segment: the record's start (the first tap's) or the tap
    to the next tap (the last: to the record's end)."""
    edges = [float(t_s[0])] + [float(x) for x in taps_s[1:]] + [float(t_s[-1]) + 1.0]
    return list(zip(edges[:-1], edges[1:]))


def _combine(values: np.ndarray, stds: np.ndarray) -> tuple[float, float, float]:
    """(inverse-variance mean, its std scaled by the Birge ratio when above 1, reduced chi-square)."""
    ok = np.isfinite(stds) & (stds > 0)
    if not np.any(ok):
        return float(values[0]), float(stds[0]), float("nan")
    v, s = values[ok], stds[ok]
    w = s ** -2.0
    mean = float(np.sum(w * v) / np.sum(w))
    std = float(np.sum(w) ** -0.5)
    if v.size < 2:
        return mean, std, float("nan")
    red = float(np.sum(w * (v - mean) ** 2) / (v.size - 1))
    return mean, std * math.sqrt(max(red, 1.0)), red


def _same_mode(a: Mode, b: Mode) -> bool:
    tol = max(MATCH_REL * a.frequency_hz, 4 * math.hypot(
        *(x if math.isfinite(x) else 0.0 for x in (a.frequency_std_hz, b.frequency_std_hz))))
    return a.whirl == b.whirl and abs(a.frequency_hz - b.frequency_hz) <= tol


def combine_windows(fits: Sequence[Sequence[Mode]]) -> tuple[list[Mode], list[dict]]:
    """The modes of several windows' fits (one list per window) combined (module docstring, step 2).

    Each combined mode keeps the shape, whirl tag and method of its most precise estimate (smallest
    damping std; its shape refers to that window's first sample). Returns ``(modes, report)``:
    per mode the windows' estimates, the reduced chi-squares of damping and frequency, and the
    std's scale.
    """
    entries = sorted(((k, m) for k, ms in enumerate(fits) for m in ms),
                     key=lambda km: km[1].damping_ratio_std if math.isfinite(km[1].damping_ratio_std) else math.inf)
    groups: list[list[tuple[int, Mode]]] = []
    for k, m in entries:
        g = next((g for g in groups if _same_mode(g[0][1], m) and all(j != k for j, _ in g)), None)
        if g is None:
            groups.append([(k, m)])
        else:
            g.append((k, m))
    out, report = [], []
    for g in groups:
        ref = g[0][1]
        z, zs, zr = _combine(np.array([m.damping_ratio for _, m in g]), np.array([m.damping_ratio_std for _, m in g]))
        f, fs, fr = _combine(np.array([m.frequency_hz for _, m in g]), np.array([m.frequency_std_hz for _, m in g]))
        mode = ref if len(g) == 1 else dataclasses.replace(
            ref, frequency_hz=f, damping_ratio=z, frequency_std_hz=fs, damping_ratio_std=zs, crb_ratio=None,
            method=f"{ref.method} ({len(g)} taps)")
        out.append(mode)
        report.append(dict(frequency_hz=mode.frequency_hz, damping_ratio=mode.damping_ratio,
                           damping_ratio_std=mode.damping_ratio_std, whirl=mode.whirl,
                           windows=[dict(window=k, frequency_hz=m.frequency_hz, damping_ratio=m.damping_ratio,
                                         damping_ratio_std=m.damping_ratio_std) for k, m in sorted(g, key=lambda x: x[0])],
                           damping_reduced_chi2=zr, frequency_reduced_chi2=fr,
                           std_scale=math.sqrt(max(zr, 1.0)) if math.isfinite(zr) else 1.0))
    order = np.argsort([m.frequency_hz for m in out])
    return [out[i] for i in order], [report[i] for i in order]


def others_removed(t_s: np.ndarray, y: np.ndarray, segments, windows, fits, taps_s, ref: int,
                   ref_modes: Sequence[Mode], settle_s: float = 0.1) -> np.ndarray:
    """``y`` with every tap's fitted response but tap ``ref``'s subtracted (module docstring, step 3).

    ``segments``: :func:`tap_segments`; ``windows[k]``: window ``k``'s fit window (its modes'
    amplitudes refer to its first sample); ``fits[k]``: its modes. After the reference tap's segment
    the reference response ``ref_modes`` (as the ambient step will subtract it, amplitudes at
    ``windows[ref][0]``) is added back where the later segment's fit, which holds its tail, was
    subtracted. The settling between each other tap and its window is zeroed.
    """
    r = np.array(y, dtype=float, copy=True)
    for k, ((lo, hi), (w0, _w1), modes, tap) in enumerate(zip(segments, windows, fits, taps_s)):
        if k == ref:
            continue
        on = (t_s >= max(lo, tap)) & (t_s < hi)
        r[:, on] -= modal_response(modes, t_s[on] - w0)
        if k > ref:
            r[:, on] += modal_response(ref_modes, t_s[on] - windows[ref][0])
        r[:, (t_s >= tap - settle_s) & (t_s < w0)] = 0.0
    return r


def several_taps(p, taps, ref: int, fit_segment, opts, diag):
    """The free-response path on a record with several taps (module docstring): ``(modes, order, window)``.

    ``taps``: the tap events (:class:`~whirlrig.analysis.decay_detect.DecayWindow`) in time order;
    ``ref``: the index of the strongest (the reference for the ambient step); ``fit_segment(p_seg,
    event, sub_diag)``: the one-tap path on a segment, ``(modes, order, window)``. A segment that
    holds enough ambient response of its own has combined it already (its record holds no other
    tap); otherwise the whole record's ambient response is used once, with the other taps removed.
    """
    segments = tap_segments(p.t_s, [e.tap_s for e in taps])
    fits, windows, orders, subs = [], [], [], []
    for (lo, hi), ev in zip(segments, taps):
        sel = (p.t_s >= lo) & (p.t_s < hi)
        sub: dict = dict(channel_kinds=diag["channel_kinds"])
        modes, order, window = fit_segment(dataclasses.replace(p, t_s=p.t_s[sel], y=p.y[:, sel]), ev, sub)
        fits.append(modes), windows.append(window), orders.append(order), subs.append(sub)
    modes, report = combine_windows(fits)
    for k, sub in enumerate(subs):
        for key in ("rejected", "line_tests"):
            diag.setdefault(key, []).extend(dict(x, tap_window=k) for x in sub.get(key, ()))
        diag.setdefault("residual_lines_hz", []).extend(sub.get("residual_lines_hz", ()))
        if "limit_cycle" in sub:
            diag["limit_cycle"] = dict(sub["limit_cycle"], tap_window=k)
    diag["uncertainty"] = subs[ref].get("uncertainty")
    diag["several_taps"] = dict(segments_s=segments, windows_s=windows, modes=report,
                                per_window=[{k: v for k, v in s.items() if k != "channel_kinds"} for s in subs])
    coloured = any((s.get("uncertainty") or {}).get("residual") == "coloured" for s in subs)
    if modes and coloured and "limit_cycle" not in diag and not any("ambient_around_tap" in s for s in subs):
        pw = crop(p, windows[ref])
        amps = fixed_pole_amplitudes(pw.t_s - pw.t_s[0], pw.y, np.array([m.lam for m in modes]), True)[0]
        at_ref = [dataclasses.replace(m, shape=tuple(complex(x) for x in a)) for m, a in zip(modes, amps)]
        y = others_removed(p.t_s, p.y, segments, [(float(crop(p, w).t_s[0]), w[1]) for w in windows], fits,
                           [e.tap_s for e in taps], ref, at_ref)
        modes = with_ambient(dataclasses.replace(p, y=y), taps[ref], windows[ref], at_ref, opts, diag)
    return modes, max(orders), (windows[0][0], windows[-1][1])

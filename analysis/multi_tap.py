"""Several taps in one record: each tap's window identified on its own, the estimates combined.

An extended dwell (:func:`whirlrig.procedures.decisions.step_decision`: the std too large to
decide, or an oscillation to look at longer) taps again at the same speed, so that the step's
estimate is made from more information. One window (the strongest tap's) threw the rest away,
and the detection dropped a known tap's window when the earlier tap's response before it was
higher than what followed (the level before a tap was taken for ambient): coverage variant
2024#4's extended dwell at 11.0 m/s was identified from its first tap alone.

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
3. No ambient estimate of the whole record is combined with the taps'. The record around a tap,
   read as stationary, holds the other taps' free responses; with them fitted and removed, the
   ambient (Whittle) estimate was still biased high on the twin: 20 extended dwells of coverage
   variant 2024#4's rig at 11.0 m/s (3.9x turbulence, true backward damping 0.373 %, fresh seeds),
   z = (estimate - truth) / std of the ambient estimate +1.55 on average, of the final one +0.59
   (sd 0.76); the taps alone: z mean 0.00, sd 0.85 (backward), -0.24 and 1.11 (forward), every mode
   found. (On white-forced synthetic dwells the ambient step moved the backward z from -0.72 to -0.62.)
"""

from __future__ import annotations

import dataclasses
import math
from typing import Sequence

import numpy as np

from .modes import Mode

__all__ = ["MATCH_REL", "tap_segments", "combine_windows", "several_taps"]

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


def several_taps(p, taps, ref: int, fit_segment, diag):
    """The free-response path on a record with several taps (module docstring): ``(modes, order, window)``.

    ``taps``: the tap events (:class:`~whirlrig.analysis.decay_detect.DecayWindow`) in time order;
    ``ref``: the index of the strongest (its window's uncertainty diagnostics are the record's);
    ``fit_segment(p_seg, event, sub_diag)``: the one-tap path on a segment, ``(modes, order, window)``.
    A segment that holds 20 s of ambient response of its own combines it there (it holds no other
    tap); the whole record's ambient response is not combined (module docstring, step 3).
    """
    segments = tap_segments(p.t_s, [e.tap_s for e in taps])
    results, subs = [], []
    for (lo, hi), ev in zip(segments, taps):
        sel = (p.t_s >= lo) & (p.t_s < hi)
        subs.append(dict(channel_kinds=diag["channel_kinds"]))
        results.append(fit_segment(dataclasses.replace(p, t_s=p.t_s[sel], y=p.y[:, sel]), ev, subs[-1]))
    fits, orders, windows = (list(x) for x in zip(*results))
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
    return modes, max((o for o in orders if o is not None), default=None), (windows[0][0], windows[-1][1])

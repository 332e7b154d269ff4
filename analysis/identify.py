"""The front door of the identification: :func:`identify` returns the whirl modes of a record.

``identify(t_s, {"pitch_acc_rad_s2": ..., "yaw_acc_rad_s2": ...}, rpm=2000)`` validates the
record, prepares it (the rotor orders from the measured rotor speed and the other lines removed,
low-passed and decimated: :func:`whirlrig.analysis.preprocess.prepare`), finds its free responses
(taps and releases anywhere, a record that starts decaying or grows:
:mod:`whirlrig.analysis.decay_detect`), identifies the modes with the method that is right for
the record, keeps only the modes it stands behind, tags their whirl direction and attaches an
honest std to every estimate. Damping is signed everywhere: a growing mode comes back negative.

Methods
-------
``"era"``
    Free response: ERA stabilization diagram on the window, a least-squares polish with a drift
    model and the std of a forced decay (:mod:`whirlrig.analysis.free_response`). Ambient:
    NExT-ERA.
``"ssi"``
    Covariance-driven SSI (ambient). On a free decay it is biased (the covariances of a decaying
    signal are not those of a stationary one): it runs, and the result carries a warning.
``"logdec"``
    Logarithmic decrement per mode on a free decay (an error on an ambient record).
``"rdt"``
    Random-decrement signatures of an ambient record, identified by ERA (an error on a free decay).
``"auto"``
    ``"era"`` on a free response, ``"ssi"`` on an ambient record; never SSI on a free decay.

A tap on the ambient response
-----------------------------
When the tap window's residual holds a turbulence response and the record holds at least 20 s of
ambient response outside the window, the whole record is identified as an ambient one too: the
fitted tap response subtracted from the tap on and the settling after the tap zeroed
(:func:`ambient_residual`), so the stationary information of the stretches before and after the
tap is used, not only of the one before. Each mode's two estimates are combined by their inverse
variances (the tap's dominates for a lightly damped mode: its std is several times smaller; a
strongly damped, weakly excited forward mode's information is mostly in the ambient response);
the combination is kept only when the two agree within 3 times the std of their difference. A
mode that only the ambient response determines (its damping at least twice its std, on a clear
spectral peak of its own - 10 times its background, which stands in for the record halves the
ambient step skips here - and either more than 10 % from every tap mode or with a pole of the tap
window's diagram there) is reported from it. (The ambient estimate also uses the turbulence
response inside the tap window, which the tap estimate's forced std accounts for: where the
window spans most of the record the combined std is optimistic by up to sqrt(2).)

A growing mode in an ambient record
-----------------------------------
A mode that grows during an ambient record is a free response out of its initial state (plus a
part the forcing stirs, which decays backwards in time at the mirrored rate), not a stationary
process. The event detection catches a clear growth; if the subspace method finds a mode with a
damping significantly below zero (2 std), the whole record is identified as a free response, and
the modes it does not hold (a stationary forward mode under the growing one) are taken from the
subspace method on the record with the fitted growing response subtracted.

An event the fit does not support
---------------------------------
When the detection found a free response (``method`` and ``excitation`` "auto", no known
``taps_s``) and the fit of its window keeps no mode at all, the event was not one (a turbulence burst at the start of a short record looks like
a decay): the record is identified as an ambient one, and ``diagnostics["events_unsupported"]``
says so.

Which modes are reported (:func:`_screen`)
-------------------------------------------
Each method's own rules (persistent over model orders; free decay: detection statistic and std;
ambient: both record halves), then: damping in the structure's plausible range
``damping_limits`` (default -5 % to 10 %: the rig's whirl modes are predicted at 1.5-7.5 % of
critical at 7-13 m/s, with the structural damping between 0.6 and 1.5 times nominal; a bump of the
turbulence spectrum comes back at 10-20 %), not at a rotor order of the measured rpm, not at a
stationary line (:mod:`whirlrig.analysis.lines`). A stationary line that whirls is reported apart, in
``oscillations``, with a warning where a whirl mode is predicted (or no prediction is given): at a
whirl mode it is a limit cycle until shown otherwise (:mod:`whirlrig.analysis.oscillation`).

Channels
--------
Channel names (or ``channel_kinds``) say what each measures (:mod:`whirlrig.analysis.channels`):
``pitch``/``pitch_acc_rad_s2``/``pitch_rad`` and ``yaw...`` enable the whirl tag; an
accelerometer's feed-through sets a longer settling after a tap.
"""

from __future__ import annotations

import dataclasses
import math
import types
from typing import Mapping, Sequence

import numpy as np

from .ambient import CLEAR_PEAK, ambient_modes
from .arx import var_poles
from .channels import channel_kinds as _channel_kinds
from .decay_detect import DecayWindow, find_events
from .free_response import (crop, early_tap_window, free_response_modes, half_coherence, local_detection, logdec_modes,
                            refit_modes)
from .limit_cycle import find_limit_cycle
from .methods import METHODS
from .oscillation import sustained_oscillations
from .modes import IdentificationResult, Mode, modal_response, undamped_looking, whirl_fields
from .preprocess import channel_matrix, prepare, sample_rate_from_times, validate_band
from .refine import fixed_pole_amplitudes
from ..base.whirl import ROTATIONS

__all__ = ["Mode", "IdentificationResult", "identify", "METHODS", "DEFAULT_BAND_HZ", "DEFAULT_DAMPING_LIMITS"]

EXCITATIONS = ("auto", "free_decay", "ambient")
#: default band: the rig's whirl modes (thesis: 1.7-5.2 Hz) with margin
DEFAULT_BAND_HZ = (0.5, 10.0)
#: plausible damping ratios of the rig's whirl modes (module docstring)
DEFAULT_DAMPING_LIMITS = (-0.05, 0.10)
SSI_ON_FREE_DECAY = ("method 'ssi' on a free decay: covariance-driven SSI assumes a stationary response and "
                     "is biased on a decaying one (damping too low); use 'era' or 'auto'")


def _check_args(method, excitation, rotation, min_energy_snr, n_windows, max_order, damping_limits):
    if method not in METHODS:
        raise ValueError(f"method must be one of {METHODS}, got {method!r}")
    if excitation not in EXCITATIONS:
        raise ValueError(f"excitation must be one of {EXCITATIONS}, got {excitation!r}")
    if rotation not in ROTATIONS:
        raise ValueError(f"rotation must be one of {ROTATIONS}, got {rotation!r}")
    if not (isinstance(min_energy_snr, (int, float)) and min_energy_snr >= 0):
        raise ValueError(f"min_energy_snr must be a non-negative number, got {min_energy_snr!r}")
    if not (isinstance(n_windows, int) and n_windows >= 2):
        raise ValueError(f"n_windows must be an integer >= 2, got {n_windows!r}")
    if max_order is not None and not (isinstance(max_order, int) and max_order >= 2):
        raise ValueError(f"max_order must be an integer >= 2, got {max_order!r}")
    lo, hi = damping_limits
    if not (-1 < lo < hi < 1):
        raise ValueError(f"damping_limits must satisfy -1 < lo < hi < 1, got {damping_limits!r}")


def _record(t_s, signals, channels, band_hz, window_s, rpm):
    """Validated (t, names, Y, band, fs, rpm) of the record or of its window."""
    t = np.asarray(t_s, dtype=float)
    fs = sample_rate_from_times(t)
    if channels is not None:
        channels = [str(c) for c in channels]
        missing = [c for c in channels if c not in signals]
        if missing:
            raise ValueError(f"channels {missing} not in the signals (have {list(signals)})")
        signals = {c: signals[c] for c in channels}
    names, Y = channel_matrix(signals, t.size)
    lo, hi = validate_band(band_hz, fs)
    r = None
    if rpm is not None:
        r = np.asarray(rpm, dtype=float)
        if r.ndim and r.shape != t.shape:
            raise ValueError(f"rpm must be a number or one value per sample ({t.size}), got shape {r.shape}")
        if not np.all(np.isfinite(r)) or np.any(r < 0):
            raise ValueError("rpm must be finite and non-negative [rpm]")
    if window_s is not None:
        w0, w1 = (float(x) for x in window_s)
        sel = (t >= w0) & (t <= w1)
        if np.count_nonzero(sel) < 64:
            raise ValueError(f"window_s {window_s!r} holds {np.count_nonzero(sel)} samples (need >= 64)")
        t, Y = t[sel], Y[:, sel]
        r = r[sel] if (r is not None and r.ndim) else r
    for name, row in zip(names, Y):
        spread = float(np.max(row) - np.min(row))
        if spread <= 1e-12 * max(1.0, float(np.max(np.abs(row)))):
            raise ValueError(f"signal '{name}' is constant ({row[0]:.6g}): there is no response to identify")
    duration = float(t[-1] - t[0])
    need = max(4.0, 3.0 / lo if lo > 0 else 4.0)
    if duration < need:
        raise ValueError(f"the record (or window) lasts {duration:.3g} s: too short to decide; identification "
                         f"in the band {lo:g}-{hi:g} Hz needs at least {need:.3g} s")
    return t, names, Y, (lo, hi), fs, r


def _events(p, excitation, kind, diag, taps_s=None) -> list[DecayWindow]:
    if excitation == "ambient":
        return []
    floor = p.noise_floor
    if floor is None:
        from .decay_detect import envelope

        floor = float(np.percentile(envelope(p.y, p.fs_hz, p.band_hz), 5))
    events = find_events(p.t_s, p.y, p.fs_hz, p.band_hz, floor, kind=kind, taps_s=taps_s)
    diag["decay_windows"] = [dict(tap_s=d.tap_s, start_s=d.start_s, stop_s=d.stop_s, peak_snr=d.peak_snr,
                                  kind=d.kind) for d in events]
    return events


def _get_field(m, name):
    return m[name] if isinstance(m, Mapping) else getattr(m, name)


def _dominant_kind(kinds) -> str:
    for k in ("acceleration", "velocity", "displacement"):
        if k in kinds:
            return k
    return "unknown"


def identify(
    t_s,
    signals: Mapping[str, object],
    *,
    method: str = "auto",
    band_hz: tuple[float, float] = DEFAULT_BAND_HZ,
    channels: Sequence[str] | None = None,
    rotation: str = "ccw_from_front",
    excitation: str = "auto",
    window_s: tuple[float, float] | None = None,
    max_order: int | None = None,
    refine: bool = True,
    min_energy_snr: float = 200.0,
    damping_limits: tuple[float, float] = DEFAULT_DAMPING_LIMITS,
    n_windows: int = 4,
    rpm=None,
    channel_kinds: Mapping[str, str] | None = None,
    prediction: Sequence[object] | None = (),
    taps_s: Sequence[float] | None = None,
) -> IdentificationResult:
    """Identify frequency, damping (signed) and whirl direction of the modes in a record.

    Parameters
    ----------
    t_s : array_like (N,)
        Uniform sample times [s].
    signals : mapping {name: array_like (N,)}
        The channels. Channels named ``pitch`` and ``yaw`` (or ``pitch_<unit>``, ``yaw_<unit>``)
        enable the whirl tag (module docstring).
    method : {"auto", "era", "logdec", "ssi", "rdt"}
    band_hz : (float, float)
        Band of the modes [Hz] (default 0.5-10 Hz).
    channels : sequence of str, optional
        Subset of ``signals`` to use (default all).
    rotation : {"ccw_from_front", "cw_from_front"}
        Propeller spin sense seen from the front (the thesis's: ccw).
    excitation : {"auto", "free_decay", "ambient"}
        ``"auto"``: free response if one is found (:mod:`whirlrig.analysis.decay_detect`).
    window_s : (float, float), optional
        Restrict to this time window [s].
    max_order : int, optional
        Largest model order (default 40 for free responses, 24 for ambient records).
    refine : bool
        Polish free-decay ERA poles by least squares (default True).
    min_energy_snr : float
        Detection statistic a free-decay mode must reach (default 200).
    damping_limits : (float, float)
        The plausible damping ratios; modes outside are not reported (module docstring).
    n_windows : int
        Kept for compatibility (the ambient std no longer comes from windows).
    rpm : float or array_like (N,), optional
        Measured rotor speed [rpm]: its orders are removed and never reported.
    channel_kinds : mapping {name: kind}, optional
        ``displacement``, ``velocity`` or ``acceleration`` per channel (default: from the names).
    prediction : sequence of mode-like, optional
        Predicted modes (``frequency_hz``, ``damping_ratio``, ``whirl``): ``result.backward``
        and ``.forward`` pick the mode nearest them.
    taps_s : sequence of float, optional
        Known tap times [s] (the procedure's excitation): the free responses start there, with no
        detection (a tap weaker than the ambient response is still used).

    Returns
    -------
    IdentificationResult

    Raises
    ------
    ValueError
        Bad arguments or a record that cannot be identified (a constant or non-finite channel, too
        short to decide), with a message naming the argument, the channel or the sample; a method
        that does not apply (``logdec`` on an ambient record, ``rdt`` on a free decay).

    Examples
    --------
    >>> from whirlrig.analysis.signals import SyntheticMode, free_decay
    >>> rec = free_decay([SyntheticMode(1.9, -0.002, "backward"), SyntheticMode(3.6, 0.015, "forward", 0.6)])
    >>> res = identify(rec.t_s, rec.signals)
    >>> [(round(m.frequency_hz, 2), round(100 * m.damping_ratio, 2), m.whirl) for m in res.modes]
    [(1.9, -0.2, 'backward'), (3.6, 1.5, 'forward')]
    """
    _check_args(method, excitation, rotation, min_energy_snr, n_windows, max_order, damping_limits)
    prediction = tuple(prediction or ())
    t, names, Y, band, fs, rpm_arr = _record(t_s, signals, channels, band_hz, window_s, rpm)
    kinds = _channel_kinds(names, channel_kinds)
    diag: dict = {"fs_hz": fs, "channels": list(names), "band_hz": list(band), "channel_kinds": list(kinds)}
    p = prepare(t, Y, fs, band, rpm=rpm_arr)
    diag.update(noise_psd=None if p.noise_psd is None else [float(x) for x in p.noise_psd],
                lines_hz=list(p.lines_hz), rotor_orders=[dict(order=o, frequency_hz=f) for o, f in p.rotor_orders],
                line_tests=[x.to_dict() for x in p.line_tests])
    events = _events(p, excitation, _dominant_kind(kinds), diag, taps_s)
    detected = excitation == "auto" and method == "auto" and bool(events) and taps_s is None
    if excitation == "auto":
        excitation = "free_decay" if events else "ambient"
    if method == "auto":
        method = "era" if excitation == "free_decay" else "ssi"
    if method == "logdec" and excitation != "free_decay":
        raise ValueError("method 'logdec' needs a free decay (a tap or release), and none was found; "
                         "use 'ssi', 'era' (NExT) or 'rdt' for an ambient record")
    if method == "rdt" and excitation == "free_decay":
        raise ValueError("method 'rdt' (random decrement) is for ambient records; this one is a free decay")
    diag["excitation"] = excitation
    warnings: list[str] = []
    opts = dict(names=names, rotation=rotation, max_order=max_order, refine=refine, min_energy_snr=min_energy_snr,
                damping_limits=damping_limits,
                predicted_hz=[float(_get_field(m, "frequency_hz")) for m in prediction])
    if excitation == "free_decay":
        modes, order, window = _free(t, Y, fs, p, events, method, rpm_arr, opts, warnings, diag)
        if not modes and detected:
            diag["events_unsupported"] = diag.pop("decay_windows", [])
            excitation = "ambient"
            diag["excitation"] = excitation
            modes, order, window = _ambient_or_growing(p, "ssi", opts, diag)
            method = "ssi"
    else:
        modes, order, window = _ambient_or_growing(p, method, opts, diag)
    for g in diag.get("growth_unsupported", ()):
        warnings.append(f"the subspace method found the mode at {g['frequency_hz']:.3f} Hz growing "
                        f"(damping {100 * g['damping_ratio']:+.3f} %), {g['why']}: it is reported from its "
                        "stationary (Whittle) fit")
    modes = _screen(modes, p, damping_limits, diag)
    osc = sustained_oscillations(diag.get("line_tests", ()), names, rotation, prediction,
                                 resolution_hz=2.0 / max(t[-1] - t[0], 1e-9))
    warnings.extend(o.describe() for o in osc if o.near_mode is not None or not prediction)
    return IdentificationResult(tuple(sorted(modes, key=lambda m: m.frequency_hz)), method, order, excitation,
                                window, types.MappingProxyType(diag), tuple(warnings), tuple(prediction), osc)


def _best_window(events, t) -> tuple[tuple[float, float], DecayWindow | None]:
    if not events:
        return (float(t[0]), float(t[-1])), None
    best = max(events, key=lambda d: d.peak_snr**2 * min(d.duration_s, 10.0))
    return (best.start_s, best.stop_s), best


def _era_modes(p, window, opts, diag):
    return free_response_modes(p, window, opts["names"], opts["rotation"], p.noise_psd,
                               max_order=opts["max_order"] or 40, refine=opts["refine"],
                               min_energy_snr=opts["min_energy_snr"], damping_limits=opts["damping_limits"],
                               diag=diag, predicted_hz=opts["predicted_hz"])


#: an undamped-looking pole that is no line, next to a stronger mode, whose free response misses its
#: carry-over between the window's halves by more than this (:func:`half_coherence`) is no mode
INCOHERENT = 0.1


def _off_swept_rotor_orders(p, window, modes, t, rpm, diag) -> list[Mode]:
    """The modes outside the frequency ranges the removed rotor orders swept in ``window``.

    The screen (:func:`_screen`) drops a pole at a rotor order's mean frequency; a drifting rotor
    speed sweeps each order over the range of the measured rpm in the window (``rpm`` at the raw
    sample times ``t``) times the order, and what the order's removal leaves there (its amplitude
    follows the speed) fits poles anywhere in that range that no test can tell from a mode there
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
    lo, hi = float(np.min(r)) / 60.0, float(np.max(r)) / 60.0
    T = float(p.t_s[-1] - p.t_s[0])    # the screen's: the record's resolution, not the window's
    why = {}
    for k, m in enumerate(modes):
        tol = max(3 * (m.frequency_std_hz if math.isfinite(m.frequency_std_hz) else 0.0), 0.003 * m.frequency_hz,
                  2.0 / T)
        o = next((o for o, _f in p.rotor_orders if o * lo - tol <= m.frequency_hz <= o * hi + tol), None)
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


def _free(t, Y, fs, p, events, method, rpm, opts, warnings, diag):
    """A free decay: the method on its window (and the ambient stretch before a tap)."""
    window, best = _best_window(events, t)
    if method == "logdec":
        p8 = prepare(t, Y, fs, p.band_hz, samples_per_cycle=8.0, rpm=rpm)
        modes, order = logdec_modes(p8, window, opts["names"], opts["rotation"], p.noise_psd,
                                    opts["damping_limits"], diag)
    elif method == "era":
        modes, order = _era_modes(p, window, opts, diag)
        later, head = early_tap_window(p, window, modes, _dominant_kind(diag["channel_kinds"]))
        if head is not None:
            diag["early_tap_test"] = head
        if later is not None:      # tapped in the first 0.05 s: the window starts after it
            window = later
            diag["decay_windows"] = [dict(w, start_s=later[0]) if w["start_s"] == best.start_s else w
                                     for w in diag.get("decay_windows", [])]
            modes, order = _era_modes(p, window, opts, diag)
        window, modes, order = _growth_before_limit_cycle(p, window, modes, order, opts, warnings, diag)
        p_clean = _lines_among_free_modes(p, window, modes, diag)
        if p_clean is not None:
            p = p_clean
            modes, order = _era_modes(p, window, opts, diag)
        coherent = _coherent_free_responses(p, window, modes, diag)
        coherent = _detected_over_local_noise(p, window, coherent, opts, diag)
        if len(coherent) < len(modes) and opts["refine"]:   # the rest without the dropped poles' pull
            coherent = refit_modes(p, window, coherent, opts["names"], opts["rotation"], p.noise_psd, diag)
        modes = _off_swept_rotor_orders(p, window, _one_per_peak(coherent, diag), t, rpm, diag)
        if best is not None and best.kind == "growth":
            modes = _with_var_growth(p, window, modes, opts, diag)
            modes = _with_stationary_modes(p, window, modes, opts, diag)
        if best is not None and best.kind == "tap" and modes and _turbulence_in_window(diag) and "limit_cycle" not in diag:
            modes = _with_ambient(p, best, window, modes, opts, diag)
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


def _lines_among_free_modes(p, window, modes, diag):
    """The record without the stationary lines among the undamped-looking free-response poles, or None.

    A pole whose damping is within 3 std (and 1e-4) of zero may be a line the tap did not touch.
    The other modes' fitted responses are subtracted from the window and the stationarity test
    (:func:`whirlrig.analysis.lines.stationary_line_test`) is run at the pole's frequency on the
    whole record: a line keeps its amplitude and phase through the tap, a mode of the structure
    jumps at it (a release at the first sample of an undamped mode is the one case it cannot tell).
    """
    from .lines import stationary_line_test

    suspects = [m for m in modes if undamped_looking(m)]
    if not suspects:
        return None
    pw = crop(p, window)
    t0 = float(pw.t_s[0])
    on = p.t_s >= t0
    r = p.y.copy()
    r[:, on] -= modal_response([m for m in modes if m not in suspects], p.t_s[on] - t0)
    lines, tests = [], []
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
    diag.setdefault("line_tests", []).extend(tests)
    if not lines:
        return None
    tt = p.t_s - p.t_s[0]
    B = np.column_stack([g(2 * np.pi * f * tt) for f in lines for g in (np.cos, np.sin)])
    coef, *_ = np.linalg.lstsq(B, r.T, rcond=None)
    diag.setdefault("residual_lines_hz", []).extend(lines)
    return dataclasses.replace(p, y=p.y - (B @ coef).T)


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


def _with_stationary_modes(p, window, grown, opts, diag) -> list[Mode]:
    """A record that grows is a free response of its growing mode; the other modes stay a
    stationary response there (a forward mode under a growing backward one): the subspace method's
    modes the free response does not hold are added, identified on the record with the fitted
    free response subtracted (the growing mode would dominate its covariances)."""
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
    kept = [m for m in amb if m.damping_ratio >= -2 * m.damping_ratio_std and _own_peak(m, grown)
            and m.damping_ratio_std <= 0.5 * abs(m.damping_ratio)]
    diag["stationary_modes_added"] = [m.to_dict() for m in kept]
    return list(grown) + kept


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


#: ambient response needed around a tap (the record outside the tap window) to use it [s]
MIN_AMBIENT_S = 20.0


def _turbulence_in_window(diag) -> bool:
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


def _with_ambient(p, best, window, modes, opts, diag) -> list[Mode]:
    """Combine each tap mode with its estimate from the whole record as an ambient one (module
    docstring); a strongly damped mode the tap window lost is reported from it when it is determined."""
    pa, outside = ambient_residual(p, best.tap_s, window, modes)
    if outside < MIN_AMBIENT_S:
        return modes
    sub: dict = {}
    try:   # no record halves: a combined estimate must agree with the tap's, a reported one needs a clear peak
        amb, _ = ambient_modes(pa, opts["names"], opts["rotation"], "ssi", max_order=24,
                               damping_limits=opts["damping_limits"], diag=sub, halves=False)
    except ValueError as err:
        diag["ambient_around_tap"] = {"ambient_s": outside, "error": str(err)}
        return modes
    out, used = [], []
    for m in modes:
        a = min(amb, key=lambda x: abs(x.frequency_hz - m.frequency_hz), default=None)
        ok = a is not None and abs(a.frequency_hz - m.frequency_hz) <= max(0.02 * m.frequency_hz,
                                                                            4 * math.hypot(a.frequency_std_hz,
                                                                                           m.frequency_std_hz))
        ok = ok and all(math.isfinite(x) and x > 0 for x in (a.damping_ratio_std, m.damping_ratio_std,
                                                               a.frequency_std_hz, m.frequency_std_hz))
        if ok and abs(a.damping_ratio - m.damping_ratio) <= 3 * math.hypot(a.damping_ratio_std, m.damping_ratio_std):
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
    paired = {round(u["frequency_hz"], 9) for u in used}
    for a in amb:
        if round(a.frequency_hz, 9) in paired:
            continue
        peak = min(sub.get("peak_ratios", []), key=lambda fr: abs(fr[0] - a.frequency_hz), default=(0.0, 0.0))[1]
        if peak >= CLEAR_PEAK and _determined_elsewhere(a, modes, diag.get("rejected", [])):
            out.append(dataclasses.replace(a, method="ssi (around the tap)"))
            used.append(dict(frequency_hz=a.frequency_hz, damping_ratio=a.damping_ratio,
                             damping_ratio_std=a.damping_ratio_std, combined=False, reported=True))
    diag["ambient_around_tap"] = {"ambient_s": outside, "modes": used, "n_ambient_modes": len(amb),
                                  "peak_ratios": sub.get("peak_ratios", [])}
    return out


def _own_peak(a, modes) -> bool:
    """Mode ``a`` is on a spectral peak of its own: farther from each of ``modes`` than twice the
    wider half-power bandwidth, 3 % and 3 frequency stds (nearer, it is the same peak split by a
    realisation, or the stationary part of a growing mode)."""
    bw_a = abs(a.lam.real) / (2 * math.pi)
    return all(abs(a.frequency_hz - m.frequency_hz) > max(0.03 * a.frequency_hz, 3 * a.frequency_std_hz,
                                                         2 * max(bw_a, abs(m.lam.real) / (2 * math.pi)))
               for m in modes)


def _determined_elsewhere(a, modes, tap_poles) -> bool:
    """An ambient mode the tap window did not report is reported when the record determines it: a
    damping at least twice its std (a subspace pole whose damping is not determined is no mode to
    report on its own), on a spectral peak of its own (farther from every tap mode than twice the
    wider half-power bandwidth, and 3 %: nearer, it is the same peak split by the realisation),
    and either more than 10 % from every tap mode (a separate part of the spectrum) or with a pole
    of the tap window's stabilization diagram at its frequency (``tap_poles``: the candidates the
    tap fit rejected - a tap excites every mode, so a mode of the structure next to a tap mode has
    its pole there; a split of that mode's ambient peak does not)."""
    if not (a.damping_ratio > 0 and a.damping_ratio_std <= 0.5 * a.damping_ratio):
        return False
    if not _own_peak(a, modes):
        return False
    tol = max(0.02 * a.frequency_hz, 3 * a.frequency_std_hz)
    return (all(abs(a.frequency_hz / m.frequency_hz - 1) > 0.1 for m in modes)
            or any(abs(r["frequency_hz"] - a.frequency_hz) <= tol for r in tap_poles))


def _ambient_or_growing(p, method, opts, diag):
    """An ambient record; a significantly growing mode makes it a free response (module docstring)."""
    modes, order = ambient_modes(p, opts["names"], opts["rotation"], method, max_order=opts["max_order"] or 24,
                                 damping_limits=opts["damping_limits"], diag=diag)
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
            return _with_stationary_modes(p, window, grown, opts, diag), g_order, window
        modes = _growth_unsupported(modes, diag)
    return modes, order, window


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


def _screen(modes, p, damping_limits, diag) -> list[Mode]:
    """Drop what is not a mode of the structure (module docstring)."""
    rejected = diag.setdefault("rejected", [])
    T = float(p.t_s[-1] - p.t_s[0]) if p.t_s.size > 1 else 1.0
    lines = [x.frequency_hz for x in p.line_tests if x.is_line]
    # a line found among a free response's poles and subtracted (:func:`_lines_among_free_modes`) drops
    # the poles left at it as narrow as the tolerance (half-power bandwidth |sigma| / 2 pi within it: what
    # the subtraction left of the line, DEV5 rotor_lines_drift 5012: 1.6315 Hz at -0.17 % beside the
    # 1.634 Hz line); a broader free response there is a mode beside the line (5007: the 3.822 Hz
    # forward mode at 5.9 %, 0.22 Hz wide, 0.02 Hz from a line at 3.803 Hz)
    free_lines = list(diag.get("residual_lines_hz", []))
    out = []
    for m in modes:
        tol = max(3 * (m.frequency_std_hz if math.isfinite(m.frequency_std_hz) else 0.0), 0.003 * m.frequency_hz,
                  2.0 / T)
        why = None
        if not (damping_limits[0] <= m.damping_ratio <= damping_limits[1]):
            why = f"damping ratio {m.damping_ratio:.4f} outside the plausible range {damping_limits}"
        elif any(abs(m.frequency_hz - f) <= tol for _o, f in p.rotor_orders):
            o = min(p.rotor_orders, key=lambda x: abs(x[1] - m.frequency_hz))[0]
            why = f"rotor order {o}P of the measured rotor speed"
        elif any(abs(m.frequency_hz - f) <= tol for f in lines) or (
                abs(m.lam.real) / (2 * math.pi) <= tol and any(abs(m.frequency_hz - f) <= tol for f in free_lines)):
            why = "a stationary narrow line (constant amplitude and phase over the record)"
        if why is None:
            out.append(m)
        else:
            rejected.append(dict(frequency_hz=m.frequency_hz, damping_ratio=m.damping_ratio, reason=why))
    return out

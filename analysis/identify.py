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

Free responses, taps on the ambient response, growing ambient records
--------------------------------------------------------------------
The free-response path, and what it keeps, is :mod:`whirlrig.analysis.free_path`. A tap on the
ambient response uses the ambient response around the tap too, and a mode the subspace method finds growing
in an ambient record makes the record a free response (:mod:`whirlrig.analysis.tap_and_ambient`).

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

import types
from typing import Mapping, Sequence

import numpy as np

from .channels import channel_kinds as _channel_kinds
from .channels import dominant_kind
from .decay_detect import DecayWindow, find_events
from .free_path import SSI_ON_FREE_DECAY, free_decay_modes
from .methods import METHODS
from .oscillation import sustained_oscillations
from .modes import IdentificationResult, Mode
from .preprocess import channel_matrix, prepare, sample_rate_from_times, validate_band
from .rotor_orders import line_leftover, order_leftover
from .tap_and_ambient import ambient_or_growing
from ..base.whirl import ROTATIONS

__all__ = ["Mode", "IdentificationResult", "identify", "METHODS", "DEFAULT_BAND_HZ", "DEFAULT_DAMPING_LIMITS",
           "SSI_ON_FREE_DECAY"]


EXCITATIONS = ("auto", "free_decay", "ambient")


#: default band: the rig's whirl modes (thesis: 1.7-5.2 Hz) with margin
DEFAULT_BAND_HZ = (0.5, 10.0)


#: plausible damping ratios of the rig's whirl modes (module docstring)
DEFAULT_DAMPING_LIMITS = (-0.05, 0.10)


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
    events = _events(p, excitation, dominant_kind(kinds), diag, taps_s)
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
                damping_limits=damping_limits, known_taps=taps_s is not None, rpm_range=_rpm_range(rpm_arr),
                predicted_hz=[float(_get_field(m, "frequency_hz")) for m in prediction], detected=detected)
    if excitation == "free_decay":
        modes, order, window = free_decay_modes(t, Y, fs, p, events, method, rpm_arr, opts, warnings, diag)
        if not modes and detected:
            diag["events_unsupported"] = diag.pop("decay_windows", [])
            excitation = "ambient"
            diag["excitation"] = excitation
            modes, order, window = ambient_or_growing(p, "ssi", opts, diag)
            method = "ssi"
    else:
        modes, order, window = ambient_or_growing(p, method, opts, diag)
    for g in diag.get("growth_unsupported", ()):
        warnings.append(f"the subspace method found the mode at {g['frequency_hz']:.3f} Hz growing "
                        f"(damping {100 * g['damping_ratio']:+.3f} %), {g['why']}: it is reported from its "
                        "stationary (Whittle) fit")
    modes = _screen(modes, p, damping_limits, diag, opts["rpm_range"])
    osc = sustained_oscillations(diag.get("line_tests", ()), names, rotation, prediction,
                                 resolution_hz=2.0 / max(t[-1] - t[0], 1e-9))
    warnings.extend(o.describe() for o in osc if o.near_mode is not None or not prediction)
    return IdentificationResult(tuple(sorted(modes, key=lambda m: m.frequency_hz)), method, order, excitation,
                                window, types.MappingProxyType(diag), tuple(warnings), tuple(prediction), osc)


def _rpm_range(rpm) -> tuple[float, float] | None:
    """The measured rotor speed's (min, max) over the record [rpm] (None: not measured)."""
    return None if rpm is None else (float(np.min(rpm)), float(np.max(rpm)))


def _screen(modes, p, damping_limits, diag, rpm_range=None) -> list[Mode]:
    """Drop what is not a mode of the structure (module docstring); ``rpm_range``: the measured rotor
    speed's (min, max) over the record (:func:`_rpm_range`)."""
    rejected = diag.setdefault("rejected", [])
    T = float(p.t_s[-1] - p.t_s[0]) if p.t_s.size > 1 else 1.0
    lines = [x.frequency_hz for x in p.line_tests if x.is_line]
    # a line found among a free response's poles and subtracted (:func:`_lines_among_free_modes`) drops
    # the poles left at it as narrow as the tolerance (half-power bandwidth |sigma| / 2 pi within it: what
    # the subtraction left of the line, DEV5 rotor_lines_drift 5012: 1.6315 Hz at -0.17 % beside the
    # 1.634 Hz line); a broader free response there is a mode beside the line (5007: the 3.822 Hz
    # forward mode at 5.9 %, 0.22 Hz wide, 0.02 Hz from a line at 3.803 Hz). The same holds for the lines
    # the preparation found and removed: a line has no bandwidth, so only a pole as narrow as the
    # tolerance can be what is left of it; a broad peak with a line on its flank is a mode (DEV6
    # rotor_lines_drift 6010: the 4.467 Hz forward mode at 5.8 %, 0.26 Hz wide, fitted at 4.480 Hz with a
    # frequency std of 0.022 Hz, was dropped for the removed line at 4.542 Hz, 0.062 Hz from it)
    free_lines = list(diag.get("residual_lines_hz", []))
    out = []
    for m in modes:
        why = None
        if not (damping_limits[0] <= m.damping_ratio <= damping_limits[1]):
            why = f"damping ratio {m.damping_ratio:.4f} outside the plausible range {damping_limits}"
        elif (o := order_leftover(m, p.rotor_orders, rpm_range, T)) is not None:
            why = f"rotor order {o}P of the measured rotor speed (a pole as narrow as what its removal leaves)"
        elif any(line_leftover(m, f, T) for f in lines + free_lines):
            why = "a stationary narrow line (constant amplitude and phase over the record)"
        if why is None:
            out.append(m)
        else:
            rejected.append(dict(frequency_hz=m.frequency_hz, damping_ratio=m.damping_ratio, reason=why))
    return out

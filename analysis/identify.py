"""The front door of the identification: :func:`identify` returns the whirl modes of a record.

``identify(t_s, {"pitch": ..., "yaw": ...})`` decides whether the record is a
free decay (a tap or a release, found by
:mod:`~whirlrig.analysis.decay_detect`) or an ambient, turbulence-driven
response, runs the chosen method, keeps only the modes it stands behind, tags
their whirl direction and attaches an uncertainty to every estimate.

Methods
-------
``"era"``
    Free decay: ERA stabilization diagram on the decay window, automatic
    selection of the persistent poles, then a least-squares (maximum-
    likelihood) polish of those poles (:mod:`~whirlrig.analysis.refine`).
    Ambient: NExT-ERA (ERA on the correlation functions).
``"ssi"``
    Covariance-driven SSI with a stabilization diagram (ambient; also runs on
    a free decay).
``"logdec"``
    Logarithmic decrement per mode on a free decay, starting from the
    spectral peaks.
``"rdt"``
    Random-decrement signatures of an ambient record, identified by ERA.
``"auto"``
    ``"era"`` on a free decay, ``"ssi"`` on an ambient record.

Which modes are reported ("stands behind")
------------------------------------------
* ERA/SSI/RDT: a cluster of the stabilization diagram present at
  ``min_fraction`` of the orders (frequency, damping and MAC stable; EMAC >=
  0.3; MPC is never used, a circular whirl has MPC ~ 0), in the band, with a
  damping ratio in ``damping_limits`` (ambient: positive).
* Free decay (ERA): after the polish, a detection statistic (mode energy over
  the noise variance) above ``min_energy_snr`` and a damping-ratio std below
  half the damping ratio (plus 2e-4), with the reported std (below): on a
  forced decay this also drops the poles that only fit a piece of the
  forced response.
* Logdec: a fit over at least 8 peaks with the same std criterion.

Uncertainty
-----------
* Free decay (ERA, logdec): the asymptotic std of the fit (inverse Fisher
  information at the estimate, white-equivalent noise from the residual
  spectrum in the band; for logdec the peak-fit std) - as long as the
  residual is white. A tap in the tunnel rides on the turbulence response of
  the same modes, and then the residual is a narrow-band process at the
  modes and that std is many times too small (on the simulated rig the
  damping errors were 2-19 of its standard deviations). So the residual is
  tested for a forced part (Whittle likelihood ratio of the modal
  periodograms, :func:`~whirlrig.analysis.uncertainty.forced_decay_std`):
  white -> the std above, unchanged; coloured -> per mode the larger of it
  and the sandwich std of the same least-squares fit with the fitted forced
  levels. ``diagnostics["uncertainty"]`` says which (``residual``: "white" or
  "coloured", the test statistic and threshold; per mode both stds, the
  forced level and ``used``: "white" or "forced"). On synthetic decays forced
  at 1/5-1/20 of the tap response the normalised damping error rms went from
  30-40 to 1.1-1.2 (four sets of 16 records; worst 84-159 -> 2.5-3.1), on
  the simulated rig from 5.3 to 0.96 (24 tap responses at 7 and 9 m/s); on
  white-noise decays nothing changes. ``crb_ratio`` is the damping-ratio std
  over the Cramer-Rao bound computed independently from the raw record's
  white-noise floor (above the band); on a forced decay it is large (the
  bound of white noise does not apply), which is itself a sign of forcing.
* Ambient (SSI, NExT-ERA, RDT): the spread of the estimates over
  ``n_windows`` disjoint windows divided by ``sqrt(n_windows)``, pooled with
  the statistical limit of a white-noise driven mode
  (``std(zeta) ~ sqrt(zeta / (|lambda| T))``); the CRB of a deterministic
  signal does not apply (``crb_ratio = None``).

References
----------
Juang, J.-N. and Pappa, R. S. (1985), ERA; Peeters, B. and De Roeck, G.
(1999), SSI-cov; Ibrahim, S. R. (1977) and Cole, H. A. (1973), random
decrement; Brincker, R. and Ventura, C. (2015), NExT and operational modal
analysis. Full entries in the modules of each method.
"""

from __future__ import annotations

import dataclasses
import math
import types
from dataclasses import dataclass, field
from typing import Mapping, Sequence

import numpy as np

from .decay_detect import DecayWindow, find_decays
from .era import era, next_era
from .logdec import logdec, spectral_peaks
from .preprocess import channel_matrix, noise_psd_level, prepare, sample_rate_from_times, validate_band
from .rdt import random_decrement
from .refine import fit_damped_sinusoids
from .ssi import ssi_cov
from .stabilization import Cluster, cluster_poles
from .uncertainty import ModalStd, crb_damped_sinusoids, forced_decay_std, multi_window_std
from ..base.whirl import ROTATIONS, amplitude_ratio, classify_whirl, whirl_phase_deg

__all__ = ["Mode", "IdentificationResult", "identify", "METHODS", "DEFAULT_BAND_HZ"]

METHODS = ("auto", "era", "logdec", "ssi", "rdt")
EXCITATIONS = ("auto", "free_decay", "ambient")
#: default band: the rig's whirl modes (thesis: 1.7-5.2 Hz) with margin
DEFAULT_BAND_HZ = (0.5, 10.0)


@dataclass(frozen=True)
class Mode:
    """One identified mode.

    Attributes
    ----------
    frequency_hz : float
        Damped frequency ``Im(lambda) / 2 pi`` [Hz] (thesis eq. 3.128-3.130).
    damping_ratio : float
        ``zeta = -Re(lambda) / |lambda|`` [-].
    shape : tuple of complex
        Complex amplitude of the mode on each channel (eigenvalue with
        positive imaginary part), in the order of ``channels``.
    channels : tuple of str
        Channel names of ``shape``.
    whirl : {"backward", "forward", "unknown"}
        From the pitch and yaw components
        (:func:`whirlrig.base.whirl.classify_whirl`); "unknown"
        without both ``pitch`` and ``yaw`` channels.
    method : str
        Method that produced the estimate.
    frequency_std_hz, damping_ratio_std : float
        One-sigma uncertainty [Hz], [-] (nan if it could not be estimated).
    crb_ratio : float or None
        ``damping_ratio_std`` over the Cramer-Rao bound (free decays only).
    phase_deg : float or None
        ``Delta`` = phase lag of yaw behind pitch [deg] (None without both).
    amplitude_ratio : float or None
        ``R = |psi| / (|theta| + |psi|)`` (eq. 3.142).
    """

    frequency_hz: float
    damping_ratio: float
    shape: tuple
    channels: tuple
    whirl: str
    method: str
    frequency_std_hz: float
    damping_ratio_std: float
    crb_ratio: float | None = None
    phase_deg: float | None = None
    amplitude_ratio: float | None = None

    @property
    def lam(self) -> complex:
        """Eigenvalue ``sigma + i omega`` [1/s]."""
        w = 2 * math.pi * self.frequency_hz
        return complex(-self.damping_ratio * w / math.sqrt(1 - self.damping_ratio**2), w)

    @property
    def decay_rate_1_s(self) -> float:
        """``sigma = Re(lambda) = -zeta omega_d / sqrt(1 - zeta^2)`` [1/s] (negative: stable)."""
        return self.lam.real

    def to_dict(self) -> dict:
        """JSON-ready summary (the ``whirl identify --json`` entry)."""
        def num(x):
            return None if x is None or (isinstance(x, float) and not math.isfinite(x)) else float(x)

        return {
            "frequency_hz": float(self.frequency_hz),
            "damping_ratio": float(self.damping_ratio),
            "whirl": self.whirl,
            "method": self.method,
            "frequency_std_hz": num(self.frequency_std_hz),
            "damping_ratio_std": num(self.damping_ratio_std),
            "crb_ratio": num(self.crb_ratio),
            "phase_deg": num(self.phase_deg),
            "amplitude_ratio": num(self.amplitude_ratio),
        }


@dataclass(frozen=True)
class IdentificationResult:
    """What :func:`identify` found.

    Attributes
    ----------
    modes : tuple of Mode
        The modes it stands behind, by increasing frequency.
    method : str
        The method actually run (``"auto"`` resolved).
    order : int or None
        Model order selected (state-space methods): the lowest order of the
        diagram at which every reported mode is present.
    excitation : {"free_decay", "ambient"}
    window_s : (float, float)
        Time window identified [s].
    diagnostics : Mapping
        Read-only details: decimated rate, decay windows, rejected candidates
        with the reason, number of clusters, noise floor, and for a free decay
        ``uncertainty``: whether the residual was white or coloured (forced)
        and which std each mode reports (module docstring), ...
    """

    modes: tuple
    method: str
    order: int | None
    excitation: str
    window_s: tuple
    diagnostics: Mapping = field(default_factory=lambda: types.MappingProxyType({}))

    def by_whirl(self, whirl: str) -> Mode | None:
        """The strongest-evidence mode with this whirl tag (lowest relative damping std), or None."""
        cands = [m for m in self.modes if m.whirl == whirl]
        if not cands:
            return None
        return min(cands, key=lambda m: (m.damping_ratio_std / max(abs(m.damping_ratio), 1e-6))
                   if math.isfinite(m.damping_ratio_std) else math.inf)

    @property
    def backward(self) -> Mode | None:
        return self.by_whirl("backward")

    @property
    def forward(self) -> Mode | None:
        return self.by_whirl("forward")

    def to_dict(self) -> dict:
        return {"modes": [m.to_dict() for m in self.modes], "method": self.method, "order": self.order,
                "excitation": self.excitation, "window_s": list(self.window_s)}


# ------------------------------------------------------------------------------------------------
# helpers


def _whirl_fields(shape: np.ndarray, channels: Sequence[str], rotation: str):
    if "pitch" in channels and "yaw" in channels:
        th = complex(shape[list(channels).index("pitch")])
        ps = complex(shape[list(channels).index("yaw")])
        return classify_whirl(th, ps, rotation), whirl_phase_deg(th, ps), amplitude_ratio(th, ps)
    return "unknown", None, None


def _selected_order(clusters: Sequence[Cluster]) -> int | None:
    if not clusters:
        return None
    common = set.intersection(*[{ps.order for ps, _ in c.members} for c in clusters])
    if common:
        return min(common)
    return int(np.median([ps.order for c in clusters for ps, _ in c.members]))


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


# ------------------------------------------------------------------------------------------------
# the front door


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
    damping_limits: tuple[float, float] = (-0.05, 0.3),
    n_windows: int = 4,
) -> IdentificationResult:
    """Identify frequency, damping and whirl direction of the modes in a record.

    Parameters
    ----------
    t_s : array_like (N,)
        Uniform sample times [s].
    signals : mapping {name: array_like (N,)}
        The channels. Channels named ``pitch`` and ``yaw`` (angles or angular
        accelerations with the rig's sign conventions) enable the whirl tag.
    method : {"auto", "era", "logdec", "ssi", "rdt"}
        See the module docstring.
    band_hz : (float, float)
        Band of the modes [Hz] (default 0.5-10 Hz).
    channels : sequence of str, optional
        Subset of ``signals`` to use (default all).
    rotation : {"ccw_from_front", "cw_from_front"}
        Propeller spin sense seen from the front (the thesis's: ccw).
    excitation : {"auto", "free_decay", "ambient"}
        ``"auto"``: free decay if a tap or release is found.
    window_s : (float, float), optional
        Restrict to this time window [s] (the decay window is searched in it).
    max_order : int, optional
        Largest model order of the stabilization diagram (default 40 for free
        decays, 24 for ambient records).
    refine : bool
        Polish free-decay ERA poles by least squares (default True).
    min_energy_snr : float
        Detection statistic a free-decay mode must reach (default 200).
    damping_limits : (float, float)
        Damping ratios outside are not reported.
    n_windows : int
        Windows for the ambient uncertainty (default 4).

    Returns
    -------
    IdentificationResult

    Raises
    ------
    ValueError
        Bad arguments (each with its own message), or a method that does not
        apply (``logdec`` on an ambient record, ``rdt`` on a free decay).

    Examples
    --------
    >>> from whirlrig.analysis.signals import SyntheticMode, free_decay
    >>> rec = free_decay([SyntheticMode(1.9, 0.01, "backward"), SyntheticMode(3.6, 0.015, "forward", 0.6)])
    >>> res = identify(rec.t_s, rec.signals)
    >>> [(round(m.frequency_hz, 2), m.whirl) for m in res.modes]
    [(1.9, 'backward'), (3.6, 'forward')]
    """
    _check_args(method, excitation, rotation, min_energy_snr, n_windows, max_order, damping_limits)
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
    band = (lo, hi)
    if window_s is not None:
        w0, w1 = (float(x) for x in window_s)
        sel = (t >= w0) & (t <= w1)
        if np.count_nonzero(sel) < 64:
            raise ValueError(f"window_s {window_s!r} holds {np.count_nonzero(sel)} samples (need >= 64)")
        t, Y = t[sel], Y[:, sel]
    duration = float(t[-1] - t[0])
    need = max(2.0, 1.0 / lo if lo > 0 else 2.0)
    if duration < need:
        raise ValueError(f"the record (or window) lasts {duration:.3g} s; identification in the band "
                         f"{lo:g}-{hi:g} Hz needs at least {need:.3g} s")
    diag: dict = {"fs_hz": fs, "channels": list(names), "band_hz": list(band)}

    # --- free decay or ambient?
    decays: list[DecayWindow] = []
    if excitation in ("auto", "free_decay"):
        decays = find_decays(t, Y, fs, band)
        diag["decay_windows"] = [dict(tap_s=d.tap_s, start_s=d.start_s, stop_s=d.stop_s,
                                      peak_snr=d.peak_snr) for d in decays]
    if excitation == "auto":
        excitation = "free_decay" if decays else "ambient"
    if method == "auto":
        method = "era" if excitation == "free_decay" else "ssi"
    if method == "logdec" and excitation != "free_decay":
        raise ValueError("method 'logdec' needs a free decay (a tap or release), and none was found; "
                         "use 'ssi', 'era' (NExT) or 'rdt' for an ambient record")
    if method == "rdt" and excitation == "free_decay":
        raise ValueError("method 'rdt' (random decrement) is for ambient records; this one is a free decay")
    diag["excitation"] = excitation

    if excitation == "free_decay":
        if decays:
            best = max(decays, key=lambda d: d.peak_snr**2 * min(d.duration_s, 10.0))
            t0, t1 = best.start_s, best.stop_s
        else:  # forced free decay without a detected tap: the whole record
            t0, t1 = float(t[0]), float(t[-1])
        sel = (t >= t0) & (t <= t1)
        tw, Yw = t[sel], Y[:, sel]
        noise_psd = noise_psd_level(Yw - Yw.mean(axis=1, keepdims=True), fs, above_hz=1.5 * hi)
        diag["noise_psd"] = None if noise_psd is None else [float(x) for x in noise_psd]
        # the filters run on the whole record and the window is cut afterwards: a zero-phase filter
        # distorts the first and last samples it sees, and the start of a decay matters most
        if method == "logdec":
            modes, order = _free_logdec(t, Y, (t0, t1), fs, band, names, rotation, noise_psd, damping_limits,
                                        diag)
        elif method == "era":
            modes, order = _free_era(t, Y, (t0, t1), fs, band, names, rotation, noise_psd, max_order or 40,
                                     refine, min_energy_snr, damping_limits, diag)
        else:  # ssi on a free decay
            modes, order = _ambient(tw, Yw, fs, band, names, rotation, "ssi", max_order or 24, n_windows,
                                    damping_limits, diag)
        window = (float(tw[0]), float(tw[-1]))
    else:
        modes, order = _ambient(t, Y, fs, band, names, rotation, method, max_order or 24, n_windows,
                                damping_limits, diag)
        window = (float(t[0]), float(t[-1]))
    modes = tuple(sorted(modes, key=lambda m: m.frequency_hz))
    return IdentificationResult(modes, method, order, excitation, window, types.MappingProxyType(diag))


# ------------------------------------------------------------------------------------------------
# free decay: ERA + least-squares polish


def _forced_std(t_s, y, fit):
    """:func:`~whirlrig.analysis.uncertainty.forced_decay_std` of a fit, or None on a window too
    short for the whiteness test (fewer than 16 samples or 4 per fitted parameter)."""
    L = y.shape[0]
    n_par = 2 * fit.lambdas.size * (L + 1) + L
    if y.shape[1] < 16 or y.size < 4 * n_par:
        return None
    return forced_decay_std(t_s, y, fit.lambdas, fit.amplitudes, fit.offsets, fit.noise_var)


def _honest_std(own: Sequence[tuple[float, float]], forced) -> tuple[list[tuple[float, float]], dict]:
    """The std to report for each free-decay mode, and the ``diagnostics["uncertainty"]`` entry.

    ``own`` are the method's (frequency_std_hz, damping_ratio_std) under the
    white-noise assumption, ``forced`` the
    :func:`~whirlrig.analysis.uncertainty.forced_decay_std` of the same poles.
    Decision: a white residual keeps the method's std unchanged; a coloured
    one (Whittle likelihood-ratio test; 0.5 % false alarms measured on
    white-noise decays) gets per mode the larger of the two, frequency and
    damping separately. The larger, not the forced one alone: with a small
    forced part the white floor still dominates, and the two differ only by
    the sandwich's unweighted channel average. ``forced`` None (window too
    short): the method's std, the residual reported as not tested.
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


def _fit_with_honest_std(p, cand, band):
    """Least-squares polish of the candidate poles and the std of each mode it stands behind.

    The white-noise std of the fit (inverse Fisher information with the
    residual's in-band floor) holds when the residual is white. A tap in the
    tunnel rides on the turbulence response of the same modes: the residual
    is then a narrow-band process at the modes and that std is many times too
    small. :func:`~whirlrig.analysis.uncertainty.forced_decay_std` tests the
    residual for such a forced part and gives the sandwich covariance of the
    same fit with the fitted forced levels; :func:`_honest_std` decides. The
    selection in :func:`_free_era` uses the reported std, so a pole that only
    fits a piece of the forced response (large forced std) is dropped by the
    same "std below half the damping" rule as a noise pole.

    Returns the fit, the std per mode (ModalStd) and the diagnostics entry.
    """
    fit = fit_damped_sinusoids(p.t_s, p.y, [c.lam for c in cand], band_hz=band)
    forced = _forced_std(p.t_s, p.y, fit)
    got, unc = _honest_std([(w.frequency_std_hz, w.damping_ratio_std) for w in fit.std], forced)
    if forced is None or not forced.coloured:
        stds = list(fit.std)
    else:
        stds = [ModalStd(fs_, zs_, max(w.decay_rate_std_1_s, c.decay_rate_std_1_s))
                for (fs_, zs_), w, c in zip(got, fit.std, forced.std)]
    for m, lam in zip(unc["modes"], fit.lambdas):
        m["frequency_hz"] = float(lam.imag / (2 * np.pi))
    return fit, stds, unc


def _crop(t_dec, y_dec, window):
    """Decimated samples inside ``window``, never the first or last sample of the record (filter edge)."""
    m = (t_dec >= window[0]) & (t_dec <= window[1])
    m[0] = m[-1] = False
    return t_dec[m], y_dec[:, m]


def _free_era(t, Y, window, fs, band, names, rotation, noise_psd, max_order, refine, min_energy_snr, zlim, diag):
    p = prepare(t, Y, fs, band)
    td, yd = _crop(p.t_s, p.y, window)
    p = dataclasses.replace(p, t_s=td, y=yd)
    orders = list(range(2, max_order + 1, 2))
    pole_sets = era(p.y, p.fs_hz, orders)
    clusters = cluster_poles(pole_sets, band_hz=band, damping_limits=zlim)
    diag["fs_dec_hz"] = p.fs_hz
    diag["n_clusters"] = len(clusters)
    rejected = []
    if not clusters:
        diag["rejected"] = rejected
        return [], None
    tt = p.t_s - p.t_s[0]
    noise_var_dec = None if noise_psd is None else np.asarray(noise_psd) * p.fs_hz / 2
    cand = [c for c in clusters]
    lams = np.array([c.lam for c in cand])
    # cheap pre-screen: linear amplitudes at the ERA poles, energy over the noise variance
    from .refine import basis

    B = basis(tt, lams)
    coef, *_ = np.linalg.lstsq(B, p.y.T, rcond=None)
    resid = p.y.T - B @ coef
    nv = noise_var_dec if noise_var_dec is not None else resid.var(axis=0)
    E = np.exp(np.outer(tt, lams))
    amps = coef[0:2 * lams.size:2] + 1j * coef[1:2 * lams.size:2]
    energy = np.array([sum(np.sum(np.real(amps[k, c] * E[:, k]) ** 2) / nv[c] for c in range(len(names)))
                       for k in range(lams.size)])
    keep = energy >= 0.25 * min_energy_snr
    for c, e in zip(cand, energy):
        if e < 0.25 * min_energy_snr:
            rejected.append(dict(frequency_hz=c.frequency_hz, damping_ratio=c.damping_ratio,
                                 reason=f"detection statistic {e:.0f} at the ERA pole"))
    cand = [c for c, k in zip(cand, keep) if k]
    if not cand:
        diag["rejected"] = rejected
        return [], None
    order = _selected_order(cand)
    modes = []
    if refine:
        for _ in range(4):  # refit after dropping the modes the fit does not support
            fit, fit_std, unc = _fit_with_honest_std(p, cand, band)
            f = fit.lambdas.imag / (2 * np.pi)
            z = -fit.lambdas.real / np.abs(fit.lambdas)
            ok = []
            for k in range(len(cand)):
                zs = fit_std[k].damping_ratio_std
                why = None
                if not (band[0] <= f[k] <= band[1]):
                    why = "outside the band after the fit"
                elif not (zlim[0] <= z[k] <= zlim[1]):
                    why = f"damping ratio {z[k]:.4f} outside {zlim}"
                elif fit.energy_snr[k] < min_energy_snr:
                    why = f"detection statistic {fit.energy_snr[k]:.0f} < {min_energy_snr:g}"
                elif not (zs <= 0.5 * abs(z[k]) + 2e-4):
                    why = f"damping std {zs:.2g} too large for zeta {z[k]:.4f}"
                elif any(abs(f[k] - f[j]) < 0.005 * f[k] and fit.energy_snr[j] > fit.energy_snr[k]
                         for j in range(len(cand)) if j != k):
                    why = "duplicate of a stronger pole"
                ok.append(why)
            if all(w is None for w in ok):
                break
            for c, why in zip(cand, ok):
                if why is not None:
                    rejected.append(dict(frequency_hz=c.frequency_hz, damping_ratio=c.damping_ratio, reason=why))
            cand = [c for c, why in zip(cand, ok) if why is None]
            if not cand:
                diag["rejected"] = rejected
                return [], order
        else:
            fit, fit_std, unc = _fit_with_honest_std(p, cand, band)
        lam = fit.lambdas
        amps = fit.amplitudes
        stds = fit_std
        diag["energy_snr"] = [float(x) for x in fit.energy_snr]
        diag["refined"] = True
        diag["uncertainty"] = unc
    else:
        lam = np.array([c.lam for c in cand])
        B = basis(tt, lam)
        coef, *_ = np.linalg.lstsq(B, p.y.T, rcond=None)
        amps = coef[0:2 * lam.size:2] + 1j * coef[1:2 * lam.size:2]
        stds = None
        diag["refined"] = False
    # Cramer-Rao bound from the raw noise floor (independent of the fit residual)
    crb = None
    if noise_var_dec is not None:
        crb = crb_damped_sinusoids(tt, lam, amps, np.sqrt(noise_var_dec))
    for k in range(lam.size):
        f = lam[k].imag / (2 * np.pi)
        z = -lam[k].real / abs(lam[k])
        if stds is not None:
            fstd, zstd = stds[k].frequency_std_hz, stds[k].damping_ratio_std
        else:  # raw ERA: the spread over the orders, floored at the CRB
            c = cand[k]
            n = max(c.n_orders, 1)
            fstd = c.frequency_spread_hz / math.sqrt(n)
            zstd = c.damping_spread / math.sqrt(n)
            if crb is not None:
                fstd = max(fstd, crb[k].frequency_std_hz)
                zstd = max(zstd, crb[k].damping_ratio_std)
        ratio = None if crb is None or crb[k].damping_ratio_std <= 0 else zstd / crb[k].damping_ratio_std
        shape = amps[k]
        whirl, ph, rr = _whirl_fields(shape, names, rotation)
        modes.append(Mode(float(f), float(z), tuple(complex(x) for x in shape), tuple(names), whirl, "era",
                          float(fstd), float(zstd), None if ratio is None else float(ratio), ph, rr))
    diag["rejected"] = rejected
    return modes, order


# ------------------------------------------------------------------------------------------------
# free decay: log decrement


def _logdec_honest_std(td, yd, est, band):
    """The log-decrement std, widened like the ERA fit's when the residual is forced.

    The log decrement's own std comes from the scatter of the log peaks about
    their line. Under a forced response the peaks wander together (the forced
    part is narrow-band, its correlation time is the mode's time constant) and
    that scatter says little. The noise model is therefore taken from a least-
    squares fit of the whole window started at the logdec poles (its residual
    and white floor; the logdec estimates themselves are reported), and
    :func:`_honest_std` decides with the forced-residual std of that fit. The
    log decrement is less efficient than the fit and its stop criterion, set
    on the white floor, keeps fitting peaks into the forced tail (a bias
    towards low damping), so under forcing its errors still run above this
    std: normalised rms 2.7 on the synthetic forced records, against 11-13
    before (its white-noise std gives 1.9 on white records).
    """
    est = list(est)
    if not est:
        return est, None
    fit = fit_damped_sinusoids(td, yd, [e.lam for e in est], band_hz=band)
    forced = _forced_std(td, yd, fit)
    got, unc = _honest_std([(e.frequency_std_hz, e.damping_ratio_std) for e in est], forced)
    out = [dataclasses.replace(e, frequency_std_hz=fs_, damping_ratio_std=zs_) for e, (fs_, zs_) in zip(est, got)]
    for m, e in zip(unc["modes"], est):
        m["frequency_hz"] = float(e.frequency_hz)
    return out, unc


def _free_logdec(t, Y, window, fs, band, names, rotation, noise_psd, zlim, diag):
    p = prepare(t, Y, fs, band, samples_per_cycle=8.0)
    td, yd = _crop(p.t_s, p.y, window)
    fsd = p.fs_hz
    diag["fs_dec_hz"] = fsd
    peaks = spectral_peaks(yd, fsd, band)
    diag["spectral_peaks_hz"] = peaks
    est = logdec(td, yd, fsd, peaks, noise_psd=noise_psd)
    est, unc = _logdec_honest_std(td, yd, est, band)
    if unc is not None:
        diag["uncertainty"] = unc
    rejected = []
    modes = []
    good = []
    for e in est:
        if not (zlim[0] <= e.damping_ratio <= zlim[1]):
            rejected.append(dict(frequency_hz=e.frequency_hz, damping_ratio=e.damping_ratio, reason="damping outside limits"))
        elif not (e.damping_ratio_std <= 0.5 * abs(e.damping_ratio) + 2e-4):
            rejected.append(dict(frequency_hz=e.frequency_hz, damping_ratio=e.damping_ratio, reason="damping std too large"))
        else:
            good.append(e)
    crb = None
    if good and noise_psd is not None:
        tt = td - td[0]
        crb = crb_damped_sinusoids(tt, [e.lam for e in good], np.array([e.shape for e in good]),
                                   np.sqrt(np.asarray(noise_psd) * fsd / 2))
    for k, e in enumerate(good):
        whirl, ph, rr = _whirl_fields(e.shape, names, rotation)
        ratio = None if crb is None else e.damping_ratio_std / crb[k].damping_ratio_std
        modes.append(Mode(e.frequency_hz, e.damping_ratio, tuple(complex(x) for x in e.shape), tuple(names), whirl,
                          "logdec", e.frequency_std_hz, e.damping_ratio_std, ratio, ph, rr))
    diag["rejected"] = rejected
    return modes, None


# ------------------------------------------------------------------------------------------------
# ambient: SSI-cov, NExT-ERA, random decrement


def _ambient_clusters(y, fs, band, method, orders, zlim):
    lo_z = max(zlim[0], 0.0)  # a stationary ambient response has no growing mode
    if method == "ssi":
        # about 1 s of lags (1.5-4.5 periods of the rig's modes), enough rows for the largest order
        n_rows = int(max(np.ceil(max(orders) / y.shape[0]) + 1, round(1.0 * fs)))
        n_rows = min(n_rows, max(2, (y.shape[1] // 4 - 2) // 2))
        orders = [o for o in orders if o <= n_rows * y.shape[0]]
        ps = ssi_cov(y, fs, orders, n_block_rows=n_rows)
    elif method == "era":  # NExT-ERA
        ps = next_era(y, fs, orders, n_lags=int(round(2.0 * fs)))
    else:  # rdt
        rd = random_decrement(y, fs, length_s=min(3.0, y.shape[1] / fs / 8))
        ps = era(rd.signature, fs, orders)
    # ambient estimates wander more from order to order than free-decay ones: looser damping
    # tolerance, and a cluster needs 30 % of the orders (tuned on the synthetic ambient records:
    # no missed and no spurious mode in 80 whirl modes)
    return ps, cluster_poles(ps, band_hz=band, damping_limits=(lo_z, zlim[1]), tol_damping=0.2,
                             min_fraction=0.3)


def _ambient(t, Y, fs, band, names, rotation, method, max_order, n_windows, zlim, diag):
    p = prepare(t, Y, fs, band, highpass=True)
    diag["fs_dec_hz"] = p.fs_hz
    orders = list(range(2, max_order + 1, 2))
    _ps, clusters = _ambient_clusters(p.y, p.fs_hz, band, method, orders, zlim)
    diag["n_clusters"] = len(clusters)
    if not clusters:
        return [], None
    # uncertainty: spread over disjoint windows
    N = p.y.shape[1]
    seg = N // n_windows
    win_est = []
    for w in range(n_windows):
        yw = p.y[:, w * seg:(w + 1) * seg]
        try:
            _, cw = _ambient_clusters(yw, p.fs_hz, band, method, orders, zlim)
        except ValueError:  # window too short for the method
            cw = []
        win_est.append([(c.frequency_hz, c.damping_ratio) for c in cw])
    stds = multi_window_std([(c.frequency_hz, c.damping_ratio) for c in clusters], win_est)
    diag["n_windows"] = n_windows
    label = {"ssi": "ssi", "era": "next-era", "rdt": "rdt"}[method]
    duration = N / p.fs_hz
    modes = []
    for c, (fstd_w, zstd_w, n) in zip(clusters, stds):
        # Statistical limit of a lightly damped mode driven by white noise over T seconds (the
        # modal coordinate is a complex Ornstein-Uhlenbeck process: var(sigma) = |sigma| / T, the
        # same for omega): std(zeta) = sqrt(zeta / (|lambda| T)), std(f) = sqrt(|sigma| / T) / 2 pi;
        # SSI-cov scatters about 1.2 times that on the synthetic records. Four windows alone give a
        # std with 3 degrees of freedom, so the two are pooled (the limit counted as 4 dof).
        lam = c.lam
        sig = max(abs(lam.real), 1e-6)
        zs_lim = 1.2 * math.sqrt(max(abs(c.damping_ratio), 1e-4) / (abs(lam) * duration))
        fs_lim = 1.2 * math.sqrt(sig / duration) / (2 * math.pi)
        k0 = 4.0
        if math.isfinite(zstd_w) and n >= 2:
            zstd = math.sqrt((k0 * zs_lim**2 + (n - 1) * zstd_w**2) / (k0 + n - 1))
            fstd = math.sqrt((k0 * fs_lim**2 + (n - 1) * fstd_w**2) / (k0 + n - 1))
        else:
            zstd, fstd = zs_lim, fs_lim
        whirl, ph, rr = _whirl_fields(c.shape, names, rotation)
        modes.append(Mode(c.frequency_hz, c.damping_ratio, tuple(complex(x) for x in c.shape), tuple(names), whirl,
                          label, float(fstd), float(zstd), None, ph, rr))
    return modes, _selected_order(clusters)

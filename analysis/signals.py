"""Synthetic pitch/yaw records of a whirling pylon, for tests and benchmarks.

Two kinds of record, both seeded and deterministic:

* :func:`free_decay` - the response to one or more taps: a sum of damped
  whirl modes on the pitch and yaw channels (each mode a circular or
  elliptical whirl with the project's backward/forward convention, see
  :mod:`whirlrig.base.whirl`).
* :func:`ambient` - the stationary response of a 2-DOF whirl system (one
  backward and one forward mode) to white or coloured turbulence moments.

Both add what the rig's accelerometers see besides the whirl modes: the 1P and
3P rotor lines (33.3 Hz and 100 Hz at 2000 rpm for the thesis's 3-bladed
propeller), a DC offset and white measurement noise at a given SNR.

Conventions
-----------
* ``frequency_hz`` is the damped frequency ``Im(lambda) / 2 pi`` (thesis eq.
  3.128-3.130) and ``damping_ratio`` is ``zeta = -Re(lambda) / |lambda|``, so
  that ``lambda = -zeta w_n + i w_d`` with ``w_d = 2 pi f`` and
  ``w_n = w_d / sqrt(1 - zeta^2)``. The identification returns the same.
* SNR is ``20 log10(rms(whirl signal) / noise_std)`` per channel, the whirl
  signal being the modal response only (no rotor lines, no offset). For a
  free decay the RMS is taken over ``snr_window_s`` after the first tap; for an
  ambient record over the whole record.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Sequence

import numpy as np
from scipy import signal as _sig

__all__ = [
    "SyntheticMode",
    "SyntheticRecord",
    "modal_pole",
    "whirl_shape",
    "whirl_system_from_poles",
    "free_decay",
    "ambient",
    "random_whirl_modes",
]

CHANNELS = ("pitch", "yaw")


@dataclass(frozen=True)
class SyntheticMode:
    """One whirl mode of a synthetic record.

    Attributes
    ----------
    frequency_hz : float
        Damped frequency ``Im(lambda) / 2 pi`` [Hz].
    damping_ratio : float
        ``zeta = -Re(lambda) / |lambda|`` [-] (negative: growing).
    whirl : {"backward", "forward"}
        Whirl direction relative to the spin (``rotation`` of the record).
    amplitude : float
        Free decay: pitch amplitude right after each tap [signal unit, rad].
        Ambient: ignored (the forcing sets the level).
    amplitude_ratio : float
        ``R = |psi| / (|theta| + |psi|)`` (eq. 3.142); 0.5 is circular.
    phase_deg : float
        Free decay: phase of the pitch component at the tap [deg].
    """

    frequency_hz: float
    damping_ratio: float
    whirl: str = "backward"
    amplitude: float = 1.0
    amplitude_ratio: float = 0.5
    phase_deg: float = 0.0

    def __post_init__(self):
        if not (math.isfinite(self.frequency_hz) and self.frequency_hz > 0):
            raise ValueError(f"frequency_hz must be a positive number, got {self.frequency_hz!r}")
        if not (math.isfinite(self.damping_ratio) and -1 < self.damping_ratio < 1):
            raise ValueError(f"damping_ratio must be in (-1, 1), got {self.damping_ratio!r}")
        if self.whirl not in ("backward", "forward"):
            raise ValueError(f"whirl must be 'backward' or 'forward', got {self.whirl!r}")
        if not (0 < self.amplitude_ratio < 1):
            raise ValueError(f"amplitude_ratio must be in (0, 1), got {self.amplitude_ratio!r}")
        if not (math.isfinite(self.amplitude) and self.amplitude >= 0):
            raise ValueError(f"amplitude must be a non-negative number, got {self.amplitude!r}")

    @property
    def pole(self) -> complex:
        """Continuous-time eigenvalue ``lambda`` [1/s] (positive imaginary part)."""
        return modal_pole(self.frequency_hz, self.damping_ratio)


@dataclass(frozen=True, eq=False)
class SyntheticRecord:
    """A synthetic record and its truth.

    Attributes
    ----------
    t_s : ndarray
        Sample times [s], uniform at ``fs_hz``.
    signals : dict[str, ndarray]
        ``{"pitch": ..., "yaw": ...}`` (rad, or rad/s^2 for accelerations).
    fs_hz : float
        Sample rate [Hz].
    kind : {"free_decay", "ambient"}
    modes : tuple[SyntheticMode, ...]
        The true modes.
    noise_std : dict[str, float]
        White-noise standard deviation added to each channel.
    modal_amplitudes : tuple[tuple[complex, complex], ...]
        Free decay: complex amplitudes ``(a_pitch, a_yaw)`` of each mode right
        after the first tap, in the channel unit, such that the channel is
        ``Re(a e^{lambda (t - t_tap)})``. Empty for ambient records.
    taps_s : tuple[float, ...]
        Tap times [s] (free decay).
    rotation : str
        Spin sense used for the whirl labels.
    clean : dict[str, ndarray]
        The whirl response alone (no lines, offset or noise).
    """

    t_s: np.ndarray
    signals: dict
    fs_hz: float
    kind: str
    modes: tuple
    noise_std: dict
    modal_amplitudes: tuple = ()
    taps_s: tuple = ()
    rotation: str = "ccw_from_front"
    clean: dict = field(default_factory=dict)


# ----------------------------------------------------------------------------------------------
# modal building blocks


def modal_pole(frequency_hz: float, damping_ratio: float) -> complex:
    """``lambda = -zeta w_n + i w_d`` with ``w_d = 2 pi f`` (damped), ``w_n = w_d / sqrt(1-zeta^2)``."""
    wd = 2.0 * math.pi * frequency_hz
    wn = wd / math.sqrt(1.0 - damping_ratio**2)
    return complex(-damping_ratio * wn, wd)


def whirl_shape(whirl: str, amplitude_ratio: float = 0.5, rotation: str = "ccw_from_front") -> np.ndarray:
    """Complex ``(theta, psi)`` shape of a whirl mode, ``|theta| = 1``.

    Follows :mod:`whirlrig.base.whirl`: for a counter-clockwise
    propeller a backward mode has ``Delta = arg theta - arg psi = +90 deg``
    (yaw lags pitch), a forward mode -90 deg; ``cw_from_front`` swaps them.
    """
    if rotation not in ("ccw_from_front", "cw_from_front"):
        raise ValueError(f"rotation must be 'ccw_from_front' or 'cw_from_front', got {rotation!r}")
    clockwise = (whirl == "backward") == (rotation == "ccw_from_front")
    delta = math.pi / 2 if clockwise else -math.pi / 2
    ratio = amplitude_ratio / (1.0 - amplitude_ratio)
    return np.array([1.0 + 0j, ratio * np.exp(-1j * delta)])


def whirl_system_from_poles(backward_pole: complex, forward_pole: complex, rotation: str = "ccw_from_front"):
    """Real 2-DOF whirl system (unit inertia) with the given two poles.

    The isotropic pylon with gyroscopic coupling ``g`` and a circulatory
    (aerodynamic cross-stiffness) term ``h``::

        theta'' + c theta' + g psi' + k theta + h psi = M_theta
        psi''   + c psi'   - g theta' + k psi - h theta = M_psi

    is, in the complex coordinate ``z = theta + i psi``,
    ``z'' + (c - i g) z' + (k - i h) z = M_theta + i M_psi``. Its two roots are
    a positive-frequency root (``theta = cos wt, psi = sin wt``: ``Delta = +90``,
    clockwise seen from the front) and a negative-frequency root
    (counter-clockwise). Matching them to the requested poles gives
    ``c = -(s_b + s_f)``, ``g = w_cw - w_ccw``, ``k = s_b s_f + w_b w_f``,
    ``h = s_cw w_ccw - w_cw s_ccw``.

    In this convention the lower (backward) mode of a counter-clockwise
    propeller needs ``g = -(J1 Omega / I) < 0`` - i.e. the equations
    ``I theta'' - J1 Omega psi' + ...`` and ``I psi'' + J1 Omega theta' + ...``;
    eq. 2.6 of the thesis (Reed's axes) prints the opposite sign, which is the
    same physics in axes where the spin is clockwise in the frame above.

    Parameters
    ----------
    backward_pole, forward_pole : complex
        Eigenvalues [1/s] with positive imaginary part.
    rotation : str
        Spin sense; sets which geometric sense is "backward".

    Returns
    -------
    M, C, K : ndarray (2, 2)
        Mass (identity), damping (+gyroscopic) and stiffness (+circulatory).
    """
    sb, wb = backward_pole.real, backward_pole.imag
    sf, wf = forward_pole.real, forward_pole.imag
    if wb <= 0 or wf <= 0:
        raise ValueError("poles must have positive imaginary parts")
    if rotation == "ccw_from_front":
        # backward = clockwise = positive root in z
        r1 = complex(sb, wb)
        r2 = complex(sf, -wf)
    elif rotation == "cw_from_front":
        r1 = complex(sf, wf)
        r2 = complex(sb, -wb)
    else:
        raise ValueError(f"rotation must be 'ccw_from_front' or 'cw_from_front', got {rotation!r}")
    s = r1 + r2  # = -(c - i g)
    p = r1 * r2  # = k - i h
    c, g = -s.real, s.imag
    k, h = p.real, -p.imag
    M = np.eye(2)
    C = np.array([[c, g], [-g, c]])
    K = np.array([[k, h], [-h, k]])
    return M, C, K


# ----------------------------------------------------------------------------------------------
# measurement additions


def _validate_common(fs_hz, duration_s, snr_db, seed):
    if not (isinstance(fs_hz, (int, float)) and math.isfinite(fs_hz) and fs_hz > 0):
        raise ValueError(f"fs_hz must be a positive number, got {fs_hz!r}")
    if not (isinstance(duration_s, (int, float)) and math.isfinite(duration_s) and duration_s > 0):
        raise ValueError(f"duration_s must be a positive number, got {duration_s!r}")
    if snr_db is not None and not (isinstance(snr_db, (int, float)) and math.isfinite(snr_db)):
        raise ValueError(f"snr_db must be a number (dB) or None, got {snr_db!r}")
    if seed is not None and not isinstance(seed, (int, np.integer, np.random.Generator)):
        raise ValueError(f"seed must be an int, a numpy Generator or None, got {seed!r}")


def _add_measurement(t, clean, ref_rms, rng, snr_db, rotor_hz, rotor_rel_amplitudes, dc_offsets):
    noisy = {}
    noise_std = {}
    for i, name in enumerate(CHANNELS):
        y = clean[name].copy()
        rms = ref_rms[name]
        for f, a in zip(rotor_hz, rotor_rel_amplitudes):
            y += a * rms * np.cos(2 * np.pi * f * t + rng.uniform(0, 2 * np.pi))
        y += dc_offsets[i] * rms
        std = 0.0 if snr_db is None else rms / 10 ** (snr_db / 20.0)
        if std > 0:
            y += rng.normal(0.0, std, size=t.size)
        noisy[name] = y
        noise_std[name] = float(std)
    return noisy, noise_std


# ----------------------------------------------------------------------------------------------
# free decay


def free_decay(
    modes: Sequence[SyntheticMode],
    *,
    fs_hz: float = 500.0,
    duration_s: float = 30.0,
    snr_db: float | None = 20.0,
    snr_window_s: float = 5.0,
    taps_s: Sequence[float] = (0.0,),
    tap_gains: Sequence[float] | None = None,
    rotor_hz: Sequence[float] = (2000.0 / 60.0, 3 * 2000.0 / 60.0),
    rotor_rel_amplitudes: Sequence[float] = (0.3, 0.2),
    dc_offsets: Sequence[float] = (0.5, -0.3),
    quantity: str = "angle",
    rotation: str = "ccw_from_front",
    seed: int | np.random.Generator | None = 0,
) -> SyntheticRecord:
    """Free decay of whirl modes after one or more taps, with lines, offset and noise.

    Parameters
    ----------
    modes : sequence of SyntheticMode
        The whirl modes (e.g. a backward and a forward mode at 1.5-4.5 Hz).
    fs_hz : float
        Sample rate [Hz] (default 500).
    duration_s : float
        Record length [s] (default 30).
    snr_db : float or None
        ``20 log10(rms / noise_std)`` per channel, the RMS of the whirl
        response over ``snr_window_s`` after the first tap; None: no noise.
    snr_window_s : float
        Window for the SNR reference RMS [s].
    taps_s : sequence of float
        Tap (release) times [s]; the response of each tap is superposed.
    tap_gains : sequence of float, optional
        Amplitude factor of each tap (default 1 for all).
    rotor_hz : sequence of float
        Rotor lines [Hz] (default 1P and 3P at 2000 rpm: 33.3 and 100 Hz).
    rotor_rel_amplitudes : sequence of float
        Amplitude of each line relative to the whirl RMS.
    dc_offsets : (float, float)
        Offsets of pitch and yaw relative to the whirl RMS.
    quantity : {"angle", "acceleration"}
        Angles [rad] or angular accelerations [rad/s^2] (each mode's complex
        amplitude multiplied by ``lambda^2``: same poles, same pitch-yaw phase).
    rotation : {"ccw_from_front", "cw_from_front"}
        Spin sense that the ``whirl`` labels refer to.
    seed : int, Generator or None
        Random seed (noise and line phases).

    Returns
    -------
    SyntheticRecord
    """
    _validate_common(fs_hz, duration_s, snr_db, seed)
    modes = tuple(modes)
    if not modes or not all(isinstance(m, SyntheticMode) for m in modes):
        raise ValueError("modes must be a non-empty sequence of SyntheticMode")
    if quantity not in ("angle", "acceleration"):
        raise ValueError(f"quantity must be 'angle' or 'acceleration', got {quantity!r}")
    taps = tuple(float(x) for x in taps_s)
    if not taps or any(not (0 <= x < duration_s) for x in taps):
        raise ValueError(f"taps_s must be times within [0, duration_s), got {taps_s!r}")
    gains = tuple(float(g) for g in tap_gains) if tap_gains is not None else (1.0,) * len(taps)
    if len(gains) != len(taps):
        raise ValueError(f"tap_gains must have one value per tap ({len(taps)}), got {len(gains)}")
    if len(dc_offsets) != 2:
        raise ValueError(f"dc_offsets must have two values (pitch, yaw), got {dc_offsets!r}")
    if len(rotor_rel_amplitudes) != len(rotor_hz):
        raise ValueError("rotor_rel_amplitudes must have one value per rotor line")
    rng = seed if isinstance(seed, np.random.Generator) else np.random.default_rng(seed)

    n = int(round(duration_s * fs_hz))
    t = np.arange(n) / fs_hz
    clean = {name: np.zeros(n) for name in CHANNELS}
    amps = []
    for m in modes:
        lam = m.pole
        a = m.amplitude * np.exp(1j * math.radians(m.phase_deg)) * whirl_shape(m.whirl, m.amplitude_ratio, rotation)
        if quantity == "acceleration":
            a = a * lam**2
        amps.append((complex(a[0]), complex(a[1])))
        for tap, gain in zip(taps, gains):
            on = t >= tap
            e = np.exp(lam * (t[on] - tap))
            for i, name in enumerate(CHANNELS):
                clean[name][on] += gain * np.real(a[i] * e)
    w0 = (t >= taps[0]) & (t < taps[0] + snr_window_s)
    ref_rms = {name: float(np.sqrt(np.mean(clean[name][w0] ** 2))) for name in CHANNELS}
    noisy, noise_std = _add_measurement(t, clean, ref_rms, rng, snr_db, rotor_hz, rotor_rel_amplitudes, dc_offsets)
    return SyntheticRecord(
        t_s=t, signals=noisy, fs_hz=float(fs_hz), kind="free_decay", modes=modes, noise_std=noise_std,
        modal_amplitudes=tuple(amps), taps_s=taps, rotation=rotation, clean=clean,
    )


# ----------------------------------------------------------------------------------------------
# ambient


def ambient(
    modes: Sequence[SyntheticMode],
    *,
    fs_hz: float = 500.0,
    duration_s: float = 300.0,
    snr_db: float | None = 20.0,
    forcing: str = "white",
    turbulence_corner_hz: float = 2.0,
    rotor_hz: Sequence[float] = (2000.0 / 60.0, 3 * 2000.0 / 60.0),
    rotor_rel_amplitudes: Sequence[float] = (0.3, 0.2),
    dc_offsets: Sequence[float] = (0.5, -0.3),
    rotation: str = "ccw_from_front",
    seed: int | np.random.Generator | None = 0,
) -> SyntheticRecord:
    """Stationary response of a 2-DOF whirl system to turbulence moments.

    The system is :func:`whirl_system_from_poles` of the backward and forward
    mode (so its modes are exactly the requested ones, circular). Independent
    pitch and yaw moments, white or first-order low-pass ("coloured", a
    Dryden-like gust spectrum with corner ``turbulence_corner_hz``), drive it;
    the exact zero-order-hold discretisation is run in modal coordinates
    (one complex first-order recursion per mode), after a burn-in of five
    time constants of the least damped mode so that the record is stationary.

    Parameters
    ----------
    modes : (SyntheticMode, SyntheticMode)
        Exactly one backward and one forward mode (``amplitude``, ``phase``
        and ``amplitude_ratio`` are not used: the system is isotropic).
    fs_hz, duration_s : float
        Sample rate [Hz] and length [s] (default 500 Hz, 300 s).
    snr_db : float or None
        Whirl-response RMS over the record against the white noise [dB].
    forcing : {"white", "colored"}
    turbulence_corner_hz : float
        Corner of the coloured forcing [Hz].
    rotor_hz, rotor_rel_amplitudes, dc_offsets, rotation, seed
        As in :func:`free_decay`.

    Returns
    -------
    SyntheticRecord
    """
    _validate_common(fs_hz, duration_s, snr_db, seed)
    modes = tuple(modes)
    if len(modes) != 2 or sorted(m.whirl for m in modes) != ["backward", "forward"]:
        raise ValueError("ambient needs exactly one backward and one forward SyntheticMode")
    if forcing not in ("white", "colored"):
        raise ValueError(f"forcing must be 'white' or 'colored', got {forcing!r}")
    if not (turbulence_corner_hz > 0):
        raise ValueError(f"turbulence_corner_hz must be positive, got {turbulence_corner_hz!r}")
    rng = seed if isinstance(seed, np.random.Generator) else np.random.default_rng(seed)
    mb = next(m for m in modes if m.whirl == "backward")
    mf = next(m for m in modes if m.whirl == "forward")
    M, C, K = whirl_system_from_poles(mb.pole, mf.pole, rotation)

    # state space x = (theta, psi, theta', psi'), unit inertia
    A = np.block([[np.zeros((2, 2)), np.eye(2)], [-K, -C]])
    B = np.vstack([np.zeros((2, 2)), np.eye(2)])
    lam, V = np.linalg.eig(A)
    Vi_B = np.linalg.solve(V, B)
    dt = 1.0 / fs_hz
    sig_min = min(abs(mb.pole.real), abs(mf.pole.real))
    burn = min(5.0 / max(sig_min, 1e-6), 300.0)
    n = int(round(duration_s * fs_hz))
    nb = int(round(burn * fs_hz))
    u = rng.normal(size=(2, n + nb))
    if forcing == "colored":
        a = math.exp(-2 * math.pi * turbulence_corner_hz * dt)
        u = _sig.lfilter([1 - a], [1, -a], u, axis=1)
    y = np.zeros((2, n + nb))
    for k in range(4):
        if lam[k].imag <= 0:
            continue  # conjugate pairs: y = 2 Re(sum over Im > 0)
        z = np.exp(lam[k] * dt)
        gain = (z - 1.0) / lam[k]
        w = gain * (Vi_B[k] @ u)
        eta = _sig.lfilter([1.0], [1.0, -z], w)
        y += 2.0 * np.real(np.outer(V[:2, k], eta))
    y = y[:, nb:]
    scale = 1.0 / np.sqrt(np.mean(y**2))  # unit-RMS response on average
    y *= scale
    t = np.arange(n) / fs_hz
    clean = {name: y[i] for i, name in enumerate(CHANNELS)}
    ref_rms = {name: float(np.sqrt(np.mean(clean[name] ** 2))) for name in CHANNELS}
    noisy, noise_std = _add_measurement(t, clean, ref_rms, rng, snr_db, rotor_hz, rotor_rel_amplitudes, dc_offsets)
    return SyntheticRecord(
        t_s=t, signals=noisy, fs_hz=float(fs_hz), kind="ambient", modes=modes, noise_std=noise_std,
        rotation=rotation, clean=clean,
    )


def random_whirl_modes(
    rng: np.random.Generator,
    *,
    frequency_range_hz: tuple[float, float] = (1.5, 4.5),
    damping_range: tuple[float, float] = (0.004, 0.03),
    min_separation_hz: float = 0.6,
    forward_amplitude_range: tuple[float, float] = (0.4, 1.0),
) -> tuple[SyntheticMode, SyntheticMode]:
    """A random (backward, forward) pair in the issue's ranges, backward below forward.

    Damping ratios are drawn log-uniformly; the forward mode's tap amplitude is
    a fraction of the backward one's; phases are uniform.
    """
    lo, hi = frequency_range_hz
    while True:
        fb, ff = np.sort(rng.uniform(lo, hi, 2))
        if ff - fb >= min_separation_hz:
            break
    zb, zf = np.exp(rng.uniform(np.log(damping_range[0]), np.log(damping_range[1]), 2))
    af = rng.uniform(*forward_amplitude_range)
    pb, pf = rng.uniform(0, 360, 2)
    return (
        SyntheticMode(float(fb), float(zb), "backward", 1.0, 0.5, float(pb)),
        SyntheticMode(float(ff), float(zf), "forward", float(af), 0.5, float(pf)),
    )

"""Exact simulation of a linear pylon with its whirl modes: records with their truth, for tests.

A record of the rig is the response of a linear n-DOF system

    M q'' + C q' + K q = F u(t) + p(t)

(``q[0]`` pitch, ``q[1]`` yaw, further DOFs unmeasured; ``C`` holds the gyroscopic and ``K`` the
circulatory terms, so the modes whirl) to turbulence ``u`` (white, low-pass coloured, or white
plus a broad bump, each component independently) and taps ``p`` (half-sine force pulses) or a
release from a held deflection, measured as displacement, velocity or acceleration (the last with
the feed-through ``M^-1 (F u + p)`` a real accelerometer sees), plus what a rig adds: white noise,
rotor orders of a drifting rotor speed, other narrow lines, slow sensor drift and offsets.

Steps of :func:`simulate`
-------------------------
1. The forcing filter is put in state-space form and cascaded with the structure (augmented
   state ``[q, q', filter]``); the white input is held over each sample (zero-order hold), so
   the discrete recursion is exact for that input: ``eta_{n+1} = z eta_n + g w_n`` in the
   eigen-coordinates of the augmented matrix, ``z = exp(lambda / fs)``,
   ``g = (z - 1) / lambda V^-1 B`` (one complex first-order recursion per eigenvalue).
2. The initial state is drawn from the stationary covariance (the discrete Lyapunov equation,
   element-wise in eigen-coordinates); an unstable eigenvalue takes its mirror image
   ``1 / conj(z)`` there (the level a mode has when it has just become unstable).
3. Taps are extra inputs (the pulse sampled at ``fs``); a release holds the state at the
   deflection until the release time.
4. Outputs ``y = Re(C_y V eta) + D_y w``; noise, lines, drift and offsets added.

The truth (:class:`TrueMode`) is the eigen-analysis of ``(M, C, K)``; :meth:`SimRecord.truth_model`
gives what :mod:`whirlrig.analysis.bounds` needs for the Cramer-Rao/Whittle bounds.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Sequence

import numpy as np
from scipy import signal as _sig

from ..base.whirl import ROTATIONS, amplitude_ratio, classify_whirl
from .signals import whirl_system_from_poles

__all__ = ["LinearPylon", "Forcing", "Tap", "Lines", "TrueMode", "SimRecord", "simulate", "record_bounds", "CHANNEL_UNITS"]

#: channel-name suffix of each measured quantity (the rig's accelerometer channels are pitch_acc_rad_s2)
CHANNEL_UNITS = {"displacement": "rad", "velocity": "rad_s", "acceleration": "acc_rad_s2"}


@dataclass(frozen=True)
class TrueMode:
    """One mode of the simulated system (positive-frequency eigenvalue).

    ``frequency_hz`` = Im(lambda) / 2 pi, ``damping_ratio`` = -Re(lambda) / |lambda|; ``shape`` is
    the (pitch, yaw) displacement component of the eigenvector, ``whirl`` its tag
    (:func:`whirlrig.base.whirl.classify_whirl`: "unknown" for a planar mode).
    """

    frequency_hz: float
    damping_ratio: float
    whirl: str
    shape: tuple
    lam: complex

    @property
    def amplitude_ratio(self) -> float:
        return amplitude_ratio(*self.shape)


@dataclass(frozen=True, eq=False)
class LinearPylon:
    """``M q'' + C q' + K q = F u + p``; pitch and yaw are DOFs 0 and 1 (SI: kg m^2, N m s/rad, N m/rad).

    Attributes
    ----------
    mass, damping, stiffness : ndarray (n, n)
    forcing : ndarray (n, m)
        Generalised moment per unit turbulence component.
    rotation : str
        Spin sense the whirl tags refer to.
    """

    mass: np.ndarray
    damping: np.ndarray
    stiffness: np.ndarray
    forcing: np.ndarray
    rotation: str = "ccw_from_front"

    @classmethod
    def whirl(cls, backward: tuple[float, float], forward: tuple[float, float], *, anisotropy: float = 0.0,
              rotation: str = "ccw_from_front") -> "LinearPylon":
        """2-DOF pylon with these (frequency [Hz], damping ratio) whirl modes when ``anisotropy`` is 0.

        ``anisotropy`` d scales the pitch stiffness by (1 + d) and the yaw stiffness by (1 - d):
        the whirl becomes elliptical and the poles move a little (the truth is the eigen-analysis).
        """
        if rotation not in ROTATIONS:
            raise ValueError(f"rotation must be one of {ROTATIONS}, got {rotation!r}")
        if not (-0.9 < anisotropy < 0.9):
            raise ValueError(f"anisotropy must be in (-0.9, 0.9), got {anisotropy!r}")
        poles = [_pole(f, z) for f, z in (backward, forward)]
        M, C, K = whirl_system_from_poles(poles[0], poles[1], rotation)
        K = K.copy()
        K[0, 0] *= 1.0 + anisotropy
        K[1, 1] *= 1.0 - anisotropy
        return cls(M, C, K, np.eye(2), rotation)

    def with_planar_mode(self, frequency_hz: float, damping_ratio: float, coupling: float = 0.05) -> "LinearPylon":
        """Add a DOF with this natural frequency and damping, coupled to pitch by ``coupling`` times
        its stiffness (a planar bending mode near the whirl modes; unmeasured, seen through pitch)."""
        n = self.mass.shape[0]
        w = 2 * math.pi * frequency_hz
        M = np.zeros((n + 1, n + 1))
        C = np.zeros_like(M)
        K = np.zeros_like(M)
        M[:n, :n], C[:n, :n], K[:n, :n] = self.mass, self.damping, self.stiffness
        m_r = float(self.mass[0, 0])
        k_r = m_r * w * w
        kc = coupling * k_r
        M[n, n] = m_r
        C[n, n] = 2 * damping_ratio * m_r * w
        K[n, n] = k_r + kc
        K[0, 0] += kc
        K[0, n] = K[n, 0] = -kc
        F = np.vstack([self.forcing, np.zeros((1, self.forcing.shape[1]))])
        F[n] = 0.5 * F[0]
        return LinearPylon(M, C, K, F, self.rotation)

    @property
    def n_dof(self) -> int:
        return int(self.mass.shape[0])

    def continuous(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``A`` (2n, 2n), ``B`` (2n, m) for the turbulence and ``B_p`` (2n, n) for the taps, x = [q, q']."""
        n = self.n_dof
        Mi = np.linalg.inv(self.mass)
        A = np.block([[np.zeros((n, n)), np.eye(n)], [-Mi @ self.stiffness, -Mi @ self.damping]])
        B = np.vstack([np.zeros((n, self.forcing.shape[1])), Mi @ self.forcing])
        Bp = np.vstack([np.zeros((n, n)), Mi])
        return A, B, Bp

    def output(self, kind: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``C_y`` (2, 2n), ``D_y`` (2, m), ``D_p`` (2, n): pitch and yaw as this quantity."""
        A, B, Bp = self.continuous()
        n = self.n_dof
        if kind == "displacement":
            Cy = np.eye(2 * n)[:2]
        elif kind == "velocity":
            Cy = np.eye(2 * n)[n:n + 2]
        elif kind == "acceleration":
            return A[n:n + 2], B[n:n + 2], Bp[n:n + 2]
        else:
            raise ValueError(f"kind must be one of {tuple(CHANNEL_UNITS)}, got {kind!r}")
        return Cy, np.zeros((2, B.shape[1])), np.zeros((2, n))

    def modes(self) -> tuple[TrueMode, ...]:
        """Eigen-analysis: the oscillatory modes by increasing frequency."""
        A, _, _ = self.continuous()
        lam, V = np.linalg.eig(A)
        out = []
        for k in np.flatnonzero(lam.imag > 1e-9):
            th, ps = V[0, k], V[1, k]
            scale = max(abs(th), abs(ps))
            if scale < 1e-6 * np.max(np.abs(V[: self.n_dof, k])):
                continue  # not seen on pitch and yaw
            out.append(TrueMode(float(lam[k].imag / (2 * math.pi)), float(-lam[k].real / abs(lam[k])),
                                classify_whirl(th, ps, self.rotation), (complex(th / scale), complex(ps / scale)),
                                complex(lam[k])))
        return tuple(sorted(out, key=lambda m: m.frequency_hz))


def _pole(f_hz: float, zeta: float) -> complex:
    wd = 2 * math.pi * f_hz
    return complex(-zeta * wd / math.sqrt(1 - zeta * zeta), wd)


@dataclass(frozen=True)
class Forcing:
    """Turbulence moments: each of the ``m`` components independent, with this spectrum.

    Attributes
    ----------
    psd : float
        Two-sided PSD of each white component [N^2 m^2 / Hz] (before the filter).
    spectrum : {"white", "lowpass", "bump", "none"}
        ``lowpass``: first order, corner ``corner_hz``; ``bump``: white plus a resonance at
        ``bump_hz`` with damping ``bump_damping``, peak ``(1 + bump_gain)^2`` times the white level.
    """

    psd: float = 1.0
    spectrum: str = "white"
    corner_hz: float = 2.0
    bump_hz: float = 2.5
    bump_damping: float = 0.12
    bump_gain: float = 3.0

    def state_space(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """One component's filter ``(Af, Bf, Cf, Df)`` from white noise to the moment."""
        if self.spectrum in ("white", "none"):
            return np.zeros((0, 0)), np.zeros((0, 1)), np.zeros((1, 0)), np.ones((1, 1))
        if self.spectrum == "lowpass":
            w = 2 * math.pi * self.corner_hz
            return np.array([[-w]]), np.array([[w]]), np.array([[1.0]]), np.zeros((1, 1))
        if self.spectrum == "bump":
            w, z = 2 * math.pi * self.bump_hz, self.bump_damping
            # u = w_in + g H(s) w_in, H(s) = 2 z w s / (s^2 + 2 z w s + w^2) (peak 1 at w)
            Af = np.array([[0.0, 1.0], [-w * w, -2 * z * w]])
            Bf = np.array([[0.0], [1.0]])
            Cf = np.array([[0.0, self.bump_gain * 2 * z * w]])
            return Af, Bf, Cf, np.ones((1, 1))
        raise ValueError(f"spectrum must be white, lowpass, bump or none, got {self.spectrum!r}")


@dataclass(frozen=True)
class Tap:
    """A tap at ``time_s``: angular impulse ``impulse`` [N m s] per DOF as a half-sine pulse of
    ``duration_s``; ``release=True``: the DOFs are held deflected by ``impulse`` [rad] and released."""

    time_s: float
    impulse: tuple
    duration_s: float = 0.01
    release: bool = False


@dataclass(frozen=True)
class Lines:
    """What a rig adds besides the response (amplitudes relative to the response RMS of each channel).

    Attributes
    ----------
    rpm : float
        Mean rotor speed [rpm] (0: no rotor orders).
    rpm_drift : float
        Relative rotor-speed wander (a slow sinusoid of period ``drift_period_s``).
    orders : tuple of (order, amplitude)
        Rotor orders (1P, 3P, ...).
    other : tuple of (frequency_hz, amplitude)
        Other stationary narrow lines.
    sensor_drift : float
        Amplitude of a slow random sensor drift (white noise low-passed by four first-order
        stages at 0.01 Hz: a thermal wander of minutes, -80 dB/decade above).
    offsets : (float, float)
        Offsets of pitch and yaw.
    """

    rpm: float = 0.0
    rpm_drift: float = 0.0
    drift_period_s: float = 40.0
    orders: tuple = ()
    other: tuple = ()
    sensor_drift: float = 0.0
    offsets: tuple = (0.0, 0.0)


@dataclass(frozen=True, eq=False)
class SimRecord:
    """A simulated record with its truth.

    Attributes
    ----------
    t_s : ndarray (N,)
    signals : dict {channel name with unit: ndarray}
    rpm : ndarray (N,) or None
        Rotor speed the tachometer measured [rpm].
    kind : str
        Measured quantity.
    modes : tuple of TrueMode
    system, forcing, taps, fs_hz, noise_std, snr_db, lines : the inputs
    unstable_amplitudes : dict {mode index: complex (pitch, yaw) amplitude}
        For a growing mode: its deterministic part ``Re(a e^{lambda t})`` over the record
        (initial state plus the forcing's contribution, which converges for a growing mode).
    tap_amplitudes : list of (time_s, list of complex (2,) per mode)
        Complex amplitude of each mode's response to each tap, ``Re(a e^{lambda (t - t_tap)})``
        in the channel's unit (pulse start).
    clean : ndarray (2, N)
        The response alone (no noise, lines, drift, offsets).
    """

    t_s: np.ndarray
    signals: dict
    rpm: np.ndarray | None
    kind: str
    modes: tuple
    system: LinearPylon
    forcing: Forcing
    taps: tuple
    fs_hz: float
    noise_std: tuple
    snr_db: float
    lines: Lines
    unstable_amplitudes: dict = field(default_factory=dict)
    tap_amplitudes: list = field(default_factory=list)
    clean: np.ndarray | None = None

    @property
    def duration_s(self) -> float:
        return self.t_s.size / self.fs_hz


def _augmented(system: LinearPylon, forcing: Forcing, kind: str):
    """Augmented continuous model [structure, forcing filters] driven by white noise and taps."""
    A, B, Bp = system.continuous()
    Cy, Dy, Dp = system.output(kind)
    m = B.shape[1]
    Af, Bf, Cf, Df = forcing.state_space()
    nf = Af.shape[0]
    Afm = np.kron(np.eye(m), Af)
    Bfm = np.kron(np.eye(m), Bf)
    Cfm = np.kron(np.eye(m), Cf)
    Dfm = np.kron(np.eye(m), Df)
    n2 = A.shape[0]
    Aa = np.zeros((n2 + m * nf, n2 + m * nf))
    Aa[:n2, :n2] = A
    Aa[:n2, n2:] = B @ Cfm
    Aa[n2:, n2:] = Afm
    Ba = np.vstack([B @ Dfm, Bfm])
    Bpa = np.vstack([Bp, np.zeros((m * nf, Bp.shape[1]))])
    Ca = np.hstack([Cy, Dy @ Cfm])
    Da = Dy @ Dfm
    return Aa, Ba, Bpa, Ca, Da, Dp


def _half_sine(t: np.ndarray, t0: float, dur: float, fs: float) -> np.ndarray:
    """Half-sine pulse of unit integral over [t0, t0 + dur], averaged over each sample."""
    out = np.zeros(t.size)
    i0 = int(math.floor(t0 * fs))
    i1 = int(math.ceil((t0 + dur) * fs)) + 1
    for i in range(max(i0, 0), min(i1, t.size)):
        a, b = max(t[i], t0), min(t[i] + 1 / fs, t0 + dur)
        if b > a:  # integral of (pi / 2 dur) sin(pi (s - t0) / dur) over [a, b], per unit time
            out[i] = 0.5 * (math.cos(math.pi * (a - t0) / dur) - math.cos(math.pi * (b - t0) / dur)) * fs
    return out


def simulate(system: LinearPylon, *, kind: str = "displacement", fs_hz: float = 200.0, duration_s: float = 60.0,
             forcing: Forcing = Forcing(), taps: Sequence[Tap] = (), snr_db: float = 30.0,
             lines: Lines = Lines(), seed: int = 0) -> SimRecord:
    """Simulate a record of ``system`` (module docstring for the steps).

    Parameters
    ----------
    system : LinearPylon
    kind : {"displacement", "velocity", "acceleration"}
    fs_hz, duration_s : float
        Sample rate [Hz] and length [s].
    forcing : Forcing
        Turbulence (``spectrum="none"``: no ambient response, a pure free decay).
    taps : sequence of Tap
    snr_db : float
        Response RMS over the record (per channel) against the white noise [dB].
    lines : Lines
    seed : int

    Returns
    -------
    SimRecord
    """
    if kind not in CHANNEL_UNITS:
        raise ValueError(f"kind must be one of {tuple(CHANNEL_UNITS)}, got {kind!r}")
    if not (fs_hz > 0 and duration_s > 0):
        raise ValueError(f"fs_hz and duration_s must be positive, got {fs_hz!r}, {duration_s!r}")
    rng = np.random.default_rng(seed)
    n = int(round(duration_s * fs_hz))
    t = np.arange(n) / fs_hz
    Aa, Ba, Bpa, Ca, Da, Dp = _augmented(system, forcing, kind)
    lam, V = np.linalg.eig(Aa)
    Vi = np.linalg.inv(V)
    z = np.exp(lam / fs_hz)
    with np.errstate(divide="ignore", invalid="ignore"):
        zoh = np.where(np.abs(lam) > 1e-12, (z - 1) / lam, 1 / fs_hz)
    G = zoh[:, None] * (Vi @ Ba)           # white input gain per eigen-coordinate
    Gp = zoh[:, None] * (Vi @ Bpa)         # tap force gain
    CV = Ca @ V
    ambient = forcing.spectrum != "none"
    s_w = math.sqrt(forcing.psd * fs_hz) if ambient else 0.0   # held white noise of this PSD (two-sided)
    w = s_w * rng.standard_normal((Ba.shape[1], n))

    eta0 = _stationary_start(G, s_w, z, V, Vi, rng) if ambient else np.zeros(lam.size, complex)
    p, release = _tap_input(taps, t, fs_hz, Bpa.shape[1], system.n_dof)
    forced = G @ w                          # (n_eig, N)
    drive = forced + Gp @ p
    eta = np.empty((lam.size, n), complex)
    for k in range(lam.size):
        eta[k], _ = _sig.lfilter([0.0, 1.0], [1.0, -z[k]], drive[k], zi=[eta0[k]])
    y = np.real(CV @ eta) + Da @ w + Dp @ p
    if release is not None:
        i_r = int(round(release.time_s * fs_hz))
        x_held = np.zeros(Aa.shape[0])
        x_held[: len(release.impulse)] = release.impulse
        eta_r = Vi @ x_held
        held_out = np.real(CV @ eta_r) if kind == "displacement" else np.zeros(2)
        y[:, :i_r] = held_out[:, None]
        y[:, i_r:] += np.real(CV @ (eta_r[:, None] * z[:, None] ** np.arange(n - i_r)[None, :]))
    modes = system.modes()
    tap_amps, unstable = _truth_parts(modes, lam, z, Vi, CV, Bpa, taps, eta0, forced, system.n_dof, Aa.shape[0])
    out, noise_std, rpm_t = _measured(y, t, fs_hz, snr_db, lines, rng)
    unit = CHANNEL_UNITS[kind]
    signals = {f"pitch_{unit}": out[0], f"yaw_{unit}": out[1]}
    return SimRecord(t, signals, rpm_t, kind, modes, system, forcing, tuple(taps), float(fs_hz), noise_std,
                     float(snr_db), lines, unstable, tap_amps, y)


def _stationary_start(G, s_w, z, V, Vi, rng):
    """Eigen-coordinates of an initial state drawn from the stationary covariance (the discrete
    Lyapunov equation element-wise; an unstable eigenvalue by its mirror image 1 / conj(z))."""
    zm = np.where(np.abs(z) > 1, 1 / np.conj(z), z)
    P = (G @ G.conj().T) * s_w**2 / (1 - np.outer(zm, zm.conj()))
    Px = np.real(V @ P @ V.conj().T)
    ev, U = np.linalg.eigh(0.5 * (Px + Px.T))
    return Vi @ (U @ (np.sqrt(np.clip(ev, 0, None)) * rng.standard_normal(ev.size)))


def _tap_input(taps, t, fs_hz, n_inputs, n_dof):
    """The taps' force pulses (n_dof, N) and the release (or None)."""
    p = np.zeros((n_inputs, t.size))
    release = None
    for tap in taps:
        imp = np.zeros(n_dof)
        imp[: len(tap.impulse)] = tap.impulse
        if tap.release:
            release = tap
        else:
            p += np.outer(imp, _half_sine(t, tap.time_s, tap.duration_s, fs_hz))
    return p, release


def _truth_parts(modes, lam, z, Vi, CV, Bpa, taps, eta0, forced, n_dof, n_state):
    """Each tap's complex amplitude per mode (at the pulse's centroid), and the growing modes'
    deterministic parts (initial state plus the forcing's contribution, which converges)."""
    idx = [int(np.argmin(np.abs(lam - m.lam))) for m in modes]
    tap_amps = []
    for tap in taps:
        imp = np.zeros(n_dof)
        imp[: len(tap.impulse)] = tap.impulse
        if tap.release:
            x_r = np.zeros(n_state)
            x_r[:n_dof] = imp
            e = Vi @ x_r
            t0 = tap.time_s
        else:
            e = Vi @ (Bpa @ imp)           # an impulse: state jump B_p J
            t0 = tap.time_s + 0.5 * tap.duration_s    # a half-sine acts like an impulse at its centroid
        tap_amps.append((t0, [complex_pair(CV[:, k] * e[k] * 2) for k in idx]))
    unstable = {}
    n = forced.shape[1]
    for j, k in enumerate(idx):
        if abs(z[k]) > 1:
            Z = eta0[k] + np.sum(z[k] ** -(np.arange(n) + 1.0) * forced[k])
            unstable[j] = complex_pair(CV[:, k] * Z * 2)
    return tap_amps, unstable


def _measured(y, t, fs_hz, snr_db, lines: Lines, rng):
    """The response as measured: white noise at the SNR, rotor orders of the drifting rpm, other
    lines, sensor drift, offsets. Returns (signals (2, N), noise std, rpm (N,) or None)."""
    n = t.size
    rms = np.sqrt(np.mean(y**2, axis=1))
    rms = np.where(rms > 0, rms, 1.0)
    noise_std = rms / 10 ** (snr_db / 20)
    out = y + noise_std[:, None] * rng.standard_normal(y.shape)
    rpm_t = None
    if lines.rpm > 0:
        rpm_t = lines.rpm * (1 + lines.rpm_drift * np.sin(2 * np.pi * t / lines.drift_period_s + rng.uniform(0, 6.3)))
        phase = 2 * np.pi * np.cumsum(rpm_t / 60.0) / fs_hz
        for order, amp in lines.orders:
            ph = rng.uniform(0, 2 * np.pi, 2)
            out += amp * rms[:, None] * np.cos(order * phase[None, :] + ph[:, None])
    for f0, amp in lines.other:
        ph = rng.uniform(0, 2 * np.pi, 2)
        out += amp * rms[:, None] * np.cos(2 * np.pi * f0 * t[None, :] + ph[:, None])
    if lines.sensor_drift > 0:   # white noise through four first-order stages at 0.01 Hz (thermal drift)
        a = math.exp(-2 * math.pi * 0.01 / fs_hz)
        d = rng.standard_normal((2, n))
        for _ in range(4):
            d = _sig.lfilter([1 - a], [1, -a], d, axis=1)
        d /= np.maximum(np.std(d, axis=1, keepdims=True), 1e-300)
        out += lines.sensor_drift * rms[:, None] * d
    out += np.asarray(lines.offsets, float)[:, None] * rms[:, None]
    return out, tuple(float(x) for x in noise_std), rpm_t


def complex_pair(v) -> tuple:
    """(pitch, yaw) complex amplitudes as a tuple of Python complex."""
    return (complex(v[0]), complex(v[1]))


def record_bounds(rec: SimRecord, fs_bound_hz: float | None = None) -> list:
    """Whittle/Cramer-Rao bounds (:class:`~whirlrig.analysis.uncertainty.ModalStd`) on each true mode.

    The record's model for :func:`whirlrig.analysis.bounds.whittle_fisher`: the stationary part
    from the continuous Lyapunov equation of the augmented system (growing modes mirrored), the
    white noise at the bound grid's rate, and the deterministic parts of the taps and of the
    growing modes, on a grid of ``fs_bound_hz`` (default 3.5 times the highest mode, >= 20 Hz).
    """
    from .bounds import DeterministicPart, StateSpaceNoise, StationaryPart, modal_bounds, whittle_fisher

    interest = [m.lam for m in rec.modes]
    fmax = max(m.frequency_hz for m in rec.modes)
    fs_b = fs_bound_hz or max(20.0, 3.5 * fmax)
    n = int(round(rec.duration_s * fs_b))
    L = 2
    r0 = np.diag(np.square(rec.noise_std) * fs_b / rec.fs_hz)
    noise_model = None
    if rec.forcing.spectrum == "none" or rec.forcing.psd == 0:
        st = StationaryPart(np.zeros(0, complex), np.zeros((0, L, L), complex), r0)
    else:
        Aa, Ba, _Bpa, Ca, Da, _Dp = _augmented(rec.system, rec.forcing, rec.kind)
        lam, V = np.linalg.eig(Aa)
        Vi = np.linalg.inv(V)
        mirror = lam.real > 0
        lam_s = np.where(mirror, -lam.conj(), lam)
        Bt = Vi @ Ba
        psd = rec.forcing.psd
        Pt = -psd * (Bt @ Bt.conj().T) / (lam_s[:, None] + lam_s.conj()[None, :])
        CV = Ca @ V
        right = Pt @ CV.conj().T + psd * (Bt @ Da.T)
        G = np.einsum("am,mb->mab", CV, right)
        r0 = r0 + np.real(CV @ Pt @ CV.conj().T) + psd * fs_b * (Da @ Da.T)
        # order: the poles of interest first (their conjugates anywhere), then the rest
        first = [int(np.argmin(np.abs(lam - m))) for m in interest]
        order = first + [i for i in range(lam.size) if i not in first]
        st = StationaryPart(lam_s[order], G[order], 0.5 * (r0 + r0.T), np.where(mirror[order], -1.0, 1.0))
        noise_model = _noise_state_space(V, lam_s, Ba, Ca, Da, psd, fs_b, np.square(rec.noise_std) * fs_b / rec.fs_hz)
    det = []
    for t0, amps in rec.tap_amplitudes:
        det += [DeterministicPart(t0, lam_k, a) for lam_k, a in zip(interest, amps)]
    for j, a in rec.unstable_amplitudes.items():
        det.append(DeterministicPart(0.0, interest[j], a))
    F = whittle_fisher(n, fs_b, st, interest, det, noise_model=noise_model)
    return modal_bounds(F, interest)


def _noise_state_space(V, lam_s, Ba, Ca, Da, psd, fs_b, white_var):
    """The stationary part at the bound grid's rate (Van Loan's discretisation of the white-driven
    augmented system with growing modes mirrored; the accelerometer's feed-through counted as
    white measurement noise of that level)."""
    from scipy.linalg import expm, solve_discrete_lyapunov

    from .bounds import StateSpaceNoise

    A = np.real(V @ np.diag(lam_s) @ np.linalg.inv(V))
    n = A.shape[0]
    dt = 1.0 / fs_b
    M = np.zeros((2 * n, 2 * n))
    M[:n, :n] = -A
    M[:n, n:] = psd * (Ba @ Ba.T)
    M[n:, n:] = A.T
    E = expm(M * dt)
    Phi = E[n:, n:].T
    Q = Phi @ E[:n, n:]
    Q = 0.5 * (Q + Q.T)
    P0 = solve_discrete_lyapunov(Phi, Q)
    R = np.diag(white_var) + psd * fs_b * (Da @ Da.T)
    return StateSpaceNoise(Phi, Q, Ca, R, 0.5 * (P0 + P0.T))

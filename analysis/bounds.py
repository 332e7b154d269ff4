"""Statistical bounds on modal estimates: the Whittle Fisher information of a record's model.

A record of the rig is, by linearity, the sum of

* a deterministic part: the response to each tap (or release) ``Re(a e^{lambda (t - t_tap)})``
  after it, and for a growing mode the part ``Re(Z e^{lambda t})`` that grows out of the initial
  state (:mod:`whirlrig.analysis.simulate`), with unknown complex amplitudes;
* a stationary part: the response to the turbulence plus white noise, a Gaussian process whose
  autocovariance is a sum of modal exponentials, ``R(tau) = sum_m G_m e^{lambda_m tau}`` for
  ``tau > 0`` (``G_m`` a complex L x L residue per eigenvalue, conjugate pairs conjugate) and
  ``R(0) = R_0``. A growing mode enters it with its mirror image ``-conj(lambda)`` (the part of a
  growing mode that the forcing keeps stirring decays backwards in time at ``|sigma|``).

For the DFT ordinates ``Y_j = sum_n y_n e^{-i w_j n}`` of ``N`` samples (w_j = 2 pi j / N) the
Whittle likelihood treats the ordinates as independent complex Gaussians with mean ``M_j`` (the
deterministic part's DFT) and covariance ``Sigma_j = E[Y_j Y_j^H]`` of the stationary part. The
exact finite-record expectation is used (the "debiased" Whittle likelihood of Sykulski et al.
2019): ``Sigma_j = N [R_0 + sum_m (G_m h_m(e^{-i w_j}) + G_m^T h_m(e^{i w_j}))]`` with
``h_m(x) = sum_{k=1}^{N-1} (1 - k / N) (rho_m x)^k``, ``rho_m = e^{lambda_m dt}``, so a mode
narrower than one bin is handled exactly. The Fisher information is

    F = sum_j tr(Sigma_j^-1 dSigma_j/da Sigma_j^-1 dSigma_j/db)
        + sum_j 2 Re(dM_j/da^H Sigma_j^-1 dM_j/db)

(``j`` over the positive frequencies of interest), and the bound on ``(sigma_k, omega_k)`` is the
corresponding block of ``F^-1``. The first sum is the information in the covariance of the
stationary part, the second that in the mean of the deterministic part; for the latter the Whittle
sum is an approximation that fails for a mode narrower than a DFT bin (its peak leaks into the
neighbouring ordinates coherently, which the sum counts as independent noise): given the
stationary part as a state-space model, the exact ``J^T Cov^-1 J`` is computed instead by Kalman
whitening of the deterministic Jacobian (``StateSpaceNoise``), as
:func:`whirlrig.analysis.simulate.record_bounds` does; damping ratio and frequency follow by the delta method
(:func:`~whirlrig.analysis.uncertainty.modal_std_from_covariance`).

The parameters are every pole (of interest and nuisance: forcing-filter poles), every residue
``G_m`` as a free complex matrix, ``R_0`` and the deterministic amplitudes: the bound of an
estimator that knows the model order and nothing else. Without a stationary part (a free decay
in white noise) the first sum only carries the noise level and the second is exactly the
Cramer-Rao bound of damped exponentials in white noise
(:func:`~whirlrig.analysis.uncertainty.crb_damped_sinusoids`, by Parseval).

References
----------
Whittle, P. (1953). Estimation and information in stationary time series. Arkiv for Matematik
2(5), 423-434.
Sykulski, A. M., Olhede, S. C., Guillaumin, A. P., Lilly, J. M. and Early, J. J. (2019). The
debiased Whittle likelihood. Biometrika 106(2), 251-266.
Yao, Y. and Pandit, S. M. (1995). Cramer-Rao lower bounds for a damped sinusoidal process. IEEE
Trans. Signal Processing 43(4), 878-885.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np

from .uncertainty import ModalStd, modal_std_from_covariance

__all__ = ["StationaryPart", "DeterministicPart", "StateSpaceNoise", "whittle_fisher", "modal_bounds",
           "tapered_geometric"]


@dataclass(frozen=True, eq=False)
class StationaryPart:
    """Autocovariance ``R(tau) = sum_m G_m e^{lambda_m tau}`` (tau > 0), ``R(0) = r0``.

    ``lambdas`` (P,) complex, every eigenvalue (conjugates included, as ``np.linalg.eig`` gives
    them); ``residues`` (P, L, L) complex; ``r0`` (L, L) real symmetric; ``sign`` (P,) +1, or -1
    for the mirror image of a growing mode (its decay rate moves against the true one).
    """

    lambdas: np.ndarray
    residues: np.ndarray
    r0: np.ndarray
    sign: np.ndarray | None = None


@dataclass(frozen=True)
class DeterministicPart:
    """``Re(amplitude e^{lambda (t - t0_s)})`` for ``t >= t0_s`` (0 before), ``amplitude`` (L,) complex."""

    t0_s: float
    lam: complex
    amplitude: tuple


def tapered_geometric(rho: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray]:
    """``sum_{k=1}^{n-1} (1 - k/n) (rho x)^k`` and its ``rho d/drho`` at ``x = e^{-2 pi i j / n}``, all j.

    Returns two ``(P, n)`` complex arrays (bin j in column j; ``x = e^{+i w_j}`` is bin ``n - j``).
    """
    k = np.arange(n)
    tri = 1.0 - k / n
    tri[0] = 0.0
    rho = np.asarray(rho, complex)
    log_rho = np.log(np.where(rho == 0, 1e-300, rho))
    with np.errstate(under="ignore"):   # rho^k as e^{k log rho}: 4 times faster than a complex power, the same to 1e-16
        seq = tri[None, :] * np.exp(k[None, :] * log_rho[:, None])
    return np.fft.fft(seq, axis=1), np.fft.fft(seq * k[None, :], axis=1)


def _stationary_blocks(st: StationaryPart, n: int, dt: float, bins: np.ndarray, n_interest: int):
    """Sigma_j (nb, L, L) and its derivatives (list of (nb, L, L)) in the parameter order of
    :func:`whittle_fisher`."""
    lam = np.asarray(st.lambdas, complex)
    G = np.asarray(st.residues, complex)
    L = st.r0.shape[0]
    sgn = np.ones(lam.size) if st.sign is None else np.asarray(st.sign, float)
    rho = np.exp(lam * dt)
    H, Hd = tapered_geometric(rho, n)
    hm, hp = H[:, bins], H[:, (n - bins) % n]            # x = e^{-i w}, e^{+i w}
    dm, dp = Hd[:, bins], Hd[:, (n - bins) % n]
    Sig = n * (st.r0[None, :, :] + np.einsum("pab,pj->jab", G, hm) + np.einsum("pba,pj->jab", G, hp))
    derivs = []
    # poles: d/dsigma of rho^k is k dt rho^k (sign: mirror images move the other way); d/domega i k dt
    pairs = _pairs(lam)
    for k, (p, pc) in enumerate(pairs):
        for unit in (1.0, 1j):
            dS = np.zeros_like(Sig)
            for q, u in ((p, unit), (pc, np.conj(unit) if pc is not None else None)):
                if q is None:
                    continue
                c = (sgn[q] if unit == 1.0 else 1.0) * u * dt
                dS += n * c * (G[q][None] * dm[q][:, None, None] + G[q].T[None] * dp[q][:, None, None])
            if unit == 1j and pc is None:
                continue  # a real pole has no frequency
            derivs.append(dS)
    # residues: G_p = X (complex L x L free per pair; the conjugate's is conj(X)); real poles: real X
    for p, pc in pairs:
        for a in range(L):
            for b in range(L):
                for unit in ((1.0, 1j) if pc is not None else (1.0,)):
                    E = np.zeros((L, L), complex)
                    E[a, b] = unit
                    dS = n * (E[None] * hm[p][:, None, None] + E.T[None] * hp[p][:, None, None])
                    if pc is not None:
                        Ec = np.conj(E)
                        dS = dS + n * (Ec[None] * hm[pc][:, None, None] + Ec.T[None] * hp[pc][:, None, None])
                    derivs.append(dS)
    for a in range(L):
        for b in range(a, L):
            E = np.zeros((L, L))
            E[a, b] = E[b, a] = 1.0
            derivs.append(np.broadcast_to(n * E, Sig.shape).astype(complex))
    return Sig, derivs, pairs


def _pairs(lam: np.ndarray) -> list[tuple[int, int | None]]:
    """Indices (p, conjugate) of each pole with Im >= 0, in the order given; real poles (p, None)."""
    used, out = set(), []
    for p in range(lam.size):
        if p in used or lam[p].imag < -1e-12:
            continue
        if abs(lam[p].imag) <= 1e-12:
            out.append((p, None))
            used.add(p)
            continue
        cand = [q for q in range(lam.size) if q not in used and q != p]
        q = min(cand, key=lambda q: abs(lam[q] - np.conj(lam[p])))
        used.update((p, q))
        out.append((p, q))
    return out


def _deterministic_columns(parts: Sequence[DeterministicPart], poles: Sequence[complex], n: int, dt: float):
    """Time-domain signal derivatives (n_par, L, n): per pole (sigma, omega) then 2 L amplitudes per part."""
    t = np.arange(n) * dt
    L = len(parts[0].amplitude)
    cols_pole = {i: [np.zeros((L, n)), np.zeros((L, n))] for i in range(len(poles))}
    amp_cols = []
    for d in parts:
        i = int(np.argmin([abs(d.lam - p) for p in poles]))
        on = t >= d.t0_s
        tau = t[on] - d.t0_s
        e = np.exp(d.lam * tau)
        a = np.asarray(d.amplitude, complex)
        ae = a[:, None] * e[None, :]
        cols_pole[i][0][:, on] += np.real(ae) * tau[None, :]
        cols_pole[i][1][:, on] += np.real(1j * ae) * tau[None, :]
        for c in range(L):
            for unit in (1.0, 1j):
                col = np.zeros((L, n))
                col[c, on] = np.real(unit * e)
                amp_cols.append(col)
    pole_cols = [c for i in range(len(poles)) for c in cols_pole[i]]
    return np.array(pole_cols + amp_cols)


@dataclass(frozen=True, eq=False)
class StateSpaceNoise:
    """The stationary part as a discrete-time state-space model at the bound's rate:
    ``x_{n+1} = Phi x_n + w_n`` (cov ``Q``), ``y_n = C x_n + v_n`` (cov ``R``), ``x_0 ~ N(0, P0)``."""

    Phi: np.ndarray
    Q: np.ndarray
    C: np.ndarray
    R: np.ndarray
    P0: np.ndarray


def _kalman_whitened_fisher(cols: np.ndarray, ss: StateSpaceNoise) -> np.ndarray:
    """``J^T Cov^-1 J`` of deterministic columns (p, L, n) in the stationary noise, by Kalman whitening.

    The innovations of each column through the time-varying Kalman filter of the noise model are
    white with covariances ``S_n``: ``J^T Cov^-1 J = sum_n e_n^T S_n^-1 e_n`` exactly; the Riccati
    recursion stops once it has converged (steady gain).
    """
    p, L, n = cols.shape
    ns = ss.Phi.shape[0]
    xh = np.zeros((ns, p))
    P = ss.P0.copy()
    F = np.zeros((p, p))
    steady = False
    for k in range(n):
        if not steady:
            S = ss.C @ P @ ss.C.T + ss.R
            Si = np.linalg.inv(S)
            K = P @ ss.C.T @ Si
            P_new = ss.Phi @ (P - K @ ss.C @ P) @ ss.Phi.T + ss.Q
            steady = np.allclose(P_new, P, rtol=1e-9, atol=1e-14 * float(np.max(np.abs(P))))
            P = P_new
        e = cols[:, :, k].T - ss.C @ xh                                  # (L, p)
        F += e.T @ Si @ e
        xh = ss.Phi @ (xh + K @ e)
    return F


def whittle_fisher(n_samples: int, fs_hz: float, stationary: StationaryPart, interest: Sequence[complex],
                   deterministic: Sequence[DeterministicPart] = (), band_hz: tuple[float, float] | None = None,
                   noise_model: StateSpaceNoise | None = None):
    """Fisher information of (sigma, omega) of the poles ``interest`` (module docstring).

    Parameters
    ----------
    n_samples, fs_hz : int, float
        Record length and the (decimated) sample rate of the model [Hz].
    stationary : StationaryPart
        Its poles must include each pole of interest (or its mirror image) first, in order;
        a pure free decay has a stationary part with no poles (``r0`` the noise variance).
    interest : sequence of complex
        The poles [1/s] whose bound is wanted.
    deterministic : sequence of DeterministicPart
    band_hz : (lo, hi), optional
        Frequencies used (default 0.2 Hz to 0.45 fs).

    Returns
    -------
    F : ndarray (P, P)
        Fisher information, parameters ``[sigma_1, omega_1, ..., sigma_K, omega_K, nuisance...]``.
    """
    n = int(n_samples)
    dt = 1.0 / fs_hz
    lo, hi = band_hz if band_hz is not None else (0.2, 0.45 * fs_hz)
    j = np.arange(1, n // 2)
    f = j * fs_hz / n
    bins = j[(f >= lo) & (f <= hi)]
    K = len(interest)
    if stationary.lambdas.size:
        Sig, dstat, pairs = _stationary_blocks(stationary, n, dt, bins, K)
        n_pole_par = sum(2 if pc is not None else 1 for _p, pc in pairs)
        # a spectral matrix is positive definite; where the residue form is not (a white feed-through of
        # filtered forcing into accelerations), the Fisher information is not one: say so, do not bound
        ev = np.linalg.eigvalsh(0.5 * (Sig + np.conj(np.swapaxes(Sig, 1, 2))))
        if ev[:, 0].min() < -1e-9 * ev[:, -1].max():
            j = int(np.argmin(ev[:, 0]))
            raise ValueError(f"the stationary part's spectral matrix is not positive definite at "
                             f"{bins[j] / (n * dt):.3f} Hz (eigenvalue {ev[j, 0]:.3g}, largest {ev[:, -1].max():.3g}): "
                             f"its residue form does not hold this record's spectrum, and no bound is given")
    else:
        Sig = np.broadcast_to(n * stationary.r0, (bins.size,) + stationary.r0.shape).astype(complex)
        L = stationary.r0.shape[0]
        dstat = []
        for a in range(L):
            for b in range(a, L):
                E = np.zeros((L, L))
                E[a, b] = E[b, a] = 1.0
                dstat.append(np.broadcast_to(n * E, Sig.shape).astype(complex))
        n_pole_par = 0
    Si = np.linalg.inv(Sig)
    # parameters: [interest (2K)] + [other pole params] + [stationary nuisance] + [deterministic amplitudes]
    n_other_pole = max(n_pole_par - 2 * K, 0)
    n_stat_nuis = len(dstat) - n_pole_par
    det_cols = _deterministic_columns(deterministic, list(interest), n, dt) if deterministic else np.zeros((0, 1, n))
    n_amp = max(det_cols.shape[0] - 2 * K, 0) if deterministic else 0
    P = 2 * K + n_other_pole + n_stat_nuis + n_amp
    F = np.zeros((P, P))
    # stationary information
    if len(dstat):
        X = np.array([Si @ d for d in dstat])                      # (p, nb, L, L)
        Fs = np.real(np.einsum("ajpq,bjqp->ab", X, X))
        idx = list(range(n_pole_par)) if n_pole_par else []
        # pole params: the first 2K are the poles of interest (stationary part ordered so)
        m = len(dstat)
        pos = np.empty(m, int)
        pos[:n_pole_par] = np.arange(n_pole_par)
        pos[n_pole_par:] = 2 * K + n_other_pole + np.arange(n_stat_nuis)
        del idx
        F[np.ix_(pos, pos)] += Fs
    # deterministic information
    if deterministic:
        if noise_model is not None:
            Fd = _kalman_whitened_fisher(det_cols, noise_model)
        else:
            D = np.fft.fft(det_cols, axis=2)[:, :, bins]               # (p, L, nb)
            W = np.einsum("jab,pbj->paj", Si, D)
            Fd = 2.0 * np.real(np.einsum("paj,qaj->pq", D.conj(), W))
        pos = np.concatenate([np.arange(2 * K), 2 * K + n_other_pole + n_stat_nuis + np.arange(n_amp)])
        F[np.ix_(pos, pos)] += Fd
    return F


def modal_bounds(F: np.ndarray, interest: Sequence[complex]) -> list[ModalStd]:
    """Bounds (square roots of the inverse Fisher information) on each pole of interest."""
    K = len(interest)
    d = np.sqrt(np.maximum(np.diag(F), 1e-300))        # the parameters differ by many decades in scale
    cov = np.linalg.pinv(F / np.outer(d, d), rcond=1e-12, hermitian=True) / np.outer(d, d)
    return modal_std_from_covariance(np.asarray(interest, complex), cov[: 2 * K, : 2 * K])

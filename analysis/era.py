"""Eigensystem Realization Algorithm (ERA) and NExT-ERA.

ERA realises a discrete state-space model from a sequence of "Markov
parameters" ``Y_k = C A^k B`` through the SVD of their block Hankel matrix.
A multi-channel free decay is such a sequence (``B`` is the initial state);
so are the output correlation functions of an ambient (white-noise driven)
response (NExT: ``R_k = C A^k G``), and random-decrement signatures.

Algorithm (Juang & Pappa 1985), for the orders ``n`` of a stabilization diagram
------------------------------------------------------------------------------
1. Block Hankel matrices ``H(0)`` and ``H(1)`` with ``r`` block rows and ``s``
   block columns: ``H(k)[i, j] = Y_{i + j + k}``.
2. One (truncated) SVD ``H(0) = U S V^T`` for all orders.
3. For each order ``n``: ``A = S_n^{-1/2} U_n^T H(1) V_n S_n^{-1/2}``,
   ``C`` the first block row of ``U_n S_n^{1/2}``, ``B`` the first block
   column of ``S_n^{1/2} V_n^T``.
4. Poles ``lambda = fs log(eig A)``, shapes ``C psi``, modal amplitudes
   ``psi^{-1} B``, EMAC on the last block row of ``U_n S_n^{1/2}``, MSV.

References
----------
Juang, J.-N. and Pappa, R. S. (1985). An eigensystem realization algorithm
for modal parameter identification and model reduction. J. Guidance, Control
and Dynamics 8(5), 620-627.
James, G. H., Carne, T. G. and Lauffer, J. P. (1993). The natural excitation
technique (NExT) for modal parameter extraction from operating wind turbines.
Sandia report SAND92-1666.
Brincker, R. and Ventura, C. (2015). Introduction to Operational Modal
Analysis. Wiley (correlation-function estimates, Ch. 8-9).
"""

from __future__ import annotations

import math
from typing import Sequence

import numpy as np

from .stabilization import PoleSet, poles_from_state_space

__all__ = ["block_hankel", "truncated_svd", "era", "correlation_functions", "next_era"]


def block_hankel(y: np.ndarray, n_rows: int, n_cols: int, shift: int = 0) -> np.ndarray:
    """Block Hankel matrix of Markov parameters ``y`` of shape ``(N, l, m)``.

    Returns the ``(n_rows * l, n_cols * m)`` matrix whose block ``(i, j)`` is
    ``y[i + j + shift]``.
    """
    N, l, m = y.shape
    if n_rows + n_cols - 1 + shift > N:
        raise ValueError(f"Hankel of {n_rows} x {n_cols} blocks (shift {shift}) needs "
                         f"{n_rows + n_cols - 1 + shift} samples, have {N}")
    idx = np.arange(n_rows)[:, None] + np.arange(n_cols)[None, :] + shift
    h = y[idx]  # (r, s, l, m)
    return h.transpose(0, 2, 1, 3).reshape(n_rows * l, n_cols * m)


def truncated_svd(H: np.ndarray, k: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The ``k`` largest singular triplets of ``H`` (``U (m, k), s (k,), Vt (k, n)``).

    For a tall Hankel matrix only a few dozen of its hundreds of singular
    values are needed: they are taken from the symmetric eigenproblem of the
    smaller Gram matrix (``H H^T`` or ``H^T H``), several times faster than a
    full SVD. Squaring the condition number only costs accuracy on singular
    values near ``1e-8`` of the largest, far below the noise floor of any
    record.
    """
    from scipy.linalg import eigh

    m, n = H.shape
    k = int(min(k, m, n))
    if k >= min(m, n) // 2:
        U, s, Vt = np.linalg.svd(H, full_matrices=False)
        return U[:, :k], s[:k], Vt[:k]
    if m <= n:
        w, U = eigh(H @ H.T, subset_by_index=(m - k, m - 1))
        w, U = w[::-1], U[:, ::-1]
        s = np.sqrt(np.clip(w, 0, None))
        Vt = (U.T @ H) / np.where(s > 0, s, 1.0)[:, None]
    else:
        w, V = eigh(H.T @ H, subset_by_index=(n - k, n - 1))
        w, V = w[::-1], V[:, ::-1]
        s = np.sqrt(np.clip(w, 0, None))
        U = (H @ V) / np.where(s > 0, s, 1.0)[None, :]
        Vt = V.T
    return U, s, Vt


def _as_markov(y: np.ndarray) -> np.ndarray:
    y = np.asarray(y, dtype=float)
    if y.ndim == 2:  # (n_channels, N) free decay -> (N, l, 1)
        return y.T[:, :, None]
    if y.ndim == 3:
        return y
    raise ValueError(f"ERA input must be (n_channels, N) or (N, n_out, n_in), got shape {y.shape}")


def era(y: np.ndarray, fs_hz: float, orders: Sequence[int], *, n_rows: int | None = None,
        n_cols: int | None = None, max_rows: int = 400) -> list[PoleSet]:
    """ERA poles for each model order.

    Parameters
    ----------
    y : ndarray
        Free decay ``(n_channels, N)`` or Markov parameters ``(N, n_out, n_in)``
        sampled at ``fs_hz`` (offset removed, band-limited).
    fs_hz : float
        Sample rate [Hz].
    orders : sequence of int
        Model orders (state dimensions) of the stabilization diagram.
    n_rows, n_cols : int, optional
        Block rows and columns of the Hankel matrix. Default: about a third of
        the samples on the row side (capped at ``max_rows`` scalar rows), the
        rest on the column side, the choice of Kung's and Juang's methods that
        is close to the best accuracy for free decays.
    max_rows : int
        Cap on the number of scalar rows of ``H(0)`` (cost of the SVD).

    Returns
    -------
    list of PoleSet, one per order (orders larger than the Hankel rank skipped).
    """
    Y = _as_markov(y)
    N, l, m = Y.shape
    if not (fs_hz > 0):
        raise ValueError(f"fs_hz must be positive, got {fs_hz!r}")
    orders = sorted({int(o) for o in orders})
    if not orders or orders[0] < 1:
        raise ValueError(f"orders must be positive integers, got {orders!r}")
    if n_rows is None:
        n_rows = max(2, min(N // 3, max_rows // l))
    if n_cols is None:
        n_cols = N - n_rows
        n_cols = max(1, min(n_cols, max(4 * n_rows * l // m, 1)))
    if n_rows < 2 or n_cols < 1 or n_rows + n_cols > N:
        raise ValueError(f"not enough samples ({N}) for {n_rows} block rows and {n_cols} columns")
    H0 = block_hankel(Y, n_rows, n_cols, 0)
    H1 = block_hankel(Y, n_rows, n_cols, 1)
    U, s, Vt = truncated_svd(H0, max(orders))
    nmax = s.size
    core = U.T @ H1 @ Vt.T
    out = []
    for n in orders:
        if n > nmax or s[n - 1] <= 0:
            continue
        si = 1.0 / np.sqrt(s[:n])
        A = (si[:, None] * core[:n, :n]) * si[None, :]
        obs = U[:, :n] * np.sqrt(s[:n])[None, :]
        C = obs[:l]
        B = (np.sqrt(s[:n])[:, None] * Vt[:n])[:, :m]
        out.append(poles_from_state_space(A, C, B, fs_hz, obs=obs, n_block_rows=n_rows, n_cols=n_cols))
    return out


def correlation_functions(y: np.ndarray, n_lags: int, *, references: Sequence[int] | None = None) -> np.ndarray:
    """Unbiased output correlation functions ``R_k = E[y_{t+k} y_ref,t^T]``.

    Parameters
    ----------
    y : ndarray (n_channels, N)
        Zero-mean stationary response.
    n_lags : int
        Number of lags ``k = 0 .. n_lags - 1``.
    references : sequence of int, optional
        Reference channels (default all).

    Returns
    -------
    ndarray (n_lags, n_channels, n_refs)

    Notes
    -----
    Computed by FFT with zero padding (no circular wrap-around) and divided by
    ``N - k`` (unbiased).
    """
    y = np.asarray(y, dtype=float)
    l, N = y.shape
    refs = list(range(l)) if references is None else [int(r) for r in references]
    if not (1 <= n_lags < N):
        raise ValueError(f"n_lags must be in [1, {N - 1}], got {n_lags}")
    nfft = 1 << int(math.ceil(math.log2(2 * N)))
    F = np.fft.rfft(y, nfft, axis=1)
    R = np.empty((n_lags, l, len(refs)))
    for j, r in enumerate(refs):
        c = np.fft.irfft(F * np.conj(F[r])[None, :], nfft, axis=1)[:, :n_lags]
        R[:, :, j] = c.T / (N - np.arange(n_lags))[:, None]
    return R


def next_era(y: np.ndarray, fs_hz: float, orders: Sequence[int], *, n_lags: int | None = None,
             references: Sequence[int] | None = None, **era_kwargs) -> list[PoleSet]:
    """NExT-ERA: ERA on the output correlation functions of an ambient response.

    The correlation functions of a white-noise driven linear system are sums of
    decaying sinusoids with the system's poles (James et al. 1993), so ERA
    applied to them (lag 0 skipped: it carries the measurement-noise variance)
    identifies the modes. ``n_lags`` default: 10 periods of a 1 Hz mode or a
    quarter of the record, whichever is shorter.
    """
    y = np.asarray(y, dtype=float)
    N = y.shape[1]
    if n_lags is None:
        n_lags = int(min(N // 4, 10 * fs_hz))
    R = correlation_functions(y, n_lags + 1, references=references)
    return era(R[1:], fs_hz, orders, **era_kwargs)

"""Covariance-driven stochastic subspace identification (SSI-cov) for ambient data.

For a stationary response of a linear system driven by white noise the output
correlations are ``R_k = C A^{k-1} G`` (``G`` the next-state/output
covariance). Their block Toeplitz matrix factorises as observability times
(reversed) controllability, so its SVD gives the observability matrix, and the
state matrix follows from its shift invariance.

Algorithm (Peeters & De Roeck 1999)
-----------------------------------
1. Unbiased output correlations ``R_k`` (``k = 1 .. 2i``) against the
   reference channels.
2. Block Toeplitz ``T = [R_{i+p-q}]_{p,q=1..i}`` (``i`` block rows), SVD
   ``T = U S V^T`` once for all orders.
3. For each order ``n``: ``O = U_n S_n^{1/2}``, ``C = O[:l]``,
   ``A = O_up^+ O_down`` (``O`` without its last / first block row),
   ``G = (S_n^{1/2} V_n^T)[:, -r:]``.
4. Poles, shapes, EMAC and MSV as for ERA
   (:func:`whirlrig.analysis.stabilization.poles_from_state_space`).

References
----------
Peeters, B. and De Roeck, G. (1999). Reference-based stochastic subspace
identification for output-only modal analysis. Mech. Syst. Signal Process.
13(6), 855-878.
Van Overschee, P. and De Moor, B. (1996). Subspace Identification for Linear
Systems. Kluwer.
"""

from __future__ import annotations

from typing import Sequence

import numpy as np

from .era import correlation_functions
from .stabilization import PoleSet, poles_from_state_space

__all__ = ["block_toeplitz", "ssi_cov"]


def block_toeplitz(R: np.ndarray, n_block_rows: int) -> np.ndarray:
    """``(i l, i r)`` block Toeplitz of correlations ``R`` of shape ``(>= 2i + 1, l, r)``, block (p, q) = R[i + p - q]."""
    i = n_block_rows
    _, l, r = R.shape
    if R.shape[0] < 2 * i:
        raise ValueError(f"need correlations up to lag {2 * i - 1}, have {R.shape[0] - 1}")
    p = np.arange(i)[:, None]
    q = np.arange(i)[None, :]
    blocks = R[i + p - q]  # (i, i, l, r)
    return blocks.transpose(0, 2, 1, 3).reshape(i * l, i * r)


def ssi_cov(y: np.ndarray, fs_hz: float, orders: Sequence[int], *, n_block_rows: int | None = None,
            references: Sequence[int] | None = None) -> list[PoleSet]:
    """SSI-cov poles for each model order.

    Parameters
    ----------
    y : ndarray (L, N)
        Zero-mean ambient response (band-limited, decimated).
    fs_hz : float
        Sample rate [Hz].
    orders : sequence of int
        Model orders of the stabilization diagram.
    n_block_rows : int, optional
        Block rows ``i`` (time lags on each side of the Toeplitz). Default:
        enough to reach the largest order with margin and to cover about two
        seconds (several periods of the slowest whirl mode).
    references : sequence of int, optional
        Reference channels (default all).

    Returns
    -------
    list of PoleSet
    """
    y = np.asarray(y, float)
    if y.ndim != 2:
        raise ValueError(f"y must be (n_channels, N), got shape {y.shape}")
    l, N = y.shape
    orders = sorted({int(o) for o in orders})
    if not orders or orders[0] < 1:
        raise ValueError(f"orders must be positive integers, got {orders!r}")
    refs = list(range(l)) if references is None else [int(r) for r in references]
    r = len(refs)
    if n_block_rows is None:
        n_block_rows = int(max(np.ceil(1.5 * max(orders) / min(l, r)), round(2.0 * fs_hz)))
    i = int(n_block_rows)
    if 2 * i + 1 >= N // 4:
        raise ValueError(f"record too short ({N} samples) for {i} block rows")
    R = correlation_functions(y, 2 * i + 1, references=refs)
    T = block_toeplitz(R, i)
    U, s, Vt = np.linalg.svd(T, full_matrices=False)
    out = []
    for n in orders:
        if n > s.size or s[n - 1] <= 0:
            continue
        sq = np.sqrt(s[:n])
        O = U[:, :n] * sq[None, :]
        C = O[:l]
        A = np.linalg.lstsq(O[:-l], O[l:], rcond=None)[0]
        G = (sq[:, None] * Vt[:n])[:, -r:]
        out.append(poles_from_state_space(A, C, G, fs_hz, obs=O, n_block_rows=i, n_cols=i))
    return out

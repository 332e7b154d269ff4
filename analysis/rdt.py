"""Random decrement: free-decay signatures from ambient (turbulence-driven) records.

Averaging many segments of the response that start at the same trigger
condition cancels the random forced part and leaves the free decay from the
average initial condition. For a level up-crossing trigger on a Gaussian
response the signature is proportional to the correlation function
(Vandiver et al. 1982), so it carries the system's poles and can be
identified like a free decay (ERA, log decrement).

Triggers (on each reference channel ``r``)
-----------------------------------------
* ``"level"``: up-crossings of ``+a`` and down-crossings of ``-a`` (the latter
  averaged with a sign flip), ``a = level * std(y_r)`` (Cole 1973; the
  "level crossing" condition).
* ``"positive_point"``: every sample with ``a <= y_r < 2a`` (more triggers, the
  signature is the same conditional mean).

References
----------
Cole, H. A. (1968). On-the-line analysis of random vibrations. AIAA paper
68-288. Cole, H. A. (1973). On-line failure detection and damping measurement
of aerospace structures by random decrement signatures. NASA CR-2205.
Ibrahim, S. R. (1977). Random decrement technique for modal identification of
structures. J. Spacecraft and Rockets 14(11), 696-700.
Vandiver, J. K., Dunwoody, A. B., Campbell, R. B. and Cook, M. F. (1982). A
mathematical basis for the random decrement vibration signature analysis
technique. J. Mechanical Design 104, 307-313.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np

__all__ = ["RandomDecrement", "random_decrement"]


@dataclass(frozen=True, eq=False)
class RandomDecrement:
    """Random-decrement signatures.

    Attributes
    ----------
    signature : ndarray (M, L, R)
        Mean of the ``M``-sample segments of all ``L`` channels after the
        triggers on each of the ``R`` reference channels.
    n_triggers : ndarray (R,)
        Triggers averaged per reference.
    fs_hz : float
        Sample rate [Hz].
    """

    signature: np.ndarray
    n_triggers: np.ndarray
    fs_hz: float

    @property
    def t_s(self) -> np.ndarray:
        return np.arange(self.signature.shape[0]) / self.fs_hz


def random_decrement(y: np.ndarray, fs_hz: float, length_s: float, *, references: Sequence[int] | None = None,
                     trigger: str = "level", level: float = 1.0) -> RandomDecrement:
    """Random-decrement signatures of a zero-mean ambient response.

    Parameters
    ----------
    y : ndarray (L, N)
        Zero-mean, band-limited response.
    fs_hz : float
        Sample rate [Hz].
    length_s : float
        Signature length [s] (several time constants of the modes is wasted
        on noise; a few seconds suit the rig's modes).
    references : sequence of int, optional
        Trigger channels (default all).
    trigger : {"level", "positive_point"}
        Trigger condition (module docstring).
    level : float
        Trigger level in units of the reference's std.

    Returns
    -------
    RandomDecrement
    """
    y = np.asarray(y, float)
    if y.ndim != 2:
        raise ValueError(f"y must be (n_channels, N), got shape {y.shape}")
    if trigger not in ("level", "positive_point"):
        raise ValueError(f"trigger must be 'level' or 'positive_point', got {trigger!r}")
    if not (level > 0):
        raise ValueError(f"level must be positive, got {level!r}")
    L, N = y.shape
    M = int(round(length_s * fs_hz))
    if not (2 <= M < N // 4):
        raise ValueError(f"length_s = {length_s} s gives {M} samples; need 2 <= M < N/4 = {N // 4}")
    refs = list(range(L)) if references is None else [int(r) for r in references]
    sig = np.zeros((M, L, len(refs)))
    counts = np.zeros(len(refs), int)
    for j, r in enumerate(refs):
        x = y[r]
        a = level * x.std()
        if trigger == "level":
            up = np.flatnonzero((x[:-1] < a) & (x[1:] >= a)) + 1
            down = np.flatnonzero((x[:-1] > -a) & (x[1:] <= -a)) + 1
            idx = [(up, 1.0), (down, -1.0)]
        else:
            pos = np.flatnonzero((x >= a) & (x < 2 * a))
            neg = np.flatnonzero((x <= -a) & (x > -2 * a))
            idx = [(pos, 1.0), (neg, -1.0)]
        total = np.zeros((M, L))
        n = 0
        for ii, s in idx:
            ii = ii[ii + M <= N]
            if ii.size == 0:
                continue
            # all segments at once by fancy indexing (no python loop over triggers)
            seg = y[:, ii[:, None] + np.arange(M)[None, :]]  # (L, K, M)
            total += s * seg.sum(axis=1).T
            n += ii.size
        if n:
            sig[:, :, j] = total / n
        counts[j] = n
    return RandomDecrement(sig, counts, float(fs_hz))

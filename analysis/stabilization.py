"""Stabilization diagram, consistency indicators and automatic mode selection.

The state-space methods (ERA, NExT-ERA, SSI-cov) are run for a range of model
orders. Physical poles come back at (nearly) the same frequency, damping and
shape at every order; noise poles wander. This module

1. holds the poles of one order (:class:`PoleSet`) with their consistency
   indicators (EMAC, MSV, MPC),
2. marks each pole as stable against the poles of the previous order
   (frequency, damping and shape MAC tolerances),
3. clusters the stable poles over all orders and keeps the clusters present at
   enough orders: the automatic selection.

Whirl modes and MPC
-------------------
A circular whirl mode has its pitch and yaw components 90 deg apart, so its
modal phase collinearity (MPC) is near 0. MPC is therefore *reported* but never
used to reject a pole; the shape comparison uses the MAC, which is insensitive
to that phase.

References
----------
Pappa, R. S., Elliott, K. B. and Schenk, A. (1993). Consistent-mode indicator
for the eigensystem realization algorithm. J. Guidance, Control and Dynamics
16(5), 852-858 (EMAC).
Juang, J.-N. (1994). Applied System Identification. Prentice Hall (MSV,
Section 5.9).
Peeters, B. and De Roeck, G. (1999). Reference-based stochastic subspace
identification for output-only modal analysis. Mech. Syst. Signal Process.
13(6), 855-878 (stabilization diagram).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Sequence

import numpy as np

__all__ = [
    "PoleSet",
    "StablePole",
    "Cluster",
    "poles_from_state_space",
    "mac",
    "mpc",
    "emac",
    "stabilization_diagram",
    "cluster_poles",
    "plot_stabilization",
]


@dataclass(frozen=True, eq=False)
class PoleSet:
    """Oscillatory poles identified at one model order.

    Attributes
    ----------
    order : int
        State dimension.
    lambdas : ndarray (k,) complex
        Continuous-time eigenvalues [1/s], positive imaginary part only.
    shapes : ndarray (n_out, k) complex
        Mode shapes ``C psi`` (output side).
    amplitudes : ndarray (k, n_in) complex
        Modal participation (free decay: initial modal amplitudes).
    emac : ndarray (k,)
        Output EMAC in [0, 1] (1: the mode is consistent over the whole data window).
    msv : ndarray (k,)
        Modal singular value (the mode's contribution to the data), relative
        to the largest of the order.
    """

    order: int
    lambdas: np.ndarray
    shapes: np.ndarray
    amplitudes: np.ndarray
    emac: np.ndarray
    msv: np.ndarray

    @property
    def frequency_hz(self) -> np.ndarray:
        return self.lambdas.imag / (2 * np.pi)

    @property
    def damping_ratio(self) -> np.ndarray:
        return -self.lambdas.real / np.abs(self.lambdas)


def mac(a: np.ndarray, b: np.ndarray) -> float:
    """Modal assurance criterion ``|a^H b|^2 / (|a|^2 |b|^2)`` of two complex shapes."""
    a = np.asarray(a).ravel()
    b = np.asarray(b).ravel()
    den = float(np.vdot(a, a).real * np.vdot(b, b).real)
    if den == 0:
        return 0.0
    return float(abs(np.vdot(a, b)) ** 2 / den)


def mpc(shape: np.ndarray) -> float:
    """Modal phase collinearity in [0, 1] (1: real mode). Reported only: a circular whirl has MPC ~ 0."""
    phi = np.asarray(shape).ravel()
    re, im = phi.real, phi.imag
    sxx, syy, sxy = re @ re, im @ im, re @ im
    den = (sxx - syy) ** 2 + 4 * sxy**2
    if sxx + syy == 0:
        return 0.0
    # eigenvalue spread of the 2x2 covariance of the shape in the complex plane
    return float(math.sqrt(den) / (sxx + syy)) ** 2 if den > 0 else 0.0


def emac(predicted: np.ndarray, identified: np.ndarray, weights: np.ndarray) -> float:
    """Extended modal amplitude coherence (Pappa et al. 1993) of one mode.

    ``predicted`` and ``identified`` are the shape at the last time block as
    the pole propagates it and as the realisation gives it. Per element: the
    amplitude ratio ``min(|a|/|b|, |b|/|a|)`` times a phase weight
    ``max(0, 1 - |arg(a/b)| / (pi/4))``; the elements are averaged with
    ``weights`` (``|phi|^2``).
    """
    col = [np.asarray(x).ravel()[:, None] for x in (predicted, identified, weights)]
    return float(_emac_columns(*col)[0])


def _emac_columns(predicted: np.ndarray, identified: np.ndarray, weights: np.ndarray) -> np.ndarray:
    """:func:`emac` of every column (mode) at once: (n_out, k) arrays, returns (k,)."""
    a, b, w = predicted, identified, np.asarray(weights, float)
    ok = (np.abs(a) > 0) & (np.abs(b) > 0)
    with np.errstate(over="ignore", divide="ignore", invalid="ignore"):
        r = np.where(ok, np.minimum(np.abs(a) / np.abs(b), np.abs(b) / np.abs(a)), 0.0)
        dphi = np.where(ok, np.abs(np.angle(a / b)), np.pi)
    r = np.nan_to_num(r, nan=0.0, posinf=0.0)
    dphi = np.nan_to_num(dphi, nan=np.pi, posinf=np.pi)
    out = np.where(ok, r * np.clip(1.0 - dphi / (np.pi / 4), 0.0, 1.0), 0.0)
    ws = w.sum(axis=0)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(ws > 0, (w * out).sum(axis=0) / np.where(ws > 0, ws, 1.0), 0.0)


def poles_from_state_space(A: np.ndarray, C: np.ndarray, B: np.ndarray | None, fs_hz: float, *,
                           obs: np.ndarray | None = None, n_block_rows: int = 0,
                           n_cols: int = 1) -> PoleSet:
    """Oscillatory poles, shapes and indicators of a discrete state-space model.

    Parameters
    ----------
    A, C : ndarray
        Discrete state and output matrices (sample period ``1 / fs_hz``).
    B : ndarray or None
        Input (or initial-state / next-state covariance) matrix for the modal
        amplitudes and the MSV.
    fs_hz : float
        Sample rate [Hz] of the realisation.
    obs : ndarray, optional
        Extended observability matrix ``(n_block_rows * n_out, n)`` for the EMAC.
    n_block_rows : int
        Number of block rows of ``obs``.
    n_cols : int
        Number of time steps on the input side (for the MSV sum).
    """
    n = A.shape[0]
    z, psi = np.linalg.eig(A)
    with np.errstate(divide="ignore", invalid="ignore"):
        lam = np.log(z.astype(complex)) * fs_hz
    keep = np.flatnonzero((lam.imag > 1e-9 * fs_hz) & np.isfinite(lam))
    lam = lam[keep]
    z = z[keep]
    shapes = C @ psi[:, keep]
    if B is not None:
        try:
            amps = np.linalg.solve(psi, B.astype(complex))[keep]
        except np.linalg.LinAlgError:
            amps = np.zeros((keep.size, B.shape[1]), complex)
    else:
        amps = np.ones((keep.size, 1), complex)
    # EMAC on the last block row of the observability matrix
    em = np.ones(keep.size)
    if obs is not None and n_block_rows > 1 and keep.size:
        l = C.shape[0]
        modal_obs = obs @ psi[:, keep]
        last = modal_obs[(n_block_rows - 1) * l: n_block_rows * l]
        em = _emac_columns(shapes * z[None, :] ** (n_block_rows - 1), last, np.abs(shapes) ** 2)
    # modal singular value (Juang 1994): sqrt(|c_i| |b_i| (1 + |z| + ... + |z|^(s-1)))
    absz = np.minimum(np.abs(z), 1.0 - 1e-12)
    geo = (1 - absz ** max(n_cols, 1)) / (1 - absz)
    msv = np.sqrt(np.linalg.norm(shapes, axis=0) * np.linalg.norm(amps, axis=1) * geo)
    if msv.size and msv.max() > 0:
        msv = msv / msv.max()
    order = np.argsort(lam.imag)
    return PoleSet(n, lam[order], shapes[:, order], amps[order], em[order], msv[order])


@dataclass(frozen=True)
class StablePole:
    """One pole of the diagram, with its stability flags against the previous order."""

    order: int
    index: int
    frequency_hz: float
    damping_ratio: float
    stable_frequency: bool
    stable_damping: bool
    stable_shape: bool

    @property
    def stable(self) -> bool:
        return self.stable_frequency and self.stable_damping and self.stable_shape


def stabilization_diagram(pole_sets: Sequence[PoleSet], *, band_hz: tuple[float, float],
                          tol_frequency: float = 0.01, tol_damping: float = 0.05,
                          tol_damping_abs: float = 0.002, min_mac: float = 0.95,
                          damping_limits: tuple[float, float] = (-0.05, 0.3)) -> list[StablePole]:
    """Flag each in-band pole as stable against the nearest pole of the previous order.

    Tolerances: relative frequency ``tol_frequency`` (1 %), damping within
    ``tol_damping`` relative (5 %) or ``tol_damping_abs`` absolute, whichever is
    looser (so that a 0.4 %-damped mode is not penalised by the ratio), and
    shape MAC >= ``min_mac``. Poles outside ``band_hz`` or with damping outside
    ``damping_limits`` are not listed.
    """
    out: list[StablePole] = []
    prev: PoleSet | None = None
    for ps in pole_sets:
        f = ps.frequency_hz
        z = ps.damping_ratio
        for i in range(f.size):
            if not (band_hz[0] <= f[i] <= band_hz[1] and damping_limits[0] <= z[i] <= damping_limits[1]):
                continue
            sf = sd = ss = False
            if prev is not None and prev.lambdas.size:
                fp = prev.frequency_hz
                j = int(np.argmin(np.abs(fp - f[i])))
                sf = abs(fp[j] - f[i]) <= tol_frequency * f[i]
                dz = abs(prev.damping_ratio[j] - z[i])
                sd = dz <= max(tol_damping * abs(z[i]), tol_damping_abs)
                ss = mac(prev.shapes[:, j], ps.shapes[:, i]) >= min_mac
            out.append(StablePole(ps.order, i, float(f[i]), float(z[i]), sf, sd, ss))
        prev = ps
    return out


@dataclass(frozen=True, eq=False)
class Cluster:
    """Stable poles of one physical mode gathered over the orders.

    Attributes
    ----------
    frequency_hz, damping_ratio : float
        Median over the members.
    frequency_spread_hz, damping_spread : float
        Robust standard deviations (1.4826 MAD) over the members.
    members : list[(PoleSet, int)]
        The member poles (pole set and index).
    n_orders : int
        Number of distinct orders with a member.
    shape : ndarray complex
        Shape of the member nearest to the median.
    emac, msv : float
        Median EMAC and MSV of the members.
    lam : complex
        Eigenvalue of the representative member.
    """

    frequency_hz: float
    damping_ratio: float
    frequency_spread_hz: float
    damping_spread: float
    members: list = field(repr=False)
    n_orders: int
    shape: np.ndarray
    emac: float
    msv: float
    lam: complex


def _mad(x):
    x = np.asarray(x, float)
    if x.size < 2:
        return 0.0
    return float(1.4826 * np.median(np.abs(x - np.median(x))))


def cluster_poles(pole_sets: Sequence[PoleSet], *, band_hz: tuple[float, float],
                  min_fraction: float = 0.4, tol_cluster: float = 0.02, min_emac: float = 0.3,
                  min_msv: float = 0.0, **stab_kwargs) -> list[Cluster]:
    """Automatic selection: cluster the stable poles and keep the persistent clusters.

    Steps
    -----
    1. :func:`stabilization_diagram` flags every pole; only poles stable in
       frequency, damping and shape with EMAC >= ``min_emac`` and MSV >=
       ``min_msv`` are kept (MPC is not used, see the module notes).
    2. The kept poles are sorted by frequency and split where two neighbours
       differ by more than ``tol_cluster`` (relative); a pole whose shape MAC
       with the cluster's running representative is below 0.8 starts a new
       cluster.
    3. A cluster is accepted when it has members at ``min_fraction`` of the
       orders; its frequency and damping are the member medians and their
       robust spread is reported.

    Returns
    -------
    list of Cluster, sorted by frequency.
    """
    if not pole_sets:
        return []
    diagram = stabilization_diagram(pole_sets, band_hz=band_hz, **stab_kwargs)
    by_order = {ps.order: ps for ps in pole_sets}
    kept = []
    for p in diagram:
        if not p.stable:
            continue
        ps = by_order[p.order]
        if ps.emac[p.index] < min_emac or ps.msv[p.index] < min_msv:
            continue
        kept.append(p)
    kept.sort(key=lambda p: p.frequency_hz)
    groups: list[list[StablePole]] = []
    for p in kept:
        if groups:
            g = groups[-1]
            ref = g[len(g) // 2]
            close = abs(p.frequency_hz - g[-1].frequency_hz) <= tol_cluster * p.frequency_hz
            same_shape = mac(by_order[ref.order].shapes[:, ref.index], by_order[p.order].shapes[:, p.index]) >= 0.8
            if close and same_shape:
                g.append(p)
                continue
        groups.append([p])
    n_orders_total = len(pole_sets)
    clusters = []
    for g in groups:
        orders = {p.order for p in g}
        if len(orders) < max(2, math.ceil(min_fraction * n_orders_total)):
            continue
        # one member per order (the one nearest to the group median)
        fmed = float(np.median([p.frequency_hz for p in g]))
        best: dict[int, StablePole] = {}
        for p in g:
            if p.order not in best or abs(p.frequency_hz - fmed) < abs(best[p.order].frequency_hz - fmed):
                best[p.order] = p
        members = list(best.values())
        f = np.array([p.frequency_hz for p in members])
        z = np.array([p.damping_ratio for p in members])
        fm, zm = float(np.median(f)), float(np.median(z))
        k = int(np.argmin(((f - fm) / fm) ** 2 + ((z - zm) / max(abs(zm), 1e-3)) ** 2))
        rep = members[k]
        ps = by_order[rep.order]
        clusters.append(Cluster(
            frequency_hz=fm, damping_ratio=zm, frequency_spread_hz=_mad(f), damping_spread=_mad(z),
            members=[(by_order[p.order], p.index) for p in members], n_orders=len(members),
            shape=ps.shapes[:, rep.index].copy(),
            emac=float(np.median([by_order[p.order].emac[p.index] for p in members])),
            msv=float(np.median([by_order[p.order].msv[p.index] for p in members])),
            lam=complex(ps.lambdas[rep.index]),
        ))
    return sorted(clusters, key=lambda c: c.frequency_hz)


def plot_stabilization(pole_sets: Sequence[PoleSet], path: str, *, band_hz: tuple[float, float],
                       modes: Sequence[object] = (), title: str = "Stabilization diagram") -> str:
    """Write a stabilization diagram PNG (model order against frequency) and return its path.

    ``modes``: the reported modes (objects or mappings with ``frequency_hz``
    and ``damping_ratio``, e.g. ``IdentificationResult.modes`` or clusters),
    drawn as vertical lines with their frequency and damping.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    def get(m, k):
        return m[k] if isinstance(m, dict) else getattr(m, k)

    diagram = stabilization_diagram(pole_sets, band_hz=band_hz)
    fig, ax = plt.subplots(figsize=(9, 5.5))
    groups = (
        ([p for p in diagram if not p.stable_frequency], "0.65", "x", "new / unstable pole"),
        ([p for p in diagram if p.stable_frequency and not p.stable], "tab:orange", "o", "stable frequency"),
        ([p for p in diagram if p.stable], "tab:green", "s", "stable frequency, damping and shape (MAC)"),
    )
    for pts, color, marker, label in groups:
        if pts:
            ax.scatter([p.frequency_hz for p in pts], [p.order for p in pts], s=16, c=color, marker=marker,
                       label=label)
    top = max((ps.order for ps in pole_sets), default=1)
    for i, m in enumerate(sorted(modes, key=lambda m: get(m, "frequency_hz"))):
        f, z = get(m, "frequency_hz"), get(m, "damping_ratio")
        ax.axvline(f, color="tab:blue", lw=1.2, alpha=0.7)
        ax.annotate(f"{f:.3f} Hz\n{100 * z:.2f} %", (f, top * (1.04 + 0.09 * (i % 2))), ha="center", va="bottom",
                    fontsize=8, color="tab:blue", annotation_clip=False)
    ax.set_xlim(*band_hz)
    ax.set_ylim(0, top * 1.25)
    ax.set_xlabel("frequency [Hz]")
    ax.set_ylabel("model order")
    ax.set_title(title)
    ax.grid(alpha=0.3)
    ax.legend(loc="lower right", fontsize=8, framealpha=0.9)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path

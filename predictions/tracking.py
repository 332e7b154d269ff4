"""Mode tracking over a parameter with left/right eigenvectors (thesis Section 3.6).

Between consecutive parameter values i and i+1 the orthogonality-check matrices

    S_{i,i+1} = Psi_i^H Phi_{i+1},   S-bar_{i,i+1} = Phi_i^H Psi_{i+1}     (eq. 3.149)

are near the identity for the right pairing of modes. The pairing is the optimal
one-to-one assignment maximising |S| (scipy's linear_sum_assignment, the modified
Jonker-Volgenant algorithm the thesis cites), with a large penalty on pairs whose
frequency changes by more than 20 % (eq. 3.151). The quality indices of each pair
are the row index n_r (diagonal term over the largest off-diagonal term of its row)
and the column index n_c (same over its column, eq. 3.150), taken as the smaller
of the S and S-bar values. Where the index of a monitored mode falls below
``min_index`` (mode veering) the step is halved automatically, down to
``min_step``, instead of using a fixed fine step everywhere.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable, Sequence

import numpy as np
from scipy.optimize import linear_sum_assignment

from .eigen import EigenSolution

__all__ = ["Tracking", "track_modes", "match_modes", "quality_indices"]

_PENALTY = 1e6


def _jump_penalty(fa: np.ndarray, fb: np.ndarray, max_jump: float, floor_hz: float) -> np.ndarray:
    ref = np.maximum(np.abs(fa)[:, None], floor_hz)
    rel = np.abs(fa[:, None] - fb[None, :]) / ref
    return np.where(rel > max_jump, _PENALTY, 0.0)


def quality_indices(S: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Row and column indices n_r, n_c of an (already paired) check matrix (eq. 3.150)."""
    A = np.abs(S)
    d = np.diag(A).copy()
    off = A.copy()
    np.fill_diagonal(off, 0.0)
    tiny = 1e-300
    n_r = d / np.maximum(off.max(axis=1), tiny)
    n_c = d / np.maximum(off.max(axis=0), tiny)
    return n_r, n_c


def match_modes(a: EigenSolution, b: EigenSolution, max_jump: float = 0.2, floor_hz: float = 0.05):
    """Pair the modes of ``b`` with those of ``a``: returns (perm, n_r, n_c).

    ``b``'s mode ``perm[k]`` continues ``a``'s mode ``k``.
    """
    S = a.left.conj().T @ b.right
    cost = -np.abs(S) + _jump_penalty(a.frequency_hz, b.frequency_hz, max_jump, floor_hz)
    rows, cols = linear_sum_assignment(cost)
    perm = np.empty(len(rows), dtype=int)
    perm[rows] = cols
    Sp = S[:, perm]
    Sbar = (a.right.conj().T @ b.left)[:, perm]
    nr1, nc1 = quality_indices(Sp)
    nr2, nc2 = quality_indices(Sbar)
    return perm, np.minimum(nr1, nr2), np.minimum(nc1, nc2)


def _reorder(sol: EigenSolution, perm: np.ndarray) -> EigenSolution:
    return EigenSolution(sol.eigenvalues[perm], sol.right[:, perm], sol.left[:, perm])


@dataclass(frozen=True)
class Tracking:
    """Modes followed over a parameter.

    params : (p,) evaluated parameter values, sorted (the grid plus refinement points)
    solutions : list of EigenSolution with columns in tracked order (column k = mode k everywhere)
    row_index, column_index : (p-1, m) n_r and n_c of each step
    refinements : number of points inserted by automatic step refinement
    on_grid : (p,) bool, True at points of the requested grid
    """

    params: np.ndarray
    solutions: list
    row_index: np.ndarray
    column_index: np.ndarray
    refinements: int
    on_grid: np.ndarray = field(repr=False, default=None)

    @property
    def eigenvalues(self) -> np.ndarray:
        return np.array([s.eigenvalues for s in self.solutions])


def track_modes(solve: Callable[[float], EigenSolution], grid: Sequence[float], *,
                monitor: Sequence[int] | None = None, min_index: float = 3.0,
                min_step: float | None = None, max_jump: float = 0.2, floor_hz: float = 0.05,
                max_points: int = 2000) -> Tracking:
    """Track every mode of ``solve(p)`` over ``grid``.

    Parameters
    ----------
    solve : parameter -> EigenSolution (modes in any order)
    grid : increasing parameter values
    monitor : mode indices (in the order of ``solve(grid[0])``) whose n_r/n_c trigger refinement;
        None monitors every mode
    min_index : refine a step where a monitored n_r or n_c is below this
    min_step : smallest step of the refinement (default: grid step / 64)
    """
    grid = np.asarray(grid, dtype=float)
    if grid.ndim != 1 or grid.size < 1:
        raise ValueError("grid must be a non-empty 1-D sequence")
    if grid.size > 1 and np.any(np.diff(grid) <= 0):
        raise ValueError("grid must be strictly increasing")
    if min_step is None:
        min_step = (float(np.min(np.diff(grid))) / 64.0) if grid.size > 1 else 0.0
    first = solve(float(grid[0]))
    params = [float(grid[0])]
    sols = [first]
    on_grid = [True]
    nr_all, nc_all = [], []
    refinements = 0
    mon = None if monitor is None else np.asarray(monitor, dtype=int)

    def advance(pa: float, sa: EigenSolution, pb: float, sb_raw: EigenSolution):
        nonlocal refinements
        perm, nr, nc = match_modes(sa, sb_raw, max_jump, floor_hz)
        check = (nr, nc) if mon is None else (nr[mon], nc[mon])
        bad = min(check[0].min(), check[1].min()) < min_index
        if bad and (pb - pa) / 2 >= min_step and len(params) < max_points:
            pm = 0.5 * (pa + pb)
            refinements += 1
            sm = advance(pa, sa, pm, solve(pm))
            return advance(pm, sm, pb, sb_raw)
        sb = _reorder(sb_raw, perm)
        params.append(pb)
        sols.append(sb)
        on_grid.append(False)
        nr_all.append(nr)
        nc_all.append(nc)
        return sb

    for pb in grid[1:]:
        advance(params[-1], sols[-1], float(pb), solve(float(pb)))
        on_grid[-1] = True
    m = first.eigenvalues.size
    return Tracking(np.array(params), sols,
                    np.array(nr_all).reshape(-1, m), np.array(nc_all).reshape(-1, m), refinements,
                    np.array(on_grid))

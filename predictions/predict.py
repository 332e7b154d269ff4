"""Whirl-flutter prediction over an airspeed range: tracked modes and V_crit (thesis Sections 3.4-3.6).

``predict(model, v_grid, omega)`` evaluates the state matrix on the grid, tracks
every mode (with automatic refinement where modes veer), picks the backward and
forward whirl modes (largest pylon share of the kinetic-energy norm, sign of the
phase Delta), and finds V_crit by root-finding (Brent) on the tracked real part
between the grid points where it changes sign, re-solving the eigenproblem at
each trial speed -- not the nearest grid point.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import brentq

from .eigen import EigenSolution, eigen
from .modes import aero_work_per_cycle, pylon_energy_fraction, pylon_shape, select_whirl_modes
from .tracking import match_modes, track_modes

__all__ = ["TrackedMode", "Prediction", "predict", "find_crossing"]


@dataclass(frozen=True)
class TrackedMode:
    """One whirl mode followed over airspeed (arrays on the requested grid)."""

    name: str                      # "backward" | "forward"
    v_m_s: np.ndarray
    eigenvalue: np.ndarray         # complex [1/s]
    frequency_hz: np.ndarray
    damping_ratio: np.ndarray
    real_part_1_s: np.ndarray
    phase_deg: np.ndarray
    amplitude_ratio: np.ndarray
    aero_work_J: np.ndarray
    aero_power_W: np.ndarray
    pylon_share: np.ndarray
    min_row_index: float
    min_column_index: float
    v_crit_m_s: float | None       # first stable -> unstable crossing, None if none in range
    index: int                     # column in the tracking

    def to_json(self) -> dict:
        def arr(x):
            return [None if not np.isfinite(v) else float(v) for v in np.asarray(x, dtype=float)]
        return {
            "name": self.name, "v_m_s": arr(self.v_m_s), "frequency_hz": arr(self.frequency_hz),
            "damping_ratio": arr(self.damping_ratio), "real_part_1_s": arr(self.real_part_1_s),
            "phase_deg": arr(self.phase_deg), "amplitude_ratio": arr(self.amplitude_ratio),
            "aero_work_J": arr(self.aero_work_J), "aero_power_W": arr(self.aero_power_W),
            "v_crit_m_s": self.v_crit_m_s,
            "tracking": {"min_row_index": _finite(self.min_row_index), "min_column_index": _finite(self.min_column_index)},
        }


def _finite(x):
    return float(x) if np.isfinite(x) else None


@dataclass(frozen=True)
class Prediction:
    model: str
    rotor_speed_rpm: float
    v_m_s: np.ndarray
    modes: tuple
    v_crit_m_s: float | None
    critical_mode: str | None
    refinements: int
    all_eigenvalues: np.ndarray = field(repr=False)     # (n_v, m) tracked, on the grid
    tracking_params: np.ndarray = field(repr=False)

    def mode(self, name: str) -> TrackedMode:
        for m in self.modes:
            if m.name == name:
                return m
        raise KeyError(name)

    def to_json(self) -> dict:
        return {"v_crit_m_s": self.v_crit_m_s, "critical_mode": self.critical_mode, "model": self.model,
                "rotor_speed_rpm": self.rotor_speed_rpm, "refinements": self.refinements,
                "modes": [m.to_json() for m in self.modes]}


def find_crossing(solve, v_a: float, sol_a: EigenSolution, k: int, v_b: float, xtol: float = 1e-4) -> float:
    """Speed in [v_a, v_b] where the real part of mode ``k`` (tracked from ``sol_a``) is zero (Brent)."""

    def sigma(v: float) -> float:
        if v == v_a:
            return float(sol_a.eigenvalues[k].real)
        perm, _, _ = match_modes(sol_a, solve(v))
        return float(solve(v).eigenvalues[perm[k]].real)

    return float(brentq(sigma, v_a, v_b, xtol=xtol))


def _prefetch_inflow(model, v_grid: np.ndarray, omega_rad_s: float) -> None:
    """Solve the BEMT for every speed of the sweep at once (vectorised across speeds,
    :class:`~.bemt.InflowFunction`), so that the per-speed state matrices only look the inflow up.
    Models without such an inflow function (or with the aerodynamics off) are left alone."""
    if not getattr(model, "aero_enabled", True):
        return
    prefetch = getattr(getattr(getattr(model, "core", model), "inflow_fn", None), "prefetch", None)
    if prefetch is not None:
        prefetch(v_grid, omega_rad_s)


def predict(model, v_grid, omega_rad_s: float, *, rpm: float | None = None) -> Prediction:
    """Predict the whirl modes of ``model`` over ``v_grid`` [m/s] at rotor speed ``omega_rad_s``."""
    v_grid = np.asarray(v_grid, dtype=float)
    _prefetch_inflow(model, v_grid, omega_rad_s)
    cache: dict[float, tuple] = {}

    def solve_full(v: float):
        key = round(float(v), 12)
        if key not in cache:
            ss = model.state_space(float(v), omega_rad_s)
            cache[key] = (ss, eigen(ss.A))
        return cache[key]

    def solve(v: float) -> EigenSolution:
        return solve_full(v)[1]

    ss0, sol0 = solve_full(float(v_grid[0]))
    n = ss0.n_dof
    backward, forward = select_whirl_modes(sol0, ss0.system.M, n, model.theta_index, model.psi_index,
                                           getattr(model, "pylon_indices", None))
    tr = track_modes(solve, v_grid, monitor=[int(backward), int(forward)])
    grid_idx = np.flatnonzero(tr.on_grid)
    pylon = (model.theta_index, model.psi_index)
    # pylon share of every mode, once per grid speed (both whirl modes read it)
    share_all = [pylon_energy_fraction(tr.solutions[i], solve_full(tr.params[i])[0].system.M, pylon) for i in grid_idx]
    modes = []
    for name, k in (("backward", int(backward)), ("forward", int(forward))):
        lam = np.array([tr.solutions[i].eigenvalues[k] for i in grid_idx])
        shapes = [pylon_shape(tr.solutions[i], k, n, model.theta_index, model.psi_index) for i in grid_idx]
        work = []
        for i, v in zip(grid_idx, v_grid):
            ss, _ = solve_full(tr.params[i])
            sol = tr.solutions[i]
            work.append(aero_work_per_cycle(sol.eigenvalues[k], sol.right[n:, k], ss.system,
                                            model.theta_index, model.psi_index))
        work = np.array(work)
        shares = np.array([share[k] for share in share_all])
        # V_crit: first stable -> unstable sign change of the tracked real part, then Brent
        sig = np.array([s.eigenvalues[k].real for s in tr.solutions])
        vcrit = None
        for i in range(len(sig) - 1):
            if sig[i] < 0 <= sig[i + 1]:
                vcrit = find_crossing(solve, tr.params[i], tr.solutions[i], k, tr.params[i + 1])
                break
        nr = tr.row_index[:, k].min() if tr.row_index.size else np.inf
        nc = tr.column_index[:, k].min() if tr.column_index.size else np.inf
        mag = np.abs(lam)
        modes.append(TrackedMode(
            name=name, v_m_s=v_grid.copy(), eigenvalue=lam, frequency_hz=lam.imag / (2 * np.pi),
            damping_ratio=-lam.real / np.where(mag > 0, mag, 1), real_part_1_s=lam.real,
            phase_deg=np.array([s.phase_deg for s in shapes]),
            amplitude_ratio=np.array([s.amplitude_ratio for s in shapes]),
            aero_work_J=work[:, 0], aero_power_W=work[:, 1], pylon_share=shares,
            min_row_index=float(nr), min_column_index=float(nc), v_crit_m_s=vcrit, index=k,
        ))
    crit = [(m.v_crit_m_s, m.name) for m in modes if m.v_crit_m_s is not None]
    v_crit, crit_mode = min(crit) if crit else (None, None)
    return Prediction(
        model=model.name, rotor_speed_rpm=float(rpm if rpm is not None else omega_rad_s * 60 / (2 * np.pi)),
        v_m_s=v_grid, modes=tuple(modes), v_crit_m_s=v_crit, critical_mode=crit_mode,
        refinements=tr.refinements, all_eigenvalues=np.array([tr.solutions[i].eigenvalues for i in grid_idx]),
        tracking_params=tr.params,
    )

"""Rayleigh-Ritz shape functions of the blade deformations (thesis Section 3.1.4, eq. 3.7-3.17).

Four fields, each a sum of shape functions times generalised coordinates, in the
undeformed rotating blade frame R_bn (eq. 3.14):

    h(r, t)       = sum_i phi_h,i(xi) q_h,i(t)    in-plane bending (x_bn),   phi ~ xi^(i+1)  (eq. 3.10)
    w(r, t)       = sum_i phi_w,i(xi) q_w,i(t)    traction (y_bn),           phi ~ xi^i      (eq. 3.11)
    v(r, t)       = sum_i phi_v,i(xi) q_v,i(t)    out-of-plane bending (z_bn), phi ~ xi^(i+1) (eq. 3.12)
    theta_t(r, t) = sum_i phi_t,i(xi) q_t,i(t)    torsion (about y_bn),      phi ~ xi^i      (eq. 3.13)

with xi = (r - r0) / (R - r0) and i = 1..N_field. The bending functions start at
xi^2 (zero deflection and slope at the clamp, eq. 3.7-3.8), traction and torsion
at xi^1 (zero displacement / angle at the clamp).

Basis (a numerical decision, no physics): the Rayleigh-Ritz solution depends only
on the *space* spanned by the shape functions, not on the basis chosen in it. The
thesis's monomials xi^p, ..., xi^(p+N-1) make Hilbert-like Gram matrices (condition
number ~1e7 for N = 6, ~1e10 for N = 8), which costs digits in the eigenvalues. The
default basis here spans exactly the same space with

    phi_k(xi) = xi^p P_k^(0, 2p)(2 xi - 1),  k = 0..N-1,

Jacobi polynomials orthogonal for the weight xi^(2p) on [0, 1], so that
int_0^1 phi_k phi_l dxi is diagonal (a uniform blade has a diagonal mass matrix).
phi_k(1) = 1 at the tip, like the monomials. ``basis="monomial"`` gives the
thesis's functions; tests check both give the same frequencies.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.special import eval_jacobi

__all__ = ["FIELDS", "ShapeFunctions", "FieldValues", "gauss_legendre", "tail_integral_matrix"]

#: field name -> (lowest power p of xi, key in rig.model.shape_functions)
FIELDS = {
    "h": (2, "in_plane_h"),
    "w": (1, "traction_w"),
    "v": (2, "out_of_plane_v"),
    "t": (1, "torsion_t"),
}


def gauss_legendre(r0: float, R: float, n: int) -> tuple[np.ndarray, np.ndarray]:
    """Gauss-Legendre nodes [m] and weights [m] on [r0, R] (same as ``geometry.gauss_stations``)."""
    if not (n >= 1 and R > r0):
        raise ValueError(f"gauss_legendre needs n >= 1 and R > r0; got n={n}, [{r0}, {R}]")
    x, w = np.polynomial.legendre.leggauss(int(n))
    half = 0.5 * (R - r0)
    return r0 + half * (x + 1.0), w * half


def tail_integral_matrix(n: int) -> np.ndarray:
    """Matrix S (n, n) with  int_{s_i}^{1} f(x) dx = sum_j S_ij f(s_j)  on the n Gauss-Legendre nodes s.

    f is represented by its Legendre interpolant through the nodes (coefficients by the
    discrete orthogonality of Gauss quadrature), integrated exactly: exact for
    polynomials of degree < n, spectrally accurate for smooth f. Used for the
    centrifugal tension int_r^R rho S x dx of the prestress matrix (eq. 3.70).
    """
    s, w = np.polynomial.legendre.leggauss(int(n))
    V = np.polynomial.legendre.legvander(s, n)            # (n, n+1): P_0..P_n at the nodes
    k = np.arange(n)
    C = (2 * k[:, None] + 1) / 2.0 * (V[:, :n].T * w[None, :])   # c_k = (2k+1)/2 sum_j w_j P_k(s_j) f_j
    # int_s^1 P_0 = 1 - s;  int_s^1 P_k = -(P_{k+1}(s) - P_{k-1}(s)) / (2k+1) for k >= 1
    I = np.empty((n, n))
    I[:, 0] = 1.0 - s
    for kk in range(1, n):
        I[:, kk] = -(V[:, kk + 1] - V[:, kk - 1]) / (2 * kk + 1)
    return I @ C


@dataclass(frozen=True)
class FieldValues:
    """One field's shape functions at stations: value, d/dr, d2/dr2, each (n_stations, N_field)."""

    phi: np.ndarray
    d1: np.ndarray
    d2: np.ndarray


def _power(xi: np.ndarray, p: int) -> np.ndarray:
    """xi^p with xi^0 = 1 and a zero (not inf) where p < 0 (its coefficient vanishes there)."""
    if p < 0:
        return np.zeros_like(xi)
    return xi**p


@dataclass(frozen=True)
class ShapeFunctions:
    """Counts and basis of the Rayleigh-Ritz shape functions of one blade.

    Parameters
    ----------
    n_h, n_w, n_v, n_t : N_h, N_w, N_v, N_t (eq. 3.10-3.13), each >= 0
    r0, R : blade root (clamp) and tip radius from the propeller centre [m]
    basis : "jacobi" (default, well conditioned, see module notes) or "monomial" (the thesis's xi^i)

    The per-blade coordinate vector is (q_h, q_w, q_v, q_t): q_n of eq. 3.14 followed by t_n.
    """

    n_h: int
    n_w: int
    n_v: int
    n_t: int
    r0: float
    R: float
    basis: str = "jacobi"

    def __post_init__(self):
        for name in ("n_h", "n_w", "n_v", "n_t"):
            v = getattr(self, name)
            if int(v) != v or v < 0:
                raise ValueError(f"shape-function count {name} must be a whole number >= 0, got {v!r}")
        if not self.R > self.r0:
            raise ValueError(f"blade tip radius R ({self.R}) must exceed the root radius r0 ({self.r0})")
        if self.basis not in ("jacobi", "monomial"):
            raise ValueError(f"basis must be 'jacobi' or 'monomial', got {self.basis!r}")

    @classmethod
    def from_rig(cls, rig, basis: str = "jacobi") -> "ShapeFunctions":
        sf = rig.model.shape_functions
        return cls(int(sf.in_plane_h), int(sf.traction_w), int(sf.out_of_plane_v), int(sf.torsion_t),
                   float(rig.propeller.hub_radius_m), float(rig.propeller.radius_m), basis)

    # -- bookkeeping ------------------------------------------------------------------
    @property
    def counts(self) -> dict:
        return {"h": self.n_h, "w": self.n_w, "v": self.n_v, "t": self.n_t}

    @property
    def n_q(self) -> int:
        """Bending + traction coordinates per blade (q_n of eq. 3.14)."""
        return self.n_h + self.n_w + self.n_v

    @property
    def n_per_blade(self) -> int:
        return self.n_q + self.n_t

    @property
    def length_m(self) -> float:
        return self.R - self.r0

    def slices(self) -> dict:
        """Index ranges of each field in the per-blade coordinate vector."""
        out, i = {}, 0
        for f in ("h", "w", "v", "t"):
            n = self.counts[f]
            out[f] = slice(i, i + n)
            i += n
        return out

    def names(self) -> list[str]:
        """Coordinate names per blade, e.g. 'h1' .. 'h6', 'w1', ..."""
        return [f"{f}{i + 1}" for f in ("h", "w", "v", "t") for i in range(self.counts[f])]

    # -- evaluation -------------------------------------------------------------------
    def field(self, name: str, r_m) -> FieldValues:
        """Shape functions of field ``name`` ('h', 'w', 'v', 't') and their r-derivatives at ``r_m``."""
        p, _ = FIELDS[name]
        n = self.counts[name]
        r = np.atleast_1d(np.asarray(r_m, dtype=float))
        L = self.length_m
        xi = (r - self.r0) / L
        if n == 0:
            z = np.zeros((r.size, 0))
            return FieldValues(z, z, z)
        X = xi[:, None]
        if self.basis == "monomial":
            e = p + np.arange(n)[None, :]
            phi = X**e
            d1 = e * np.where(e >= 1, X ** np.maximum(e - 1, 0), 0.0)
            d2 = e * (e - 1) * np.where(e >= 2, X ** np.maximum(e - 2, 0), 0.0)
        else:
            k = np.arange(n)[None, :]
            x = 2.0 * X - 1.0
            a, b = 0.0, 2.0 * p
            J0 = eval_jacobi(k, a, b, x)
            # d/dx P_k^(a,b) = (k+a+b+1)/2 P_{k-1}^(a+1,b+1); d/dxi = 2 d/dx
            c1 = (k + a + b + 1.0)
            J1 = np.where(k >= 1, c1 * eval_jacobi(np.maximum(k - 1, 0), a + 1, b + 1, x), 0.0)
            c2 = (k + a + b + 1.0) * (k + a + b + 2.0)
            J2 = np.where(k >= 2, c2 * eval_jacobi(np.maximum(k - 2, 0), a + 2, b + 2, x), 0.0)
            xp, xp1, xp2 = _power(X, p), _power(X, p - 1), _power(X, p - 2)
            phi = xp * J0
            d1 = p * xp1 * J0 + xp * J1
            d2 = p * (p - 1) * xp2 * J0 + 2 * p * xp1 * J1 + xp * J2
        return FieldValues(phi, d1 / L, d2 / L**2)

    def at(self, r_m) -> dict:
        """All four fields at ``r_m``: {'h': FieldValues, 'w': ..., 'v': ..., 't': ...}."""
        return {f: self.field(f, r_m) for f in ("h", "w", "v", "t")}

    def displacement_matrices(self, r_m) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Phi (n, 3, n_q), d_r Phi (n, 3, n_q) and Phi_t (n, n_t) of eq. 3.14-3.15 at ``r_m``.

        Rows of Phi are the blade-frame components (x: h, y: w, z: v) of u_n = Phi q_n.
        """
        fv = self.at(r_m)
        n = np.atleast_1d(r_m).size
        Phi = np.zeros((n, 3, self.n_q))
        dPhi = np.zeros((n, 3, self.n_q))
        sl = self.slices()
        for row, f in ((0, "h"), (1, "w"), (2, "v")):
            Phi[:, row, sl[f]] = fv[f].phi
            dPhi[:, row, sl[f]] = fv[f].d1
        return Phi, dPhi, fv["t"].phi

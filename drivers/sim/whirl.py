"""Pylon whirl dynamics of the digital twin, from the prediction model's state matrix.

The model gives x' = A(V, Omega) x with x = [y'; y] (velocities first, eq. 3.116-3.117
as written in predictions/eigen.py) and the pylon pitch and yaw at
``theta_index``/``psi_index`` of y. The twin adds generalised moments u on the
pitch and yaw coordinates (turbulence, taps):

    x' = A x + B u,    B = [M^-1 e_theta, M^-1 e_psi ; 0]

Integration is exact for a piecewise-constant input (zero-order hold), not Euler:

    x_{k+1} = Phi x_k + Gamma u_k,   [[Phi, Gamma], [0, I]] = expm([[A, B], [0, 0]] dt)

The tunnel speed and rotor speed change slowly, so A is evaluated on a grid of
(V, rpm) nodes (built lazily, cached); each node's discrete matrices come from one
matrix exponential and are interpolated bilinearly in between; the result is cached
per quantised operating point (0.02 m/s, 2 rpm).
Below ``aero_min_rpm`` a grid node uses the structural matrices only (no
quasi-steady aerodynamics of a barely turning propeller); a node where the model
raises falls back the same way.

Amplitude limit (optional): a run above V_crit grows exponentially as the model
says. ``amplitude_limit_rad`` a_lim adds an amplitude-dependent decay of the whole
state, rate(a) = ``limit_rate_1_s`` x ((a - 0.5) / 0.5)^2 for a = max(|theta|, |psi|) /
a_lim above 0.5 and none below: the dynamics stay exactly linear up to half the
limit, and a mode growing at sigma [1/s] settles near a = 0.5 + 0.5 sqrt(sigma / rate),
so a simulated flutter run stays finite and below a_lim.
"""

from __future__ import annotations

import math
from collections import OrderedDict
from dataclasses import dataclass

import numpy as np

from ...base.errors import ModelError

__all__ = ["WhirlDynamics", "OperatingPointMatrices", "CachedModel", "expm"]


@dataclass(frozen=True)
class OperatingPointMatrices:
    """Continuous A (2n x 2n), input B (2n x 2), discrete H = [[Phi, Gamma], [C_A, C_B]]."""

    A: np.ndarray
    B: np.ndarray
    H: np.ndarray


_PADE6 = (1.0, 1.0 / 2, 5.0 / 44, 1.0 / 66, 1.0 / 792, 1.0 / 15840, 1.0 / 665280)


def expm(M: np.ndarray) -> np.ndarray:
    """Matrix exponential by scaling and squaring with the [6/6] Pade approximant.

    numpy only: scipy.linalg's LAPACK threads stall for milliseconds per call on a busy
    machine, and the twin computes one exponential per grid node. With ||M / 2^s||_1 <= 0.5
    the Pade truncation error is below 1e-16 relative (Higham 2005, Table 2.1).
    """
    M = np.asarray(M, float)
    norm = np.max(np.sum(np.abs(M), axis=0)) if M.size else 0.0
    s = max(0, int(math.ceil(math.log2(norm / 0.5)))) if norm > 0.5 else 0
    X = M / (2.0**s)
    n = M.shape[0]
    P = np.eye(n)
    N = np.eye(n) * _PADE6[0]
    D = np.eye(n) * _PADE6[0]
    for k in range(1, 7):
        P = P @ X
        N = N + _PADE6[k] * P
        D = D + ((-1) ** k) * _PADE6[k] * P
    R = np.linalg.solve(D, N)
    for _ in range(s):
        R = R @ R
    return R


class CachedModel:
    """Memoises ``state_space(v, omega, aero)`` of a whirl model, so that many twins of one rig
    (a test suite, repeated rehearsals) evaluate each grid node once. Holds the cache itself."""

    def __init__(self, model):
        self.model = model
        self._cache: dict = {}
        for name in ("n_dof", "theta_index", "psi_index", "name", "dof_names", "output_matrix", "tap_vectors"):
            if hasattr(model, name):
                setattr(self, name, getattr(model, name))

    def state_space(self, v_m_s: float, omega_rad_s: float, aero: bool = True):
        key = (float(v_m_s), float(omega_rad_s), bool(aero))
        got = self._cache.get(key)
        if got is None:
            try:
                got = self.model.state_space(v_m_s, omega_rad_s, aero=aero)
            except TypeError:
                if not aero:
                    raise
                got = self.model.state_space(v_m_s, omega_rad_s)
            self._cache[key] = got
        return got


class WhirlDynamics:
    """State of the pylon (and blades, if the model has them) stepped at ``dt``.

    Parameters
    ----------
    model : object with ``state_space(v_m_s, omega_rad_s[, aero=False])`` returning
        ``A``, ``n_dof``, ``theta_index``, ``psi_index`` and optionally ``system.M``
    dt : physics step [s]
    grid_speed_step_m_s, grid_rpm_step : grid of the state matrices
    aero_min_rpm : below this a node has no aerodynamics
    amplitude_limit_rad : soft amplitude limit (None: linear, unbounded)
    limit_rate_1_s : decay rate of the limiter at a = a_lim [1/s]
    """

    V_QUANTUM = 0.02
    RPM_QUANTUM = 2.0

    def __init__(self, model, dt: float, grid_speed_step_m_s: float = 0.5, grid_rpm_step: float = 100.0,
                 aero_min_rpm: float = 300.0, amplitude_limit_rad: float | None = 0.05, limit_rate_1_s: float = 5.0):
        self.model = model
        self.dt = float(dt)
        self.dv = float(grid_speed_step_m_s)
        self.drpm = float(grid_rpm_step)
        self.aero_min_rpm = float(aero_min_rpm)
        self.a_lim = None if amplitude_limit_rad is None else float(amplitude_limit_rad)
        self.limit_rate = float(limit_rate_1_s)
        ss = self._state_space(0.0, 0.0, aero=False)
        self.n = int(ss.n_dof)
        self.ti = int(ss.theta_index)
        self.pi = int(ss.psi_index)
        self._n2 = 2 * self.n
        self._ith = self.n + self.ti
        self._ips = self.n + self.pi
        self._nodes: dict = {}
        self._disc: OrderedDict = OrderedDict()
        self._node_H: dict = {}
        self._gust_nodes: dict = {}
        self._gust_cache: dict = {}
        self._blocks: dict = {}
        self._key = None
        self._H = None
        self._z = np.zeros(2 * self.n + 2)
        self.x = self._z[: 2 * self.n]          # the state, a view into the step buffer
        self.node_fallbacks = 0
        self.forcing_is_moment = hasattr(ss, "system") and getattr(ss.system, "M", None) is not None
        # outputs: theta'', psi'' and the tip body's translations u_z0'', u_y0'' (zero for a pivoting pylon)
        om = getattr(model, "output_matrix", None)
        if om is not None:
            self.outputs = np.asarray(om(), float)
        else:
            self.outputs = np.zeros((4, self.n))
            self.outputs[0, self.ti] = self.outputs[1, self.pi] = 1.0
        self.n_out = 4
        # inputs: generalised forces of a unit moment about the pivot in pitch and yaw, applied as a lateral
        # force at the tap point (the model's tap_vectors); a pivoting pylon: e_theta, e_psi
        tv = getattr(model, "tap_vectors", None)
        if tv is not None:
            self.inputs = np.asarray(tv(), float)
        else:
            self.inputs = np.zeros((self.n, 2))
            self.inputs[self.ti, 0] = self.inputs[self.pi, 1] = 1.0

    # -- model access --------------------------------------------------------------------------------
    def _state_space(self, v: float, omega: float, aero: bool = True):
        try:
            if aero:
                return self.model.state_space(v, omega)
            return self.model.state_space(v, omega, aero=False)
        except TypeError:
            # a model without the aero switch
            return self.model.state_space(v, omega)

    def _node(self, iv: int, ir: int):
        key = (iv, ir)
        got = self._nodes.get(key)
        if got is not None:
            return got
        v, rpm = iv * self.dv, ir * self.drpm
        omega = rpm * 2.0 * np.pi / 60.0
        use_aero = rpm >= self.aero_min_rpm
        try:
            ss = self._state_space(v, omega, aero=use_aero)
            A = np.asarray(ss.A, float)
            if not np.all(np.isfinite(A)):
                raise ModelError(f"state matrix at V={v} m/s, {rpm} rpm is not finite")
        except (ModelError, ArithmeticError, ValueError, np.linalg.LinAlgError):
            if not use_aero:
                raise
            self.node_fallbacks += 1
            ss = self._state_space(v, omega, aero=False)
            A = np.asarray(ss.A, float)
        n = self.n
        B = np.zeros((2 * n, 2))
        M = getattr(getattr(ss, "system", None), "M", None)
        if M is not None:
            Minv = np.linalg.inv(np.asarray(M, float))
            B[:n] = Minv @ self.inputs
        else:
            B[self.ti, 0] = 1.0
            B[self.pi, 1] = 1.0
        # gust: an inflow angle acts like a pylon angle of the same size on the aerodynamics,
        # moment = -Ka alpha (Ka on the left-hand side, eq. 3.87); without Ka, an estimate
        sysm = getattr(ss, "system", None)
        Ka = getattr(sysm, "Ka", None)
        if Ka is not None and use_aero:
            Ka = np.asarray(Ka, float)
            G = -Ka[np.ix_([self.ti, self.pi], [self.ti, self.pi])]
        else:
            G = np.zeros((2, 2))
        self._nodes[key] = got = (A, B)
        self._gust_nodes[key] = G
        return got

    def matrices(self, v_m_s: float, rpm: float) -> tuple[np.ndarray, np.ndarray]:
        """A and B at (V, rpm), bilinear between grid nodes."""
        fv = max(v_m_s, 0.0) / self.dv
        fr = max(rpm, 0.0) / self.drpm
        iv, ir = int(fv), int(fr)
        wv, wr = fv - iv, fr - ir
        A = np.zeros((2 * self.n, 2 * self.n))
        B = np.zeros((2 * self.n, 2))
        for di, a in ((0, 1.0 - wv), (1, wv)):
            if a == 0.0:
                continue
            for dj, b in ((0, 1.0 - wr), (1, wr)):
                if b == 0.0:
                    continue
                An, Bn = self._node(iv + di, ir + dj)
                A += a * b * An
                B += a * b * Bn
        return A, B

    def _node_discrete(self, iv: int, ir: int) -> np.ndarray:
        """H = [[Phi, Gamma], [C_A, C_B]] at a grid node (one matrix exponential per node)."""
        key = (iv, ir)
        got = self._node_H.get(key)
        if got is not None:
            return got
        A, B = self._node(iv, ir)
        n2 = 2 * self.n
        aug = np.zeros((n2 + 2, n2 + 2))
        aug[:n2, :n2] = A * self.dt
        aug[:n2, n2:] = B * self.dt
        E = expm(aug)
        H = np.zeros((n2 + self.n_out, n2 + 2))
        H[:n2, :] = E[:n2, :]
        # outputs (theta'', psi'', u_z0'', u_y0'') at the start of the step: O (A x + B u)[:n]
        H[n2:, :n2] = self.outputs @ A[: self.n]
        H[n2:, n2:] = self.outputs @ B[: self.n]
        self._node_H[key] = H
        return H

    def discrete(self, v_m_s: float, rpm: float) -> OperatingPointMatrices:
        """ZOH matrices at (V, rpm): the nodes' exact discrete matrices, bilinear in between.

        Interpolating Phi = expm(A dt) instead of A differs from expm of the
        interpolated A by O(dt^2 |dA|^2) per step (dA: change of A between nodes),
        about 1e-7 for the rig against a modal decay of ~1e-4 per step.
        """
        fv = max(v_m_s, 0.0) / self.dv
        fr = max(rpm, 0.0) / self.drpm
        iv, ir = int(fv), int(fr)
        wv, wr = fv - iv, fr - ir
        H = None
        for di, a in ((0, 1.0 - wv), (1, wv)):
            if a == 0.0:
                continue
            for dj, b in ((0, 1.0 - wr), (1, wr)):
                if b == 0.0:
                    continue
                Hn = self._node_discrete(iv + di, ir + dj)
                H = a * b * Hn if H is None else H + a * b * Hn
        A, B = self.matrices(v_m_s, rpm)
        return OperatingPointMatrices(A, B, H)

    def gust_matrix(self) -> np.ndarray:
        """Moments on (pitch, yaw) [N.m] per gust angle (w'/V, v'/V) [rad] at the current operating
        point: minus the pitch-yaw block of the aerodynamic stiffness, bilinear between nodes."""
        got = self._gust_cache.get(self._key)
        if got is not None:
            return got
        v, rpm = self._key[0] * self.V_QUANTUM, self._key[1] * self.RPM_QUANTUM
        fv, fr = max(v, 0.0) / self.dv, max(rpm, 0.0) / self.drpm
        iv, ir = int(fv), int(fr)
        wv, wr = fv - iv, fr - ir
        G = np.zeros((2, 2))
        for di, a in ((0, 1.0 - wv), (1, wv)):
            for dj, b in ((0, 1.0 - wr), (1, wr)):
                if a * b:
                    self._node(iv + di, ir + dj)
                    G += a * b * self._gust_nodes[(iv + di, ir + dj)]
        if len(self._gust_cache) > 4096:
            self._gust_cache.clear()
        self._gust_cache[self._key] = G
        return G

    def set_operating_point(self, v_m_s: float, rpm: float) -> None:
        key = (round(v_m_s / self.V_QUANTUM), round(rpm / self.RPM_QUANTUM))
        if key != self._key:
            self._key = key
            got = self._disc.get(key)
            if got is None:
                got = self.discrete(key[0] * self.V_QUANTUM, key[1] * self.RPM_QUANTUM).H
                self._disc[key] = got
                if len(self._disc) > 4096:
                    self._disc.popitem(last=False)
            self._H = got

    # -- stepping ------------------------------------------------------------------------------------
    def step(self, u_theta: float, u_psi: float) -> tuple[float, float]:
        """One step with the input held; returns theta'', psi'' [rad/s2] at the step's start."""
        z = self._z
        n2 = self._n2
        z[n2] = u_theta
        z[n2 + 1] = u_psi
        out = self._H.dot(z)
        self.last_translation = out[n2 + 2:n2 + 4]
        z[:n2] = out[:n2]
        if self.a_lim is not None:
            th, ps = out[self._ith], out[self._ips]
            a = (th if th > 0 else -th)
            b = (ps if ps > 0 else -ps)
            a = (a if a > b else b) / self.a_lim
            if a > 0.5:
                z[:n2] *= math.exp(-self.limit_rate * (2.0 * a - 1.0) ** 2 * self.dt)
        return out[n2], out[n2 + 1]

    def _block_matrix(self, N: int) -> np.ndarray:
        """[[O, T], [Phi^N, R]] for N steps at the current operating point (cached).

        With u_j held over step j: acc_k = C_A Phi^k x_0 + sum_{j<k} C_A Phi^(k-1-j) Gamma u_j + C_B u_k
        and x_N = Phi^N x_0 + sum_j Phi^(N-1-j) Gamma u_j, exactly the N single steps (4 outputs per step).
        """
        cache = self._blocks.get(self._key)
        if cache is None:
            cache = self._blocks[self._key] = {}
            if len(self._blocks) > 1024:
                self._blocks.pop(next(iter(self._blocks)))
        M = cache.get(N)
        if M is not None:
            return M
        H, n2 = self._H, self._n2
        Phi, Gam, CA, CB = H[:n2, :n2], H[:n2, n2:], H[n2:, :n2], H[n2:, n2:]
        no = self.n_out
        M = np.zeros((no * N + n2, n2 + 2 * N))
        P = np.eye(n2)                       # Phi^k
        markov = [CB]
        for k in range(N):
            M[no * k:no * k + no, :n2] = CA @ P
            if k < N - 1:
                markov.append(CA @ P @ Gam)
            P = Phi @ P
        for k in range(N):
            for j in range(k + 1):
                M[no * k:no * k + no, n2 + 2 * j:n2 + 2 * j + 2] = markov[k - j]
        M[no * N:, :n2] = P
        Q = Gam
        for j in range(N - 1, -1, -1):
            M[no * N:, n2 + 2 * j:n2 + 2 * j + 2] = Q
            Q = Phi @ Q
        cache[N] = M
        return M

    def run_block(self, u: np.ndarray) -> np.ndarray:
        """N steps with the inputs u (N, 2) [N.m] held over each step; returns theta'', psi''
        (N, 2) [rad/s2] at the steps' starts. The soft amplitude limit acts once per block."""
        return self.run_block_outputs(u)[:, :2]

    #: state size from which a block is stepped (N products H z, n2^2 each) instead of through its block matrix
    #: (built with N products of n2 x n2 matrices, cached per operating point): the rpm's noise moves the operating
    #: point nearly every block, so a block matrix is mostly used once, and for the flexible-blade twin (n2 = 194)
    #: building it cost 14 ms a block, several times the steps it replaces. The two agree to ~1e-12 (rounding);
    #: the pylon-only twins (n2 = 4, the beam's 68) keep the block matrix and their results bit for bit
    DIRECT_STEP_MIN_STATES = 128

    def _stepped_block(self, u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The N steps of :meth:`_block_matrix` one by one: outputs (N, n_out) and x_N."""
        H, n2 = self._H, self._n2
        z = np.empty(n2 + 2)
        z[:n2] = self.x
        out = np.empty((u.shape[0], self.n_out))
        for k in range(u.shape[0]):
            z[n2:] = u[k]
            r = H.dot(z)
            out[k] = r[n2:]
            z[:n2] = r[:n2]
        return out, z[:n2]

    def run_block_outputs(self, u: np.ndarray) -> np.ndarray:
        """As :meth:`run_block`, with the tip body's translations: theta'', psi'' [rad/s2], u_z0'', u_y0''
        [m/s2] (N, 4)."""
        N = int(u.shape[0])
        no = self.n_out
        if self._n2 >= self.DIRECT_STEP_MIN_STATES:
            acc, self.x[:] = self._stepped_block(u)
        else:
            out = self._block_matrix(N).dot(np.concatenate([self.x, u.reshape(-1)]))
            acc = out[: no * N].reshape(N, no)
            self.x[:] = out[no * N:]
        if self.a_lim is not None:
            a = max(abs(self.x[self._ith]), abs(self.x[self._ips])) / self.a_lim
            if a > 0.5:
                self.x *= math.exp(-self.limit_rate * (2.0 * a - 1.0) ** 2 * self.dt * N)
        return acc

    def impulse(self, pitch: float = 0.0, yaw: float = 0.0, duration_s: float = 0.0) -> None:
        """A tap: angular impulse on pitch and yaw [N.m.s] (or a velocity step [rad/s] when the
        model gives no mass matrix): y' += M^-1 [e_theta e_psi] [pitch, yaw].

        ``duration_s`` > 0: the impulse is a half-sine contact of that length (a real tap), taken to have
        happened over the last ``duration_s``: the state jumps to what the contact leaves at its end
        (``predictions.taps.contact_state``, exact for the linear system; the 10 ms shift of the timing does
        not matter), so the window after a tap starts on a free decay.
        """
        A, B = self._nodes.get((0, 0)) or self._node(0, 0)
        dx = np.zeros(2 * self.n)
        dx[: self.n] = B[: self.n] @ np.array([pitch, yaw], float)
        if duration_s > 0.0:
            from ...predictions.taps import contact_state

            if self._key is not None:
                A = self.matrices(self._key[0] * self.V_QUANTUM, self._key[1] * self.RPM_QUANTUM)[0]
            dx = contact_state(A, dx, duration_s)
        self.x += dx

    def eigenvalues(self, v_m_s: float, rpm: float) -> np.ndarray:
        """Eigenvalues of the interpolated A at (V, rpm) [1/s] (the twin's truth)."""
        return np.linalg.eigvals(self.matrices(v_m_s, rpm)[0])

    @property
    def theta(self) -> float:
        return float(self.x[self.n + self.ti])

    @property
    def psi(self) -> float:
        return float(self.x[self.n + self.pi])

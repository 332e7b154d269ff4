"""The digital twin: exact whirl integration, determinism, the sim truth, the amplitude limit."""

from __future__ import annotations

import math

import numpy as np
import pytest
import scipy.linalg as sla

from whirlrig.drivers.sim.motor import MotorConstants, propeller_torque_Nm, steady_duty_percent
from whirlrig.drivers.sim.standin import StandInWhirlModel, standin_from_rig
from whirlrig.drivers.sim.whirl import WhirlDynamics

OMEGA = 2000.0 * math.pi / 30.0


def test_zoh_block_and_single_steps_match_the_exact_solution():
    model = StandInWhirlModel()
    dt = 0.002
    w = WhirlDynamics(model, dt, amplitude_limit_rad=None)
    w.set_operating_point(9.0, 2000.0)
    w.impulse(0.003, 0.0)
    x0 = w.x.copy()
    acc = np.concatenate([w.run_block(np.zeros((37, 2))) for _ in range(27)])   # 999 steps in blocks
    for _ in range(1):
        acc = np.concatenate([acc, np.array([w.step(0.0, 0.0)])])
    A = w.discrete(9.0, 2000.0).A
    t = np.arange(1000) * dt
    lam, V = np.linalg.eig(A)                          # x(t) = V exp(lam t) V^-1 x0
    c = np.linalg.solve(V, x0)
    xs = np.real((V @ (np.exp(np.outer(lam, t)) * c[:, None])).T)
    exact = (A @ xs.T).T[:, [0, 1]]
    assert np.allclose(acc, exact, rtol=1e-9, atol=1e-9 * np.abs(exact).max())
    assert np.allclose(w.x, sla.expm(A * 1000 * dt) @ x0, atol=1e-12)
    assert np.abs(acc).max() > 0.5                     # a real response was compared


def test_a_stepped_block_is_the_block_matrix_and_the_exact_solution():
    """Large models step a block one step at a time (WhirlDynamics.DIRECT_STEP_MIN_STATES): the same outputs and
    state as the block matrix, and the exact solution, here forced on the stand-in."""
    model = StandInWhirlModel()
    runs = []
    for min_states in (10**9, 0):                      # block matrix, then stepped
        w = WhirlDynamics(model, 0.002, amplitude_limit_rad=None)
        w.DIRECT_STEP_MIN_STATES = min_states
        w.set_operating_point(9.0, 2000.0)
        w.impulse(0.003, 0.001)
        x0 = w.x.copy()
        u = np.random.default_rng(3).normal(0.0, 1e-3, (27 * 37, 2))
        acc = np.concatenate([w.run_block_outputs(u[37 * k:37 * (k + 1)]) for k in range(27)])
        runs.append((acc, w.x.copy()))
    (acc_m, x_m), (acc_s, x_s) = runs
    assert np.abs(acc_m).max() > 0.5
    assert np.allclose(acc_s, acc_m, rtol=0, atol=1e-10 * np.abs(acc_m).max())
    assert np.allclose(x_s, x_m, rtol=0, atol=1e-10 * np.abs(x_m).max())
    # and both are the single steps (H z), as the exact-solution test above checks for the block matrix
    w = WhirlDynamics(model, 0.002, amplitude_limit_rad=None)
    w.set_operating_point(9.0, 2000.0)
    w.x[:] = x0
    single = np.array([w.step(*u[k])[:2] for k in range(u.shape[0])])
    assert np.allclose(single, acc_s[:, :2], rtol=0, atol=1e-12 * np.abs(acc_m).max())


def test_interpolated_matrices_between_grid_nodes():
    model = StandInWhirlModel()
    w = WhirlDynamics(model, 0.002)
    A_node = model.state_space(9.0, OMEGA).A
    A_int, _ = w.matrices(9.0, 2000.0)
    assert np.allclose(A_int, A_node)                # on a node
    ev_mid = np.linalg.eigvals(w.matrices(9.25, 2050.0)[0])
    ev_true = np.linalg.eigvals(model.state_space(9.25, 2050.0 * math.pi / 30).A)
    assert np.allclose(np.sort_complex(ev_mid), np.sort_complex(ev_true), rtol=1e-3)


def test_standin_flutters_at_11_4_m_s():
    from whirlrig.base.config import load_rig

    m = standin_from_rig(load_rig("flexible_pylon"))
    def zeta_b(v):
        ev = np.linalg.eigvals(m.state_space(v, OMEGA).A)
        ev = ev[ev.imag > 0]
        lo = ev[np.argmin(ev.imag)]
        return -lo.real / abs(lo)
    assert zeta_b(11.0) > 0 > zeta_b(11.8)


def test_runs_are_deterministic_with_a_seed(sim_rig):
    def run(seed):
        devs = sim_rig(seed=seed)
        devs.pwm.enable(True)
        devs.pwm.set_duty(40.0)
        devs.tunnel.set_speed(8.0)
        out = []
        for _ in range(100):
            devs.clock.sleep(0.02)
            out += [b.values for b in devs.poll() if getattr(b, "channel", "") == "accel"]
        return np.concatenate(out), devs.twin.rpm
    a, ra = run(3)
    b, rb = run(3)
    c, _ = run(4)
    assert np.array_equal(a, b) and ra == rb
    assert not np.array_equal(a, c)


def test_results_do_not_depend_on_the_tick(sim_rig):
    def run(dt):
        devs = sim_rig(seed=9)
        devs.pwm.enable(True)
        devs.pwm.set_duty(30.0)
        devs.clock.sleep(0.02)
        devs.pwm.poll()
        devs.pwm.set_duty(30.0)
        n = int(round(2.0 / dt))
        for _ in range(n):
            devs.clock.sleep(dt)
            devs.twin.pwm_fw.last_rx_ns = devs.clock.now_ns()   # keep the watchdog quiet
        return devs.twin.truth()
    a, b = run(0.004), run(0.05)
    assert a["theta_rad"] == pytest.approx(b["theta_rad"], rel=1e-9, abs=1e-15)
    assert a["rpm"] == pytest.approx(b["rpm"], rel=1e-12)


def test_sim_truth_differs_from_the_nominal_rig(sim_rig, rig_with, rig):
    """sim.stiffness_scale makes the twin's pylon softer than the rig file says (an unknown truth)."""
    nominal = sim_rig(seed=1, model=None)
    soft = sim_rig(rig_with(rig, sim={"stiffness_scale": 0.81}), seed=1, model=None)
    assert soft.twin.model_source == nominal.twin.model_source
    def omega_n(devs):                                   # structural natural frequency (node V=0, rpm=0)
        return np.max(np.abs(devs.twin.whirl.eigenvalues(0.0, 0.0)))
    assert omega_n(soft) / omega_n(nominal) == pytest.approx(0.9, rel=1e-9)    # sqrt(0.81)
    assert soft.twin.rig.pylon.stiffness_pitch_Nm_rad == rig.pylon.stiffness_pitch_Nm_rad  # nominal unchanged


def test_amplitude_limit_keeps_a_flutter_run_finite():
    model = StandInWhirlModel()
    for limit in (None, 0.05):
        w = WhirlDynamics(model, 0.002, amplitude_limit_rad=limit)
        w.set_operating_point(14.0, 2000.0)              # above V_crit = 11.4 m/s: growing
        w.impulse(0.003, 0.0)
        peak = 0.0
        for _ in range(200):                             # 200 s
            w.run_block(np.zeros((500, 2)))
            peak = max(peak, abs(w.theta), abs(w.psi))
        if limit is None:
            assert peak > 1.0                            # grows as the model says
        else:
            assert 0.02 < peak < 0.05


def test_motor_steady_state_matches_the_feed_forward_map():
    c = MotorConstants()
    assert propeller_torque_Nm(OMEGA, 0.0) == pytest.approx(0.193)          # Table D.2
    assert propeller_torque_Nm(OMEGA / 2, 0.0) == pytest.approx(0.193 / 4)  # ~ rpm^2
    d = steady_duty_percent(2000.0, 9.0, 24.0, c)
    assert 30.0 < d < 60.0
    from whirlrig.drivers.sim.motor import DcMotor
    m = DcMotor(c)
    for _ in range(5000):
        m.step(0.002, d / 100 * 24.0, 9.0)
    assert m.omega * 30 / math.pi == pytest.approx(2000.0, rel=2e-3)

"""Free-decay uncertainty when the decay is also forced (a tap on top of tunnel turbulence).

A tap response in the tunnel rides on the turbulence response of the same modes. The
white-noise std of the least-squares fit (Fisher information with the residual floor) is
then many times too small; :func:`whirlrig.analysis.uncertainty.forced_decay_std` tests the
residual for the forced part and gives the sandwich std with the fitted forced levels, and
:func:`whirlrig.analysis.identify.identify` reports the larger of the two when the residual
is coloured. Checked here:

* the function alone, on decays plus an exact Ornstein-Uhlenbeck forced response on the fit
  grid: its std against the Monte-Carlo scatter of the fit, its forced levels against the
  truth, and no forced part found in white noise;
* ``identify`` on synthetic free decays of two whirl modes with filtered noise through the
  same modes (tap response RMS over the first 5 s at 5-20 times the forced response, 20 dB
  white noise, rotor lines, offsets): normalised damping error rms within 0.5-2, none beyond
  4 (the white std alone: far beyond);
* ``identify`` on white-noise decays: the std is the white one, unchanged;
* the digital twin: taps at 9 m/s through the simulated drivers, against the twin's own
  eigenvalues.
"""

from __future__ import annotations

import math

import numpy as np
from mode_matching import match_true_modes as _match
import pytest
from scipy.signal import lfilter

from whirlrig.analysis.identify import identify
from whirlrig.analysis.refine import fit_damped_sinusoids
from whirlrig.analysis.signals import CHANNELS, ambient, free_decay, random_whirl_modes
from whirlrig.analysis.uncertainty import forced_decay_std

# ---------------------------------------------------------------------------------------------
# forced_decay_std alone: two modes on two channels, exact OU forcing on a 25 Hz grid

FS_HZ, N_SAMPLES = 25.0, 625
LAMBDAS = np.array([complex(-0.12, 2 * np.pi * 2.0), complex(-0.45, 2 * np.pi * 3.6)])   # zeta 0.95 %, 2 %
AMPLITUDES = np.array([[1.0, -1.0j], [0.6j, 0.6]])
WHITE_STD = 0.03


def _ou_records(n: int, q: tuple[float, float], seed: int):
    """Decay + stationary complex OU response of each mode in its own shape (modal variance q_k)
    + white noise; yields the least-squares fit and its forced_decay_std."""
    rng = np.random.default_rng(seed)
    t = np.arange(N_SAMPLES) / FS_HZ
    shapes = AMPLITUDES / np.linalg.norm(AMPLITUDES, axis=1, keepdims=True)
    clean = sum(np.real(np.outer(AMPLITUDES[k], np.exp(LAMBDAS[k] * t))) for k in range(2)) + np.array([[0.2], [-0.1]])
    for _ in range(n):
        y = clean.copy()
        for k in range(2):
            if q[k] == 0:
                continue
            z = np.exp(LAMBDAS[k] / FS_HZ)
            w = math.sqrt(q[k] * (1 - abs(z) ** 2) / 2) * (rng.standard_normal(N_SAMPLES) + 1j * rng.standard_normal(N_SAMPLES))
            w[0] = math.sqrt(q[k] / 2) * (rng.standard_normal() + 1j * rng.standard_normal())     # stationary start
            y += np.real(np.outer(shapes[k], lfilter([1.0], [1.0, -z], w)))
        y += WHITE_STD * rng.standard_normal(y.shape)
        fit = fit_damped_sinusoids(t, y, LAMBDAS, band_hz=(0.5, 10.0))
        yield fit, forced_decay_std(t, y, fit.lambdas, fit.amplitudes, fit.offsets, fit.noise_var)


def test_forced_std_matches_the_monte_carlo_scatter():
    q = (2e-3, 2e-3 / 3)       # forced RMS about 1/20 of the tap response's over the first 5 s
    runs = list(_ou_records(60, q, seed=5))
    z_true = -LAMBDAS.real / np.abs(LAMBDAS)
    z_hat = np.array([-f.lambdas.real / np.abs(f.lambdas) for f, _ in runs])
    forced = np.array([[s.damping_ratio_std for s in r.std] for _, r in runs])
    white = np.array([[s.damping_ratio_std for s in f.std] for f, _ in runs])
    levels = np.array([r.forced_variance for _, r in runs])
    for k in range(2):
        scatter = math.sqrt(np.mean((z_hat[:, k] - z_true[k]) ** 2))
        ratio = scatter / np.median(forced[:, k])
        print(f"mode {k}: damping scatter {scatter:.2e}, forced std {np.median(forced[:, k]):.2e} (ratio {ratio:.2f}), "
              f"white std {np.median(white[:, k]):.2e}; level {np.median(levels[:, k]):.3g} (true {q[k]:.3g})")
        assert 0.75 < ratio < 1.33
        assert np.median(levels[:, k]) == pytest.approx(q[k], rel=0.3)
    # the white-noise std is the over-confident one this replaces (9x and 3x here)
    assert np.median(forced[:, 0]) > 4 * np.median(white[:, 0])
    assert all(r.coloured for _, r in runs)


def test_white_noise_decay_is_not_called_forced():
    runs = list(_ou_records(30, (0.0, 0.0), seed=6))
    n_col = sum(r.coloured for _, r in runs)
    ratio = np.median([r.std[0].damping_ratio_std / f.std[0].damping_ratio_std for f, r in runs])
    print(f"white decays called coloured: {n_col}/30; forced/white std median {ratio:.3f}")
    assert n_col <= 1
    assert ratio == pytest.approx(1.0, abs=0.1)


def test_bad_arguments_get_their_own_messages():
    t = np.arange(100) / 25.0
    y = np.zeros((2, 100))
    lam, amps = LAMBDAS[:1], AMPLITUDES[:1]
    with pytest.raises(ValueError, match="noise_var"):
        forced_decay_std(t, y, lam, amps, np.zeros(2), [0.0, 1.0])
    with pytest.raises(ValueError, match="amplitudes"):
        forced_decay_std(t, y, lam, np.ones((1, 3)), np.zeros(2), [1.0, 1.0])
    with pytest.raises(ValueError, match="t_s"):
        forced_decay_std(t[:-1], y, lam, amps, np.zeros(2), [1.0, 1.0])
    with pytest.raises(ValueError, match="at least one pole"):
        forced_decay_std(t, y, [], np.zeros((0, 2)), np.zeros(2), [1.0, 1.0])
    with pytest.raises(ValueError, match="alpha"):
        forced_decay_std(t, y, lam, amps, np.zeros(2), [1.0, 1.0], alpha=1.5)


# ---------------------------------------------------------------------------------------------
# identify on synthetic forced free decays

N_RECORDS = 16


def forced_free_decay(modes, ratio: float, seed: int):
    """A free decay (tap at t = 0, 30 s at 500 Hz, 20 dB white noise, 1P/3P lines, offsets) plus
    the stationary response of the same two whirl modes to white turbulence moments, scaled so
    that the tap response's RMS over the first 5 s is ``ratio`` times the forced response's."""
    rec = free_decay(modes, seed=seed)
    amb = ambient(modes, duration_s=30.0, snr_db=None, rotor_rel_amplitudes=(0.0, 0.0), dc_offsets=(0.0, 0.0),
                  seed=10_000 + seed)
    n5 = int(5 * rec.fs_hz)
    tap_rms = math.sqrt(np.mean([np.mean(rec.clean[c][:n5] ** 2) for c in CHANNELS]))
    forced_rms = math.sqrt(np.mean([np.mean(amb.clean[c] ** 2) for c in CHANNELS]))
    gain = tap_rms / (ratio * forced_rms)
    return rec.t_s, {c: rec.signals[c] + gain * amb.clean[c] for c in CHANNELS}


@pytest.fixture(scope="module")
def forced_results():
    rng = np.random.default_rng(20250611)
    out = []
    for s in range(N_RECORDS):
        modes = random_whirl_modes(rng)
        ratio = float(np.exp(rng.uniform(math.log(5.0), math.log(20.0))))
        t, sig = forced_free_decay(modes, ratio, seed=s)
        # the tap is at t = 0; finding it under turbulence is decay_detect's business, not tested here
        out.append((modes, ratio, identify(t, sig, excitation="free_decay")))
    return out


def test_forced_free_decay_damping_std_is_honest(forced_results):
    nz, nf, nz_white, n_found, n_true = [], [], [], 0, 0
    for modes, ratio, res in forced_results:
        assert res.excitation == "free_decay" and res.method == "era"
        unc = res.diagnostics["uncertainty"]
        assert unc["residual"] == "coloured" and unc["lr_statistic"] > unc["lr_threshold"]
        pairs, spurious = _match(res.modes, modes)
        assert len(spurious) <= 1, (ratio, spurious)
        for m, x in pairs:
            n_true += 1
            if x is None:
                continue
            n_found += 1
            d = next(u for u in unc["modes"] if u["frequency_hz"] == pytest.approx(x.frequency_hz, abs=1e-9))
            assert d["used"] == "forced" and x.damping_ratio_std == d["forced_damping_ratio_std"]
            nz.append((x.damping_ratio - m.damping_ratio) / x.damping_ratio_std)
            nf.append((x.frequency_hz - m.frequency_hz) / x.frequency_std_hz)
            nz_white.append((x.damping_ratio - m.damping_ratio) / d["white_damping_ratio_std"])
            assert x.whirl == m.whirl
    rz, rf, rw = (math.sqrt(np.mean(np.square(v))) for v in (nz, nf, nz_white))
    print(f"forced free decays: {n_found}/{n_true} modes; normalised damping error rms {rz:.2f} (max {np.max(np.abs(nz)):.2f}, "
          f"mean {np.mean(nz):+.2f}), frequency {rf:.2f}; with the white std alone {rw:.1f} (max {np.max(np.abs(nz_white)):.0f})")
    assert n_found >= 0.9 * n_true
    assert 0.5 < rz < 2.0
    assert np.max(np.abs(nz)) < 4.0
    assert 0.5 < rf < 2.5
    assert rw > 5.0          # the failure this fixes


def test_white_free_decays_keep_the_white_std():
    rng = np.random.default_rng(20240501)        # the first records of test_identify_free_decay
    for s in range(4):
        rec = free_decay(random_whirl_modes(rng), seed=s)
        res = identify(rec.t_s, rec.signals)
        unc = res.diagnostics["uncertainty"]
        assert unc["residual"] == "white"
        for x in res.modes:
            d = next(u for u in unc["modes"] if u["frequency_hz"] == pytest.approx(x.frequency_hz, abs=1e-9))
            assert d["used"] == "white" and x.damping_ratio_std == d["white_damping_ratio_std"]
            # (the forced std itself is not used: a level that is not significant can still double it)
            assert d["forced_damping_ratio_std"] >= 0.9 * d["white_damping_ratio_std"]


# ---------------------------------------------------------------------------------------------
# the digital twin: taps on top of the tunnel turbulence


def test_twin_taps_std_covers_the_true_damping(sim_rig):
    from whirlrig.drivers.speed_control import RotorSpeedControl, duty_map_from_motor

    devs = sim_rig(seed=17)
    v_set = 9.0
    devs.tunnel.set_speed(v_set)
    loop = RotorSpeedControl(devs.pwm, devs.tach, devs.clock,
                             feedforward=duty_map_from_motor(devs.twin.motor_constants, 24.0))
    loop.start(2000.0)

    def run(seconds, record=None, op=None):
        for _ in range(int(round(seconds / 0.02))):
            devs.clock.sleep(0.02)
            got = devs.poll()
            loop.update()
            if record is not None:
                record += [b for b in got if getattr(b, "channel", "") == "accel"]
                op.append((devs.twin.tunnel_speed_m_s, devs.twin.rpm))

    run(25.0)                                            # tunnel and rotor settle
    rows = []
    for _ in range(2):
        batches, op = [], []
        devs.twin.tap(pitch_N_m_s=0.004, yaw_N_m_s=0.004)    # the demonstrator plan's tap
        run(20.0, batches, op)
        t = np.concatenate([b.t_ns for b in batches]) / 1e9
        acc = np.concatenate([b.values[:, :2] for b in batches])
        res = identify(t, {"pitch": acc[:, 0], "yaw": acc[:, 1]}, band_hz=(0.8, 6.0))
        v, rpm = np.mean(op, axis=0)
        ev = devs.twin.whirl.eigenvalues(v, rpm)
        truth = sorted((e.imag / (2 * math.pi), -e.real / abs(e)) for e in ev[ev.imag > 0])[:2]
        assert res.excitation == "free_decay" and res.diagnostics["uncertainty"]["residual"] == "coloured"
        for tag, (f_true, z_true) in zip(("backward", "forward"), truth):
            m = res.by_whirl(tag)
            assert m is not None and m.frequency_hz == pytest.approx(f_true, rel=5e-3)
            d = next(u for u in res.diagnostics["uncertainty"]["modes"]
                     if u["frequency_hz"] == pytest.approx(m.frequency_hz, abs=1e-9))
            rows.append((tag, m.damping_ratio, z_true, m.damping_ratio_std, d["white_damping_ratio_std"]))
    loop.stop()
    for tag, z, zt, s, sw in rows:
        print(f"twin {tag}: zeta {100 * z:.3f} % (true {100 * zt:.3f} %), std {100 * s:.4f} % "
              f"(white {100 * sw:.4f} %), normalised error {(z - zt) / s:+.2f} (white {(z - zt) / sw:+.1f})")
        assert abs(z - zt) < 4 * s
        assert s > 2 * sw

"""The synthetic test signals are what they claim: poles, shapes, SNR, lines, reproducibility."""

import numpy as np
import pytest
from scipy import signal as sig

from whirlrig.analysis.signals import SyntheticMode, ambient, free_decay, whirl_system_from_poles
from whirlrig.base.whirl import classify_whirl


MODES = (SyntheticMode(1.9, 0.01, "backward", 1.0), SyntheticMode(3.6, 0.02, "forward", 0.6, 0.5, 45.0))


def test_free_decay_snr_lines_and_offset():
    rec = free_decay(MODES, seed=1)
    assert rec.t_s.size == 15000 and rec.fs_hz == 500.0
    for name in ("pitch", "yaw"):
        clean = rec.clean[name][:2500]
        snr = 20 * np.log10(np.sqrt(np.mean(clean**2)) / rec.noise_std[name])
        assert snr == pytest.approx(20.0, abs=1e-9)
        noise = rec.signals[name] - rec.clean[name]
        f, p = sig.welch(noise - noise.mean(), fs=500, nperseg=4096)
        # 1P and 3P lines at 33.3 and 100 Hz stand out of the white floor
        floor = np.median(p)
        for line in (2000 / 60, 100.0):
            assert p[np.argmin(np.abs(f - line))] > 100 * floor
    # DC offsets of +0.5 and -0.3 whirl RMS
    assert np.mean(rec.signals["pitch"] - rec.clean["pitch"]) > 0.2
    assert np.mean(rec.signals["yaw"] - rec.clean["yaw"]) < -0.1


def test_free_decay_modal_amplitudes_reproduce_the_clean_signal_and_whirl_tags():
    rec = free_decay(MODES, snr_db=None, rotor_rel_amplitudes=(0, 0), dc_offsets=(0, 0))
    y = np.zeros((2, rec.t_s.size))
    for m, a in zip(MODES, rec.modal_amplitudes):
        y += np.real(np.outer(a, np.exp(m.pole * rec.t_s)))
    np.testing.assert_allclose(y[0], rec.signals["pitch"], atol=1e-12)
    assert [classify_whirl(*a) for a in rec.modal_amplitudes] == ["backward", "forward"]
    rec_cw = free_decay(MODES, rotation="cw_from_front", snr_db=None)
    assert [classify_whirl(*a, rotation="cw_from_front") for a in rec_cw.modal_amplitudes] == ["backward", "forward"]


def test_seeded_and_reproducible():
    a = free_decay(MODES, seed=7)
    b = free_decay(MODES, seed=7)
    c = free_decay(MODES, seed=8)
    np.testing.assert_array_equal(a.signals["yaw"], b.signals["yaw"])
    assert not np.array_equal(a.signals["yaw"], c.signals["yaw"])


def test_ambient_system_has_exactly_the_requested_modes():
    for rotation in ("ccw_from_front", "cw_from_front"):
        M, C, K = whirl_system_from_poles(MODES[0].pole, MODES[1].pole, rotation)
        A = np.block([[np.zeros((2, 2)), np.eye(2)], [-K, -C]])
        lam, V = np.linalg.eig(A)
        for m in MODES:
            k = int(np.argmin(np.abs(lam - m.pole)))
            assert abs(lam[k] - m.pole) < 1e-9 * abs(m.pole)
            assert classify_whirl(V[0, k], V[1, k], rotation) == m.whirl
    rec = ambient(MODES, duration_s=60.0, seed=2, forcing="colored")
    assert rec.t_s.size == 30000
    # the response is concentrated at the two modes
    f, p = sig.welch(rec.clean["pitch"], fs=500, nperseg=8192)
    peaks = f[sig.find_peaks(p, prominence=p.max() / 20)[0]]
    assert any(abs(x - 1.9) < 0.1 for x in peaks) and any(abs(x - 3.6) < 0.1 for x in peaks)


def test_bad_arguments_are_named():
    with pytest.raises(ValueError, match="damping_ratio"):
        SyntheticMode(2.0, 1.5)
    with pytest.raises(ValueError, match="whirl"):
        SyntheticMode(2.0, 0.01, "sideways")
    with pytest.raises(ValueError, match="fs_hz"):
        free_decay(MODES, fs_hz=-1)
    with pytest.raises(ValueError, match="taps_s"):
        free_decay(MODES, taps_s=(40.0,))
    with pytest.raises(ValueError, match="backward and one forward"):
        ambient(MODES[:1])

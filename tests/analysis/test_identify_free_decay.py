"""Free-decay identification: the issue's accuracy targets on seeded synthetic records.

Records: 30 s at 500 Hz, 20 dB SNR (whirl RMS over the first 5 s against the
white noise), two whirl modes drawn in 1.5-4.5 Hz with damping ratios
0.4-3 %, 1P/3P rotor lines at 33.3 and 100 Hz, DC offsets.
Targets: damping-ratio error median <= 3 %, worst <= 10 %; frequency error
<= 0.2 %; at most one spurious mode between 1 and 6 Hz.
"""

import math

import numpy as np
from mode_matching import match_true_modes as _match
import pytest

from whirlrig.analysis.decay_detect import find_decays
from whirlrig.analysis.identify import identify
from whirlrig.analysis.signals import SyntheticMode, free_decay, random_whirl_modes

N_RECORDS = 14


@pytest.fixture(scope="module")
def era_results():
    rng = np.random.default_rng(20240501)
    out = []
    for s in range(N_RECORDS):
        modes = random_whirl_modes(rng)
        rec = free_decay(modes, seed=s)
        out.append((modes, identify(rec.t_s, rec.signals)))
    return out


def test_free_decay_targets_era(era_results):
    z_err, f_err, worst_spurious, n_missed = [], [], 0, 0
    for modes, res in era_results:
        assert res.excitation == "free_decay" and res.method == "era"
        pairs, spurious = _match(res.modes, modes)
        worst_spurious = max(worst_spurious, len(spurious))
        for m, x in pairs:
            if x is None:
                n_missed += 1
                continue
            z_err.append(abs(x.damping_ratio / m.damping_ratio - 1))
            f_err.append(abs(x.frequency_hz / m.frequency_hz - 1))
            assert x.whirl == m.whirl
    z_err = np.array(z_err)
    print(f"free decay ERA: damping error median {np.median(z_err):.4f} worst {z_err.max():.4f}, "
          f"frequency error worst {max(f_err):.2e}, spurious per record <= {worst_spurious}")
    assert n_missed == 0
    assert np.median(z_err) <= 0.03
    assert z_err.max() <= 0.10
    assert max(f_err) <= 0.002
    assert worst_spurious <= 1


def test_reported_uncertainty_matches_the_scatter(era_results):
    """Errors in units of the reported std: their rms near 1 (0.5-2.5 over these records),
    and the reported std sits at the Cramer-Rao bound (crb_ratio near 1)."""
    nz, nf, crb = [], [], []
    for modes, res in era_results:
        pairs, _ = _match(res.modes, modes)
        for m, x in pairs:
            nz.append((x.damping_ratio - m.damping_ratio) / x.damping_ratio_std)
            nf.append((x.frequency_hz - m.frequency_hz) / x.frequency_std_hz)
            crb.append(x.crb_ratio)
    rz, rf = math.sqrt(np.mean(np.square(nz))), math.sqrt(np.mean(np.square(nf)))
    print(f"normalised error rms: damping {rz:.2f}, frequency {rf:.2f}; crb_ratio median {np.median(crb):.2f}")
    assert 0.5 < rz < 2.5
    assert 0.5 < rf < 2.5
    assert 0.7 < np.median(crb) < 1.5


def test_logdec_on_a_subset():
    rng = np.random.default_rng(99)
    errs, f_err = [], []
    for s in range(5):
        modes = random_whirl_modes(rng)
        rec = free_decay(modes, seed=100 + s)
        res = identify(rec.t_s, rec.signals, method="logdec")
        pairs, spurious = _match(res.modes, modes)
        assert len(spurious) <= 1
        for m, x in pairs:
            assert x is not None and x.method == "logdec" and x.whirl == m.whirl
            errs.append(abs(x.damping_ratio / m.damping_ratio - 1))
            f_err.append(abs(x.frequency_hz / m.frequency_hz - 1))
    print(f"logdec: damping error median {np.median(errs):.4f} worst {max(errs):.4f}, freq worst {max(f_err):.2e}")
    assert np.median(errs) <= 0.03
    assert max(errs) <= 0.15
    assert max(f_err) <= 0.005


def test_taps_inside_a_record_are_found_and_identified():
    modes = (SyntheticMode(2.1, 0.012, "backward"), SyntheticMode(3.7, 0.02, "forward", 0.7, 0.5, 80))
    rec = free_decay(modes, duration_s=50.0, taps_s=(6.0, 30.0), seed=5)
    Y = np.vstack([rec.signals["pitch"], rec.signals["yaw"]])
    wins = find_decays(rec.t_s, Y, rec.fs_hz, (0.5, 10.0))
    assert len(wins) == 2
    for w, tap in zip(wins, (6.0, 30.0)):
        assert abs(w.tap_s - tap) < 0.3
        assert tap < w.start_s < tap + 1.0
        assert w.stop_s <= 30.0 or tap == 30.0
    res = identify(rec.t_s, rec.signals)
    assert res.excitation == "free_decay" and 6.0 < res.window_s[0] < 7.0
    for m in modes:
        x = min(res.modes, key=lambda x: abs(x.frequency_hz - m.frequency_hz))
        assert x.damping_ratio == pytest.approx(m.damping_ratio, rel=0.05)
        assert x.whirl == m.whirl


def test_no_decay_found_in_an_ambient_record():
    from whirlrig.analysis.signals import ambient

    rec = ambient((SyntheticMode(2.0, 0.01, "backward"), SyntheticMode(3.5, 0.015, "forward")), duration_s=120, seed=3)
    Y = np.vstack([rec.signals["pitch"], rec.signals["yaw"]])
    assert find_decays(rec.t_s, Y, rec.fs_hz, (0.5, 10.0)) == []


def test_accelerations_clockwise_propeller_and_channels_without_whirl_tag():
    modes = (SyntheticMode(1.8, 0.008, "backward"), SyntheticMode(3.4, 0.015, "forward", 0.8, 0.5, 10))
    rec = free_decay(modes, quantity="acceleration", rotation="cw_from_front", seed=11)
    res = identify(rec.t_s, rec.signals, rotation="cw_from_front")
    got = sorted(res.modes, key=lambda m: m.frequency_hz)
    assert [m.whirl for m in got] == ["backward", "forward"]
    for m, x in zip(modes, got):
        assert x.damping_ratio == pytest.approx(m.damping_ratio, rel=0.05)
        assert abs(abs(x.phase_deg) - 90) < 5 and x.amplitude_ratio == pytest.approx(0.5, abs=0.05)
    # the same record read with the wrong spin sense swaps the labels
    res_ccw = identify(rec.t_s, rec.signals)
    assert [m.whirl for m in sorted(res_ccw.modes, key=lambda m: m.frequency_hz)] == ["forward", "backward"]
    # channels not named pitch/yaw: no whirl tag, same modes
    res_xy = identify(rec.t_s, {"a": rec.signals["pitch"], "b": rec.signals["yaw"]})
    assert {m.whirl for m in res_xy.modes} == {"unknown"}
    assert len(res_xy.modes) == 2


def test_bad_arguments_get_their_own_messages():
    rec = free_decay((SyntheticMode(2.0, 0.01),), duration_s=5.0, seed=0)
    with pytest.raises(ValueError, match="method"):
        identify(rec.t_s, rec.signals, method="fft")
    with pytest.raises(ValueError, match="band_hz"):
        identify(rec.t_s, rec.signals, band_hz=(5, 1))
    with pytest.raises(ValueError, match="Nyquist"):
        identify(rec.t_s, rec.signals, band_hz=(1, 400))
    with pytest.raises(ValueError, match="rotation"):
        identify(rec.t_s, rec.signals, rotation="left")
    with pytest.raises(ValueError, match="uniformly sampled"):
        t = rec.t_s.copy()
        t[100:] += 0.01
        identify(t, rec.signals)
    with pytest.raises(ValueError, match="samples, expected"):
        identify(rec.t_s[:-1], rec.signals)
    with pytest.raises(ValueError, match="not finite"):
        identify(rec.t_s, {"pitch": np.where(rec.t_s > 1, np.nan, 0.0)})
    with pytest.raises(ValueError, match="channels"):
        identify(rec.t_s, rec.signals, channels=["roll"])
    rec30 = free_decay((SyntheticMode(2.0, 0.01),), seed=0)
    with pytest.raises(ValueError, match="random decrement"):
        identify(rec30.t_s, rec30.signals, method="rdt")

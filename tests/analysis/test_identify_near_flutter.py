"""The failures of issue 10's list, each on a record of the kind a tunnel gives (seeded, simulated
exactly: :mod:`whirlrig.analysis.simulate`), against the record's own truth.

Growing modes come back negative in free decays and in ambient records; lightly damped taps are
free decays; a release in the first samples is found; taps of 5 times the ambient level are
found; acceleration records with rotor lines keep both modes; a bump of the turbulence spectrum
is not a mode; a planar mode near the backward one does not make the forward one disappear;
``backward``/``forward`` pick the mode nearest the prediction; SSI on a free decay says it is the
wrong method; bad input gets one clear error.
"""

import numpy as np
import pytest

from whirlrig.analysis.identify import SSI_ON_FREE_DECAY, identify
from whirlrig.analysis.simulate import Forcing, LinearPylon, Lines, Tap, simulate

ROTOR = Lines(rpm=2000.0, orders=((1, 0.3), (3, 0.2)), offsets=(0.5, -0.3))


def _near(modes, f, tol=0.02):
    c = [m for m in modes if abs(m.frequency_hz / f - 1) < tol]
    return min(c, key=lambda m: abs(m.frequency_hz - f)) if c else None


def _check(res, rec, z_tol):
    for tm in rec.modes:
        m = _near(res.modes, tm.frequency_hz)
        assert m is not None, f"mode {tm} not found in {res.modes}"
        assert m.whirl == tm.whirl
        assert abs(m.damping_ratio - tm.damping_ratio) <= max(z_tol, 3 * m.damping_ratio_std), (m, tm)
        assert np.sign(m.damping_ratio) == np.sign(tm.damping_ratio)


def test_growing_mode_in_a_free_decay_is_negative():
    rec = simulate(LinearPylon.whirl((2.0, -0.002), (3.8, 0.02)), fs_hz=500, duration_s=30, forcing=Forcing(0, "none"),
                   taps=[Tap(5.0, (0.01, 0.0))], snr_db=30, lines=ROTOR, seed=1)
    res = identify(rec.t_s, rec.signals, rpm=rec.rpm)
    assert res.excitation == "free_decay"
    _check(res, rec, 1e-4)
    assert res.backward.damping_ratio == pytest.approx(-0.002, abs=5e-5)


def test_growing_mode_in_an_ambient_record_is_negative():
    rec = simulate(LinearPylon.whirl((2.0, -0.002), (3.8, 0.02)), fs_hz=200, duration_s=60, forcing=Forcing(1e-6),
                   snr_db=30, lines=ROTOR, seed=2)
    res = identify(rec.t_s, rec.signals, rpm=rec.rpm)
    b = res.backward
    print(f"growing in ambient: {100 * b.damping_ratio:.3f} +- {100 * b.damping_ratio_std:.3f} % ({res.method})")
    assert b.damping_ratio < 0 and abs(b.damping_ratio + 0.002) < 3 * b.damping_ratio_std


@pytest.mark.parametrize("zeta", [0.0005, 0.001, 0.003])
def test_lightly_damped_taps_are_free_decays(zeta):
    rec = simulate(LinearPylon.whirl((2.1, zeta), (3.9, 0.03)), fs_hz=200, duration_s=60, forcing=Forcing(0, "none"),
                   taps=[Tap(10.0, (0.01, 0.005))], snr_db=30, lines=ROTOR, seed=3)
    res = identify(rec.t_s, rec.signals, rpm=rec.rpm)
    assert res.excitation == "free_decay" and res.method == "era"
    assert res.backward.damping_ratio == pytest.approx(zeta, rel=0.05, abs=2e-5)


@pytest.mark.parametrize("t_release_s", [0.0, 0.1, 0.4])
def test_release_in_the_first_samples(t_release_s):
    rec = simulate(LinearPylon.whirl((2.1, 0.002), (3.9, 0.03)), kind="acceleration", fs_hz=500, duration_s=40,
                   forcing=Forcing(0, "none"), taps=[Tap(t_release_s, (0.01, 0.004), release=True)], snr_db=30,
                   lines=ROTOR, seed=4)
    res = identify(rec.t_s, rec.signals, rpm=rec.rpm)
    assert res.excitation == "free_decay"
    _check(res, rec, 0.05 * 0.002)


@pytest.mark.parametrize("ratio", [5.0, 10.0])
def test_taps_five_times_the_ambient_level_are_found(ratio):
    sysm = LinearPylon.whirl((2.0, 0.004), (3.8, 0.025))
    amb = simulate(sysm, fs_hz=200, duration_s=120, forcing=Forcing(1e-6), snr_db=30, seed=5)
    tap = simulate(sysm, fs_hz=200, duration_s=120, forcing=Forcing(0, "none"), taps=[Tap(40.0, (0.01, 0.0))],
                   snr_db=200, seed=0)
    gain = ratio * np.std(amb.clean) / np.sqrt(np.mean(tap.clean[:, 8000:9000] ** 2))
    sig = {k: amb.signals[k] + gain * tap.clean[i] for i, k in enumerate(amb.signals)}
    res = identify(amb.t_s, sig)
    assert res.excitation == "free_decay" and 39.5 < res.diagnostics["decay_windows"][0]["tap_s"] < 40.6
    for tm in amb.modes:
        m = _near(res.modes, tm.frequency_hz)
        assert m is not None and abs(m.damping_ratio - tm.damping_ratio) < 4 * m.damping_ratio_std


def test_acceleration_tap_on_turbulence_with_rotor_lines_keeps_both_modes():
    sysm = LinearPylon.whirl((2.2, 0.006), (3.9, 0.03))
    forcing = Forcing(1e-6, "lowpass", corner_hz=3.2)
    amb = simulate(sysm, kind="acceleration", fs_hz=500, duration_s=60, forcing=forcing, snr_db=30, lines=ROTOR, seed=6)
    tap = simulate(sysm, kind="acceleration", fs_hz=500, duration_s=60, forcing=Forcing(0, "none"),
                   taps=[Tap(15.0, (0.01, 0.01))], snr_db=200, seed=0)
    gain = 8 * np.std(amb.clean) / np.sqrt(np.mean(tap.clean[:, 7500:10000] ** 2))
    sig = {k: amb.signals[k] + gain * tap.clean[i] for i, k in enumerate(amb.signals)}
    res = identify(amb.t_s, sig, rpm=amb.rpm)
    assert res.diagnostics["channel_kinds"] == ["acceleration", "acceleration"]
    assert res.backward is not None and res.forward is not None
    assert res.backward.whirl == "backward" and res.forward.whirl == "forward"


def test_a_bump_of_the_turbulence_spectrum_is_not_a_mode():
    rec = simulate(LinearPylon.whirl((2.0, 0.008), (3.8, 0.02)), fs_hz=200, duration_s=300,
                   forcing=Forcing(1e-6, "bump", bump_hz=2.6, bump_damping=0.12, bump_gain=4.0), snr_db=30, seed=7)
    res = identify(rec.t_s, rec.signals)
    assert not any(2.3 < m.frequency_hz < 3.0 for m in res.modes), res.modes
    assert abs(res.backward.frequency_hz - 2.0) < 0.02


def test_a_planar_mode_near_the_backward_one_does_not_hide_the_forward_one():
    sysm = LinearPylon.whirl((2.0, 0.006), (3.7, 0.025)).with_planar_mode(2.12, 0.01, 0.04)
    rec = simulate(sysm, fs_hz=200, duration_s=60, forcing=Forcing(0, "none"), taps=[Tap(2.0, (0.01, 0.004))],
                   snr_db=30, lines=ROTOR, seed=8)
    res = identify(rec.t_s, rec.signals, rpm=rec.rpm)
    assert len(rec.modes) == 3
    for tm in rec.modes:
        assert _near(res.modes, tm.frequency_hz) is not None
    assert res.forward is not None


def test_backward_is_the_mode_nearest_the_prediction_else_the_least_damped():
    sysm = LinearPylon.whirl((2.0, 0.006), (3.7, 0.025)).with_planar_mode(2.12, 0.01, 0.04)
    rec = simulate(sysm, fs_hz=200, duration_s=60, forcing=Forcing(0, "none"), taps=[Tap(2.0, (0.01, 0.004))],
                   snr_db=30, seed=8)
    backwards = [m for m in identify(rec.t_s, rec.signals).modes if m.whirl == "backward"]
    assert len(backwards) == 2                      # the planar mode hybridised with the backward whirl
    least = min(backwards, key=lambda m: m.damping_ratio)
    assert identify(rec.t_s, rec.signals).backward == least
    far = max(backwards, key=lambda m: m.damping_ratio)
    pred = [dict(frequency_hz=far.frequency_hz * 1.01, damping_ratio=far.damping_ratio, whirl="backward")]
    assert identify(rec.t_s, rec.signals, prediction=pred).backward.frequency_hz == pytest.approx(far.frequency_hz)


def test_ssi_on_a_free_decay_warns_and_auto_never_picks_it():
    rec = simulate(LinearPylon.whirl((2.0, 0.005), (3.8, 0.02)), fs_hz=200, duration_s=30, forcing=Forcing(0, "none"),
                   taps=[Tap(1.0, (0.01, 0.0))], snr_db=30, seed=9)
    res = identify(rec.t_s, rec.signals, method="ssi")
    assert res.warnings == (SSI_ON_FREE_DECAY,) and res.to_dict()["warnings"] == [SSI_ON_FREE_DECAY]
    auto = identify(rec.t_s, rec.signals)
    assert auto.method == "era" and auto.warnings == ()


def test_bad_input_is_one_clear_error():
    t = np.arange(4000) / 200.0
    with pytest.raises(ValueError, match="'pitch' is constant"):
        identify(t, {"pitch": np.full(t.size, 0.3), "yaw": np.sin(t)})
    with pytest.raises(ValueError, match="sample 7 is not finite"):
        identify(t, {"pitch": np.where(np.arange(t.size) == 7, np.nan, np.sin(t))})
    with pytest.raises(ValueError, match="too short to decide"):
        identify(t[:400], {"pitch": np.sin(t[:400])})
    with pytest.raises(ValueError, match="rpm must be"):
        identify(t, {"pitch": np.sin(t)}, rpm=np.ones(3))

"""``whirl uq``: input distributions, the design's statistics (against closed forms with fixed seeds and
known sampling bounds), correlated inputs from a calibration, Sobol' indices of a closed-form model,
bad input (one clear line, exit 2) and the demonstrator's default uncertainty file end to end."""

import json
import math

import numpy as np
import pytest

from whirlrig.base.errors import ConfigError
from whirlrig.rig.cli import main
from whirlrig.rig.studies import Distribution, MonteCarlo, RigBase, UncertainInput
from whirlrig.rig.studies.uq import _sobol, calibration_inputs, resolve_inputs, sample_inputs


@pytest.fixture(scope="module")
def base():
    return RigBase.load("flexible_pylon")


@pytest.mark.parametrize("spec, nominal, mean, std", [
    ("normal:10%", 2.0, 2.0, 0.2),
    ("normal:0.05", 2.0, 2.0, 0.05),
    ("uniform:10%", 2.0, 2.0, 0.4 / math.sqrt(12)),
    ("uniform:1.5:3.5", 2.0, 2.5, 2.0 / math.sqrt(12)),
    ("lognormal:20%", 2.0, 2.0 * math.exp(0.5 * math.log1p(0.04)), None),
])
def test_distribution_moments(spec, nominal, mean, std):
    d = Distribution.parse(spec, nominal, "--vary", "k")
    assert d.mean == pytest.approx(mean)
    if std is not None:
        assert d.std == pytest.approx(std)
    if d.kind == "lognormal":
        assert d.std / d.mean == pytest.approx(0.20)            # the coefficient of variation as given
        assert d.ppf(0.5) == pytest.approx(nominal)            # median at the rig's value
    # the inverse CDF reproduces the moments (fixed grid of probabilities: deterministic)
    x = d.ppf((np.arange(200000) + 0.5) / 200000)
    assert x.mean() == pytest.approx(d.mean, rel=2e-4)
    assert x.std() == pytest.approx(d.std, rel=3e-3)


@pytest.mark.parametrize("spec, words", [
    ("normal:-5%", "positive, finite spread"),
    ("lognormal:0", "positive, finite spread"),
    ("uniform:3:1", "HI greater than LO"),
    ("gauss:5%", "normal:S[%]"),
    ("normal", "normal:S[%]"),
])
def test_bad_distributions_are_named(spec, words):
    with pytest.raises(ConfigError, match="key 'pylon.length_m'") as e:
        Distribution.parse(spec, 0.135, "--vary", "pylon.length_m")
    assert words in str(e.value)


@pytest.mark.parametrize("vary, words", [
    ("pylon.lenght_m=normal:5%", "lenght_m"),                   # unknown key
    ("pylon.damping_pitch_N_m_s_rad=normal:-10%", "positive, finite spread"),
    ("pylon.stiffness_pitch_Nm_rad=normal:10%", "numeric rig value"),     # null in the rig: no nominal
    ("pylon.length_m", "KEY=DIST"),
])
def test_bad_study_input_gets_one_line_and_exit_2(capsys, vary, words):
    assert main(["uq", "flexible_pylon", "--rigid-blades", "--vary", vary, "--samples", "8"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("whirl uq: error:") and words in err[0], err


def test_unknown_key_in_a_sweep_and_a_map(capsys):
    assert main(["sweep", "flexible_pylon", "--param", "pylon.lenght_m=0.1:0.12:0.01"]) == 2
    assert main(["map", "flexible_pylon", "--x", "pylon.length_m=0.1:0.12:2", "--y", "motor.mas_kg=0.5:1:2"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 2 and "lenght_m" in err[0] and "mas_kg" in err[1]


def _study(base, inputs, n, corr=None, groups=None):
    return MonteCarlo(base, tuple(inputs), n, seed=3, correlation=corr, groups=groups)


def test_design_marginals_and_copula_correlation(base):
    """Saltelli rows follow each input's distribution; a calibration's correlation survives the design."""
    a = UncertainInput("pylon.damping_pitch_N_m_s_rad", Distribution("normal", 0.01, 0.002), 0.01)
    b = UncertainInput("pylon.damping_yaw_N_m_s_rad", Distribution("normal", 0.01, 0.001), 0.01)
    c = UncertainInput("motor.mass_kg", Distribution("uniform", 0.7, 0.9), 0.8)
    corr = np.eye(3)
    corr[0, 1] = corr[1, 0] = 0.8
    X, runs = sample_inputs(_study(base, [a, b, c], 2048, corr, ("cal", "cal", "motor.mass_kg")))
    assert X.shape == (2048 * 4, 3) and len(runs) == X.shape[0] + 1
    assert runs[-1] == {"pylon.damping_pitch_N_m_s_rad": 0.01, "pylon.damping_yaw_N_m_s_rad": 0.01,
                        "motor.mass_kg": 0.8}                   # the nominal run, last
    n = X.shape[0]
    # bounds: 4 standard errors of a mean / a correlation from n draws (rows are identically distributed)
    assert abs(X[:, 0].mean() - 0.01) < 4 * 0.002 / math.sqrt(n / 4)
    assert X[:, 0].std() == pytest.approx(0.002, rel=0.05)
    assert X[:, 2].min() >= 0.7 and X[:, 2].max() <= 0.9
    r = np.corrcoef(X.T)
    assert abs(r[0, 1] - 0.8) < 4 * (1 - 0.64) / math.sqrt(n / 4)
    assert abs(r[0, 2]) < 4 / math.sqrt(n / 4)


def test_sobol_indices_of_a_linear_model(base):
    """y = 3 x1 + x2 with independent normals (std 1, 2): S1 = ST = 9/13 and 4/13 (closed form)."""
    x1 = UncertainInput("pylon.damping_pitch_N_m_s_rad", Distribution("normal", 0.0, 1.0), 0.0)
    x2 = UncertainInput("motor.mass_kg", Distribution("normal", 0.0, 2.0), 0.0)
    study = _study(base, [x1, x2], 1024)
    X, _ = sample_inputs(study)
    y = 3 * X[:, 0] + X[:, 1] + 20.0
    s = _sobol(study, y, np.ones(len(y), dtype=bool), [-1e9, 1e9])
    assert s["groups"] == [x1.key, x2.key]
    for i, exact in enumerate((9 / 13, 4 / 13)):
        assert abs(s["S1"][i] - exact) < max(0.05, 2 * s["S1_conf95"][i])
        assert abs(s["ST"][i] - exact) < max(0.05, 2 * s["ST_conf95"][i])


def test_calibration_covariance_gives_correlated_inputs(tmp_path):
    cal = {"fitted": {"stiffness_pitch_Nm_rad": 20.0, "damping_pitch_N_m_s_rad": 0.012},
           "covariance": {"keys": ["stiffness_pitch_Nm_rad", "damping_pitch_N_m_s_rad"],
                          "matrix": [[4.0, 0.006], [0.006, 1.6e-5]]}}
    path = tmp_path / "cal.json"
    path.write_text(json.dumps(cal))
    inputs, corr = calibration_inputs(path)
    assert [u.key for u in inputs] == ["pylon.stiffness_pitch_Nm_rad", "pylon.damping_pitch_N_m_s_rad"]
    assert inputs[0].distribution.std == pytest.approx(2.0) and inputs[1].distribution.std == pytest.approx(0.004)
    assert corr[0, 1] == pytest.approx(0.006 / (2.0 * 0.004))
    symmetric = {"symmetric": True, "fitted": {"stiffness_pitch_Nm_rad": 20.0, "stiffness_yaw_Nm_rad": 20.0},
                 "fitted_std": {"stiffness_pitch_Nm_rad": 1.0, "stiffness_yaw_Nm_rad": 1.0}}
    path.write_text(json.dumps(symmetric))
    _, corr = calibration_inputs(path)
    np.testing.assert_array_equal(corr, np.ones((2, 2)))          # one fitted value for both planes
    bad = dict(cal, covariance={"keys": ["stiffness_pitch_Nm_rad"], "matrix": [[1.0, 0.0]]})
    path.write_text(json.dumps(bad))
    with pytest.raises(ConfigError, match="covariance.matrix"):
        calibration_inputs(path)


def test_resolve_inputs_about_the_rig_values(base):
    (u,) = resolve_inputs(base, {"pylon.damping_pitch_N_m_s_rad,pylon.damping_yaw_N_m_s_rad": "lognormal:50%"},
                          "--vary")
    assert u.keys == ("pylon.damping_pitch_N_m_s_rad", "pylon.damping_yaw_N_m_s_rad")
    assert u.nominal == 0.01 and u.distribution.ppf(0.5) == pytest.approx(0.01)
    assert u.at(0.02) == {"pylon.damping_pitch_N_m_s_rad": 0.02, "pylon.damping_yaw_N_m_s_rad": 0.02}


def test_uq_on_the_demonstrator_with_its_default_uncertainty_file(capsys, tmp_path):
    """End to end on the packaged inputs (7 inputs, the minimum design of 2 x 9 runs), rigid blades."""
    code = main(["uq", "flexible_pylon", "--rigid-blades", "--samples", "18", "--jobs", "1", "--below", "12",
                 "--below", "13", "--json", "--plot", str(tmp_path)])
    d = json.loads(capsys.readouterr().out)
    assert code == 0
    assert [u["key"] for u in d["inputs"]] == [
        "propeller.blade.chord_scale", "propeller.blade.twist_scale", "propeller.airfoil.lift_slope_scale",
        "propeller.airfoil.zero_lift_shift_rad", "pylon.material.young_Pa",
        "pylon.damping_pitch_N_m_s_rad,pylon.damping_yaw_N_m_s_rad", "motor.mass_kg"]
    assert d["design"]["model_runs"] == 18 and d["study"]["done"] == 19 and not d["study"]["lost"]
    assert d["nominal"]["v_crit_m_s"] == pytest.approx(11.87, abs=0.01)     # = whirl predict --rigid-blades
    assert d["v_range_m_s"] == [7.0, 19.5]
    q = [v for v in d["v_crit"]["quantiles_m_s"].values() if v is not None]
    assert q == sorted(q) and len(q) >= 5
    p12, p13 = (b["probability"] for b in d["flutter_probability"])
    assert 0 <= p12 <= p13 <= 1
    assert d["frequency_hz"]["backward_at_v_min"]["n"] == 18
    assert len(d["sobol"]["S1"]) == 7
    assert (tmp_path / "uq.png").stat().st_size > 10000

"""Model updating of the beam from a ground test of twins whose truth differs from the starting prediction.

The full evaluation table (8 variants drawn with the benchmark's fixed seed, which the updating was not
developed on) is the slow test; the default run updates one variant of the same ranges and checks the
bad-input path. Targets (issue 11): whirl frequencies within 3 % of the truth after the ground test, V_crit
within 0.4 m/s, its 90 % interval covering the truth in at least 7 of 8 variants.
"""

from pathlib import Path

import pytest

from _scripts import load_script
from whirlrig.rig.cli import main


def bench():
    return load_script("benchmarks/model_updating.py", "model_updating_bench")


def test_one_variant(tmp_path):
    b = bench()
    v = {"clamp_stiffness_scale": 1.25, "tip_inertia_scale": 0.85, "damping_scale": 1.4, "seed": 3}
    r = b.run_case(v, str(tmp_path))
    assert r["points"] == 4
    assert r["frequency_error_updated"] < b.BOUND_FREQ
    assert r["frequency_error_updated"] < r["frequency_error_nominal"]
    assert abs(r["v_crit_updated_m_s"] - r["v_crit_true_m_s"]) < b.BOUND_V
    assert abs(r["v_crit_nominal_m_s"] - r["v_crit_true_m_s"]) > b.BOUND_V        # the update was needed
    assert r["covered"], r
    # the parameters themselves: within 3 sigma of the truth (clamp stiffness and tip inertia are correlated:
    # the split against rpm separates them only to ~15 %; frequencies and V_crit are what is well determined)
    f, sd = r["fitted"], r["fitted_std"]
    assert abs(f["tip_inertia_scale"] - 0.85) < 3 * sd["tip_inertia_scale"]
    assert abs(f["clamp_stiffness_Nm_rad"] - 1.25 / 0.005) < 3 * sd["clamp_stiffness_Nm_rad"]
    assert abs(f["modal_damping_ratio_1"] / (1.4 * 0.01553) - 1) < 0.05


@pytest.mark.slow
def test_updating_table(tmp_path):
    b = bench()
    rows = [b.run_case(v, str(tmp_path)) for v in b.variants(8)]
    s = b.summary(rows)
    assert s["max_frequency_error"] < b.BOUND_FREQ, s
    assert s["max_abs_v_crit_error_m_s"] < b.BOUND_V, s
    assert s["covered"] >= 7, rows


def test_ground_test_without_rotor_speed_steps(tmp_path, capsys):
    from whirlrig.base.config import load_rig
    from whirlrig.rig.groundtest import record_ground_test

    rig = load_rig("flexible_pylon", ["pylon.model=beam", "sim.truth.pylon_model=beam"])
    path = tmp_path / "still.mcap"
    record_ground_test(path, rig, (0.0,), dwell_s=10.0)
    rig_file = tmp_path / "beam.yaml"
    text = (Path(__file__).resolve().parents[2] / "rig" / "configs" / "flexible_pylon.yaml").read_text()
    rig_file.write_text(text.replace("  model: torsion_spring\n", "  model: beam\n"))
    code = main(["calibrate", str(path), "--rig", str(rig_file), "-o", str(tmp_path / "c.yaml")])
    err = capsys.readouterr().err
    assert code == 2
    assert err.count("\n") == 1 and "no rotor-speed steps" in err and str(path) in err
    assert not (tmp_path / "c.yaml").exists()

"""Every rig key takes one path into the model, the rotor speed included: a sweep or a map over
``operating.rotor_speed_rpm`` predicts each point at its own rotor speed, exactly as ``whirl predict``
does for that rig (the bug was every point at the first value's 1500 rpm, reported stable)."""

import json

import numpy as np
import pytest

from whirlrig.rig.cli import main

RPMS = (1500.0, 2000.0, 2500.0)
GRID = ["--v-min", "7", "--v-max", "16", "--v-step", "0.25"]


def run_json(capsys, argv):
    assert main(argv) == 0
    return json.loads(capsys.readouterr().out)


@pytest.fixture(scope="module")
def predicted():
    """`whirl predict` at each rotor speed (rigid blades), the reference (stdout captured by hand: module scope)."""
    import contextlib
    import io

    out = {}
    for rpm in RPMS:
        buf = io.StringIO()
        with contextlib.redirect_stdout(buf):
            assert main(["predict", "flexible_pylon", "--rigid-blades", "--set", f"operating.rotor_speed_rpm={rpm}",
                         "--json", *GRID]) == 0
        out[rpm] = json.loads(buf.getvalue())
    return out


def test_sweep_of_the_rotor_speed_predicts_each_point_at_its_speed(capsys, predicted):
    d = run_json(capsys, ["sweep", "flexible_pylon", "--rigid-blades", "--param",
                          "operating.rotor_speed_rpm=1500:2500:500", "--json", "--jobs", "1", *GRID])
    assert d["values"] == list(RPMS)
    assert d["rotor_speed_rpm_per_point"] == list(RPMS)
    assert d["rotor_speed_rpm"] is None                       # it differs per point
    for i, rpm in enumerate(RPMS):
        ref = predicted[rpm]
        assert ref["rotor_speed_rpm"] == rpm
        assert d["critical_mode"][i] == ref["critical_mode"]
        if ref["v_crit_m_s"] is None:
            assert d["v_crit_m_s"][i] is None
        else:
            assert d["v_crit_m_s"][i] == pytest.approx(ref["v_crit_m_s"], abs=1e-9)
        b = next(m for m in ref["modes"] if m["name"] == "backward")
        assert d["backward_max_real_part_1_s"][i] == pytest.approx(max(b["real_part_1_s"]), abs=1e-12)
    # the figures: V_crit 11.87 m/s at 2000 rpm and 12.32 m/s at 2500 rpm (rigid blades), not all alike
    assert d["v_crit_m_s"][1] == pytest.approx(11.87, abs=0.01)
    assert d["v_crit_m_s"][2] == pytest.approx(12.32, abs=0.01)


def test_rpm_flag_and_a_rotor_speed_parameter_conflict(capsys):
    assert main(["sweep", "flexible_pylon", "--rigid-blades", "--rpm", "2000", "--param",
                 "operating.rotor_speed_rpm=1500:2500:500"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--rpm" in err[0] and "operating.rotor_speed_rpm" in err[0]


def test_map_with_the_rotor_speed_on_an_axis(capsys, predicted):
    """Rotor speed on y (tracked along it), pylon length on x: each point against `whirl predict` at 12 m/s."""
    d = run_json(capsys, ["map", "flexible_pylon", "--rigid-blades", "--x", "pylon.length_m=0.125:0.135:2",
                          "--y", "operating.rotor_speed_rpm=1500:2500:3", "--v", "12", "--json", "--jobs", "1"])
    assert d["y"] == list(RPMS) and d["rotor_speed_rpm"] is None
    sig_b = np.array(d["sigma_backward_1_s"])
    rpm_grid = np.array(d["rotor_speed_rpm_grid"])
    np.testing.assert_allclose(rpm_grid, np.array(RPMS)[:, None] * np.ones((1, 2)), atol=1e-9)
    assert np.ptp(sig_b[:, 1]) > 1e-3                         # rows differ: the rotor speed is used
    i12 = 20                                                  # 7 + 20 * 0.25 = 12 m/s on the reference grid
    for iy, rpm in enumerate(RPMS):
        ref = predicted[rpm]
        b = next(m for m in ref["modes"] if m["name"] == "backward")
        f = next(m for m in ref["modes"] if m["name"] == "forward")
        assert b["v_m_s"][i12] == pytest.approx(12.0)
        assert sig_b[iy, 1] == pytest.approx(b["real_part_1_s"][i12], abs=1e-10)          # x = 0.135 m, the rig's
        assert d["sigma_forward_1_s"][iy][1] == pytest.approx(f["real_part_1_s"][i12], abs=1e-10)
        assert d["f_backward_hz"][iy][1] == pytest.approx(b["frequency_hz"][i12], abs=1e-10)
    # at 12 m/s the backward whirl is unstable at 2000 rpm (V_crit 11.87 m/s), stable at 2500 (12.32) and 1500 rpm
    assert sig_b[1, 1] > 0 and sig_b[2, 1] < 0 and sig_b[0, 1] < 0

"""The campaign on a twin whose aerodynamics the model does not hold: what the operator sees.

The twin's blade lift has Theodorsen's lag (``sim.truth.unsteady_lift=theodorsen``: its V_crit is
about 18.1 m/s), the prediction is quasi-steady, updated by the ground test at zero wind (12.05 m/s):
the ground test cannot see the aerodynamics, the tunnel steps can. Asserted: every tunnel step flags
MODEL MISMATCH; every extrapolated interval's lower end (a crossing or none in range) is below the
truth; with no crossing in range the event says so with the lower end; the campaign stops at the
prediction's margin (the smaller margin governs) and ends DONE; ``whirl analyze``'s lower end is below the
truth too. README: "When the
aerodynamics are wrong". One run of about 100 s wall: ``slow``.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from whirlrig.base.config import load_rig
from whirlrig.base.device_schema import SIM_SCHEMA, settings
from whirlrig.drivers.sim.twin import build_twin_model
from whirlrig.rig.cli import main as whirl
from whirlrig.rig.offline import analyze as analyze_recording
from whirlrig.rig.recording import RecordingReader

SET = "sim.truth.unsteady_lift=theodorsen"


def _truth_v_crit() -> float:
    """The twin's V_crit: its least-damped whirl pole crosses zero (0.05 m/s steps)."""
    rig = load_rig("flexible_pylon", [SET])
    model, _ = build_twin_model(rig, settings(SIM_SCHEMA, rig.sim))
    om = 2000.0 * math.pi / 30.0
    for v in np.arange(12.0, 30.0, 0.05):
        ev = np.linalg.eigvals(model.state_space(float(v), om).A)
        ev = ev[(ev.imag > 2 * math.pi) & (ev.imag < 12 * math.pi)]
        if min(-e.real / abs(e) for e in ev) < 0:
            return float(v)
    return math.inf


@pytest.mark.slow
def test_the_operator_sees_the_model_is_wrong_and_nothing_false(tmp_path, capsys):
    truth = _truth_v_crit()
    assert 16.0 < truth < 20.0, truth
    rec = tmp_path / "aero.mcap"
    rc = whirl(["run", "demonstrator", "--rig", "flexible_pylon", "--backend", "sim", "--fast", "--record", str(rec),
                "--no-viewer", "--status-every", "0", "--json", "--set", SET])
    out = capsys.readouterr().out
    summary = json.loads(out.strip().splitlines()[-1])
    assert rc == 0 and summary["outcome"] == "done" and summary["final_state"] == "DONE", summary
    rd = RecordingReader(rec)
    tunnel = [a for a in rd.assessments() if a.get("phase") == "tunnel"]
    assert len(tunnel) >= 10
    assert all(a["mismatch"] for a in tunnel), [a["step_index"] for a in tunnel if not a["mismatch"]]
    lows = [a["v_crit_interval_m_s"][0] for a in tunnel if a["v_crit_interval_m_s"] and a["v_crit_interval_m_s"][0]]
    assert lows and max(lows) < truth, (lows, truth)
    none_in_range = [a for a in tunnel if a["v_crit_extrapolated_m_s"] is None and a["v_crit_interval_m_s"]]
    assert none_in_range, "no step without a crossing: the case this test is for did not occur"
    events = [e["message"] for e in rd.events() if e.get("kind") == "assessment"]
    assert any("no crossing in range, above" in m for m in events)
    assert "predicted V_crit" in out and "margin" in out
    # offline (re-identified): the model's curve finds no crossing up to 19.6 m/s, the independent
    # Zimmerman-Weissenburger check crosses lower; the lower end holds both and stays below the truth
    ex = analyze_recording(rec).extrapolation
    lo = ex.interval_m_s[0]
    assert math.isfinite(lo) and lo < truth, (ex.v_crit_m_s, ex.interval_m_s, ex.message)
    assert ex.v_crit_m_s is None or ex.interval_m_s[0] <= truth <= ex.interval_m_s[1], ex.message

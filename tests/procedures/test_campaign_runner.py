"""The campaign's phases on the fake rig through the runner (issues 10, 11, 13): the checklist, the ground
test and its model update, hold points answered by a scripted operator, a note into the recording's
foxglove.Log channel and the report's operator log. Simulated time: nothing sleeps."""

from __future__ import annotations

from dataclasses import replace

from fakerig import FakeSpeedLoop, TruthAssessor, fake_prediction, make_rig
from world import campaign_plan

from whirlrig.procedures.commands import ModelUpdate
from whirlrig.procedures.events import EventKind
from whirlrig.procedures.machine import ProcedureMachine
from whirlrig.procedures.operator import ScriptedOperator
from whirlrig.procedures.runner import Runner
from whirlrig.rig.recording import LOG_TOPIC, Recorder, RecordingReader
from whirlrig.rig.report import operator_log_blocks

SECTIONS = {"checklist": {"items": ["pylon clamp torqued", "exciter armed"]},
            "ground_test": {"rotor_speeds_rpm": [0, 1000, 2000], "dwell_s": 4, "settle_time_s": 1},
            "hold_points": {"above_fraction_of_v_crit": 0.8, "timeout_s": 60}}


class FakeUpdater:
    """The ground test's model update: V_crit 11.4 -> 11.1 m/s [10.8, 11.4], from the ground assessments."""

    def __init__(self):
        self.calls = []

    def __call__(self, cmd, prior):
        self.calls.append(cmd)
        upd = replace(fake_prediction(11.1), model="updated (fake)", updated=True, v_crit_interval_m_s=(10.8, 11.4))
        return ModelUpdate(cmd.request_id, prior, upd, reason=f"{len(cmd.assessments)} ground points fitted",
                           rig_yaml="pylon: {model: beam}\n")


def test_the_campaign_with_checklist_ground_test_hold_points_and_a_note(tmp_path):
    plan = campaign_plan(SECTIONS, "safety.motor_ramp_down_s=0")
    rig = make_rig()
    op = ScriptedOperator(rig.clock, script=[(3.0, "note clamp re-torqued before the run")], auto_ack_s=1.0,
                          auto_go=["go", "go"])
    upd = FakeUpdater()
    m = ProcedureMachine(plan)
    r = Runner(m, rig, clock=rig.clock, speed_loop=FakeSpeedLoop(rig.pwm, rig.tach, rig.clock, 0.01, 0.02),
               recorder=Recorder(tmp_path / "run.mcap"), assessor=TruthAssessor(rig.twin),
               predictor=lambda c: fake_prediction(), model_updater=upd, operator=op, max_duration_s=900.0)
    res = r.run()
    assert res.outcome == "done" and res.exit_code == 0, res.reason
    # the checklist, item by item, before anything turned
    prompts = [p for _, p in op.prompts]
    assert prompts[0].startswith("Checklist 1/2: pylon clamp torqued") and prompts[1].startswith("Checklist 2/2")
    # the ground test's three windows updated the model before the tunnel steps
    assert len(upd.calls) == 1 and [a.phase for a in upd.calls[0].assessments] == ["ground"] * 3
    assert m.prediction.v_crit_m_s == 11.1 and m.prior_prediction.v_crit_m_s == 11.4
    # hold points above 0.8 x 11.1 = 8.88 m/s: before 9, 9.5 and 10 m/s; the third one answered by default 'go'
    holds = [p for p in prompts if "'go'" in p]
    assert len(holds) == 3 and holds[0].startswith("HOLD before step 4 at 9.00 m/s")
    # (the numbers of this seeded twin run; since the band is judged on the pitot's 1 s mean the tap comes
    # later in the settle and the window's mean speed is 8.98 m/s, where it was 8.97 m/s)
    assert "step 4 at 8.98 m/s: backward 0.63±0.10 %" in holds[1] and "model agrees; margin +2.12 m/s" in holds[1]
    # the recording: the note on the foxglove.Log channel, the updated prediction and rig as attachments
    rd = RecordingReader(tmp_path / "run.mcap")
    logs = [d for _, _, d in rd.raw_messages([LOG_TOPIC])]
    assert any(b"operator note" in d and b"clamp re-torqued before the run" in d for d in logs)
    assert {"prediction.json", "prediction.updated.json", "rig.updated.yaml"} <= set(rd.attachments)
    # the report's operator log: the note, both checklist items, the hold-point answers, the model update
    blocks = operator_log_blocks(rd.events())
    assert blocks and blocks[0] == ("h2", "Operator log")
    kinds = [row[2] for row in blocks[1][2]]
    assert kinds.count("note") == 1 and kinds.count("model") == 1 and kinds.count("operator") == 2 + 3
    assert any(e.kind is EventKind.MODEL for e in res.events)

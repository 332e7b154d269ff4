"""The fault matrix's campaign: the demonstrator cut short, a fault injected early, the times measured.

Each entry opens the simulated rig (``sim`` or the wire emulators), injects its fault through
the documented injection points (``whirlrig.drivers.sim.faults``) when the rotor is at speed and
the tunnel starts to rise (the first SET_SPEED), and runs the real runner to its end in
simulated time. :func:`run_entry` returns what the matrix asserts and reports: the end state,
the exit code, fault -> trip, trip -> zero command, trip -> rest (simulated seconds), and
whether the recording reads back.
"""

from __future__ import annotations

from dataclasses import dataclass

from whirlrig.base.clock import NS_PER_S
from whirlrig.drivers.rigset import open_rig_devices
from whirlrig.procedures.events import EventKind
from whirlrig.procedures.operator import ScriptedOperator
from whirlrig.procedures.plan import load_plan
from whirlrig.rig.session import with_sim_devices as _with_sim_devices
from whirlrig.rig.recording import Recorder, RecordingReader
from whirlrig.rig.wiring import build_runner
from whirlrig.base.config import load_rig

#: the demonstrator plan cut to three short steps from 7 m/s; a 12 s wait for rest (the coast-down from
#: 2000 rpm with the tunnel coming down takes 7-10 s on the twin)
MATRIX_PLAN = ["ground_test.enabled=false", "tunnel.steps.range.start_m_s=7.0", "tunnel.steps.range.stop_m_s=8.0", "acquisition.dwell_s=10",
               "tunnel.settle_time_s=2", "rotor.settle_time_s=1", "safety.rest_timeout_s=12"]


@dataclass
class Outcome:
    state: str
    exit_code: int
    trip: str | None
    fault_to_trip_s: float | None
    trip_to_first_reduced_s: float | None
    trip_to_zero_s: float | None
    zero_acked: bool
    trip_to_rest_s: float | None
    rest: str
    recording_ok: bool
    result: object
    devs: object


def run_entry(tmp_path, inject, *, backend="sim", model=None, prediction=None, plan_overrides=(),
              at_state="SET_SPEED", after_s=0.0, seed=1) -> Outcome:
    """Run the short campaign, ``inject(devs)`` ``after_s`` after the first ``at_state``."""
    rig = _with_sim_devices(load_rig("flexible_pylon"))
    plan = load_plan("demonstrator", MATRIX_PLAN + list(plan_overrides), rig=rig)
    devs = open_rig_devices(rig, backend, seed=seed, model=model)
    path = tmp_path / "run.mcap"
    rec = Recorder(path)
    runner = build_runner(rig, plan, devs, recorder=rec, operator=ScriptedOperator(devs.clock, auto_ack_s=3.0),
                          predictor=(lambda cmd: prediction) if prediction is not None else None,
                          max_duration_s=600.0)
    fired: list = []
    due: list = []

    def arm(e):
        if not due and e.kind is EventKind.TRANSITION and e.data["to"] == at_state:
            due.append(e.t_ns + int(after_s * NS_PER_S))

    def fire(now_ns):
        if due and not fired and now_ns >= due[0]:
            fired.append(now_ns)
            inject(devs)

    runner.machine.events.subscribe(arm)
    devs.clock.on_advance(fire)
    try:
        res = runner.run()
    finally:
        devs.close()
    assert fired, f"the fault was never injected (the run ended {res.final_state}: {res.reason})"
    trip_ns = None if res.trip is None else res.trip.t_ns
    try:
        rd = RecordingReader(path)
        readable = rd.report.messages > 0 and "/accel" in rd.topics()
    except Exception:  # noqa: BLE001 - reported as not recoverable
        readable = False
    st = res.stop
    return Outcome(res.final_state, res.exit_code, None if res.trip is None else res.trip.interlock,
                   None if trip_ns is None else (trip_ns - fired[0]) / NS_PER_S, st.get("first_reduced_s"),
                   st.get("zero_s"), bool(st.get("zero_acked")), st.get("rest_s"), res.rest_reason, readable,
                   res, devs)

"""A scripted ground test on the simulated rig: tunnel off, rotor-speed steps, one tap and one window each.

Recorded like ``whirl run --record`` would (the rig as an attachment, the procedure's state and window
topics), so that ``whirl calibrate`` reads it as any ground-test recording. The campaign's own ground
test (a plan phase before the tunnel steps) is built on the procedure machine later; this is the offline
one the model-updating tests and benchmark record.
"""

from __future__ import annotations

import yaml

from ..base.schema import plain_data

__all__ = ["GROUND_STEPS_RPM", "record_ground_test"]

#: rotor still, then up to the test speed (2000 rpm: thesis Chapter 4)
GROUND_STEPS_RPM = (0.0, 1000.0, 1500.0, 2000.0)




def record_ground_test(path, rig, steps_rpm=GROUND_STEPS_RPM, *, tap_N_m_s: float = 0.004, settle_s: float = 8.0,
                       dwell_s: float = 15.0, seed: int = 7):
    """Record a ground test of the twin of ``rig`` to ``path`` (MCAP); returns the twin (its truth)."""
    from ..base.bus import PROCEDURE_TOPICS, AcquisitionBus
    from ..drivers.rigset import open_rig_devices
    from ..drivers.speed_control import RotorSpeedControl, duty_map_from_motor
    from .recording import Recorder

    devs = open_rig_devices(rig, "sim", seed=seed)
    bus = AcquisitionBus()
    bus.describe("tach.rpm", devs.tach.NAMES)
    bus.describe("tunnel", devs.tunnel.NAMES)
    bus.describe("pwm.status", devs.pwm.STATUS_NAMES)
    with Recorder(path, fields=bus.fields) as rec:
        bus.subscribe(rec, name="recorder")
        rec.add_attachment("rig.yaml", yaml.safe_dump(plain_data(rig.to_dict()), sort_keys=False), "application/yaml")
        for d in (devs.pwm, devs.tach, devs.accel, devs.tunnel):
            d.open()
        clk = devs.clock
        loop = RotorSpeedControl(devs.pwm, devs.tach, clk,
                                 feedforward=duty_map_from_motor(devs.twin.motor_constants, 24.0))
        spinning = False

        def run_for(seconds):
            for _ in range(int(round(seconds / 0.02))):
                clk.sleep(0.02)
                bus.publish_many(devs.poll())
                if spinning:
                    loop.update()
                rec.tick(clk.now_ns())

        run_for(1.0)
        for i, rpm in enumerate(steps_rpm):
            if rpm > 0:
                if not spinning:
                    loop.start(rpm)
                    spinning = True
                else:
                    loop.set_target(rpm)
            run_for(settle_s if rpm > 0 else 2.0)
            rec.write_json(PROCEDURE_TOPICS["state"], clk.now_ns(), {"state": "ACQUIRE", "step": i})
            devs.twin.tap(tap_N_m_s, tap_N_m_s)
            t0 = clk.now_ns()
            run_for(dwell_s)
            t1 = clk.now_ns()
            rec.write_json(PROCEDURE_TOPICS["windows"], t1, {"request_id": i + 1, "step_index": i, "v_set_m_s": 0.0,
                                                              "t0_ns": t0, "t1_ns": t1})
            rec.write_json(PROCEDURE_TOPICS["state"], t1, {"state": "ASSESS", "step": i})
    devs.close()
    return devs.twin


def update_on_twin(rig, workdir, *, seed: int = 7, v_grid=None, rpm: float = 2000.0) -> dict:
    """One model-updating case: record a ground test of ``rig``'s twin (its ``sim`` truth), update the rig's
    model on it (``whirl calibrate``'s pipeline, :func:`whirlrig.rig.calibration.calibrate`), and compare with the twin's truth.

    Returns the true and updated V_crit with the updated one's 90 % interval, and the largest relative error
    of the backward and forward whirl frequencies over the rig's airspeed range (updated vs true model).
    """
    from pathlib import Path

    import numpy as np

    from ..base.device_schema import SIM_SCHEMA, settings
    from ..drivers.sim.twin import true_rig
    from ..predictions.model import build_model, rpm_to_rad_s
    from ..predictions.predict import predict
    from .calibration import calibrate

    work = Path(workdir)
    work.mkdir(parents=True, exist_ok=True)
    path = work / f"ground_{seed}.mcap"
    record_ground_test(path, rig, seed=seed)
    cal = calibrate(path, rig, flexible=False, rpm=rpm)
    truth = build_model(true_rig(rig, settings(SIM_SCHEMA, rig.sim)), flexible=False)
    op = rig.operating
    grid = np.arange(float(op.free_stream_min_m_s), float(op.free_stream_max_m_s) + 1e-9, 0.5)
    vgrid = np.arange(float(op.free_stream_min_m_s), 1.5 * float(op.free_stream_max_m_s) + 1e-9, 0.5) \
        if v_grid is None else v_grid
    om = rpm_to_rad_s(rpm)
    from ..predictions.updating import BeamUpdate

    updated = BeamUpdate.from_rig(rig).model(cal.result.params)
    pt, pu = predict(truth, grid, om, rpm=rpm), predict(updated, grid, om, rpm=rpm)
    pn = predict(build_model(rig, flexible=False), grid, om, rpm=rpm)
    f_err = max(float(np.max(np.abs(pu.mode(n).frequency_hz / pt.mode(n).frequency_hz - 1))) for n in ("backward", "forward"))
    f_err0 = max(float(np.max(np.abs(pn.mode(n).frequency_hz / pt.mode(n).frequency_hz - 1))) for n in ("backward", "forward"))
    v_true = predict(truth, vgrid, om, rpm=rpm).v_crit_m_s
    lo, hi = cal.v_crit_interval or (None, None)
    return {"seed": seed, "v_crit_true_m_s": v_true, "v_crit_nominal_m_s": cal.v_crit_before,
            "v_crit_updated_m_s": cal.v_crit_after, "v_crit_std_m_s": cal.v_crit_std,
            "v_crit_model_form_m_s": dict(cal.v_crit_model_form),
            "interval_90_m_s": [lo, hi], "covered": (lo is not None and v_true is not None and lo <= v_true <= hi),
            "frequency_error_nominal": f_err0, "frequency_error_updated": f_err,
            "fitted": cal.fitted, "fitted_std": cal.fitted_std, "reduced_chi2": cal.result.reduced_chi2,
            "points": len(cal.points)}

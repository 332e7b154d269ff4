"""The fault matrix of issue 9: every fault ends SAFE at rest, or UNSAFE_UNCONFIRMED with its exit code.

Each entry injects its fault through a documented injection point (``whirlrig.drivers.sim.faults``)
on the simulated rig or the wire-level emulators, when the rotor is at 2000 rpm and the tunnel
starts to rise, and asserts the end state and exit code, the time from the trip to the zero
command and to rest in simulated time, and that the recording reads back. The signals and the
full disk are real: ``whirl run`` in a subprocess, killed with ``os.kill`` or limited in file size.
The last test prints the table that README.md's "Safety" section shows.
"""

from __future__ import annotations

import json
import os
import resource
import signal
import struct
import subprocess
import sys
import threading

import pytest
from fakerig import fake_prediction
from faultmatrix import run_entry

from whirlrig.rig.cli import main as whirl
from whirlrig.rig.recording import RecordingReader

SAFE, UNSAFE = ("SAFE", 3), ("UNSAFE_UNCONFIRMED", 5)
TICK_S = 0.02
MATRIX: dict = {}          # entry -> row of the README table

# name: (inject(devs), backend, expected (state, exit code), trip, bound fault -> trip [s], what it shows)
ENTRIES = {
    "stuck output stage (90 %)": (lambda d: d.twin.faults.stuck_output(90.0), "sim", UNSAFE, "device_fault", 0.05,
                                  "the DUTY echo betrays it; the rotor runs on at 3300 rpm"),
    "setpoint bug (x1.5, echoed)": (lambda d: d.twin.faults.setpoint_bug(scale=1.5), "sim", SAFE, "device_fault",
                                    0.05, "echoed duty differs from the command"),
    "setpoint bug (x1.5, ACK lies)": (lambda d: d.twin.faults.setpoint_bug(scale=1.5, echo_applied=False), "sim",
                                      SAFE, "device_fault", 0.45, "STAT's applied duty does not follow"),
    "heartbeat stall (controller deaf 2 s)": (lambda d: d.twin.faults.controller_deaf(2.0), "sim", SAFE,
                                              "device_fault", 0.15, "4 unanswered attempts; the watchdog stops it"),
    "NAK-STATE storm (STOP refused too)": (lambda d: d.twin.faults.nak_state_storm(), "wire", SAFE, "device_fault",
                                           0.05, "STOP never acknowledged; the watchdog stops it"),
    "driver exception (RuntimeError in tach.poll)": (
        lambda d: d.twin.faults.driver_error("tach.poll", RuntimeError("injected"), once=True), "sim", SAFE,
        "device_fault", 0.05, "a driver bug trips, never a traceback"),
    "driver exception (struct.error in pwm STAT)": (
        lambda d: d.twin.faults.driver_error("pwm.stat", struct.error("injected"), once=True), "sim", SAFE,
        "device_fault", 0.15, "a driver bug trips, never a traceback"),
    "sensor status bits (node 1 sensor fault)": (lambda d: d.twin.faults.sensor_status(1, 0x02), "sim", SAFE,
                                                 "accel_status", 0.15, "flagged samples for 0.1 s"),
    "frozen sensor (node 1 counts stuck)": (lambda d: d.twin.faults.freeze(1), "sim", SAFE, "frozen_sensor", 2.05,
                                            "a constant channel while the rotor turns"),
    "tunnel held at 12 m/s": (lambda d: d.twin.faults.tunnel_held(12.0), "sim", UNSAFE, "tunnel_overspeed", 8.0,
                              "the propeller windmills: never at rest"),
    "tachometer lost": (lambda d: d.twin.set_tach_signal(False), "sim", UNSAFE, "tach_lost", 0.6,
                        "a lost signal proves no rest"),
}


@pytest.fixture(scope="module")
def prediction():
    return fake_prediction(11.9)


@pytest.mark.parametrize("name", list(ENTRIES))
def test_fault_matrix_entry(name, tmp_path, twin_model, prediction):
    inject, backend, (state, code), trip, detect_bound, shows = ENTRIES[name]
    o = run_entry(tmp_path, inject, backend=backend, model=twin_model, prediction=prediction)
    MATRIX[name] = (backend, o, shows)
    assert (o.state, o.exit_code) == (state, code), (o.result.reason, o.rest)
    assert o.trip == trip, o.result.reason
    assert 0.0 <= o.fault_to_trip_s <= detect_bound + TICK_S, o.fault_to_trip_s
    # the motor first: STOP (no ramp in the plan) in the very tick of the trip
    assert o.trip_to_first_reduced_s == 0.0 and o.trip_to_zero_s == 0.0
    if state == "SAFE":
        assert 2.0 < o.trip_to_rest_s < 12.0 and "(tachometer)" in o.rest and "(pitot)" in o.rest
    else:
        assert o.trip_to_rest_s is None and "not confirmed at rest 12 s after the stop" in o.rest
    assert o.recording_ok


# ------------------------------------------------------------------ real signals and a full disk: subprocesses

# short, and the prediction on rigid blades (no shape functions): these processes test the stop, not the model;
# no ground test, so that the signals and the full disk come with the rotor at 2000 rpm in the tunnel steps (the
# scenario of the matrix: the default campaign now begins with a ground test at 0-2000 rpm, issue 11)
SHORT = ["--set", "plan.ground_test.enabled=false", "--set", "plan.tunnel.steps.range.start_m_s=7.0", "--set", "plan.tunnel.steps.range.stop_m_s=8.0",
         "--set", "plan.rotor.settle_time_s=1", "--set", "plan.safety.rest_timeout_s=20",
         *[x for k in ("in_plane_h", "traction_w", "out_of_plane_v", "torsion_t")
           for x in ("--set", f"model.shape_functions.{k}=0")]]


def _whirl_run(tmp_path, tag, backend, *extra, preexec=None):
    rec = tmp_path / f"{tag}.mcap"
    env = dict(os.environ, OPENBLAS_NUM_THREADS="1", PYTHONUNBUFFERED="1")
    cmd = [sys.executable, "-m", "whirlrig.rig.cli", "run", "demonstrator", "--rig", "flexible_pylon", "--backend",
           backend, "--fast", "--seed", "1", "--record", str(rec), "--status-every", "0", "--json", *SHORT, *extra]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env,
                            preexec_fn=preexec, cwd=tmp_path)
    lines, errs, ready = [], [], threading.Event()

    def read():
        for line in proc.stdout:
            lines.append(line)
            if "SPIN_UP -> SET_SPEED" in line:                 # the rotor is at 2000 rpm
                ready.set()
        ready.set()

    reader = threading.Thread(target=read, daemon=True)
    reader.start()
    reader.errs = errs
    threading.Thread(target=lambda: errs.extend(proc.stderr), daemon=True).start()
    return proc, rec, lines, ready, reader


def _limit_file_size(limit_bytes: int):
    def pre():
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)           # a write past the limit fails (EFBIG), as on a full disk
        resource.setrlimit(resource.RLIMIT_FSIZE, (limit_bytes, limit_bytes))
    return pre


# the second signal skipping the ramp is tested in process (tests/procedures/test_runner_safety.py)
SIGNALS = {"SIGINT": (signal.SIGINT,), "SIGTERM": (signal.SIGTERM,), "SIGHUP": (signal.SIGHUP,),
           "SIGQUIT": (signal.SIGQUIT,)}
# SIGINT (Ctrl-C) in the default run; SIGTERM, SIGHUP and SIGQUIT (about 8 s of CPU each) are the slow test: the
# four go through one code path (base/signals.py: one SignalLatch handler installed for all STOP_SIGNALS, the
# runner reads its count), and only the number in the exit code (128 + n) differs; every signal's SAFE stop and
# exit code are also checked in process in the default run (tests/procedures/test_runner_safety.py,
# test_every_stop_signal_goes_safe_with_its_exit_code)
DEFAULT_SIGNALS = ("SIGINT",)


def _signals_and_full_disk(tmp_path, signals, disk: bool):
    """``whirl run`` processes at once (wall time): one per stop signal in ``signals``, and one on a full disk."""
    runs = {}
    for name in signals:
        runs[name] = _whirl_run(tmp_path, name, "wire") + (SIGNALS[name],)
    finish = list(runs.items())
    if disk:
        finish.append(("disk full", _whirl_run(tmp_path, "full", "sim", preexec=_limit_file_size(400_000)) + ((),)))
    for name, (proc, rec, lines, ready, reader, sigs) in runs.items():
        assert ready.wait(120), f"{name}: the run never reached SET_SPEED: {''.join(lines)}"
        proc.send_signal(sigs[0])
    results = {}
    for name, (proc, rec, lines, ready, reader, sigs) in finish:
        try:
            proc.wait(timeout=180)
        finally:
            if proc.poll() is None:
                proc.kill()
        reader.join(10)
        threading.Event().wait(0.2)                             # the stderr reader's last lines
        err = "".join(reader.errs)
        out = "".join(lines)
        summary = json.loads(out.strip().splitlines()[-1])
        results[name] = (proc.returncode, summary, err, rec)
    for name, (rc, s, err, rec) in results.items():
        sigs = SIGNALS.get(name, ())
        want = 128 + int(sigs[0]) if sigs else 3
        assert rc == want, (name, rc, err[-2000:])
        assert s["final_state"] == "SAFE" and s["stop"]["rest_s"] is not None, (name, s)
        assert "rig SAFE" in err and "stop: trip -> first reduced command" in err, err
        if name == "disk full":
            assert s["trip"] == "recording" and "File too large" in s["reason"], s
            assert s["stop"]["rest_s"] > 2.0, s                   # the disk filled with the rotor spinning
            assert not RecordingReader(rec).complete                          # cut where the disk filled
            out = tmp_path / "recovered.mcap"
            assert whirl(["recover", str(rec), "-o", str(out)]) == 0
            rd = RecordingReader(out)
            assert rd.complete and rd.batch("/accel")[0].size > 1000 and "run" in rd.metadata
        else:
            rd = RecordingReader(rec)
            assert rd.complete and rd.metadata["outcome"]["outcome"] == "interrupted"
            assert s["trip"] == "interrupt" and s["stop"]["zero_acked"] and s["stop"]["zero_s"] == 0.0, s
        MATRIX[name] = ("wire" if sigs else "sim", s, "the run's own process")


def test_every_signal_and_a_full_disk_end_safe_in_a_real_process(tmp_path):
    """One test, two `whirl run` processes at once (wall time): SIGINT and a full disk."""
    _signals_and_full_disk(tmp_path, DEFAULT_SIGNALS, disk=True)


@pytest.mark.slow
def test_the_other_stop_signals_end_safe_in_a_real_process(tmp_path):
    """SIGTERM, SIGHUP and SIGQUIT, the same checks (their path is the default test's: one handler for every stop
    signal)."""
    _signals_and_full_disk(tmp_path, [n for n in SIGNALS if n not in DEFAULT_SIGNALS], disk=False)


def test_zz_the_matrix_table(capsys):
    if len(MATRIX) < len(ENTRIES):
        pytest.skip("needs the matrix entries of this module to have run")

    def f(x):
        return "--" if x is None else f"{x:.2f}"

    rows = ["| fault | backend | end state (exit) | trip | fault -> trip s | trip -> zero command s | "
            "trip -> rest s |", "| --- | --- | --- | --- | --- | --- | --- |"]
    for name, (backend, o, shows) in MATRIX.items():
        if isinstance(o, dict):
            st = o["stop"]
            rows.append(f"| {name} | {backend} | {o['final_state']} ({o['exit_code']}) | {o['trip']} | -- | "
                        f"{f(st['zero_s'])} | {f(st['rest_s'])} |")
        else:
            rows.append(f"| {name} | {backend} | {o.state} ({o.exit_code}) | {o.trip} | {f(o.fault_to_trip_s)} | "
                        f"{f(o.trip_to_zero_s)}{'' if o.zero_acked else ' (not acknowledged)'} | "
                        f"{f(o.trip_to_rest_s)} |")
    with capsys.disabled():
        print("\n" + "\n".join(rows))
    assert rows

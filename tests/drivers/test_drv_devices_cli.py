"""``whirl devices``: lists the devices and streams readings (sim and wire), JSON output."""

from __future__ import annotations

import json

import pytest

from whirlrig.rig.cli import main


@pytest.mark.parametrize("backend", ["sim", "wire"])
def test_devices_json(capsys, backend):
    rc = main(["devices", "flexible_pylon", "--backend", backend, "--seconds", "4", "--interval", "1",
               "--rpm", "2000", "--tunnel", "6", "--json"])
    assert rc == 0
    out = json.loads(capsys.readouterr().out)
    assert [d["name"] for d in out["devices"]] == ["pwm", "tach", "accel", "tunnel"]
    want = {"sim": "sim", "wire": "serial"}[backend]
    assert out["devices"][0]["backend"] == want and out["devices"][2]["backend"] == ("sim" if backend == "sim" else "can")
    assert len(out["readings"]) == 4
    last = out["readings"][-1]
    assert last["tach_state"] == "ok" and abs(last["rpm"] - 2000.0) < 20.0
    assert last["accel_samples"] == 500
    assert out["health"]["accel"]["lost_samples"] == 0 and out["health"]["pwm"]["frames_bad"] == 0


def test_devices_table(capsys):
    assert main(["devices", "rigid_pylon_springs", "--seconds", "1"]) == 0
    text = capsys.readouterr().out
    assert "tach" in text and "sim://" in text and "lost" in text     # idle rotor: tach lost, never a stale rpm


def test_devices_needs_a_devices_section(capsys):
    assert main(["devices", "gaudemaris_test_case"]) == 2
    assert "devices" in capsys.readouterr().err

"""The devices: and sim: sections of the rig file."""

from __future__ import annotations

import pytest

from whirlrig.base.device_schema import SIM_SCHEMA, TACH_SCHEMA, settings
from whirlrig.base.config import load_rig
from whirlrig.base.errors import ConfigError
from whirlrig.drivers.rigset import check_device_urls, open_rig_devices
from whirlrig.rig.cli import main as whirl


@pytest.mark.parametrize("name", ["flexible_pylon", "rigid_pylon_springs"])
def test_rig_files_have_sim_devices(name):
    rig = load_rig(name)
    assert {k: rig.devices[k].url for k in ("pwm", "tach", "accel", "tunnel")} == dict.fromkeys(
        ("pwm", "tach", "accel", "tunnel"), "sim://")
    assert rig.devices.tach.magnets_per_rev == 3
    assert len(rig.devices.accel.nodes) == 2
    assert rig.devices.pwm.motor.back_emf_V_s_rad == pytest.approx(0.0382)
    assert rig.sim.tunnel.turbulence_intensity == pytest.approx(0.0015)      # Table 5.1


def test_sections_are_optional():
    rig = load_rig("gaudemaris_test_case")
    assert rig.devices is None and rig.sim is None
    s = settings(SIM_SCHEMA, None)
    assert s.seed == 0 and s.tach.jitter_s == pytest.approx(20e-6) and s.whirl.amplitude_limit_rad == 0.05


def test_bad_url_scheme_names_file_and_key(capsys):
    # the schema (layer 1) checks the form scheme://...; the scheme is checked against the driver
    # registry where the devices are built (plug-ins add schemes), with the same message
    rig = load_rig("flexible_pylon", ["devices.accel.url=serial:///dev/ttyUSB0"])
    with pytest.raises(ConfigError, match=r"flexible_pylon.yaml.*devices\.accel\.url.*scheme is one of sim, can"):
        check_device_urls(rig)
    with pytest.raises(ConfigError, match=r"devices\.accel\.url.*scheme is one of sim, can"):
        open_rig_devices(rig, "sim")
    with pytest.raises(ConfigError, match=r"devices\.tunnel\.url.*one of sim, serial, manual.*did you mean 'serial://'"):
        check_device_urls(load_rig("flexible_pylon", ["devices.tunnel.url=serail:///dev/ttyUSB0"]))
    with pytest.raises(ConfigError, match=r"devices\.pwm\.url.*expected a device URL scheme://"):
        load_rig("flexible_pylon", ["devices.pwm.url=/dev/ttyACM0"])
    for argv in (["devices", "flexible_pylon"], ["run", "demonstrator", "--rig", "flexible_pylon", "--fast"]):
        assert whirl([*argv, "--set", "devices.accel.url=cann://socketcan/can0"]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and "key 'devices.accel.url'" in err[0] and "did you mean 'can://'?" in err[0], err


def test_typo_and_range_errors():
    with pytest.raises(ConfigError, match="did you mean 'stiffness_scale'"):
        load_rig("flexible_pylon", ["sim.stifness_scale=0.9"])
    with pytest.raises(ConfigError, match=r"axis_signs"):
        load_rig("flexible_pylon", ["devices.accel.nodes=[{node_id: 1, position_m: 0.1, axis_signs: [1, 2, 1]}]"])
    with pytest.raises(ConfigError, match=r"devices\.pwm\.max_duty_percent"):
        load_rig("flexible_pylon", ["devices.pwm.max_duty_percent=120"])


def test_override_and_defaults_fill():
    rig = load_rig("flexible_pylon", ["sim.stiffness_scale=0.9", "devices.tach.average_revs=2"])
    assert rig.sim.stiffness_scale == 0.9
    t = settings(TACH_SCHEMA, rig.devices.tach)
    assert t.average_revs == 2 and t.max_rpm == 9000.0

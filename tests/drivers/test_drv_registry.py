"""Backends by URL: parsing, the lazy registry and its errors."""

from __future__ import annotations

import subprocess
import sys

import pytest

from whirlrig.drivers.registry import backend_class, known_schemes, open_device
from whirlrig.drivers.url import parse_url
from whirlrig.base.clock import SimClock
from whirlrig.base.errors import DeviceInitError, DeviceIOError


def test_parse_urls():
    u = parse_url("serial:///dev/ttyACM0?baud=115200&retries=2", "pwm")
    assert (u.scheme, u.path, u.get_int("baud"), u.get_int("retries")) == ("serial", "/dev/ttyACM0", 115200, 2)
    c = parse_url("can://socketcan/can0?bitrate=500000", "accel")
    assert (c.scheme, c.host, c.path) == ("can", "socketcan", "/can0")
    assert parse_url("sim://", "tach").scheme == "sim"


def test_bad_urls_name_the_device():
    with pytest.raises(DeviceInitError, match="device 'pwm'.*not a device URL"):
        parse_url("/dev/ttyACM0", "pwm")
    with pytest.raises(DeviceInitError, match="device 'pwm'.*baud"):
        parse_url("serial:///dev/x?baud=fast", "pwm").get_int("baud")
    with pytest.raises(DeviceInitError, match="given twice"):
        parse_url("serial:///dev/x?baud=1&baud=2", "pwm")


def test_unknown_scheme_lists_the_known_ones():
    with pytest.raises(DeviceInitError) as e:
        open_device("pwm", "ftp://host/x", None, SimClock(), name="pwm")
    msg = str(e.value)
    assert "device 'pwm'" in msg and "ftp" in msg and "serial, sim" in msg


def test_scheme_without_backend_for_kind():
    with pytest.raises(DeviceInitError, match="known schemes for accel: can, sim"):
        open_device("accel", "serial:///dev/ttyUSB0", None, SimClock(), name="accel")
    assert known_schemes("tunnel") == ["manual", "serial", "sim"]
    with pytest.raises(ValueError):
        backend_class("motor", "sim")


def test_sim_needs_the_twin():
    with pytest.raises(DeviceInitError, match="needs the simulated rig"):
        open_device("pwm", "sim://", None, SimClock())


def test_unknown_url_parameter():
    with pytest.raises(DeviceInitError, match="unknown parameter.*speed"):
        open_device("tach", "sim://?speed=3", None, SimClock())


def test_importing_drivers_loads_no_vendor_code():
    code = ("import sys, whirlrig.drivers, whirlrig.drivers.rigset, whirlrig.drivers.backends.sim; "
            "print('serial' in sys.modules, 'can' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.split()
    assert out == ["False", "False"]


def test_serial_open_failure_is_a_device_init_error():
    with pytest.raises(DeviceInitError, match="device 'pwm'.*cannot open serial port /dev/nonexistent"):
        open_device("pwm", "serial:///dev/nonexistent-whirl?baud=115200", None, SimClock(), name="pwm")
    with pytest.raises(DeviceInitError, match="baud rate 12345"):
        open_device("pwm", "serial:///dev/null?baud=12345", None, SimClock())


def test_lifecycle_after_close(sim_rig):
    devs = sim_rig()
    devs.pwm.close()
    devs.pwm.close()                       # twice is fine
    with pytest.raises(DeviceIOError, match="device 'pwm'.*not open"):
        devs.pwm.set_duty(10.0)
    with pytest.raises(DeviceIOError):
        devs.tach.close() or devs.tach.poll()

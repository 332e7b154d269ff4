"""Drivers for the rig's devices (thesis Chapter 5), with backends chosen by URL.

* ``api.py`` - the capability Protocols the rest of the package codes against;
* ``registry.py`` - ``open_device(kind, url, cfg, clock, twin=None, name=None)``;
* ``rigset.py`` - ``open_rig_devices(rig, backend='sim'|'wire'|'hardware', clock, seed)``;
* ``pwm.py``, ``tach.py``, ``accel.py``, ``tunnel.py`` - one base class per device kind;
* ``backends/`` - ``sim``, ``serial``, ``can``, ``manual`` (imported only when used);
* ``sim/`` - the digital twin and the wire-level emulators;
* ``speed_control.py`` - the PI rotor-speed loop above the drivers.

Importing this package loads neither pyserial nor python-can.
"""

from .registry import KINDS, known_schemes, open_device
from .rigset import RigDevices, open_rig_devices

__all__ = ["KINDS", "known_schemes", "open_device", "open_rig_devices", "RigDevices"]

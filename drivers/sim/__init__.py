"""The digital twin (simulated rig) and the wire-level device emulators.

``RigTwin`` (twin.py) is the one physics object every simulated device reads;
``wire.py`` puts it behind the real protocols (pty serial pairs, python-can's
virtual bus) for hardware-in-the-loop tests.
"""

from .twin import RigTwin, build_twin_model, true_rig

__all__ = ["RigTwin", "build_twin_model", "true_rig"]

"""Device capabilities: the contract between drivers and their users.

The procedure, the recorder and the CLI only see these small Protocols
(Bluesky-style capabilities), never a backend class. A backend is chosen by
URL in the rig file (``sim://``, ``serial:///dev/ttyACM0?baud=115200``,
``can://socketcan/can0``, ``can://virtual/rig``, ``manual://``) through
:func:`whirlrig.drivers.registry.open_device`.

Every method that talks to a device has a timeout and raises
:class:`~whirlrig.base.errors.DeviceTimeout` / ``DeviceIOError`` naming the
device; parsers count and skip corrupt frames instead of raising.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Mapping, Protocol, runtime_checkable

from ..base.samples import Sample, SampleBatch

__all__ = [
    "Device",
    "SpeedController",
    "Tachometer",
    "Accelerometers",
    "Tunnel",
    "PwmStatus",
    "TachReading",
    "TunnelReading",
    "DeviceHealth",
]


@dataclass(frozen=True)
class DeviceHealth:
    """Counters every driver keeps (shown by ``whirl devices`` and checked by interlocks)."""

    name: str
    connected: bool
    frames_ok: int = 0
    frames_bad: int = 0          # garbage, checksum failures, truncated frames (counted, skipped)
    timeouts: int = 0
    retries: int = 0
    reconnects: int = 0
    lost_samples: int = 0        # sample-counter gaps (accelerometers)
    error_frames: int = 0        # CAN error frames
    last_error: str = ""
    last_rx_ns: int = -1         # device time of the last good frame
    # added with issue 4 (defaults keep older callers valid):
    state: str = ""              # backend-specific summary: "ok", "lost", "bus_off", "watchdog", "closed", ...
    counters: Mapping[str, int] = field(default_factory=dict)   # other counters (glitches, stale replies, ...)


@dataclass(frozen=True)
class PwmStatus:
    t_ns: int
    duty_percent: float          # duty the controller applies now
    enabled: bool
    supply_V: float | None = None
    current_A: float | None = None
    heartbeat_ok: bool = True    # False once the controller's watchdog dropped the PWM
    # added with issue 4: the driver-side view (after the slew-rate limit)
    target_percent: float | None = None      # duty asked for by set_duty()
    commanded_percent: float | None = None   # duty last sent (slew-limited ramp towards the target)


@dataclass(frozen=True)
class TachReading:
    t_ns: int                    # device time of the last pulse used
    rpm: float | None            # None when state != "ok": never a stale rpm
    state: str                   # "ok" | "lost" | "starting"
    glitches: int = 0            # pulses rejected as too early
    pulses: int = 0
    # added with issue 9: an upper bound of the rotor speed the tachometer proves (drivers/tach.py,
    # "Proof of rest"): the estimate while "ok"; after a slowing revolution, 60 / (m x silence);
    # None when nothing is proven (a silent device, or a signal lost at speed): unknown, never "at rest"
    rpm_bound: float | None = None


@dataclass(frozen=True)
class TunnelReading:
    t_ns: int
    speed_m_s: float             # measured (pitot)
    setpoint_m_s: float
    dp_Pa: float | None = None
    density_kg_m3: float | None = None
    # added with issue 4: mean speed over the settle window is within tolerance of the setpoint
    settled: bool = False


@runtime_checkable
class Device(Protocol):
    name: str

    def open(self) -> None: ...

    def close(self) -> None: ...          # safe to call twice

    def health(self) -> DeviceHealth: ...

    def poll(self) -> list[Sample | SampleBatch]:
        """Read everything that arrived since the last call (non-blocking), as samples."""
        ...


@runtime_checkable
class SpeedController(Device, Protocol):
    """PWM motor speed controller (serial)."""

    def set_duty(self, duty_percent: float) -> None:
        """Command a duty cycle 0-100 %; the driver applies its slew-rate limit."""
        ...

    def enable(self, on: bool) -> None: ...

    def heartbeat(self) -> None:
        """Tell the controller the host is alive; without it the PWM drops to 0."""
        ...

    def status(self) -> PwmStatus: ...

    def stop(self) -> bool | None:
        """Immediate duty 0 and disable, bypassing the slew limit (safety path).

        False while the STOP is unanswered (asynchronous retries: call again); True or None
        once it was acknowledged."""
        ...


@runtime_checkable
class Tachometer(Device, Protocol):
    """Magnetic tachometer, 3 pulses per revolution, device-timestamped pulses."""

    def reading(self) -> TachReading: ...


@runtime_checkable
class Accelerometers(Device, Protocol):
    """Accelerometers on the motor support (CAN): pitch and yaw angular accelerations."""

    def channels(self) -> tuple[str, ...]: ...


@runtime_checkable
class Tunnel(Device, Protocol):
    """Wind tunnel: speed setpoint and pitot-measured speed."""

    def set_speed(self, v_m_s: float) -> None: ...

    def reading(self) -> TunnelReading: ...

    def minimum_speed_m_s(self) -> float: ...

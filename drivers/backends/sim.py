"""``sim://`` backends: the devices of the digital twin, in process.

They implement only the narrow hook of their device kind and go through the
same firmware objects as the wire emulators, so a request the real controller
would refuse is refused here too (``sim://`` validates like hardware).
URL parameters: none.
"""

from __future__ import annotations

from ...base.errors import DeviceTimeout
from ..accel import AccelDriver, FrameBlock
from ..framing import Nak
from ..pwm import PwmDriver
from ..tach import TachDriver
from ..tunnel import TunnelDriver

__all__ = ["SimPwm", "SimTach", "SimAccelerometers", "SimTunnel"]


def _check_reply(device: str, fields: tuple, reply: tuple) -> tuple:
    if reply[0] == "ACK":
        return tuple(reply[2:])
    raise Nak(device, fields, reply[1] if len(reply) > 1 else "?", reply[2] if len(reply) > 2 else "")


class SimPwm(PwmDriver):
    def _connect(self) -> None:
        self._need_twin()

    def _exchange(self, fields: tuple, *, seq=None, attempts=None, timeout_s=None) -> tuple:
        twin = self._need_twin()
        twin.faults.raise_if("pwm." + fields[0].lower())
        with twin.lock:
            reply = twin.pwm_fw.handle(fields, self.clock.now_ns())
        if reply is None:                  # the firmware did not hear it (a fault injected on the link)
            self._count("timeouts")
            raise DeviceTimeout(self.name, f"{','.join(fields)}: no reply (sim://)")
        self._count("frames_ok")
        return _check_reply(self.name, fields, reply)


class SimTach(TachDriver):
    def _connect(self) -> None:
        self._need_twin()

    def _read_pulses(self):
        twin = self._need_twin()
        twin.faults.raise_if("tach.poll")
        return twin.take_pulses()


class SimAccelerometers(AccelDriver):
    """URL parameter ``frames=1``: go through the CAN frame encoding and decoding (as on the
    bus) instead of the aligned-rows fast path; the samples are the same."""

    URL_PARAMS = frozenset({"frames"})

    def _connect(self) -> None:
        twin = self._need_twin()
        twin.take_accel()            # start with a fresh stream, as after a bus connect
        self._frames = self.url.get_bool("frames", False)

    def _read_frames(self) -> FrameBlock:
        twin = self._need_twin()
        twin.faults.raise_if("accel.poll")
        return twin.faults.apply_frames(twin.take_accel_frames())

    def _read_rows(self):
        if self._frames:
            return None
        twin = self._need_twin()
        twin.faults.raise_if("accel.poll")
        idx, raw, status = twin.take_accel()
        raw, status = twin.faults.apply_rows([n.node_id for n in twin.nodes], raw, status)
        return idx, twin.accel_time_us(idx), raw, status


class SimTunnel(TunnelDriver):
    def _open_internal(self) -> None:
        twin = self._need_twin()
        twin.take_dp()

    def _send_setpoint(self, v_m_s: float) -> None:
        twin = self._need_twin()
        fields = ("SET", f"{v_m_s:.3f}")
        with twin.lock:
            reply = twin.tunnel_fw.handle(fields, self.clock.now_ns())
        _check_reply(self.name, fields, reply)

    def _read_dp(self):
        twin = self._need_twin()
        twin.faults.raise_if("tunnel.poll")
        return twin.take_dp()

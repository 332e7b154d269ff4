"""Fault injection on the simulated rig: one documented entry point per fault of the safety matrix.

Every simulated rig has one :class:`SimFaults` (``twin.faults``). Its methods set the
injection points of the firmware, the tunnel physics and the simulated sensors; the
same faults act on the ``sim://`` backends and on the wire-level emulators
(``--backend wire``), because both read the same firmware and sensor streams.

=======================  =====================================================  ==========================
fault                    what it does                                           injection point
=======================  =====================================================  ==========================
stuck output stage       the motor gets a fixed duty whatever the controller    ``PwmFirmware.stuck_output_percent``
                         is told (a shorted switch); STAT reports it
setpoint bug             the controller applies ``duty * scale + offset``;       ``PwmFirmware.duty_scale``,
                         echoes the applied duty, or the commanded one           ``duty_offset_percent``, ``echo_applied``
heartbeat stall          the controller hears nothing for a while (cable,       ``PwmFirmware.deaf_until_ns``
                         host hang): its watchdog drops the PWM
NAK-STATE storm          every request refused with NAK,STATE, STOP too         ``PwmFirmware.nak_state_left``
tunnel held high         the tunnel stays at a speed whatever its setpoint      ``TunnelPhysics.held_m_s``
sensor status bits       status bits OR-ed into every sample of a node          :attr:`SimFaults.accel_status`
                         (0x02 sensor fault, 0x04 FIFO overflow)
frozen sensor            a node's counts stay at their value                    :attr:`SimFaults.frozen_nodes`
driver exceptions        a sim backend call raises (a driver bug)               :attr:`SimFaults.driver_errors`
tach stream faults       (wire) duplicated / backward frame numbers             ``wire.TachStreamEmulator.faults``
=======================  =====================================================  ==========================

Disk full and the signals are injected from outside the rig (a file size limit on the
recording process, ``os.kill``): see ``tests/rig/test_fault_matrix.py``.
"""

from __future__ import annotations

from typing import Any

import numpy as np

__all__ = ["SimFaults"]


class SimFaults:
    """The fault-injection points of one simulated rig (module docstring)."""

    def __init__(self, twin: Any):
        self._twin = twin
        self.accel_status: dict[int, int] = {}          # node id -> status bits OR-ed into its samples
        self.frozen_nodes: set[int] = set()             # node ids whose counts are frozen
        self._frozen_counts: dict[int, np.ndarray] = {}     # rows path: the held counts (3,)
        self._frozen_bytes: dict[int, np.ndarray] = {}      # frame path: the held payload bytes 2-7
        self.driver_errors: dict[str, BaseException] = {}   # "tach.poll", "pwm.stat", ... -> raised on each call
        self._once: set[str] = set()

    # -- controller ------------------------------------------------------------------------------
    def stuck_output(self, duty_percent: float | None) -> None:
        """The output stage is stuck at ``duty_percent`` (None: repaired)."""
        self._twin.pwm_fw.stuck_output_percent = None if duty_percent is None else float(duty_percent)

    def setpoint_bug(self, scale: float = 1.0, offset_percent: float = 0.0, echo_applied: bool = True) -> None:
        """The controller applies ``duty * scale + offset``; its ACK echoes the applied duty
        (``echo_applied``) or lies with the commanded one."""
        fw = self._twin.pwm_fw
        fw.duty_scale, fw.duty_offset_percent, fw.echo_applied = float(scale), float(offset_percent), bool(echo_applied)

    def controller_deaf(self, seconds: float) -> None:
        """The controller hears no frame for ``seconds`` from now (its watchdog runs on)."""
        self._twin.pwm_fw.deaf_until_ns = self._twin.clock.now_ns() + int(round(seconds * 1e9))

    def nak_state_storm(self, requests: int = 10 ** 9) -> None:
        """Refuse the next ``requests`` requests with NAK,STATE (STOP included)."""
        self._twin.pwm_fw.nak_state_left = int(requests)

    # -- tunnel ----------------------------------------------------------------------------------
    def tunnel_held(self, v_m_s: float | None) -> None:
        """The tunnel holds ``v_m_s`` whatever its setpoint (None: repaired)."""
        self._twin.tunnel.held_m_s = None if v_m_s is None else float(v_m_s)

    # -- sensors -----------------------------------------------------------------------------------
    def sensor_status(self, node_id: int, bits: int) -> None:
        """OR ``bits`` into the status byte of every sample of ``node_id`` (0: clear)."""
        if bits:
            self.accel_status[int(node_id)] = int(bits)
        else:
            self.accel_status.pop(int(node_id), None)

    def freeze(self, node_id: int, frozen: bool = True) -> None:
        """Freeze the counts of ``node_id`` at their next value (a stuck sensor or gateway)."""
        if frozen:
            self.frozen_nodes.add(int(node_id))
        else:
            self.frozen_nodes.discard(int(node_id))
            self._frozen_counts.pop(int(node_id), None)
            self._frozen_bytes.pop(int(node_id), None)

    def driver_error(self, where: str, error: BaseException | None, once: bool = False) -> None:
        """Make the sim backend's ``where`` (``tach.poll``, ``accel.poll``, ``tunnel.poll``,
        ``pwm.<command>`` such as ``pwm.stat``) raise ``error`` on every call, or on the next
        one only (``once``); None clears it."""
        self._once.discard(where)
        if error is None:
            self.driver_errors.pop(where, None)
            return
        self.driver_errors[where] = error
        if once:
            self._once.add(where)

    # -- applied by the backends -------------------------------------------------------------------
    def raise_if(self, where: str) -> None:
        err = self.driver_errors.get(where)
        if err is not None:
            if where in self._once:
                self._once.discard(where)
                del self.driver_errors[where]
            raise err

    @property
    def active(self) -> bool:
        return bool(self.accel_status or self.frozen_nodes)

    def apply_rows(self, node_ids, raw: np.ndarray, status: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Aligned rows (the in-process fast path): counts (n, k, 3), status (n, k)."""
        if not self.active or raw.shape[0] == 0:
            return raw, status
        raw, status = raw.copy(), status.copy()
        for j, nid in enumerate(node_ids):
            nid = int(nid)
            if nid in self.accel_status:
                status[:, j] |= self.accel_status[nid]
            if nid in self.frozen_nodes:
                held = self._frozen_counts.setdefault(nid, raw[0, j, :].copy())
                raw[:, j, :] = held
        return raw, status

    def apply_frames(self, block):
        """CAN data frames (the frame path and the CAN emulator): status byte and counts of each node."""
        if not self.active or len(block) == 0:
            return block
        from ..accel import DATA_ID_BASE, FrameBlock

        data = block.data.copy()
        for nid in set(self.accel_status) | self.frozen_nodes:
            sel = np.nonzero(block.ids == DATA_ID_BASE + nid)[0]
            if not sel.size:
                continue
            if nid in self.accel_status:
                data[sel, 1] |= np.uint8(self.accel_status[nid])
            if nid in self.frozen_nodes:
                held = self._frozen_bytes.setdefault(nid, data[sel[0], 2:8].copy())
                data[sel, 2:8] = held
        return FrameBlock(block.ids, data, block.dlc)

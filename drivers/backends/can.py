"""``can://`` backend: the accelerometer frames of drivers/accel.py over python-can.

URL: ``can://<interface>/<channel>`` (``can://socketcan/can0``, ``can://virtual/rig``,
``can://pcan/PCAN_USBBUS1``). Parameters: ``bitrate`` (default from the rig file),
``reader`` (``notifier``: a python-can Notifier thread receives into a queue, the
default for hardware interfaces; ``poll``: frames are drained in ``poll()``, the
default for ``virtual`` so tests are deterministic), ``reconnect`` (1: after a
bus-off or interface error, the next ``poll()`` re-opens the bus).

Errors are surfaced, never swallowed: python-can's Notifier stops its thread on
an exception unless a listener handles ``on_error``; :class:`_Listener` does, and
keeps the exception, which the next ``poll()`` raises as ``DeviceIOError`` (from
the original). Error frames are counted (``error_frames``); an error frame with
the bus-off class (socketcan ``CAN_ERR_BUSOFF`` = 0x40 in the id) or a
``BusState.ERROR`` raises ``DeviceIOError`` ("bus-off").
"""

from __future__ import annotations

import threading
from collections import deque

import can

from ...base.errors import DeviceInitError, DeviceIOError
from ..accel import DATA_ID_BASE, MAX_NODE, TIME_ID_BASE, AccelDriver, FrameBlock
from ..base import cfg_get

__all__ = ["CanAccelerometers", "CAN_ERR_BUSOFF", "CAN_ERR_CRTL"]

CAN_ERR_CRTL = 0x04      # controller problems (error passive, overflow)
CAN_ERR_BUSOFF = 0x40


class _Listener(can.Listener):
    """Receives frames into a queue (thread-safe deque) and keeps the first error."""

    def __init__(self):
        self.queue: deque = deque()
        self.error: BaseException | None = None
        self.received = threading.Event()

    def on_message_received(self, msg: can.Message) -> None:
        self.queue.append(msg)
        self.received.set()

    def on_error(self, exc: Exception) -> None:
        if self.error is None:
            self.error = exc
        self.received.set()

    def stop(self) -> None:
        pass


class CanAccelerometers(AccelDriver):
    URL_PARAMS = frozenset({"bitrate", "reader", "reconnect"})

    def __init__(self, *a, **k):
        super().__init__(*a, **k)
        u = self.url
        self.interface = u.host
        self.channel = u.path.lstrip("/")
        if not self.interface or not self.channel:
            raise DeviceInitError(self.name, f"URL '{u.text}': expected can://<interface>/<channel>, "
                                             "e.g. can://socketcan/can0 or can://virtual/rig")
        self.bitrate = u.get_int("bitrate", int(cfg_get(self.cfg, "bitrate", 500000)))
        self.reader = u.get_str("reader", "poll" if self.interface == "virtual" else "notifier")
        if self.reader not in ("poll", "notifier"):
            raise DeviceInitError(self.name, f"URL '{u.text}': reader must be poll or notifier, got {self.reader}")
        self.auto_reconnect = u.get_bool("reconnect", True)
        self.bus = None
        self.notifier = None
        self.listener = _Listener()
        self._need_reconnect = False
        self._stash: list = []

    # -- bus lifecycle ---------------------------------------------------------------------------
    def _connect(self) -> None:
        # no acceptance filters: python-can applies them to error frames too (they would be
        # dropped); other identifiers are counted as foreign frames and skipped here
        kwargs = {"interface": self.interface, "channel": self.channel}
        if self.interface != "virtual":
            kwargs["bitrate"] = self.bitrate
        try:
            self.bus = can.Bus(**kwargs)
        except (can.CanError, OSError, ValueError, ImportError) as err:
            self.bus = None
            raise DeviceInitError(self.name, f"cannot open CAN {self.interface}/{self.channel}: {err}") from err
        self.listener = _Listener()
        if self.reader == "notifier":
            self.notifier = can.Notifier(self.bus, [self.listener], timeout=0.05)

    def _close_internal(self) -> None:
        if self.notifier is not None:
            try:
                self.notifier.stop(timeout=1.0)
            finally:
                self.notifier = None
        if self.bus is not None:
            try:
                self.bus.shutdown()
            finally:
                self.bus = None

    def reconnect(self) -> None:
        """Shut the bus down and open it again (safe: the accelerometers are read-only)."""
        self._close_internal()
        self._connect()
        self._count("reconnects")
        self._need_reconnect = False

    # -- the hook ----------------------------------------------------------------------------------
    def _read_frames(self) -> FrameBlock:
        if self._need_reconnect:
            try:
                self.reconnect()
            except DeviceInitError as err:
                raise DeviceIOError(self.name, f"reconnect failed: {err}") from err
        lst = self.listener
        if self.reader == "poll":
            n = 0
            while n < 200000:
                try:
                    msg = self.bus.recv(timeout=0.0)
                except can.CanError as err:
                    lst.on_error(err)
                    break
                if msg is None:
                    break
                lst.on_message_received(msg)
                n += 1
        frames, self._stash = self._stash, []
        busoff = False
        q = lst.queue
        while q:
            msg = q.popleft()
            if msg.is_error_frame:
                self._count("error_frames")
                if msg.arbitration_id & CAN_ERR_BUSOFF:
                    busoff = True
                continue
            if msg.is_extended_id or msg.is_remote_frame:
                self._count("foreign_frames")
                continue
            aid = msg.arbitration_id
            if not (DATA_ID_BASE < aid <= DATA_ID_BASE + MAX_NODE or TIME_ID_BASE < aid <= TIME_ID_BASE + MAX_NODE):
                self._count("foreign_frames")
                continue
            frames.append((aid, bytes(msg.data)))
        state = getattr(self.bus, "state", None)
        if lst.error is not None:
            err, lst.error = lst.error, None
            self._state = "error"
            self._need_reconnect = self.auto_reconnect
            self._stash = frames          # the good frames are delivered by the next poll
            raise DeviceIOError(self.name, f"CAN {self.interface}/{self.channel}: {err}") from err
        if busoff or state == can.BusState.ERROR:
            self._state = "bus_off"
            self._need_reconnect = self.auto_reconnect
            self._stash = frames
            raise DeviceIOError(self.name, f"CAN {self.interface}/{self.channel} is bus-off "
                                           f"({self._counts['error_frames']} error frames so far)")
        return FrameBlock.from_frames(frames)

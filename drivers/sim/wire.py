"""Wire-level device emulators for hardware-in-the-loop tests, driven by the twin's physics.

The real drivers (``serial://``, ``can://``) talk to these exactly as to hardware:

* :class:`PtyPort` - a pseudo-terminal pair (``os.openpty``): the driver opens the
  slave path (``/dev/pts/N``) with pyserial; the emulator reads and writes the
  master side, non-blocking (a full buffer drops bytes, as a UART overruns).
* :class:`LineDeviceEmulator` - the request/reply side of docs/protocols.md for a
  firmware object (PWM controller, tunnel controller): framing, CRC, NAK CRC,
  sequence-number de-duplication (a repeated request gets the same reply and is
  not executed twice), and fault injection (:class:`Faults`).
* :class:`TachStreamEmulator` - streams the twin's pulses as ``P`` frames and a
  ``T`` frame every 100 ms of device time.
* :class:`CanAccelEmulator` - sends the twin's accelerometer frames on a python-can
  ``virtual`` channel (one channel name per rig; state in this object, not in
  module globals), with dropped frames, error frames and bus-off on request.
* :class:`SerialEmulatorThread` - one small thread that answers requests (select on
  the master descriptors, no sleeps); the streams are written from the clock's
  advance callback in the caller's thread.
* :class:`WireRig` - all of the above for one twin, with the URLs to open.
"""

from __future__ import annotations

import errno
import itertools
import os
import select
import threading
import tty
import uuid
from dataclasses import dataclass

from ..framing import SEQ_MODULUS, FrameParser, encode_frame

__all__ = ["PtyPort", "Faults", "LineDeviceEmulator", "TachStreamEmulator", "CanAccelEmulator",
           "SerialEmulatorThread", "WireRig"]


class PtyPort:
    """A pseudo-terminal pair; ``path`` is what the driver opens."""

    def __init__(self):
        self.master, self.slave = os.openpty()
        tty.setraw(self.slave)
        os.set_blocking(self.master, False)
        self.path = os.ttyname(self.slave)
        self.dropped_bytes = 0
        self.closed = False

    def read(self) -> bytes:
        if self.closed:
            return b""
        try:
            return os.read(self.master, 65536)
        except BlockingIOError:
            return b""
        except OSError as err:
            if err.errno in (errno.EIO, errno.EBADF):
                return b""
            raise

    def write(self, data: bytes) -> int:
        if self.closed:
            return 0
        try:
            n = os.write(self.master, data)
        except BlockingIOError:
            n = 0
        except OSError as err:
            if err.errno in (errno.EIO, errno.EBADF):
                return 0
            raise
        self.dropped_bytes += len(data) - n
        return n

    def hang_up(self) -> None:
        """Close the master side: the driver sees a disconnected device."""
        if not self.closed:
            self.closed = True
            for fd in (self.master, self.slave):
                try:
                    os.close(fd)
                except OSError:
                    pass

    close = hang_up


@dataclass
class Faults:
    """Fault injection for one emulated serial device (counts are decremented as used)."""

    drop_replies: int = 0          # receive and execute, but send no reply
    corrupt_replies: int = 0       # flip a byte of the reply (CRC failure on the host)
    garbage_before: int = 0        # line noise before the next replies
    split_replies: int = 0         # send the next replies in two writes (partial frames)
    nak_crc: int = 0               # pretend the request had a checksum error
    silent: bool = False           # device dead: read and ignore everything
    drop_stream: int = 0           # streaming devices: drop the next frames
    duplicate_stream: int = 0      # streaming devices: send the next frames twice (same number)
    backward_stream: int = 0       # streaming devices: the next frames carry an old number (out of order)


class LineDeviceEmulator:
    """The request/reply side of one line-protocol device on a pty."""

    def __init__(self, firmware, clock, lock: threading.RLock, port: PtyPort | None = None, faults: Faults | None = None):
        self.firmware = firmware
        self.clock = clock
        self.lock = lock
        self.port = port or PtyPort()
        self.faults = faults or Faults()
        self.parser = FrameParser()
        self._last: tuple | None = None     # (seq, fields, reply bytes)
        self.executed = 0
        self.duplicates = 0

    @property
    def url(self) -> str:
        return f"serial://{self.port.path}?baud=115200"

    def _send(self, data: bytes) -> None:
        f = self.faults
        if f.garbage_before:
            f.garbage_before -= 1
            data = b"\x00\xffnoise~#" + data
        if f.corrupt_replies:
            f.corrupt_replies -= 1
            b = bytearray(data)
            i = len(b) // 2
            b[i] = ord("7") if b[i] != ord("7") else ord("3")
            data = bytes(b)
        if f.split_replies:
            f.split_replies -= 1
            self.port.write(data[:5])
            self.port.write(data[5:])
            return
        self.port.write(data)

    def service(self) -> None:
        """Answer everything that arrived (called by the emulator thread)."""
        data = self.port.read()
        if not data or self.faults.silent:
            return
        n_crc0 = self.parser.crc_errors
        frames = self.parser.feed(data)
        if self.parser.crc_errors > n_crc0:
            # the firmware answers a corrupted request with NAK CRC when it can read the seq
            seq = self._seq_of(self.parser.last_bad)
            if seq is not None:
                self._send(encode_frame(seq, ("NAK", "CRC")))
        heard = getattr(self.firmware, "hears", None)
        if heard is not None and not heard(self.clock.now_ns()):
            return                                # a link fault: the firmware never sees these frames
        for fr in frames:
            if self.faults.nak_crc:
                self.faults.nak_crc -= 1
                self._send(encode_frame(fr.seq, ("NAK", "CRC")))
                continue
            if self._last is not None and self._last[0] == fr.seq and self._last[1] == fr.fields:
                self.duplicates += 1              # a retry: same reply, not executed again
                reply = self._last[2]
                if hasattr(self.firmware, "last_rx_ns"):
                    with self.lock:
                        self.firmware.last_rx_ns = self.clock.now_ns()   # a valid frame feeds the watchdog
            else:
                with self.lock:
                    out = self.firmware.handle(fr.fields, self.clock.now_ns())
                if out is None:
                    continue
                self.executed += 1
                reply = encode_frame(fr.seq, out)
                self._last = (fr.seq, fr.fields, reply)
            if self.faults.drop_replies:
                self.faults.drop_replies -= 1
                continue
            self._send(reply)

    @staticmethod
    def _seq_of(line: bytes) -> int | None:
        if not line.startswith(b"$"):
            return None
        head = line[1:].split(b",", 1)[0]
        return int(head) if head.isdigit() and len(head) <= 10 and int(head) < SEQ_MODULUS else None


class TachStreamEmulator:
    """The tachometer's microcontroller: a ``P,<t_us>`` frame per pulse, ``T,<t_us>`` every 100 ms."""

    def __init__(self, twin, port: PtyPort | None = None, faults: Faults | None = None, status_period_s: float = 0.1):
        self.twin = twin
        self.port = port or PtyPort()
        self.faults = faults or Faults()
        self._seq = itertools.count()
        self._next_status_ns = 0
        self.status_period_ns = int(status_period_s * 1e9)
        self.sent = 0

    @property
    def url(self) -> str:
        return f"serial://{self.port.path}?baud=115200"

    def _frame(self, fields) -> None:
        seq = next(self._seq) % 256
        if self.faults.drop_stream:
            self.faults.drop_stream -= 1
            return
        if self.faults.silent:
            return
        if self.faults.backward_stream:
            self.faults.backward_stream -= 1
            seq = (seq - 3) % 256              # a frame out of order (an old number)
        data = encode_frame(seq, fields)
        if self.faults.duplicate_stream:
            self.faults.duplicate_stream -= 1
            self.port.write(data)              # the same frame twice (a repeated transmission)
        if self.faults.corrupt_replies:
            self.faults.corrupt_replies -= 1
            data = data[:4] + b"#" + data[5:]
        if self.faults.garbage_before:
            self.faults.garbage_before -= 1
            data = b"\xfe\x01zz" + data
        self.port.write(data)
        self.sent += 1

    def on_advance(self, now_ns: int) -> None:
        pulses, dev_now = self.twin.take_pulses()
        for p in pulses:
            self._frame(("P", str(p)))
        if now_ns >= self._next_status_ns:
            self._next_status_ns = now_ns + self.status_period_ns
            self._frame(("T", str(dev_now)))


class CanAccelEmulator:
    """Sends the twin's accelerometer frames on a python-can virtual channel."""

    def __init__(self, twin, channel: str):
        import can

        self._can = can
        self.twin = twin
        self.channel = channel
        self.bus = can.Bus(interface="virtual", channel=channel, receive_own_messages=False)
        self.drop_next = 0            # drop the next n frames
        self.drop_every = 0           # drop every n-th frame (0: none)
        self.sent = 0
        self.dropped = 0
        self.silent = False
        self._n = 0

    @property
    def url(self) -> str:
        return f"can://virtual/{self.channel}"

    def send_error_frame(self, busoff: bool = False) -> None:
        """An error frame (socketcan error class in the id; 0x40 = bus-off)."""
        aid = 0x40 if busoff else 0x04
        self.bus.send(self._can.Message(arbitration_id=aid, is_error_frame=True, is_extended_id=False, dlc=8,
                                        data=bytes(8)))

    def send_raw(self, arbitration_id: int, data: bytes, extended: bool = False) -> None:
        self.bus.send(self._can.Message(arbitration_id=arbitration_id, data=data, is_extended_id=extended))

    def on_advance(self, now_ns: int) -> None:
        block = self.twin.faults.apply_frames(self.twin.take_accel_frames())
        if self.silent:
            return
        Message = self._can.Message
        for aid, row in zip(block.ids.tolist(), block.data):
            self._n += 1
            if self.drop_next:
                self.drop_next -= 1
                self.dropped += 1
                continue
            if self.drop_every and self._n % self.drop_every == 0:
                self.dropped += 1
                continue
            self.bus.send(Message(arbitration_id=aid, data=row.tobytes(), is_extended_id=False))
            self.sent += 1

    def close(self) -> None:
        if self.bus is not None:
            self.bus.shutdown()
            self.bus = None


class SerialEmulatorThread(threading.Thread):
    """Answers the line devices' requests as they arrive (select, no sleeps)."""

    def __init__(self, devices: list[LineDeviceEmulator]):
        super().__init__(name="whirl-serial-emulators", daemon=True)
        self.devices = list(devices)
        self._halt = threading.Event()
        self._wake_r, self._wake_w = os.pipe()
        self.error: BaseException | None = None

    def run(self) -> None:
        try:
            while not self._halt.is_set():
                fds = {d.port.master: d for d in self.devices if not d.port.closed}
                ready, _, _ = select.select(list(fds) + [self._wake_r], [], [], 0.5)
                for fd in ready:
                    if fd == self._wake_r:
                        os.read(self._wake_r, 64)
                        continue
                    fds[fd].service()
        except (OSError, ValueError) as err:        # a closed descriptor at shutdown
            if not self._halt.is_set():
                self.error = err

    def stop(self) -> None:
        self._halt.set()
        os.write(self._wake_w, b"x")
        self.join(timeout=2.0)
        for fd in (self._wake_r, self._wake_w):
            try:
                os.close(fd)
            except OSError:
                pass


class WireRig:
    """Every device of a twin behind its real protocol; ``urls`` are what the drivers open.

    Use ``channel`` unique per test (python-can's virtual channels are process-wide).
    """

    _ids = itertools.count()

    def __init__(self, twin, channel: str | None = None):
        self.twin = twin
        self.pwm = LineDeviceEmulator(twin.pwm_fw, twin.clock, twin.lock)
        self.tunnel = LineDeviceEmulator(twin.tunnel_fw, twin.clock, twin.lock)
        self.tach = TachStreamEmulator(twin)
        self.channel = channel or f"whirl-{os.getpid()}-{next(self._ids)}-{uuid.uuid4().hex[:8]}"
        self.can = CanAccelEmulator(twin, self.channel)
        self.thread = SerialEmulatorThread([self.pwm, self.tunnel])
        twin.on_step_block(self._on_advance)
        self.thread.start()
        self.closed = False

    def _on_advance(self, now_ns: int) -> None:
        if self.closed:
            return
        self.tach.on_advance(now_ns)
        self.can.on_advance(now_ns)

    @property
    def urls(self) -> dict[str, str]:
        return {"pwm": self.pwm.url, "tach": self.tach.url, "accel": self.can.url, "tunnel": self.tunnel.url}

    def close(self) -> None:
        if self.closed:
            return
        self.closed = True
        self.thread.stop()
        self.can.close()
        for p in (self.pwm.port, self.tunnel.port, self.tach.port):
            p.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

"""Serial transport for the line-framed devices (PWM controller, tachometer, tunnel controller).

:class:`SerialLink` wraps one pyserial port: opening by URL or device path
(``serial.serial_for_url``, so ``loop://`` and ``socket://`` work too), read
timeouts, reconnect, and the wrapping of pyserial errors into the rig's error
tree (``raise DeviceIOError(...) from err``). :class:`LineClient` runs the
request/reply protocol of docs/protocols.md on top: sequence numbers, CRC-8,
ACK/NAK, a timeout per attempt and retries.

Wire time is real time: a serial port answers in wall-clock time, so the
per-attempt timeout is pyserial's (``serial.serialutil.Timeout``); sample
timestamps never come from here but from the device's own counters.
"""

from __future__ import annotations

import secrets
from typing import Callable

import serial
from serial.serialutil import SerialException, Timeout

from ..base.errors import DeviceInitError, DeviceIOError, DeviceTimeout
from .framing import SEQ_MODULUS, Frame, FrameParser, Nak, encode_frame

__all__ = ["SerialLink", "LineClient", "Nak", "BAUD_RATES"]

try:  # POSIX: pyserial lets termios.error (not an OSError) through, e.g. tcdrain on a dead pty
    import termios

    _IO_ERRORS: tuple = (SerialException, OSError, termios.error)
except ImportError:  # pragma: no cover - Windows
    _IO_ERRORS = (SerialException, OSError)

BAUD_RATES = (9600, 19200, 38400, 57600, 115200, 230400, 460800, 921600)


class SerialLink:
    """One serial port with timeouts and reconnect.

    Parameters
    ----------
    device : device name for errors
    port : device path or pyserial URL (``/dev/ttyACM0``, ``/dev/pts/7``, ``loop://``)
    baud : baud rate (one of :data:`BAUD_RATES`)
    timeout_s : read timeout of one attempt [s]
    """

    def __init__(self, device: str, port: str, baud: int = 115200, timeout_s: float = 0.05):
        if int(baud) not in BAUD_RATES:
            raise DeviceInitError(device, f"baud rate {baud} not supported; use one of {BAUD_RATES}")
        if not port:
            raise DeviceInitError(device, "serial URL has no port: expected serial:///dev/ttyACM0 or serial://loop://")
        self.device = device
        self.port = port
        self.baud = int(baud)
        self.timeout_s = float(timeout_s)
        self._ser = None
        self.reconnects = 0

    @property
    def is_open(self) -> bool:
        return self._ser is not None and self._ser.is_open

    def open(self) -> None:
        if self.is_open:
            return
        try:
            self._ser = serial.serial_for_url(self.port, baudrate=self.baud, timeout=self.timeout_s,
                                              write_timeout=max(self.timeout_s, 0.2))
        except _IO_ERRORS + (ValueError,) as err:
            self._ser = None
            raise DeviceInitError(self.device, f"cannot open serial port {self.port}: {err}") from err
        try:
            self._ser.reset_input_buffer()
        except _IO_ERRORS:
            pass

    def close(self) -> None:
        ser, self._ser = self._ser, None
        if ser is not None:
            try:
                ser.close()
            except _IO_ERRORS:
                pass

    def reconnect(self) -> None:
        """Close and reopen the port (after a disconnect)."""
        self.close()
        self.open()
        self.reconnects += 1

    def _port(self):
        if self._ser is None:
            raise DeviceIOError(self.device, f"serial port {self.port} is not open")
        return self._ser

    def write(self, data: bytes) -> None:
        ser = self._port()
        try:
            ser.write(data)
            ser.flush()
        except _IO_ERRORS as err:
            raise DeviceIOError(self.device, f"write to {self.port} failed: {err}") from err

    def read_available(self) -> bytes:
        """Whatever is waiting, without blocking."""
        ser = self._port()
        try:
            n = ser.in_waiting
            return ser.read(n) if n else b""
        except _IO_ERRORS as err:
            raise DeviceIOError(self.device, f"read from {self.port} failed: {err}") from err

    def read_some(self, timeout: Timeout) -> bytes:
        """Block until at least one byte arrives or ``timeout`` expires."""
        ser = self._port()
        try:
            ser.timeout = max(timeout.time_left(), 0.0)
            data = ser.read(1)
            if data:
                n = ser.in_waiting
                if n:
                    data += ser.read(n)
            return data
        except _IO_ERRORS as err:
            raise DeviceIOError(self.device, f"read from {self.port} failed: {err}") from err


class LineClient:
    """Request/reply over a :class:`SerialLink` (docs/protocols.md, "Requests and replies").

    ``request(("DUTY", "45.00"))`` sends ``$<seq>,DUTY,45.00*CC``, waits for
    ``$<seq>,ACK,DUTY,...`` and returns the fields after ``ACK,DUTY``. A reply
    with another sequence number is stale (a late answer to an earlier attempt)
    and skipped. A timeout or a ``NAK,CRC`` is retried with the *same* sequence
    number, so the device executes a command at most once (it re-sends its last
    reply for a repeated number). Any other NAK raises :class:`Nak`; no answer
    after all retries raises :class:`DeviceTimeout`.

    ``count(key, n)`` receives the counters (``frames_ok``, ``frames_bad``,
    ``timeouts``, ``retries``, ``stale_replies``).

    Sequence numbers are 32 bit and start at a random number per client (a session
    nonce): a stale ACK of an earlier session, or of a request 2**32 requests ago,
    can never match. ``request(fields, seq=s, attempts=1)`` repeats an earlier
    attempt with its sequence number (the caller's asynchronous retry).
    """

    def __init__(self, device: str, link: SerialLink, retries: int = 3, count: Callable[[str, int], None] | None = None,
                 seq_start: int | None = None):
        self.device = device
        self.link = link
        self.retries = int(retries)
        self.parser = FrameParser()
        self._seq = (secrets.randbelow(SEQ_MODULUS) if seq_start is None else int(seq_start)) % SEQ_MODULUS
        self._count = count or (lambda k, n=1: None)
        self._bad_seen = 0

    def _sync_bad(self) -> None:
        d = self.parser.bad - self._bad_seen
        if d:
            self._count("frames_bad", d)
            self._bad_seen = self.parser.bad

    def next_seq(self) -> int:
        self._seq = (self._seq + 1) % SEQ_MODULUS
        return self._seq

    def request(self, fields: tuple, timeout_s: float | None = None, *, seq: int | None = None,
                attempts: int | None = None) -> tuple:
        """Send ``fields`` and return the fields of its ACK (module docstring).

        ``timeout_s`` per attempt (default the link's), ``attempts`` (default ``retries + 1``),
        ``seq`` an earlier attempt's number to repeat (default a new one).
        """
        fields = tuple(str(f) for f in fields)
        seq = self.next_seq() if seq is None else int(seq) % SEQ_MODULUS
        frame = encode_frame(seq, fields)
        tmo = self.link.timeout_s if timeout_s is None else float(timeout_s)
        n_attempts = self.retries + 1 if attempts is None else max(int(attempts), 1)
        last = "no reply"
        for attempt in range(n_attempts):
            if attempt:
                self._count("retries", 1)
            # whatever is left from earlier exchanges: a late ACK of this very request ends it,
            # anything else is stale or noise
            late = self._feed(self.link.read_available(), seq, fields)
            if late is not None and late.fields[0] == "ACK":
                self._count("frames_ok", 1)
                return late.fields[2:]
            self.link.write(frame)
            t = Timeout(tmo)
            while not t.expired():
                data = self.link.read_some(t)
                if not data:
                    continue
                reply = self._feed(data, seq, fields)
                if reply is None:
                    continue
                kind = reply.fields[0]
                if kind == "ACK":
                    self._count("frames_ok", 1)
                    return reply.fields[2:]
                code = reply.fields[1] if len(reply.fields) > 1 else "?"
                if code == "CRC":
                    last = "device saw a checksum error"
                    break          # retry
                raise Nak(self.device, fields, code, reply.fields[2] if len(reply.fields) > 2 else "")
            else:
                self._count("timeouts", 1)
                last = f"no reply within {tmo * 1e3:.0f} ms"
        raise DeviceTimeout(self.device, f"{','.join(fields)}: {last} after {n_attempts} attempt(s) "
                                         f"on {self.link.port}")

    def _feed(self, data: bytes, seq: int, fields: tuple) -> Frame | None:
        if not data:
            return None
        found = None
        for f in self.parser.feed(data):
            if f.seq != seq or not f.fields:
                self._count("stale_replies", 1)
                continue
            if f.fields[0] == "ACK" and (len(f.fields) < 2 or f.fields[1] != fields[0]):
                self._count("stale_replies", 1)
                continue
            if f.fields[0] not in ("ACK", "NAK"):
                self._count("frames_bad", 1)
                continue
            found = f
        self._sync_bad()
        return found

"""``serial://`` backends: the line protocol of docs/protocols.md over pyserial.

URL: ``serial:///dev/ttyACM0?baud=115200`` (a device path) or
``serial://socket://host:port`` / ``serial://loop://`` (a pyserial URL).
Parameters: ``baud`` (default from the rig file, 115200), ``timeout_ms`` (per
attempt), ``retries``, ``reconnect`` (1: reopen the port once on an I/O error).
"""

from __future__ import annotations

from ..framing import FrameParser
from ..pwm import PwmDriver
from ..seriallink import LineClient, SerialLink
from ..tach import TachDriver
from ..tunnel import TunnelDriver
from ..base import cfg_get
from ...base.errors import DeviceInitError, DeviceIOError, DeviceTimeout, ProtocolError

__all__ = ["SerialPwm", "SerialTach", "SerialTunnel", "serial_port_of"]

_PARAMS = frozenset({"baud", "timeout_ms", "retries", "reconnect"})


def serial_port_of(url) -> str:
    """The pyserial port name of a ``serial://`` URL."""
    rest = url.text.split("://", 1)[1]
    rest = rest.split("?", 1)[0]
    if "://" in rest:                # serial://socket://host:port, serial://loop://
        return rest
    return url.path or rest


class _SerialMixin:
    """Link setup shared by the three serial devices."""

    def _make_link(self, default_timeout_s: float) -> None:
        u = self.url
        baud = u.get_int("baud", int(cfg_get(self.cfg, "baud", 115200)))
        tmo = u.get_float("timeout_ms", None)
        timeout_s = tmo / 1000.0 if tmo is not None else float(cfg_get(self.cfg, "timeout_s", default_timeout_s))
        self.link = SerialLink(self.name, serial_port_of(u), baud, timeout_s)
        self.retries = u.get_int("retries", int(cfg_get(self.cfg, "retries", 3)))
        self.auto_reconnect = u.get_bool("reconnect", True)
        self.client = LineClient(self.name, self.link, self.retries, self._count)

    def _reconnect(self, parser) -> None:
        """After an I/O error: reopen the port once (if allowed) and reset ``parser``; else re-raise."""
        if not self.auto_reconnect:
            raise
        try:
            self.link.reconnect()
        except DeviceInitError as err:
            raise DeviceIOError(self.name, f"lost {self.link.port} and could not reconnect: {err}") from err
        self._count("reconnects")
        parser.reset()

    def _link_request(self, fields: tuple, *, seq: int | None = None, attempts: int | None = None,
                      timeout_s: float | None = None) -> tuple:
        try:
            return self.client.request(fields, timeout_s, seq=seq, attempts=attempts)
        except DeviceIOError:
            # a disconnect: reopen the port once and repeat (same command, new sequence number)
            self._reconnect(self.client.parser)
        return self.client.request(fields, timeout_s, attempts=attempts)


class SerialPwm(_SerialMixin, PwmDriver):
    URL_PARAMS = _PARAMS

    def __init__(self, *a, **k):
        super().__init__(*a, **k)
        self._make_link(0.05)

    def _connect(self) -> None:
        self.link.open()

    def _disconnect(self) -> None:
        self.link.close()

    def _exchange(self, fields: tuple, *, seq: int | None = None, attempts: int | None = None,
                  timeout_s: float | None = None) -> tuple:
        return self._link_request(fields, seq=seq, attempts=attempts, timeout_s=timeout_s)

    def _next_seq(self) -> int:
        return self.client.next_seq()


class SerialTach(_SerialMixin, TachDriver):
    """The tachometer's stream: ``P,<t_us>`` per pulse, ``T,<t_us>`` every 100 ms (docs/protocols.md)."""

    URL_PARAMS = _PARAMS

    def __init__(self, *a, **k):
        super().__init__(*a, **k)
        self._make_link(0.05)
        self.parser = FrameParser()
        self._bad_seen = 0
        self._last_seq: int | None = None

    def _connect(self) -> None:
        self.link.open()

    def _close_internal(self) -> None:
        self.link.close()

    def _read_pulses(self):
        try:
            data = self.link.read_available()
        except DeviceIOError:
            self._reconnect(self.parser)
            self._last_seq = None
            data = b""
        pulses, now = [], None
        for f in self.parser.feed(data):
            if self._last_seq is not None:
                d = (f.seq - self._last_seq) % 256
                if d == 0:
                    self._count("duplicate_frames")      # the same number again: a repeated frame, skipped
                    continue
                if d > 128:
                    self._count("backward_frames")       # an older number: out of order or stale, skipped
                    continue
                if d > 1:
                    self._count("lost_frames", d - 1)
            self._last_seq = f.seq
            if len(f.fields) != 2 or f.fields[0] not in ("P", "T") or not f.fields[1].isdigit():
                self._count("frames_bad")
                continue
            t = int(f.fields[1])
            if t >= 1 << 32:
                self._count("frames_bad")
                continue
            if f.fields[0] == "P":
                pulses.append(t)
            else:
                now = t
        d = self.parser.bad - self._bad_seen
        if d:
            self._count("frames_bad", d)
            self._bad_seen = self.parser.bad
        if pulses and now is not None and now < pulses[-1] and pulses[-1] - now < (1 << 31):
            now = None                    # a T frame older than the last pulse says nothing new
        return pulses, now


class SerialTunnel(_SerialMixin, TunnelDriver):
    """``SET,<v>`` and ``GET`` -> ``t_ms, dp_Pa, setpoint, status`` (docs/protocols.md)."""

    URL_PARAMS = _PARAMS

    def __init__(self, *a, **k):
        super().__init__(*a, **k)
        self._make_link(0.2)
        self._next_get_ns = 0
        self._offset_ns: int | None = None
        self._ms_wrap = 0
        self._last_ms: int | None = None
        self._get_failures = 0
        self._get_seq: int | None = None

    def _open_internal(self) -> None:
        self.link.open()
        ident = self._link_request(("ID",))
        if not ident or ident[0] != "WHIRL-TUNNEL":
            raise DeviceInitError(self.name, f"{self.url.text} did not identify as a WHIRL-TUNNEL controller: {ident}")

    def _close_internal(self) -> None:
        self.link.close()

    def _send_setpoint(self, v_m_s: float) -> None:
        self._link_request(("SET", f"{v_m_s:.3f}"))

    def _read_dp(self):
        now = self.clock.now_ns()
        if now < self._next_get_ns:
            return []
        self._next_get_ns = now + int(self.sample_period_s * 1e9)
        if self.asynchronous:
            # one attempt within the tick's budget; an unanswered GET is simply asked again next
            # period (it is idempotent); DeviceTimeout after retries + 1 unanswered in a row
            if self._get_seq is None:
                self._get_seq = self.client.next_seq()
            try:
                fields = self._link_request(("GET",), seq=self._get_seq, attempts=1, timeout_s=self.request_budget_s)
            except DeviceTimeout:
                self._get_failures += 1
                self._count("retries")
                if self._get_failures > self.retries:
                    self._get_failures = 0
                    self._get_seq = None
                    raise
                self._next_get_ns = now                 # the same GET (same number) again at the next poll
                return []
            self._get_failures = 0
            self._get_seq = None
        else:
            fields = self._link_request(("GET",))
        if len(fields) != 4:
            raise ProtocolError(self.name, f"GET reply has {len(fields)} fields, expected 4: {fields}")
        try:
            t_ms, dp = int(fields[0]), float(fields[1])
        except ValueError as err:
            raise ProtocolError(self.name, f"GET reply not understood: {fields}") from err
        if self._last_ms is not None and t_ms < self._last_ms and self._last_ms - t_ms > (1 << 31):
            self._ms_wrap += 1 << 32
        self._last_ms = t_ms
        t_dev = (t_ms + self._ms_wrap) * 1_000_000
        if self._offset_ns is None:
            self._offset_ns = now - t_dev
        return [(t_dev + self._offset_ns, dp)]

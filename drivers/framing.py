"""The rig's serial line framing (docs/protocols.md, section "Line frames").

One frame is one ASCII line::

    $<seq>,<F1>[,<F2>...]*<CC>\\n

* ``$`` starts a frame; everything before it is line noise (counted, skipped);
* ``<seq>`` decimal 0-4294967295 (32 bit), chosen by the host for a request and
  echoed by the device in its reply; a streaming device numbers its own frames
  (0-255);
* fields are printable ASCII without ``$ * ,`` and without line breaks;
* ``<CC>`` two upper-case hex digits of CRC-8/SMBUS (poly 0x07, init 0x00, no
  reflection, xorout 0x00) over the bytes between ``$`` and ``*``;
* a frame is at most :data:`MAX_FRAME` bytes; ``\\r\\n`` is accepted.

The parser is incremental (bytes may arrive in any chunks) and never raises on
bad input: garbage, truncated frames and checksum failures are counted and
skipped (fuzzed with hypothesis in ``tests/drivers/test_drv_framing.py``).
"""

from __future__ import annotations

from dataclasses import dataclass

from ..base.errors import ProtocolError

__all__ = ["crc8", "encode_frame", "Frame", "FrameParser", "MAX_FRAME", "SEQ_MODULUS", "format_number", "Nak",
           "NAK_CODES"]

#: NAK codes a device may answer (docs/protocols.md)
NAK_CODES = {
    "CRC": "checksum error in the request (the host retries)",
    "SYNTAX": "malformed request (wrong number or form of fields)",
    "UNK": "unknown command",
    "RANGE": "argument out of range",
    "STATE": "not allowed in the current state (e.g. watchdog latched, supply fault)",
}


class Nak(ProtocolError):
    """The device answered NAK: it refused the request (``code`` says why)."""

    def __init__(self, device: str, request: tuple, code: str, detail: str = ""):
        self.code = code
        self.request = tuple(request)
        why = NAK_CODES.get(code, "unknown NAK code")
        extra = f" ({detail})" if detail else ""
        super().__init__(device, f"device refused {','.join(request)}: NAK {code}: {why}{extra}")

MAX_FRAME = 160
#: Sequence numbers are 32 bit: the host starts each session at a random number, so a stale
#: reply (an earlier session's, or one 2**32 requests old) cannot match a request.
SEQ_MODULUS = 1 << 32


def _table() -> tuple[int, ...]:
    tab = []
    for b in range(256):
        c = b
        for _ in range(8):
            c = ((c << 1) ^ 0x07) & 0xFF if c & 0x80 else (c << 1) & 0xFF
        tab.append(c)
    return tuple(tab)


_CRC_TABLE = _table()


def crc8(data: bytes) -> int:
    """CRC-8/SMBUS (poly 0x07, init 0): ``crc8(b"123456789") == 0xF4``."""
    c = 0
    tab = _CRC_TABLE
    for b in data:
        c = tab[c ^ b]
    return c


_FORBIDDEN = set(b"$*,\r\n")


def format_number(x: float, digits: int = 3) -> str:
    """A finite number as a frame field: fixed point, no exponent, never ``-0.000``."""
    x = float(x)
    if x != x or x in (float("inf"), float("-inf")):
        raise ValueError(f"cannot send a non-finite number {x!r}")
    s = f"{x:.{int(digits)}f}"
    if s.startswith("-") and float(s) == 0.0:
        s = s[1:]
    return s


def encode_frame(seq: int, fields) -> bytes:
    """Encode one frame. ``fields`` are texts (numbers are formatted with :func:`str`)."""
    if not 0 <= int(seq) < SEQ_MODULUS:
        raise ValueError(f"sequence number must be 0-{SEQ_MODULUS - 1}, got {seq}")
    parts = [str(int(seq))]
    for f in fields:
        t = f if isinstance(f, str) else str(f)
        b = t.encode("ascii")
        if not b or any(c in _FORBIDDEN or c < 0x20 or c > 0x7E for c in b):
            raise ValueError(f"frame field {t!r} is empty or has a forbidden character")
        parts.append(t)
    body = ",".join(parts).encode("ascii")
    out = b"$" + body + b"*" + f"{crc8(body):02X}".encode("ascii") + b"\n"
    if len(out) > MAX_FRAME:
        raise ValueError(f"frame of {len(out)} bytes exceeds {MAX_FRAME}")
    return out


@dataclass(frozen=True)
class Frame:
    """A decoded frame: sequence number and fields (texts)."""

    seq: int
    fields: tuple

    @property
    def cmd(self) -> str:
        return self.fields[0] if self.fields else ""


class FrameParser:
    """Incremental frame parser: ``feed(chunk)`` returns the complete good frames.

    Counters (never reset): ``ok`` good frames, ``bad`` rejected frames or
    garbage runs, ``crc_errors`` checksum failures (also counted in ``bad``).
    ``last_bad`` keeps the bytes of the last rejected frame for diagnostics.
    """

    def __init__(self, max_frame: int = MAX_FRAME):
        self.max_frame = int(max_frame)
        self._buf = bytearray()
        self.ok = 0
        self.bad = 0
        self.crc_errors = 0
        self.last_bad = b""

    def reset(self) -> None:
        """Drop a partial frame (after a reconnect)."""
        self._buf.clear()

    def _reject(self, data: bytes, crc: bool = False) -> None:
        self.bad += 1
        if crc:
            self.crc_errors += 1
        self.last_bad = bytes(data[:64])

    def feed(self, data: bytes) -> list[Frame]:
        out: list[Frame] = []
        buf = self._buf
        buf += data
        while buf:
            start = buf.find(b"$")
            if start < 0:
                junk = bytes(buf).strip(b"\r\n\x00 ")
                if junk:
                    self._reject(junk)
                buf.clear()
                break
            if start > 0:
                junk = bytes(buf[:start]).strip(b"\r\n\x00 ")
                if junk:
                    self._reject(junk)
                del buf[:start]
            end = buf.find(b"\n")
            nxt = buf.find(b"$", 1)
            if nxt >= 0 and (end < 0 or nxt < end):
                # a new frame starts before this one ended: this one was truncated
                self._reject(bytes(buf[:nxt]))
                del buf[:nxt]
                continue
            if end < 0:
                if len(buf) > self.max_frame:
                    self._reject(bytes(buf))
                    buf.clear()
                break
            line = bytes(buf[:end])
            del buf[: end + 1]
            frame = self._decode(line.rstrip(b"\r"))
            if frame is not None:
                self.ok += 1
                out.append(frame)
        return out

    def _decode(self, line: bytes) -> Frame | None:
        # line = b"$body*CC"
        if len(line) > self.max_frame or len(line) < 5 or line[-3:-2] != b"*":
            self._reject(line)
            return None
        body, cc = line[1:-3], line[-2:]
        try:
            want = int(cc.decode("ascii"), 16)
        except (UnicodeDecodeError, ValueError):
            self._reject(line)
            return None
        if not all(0x20 <= c <= 0x7E for c in body) or b"*" in body or b"$" in body:
            self._reject(line)
            return None
        if crc8(body) != want:
            self._reject(line, crc=True)
            return None
        parts = body.decode("ascii").split(",")
        seq_t = parts[0]
        if not seq_t.isdigit() or len(seq_t) > 10 or int(seq_t) >= SEQ_MODULUS or any(not p for p in parts[1:]):
            self._reject(line)
            return None
        return Frame(int(seq_t), tuple(parts[1:]))

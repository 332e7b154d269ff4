"""Reading a user's text file safely: regular files only, a size cap, one clear error.

A rig or plan file, a CSV table or a signal file named by the user may be anything: a device
(``/dev/zero`` never ends), a FIFO (opening it blocks until a writer comes), a directory, a
binary or a UTF-16 file. :func:`check_regular_file` refuses what is not a regular file *before*
opening it (``os.stat`` never blocks); :func:`read_text` and :func:`iter_lines` read at most
``max_bytes`` and turn a decode error into a :class:`~whirlrig.base.errors.ConfigError` that
names the file and the line.

>>> read_text("/dev/zero", "rig file")
Traceback (most recent call last):
...
whirlrig.base.errors.ConfigError: /dev/zero: a character device, not a regular file (expected a readable rig file)
"""

from __future__ import annotations

import os
import stat
from pathlib import Path
from typing import Iterator

from .errors import ConfigError, Verbatim

__all__ = ["check_regular_file", "read_text", "iter_lines", "file_kind", "YAML_MAX_BYTES", "TABLE_MAX_BYTES",
           "MAX_LINE_BYTES"]

#: a rig or plan file is a few kB; 4 MiB is far above any real one and far below a mistake's size
YAML_MAX_BYTES = 4 * 1024 * 1024
#: the numeric tables of predictions/data (geometry, polars, performance) are below 100 kB
TABLE_MAX_BYTES = 32 * 1024 * 1024
#: one line of a text file (a CSV row, a YAML line)
MAX_LINE_BYTES = 1024 * 1024

_KINDS = ((stat.S_ISDIR, "a directory"), (stat.S_ISCHR, "a character device"), (stat.S_ISBLK, "a block device"),
          (stat.S_ISFIFO, "a FIFO (named pipe)"), (stat.S_ISSOCK, "a socket"))


def file_kind(mode: int) -> str:
    """What a file of ``st_mode`` is, in words (``"a directory"``, ``"a FIFO (named pipe)"``)."""
    if stat.S_ISREG(mode):
        return "a regular file"
    return next((name for test, name in _KINDS if test(mode)), "a special file")


def check_regular_file(path: str | os.PathLike, what: str = "file") -> Path:
    """``path`` if it is an existing regular file (symbolic links followed); else :class:`ConfigError`.

    Never opens the file, so a FIFO or a device cannot block or flood the caller.
    """
    p = Path(path)
    try:
        st = p.stat()
    except FileNotFoundError:
        raise ConfigError(str(p), "", f"a readable {what}", problem="no such file, cannot read it") from None
    except NotADirectoryError:
        raise ConfigError(str(p), "", f"a readable {what}", problem="a path through a file, cannot read it") from None
    except (OSError, ValueError) as err:
        raise ConfigError(str(p), "", f"a readable {what}",
                          problem=f"cannot read it: {getattr(err, 'strerror', None) or err}") from err
    if not stat.S_ISREG(st.st_mode):
        raise ConfigError(str(p), "", f"a readable {what}", problem=f"{file_kind(st.st_mode)}, not a regular file")
    return p


def _too_big(src: str, what: str, max_bytes: int) -> ConfigError:
    return ConfigError(src, "<file>", f"a {what} of at most {max_bytes / 2**20:g} MiB",
                       Verbatim("a larger file (is it the right one?)"))


def _decode(raw: bytes, src: str, what: str, line: int, offset: int) -> str:
    """Decode one line (or a whole file) of UTF-8; a binary or UTF-16 file gets its own message."""
    if offset == 0 and raw[:2] in (b"\xff\xfe", b"\xfe\xff"):
        raise ConfigError(src, "<file>", f"a {what} in UTF-8 text", Verbatim("UTF-16 text (save it as UTF-8)"))
    if offset == 0 and raw[:3] == b"\xef\xbb\xbf":
        raw = raw[3:]
    nul = raw.find(b"\x00")
    if nul >= 0:
        raise ConfigError(src, f"line {line}", f"a {what} in UTF-8 text",
                          Verbatim(f"binary data (a NUL byte at byte {offset + nul}; a binary or UTF-16 file?)"))
    try:
        return raw.decode("utf-8")
    except UnicodeDecodeError as err:
        bad = raw[err.start:err.start + 1].hex()
        at_line = line + raw[:err.start].count(b"\n")
        raise ConfigError(src, f"line {at_line}", f"a {what} in UTF-8 text",
                          Verbatim(f"the byte 0x{bad} at byte {offset + err.start}, which is not UTF-8")) from None


def read_text(path: str | os.PathLike, what: str = "file", max_bytes: int = YAML_MAX_BYTES) -> str:
    """The UTF-8 text of a regular file of at most ``max_bytes``; :class:`ConfigError` otherwise."""
    p = check_regular_file(path, what)
    try:
        with open(p, "rb") as fh:
            raw = fh.read(max_bytes + 1)
    except OSError as err:
        raise ConfigError(str(p), "<file>", f"a readable {what}", err.strerror or str(err)) from err
    if len(raw) > max_bytes:
        raise _too_big(str(p), what, max_bytes)
    return _decode(raw, str(p), what, 1, 0)


def iter_lines(path: str | os.PathLike, what: str = "file", max_bytes: int = TABLE_MAX_BYTES,
               max_line_bytes: int = MAX_LINE_BYTES) -> Iterator[tuple[int, str]]:
    """Stream ``(line number, text without the line end)`` from a regular UTF-8 file.

    Reads one line at a time: memory stays at one line however large the file, and the file
    is refused once it passes ``max_bytes`` (or a line passes ``max_line_bytes``).
    """
    p = check_regular_file(path, what)
    src = str(p)
    try:
        fh = open(p, "rb")  # noqa: SIM115 - closed below
    except OSError as err:
        raise ConfigError(src, "<file>", f"a readable {what}", err.strerror or str(err)) from err
    with fh:
        total, n = 0, 0
        while True:
            try:
                raw = fh.readline(max_line_bytes + 1)
            except OSError as err:
                raise ConfigError(src, f"line {n + 1}", f"a readable {what}", err.strerror or str(err)) from err
            if not raw:
                return
            n += 1
            if len(raw) > max_line_bytes and not raw.endswith(b"\n"):
                raise ConfigError(src, f"line {n}", f"a {what} with lines of at most {max_line_bytes // 1024} kB",
                                  Verbatim("a longer line (is it a text file?)"))
            offset, total = total, total + len(raw)
            if total > max_bytes:
                raise _too_big(src, what, max_bytes)
            yield n, _decode(raw, src, what, n, offset).rstrip("\r\n")

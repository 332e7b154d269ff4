"""Paths given on the command line, checked before any work starts.

Every command calls these on its input files and output paths first, so that a wrong path
costs one line and exit code 2 at once, never a traceback after minutes of work:

* :func:`input_file`: an existing regular file (a FIFO or ``/dev/zero`` would block or
  never end; a directory is not a file);
* :func:`output_dir`: a directory the command writes into (a report, plots): created now
  with its parents, and proved writable;
* :func:`output_file`: a file the command writes (a recording, a rig file): its directory
  must exist (or is created with ``mkdir=True``, the ``--mkdir`` option) and be writable,
  and the file itself, if it exists, must be a regular file.

Writability is proved by creating and removing an anonymous temporary file in the directory,
not by ``os.access``: as root ``os.access`` says yes to ``/proc``.
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

from ...base.errors import ConfigError
from ...base.files import check_regular_file, file_kind

__all__ = ["input_file", "output_dir", "output_file"]


def _error(path: Path, option: str, problem: str, expected: str) -> ConfigError:
    return ConfigError(f"{option} {path}", "", expected, problem=problem)


def _reason(err: OSError) -> str:
    return err.strerror or str(err)


def input_file(path: str | os.PathLike, what: str = "file") -> Path:
    """``path`` as an existing regular file (symbolic links followed); else one-line :class:`ConfigError`."""
    return check_regular_file(path, what)


def _kind(p: Path) -> str | None:
    """What ``p`` is (``"a directory"``...), or None if nothing is there."""
    try:
        return file_kind(p.stat().st_mode)
    except FileNotFoundError:
        return None
    except NotADirectoryError:
        return "a path through a file"
    except (OSError, ValueError) as err:
        return getattr(err, "strerror", None) or str(err)


def _writable(d: Path, option: str, path: Path) -> None:
    try:
        with tempfile.TemporaryFile(dir=d):
            pass
    except OSError as err:
        raise _error(path, option, f"cannot write in {d}: {_reason(err)}", "a writable directory") from err


def output_dir(path: str | os.PathLike, option: str) -> Path:
    """The directory ``path`` for ``option`` (``--report``), created with its parents and writable."""
    p = Path(path)
    kind = _kind(p)
    if kind is not None and kind != "a directory":
        raise _error(p, option, f"{kind}, not a directory", "a directory to write into")
    if kind is None:
        try:
            p.mkdir(parents=True, exist_ok=True)
        except OSError as err:
            raise _error(p, option, f"cannot create it: {_reason(err)}", "a directory to write into") from err
    _writable(p, option, p)
    return p


def output_file(path: str | os.PathLike, option: str, *, mkdir: bool = False, later: bool = False,
                what: str = "file") -> Path:
    """The file ``path`` for ``option`` (``--record``): a regular file or a new one, in a writable
    directory that exists (or is created when ``mkdir``; or, with ``later``, that its writer will
    create, below the nearest existing directory, which must be writable: nothing is created now)."""
    p = Path(path)
    kind = _kind(p)
    if kind not in (None, "a regular file", "a path through a file"):    # the last: said of the directory
        raise _error(p, option, f"cannot write the {what} there: {kind}, not a regular file", "a new file or a regular one to overwrite")
    parent = p.parent
    pkind = _kind(parent)
    if pkind is None and later:
        top = next(a for a in parent.parents if _kind(a) is not None)
        if _kind(top) != "a directory":
            raise _error(p, option, f"{top} is {_kind(top)}, not a directory", "a file in a directory")
        _writable(top, option, p)
        return p
    if pkind is None and mkdir:
        try:
            parent.mkdir(parents=True, exist_ok=True)
        except OSError as err:
            raise _error(p, option, f"cannot create {parent}: {_reason(err)}", "a file in a directory") from err
    elif pkind is None:
        fix = "create it or give --mkdir" if option in ("--record", "--rrd") else "create it first"
        raise _error(p, option, f"the directory {parent} does not exist", f"a file in an existing directory; {fix}")
    elif pkind != "a directory":
        raise _error(p, option, f"{parent} is {pkind}, not a directory", "a file in a directory")
    _writable(parent, option, p)
    return p

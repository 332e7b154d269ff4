"""What the ``whirl`` CLI prints and returns when a command ends in an error: one line, a documented code.

=====  =====================================================================================
code   meaning
=====  =====================================================================================
0      done
1      internal error: a bug (the traceback is printed; please report it)
2      bad input: usage, a rig/plan/CSV/recording file, ``--set``, an input or output path
       (checked before any work), a device that cannot be opened; or any ``ValueError``
3      ``whirl run``: an interlock tripped, the rig is SAFE
4      ``whirl run``: operator abort, the rig is SAFE
74     I/O error during the work (disk full, a device or file-system error): ``EX_IOERR``
130    interrupted (Ctrl-C); ``whirl run`` brings the rig SAFE first
=====  =====================================================================================

``whirl run`` takes its own codes from :class:`whirlrig.procedures.events.ExitCode`. Set
``WHIRL_TRACEBACK=1`` to get the Python traceback of an error instead of its line.
"""

from __future__ import annotations

import errno

from ...base.errors import RigError

__all__ = ["EXIT_BAD_INPUT", "EXIT_IO_ERROR", "error_exit"]

EXIT_BAD_INPUT = 2
EXIT_IO_ERROR = 74

#: an OSError with one of these is about the path the user gave, not a failing system
_PATH_ERRNOS = {errno.ENOENT, errno.ENOTDIR, errno.EISDIR, errno.EACCES, errno.EPERM, errno.EEXIST,
                errno.ENAMETOOLONG, errno.ELOOP, errno.EROFS, errno.ENXIO, errno.ENODEV}
_MAX_CHARS = 400


def _one_line(text: str) -> str:
    """The message on one line, at most ``_MAX_CHARS``: a long one loses its middle, never its end (where
    a range error says what it got and "did you mean")."""
    text = " ".join(str(text).split())
    if len(text) <= _MAX_CHARS:
        return text
    tail = _MAX_CHARS // 3
    return text[:_MAX_CHARS - tail - 5] + " ... " + text[-tail:]


def error_exit(err: BaseException) -> tuple[int, str]:
    """``(exit code, one-line message)`` for an error that reached the CLI (RigError, OSError, ValueError)."""
    if isinstance(err, RigError):
        return EXIT_BAD_INPUT, _one_line(err)
    if isinstance(err, OSError):
        where = f"{err.filename}: " if err.filename else ""
        text = _one_line(f"{where}{err.strerror or err}")
        return (EXIT_BAD_INPUT if err.errno in _PATH_ERRNOS else EXIT_IO_ERROR), text
    return EXIT_BAD_INPUT, _one_line(f"{err}" or type(err).__name__)

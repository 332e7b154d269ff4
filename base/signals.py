"""Stop signals, handled from process start: SIGINT, SIGTERM, SIGHUP and SIGQUIT.

Closing a terminal (SIGHUP), ``kill`` (SIGTERM), Ctrl-\\ (SIGQUIT) and Ctrl-C (SIGINT)
must all take the rig to rest, not kill the process with the motor driven. The CLI
installs one :class:`SignalLatch` before anything else (before any device opens):

* while no device is open, a signal raises :class:`Interrupted` (a
  ``KeyboardInterrupt``) at once: nothing is moving, the command just ends (exit
  128 + the signal number);
* while the devices are open (:meth:`SignalLatch.deferred`), a handler never raises:
  it only counts. A handler that raised could cut the safety path itself, in the
  middle of a serial exchange; the runner reads the count at the start of every tick
  (at most one tick later) and starts the motor-off sequence. A second signal skips
  the ramp (STOP at once), a third stops the wait for the rig to come to rest.

No module state: the latch is an object the CLI passes to the runner.
"""

from __future__ import annotations

import signal
from contextlib import contextmanager
from typing import Iterator

__all__ = ["STOP_SIGNALS", "Interrupted", "SignalLatch"]

#: The signals that stop a run (those this platform has).
STOP_SIGNALS = tuple(getattr(signal, n) for n in ("SIGINT", "SIGTERM", "SIGHUP", "SIGQUIT") if hasattr(signal, n))


class Interrupted(KeyboardInterrupt):
    """A stop signal arrived while no device was open."""

    def __init__(self, signum: int):
        self.signum = int(signum)
        super().__init__(f"{signal.Signals(self.signum).name} received")


class SignalLatch:
    """Counts stop signals; raises :class:`Interrupted` only outside :meth:`deferred`.

    Attributes
    ----------
    count : int
        Stop signals received so far.
    first : int
        The number of the first one (0: none yet).
    """

    def __init__(self) -> None:
        self.count = 0
        self.first = 0
        self._deferring = 0
        self._previous: dict = {}

    def _handler(self, signum, frame) -> None:
        self.count += 1
        if not self.first:
            self.first = int(signum)
        if not self._deferring:
            raise Interrupted(signum)

    def install(self) -> bool:
        """Install the handlers (main thread only); False if they could not be installed."""
        try:
            for s in STOP_SIGNALS:
                self._previous[s] = signal.signal(s, self._handler)
        except ValueError:                      # not the main thread: leave the handlers alone
            self.restore()
            return False
        return True

    def restore(self) -> None:
        for s, h in self._previous.items():
            try:
                signal.signal(s, h)
            except (ValueError, TypeError):
                pass
        self._previous.clear()

    @contextmanager
    def installed(self) -> Iterator["SignalLatch"]:
        self.install()
        try:
            yield self
        finally:
            self.restore()

    @contextmanager
    def deferred(self) -> Iterator["SignalLatch"]:
        """While the devices are open: count only, never raise (the runner acts on the count)."""
        self._deferring += 1
        try:
            yield self
        finally:
            self._deferring -= 1

"""The live view's link to rerun: every call bounded, off the control loop, and a watchdog.

The control loop never calls rerun. It hands small tasks (closures) to
:class:`RerunLink`, which queues them (a bounded queue: a full queue drops the
task and counts it) for one worker thread, the only thread that talks to rerun.
The worker flushes the stream every ``flush_every_s`` with a timeout, so a
viewer that stops answering is noticed even though logging itself never blocks.

The watchdog (:meth:`RerunLink.check`, run on every hand-over, so at every tick
where samples arrive) declares the link failed when

* the spawned viewer process has exited (headless: no display; crashed; closed),
* one task has been running for ``stall_s`` (a viewer that accepts the connection
  but never reads),
* the periodic flush timed out ``max_flush_failures`` times in a row, or
* the queue stayed full for ``stall_s`` (the viewer cannot keep up);

then it stops handing over anything, reports the reason once through
``notify`` (the run records it as a WARNING event and goes on) and leaves the
worker behind: a daemon thread, so a stuck viewer can never keep the process
alive. :meth:`RerunLink.close` waits at most ``close_timeout_s``.

rerun registers an ``atexit`` handler that flushes every stream without a
timeout, which hangs the interpreter's exit forever when the viewer is alive but
not answering (measured with rerun-sdk 0.41): the link removes it
(``rerun.unregister_shutdown``) and closes its own stream with a timeout instead.
A stream that failed while the viewer is still up can still hold the exit (the
native stream's teardown, or a worker left in a native call: seen once in CI,
not reproduced in 30 runs here): :attr:`RerunLink.holds_exit` says so, and
``whirl`` then ends its process with ``os._exit`` once the run is SAFE and the
recording closed (``whirlrig.rig.cli.main``).
"""

from __future__ import annotations

import os
import queue
import shutil
import socket
import subprocess
import sys
import threading
from typing import Callable

from ..base.clock import NS_PER_S, Clock, MonotonicClock

__all__ = ["RerunLink", "ViewerProcess", "DEFAULT_BIND", "DEFAULT_PORT"]

#: The spawned viewer's gRPC server listens here unless the operator asks for more (``--viewer-bind``).
DEFAULT_BIND = "127.0.0.1"
DEFAULT_PORT = 9876


class ViewerProcess:
    """A rerun viewer started by us (so that we know when it dies), bound to ``bind``.

    The program is ``executable``, else the environment variable ``WHIRL_VIEWER``, else ``rerun`` on
    the PATH, else ``python -m rerun``. When something already listens on ``port`` (a viewer the
    operator left open), it is used and nothing is started.
    """

    def __init__(self, port: int = DEFAULT_PORT, bind: str = DEFAULT_BIND, executable: str | None = None,
                 memory_limit: str = "25%"):
        self.port = int(port)
        self.bind = str(bind)
        self.proc: subprocess.Popen | None = None
        if _listening(self.port):
            return
        exe = executable or os.environ.get("WHIRL_VIEWER") or shutil.which("rerun")
        cmd = [exe] if exe else [sys.executable, "-m", "rerun"]
        cmd += ["--port", str(self.port), "--bind", self.bind, "--memory-limit", memory_limit,
                "--expect-data-soon", "--hide-welcome-screen"]
        env = dict(os.environ, RERUN_APP_ONLY="true")
        self.proc = subprocess.Popen(cmd, stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL,
                                     stderr=subprocess.DEVNULL, env=env, start_new_session=True)

    @property
    def url(self) -> str:
        return f"rerun+http://127.0.0.1:{self.port}/proxy"

    def exit_code(self) -> int | None:
        """The viewer's exit code once it has exited (None while it runs, or when not ours)."""
        return None if self.proc is None else self.proc.poll()


def _listening(port: int) -> bool:
    try:
        with socket.create_connection(("127.0.0.1", port), timeout=0.2):
            return True
    except OSError:
        return False


_STOP = object()


class RerunLink:
    """A bounded, watched hand-over of rerun calls to one worker thread.

    Parameters
    ----------
    rec : rerun.RecordingStream
    viewer : ViewerProcess, optional
        The spawned viewer, watched for its exit.
    notify : callable, optional
        ``notify(reason)``, called once, from the caller's thread, when the link fails.
    wall : Clock, optional
        Wall clock of the watchdog (default: the host's monotonic clock).
    queue_tasks : int
        Bound of the task queue.
    stall_s, flush_every_s, flush_timeout_s, close_timeout_s : float
        Watchdog figures [s, wall time].
    max_flush_failures : int
        Consecutive timed-out flushes that fail the link.
    """

    def __init__(self, rec, *, viewer: ViewerProcess | None = None, notify: Callable[[str], object] | None = None,
                 wall: Clock | None = None, queue_tasks: int = 4096, stall_s: float = 3.0,
                 flush_every_s: float = 2.0, flush_timeout_s: float = 1.0, close_timeout_s: float = 2.0,
                 max_flush_failures: int = 2):
        import rerun as rr

        rr.unregister_shutdown()           # its exit-time flush has no timeout (see the module docstring)
        self.rec = rec
        self.viewer = viewer
        self.notify = notify
        self.wall = wall if wall is not None else MonotonicClock()
        self._stall_ns = int(stall_s * NS_PER_S)
        self._flush_every_ns = int(flush_every_s * NS_PER_S)
        self.flush_timeout_s = float(flush_timeout_s)
        self.close_timeout_s = float(close_timeout_s)
        self.max_flush_failures = int(max_flush_failures)
        self._q: queue.Queue = queue.Queue(maxsize=int(queue_tasks))
        self._busy_since: int | None = None        # wall ns when the running task started (worker writes)
        self._worker_error: str | None = None
        self._flush_failures = 0
        self._full_since: int | None = None
        self.failed: str | None = None
        self.dropped = 0
        self.tasks = 0
        self._closed = False
        self._notified = False
        self._thread = threading.Thread(target=self._work, name="whirl-live-view", daemon=True)
        self._thread.start()

    # -- the worker (the only thread that calls rerun) ---------------------------------------
    def _work(self) -> None:
        last_flush = self.wall.now_ns()
        while True:
            task = self._q.get()
            if task is _STOP:
                return
            self._busy_since = self.wall.now_ns()
            try:
                task(self.rec)
                now = self.wall.now_ns()
                if self._flush_every_ns > 0 and now - last_flush >= self._flush_every_ns:
                    last_flush = now
                    self._timed_flush()
            except Exception as err:  # noqa: BLE001 - any rerun error ends the live view, never the run
                self._worker_error = f"{type(err).__name__}: {err}"
                return
            finally:
                self._busy_since = None

    def _timed_flush(self) -> None:
        try:
            self.rec.flush(timeout_sec=self.flush_timeout_s)
            self._flush_failures = 0
        except RuntimeError:                 # "Flush timed out - not all log messages were sent"
            self._flush_failures += 1

    # -- the caller's side ---------------------------------------------------------------------
    @property
    def holds_exit(self) -> bool:
        """True when the interpreter's exit may wait on this stream: the link failed or was abandoned
        while the viewer process is still up (or is not ours to watch)."""
        return self.failed is not None and (self.viewer is None or self.viewer.exit_code() is None)

    @property
    def alive(self) -> bool:
        return self.failed is None and not self._closed

    def check(self) -> bool:
        """The watchdog: True while the link works. On a failure it stops the link and reports the
        reason once through ``notify`` (as soon as there is one)."""
        if self.failed is None:
            self.failed = self._diagnose()
        if self.failed is None:
            return True
        if self.notify is not None and not self._notified:
            self._notified = True
            self.notify(f"live view stopped: {self.failed}; the run goes on without it")
        return False

    def _diagnose(self) -> str | None:
        now = self.wall.now_ns()
        code = None if self.viewer is None else self.viewer.exit_code()
        busy = self._busy_since
        if code is not None:
            return f"the viewer process exited (code {code})"
        if self._worker_error is not None:
            return f"rerun error: {self._worker_error}"
        if busy is not None and now - busy >= self._stall_ns:
            return f"the viewer has not answered for {self._stall_ns / NS_PER_S:g} s"
        if self._flush_failures >= self.max_flush_failures:
            return f"the viewer has not taken the stream for {self._flush_failures} flushes in a row"
        if self._full_since is not None and now - self._full_since >= self._stall_ns:
            return "the viewer cannot keep up (its queue stayed full)"
        return None

    def set_notify(self, notify: Callable[[str], object]) -> None:
        """Report failures through ``notify`` (a failure already seen: at the next :meth:`check`)."""
        self.notify = notify

    def submit(self, task: Callable) -> bool:
        """Hand ``task(rec)`` to the worker; False (and nothing done) when the link has failed or is full."""
        if self._closed or not self.check():
            return False
        try:
            self._q.put_nowait(task)
        except queue.Full:
            self.dropped += 1
            if self._full_since is None:
                self._full_since = self.wall.now_ns()
            return False
        self._full_since = None
        self.tasks += 1
        return True

    def close(self) -> None:
        """Flush and disconnect within ``close_timeout_s`` (wall); abandon a stuck viewer. Safe twice."""
        if self._closed:
            return
        if self.check():
            timeout = self.close_timeout_s

            def _finish(rec) -> None:
                rec.flush(timeout_sec=timeout)
                rec.disconnect()

            real = MonotonicClock()                 # queue and thread timeouts are real time
            end = real.now_s() + timeout            # the whole close, whatever the backlog: bounded
            try:
                self._q.put(_finish, timeout=timeout)
                self._q.put(_STOP, timeout=max(end - real.now_s(), 0.01))
            except queue.Full:                   # the worker is that far behind: it is left behind
                pass
            self._thread.join(max(end - real.now_s(), 0.0) + 0.5)
            if self._thread.is_alive() and self.failed is None:
                self.failed = f"not closed within {timeout:g} s (abandoned)"
        if self.check() and self.dropped and self.notify is not None:
            self.notify(f"live view: {self.dropped} batches dropped (the viewer fell behind); the recording has "
                        f"every sample")
        self._closed = True

"""A tunnel campaign as a library object: :func:`build_session` -> :class:`Session`, ``Session.run()``.

``whirl run``, the tests and a notebook all run a plan the same way::

    session = build_session("flexible_pylon", "demonstrator", "sim", record="dry.mcap")
    session.subscribe(lambda item: ..., name="mine")     # any bus consumer (samples, events, ...)
    result = session.run()                               # -> procedures.runner.RunResult

What the session owns, in order (the safety design of ``procedures/runner.py`` unchanged):

1. ``build_session`` checks the rig's device URLs against the driver registry and, with
   ``backend='hardware'``, refuses simulated devices; it chooses the run's clock (a
   :class:`~whirlrig.base.clock.SimClock` on the twin, the monotonic clock on hardware) and
   opens the recording before any device (a path that cannot be written is an error before
   anything moves). The recorder dates its messages in Unix time from that clock (``clock=``).
2. ``run()`` opens the devices with the stop signals deferred (``base/signals.py``: while
   devices are open a signal only counts, and the runner stops the rig within one tick), then
   the live view and the operator input, and hands everything to the runner
   (:func:`whirlrig.rig.wiring.build_runner`). The runner subscribes every sink (recorder,
   live view, console display, and the ``subscribe``-d callbacks) to the acquisition bus behind
   a threaded sink; the motor-off sequence runs first and alone on every way out. A live-view
   failure becomes a WARNING event.
3. Whatever happens, the console, the recording and the live view are closed, each wrapped,
   and the devices last and always.

Injected callables (the procedure's services) go to the runner through ``predictor=`` and
``hooks=`` (keyword arguments of :func:`~whirlrig.rig.wiring.build_runner`): a new command of
the procedure machine gets its handler in the runner's dispatch table, and the callable it
needs (an operator prompt, a model update) is passed here.
"""

from __future__ import annotations

import sys
from contextlib import nullcontext
from datetime import datetime
from pathlib import Path
from typing import Any, Callable, Iterable, Mapping

__all__ = ["Session", "build_session", "with_sim_devices", "split_overrides"]


def with_sim_devices(rig):
    """A rig without a ``devices:`` section gets ``sim://`` devices (sim and wire backends only)."""
    from ..base.config import rig_from_dict
    from ..drivers.registry import KINDS

    if rig.get("devices") is not None:
        return rig
    d = rig.to_dict()
    src = d.pop("_source", "<rig>")
    d.pop("_dir", None)
    d["devices"] = {k: {"url": "sim://"} for k in KINDS}
    return rig_from_dict(d, src.split(" (with")[0])


def split_overrides(overrides: Iterable[str]) -> tuple[list[str], list[str]]:
    """``--set`` values: (rig overrides, plan overrides without their ``plan.`` prefix)."""
    rig, plan = [], []
    for o in overrides:
        if o.strip().startswith("plan."):
            plan.append(o.strip()[len("plan."):])
        else:
            rig.append(o)
    return rig, plan


def _load(rig, plan, overrides):
    """Rig and plan objects from names/paths (``--set`` style overrides, ``plan.`` for the plan's)."""
    from ..base.config import load_rig
    from ..procedures.plan import load_plan

    rig_over, plan_over = split_overrides(overrides)
    if isinstance(rig, (str, Path)):
        rig = load_rig(rig, rig_over)
    elif rig_over:
        raise ValueError("rig overrides need the rig by name or path (the rig object is already resolved)")
    if isinstance(plan, (str, Path)):
        plan = load_plan(plan, plan_over, rig=rig)
    elif plan_over:
        raise ValueError("plan overrides need the plan by name or path (the plan object is already resolved)")
    return rig, plan


class Session:
    """One run of a plan on a rig (built by :func:`build_session`; run it once with :meth:`run`).

    Attributes
    ----------
    rig, plan : the validated rig (sim devices filled in on the twin) and plan
    backend : ``sim``, ``wire`` or ``hardware``
    clock : the run's clock
    recorder : :class:`~whirlrig.rig.recording.Recorder` or None
    record_path : Path or None
    devices : the open :class:`~whirlrig.drivers.rigset.RigDevices` while the run goes (None before and after)
    runner : the :class:`~whirlrig.procedures.runner.Runner` once the run has started
    result : the :class:`~whirlrig.procedures.runner.RunResult` once it has ended
    """

    def __init__(self, rig, plan, backend: str, *, clock, pace, recorder, record_path, seed, display, operator,
                 live, sinks, predictor, hooks, max_duration_s, signals, model, real_time):
        self.rig, self.plan, self.backend = rig, plan, backend
        self.clock, self.pace = clock, pace
        self.recorder, self.record_path = recorder, record_path
        self.seed, self.model, self.real_time = seed, model, real_time
        self.display = display
        self.max_duration_s, self.signals = max_duration_s, signals
        self.predictor, self.hooks = predictor, dict(hooks or {})
        self._operator, self._live = operator, live
        self._sinks: list = list(sinks)
        self.devices = self.runner = self.result = self.live = self.operator = None
        self._started = False

    # ------------------------------------------------------------------ before the run
    def subscribe(self, consumer: Callable[[Any], None], name: str | None = None, topic: str | None = None) -> None:
        """Add a bus consumer (before :meth:`run`). It runs in its own thread behind a bounded queue; its
        failure is reported (a WARNING event, the result's messages) and never stops the run.

        Without ``topic`` it gets every item of the bus: sample batches (``.channel``: ``accel``,
        ``tach.rpm``, ...) and :class:`~whirlrig.base.bus.Record` documents (events, state, status,
        windows, assessments, the prediction, the outcome). With ``topic`` only the typed objects of
        one procedure topic (``"events"`` -> Event, ``"assessment"`` -> Assessment, ``"status"`` ->
        RunStatus, ``"windows"``, ``"state"``; or its MCAP topic ``/procedure/...``), or the samples of
        one channel (``"accel"``).
        """
        if self._started:
            raise RuntimeError("subscribe before run(): the bus is wired when the run starts")
        sink = consumer if topic is None else _OneTopic(consumer, topic)
        self._sinks.append((name or getattr(consumer, "__name__", None) or f"sink{len(self._sinks) + 1}", sink))

    def describe(self) -> str:
        """One line: the plan, its steps and speeds, the rig, the backend and the recording."""
        p = self.plan
        fast = " (fast, simulated time)" if self.backend != "hardware" and not self.real_time else ""
        return (f"plan {p.name} ({len(p.steps)} steps, {p.speeds_m_s[0]:g}-{p.max_speed_m_s:g} m/s at "
                f"{p.rotor_speed_rpm:g} rpm) on rig {self.rig.name}, backend {self.backend}{fast}; "
                f"recording {self.record_path}")

    # ------------------------------------------------------------------ the run
    def run(self, on_start: Callable[["Session"], None] | None = None):
        """Open the devices, run the plan to its end (DONE, SAFE or UNSAFE_UNCONFIRMED), close everything.

        ``on_start(session)`` is called once the devices are open, just before the first tick.
        Notes from closing the console, recording, live view or devices are appended to the
        result's ``messages``. Returns the :class:`~whirlrig.procedures.runner.RunResult`.
        """
        if self._started:
            raise RuntimeError("a session runs once; build a new one")
        self._started = True
        notes: list = []
        result = None
        with self.signals.deferred() if self.signals is not None else nullcontext():
            try:
                result = self._run_with_devices(on_start)
            finally:
                self._close_all(notes)
        result.messages.extend(notes)
        self.result = result
        return result

    def _run_with_devices(self, on_start):
        from ..drivers.rigset import open_rig_devices
        from .wiring import build_runner

        self.devices = open_rig_devices(self.rig, self.backend, clock=self.clock, seed=self.seed,
                                        prompt=self._manual_prompt, model=self.model)
        if self.recorder is not None:
            self.recorder.add_metadata("devices", self.devices.describe())
        live, op = self._live, self._operator
        self.live = live() if callable(live) and not hasattr(live, "set_notify") else live     # a factory, or the view
        self.operator = op(self.clock) if callable(op) else op
        self.runner = build_runner(self.rig, self.plan, self.devices, recorder=self.recorder, live=self.live,
                                   display=self.display, operator=self.operator, pace=self.pace,
                                   max_duration_s=self.max_duration_s, signals=self.signals, sinks=self._sinks,
                                   predictor=self.predictor, **self.hooks)
        if self.live is not None and hasattr(self.live, "set_notify"):
            self.live.set_notify(self._warn_live)     # a live-view failure: a WARNING event, the run goes on
        if on_start is not None:
            on_start(self)
        return self.runner.run()

    def _manual_prompt(self, text: str) -> str:
        """A ``manual://`` tunnel's prompt: through the operator channel, never blocking the safety loop
        on input() (it prints and returns at once; the pitot tells the loop when the speed is set)."""
        if self.operator is not None:
            self.operator.prompt(text)
        else:
            print(text, file=sys.stderr, flush=True)
        return ""

    def _warn_live(self, text: str) -> None:
        from ..procedures.events import Event, EventKind, EventLevel

        m = self.runner.machine
        m.events.append(Event(self.clock.now_ns(), EventKind.DEVICE, m.state.value, m.step_index, text,
                              {"device": "live view"}, EventLevel.WARNING))

    # ------------------------------------------------------------------ closing
    def _close_all(self, notes: list) -> None:
        """The runner already stopped the motor and closed its sinks; whatever fails here, the
        devices are closed last and always."""
        if self.display is not None:
            _close_quietly("console", self.display.close, notes)     # leaves the last status on the terminal
        if self.recorder is not None and self.recorder.is_open:
            _close_quietly("recording", self.recorder.close, notes)
        if self.live is not None:
            _close_quietly("live view", self.live.close, notes)
        if self.devices is not None:
            _close_quietly("devices", self.devices.close, notes)
            self.devices = None

    def close(self) -> None:
        """Close the recording of a session that was never run (``run`` closes everything itself)."""
        if not self._started and self.recorder is not None and self.recorder.is_open:
            self.recorder.close()

    def __enter__(self) -> "Session":
        return self

    def __exit__(self, *exc) -> None:
        self.close()


class _OneTopic:
    """A bus consumer that passes on one topic's typed objects (or one channel's samples)."""

    def __init__(self, consumer, topic: str):
        from ..base.bus import PROCEDURE_TOPICS

        self.consumer, self.topic = consumer, PROCEDURE_TOPICS.get(topic, topic)

    def __call__(self, item) -> None:
        from ..base.bus import Record

        if isinstance(item, Record):
            if item.topic == self.topic:
                self.consumer(item.payload if item.payload is not None else item.data)
        elif getattr(item, "channel", None) == self.topic:
            self.consumer(item)


def _close_quietly(what: str, fn, notes: list) -> None:
    """Close one thing; a failure is noted, never skips the next close (the devices last)."""
    try:
        fn()
    except Exception as err:  # noqa: BLE001 - closing must go on: the devices are closed after this
        notes.append(f"{what} close: {type(err).__name__}: {err}")


def _run_metadata(rig, plan, backend: str, clock, seed, real_time: bool, info: Mapping | None) -> dict:
    from whirlrig import __version__

    md = {"software": f"whirl-rig {__version__}", "plan": plan.name, "plan_file": plan.source, "rig": rig.name,
          "rig_file": str(rig.get("_source", "")), "backend": backend,
          "fast": str(backend != "hardware" and not real_time).lower(), "seed": "" if seed is None else str(seed),
          "command": "", "started": datetime.now().isoformat(timespec="seconds"), "clock": type(clock).__name__,
          "tick_s": str(plan.tick_s), "interlocks_disabled": ",".join(plan.disabled_interlocks)}
    md.update({k: str(v) for k, v in (info or {}).items()})
    return md


def _open_recorder(record, rig, plan, clock, metadata: dict, plan_file):
    """The recording, before any device opens: a path that cannot be written is an error."""
    import yaml

    from ..base.errors import ConfigError
    from ..procedures.plan import plan_path
    from .recording import Recorder, RecordingError

    recorder = None
    try:
        recorder = Recorder(record, clock=clock)          # log times: Unix epoch of the run clock
        recorder.add_metadata("run", metadata)
        recorder.add_attachment("rig.yaml", yaml.safe_dump(rig.to_dict(), sort_keys=False), "application/yaml")
        recorder.add_attachment("plan.yaml", yaml.safe_dump(plan.to_dict(), sort_keys=False), "application/yaml")
        if plan_file is not None:
            try:
                recorder.add_attachment("plan_source.yaml", plan_path(plan_file).read_text(encoding="utf-8"),
                                        "application/yaml")
            except (OSError, ConfigError):
                pass
        recorder.flush()
    except OSError as err:
        if recorder is not None:
            try:
                recorder.close()
            except OSError:
                pass                               # the file cannot even be finished: it was never usable
        raise RecordingError(record, f"cannot be written: {err.strerror or err}") from err
    return recorder


def _check_hooks(hooks: Mapping | None) -> None:
    """Hooks are keyword arguments of ``build_runner``: a misspelt one fails here, before any device opens."""
    import inspect

    from .wiring import build_runner

    params = inspect.signature(build_runner).parameters
    if any(p.kind is inspect.Parameter.VAR_KEYWORD for p in params.values()):
        return
    fixed = {"rig", "plan", "devs", "recorder", "live", "display", "operator", "pace", "max_duration_s", "signals",
             "sinks", "predictor"}
    unknown = sorted(set(hooks or ()) - (set(params) - fixed))
    if unknown:
        raise ValueError(f"unknown session hook(s) {', '.join(unknown)}; build_runner takes: "
                         f"{', '.join(sorted(set(params) - fixed)) or 'none'}")


def build_session(rig, plan, backend: str = "sim", *, overrides: Iterable[str] = (), record=None,
                  real_time: bool = False, seed: int | None = None, display=None, operator=None, live=None,
                  sinks: Iterable = (), predictor: Callable | None = None, hooks: Mapping[str, Any] | None = None,
                  max_duration_s: float | None = None, signals=None, run_info: Mapping | None = None,
                  plan_file=None, model=None) -> Session:
    """A :class:`Session` of ``plan`` on ``rig`` (module docstring).

    Parameters
    ----------
    rig, plan : validated objects (``load_rig``, ``load_plan``), or names/paths (packaged names:
        ``flexible_pylon``, ``demonstrator``) loaded with ``overrides``
    backend : ``sim`` (the digital twin in process), ``wire`` (the twin behind the real protocols)
        or ``hardware`` (the rig file's device URLs)
    overrides : ``KEY=VALUE`` rig overrides and ``plan.KEY=VALUE`` plan overrides (with names only)
    record : recording path (MCAP), a :class:`~whirlrig.rig.recording.Recorder`, or None (no recording)
    real_time : with ``sim``/``wire``: pace simulated time at wall-clock speed (default: as fast as the
        computer goes, a rehearsal). Hardware always runs in real time.
    seed : the twin's seed (default: the rig file's ``sim.seed``)
    display : the console (:class:`~whirlrig.procedures.display.StatusDisplay`), optional
    operator : an :class:`~whirlrig.procedures.operator.Operator`, or ``operator(clock)`` making one;
        default none (prompts time out)
    live : a :class:`~whirlrig.rig.live.LiveView`, or a callable making one (or None) once the devices
        are open; optional
    sinks : more ``(name, consumer)`` bus consumers (as :meth:`Session.subscribe`)
    predictor : ``ComputePrediction -> PredictionSummary`` (default: the rig's whirl prediction)
    hooks : more keyword arguments of :func:`~whirlrig.rig.wiring.build_runner` (the procedure's
        injected callables)
    max_duration_s : trip to SAFE after this much run time (unattended rehearsals)
    signals : an installed :class:`~whirlrig.base.signals.SignalLatch` (the CLI's): stop signals then
        take the rig SAFE; without one a Ctrl-C (KeyboardInterrupt) still does
    run_info : more entries of the recording's ``run`` metadata (e.g. the command line)
    plan_file : the plan file as written, attached to the recording (default: the plan's name or path
        when given as one)
    model : whirl model of the twin (default from ``sim.model``)
    """
    from ..base.clock import MonotonicClock, SimClock
    from ..drivers.rigset import BACKENDS, check_device_urls, refuse_simulated_devices
    from .recording import Recorder

    if backend not in BACKENDS:
        raise ValueError(f"backend must be one of {', '.join(BACKENDS)}, got {backend!r}")
    _check_hooks(hooks)
    if plan_file is None and isinstance(plan, (str, Path)):
        plan_file = plan
    rig, plan = _load(rig, plan, overrides)
    check_device_urls(rig)
    refuse_simulated_devices(rig, backend)
    if backend != "hardware":
        rig = with_sim_devices(rig)
    clock = MonotonicClock() if backend == "hardware" else SimClock()
    pace = MonotonicClock() if (backend != "hardware" and real_time) else None
    recorder, path = None, None
    if isinstance(record, Recorder):
        recorder, path = record, Path(record.path)
    elif record is not None:
        path = Path(record)
        recorder = _open_recorder(path, rig, plan, clock, _run_metadata(rig, plan, backend, clock, seed, real_time,
                                                                        run_info), plan_file)
    return Session(rig, plan, backend, clock=clock, pace=pace, recorder=recorder, record_path=path, seed=seed,
                   display=display, operator=operator, live=live, sinks=sinks, predictor=predictor, hooks=hooks,
                   max_duration_s=max_duration_s, signals=signals, model=model,
                   real_time=backend == "hardware" or real_time)

"""Sensor health figures for the interlocks: how much each accelerometer channel moves.

A working accelerometer on a spinning rig is never still: the rotor's 1P and 3P
lines (imbalance and blade passage, amplitudes growing with rpm^2), the whirl
modes driven by the tunnel's turbulence and the sensor's own noise all move it.
:class:`ActivityMonitor` (an acquisition-bus consumer) cuts the stream into
windows of ``window_s`` of device time and gives, per channel, the standard
deviation over the last complete window, and the channels whose value did not
change at all in it. The :class:`~whirlrig.procedures.interlocks.FrozenSensor`
interlock judges these figures while the rotor turns.
"""

from __future__ import annotations

import math
from typing import Callable

import numpy as np

from ..base.bus import Record
from ..base.clock import NS_PER_S
from ..base.samples import SampleBatch

__all__ = ["ActivityMonitor"]


def _default_columns(channel: str, names: tuple) -> list[int]:
    """Accelerometer columns: angular accelerations (``*_rad_s2``) and sensor axes (``*_m_s2``)."""
    return [i for i, n in enumerate(names) if str(n).endswith("_rad_s2") or str(n).endswith("_m_s2")]


class ActivityMonitor:
    """Per-window standard deviation of each accelerometer channel (module docstring).

    Attributes
    ----------
    activity : dict[str, float]
        Standard deviation over the newest complete window, per channel name.
    constant : tuple[str, ...]
        The channels that did not change at all over that window.
    window_end_ns : int
        Device time at which that window ended (-1 before the first).
    """

    def __init__(self, window_s: float = 1.0, select: Callable[[str, tuple], list[int]] | None = None):
        if not window_s > 0:
            raise ValueError(f"window_s must be positive, got {window_s}")
        self.window_ns = int(round(window_s * NS_PER_S))
        self.select = select or _default_columns
        self.activity: dict[str, float] = {}
        self.constant: tuple = ()
        self.window_end_ns = -1
        self._acc: dict[str, dict] = {}           # channel -> running window sums

    def __call__(self, item) -> None:
        if isinstance(item, Record) or not isinstance(item, SampleBatch) or len(item) == 0:
            return
        cols = self.select(item.channel, tuple(item.names))
        if not cols:
            return
        names = [item.names[i] for i in cols]
        t = np.asarray(item.t_ns, dtype=np.int64)
        v = np.asarray(item.values, dtype=float).reshape(len(t), -1)[:, cols]
        a = self._acc.get(item.channel)
        if a is None:
            a = self._acc[item.channel] = self._new(int(t[0]), v[0], names)
        start = 0
        while start < len(t):
            # the rows of this batch up to the end of the current window
            stop = start + int(np.searchsorted(t[start:], a["end"], side="left"))
            if stop > start:
                self._add(a, v[start:stop])
            if stop >= len(t):
                break
            self._close(a)
            a = self._acc[item.channel] = self._new(a["end"], v[stop], names)
            start = stop

    def _new(self, t0_ns: int, first: np.ndarray, names) -> dict:
        k = first.shape[0]
        return {"end": t0_ns + self.window_ns, "x0": first.copy(), "n": 0, "s": np.zeros(k), "ss": np.zeros(k),
                "lo": np.full(k, np.inf), "hi": np.full(k, -np.inf), "names": list(names)}

    @staticmethod
    def _add(a: dict, v: np.ndarray) -> None:
        d = v - a["x0"]                              # about the first value: no cancellation on a gravity offset
        a["n"] += v.shape[0]
        a["s"] += d.sum(axis=0)
        a["ss"] += (d * d).sum(axis=0)
        a["lo"] = np.minimum(a["lo"], v.min(axis=0))
        a["hi"] = np.maximum(a["hi"], v.max(axis=0))

    def _close(self, a: dict) -> None:
        n = a["n"]
        if n < 2:
            return
        mean = a["s"] / n
        std = np.sqrt(np.maximum(a["ss"] / n - mean * mean, 0.0))
        self.activity = {name: float(x) for name, x in zip(a["names"], std) if math.isfinite(x)}
        self.constant = tuple(name for name, lo, hi in zip(a["names"], a["lo"], a["hi"]) if hi == lo)
        self.window_end_ns = int(a["end"])

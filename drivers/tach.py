"""Magnetic tachometer, three magnets on the propeller (thesis Section 5.6).

The sensor gives one pulse per magnet, three per revolution. The device
timestamps each pulse with its own free-running microsecond counter (32 bit,
wraps every 71.6 min); the host never uses its receive time. A backend only
implements :meth:`TachDriver._read_pulses`.

Rotor speed (:class:`TachEstimator`)
------------------------------------
1. **Whole revolutions.** With m magnets per revolution, pulse k and pulse
   k - m R are exactly R revolutions apart whatever the magnet spacing, so

       rpm = 60 R / (t_k - t_{k - m R})

   (R = ``average_revs``, or fewer while the history fills). The pulse period
   alone, 60 / (m T), would carry the spacing error of each magnet pair (1 deg
   of spacing error is 0.8 % of rpm); the revolution average cancels it exactly.
   Timing jitter sigma on each pulse gives an rpm error of sqrt(2) sigma / (R T_rev).
2. **Glitch rejection.** A pulse earlier than ``(1 - tolerance)`` times the
   expected interval (the mean interval of the last revolution) is a glitch:
   rejected and counted; the history is kept. Real glitches are isolated; if
   ``magnets_per_rev`` of the last ``2 magnets_per_rev`` pulses were rejected, the
   estimate has locked onto a fraction of the true pulse rate (every other pulse,
   after a fast spin-up): the window restarts from the newest pulse (``resyncs``).
3. **Gaps.** A pulse later than ``(1 + tolerance)`` expected intervals means
   missed pulses or a jump in speed: the history restarts from it (state
   ``starting``), because a window with a missing pulse is not a whole number
   of revolutions.
4. **Signal loss.** No pulse for ``loss_periods`` expected intervals (or for the
   interval of ``min_rpm``) of *device* time: state ``lost`` and ``rpm = None``,
   never a stale rpm. The host also declares ``lost`` if the device itself is
   silent for ``timeout_s`` of host time.
"""

from __future__ import annotations

from collections import deque
from dataclasses import replace
from typing import Any, Mapping

import numpy as np

from ..base.clock import Clock
from ..base.samples import SampleBatch
from .api import TachReading
from .base import DriverBase, cfg_get

__all__ = ["TachEstimator", "TachDriver", "U32"]

U32 = 1 << 32


class TachEstimator:
    """Rotor speed from device pulse timestamps (pure, no I/O).

    Parameters
    ----------
    magnets_per_rev : pulses per revolution (3 on the rig)
    average_revs : revolutions averaged (whole revolutions only)
    tolerance : accepted pulse interval is (1 +- tolerance) x expected
    loss_periods : lost after this many expected intervals without a pulse
    min_rpm : below this speed the signal counts as lost [rpm]
    max_rpm : pulses closer than one interval at this speed are glitches before an
        expected interval is known [rpm] (the sensor reads up to 9000 rpm, Section 5.6)
    """

    def __init__(self, magnets_per_rev: int = 3, average_revs: int = 4, tolerance: float = 0.35,
                 loss_periods: float = 4.0, min_rpm: float = 150.0, max_rpm: float = 9000.0):
        if magnets_per_rev < 1 or average_revs < 1:
            raise ValueError("magnets_per_rev and average_revs must be >= 1")
        if not 0.0 < tolerance < 1.0:
            raise ValueError(f"tolerance must be in (0, 1), got {tolerance}")
        if not 0 < min_rpm < max_rpm:
            raise ValueError(f"need 0 < min_rpm < max_rpm, got {min_rpm}, {max_rpm}")
        self.m = int(magnets_per_rev)
        self.revs = int(average_revs)
        self.tol = float(tolerance)
        self.loss_periods = float(loss_periods)
        self.max_interval_us = 60e6 / (min_rpm * self.m)
        self.min_interval_us = 60e6 / (max_rpm * self.m)
        self._h: deque = deque(maxlen=self.m * self.revs + 1)
        self._rejects: deque = deque(maxlen=2 * self.m)
        self.resyncs = 0
        self.state = "starting"
        self.rpm: float | None = None
        self.last_pulse_us: int | None = None
        self.glitches = 0
        self.gaps = 0
        self.losses = 0
        self.pulses = 0
        self._t_ref_us: int | None = None

    def expected_interval_us(self) -> float | None:
        h = self._h
        if len(h) > self.m:
            return (h[-1] - h[-1 - self.m]) / self.m
        if len(h) >= 2:
            return float(h[-1] - h[-2])
        return None

    def feed(self, t_us: int) -> float | None:
        """One pulse at device time ``t_us`` (unwrapped) -> rpm, or None while there is no estimate."""
        t_us = int(t_us)
        h = self._h
        if self._t_ref_us is None:
            self._t_ref_us = t_us
        if h and t_us <= h[-1]:
            self.glitches += 1            # not after the last pulse: impossible, reject
            return None
        if not h:
            h.append(t_us)
            self._accepted(t_us, restart=True)
            return None
        dt = t_us - h[-1]
        te = self.expected_interval_us()
        if te is None or len(h) < 2:
            lo, hi = self.min_interval_us, self.max_interval_us
        else:
            lo, hi = (1.0 - self.tol) * te, (1.0 + self.tol) * te
        if dt < lo:
            self.glitches += 1
            self._rejects.append(True)
            if sum(self._rejects) >= self.m:
                # locked onto a fraction of the pulse rate: restart from this pulse
                self.resyncs += 1
                self._rejects.clear()
                h.clear()
                h.append(t_us)
                self._accepted(t_us, restart=True)
            return None
        self._rejects.append(False)
        if dt > hi:
            self.gaps += 1
            h.clear()
            h.append(t_us)
            self._accepted(t_us, restart=True)
            return None
        h.append(t_us)
        self._accepted(t_us)
        n = len(h) - 1
        if n < self.m:
            self.state = "starting"
            self.rpm = None
            return None
        r = min(self.revs, n // self.m)
        self.rpm = 60e6 * r / (h[-1] - h[-1 - self.m * r])
        self.state = "ok"
        return self.rpm

    def _accepted(self, t_us: int, restart: bool = False) -> None:
        self.pulses += 1
        self.last_pulse_us = t_us
        if restart:
            self.state = "starting"
            self.rpm = None

    def check(self, now_us: int) -> str:
        """Signal-loss check at device time ``now_us``; returns the state."""
        now_us = int(now_us)
        if self._t_ref_us is None:
            self._t_ref_us = now_us
        last = self._h[-1] if self._h else None
        te = self.expected_interval_us()
        limit = self.max_interval_us if te is None else min(self.loss_periods * te, self.max_interval_us)
        ref = last if last is not None else self._t_ref_us
        if now_us - ref > limit and self.state != "lost":
            self.force_lost()
        return self.state

    def force_lost(self) -> None:
        if self.state != "lost":
            self.losses += 1
        self.state = "lost"
        self.rpm = None
        self._h.clear()


class TachDriver(DriverBase):
    """Tachometer (:class:`~whirlrig.drivers.api.Tachometer`).

    Configuration (``rig.devices.tach``): ``magnets_per_rev``, ``average_revs``,
    ``tolerance_fraction``, ``loss_periods``, ``min_rpm``, ``max_rpm``, ``timeout_s``.

    ``poll()`` returns one :class:`SampleBatch` ``tach.rpm`` (one row per accepted
    pulse with an estimate, device time, value ``rotor_speed_rpm``).
    """

    kind = "tach"
    NAMES = ("rotor_speed_rpm",)

    def __init__(self, name: str, url, cfg: Mapping | None, clock: Clock, twin: Any = None):
        super().__init__(name, url, cfg, clock, twin)
        self.estimator = TachEstimator(
            magnets_per_rev=int(cfg_get(cfg, "magnets_per_rev", 3)),
            average_revs=int(cfg_get(cfg, "average_revs", 4)),
            tolerance=float(cfg_get(cfg, "tolerance_fraction", 0.35)),
            loss_periods=float(cfg_get(cfg, "loss_periods", 4.0)),
            min_rpm=float(cfg_get(cfg, "min_rpm", 150.0)),
            max_rpm=float(cfg_get(cfg, "max_rpm", 9000.0)))
        self.timeout_s = float(cfg_get(cfg, "timeout_s", 0.5))
        self._wrap = 0
        self._last_raw: int | None = None
        self._offset_ns: int | None = None
        self._last_heard_ns: int | None = None
        self._silent = False
        self._reading = TachReading(t_ns=-1, rpm=None, state="starting")

    # -- backend hook ----------------------------------------------------------------------------
    def _read_pulses(self) -> tuple[list[int], int | None]:
        """New pulse timestamps (raw 32-bit device microseconds, in order) and the device's
        current time (raw, or None if the backend does not know it)."""
        raise NotImplementedError

    # -- logic -------------------------------------------------------------------------------------
    def _unwrap(self, raw: int) -> int:
        raw = int(raw) % U32
        if self._last_raw is not None and raw < self._last_raw and self._last_raw - raw > U32 // 2:
            self._wrap += U32
        self._last_raw = raw
        return raw + self._wrap

    def _to_host_ns(self, t_us: int) -> int:
        return t_us * 1000 + (self._offset_ns or 0)

    def _open_internal(self) -> None:
        self._connect()
        self._last_heard_ns = self.clock.now_ns()

    def _connect(self) -> None:
        """Open the link (serial backends)."""

    def _poll(self) -> list:
        host_now = self.clock.now_ns()
        raw, now_raw = self._read_pulses()
        est = self.estimator
        if len(raw) or now_raw is not None:
            self._last_heard_ns = host_now
            self._silent = False
        pulses = [self._unwrap(r) for r in raw]
        dev_now = self._unwrap(now_raw) if now_raw is not None else (pulses[-1] if pulses else None)
        if self._offset_ns is None and dev_now is not None:
            self._offset_ns = host_now - dev_now * 1000
        t_out, rpm_out, seq_out = [], [], []
        for t in pulses:
            r = est.feed(t)
            if r is not None:
                t_out.append(self._to_host_ns(t))
                rpm_out.append(r)
                seq_out.append(est.pulses)
        self._count("frames_ok", len(pulses))
        if now_raw is not None:
            est.check(dev_now)
        elif self._last_heard_ns is not None and host_now - self._last_heard_ns > self.timeout_s * 1e9:
            if not self._silent:
                self._count("timeouts")
                self._fail(f"no data from the tachometer for {self.timeout_s} s")
                self._silent = True
            est.force_lost()
        if pulses:
            self._last_rx_ns = self._to_host_ns(pulses[-1])
        self._state = est.state
        last_t = self._to_host_ns(est.last_pulse_us) if est.last_pulse_us is not None else -1
        self._reading = TachReading(t_ns=last_t, rpm=est.rpm if est.state == "ok" else None, state=est.state,
                                    glitches=est.glitches, pulses=est.pulses)
        if not t_out:
            return []
        return [SampleBatch("tach.rpm", np.asarray(t_out, dtype=np.int64), np.asarray(rpm_out)[:, None],
                            np.asarray(seq_out, dtype=np.int64), self.NAMES)]

    def reading(self) -> TachReading:
        """The latest state; ``rpm`` is None unless the state is ``ok``. Call after :meth:`poll`."""
        self._require_open()
        return self._reading

    def health(self):
        h = super().health()
        c = dict(h.counters)
        c.update(glitches=self.estimator.glitches, gaps=self.estimator.gaps, losses=self.estimator.losses,
                 pulses=self.estimator.pulses)
        return replace(h, counters=c)

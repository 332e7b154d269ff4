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
5. **Implausible pulses.** A pulse stamped after the device's own clock (the last
   ``T`` frame, plus ``future_slack_s``) cannot have happened: rejected and counted
   (``implausible``). A pulse that still got in (no device time known yet) and sits
   far ahead of the real ones is undone by them: once ``magnets_per_rev + 1``
   consistent pulses arrived *before* the last accepted one, that one was the
   outlier, and the history restarts from them (``resyncs``): a few revolutions.
6. **Proof of rest** (``rpm_bound``). While the state is ``ok`` the bound is the
   estimate. Without pulses, a rotor that turned on average faster than
   60 / (m dt) rpm over the ``dt`` since the last pulse would have passed a magnet,
   so ``60 / (m dt)`` bounds it, on the device's clock (which must keep running:
   a silent device proves nothing). The bound is only believed when the pulses
   *before* the silence already showed the rotor slower than ``rest_proof_rpm``
   (or when no pulse came since the stream started): a sensor that goes quiet at
   speed is a lost signal, not a stopped rotor, and its bound is None (unknown).
   Physics: with the motor off the rotor decelerates continuously (aerodynamic
   torque and bearing friction), so its last pulses before standstill are slow.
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
    rest_proof_rpm : the pulses before a silence must show the rotor below this speed for the
        silence to prove rest (default ``min_rpm``) [rpm]
    future_slack_s : a pulse later than the device clock plus this is implausible [s]
    """

    def __init__(self, magnets_per_rev: int = 3, average_revs: int = 4, tolerance: float = 0.35,
                 loss_periods: float = 4.0, min_rpm: float = 150.0, max_rpm: float = 9000.0,
                 rest_proof_rpm: float | None = None, future_slack_s: float = 0.25):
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
        self.implausible = 0
        self._t_ref_us: int | None = None
        self.rest_proof_interval_us = 60e6 / ((rest_proof_rpm or min_rpm) * self.m)
        self.future_slack_us = float(future_slack_s) * 1e6
        self._slow_run = 0                            # consecutive accepted intervals slower than rest_proof_rpm
        self._ever_fast = False                       # an interval faster than rest_proof_rpm was ever seen
        self._behind: list[int] = []                 # pulses before the last accepted one
        self.rpm_bound: float | None = None

    def expected_interval_us(self) -> float | None:
        h = self._h
        if len(h) > self.m:
            return (h[-1] - h[-1 - self.m]) / self.m
        if len(h) >= 2:
            return float(h[-1] - h[-2])
        return None

    def feed(self, t_us: int, now_us: int | None = None) -> float | None:
        """One pulse at device time ``t_us`` (unwrapped) -> rpm, or None while there is no estimate.

        ``now_us``: the device's clock now, if known (a later pulse is implausible).
        """
        t_us = int(t_us)
        h = self._h
        if self._t_ref_us is None:
            self._t_ref_us = t_us
        if now_us is not None and t_us > now_us + self.future_slack_us:
            self.implausible += 1         # after the device's own clock: cannot have happened
            return None
        if h and t_us <= h[-1]:
            self.glitches += 1            # not after the last pulse: impossible, reject
            return self._behind_pulse(t_us)
        self._behind.clear()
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
        self.rpm_bound = self.rpm
        return self.rpm

    def _behind_pulse(self, t_us: int) -> float | None:
        """A pulse before the last accepted one: the start of a recovery if the last was the outlier."""
        b = self._behind
        if b and t_us <= b[-1]:
            b.clear()
        b.append(t_us)
        if len(b) < self.m + 1:
            return None
        d = np.diff(np.asarray(b[-(self.m + 1):], dtype=float))
        if d.min() >= self.min_interval_us and d.max() <= (1.0 + self.tol) * d.min() / (1.0 - self.tol):
            self.resyncs += 1
            self._h.clear()
            self._h.extend(b[-(self.m + 1):])
            self._slow_run = int(np.sum(d >= self.rest_proof_interval_us))
            self.last_pulse_us = self._h[-1]
            b.clear()
            r = 1
            self.rpm = 60e6 * r / (self._h[-1] - self._h[0])
            self.state = "ok"
            self.rpm_bound = self.rpm
            return self.rpm
        return None

    def _accepted(self, t_us: int, restart: bool = False) -> None:
        if self.last_pulse_us is not None and t_us > self.last_pulse_us:
            slow = (t_us - self.last_pulse_us) >= self.rest_proof_interval_us
            self._slow_run = self._slow_run + 1 if slow else 0
            self._ever_fast = self._ever_fast or not slow
        self.pulses += 1
        self.last_pulse_us = t_us
        if restart:
            self.state = "starting"
            self.rpm = None

    def check(self, now_us: int) -> str:
        """Signal-loss check at device time ``now_us``; returns the state (and updates ``rpm_bound``)."""
        now_us = int(now_us)
        if self._t_ref_us is None:
            self._t_ref_us = now_us
        last = self._h[-1] if self._h else None
        te = self.expected_interval_us()
        limit = self.max_interval_us if te is None else min(self.loss_periods * te, self.max_interval_us)
        ref = last if last is not None else self._t_ref_us
        if now_us - ref > limit and self.state != "lost":
            self.force_lost()
        self._update_bound(now_us)
        return self.state

    def _update_bound(self, now_us: int) -> None:
        if self.state == "ok":
            self.rpm_bound = self.rpm
            return
        if self.last_pulse_us is None:                  # no pulse since the stream started
            since = now_us - (self._t_ref_us if self._t_ref_us is not None else now_us)
        elif self._slow_run >= self.m or not self._ever_fast:
            # a revolution of slowing pulses before the silence, or a rotor never seen faster
            since = now_us - self.last_pulse_us
        else:
            self.rpm_bound = None                        # quiet at speed: a lost signal proves nothing
            return
        self.rpm_bound = 60e6 / (self.m * since) if since > 0 else None

    def force_lost(self, device_silent: bool = False) -> None:
        if self.state != "lost":
            self.losses += 1
        self.state = "lost"
        self.rpm = None
        self._h.clear()
        if device_silent:
            self.rpm_bound = None                        # no device clock: no proof of anything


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
        self._ref_us: int | None = None            # the newest trusted device time (T frames, accepted pulses)
        self._clock_at: tuple[int, int] | None = None   # (device us, host ns) of the newest device clock frame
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
        """The 32-bit device time nearest the newest trusted time (wraps every 71.6 min).

        The reference moves only with the device's clock frames and with accepted pulses,
        so one corrupt stamp cannot shift the unwrapping of the ones after it.
        """
        raw = int(raw) % U32
        ref = self._ref_us
        if ref is None:
            return raw
        base = ref - ref % U32
        return min((base - U32 + raw, base + raw, base + U32 + raw), key=lambda c: abs(c - ref))

    def _trust(self, t_us: int | None) -> None:
        if t_us is not None and (self._ref_us is None or t_us > self._ref_us):
            self._ref_us = int(t_us)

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
        if self._ref_us is None:
            first = now_raw if now_raw is not None else (raw[0] if len(raw) else None)
            self._ref_us = None if first is None else int(first) % U32
        dev_clock = self._unwrap(now_raw) if now_raw is not None else None
        if dev_clock is not None:
            self._trust(dev_clock)
            self._clock_at = (dev_clock, host_now)
        # the device's clock now: its last T frame moved on by the host time since (the two
        # clocks drift by ppm over those few seconds); pulses after it are implausible
        dev_est = None
        if self._clock_at is not None:
            dev_est = self._clock_at[0] + (host_now - self._clock_at[1]) // 1000
        if self._offset_ns is None:
            ref = dev_clock if dev_clock is not None else (self._unwrap(raw[-1]) if len(raw) else None)
            if ref is not None:
                self._offset_ns = host_now - ref * 1000
        pulses = []
        t_out, rpm_out, seq_out = [], [], []
        for r_ in raw:
            t = self._unwrap(r_)
            pulses.append(t)
            n0 = est.pulses + est.resyncs
            r = est.feed(t, dev_est)
            if est.pulses + est.resyncs != n0:
                self._trust(est.last_pulse_us)
            if r is not None:
                t_out.append(self._to_host_ns(t))
                rpm_out.append(r)
                seq_out.append(est.pulses)
        self._count("frames_ok", len(pulses))
        if dev_clock is not None:
            est.check(dev_clock)
        elif self._last_heard_ns is not None and host_now - self._last_heard_ns > self.timeout_s * 1e9:
            if not self._silent:
                self._count("timeouts")
                self._fail(f"no data from the tachometer for {self.timeout_s} s")
                self._silent = True
            est.force_lost(device_silent=True)
        if pulses:
            self._last_rx_ns = self._to_host_ns(pulses[-1])
        self._state = est.state
        last_t = self._to_host_ns(est.last_pulse_us) if est.last_pulse_us is not None else -1
        self._reading = TachReading(t_ns=last_t, rpm=est.rpm if est.state == "ok" else None, state=est.state,
                                    glitches=est.glitches, pulses=est.pulses,
                                    rpm_bound=None if self._silent else est.rpm_bound)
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
                 pulses=self.estimator.pulses, implausible=self.estimator.implausible,
                 resyncs=self.estimator.resyncs)
        return replace(h, counters=c)

"""What each channel measures: displacement, velocity or acceleration, from its name or metadata.

The rig's channels carry their unit in the name (``pitch_acc_rad_s2``, ``yaw_rad``); a CSV column
``pitch`` says nothing. The kind matters to the identification in two places:

* an accelerometer on a structure driven by forces sees the force directly, ``q'' = M^-1 (F u +
  p) - ...`` (feed-through): a tap is a spike and a release a jump in acceleration, which the
  filters smear over a few tenths of a second, so the free-decay window starts after them
  (:mod:`whirlrig.analysis.decay_detect`); under turbulence the feed-through adds a broadband part
  correlated with the modal response, which the ambient model's free residue and background
  absorb (:mod:`whirlrig.analysis.whittle`);
* the modal amplitudes are ``lambda^2`` times the displacement ones (velocity: ``lambda``): the
  same poles and the same pitch-yaw phase, so whirl tags and damping do not depend on the kind.

Rules (:func:`channel_kind`, first match on the lower-case name): an explicit kind in
``kinds``; ``acc``, ``_s2``, ``m_s2``, ``_g`` (units of acceleration) -> acceleration; ``vel``,
``rate``, ``_rad_s``, ``_m_s``, ``deg_s`` -> velocity; ``_rad``, ``_deg``, ``_m``, ``_mm`` ->
displacement; otherwise ``"unknown"`` (treated as displacement, which has no feed-through).
"""

from __future__ import annotations

import re
from typing import Mapping, Sequence

__all__ = ["KINDS", "channel_kind", "channel_kinds", "dominant_kind", "whirl_channel"]

KINDS = ("displacement", "velocity", "acceleration", "unknown")

_ACC = re.compile(r"(acc|_s2$|_s\^2$|m_s2|_g$)")
_VEL = re.compile(r"(vel|rate|_rad_s$|_m_s$|_deg_s$|_mm_s$)")
_DISP = re.compile(r"(_rad$|_deg$|_m$|_mm$|_angle$)")


def channel_kind(name: str, kinds: Mapping[str, str] | None = None) -> str:
    """The kind of channel ``name`` (module docstring), ``kinds`` overriding the name.

    Examples
    --------
    >>> channel_kind("pitch_acc_rad_s2"), channel_kind("yaw_rad"), channel_kind("pitch")
    ('acceleration', 'displacement', 'unknown')
    >>> channel_kind("pitch", {"pitch": "velocity"})
    'velocity'
    """
    if kinds and name in kinds:
        k = str(kinds[name])
        if k not in KINDS:
            raise ValueError(f"channel kind of '{name}' must be one of {KINDS}, got {k!r}")
        return k
    low = name.lower()
    if _ACC.search(low):
        return "acceleration"
    if _VEL.search(low):
        return "velocity"
    if _DISP.search(low):
        return "displacement"
    return "unknown"


def channel_kinds(names: Sequence[str], kinds: Mapping[str, str] | None = None) -> tuple[str, ...]:
    """:func:`channel_kind` of each name; every name in ``kinds`` must be a channel."""
    if kinds:
        unknown = [k for k in kinds if k not in names]
        if unknown:
            raise ValueError(f"channel_kinds names {unknown}, which are not channels (have {list(names)})")
    return tuple(channel_kind(n, kinds) for n in names)


def whirl_channel(name: str) -> str | None:
    """``"pitch"`` or ``"yaw"`` for a channel that measures one of them (``pitch``, ``pitch_acc_rad_s2``), else None."""
    low = name.lower()
    for axis in ("pitch", "yaw"):
        if low == axis or low.startswith(axis + "_"):
            return axis
    return None


def dominant_kind(kinds) -> str:
    """The kind that sets a record's settling after a tap: acceleration if any channel is one, then velocity, then
    displacement (``"unknown"`` if none is known)."""
    for k in ("acceleration", "velocity", "displacement"):
        if k in kinds:
            return k
    return "unknown"

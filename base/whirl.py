"""Whirl direction of a mode from its pitch and yaw components (thesis Sections 2.1, 3.5).

This module is the single place where the project decides whether a mode whirls
backward or forward. The predictions package imports it too, so it depends on
nothing but the standard library (``cmath``/``math``); it accepts Python or
numpy complex scalars.

Convention (decided by the lead from the thesis's frames, eq. 3.24-3.30,
3.84-3.86; use exactly this)
------------------------------------------------------------------------------
* The propeller spins counter-clockwise seen from the front
  (``rotation="ccw_from_front"``, the thesis's APC propeller, right-hand).
* Seen from the front, in screen coordinates (right, up), the pylon-tip
  position is ``(L * psi, L * theta)``: yaw moves the tip right, pitch up.
* A **backward** whirl mode moves the tip clockwise seen from the front
  (against the spin). In real time that is::

      theta(t) = A cos(w t),   psi(t) = B cos(w t - Delta),   Delta = +90 deg

  i.e. yaw lags pitch by a quarter period. A **forward** mode has
  ``Delta = -90 deg``.
* ``Delta`` is the phase lag of psi behind theta in the real motion, for
  ``w > 0``. For a complex mode shape (the eigenvector, or the identified
  shape, of the eigenvalue with **positive imaginary part**) that is
  ``Delta = arg(theta) - arg(psi)``, because the real motion is
  ``Re(phi e^{i w t})``.
* Backward if ``Delta`` is in (0, 180) deg, forward if in (-180, 0) deg,
  unknown if ``|sin Delta|`` is small (a planar, non-whirling motion) or if
  the amplitude ratio ``R = |psi| / (|theta| + |psi|)`` (eq. 3.142) is near 0
  or 1 (pure pitch or pure yaw: the direction is not observable).
* For ``rotation="cw_from_front"`` the labels swap (the geometric sense of the
  tip motion is the same; only its relation to the spin changes).

Note on the thesis's printed definition: eq. 3.143 writes
``Delta = arg psi - arg theta`` and Section 4.3.4 reports +90 deg for the
backward mode. The thesis does not say which member of the conjugate pair of
eigenvalues it reads the phases from; with the eigenvalue of negative
imaginary part, ``arg psi - arg theta`` equals the ``Delta`` defined above.
The number and its sign (+90 deg backward, -90 deg forward) therefore agree
with the thesis; only the bookkeeping is made explicit here.

Geometric check (the docstring example below): with ``theta = cos(w t)`` and
``psi = sin(w t)`` (``Delta = +90``) the tip ``(psi, theta)`` goes from
``(0, 1)`` (top) at ``t = 0`` to ``(1, 0)`` (right) a quarter period later:
clockwise seen from the front, against a counter-clockwise spin: backward.
"""

from __future__ import annotations

import cmath
import math

__all__ = [
    "ROTATIONS",
    "WHIRL_LABELS",
    "whirl_phase_deg",
    "amplitude_ratio",
    "classify_whirl",
]

#: accepted values of the ``rotation`` argument
ROTATIONS = ("ccw_from_front", "cw_from_front")
#: the labels :func:`classify_whirl` returns
WHIRL_LABELS = ("backward", "forward", "unknown")


def _as_complex(value: object, name: str) -> complex:
    try:
        z = complex(value)  # accepts int, float, complex, numpy scalars
    except (TypeError, ValueError) as err:
        raise TypeError(f"{name} must be a real or complex number, got {value!r}") from err
    if not (math.isfinite(z.real) and math.isfinite(z.imag)):
        raise ValueError(f"{name} must be finite, got {value!r}")
    return z


def whirl_phase_deg(theta: complex, psi: complex) -> float:
    """Phase lag ``Delta`` of yaw behind pitch in the real motion, in degrees.

    Parameters
    ----------
    theta, psi : complex
        Pitch and yaw components of the complex mode shape belonging to the
        eigenvalue with positive imaginary part (any common scale: angles,
        angular accelerations or sensor units, as long as both channels have
        the same sign convention and gain).

    Returns
    -------
    float
        ``Delta = arg(theta) - arg(psi)`` wrapped to (-180, 180] deg. +90 deg
        for a backward mode of a counter-clockwise propeller, -90 deg forward.
        ``nan`` if either component is zero (the phase is undefined).

    Examples
    --------
    >>> round(whirl_phase_deg(1.0, -1j), 6)   # theta = cos wt, psi = sin wt
    90.0
    >>> round(whirl_phase_deg(1.0, 1j), 6)    # psi leads theta: forward (ccw)
    -90.0
    """
    th = _as_complex(theta, "theta")
    ps = _as_complex(psi, "psi")
    if th == 0 or ps == 0:
        return float("nan")
    # arg(theta / psi) = arg theta - arg psi, already wrapped to (-pi, pi]
    return math.degrees(cmath.phase(th / ps))


def amplitude_ratio(theta: complex, psi: complex) -> float:
    """Amplitude ratio ``R = |psi| / (|theta| + |psi|)`` (thesis eq. 3.142).

    0.5 for a circular whirl, 0 for pure pitch, 1 for pure yaw; ``nan`` if both
    components are zero.
    """
    th = abs(_as_complex(theta, "theta"))
    ps = abs(_as_complex(psi, "psi"))
    if th + ps == 0:
        return float("nan")
    return ps / (th + ps)


def classify_whirl(
    theta: complex,
    psi: complex,
    rotation: str = "ccw_from_front",
    *,
    min_abs_sin: float = 0.25,
    ratio_limits: tuple[float, float] = (0.1, 0.9),
) -> str:
    """Classify a mode as ``"backward"``, ``"forward"`` or ``"unknown"``.

    Parameters
    ----------
    theta, psi : complex
        Pitch and yaw components of the mode shape of the eigenvalue with
        positive imaginary part (see :func:`whirl_phase_deg`).
    rotation : {"ccw_from_front", "cw_from_front"}
        Spin sense of the propeller seen from the front (upstream). The
        thesis's propeller is ``"ccw_from_front"``.
    min_abs_sin : float
        Below this ``|sin Delta|`` the tip motion is too close to a line to
        have a direction (default 0.25, i.e. ``Delta`` within about 14.5 deg
        of 0 or 180 deg).
    ratio_limits : (float, float)
        ``R`` outside this open interval means the mode is almost pure pitch
        or pure yaw: ``"unknown"``.

    Returns
    -------
    str
        ``"backward"`` (whirls against the spin), ``"forward"`` (with the
        spin) or ``"unknown"``.

    Examples
    --------
    >>> classify_whirl(1.0, -1j)
    'backward'
    >>> classify_whirl(1.0, -1j, rotation="cw_from_front")
    'forward'
    >>> classify_whirl(1.0, 0.9)   # in phase: planar motion
    'unknown'
    """
    if rotation not in ROTATIONS:
        raise ValueError(f"rotation must be one of {ROTATIONS}, got {rotation!r}")
    if not (isinstance(min_abs_sin, (int, float)) and 0.0 <= min_abs_sin < 1.0):
        raise ValueError(f"min_abs_sin must be a number in [0, 1), got {min_abs_sin!r}")
    lo, hi = ratio_limits
    if not (0.0 <= lo < hi <= 1.0):
        raise ValueError(f"ratio_limits must satisfy 0 <= lo < hi <= 1, got {ratio_limits!r}")
    delta = whirl_phase_deg(theta, psi)
    r = amplitude_ratio(theta, psi)
    if math.isnan(delta) or math.isnan(r) or not (lo < r < hi):
        return "unknown"
    s = math.sin(math.radians(delta))
    if abs(s) < min_abs_sin:
        return "unknown"
    # Delta in (0, 180): tip clockwise seen from the front.
    clockwise = s > 0
    if rotation == "ccw_from_front":
        return "backward" if clockwise else "forward"
    return "forward" if clockwise else "backward"

"""A mode growing under turbulence: its free response is a pair of poles, ``lambda`` and its mirror.

Under white forcing ``f`` a mode with ``lambda = sigma + i w`` (``sigma > 0``: growing) started at
``x_0`` is, over the record,

    x(t) = e^{lambda t} (x_0 + C) + u(t),   C = int_0^inf e^{-lambda s} f(s) ds,
    u(t) = - int_t^inf e^{lambda (t - s)} f(s) ds,

``u`` a stationary process with the mirrored pole ``-sigma + i w`` (the part the Whittle bound of
:func:`whirlrig.analysis.simulate.record_bounds` calls stationary). ``u`` and ``C`` are sums of the
same forcing: given ``C`` the stationary part has the mean ``E[u(t) | C] = -C e^{(-sigma + i w) t}``
(``Cov(u(t), C) = -q e^{(-sigma + i w) t} / 2 sigma``, ``Var C = q / 2 sigma``). The record's
deterministic part is therefore

    c e^{lambda t} + d e^{(-sigma + i w) t},   c = x_0 + C,  d = x_0 - c,

a growing and a decaying exponential at the same rate (from rest, ``x_0 = 0``: the ``sinh`` growth of a
mode driven by noise). A fit of the growth alone takes the decaying term's share of the window's first
``1 / sigma`` for a faster growth: on the 123 growing ambient records of DEV6-DEV9 (low_negative_damping,
200/200/100/100 seeds) with ``sigma T >= 3`` the growing mode's damping error over its tolerance had the
mean -0.10 (rms 0.365) with the growth alone, -0.01 (rms 0.332) with the pair (DEV9 9041: -1.041 % for
-1.000 %; with the pair -1.005 %).
:func:`with_mirrored_growth` refits each growing pole of such a window with its mirror (the two tied:
one decay rate and frequency, each its own amplitudes), the other poles and the drift held.

Only under turbulence (the window's residual coloured, :func:`whirlrig.analysis.tap_and_ambient.turbulence_in_window`):
a tap or release with no forcing has no stationary part and no such term.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
from scipy.optimize import least_squares

from .free_response import crop
from .modes import Mode
from .uncertainty import poly_columns

__all__ = ["with_mirrored_growth", "MIN_SIGMA_T"]

#: the pair is fitted on a window over which the growth is at least e^MIN_SIGMA_T: the two terms'
#: correlation over the window, ``sigma T / sinh(sigma T)``, is then below 0.3; at ``sigma T`` 0.8-1.7
#: (DEV6 6094, DEV7 7027, DEV9 9068: -0.05 % over 120-300 s) the two were not separable and the pair's
#: fit ran to zero growth (-0.0 % for -0.05 %, 1.0-1.2 tolerances off, where the growth alone was within
#: 0.3-1.0)
MIN_SIGMA_T = 3.0


def _columns(tt, lams):
    """Columns of ``Re(a e^{lambda t})`` per pole, ``(Re a, Im a)`` interleaved."""
    E = np.exp(np.outer(tt, np.asarray(lams, complex)))
    return np.stack([E.real, -E.imag], axis=2).reshape(tt.size, -1)


def _fit(tt, y, lam0, fixed, P):
    """(lam, amplitudes of lam, of its mirror, residual sum of squares, that of the single pole)."""
    def design(x):
        lam = complex(x[0], x[1])
        return np.column_stack([_columns(tt, [lam, complex(-x[0], x[1])] + fixed), P])

    def resid(x):
        B = design(x)
        coef, *_ = np.linalg.lstsq(B, y.T, rcond=None)
        return (y.T - B @ coef).ravel()

    scale = [max(abs(lam0.real), 1e-3), 1e-2 * abs(lam0.imag)]
    r = least_squares(resid, [lam0.real, lam0.imag], x_scale=scale, max_nfev=60)
    lam = complex(r.x[0], r.x[1])
    coef, *_ = np.linalg.lstsq(design(r.x), y.T, rcond=None)
    amp = coef[0] + 1j * coef[1]
    mirror_amp = coef[2] + 1j * coef[3]
    B1 = np.column_stack([_columns(tt, [lam0] + fixed), P])
    c1, *_ = np.linalg.lstsq(B1, y.T, rcond=None)
    rss1 = float(np.sum((y.T - B1 @ c1) ** 2))
    return lam, amp, mirror_amp, float(np.sum(r.fun ** 2)), rss1, r.success


def with_mirrored_growth(p, window, modes, k_poly: int, diag) -> tuple[list[Mode], list[Mode]]:
    """``modes`` with each growing pole (damping below -3 std, growing by ``e^MIN_SIGMA_T`` or more over
    the window) refitted with its mirror on ``window``
    (module docstring). The pair replaces the single pole when it converges near it (within 3 stds in
    frequency and 5 in damping: the refinement of a fit, not another one) and the mirror's term lowers
    the residual. The std is the single fit's (the forced-decay std of :mod:`whirlrig.analysis.free_response`:
    the pair adds one amplitude per channel, not information on the rate). ``diag["mirrored_growth"]``
    records each refit. Returns ``(modes, mirrors)``: the mirrors' fitted terms as modes (part of the
    growing mode's response: subtracted with it, never reported)."""
    pw = crop(p, window)
    tt = pw.t_s - pw.t_s[0]
    grow = [k for k, m in enumerate(modes) if m.damping_ratio + 3 * m.damping_ratio_std < 0
            and m.lam.real * float(tt[-1]) >= MIN_SIGMA_T]
    if not grow:
        return list(modes), []
    P = poly_columns(tt, max(int(k_poly), 1))
    out, mirrors = list(modes), []
    rec = diag.setdefault("mirrored_growth", [])
    for k in grow:
        m = modes[k]
        fixed = [o.lam for j, o in enumerate(modes) if j != k]
        lam, amp, mirror_amp, rss, rss1, ok = _fit(tt, pw.y, m.lam, fixed, P)
        f = lam.imag / (2 * math.pi)
        z = -lam.real / abs(lam)
        near = abs(f - m.frequency_hz) <= 3 * m.frequency_std_hz + 1e-9 and abs(z - m.damping_ratio) <= 5 * m.damping_ratio_std
        used = bool(ok and near and lam.real > 0 and rss < rss1)
        rec.append(dict(frequency_hz=float(f), damping_ratio=float(z), single_damping_ratio=m.damping_ratio,
                        damping_ratio_std=m.damping_ratio_std, rss_over_single=rss / max(rss1, 1e-300), used=used,
                        ))
        if used:
            out[k] = dataclasses.replace(m, frequency_hz=float(f), damping_ratio=float(z),
                                         shape=tuple(complex(x) for x in amp))
            mirrors.append(dataclasses.replace(out[k], damping_ratio=-float(z),
                                               shape=tuple(complex(x) for x in mirror_amp), method="mirror"))
    return out, mirrors


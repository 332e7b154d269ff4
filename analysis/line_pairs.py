"""Two stationary lines closer than a segment's resolution: the line test on segments as long as their beat.

:func:`whirlrig.analysis.lines.stationary_line_test` cuts the record into segments and asks whether
the complex amplitude at the candidate frequency stays put. A second line within a few segment
bins (``1 / T_s``) leaks into that amplitude with a phase that turns by ``2 pi df T_s`` from one
segment to the next: the pair beats, and each line passes for a mode (DEV6 rotor_lines_drift
6014: lines at 5.7055 and 5.7492 Hz, 0.044 Hz apart, 0.66 bins of 15 s segments; statistics 256
and 170 against a threshold of 28, both reported as modes at -0.0003 %).

The fix is in the segment length, not in the statistic: with segments of exactly ``m / df``
(``m`` the smallest integer giving the single test's shortest segment, ``max(4 s, 10 cycles)``)
the two lines are an integer number of bins apart, the rectangular window's leakage of each into
the other's amplitude is exactly zero, and so it is into the reference frequencies 2-5 bins out
(one of which, for ``m`` >= 2, is the other line: the reference variance is their median). Each
line is then the single test's stationary sinusoid, with its chi-square statistic (6014: 7.7 and
9.1 against 18.8, five 22.9 s segments). A mode of the structure is not made to pass: its complex
amplitude still decays after a tap (a 0.1 % mode at 5.7 Hz loses 58 % of it over one 23 s
segment) and diffuses under turbulence, whatever the segments' length. Fewer than 3 such segments
in the record: None (the record cannot tell the pair apart).
"""

from __future__ import annotations

import math

import numpy as np

from .lines import LineTest, stationary_line_test

__all__ = ["line_pair_test"]


def line_pair_test(y: np.ndarray, fs_hz: float, f1_hz: float, f2_hz: float) -> tuple[LineTest, LineTest] | None:
    """The stationary line test of each of two close frequencies on segments an integer number of
    their beat periods long (module docstring); None if fewer than 3 such segments fit."""
    y = np.atleast_2d(np.asarray(y, float))
    df = abs(f2_hz - f1_hz)
    if df <= 0:
        return None
    shortest = max(4.0, 10.0 / min(f1_hz, f2_hz))
    m = max(1, math.ceil(shortest * df - 1e-9))
    ns = int(round(m * fs_hz / df))
    J = y.shape[1] // ns if ns > 0 else 0
    if J < 3:
        return None
    tests = [stationary_line_test(y[:, : J * ns], fs_hz, f, n_segments=J) for f in (f1_hz, f2_hz)]
    if any(x is None for x in tests):
        return None
    return tests[0], tests[1]

"""Fourth identification round (issue 10), growing: taps on ambient response, growing modes.

Pinned DEV4 development records (each failed on main efd3f3e), a limit-cycle record built here
(the digital twin's soft amplitude limit, :mod:`whirlrig.drivers.sim.whirl`) and the statistics of
the vector autoregression's pole std.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from whirlrig.analysis.arx import var_poles
from whirlrig.analysis.evaluation import make_case, score
from whirlrig.analysis.identify import identify


def _limit_cycle_record(limited: bool, seed: int = 3):
    """A backward mode growing at -0.6 % (2.2 Hz) and a forward one at 3.5 % (4.1 Hz) under white
    turbulence, tapped at 2 s; ``limited``: the twin's limiter, a decay of the whole state at
    ``5 ((a - 0.5) / 0.5)^2`` 1/s above half the limit ``a`` (reached some 12 s after the tap)."""
    fs, dur, t_tap = 100.0, 40.0, 2.0
    dt = 1 / fs
    lams = [complex(0.006 * 2 * math.pi * 2.2, 2 * math.pi * 2.2 * math.sqrt(1 - 0.006**2)),
            complex(-0.035 * 2 * math.pi * 4.1, 2 * math.pi * 4.1 * math.sqrt(1 - 0.035**2))]
    shapes = np.array([[1.0, 1j], [1.0, -1j]])          # backward and forward circular whirl
    rho = np.exp(np.array(lams) * dt)
    n = int(dur * fs)
    rng = np.random.default_rng(seed)
    e = 0.004 * (rng.standard_normal((2, n)) + 1j * rng.standard_normal((2, n)))
    z = np.zeros(2, complex)
    a_lim = 1.0 * math.exp(lams[0].real * 12.0) * 2     # half the limit 12 s after the tap
    out = np.empty((2, n), complex)
    for i in range(n):
        if i == int(t_tap * fs):
            z = z + np.array([1.0, 0.6])
        z = rho * z + e[:, i]
        a = abs(z[0]) / a_lim
        if limited and a > 0.5:
            z = z * math.exp(-5.0 * (2 * a - 1) ** 2 * dt)
        out[:, i] = z
    y = np.real(shapes.T @ out) + 0.002 * rng.standard_normal((2, n))
    t = np.arange(n) * dt
    return t, {"pitch_rad": y[0], "yaw_rad": y[1]}, t_tap


def _backward(res):
    return min(res.modes, key=lambda m: abs(m.frequency_hz - 2.2))


def test_limit_cycle_is_fitted_on_its_linear_part():
    t, sig, tap = _limit_cycle_record(limited=True)
    res = identify(t, sig, taps_s=[tap])
    m = _backward(res)
    assert "limit_cycle" in res.diagnostics and any(w.startswith("limit cycle:") for w in res.warnings)
    assert res.window_s[1] < 20.0
    assert abs(m.damping_ratio - (-0.006)) <= 3 * m.damping_ratio_std, (m.damping_ratio, m.damping_ratio_std)


def test_linear_growth_is_not_called_a_limit_cycle():
    t, sig, tap = _limit_cycle_record(limited=False)
    res = identify(t, sig, taps_s=[tap])
    m = _backward(res)
    assert "limit_cycle" not in res.diagnostics and not any("limit cycle" in w for w in res.warnings)
    assert res.window_s[1] > 35.0
    assert abs(m.damping_ratio - (-0.006)) <= 3 * m.damping_ratio_std


def test_var_pole_std_is_calibrated_on_a_growing_mode_under_turbulence():
    """A mode growing at -0.3 % driven by white noise, 2 channels, 40 seeds: the autoregression's
    damping error over its own std has rms near 1 and no bias."""
    fs = 25.0
    lam = complex(0.003 * 2 * math.pi * 2.0, 2 * math.pi * 2.0)   # growing: Re(lambda) > 0
    rho = np.exp(lam / fs)
    errs = []
    for seed in range(40):
        rng = np.random.default_rng(seed)
        n = 1500
        e = rng.standard_normal(n) + 1j * rng.standard_normal(n)
        z = np.empty(n, complex)
        z[0] = 3.0
        for i in range(1, n):
            z[i] = rho * z[i - 1] + e[i]
        y = np.vstack([z.real, z.imag]) + 0.05 * rng.standard_normal((2, n))
        a = min(var_poles(y, fs, 2), key=lambda p: abs(p.frequency_hz - 2.0))
        errs.append((a.damping_ratio + 0.003) / a.damping_ratio_std)
    errs = np.array(errs)
    assert 0.6 < float(np.sqrt(np.mean(errs**2))) < 1.5
    assert abs(float(np.mean(errs))) < 0.5


# DEV4 records that failed on main efd3f3e (category, seed)
PINNED = [
    ("low_negative_damping", 4022),   # growing -0.20 %: the fit lost it, SSI said +0.14 +- 0.11 %
    ("low_negative_damping", 4004),   # a spurious 1.41 Hz pole (4.9 +- 3.0 %) under the growing mode
    ("tap_on_ambient", 4017),         # forward 4.17 %: 3.87 +- 0.10 % combined (1.01 tolerances)
    ("coloured_forcing", 4021),       # forward 1.76 %: 1.89 +- 0.06 % (1.03 tolerances)
]


@pytest.mark.parametrize("category,seed", PINNED)
def test_pinned_dev4_records(category, seed):
    case = make_case(category, seed)
    res = identify(case.record.t_s, case.record.signals, **case.kwargs)
    s = score(case, res.modes)
    bad = [(m.frequency_hz, m.damping_ratio, m.found, m.error, m.tolerance) for m in s.modes if not m.ok]
    assert s.ok, (bad, s.spurious)

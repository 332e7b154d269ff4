"""Tenth identification round, near-zero and growing modes (DEV10 low_negative_damping, record_length).

* a diffusing component whose Whittle fit ran below the resolution keeps its subspace pole with the std
  at ``|sigma| T = 1`` (:func:`whirlrig.analysis.ambient._at_pole_resolved_std`): the Fisher std at a
  pole near zero decay grows like ``1 / |zeta|`` (the likelihood is flat there), and 2.2 % at a
  -0.0005 % pole dropped the 0.051 % backward mode (10017: lost, the worst failure of all);
* a subspace pole's growth stands only where the record holds it
  (:func:`whirlrig.analysis.ambient_growth.growth_contradicted`): 10079's 2.69 %-damped forward mode
  came out of SSI at -1.107 % over 42 s, a growth of e^13 its component does not show, and was reported
  growing (the spurious growth an interlock trips on);
* in a growth window a decaying pole whose damping the window determines is kept from 0.3 of the
  detection threshold (:data:`whirlrig.analysis.free_path.GROWTH_DAMPED_SNR`, was 0.5): 10061's released
  2.9 % forward mode under a -1 % growth reached 80 only.

Each pinned record failed on main 296cf32 (DEV10 development records).
"""

import functools
import math

import numpy as np
import pytest

from _near_flutter import identified as _identified
from _near_flutter import misses
from whirlrig.analysis.ambient_growth import growth_contradicted, log_growth

identified = functools.lru_cache(maxsize=4)(_identified)


@pytest.mark.parametrize("category, seed", [
    ("low_negative_damping", 10017),   # ambient 120 s: backward 0.051 % lost (std 2.2 % at its -0.0005 % pole)
    ("record_length", 10079),          # ambient 42 s: forward 2.69 % read -1.107 % (growing)
    ("low_negative_damping", 10061),   # release, 31 s under a -1 % growth: forward 2.9 % lost (statistic 80 < 100)
])
def test_tenth_round_near_zero_and_growing_records_meet_every_target(category, seed):
    _, res, s = identified(category, seed)
    assert s.ok, misses(s, res)


def test_the_near_zero_backward_mode_has_a_resolution_std():
    case, res, _ = identified("low_negative_damping", 10017)
    (b,) = [m for m in res.modes if abs(m.frequency_hz - 2.277) < 0.01]
    bound = case.bounds[0].damping_ratio_std          # 0.092 %
    assert abs(b.damping_ratio) < 1e-4
    assert 0.5 * bound < b.damping_ratio_std < 1.5 * bound


def test_the_forward_mode_is_not_reported_growing():
    _, res, _ = identified("record_length", 10079)
    (g,) = res.diagnostics["growth_unsupported"]
    assert abs(g["frequency_hz"] - 4.486) < 0.01 and "does not rise" in g["why"]
    assert all(m.damping_ratio > 0 for m in res.modes)


def _narrowband(rng, n, fs, lam, c=0.0):
    """A complex OU mode at the stationary pole ``-|Re lam| + i Im lam`` plus ``c e^{lam t}``, real part
    along a circular shape, with a little white noise."""
    dt = 1.0 / fs
    rho = np.exp(complex(-abs(lam.real), lam.imag) * dt)
    e = (rng.standard_normal(n) + 1j * rng.standard_normal(n)) * math.sqrt(1 - abs(rho) ** 2)
    u = np.empty(n, complex)
    u[0] = (rng.standard_normal() + 1j * rng.standard_normal()) / math.sqrt(2)
    for k in range(1, n):
        u[k] = rho * u[k - 1] + e[k]
    z = u + c * np.exp(lam * dt * np.arange(n))
    return np.vstack([z.real, -z.imag]) + 0.01 * rng.standard_normal((2, n)), (1.0, 1j)


def test_growth_contradicted_tells_a_growing_component_from_a_stationary_one():
    fs, T = 20.0, 60.0
    n = int(fs * T)
    lam = complex(0.1, 2 * math.pi * 3.0)          # sigma T = 6
    rng = np.random.default_rng(7)
    stationary, shape = _narrowband(rng, n, fs, lam)
    growing, _ = _narrowband(rng, n, fs, lam, c=1.0)
    assert growth_contradicted(stationary, fs, lam, shape)
    assert not growth_contradicted(growing, fs, lam, shape)
    assert log_growth(growing, fs, lam, shape) > 0.5 * (2 * lam.real * T / 3)
    # a decaying pole or a growth too small to judge is never contradicted
    assert not growth_contradicted(stationary, fs, complex(-0.1, lam.imag), shape)
    assert not growth_contradicted(stationary, fs, complex(0.04, lam.imag), shape)

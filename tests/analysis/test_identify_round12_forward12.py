"""Twelfth identification round (forward12): spurious poles beside the forward mode.

Around a tap, the ambient response of the record reports a mode of its own (one the tap window
lost) on a clear peak, with no record half to confirm it (:func:`whirlrig.analysis.tap_and_ambient.with_ambient`).
A hump of the forcing spectrum makes a clear peak too; its diagram poles scatter over the model
orders by more than their own half-power half-width, a structural pole's do not
(:func:`whirlrig.analysis.tap_and_ambient._order_unstable`). A broad forcing bump comes back as a
pole at 10-20 %: a mode reported this way must have its damping placed 2 stds inside the plausible
range (:func:`whirlrig.analysis.tap_and_ambient._beyond_plausible`).

Two tap modes of one shape that agree with one ambient mode around the tap are the tap fit's split
of that mode (:func:`whirlrig.analysis.tap_and_ambient._split_in_window`): the ambient estimate is
reported, not two modes.

The likelihood-ratio search for a strongly damped mode (:mod:`whirlrig.analysis.damped_search`) fits a
coloured forcing's hump under a mode's skirt as a 4-5 % pole about twice its background; a searched
pole, which no persistence over the model orders supports, needs a peak ``MIN_SEARCHED_PEAK`` (3)
times its background.

Each pinned record fails on main ed8ff0d (DEV12 development records).
"""

import functools
import types

import pytest

from _near_flutter import identified as _identified
from _near_flutter import misses
from whirlrig.analysis.tap_and_ambient import _beyond_plausible, _order_unstable

identified = functools.lru_cache(maxsize=2)(_identified)


@pytest.mark.parametrize("category, seed, reason", [
    ("acceleration", 12088, "scatter over the orders"),   # 3.521 Hz 2.97 %, the 3.2 Hz turbulence corner's hump
    ("coloured_forcing", 12085, "plausible range"),       # 1.602 Hz 9.92 +- 2.41 %, a 9 %-damped forcing bump
])
def test_twelfth_round_no_forcing_hump_reported_around_a_tap(category, seed, reason):
    _, res, s = identified(category, seed)
    assert s.ok, misses(s, res)
    assert any(reason in r["reason"] for r in res.diagnostics["rejected"]), "the hump's pole was dropped"


@pytest.mark.parametrize("category, seed", [
    ("coloured_forcing", 12032),   # 3.516 Hz 4.61 % from the search, on an 8.9 %-damped forcing bump at 3.46 Hz
    ("coloured_forcing", 10007),   # DEV10: 2.731 Hz 4.41 % from the search, 2.03 times its background
])
def test_twelfth_round_no_searched_mode_on_a_forcing_hump(category, seed):
    _, res, s = identified(category, seed)
    assert s.ok, misses(s, res)
    assert any("times its background (< 3)" in str(x["why_not"]) for x in res.diagnostics["damped_search"])


def test_a_searched_mode_on_a_peak_three_times_its_background_stays():
    """DEV10 coloured_forcing 10073: the 4.55 Hz 4.79 % forward mode found by the search only, on a peak
    3.64 times its background (the lowest of the true searched modes on DEV9-DEV12)."""
    _, res, s = identified("coloured_forcing", 10073)
    assert s.ok, misses(s, res)
    assert any(m.method == "ssi+whittle search" for m in res.modes)


@pytest.mark.parametrize("category, seed", [
    ("non_circular", 12050),   # 3.487 Hz 1.65 %: tap poles 3.385 and 3.504 Hz (MAC 0.999), reported as two
    ("sample_rate", 11023),    # DEV11: 4.473 Hz 4.31 %: tap poles 4.417 and 4.543 Hz (MAC 1.000)
])
def test_twelfth_round_a_mode_split_in_the_tap_window_is_one(category, seed):
    _, res, s = identified(category, seed)
    assert s.ok, misses(s, res)
    assert any(m.get("split_in_window") for m in res.diagnostics["ambient_around_tap"]["modes"])


def _cluster(f, zeta, spread):
    return types.SimpleNamespace(frequency_hz=f, damping_ratio=zeta, frequency_spread_hz=spread)


def test_order_stability_against_the_half_power_half_width():
    """A pole whose cluster scatters by more than f |zeta| (at least 1 / T) is no stable pole; one that
    scatters by less, or a mode with no cluster near it (2 %), is left alone."""
    a = types.SimpleNamespace(frequency_hz=3.52)
    T = 300.0
    assert _order_unstable(a, [_cluster(3.523, 0.0041, 0.026)], T) is not None     # DEV12 12088's hump
    assert _order_unstable(a, [_cluster(3.523, 0.03, 0.029)], T) is None           # 0.106 Hz wide: stable
    assert _order_unstable(a, [_cluster(3.523, 0.0001, 0.003)], T) is None         # within 1 / T
    assert _order_unstable(a, [_cluster(3.7, 0.001, 0.05)], T) is None             # another peak's cluster
    assert _order_unstable(a, [], T) is None


def test_damping_placed_inside_the_plausible_range():
    a = types.SimpleNamespace(damping_ratio=0.0992, damping_ratio_std=0.0241)
    assert _beyond_plausible(a, (-0.05, 0.10)) is not None                  # DEV12 12085's bump
    a = types.SimpleNamespace(damping_ratio=0.0627, damping_ratio_std=0.0115)
    assert _beyond_plausible(a, (-0.05, 0.10)) is None                      # DEV11 11056's forward mode

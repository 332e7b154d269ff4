"""Twelfth identification round (close12): close pairs, one of them lost or both read as one.

* A weak mode of a close pair released with a stronger one (:func:`whirlrig.analysis.free_path._era_modes`,
  ``FREE_DAMPED_SNR``): DEV12 close_modes 12064's 2.113 Hz mode at 1.60 %, 0.17 Hz above a 0.48 % one,
  reached a detection statistic of 185 against 200 on a white residual while the window determined its
  damping (1.46 +- 0.22 %), and was dropped.
* A neighbour too weak to report still in a mode's neighbourhood (:mod:`whirlrig.analysis.ambient_split`,
  step 5): DEV12 close_modes 12006's 0.62 % mode at 2.613 Hz read 1.13 +- 0.17 % (1.03 tolerances), the
  weak 1.65 % neighbour 0.16 Hz below under its skirt; the mode is now reported from the pair model, the
  neighbour is not reported.
* The start pole the two second-pole searches share (:mod:`whirlrig.analysis.second_pole`).

12064 and 12006 fail on main ed8ff0d (DEV12 development records).
"""

import functools
import math

from _near_flutter import identified as _identified
from _near_flutter import misses
from whirlrig.analysis import ambient_split, close_neighbour
from whirlrig.analysis.second_pole import start_pole

identified = functools.lru_cache(maxsize=2)(_identified)


def test_the_weak_mode_of_a_released_pair_is_kept_when_its_damping_is_determined():
    _, res, s = identified("close_modes", 12064)
    assert s.ok, misses(s, res)
    weak = min(res.modes, key=lambda m: abs(m.frequency_hz - 2.113))
    assert abs(weak.frequency_hz - 2.113) < 0.02 and weak.method == "era", misses(s, res)
    assert weak.damping_ratio >= 4 * weak.damping_ratio_std     # the rule's condition: determined
    assert len([m for m in res.modes if 1.0 <= m.frequency_hz <= 6.0]) == 3


def test_a_weak_neighbour_in_the_neighbourhood_is_modelled_not_reported():
    _, res, s = identified("close_modes", 12006)
    assert s.ok, misses(s, res)
    tests = [t for t in res.diagnostics["split_tests"] if t.get("nuisance")]
    assert len(tests) == 1 and abs(tests[0]["frequency_hz"] - 2.451) < 0.02
    assert tests[0]["nuisance_limit"] <= tests[0]["likelihood_ratio"] < tests[0]["limit"]
    assert not [m for m in res.modes if m.method == "ssi+whittle split"], misses(s, res)
    mode = min(res.modes, key=lambda m: abs(m.frequency_hz - 2.613))
    assert mode.damping_ratio < 0.010, misses(s, res)     # 1.13 % from the single-pole fit, truth 0.62 %


def test_single_modes_take_no_nuisance_pole():
    # last round's single modes (close11): a strongly damped forward mode, a lightly damped one
    for category, seed in (("close_modes", 11081), ("record_length", 11084)):
        _, res, s = identified(category, seed)
        assert s.ok, misses(s, res)
        assert not any(t.get("nuisance") for t in res.diagnostics["split_tests"])


def test_the_searches_share_one_start_pole():
    f, z = 2.3, 0.008
    w = 2 * math.pi * f
    assert start_pole(f, z) == complex(-z * w, w * math.sqrt(1 - z * z))
    assert not hasattr(close_neighbour, "_pole") and not hasattr(ambient_split, "_pole")
    assert close_neighbour.start_pole is start_pole and ambient_split.start_pole is start_pole

"""calibrate_pylon's priors and starts: what the beam's update needs once the tube's modulus is fitted
(predictions/updating.py: the modulus, the clamp and the tip inertia form a shallow valley with local minima).

* A prior is one more residual: two parameters the data see only as a product are resolved by a prior on one
  of them, and the posterior std of that one is the prior's (the data say nothing about it alone).
* Starts: from a start in a local minimum's basin the fit stays there; with a start in the other basin the
  lowest cost is kept.
* Bad priors are a clear error naming the parameter.
* calibrate_extended: where the smaller family fits and one extended fit from its optimum does not reject
  it, the starts are not searched (the campaign's nominal update); where the data ask for the extension it
  is searched and taken; the priors enter both fits and the reason names them.
"""

from __future__ import annotations


import pytest

from whirlrig.analysis.calibrate import GroundTestPoint, calibrate_pylon


def _product(p, rpm):
    return [{"whirl": "backward", "frequency_hz": p["a"] * p["b"], "damping_ratio": 0.01}]


def _product_points():
    return [GroundTestPoint(r, ({"whirl": "backward", "frequency_hz": 2.0, "damping_ratio": 0.01,
                                 "frequency_std_hz": 0.002},)) for r in (500.0, 1000.0)]


def test_a_prior_resolves_a_product_and_its_std_is_the_prior():
    res = calibrate_pylon(_product_points(), _product, {"a": 1.5, "b": 1.3}, fit_damping=False,
                          priors={"b": (1.0, 0.1)})
    assert res.params["a"] * res.params["b"] == pytest.approx(2.0, rel=1e-3)
    assert res.params["b"] == pytest.approx(1.0, rel=1e-3)                  # the data do not pull it
    assert res.params_std["b"] == pytest.approx(0.1, rel=0.05)              # relative std, log space


def _two_basins(p, rpm):
    """The frequency is right at a = 1 and at a = 4; the damping only at a = 4 (the global minimum)."""
    a = p["a"]
    return [{"whirl": "backward", "frequency_hz": 3.0 + 0.05 * (a - 1) ** 2 * (a - 4) ** 2,
             "damping_ratio": 0.01 + 0.0005 * (a - 4) ** 2}]


def _basin_points():
    return [GroundTestPoint(1000.0, ({"whirl": "backward", "frequency_hz": 3.0, "damping_ratio": 0.01,
                                      "frequency_std_hz": 0.003, "damping_ratio_std": 2e-4},))]


def test_the_lowest_cost_start_is_kept():
    local = calibrate_pylon(_basin_points(), _two_basins, {"a": 1.1})
    assert local.params["a"] < 2.0                                          # one start: the local minimum
    both = calibrate_pylon(_basin_points(), _two_basins, {"a": 1.1}, starts=[{"a": 3.5}])
    assert both.params["a"] == pytest.approx(4.0, abs=0.05) and both.cost < local.cost
    same = calibrate_pylon(_basin_points(), _two_basins, {"a": 3.5}, starts=[{"a": 1.1}])
    assert same.params["a"] == pytest.approx(both.params["a"], abs=1e-6)     # the order of the starts does not matter


@pytest.mark.parametrize("priors, text", [({"c": (1.0, 0.1)}, "'c'"), ({"b": (1.0, 0.0)}, "std > 0"),
                                          ({"b": (-1.0, 0.1)}, "value > 0")])
def test_bad_priors_are_a_clear_error(priors, text):
    with pytest.raises(ValueError, match=text):
        calibrate_pylon(_product_points(), _product, {"a": 1.5, "b": 1.3}, fit_damping=False, priors=priors)


def _with_extra(p, rpm):
    """``a`` alone explains the data when ``c`` = 1; the frequency grows with rpm by ``c``."""
    return [{"whirl": "backward", "frequency_hz": p["a"] * (1.0 + 1e-4 * rpm * (p.get("c", 1.0) - 1.0)),
             "damping_ratio": 0.01}]


def _points_of(c):
    return [GroundTestPoint(r, ({"whirl": "backward", "frequency_hz": 2.0 * (1.0 + 1e-4 * r * (c - 1.0)),
                                 "damping_ratio": 0.01, "frequency_std_hz": 0.002},)) for r in (0.0, 500.0, 1000.0)]


def test_the_extension_is_held_without_a_search_where_the_smaller_family_fits(monkeypatch):
    import whirlrig.analysis.calibrate as cal

    calls = []
    real = cal.calibrate_pylon

    def counting(*a, **k):
        calls.append(len(k.get("starts") or ()))
        return real(*a, **k)

    monkeypatch.setattr(cal, "calibrate_pylon", counting)
    held = cal.calibrate_extended(_points_of(1.0), _with_extra, {"a": 1.7}, {"c": 1.0}, fit_damping=False,
                                  starts=[{"c": 1.5}, {"c": 0.5}], priors={"a": (2.0, 0.5), "c": (1.0, 0.1)})
    assert "held" in held.extension and "passes" in held.extension and held.fitted == ("a",)
    assert "priors: a 2 +- 50 %, c 1 +- 10 %" in held.extension
    assert calls == [0, 0]                      # the smaller family and one extended fit from its optimum
    calls.clear()
    taken = cal.calibrate_extended(_points_of(1.3), _with_extra, {"a": 1.7}, {"c": 1.0}, fit_damping=False,
                                   starts=[{"c": 1.5}, {"c": 0.5}], priors={"c": (1.0, 0.5)})
    assert "fitted as well" in taken.extension and taken.params["c"] == pytest.approx(1.3, rel=0.01)
    assert calls[-1] == 3                       # the search: the optimum's start and the two given

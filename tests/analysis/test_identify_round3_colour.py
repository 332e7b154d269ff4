"""Third identification round, ambient records (:mod:`whirlrig.analysis.whittle`,
:mod:`whirlrig.analysis.ambient`, :func:`whirlrig.analysis.identify.identify`):

* two modes sharing a neighbourhood are fitted jointly: a planar mode 7 % from the backward one
  comes out unbiased with an honest std (fitted alone, the backward peak's skirt biases it);
* a pole that one neighbour's pole fits as well (likelihood ratio) is the diagram's split of that
  peak and is not reported (records of ``DEV3_SEEDS`` with a spurious mode before);
* a mode the subspace method finds growing in an ambient record, where the free-response fit of
  the record holds no growth, is reported from its stationary fit (a 2 %-damped forward mode came
  back at -1 % before);
* a strongly damped, weakly excited forward mode (4.8-5.2 %) in a 120 s ambient record is found:
  its low, broad peak is clear by its likelihood ratio though no record half shows it (bump
  forcing, ``DEV2_SEEDS``), and a subspace pole too lightly damped for it no longer sets a window
  too narrow for its peak (rotor lines).
"""

import math

import numpy as np
import pytest

from _near_flutter import identified, misses
from whirlrig.analysis.identify import identify
from whirlrig.analysis.simulate import Forcing, LinearPylon, Lines, record_bounds, simulate
from whirlrig.analysis.whittle import fit_ambient_mode


def _close_mode_errors(n_seeds):
    """Damping errors and stds of the planar mode and the backward mode, fitted alone and jointly,
    over ``n_seeds`` 300 s white-forced records, each fit started off the true pole (as a subspace
    estimate is: damping 1.3 times, frequency 0.3 % high)."""
    sysm = LinearPylon.whirl((2.0, 0.008), (3.8, 0.03)).with_planar_mode(2.1, 0.01, 0.04)
    modes = sysm.modes()
    out = {"alone": [], "joint": []}
    bounds = None
    for seed in range(n_seeds):
        rec = simulate(sysm, fs_hz=20.0, duration_s=300.0, forcing=Forcing(psd=1e-6), snr_db=30.0, lines=Lines(),
                       seed=seed)
        if bounds is None:
            bounds = record_bounds(rec)
        y = np.vstack(list(rec.signals.values()))
        y = y - y.mean(axis=1, keepdims=True)
        starts = [complex(1.3 * m.lam.real, 1.003 * m.lam.imag) for m in modes]
        for k in (0, 1):
            others = [s for j, s in enumerate(starts) if j != k]
            for name, oth in (("alone", ()), ("joint", others)):
                f = fit_ambient_mode(y, 20.0, starts[k], modes[k].shape, others=oth)
                out[name].append((k, -f.lam.real / abs(f.lam) - modes[k].damping_ratio, f.std.damping_ratio_std))
    return {n: np.array(v) for n, v in out.items()}, bounds, modes


def test_joint_fit_of_close_modes_is_unbiased_with_an_honest_std():
    res, bounds, modes = _close_mode_errors(24)
    assert abs(modes[1].frequency_hz / modes[0].frequency_hz - 1) < 0.08      # the category's close mode
    planar = {n: r[r[:, 0] == 1] for n, r in res.items()}
    b = bounds[1].damping_ratio_std
    rmse = {n: float(np.sqrt(np.mean(r[:, 1] ** 2))) for n, r in planar.items()}
    # alone, the backward peak's skirt under the planar one biases it: several bounds
    assert rmse["alone"] > 2.5 * b, rmse
    assert rmse["joint"] < 1.8 * b, rmse
    assert abs(float(np.mean(planar["joint"][:, 1]))) < 0.5 * b
    # the joint Fisher std is honest: errors over stds have an rms near 1 (neither far over nor under)
    zr = float(np.sqrt(np.mean((planar["joint"][:, 1] / planar["joint"][:, 2]) ** 2)))
    assert 0.5 < zr < 1.6, zr
    # the backward mode does not lose by the joint fit
    back = {n: r[r[:, 0] == 0] for n, r in res.items()}
    rb = {n: float(np.sqrt(np.mean(r[:, 1] ** 2))) for n, r in back.items()}
    assert rb["joint"] < 1.5 * bounds[0].damping_ratio_std, rb


def test_a_pole_outside_the_neighbourhood_changes_nothing():
    sysm = LinearPylon.whirl((2.0, 0.008), (3.8, 0.03))
    rec = simulate(sysm, fs_hz=20.0, duration_s=200.0, forcing=Forcing(psd=1e-6), snr_db=30.0, lines=Lines(), seed=3)
    y = np.vstack(list(rec.signals.values()))
    m, far = sysm.modes()
    a = fit_ambient_mode(y, 20.0, m.lam, m.shape)
    b = fit_ambient_mode(y, 20.0, m.lam, m.shape, others=[far.lam])
    assert a.lam == b.lam and a.std == b.std and a.nll == b.nll
    # the likelihoods of models on the same bins compare: the joint one is at least as likely
    c = fit_ambient_mode(y, 20.0, far.lam, m.shape, window_pole=m.lam)
    assert math.isfinite(c.nll) and c.nll >= a.nll - 1e-6 * abs(a.nll)


@pytest.mark.parametrize("category, seed", [
    ("coloured_forcing", 3001),   # bump forcing: a split of the backward peak at 2.42 Hz was reported
    ("coloured_forcing", 3003),   # bump forcing: a split of the forward peak at 3.51 Hz
    ("acceleration", 3008),       # a 2.1 %-damped forward mode reported growing (-1.0 %)
    ("coloured_forcing", 2001),   # a 4.8 %-damped forward mode under bump forcing: found in neither half
    ("rotor_lines_drift", 2011),  # a 5.2 %-damped forward mode: its damping std 4 times the bound
])
def test_third_round_ambient_cases_meet_their_targets(category, seed):
    _, res, s = identified(category, seed)
    assert s.ok, misses(s, res)


def test_a_growth_the_free_response_does_not_hold_is_said():
    """DEV3 acceleration 3008: the subspace method's -1.0 % for a 2.1 %-damped forward mode is replaced
    by the stationary fit, and the result says so (the operator sees that a growth was overruled)."""
    _, res, _ = identified("acceleration", 3008)
    assert res.diagnostics["growth_unsupported"]
    assert any("growing" in w and "stationary" in w for w in res.warnings), res.warnings

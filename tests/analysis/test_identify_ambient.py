"""Ambient (turbulence-driven) identification: the issue's targets on seeded 300 s records.

Target: damping-ratio error median <= 15 %, worst <= 40 % (a handful of records).

The statistical limit: each whirl mode's modal coordinate driven by white
noise is a complex Ornstein-Uhlenbeck process, whose decay rate cannot be
estimated from T seconds better than var(sigma) = |sigma| / T, i.e.
std(zeta) / zeta = 1 / sqrt(zeta |lambda| T): 15-17 % for the 1-1.5 %-damped
1.6-1.8 Hz modes below (the issue quotes ~12 % for 1 % at 2 Hz, which is
1 / sqrt(2 zeta omega T)). A "worst of 10 modes <= 40 %" is therefore a
2.5-3 sigma bound: the default test uses one fixed set of seeds; the slow
test looks at the distribution over 100 modes.
"""

import numpy as np
import pytest

from whirlrig.analysis.identify import identify
from whirlrig.analysis.signals import SyntheticMode, ambient

# (backward f, zeta), (forward f, zeta), forcing: spread over the ranges
CASES = [
    ((1.8, 0.010), (3.6, 0.015), "white"),
    ((2.1, 0.020), (3.7, 0.010), "colored"),
    ((1.6, 0.015), (4.2, 0.008), "white"),
    ((2.5, 0.008), (4.5, 0.025), "colored"),
    ((3.0, 0.030), (4.0, 0.012), "white"),
]


def _run(method, base, cases=CASES):
    errs, spurious, wrong, normalised = [], 0, 0, []
    for i, (b, f, forcing) in enumerate(cases):
        modes = (SyntheticMode(*b, "backward"), SyntheticMode(*f, "forward"))
        rec = ambient(modes, seed=1000 * base + i, forcing=forcing)
        res = identify(rec.t_s, rec.signals, method=method)
        assert res.excitation == "ambient"
        used = set()
        for m in modes:
            c = [x for x in res.modes if abs(x.frequency_hz / m.frequency_hz - 1) < 0.03]
            assert c, f"{method}: mode {m} not found in {res.modes}"
            used.add(id(c[0]))
            errs.append(abs(c[0].damping_ratio / m.damping_ratio - 1))
            normalised.append((c[0].damping_ratio - m.damping_ratio) / c[0].damping_ratio_std)
            wrong += c[0].whirl != m.whirl
            assert c[0].crb_ratio is None  # the CRB of a deterministic signal does not apply
        spurious += sum(1 for x in res.modes if id(x) not in used and 1 <= x.frequency_hz <= 6)
    return np.array(errs), spurious, wrong, np.array(normalised)


def test_ambient_targets_ssi():
    errs, spurious, wrong, nz = _run("ssi", 0)
    print(f"ambient SSI: damping error median {np.median(errs):.3f} worst {errs.max():.3f}; "
          f"normalised error rms {np.sqrt(np.mean(nz ** 2)):.2f}")
    assert np.median(errs) <= 0.15
    assert errs.max() <= 0.40
    assert spurious == 0 and wrong == 0


@pytest.mark.parametrize("method", ["era", "rdt"])
def test_ambient_next_era_and_random_decrement(method):
    errs, spurious, wrong, _ = _run(method, 0, CASES[:2])
    print(f"ambient {method}: damping error median {np.median(errs):.3f} worst {errs.max():.3f}")
    assert np.median(errs) <= 0.20
    assert errs.max() <= 0.40
    assert spurious == 0 and wrong == 0


@pytest.mark.slow
def test_ambient_error_distribution_over_100_modes():
    errs, nzs = [], []
    for base in range(10):
        e, spurious, wrong, nz = _run("ssi", base)
        assert spurious == 0 and wrong == 0
        errs.extend(e)
        nzs.extend(nz)
    errs = np.array(errs)
    print(f"100 modes: median {np.median(errs):.3f}, 90th percentile {np.percentile(errs, 90):.3f}, "
          f"worst {errs.max():.3f}, > 40 %: {np.mean(errs > 0.4):.2%}, "
          f"normalised rms {np.sqrt(np.mean(np.square(nzs))):.2f}")
    assert np.median(errs) <= 0.15
    assert np.percentile(errs, 90) <= 0.30
    # the reported std is calibrated: errors / std have an rms near 1
    assert 0.7 < np.sqrt(np.mean(np.square(nzs))) < 1.5

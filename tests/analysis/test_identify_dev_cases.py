"""Records of the second development batch (``DEV2_SEEDS``) that the identification got wrong before
the second round, one per fix (:mod:`whirlrig.analysis.identify`, :mod:`whirlrig.analysis.free_response`):

* a tap on the ambient response whose polish dropped every pole (spurious neighbours inflated the
  true modes' stds; now the weakest pole goes first);
* a slowly growing mode over 300 s whose free-response prescreen zeroed every detection statistic
  (a spurious pole growing e^30 swamped the basis), so the sign came from the stationary subspace
  fit and was wrong;
* a growing record whose forward mode the subspace method lost under the growing one (now found
  on the record with the fitted growing response subtracted);
* a short ambient record with a false event: the fit kept no mode, and nothing was reported.

Plus the residual the tap-on-ambient path uses: the fitted tap response is gone from it.
"""

import numpy as np
import pytest

from _near_flutter import identified, misses
from whirlrig.analysis.identify import identify
from whirlrig.analysis.tap_and_ambient import ambient_residual
from whirlrig.analysis.modes import Mode
from whirlrig.analysis.preprocess import Prepared


@pytest.mark.parametrize("category, seed", [
    ("low_negative_damping", 2011), ("low_negative_damping", 2007), ("record_length", 2017),
    # 300 s growing: the polish of ten candidate poles on the whole record takes ~30 s
    pytest.param("low_negative_damping", 2017, marks=pytest.mark.slow)])
def test_second_round_cases_meet_their_targets(category, seed):
    _, res, s = identified(category, seed)
    assert s.ok, misses(s, res)


def test_ambient_residual_removes_the_fitted_tap_response():
    fs, tap_s = 25.0, 10.0
    t = np.arange(int(60 * fs)) / fs
    lam = complex(-0.1, 2 * np.pi * 2.0)
    shape = (1.0 + 0.5j, 0.3 - 1.0j)
    t0 = 10.2
    y = np.zeros((2, t.size))
    on = t >= tap_s
    y[:, on] = np.real(np.outer(shape, np.exp(lam * (t[on] - t0))))
    p = Prepared(t_s=t, y=y, fs_hz=fs, factor=1, band_hz=(0.5, 10.0), offsets=np.zeros(2), noise_psd=None,
                 fs_raw_hz=fs)
    mode = Mode(2.0, float(-lam.real / abs(lam)), shape, ("pitch", "yaw"), "backward", "era", 1e-3, 1e-4)
    assert abs(mode.lam - lam) < 1e-9
    r, outside = ambient_residual(p, tap_s, (t0, 60.0), [mode])
    assert outside == pytest.approx(t[-1] - 60.0 + tap_s)
    assert np.max(np.abs(r.y)) < 1e-9 * np.max(np.abs(y))
    assert np.array_equal(r.y[:, t < tap_s - 0.1], y[:, t < tap_s - 0.1])

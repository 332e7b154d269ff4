"""The Whittle fit converges to the constrained maximum from any reasonable start
(:func:`whirlrig.analysis.whittle.fit_ambient_mode`, module docstring step 3).

The record is ``DEV3_SEEDS`` record_length 3014 (a 41 s ambient record, its backward mode
0.48 %-damped at 2.20 Hz): with the subspace estimate's starting pole (3.1 % damped, 2.17 Hz) the
fitted background falls to its floor, and the Fisher scoring in the original parameters stopped
at its first step (every halving left the region ``n0 > 0``), so the estimate was the start.
"""

import math

import numpy as np
import pytest

from whirlrig.analysis.evaluation import make_case
from whirlrig.analysis.whittle import fit_ambient_mode

#: the starting pole [1/s] the subspace diagram gives for the backward mode of that record
START = complex(-0.42, 13.63)


@pytest.fixture(scope="module")
def record():
    rec = make_case("record_length", 3014).record
    y = np.vstack(list(rec.signals.values()))
    return y - y.mean(axis=1, keepdims=True), 1.0 / (rec.t_s[1] - rec.t_s[0]), rec.modes[0]


def test_displaced_starts_converge_to_the_same_estimate(record):
    y, fs, mode = record
    bandwidth = abs(START.real)       # half-power bandwidth [rad/s] of the starting pole
    fits = [fit_ambient_mode(y, fs, complex(dz * START.real, START.imag + db * bandwidth), mode.shape,
                             window_pole=START)                      # the same bins for every start
            for dz in (0.7, 1.0, 1.3) for db in (-2.0, 0.0, 2.0)]
    ref = fits[4]
    assert all(f is not None and f.converged for f in fits)
    zeta = np.array([-f.lam.real / abs(f.lam) for f in fits])
    freq = np.array([f.lam.imag / (2 * math.pi) for f in fits])
    assert np.max(np.abs(zeta - zeta[4])) < 1e-3 * ref.std.damping_ratio_std, zeta
    assert np.max(np.abs(freq - freq[4])) < 1e-3 * ref.std.frequency_std_hz, freq
    # the estimate left its start (it stayed on it before), and the likelihood is the same maximum
    assert abs(zeta[4] - (-START.real / abs(START))) > 0.5 * ref.std.damping_ratio_std
    nll = np.array([f.nll for f in fits])
    assert np.max(np.abs(nll - nll[4])) < 1e-6 * abs(nll[4])


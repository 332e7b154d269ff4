"""Fifth identification round, ambient records: the strongly damped modes the subspace diagram missed
(:mod:`whirlrig.analysis.damped_search`, step 8 of :mod:`whirlrig.analysis.ambient`).

* a 1.7-5.8 %-damped mode with no persistent subspace cluster (or whose cluster's fit went astray) is
  found by the likelihood-ratio test of one more mode against the fitted model;
* a weak subspace pole on that broad peak (a 1.2 % pole at 4.016 Hz beside a 4.6 % mode at 4.32 Hz)
  gives way to it;
* the test's false alarms: on records without such a mode, the search adds nothing (a broad pole in
  the valley between two modes' skirts, a pole held at its start by the background's floor).

Each pinned record of ``DEV5_SEEDS`` failed on the fourth round's code (main 77444cc).
"""

import functools
import math

import numpy as np
import pytest
from scipy.stats import chi2

from _near_flutter import identified as _identified
from _near_flutter import misses
from whirlrig.analysis.damped_search import FALSE_ALARM, damped_candidates
from whirlrig.analysis.signals import SyntheticMode, ambient

identified = functools.lru_cache(maxsize=4)(_identified)


@pytest.mark.parametrize("category, seed", [
    ("record_length", 5020),    # 4.50 Hz at 5.8 %, 30 s: no cluster near it
    ("acceleration", 5019),     # 3.47 Hz at 3.9 %: no cluster near it
    ("sample_rate", 5004),      # 4.32 Hz at 4.6 %: its cluster's fit stayed on a bump, reported at 4.02 Hz and 1.2 %
])
def test_fifth_round_strongly_damped_modes_are_found(category, seed):
    _, res, s = identified(category, seed)
    assert s.ok, misses(s, res)
    assert any(m.method == "ssi+whittle search" for m in res.modes)


def test_a_replaced_pole_says_why():
    """DEV5 sample_rate 5004: the subspace pole at 4.016 Hz (1.2 %, on a bump of the broad 4.32 Hz peak)
    gives way to the searched mode, with its reason."""
    _, res, _ = identified("sample_rate", 5004)
    reasons = [r["reason"] for r in res.diagnostics["rejected"] if abs(r["frequency_hz"] - 4.016) < 0.01]
    assert reasons and "the search found" in reasons[-1], reasons


def test_no_mode_added_in_the_valley_between_two_modes():
    """DEV5 low_negative_damping 5029: the linear background cannot follow the curved skirts of the modes
    at 2.06 and 4.21 Hz; a 2.9 % pole at 3.04 Hz stood in for them until the skirts were in both models."""
    _, res, s = identified("low_negative_damping", 5029)
    assert s.ok, misses(s, res)
    assert not any(m.method == "ssi+whittle search" for m in res.modes)


def test_the_search_limit_is_chi_square_shared_among_the_bands_cells():
    """The limit grows with the number of resolution cells of the band and with the shape's freedom;
    beside two lightly damped modes under white turbulence the search determines no further mode."""
    modes = (SyntheticMode(2.0, 0.01, "backward"), SyntheticMode(3.8, 0.01, "forward", 0.6))
    rec = ambient(modes, fs_hz=25.0, duration_s=120.0, seed=5, rotor_hz=(), rotor_rel_amplitudes=())
    y = np.vstack([rec.signals["pitch"], rec.signals["yaw"]])
    y = y - y.mean(axis=1, keepdims=True)
    known = [complex(-0.01 * 2 * math.pi * f, 2 * math.pi * f) for f in (2.0, 3.8)]
    cands = damped_candidates(y, 25.0, (0.5, 10.0), known, [(1.9, 2.1), (3.7, 3.9)])
    for c in cands:
        bw = max(abs(c.fit.lam.real) / (2 * math.pi), 1 / 120.0)
        assert c.limit == pytest.approx(chi2.isf(FALSE_ALARM / max(9.5 / (2 * bw), 1.0), 6))
    assert not any(c.likelihood_ratio >= c.limit and c.fit.std.damping_ratio_std <= 0.5 * c.damping_ratio
                   and 0 < c.damping_ratio <= 0.1 and c.fit.peak_ratio >= 2 for c in cands), cands


@pytest.mark.parametrize("n, decay, f", [(1000, 5.0, 0.6), (4000, 20.0, 3.0), (10000, 300.0, 9.0), (3000, 0.5, 2.0)])
def test_the_closed_form_geometric_sums_match_the_fft(n, decay, f):
    """whittle's O(bins) closed form of the tapered geometric sums equals bounds' FFT (and falls back to
    it for a pole decaying by less than ``CLOSED_FORM_DECAY`` over the record)."""
    from whirlrig.analysis.bounds import tapered_geometric
    from whirlrig.analysis.whittle import _geometric_at_bins

    fs = 32.0
    rho = np.array([np.exp((-decay * fs / n + 2j * np.pi * f) / fs)])
    bins = np.arange(1, n // 2)
    H, Hd = tapered_geometric(rho, n)
    h, hd = _geometric_at_bins(rho, n, bins)
    assert np.max(np.abs(h - H[:, bins])) <= 1e-9 * np.max(np.abs(H))
    assert np.max(np.abs(hd - Hd[:, bins])) <= 1e-7 * np.max(np.abs(Hd))

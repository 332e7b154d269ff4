"""Fourth identification round, ambient records: every mode found, no line taken for a mode
(:mod:`whirlrig.analysis.ambient`, :mod:`whirlrig.analysis.lines`).

* a strongly damped forward mode (2.9-5.6 %) whose subspace pole came back near zero damping is
  kept: its damping std is judged against the damping its fitted peak says, an unclear fit is
  started again at 3 %, and a growing pole's sign gives way to a peak 3 stds broader than its own;
* a +-0.05 % backward mode in 120 s (its peak narrower than the resolution, the fit running towards
  zero decay with a std 20 times the bound) keeps the subspace pole's damping with the Fisher std
  at that pole, and is reported;
* a line on the skirt of a mode's peak is tested again with that neighbour three segment bins away
  (a line), while a 0.1 % mode next to a stronger one stays a mode.

Each pinned record of ``DEV4_SEEDS`` failed on the third round's code (main efd3f3e).
"""

import numpy as np
import pytest

from _near_flutter import identified, misses
from whirlrig.analysis.lines import stationary_line_test
from whirlrig.analysis.preprocess import lowpass_decimate
from whirlrig.analysis.simulate import Forcing, LinearPylon, Lines, simulate


@pytest.mark.parametrize("category, seed", [
    ("record_length", 4002),         # 2.9 % forward mode, 37 s: its pole at -0.18 %, dropped by the std screen
    ("coloured_forcing", 4004),      # 5.6 % forward mode: its pole at 0.37 %, dropped by the std screen
    ("sample_rate", 4024),           # 5.4 % forward mode reported at -0.16 % and 4.47 Hz (stuck fit)
    ("low_negative_damping", 4014),  # +0.05 % backward mode, 120 s: fit std 1.3 %, dropped
    ("low_negative_damping", 4023),  # -0.05 % backward mode, 120 s: fit std 1.0 %, dropped
    ("rotor_lines_drift", 4013),     # a line 1.7 % above the backward mode reported at 0.0002 %
])
def test_fourth_round_ambient_cases_meet_their_targets(category, seed):
    _, res, s = identified(category, seed)
    assert s.ok, misses(s, res)


def test_an_overruled_growth_is_said_with_its_reason():
    """DEV4 sample_rate 4024: the subspace pole at -0.16 % gives way to the fitted broad peak, and the
    result says so."""
    _, res, _ = identified("sample_rate", 4024)
    g = res.diagnostics["growth_unsupported"]
    assert g and all("broader" in x["why"] for x in g)
    assert any("growing" in w and "broader" in w for w in res.warnings), res.warnings


def _decimated(rec):
    y = np.vstack(list(rec.signals.values()))
    y = y - y.mean(axis=1, keepdims=True)
    yd, fsd, _ = lowpass_decimate(y, rec.fs_hz, 10.0)
    return yd, fsd


def test_a_lightly_damped_mode_next_to_a_stronger_one_is_not_a_line():
    """The boundary with a neighbour: a 0.1 % mode 5 % from a stronger 0.6 % one over 120 s, tested
    with the neighbour (4 segments), is no line (DEV4 rotor_lines_drift 4013 above pins the line);
    a neighbour inside the candidate's bins leaves no test."""
    qs = []
    for seed in range(4):
        rec = simulate(LinearPylon.whirl((2.1, 0.006), (2.0, 0.001)), fs_hz=100, duration_s=120, forcing=Forcing(1e-6),
                       snr_db=30, lines=Lines(), seed=seed)
        y, fs = _decimated(rec)
        res = stationary_line_test(y, fs, 2.0, neighbours=[2.1])
        assert res.n_segments == 4 and not res.is_line, res
        qs.append(res.statistic / res.threshold)
    assert min(qs) > 2.0, qs
    assert stationary_line_test(y, fs, 2.0, neighbours=[2.02]) is None      # inside the bins: cannot tell

"""The near-flutter evaluation set (:mod:`whirlrig.analysis.evaluation`): seeded records of issue 10's
categories with their Cramer-Rao/Whittle bounds, kept apart from the records the code was tuned on
(development used ``DEV_SEEDS`` and ``DEV2_SEEDS``; these are ``EVAL_SEEDS``, which were kept apart
for the first round and looked at once it was done; the headline figures of the README are the
confirmation seeds', ``benchmarks/near_flutter_set.py --seeds confirm``).

Targets (the issue's): every determinable true mode found; damping error within
``max(3 bound, 5 % |zeta|, 0.02 %)`` on free decays and ``max(4 bound, 0.02 %)`` on ambient and
tap-on-ambient records; the damping sign and the whirl tag right; no spurious mode in 1-6 Hz.
The default run checks the first case of every category; the slow test the first ten, and reports
per category the error over the bound (``benchmarks/near_flutter_set.py`` prints the same as JSON).
The slow test guards what is reached - 78 of the 90 records meet every target (74 before the second
round), no sign and no whirl tag wrong - not the issue's "every record": the misses are strongly
damped, weakly excited forward modes, split peaks and backward errors just beyond their tolerance
(README, "Identification near flutter").
"""

import numpy as np
import pytest

from whirlrig.analysis.evaluation import CATEGORIES, evaluate, summarise


def _report(scores):
    for cat, s in summarise(scores).items():
        r = np.asarray(s.ratios)
        print(f"{cat:22s} {s.n_ok}/{s.n_cases} ok; error/bound median {np.median(r):.2f} max {r.max():.2f}; "
              f"missed {s.missed}, spurious {s.spurious}, sign {s.wrong_sign}, whirl {s.wrong_whirl}; "
              f"failed {list(s.failures)}")


def test_first_case_of_every_category():
    scores = evaluate(1)
    _report(scores)
    assert len(scores) == len(CATEGORIES)
    bad = [(s.case.category, s.case.seed, [(m.frequency_hz, m.error, m.tolerance) for m in s.modes if not m.ok],
            s.spurious) for s in scores if not s.ok]
    assert not bad, bad


@pytest.mark.slow
def test_ten_cases_of_every_category():
    scores = evaluate(10)
    _report(scores)
    n_ok = sum(s.ok for s in scores)
    assert n_ok >= 0.8 * len(scores)
    for cat, s in summarise(scores).items():
        assert s.n_ok >= 0.6 * s.n_cases, cat
        assert s.wrong_sign == 0 and s.wrong_whirl == 0, cat


def test_std_calibration_reads_a_calibrated_std_as_calibrated_and_an_optimistic_one_as_not():
    """The std-honesty figures: standard normal errors over their std give rms 1, 95 % within 2;
    stds half the truth give rms 2 and far fewer within 2. nan (no std) is left out."""
    from whirlrig.analysis.evaluation import std_calibration

    z = np.random.default_rng(5).standard_normal(4000)
    good = std_calibration(list(z) + [float("nan")])
    assert good["n"] == 4000
    assert abs(good["rms"] - 1.0) < 0.04 and abs(good["within_2"] - 0.954) < 0.01
    assert abs(good["median_abs"] - 0.674) < 0.04 and good["beyond_3"] < 0.01
    bad = std_calibration(2.0 * z)
    assert abs(bad["rms"] - 2.0) < 0.08 and bad["within_2"] < 0.75
    assert std_calibration([]) is None


def test_the_score_keeps_the_reported_std_of_each_found_mode():
    """Each found mode's score holds the std the identification reported, and its error over it."""
    from whirlrig.analysis.evaluation import make_case, score
    from whirlrig.analysis.identify import identify

    case = make_case("non_circular", 11_000)
    res = identify(case.record.t_s, case.record.signals, **case.kwargs)
    sc = score(case, res.modes)
    found = [m for m in sc.modes if m.found]
    assert found
    for m in found:
        assert m.reported_std > 0
        assert np.isfinite(m.std_z) and abs(m.std_z * m.reported_std - m.error) < 1e-12


def test_a_combined_record_stresses_two_to_four_categories_at_once_and_is_seeded():
    """``combined`` (outside the nine): 2-4 of the nine's stresses in one record, drawn from the seed;
    a growing mode is recorded alone or after a tap, never with a tap on top of it."""
    from whirlrig.analysis.evaluation import make_case

    seen = set()
    for seed in range(12_000, 12_016):
        case = make_case("combined", seed)
        assert 2 <= len(case.traits) <= 4 and set(case.traits) <= set(CATEGORIES)
        seen |= set(case.traits)
        if "acceleration" in case.traits:
            assert case.record.kind == "acceleration"
        if case.record.modes[0].damping_ratio < 0:
            assert case.excitation in ("free_decay", "ambient")
    assert seen == set(CATEGORIES)
    a, b = make_case("combined", 12_003), make_case("combined", 12_003)
    assert a.traits == b.traits and all(np.array_equal(a.record.signals[k], b.record.signals[k]) for k in a.record.signals)
    assert make_case("acceleration", 12_003).traits == ("acceleration",)


def test_a_spectrum_that_is_not_positive_definite_gets_no_bound_but_a_clear_error():
    """Accelerations of a bump-forced record: the bump filter's direct term reaches the accelerometer as
    white feed-through, and the residue form of that spectrum is not positive definite; the bound code
    says so (before, it returned nan and zero stds that the scoring then crashed on). The same record in
    displacements, and accelerations under low-pass turbulence, are bounded."""
    import pytest

    from whirlrig.analysis.evaluation import make_case
    from whirlrig.analysis.simulate import Forcing, record_bounds, simulate

    sysm = make_case("combined", 12_000).record.system
    bump = Forcing(psd=1e-6, spectrum="bump", bump_hz=3.58, bump_damping=0.122, bump_gain=3.28)
    rec = simulate(sysm, kind="acceleration", fs_hz=200.0, duration_s=120.0, forcing=bump, seed=1)
    with pytest.raises(ValueError, match="not positive definite"):
        record_bounds(rec)
    for kind, forcing in (("displacement", bump), ("acceleration", Forcing(psd=1e-6, spectrum="lowpass", corner_hz=3.2))):
        b = record_bounds(simulate(sysm, kind=kind, fs_hz=200.0, duration_s=120.0, forcing=forcing, seed=1))
        assert all(np.isfinite(x.damping_ratio_std) and x.damping_ratio_std > 0 for x in b)

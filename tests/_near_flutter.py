"""One record of the near-flutter evaluation set identified and scored: the shared step of the tests
that pin development records (``tests/analysis/test_identify_*``)."""

from __future__ import annotations

from whirlrig.analysis.evaluation import make_case, score
from whirlrig.analysis.identify import identify


def identified(category: str, seed: int):
    """``(case, result, case_score)`` of the set's record ``(category, seed)``."""
    case = make_case(category, seed)
    res = identify(case.record.t_s, case.record.signals, **case.kwargs)
    return case, res, score(case, res.modes)


def misses(s, res) -> tuple:
    """What an assertion on ``s.ok`` prints: the modes off target, the spurious ones, all identified."""
    bad = [(m.frequency_hz, m.damping_ratio, m.found, m.error, m.tolerance) for m in s.modes if not m.ok]
    return bad, s.spurious, [(m.frequency_hz, m.damping_ratio, m.method) for m in res.modes]

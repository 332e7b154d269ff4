"""Pairing of identified modes with the true modes of a synthetic record (shared by the analysis tests)."""

__all__ = ["match_true_modes"]


def match_true_modes(res_modes, true_modes, tol=0.02):
    """(pairs [(true, identified or None)], spurious identified modes between 1 and 6 Hz)."""
    pairs, used = [], set()
    for m in true_modes:
        c = [x for x in res_modes if abs(x.frequency_hz / m.frequency_hz - 1) < tol]
        pairs.append((m, c[0] if c else None))
        if c:
            used.add(id(c[0]))
    spurious = [x for x in res_modes if id(x) not in used and 1.0 <= x.frequency_hz <= 6.0]
    return pairs, spurious

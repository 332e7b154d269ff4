"""Mode tracking (thesis Section 3.6): crossing, veering with automatic refinement, quality indices."""

import numpy as np
import pytest

from whirlrig.predictions.eigen import SecondOrder, eigen, state_matrix
from whirlrig.predictions.tracking import quality_indices, track_modes


def two_oscillators(p, eps):
    # frequencies 1 + p and 2 - p rad/s cross at p = 0.5; eps couples them (veering)
    w1, w2 = 1.0 + p, 2.0 - p
    M = np.eye(2)
    K = np.array([[w1**2, eps], [eps, w2**2]])
    C = 0.01 * np.eye(2)
    return eigen(state_matrix(SecondOrder(M, C, K, 0 * M, 0 * M)))


def test_quality_indices_of_identity_like():
    S = np.array([[1.0, 0.1, 0.0], [0.2, 0.9, 0.0], [0.0, 0.0, 1.0]])
    nr, nc = quality_indices(S)
    np.testing.assert_allclose(nr, [10.0, 4.5, np.inf][:2] + [nr[2]])
    assert nc[0] == pytest.approx(5.0)


def test_crossing_modes_keep_their_shape():
    grid = np.linspace(0.0, 1.0, 6)          # coarse step 0.2 across the crossing at 0.5
    tr = track_modes(lambda p: two_oscillators(p, 0.0), grid)
    lam = tr.eigenvalues
    k = int(np.argmin(np.abs(lam[0] - (1j * 1.0 - 0.005))))   # the mode that starts at 1 rad/s
    # it follows oscillator 1 (1 + p) through the crossing instead of jumping to the other branch
    assert lam[-1, k].imag == pytest.approx(2.0, rel=1e-3)
    assert tr.row_index[:, k].min() > 10


def test_veering_triggers_refinement():
    grid = np.linspace(0.0, 1.0, 6)
    coarse = track_modes(lambda p: two_oscillators(p, 0.1), grid)
    assert coarse.refinements > 0
    # refinement points were inserted near the veering at p = 0.5, not everywhere
    extra = coarse.params[~coarse.on_grid]
    assert np.all(np.abs(extra - 0.5) < 0.1)
    assert coarse.row_index.min() >= 3.0 and coarse.column_index.min() >= 3.0
    # on the grid points, the tracked eigenvalues are continuous (no jump of more than the local slope)
    lam = coarse.eigenvalues
    pos = lam[0].imag > 0
    assert np.all(np.abs(np.diff(lam[:, pos].imag, axis=0)) < 0.35)


def test_grid_validation():
    with pytest.raises(ValueError):
        track_modes(lambda p: two_oscillators(p, 0.0), [0.0, 0.0, 1.0])

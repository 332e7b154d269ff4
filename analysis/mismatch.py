"""The model-mismatch test: does a measured mode contradict its prediction? (issue 10: "the operator must
see when the model is wrong").

A mode is a mismatch when its frequency or its damping ratio differs from the prediction

* significantly: by more than ``sigma`` (3) standard deviations of the *difference*,
  sqrt(s_measured^2 + s_predicted^2) - the measurement's std and, where the model was updated from
  measurements, the prediction's own (propagated from the fit's covariance,
  ``predictions.updating.delta_method``); a prior prediction has none and counts as exact; and
* materially: by more than ``min_frequency_rel`` (0.5 %) of the predicted frequency, or more than
  ``min_damping`` (0.05 % of critical, a quarter of the default 0.2 % damping limit) in damping ratio.

Why the second condition: a long record measures a frequency to 0.03-0.1 %, far below what any model of
the rig is good for (blade flexibility alone moves the whirl frequencies by 0.15 %, the fitted parameter
covariance does not know the model's form error), so a test on significance alone flags a model that
is right for every purpose of the campaign at almost every step - and an alarm that is always on is not
read. A real mismatch (the prior thesis model is 7 % off in frequency on the clamped tube) passes both.
"""

from __future__ import annotations

import math

__all__ = ["MISMATCH_SIGMA", "MIN_FREQUENCY_REL", "MIN_DAMPING", "diff_sigma", "is_mismatch"]

MISMATCH_SIGMA = 3.0
MIN_FREQUENCY_REL = 0.005
MIN_DAMPING = 5e-4


def _finite(x) -> bool:
    return x is not None and math.isfinite(x)


def diff_sigma(measured: float, measured_std: float | None, predicted: float | None,
               predicted_std: float | None = None) -> float:
    """(measured - predicted) / sqrt(measured_std^2 + predicted_std^2); NaN when it is not known."""
    if not (_finite(measured) and _finite(predicted) and _finite(measured_std) and measured_std > 0):
        return math.nan
    s = math.hypot(measured_std, predicted_std if _finite(predicted_std) else 0.0)
    return (measured - predicted) / s


def is_mismatch(frequency_hz: float, frequency_std_hz: float | None, predicted_frequency_hz: float | None,
                damping_ratio: float, damping_std: float | None, predicted_damping_ratio: float | None, *,
                predicted_frequency_std_hz: float | None = None, predicted_damping_std: float | None = None,
                sigma: float = MISMATCH_SIGMA, min_frequency_rel: float = MIN_FREQUENCY_REL,
                min_damping: float = MIN_DAMPING) -> bool:
    """The mismatch test of the module docstring for one mode."""
    df = diff_sigma(frequency_hz, frequency_std_hz, predicted_frequency_hz, predicted_frequency_std_hz)
    dz = diff_sigma(damping_ratio, damping_std, predicted_damping_ratio, predicted_damping_std)
    bad_f = math.isfinite(df) and abs(df) > sigma and \
        abs(frequency_hz - predicted_frequency_hz) > min_frequency_rel * abs(predicted_frequency_hz)
    bad_z = math.isfinite(dz) and abs(dz) > sigma and abs(damping_ratio - predicted_damping_ratio) > min_damping
    return bool(bad_f or bad_z)

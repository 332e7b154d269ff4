"""Exact rotation kinematics shared by the flexible-model tests (an independent reference: they
do not use the package's own rotation helpers). Complex inputs are allowed (complex-step derivatives)."""

import numpy as np

__all__ = ["skew_c", "rodrigues"]


def skew_c(x):
    z = np.zeros(x.shape[:-1] + (3, 3), dtype=x.dtype)
    z[..., 0, 1], z[..., 0, 2] = -x[..., 2], x[..., 1]
    z[..., 1, 0], z[..., 1, 2] = x[..., 2], -x[..., 0]
    z[..., 2, 0], z[..., 2, 1] = -x[..., 1], x[..., 0]
    return z


def rodrigues(x):
    """exp(Lambda_x) for stacks of small (possibly complex) vectors: analytic series in x.x."""
    a = np.sum(x * x, axis=-1)[..., None, None]
    s1, s2 = np.zeros_like(a), np.zeros_like(a)
    t1, t2 = np.ones_like(a), 0.5 * np.ones_like(a)
    for k in range(12):
        s1, s2 = s1 + t1, s2 + t2
        t1 = t1 * (-a) / ((2 * k + 2) * (2 * k + 3))
        t2 = t2 * (-a) / ((2 * k + 3) * (2 * k + 4))
    K = skew_c(x)
    return np.eye(3) + s1 * K + s2 * (K @ K)

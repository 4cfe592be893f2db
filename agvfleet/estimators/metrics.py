"""Running an estimator over a series and the two error measures.

* a-posteriori error |y_t - estimate after y_t| (the paper's), and
* one-step-ahead error |y_t - prediction made before y_t| (what a planner lives with).
"""

from __future__ import annotations

import math
from typing import Sequence

import numpy as np

from ._base import Estimator


def run_series(est: Estimator, ys: Sequence[float], soc: Sequence[float] | None = None
               ) -> tuple[np.ndarray, np.ndarray]:
    """Feed ``ys`` (s) to ``est`` on line; return ``(estimates, predictions)``.

    ``estimates[t]`` is ``est.estimate`` right after ``update(ys[t])``; ``predictions[t]`` is
    ``est.predict()`` made just before it (NaN while the estimator is not ``ready``).
    ``soc[t]``, when given, is the state of charge at the start of traversal t: it goes to
    ``predict(soc=...)`` and ``update(..., soc=...)``.

    >>> from agvfleet.estimators import create
    >>> est, pred = run_series(create("kf", q=0.0, r=1.0, x0=1.0, p0=1.0), [3.0, 3.0])
    >>> est.round(3).tolist(), pred.round(3).tolist()
    ([2.0, 2.333], [1.0, 2.0])
    """
    n = len(ys)
    if soc is not None and len(soc) != n:
        raise ValueError(f"soc has {len(soc)} values but ys has {n}")
    estimates = np.empty(n)
    predictions = np.empty(n)
    for t in range(n):
        s = None if soc is None else float(soc[t])
        predictions[t] = est.predict(soc=s) if est.ready else math.nan
        est.update(ys[t], soc=s)
        estimates[t] = est.estimate
    return estimates, predictions


def error_summary(ys: Sequence[float], estimates: Sequence[float], predictions: Sequence[float],
                  mask: Sequence[bool] | None = None) -> dict[str, float]:
    """Error measures of one run (over ``mask`` when given; NaN predictions are skipped).

    Returns ``posterior_mae``, ``posterior_rmse`` (|y - estimate after y|), ``ahead_mae``,
    ``ahead_rmse``, ``ahead_rel`` (mean |y - pred| / y) and ``n``, ``n_ahead`` (points used).

    >>> d = error_summary([1.0, 2.0], [1.0, 1.5], [float("nan"), 1.0])
    >>> d["posterior_mae"], d["ahead_mae"], d["ahead_rel"]
    (0.25, 1.0, 0.5)
    """
    y = np.asarray(ys, float)
    e = np.asarray(estimates, float)
    p = np.asarray(predictions, float)
    if not (y.shape == e.shape == p.shape):
        raise ValueError(f"ys, estimates, predictions differ in shape: {y.shape}, {e.shape}, {p.shape}")
    m = np.ones(y.shape, bool) if mask is None else np.asarray(mask, bool)
    if m.shape != y.shape:
        raise ValueError(f"mask has shape {m.shape}, the series {y.shape}")
    post = np.abs(y - e)[m & np.isfinite(e)]
    ok = m & np.isfinite(p)
    ahead = np.abs(y - p)[ok]
    nanmean = (lambda a: float(a.mean()) if a.size else math.nan)
    return {
        "posterior_mae": nanmean(post),
        "posterior_rmse": math.sqrt(nanmean(post ** 2)) if post.size else math.nan,
        "ahead_mae": nanmean(ahead),
        "ahead_rmse": math.sqrt(nanmean(ahead ** 2)) if ahead.size else math.nan,
        "ahead_rel": nanmean(ahead / y[ok]),
        "n": int(post.size),
        "n_ahead": int(ahead.size),
    }

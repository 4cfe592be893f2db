"""Synthetic battery-drain-like traversal-time series for tests and benchmarks.

Not the ground truth of the simulator (that is :mod:`agvfleet.physics`); a quick,
seeded stand-in with the shape of the paper's Fig. "observed C0": an early fall
(warm-up), a long flat span with a slight drift, and a sharp rise before the battery
cuts off, with multiplicative noise.
"""

from __future__ import annotations

import numpy as np


def battery_like_series(rng: np.random.Generator, n: int = 400, base_s: float = 1.6,
                        cv: float = 0.03, gaps: bool = False,
                        soc_end: float = 0.02) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """One drain of a battery on one arc: ``(observed_s, soc, expected_s)``, arrays of ``n``.

    Parameters
    ----------
    rng : numpy.random.Generator
        All randomness (noise, and the gaps when ``gaps``).
    n : int
        Number of traversals of the arc (>= 2).
    base_s : float
        Flat-span traversal time, s.
    cv : float
        Multiplicative noise: y = expected * (1 + cv * N(0, 1)) (clipped to stay > 0).
    gaps : bool
        False: the AGV drives only this arc, so SoC falls by the same step each time.
        True: it drives other arcs in between (exponentially distributed charge use
        between two traversals of this arc), so SoC steps are irregular.
    soc_end : float
        SoC at the last traversal (the start SoC is 1.0).

    Example
    -------
    >>> y, soc, c = battery_like_series(np.random.default_rng(0), n=100)
    >>> y.shape, bool(soc[0] == 1.0), bool(np.all(np.diff(soc) < 0)), bool(c[-1] > 1.3 * c[50])
    ((100,), True, True, True)
    """
    if n < 2:
        raise ValueError(f"n={n!r} must be >= 2")
    steps = rng.exponential(1.0, n - 1) if gaps else np.ones(n - 1)
    used = np.concatenate([[0.0], np.cumsum(steps)])
    u = used / used[-1]                      # fraction of the usable charge drawn
    soc = 1.0 - (1.0 - soc_end) * u
    expected = base_s * (1.0 + 0.10 * np.exp(-u / 0.06) + 0.05 * u
                         + 0.55 * np.exp((u - 1.0) / 0.05))
    noise = rng.standard_normal(n)
    observed = expected * np.clip(1.0 + cv * noise, 0.5, None)
    return observed, soc, expected

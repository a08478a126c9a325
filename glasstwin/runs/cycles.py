"""The steady cycle of a list of delivery times, taken over whole periods.

A cell that cleans every few glasses repeats only over several, and the mean gap of a window that is not a whole
number of periods reads fast or slow by part of one; the best-schedule search (:mod:`glasstwin.runs.optimum`)
reports its cycles so.
"""

from __future__ import annotations

import numpy as np


def steady_cycle_s(delivery_s: list[float], max_period: int = 8) -> tuple[float, int]:
    """The steady cycle (s per glass) of the earliest delivery times, and the period (glasses) it repeats in.

    Over the second half of the deliveries, the gap T(d + p) - T(d) is taken for each period p up to
    ``max_period`` and the p whose gaps vary least is kept; the cycle is their median over p. A cell that
    cleans every few glasses repeats only over several (on ``cleaning``, 4 glasses in 249.03 s), and the
    mean gap of a window that is not a whole number of periods would read fast or slow by part of one.
    """
    t = np.asarray(delivery_s, dtype=float)
    if len(t) < 2:
        return float("nan"), 0
    half = t[len(t) // 2 - 1 :] if len(t) >= 4 else t
    best = (np.inf, float((t[-1] - t[0]) / (len(t) - 1)), 1)
    for p in range(1, min(max_period, len(half) - 1) + 1):
        per = (half[p:] - half[:-p]) / p
        q75, q25 = np.percentile(per, [75, 25])
        if q75 - q25 < best[0] - 1e-9:
            best = (q75 - q25, float(np.median(per)), p)
    return best[1], best[2]

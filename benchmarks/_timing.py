"""Shared timing helper for the benchmark scripts."""
import time

import numpy as np


def median_seconds(fn, n):
    """Median wall time of fn() over n calls, after one warm-up call (numba compile)."""
    fn()
    ts = []
    for _ in range(n):
        t0 = time.perf_counter()
        fn()
        ts.append(time.perf_counter() - t0)
    return float(np.median(ts))

"""The compiled loop behind KeyframeBezierSpline.evaluate over many times (numba).

One pass over the times, each found by binary search and evaluated by Horner's rule with the
arithmetic of the scalar path (no fast-math), so every value is bit-identical to
``evaluate(float(t))``. numpy's version needs a search, a gather of four coefficient rows per
time and a dozen array passes: about 4x scipy's BPoly time at 1M times, this about 0.7x
(benchmarks/README.md, keyframes). Compiled on first use (about 1 s), cached in
``__pycache__`` after.
"""

from __future__ import annotations

import numpy as np

from ecs_anim.systems.numba_cache import ensure_cache_dir

ensure_cache_dir()  # before numba decorates a cache=True kernel: it refuses without a writable place

import numba  # noqa: E402 - after the cache place is settled


@numba.njit(cache=True, nogil=True)
def evaluate_sorted_knots(times, coeffs, first, last, t, out):
    """Write the value at each t[i] into out[i].

    times  : (K+1,) float64, strictly increasing knots
    coeffs : (K, 4, D) float64, power-basis coefficients per segment
    first, last : (D,) float64, values before times[0] and from times[K] on
    t      : (N,) float64 seconds;  out : (N, D) float64
    """
    segments = times.shape[0] - 1
    for i in range(t.shape[0]):
        x = t[i]
        if x < times[0]:
            out[i, :] = first
            continue
        if x >= times[segments]:
            out[i, :] = last
            continue
        low, high = 0, segments  # times[low] <= x < times[high]
        while high - low > 1:
            middle = (low + high) // 2
            if times[middle] <= x:
                low = middle
            else:
                high = middle
        s = (x - times[low]) / (times[low + 1] - times[low])
        for d in range(out.shape[1]):
            out[i, d] = coeffs[low, 0, d] + s * (coeffs[low, 1, d] + s * (coeffs[low, 2, d] + s * coeffs[low, 3, d]))


def evaluate_many(times: np.ndarray, coeffs: np.ndarray, first: np.ndarray, last: np.ndarray,
                  t: np.ndarray) -> np.ndarray:
    """(N, D) values at the times t (N,) of the spline with these knots and coefficients."""
    out = np.empty((t.shape[0], coeffs.shape[2]))
    evaluate_sorted_knots(times, np.ascontiguousarray(coeffs), first, last, np.ascontiguousarray(t), out)
    return out

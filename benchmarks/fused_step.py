"""A prototype, not shipped: the whole particle step as one compiled pass, to test linearity.

    python benchmarks/fused_step.py [--sizes 1000000,4000000]

One numba loop over the pool does, per particle, what EmissionSystem, DynamicsSystem and
AgingSystem do in three numpy stages: a particle marked dying gets its (pre-drawn) birth state,
the others are integrated with explicit Euler under gravity, then every age advances and the
death rule is drawn for the next step (u from a counter-based SplitMix64 of the step's key and
the index). The pool is touched once per step, so this is the least memory traffic a step can
have. It is timed warm like benchmarks/particles.py (the birth draws are made outside the timed
call) against the same 256 MB copy bound, to show whether a single pass grows linearly from
1M to 4M on this machine (it does not: see benchmarks/README.md, particles).
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time

import numba
import numpy as np

sys.path.insert(0, __file__.rsplit("/", 1)[0])
from particles import BYTES_PER_PARTICLE, copy_bandwidth  # noqa: E402


@numba.njit(cache=True, boundscheck=False, nogil=True)
def fused_step(x, v, c, age, dying, source, birth_v, birth_c, born, kick, dt, next_dt, age_min, scale, key):
    """One step over the pool; returns (newborns written, particles marked dying)."""
    k = 0
    marked = 0
    m1, m2 = np.uint64(0xBF58476D1CE4E5B9), np.uint64(0x94D049BB133111EB)
    state = np.uint64(key)
    for i in range(age.shape[0]):
        state += np.uint64(0x9E3779B97F4A7C15)
        if dying[i]:
            x[i, 0], x[i, 1], x[i, 2] = source[0], source[1], source[2]
            v[i, 0], v[i, 1], v[i, 2] = birth_v[k, 0], birth_v[k, 1], birth_v[k, 2]
            c[i, 0], c[i, 1], c[i, 2] = birth_c[k, 0], birth_c[k, 1], birth_c[k, 2]
            born[k] = i
            k += 1
            a = np.float32(0.0)
        else:
            x[i, 0] += v[i, 0] * dt
            x[i, 1] += v[i, 1] * dt
            x[i, 2] += v[i, 2] * dt
            v[i, 0] += kick[0]
            v[i, 1] += kick[1]
            v[i, 2] += kick[2]
            a = age[i] + dt
        age[i] = a
        z = state
        z = (z ^ (z >> np.uint64(30))) * m1
        z = (z ^ (z >> np.uint64(27))) * m2
        z = z ^ (z >> np.uint64(31))
        d = (a + next_dt - age_min) > np.float32(np.uint32(z >> np.uint64(32))) * scale
        dying[i] = d
        marked += d
    return k, marked


def step_ms(count: int, steps: int = 60, warm: int = 150) -> float:
    """Best ms of one fused step of a fountain of ``count`` (ages 0.5 to 4 s, 10 ms steps)."""
    rng = np.random.default_rng(1)
    x = np.zeros((count, 3), np.float32)
    v = np.zeros((count, 3), np.float32)
    c = np.zeros((count, 3), np.float32)
    age = np.zeros(count, np.float32)
    dying = np.ones(count, bool)  # time 0: everybody is born
    born = np.zeros(count, np.int64)
    dt = np.float32(0.01)
    kick, source = np.array([0, -10 * dt, 0], np.float32), np.zeros(3, np.float32)
    age_min, scale = np.float32(0.5), np.float32(3.5 * 2.0**-32)
    marked, times = count, []
    for step in range(warm + steps):
        birth_v = rng.standard_normal((marked, 3), dtype=np.float32)
        birth_c = rng.random((marked, 3), dtype=np.float32)
        key = int(rng.integers(2**63))
        start = time.perf_counter()
        _, marked = fused_step(x, v, c, age, dying, source, birth_v, birth_c, born, kick, dt, dt, age_min, scale, key)
        if step >= warm:
            times.append(time.perf_counter() - start)
    return 1e3 * min(times), 1e3 * statistics.median(times)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--sizes", default="1000000,4000000")
    args = parser.parse_args(argv)
    bandwidth = copy_bandwidth()
    print(f"numpy copy bandwidth 256 MB: {bandwidth / 1e9:.1f} GB/s; {BYTES_PER_PARTICLE} bytes/particle/step")
    results = {}
    for count in (int(s) for s in args.sizes.split(",")):
        best, median = step_ms(count)
        bound = count * BYTES_PER_PARTICLE / bandwidth * 1e3
        results[count] = best
        print(f"{count:10d} particles: fused step {best:.3f} ms (median {median:.3f}), {best / bound:.2f}x the bound")
    if 1_000_000 in results and 4_000_000 in results:
        print(f"linearity: 4M / 1M = {results[4_000_000] / results[1_000_000]:.2f} (ideal 4)")
    return 0


if __name__ == "__main__":
    sys.exit(main())

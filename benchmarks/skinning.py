"""Linear blend skinning: milliseconds per frame, points and normals, by weight layout.

    python benchmarks/skinning.py            # full table (10k, 100k, 1M vertices x 2, 16, 64 bones)
    python benchmarks/skinning.py --quick    # 10k and 100k only
    python benchmarks/skinning.py --smoke    # 2k vertices, one round: a quick check that it runs

Layouts, all measured in the same run on the same data:
  dense-3V  : the shipped one: (12, B) @ (B, V) blended matrices (rigid bones: the normals
              reuse the blended rotation), one einsum pass per output in a (3, V) layout,
              results copied into (V, 3) positions and normals.
  general   : the same with separate normal matrices, a (21, B) product (scaled bones).
  rows-V3   : the same dense product but per-vertex (V, 21) rows and (V, 3) arithmetic.
  topk-3V   : k = 4 (index, weight) pairs per vertex gathered in the (3, V) layout.
The engine's systems also pay a few bone-matrix products per skin and step; the last table
gives BoneSystem and SkinningSystem per step on scenes/mocap.yaml (mean of the faster half).
"""

from __future__ import annotations

import sys
import time

import numpy as np

from ecs_anim import math3d
from ecs_anim.systems.skinning import BlendBuffers, blend, blend_coefficients, keep_largest

TOP_K = 4


def setup(vertices: int, bones: int, seed: int = 0):
    rng = np.random.default_rng(seed)
    rest = rng.uniform(-1, 1, (vertices, 3)).astype(np.float32)
    normals = rng.normal(size=(vertices, 3)).astype(np.float32)
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    weights = rng.random((vertices, bones)).astype(np.float32) ** 4
    weights = keep_largest(weights / weights.sum(axis=1, keepdims=True), min(TOP_K, bones))
    k = math3d.compose(rng.uniform(-1, 1, (bones, 3)), rng.uniform(-90, 90, (bones, 3)), np.ones((bones, 3)))
    nk = k[:, :3, :3].copy()  # rotations: the inverse transpose is the rotation itself
    return rest, normals, weights, k, nk


def dense_3v(rest, normals, weights, k, nk, general=False):
    buffers = BlendBuffers(len(rest))
    weights_t = np.ascontiguousarray(weights.T)
    rest_h = np.ones((4, len(rest)), np.float32)
    rest_h[:3] = rest.T
    rest_n = np.ascontiguousarray(normals.T)
    positions, out_normals = np.empty_like(rest), np.empty_like(normals)
    if general:  # the same matrices, made to look non-rigid so the 21-row path runs
        nk = nk * (1.0 + 1e-6)

    def run():
        blend(k, nk, weights_t, rest_h, rest_n, buffers, positions, out_normals)
        return positions, out_normals

    return run


def general_3v(rest, normals, weights, k, nk):
    return dense_3v(rest, normals, weights, k, nk, general=True)


def rows_v3(rest, normals, weights, k, nk):
    def run():
        c = np.concatenate([blend_coefficients(k, None), blend_coefficients(k, nk)[12:]])  # (21, B)
        a = weights @ c.T  # (V, 21)
        p = a[:, 0:3] * rest[:, 0:1] + a[:, 3:6] * rest[:, 1:2] + a[:, 6:9] * rest[:, 2:3] + a[:, 9:12]
        n = a[:, 12:15] * normals[:, 0:1] + a[:, 15:18] * normals[:, 1:2] + a[:, 18:21] * normals[:, 2:3]
        n /= np.linalg.norm(n, axis=1, keepdims=True)
        return p, n

    return run


def topk_3v(rest, normals, weights, k, nk):
    kk = min(TOP_K, weights.shape[1])
    index = np.argsort(-weights, axis=1, kind="stable")[:, :kk]
    top = np.take_along_axis(weights, index, axis=1)
    index_t, top_t = np.ascontiguousarray(index.T), np.ascontiguousarray(top.T)
    rest_xyz, rest_nxyz = np.ascontiguousarray(rest.T), np.ascontiguousarray(normals.T)

    def run():
        c = np.concatenate([blend_coefficients(k, None), blend_coefficients(k, nk)[12:]])
        a = c[:, index_t[0]] * top_t[0]
        for j in range(1, kk):
            a += c[:, index_t[j]] * top_t[j]
        x, y, z = rest_xyz
        p = a[0:3] * x + a[3:6] * y + a[6:9] * z + a[9:12]
        nx, ny, nz = rest_nxyz
        n = a[12:15] * nx + a[15:18] * ny + a[18:21] * nz
        n /= np.sqrt((n * n).sum(axis=0))
        return p.T.copy(), n.T.copy()

    return run


def reference(rest, normals, weights, k, nk):
    """Straight formula for a check: P = sum_b w_b K_b P0, N = normalise(sum_b w_b N_b N0)."""
    p = np.einsum("vb,bij,vj->vi", weights.astype(np.float64), k[:, :3, :3], rest) + weights @ k[:, :3, 3]
    n = np.einsum("vb,bij,vj->vi", weights.astype(np.float64), nk, normals)
    return p, n / np.linalg.norm(n, axis=1, keepdims=True)


def timed(run, repeats: int, rounds: int = 7) -> float:
    """Best mean over ``rounds`` rounds: the machine is shared, the minimum is the stable figure."""
    run()  # warm up (allocations, BLAS threads)
    best = float("inf")
    for _ in range(rounds):
        start = time.perf_counter()
        for _ in range(repeats):
            run()
        best = min(best, (time.perf_counter() - start) / repeats)
    return best * 1e3


def main(argv: list[str]) -> None:
    smoke = "--smoke" in argv
    sizes = (2_000,) if smoke else (10_000, 100_000) if "--quick" in argv else (10_000, 100_000, 1_000_000)
    layouts = {"dense-3V": dense_3v, "general": general_3v, "rows-V3": rows_v3, "topk-3V": topk_3v}
    print(f"{'vertices':>9} {'bones':>5} " + " ".join(f"{name + ' ms':>12}" for name in layouts)
          + f" {'dense Mvert/s':>13} {'rows/dense':>10} {'topk/dense':>10}")
    for vertices in sizes:
        for bones in (2, 16, 64):
            data = setup(vertices, bones)
            expected = reference(*data)
            repeats = 1 if smoke else max(2, int(1_000_000 / vertices))
            ms = {}
            for name, make in layouts.items():
                run = make(*data)
                p, n = run()
                assert np.allclose(p, expected[0], atol=1e-4) and np.allclose(n, expected[1], atol=1e-4), name
                ms[name] = timed(run, repeats, rounds=1 if smoke else 7)
            rate = vertices / (ms["dense-3V"] * 1e-3) / 1e6
            print(f"{vertices:>9} {bones:>5} " + " ".join(f"{ms[name]:>12.3f}" for name in layouts)
                  + f" {rate:>13.1f} {ms['rows-V3'] / ms['dense-3V']:>10.2f} {ms['topk-3V'] / ms['dense-3V']:>10.2f}")
    engine_step(20 if smoke else 400)


def engine_step(steps: int = 400) -> None:
    """Per-step cost of the two systems on the shipped mocap scene (17 bones, 8 skins, 2.9k vertices)."""
    from pathlib import Path

    from ecs_anim import App

    app = App().load(Path(__file__).resolve().parent.parent / "scenes" / "mocap.yaml")
    app.step(20)
    app.profile = {}
    app.step(steps)
    print()
    print(f"{'mocap.yaml system':24} {'mean ms per step':>16}")
    for name in ("BoneSystem", "SkinningSystem", "KeyframingSystem", "TransformPropagationSystem"):
        times = sorted(app.profile.get(name, [0.0]))
        print(f"{name:24} {1e3 * sum(times[: len(times) // 2]) / max(1, len(times) // 2):>16.3f}")


if __name__ == "__main__":
    main(sys.argv)

"""Linear blend skinning: milliseconds per frame, points and normals, by weight layout.

    python benchmarks/skinning.py            # full table (10k, 100k, 1M vertices x 2, 16, 64 bones)
    python benchmarks/skinning.py --quick    # 10k and 100k only
    python benchmarks/skinning.py --smoke    # 2k vertices, one round: a quick check that it runs

Layouts, all measured in the same run on the same data (4 influences a vertex):
  topk-compiled : the shipped one from COMPILED_FROM vertices: (V, 4) bones and weights, one
                  compiled pass writing the (V, 3) positions and normals (systems/skinning/kernel.py)
  topk-numpy    : the same layout in numpy: k gathers of the bones' rows in a (3, V) layout
  dense-3V      : the shipped one below COMPILED_FROM vertices or past 4 influences: (12, B) @ (B, V)
                  blended matrices, one einsum pass per output in a (3, V) layout, copied to (V, 3)
  general       : dense-3V with separate normal matrices, a (21, B) product (scaled bones)
The compile line is the kernel module's import in a fresh process with an empty numba cache
(it compiles), and with the cache that left (it loads), after numba's own import. The last table gives BoneSystem and SkinningSystem per step
on scenes/mocap.yaml (mean of the faster half).
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
import time

import numpy as np

from ecs_anim import math3d
from ecs_anim.systems.skinning.deform import BlendBuffers, blend, blend_coefficients, bone_coefficients, keep_largest
from ecs_anim.systems.skinning.deform import top_influences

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


def topk_compiled(rest, normals, weights, k, nk):
    from ecs_anim.systems.skinning.kernel import blend_top_k

    bones, kept = top_influences(weights)
    positions, out_normals = np.empty_like(rest), np.empty_like(normals)

    def run():  # the bone table is rebuilt every frame, as SkinningSystem does
        blend_top_k(bone_coefficients(k, None), bones, kept, rest, normals, positions, out_normals)
        return positions, out_normals

    return run


def topk_numpy(rest, normals, weights, k, nk):
    kk = min(TOP_K, weights.shape[1])
    index = np.argsort(-weights, axis=1, kind="stable")[:, :kk]
    top = np.take_along_axis(weights, index, axis=1)
    index_t, top_t = np.ascontiguousarray(index.T), np.ascontiguousarray(top.T)
    rest_xyz, rest_nxyz = np.ascontiguousarray(rest.T), np.ascontiguousarray(normals.T)

    def run():
        c = blend_coefficients(k, None)
        a = c[:, index_t[0]] * top_t[0]
        for j in range(1, kk):
            a += c[:, index_t[j]] * top_t[j]
        x, y, z = rest_xyz
        p = a[0:3] * x + a[3:6] * y + a[6:9] * z + a[9:12]
        nx, ny, nz = rest_nxyz
        n = a[0:3] * nx + a[3:6] * ny + a[6:9] * nz
        n /= np.sqrt((n * n).sum(axis=0))
        return p.T.copy(), n.T.copy()

    return run


def reference(rest, normals, weights, k, nk):
    """Straight formula for a check: P = sum_b w_b K_b P0, N = normalise(sum_b w_b N_b N0)."""
    p = np.einsum("vb,bij,vj->vi", weights.astype(np.float64), k[:, :3, :3], rest) + weights @ k[:, :3, 3]
    n = np.einsum("vb,bij,vj->vi", weights.astype(np.float64), nk, normals)
    return p, n / np.linalg.norm(n, axis=1, keepdims=True)


COMPILE_PROBE = """
import time
start = time.perf_counter()
import numba
imported = time.perf_counter()
from ecs_anim.systems.skinning import kernel as skinning_kernel  # compiles, or loads from the cache, its one specialization
print(imported - start, time.perf_counter() - imported)
"""


def compile_seconds() -> list[tuple[float, float]]:
    """(import numba, import the kernel module) seconds in fresh processes: an empty cache (the
    module compiles its kernel), then the cache that left (it loads it)."""
    with tempfile.TemporaryDirectory(prefix="skinning-numba-") as cache:
        env = {**os.environ, "NUMBA_CACHE_DIR": cache}
        runs = [subprocess.run([sys.executable, "-c", COMPILE_PROBE], capture_output=True, text=True, env=env,
                               check=True).stdout.split() for _ in range(2)]
    return [(float(a), float(b)) for a, b in runs]


def interleaved_samples(runs: dict, repeats: int, rounds: int = 7) -> dict:
    """Per run, (rounds,) mean ms of ``repeats`` calls in each round, the runs taking turns within
    a round: the machine is shared, so a round's load falls on every run alike."""
    samples = {name: [] for name in runs}
    for _ in range(rounds):
        for name, run in runs.items():
            start = time.perf_counter()
            for _ in range(repeats):
                run()
            samples[name].append((time.perf_counter() - start) / repeats * 1e3)
    return {name: np.array(times) for name, times in samples.items()}


def interleaved(runs: dict, repeats: int, rounds: int = 7) -> dict:
    """The median ms of each run over :func:`interleaved_samples`' rounds."""
    return {name: float(np.median(times)) for name, times in interleaved_samples(runs, repeats, rounds).items()}


def main(argv: list[str]) -> None:
    smoke = "--smoke" in argv
    sizes = (2_000,) if smoke else (10_000, 100_000) if "--quick" in argv else (10_000, 100_000, 1_000_000)
    layouts = {"topk-compiled": topk_compiled, "topk-numpy": topk_numpy, "dense-3V": dense_3v, "general": general_3v}
    (cold_numba, cold_kernel), (warm_numba, warm_kernel) = compile_seconds()
    print(f"compiled loop, fresh process: import numba {cold_numba:.2f} s, then the kernel: empty cache "
          f"{cold_kernel:.2f} s (compile), cached {warm_kernel:.2f} s (load; numba {warm_numba:.2f} s)")
    print(f"{'vertices':>9} {'bones':>5} " + " ".join(f"{name + ' ms':>16}" for name in layouts)
          + f" {'topk Mvert/s':>12} {'numpy/topk':>10} {'dense/topk':>10}")
    for vertices in sizes:
        for bones in (2, 16, 64):
            data = setup(vertices, bones)
            expected = reference(*data)
            repeats = 1 if smoke else max(2, int(1_000_000 / vertices))
            runs = {}
            for name, make in layouts.items():
                runs[name] = make(*data)
                p, n = runs[name]()
                assert np.allclose(p, expected[0], atol=1e-4) and np.allclose(n, expected[1], atol=1e-4), name
            ms = interleaved(runs, repeats, rounds=1 if smoke else 7)
            rate = vertices / (ms["topk-compiled"] * 1e-3) / 1e6
            print(f"{vertices:>9} {bones:>5} " + " ".join(f"{ms[name]:>16.3f}" for name in layouts)
                  + f" {rate:>12.1f} {ms['topk-numpy'] / ms['topk-compiled']:>10.2f}"
                  + f" {ms['dense-3V'] / ms['topk-compiled']:>10.2f}")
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

"""Top-4 linear blend skinning in ecs-anim, NVIDIA Warp (on the CPU) and plain numpy, on the same data.

    python benchmarks/peer_skinning.py             # 100k vertices x 16 bones
    python benchmarks/peer_skinning.py 10000 16    # vertices, bones
    python benchmarks/peer_skinning.py --smoke     # 2k vertices, a few repeats: a check that it runs

Each vertex has 4 (bone, weight) influences; the bones are random rigid transforms. Every
peer writes (V, 3) positions and unit normals of P = sum_j w_j K_j P0, N = normalise(sum_j
w_j R_j N0) from (V, 4) int32 bones and (V, 4) float32 weights:
  ecs-anim : ``systems.skinning.blend_top_k``, the compiled loop a skin of COMPILED_FROM
             vertices or more runs, with its bone table built from the float64 matrices each
             call, as SkinningSystem does
  warp     : a Warp kernel, one thread per vertex blending four mat44 and applying
             ``transform_point`` / ``transform_vector`` (Warp's CPU backend: one thread)
  numpy    : gathers of the bones' 3x4 and einsum, the plain array formulation
The results agree when every position and normal is within AGREE metres (unit lengths for
normals) of ecs-anim's: float32 rounding of a few products in different orders. Times are the
median of interleaved rounds (ms per call), ratios the median of each round's own ratio. Warp is an optional extra (``pip install
ecs-anim[bench]``); without it its column is the reason it is absent.
"""

from __future__ import annotations

import sys

import numpy as np

from ecs_anim import math3d
from ecs_anim.systems.skinning.deform import blend_top_k
from skinning import interleaved_samples  # benchmarks/skinning.py, beside this script

INFLUENCES = 4
AGREE = 1e-5
"""Metres (and unit normal lengths): the largest difference between two peers' results that
still agrees; float32 rounding of |P| <= 3 m is about 2e-7 a product."""


def setup(vertices: int, bones: int, seed: int = 0) -> dict:
    """Random rest points in [-1, 1]^3, unit normals, 4 distinct bones a vertex with weights
    summing to 1, and random rigid skinning matrices (B, 4, 4) float64."""
    rng = np.random.default_rng(seed)
    rest = rng.uniform(-1, 1, (vertices, 3)).astype(np.float32)
    normals = rng.normal(size=(vertices, 3)).astype(np.float32)
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    count = min(INFLUENCES, bones)
    influence = np.sort(np.argsort(rng.random((vertices, bones)), axis=1)[:, :count], axis=1).astype(np.int32)
    weights = rng.random((vertices, count)).astype(np.float32) ** 4 + np.float32(1e-3)
    weights /= weights.sum(axis=1, keepdims=True)
    k = math3d.compose(rng.uniform(-1, 1, (bones, 3)), rng.uniform(-90, 90, (bones, 3)), np.ones((bones, 3)))
    return {"rest": rest, "normals": normals, "bones": influence, "weights": weights, "skinning": k}


def ecs_anim_peer(data: dict):
    positions, normals = np.empty_like(data["rest"]), np.empty_like(data["normals"])
    normal_skinning = data["skinning"][:, :3, :3].copy()

    def run():
        blend_top_k(data["skinning"], normal_skinning, data["bones"], data["weights"], data["rest"],
                    data["normals"], positions, normals)
        return positions, normals

    return run


def numpy_peer(data: dict):
    k34 = data["skinning"][:, :3, :4].astype(np.float32)

    def run():
        m = np.einsum("vk,vkij->vij", data["weights"], k34[data["bones"]])  # (V, 3, 4) blended
        positions = np.einsum("vij,vj->vi", m[:, :, :3], data["rest"]) + m[:, :, 3]
        normals = np.einsum("vij,vj->vi", m[:, :, :3], data["normals"])
        normals /= np.linalg.norm(normals, axis=1, keepdims=True)
        return positions, normals

    return run


def warp_peer(data: dict):
    """A runner of the Warp kernel, or the reason (a string) Warp cannot run here."""
    try:
        import warp as wp
    except ImportError:
        return "warp is not installed (pip install ecs-anim[bench])"
    if data["bones"].shape[1] != INFLUENCES:
        return f"the Warp kernel is written for {INFLUENCES} influences, the data has {data['bones'].shape[1]}"
    wp.config.log_level = 30  # warnings only: no start-up banner or module-load lines in the table
    wp.init()

    @wp.kernel
    def skin_top4(rest: wp.array(dtype=wp.vec3), rest_normals: wp.array(dtype=wp.vec3),
                  bones: wp.array2d(dtype=wp.int32), weights: wp.array2d(dtype=wp.float32),
                  matrices: wp.array(dtype=wp.mat44), positions: wp.array(dtype=wp.vec3),
                  normals: wp.array(dtype=wp.vec3)):
        v = wp.tid()
        m = weights[v, 0] * matrices[bones[v, 0]]
        for j in range(1, 4):
            m = m + weights[v, j] * matrices[bones[v, j]]
        positions[v] = wp.transform_point(m, rest[v])
        normals[v] = wp.normalize(wp.transform_vector(m, rest_normals[v]))

    device = "cpu"
    vertices = len(data["rest"])
    inputs = [wp.array(data["rest"], dtype=wp.vec3, device=device),
              wp.array(data["normals"], dtype=wp.vec3, device=device),
              wp.array(data["bones"], dtype=wp.int32, device=device),
              wp.array(data["weights"], dtype=wp.float32, device=device),
              wp.array(data["skinning"].astype(np.float32), dtype=wp.mat44, device=device)]
    outputs = [wp.empty(vertices, dtype=wp.vec3, device=device), wp.empty(vertices, dtype=wp.vec3, device=device)]

    def run():
        wp.launch(skin_top4, dim=vertices, inputs=inputs, outputs=outputs, device=device)
        wp.synchronize_device(device)
        return outputs[0].numpy(), outputs[1].numpy()

    return run


def run(vertices: int = 100_000, bones: int = 16, repeats: int = 20, rounds: int = 7) -> list[dict]:
    """One row: the work, each peer's median ms per call (None where absent), ecs-anim / peer (the
    median of the rounds' ratios), ``agree`` (every peer's result within AGREE of ecs-anim's) and
    ``warp_reason`` when Warp is absent."""
    data = setup(vertices, bones)
    runs = {"ecs-anim": ecs_anim_peer(data), "numpy": numpy_peer(data)}
    warp = warp_peer(data)
    if not isinstance(warp, str):
        runs["warp"] = warp
    results = {name: tuple(np.array(a, copy=True) for a in r()) for name, r in runs.items()}  # warm-up too
    mine = results["ecs-anim"]
    agree = all(np.abs(mine[0] - p).max() <= AGREE and np.abs(mine[1] - n).max() <= AGREE
                for p, n in results.values())
    samples = interleaved_samples(runs, repeats, rounds)
    ms = {name: float(np.median(times)) for name, times in samples.items()}
    ratio = {name: float(np.median(samples["ecs-anim"] / times)) for name, times in samples.items()}  # round by round
    row = {"work": f"{vertices} vertices x {bones} bones, {data['bones'].shape[1]} influences, points + normals",
           "ecs_anim_ms": ms["ecs-anim"], "warp_ms": ms.get("warp"), "numpy_ms": ms["numpy"],
           "ecs_anim_over_warp": ratio.get("warp"), "ecs_anim_over_numpy": ratio["numpy"], "agree": agree,
           "tolerance": f"{AGREE:g} m"}
    if isinstance(warp, str):
        row["warp_reason"] = warp
    return [row]


def main(argv: list[str]) -> None:
    smoke = "--smoke" in argv
    sizes = [int(a) for a in argv[1:] if a.isdigit()]
    vertices, bones = (sizes + [100_000, 16][len(sizes):])[:2] if not smoke else (2_000, 16)
    rows = run(vertices, bones, repeats=2 if smoke else max(2, 1_000_000 // vertices), rounds=3 if smoke else 21)
    fmt = lambda v: "absent" if v is None else f"{v:.3f}"  # noqa: E731
    print(f"{'work':58} {'ecs-anim ms':>11} {'warp ms':>8} {'numpy ms':>8} {'/warp':>6} {'/numpy':>6} agree")
    for row in rows:
        print(f"{row['work']:58} {row['ecs_anim_ms']:>11.3f} {fmt(row['warp_ms']):>8} {row['numpy_ms']:>8.3f} "
              f"{fmt(row['ecs_anim_over_warp']):>6} {row['ecs_anim_over_numpy']:>6.3f} {row['agree']}")
        if "warp_reason" in row:
            print(f"warp: {row['warp_reason']}")


if __name__ == "__main__":
    main(sys.argv)

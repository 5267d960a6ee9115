"""ecs-anim against the tools a user would pick instead, on the same work, in one run: the particle
step (emission of the dead, Euler under gravity, aging with the death rule), the same step with a
plane and a sphere collider, and top-4 linear blend skinning (points and normals), each also in
NVIDIA Warp on its CPU backend (one kernel) and in plain numpy. Every peer's result is checked
against ecs-anim's before it is timed; ratios are ecs-anim / peer (below 1: ecs-anim is faster).

    .venv/bin/pip install -e ".[bench]"     # Warp (optional: without it its column says why)
    .venv/bin/python benchmarks/peers.py [--sizes 100000,1000000] [--vertices 100000] [--bones 16]
    .venv/bin/python benchmarks/peers.py --smoke

The particle rows come from benchmarks/peer_particles.py, the skinning row from
benchmarks/peer_skinning.py (each runs alone too, with more options); figures in
benchmarks/README.md (peers).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
import peer_particles  # noqa: E402
import peer_skinning  # noqa: E402


def rows(sizes, vertices: int, bones: int, repeats: int, rounds: int, skin_repeats: int = 2) -> list[dict]:
    """One row per work and size: {work, ecs_anim_ms, warp_ms, numpy_ms, over_warp, over_numpy,
    agree, warp_reason}. ``repeats``: interleaved repeats of each particle step; ``rounds`` and
    ``skin_repeats``: peer_skinning's interleaved rounds and calls per round."""
    out = []
    for colliders in (False, True):
        for r in peer_particles.run(sizes, repeats, colliders):
            out.append({"work": f"{r['work']}, {r['size']:,} particles", "ecs_anim_ms": r["ecs_anim_ms"],
                        "warp_ms": r["warp_ms"], "numpy_ms": r["numpy_ms"], "over_warp": r["warp_ratio"],
                        "over_numpy": r["numpy_ratio"], "agree": r["agree"], "warp_reason": r["warp_reason"]})
    for r in peer_skinning.run(vertices, bones, repeats=skin_repeats, rounds=rounds):
        out.append({"work": f"skinning, {r['work']}", "ecs_anim_ms": r["ecs_anim_ms"], "warp_ms": r["warp_ms"],
                    "numpy_ms": r["numpy_ms"], "over_warp": r["ecs_anim_over_warp"],
                    "over_numpy": r["ecs_anim_over_numpy"], "agree": r["agree"], "warp_reason": r.get("warp_reason")})
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--sizes", default="100000,1000000", help="particle pool sizes")
    parser.add_argument("--vertices", type=int, default=100_000)
    parser.add_argument("--bones", type=int, default=16)
    parser.add_argument("--repeats", type=int, default=7)
    parser.add_argument("--smoke", action="store_true", help="tiny sizes: check that it runs and agrees")
    args = parser.parse_args(argv)
    if args.smoke:
        table = rows([3000], 500, 8, repeats=1, rounds=1)
    else:
        table = rows([int(s) for s in args.sizes.split(",")], args.vertices, args.bones, args.repeats, rounds=21,
                     skin_repeats=max(2, 1_000_000 // args.vertices))  # about 1M vertices skinned per round
    reasons = {r["warp_reason"] for r in table if r["warp_reason"]}
    for reason in sorted(reasons):
        print(f"Warp skipped: {reason}")
    fmt = lambda v, spec: "-" if v is None else format(v, spec)  # noqa: E731
    print(f"| work | ecs-anim ms | Warp ms | numpy ms | ecs-anim / Warp | ecs-anim / numpy | agree |")
    print("|---|---|---|---|---|---|---|")
    for r in table:
        print(f"| {r['work']} | {r['ecs_anim_ms']:.3f} | {fmt(r['warp_ms'], '.3f')} | {r['numpy_ms']:.3f} | "
              f"{fmt(r['over_warp'], '.2f')} | {r['over_numpy']:.3f} | {'yes' if r['agree'] else 'NO'} |")
    return 0 if all(r["agree"] for r in table) else 1


if __name__ == "__main__":
    sys.exit(main())

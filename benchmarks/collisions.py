"""Collision cost per step against the dynamics step, at 1M particles (one plane, one sphere).

    python benchmarks/collisions.py [--count 1000000] [--steps 40]

A fountain of COUNT particles under gravity sprays onto a ground plane and a sphere above it;
the scene is stepped and every system timed (App.profile). Two cases: "in flight" (short lives:
most particles are in the air, a few percent hit per step) and "resting" (long lives: many
particles lie on the ground and touch it every step, the heaviest load for collisions). "collision" is StepStartPositions (the copy
of positions at the start of the step) plus CollisionSystem (placing colliders, the candidate
search and the exact resolution); "dynamics" is DynamicsSystem in the same run. Target:
collision / dynamics <= 1.
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import textwrap
from pathlib import Path

from ecs_anim import App

SCENE = """
seed: 1
timestep_ms: 10
entities:
  - name: ground
    collider: {{plane: {{point: [0, 0, 0], normal: [0, 1, 0]}}, restitution: 0.4, friction: 0.1}}
  - name: ball
    transform: {{translation: [0, 2, 0]}}
    collider: {{sphere: {{radius: 1}}, restitution: 0.7}}
  - name: fountain
    transform: {{translation: [0, 0.2, 0]}}
    emitter: {{count: {count}, shape: box, size: [0.2, 0, 0.2], velocity: [0, 5, 0], speed: [0, 1.5],
              age: {age}, mass: 1}}
    forces: [{{constant: [0, -10, 0]}}]
"""


CASES = {"in flight": "[0.5, 0.7]", "resting": "[3, 4]"}


def run(count: int, steps: int, age: str, warmup: int = 80) -> dict:
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "bench.yaml"
        path.write_text(textwrap.dedent(SCENE.format(count=count, age=age)))
        app = App().load(path)
    app.step(warmup)  # a developed spray: particles on the ground, on the ball, in the air
    app.profile = {}
    from ecs_anim.systems.collision import CollisionSystem

    contacts = []
    for _ in range(steps):
        app.step()
        contacts.append(app.get_system(CollisionSystem).contacts)
    ms = {name: 1e3 * statistics.median(times) for name, times in app.profile.items()}
    collision = ms["StepStartPositions"] + ms["CollisionSystem"]
    return {"count": count, "dynamics": ms["DynamicsSystem"], "snapshot": ms["StepStartPositions"],
            "resolve": ms["CollisionSystem"], "collision": collision,
            "ratio": collision / ms["DynamicsSystem"], "contacts": statistics.median(contacts)}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--count", type=int, nargs="+", default=[100_000, 1_000_000])
    parser.add_argument("--steps", type=int, default=40)
    args = parser.parse_args()
    print(f"{'case':>10} {'particles':>10} {'dynamics ms':>12} {'copy ms':>8} {'collide ms':>11} "
          f"{'collision ms':>13} {'ratio':>6} {'hits/step':>10}")
    for case, age in CASES.items():
        for count in args.count:
            r = run(count, args.steps, age)
            print(f"{case:>10} {r['count']:>10} {r['dynamics']:>12.2f} {r['snapshot']:>8.2f} {r['resolve']:>11.2f} "
                  f"{r['collision']:>13.2f} {r['ratio']:>6.2f} {r['contacts']:>10.0f}")


if __name__ == "__main__":
    main()

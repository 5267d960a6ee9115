"""Collision cost per step against the dynamics step, at 1M particles (one plane, one sphere).

    python benchmarks/collisions.py [--count 1000000] [--steps 40]

A fountain of COUNT particles under gravity sprays onto a ground plane and a sphere above it;
the scene is stepped and every system timed (App.profile). Two cases: "in flight" (short lives:
most particles are in the air, a few percent hit per step) and "resting" (long lives: many
particles lie on the ground and touch it every step, the heaviest load for collisions).

Collisions are found and resolved inside DynamicsSystem (its block hook), so DynamicsSystem's
time holds most of the collision cost. Before each timed step the same pool state is
integrated once more without hooks, on a copy ("dynamics": the bare dynamics step, same
state, same run). "in dynamics" = DynamicsSystem with the hook minus the bare step (the block
copy of x0, the kernel, the per-block newborn restore); "systems" = ColliderPlacement +
CollisionSystem; "collision" = in dynamics + systems. Target: collision / dynamics <= 1.
"hits/step": CollisionSystem.contacts (a particle moved by two colliders counts twice).
"x step": collision against the whole particle step without collisions (EmissionSystem + the
bare dynamics step + AgingSystem): what collisions add to a particle step, printed for
users; the target is the ratio to dynamics alone.

The collision pass is generated from the shapes' rules and compiled by numba (or loaded from its
cache) on the first step, before anything is timed (``FusedStep.background = False``); a first
step over a second is printed.
"""

from __future__ import annotations

import argparse
import copy
import statistics
import tempfile
import textwrap
import time
from pathlib import Path

from ecs_anim import App
from ecs_anim.components.emitter import Emitter
from ecs_anim.components.forces import Forces
from ecs_anim.components.particles import Particles
from ecs_anim.systems.particles.collision import CollisionSystem
from ecs_anim.systems.particles.dynamics import Blocks, integrate
from ecs_anim.systems.particles.fused_step import FusedStep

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
    # The block path: DynamicsSystem integrates in numpy and calls the collision hook on each
    # block, the same work as the bare ``integrate`` below plus the hook. (On the compiled pass,
    # DynamicsSystem's time would hold emission, aging and the collisions in one loop, not
    # comparable with it; particles.py and peers.py time that pass with and without colliders.)
    app.resource(FusedStep).enabled = False
    app.resource(FusedStep).background = False  # the collision pass compiled (or loaded) before timing
    start = time.perf_counter()
    app.step(1)
    first = time.perf_counter() - start
    app.step(warmup - 1)  # a developed spray: particles on the ground, on the ball, in the air
    app.profile = {}
    entity = app.entity("fountain")
    emitter, forces = app.component("fountain", Emitter), app.component("fountain", Forces).forces
    blocks, bare, contacts = Blocks(), [], []
    for _ in range(steps):
        # the bare dynamics step on a copy of this state: what the step costs without collisions
        twin = copy.deepcopy(app.component("fountain", Particles))
        dt = app.clock.timestep
        # (emission of the coming step has not run yet: its newborns are integrated here, a few rows)
        start = time.perf_counter()
        integrate(twin, forces, app.clock.time, dt, semi_implicit=emitter.integrator == "semi_implicit", blocks=blocks)
        bare.append(time.perf_counter() - start)
        del twin
        app.step()
        contacts.append(app.get_system(CollisionSystem).contacts)
    ms = {name: 1e3 * statistics.median(times) for name, times in app.profile.items()}
    dynamics = 1e3 * statistics.median(bare)
    hooked = ms["DynamicsSystem"] - dynamics
    collision = hooked + ms["ColliderPlacement"] + ms["CollisionSystem"]
    particle_step = ms["EmissionSystem"] + dynamics + ms["AgingSystem"]
    return {"count": count, "dynamics": dynamics, "with hook": ms["DynamicsSystem"], "hooked": hooked,
            "systems": ms["ColliderPlacement"] + ms["CollisionSystem"], "collision": collision,
            "ratio": collision / dynamics, "step ratio": collision / particle_step,
            "contacts": statistics.median(contacts), "entity": entity, "first": first}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--count", type=int, nargs="+", default=[100_000, 1_000_000])
    parser.add_argument("--steps", type=int, default=40)
    args = parser.parse_args()
    print(f"{'case':>10} {'particles':>10} {'dynamics ms':>12} {'with hook ms':>13} {'in dynamics ms':>15} "
          f"{'systems ms':>11} {'collision ms':>13} {'ratio':>6} {'x step':>7} {'hits/step':>10}")
    for case, age in CASES.items():
        for count in args.count:
            r = run(count, args.steps, age)
            if r["first"] > 1.0:
                print(f"(the collision pass compiled on the first step: {r['first']:.1f} s)")
            print(f"{case:>10} {r['count']:>10} {r['dynamics']:>12.2f} {r['with hook']:>13.2f} {r['hooked']:>15.2f} "
                  f"{r['systems']:>11.2f} {r['collision']:>13.2f} {r['ratio']:>6.2f} {r['step ratio']:>7.2f} "
                  f"{r['contacts']:>10.0f}")


if __name__ == "__main__":
    main()

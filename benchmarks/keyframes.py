"""Keyframe evaluation cost: a 64-bone pose per step, and vectorised spline evaluation.

Run: python benchmarks/keyframes.py
Prints microseconds per pose step (keyframing + world propagation of a 64-joint chain with
translation, rotation and scale splines) and nanoseconds per evaluation over 1M times,
against a naive Python Bernstein loop measured in the same run. Then keyframing alone, the
system against one evaluate per spline, with the 192 splines on shared keyframe times and
each on its own times (the system groups splines by times). Then world propagation alone
on the 64-joint chain and on a wide hierarchy (WIDE entities: 10 roots with their children),
TransformPropagationSystem against the naive way (one compose and one 4x4 product per entity,
parents first), after checking that both give the same matrices.

Last, against scipy's BPoly built from the same control points, in the same run with the
repeats interleaved (medians): the 192 splines on shared times at one time (SplineGroup's
evaluation, and the whole KeyframingSystem step that also writes the transform table), and
one spline at 1M times. Values are checked to agree first.
"""

from __future__ import annotations

import tempfile
import time
from pathlib import Path

import numpy as np

from ecs_anim import App, math3d
from ecs_anim.components.transform import Transform
from ecs_anim.components.variation import KeyframeBezierSpline, Variation
from ecs_anim.systems.core.keyframing import KeyframingSystem
from ecs_anim.systems.core.transform_propagation import TransformPropagationSystem

BONES = 64
SEGMENTS = 8
WIDE = 1000


def _spline_yaml(rng, scale=1.0, offset=0.0, distinct=False) -> str:
    times = list(range(SEGMENTS + 1))
    if distinct:  # every spline on its own keyframe times (still increasing: gaps stay >= 0.4)
        times = [0.0] + (np.arange(1, SEGMENTS + 1) + rng.uniform(-0.3, 0.3, SEGMENTS)).round(3).tolist()
    points = (offset + scale * rng.normal(size=(4 * SEGMENTS, 3))).round(3).tolist()
    return f"{{times: {times}, points: {points}}}"


def pose_scene(path: Path, distinct: bool = False) -> Path:
    rng = np.random.default_rng(0)
    lines = ["timestep_ms: 10", "entities:"]
    indent = "  "
    for i in range(BONES):
        lines.append(f"{indent}- name: bone{i}")
        lines.append(f"{indent}  transform: {{translation: [0, 1, 0]}}")
        lines.append(f"{indent}  variation:")
        lines.append(f"{indent}    translation: {_spline_yaml(rng, 0.1, distinct=distinct)}")
        lines.append(f"{indent}    rotation: {_spline_yaml(rng, 30.0, distinct=distinct)}")
        lines.append(f"{indent}    scale: {_spline_yaml(rng, 0.05, 1.0, distinct=distinct)}")
        if i < BONES - 1:
            lines.append(f"{indent}  children:")
            indent += "    "
    path.write_text("\n".join(lines) + "\n")
    return path


def wide_scene(path: Path) -> Path:
    """WIDE static entities: 10 roots, each with WIDE / 10 - 1 children (random T, R, S)."""
    rng = np.random.default_rng(2)
    lines = ["entities:"]

    def transform() -> str:
        t, r, s = rng.normal(size=3).round(3), rng.uniform(-90, 90, 3).round(1), rng.uniform(0.5, 2, 3).round(2)
        return f"transform: {{translation: {t.tolist()}, rotation: {r.tolist()}, scale: {s.tolist()}}}"

    for root in range(10):
        lines += [f"  - name: root{root}", f"    {transform()}", "    children:"]
        lines += [f"      - {{name: r{root}c{child}, {transform()}}}" for child in range(WIDE // 10 - 1)]
    path.write_text("\n".join(lines) + "\n")
    return path


def naive_propagation(order, parent_of) -> None:
    """The per-entity way: compose each local matrix, multiply by the parent's world."""
    for transform in order:
        local = math3d.compose(transform.translation, transform.rotation, transform.scale)
        parent = parent_of(transform)
        transform.world = local if parent is None else parent.world @ local


def propagation_us(app: App) -> tuple[float, float]:
    """(system, naive) microseconds per propagation of every Transform of ``app``."""
    system = app.get_system(TransformPropagationSystem)
    order = sorted(filter(None, (app.try_component(e, Transform) for e in app.name_of)), key=lambda t: t.depth)

    def parent_of(t):
        return None if t.parent is None else app.try_component(t.parent, Transform)

    system.process(0.01)
    batched = [t.world.copy() for t in order]  # views of the table: the naive pass overwrites them
    naive_propagation(order, parent_of)
    assert all(np.allclose(a, t.world, atol=1e-12) for a, t in zip(batched, order)), "system and naive disagree"
    repeats = max(10, 20_000 // len(order))
    return (best_of(lambda: [system.process(0.01) for _ in range(repeats)]) / repeats * 1e6,
            best_of(lambda: [naive_propagation(order, parent_of) for _ in range(repeats)]) / repeats * 1e6)


def keyframing_us(app: App, t: float = 3.7) -> tuple[float, float]:
    """(system, naive) microseconds per keyframing of every spline of ``app`` at time t: the
    system against one ``evaluate`` per spline (what it did before 2026-12-13)."""
    app.advance_to(t)
    system = app.get_system(KeyframingSystem)
    pairs = [(app.try_component(e, Transform), app.try_component(e, Variation)) for e in app.name_of]
    pairs = [(transform, variation) for transform, variation in pairs if variation is not None]

    def naive() -> None:
        for transform, variation in pairs:
            for name, spline in variation.splines.items():
                setattr(transform, name, spline.evaluate(t))

    system.process(0.0)
    batched = [getattr(transform, name).copy() for transform, v in pairs for name in v.splines]
    naive()
    assert all(np.array_equal(a, getattr(transform, name)) for a, (transform, name) in
               zip(batched, [(transform, name) for transform, v in pairs for name in v.splines])), "paths disagree"
    return (best_of(lambda: [system.process(0.0) for _ in range(100)]) / 100 * 1e6,
            best_of(lambda: [naive() for _ in range(100)]) / 100 * 1e6)


def bpoly_of(splines) -> "BPoly":
    """scipy's BPoly of splines sharing their times: coefficients (4, K, sum of D) side by side."""
    from scipy.interpolate import BPoly

    segments = splines[0].segments
    c = np.concatenate([s.points.reshape(segments, 4, -1).transpose(1, 0, 2) for s in splines], axis=2)
    return BPoly(c, splines[0].times)


def interleaved_medians(fns, repeats: int, number: int) -> list[float]:
    """Median seconds per call of each of ``fns``, their repeats taken in turn (the machine's
    load drifts alike for all)."""
    times = [[] for _ in fns]
    for _ in range(repeats):
        for fn, samples in zip(fns, times):
            start = time.perf_counter()
            for _ in range(number):
                fn()
            samples.append((time.perf_counter() - start) / number)
    return [float(np.median(samples)) for samples in times]


def against_bpoly(app: App, t: float = 3.7) -> dict:
    """Microseconds at one time (192 splines on shared times) and milliseconds at 1M times
    (one spline), ours against BPoly."""
    from ecs_anim.components.variation import SplineGroup

    app.advance_to(t)
    splines = [spline for e in app.name_of if (v := app.try_component(e, Variation)) for spline in v.splines.values()]
    [(group, members)] = SplineGroup.of(splines)
    bpoly = bpoly_of([splines[i] for i in members])
    assert np.allclose(group.evaluate(t).reshape(-1), bpoly(t), rtol=0, atol=1e-12), "group and BPoly disagree"
    system = app.get_system(KeyframingSystem)
    shared = interleaved_medians([lambda: group.evaluate(t), lambda: system.process(0.0), lambda: bpoly(t)], 151, 20)

    rng = np.random.default_rng(4)
    spline = KeyframeBezierSpline(np.arange(SEGMENTS + 1.0), rng.normal(size=(4 * SEGMENTS, 3)))
    many = rng.uniform(0, SEGMENTS, size=1_000_000)
    one = bpoly_of([spline])
    assert np.allclose(spline.evaluate(many), one(many), rtol=0, atol=1e-12), "evaluate and BPoly disagree"
    million = interleaved_medians([lambda: spline.evaluate(many), lambda: one(many)], 11, 1)
    return {"group": shared[0] * 1e6, "system": shared[1] * 1e6, "bpoly": shared[2] * 1e6,
            "million": million[0] * 1e3, "million_bpoly": million[1] * 1e3}


def best_of(fn, repeats=5) -> float:
    best = float("inf")
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - start)
    return best


def naive_evaluate(times, points, t):
    """One evaluation in plain Python: find the segment, weight four control points."""
    if t < times[0]:
        return points[0]
    if t >= times[-1]:
        return points[-1]
    k = 0
    while times[k + 1] <= t:
        k += 1
    s = (t - times[k]) / (times[k + 1] - times[k])
    b = ((1 - s) ** 3, 3 * s * (1 - s) ** 2, 3 * s * s * (1 - s), s**3)
    p = points[4 * k: 4 * k + 4]
    return [sum(b[j] * p[j][d] for j in range(4)) for d in range(3)]


def main() -> None:
    with tempfile.TemporaryDirectory() as tmp:
        app = App().load(pose_scene(Path(tmp) / "pose.yaml"))
        steps = 200
        pose = best_of(lambda: app.step(steps)) / steps
        app.profile = {}
        app.step(steps)
        per_system = {k: 1e6 * np.mean(v) for k, v in app.profile.items()}
        chain = propagation_us(app)
        shared_keys = keyframing_us(app)
        distinct_keys = keyframing_us(App().load(pose_scene(Path(tmp) / "distinct.yaml", distinct=True)))
        wide = propagation_us(App().load(wide_scene(Path(tmp) / "wide.yaml")))
        try:
            bpoly = against_bpoly(App().load(pose_scene(Path(tmp) / "shared.yaml")))
        except ImportError:
            bpoly = None

    rng = np.random.default_rng(1)
    spline = KeyframeBezierSpline(np.arange(SEGMENTS + 1.0), rng.normal(size=(4 * SEGMENTS, 3)))
    t = rng.uniform(-0.5, SEGMENTS + 0.5, size=1_000_000)
    vectorised = best_of(lambda: spline.evaluate(t)) / t.size
    scalar = best_of(lambda: [spline.evaluate(x) for x in t[:20_000]], 3) / 20_000
    times_list, points_list = spline.times.tolist(), spline.points.tolist()
    naive = best_of(lambda: [naive_evaluate(times_list, points_list, x) for x in t[:20_000]], 3) / 20_000

    print(f"64-bone pose (3 splines per bone, {SEGMENTS} segments), per step: {pose * 1e6:8.1f} us")
    for name, us in per_system.items():
        print(f"    {name:30s} {us:8.1f} us")
    print(f"vectorised evaluate over 1M times:      {vectorised * 1e9:8.1f} ns per evaluation")
    print(f"scalar evaluate (one call per time):    {scalar * 1e9:8.1f} ns per evaluation")
    print(f"naive Python Bernstein loop:            {naive * 1e9:8.1f} ns per evaluation")
    print(f"vectorised speed-up over naive:         {naive / vectorised:8.1f} x")
    for name, (system, per_spline) in (("shared keyframe times", shared_keys), ("each its own times", distinct_keys)):
        print(f"keyframing, {3 * BONES} splines, {name:21s} system {system:8.1f} us, one evaluate per spline "
              f"{per_spline:8.1f} us ({per_spline / system:.1f}x)")
    for name, (system, per_entity) in ((f"{BONES}-joint chain", chain), (f"{WIDE} entities, 2 levels", wide)):
        print(f"propagation, {name:22s} system {system:8.1f} us, naive per entity {per_entity:8.1f} us "
              f"({per_entity / system:.1f}x)")
    if bpoly is None:
        print("scipy is not installed: no comparison with BPoly (pip install scipy)")
        return
    b = bpoly
    print(f"vs BPoly, {3 * BONES} splines on shared times at one time: SplineGroup {b['group']:6.1f} us, "
          f"KeyframingSystem {b['system']:6.1f} us, BPoly {b['bpoly']:6.1f} us "
          f"(ratio to BPoly {b['group'] / b['bpoly']:.2f}x and {b['system'] / b['bpoly']:.2f}x)")
    print(f"vs BPoly, one spline at 1M times: evaluate {b['million']:6.1f} ms, BPoly {b['million_bpoly']:6.1f} ms "
          f"(ratio to BPoly {b['million'] / b['million_bpoly']:.2f}x)")


if __name__ == "__main__":
    main()

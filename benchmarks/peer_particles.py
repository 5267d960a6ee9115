"""The particle step against peers: NVIDIA Warp on the CPU (one fused kernel) and plain numpy.

    python benchmarks/peer_particles.py [--sizes 100000,1000000] [--repeats 7] [--colliders]

The work, the same in all three: a fountain pool (point source, speeds 0 to 3 m/s, ages 0.5 to
4 s, gravity, 10 ms steps), per step: the particles marked dying are born again (speed,
direction, colour from the counter-based draws of components/draws.py, keyed alike), the others
integrated with explicit Euler, every age set from the birth time and the death rule drawn for
the next step; with ``colliders``, a ground plane (y = 0) and a ball (radius 0.5 at y = 0.6)
bounce the paths x0 -> x1 as systems/particles/collision.py describes (restitution 0.5, friction 0.1).
ecs-anim is the engine itself (``App.step`` of the scene, fused step, both cores); Warp gets
one kernel with the same arithmetic (SplitMix64 and the draws' polynomial cos/sin written in
Warp, float64 where ours is); numpy is the engine's block path written out (the same draws).

Agreement: from one shared state, each peer takes one step with the same key; positions and
velocities must agree within AGREE_ATOL (float32 rounding: Warp's compiler may fuse multiplies
and adds, the collision pass here works in float64 and Warp's in float64 too) and the dying
flags exactly. Timings: per size, each peer on its own copy of the state, interleaved, the
median of ``repeats`` (each the mean of a batch of steps).
"""

# no "from __future__ import annotations": Warp reads its kernels' annotations as objects

import argparse
import math
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from ecs_anim import App
from ecs_anim.components import draws as D
from ecs_anim.components.particles import Particles
from ecs_anim.systems.particles.fused_step import FusedStep
from ecs_anim.systems.particles.aging import AGE_TOLERANCE, death_scale


class K:
    """The peers' parameter row (float64; the float32 entries hold float32 values): the values the
    engine's rules take for the step (emission.point_parameters, aging.aging_parameters, the
    uniform forces' kick), laid out for the Warp kernel and the numpy peer."""

    SOURCE = 0  #: 0, 1, 2: the birth position, world space
    SPEED_MIN, SPEED_SPAN = 3, 4
    COLOR = 5  #: 5, 6, 7
    VARIATION = 8  #: 8, 9, 10
    KICK = 11  #: 11, 12, 13: uniform forces times dt / m
    DT = 14
    TIME, NEXT_TIME, AGE_FLOOR, DEATH_SCALE = 17, 18, 19, 20
    PARAMS = 21

AGREE_ATOL = 1e-5
"""Metres and m/s: the largest difference allowed between peers after one step (float32 state)."""

SCENE = """
seed: 1
timestep_ms: 10
entities:
  - name: fountain
    transform: {{translation: [0, 1, 0]}}
    emitter: {{count: {count}, speed: [0, 3], color: [.5, .5, .5], color_variation: [1, 1, 1], age: [0.5, 4], mass: 1}}
    forces: [{{constant: [0, -10, 0]}}]
"""
COLLIDERS = """
  - name: ground
    collider: {plane: {point: [0, 0, 0], normal: [0, 1, 0]}, restitution: 0.5, friction: 0.1}
  - name: ball
    transform: {translation: [0.8, 0.6, 0]}
    collider: {sphere: {center: [0, 0, 0], radius: 0.5}, restitution: 0.5, friction: 0.1}
"""
PLANE = (0.0, 1.0, 0.0, 0.0)  #: normal, offset
SPHERE = (0.8, 0.6, 0.0, 0.5)  #: centre, radius
RESTITUTION, FRICTION = 0.5, 0.1
MARGIN = 4e-6  #: as components/collider.MARGIN


def warp_reason() -> str | None:
    """None when Warp can run here, else why not (a sentence)."""
    try:
        import warp  # noqa: F401
    except ImportError:
        return "NVIDIA Warp is not installed (pip install -e \".[bench]\")"
    return None


# ---- plain numpy: the block path written out ----------------------------------------------------

def numpy_step(state: dict, p: np.ndarray, key: int, colliders: bool) -> None:
    """One step of ``state`` (position, velocity, color, age, birth, dying) in numpy."""
    x, v, c, age, birth, dying = (state[k] for k in ("position", "velocity", "color", "age", "birth", "dying"))
    born = np.flatnonzero(dying)
    old = x.copy() if colliders else None
    live = ~dying
    x[live] += v[live] * np.float32(p[K.DT])
    v[live] += p[K.KICK:K.KICK + 3].astype(np.float32)
    speed = D.uniform32(key, born, 0) * np.float32(p[K.SPEED_SPAN]) + np.float32(p[K.SPEED_MIN])
    z = D.uniform32(key, born, 1) * np.float32(2) - np.float32(1)
    cos, sin = D.turn_cos_sin(D.uniform32(key, born, 2))
    r = np.sqrt(np.maximum(np.float32(0), np.float32(1) - z * z)) * speed
    v[born] = np.stack([r * cos, r * sin, z * speed], axis=1)
    x[born] = p[K.SOURCE:K.SOURCE + 3].astype(np.float32)
    for j in range(3):
        c[born, j] = D.uniform32(key, born, 3 + j) * np.float32(p[K.VARIATION + j]) + np.float32(p[K.COLOR + j])
    birth[born] = p[K.TIME]
    if colliders:
        old[born] = x[born]
        numpy_collide(x, v, old)
    age[:] = p[K.TIME] - birth
    u = D.raw32(key, np.arange(len(age)), D.DEATH) * p[K.DEATH_SCALE]
    dying[:] = (p[K.NEXT_TIME] - birth) - p[K.AGE_FLOOR] > u


def numpy_collide(x: np.ndarray, v: np.ndarray, x0: np.ndarray) -> None:
    """The plane, then the ball, then the plane again (push-out) on the paths x0 -> x (float64)."""
    x1, vel, p0 = x.astype(np.float64), v.astype(np.float64), x0.astype(np.float64)
    n, offset = np.array(PLANE[:3]), PLANE[3]
    moved = np.zeros(len(x), bool)
    for first in (True, None, False):
        if first is None:  # the ball
            centre, radius = np.array(SPHERE[:3]), SPHERE[3]
            q0, s = p0 - centre, x1 - p0
            q1 = q0 + s
            c1, c0 = (q1 * q1).sum(1) - radius**2, (q0 * q0).sum(1) - radius**2
            a, b = (s * s).sum(1), (q0 * s).sum(1)
            disc = b * b - a * c0
            root = (-b - np.sqrt(np.maximum(disc, 0))) / np.where(a > 0, a, 1)
            crossed = (c0 >= 0) & (a > 0) & (disc >= 0) & (root >= 0) & (root <= 1)
            hit = crossed | (c1 < 0)
            rr = np.where(crossed[:, None], q0 + root[:, None] * s, q1)
            length = np.linalg.norm(rr, axis=1)
            normal = np.where((length == 0)[:, None], [0.0, 1.0, 0.0], rr / np.where(length == 0, 1, length)[:, None])
            out = radius + MARGIN * (1 + np.abs(centre).max() + radius)
            x1[hit] = centre + normal[hit] * out
            vel[hit] = _bounce(vel[hit], normal[hit])
            moved |= hit
            continue
        d1 = x1 @ n - offset
        hit = (d1 < 0) & (first | moved)
        d0 = p0 @ n - offset
        cross = first & (d0 >= 0) & hit
        s = d0 / np.where(cross, d0 - d1, 1.0)
        point = np.where(cross[:, None], p0 + s[:, None] * (x1 - p0), x1)
        depth = point @ n - offset - (MARGIN * (1 + abs(offset)) + MARGIN * np.abs(point).max(1))
        x1[hit] = (point - depth[:, None] * n)[hit]
        vel[hit] = _bounce(vel[hit], np.broadcast_to(n, (hit.sum(), 3)))
    x[:], v[:] = x1, vel


def _bounce(v: np.ndarray, n: np.ndarray) -> np.ndarray:
    vn = (v * n).sum(1, keepdims=True)
    out = np.where(vn < 0, -RESTITUTION * vn, vn)
    return (v - vn * n) * (1 - FRICTION) + out * n


# ---- Warp: one kernel -------------------------------------------------------------------------

_WARP = {}


def _warp_kernel(colliders: bool):
    """The fused step as one Warp kernel (compiled once per process)."""
    if colliders in _WARP:
        return _WARP[colliders]
    import warp as wp

    wp.config.quiet = True
    wp.init()
    f64 = wp.float64
    gamma, m1, m2 = (wp.constant(wp.uint64(k)) for k in (D.GAMMA, D.MIX1, D.MIX2))
    s0, s1, s2, s3, s4, s5, s6 = (wp.constant(wp.float64(k)) for k in D.SIN)
    c0_, c1_, c2_, c3_, c4_, c5_, c6_, c7_ = (wp.constant(wp.float64(k)) for k in D.COS)
    quarter_pi, one64, eight = wp.constant(wp.float64(math.pi / 4)), wp.constant(wp.float64(1.0)), wp.constant(wp.float64(8.0))
    has_colliders = wp.constant(1 if colliders else 0)
    normal_x, normal_y, normal_z, plane_offset = (wp.constant(wp.float64(k)) for k in PLANE)
    centre_x, centre_y, centre_z, ball_radius = (wp.constant(wp.float64(k)) for k in SPHERE)

    @wp.func
    def draw(key: wp.uint64, i: int, column: int) -> wp.uint64:
        z = key + (wp.uint64(i) * wp.uint64(64) + wp.uint64(column + 1)) * gamma
        z = (z ^ (z >> wp.uint64(30))) * m1
        z = (z ^ (z >> wp.uint64(27))) * m2
        return z ^ (z >> wp.uint64(31))

    @wp.func
    def uniform32(key: wp.uint64, i: int, column: int) -> float:
        return float(wp.uint32(draw(key, i, column) >> wp.uint64(40))) * 5.9604644775390625e-08

    @wp.func
    def turn(u: float) -> wp.vec2:
        q = wp.float64(u) * eight
        octant = wp.floor(q)
        f = q - octant
        o = int(octant)
        odd = (o & 1) == 1
        a = f
        if odd:
            a = one64 - f
        a = a * quarter_pi
        a2 = a * a
        s = ((((((s6 * a2 + s5) * a2 + s4) * a2 + s3) * a2 + s2) * a2 + s1) * a2 + s0) * a
        c = (((((((c7_ * a2 + c6_) * a2 + c5_) * a2 + c4_) * a2 + c3_) * a2 + c2_) * a2 + c1_) * a2 + c0_)
        near_c = c
        near_s = s
        if odd:
            near_c = s
            near_s = c
        quarter = o >> 1
        if quarter == 0:
            return wp.vec2(float(near_c), float(near_s))
        if quarter == 1:
            return wp.vec2(float(-near_s), float(near_c))
        if quarter == 2:
            return wp.vec2(float(-near_c), float(-near_s))
        return wp.vec2(float(near_s), float(-near_c))

    @wp.func
    def bounce(v: wp.vec3d, n: wp.vec3d) -> wp.vec3d:
        vn = wp.dot(v, n)
        out = vn
        if vn < wp.float64(0.0):
            out = wp.float64(-RESTITUTION) * vn
        return (v - vn * n) * wp.float64(1.0 - FRICTION) + out * n

    @wp.func
    def plane(p0: wp.vec3d, x1: wp.vec3d, v: wp.vec3d, first: int, moved: int, hit_out: wp.array(dtype=int), i: int):
        n = wp.vec3d(normal_x, normal_y, normal_z)
        offset = plane_offset
        d1 = wp.dot(x1, n) - offset
        if d1 < wp.float64(0.0) and (first == 1 or moved == 1):
            d0 = wp.dot(p0, n) - offset
            point = x1
            if first == 1 and d0 >= wp.float64(0.0):
                point = p0 + (d0 / (d0 - d1)) * (x1 - p0)
            big = wp.max(wp.max(wp.abs(point[0]), wp.abs(point[1])), wp.abs(point[2]))
            depth = wp.dot(point, n) - offset - (wp.float64(MARGIN) * (wp.float64(1.0) + wp.abs(offset)) + wp.float64(MARGIN) * big)
            hit_out[i] = 1
            return point - depth * n, bounce(v, n)
        hit_out[i] = 0
        return x1, v

    @wp.kernel
    def step(x: wp.array(dtype=wp.vec3), v: wp.array(dtype=wp.vec3), c: wp.array(dtype=wp.vec3),
             age: wp.array(dtype=float), birth: wp.array(dtype=wp.float64), dying: wp.array(dtype=wp.uint8),
             p: wp.array(dtype=wp.float64), key: wp.uint64, hit: wp.array(dtype=int)):
        i = wp.tid()
        dt = float(p[14])
        b = birth[i]
        x0 = x[i]
        if dying[i] != wp.uint8(0):
            speed = uniform32(key, i, 0) * float(p[4]) + float(p[3])
            z = uniform32(key, i, 1) * 2.0 - 1.0
            cs = turn(uniform32(key, i, 2))
            r = wp.sqrt(wp.max(0.0, 1.0 - z * z)) * speed
            v[i] = wp.vec3(r * cs[0], r * cs[1], z * speed)
            x0 = wp.vec3(float(p[0]), float(p[1]), float(p[2]))
            x[i] = x0
            c[i] = wp.vec3(uniform32(key, i, 3) * float(p[8]) + float(p[5]), uniform32(key, i, 4) * float(p[9]) + float(p[6]),
                           uniform32(key, i, 5) * float(p[10]) + float(p[7]))
            b = p[17]
            birth[i] = b
        else:
            u = v[i]
            x[i] = x0 + u * dt
            v[i] = u + wp.vec3(float(p[11]), float(p[12]), float(p[13]))
        if has_colliders == 1:
            p0 = wp.vec3d(wp.float64(x0[0]), wp.float64(x0[1]), wp.float64(x0[2]))
            xe = x[i]
            ve = v[i]
            x1 = wp.vec3d(wp.float64(xe[0]), wp.float64(xe[1]), wp.float64(xe[2]))
            vel = wp.vec3d(wp.float64(ve[0]), wp.float64(ve[1]), wp.float64(ve[2]))
            x1, vel = plane(p0, x1, vel, 1, 0, hit, i)
            centre = wp.vec3d(centre_x, centre_y, centre_z)
            radius = ball_radius
            q0 = p0 - centre
            s = x1 - p0
            q1 = q0 + s
            c1 = wp.dot(q1, q1) - radius * radius
            c0 = wp.dot(q0, q0) - radius * radius
            a = wp.dot(s, s)
            bb = wp.dot(q0, s)
            disc = bb * bb - a * c0
            root = (-bb - wp.sqrt(wp.max(disc, wp.float64(0.0)))) / wp.where(a > wp.float64(0.0), a, wp.float64(1.0))
            crossed = c0 >= wp.float64(0.0) and a > wp.float64(0.0) and disc >= wp.float64(0.0) and root >= wp.float64(0.0) and root <= wp.float64(1.0)
            moved = 0
            if crossed or c1 < wp.float64(0.0):
                rr = q1
                if crossed:
                    rr = q0 + root * s
                length = wp.length(rr)
                normal = wp.vec3d(wp.float64(0.0), wp.float64(1.0), wp.float64(0.0))
                if length > wp.float64(0.0):
                    normal = rr / length
                big = wp.max(wp.max(wp.abs(centre[0]), wp.abs(centre[1])), wp.abs(centre[2]))
                x1 = centre + normal * (radius + wp.float64(MARGIN) * (wp.float64(1.0) + big + radius))
                vel = bounce(vel, normal)
                moved = 1
            x1, vel = plane(p0, x1, vel, 0, moved, hit, i)
            x[i] = wp.vec3(float(x1[0]), float(x1[1]), float(x1[2]))
            v[i] = wp.vec3(float(vel[0]), float(vel[1]), float(vel[2]))
        age[i] = float(p[17] - b)
        u32 = wp.uint32(draw(key, i, 63) >> wp.uint64(32))
        dying[i] = wp.uint8(1) if (p[18] - b) - p[19] > wp.float64(u32) * p[20] else wp.uint8(0)

    _WARP[colliders] = step
    return step


class WarpPool:
    """A state on Warp's CPU device and the launch of one step."""

    def __init__(self, state: dict, colliders: bool):
        import warp as wp

        self.wp, self.kernel = wp, _warp_kernel(colliders)
        self.n = len(state["age"])
        self.arrays = [wp.array(state[k], dtype=t, device="cpu") for k, t in
                       (("position", wp.vec3), ("velocity", wp.vec3), ("color", wp.vec3), ("age", float),
                        ("birth", wp.float64), ("dying", wp.uint8))]
        self.hit = wp.zeros(self.n, dtype=int, device="cpu")

    def step(self, p: np.ndarray, key: int) -> None:
        wp = self.wp
        wp.launch(self.kernel, dim=self.n, inputs=[*self.arrays, wp.array(p, dtype=wp.float64, device="cpu"),
                                                   wp.uint64(key), self.hit], device="cpu")

    def state(self) -> dict:
        names = ("position", "velocity", "color", "age", "birth", "dying")
        out = {k: a.numpy() for k, a in zip(names, self.arrays)}
        out["dying"] = out["dying"].astype(bool)
        return out


# ---- the engine ------------------------------------------------------------------------------

def engine(count: int, colliders: bool, directory: Path) -> App:
    path = directory / f"peer_{count}_{int(colliders)}.yaml"
    path.write_text(SCENE.format(count=count) + (COLLIDERS if colliders else ""))
    app = App()
    app.resource(FusedStep).background = False  # the compiled pass from the first step
    app.load(path)
    app.step(150)  # 1.5 s: the pool replaces particles every step, some rest on the ground
    return app


def snapshot(pool: Particles) -> dict:
    return {k: getattr(pool, k).copy() for k in ("position", "velocity", "color", "age", "birth", "dying")}


def step_inputs(app: App, pool: Particles) -> tuple[np.ndarray, int]:
    """The parameter row and key of the app's next step (what its fused step will use)."""
    from ecs_anim.components.emitter import Emitter
    from ecs_anim.components.forces import Forces
    from ecs_anim.components.transform import Transform
    entity = app.entity("fountain")
    clock, dt = app.clock, app.clock.timestep
    time_next = clock.origin_time + (clock.steps + 1 - clock.origin_steps) * dt
    after = clock.origin_time + (clock.steps + 2 - clock.origin_steps) * dt
    emitter = app.component("fountain", Emitter)
    forces = app.try_component(entity, Forces).forces
    world = app.try_component(entity, Transform).world
    from ecs_anim.systems.particles.emission import point_parameters

    source = point_parameters(emitter, world)
    p = np.zeros(K.PARAMS)
    p[K.SOURCE:K.SOURCE + 3] = source["origin"]
    p[K.SPEED_MIN], p[K.SPEED_SPAN] = source["speed_min"], source["speed_span"]
    p[K.COLOR:K.COLOR + 3], p[K.VARIATION:K.VARIATION + 3] = source["color"], source["variation"]
    total = sum(np.asarray(f.total(clock.time), np.float64) for f in forces)
    p[K.KICK:K.KICK + 3] = (total * dt / pool.uniform_mass).astype(np.float32)
    p[K.DT] = np.float32(dt)
    p[K.TIME], p[K.NEXT_TIME] = time_next, after
    p[K.AGE_FLOOR] = emitter.age_min - AGE_TOLERANCE
    p[K.DEATH_SCALE] = death_scale(emitter.age_min, emitter.age_max)
    return p, D.step_key(pool.stream, time_next)


def agree(a: dict, b: dict) -> tuple[bool, float]:
    """Whether two states agree (within AGREE_ATOL, dying flags exactly) and the largest difference."""
    worst = max(float(np.abs(a[k] - b[k]).max()) for k in ("position", "velocity", "color", "age"))
    return worst <= AGREE_ATOL and bool(np.array_equal(a["dying"], b["dying"])), worst


def _median_ms(step, steps: int) -> float:
    start = time.perf_counter()
    for _ in range(steps):
        step()
    return (time.perf_counter() - start) / steps * 1e3


def run(sizes, repeats: int = 7, colliders: bool = False) -> list[dict]:
    """Rows {work, size, ecs_anim_ms, warp_ms, numpy_ms, warp_ratio, numpy_ratio, agree, worst,
    warp_reason} for each pool size; ratios are ecs-anim / peer (below 1: ecs-anim faster)."""
    reason = warp_reason()
    rows = []
    with tempfile.TemporaryDirectory() as folder:
        for size in sizes:
            app = engine(size, colliders, Path(folder))
            pool = app.component("fountain", Particles)
            p, key = step_inputs(app, pool)
            start = snapshot(pool)
            app.step()
            ours, ok, worst = snapshot(pool), True, 0.0
            theirs = {k: a.copy() for k, a in start.items()}
            numpy_step(theirs, p, key, colliders)
            ok_numpy, worst_numpy = agree(ours, theirs)
            ok, worst = ok and ok_numpy, max(worst, worst_numpy)
            warp = None
            if reason is None:
                warp = WarpPool(start, colliders)
                warp.step(p, key)
                ok_warp, worst_warp = agree(ours, warp.state())
                ok, worst = ok and ok_warp, max(worst, worst_warp)
            numpy_state = {k: a.copy() for k, a in start.items()}
            steps = max(3, min(100, int(1e7 / size)))
            times = {"ecs": [], "warp": [], "numpy": []}
            for _ in range(repeats):  # interleaved; each peer keeps stepping its own state
                times["ecs"].append(_median_ms(app.step, steps))
                if warp is not None:
                    times["warp"].append(_median_ms(lambda: warp.step(p, key), steps))
                times["numpy"].append(_median_ms(lambda: numpy_step(numpy_state, p, key, colliders), max(1, steps // 4)))
            ms = {k: statistics.median(v) if v else None for k, v in times.items()}
            rows.append({
                "work": "particle step" + (" + plane and sphere" if colliders else ""),
                "size": size, "ecs_anim_ms": ms["ecs"], "warp_ms": ms["warp"], "numpy_ms": ms["numpy"],
                "warp_ratio": ms["ecs"] / ms["warp"] if ms["warp"] else None,
                "numpy_ratio": ms["ecs"] / ms["numpy"], "agree": ok, "worst": worst, "warp_reason": reason,
            })
    return rows


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--sizes", default="100000,1000000")
    parser.add_argument("--repeats", type=int, default=7)
    parser.add_argument("--colliders", action="store_true", help="only the step with the plane and the sphere")
    parser.add_argument("--both", action="store_true", help="without and with the colliders")
    args = parser.parse_args(argv)
    sizes = [int(s) for s in args.sizes.split(",")]
    rows = []
    for colliders in ((False, True) if args.both else (args.colliders,)):
        rows += run(sizes, args.repeats, colliders)
    if rows and rows[0]["warp_reason"]:
        print(f"Warp skipped: {rows[0]['warp_reason']}")
    print(f"{'work':36s} {'size':>9s} {'ecs-anim ms':>12s} {'warp ms':>9s} {'numpy ms':>9s} {'/warp':>7s} {'/numpy':>7s} agree")
    for r in rows:
        warp = f"{r['warp_ms']:9.3f}" if r["warp_ms"] else f"{'-':>9s}"
        ratio = f"{r['warp_ratio']:7.2f}" if r["warp_ratio"] else f"{'-':>7s}"
        print(f"{r['work']:36s} {r['size']:9d} {r['ecs_anim_ms']:12.3f} {warp} {r['numpy_ms']:9.3f} {ratio} "
              f"{r['numpy_ratio']:7.2f} {'yes' if r['agree'] else 'NO'} (max diff {r['worst']:.2g})")
    return 0 if all(r["agree"] for r in rows) else 1


if __name__ == "__main__":
    sys.exit(main())

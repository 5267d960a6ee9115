"""The fused step builds a pool's Plan again only when what it is made of changes
(systems/particles/fused_step.py, ``plan``): a particle system that stops applying, forces
added or removed at runtime and a snapshot restore are each seen at the next step, with the
numpy path's bits (every rule evaluated afresh there), while the steps in between reuse the
Plan; TransformPropagationSystem's skip of a step where nothing moved sees a moved emitter."""

import esper
import numpy as np
import pytest

from ecs_anim import App
from ecs_anim.components.forces import ConstantForce, Forces
from ecs_anim.components.particles import Particles
from ecs_anim.components.transform import Transform
from ecs_anim.systems.particles import codegen
from ecs_anim.systems.particles.drag import Drag
from ecs_anim.systems.particles.fused_step import FusedStep

FIELDS = ("position", "velocity", "color", "age", "birth", "dying", "born")

SCENE = """
plugins: [ecs_anim_vortex.fade:FadePlugin]
seed: 11
timestep_ms: 10
entities:
  - name: fountain
    transform: {translation: [0, 1, 0]}
    emitter: {count: 20000, speed: [0, 2], age: [0.1, 1.0], color_variation: [.2, .2, .2]}
    fade: {young: [1, 1, 0.5], old: [0.2, 0, 0], span: 0.5}
    forces: [{constant: [0, -10, 0]}, {drag: 0.3}]
"""


def _app(path, fused: bool) -> App:
    app = App()
    settings = app.resource(FusedStep)
    settings.background, settings.enabled = False, fused
    return app.load(path)


def _state(app) -> dict:
    pool = app.component("fountain", Particles)
    return {f: getattr(pool, f).copy() for f in FIELDS}


def _run(app) -> list[dict]:
    """The same changes between steps on either path; the pool's state after each phase."""
    entity = app.entity("fountain")
    forces = app.component("fountain", Forces).forces
    states = []
    app.step(8)
    snapshot = app.snapshot()
    app.step(8)
    states.append(_state(app))
    from ecs_anim_vortex.fade import Fade

    app._activate()
    esper.remove_component(entity, Fade)  # the fade system stops applying to the pool
    app.step(8)
    states.append(_state(app))
    del forces[1]  # the drag goes (no force reads a field now), a uniform force comes
    forces.append(ConstantForce([1.5, 0, 0]))
    app.step(8)
    states.append(_state(app))
    forces.append(Drag(0.8))  # a field force again
    app.component("fountain", Transform).translation[:] = (0.5, 2.0, -0.25)  # the source moves
    app.step(8)
    states.append(_state(app))
    app.restore(snapshot)  # fade, the first forces and the first place again
    app.step(8)
    states.append(_state(app))
    return states


def test_a_changed_plan_is_seen_at_the_next_step_with_the_numpy_paths_bits(write_scene, monkeypatch):
    path = write_scene(SCENE)
    built = []
    plan_class = codegen.Plan

    def counted(*args):
        built.append(args)
        return plan_class(*args)

    monkeypatch.setattr(codegen, "Plan", counted)
    fused, alone = _app(path, True), _app(path, False)
    fused_states = _run(fused)
    assert len(built) == 5, (f"the Plan should be built once per change (start, fade off, forces uniform, drag "
                             f"back, restore), built {len(built)} times")
    alone_states = _run(alone)
    steps = 1 + 8 * 6  # the t = 0 evaluation, then every step (the restore goes back 8 steps)
    assert fused.resource(FusedStep).fused_steps == steps, "a step left the compiled pass"
    assert alone.resource(FusedStep).fused_steps == 0
    phases = ("before the change", "fade off", "forces changed", "drag back, source moved", "after the restore")
    for phase, a, b in zip(phases, fused_states, alone_states):
        for field in FIELDS:
            assert np.array_equal(a[field], b[field]), f"{phase}: {field} differs from the numpy path"
    # the changes are visible in the state (so a stale Plan could not pass the comparisons above)
    first, faded, _, moved, _ = fused_states
    assert np.allclose(first["color"][first["born"]], (1, 1, 0.5)), "with fade, newborns are young-coloured"
    assert len(faded["born"]) and not np.allclose(faded["color"][faded["born"]], (1, 1, 0.5)), \
        "fade off: newborns keep their birth colour"
    assert len(moved["born"]) and np.allclose(moved["position"][moved["born"]], (0.5, 2.0, -0.25)), \
        "newborns should start at the moved source"

@pytest.mark.parametrize("fused", [True, False])
def test_a_restored_snapshot_steps_as_a_fresh_run_after_changes(write_scene, fused):
    path = write_scene(SCENE)
    changed = _run(_app(path, fused))[-1]
    fresh = _app(path, fused)
    fresh.step(16)
    expected = _state(fresh)
    for field in FIELDS:
        assert np.array_equal(changed[field], expected[field]), f"{field}: the restore left a change behind"


def test_transform_propagation_rewrites_a_world_written_between_steps(write_scene):
    app = _app(write_scene(SCENE), True)
    app.step(2)
    transform = app.component("fountain", Transform)
    expected = np.eye(4)
    expected[:3, 3] = (0, 1, 0)
    assert np.array_equal(transform.world, expected)
    transform.world = np.full((4, 4), 7.0)  # nothing moved, but the matrix was written: the step writes it again
    app.step()
    assert np.array_equal(transform.world, expected)
    transform.translation[:] = (0, 3, 0)
    app.step()
    expected[:3, 3] = (0, 3, 0)
    assert np.array_equal(transform.world, expected)


def test_the_lane_threads_return_each_result_and_pass_errors_on():
    from ecs_anim.systems.particles import fused_step

    assert fused_step._on_threads([lambda: 1, lambda: 2, lambda: 3]) == [1, 2, 3]

    def fails():
        raise ValueError("lane")

    with pytest.raises(ValueError, match="lane"):
        fused_step._on_threads([lambda: 1, fails])
    with pytest.raises(ValueError, match="lane"):
        fused_step._on_threads([fails, lambda: 2])
    assert fused_step._on_threads([lambda: 4, lambda: 5]) == [4, 5], "the lanes should be usable after an error"


def test_the_adaptive_thread_count_tries_one_thread_less_often_while_two_stay_faster():
    from types import SimpleNamespace

    from ecs_anim.systems.particles import fused_step

    settings = FusedStep()
    settings.threads, settings.adaptive = 2, True
    pool = SimpleNamespace(count=4 * fused_step.PARALLEL_MIN)
    used = []
    for step in range(2000):
        n = settings.thread_count(pool)
        used.append(n)
        slow_pair = step >= 1000  # from here another process takes the second core
        settings.record(pool, n, (0.5 if n == 1 else 0.3) if not slow_pair else (0.5 if n == 1 else 0.9))
    first, second = used[:1000], used[1000:]
    tries = first.count(1)
    assert 3 <= tries <= 10, f"two threads were faster: one thread should be tried now and then, tried {tries} times"
    assert set(second[1:15]) == {1}, "once two threads lose, the step should move to one thread at once"
    assert 40 <= second.count(2) <= 70, "on one thread, two should be tried every 16 steps (a core may come free)"

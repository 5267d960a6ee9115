"""The schedule: stage order, before/after inside a stage, cycles rejected, plugins registered."""

import pytest

from ecs_anim import App, Plugin, ScheduleError, Stage, System
from ecs_anim.systems.core import stages


class Log(list):
    """A typed resource: the names of the systems in the order they ran."""


def make(name, stage):
    return type(name, (System,), {"stage": stage, "process": lambda self, dt: self.app.resource(Log).append(name)})


def test_stages_run_in_order_whatever_the_registration_order():
    app = App(plugins=[])
    app.insert_resource(Log())
    for name, stage in [("Skin", stages.SKINNING), ("Age", stages.AGING), ("Key", stages.KEYFRAMING),
                        ("Dyn", stages.DYNAMICS), ("Emit", stages.EMISSION), ("Draw", Stage.RENDER)]:
        app.add_system(make(name, stage)())
    app.step()
    assert app.resource(Log) == ["Key", "Emit", "Dyn", "Age", "Skin"], "RENDER is not part of a step"
    app.resource(Log).clear()
    app.render()
    assert app.resource(Log) == ["Draw"]


def test_before_and_after_inside_a_stage():
    A, B, C = (make(n, stages.DYNAMICS) for n in "ABC")
    app = App(plugins=[])
    app.insert_resource(Log())
    app.add_system(A(), after=C)
    app.add_system(B(), before=C)
    app.add_system(C())
    app.step()
    assert app.resource(Log) == ["B", "C", "A"]


def test_cycle_is_rejected_with_the_names():
    A, B = make("Alpha", stages.DYNAMICS), make("Beta", stages.DYNAMICS)
    app = App(plugins=[])
    app.add_system(A(), before=B)
    app.add_system(B(), before=A)
    with pytest.raises(ScheduleError, match="cycle.*Alpha.*Beta"):
        app.step()


def test_ordering_across_stages_is_an_error():
    A, B = make("Early", stages.KEYFRAMING), make("Late", stages.SKINNING)
    app = App(plugins=[])
    app.add_system(A(), after=B)
    app.add_system(B())
    with pytest.raises(ScheduleError, match="only order systems inside one stage"):
        app.step()


def test_one_instance_per_system_class():
    A = make("Once", stages.DYNAMICS)
    app = App(plugins=[])
    app.add_system(A())
    with pytest.raises(Exception, match="added twice"):
        app.add_system(A())


def test_first_evaluation_has_dt_zero_and_steps_have_the_timestep():
    seen = []

    class Probe(System):
        stage = stages.DYNAMICS

        def process(self, dt):
            seen.append((self.app.clock.time, dt))

    class ProbePlugin(Plugin):
        name = "probe"

        def build(self, app):
            app.add_system(Probe())

    app = App(plugins=[ProbePlugin])
    app.restart()
    app.step(2)
    assert seen == [(0.0, 0.0), (0.01, 0.01), (0.02, 0.01)]


def test_timestep_cycle_and_exact_time():
    app = App(plugins=[])
    assert app.cycle_timestep(+1) == 50
    assert app.cycle_timestep(-1) == 10
    assert app.cycle_timestep(-1) == 5
    assert app.cycle_timestep(-1) == 1
    assert app.cycle_timestep(-1) == 1000, "cycles around"
    app.set_timestep(10)
    app.step(100)
    assert app.clock.time == 1.0, "time is counted, not summed, so it is exact"


def test_advance_to_after_a_timestep_change_lands_on_the_time_asked():
    app = App(plugins=[])
    app.restart()
    app.advance_to(1.0)  # 100 steps of 10 ms
    app.set_timestep(100)
    app.advance_to(12.0)  # then 110 steps of 100 ms from t = 1
    assert (app.clock.time, app.clock.steps) == (12.0, 210)
    app.advance_to(0.5)  # earlier: from time 0 again, at the current timestep
    assert (app.clock.time, app.clock.steps) == (0.5, 5)


def test_a_system_orders_against_a_named_set_whatever_its_members():
    from ecs_anim import SystemSet

    S = SystemSet("s")
    A, B, C, D = (make(n, stages.DYNAMICS) for n in "ABCD")
    app = App(plugins=[])
    app.insert_resource(Log())
    app.add_system(D(), after=S)
    app.add_system(A(), in_set=S)
    app.add_system(C(), before=SystemSet("s"))  # sets compare by name
    app.add_system(B(), in_set=S)
    app.step()
    assert app.resource(Log) == ["C", "A", "B", "D"], "before the set: before each member; after it: after each"


def test_the_built_in_sets_order_a_plugin_between_integration_and_collision():
    from ecs_anim.systems.particles.collision import COLLISION, CollisionSystem
    from ecs_anim.systems.particles.dynamics import DynamicsSystem
    from ecs_anim.systems.particles.plugin import INTEGRATION

    Between = make("Between", stages.DYNAMICS)
    app = App()
    app.add_system(Between(), after=INTEGRATION, before=COLLISION)
    kinds = [type(s) for s in app.systems]
    assert kinds.index(DynamicsSystem) < kinds.index(Between) < kinds.index(CollisionSystem)


def test_a_set_across_stages_is_an_error_naming_both():
    from ecs_anim import SystemSet

    app = App(plugins=[])
    app.add_system(make("Early", stages.KEYFRAMING)(), in_set=SystemSet("x"))
    app.add_system(make("Late", stages.AGING)(), after=SystemSet("x"))
    with pytest.raises(ScheduleError, match="Late .*AGING.* after Early .*KEYFRAMING"):
        app.step()


def test_a_resource_is_found_by_its_type_and_a_missing_one_says_how_to_add_it():
    app = App(plugins=[])
    log = app.init_resource(Log)
    assert app.resource(Log) is log and app.init_resource(Log) is log
    assert app.get_resource(int) is None
    with pytest.raises(LookupError, match="no int resource.*insert_resource"):
        app.resource(int)


def test_a_plugin_stage_runs_between_the_built_in_stages_by_its_rank():
    """The stage list is open: a stage of a plugin's own, ranked 2.5, runs after every DYNAMICS
    system and before every AGING one, in each step."""
    from ecs_anim.builtins import BUILTIN_PLUGINS
    from ecs_anim.systems.particles.aging import AgingSystem
    from ecs_anim.systems.particles.dynamics import DynamicsSystem

    cloth = Stage("cloth", 2.5)

    class Cloth(System):
        stage = cloth

        def process(self, dt):
            pass

    class ClothPlugin(Plugin):
        name = "cloth"

        def build(self, app):
            app.add_system(Cloth())

    app = App(plugins=[*BUILTIN_PLUGINS, ClothPlugin], entry_points=False)
    kinds = [type(s) for s in app.systems]
    assert kinds.index(DynamicsSystem) < kinds.index(Cloth) < kinds.index(AgingSystem)
    assert stages.DYNAMICS < cloth < stages.AGING < Stage.RENDER


def test_two_stages_of_one_rank_are_refused_naming_both(write_scene, cli):
    """A plugin's Stage("cloth", 2) has DYNAMICS's rank: the two would silently run as one stage
    in registration order. The App refuses it when it sorts the systems, naming both stages and
    a system of each; through the CLI that is exit status 2 and one line, no traceback."""
    from ecs_anim.builtins import BUILTIN_PLUGINS
    from ecs_anim.systems.particles.dynamics import DynamicsSystem

    Cloth = make("Cloth", Stage("cloth", 2))

    class ClothPlugin(Plugin):
        name = "cloth"

        def build(self, app):
            app.add_system(Cloth())

    app = App(plugins=[*BUILTIN_PLUGINS, ClothPlugin], entry_points=False)
    with pytest.raises(ScheduleError) as info:
        app.systems
    message = str(info.value)
    assert "stages 'dynamics'" in message and "'cloth' (Cloth)" in message and "both have rank 2" in message, message
    assert DynamicsSystem.__name__ in message or "(Collision" in message or "(Drag" in message, message
    # the same stage object, or two equal ones of one name, are one stage: no error
    again = make("Again", Stage("dynamics", 2))
    App(plugins=[*BUILTIN_PLUGINS], entry_points=False).add_system(again())
    lone = App(plugins=[], entry_points=False)
    lone.add_system(again())
    lone.add_system(make("Other", stages.DYNAMICS)())
    assert [type(s).__name__ for s in lone.systems] == ["Again", "Other"]
    # through a scene's plugin, the CLI says it in one line
    (write_scene("", name="cloth_plugin.py").parent / "cloth_plugin.py").write_text(
        "from ecs_anim import Plugin, Stage, System\n"
        "class Cloth(System):\n    stage = Stage('cloth', 2)\n    def process(self, dt):\n        pass\n"
        "class ClothPlugin(Plugin):\n    name = 'cloth'\n    def build(self, app):\n        app.add_system(Cloth())\n")
    path = write_scene("plugins: [cloth_plugin:ClothPlugin]\nentities: []\n")
    result = cli("validate", path, "--trust")
    assert result.returncode == 2 and "Traceback" not in result.stderr, result.stderr
    assert "stages 'dynamics'" in result.stderr and "'cloth' (Cloth) both have rank 2" in result.stderr, result.stderr

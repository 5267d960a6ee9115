"""prewarm: an emitter started before t = 0, so rain and snow fall steadily from the first frame."""

import numpy as np
import pytest

from ecs_anim import App
from ecs_anim.components.particles import Particles
from ecs_anim.systems.particles.prewarm import mean_lifetime
from conftest import ROOT

# (scene, emitter, lowest and highest height that counts as falling: above the ground, and for
# rain below the cloud box the drops are born in)
FALLING = {"rain": ("clouds", 0.1, 6.4), "snow": ("sky", 0.05, np.inf)}


@pytest.mark.parametrize("scene", sorted(FALLING))
def test_the_count_in_the_air_is_steady_from_half_a_second(scene):
    name, low, high = FALLING[scene]
    app = App().load(ROOT / "scenes" / f"{scene}.yaml")
    counts = []
    for t in np.arange(0.5, 6.01, 0.25):
        app.advance_to(t)
        y = app.component(name, Particles).position[:, 1]
        counts.append(int(((y > low) & (y < high)).sum()))
    counts = np.array(counts)
    worst = np.abs(counts - counts.mean()).max() / counts.mean()
    assert counts.mean() > 0.3 * len(y), f"{scene}: most of the pool should be falling, mean {counts.mean():.0f}"
    assert worst < 0.10, f"{scene}: the count in the air strays {worst:.0%} from its mean {counts.mean():.0f}: {counts}"


def _scene(write_scene, prewarm, count=4000, age="[0.9, 1.3]"):
    return write_scene(f"""
        seed: 4
        entities:
          - name: e
            emitter: {{count: {count}, age: {age}, speed: [1, 2], prewarm: {prewarm}}}
          - name: plain
            emitter: {{count: 50, age: {age}}}
    """)


def test_without_prewarm_the_pool_is_born_together_and_stays_in_step(write_scene):
    """The problem prewarm solves: all ages equal at t = 0, most deaths in the same few steps."""
    app = App().load(_scene(write_scene, 0))
    assert np.all(app.component("e", Particles).age == 0)
    app.advance_to(0.89)
    assert np.all(app.component("e", Particles).age == np.float32(0.89)), "none dies before age_min = 0.9"
    app.advance_to(1.3)
    assert np.all(app.component("e", Particles).age < 0.4), "the whole first generation died between 0.9 and 1.3 s"


def test_a_prewarmed_pool_has_ages_spread_over_one_lifetime_at_t0(write_scene):
    app = App().load(_scene(write_scene, 2))
    pool = app.component("e", Particles)
    life = mean_lifetime(0.9, 1.3, 0.01)
    assert np.all(pool.age >= 0) and pool.age.max() <= 1.3
    # a steady emitter's ages are uniform over a lifetime (a narrow one): each tenth holds a tenth
    tenths = np.histogram(pool.age, bins=10, range=(0, life))[0] / pool.count
    assert np.all(np.abs(tenths - 0.1) < 0.025), f"ages at t = 0 are not spread evenly: {tenths.round(3)}"
    assert np.all(pool.birth <= 0) and pool.birth.min() < -1.0, "births happened before t = 0"
    assert np.all(app.component("plain", Particles).age == 0), "an emitter without prewarm is born at t = 0"


def test_prewarm_is_deterministic_across_restarts_and_loads(write_scene):
    path = _scene(write_scene, 1.5)
    app = App().load(path)
    app.advance_to(0.3)
    first = app.component("e", Particles).position.copy()
    app.restart()
    app.advance_to(0.3)
    assert np.array_equal(app.component("e", Particles).position, first)
    other = App().load(path)
    other.advance_to(0.3)
    assert np.array_equal(other.component("e", Particles).position, first)


def test_mean_lifetime_matches_a_simulated_pool(write_scene):
    """The rule's mean lifetime, against the mean age at death of a pool simulated step by step."""
    app = App().load(_scene(write_scene, 0, count=20000, age="[0.2, 0.6]"))
    pool = app.component("e", Particles)
    first = np.ones(pool.count, dtype=bool)  # still in its first life
    deaths = []
    for _ in range(70):  # to t = 0.7: every particle of the first generation has died
        before = pool.age.copy()
        app.step()
        died = (pool.age < before) & first
        deaths.append(before[died] + np.float32(0.01))
        first &= ~died
    ages = np.concatenate(deaths)
    assert len(ages) == pool.count, "every particle of the first generation dies by age_max"
    assert ages.mean() == pytest.approx(mean_lifetime(0.2, 0.6, 0.01), abs=0.002)


def test_a_prewarm_of_too_many_steps_is_a_located_error(write_scene, cli):
    path = write_scene("timestep_ms: 1\nentities:\n  - name: e\n    emitter: {count: 10, prewarm: 500}\n")
    result = cli("validate", path)
    assert result.returncode == 2 and "Traceback" not in result.stderr, result.stderr
    assert "scene.yaml:4:35: entity 'e': emitter.prewarm: 500 s takes 500,000 steps of 1 ms; at most 100,000" in result.stderr, result.stderr


def test_mean_lifetime_summed_in_chunks_is_the_whole_sum():
    """3 million steps of 1 us (three chunks): the chunked sum is the one-array sum written here."""
    age_min, age_max, dt = 0.5, 3.0, 1e-6
    ages = np.arange(1, int(np.ceil(age_max / dt)) + 2) * dt
    whole = np.cumprod(1.0 - np.clip((ages - age_min) / (age_max - age_min), 0.0, 1.0)).sum() * dt + dt
    assert mean_lifetime(age_min, age_max, dt) == pytest.approx(whole, rel=1e-12)
    assert mean_lifetime(age_min, age_max, dt, limit=0.3) == 0.3  # all alive until 0.5 s


def test_a_lifetime_of_years_is_prewarmed_without_an_array_of_its_steps(cli, write_scene):
    """age: [0.9, 5e7] at 10 ms would be a 5e9-step array (37 GB: the fuzzer's find); the spread
    is the prewarm itself, since hardly any particle dies within it."""
    assert mean_lifetime(0.9, 5e7, 0.01, limit=1.5) == 1.5
    scene = write_scene("""
        timestep_ms: 10
        entities:
          - name: e
            emitter: {count: 1000, speed: [1, 2], age: [0.9, 50000000], mass: 1, prewarm: 1.5}
    """)
    done = cli("inspect", str(scene), "--time", "0.5")
    assert done.returncode == 0 and "Traceback" not in done.stderr, done.stderr


def test_validate_checks_a_prewarmed_scene_without_simulating_its_prewarm(write_scene, cli):
    """validate checks the scene: a prewarm only makes state (50M particles prewarmed 2 s were
    minutes of work and 14.8 GB for validate); inspect and render still prewarm."""
    path = write_scene("""
        entities:
          - name: jet
            emitter: {count: 2000, speed: [1, 2], age: [0.5, 1], prewarm: 1}
    """)

    checked = App()
    checked.checking = True
    checked.load(path)
    assert (checked.component("jet", Particles).birth == 0.0).all(), "every particle born at t = 0: no prewarm ran"
    assert App().load(path).component("jet", Particles).birth.min() < -0.4, "a load to simulate prewarms"
    result = cli("validate", path)
    assert result.returncode == 0 and "ok (1 entities" in result.stdout, result.stdout + result.stderr

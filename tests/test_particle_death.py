"""A particle dies exactly when its age reaches age_max: ages are clock time minus birth time."""

import numpy as np
import pytest

from ecs_anim import App
from ecs_anim.components.particles import Particles


@pytest.mark.parametrize("age_max", [0.5, 0.3, 0.7, 1.1, 0.13, 2.35, 0.07])
@pytest.mark.parametrize("timestep_ms", [10, 5, 1])
def test_age_max_kills_on_the_step_the_age_reaches_it(age_max, timestep_ms, write_scene):
    path = write_scene(f"timestep_ms: {timestep_ms}\nentities:\n"
                       f"  - name: e\n    emitter: {{count: 20, age: [{age_max}, {age_max}]}}\n")
    app = App().load(path)
    dt = timestep_ms / 1000
    life = round(age_max / dt)  # whole steps: age_max is a multiple of every timestep here
    pool = app.component("e", Particles)
    for generation in range(3):  # the later generations are born at times like 0.13 s, not 0
        app.step(life - 1)
        assert np.all(pool.age == np.float32((life - 1) * dt)), (
            f"generation {generation}: one step before age_max the age is {pool.age[0]!r}")
        app.step()
        assert np.all(pool.age == 0), f"generation {generation}: at age {age_max} s every particle is replaced"


def test_no_particle_is_ever_seen_at_or_beyond_age_max(write_scene):
    app = App().load(write_scene("entities:\n  - name: e\n    emitter: {count: 2000, age: [0.45, 0.5]}\n"))
    pool = app.component("e", Particles)
    oldest = 0.0
    for _ in range(300):
        app.step()
        oldest = max(oldest, float(pool.age.max()))
    # surviving to 0.49 s has a chance of 0.8 * 0.6 * 0.4 * 0.2 = 3.8 %: dozens of each generation
    assert oldest == pytest.approx(0.49, abs=1e-6), f"the oldest particle seen was {oldest} s (age_max 0.5 s, 10 ms steps)"

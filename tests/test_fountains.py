"""The shipped fountains are steady jets (prewarmed: the share of the pool in the air holds from
t = 1), windy_fountain's drops land, and the docs' first fountain example is a jet."""

from __future__ import annotations

import re

import numpy as np
import pytest
import yaml

from ecs_anim import App
from ecs_anim.components.particles import Particles
from conftest import ROOT

# scene -> (emitter entity, height of a drop resting on the floor: the collider plane, plus the
# sphere radius where drops are drawn as balls)
FOUNTAINS = {"collisions": ("fountain", 0.0), "showcase": ("fountain", 0.0), "windy_fountain": ("fountain", 0.0),
             "fountain_100k": ("fountain", 0.02), "fountain": ("fountain", 0.06)}
TIMES = np.arange(1.0, 4.01, 0.25)


def _shares_in_the_air(app, name, floor):
    shares = []
    for t in TIMES:
        app.advance_to(t)
        y = app.component(name, Particles).position[:, 1]
        shares.append(float((y > floor + 0.05).mean()))
    return np.array(shares)


@pytest.mark.parametrize("scene", sorted(FOUNTAINS))
def test_a_shipped_fountain_is_steady_from_one_second(scene):
    """Over t = 1 to 4 (every 0.25 s) the share of the pool in the air varies by at most a
    factor of 1.6, and never falls below a fifth: a jet, not bursts (collisions swung between 0
    and 99 %, showcase between 1 and 96 % before their prewarm)."""
    name, floor = FOUNTAINS[scene]
    shares = _shares_in_the_air(App().load(ROOT / "scenes" / f"{scene}.yaml"), name, floor)
    assert shares.min() > 0.2, f"{scene}: only {shares.min():.0%} of the pool is in the air at some time: {shares.round(2)}"
    assert shares.max() / shares.min() <= 1.6, f"{scene}: the share in the air swings {shares.round(2)}"


def test_windy_fountains_drops_land():
    """The drops live past their flight: at t = 3 a good share of the pool lies on the floor
    (1.7 % did when they died at the top of their arc), and the ones on the floor are old ones
    (their age is above the time a drop thrown up at 5.5 m/s takes to come down, 2 v / g)."""
    app = App().load(ROOT / "scenes" / "windy_fountain.yaml")
    app.advance_to(3.0)
    pool = app.component("fountain", Particles)
    on_floor = pool.position[:, 1] < 0.05
    assert on_floor.mean() > 0.2, f"only {on_floor.mean():.1%} of the drops are on the floor at t = 3"
    flight = 2 * 5.5 / 9.8
    assert np.median(pool.age[on_floor]) > 0.9 * flight, "drops on the floor have flown their arc first"


def _docs_fountain() -> str:
    """The first YAML block of docs/scene-format.md that has an emitter."""
    text = (ROOT / "docs" / "scene-format.md").read_text(encoding="utf-8")
    return next(block for block in re.findall(r"```yaml\n(.*?)```", text, re.S) if "emitter:" in block)


def test_the_docs_first_fountain_is_a_jet(write_scene):
    """A newcomer copying the docs' first fountain gets a jet: at t = 1 the drops in the air
    stand in a column at least twice as tall as it is wide (a point source spraying every way
    made a puddle as wide as tall), and some drops have already landed."""
    block = _docs_fountain()
    name = next(e["name"] for e in yaml.safe_load(block)["entities"] if "emitter" in e)
    app = App().load(write_scene(block))
    app.advance_to(1.0)
    position = app.component(name, Particles).position
    air = position[position[:, 1] > 0.05]
    height = np.percentile(air[:, 1], 95)
    width = 2 * np.percentile(np.hypot(air[:, 0], air[:, 2]), 95)
    assert height > 2 * width, f"the jet is {height:.2f} m tall and {width:.2f} m wide"
    assert len(air) < len(position), "some drops have landed"

"""The shipped figures stand on the floor and hold together: the skinned feet of mocap,
gltf_character (both figures) and showcase's walker never sink more than 5 mm into the floor
(y = 0) and keep touching it, and each head sits on its torso."""

from __future__ import annotations

import numpy as np
import pytest

from ecs_anim import App
from ecs_anim.components.skin import Skin
from ecs_anim.components.transform import Transform
from conftest import ROOT

# scene -> name prefixes of its figures ("" the BVH figure's parts, "robot/" the glTF robot's)
FIGURES = {"mocap": [""], "gltf_character": ["", "robot/"], "showcase": [""]}
TIMES = np.linspace(0.0, 2.0, 61)  # the clips last 2 s and loop; 30 samples a second


def _parts(app, prefix):
    """name (without the prefix) -> (skin, transform) of one figure's skinned parts."""
    out = {}
    for entity, (skin, transform) in app.query(Skin, Transform):
        name = app.name_of[entity]
        if (name.startswith(prefix) if prefix else "/" not in name):
            out[name[len(prefix):]] = (skin, transform)
    return out


def _world(skin, transform):
    """The skinned vertices in world space (V, 3)."""
    return skin.positions @ transform.world[:3, :3].T + transform.world[:3, 3]


@pytest.mark.parametrize("scene, prefix", [(s, p) for s, ps in FIGURES.items() for p in ps])
def test_feet_stand_on_the_floor_and_heads_on_their_necks(scene, prefix):
    """Every 1/30 s over the loop: the lowest skinned vertex is at most 5 mm below y = 0 (3.8 to
    4 cm before the walk was grounded) and at most 2 cm above it (a stance foot is down at every
    time), and the head's lowest vertex is at most 1 cm above the torso's highest (8 to 11 cm
    of air between them before)."""
    app = App().load(ROOT / "scenes" / f"{scene}.yaml")
    lowest, gaps = [], []
    for t in TIMES:
        app.advance_to(float(t))
        parts = _parts(app, prefix)
        assert {"head", "torso", "left_foot", "right_foot"} <= set(parts), sorted(parts)
        world = {name: _world(*part) for name, part in parts.items()}
        lowest.append(min(w[:, 1].min() for w in world.values()))
        gaps.append(world["head"][:, 1].min() - world["torso"][:, 1].max())
    lowest, gaps = np.array(lowest), np.array(gaps)
    assert lowest.min() >= -0.005, f"a foot sinks {-100 * lowest.min():.1f} cm into the floor at t = {TIMES[lowest.argmin()]:.2f}"
    assert lowest.max() <= 0.02, f"both feet are off the floor at t = {TIMES[lowest.argmax()]:.2f} ({100 * lowest.max():.1f} cm)"
    assert gaps.max() <= 0.01, f"the head floats {100 * gaps.max():.1f} cm above the torso at t = {TIMES[gaps.argmax()]:.2f}"

"""What the shipped scenes show: floors at the grid (y = 0), weather whose emitter box never
shows its edges, and fountain_100k framed so its spiral trail fills the picture."""

from __future__ import annotations

import numpy as np
import pytest

from ecs_anim import App
from ecs_anim.components.mesh import Mesh
from ecs_anim.components.particles import Particles
from ecs_anim.components.transform import Transform
from ecs_anim.systems.render import gfx
from conftest import ROOT, SCENES

SIZE = (640, 360)


def _view_proj(app):
    camera = gfx.Camera.from_setting(app.settings["camera"])
    return camera.projection(SIZE[0] / SIZE[1]) @ camera.view()


def _screen(app, points):
    """Normalised device x, y of world points (N, 3) and whether each is in front of the eye
    and inside the frame."""
    clip = np.c_[points, np.ones(len(points))] @ _view_proj(app).T
    ndc = clip[:, :3] / clip[:, 3:4]
    inside = (clip[:, 3] > 0) & (np.abs(ndc[:, 0]) <= 1) & (np.abs(ndc[:, 1]) <= 1)
    return ndc[:, 0], ndc[:, 1], inside


@pytest.mark.parametrize("path", SCENES, ids=lambda p: p.stem)
def test_a_floor_is_at_the_grid(path):
    """A mesh named floor or ground has its top on the grid (y = 0, drawn there) or at most
    1 cm under it (a plane kept just below the grid so the two do not z-fight). fountain.yaml's
    slab was 1 m under the grid."""
    app = App().load(path)
    app.advance_to(0.0)
    for entity, (mesh, transform) in app.query(Mesh, Transform):
        if app.name_of[entity].split("/")[-1] in ("floor", "ground"):
            top = (mesh.vertices @ transform.world[:3, :3].T + transform.world[:3, 3])[:, 1].max()
            assert -0.0101 <= top <= 1e-6, f"{path.stem}: the {app.name_of[entity]}'s top is at y = {top:.3f}, not at the grid"


@pytest.mark.parametrize("scene, emitter", [("snow", "sky"), ("rain", "clouds")])
def test_weather_fills_the_frame_to_its_edges(scene, emitter):
    """The falling flakes or drops are spread across the whole frame: every tenth of its width
    holds at least half as many as the median tenth (the emitter box's sides showed as walls,
    empty bands at the edges), and up the frame above the horizon they thin out smoothly."""
    app = App().load(ROOT / "scenes" / f"{scene}.yaml")
    app.advance_to(1.0)
    pool = app.component(emitter, Particles)
    x, y, inside = _screen(app, pool.position[pool.position[:, 1] > 0.1].astype(float))
    columns = np.histogram(x[inside], bins=10, range=(-1, 1))[0]
    assert columns.min() >= 0.5 * np.median(columns), f"{scene}: across the frame {columns}"
    horizon = _screen(app, np.array([[0.0, 0.0, -1e4]]))[1][0]
    rows = np.histogram(y[inside & (y > horizon)], bins=10, range=(horizon, 1))[0]
    # up the frame the fall thins them out (fewer are born above a height than below it), but
    # smoothly: no tenth holds under half its neighbour's below, and the top one is not empty
    assert np.all(rows[1:] >= 0.5 * rows[:-1]) and rows[-1] >= 0.1 * np.median(rows), f"{scene}: up the frame {rows}"


def test_fountain_100k_shows_its_spiral_trail():
    """The drops trail behind the circling nozzle: at t = 1 and 3 they cover at least
    30 % of the frame's width (a 110-pixel shell of 640, 17 %, before), their newest and oldest
    fifths in the air lie apart (the trail runs along the nozzle's circle), and the nozzle is in frame."""
    app = App().load(ROOT / "scenes" / "fountain_100k.yaml")
    for t in (1.0, 3.0):
        app.advance_to(t)
        pool = app.component("fountain", Particles)
        air = pool.position[:, 1] > 0.1
        x, y, inside = _screen(app, pool.position.astype(float))  # in the air and landed: the whole trail
        assert inside.mean() > 0.95, "the spray is in the frame"
        width = np.percentile(x[inside], 98) - np.percentile(x[inside], 2)
        assert width > 0.6, f"t = {t}: the spray spans {width / 2:.0%} of the frame's width"
        age = pool.age[air]
        young, old = age < np.percentile(age, 20), age > np.percentile(age, 80)
        apart = np.linalg.norm(pool.position[air][young].mean(axis=0) - pool.position[air][old].mean(axis=0))
        assert apart > 1.0, f"t = {t}: the newest and oldest drops are only {apart:.2f} m apart"
        nozzle = app.component("fountain", Transform).world[:3, 3]
        assert _screen(app, nozzle[None])[2][0], "the nozzle is in the frame"

"""What a host (window or headless renderer) shares with the RENDER stage, as typed resources.

The host inserts a :class:`RenderTarget` (its moderngl context and framebuffer); the view
options (:class:`ViewState`) and the camera (:class:`ecs_anim.systems.render.gfx.Camera`) are resources the
viewer's keys and mouse change and a reload keeps. The render system (a plugin) draws every
registered drawable (``app.register_drawable``) into the target, handing each a :class:`Frame`.
"""

from __future__ import annotations

from dataclasses import dataclass as _dataclass, field as _field
from typing import Any as _Any

import numpy as _np

from ecs_anim.systems.render import gfx as _gfx
from ecs_anim.registries import DRAWABLES as _DRAWABLES


@_dataclass(slots=True)
class RenderTarget:
    """Where the RENDER stage draws: a moderngl context and a framebuffer (None: its screen)."""

    ctx: _Any
    framebuffer: _Any = None


@_dataclass(slots=True)
class ViewState:
    """How the world is drawn; the viewer's V, B and P keys change it.

    mode               : "solid", "wireframe" or "points"
    bones              : draw bones over their skins and colour skins by bone weight
    particle_geometry  : None = each emitter's particle_style; True = geometry (the style's
                         spheres, streaks or geometry; a points style becomes the emitter's
                         ``geometry:`` if it has one, else spheres); False = GL points
    styles_geometry    : whether every emitter's own style draws geometry (kept by the render
                         plugin at each load), so P flips from what is drawn now
    grid               : draw the ground grid
    shadows            : the key light casts shadows (a shadow map; L in the viewer)
    """

    mode: str = "solid"
    bones: bool = False
    particle_geometry: bool | None = None
    styles_geometry: bool = False
    grid: bool = True
    shadows: bool = True

    def cycle_mode(self) -> str:
        modes = _gfx.VIEW_MODES
        self.mode = modes[(modes.index(self.mode) + 1) % len(modes)]
        return self.mode


@_dataclass(slots=True)
class Frame:
    """What a drawable's ``draw(frame, entity, component)`` gets, once per drawn frame.

    app      : the App being drawn
    renderer : the ``ecs_anim.systems.render.gfx.Renderer`` (draw_mesh, draw_points, draw_lines, draw_box, ...)
    view     : the ViewState
    notes    : per-frame notes drawables leave for later ones (the skins' bones, say), by name
    """

    app: _Any
    renderer: _Any
    view: ViewState
    notes: dict = _field(default_factory=dict)


def scene_bounds(app) -> tuple[_np.ndarray, _np.ndarray] | None:
    """World-space box (low, high) around everything drawable, or None for an empty scene."""
    lows, highs = [], []
    for drawable in app.registry(_DRAWABLES).values():
        if drawable.bounds is None:
            continue
        for entity, component in app.query(drawable.component):
            points = drawable.bounds(app, entity, component)
            if len(points):
                lows.append(points.min(0))
                highs.append(points.max(0))
    if not lows:
        return None
    return _np.min(lows, 0), _np.max(highs, 0)


def ensure_camera(app) -> _gfx.Camera:
    """The app's camera: kept if there is one, else the scene's ``camera:``, else one that
    frames the scene as it is now (hosts call this right after loading, at time 0)."""
    camera = app.get_resource(_gfx.Camera)
    if camera is None:
        setting = app.settings.get("camera")
        if setting:
            camera = _gfx.Camera.from_setting(setting)
        else:
            bounds = scene_bounds(app)
            camera = _gfx.Camera.framing(*bounds) if bounds is not None else _gfx.Camera()
        app.insert_resource(camera)
    return camera

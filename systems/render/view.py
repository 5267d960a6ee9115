"""What a host (window or headless renderer) shares with the RENDER stage, as typed resources.

The host inserts a :class:`RenderTarget` (its moderngl context and framebuffer); the view
options (:class:`ViewState`) and the camera (:class:`ecs_anim.systems.render.gfx.Camera`) are resources the
viewer's keys and mouse change and a reload keeps. The render system (a plugin) draws every
registered drawable (an entry of DRAWABLES, ``app.register(DRAWABLES, Component, Drawable(...))``)
into the target, handing each a :class:`Frame`. This module imports no GL: a plugin that draws
its components registers here without loading moderngl.
"""

from __future__ import annotations

from dataclasses import dataclass as _dataclass, field as _field
from typing import Any as _Any

import numpy as _np

from ecs_anim.registries import Registry as _Registry
from ecs_anim.systems.render import gfx as _gfx


@_dataclass(slots=True)
class Drawable:
    """How entities with ``component`` are drawn in the RENDER stage: an entry of DRAWABLES.

    draw   : ``draw(frame, entity, component)`` once per such entity per drawn frame;
             ``frame`` (a Frame) carries the renderer, the view options and the app
    bounds : ``bounds(app, entity, component) -> (k, 3)`` world-space points it covers, so a
             camera framing the scene sees it (None: not framed)
    order  : drawables draw by order, then in registration order; the built-ins: skins 0
             (systems/skinning/draw.py), meshes 1 (render: it skips the meshes skins drew),
             bones 2 (their outlines go over the skins), particles 3 (systems/particles/draw.py)
    reset  : ``reset(app)`` after each (re)build of the world (the view's defaults that
             depend on the scene); None: nothing
    """

    component: type
    draw: _Any
    bounds: _Any = None
    order: int = 0
    reset: _Any = None


DRAWABLES = _Registry("drawables", Drawable, "a drawable for")
"""Component class -> Drawable: ``app.register(DRAWABLES, Flag, Drawable(Flag, draw_flag, flag_bounds))``."""


def drawables(app) -> list[Drawable]:
    """The app's drawables in drawing order (``Drawable.order``, then registration)."""
    return sorted(app.registry(DRAWABLES).values(), key=lambda d: d.order)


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
    for drawable in app.registry(DRAWABLES).values():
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

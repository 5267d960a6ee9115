"""A headless host: an App drawn into an offscreen framebuffer through an EGL context, no
display needed (``ecs-anim render``, the parallel render workers, tests)."""

from __future__ import annotations

import numpy as _np

from ecs_anim.systems.render import gfx as _gfx

DEFAULT_SAMPLES = 4
"""Multisampling of rendered images (edges without staircases)."""


class HeadlessRenderer:
    """An App drawn into an offscreen framebuffer: ``frame(t)`` -> (h, w, 3) uint8 pixels.

    ``view`` is a draw mode ("solid", "wireframe", "points") or "bones" (solid, skins
    coloured by bone weight). The camera is fixed when the scene is loaded, at time 0, so all
    frames of a range (and renders at different times) share it. ``samples``: MSAA (0 = off);
    ``overlay``: play's overlay over each frame; ``shadows``: the key light's shadows.
    """

    def __init__(self, app, size: tuple[int, int] = (960, 540), *, samples: int = DEFAULT_SAMPLES,
                 view: str = "solid", ctx=None, seek=None, overlay: bool = False, shadows: bool = True):
        from ecs_anim.systems.render.view import RenderTarget, ViewState, ensure_camera

        self.app = app
        self.seek = seek or app.advance_to  #: seek(t) puts the app in its state at time t
        self.ctx = ctx or _gfx.create_headless_context()
        self.target = _gfx.Offscreen(self.ctx, size, samples)
        app.insert_resource(RenderTarget(self.ctx, self.target.fbo))
        state = app.init_resource(ViewState)
        state.bones = view == "bones"
        state.mode = "solid" if view == "bones" else view
        state.shadows = shadows
        ensure_camera(app)
        self.overlay = self.controls = None
        if overlay:
            from ecs_anim.systems.render.overlay import Overlay
            from ecs_anim.systems.render.viewer import Controls

            self.controls = Controls(app, out=lambda text: None)
            self.overlay = Overlay(self.ctx, self.target.size)

    def frame(self, time: float | None = None) -> _np.ndarray:
        """The image at ``time`` (seconds; None: now), (h, w, 3) uint8, top row first."""
        if time is not None:
            self.seek(time)
        self.app.render()
        if self.overlay is None:
            return self.target.read()
        resolved = self.target.resolve()  # the overlay is drawn sharp over the resolved scene
        resolved.viewport = (0, 0, *self.target.size)
        self.overlay.draw(resolved, self.controls)
        return self.target.read(resolve=False)

    def release(self) -> None:
        from ecs_anim.systems.render.view import RenderTarget

        self.app.remove_resource(RenderTarget)
        if self.overlay is not None:
            self.overlay.release()
        self.target.release()

"""The on-screen overlay of ``play`` (and of ``render --overlay``), drawn with Dear ImGui.

Dear ImGui comes from imgui-bundle and reaches the GPU through moderngl-window's own imgui
integration (``ModernGLRenderer``), so the overlay draws into any moderngl framebuffer: the
window, or a headless frame. What it shows comes from :class:`ecs_anim.systems.render.viewer.Controls`:

- a status panel (top left): time and frame, timestep, playing/paused, playback speed, view
  mode, particle mode, bones, shadows, frames per second;
- below it, the lines each STATUS_LINES entry gives (an animator's clips and their weights);
- the key map (right) while H has it on;
- a red banner (above the timeline) while the scene file is broken: the first located problem and how many
  others there are;
- the timeline bar along the bottom, from 0 to the end (the scene's duration, or the furthest
  time reached), with the current time. The viewer hit-tests it (``on_timeline``) and turns a
  pixel into a time (``time_at``); ImGui only draws it, so scrubbing works the same whether
  ImGui has the mouse or not.
"""

from __future__ import annotations

from ecs_anim.registries import Registry as _Registry

STATUS_LINES = _Registry("overlay status lines", object, "overlay status lines")
"""name -> ``lines(app) -> list[str]``: text a plugin adds under the status panel (the
animation plugin lists each animator's clips and weights)."""

BAR_HEIGHT = 18
"""Timeline bar height in pixels."""

BAR_MARGIN = 8
"""Pixels between the bar and the window's left, right and bottom edges."""

class Overlay:
    """Dear ImGui over a frame of ``size`` (w, h) pixels, with its own ImGui context."""

    def __init__(self, ctx, size: tuple[int, int]):
        from imgui_bundle import imgui
        from moderngl_window.integrations.imgui_bundle import ModernGLRenderer

        self._imgui = imgui
        self.context = imgui.create_context()
        imgui.set_current_context(self.context)
        io = imgui.get_io()
        io.set_ini_filename("")  # no imgui.ini written into the user's folder
        io.display_size = tuple(size)
        self.size = (int(size[0]), int(size[1]))
        self.renderer = ModernGLRenderer(ctx=ctx, display_size=self.size)
        self.ctx = ctx
        self._first = True
        self._status_bottom = 0.0
        f = imgui.WindowFlags_
        self._flags = (f.no_decoration | f.always_auto_resize | f.no_inputs | f.no_saved_settings
                       | f.no_focus_on_appearing | f.no_nav)

    # ---- timeline geometry (pixels from the top left) -----------------------------------
    def bar_rect(self) -> tuple[float, float, float, float]:
        """(left, top, right, bottom) of the timeline bar, pixels from the top left."""
        w, h = self.size
        return BAR_MARGIN, h - BAR_MARGIN - BAR_HEIGHT, w - BAR_MARGIN, h - BAR_MARGIN

    def on_timeline(self, x: float, y: float) -> bool:
        """Whether pixel (x, y) from the top left is on the bar (a few pixels of slack)."""
        left, top, right, bottom = self.bar_rect()
        return left - 4 <= x <= right + 4 and top - 4 <= y <= bottom + 4

    def time_at(self, x: float, end: float) -> float:
        """Seconds under pixel column ``x`` of a bar from 0 to ``end`` (clamped to the bar)."""
        left, _, right, _ = self.bar_rect()
        return min(max((x - left) / max(right - left, 1.0), 0.0), 1.0) * max(end, 0.0)

    def x_of(self, time: float, end: float) -> float:
        """Pixel column of ``time`` on a bar from 0 to ``end``."""
        left, _, right, _ = self.bar_rect()
        return left + (min(max(time / end, 0.0), 1.0) if end > 0 else 0.0) * (right - left)

    # ---- drawing --------------------------------------------------------------------------
    def draw(self, fbo, controls, fps: float | None = None, dt: float = 1 / 60) -> None:
        """Draw the overlay for ``controls`` (viewer.Controls) over what ``fbo`` holds."""
        imgui = self._imgui
        imgui.set_current_context(self.context)
        w, h = fbo.viewport[2], fbo.viewport[3]
        if (w, h) != self.size:
            self.size = (int(w), int(h))
        io = imgui.get_io()
        io.display_size = self.size
        io.delta_time = max(dt, 1e-4)
        # ImGui sizes an auto-sized panel from the frame before, so a first frame (a headless
        # render) is laid out twice
        for _ in range(2 if self._first else 1):
            imgui.new_frame()
            self._status(controls, fps)
            if controls.show_keys:
                self._keys(controls)
            if controls.reload_error:
                self._banner(controls.reload_error)
            self._timeline(controls)
            imgui.render()
        self._first = False
        fbo.use()
        self.renderer.render(imgui.get_draw_data())
        self.ctx.disable(self._mgl().BLEND)

    @staticmethod
    def _mgl():
        import moderngl

        return moderngl

    def _status(self, controls, fps) -> None:
        imgui = self._imgui
        imgui.set_next_window_pos(imgui.ImVec2(BAR_MARGIN, BAR_MARGIN))
        imgui.set_next_window_bg_alpha(0.55)
        imgui.begin("status", None, self._flags)
        for line in controls.status_lines(fps):
            imgui.text(line)
        for lines in controls.app.registry(STATUS_LINES).values():
            for line in lines(controls.app):
                imgui.text(line)
        self._status_bottom = imgui.get_window_pos().y + imgui.get_window_size().y
        imgui.end()

    def _keys(self, controls) -> None:
        """The key map in two columns of (key, action), right-aligned below the status panel."""
        imgui = self._imgui
        lines = [(label, text.split(" (")[0]) for label, text in controls.key_lines()]
        rows = (len(lines) + 1) // 2
        top = self._status_bottom + BAR_MARGIN  # below the status panel, at the right
        imgui.set_next_window_pos(imgui.ImVec2(self.size[0] - BAR_MARGIN, top), 0, imgui.ImVec2(1.0, 0.0))
        imgui.set_next_window_bg_alpha(0.8)
        imgui.begin("keys", None, self._flags)
        imgui.set_window_font_scale(0.85)
        if imgui.begin_table("keymap", 4):
            for row in range(rows):
                imgui.table_next_row()
                for label, text in (lines[row], *lines[row + rows:row + rows + 1]):  # left, then right column
                    imgui.table_next_column()
                    imgui.text_colored(imgui.ImVec4(1.0, 0.8, 0.3, 1.0), label)
                    imgui.table_next_column()
                    imgui.text(text)
            imgui.end_table()
        imgui.end()

    def _banner(self, text: str) -> None:
        imgui = self._imgui
        above_bar = self.size[1] - 2 * BAR_MARGIN - BAR_HEIGHT
        imgui.set_next_window_pos(imgui.ImVec2(self.size[0] / 2, above_bar), 0, imgui.ImVec2(0.5, 1.0))
        imgui.set_next_window_size_constraints(imgui.ImVec2(0, 0), imgui.ImVec2(self.size[0] - 2 * BAR_MARGIN, 400))
        imgui.push_style_color(imgui.Col_.window_bg, imgui.ImVec4(0.55, 0.08, 0.08, 0.92))
        imgui.begin("reload failed", None, self._flags)
        imgui.push_text_wrap_pos(self.size[0] - 4 * BAR_MARGIN)
        imgui.text_wrapped(text)
        imgui.pop_text_wrap_pos()
        imgui.end()
        imgui.pop_style_color()

    def _timeline(self, controls) -> None:
        imgui = self._imgui
        end = controls.end_time()
        time = controls.app.clock.time
        left, top, right, bottom = self.bar_rect()
        draw = imgui.get_foreground_draw_list()
        col = imgui.IM_COL32
        draw.add_rect_filled(imgui.ImVec2(left, top), imgui.ImVec2(right, bottom), col(30, 32, 38, 210), 3.0)
        x = self.x_of(time, end)
        draw.add_rect_filled(imgui.ImVec2(left, top), imgui.ImVec2(x, bottom), col(70, 110, 170, 220), 3.0)
        if end > 0:  # a tick each second (each 10 s past 60 s)
            tick = 1.0 if end <= 60 else 10.0
            n = int(end / tick)
            for i in range(1, n + 1):
                tx = self.x_of(i * tick, end)
                draw.add_line(imgui.ImVec2(tx, bottom - 5), imgui.ImVec2(tx, bottom), col(160, 160, 170, 200))
        draw.add_line(imgui.ImVec2(x, top - 3), imgui.ImVec2(x, bottom + 3), col(255, 200, 60, 255), 2.0)
        label = f"{time:.2f} / {end:.2f} s"
        size = imgui.calc_text_size(label)
        draw.add_text(imgui.ImVec2(right - size.x - 6, top + (BAR_HEIGHT - size.y) / 2), col(230, 230, 235, 255), label)

    def release(self) -> None:
        imgui = self._imgui
        imgui.set_current_context(self.context)
        self.renderer.shutdown()
        imgui.destroy_context(self.context)

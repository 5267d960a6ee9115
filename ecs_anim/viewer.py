"""``ecs-anim play``: a moderngl-window window with keyboard playback (docs/cli.md).

The key map is a plain dict from key names to actions, and :class:`Controls` applies an
action to an App and its view state, so keyboard behaviour is tested without a window. The
window only translates its key codes to these names, draws a frame with the render system,
and feeds the real elapsed time to ``app.update``, which turns it into whole fixed steps.

Mouse: drag to orbit the camera around its target, scroll to zoom. The scene file is watched:
on save it is reloaded, keeping the camera, the current time and the playback state; a
broken file prints its problems and the window keeps showing the last good scene.
"""

from __future__ import annotations

import json as _json
import os as _os
import sys as _sys
import time as _time
from pathlib import Path as _Path

KEYMAP: dict[str, str] = {
    "space": "toggle_play",
    "right": "step",
    "r": "restart",
    "plus": "timestep_up",
    "minus": "timestep_down",
    "v": "cycle_view",
    "b": "toggle_bones",
    "p": "toggle_particles",
    "s": "screenshot",
    "h": "help",
    "escape": "quit",
}
"""Key name -> action (docs/cli.md, keys). ``plus``/``minus`` also come from the keypad and from =."""

ACTION_HELP: dict[str, str] = {
    "toggle_play": "play / pause",
    "step": "step one timestep (pauses)",
    "restart": "restart from time 0",
    "timestep_up": "next bigger timestep (1, 5, 10, 50, 100, 500, 1000 ms)",
    "timestep_down": "next smaller timestep",
    "cycle_view": "view: solid / wireframe / points",
    "toggle_bones": "bones view: show bones, colour skins by weight",
    "toggle_particles": "particles as points / as geometry",
    "screenshot": "save a screenshot (PNG)",
    "help": "print this key map",
    "quit": "quit",
}

_KEY_LABELS = {"space": "Space", "right": "Right", "plus": "+", "minus": "-", "escape": "Esc"}


def keymap_text() -> str:
    """The key map for people, one key a line."""
    lines = ["keys:"]
    for key, action in KEYMAP.items():
        lines.append(f"  {_KEY_LABELS.get(key, key.upper()):6} {ACTION_HELP[action]}")
    lines.append("  mouse  drag: orbit, scroll: zoom")
    return "\n".join(lines)


class Controls:
    """Applies key actions to an App (clock) and its ViewState (drawing).

    ``screenshot`` and ``quit`` are callables from the window (no-ops without one);
    ``out`` receives text that a key prints (H).
    """

    def __init__(self, app, *, screenshot=None, quit=None, out=print):
        from .view import ViewState

        self.app = app
        self.view = app.init_resource(ViewState)
        self._screenshot = screenshot
        self._quit = quit
        self.out = out

    def press(self, key: str) -> str | None:
        """Handle a key by name; returns the action taken, or None for an unmapped key."""
        action = KEYMAP.get(key)
        if action is not None:
            getattr(self, action)()
        return action

    # ---- clock --------------------------------------------------------------------------
    def toggle_play(self) -> None:
        self.app.toggle_play()

    def step(self) -> None:
        self.app.pause()
        self.app.step()

    def restart(self) -> None:
        self.app.restart()

    def timestep_up(self) -> None:
        self.app.cycle_timestep(+1)

    def timestep_down(self) -> None:
        self.app.cycle_timestep(-1)

    # ---- view ---------------------------------------------------------------------------
    def cycle_view(self) -> None:
        self.view.cycle_mode()

    def toggle_bones(self) -> None:
        self.view.bones = not self.view.bones

    def toggle_particles(self) -> None:
        """Flip between points and geometry, from what is drawn now (each emitter's style)."""
        if self.view.particle_geometry is None:
            self.view.particle_geometry = not self.view.styles_geometry
        else:
            self.view.particle_geometry = not self.view.particle_geometry

    # ---- window -------------------------------------------------------------------------
    def screenshot(self) -> None:
        if self._screenshot is not None:
            self._screenshot()

    def help(self) -> None:
        self.out(keymap_text())

    def quit(self) -> None:
        if self._quit is not None:
            self._quit()

    # ---- display ------------------------------------------------------------------------
    def title(self) -> str:
        """Window title: scene, time, timestep, state and view."""
        c = self.app.clock
        name = self.app.scene.path.name if self.app.scene is not None else "no scene"
        view = self.view.mode + (" + bones" if self.view.bones else "")
        return (f"ecs-anim - {name} - t = {c.time:.3f} s - timestep {c.timestep * 1000:g} ms - "
                f"{'playing' if c.playing else 'paused'} - {view}")

    def state(self) -> dict:
        """What a state file records (``--state-file``)."""
        c = self.app.clock
        return {"time": c.time, "steps": c.steps, "timestep_ms": c.timestep * 1000, "playing": c.playing,
                "view": self.view.mode, "bones": self.view.bones, "particle_geometry": self.view.particle_geometry,
                "title": self.title()}


def reload_scene(app, path, out=None) -> bool:
    """Reload ``path`` into ``app`` keeping the camera, time, playback state and a timestep
    the user changed with +/-; on a bad file print its problems and keep the old scene."""
    from .app import PluginError
    from .errors import SceneError
    from .schedule import ScheduleError

    out = out or (lambda text: print(text, file=_sys.stderr, flush=True))
    clock = app.clock
    time, playing = clock.time, clock.playing
    old_scene_ms = app.scene.timestep_ms if app.scene is not None else None
    user_ms = clock.timestep * 1000
    try:
        app.load(path)
    except SceneError as exc:
        out("\n".join(str(p) for p in exc.problems) + f"\nreload failed ({len(exc.problems)} problem(s)); still showing the last good scene")
        return False
    except (PluginError, ScheduleError) as exc:
        out(f"{path}: {exc}\nreload failed; still showing the last good scene")
        return False
    if old_scene_ms is not None and abs(user_ms - old_scene_ms) > 1e-9:
        app.set_timestep(user_ms)
    app.advance_to(time)
    clock.playing = playing
    out(f"reloaded {path} at t = {clock.time:.3f} s")
    return True


# ---- the window --------------------------------------------------------------------------
def _key_names(keys) -> dict:
    """Window key code -> our key name, for moderngl-window's key class of the backend."""
    wanted = {"SPACE": "space", "RIGHT": "right", "R": "r", "EQUAL": "plus", "MINUS": "minus", "V": "v",
              "B": "b", "P": "p", "S": "s", "H": "h", "ESCAPE": "escape"}
    names = {}
    for attr, name in wanted.items():
        code = getattr(keys, attr, None)
        if code is not None and code != "undefined":
            names[code] = name
    try:  # pyglet also reports the shifted symbol and the keypad keys
        from pyglet.window import key as _pk

        names.setdefault(_pk.PLUS, "plus")
        names.setdefault(_pk.NUM_ADD, "plus")
        names.setdefault(_pk.NUM_SUBTRACT, "minus")
    except Exception:  # noqa: BLE001 - another backend
        pass
    return names


def _parse_size(text) -> tuple[int, int]:
    from .offscreen import parse_size

    return parse_size(text)


class Viewer:
    """The play window: one App, one moderngl-window window, the loop."""

    def __init__(self, app, scene_path, size=(960, 540), *, reload: bool = True, state_file=None):
        import moderngl_window

        self.app = app
        self.path = _Path(scene_path)
        self.reload = reload
        self.state_file = state_file
        window_cls = moderngl_window.get_local_window_cls("pyglet")
        window = None
        for samples in (4, 0):  # multisampling if the display has it
            try:
                window = window_cls(title="ecs-anim", size=size, resizable=True, vsync=True, gl_version=(3, 3),
                                    samples=samples, aspect_ratio=None)
                break
            except Exception:  # noqa: BLE001 - try without multisampling
                if samples == 0:
                    raise
        moderngl_window.activate_context(window=window)
        window.exit_key = None  # Esc goes through the key map, so the state file is written
        self.window = window
        self.names = _key_names(window.keys)
        self.controls = Controls(app, screenshot=self.screenshot, quit=window.close)
        window.key_event_func = self._on_key
        window.mouse_drag_event_func = self._on_drag
        window.mouse_scroll_event_func = self._on_scroll
        from .view import RenderTarget, ensure_camera

        app.insert_resource(RenderTarget(window.ctx, window.fbo))
        ensure_camera(app)
        self._mtime = self._scene_mtime()
        self._want_screenshot = False

    def _scene_mtime(self):
        try:
            return _os.stat(self.path).st_mtime_ns
        except OSError:
            return None

    def _on_key(self, key, action, modifiers) -> None:
        if action != self.window.keys.ACTION_PRESS:
            return
        name = self.names.get(key)
        if name is not None:
            self.controls.press(name)

    def _on_drag(self, x, y, dx, dy) -> None:
        from .view import ensure_camera

        ensure_camera(self.app).orbit(-0.4 * dx, 0.4 * dy)

    def _on_scroll(self, x_offset, y_offset) -> None:
        from .view import ensure_camera

        ensure_camera(self.app).zoom(0.9 ** y_offset)

    def screenshot(self) -> None:
        """Ask for a screenshot of the next drawn frame (taken before the buffers swap)."""
        self._want_screenshot = True

    def _save_screenshot(self) -> None:
        from . import gfx

        w, h = self.window.buffer_size
        data = self.window.fbo.read(viewport=(0, 0, w, h), components=3, alignment=1)
        import numpy as np

        pixels = np.frombuffer(data, dtype=np.uint8).reshape(h, w, 3)[::-1]
        name = f"{self.path.stem}_t{self.app.clock.time:.3f}.png"
        gfx.save_png(np.ascontiguousarray(pixels), name)
        print(f"saved {name}", flush=True)

    def run(self) -> None:
        window, app = self.window, self.app
        print(f"playing {self.path} (H prints the keys)", flush=True)
        last = _time.perf_counter()
        last_check = last
        title = None
        while not window.is_closing:
            now = _time.perf_counter()
            app.update(now - last)
            last = now
            if self.reload and now - last_check > 0.5:
                last_check = now
                mtime = self._scene_mtime()
                if mtime is not None and mtime != self._mtime:
                    self._mtime = mtime
                    reload_scene(app, self.path)
            window.use()
            w, h = window.buffer_size
            window.fbo.viewport = (0, 0, w, h)
            app.render()
            if self._want_screenshot:
                self._want_screenshot = False
                self._save_screenshot()
            text = self.controls.title()
            if text != title:
                window.title = title = text
            window.swap_buffers()
        self.write_state()
        window.destroy()

    def write_state(self) -> None:
        """Write ``--state-file`` under a temporary name, moved into place when complete (so a
        hard link to the scene is never written through); OSError if its folder went away."""
        if self.state_file:
            from .output import write_text

            try:
                write_text(self.state_file, _json.dumps(self.controls.state(), indent=1))
            except OSError as exc:
                raise StateFileError(f"play: cannot write --state-file {self.state_file!r}: {exc.strerror or exc}") from exc


class StateFileError(Exception):
    """``--state-file`` could not be written when the window closed; the message says why."""


def play_command(args) -> int:
    """Entry of ``ecs-anim play`` (argparse Namespace: scene, size, state_file, no_reload).
    SceneError from the first load propagates to the CLI."""
    from .app import App

    app = App().load(args.scene)
    if not _os.environ.get("DISPLAY") and not _os.environ.get("WAYLAND_DISPLAY") and _sys.platform.startswith("linux"):
        print("play: no display (DISPLAY is not set); use `ecs-anim render` for headless output, "
              "or run under xvfb-run", file=_sys.stderr)
        return 1
    try:
        viewer = Viewer(app, args.scene, _parse_size(getattr(args, "size", None)),
                        reload=not getattr(args, "no_reload", False), state_file=getattr(args, "state_file", None))
    except Exception as exc:  # noqa: BLE001 - a window that cannot open gets one line, not a traceback
        print(f"play: cannot open a window: {type(exc).__name__}: {exc}", file=_sys.stderr)
        return 1
    try:
        viewer.run()
    except StateFileError as exc:  # its folder was removed or made read-only during play
        print(exc, file=_sys.stderr)
        return 2
    return 0


if __name__ == "__main__":  # python -m ecs_anim.viewer SCENE [--size WxH] [--state-file F]
    import argparse

    parser = argparse.ArgumentParser(prog="python -m ecs_anim.viewer")
    parser.add_argument("scene")
    parser.add_argument("--size", default="960x540")
    parser.add_argument("--state-file")
    parser.add_argument("--no-reload", action="store_true")
    _sys.exit(play_command(parser.parse_args()))

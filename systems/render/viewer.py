"""``ecs-anim play``: a moderngl-window window that plays a scene (docs/cli.md, Keyboard).

The key map is a plain dict from key names to actions, and :class:`Controls` applies an
action to an App, its view state and its camera, so keyboard behaviour is tested without a
window. The window only translates its key codes to these names, draws a frame with the
render system and the overlay (ecs_anim.systems.render.overlay), and feeds the real elapsed time times the
playback speed to ``app.update``, which turns it into whole fixed steps. Going back in time
(Left, Home, the timeline bar) goes through ecs_anim.systems.render.timeline, which gives a fresh run's state.

Mouse: drag to orbit the camera around its target, scroll to zoom, click or drag on the
timeline bar to scrub. The scene file is watched: on save it is reloaded, keeping the camera,
the current time and the playback state; a broken file prints its problems, the overlay shows
the first one in a banner until the file is fixed, and the window keeps the last good scene.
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
    "left": "step_back",
    "home": "go_start",
    "end": "go_end",
    "bracketleft": "slower",
    "bracketright": "faster",
    "r": "restart",
    "plus": "timestep_up",
    "minus": "timestep_down",
    "v": "cycle_view",
    "b": "toggle_bones",
    "p": "toggle_particles",
    "l": "toggle_shadows",
    "f": "frame_all",
    "c": "reset_camera",
    "s": "screenshot",
    "h": "help",
    "escape": "quit",
}
"""Key name -> action (docs/cli.md, Keyboard). Names are physical keys: ``plus`` is the = key
with or without Shift and the keypad's +, ``minus`` the - key and the keypad's -."""

ACTION_HELP: dict[str, str] = {
    "toggle_play": "play / pause",
    "step": "step one timestep (pauses)",
    "step_back": "step back one timestep (pauses)",
    "go_start": "go to time 0",
    "go_end": "go to the end (duration, or the furthest time reached)",
    "slower": "slower playback (down to 0.25x; the timestep stays)",
    "faster": "faster playback (up to 4x; the timestep stays)",
    "restart": "restart from time 0",
    "timestep_up": "next bigger timestep (1, 5, 10, 50, 100, 500, 1000 ms)",
    "timestep_down": "next smaller timestep",
    "cycle_view": "view: solid / wireframe / points",
    "toggle_bones": "bones view: show bones, colour skins by weight",
    "toggle_particles": "particles as points / as geometry",
    "toggle_shadows": "shadows of the key light on / off",
    "frame_all": "frame the whole scene",
    "reset_camera": "back to the scene's camera",
    "screenshot": "save a screenshot (PNG)",
    "help": "show / hide this key map",
    "quit": "quit",
}

MIN_FRAME_SECONDS = 1 / 120
"""The window draws at most 120 frames a second."""

SPEEDS = (0.25, 0.5, 1.0, 2.0, 4.0)
"""Playback speeds of [ and ]: simulated seconds per real second."""

_KEY_LABELS = {"space": "Space", "right": "Right", "left": "Left", "home": "Home", "end": "End",
               "bracketleft": "[", "bracketright": "]", "plus": "+", "minus": "-", "escape": "Esc"}


def key_label(key: str) -> str:
    """How a key name is written for people: ``Space``, ``+``, ``V``."""
    return _KEY_LABELS.get(key, key.upper())


def keymap_lines() -> list[tuple[str, str]]:
    """(key label, what it does) for every key and the mouse."""
    lines = [(key_label(key), ACTION_HELP[action]) for key, action in KEYMAP.items()]
    lines.append(("mouse", "drag: orbit, scroll: zoom, timeline: click or drag to scrub"))
    return lines


def keymap_text() -> str:
    """The key map for people, one key a line."""
    return "\n".join(["keys:"] + [f"  {label:6} {text}" for label, text in keymap_lines()])


def _speed_text(speed: float) -> str:
    return f"{speed:g}x"


class Controls:
    """Applies key actions to an App (clock), its ViewState (drawing) and its camera, and
    holds what only the window has: the playback speed, the timeline and the overlay's state.

    ``screenshot`` and ``quit`` are callables from the window (no-ops without one);
    ``out`` receives text that a key prints (H).

    speed          : simulated seconds per real second, one of SPEEDS
    show_keys      : the overlay shows the key map (H)
    reload_error   : the banner's text while the scene file is broken, else None
    """

    def __init__(self, app, *, screenshot=None, quit=None, out=print, playing: bool = False):
        from ecs_anim.systems.render.timeline import Timeline
        from ecs_anim.systems.render.view import ViewState, ensure_camera

        self.app = app
        self.view = app.init_resource(ViewState)
        self.timeline = Timeline(app)
        self._screenshot = screenshot
        self._quit = quit
        self.out = out
        self.speed = 1.0
        self.show_keys = False
        self.reload_error: str | None = None
        self._home_camera = ensure_camera(app).copy()
        app.clock.playing = playing

    def press(self, key: str) -> str | None:
        """Handle a key by name; returns the action taken, or None for an unmapped key."""
        action = KEYMAP.get(key)
        if action is not None:
            getattr(self, action)()
        return action

    def advance(self, real_seconds: float) -> int:
        """Play mode: ``real_seconds`` of wall time at the playback speed; returns steps taken."""
        taken = self.app.update(real_seconds * self.speed)
        if taken:
            self.timeline.record()
        return taken

    # ---- clock --------------------------------------------------------------------------
    def toggle_play(self) -> None:
        self.app.toggle_play()

    def step(self) -> None:
        self.app.pause()
        self.app.step()
        self.timeline.record()

    def step_back(self) -> None:
        """One timestep back: the state a fresh run reaches one step earlier (pauses)."""
        self.app.pause()
        c = self.app.clock
        self.timeline.seek(max(c.time - c.timestep, 0.0))

    def go_start(self) -> None:
        self.seek(0.0)

    def go_end(self) -> None:
        self.seek(self.end_time())

    def seek(self, time: float) -> None:
        """Go to ``time`` seconds (clamped to [0, end]); playback state is kept."""
        self.timeline.seek(min(max(time, 0.0), max(self.end_time(), 0.0)))

    def end_time(self) -> float:
        """Seconds at the timeline bar's end: the scene's duration, else the furthest time reached."""
        c = self.app.clock
        if c.duration is not None:
            return float(c.duration)
        return max(self.timeline.furthest, c.time)

    def slower(self) -> None:
        self.speed = SPEEDS[max(SPEEDS.index(self.speed) - 1, 0)]

    def faster(self) -> None:
        self.speed = SPEEDS[min(SPEEDS.index(self.speed) + 1, len(SPEEDS) - 1)]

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

    def toggle_shadows(self) -> None:
        self.view.shadows = not self.view.shadows

    def toggle_particles(self) -> None:
        """Flip between points and geometry, from what is drawn now (each emitter's style)."""
        self.view.particle_geometry = not self.particles_as_geometry()

    def particles_as_geometry(self) -> bool:
        """Whether particles are drawn as geometry now (P's state, else every emitter's style)."""
        if self.view.particle_geometry is not None:
            return self.view.particle_geometry
        return self.view.styles_geometry

    # ---- camera -------------------------------------------------------------------------
    def frame_all(self) -> None:
        """Frame everything drawn now, looking from the same direction (Blender's View All)."""
        from ecs_anim.systems.render.view import ensure_camera, scene_bounds

        bounds = scene_bounds(self.app)
        if bounds is not None:
            ensure_camera(self.app).frame(*bounds)

    def reset_camera(self) -> None:
        """Back to the scene's ``camera:`` (or the framing the window opened with)."""
        from ecs_anim.systems.render import gfx

        setting = self.app.settings.get("camera")
        self.app.insert_resource(gfx.Camera.from_setting(setting) if setting else self._home_camera.copy())

    # ---- window -------------------------------------------------------------------------
    def screenshot(self) -> None:
        if self._screenshot is not None:
            self._screenshot()

    def help(self) -> None:
        """Show or hide the key map in the overlay (and print it once to the terminal)."""
        self.show_keys = not self.show_keys
        if self.show_keys:
            self.out(keymap_text())

    def quit(self) -> None:
        if self._quit is not None:
            self._quit()

    # ---- display ------------------------------------------------------------------------
    @staticmethod
    def key_lines() -> list[tuple[str, str]]:
        """(key, what it does) for the overlay's key map."""
        return keymap_lines()

    def particle_mode(self) -> str:
        return "geometry" if self.particles_as_geometry() and self.view.mode != "points" else "points"

    def title(self) -> str:
        """Window title: scene, time, timestep, state, speed and view."""
        c = self.app.clock
        name = self.app.scene.path.name if self.app.scene is not None else "no scene"
        view = self.view.mode + (" + bones" if self.view.bones else "")
        return (f"ecs-anim - {name} - t = {c.time:.3f} s - timestep {c.timestep * 1000:g} ms - "
                f"{'playing' if c.playing else 'paused'} - speed {_speed_text(self.speed)} - {view}")

    def status_lines(self, fps: float | None = None) -> list[str]:
        """The overlay's text: time and frame, timestep, play state and speed, view, fps."""
        c = self.app.clock
        lines = [f"t = {c.time:.3f} s   frame {c.steps}",
                 f"timestep {c.timestep * 1000:g} ms   {'playing' if c.playing else 'paused'}   "
                 f"speed {_speed_text(self.speed)}",
                 f"view {self.view.mode}   particles {self.particle_mode()}   bones {'on' if self.view.bones else 'off'}"
                 f"   shadows {'on' if self.view.shadows else 'off'}"]
        if fps is not None:
            lines.append(f"{fps:.0f} fps   H: keys")
        return lines

    def state(self) -> dict:
        """What a state file records (``--state-file``); ``digest`` is timeline.world_digest."""
        from ecs_anim.systems.render.timeline import world_digest

        c = self.app.clock
        return {"time": c.time, "steps": c.steps, "timestep_ms": c.timestep * 1000, "playing": c.playing,
                "speed": self.speed, "view": self.view.mode, "bones": self.view.bones,
                "particle_geometry": self.view.particle_geometry, "shadows": self.view.shadows,
                "show_keys": self.show_keys, "reload_error": self.reload_error, "title": self.title(),
                "digest": world_digest(self.app)}


class ReloadFailure:
    """Why a reload failed (false in a boolean test): the first located message and how many
    others there are, for the terminal and the overlay's banner."""

    def __init__(self, first: str, others: int = 0):
        self.first = first
        self.others = others

    def __bool__(self) -> bool:
        return False

    def banner(self) -> str:
        more = f" (and {self.others} more problem{'s' if self.others > 1 else ''})" if self.others else ""
        return f"reload failed: {self.first}{more}; still showing the last good scene"


def reload_scene(app, path, out=None) -> "bool | ReloadFailure":
    """Reload ``path`` into ``app`` keeping the camera, time, playback state and a timestep
    the user changed with +/-. Returns True, or on a bad file prints its problems, keeps the
    old scene and returns a ReloadFailure."""
    from ecs_anim.app import PluginError
    from ecs_anim.errors import SceneError
    from ecs_anim.schedule import ScheduleError

    out = out or (lambda text: print(text, file=_sys.stderr, flush=True))
    clock = app.clock
    time, playing = clock.time, clock.playing
    old_scene_ms = app.scene.timestep_ms if app.scene is not None else None
    user_ms = clock.timestep * 1000
    try:
        app.load(path)
    except SceneError as exc:
        out("\n".join(str(p) for p in exc.problems) + f"\nreload failed ({len(exc.problems)} problem(s)); still showing the last good scene")
        return ReloadFailure(str(exc.problems[0]) if exc.problems else str(exc), max(len(exc.problems) - 1, 0))
    except (PluginError, ScheduleError) as exc:
        out(f"{path}: {exc}\nreload failed; still showing the last good scene")
        return ReloadFailure(f"{path}: {exc}")
    if old_scene_ms is not None and abs(user_ms - old_scene_ms) > 1e-9:
        app.set_timestep(user_ms)
    app.advance_to(time)
    clock.playing = playing
    out(f"reloaded {path} at t = {clock.time:.3f} s")
    return True


# ---- the window --------------------------------------------------------------------------
_PHYSICAL_KEYS = {
    "SPACE": "space", "RIGHT": "right", "LEFT": "left", "HOME": "home", "END": "end",
    "NUM_RIGHT": "right", "NUM_LEFT": "left", "NUM_HOME": "home", "NUM_END": "end",
    "BRACKETLEFT": "bracketleft", "BRACKETRIGHT": "bracketright",
    "EQUAL": "plus", "PLUS": "plus", "NUM_ADD": "plus",
    "MINUS": "minus", "UNDERSCORE": "minus", "NUM_SUBTRACT": "minus", "ESCAPE": "escape",
}
"""pyglet key constant -> our key name; letters are added from KEYMAP."""


def key_names() -> dict[int, str]:
    """pyglet key symbol -> our key name, for every key of KEYMAP (and its keypad twin)."""
    from pyglet.window import key as _key

    wanted = dict(_PHYSICAL_KEYS)
    wanted.update({name.upper(): name for name in KEYMAP if len(name) == 1})
    return {getattr(_key, attr): name for attr, name in wanted.items() if hasattr(_key, attr)}


def report_key_codes(pyglet_window) -> bool:
    """Make an X11 pyglet window report every key by its key code (the key's unshifted
    symbol), so Shift+= arrives as = on press and on release alike. Without this pyglet
    reports the press as + and, when Shift is let go first, the release as =, and its
    auto-repeat filter then drops every later + as a key still held. Returns whether it
    applied (False on other window systems, where symbols are used as they come)."""
    try:
        from ctypes import byref

        from pyglet.libs.x11 import xlib
    except Exception:  # noqa: BLE001 - not X11
        return False
    original = getattr(pyglet_window, "_event_text_symbol", None)
    if original is None:
        return False

    def by_key_code(ev):
        text, symbol = original(ev)
        if symbol and ev.xkey.keycode:
            base = xlib.XLookupKeysym(byref(ev.xkey), 0)  # column 0: the key without modifiers
            if base:
                symbol = base
        return text, symbol

    pyglet_window._event_text_symbol = by_key_code
    return True


def _parse_size(text) -> tuple[int, int]:
    """``"WxH"`` (checked by the CLI) -> (w, h); None -> 960x540."""
    if text is None:
        return 960, 540
    w, _, h = str(text).lower().partition("x")
    return int(w), int(h)


class Viewer:
    """The play window: one App, one moderngl-window window, the loop.

    The scene is drawn into an offscreen framebuffer of ``samples`` (MSAA, 0 = off) the
    window's size, resolved and copied to the window; screenshots read that resolved image
    (the scene without the overlay), and the overlay is drawn on top in the window.
    """

    def __init__(self, app, scene_path, size=(960, 540), *, reload: bool = True, state_file=None,
                 paused: bool = False, samples: int = 4, shadows: bool = True):
        import moderngl_window

        from ecs_anim.systems.render.overlay import Overlay

        self.app = app
        self.path = _Path(scene_path)
        self.reload = reload
        self.state_file = state_file
        self.samples = samples
        window_cls = moderngl_window.get_local_window_cls("pyglet")
        window = window_cls(title="ecs-anim", size=size, resizable=True, vsync=True, gl_version=(3, 3),
                            samples=0, aspect_ratio=None)
        moderngl_window.activate_context(window=window)
        window.exit_key = None  # Esc goes through the key map, so the state file is written
        self.window = window
        report_key_codes(window._window)
        self.names = key_names()
        self.controls = Controls(app, screenshot=self.screenshot, quit=window.close, playing=not paused)
        self.controls.view.shadows = shadows
        window.key_event_func = self._on_key
        window.mouse_press_event_func = self._on_press
        window.mouse_release_event_func = self._on_release
        window.mouse_drag_event_func = self._on_drag
        window.mouse_scroll_event_func = self._on_scroll
        self.overlay = Overlay(window.ctx, window.buffer_size)
        self._target = None
        self._mtime = self._scene_mtime()
        self._want_screenshot = False
        self._scrubbing = False
        self._frame_time = None
        self.fps = None

    def _scene_mtime(self):
        try:
            return _os.stat(self.path).st_mtime_ns
        except OSError:
            return None

    # ---- input ----------------------------------------------------------------------------
    def _on_key(self, key, action, modifiers) -> None:
        if action != self.window.keys.ACTION_PRESS:
            return
        name = self.names.get(key)
        if name is not None:
            self.controls.press(name)

    def _pixels(self, x, y) -> tuple[float, float]:
        """Window coordinates (from the top left) -> framebuffer pixels."""
        ratio = self.window.pixel_ratio or 1.0
        return x * ratio, y * ratio

    def _on_press(self, x, y, button) -> None:
        px, py = self._pixels(x, y)
        if button == self.window.mouse.left and self.overlay.on_timeline(px, py):
            self._scrubbing = True
            self._scrub(px)

    def _on_release(self, x, y, button) -> None:
        self._scrubbing = False

    def _scrub(self, px: float) -> None:
        self.controls.seek(self.overlay.time_at(px, self.controls.end_time()))

    def _on_drag(self, x, y, dx, dy) -> None:
        from ecs_anim.systems.render.view import ensure_camera

        if self._scrubbing:
            self._scrub(self._pixels(x, y)[0])
        else:
            ensure_camera(self.app).orbit(-0.4 * dx, 0.4 * dy)

    def _on_scroll(self, x_offset, y_offset) -> None:
        from ecs_anim.systems.render.view import ensure_camera

        ensure_camera(self.app).zoom(0.9 ** y_offset)

    # ---- frames ---------------------------------------------------------------------------
    def screenshot(self) -> None:
        """Ask for a screenshot of the next drawn frame (the scene, without the overlay)."""
        self._want_screenshot = True

    def _offscreen(self, size):
        from ecs_anim.systems.render import gfx

        if self._target is None or self._target.size != tuple(size):
            if self._target is not None:
                self._target.release()
            self._target = gfx.Offscreen(self.window.ctx, size, self.samples)
        return self._target

    def draw(self) -> None:
        """One frame: the scene into the multisampled target, resolved onto the window, then
        the overlay."""
        from ecs_anim.systems.render import gfx
        from ecs_anim.systems.render.view import RenderTarget

        window, app = self.window, self.app
        w, h = window.buffer_size
        target = self._offscreen((w, h))
        app.insert_resource(RenderTarget(window.ctx, target.fbo))
        app.render()
        resolved = target.resolve()
        window.ctx.copy_framebuffer(window.fbo, resolved)
        if self._want_screenshot:
            self._want_screenshot = False
            name = f"{self.path.stem}_t{app.clock.time:.3f}.png"
            gfx.save_png(target.read(), name)
            print(f"saved {name}", flush=True)
        window.use()
        window.fbo.viewport = (0, 0, w, h)
        self.overlay.draw(window.fbo, self.controls, fps=self.fps)

    def run(self) -> None:
        window, app = self.window, self.app
        state = "paused" if not app.clock.playing else "playing"
        print(f"playing {self.path} ({state}; H shows the keys)", flush=True)
        last = _time.perf_counter()
        last_check = last
        title = None
        while not window.is_closing:
            now = _time.perf_counter()
            elapsed = now - last
            last = now
            if elapsed > 0:  # the rate of a smoothed frame time (a mean of 1 / dt would be skewed)
                self._frame_time = elapsed if self._frame_time is None else 0.9 * self._frame_time + 0.1 * elapsed
                self.fps = 1 / self._frame_time
            self.controls.advance(elapsed)
            if self.reload and now - last_check > 0.5:
                last_check = now
                self._check_reload()
            self.draw()
            text = self.controls.title()
            if text != title:
                window.title = title = text
            window.swap_buffers()
            spare = MIN_FRAME_SECONDS - (_time.perf_counter() - now)
            if spare > 0:  # without vsync (Xvfb, some drivers) do not spin a core drawing unseen frames
                _time.sleep(spare)
        self.write_state()
        self.overlay.release()
        window.destroy()

    def _check_reload(self) -> None:
        mtime = self._scene_mtime()
        if mtime is not None and mtime != self._mtime:
            self._mtime = mtime
            result = reload_scene(self.app, self.path)
            self.controls.reload_error = None if result else result.banner()

    def write_state(self) -> None:
        """Write ``--state-file`` under a temporary name, moved into place when complete (so a
        hard link to the scene is never written through); OSError if its folder went away."""
        if self.state_file:
            from ecs_anim.output import write_text

            try:
                write_text(self.state_file, _json.dumps(self.controls.state(), indent=1))
            except OSError as exc:
                raise StateFileError(f"play: cannot write --state-file {self.state_file!r}: {exc.strerror or exc}") from exc


class StateFileError(Exception):
    """``--state-file`` could not be written when the window closed; the message says why."""


def play_command(args) -> int:
    """Entry of ``ecs-anim play`` (argparse Namespace: scene, size, state_file, no_reload,
    paused, samples, no_shadows). SceneError from the first load propagates to the CLI."""
    from ecs_anim.app import App

    from ecs_anim.memory import Drawing

    app = App()
    app.insert_resource(Drawing("play"))  # the memory estimate counts drawing
    app.load(args.scene)
    if not _os.environ.get("DISPLAY") and not _os.environ.get("WAYLAND_DISPLAY") and _sys.platform.startswith("linux"):
        print("play: no display (DISPLAY is not set); use `ecs-anim render` for headless output, "
              "or run under xvfb-run", file=_sys.stderr)
        return 1
    try:
        viewer = Viewer(app, args.scene, _parse_size(getattr(args, "size", None)),
                        reload=not getattr(args, "no_reload", False), state_file=getattr(args, "state_file", None),
                        paused=getattr(args, "paused", False), samples=getattr(args, "samples", 4),
                        shadows=not getattr(args, "no_shadows", False))
    except Exception as exc:  # noqa: BLE001 - a window that cannot open gets one line, not a traceback
        print(f"play: cannot open a window: {type(exc).__name__}: {exc}", file=_sys.stderr)
        return 1
    try:
        viewer.run()
    except StateFileError as exc:  # its folder was removed or made read-only during play
        print(exc, file=_sys.stderr)
        return 2
    return 0

"""Baked caches (ecs-anim bake): what they store against inspect's state, frames drawn from them
byte-identical to simulated ones on every shipped scene, a changed scene refused, an
interrupted bake resumed to the same bytes."""

from __future__ import annotations

import json

import numpy as np
import pytest

from conftest import SCENES
from ecs_anim import App, inspect
from ecs_anim.systems.render import gfx
from ecs_anim.systems.render.offscreen import HeadlessRenderer, frame_times
from ecs_anim.systems.core import stages

zarr = pytest.importorskip("zarr", reason="caches need zarr: pip install -e '.[bake]'")
from ecs_anim.systems.bake.cache import Cache, CacheError, apply, bake  # noqa: E402
from ecs_anim.systems.bake.channels import BAKE_CHANNELS, BakeChannel  # noqa: E402
from ecs_anim.systems.export.command import EXPORTERS, Exporter  # noqa: E402

SIZE = (96, 64)


def scene(stem: str):
    return next(p for p in SCENES if p.stem == stem)


def arrays(path) -> dict:
    """Every array of a store by its path, as (dtype, shape, bytes), and the root attributes."""
    root = zarr.open_group(str(path), mode="r")
    out = {"attrs": dict(root.attrs)}
    for name, array in root.arrays():
        out[name] = (array.dtype.str, array.shape, array[...].tobytes())
    for name, group in root.groups():
        for sub, member in group.groups():
            for field, array in member.arrays():
                out[f"{name}/{sub}/{field}"] = (array.dtype.str, array.shape, array[...].tobytes())
    return out


def test_the_cache_holds_what_inspect_shows_at_each_frame(tmp_path):
    path = scene("showcase")
    times = frame_times(0.0, 0.5, 4)
    bake(App().load(path), tmp_path / "c.zarr", times, 4)
    cache = Cache(tmp_path / "c.zarr")
    assert cache.attrs["frames"] == 3 and cache.attrs["complete"]
    assert cache.attrs["timestep"] == pytest.approx(0.01) and cache.attrs["fps"] == 4
    app = App().load(path)
    for i, t in enumerate(times):
        app.advance_to(t)
        expected = inspect.state(app)["entities"]
        frame = cache.frame(cache.index(t))
        assert frame.time == pytest.approx(t)
        for k, name in enumerate(cache.entities):
            np.testing.assert_array_equal(frame.world[k], expected[name]["world"], err_msg=f"{name} world at {t}")
            if "particles" in expected[name]:
                for field in ("position", "velocity", "color", "age"):
                    np.testing.assert_array_equal(frame.particles[name][field], expected[name]["particles"][field])
            if "skin" in expected[name]:
                for field in ("positions", "normals"):
                    np.testing.assert_array_equal(frame.skins[name][field], expected[name]["skin"][field])
    assert set(cache.groups["particles"]) == {"fountain", "sparks"}
    assert len(cache.groups["skins"]) == 8
    # one frame per chunk along time, compressed
    world = cache.root["world"]
    assert world.chunks[0] == 1 and world.compressors


EVERY_RUN = {"showcase", "gltf_character"}
"""Scenes whose cached frames the default run compares (every feature between them); the other
shipped scenes run with ``-m slow``."""


@pytest.mark.gl
@pytest.mark.parametrize("path", [pytest.param(p, id=p.stem, marks=() if p.stem in EVERY_RUN else pytest.mark.slow)
                                  for p in SCENES])
def test_frames_from_a_cache_are_the_simulated_frames(ctx, tmp_path, path):
    times = frame_times(0.5, 0.6, 10)  # two frames: snow's 30k instanced flakes take a second each
    bake(App().load(path), tmp_path / "c.zarr", times, 10)
    simulated = HeadlessRenderer(App().load(path), SIZE, ctx=ctx)
    from_cache_app = App().load(path)
    cache = Cache(tmp_path / "c.zarr")
    cache.check(from_cache_app)
    from_cache = HeadlessRenderer(from_cache_app, SIZE, ctx=ctx,
                                  seek=lambda t: apply(from_cache_app, cache.frame(cache.index(t))))
    for t in times:
        expected = simulated.frame(float(t))
        assert (expected != expected[0, 0]).any(), "the frame is empty: nothing to compare"
        got = from_cache.frame(float(t))
        assert got.tobytes() == expected.tobytes(), f"{path.stem} at t = {t:g}: the cached frame differs"
    simulated.release()
    from_cache.release()


def test_a_changed_scene_is_refused_with_both_hashes(tmp_path, cli):
    text = scene("bounce").read_text()
    path = tmp_path / "bounce.yaml"
    path.write_text(text)
    assert cli("bake", path, "--end", "0.2", "-o", tmp_path / "c.zarr").returncode == 0
    old = Cache(tmp_path / "c.zarr").attrs["scene_hash"]
    path.write_text(text.replace("seed:", "# edited\nseed:") if "seed:" in text else text + "\n# edited\n")
    import hashlib

    new = hashlib.sha256(path.read_bytes()).hexdigest()
    for args in (["render", path, "--cache", tmp_path / "c.zarr", "--time", "0.1", "-o", tmp_path / "f.png"],
                 ["inspect", path, "--cache", tmp_path / "c.zarr", "--time", "0.1"]):
        result = cli(*args)
        assert result.returncode == 2, result.stderr
        assert old in result.stderr and new in result.stderr, result.stderr
        assert "Traceback" not in result.stderr
    assert not (tmp_path / "f.png").exists()


def test_an_interrupted_bake_resumes_to_the_same_cache(tmp_path):
    path = scene("bat")  # particles and a moving collider: state a restart from 0 would not keep
    times = frame_times(0.0, 0.8, 15)
    bake(App().load(path), tmp_path / "whole.zarr", times, 15)

    def interrupt(i):
        if i == 6:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        bake(App().load(path), tmp_path / "part.zarr", times, 15, progress=interrupt, checkpoint_seconds=0)
    partial = Cache(tmp_path / "part.zarr")
    assert not partial.attrs["complete"] and partial.done == 7
    with pytest.raises(CacheError, match="not baked yet"):
        partial.index(times[8])
    result = bake(App().load(path), tmp_path / "part.zarr", times, 15)  # a new App, as a new process
    assert result.resumed_from == 7
    assert arrays(tmp_path / "part.zarr") == arrays(tmp_path / "whole.zarr")


def test_bake_and_inspect_from_the_command_line(tmp_path, cli):
    path = scene("skin_box")
    result = cli("bake", path, "--end", "0.5", "--fps", "10", "-o", tmp_path / "c.zarr")
    assert result.returncode == 0, result.stderr
    assert "6 frames at 10 fps" in result.stdout
    again = cli("bake", path, "--end", "0.5", "--fps", "10", "-o", tmp_path / "c.zarr")
    assert again.returncode == 0 and "already baked" in again.stdout
    other = cli("bake", path, "--end", "1", "--fps", "10", "-o", tmp_path / "c.zarr")
    assert other.returncode == 2 and "end 0.5 instead of 1.0" in other.stderr and "--force" in other.stderr
    shown = json.loads(cli("inspect", path, "--cache", tmp_path / "c.zarr", "--time", "0.3", "--json").stdout)
    simulated = json.loads(cli("inspect", path, "--time", "0.3", "--json").stdout)
    assert shown["frame"] == 3 and shown["cache"]["fps"] == 10
    for name, fields in shown["entities"].items():
        assert fields["world"] == simulated["entities"][name]["world"]
    assert shown["entities"]["body"]["skin"]["positions"] == simulated["entities"]["body"]["skin"]["positions"]
    missing = cli("inspect", path, "--cache", tmp_path / "c.zarr", "--time", "0.25")
    assert missing.returncode == 2 and "no frame at t = 0.25 s" in missing.stderr and "0 to 0.5 s at 10 fps" in missing.stderr
    (tmp_path / "notes").mkdir()
    refused = cli("bake", path, "--end", "0.5", "-o", tmp_path / "notes")
    assert refused.returncode == 2 and "not an ecs-anim cache" in refused.stderr and (tmp_path / "notes").is_dir()


@pytest.mark.slow
def test_a_bake_stopped_by_sigterm_resumes_from_the_command_line(tmp_path):
    import signal
    import subprocess
    import sys
    import time

    from conftest import ROOT

    path = scene("bat")
    command = [sys.executable, "-m", "ecs_anim.cli", "bake", str(path), "--end", "30", "-o"]
    job = subprocess.Popen([*command, str(tmp_path / "part.zarr")], cwd=ROOT, stderr=subprocess.PIPE, text=True)
    checkpoint = tmp_path / "part.zarr" / "checkpoint.pickle"
    deadline = time.monotonic() + 120
    while not checkpoint.exists() and job.poll() is None and time.monotonic() < deadline:
        time.sleep(0.2)
    assert checkpoint.exists(), "no checkpoint was written"
    job.send_signal(signal.SIGTERM)
    _, err = job.communicate(timeout=60)
    assert job.returncode == 130 and "run the same command again to resume" in err, err
    assert not Cache(tmp_path / "part.zarr").attrs["complete"]
    resumed = subprocess.run([*command, str(tmp_path / "part.zarr")], cwd=ROOT, capture_output=True, text=True)
    assert resumed.returncode == 0 and "resumed at frame" in resumed.stdout, resumed.stderr
    whole = subprocess.run([*command, str(tmp_path / "whole.zarr")], cwd=ROOT, capture_output=True, text=True)
    assert whole.returncode == 0, whole.stderr
    assert arrays(tmp_path / "part.zarr") == arrays(tmp_path / "whole.zarr")


def _meter_plugin():
    """A third-party component with an array, a system that changes it every step, a bake
    channel and an exporter: all through the public API."""
    from dataclasses import dataclass

    from ecs_anim import Plugin, Stage, System
    from ecs_anim.schema import Int, Record

    @dataclass(slots=True)
    class Meter:
        """``count`` readings; reading k grows by k per second."""

        readings: np.ndarray
        schema = Record({"count": Int(default=4, min=1)})

        @classmethod
        def from_yaml(cls, value, ctx):
            return cls(np.zeros(value["count"], np.float32))

    class MeterSystem(System):
        stage = stages.DYNAMICS

        def process(self, dt):
            for _, meter in self.query(Meter):
                meter.readings += np.arange(len(meter.readings), dtype=np.float32) * np.float32(dt)

    def export(app, args):
        app.advance_to(float(args.end))
        with open(args.output, "w", encoding="utf-8") as file:
            file.write(" ".join(f"{x:g}" for x in app.component("gauge", Meter).readings))
        print(f"wrote {args.output}")
        return 0

    class MeterPlugin(Plugin):
        name = "meter"

        def build(self, app):
            app.add_component("meter", Meter)
            app.add_system(MeterSystem())
            app.register(BAKE_CHANNELS, "meters", BakeChannel(Meter, {"readings": 0}, count=lambda m: len(m.readings)))
            app.register(EXPORTERS, ".meter", Exporter(export))

    return Meter, MeterPlugin


METER_SCENE = "entities:\n  - name: gauge\n    meter: {count: 3}\n"


def test_a_plugin_bake_channel_is_stored_put_back_and_inspected(tmp_path):
    from ecs_anim.systems.bake.commands import frame_json
    from ecs_anim.builtins import BUILTIN_PLUGINS

    Meter, MeterPlugin = _meter_plugin()
    (tmp_path / "m.yaml").write_text(METER_SCENE, encoding="utf-8")
    app = App(plugins=[*BUILTIN_PLUGINS, MeterPlugin], entry_points=False).load(tmp_path / "m.yaml")
    bake(app, tmp_path / "m.zarr", frame_times(0.0, 1.0, 2), 2)
    cache = Cache(tmp_path / "m.zarr")
    assert cache.attrs["meters"] == ["gauge"]
    # reading k after t seconds is k t (100 steps of 10 ms, float32 sums)
    np.testing.assert_allclose(cache.frame(2).channels["meters"]["gauge"]["readings"], [0, 1, 2], rtol=1e-5)
    np.testing.assert_allclose(frame_json(cache, 1)["entities"]["gauge"]["meters"]["readings"], [0, 0.5, 1], rtol=1e-5)
    fresh = App(plugins=[*BUILTIN_PLUGINS, MeterPlugin], entry_points=False).load(tmp_path / "m.yaml")
    apply(fresh, cache.frame(1))
    np.testing.assert_array_equal(fresh.component("gauge", Meter).readings, cache.frame(1).channels["meters"]["gauge"]["readings"])


def test_export_uses_the_exporter_a_plugin_registered_for_the_suffix(tmp_path, capsys):
    from argparse import Namespace

    from ecs_anim.builtins import BUILTIN_PLUGINS
    from ecs_anim.systems.export import command as export

    _, MeterPlugin = _meter_plugin()
    (tmp_path / "m.yaml").write_text(METER_SCENE, encoding="utf-8")
    original = App.__init__

    def with_meter(self, plugins=None, **options):  # the plugin as a scene's installed one would be
        original(self, [*BUILTIN_PLUGINS, MeterPlugin], entry_points=False)

    args = Namespace(scene=str(tmp_path / "m.yaml"), output=str(tmp_path / "out.meter"), start=0.0, end=2.0, fps=30.0)
    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(App, "__init__", with_meter)
        assert export.export_command(args) == 0
        assert [float(x) for x in (tmp_path / "out.meter").read_text().split()] == pytest.approx([0, 2, 4], rel=1e-5)
        args.output = str(tmp_path / "out.nope")
        assert export.export_command(args) == 2
    message = capsys.readouterr().err
    assert "unknown suffix '.nope'" in message and ".meter" in message and ".glb" in message and ".usdc" in message

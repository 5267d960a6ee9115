"""glTF export: shipped scenes written out, read back by the independent evaluator and by our own
importer, agreeing with the scene that was exported; the Khronos validator finds no errors."""

from __future__ import annotations

import json
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

from conftest import ROOT
from ecs_anim import App
from ecs_anim.cli import main
from ecs_anim.components.skin import Skin
from ecs_anim.components.transform import Transform
from ecs_anim.systems.gltf.export import export_gltf, hermite_keys
from ecs_anim.components.variation import KeyframeBezierSpline
from gltf_reference import Evaluator

SCENES = ROOT / "scenes"
VALIDATOR = ROOT / ".ci" / "node" / "node_modules" / "gltf-validator"


def _export(tmp_path, name, fps=30.0, suffix=".glb"):
    app = App().load(SCENES / f"{name}.yaml")
    out = tmp_path / f"{name}{suffix}"
    report = export_gltf(app, out, fps)
    return App().load(SCENES / f"{name}.yaml"), out, report


def _reimport(tmp_path, out):
    (tmp_path / "back.yaml").write_text(f"entities:\n  - name: back\n    gltf: {{file: {out.name}}}\n")
    return App().load(tmp_path / "back.yaml")


def _worlds(app, names):
    return np.array([app.component(n, Transform).world for n in names])


def _skinned_world(app, name):
    world = app.component(name, Transform).world
    return app.component(name, Skin).positions @ world[:3, :3].T + world[:3, 3]


def test_bezier_segments_become_the_same_hermite_curve():
    times = np.array([0.0, 0.7, 2.0])
    points = np.array([[0, 0, 0], [1, 2, 0], [2, -1, 1], [3, 0, 0], [3, 0, 0], [2, 5, 1], [4, 4, 4], [5, 1, 0]], float)
    spline = KeyframeBezierSpline(times, points)
    keys = hermite_keys(spline)
    for t in np.linspace(0.0, 2.5, 41):  # the glTF formula, written out, against the Bezier
        k = min(int(np.searchsorted(times, t, side="right")) - 1, 1)
        td = times[k + 1] - times[k]
        s = np.clip((t - times[k]) / td, 0, 1)
        h = (2 * s**3 - 3 * s**2 + 1, s**3 - 2 * s**2 + s, -2 * s**3 + 3 * s**2, s**3 - s**2)
        value = h[0] * keys[k, 1] + h[1] * td * keys[k, 2] + h[2] * keys[k + 1, 1] + h[3] * td * keys[k + 1, 0]
        np.testing.assert_allclose(value, spline.evaluate(t), atol=1e-12, err_msg=f"t = {t}")


@pytest.mark.parametrize("name", ["robot_arm", "skin_box", "mocap"])
def test_round_trip_agrees_at_samples_and_within_the_sampling_bound_between(tmp_path, name):
    """Step by step over the whole animation: at the exported samples, world matrices and skinned
    vertices agree to 1e-5 (float32 in the file); between samples a sampled rotation is slerped,
    within docs/rendering.md's bound, and the worst error falls about 4x when the rate doubles
    (the h^2 error of sampling, nothing else). The independent evaluator agrees with our import."""
    errors = {}
    for fps in (30.0, 60.0):
        original, out, report = _export(tmp_path, name, fps)
        back = _reimport(tmp_path, out)
        ref = Evaluator(out)
        names = sorted(original.names)
        node_names = [n["name"] for n in ref.doc["nodes"]]
        ours = ["back/" + n.replace("/", "_") for n in names]
        # glTF skins blend linearly: a dual-quaternion skin (skin_box's right box) is exported
        # with its weights but plays as linear blend, so only linear skins must round-trip
        skins = [n for n in names if original.try_component(original.entity(n), Skin) is not None
                 and original.component(n, Skin).method == "linear"]
        samplers = ref.doc["animations"][0]["samplers"]
        keys = {round(float(t), 9) for s in samplers for t in ref.read(s["input"])[:, 0]}
        worst, end = 0.0, max(keys)
        for step in range(int(round(end / original.clock.timestep)) + 1):
            t = original.clock.time
            error = max(np.abs(_worlds(back, ours) - _worlds(original, names)).max(),
                        max((np.abs(_skinned_world(back, "back/" + s.replace("/", "_")) - _skinned_world(original, s)).max()
                             for s in skins), default=0.0))
            if round(t, 9) in keys:
                assert error < 1e-5, f"{name} at the sample t = {t}: off by {error:.2e}"
            if step % 37 == 5:
                independent = np.array([ref.world(node_names.index(n), t) for n in names])
                np.testing.assert_allclose(independent, _worlds(back, ours), atol=1e-5,
                                           err_msg=f"{name} at t = {t}: the evaluator and our import")
            worst = max(worst, error)
            original.step()
            back.step()
        errors[fps] = worst
    assert errors[30.0] < 5e-4, f"{name}: {errors}"
    if errors[30.0] > 1e-5:
        assert errors[60.0] < errors[30.0] / 3, f"{name}: sampling error should fall as h^2: {errors}"


def test_an_imported_animation_exports_exactly(tmp_path):
    """A glTF's own samplers (here all three kinds) are written back as read: the second export
    plays like the first at every time, between keys too."""
    from test_gltf import rigged_strip

    first = rigged_strip(tmp_path / "strip.glb")
    (tmp_path / "scene.yaml").write_text("entities:\n  - name: hero\n    gltf: {file: strip.glb}\n")
    app = App().load(tmp_path / "scene.yaml")
    out = tmp_path / "again.gltf"
    report = export_gltf(app, out, 30.0)
    assert report.sampled == 0 and report.exact == 5, report
    a, b = Evaluator(first), Evaluator(out)
    names = [n["name"] for n in b.doc["nodes"]]
    for t in (0.0, 0.13, 0.77, 1.5, 2.4):
        for i, node in enumerate(a.doc["nodes"]):
            np.testing.assert_allclose(b.world(names.index("hero/" + node["name"]), t), a.world(i, t), atol=1e-5)
        np.testing.assert_allclose(b.skinned(names.index("hero/Body"), t), a.skinned(3, t), atol=1e-5)


@pytest.mark.skipif(shutil.which("node") is None or not VALIDATOR.exists(),
                    reason="the Khronos glTF-Validator needs node and `npm install --prefix .ci/node gltf-validator` "
                           "(.ci/run does it)")
def test_exported_files_pass_the_khronos_validator(tmp_path):
    files = []
    for name in ("robot_arm", "skin_box", "mocap", "gltf_character"):  # mocap: joints shared by 8 skins
        files.append(_export(tmp_path, name, suffix=".glb")[1])
    files.append(_export(tmp_path, "skin_box", suffix=".gltf")[1])
    result = subprocess.run(["node", str(ROOT / "tests" / "validate_gltf.js"), *map(str, files)],
                            capture_output=True, text=True, timeout=120,
                            env={"NODE_PATH": str(VALIDATOR.parent), "PATH": "/usr/bin:/bin:/usr/local/bin"})
    assert result.returncode == 0, result.stderr
    for line in result.stdout.splitlines():
        report = json.loads(line)
        assert report["errors"] == 0, f"{report['file']}: {[m for m in report['messages'] if m.startswith('error')]}"
        # the only warnings: a skinned mesh's own transform, which glTF ignores (documented)
        assert all("NODE_SKINNED_MESH" in m for m in report["messages"] if m.startswith("warning")), report


def test_cli_export_refuses_what_it_cannot_write(tmp_path, capsys):
    scene = SCENES / "skin_box.yaml"
    assert main(["export", str(scene), "-o", str(tmp_path / "x.fbx")]) == 2
    assert "cannot write" in (err := capsys.readouterr().err) and "known formats are .glb, .gltf, .usd, .usda, .usdc" in err
    assert main(["export", str(scene), "-o", str(tmp_path / "missing" / "x.glb")]) == 2
    assert "does not exist" in capsys.readouterr().err
    assert main(["export", str(scene), "-o", str(tmp_path / "x.glb")]) == 0
    out = capsys.readouterr().out
    assert "2 skins" in out and "'body_dq' is dual-quaternion skinned: glTF skins blend linearly" in out, out
    assert [p.name for p in tmp_path.iterdir()] == ["x.glb"], "no temporary file is left beside the output"


def test_continuous_bezier_splines_export_exactly_and_a_jump_is_sampled(tmp_path):
    """Continuous Bezier translation and scale splines (kinks between segments allowed) agree at
    every step, not only at samples; the raw bounce's ball (tests/data/bounce_raw.yaml), whose
    segments jump (each hop starts 0.5 m on from where the last ended), is sampled (glTF has one value per key) and agrees at
    the samples."""
    (tmp_path / "smooth.yaml").write_text("""entities:
  - name: box
    mesh: {primitive: box}
    variation:
      translation: {times: [0, 0.7, 1.9, 3], points: [[0, 0, 0], [1, 2, 0], [2, -1, 1], [3, 0, 0],
                                                     [3, 0, 0], [2, 5, 1], [4, 4, 4], [5, 1, 0],
                                                     [5, 1, 0], [6, -2, 0], [7, 7, 7], [1, 1, 1]]}
      scale: {times: [0.5, 2.5], points: [[1, 1, 1], [2, 1, 1], [2, 3, 1], [0.5, 0.5, 2]]}
""")
    original = App().load(tmp_path / "smooth.yaml")
    report = export_gltf(original, tmp_path / "smooth.glb", 30.0)
    assert report.exact == 2 and report.sampled == 0, report
    back = _reimport(tmp_path, tmp_path / "smooth.glb")
    original = App().load(tmp_path / "smooth.yaml")
    for _ in range(320):
        np.testing.assert_allclose(back.component("back/box", Transform).world,
                                   original.component("box", Transform).world, atol=1e-5, err_msg=f"t = {original.clock.time}")
        original.step()
        back.step()
    raw = ROOT / "tests" / "data" / "bounce_raw.yaml"  # bounce.yaml as first written: its hops jump
    original, out = App().load(raw), tmp_path / "bounce_raw.glb"
    report = export_gltf(original, out, 30.0)
    assert report.exact == 0 and report.sampled == 1, report
    original = App().load(raw)
    ref = Evaluator(out)
    names = [n["name"] for n in ref.doc["nodes"]]
    for t in (0.0, 0.5, 0.9, 1.0, 1.5, 2.0, 3.0, 4.0, 5.0):  # on the 30 fps grid and the keys
        original.advance_to(t)
        np.testing.assert_allclose(ref.world(names.index("ball"), t)[:3, 3],
                                   original.component("ball", Transform).translation, atol=1e-5, err_msg=f"t = {t}")

"""ecs-anim export -o scene.usdc|.usda: the stage read back with pxr (Usd, UsdGeom) against
inspect --json at several time codes (world matrices, skinned points, particles) to 1e-6, the
frame rate, USD's own validators, and a clear message without usd-core."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

from conftest import ROOT, SCENES
from ecs_anim import App, inspect

pxr = pytest.importorskip("pxr", reason="USD export needs usd-core: pip install -e '.[usd]'")
from pxr import Usd, UsdGeom, UsdValidation  # noqa: E402

FPS = 10
TIMES = (0.0, 0.4, 1.0)


def scene(stem: str):
    return next(p for p in SCENES if p.stem == stem)


def by_entity(stage) -> dict:
    """ecs-anim entity name -> (entity Xform prim, or the Points prim of its particle pool)."""
    xforms, points = {}, {}
    for prim in stage.Traverse():
        name = prim.GetCustomDataByKey("ecs_anim:entity")
        if name is None:
            continue
        (points if prim.IsA(UsdGeom.Points) else xforms)[name] = prim
    return xforms, points


@pytest.mark.parametrize("stem, suffix", [pytest.param("showcase", ".usdc", marks=pytest.mark.slow), ("mocap", ".usda")])
def test_the_stage_matches_inspect_at_several_time_codes(tmp_path, cli, stem, suffix):
    out = tmp_path / f"scene{suffix}"
    result = cli("export", scene(stem), "--end", "1", "--fps", str(FPS), "-o", out)
    assert result.returncode == 0, result.stderr
    stage = Usd.Stage.Open(str(out))
    assert stage.GetTimeCodesPerSecond() == FPS and stage.GetFramesPerSecond() == FPS
    assert (stage.GetStartTimeCode(), stage.GetEndTimeCode()) == (0, FPS)
    assert UsdGeom.GetStageUpAxis(stage) == UsdGeom.Tokens.y
    xforms, points = by_entity(stage)
    app = App().load(scene(stem))
    assert set(xforms) == set(app.names)
    for t in TIMES:
        if t == 1.0:  # once through the command itself, as a user would compare
            expected = json.loads(cli("inspect", scene(stem), "--time", str(t), "--json").stdout)["entities"]
        else:
            app.advance_to(t)
            expected = inspect.state(app)["entities"]
        code = Usd.TimeCode(t * FPS)
        cache = UsdGeom.XformCache(code)
        for name, prim in xforms.items():
            world = np.array(cache.GetLocalToWorldTransform(prim)).T  # USD: row vectors
            np.testing.assert_allclose(world, expected[name]["world"], atol=1e-6, err_msg=f"{name} at t = {t}")
            if "skin" in expected[name]:
                mesh = UsdGeom.Mesh(prim.GetChild(prim.GetName()))
                np.testing.assert_allclose(np.array(mesh.GetPointsAttr().Get(code)), expected[name]["skin"]["positions"],
                                           atol=1e-6, err_msg=f"{name}'s skin at t = {t}")
                np.testing.assert_allclose(np.array(mesh.GetNormalsAttr().Get(code)), expected[name]["skin"]["normals"],
                                           atol=1e-6)
        for name, prim in points.items():
            pool = UsdGeom.Points(prim)
            np.testing.assert_allclose(np.array(pool.GetPointsAttr().Get(code)), expected[name]["particles"]["position"],
                                       atol=1e-6, err_msg=f"{name}'s particles at t = {t}")
            color = UsdGeom.PrimvarsAPI(prim).GetPrimvar("displayColor")
            assert color.GetInterpolation() == UsdGeom.Tokens.vertex
            np.testing.assert_allclose(np.array(color.Get(code)), expected[name]["particles"]["color"], atol=1e-6)
            assert len(pool.GetWidthsAttr().Get()) == 1 and pool.GetWidthsInterpolation() == UsdGeom.Tokens.constant
    if stem == "showcase":
        assert set(points) == {"fountain", "sparks"}
        torso = UsdGeom.Mesh(xforms["torso"].GetChild("torso"))
        assert torso.GetPointsAttr().GetNumTimeSamples() == FPS + 1, "a skin's points are time-sampled"
        assert set(torso.GetFaceVertexCountsAttr().Get()) == {3}
    validators = UsdValidation.ValidationRegistry().GetOrLoadAllValidators()  # USD's own checks
    problems = [e.GetMessage() for e in UsdValidation.ValidationContext(validators).Validate(stage)]
    assert not problems, problems


def test_without_usd_core_the_message_says_what_to_install(tmp_path):
    code = ("import sys; sys.modules['pxr'] = None; from ecs_anim.cli import main; "
            f"sys.exit(main(['export', {str(scene('bounce'))!r}, '--end', '1', '-o', {str(tmp_path / 'b.usdc')!r}]))")
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT, timeout=120)
    assert result.returncode == 1
    assert "usd-core" in result.stderr and "pip install 'ecs-anim[usd]'" in result.stderr
    assert "Traceback" not in result.stderr and not (tmp_path / "b.usdc").exists()


def test_an_unknown_format_is_refused(tmp_path, cli):
    result = cli("export", scene("bounce"), "--end", "1", "-o", tmp_path / "b.fbx")
    assert result.returncode == 2 and "known formats are .glb, .gltf, .usd, .usda, .usdc" in result.stderr

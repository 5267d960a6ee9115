"""``export`` bakes what the animation plugin plays: scenes/characters.yaml written as glTF and
read back by the specification's own evaluator (tests/gltf_reference.py), joint by joint, at
times on the export's sample grid."""

from __future__ import annotations

import numpy as np

from conftest import ROOT
from ecs_anim import App
from ecs_anim.components.transform_table import TransformTable
from gltf_reference import Evaluator

JOINTS = ["hero/robot_Hips", "hero/robot_LeftFoot", "hero/robot_RightFoot", "hero/robot_RightHand",
          "hero/robot_LeftHand", "hero/robot_Head"]


def test_the_blended_solved_pose_is_what_the_exported_file_plays(cli, tmp_path):
    out = tmp_path / "characters.glb"
    result = cli("export", ROOT / "scenes" / "characters.yaml", "-o", out, "--fps", "30")
    assert result.returncode == 0, result.stderr
    gltf = Evaluator(out)
    index = {node.get("name"): i for i, node in enumerate(gltf.doc["nodes"])}
    app = App().load(ROOT / "scenes" / "characters.yaml")
    table = app.resource(TransformTable)
    for t in (0.5, 1.0, 1.5):  # on the 1/30 s grid and on the 10 ms steps
        app.advance_to(t)
        for name in JOINTS:
            ours = table.world[table.row(app.entity(name))]
            np.testing.assert_allclose(gltf.world(index[name], t), ours, atol=2e-5, err_msg=f"{name} at t = {t}")
    # and the feet stay planted in the file too: the ankles never go under their rest height, but
    # for the reader's interpolation between the samples (on the 10 ms steps, not quite k / 30 s)
    ankles = [gltf.world(index[f"hero/robot_{side}Foot"], t)[1, 3] for side in ("Left", "Right")
              for t in np.arange(0, 2.0001, 1 / 30)]
    assert min(ankles) > 0.05 - 1e-3, min(ankles)

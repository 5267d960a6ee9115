"""ecs-anim plot: the curves of a shipped scene drawn in their colours, checked by pixels, and
the command's refusals."""

from __future__ import annotations

import numpy as np
import pytest

from conftest import ROOT
from ecs_anim.cli import main

pytest.importorskip("matplotlib", reason="ecs-anim plot needs matplotlib (the plot extra)")
from PIL import Image  # noqa: E402

from ecs_anim.systems.plot.command import COMPONENT_COLORS  # noqa: E402


def pixels_of(image: np.ndarray, rgb) -> tuple[np.ndarray, np.ndarray]:
    """(rows, columns) of the pixels within 40 of the colour rgb (0..1) in every channel."""
    close = np.all(np.abs(image[..., :3].astype(int) - np.array(rgb) * 255) < 40, axis=-1)
    return np.nonzero(close)


def test_bounce_plot_has_one_curve_per_component_in_its_colour(tmp_path, capsys):
    out = tmp_path / "curves.png"
    assert main(["plot", str(ROOT / "scenes" / "bounce.yaml"), "--entity", "ball", "--time", "1", "-o", str(out)]) == 0
    assert "wrote" in capsys.readouterr().out
    image = np.asarray(Image.open(out).convert("RGB"))
    (x_rows, x_cols), (y_rows, y_cols), (z_rows, z_cols) = (pixels_of(image, c) for c in COMPONENT_COLORS[:3])
    for name, cols in (("x", x_cols), ("y", y_cols), ("z", z_cols)):
        assert len(cols) > 500, f"the {name} curve is missing ({len(cols)} pixels of its colour)"
    assert len(pixels_of(image, COMPONENT_COLORS[3])[0]) < 50, "no w curve: translation has three components"
    left, right = x_cols.min(), x_cols.max()
    assert right - left > 0.7 * image.shape[1], "each curve spans the time axis"
    # z stays 0: its pixels lie on one row (the legend's sample and the key dots aside)
    assert np.mean(np.abs(z_rows - np.median(z_rows)) <= 3) > 0.9, "z is a flat line"
    # y is highest at the first top (t = 1 of [-0.44, 4.44] s shown: 30 % across)
    top = y_cols[y_rows == y_rows.min()].mean()
    assert 0.2 < (top - left) / (right - left) < 0.4, "the ball's first top is at t = 1"
    # x rises from -3 to 3: lower in the image (larger rows) on the left than on the right
    third = (right - left) / 3
    assert x_rows[x_cols < left + third].mean() > x_rows[x_cols > right - third].mean(), "x rises over time"


def test_several_entities_make_one_panel_each(tmp_path, capsys):
    out = tmp_path / "arm.png"
    args = ["plot", str(ROOT / "scenes" / "robot_arm.yaml"), "-o", str(out)]
    assert main(args + ["--entity", "base", "--entity", "forearm"]) == 0
    assert "2 curves" in capsys.readouterr().out
    image = np.asarray(Image.open(out).convert("RGB"))
    w_rows = pixels_of(image, COMPONENT_COLORS[3])[0]
    assert len(w_rows) > 300 and w_rows.max() < image.shape[0] / 2, "the base's quaternion w is in the top panel"


@pytest.mark.parametrize("args, message", [
    (["--entity", "bal"], "no entity 'bal'"),
    (["--entity", "ground"], "entity 'ground' has no curves"),
    (["--entity", "ball", "--channel", "rotation"], "has no rotation curve; it has translation"),
])
def test_refusals_say_what_to_fix_and_write_nothing(tmp_path, capsys, args, message):
    out = tmp_path / "curves.png"
    assert main(["plot", str(ROOT / "scenes" / "bounce.yaml"), "-o", str(out), *args]) == 2
    err = capsys.readouterr().err
    assert message in err, err
    assert "did you mean 'ball'" in err or args[1] != "bal", err
    assert not out.exists() and list(tmp_path.iterdir()) == [], "nothing written"


def test_the_scene_itself_and_unknown_formats_are_refused(tmp_path, capsys):
    scene = tmp_path / "s.yaml"
    scene.write_text((ROOT / "scenes" / "bounce.yaml").read_text())
    assert main(["plot", str(scene), "--entity", "ball", "-o", str(scene)]) == 2
    assert "the scene file itself" in capsys.readouterr().err
    assert main(["plot", str(scene), "--entity", "ball", "-o", str(tmp_path / "c.jpg")]) == 2
    assert "must end in .png" in capsys.readouterr().err
    assert scene.read_text() == (ROOT / "scenes" / "bounce.yaml").read_text()

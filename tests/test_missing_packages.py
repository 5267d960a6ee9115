"""A missing optional package is exit status 1 with what to install (docs/cli.md, exit status),
for every command that needs one: no traceback, no output file. The package is made missing in
this process (its modules set to None in sys.modules, so importing them raises ImportError)."""

import sys

import pytest

from conftest import ROOT

BOUNCE = ROOT / "scenes" / "bounce.yaml"


def hide(monkeypatch, *packages):
    """Make ``import P`` (and of P's submodules) fail for each of ``packages``, as without it."""
    for name in list(sys.modules):
        if any(name == p or name.startswith(p + ".") for p in packages):
            monkeypatch.setitem(sys.modules, name, None)
    for p in packages:
        monkeypatch.setitem(sys.modules, p, None)


CASES = {
    "plot without matplotlib": (("matplotlib",), ["plot", BOUNCE, "--entity", "ball", "-o", "{out}/c.png"],
                                "plot: drawing curves needs matplotlib, which is not installed; "
                                "install it with: pip install 'ecs-anim[plot]'"),
    "bake without zarr": (("zarr",), ["bake", BOUNCE, "--end", "1", "-o", "{out}/c.zarr"],
                          "bake: caches need the zarr package, which is not installed; "
                          "install it with: pip install 'ecs-anim[bake]'"),
    "inspect --cache without zarr": (("zarr",), ["inspect", BOUNCE, "--cache", "{out}/c.zarr"],
                                     "inspect: caches need the zarr package, which is not installed"),
    "render --cache without zarr": (("zarr",), ["render", BOUNCE, "--cache", "{out}/c.zarr", "-o", "{out}/f.png"],
                                    "render: caches need the zarr package, which is not installed"),
    "export to USD without usd-core": (("pxr",), ["export", BOUNCE, "--end", "1", "-o", "{out}/b.usdc"],
                                       "usd-core"),
}


@pytest.mark.parametrize("case", list(CASES))
def test_a_missing_optional_package_is_status_1_and_says_what_to_install(case, cli, monkeypatch, tmp_path):
    packages, argv, message = CASES[case]
    hide(monkeypatch, *packages)
    result = cli(*[str(a).format(out=tmp_path) for a in argv])
    assert result.returncode == 1, result.stderr
    assert message in result.stderr
    assert "Traceback" not in result.stderr
    assert list(tmp_path.iterdir()) == [], "nothing is written"


@pytest.mark.parametrize("package", ["dask", "zarr"])
def test_render_on_workers_without_the_bake_extra_is_status_1(package, monkeypatch, tmp_path, capsys):
    # in this process (the cli fixture runs --workers in a real one, where nothing is hidden)
    from ecs_anim.cli import main

    hide(monkeypatch, package)
    code = main(["render", str(BOUNCE), "--end", "0.1", "--workers", "2", "-o", str(tmp_path / "f_%02d.png")])
    err = capsys.readouterr().err
    assert code == 1, err
    name = {"dask": "Dask distributed", "zarr": "zarr"}[package]
    assert f"render: --workers and --scheduler need {name}, which is not installed; " \
           "install it with: pip install 'ecs-anim[bake]'" in err
    assert list(tmp_path.iterdir()) == []


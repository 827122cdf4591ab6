"""A sweep's points share their viewer's heavy parts (fel/viewer/shared_assets.py): meshcat's library and the robot's
meshes are written once, into the sweep folder's ``viewer-assets/``, and each point's viewer.html loads them.

Checked: the shared page carries the same drawing commands as the self-contained one (decoded, in order); a sweep
writes the library once and its pages hold none of it; a point's page draws the robot in headless Chromium;
``--overwrite`` removes only the files fel names so in ``viewer-assets/``. The Z1 (real meshes) is in the slow test.
"""

from __future__ import annotations

import base64
import re
from pathlib import Path

import pytest

from fel import viewer
from fel.cli import main
from fel.viewer.shared_assets import SHARED_BYTES
from tests.support.sweeps import in_process_client, use_client

COMMAND = re.compile(r'fetch\("data:application/octet-binary;base64,(?:([A-Za-z0-9+/=]*)"|" \+ '
                     r'window\.felAssets\["([0-9a-f]+)"\])\)')
SOURCE = re.compile(r'<script src="([^"]+)"></script>')
UUID = re.compile(rb"[0-9a-f]{8}-[0-9a-f]{4}-[0-9a-f]{4}-[0-9a-f]{4}-[0-9a-f]{12}")


def commands(page: Path) -> list[bytes]:
    """The drawing commands a page runs, decoded, in order; shared ones read from the files the page loads."""
    html = page.read_text()
    shared = {}
    for source in SOURCE.findall(html):
        text = (page.parent / source).read_text()
        shared.update(re.findall(r'\["([0-9a-f]+)"\] = "([A-Za-z0-9+/=]*)";', text))
    decoded = [base64.b64decode(inline if inline else shared[name]) for inline, name in COMMAND.findall(html)]
    return [UUID.sub(b"<uuid>", command) for command in decoded]  # meshcat gives each object a new uuid


def test_the_shared_page_runs_the_same_commands_as_the_self_contained_one(arm_run, tmp_path):
    whole = viewer.write_viewer_html(arm_run, tmp_path / "whole.html")
    page = viewer.write_viewer_html(arm_run, tmp_path / "point" / "viewer.html", shared_assets=tmp_path / "assets")
    assert commands(page) == commands(whole) and len(commands(whole)) > 10
    library = (tmp_path / "assets").glob("*.js")
    assert [p.stat().st_size for p in library] == [pytest.approx(852_987, rel=0.5, abs=0)]  # meshcat's main.min.js
    assert SOURCE.findall(page.read_text()) == [f"../assets/{p.name}" for p in (tmp_path / "assets").glob("*.js")]
    assert "class Viewer{" not in page.read_text() and "class Viewer{" in whole.read_text()  # the library is shared
    assert page.stat().st_size < whole.stat().st_size - 800_000


def test_a_geometry_command_goes_to_its_own_file_and_an_animation_stays(tmp_path):
    """A synthetic page: a large set_object and a large set_animation; only the geometry is shared, and a second
    page with the same geometry adds no file."""
    from fel.viewer.shared_assets import share_assets

    def command(kind: str, size: int) -> str:
        data = base64.b64encode(b"\x84\xa4type" + bytes([0xa0 + len(kind)]) + kind.encode() + b"x" * size).decode()
        return f'fetch("data:application/octet-binary;base64,{data}")'

    geometry, animation = command("set_object", SHARED_BYTES), command("set_animation", SHARED_BYTES)
    page = f"<html><body><script>var MeshCat = 1;</script><script>{geometry};{animation};</script></body></html>"
    first = share_assets(page, tmp_path / "a" / "viewer.html", tmp_path / "assets")
    assert animation in first and geometry not in first and "window.felAssets[" in first
    assert len(list((tmp_path / "assets").glob("*.js"))) == 2  # the library and the geometry
    share_assets(page.replace(animation, command("set_animation", SHARED_BYTES + 3)), tmp_path / "b" / "viewer.html",
                 tmp_path / "assets")
    assert len(list((tmp_path / "assets").glob("*.js"))) == 2
    with pytest.raises(ValueError, match="meshcat's library"):
        share_assets("<html><script>var x;</script></html>", tmp_path / "c.html", tmp_path / "assets")


@pytest.fixture(scope="module")
def client():
    with in_process_client() as dask_client:
        yield dask_client


def test_a_sweep_writes_the_library_once_and_its_points_draw(root, client, monkeypatch, tmp_path):
    from tests.test_viewer_browser import _robot_pixels, _screenshot

    use_client(monkeypatch, client)
    out = tmp_path / "sweep"
    sweep = ["sweep", str(root / "configs" / "arm.yaml"), "--grid", "joints.elbow.kd=8,10", "--seeds", "1",
             "--cycles", "2", "--no-progress", "--out", str(out)]
    assert main(sweep) == 0
    assets = sorted((out / "viewer-assets").iterdir())
    assert len(assets) == 1 and assets[0].stat().st_size > 800_000  # the arm has no mesh files: the library alone
    pages = [out / "points" / p / "viewer.html" for p in ("kd=8", "kd=10")]
    assert all(p.stat().st_size < 200_000 for p in pages)  # measured 109 kB (962 kB self-contained)
    rgb = _screenshot(pages[0], tmp_path / "point.png", 1000, tmp_path / "profile")
    assert _robot_pixels(rgb).sum() > 800, "the point's page shows no robot"

    (out / "viewer-assets" / "mine.txt").write_text("mine")
    assert main([*sweep, "--overwrite"]) == 0
    assert (out / "viewer-assets" / "mine.txt").read_text() == "mine"  # not a file fel names so: left alone
    assert sorted(p.name for p in (out / "viewer-assets").iterdir()) == sorted(["mine.txt", assets[0].name])


@pytest.mark.slow
def test_the_z1_sweep_writes_its_meshes_once(tmp_path, capsys, root, client, monkeypatch):
    """Two points of the Z1 (example-robot-data, 21 MB of COLLADA meshes; 12.8 MB self-contained viewer.html): the
    meshes are written once, each point's page is small, and it renders in headless Chromium (within the screenshot's
    180 s timeout; no time bound here: a timed test measures the machine, and this render took 71 s in one CI run on
    this 2-core machine, under 60 s in others)."""
    pytest.importorskip("trimesh")
    from tests.test_viewer_browser import _screenshot
    from tests.test_viewer_light import _z1_config

    use_client(monkeypatch, client)
    config = _z1_config(tmp_path, capsys)
    out = tmp_path / "sweep"
    assert main(["sweep", str(config), "--grid", "control.rate_hz=100,120", "--seeds", "1", "--cycles", "2",
                 "--no-progress", "--out", str(out)]) in (0, 1), capsys.readouterr().err
    shared = sum(p.stat().st_size for p in (out / "viewer-assets").iterdir())
    pages = [out / "points" / p / "viewer.html" for p in ("rate_hz=100", "rate_hz=120")]
    assert all(p.is_file() and p.stat().st_size < 1e6 for p in pages), [p.stat().st_size for p in pages]
    assert 5e6 < shared < 15e6  # the meshes, once (two self-contained pages would hold them twice)
    rgb = _screenshot(pages[1], tmp_path / "z1.png", 3000, tmp_path / "profile")
    assert rgb.std(axis=(0, 1)).max() > 5  # it drew something, not a blank page


def test_a_shared_file_that_is_not_whole_is_told_and_written_again(tmp_path):
    """asset_problem tells a whole file from a truncated or edited one by its name alone; share_assets writes a damaged
    file again and replaces a symbolic link by a file; a linked assets folder is refused."""
    from fel.viewer.errors import ViewerError
    from fel.viewer.shared_assets import asset_problem, page_asset_problem, share_assets

    data = base64.b64encode(b"\x84\xa4type\xaaset_object" + b"x" * SHARED_BYTES).decode()
    page = (f'<html><body><script>var MeshCat = 1;</script><script>fetch("data:application/octet-binary;base64,'
            f'{data}");</script></body></html>')
    written = tmp_path / "a" / "viewer.html"
    written.parent.mkdir()
    written.write_text(share_assets(page, written, tmp_path / "assets"))
    files = sorted((tmp_path / "assets").glob("*.js"))
    assert len(files) == 2 and all(asset_problem(f) is None for f in files)
    assert page_asset_problem(written, tmp_path / "assets") is None
    for damaged in files:
        whole = damaged.read_text()
        damaged.write_text(whole[: len(whole) // 2])  # truncated
        assert "not whole" in asset_problem(damaged)
        assert "not whole" in page_asset_problem(written, tmp_path / "assets")
        share_assets(page, written, tmp_path / "assets")
        assert damaged.read_text() == whole  # written again
    files[0].unlink()
    assert "missing" in page_asset_problem(written, tmp_path / "assets")
    elsewhere = tmp_path / "elsewhere.js"
    elsewhere.write_text("not fel's")
    files[0].symlink_to(elsewhere)
    assert asset_problem(files[0]) == "it is not a file"
    share_assets(page, written, tmp_path / "assets")
    assert not files[0].is_symlink() and asset_problem(files[0]) is None and elsewhere.read_text() == "not fel's"
    (tmp_path / "linked").symlink_to(tmp_path / "assets")
    with pytest.raises(ViewerError, match="symbolic link"):
        share_assets(page, written, tmp_path / "linked")


@pytest.mark.parametrize("damage", ["remove the folder", "truncate the library", "link the folder"])
def test_a_sweep_whose_viewer_files_are_damaged_does_not_resume_as_done(root, client, monkeypatch, tmp_path, capsys,
                                                                        damage):
    """Issue 29: a resumed sweep used to take its points as done ("0 run now", exit 0) with blank pages."""
    import shutil

    use_client(monkeypatch, client)
    out = tmp_path / "sweep"
    sweep = ["sweep", str(root / "configs" / "arm.yaml"), "--grid", "joints.elbow.kd=8", "--seeds", "1",
             "--cycles", "2", "--no-progress", "--out", str(out)]
    assert main(sweep) == 0
    assets = out / "viewer-assets"
    library = next(assets.glob("*.js"))
    if damage == "remove the folder":
        shutil.rmtree(assets)
    elif damage == "truncate the library":
        library.write_text(library.read_text()[:1000])
    else:
        shutil.move(assets, tmp_path / "moved")
        assets.symlink_to(tmp_path / "moved")
    capsys.readouterr()
    assert main(sweep) == 2
    err = capsys.readouterr().err
    assert "points/kd=8" in err and "viewer" in err and "remove it" in err, err
    if damage != "link the folder":
        shutil.rmtree(out / "points" / "kd=8")  # the fix the error gives: the point runs again, its files whole
        assert main(sweep) == 0
        page = out / "points" / "kd=8" / "viewer.html"
        from fel.viewer.shared_assets import page_asset_problem

        assert page_asset_problem(page, assets) is None

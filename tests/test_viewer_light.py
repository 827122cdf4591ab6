"""Light viewer files: a large mesh goes into viewer.html as a binary indexed buffer, decimated by vertex clustering
when it has more than MAX_FACES faces. The Z1 (example-robot-data, 21 MB of COLLADA meshes) gave a 58 MB viewer.html;
it must stay at most 15 MB and render in headless Chromium within 60 s."""

from __future__ import annotations

import subprocess
from pathlib import Path

import numpy as np
import pytest
import yaml

from fel.cli import main
from fel.viewer.scene import CLUSTER_CELLS, _cluster

trimesh = pytest.importorskip("trimesh")
robot_library = pytest.importorskip("fel.model.library")


def test_clustering_moves_no_vertex_more_than_a_cell():
    """An icosphere of 20480 faces on a 1 m radius: clustered on a 16-cell grid, fewer faces, every new vertex
    within a cell's diagonal of the original surface (its nearest original vertex, an independent measure), and the
    surface closed up to the cell size (its area within 5 % of the sphere's)."""
    sphere = trimesh.creation.icosphere(subdivisions=5, radius=1.0)
    vertices, faces, _ = _cluster(np.asarray(sphere.vertices), np.asarray(sphere.faces), cells=16)
    assert len(faces) < len(sphere.faces) / 5  # measured 2226 of 20480
    from scipy.spatial import cKDTree

    distance, _ = cKDTree(sphere.vertices).query(vertices)
    cell = 2.0 / 16
    assert distance.max() <= np.sqrt(3) * cell
    area = trimesh.Trimesh(vertices, faces, process=False).area
    assert area == pytest.approx(4 * np.pi, rel=0.05, abs=0)
    assert CLUSTER_CELLS >= 128  # the viewer's grid is finer than this test's


def _z1_config(tmp_path: Path, capsys) -> Path:
    """The Z1 by name, every joint tracking a small sine, the second stabilized and learning, with the gains
    `fel check --suggest-gains` gives."""
    robot = next(r for r in robot_library.library_robots() if r.name == "z1")
    joints = {j: {"role": "track", "kp": 10.0, "kd": 1.0, "init": {"imitate": {"sine": {"offset": 0.5,
                                                                                       "amplitude": 0.1}}}}
              for j in robot.joints}
    joints[robot.joints[1]] = {"role": "stabilize", "target": {"angle": 0.8}, "kp": 10.0, "kd": 1.0, "learn": True,
                               "init": {"random": {"std": 0.05, "baseline": 0.8}}}
    config = {"name": "z1", "robot": {"urdf": "example-robot-data:z1"}, "primitive": {"period": 1.0},
              "joints": joints, "control": {"rate_hz": 100}}
    path = tmp_path / "z1.yaml"
    path.write_text(yaml.safe_dump(config, sort_keys=False))
    main(["check", str(path), "--suggest-gains"])
    patch = yaml.safe_load(capsys.readouterr().out.split("# fel check --suggest-gains", 1)[1].split("\n", 1)[1])
    for name, gains in patch["joints"].items():
        joints[name].update(gains)
    path.write_text(yaml.safe_dump(config, sort_keys=False))
    return path


@pytest.mark.slow
def test_the_z1_viewer_is_light_and_renders(tmp_path, capsys):
    out = tmp_path / "run"
    main(["run", str(_z1_config(tmp_path, capsys)), "--seeds", "1", "--cycles", "2", "--jobs", "1", "--no-progress",
          "--out", str(out)])
    html = out / "viewer.html"
    assert html.is_file(), capsys.readouterr().err
    assert html.stat().st_size <= 15e6, html.stat().st_size  # measured 12.8 MB (58 MB before)
    from tests.test_viewer_browser import _chromium

    chromium = _chromium()  # skips here without Chromium (CI installs it: .ci/install_browser.sh)
    png = tmp_path / "z1.png"
    subprocess.run([chromium, "--headless", "--no-sandbox", "--disable-gpu", f"--user-data-dir={tmp_path / 'p'}",
                    "--window-size=800,600", "--virtual-time-budget=3000", f"--screenshot={png}", html.as_uri()],
                   capture_output=True, timeout=60, stdin=subprocess.DEVNULL)  # renders within 60 s, or TimeoutExpired
    assert png.is_file()
    from PIL import Image

    with Image.open(png) as image:
        rgb = np.asarray(image.convert("RGB")).astype(int)
    assert rgb.std(axis=(0, 1)).max() > 5  # not a blank page

"""Tests of the meshcat viewer (the fel.viewer package) and the `fel view` command, without a browser.

Kinematics are checked against closed forms of the two-link arm and the test walker, not against Pinocchio.
Tests that need a meshcat server start a real one and stop it.
"""

from __future__ import annotations

import argparse
import os
import signal
import socket
import subprocess
import sys
import urllib.request
from pathlib import Path

import numpy as np
import pytest
import umsgpack
import yaml

from fel import viewer
from fel.viewer._meshcat import meshcat
from fel.viewer.command import EXIT_USAGE, add_view_parser, run_view
from fel.viewer.html import offline_visualizer
from fel.viewer.live import _TransformPipe
from fel.viewer.scene import draw_robot
from tests.support.signals import default_sigint
from tests.support.waiting import read_until, wait_until

POSITION_TOL_M = 1e-9  # closed form vs keyframes (float64 all the way)


class _Clock:
    """The live view's clock (fel.viewer.live._clock) replaced by one the test advances: throttling is then a function
    of the calls, not of the machine's speed. ``reads`` counts the reads."""

    def __init__(self, monkeypatch):
        import fel.viewer.live

        self.t = 0.0  # [s]
        self.reads = 0
        monkeypatch.setattr(fel.viewer.live, "_clock", self)

    def __call__(self) -> float:
        self.reads += 1
        return self.t


def _erd_share() -> Path:
    import pinocchio

    for parent in Path(pinocchio.__file__).resolve().parents:
        candidate = parent / "share" / "example-robot-data"
        if candidate.is_dir():
            return parent / "share"
    pytest.skip("example-robot-data is not installed (its URDFs live under the cmeel prefix share/)")


def _parse(argv):
    parser = argparse.ArgumentParser(prog="fel")
    add_view_parser(parser.add_subparsers(dest="command", required=True))
    return parser.parse_args(["view", *argv])


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _animation(commands):
    animations = [c for c in commands if c["type"] == "set_animation"]
    assert len(animations) == 1
    return animations[0]


def _clip(animation, path):
    for item in animation["animations"]:
        if item["path"] == path:
            return item["clip"]
    raise AssertionError(f"no clip for {path}; clips: {[a['path'] for a in animation['animations']]}")


def _track(clip, name):
    return next(t for t in clip["tracks"] if t["name"] == "." + name)


def _arm_link_centres(q):
    """Closed form: both joints turn about -y, so angle a maps local +x to (cos a, 0, sin a); rods 1 m, centres mid."""
    q1, q2 = q[..., 0], q[..., 1]
    lower = np.stack([0.5 * np.cos(q1), 0 * q1, 0.5 * np.sin(q1)], axis=-1)
    upper = np.stack([np.cos(q1) + 0.5 * np.cos(q1 + q2), 0 * q1, np.sin(q1) + 0.5 * np.sin(q1 + q2)], axis=-1)
    return lower, upper


def _server_transforms(live, scene_commands) -> tuple[dict, list]:
    """The transforms (path -> 4x4) the live view's server holds once it answered every command sent, and its scene."""
    wait_until(lambda: not live._pipe.collect(), 10, "the server's answers")  # noqa: SLF001 - the live view's internals are the point
    commands = scene_commands(live._server.visualizer().static_html())  # noqa: SLF001 - the live view's internals are the point
    transforms = {c["path"]: np.array(c["matrix"]).reshape(4, 4).T for c in commands if c["type"] == "set_transform"}
    return transforms, commands


# ----------------------------------------------------------------------------------------------------------------------
# Run folder and selection


def test_load_run_reads_the_run_folder(arm_run, root):
    run = viewer.load_run(arm_run)
    assert run.urdf == root / "robots" / "two_link_arm.urdf"
    assert run.q.shape == (2, 2, 100, 2) and run.joint_names == ("shoulder", "elbow")
    assert list(run.seeds) == [0, 3] and not run.is_walker and run.period_s == 2.0
    with pytest.raises(ValueError):
        run.q[0, 0, 0, 0] = 1.0  # read-only


def test_example_robot_data_urdf_resolves_as_the_robot_layer_does(arm_run, tmp_path, capsys):
    from fel.model.urdf import resolve_urdf

    config = yaml.safe_load((arm_run / "config.yaml").read_text())
    config["robot"]["urdf"] = "example-robot-data:ur5_robot"
    (arm_run / "config.yaml").write_text(yaml.safe_dump(config))
    urdf, share = resolve_urdf("example-robot-data:ur5_robot")
    run = viewer.load_run(arm_run)
    assert run.urdf == urdf and run.urdf.is_file() and Path(share[0]) in run.package_dirs
    assert viewer.RobotScene("example-robot-data:ur5_robot").urdf == urdf  # the same loader for a LiveView

    config["robot"]["urdf"] = "example-robot-data:ur5_robto"
    (arm_run / "config.yaml").write_text(yaml.safe_dump(config))
    no_robot = r"config.yaml: robot.urdf: example-robot-data has no robot 'ur5_robto'"
    with pytest.raises(viewer.ViewerError, match=no_robot):
        viewer.load_run(arm_run)
    assert run_view(_parse([str(arm_run), "--html", str(tmp_path / "v.html")])) == EXIT_USAGE
    err = capsys.readouterr().err
    assert "did you mean 'ur5_robot'?" in err and "Traceback" not in err and err.count("\n") == 1


def test_missing_run_folder_says_what_is_expected(tmp_path):
    expected = r"does not exist: expected a run folder .*config.yaml and rollouts.npz"
    with pytest.raises(viewer.ViewerError, match=expected):
        viewer.load_run(tmp_path / "nowhere")
    (tmp_path / "empty").mkdir()
    with pytest.raises(viewer.ViewerError, match=r"not a run folder: config.yaml and rollouts.npz missing"):
        viewer.load_run(tmp_path / "empty")


def test_unsaved_seed_lists_the_saved_ones(arm_run):
    run = viewer.load_run(arm_run)
    with pytest.raises(viewer.ViewerError, match=r"seed 5 was not saved .*saved seeds: 0, 3"):
        viewer.select_rollout(run, seed=5)


def test_unsaved_or_unknown_cycle_lists_the_saved_ones(arm_run):
    run = viewer.load_run(arm_run)
    with pytest.raises(viewer.ViewerError, match=r"cycle 4 was not saved for seed 0; saved cycles: 0, 9"):
        viewer.select_rollout(run, cycles=["4"])
    with pytest.raises(viewer.ViewerError, match=r"'middle' is neither first, last nor a cycle index; .*: 0, 9"):
        viewer.select_rollout(run, cycles=["middle"])


def test_selection_of_seed_and_cycles(arm_run, tmp_path, write_arm_run):
    run = viewer.load_run(arm_run)
    selection = viewer.select_rollout(run, seed=3, cycles=["last", "first", "9"])
    assert (selection.seed, selection.seed_index, selection.cycles, selection.cycle_positions) == (3, 1, (9, 0), (1, 0))
    assert selection.labels(run) == ("cycle 9 (last)", "cycle 0 (first)")
    single = viewer.load_run(write_arm_run(tmp_path / "single", cycles=(0,)))
    assert viewer.select_rollout(single).cycles == (0,)  # first = last: played once


def test_joint_names_that_do_not_match_the_urdf_are_an_error(tmp_path, write_arm_run):
    run_dir = write_arm_run(tmp_path / "arm")
    data = dict(np.load(run_dir / "rollouts.npz"))
    data["joint_names"] = np.array(["elbow", "shoulder"])
    np.savez(run_dir / "rollouts.npz", **data)
    mismatch = r"joint_names \['elbow', 'shoulder'\] do not match .*\['shoulder', 'elbow'\]"
    with pytest.raises(viewer.ViewerError, match=mismatch):
        viewer.write_viewer_html(run_dir)


# ----------------------------------------------------------------------------------------------------------------------
# Scene and animation (offline: meshcat's own server code, in process)


def test_scene_holds_the_geometry_and_one_frame_per_saved_sample(arm_run, scene_commands):
    html_path = viewer.write_viewer_html(arm_run)
    assert html_path == arm_run / "viewer.html"
    html = html_path.read_text()
    assert "http://" not in html.replace("http://www.w3.org", "") and "https://" not in html  # nothing to fetch
    commands = scene_commands(html)
    objects = {c["path"]: c["object"] for c in commands if c["type"] == "set_object"}
    for robot in ("actual", "desired"):
        for link in ("lower_link_0", "upper_link_0"):
            geometry = objects[f"{viewer.ROOT}/{robot}/{link}"]["geometries"][0]
            assert geometry["type"] == "CylinderGeometry"
            assert geometry["height"] == 1.0 and geometry["radiusTop"] == 0.04
    ghost_material = objects[f"{viewer.ROOT}/desired/lower_link_0"]["materials"][0]
    assert ghost_material["transparent"] and ghost_material["opacity"] < 0.5
    assert objects[f"{viewer.ROOT}/actual/lower_link_0"]["materials"][0]["color"] == 0x3366CC  # URDF rgba 0.2 0.4 0.8

    animation = _animation(commands)
    assert animation["options"] == {"play": True, "repetitions": float("inf")}  # loops
    run = viewer.load_run(arm_run)
    n_samples = run.t.shape[1] * run.t.shape[2]  # first and last cycle of the first seed
    assert len(animation["animations"]) == 4
    for item in animation["animations"]:
        # real time: the arm run saves a sample every 0.02 s
        assert item["clip"]["fps"] == pytest.approx(50, rel=1e-6, abs=0)
        for track in item["clip"]["tracks"]:
            assert [k["time"] for k in track["keys"]] == list(range(n_samples))


def test_keyframes_follow_the_saved_motion(arm_run, scene_commands):
    """Link centres in the animation = closed-form kinematics of the saved q (actual) and q_desired (ghost)."""
    commands = scene_commands(viewer.write_viewer_html(arm_run, cycles=["last", "first"]).read_text())
    animation = _animation(commands)
    run = viewer.load_run(arm_run)
    for robot, q in (("actual", run.q), ("desired", run.q_desired)):
        q_played = np.concatenate([q[0, 1], q[0, 0]])  # last, then first
        lower, upper = _arm_link_centres(q_played)
        for link, expected in (("lower_link_0", lower), ("upper_link_0", upper)):
            keys = _track(_clip(animation, f"{viewer.ROOT}/{robot}/{link}"), "position")["keys"]
            assert np.abs(np.array([k["value"] for k in keys]) - expected).max() < POSITION_TOL_M
    # The cylinder axis (local z of the visual, rotated by the quaternion) lies along the link: angle q1 from +x.
    keys = _track(_clip(animation, f"{viewer.ROOT}/actual/lower_link_0"), "quaternion")["keys"]
    x, y, z, w = np.array([k["value"] for k in keys]).T
    axis = np.stack([2 * (x * z + w * y), 2 * (y * z - w * x), 1 - 2 * (x * x + y * y)], axis=-1)
    q1 = np.concatenate([run.q[0, 1, :, 0], run.q[0, 0, :, 0]])
    assert np.abs(np.abs(np.sum(axis * np.stack([np.cos(q1), 0 * q1, np.sin(q1)], -1), axis=-1)) - 1).max() < 1e-9


def test_desired_beside_and_none(arm_run, tmp_path, scene_commands):
    beside_html = viewer.write_viewer_html(arm_run, tmp_path / "b.html", desired="beside").read_text()
    beside = _animation(scene_commands(beside_html))
    run = viewer.load_run(arm_run)
    lower, _ = _arm_link_centres(np.concatenate([run.q_desired[0, 0], run.q_desired[0, 1]]))
    keys = _track(_clip(beside, f"{viewer.ROOT}/desired/lower_link_0"), "position")["keys"]
    offset = np.array([k["value"] for k in keys]) - lower
    assert np.ptp(offset, axis=0).max() < 1e-9 and offset[0, 0] > 1.0 and abs(offset[0, 2]) < 1e-9  # shifted along +x
    none = scene_commands(viewer.write_viewer_html(arm_run, tmp_path / "n.html", desired="none").read_text())
    assert not [c for c in none if "/desired/" in c.get("path", "")]
    with pytest.raises(viewer.ViewerError, match="unknown desired mode 'solid': use one of ghost, beside, none"):
        viewer.write_viewer_html(arm_run, tmp_path / "x.html", desired="solid")


def test_walker_has_a_floor_a_moving_base_and_a_stance_marker(walker_run, scene_commands):
    commands = scene_commands(viewer.write_viewer_html(walker_run).read_text())
    paths = {c["path"] for c in commands if c["type"] == "set_object"}
    assert {f"{viewer.ROOT}/floor/slab", f"{viewer.ROOT}/floor/grid", f"{viewer.ROOT}/stance_foot"} <= paths
    animation = _animation(commands)
    run = viewer.load_run(walker_run)
    q = np.concatenate([run.q[0, 0], run.q[0, 1]])
    stance = np.concatenate([run.stance_foot[0, 0], run.stance_foot[0, 1]])
    # Each cycle is shifted along x by minus its mean base x (keeps the walk over the floor).
    shift = np.concatenate([np.full(len(c), -c[:, 0].mean()) for c in (run.q[0, 0], run.q[0, 1])])
    # Closed form: torso at (x, 0, z) pitched by th about +y; a leg turned by th + hip; foot 0.8 m down the leg.
    x, z, th = q[:, 0] + shift, q[:, 1], q[:, 2]
    hip = np.where(stance == 0, q[:, 3], q[:, 4])
    foot = np.stack([x - 0.8 * np.sin(th + hip), 0 * x, z - 0.8 * np.cos(th + hip)], axis=-1)
    keys = _track(_clip(animation, f"{viewer.ROOT}/stance_foot"), "position")["keys"]
    assert np.abs(np.array([k["value"] for k in keys]) - foot).max() < POSITION_TOL_M
    keys = _track(_clip(animation, f"{viewer.ROOT}/actual/torso_0"), "position")["keys"]
    torso = np.array([k["value"] for k in keys])
    expected = np.stack([x + 0.25 * np.sin(th), 0 * x, z + 0.25 * np.cos(th)], axis=-1)  # box centre 0.25 m up
    assert np.abs(torso - expected).max() < POSITION_TOL_M
    assert np.ptp(torso[:80, 0]) > 0.3  # the base moves within a cycle (one 0.4 m stride)
    grid_hidden = [c for c in commands if c["type"] == "set_property" and c["path"] == "/Grid"]
    assert grid_hidden and grid_hidden[-1]["value"] is False


def test_example_robot_data_robot_renders_with_its_meshes(tmp_path, scene_commands):
    share = _erd_share()
    urdf = share / "example-robot-data" / "robots" / "double_pendulum_description" / "urdf" / "double_pendulum.urdf"
    robot = viewer.RobotScene(urdf, [share])
    vis = offline_visualizer()
    paths = draw_robot(vis, robot, "actual", ghost=False)
    assert len(paths) == 3 and None not in paths
    commands = scene_commands(vis.static_html())
    meshes = [c["object"]["geometries"][0] for c in commands if c["type"] == "set_object"]
    assert [m["format"] for m in meshes] == ["stl"] * 3
    link1 = (urdf.parent.parent / "meshes" / "link1.stl").read_bytes()
    assert any(m["data"].data == link1 for m in meshes)  # the mesh file itself is embedded
    with pytest.raises(viewer.ViewerError, match=r"cannot load the visual geometry .*package_dirs"):
        viewer.RobotScene(urdf, [tmp_path])  # package:// does not resolve there


def test_example_robot_data_collada_meshes_keep_their_materials(scene_commands):
    share = _erd_share()
    urdf = share / "example-robot-data" / "robots" / "panda_description" / "urdf" / "panda.urdf"
    vis = offline_visualizer()
    robot = viewer.RobotScene(urdf, [share])
    draw_robot(vis, robot, "actual", ghost=False)
    draw_robot(vis, robot, "desired", ghost=True)
    objects = [c for c in scene_commands(vis.static_html()) if c["type"] == "set_object"]
    actual = [c["object"] for c in objects if "/actual/" in c["path"]]
    ghost = [c["object"] for c in objects if "/desired/" in c["path"]]
    assert len(actual) == len(ghost) == robot.visual_model.ngeoms > 5
    # the file's colours: the COLLADA file itself, or, above LARGE_MESH_BYTES, a compact mesh with per-vertex colours
    # taken from the file's materials
    assert all((o["object"]["type"] == "_meshfile_object" and o["object"]["format"] == "dae") or
               ("color" in o["geometries"][0]["data"]["attributes"] and o["materials"][0]["vertexColors"])
               for o in actual)
    assert all(g["materials"][0]["transparent"] for g in ghost)


def test_non_finite_samples_hold_the_last_finite_pose(tmp_path, caplog, scene_commands, write_arm_run):
    run_dir = write_arm_run(tmp_path / "arm", seeds=(0,))
    data = dict(np.load(run_dir / "rollouts.npz"))
    data["q"][0, 0, 50:] = np.nan  # diverged half way
    np.savez(run_dir / "rollouts.npz", **data)
    animation = _animation(scene_commands(viewer.write_viewer_html(run_dir).read_text()))
    keys = _track(_clip(animation, f"{viewer.ROOT}/actual/upper_link_0"), "position")["keys"]
    values = np.array([k["value"] for k in keys])
    assert np.isfinite(values).all() and np.all(values[50:100] == values[49])
    assert "50 non-finite samples" in caplog.text


# ----------------------------------------------------------------------------------------------------------------------
# A real meshcat server


def test_real_server_holds_the_scene_and_the_animation(arm_run, scene_commands):
    server, playback, run, selection = viewer.serve_run(arm_run, seed=3, cycles=["first", "last"])
    try:
        assert server.web_url.startswith("http://127.0.0.1:") and server.alive
        assert playback.n_frames == 200 and playback.fps == pytest.approx(50, rel=1e-6, abs=0)
        assert [label for label, _, _ in playback.segments] == ["cycle 0 (first)", "cycle 9 (last)"]
        bounds = [t for _, start, end in playback.segments for t in (start, end)]
        assert bounds == pytest.approx([0.0, 2.0, 2.0, 4.0], rel=0, abs=1e-12)
        with urllib.request.urlopen(server.web_url, timeout=10) as page:  # the viewer page a browser would load
            assert b"MeshCat" in page.read() or page.status == 200
        commands = scene_commands(server.visualizer().static_html())  # asks the server for its scene
        objects = {c["path"] for c in commands if c["type"] == "set_object"}
        links = ("lower_link_0", "upper_link_0")
        assert {f"{viewer.ROOT}/{r}/{link}" for r in ("actual", "desired") for link in links} <= objects
        animation = _animation(commands)
        for item in animation["animations"]:
            for track in item["clip"]["tracks"]:
                assert len(track["keys"]) == 200
        lower, _ = _arm_link_centres(np.concatenate([run.q[1, 0], run.q[1, 1]]))
        keys = _track(_clip(animation, f"{viewer.ROOT}/actual/lower_link_0"), "position")["keys"]
        assert np.abs(np.array([k["value"] for k in keys]) - lower).max() < POSITION_TOL_M
    finally:
        server.close()
    assert not server.alive


def test_offline_html_is_what_a_real_server_returns(arm_run):
    """The in-process scene (used by write_viewer_html) and a real server give the same HTML for the same commands."""

    class Tee:
        def __init__(self, *windows):
            self.windows = windows

        def send(self, command):
            for window in self.windows:
                window.send(command)

    run = viewer.load_run(arm_run)
    with viewer.start_server() as server:
        live = server.visualizer()
        offline = offline_visualizer()
        vis = meshcat.Visualizer(window=Tee(live.window, offline.window))
        viewer.show_rollout(vis, run, viewer.select_rollout(run))
        assert live.static_html() == offline.static_html()


def test_busy_port_is_a_clear_error(arm_run, capsys):
    with socket.socket() as blocker:
        blocker.bind(("127.0.0.1", 0))
        blocker.listen()
        port = blocker.getsockname()[1]
        with pytest.raises(viewer.PortBusyError, match=rf"port {port} on 127.0.0.1 is busy"):
            viewer.start_server(port=port)
        assert run_view(_parse([str(arm_run), "--port", str(port)])) == EXIT_USAGE
    err = capsys.readouterr().err
    assert f"fel view: error: port {port} on 127.0.0.1 is busy" in err and "Traceback" not in err


def test_view_command_errors_exit_2_without_traceback(arm_run, tmp_path, capsys):
    cases = [
        ([str(tmp_path / "nowhere")], "does not exist: expected a run folder"),
        ([str(arm_run), "--seed", "42"], "seed 42 was not saved"),
        ([str(arm_run), "--cycle", "first", "5"], "cycle 5 was not saved for seed 0; saved cycles: 0, 9"),
        ([str(arm_run), "--port", "70000"], "port 70000 is out of range"),
        ([str(tmp_path / "nowhere"), "--html", str(tmp_path / "v.html")], "does not exist"),
    ]
    for argv, message in cases:
        assert run_view(_parse(argv)) == EXIT_USAGE
        err = capsys.readouterr().err
        assert message in err and "Traceback" not in err and err.count("\n") == 1


def test_view_command_writes_html(arm_run, tmp_path, capsys, scene_commands):
    target = tmp_path / "out" / "arm.html"
    assert run_view(_parse([str(arm_run), "--seed", "3", "--cycle", "last", "--html", str(target)])) == 0
    assert f"wrote {target}" in capsys.readouterr().out
    animation = _animation(scene_commands(target.read_text()))
    assert len(_track(animation["animations"][0]["clip"], "position")["keys"]) == 100  # one cycle


def test_view_command_serves_until_ctrl_c(arm_run, root):
    port = _free_port()
    env = dict(os.environ, PYTHONPATH=str(root) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    process = subprocess.Popen(
        [sys.executable, "-m", "fel.viewer.command", str(arm_run), "--port", str(port)],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env, cwd=root, preexec_fn=default_sigint,
    )
    try:
        printed = read_until(process.stdout, "press Ctrl-C to stop", 60, "the command's ready line")
        assert f"open http://127.0.0.1:{port}/static/" in printed, printed
        with urllib.request.urlopen(f"http://127.0.0.1:{port}/static/", timeout=10) as page:
            assert page.status == 200
        process.send_signal(signal.SIGINT)
        out, err = process.communicate(timeout=20)
    finally:
        if process.poll() is None:
            process.kill()
    assert process.returncode == 0, err
    assert "stopped" in out and "Traceback" not in err
    with socket.socket() as probe:  # the server went with the command: its port is free again
        probe.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        probe.bind(("127.0.0.1", port))


# ----------------------------------------------------------------------------------------------------------------------
# Live view


def test_transform_pipe_packs_as_meshcat_does():
    from meshcat.commands import SetTransform
    from meshcat.path import Path as MeshcatPath

    matrix = np.random.default_rng(0).normal(size=(4, 4))
    pipe = _TransformPipe.__new__(_TransformPipe)
    pipe._prefixes = {}  # noqa: SLF001 - the live view's internals are the point
    _, head = pipe._prefix("/meshcat/fel/actual/x")  # noqa: SLF001 - the live view's internals are the point
    expected = umsgpack.packb(SetTransform(matrix, MeshcatPath(("meshcat", "fel", "actual", "x"))).lower())
    assert _TransformPipe.pack(head, matrix) == expected


def test_live_view_draws_throttled_and_the_server_gets_the_pose(scene_commands, root, monkeypatch):
    """On the live view's clock (a test clock, advanced 2**-10 s a control step; binary fractions, so the schedule is
    exact): free frames are drawn every min_interval_s (32 steps) and no more often; a frame that costs c (the clock
    advances while it sends) holds the next back to c / max_overhead, so drawing takes at most max_overhead of the
    run's time. Speed on a real clock: benchmarks/live_view.py."""
    clock = _Clock(monkeypatch)
    step, interval = 2.0 ** -10, 2.0 ** -5
    urdf = root / "robots" / "two_link_arm.urdf"
    with viewer.LiveView(urdf, [], None, min_interval_s=interval, max_overhead=2.0 ** -4) as live:
        assert live.url.startswith("http://127.0.0.1:")
        q = np.array([0.3, 1.0])
        q_d = np.array([0.5, 0.8])
        drawn = []
        for i in range(640):
            if live.show(q, q_d):
                drawn.append(i)
                wait_until(lambda: not live._pipe.collect(), 10, "the server's answers")  # noqa: SLF001 - never behind: no frame dropped for it
            clock.t += step
        assert drawn == list(range(0, 640, 32)) and live.frames_drawn == 20  # one frame per min_interval_s
        transforms, _ = _server_transforms(live, scene_commands)
        lower, upper = _arm_link_centres(q)
        lower_d, _ = _arm_link_centres(q_d)
        assert np.abs(transforms[f"{viewer.ROOT}/actual/lower_link_0"][:3, 3] - lower).max() < POSITION_TOL_M
        assert np.abs(transforms[f"{viewer.ROOT}/actual/upper_link_0"][:3, 3] - upper).max() < POSITION_TOL_M
        assert np.abs(transforms[f"{viewer.ROOT}/desired/lower_link_0"][:3, 3] - lower_d).max() < POSITION_TOL_M

        send = live._pipe.send  # noqa: SLF001 - the live view's internals are the point
        cost = 2.0 ** -8  # a frame's four transforms

        def costly_send(path, matrix):
            clock.t += cost / 4
            send(path, matrix)

        monkeypatch.setattr(live._pipe, "send", costly_send)  # noqa: SLF001 - the live view's internals are the point
        live._next_s = 0.0  # noqa: SLF001 - the next call draws
        starts, drawn_before = [], live.draw_time_s
        for _ in range(640):
            t = clock.t
            if live.show(q, q_d):
                starts.append(t)
                wait_until(lambda: not live._pipe.collect(), 10, "the server's answers")  # noqa: SLF001
            clock.t += step
        hold = cost / live.max_overhead  # 2**-4 s, more than min_interval_s
        assert live.last_frame_cost_s == cost and len(starts) >= 10
        assert all(hold <= b - a < hold + step for a, b in zip(starts, starts[1:])), np.diff(starts) / step
        spent = live.draw_time_s - drawn_before - cost  # [s] drawing from the first frame to the last one's start
        assert spent / (starts[-1] - starts[0]) <= live.max_overhead  # its share of the time
        server = live._server  # noqa: SLF001 - the live view's internals are the point
    assert not server.alive  # the LiveView started it, the LiveView stopped it


def test_throttled_show_is_only_a_clock_read(root, monkeypatch):
    """A throttled call reads the clock once and sends nothing (its cost, measured: benchmarks/live_view.py)."""
    clock = _Clock(monkeypatch)
    urdf = root / "robots" / "two_link_arm.urdf"
    with viewer.LiveView(urdf, min_interval_s=1000.0) as live:
        q = np.zeros(2)
        assert live.show(q, q)  # the first call draws
        sent = []
        monkeypatch.setattr(live._pipe, "send", lambda path, matrix: sent.append(path))  # noqa: SLF001 - the live view's internals are the point
        reads, n = clock.reads, 1000
        clock.t = 999.0
        assert not any(live.show(q, q) for _ in range(n))
        assert clock.reads - reads == n and not sent and live.frames_drawn == 1
        with pytest.raises(ValueError, match="Expected q with 2 elements, got 3"):
            live._draw(np.zeros(3), None, None)  # noqa: SLF001 - the live view's internals are the point


def test_live_view_of_a_walker_marks_the_stance_foot_and_follows_the_base(walker_run, scene_commands):
    run = viewer.load_run(walker_run)  # the test walker: its URDF and its feet (left_foot, right_foot)
    marker = f"{viewer.ROOT}/stance_foot"

    def foot(q, hip):  # closed form, torso upright: the leg turned by its hip angle, the foot 0.8 m down it
        return np.array([q[0] - 0.8 * np.sin(q[hip]), 0.0, q[1] - 0.8 * np.cos(q[hip])])

    with viewer.LiveView(run.urdf, contact_frames=run.contact_frames, min_interval_s=0.0) as live:
        q = np.array([3.0, 0.8, 0.0, 0.2, -0.2])
        assert live.show(q, q, stance_foot=0)
        transforms, commands = _server_transforms(live, scene_commands)
        sphere = [c for c in commands if c["type"] == "set_object" and c["path"] == marker]
        assert sphere and sphere[0]["object"]["geometries"][0]["type"] == "SphereGeometry"  # the marker is drawn
        assert np.abs(transforms[marker][:3, 3] - foot(q, 3)).max() < POSITION_TOL_M  # on the left foot

        q[0] = 3.5
        live._next_s = 0.0  # past the throttle (the first frame's cost / max_overhead)  # noqa: SLF001 - the live view's internals are the point
        assert live.show(q, q, stance_foot=1)
        transforms, _ = _server_transforms(live, scene_commands)
        assert np.abs(transforms[marker][:3, 3] - foot(q, 4)).max() < POSITION_TOL_M  # moved to the right foot
        # The view follows the base: the whole content moved back by the 0.5 m the base went forward.
        assert transforms[viewer.ROOT][0, 3] == pytest.approx(live._shift[0] - 3.5, rel=0, abs=1e-12)  # noqa: SLF001 - the live view's internals are the point

        live._next_s = 0.0  # noqa: SLF001 - the live view's internals are the point
        assert live.show(q, q)  # no stance foot (in flight): the marker goes out of sight below the floor
        transforms, _ = _server_transforms(live, scene_commands)
        assert transforms[marker][2, 3] < -10


def test_live_view_stops_quietly_when_the_server_dies(caplog, root, monkeypatch):
    urdf = root / "robots" / "two_link_arm.urdf"
    clock = _Clock(monkeypatch)
    with viewer.LiveView(urdf, min_interval_s=0.0) as live:
        q = np.zeros(2)
        assert live.show(q, q)
        live._pipe._stale_s = 0.2  # noqa: SLF001 - the live view's internals are the point
        live._server.process.kill()  # noqa: SLF001 - the live view's internals are the point
        live._server.process.wait()  # noqa: SLF001 - the live view's internals are the point

        def stopped() -> bool:
            clock.t += 0.1  # past the 0.2 s without an answer, on the live view's clock, in 3 calls
            live.show(q, q)
            return live._next_s == float("inf")  # noqa: SLF001 - the live view's internals are the point

        wait_until(stopped, 20, "the live view to stop")
        assert not live.show(q, q)
    assert "live view stopped" in caplog.text

"""Shared fixtures: paths into the repository, headless plotting, and run folders for the viewer tests.

The viewer's run folders are written as ``fel run`` writes them, from synthetic trajectories, so the viewer tests
need no core; ``scene_commands`` decodes the meshcat commands packed in a static HTML file, to check what a scene holds.
"""

from __future__ import annotations

import base64
import json
import os
import re
from pathlib import Path

import numpy as np
import pytest
import umsgpack
import yaml

os.environ.setdefault("MPLBACKEND", "Agg")

ROOT = Path(__file__).resolve().parent.parent


@pytest.fixture
def root() -> Path:
    return ROOT


# ----------------------------------------------------------------------------------------------------------------------
# Viewer: run folders and static HTML

ARM_URDF = ROOT / "robots" / "two_link_arm.urdf"

ARM_PERIOD_S = 2.0
ARM_DT_S = 0.02

# A planar walker as the biped is built: prismatic x, prismatic z and revolute pitch joints (massless dummy links) carry
# the torso; two legs hang from hip joints; each leg ends in a foot frame.
WALKER_URDF = """<?xml version="1.0"?>
<robot name="test_walker">
  <link name="world_link"/>
  <link name="slider_x">
    <inertial><mass value="0"/><inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/></inertial></link>
  <link name="slider_z">
    <inertial><mass value="0"/><inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/></inertial></link>
  <link name="torso">
    <inertial><origin xyz="0 0 0.25"/><mass value="10"/>
      <inertia ixx="0.1" ixy="0" ixz="0" iyy="0.1" iyz="0" izz="0.1"/></inertial>
    <visual><origin xyz="0 0 0.25"/><geometry><box size="0.12 0.12 0.5"/></geometry>
      <material name="torso_material"><color rgba="0.8 0.3 0.6 1"/></material></visual>
  </link>
  <link name="left_leg">
    <inertial><origin xyz="0 0 -0.4"/><mass value="2"/>
      <inertia ixx="0.1" ixy="0" ixz="0" iyy="0.1" iyz="0" izz="0.1"/></inertial>
    <visual><origin xyz="0 0 -0.4"/><geometry><cylinder radius="0.035" length="0.8"/></geometry>
      <material name="left_material"><color rgba="0.2 0.4 0.8 1"/></material></visual>
  </link>
  <link name="right_leg">
    <inertial><origin xyz="0 0 -0.4"/><mass value="2"/>
      <inertia ixx="0.1" ixy="0" ixz="0" iyy="0.1" iyz="0" izz="0.1"/></inertial>
    <visual><origin xyz="0 0 -0.4"/><geometry><cylinder radius="0.035" length="0.8"/></geometry>
      <material name="right_material"><color rgba="0.9 0.5 0.1 1"/></material></visual>
  </link>
  <link name="left_foot"/>
  <link name="right_foot"/>
  <joint name="base_x" type="prismatic"><parent link="world_link"/><child link="slider_x"/><axis xyz="1 0 0"/>
    <limit lower="-100" upper="100" effort="0" velocity="100"/></joint>
  <joint name="base_z" type="prismatic"><parent link="slider_x"/><child link="slider_z"/><axis xyz="0 0 1"/>
    <limit lower="-100" upper="100" effort="0" velocity="100"/></joint>
  <joint name="base_pitch" type="revolute"><parent link="slider_z"/><child link="torso"/><axis xyz="0 1 0"/>
    <limit lower="-6.3" upper="6.3" effort="0" velocity="100"/></joint>
  <joint name="left_hip" type="revolute"><parent link="torso"/><child link="left_leg"/><axis xyz="0 1 0"/>
    <limit lower="-6.3" upper="6.3" effort="100" velocity="100"/></joint>
  <joint name="right_hip" type="revolute"><parent link="torso"/><child link="right_leg"/><axis xyz="0 1 0"/>
    <limit lower="-6.3" upper="6.3" effort="100" velocity="100"/></joint>
  <joint name="left_ankle" type="fixed"><parent link="left_leg"/><child link="left_foot"/>
    <origin xyz="0 0 -0.8"/></joint>
  <joint name="right_ankle" type="fixed"><parent link="right_leg"/><child link="right_foot"/>
    <origin xyz="0 0 -0.8"/></joint>
</robot>
"""
WALKER_JOINTS = ("base_x", "base_z", "base_pitch", "left_hip", "right_hip")
WALKER_FEET = ("left_foot", "right_foot")


def _write(run_dir: Path, urdf: Path, package_dirs, arrays: dict, period_s: float, root_joint=None) -> Path:
    run_dir.mkdir(parents=True, exist_ok=True)
    config = {
        "robot": {"urdf": str(urdf), "package_dirs": [str(p) for p in package_dirs], "root_joint": root_joint},
        "seed": [int(s) for s in arrays["seeds"]],
    }
    (run_dir / "config.yaml").write_text(yaml.safe_dump(config))
    np.savez(run_dir / "rollouts.npz", **arrays)
    summary = {"seeds": [int(s) for s in arrays["seeds"]], "cycles": arrays["cycles"].tolist(), "period_s": period_s}
    (run_dir / "summary.json").write_text(json.dumps(summary))
    return run_dir


def _write_arm_run(run_dir: Path, seeds=(0, 3), cycles=(0, 9), n=int(ARM_PERIOD_S / ARM_DT_S)) -> Path:
    """The two-link arm swinging its shoulder by +-0.6 rad; the actual motion lags the desired one in cycle 0 and
    matches it in the last cycle (as after learning)."""
    S, C = len(seeds), len(cycles)
    t = np.zeros((S, C, n))
    q = np.zeros((S, C, n, 2))
    q_desired = np.zeros((S, C, n, 2))
    for i in range(S):
        for j, cycle in enumerate(cycles):
            t[i, j] = cycle * ARM_PERIOD_S + ARM_DT_S * np.arange(n)
            phase = 2 * np.pi * t[i, j] / ARM_PERIOD_S
            q1_d = 0.9 + 0.6 * np.sin(phase)
            q_desired[i, j, :, 0] = q1_d
            q_desired[i, j, :, 1] = np.pi / 2 - q1_d  # upper link kept upright
            error = 0.5 if j == 0 else 0.0  # large before learning, gone after
            q[i, j, :, 0] = 0.9 + 0.6 * np.sin(phase - error)
            q[i, j, :, 1] = np.pi / 2 - q1_d + error * np.cos(phase)
    nv = 2
    arrays = {
        "seeds": np.array(seeds, dtype=int),
        "cycles": np.tile(np.array(cycles, dtype=int), (S, 1)),
        "t": t,
        "q": q,
        "q_desired": q_desired,
        "u_ff": np.zeros((S, C, n, nv)),
        "u_fb": np.zeros((S, C, n, nv)),
        "joint_names": np.array(["shoulder", "elbow"]),
    }
    return _write(run_dir, ARM_URDF, [], arrays, ARM_PERIOD_S)


def _write_walker_run(run_dir: Path, cycles=(0, 4), n=80, period_s=0.8, stride_m=0.4) -> Path:
    """A walker whose legs scissor and whose base moves forward one stride per cycle; stance switches mid-cycle."""
    urdf = run_dir.parent / "test_walker.urdf"
    urdf.parent.mkdir(parents=True, exist_ok=True)
    urdf.write_text(WALKER_URDF)
    S, C = 1, len(cycles)
    t = np.zeros((S, C, n))
    q = np.zeros((S, C, n, 5))
    stance = np.zeros((S, C, n), dtype=int)
    dt = period_s / n
    for j, cycle in enumerate(cycles):
        t[0, j] = cycle * period_s + dt * np.arange(n)
        phase = 2 * np.pi * (t[0, j] / period_s)
        q[0, j, :, 0] = stride_m * t[0, j] / period_s  # base x [m]
        q[0, j, :, 1] = 0.8 + 0.02 * np.cos(2 * phase)  # base z [m]
        q[0, j, :, 2] = 0.05 * np.sin(phase)  # torso pitch [rad]
        q[0, j, :, 3] = 0.35 * np.sin(phase)
        q[0, j, :, 4] = -0.35 * np.sin(phase)
        stance[0, j] = (np.arange(n) >= n // 2).astype(int)
    q_desired = q.copy()
    q_desired[..., 3:] *= 1.3  # the primitive's legs swing wider; the base joints copy the actual values
    arrays = {
        "seeds": np.array([7]),
        "cycles": np.array([cycles]),
        "t": t,
        "q": q,
        "q_desired": q_desired,
        "u_ff": np.zeros((S, C, n, 5)),
        "u_fb": np.zeros((S, C, n, 5)),
        "joint_names": np.array(WALKER_JOINTS),
        "stance_foot": stance,
        "contact_frames": np.array(WALKER_FEET),
    }
    return _write(run_dir, urdf, [], arrays, period_s)


_COMMAND = re.compile(r'fetch\("data:application/octet-binary;base64,([A-Za-z0-9+/=]*)"\)')


def _scene_commands(html: str) -> list[dict]:
    """The meshcat commands (set_object, set_transform, set_property, set_animation) packed in a static HTML."""
    return [umsgpack.unpackb(base64.b64decode(blob)) for blob in _COMMAND.findall(html)]


@pytest.fixture
def write_arm_run():
    """``write_arm_run(run_dir, seeds=(0, 3), cycles=(0, 9), n=100) -> run_dir``: a synthetic two-link arm run."""
    return _write_arm_run


@pytest.fixture
def write_walker_run():
    """``write_walker_run(run_dir, cycles=(0, 4), n=80) -> run_dir``: a synthetic walker run (URDF beside run_dir)."""
    return _write_walker_run


@pytest.fixture
def arm_run(tmp_path) -> Path:
    """Two saved seeds (0, 3) and cycles (0, 9) of the two-link arm, 100 samples of 0.02 s each."""
    return _write_arm_run(tmp_path / "arm_run")


@pytest.fixture
def walker_run(tmp_path) -> Path:
    """One saved seed (7) and cycles (0, 4) of the test walker, with stance feet."""
    return _write_walker_run(tmp_path / "walker" / "run")


@pytest.fixture
def scene_commands():
    """``scene_commands(html) -> list[dict]``: the meshcat commands packed in a static HTML file."""
    return _scene_commands

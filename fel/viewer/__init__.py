"""Browser viewer: watch a run's rollouts through meshcat, served live or packed into one offline HTML file.

Data flow: run folder (``config.yaml``, ``rollouts.npz``, written by ``fel run``) -> :class:`RunRollouts`
-> :func:`select_rollout` (one seed, some cycles) -> :class:`RobotScene` (Pinocchio model + URDF visuals)
-> meshcat scene: the actual motion ``q`` solid in the URDF colours, the desired motion ``q_d`` (the primitive's
forward trajectory) as a translucent green ghost, on top of it or beside it -> one meshcat ``Animation`` frame per saved
sample, played at real time in a loop -> a meshcat server (:func:`serve_run`) or a self-contained HTML file
(:func:`write_viewer_html`). :class:`LiveView` shows a running simulation, throttled.

Walkers (rollouts with ``stance_foot``) get a floor at z = 0 with a 0.5 m grid, the stance foot marked by a red sphere,
and each cycle shifted along x so that its mean base position is at x = 0 (the base still moves within a cycle).

Modules, each importing only those above it in this list:

- ``errors``: :class:`ViewerError`, :class:`PortBusyError` (both :class:`fel.errors.FelError`); ``shared_assets``:
  a page's meshcat library and meshes moved into files that pages share (a sweep's points);
- ``run_folder``: reading a run folder, the robot resolved by
  :func:`fel.model.urdf.resolve_urdf`; seed/cycle selection;
- ``scene``: :class:`RobotScene` and drawing (robot, ghost, floor, stance marker, camera);
- ``animation``: :func:`show_rollout`, :class:`Playback`;
- ``html``: the offline scene and :func:`write_viewer_html`; ``server``: :class:`MeshcatServer`, :func:`serve_run`;
- ``live``: :class:`LiveView`;
- ``command``: the ``fel view`` subcommand.

Pinocchio and meshcat are imported in this package only (besides the robot layer). The names below load their module
on first use, so ``import fel.viewer`` (and the ``fel view`` parser) costs nothing until the viewer is used.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING

if TYPE_CHECKING:  # the names of _EXPORTS, for type checkers (``X as X``: an explicit re-export)
    from fel.viewer.animation import Playback as Playback
    from fel.viewer.animation import show_rollout as show_rollout
    from fel.viewer.errors import PortBusyError as PortBusyError
    from fel.viewer.errors import ViewerError as ViewerError
    from fel.viewer.html import offline_visualizer as offline_visualizer
    from fel.viewer.html import write_viewer_html as write_viewer_html
    from fel.viewer.live import LiveView as LiveView
    from fel.viewer.run_folder import RunRollouts as RunRollouts
    from fel.viewer.run_folder import Selection as Selection
    from fel.viewer.run_folder import load_run as load_run
    from fel.viewer.run_folder import select_rollout as select_rollout
    from fel.viewer.scene import DESIRED_MODES as DESIRED_MODES
    from fel.viewer.scene import ROOT as ROOT
    from fel.viewer.scene import RobotScene as RobotScene
    from fel.viewer.server import MeshcatServer as MeshcatServer
    from fel.viewer.server import serve_run as serve_run
    from fel.viewer.server import start_server as start_server

_EXPORTS = {
    "DESIRED_MODES": "scene",
    "LiveView": "live",
    "MeshcatServer": "server",
    "Playback": "animation",
    "PortBusyError": "errors",
    "ROOT": "scene",
    "RobotScene": "scene",
    "RunRollouts": "run_folder",
    "Selection": "run_folder",
    "ViewerError": "errors",
    "load_run": "run_folder",
    "offline_visualizer": "html",
    "select_rollout": "run_folder",
    "serve_run": "server",
    "show_rollout": "animation",
    "start_server": "server",
    "write_viewer_html": "html",
}

__all__ = sorted(_EXPORTS)


def __getattr__(name: str):
    module = _EXPORTS.get(name)
    if module is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(importlib.import_module(f"{__name__}.{module}"), name)
    globals()[name] = value  # later lookups skip this function
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))

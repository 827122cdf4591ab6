"""Live view of a running simulation: poses streamed to a meshcat server, throttled so drawing costs little.

:class:`LiveView` draws the robot once, then sends only transforms (through :class:`_TransformPipe`, which does not
wait for each answer) and drops frames: the simulation never waits for the browser.
"""

from __future__ import annotations

import logging
import math
import os
import time
from collections.abc import Iterable, Sequence

import numpy as np
import umsgpack
import zmq

from fel.viewer.errors import ViewerError
from fel.viewer.scene import (
    FLOOR_GRID_M,
    ROOT,
    RobotScene,
    check_desired,
    draw_floor,
    draw_robots,
    draw_stance_marker,
    frame_content,
)
from fel.viewer.server import MeshcatServer, start_server

_log = logging.getLogger(__name__)

_clock = time.perf_counter
_F64 = np.dtype([("tag", "u1"), ("value", ">f8")])  # a msgpack float 64: 0xcb, then 8 big-endian bytes


class _TransformPipe:
    """Sends meshcat set_transform commands without waiting for each answer (a DEALER socket to the server's REP).

    A blocking REQ round trip spends nearly all its time waiting for the server; here a frame's commands go out back
    to back and the answers are collected later. A command is packed as
    ``umsgpack.packb(SetTransform(matrix, path).lower())`` would pack it, without building the command objects.
    """

    def __init__(self, zmq_url: str, stale_s: float = 10.0):
        self.zmq_url = zmq_url
        self._socket: zmq.Socket[bytes] = zmq.Context.instance().socket(zmq.DEALER)
        self._socket.setsockopt(zmq.LINGER, 0)
        self._socket.connect(zmq_url)
        self._stale_s = stale_s
        self._prefixes: dict[str, tuple[bytes, bytes]] = {}
        self.pending = 0  # commands sent and not answered yet
        self._waiting_since: float | None = None  # [s] on _clock: when answers stopped coming

    def _prefix(self, path: str) -> tuple[bytes, bytes]:
        if path not in self._prefixes:
            head = (
                b"\x83" + umsgpack.packb("type") + umsgpack.packb("set_transform") + umsgpack.packb("path")
                + umsgpack.packb(path) + umsgpack.packb("matrix") + b"\xdc\x00\x10"
            )
            self._prefixes[path] = (path.encode("utf-8"), head)
        return self._prefixes[path]

    @staticmethod
    def pack(head: bytes, matrix: np.ndarray) -> bytes:
        floats = np.empty(16, dtype=_F64)
        floats["tag"] = 0xCB
        floats["value"] = np.asarray(matrix, dtype=float).T.reshape(16)  # column-major, as three.js reads it
        return head + floats.tobytes()

    def collect(self) -> int:
        """Take the answers that arrived; returns how many are still missing. Raises ViewerError on a stale server."""
        while self.pending:
            try:
                self._socket.recv_multipart(zmq.NOBLOCK)
            except zmq.Again:
                break
            self.pending -= 1
            self._waiting_since = None
        if self.pending:
            now = _clock()
            if self._waiting_since is None:
                self._waiting_since = now
            elif now - self._waiting_since > self._stale_s:
                raise ViewerError(
                    f"the meshcat server at {self.zmq_url} stopped answering ({self.pending} commands unanswered)"
                )
        return self.pending

    def send(self, path: str, matrix: np.ndarray) -> None:
        path_bytes, head = self._prefix(path)
        try:
            self._socket.send_multipart([b"", b"set_transform", path_bytes, self.pack(head, matrix)], zmq.NOBLOCK)
        except zmq.ZMQError as exc:
            raise ViewerError(f"cannot send to the meshcat server at {self.zmq_url}: {exc}") from exc
        self.pending += 1

    def close(self) -> None:
        self._socket.close(0)


class LiveView:
    """Show a running simulation in a browser, dropping frames so it costs at most ``max_overhead`` of the run time.

    Call :meth:`show` every control step: while the last drawn frame is more recent than the throttle interval the
    call is one clock read and returns False. The interval is ``max(min_interval_s, cost / max_overhead)``, cost being
    the wall time the last drawn frame took here, so slow scenes (many meshes) draw less often. Frames are also
    dropped while the server has not yet answered for more than ``4`` frames (a slow browser or server).

    Args:
        urdf, package_dirs, root_joint: the robot, as in the config's ``robot`` section (``urdf`` may be
            ``example-robot-data:<name>``).
        min_interval_s: least wall time between drawn frames [s] (1/30 s: 30 frames per second at most).
        contact_frames: the walker's foot frames; when given, a floor is drawn, the view follows the base and
            ``show(..., stance_foot=i)`` marks ``contact_frames[i]``.
        desired: "ghost", "beside" or "none".
        port, host: the web port (None: first free from 7000) and bind address of the server started here.
        max_overhead: the largest fraction of wall time spent drawing (0.03).
        server: an already running :class:`MeshcatServer` to draw on (then it is not closed here).

    A server that dies or stops answering ends the live view with one warning in the log; the simulation goes on.
    """

    def __init__(
        self,
        urdf: str | os.PathLike,
        package_dirs: Iterable[str | os.PathLike] = (),
        root_joint=None,
        min_interval_s: float = 1.0 / 30,
        *,
        contact_frames: Sequence[str] = (),
        desired: str = "ghost",
        port: int | None = None,
        host: str = "127.0.0.1",
        max_overhead: float = 0.03,
        server: MeshcatServer | None = None,
    ):
        if min_interval_s < 0:
            raise ViewerError(f"min_interval_s must be >= 0, got {min_interval_s}")
        if not 0 < max_overhead <= 1:
            raise ViewerError(f"max_overhead must be in (0, 1], got {max_overhead}")
        check_desired(desired)
        self.min_interval_s = float(min_interval_s)
        self.max_overhead = float(max_overhead)
        self.desired = desired
        self._next_s = math.inf  # no drawing until the scene is up
        self._pipe = None
        self._robot = RobotScene(urdf, package_dirs, root_joint)
        self._contact_ids = [self._robot.frame_id(name) for name in contact_frames]
        self._owns_server = server is None
        self._server = server or start_server(port, host)
        try:
            self._vis = self._server.visualizer(timeout_s=10.0)
            self._actual, self._ghost = self._draw_scene()
            self._pipe = _TransformPipe(self._server.zmq_url)
        except BaseException:
            self.close()
            raise
        self._max_pending = 4 * (len(self._actual) + len(self._ghost) + 2)
        self._next_s = 0.0
        self._shift: np.ndarray | None = None  # [m] applied to ROOT so that the robot is in the camera's view
        self._floor_x = 0.0
        self._ghost_offset_x: float | None = None  # [m] desired="beside": the ghost's shift along x
        self.frames_drawn = 0
        self.draw_time_s = 0.0  # wall time spent in drawn frames [s]
        self.last_frame_cost_s = 0.0

    def _draw_scene(self) -> tuple[list, list]:
        """Put the robot, its ghost and (walkers) the marker and the floor on the server; returns the node paths."""
        vis = self._vis
        actual, ghost = draw_robots(vis, self._robot, ghost=self.desired != "none")
        if self._contact_ids:
            draw_stance_marker(vis)
            draw_floor(vis, (-10.0, 10.0))
        return actual, ghost

    @property
    def url(self) -> str:
        return self._server.web_url

    def show(self, q, q_desired=None, stance_foot: int | None = None) -> bool:
        """Draw configuration q (nq,) and the desired q_desired (nq,) unless throttled; True when drawn.

        ``stance_foot`` (walkers) is an index into ``contact_frames``: that foot is marked; None hides the marker.
        """
        if _clock() < self._next_s:
            return False
        return self._draw(q, q_desired, stance_foot)

    def _draw(self, q, q_desired, stance_foot) -> bool:
        now = _clock()
        q, q_desired = self._checked(q, q_desired)
        try:
            if self._pipe.collect() > self._max_pending:  # the server is behind: drop this frame
                self._next_s = now + self.min_interval_s
                return False
            self._send_frame(q, q_desired, stance_foot)
        except ViewerError as exc:
            _log.warning("live view stopped: %s", exc)
            self._next_s = math.inf
            return False
        cost = _clock() - now
        self.frames_drawn += 1
        self.draw_time_s += cost
        self.last_frame_cost_s = cost
        self._next_s = now + max(self.min_interval_s, cost / self.max_overhead)
        return True

    def _checked(self, q, q_desired) -> tuple[np.ndarray, np.ndarray | None]:
        nq = self._robot.coordinates.size  # fel's configuration (a continuous joint's angle is one entry)
        q = np.asarray(q, dtype=float).reshape(-1)
        if q.shape != (nq,):
            raise ValueError(f"Expected q with {nq} elements, got {q.size}")
        if q_desired is not None:
            q_desired = np.asarray(q_desired, dtype=float).reshape(-1)
            if q_desired.shape != q.shape:
                raise ValueError(f"Expected q_desired with {q.size} elements, got {q_desired.size}")
        return q, q_desired

    def _send_frame(self, q: np.ndarray, q_desired: np.ndarray | None, stance_foot: int | None) -> None:
        robot = self._robot
        visuals, feet, base = robot.placements(q, self._contact_ids)
        walker = bool(self._contact_ids)
        if self._shift is None:  # frame the robot as it is at the first drawn step
            lo, hi = robot.bounds(visuals)
            lo, hi = lo - 0.4, hi + 0.4  # room for the motion to come
            if walker:
                lo[2] = min(lo[2], 0.0)
            self._shift = frame_content(self._vis, lo, hi, walker) + [base[0], 0.0, 0.0]  # walkers: base-relative
        self._send_all(self._actual, visuals)
        if self._ghost and q_desired is not None:
            ghost = robot.placements(q_desired)[0]
            if self.desired == "beside":
                if self._ghost_offset_x is None:
                    lo, hi = robot.bounds(visuals)
                    self._ghost_offset_x = float(hi[0] - lo[0]) + 0.6
                ghost[:, 0, 3] += self._ghost_offset_x
            self._send_all(self._ghost, ghost)
        if walker:
            self._send_walker(feet, base, stance_foot)

    def _send_all(self, paths: list, placements: np.ndarray) -> None:
        for path, placement in zip(paths, placements):
            if path is not None:
                self._pipe.send(path, placement)

    def _send_walker(self, feet: np.ndarray, base: np.ndarray, stance_foot: int | None) -> None:
        """Move the stance marker to the stance foot (out of sight without one) and the view along with the base."""
        pipe = self._pipe
        marker = np.eye(4)
        if stance_foot is not None and 0 <= int(stance_foot) < len(self._contact_ids):
            marker[:3, 3] = feet[int(stance_foot)]
        else:
            marker[2, 3] = -100.0  # no stance foot: out of sight below the floor
        pipe.send(f"{ROOT}/stance_foot", marker)
        move = np.eye(4)
        move[:3, 3] = self._shift - [base[0], 0.0, 0.0]
        pipe.send(ROOT, move)  # the view follows the base along x
        if abs(base[0] - self._floor_x) > 5.0:  # keep the 20 m floor under the walker, on its grid
            self._floor_x = round(base[0] / FLOOR_GRID_M) * FLOOR_GRID_M
            move = np.eye(4)
            move[0, 3] = self._floor_x
            pipe.send(f"{ROOT}/floor", move)

    def close(self) -> None:
        """Stop drawing; stop the server if this LiveView started it."""
        self._next_s = math.inf
        if self._pipe is not None:
            self._pipe.close()
            self._pipe = None
        if getattr(self, "_server", None) is not None and self._owns_server:
            self._server.close()

    def __enter__(self) -> LiveView:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

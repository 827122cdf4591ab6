"""The meshcat server: a subprocess serving the browser (web port) and this process (zmq port), and a run played on it.

:func:`start_server` starts one on the first free web port from 7000 (or a given one), :func:`serve_run` plays a run
folder's saved rollout on it in a loop. The server ends with :meth:`MeshcatServer.close`, at interpreter exit, or by
itself when the process that started it is gone.
"""

from __future__ import annotations

import atexit
import logging
import os
import queue
import socket
import subprocess
import sys
import threading
import time
from collections.abc import Iterable

import zmq

from fel.viewer._meshcat import ViewerWindow, meshcat
from fel.viewer.animation import Playback, check_joint_names, show_rollout
from fel.viewer.errors import PortBusyError, ViewerError
from fel.viewer.run_folder import RunRollouts, Selection, load_run, select_rollout
from fel.viewer.scene import RobotScene

_log = logging.getLogger(__name__)


_SERVER_CODE = r"""
import os, sys
parent = os.getppid()
from meshcat.servers.zmqserver import ZMQWebSocketBridge
import tornado.ioloop
port, host = int(sys.argv[1]), sys.argv[2]
try:
    bridge = ZMQWebSocketBridge(host=host, port=port if port > 0 else None)
except OSError as exc:
    print("fel_error=port_busy " + str(exc), flush=True)
    sys.exit(3)
print("zmq_url=" + bridge.zmq_url, flush=True)
print("web_url=" + bridge.web_url, flush=True)
def watch_parent():  # end with the process that started us, even if it was killed
    if os.getppid() != parent:
        tornado.ioloop.IOLoop.current().stop()
tornado.ioloop.PeriodicCallback(watch_parent, 500).start()
try:
    bridge.run()
except KeyboardInterrupt:
    pass
"""


class _ServerWindow(ViewerWindow):
    """meshcat's ViewerWindow for a server we started: no printing, and a timeout instead of a hang."""

    def __init__(self, zmq_url: str, web_url: str, timeout_s: float):
        self.server_proc = None
        self.zmq_url = zmq_url
        self.web_url = web_url
        self._timeout_ms = int(timeout_s * 1000)
        self.connect_zmq()

    def connect_zmq(self) -> None:
        self.zmq_socket = self.context.socket(zmq.REQ)
        self.zmq_socket.setsockopt(zmq.LINGER, 0)
        self.zmq_socket.setsockopt(zmq.RCVTIMEO, self._timeout_ms)
        self.zmq_socket.setsockopt(zmq.SNDTIMEO, self._timeout_ms)
        self.zmq_socket.connect(self.zmq_url)

    def _answer(self, call):
        try:
            return call()
        except zmq.ZMQError as exc:  # zmq.Again on a timeout; the REQ socket is unusable afterwards
            self.zmq_socket.close(0)
            self.connect_zmq()
            raise ViewerError(f"the meshcat server at {self.zmq_url} did not answer: {exc}") from exc

    def send(self, command) -> None:
        self._answer(lambda: ViewerWindow.send(self, command))

    def get_scene(self) -> str:
        return self._answer(lambda: ViewerWindow.get_scene(self))

    def close(self) -> None:
        self.zmq_socket.close(0)


class MeshcatServer:
    """A meshcat server subprocess (web port for the browser, zmq port for this process). Use as a context manager.

    It ends with :meth:`close`, at interpreter exit, or by itself when the process that started it is gone.
    """

    def __init__(self, process: subprocess.Popen, zmq_url: str, web_url: str, output: queue.Queue):
        self.process = process
        self.zmq_url = zmq_url
        self.web_url = web_url
        self.port = int(web_url.rsplit(":", 1)[1].split("/")[0])
        self._output = output
        self._windows: list[_ServerWindow] = []
        atexit.register(self.close)

    @property
    def alive(self) -> bool:
        return self.process.poll() is None

    def visualizer(self, timeout_s: float = 10.0) -> meshcat.Visualizer:
        window = _ServerWindow(self.zmq_url, self.web_url, timeout_s)
        self._windows.append(window)
        return meshcat.Visualizer(window=window)

    def close(self) -> None:
        for window in self._windows:
            window.close()
        self._windows.clear()
        if self.process.poll() is None:
            self.process.terminate()
            try:
                self.process.wait(timeout=5)
            except subprocess.TimeoutExpired:
                self.process.kill()
                self.process.wait()
            _log.debug("meshcat server %d stopped", self.process.pid)
        atexit.unregister(self.close)

    def __enter__(self) -> MeshcatServer:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def _pump(stream, lines: queue.Queue) -> None:
    for raw in iter(stream.readline, b""):
        line = raw.decode("utf-8", "replace").rstrip()
        lines.put(line)
        _log.debug("meshcat server: %s", line)
    stream.close()
    lines.put(None)


def start_server(port: int | None = None, host: str = "127.0.0.1", timeout_s: float = 30.0) -> MeshcatServer:
    """Start a meshcat server on web port ``port`` (None: the first free from 7000) bound to ``host``.

    Raises PortBusyError when ``port`` is taken, ViewerError when the server does not come up.
    """
    if port is not None and not 0 < int(port) < 65536:
        raise ViewerError(f"port {port} is out of range: use 1-65535 (meshcat's default is 7000)")
    _check_host(host)
    process = subprocess.Popen(
        [sys.executable, "-u", "-c", _SERVER_CODE, str(int(port or 0)), host],
        stdin=subprocess.DEVNULL,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        start_new_session=True,  # Ctrl-C reaches only us; we stop the server ourselves
    )
    lines: queue.Queue = queue.Queue()
    threading.Thread(target=_pump, args=(process.stdout, lines), daemon=True, name="meshcat-server-output").start()
    urls = _wait_for_urls(process, lines, port, host, timeout_s)
    server = MeshcatServer(process, urls["zmq_url"], urls["web_url"], lines)
    _log.info("meshcat server %d: %s (zmq %s)", process.pid, server.web_url, server.zmq_url)
    return server


def _check_host(host: str) -> None:
    """``host`` must name an address of this machine that a server can listen on (ViewerError otherwise)."""
    fix = "use --host 127.0.0.1 (this machine only) or --host 0.0.0.0 (every interface)"
    try:
        infos = socket.getaddrinfo(host, None, type=socket.SOCK_STREAM)
    except (OSError, UnicodeError, ValueError) as exc:
        raise ViewerError(f"--host {host!r} is not a host name or address ({exc}); {fix}") from None
    family, _, _, _, address = infos[0]
    try:
        with socket.socket(family, socket.SOCK_STREAM) as probe:
            probe.bind((address[0], 0))
    except OSError as exc:
        raise ViewerError(f"--host {host!r} ({address[0]}) is not an address of this machine to listen on "
                          f"({exc.strerror or exc}); {fix}") from None


def _wait_for_urls(process: subprocess.Popen, lines: queue.Queue, port: int | None, host: str,
                   timeout_s: float) -> dict[str, str]:
    """The zmq and web URLs the server prints when it is up; raises (and reaps it) when it fails or takes too long."""
    urls: dict[str, str] = {}
    seen: list[str] = []
    deadline = time.monotonic() + timeout_s
    while len(urls) < 2:
        try:
            line = lines.get(timeout=max(0.0, deadline - time.monotonic()))
        except queue.Empty:
            process.kill()
            process.wait()
            raise ViewerError(
                f"the meshcat server did not start within {timeout_s:.0f} s; it said: {' | '.join(seen[-5:])}"
            ) from None
        if line is None:
            process.wait()
            busy = [s for s in seen if s.startswith("fel_error=port_busy")]
            if busy:
                raise PortBusyError(int(port or 0), host, busy[0].split(" ", 1)[-1])
            raise ViewerError(f"the meshcat server exited with code {process.returncode}: {' | '.join(seen[-5:])}")
        seen.append(line)
        for key in ("zmq_url", "web_url"):
            if line.startswith(key + "="):
                urls[key] = line.split("=", 1)[1]
    return urls


def serve_run(
    run_dir: str | os.PathLike,
    seed: int | None = None,
    cycles: Iterable[str | int] | None = ("first", "last"),
    *,
    port: int | None = None,
    host: str = "127.0.0.1",
    desired: str = "ghost",
) -> tuple[MeshcatServer, Playback, RunRollouts, Selection]:
    """Start a meshcat server playing the run's saved rollout in a loop. The caller closes the server.

    The run folder and the selection are checked before the server starts.
    """
    run = load_run(run_dir)
    selection = select_rollout(run, seed, cycles)
    robot = RobotScene(run.urdf, run.package_dirs, run.root_joint)
    check_joint_names(robot, run)
    server = start_server(port, host)
    try:
        playback = show_rollout(server.visualizer(timeout_s=60.0), run, selection, desired=desired, robot=robot)
    except BaseException:
        server.close()
        raise
    return server, playback, run, selection

"""The offline viewer: a run's rollout packed into one self-contained HTML file (no server, no network).

The scene is built without a server: the meshcat commands go through meshcat's own server code in this process, so
``static_html()`` returns what a real server would.
"""

from __future__ import annotations

import json
import logging
import os
import time
from collections.abc import Iterable
from pathlib import Path

import umsgpack

from fel.viewer._meshcat import SceneTree, ZMQWebSocketBridge, meshcat
from fel.viewer.animation import Playback, show_rollout
from fel.viewer.errors import ViewerError
from fel.viewer.run_folder import RunRollouts, Selection, load_run, select_rollout

_log = logging.getLogger(__name__)


class _Reply:
    def __init__(self):
        self.messages = []

    def send(self, message: bytes) -> None:
        self.messages.append(message)


class _OfflineWindow:
    """Stands in for meshcat's ViewerWindow: keeps the scene as meshcat's server does, in this process, no sockets.

    The commands go through meshcat's own server code (``ZMQWebSocketBridge.handle_zmq``), so ``static_html()``
    returns what a real server would.
    """

    def __init__(self):
        self._bridge = ZMQWebSocketBridge.__new__(ZMQWebSocketBridge)
        self._bridge.tree = SceneTree()
        self._bridge.websocket_pool = set()
        self._bridge.zmq_socket = self._reply = _Reply()
        self.web_url = None

    def _request(self, frames: list[bytes]) -> bytes:
        self._bridge.handle_zmq(frames)
        return self._reply.messages.pop()

    def send(self, command) -> None:
        data = command.lower()
        reply = self._request([data["type"].encode("utf-8"), data["path"].encode("utf-8"), umsgpack.packb(data)])
        if reply != b"ok":
            raise ViewerError(f"meshcat refused a {data['type']} command: {reply.decode('utf-8', 'replace')}")

    def get_scene(self) -> str:
        return self._request([b"get_scene"]).decode("utf-8")

    def close(self) -> None:
        pass


def offline_visualizer() -> meshcat.Visualizer:
    """A meshcat Visualizer without a server, for building a scene and calling ``static_html()`` on it."""
    return meshcat.Visualizer(window=_OfflineWindow())


def _caption_html(run: RunRollouts, selection: Selection, playback: Playback, desired: str,
                  title: str | None = None) -> str:
    legend = "solid: actual motion q"
    if desired != "none":
        legend += f"; translucent green{' (beside it)' if desired == 'beside' else ''}: desired motion q_d"
    if run.is_walker:
        legend += "; red sphere: stance foot"
    head = f"{title or run.run_dir.name} - seed {selection.seed} - {legend}"
    data = json.dumps({"head": head, "segments": playback.segments}).replace("</", "<\\/")
    return f"""
<div id="fel-caption" style="position:absolute;left:8px;bottom:8px;max-width:70vw;padding:4px 8px;
  font:13px sans-serif;color:#222;background:rgba(255,255,255,0.75);border-radius:4px;pointer-events:none"></div>
<script>
(function () {{
  var info = {data};
  var el = document.getElementById("fel-caption");
  var shown = null;
  function update() {{
    var t = (typeof viewer !== "undefined" && viewer.animator) ? viewer.animator.time : 0, now = "";
    info.segments.forEach(function (s) {{ if (t >= s[1] && t < s[2] + 1e-9) now = s[0]; }});
    var text = info.head + (now ? "  |  now: " + now : "");
    if (text !== shown) {{ el.textContent = text; shown = text; }}
    requestAnimationFrame(update);
  }}
  update();
}})();
</script>
"""


def _write_atomically(path: Path, text: str) -> None:
    """Write through a ``.partial`` file, so that a reader never sees half a page; a failed write leaves neither."""
    if path.is_dir():
        raise ViewerError(f"{path} is a folder: give the HTML file's name, e.g. {path / 'viewer.html'}")
    path.parent.mkdir(parents=True, exist_ok=True)
    partial = path.with_name(path.name + ".partial")
    try:
        partial.write_text(text, encoding="utf-8")
        partial.replace(path)
    finally:
        partial.unlink(missing_ok=True)


def write_viewer_html(
    run_dir: str | os.PathLike,
    html_path: str | os.PathLike | None = None,
    seed: int | None = None,
    cycles: Iterable[str | int] | None = ("first", "last"),
    *,
    desired: str = "ghost",
    title: str | None = None,
    shared_assets: str | os.PathLike | None = None,
) -> Path:
    """Write one self-contained HTML file (no external loads) that plays the run's saved rollout in a loop; with
    ``shared_assets``, a page that loads meshcat's library and the robot's meshes from files in that folder, which
    other pages of the same robot share (:mod:`fel.viewer.shared_assets`; a sweep's points).

    Args:
        run_dir: the run folder written by ``fel run``.
        html_path: where to write; default ``run_dir/viewer.html``.
        seed: a saved seed; default the first saved.
        cycles: "first", "last" and/or saved cycle indices, played in this order; None: every saved cycle.
        desired: "ghost", "beside" or "none" (see DESIRED_MODES).
        title: the run's name in the caption; default the run folder's name.
        shared_assets: a folder for the shared files (made if missing), or None for one self-contained file.

    Returns the path written. Raises ViewerError (message says what to fix) for a bad folder or selection.
    """
    run = load_run(run_dir)
    selection = select_rollout(run, seed, cycles)
    html_path = Path(html_path) if html_path is not None else run.run_dir / "viewer.html"
    started = time.perf_counter()
    vis = offline_visualizer()
    playback = show_rollout(vis, run, selection, desired=desired)
    html = vis.static_html()
    caption = _caption_html(run, selection, playback, desired, title)
    html = html.replace("</body>", caption + "</body>", 1) if "</body>" in html else html + caption
    if shared_assets is not None:
        from fel.viewer.shared_assets import share_assets

        html = share_assets(html, html_path, Path(shared_assets))
    _write_atomically(html_path, html)
    _log.info(
        "wrote %s (%.1f MB, %d frames, %.2f s to build)",
        html_path, html_path.stat().st_size / 1e6, playback.n_frames, time.perf_counter() - started,
    )
    return html_path

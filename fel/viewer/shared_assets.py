"""A viewer page's large pieces moved into files that pages of the same robot share (a sweep's points).

meshcat's static page holds its JavaScript library (``main.min.js``, about 0.85 MB) and one ``fetch`` of a base64
``data:`` URL per drawing command; a robot's meshes are a few of those commands and most of the page (the Z1: about
12 MB of 12.8). :func:`share_assets` writes the library and every ``set_object`` command (a geometry) of at least
``SHARED_BYTES`` into content-addressed files of a folder (``<sha256 prefix>.js``, hashed without meshcat's uuids,
which are new for every page; written only if missing, through a ``.partial`` file), and the page loads them with
``<script src>`` from a path relative to itself. The animation, the transforms and the caption stay in the page: a
page whose robot is drawn by another page already written costs only those.

A shared file is a classic script, which a browser loads from ``file://`` as from a server: the library as it is, a
command as ``(window.felAssets = window.felAssets || {})["<name>"] = "<base64>";``. The page's own script still
decodes each command in order, now from ``felAssets`` instead of its inline text.
"""

from __future__ import annotations

import base64
import hashlib
import os
import re
from pathlib import Path

SHARED_BYTES = 16_384  # a drawing command of at least this many base64 characters goes into a shared file
_COMMAND = re.compile(r'fetch\("data:application/octet-binary;base64,([A-Za-z0-9+/=]*)"\)')
_UUID = re.compile(rb"[0-9a-f]{8}-[0-9a-f]{4}-[0-9a-f]{4}-[0-9a-f]{4}-[0-9a-f]{12}")  # meshcat's, new per page
_LIBRARY = re.compile(r"<script>\s*(.*?)\s*</script>", re.DOTALL)  # the page's first script: meshcat's library


def share_assets(html: str, page: Path, assets: Path) -> str:
    """``html`` (meshcat's static page, to be written at ``page``) with meshcat's library and its large drawing
    commands moved into ``assets`` (module docstring); raises ValueError if the page is not laid out as meshcat
    writes it."""
    library = _LIBRARY.search(html)
    if library is None or "MeshCat" not in library.group(1):
        raise ValueError("the page does not start with meshcat's library script; cannot share its assets")
    assets.mkdir(parents=True, exist_ok=True)
    where = Path(os.path.relpath(assets.resolve(), page.parent.resolve())).as_posix()
    sources = [f"{where}/{_write(assets, library.group(1))}"]

    used: set[str] = set()

    def shared(match: re.Match[str]) -> str:
        data = match.group(1)
        if len(data) < SHARED_BYTES or b"set_object" not in base64.b64decode(data[:88]):  # its msgpack "type"
            return match.group(0)
        name = _name(_UUID.sub(b"", base64.b64decode(data)))  # the same geometry in another page: the same file
        if name in used:  # twice in this page: its own file, so that no two objects of the page share a uuid
            name = _name(data.encode("ascii"))
        used.add(name)
        file = _write(assets, f'(window.felAssets = window.felAssets || {{}})["{name}"] = "{data}";\n', name)
        sources.append(f"{where}/{file}")
        return f'fetch("data:application/octet-binary;base64," + window.felAssets["{name}"])'

    rest = _COMMAND.sub(shared, html[library.end():])
    tags = "".join(f'<script src="{source}"></script>' for source in sources)
    return html[:library.start()] + tags + rest


def _name(content: bytes) -> str:
    return hashlib.sha256(content).hexdigest()[:24]


def _write(assets: Path, text: str, name: str | None = None) -> str:
    """Write ``text`` as ``assets/<name>.js`` unless it is there (``name``: its content hash by default)."""
    name = name or _name(text.encode("utf-8"))
    path = assets / f"{name}.js"
    if not path.is_file():
        partial = assets / f".{name}.js.{os.getpid()}.partial"
        try:
            partial.write_text(text, encoding="utf-8")
            partial.replace(path)
        finally:
            partial.unlink(missing_ok=True)
    return path.name

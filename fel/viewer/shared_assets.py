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

A file's name is the hash of what it must hold, so whether it is whole can be told from the file alone
(:func:`asset_problem`): a file that is not (truncated, edited) is written again, a symbolic link in its place is
replaced by a file (the assets folder itself must not be a link), and :func:`page_asset_problem` says what is wrong
with the shared files a written page loads (a sweep checks it before it takes a point as done).
"""

from __future__ import annotations

import base64
import hashlib
import os
import re
from pathlib import Path

from fel.viewer.errors import ViewerError

SHARED_BYTES = 16_384  # a drawing command of at least this many base64 characters goes into a shared file
_COMMAND = re.compile(r'fetch\("data:application/octet-binary;base64,([A-Za-z0-9+/=]*)"\)')
_UUID = re.compile(rb"[0-9a-f]{8}-[0-9a-f]{4}-[0-9a-f]{4}-[0-9a-f]{4}-[0-9a-f]{12}")  # meshcat's, new per page
_LIBRARY = re.compile(r"<script>\s*(.*?)\s*</script>", re.DOTALL)  # the page's first script: meshcat's library
_SHARED_COMMAND = re.compile(r'\(window\.felAssets = window\.felAssets \|\| \{\}\)\["([0-9a-f]{24})"\] = '
                             r'"([A-Za-z0-9+/=]*)";\n')
_SOURCE = re.compile(r'<script src="([^"]+)"></script>')


def share_assets(html: str, page: Path, assets: Path) -> str:
    """``html`` (meshcat's static page, to be written at ``page``) with meshcat's library and its large drawing
    commands moved into ``assets`` (module docstring); raises ValueError if the page is not laid out as meshcat
    writes it."""
    library = _LIBRARY.search(html)
    if library is None or "MeshCat" not in library.group(1):
        raise ValueError("the page does not start with meshcat's library script; cannot share its assets")
    if assets.is_symlink():
        raise ViewerError(f"{assets} is a symbolic link: fel writes a viewer page's shared files only into a folder of "
                          "its own; remove the link (the same command then writes the folder)")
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
    """Write ``text`` as ``assets/<name>.js`` unless it is there and whole (``name``: its content hash by default); a
    symbolic link there is replaced by the file."""
    name = name or _name(text.encode("utf-8"))
    path = assets / f"{name}.js"
    if path.is_symlink() or (path.exists() and asset_problem(path) is not None):
        path.unlink()
    if not path.is_file():
        partial = assets / f".{name}.js.{os.getpid()}.partial"
        try:
            partial.write_text(text, encoding="utf-8")
            partial.replace(path)
        finally:
            partial.unlink(missing_ok=True)
    return path.name


def asset_problem(path: Path) -> str | None:
    """Why the shared file ``path`` (``<name>.js``) is not whole, or None: the library must hash to its name, a
    drawing command must be the one line :func:`share_assets` writes whose data hash to its name."""
    if path.is_symlink() or not path.is_file():
        return "it is not a file" if path.exists() or path.is_symlink() else "it is missing"
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        return f"it cannot be read ({exc})"
    name = path.name[:-len(".js")]
    if _name(text.encode("utf-8")) == name:
        return None  # the library (or any file that hashes to its name)
    command = _SHARED_COMMAND.fullmatch(text)
    if command is None or command.group(1) != name:
        return "it is not whole (its content does not match its name)"
    data = command.group(2)
    try:
        decoded = base64.b64decode(data, validate=True)
    except ValueError:
        return "it is not whole (its data is not base64)"
    if name not in (_name(_UUID.sub(b"", decoded)), _name(data.encode("ascii"))):
        return "it is not whole (its data do not match its name)"
    return None


def page_asset_problem(page: Path, assets: Path) -> str | None:
    """What is wrong with the shared files the written page ``page`` loads from the folder ``assets``, or None (also
    for a self-contained page, which loads none)."""
    try:
        html = page.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        return f"its {page.name} cannot be read ({exc})"
    sources = _SOURCE.findall(html)
    if sources and assets.is_symlink():
        return f"{assets} is a symbolic link"
    for source in sources:
        path = (page.parent / source).resolve()
        if path.parent != assets.resolve():
            return f"its {page.name} loads {source}, which is not in {assets}"
        problem = asset_problem(page.parent / source)
        if problem:
            return f"the shared viewer file {assets.name}/{path.name} that its {page.name} loads: {problem}"
    return None

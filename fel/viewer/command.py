"""The ``fel view`` subcommand: watch a run folder's saved rollouts in a browser (meshcat), or write them to HTML.

``fel view RUN_DIR [--seed K] [--cycle first|last|N ...] [--html FILE] [--port P]``

Wiring into the main CLI::

    from fel.viewer.command import add_view_parser, run_view
    add_view_parser(subparsers)          # registers "view" and sets func=run_view
    ...
    return args.func(args)               # run_view(args) -> exit code

Exit codes: 0 done (or stopped with Ctrl-C), 1 the server died, 2 a usage error (missing run folder, a seed or
cycle that was not saved, a busy port, ...), printed as one line on stderr without a traceback.

This module imports the rest of the viewer (Pinocchio, meshcat) only when the command runs, so that registering the
subcommand costs nothing.
"""

from __future__ import annotations

import argparse
import signal
import sys
import threading
import time
from pathlib import Path

from fel.errors import FelError

EXIT_OK = 0
EXIT_SERVER_DIED = 1
EXIT_USAGE = 2

_DESCRIPTION = """\
Play the rollout saved in RUN_DIR (by `fel run`) in a browser: the actual motion of the robot solid, the desired
motion q_d of the primitive as a translucent green ghost (on top of it, or --desired beside), cycle after cycle in a
loop. By default the first and the last saved cycle of the first saved seed: before and after learning.
Without --html it starts a meshcat server, prints its URL and serves until Ctrl-C. Over ssh, forward the web port:
`ssh -L 7000:localhost:7000 HOST`, then open the printed URL locally. With --html FILE it writes one self-contained
HTML file instead (no server, no network), which any browser plays offline.
"""


def add_view_parser(subparsers) -> argparse.ArgumentParser:
    """Register the ``view`` subcommand on an argparse ``subparsers`` object; returns its parser."""
    parser = subparsers.add_parser(
        "view",
        help="watch a run's saved rollouts in a browser (meshcat), or write them to an offline HTML file",
        description=_DESCRIPTION,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("run_dir", type=Path, metavar="RUN_DIR", help="a run folder written by `fel run`")
    parser.add_argument("--seed", type=int, default=None, metavar="K", help="a saved seed (default: the first saved)")
    parser.add_argument(
        "--cycle",
        dest="cycles",
        nargs="+",
        action="extend",
        default=None,
        metavar="first|last|N",
        help="saved cycles to play, in order (default: first last)",
    )
    parser.add_argument(
        "--html", type=Path, default=None, metavar="FILE", help="write a static HTML file instead of serving"
    )
    parser.add_argument(
        "--port", type=int, default=None, metavar="P",
        help="web port of the meshcat server (default: first free from 7000)",
    )
    parser.add_argument(
        "--host", default="127.0.0.1",
        help="address the server binds (default 127.0.0.1; use ssh -L rather than 0.0.0.0)",
    )
    parser.add_argument(
        "--desired",
        choices=("ghost", "beside", "none"),
        default="ghost",
        help="draw the desired motion on top of the actual one (ghost), beside it, or not (default: ghost)",
    )
    parser.set_defaults(func=run_view)
    return parser


def _error(message: str) -> int:
    print(f"fel view: error: {message}", file=sys.stderr)
    return EXIT_USAGE


def _interrupt(signum, frame):
    raise KeyboardInterrupt


def run_view(args: argparse.Namespace) -> int:
    """Run ``fel view`` with parsed arguments; returns the exit code."""
    cycles = args.cycles if args.cycles else ("first", "last")
    if args.html is not None:
        return _write_html(args, cycles)
    from fel.viewer.server import serve_run  # pinocchio and meshcat load only when the command runs

    try:
        server, playback, run, selection = serve_run(
            args.run_dir, seed=args.seed, cycles=cycles, port=args.port, host=args.host, desired=args.desired
        )
    except FelError as exc:  # ViewerError (a bad folder or selection, a busy port, ...) is a FelError
        return _error(str(exc))
    try:
        legend = "solid = actual motion q"
        if args.desired != "none":
            legend += ", translucent green = desired motion q_d"
        if run.is_walker:
            legend += ", red sphere = stance foot"
        print(f"meshcat viewer of {run.run_dir} (seed {selection.seed}): open {server.web_url}")
        print(f"  {legend}")
        print(f"  plays in a loop, {playback.n_frames} frames at {playback.fps:g} fps: {playback.describe()}")
        print(f"  over ssh: ssh -L {server.port}:localhost:{server.port} HOST, then open the URL above locally")
        print("  press Ctrl-C to stop")
        sys.stdout.flush()
        if threading.current_thread() is threading.main_thread():  # `kill PID` stops it as Ctrl-C does
            signal.signal(signal.SIGTERM, _interrupt)
        while server.alive:
            time.sleep(0.5)
        print(f"fel view: error: the meshcat server exited (code {server.process.returncode})", file=sys.stderr)
        return EXIT_SERVER_DIED
    except KeyboardInterrupt:
        print("stopped")
        return EXIT_OK
    finally:
        server.close()


def _write_html(args: argparse.Namespace, cycles) -> int:
    from fel.viewer.html import write_viewer_html  # pinocchio and meshcat load only when the command runs

    try:
        path = write_viewer_html(args.run_dir, args.html, seed=args.seed, cycles=cycles, desired=args.desired)
    except FelError as exc:
        return _error(str(exc))
    except OSError as exc:
        return _error(f"cannot write {args.html}: {exc}")
    print(f"wrote {path} ({path.stat().st_size / 1e6:.1f} MB): open it in any browser, it plays offline")
    return EXIT_OK


def main(argv: list[str] | None = None) -> int:
    """``python -m fel.viewer.command RUN_DIR ...``: the subcommand on its own."""
    parser = argparse.ArgumentParser(prog="fel")
    subparsers = parser.add_subparsers(dest="command", required=True)
    add_view_parser(subparsers)
    args = parser.parse_args(["view", *(sys.argv[1:] if argv is None else argv)])
    return args.func(args)


if __name__ == "__main__":
    sys.exit(main())

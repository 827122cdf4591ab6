"""The ``fel`` command line: ``fel run CONFIG``, ``fel check CONFIG``, ``fel sweep CONFIG``, ``fel view RUN_DIR``,
``fel robots [TEXT]``.

Exit codes: 0 success; 1 the run finished but some seeds are not ``ok``: diverged, drifting, not learning or off
target (their ``status`` and ``status_reason`` in summary.json), or a refusal of the system after the run folder was
written; 2 bad input (config, URDF, arguments, destination) or a refusal of the system (a full disk, a read-only
folder), nothing written; 3 an internal error (a bug: the traceback is printed), nothing written; 130 interrupted
(Ctrl-C or SIGTERM). The precise promises, each with its test: docs/errors.md.
"""

from __future__ import annotations

import argparse
import datetime
import json
import logging
import sys
from pathlib import Path

from fel import __version__
from fel.cli_tables import joint_list, print_gain_report, print_table
from fel.config.core import load_config
from fel.errors import FelError
from fel.signals import quiet_closed_pipe, terminate_as_interrupt

log = logging.getLogger("fel")

EXIT_OK, EXIT_SEEDS_NOT_OK, EXIT_BAD_INPUT, EXIT_INTERNAL = 0, 1, 2, 3


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="fel", description="Feedback error learning for rhythmic motor primitives.")
    parser.add_argument("--version", action="version", version=f"fel {__version__}")
    parser.add_argument("-v", "--verbose", action="store_true", help="log progress details")
    commands = parser.add_subparsers(dest="command", required=True)

    run = commands.add_parser("run", help="run an experiment config and write a run folder")
    run.add_argument("config", help="experiment YAML, e.g. configs/arm.yaml")
    run.add_argument("--seeds", type=int, help="number of seeds (default: run.seeds of the config)")
    run.add_argument("--cycles", type=int, help="learning cycles per seed (default: run.cycles)")
    run.add_argument("--out", help="run folder to write (default: runs/<name>-<date>-<time>)")
    run.add_argument("--overwrite", action="store_true", help="replace the run folder if it exists")
    run.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                     help="override a config value, e.g. --set joints.elbow.kp=60 (repeatable)")
    run.add_argument("--jobs", type=int, help="worker processes (default: one per core, at most one per 5 seeds)")
    run.add_argument("--no-progress", action="store_true", help="no progress bar")
    run.add_argument("--no-viewer-html", action="store_true", help="do not write viewer.html into the run folder")
    run.add_argument("--view", action="store_true",
                     help="watch the first seed live in a browser (meshcat) while it learns (runs in one process)")

    check = commands.add_parser("check", help="validate a config against its URDF without simulating")
    check.add_argument("config")
    check.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE")
    check.add_argument("--suggest-gains", action="store_true",
                       help="print a YAML patch of kp, kd per role sized from the sampled loop (a fixed base) or the "
                            "linearized hybrid walk cycle (a PD walker), holding masses x0.7-x1.3 with a margin")

    _add_sweep_parser(commands)
    robots = commands.add_parser("robots", help="list the robots of example-robot-data by name, with their joints")
    robots.add_argument("contains", nargs="?", default="", help="only names containing this text, e.g. talos")

    from fel.viewer.command import add_view_parser

    add_view_parser(commands)
    return parser


def _add_sweep_parser(commands) -> None:
    sweep = commands.add_parser("sweep", help="run a config over a grid of values, many seeds each, resumable")
    sweep.add_argument("config", help="experiment YAML, e.g. configs/arm.yaml")
    sweep.add_argument("--grid", action="append", default=[], metavar="KEY=V1,V2,...", required=True,
                       help="a key and its values (read like --set); the points are the product of all --grid")
    sweep.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                       help="override a config value at every point (repeatable)")
    sweep.add_argument("--seeds", type=int, help="seeds per point (default: run.seeds of the config)")
    sweep.add_argument("--cycles", type=int, help="learning cycles per seed (default: run.cycles)")
    sweep.add_argument("--out", help="sweep folder (default: runs/<name>-sweep-<date>-<time>); the same command "
                                     "again resumes it")
    sweep.add_argument("--scheduler", default="local",
                       help="'local' (worker processes on this machine, the default) or a Dask scheduler's "
                            "address, tcp://HOST:PORT")
    sweep.add_argument("--jobs", type=int, help="local worker processes (default: one per core)")
    sweep.add_argument("--batch", type=int, help="seeds per task (default 10)")
    sweep.add_argument("--overwrite", action="store_true", help="discard the sweep folder's points and start over")
    sweep.add_argument("--no-progress", action="store_true", help="no progress bar")
    sweep.add_argument("--no-viewer-html", action="store_true", help="no viewer.html in the points' run folders")


def _positive(value: int | None, name: str) -> None:
    if value is not None and value < 1:
        raise FelError(f"{name} must be at least 1, got {value}")


def _load_and_validate(path: str, overrides: list[str], seeds: int | None = None, cycles: int | None = None):
    """The config and the experiment it builds (which loads the URDF and resolves every joint, frame, period and
    gain check): everything fails here, before anything runs or is written. The memory the run needs is estimated
    first, before the experiment allocates anything."""
    from fel.control.memory import check_memory
    from fel.runs.build import build_experiment

    config = load_config(path, overrides)
    check_memory(config, seeds, cycles)
    return config, build_experiment(config)


def command_check(args) -> int:
    """Every problem at once (fel.check.report), the sampled-loop table even when refused, and with
    ``--suggest-gains`` a patch of gains. Exit 2 if the config as it stands is refused."""
    from fel.check.report import inspect
    from fel.control.memory import check_memory
    from fel.experiment import FixedBaseExperiment
    from fel.plant.world import check_changes
    from fel.runs.build import build_experiment

    config = load_config(args.config, args.overrides)
    check_memory(config, None, None)
    experiment = build_experiment(config, check=False)
    check_changes(config, config.run.cycles)
    meshes = experiment.robot.mesh_problem()
    if meshes is not None:
        print(f"warning: {args.config}: {meshes}", file=sys.stderr)
    if config.walker is not None:
        return _check_walker(args, config, experiment)
    assert isinstance(experiment, FixedBaseExperiment)
    weights = experiment.initial_weights(config.run.seed)
    report = inspect(config, experiment.law, experiment.robot, experiment.primitive, *weights)
    verdict = f"REFUSED ({len(report.refusals)} problems, below)" if report.refused else "ok"
    print(f"{args.config}: {verdict} ({joint_list(config)})")
    print_gain_report(report, config)
    for error in report.refusals:
        print(f"error: {error}", file=sys.stderr)
    if args.suggest_gains:
        from fel.check.gains import patch_text, suggest_gains
        from fel.check.periodic import cycle_motion, cycle_plant

        law, robot = experiment.law, experiment.robot
        plant = None if config.plant.latency_steps else cycle_plant(
            law, robot, *cycle_motion(law, experiment.primitive, *weights, robot.nv), report.coupled.dt)
        suggestion = suggest_gains(report.coupled, report.loops, plant)
        print(patch_text(suggestion, config.control.rate_hz, len(report.coupled.labels)))
    return EXIT_BAD_INPUT if report.refused else EXIT_OK


def _check_walker(args, config, experiment) -> int:
    """``fel check`` of a walker: its sizes, actuators and stabilizer, a PD's hybrid cycle judged (refused when
    unstable) and with ``--suggest-gains`` its gains sized (fel.walker.pd_gains)."""
    from fel.errors import ConfigError
    from fel.walker import pd_gains
    from fel.walker.sizing import check_summary

    problem = pd_gains.scope_problem(experiment)
    if args.suggest_gains and problem:
        raise FelError(f"--suggest-gains sizes a fixed-base robot's PD roles or a PD walker's; not this walker: "
                       f"{problem}")
    lines, cycle = pd_gains.pd_cycle_lines(experiment)
    error = None
    if cycle is not None:
        try:
            pd_gains.check_pd_cycle(experiment, cycle)
        except ConfigError as exc:
            error = exc
    print(f"{args.config}: {'REFUSED (1 problem, below)' if error else 'ok'} ({joint_list(config)})")
    for line in check_summary(experiment) + lines:
        print(f"  {line}")
    if error is not None:
        print(f"error: {error}", file=sys.stderr)
    if args.suggest_gains and cycle is not None:
        print(pd_gains.walker_patch_text(pd_gains.suggest_walker_gains(cycle), config.control.rate_hz))
    return EXIT_BAD_INPUT if error else EXIT_OK


def command_robots(args) -> int:
    """Every URDF of example-robot-data, by the name ``robot.urdf: example-robot-data:NAME`` takes."""
    from fel.model.library import EXAMPLE_ROBOT_DATA, library_robots

    robots = [r for r in library_robots() if args.contains.lower() in r.name.lower()]
    for robot in robots:
        kinds = {t: robot.types.count(t) for t in dict.fromkeys(robot.types)}
        count = ", ".join(f"{n} {t}" for t, n in kinds.items()) or "no movable joint"
        print(f"{EXAMPLE_ROBOT_DATA}{robot.name}  ({count})")
        if robot.joints:
            print(f"    joints: {', '.join(robot.joints)}")
    print(f"{len(robots)} robots; use one as robot.urdf: {EXAMPLE_ROBOT_DATA}NAME (a continuous joint's "
          "coordinate is its angle [rad], as a revolute joint's)")
    return EXIT_OK


def command_run(args) -> int:
    from tqdm import tqdm

    from fel.experiment import check_save_cycles
    from fel.runs.output import reserve_run_folder, write_run_folder
    from fel.runs.runner import Timer, default_jobs, run_seeds

    _positive(args.seeds, "--seeds")
    _positive(args.cycles, "--cycles")
    _positive(args.jobs, "--jobs")
    config, experiment = _load_and_validate(args.config, args.overrides, args.seeds, args.cycles)
    n_seeds = args.seeds or config.run.seeds
    cycles = args.cycles or config.run.cycles
    if config.learning.skip_cycles >= cycles:
        raise FelError(f"--cycles {cycles} leaves no cycle to learn in (learning.skip_cycles = "
                       f"{config.learning.skip_cycles}); run more cycles")
    check_save_cycles(config, cycles)
    seeds = [config.run.seed + i for i in range(n_seeds)]
    jobs = 1 if args.view else (args.jobs or default_jobs(n_seeds))
    stamp = datetime.datetime.now().strftime("%Y%m%d-%H%M%S")
    out = Path(args.out) if args.out else Path("runs") / f"{config.name}-{stamp}"
    folder = reserve_run_folder(out, overwrite=args.overwrite, unique=not args.out)
    out = folder.path
    try:
        print(f"fel run {args.config}: {n_seeds} seeds x {cycles} cycles, {jobs} job(s) -> {out}")
        live = _live_view(experiment) if args.view else None
        bar = tqdm(total=n_seeds * cycles, unit="seed-cycle", disable=args.no_progress or None, file=sys.stderr)
        try:
            with Timer() as timer:
                result = run_seeds(config, seeds, cycles, jobs, bar.update, experiment=experiment,
                                   on_step=_first_seed(live) if live else None)
        finally:
            bar.close()
            if live is not None:
                live.close()
    except BaseException:
        folder.abandon()
        raise
    path = write_run_folder(result, config, folder, experiment=experiment, wall_s=timer.seconds,
                            viewer_html=not args.no_viewer_html,
                            metadata=dict(config_file=str(Path(args.config).resolve()), overrides=list(args.overrides),
                                          method=config.learning.method))
    args.written = path
    summary = json.loads((path / "summary.json").read_text())  # the table shows exactly what was written
    print_table(summary, config)
    print(f"wall {timer.seconds:.1f} s, {summary['control_steps']} control steps "
          f"({summary['control_steps'] / timer.seconds:,.0f} steps/s); results in {path}")
    if all(summary["diverged"]) and summary["cycles_simulated"] < cycles:
        print(f"every seed had diverged by cycle {summary['cycles_simulated'] - 1}: the run stopped there, "
              f"{summary['cycles_simulated']} of {cycles} cycles simulated", file=sys.stderr)
    return _report_status(summary, path)


def _report_status(summary: dict, path: Path) -> int:
    """Exit 1, with one stderr line per kind of failure, if any seed's status is not ``ok`` or ``still learning``
    (``PASSING``); the seeds still learning get a note."""
    from fel.experiment.result import PASSING, STATUSES, STOPPED

    failed = False
    for status in STATUSES[1:]:  # all but "ok"
        seeds = [s for s, x in zip(summary["seeds"], summary["status"]) if x == status]
        if seeds:
            failed = failed or status not in PASSING
            see = "divergence_reason" if status in STOPPED else "status_reason"
            verb = status if status in STOPPED else f"are {status}" if len(seeds) > 1 else f"is {status}"
            print(f"{'note' if status in PASSING else 'error'}: seeds {seeds} {verb} (see {see} in "
                  f"{path / 'summary.json'})", file=sys.stderr)
    return EXIT_SEEDS_NOT_OK if failed else EXIT_OK


def command_sweep(args) -> int:
    from fel.sweeps.grid import parse_grid
    from fel.sweeps.sweep import DEFAULT_BATCH, run_sweep

    for value, name in ((args.seeds, "--seeds"), (args.cycles, "--cycles"), (args.jobs, "--jobs"),
                        (args.batch, "--batch")):
        _positive(value, name)
    batch = DEFAULT_BATCH if args.batch is None else args.batch

    def written(out: Path) -> None:
        args.written = out

    try:
        outcome = run_sweep(args.config, parse_grid(args.grid), overrides=args.overrides, seeds=args.seeds,
                            cycles=args.cycles, scheduler=args.scheduler, out=args.out, jobs=args.jobs, batch=batch,
                            overwrite=args.overwrite, progress=not args.no_progress,
                            viewer_html=not args.no_viewer_html, echo=print, on_written=written)
    except KeyboardInterrupt:
        print(f"interrupted; {_what_was_written(args)}", file=sys.stderr)
        return 130
    args.written = outcome.out
    print(outcome.table)
    print(f"{len(outcome.points)} points ({len(outcome.ran)} run now); results in {outcome.out} "
          f"(sweep.csv, sweep.png, points/)")
    return _report_sweep_status(outcome.rows, outcome.out)


def _report_sweep_status(rows: list[dict], out: Path) -> int:
    """Exit 1, with one stderr line per kind of failure, if any seed of any point is not ``ok`` or ``still learning``
    (``PASSING``); the points with seeds still learning get a note."""
    from fel.experiment.result import PASSING, STATUSES, STOPPED

    failed = False
    for status in STATUSES[1:]:
        points = sorted({row["point"] for row in rows if row["status"] == status})
        if points:
            failed = failed or status not in PASSING
            verb = status if status in STOPPED else f"are {status}"
            print(f"{'note' if status in PASSING else 'error'}: seeds {verb} at points {points} (see the status "
                  f"column of {out / 'sweep.csv'})", file=sys.stderr)
    return EXIT_SEEDS_NOT_OK if failed else EXIT_OK


def _first_seed(live):
    """The run's on_step callback that shows the first seed (and its stance foot) in the live view."""

    def show(q, q_desired, stance_foot):
        live.show(q[0], q_desired[0], None if stance_foot is None else int(stance_foot[0]))

    return show


def _live_view(experiment):
    from fel.viewer import LiveView

    robot = experiment.robot
    live = LiveView(robot.urdf, robot.package_dirs, None, contact_frames=experiment.contact_frames)
    print(f"live view: open {live.url}")
    return live


def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    logging.basicConfig(level=logging.INFO if args.verbose else logging.WARNING,
                        format="%(levelname)s %(name)s: %(message)s")
    from fel.viewer.command import run_view

    handlers = {"run": command_run, "check": command_check, "robots": command_robots, "sweep": command_sweep,
                "view": run_view}
    args.written = None  # the run folder, once committed: what the messages below may claim
    with terminate_as_interrupt(), quiet_closed_pipe():
        try:
            return handlers[args.command](args)
        except FelError as exc:
            print(f"error: {exc}" + ("" if args.written is None else f"\n{_what_was_written(args)}"),
                  file=sys.stderr)
            return EXIT_BAD_INPUT if args.written is None else EXIT_SEEDS_NOT_OK
        except KeyboardInterrupt:
            print(f"interrupted; {_what_was_written(args)}", file=sys.stderr)
            return 130
        except OSError as exc:  # the environment refused (a full disk, a read-only folder): not a bug in fel
            from fel.runs.output import environment_refusal

            print(f"error: the system refused: {environment_refusal(exc)}; {_what_was_written(args)}",
                  file=sys.stderr)
            return EXIT_SEEDS_NOT_OK if args.written is not None else EXIT_BAD_INPUT
        except Exception:  # a bug, not bad input: show where, and keep it apart from the exit codes above
            import traceback

            traceback.print_exc()
            print("internal error (a bug in fel; please report it with the traceback above); "
                  f"{_what_was_written(args)}", file=sys.stderr)
            return EXIT_INTERNAL


def _what_was_written(args) -> str:
    if args.written is None:
        return "nothing written"
    if args.command == "sweep":
        return f"the finished points are in {args.written}; the same command again runs the rest"
    return f"the results are in {args.written}"


if __name__ == "__main__":
    sys.exit(main())

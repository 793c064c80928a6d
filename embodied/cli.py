"""Command line: ``embodied run|list|view|sweep|report|validate|export``.

Every scenario script ends with ``main(SCENARIO)``, so ``python scenarios/<name>.py
[options]`` and ``embodied run <name> [options]`` are the same command. Bad input of any
kind (unknown option, bad value, unusable folder, damaged checkpoint) prints one line
``error: ...`` and exits with status 2 before any work starts.

This module is the application layer: it loads :mod:`viz` (and so rerun) only when a
run records or shows something; the simulation modules never import it.
"""

from __future__ import annotations

import argparse
import contextlib
import functools
import json
import os
import sys
from collections.abc import Callable, Sequence
from typing import Any

from embodied import __version__
from embodied.args import Parser, path_arg
from embodied.config import (
    Config,
    ConfigError,
    build_config,
    describe,
    dotted,
    load_toml,
    parse_set,
    refuse_second_value,
)

__all__ = ["main", "scenario_main"]


def _fail(msg: str) -> int:
    print(f"error: {msg}", file=sys.stderr)
    return 2


def _add_run_options(p: argparse.ArgumentParser, defaults: Config | None = None) -> None:
    """The run options; with ``defaults`` (the scenario's configuration), the shortcuts'
    help states their default."""

    def default(value: Any) -> str:
        return "" if defaults is None else f"; default {value:,}"

    d = defaults
    g = p.add_argument_group("run")
    g.add_argument(
        "--robots",
        metavar="N",
        help=f"robots.count (read as --set robots.count=N{default(d and d.robots.count)})",
    )
    g.add_argument(
        "--steps",
        metavar="T",
        help=f"run.steps (read as --set run.steps=T{default(d and d.run.steps)})",
    )
    g.add_argument(
        "--seed",
        metavar="S",
        help=f"run.seed (read as --set run.seed=S{default(d and d.run.seed)})",
    )
    g.add_argument(
        "--out",
        type=path_arg,
        metavar="DIR",
        help="run folder (default runs/<scenario>-<date>-<time>-s<seed>)",
    )
    g.add_argument(
        "--config", metavar="FILE.toml", type=path_arg, help="TOML file of configuration keys"
    )
    g.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="set one configuration key (repeatable), e.g. exchange.range=0.2",
    )
    g.add_argument("--force", action="store_true", help="replace the run files in --out")
    g.add_argument(
        "--resume",
        type=path_arg,
        metavar="DIR",
        help="continue the run in DIR from its last checkpoint",
    )
    g.add_argument(
        "--list-config",
        action="store_true",
        help="print every key with its default, unit and allowed range",
    )
    v = p.add_argument_group("recording and viewing")
    v.add_argument("--viewer", action="store_true", help="spawn the rerun viewer, stream live")
    v.add_argument(
        "--serve", action="store_true", help="serve the web viewer on 127.0.0.1 and print its URL"
    )
    v.add_argument(
        "--viewer-optional",
        action="store_true",
        help="with --viewer/--serve: if no viewer can start, warn and run anyway",
    )
    v.add_argument(
        "--rrd",
        type=path_arg,
        metavar="FILE",
        help="recording file, a name ending in .rrd (default in the run folder)",
    )
    v.add_argument("--no-rrd", action="store_true", help="write no recording")
    v.add_argument("--quiet", action="store_true", help="print nothing but errors")


def _resolve(scenario, args: argparse.Namespace) -> Config:
    flat = parse_set(args.set)
    for opt, key in (("robots", "robots.count"), ("steps", "run.steps"), ("seed", "run.seed")):
        v = getattr(args, opt)
        if v is not None:
            given = parse_set([f"{key}={v}"])[key]
            refuse_second_value(flat, key, opt, given)
            flat[key] = given
    if args.resume is not None:
        return _resume_config(scenario, args, flat)
    cfg = scenario.config(flat, toml=args.config)
    if not args.quiet:
        keys = {**(dotted(load_toml(args.config)) if args.config else {}), **dotted(flat)}
        for line in scenario.warnings(cfg, keys):
            print(f"warning: {line}", file=sys.stderr)
    return cfg


def _resume_config(scenario, args: argparse.Namespace, flat: dict) -> Config:
    path = args.resume / "config.json"
    try:
        doc = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        raise ConfigError(
            "--resume", str(args.resume), "a run folder with a readable config.json"
        ) from None
    if doc.get("scenario") != scenario.name:
        raise ConfigError(
            "--resume",
            str(args.resume),
            f"a run of {scenario.name} (it is a run of {doc.get('scenario')})",
        )
    extra = {k: v for k, v in flat.items() if k != "run.steps"}
    if extra or args.config:
        key = next(iter(extra), "--config")
        raise ConfigError(
            key,
            extra.get(key, str(args.config)),
            "not changeable when resuming (only --steps may extend a run)",
        )
    cfg = build_config(data=doc["config"], task_type=scenario.task)
    if "run.steps" in flat:
        cfg = cfg.replace(**{"run.steps": flat["run.steps"]})
    return cfg


def _print_config(cfg: Config) -> None:
    rows = [("key", "default", "unit", "allowed", "description"), *describe(cfg)]
    widths = [max(len(r[i]) for r in rows) for i in range(4)]
    for r in rows:
        print("  ".join(r[i].ljust(widths[i]) for i in range(4)) + "  " + r[4])


def run_command(scenario, argv: Sequence[str], prog: str) -> int:
    """Parse run options for ``scenario`` and run it; returns the exit status."""
    from embodied.runner import RunOptions, run_scenario

    p = Parser(
        prog=prog,
        description=scenario.summary,
        epilog=(scenario.doc.strip().split("\n\n")[0] if scenario.doc else None),
    )
    _add_run_options(p, scenario.config({}))
    args = p.parse_args(list(argv))
    try:
        cfg = _resolve(scenario, args)
        if args.list_config:
            _print_config(cfg)
            return 0
        if args.rrd is not None and args.rrd.suffix != ".rrd":
            raise ConfigError("--rrd", str(args.rrd), "a file name ending in .rrd")
        if args.rrd is not None and args.no_rrd:
            raise ConfigError("--rrd", str(args.rrd), "absent with --no-rrd (one or the other)")
        if args.resume is not None and args.out is not None and args.out != args.resume:
            raise ConfigError("--out", str(args.out), "absent or the --resume folder")
        opts = RunOptions(
            out=args.resume if args.resume is not None else args.out,
            force=args.force,
            resume=args.resume is not None,
            rrd=args.rrd,
            no_rrd=args.no_rrd,
            viewer=args.viewer,
            serve=args.serve,
            viewer_optional=args.viewer_optional,
            quiet=args.quiet,
            argv=[prog, *argv],
        )
        result = run_scenario(scenario, cfg, opts)
    except ConfigError as exc:
        return _fail(str(exc))
    return result.exit_code


def _closed_pipe_ok(fn: Callable[..., int]) -> Callable[..., int]:
    """Output piped into a reader that stops early (``--list-config | head``) ends the
    command quietly, as ``cat`` does, instead of with a BrokenPipeError traceback."""

    @functools.wraps(fn)
    def wrapper(*args: Any, **kwargs: Any) -> int:
        try:
            status = fn(*args, **kwargs)
            sys.stdout.flush()
            return status
        except BrokenPipeError:
            # Python flushes stdout again at exit: point it at /dev/null first
            devnull = os.open(os.devnull, os.O_WRONLY)
            os.dup2(devnull, sys.stdout.fileno())
            return 0

    return wrapper


def _ending(status: int) -> int:
    """A command run as a process is done and its files are written: from here to the
    interpreter's end (threads and files closing, a fraction of a second) a SIGINT or
    SIGTERM would only turn a finished command's exit status into 130 or 143."""
    import signal

    for sig in (signal.SIGINT, signal.SIGTERM):
        with contextlib.suppress(ValueError):  # not the main thread
            signal.signal(sig, signal.SIG_IGN)
    return status


def scenario_main(scenario) -> None:
    """Entry point of ``python scenarios/<name>.py``."""
    prog = f"python scenarios/{scenario.name}.py"
    raise SystemExit(_ending(_closed_pipe_ok(run_command)(scenario, sys.argv[1:], prog)))


def main(argv: Sequence[str] | None = None) -> int:
    """The ``embodied`` console script (``argv`` None: run as one, so a signal after the
    command is done leaves its exit status as it is)."""
    status = _main(argv)
    return _ending(status) if argv is None else status


@_closed_pipe_ok
def _main(argv: Sequence[str] | None = None) -> int:
    from embodied.scenario import get_scenario, registry

    argv = list(sys.argv[1:] if argv is None else argv)
    commands = {
        "run": "run a scenario (embodied run <name> --help)",
        "list": "list the scenarios",
        "view": "open a run folder's recording in rerun, or render a PNG of it",
        "sweep": "run replicates and parameter grids",
        "report": "aggregate a sweep folder into tables and plots",
        "validate": "evaluate evolved controllers under new conditions",
        "export": "export one robot's controller for a real robot",
    }
    if not argv or argv[0] in ("-h", "--help"):
        out = sys.stdout if argv else sys.stderr  # a bare `embodied` is an error
        print("usage: embodied <command> [options]\n\ncommands:", file=out)
        for k, v in commands.items():
            print(f"  {k:9s} {v}", file=out)
        print("\nembodied <command> --help lists a command's options;", file=out)
        print("embodied --version prints the package's version.", file=out)
        return 0 if argv else 2
    if argv[0] == "--version":
        print(f"embodied {__version__}")
        return 0
    cmd, rest = argv[0], argv[1:]
    try:
        if cmd == "list":
            if rest and rest[0] in ("-h", "--help"):
                print("usage: embodied list\n\nthe scenarios, each with what it evolves")
                return 0
            if rest:
                return _fail(f"embodied list takes no arguments (given {' '.join(rest)})")
            for name, sc in sorted(registry().items()):
                print(f"{name:14s} {sc.summary}")
            return 0
        if cmd == "run":
            names = ", ".join(sorted(registry()))
            if rest and rest[0] in ("-h", "--help"):
                print(
                    "usage: embodied run SCENARIO [options]\n\n"
                    f"SCENARIO: one of {names}\n"
                    "options: embodied run SCENARIO --help"
                )
                return 0
            if not rest or rest[0].startswith("-"):
                return _fail(f"embodied run needs a scenario name: one of {names}")
            return run_command(get_scenario(rest[0]), rest[1:], f"embodied run {rest[0]}")
        if cmd == "view":
            from viz.cli import view_main

            return view_main(rest)
        if cmd in ("sweep", "report"):
            from embodied.sweep import report_main, sweep_main

            return sweep_main(rest) if cmd == "sweep" else report_main(rest)
        if cmd in ("validate", "export"):
            from embodied.validate import export_main, validate_main

            return validate_main(rest) if cmd == "validate" else export_main(rest)
    except ConfigError as exc:
        return _fail(str(exc))
    return _fail(f"unknown command {cmd!r}: one of " + ", ".join(commands))


if __name__ == "__main__":
    raise SystemExit(main())

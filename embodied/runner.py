"""Running a scenario into a run folder: the loop, checkpoints, interruption, resume.

:func:`run_scenario` is what ``python scenarios/<name>.py`` and ``embodied run`` call; a
sweep calls it once per run. It checks everything it can before any work starts (config,
output folder, write probe, checkpoint), then steps the world with the recorder,
progress and (optionally) rerun observers attached.

A pymunk space restored from a pickle diverges slightly from the live one once contacts
exist (DESIGN.md section 3: the restored space rebuilds its collision tree in another
order, so the solver visits the contacts in another order). So every
``run.resync_every`` steps (and only then) the live run rebuilds its own state from its
saved bytes, and those *sync points* depend on the step count alone, never on
checkpoints or stops. A checkpoint (``record.checkpoint_every`` steps, at a stop and at
the end) holds the state of the last sync point (or none: the world as built, before
the first one), the number of steps since, and the hash of the state it stands for; a
resume rebuilds that state, replays those steps without observers, checks the hash and
carries on. A run resumed from any checkpoint therefore equals the uninterrupted run bit
for bit, whatever ``record.checkpoint_every`` is and wherever the run was stopped.

SIGINT and SIGTERM stop the run at the end of the current step: every file is flushed,
a final checkpoint written, and the exit status is 130 or 143. An exception leaves
every file readable up to its last row and writes the error and step to ``summary.json``.
"""

from __future__ import annotations

import contextlib
import pickle
import signal
import sys
import time
import traceback
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from embodied.check import state_hash
from embodied.checkpoint import CheckpointError, load_checkpoint, save_checkpoint
from embodied.compilenotice import CompileNotice
from embodied.config import Config, ConfigError
from embodied.progress import Progress
from embodied.record import Recorder, RunFolder
from embodied.scenario import Scenario
from embodied.world import NumericalError, World

__all__ = ["RunOptions", "RunResult", "default_out", "run_scenario"]


@dataclass
class RunOptions:
    """How to run: where to write, what to show.

    Attributes:
        out: run folder (default ``runs/<scenario>-<date>-<time>-s<seed>``).
        force: replace the run files of a non-empty ``out``.
        resume: continue the run in ``out`` from its last checkpoint.
        rrd: recording path (default ``<out>/recording.rrd``); ``no_rrd`` writes none.
        viewer: spawn the native rerun viewer and stream to it.
        serve: serve the web viewer on 127.0.0.1 and stream to it.
        quiet: print nothing but errors.
        argv: the command line, for ``config.json``.
        max_steps: stop after this many steps of this session (tests, sweeps).
        observers: extra observers to attach (called like the recorder, after it).
    """

    out: Path | None = None
    force: bool = False
    resume: bool = False
    rrd: Path | None = None
    no_rrd: bool = False
    viewer: bool = False
    serve: bool = False
    quiet: bool = False
    argv: list[str] = field(default_factory=list)
    max_steps: int | None = None
    observers: list[Any] = field(default_factory=list)


@dataclass
class RunResult:
    exit_code: int
    folder: Path
    summary: dict[str, Any]


def default_out(scenario: str, seed: int, root: Path | None = None) -> Path:
    """``runs/<scenario>-<YYYYmmdd-HHMMSS>-s<seed>`` (a suffix if that exists already)."""
    base = (root or Path("runs")) / f"{scenario}-{time.strftime('%Y%m%d-%H%M%S')}-s{seed}"
    path, k = base, 1
    while path.exists():
        k += 1
        path = base.with_name(f"{base.name}-{k}")
    return path


class _Stop:
    def __init__(self) -> None:
        self.signum: int | None = None

    def __call__(self, signum: int, frame: Any) -> None:
        self.signum = signum


@contextlib.contextmanager
def _signals(stop: _Stop) -> Iterator[None]:
    old = {}
    for sig in (signal.SIGINT, signal.SIGTERM):
        with contextlib.suppress(ValueError):  # not the main thread
            old[sig] = signal.signal(sig, stop)
    try:
        yield
    finally:
        for sig, handler in old.items():
            signal.signal(sig, handler)


def _say(opts: RunOptions, msg: str) -> None:
    if not opts.quiet:
        print(msg, flush=True)


def run_scenario(scenario: Scenario, cfg: Config, opts: RunOptions) -> RunResult:
    """Run (or resume) a scenario into a run folder; see the module docstring.

    On a machine whose numba cache lacks the kernels, what is being compiled is reported
    on stderr while it happens (:class:`~embodied.compilenotice.CompileNotice`).

    Raises:
        ConfigError: bad input, before anything is written (the CLI exits 2).
    """
    with CompileNotice(quiet=opts.quiet) as notice:
        return _run(scenario, cfg, opts, notice)


def _run(scenario: Scenario, cfg: Config, opts: RunOptions, notice: CompileNotice) -> RunResult:
    out = opts.out or default_out(scenario.name, cfg.run.seed)
    payload = None
    if opts.resume:
        folder = RunFolder(out, resume=True)
        header, payload = load_checkpoint(folder.path)
    else:
        folder = RunFolder(out, force=opts.force)
    try:
        world = scenario.world(cfg)
    except ConfigError:
        folder.discard_if_unused()
        raise
    recorder = Recorder(
        folder,
        cfg,
        meta={"scenario": scenario.name, "command": opts.argv},
        evaluator=scenario.evaluator(cfg) if scenario.evaluator is not None else None,
    )
    if payload is not None:
        if payload["scenario"] != scenario.name:
            raise ConfigError(
                "--resume",
                str(out),
                f"a run of {scenario.name} (this one is {payload['scenario']})",
            )
        recorder.restore(payload["recorder"])
        replay = header["step"] - payload.get("sync_step", header["step"])
        if replay:
            _say(
                opts,
                f"replaying {replay} steps from the sync point at step {header['step'] - replay}",
            )
        sync = _resume_world(world, header, payload, folder)
    else:
        sync = _Sync(None, 0)
    steps = cfg.run.steps
    if opts.max_steps is not None:
        steps = min(steps, world.step_index + opts.max_steps)
    observers: list[Any] = [recorder, *opts.observers]
    if not opts.quiet:
        observers.append(Progress(steps, scenario.name))
    logger = None
    if not opts.no_rrd or opts.viewer or opts.serve:
        from viz.logger import RerunLogger  # the core never imports rerun

        rrd = None if opts.no_rrd else (opts.rrd or folder / "recording.rrd")
        if rrd is not None and payload is not None:
            rrd = _next_part(Path(rrd))
        logger = RerunLogger(
            world,
            scenario=scenario.name,
            path=rrd,
            spawn=opts.viewer,
            serve=opts.serve,
            recording_id=_recording_id(folder, payload),
            quiet=opts.quiet,
        )
        observers.append(logger)
    for obs in observers:
        world.attach(obs)
    stop = _Stop()
    status, error, code = "completed", None, 0
    t0 = time.perf_counter()
    every = cfg.record.checkpoint_every
    for obs in observers:
        obs.on_start(world)
    try:
        with _signals(stop):
            first = world.step_index + 1
            while world.step_index < steps and stop.signum is None:
                world.step()
                t = world.step_index
                if t == first:
                    notice.finish()  # the first step compiles most kernels
                if t % cfg.run.resync_every == 0:
                    sync = _resync(world)
                if every and t % every == 0 and t < steps:
                    _checkpoint(world, recorder, scenario, folder, sync)
    except NumericalError as exc:
        status, error, code = "failed", str(exc), 1
    except Exception as exc:  # a crash: keep files readable, record what happened
        status, error, code = "failed", f"{type(exc).__name__}: {exc}", 1
        traceback.print_exc()
    wall = time.perf_counter() - t0
    if status == "completed" and stop.signum is not None:
        status = "interrupted"
        code = 128 + stop.signum
    if status != "failed":
        try:
            for obs in observers:
                obs.on_end(world)
            _checkpoint(world, recorder, scenario, folder, sync)
        except Exception as exc:
            status, error, code = "failed", f"{type(exc).__name__}: {exc}", 1
            traceback.print_exc()
    if status == "failed":
        recorder.flush()
        if logger is not None:
            logger.close()
    summary = recorder.write_summary(
        world,
        status,
        wall,
        error=error,
        extra={
            "scenario": scenario.name,
            "recording": str(logger.path) if logger and logger.path else None,
        },
    )
    recorder.close()
    for obs in observers:
        world.detach(obs)
    _report(opts, scenario, world, folder, summary, logger, status)
    if logger is not None and opts.serve:
        logger.serve_until_interrupted()
    return RunResult(code, folder.path, summary)


@dataclass
class _Sync:
    """The last sync point: the world's pickled state there (None: the world as built,
    at step 0) and its step."""

    data: bytes | None
    step: int


def _resync(world: World) -> _Sync:
    """A sync point: the world continues from its own state, saved and restored."""
    data = pickle.dumps(world.state_dict(), protocol=pickle.HIGHEST_PROTOCOL)
    world.load_state_dict(pickle.loads(data))
    return _Sync(data, world.step_index)


def _checkpoint(
    world: World, recorder: Recorder, scenario: Scenario, folder: RunFolder, sync: _Sync
) -> None:
    recorder.flush()
    payload = {
        "scenario": scenario.name,
        "sync_state": sync.data,
        "sync_step": sync.step,
        "state_hash": state_hash(world),
        "genome": world.genome.copy(),
        "gene_founder": world.gene_founder.copy(),
        "recorder": recorder.offsets(),
    }
    save_checkpoint(folder.path, payload, world.step_index)


def _resume_world(
    world: World, header: dict[str, Any], payload: dict[str, Any], folder: RunFolder
) -> _Sync:
    """Bring a freshly built world to the checkpoint's step; returns the last sync point.

    A checkpoint of format 5 gives the last sync point and the steps since, which are
    replayed (no observer sees them) and checked against the saved state hash. Formats 3
    and 4 hold the state at the checkpoint itself, as their runs continued from it.

    Raises:
        CheckpointError: the replay does not reach the saved state (another version of
            the code or of a library, or another platform).
    """
    if "world" in payload:
        world.load_state_dict(payload["world"])
        return _Sync(
            pickle.dumps(payload["world"], protocol=pickle.HIGHEST_PROTOCOL), header["step"]
        )
    data = payload["sync_state"]
    if data is not None:
        world.load_state_dict(pickle.loads(data))
    while world.step_index < header["step"]:
        world.step()
    if state_hash(world) != payload["state_hash"]:
        raise CheckpointError(
            folder / "checkpoint.pkl",
            f"a checkpoint whose {header['step'] - payload['sync_step']} steps since its sync "
            f"point at step {payload['sync_step']} replay to the saved state (they did not: "
            "written by other code, libraries or hardware?)",
        )
    return _Sync(data, payload["sync_step"])


def _next_part(path: Path) -> Path:
    k = 2
    while True:
        p = path.with_name(f"{path.stem}.part{k}{path.suffix}")
        if not p.exists():
            return p
        k += 1


def _recording_id(folder: RunFolder, payload: dict[str, Any] | None) -> str:
    return f"embodied:{folder.path.resolve()}"


def _report(
    opts: RunOptions,
    scenario: Scenario,
    world: World,
    folder: RunFolder,
    summary: dict[str, Any],
    logger: Any,
    status: str,
) -> None:
    if opts.quiet:
        if status == "failed":
            print(
                f"error: run failed at step {world.step_index}: {summary['error']}", file=sys.stderr
            )
        return
    first, last = summary["first_interval"], summary["last_interval"]
    rate = summary["steps_per_second"]
    lines = [
        f"{scenario.name} {status}: {world.step_index:,} steps, {world.n} robots, "
        f"{summary['wall_time_s']:.1f} s" + (f" ({rate:,.0f} steps/s)" if rate else "")
    ]
    if first and last:
        lines.append(
            f"  mean performance: {first['mean_performance']:.3f} in the first "
            f"interval -> {last['mean_performance']:.3f} in the last"
        )
    lines.append(
        f"  genes: {world.total_sent:,} sent, {world.total_heard:,} heard, "
        f"{world.total_accepted:,} accepted"
    )
    extra = {k: v for k, v in (last or {}).items() if k.startswith("external_")}
    for k, v in list(extra.items())[:4]:
        lines.append(f"  {k}: {v:.4g}")
    lines.append(f"  run folder: {folder.path}")
    if logger is not None and logger.path is not None:
        lines.append(f"  recording:  {logger.path}")
        lines.append(f"  open it:    embodied view {folder.path}")
    if status == "interrupted":
        lines.append(f"  resume:     embodied run {scenario.name} --resume {folder.path}")
    if status == "failed":
        lines.append(f"  error at step {world.step_index}: {summary['error']}")
        lines.append("  (the last checkpoint, if any, is from before the error)")
    print("\n".join(lines), flush=True)

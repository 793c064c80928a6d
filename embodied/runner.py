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

The run folder is locked for the whole run (:mod:`embodied.lock`); a resume picks and
verifies its checkpoint (:mod:`embodied.resume`) before the world is built or a byte is
written. A fresh run writes a checkpoint at its first step, so it is resumable from the
start.

SIGINT and SIGTERM are caught from before the folder is locked to the last byte of the
final checkpoint and summary. They stop the run at the end of the current step: every
file is flushed, a final checkpoint written, and the exit status is 130 or 143; a second
signal during that flush is ignored, and a run whose steps all ran stays ``completed``
(exit 0). An exception leaves every file readable up to its last row and writes the
error and step to ``summary.json``; an OSError (disk full, permissions) is reported in
one line, anything else with its traceback; the exit status is 1.
"""

from __future__ import annotations

import contextlib
import json
import os
import pickle
import signal
import sys
import time
import traceback
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from embodied import resume, warmup
from embodied.check import state_hash
from embodied.checkpoint import CheckpointError, save_checkpoint
from embodied.compilenotice import CompileNotice
from embodied.config import Config, ConfigError
from embodied.progress import Progress
from embodied.record import Recorder, RunFolder, write_json_atomic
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
        viewer_optional: if the viewer or web server cannot start, warn and run anyway
            (recording to the run folder) instead of stopping with exit 2.
        quiet: print nothing but errors.
        argv: the command line, for ``config.json``.
        max_steps: stop after this many steps of this session (tests); a run stopped
            so is ``interrupted`` (resumable) with exit status 0.
        observers: extra observers to attach (called like the recorder, after it).
        warm_up: on a cold numba cache, compile the exchange kernels in a second process
            while this one compiles the rest (:mod:`embodied.warmup`); sweeps, which run
            several runs at once, turn it off.
    """

    out: Path | None = None
    force: bool = False
    resume: bool = False
    rrd: Path | None = None
    no_rrd: bool = False
    viewer: bool = False
    serve: bool = False
    viewer_optional: bool = False
    quiet: bool = False
    argv: list[str] = field(default_factory=list)
    max_steps: int | None = None
    observers: list[Any] = field(default_factory=list)
    warm_up: bool = True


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
    """Signal handler that notes the first SIGINT or SIGTERM (later ones are ignored:
    the run is already stopping, and the final flush must not be cut short)."""

    def __init__(self) -> None:
        self.signum: int | None = None

    def __call__(self, signum: int, frame: Any) -> None:
        if self.signum is None:
            self.signum = signum


@contextlib.contextmanager
def handling(handlers: dict[int, Any]) -> Iterator[None]:
    """Install signal ``handlers`` for the block and restore the old ones after it (in
    a thread other than the main one signals stay as they are)."""
    old = {}
    for sig, handler in handlers.items():
        with contextlib.suppress(ValueError):  # not the main thread
            old[sig] = signal.signal(sig, handler)
    try:
        yield
    finally:
        for sig, handler in old.items():
            signal.signal(sig, handler)


def _signals(stop: _Stop) -> contextlib.AbstractContextManager[None]:
    """Route SIGINT and SIGTERM to ``stop``; ignore SIGXFSZ, so a file-size limit
    (``ulimit -f``) fails a write with an error the run reports instead of killing it."""
    return handling({signal.SIGINT: stop, signal.SIGTERM: stop, signal.SIGXFSZ: signal.SIG_IGN})


def _say(opts: RunOptions, msg: str) -> None:
    if not opts.quiet:
        print(msg, flush=True)


def run_scenario(scenario: Scenario, cfg: Config, opts: RunOptions) -> RunResult:
    """Run (or resume) a scenario into a run folder; see the module docstring.

    SIGINT and SIGTERM are caught from before the folder is locked until the last byte
    of the final checkpoint and summary is written: a signal stops the run at the end
    of the current step (or, during the final flush, is noted and the flush finishes).

    On a machine whose numba cache lacks the kernels, what is being compiled is reported
    on stderr while it happens (:class:`~embodied.compilenotice.CompileNotice`), and
    with ``opts.warm_up`` a second process compiles the exchange kernels meanwhile
    (:mod:`embodied.warmup`).

    Raises:
        ConfigError: bad input, before anything is written (the CLI exits 2).
    """
    if opts.viewer and not opts.viewer_optional:
        from viz.procs import require_display  # the core never imports rerun

        require_display()  # before any folder, world or compile: one line, exit 2
    warm = warmup.start(scenario, cfg) if opts.warm_up else None
    try:
        with CompileNotice(quiet=opts.quiet) as notice:
            return _run(scenario, cfg, opts, notice)
    finally:
        if warm is not None:
            warm.close()


def _run(scenario: Scenario, cfg: Config, opts: RunOptions, notice: CompileNotice) -> RunResult:
    out = opts.out or default_out(scenario.name, cfg.run.seed)
    stop = _Stop()
    with _signals(stop):
        folder = RunFolder(out, resume=opts.resume, force=opts.force and not opts.resume)
        try:
            result, logger = _run_locked(scenario, cfg, opts, folder, stop, notice)
        except ConfigError:
            folder.discard_if_unused()  # refused before work: leave no empty folder behind
            raise
        finally:
            folder.close()
    if logger is not None:  # keeps a viewer up until the user closes it, then stops it
        logger.serve_until_interrupted(wait=stop.signum is None)
    return result


def _run_locked(
    scenario: Scenario,
    cfg: Config,
    opts: RunOptions,
    folder: RunFolder,
    stop: _Stop,
    notice: CompileNotice,
) -> tuple[RunResult, Any]:
    """The run, in a folder this process has locked: (result, rerun logger or None)."""
    t_setup = time.perf_counter()
    doc = _read_config_doc(folder) if opts.resume else {}
    recorder = Recorder(
        folder,
        cfg,
        meta={"scenario": scenario.name, "command": opts.argv},
        evaluator=scenario.evaluator(cfg) if scenario.evaluator is not None else None,
    )
    if opts.rrd is not None and not opts.no_rrd:
        _check_rrd(Path(opts.rrd), replace=opts.force or opts.resume)
    chosen = _choose_checkpoint(recorder, scenario, cfg, folder, doc) if opts.resume else None
    if opts.resume and chosen is None:
        return _nothing_to_do(opts, scenario, folder, doc), None
    world = scenario.world(cfg)
    payload, sync = None, _Sync(None, 0)
    if chosen is not None:
        header, payload = chosen
        replay = header["step"] - payload.get("sync_step", header["step"])
        msg = f"resuming from the checkpoint at step {header['step']:,}"
        if replay:
            start = header["step"] - replay
            msg += f" (replaying {replay:,} steps from the sync point at step {start:,})"
        _say(opts, msg)
        sync = _resume_world(world, header, payload, folder, doc)
        recorder.restore(payload["recorder"])  # verified by resume.choose: cuts, never pads
        _extend(folder, doc, cfg.run.steps)  # the resume is accepted: its length is the run's
    ident = resume.identity(scenario.name, cfg, recorder.run_id)
    steps = cfg.run.steps
    if opts.max_steps is not None:
        steps = min(steps, world.step_index + opts.max_steps)
    observers: list[Any] = [recorder, *opts.observers]
    if not opts.quiet:
        observers.append(Progress(steps, scenario.name))
    logger = None
    lost = _Lost(folder, payload)
    # a resumed run records only if its run did (or --rrd asks): config.json says
    no_rrd = opts.no_rrd or (opts.resume and opts.rrd is None and not _recorded(doc, folder))
    if opts.resume:
        _repair_recordings(doc, folder)
    if not no_rrd or opts.viewer or opts.serve:
        from viz.logger import RerunLogger  # the core never imports rerun

        rrd = None if no_rrd else (opts.rrd or folder / "recording.rrd")
        if rrd is not None and payload is not None and Path(rrd).exists():
            rrd = _next_part(Path(rrd))  # a resume's own part, beside the run's
        try:  # starts the viewer or web server first: it may be missing (exit 2)
            logger = RerunLogger(
                world,
                scenario=scenario.name,
                path=rrd,
                spawn=opts.viewer,
                serve=opts.serve,
                recording_id=_recording_id(folder, payload),
                quiet=opts.quiet,
                viewer_optional=opts.viewer_optional,
                gaps=lost.gaps(world.step_index),
            )
        except ConfigError:
            folder.discard_if_unused()
            raise
        observers.append(logger)
    recorder.meta["recording"] = str(logger.path) if logger and logger.path else None
    lost.logger = logger
    for obs in observers:
        world.attach(obs)
    status, error, code = "completed", None, 0
    t0, compiled0 = time.perf_counter(), notice.total
    every = cfg.record.checkpoint_every
    saved = header["step"] if payload is not None else None  # the newest checkpoint's step
    try:
        for obs in observers:
            obs.on_start(world)
        if payload is None:  # resumable from the first step on
            saved = _checkpoint(world, recorder, folder, sync, ident, lost, logger)
        first = world.step_index + 1
        while world.step_index < steps and stop.signum is None:
            world.step()
            t = world.step_index
            if t == first:
                notice.finish()  # the first step compiles most kernels
            if t % cfg.run.resync_every == 0:
                sync = _resync(world)
            if every and t % every == 0 and t < steps:
                saved = _checkpoint(world, recorder, folder, sync, ident, lost, logger)
    except Exception as exc:  # a crash: keep files readable, record what happened
        status, error, code = "failed", _error_text(exc), 1
    wall = time.perf_counter() - t0
    if status == "completed" and stop.signum is not None:
        status = "interrupted"
        code = 128 + stop.signum
    elif status == "completed" and world.step_index < cfg.run.steps:
        status = "interrupted"  # stopped by max_steps: resumable, not finished
    if status != "failed":
        try:
            for obs in observers:
                obs.on_end(world)
            _checkpoint(world, recorder, folder, sync, ident, lost)
        except Exception as exc:
            status, error, code = "failed", _error_text(exc), 1
    if status == "failed":
        with contextlib.suppress(Exception):
            recorder.flush()
        if logger is not None:
            with contextlib.suppress(Exception):
                logger.close()
    extra = {
        "scenario": scenario.name,
        "recording": str(logger.path) if logger and logger.path else None,
        "compile_time_s": round(notice.total - compiled0, 3),
        "compile_before_run_s": round(compiled0, 3),
        "setup_s": round(t0 - t_setup, 3),
    }
    if logger is not None and logger.recording_lost:  # the file stopped; the run went on
        extra["recording_error"] = logger.recording_lost
    if incomplete := lost.all():
        extra["recordings_incomplete"] = incomplete
    summary = _write_summary(recorder, world, status, wall, error, extra)
    if summary["status"] != status:  # the summary could not be written
        status, code = summary["status"], 1
    recorder.close()
    if status == "completed":
        # the final checkpoint is written and verified: the one before it is not needed
        with contextlib.suppress(OSError):
            (folder / "checkpoint.pkl.prev").unlink(missing_ok=True)
    for obs in observers:
        world.detach(obs)
    with contextlib.suppress(OSError):  # a closed stdout must not turn into a traceback
        _report(opts, scenario, world, folder, summary, logger, status, saved, lost)
    return RunResult(code, folder.path, summary), logger


def _choose_checkpoint(
    recorder: Recorder, scenario: Scenario, cfg: Config, folder: RunFolder, doc: dict[str, Any]
) -> tuple[dict[str, Any], dict[str, Any]] | None:
    """The checkpoint a resume continues from, (header, payload), checked before the
    world is built or anything written (:func:`embodied.resume.choose`); None when the
    run is complete already.

    Raises:
        ConfigError: no usable checkpoint, another run's, or a shorter ``run.steps``.
    """
    recorder.run_id = doc.get("run_id")
    header, payload = resume.choose(
        folder.path, resume.identity(scenario.name, cfg, recorder.run_id), recorder.verify
    )
    if header["step"] > cfg.run.steps:
        raise ConfigError(
            "run.steps", cfg.run.steps, f"at least the {header['step']:,} steps the run has made"
        )
    if header["step"] == cfg.run.steps and _status(folder) == "completed":
        return None
    return header, payload


def _check_rrd(path: Path, replace: bool = False) -> None:
    """``--rrd FILE`` names a regular file that can be created, and one that does not
    exist yet unless ``replace`` (``--force``; a resume writes a new part beside it),
    checked before any work. A pipe or a device would block or swallow the recording."""
    parent = path.parent if str(path.parent) else Path(".")
    real = path.resolve()
    if path.is_dir():
        raise ConfigError("--rrd", str(path), "a file name, not a folder's")
    if not parent.is_dir() or not os.access(parent, os.W_OK):
        raise ConfigError("--rrd", str(path), "a file in an existing, writable folder")
    if real.exists() and not real.is_file():
        raise ConfigError("--rrd", str(path), "a regular file (not a pipe or a device)")
    if real.exists():
        if not replace:
            raise ConfigError("--rrd", str(path), "a file that does not exist yet (or --force)")
        return
    try:
        os.close(os.open(real, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666))
        os.unlink(real)
    except OSError as exc:
        why = f"a file that can be created ({exc.strerror})"
        raise ConfigError("--rrd", str(path), why) from None


def _write_summary(
    recorder: Recorder,
    world: World,
    status: str,
    wall: float,
    error: str | None,
    extra: dict[str, Any],
) -> dict[str, Any]:
    """Write summary.json; a run whose summary cannot be written (disk full) has failed,
    and the summary returned says why."""
    try:
        return recorder.write_summary(world, status, wall, error=error, extra=extra)
    except OSError as exc:
        summary = recorder.summary(world, "failed", wall, error=error, extra=extra)
        summary["error"] = (f"{error}; " if error else "") + (
            f"summary.json not written ({_error_text(exc)})"
        )
        return summary


def _error_text(exc: BaseException) -> str:
    """One line for an error that stopped a run. An OSError (disk full, permission,
    read-only file system) is the user's to fix and needs no traceback; anything else
    is a bug, and its traceback goes to stderr too."""
    if not isinstance(exc, OSError | NumericalError):
        traceback.print_exc()
    if isinstance(exc, NumericalError):
        return str(exc)
    return f"{type(exc).__name__}: {exc}"


def _read_config_doc(folder: RunFolder) -> dict[str, Any]:
    try:
        doc = json.loads((folder / "config.json").read_text(encoding="utf-8"))
    except (OSError, ValueError):
        raise ConfigError(
            "--resume", str(folder.path), "a run folder with a readable config.json"
        ) from None
    return doc if isinstance(doc, dict) else {}


def _extend(folder: RunFolder, doc: dict[str, Any], steps: int) -> None:
    """A resume with ``--steps`` makes that the run's length: ``config.json`` says so, so
    that a later ``--resume`` without ``--steps`` continues to it (it went back to the
    first session's length and refused a run already past it)."""
    run = doc.get("config", {}).get("run")
    if isinstance(run, dict) and run.get("steps") != steps:
        run["steps"] = steps
        write_json_atomic(folder / "config.json", doc)


def _status(folder: RunFolder) -> str | None:
    try:
        return json.loads((folder / "summary.json").read_text(encoding="utf-8")).get("status")
    except (OSError, ValueError, AttributeError):
        return None


def _nothing_to_do(
    opts: RunOptions, scenario: Scenario, folder: RunFolder, doc: dict[str, Any]
) -> RunResult:
    """The resume of a completed run: no step, but a recording whose footer rerun's
    writer could not add gets it back (there is no later session to do it)."""
    summary = json.loads((folder / "summary.json").read_text(encoding="utf-8"))
    if _recorded(doc, folder):
        _repair_recordings(doc, folder)
    _say(
        opts,
        f"{scenario.name}: nothing to do, the run in {folder.path} completed all its "
        f"{summary.get('steps', 0):,} steps (extend it with --steps)",
    )
    return RunResult(0, folder.path, summary)


def _recorded(doc: dict[str, Any], folder: RunFolder) -> bool:
    """Whether the run being resumed wrote a recording."""
    if "recording" in doc:
        return doc["recording"] is not None
    return (folder / "recording.rrd").exists()  # a run from before config.json said


def _recording_base(doc: dict[str, Any], folder: RunFolder) -> Path:
    """The first recording of the run being resumed. ``config.json`` names it by its
    absolute path, so a run folder copied or moved since has its own one in it."""
    if not doc.get("recording"):
        return folder / "recording.rrd"
    path = Path(doc["recording"])
    if path.parent != folder.path and (folder / path.name).is_file():
        return folder / path.name
    return path


def _repair_recordings(doc: dict[str, Any], folder: RunFolder) -> None:
    """Give the recordings of a run killed mid-write their footer back (said on stderr)."""
    base = _recording_base(doc, folder)
    parts = [base, *sorted(base.parent.glob(f"{base.stem}.part*{base.suffix}"))]
    parts = [p for p in parts if p.is_file()]
    if not parts:
        return
    from viz.repair import repair_recording  # the core never imports rerun

    for path in parts:
        problem = repair_recording(path)
        if problem is not None:
            print(f"warning: {path.name}: {problem}", file=sys.stderr, flush=True)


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


class _Lost:
    """The run's recordings that stopped before their session ended, over all its
    sessions: for each, ``error`` (why) and ``stopped_at`` (the step it stopped at). A
    checkpoint carries them (``recordings_incomplete``), so a resume knows the steps an
    earlier part lacks up to the step it continues from (a part that stopped after that
    step is covered by the resume's own part, which starts there). Keys are file names
    for recordings in the run folder, paths for others."""

    def __init__(self, folder: RunFolder, payload: dict[str, Any] | None) -> None:
        self.earlier: dict[str, dict[str, Any]] = dict(
            (payload or {}).get("recordings_incomplete", {})
        )
        self.folder, self.logger = folder, None

    def gaps(self, start: int) -> tuple[int, ...]:
        """The first step of each gap an earlier part left before ``start``, where the
        resume's recording breaks the plots' lines."""
        stops = {e["stopped_at"] for e in self.earlier.values() if e["stopped_at"] is not None}
        return tuple(sorted(n + 1 for n in stops if n + 1 < start))

    def key(self, path: Path) -> str:
        return path.name if path.parent.resolve() == self.folder.path.resolve() else str(path)

    def path(self, key: str) -> Path:
        return self.folder.path / key if "/" not in key else Path(key)

    def all(self) -> dict[str, dict[str, Any]]:
        """Every incomplete recording of the run so far, the earliest first."""
        out = dict(self.earlier)
        log = self.logger
        if log is not None and log.recording_lost and log.path:
            out[self.key(Path(log.path))] = {
                "error": log.recording_lost,
                "stopped_at": log.recording_stopped_at,
            }
        return out


def _checkpoint(
    world: World,
    recorder: Recorder,
    folder: RunFolder,
    sync: _Sync,
    ident: dict[str, Any],
    lost: _Lost,
    logger: Any = None,
) -> int:
    """Write a checkpoint of this step (the data files and the recording first); its step."""
    recorder.sync()  # the data files reach the disk before the checkpoint that counts them
    if logger is not None:  # and the recording holds every frame up to it
        logger.sync()
    payload = {
        "recordings_incomplete": lost.all(),
        "scenario": ident["scenario"],
        "identity": ident,
        "sync_state": sync.data,
        "sync_step": sync.step,
        "state_hash": state_hash(world),
        "genome": world.genome.copy(),
        "gene_founder": world.gene_founder.copy(),
        "recorder": recorder.offsets(),
    }
    save_checkpoint(folder.path, payload, world.step_index)
    return world.step_index


def _resume_world(
    world: World,
    header: dict[str, Any],
    payload: dict[str, Any],
    folder: RunFolder,
    doc: dict[str, Any],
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
        changed = resume.version_differences(doc)
        raise CheckpointError(
            folder / "checkpoint.pkl",
            f"a checkpoint whose {header['step'] - payload['sync_step']} steps since its sync "
            f"point at step {payload['sync_step']} replay to the saved state (they did not; "
            + (
                f"the run was made with other versions: {changed})"
                if changed
                else "same versions as config.json records: report this as a bug)"
            ),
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
    saved: int | None = None,
    lost: _Lost | None = None,
) -> None:
    if opts.quiet:
        if status == "failed":
            print(
                f"error: run failed at step {world.step_index}: {summary['error']}",
                file=sys.stderr,
                flush=True,
            )
        return
    first, last = summary["first_interval"], summary["last_interval"]
    rate = summary["steps_per_second"]
    ran = summary.get("steps_this_session", world.step_index)
    compiling = summary.get("compile_time_s", 0) + summary.get("compile_before_run_s", 0)
    compiled = compiling >= 0.5  # as the compile notice counts: the world's kernels too
    total = summary["wall_time_s"] + summary.get("setup_s", 0.0)
    lines = [
        f"{scenario.name} {status}: {world.step_index:,} steps"
        + (f" ({ran:,} of them in this session)" if ran != world.step_index else "")
        + f", {world.n} robots, {total:.1f} s in all"
        + (f" ({rate:,.0f} steps/s{' once compiled' if compiled else ''})" if rate else "")
    ]
    if compiled:
        lines[0] += f", {compiling:.1f} s of it compiling kernels (once per machine)"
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
        why = f" (not defined yet or in the last interval: docs/scenarios.md, {scenario.name})"
        lines.append(f"  {k}: {v:.4g}" + (why if v != v else ""))
    if len(extra) > 4:
        more = len(extra) - 4
        lines.append(f"  ({more} more external_* column{'s' if more > 1 else ''} in metrics.csv)")
    lines.append(f"  run folder: {folder.path}")
    rec = logger.path if logger is not None else None
    if rec is not None:
        why = logger.recording_lost
        lines.append(f"  recording:  {rec}" + (f" (incomplete: {why})" if why else ""))
    for key, entry in (lost.earlier if lost else {}).items():  # an earlier session's part
        lines.append(f"  earlier:    {lost.path(key)} (incomplete: {entry['error']})")
    if rec is not None:
        default = rec.parent == folder.path and rec.name.startswith("recording.")
        lines.append(f"  open it:    embodied view {folder.path if default else rec}")
    if logger is not None and logger.viewer_lost:
        lines.append(f"  viewer:     {logger.viewer_lost}")
    if status == "interrupted":
        lines.append(f"  resume:     embodied run {scenario.name} --resume {folder.path}")
    print("\n".join(lines), flush=True)
    if status == "failed":
        print(
            f"error: run failed at step {world.step_index}: {summary['error']} "
            + (
                f"(--resume {folder.path} continues from its last checkpoint, step {saved})"
                if saved is not None
                else "(it has no checkpoint to resume from)"
            ),
            file=sys.stderr,
            flush=True,
        )

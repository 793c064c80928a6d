"""The run folder: configuration, metrics, receptions, genomes and summary on disk.

A :class:`RunFolder` is created (or checked) before any work starts: it refuses a
non-empty folder unless told to replace or resume, and proves it can write there with a
probe file. The :class:`Recorder` is an observer that streams what the world does:

``config.json``    every resolved parameter, seed, package and library versions, git commit
``metrics.csv``    one row per recording interval (``record.every`` steps)
``receptions.csv`` every reception (``record.receptions``), written every few intervals
``genomes.npy``    one record per genome snapshot: ``steps``, ``genomes`` (N, G) and the
                   lineage of every locus, each (N, G): ``founders`` (the founding robot
                   its value descends from), ``sources`` (the robot it last came from,
                   -1: never transferred) and ``times`` (the step it arrived, -1:
                   never); appended, never rewritten (:mod:`embodied.snapshots`)
``summary.json``   final figures, status, wall time

A metrics row reaches its file at the end of each recording interval; receptions wait
and are written in blocks, at every tenth metrics row or as soon as 4,096 have gathered
(each write costs more than the rows it formats, and a small run makes only a few rows
an interval), and at every checkpoint, at the end and after a failure.
The CSV files are written a whole block of rows at a time (:class:`RowFile`): a write
that the disk or a size limit stops part way is cut back, so each file ends with a
complete row whatever happens; a SIGKILL can leave receptions.csv some intervals behind
metrics.csv, which a resume makes good from its checkpoint. :meth:`Recorder.offsets` and
:meth:`Recorder.restore` support checkpoints: :meth:`Recorder.sync` fsyncs every file
before the checkpoint that records its size is written, and a resumed run first checks
(:meth:`Recorder.verify`) that every file still holds at least those bytes, then cuts
it back to them, so it never pads a file or glues a row to a torn one. The recorder
keeps no history in memory: the summary needs the first and last rows only, so a
checkpoint's size does not grow with the run's length.

The folder is locked (:class:`~embodied.lock.FolderLock`) for the life of the run.
"""

from __future__ import annotations

import contextlib
import csv
import json
import os
import platform
import shutil
import subprocess
import time
import uuid
from pathlib import Path
from typing import Any

import numpy as np

from embodied.config import Config, ConfigError
from embodied.exchange import ReceptionLog
from embodied.lock import LOCK_NAME, FolderLock, busy, in_use
from embodied.metrics import COLUMNS, population_metrics
from embodied.snapshots import SnapshotFile, convert_npz, snapshot_dtype
from embodied.textrows import FLOAT, INT, format_rows, row_template
from embodied.world import World

__all__ = [
    "RUN_FILES",
    "Recorder",
    "RunFolder",
    "git_commit",
    "make_folder",
    "write_json_atomic",
    "write_table",
]

# receptions.csv columns from the log's (ints, floats): step, sender, receiver, locus,
# value_sent, value_before, value_after, accepted, sender/receiver performance, distance
_RECEPTION_LAYOUT = np.array(
    [[INT, c, 0] for c in range(4)]
    + [[FLOAT, c, 10] for c in range(3)]
    + [[INT, 4, 0]]
    + [[FLOAT, c, 6] for c in range(3, 6)]
)
_RECEPTION_ROW = row_template(_RECEPTION_LAYOUT)
_ROWS_PER_WRITE = 4096
_INTERVALS_PER_WRITE = 10

RUN_FILES = (
    "config.json",
    "metrics.csv",
    "receptions.csv",
    "genomes.npy",
    "genomes.npz",
    "summary.json",
    "recording.rrd",
    "checkpoint.pkl",
    "checkpoint.pkl.prev",
)


def write_json_atomic(path: Path, data: Any) -> None:
    """Write JSON through a temporary file, fsync and rename: never a half-written file,
    and no temporary file left behind when writing fails (disk full, say)."""
    tmp = path.with_name(path.name + ".tmp")
    text = json.dumps(data, indent=2, default=_jsonable) + "\n"
    try:
        with open(tmp, "w", encoding="utf-8") as f:
            f.write(text)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(OSError):
            tmp.unlink(missing_ok=True)
        raise


def make_folder(path: Path, option: str = "--out") -> list[Path]:
    """Make ``path`` (and its missing parents) and check that it takes files, before any
    work; returns the folders it made, deepest last, for removal if the work fails.

    Raises:
        ConfigError: ``path`` cannot be made or written to (named as ``option``).
    """
    missing = [p for p in (path, *path.parents) if not p.exists()][::-1]
    try:
        path.mkdir(parents=True, exist_ok=True)
        if not os.access(path, os.W_OK | os.X_OK):
            raise PermissionError(13, "Permission denied")
    except OSError as exc:
        raise ConfigError(
            option, str(path), f"a folder that can be created and written to ({exc.strerror})"
        ) from None
    return missing


def write_table(path: Path, rows: list[dict[str, Any]]) -> list[str]:
    """Write dict rows as CSV: the columns of all rows in first-seen order, empty cells
    where a row lacks one, floats written with ``repr`` so they read back exactly.
    Returns the columns."""
    cols: list[str] = []
    for r in rows:
        cols += [k for k in r if k not in cols]

    def cell(v: Any) -> Any:
        return repr(float(v)) if isinstance(v, float | np.floating) else v

    with open(path, "w", newline="", encoding="utf-8") as f:
        w = csv.DictWriter(f, fieldnames=cols)
        w.writeheader()
        for r in rows:
            w.writerow({k: cell(r.get(k, "")) for k in cols})
    return cols


def _jsonable(x: Any) -> Any:
    if isinstance(x, np.generic):
        return x.item()
    if isinstance(x, np.ndarray):
        return x.tolist()
    if isinstance(x, Path):
        return str(x)
    raise TypeError(f"not JSON serialisable: {type(x).__name__}")


def _dist_version(name: str) -> str | None:
    """An installed distribution's version (read from its metadata, not imported: the
    core does not import the viewer's package), or None."""
    from importlib import metadata

    try:
        return metadata.version(name)
    except metadata.PackageNotFoundError:
        return None


def git_commit() -> str | None:
    """Commit of the source tree the package runs from, if it is a git checkout."""
    here = Path(__file__).resolve().parent
    try:
        out = subprocess.run(
            ["git", "-C", str(here), "rev-parse", "HEAD"],
            capture_output=True,
            text=True,
            timeout=5,
            check=False,
        )
    except (OSError, subprocess.SubprocessError):
        return None
    if out.returncode != 0:
        return None
    dirty = subprocess.run(
        ["git", "-C", str(here), "status", "--porcelain", "--untracked-files=no"],
        capture_output=True,
        text=True,
        timeout=5,
        check=False,
    )
    return out.stdout.strip() + ("-dirty" if dirty.stdout.strip() else "")


class RunFolder:
    """A run's output folder, locked, checked and probed before the run starts.

    The folder's lock (``.embodied.lock``) is taken before anything in it is read or
    written and held until :meth:`close`: a second process on the same folder is
    refused.

    Args:
        path: the folder.
        force: replace the run files of a non-empty folder (other files are left alone).
        resume: the folder holds a run to continue; it must contain ``config.json``, and
            every run file in it must be writable.

    Raises:
        ConfigError: on ``--out`` (``--resume``) when another process uses the folder,
            when it is not empty (and neither flag is given), cannot be created or
            cannot be written to.
    """

    def __init__(self, path: str | Path, *, force: bool = False, resume: bool = False) -> None:
        self.path = Path(path)
        self.created = False
        p = self.path
        self._made = [a for a in (p, *p.parents) if not a.exists()]  # this run would make
        option = "--resume" if resume else "--out"
        if p.exists() and not p.is_dir():
            raise ConfigError(option, str(p), "a folder (a file of that name exists)")
        if resume and not (p / "config.json").is_file():
            raise ConfigError("--resume", str(p), "a run folder with a config.json")
        if not p.exists():
            try:
                p.mkdir(parents=True)
            except FileExistsError:
                pass  # another process made it first: the lock decides who goes on
            except OSError as exc:
                raise ConfigError(
                    "--out", str(p), f"a folder that can be created ({exc.strerror})"
                ) from None
            else:
                self.created = True
        if not resume and not force and p.exists() and not self._empty():
            self._refuse_full()  # before the lock file is made: a refusal leaves no trace
        self.lock = FolderLock(p, option)
        try:
            self._check(force, resume)
        except BaseException:
            self.discard_if_unused()
            self.close()
            raise

    def _check(self, force: bool, resume: bool) -> None:
        p = self.path
        if not resume and not force and not self._empty():
            self._refuse_full()
        self._probe()
        if resume:
            self._check_writable()
        elif force:
            for f in [*(p / name for name in RUN_FILES), *p.glob("recording.part*.rrd")]:
                if f.is_dir():
                    shutil.rmtree(f)
                elif f.exists():
                    f.unlink()

    def _empty(self) -> bool:
        return all(f.name == LOCK_NAME for f in self.path.iterdir())

    def _refuse_full(self) -> None:
        holder = busy(self.path)
        if holder is not None:  # a run is writing there now: --force would not help
            raise ConfigError("--out", str(self.path), in_use(holder))
        raise ConfigError(
            "--out",
            str(self.path),
            "an empty or new folder (this one holds files; use --force to replace "
            "its run files or --resume to continue its run)",
        )

    def _check_writable(self) -> None:
        """Every run file a resume appends to or replaces opens for writing."""
        for name in (*RUN_FILES, *(f.name for f in self.path.glob("recording.part*.rrd"))):
            f = self.path / name
            if not f.is_file():
                continue
            try:
                open(f, "r+b").close()  # opened to prove it can be
            except OSError as exc:
                raise ConfigError(
                    "--resume", str(f), f"a writable run file ({exc.strerror})"
                ) from None

    def _probe(self) -> None:
        probe = self.path / ".write-probe"
        try:
            with open(probe, "wb") as f:
                f.write(b"\0" * 65536)
                f.flush()
                os.fsync(f.fileno())
            probe.unlink()
        except OSError as exc:
            with contextlib.suppress(OSError):
                probe.unlink(missing_ok=True)
            raise ConfigError(
                "--out", str(self.path), f"a writable folder with free space ({exc.strerror})"
            ) from None

    def discard_if_unused(self) -> None:
        """Remove the folder if this run created it and nothing was written, and the
        parent folders it created for it if they are still empty."""
        if not (self.created and self.lock.held and self.path.exists()):
            return
        if all(f.name == LOCK_NAME for f in self.path.iterdir()):
            with contextlib.suppress(OSError):
                (self.path / LOCK_NAME).unlink()
                for folder in self._made:  # innermost first; stops at one not empty
                    folder.rmdir()

    def close(self) -> None:
        """Release the folder's lock (the run is over)."""
        self.lock.release()

    def __truediv__(self, name: str) -> Path:
        return self.path / name


class RowFile:
    """An append-only text file of rows, each :meth:`write` a whole block of rows.

    Nothing is buffered: a block goes to the file at once. If the disk or a size limit
    stops it part way, the file is cut back to where the block began and the error is
    raised, so the file always ends with a complete row: a CSV reader of a failed run's
    file would otherwise read a torn last row as a row with a wrong last value, and say
    nothing. ``size`` is the file's length in bytes, what a checkpoint records.

    Args:
        path: the file.
        keep: None to create (or empty) the file; a byte count to continue an existing
            file cut back to that length (a resume).
    """

    def __init__(self, path: Path, keep: int | None = None) -> None:
        flags = os.O_WRONLY | os.O_CREAT | (os.O_TRUNC if keep is None else 0)
        self.path = path
        self._fd = os.open(path, flags, 0o666)
        if keep is not None:
            os.ftruncate(self._fd, keep)
        self.size = keep or 0

    def write(self, text: str) -> None:
        data = memoryview(text.encode("utf-8"))
        done = 0
        try:
            while done < len(data):
                done += os.pwrite(self._fd, data[done:], self.size + done)
        except OSError as exc:
            self.cut(self.size)
            raise OSError(exc.errno, exc.strerror, str(self.path)) from None
        self.size += len(data)

    def cut(self, size: int) -> None:
        """Cut the file back to ``size`` bytes (as far as the file system lets it)."""
        with contextlib.suppress(OSError):
            os.ftruncate(self._fd, size)
            self.size = size

    def fileno(self) -> int:
        return self._fd

    def close(self) -> None:
        if self._fd >= 0:
            fd, self._fd = self._fd, -1
            os.close(fd)


class Recorder:
    """Observer that writes the run folder's files (see the module docstring).

    Args:
        folder: the run folder.
        cfg: resolved configuration.
        meta: extra fields for ``config.json`` (scenario name, command line, ...).
        evaluator: the scenario's external measures (an ``Evaluator``), or None.
    """

    def __init__(
        self,
        folder: RunFolder,
        cfg: Config,
        meta: dict[str, Any] | None = None,
        evaluator: Any = None,
    ) -> None:
        self.folder = folder
        self.cfg = cfg
        self.meta = dict(meta or {})
        self.evaluator = evaluator
        self.every = cfg.record.every
        steps = cfg.run.steps
        self.genomes_every = cfg.record.genomes_every or max(1, steps // 10)
        self.mode = cfg.record.receptions
        self._sent = self._heard = self._accepted = 0
        self._rec_ints: list[np.ndarray] = []
        self._rec_floats: list[np.ndarray] = []
        self._rec_rows = 0
        self._rows_unwritten = 0
        self._snap_count = 0
        self._snap_last: int | None = None
        self._snaps: SnapshotFile | None = None
        self.first_row: dict[str, float] = {}
        self.last_row: dict[str, float] = {}
        self.run_id = uuid.uuid4().hex
        self._metrics: RowFile | None = None
        self._receptions: RowFile | None = None
        self._writer: Any = None  # a csv.writer
        self.columns: list[str] = []
        self.t_start = time.perf_counter()
        self._start_step = 0
        self.resumed_from: int | None = None

    # ------------------------------------------------------------------ observer

    def on_start(self, world: World) -> None:
        self.t_start = time.perf_counter()
        self._start_step = world.step_index
        if self.resumed_from is not None:
            return
        write_json_atomic(self.folder / "config.json", self._config_doc(world))
        extra = list(self.evaluator.row(world)) if self.evaluator is not None else []
        self.columns = [*COLUMNS, *world.protocol.metrics(world), *extra]
        self._metrics = RowFile(self.folder / "metrics.csv")
        self._writer = csv.writer(self._metrics)
        self._writer.writerow(self.columns)
        if self.mode != "off":
            self._receptions = RowFile(self.folder / "receptions.csv")
            self._receptions.write(",".join(ReceptionLog.COLUMNS) + "\n")
        self._snaps = SnapshotFile(
            self.folder / "genomes.npy", snapshot_dtype(world.n, world.genome.shape[1])
        )
        self._snapshot(world)

    def on_step(self, world: World) -> None:
        if self.evaluator is not None:
            self.evaluator.step(world)
        self._count(world)
        t = world.step_index
        if t % self.every == 0:
            self._row(world)
        if t % self.genomes_every == 0:
            self._snapshot(world)

    def _count(self, world: World) -> None:
        self._sent += world.step_sent
        self._heard += world.step_heard
        self._accepted += world.step_accepted
        if self._receptions is not None and world.receptions.n:
            ints, floats = world.receptions.rows()
            # the built-in protocols log only accepted rows in this mode (then the count
            # matches and the filter, which cost more than the rest of this method, is
            # skipped); a protocol that logs every hearing is filtered here
            if self.mode == "accepted" and len(ints) != world.step_accepted:
                keep = ints[:, 4] == 1
                ints, floats = ints[keep], floats[keep]
            if len(ints):
                self._rec_ints.append(ints.copy())
                self._rec_floats.append(floats.copy())
                self._rec_rows += len(ints)
                if self._rec_rows >= _ROWS_PER_WRITE:  # a long interval: memory stays bounded
                    self.flush()

    def due(self, step: int) -> bool:
        """Whether :meth:`on_step` at ``step`` does more than add message counts and
        receptions (an evaluator watches every step; a metrics row or a genome snapshot
        falls on it). A batch of replicates (:mod:`embodied.batch`) shows a recorder
        only the steps it is due, with the counts and receptions since the last one."""
        return (
            self.evaluator is not None or step % self.every == 0 or step % self.genomes_every == 0
        )

    def add_steps(self, world: World) -> None:
        """The message counts and receptions of steps this recorder was not shown
        (see :meth:`due`), without the rest of :meth:`on_step`."""
        self._count(world)

    def on_end(self, world: World) -> None:
        """A finished run gets a last (partial-interval) row and genome snapshot; a run
        stopped early only flushes, so that its resumed continuation adds exactly the
        rows the uninterrupted run would have."""
        self.flush()
        if world.step_index < self.cfg.run.steps:
            return
        if world.step_index % self.every != 0 and self.last_row.get("step") != world.step_index:
            self._row(world)
        if self._snap_last != world.step_index:
            self._snapshot(world)

    # ------------------------------------------------------------------ writing

    def _config_doc(self, world: World) -> dict[str, Any]:
        import numba
        import pymunk

        from embodied import __version__

        return {
            **self.meta,
            "run_id": self.run_id,
            "seed": self.cfg.run.seed,
            "package_version": __version__,
            "git_commit": git_commit(),
            "python": platform.python_version(),
            "numpy": np.__version__,
            "pymunk": pymunk.version,
            "numba": numba.__version__,
            "rerun_sdk": _dist_version("rerun-sdk"),
            "platform": platform.platform(),
            "started": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
            "robots": world.n,
            "genome_length": int(world.genome.shape[1]),
            "input_names": list(world.input_names),
            "controller": world.controller.spec(),
            "config": self.cfg.to_dict(),
        }

    def _row(self, world: World) -> None:
        row: dict[str, float] = population_metrics(world, self._sent, self._heard, self._accepted)
        row.update(world.protocol.metrics(world))
        if self.evaluator is not None:
            row.update(self.evaluator.row(world))
        self._sent = self._heard = self._accepted = 0
        if not self.first_row:
            self.first_row = row
        self.last_row = row
        if self._writer is not None:
            self._writer.writerow([_fmt(row.get(k, "")) for k in self.columns])
        self._rows_unwritten += 1
        if self._rows_unwritten >= _INTERVALS_PER_WRITE:
            self.flush()

    def flush(self) -> None:
        """Write the receptions that wait. All of them or none: a write that fails cuts
        the file back to where this one began, and they wait for the next try."""
        f = self._receptions
        if f is not None and self._rec_ints:
            ints = np.concatenate(self._rec_ints)
            floats = np.concatenate(self._rec_floats)
            start = f.size
            # in chunks of rows: one big string per flush fragments the heap and resident
            # memory creeps up over long runs (measured). The compiled formatter writes
            # what "%" would (about 3x faster) and makes no Python object per row: the
            # earlier per-row lists set off the cyclic garbage collector and got promoted
            # into full collections of every object in the process (1,000 robots: about
            # 40 us a step, measured)
            try:
                for k in range(0, len(ints), _ROWS_PER_WRITE):
                    f.write(
                        format_rows(
                            ints[k : k + _ROWS_PER_WRITE],
                            floats[k : k + _ROWS_PER_WRITE],
                            _RECEPTION_LAYOUT,
                        )
                    )
            except OSError:
                f.cut(start)
                raise
            self._rec_ints.clear()
            self._rec_floats.clear()
        self._rec_rows = self._rows_unwritten = 0

    def sync(self) -> None:
        """Write what waits and fsync every data file: a checkpoint that records their sizes is
        written only after this, so after a power loss the files hold at least what
        the checkpoint says."""
        self.flush()
        for f in (self._metrics, self._receptions):
            if f is not None:
                os.fsync(f.fileno())
        if self._snaps is not None:
            self._snaps.sync()

    def _snapshot(self, world: World) -> None:
        """Append this step's genomes and lineage to genomes.npy."""
        self._snap_count += 1
        self._snap_last = world.step_index
        self._snaps.append(
            world.step_index, world.genome, world.gene_founder, world.gene_source, world.gene_time
        )

    def close(self) -> None:
        """Close every file. Never raises: after a failed write (disk full) closing
        genomes.npy retries its flush and fails again, which must not hide the first
        error (the CSV files buffer nothing)."""
        for f in (self._metrics, self._receptions, self._snaps):
            if f is not None:
                try:
                    f.close()
                except OSError:
                    with contextlib.suppress(OSError, ValueError):
                        os.close(f.fileno())  # drop what is buffered: the file stays as it is
        self._metrics = self._receptions = self._snaps = None

    def write_summary(
        self,
        world: World,
        status: str,
        wall: float,
        error: str | None = None,
        extra: dict[str, Any] | None = None,
    ) -> dict[str, Any]:
        """Write ``summary.json``; ``status`` is completed, interrupted or failed."""
        summary = self.summary(world, status, wall, error, extra)
        write_json_atomic(self.folder / "summary.json", summary)
        return summary

    def summary(
        self,
        world: World,
        status: str,
        wall: float,
        error: str | None = None,
        extra: dict[str, Any] | None = None,
    ) -> dict[str, Any]:
        """What :meth:`write_summary` writes. ``steps_per_second`` leaves out the time
        spent compiling kernels (``extra["compile_time_s"]``, a first run's cost), so it
        is the stepping rate whatever the numba cache held."""
        steps_run = world.step_index - self._start_step
        stepping = wall - float((extra or {}).get("compile_time_s") or 0.0)
        first, last = self.first_row, self.last_row
        return {
            "status": status,
            "steps": world.step_index,
            "steps_this_session": steps_run,
            "robots": world.n,
            "wall_time_s": round(wall, 3),
            "steps_per_second": round(steps_run / stepping, 1) if stepping > 0 else None,
            "first_interval": first,
            "last_interval": last,
            "genes_sent": world.total_sent,
            "genes_heard": world.total_heard,
            "genes_accepted": world.total_accepted,
            "error": error,
            **(extra or {}),
        }

    # ------------------------------------------------------------------ checkpoints

    def offsets(self) -> dict[str, Any]:
        """Where every file stands (call right after :meth:`flush`)."""
        return {
            "metrics_bytes": self._metrics.size if self._metrics is not None else 0,
            "receptions_bytes": self._receptions.size if self._receptions is not None else 0,
            "first_row": dict(self.first_row),
            "last_row": dict(self.last_row),
            "columns": list(self.columns),
            "counters": (self._sent, self._heard, self._accepted),
            "evaluator": self.evaluator.state_dict() if self.evaluator is not None else {},
            "snapshots": self._snap_count,
            "snapshot_last": self._snap_last,
        }

    def verify(self, offsets: dict[str, Any]) -> str | None:
        """What is wrong with the files for resuming from ``offsets`` (None: nothing).

        Reads only: every file must hold at least the bytes the checkpoint recorded,
        end there with a complete row, and genomes.npy its snapshots."""
        files = [("metrics.csv", offsets["metrics_bytes"])]
        if self.mode != "off":
            files.append(("receptions.csv", offsets["receptions_bytes"]))
        for name, size in files:
            path = self.folder / name
            try:
                with open(path, "rb") as f:
                    have = os.fstat(f.fileno()).st_size
                    if have < size:
                        return f"{name} of at least {size} bytes (it has {have}: its tail was lost)"
                    if size:
                        f.seek(size - 1)
                        if f.read(1) != b"\n":
                            return f"{name} with a complete row at byte {size} (it has none)"
                    if name == "metrics.csv":
                        f.seek(0)
                        if b"\0" in f.read(size):
                            return f"{name} without NUL bytes (it has some: damaged)"
            except OSError as exc:
                return f"a readable {name} ({exc.strerror})"
        count, last = _snapshot_mark(offsets)
        npy = self.folder / "genomes.npy"
        if npy.exists():
            try:
                snaps = SnapshotFile(npy)
            except ConfigError as exc:
                return str(exc)
            try:
                steps = snaps.steps()
            finally:
                snaps.close()
            if len(steps) < count or (count and steps[count - 1] != last):
                return (
                    f"genomes.npy with {count} snapshots, the last at step {last} "
                    f"(it has {len(steps)})"
                )
        elif not (self.folder / "genomes.npz").exists():
            return "genomes.npy (missing)"
        return None

    def restore(self, offsets: dict[str, Any]) -> None:
        """Reopen the files of a resumed run, cut back to the checkpoint's offsets
        (call :meth:`verify` first: this cuts, it never pads)."""
        self.resumed_from = 1
        self.columns = list(offsets["columns"])
        if "rows" in offsets:  # format 5 and older kept every row
            rows = offsets["rows"]
            self.first_row, self.last_row = (rows[0], rows[-1]) if rows else ({}, {})
        else:
            self.first_row, self.last_row = offsets["first_row"], offsets["last_row"]
        self._sent, self._heard, self._accepted = offsets["counters"]
        if self.evaluator is not None:
            self.evaluator.load_state_dict(offsets["evaluator"])
        self._snap_count, self._snap_last = _snapshot_mark(offsets)
        self._snaps = _reopen_snapshots(
            self.folder, self._snap_count, self._snap_last, self.cfg.robots.count
        )
        self._metrics = RowFile(self.folder / "metrics.csv", keep=offsets["metrics_bytes"])
        self._writer = csv.writer(self._metrics)
        if self.mode != "off":
            self._receptions = RowFile(
                self.folder / "receptions.csv", keep=offsets["receptions_bytes"]
            )


def _snapshot_mark(offsets: dict[str, Any]) -> tuple[int, int | None]:
    """(count, step of the last) of a checkpoint's snapshots (older ones list them all)."""
    if "snapshot_steps" in offsets:
        steps = offsets["snapshot_steps"]
        return len(steps), (steps[-1] if steps else None)
    return offsets["snapshots"], offsets["snapshot_last"]


def _reopen_snapshots(folder: RunFolder, count: int, last: int | None, n: int) -> SnapshotFile:
    """The run's genomes.npy (of ``n`` robots) cut back to the checkpoint's ``count``
    snapshots, the last at step ``last``; the genomes.npz of a run recorded before
    genomes.npy existed is converted first.

    Raises:
        ConfigError: the file is missing, is not this run's or holds too few snapshots.
    """
    npy, npz = folder / "genomes.npy", folder / "genomes.npz"
    if not npy.exists() and npz.exists():
        convert_npz(npz, npy)
        npz.unlink()
    if not npy.exists():
        raise ConfigError("genomes.npy", str(npy), "the run's genome snapshots (missing)")
    snaps = SnapshotFile(npy)
    try:
        robots = snaps.dtype["genomes"].shape[0]
        if robots != n:
            raise ConfigError("genomes.npy", f"{robots} robots", f"this run's {n} robots")
        snaps.keep(count, last)
    except BaseException:
        snaps.close()
        raise
    return snaps


def _fmt(v: Any) -> Any:
    """Shortest exact text of a number (numpy scalars included)."""
    if isinstance(v, bool | np.bool_):
        return int(v)
    if isinstance(v, float | np.floating):
        return repr(float(v))
    if isinstance(v, np.integer):
        return int(v)
    return v

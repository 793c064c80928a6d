"""Checkpoints: the complete state of a run in one verified file.

Layout: a magic line, one line of JSON header (format version, package version, step,
payload length and SHA-256), then the payload: a pickle of the world's
:meth:`~embodied.world.World.state_dict` at the run's last sync point (see
:mod:`embodied.runner`), the step count and state hash the replay from it must reach,
the genomes at the checkpoint's step, the recorder's offsets and the run's identity
(scenario, seed, run id and the resolved configuration: :mod:`embodied.resume` refuses
a checkpoint of another run). Writing goes to a temporary file that is fsynced, then the
current checkpoint becomes ``checkpoint.pkl.prev`` and the new one takes its name, so a
complete checkpoint exists at every instant; a failed write (disk full) removes its
temporary file and leaves the last checkpoint as it was. Loading checks the magic,
format, version, length and hash before it unpickles anything and raises
:class:`CheckpointError` (naming the file and what is wrong) otherwise; nothing is
touched on failure.

Checkpoints are pickles: load only checkpoints your own runs wrote.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
import pickle
import sys
from pathlib import Path
from typing import Any

from embodied.config import ConfigError

__all__ = ["FORMAT", "MAGIC", "CheckpointError", "load_checkpoint", "save_checkpoint"]

MAGIC = b"EMBODIED-CHECKPOINT\n"
# 2: genome snapshots in genomes.npz only; 3: unused noise rows in the state; 4: unused
# station draws too (a format 3 checkpoint has none left, so it still resumes exactly);
# 5: the state of the last sync point, the steps since and the state hash (the runner
# replays them); 3 and 4 hold the state at their step and still resume from it;
# 6: the run's identity, the first and last metrics rows only (not every row)
FORMAT = 6
READABLE = (3, 4, 5, 6)


class CheckpointError(ConfigError):
    """A checkpoint is missing, truncated, corrupted or from an incompatible version."""

    def __init__(self, path: Path, problem: str) -> None:
        super().__init__("checkpoint", str(path), problem)


def _compatible(version: str) -> bool:
    from embodied import __version__

    return version.split(".")[:2] == __version__.split(".")[:2]


def save_checkpoint(folder: Path, payload: dict[str, Any], step: int) -> bytes:
    """Write ``folder/checkpoint.pkl`` atomically; returns the payload bytes written."""
    from embodied import __version__

    data = pickle.dumps(payload, protocol=pickle.HIGHEST_PROTOCOL)
    header = {
        "format": FORMAT,
        "package_version": __version__,
        "step": step,
        "length": len(data),
        "sha256": hashlib.sha256(data).hexdigest(),
    }
    path = folder / "checkpoint.pkl"
    tmp = folder / "checkpoint.pkl.tmp"
    try:
        with open(tmp, "wb") as f:
            f.write(MAGIC)
            f.write(json.dumps(header).encode() + b"\n")
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
    except BaseException:
        with contextlib.suppress(OSError):
            tmp.unlink(missing_ok=True)
        raise
    if path.exists():
        os.replace(path, folder / "checkpoint.pkl.prev")
    os.replace(tmp, path)
    _fsync_dir(folder)
    return data


def _fsync_dir(folder: Path) -> None:
    try:
        fd = os.open(folder, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def read_checkpoint(path: Path) -> tuple[dict[str, Any], bytes]:
    """(header, payload bytes) of a checkpoint file, verified; raises CheckpointError."""
    try:
        raw = path.read_bytes()
    except OSError as exc:
        raise CheckpointError(path, f"a readable checkpoint ({exc.strerror})") from None
    if not raw.startswith(MAGIC):
        raise CheckpointError(path, "a checkpoint written by embodied (bad magic)")
    rest = raw[len(MAGIC) :]
    line, sep, data = rest.partition(b"\n")
    try:
        header = json.loads(line)
    except (ValueError, UnicodeDecodeError):
        raise CheckpointError(path, "a checkpoint with a readable header (corrupted)") from None
    if not sep or not isinstance(header, dict):
        raise CheckpointError(path, "a checkpoint with a readable header (truncated)")
    if header.get("format") not in READABLE:
        raise CheckpointError(
            path,
            f"checkpoint format {', '.join(map(str, READABLE[:-1]))} or {READABLE[-1]} "
            f"(found {header.get('format')})",
        )
    version = str(header.get("package_version"))
    if not _compatible(version):
        from embodied import __version__

        raise CheckpointError(
            path, f"a checkpoint from embodied {__version__.rsplit('.', 1)[0]}.x (found {version})"
        )
    if len(data) != header.get("length"):
        raise CheckpointError(
            path, f"{header.get('length')} payload bytes (found {len(data)}: truncated)"
        )
    if hashlib.sha256(data).hexdigest() != header.get("sha256"):
        raise CheckpointError(path, "a checkpoint whose hash matches its contents (corrupted)")
    return header, data


def load_checkpoint(
    folder: Path, check: Any = None, action: str = "using"
) -> tuple[dict[str, Any], dict[str, Any]]:
    """The newest valid checkpoint of a run folder: (header, payload).

    Falls back to ``checkpoint.pkl.prev`` when the current file is missing, damaged (a
    run killed while writing) or refused by ``check(path, header, payload) -> problem or
    None``, and says so on stderr (``warning: ...; <action> checkpoint.pkl.prev ...``);
    ``check`` may also raise to refuse outright. A resume passes the run's identity and
    data-file checks (:func:`embodied.resume.choose`).

    Raises:
        CheckpointError: no checkpoint passes (each one's problem, in one line), or none
            exists.
    """
    problems: list[CheckpointError] = []
    for name in ("checkpoint.pkl", "checkpoint.pkl.prev"):
        path = folder / name
        if not path.exists():
            continue
        try:
            header, data = read_checkpoint(path)
        except CheckpointError as exc:
            problems.append(exc)
            continue
        payload = pickle.loads(data)
        problem = check(path, header, payload) if check is not None else None
        if problem is not None:
            problems.append(CheckpointError(path, problem))
            continue
        for earlier in problems:
            print(
                f"warning: {earlier}; {action} {name} (step {header['step']}) instead",
                file=sys.stderr,
                flush=True,
            )
        return header, payload
    if len(problems) == 1:
        raise problems[0]
    if problems:
        first, second = (exc.allowed for exc in problems)
        prev = "the same" if first == second else second
        raise CheckpointError(problems[0].value, f"{first}; checkpoint.pkl.prev: {prev}")
    raise CheckpointError(
        folder / "checkpoint.pkl",
        "a run folder with a checkpoint (this one has none: its run stopped before its "
        f"first checkpoint; start it again with --out {folder} --force and the options "
        'it had, which config.json\'s "command" lists)',
    )

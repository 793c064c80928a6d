"""An exclusive lock on a folder for the life of a process: one writer per run folder.

A run, a resume and a sweep each hold ``.embodied.lock`` in their folder with
``fcntl.flock`` from before they touch anything until their last byte is written. A
second process finds the lock taken and is refused with one line (the CLI exits 2),
so two commands with the same ``--out`` can never interleave their writes. The kernel
drops the lock when its holder exits, however it exits (SIGKILL included), so a stale
lock file never blocks a later run; the file itself stays (removing it would let two
processes lock two different files of the same name).
"""

from __future__ import annotations

import contextlib
import fcntl
import os
from pathlib import Path

from embodied.config import ConfigError

__all__ = ["LOCK_NAME", "FolderLock", "busy"]

LOCK_NAME = ".embodied.lock"


def busy(folder: Path) -> str | None:
    """The process holding ``folder``'s lock (its pid, as the lock file says), or None
    when no process holds it. Creates nothing: a refusal must leave no trace."""
    try:
        fd = os.open(Path(folder) / LOCK_NAME, os.O_RDONLY)
    except OSError:
        return None
    try:
        fcntl.flock(fd, fcntl.LOCK_SH | fcntl.LOCK_NB)
    except OSError:
        holder = _holder(fd)
        return None if holder == str(os.getpid()) else holder  # this process's own lock
    finally:
        os.close(fd)  # closing drops a shared lock taken just now
    return None


class FolderLock:
    """Hold ``folder/.embodied.lock`` exclusively (the folder must exist).

    Args:
        folder: the folder to lock.
        option: the command-line option to name in the refusal (``--out``, ``--resume``).

    Raises:
        ConfigError: another process holds the lock, or the lock file cannot be made.
    """

    def __init__(self, folder: Path, option: str = "--out") -> None:
        self.path = Path(folder) / LOCK_NAME
        try:
            self._fd: int | None = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o644)
        except OSError as exc:
            raise ConfigError(
                option, str(folder), f"a writable folder ({exc.strerror}: {self.path.name})"
            ) from None
        try:
            fcntl.flock(self._fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            holder = _holder(self._fd)
            os.close(self._fd)
            self._fd = None
            raise ConfigError(option, str(folder), in_use(holder)) from None
        with contextlib.suppress(OSError):  # the pid is a courtesy for the message above
            os.ftruncate(self._fd, 0)
            os.write(self._fd, f"{os.getpid()}\n".encode())

    @property
    def held(self) -> bool:
        return self._fd is not None

    def release(self) -> None:
        """Give the lock up (idempotent)."""
        if self._fd is not None:
            os.close(self._fd)  # closing the descriptor drops the flock
            self._fd = None

    def __enter__(self) -> FolderLock:
        return self

    def __exit__(self, *exc: object) -> None:
        self.release()


def in_use(holder: str) -> str:
    """What a folder another process holds is refused with (the allowed-values text)."""
    return f"a folder no other process is using (process {holder} holds its lock)"


def _holder(fd: int) -> str:
    try:
        text = os.pread(fd, 32, 0).decode().strip()
    except (OSError, UnicodeDecodeError):
        return "another"
    return text if text.isdigit() else "another"

"""The rerun processes the project starts: native viewer, web server, headless viewer.

Every one is the real ``rerun`` binary (not the Python ``rerun`` wrapper, which would
leave the binary running when it is stopped), started in its own session and process
group, bound to 127.0.0.1, and stopped with its whole group by :meth:`RerunProcess.stop`.
On Linux the kernel also stops it if this process dies without cleaning up (killed by
SIGKILL). A process still running when the interpreter exits is stopped then.

:func:`start` waits until the process answers on its port and turns a failure to start
(no display, no Vulkan driver, a port taken) into one :class:`ViewerUnavailable` line.
"""

from __future__ import annotations

import atexit
import contextlib
import ctypes
import importlib.util
import os
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
import weakref
from collections.abc import Callable, Iterator, Sequence
from pathlib import Path

from embodied.config import ConfigError

__all__ = [
    "RerunProcess",
    "ViewerUnavailable",
    "free_port",
    "port_free",
    "rerun_binary",
    "start",
    "stop_signals",
]

HOST = "127.0.0.1"


class ViewerUnavailable(ConfigError):
    """A rerun viewer or server could not start; the message is one line saying why.

    A :class:`ConfigError`, so the command line prints it as one ``error:`` line and
    exits 2 (the user's machine lacks something, like a display or a Vulkan driver).
    """

    def __init__(self, message: str, option: str = "") -> None:
        ValueError.__init__(self, f"{option}: {message}" if option else message)
        self.key, self.value, self.allowed = option, None, message

    def reason(self) -> str:
        return self.allowed


def rerun_binary() -> str:
    """Path of the rerun binary shipped with rerun-sdk (``rerun_cli/rerun``), else the
    ``rerun`` command on PATH."""
    spec = importlib.util.find_spec("rerun_cli")
    if spec is not None and spec.origin is not None:
        exe = Path(spec.origin).with_name("rerun.exe" if os.name == "nt" else "rerun")
        if exe.is_file():
            return str(exe)
    found = shutil.which("rerun")
    if found is None:
        raise ViewerUnavailable("no rerun binary: reinstall rerun-sdk (pip install rerun-sdk)")
    return found


def port_free(port: int) -> bool:
    """Whether ``port`` can be bound on 127.0.0.1 (also false if a process holds it on
    0.0.0.0)."""
    with socket.socket() as s:
        try:
            s.bind((HOST, port))
        except OSError:
            return False
    return True


def free_port() -> int:
    with socket.socket() as s:
        s.bind((HOST, 0))
        return int(s.getsockname()[1])


def _die_with_parent() -> None:  # runs in the child between fork and exec
    with contextlib.suppress(Exception):
        ctypes.CDLL(None, use_errno=True).prctl(1, signal.SIGTERM)  # PR_SET_PDEATHSIG


_LIVE: weakref.WeakSet[RerunProcess] = weakref.WeakSet()


class RerunProcess:
    """One running rerun binary in its own process group.

    Args:
        args: arguments after the binary's path.
        what: what it is, for messages ("the viewer", "the web viewer server").
        port: the gRPC port it listens on (127.0.0.1).
    """

    def __init__(self, args: Sequence[str], what: str, port: int) -> None:
        self.what = what
        self.port = port
        self._log = tempfile.TemporaryFile()  # a pipe nobody reads would fill and block it
        # rerun's server keeps a temporary folder that a signal leaves behind: give it
        # one of ours, removed when the process is stopped
        self._tmp = tempfile.mkdtemp(prefix="embodied-rerun-")
        env = {**os.environ, "RERUN_APP_ONLY": "true", "TMPDIR": self._tmp}  # no analytics prompt
        self.proc = subprocess.Popen(
            [rerun_binary(), *args],
            stdin=subprocess.DEVNULL,
            stdout=subprocess.DEVNULL,
            stderr=self._log,
            env=env,
            start_new_session=True,
            preexec_fn=_die_with_parent if sys.platform.startswith("linux") else None,
        )
        self.pid = self.proc.pid
        _LIVE.add(self)
        weakref.finalize(self, _end, self.proc, self._tmp)

    def alive(self) -> bool:
        return self.proc.poll() is None

    def stderr(self) -> str:
        self._log.seek(0)
        return self._log.read().decode(errors="replace")

    def stop(self, timeout: float = 5.0) -> None:
        """SIGTERM to the process group, SIGKILL after ``timeout`` s; reaps the process
        and removes its temporary folder."""
        _end(self.proc, self._tmp, timeout)
        _LIVE.discard(self)
        with contextlib.suppress(OSError):
            self._log.close()

    def wait(self, stop: Callable[[], bool], poll: float = 0.2) -> None:
        """Block until the process exits or ``stop()`` is true."""
        while self.alive() and not stop():
            with contextlib.suppress(subprocess.TimeoutExpired):
                self.proc.wait(timeout=poll)

    def failure(self) -> str:
        """One line saying why the process exited (from its stderr)."""
        return _diagnose(self.stderr(), self.what, self.proc.returncode)


def _end(proc: subprocess.Popen[bytes], tmp: str, timeout: float = 5.0) -> None:
    _kill_group(proc, timeout)
    shutil.rmtree(tmp, ignore_errors=True)


def _kill_group(proc: subprocess.Popen[bytes], timeout: float = 5.0) -> None:
    if proc.poll() is None:
        for sig, wait in ((signal.SIGTERM, timeout), (signal.SIGKILL, timeout)):
            with contextlib.suppress(ProcessLookupError, PermissionError):
                os.killpg(proc.pid, sig)
            try:
                proc.wait(timeout=wait)
                break
            except subprocess.TimeoutExpired:
                continue
    else:  # the leader is gone: make sure nothing of its group is left
        with contextlib.suppress(ProcessLookupError, PermissionError):
            os.killpg(proc.pid, signal.SIGKILL)


@atexit.register
def _stop_all() -> None:
    for p in list(_LIVE):
        p.stop(timeout=2.0)


NO_DISPLAY = (
    "needs a display (DISPLAY or WAYLAND_DISPLAY is not set or unusable): "
    "use --serve for the web viewer instead"
)


def require_display(what: str = "the viewer", option: str = "--viewer") -> None:
    """Refuse at once, before any work, when a Linux machine has no display set at all
    (a headless server): the line the viewer's own failure gives, but before the world
    is built and its kernels compiled. Elsewhere (macOS, Windows) the viewer needs no
    such variable, and a display that is set but unusable is still found by the viewer."""
    if not sys.platform.startswith("linux"):
        return
    if not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
        raise ViewerUnavailable(f"{what} {NO_DISPLAY}", option=option)


def _diagnose(err: str, what: str, code: int | None) -> str:
    low = err.lower()
    if any(
        k in low
        for k in ("no graphics adapter", "failed to create render state", "failed to get render")
    ):
        return (
            f"{what} found no Vulkan or OpenGL driver: install one "
            "(on Debian/Ubuntu: apt-get install mesa-vulkan-drivers)"
        )
    if "neither wayland_display" in low or "failed to open display" in low:
        return f"{what} {NO_DISPLAY}"
    if "address already in use" in low or "addrinuse" in low:
        return f"{what} could not listen: its port is already in use"
    lines = [ln.strip() for ln in err.splitlines() if ln.strip()]
    panic = next((ln for ln in lines if "panicked" in ln), None)
    last = panic or (lines[-1] if lines else "")
    return f"{what} exited at start (status {code}): {_strip_ansi(last)[:300]}"


def _strip_ansi(s: str) -> str:
    import re

    return re.sub(r"\x1b\[[0-9;]*m", "", s)


def start(
    args: Sequence[str],
    what: str,
    port: int,
    ready: Callable[[RerunProcess], bool] | None = None,
    timeout: float = 60.0,
    option: str = "",
) -> RerunProcess:
    """Start the rerun binary with ``args`` and wait until it is usable.

    Usable means its gRPC port on 127.0.0.1 accepts connections and, if given,
    ``ready(process)`` is true (the native viewer listens before it has a renderer, so
    callers that need one ask it over the viewer-control API). ``option`` (the command
    line option that asked for it) starts the error message.

    Raises:
        ViewerUnavailable: the port is taken, the process exited (the reason from its
            stderr: no display, no Vulkan driver, ...) or it did not become usable.
    """
    if not port_free(port):
        raise ViewerUnavailable(f"port {port} on {HOST} is already in use (another rerun?)", option)
    p = RerunProcess(args, what, port)
    deadline = time.monotonic() + timeout
    try:
        listening = False
        while time.monotonic() < deadline:
            if not p.alive():
                raise ViewerUnavailable(p.failure(), option)
            if not listening:
                with socket.socket() as s:
                    listening = s.connect_ex((HOST, port)) == 0
            if listening and (ready is None or ready(p)):
                if p.alive():
                    return p
                raise ViewerUnavailable(p.failure(), option)
            time.sleep(0.1)
        raise ViewerUnavailable(f"{what} did not start within {timeout:.0f} s", option)
    except BaseException:
        p.stop()
        raise


def viewer_ready(url: str) -> Callable[[RerunProcess], bool]:
    """A ``ready`` test for :func:`start`: the viewer answers a viewer-control request
    (it does once its renderer is up)."""
    state: dict[str, object] = {}

    def ready(p: RerunProcess) -> bool:
        import rerun as rr

        try:
            client = state.get("client") or rr.experimental.ViewerClient(url)
            state["client"] = client
            client.get_state()  # type: ignore[attr-defined]
        except Exception:
            return False
        return True

    return ready


@contextlib.contextmanager
def stop_signals() -> Iterator[Callable[[], bool]]:
    """Within the block SIGINT and SIGTERM do not kill this process: they make the
    yielded ``stopped()`` true, so a wait loop can end and stop its processes."""
    got: list[int] = []
    old = {}

    def note(signum: int, frame: object) -> None:
        got.append(signum)

    for sig in (signal.SIGINT, signal.SIGTERM):
        with contextlib.suppress(ValueError):  # not the main thread
            old[sig] = signal.signal(sig, note)
    try:
        yield lambda: bool(got)
    finally:
        for sig, handler in old.items():
            signal.signal(sig, handler)

"""``embodied view`` / ``python -m viz``: open a run folder's recording, or render a PNG.

``embodied view RUN`` opens every recording of the run (``recording.rrd`` and the
``recording.partN.rrd`` of resumed sessions; or an ``.rrd`` file and its parts) in the
native viewer; ``--serve`` serves the web viewer on 127.0.0.1 instead; ``--png OUT``
renders a snapshot headlessly (needs a Vulkan driver: a GPU's, or Mesa's software
``lavapipe`` from Debian's ``mesa-vulkan-drivers``), at ``--step`` (default: the last
logged step), of the whole viewer or of one view. Each command waits for its viewer or
server (until the window is closed, or Ctrl-C / SIGTERM) and stops it, with its process
group, on the way out; a missing display or Vulkan driver is one ``error:`` line, exit 2.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from collections.abc import Sequence
from pathlib import Path

from embodied.args import Parser, path_arg
from embodied.config import ConfigError
from viz.procs import HOST, ViewerUnavailable, free_port, start, stop_signals, viewer_ready

__all__ = ["recordings_of", "snapshot", "view_main"]


def recordings_of(path: Path) -> list[Path]:
    """The recordings of a run folder (first session first: ``recording.rrd``, then the
    ``recording.partN.rrd`` of resumed sessions), or of one ``.rrd`` file (with its own
    ``.partN.rrd`` siblings, as a run with ``--rrd FILE`` writes them)."""
    if path.is_file():
        if path.suffix != ".rrd":
            return []
        first, folder, stem = path, path.parent, path.stem
    else:
        first, folder, stem = path / "recording.rrd", path, "recording"
    parts = sorted(
        folder.glob(f"{stem}.part*.rrd"), key=lambda p: int(p.stem.rsplit("part", 1)[-1] or 0)
    )
    return ([first] if first.exists() else []) + parts


# rerun shows its log messages as toasts over the views; a snapshot wants none of them
_QUIET = {"RUST_LOG": "error"}
_TOAST_S = 0.5


def snapshot(
    folder: Path,
    out: Path,
    step: int | None = None,
    size: tuple[int, int] = (1280, 720),
    view: str = "all",
    timeout: float = 60.0,
) -> Path:
    """Render the run's recording at ``step`` to a PNG through a headless viewer.

    The viewer is the rerun binary with ``--headless`` (software Vulkan works: Mesa's
    lavapipe), on 127.0.0.1, stopped with its process group whatever happens.

    Raises:
        ViewerUnavailable: no renderer (no Vulkan driver), or the viewer stopped.
        ConfigError: no recording there, ``step`` outside the logged steps, no such view.
    """
    import rerun as rr

    files = recordings_of(folder)
    if not files:
        raise ConfigError("RUN", str(folder), "a run folder holding recording.rrd, or an .rrd file")
    port = free_port()
    url = f"rerun+http://{HOST}:{port}/proxy"
    old = {k: os.environ.get(k) for k in _QUIET}
    os.environ.update(_QUIET)
    try:
        proc = start(
            [
                "--headless",
                "--renderer",
                "vulkan",
                "--bind",
                HOST,
                "--port",
                str(port),
                "--window-size",
                f"{size[0]}x{size[1]}",
                "--hide-welcome-screen",
            ],
            "the headless viewer",
            port,
            ready=viewer_ready(url),
            timeout=timeout,
            option="--png",
        )
    finally:
        for k, v in old.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v
    try:
        client = rr.experimental.ViewerClient(url)
        client.open([str(f.resolve()) for f in files])
        deadline = time.monotonic() + timeout
        state = client.get_state()
        while (state.loading or not _steps(state)) and time.monotonic() < deadline:
            time.sleep(0.2)
            state = client.get_state()
        lo, hi = _steps(state) or (0, 0)
        if step is None:
            step = hi
        elif not lo <= step <= hi:
            raise ConfigError("--step", step, f"a step of the recording, from {lo} to {hi}")
        client.set_time("step", sequence=int(step), play_state="paused")
        # the top bar holds only menus and badges ("Software rasterizer"): not for a figure
        client.run_command("ui.toggle_top_panel")
        view_id = None
        if view != "all":
            names = {v.name: v.view_id for v in client.get_state().views}
            # a view by its whole name or by its title before the colour key
            # ("performance" for "performance: max green, mean blue, min red")
            short = {n.split(":")[0]: i for n, i in names.items()}
            if view not in names and view not in short:
                quoted = ", ".join(repr(n) for n in sorted(short))
                raise ConfigError("--view", view, "all or one of " + quoted)
            view_id = names.get(view, short.get(view))
        time.sleep(1.0)  # let the viewer fetch the chunks around the cursor
        # rerun shows its start-up line ("Listening for gRPC connections ...") as a toast
        # over the top right view whatever RUST_LOG says, in about half the snapshots;
        # it is gone a moment after a first frame is taken
        client.take_screenshot(view_id)
        time.sleep(_TOAST_S)
        out.write_bytes(client.take_screenshot(view_id))
        return out
    except (ConnectionError, RuntimeError, TimeoutError) as exc:
        why = proc.failure() if not proc.alive() else f"the headless viewer failed: {exc}"
        raise ViewerUnavailable(why, "--png") from None
    finally:
        proc.stop()


def _steps(state) -> tuple[int, int] | None:
    for rec in state.recordings:
        for t in rec.timelines:
            if t.name == "step" and t.start is not None and t.end is not None:
                return int(t.start), int(t.end)
    return None


def view_main(argv: Sequence[str]) -> int:
    """``embodied view RUN [--png OUT | --serve]``; returns the exit status."""
    p = Parser(
        prog="embodied view",
        description="open a run folder's recording in the rerun viewer, or render a PNG of it",
    )
    p.add_argument("run", metavar="RUN", type=path_arg, help="a run folder, or an .rrd file")
    p.add_argument(
        "--png",
        type=path_arg,
        metavar="OUT",
        help="render a PNG snapshot to OUT (a name ending in .png; an existing one is "
        "replaced) instead",
    )
    p.add_argument("--step", type=int, help="snapshot at this step (default: the last)")
    p.add_argument(
        "--size", default="1280x720", help="snapshot size in pixels, WxH (default 1280x720)"
    )
    p.add_argument(
        "--view",
        default="all",
        help="snapshot one view: arena, performance, ... (its part of a --size window; "
        "default all: the whole viewer)",
    )
    p.add_argument("--serve", action="store_true", help="serve the web viewer on 127.0.0.1")
    a = p.parse_args(list(argv))
    try:
        return _view(a)
    except ConfigError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2


def _check_writable(path: Path) -> None:
    """Refuse ``path`` before the snapshot is rendered if no PNG can be written there (a
    folder, a folder that takes no files); the probe leaves nothing behind."""
    if path.is_dir():
        raise ConfigError("--png", str(path), "a file name, not a folder's")
    existed = path.exists()
    try:
        with open(path, "ab"):
            pass
    except OSError as exc:
        raise ConfigError(
            "--png", str(path), f"a file that can be written ({exc.strerror})"
        ) from None
    if not existed:
        path.unlink()


def _view(a: argparse.Namespace) -> int:
    files = recordings_of(a.run)
    if not files:
        if not a.run.exists():
            what = "no such file or folder"
        else:
            what = "no recording.rrd there; was it run with --no-rrd?"
        raise ConfigError(
            "RUN", str(a.run), f"a run folder holding recording.rrd, or an .rrd file ({what})"
        )
    if a.png is not None:
        try:
            w, h = (int(x) for x in a.size.lower().split("x"))
            if not (16 <= w <= 8192 and 16 <= h <= 8192):
                raise ValueError
        except ValueError:
            raise ConfigError(
                "--size", a.size, "WxH in pixels, 16 to 8192 each, e.g. 1280x720"
            ) from None
        if a.step is not None and a.step < 0:
            raise ConfigError("--step", a.step, "a step of the recording, 0 or more")
        if a.png.suffix.lower() != ".png":  # never a run's own files (recording.rrd, ...)
            raise ConfigError("--png", str(a.png), "a file name ending in .png")
        if a.png.parent and not a.png.parent.is_dir():
            raise ConfigError("--png", str(a.png), "a file in an existing folder")
        _check_writable(a.png)
        with stop_signals() as stopped:
            snapshot(a.run, a.png, a.step, (w, h), a.view)
            if stopped():
                return 130
        print(f"wrote {a.png}")
        return 0
    paths = [str(f) for f in files]
    if a.serve:
        from viz.logger import serve_web

        proc, url = serve_web(0, 0, quiet=True, files=paths)
        print(f"web viewer: {url}  (Ctrl-C to stop)", flush=True)
        what = "the web viewer server"
    else:
        port = free_port()
        proc = start(
            ["--bind", HOST, "--port", str(port), *paths],
            "the viewer",
            port,
            ready=viewer_ready(f"rerun+http://{HOST}:{port}/proxy"),
            option="view",
        )
        what = "the viewer"
    try:
        with stop_signals() as stopped:
            proc.wait(stopped)
            code = 130 if stopped() else 0
    finally:
        proc.stop()
    if code == 0 and proc.proc.returncode not in (0, None, -15):
        print(f"error: {what} exited with status {proc.proc.returncode}", file=sys.stderr)
        return 1
    return code

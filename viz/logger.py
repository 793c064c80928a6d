"""The rerun observer: logs a world's arena, robots, gene transfers and time series.

:class:`RerunLogger` reads the world's arrays after a step and turns them into rerun
calls; the world never knows it exists. All per-frame work (building arrays, colours)
happens only on the frames it logs, every ``viz.every`` steps; time series are
collected per recording interval and sent in batches with ``send_columns``.

Entity layout (rerun's 2D view is y-down, so every y is flipped):

``arena/floor`` (an image of the floor the ground sensors read: grey level, powered floor
tinted yellow, stations blue), ``arena/walls``, ``arena/obstacles``, ``arena/zones``,
``arena/lights`` (static),
``arena/robots`` (disks, and arrows for their headings), ``arena/objects``,
``arena/transfers`` (arrows from sender to receiver of the genes accepted since the last
frame), ``arena/<name>`` (what the scenario's processes draw: ``arena/items``),
``arena/stations`` (occupancy labels, and what a station that runs empty still holds or
"dark"), ``arena/stations_dark`` (a dark disc over each empty station), ``arena/rays``
(IR rays of ``viz.rays_of``),
``metrics/performance/{mean,min,max}``, ``metrics/battery``, ``metrics/active``,
``metrics/genes/{sent,accepted}``, ``metrics/diversity``.
"""

from __future__ import annotations

import atexit
import ctypes
import errno
import math
import os
import resource
import socket
import stat
import sys
import threading
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from embodied.arena import Box, ChargingStation, Circle, Cylinder, Polygon, PoweredFloor, Rect, Wall
from embodied.config import ConfigError
from embodied.metrics import population_metrics
from embodied.world import World
from viz.procs import (
    HOST,
    RerunProcess,
    ViewerUnavailable,
    free_port,
    port_free,
    start,
    stop_signals,
    viewer_ready,
)
from viz.repair import verify_recording

__all__ = [
    "SERIES",
    "RerunLogger",
    "blueprint",
    "colormap",
    "recording_write_error",
    "serve_web",
    "spawn_viewer",
]

SERIES = {
    "performance/mean": "mean_performance",
    "performance/min": "min_performance",
    "performance/max": "max_performance",
    "battery": "mean_battery",
    "active": "active_robots",
    "genes/sent": "genes_sent",
    "genes/accepted": "genes_accepted",
    "diversity": "diversity",
}

# legend name and colour of each series: mid-tone colours readable on dark and light themes
SERIES_STYLE = {
    "performance/mean": ("mean", (31, 119, 180)),
    "performance/min": ("min", (214, 39, 40)),
    "performance/max": ("max", (44, 160, 44)),
    "battery": ("mean battery (fraction of capacity)", (230, 120, 0)),
    "active": ("active robots", (44, 160, 44)),
    "genes/sent": ("sent", (31, 119, 180)),
    "genes/accepted": ("accepted", (200, 60, 160)),
    "diversity": ("genetic diversity", (148, 103, 189)),
}

# viridis-like anchors, from 0 to 1
_ANCHORS = np.array(
    [[68, 1, 84], [59, 82, 139], [33, 145, 140], [94, 201, 98], [253, 231, 37]], dtype=float
)
GREY = np.array([120, 120, 120, 255], dtype=np.uint8)


def _ramp(levels: int = 256) -> np.ndarray:
    v = np.linspace(0.0, 1.0, levels) * (len(_ANCHORS) - 1)
    i = np.minimum(v.astype(int), len(_ANCHORS) - 2)
    w = (v - i)[:, None]
    rgb = (1 - w) * _ANCHORS[i] + w * _ANCHORS[i + 1]
    return np.column_stack([rgb, np.full(levels, 255)]).round().astype(np.uint8)


_RAMP = _ramp()


def colormap(values: np.ndarray) -> np.ndarray:
    """(N,) values in [0, 1] to (N, 4) uint8 RGBA along a viridis-like ramp of 256 steps
    (a table lookup: interpolating per frame was most of the logger's cost at 20 robots);
    NaN maps to 0, values outside [0, 1] to the ends."""
    x = np.asarray(values, dtype=np.float64) * (len(_RAMP) - 1) + 0.5
    return _RAMP.take(np.fmin(np.fmax(x, 0.0), len(_RAMP) - 1).astype(np.intp), axis=0)


def lineage_colors(founders: np.ndarray) -> np.ndarray:
    """Colour each robot by the founder most of its genome descends from."""
    if founders.shape[1] == 0:
        return np.tile(GREY, (founders.shape[0], 1))
    s = np.sort(founders, axis=1)
    n, g = s.shape
    new_run = np.ones_like(s, dtype=bool)
    new_run[:, 1:] = s[:, 1:] != s[:, :-1]
    run_id = np.cumsum(new_run, axis=1)
    best = np.zeros(n, dtype=np.int64)
    best_len = np.zeros(n, dtype=np.int64)
    for k in range(1, g + 1):
        length = (run_id == k).sum(axis=1)
        pick = np.take_along_axis(s, np.argmax(run_id == k, axis=1)[:, None], 1)[:, 0]
        better = length > best_len
        best[better], best_len[better] = pick[better], length[better]
    hue = (best * 0.61803398875) % 1.0
    return _hsv(hue, 0.65, 0.95)


def _hsv(h: np.ndarray, s: float, v: float) -> np.ndarray:
    """(N,) hues in [0, 1) at fixed saturation and value to (N, 4) uint8 RGBA."""
    k = (np.arange(3)[None, :] * 4 / 6 + 5 / 6 + h[:, None]) % 1.0 * 6
    rgb = v - v * s * np.clip(np.minimum(k, 4 - k), 0, 1)
    return np.column_stack([rgb * 255, np.full(len(h), 255)]).astype(np.uint8)


def _series_view(origin: str, name: str, contents: Any = None, y: Any = None) -> Any:
    """A time series over the whole run (rerun's default follows ~1,000 steps around the
    time cursor), optionally on a fixed y range. No legend box, which sat on the curves
    whichever corner it took: the view's name says which colour is which."""
    whole = rr.TimeRange(
        start=rrb.TimeRangeBoundary.infinite(), end=rrb.TimeRangeBoundary.infinite()
    )
    return rrb.TimeSeriesView(
        origin=origin,
        name=name,
        contents=contents if contents is not None else "$origin/**",
        axis_x=rrb.TimeAxis(view_range=whole),
        axis_y=rrb.ScalarAxis(range=y) if y is not None else None,
        time_ranges=[
            rrb.VisibleTimeRange(
                "step", start=rrb.TimeRangeBoundary.infinite(), end=rrb.TimeRangeBoundary.infinite()
            )
        ],
        plot_legend=rrb.PlotLegend(visible=False),
    )


#: The arena view's title by ``viz.color_by``: what a robot's colour says.
ARENA_TITLES = {
    "performance": "arena: robots by performance, purple 0 to yellow 1, grey dead",
    "battery": "arena: robots by battery, purple empty to yellow full, grey dead",
    "lineage": "arena: robots by the founder most of their genome descends from, grey dead",
}


def blueprint(
    bounds: tuple[float, float, float, float] | None = None,
    robots: int | None = None,
    color_by: str = "performance",
    transfers: bool = True,
) -> rrb.Blueprint:
    """Arena view on the left (framing the arena's bounds, its title naming what the
    robots' colours mean), time series on the right, each on an axis that suits it:
    performance and genes per step (each interval's mean), then three lower strips,
    active robots (0 to ``robots``), mean battery and genetic diversity (each 0 to 1)."""
    framed = {}
    if bounds is not None:
        x0, y0, x1, y1 = bounds
        pad = 0.04 * max(x1 - x0, y1 - y0)
        framed["visual_bounds"] = rrb.VisualBounds2D(
            x_range=[x0 - pad, x1 + pad], y_range=[-y1 - pad, -y0 + pad]
        )
    title = ARENA_TITLES[color_by] + (", pink arrows genes accepted" if transfers else "")
    arena_view = rrb.Spatial2DView(origin="arena", name=title, **framed)
    return rrb.Blueprint(
        rrb.Horizontal(
            arena_view,
            rrb.Vertical(
                _series_view("metrics/performance", "performance: max green, mean blue, min red"),
                _series_view("metrics/genes", "genes per step: sent blue, accepted pink"),
                _series_view(
                    "metrics/active",
                    "active: robots",
                    y=(0.0, float(robots) * 1.05) if robots else None,
                ),
                _series_view("metrics/battery", "battery: mean, of capacity", y=(0.0, 1.05)),
                _series_view("metrics/diversity", "diversity: genetic", y=(0.0, 1.05)),
                # full-width strips: side by side, a third of the column cut their titles
                row_shares=[3, 3, 1.6, 1.6, 1.6],
            ),
            column_shares=[3, 2],
        ),
        collapse_panels=True,
    )


class RerunLogger:
    """Observer that logs a world to rerun.

    The recording file gets everything; a live sink (the native viewer with ``spawn``,
    the web viewer's server with ``serve``) gets the same data on a second stream, so
    that losing the viewer (its window closed, the process gone) only drops that stream:
    a warning, and the run and its file carry on. The live stream is thinned to at most
    :attr:`LIVE_FPS` frames a second of wall time (each with the transfer arrows of the
    frames left out before it, and always the last frame). Flushes to a live sink are
    bounded (``LIVE_FLUSH_S``), so a run never blocks on a viewer.

    The recording file is the viewer's copy of the run, not its data: when the next
    batch of frames would not fit (a full disk, a file-size limit) the logger closes the
    file whole, warns once (:attr:`recording_lost`) and sends nothing more to it, and
    the run goes on. rerun writes the file from a thread of its own, so the logger checks
    the room itself before each batch (:meth:`_room_for`); a write that fails in
    rerun's thread all the same is found at the next :meth:`sync` or at :meth:`close`
    and named by :func:`recording_write_error`.

    Args:
        world: the world to watch.
        scenario: application name shown in the viewer.
        path: recording file to write, or None.
        spawn: spawn the native viewer (127.0.0.1, a free port) and stream to it.
        serve: serve the web viewer on 127.0.0.1 (ports ``serve_port`` and ``web_port``,
            or free ones, said plainly, if those are taken) and stream to it.
        recording_id: rerun recording id (a resumed run reuses its run's id).
        every: frame cadence (default ``viz.every``).
        quiet: print nothing but warnings.
        viewer_optional: if the viewer or server cannot start, warn and go on recording
            to ``path`` instead of raising.

    Raises:
        ViewerUnavailable: a viewer or server could not start (no display, no Vulkan
            driver, ...), before anything is written.
    """

    LIVE_FLUSH_S = 15.0
    #: How long :meth:`sync` and :meth:`close` wait for rerun's writer to reach the file:
    #: bounded only against a hung disk.
    FILE_FLUSH_S = 120.0
    #: The fewest bytes a robot's frame is taken to need in the file, when the room for
    #: the next batch is checked (:meth:`_room_for`): about 40 are measured.
    FRAME_BYTES = 64.0
    #: Frames are sent in batches. A send costs about a millisecond whatever its size
    #: (rerun builds its chunks in Python), so a recording file gets batches of about
    #: ``SEND_POINTS`` robot positions (between ``MIN_BATCH`` and ``MAX_BATCH``
    #: frames); a live viewer gets each of its frames (:attr:`LIVE_FPS`) at once.
    SEND_POINTS = 20_000
    MIN_BATCH = 10
    MAX_BATCH = 1000
    #: A live viewer gets at most this many frames a second of wall time (the file gets
    #: every frame): a fast run makes hundreds of frames a second, more than the web
    #: viewer in a browser without a GPU takes in, which then fell further and further
    #: behind the run; at 30 it still fell behind, at 10 it keeps up (docs/performance.md,
    #: "A live view that keeps up").
    LIVE_FPS = 10.0

    def __init__(
        self,
        world: World,
        scenario: str = "embodied",
        path: str | Path | None = None,
        spawn: bool = False,
        serve: bool = False,
        recording_id: str | None = None,
        every: int | None = None,
        quiet: bool = True,
        serve_port: int = 9876,
        web_port: int = 9090,
        viewer_optional: bool = False,
        gaps: tuple[int, ...] = (),
    ) -> None:
        self.cfg = world.cfg
        self.gaps = gaps
        self.every = every or world.cfg.viz.every
        self.record_every = world.cfg.record.every
        self.path = Path(path) if path is not None else None
        self.quiet = quiet
        self.url: str | None = None
        self.live: rr.RecordingStream | None = None
        self.viewer_lost: str | None = None
        self._procs: list[RerunProcess] = []
        live_urls: list[str] = []
        try:
            if serve:
                server, self.url = serve_web(serve_port, web_port, quiet=quiet)
                self._procs.append(server)
                live_urls.append(f"rerun+http://{HOST}:{server.port}/proxy")
            if spawn:
                viewer = spawn_viewer()
                self._procs.append(viewer)
                live_urls.append(f"rerun+http://{HOST}:{viewer.port}/proxy")
        except ViewerUnavailable as exc:
            self.stop_server()
            live_urls = []
            if not viewer_optional or self.path is None:
                raise
            _warn(f"{exc}; the run goes on, recording to {self.path}")
        if self.path is None and not live_urls:
            raise ValueError("RerunLogger needs a path, spawn or serve")
        app = f"embodied-{scenario}"
        self.rec = rr.RecordingStream(app, recording_id=recording_id)
        # a pipe or a device (/dev/null) has no size to check nor a footer to look for
        p = self.path
        self._regular = p is not None and (p.is_file() or not p.exists())
        if self.path is not None:
            try:
                self.rec.set_sinks(rr.FileSink(str(self.path)))
            except RuntimeError as exc:  # rerun could not create the file or write to it
                self.stop_server()
                why = f"a file rerun can write ({exc})"
                raise ConfigError("--rrd", str(self.path), why) from None
            if live_urls:
                self.live = rr.RecordingStream(app, recording_id=recording_id)
                self.live.set_sinks(*(rr.GrpcSink(u) for u in live_urls))
        else:
            self.rec.set_sinks(*(rr.GrpcSink(u) for u in live_urls))
            self.live = self.rec
        self._streams = [self.rec]
        if self.live is not None and self.live is not self.rec:
            self._streams.append(self.live)
        self._out = _Tee(lambda: self._streams)
        self._to_file = _Tee(lambda: [self.rec] if self.path is not None else [])
        self._to_live = _Tee(lambda: [self.live] if self.live is not None else [])
        self._clock = time.monotonic  # the wall clock the live stream is thinned by
        self._live_next = 0.0
        self._final = False
        self._live_carry: list[np.ndarray] = []
        viz = world.cfg.viz
        bp = blueprint(world.arena.bounds, world.n, viz.color_by, viz.transfers)
        for r in self._streams:
            r.send_blueprint(bp)
        self._series: dict[str, list[float]] = {k: [] for k in SERIES}
        self._series_steps: list[int] = []
        # genes sent and accepted up to the last series point (the world's totals)
        self._counted = (world.total_sent, world.total_accepted)
        # (sender, receiver) of the genes accepted since the last frame: rows [0, _tn)
        self._tbuf = np.zeros((64, 2), np.int64)
        self._tn = 0
        self._station_radius = np.array([z.radius for z in world.floor.stations], dtype=np.float32)
        self._station_key: bytes | None = None
        self._station_marks: tuple[list[str], Any] = ([], None)
        self._frames: dict[str, list[Any]] = {
            k: [] for k in ("cylinders", "boxes", "transfers", "stations", "station_dark")
        }
        self.batch = min(self.MAX_BATCH, max(self.MIN_BATCH, self.SEND_POINTS // world.n))
        self.series_batch = 20 if self.live is not None else 200
        viz = world.cfg.viz
        self._color_by, self._rays, self._draw_transfers = (
            viz.color_by,
            bool(viz.rays_of),
            viz.transfers,
        )
        self._objects = len(world.obj_pos) > 0
        self._drawers = tuple(p.draw for p in world.processes if getattr(p, "draw", None))
        self._buffers(world.n)
        self._closed = False
        self.file_error: OSError | None = None
        #: what stopped the recording file, and at which step (None: nothing)
        self.recording_lost: str | None = None
        self.recording_stopped_at: int | None = None
        self._file_closed = False
        self._file_size = self._unmeasured = 0
        self._room_error: OSError | None = None
        self._file_last: int | None = None  # the step of the last frame sent to the file
        self._frame_bytes = self.FRAME_BYTES
        self.frames = 0
        self.step = self._series_from = world.step_index

    # ------------------------------------------------------------------ observer

    def on_start(self, world: World) -> None:
        self.step = self._series_from = world.step_index
        self._counted = (world.total_sent, world.total_accepted)
        self._room_for(0)
        if self._room_error is not None:
            self._stop_file()
        self._log_static(world)
        self._log_constant_parts(world)
        for step in self.gaps:  # an earlier part stopped short: no line across its gap
            self._clear("metrics", step, self._out)
        if self._regular:  # the room check measures the frames' bytes from here on
            self._flush_file()
            if self.file_error is None:
                self._file_size = os.stat(self.path).st_size
        self._frame(world)

    def on_step(self, world: World) -> None:
        if self._draw_transfers and world.receptions.n and world.step_accepted:
            ints, _ = world.receptions.rows()
            # every logged row is accepted unless the run records every hearing
            acc = ints if len(ints) == world.step_accepted else ints[ints[:, 4] == 1]
            a, m = self._tn, len(acc)
            if a + m > len(self._tbuf):
                self._tbuf = np.concatenate([self._tbuf[:a], np.zeros((a + m, 2), np.int64)])
            self._tbuf[a : a + m] = acc[:, 1:3]
            self._tn = a + m
        t = self.step = world.step_index
        if t % self.record_every == 0:
            self._collect_series(world)
        if t % self.every == 0:
            self._frame(world)

    def on_end(self, world: World) -> None:
        self._final = True
        if world.step_index % self.every:
            self._frame(world)
        if world.step_index % self.record_every:
            self._collect_series(world)
        self.close()

    def sync(self) -> None:
        """Send every buffered frame and series point and wait until the recording file
        holds them. The run calls this before each checkpoint: a run killed after it
        then loses no frame from before the checkpoint, the step its resume records
        from (frames are buffered up to :attr:`MAX_BATCH` at a time)."""
        if self._closed:
            return
        self._flush_frames()
        self._flush_series()
        self._flush_file()

    def close(self) -> None:
        """Send what is buffered and close the recording. Never raises for a viewer nor
        for the file: a live sink gets at most ``LIVE_FLUSH_S`` seconds; its processes
        stay up (see :meth:`serve_until_interrupted`)."""
        if self._closed:
            return
        self._closed = True
        self._flush_frames()
        self._flush_series()
        if self.live is not None and self.live is not self.rec:
            self._flush_live()
        if self.path is not None and self.file_error is None:
            self._flush_file()
            if self.file_error is None:
                self._close_file()
                if self._regular and not _has_footer(self.path):
                    problem = verify_recording(self.path)
                    if problem is not None:  # rerun's writer could not add the footer
                        self._lose_file(recording_write_error(self.path, problem, 0.0))
        elif self.path is None and self.live is not None:
            self._flush_live()

    def _flush_file(self) -> None:
        """Wait until the recording file holds everything sent."""
        if self.path is None or self.file_error is not None:
            return
        try:
            self.rec.flush(timeout_sec=self.FILE_FLUSH_S)
        except Exception as exc:  # rerun raises RuntimeError for a dead writer or a timeout
            err = recording_write_error(self.path, exc, self.FILE_FLUSH_S)
            self._lose_file(err, stuck=_timed_out(exc))

    def _room_for(self, frames: int) -> int:
        """How many of the next ``frames`` the recording file has room for; when not
        all of them, :attr:`_room_error` says why (:meth:`_flush_frames` sends those
        that fit and asks again, and closes the file whole when none does).

        rerun writes the file from a thread of its own, and a write that fails there
        cuts the file without its footer and can leave that thread's flush waiting for
        good, so that the stream can neither flush nor close, nor the process exit: the
        logger stops first, while the frames and the footer still fit. A frame is taken
        to need one and a half times a robot's bytes a frame in the last large batch (at
        least :attr:`FRAME_BYTES`) for every robot; the footer a sixteenth of the file
        (about 2 % of it is measured); and 256 kB are kept spare."""
        if not self._regular or self.file_error is not None:
            return frames
        size = os.stat(self.path).st_size
        if self._unmeasured >= 1000:  # small batches are mostly their chunks' headers
            grown = (size - self._file_size) / self._unmeasured
            self._frame_bytes = max(self.FRAME_BYTES, grown)
        n = self._pos.shape[1]
        per = 1.5 * n * self._frame_bytes
        keep = size // 16 + (256 << 10)
        limit, free = _limit_and_free(self.path)
        to_limit = limit - size - keep
        spare = min(to_limit, free - keep)
        fit = min(frames, int(spare // per)) if spare > 0 else 0
        self._file_size, self._unmeasured = size, fit * n
        if fit == frames and spare >= 0:
            return fit
        if to_limit <= free - keep:
            why = f"File too large (the next frames would pass the size limit, {limit:,} bytes)"
            err = OSError(errno.EFBIG, why, str(self.path))
        else:
            mb = f"{(frames * per + keep) / 1e6:.1f} MB needed, {free / 1e6:.1f} MB free"
            err = OSError(errno.ENOSPC, f"No space left on device ({mb})", str(self.path))
        self._room_error = err
        return fit

    def _stop_file(self) -> None:
        """Close the file whole after the frames :meth:`_room_for` had room for."""
        err = self._room_error
        self._flush_series()  # the series points gathered so far belong in it too
        if self._file_last is not None:
            self._clear("arena", self._file_last + 1, self._to_file)  # no frame after it
        self._flush_file()
        if self.file_error is None:
            self._close_file()
            if not _has_footer(self.path):  # the footer did not fit after all
                err = recording_write_error(self.path, "no footer", 0.0)
            self._lose_file(err)

    def _clear(self, path: str, step: int, out: _Tee) -> None:
        """Empty ``path`` and what is under it from ``step`` on (its static parts stay):
        the arena then shows no robots where the file has no frames, and a plot breaks
        its lines there (rerun draws a clear in a series as a hole)."""
        out.set_time("step", sequence=step)
        out.set_time("sim_time", duration=step * self.cfg.run.dt)
        out.log(path, rr.Clear(recursive=True))

    def _lose_file(self, err: OSError, stuck: bool = False) -> None:
        """Send nothing more to the file, and warn once. ``stuck``: a flush timed out,
        so rerun's writer is stuck and closing its stream would wait for good. rerun
        closes every stream at exit, and every stream nothing refers to any more: this
        one is kept alive to the end of the process, and rerun's exit handler is not
        run."""
        self.file_error = err
        self.recording_stopped_at = self.step
        last = "none" if self._file_last is None else f"step {self._file_last:,}"
        self.recording_lost = f"{err}; its last frame sent is {last}"
        self._streams = [r for r in self._streams if r is not self.rec]
        self._to_file = _Tee(list)
        if stuck:
            self._file_closed = True
            ctypes.pythonapi.Py_IncRef(ctypes.py_object(self.rec))  # never freed
            atexit.unregister(getattr(rr, "rerun_shutdown", lambda: None))
        else:
            self._close_file()
        whole = not self._regular or (not stuck and _has_footer(self.path))
        _warn(
            f"{err}; the recording stops at step {self.step:,} (its last frame sent is "
            f"{last}"
            + ("" if whole else "; the file has no footer, which a resume of the run gives back")
            + ") and the run goes on"
        )

    def _close_file(self) -> None:
        """Close the recording stream (rerun then writes the file's footer)."""
        if not self._file_closed:
            self._file_closed = True
            self.rec.disconnect()

    def _flush_live(self) -> None:
        live = self.live
        if live is None:
            return
        deadline = time.monotonic() + self.LIVE_FLUSH_S
        while True:
            if self._check_live():
                return
            try:
                live.flush(timeout_sec=min(1.0, max(0.0, deadline - time.monotonic())))
                return
            except Exception as exc:  # rerun raises RuntimeError for a timeout or a lost sink
                late = time.monotonic() >= deadline
                if late or "timed out" not in str(exc):
                    self._lose_viewer(
                        f"did not take the last data within {self.LIVE_FLUSH_S:.0f} s"
                        if late
                        else f"cannot be reached ({exc})"
                    )
                    return

    def _check_live(self) -> bool:
        """Whether the live sink is lost (its process exited); warns once if so."""
        if self.live is None:
            return True
        gone = next((p for p in self._procs if not p.alive()), None)
        if gone is not None:
            self._lose_viewer("was closed" if gone.proc.returncode == 0 else "exited")
            return True
        return False

    def _lose_viewer(self, why: str) -> None:
        what = " and ".join(p.what for p in self._procs) or "the viewer"
        self.viewer_lost = f"{what} {why} at step {self.step}"
        tail = f"; the run goes on, recording to {self.path}" if self.path else ""
        _warn(self.viewer_lost + tail)
        live, self.live = self.live, None
        self._streams = [r for r in self._streams if r is not live]
        if live is not None:
            # disconnecting waits for a last connection attempt: not on the run's time
            threading.Thread(target=live.disconnect, daemon=True).start()

    def serve_until_interrupted(self, wait: bool = True) -> None:
        """After the run: keep the viewer window or the web viewer up until the user
        closes the window or presses Ctrl-C (or the process gets SIGTERM), then stop every
        rerun process this logger started. ``wait=False`` stops them at once, as does a
        viewer already lost (hung, or cut off by a failed flush)."""
        alive = [p for p in self._procs if p.alive()]
        if wait and alive and self.viewer_lost is None:
            if any(p.what == WEB for p in alive):
                msg = f"the web viewer stays up at {self.url}; press Ctrl-C to stop it"
            else:
                msg = "the viewer stays open: close its window (or press Ctrl-C) to end"
            with stop_signals() as stopped:
                if not self.quiet:
                    print(msg, flush=True)
                for p in alive:
                    p.wait(stopped)
        self.stop_server()

    def stop_server(self) -> None:
        """Stop every rerun process this logger started (with their process groups)."""
        live, self.live = self.live, None
        if live is not None and any(p.alive() for p in self._procs):
            # close the stream first, so rerun does not log a severed connection
            t = threading.Thread(target=live.disconnect, daemon=True)
            t.start()
            t.join(timeout=5.0)
        for p in self._procs:
            p.stop()
        self._procs = []

    # ------------------------------------------------------------------ logging

    def _log_static(self, world: World) -> None:
        rec, a = self._out, world.arena
        rgba, (x0, y1), cell = floor_image(world)
        rec.log("arena/floor", rr.Transform3D(translation=[x0, -y1, 0.0], scale=cell), static=True)
        rec.log(
            "arena/floor",
            rr.Image(rgba, color_model="RGBA", draw_order=-20, magnification_filter="Linear"),
            static=True,
        )
        boundary = np.asarray(a.boundary, dtype=float)
        rec.log(
            "arena/walls",
            rr.LineStrips2D(
                [_flip(np.vstack([boundary, boundary[:1]]))],
                colors=[[40, 40, 40]],
                radii=[a.wall_thickness / 4],
            ),
            static=True,
        )
        polys, circles = [], []
        for ob in a.obstacles:
            if isinstance(ob, Cylinder):
                circles.append((*ob.center, ob.radius))
            elif isinstance(ob, Box | Wall):
                p = np.asarray(ob.polygon())
                polys.append(_flip(np.vstack([p, p[:1]])))
        if polys:
            rec.log(
                "arena/obstacles/polygons",
                rr.LineStrips2D(polys, colors=[[90, 60, 40]]),
                static=True,
            )
        if circles:
            c = np.array(circles)
            rec.log(
                "arena/obstacles/cylinders",
                rr.Points2D(_flip(c[:, :2]), radii=c[:, 2], colors=[[90, 60, 40]]),
                static=True,
            )
        for k, z in enumerate(a.zones):
            kind = (
                "powered floor"
                if isinstance(z, PoweredFloor)
                else "charging station"
                if isinstance(z, ChargingStation)
                else "patch"
            )
            g = int(255 * z.grey)
            color = {
                "powered floor": [255, 230, 150, 90],
                "charging station": [80, 160, 255, 120],
                "patch": [g, g, g, 255],
            }[kind]
            if kind != "patch":  # a patch is its floor colour; a label would say nothing
                cx, cy = _zone_label_at(z.shape)
                _label(rec, f"arena/zones/{k}/label", cx, cy, kind, LABEL_COLORS[kind])
            shape = z.shape
            path = f"arena/zones/{k}"
            if isinstance(shape, Circle):
                rec.log(
                    path,
                    rr.Points2D(
                        _flip(np.array([[shape.cx, shape.cy]])),
                        radii=[shape.r],
                        colors=[color],
                        draw_order=-10,
                    ),
                    static=True,
                )
            else:
                poly = np.asarray(shape.polygon() if isinstance(shape, Rect | Polygon) else [])
                if isinstance(shape, Rect):
                    rec.log(
                        path,
                        rr.Boxes2D(
                            mins=[[shape.x0, -shape.y1]],
                            sizes=[[shape.x1 - shape.x0, shape.y1 - shape.y0]],
                            colors=[color],
                            draw_order=-10,
                        ),
                        static=True,
                    )
                else:
                    rec.log(
                        path,
                        rr.LineStrips2D([_flip(np.vstack([poly, poly[:1]]))], colors=[color]),
                        static=True,
                    )
        if a.lights:
            pts = np.array([li.position for li in a.lights])
            rec.log(
                "arena/lights",
                # under what a process draws (two lamps lit in turn repaint them)
                rr.Points2D(_flip(pts), radii=[0.02], colors=[[255, 200, 0]], draw_order=7),
                static=True,
            )
            for k, (x, y) in enumerate(pts):
                _label(rec, f"arena/lights/label{k}", x, y, "light", LABEL_COLORS["light"])
            # a ring over the robots, which crowd on a lamp and hid it
            turn = np.linspace(0.0, 2.0 * np.pi, 33)
            ring = 0.06 * np.stack([np.cos(turn), np.sin(turn)], axis=1)
            rec.log(
                "arena/lights/rings",
                rr.LineStrips2D(
                    [_flip(c + ring) for c in pts],
                    radii=[0.005],
                    colors=[[255, 110, 20]],
                    draw_order=13,
                ),
                static=True,
            )

    def _log_constant_parts(self, world: World) -> None:
        """Components that never change are logged once, statically."""
        rec, r, n = self._out, world.cfg.robot.radius, world.n
        for path, (name, color) in SERIES_STYLE.items():
            rec.log(
                f"metrics/{path}", rr.SeriesLines(names=name, colors=[color], widths=2), static=True
            )
        rec.log(
            "arena/robots",
            rr.Points2D.from_fields(
                radii=np.full(n, r, np.float32),
                labels=[str(i) for i in range(n)],
                show_labels=False,
                draw_order=10,
            ),
            static=True,
        )
        rec.log(  # heading marks on the robots' own entity: a frame's disks and marks are
            # one chunk, which a live viewer cannot show half of (it did, as two entities)
            "arena/robots",
            rr.Arrows2D.from_fields(colors=[[255, 255, 255]], radii=[r / 10], draw_order=11),
            static=True,
        )
        sc = world.scene
        cyl = sc.object_kind == 0
        if cyl.any():
            rec.log(
                "arena/objects/cylinders",
                rr.Points2D.from_fields(
                    radii=sc.dyn_circ[n:][cyl, 2].astype(np.float32),
                    colors=[[200, 80, 60]],
                    draw_order=9,
                ),
                static=True,
            )
        if (~cyl).any():
            rec.log(
                "arena/objects/boxes",
                rr.LineStrips2D.from_fields(colors=[[200, 80, 60]], draw_order=9),
                static=True,
            )
        rec.log(
            "arena/transfers",
            rr.Arrows2D.from_fields(colors=[[255, 60, 200]], radii=[r / 6], draw_order=12),
            static=True,
        )
        fl = world.floor
        if fl.n_stations:
            above = fl.station_center + np.stack(
                [np.zeros(fl.n_stations), self._station_radius + 0.03], axis=1
            )  # off the disc, where robots park
            rec.log(
                "arena/stations",
                rr.Points2D.from_fields(
                    positions=_flip(above), radii=[0.005], show_labels=True, colors=[[30, 90, 200]]
                ),
                static=True,
            )
        if fl.stations_limited:  # a dark disc over each station while it is empty
            rec.log(
                "arena/stations_dark",
                rr.Points2D.from_fields(colors=[STATION_DARK], draw_order=-9),
                static=True,
            )

    def _frame(self, world: World) -> None:
        """Buffer one frame; frames are sent in batches by :meth:`_flush_frames`, which
        also turns the buffered state into what rerun draws (flipped positions, heading
        arrows, colours) for the whole batch at once: per frame, that work was most of
        the logger's cost at 20 robots (docs/performance.md)."""
        b = self._frames
        k = self._k
        live = False
        if self.live is not None and not self._check_live():
            now = self._clock()
            if now >= self._live_next or self._final or world.step_index >= self.cfg.run.steps:
                live, self._live_next = True, now + 1.0 / self.LIVE_FPS  # and the last
        self._steps[k] = world.step_index
        self._times[k] = world.time
        self._pos[k] = world.pos
        self._cs[k] = world.heading_cs
        self._alive[k] = world.alive
        mode = self._color_by
        if mode == "lineage":
            self._lineage[k] = lineage_colors(world.genome_kind.lineage(world.gene_founder))
        else:
            self._value[k] = world.battery if mode == "battery" else world.performance
        self._k = k + 1
        if self._objects:
            sc = world.scene
            cyl = sc.object_kind == 0
            b["cylinders"].append(_flip(world.obj_pos[cyl]))
            segs = sc.dyn_seg.reshape(-1, 4, 4)
            b["boxes"].append([_flip(np.vstack([sg[:, 0:2], sg[:1, 0:2]])) for sg in segs])
        if self._tn:  # (sender, receiver) rows, drawn at this frame's positions
            b["transfers"].append(self._tbuf[: self._tn].copy())
            self._tn = 0
        else:
            b["transfers"].append(_NO_PAIRS)
        fl = world.floor
        if fl.n_stations:
            key = world.station_load.tobytes()
            if fl.stations_limited:
                key += world.station_reserve.tobytes()
            if key != self._station_key:
                self._station_key = key
                self._station_marks = self._station_labels(world)
            labels, dark = self._station_marks
            b["stations"].append(labels)
            if dark is not None:
                b["station_dark"].append(dark)
        if self.live is not None:  # each kept frame at once, with the transfers since the last
            self._live_carry.append(b["transfers"][k])
            if live:
                carry, self._live_carry = self._live_carry, []
                pairs = carry[0] if len(carry) == 1 else np.concatenate(carry)
                self._send_frames(self._to_live, np.array([k]), [pairs])
        out = self._out if live or self.live is None else self._to_file
        if self._rays:
            out.set_time("step", sequence=world.step_index)
            self._log_rays(world, out)
        if self._drawers:
            self._log_processes(world, out)
        self.frames += 1
        if self._k >= self.batch:
            self._flush_frames()

    def _station_labels(self, world: World) -> tuple[list[str], Any]:
        """Each station's label (robots charging / capacity, and what a station that runs
        empty still holds) and, for such stations, the dark discs over the empty ones.
        :meth:`_frame` keeps them while the loads do not change: formatting them was a
        quarter of a frame's cost at 20 robots."""
        fl = world.floor
        load = zip(world.station_load, fl.station_capacity, strict=True)
        labels = [f"{int(k)}/{c}" for k, c in load]
        if not fl.stations_limited:
            return labels, None
        left = world.station_reserve / fl.station_full
        labels = [
            f"{t} dark" if x <= 0 else f"{t} {100 * x:.0f}%"
            for t, x in zip(labels, left, strict=True)
        ]
        dark = left <= 0
        return labels, (_flip(fl.station_center[dark]), self._station_radius[dark])

    def _robot_columns(self, sel: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The buffered frames ``sel`` (a slice or indices) as rerun draws them, (k n, ...)
        each: positions (y flipped), heading arrows and colours (grey for a robot that is
        not alive)."""
        pos = (self._pos[sel] * FLIP_Y).astype(np.float32).reshape(-1, 2)
        r = self.cfg.robot.radius
        heading = (self._cs[sel] * (r, -r)).astype(np.float32).reshape(-1, 2)
        mode = self._color_by
        if mode == "lineage":
            color = self._lineage[sel].reshape(-1, 4).copy()
        else:
            value = self._value[sel].reshape(-1)
            color = colormap(value / self.cfg.energy.capacity if mode == "battery" else value)
        color[~self._alive[sel].reshape(-1)] = GREY
        return pos, heading, color

    def _flush_frames(self) -> None:
        """Send the buffered frames to the file (a live viewer got its own at once)."""
        b = self._frames
        k = self._k
        if not k:
            return
        if self.live is not None:
            self._check_live()
        sent = 0
        while self.path is not None and self.file_error is None and sent < k:
            fit = self._room_for(k - sent)
            if not fit:
                self._stop_file()
                break
            part = slice(sent, sent + fit)
            self._send_frames(self._to_file, part, b["transfers"][part])
            self._file_last = int(self._steps[sent + fit - 1])
            sent += fit
            if sent < k:  # near the end of the room: the next part is measured on the
                self._room_error = None  # file as it is, in smaller and smaller parts
                self._flush_file()
        for v in b.values():
            v.clear()
        self._k = 0

    def _send_frames(self, out: _Tee, sel: Any, transfers: list[np.ndarray]) -> None:
        """The buffered frames ``sel`` (a slice or indices), each with its ``transfers``
        ((sender, receiver) pairs), as columns to the streams of ``out``."""
        b = self._frames
        steps, times = self._steps[sel], self._times[sel]
        k = len(steps)
        nanos = np.rint(times * 1e9).astype(np.int64)  # rerun's round(1e9 * t)
        idx = [
            rr.TimeColumn("step", sequence=steps.copy()),
            rr.TimeColumn("sim_time", duration=nanos.astype("timedelta64[ns]")),
        ]
        frames = range(len(b["transfers"]))[sel] if isinstance(sel, slice) else sel.tolist()

        def send(path: str, columns: Any) -> None:
            out.send_columns(path, indexes=idx, columns=columns)

        n = self._pos.shape[1]
        each = np.full(k, n)
        pos, heading, color = self._robot_columns(sel)
        send(
            "arena/robots",
            [
                *rr.Points2D.columns(positions=pos, colors=color).partition(each),
                *rr.Arrows2D.columns(origins=pos, vectors=heading).partition(each),
            ],
        )
        if b["cylinders"] and len(b["cylinders"][0]):
            m = len(b["cylinders"][0])
            send(
                "arena/objects/cylinders",
                rr.Points2D.columns(
                    positions=np.concatenate([b["cylinders"][j] for j in frames])
                ).partition(np.full(k, m)),
            )
        if b["boxes"] and b["boxes"][0]:
            m = len(b["boxes"][0])
            send(
                "arena/objects/boxes",
                rr.LineStrips2D.columns(
                    strips=[s for j in frames for s in b["boxes"][j]]
                ).partition(np.full(k, m)),
            )
        if self._draw_transfers:
            counts = np.array([len(q) for q in transfers])
            at = pos.reshape(k, n, 2)[np.repeat(np.arange(k), counts)]
            pairs = np.concatenate(transfers)
            rows = np.arange(len(pairs))
            origins = at[rows, pairs[:, 0]]
            vectors = at[rows, pairs[:, 1]] - origins
            send(
                "arena/transfers",
                rr.Arrows2D.columns(origins=origins, vectors=vectors).partition(counts),
            )
        if b["stations"]:
            m = len(b["stations"][0])
            send(
                "arena/stations",
                rr.Points2D.columns(labels=[x for j in frames for x in b["stations"][j]]).partition(
                    np.full(k, m)
                ),
            )
        if b["station_dark"]:
            centres, radii, counts = _stack_pairs([b["station_dark"][j] for j in frames])
            send(
                "arena/stations_dark",
                rr.Points2D.columns(positions=centres, radii=radii).partition(counts),
            )

    def _buffers(self, n: int) -> None:
        """Room for a batch of frames of the robots' state, written in place by
        :meth:`_frame` (what rerun is given is computed from them at each send, so they
        are reused)."""
        m = self.batch
        self._k = 0
        self._steps = np.empty(m, np.int64)
        self._times = np.empty(m)
        self._pos = np.empty((m, n, 2))
        self._cs = np.empty((m, n, 2))
        self._alive = np.empty((m, n), bool)
        self._value = np.empty((m, n))
        self._lineage = np.empty((m, n, 4) if self.cfg.viz.color_by == "lineage" else 0, np.uint8)

    def _log_processes(self, world: World, out: _Tee) -> None:
        """What the scenario's processes draw (items on the floor), on logged frames."""
        out.set_time("step", sequence=world.step_index)
        out.set_time("sim_time", duration=world.time)
        for draw in self._drawers:
            for name, (xy, radius, rgb) in draw().items():
                out.log(
                    f"arena/{name}",
                    rr.Points2D(_flip(xy), radii=[radius], colors=rgb, draw_order=8),
                )

    def _log_rays(self, world: World, out: _Tee) -> None:
        s = world.sensors
        ids = [i for i in self.cfg.viz.rays_of if i < world.n]
        if not ids or s.n_ir == 0:
            return
        r = world.cfg.robot.radius
        strips = []
        for i in ids:  # a handful of chosen robots, on logged frames only
            h = world.heading[i]
            for k in range(s.n_ir):
                m = h + s.ir_mount[k]
                o = world.pos[i] + r * np.array([math.cos(m), math.sin(m)])
                for j, rel in enumerate(s.ray_rel[k]):
                    d = s.ir_dist[i, k, j] if s.ir_dist.shape[2] > j else s.ir_range
                    e = o + d * np.array([math.cos(m + rel), math.sin(m + rel)])
                    strips.append(_flip(np.vstack([o, e])))
        out.log("arena/rays", rr.LineStrips2D(strips, colors=[[255, 120, 0]], radii=[0.0005]))

    def _collect_series(self, world: World) -> None:
        sent, accepted = self._counted
        self._counted = (world.total_sent, world.total_accepted)
        row = population_metrics(world, world.total_sent - sent, 0, world.total_accepted - accepted)
        # genes as a rate, so a short interval (a run's end, a resume's first) is no dip
        span = max(1, world.step_index - self._series_from)
        self._series_from = world.step_index
        self._series_steps.append(world.step_index)
        for path, key in SERIES.items():
            v = float(row[key])
            self._series[path].append(v / span if path.startswith("genes/") else v)
        if len(self._series_steps) >= self.series_batch:
            self._flush_series()

    def _flush_series(self) -> None:
        if not self._series_steps:
            return
        steps = rr.TimeColumn("step", sequence=self._series_steps)
        for path, values in self._series.items():
            self._out.send_columns(
                f"metrics/{path}", indexes=[steps], columns=rr.Scalars.columns(scalars=values)
            )
            values.clear()
        self._series_steps = []


# label text takes its entity's colour: these mid-tone ones (relative luminance about
# 0.2) read on the dark theme's near-black and on the light theme's near-white (contrast
# about 4:1 or better on both), where the pale zone colours vanished on white
LABEL_COLORS = {
    "light": (175, 110, 0),
    "powered floor": (150, 120, 0),
    "charging station": (30, 110, 220),
}


def floor_image(world: World, pixels: int = 320) -> tuple[np.ndarray, tuple[float, float], float]:
    """The floor as the robots' ground sensors read it, as an RGBA image over the arena's
    bounding box: ``(image, (x0, y1), cell)``, row 0 at the top edge ``y1``, ``cell``
    metres a pixel. Greys are drawn dim (0 -> 18, 1 -> 80 of 255) so that robots and labels
    stay readable on both viewer themes; a powered floor is tinted yellow, a charging
    station blue; outside the walls is transparent. A powered floor that covers the whole
    arena is otherwise invisible: its outline is the walls'."""
    b = np.asarray(world.arena.boundary, dtype=float)
    (x0, y0), (x1, y1) = b.min(axis=0), b.max(axis=0)
    cell = max(x1 - x0, y1 - y0) / pixels
    w, h = (max(1, math.ceil(d / cell - 1e-9)) for d in (x1 - x0, y1 - y0))
    xs = x0 + (np.arange(w) + 0.5) * cell
    ys = y1 - (np.arange(h) + 0.5) * cell
    pts = np.ascontiguousarray(np.stack(np.meshgrid(xs, ys), axis=-1).reshape(-1, 2))
    n = len(pts)
    grey, powered, station = np.zeros(n), np.zeros(n, dtype=bool), np.zeros(n, dtype=np.int64)
    world.floor.under(pts, grey, powered, station)
    v = 18.0 + 62.0 * grey
    rgb = np.stack([v, v, v], axis=1)
    rgb[powered] += (34.0, 26.0, 0.0)
    rgb[station >= 0] += (0.0, 14.0, 48.0)
    alpha = np.where(Polygon(tuple(map(tuple, b))).contains(pts), 255.0, 0.0)
    img = np.column_stack([np.clip(rgb, 0, 255), alpha]).reshape(h, w, 4)
    return img.astype(np.uint8), (float(x0), float(y1)), float(cell)


def _label(rec: Any, path: str, x: float, y: float, text: str, color: tuple[int, ...]) -> None:
    rec.log(
        path,
        rr.Points2D([[x, -y]], radii=[0.0], colors=[color], labels=[text], draw_order=20),
        static=True,
    )


_NO_PAIRS = np.zeros((0, 2), np.int64)


def _stack_pairs(frames: list) -> tuple[np.ndarray, np.ndarray, list[int]]:
    """Frames of two row-aligned arrays each, stacked: both arrays and each frame's rows."""
    a = np.concatenate([f[0] for f in frames])
    b = np.concatenate([f[1] for f in frames])
    return a, b, [len(f[0]) for f in frames]


def _zone_label_at(shape: Any) -> tuple[float, float]:
    """Where a zone's label goes: just below a circle (a charging station's occupancy
    label, ``arena/stations``, sits just above it, and robots park inside), a
    rectangle's bottom edge (a powered floor often spans the arena, with a lamp at its
    centre), a polygon's vertex mean."""
    if isinstance(shape, Circle):
        return shape.cx, shape.cy - shape.r - 0.03
    if isinstance(shape, Rect):
        return (shape.x0 + shape.x1) / 2, shape.y0
    p = np.asarray(shape.polygon())
    return float(p[:, 0].mean()), float(p[:, 1].mean())


class _Tee:
    """``log``/``send_columns``/``set_time`` on the streams ``streams()`` names when
    called (every stream of a logger, its file, its live sink): a lost live sink leaves
    the logger's list, so calls stop reaching it."""

    def __init__(self, streams: Callable[[], list[rr.RecordingStream]]) -> None:
        self._streams = streams

    def log(self, *args: Any, **kwargs: Any) -> None:
        for r in self._streams():
            r.log(*args, **kwargs)

    def send_columns(self, *args: Any, **kwargs: Any) -> None:
        for r in self._streams():
            r.send_columns(*args, **kwargs)

    def set_time(self, *args: Any, **kwargs: Any) -> None:
        for r in self._streams():
            r.set_time(*args, **kwargs)


def recording_write_error(path: Path, exc: BaseException | str, waited: float) -> OSError:
    """The OSError behind a failed flush of rerun's file writer, named after the file.

    rerun writes the file from a thread of its own, which stops at the first failed
    write and tells the flush only "File-writer thread shut down prematurely" (or
    nothing, so that the flush times out). Appending one byte to the file (then cutting
    it back) meets the same limit again and gives the operating system's own error,
    ``[Errno 27] File too large`` or ``[Errno 28] No space left on device``; if that
    byte fits, a file-size limit or a disk within 1 MB of the file's end is named
    instead, then a flush that timed out, and otherwise rerun's own words.
    """
    try:
        fd = os.open(path, os.O_WRONLY | os.O_NONBLOCK)
        try:
            if not stat.S_ISREG(os.fstat(fd).st_mode):  # a pipe, a device: nothing to probe
                raise ValueError
            size = os.fstat(fd).st_size
            os.pwrite(fd, b"\0", size)
            os.ftruncate(fd, size)
        finally:
            os.close(fd)
        limit, free = _limit_and_free(path)
        if size + (1 << 20) > limit:
            return OSError(errno.EFBIG, os.strerror(errno.EFBIG), str(path))
        if free < (1 << 20):
            return OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(path))
    except OSError as err:
        return OSError(err.errno, err.strerror, str(path))
    except ValueError:
        pass
    if _timed_out(exc):
        why = f"rerun's writer did not finish within {waited:.0f} s"
        return OSError(errno.ETIMEDOUT, why, str(path))
    return OSError(errno.EIO, f"rerun could not write the recording ({exc})", str(path))


def _limit_and_free(path: Path) -> tuple[float, int]:
    """The process's file-size limit (``inf``: none) and the bytes free for ``path``."""
    limit = resource.getrlimit(resource.RLIMIT_FSIZE)[0]
    disk = os.statvfs(path.parent)
    return (math.inf if limit == resource.RLIM_INFINITY else limit), disk.f_bavail * disk.f_frsize


def _timed_out(exc: BaseException | str) -> bool:
    return "timed out" in str(exc).lower()


def _has_footer(path: Path) -> bool:
    """Whether the file ends with rerun's RRD footer (``RRF2FOOT`` and a version)."""
    try:
        with path.open("rb") as f:
            f.seek(max(0, path.stat().st_size - 12))
            return f.read(12)[:8] == b"RRF2FOOT"
    except OSError:
        return False


def _warn(msg: str) -> None:
    print(f"warning: {msg}", file=sys.stderr, flush=True)


FLIP_Y = np.array([1.0, -1.0])  # rerun's 2D view is y-down
STATION_DARK = np.array([10, 10, 20, 190], dtype=np.uint8)  # over a station that is empty


def _flip(xy: np.ndarray) -> np.ndarray:
    out = np.array(xy, dtype=np.float32)
    out[..., 1] *= -1
    return out


WEB = "the web viewer server"


def spawn_viewer(timeout: float = 60.0, headless: bool = False) -> RerunProcess:
    """Start the native viewer on 127.0.0.1 (a free port) and wait until it draws
    (``headless``: with no window, as the tests run it).

    Raises:
        ViewerUnavailable: no display, no Vulkan/OpenGL driver, or it did not start.
    """
    port = free_port()
    extra = ["--headless", "--renderer", "vulkan"] if headless else []
    return start(
        [
            *extra,
            "--bind",
            HOST,
            "--port",
            str(port),
            "--expect-data-soon",
            "--hide-welcome-screen",
        ],
        "the viewer",
        port,
        ready=viewer_ready(f"rerun+http://{HOST}:{port}/proxy"),
        timeout=timeout,
        option="--viewer",
    )


def serve_web(
    grpc_port: int = 9876,
    web_port: int = 9090,
    quiet: bool = False,
    wait: float = 30.0,
    files: list[str] | None = None,
) -> tuple[RerunProcess, str]:
    """Start ``rerun --serve-web`` bound to 127.0.0.1 and wait until it listens.

    rerun's Python serve functions bind 0.0.0.0 with no host argument, so the rerun
    binary is used instead. A port already in use (a stale server, another program) is
    never shared: a free port is taken instead and said on stderr. Prints the viewer URL
    unless ``quiet``. Returns the process and the URL.

    Raises:
        ViewerUnavailable: the server could not start.
    """
    ports = []
    for want, name in ((grpc_port, "gRPC"), (web_port, "web page")):
        got = want if want and want not in ports and port_free(want) else free_port()
        if want and got != want:
            _warn(f"port {want} for the {name} is in use; using port {got} instead")
        ports.append(got)
    grpc, web = ports

    def web_up(p: RerunProcess) -> bool:
        with socket.socket() as s:
            return s.connect_ex((HOST, web)) == 0

    proc = start(
        [
            "--serve-web",
            "--bind",
            HOST,
            "--port",
            str(grpc),
            "--web-viewer-port",
            str(web),
            *(files or []),
        ],
        WEB,
        grpc,
        ready=web_up,
        timeout=wait,
        option="--serve",
    )
    url = f"http://{HOST}:{web}/?url=rerun%2Bhttp%3A%2F%2F{HOST}%3A{grpc}%2Fproxy"
    if not quiet:
        print(f"web viewer: {url}", flush=True)
    return proc, url

"""The rerun observer: logs a world's arena, robots, gene transfers and time series.

:class:`RerunLogger` reads the world's arrays after a step and turns them into rerun
calls; the world never knows it exists. All per-frame work (building arrays, colours)
happens only on the frames it logs, every ``viz.every`` steps; time series are
collected per recording interval and sent in batches with ``send_columns``.

Entity layout (rerun's 2D view is y-down, so every y is flipped):

``arena/walls``, ``arena/obstacles``, ``arena/zones``, ``arena/lights`` (static),
``arena/robots`` (disks), ``arena/headings`` (arrows), ``arena/objects``,
``arena/transfers`` (arrows from sender to receiver of the genes accepted since the last
frame), ``arena/stations``
(occupancy labels), ``arena/rays`` (IR rays of ``viz.rays_of``),
``metrics/performance/{mean,min,max}``, ``metrics/battery``, ``metrics/active``,
``metrics/genes/{sent,accepted}``, ``metrics/diversity``.
"""

from __future__ import annotations

import contextlib
import math
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from embodied.arena import Box, ChargingStation, Circle, Cylinder, Polygon, PoweredFloor, Rect, Wall
from embodied.metrics import population_metrics
from embodied.world import World

__all__ = ["SERIES", "RerunLogger", "blueprint", "colormap"]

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
    return _RAMP[np.fmin(np.fmax(x, 0.0), len(_RAMP) - 1).astype(np.intp)]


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


def blueprint(bounds: tuple[float, float, float, float] | None = None) -> rrb.Blueprint:
    """Arena view on the left (framing the arena's bounds), time series on the right."""
    arena_view = rrb.Spatial2DView(origin="arena", name="arena")
    if bounds is not None:
        x0, y0, x1, y1 = bounds
        pad = 0.04 * max(x1 - x0, y1 - y0)
        arena_view = rrb.Spatial2DView(
            origin="arena",
            name="arena",
            visual_bounds=rrb.VisualBounds2D(
                x_range=[x0 - pad, x1 + pad], y_range=[-y1 - pad, -y0 + pad]
            ),
        )
    return rrb.Blueprint(
        rrb.Horizontal(
            arena_view,
            rrb.Vertical(
                rrb.TimeSeriesView(origin="metrics/performance", name="performance"),
                rrb.TimeSeriesView(origin="metrics/genes", name="genes per interval"),
                rrb.TimeSeriesView(
                    origin="metrics",
                    contents=["metrics/active", "metrics/battery", "metrics/diversity"],
                    name="population",
                ),
            ),
            column_shares=[3, 2],
        ),
        collapse_panels=True,
    )


class RerunLogger:
    """Observer that logs a world to rerun.

    Args:
        world: the world to watch.
        scenario: application name shown in the viewer.
        path: recording file to write, or None.
        spawn: spawn the native viewer and stream to it.
        serve: serve the web viewer on 127.0.0.1 (through the ``rerun`` command).
        recording_id: rerun recording id (a resumed run reuses its run's id).
        every: frame cadence (default ``viz.every``).
    """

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
    ) -> None:
        self.cfg = world.cfg
        self.every = every or world.cfg.viz.every
        self.record_every = world.cfg.record.every
        self.path = Path(path) if path is not None else None
        self.rec = rr.RecordingStream(f"embodied-{scenario}", recording_id=recording_id)
        sinks: list[Any] = []
        self._server: subprocess.Popen[bytes] | None = None
        if self.path is not None:
            sinks.append(rr.FileSink(str(self.path)))
        if serve:
            self._server = serve_web(serve_port, web_port, quiet=quiet)
            sinks.append(rr.GrpcSink(f"rerun+http://127.0.0.1:{serve_port}/proxy"))
        if spawn:
            rr.spawn(connect=False, executable_path=_rerun_executable())
            sinks.append(rr.GrpcSink())
        if not sinks:
            raise ValueError("RerunLogger needs a path, spawn or serve")
        self.rec.set_sinks(*sinks)
        self.rec.send_blueprint(blueprint(world.arena.bounds))
        self._series: dict[str, list[float]] = {k: [] for k in SERIES}
        self._series_steps: list[int] = []
        self._sent = self._accepted = 0
        self._transfers: list[np.ndarray] = []
        self._frames: dict[str, list[Any]] = {
            k: []
            for k in (
                "step",
                "time",
                "pos",
                "color",
                "heading",
                "cylinders",
                "boxes",
                "transfers",
                "stations",
            )
        }
        self.batch = 10 if (spawn or serve) else 100
        self._closed = False
        self.frames = 0

    # ------------------------------------------------------------------ observer

    def on_start(self, world: World) -> None:
        self._log_static(world)
        self._log_constant_parts(world)
        self._frame(world)

    def on_step(self, world: World) -> None:
        self._sent += world.step_sent
        self._accepted += world.step_accepted
        if self.cfg.viz.transfers and world.receptions.n and world.step_accepted:
            ints, _ = world.receptions.rows()
            # every logged row is accepted unless the run records every hearing
            acc = ints if len(ints) == world.step_accepted else ints[ints[:, 4] == 1]
            if len(acc):
                self._transfers.append(acc[:, 1:3].copy())
        t = world.step_index
        if t % self.record_every == 0:
            self._collect_series(world)
        if t % self.every == 0:
            self._frame(world)

    def on_end(self, world: World) -> None:
        if world.step_index % self.every:
            self._frame(world)
        if world.step_index % self.record_every:
            self._collect_series(world)
        self.close()

    def close(self) -> None:
        """Send what is buffered and close the recording (and the web server, if any)."""
        if self._closed:
            return
        self._closed = True
        self._flush_frames()
        self._flush_series()
        self.rec.flush()
        if self._server is None:
            self.rec.disconnect()

    def serve_until_interrupted(self) -> None:
        """Keep the web viewer up after the run until Ctrl-C, then stop it."""
        if self._server is None:
            return
        print("the web viewer stays up; press Ctrl-C to stop it", flush=True)
        with contextlib.suppress(KeyboardInterrupt):
            self._server.wait()
        self.stop_server()

    def stop_server(self) -> None:
        if self._server is not None and self._server.poll() is None:
            self.rec.disconnect()
            self._server.terminate()
            try:
                self._server.wait(timeout=10)
            except subprocess.TimeoutExpired:
                self._server.kill()
        self._server = None

    # ------------------------------------------------------------------ logging

    def _log_static(self, world: World) -> None:
        rec, a = self.rec, world.arena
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
            shape = z.shape
            path = f"arena/zones/{k}"
            if isinstance(shape, Circle):
                rec.log(
                    path,
                    rr.Points2D(
                        _flip(np.array([[shape.cx, shape.cy]])),
                        radii=[shape.r],
                        colors=[color],
                        labels=[kind],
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
                            labels=[kind],
                            draw_order=-10,
                        ),
                        static=True,
                    )
                else:
                    rec.log(
                        path,
                        rr.LineStrips2D(
                            [_flip(np.vstack([poly, poly[:1]]))], colors=[color], labels=[kind]
                        ),
                        static=True,
                    )
        if a.lights:
            pts = np.array([li.position for li in a.lights])
            rec.log(
                "arena/lights",
                rr.Points2D(
                    _flip(pts), radii=[0.02], colors=[[255, 200, 0]], labels=["light"] * len(pts)
                ),
                static=True,
            )

    def _colors(self, world: World) -> np.ndarray:
        mode = self.cfg.viz.color_by
        if mode == "battery":
            c = colormap(world.battery / world.cfg.energy.capacity)
        elif mode == "lineage":
            c = lineage_colors(world.gene_founder)
        else:
            c = colormap(world.performance)
        c[~world.alive] = GREY
        return c

    def _log_constant_parts(self, world: World) -> None:
        """Components that never change are logged once, statically."""
        rec, r, n = self.rec, world.cfg.robot.radius, world.n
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
        rec.log(
            "arena/headings",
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
            rec.log(
                "arena/stations",
                rr.Points2D.from_fields(
                    positions=_flip(fl.station_center),
                    radii=[0.005],
                    show_labels=True,
                    colors=[[30, 90, 200]],
                ),
                static=True,
            )

    def _frame(self, world: World) -> None:
        """Buffer one frame; frames are sent in batches by :meth:`_flush_frames`."""
        b = self._frames
        b["step"].append(world.step_index)
        b["time"].append(world.time)
        pos = _flip(world.pos)
        b["pos"].append(pos)
        b["color"].append(self._colors(world))
        r = world.cfg.robot.radius
        b["heading"].append((world.heading_cs * (r, -r)).astype(np.float32))
        if len(world.obj_pos):
            sc = world.scene
            cyl = sc.object_kind == 0
            b["cylinders"].append(_flip(world.obj_pos[cyl]))
            segs = sc.dyn_seg.reshape(-1, 4, 4)
            b["boxes"].append([_flip(np.vstack([sg[:, 0:2], sg[:1, 0:2]])) for sg in segs])
        if self._transfers:
            pairs = np.concatenate(self._transfers)
            self._transfers.clear()
            origin = _flip(world.pos[pairs[:, 0]])
            b["transfers"].append((origin, _flip(world.pos[pairs[:, 1]]) - origin))
        else:
            b["transfers"].append((np.zeros((0, 2), np.float32), np.zeros((0, 2), np.float32)))
        fl = world.floor
        if fl.n_stations:
            b["stations"].append(
                [
                    f"{int(k)}/{c}"
                    for k, c in zip(world.station_load, fl.station_capacity, strict=True)
                ]
            )
        if self.cfg.viz.rays_of:
            self.rec.set_time("step", sequence=world.step_index)
            self._log_rays(world)
        self.frames += 1
        if len(b["step"]) >= self.batch:
            self._flush_frames()

    def _flush_frames(self) -> None:
        b = self._frames
        k = len(b["step"])
        if not k:
            return
        idx = [
            rr.TimeColumn("step", sequence=b["step"]),
            rr.TimeColumn("sim_time", duration=b["time"]),
        ]
        send = self.rec.send_columns
        n = len(b["pos"][0])
        send(
            "arena/robots",
            indexes=idx,
            columns=rr.Points2D.columns(
                positions=np.concatenate(b["pos"]), colors=np.concatenate(b["color"])
            ).partition([n] * k),
        )
        send(
            "arena/headings",
            indexes=idx,
            columns=rr.Arrows2D.columns(
                origins=np.concatenate(b["pos"]), vectors=np.concatenate(b["heading"])
            ).partition([n] * k),
        )
        if b["cylinders"] and len(b["cylinders"][0]):
            m = len(b["cylinders"][0])
            send(
                "arena/objects/cylinders",
                indexes=idx,
                columns=rr.Points2D.columns(positions=np.concatenate(b["cylinders"])).partition(
                    [m] * k
                ),
            )
        if b["boxes"] and b["boxes"][0]:
            m = len(b["boxes"][0])
            send(
                "arena/objects/boxes",
                indexes=idx,
                columns=rr.LineStrips2D.columns(
                    strips=[s for f in b["boxes"] for s in f]
                ).partition([m] * k),
            )
        if self.cfg.viz.transfers:
            send(
                "arena/transfers",
                indexes=idx,
                columns=rr.Arrows2D.columns(
                    origins=np.concatenate([f[0] for f in b["transfers"]]),
                    vectors=np.concatenate([f[1] for f in b["transfers"]]),
                ).partition([len(f[0]) for f in b["transfers"]]),
            )
        if b["stations"]:
            m = len(b["stations"][0])
            send(
                "arena/stations",
                indexes=idx,
                columns=rr.Points2D.columns(labels=[x for f in b["stations"] for x in f]).partition(
                    [m] * k
                ),
            )
        for v in b.values():
            v.clear()

    def _log_rays(self, world: World) -> None:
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
        self.rec.log("arena/rays", rr.LineStrips2D(strips, colors=[[255, 120, 0]], radii=[0.0005]))

    def _collect_series(self, world: World) -> None:
        row = population_metrics(world, self._sent, 0, self._accepted)
        self._sent = self._accepted = 0
        self._series_steps.append(world.step_index)
        for path, key in SERIES.items():
            self._series[path].append(float(row[key]))
        if len(self._series_steps) >= 20:
            self._flush_series()

    def _flush_series(self) -> None:
        if not self._series_steps:
            return
        steps = rr.TimeColumn("step", sequence=self._series_steps)
        for path, values in self._series.items():
            self.rec.send_columns(
                f"metrics/{path}", indexes=[steps], columns=rr.Scalars.columns(scalars=values)
            )
            values.clear()
        self._series_steps = []


def _flip(xy: np.ndarray) -> np.ndarray:
    out = np.array(xy, dtype=np.float32)
    out[..., 1] *= -1
    return out


def _rerun_executable() -> str | None:
    exe = Path(sys.executable).with_name("rerun")
    return str(exe) if exe.exists() else None


def serve_web(
    grpc_port: int = 9876, web_port: int = 9090, quiet: bool = False, wait: float = 10.0
) -> subprocess.Popen[bytes]:
    """Start ``rerun --serve-web`` bound to 127.0.0.1 and wait until it listens.

    rerun's Python serve functions bind 0.0.0.0 with no host argument, so the ``rerun``
    command is used instead. Prints the viewer URL unless ``quiet``.
    """
    import socket

    exe = _rerun_executable() or "rerun"
    proc = subprocess.Popen(
        [
            exe,
            "--serve-web",
            "--bind",
            "127.0.0.1",
            "--port",
            str(grpc_port),
            "--web-viewer-port",
            str(web_port),
        ],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    deadline = time.monotonic() + wait
    while time.monotonic() < deadline:
        with socket.socket() as s:
            if s.connect_ex(("127.0.0.1", grpc_port)) == 0:
                break
        if proc.poll() is not None:
            raise RuntimeError(f"rerun --serve-web exited with {proc.returncode}")
        time.sleep(0.1)
    if not quiet:
        url = (
            f"http://127.0.0.1:{web_port}/?url=rerun%2Bhttp%3A%2F%2F127.0.0.1%3A{grpc_port}%2Fproxy"
        )
        print(f"web viewer: {url}", flush=True)
    return proc

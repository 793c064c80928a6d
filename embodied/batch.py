"""Batched replicates: K small worlds of one scenario stepped as one system.

A 20-robot step spends most of its time on what every step costs whatever the robot
count: the compiled calls' dispatch, pymunk's call, Python glue (docs/performance.md).
:func:`run_batch` pays it once for K replicates: it builds one :class:`~embodied.world.World`
whose arena holds K copies of the scenario's arena ("rooms") side by side, far enough
apart that no IR ray, contact or message crosses from one to another, and whose arrays
hold the K replicates' robots in order (replicate k is robots ``k n .. (k+1) n - 1``).
Each room's outer walls become static walls of the shared arena; each light lights only
its own room and line of sight is tested against the room's own walls
(:meth:`~embodied.raycast.Scene.set_rooms`), so those stay the cost of one room. Each
replicate writes its own run folder (``config.json``, ``metrics.csv``,
``receptions.csv``, ``genomes.npy``, ``summary.json``) through a :class:`Replicate`
view that shows the recorder and the scenario's evaluator that replicate alone, in its
room's own coordinates and with robot ids from 0.

What a batched replicate shares with its unbatched run, and what it does not:

* Its start is the unbatched run's bit for bit: placement, initial genomes and the fixed
  per-robot sensor gains and offsets come from the replicate's own seed (the same draws
  an unbatched run with that seed makes), shifted into its room.
* The per-step draws (sensor and motor noise, exchange, mutation, stations) come from
  one set of streams seeded from all the batch's seeds (:func:`batch_seed`), and the
  physics runs in one space whose coordinates are offset per room. So a batched
  replicate is **not** its unbatched run bit for bit, and its trajectory depends on the
  batch it ran in (which seeds, which K): a batch is deterministic for its seeds and K,
  and its replicates are statistically what unbatched replicates are (measured in
  docs/performance.md, "Batched replicates"). Nothing physical crosses between rooms
  (tested: no reception pairs two rooms, a robot's readings do not change when another
  room's robots move).
* A batch is not resumable: it writes no checkpoint, and an interrupted or failed batch
  is run again from its start (``embodied sweep`` does that when it continues a sweep).

Every protocol batches (PGTA, mEDEA, odNEAT, none): they act per robot, and mEDEA's global
generation clock is the step count, the same in every room as in a lone run (with
``exchange.medea.stagger`` the initial ages are drawn from the batch's streams).
Scenarios whose environment changes through :class:`~embodied.world.Process` objects
(items that regrow) cannot batch: their processes draw and place in one arena.
"""

from __future__ import annotations

import contextlib
import dataclasses
import math
import time
from collections.abc import Sequence
from pathlib import Path
from types import SimpleNamespace
from typing import Any

import numpy as np

from embodied.arena import (
    Arena,
    Box,
    ChargingStation,
    Circle,
    Cylinder,
    Light,
    MovableBox,
    MovableCylinder,
    Patch,
    Polygon,
    PoweredFloor,
    Rect,
    Wall,
    boundary_ccw,
)
from embodied.config import Config, ConfigError, build_config
from embodied.geometry import is_convex
from embodied.jit import kernel
from embodied.record import Recorder, RunFolder
from embodied.scenario import Scenario
from embodied.world import NumericalError, World

__all__ = ["BatchResult", "Replicate", "batch_seed", "build_batch", "check_batchable", "run_batch"]


def batch_seed(seeds: Sequence[int]) -> int:
    """Seed of a batch's per-step streams, from every replicate's seed in order (63 bits)."""
    ss = np.random.SeedSequence([int(s) for s in seeds] + [len(seeds), 0xBA7C4])
    return int(ss.generate_state(1, np.uint64)[0] >> np.uint64(1))


def check_batchable(scenario: Scenario, cfgs: Sequence[Config]) -> None:
    """Refuse, before any work, what cannot run as one batch.

    Raises:
        ConfigError: no configurations, configurations with environment processes, or
            configurations that differ in more than ``run.seed``.
    """
    if not cfgs:
        raise ConfigError("--batch", 0, "an integer >= 1")
    # a scenario whose processes are optional (survival's food, box pushing's reappearing
    # boxes) batches when the configuration has none (they differ only in run.seed)
    if scenario.processes is not None and scenario.processes(cfgs[0]):
        raise ConfigError(
            "--batch",
            len(cfgs),
            f"1 for scenario {scenario.name} (its environment processes cannot batch; "
            "scenarios without processes can)",
        )
    first = _without_seed(cfgs[0])
    for cfg in cfgs[1:]:
        if _without_seed(cfg) != first:
            raise ConfigError(
                "--batch", len(cfgs), "replicates whose configurations differ only in run.seed"
            )


def _without_seed(cfg: Config) -> dict[str, Any]:
    d = cfg.to_dict()
    d.get("run", {}).pop("seed", None)
    return d


# ------------------------------------------------------------------------ geometry


def _pt(p: Any, dx: float, dy: float) -> tuple[float, float]:
    return (float(p[0]) + dx, float(p[1]) + dy)


def _shifted(x: Any, dx: float, dy: float) -> Any:
    """An arena element (shape, obstacle, object, light, zone) moved by (dx, dy)."""
    if isinstance(x, Rect):
        return Rect(x.x0 + dx, x.y0 + dy, x.x1 + dx, x.y1 + dy)
    if isinstance(x, Circle):
        return Circle(x.cx + dx, x.cy + dy, x.r)
    if isinstance(x, Polygon):
        return Polygon(tuple(_pt(v, dx, dy) for v in x.vertices))
    if isinstance(x, Wall):
        return dataclasses.replace(x, a=_pt(x.a, dx, dy), b=_pt(x.b, dx, dy))
    if isinstance(x, Light):
        return dataclasses.replace(x, position=_pt(x.position, dx, dy))
    if isinstance(x, Box | Cylinder | MovableCylinder | MovableBox | ChargingStation):
        return dataclasses.replace(x, center=_pt(x.center, dx, dy))
    if isinstance(x, PoweredFloor | Patch):
        return dataclasses.replace(x, shape=_shifted(x.shape, dx, dy))
    raise TypeError(f"cannot move a {type(x).__name__}")


def _room_walls(arena: Arena, dx: float, dy: float) -> list[Wall]:
    """The arena's outer walls as static walls (each edge's wall outside the boundary,
    as the physics builds it), moved by (dx, dy)."""
    t = arena.wall_thickness
    v = boundary_ccw(arena.boundary)
    walls = []
    for a, b in zip(v, np.roll(v, -1, axis=0), strict=True):
        d = b - a
        u = d / float(np.hypot(*d))
        out = np.array([u[1], -u[0]])
        pa = a + out * t / 2 - u * t / 2
        pb = b + out * t / 2 + u * t / 2
        walls.append(Wall(_pt(pa, dx, dy), _pt(pb, dx, dy), t))
    return walls


def separation(cfg: Config) -> float:
    """Free floor between two rooms: more than any ray, message, light or station sensor
    reaches across a wall (the walls stop rays and light; the gap stops messages without
    line of sight and the station sensor, which needs none)."""
    reach = max(cfg.exchange.range, cfg.sensors.ir.range, 0.1)
    if "station" in cfg.controller.inputs:
        reach = max(reach, cfg.sensors.station.range)
    return 2.0 * reach + 4.0 * cfg.robot.radius


def tile_arena(arena: Arena, k: int, gap: float) -> tuple[Arena, np.ndarray, np.ndarray]:
    """K copies of ``arena`` on a near-square grid of rooms in one arena.

    Returns:
        (arena, offsets (K, 2) of each room, room_occ (K, 4)): the shared arena (a
        rectangle around the rooms; each room's outer walls, obstacles, objects,
        lights and zones, room by room), each room's shift from the original
        coordinates, and each room's rows of the scene's occluders (segments a..b,
        circles c..d; see :meth:`~embodied.raycast.Scene.set_rooms`).
    """
    x0, y0, x1, y1 = arena.bounds
    t = arena.wall_thickness
    cols = math.ceil(math.sqrt(k))
    rows = math.ceil(k / cols)
    px, py = (x1 - x0) + 2 * t + gap, (y1 - y0) + 2 * t + gap
    offsets = np.array([((q % cols) * px, (q // cols) * py) for q in range(k)], dtype=np.float64)
    obstacles: list[Any] = []
    objects, lights, zones = [], [], []
    room_occ = np.zeros((k, 4), dtype=np.int64)
    # a convex room's walls never block a line inside it (as a lone arena's outer
    # walls do not occlude): its occluders then start after its walls
    convex = is_convex(boundary_ccw(arena.boundary))
    seg = circ = 0
    for q in range(k):
        dx, dy = offsets[q]
        walls = _room_walls(arena, dx, dy)
        mine = [*walls, *(_shifted(o, dx, dy) for o in arena.obstacles)]
        room_occ[q, 0], room_occ[q, 2] = seg + (4 * len(walls) if convex else 0), circ
        for o in mine:
            if isinstance(o, Cylinder):
                circ += 1
            else:
                seg += len(o.polygon())
        room_occ[q, 1], room_occ[q, 3] = seg, circ
        obstacles += mine
        objects += [_shifted(o, dx, dy) for o in arena.objects]
        lights += [_shifted(li, dx, dy) for li in arena.lights]
        zones += [_shifted(z, dx, dy) for z in arena.zones]
    m = gap / 2 + t
    outer = (
        (x0 - m, y0 - m),
        (x0 + (cols - 1) * px + (x1 - x0) + m, y0 - m),
        (x0 + (cols - 1) * px + (x1 - x0) + m, y0 + (rows - 1) * py + (y1 - y0) + m),
        (x0 - m, y0 + (rows - 1) * py + (y1 - y0) + m),
    )
    tiled = arena.with_(
        boundary=outer,
        obstacles=tuple(obstacles),
        objects=tuple(objects),
        lights=tuple(lights),
        zones=tuple(zones),
        start=None,
        meta={**arena.meta, "batch_rooms": k},
    )
    return tiled, offsets, room_occ


# ------------------------------------------------------------------------ the batch world


@dataclasses.dataclass
class Batch:
    """A batch world and what maps it to its replicates.

    Attributes:
        world: the one stepped world (K n robots).
        n: robots per replicate; ``m`` movable objects per replicate.
        cfgs: each replicate's configuration (its own seed).
        arena: one replicate's arena, in its own coordinates.
        offsets: (K, 2) shift of each room.
    """

    world: World
    n: int
    m: int
    cfgs: list[Config]
    arena: Arena
    offsets: np.ndarray
    seed: int

    def __post_init__(self) -> None:
        k = len(self.cfgs)
        self.starts = np.arange(0, k * self.n, self.n, dtype=np.intp)  # first robot of a room
        self.rooms = np.arange(k + 1)
        # per room: sent, heard, accepted this step / since its observers last saw a
        # step / in the whole run (split_step, ReplicateObservers)
        self.counts = np.zeros((k, 3), dtype=np.int64)
        self.pending = np.zeros((k, 3), dtype=np.int64)
        self.totals = np.zeros((k, 3), dtype=np.int64)
        self.held: list[tuple[np.ndarray, np.ndarray]] = []

    @property
    def k(self) -> int:
        return len(self.cfgs)


def build_batch(scenario: Scenario, cfgs: Sequence[Config]) -> Batch:
    """One world holding a replicate per configuration (see the module docstring).

    With one configuration the world is exactly that run's world (same arena, same
    streams): a batch of 1 is the unbatched run bit for bit.

    Raises:
        ConfigError: see :func:`check_batchable`.
    """
    check_batchable(scenario, cfgs)
    cfgs = list(cfgs)
    if len(cfgs) == 1:
        w = scenario.world(cfgs[0])
        return Batch(w, w.n, len(w.arena.objects), cfgs, w.arena, np.zeros((1, 2)), w.cfg.run.seed)
    k = len(cfgs)
    starts = [scenario.world(c) for c in cfgs]  # each replicate's start, from its own seed
    arena = starts[0].arena
    n, m = starts[0].n, len(arena.objects)
    tiled, offsets, room_occ = tile_arena(arena, k, separation(cfgs[0]))
    seed = batch_seed([c.run.seed for c in cfgs])
    big = build_config(
        {"robots.count": k * n, "run.seed": seed}, base=cfgs[0], task_type=scenario.task
    )
    shift = np.repeat(offsets, n, axis=0)
    world = World(
        big,
        tiled,
        reward=scenario.reward(big) if scenario.reward is not None else None,
        input_groups=scenario.inputs,
        genomes=np.concatenate([w.genome for w in starts]),
        pos=np.concatenate([w.pos for w in starts]) + shift,
        heading=np.concatenate([w.heading for w in starts]),
    )
    for name in ("ir_gain", "ir_offset", "light_gain"):
        getattr(world.sensors, name)[...] = np.concatenate(
            [getattr(w.sensors, name) for w in starts]
        )
    world.sensors._pack()
    sc = world.scene
    if len(sc.occluder_seg) != room_occ[-1, 1] or len(sc.static_circ) != room_occ[-1, 3]:
        raise AssertionError("the rooms' occluders are not the scene's")  # pragma: no cover
    world.set_rooms(
        np.arange(k + 1, dtype=np.int64) * n,
        room_occ,
        np.repeat(np.arange(k, dtype=np.int64), len(arena.lights)),
        np.arange(k + 1, dtype=np.int64) * len(arena.zones),
    )
    return Batch(world, n, m, cfgs, arena, offsets, seed)


class _Receptions:
    """One replicate's rows of the batch's reception log, robot ids local."""

    def __init__(self) -> None:
        self.ints = _EMPTY_INTS
        self.floats = _EMPTY_FLOATS

    @property
    def n(self) -> int:
        return len(self.ints)

    def rows(self) -> tuple[np.ndarray, np.ndarray]:
        return self.ints, self.floats


_EMPTY_INTS = np.zeros((0, 5), dtype=np.int64)
_EMPTY_FLOATS = np.zeros((0, 6))


class Replicate:
    """Replicate k of a batch as a world of its own, for its recorder and evaluator.

    Per-robot arrays are the batch's rows of this replicate (views, except positions
    and lineage, which are copies in the room's own coordinates and robot ids, and the
    station a robot is in or charges at, numbered within the room); per-station arrays
    (``station_load``, ``station_reserve``, ``station_dark``) are the room's; the
    message counts are this replicate's since it was last shown a step
    (:class:`ReplicateObservers`) and its receptions this step's. Anything else is the
    batch world's.
    """

    def __init__(self, batch: Batch, k: int) -> None:
        self._world = batch.world
        self._batch = batch
        self._k = k
        self._rows = slice(k * batch.n, (k + 1) * batch.n)
        self._obj = slice(k * batch.m, (k + 1) * batch.m)
        self._shift = batch.offsets[k]
        self._base = k * batch.n
        per = batch.world.floor.n_stations // len(batch.cfgs)  # zones are tiled room by room
        self._stations = slice(k * per, (k + 1) * per)
        self._station_base = k * per
        self.n = batch.n
        self.cfg = batch.cfgs[k]
        #: this replicate's own cache of shared measures (see ``World.observer_cache``):
        #: read through to the batch world, every replicate's row would carry the first's
        self.observer_cache: dict[str, Any] | None = None
        self.arena = batch.arena
        self.receptions = _Receptions()
        self.sensors = SimpleNamespace(
            **{
                name: getattr(self._world.sensors, name)[self._rows]
                for name in ("gap", "ir_gain", "ir_offset", "light_gain")
            }
        )

    _ROBOT = frozenset(World.STATE_ARRAYS) - {"obj_pos", "obj_angle", "station_load"}
    _ROBOT |= {"heading_cs", "ir", "light", "ground", "battery_level", "contact", "speed"}
    _STATION = frozenset({"station_load", "station_reserve", "station_dark"})

    def __getattr__(self, name: str) -> Any:
        value = getattr(self._world, name)
        if name in ("station", "charging_slot"):  # the room's own station numbers
            v = value[self._rows]
            return np.where(v >= 0, v - self._station_base, v)
        if name in self._ROBOT:
            return value[self._rows]
        if name in self._STATION:
            return value[self._stations]
        if name == "obj_angle":
            return value[self._obj]
        return value

    step_sent = property(lambda self: int(self._batch.pending[self._k, 0]))
    step_heard = property(lambda self: int(self._batch.pending[self._k, 1]))
    step_accepted = property(lambda self: int(self._batch.pending[self._k, 2]))
    total_sent = property(lambda self: int(self._batch.totals[self._k, 0]))
    total_heard = property(lambda self: int(self._batch.totals[self._k, 1]))
    total_accepted = property(lambda self: int(self._batch.totals[self._k, 2]))

    @property
    def step_index(self) -> int:
        return self._world.step_index

    @property
    def time(self) -> float:
        return self._world.time

    @property
    def dt(self) -> float:
        return self._world.dt

    @property
    def pos(self) -> np.ndarray:
        return self._world.pos[self._rows] - self._shift

    @property
    def obj_pos(self) -> np.ndarray:
        return self._world.obj_pos[self._obj] - self._shift

    @property
    def obj_start(self) -> np.ndarray:
        return self._world.obj_start[self._obj] - self._shift

    @property
    def gene_founder(self) -> np.ndarray:
        return self._world.gene_founder[self._rows] - self._base

    @property
    def gene_source(self) -> np.ndarray:
        g = self._world.gene_source[self._rows]
        return np.where(g >= 0, g - self._base, g)


@kernel(error_model="python")
def _room_counts(sent, pairs, h, ints, n, counts):  # pragma: no cover
    """Per room: robots that sent, delivered pairs, accepted receptions."""
    counts[:, :] = 0
    for i in range(sent.shape[0]):
        counts[i // n, 0] += sent[i]
    for p in range(h):
        counts[pairs[p, 1] // n, 1] += 1
    for r in range(ints.shape[0]):
        if ints[r, 4] == 1:
            counts[ints[r, 2] // n, 2] += 1


_NO_PAIRS = np.zeros((0, 2), dtype=np.int64)


def split_step(batch: Batch) -> None:
    """Add this step's message counts per room to ``batch.pending`` and
    ``batch.totals`` (one compiled call), and keep this step's reception rows in
    ``batch.held`` until :func:`deal_receptions` hands them to the rooms."""
    w = batch.world
    channel = getattr(w.protocol, "channel", None)
    pairs = channel.pairs if channel is not None else _NO_PAIRS
    ints, floats = w.receptions.rows()
    _room_counts(
        w.sent, pairs, w.step_heard if channel is not None else 0, ints, batch.n, batch.counts
    )
    batch.pending += batch.counts
    batch.totals += batch.counts
    if len(ints):
        batch.held.append((ints.copy(), floats.copy()))


def deal_receptions(batch: Batch, views: Sequence[Replicate]) -> None:
    """Give each view the reception rows held since the last deal (robot ids local,
    in the order they were logged)."""
    for view in views:
        view.receptions.ints, view.receptions.floats = _EMPTY_INTS, _EMPTY_FLOATS
    if not batch.held:
        return
    ints = np.concatenate([h[0] for h in batch.held])
    floats = np.concatenate([h[1] for h in batch.held])
    batch.held.clear()
    n = batch.n
    room = ints[:, 2] // n
    order = np.argsort(room, kind="stable")
    room = room[order]
    ints, floats = ints[order], floats[order]
    ints[:, 1:3] -= (room * n)[:, None]
    bounds = np.searchsorted(room, batch.rooms).tolist()
    for q in np.flatnonzero(np.diff(bounds)).tolist():
        a, b = bounds[q], bounds[q + 1]
        views[q].receptions.ints, views[q].receptions.floats = ints[a:b], floats[a:b]


class ReplicateObservers:
    """An observer of a batch world that shows each replicate's observers (recorder,
    evaluator through it) their replicate alone, as a :class:`Replicate`.

    When every observer is a :class:`~embodied.record.Recorder` without an evaluator,
    they see only the steps one of them is due (:meth:`~embodied.record.Recorder.due`:
    a metrics row or a genome snapshot), with the message counts
    and the reception rows since the last step they saw: what they write is what they
    would write seeing every step (tested), and a step of 32 replicates costs one
    compiled call instead of 32 recorder calls. Other observers see every step.
    """

    def __init__(self, batch: Batch, observers: Sequence[Sequence[Any]]) -> None:
        self.batch = batch
        self.views = [Replicate(batch, q) for q in range(batch.k)]
        self.observers = [list(obs) for obs in observers]
        flat = [o for obs in self.observers for o in obs]
        self._lazy = all(isinstance(o, Recorder) and o.evaluator is None for o in flat)
        # the recorders' cadences (one pair when they share a configuration)
        self._periods = sorted({(o.every, o.genomes_every) for o in flat}) if self._lazy else []

    def on_start(self, world: World) -> None:
        for view, obs in zip(self.views, self.observers, strict=True):
            for o in obs:
                o.on_start(view)

    def on_step(self, world: World) -> None:
        batch = self.batch
        split_step(batch)
        t = world.step_index
        if self._lazy and all(t % a and t % b for a, b in self._periods):
            return  # no recorder is due (Recorder.due)
        deal_receptions(batch, self.views)
        for view, obs in zip(self.views, self.observers, strict=True):
            view.observer_cache = {}
            try:
                for o in obs:
                    o.on_step(view)
            finally:
                view.observer_cache = None
        batch.pending[:] = 0

    def on_end(self, world: World) -> None:
        batch = self.batch
        if batch.pending.any() or batch.held:  # steps since the last one shown
            deal_receptions(batch, self.views)
            for view, obs in zip(self.views, self.observers, strict=True):
                for o in obs:
                    if isinstance(o, Recorder):
                        o.add_steps(view)
            batch.pending[:] = 0
        for view, obs in zip(self.views, self.observers, strict=True):
            for o in obs:
                o.on_end(view)


# ------------------------------------------------------------------------ running


@dataclasses.dataclass
class BatchResult:
    """Exit status and each replicate's folder and summary."""

    exit_code: int
    folders: list[Path]
    summaries: list[dict[str, Any]]


def run_batch(
    scenario: Scenario,
    cfgs: Sequence[Config],
    outs: Sequence[Path],
    *,
    force: bool = False,
    quiet: bool = True,
    argv: Sequence[str] = (),
    max_steps: int | None = None,
) -> BatchResult:
    """Run one replicate per configuration as one batch, each into its own run folder.

    ``cfgs`` differ only in ``run.seed``; ``outs`` are the run folders (locked for the
    run; ``force`` replaces their run files). See the module docstring for what a
    batched replicate is. ``max_steps`` stops early (tests): the replicates are then
    ``interrupted``, and, a batch not being resumable, run again from the start.

    Raises:
        ConfigError: bad input (see :func:`check_batchable`, an unusable folder), before
            anything is written.
    """
    from embodied.runner import _signals, _Stop

    cfgs = list(cfgs)
    if len(outs) != len(cfgs):
        raise ConfigError("outs", len(outs), f"one folder per configuration ({len(cfgs)})")
    check_batchable(scenario, cfgs)
    stop = _Stop()
    with _signals(stop), contextlib.ExitStack() as stack:
        folders: list[RunFolder] = []
        try:
            for out in outs:
                folder = RunFolder(out, force=force)
                stack.callback(folder.close)
                folders.append(folder)
            batch = build_batch(scenario, cfgs)
        except ConfigError:
            for folder in folders:
                folder.discard_if_unused()
            raise
        return _run_locked(scenario, batch, folders, stop, list(argv), max_steps, quiet)


def _run_locked(
    scenario: Scenario,
    batch: Batch,
    folders: list[RunFolder],
    stop: Any,
    argv: list[str],
    max_steps: int | None,
    quiet: bool,
) -> BatchResult:
    world, k = batch.world, batch.k
    recorders = [
        Recorder(
            folder,
            cfg,
            meta={
                "scenario": scenario.name,
                "command": argv,
                "batch": {"index": q, "size": k, "batch_seed": batch.seed},
            },
            evaluator=scenario.evaluator(cfg) if scenario.evaluator is not None else None,
        )
        for q, (folder, cfg) in enumerate(zip(folders, batch.cfgs, strict=True))
    ]
    steps = batch.cfgs[0].run.steps
    if max_steps is not None:
        steps = min(steps, max_steps)
    status, error, code = "completed", None, 0
    t0 = time.perf_counter()
    replicas = ReplicateObservers(batch, [[rec] for rec in recorders])
    views = replicas.views
    world.attach(replicas)
    try:
        replicas.on_start(world)
        while world.step_index < steps and stop.signum is None:
            world.step()
    except Exception as exc:  # every replicate failed with the batch
        status, code = "failed", 1
        error = str(exc) if isinstance(exc, NumericalError) else f"{type(exc).__name__}: {exc}"
    wall = time.perf_counter() - t0
    if status == "completed" and stop.signum is not None:
        status, code = "interrupted", 128 + stop.signum
    elif status == "completed" and world.step_index < batch.cfgs[0].run.steps:
        status = "interrupted"
    if status != "failed":
        try:
            replicas.on_end(world)
        except Exception as exc:
            status, code, error = "failed", 1, f"{type(exc).__name__}: {exc}"
    world.detach(replicas)
    summaries = []
    for q, (rec, view) in enumerate(zip(recorders, views, strict=True)):
        extra = {"scenario": scenario.name, "recording": None, "batch": rec.meta["batch"]}
        try:
            summaries.append(rec.write_summary(view, status, wall, error=error, extra=extra))
        except OSError as exc:
            code = 1
            summaries.append({"status": "failed", "error": f"{type(exc).__name__}: {exc}"})
        finally:
            rec.close()
        if not quiet:
            s = summaries[-1]
            print(f"{scenario.name} batch {q + 1}/{k}: {s['status']}, {folders[q].path}")
    return BatchResult(code, [f.path for f in folders], summaries)

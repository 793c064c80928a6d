"""A checker any user can run on any world: shapes, finiteness, bounds, determinism.

Like Gymnasium's ``check_env``: ``check_world(world)`` (or ``check_world(make)``, a
function that builds one) steps two same-seed worlds side by side and raises
:class:`CheckError` with a precise message at the first violated invariant. It is run
over every scenario in the test suite.
"""

from __future__ import annotations

import hashlib
from collections.abc import Callable

import numpy as np

from embodied.arena import Polygon
from embodied.geometry import build_point_grid, neighbours_within
from embodied.world import World

__all__ = ["CheckError", "check_invariants", "check_world", "robot_gaps", "state_hash", "twin"]


class CheckError(AssertionError):
    """An invariant of the world does not hold."""


def state_hash(world: World) -> str:
    """SHA-256 of every state array, the scenario's processes' included, bit for bit."""
    h = hashlib.sha256()
    named = [(name, getattr(world, name)) for name in World.STATE_ARRAYS]
    if world.floor.stations_limited:  # absent otherwise, so that older hashes still hold
        named += [("station_reserve", world.station_reserve), ("station_dark", world.station_dark)]
    for k, proc in enumerate(world.processes):
        named += [(f"process{k}.{key}", v) for key, v in sorted(proc.state_dict().items())]
    for name, value in named:
        a = np.ascontiguousarray(value)
        h.update(name.encode())
        h.update(str(a.dtype).encode())
        h.update(a.tobytes())
    h.update(str(world.step_index).encode())
    return h.hexdigest()


def check_invariants(world: World, overlap_tolerance: float = 0.002) -> None:
    """Raise :class:`CheckError` if any invariant of the current state is violated.

    Checked: array shapes; finiteness; robots inside the outer walls (within the
    tolerance) and not overlapping each other by more than ``overlap_tolerance`` metres;
    batteries in [0, capacity]; performance in [0, 1]; genes within their bounds (and,
    for NEAT genomes, a well-formed graph);
    commands in [-1, 1]; no charging station serving more robots than its capacity or
    holding more than its full reserve.
    """
    n, g = world.n, world.genome.shape[1]
    expect = {
        "pos": (n, 2),
        "heading": (n,),
        "battery": (n,),
        "performance": (n,),
        "genome": (n, g),
        "commands": (n, 2),
        "inputs": (n, len(world.input_names)),
    }
    for name, shape in expect.items():
        arr = getattr(world, name)
        if arr.shape != shape:
            raise CheckError(f"{name} has shape {arr.shape}, expected {shape}")
        if not np.all(np.isfinite(arr)):
            bad = np.argwhere(~np.isfinite(arr))[0]
            raise CheckError(f"{name} is not finite at {tuple(bad)} (step {world.step_index})")
    inside = Polygon(world.arena.boundary).contains(world.pos)
    if not inside.all():
        k = int(np.flatnonzero(~inside)[0])
        raise CheckError(f"robot {k} left the arena at {world.pos[k]} (step {world.step_index})")
    gap, what = robot_gaps(world)
    if np.any(gap < -overlap_tolerance):
        k = int(np.argmin(gap))
        raise CheckError(
            f"robot {k} overlaps {what[k]} by {-gap[k] * 1000:.2f} mm "
            f"(tolerance {overlap_tolerance * 1000:.1f} mm, step {world.step_index})"
        )
    cap = world.cfg.energy.capacity
    if world.battery.min() < 0 or world.battery.max() > cap * (1 + 1e-12):
        raise CheckError(f"battery outside [0, {cap}] at step {world.step_index}")
    if world.performance.min() < 0 or world.performance.max() > 1:
        raise CheckError(f"performance outside [0, 1] at step {world.step_index}")
    why = world.genome_kind.problem(world.genome) if g else None
    if why is not None:
        raise CheckError(f"{why} at step {world.step_index}")
    if np.abs(world.commands).max(initial=0) > 1:
        raise CheckError(f"wheel command outside [-1, 1] at step {world.step_index}")
    if world.floor.n_stations:
        load = np.bincount(
            world.charging_slot[world.charging_slot >= 0], minlength=world.floor.n_stations
        )
        over = load > world.floor.station_capacity
        if over.any():
            k = int(np.flatnonzero(over)[0])
            raise CheckError(
                f"station {k} charges {load[k]} robots, capacity "
                f"{world.floor.station_capacity[k]} (step {world.step_index})"
            )
        r = world.station_reserve
        bad = ~((r >= 0) & (r <= world.floor.station_full))
        if bad.any():
            k = int(np.flatnonzero(bad)[0])
            raise CheckError(
                f"station {k} holds {r[k]}, outside [0, {world.floor.station_full[k]}] "
                f"(step {world.step_index})"
            )


def robot_gaps(world: World) -> tuple[np.ndarray, list[str]]:
    """Each robot's smallest gap to a wall, obstacle or other robot (negative: overlap).

    Computed from the world's arrays alone (no sensing, no random draws), brute force
    against static geometry and through the spatial grid for robot pairs.
    """
    r = world.cfg.robot.radius
    sc = world.scene
    p = world.pos
    gap = np.full(world.n, np.inf)
    what = ["nothing"] * world.n
    v = sc.static_seg
    if len(v):
        a, e = v[None, :, 0:2], v[None, :, 2:4] - v[None, :, 0:2]
        t = np.clip(((p[:, None, :] - a) * e).sum(-1) / np.maximum((e * e).sum(-1), 1e-300), 0, 1)
        d = np.linalg.norm(a + t[..., None] * e - p[:, None, :], axis=-1)
        nb = sc.n_boundary
        # outer walls: signed distance to the inner side of each counter-clockwise edge
        edge = e[0, :nb]
        normal = np.stack([-edge[:, 1], edge[:, 0]], -1) / np.linalg.norm(edge, axis=-1)[:, None]
        signed = ((p[:, None, :] - a[0, :nb]) * normal[None]).sum(-1)
        d[:, :nb] = np.where((t[:, :nb] > 0) & (t[:, :nb] < 1), signed, np.inf)
        k = d.argmin(axis=1)
        gap = d[np.arange(world.n), k] - r
        what = ["a wall" if kk < nb else "an obstacle" for kk in k]
    if len(sc.static_circ):
        c = sc.static_circ
        d = np.linalg.norm(p[:, None, :] - c[None, :, 0:2], axis=-1) - c[None, :, 2] - r
        better = d.min(axis=1) < gap
        gap = np.where(better, d.min(axis=1), gap)
        what = ["an obstacle" if b else w for b, w in zip(better, what, strict=True)]
    pairs = np.zeros((8 * world.n + 64, 2), dtype=np.int64)
    dist = np.zeros(len(pairs))
    meta = sc.dyn_meta
    start = np.zeros(int(meta[3] * meta[4]) + 1, dtype=np.int64)
    items = np.zeros(world.n, dtype=np.int64)
    build_point_grid(p, meta, start, items, np.zeros(world.n, dtype=np.int64))
    m = neighbours_within(p, meta, start, items, np.arange(world.n), 2 * r, world.n, pairs, dist)
    if m > 0:
        dd = dist[:m] - 2 * r
        for (i, _), g in zip(pairs[:m], dd, strict=True):
            if g < gap[i]:
                gap[i] = g
                what[i] = "another robot"
    return gap, what


def twin(world: World) -> World:
    """A new world in the state of ``world``: built from its configuration, arena, reward,
    input groups and fresh copies of its processes, then given its :meth:`World.state_dict`
    (the route a resume takes)."""
    w = World(
        world.cfg,
        world.arena,
        reward=world.reward_fn,
        input_groups=world.input_groups,
        processes=[proc.fresh() for proc in world.processes],
    )
    w.load_state_dict(world.state_dict())
    return w


def check_world(world: World | Callable[[], World], steps: int = 200) -> str:
    """Check a world's invariants and its determinism; returns the final state hash.

    ``world`` is either a :class:`World` or a function of no arguments that builds one
    (``lambda: sc.world(cfg)``). A factory is called twice and both worlds must match
    before the first step. A world is checked where it stands, then two copies restored
    from its state (:func:`twin`) are stepped instead of it, so the world passed in is
    left as it was (a restored pymunk space orders its contacts its own way, so the
    copies agree with each other but may drift from the original: DESIGN.md section 3).
    Either way both are stepped ``steps`` times side by side, with
    :func:`check_invariants` after every step and their :func:`state_hash` compared
    every 10 steps and at the end.

    Raises:
        CheckError: the first invariant that does not hold, or the step by which the
            two same-seed worlds diverged.
    """
    if isinstance(world, World):
        check_invariants(world)
        a, b = twin(world), twin(world)
        if not state_hash(a) == state_hash(b) == state_hash(world):
            raise CheckError("a world restored from this world's state differs from it")
    elif callable(world):
        a, b = world(), world()
        if state_hash(a) != state_hash(b):
            raise CheckError("two worlds built from the same seed differ before the first step")
    else:
        raise TypeError(
            f"check_world takes a World or a function that builds one, not {type(world).__name__}"
        )
    for t in range(steps):
        a.step()
        b.step()
        check_invariants(a)
        if t % 10 == 0 or t == steps - 1:
            ha, hb = state_hash(a), state_hash(b)
            if ha != hb:
                raise CheckError(f"same-seed worlds diverged by step {a.step_index}")
    return state_hash(a)

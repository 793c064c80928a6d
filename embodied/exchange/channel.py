"""The simulated IR channel: who hears whom in one step.

A message from a sender reaches every robot whose centre lies within ``exchange.range``
of the sender's centre, that listens, lies inside the sender's emitter cone
(``exchange.cone``, half-angle around its heading), is in line of sight (walls and static
obstacles block when ``exchange.line_of_sight``; other robots too with
``exchange.robots_block``), and the message is not lost (``exchange.loss``). A robot hears
at most ``exchange.max_heard`` messages per step; when more arrive it hears a uniformly
random subset. Neighbours come from a spatial grid, never an N x N matrix.
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

from embodied.config import ExchangeConfig
from embodied.draws import Draws, handle_generator
from embodied.geometry import build_point_grid, grid_meta, neighbours_within
from embodied.raycast import Scene, line_of_sight

__all__ = ["Channel"]


@nb.njit(cache=True, error_model="numpy")
def _filter(
    pairs, dist, n, listening, heading, pos, cone, los_ok, use_los, loss, u_loss, keep
):  # pragma: no cover
    m = 0
    cos_cone = math.cos(cone)
    for p in range(n):
        a = pairs[p, 0]
        b = pairs[p, 1]
        ok = listening[b]
        if ok and cone < math.pi:
            dx = pos[b, 0] - pos[a, 0]
            dy = pos[b, 1] - pos[a, 1]
            d = math.sqrt(dx * dx + dy * dy)
            if d > 0:
                ok = (dx * math.cos(heading[a]) + dy * math.sin(heading[a])) / d >= cos_cone
        if ok and use_los:
            ok = los_ok[p]
        if ok and loss > 0.0:
            ok = u_loss[p] >= loss
        keep[p] = ok
        if ok:
            m += 1
    return m


@nb.njit(cache=True, error_model="numpy")
def _compact(pairs, dist, n, keep, out_pairs, out_dist):  # pragma: no cover
    m = 0
    for p in range(n):
        if keep[p]:
            out_pairs[m, 0] = pairs[p, 0]
            out_pairs[m, 1] = pairs[p, 1]
            out_dist[m] = dist[p]
            m += 1
    return m


@nb.njit(cache=True, error_model="numpy")
def _count_per_receiver(pairs, n, n_robots, counts):  # pragma: no cover
    counts[:] = 0
    worst = 0
    for p in range(n):
        counts[pairs[p, 1]] += 1
        worst = max(worst, counts[pairs[p, 1]])
    return worst


@nb.njit(cache=True, error_model="numpy")
def _cap_per_receiver(pairs, n, counts, cap, priority, keep):  # pragma: no cover
    """Keep, for each receiver over ``cap``, its ``cap`` messages of lowest priority."""
    n_robots = counts.shape[0]
    start = np.zeros(n_robots + 1, dtype=np.int64)
    for r in range(n_robots):
        start[r + 1] = start[r] + counts[r]
    fill = start[:-1].copy()
    order = np.empty(n, dtype=np.int64)
    for p in range(n):
        r = pairs[p, 1]
        order[fill[r]] = p
        fill[r] += 1
    for p in range(n):
        keep[p] = True
    for r in range(n_robots):
        c = counts[r]
        if c <= cap:
            continue
        idx = order[start[r] : start[r + 1]]
        pr = np.empty(c)
        for q in range(c):
            pr[q] = priority[idx[q]]
        ranks = np.argsort(pr)
        for q in range(cap, c):
            keep[idx[ranks[q]]] = False


@nb.njit(cache=True, error_model="numpy")
def _near_pairs(
    own_grid,
    pos,
    xy,
    meta,
    start,
    items,
    scratch,
    senders,
    radius,
    n_robots,
    pairs,
    dist,
    use_los,
    occluders,
    robots_block,
    dynamic,
    los,
):  # pragma: no cover
    """Stage 1 of a delivery: (sender, robot) pairs within range, and line of sight.

    One compiled call for what were three (grid, neighbour search, line of sight): at
    20 to 100 robots each call's fixed cost was a fair part of the exchange step.
    Returns the pair count, or -1 - needed if ``pairs`` is too small.
    """
    if scratch is not None:  # None unless own_grid: numba then prunes this branch
        build_point_grid(pos, meta, start, items, scratch)
    n = neighbours_within(xy, meta, start, items, senders, radius, n_robots, pairs, dist, 0.0)
    if n > 0 and use_los:
        line_of_sight(pairs, n, pos, occluders, robots_block, dynamic, los)
    return n


@nb.njit(cache=True, error_model="numpy")
def _kept_pairs(
    pairs,
    dist,
    n,
    listening,
    heading,
    pos,
    cone,
    los,
    use_los,
    loss,
    u_loss,
    keep,
    out_pairs,
    out_dist,
    counts,
):  # pragma: no cover
    """Stage 2: drop pairs that fail the filters; returns (kept, most heard by one robot)."""
    _filter(pairs, dist, n, listening, heading, pos, cone, los, use_los, loss, u_loss, keep)
    m = _compact(pairs, dist, n, keep, out_pairs, out_dist)
    worst = _count_per_receiver(out_pairs, m, counts.shape[0], counts) if m else 0
    return m, worst


@nb.njit(cache=True, error_model="numpy")
def _capped_pairs(
    pairs, dist, m, counts, cap, priority, keep, out_pairs, out_dist
):  # pragma: no cover
    """Stage 3 (only when a robot hears more than ``cap``): keep a random ``cap`` each."""
    _cap_per_receiver(out_pairs, m, counts, cap, priority, keep)
    # element loops, not slice assignments: numba compiles a slice copy with its
    # shape-mismatch error path (string formatting and all), about a quarter of this
    # kernel's first-run compile time, for a copy that cannot mismatch
    for p in range(m):
        pairs[p, 0] = out_pairs[p, 0]
        pairs[p, 1] = out_pairs[p, 1]
        dist[p] = out_dist[p]
    return _compact(pairs, dist, m, keep, out_pairs, out_dist)


@nb.njit(cache=True, error_model="numpy")
def deliver_compiled(
    handle,
    senders,
    own_grid,
    pos,
    xy,
    meta,
    start,
    items,
    scratch,
    radius,
    n_robots,
    near_pairs,
    near_dist,
    use_los,
    occluders,
    robots_block,
    dynamic,
    los,
    listening,
    heading,
    cone,
    loss,
    keep,
    pairs,
    dist,
    counts,
    cap,
):  # pragma: no cover
    """:meth:`Channel.deliver` as one compiled call, for a protocol's compiled step: the
    same stages, drawing the same numbers (loss, then subset) from the exchange
    generator's :func:`~embodied.draws.bitgen_handle`. Returns the delivery count H, or
    -1 - needed when the pair buffers are too small (nothing drawn yet)."""
    n = _near_pairs(
        own_grid,
        pos,
        xy,
        meta,
        start,
        items,
        scratch,
        senders,
        radius,
        n_robots,
        near_pairs,
        near_dist,
        use_los,
        occluders,
        robots_block,
        dynamic,
        los,
    )
    if n <= 0:
        return n
    rng = handle_generator(handle)
    u_loss = np.empty(n if loss > 0.0 else 0)
    for p in range(u_loss.shape[0]):
        u_loss[p] = rng.random()
    m, worst = _kept_pairs(
        near_pairs,
        near_dist,
        n,
        listening,
        heading,
        pos,
        cone,
        los,
        use_los,
        loss,
        u_loss,
        keep,
        pairs,
        dist,
        counts,
    )
    if worst > cap:
        priority = np.empty(m)
        for p in range(m):
            priority[p] = rng.random()
        m = _capped_pairs(near_pairs, near_dist, m, counts, cap, priority, keep, pairs, dist)
    return m


class Channel:
    """Message delivery over simulated IR for one world.

    Args:
        cfg: the exchange configuration.
        scene: the world's ray-casting scene (its robot grid and static geometry).
        n: number of robots.
        capacity: pairs the buffers hold at first (default ``max(64, 8 n)``); they grow
            when a step needs more.
    """

    def __init__(
        self, cfg: ExchangeConfig, scene: Scene, n: int, capacity: int | None = None
    ) -> None:
        self.cfg = cfg
        self.scene = scene
        self.n = n
        self._u_loss = Draws()
        self._priority = Draws()
        cap = max(64, 8 * n) if capacity is None else max(1, int(capacity))
        self._pairs = np.zeros((cap, 2), dtype=np.int64)
        self._dist = np.zeros(cap)
        self.pairs = np.zeros((cap, 2), dtype=np.int64)
        self.dist = np.zeros(cap)
        self._keep = np.zeros(cap, dtype=np.bool_)
        self._los = np.zeros(cap, dtype=np.bool_)
        self._counts = np.zeros(n, dtype=np.int64)
        self._own_grid = cfg.range > 2.0 * float(scene.dyn_meta[2])
        if self._own_grid:
            x0, y0 = float(scene.dyn_meta[0]), float(scene.dyn_meta[1])
            x1 = x0 + scene.dyn_meta[2] * scene.dyn_meta[3]
            y1 = y0 + scene.dyn_meta[2] * scene.dyn_meta[4]
            self._meta = grid_meta((x0, y0), (x1, y1), max(cfg.range, 1e-3))
            self._start = np.zeros(int(self._meta[3] * self._meta[4]) + 1, dtype=np.int64)
            self._items = np.zeros(n, dtype=np.int64)
            self._scratch = np.zeros(n, dtype=np.int64)
        else:
            self._scratch = None  # (a None argument: the grid's kernel is not compiled)

    def compiled_args(self, listening: np.ndarray, pos: np.ndarray, heading: np.ndarray) -> tuple:
        """This step's arguments of :func:`deliver_compiled` after ``handle`` and
        ``senders`` (built each step: the scene may replace its arrays between steps)."""
        sc, cfg = self.scene, self.cfg
        if self._own_grid:
            xy, meta, start, items = pos, self._meta, self._start, self._items
        else:
            xy, meta, start, items = sc.dyn_circ[:, 0:2], sc.dyn_meta, sc.dyn_start, sc.dyn_items
        return (
            self._own_grid,
            pos,
            xy,
            meta,
            start,
            items,
            self._scratch,
            cfg.range,
            self.n,
            self._pairs,
            self._dist,
            cfg.line_of_sight,
            sc.occluders,
            cfg.robots_block,
            sc.dynamic,
            self._los,
            listening,
            heading,
            cfg.cone,
            cfg.loss,
            self._keep,
            self.pairs,
            self.dist,
            self._counts,
            cfg.max_heard,
        )

    def grow(self, need: int) -> None:
        """Room for at least ``need`` pairs (the buffers' contents are not kept)."""
        cap = max(need, 2 * self._pairs.shape[0])
        self._pairs = np.zeros((cap, 2), dtype=np.int64)
        self._dist = np.zeros(cap)
        self.pairs = np.zeros((cap, 2), dtype=np.int64)
        self.dist = np.zeros(cap)
        self._keep = np.zeros(cap, dtype=np.bool_)
        self._los = np.zeros(cap, dtype=np.bool_)

    def deliver(
        self,
        senders: np.ndarray,
        listening: np.ndarray,
        pos: np.ndarray,
        heading: np.ndarray,
        rng: np.random.Generator,
    ) -> int:
        """Compute the (sender, receiver) pairs that get through this step.

        Args:
            senders: indices of robots that broadcast.
            listening: (N,) robots able to receive.
            pos, heading: robot poses.
            rng: the exchange generator (loss and subset draws).

        Returns:
            H, the number of deliveries; they are ``self.pairs[:H]`` (sender, receiver),
            in sender order, with centre distances ``self.dist[:H]``.
        """
        if senders.size == 0:
            return 0
        sc = self.scene
        cfg = self.cfg
        if self._own_grid:
            xy, meta, start, items = pos, self._meta, self._start, self._items
        else:
            xy, meta, start, items = sc.dyn_circ[:, 0:2], sc.dyn_meta, sc.dyn_start, sc.dyn_items
        while True:
            n = _near_pairs(
                self._own_grid,
                pos,
                xy,
                meta,
                start,
                items,
                self._scratch,
                senders,
                cfg.range,
                self.n,
                self._pairs,
                self._dist,
                cfg.line_of_sight,
                sc.occluders,
                cfg.robots_block,
                sc.dynamic,
                self._los,
            )
            if n >= 0:
                break
            self.grow(-1 - n)
        if n == 0:
            return 0
        u_loss = self._u_loss.uniform(rng, n) if cfg.loss > 0 else self._dist
        m, worst = _kept_pairs(
            self._pairs,
            self._dist,
            n,
            listening,
            heading,
            pos,
            cfg.cone,
            self._los,
            cfg.line_of_sight,
            cfg.loss,
            u_loss,
            self._keep,
            self.pairs,
            self.dist,
            self._counts,
        )
        if worst > cfg.max_heard:
            priority = self._priority.uniform(rng, m)
            m = _capped_pairs(
                self._pairs,
                self._dist,
                m,
                self._counts,
                cfg.max_heard,
                priority,
                self._keep,
                self.pairs,
                self.dist,
            )
        return m

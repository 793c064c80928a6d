"""Start poses: robots placed at random (or on a lattice) on the free floor, none overlapping.

Candidates are drawn from the ``placement`` stream and accepted in order when they are
``robots.placement_margin`` clear of walls, obstacles, movable objects and the robots
accepted before them (a grid of accepted robots keeps that check local).
"""

from __future__ import annotations

import math

import numpy as np

from embodied.arena import Arena, boundary_ccw, static_segments
from embodied.config import Config, ConfigError
from embodied.geometry import point_in_polygon, point_segment_distance
from embodied.jit import kernel

__all__ = ["place_robots"]


@kernel
def _place_kernel(cand, r, margin, geometry, grid, out, n_have):  # pragma: no cover
    """Accept, in order, candidates ``r + margin`` clear of walls, obstacles and robots.

    ``geometry`` is (boundary vertices, segments, circles, solid polygons' vertices and
    their vertex ranges), ``grid`` (cell, x0, y0, nx, ny, heads, nexts). Robots already
    accepted are ``out[:n_have]``, chained in the grid's ``heads``/``nexts``. Returns the
    new number of accepted robots.
    """
    boundary, segs, circles, solid_verts, solid = geometry
    cell, x0, y0, nx, ny, heads, nexts = grid
    need = out.shape[0]
    clear = r + margin
    for c in range(cand.shape[0]):
        if n_have >= need:
            break
        px = cand[c, 0]
        py = cand[c, 1]
        if not point_in_polygon(px, py, boundary, 0, boundary.shape[0]):
            continue
        ok = True
        for k in range(segs.shape[0]):
            if (
                point_segment_distance(px, py, segs[k, 0], segs[k, 1], segs[k, 2], segs[k, 3])
                < clear
            ):
                ok = False
                break
        for k in range(circles.shape[0]):
            if ok and math.hypot(px - circles[k, 0], py - circles[k, 1]) < circles[k, 2] + clear:
                ok = False
        for k in range(solid.shape[0]):
            if ok and point_in_polygon(px, py, solid_verts, solid[k, 0], solid[k, 1]):
                ok = False
        if not ok:
            continue
        ix = min(max(int((px - x0) / cell), 0), nx - 1)
        iy = min(max(int((py - y0) / cell), 0), ny - 1)
        for gy in range(max(0, iy - 1), min(ny, iy + 2)):
            for gx in range(max(0, ix - 1), min(nx, ix + 2)):
                q = heads[gy * nx + gx]
                while ok and q >= 0:
                    if math.hypot(out[q, 0] - px, out[q, 1] - py) < 2 * r + margin:
                        ok = False
                    q = nexts[q]
        if not ok:
            continue
        out[n_have, 0] = px
        out[n_have, 1] = py
        k = iy * nx + ix
        nexts[n_have] = heads[k]
        heads[k] = n_have
        n_have += 1
    return n_have


def place_robots(
    arena: Arena, cfg: Config, rng: np.random.Generator
) -> tuple[np.ndarray, np.ndarray]:
    """Non-overlapping random (or lattice) start poses on the free floor.

    Raises:
        ConfigError: on ``robots.count`` when the robots cannot fit.
    """
    n = cfg.robots.count
    r = cfg.robot.radius
    margin = cfg.robots.placement_margin
    disc = math.pi * (r + margin / 2) ** 2
    free = arena.free_area()
    regions = arena.start_regions
    if regions:
        free = min(free, sum(st.area for st in regions))
    if n * disc > 0.45 * free:
        raise ConfigError(
            "robots.count",
            n,
            f"at most about {int(0.45 * free / disc)} robots of radius {r:g} m fit on "
            f"{free:.3g} m^2 of free floor "
            "(enlarge the arena or set arena.scale_with_robots = true)",
        )
    segs, groups, circles, n_boundary = static_segments(arena, objects=True)
    boundary = boundary_ccw(arena.boundary)
    # each box's and wall's outline, as vertex ranges of one array: a robot must not
    # start inside one (its edges alone would let a robot sit in a large box)
    solid_verts = np.ascontiguousarray(segs[n_boundary:, 0:2])
    first = np.flatnonzero(np.diff(groups[n_boundary:], prepend=-1))
    ends = np.append(first[1:], len(solid_verts)) if first.size else first
    solid = np.column_stack([first, ends]).astype(np.int64).reshape(-1, 2)
    bx0, by0, bx1, by1 = arena.bounds
    boxes = [
        (max(bx0, st.x0), max(by0, st.y0), min(bx1, st.x1), min(by1, st.y1)) for st in regions
    ] or [(bx0, by0, bx1, by1)]
    if len(boxes) > 1 and cfg.robots.placement == "grid":
        raise ConfigError(
            "robots.placement", "grid", "random in an arena with several start regions"
        )
    # robots 0 .. block_end[0] - 1 in the first region, and so on
    block_end = np.cumsum([n // len(boxes) + (k < n % len(boxes)) for k in range(len(boxes))])
    x0, y0 = min(b[0] for b in boxes), min(b[1] for b in boxes)
    x1, y1 = max(b[2] for b in boxes), max(b[3] for b in boxes)
    cell = 2 * r + margin
    nx = max(1, math.ceil((x1 - x0) / cell))
    ny = max(1, math.ceil((y1 - y0) / cell))
    heads = np.full(nx * ny, -1, dtype=np.int64)
    nexts = np.full(n, -1, dtype=np.int64)
    out = np.zeros((n, 2))
    geometry = (boundary, segs, circles, solid_verts, solid)
    grid = (cell, x0, y0, nx, ny, heads, nexts)
    have = 0
    if cfg.robots.placement == "grid":
        spacing = math.sqrt(free / n)
        for _ in range(60):
            xs = np.arange(x0 + spacing / 2, x1, spacing)
            ys = np.arange(y0 + spacing / 2, y1, spacing)
            lattice = np.stack(np.meshgrid(xs, ys), axis=-1).reshape(-1, 2)
            heads[:] = -1
            have = _place_kernel(lattice, r, margin, geometry, grid, out, 0)
            if have >= n:
                break
            spacing *= 0.95
    else:
        for (rx0, ry0, rx1, ry1), end in zip(boxes, block_end, strict=True):
            for _ in range(400):
                if have >= end:
                    break
                m = 4 * n + 64
                cand = np.column_stack([rng.uniform(rx0, rx1, m), rng.uniform(ry0, ry1, m)])
                have = _place_kernel(cand, r, margin, geometry, grid, out[:end], have)
            if have < end:
                break
    if have < n:
        raise ConfigError(
            "robots.count",
            n,
            f"only {have} robots could be placed without overlap (enlarge the arena, lower "
            "robots.placement_margin or set arena.scale_with_robots = true)",
        )
    heading = rng.uniform(-math.pi, math.pi, n)
    return out, heading

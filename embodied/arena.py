"""The arena: outer walls, obstacles, movable objects, lights and floor zones.

An :class:`Arena` is a plain description (frozen dataclasses, metres, radians, y up);
:mod:`embodied.physics` turns it into pymunk bodies and :mod:`embodied.sensors` into a
ray-casting scene. Scenarios build one with the helpers here, e.g.::

    arena = Arena.rectangle(2.0, 2.0).with_(
        lights=(Light((1.0, 1.0), intensity=0.05),),
        zones=(PoweredFloor(Rect(0, 0, 2, 2)),),
    )
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from embodied.config import ConfigError

Point = tuple[float, float]

# ----------------------------------------------------------------------------- shapes


@dataclass(frozen=True)
class Rect:
    """Axis-aligned rectangle from (x0, y0) to (x1, y1)."""

    x0: float
    y0: float
    x1: float
    y1: float

    def contains(self, xy: np.ndarray) -> np.ndarray:
        return (
            (xy[:, 0] >= self.x0)
            & (xy[:, 0] <= self.x1)
            & (xy[:, 1] >= self.y0)
            & (xy[:, 1] <= self.y1)
        )

    @property
    def area(self) -> float:
        return (self.x1 - self.x0) * (self.y1 - self.y0)

    def polygon(self) -> tuple[Point, ...]:
        return ((self.x0, self.y0), (self.x1, self.y0), (self.x1, self.y1), (self.x0, self.y1))

    def scaled(self, s: float) -> Rect:
        return Rect(self.x0 * s, self.y0 * s, self.x1 * s, self.y1 * s)


@dataclass(frozen=True)
class Circle:
    """Disc of radius r centred on (cx, cy)."""

    cx: float
    cy: float
    r: float

    def contains(self, xy: np.ndarray) -> np.ndarray:
        return (xy[:, 0] - self.cx) ** 2 + (xy[:, 1] - self.cy) ** 2 <= self.r**2

    @property
    def area(self) -> float:
        return math.pi * self.r**2

    def scaled(self, s: float) -> Circle:
        return Circle(self.cx * s, self.cy * s, self.r * s)


@dataclass(frozen=True)
class Polygon:
    """Simple polygon given by its vertices (any orientation)."""

    vertices: tuple[Point, ...]

    def contains(self, xy: np.ndarray) -> np.ndarray:
        v = np.asarray(self.vertices, dtype=float)
        inside = np.zeros(xy.shape[0], dtype=bool)
        x, y = xy[:, 0], xy[:, 1]
        for (ax, ay), (bx, by) in zip(v, np.roll(v, -1, axis=0), strict=True):
            crosses = (ay > y) != (by > y)
            with np.errstate(divide="ignore", invalid="ignore"):
                xint = ax + (y - ay) * (bx - ax) / (by - ay)
            inside ^= crosses & (x < xint)
        return inside

    @property
    def area(self) -> float:
        v = np.asarray(self.vertices, dtype=float)
        return 0.5 * abs(
            float(np.dot(v[:, 0], np.roll(v[:, 1], -1)) - np.dot(v[:, 1], np.roll(v[:, 0], -1)))
        )

    def polygon(self) -> tuple[Point, ...]:
        return self.vertices

    def scaled(self, s: float) -> Polygon:
        return Polygon(tuple((x * s, y * s) for x, y in self.vertices))


Shape = Rect | Circle | Polygon

# ----------------------------------------------------------------------------- contents


@dataclass(frozen=True)
class Box:
    """Static rectangular obstacle of size (w, h) centred on ``center``, rotated by ``angle``."""

    center: Point
    size: tuple[float, float]
    angle: float = 0.0

    def polygon(self) -> tuple[Point, ...]:
        return _box_corners(self.center, self.size, self.angle)

    def scaled(self, s: float) -> Box:
        return Box(_sp(self.center, s), (self.size[0] * s, self.size[1] * s), self.angle)


@dataclass(frozen=True)
class Cylinder:
    """Static round obstacle."""

    center: Point
    radius: float

    def scaled(self, s: float) -> Cylinder:
        return Cylinder(_sp(self.center, s), self.radius * s)


@dataclass(frozen=True)
class Wall:
    """Static wall segment from a to b with a thickness."""

    a: Point
    b: Point
    thickness: float = 0.01

    def polygon(self) -> tuple[Point, ...]:
        (ax, ay), (bx, by) = self.a, self.b
        length = math.hypot(bx - ax, by - ay)
        center = ((ax + bx) / 2, (ay + by) / 2)
        return _box_corners(center, (length, self.thickness), math.atan2(by - ay, bx - ax))

    def scaled(self, s: float) -> Wall:
        return Wall(_sp(self.a, s), _sp(self.b, s), self.thickness)


@dataclass(frozen=True)
class MovableCylinder:
    """Round object robots can push; ``friction`` is the floor's Coulomb coefficient."""

    center: Point
    radius: float
    mass: float = 0.05
    friction: float = 0.4

    def scaled(self, s: float) -> MovableCylinder:
        return dataclasses.replace(self, center=_sp(self.center, s))


@dataclass(frozen=True)
class MovableBox:
    """Box robots can push; ``friction`` is the floor's Coulomb coefficient."""

    center: Point
    size: tuple[float, float]
    angle: float = 0.0
    mass: float = 0.1
    friction: float = 0.4

    def scaled(self, s: float) -> MovableBox:
        return dataclasses.replace(self, center=_sp(self.center, s))


@dataclass(frozen=True)
class Light:
    """Point light; a light sensor on axis at 1 m reads ``intensity`` (before saturation)."""

    position: Point
    intensity: float = 0.05

    def scaled(self, s: float) -> Light:
        return Light(_sp(self.position, s), self.intensity * s * s)


@dataclass(frozen=True)
class PoweredFloor:
    """Floor region that supplies power continuously (Watson et al. 2002)."""

    shape: Shape
    grey: float = 0.6

    def scaled(self, s: float) -> PoweredFloor:
        return PoweredFloor(self.shape.scaled(s), self.grey)


@dataclass(frozen=True)
class ChargingStation:
    """Round charging pad: ``rate`` per second to at most ``capacity`` robots at once.

    ``reserve`` is the battery charge a full station holds (``inf``: it never empties, the
    default). A station that has given all of it goes dark for ``regrow`` seconds, then
    is full again: the energy points of Bredeche & Montanier (PPSN 2010) that are
    consumed and reappear, at a fixed place that a landmark sensor can find.
    """

    center: Point
    radius: float
    rate: float = 5.0
    capacity: int = 1
    grey: float = 0.2
    reserve: float = math.inf
    regrow: float = 0.0

    @property
    def shape(self) -> Circle:
        return Circle(self.center[0], self.center[1], self.radius)

    def scaled(self, s: float) -> ChargingStation:
        return dataclasses.replace(self, center=_sp(self.center, s))


@dataclass(frozen=True)
class Patch:
    """Coloured floor patch (grey level in [0, 1], 1 white) for ground sensors."""

    shape: Shape
    grey: float

    def scaled(self, s: float) -> Patch:
        return Patch(self.shape.scaled(s), self.grey)


Obstacle = Box | Cylinder | Wall
MovableObject = MovableCylinder | MovableBox
Zone = PoweredFloor | ChargingStation | Patch


@dataclass(frozen=True)
class Arena:
    """Everything static or passive in the world.

    ``boundary`` is the inner outline of the outer walls (a polygon, counter-clockwise or
    not); ``floor_grey`` is the grey level of plain floor. Zones later in ``zones`` lie on
    top of earlier ones for the ground sensor. ``start``, if set, is the region robots
    are placed in at the start, or several regions (a tuple of rects) that share the
    robots out in order, in equal blocks (the first regions take one more when the
    count does not divide): robots 0 to n/k - 1 start in the first, and so on.
    """

    boundary: tuple[Point, ...]
    obstacles: tuple[Obstacle, ...] = ()
    objects: tuple[MovableObject, ...] = ()
    lights: tuple[Light, ...] = ()
    zones: tuple[Zone, ...] = ()
    floor_grey: float = 1.0
    wall_thickness: float = 0.02
    start: Rect | tuple[Rect, ...] | None = None
    meta: dict[str, Any] = field(default_factory=dict, compare=False)

    @staticmethod
    def rectangle(width: float, height: float, **kwargs: Any) -> Arena:
        """Rectangular arena with its lower-left inner corner at the origin."""
        return Arena(boundary=((0.0, 0.0), (width, 0.0), (width, height), (0.0, height)), **kwargs)

    def with_(self, **changes: Any) -> Arena:
        return dataclasses.replace(self, **changes)

    @property
    def bounds(self) -> tuple[float, float, float, float]:
        v = np.asarray(self.boundary, dtype=float)
        return (
            float(v[:, 0].min()),
            float(v[:, 1].min()),
            float(v[:, 0].max()),
            float(v[:, 1].max()),
        )

    @property
    def area(self) -> float:
        return Polygon(self.boundary).area

    def free_area(self) -> float:
        """Floor area not covered by static obstacles (overlaps counted twice: a lower bound)."""
        covered = 0.0
        for ob in self.obstacles:
            if isinstance(ob, Cylinder):
                covered += math.pi * ob.radius**2
            else:
                covered += Polygon(ob.polygon()).area
        for obj in self.objects:
            if isinstance(obj, MovableCylinder):
                covered += math.pi * obj.radius**2
            else:
                covered += obj.size[0] * obj.size[1]
        return max(0.0, self.area - covered)

    def scaled(self, s: float) -> Arena:
        """Every length scaled by s (positions, walls, zones; light intensity by s^2).

        Movable objects keep their size and only move with the floor; a scenario that
        wants as many objects per robot adds them itself. ``meta["scale"]`` accumulates
        the factor, for scenario measures that must scale too.
        """
        return dataclasses.replace(
            self,
            boundary=tuple(_sp(p, s) for p in self.boundary),
            obstacles=tuple(o.scaled(s) for o in self.obstacles),
            objects=tuple(o.scaled(s) for o in self.objects),
            lights=tuple(light.scaled(s) for light in self.lights),
            zones=tuple(z.scaled(s) for z in self.zones),
            start=(
                None
                if self.start is None
                else self.start.scaled(s)
                if isinstance(self.start, Rect)
                else tuple(r.scaled(s) for r in self.start)
            ),
            meta={**self.meta, "scale": self.meta.get("scale", 1.0) * s},
        )

    @property
    def start_regions(self) -> tuple[Rect, ...]:
        """The start regions as a tuple (empty when robots start anywhere)."""
        if self.start is None:
            return ()
        return (self.start,) if isinstance(self.start, Rect) else tuple(self.start)

    def validate(self) -> None:
        """Reject degenerate geometry with a message naming the element."""
        if len(self.boundary) < 3 or Polygon(self.boundary).area <= 0:
            raise ConfigError("arena.boundary", self.boundary, "a polygon with positive area")
        for i, ob in enumerate(self.obstacles):
            if isinstance(ob, Cylinder) and not ob.radius > 0:
                raise ConfigError(f"arena.obstacles[{i}].radius", ob.radius, "a number > 0 m")
            if isinstance(ob, Box) and not (ob.size[0] > 0 and ob.size[1] > 0):
                raise ConfigError(f"arena.obstacles[{i}].size", ob.size, "two numbers > 0 m")
            if isinstance(ob, Wall) and (ob.thickness <= 0 or ob.a == ob.b):
                raise ConfigError(f"arena.obstacles[{i}]", ob, "distinct ends, thickness > 0 m")
        for i, obj in enumerate(self.objects):
            if obj.mass <= 0 or obj.friction < 0:
                raise ConfigError(f"arena.objects[{i}]", obj, "mass > 0 kg and friction >= 0")
            if isinstance(obj, MovableCylinder) and not obj.radius > 0:
                raise ConfigError(f"arena.objects[{i}].radius", obj.radius, "a number > 0 m")
        for i, light in enumerate(self.lights):
            if not light.intensity >= 0:
                raise ConfigError(f"arena.lights[{i}].intensity", light.intensity, "a number >= 0")
        for i, z in enumerate(self.zones):
            if isinstance(z, ChargingStation):
                if z.capacity < 1:
                    raise ConfigError(f"arena.zones[{i}].capacity", z.capacity, "an integer >= 1")
                if not (z.radius > 0 and z.rate >= 0):
                    raise ConfigError(f"arena.zones[{i}]", z, "radius > 0 m and rate >= 0")
                if not z.reserve > 0:
                    raise ConfigError(f"arena.zones[{i}].reserve", z.reserve, "a number > 0 or inf")
                if not 0 <= z.regrow < math.inf:
                    raise ConfigError(f"arena.zones[{i}].regrow", z.regrow, "a number >= 0 s")
            if not 0.0 <= z.grey <= 1.0:
                raise ConfigError(f"arena.zones[{i}].grey", z.grey, "a grey level in [0, 1]")


def _sp(p: Point, s: float) -> Point:
    return (p[0] * s, p[1] * s)


def _box_corners(center: Point, size: tuple[float, float], angle: float) -> tuple[Point, ...]:
    cx, cy = center
    hw, hh = size[0] / 2, size[1] / 2
    c, s = math.cos(angle), math.sin(angle)
    pts = ((-hw, -hh), (hw, -hh), (hw, hh), (-hw, hh))
    return tuple((cx + c * x - s * y, cy + s * x + c * y) for x, y in pts)


def boundary_ccw(boundary: tuple[Point, ...]) -> np.ndarray:
    """Boundary vertices as an (n, 2) array in counter-clockwise order."""
    v = np.asarray(boundary, dtype=float)
    signed = np.dot(v[:, 0], np.roll(v[:, 1], -1)) - np.dot(v[:, 1], np.roll(v[:, 0], -1))
    return v if signed > 0 else v[::-1].copy()


def static_segments(
    arena: Arena, *, objects: bool = False
) -> tuple[np.ndarray, np.ndarray, np.ndarray, int]:
    """The arena's walls and obstacles as line segments and circles.

    The outer boundary's edges come first (counter-clockwise), then each box's or wall's
    edges, in the order of ``arena.obstacles``; cylinders are circles. With ``objects``
    the movable objects' start outlines follow (cylinders as circles, boxes as edges).

    Returns:
        (segs (S, 4) x0 y0 x1 y1, groups (S,) one id per boundary edge and per polygon,
        circles (C, 3) x y r, number of boundary edges).
    """
    segs: list[tuple[float, float, float, float]] = []
    groups: list[int] = []
    circles: list[tuple[float, float, float]] = []
    v = boundary_ccw(arena.boundary)
    for k in range(len(v)):
        a, b = v[k], v[(k + 1) % len(v)]
        segs.append((a[0], a[1], b[0], b[1]))
        groups.append(k)
    polys: list[tuple[Point, ...]] = []
    for ob in arena.obstacles:
        if isinstance(ob, Cylinder):
            circles.append((ob.center[0], ob.center[1], ob.radius))
        else:
            polys.append(ob.polygon())
    for obj in arena.objects if objects else ():
        if isinstance(obj, MovableCylinder):
            circles.append((obj.center[0], obj.center[1], obj.radius))
        else:
            polys.append(_box_corners(obj.center, obj.size, obj.angle))
    for g, poly in enumerate(polys, start=len(v)):
        for k in range(len(poly)):
            a, b = poly[k], poly[(k + 1) % len(poly)]
            segs.append((a[0], a[1], b[0], b[1]))
            groups.append(g)
    return (
        np.array(segs, dtype=np.float64).reshape(-1, 4),
        np.array(groups, dtype=np.int64),
        np.array(circles, dtype=np.float64).reshape(-1, 3),
        len(v),
    )

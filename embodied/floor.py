"""Floor zones under each robot: powered floor, charging stations and coloured patches.

:class:`Floor` flattens the arena's zones into arrays once; :meth:`Floor.under` tells, for
every robot centre at once, the grey level of the floor (for the ground sensor), whether
it stands on powered floor and which charging station, if any, it stands in. Zones later
in ``arena.zones`` lie on top for the grey level.
"""

from __future__ import annotations

import numpy as np

from embodied.arena import Arena, ChargingStation, Circle, Patch, Polygon, PoweredFloor, Rect
from embodied.geometry import point_in_polygon
from embodied.jit import kernel

__all__ = ["KIND_PATCH", "KIND_POWERED", "KIND_STATION", "Floor"]

KIND_PATCH, KIND_POWERED, KIND_STATION = 0, 1, 2


class Floor:
    """Arrays describing the floor zones of an arena."""

    def __init__(self, arena: Arena) -> None:
        z = len(arena.zones)
        self.base_grey = float(arena.floor_grey)
        self.shape = np.zeros(z, dtype=np.int64)
        self.par = np.zeros((z, 4))
        self.poly_start = np.zeros(z + 1, dtype=np.int64)
        polys: list[tuple[float, float]] = []
        self.grey = np.zeros(z)
        self.kind = np.zeros(z, dtype=np.int64)
        self.station_of_zone = np.full(z, -1, dtype=np.int64)
        stations = []
        for k, zone in enumerate(arena.zones):
            shape = zone.shape
            if isinstance(shape, Rect):
                self.shape[k] = 0
                self.par[k] = (shape.x0, shape.y0, shape.x1, shape.y1)
            elif isinstance(shape, Circle):
                self.shape[k] = 1
                self.par[k, :3] = (shape.cx, shape.cy, shape.r)
            elif isinstance(shape, Polygon):
                self.shape[k] = 2
                polys.extend(shape.vertices)
            self.poly_start[k + 1] = len(polys)
            self.grey[k] = zone.grey
            if isinstance(zone, PoweredFloor):
                self.kind[k] = KIND_POWERED
            elif isinstance(zone, ChargingStation):
                self.kind[k] = KIND_STATION
                self.station_of_zone[k] = len(stations)
                stations.append(zone)
            elif isinstance(zone, Patch):
                self.kind[k] = KIND_PATCH
        self.poly = np.array(polys, dtype=np.float64).reshape(-1, 2)
        self.stations = tuple(stations)
        self.station_capacity = np.array([s.capacity for s in stations], dtype=np.int64)
        self.station_rate = np.array([s.rate for s in stations], dtype=np.float64)
        self.station_full = np.array([s.reserve for s in stations], dtype=np.float64)
        self.station_regrow = np.array([s.regrow for s in stations], dtype=np.float64)
        #: True if some station holds a finite reserve (it can run empty)
        self.stations_limited = bool(np.isfinite(self.station_full).any())
        self.station_center = np.array([s.center for s in stations], dtype=np.float64).reshape(
            -1, 2
        )
        # zones of room q: room_zones[q] .. room_zones[q + 1] - 1 (one room, every zone,
        # unless a batch of replicates splits the floor: embodied.batch)
        self.room_zones = np.array([0, z], dtype=np.int64)

    @property
    def n_stations(self) -> int:
        return len(self.stations)

    def under(
        self, pos: np.ndarray, grey: np.ndarray, powered: np.ndarray, station: np.ndarray
    ) -> None:
        """Fill (N,) grey level, powered-floor flag and station index (-1: none)."""
        floor_under(
            pos,
            self.shape,
            self.par,
            self.poly_start,
            self.poly,
            self.grey,
            self.kind,
            self.station_of_zone,
            self.base_grey,
            grey,
            powered,
            station,
            np.zeros(len(pos), dtype=np.int64),
            np.array([0, len(self.shape)], dtype=np.int64),
        )


@kernel
def floor_under(
    pos,
    shape,
    par,
    poly_start,
    poly,
    zgrey,
    kind,
    station_of_zone,
    base_grey,
    out_grey,
    out_powered,
    out_station,
    room,
    room_zones,
):  # pragma: no cover
    """Kernel of :meth:`Floor.under`; a point on a zone's edge counts as inside.

    Robot i is tested against the zones of its room (``room`` (N,), ``room_zones``
    (R + 1,) as :attr:`Floor.room_zones`) only.
    """
    n = pos.shape[0]
    for i in range(n):
        x = pos[i, 0]
        y = pos[i, 1]
        g = base_grey
        powered = False
        st = -1
        q = room[i]
        for k in range(room_zones[q], room_zones[q + 1]):
            s = shape[k]
            if s == 0:
                inside = par[k, 0] <= x <= par[k, 2] and par[k, 1] <= y <= par[k, 3]
            elif s == 1:
                dx = x - par[k, 0]
                dy = y - par[k, 1]
                inside = dx * dx + dy * dy <= par[k, 2] * par[k, 2]
            else:
                inside = point_in_polygon(x, y, poly, poly_start[k], poly_start[k + 1])
            if inside:
                g = zgrey[k]
                if kind[k] == 1:
                    powered = True
                elif kind[k] == 2:
                    st = station_of_zone[k]
        out_grey[i] = g
        out_powered[i] = powered
        out_station[i] = st

"""The scenarios' external measures against plain numpy references.

The evaluators run after every step, so they are written for speed (sums and counts
instead of ``mean()``, cached geometry, in-place updates). The references below are the
straightforward formulas they replaced; every row must be the same, bit for bit.
"""

from __future__ import annotations

import numpy as np
import pytest

from embodied.items import find_items
from embodied.scenario import get_scenario
from scenarios.navigation import SpeedNearObstacles
from scenarios.phototaxis import LampMeasures
from scenarios.survival import Population
from scenarios.wandering import SquaresVisited


class LampReference(LampMeasures):
    def _distance(self, world):
        return np.linalg.norm(world.pos - np.array(world.arena.lights[0].position), axis=1)

    def step(self, world):
        s = world.arena.meta.get("scale", 1.0)
        d = self._distance(world)
        if self.armed is None:
            self.armed = d > self.far * s
        hit = self.armed & (d < self.near * s)
        self.count += int(hit.sum())
        self.armed = (self.armed & ~hit) | (d > self.far * s)

    def row(self, world):
        d = self._distance(world)
        s = world.arena.meta.get("scale", 1.0)
        minutes = max(world.step_index - self.since, 1) * world.dt / 60.0
        rate = self.count / world.n / minutes
        self.count, self.since = 0, world.step_index
        return {
            "external_mean_lamp_distance": float(d.mean()),
            "external_near_fraction": float((d < self.near * s).mean()),
            "external_arrivals_per_min": rate,
        }


class SquaresReference(SquaresVisited):
    def step(self, world):
        x0, y0, x1, y1 = world.arena.bounds
        sq = self.square
        nx, ny = int(np.ceil((x1 - x0) / sq)), int(np.ceil((y1 - y0) / sq))
        if self.visited is None:
            self.visited = np.zeros((world.n, nx * ny), dtype=bool)
            self.start = world.step_index - 1
        ix = np.clip(((world.pos[:, 0] - x0) / sq).astype(int), 0, nx - 1)
        iy = np.clip(((world.pos[:, 1] - y0) / sq).astype(int), 0, ny - 1)
        self.visited[np.arange(world.n), iy * nx + ix] = True
        if world.step_index - self.start >= self.window:
            frac = self.visited.mean(axis=1)
            self.last = (float(frac.mean()), float(frac.max()))
            self.visited[:] = False
            self.start = world.step_index


class SpeedReference(SpeedNearObstacles):
    def step(self, world):
        gap = world.sensors.gap
        cs = np.column_stack([np.cos(world.heading), np.sin(world.heading)])
        v = np.einsum("ij,ij->i", world.vel, cs) / world.cfg.robot.max_speed
        near = world.alive & (gap < self.near)
        free = world.alive & (gap > self.free)
        self.sums += (v[near].sum(), near.sum(), v[free].sum(), free.sum())


class PopulationReference(Population):
    def _now(self, world):
        alive = world.alive
        since = self.since if self.since is not None else np.zeros(world.n)
        t = np.where(alive, world.time - since, 0.0)
        life = float(t[alive].mean()) if alive.any() else 0.0
        on = alive & (world.station >= 0)
        return np.array([alive.mean(), on.mean(), life, t.mean()])

    def step(self, world):
        if self.since is None:
            self.since = np.zeros(world.n)
        self.since[~world.alive] = world.time
        self.sums += self._now(world)
        self.count += 1
        if self.food:
            items = find_items(world)
            self.eaten += int(items.picked.sum())
            self.alive_steps += int(world.alive.sum())
            self.present += float(items.present.mean())
        if self.limited:
            self.lit += float((world.station_reserve > 0.0).mean())


FOOD = {
    "task.source": "food",
    "controller.inputs": ["ir", "items", "battery"],
    "task.food_items": 60,
    "energy.idle_drain": 5.0,
}

CASES = {
    "phototaxis": ("phototaxis", LampMeasures, LampReference, {}),
    "phototaxis, 60 robots, batteries": (
        "phototaxis",
        LampMeasures,
        LampReference,
        {"robots.count": 60, "energy.enabled": True},
    ),
    "wandering": ("wandering", SquaresVisited, SquaresReference, {"task.window": 20.0}),
    "navigation": ("navigation", SpeedNearObstacles, SpeedReference, {}),
    "survival, stations": ("survival", Population, PopulationReference, {}),
    "survival, stations that run empty": (
        "survival",
        Population,
        PopulationReference,
        {"task.station_reserve": 400.0},
    ),
    "survival, food": ("survival", Population, PopulationReference, FOOD),
}


@pytest.mark.parametrize("case", list(CASES))
def test_every_row_equals_the_plain_numpy_reference(case):
    name, fast, slow, over = CASES[case]
    sc = get_scenario(name)
    cfg = sc.config({"run.seed": 3, "run.steps": 1500, **over})
    world = sc.world(cfg)
    a, b = fast(cfg), slow(cfg)
    rows = []
    for step in range(1, 1501):
        world.step()
        a.step(world)
        b.step(world)
        if step % 50 == 0:
            got, want = a.row(world), b.row(world)
            assert got.keys() == want.keys()
            # repr: the same float bit for bit (NaN equal to NaN, -0.0 apart from 0.0)
            assert {k: repr(v) for k, v in got.items()} == {k: repr(v) for k, v in want.items()}
            rows.append(got)
    assert len(rows) == 30
    for key in rows[0]:  # the run exercises every measure: none is the same all along
        assert len({repr(r[key]) for r in rows}) > 1, key

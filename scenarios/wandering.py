"""Wandering: cover as much floor as possible (Miglino, Lund & Nolfi 1995).

A 2.6 x 2.6 m arena of 10 cm squares: the central 20 x 20 squares are white, the
outer three rows black, so a robot's ground sensor tells it when it nears the wall. A
perceptron with recurrent outputs reads the 6 front and 2 rear IR sensors and the ground
sensor. Each robot's performance is what it can know of its own coverage: the rate at
which its dead-reckoned odometry enters 10 cm cells it has not visited in the last 50 s
(``performance.measure = coverage``, 60 cells per 50 s counting 1); odometry drifts with
wheel noise and slips when the robot is blocked, as on a real robot. That rate feeds
PGTA's virtual energy (``performance.route = energy``: ``e += (0.1 m - 0.06) dt``), so a
robot whose coverage rate stays above 0.6 climbs to energy 1 and stops accepting genes,
and one that covers nothing falls to 0 within 17 s; a send floor of 0.1 keeps a
population whose energies are all 0 sending (docs/energy-sweep.md chose these values).
Cells do not count while the robot's highest IR reading is above 0.8
(``performance.coverage_blocked``): without that guard evolution found that robots
pressed against a wall or each other, wheels spinning, "visit" new cells on their
odometry at full rate, and only the external measure showed it (docs/results.md).

External measure (Miglino's): ``external_squares_visited``, the mean fraction of the
arena's 676 true squares each robot visited during the last complete window of
``task.window`` seconds (their trials; best evolved brains visited slightly over half
of the squares), and ``external_best_squares_visited``, the best robot's fraction.

How this differs from the original: one Khepera, evaluated in 10 trials from random
starts; here 10 robots share the arena (others are obstacles) and evolve continuously;
windows of the external measure play the role of trials.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from embodied import Arena, Patch, Rect
from embodied.cli import scenario_main
from embodied.config import Config, param
from embodied.scenario import BRAITENBERG, Evaluator, Scenario
from embodied.world import World


@dataclass(frozen=True)
class Task:
    side: float = param(2.6, unit="m", lo=0.5, doc="arena side for 10 robots")
    border: float = param(0.3, unit="m", lo=0.0, doc="width of the black border")
    square: float = param(0.1, unit="m", lo=0.01, doc="floor square size")
    window: float = param(100.0, unit="s", lo=1.0, doc="external: length of one trial window")


def arena(cfg: Config) -> Arena:
    t = cfg.task
    s, b = t.side, t.border
    white = Patch(Rect(b, b, s - b, s - b), grey=1.0)
    return Arena.rectangle(s, s, zones=(white,), floor_grey=0.0)


class SquaresVisited(Evaluator):
    """Fraction of the arena's true squares each robot entered, per trial window."""

    def __init__(self, cfg: Config) -> None:
        self.square = cfg.task.square
        self.window = max(1, round(cfg.task.window / cfg.run.dt))
        self.visited: np.ndarray | None = None
        self.start = 0
        self.last = (float("nan"), float("nan"))
        self._arena: Any = None

    def _grid(self, world: World) -> None:
        """The arena's squares (columns, rows, origin) and each robot's row index in
        :attr:`visited`, worked out once per arena (this runs every step)."""
        self._arena = world.arena
        x0, y0, x1, y1 = world.arena.bounds
        sq = self.square
        self._nx, self._ny = int(np.ceil((x1 - x0) / sq)), int(np.ceil((y1 - y0) / sq))
        self._origin = np.array([x0, y0])
        self._top = np.array([self._nx - 1, self._ny - 1])
        self._robots = np.arange(world.n)

    def step(self, world: World) -> None:
        if world.arena is not self._arena:
            self._grid(world)
        if self.visited is None:
            self.visited = np.zeros((world.n, self._nx * self._ny), dtype=bool)
            self.start = world.step_index - 1
        q = ((world.pos - self._origin) / self.square).astype(int)
        np.minimum(np.maximum(q, 0, out=q), self._top, out=q)
        self.visited[self._robots, q[:, 1] * self._nx + q[:, 0]] = True
        if world.step_index - self.start >= self.window:
            frac = self.visited.mean(axis=1)
            self.last = (float(frac.mean()), float(frac.max()))
            self.visited[:] = False
            self.start = world.step_index

    def row(self, world: World) -> dict[str, float]:
        return {
            "external_squares_visited": self.last[0],
            "external_best_squares_visited": self.last[1],
        }

    def state_dict(self) -> dict[str, Any]:
        v = None if self.visited is None else self.visited.copy()
        return {"visited": v, "start": self.start, "last": self.last}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        self.visited, self.start, self.last = state["visited"], state["start"], state["last"]


SCENARIO = Scenario(
    name="wandering",
    summary="cover the floor of a 2.6 m arena of 10 cm squares (Miglino, Lund & Nolfi 1995)",
    arena=arena,
    reference_robots=10,
    task=Task,
    evaluator=SquaresVisited,
    defaults={
        "robots.count": 10,
        "run.steps": 40_000,
        "controller.kind": "perceptron",
        "controller.inputs": ["ir", "ground"],
        "performance.measure": "coverage",
        "performance.cell": 0.1,
        "performance.window": 50.0,
        "performance.coverage_cells": 60,
        "performance.coverage_blocked": 0.8,
        "performance.initial": 0.0,
        "performance.route": "energy",
        "performance.gain": 0.1,
        "performance.decay": 0.06,
        "exchange.protocol": "pgta",
        "exchange.send_floor": 0.1,
        "exchange.range": 0.3,
        "exchange.rate": 0.5,
        "mutation.sigma": 0.1,
        "energy.enabled": False,
    },
    baseline=BRAITENBERG,
    score=("external_squares_visited", True),
    doc=__doc__ or "",
)

if __name__ == "__main__":
    scenario_main(SCENARIO)

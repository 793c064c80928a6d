"""Straight line: the smallest possible embodied-evolution run (the ERSim example).

Each genome is two genes, the constant left and right wheel commands in [-1, 1]; no
sensors are read. A robot is rewarded for driving fast and straight, from its own
sensing: ``forward ground speed * (1 - |left - right| / 2)`` (the optical floor sensor
reads zero while the robot is blocked), and its performance is the running mean over
20 s. Gene transfer is PGTA, with a send floor of 0.1 as in every PGTA scenario (a
population whose performances are all 0 still sends). ``external_wheel_error`` is the
mean distance of the genomes from (1, 1) (full speed straight ahead) and
``external_mean_speed`` the true mean ground speed in m/s. Measured over 10 seeds
(docs/results.md), the population does not converge to (1, 1) within the default 5,000
steps: in this walled arena a robot driving straight soon stands against a wall, where
its floor sensor reads no speed.

How this differs from the original: ERSim scores the distance one robot moves along x
in a trial; 10 robots in a shared 2 x 2 m arena bump into walls and each other, so the
embodied reward is forward speed and straightness instead.
"""

from __future__ import annotations

import numpy as np

from embodied import Arena
from embodied.cli import scenario_main
from embodied.config import Config
from embodied.performance import Percepts
from embodied.scenario import Evaluator, Scenario
from embodied.world import World


def arena(cfg: Config) -> Arena:
    return Arena.rectangle(2.0, 2.0)


def reward(cfg: Config):
    def straight(p: Percepts) -> np.ndarray:
        turn = np.abs(p.commands[:, 0] - p.commands[:, 1]) / 2
        return np.clip(p.speed, 0.0, 1.0) * (1.0 - turn)

    return straight


class Wheels(Evaluator):
    def __init__(self, cfg: Config) -> None:
        pass

    def row(self, world: World) -> dict[str, float]:
        err = np.linalg.norm(world.genome - 1.0, axis=1).mean()
        speed = np.linalg.norm(world.vel, axis=1).mean()
        return {"external_wheel_error": float(err), "external_mean_speed": float(speed)}


SCENARIO = Scenario(
    name="straight_line",
    summary="two constant wheel genes rewarded for driving straight (the ERSim example; "
    "they do not converge to it here, see docs/results.md)",
    arena=arena,
    reference_robots=10,
    reward=reward,
    evaluator=Wheels,
    defaults={
        "robots.count": 10,
        "run.steps": 5_000,
        "controller.kind": "constant",
        "controller.inputs": [],
        "performance.measure": "reward",
        "performance.window": 20.0,
        "performance.initial": 0.0,
        "exchange.protocol": "pgta",
        "exchange.range": 0.4,
        "exchange.rate": 0.5,
        "exchange.send_floor": 0.1,
        "mutation.sigma": 0.1,
        "energy.enabled": False,
    },
    score=("external_mean_speed", True),
    doc=__doc__ or "",
)

if __name__ == "__main__":
    scenario_main(SCENARIO)

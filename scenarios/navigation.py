"""Navigation and obstacle avoidance in a looping corridor (Floreano & Mondada 1994).

Robots drive around a 0.3 m wide rectangular loop with a few obstacles in it. Each robot
scores itself every step with Floreano & Mondada's ``Phi = V (1 - sqrt(dv)) (1 - i)``,
computed from its own wheel encoders (V forward speed, dv speed difference) and IR
sensors (i, the highest reading), so fast, straight motion far from obstacles scores
best; a backward step scores negative Phi (``performance.phi_backward = negative``: with
a backward step scoring 0, evolution found robots that reverse their wheels every step
and go nowhere). Phi feeds PGTA's virtual energy (``performance.route = energy``,
``e += (0.1 Phi - 0.015) dt``), so a robot whose Phi stays above 0.15 climbs to energy 1
and one that does nothing falls to 0 within 67 s. (The running mean of Phi that this
scenario used before stays near 0.4 even for the hand-designed vehicle, so good robots
kept accepting most genes they heard.) Robots accept with ``(1 - e)^4`` and send with
``rate * max(e, 0.1)``; docs/energy-sweep.md chose these values. A perceptron with
recurrent outputs reads the 8 IR sensors; PGTA spreads genes between robots that meet in
the corridor.

Floreano & Mondada observed that good evolved robots slow to about three quarters of full
speed near obstacles. The external measures test that here with the true geometry:
``external_speed_near`` is the mean ground speed along the heading (fraction of top
speed, negative while robots back away, as early controllers often do) of robots whose
body is within 2 cm of a wall, obstacle or robot, ``external_speed_free`` of robots more
than 6 cm from anything, and ``external_speed_ratio`` their ratio, NaN for an interval in
which no robot was near or none was free, or the free speed was not positive
(docs/results.md says what we find).

How this differs from the original: one real Khepera evolved with a generational GA over
about 60 hours; here 10 robots share the loop (``--robots`` widens and lengthens it to keep
the density) and evolve by gene transfer only. Other robots are obstacles too.

odNEAT (Silva, Urbano, Correia & Christensen 2015), whose experiments include this task
(integrated navigation and obstacle avoidance): ``--set exchange.protocol=odneat --set
controller.kind=neat``. Every robot then starts from the same perceptron (the 8 IR
inputs and a bias to both wheels) and evolves weights and topology inside its own
population of NEAT genomes; its virtual energy changes by ``2 (Phi - 0.5)`` per step
(unsigned Phi). docs/odneat.md compares it with PGTA and task-driven mEDEA here.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from embodied import Arena, Box, Cylinder
from embodied.cli import scenario_main
from embodied.config import Config, ConfigError, param
from embodied.scenario import BRAITENBERG, Evaluator, Scenario
from embodied.world import World


@dataclass(frozen=True)
class Task:
    width: float = param(2.0, unit="m", lo=0.5, doc="outer width of the loop for 10 robots")
    height: float = param(1.4, unit="m", lo=0.5, doc="outer height of the loop")
    corridor: float = param(0.3, unit="m", lo=0.08, doc="corridor width")
    near: float = param(0.02, unit="m", lo=0.0, doc="external: gap counted as near an obstacle")
    free: float = param(0.06, unit="m", lo=0.0, doc="external: gap counted as free space")


def arena(cfg: Config) -> Arena:
    t = cfg.task
    w, h, c = t.width, t.height, t.corridor
    if 2 * c >= min(w, h):
        raise ConfigError("task.corridor", c, f"less than half of task.height ({h:g} m)")
    island = Box((w / 2, h / 2), (w - 2 * c, h - 2 * c))
    obstacles = (
        island,
        Cylinder((w * 0.3, c / 2), 0.03),
        Cylinder((w - c / 2, h * 0.55), 0.03),
        Box((w * 0.65, h - c / 2), (0.05, 0.05), 0.4),
        Cylinder((c / 2, h * 0.4), 0.025),
    )
    return Arena.rectangle(w, h, obstacles=obstacles)


class SpeedNearObstacles(Evaluator):
    """Mean true ground speed near obstacles and in free space (fractions of top speed)."""

    def __init__(self, cfg: Config) -> None:
        self.near, self.free = cfg.task.near, cfg.task.free
        self.sums = np.zeros(4)  # speed near, count near, speed free, count free

    def step(self, world: World) -> None:
        gap = world.sensors.gap  # true geometry from this step's sensing, not a reading
        h, vel = world.heading, world.vel
        # the ground speed along the heading: the einsum over (cos, sin) rows this was
        # computed with gives the same sums, without building the rows
        v = vel[:, 0] * np.cos(h)
        v += vel[:, 1] * np.sin(h)
        v /= world.cfg.robot.max_speed
        near = world.alive & (gap < self.near)
        free = world.alive & (gap > self.free)
        self.sums += (
            v[near].sum(),
            int(np.count_nonzero(near)),
            v[free].sum(),
            int(np.count_nonzero(free)),
        )

    def row(self, world: World) -> dict[str, float]:
        sn, cn, sf, cf = self.sums
        near = sn / cn if cn else float("nan")
        free = sf / cf if cf else float("nan")
        self.sums[:] = 0.0
        ratio = near / free if cf and cn and free > 0 else float("nan")
        return {
            "external_speed_near": near,
            "external_speed_free": free,
            "external_speed_ratio": ratio,
        }

    def state_dict(self) -> dict:
        return {"sums": self.sums.copy()}

    def load_state_dict(self, state: dict) -> None:
        self.sums[:] = state["sums"]


SCENARIO = Scenario(
    name="navigation",
    summary="obstacle avoidance in a looping corridor, PGTA energy from Phi (Floreano & Mondada)",
    arena=arena,
    reference_robots=10,
    task=Task,
    evaluator=SpeedNearObstacles,
    defaults={
        "robots.count": 10,
        "run.steps": 40_000,
        "controller.kind": "perceptron",
        "controller.inputs": ["ir"],
        "performance.measure": "phi",
        "performance.route": "energy",
        "performance.gain": 0.1,
        "performance.decay": 0.015,
        "performance.phi_backward": "negative",
        "performance.window": 50.0,
        "performance.initial": 0.0,
        "exchange.protocol": "pgta",
        "exchange.range": 0.3,
        "exchange.rate": 0.5,
        "exchange.accept_exponent": 4.0,
        "exchange.send_floor": 0.1,
        "mutation.sigma": 0.1,
        "energy.enabled": False,
    },
    baseline=BRAITENBERG,
    score=("external_speed_free", True),
    doc=__doc__ or "",
)

if __name__ == "__main__":
    scenario_main(SCENARIO)

"""Phototaxis with probabilistic gene transfer (Watson, Ficici & Pollack, RAS 39(1), 2002).

A lamp hangs over the centre of a 2 x 2 m arena whose whole floor is powered, so batteries
never run down and only the task matters. Each robot keeps PGTA's virtual energy, which
rises with the task reward and decays at a constant rate (``performance.gain``,
``performance.decay``). Robots broadcast one gene at a time with probability
``exchange.rate`` times their energy, at least ``rate * 0.1`` (``exchange.send_floor``, so
that a population whose energies all reach 0 keeps sending), and accept with probability
``(1 - e)^4`` (``exchange.accept_exponent``; PGTA's own rule is ``1 - e``, exponent 1):
docs/energy-sweep.md chose these two values. A perceptron with recurrent outputs reads
the 8 IR and 2 light sensors. There is no other selection: the population improves only
through these local transfers.

The reward is judged by each robot from its own light sensors (``task.reward``):

``near`` (default)
    how close it is to the lamp: its brightest light reading, rescaled from
    ``task.rearm`` (0, about 0.35 m away) to 1 (under the lamp).
``arrival``
    1 for ``task.hold`` seconds after it arrives (a reading of ``task.arrive``, about
    0.2 m) after having been away: the brightest reading it remembers, fading over
    ``task.memory`` seconds, fell below ``task.rearm``. (A reward on the arrival step
    alone is worth ``gain * dt`` = 0.005 of virtual energy, gone in half a second of
    decay: every robot's energy stayed at zero, nobody sent, and nothing evolved.
    Holding it makes one arrival worth about 0.4.) A first version re-armed as soon as
    both sensors read low; evolution found that robots spinning next to the lamp
    "arrived" every turn, and only the external measure showed it. docs/results.md
    compares PGTA with no exchange on this reward.

External measures (recorded each interval, never given to the robots):
``external_mean_lamp_distance`` (m), ``external_near_fraction`` (robots within
``task.near`` of the lamp) and ``external_arrivals_per_min`` (true arrivals within
``task.near`` after having been beyond ``task.far``, per robot per minute).

How this differs from the original: Watson et al. evolved 8 real robots; here 20
simulated Khepera-like robots share the arena by default (``--robots`` scales the arena,
the lamp and these distances to keep the density). The original's reward details are
not reproduced; the two rewards above are our operationalisation. The acceptance
exponent 4 and the send floor are ours too; ``--set exchange.accept_exponent=1 --set
exchange.send_floor=0`` gives PGTA's published rules (docs/results.md runs both).

Hand-designed baseline: ``--set controller.kind=braitenberg --set exchange.protocol=none``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from embodied import Arena, Light, PoweredFloor, Rect
from embodied.cli import scenario_main
from embodied.config import Config, param
from embodied.performance import Percepts
from embodied.scenario import BRAITENBERG, Evaluator, Scenario
from embodied.world import World


@dataclass(frozen=True)
class Task:
    reward: str = param("near", choices=("near", "arrival"), doc="what earns virtual energy")
    arrive: float = param(0.95, lo=0.0, hi=1.0, doc="arrival: light reading that counts")
    rearm: float = param(0.3, lo=0.0, hi=0.99, doc="reading where the reward starts / re-arms")
    memory: float = param(
        5.0, unit="s", lo=0.0, lo_open=True, doc="arrival: time a bright reading is remembered"
    )
    hold: float = param(
        10.0, unit="s", lo=0.0, lo_open=True, doc="arrival: seconds of reward one arrival earns"
    )
    side: float = param(2.0, unit="m", lo=0.3, doc="arena side for 20 robots")
    intensity: float = param(0.04, lo=0.0, lo_open=True, doc="lamp reading at 1 m on axis")
    near: float = param(0.25, unit="m", lo=0.0, lo_open=True, doc="external: near the lamp")
    far: float = param(0.4, unit="m", lo=0.0, lo_open=True, doc="external: away from the lamp")


def arena(cfg: Config) -> Arena:
    s = cfg.task.side
    return Arena.rectangle(
        s,
        s,
        lights=(Light((s / 2, s / 2), cfg.task.intensity),),
        zones=(PoweredFloor(Rect(0.0, 0.0, s, s), grey=0.8),),
    )


def reward(cfg: Config):
    """Robot-local reward in [0, 1]; see the module docstring."""
    t = cfg.task
    fade = cfg.run.dt / t.memory

    def near(p: Percepts) -> np.ndarray:
        return np.clip((p.light.max(axis=1) - t.rearm) / (1.0 - t.rearm), 0.0, 1.0)

    def arrival(p: Percepts) -> np.ndarray:
        n = len(p.light)
        armed = p.memory.setdefault("armed", np.ones(n, dtype=bool))
        recent = p.memory.setdefault("recent", np.zeros(n))
        left = p.memory.setdefault("hold_left", np.zeros(n))
        top = p.light.max(axis=1)
        np.maximum(top, recent - fade, out=recent)
        hit = armed & (top >= t.arrive)
        armed &= ~hit
        armed |= recent < t.rearm
        left -= p.dt
        left[hit] = t.hold
        return (left > 0).astype(np.float64)

    return near if t.reward == "near" else arrival


class LampMeasures(Evaluator):
    """True distances to the lamp and arrivals (see the module docstring)."""

    def __init__(self, cfg: Config) -> None:
        self.near, self.far = cfg.task.near, cfg.task.far
        self.armed: np.ndarray | None = None
        self.count = 0
        self.since = 0
        self._arena: Any = None

    def _distance(self, world: World) -> np.ndarray:
        """Each robot's distance to the lamp (``np.linalg.norm``'s own formula, without
        its checks: this runs every step)."""
        if world.arena is not self._arena:
            self._arena = world.arena
            self._lamp = np.array(world.arena.lights[0].position)
            s = world.arena.meta.get("scale", 1.0)
            self._near, self._far = self.near * s, self.far * s
        x = world.pos - self._lamp
        x *= x
        return np.sqrt(np.add.reduce(x, axis=1))

    def step(self, world: World) -> None:
        d = self._distance(world)
        if self.armed is None:
            self.armed = d > self._far
        hit = self.armed & (d < self._near)
        self.count += int(np.count_nonzero(hit))
        self.armed ^= hit  # hit robots are armed: this disarms them
        self.armed |= d > self._far

    def row(self, world: World) -> dict[str, float]:
        d = self._distance(world)
        minutes = max(world.step_index - self.since, 1) * world.dt / 60.0
        rate = self.count / world.n / minutes
        self.count, self.since = 0, world.step_index
        return {
            "external_mean_lamp_distance": float(d.mean()),
            "external_near_fraction": float((d < self._near).mean()),
            "external_arrivals_per_min": rate,
        }

    def state_dict(self) -> dict[str, Any]:
        armed = None if self.armed is None else self.armed.copy()
        return {"armed": armed, "count": self.count, "since": self.since}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        self.armed, self.count, self.since = state["armed"], state["count"], state["since"]


SCENARIO = Scenario(
    name="phototaxis",
    summary="PGTA phototaxis to a lamp on a powered floor (Watson, Ficici & Pollack 2002)",
    arena=arena,
    reference_robots=20,
    task=Task,
    reward=reward,
    evaluator=LampMeasures,
    defaults={
        "robots.count": 20,
        "run.steps": 30_000,
        "controller.kind": "perceptron",
        "controller.inputs": ["ir", "light"],
        "performance.measure": "energy",
        "performance.gain": 0.05,
        "performance.decay": 0.01,
        "performance.initial": 0.2,
        "exchange.protocol": "pgta",
        "exchange.range": 0.35,
        "exchange.rate": 0.5,
        "exchange.accept_exponent": 4.0,
        "exchange.send_floor": 0.1,
        "mutation.sigma": 0.1,
        "energy.idle_drain": 0.1,
        "energy.motor_drain": 0.4,
        "energy.powered_rate": 1.0,
    },
    baseline=BRAITENBERG,
    score=("external_near_fraction", True),
    doc=__doc__ or "",
)

if __name__ == "__main__":
    scenario_main(SCENARIO)

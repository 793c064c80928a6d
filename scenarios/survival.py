"""Survival with mEDEA: batteries run down, charging stations serve few robots at once.

Environment-driven embodied evolution (Bredeche & Montanier, PPSN 2010), with the rules of
roborobo3's ``TemplateMedea`` (built on its ``TemplateEE`` controller; every rule and its
source are in :mod:`embodied.exchange.medea`). There is no task fitness at all:

* every step each alive robot broadcasts its genome to the robots within 0.25 m, which
  store one copy per (sender, sender's birth) (``TemplateEEController::broadcastGenome``,
  ``receiveGenome``);
* one generation clock for all (``stepEvolution``, ``gEvaluationTime`` = 400 steps, 40 s):
  at each boundary a robot with a non-empty store adopts one stored genome picked
  uniformly at random, mutated with a fixed sigma of 0.1 (genes in [-1, 1], reflected at
  the bounds), and empties its store (``loadNewGenome``, ``selectRandomGenome``,
  ``mutateGaussian``); a robot with an empty store stays inactive, mute but listening,
  until a later boundary finds a genome in its store;
* a robot whose battery runs out stops and goes mute, keeps its store and keeps listening
  (``TemplateMedeaAgentObserver::stepPre``); at the next boundary it restarts with a
  genome from its store and a battery at ``energy.initial``.

A battery lasts 10 s of life (capacity 100, drain 10 per second, also while charging), a
quarter of a generation, and a station charges 50 per second, so it refills an empty
battery in 2.5 s. A robot that never recharges is therefore alive for a quarter of each
generation and sends its genome for that quarter only; one that finds stations stays
alive and keeps sending: that is the selection pressure, and the only one.
docs/survival_sweep.py tried slower stations (20 and 15 per second), fewer places and a
longer generation; none did better, and rate 20, its pick on three seeds, met none of
the bars of docs/results.md with ten (docs/survival-sweep.md).

The arena (2 x 2 m for 40 robots) has eight charging stations on a 3 x 3 grid, dark floor
pads 0.12 m in radius (9 % of the floor) that charge at most four robots at a time (32
places for 40 robots). A perceptron with
recurrent outputs reads the 8 IR sensors, the ground sensor (stations are dark), the
battery level and a station sensor: distance and bearing to the nearest station centre
within 1 m (``station_near``, ``station_left``, ``station_ahead``; the closest-landmark
sensor of roborobo's TemplateEE, ``gSensoryInputs_landmarkTrackerMode = 1``).

Report: ``active_robots`` over time (metrics.csv) and the external measures, each the
mean over every step of the recording interval: ``external_alive_fraction``,
``external_on_station_fraction`` (robots alive and inside a station, over all robots;
chance is about the stations' 9 % of the floor), ``external_time_alive_s`` (the time
since each robot last stopped, battery death or inactivity, over all robots with a
stopped robot counting 0: it rises only if robots both live and live longer) and
``external_mean_lifetime_s`` (the same time over the alive robots only). The baseline is
the Braitenberg vehicle, which avoids obstacles and ignores the station sensor.

Food (``task.source = food``; ``FOOD`` holds the keys of the food condition):
energy that is consumed, as in Bredeche & Montanier (2010) and roborobo's energy items
(:mod:`embodied.items`): no stations; ``task.food_items`` items for 40 robots lie on the
floor (160 in ``FOOD``, 80 by default), an item is eaten by the first robot to touch it,
gives ``task.food_energy`` battery units (25, a quarter of a battery, as an item of
roborobo3's ``template_medea`` gives a quarter of ``gEnergyMax``) and regrows at a new
random place ``task.food_regrow`` s (10) later; ``FOOD`` also halves the drain (5 per
second: a battery lasts 20 s, half a generation). The robots read the IR sensors, a
4-sector food sensor (``items``, 0.5 m) and their battery.
A robot cannot live by staying anywhere, so a parked genome starves: harvesting has to
be sought. The on-station fraction is then replaced by ``external_harvest_per_robot_min``
(items eaten per alive robot per minute; battery harvested = that x
``task.food_energy``) and ``external_items_present`` (the food on the floor).
docs/survival_food_sweep.py chose the food setting (docs/survival-food-sweep.md); with
10 seeds the harvest rate and the time alive rise with intervals apart and frozen
evolved genomes outlive random ones and the vehicle (docs/results.md), none of which
stations that never empty achieve.

Stations that run empty (``task.station_reserve`` > 0; ``RESERVE`` holds the keys of
that condition): a station then holds that much charge, which the batteries it charges
use up; once empty it is dark for ``task.station_regrow`` s (its beacon off, so the
station sensor points at the nearest lit station; it gives nothing) and is then full
again (:class:`~embodied.arena.ChargingStation`). A robot parked on a station that
empties has one battery, 10 s, to find a lit one, so parking no longer keeps a random
genome alive: the energy points of Bredeche & Montanier, which are consumed and come
back, at fixed places a landmark sensor can find. ``external_stations_lit`` reports the
fraction of stations lit. docs/survival_reserve_sweep.py chose the setting
(docs/survival-reserve-sweep.md): 800 per station, dark 30 s; with 10 seeds the
on-station fraction and the time alive rise with intervals apart and frozen evolved
genomes keep more robots alive than random ones and the vehicle (docs/results.md).

How this differs from the original: mEDEA's demonstration used 200 robots with 18 sensors
in roborobo and "energy points" that are consumed; here 40 Khepera-like robots, stations
with capacities (or food items, ``task.source = food``), and physical contact.
``--robots 200`` scales arena, stations and food.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from embodied import Arena, ChargingStation
from embodied.cli import scenario_main
from embodied.config import Config, ConfigError, param
from embodied.items import Items, ItemSpec, find_items
from embodied.scenario import BRAITENBERG, Evaluator, Scenario, scale_for
from embodied.world import World


@dataclass(frozen=True)
class Task:
    side: float = param(2.0, unit="m", lo=0.5, doc="arena side for 40 robots")
    stations: int = param(8, lo=1, hi=64, doc="charging stations for 40 robots")
    station_radius: float = param(0.12, unit="m", lo=0.03, doc="station radius")
    station_capacity: int = param(4, lo=1, doc="robots a station charges at once")
    station_rate: float = param(50.0, unit="1/s", lo=0.0, doc="charge per second")
    station_reserve: float = param(
        0.0, lo=0.0, doc="battery charge a full station holds (0: it never empties)"
    )
    station_regrow: float = param(
        20.0,
        unit="s",
        lo=0.0,
        doc="time an emptied station stays dark before it is full again (task.station_reserve > 0)",
    )
    source: str = param(
        "stations",
        choices=("stations", "food"),
        doc="energy source: charging stations, or food items that are eaten and regrow elsewhere",
    )
    food_items: int = param(
        80, lo=1, hi=100_000, doc="food items for 40 robots (task.source = food)"
    )
    food_energy: float = param(
        25.0, lo=0.0, doc="battery an eaten item gives, capped at energy.capacity (food)"
    )
    food_regrow: float = param(
        10.0, unit="s", lo=0.0, doc="time an eaten item stays away before it regrows (food)"
    )
    food_radius: float = param(0.02, unit="m", lo=0.002, hi=0.5, doc="food item radius")
    food_sensor_range: float = param(
        0.5, unit="m", lo=0.0, lo_open=True, doc="food sensor range, body edge to item edge"
    )


#: The food condition (``task.source = food``): ``--set`` keys on top of this scenario's
#: defaults. The robots read food items instead of stations; the food is the setting
#: docs/survival_food_sweep.py chose (docs/survival-food-sweep.md): 4 items per robot
#: worth a quarter battery each, regrowing 10 s after they are eaten, and a battery that
#: lasts 20 s (half a generation).
FOOD: dict[str, object] = {
    "task.source": "food",
    "controller.inputs": ["ir", "items", "battery"],
    "task.food_items": 160,
    "task.food_energy": 25.0,
    "task.food_regrow": 10.0,
    "energy.idle_drain": 5.0,
}


#: Stations that run empty: ``--set`` keys on top of this scenario's defaults, the setting
#: docs/survival_reserve_sweep.py chose (docs/survival-reserve-sweep.md): a station holds
#: 800 (eight batteries) and is dark for 30 s once empty.
RESERVE: dict[str, object] = {"task.station_reserve": 800.0, "task.station_regrow": 30.0}


def arena(cfg: Config) -> Arena:
    t = cfg.task
    s = t.side
    if t.source == "food":  # the food keys are checked before any work starts
        if "station" in cfg.controller.inputs:
            raise ConfigError(
                "controller.inputs",
                list(cfg.controller.inputs),
                "groups without 'station' when task.source = food (there are no stations; "
                'the food sensor is \'items\': e.g. ["ir", "items", "battery"], as in '
                "scenarios/survival.py's FOOD keys)",
            )
        spec = food_spec(cfg)
        reach = cfg.robot.radius + t.food_radius
        side = s * scale_for(cfg, cfg.arena.reference_robots or SCENARIO.reference_robots)
        free = side * side - cfg.robots.count * math.pi * reach**2
        if spec.counts[0] * math.pi * t.food_radius**2 > 0.4 * max(free, 0.0):
            raise ConfigError(
                "task.food_items",
                t.food_items,
                f"food that fits on the free floor (at most 40 % of it; {spec.counts[0]} "
                f"items of radius {t.food_radius:g} m do not)",
            )
        return Arena.rectangle(s, s, floor_grey=0.9)
    count = t.stations
    if cfg.arena.scale_with_robots:  # as many stations per robot as at the design size
        count = max(1, round(t.stations * cfg.robots.count / SCENARIO.reference_robots))
    k = math.ceil(math.sqrt(count))
    spots = [((i + 0.5) * s / k, (j + 0.5) * s / k) for j in range(k) for i in range(k)]
    zones = tuple(
        ChargingStation(
            c,
            t.station_radius,
            rate=t.station_rate,
            capacity=t.station_capacity,
            grey=0.1,
            reserve=t.station_reserve or math.inf,
            regrow=t.station_regrow,
        )
        for c in spots[:count]
    )
    return Arena.rectangle(s, s, zones=zones, floor_grey=0.9)


def food_spec(cfg: Config) -> ItemSpec:
    """The food items of ``task.source = food``: one type, as many per robot as at the
    design size, worth ``task.food_energy`` of battery and no task reward."""
    t = cfg.task
    count = t.food_items
    if cfg.arena.scale_with_robots:
        ref = cfg.arena.reference_robots or SCENARIO.reference_robots
        count = max(1, round(count * cfg.robots.count / ref))
    return ItemSpec(
        counts=(count,),
        radius=t.food_radius,
        regrow=t.food_regrow,
        value=(0.0,),
        energy=(t.food_energy,),
        sectors=4,
        sensor_range=t.food_sensor_range,
    )


def processes(cfg: Config) -> list[Items]:
    return [Items(food_spec(cfg))] if cfg.task.source == "food" else []


class Population(Evaluator):
    """Alive fraction, robots on stations and time alive, averaged over every step of a
    recording interval.

    Averaged rather than sampled at the row's step: rows fall on generation boundaries,
    the very step at which mEDEA revives the robots that stored a genome, so a sample
    there counts every revived robot alive. ``external_mean_lifetime_s`` is the time since
    each alive robot last stopped (battery death or inactivity), over the alive robots;
    ``external_time_alive_s`` is the same time over all robots with a stopped robot
    counting 0, so that it rises only if robots both live and live longer (over the alive
    ones only, the parked survivors of the first generations make it long from the start).

    With food (``task.source = food``) there are no stations: the on-station fraction is
    replaced by ``external_harvest_per_robot_min``, the items eaten in the interval per
    alive robot per minute (items over the sum of alive robots times the step, in
    minutes; the battery harvested is that times ``task.food_energy``), and
    ``external_items_present``, the fraction of the food on the floor. With stations
    that run empty (``task.station_reserve`` > 0), ``external_stations_lit`` is the
    fraction of the stations holding charge.
    """

    KEYS = (
        "external_alive_fraction",
        "external_on_station_fraction",
        "external_mean_lifetime_s",
        "external_time_alive_s",
    )

    def __init__(self, cfg: Config) -> None:
        self.since: np.ndarray | None = None
        self.sums = np.zeros(len(self.KEYS))
        self.count = 0
        self.food = cfg.task.source == "food"
        self.eaten = 0  # items eaten in the interval
        self.alive_steps = 0  # sum over the interval's steps of the alive robots
        self.present = 0.0  # sum over the interval's steps of the fraction on the floor
        self.limited = cfg.task.source == "stations" and cfg.task.station_reserve > 0
        self.lit = 0.0  # sum over the interval's steps of the fraction of stations lit

    def _now(self, world: World) -> np.ndarray:
        """This step's four measures (this runs every step: sums and counts over ``n``
        instead of ``mean()``, which gives the same numbers with more overhead)."""
        alive, n = world.alive, world.n
        since = self.since if self.since is not None else np.zeros(n)
        t = np.where(alive, world.time - since, 0.0)
        k = int(np.count_nonzero(alive))
        life = float(np.add.reduce(t[alive]) / k) if k else 0.0
        on = int(np.count_nonzero(alive & (world.station >= 0)))
        return np.array([k / n, on / n, life, np.add.reduce(t) / n])

    def step(self, world: World) -> None:
        if self.since is None:
            self.since = np.zeros(world.n)
        self.since[~world.alive] = world.time
        self.sums += self._now(world)
        self.count += 1
        if self.food:
            items = find_items(world)
            self.eaten += int(items.picked.sum())
            self.alive_steps += int(np.count_nonzero(world.alive))
            self.present += int(np.count_nonzero(items.present)) / items.present.size
        if self.limited:
            reserve = world.station_reserve
            self.lit += int(np.count_nonzero(reserve > 0.0)) / reserve.size

    def row(self, world: World) -> dict[str, float]:
        vals = self.sums / self.count if self.count else self._now(world)
        out = {k: float(v) for k, v in zip(self.KEYS, vals, strict=True)}
        if self.food:
            del out["external_on_station_fraction"]
            minutes = self.alive_steps * world.dt / 60.0
            out["external_harvest_per_robot_min"] = self.eaten / minutes if minutes else 0.0
            out["external_items_present"] = (
                self.present / self.count if self.count else float(find_items(world).present.mean())
            )
        if self.limited:
            out["external_stations_lit"] = (
                self.lit / self.count if self.count else float((world.station_reserve > 0).mean())
            )
        self.sums[:] = 0.0
        self.count = 0
        self.eaten = self.alive_steps = 0
        self.present = self.lit = 0.0
        return out

    def state_dict(self) -> dict[str, Any]:
        return {
            "since": None if self.since is None else self.since.copy(),
            "sums": self.sums.copy(),
            "count": self.count,
            "eaten": self.eaten,
            "alive_steps": self.alive_steps,
            "present": self.present,
            "lit": self.lit,
        }

    def load_state_dict(self, state: dict[str, Any]) -> None:
        self.since = state["since"]
        self.sums = np.array(state.get("sums", np.zeros(len(self.KEYS))), dtype=float)
        self.count = int(state.get("count", 0))
        self.eaten = int(state.get("eaten", 0))
        self.alive_steps = int(state.get("alive_steps", 0))
        self.present = float(state.get("present", 0.0))
        self.lit = float(state.get("lit", 0.0))


def ignored(cfg: Config, keys: list[str]) -> list[str]:
    """Warnings for the task keys set that this configuration never reads: the stations'
    keys with food, the food's keys with stations, and the regrow time of stations that
    never empty."""
    t = cfg.task
    food = t.source == "food"
    out = []
    for k in keys:
        name = k.removeprefix("task.")
        if food and name.startswith("station"):
            out.append(f"{k} has no effect: task.source = food (there are no stations)")
        elif not food and name.startswith("food_"):
            out.append(f"{k} has no effect: task.source = stations (there is no food)")
        elif not food and name == "station_regrow" and t.station_reserve == 0:
            out.append(f"{k} has no effect: task.station_reserve = 0 (stations never empty)")
    return out


SCENARIO = Scenario(
    name="survival",
    summary="mEDEA with batteries and charging stations that serve few robots at once (and "
    "can be set to run empty), or food that is eaten and regrows (Bredeche 2010)",
    arena=arena,
    reference_robots=40,
    task=Task,
    processes=processes,
    evaluator=Population,
    defaults={
        "robots.count": 40,
        "run.steps": 40_000,
        "controller.kind": "perceptron",
        "controller.inputs": ["ir", "ground", "battery", "station"],
        "controller.weight_bound": 1.0,
        "performance.measure": "battery",
        "exchange.protocol": "medea",
        "exchange.range": 0.25,
        "exchange.listen_when_disabled": True,
        "exchange.medea.lifetime": 400,
        "mutation.bounds": "reflect",
        "sensors.station.range": 1.0,
        "energy.capacity": 100.0,
        "energy.initial": 1.0,
        "energy.idle_drain": 10.0,
        "energy.motor_drain": 0.0,
        "energy.revive_level": 0.2,
        "energy.powered_rate": 0.0,
        "record.receptions": "accepted",
    },
    baseline=BRAITENBERG,
    score=("external_alive_fraction", True),
    doc=__doc__ or "",
    ignored=ignored,
)

if __name__ == "__main__":
    scenario_main(SCENARIO)

"""Print the state hash after a short run for a broad set of configurations.

A refactoring of the step must leave every run bit for bit the same. Run this script on
the tree before the change and after it, and compare the outputs line by line::

    python benchmarks/state_hashes.py > before.txt
    ... change the code ...
    NUMBA_CACHE_DIR=$(mktemp -d) python benchmarks/state_hashes.py | diff before.txt -

Each line is ``name steps hash``: :func:`embodied.check.state_hash` of the world (every
state array and the step index) followed by a hash of the protocol's state (mEDEA's
stores, lifetimes), the message totals and every generator's state. The cases pin the
keys they test; the scenario cases use each scenario's defaults as they stand in the tree.
``resume`` runs half the steps, saves the world's state, restores it into a new world
(what a resume from a checkpoint does at its sync point) and runs the rest.
"""

from __future__ import annotations

import argparse
import hashlib
import pickle
import sys
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from embodied.check import state_hash
from embodied.scenario import get_scenario, registry
from embodied.world import World
from scenarios.survival import FOOD

PHOTOTAXIS_CASES: dict[str, dict[str, Any]] = {
    "pgta": {"exchange.protocol": "pgta"},
    "pgta-genome-loss-cap": {
        "exchange.transfer": "genome",
        "exchange.loss": 0.3,
        "exchange.max_heard": 1,
        "exchange.range": 0.4,
    },
    "pgta-cone-floor-accepted": {
        "exchange.cone": 1.0,
        "exchange.send_floor": 0.2,
        "record.receptions": "accepted",
    },
    "medea": {"exchange.protocol": "medea", "exchange.medea.lifetime": 40},
    "medea-energy": {
        "exchange.protocol": "medea",
        "exchange.medea.lifetime": 40,
        "energy.enabled": True,
        "exchange.loss": 0.2,
        "exchange.max_heard": 2,
    },
    "medea-robot-clock": {
        "exchange.protocol": "medea",
        "exchange.medea.lifetime": 30,
        "exchange.medea.clock": "robot",
    },
    "none": {"exchange.protocol": "none"},
    "ir-ray": {"sensors.ir.model": "ray"},
    "ir-enki": {"sensors.ir.model": "enki"},
    "ir-table": {"sensors.ir.model": "table"},
    "ir-none": {"sensors.ir.model": "none", "controller.inputs": ("light",)},
    "energy-on-drained": {
        "energy.enabled": True,
        "energy.powered_rate": 0.0,
        "energy.capacity": 2.0,
        "energy.message_drain": 0.01,
    },
    "energy-off": {"energy.enabled": False},
    "robots-block": {"exchange.robots_block": True},
    "own-channel-grid": {"exchange.range": 1.5},
    "noisy": {
        "motors.noise_sd": 0.1,
        "sensors.ir.noise_sd": 0.05,
        "sensors.light.noise_sd": 0.05,
        "sensors.ground.noise_sd": 0.05,
    },
    "crowd-100": {"robots.count": 100},
}

# navigation has obstacles, so line of sight matters there
NAVIGATION_BASE = {"exchange.send_floor": 0.5, "exchange.rate": 0.5}
NAVIGATION_CASES: dict[str, dict[str, Any]] = {
    "line-of-sight": {"exchange.line_of_sight": True, "exchange.range": 0.5},
    "no-line-of-sight": {"exchange.line_of_sight": False, "exchange.range": 0.5},
    "robots-block": {"exchange.robots_block": True, "exchange.range": 0.5},
    "medea-no-line-of-sight": {
        "exchange.protocol": "medea",
        "exchange.line_of_sight": False,
        "exchange.medea.lifetime": 40,
    },
}


# added after the first 31 lines, so that older outputs still compare line by line
OTHER_CASES: dict[str, tuple[str, dict[str, Any]]] = {
    "navigation:odneat": (
        "navigation",
        {
            "exchange.protocol": "odneat",
            "controller.kind": "neat",
            "exchange.odneat.maturation": 20,
        },
    ),
    "foraging:monee": (
        "foraging",
        {"exchange.protocol": "monee", "exchange.medea.lifetime": 40, "task.type_items": [5, 25]},
    ),
    "foraging:split": ("foraging", {"task.layout": "split", "task.regrow": 0.0}),
    "survival:food": ("survival", {**FOOD, "exchange.medea.lifetime": 40}),
    "box_pushing:respawn": ("box_pushing", {"task.respawn": True, "task.goal": 2.0}),
    "box_pushing:two-lamps": (
        "box_pushing",
        {
            "task.lamps": "alternate",
            "task.boxes": 12,
            "task.respawn": True,
            "task.switch": 3.0,
            "task.goal": 0.8,
            "task.fitness": "local_light_drive",
        },
    ),
    "survival:stations-run-empty": (
        "survival",
        {
            "task.station_reserve": 20.0,
            "task.station_regrow": 2.0,
            "energy.initial": 0.3,
            "exchange.medea.lifetime": 40,
        },
    ),
    "box_pushing:lanes": (
        "box_pushing",
        {
            "robots.count": 4,
            "task.lanes": 4,
            "task.width": 0.3,
            "task.boxes": 1,
            "task.lamps": "alternate",
            "task.respawn": True,
            "task.switch": 3.0,
            "task.goal": 0.8,
            "task.fitness": "local_push",
            "exchange.line_of_sight": False,
            "exchange.range": 2.0,
        },
    ),
}


def _extra_hash(world: World) -> str:
    """Protocol state, message totals and generator states."""
    h = hashlib.sha256()
    proto = world.protocol.state_dict()
    for k in sorted(proto):
        h.update(k.encode())
        h.update(np.ascontiguousarray(proto[k]).tobytes())
    h.update(repr((world.total_sent, world.total_heard, world.total_accepted)).encode())
    h.update(repr(sorted(world.streams.state().items())).encode())
    return h.hexdigest()[:16]


def _world(scenario: str, overrides: dict[str, Any]) -> World:
    sc = get_scenario(scenario)
    return sc.world(sc.config(overrides))


def _line(name: str, world: World) -> str:
    return f"{name} {world.step_index} {state_hash(world)[:32]} {_extra_hash(world)}"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=120, help="steps per case")
    args = ap.parse_args()
    steps = args.steps
    base = {"run.seed": 7, "robots.count": 20}
    for name in sorted(registry()):
        w = _world(name, {"run.seed": 7})
        for _ in range(steps):
            w.step()
        print(_line(f"scenario:{name}", w), flush=True)
    for name, over in PHOTOTAXIS_CASES.items():
        w = _world("phototaxis", base | over)
        for _ in range(steps):
            w.step()
        print(_line(f"phototaxis:{name}", w), flush=True)
    for name, over in NAVIGATION_CASES.items():
        w = _world("navigation", base | NAVIGATION_BASE | over)
        for _ in range(steps):
            w.step()
        print(_line(f"navigation:{name}", w), flush=True)
    for proto in ("pgta", "medea"):
        over = base | {"exchange.protocol": proto, "exchange.medea.lifetime": 40}
        w = _world("phototaxis", over)
        for _ in range(steps // 2):
            w.step()
        state = pickle.loads(pickle.dumps(w.state_dict(), protocol=pickle.HIGHEST_PROTOCOL))
        r = _world("phototaxis", over)
        r.load_state_dict(state)
        for _ in range(steps - steps // 2):
            r.step()
        print(_line(f"resume:{proto}", r), flush=True)
    for name, (scenario, over) in OTHER_CASES.items():
        w = _world(scenario, {"run.seed": 7} | over)
        for _ in range(steps):
            w.step()
        print(_line(name, w), flush=True)


if __name__ == "__main__":
    main()

"""The scenario contract: what a file in ``scenarios/`` declares, and the registry.

A scenario is a module in the ``scenarios`` package that defines ``SCENARIO``, a
:class:`Scenario`, and ends with ``if __name__ == "__main__": main(SCENARIO)`` so it runs
as a script. It declares:

* ``defaults``: configuration keys it sets differently from the library defaults;
* ``task``: a frozen dataclass of its own keys (``task.*``), or ``None``;
* ``arena(cfg)``: the arena at its design size for ``reference_robots`` robots (the
  runner scales it with ``robots.count`` when ``arena.scale_with_robots``);
* ``reward(cfg)``: optionally, a function of robot-local :class:`Percepts` giving each
  robot's task reward in [0, 1], the input to internal performance measures;
* ``inputs``: optionally, extra controller input groups computed from percepts;
* ``processes(cfg)``: optionally, the :class:`~embodied.world.Process` objects of the
  environment that change during the run (items that regrow), with their input groups;
* ``evaluator(cfg)``: optionally, an :class:`Evaluator` of external measures (true
  positions, object distances) for the metrics, validation and plots; they never reach
  the robots;
* ``baseline``: keys that turn the run into the scenario's hand-designed baseline;
* ``score``: the external measure that validation ranks by, and whether higher is better
  (or a function of the configuration giving them, where the measure depends on it).
"""

from __future__ import annotations

import importlib
import math
import pkgutil
import sys
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from types import ModuleType
from typing import Any

import numpy as np

from embodied.arena import Arena
from embodied.config import Config, ConfigError, build_config, ignored, load_toml
from embodied.performance import Percepts
from embodied.world import InputGroup, Process, World, check_inputs


def _check_package() -> None:
    """Refuse, in one sentence, an ``embodied`` that is a folder and not this package.

    Started in the folder that holds a clone of the repository (itself named
    ``embodied``, with no ``__init__.py``), Python takes that folder for a namespace
    package ahead of an editable install (setuptools' finder comes after it), so nothing
    of ``embodied/__init__.py`` exists and a scenario's ``from embodied import Arena``
    fails with "cannot import name 'Arena' from 'embodied' (unknown location)"."""
    pkg = sys.modules.get("embodied")
    if pkg is not None and getattr(pkg, "__file__", None) is None:
        where = ", ".join(getattr(pkg, "__path__", [])) or "a folder"
        raise ImportError(
            f"Python took {where} for the embodied package: a folder named embodied "
            "without __init__.py (a clone of the repository?) in the folder Python "
            "started in hides the installed package there; start Python in another "
            "folder (the clone itself works)"
        )


_check_package()

__all__ = ["Evaluator", "Scenario", "get_scenario", "registry", "scale_for"]

RewardFactory = Callable[[Config], Callable[[Percepts], np.ndarray]]


class Evaluator:
    """External measures of a run, from the world's true state.

    ``row(world)`` gives the ``external_*`` columns of one ``metrics.csv`` row;
    ``step(world)``, called after every step, lets a measure count events between rows.
    Whatever it keeps between calls belongs in ``state_dict`` so checkpoints hold it.
    """

    def step(self, world: World) -> None:
        """Observe one step (default: nothing)."""

    def row(self, world: World) -> dict[str, float]:
        """Measures for the interval that ends now."""
        return {}

    def state_dict(self) -> dict[str, Any]:
        return {}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        """Restore what :meth:`state_dict` returned."""


BRAITENBERG: Mapping[str, Any] = {"controller.kind": "braitenberg", "exchange.protocol": "none"}
"""The usual hand-designed baseline: a Braitenberg vehicle, no gene exchange."""


@dataclass(frozen=True)
class Scenario:
    """A runnable experiment; see the module docstring for the contract."""

    name: str
    summary: str
    arena: Callable[[Config], Arena]
    reference_robots: int
    defaults: Mapping[str, Any] = field(default_factory=dict)
    task: type | None = None
    reward: RewardFactory | None = None
    inputs: Mapping[str, InputGroup] = field(default_factory=dict)
    processes: Callable[[Config], Sequence[Process]] | None = None
    evaluator: Callable[[Config], Evaluator] | None = None
    baseline: Mapping[str, Any] = field(default_factory=dict)
    score: tuple[str, bool] | Callable[[Config], tuple[str, bool]] = ("internal_performance", True)
    doc: str = ""
    # warnings for task keys a user set that this configuration never reads
    ignored: Callable[[Config, Sequence[str]], list[str]] | None = None

    def config(
        self, overrides: Mapping[str, Any] | None = None, *, toml: str | None = None
    ) -> Config:
        """Resolve the configuration: library defaults, scenario defaults, a TOML file,
        then ``overrides`` (dotted keys). Raises :class:`ConfigError`."""
        data = load_toml(toml) if toml else {}
        flat = dict(self.defaults)
        base = build_config(flat, task_type=self.task)
        cfg = build_config(dict(overrides or {}), data=data, base=base, task_type=self.task)
        extra = dict(self.inputs)
        for proc in self.processes(cfg) if self.processes is not None else ():
            extra.update(proc.inputs)  # groups a process provides (foraging's items)
        check_inputs(cfg.controller.inputs, extra)  # as the world would, before any run
        return cfg

    def score_for(self, cfg: Config) -> tuple[str, bool]:
        """The measure validation ranks ``cfg``'s runs by, and whether higher is better."""
        return self.score(cfg) if callable(self.score) else self.score

    def warnings(self, cfg: Config, keys: Iterable[str]) -> list[str]:
        """One line per key the user set (dotted) that ``cfg`` never reads: the library's
        (:func:`~embodied.config.ignored`) and this scenario's (``ignored``). The arena is
        built first, so that a configuration the scenario refuses gets its one error
        (:class:`~embodied.config.ConfigError`) and no warnings before it; an
        ``arena.width`` or ``arena.height`` that the arena it builds does not have is one
        of those keys (the built-in scenarios size their arenas by their own keys)."""
        self.build_arena(cfg)
        keys = list(keys)
        own = self.ignored(cfg, keys) if self.ignored is not None else []
        return [*ignored(cfg, keys), *self._unread_size(cfg, keys), *own]

    def _unread_size(self, cfg: Config, keys: list[str]) -> list[str]:
        if "arena.width" not in keys and "arena.height" not in keys:
            return []
        x0, y0, x1, y1 = self.arena(cfg).bounds
        size = {"arena.width": x1 - x0, "arena.height": y1 - y0}
        return [
            f"{k} = {getattr(cfg.arena, k[6:]):g} has no effect: {self.name} builds its own "
            f"arena ({size['arena.width']:g} x {size['arena.height']:g} m before scaling; "
            "its task keys set it, see --list-config)"
            for k in ("arena.width", "arena.height")
            if k in keys and not math.isclose(size[k], getattr(cfg.arena, k[6:]))
        ]

    def build_arena(self, cfg: Config) -> Arena:
        """The arena for this configuration, scaled to keep the design density (an
        arena built for another design count says so in ``meta["reference_robots"]``)."""
        arena = self.arena(cfg)
        ref = (
            cfg.arena.reference_robots
            or arena.meta.get("reference_robots")
            or self.reference_robots
        )
        s = scale_for(cfg, ref)
        return arena if s == 1.0 else arena.scaled(s)

    def world(self, cfg: Config, **kwargs: Any) -> World:
        """Build the world of this scenario for a resolved configuration."""
        reward = self.reward(cfg) if self.reward is not None else None
        procs = self.processes(cfg) if self.processes is not None else ()
        return World(
            cfg,
            self.build_arena(cfg),
            reward=reward,
            input_groups=self.inputs,
            processes=procs,
            **kwargs,
        )


def scale_for(cfg: Config, reference: int) -> float:
    """Length factor keeping a scenario's density when robots.count differs from its
    design count ``reference`` (1 unless ``arena.scale_with_robots``)."""
    if not cfg.arena.scale_with_robots or reference <= 0:
        return 1.0
    return math.sqrt(cfg.robots.count / reference)


def _scenario_modules() -> list[ModuleType]:
    import scenarios

    mods = []
    for info in sorted(pkgutil.iter_modules(scenarios.__path__), key=lambda m: m.name):
        if not info.name.startswith("_"):
            mods.append(importlib.import_module(f"scenarios.{info.name}"))
    return mods


def registry() -> dict[str, Scenario]:
    """Every scenario in the ``scenarios`` package, by name."""
    out: dict[str, Scenario] = {}
    for mod in _scenario_modules():
        sc = getattr(mod, "SCENARIO", None)
        if isinstance(sc, Scenario):
            out[sc.name] = sc
    return out


def get_scenario(name: str) -> Scenario:
    """The scenario called ``name``; ConfigError listing the known ones otherwise."""
    reg = registry()
    if name not in reg:
        raise ConfigError("scenario", name, "one of " + ", ".join(sorted(reg)))
    return reg[name]

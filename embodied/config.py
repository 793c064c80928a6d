"""Typed, frozen configuration with validation, TOML loading and dotted-key overrides.

Every tunable of a run lives in one tree of frozen dataclasses rooted at :class:`Config`.
Each leaf is declared with :func:`param`, which records its unit, its allowed range or
choices and a one-line description; :func:`validate` walks the tree and rejects unknown
keys, wrong types, NaN/inf and out-of-range values with a :class:`ConfigError` that names
the dotted key, the offending value and what is allowed, before anything is built or
written.

Units are SI throughout: metres, seconds, radians, kilograms; energies in joule-like
"battery units" that only need to be consistent with each other.
"""

from __future__ import annotations

import dataclasses
import decimal
import importlib
import json
import math
import shlex
import tomllib
import typing
from collections.abc import Iterable, Iterator, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

__all__ = [
    "ArenaConfig",
    "Config",
    "ConfigError",
    "ControllerConfig",
    "EnergyConfig",
    "ExchangeConfig",
    "GroundConfig",
    "IRConfig",
    "LightConfig",
    "MedeaConfig",
    "MotorConfig",
    "MutationConfig",
    "PerformanceConfig",
    "RecordConfig",
    "RobotConfig",
    "RobotsConfig",
    "RunConfig",
    "SensorsConfig",
    "VizConfig",
    "build_config",
    "describe",
    "flatten",
    "load_toml",
    "param",
    "parse_set",
    "set_args",
]


class ConfigError(ValueError):
    """A configuration value is unknown, of the wrong type or out of range.

    The message is one line: ``key = value: what is allowed``. ``key`` is the dotted
    path (``exchange.range``) so a user can fix it with ``--set``; a boolean value is
    spelt as ``--set`` takes it (``true``, ``false``).
    """

    def __init__(self, key: str, value: Any, allowed: str) -> None:
        self.key = key
        self.value = value
        self.allowed = allowed
        shown = ("true" if value else "false") if isinstance(value, bool) else repr(value)
        super().__init__(f"{key} = {shown}: {allowed}")


def param(
    default: Any,
    *,
    unit: str = "",
    lo: float | None = None,
    hi: float | None = None,
    lo_open: bool = False,
    hi_open: bool = False,
    choices: tuple[str, ...] | str | None = None,
    doc: str = "",
) -> Any:
    """Declare a configuration leaf with its default, unit and allowed values.

    ``lo``/``hi`` bound numbers (and every element of a tuple of numbers); ``lo_open``
    and ``hi_open`` make the bound strict. ``choices`` restricts strings: a tuple, or
    ``"module:NAME"``, the keys of the registry ``NAME`` in that module (read when a
    value is checked, so a protocol or measure added to its registry is a choice too,
    and this module imports none of them).
    """
    meta = {
        "unit": unit,
        "lo": lo,
        "hi": hi,
        "lo_open": lo_open,
        "hi_open": hi_open,
        "choices": choices,
        "doc": doc,
    }
    if isinstance(default, list | tuple):
        value = tuple(default)
        return field(default_factory=lambda: value, metadata=meta)
    return field(default=default, metadata=meta)


# ----------------------------------------------------------------------------- sections


@dataclass(frozen=True)
class RunConfig:
    steps: int = param(3000, lo=0, doc="control steps to run")
    seed: int = param(0, lo=0, hi=2**63 - 1, doc="root seed of every random stream")
    dt: float = param(0.1, unit="s", lo=1e-6, hi=1.0, doc="control period")
    substeps: int = param(1, lo=1, hi=64, doc="physics substeps per control step")
    resync_every: int = param(
        10_000,
        lo=1,
        doc="steps between the points where the physics space is rebuilt from its own "
        "saved state; results depend on it, not on checkpoints or stops (a resume "
        "replays at most this many steps)",
    )


@dataclass(frozen=True)
class RobotsConfig:
    count: int = param(20, lo=1, hi=1_000_000, doc="number of robots in the arena")
    placement: str = param(
        "random", choices=("random", "grid"), doc="initial placement of the robots"
    )
    placement_margin: float = param(
        0.005, unit="m", lo=0.0, doc="minimum free gap between robots at placement"
    )


@dataclass(frozen=True)
class RobotConfig:
    """Body and drive of every robot (defaults: Khepera I, DESIGN.md section 4)."""

    model: str = param(
        "khepera", choices=("khepera", "epuck"), doc="preset for the other robot.* keys"
    )
    radius: float = param(0.0275, unit="m", lo=0.0, lo_open=True, hi=1.0, doc="body radius")
    wheel_base: float = param(
        0.053, unit="m", lo=0.0, lo_open=True, hi=2.0, doc="distance between wheels"
    )
    max_speed: float = param(
        0.14, unit="m/s", lo=0.0, lo_open=True, hi=10.0, doc="wheel speed at command 1"
    )
    mass: float = param(0.08, unit="kg", lo=0.0, lo_open=True, hi=100.0, doc="body mass")
    max_force: float = param(
        0.5, unit="N", lo=0.0, lo_open=True, doc="motor force limit (pushing strength)"
    )
    max_torque: float = param(
        0.02, unit="N m", lo=0.0, lo_open=True, doc="motor torque limit (turning strength)"
    )
    friction: float = param(0.3, lo=0.0, hi=5.0, doc="body surface friction coefficient")
    ir_angles: tuple[float, ...] = param(
        (1.274, 0.759, 0.201, -0.201, -0.759, -1.274, -2.923, 2.923),
        unit="rad",
        lo=-math.pi,
        hi=math.pi,
        doc="bearing of each IR sensor on the body edge (0 = ahead, ccw positive)",
    )
    light_angles: tuple[float, ...] = param(
        (0.785, -0.785), unit="rad", lo=-math.pi, hi=math.pi, doc="bearing of each light sensor"
    )


@dataclass(frozen=True)
class ArenaConfig:
    width: float = param(
        1.0, unit="m", lo=0.0, lo_open=True, hi=10_000.0,
        doc="arena width, for a scenario that reads it (built-in ones: by task keys)",
    )  # fmt: skip
    height: float = param(
        1.0, unit="m", lo=0.0, lo_open=True, hi=10_000.0,
        doc="arena height, for a scenario that reads it (as arena.width)",
    )  # fmt: skip
    scale_with_robots: bool = param(
        True, doc="scale the arena with robots.count to keep the scenario's density"
    )
    reference_robots: int = param(
        0, lo=0, doc="robot count the arena size is designed for (0: the scenario's default)"
    )
    wall_thickness: float = param(0.02, unit="m", lo=0.0, lo_open=True, doc="outer wall thickness")


@dataclass(frozen=True)
class IRConfig:
    model: str = param("ray", choices="embodied.sensors:IR_MODELS", doc="IR response model")
    range: float = param(
        0.04, unit="m", lo=0.0, lo_open=True, hi=5.0, doc="IR range measured from the body edge"
    )
    rays: int = param(3, lo=1, hi=32, doc="rays cast per sensor")
    aperture: float = param(
        0.2618, unit="rad", lo=0.0, hi=math.pi / 2, doc="half-angle between outer rays"
    )
    ray_a: float = param(
        4.8e-4, unit="m^2", lo=0.0, doc="Jakobi ray model: a in s = sum w_i (a/d_i^2 + b)"
    )
    ray_b: float = param(-0.30, doc="Jakobi ray model: constant b")
    enki_m: float = param(1200.0, lo=0.0, lo_open=True, doc="Enki response maximum (raw counts)")
    enki_x0: float = param(-0.009, unit="m", doc="Enki response x0")
    enki_c: float = param(7e-4, unit="m^2", lo=0.0, lo_open=True, doc="Enki response c")
    enki_depth: float = param(
        0.008, unit="m", lo=0.0, doc="Enki: sensor depth behind the body edge"
    )
    table_file: str = param(
        "",
        doc="lookup table of real readings for walls and boxes (default: the shipped "
        "Khepera wall table)",
    )
    table_cylinder_file: str = param(
        "",
        doc="lookup table for round objects and robots (default: table_file, else the "
        "shipped Khepera cylinder table)",
    )
    noise_sd: float = param(0.02, lo=0.0, hi=1.0, doc="Gaussian noise per reading")
    gain_sd: float = param(0.1, lo=0.0, hi=1.0, doc="per-robot per-sensor gain variation")
    offset_sd: float = param(0.01, lo=0.0, hi=1.0, doc="per-robot per-sensor offset variation")
    contact_gap: float = param(
        0.001, unit="m", lo=0.0, doc="gap under which the bumper reports contact"
    )


@dataclass(frozen=True)
class LightConfig:
    noise_sd: float = param(0.02, lo=0.0, hi=1.0, doc="Gaussian noise per reading")
    gain_sd: float = param(0.05, lo=0.0, hi=1.0, doc="per-robot per-sensor gain variation")
    min_distance: float = param(
        0.02, unit="m", lo=0.0, lo_open=True, doc="distance below which intensity saturates"
    )


@dataclass(frozen=True)
class GroundConfig:
    noise_sd: float = param(0.0, lo=0.0, hi=1.0, doc="Gaussian noise on the floor grey level")


@dataclass(frozen=True)
class StationSensorConfig:
    range: float = param(
        1.0, unit="m", lo=0.0, lo_open=True, doc="station sensor: reach to a station centre"
    )


@dataclass(frozen=True)
class SensorsConfig:
    ir: IRConfig = field(default_factory=IRConfig)
    light: LightConfig = field(default_factory=LightConfig)
    ground: GroundConfig = field(default_factory=GroundConfig)
    station: StationSensorConfig = field(default_factory=StationSensorConfig)


@dataclass(frozen=True)
class MotorConfig:
    noise_sd: float = param(0.05, lo=0.0, hi=1.0, doc="multiplicative wheel-speed noise")


@dataclass(frozen=True)
class EnergyConfig:
    enabled: bool = param(True, doc="robots carry batteries")
    capacity: float = param(100.0, lo=0.0, lo_open=True, doc="battery capacity")
    initial: float = param(1.0, lo=0.0, hi=1.0, doc="initial charge, fraction of capacity")
    idle_drain: float = param(0.1, unit="1/s", lo=0.0, doc="drain per second when alive")
    motor_drain: float = param(
        0.4, unit="1/s", lo=0.0, doc="extra drain per second at full motor effort"
    )
    message_drain: float = param(0.0, lo=0.0, doc="drain per message sent")
    revive_level: float = param(
        0.1, lo=0.0, hi=1.0, doc="charge fraction at which an empty robot is enabled again"
    )
    powered_rate: float = param(2.0, unit="1/s", lo=0.0, doc="charge per second on powered floor")


@dataclass(frozen=True)
class ControllerConfig:
    kind: str = param(
        "perceptron",
        choices=("perceptron", "mlp", "elman", "rules", "braitenberg", "constant", "neat"),
        doc="controller architecture decoded from the genome (neat: exchange.protocol = odneat)",
    )
    inputs: tuple[str, ...] = param(
        ("ir", "light"), doc="sensor groups fed to the controller, in order"
    )
    hidden: int = param(4, lo=1, hi=256, doc="hidden units (mlp, elman)")
    recurrent: bool = param(True, doc="perceptron: recurrent output connections")
    weight_bound: float = param(4.0, lo=0.0, lo_open=True, doc="network genes lie in [-b, b]")
    states: int = param(4, lo=1, hi=64, doc="rule machine: number of states")
    rules: int = param(2, lo=1, hi=16, doc="rule machine: rules per state")
    max_hidden: int = param(16, lo=0, hi=1024, doc="neat: hidden-node capacity per genome")
    max_connections: int = param(64, lo=2, hi=16_384, doc="neat: connection capacity per genome")
    init: str = param("uniform", choices=("uniform", "zero", "braitenberg"), doc="initial genomes")
    init_scale: float = param(1.0, lo=0.0, hi=1.0, doc="uniform init spans scale * bounds")


@dataclass(frozen=True)
class MedeaConfig:
    lifetime: int = param(400, lo=1, doc="steps between genome replacements (gEvaluationTime)")
    clock: str = param(
        "global",
        choices=("global", "robot"),
        doc="global: one generation clock for all (roborobo); robot: per-robot lifetimes",
    )
    selection: str = param(
        "random",
        choices="embodied.exchange.medea:SELECTIONS",
        doc="how a robot picks from its own genome store",
    )
    tournament_size: int = param(2, lo=1, doc="tournament selection size")
    include_self: bool = param(
        False, doc="the robot's own genome and performance join the pick (Fernandez Perez 2014)"
    )
    report: str = param(
        "first",
        choices=("first", "latest"),
        doc="performance kept with a stored genome: at its first or its latest hearing",
    )
    store_capacity: int = param(32, lo=1, hi=4096, doc="genomes a robot can store")
    sigma_init: float = param(0.1, lo=0.0, doc="mutation step, relative to the gene half-range")
    sigma_min: float = param(0.001, lo=0.0, doc="lower bound of the self-adaptive step")
    sigma_max: float = param(0.5, lo=0.0, doc="upper bound of the self-adaptive step")
    sigma_update: float = param(0.35, lo=0.0, hi=1.0, doc="sigma is multiplied by 1 +- this")
    sigma_mutation_prob: float = param(
        0.0, lo=0.0, hi=1.0, doc="chance sigma changes (0: fixed sigma as in roborobo)"
    )
    bounds: str = param(
        "reflect", choices=("reflect", "clip"), doc="keeping genes in bounds (roborobo reflects)"
    )
    death_clears_store: bool = param(
        False, doc="a robot whose battery runs out loses its store (roborobo keeps it)"
    )
    stagger: bool = param(False, doc="clock = robot: random initial age instead of in step")
    revive_battery: bool = param(
        True, doc="a robot revived after its battery ran out restarts at energy.initial"
    )


@dataclass(frozen=True)
class MoneeConfig:
    selection: str = param(
        "tournament",
        choices="embodied.exchange.medea:SELECTIONS",
        doc="MONEE: how a robot picks from its store by priced task counts (size: "
        "exchange.medea.tournament_size)",
    )
    market: bool = param(
        True, doc="MONEE: price each task by the effort in the store (false: all prices 1)"
    )


@dataclass(frozen=True)
class OdneatConfig:
    population: int = param(5, lo=1, hi=256, doc="odNEAT: genomes in a robot's internal population")
    tabu: int = param(8, lo=1, hi=256, doc="odNEAT: tabu list capacity")
    tabu_timeout: int = param(
        10, lo=1, doc="odNEAT: checks a tabu genome survives without a similar reception"
    )
    tabu_threshold: float = param(
        1.0, lo=0.0, doc="odNEAT: a reception this close to a tabu genome is refused"
    )
    compat_threshold: float = param(
        1.0,
        lo=0.0,
        doc="odNEAT: species compatibility distance (NEAT's 3.0 puts every network of "
        "+-4 weights and < 20 genes in one species)",
    )
    c1: float = param(1.0, lo=0.0, doc="odNEAT: distance weight of excess genes")
    c2: float = param(1.0, lo=0.0, doc="odNEAT: distance weight of disjoint genes")
    c3: float = param(0.4, lo=0.0, doc="odNEAT: distance weight of the mean weight difference")
    maturation: int = param(
        200, lo=0, doc="odNEAT: steps a new genome runs before it can be replaced"
    )
    energy_initial: float = param(
        100.0, lo=0.0, lo_open=True, doc="odNEAT: virtual energy at birth"
    )
    energy_max: float = param(100.0, lo=0.0, lo_open=True, doc="odNEAT: virtual energy cap")
    energy_signal: str = param(
        "phi", choices=("phi", "reward"), doc="odNEAT: task signal x in [0, 1] per step"
    )
    energy_gain: float = param(
        2.0, lo=0.0, doc="odNEAT: energy change per step is gain * (x - baseline)"
    )
    energy_baseline: float = param(0.5, lo=0.0, hi=1.0, doc="odNEAT: x at which energy holds")
    crossover_prob: float = param(0.75, lo=0.0, hi=1.0, doc="odNEAT: offspring from crossover")
    weight_prob: float = param(0.8, lo=0.0, hi=1.0, doc="odNEAT: an offspring's weights mutate")
    weight_replace: float = param(
        0.1, lo=0.0, hi=1.0, doc="odNEAT: a mutated weight is drawn anew (else perturbed)"
    )
    add_node_prob: float = param(0.03, lo=0.0, hi=1.0, doc="odNEAT: add-node mutation")
    add_connection_prob: float = param(0.05, lo=0.0, hi=1.0, doc="odNEAT: add-connection mutation")


@dataclass(frozen=True)
class ExchangeConfig:
    protocol: str = param("pgta", choices="embodied.exchange:PROTOCOLS", doc="gene exchange rule")
    range: float = param(0.15, unit="m", lo=0.0, hi=1000.0, doc="IR communication range")
    rate: float = param(0.1, unit="1/step", lo=0.0, hi=1.0, doc="PGTA broadcast rate")
    line_of_sight: bool = param(True, doc="walls and obstacles block messages")
    robots_block: bool = param(False, doc="other robots block messages too")
    cone: float = param(
        math.pi, unit="rad", lo=0.0, hi=math.pi, doc="emitter half-angle (pi: all around)"
    )
    loss: float = param(0.0, lo=0.0, hi=1.0, doc="probability a message is lost")
    max_heard: int = param(4, lo=1, hi=10_000, doc="messages a robot can hear per step")
    send_exponent: float = param(
        1.0, lo=0.0, hi=16.0, doc="f(e) = e^k; 1 is PGTA's identity, 0 ignores performance"
    )
    send_floor: float = param(
        0.0, lo=0.0, hi=1.0, doc="send with at least rate * floor (0: PGTA, e = 0 never sends)"
    )
    accept_exponent: float = param(
        1.0, lo=0.0, hi=16.0, doc="accept with (1 - e)^k; 1 is PGTA's 1 - e, 0 always accepts"
    )
    transfer: str = param("gene", choices=("gene", "genome"), doc="PGTA: one locus or all")
    listen_when_disabled: bool = param(False, doc="robots with an empty battery still listen")
    mutation_rate: float = param(
        0.0, unit="1/step", lo=0.0, hi=1.0, doc="none: chance per step a locus mutates"
    )
    medea: MedeaConfig = field(default_factory=MedeaConfig)
    monee: MoneeConfig = field(default_factory=MoneeConfig)
    odneat: OdneatConfig = field(default_factory=OdneatConfig)


@dataclass(frozen=True)
class MutationConfig:
    sigma: float = param(
        0.05, lo=0.0, hi=10.0, doc="Gaussian mutation sd relative to the gene half-range"
    )
    bounds: str = param("clip", choices=("clip", "reflect"), doc="keeping genes in bounds")


@dataclass(frozen=True)
class PerformanceConfig:
    measure: str = param(
        "energy",
        choices="embodied.performance:MEASURES",
        doc="robot-local performance estimate in [0, 1]",
    )
    route: str = param(
        "mean",
        choices=("mean", "energy"),
        doc="phi, coverage, reward: running mean over window, or PGTA's virtual energy "
        "e += (gain * measure - decay) dt (energy and battery do not use it)",
    )
    decay: float = param(0.01, unit="1/s", lo=0.0, doc="virtual energy decay per second")
    gain: float = param(
        0.05, unit="1/s", lo=0.0, doc="virtual energy gain per unit reward (or measure)"
    )
    window: float = param(
        50.0, unit="s", lo=0.0, lo_open=True, doc="time constant of running means"
    )
    phi_backward: str = param(
        "zero",
        choices=("zero", "negative"),
        doc="phi: a backward step scores 0, or negative Phi (V keeps its sign; route energy)",
    )
    cell: float = param(0.1, unit="m", lo=0.0, lo_open=True, doc="coverage cell size")
    coverage_cells: int = param(
        100, lo=1, doc="cells a robot must visit for coverage performance 1"
    )
    coverage_blocked: float = param(
        1.0, lo=0.0, hi=1.0, doc="coverage: no cell counts while max IR is above this (1: off)"
    )
    initial: float = param(0.5, lo=0.0, hi=1.0, doc="initial performance estimate")


@dataclass(frozen=True)
class RecordConfig:
    every: int = param(100, lo=1, doc="steps per recording interval (metrics.csv row)")
    genomes_every: int = param(0, lo=0, doc="steps between genome snapshots (0: 10 per run)")
    receptions: str = param(
        "accepted",
        choices=("all", "accepted", "off"),
        doc="receptions.csv rows: accepted ones, every one heard (large), or none",
    )
    checkpoint_every: int = param(10_000, lo=0, doc="steps between checkpoints (0: end only)")
    numeric_guard: str = param(
        "stop", choices=("stop", "clamp"), doc="what a NaN or inf in the state does"
    )


@dataclass(frozen=True)
class VizConfig:
    every: int = param(5, lo=1, doc="steps between logged frames")
    color_by: str = param(
        "performance", choices=("performance", "battery", "lineage"), doc="robot colouring"
    )
    rays_of: tuple[int, ...] = param((), lo=0, doc="robot ids whose IR rays are drawn")
    transfers: bool = param(True, doc="draw gene transfers as lines")


@dataclass(frozen=True)
class Config:
    """The complete, resolved configuration of one run."""

    run: RunConfig = field(default_factory=RunConfig)
    robots: RobotsConfig = field(default_factory=RobotsConfig)
    robot: RobotConfig = field(default_factory=RobotConfig)
    arena: ArenaConfig = field(default_factory=ArenaConfig)
    sensors: SensorsConfig = field(default_factory=SensorsConfig)
    motors: MotorConfig = field(default_factory=MotorConfig)
    energy: EnergyConfig = field(default_factory=EnergyConfig)
    controller: ControllerConfig = field(default_factory=ControllerConfig)
    exchange: ExchangeConfig = field(default_factory=ExchangeConfig)
    mutation: MutationConfig = field(default_factory=MutationConfig)
    performance: PerformanceConfig = field(default_factory=PerformanceConfig)
    record: RecordConfig = field(default_factory=RecordConfig)
    viz: VizConfig = field(default_factory=VizConfig)
    task: Any = None

    def replace(self, **flat: Any) -> Config:
        """A copy with dotted keys replaced, e.g. ``cfg.replace(**{"run.steps": 10})``."""
        return build_config(overrides=flat, base=self, task_type=type(self.task))

    def to_dict(self) -> dict[str, Any]:
        """Nested plain-data view (tuples become lists), for JSON and TOML."""
        return _to_plain(self)


ROBOT_PRESETS: dict[str, dict[str, Any]] = {
    # Khepera I: DESIGN.md section 4; IR bearings are the peak bearings of the real
    # Khepera lookup tables, averaged over the left/right pairs.
    "khepera": {},
    # e-puck: 70 mm body, 53 mm wheel base, 0.129 m/s top speed, IR bearings of the
    # e-puck documentation (10, 45, 90, 150 degrees either side); approximate.
    "epuck": {
        "radius": 0.035,
        "wheel_base": 0.053,
        "max_speed": 0.129,
        "mass": 0.15,
        "ir_angles": (-0.3, -0.8, -1.57, -2.64, 2.64, 1.57, 0.8, 0.3),
    },
}

# ----------------------------------------------------------------------------- machinery


def _hints(cls: type) -> dict[str, Any]:
    return typing.get_type_hints(cls)


def _is_section(tp: Any) -> bool:
    return dataclasses.is_dataclass(tp) and isinstance(tp, type)


def _to_plain(obj: Any) -> Any:
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        return {f.name: _to_plain(getattr(obj, f.name)) for f in dataclasses.fields(obj)}
    if isinstance(obj, tuple | list):
        return [_to_plain(v) for v in obj]
    return obj


def _num(x: float) -> str:
    """A bound as a user types it: integers in full (no 9.22337e+18), floats short."""
    return str(x) if isinstance(x, int) else f"{x:g}"


def choices_of(meta: Mapping[str, Any]) -> tuple[str, ...] | None:
    """The allowed strings of a leaf (see :func:`param`), or None."""
    choices = meta.get("choices")
    if isinstance(choices, str):
        module, name = choices.split(":")
        return tuple(getattr(importlib.import_module(module), name))
    return choices


def _allowed_text(meta: Mapping[str, Any], tp: Any) -> str:
    choices = choices_of(meta)
    if choices:
        return "one of " + ", ".join(choices)
    lo, hi = meta.get("lo"), meta.get("hi")
    kind = _type_name(tp)
    unit = f" {meta['unit']}" if meta.get("unit") else ""
    if lo is None and hi is None:
        if tp is bool:
            return "true or false"
        if kind in ("number", "integer"):
            return f"a finite {kind}{unit}"
        return f"{'an' if kind[0] in 'aeiou' else 'a'} {kind}{unit}"
    left = "(" if meta.get("lo_open") else "["
    right = ")" if meta.get("hi_open") else "]"
    lo_s = "-inf" if lo is None else _num(lo)
    hi_s = "inf" if hi is None else _num(hi)
    art = "an" if kind[0] in "aeiou" else "a"
    if lo is not None and hi is None:
        op = ">" if meta.get("lo_open") else ">="
        return f"{art} {kind} {op} {lo_s}{unit}"
    return f"{art} {kind} in {left}{lo_s}, {hi_s}{right}{unit}"


def _type_name(tp: Any) -> str:
    if tp is bool:
        return "boolean"
    if tp is int:
        return "integer"
    if tp is float:
        return "number"
    if tp is str:
        return "string"
    origin = typing.get_origin(tp)
    if origin is tuple:
        return "list of " + _type_name(typing.get_args(tp)[0]) + "s"
    return str(tp)


def _coerce(key: str, value: Any, tp: Any, meta: Mapping[str, Any]) -> Any:
    allowed = _allowed_text(meta, tp)
    if typing.get_origin(tp) is tuple:
        if isinstance(value, str):
            value = [v for v in value.split(",") if v.strip()]
        if not isinstance(value, list | tuple):
            raise ConfigError(key, value, allowed)
        elem = typing.get_args(tp)[0]
        try:
            return tuple(_coerce_scalar(key, v, elem, meta, allowed) for v in value)
        except ConfigError as exc:  # the list as typed, and which element is wrong
            raise ConfigError(key, list(value), f"{exc.allowed} ({exc.value!r} is not)") from None
    return _coerce_scalar(key, value, tp, meta, allowed)


def _coerce_scalar(key: str, value: Any, tp: Any, meta: Mapping[str, Any], allowed: str) -> Any:
    if tp is bool:
        if isinstance(value, bool):
            return value
        if isinstance(value, str) and value.lower() in ("true", "false"):
            return value.lower() == "true"
        raise ConfigError(key, value, "true or false")
    if tp is int:
        if isinstance(value, bool) or not isinstance(value, int | float | str):
            raise ConfigError(key, value, allowed)
        out: Any = _exact_int(value)
        if out is None:
            raise ConfigError(key, value, allowed)
    elif tp is float:
        if isinstance(value, bool) or not isinstance(value, int | float | str):
            raise ConfigError(key, value, allowed)
        try:
            out = float(value)
        except ValueError:
            raise ConfigError(key, value, allowed) from None
        if not math.isfinite(out):
            raise ConfigError(key, value, allowed)
    elif tp is str:
        if not isinstance(value, str):
            raise ConfigError(key, value, allowed)
        out = value
    else:
        raise ConfigError(key, value, f"unsupported type {tp}")
    _check_range(key, out, meta, allowed)
    return out


def _exact_int(value: int | float | str) -> int | None:
    """``value`` as an int without passing through a float (a 63-bit seed keeps every
    bit), or None; integral floats and strings such as ``"2e3"`` are accepted."""
    if isinstance(value, int):
        return value
    if isinstance(value, str):
        try:
            return int(value, 10)
        except ValueError:
            pass
        try:  # "2e3", "9007199254740993.0": exact decimal arithmetic, never a float
            exact = decimal.Decimal(value.strip().replace("_", ""))
        except decimal.InvalidOperation:
            return None
        if not exact.is_finite() or exact.adjusted() > 40:  # no config integer is that long
            return None
        if exact != exact.to_integral_value():
            return None
        return int(exact)
    if not math.isfinite(value) or value != int(value):
        return None
    return int(value)


def _check_range(key: str, value: Any, meta: Mapping[str, Any], allowed: str) -> None:
    choices = choices_of(meta)
    if choices is not None and value not in choices:
        raise ConfigError(key, value, allowed)
    if isinstance(value, str):
        return
    lo, hi = meta.get("lo"), meta.get("hi")
    if lo is not None and (value < lo or (meta.get("lo_open") and value == lo)):
        raise ConfigError(key, value, allowed)
    if hi is not None and (value > hi or (meta.get("hi_open") and value == hi)):
        raise ConfigError(key, value, allowed)


def _build_section(cls: type, data: Mapping[str, Any], prefix: str, base: Any | None) -> Any:
    hints = _hints(cls)
    names = {f.name for f in dataclasses.fields(cls)}
    for k in data:
        if k not in names:
            key, value = f"{prefix}{k}", data[k]
            while isinstance(value, Mapping) and len(value) == 1:  # the key as typed
                ((sub, value),) = value.items()
                key += f".{sub}"
            what = "unknown key" if key == f"{prefix}{k}" else f"unknown key (no {prefix}{k})"
            raise ConfigError(key, value, f"{what}; known keys: " + ", ".join(sorted(names)))
    values: dict[str, Any] = {}
    for f in dataclasses.fields(cls):
        tp = hints[f.name]
        key = f"{prefix}{f.name}"
        current = getattr(base, f.name) if base is not None else None
        if _is_section(tp):
            sub = data.get(f.name, {})
            if not isinstance(sub, Mapping):
                raise ConfigError(key, sub, "a table of keys")
            values[f.name] = _build_section(tp, sub, key + ".", current)
        elif f.name in data:
            values[f.name] = _coerce(key, data[f.name], tp, f.metadata)
        elif base is not None:
            values[f.name] = current
    return cls(**values)


def _nest(flat: Mapping[str, Any]) -> dict[str, Any]:
    nested: dict[str, Any] = {}
    for key, value in flat.items():
        parts = key.split(".")
        if any(not p for p in parts):
            raise ConfigError(key, value, "a dotted key such as exchange.range")
        node = nested
        for p in parts[:-1]:
            child = node.setdefault(p, {})
            if not isinstance(child, dict):
                raise ConfigError(key, value, f"{p} is a value, not a table")
            node = child
        if isinstance(node.get(parts[-1]), dict):
            raise ConfigError(key, value, "a table, not a single value")
        node[parts[-1]] = value
    return nested


def _merge(a: dict[str, Any], b: Mapping[str, Any]) -> dict[str, Any]:
    out = dict(a)
    for k, v in b.items():
        if isinstance(v, Mapping) and isinstance(out.get(k), dict):
            out[k] = _merge(out[k], v)
        else:
            out[k] = v
    return out


def build_config(
    overrides: Mapping[str, Any] | None = None,
    *,
    data: Mapping[str, Any] | None = None,
    base: Config | None = None,
    task_type: type | None = None,
) -> Config:
    """Build and validate a :class:`Config`.

    Args:
        overrides: flat dotted keys (``{"exchange.range": 0.2}``), applied last.
        data: nested mapping, e.g. a parsed TOML file, applied before ``overrides``.
        base: configuration whose values stand for keys not given (default: defaults).
        task_type: dataclass of the scenario's ``task`` section, if any.

    Raises:
        ConfigError: on the first unknown key, wrong type or out-of-range value.
    """
    merged = _merge(dict(data or {}), _nest(overrides or {}))
    task_data = merged.pop("task", {})
    robot = merged.get("robot", {})
    if not isinstance(robot, Mapping):
        raise ConfigError("robot", robot, "a table of keys")
    model = robot.get("model", base.robot.model if base is not None else "khepera")
    if model not in ROBOT_PRESETS:
        raise ConfigError("robot.model", model, "one of " + ", ".join(ROBOT_PRESETS))
    if base is None or model != base.robot.model:
        merged["robot"] = {**ROBOT_PRESETS[model], **robot, "model": model}
        if base is not None:
            base = dataclasses.replace(base, robot=RobotConfig())
    cfg = _build_section(Config, merged, "", base)
    ttype = (
        task_type
        if task_type is not None
        else (type(base.task) if base is not None and base.task is not None else None)
    )
    if ttype is not None and ttype is not type(None):
        if not isinstance(task_data, Mapping):
            raise ConfigError("task", task_data, "a table of keys")
        task = _build_section(ttype, task_data, "task.", base.task if base is not None else None)
    elif task_data:
        key = next(iter(task_data))
        raise ConfigError(f"task.{key}", task_data[key], "this scenario has no task keys")
    else:
        task = None
    cfg = dataclasses.replace(cfg, task=task)
    check(cfg)
    return cfg


def check(cfg: Config) -> None:
    """Cross-field checks that a single key's range cannot express."""
    m = cfg.exchange.medea
    if m.sigma_min > m.sigma_max:
        raise ConfigError("exchange.medea.sigma_min", m.sigma_min, "<= exchange.medea.sigma_max")
    if m.sigma_mutation_prob > 0 and not m.sigma_min <= m.sigma_init <= m.sigma_max:
        raise ConfigError(
            "exchange.medea.sigma_init",
            m.sigma_init,
            f"within [sigma_min, sigma_max] = [{m.sigma_min:g}, {m.sigma_max:g}]",
        )
    o = cfg.exchange.odneat
    if o.energy_initial > o.energy_max:
        raise ConfigError(
            "exchange.odneat.energy_initial",
            o.energy_initial,
            f"<= exchange.odneat.energy_max ({o.energy_max:g}, the cap of the virtual energy)",
        )
    if m.stagger and m.clock == "global":
        raise ConfigError(
            "exchange.medea.stagger", m.stagger, "false when exchange.medea.clock = global"
        )
    if cfg.robot.wheel_base > 2 * cfg.robot.radius + 1e-12:
        raise ConfigError(
            "robot.wheel_base", cfg.robot.wheel_base, f"<= body diameter {2 * cfg.robot.radius:g} m"
        )
    if len(set(cfg.controller.inputs)) != len(cfg.controller.inputs):
        raise ConfigError("controller.inputs", cfg.controller.inputs, "each group at most once")
    if "ir" in cfg.controller.inputs and cfg.sensors.ir.model == "none":
        raise ConfigError(
            "controller.inputs", cfg.controller.inputs, "no 'ir' when sensors.ir.model = none"
        )
    perf = cfg.performance
    if perf.route == "energy" and perf.measure == "battery":
        raise ConfigError(
            "performance.route",
            perf.route,
            "mean when performance.measure = battery (the battery is a level, not a rate)",
        )
    if perf.phi_backward == "negative" and perf.route != "energy":
        raise ConfigError(
            "performance.phi_backward",
            perf.phi_backward,
            "zero unless performance.route = energy (a running mean would need clipping)",
        )
    if cfg.energy.revive_level <= 0.0 and cfg.energy.enabled:
        raise ConfigError("energy.revive_level", cfg.energy.revive_level, "a number in (0, 1]")
    n = cfg.robots.count
    if any(i >= n for i in cfg.viz.rays_of):
        raise ConfigError(
            "viz.rays_of", list(cfg.viz.rays_of), f"robot ids below {n} (robots.count)"
        )
    _check_genome_kind(cfg)


def _check_genome_kind(cfg: Config) -> None:
    """The protocol can vary the controller's genome kind (each protocol says which:
    ``Protocol.genomes``; :func:`embodied.genome.kind_name`)."""
    from embodied.exchange import PROTOCOLS
    from embodied.genome import kind_name

    proto, kind = cfg.exchange.protocol, cfg.controller.kind
    name = kind_name(kind)
    allowed = PROTOCOLS[proto].genomes
    if name not in allowed:
        if name == "fixed":
            raise ConfigError(
                "controller.kind", kind, f"{' or '.join(allowed)} when exchange.protocol = {proto}"
            )
        protos = [p for p, cls in PROTOCOLS.items() if name in cls.genomes]
        raise ConfigError(
            "exchange.protocol", proto, f"{' or '.join(protos)} when controller.kind = {kind}"
        )
    if kind == "neat" and proto == "none" and cfg.exchange.mutation_rate > 0:
        raise ConfigError(
            "exchange.mutation_rate",
            cfg.exchange.mutation_rate,
            "0 when controller.kind = neat (locus mutation is for fixed-length genomes)",
        )


def ignored(cfg: Config, keys: Iterable[str]) -> list[str]:
    """Warnings for the keys a user set that this configuration never reads: mEDEA's keys
    (``exchange.medea.*``) and its lifetime measures (``performance.measure = phi_life |
    reward_life``) when ``exchange.protocol`` is neither ``medea`` nor ``monee`` (which
    runs on mEDEA's rules), MONEE's keys (``exchange.monee.*``) when it is not ``monee``,
    and ``exchange.medea.selection`` / ``report`` under ``monee`` (which picks by
    ``exchange.monee.selection`` and always keeps the latest report)."""
    keys = list(keys)
    proto = cfg.exchange.protocol
    out = [
        f"{k} has no effect: exchange.protocol = {proto}, not monee"
        for k in keys
        if k.startswith("exchange.monee.") and proto != "monee"
    ]
    out += [
        f"{k} has no effect: exchange.protocol = {proto}, not odneat"
        for k in keys
        if k.startswith("exchange.odneat.") and proto != "odneat"
    ]
    out += [
        f"{k} has no effect: controller.kind = {cfg.controller.kind}, not neat"
        for k in keys
        if k in ("controller.max_hidden", "controller.max_connections")
        and cfg.controller.kind != "neat"
    ]
    if proto == "monee" and "exchange.medea.selection" in keys:
        out.append(
            "exchange.medea.selection has no effect: exchange.protocol = monee picks by "
            "exchange.monee.selection"
        )
    if proto == "monee" and "exchange.medea.report" in keys:
        out.append(
            "exchange.medea.report has no effect: exchange.protocol = monee always keeps "
            "the counters of the latest hearing"
        )
    if proto in ("medea", "monee"):
        return out
    out += [
        f"{k} has no effect: exchange.protocol = {proto}, not medea"
        for k in keys
        if k.startswith("exchange.medea.")
    ]
    if "performance.measure" in keys and cfg.performance.measure.endswith("_life"):
        out.append(
            f"performance.measure = {cfg.performance.measure} is mEDEA's lifetime fitness "
            "(the mean since a robot last got a genome); under "
            f"{cfg.exchange.protocol} it is never reset by a new genome"
        )
    return out


def load_toml(path: str | Path) -> dict[str, Any]:
    """Read a TOML configuration file; errors name the file and the problem."""
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except OSError as exc:
        raise ConfigError("--config", str(path), f"a readable TOML file ({exc.strerror})") from None
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError("--config", str(path), f"valid TOML ({exc})") from None


def parse_set(items: list[str] | tuple[str, ...]) -> dict[str, Any]:
    """Parse ``key=value`` strings; values are read as TOML, else taken as strings."""
    out: dict[str, Any] = {}
    for item in items:
        key, sep, raw = item.partition("=")
        key = key.strip()
        if not sep or not key:
            raise ConfigError("--set", item, "key=value, e.g. exchange.range=0.15")
        raw = raw.strip()
        try:
            value = tomllib.loads(f"v = {raw}")["v"]
        except tomllib.TOMLDecodeError:
            value = raw
        if isinstance(value, float) and abs(value) >= 2**53 and value.is_integer():
            value = raw  # "9007199254740993.0": a float would round it; the text is exact
        out[key] = value
    return out


def refuse_second_value(fixed: Mapping[str, Any], key: str, option: str, value: Any) -> None:
    """Refuse ``--<option> value`` beside a ``--set`` that gives ``key`` another value
    (``--steps`` and ``run.steps``, say): which of the two a user meant is not to guess.

    Raises:
        ConfigError: on ``key``, naming the option.
    """
    if key in fixed and fixed[key] != value:
        raise ConfigError(key, fixed[key], f"given also as --{option} {value}: give one of them")


def set_args(overrides: Mapping[str, Any]) -> str:
    """``--set key=value`` words for ``overrides``, each quoted for a POSIX shell when
    it needs it, that :func:`parse_set` reads back as the same values: the inverse of
    ``--set`` for commands printed in docs and messages (a list such as
    ``controller.inputs=["ir","light"]`` lost its quotes to the shell before)."""
    return " ".join(f"--set {shlex.quote(f'{k}={_set_value(v)}')}" for k, v in overrides.items())


def _set_value(v: Any) -> str:
    """A value as ``--set`` text: TOML, and a string bare unless TOML would read it as
    something else."""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, str):
        return v if parse_set([f"v={v}"])["v"] == v else json.dumps(v)
    if isinstance(v, list | tuple):
        return (
            "[" + ",".join(json.dumps(x) if isinstance(x, str) else _set_value(x) for x in v) + "]"
        )
    return str(v)


def _walk(cls: type, obj: Any, prefix: str) -> Iterator[tuple[str, Any, dataclasses.Field, Any]]:
    hints = _hints(cls)
    for f in dataclasses.fields(cls):
        tp = hints[f.name]
        value = getattr(obj, f.name) if obj is not None else None
        if _is_section(tp):
            yield from _walk(tp, value, f"{prefix}{f.name}.")
        elif f.name != "task":
            yield f"{prefix}{f.name}", tp, f, value


def dotted(table: Mapping[str, Any], prefix: str = "") -> dict[str, Any]:
    """Nested tables and dotted keys to flat dotted keys: ``exchange.rate = [..]`` under
    ``[grid]``, ``[grid.exchange]`` with ``rate = [..]``, ``"exchange.rate" = [..]`` and
    ``--set 'exchange={rate=0.1}'`` all give ``{"exchange.rate": ..}``."""
    out: dict[str, Any] = {}
    for k, v in table.items():
        if isinstance(v, dict):
            out.update(dotted(v, f"{prefix}{k}."))
        else:
            out[f"{prefix}{k}"] = v
    return out


def flatten(cfg: Config) -> dict[str, Any]:
    """Every leaf as a dotted key, task keys included."""
    out = {k: v for k, _, _, v in _walk(Config, cfg, "")}
    if cfg.task is not None:
        out |= {k: v for k, _, _, v in _walk(type(cfg.task), cfg.task, "task.")}
    return out


def describe(cfg: Config) -> list[tuple[str, str, str, str, str]]:
    """Rows of (key, value, unit, allowed, description) for ``--list-config``."""
    rows = []
    walks = [_walk(Config, cfg, "")]
    if cfg.task is not None:
        walks.append(_walk(type(cfg.task), cfg.task, "task."))
    for walk in walks:
        for key, tp, f, value in walk:
            shown = (
                ",".join(f"{v:g}" if isinstance(v, float) else str(v) for v in value)
                if (isinstance(value, tuple))
                else (str(value).lower() if isinstance(value, bool) else str(value))
            )
            rows.append(
                (
                    key,
                    shown,
                    f.metadata.get("unit", ""),
                    _allowed_text(f.metadata, tp),
                    f.metadata.get("doc", ""),
                )
            )
    return rows

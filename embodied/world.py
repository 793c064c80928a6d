"""The World: owns every robot's state as arrays and runs one step in fixed phases.

One step (DESIGN.md section 2):

1. **sense**    IR rays, light, ground, battery, bumper -> ``inputs``
2. **decide**   batched controller -> wheel ``commands``
3. **actuate**  wheel noise, differential drive -> control-body velocities
4. **physics**  pymunk substeps, then one bulk read of every body
5. **energy**   drain, powered floor, charging stations, disable / enable
6. **performance** robot-local estimate from :class:`~embodied.performance.Percepts`
7. **exchange** the gene-exchange protocol
8. **observers** recorder, viewer, progress: they watch, they never change state

Each phase is a method below, and most are one compiled call over the named bundles of
:mod:`embodied.bundles` (``robot_arrays``, ``body_arrays``, ``floor_arrays``, the
scene's, the sensors' and the channel's): the sensors' readings
(:func:`embodied.sensors.sense_kernel`), the inputs and the drive
(:mod:`embodied.kernels`), everything after pymunk's substeps through the energy phase
(read-back, overlap projection, scene and floor update, batteries:
:func:`embodied.kernels.settle`) and PGTA's exchange
(:func:`embodied.exchange.pgta.pgta_step`).

State (N robots, G genes, M movable objects):

=================  =================  ===========================================
``pos``            (N, 2) float64     robot centres, m (y up)
``heading``        (N,) float64       rad, counter-clockwise from +x
``vel``            (N, 2) float64     m/s
``commands``       (N, 2) float64     wheel commands in [-1, 1] (left, right)
``wheels``         (N, 2) float64     actual wheel speeds / top speed, after noise
``battery``        (N,) float64       charge in [0, energy.capacity]
``enabled``        (N,) bool          battery not run down
``active``         (N,) bool          has a genome to run (mEDEA makes robots inactive)
``alive``          (N,) bool          enabled and active: moves and may send
``performance``    (N,) float64       robot-local estimate in [0, 1]
``genome``         (N, G) float64     controller genes, within ``lower``/``upper``; what
                                      they mean is ``genome_kind``'s (:mod:`embodied.genome`)
``ctrl_state``     (N, S) float64     controller recurrent state
``inputs``         (N, n_in) float64  controller inputs; ``ir``, ``light``, ... are views
``gene_source``    (N, G) int64       robot the value at each locus came from (-1: own)
``gene_time``      (N, G) int64       step it arrived (-1: initial)
``gene_founder``   (N, G) int64       robot whose initial genome the value descends from
``obj_pos``        (M, 2) float64     movable objects' centres, m
=================  =================  ===========================================
"""

from __future__ import annotations

import zlib
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np

from embodied import bundles
from embodied.arena import Arena
from embodied.config import Config, ConfigError
from embodied.controllers import make_controller
from embodied.draws import IntegerBlocks, NormalBlocks
from embodied.exchange import ReceptionLog, make_protocol
from embodied.floor import Floor
from embodied.genome import genome_kind
from embodied.geometry import heading_cos_sin
from embodied.kernels import drive, first_nonfinite, percepts_to_inputs, settle
from embodied.performance import Percepts, make_measure
from embodied.physics import Physics
from embodied.placement import place_robots
from embodied.raycast import Scene
from embodied.sensors import INPUT_GROUPS, STATION_COLUMNS, Sensors, station_sensor

__all__ = ["STREAMS", "InputGroup", "NumericalError", "Observer", "Process", "Streams", "World"]

#: Named random streams; each is an independent child of the run's seed.
STREAMS = (
    "placement",
    "genome_init",
    "sensor_variation",
    "sensor_noise",
    "motor_noise",
    "energy",
    "exchange",
    "mutation",
    "task",
)

RewardFn = Callable[[Percepts], np.ndarray]


@dataclass(frozen=True)
class InputGroup:
    """A controller input group a scenario computes from robot-local percepts.

    Attributes:
        width: columns it adds.
        compute: ``f(percepts) -> (N, width)`` array in [0, 1].
        names: column names (default ``<group><k>``).
    """

    width: int
    compute: Callable[[Percepts], np.ndarray]
    names: tuple[str, ...] = ()


class Observer(Protocol):
    """Anything that watches a world: called after setup, after every step, at the end."""

    def on_start(self, world: World) -> None: ...
    def on_step(self, world: World) -> None: ...
    def on_end(self, world: World) -> None: ...


class Process(Protocol):
    """A scenario's part of the environment that changes during a run (items that are
    picked up and regrow, ...). The world binds it once built, steps it after the
    energy phase and before the performance phase (it may set ``world.reward`` and
    ``world.battery``), and saves its state with the world's; its controller input
    groups (``inputs``) join the scenario's and may read the world it is bound to. A
    process may also offer ``draw() -> {name: (centres (P, 2), radius, RGB (P, 3))}``,
    which the viewer shows as ``arena/<name>``."""

    inputs: Mapping[str, InputGroup]

    def bind(self, world: World) -> None: ...
    def step(self, world: World) -> None: ...
    def state_dict(self) -> dict[str, Any]: ...
    def load_state_dict(self, state: dict[str, Any]) -> None: ...
    def fresh(self) -> Process: ...  # an unbound copy with the same settings


def check_inputs(groups: Sequence[str], extra: Iterable[str]) -> None:
    """Refuse a ``controller.inputs`` group that is neither built in nor in ``extra``
    (the scenario's and its processes' groups).

    Raises:
        ConfigError: on ``controller.inputs``, naming the groups allowed.
    """
    known = (*INPUT_GROUPS, *(g for g in extra if g not in INPUT_GROUPS))
    if any(g not in known for g in groups):
        raise ConfigError("controller.inputs", groups, "groups from " + ", ".join(known))


class NumericalError(RuntimeError):
    """A state array became NaN or infinite."""

    def __init__(self, step: int, field: str, robot: int) -> None:
        self.step, self.field, self.robot = step, field, robot
        super().__init__(f"non-finite {field} of robot {robot} at step {step}")


class Streams:
    """Named ``numpy.random.Generator`` streams derived from one seed.

    Stream ``name`` is seeded by ``SeedSequence(seed, spawn_key=(crc32(name),))``, so a
    stream does not depend on which other streams exist or how much they drew.
    """

    def __init__(self, seed: int) -> None:
        self.seed = seed
        self._gens = {
            name: np.random.Generator(
                np.random.PCG64(
                    np.random.SeedSequence(seed, spawn_key=(zlib.crc32(name.encode()),))
                )
            )
            for name in STREAMS
        }

    def __getitem__(self, name: str) -> np.random.Generator:
        return self._gens[name]

    def state(self) -> dict[str, Any]:
        return {k: g.bit_generator.state for k, g in self._gens.items()}

    def set_state(self, state: dict[str, Any]) -> None:
        for k, s in state.items():
            self._gens[k].bit_generator.state = s


class World:
    """One arena, N robots, every phase of a step as functions over arrays.

    Args:
        cfg: validated run configuration.
        arena: the arena (already scaled, if the scenario scales it).
        reward: task reward from robot-local percepts, (N,) in [0, 1] (scenario's).
        input_groups: extra controller input groups by name (scenario's).
        processes: the scenario's :class:`Process` objects, unbound.
        genomes: initial (N, G) genomes (default: ``controller.init``).
        pos, heading: initial poses (default: ``robots.placement``).

    Raises:
        ConfigError: the arena is degenerate or the robots do not fit.
    """

    def __init__(
        self,
        cfg: Config,
        arena: Arena,
        *,
        reward: RewardFn | None = None,
        input_groups: Mapping[str, InputGroup] | None = None,
        processes: Sequence[Process] = (),
        genomes: np.ndarray | None = None,
        pos: np.ndarray | None = None,
        heading: np.ndarray | None = None,
    ) -> None:
        arena.validate()
        self.cfg = cfg
        self.arena = arena
        self.n = n = cfg.robots.count
        self.dt = cfg.run.dt
        self.streams = Streams(cfg.run.seed)
        self.reward_fn = reward
        r = cfg.robot.radius
        if pos is None or heading is None:
            pos, heading = place_robots(arena, cfg, self.streams["placement"])
        self.pos = np.ascontiguousarray(pos, dtype=np.float64).copy()
        self.heading = np.ascontiguousarray(heading, dtype=np.float64).copy()
        self.heading_cs = np.zeros((n, 2))
        self.vel = np.zeros((n, 2))
        self.angvel = np.zeros(n)
        self.physics = Physics(arena, cfg.robot, self.pos, self.heading)
        m = self.physics.n_objects
        self.obj_pos = np.array([o.center for o in arena.objects], dtype=np.float64).reshape(m, 2)
        self.obj_angle = np.array(
            [getattr(o, "angle", 0.0) for o in arena.objects], dtype=np.float64
        )
        self.obj_start = self.obj_pos.copy()
        self._inv_mass = 1.0 / np.array(
            [cfg.robot.mass] * n + [o.mass for o in arena.objects], dtype=np.float64
        )
        self._slop = self.physics.space.collision_slop
        self._sep_iters = 64
        self._touched = np.zeros((len(self._inv_mass), 2), dtype=np.bool_)
        self._work = np.zeros((2, len(self._inv_mass)), dtype=np.int64)
        self.floor = Floor(arena)

        self.sensors = Sensors(cfg, n, self.streams["sensor_variation"])
        skin = 2.2 * cfg.robot.max_speed * cfg.run.dt + 0.002
        self.scene = Scene(arena, n, r, self.sensors.ir_range, skin)
        # a robot farther than two steps' travel from everything cannot overlap after one
        # step; the gap is only known within the IR reach, so skip only below that
        travel = 2.0 * cfg.robot.max_speed * cfg.run.dt + 2.0 * self._slop
        self._far = travel if travel < self.sensors.ir_range else np.inf

        self.sensors.set_lights(
            np.array([(li.position[0], li.position[1], li.intensity) for li in arena.lights])
        )

        self.input_groups = dict(input_groups or {})
        self.processes = list(processes)
        self.extra_groups = {**self.input_groups}
        for proc in self.processes:
            self.extra_groups.update(proc.inputs)
        names = self._input_layout()
        self.input_names = names
        self.inputs = np.zeros((n, len(names)))
        self.ir = np.zeros((n, self.sensors.n_ir))
        self.light = np.zeros((n, self.sensors.n_light))
        self.ground = np.zeros(n)
        self.battery_level = np.zeros(n)
        self.contact = np.zeros(n)

        self.controller = make_controller(cfg.controller, names)
        c = self.controller
        self.genome_kind = genome_kind(c)
        self.lower, self.upper = c.lower.copy(), c.upper.copy()
        if genomes is None:
            genomes = self.genome_kind.init(
                self.streams["genome_init"], n, cfg.controller.init, cfg.controller.init_scale
            )
        genomes = np.asarray(genomes, dtype=np.float64)
        if genomes.shape != (n, c.genome_length):
            raise ConfigError("genomes", genomes.shape, f"shape ({n}, {c.genome_length})")
        self.genome = np.ascontiguousarray(self.genome_kind.clean(genomes))
        self.ctrl_state = c.initial_state(n)
        self.commands = np.zeros((n, 2))
        self.wheels = np.zeros((n, 2))
        self._motor_blocks = NormalBlocks(2 * n)
        self._wheel_noise_rows = [row.reshape(n, 2) for row in self._motor_blocks.block]
        self._wheel_noise = np.zeros((n, 2))
        self._station_draws = IntegerBlocks(n)
        self._v = np.zeros(n)
        self._w = np.zeros(n)
        self.odometry = np.zeros((n, 3))

        e = cfg.energy
        self.battery = np.full(n, e.capacity * (e.initial if e.enabled else 1.0))
        self.enabled = (self.battery > 0) | (not e.enabled)
        self.active = np.ones(n, dtype=bool)
        self.alive = self.enabled & self.active
        self.charging_slot = np.full(n, -1, dtype=np.int64)
        self.station_load = np.zeros(self.floor.n_stations, dtype=np.int64)
        self.station_reserve = self.floor.station_full.copy()
        self.station_dark = np.zeros(self.floor.n_stations)
        self.grey = np.zeros(n)
        self.powered = np.zeros(n, dtype=bool)
        self.station = np.full(n, -1, dtype=np.int64)
        self.sent = np.zeros(n, dtype=np.int64)

        self.performance = np.full(n, cfg.performance.initial)
        self.reward = np.zeros(n)
        self.measure = make_measure(cfg.performance, n)
        g = c.genome_length
        self.gene_source = np.full((n, g), -1, dtype=np.int64)
        self.gene_time = np.full((n, g), -1, dtype=np.int64)
        self.gene_founder = np.repeat(np.arange(n, dtype=np.int64)[:, None], g, axis=1)
        self.receptions = ReceptionLog(max(64, n))
        self.step_index = 0
        self.time = 0.0
        self.step_sent = self.step_heard = self.step_accepted = 0
        self.total_sent = self.total_heard = self.total_accepted = 0
        self.speed = np.zeros(n)
        self.percepts = Percepts(
            ir=self.ir,
            light=self.light,
            ground=self.ground,
            battery=self.battery_level,
            contact=self.contact,
            commands=self.commands,
            wheels=self.wheels,
            speed=self.speed,
            odometry=self.odometry,
            reward=self.reward,
            alive=self.alive,
            dt=self.dt,
            step=0,
            memory={},
        )
        self._make_bundles()
        self.protocol = make_protocol(self)
        self.observers: list[Observer] = []
        #: values the observers of one step share (a dict while :meth:`step` calls them,
        #: None otherwise): the recorder and the viewer both write the population
        #: measures, computed once (:func:`embodied.metrics.population_metrics`)
        self.observer_cache: dict[str, Any] | None = None
        self._after_physics()
        for proc in self.processes:
            proc.bind(self)

    def _make_bundles(self) -> None:
        """The named bundles the step's kernels take (:mod:`embodied.bundles`): they hold
        the world's own arrays, so the kernels write the world's state in place."""
        self.robot_arrays = bundles.make(
            bundles.Robots,
            pos=self.pos,
            heading=self.heading,
            cs=self.heading_cs,
            vel=self.vel,
            angvel=self.angvel,
            commands=self.commands,
            wheels=self.wheels,
            v=self._v,
            w=self._w,
            odometry=self.odometry,
            battery=self.battery,
            battery_level=self.battery_level,
            enabled=self.enabled,
            active=self.active,
            alive=self.alive,
            sent=self.sent,
            performance=self.performance,
            genome=self.genome,
            lower=self.lower,
            upper=self.upper,
            gene_source=self.gene_source,
            gene_time=self.gene_time,
            gene_founder=self.gene_founder,
            inputs=self.inputs,
            ir=self.ir,
            light=self.light,
            contact=self.contact,
            ground=self.ground,
            speed=self.speed,
            grey=self.grey,
            powered=self.powered,
            station=self.station,
            charging_slot=self.charging_slot,
        )
        self._make_floor_arrays()
        self._make_body_arrays()

    def _make_floor_arrays(self) -> None:
        """The floor and energy bundle (again after :meth:`set_rooms`)."""
        e, f = self.cfg.energy, self.floor
        self.floor_arrays = bundles.make(
            bundles.FloorArrays,
            shape=f.shape,
            par=f.par,
            poly_start=f.poly_start,
            poly=f.poly,
            zone_grey=f.grey,
            kind=f.kind,
            station_of_zone=f.station_of_zone,
            base_grey=f.base_grey,
            station_capacity=f.station_capacity,
            station_rate=f.station_rate,
            station_load=self.station_load,
            station_reserve=self.station_reserve,
            station_full=f.station_full,
            station_regrow=f.station_regrow,
            station_dark=self.station_dark,
            energy_on=e.enabled,
            dt=self.dt,
            capacity=e.capacity,
            idle_drain=e.idle_drain,
            motor_drain=e.motor_drain,
            message_drain=e.message_drain,
            powered_rate=e.powered_rate,
            revive_level=e.revive_level,
            room_zones=f.room_zones,
        )

    def set_rooms(
        self,
        room_robots: np.ndarray,
        room_occ: np.ndarray,
        light_room: np.ndarray,
        room_zones: np.ndarray,
    ) -> None:
        """Split the world into disjoint rooms, one per replicate of a batch
        (:mod:`embodied.batch`): lights, line of sight (:meth:`Scene.set_rooms`) and
        floor zones (``room_zones`` (R + 1,): zones of room q from ``room_zones[q]``)
        then cost what they cost in one room."""
        self.scene.set_rooms(room_robots, room_occ, light_room)
        self.floor.room_zones = np.ascontiguousarray(room_zones, dtype=np.int64)
        self._make_floor_arrays()

    def _make_body_arrays(self) -> None:
        """The bodies bundle (again after :meth:`Physics.loads`, which remaps the rows)."""
        ph = self.physics
        self.body_arrays = bundles.make(
            bundles.Bodies,
            cols=ph.cols,
            robot_rows=ph.robot_rows,
            object_rows=ph.object_rows,
            pos_rows=ph.pos_rows,
            ctl_vel=ph.ctl_vel,
            control_rows=ph.control_rows,
            obj_pos=self.obj_pos,
            obj_angle=self.obj_angle,
            inv_mass=self._inv_mass,
            slop=self._slop,
            iterations=self._sep_iters,
            touched=self._touched,
            work=self._work,
            gap=self.sensors.gap,
            far=self._far,
        )

    # ------------------------------------------------------------------ layout

    def _input_layout(self) -> tuple[str, ...]:
        """Names of the controller's input columns; sets ``input_spans[group] = (a, b)``.

        Raises:
            ConfigError: a group in ``controller.inputs`` is unknown.
        """
        cfg = self.cfg
        names: list[str] = []
        spans: dict[str, tuple[int, int]] = {}
        check_inputs(cfg.controller.inputs, self.extra_groups)
        for group in cfg.controller.inputs:
            start = len(names)
            if group == "ir":
                angles = cfg.robot.ir_angles[: self.sensors.n_ir]
                names += [f"ir{k}@{a:.3f}" for k, a in enumerate(angles)]
            elif group == "light":
                names += [f"light{k}@{a:.3f}" for k, a in enumerate(cfg.robot.light_angles)]
            elif group == "station" and group not in self.extra_groups:
                names += list(STATION_COLUMNS)
            elif group in self.extra_groups:
                g = self.extra_groups[group]
                names += list(g.names) if g.names else [f"{group}{k}" for k in range(g.width)]
            else:  # a built-in scalar group (check_inputs refused the rest)
                names.append(group)
            spans[group] = (start, len(names))
        self.input_spans = spans
        # built-in groups by their index in INPUT_GROUPS (filled by _percepts_to_inputs),
        # the scenario's groups by name (computed in Python after them)
        self._spans = np.array(
            [
                (INPUT_GROUPS.index(g), a, b)
                for g, (a, b) in spans.items()
                if g in INPUT_GROUPS and g not in self.extra_groups and g != "station"
            ],
            dtype=np.int64,
        ).reshape(-1, 3)
        self._extra_spans = [(g, ab) for g, ab in spans.items() if g in self.extra_groups]
        self._station_span = (
            spans["station"] if "station" in spans and "station" not in self.extra_groups else None
        )
        return tuple(names)

    # ------------------------------------------------------------------ observers

    def attach(self, observer: Observer) -> None:
        """Add an observer; it is called after every step."""
        self.observers.append(observer)

    def detach(self, observer: Observer) -> None:
        self.observers.remove(observer)

    # ------------------------------------------------------------------ phases

    def step(self) -> None:
        """Advance the world by one control step of ``run.dt`` seconds."""
        self.receptions.clear()
        np.logical_and(self.enabled, self.active, out=self.alive)
        self._sense()
        self._decide()
        self._actuate()
        self._physics()
        for proc in self.processes:
            proc.step(self)
        self._performance()
        self.protocol.step(self)
        self.step_index += 1
        self.time = self.step_index * self.dt
        self._guard()
        self.observer_cache = {}
        try:
            for obs in self.observers:
                obs.on_step(self)
        finally:
            self.observer_cache = None

    def run(self, steps: int) -> None:
        """Step ``steps`` times, calling observers' on_start and on_end around the loop."""
        for obs in self.observers:
            obs.on_start(self)
        for _ in range(steps):
            self.step()
        for obs in self.observers:
            obs.on_end(self)

    def _sense(self) -> None:
        self.sensors.sense(self.robot_arrays, self.scene, self.streams["sensor_noise"])
        self._inputs()

    def _inputs(self) -> None:
        """The controller inputs from this step's percepts."""
        s, c = self.sensors, self.cfg
        percepts_to_inputs(
            self.robot_arrays,
            s.ground_noise_row(),
            c.sensors.ground.noise_sd,
            c.energy.capacity,
            c.robot.max_speed,
            self._spans,
        )
        if self._station_span is not None:
            a, b = self._station_span
            centres = self.floor.station_center
            if self.floor.stations_limited:  # a dark station's beacon is off
                centres = centres[self.station_reserve > 0.0]
            self.inputs[:, a:b] = station_sensor(
                self.pos, self.heading_cs, centres, self.cfg.sensors.station.range
            )
        for name, (a, b) in self._extra_spans:
            self.inputs[:, a:b] = self.extra_groups[name].compute(self.percepts)

    def _decide(self) -> None:
        self.controller.act(self.genome, self.inputs, self.ctrl_state, self.commands)

    def _actuate(self) -> None:
        sd = self.cfg.motors.noise_sd
        if sd > 0:
            row = self._motor_blocks.advance(self.streams["motor_noise"])
            self._wheel_noise = self._wheel_noise_rows[row]
        robot = self.cfg.robot
        drive(
            self.robot_arrays,
            self.body_arrays,
            self._wheel_noise,
            sd,
            robot.max_speed,
            robot.wheel_base,
            self.measure.needs_odometry,
            self.dt,
        )
        self.physics.send()

    def _read_bodies(self) -> None:
        """Poses, velocities and heading cos/sin from pymunk into the world's arrays."""
        self.physics.read(
            self.pos,
            self.heading,
            self.heading_cs,
            self.vel,
            self.angvel,
            self.obj_pos,
            self.obj_angle,
        )

    def _physics(self) -> None:
        """pymunk's step, then everything up to the performance measure in one compiled
        call (:func:`embodied.kernels.settle`): bodies read back, overlaps projected, scene
        and floor updated, batteries advanced (the energy phase)."""
        ph, sc, e, f = self.physics, self.scene, self.cfg.energy, self.floor
        start = (
            self._station_draws.next(self.streams["energy"]) if e.enabled and f.n_stations else 0
        )
        ph.step(self.dt, self.cfg.run.substeps)
        moved, m = settle(
            ph.fetch(), self.robot_arrays, self.body_arrays, sc.arrays, self.floor_arrays, start
        )
        if moved:
            ph.positions_written()
        if m < 0:
            sc.rebuild()

    def _after_physics(self) -> None:
        heading_cos_sin(self.heading, self.heading_cs)
        self.scene.update(self.pos, self.obj_pos, self.obj_angle)
        self.floor.under(self.pos, self.grey, self.powered, self.station)

    def _performance(self) -> None:
        p = self.percepts
        p.step = self.step_index
        if self.reward_fn is not None:
            self.reward[:] = self.reward_fn(p)
        self.measure.update(p, self.performance)

    def _guard(self) -> None:
        which, robot = first_nonfinite(
            self.pos, self.heading, self.commands, self.battery, self.performance, self.genome
        )
        if which < 0:
            return
        field = ("pos", "heading", "commands", "battery", "performance", "genome")[which]
        if self.cfg.record.numeric_guard == "clamp" and field in ("commands", "performance"):
            np.nan_to_num(self.commands, copy=False, nan=0.0, posinf=1.0, neginf=-1.0)
            np.nan_to_num(self.performance, copy=False, nan=0.0, posinf=1.0, neginf=0.0)
            return
        raise NumericalError(self.step_index, field, robot)

    # ------------------------------------------------------------------ protocol hooks

    def count_step(self, sent: int, heard: int, accepted: int) -> None:
        """Record this step's message counts (called by the protocol)."""
        self.step_sent, self.step_heard, self.step_accepted = sent, heard, accepted
        self.total_sent += sent
        self.total_heard += heard
        self.total_accepted += accepted

    def reset_robots(self, mask: np.ndarray) -> None:
        """Robots that got a new genome: fresh controller state and performance estimate."""
        self.ctrl_state[mask] = 0.0
        self.measure.reset(mask, self.performance)

    def refill(self, robots: np.ndarray) -> None:
        """Give these robots a battery at ``energy.initial`` (mEDEA revival)."""
        e = self.cfg.energy
        self.battery[robots] = e.initial * e.capacity
        self.enabled[robots] = self.battery[robots] > 0

    def set_genomes(self, genomes: np.ndarray) -> None:
        """Replace every genome (validation, experiments); lineage restarts."""
        self.genome[...] = self.genome_kind.clean(genomes)
        self.gene_source[...] = -1
        self.gene_time[...] = -1
        self.reset_robots(np.ones(self.n, dtype=bool))
        self.protocol.on_genomes_set(self)

    # ------------------------------------------------------------------ state

    STATE_ARRAYS = (
        "pos",
        "heading",
        "vel",
        "angvel",
        "obj_pos",
        "obj_angle",
        "commands",
        "wheels",
        "odometry",
        "battery",
        "enabled",
        "active",
        "alive",
        "charging_slot",
        "station_load",
        "grey",
        "powered",
        "station",
        "sent",
        "performance",
        "reward",
        "genome",
        "ctrl_state",
        "gene_source",
        "gene_time",
        "gene_founder",
        "inputs",
    )

    def state_dict(self) -> dict[str, Any]:
        """Everything needed to continue this run exactly (physics, arrays, generators)."""
        return {
            "arrays": {k: getattr(self, k).copy() for k in self.STATE_ARRAYS},
            "physics": self.physics.dumps(),
            "streams": self.streams.state(),
            "noise_blocks": {
                "sensor": self.sensors.noise_blocks.state(),
                "motor": self._motor_blocks.state(),
                "stations": self._station_draws.state(),
            },
            "stations": {"reserve": self.station_reserve.copy(), "dark": self.station_dark.copy()},
            "measure": self.measure.state_dict(),
            "memory": {k: v.copy() for k, v in self.percepts.memory.items()},
            "protocol": self.protocol.state_dict(),
            "processes": [proc.state_dict() for proc in self.processes],
            "sensors": {
                "ir_gain": self.sensors.ir_gain,
                "ir_offset": self.sensors.ir_offset,
                "light_gain": self.sensors.light_gain,
            },
            "scalars": {
                "step_index": self.step_index,
                "totals": (self.total_sent, self.total_heard, self.total_accepted),
            },
        }

    def load_state_dict(self, state: dict[str, Any]) -> None:
        """Restore a state from :meth:`state_dict` (same configuration and arena)."""
        for k, v in state["arrays"].items():
            dst = getattr(self, k)
            if dst.shape != v.shape:
                raise ValueError(f"state array {k} has shape {v.shape}, world has {dst.shape}")
            dst[...] = v
        self.physics.loads(state["physics"])
        self._make_body_arrays()
        self._read_bodies()
        self.streams.set_state(state["streams"])
        self.sensors.noise_blocks.set_state(state["noise_blocks"]["sensor"])
        self._motor_blocks.set_state(state["noise_blocks"]["motor"])
        self._station_draws.set_state(state["noise_blocks"].get("stations"))
        if "stations" in state:  # checkpoints before stations could run empty have none
            self.station_reserve[...] = state["stations"]["reserve"]
            self.station_dark[...] = state["stations"]["dark"]
        self.measure.load_state_dict(state["measure"])
        self.percepts.memory.clear()
        self.percepts.memory.update({k: v.copy() for k, v in state["memory"].items()})
        self.protocol.load_state_dict(state["protocol"])
        for proc, saved in zip(self.processes, state.get("processes", ()), strict=False):
            proc.load_state_dict(saved)
        for k, v in state["sensors"].items():
            getattr(self.sensors, k)[...] = v
        sc = state["scalars"]
        self.step_index = int(sc["step_index"])
        self.time = self.step_index * self.dt
        self.total_sent, self.total_heard, self.total_accepted = (int(x) for x in sc["totals"])
        self._after_physics()

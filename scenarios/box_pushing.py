"""Box pushing toward a light (Sprinkhuizen-Kuyper et al. 2000; Lee et al. 1998).

A 3 x 0.6 m corridor with a lamp at its far end (x = 3 m) holds four 10 cm boxes (100 g,
floor friction 0.4) in its first half; the robots start at the near end. A feed-forward
network (a perceptron without recurrence) reads six edge detectors and the two light
sensors. The edge detector of front IR sensor k is ``e_k = s_k - (s_{k-1} + s_{k+1}) / 2``
(missing neighbours read 0), mapped to [0, 1] by ``(e + 1) / 2``: a box edge seen by one
sensor stands out, a flat wall across all of them does not. (The papers describe six
edge-detector inputs; their exact definition was not available to us, so this is ours.)

The four fitness variants of Sprinkhuizen-Kuyper et al. (``task.fitness``), global or
local, internal or external, and four of ours:

``local_internal`` (default)
    per step, Lee et al.'s form on what the robot senses: ``1 - [(1 - s) + (1 - v) + w] / 3``
    with s the front IR reading (a box in front), v the forward ground speed and w the
    wheel-speed difference.
``global_internal``
    the state the robot can sense at the end of pushing: its light reading while a box
    is in front (``s * light``).
``local_light``
    ours: what a robot senses of box motion toward the light, ``s * v * a`` with a the
    alignment of the lamp with the heading (:func:`local_light`); 0 for driving in free
    space. In docs/box-sweep.md it did no better than ``local_internal`` (3 seeds).
``local_light_drive``
    ours: Lee et al.'s form with the forward speed counted toward the light only,
    ``a * v * (1 + s) / 2`` (:func:`local_light_drive`): 0.5 driving straight at the
    lamp, up to 1 pushing a box at it, 0 driving away from it or stuck. It pays the way
    to the boxes as well as the pushing, where ``local_light`` pays only the pushing,
    whose moments are too rare for a robot's energy to live on. With two lamps (10
    seeds, docs/results.md) PGTA on it evolves driving toward the lit lamp (energy 0.44
    against 0.03 without exchange), not box pushing: a robot stalls behind two boxes in
    a row and a stalled robot earns nothing. In a corridor 0.3 m wide with one box a
    light-only vehicle pushes it, but the reward pays a vehicle that avoids the box
    more, and PGTA does not evolve pushing there either.
``local_push``
    ours: ``local_light`` felt through the bumper, ``c * s * v * a`` (:func:`local_push`,
    c the contact sensor): pushing needs touching. In the narrow corridor the robots
    earned ``local_light`` mostly by trailing another robot toward the lamp, which
    their front IR sensors see as they see a box (docs/box_reward_sources.py).
``local_push_ahead``
    ours: ``local_push`` with s the smaller of the two front readings (+-12 degrees),
    something square ahead (:func:`local_push_ahead`). Alone in a lane
    (``task.lanes``) the robots earned ``local_push`` by driving along a lane wall,
    touching it, which one front sensor sees and the other does not. With 24 lanes and
    episodes (``task.episode = 60``) PGTA evolves pushing on it, and most in the
    papers' own trial (one lamp, one box ahead of the robot): 0.250 m of box travel per
    robot-minute against 0.012 without exchange (docs/results.md).
``local_external``
    the true velocity of the robot's own box toward the lit lamp, per step:
    Sprinkhuizen-Kuyper et al.'s local external fitness, the papers' measure of
    success, read by the arena (an overhead camera) and not by the robot. So it is not
    embodied evolution's own reward: it asks whether PGTA selects box pushing when told
    exactly what the papers counted. The velocity v, as a fraction of the robot's top
    speed, is signed: the reward is ``(1 + v) / 2`` (0.5 for a box at rest, 1 pushed
    toward the lit lamp at top speed, 0 away from it), so that with an energy threshold
    ``0.5 + x / 2`` (``performance.decay = performance.gain * (0.5 + x / 2)``) the
    energy integrates the box's net travel beyond x of the top speed. A first
    version paid ``max(v, 0)`` and so paid a robot that pushes its box one way whatever
    lamp is lit, while that lamp is lit (docs/box-sweep.md). It needs ``task.lanes``
    (at least two) and ``task.lamps = alternate`` or episodes (``task.episode``), where
    each box has one robot to credit (lane k's robot and its boxes); in a shared
    corridor no box belongs to one robot, and choosing it there is refused with that
    explanation. With 24 lanes PGTA
    selects it (energy 0.17 against 0.01 without exchange) and the boxes still do not
    go toward the lit lamp measurably; with episodes (``task.episode = 60``) the boxes
    do (0.072 m per robot-minute against 0.008 without exchange), and in the papers'
    own trial, one lamp and one box ahead of the robot, 0.204 against 0.012, level with
    a vehicle that drives toward the light (docs/results.md).
``global_external``
    Sprinkhuizen-Kuyper's global external fitness ``f = d(B_T, B_0) - d(B_T, R_T) / 2``
    (box displacement minus half the distance from box to robot at the end of a trial),
    paid as it accrues: PGTA has no trials, so each step pays its increment, the box's
    travel toward the lit lamp minus half the change of the robot's distance to its
    box, as ``(1 + v) / 2`` with v that increment over the robot's top-speed stride
    (clipped to [-1, 1]). Summed over the steps it is f toward the lit lamp, but for
    f's starting term: a box that reappears starts a new trial, and its jump away from
    the robot is not charged, so closing in on each new placement is paid in full.
    Unlike ``local_external`` it pays closing in on the box (0.75 at top speed), which
    a robot must do before it can push. The same layouts as ``local_external`` only.
    Every move of a robot near its box swings this reward around the threshold, and
    PGTA's energy, held to [0, 1], turns swings into energy: in docs/results.md the
    energies rise (0.47 against 0.14 without exchange) while the boxes go, if anywhere,
    away from the lit lamp; with episodes too (closing in pays anew from each fresh
    start).
    With one lamp its end-of-trial form is recorded every interval as
    ``external_sk_fitness``, with ``external_box_speed`` and ``external_box_progress``
    (mean box displacement toward the light, m); with two lamps or episodes the rows
    record the box travel toward the lit lamp instead (:class:`BoxMeasures`).

The reward feeds PGTA's virtual energy (``performance.route = energy``, ``e += (0.1 r -
0.04) dt``): a robot whose reward stays above 0.4 climbs to energy 1 and stops accepting
genes. That threshold is above a robot standing still (0.33) but below one driving
straight in free space (0.67), so it selects moving more than pushing; a threshold of 0.8
(between driving and pushing) left every robot's energy at 0 (docs/energy-sweep.md chose
the values, with a send floor of 0.1).

Boxes that keep paying (``task.respawn``, off by default): a box whose centre comes
within ``task.goal`` (0.3 m) of the lamp end is delivered and reappears at rest at a
random free place of the far part of the box area (x in [0.3, 0.4] of the corridor):
pushing a box to the light pays again and again, where a box left at the lamp end pays
nothing more. The rows then add ``external_delivered_per_robot_min`` (boxes delivered
per robot per minute), and the box progress counts the distance pushed across
reappearances.

Two lamps lit in turn (``task.lamps = alternate``, off by default): a lamp at each end
of the corridor, the far one lit first, the other after ``task.switch`` seconds (120),
and so on; the boxes start over the middle of the corridor (0.3 to 0.7 of its length,
rows 2 box sides apart, every other one shifted by half a gap), so that a robot meets
boxes whichever way it drives. With one lamp a robot that reached it has nothing left
to do and every box is pushed once; here pushing toward the lit lamp pays again after
every switch. With ``task.respawn`` a box whose centre comes within ``task.goal`` of
either end is delivered there (counted against the population at the dark end) and
reappears at a random free place of the middle (:class:`Lamps`). The rows then give
the box progress and speed toward the lamp lit at the time, the metres of box travel
toward it per robot per minute (``external_pushed_per_robot_min``), and the boxes
delivered (lit end minus dark end) and delivered wrong per robot per minute.

Lanes (``task.lanes``, 1 by default): that many copies of the corridor side by side,
walled apart along their whole length, one robot in each (``robots.count`` must equal
it), each lane with its own ``task.boxes`` boxes, lamps and start region; a delivered
box reappears in its own lane. The walls keep a robot alone with its boxes, as the
originals' single robot was, and hide the other lanes' lamps; genes pass between lanes
only when messages need no line of sight (``exchange.line_of_sight = false``, with an
``exchange.range`` that spans the lanes). In one shared corridor the robots earned the
rewards that pay nothing for driving mostly by trailing or pushing each other
(docs/box_reward_sources.py); in lanes there is no robot ahead to follow.

Episodes (``task.episode``, seconds, 0 by default; with two lamps a whole number of lamp
cycles, with one lamp not with ``task.respawn``): the arena starts over every episode,
as the originals' trials did: every box back at rest at its start place, every robot at
rest at a fresh pose of the start region (drawn from the ``task`` stream, as the first
placement), the far lamp lit. Genomes, energies and the measures carry on; only the
scene is reset. A central GA found pushing on the lanes with such trials and nothing
without them (docs/box-central.md). With one lamp, lanes and one box a lane, each lane
is the originals' trial: one robot, one box ahead of it on the centre line, one light
at the far end.

How this differs from the originals: a single robot and one box, evaluated in trials;
here 6 robots share the corridor (or each has its lane), one or several boxes, and gene
transfer (PGTA), in one run that never starts over unless ``task.episode`` is set.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from embodied import Arena, Light, MovableBox, Rect, Wall
from embodied.cli import scenario_main
from embodied.config import Config, ConfigError, param
from embodied.geometry import heading_cos_sin
from embodied.performance import Percepts
from embodied.placement import place_robots
from embodied.scenario import Evaluator, Scenario
from embodied.world import InputGroup, World


@dataclass(frozen=True)
class Task:
    fitness: str = param(
        "local_internal",
        choices=(
            "local_internal",
            "global_internal",
            "local_light",
            "local_light_drive",
            "local_push",
            "local_push_ahead",
            "local_external",
            "global_external",
        ),
        doc="which fitness variant drives evolution (the external ones, the arena's "
        "measures, only with task.lanes and two lamps or episodes)",
    )
    length: float = param(3.0, unit="m", lo=0.5, doc="corridor length for 6 robots")
    width: float = param(0.6, unit="m", lo=0.2, doc="corridor width")
    boxes: int = param(4, lo=1, hi=1000, doc="boxes for 6 robots")
    box_size: float = param(0.1, unit="m", lo=0.01, doc="box side")
    intensity: float = param(0.5, lo=0.0, lo_open=True, doc="lamp reading at 1 m on axis")
    respawn: bool = param(
        False, doc="a box delivered at the lamp end reappears at the far end of the box area"
    )
    goal: float = param(
        0.3,
        unit="m",
        lo=0.0,
        lo_open=True,
        doc="a box whose centre is this near the lamp end wall is delivered (task.respawn)",
    )
    lamps: str = param(
        "one",
        choices=("one", "alternate"),
        doc="one lamp at the far end, always lit; or two, one at each end, lit in turn "
        "(boxes then spread over the middle of the corridor)",
    )
    switch: float = param(
        120.0,
        unit="s",
        lo=0.0,
        lo_open=True,
        doc="with task.lamps = alternate, how long each lamp stays lit before the other",
    )
    lanes: int = param(
        1,
        lo=1,
        hi=64,
        doc="parallel copies of the corridor side by side, walled apart along their "
        "length, one robot each (robots.count = lanes), each with task.boxes boxes and "
        "its own lamps; genes pass between lanes only with exchange.line_of_sight false",
    )
    episode: float = param(
        0.0,
        unit="s",
        lo=0.0,
        doc="every this many seconds the arena starts over: boxes back at their start "
        "places, robots at fresh places of the start region, the far lamp lit; genomes "
        "and energies carry on (0: never; with task.lamps = alternate a whole number of "
        "lamp cycles, with one lamp not with task.respawn)",
    )


INTERNAL = "local_internal, global_internal, local_light, local_light_drive, local_push or "
INTERNAL += "local_push_ahead"


def _refuse_external(t: Task) -> None:
    """Refuse an external fitness where it cannot be one robot's reward."""
    if not t.fitness.endswith("_external"):
        return
    if t.lanes < 2:
        raise ConfigError(
            "task.fitness",
            t.fitness,
            f"{INTERNAL}; {t.fitness} needs task.lanes >= 2, where each box has one robot "
            "to credit (a robot cannot sense box positions, and in a shared corridor no "
            "box belongs to one robot)",
        )
    if not _tracked(t):
        raise ConfigError(
            "task.fitness",
            t.fitness,
            f"{INTERNAL}; {t.fitness} in lanes needs two lamps (task.lamps = alternate) or "
            "episodes (task.episode > 0): with one lamp that never starts over a box is "
            "pushed once",
        )


def _tracked(t: Task) -> bool:
    """Whether the :class:`Lamps` process runs: two lamps, or episodes."""
    return t.lamps == "alternate" or t.episode > 0


LAMP_LIT, LAMP_DARK = (255, 200, 0), (70, 70, 70)  # viewer colours of the two lamps
LANE_WALL = 0.01  # m, the walls between lanes (task.lanes)
MIDDLE = (0.3, 0.7)  # with two lamps, boxes start and reappear in this part of the length


def _grid(t: Task, width: float) -> int:
    """Rows of boxes with two lamps: 2 box sides apart across the corridor, at least one
    (three in the default corridor, the middle one on the centre line, where a robot
    driving at a lamp goes)."""
    return max(1, int(width / (2 * t.box_size) + 1e-9))


def _row_gap(t: Task, count: int, length: float, width: float) -> float:
    """The distance between neighbouring boxes of a row (inf for one box a row)."""
    if t.lamps == "one":  # two rows, alternating, over 0.35 to 0.55 of the length
        return 2 * 0.2 * length / (count - 1) if count > 1 else math.inf
    rows, span = _grid(t, width), (MIDDLE[1] - MIDDLE[0]) * length
    cols = -(-count // rows)
    if rows == 1:
        return span / (cols - 1) if cols > 1 else math.inf
    return span / (cols - 0.5)  # odd rows shifted by half a gap, the last at the end


def _check_layout(t: Task) -> None:
    """Refuse more boxes than the box area holds 1.5 box sides apart (design size)."""
    fits = [n for n in range(1, 1001) if _row_gap(t, n, t.length, t.width) >= 1.5 * t.box_size]
    if t.boxes > max(fits, default=1):
        where = "0.3 to 0.7" if t.lamps == "alternate" else "0.35 to 0.55"
        raise ConfigError(
            "task.boxes",
            t.boxes,
            f"at most {max(fits, default=1)}: boxes of {t.box_size:g} m 1.5 sides apart "
            f"in the {t.length:g} x {t.width:g} m corridor over {where} of its length",
        )


def _box_places(t: Task, count: int, length: float, width: float) -> list[tuple[float, float]]:
    """Box centres. One lamp: two rows over 0.35 to 0.55 of the length, near the robots'
    start (a single box on the centre line, ahead of the robots, as the originals' one
    box). Two lamps: rows 2 box sides apart across the corridor over its middle (0.3
    to 0.7 of the length), every other row shifted by half a gap, so that a robot
    driving along the corridor meets boxes wherever it drives."""
    if t.lamps == "one":
        xs = np.linspace(0.35 * length, 0.55 * length, count)
        ys = width * (0.3 + 0.4 * (np.arange(count) % 2)) if count > 1 else [width / 2]
        return [(float(x), float(y)) for x, y in zip(xs, ys, strict=True)]
    rows = _grid(t, width)
    gap = _row_gap(t, count, length, width)
    gap = 0.0 if math.isinf(gap) else gap
    places = []
    for k in range(count):
        r, c = k % rows, k // rows
        x = MIDDLE[0] * length + (c + 0.5 * (r % 2)) * gap
        places.append((float(x), float(width * (r + 0.5) / rows)))
    return places


def _lamp_steps(cfg: Config) -> tuple[int, int]:
    """(steps a lamp stays lit, steps an episode lasts, 0 for none) at ``run.dt``."""
    return max(1, round(cfg.task.switch / cfg.run.dt)), round(cfg.task.episode / cfg.run.dt)


def _check_episode(cfg: Config) -> None:
    """Refuse episodes shorter than a step, with two lamps episodes that would not start
    with the far lamp lit, and with one lamp episodes of boxes that reappear (each
    episode puts the boxes back itself)."""
    t = cfg.task
    if t.episode <= 0:
        return
    period, steps = _lamp_steps(cfg)
    if t.lamps == "one":
        if steps < 1:
            raise ConfigError("task.episode", t.episode, f"0 or at least run.dt ({cfg.run.dt:g} s)")
        if t.respawn:
            raise ConfigError(
                "task.respawn",
                t.respawn,
                "false with task.lamps = one and task.episode > 0 (every episode puts "
                "the boxes back at their start places)",
            )
        return
    if steps < 1 or steps % (2 * period):
        raise ConfigError(
            "task.episode",
            t.episode,
            f"0 or a whole multiple of 2 x task.switch ({2 * period * cfg.run.dt:g} s, "
            f"task.switch in whole steps of run.dt {cfg.run.dt:g} s), so that every "
            "episode starts with the far lamp lit",
        )


def arena(cfg: Config) -> Arena:
    t = cfg.task
    _refuse_external(t)
    _check_layout(t)
    _check_episode(cfg)
    if t.lamps == "alternate" and t.respawn and t.goal >= MIDDLE[0] * t.length:
        raise ConfigError(
            "task.goal",
            t.goal,
            f"under {MIDDLE[0] * t.length:g} m (0.3 of task.length) with task.lamps = "
            "alternate, where boxes reappear from 0.3 of the length on",
        )
    if t.lanes > 1:
        return _lane_arena(cfg)
    count = t.boxes
    if cfg.arena.scale_with_robots:
        count = max(1, round(t.boxes * cfg.robots.count / SCENARIO.reference_robots))
    boxes = tuple(
        MovableBox(xy, (t.box_size, t.box_size), mass=0.1, friction=0.4)
        for xy in _box_places(t, count, t.length, t.width)
    )
    return Arena.rectangle(
        t.length,
        t.width,
        objects=boxes,
        lights=_lamps_at(t, t.width / 2),
        start=Rect(0.0, 0.0, 0.3 * t.length, t.width),
    )


def _lamps_at(t: Task, y: float) -> tuple[Light, ...]:
    """A corridor's lamps at height y: the far one, or the near and the far one."""
    far = Light((t.length - 0.02, y), t.intensity)
    return (far,) if t.lamps == "one" else (Light((0.02, y), t.intensity), far)


def _lane_arena(cfg: Config) -> Arena:
    """``task.lanes`` corridors side by side, ``LANE_WALL`` apart, lane k from y = k
    (width + LANE_WALL): its own boxes (``task.boxes``, lane by lane in the objects),
    lamps (near and far per lane, in lane order) and start region, so that robot k
    starts in lane k. The walls run the whole length, so a lane's lamps are not seen
    from the others (walls occlude light) and nothing crosses but messages sent
    without line of sight. ``meta["lanes"]`` keeps each lane's (y0, y1); the arena is
    designed for one robot a lane, so it is not scaled with the robot count."""
    t = cfg.task
    if cfg.robots.count != t.lanes:
        raise ConfigError(
            "robots.count",
            cfg.robots.count,
            f"equal to task.lanes ({t.lanes}): one robot in each lane",
        )
    pitch = t.width + LANE_WALL
    bands = tuple((k * pitch, k * pitch + t.width) for k in range(t.lanes))
    boxes = tuple(
        MovableBox((x, y0 + y), (t.box_size, t.box_size), mass=0.1, friction=0.4)
        for y0, _ in bands
        for x, y in _box_places(t, t.boxes, t.length, t.width)
    )
    walls = tuple(
        Wall((0.0, y1 + LANE_WALL / 2), (t.length, y1 + LANE_WALL / 2), LANE_WALL)
        for _, y1 in bands[:-1]
    )
    return Arena.rectangle(
        t.length,
        bands[-1][1],
        obstacles=walls,
        objects=boxes,
        lights=tuple(lamp for y0, y1 in bands for lamp in _lamps_at(t, (y0 + y1) / 2)),
        start=tuple(Rect(0.0, y0, 0.3 * t.length, y1) for y0, y1 in bands),
        meta={"lanes": bands, "reference_robots": t.lanes},
    )


def _bands(world: World) -> list[tuple[float, float]]:
    """Each box's (y0, y1) band to reappear in: its lane's, or the whole arena's."""
    _, y0, _, y1 = world.arena.bounds
    lanes = world.arena.meta.get("lanes")
    m = world.obj_pos.shape[0]
    if not lanes:
        return [(y0, y1)] * m
    s, per = world.arena.meta.get("scale", 1.0), m // len(lanes)
    return [(y0 + lanes[j // per][0] * s, y0 + lanes[j // per][1] * s) for j in range(m)]


def _free_place(
    world: World,
    j: int,
    span: tuple[float, float],
    half: float,
    clear: float,
    rng: np.random.Generator,
    band: tuple[float, float],
) -> tuple[float, float] | None:
    """A random place for box j (half side ``half``) with x in ``span`` (fractions of the
    arena's length) and y across ``band`` (its lane), more than ``clear`` from every
    robot and 3 half sides from every other box; at most 16 draws from ``rng``, None if
    none was free."""
    x0, _, x1, _ = world.arena.bounds
    (y0, y1), length = band, x1 - x0
    width = y1 - y0
    others = np.delete(world.obj_pos, j, axis=0)
    for _ in range(16):
        x = x0 + rng.uniform(*span) * length
        y = y0 + rng.uniform(half + 0.01, width - half - 0.01)
        d_r = np.hypot(world.pos[:, 0] - x, world.pos[:, 1] - y)
        d_b = np.hypot(others[:, 0] - x, others[:, 1] - y)
        if (d_r > clear).all() and (d_b > 3 * half).all():
            return float(x), float(y)
    return None


def _put(world: World, j: int, x: float, y: float) -> None:
    """Box j at (x, y), at rest and square (physics and the world's arrays)."""
    body = world.physics.object_bodies[j]
    body.position = (x, y)
    body.velocity = (0.0, 0.0)
    body.angle = 0.0
    body.angular_velocity = 0.0
    world.obj_pos[j] = (x, y)
    world.obj_angle[j] = 0.0


class Deliveries:
    """Boxes that reach the lamp reappear at the far end (``task.respawn``; a process).

    A box whose centre comes within ``task.goal`` of the lamp end wall is delivered: it
    is counted and put back, at rest and square, at a random place of the far part of
    the box area (x in [0.3, 0.4] of the corridor, y across it), clear of the robots and
    the other boxes; places are drawn from the run's ``task`` stream, and a box that
    finds no free place in 16 draws tries again at the next step. So pushing a box to
    the light pays again and again, where a box left at the lamp end pays nothing more.
    ``carried`` keeps, per box, the distance toward the light that its reappearances
    took away, so that the external box progress stays the distance pushed.
    """

    def __init__(self, cfg: Config) -> None:
        self.inputs: dict[str, InputGroup] = {}
        self.x0, self.length = 0.0, cfg.task.length
        self.goal, self.half = cfg.task.goal, cfg.task.box_size / 2
        self.delivered = np.zeros(0, dtype=np.int64)
        self.carried = np.zeros(0)
        self.clear = cfg.robot.radius + cfg.task.box_size * 0.75
        self.cfg = cfg

    def fresh(self) -> Deliveries:
        return Deliveries(self.cfg)

    def bind(self, world: World) -> None:
        x0, _, x1, _ = world.arena.bounds  # the arena as built (scaled with the robots)
        self.x0, self.length = x0, x1 - x0
        m = world.obj_pos.shape[0]
        self.delivered = np.zeros(m, dtype=np.int64)
        self.carried = np.zeros(m)
        self.bands = _bands(world)

    def step(self, world: World) -> None:
        due = np.flatnonzero(world.obj_pos[:, 0] >= self.x0 + self.length - self.goal)
        if not len(due):
            return
        world.physics.flush()  # this step's corrected positions first, not sent over ours
        rng = world.streams["task"]
        moved = False
        for j in due:
            xy = _free_place(world, j, (0.3, 0.4), self.half, self.clear, rng, self.bands[j])
            if xy is None:
                continue
            self.carried[j] += world.obj_pos[j, 0] - xy[0]
            self.delivered[j] += 1
            _put(world, j, *xy)
            moved = True
        if moved:
            world.scene.update(world.pos, world.obj_pos, world.obj_angle)

    def state_dict(self) -> dict[str, Any]:
        return {"delivered": self.delivered.copy(), "carried": self.carried.copy()}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        self.delivered = np.array(state["delivered"], dtype=np.int64)
        self.carried = np.array(state["carried"], dtype=float)


class Lamps:
    """Two lamps, one at each end of the corridor, lit in turn (``task.lamps =
    alternate``), or the one far lamp of a run in episodes (``task.episode``); a process.

    With one lamp it never switches (the far lamp is always the lit one) and the rest
    below holds as for two lamps with the far one lit. The far lamp (x = length) is
    lit first; every ``task.switch`` seconds the lit lamp
    goes dark and the other lights, at ``task.intensity``. The process writes the
    intensities into the sensors' light array (``world.sensors.lights``, read by the
    next step's sense phase), from the step index alone, so a run stays one function of
    its seed and a resumed run relights the same lamp (:meth:`load_state_dict`). So the
    task never ends for a robot at the lamp: pushing boxes toward the lit lamp pays
    again after every switch, and the boxes go back and forth.

    ``toward`` is, per box, the distance it moved toward the lamp lit at the time,
    summed over the steps (the external box progress; its rate is the box speed toward
    the lit lamp). With ``task.respawn`` a box whose centre comes within ``task.goal``
    of either end wall is delivered there, counted in ``delivered`` (the lit end) or
    ``wrong`` (the dark end), and put back at rest at a random free place of the middle
    of the corridor (x in [0.3, 0.7] of its length) drawn from the ``task`` stream; so
    boxes do not pile up at the ends, and a box left at the dark end is not delivered
    for free when its lamp lights.

    With ``task.fitness = local_external`` the process also writes each robot's reward
    (``world.reward``): ``(1 + v) / 2`` with v the distance its lane's boxes moved
    toward the lit lamp this step over the distance the robot covers in a step at top
    speed, clipped to [-1, 1] (robot k is alone in lane k, whose boxes are the k-th
    block of the objects). With ``global_external`` v also takes away half of this
    step's change of the robot's distance to its boxes (a box that reappears does not
    count as moving away).
    """

    def __init__(self, cfg: Config) -> None:
        self.inputs: dict[str, InputGroup] = {}
        self.cfg = cfg
        self.period, self.episode = _lamp_steps(cfg)  # steps per lamp, per episode
        self.pair = cfg.task.lamps == "alternate"  # two lamps per lane, else one
        self.respawn, self.goal = cfg.task.respawn, cfg.task.goal
        self.half = cfg.task.box_size / 2
        self.clear = cfg.robot.radius + cfg.task.box_size * 0.75
        self.x0, self.x1, self.level = 0.0, cfg.task.length, cfg.task.intensity
        self.lights = np.zeros((0, 3))
        self.lit = 1  # index of the lit lamp: 0 near end (x = 0), 1 far end
        self.credit = cfg.task.fitness if cfg.task.fitness.endswith("_external") else ""
        self.dist = np.zeros(0)  # each box's distance to its lane's robot (global_external)
        self.owner = np.zeros(0, dtype=np.intp)  # each box's robot (its lane's)
        self.stride = cfg.robot.max_speed * cfg.run.dt  # m a robot drives in a step
        self.lanes = cfg.task.lanes
        self.toward = np.zeros(0)
        self.prev = np.zeros(0)
        self.delivered = np.zeros(0, dtype=np.int64)
        self.wrong = np.zeros(0, dtype=np.int64)

    def fresh(self) -> Lamps:
        return Lamps(self.cfg)

    def bind(self, world: World) -> None:
        self.x0, _, self.x1, _ = world.arena.bounds
        self.lights = world.sensors.lights  # (2 lanes, 3): near, far per lane; in place
        self.level = float(self.lights[:, 2].max())  # the intensity as built (scaled)
        m = world.obj_pos.shape[0]
        self.toward = np.zeros(m)
        self.prev = world.obj_pos[:, 0].copy()
        self.delivered = np.zeros(m, dtype=np.int64)
        self.wrong = np.zeros(m, dtype=np.int64)
        self.bands = _bands(world)
        per = max(1, m // max(1, world.n))  # robot k owns the boxes of block k
        self.owner = np.minimum(np.arange(m) // per, world.n - 1)
        self.dist = self._distances(world)
        if self.pair:
            self._light(1)

    def _distances(self, world: World) -> np.ndarray:
        """(M,) each box's centre distance to the robot of its lane (:attr:`owner`)."""
        return np.hypot(*(world.obj_pos - world.pos[self.owner]).T)

    def _light(self, lit: int) -> None:
        self.lit = lit
        self.lights[:, 2] = 0.0
        self.lights[lit::2, 2] = self.level

    def draw(self) -> dict[str, tuple[np.ndarray, float, np.ndarray]]:
        """What a viewer draws (as for foraging's items): both lamps, the lit one yellow
        and the dark one grey, over the arena's static light markers."""
        rgb = np.array([LAMP_DARK if self.pair else LAMP_LIT] * len(self.lights), np.uint8)
        rgb[self.lit :: 2] = LAMP_LIT
        return {"lamps": (self.lights[:, :2].copy(), 0.03, rgb)}

    @property
    def sign(self) -> float:
        """+1 while the far lamp is lit, -1 while the near one is."""
        return 1.0 if self.lit == 1 else -1.0

    def step(self, world: World) -> None:
        moved = self.sign * (world.obj_pos[:, 0] - self.prev)
        self.toward += moved
        if self.credit:
            gain = moved
            if self.credit == "global_external":
                d = self._distances(world)
                gain = moved - 0.5 * (d - self.dist)
            per_lane = gain.reshape(self.lanes, -1).sum(axis=1)
            np.clip(per_lane / self.stride, -1.0, 1.0, out=world.reward)
            world.reward[:] = 0.5 * (1.0 + world.reward)
        if self.respawn:
            self._deliver(world)
        if self.episode and (world.step_index + 1) % self.episode == 0:
            self._start_over(world)
        if self.credit == "global_external":
            self.dist = self._distances(world)  # after a box reappeared or a new episode
        self.prev[:] = world.obj_pos[:, 0]
        lit = 1 - ((world.step_index + 1) // self.period) % 2  # the lamp of the next step
        if self.pair and lit != self.lit:
            self._light(lit)

    def _start_over(self, world: World) -> None:
        """A new episode (``task.episode``): every box at rest at its start place, every
        robot at rest at a fresh start pose (:func:`place_robots`, drawn from the
        ``task`` stream), as the run began; the step index puts the far lamp on."""
        world.physics.flush()
        for j in range(len(world.obj_pos)):
            _put(world, j, *world.obj_start[j])
        pos, heading = place_robots(world.arena, world.cfg, world.streams["task"])
        for i, body in enumerate(world.physics.robot_bodies):
            body.position = (float(pos[i, 0]), float(pos[i, 1]))
            body.angle = float(heading[i])
            body.velocity = (0.0, 0.0)
            body.angular_velocity = 0.0
        world.pos[:] = pos
        world.heading[:] = heading
        world.vel[:] = 0.0
        world.angvel[:] = 0.0
        heading_cos_sin(world.heading, world.heading_cs)
        world.scene.update(world.pos, world.obj_pos, world.obj_angle)

    def _deliver(self, world: World) -> None:
        x = world.obj_pos[:, 0]
        due = np.flatnonzero((x <= self.x0 + self.goal) | (x >= self.x1 - self.goal))
        if not len(due):
            return
        world.physics.flush()  # this step's corrected positions first, not sent over ours
        rng = world.streams["task"]
        moved = False
        for j in due:
            at_far = world.obj_pos[j, 0] >= self.x1 - self.goal
            xy = _free_place(world, j, MIDDLE, self.half, self.clear, rng, self.bands[j])
            if xy is None:
                continue
            (self.delivered if at_far == (self.lit == 1) else self.wrong)[j] += 1
            _put(world, j, *xy)
            moved = True
        if moved:
            world.scene.update(world.pos, world.obj_pos, world.obj_angle)

    def state_dict(self) -> dict[str, Any]:
        return {
            "lit": self.lit,
            "toward": self.toward.copy(),
            "prev": self.prev.copy(),
            "delivered": self.delivered.copy(),
            "wrong": self.wrong.copy(),
            **({"dist": self.dist.copy()} if self.credit == "global_external" else {}),
        }

    def load_state_dict(self, state: dict[str, Any]) -> None:
        if self.pair:
            self._light(int(state["lit"]))
        if "dist" in state:
            self.dist = np.array(state["dist"], dtype=float)
        self.toward = np.array(state["toward"], dtype=float)
        self.prev = np.array(state["prev"], dtype=float)
        self.delivered = np.array(state["delivered"], dtype=np.int64)
        self.wrong = np.array(state["wrong"], dtype=np.int64)


def processes(cfg: Config) -> list[Deliveries | Lamps]:
    if _tracked(cfg.task):
        return [Lamps(cfg)]
    return [Deliveries(cfg)] if cfg.task.respawn else []


def _deliveries(world: World) -> Deliveries | None:
    for proc in world.processes:
        if isinstance(proc, Deliveries):
            return proc
    return None


def _lamps(world: World) -> Lamps | None:
    for proc in world.processes:
        if isinstance(proc, Lamps):
            return proc
    return None


def edges(p: Percepts) -> np.ndarray:
    """Six edge detectors over the front IR sensors, in [0, 1]."""
    s = p.ir[:, :6]
    pad = np.pad(s, ((0, 0), (1, 1)))
    e = s - 0.5 * (pad[:, :-2] + pad[:, 2:])
    return np.clip((e + 1.0) / 2.0, 0.0, 1.0)


def reward(cfg: Config):
    fitness = cfg.task.fitness
    _refuse_external(cfg.task)
    if fitness.endswith("_external"):
        return None  # the Lamps process writes world.reward from the boxes' motion

    def local_internal(p: Percepts) -> np.ndarray:
        s = p.ir[:, 2:4].max(axis=1)
        v = np.clip(p.speed, 0.0, 1.0)
        w = np.abs(p.wheels[:, 0] - p.wheels[:, 1]) / 2
        return 1.0 - ((1.0 - s) + (1.0 - v) + np.clip(w, 0.0, 1.0)) / 3.0

    def global_internal(p: Percepts) -> np.ndarray:
        return p.ir[:, 2:4].max(axis=1) * p.light.max(axis=1)

    floor = LIGHT_FLOOR_SD * cfg.sensors.light.noise_sd
    if fitness == "local_light":
        return lambda p: local_light(p, floor)
    if fitness == "local_light_drive":
        return lambda p: local_light_drive(p, floor)
    if fitness == "local_push":
        return lambda p: local_push(p, floor)
    if fitness == "local_push_ahead":
        return lambda p: local_push_ahead(p, floor)
    return local_internal if fitness == "local_internal" else global_internal


LIGHT_FLOOR_SD = 2.5  # local_light ignores light readings under 2.5 noise sd


def local_light(p: Percepts, floor: float = 0.0) -> np.ndarray:
    """Pushing toward the light, from what the robot senses: ``s * v * a``.

    s is the front IR reading (a box in front), v the forward ground speed (0 when the
    robot, or the box it pushes, is stuck) and a the light alignment ``min(L) / max(L)``
    of the two light sensors at +-45 degrees: 1 facing the lamp, 0 with the lamp 45
    degrees or more off the heading (a cos+ sensor then reads 0), whatever the distance.
    a is 0 unless both readings exceed ``floor`` (the scenario uses 2.5 times the light
    noise sd, 0.05): with the lamp behind, both readings are noise, and their ratio
    would pay pushing away from the light about half as much as toward it. A box in
    front of a robot driving forward toward the lamp moves toward the lamp, so the
    product pays box motion toward the light and nothing for driving in free space,
    which Lee et al.'s sum pays 0.67 of its maximum.
    """
    s = p.ir[:, 2:4].max(axis=1)
    v = np.clip(p.speed, 0.0, 1.0)
    return s * v * _alignment(p, floor)


def _alignment(p: Percepts, floor: float) -> np.ndarray:
    """min / max of the two light readings, 0 unless both exceed ``floor`` (N,)."""
    light = np.clip(p.light[:, :2], 0.0, None)
    lo, hi = light.min(axis=1), light.max(axis=1)
    return np.divide(lo, hi, out=np.zeros_like(hi), where=(hi > 0.0) & (lo > floor))


def local_light_drive(p: Percepts, floor: float = 0.0) -> np.ndarray:
    """Driving toward the light, doubled with a box in front: ``a * v * (1 + s) / 2``.

    Lee et al.'s local reward (something in front, forward speed) with the forward
    speed counted only toward the light: a, v and s as in :func:`local_light` (a the
    light alignment, 0 under ``floor``; v the forward ground speed; s the front IR
    reading). A robot driving straight at the lamp earns 0.5, one pushing a box at it
    up to 1, one driving or pushing away from the lamp, or stuck, 0. Where
    :func:`local_light` pays only the rare moments of pushing, this also pays the way
    to the boxes toward the lamp, which pushes every box in the robot's path toward the
    light; an energy threshold above 0.5 (``performance.decay / performance.gain``)
    asks for pushing on top of that.
    """
    s = p.ir[:, 2:4].max(axis=1)
    v = np.clip(p.speed, 0.0, 1.0)
    return _alignment(p, floor) * v * (1.0 + s) / 2.0


def local_push(p: Percepts, floor: float = 0.0) -> np.ndarray:
    """Pushing toward the light, felt through the bumper: ``c * s * v * a``.

    :func:`local_light` with c, the contact sensor (1 when the body touches something,
    ``sensors.ir.contact_gap``). The front IR sensors see a robot ahead as they see a
    box, and a robot that trails another toward the lamp, close but not touching, earns
    :func:`local_light` as if it pushed: in the narrow corridor, frozen populations
    evolved on that reward earned 90 to 99 % of it with a robot in front and about none
    with the box (docs/box_reward_sources.py). A box moves only when touched, so this
    pays pushing, and trailing only while bumping into the robot ahead.
    """
    return p.contact * local_light(p, floor)


def local_push_ahead(p: Percepts, floor: float = 0.0) -> np.ndarray:
    """Pushing something square ahead toward the light: ``c * min(s2, s3) * v * a``.

    :func:`local_push` with the smaller of the two front IR readings (sensors 2 and 3,
    12 degrees either side of the heading) instead of the larger. A box pushed
    squarely covers both; a wall beside a robot that drives along it, touching it, is
    seen by the front sensor on its side and not by the other, which points away from
    it. Alone in a lane, robots earned :func:`local_push` that way (73 to 100 % of it
    with nothing ahead, docs/box_reward_sources.py).
    """
    s = p.ir[:, 2:4].min(axis=1)
    v = np.clip(p.speed, 0.0, 1.0)
    return p.contact * s * v * _alignment(p, floor)


class BoxMeasures(Evaluator):
    """True box progress toward the light, its speed, and Sprinkhuizen-Kuyper's fitness;
    with ``task.respawn`` also the boxes delivered per robot per minute.

    With reappearing boxes the progress of a box counts what its reappearances took away
    (:class:`Deliveries`), so it is the distance pushed toward the light since the start,
    and its speed the rate of that; Sprinkhuizen-Kuyper's f is taken from the box's
    start place as before (meaningless once boxes reappear). With two lamps
    (:class:`Lamps`) progress and speed are toward the lamp lit at the time, and the
    boxes delivered are those at the lit end minus those at the dark end; the rows
    add ``external_pushed_per_robot_min`` (metres of box travel toward the lit lamp
    per robot per minute, the population's pushing rate) and, with ``task.respawn``,
    ``external_wrong_per_robot_min``, the boxes delivered at the dark end."""

    def __init__(self, cfg: Config) -> None:
        self.last: np.ndarray | None = None
        self.last_step = 0
        self.last_delivered = 0
        self.last_toward = 0.0
        self.last_wrong = 0

    def row(self, world: World) -> dict[str, float]:
        b, b0 = world.obj_pos, world.obj_start
        lp = _lamps(world)
        if lp is not None:
            return self._lamps_row(world, lp)
        dv = _deliveries(world)
        x = b[:, 0] + dv.carried if dv is not None else b[:, 0]
        progress = x - b0[:, 0]
        if self.last is None:
            self.last, self.last_step = b0.copy(), 0
        dt = max(1, world.step_index - self.last_step) * world.dt
        speed = float(((x - self.last[:, 0]) / dt).mean())
        out = {"external_box_progress": float(progress.mean()), "external_box_speed": speed}
        self.last = b.copy()
        self.last[:, 0] = x
        nearest = np.linalg.norm(b[:, None, :] - world.pos[None, :, :], axis=-1).min(axis=1)
        sk = np.linalg.norm(b - b0, axis=1) - 0.5 * nearest
        out["external_sk_fitness"] = float(sk.mean())
        if dv is not None:
            got = int(dv.delivered.sum())
            minutes = max(1, world.step_index - self.last_step) * world.dt / 60.0
            out["external_delivered_per_robot_min"] = (got - self.last_delivered) / (
                world.n * minutes
            )
            self.last_delivered = got
        self.last_step = world.step_index
        return out

    def _lamps_row(self, world: World, lp: Lamps) -> dict[str, float]:
        """Progress (m per box) and speed (m/s per box) toward the lit lamp, the same
        motion as metres of box travel toward the lit lamp per robot per minute; net
        boxes delivered at the lit end and those at the dark end, per robot per minute."""
        dt = max(1, world.step_index - self.last_step) * world.dt
        m = max(1, len(lp.toward))
        toward = float(lp.toward.sum())
        out = {
            "external_box_progress": toward / m,
            "external_box_speed": (toward - self.last_toward) / (m * dt),
            "external_pushed_per_robot_min": (toward - self.last_toward) / (world.n * dt / 60),
        }
        self.last_toward = toward
        if lp.respawn:
            got, wrong = int(lp.delivered.sum()), int(lp.wrong.sum())
            per = world.n * dt / 60.0
            out["external_delivered_per_robot_min"] = (
                got - self.last_delivered - (wrong - self.last_wrong)
            ) / per
            out["external_wrong_per_robot_min"] = (wrong - self.last_wrong) / per
            self.last_delivered, self.last_wrong = got, wrong
        self.last_step = world.step_index
        return out

    def state_dict(self) -> dict[str, Any]:
        return {
            "last": None if self.last is None else self.last.copy(),
            "step": self.last_step,
            "delivered": self.last_delivered,
            "toward": self.last_toward,
            "wrong": self.last_wrong,
        }

    def load_state_dict(self, state: dict[str, Any]) -> None:
        self.last, self.last_step = state["last"], state["step"]
        self.last_delivered = int(state.get("delivered", 0))
        self.last_toward = float(state.get("toward", 0.0))
        self.last_wrong = int(state.get("wrong", 0))


def score(cfg: Config) -> tuple[str, bool]:
    """What validation ranks by: the box travel toward the lit lamp per robot-minute with
    two lamps or episodes (their box progress sums that travel, so its mean over a trial
    grows with the trial's length), the mean box progress toward the light otherwise."""
    if _tracked(cfg.task):
        return "external_pushed_per_robot_min", True
    return "external_box_progress", True


def ignored(cfg: Config, keys: list[str]) -> list[str]:
    """A warning when lanes are set but genes cannot cross their walls, or seldom can
    because the exchange range is shorter than one lane pitch."""
    e, t = cfg.exchange, cfg.task
    if "task.lanes" not in keys or t.lanes < 2 or e.protocol == "none":
        return []
    if e.line_of_sight:
        return [
            f"task.lanes = {t.lanes} with exchange.line_of_sight = true: no genes "
            "cross the lane walls, so each robot evolves alone (set "
            "exchange.line_of_sight = false and an exchange.range of several lane pitches; "
            "docs/results.md's lane runs use 2 m)"
        ]
    pitch = t.width + LANE_WALL
    if e.range < pitch:
        return [
            f"task.lanes = {t.lanes} with exchange.range = {e.range:g} m: the lanes are "
            f"{pitch:g} m apart, so a robot hears the next lane only when both drive near "
            "their shared wall (docs/results.md's lane runs use 2 m)"
        ]
    return []


SCENARIO = Scenario(
    name="box_pushing",
    summary="robots paid for pushing boxes toward a light (Sprinkhuizen-Kuyper; Lee et al.); "
    "it evolves in episodes that start over (docs/results.md)",
    arena=arena,
    reference_robots=6,
    task=Task,
    reward=reward,
    inputs={"edges": InputGroup(6, edges, tuple(f"edge{k}" for k in range(6)))},
    processes=processes,
    evaluator=BoxMeasures,
    defaults={
        "robots.count": 6,
        "run.steps": 40_000,
        "controller.kind": "perceptron",
        "controller.recurrent": False,
        "controller.inputs": ["edges", "light"],
        "performance.measure": "reward",
        "performance.route": "energy",
        "performance.gain": 0.1,
        "performance.decay": 0.04,
        "performance.window": 50.0,
        "performance.initial": 0.0,
        "exchange.protocol": "pgta",
        "exchange.range": 0.3,
        "exchange.rate": 0.5,
        "exchange.send_floor": 0.1,
        "mutation.sigma": 0.1,
        "energy.enabled": False,
    },
    baseline={
        "controller.kind": "braitenberg",
        "controller.inputs": ["ir", "light"],
        "exchange.protocol": "none",
    },
    score=score,
    ignored=ignored,
    doc=__doc__ or "",
)

if __name__ == "__main__":
    scenario_main(SCENARIO)

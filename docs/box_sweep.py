"""Choose box pushing's reward and energy by a sweep: ``python docs/box_sweep.py``.

Issue 17, item 4: on Lee et al.'s local internal reward (``1 - [(1 - s) + (1 - v) + w] /
3``) a robot driving straight in free space earns 0.67 and one pushing a box up to 1, in
any direction; PGTA then selects driving, and the boxes moved toward the light no more
than without exchange (docs/results.md, 2026-12-16). Lee et al. (1998) and
Sprinkhuizen-Kuyper et al. (2000) judge a robot by the box's motion toward the light. The
cells here compare that reward (the scenario's earlier default) with ``local_light``
(``s * v * a``: a box in front, moving forward, the lamp ahead; scenarios/box_pushing.py),
which pays what a robot can sense of box motion toward the light and nothing for
driving, each through PGTA's virtual-energy integrator at two thresholds. A second table
(``LAMP_CELLS``) does the same with two lamps lit in turn and twelve boxes that reappear
(``task.lamps = alternate``), where pushing toward the lit lamp never ends, adding the
light-drive reward ``local_light_drive``. The PGTA rules are unchanged in every cell.

Each cell is a sweep of the scenario's default run length, ``--seeds`` replicates (3 by
default; replicate k has the same seed in every cell and in docs/make_results.py). The
rule and the table are in the page this writes, docs/box-sweep.md.

    nice -n 5 python docs/box_sweep.py --workers 2      # 45 runs, about 15 minutes
    nice -n 5 python docs/box_sweep.py --part two-lamps --workers 2   # 36 of them
    python docs/box_sweep.py --report-only
"""

from __future__ import annotations

import argparse
import contextlib
import json
import math
import sys
import time
from pathlib import Path
from typing import Any

from sweep_cells import run_cells, slug, tenth_mean

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"

FIT = "task.fitness"
G = "performance.gain"
D = "performance.decay"
K = "exchange.accept_exponent"
F = "exchange.send_floor"

# every cell pins all keys, so that a cell does not change when the chosen one becomes
# the scenario's default
CELLS: dict[str, dict[str, Any]] = {
    "Lee's reward, energy 0.4, k 1 (before)": {
        FIT: "local_internal",
        G: 0.1,
        D: 0.04,
        K: 1.0,
        F: 0.1,
    },
    "light reward, energy 0.02, k 4": {FIT: "local_light", G: 0.5, D: 0.01, K: 4.0, F: 0.1},
    "light reward, energy 0.05, k 4": {FIT: "local_light", G: 0.5, D: 0.025, K: 4.0, F: 0.1},
}
# two lamps lit in turn and twelve boxes that reappear in the middle (issue 17, item 4;
# task.lamps = alternate): pushing toward the lit lamp pays again after every switch
LAMPS = {"task.lamps": "alternate", "task.boxes": 12, "task.respawn": True}
SW = "task.switch"
NARROW_1 = {"task.boxes": 1, "task.width": 0.3}  # a corridor half as wide, one box
LANES_6 = {  # six such corridors side by side, one robot each, genes across the walls
    **NARROW_1,
    "task.lanes": 6,
    "exchange.line_of_sight": False,
    "exchange.range": 2.0,
}
LANES_24 = {"task.lanes": 24, "robots.count": 24}
LONG = {"run.steps": 120_000}


def _narrow_label(reward: str, decay: float, switch: float) -> str:
    """A narrow-corridor cell's label (gain 0.5, k 4): its reward, threshold and lamps."""
    lamps = "" if switch == 120.0 else f"{switch:g}-s lamps, "
    return f"two lamps, {reward}, energy {decay / 0.5:g}, k 4, {lamps}0.3-m corridor, 1 box"


def _lamp_cell(
    fitness: str,
    gain: float,
    decay: float,
    k: float,
    switch: float = 120.0,
    extra: dict[str, Any] | None = None,
) -> dict[str, Any]:
    """A two-lamp cell: LAMPS and ``extra`` (its own layout or robot), then the lamp
    period, the reward, the integrator and the acceptance exponent (send floor 0.1)."""
    return {**LAMPS, **(extra or {}), SW: switch, FIT: fitness, G: gain, D: decay, K: k, F: 0.1}


def _external_cells(name: str, fitness: str) -> dict[str, dict[str, Any]]:
    """Four lane cells on an arena-read measure, 30-s lamps: a net box travel of x = 0.0025
    and 0.01 of the top speed asked (energy threshold 0.5 + x / 2, the measure being 0.5
    at rest), with six lanes for the default run and with 24 lanes for 120,000 steps."""
    return {
        f"lanes, {name}, net {x:g}, k 4, 30-s lamps{tag}": _lamp_cell(
            fitness, 0.5, 0.5 * (0.5 + x / 2), 4.0, switch=30.0, extra={**LANES_6, **more}
        )
        for more, tag in (({}, ""), ({**LANES_24, **LONG}, ", 24 lanes, 120,000 steps"))
        for x in (0.0025, 0.01)
    }


LAMP_CELLS: dict[str, dict[str, Any]] = {
    "two lamps, Lee's reward, energy 0.4, k 1": _lamp_cell("local_internal", 0.1, 0.04, 1.0),
    "two lamps, light reward, energy 0.02, k 4, 30-s lamps": _lamp_cell(
        "local_light", 0.5, 0.01, 4.0, switch=30.0
    ),
    "two lamps, light-drive reward, energy 0.03, k 4": _lamp_cell(
        "local_light_drive", 0.5, 0.015, 4.0
    ),
    "two lamps, light-drive reward, energy 0.03, k 4, 30-s lamps": _lamp_cell(
        "local_light_drive", 0.5, 0.015, 4.0, switch=30.0
    ),
    # added after the 10-seed runs of the pick above: a robot (0.5 N) stalls behind two
    # boxes in a row (0.78 N of floor friction), and the rows put a box every 0.34 m
    "two lamps, light-drive reward, energy 0.03, k 4, 6 boxes": _lamp_cell(
        "local_light_drive", 0.5, 0.015, 4.0, extra={"task.boxes": 6}
    ),
    "two lamps, light-drive reward, energy 0.03, k 4, 1-N motors": _lamp_cell(
        "local_light_drive", 0.5, 0.015, 4.0, extra={"robot.max_force": 1.0}
    ),
    # added after those, from a probe: in a corridor 0.3 m wide the boxes form one row
    # on the centre line, with little room to steer round a box on the way to the lit
    # lamp (a light-only Braitenberg vehicle pushed boxes there)
    "two lamps, light-drive reward, energy 0.03, k 4, 0.3-m corridor, 1 box": _lamp_cell(
        "local_light_drive", 0.5, 0.015, 4.0, extra=NARROW_1
    ),
    "two lamps, light-drive reward, energy 0.03, k 4, 0.3-m corridor, 2 boxes": _lamp_cell(
        "local_light_drive", 0.5, 0.015, 4.0, extra={**NARROW_1, "task.boxes": 2}
    ),
    # added after the narrow corridor's 10-seed runs: at threshold 0.03 a robot that
    # drives toward the lamp and one that pushes a box both climb to energy 1
    "two lamps, light-drive reward, energy 0.1, k 4, 0.3-m corridor, 1 box": _lamp_cell(
        "local_light_drive", 0.5, 0.05, 4.0, extra=NARROW_1
    ),
    "two lamps, light-drive reward, energy 0.25, k 4, 0.3-m corridor, 1 box": _lamp_cell(
        "local_light_drive", 0.5, 0.125, 4.0, extra=NARROW_1
    ),
    "two lamps, light-drive reward, energy 0.03, k 4, 30-s lamps, 0.3-m corridor, 1 box": _lamp_cell(  # noqa: E501
        "local_light_drive", 0.5, 0.015, 4.0, switch=30.0, extra=NARROW_1
    ),
    "two lamps, light-drive reward, energy 0.015, k 4, 30-s lamps": _lamp_cell(
        "local_light_drive", 0.5, 0.0075, 4.0, switch=30.0
    ),
    # added after those cells' 10-seed runs: in the narrow corridor the light-drive
    # reward ranks a vehicle that avoids the box (energy 0.92) above one that pushes it
    # (0.48); the light reward pays the pushing only, so it ranks them the other way
    **{
        _narrow_label(name, d, sw): _lamp_cell(fit, 0.5, d, 4.0, switch=sw, extra=NARROW_1)
        for name, fit, d, sw in (
            ("light reward", "local_light", 0.01, 120.0),
            ("light reward", "local_light", 0.01, 30.0),
            ("light reward", "local_light", 0.005, 30.0),
            ("light reward", "local_light", 0.025, 30.0),
            # added after those four (2026-12-24): the light reward was earned by
            # trailing a robot (docs/box_reward_sources.py); the push reward needs the
            # bumper's contact
            ("push reward", "local_push", 0.0025, 30.0),
            ("push reward", "local_push", 0.005, 30.0),
            ("push reward", "local_push", 0.01, 30.0),
            ("push reward", "local_push", 0.005, 120.0),
        )
    },
    # added after those (2026-12-24): six lanes, one robot alone with its box in each
    # (task.lanes), genes passing between lanes without line of sight; nothing ahead to
    # trail or push but the box and the walls
    **{
        f"lanes, {name}, energy {d / 0.5:g}, k 4, {sw:g}-s lamps": _lamp_cell(
            fit, 0.5, d, 4.0, switch=sw, extra=LANES_6
        )
        for name, fit, d, sw in (
            ("push reward", "local_push", 0.0025, 30.0),
            ("push reward", "local_push", 0.005, 30.0),
            ("push reward", "local_push", 0.005, 120.0),
            ("light reward", "local_light", 0.005, 30.0),
            # added after those four: alone in a lane the robots earned the push reward
            # along the lane walls; the push-ahead reward needs both front sensors
            ("push-ahead reward", "local_push_ahead", 0.00125, 30.0),
            ("push-ahead reward", "local_push_ahead", 0.0025, 30.0),
            ("push-ahead reward", "local_push_ahead", 0.005, 30.0),
            ("push-ahead reward", "local_push_ahead", 0.0025, 120.0),
        )
    },
    # added after those: the push-ahead reward was earned at the box, too rarely for an
    # energy to live; so more robots (24 lanes) or three times as long, then both; then
    # the 24-lane pick with lamps of 60 s (one push from the middle to an end takes
    # longer than 30 s), a smaller mutation, or 48 lanes
    **{
        f"lanes, push-ahead reward, energy {d / 0.5:g}, k 4, {sw:g}-s lamps, {tag}": _lamp_cell(
            "local_push_ahead", 0.5, d, 4.0, switch=sw, extra={**LANES_6, **more}
        )
        for d, sw, tag, more in (
            (0.00125, 30.0, "24 lanes", LANES_24),
            (0.00125, 30.0, "120,000 steps", LONG),
            (0.0025, 30.0, "24 lanes", LANES_24),
            (0.0025, 30.0, "120,000 steps", LONG),
            (0.00125, 30.0, "24 lanes, 120,000 steps", {**LANES_24, **LONG}),
            (0.0025, 30.0, "24 lanes, 120,000 steps", {**LANES_24, **LONG}),
            (0.00125, 60.0, "24 lanes", LANES_24),
            (0.00125, 30.0, "24 lanes, sigma 0.05", {**LANES_24, "mutation.sigma": 0.05}),
            (0.00125, 30.0, "48 lanes", {"task.lanes": 48, "robots.count": 48}),
        )
    },
    # added after those (2026-12-24, later): the papers' own measure, the net motion of
    # the robot's box toward the lit lamp read by the arena (local_external, lanes only),
    # to tell whether PGTA selects pushing when it is paid exactly for it
    **_external_cells("signed external reward", "local_external"),
    # added after those: Sprinkhuizen-Kuyper's global external f paid as it accrues
    # (global_external), which also pays closing in on the box
    **_external_cells("SK f reward", "global_external"),
}
METRICS = {
    "external_box_progress": "box progress toward the light (m)",
    "external_sk_fitness": "Sprinkhuizen-Kuyper's f (m)",
    "mean_performance": "internal: PGTA energy",
    "max_performance": "internal: best robot's energy",
}
LAMP_METRICS = {
    "external_pushed_per_robot_min": "metres of box travel toward the lit lamp per robot-minute",
    "external_delivered_per_robot_min": "boxes delivered at the lit end minus the dark end, "
    "per robot-minute",
    "mean_performance": "internal: PGTA energy",
    "max_performance": "internal: best robot's energy",
}
LAMP_SCORE = "external_pushed_per_robot_min"
REACH = 0.9  # eligible when the best robot's energy reaches this on average (as energy_sweep)


def _fmt(m: float, lo: float, hi: float) -> str:
    return "n/a" if math.isnan(m) else f"{m:.3f} [{lo:.3f}, {hi:.3f}]"


def _settings(over: dict[str, Any]) -> str:
    g, d = over[G], over[D]
    lamps = f", lamps {over[SW]:g} s each" if SW in over else ""
    lamps += f", {over['task.boxes']} boxes" if SW in over else ""
    lamps += f", motors {over['robot.max_force']:g} N" if "robot.max_force" in over else ""
    lamps += f", corridor {over['task.width']:g} m wide" if "task.width" in over else ""
    lanes = over.get("task.lanes", 1)
    lamps += f", {lanes} lanes, exchange range {over['exchange.range']:g} m" if lanes > 1 else ""
    lamps += f", {over['run.steps']} steps" if "run.steps" in over else ""
    lamps += f", sigma {over['mutation.sigma']:g}" if "mutation.sigma" in over else ""
    return (
        f"fitness {over[FIT]}, gain {g:g}, decay {d:g} (threshold {d / g:g}), "
        f"k {over[K]:g}, floor {over[F]:g}{lamps}"
    )


def _table(
    work: Path, cells: dict[str, dict[str, Any]], metrics: dict[str, str], score: str
) -> tuple[list[str], str | None, float, int]:
    """One table's rows (markdown), the cell the rule picks (None: none eligible), the
    CPU seconds and the replicates per cell."""
    from embodied.sweep import mean_ci, read_metrics

    found, best, best_m, cpu, seeds = [], None, -math.inf, 0.0, 0
    for label, over in cells.items():
        folder = work / slug(label)
        if not (folder / "sweep.json").exists():
            continue
        plan = json.loads((folder / "sweep.json").read_text())
        runs = [r for r in (read_metrics(folder / r["folder"]) for r in plan["runs"]) if r]
        for r in plan["runs"]:
            with contextlib.suppress(OSError, ValueError, KeyError, TypeError):
                cpu += json.loads((folder / r["folder"] / "summary.json").read_text())[
                    "wall_time_s"
                ]
        if not runs:
            continue
        seeds = max(seeds, len(runs))
        cis = {m: mean_ci([tenth_mean(r, m) for r in runs]) for m in metrics}
        if cis["max_performance"][0] >= REACH and cis[score][0] > best_m:
            best, best_m = label, cis[score][0]
        found.append((label, over, len(runs), cis))
    lines = [
        "| cell | settings | n | " + " | ".join(f"`{m}` ({t})" for m, t in metrics.items()) + " |",
        "|---|---|---|" + "---|" * len(metrics),
    ]
    for label, over, n, cis in found:
        mark = " **(chosen)**" if label == best else ""
        vals = " | ".join(_fmt(*cis[m]) for m in metrics)
        lines.append(f"| {label}{mark} | {_settings(over)} | {n} | {vals} |")
    return (lines if found else []), best, cpu, seeds


def report(work: Path, docs: Path) -> str | None:
    """Write docs/box-sweep.md; return the chosen cells' labels."""
    from embodied.config import flatten
    from embodied.scenario import get_scenario

    table, best, cpu, seeds = _table(work, CELLS, METRICS, next(iter(METRICS)))
    lamps, best2, cpu2, seeds2 = _table(work, LAMP_CELLS, LAMP_METRICS, LAMP_SCORE)
    if not table and not lamps:
        return None
    steps = get_scenario("box_pushing").defaults["run.steps"]
    lines = [
        HEADER.format(stamp=time.strftime("%Y-%m-%d"), reach=REACH),
        f"{max(seeds, seeds2)} seeds per cell, {steps} steps per run unless a cell says "
        "otherwise, "
        f"{(cpu + cpu2) / 60:.0f} CPU-minutes. End = last 10 % of the run.",
        "",
        "## One lamp (the scenario's defaults)",
        "",
        *table,
        "",
    ]
    if best is None:
        lines.append("No cell is eligible by the rule: no best robot's energy reached it.")
    else:
        flat = flatten(get_scenario("box_pushing").config({}))
        chosen = CELLS[best]
        same = all(flat[k] == v for k, v in chosen.items())
        lines.append(
            f"Chosen by the rule: **{best}**. "
            + (
                "These are the scenario's defaults now."
                if same
                else "The scenario's defaults differ from it: "
                + ", ".join(f"`{k}` = {flat[k]!r}" for k, v in chosen.items() if flat[k] != v)
                + "."
            )
        )
    lines += ["", LAMPS_HEADER.format(reach=REACH).strip(), "", *lamps, ""]
    if lamps:
        if best2 is None:
            best2 = max(
                (lab for lab in LAMP_CELLS if (work / slug(lab) / "sweep.json").exists()),
                key=lambda lab: _score(work, lab),
            )
            lines.append(
                "No cell is eligible by the rule (no best robot's energy reached it); "
                f"the one with the highest box travel, **{best2}**, is the condition of the "
                "10-seed runs."
            )
        else:
            lines.append(
                f"Chosen by the rule: **{best2}**, the condition `two lamps` of the 10-seed "
                "runs in [results.md](results.md)."
            )
        lines.append("")
    lines.append(NOTES.format(reach=REACH).strip())
    lines.append("")
    docs.mkdir(parents=True, exist_ok=True)
    (docs / "box-sweep.md").write_text("\n".join(lines))
    return f"{best or 'no cell (none eligible)'}; two lamps: {best2}"


def _score(work: Path, label: str) -> float:
    """A two-lamp cell's mean box travel over the last tenth (the rule's fallback)."""
    from embodied.sweep import mean_ci, read_metrics

    folder = work / slug(label)
    plan = json.loads((folder / "sweep.json").read_text())
    runs = [r for r in (read_metrics(folder / r["folder"]) for r in plan["runs"]) if r]
    return mean_ci([tenth_mean(r, LAMP_SCORE) for r in runs])[0] if runs else -math.inf


HEADER = """# Choosing box pushing's reward and energy (issue 17, item 4)

Generated by `python docs/box_sweep.py` ({stamp}). Each cell is a sweep of the box-pushing
scenario with the settings shown pinned (all else the scenario's defaults), 3 replicates
whose seeds are those of replicates 0 to 2 in [results.md](results.md). "Lee's reward"
is `local_internal`, `1 - [(1 - s) + (1 - v) + w] / 3` (s front IR, v forward ground
speed, w wheel-speed difference): 0.67 for driving straight in free space. "Light reward"
is `local_light`, `s * v * a` with a = min / max of the two light sensors (1 facing the
lamp, 0 with it 45 degrees or more off the heading, and 0 unless both readings exceed
2.5 times the light noise sd, 0.05): a box in front of a robot driving
toward the lamp, what a robot can sense of the box's motion toward the light, and 0 for
driving in free space. Both feed PGTA's virtual-energy integrator `e += (gain * r -
decay) dt`; the threshold `decay / gain` is the mean reward above which a robot's energy
climbs to 1. k is `exchange.accept_exponent`, floor `exchange.send_floor`.

**Rule** (that of [energy-sweep.md](energy-sweep.md)): a cell is eligible when the best
robot's energy over the last 10 % of the run reaches {reach} on average over seeds (good
robots stop accepting genes); among eligible cells the one with the highest mean box
progress toward the light over the last 10 % is chosen and becomes the default. The
10-seed runs in [results.md](results.md) judge the claim.
"""

LAMPS_HEADER = """
## Two lamps lit in turn, boxes that reappear (`task.lamps = alternate`)

With one lamp the boxes are pushed once and stay, and a robot at the lamp has nothing
left to do. Here (`task.lamps = alternate`, `task.respawn = true`; 12 boxes and lamps
of 120 s unless the cell says otherwise) a lamp at each end of the corridor is lit in
turn; the boxes start in three rows over the middle (0.3 to 0.7 of the length), and a
box whose centre comes within 0.3 m of an end is delivered there (counted against the
population if that end is dark) and reappears at a random free place of the middle. So
pushing toward the lit lamp pays again after every switch, and the external measure is
a rate: the metres of box travel toward the lamp lit at the time, per robot-minute
(`external_pushed_per_robot_min`; boxes / robots x 60 times the mean box speed).
"Light-drive reward" is `local_light_drive`, `a * v * (1 + s) / 2` (0.5 driving
straight at the lamp, up to 1 pushing a box at it, 0 away from it).

**Rule** (stated before these runs, as for the table above): a cell is eligible when the
best robot's energy over the last 10 % of the run reaches {reach} on average over seeds;
among eligible cells the one with the highest mean box travel toward the lit lamp per
robot-minute over the last 10 % is chosen (if none is eligible, the one with the highest
box travel), and becomes the condition `two lamps` of [results.md](results.md), whose
10 seeds, beside no exchange and the Braitenberg vehicle on the same seeds, judge the
claim. The scenario's defaults stay one lamp. (The cells with 6 boxes, 1-N motors and
a 0.3-m corridor were added after those 10-seed runs; see below.)
"""


NOTES = """
## What the one-lamp sweep says (2026-12-16)

The light reward does not do better than Lee's: its box progress is 0.02 and -0.10 m
(thresholds 0.05 and 0.02) against 0.38 m, with intervals 1.5 to 3.6 m wide. In
two of its six runs (replicate 0 at both thresholds) the energies end at 0, no robot
sustaining the reward, and the boxes end 0.32 and 0.94 m away from the light; in the
four others the energies end between 0.38 and 0.86 and the boxes 0.11 to 0.35 m toward
it. Lee's reward brings every energy to 1 (the population freezes once all robots
drive) and the boxes 0.06 to 0.78 m toward the light. With 6 robots that rarely meet in
a 3-m corridor and four boxes that stay where they were last pushed, the box progress
of one run is mostly the drift of pushing that nothing selects, and three seeds cannot
tell the rewards apart; the rule keeps Lee's reward, the default already.

## What the two-lamp sweep says (2026-12-17)

We looked for the papers' own settings (arena, box count, fitness weights, trial
length) with the search tools ("Sprinkhuizen-Kuyper box pushing evolving", "Lee Hallam
Lund box pushing light task decomposition" and variants) and did not find their text, so
none of the settings here is theirs. The two-lamp cells ran in two rounds.

The first (8 cells, settings as above but the boxes in two rows 3 box sides apart, at
y = 0.15 and 0.45 m) left the centre line free, where a robot driving at a lamp goes;
its runs are kept in `sweeps/box-env-2rows`. Lee's reward froze every energy at 1 at
threshold 0.4 and left every energy at 0 at 0.8 (box travel toward the lit lamp -0.001
and 0.003 m per robot-minute); the light reward ended with energies of 0.02 and 0.05
(thresholds 0.02, 0.05), and the light-drive reward at thresholds 0.3 and 0.6 with every
energy at 0. We then measured the light-drive reward itself over 300 s without exchange
(3 seeds x 6 robots): random genomes earn 0 to 0.07, the Braitenberg vehicle 0.05 to
0.16, so thresholds of 0.3 and 0.6 were out of reach of any controller we had. At 0.03
and 0.06 (added then) the energies lived (mean 0.39 and 0.24) and the box travel was
0.020 [-0.049, 0.089] and 0.008 [-0.013, 0.028] m per robot-minute.

The second round, in the table above, has the boxes in three rows, one on the centre
line, and the two lamps 120 or 30 s each. In this layout, over 300 s without exchange (3
seeds), the vehicle, which turns away from boxes, moved them 0.001 to 0.005 m per
robot-minute, and the same vehicle without its IR inputs (pure phototaxis, which pushes
whatever is in its way) 0.03 to 0.07: pushing boxes straight down the corridor is hard
for a round robot, and 0.07 m per robot-minute is about what a controller that always
drives at the lit lamp gets. The rule picks the light-drive reward at
threshold 0.03 with 120-s lamps, but every cell's interval includes 0 and the box travel
is within 0.02 m per robot-minute of that of Lee's reward: on three seeds the sweep does
not separate the cells, and the 10-seed runs in [results.md](results.md) judge the claim.
With 30-s lamps the energies live as well (0.58 and 0.83 at thresholds 0.03 and 0.015)
but the box travel is no higher (0.007 and 0.019).

The cells with 6 boxes and 1-N motors were added after the pick's 10-seed PGTA runs had
ended with no pushing (see results.md), when we saw why pushing stops: a robot driving
straight at a box on the centre line pushes it at full speed, 0.25 m, until it meets the
next box of the row (0.34 m apart), and then stalls, because its motors
(`robot.max_force` 0.5 N) cannot overcome the floor friction of two boxes (2 x 0.39 N).
Six boxes (one gap of 0.8 m per row) left the energies at 0 in two of three runs and the
box travel at -0.010 [-0.037, 0.018]; 1-N motors, which push two boxes, moved the boxes
further but both ways (box progress toward the lit lamp -1.16, 0.15 and -0.73 m per box
over the run; travel in the last tenth 0.010 [-0.096, 0.115]). Neither changes the pick.

The two cells in a corridor 0.3 m wide (2026-12-23) came from a probe: there the boxes
lie in one row on the centre line, and a Braitenberg vehicle reading only its light
sensors, which drives past the boxes of the wide corridor, pushed them toward the lamp.
With one box (nothing to stall behind) or two (1.2 m apart) the box travel is 0.013
[-0.018, 0.044] and 0.012 [-0.046, 0.069] m per robot-minute, no better than the pick,
and no best robot's energy reaches 0.9 (0.73 and 0.66), so neither is eligible. The one
with the higher box travel, one box, is the condition of results.md's narrow-corridor
section (10 seeds, chosen before they ran): not reproduced there either.

At threshold 0.03 a robot that drives toward the lamp and one that pushes the box both
climb to energy 1, so PGTA cannot tell them apart; three more narrow-corridor cells,
added after those 10-seed runs, tried to separate them. Higher thresholds, 0.1 and 0.25
(driving at the lamp pays 0.5 at most, and only while a lamp is ahead), leave every
energy near 0 (best robot 0.06 and 0.02): a population that cannot live on its reward,
with no box travel (0.001 and -0.002). Lamps of 30 s, so that a robot that pushed a box
to the lit end waits less for the next switch, keep the energies alive (best robot
0.96, the only eligible narrow cell) but give 0.008 [-0.010, 0.027] m per robot-minute,
less than the one-box cell's 0.013 on the same seeds and than the pick's 0.020. Had it
been in the sweep before the 10-seed runs, the rule would have made it the narrow
corridor's condition, so results.md runs it on ten seeds too: not reproduced either.

## The light reward in the narrow corridor (2026-12-24)

In the narrow corridor the light-drive reward ranks a vehicle that turns away from the
box (energy 0.92) above the light-only vehicle that pushes it (0.48), and PGTA evolved
what it ranks. The light reward, `s * v * a`, pays the pushing toward the lit lamp and
nothing for driving, so it ranks them the other way. Four cells put it in the narrow
corridor with one box: thresholds 0.02 with 120-s lamps, and 0.01, 0.02 and 0.05 with
30-s lamps. Rule, stated before they ran: among these four cells, the one the table's
rule picks (eligible when the best robot's energy reaches {reach}; else the highest box
travel) is run on ten seeds in results.md's narrow-corridor section, beside the
conditions already there, and judged by that section's rule.

The four cells (same day): no cell is eligible, and none moves the box toward the lit
lamp (-0.004 to 0.011 m per robot-minute, every interval across 0). With 30-s lamps the
energies live at thresholds 0.01 and 0.02 (means 0.60 and 0.41) and die at 0.05 (0.00).
What pays: `python docs/box_reward_sources.py sweeps/box-env/<cell>/runs/*` freezes a
run's final genomes for 300 s and splits the reward by what is in front of the robot
that earns it. In the six runs of the two living 30-s cells, 90 to 99 % of the reward
was earned with another robot in front and at most 1 % with the box: the robots trail
each other toward the lit lamp, and their front IR sensors see the robot ahead as they
see a box. (With 120-s lamps: 20 to 75 % robot, the rest driving beside a wall; with the
light-drive reward, 55 to 80 % driving with nothing in front, 20 to 45 % trailing, none
with the box.) The rule picks the cell at threshold 0.05, whose energies are all 0 (no
selection); its ten seeds are in results.md.

## The push reward in the narrow corridor (2026-12-24)

`local_push` is the light reward gated by the bumper: `c * s * v * a`, with c the
contact sensor (1 when the body touches something). A box moves only when touched; a
robot trailing another does not touch it unless it bumps into it. Four cells, narrow
corridor with one box: thresholds 0.005, 0.01 and 0.02 with 30-s lamps, 0.01 with 120-s
lamps. Rule, stated before they ran: the table's rule among these four cells picks the
one run on ten seeds in results.md's narrow-corridor section, beside the conditions
already there, judged by that section's rule.

The four cells (same day): the energies live at thresholds 0.005 and 0.01 (best robot
0.99, 0.95 and 0.93: three cells eligible) and die down at 0.02 (0.56), and the box does
not move toward the lit lamp (-0.005 to 0.011 m per robot-minute, every interval across
0). What pays now, in the nine runs of the three eligible cells: the robot in front in
seven of them (50 to 99 % of the reward), the box in none (0 to 7 %). The robots push
each other toward the lit lamp, touching, which is what the gate asks for; in the other
two runs 64 and 96 % of the reward is earned with nothing ahead, touching a wall. The
rule picks threshold 0.01 with 120-s lamps (box travel 0.011 [-0.117, 0.138]); its ten
seeds are in results.md.

## Lanes (2026-12-24)

In one shared corridor every reward that pays nothing for driving was earned mostly
with another robot ahead. Lee et al. and Sprinkhuizen-Kuyper et al. evolved one robot
alone with its box. `task.lanes = 6` builds six corridors of the narrow cell's size (0.3
m, one box) side by side, walled apart along their length, one robot in each with its
own lamps; genes pass between lanes because messages need no line of sight
(`exchange.line_of_sight = false`, range 2 m: a robot hears the lanes near it). Four
cells: the push reward at thresholds 0.005 and 0.01 with 30-s lamps and 0.01 with
120-s lamps, and the light reward at 0.01 with 30-s lamps. Rule, stated before they
ran: the table's rule among these four cells picks the one run on ten seeds in
results.md (section "lanes"), beside no exchange and both vehicles on the same layout,
judged by the narrow corridor's rule (box travel toward the lit lamp above 0 and above
no exchange, intervals apart).

The four cells (same day): none eligible (best robot 0.06 to 0.65), no box travel
(-0.009 to 0.012 m per robot-minute, every interval across 0). Alone in its lane a
robot earns the rewards with nothing ahead: in the six runs of the light reward and of
the push reward at 0.005, 73 to 100 % of the reward came with neither a box nor a robot
in front, that is from the lane walls, which the front IR sensors see, and touch, when a
robot drives along a wall toward the lit lamp. The rule picks the push reward at 0.01
with 120-s lamps (the highest box travel, 0.012, with energies near 0).

The push-ahead reward (`local_push_ahead`, same day) is the push reward with the smaller
of the two front readings (12 degrees either side of the heading) where the push reward
takes the larger: a box pushed squarely covers both, a wall beside a robot driving
along it only one. Four lane cells: thresholds 0.0025, 0.005 and 0.01 with 30-s lamps,
0.005 with 120-s lamps. Rule, stated before they ran: as for the four lane cells above,
the table's rule among these four picks the one run on ten seeds in results.md's lanes
section, beside the conditions already there.

The four push-ahead cells (same day): none eligible (best robot 0.02 to 0.33), box
travel -0.010 to 0.020 m per robot-minute, every interval across 0. The reward is now
earned with the box ahead (84 % of it in the one run of the picked cell whose robots
earn anything), but so rarely that no energy lives. The rule picks threshold 0.005 with
30-s lamps (0.020).

Four more cells, added after those four and their ten-seed runs: the push-ahead reward
at thresholds 0.0025 and 0.005 (30-s lamps) with 24 lanes and 24 robots, and with six
lanes for 120,000 steps. Rule, stated before they ran: the table's rule among these
four picks the one run on ten seeds in results.md's lanes section.

The four with 24 lanes or 120,000 steps (same day): none eligible. With 24 lanes the
energies begin to live (best robot 0.71 and 0.45 at thresholds 0.0025 and 0.005), for
120,000 steps with six lanes they do not (0.00 and 0.09); box travel -0.001 to 0.015 m
per robot-minute, every interval across 0. The rule picks 24 lanes at threshold 0.0025
(0.015). Two more cells, added after its ten seeds (results.md): 24 lanes for 120,000
steps at thresholds 0.0025 and 0.005. Rule, stated before they ran: the table's rule
between these two picks the one run on ten seeds in results.md's lanes section.

The two (same day): running three times as long does not help. Energies 0.065 and
0.005 (best robot 0.36 and 0.10, against 0.71 and 0.45 after 40,000 steps in the cells
above), box travel 0.006 [-0.023, 0.034] and -0.011 [-0.025, 0.003]. The rule picks
threshold 0.0025.

Three more, added after those two and their ten seeds: the 24-lane pick (threshold
0.0025) with lamps of 60 s, since one push from the middle to an end takes longer than
30 s; with a mutation sigma of 0.05 instead of 0.1; and with 48 lanes and 48 robots.
Rule, stated before they ran: the table's rule among these three picks the one run on
ten seeds in results.md's lanes section. (With this many conditions tried, a row that
met the bar on one of them would say so.)

The three (same day): with 60-s lamps the best robot's energy reaches 0.9002 (the only
eligible cell; box travel 0.019 [-0.039, 0.077]); sigma 0.05 gives 0.64 (0.027
[-0.033, 0.087]) and 48 lanes 0.89 (0.005 [-0.000, 0.011]). The rule picks 60-s lamps.

## The papers' own measure (2026-12-24, later)

Every reward above is what a robot can sense, and none made the box go toward the lit
lamp. Lee et al. and Sprinkhuizen-Kuyper et al. scored a robot by the box's motion,
measured from outside. `task.fitness = local_external` pays each robot that measure,
read by the arena, not by the robot, so it is not embodied evolution's own reward; it
asks whether PGTA selects box pushing when paid exactly for it, which tells a reward
that misleads from a search that does not find.

**A first version, since replaced**, paid `max(v, 0)`, v the distance the robot's box
moved toward the lit lamp in a step over the distance the robot drives in a step at
top speed. Eight cells ran on it (3 seeds each, commit 3796709 has them): five on the
lanes layout with 30-s lamps (thresholds 0.0025, 0.01 and 0.05 with six lanes, 0.01
and 0.05 with 24), then, since the papers' evolution had far more robot-time than 6
robots for 4,000 s (6.7 robot-hours), 24 lanes for 120,000 steps at 0.0025 and 0.01
(80 robot-hours) and six lanes for 400,000 steps at 0.0025 (67). None moved the boxes:
box travel -0.005 to 0.011 m per robot-minute, every interval across 0, against 0.047
to 0.104 for the light-only vehicle. The energies lived at threshold 0.0025 (0.14 to
0.35) and died down above it. The rule's two picks ran on ten seeds: six lanes at
0.01, box travel 0.006 [-0.010, 0.021] (no exchange 0.002); 24 lanes for 120,000 steps
at 0.0025, 0.003 [-0.003, 0.010] (no exchange 0.000), with energies 0.202 [0.156,
0.249] against 0.010 without exchange: pushing was selected, its direction was not.
Replayed, three of those 24-lane runs moved their boxes 3.1 to 15.5 m toward the lit
lamp over the last 12,000 steps and 5.1 to 10.7 m away from it, net -2.0 to 6.2 m. The
reward charged nothing for pushing away, so a robot that pushes its box one way,
whatever lamp is lit, was paid half the time.

**The reward now** is `(1 + v) / 2` with v signed (clipped to [-1, 1]): 0.5 for a box at
rest, 1 pushed toward the lit lamp at top speed, 0 away. With the energy threshold
`0.5 + x / 2` a robot's energy integrates its box's net travel toward the lit lamp
beyond x of the top speed. Four cells, 30-s lamps: x = 0.0025 and 0.01 with six lanes
(40,000 steps), and with 24 lanes for 120,000 steps. Rule, stated before they ran: the
table's rule between the two six-lane cells and, apart, between the two 24-lane cells,
picks two conditions run on ten seeds in results.md's section on the papers' measure,
beside no exchange and both vehicles on the six-lane layout, judged by the lanes' rule.

The four (same day): none eligible (best robot 0.02 to 0.84). With six lanes, at x =
0.0025 one of the three runs' energies lived (0.27 on average) and the box travel was
-0.025 [-0.173, 0.122] m per robot-minute; at 0.01 every energy stayed near 0 (0.004).
With 24 lanes for 120,000 steps, at 0.0025 the box travel was 0.015 [0.003, 0.026],
the first interval of any box cell above 0 (three seeds), and at 0.01 -0.012 [-0.027,
0.003]. The rule picks x = 0.01 with six lanes (0.001) and x = 0.0025 with 24 lanes.

Four more, added after those four and their ten seeds: Sprinkhuizen-Kuyper et al.'s
global external fitness, `f = d(B_T, B_0) - d(B_T, R_T) / 2`, paid as it accrues
(`task.fitness = global_external`): each step pays `(1 + v) / 2` with v the box's
travel toward the lit lamp minus half the change of the robot's distance to its box,
over the top-speed stride. Summed, that is f toward the lit lamp (but for the starting
distance of each box that reappears, whose jump away is not charged). Unlike the signed
measure it also pays closing in on the box, the step before any push, which random
genomes must otherwise find unpaid. The same four cells (x = 0.0025 and 0.01, six
lanes for 40,000 steps and 24 lanes for 120,000). Rule, stated before they ran: as for
the signed cells, one pick per layout, both run on ten seeds in results.md's section
on the papers' measure, and the row takes the best of its PGTA conditions.

The four (same day): the energies live in every cell (0.32 to 0.48; best robot 0.66 to
0.97, both 24-lane cells eligible) while the boxes go, if anywhere, away from the lit
lamp (-0.024 to 0.001 m per robot-minute; -0.024 [-0.041, -0.007] with 24 lanes at
0.01). Replayed (six lanes at 0.01, seed 1), what the whole run paid summed to -0.45 m
(box travel -0.46 m, closing in 0.01 m; the jumps of reappearing boxes away from their
robots, which the reward does not charge, were -1.21 m more), yet the energies ended at
0.51. PGTA's energy
is held to [0, 1]: what a robot loses at 0 is forgotten, so a reward that swings
around the threshold, as this one does with every move of a robot near its box, keeps
the energy up by its swings alone. The same holds, more weakly, for the signed measure
above, whose swings come only from the box. The rule picks x = 0.01 with six lanes
(0.001) and x = 0.0025 with 24 lanes (-0.010, eligible, against -0.024).

A probe, not a cell (one seed, 12,000 steps, six lanes): in lanes 0.2 m wide, the
narrowest `task.width` allows, a robot can rarely pass the box, and the light-only
vehicle pushes it toward the lit lamp at 0.27 m per robot-minute (0.25 boxes delivered
per robot-minute). The light-drive reward still ranks the Braitenberg vehicle that
reads its IR sensors too, and pushes nothing, above it: energy 0.71 against 0.23 at
threshold 0.1. So a narrower lane would not make the light-drive reward select pushing.

## The light reward without its noise floor

The first version of `local_light` took a = min / max of the two readings whatever their
level. With the lamp behind a robot both readings are noise (sd 0.02, clipped at 0), and
their ratio is about 0.5 on average, so pushing a box away from the light paid about half
as much as pushing it toward the light. In its three runs at threshold 0.02 (same seeds
as here) the box progress toward the light ended at -0.83, 0.79 and -0.09 m: one
population pushed the boxes 0.8 m away from the lamp. The readings now count only above
2.5 noise sd (0.05, reached facing the lamp up to 2.7 m from it, so over the whole box
area).
"""


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--seeds", type=int, default=3)
    p.add_argument("--workers", type=int, default=1)
    p.add_argument("--work", type=Path, default=ROOT / "sweeps" / "box-env")
    p.add_argument("--steps", type=int, help="override run.steps (quick checks only)")
    p.add_argument("--report-only", action="store_true")
    p.add_argument("--docs", type=Path, default=DOCS, help="where box-sweep.md goes")
    p.add_argument("--quiet", action="store_true")
    p.add_argument(
        "--part",
        choices=("all", "one-lamp", "two-lamps"),
        default="all",
        help="run only the cells of one table (the report shows every finished cell)",
    )
    a = p.parse_args(argv)
    if not a.report_only:
        cells = {"all": {**CELLS, **LAMP_CELLS}, "one-lamp": CELLS, "two-lamps": LAMP_CELLS}[a.part]
        for _ in run_cells("box_pushing", cells, a.work, a.seeds, a.workers, a.steps, a.quiet):
            pass
    best = report(a.work, a.docs)
    if best is None:
        print("no finished cells", file=sys.stderr)
        return 1
    print(f"chosen {best}; wrote {a.docs / 'box-sweep.md'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""Regenerate docs/results.md and its figures from fresh runs.

Every experiment is a set of conditions of one scenario; each condition is an
``embodied sweep`` with the same seeds (replicate k of every condition shares its seed),
so the comparison is paired. Run folders go to ``--work`` (default ``sweeps/results``,
ignored by git); running the script again skips finished runs, so an interrupted
regeneration continues where it stopped. Figures go to ``docs/figures/``.

    python docs/make_results.py                 # everything: 80 to 90 CPU-minutes
    python docs/make_results.py --only phototaxis --seeds 5
    python docs/make_results.py --report-only   # tables and figures from existing runs

The survival experiment also validates every evolved population frozen (``embodied
validate``) beside random genomes and the vehicle; the phototaxis section shows the
validation gap measured by ``python docs/validation_gap.py`` when its ``gap.json`` is in
``--work``. The table at the top gives one row per published claim, its verdict by the
rule of its ``_judge_*`` function.

Numbers are means over seeds with 95 % t intervals. "Start" is the first recording
interval, "end" the mean over the last 10 % of the run.
"""

from __future__ import annotations

import argparse
import json
import math
import signal
import sys
import textwrap
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from embodied.config import set_args
from embodied.scenario import BRAITENBERG as BASELINE
from embodied.scenario import get_scenario

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(DOCS))  # box_sweep, beside this file

import page_cli  # noqa: E402
from box_sweep import LAMP_CELLS  # noqa: E402

from scenarios.survival import FOOD, RESERVE  # noqa: E402


@dataclass(frozen=True)
class Experiment:
    """One figure's worth of runs: conditions (label -> overrides) of a scenario."""

    name: str
    scenario: str
    title: str
    conditions: dict[str, dict[str, Any]]
    metrics: dict[str, str]
    plots: tuple[str, ...]
    fixed: dict[str, Any] = field(default_factory=dict)
    ratios: dict[str, tuple[str, str, str]] = field(default_factory=dict)
    comment: str = ""
    start_tenth: bool = False  # "start" is the mean over the first 10 % of the run
    # replicates of a condition when fewer than --seeds (controls whose spread is small)
    seeds: dict[str, int] = field(default_factory=dict)
    # metrics whose rise, last tenth minus first tenth of each run, gets a row (paired)
    rises: tuple[str, ...] = ()
    # plotted curves are means over blocks of this many metrics rows (survival: one
    # generation, so that the rise and fall within each generation does not hide the trend)
    smooth: int = 1
    smooth_span: str = "one generation"  # what ``smooth`` rows cover, for the caption


def axis_label(metric: str, doc: str) -> str:
    """A figure's y-axis label: the metric's description in its experiment's table
    ("external: mean distance to the lamp (m)" -> "mean distance to the lamp (m)";
    an internal measure says so), wrapped for the axis; the column name without one."""
    if not doc:
        return metric
    kind, _, text = doc.partition(": ")
    if kind not in ("internal", "external"):
        kind, text = "", doc
    text = f"{text} ({kind})" if kind == "internal" else text
    return "\n".join(textwrap.wrap(text, 40))


SURVIVAL_COMMENT = """
Bredeche & Montanier (2010) show mEDEA populations that, from random genomes, persist and
evolve behaviours that keep them supplied with energy. The rules here are those of the
reference implementation (roborobo3's TemplateMedea: one 400-step generation clock, a
uniform pick from the store, fixed sigma 0.1, a battery-dead robot mute but listening and
revived with a full battery only at the next boundary), and a battery lasts a quarter of
a generation, so a robot that does not recharge sends its genome for a quarter of each
generation only. The measures are now means over every step of a recording interval
(rows fall on generation boundaries, where every revived robot is alive: the alive
fraction sampled there read 0.30 -> 0.49 in the previous regeneration, with the same
configuration and seeds), and the time alive is taken over all robots, a stopped one
counting 0 (over the alive robots only, `external_mean_lifetime_s`, the parked
survivors of the first generations make it long from the start). The default condition
has the previous regeneration's configuration. The second condition is the station rate
the sweep in [survival-sweep.md](survival-sweep.md) picked on three seeds: 20 per second
against a drain of 10, so that a robot must stay 10 s on a station to refill (2.5 s at
50).

All 10 populations persist. From the first tenth of the run to the last, the alive
fraction rises from 0.46 [0.43, 0.48] to 0.59 [0.52, 0.66] (intervals do not overlap)
and the time alive from 14.5 [12.0, 17.0] to 22.9 [15.2, 30.6] s: the intervals overlap
by 2 s, but the paired rise, last tenth minus first in each run, is 8.4 [0.4, 16.4] s,
and 7 of 10 runs rise (from 11-13 s to 28-36 s in three of them). The on-station fraction
does not rise (0.19 to 0.20): it is about twice the stations' 9 % of the floor from the
start, because the survivors of the first generations are mostly random genomes parked
on a station, and what evolves is going to a station, charging and leaving: a store
holds one copy per sender and birth, so a genome spreads by the number of robots its
carrier meets, not by how long it is sent, and a robot that charges and drives on meets
more than one that stays (our reading of the rules, not measured here). At rate 20 the
on-station fraction rises a little (0.20 to 0.25, 7 of 10 runs) but the alive fraction
(0.43 to 0.51) and the time alive (12.4 to 18.5 s) no longer rise clearly, one population
nearly dies out (4 active robots at the end), and frozen, its genomes are no better than
random ones (0.24 against 0.26 alive): slower stations did not help. Genetic diversity
falls from 0.52 to 0.31 (it fell to 0.01 with the self-adaptive sigma of an earlier
version). The Braitenberg vehicle ignores the station sensor and, with no exchange,
nothing revives it: every robot is dead long before the end.

Frozen, the evolved populations keep 0.34 [0.29, 0.39] of their robots alive over 300 s,
against 0.28 [0.24, 0.32] for the random start genomes of the same seeds and 0.05 for the
vehicle (table below): far above the vehicle, and above random genomes by a paired
difference of 0.06 [-0.00, 0.13] that just fails to exclude 0 (with the alive fraction
sampled every 10 s, the previous regeneration's 0.067 [0.001, 0.132] just excluded it).
Without mEDEA's revivals the test is a different game: 32 charging places for 40 robots,
and a random genome that parks on a station keeps its place for the whole trial, which
is why random genomes do well. So with stations that never empty none of item 2's bars
is met as stated (the time alive misses by the overlap of its intervals, the frozen
comparison by 0.003);
the alive fraction, not one of the bars, rises clearly. Our population (40 robots, 8
stations of 4 places) is smaller than their 200 robots.

**Food that is consumed** (the last two conditions, `task.source = food` with the keys of
`FOOD` in scenarios/survival.py). Bredeche & Montanier fed mEDEA with energy points
that a robot consumes and that reappear after a delay; roborobo3's `template_medea` has
an item give a quarter of a full battery and regrow at a random place 100 iterations
later. Here 160 items for 40 robots lie on the floor, an item gives 25 of a battery of
100, is gone for 10 s once eaten and regrows at a random free place; a battery lasts 20
s (drain 5 per second, half a generation), and the robots read the IR sensors, a
4-sector food sensor (0.5 m) and their battery, with mEDEA's rules unchanged. A parked
robot starves, so harvesting has to be sought. The setting is the pick of the rule in
[survival-food-sweep.md](survival-food-sweep.md) (8 settings x 3 seeds, chosen before
these runs). With food there is no station to stand on, so item 2's on-station fraction
is read as the harvest rate, `external_harvest_per_robot_min`: food items eaten per
alive robot per minute (the battery harvested is 25 times that).

All 10 populations persist, and every bar of item 2 is met. From the first tenth of the
run to the last, the harvest rate rises from 11.3 [10.3, 12.2] to 13.8 [13.6, 14.0]
items per alive robot-minute and the time alive over all robots from 30.2 [23.8, 36.5]
to 75.4 [68.0, 82.8] s (intervals apart in both; both rise in every one of the 10 runs,
paired rises 2.6 [1.6, 3.5] items per minute and 45 [32, 58] s), with the alive fraction
0.75 -> 0.85 and the food left on the floor 0.66 -> 0.52: more of the robots live, each
eats more, and a fed robot lives through generation boundaries (it adopts a new genome
there without stopping), so the time alive exceeds a generation's 40 s. At 13.8 items
(345 battery units) per minute against a drain of 300 per minute the mean alive robot
lives on a surplus of a seventh. The harvest rate is per alive robot, so it does not
rise merely because more robots live (more of them share the same food). Frozen and
validated (below), the evolved genomes keep robots alive 49.6 [44.3, 54.9] s on
average over a 300-s trial, against 7.3 [5.3, 9.3] s for the random start genomes of
the same seeds (paired difference 42 [36, 49] s; every run's evolved genomes beat its
random ones) and 28.5 s for the Braitenberg vehicle, which drives straight and eats what
lies in its way (every evolved population beats it, the lowest at 40.7 s). Diversity
falls from 0.47 to 0.32, as with stations. So energy that is consumed, the original's
setting, gives mEDEA the selection pressure for harvesting that stations, which never
empty, did not.

**Stations that run empty** (the two conditions after food, `RESERVE` in
scenarios/survival.py). The same 8 stations, but each holds 800 (eight batteries) that
the batteries it charges use up; once empty it is dark for 30 s, giving nothing and
unseen by the station sensor, which then points at the nearest lit station, and is then
full again. A robot parked on a station that empties has 10 s of battery to find a lit
one, so parking no longer keeps a random genome alive. The setting is the pick of the
rule of [survival-sweep.md](survival-sweep.md) in
[survival-reserve-sweep.md](survival-reserve-sweep.md) (8 settings x 3 seeds, committed
before these runs); mEDEA's rules are unchanged. Replicates 0 to 2 have the sweep's
seeds (their runs are the sweep's, reused), so 3 of the 10 chose the setting; on the 7
other seeds alone every bar below still holds (the line under the validation table).
The vehicle's condition with these stations is the same run as without them: the
vehicles never empty a station (lit 1.000 throughout).

All 10 populations persist, and every bar of item 2 is met. From the first tenth of the
run to the last the on-station fraction rises from 0.13 [0.11, 0.16] to 0.22 [0.21,
0.24] and the time alive over all robots from 5.9 [5.0, 6.7] to 8.3 [7.9, 8.6] s
(intervals apart in both; both rise in every one of the 10 runs, paired rises 0.09
[0.07, 0.12] and 2.4 [1.5, 3.2] s), with the alive fraction 0.39 -> 0.46 and the
stations lit 0.69 -> 0.52: the robots find the stations and drain them faster. Frozen
(below), the evolved genomes keep 0.15 [0.14, 0.16] of the robots alive over a 300-s
trial against 0.10 [0.09, 0.11] for the random start genomes of the same seeds (paired
difference 0.05 [0.04, 0.06]) and 0.05 for the vehicle, and keep them alive 6.7 [5.3,
8.2] s on average against 4.9 [3.4, 6.4] (paired 1.9 [0.1, 3.6]) and 0.45 s. What
this does not show: the populations are bound by the stations' supply, not by their
behaviour alone. A station gives at most 800 per dark period plus the time it takes to
drain, so with about half the stations lit the 8 give roughly what 10 robots drain, and
revivals at each boundary (a full battery each) most of the rest (our arithmetic from
the lit fraction, not a measured energy budget). A robot is alive 0.46 of the time,
about 18 s of each 40-s generation, but in stretches: the time since a robot last
stopped (a stopped one counting 0) averages 8 s (a full battery lasts 10 s), against 23
s with stations that never empty, where parked robots live on and the alive fraction
ends at 0.59. What rises is the share of a fixed supply that the population harvests,
and the on-station fraction ends where the
unlimited stations' starts (0.2), from below rather than by parking.
"""

# PGTA's published rules in phototaxis (accept with 1 - e, no send floor), the defaults
# before docs/energy-sweep.md chose an acceptance exponent of 4 and a floor of 0.1
PUBLISHED = {
    "performance.gain": 0.05,
    "performance.decay": 0.01,
    "exchange.accept_exponent": 1.0,
    "exchange.send_floor": 0.0,
}
# navigation's defaults before the sweep: the running mean of Phi as PGTA's energy
NAVIGATION_BEFORE = {
    "performance.route": "mean",
    "performance.gain": 0.05,
    "performance.decay": 0.01,
    "exchange.accept_exponent": 1.0,
    "exchange.send_floor": 0.0,
    "performance.phi_backward": "zero",
}

# Controls re-run with fewer replicates to fit the CPU of one regeneration: the vehicle's
# spread between seeds is tiny (navigation free speed 0.757 to 0.758 over 10 seeds in the
# previous regeneration), and populations without exchange keep their random genomes.
CONTROL_SEEDS = {"baseline": 3, "no exchange": 5}

# survival at the station rate docs/survival_sweep.py chose on three seeds (rate 20);
# with 10 seeds it met none of item 2's bars, and the default went back to 50
SURVIVAL_RATE20_LABEL = "mEDEA, stations at rate 20 (the sweep's pick)"
SURVIVAL_RATE20 = {
    "task.station_rate": 20.0,
    "task.station_capacity": 4,
    "exchange.medea.lifetime": 400,
}

# survival with stations that run empty, at the setting docs/survival_reserve_sweep.py
# chose on three seeds (docs/survival-reserve-sweep.md)
SURVIVAL_RESERVE_LABEL = "mEDEA, stations that run empty (the sweep's pick)"
SURVIVAL_RESERVE_BASELINE = "baseline, stations that run empty"

# survival with food that is consumed (task.source = food) at the setting
# docs/survival_food_sweep.py chose on three seeds (docs/survival-food-sweep.md)
SURVIVAL_FOOD_LABEL = "mEDEA on food"
SURVIVAL_FOOD = dict(FOOD)
SURVIVAL_FOOD_BASELINE = "baseline on food"

# box pushing's light reward at the energy threshold of docs/box-sweep.md's second cell
BOX_LIGHT = {
    "task.fitness": "local_light",
    "performance.gain": 0.5,
    "performance.decay": 0.01,
    "exchange.accept_exponent": 4.0,
}
# box pushing with two lamps lit in turn and twelve boxes that reappear (task.lamps =
# alternate), at the cell docs/box_sweep.py chose on three seeds (docs/box-sweep.md)
BOX_LAMPS_CELL = "two lamps, light-drive reward, energy 0.03, k 4"
BOX_LAMPS = dict(LAMP_CELLS[BOX_LAMPS_CELL])
BOX_LAMPS_COMMENT = """
Lee et al. (1998) and Sprinkhuizen-Kuyper et al. (2000) evolved one robot, in trials, to
push one box toward a light; we did not find their papers' text (arena, box, fitness
weights, trial length), so every setting here is ours, and it differs from theirs in
kind: six robots share one corridor, twelve boxes and two lamps, and evolve during one
run by gene transfer (PGTA) on a reward each senses itself, where they evaluated one
robot with one box in separate trials. With one lamp (the two sections above) each box
is pushed once and stays, and a robot at the lamp has nothing left to do.
Here (`task.lamps = alternate`) a lamp at each end of the corridor is lit in turn, 120 s
each; twelve boxes start in three rows over the middle of the corridor, and a box whose
centre comes within 0.3 m of an end is delivered there (against the population if that
end is dark) and reappears at a random free place of the middle, so pushing toward the
lit lamp could pay for the whole run. The reward is ours, `local_light_drive`, `a * v *
(1 + s) / 2` (light alignment x forward speed, doubled with a box in front: 0.5 driving
at the lamp, up to 1 pushing a box at it), through the integrator at threshold 0.03 with
accept exponent 4: the pick of the rule in [box-sweep.md](box-sweep.md), stated before
these runs, from 7 cells x 3 seeds (whose replicates 0 to 2 are those here). The
external measure is a rate, the metres of box travel toward the lamp lit at the time per
robot-minute, over the last tenth of the run.

What evolves is the reward, not the pushing. The energy rises from 0.006 to 0.44 [0.24,
0.64], against 0.03 without exchange (intervals apart), so PGTA selects driving toward
the lit lamp; but the Braitenberg vehicle earns 0.93 on the same reward, and the box
travel toward the lit lamp ends at 0.001 [-0.023, 0.025] m per robot-minute with PGTA,
0.003 [-0.015, 0.020] without exchange and 0.002 [0.001, 0.003] for the vehicle (which
turns away from boxes): in the last tenth no condition moves boxes toward the lit lamp by
more than a few millimetres per robot-minute. With PGTA it is highest at the
start (0.08 [-0.01, 0.17], random genomes bumping into boxes) and falls as the energy
rises. Over whole runs the PGTA populations delivered 45 boxes at the lit end and 35 at
the dark end (10 runs), those without exchange 11 and 22, the vehicle none, and the mean
box moved 0.40 [-0.17, 0.97] m toward the lamp lit at the time against -0.09 [-0.36,
0.17] without exchange: a hint, intervals overlapping. Why pushing does not pay: a robot
that drives straight at a box on the centre line pushes it at full speed for 0.25 m,
until it meets the next box of its row, and then stalls, its motors (0.5 N) being too
weak for the floor friction of two boxes (2 x 0.39 N); a stalled robot earns nothing,
one that drives around the boxes keeps earning, so the reward selects avoiding boxes as
much as pushing them. Six boxes instead of twelve, or motors of 1 N, did not help in the
sweep (3 seeds each). So the verdict stays "not reproduced": in this corridor PGTA
evolves what its robot-sensible reward pays, driving toward the light, and box pushing
toward the light does not evolve on any of the three rewards we tried.
"""
# the same in a corridor 0.3 m wide, where the boxes form one row on the centre line: the
# narrow cell of docs/box-sweep.md that its rule picks (added after the runs above;
# neither of the two then in the sweep was eligible, so the one with the higher box travel)
BOX_NARROW_CELL = "two lamps, light-drive reward, energy 0.03, k 4, 0.3-m corridor, 1 box"
BOX_NARROW = dict(LAMP_CELLS[BOX_NARROW_CELL])
# the narrow cell with 30-s lamps, added to the sweep after the runs above: the rule
# would have picked it (the only eligible narrow cell), so it is run on ten seeds too
BOX_NARROW_30 = dict(
    LAMP_CELLS["two lamps, light-drive reward, energy 0.03, k 4, 30-s lamps, 0.3-m corridor, 1 box"]
)
# the narrow cell on the light reward that the sweep's rule picked among its four such
# cells (2026-12-24; none eligible, so the one with the highest box travel), stated and
# committed before these runs
BOX_NARROW_LIGHT = dict(
    LAMP_CELLS["two lamps, light reward, energy 0.05, k 4, 30-s lamps, 0.3-m corridor, 1 box"]
)
# and the pick among the four on the push reward (the light reward gated by the bumper;
# eligible: best robot's energy 0.9), stated and committed before these runs
BOX_NARROW_PUSH = dict(
    LAMP_CELLS["two lamps, push reward, energy 0.01, k 4, 0.3-m corridor, 1 box"]
)
# six lanes, one robot alone with its box in each: the lane cell the sweep's rule picked
# (2026-12-24; none eligible, so the highest box travel), stated before these runs
BOX_LANES = dict(LAMP_CELLS["lanes, push reward, energy 0.01, k 4, 120-s lamps"])
# and the pick among the four lane cells on the push-ahead reward (none eligible, so the
# highest box travel), stated before these runs
BOX_LANES_AHEAD = dict(LAMP_CELLS["lanes, push-ahead reward, energy 0.005, k 4, 30-s lamps"])
# and the pick among the four with 24 lanes or 120,000 steps (none eligible, so the
# highest box travel), stated before these runs
BOX_LANES_24 = dict(
    LAMP_CELLS["lanes, push-ahead reward, energy 0.0025, k 4, 30-s lamps, 24 lanes"]
)
# and the pick between the two 24-lane cells of 120,000 steps, stated before these runs
BOX_LANES_LONG = dict(
    LAMP_CELLS["lanes, push-ahead reward, energy 0.0025, k 4, 30-s lamps, 24 lanes, 120,000 steps"]
)
# and the pick among the three with 60-s lamps, sigma 0.05 or 48 lanes (the only one
# eligible: best robot's energy 0.90), stated before these runs
BOX_LANES_60 = dict(
    LAMP_CELLS["lanes, push-ahead reward, energy 0.0025, k 4, 60-s lamps, 24 lanes"]
)
# the papers' own measure, read by the arena (local_external, signed): the picks of the
# two six-lane cells and of the two 24-lane cells (none eligible, so the highest box
# travel in each), stated before these runs
BOX_EXTERNAL = dict(LAMP_CELLS["lanes, signed external reward, net 0.01, k 4, 30-s lamps"])
BOX_EXTERNAL_24 = dict(
    LAMP_CELLS[
        "lanes, signed external reward, net 0.0025, k 4, 30-s lamps, 24 lanes, 120,000 steps"
    ]
)
# and the picks of the four SK f cells (global_external), one per layout, stated before
# these runs
BOX_SK = dict(LAMP_CELLS["lanes, SK f reward, net 0.01, k 4, 30-s lamps"])
BOX_SK_24 = dict(
    LAMP_CELLS["lanes, SK f reward, net 0.0025, k 4, 30-s lamps, 24 lanes, 120,000 steps"]
)
# the two 24-lane picks above, in episodes of 60 s (task.episode): the trial structure
# under which a central GA found pushing (docs/box-central.md), stated before these runs
BOX_EPISODES = {**BOX_EXTERNAL_24, "task.episode": 60.0}
BOX_EPISODES_SK = {**BOX_SK_24, "task.episode": 60.0}
# and, added after those had run, a reward a robot senses: the 24-lane push-ahead pick of
# box_lanes (120,000 steps) in the same episodes, stated before its runs
BOX_EPISODES_AHEAD = {**BOX_LANES_LONG, "task.episode": 60.0}
# and, added after those, the six robots sharing the narrow corridor (box_narrow's 30-s
# lamps condition, light-drive reward) in the same episodes, stated before its runs
BOX_EPISODES_SHARED = {**BOX_NARROW_30, "task.episode": 60.0}
# the papers' own layout in those episodes: one lamp at the far end, always lit, one box
# a lane on its centre line ahead of the robot (no reappearing boxes: each episode puts
# them back); the papers' measure and the push-ahead reward, the two that evolved
# pushing with two lamps; stated before these runs
ONE_LAMP = {"task.lamps": "one", "task.respawn": False}
BOX_TRIALS = {**BOX_EPISODES, **ONE_LAMP}
BOX_TRIALS_AHEAD = {**BOX_EPISODES_AHEAD, **ONE_LAMP}
BOX_TRIALS_COMMENT = """
The section above gave PGTA the papers' trials in the two-lamp corridor that the
sections before it had built so that pushing never ends. This one gives it the papers'
own trial: in each of the 24 lanes one robot, one box on the lane's centre line ahead
of it (0.35 of the length from the near wall) and one lamp at the far end, always lit;
every 60 s (`task.episode`) the box goes back to its start place and the robot to a
fresh place of its start region (no boxes reappear: `task.respawn` is off, the episode
puts the box back). The conditions are the section above's papers' measure and
push-ahead reward, unchanged but for the one lamp, 120,000 steps (200 episodes), with
both vehicles, stated before these runs (`task.switch` has no effect
with one lamp). The verdict rule is that of the two-lamp rows: box travel toward the
lamp at the end of the run above 0 and above no exchange, intervals apart, of the
better of the two.

Reproduced, on both. On the papers' measure the box travel rises from 0.033 [0.020,
0.046] m per robot-minute over the first tenth of the run to 0.204 [0.097, 0.311] over
the last, against 0.012 [0.006, 0.019] without exchange, with the energy at 0.79 against
0.13; every run ends above the highest no-exchange run (0.023), the lowest at 0.062.
That is level with the light-only vehicle, 0.186 [0.168, 0.203], which pushed three
times as much as PGTA in the two-lamp episodes of the section above: in the papers' own
trial evolution reaches the hand-made phototaxis by the end of the run, and its curves
are still rising there (figure). On the push-ahead reward, which the robots sense
themselves, the box travel ends at 0.250 [0.042, 0.458], from 0.021 [0.009, 0.033], and
the runs split: three end at 0.58 to 0.73, three to four times the light-only vehicle;
three at
0.09 to 0.21; four at 0.017 to 0.034, about the no-exchange level (its highest run
0.023). The Braitenberg vehicle, which reads its IR sensors too and steers around the
box, pushes 0.005. (Without exchange the two rewards give the same runs: their two
no-exchange curves lie on each other.)

Frozen in the same episodes (`embodied validate RUN --trials 2 --steps 12000 --seed 777
--no-baseline`; the no-exchange runs' genomes are the random initial ones), the final
genomes push as they did while evolving:

| run | papers' measure, first tenth | papers' measure, last tenth | push-ahead, first tenth | push-ahead, last tenth | no exchange, last tenth | light-only vehicle, last tenth | papers' measure, frozen | push-ahead, frozen | random, frozen |
|---|---|---|---|---|---|---|---|---|---|
| 0 | 0.067 | 0.237 | 0.024 | 0.726 | 0.019 | 0.190 | 0.222 | 0.694 | 0.019 |
| 1 | 0.008 | 0.062 | 0.039 | 0.034 | 0.023 | 0.223 | 0.022 | 0.033 | 0.011 |
| 2 | 0.026 | 0.344 | 0.051 | 0.094 | 0.006 | 0.178 | 0.376 | 0.069 | 0.014 |
| 3 | 0.047 | 0.137 | -0.002 | 0.023 | 0.017 | 0.150 | 0.135 | 0.042 | 0.012 |
| 4 | 0.034 | 0.272 | 0.005 | 0.575 | 0.008 | 0.167 | 0.163 | 0.648 | 0.005 |
| 5 | 0.019 | 0.182 | 0.005 | 0.017 | 0.013 | 0.197 | 0.172 | 0.032 | 0.012 |
| 6 | 0.010 | 0.088 | 0.011 | 0.675 | 0.001 | 0.180 | 0.098 | 0.648 | 0.006 |
| 7 | 0.038 | 0.537 | 0.018 | 0.213 | 0.021 | 0.217 | 0.430 | 0.200 | 0.003 |
| 8 | 0.032 | 0.088 | 0.032 | 0.111 | -0.003 | 0.198 | 0.051 | 0.031 | -0.003 |
| 9 | 0.050 | 0.092 | 0.031 | 0.032 | 0.020 | 0.155 | 0.131 | 0.028 | 0.024 |
| mean [95 %] | 0.033 [0.020, 0.046] | 0.204 [0.097, 0.311] | 0.021 [0.009, 0.033] | 0.250 [0.042, 0.458] | 0.012 [0.006, 0.019] | 0.186 [0.168, 0.203] | 0.180 [0.086, 0.274] | 0.242 [0.031, 0.453] | 0.010 [0.005, 0.016] |

Frozen, the papers' measure pushes 0.180 [0.086, 0.274] and the push-ahead reward 0.242
[0.031, 0.453] against 0.010 [0.005, 0.016] for random genomes (paired differences 0.170
[0.076, 0.264] and 0.232 [0.021, 0.444]); the three fast pushers of the push-ahead
reward stay fast (0.65 to 0.69).

With two lamps the same two conditions pushed a third as much (0.072 and 0.080, section
above). Our reading, not measured: there the near lamp lights half-way through every
episode, so that half of each trial asks the robot to bring its box back, from wherever
the first half left it; here every trial is the one the robot evolved for, a box ahead
and the lamp beyond it. So the claim is reproduced in the papers' own trial, on their
measure and on a reward the robots sense themselves: PGTA evolves box pushing toward the
light, level with a hand-made light-seeking vehicle on the papers' measure and, in three
runs of ten, well beyond it on the robots' own reward. What it needs, as in the section
above, is the trial, the arena put back every minute.
"""  # noqa: E501 (a table of runs)

BOX_EPISODES_COMMENT = """
A central generational GA on the 24 lanes, paid the same measure as the section above,
finds pushing when each generation is a trial from a fresh start (every robot between
the near wall and its box, the far lamp lit) and finds nothing when the world runs on
([box-central.md](box-central.md)). Here PGTA gets the same trials: `task.episode = 60`
puts every box back at its start place and every robot at a fresh place of its start
region once a minute (the far lamp lit again), while genomes and energies carry on, as
if an experimenter reset the arena between trials. The conditions are the two 24-lane
PGTA conditions of the section above (the papers' measure asking a net 0.0025, and the
SK f reward), unchanged but for the episodes, 120,000 steps (200 episodes), stated
before these runs. The verdict asks what the lanes' row asks, box travel toward the lit
lamp above 0 and above no exchange, intervals apart, of the better of the two.

Reproduced, on the papers' measure. With episodes PGTA evolves pushing toward the lit
lamp: the box travel rises from 0.028 [0.014, 0.043] m per robot-minute over the first
tenth of the run to 0.072 [0.041, 0.103] over the last, against 0.008 [0.003, 0.012]
without exchange, and the energy to 0.578 [0.418, 0.739] against 0.134. Nine of the ten
runs end above the highest no-exchange run (0.017); the tenth ends at 0.006 (the table
below). It is the first box row where embodied evolution moves the boxes. It stays well
short of the hand-made phototaxis: the light-only vehicle pushes 0.223 [0.210, 0.236],
three times as much, because from every fresh start its drive toward the far lamp meets
the box.

The evolved populations hold up when frozen. Each PGTA run's final genomes, without
exchange, in fresh worlds (`embodied validate RUN --trials 2 --steps 12000 --seed 777
--no-baseline`, and again with `--variant task.episode=0` for a world that runs on),
beside the no-exchange runs' genomes, which are the random initial ones:

| run | PGTA, first tenth | PGTA, last tenth | no exchange, last tenth | PGTA frozen, episodes | PGTA frozen, runs on | random frozen, episodes | random frozen, runs on |
|---|---|---|---|---|---|---|---|
| 0 | 0.024 | 0.074 | 0.015 | 0.083 | 0.012 | 0.017 | 0.001 |
| 1 | 0.000 | 0.108 | 0.017 | 0.090 | 0.010 | 0.013 | -0.002 |
| 2 | 0.028 | 0.132 | 0.008 | 0.135 | 0.024 | 0.016 | -0.000 |
| 3 | 0.030 | 0.040 | 0.015 | 0.054 | 0.002 | 0.020 | -0.004 |
| 4 | 0.011 | 0.038 | -0.002 | 0.033 | 0.010 | 0.002 | -0.001 |
| 5 | 0.074 | 0.116 | 0.009 | 0.083 | 0.020 | 0.017 | 0.006 |
| 6 | 0.027 | 0.039 | 0.003 | 0.021 | 0.013 | 0.002 | -0.002 |
| 7 | 0.041 | 0.117 | 0.005 | 0.117 | 0.023 | 0.013 | -0.001 |
| 8 | 0.010 | 0.006 | 0.004 | 0.031 | -0.005 | 0.003 | -0.000 |
| 9 | 0.035 | 0.053 | 0.005 | 0.027 | 0.005 | 0.020 | 0.000 |
| mean [95 %] | 0.028 [0.014, 0.043] | 0.072 [0.041, 0.103] | 0.008 [0.003, 0.012] | 0.067 [0.039, 0.096] | 0.011 [0.005, 0.018] | 0.012 [0.007, 0.017] | -0.001 [-0.002, 0.001] |

Frozen in episodes the evolved genomes push as they did while evolving, 0.067 against
0.012 for random ones. In a world that runs on they push 0.011 (random -0.001): what
evolves is pushing from a start behind the box, not pushing wherever a robot finds
itself. The central GA's pushers fall off the same way ([box-central.md](box-central.md)).

The SK f reward does not evolve pushing in episodes: 0.001 [-0.005, 0.006], with the
energy at 0.904 [0.795, 1.013]. Its pay for closing in on the box is earned anew from
each fresh start, and earns that energy without moving the box; the central GA on f
found pushing in two of its ten runs. (Without exchange the lanes' three rewards give
the same runs, so their three no-exchange curves lie on each other.)

The last two conditions, added after the others had run and stated before their own
runs, ask the same of a reward the robots sense themselves: the push-ahead reward of the
lanes section (something square ahead on both front sensors, times forward speed toward
the light), on its 24-lane, 120,000-step pick, in the same episodes. It evolves pushing
too, as much as the papers' measure does: 0.080 [0.044, 0.115] m per robot-minute at the
end, from 0.017 [-0.002, 0.036] over the first tenth, against 0.008 [0.003, 0.012]
without exchange; all ten runs end above the highest no-exchange run (0.034 to 0.194).
The same reward and layout without episodes gave 0.004 [-0.003, 0.011] (lanes section).
So this is embodied evolution's own result, with a reward read from the robot's own
sensors; what it needs is the arena's reset. Frozen as above, its final genomes push
0.097 [0.051, 0.143] in episodes and 0.011 [0.005, 0.017] in a world that runs on
(random 0.012 and -0.001): pushing from a start behind the box again.

The last pair, added after those and stated before its runs, puts the six robots back
in one shared narrow corridor with its one box (the narrow corridor section's 30-s lamps
condition, light-drive reward, 40,000 steps) in the same 60-s episodes. There episodes do
not help: 0.012 [0.000, 0.024] m per robot-minute, against 0.012 [-0.001, 0.026] without
exchange, while the energy rises to 0.595 [0.444, 0.746] against 0.064. The light-drive
reward pays driving toward the light, box or no box, and that is what is selected, as
without episodes. So box pushing evolves here when a robot is alone with its box and the
arena starts over, and not with either one alone.

So the box rows above are not failures of embodied evolution alone. Lee et al. and
Sprinkhuizen-Kuyper et al. evaluated each controller in trials from a set start, and
that start is what makes driving toward the light pay as a first step; in one run that
never starts over, neither PGTA nor a central GA finds pushing on these robots.
Episodes are an experimenter's reset, which embodied evolution on real robots does not
usually have: the claim is reproduced with them, and not without.
"""  # noqa: E501 (a table of runs)


BOX_EXTERNAL_COMMENT = """
Every reward above is one a robot can sense. Lee et al. and Sprinkhuizen-Kuyper et al.
scored a robot by what its box did, measured from outside. Here each robot is paid that
measure: `task.fitness = local_external`, read by the arena, not by the robot, so this
is not embodied evolution's own reward. It separates the two reasons box pushing might
not evolve: a reward that pays the wrong thing, or a search that does not find the
right thing. The reward is `(1 + v) / 2`, with v the distance the robot's own box moved
toward the lit lamp in a step, over the distance the robot drives in a step at top
speed (signed, clipped to [-1, 1]): 0.5 for a box at rest. With an energy threshold of
`0.5 + x / 2`, a robot's energy integrates its box's net travel beyond x of top speed.
The layout is the six lanes with 30-s lamps, and 24 lanes for 120,000 steps (80
robot-hours of evolution). These two PGTA conditions, each beside its no-exchange runs
(the vehicles run on the six-lane layout), are the picks of box-sweep.md's four signed
cells, one per layout, stated before these runs: no cell's best robot reached energy
0.9, so box-sweep.md's rule took the cell with the highest box travel. Two more PGTA
conditions pay Sprinkhuizen-Kuyper et al.'s global external fitness as it accrues
(below). The verdict asks what the lanes' row asks, box travel toward the lit lamp
above 0 and above no exchange, intervals apart, of the best of the four PGTA
conditions.

A first version paid `max(v, 0)`, which paid a robot that pushes its box one way,
whatever lamp is lit, while that lamp is lit. Its ten-seed runs: box travel 0.006 and
0.003 m per robot-minute, intervals across 0. Replayed, its 24-lane robots pushed their
boxes nearly as far away from the lit lamp as toward it. box-sweep.md has the details.

With six lanes, asking a net 0.01 of top speed, nothing is selected. The energies stay
near 0: 0.017 [-0.005, 0.038], against 0.013 without exchange. The box travel is -0.013
[-0.053, 0.027] m per robot-minute. The light-only vehicle, under the same measure,
pushes 0.047 [0.024, 0.070] and would hold an energy of 0.168 [0.088, 0.249]: the
measure ranks a pusher first, and six robots do not find one.

With 24 lanes for 120,000 steps, asking a net 0.0025, the measure is selected. The
energy rises from 0.012 to 0.173 [0.111, 0.234], against 0.013 [-0.001, 0.026] without
exchange, intervals apart. The boxes do not follow: 0.006 [-0.003, 0.014] m per
robot-minute, against 0.000 [-0.001, 0.001] without exchange. Its three sweep seeds had
given 0.015 [0.003, 0.026], the only box interval above 0 so far; over ten seeds it
falls back across 0. A few robots push their box a little, which is what the threshold
asks; the rest do not push.

The last two PGTA conditions (with their no-exchange runs, the last four of the tables)
pay Sprinkhuizen-Kuyper et al.'s global external fitness, `f = d(B_T, B_0) - d(B_T, R_T)
/ 2`, as it accrues (`task.fitness = global_external`): each step pays `(1 + v) / 2`, v
the box's travel toward the lit lamp minus half the change of the robot's distance to
its box, over the stride. Summed, that is f toward the lit lamp, but for the distance at
which each new placement of a box starts (a box that reappears is not charged for its
jump away), and unlike the measure above it pays closing in on the box, the step before
any push. They are the picks of box-sweep.md's four such cells, one per layout (six
lanes asking a net 0.01 of top speed, the highest box travel as no cell was eligible; 24
lanes for 120,000 steps asking a net 0.0025, the higher box travel of the two cells
whose best robot reached 0.9), stated before these runs. The energies rise: 0.364
[0.316, 0.412] and 0.469 [0.422, 0.516], against 0.134 and 0.137 without exchange. The
boxes do not follow: -0.008 [-0.021, 0.005] m per robot-minute with six lanes, and with
24 lanes -0.010 [-0.018, -0.002], away from the lit lamp. What keeps the energies up is
not f. PGTA's energy is held to [0, 1], and what a robot loses at 0 is forgotten, so a
reward that swings around the threshold, as this one does with every move a robot makes
near its box, raises the energy by its swings alone: random genomes, without exchange,
hold 0.13 on it. Replayed, one six-lane run's pay summed to -0.45 m of f over the whole
run (the jumps of reappearing boxes, not charged, would have added -1.21 m more), and
its energies ended at 0.51 (box-sweep.md). The signed measure above swings too, but only
when a box moves.

Not reproduced. Even when paid what the papers counted, for as much robot-time as a
small generational GA would spend, PGTA on these robots does not evolve pushing toward
the lit lamp. And a signed reward meets PGTA's bounded energy badly: the bound at 0
turns its swings into energy.

What fails is not PGTA's selection alone. A central generational GA on the same 24
lanes, paid the same measure, 200 generations of 24 ([box-central.md](box-central.md),
a control, not embodied evolution), finds nothing either while the world runs on:
-0.000 [-0.004, 0.003] m per robot-minute at the end. When every generation is a trial
from a fresh start instead, as the papers' were (each robot between the near wall and
its box, the far lamp lit), it finds pushing: 0.120 [0.083, 0.157]. From a fresh start
a robot that drives toward the light pushes its box, so driving toward the light is a
stepping stone that pays; in a world that runs on, a new genome starts wherever the
last one left its robot and its box, and a random genome's pay is noise around 0. The
next section gives PGTA the same trials.
"""
BOX_LANES_COMMENT = """
In one shared corridor, the rewards that pay nothing for driving were earned by trailing
or pushing the robot ahead (section above). Lee et al. and Sprinkhuizen-Kuyper et al.
evolved one robot alone with its box. Here `task.lanes = 6` puts six copies of the
narrow corridor (0.3 m, one box, two lamps lit in turn, boxes that reappear) side by
side, walled apart along their length, one robot in each with its own lamps, which the
walls hide from the other lanes. Genes pass between lanes because messages need no line
of sight (`exchange.line_of_sight = false`, range 2 m, so a robot hears the lanes near
it). The reward is the push reward (`local_push`: the bumper touching, something in
front, forward speed, the lamp ahead). The condition is the lane cell of
[box-sweep.md](box-sweep.md) that its rule picked among four (none eligible, so the one
with the highest box travel), stated and committed before these runs, with the verdict
rule of the section above.

Pushing pays here and PGTA does not find it. The light-only vehicle pushes its box
toward the lit lamp after every switch: 0.104 [0.054, 0.155] m per robot-minute and
0.090 [0.046, 0.134] boxes delivered per robot-minute, more than in the shared corridor
(0.051), and it earns the push reward (energy 0.16 [0.09, 0.23]). Evolved, the box
travel is 0.000 [-0.010, 0.011], level with no exchange, and the energies stay near 0
(0.008 [0.001, 0.014]; random genomes too, 0.008 without exchange): no robot earns
enough for its energy to live, so every robot accepts what it hears and nothing is
selected. What little the evolved robots earn comes from the lane walls: frozen for 300
s (`python docs/box_reward_sources.py`), 89 to 100 % of it with nothing ahead in nine
of the ten runs (driving along a wall, touching it, the lamp ahead), and 54 % in the
tenth, where the box's share was 46 %. In the sweep's cells at lower thresholds, where energies
lived a little, the same: 73 to 100 % from the walls. Not reproduced: in lanes the
reward ranks the pusher first, but six robots do not find pushing from random genomes
in 40,000 steps, and what they find first is the wall.

The fifth and sixth conditions close that gap in the reward: the push-ahead reward
(`local_push_ahead`) takes the smaller of the two front readings, so a wall beside the
robot pays next to nothing and a box pushed squarely pays. It is the pick of its own
four lane cells (none eligible; the highest box travel, threshold 0.005 with 30-s
lamps), stated before these runs. Now what the robots earn comes from the box: in the
four of ten runs whose frozen robots earn anything at all, 76 to 91 % of it was earned
with the box ahead (8 % in a fifth, which earns almost nothing). But they earn very
little (at most 0.003 a robot-step, against a threshold of 0.005), the energies stay
near 0 (0.026 [-0.008, 0.059]) and the box travel is -0.002 [-0.017, 0.014] m per
robot-minute against 0.002 [-0.001, 0.006] without exchange. Not reproduced: in lanes,
with this reward, what is left is finding pushing at all. Six robots that start from
random genomes and evolve for 40,000 steps (an hour of simulated time) do not push
often enough for any energy to live, and with every energy near 0 every robot accepts
what it hears, so nothing is selected.

So the seventh and eighth conditions have 24 lanes and 24 robots (the pick of four cells with 24
lanes or 120,000 steps: none eligible, the highest box travel; stated before these
runs), push-ahead reward at threshold 0.0025. Selection now starts: the energies rise
to 0.148 [0.061, 0.235] against 0.001 [-0.001, 0.003] without exchange (intervals
apart), and frozen, the evolved robots earn their reward with the box ahead (47 to 91 %
of it in seven of ten runs). The box travel does not follow clearly: 0.006 [-0.007,
0.020] m per robot-minute against -0.001 [-0.004, 0.002] without exchange, intervals
overlapping. More boxes reach an end wall than without exchange (0.014 [0.005, 0.023]
per robot-minute at the dark end, 0.012 at the lit end), about as many at each: a box
takes longer to push to an end than a lamp stays lit (30 s), so where it arrives says
little; the box travel counts each metre toward the lamp lit at the time. Not
reproduced, but the first box condition where PGTA selects a reward that only the box
pays.

Three times as long does not carry it further. The ninth and tenth conditions are the
same 24 lanes for 120,000 steps (the pick of two such cells, stated before these runs;
their first 40,000 steps are those of the runs above, row for row, so in the figures the
40,000-step curves lie under theirs): the energy at the end is 0.062 [0.014, 0.110]
against 0.002 without exchange, no higher than after 40,000 steps (0.148 [0.061,
0.235]), and the box travel 0.004 [-0.003, 0.011] against 0.000 [-0.001, 0.001]. Frozen,
the robots of three of the ten runs earn half or more of their small reward at the box.
Not reproduced: the reward that the box alone pays is selected, but it stays too rare
for the population to hold on to it, and the boxes do not go toward the lit lamp more
than without exchange.

The last two conditions are the 24 lanes with lamps of 60 s, the pick (the only eligible
cell) of three that each changed one thing: lamps of 60 s, since one push from the
middle to an end takes longer than 30 s, a smaller mutation (sigma 0.05), or 48 lanes;
stated before these runs. The energy ends at 0.097 [0.027, 0.167] against 0.003 without
exchange, the evolved robots earn 60 to 95 % of their reward at the box in six of ten
runs, and the box travel is 0.006 [-0.005, 0.017] m per robot-minute against -0.000
[-0.004, 0.003]: intervals overlapping again. Not reproduced. Across the five PGTA
conditions in lanes, PGTA selects a reward that only the box pays once there are enough
robots, but the selected pushing stays too rare and too undirected to move the boxes
toward the lit lamp measurably more than random genomes do.
"""


def _lamp_experiment(
    name: str,
    title: str,
    tag: str,
    first: dict[str, Any],
    others: dict[str, dict[str, Any]],
    comment: str,
    paid: str = "reward",
    smooth: int = 50,
    smooth_span: str = "5,000 steps",
    start_tenth: bool = False,
) -> Experiment:
    """A two-lamp box experiment: the conditions of ``first`` with both vehicles, then
    PGTA and no exchange of each of ``others`` ("<tag>, <label>"), the lamps' metrics with
    the energy of what each condition pays, box travel and energy plotted (curves as
    means over ``smooth`` metrics rows, which cover ``smooth_span``; with
    ``start_tenth`` the tables' start is the first 10 % of the run)."""
    conditions = _box_conditions(tag, first, vehicles=True)
    for label, cell in others.items():
        conditions |= _box_conditions(f"{tag}, {label}", cell)
    return Experiment(
        name=name,
        scenario="box_pushing",
        title=title,
        conditions=conditions,
        metrics={
            **LAMP_RESULT_METRICS,
            "mean_performance": f"internal: PGTA energy (the condition's {paid}, integrated)",
        },
        plots=("external_pushed_per_robot_min", "mean_performance"),
        comment=comment,
        smooth=smooth,
        smooth_span=smooth_span,
        start_tenth=start_tenth,
    )


def _box_conditions(tag: str, cell: dict[str, Any], vehicles: bool = False) -> dict:
    """PGTA and no exchange on a box cell ("<label>, <tag>"), and with ``vehicles`` the
    Braitenberg vehicle and the one that reads only its light sensors."""
    out = {f"PGTA, {tag}": cell, f"no exchange, {tag}": {**cell, "exchange.protocol": "none"}}
    if vehicles:
        vehicle = {**cell, **dict(get_scenario("box_pushing").baseline)}
        out[f"baseline, {tag}"] = vehicle
        out[f"light-only vehicle, {tag}"] = {**vehicle, "controller.inputs": ["light"]}
    return out


BOX_NARROW_COMMENT = """
The same two lamps, reward and energy as the section above, in a corridor half as wide
(0.3 m) with one box, which starts on the centre line and reappears anywhere across the
corridor (its centre 0.06 to 0.24 m from a wall): there is no second box to stall
behind, and little room beside the box for a robot driving along the corridor. A probe
(3 seeds of our own, not these) found a Braitenberg vehicle that reads only its light
sensors pushing boxes toward the lamp in this corridor, where in the wide one robots
drive past them; the light-only vehicle is the fourth condition here. The cell is the
narrow one of [box-sweep.md](box-sweep.md) that its rule picked among the two narrow
cells the sweep had then (neither eligible, no best robot's energy reaching 0.9, so the
one with the higher box travel, 1 box against 2: 0.013 against 0.012 m per
robot-minute), chosen and committed before these runs, with the verdict rule of the
section above.

Pushing is possible here and PGTA does not select it. The light-only vehicle pushes the
box toward the lit lamp after every switch, 2 minutes apart (the figure's curves,
means over 5,000 steps, show its level, not the pushes):
0.051 [0.022, 0.081] m per robot-minute at the end and 0.040 [0.011, 0.069] boxes
delivered per robot-minute, against 0.003 with PGTA and 0.003 without exchange. With
PGTA the box travel ends at 0.007 [-0.000, 0.015]: its interval reaches down to 0 and
overlaps that of no exchange, 0.000 [-0.003, 0.003], so the rule's bar (above 0 and
above no exchange) is missed: "not reproduced". It
falls from the start (0.077, random genomes bumping the box) as the energy rises (0.008
to 0.35 [0.17, 0.53], against 0.04 without exchange). The reward says why: the vehicle
that reads its IR sensors too, and turns away from the box, keeps an energy of 0.92 on
it, the light-only pusher 0.48 (it waits at the lit end wall, earning nothing, until
the lamps switch, where the avoider keeps driving). So the light-drive reward ranks the
avoider above the pusher, in the narrow corridor as in the wide one, and PGTA evolves
what it ranks. Box pushing would need a reward a robot can sense that pays
pushing more than driving, and we have not found one.

The fifth and sixth conditions are the narrow cell with lamps of 30 s, which joined the
sweep after these runs and which its rule would have picked (the only narrow cell whose
best robot reaches energy 0.9): a robot that pushed the box to the lit end waits less
for the switch. The energy lives better (0.60 [0.48, 0.73] against 0.05 without
exchange) and the box travel does not: 0.004 [-0.000, 0.009] m per robot-minute against
0.003 [-0.003, 0.009] without exchange. Not reproduced either.

The last four conditions (2026-12-24) try two rewards that pay nothing for driving, each
the pick of its own four sweep cells, stated before these runs (box-sweep.md). The
light reward, `s * v * a` (something in front, forward speed, the lamp ahead): no cell
eligible, so the one with the highest box travel, threshold 0.05 with 30-s lamps, whose
energies stay near 0 (0.018 [-0.002, 0.039]); box travel -0.002 [-0.015, 0.010] m per
robot-minute, against 0.003 [-0.003, 0.009] without exchange. The push reward,
`local_push`, the same product gated by the bumper (pushing needs touching; threshold
0.01, 120-s lamps): PGTA selects what it pays (energy 0.42 [0.24, 0.59] against 0.03
without exchange), and the box travel is 0.006 [-0.012, 0.024] against 0.000 [-0.003,
0.003]. Not reproduced with either.

What the robots are paid for says why. `python docs/box_reward_sources.py RUN...`
freezes a run's final genomes for 300 s and splits the reward by what is in front of
the robot that earns it (true positions). In the light reward's sweep cells whose
energies lived (threshold 0.01 and 0.02, 30-s lamps, six runs), 90 to 99 % of it was
earned with another robot ahead and at most 1 % with the box: the robots trail each
other toward the lit lamp, and the front IR sensors see the robot ahead as they see a
box. Gated by the bumper, they push each other instead: over the ten push-reward runs
above, weighted by what each earned, about two thirds of the reward came with a robot
ahead, a quarter touching a wall with nothing ahead, and 6 % with the box (the box was
the larger share in one run, 0.69 of a small reward). With six robots and one box in a
0.3-m corridor, the robot ahead is the commonest thing to push or follow, and no
reward built from these sensors tells it from a box. Lee et al. and Sprinkhuizen-Kuyper
et al. evolved one robot alone with its box, where the only thing ahead that moves is
the box; embodied evolution needs robots that meet. A layout that keeps each robot
alone with its box while genes still pass (lanes, with exchange across their walls) is
the test this points to: the next section.
"""
LAMP_RESULT_METRICS = {
    "mean_performance": "internal: PGTA energy (the light-drive reward, integrated)",
    "external_pushed_per_robot_min": "external: metres of box travel toward the lit lamp "
    "per robot-minute",
    "external_delivered_per_robot_min": "external: boxes delivered at the lit end minus the "
    "dark end, per robot-minute",
    "external_wrong_per_robot_min": "external: boxes delivered at the dark end per robot-minute",
}
BOX_RESPAWN_COMMENT = """
Lee et al. (1998) and Sprinkhuizen-Kuyper et al. (2000) evolved one robot, in trials, to
push one box toward a light (we could not find their papers' text in the stored sources,
so their setting is as scenarios/box_pushing.py describes it). In the default corridor
the four boxes stay where they were last pushed, so once a population has pushed them
nothing more pays. Here (`task.respawn`) a box whose centre comes within 0.3 m of the
lamp end is delivered and reappears, at rest, at a random free place 0.9 to 1.2 m from
the near end, so that pushing boxes to the light could keep paying; the external measure
is the boxes delivered per robot per minute. It changed nothing: over the whole 40,000
steps the 10 runs with Lee's reward delivered 9 boxes in all (0 to 3 per run), those
with the light reward 6, those without exchange 1 and the vehicle none, and no run
delivered a box in the last tenth (every rate above is 0). A box starts 1.05 to 1.65 m
from the delivery line, in a corridor 0.6 m wide, and a robot must push it straight for
more than a metre, which neither reward selects: with Lee's reward every robot's energy
reaches 1 (driving straight earns 0.67 against a threshold of 0.4) and the population
freezes; with the light reward the energies end at 0.33 [0.07, 0.58], in four of ten
runs at 0 and in one at 0.03 (no robot sustains the reward). The mean distance pushed
toward the light ends at -0.01 [-0.41, 0.38] m with Lee's reward and 0.01 [-0.30, 0.32]
m with the light reward, both level with no exchange (-0.06 [-0.21, 0.10]); until a
first delivery the rule changes nothing (the first rows here equal those of the default
runs in the section above). So boxes that reappear do not make box pushing toward the
light evolve here. More exchange did not help either, in three seeds each (light reward
and reappearing boxes unless said, `embodied sweep box_pushing --seeds 3 --set
task.respawn=true ...`): with an exchange range of 0.6 m instead of 0.3 no box was
delivered and the distance pushed ended at -0.21 [-0.87, 0.44] m; with 12 robots in the
same corridor (`--robots 12 --set arena.scale_with_robots=false`) 2 boxes in three runs,
-0.11 [-2.11, 1.90] m; with Lee's reward, 12 robots and range 0.6, 3 boxes, 0.52 [-1.49,
2.52] m. A nearer delivery line (`--set task.goal=1.3`: a box is delivered 1.7 m from
the near end, 0.05 to 0.65 m beyond where the boxes start) gave 10 deliveries in three
runs with Lee's reward, 7 with the light reward and 3 without exchange, over the whole
of each run: a few more with exchange, far too few to select on. Two lamps lit in turn,
with twelve boxes that reappear in the middle, did not make it evolve either (next
section).
"""

EXPERIMENTS = [
    Experiment(
        name="phototaxis",
        seeds={**CONTROL_SEEDS, "PGTA as published (k 1, floor 0)": 3},
        scenario="phototaxis",
        title="Phototaxis: PGTA vs no exchange vs a hand-designed Braitenberg vehicle",
        conditions={
            "PGTA": {},
            "PGTA as published (k 1, floor 0)": PUBLISHED,
            "no exchange": {"exchange.protocol": "none"},
            "baseline": BASELINE,
        },
        metrics={
            "mean_performance": "internal: mean virtual energy",
            "external_mean_lamp_distance": "external: mean distance to the lamp (m)",
            "external_near_fraction": "external: fraction within 0.25 m of the lamp",
        },
        plots=("mean_performance", "external_mean_lamp_distance"),
        comment="""
Watson, Ficici & Pollack (2002) report that PGTA evolved phototaxis on 8 real robots in
well under an hour, comparable to a hand-designed controller. Our runs are 20 simulated
robots, 30,000 steps (50 simulated minutes) and our own "near" reward (their reward
details are not reproduced), so only the qualitative claim compares. The defaults now
accept with `(1 - e)^4` and send with at least `rate * 0.1` (chosen by the sweep in
[energy-sweep.md](energy-sweep.md); PGTA's own rules are `1 - e` and no floor, the second
condition, whose three runs are replicates 0 to 2 of the sweep). With them every one of
the 10 populations ends with between 0.36 and 0.81 of its robots near the lamp, mean 0.60
[0.51, 0.70], about twice the Braitenberg vehicle and three times populations without
exchange, whose random controllers stay where they started. With PGTA's published rules
the seeds differ far more: the three runs in the table above ended with 0.20, 0.31 and
0.88 of their robots near the lamp, and an earlier regeneration's ten ranged from three
with 85 % of their robots at the lamp to one that collapsed, its robots' virtual energy all at 0, so
none sent again (the absorbing state the send floor removes); a floor alone (k 1, floor
0.1) gave 0.62 [0.42, 0.83]. The exponent makes a robot at the lamp (energy near 1) keep
its genes; the floor keeps genes moving when every
energy is 0. The vehicle finds the lamp at once but, with 20 robots crowding it, is
pushed off again: "comparable to hand-designed" depends on how many robots share the
lamp.
""",
    ),
    Experiment(
        name="phototaxis_arrival",
        seeds={"baseline": 3},
        scenario="phototaxis",
        title="Phototaxis on the sparse arrival reward (10^5 steps)",
        conditions={  # PGTA's published rules, with and without a send floor
            "PGTA": PUBLISHED,
            "PGTA, send floor 0.1": {**PUBLISHED, "exchange.send_floor": 0.1},
            "no exchange": {"exchange.protocol": "none"},
            # added 2026-12-24, with the claim row below, stated before its runs
            "baseline": BASELINE,
        },
        fixed={"task.reward": "arrival", "run.steps": 100_000, "record.every": 500},
        metrics={
            "mean_performance": "internal: mean virtual energy",
            "external_arrivals_per_min": "external: true arrivals per robot per minute",
            "external_mean_lamp_distance": "external: mean distance to the lamp (m)",
        },
        plots=("external_arrivals_per_min",),
        comment="""
The arrival reward pays robots for reaching the lamp after having been away (each
arrival earns `task.hold` = 10 s of reward), closer to "go to the lamp again and again".
It is sparse: most robots earn nothing for long stretches, their virtual energy decays
to zero, they accept everything and send little, so selection is weak. With PGTA, 2 or 3
of 10 populations per condition learn to arrive repeatedly and the rest do not; the mean
arrival rate ends about twice that without exchange, but the intervals overlap, so
within 10^5 steps PGTA does not reliably improve on this reward, with or without the
send floor. The Braitenberg vehicle (the fourth condition, added on 2026-12-24 when this
reward became a setting of the phototaxis claim, 3 seeds) arrives at the lamp 2.08
[1.98, 2.18] times per robot-minute, ten times the evolved populations'
0.19 to 0.20: on this reward PGTA does not come near the hand-designed controller, and
the claim's row in the table of settings says "not reproduced". (The PGTA and
no-exchange numbers are those of the previous regeneration, bit for bit.) Two earlier
versions of this reward failed in instructive ways. The first
re-armed whenever both light sensors read low, and robots spinning beside the lamp
"arrived" on every turn; only the external arrival count exposed it. The second paid
only on the arrival step, worth 0.005 of virtual energy that decayed in half a second:
every robot's energy stayed at 0, nobody sent and nothing evolved.
""",
    ),
    Experiment(
        name="survival",
        scenario="survival",
        title="Survival with mEDEA: alive robots, station use and food harvested over time",
        conditions={
            "mEDEA": {},
            SURVIVAL_RATE20_LABEL: SURVIVAL_RATE20,
            "baseline": BASELINE,
            SURVIVAL_FOOD_LABEL: SURVIVAL_FOOD,
            SURVIVAL_FOOD_BASELINE: {**SURVIVAL_FOOD, **BASELINE},
            SURVIVAL_RESERVE_LABEL: RESERVE,
            SURVIVAL_RESERVE_BASELINE: {**RESERVE, **BASELINE},
        },
        # every robot of the vehicle is dead within 20 s
        seeds={"baseline": 3, SURVIVAL_FOOD_BASELINE: 3, SURVIVAL_RESERVE_BASELINE: 3},
        metrics={
            "external_alive_fraction": "external: fraction alive",
            "external_on_station_fraction": "external: fraction alive on a station",
            "external_harvest_per_robot_min": "external: food items eaten per alive robot "
            "per minute (food)",
            "external_time_alive_s": "external: time since last stop, all robots, 0 if stopped (s)",
            "external_mean_lifetime_s": "external: time since last stop, alive robots (s)",
            "external_items_present": "external: fraction of the food on the floor (food)",
            "external_stations_lit": "external: fraction of the stations holding charge "
            "(stations that run empty)",
            "active_robots": "robots alive and holding a genome",
            "diversity": "genetic diversity",
        },
        plots=(
            "external_alive_fraction",
            "external_on_station_fraction",
            "external_harvest_per_robot_min",
            "external_time_alive_s",
            "external_stations_lit",
        ),
        start_tenth=True,
        # SURVIVAL_RISES and SURVIVAL_FOOD_RISES
        rises=(
            "external_on_station_fraction",
            "external_harvest_per_robot_min",
            "external_time_alive_s",
        ),
        comment=SURVIVAL_COMMENT,
        smooth=4,
    ),
    Experiment(
        name="navigation",
        seeds=CONTROL_SEEDS,
        scenario="navigation",
        title="Navigation: Phi and speed near obstacles",
        conditions={
            "PGTA": {},
            "PGTA as before (running mean of Phi, k 1, floor 0)": NAVIGATION_BEFORE,
            "no exchange": {"exchange.protocol": "none"},
            "baseline": BASELINE,
        },
        metrics={
            "mean_performance": "internal: PGTA energy; as before, the running mean of Phi",
            "external_speed_free": "external: speed far from obstacles (fraction of top speed)",
            "external_speed_near": "external: speed within 2 cm of an obstacle",
        },
        ratios={
            "speed ratio near / free": (
                "external_speed_near",
                "external_speed_free",
                "per run, end means; runs whose free speed is under 0.05 left out",
            )
        },
        plots=("mean_performance", "external_speed_free"),
        comment="""
Floreano & Mondada (1994) report that their best evolved Khepera, after about 60 hours
of evolution on the real robot, moved at close to full speed in open corridor and slowed
to about three quarters of it near obstacles. Our 40,000 steps (67 simulated minutes) are
far less evolution than that. Each robot's PGTA energy is now Phi fed through the
virtual-energy integrator (`performance.route = energy`, gain 0.1/s, decay 0.015/s), with
backward steps scoring negative Phi, an acceptance exponent of 4 and a send floor of 0.1,
all chosen by the sweep in [energy-sweep.md](energy-sweep.md). Good robots' energy now
reaches 1 (mean 0.97 at the end, against 0.16 for the running mean of Phi that the
scenario used before, which stays near 0.4 even for the hand-designed vehicle), so they
stop accepting genes. Free speed rises from 0.28 [0.04, 0.52] with the earlier defaults
(the same numbers, to the digit, as the previous regeneration: the runs are the same
runs) to 0.63 [0.48, 0.78], above populations without exchange (0.15) and level with the
Braitenberg vehicle (0.76, a narrow interval inside ours); three of ten populations end
at 0.89 to 0.93, above the vehicle, and the slowest at 0.42. Near obstacles the evolved
robots keep 0.57 [0.23, 0.92] of their free speed, against 0.36 for the vehicle, which
turns on the spot: Floreano & Mondada's "about three quarters" lies inside our interval,
but the interval is wide. The verdict stays "partly" because the rule asks for a free
speed of 0.7 of top speed on average, and 3 of 10 populations reach it. Our corridor holds
10 robots, so an obstacle is often another robot, which their single robot never met.
""",
    ),
    Experiment(
        name="wandering",
        seeds=CONTROL_SEEDS,
        scenario="wandering",
        title="Wandering: floor coverage",
        conditions={"PGTA": {}, "no exchange": {"exchange.protocol": "none"}, "baseline": BASELINE},
        metrics={
            "mean_performance": "internal: PGTA energy (coverage rate through the integrator)",
            "external_squares_visited": "external: mean fraction of squares visited per window",
            "external_best_squares_visited": "external: best robot's fraction",
        },
        plots=("external_squares_visited",),
        comment="""
Miglino, Lund & Nolfi (1995) report that their best evolved controllers visited slightly
over half of the 676 squares in a trial; the length of their trials is not in our
sources. Our windows are 100 s, and a Khepera at its top speed of 0.14 m/s sweeps a strip
of at most 14 m x 0.1 m = 1.4 m^2 in that time, about 0.21 of the 6.76 m^2 arena: that
is the ceiling of `external_squares_visited` here. Each robot's PGTA energy is now its
odometry coverage rate fed through the virtual-energy integrator (gain 0.1/s, decay
0.06/s, send floor 0.1; [energy-sweep.md](energy-sweep.md)). Evolved populations reach
0.18 [0.14, 0.23] (best robot 0.22, at the ceiling), level with the Braitenberg vehicle
(0.16); without exchange, 0.01. Nine of ten populations end between 0.18 and 0.23; one
does not take off (0.02). With the running mean of the coverage rate as energy (the
previous regeneration) it was 0.17 [0.11, 0.23]: the coverage rate was already scaled
so that a good wanderer reaches 1 (`performance.coverage_cells`), so this scenario
suffered least from the measure problem, and the window, not the energy, limits the
score. Set `task.window` to a longer trial to compare with the original's "half".
The scenario as we first wrote it trusted wheel odometry while the robot was blocked:
there (previous regeneration, running-mean energy) evolution found robots that press
against a wall or another robot with their wheels spinning, so that their odometry
"visits" new cells at full rate, with an internal coverage as high as that of real
wanderers (0.77) and a true coverage of 0.04; the scenario now ignores cells entered
while the robot's own IR reads above 0.8 (`performance.coverage_blocked`). That condition
is not re-run here.
""",
    ),
    Experiment(
        name="cleaning",
        seeds=CONTROL_SEEDS,
        scenario="cleaning",
        title="Cleaning: garbage pushed away from the centre",
        conditions={"PGTA": {}, "no exchange": {"exchange.protocol": "none"}, "baseline": BASELINE},
        metrics={
            "mean_performance": "internal: PGTA energy (pushing reward through the integrator)",
            "external_garbage_msd": "external: garbage mean square distance from centre / start",
            "external_garbage_outer_fraction": "external: garbage near a wall",
        },
        plots=("external_garbage_msd",),
        comment="""
The seed's cleaning robot, a rule machine evolved alone and scored at the end of a
trial, learned to push the garbage out of the middle of the arena. Ours are 10 robots
sharing the arena, evolving by PGTA on what each can sense of pushing. That reward is
rare, and as PGTA energy its running mean stayed tiny (0.04 at the end in the previous
regeneration, so every robot still accepted 96 % of what it heard). It now feeds the
virtual-energy integrator (gain 0.5/s, decay 0.01/s: a robot pushing more than 2 % of
the time climbs to 1), with an acceptance exponent of 4 and a send floor of 0.1
([energy-sweep.md](energy-sweep.md)). The energy ends at 0.91, and the garbage moves out
much further: its mean square distance from the centre ends 6.5 [5.3, 7.6] times its
start value (2.9 [1.7, 4.0] with the running mean), with two thirds of it near a wall
(0.67, against 0.26 before), above populations without exchange (1.3, whose random rule
machines only drift) and above the Braitenberg vehicle (1.2), which avoids the garbage
instead of pushing it. Nine of ten populations end between 4.5 and 8.2.
""",
    ),
    Experiment(
        name="box_pushing",
        seeds={"baseline": 3},  # its verdict compares with no exchange: all 10 seeds
        scenario="box_pushing",
        title="Box pushing toward the light",
        conditions={
            "PGTA": {},
            "no exchange": {"exchange.protocol": "none"},
            "baseline": dict(get_scenario("box_pushing").baseline),
        },
        metrics={
            "mean_performance": "internal: PGTA energy (Lee's local reward, integrated)",
            "external_box_progress": "external: mean box displacement toward the light (m)",
            "external_sk_fitness": "external: Sprinkhuizen-Kuyper's f (m)",
        },
        plots=("external_box_progress",),
        comment="""
Lee et al. (1998) and Sprinkhuizen-Kuyper et al. (2000) evolved a single robot, in
trials, to push a box toward a light. Here 6 robots share a corridor with 4 boxes and
evolve by PGTA on Lee et al.'s local internal reward (something in front, moving
forward, straight), now fed through the virtual-energy integrator (gain 0.1/s, decay
0.04/s, send floor 0.1; [energy-sweep.md](energy-sweep.md)). Every robot's energy ends
at 1.00: the threshold 0.4 lies below what a robot earns just driving straight in free
space (0.67), so once all robots drive nobody accepts genes and the population freezes;
a threshold of 0.8, between driving and pushing, left every energy at 0 in the sweep.
The boxes do get pushed: Sprinkhuizen-Kuyper's f (box displacement minus half the
distance to the nearest robot) ends at 0.50 [0.16, 0.83] m (0.65 [0.29, 1.02] with the
running mean in the previous regeneration), against -0.02 without exchange and -0.40 for
the vehicle, which turns away from boxes; but the intervals of PGTA and no exchange now
overlap, so the verdict falls from "partly" to "not reproduced". And not toward the
light: the mean box progress toward it is 0.02 [-0.37, 0.41] m, with populations pushing
the boxes toward the lamp (up to 0.8 m) and others away from it (down to -1.1 m). That is
what the reward asks for: it pays pushing, in any direction, and driving almost as much.
A reward that pays only what a robot can sense of box motion toward the light
(`task.fitness = local_light`: a box in front, times forward ground speed, times the
alignment of the lamp with the heading; 0 for driving in free space) did no better in
the sweep of [box-sweep.md](box-sweep.md) (3 seeds per cell): box progress 0.02 and
-0.10 m at thresholds 0.05 and 0.02, against 0.38 for Lee's reward on the same seeds,
and in two of its six runs no robot sustained the reward (energy near 0). Box progress
here is dominated by pushing that nothing selects: in one of those runs, whose energies
ended at 0, the robots pushed the boxes 0.94 m away from the light. So the
defaults keep Lee's reward (the rule of the sweep; the 10-seed runs above are those of
its configuration), and the verdict stays "not reproduced": with 6 robots that
meet rarely in a 3-m corridor and four boxes that, once pushed, stay where they are,
40,000 steps of PGTA do not select box pushing toward the light, whichever of the two
robot-sensible rewards drives it.
""",
    ),
    Experiment(
        name="box_respawn",
        seeds={"baseline, boxes reappear": 3},
        scenario="box_pushing",
        title="Box pushing toward the light, boxes that reappear",
        conditions={
            "PGTA, Lee's reward, boxes reappear": {"task.respawn": True},
            "PGTA, light reward, boxes reappear": {"task.respawn": True, **BOX_LIGHT},
            "no exchange, boxes reappear": {"task.respawn": True, "exchange.protocol": "none"},
            "baseline, boxes reappear": {
                "task.respawn": True,
                **dict(get_scenario("box_pushing").baseline),
            },
        },
        metrics={
            "mean_performance": "internal: PGTA energy (the reward, integrated)",
            "external_delivered_per_robot_min": "external: boxes delivered at the lamp end "
            "per robot per minute",
            "external_box_speed": "external: mean box speed toward the light (m/s)",
            "external_box_progress": "external: mean distance pushed toward the light (m)",
        },
        plots=("external_delivered_per_robot_min", "external_box_progress"),
        comment=BOX_RESPAWN_COMMENT,
    ),
    Experiment(
        name="box_lamps",
        scenario="box_pushing",
        title="Box pushing toward the light, two lamps lit in turn",
        conditions={
            "PGTA, two lamps": BOX_LAMPS,
            "no exchange, two lamps": {**BOX_LAMPS, "exchange.protocol": "none"},
            "baseline, two lamps": {**BOX_LAMPS, **dict(get_scenario("box_pushing").baseline)},
        },
        metrics=LAMP_RESULT_METRICS,
        plots=("external_pushed_per_robot_min", "mean_performance"),
        comment=BOX_LAMPS_COMMENT,
    ),
    _lamp_experiment(
        "box_narrow",
        "Box pushing toward the light, two lamps lit in turn, a narrow corridor",
        "narrow corridor",
        BOX_NARROW,
        {
            "30-s lamps": BOX_NARROW_30,
            "light reward": BOX_NARROW_LIGHT,
            "push reward": BOX_NARROW_PUSH,
        },
        BOX_NARROW_COMMENT,
    ),
    _lamp_experiment(
        "box_lanes",
        "Box pushing toward the light, one robot alone with its box in each of six or 24 lanes",
        "lanes",
        BOX_LANES,
        {
            "push-ahead reward": BOX_LANES_AHEAD,
            "push-ahead reward, 24 lanes": BOX_LANES_24,
            "push-ahead reward, 24 lanes, 120,000 steps": BOX_LANES_LONG,
            "push-ahead reward, 24 lanes, 60-s lamps": BOX_LANES_60,
        },
        BOX_LANES_COMMENT,
    ),
    _lamp_experiment(
        "box_external",
        "Box pushing toward the light, each robot paid the papers' own measure",
        "papers' measure",
        BOX_EXTERNAL,
        {
            "24 lanes, 120,000 steps": BOX_EXTERNAL_24,
            "SK f reward": BOX_SK,
            "SK f reward, 24 lanes, 120,000 steps": BOX_SK_24,
        },
        BOX_EXTERNAL_COMMENT,
        paid="measure",
    ),
    _lamp_experiment(
        "box_episodes",
        "Box pushing toward the light, in episodes as the papers' trials",
        "episodes",
        BOX_EPISODES,
        {
            "SK f reward": BOX_EPISODES_SK,
            "push-ahead reward": BOX_EPISODES_AHEAD,
            "one shared corridor": BOX_EPISODES_SHARED,
        },
        BOX_EPISODES_COMMENT,
        paid="measure",
        smooth_span="5,000 steps, about 8 episodes",
        start_tenth=True,
    ),
    _lamp_experiment(
        "box_trials",
        "Box pushing toward one light, in trials as the papers'",
        "one lamp",
        BOX_TRIALS,
        {"push-ahead reward": BOX_TRIALS_AHEAD},
        BOX_TRIALS_COMMENT,
        paid="measure",
        smooth_span="5,000 steps, about 8 episodes",
        start_tenth=True,
    ),
    Experiment(
        name="straight_line",
        seeds=CONTROL_SEEDS,
        scenario="straight_line",
        title="Straight line (ERSim's example): two constant wheel genes",
        conditions={"PGTA": {}, "no exchange": {"exchange.protocol": "none"}},
        metrics={
            "mean_performance": "internal: mean reward",
            "external_mean_speed": "external: true mean ground speed (m/s)",
            "external_wheel_error": "external: mean genome distance from (1, 1)",
        },
        plots=("external_mean_speed", "external_wheel_error"),
        comment="""
ERSim's smallest example (two constant wheel genes, one robot, distance along x) is not a
published claim; the scenario's docstring expected the population to converge to both
wheels near +1 within a few thousand steps. It does not: over 5,000 steps the genomes'
mean distance from (1, 1) falls from 1.4 to about 1.0 in the first 70 s with PGTA, then
drifts back to 1.29 [1.02, 1.56], against 1.55 without exchange (intervals overlap), and
the true ground speed does not change (0.04 to 0.05 m/s). In a 2 x 2 m arena shared by
10 robots, a robot that drives straight at full speed reaches a wall within 15 s and then
stands against it with its floor sensor reading zero speed, so straight and fast earns
little more than circling; the internal reward rises (to 0.17) without the external
measures following. The scenario now has a send floor of 0.1, like every PGTA scenario;
in the previous regeneration, without it, the numbers were much the same (1.13 [0.75,
1.50] against 1.48).
""",
    ),
]


def _slug(label: str) -> str:
    return "".join(c if c.isalnum() else "-" for c in label.lower()).strip("-")


def _flat_config(doc: dict[str, Any], task_type: type | None = None) -> dict[str, Any]:
    """A run's resolved configuration as dotted keys; keys added to the library (or to
    the scenario's ``task_type``) since the run was made take their default (which keeps
    the earlier behaviour)."""
    from embodied.config import build_config, flatten

    out = flatten(build_config(task_type=task_type))

    def walk(d: dict[str, Any], prefix: str) -> None:
        for k, v in d.items():
            if isinstance(v, dict):
                walk(v, f"{prefix}{k}.")
            else:
                out[f"{prefix}{k}"] = tuple(v) if isinstance(v, list) else v

    walk({k: v for k, v in doc.items() if k != "task"}, "")
    for k, v in (doc.get("task") or {}).items():
        out[f"task.{k}"] = tuple(v) if isinstance(v, list) else v
    return out


def reuse_runs(plan: dict[str, Any], out: Path, pool: Path, quiet: bool) -> int:
    """Copy into ``out`` every finished run under ``pool`` that is one of the plan's runs:
    same scenario, same seed, same resolved configuration (so the run would come out bit
    for bit the same). Returns how many were copied."""
    import shutil

    from embodied.scenario import get_scenario

    sc = get_scenario(plan["scenario"])
    want = {}
    for run in plan["runs"]:
        if not (out / run["folder"] / "summary.json").exists():
            cfg = sc.config({**plan["fixed"], **run["params"], "run.seed": run["seed"]})
            want[run["folder"]] = _flat_config(cfg.to_dict(), sc.task)
    copied = 0
    for cand in sorted(pool.glob("**/runs/*/config.json")) if want else []:
        try:
            doc = json.loads(cand.read_text())
            done = json.loads((cand.parent / "summary.json").read_text())["status"]
        except (OSError, ValueError, KeyError):
            continue
        if doc.get("scenario") != plan["scenario"] or done != "completed":
            continue
        flat = _flat_config(doc["config"], sc.task)
        for folder, cfg in list(want.items()):
            if flat == cfg:  # run.seed included
                (out / folder).parent.mkdir(parents=True, exist_ok=True)
                shutil.copytree(cand.parent, out / folder)
                del want[folder]
                copied += 1
                if not quiet:
                    print(f"  {folder}: the same run as {cand.parent}, copied", flush=True)
                break
    return copied


def run_experiment(
    exp: Experiment,
    work: Path,
    seeds: int,
    workers: int,
    quiet: bool,
    steps: int | None = None,
    reuse: Path | None = None,
) -> None:
    import json as _json

    from embodied.sweep import make_plan, run_sweep

    for label, overrides in exp.conditions.items():
        fixed = {**exp.fixed, **overrides, **({"run.steps": steps} if steps else {})}
        k = min(seeds, exp.seeds.get(label, seeds))
        plan = make_plan(exp.scenario, {}, k, sweep_seed=0, fixed=fixed)
        out = work / exp.name / _slug(label)
        if not quiet:
            print(f"{exp.name} / {label}: {out}", flush=True)
        if reuse is not None and reuse.exists():
            out.mkdir(parents=True, exist_ok=True)
            if not (out / "sweep.json").exists() and not any(out.iterdir()):
                (out / "sweep.json").write_text(_json.dumps(plan, indent=2) + "\n")
            if (out / "sweep.json").exists():
                reuse_runs(plan, out, reuse, quiet)
        summary = run_sweep(plan, out, workers=workers, quiet=quiet)
        if "interrupted" in summary:  # SIGINT or SIGTERM: stop here, the same command resumes
            print(f"stopped by {summary['interrupted']}: run the same command to go on")
            raise SystemExit(128 + signal.Signals[summary["interrupted"]].value)
        if summary["failed"]:
            raise SystemExit(f"{exp.name} / {label}: {summary['failed']} runs failed; see {out}")


def _series(folder: Path) -> list[list[dict[str, float]]]:
    from embodied.sweep import read_metrics

    plan = json.loads((folder / "sweep.json").read_text())
    return [m for run in plan["runs"] if (m := read_metrics(folder / run["folder"]))]


def _nanmean(vals: list[float]) -> float:
    """Mean of the values that are not NaN; NaN if none is (a metric this run lacks)."""
    v = [x for x in vals if x == x]
    return float(np.mean(v)) if v else math.nan


def _end_mean(rows: list[dict[str, float]], metric: str) -> float:
    """Mean of a metric over the last 10 % of a run's rows."""
    tail = rows[-max(1, len(rows) // 10) :]
    return _nanmean([row.get(metric, math.nan) for row in tail])


def _head_mean(rows: list[dict[str, float]], metric: str) -> float:
    """Mean of a metric over the first 10 % of a run's rows."""
    head = rows[: max(1, len(rows) // 10)]
    return _nanmean([row.get(metric, math.nan) for row in head])


def _fmt(m: float, lo: float, hi: float) -> str:
    if math.isnan(m):
        return "n/a"
    digits = 3 if abs(m) < 10 else 1
    if math.isnan(lo) or math.isnan(hi):
        return f"{m:.{digits}f} (one value: no interval)"
    return f"{m:.{digits}f} [{lo:.{digits}f}, {hi:.{digits}f}]"


def _blocks(rows: list[dict[str, float]], k: int) -> list[dict[str, float]]:
    """Rows averaged over consecutive blocks of ``k`` (a short last block dropped), each
    at its last row's step and time. A run too short for two blocks (a shortened
    regeneration) is averaged over half its rows at most, so its curve is not empty."""
    k = min(k, len(rows) // 2)
    if k <= 1:
        return rows
    out = []
    for j in range(0, len(rows) - k + 1, k):
        part = rows[j : j + k]
        row = {m: float(np.nanmean([r.get(m, math.nan) for r in part])) for m in part[0]}
        row["step"], row["time_s"] = part[-1]["step"], part[-1]["time_s"]
        out.append(row)
    return out


def summarise(
    exp: Experiment, work: Path, docs: Path = DOCS
) -> tuple[str, dict[str, dict[str, tuple]]]:
    """The experiment's markdown section; writes its figures."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from embodied.sweep import mean_band, mean_ci

    runs = {label: _series(work / exp.name / _slug(label)) for label in exp.conditions}
    n = {label: len(r) for label, r in runs.items()}
    stats: dict[str, dict[str, tuple]] = {}
    for label, rs in runs.items():
        stats[label] = {}
        for metric in exp.metrics:
            if exp.start_tenth:
                start = [_head_mean(r, metric) for r in rs]
            else:
                start = [r[0].get(metric, math.nan) for r in rs]
            end = [_end_mean(r, metric) for r in rs]
            stats[label][metric] = (mean_ci(start), mean_ci(end))
    derived: dict[str, dict[str, tuple]] = {}
    for name, (num, den, _) in exp.ratios.items():
        derived[name] = {}
        for label, rs in runs.items():
            vals = []
            for r in rs:
                a, b = _end_mean(r, num), _end_mean(r, den)
                if b > 0.05:
                    vals.append(a / b)
            derived[name][label] = (len(vals), mean_ci(vals))
    for metric in exp.rises:
        derived[f"rise of {metric}"] = {
            label: (len(rs), mean_ci([_end_mean(r, metric) - _head_mean(r, metric) for r in rs]))
            for label, rs in runs.items()
        }
    figures = docs / "figures"
    figures.mkdir(parents=True, exist_ok=True)
    for old in figures.glob(f"{exp.name}-*.png"):
        old.unlink()
    figs = []
    for metric in exp.plots:
        beside = len(runs) > 3  # a legend of many conditions goes right of the axes
        fig, ax = plt.subplots(figsize=(9.0 if beside else 6.4, 3.6))
        for i, (label, rs) in enumerate(runs.items()):  # a condition keeps its colour
            band = mean_band([_blocks(r, exp.smooth) for r in rs], metric)
            if band is None:
                continue
            _, t, ci, used = band
            # more than ten conditions: tab20's pairs (a condition and its control in
            # two shades of one hue) instead of the ten-colour cycle repeating
            colour = plt.cm.tab20(i % 20) if len(runs) > 10 else f"C{i % 10}"
            ax.plot(t / 60.0, ci[:, 0], label=f"{label} (n={used})", color=colour)
            ax.fill_between(t / 60.0, ci[:, 1], ci[:, 2], alpha=0.2, color=colour)
        ax.set_xlabel("simulated time (min)")
        ax.set_ylabel(axis_label(metric, exp.metrics.get(metric, "")), fontsize=9)
        ax.set_title("\n".join(textwrap.wrap(exp.title, 70 if beside else 90)), fontsize=9)
        ax.grid(alpha=0.3)
        if beside:
            ax.legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.01, 1.0))
        else:
            ax.legend(fontsize=8)
        fig.tight_layout()
        name = f"{exp.name}-{metric}.png"
        fig.savefig(figures / name, dpi=110)
        plt.close(fig)
        figs.append(name)

    lines = [f"## {exp.title}", ""]
    cmd_fixed = set_args(exp.fixed)
    lines.append("Reproduce one condition (each is a sweep; the script runs them all):")
    lines.append("")
    lines.append("```")
    for label, overrides in exp.conditions.items():
        sets = set_args(overrides)
        parts = [f"embodied sweep {exp.scenario} --seeds {max(n.values())}", cmd_fixed, sets]
        parts.append(f"--out sweeps/results/{exp.name}/{_slug(label)}")
        lines.append(" ".join(p for p in parts if p) + f"   # {label}")
    lines.append(f"python docs/make_results.py --only {exp.name}")
    lines.append("```")
    lines.append("")
    for name in figs:
        lines.append(f"![{name}](figures/{name})")
        lines.append("")
    if exp.smooth > 1 and figs:
        lines.append(
            f"Each curve point is the mean of {exp.smooth} consecutive metrics rows of each "
            f"run ({exp.smooth_span}), then over the runs with its 95 % interval; the tables "
            "use every row."
        )
        lines.append("")
    first = "first 10 %" if exp.start_tenth else "start"
    lines.append(f"| metric | condition | n | {first} | end (last 10 %) |")
    lines.append("|---|---|---|---|---|")
    for metric, meaning in exp.metrics.items():
        for label in exp.conditions:
            s, e = stats[label][metric]
            if math.isnan(e[0]):  # a measure of another setting (stations, food)
                continue
            row = f"| `{metric}` ({meaning}) | {label} | {n[label]} | {_fmt(*s)} | {_fmt(*e)} |"
            lines.append(row)
    for name, (_, _, meaning) in exp.ratios.items():
        for label in exp.conditions:
            k, ci = derived[name][label]
            lines.append(f"| {name} ({meaning}) | {label} | {k} | | {_fmt(*ci)} |")
    for metric in exp.rises:
        for label in exp.conditions:
            k, ci = derived[f"rise of {metric}"][label]
            if math.isnan(ci[0]):
                continue
            lines.append(
                f"| rise of `{metric}` (last tenth - first tenth, per run) | {label} | {k} | "
                f"| {_fmt(*ci)} |"
            )
    lines.append("")
    lines.extend(_comparisons(exp, stats))
    lines.append(exp.comment.strip())
    lines.append("")
    return "\n".join(lines), stats, derived


def _comparisons(exp: Experiment, stats: dict[str, dict[str, tuple]]) -> list[str]:
    """One sentence per metric: how the first condition compares with the others at the end."""
    labels = list(exp.conditions)
    first = labels[0]
    out = []
    for metric in exp.metrics:
        m0, lo0, hi0 = stats[first][metric][1]
        if math.isnan(m0):
            continue
        parts = []
        for other in labels[1:]:
            m1, lo1, hi1 = stats[other][metric][1]
            if math.isnan(m1):
                continue
            if lo0 > hi1 or lo1 > hi0:
                rel = "above" if m0 > m1 else "below"
                parts.append(f"{rel} {other} (intervals do not overlap)")
            else:
                parts.append(f"not distinguishable from {other} (intervals overlap)")
        if parts:
            out.append(f"- At the end, {first}'s `{metric}` is " + "; ".join(parts) + ".")
    if out:
        out.append("")
    return out


VALIDATION_STEPS = 3000
VALIDATION_TRIALS = 2


def validate_survival(
    work: Path, quiet: bool, steps: int | None = None, condition: str = "mEDEA"
) -> dict[str, list] | None:
    """Frozen genomes of each survival run of ``condition`` against random genomes and
    the vehicle.

    Each evolved run's final population is validated with ``embodied validate`` (no
    exchange, fresh worlds, the evolution conditions otherwise), next to the Braitenberg
    baseline; random genomes are the start population of the same seed (a one-step run),
    validated the same way. Returns per genome set the per-run means of
    ``external_alive_fraction`` and ``external_time_alive_s``; results are cached in
    each run folder's ``validation/``.
    """
    from embodied.config import build_config
    from embodied.runner import RunOptions, run_scenario
    from embodied.validate import validate

    folder = work / "survival" / _slug(condition)
    if not (folder / "sweep.json").exists():
        return None
    # the station condition's random genomes keep the folder they had before food
    randoms = "random-genomes" + ("" if condition == "mEDEA" else f"--{_slug(condition)}")
    sc = get_scenario("survival")
    n_steps = steps or VALIDATION_STEPS
    out: dict[str, list] = {"evolved": [], "random": [], "baseline": []}
    plan = json.loads((folder / "sweep.json").read_text())
    for run in plan["runs"]:
        rf = folder / run["folder"]
        if not (rf / "summary.json").exists():
            continue
        rnd = work / "survival" / randoms / run["folder"]
        if not (rnd / "summary.json").exists():
            doc = json.loads((rf / "config.json").read_text())
            cfg = build_config(data=doc["config"], task_type=sc.task).replace(**{"run.steps": 1})
            run_scenario(sc, cfg, RunOptions(out=rnd, force=True, no_rrd=True, quiet=True))
        for name, src, base in (("evolved", rf, True), ("random", rnd, False)):
            res = _cached_validation(src, n_steps, base, quiet, validate)
            for row in res:
                key = "baseline" if row["genomes"] == "baseline" else name
                out[key].append(
                    (row["external_alive_fraction:f_avg"], row["external_time_alive_s:f_avg"])
                )
    return out


def _cached_validation(folder: Path, steps: int, baseline: bool, quiet: bool, validate) -> list:
    dest = folder / "validation"
    cache = dest / f"summary-{steps}.json"
    if cache.exists():
        return json.loads(cache.read_text())
    res = validate(
        folder, trials=VALIDATION_TRIALS, steps=steps, baseline=baseline, out=dest, quiet=True
    )
    cache.write_text(json.dumps(res))
    if not quiet:
        print(f"validated {folder}", flush=True)
    return res


def held_out_line(work: Path, condition: str, val: dict[str, list], skip: int = 3) -> str:
    """Item 2's measures on the replicates a sweep did not use (the sweeps run replicates
    0 to ``skip - 1``, whose runs are reused here): first and last tenth of the
    on-station fraction and the time alive, and the frozen paired difference."""
    from sweep_cells import tenth_mean

    from embodied.sweep import mean_ci, read_metrics

    folder = work / "survival" / _slug(condition)
    plan = json.loads((folder / "sweep.json").read_text())
    runs = [m for m in (read_metrics(folder / r["folder"]) for r in plan["runs"]) if m][skip:]
    if len(runs) < 2:
        return ""
    parts = []
    for m, what in zip(SURVIVAL_RISES, ("on station", "time alive"), strict=True):
        a = mean_ci([tenth_mean(r, m, last=False) for r in runs])
        b = mean_ci([tenth_mean(r, m) for r in runs])
        unit = " s" if m == "external_time_alive_s" else ""
        parts.append(f"{what} {_fmt(*a)} -> {_fmt(*b)}{unit}")
    pairs = zip(val["evolved"][skip:], val["random"][skip:], strict=False)
    diff = [e[0] - r[0] for e, r in pairs]
    parts.append(f"frozen alive, evolved - random, {_fmt(*mean_ci(diff))}")
    return (
        f"On the {len(runs)} seeds the sweep did not choose with (replicates {skip} to "
        f"{skip + len(runs) - 1}): " + "; ".join(parts) + "."
    )


def validation_section(val: dict[str, list], where: str = "") -> tuple[str, dict[str, tuple]]:
    """The markdown table of :func:`validate_survival` and its means with intervals."""
    from embodied.sweep import mean_ci

    ci = {}
    lines = [
        f"### Survival{where}: evolved genomes frozen and validated",
        "",
        f"Each run's final population (all 40 genomes), frozen, in fresh worlds of the "
        f"evolution conditions without gene exchange, {VALIDATION_TRIALS} trials of "
        f"{VALIDATION_STEPS} steps each (`embodied validate RUN --trials "
        f"{VALIDATION_TRIALS} --steps {VALIDATION_STEPS}`), beside the same seed's random "
        "start genomes and the Braitenberg vehicle. With no exchange nothing revives a robot "
        "whose battery ran out, so the alive fraction is the share of robots that keep "
        "themselves charged.",
        "",
        "| genomes | runs | alive fraction | time alive, all robots (s) |",
        "|---|---|---|---|",
    ]
    for name in ("evolved", "random", "baseline"):
        vals = val[name]
        a = mean_ci([v[0] for v in vals])
        b = mean_ci([v[1] for v in vals])
        ci[name] = (a, b)
        lines.append(f"| {name} | {len(vals)} | {_fmt(*a)} | {_fmt(*b)} |")
    k = min(len(val["evolved"]), len(val["random"]))
    diff = [val["evolved"][i][0] - val["random"][i][0] for i in range(k)]
    dt = [val["evolved"][i][1] - val["random"][i][1] for i in range(k)]
    ci["evolved - random"] = (mean_ci(diff), mean_ci(dt))
    lines.append(
        f"| evolved - random, paired by seed | {k} | {_fmt(*mean_ci(diff))} | "
        f"{_fmt(*mean_ci(dt))} |"
    )
    lines.append("")
    lines.append(
        "The vehicle's trials are the same two worlds for every run (validation seeds 1000 "
        "and 1001), so its interval is that of two trials, not of ten."
    )
    lines.append("")
    return "\n".join(lines), ci


def gap_section(work: Path) -> str:
    """The phototaxis validation gap, from ``python docs/validation_gap.py`` (if it ran)."""
    from embodied.sweep import mean_ci

    path = work / "validation-gap" / "gap.json"
    if not path.exists():
        return ""
    doc = json.loads(path.read_text())
    lines = [
        GAP_TITLE,
        "",
        "```",
        f"python docs/validation_gap.py --seeds {len(doc['ends'])} "
        "--work sweeps/results/validation-gap",
        "```",
        "",
        f"Evolution runs (default phototaxis, {len(doc['ends'])} seeds), near fraction over "
        f"the last 10 % of the run: {_fmt(*mean_ci(doc['ends']))}. Their final populations, "
        "frozen (no exchange), 3000-step trials:",
        "",
        "| condition | whole trial | last 10 % of the trial |",
        "|---|---|---|",
    ]
    for name, r in doc["rows"].items():
        lines.append(f"| {name} | {_fmt(*mean_ci(r['whole']))} | {_fmt(*mean_ci(r['last']))} |")
    lines += ["", GAP_COMMENT.strip(), ""]
    return "\n".join(lines)


GAP_TITLE = "### Phototaxis: the validation gap"
GAP_KEPT = (
    "*(Not re-run in this regeneration: this subsection is from the previous one, made "
    "with the phototaxis defaults of then, accept exponent 1 and no send floor; "
    "`python docs/validation_gap.py` re-runs it.)*"
)


def _old_gap(section: str) -> str:
    """The validation-gap subsection of the previous phototaxis section, if any."""
    if GAP_TITLE not in section:
        return ""
    body = GAP_TITLE + section.split(GAP_TITLE, 1)[1].split(GAP_KEPT[:40])[0].rstrip()
    return body + "\n\n" + GAP_KEPT + "\n"


GAP_COMMENT = """
With the current phototaxis defaults (accept exponent 4, send floor 0.1), validation does
reproduce the evolution conditions: the run's own final world continued without
exchange keeps its near fraction (0.54 against 0.52 at the end of evolution), and so
does a fresh world (fresh sensor gains, controller state, virtual energy and noise
draws) whose robots start where the run left them (0.52). What changes the score is the
start: from the random start poses of `embodied validate` the same genomes bring only
0.23 of the robots near the lamp over the trial, 0.28 by its last 30 s. Noise (x0, x2)
changes nothing (0.23 both), 5 robots do about as well as 20 (0.21), and a robot alone
is not distinguishable (0.27, a wide interval). So evolution here selects controllers
that keep a robot at the lamp once it is there (PGTA's energy accrues, and the genes
spread, from the robots near the lamp) more than controllers that find the lamp from
anywhere: the gap is what evolution selected, not a fault of the validation, which is
the right test of the second. (The previous regeneration, with accept exponent 1 and no
send floor, found the same: 0.40 kept from the end poses, 0.17 from random ones.)
"""


@dataclass(frozen=True)
class Claim:
    """One setting in which we test a published claim, and how its verdict follows from
    our numbers. Claims with the same ``claim`` text are settings of one published claim;
    ``label`` says what sets this one apart, in the table of settings."""

    claim: str
    experiment: str
    setting: str
    judge: Any  # (stats, derived, extra) -> (our number, verdict)
    label: str = ""


def _overlap(a: tuple, b: tuple) -> bool:
    return not (a[1] > b[2] or b[1] > a[2])


def _judge_phototaxis(st, dv, ex):
    p, b = (st["PGTA"]["external_near_fraction"][1], st["baseline"]["external_near_fraction"][1])
    num = f"near fraction {_fmt(*p)}; vehicle {_fmt(*b)}"
    if p[1] > b[2]:
        return num, "reproduced: above the hand-designed vehicle"
    if _overlap(p, b):
        return num, "reproduced: level with the hand-designed vehicle"
    return num, "not reproduced: below the hand-designed vehicle"


def _judge_arrival(st, dv, ex):
    """The arrival reward: robots arriving at the lamp per minute, the better of the two
    PGTA conditions against no exchange and the vehicle. Reproduced when above no
    exchange (intervals apart) and not below the vehicle; partly when above no exchange
    but below the vehicle; not reproduced when not above no exchange."""
    key = "external_arrivals_per_min"
    q, b = st["no exchange"][key][1], st["baseline"][key][1]
    runs = {c: st[c][key][1] for c in ("PGTA", "PGTA, send floor 0.1")}
    num = "arrivals per robot-minute " + "; ".join(f"{c} {_fmt(*v)}" for c, v in runs.items())
    num += f" (no exchange {_fmt(*q)}, vehicle {_fmt(*b)})"
    best = max(runs.values(), key=lambda v: (v[1] > q[2], v[0]))
    vs = _versus(best, b, "the hand-designed vehicle")
    if best[1] > q[2]:
        if best[2] < b[1]:
            return num, f"partly: more arrivals than without exchange; {vs}"
        return num, f"reproduced: more arrivals than without exchange; {vs}"
    return num, f"not reproduced: no more arrivals than without exchange; {vs}"


SURVIVAL_RISES = ("external_on_station_fraction", "external_time_alive_s")


def _paired_and_frozen(dv, ex, condition, rises, validation, col):
    """What an item-2 judge adds to its number: the paired rises of ``rises`` and the
    frozen comparison of ``ex[validation]`` on its column ``col`` (0 alive fraction, 1
    time alive); and whether evolved genomes beat random ones (paired interval above 0)
    and the vehicle (None without validation)."""
    text = ""
    paired = [dv.get(f"rise of {m}", {}).get(condition) for m in rises]
    if all(paired):
        text += "; paired rises " + ", ".join(_fmt(*p[1]) for p in paired)
    val = ex.get(validation)
    if not val:
        return text, None
    e, r, b = (val[k][col] for k in ("evolved", "random", "baseline"))
    d = val["evolved - random"][col]
    what, unit = ("alive", "") if col == 0 else ("time alive", " s")
    text += (
        f"; frozen {what} {_fmt(*e)}{unit} vs random {_fmt(*r)} (paired difference "
        f"{_fmt(*d)}), vehicle {_fmt(*b)}"
    )
    return text, d[1] > 0 and e[1] > b[2]


def _no_clear_rise(what: str, dv: dict, condition: str, metric: str) -> str:
    """Why ``what`` does not count as rising (its start and end intervals overlap), saying
    so when the rise paired by seed is above 0 all the same, so that the verdict does not
    read against the paired interval in the number beside it."""
    p = dv.get(f"rise of {metric}", {}).get(condition)
    if p is not None and p[1][1] > 0:
        return f"{what}: start and end intervals overlap, though the paired rise is above 0"
    return f"{what} does not rise clearly"


def _judge_stations(condition: str = "mEDEA", validation: str = "validation"):
    """Item 2's bars for survival condition ``condition`` (``ex[validation]`` its frozen
    genomes): on-station fraction and time alive (all robots) rise, first tenth to last,
    with non-overlapping intervals; frozen evolved genomes keep more robots alive than
    random genomes (paired interval above 0) and than the vehicle."""

    def judge(st, dv, ex):
        s0, s1 = st[condition]["external_on_station_fraction"]
        t0, t1 = st[condition]["external_time_alive_s"]
        a0, a1 = st[condition]["external_alive_fraction"]
        num = (
            f"alive {_fmt(*a0)} -> {_fmt(*a1)}; on station {_fmt(*s0)} -> {_fmt(*s1)}; "
            f"time alive {_fmt(*t0)} -> {_fmt(*t1)} s"
        )
        rises = [s1[1] > s0[2], t1[1] > t0[2]]
        more, beats = _paired_and_frozen(dv, ex, condition, SURVIVAL_RISES, validation, 0)
        num += more
        persists = a1[1] > 0
        if persists and all(rises) and beats:
            return (
                num,
                "reproduced: persists; station use and time alive evolve; frozen genomes "
                "beat random ones and the vehicle",
            )
        why = []
        if not rises[0]:
            why.append(_no_clear_rise("on-station fraction", dv, condition, SURVIVAL_RISES[0]))
        if not rises[1]:
            why.append(_no_clear_rise("time alive", dv, condition, SURVIVAL_RISES[1]))
        if beats is False:
            why.append("frozen genomes not clearly better than random and the vehicle")
        alive_rises = a1[1] > a0[2]
        if alive_rises:
            why.insert(0, "the alive fraction rises clearly")
        met = persists and (alive_rises or any(rises) or beats)
        return num, ("partly" if met else "not reproduced") + ": " + "; ".join(why)

    return judge


_judge_survival = _judge_stations()


SURVIVAL_FOOD_RISES = ("external_harvest_per_robot_min", "external_time_alive_s")


def _judge_survival_food(st, dv, ex):
    """Item 2's bars read for food (no stations to stand on): the harvest rate (items
    eaten per alive robot per minute) and the time alive (all robots) rise, first tenth
    to last, with non-overlapping intervals; frozen evolved genomes keep robots alive
    longer than random genomes (paired interval of the time alive above 0) and than the
    vehicle (intervals apart)."""
    c = st[SURVIVAL_FOOD_LABEL]
    h0, h1 = c["external_harvest_per_robot_min"]
    t0, t1 = c["external_time_alive_s"]
    a0, a1 = c["external_alive_fraction"]
    num = (
        f"alive {_fmt(*a0)} -> {_fmt(*a1)}; harvest {_fmt(*h0)} -> {_fmt(*h1)} items per "
        f"alive robot-minute; time alive {_fmt(*t0)} -> {_fmt(*t1)} s"
    )
    rises = [h1[1] > h0[2], t1[1] > t0[2]]
    more, beats = _paired_and_frozen(
        dv, ex, SURVIVAL_FOOD_LABEL, SURVIVAL_FOOD_RISES, "validation_food", 1
    )
    num += more
    persists = a1[1] > 0
    if persists and all(rises) and beats:
        return (
            num,
            "reproduced: persists; harvesting and time alive evolve; frozen genomes live "
            "longer than random ones and the vehicle",
        )
    why = []
    if not persists:
        why.append("populations do not reliably persist")
    label = SURVIVAL_FOOD_LABEL
    if rises[0]:
        why.append("the harvest rate rises clearly")
    else:
        why.append(_no_clear_rise("the harvest rate", dv, label, SURVIVAL_FOOD_RISES[0]))
    if rises[1]:
        why.append("time alive rises clearly")
    else:
        why.append(_no_clear_rise("time alive", dv, label, SURVIVAL_FOOD_RISES[1]))
    if beats is False:
        why.append("frozen genomes do not clearly outlive random ones and the vehicle")
    elif beats:
        why.append("frozen genomes outlive random ones and the vehicle")
    verdict = "partly" if persists and (any(rises) or beats) else "not reproduced"
    return num, f"{verdict}: " + "; ".join(why)


def _judge_box_respawn(st, dv, ex):
    """Boxes that reappear: delivered per robot per minute (end of run) above no exchange
    with intervals apart, for the better of the two rewards."""
    key = "external_delivered_per_robot_min"
    q = st["no exchange, boxes reappear"][key][1]
    parts, best = [], None
    for label in ("PGTA, Lee's reward, boxes reappear", "PGTA, light reward, boxes reappear"):
        p = st[label][key][1]
        parts.append(f"{label.split(', ')[1]} {_fmt(*p)}")
        if best is None or p[0] > best[1][0]:
            best = (label, p)
    num = "delivered per robot-minute " + "; ".join(parts) + f" (no exchange {_fmt(*q)})"
    label, p = best
    if p[1] > q[2]:
        return num, f"partly: more boxes delivered than without exchange ({label.split(', ')[1]})"
    return num, (
        "not reproduced: no more boxes delivered than without exchange, with either reward "
        "(a box must be pushed straight for over a metre, which neither reward selects)"
    )


def _judge_lamps(tag: str, others: tuple[str, ...] = ()):
    """Two lamps lit in turn (conditions "<label>, <tag>"): box travel toward the lit
    lamp per robot-minute (end of run) above 0 and above no exchange, intervals apart;
    placed against the vehicle. ``others``: further rewards or layouts (conditions
    "PGTA, <tag>, <other>", each beside its own no exchange), whose box travel the
    number shows. The row's verdict is the best of all its PGTA conditions, and names
    the condition and how many were tried when that is not the first."""

    def grade(p: tuple, q: tuple) -> int:
        return 2 if p[1] > 0 and p[1] > q[2] else 1 if p[1] > 0 else 0

    def judge(st, dv, ex):
        key = "external_pushed_per_robot_min"
        p = st[f"PGTA, {tag}"][key][1]
        q = st[f"no exchange, {tag}"][key][1]
        b = st[f"baseline, {tag}"][key][1]
        num = (
            f"box travel toward the lit lamp {_fmt(*p)} m per robot-minute (no exchange "
            f"{_fmt(*q)}, vehicle {_fmt(*b)})"
        )
        vs = _versus(p, b)
        if f"light-only vehicle, {tag}" in st:
            v = st[f"light-only vehicle, {tag}"][key][1]
            num = num[:-1] + f", light-only vehicle {_fmt(*v)})"
            vs += "; " + _versus(p, v, "the light-only vehicle")
        best, where, tried = grade(p, q), "", 1
        for o in others:
            if f"PGTA, {tag}, {o}" in st:
                po = st[f"PGTA, {tag}, {o}"][key][1]
                qo = st[f"no exchange, {tag}, {o}"][key][1]
                num += f"; {o} {_fmt(*po)} (no exchange {_fmt(*qo)})"
                tried += 1
                if grade(po, qo) > best:
                    best, where = grade(po, qo), o
        if where:
            vs = f"{vs}; only with {where}, one of {tried} PGTA conditions"
        if best == 2:
            return num, (
                f"reproduced: boxes go toward the lit lamp, more than without exchange; {vs}"
            )
        if best == 1:
            return num, f"partly: boxes go toward the lit lamp, as much without exchange; {vs}"
        return num, (
            "not reproduced: boxes do not go toward the lit lamp more than without exchange "
            f"(end of run; {vs})"
        )

    return judge


def _versus(a: tuple, b: tuple, what: str = "the vehicle") -> str:
    """Where interval a lies against interval b, in words."""
    if a[1] > b[2]:
        return f"above {what}"
    if a[2] < b[1]:
        return f"below {what}"
    return f"level with {what}"


def _judge_navigation(st, dv, ex):
    f = st["PGTA"]["external_speed_free"][1]
    b = st["baseline"]["external_speed_free"][1]
    k, r = dv["speed ratio near / free"]["PGTA"]
    num = f"free speed {_fmt(*f)} (vehicle {_fmt(*b)}); near / free {_fmt(*r)} ({k} runs)"
    vs = _versus(f, b)
    if f[0] >= 0.7 and 0.6 <= r[0] <= 0.9:
        return num, f"reproduced: fast, about 3/4 speed near obstacles; {vs}"
    if f[0] >= 0.7:
        return num, (f"partly: fast in free space ({vs}), but not about 3/4 of it near obstacles")
    if f[1] > st["no exchange"]["external_speed_free"][1][2]:
        return num, f"partly: faster than without exchange, under 0.7 of top speed; {vs}"
    return num, f"not reproduced: far from full speed; {vs}"


def _judge_wandering(st, dv, ex):
    best = st["PGTA"]["external_best_squares_visited"][1]
    mean = st["PGTA"]["external_squares_visited"][1]
    b = st["baseline"]["external_squares_visited"][1]
    num = f"best robot {_fmt(*best)}; mean {_fmt(*mean)}, vehicle {_fmt(*b)}"
    vs = _versus(mean, b)
    if best[0] > 0.5:
        return num, f"reproduced; {vs}"
    return num, f"partly: near the 0.21 that a 100-s window allows, not their half; {vs}"


def _judge_cleaning(st, dv, ex):
    p = st["PGTA"]["external_garbage_msd"][1]
    q = st["no exchange"]["external_garbage_msd"][1]
    num = f"msd / start {_fmt(*p)} (no exchange {_fmt(*q)})"
    if p[1] > 1.0 and p[1] > q[2]:
        return num, "reproduced: garbage moves out, more than without exchange"
    if p[1] > 1.0:
        return num, "partly: garbage moves out, as much without exchange"
    return num, "not reproduced"


def _judge_box(st, dv, ex):
    p = st["PGTA"]["external_box_progress"][1]
    q = st["no exchange"]["external_box_progress"][1]
    num = f"box progress {_fmt(*p)} m (no exchange {_fmt(*q)})"
    if p[1] > 0 and p[1] > q[2]:
        return num, "reproduced: boxes move toward the light, more than without exchange"
    if p[1] > 0:
        return num, "partly: boxes move toward the light, as much without exchange"
    k, kq = st["PGTA"]["external_sk_fitness"][1], st["no exchange"]["external_sk_fitness"][1]
    num += f"; SK f {_fmt(*k)} m (no exchange {_fmt(*kq)})"
    if k[1] > kq[2]:
        return num, (
            "partly: boxes are pushed, more than without exchange, but not reliably toward "
            "the light (the local internal reward does not mention the light)"
        )
    return num, (
        "not reproduced: neither box progress toward the light nor SK f clearly above no "
        "exchange (the local internal reward pays driving almost as well as pushing)"
    )


PHOTOTAXIS_CLAIM = (
    "PGTA evolves phototaxis comparable to a hand-designed controller "
    "(Watson, Ficici & Pollack 2002)"
)
MEDEA_CLAIM = (
    "mEDEA populations persist and evolve energy-harvesting behaviour (Bredeche & Montanier 2010)"
)
BOX_CLAIM = (
    "box pushing toward the light evolves (Lee et al. 1998; Sprinkhuizen-Kuyper et al. 2000)"
)
CLAIMS = [
    Claim(
        PHOTOTAXIS_CLAIM,
        "phototaxis",
        "20 robots, 30,000 steps, accept exponent 4, send floor 0.1",
        _judge_phototaxis,
        "near the lamp, the reward for light read by the robot (the scenario's default)",
    ),
    Claim(
        PHOTOTAXIS_CLAIM,
        "phototaxis_arrival",
        "20 robots, 100,000 steps, task.reward = arrival (paid for reaching the lamp "
        "after being away), PGTA's published acceptance (k 1) with and without a send "
        "floor of 0.1",
        _judge_arrival,
        "the sparse arrival reward, as going to the lamp again and again",
    ),
    Claim(
        MEDEA_CLAIM,
        "survival",
        "40 robots, 40,000 steps, food: 160 items worth a quarter battery, regrow 10 s, "
        "20-s battery; station use read as the harvest rate",
        _judge_survival_food,
        "energy points that are consumed and reappear (roborobo's energy items)",
    ),
    Claim(
        MEDEA_CLAIM,
        "survival",
        "40 robots, 40,000 steps (100 generations), 8 stations",
        _judge_survival,
        "charging stations that never empty (the survival scenario's default)",
    ),
    Claim(
        MEDEA_CLAIM,
        "survival",
        "40 robots, 40,000 steps, 8 stations holding 800 each, dark 30 s once empty",
        _judge_stations(SURVIVAL_RESERVE_LABEL, "validation_reserve"),
        "charging stations that run empty and come back (energy points at fixed places)",
    ),
    Claim(
        "fast straight motion, about 3/4 speed near obstacles (Floreano & Mondada 1994)",
        "navigation",
        "10 robots, 40,000 steps, PGTA energy from signed Phi, accept exponent 4",
        _judge_navigation,
    ),
    Claim(
        "best wanderers visit over half the squares in a trial (Miglino, Lund & Nolfi 1995)",
        "wandering",
        "10 robots, 100-s windows",
        _judge_wandering,
    ),
    Claim(
        "the cleaning robot moves garbage away from the centre (the seed, 4.1.1)",
        "cleaning",
        "10 rule-machine robots, 40,000 steps",
        _judge_cleaning,
    ),
    Claim(
        BOX_CLAIM,
        "box_trials",
        "24 lanes 0.3 m wide, walled apart, one robot each, genes between lanes without "
        "line of sight (range 2 m), 120,000 steps in 60-s episodes (task.episode: every "
        "minute the box back at its start, the robot at a fresh start place); one lamp at "
        "the far end, always lit, the lane's one box on its centre line ahead of the robot; "
        "the papers' measure (a net 0.0025 asked) and the push-ahead reward",
        _judge_lamps("one lamp", ("push-ahead reward",)),
        "the papers' own trial: one robot, one box ahead of it, one lamp, in episodes",
    ),
    Claim(
        BOX_CLAIM,
        "box_pushing",
        "6 robots, 40,000 steps, local internal reward",
        _judge_box,
        "6 robots sharing the corridor with 4 boxes (the box_pushing scenario's default)",
    ),
    Claim(
        BOX_CLAIM,
        "box_respawn",
        "6 robots, 40,000 steps, task.respawn (goal 0.3 m from the lamp end), Lee's or "
        "the light reward",
        _judge_box_respawn,
        "boxes that reappear at the far end once delivered at the light",
    ),
    Claim(
        BOX_CLAIM,
        "box_lamps",
        "6 robots, 40,000 steps, task.lamps = alternate (one lamp at each end, 120 s "
        "each), 12 boxes that reappear in the middle, light-drive reward (threshold 0.03, "
        "k 4)",
        _judge_lamps("two lamps"),
        "two lamps lit in turn, so that pushing toward the light never ends",
    ),
    Claim(
        BOX_CLAIM,
        "box_narrow",
        "6 robots, 40,000 steps, two lamps lit in turn (120 s each), in a corridor 0.3 m "
        "wide with 1 box that starts on its centre line and "
        "reappears anywhere across it (box 0.1 m, robots 0.055 m across); light-drive "
        "reward, and the light "
        "and push rewards (nothing for driving; the push reward needs the bumper's contact)",
        _judge_lamps("narrow corridor", ("light reward", "push reward")),
        "two lamps, a corridor half as wide with one box",
    ),
    Claim(
        BOX_CLAIM,
        "box_lanes",
        "six corridors 0.3 m wide side by side (task.lanes = 6), walled apart, one robot and "
        "one box each, own lamps; genes between lanes without line of sight (range 2 m); "
        "push reward, threshold 0.01, and the push-ahead reward (both front sensors), also "
        "with 24 lanes and 24 robots, for 40,000 and 120,000 steps and with 60-s lamps",
        _judge_lamps(
            "lanes",
            (
                "push-ahead reward",
                "push-ahead reward, 24 lanes",
                "push-ahead reward, 24 lanes, 120,000 steps",
                "push-ahead reward, 24 lanes, 60-s lamps",
            ),
        ),
        "two lamps, one robot alone with its box in each of six (or 24) lanes",
    ),
    Claim(
        BOX_CLAIM,
        "box_external",
        "six lanes 0.3 m wide, one robot and one box each, two lamps lit in turn (30 s "
        "each); task.fitness = local_external: the distance the "
        "robot's own box moved toward the lit lamp (signed), over its top-speed stride, read "
        "by the arena as the papers' did (not a reward a robot senses), a net 0.01 of top "
        "speed asked; and 24 lanes for 120,000 steps, a net 0.0025 asked; the same two "
        "with Sprinkhuizen-Kuyper's f paid as it accrues (global_external)",
        _judge_lamps(
            "papers' measure",
            ("24 lanes, 120,000 steps", "SK f reward", "SK f reward, 24 lanes, 120,000 steps"),
        ),
        "two lamps, lanes, each robot paid the papers' own measure of success",
    ),
    Claim(
        BOX_CLAIM,
        "box_episodes",
        "24 lanes 0.3 m wide, one robot and one box each, two lamps lit in turn (30 s "
        "each), for 120,000 steps, with task.episode = 60: every "
        "minute each box goes back to its start place and each robot to a fresh place of "
        "its start region, the far lamp lit, genomes and energies carry on; the papers' "
        "measure (a net 0.0025 asked), the SK f reward, and the push-ahead reward (a "
        "reward the robot senses); and 6 robots sharing the narrow corridor for 40,000 "
        "steps, light-drive reward, in the same episodes",
        _judge_lamps("episodes", ("SK f reward", "push-ahead reward", "one shared corridor")),
        "two lamps, lanes, in episodes that start over as the papers' trials did",
    ),
]


def _old_rows(path: Path) -> dict[str, tuple[str, str]]:
    """(our number, verdict) of each setting in an existing results.md, by its setting
    text (kept for experiments not re-run); a row of the table of settings wins over the
    claim's row above it, whose verdict says how many settings there were."""
    if not path.exists():
        return {}
    settings = {c.setting for c in CLAIMS}
    rows = {}
    for line in path.read_text().splitlines():
        cells = line.split(" | ")
        if len(cells) != 4 or "not run in this regeneration" in line:
            continue
        setting = cells[1].removesuffix(KEPT_ROW)
        if setting in settings:
            rows[setting] = (cells[2], cells[3].removesuffix(" |").split(BEST_OF)[0])
    return rows


KEPT_ROW = " *(previous regeneration)*"
BEST_OF = " (the best of "


NO_VERDICT = "no verdict (a shortened regeneration)"


def _grade(verdict: str) -> int:
    """2 reproduced, 1 partly, 0 not reproduced, -1 not run or no verdict."""
    if verdict in ("-", NO_VERDICT):
        return -1
    return 2 if verdict.startswith("reproduced") else 1 if verdict.startswith("partly") else 0


def _setting_rows(
    results: dict[str, tuple],
    extra: dict[str, Any],
    old: dict[str, tuple[str, str]],
    shortened: bool = False,
) -> list[tuple[Claim, str, str, str]]:
    """(claim, setting cell, our number, verdict) of every setting in CLAIMS; runs
    shorter or fewer than the published design get no verdict."""
    out = []
    for c in CLAIMS:
        if c.experiment in results:
            st, dv = results[c.experiment]
            try:
                num, verdict = c.judge(st, dv, extra)
            except (KeyError, IndexError):
                num, verdict = "incomplete runs", "-"
            if shortened and verdict != "-":
                verdict = NO_VERDICT
            out.append((c, c.setting, num, verdict))
        elif c.setting in old:
            out.append((c, c.setting + KEPT_ROW, *old[c.setting]))
        else:
            out.append((c, c.setting, "not run in this regeneration", "-"))
    return out


def reproduction_table(
    results: dict[str, tuple],
    extra: dict[str, Any],
    old: dict[str, tuple[str, str]] | None = None,
    shortened: bool = False,
) -> str:
    """The table at the top of results.md, one row per published claim, and the table of
    every setting of the claims we tested in more than one. A claim's row shows its
    setting of the highest verdict (the first of equals) and counts its settings; the
    rule is fixed, so a claim with many settings is not read from its best alone: the
    second table gives each one its own verdict."""
    rows = _setting_rows(results, extra, old or {}, shortened)
    groups: dict[str, list[tuple[Claim, str, str, str]]] = {}
    for row in rows:
        groups.setdefault(row[0].claim, []).append(row)
    lines = [
        "## Reproduction of the published claims",
        "",
        "One row per published claim. Our number is the mean over seeds with its 95 % "
        "interval (end = last 10 % of the run); the verdict follows from the intervals by "
        "the rule in `docs/make_results.py`. Where we tested a claim in several settings, "
        "its row shows the setting with the highest verdict (reproduced, then partly, then "
        "not reproduced; of equals the first listed, and we list first the setting we "
        "take to be nearest the paper's: for mEDEA roborobo's energy items, for box "
        "pushing one robot with one box and one lamp, in trials) and counts the verdicts "
        "of all of them; the table after this one gives every setting with its own.",
        "",
        "| claim (source) | our setting | our number | verdict |",
        "|---|---|---|---|",
    ]
    for claim, group in groups.items():
        best = max(group, key=lambda r: _grade(r[3]))  # max keeps the first of equals
        _, setting, num, verdict = best
        if len(group) > 1:
            counts = [sum(_grade(r[3]) == g for r in group) for g in (2, 1, 0)]
            counts.append(sum(r[3] == "-" for r in group))
            counts.append(sum(r[3] == NO_VERDICT for r in group))
            words = ("reproduced", "partly", "not reproduced", "not run", "no verdict")
            said = ", ".join(f"{n} {word}" for n, word in zip(counts, words, strict=True) if n)
            verdict += f"{BEST_OF}{len(group)} settings: {said}; each in the next table)"
        lines.append(f"| {claim} | {setting} | {num} | {verdict} |")
    lines += [row for _, row in other_rows()]
    lines += [
        "",
        "### Every setting of the claims tested in more than one",
        "",
        "| claim: setting | our setting | our number | verdict |",
        "|---|---|---|---|",
    ]
    for claim, group in groups.items():
        if len(group) > 1:
            short = claim[claim.index("(") + 1 : -1] if "(" in claim else claim
            for c, setting, num, verdict in group:
                lines.append(f"| {short}: {c.label} | {setting} | {num} | {verdict} |")
    lines.append("")
    return "\n".join(lines)


def other_rows(docs: Path = DOCS) -> list[tuple[str, str]]:
    """Claim rows that other scripts judge, as (script, row): docs/make_selection.py writes
    its row at the top of docs/selection.md, docs/make_monee.py its two rows at the top of
    docs/monee.md, docs/make_odneat.py its row at the top of docs/odneat.md; the table
    here repeats them so that every published claim has one row."""
    out = []
    sources = (
        ("selection.md", "make_selection.py", 1),
        ("monee.md", "make_monee.py", 2),
        ("odneat.md", "make_odneat.py", 1),
    )
    for name, script, take in sources:
        path = docs / name
        if not path.exists():
            continue
        lines = path.read_text().splitlines()
        head = "| claim (source) | our setting | our number | verdict |"
        if head not in lines:
            continue
        first = lines.index(head) + 2
        rows = []
        for line in lines[first:]:
            if not line.startswith("| "):
                break
            rows.append(line)
        for row in rows[:take]:
            cells = row.split(" | ")
            cells[1] += f" *(docs/{script}, [{name}]({name}))*"
            out.append((script, " | ".join(cells)))
    return out


KEPT_NOTE = "\n*(Not re-run in this regeneration: the section above is from the previous one.)*\n"
KEPT_NOTE_GAP = (
    "\n*(Not re-run in this regeneration: the section above is from the previous one, "
    "but for its validation gap, made from `gap.json` in `--work`.)*\n"
)


def _old_sections(path: Path) -> dict[str, str]:
    """The sections of an existing results.md by title (kept for experiments not re-run)."""
    if not path.exists():
        return {}
    text = path.read_text()
    out = {}
    for part in text.split("\n## ")[1:]:
        title = part.split("\n", 1)[0].strip()
        body = part.split(KEPT_NOTE.strip())[0].split(KEPT_NOTE_GAP.strip())[0].rstrip()
        out[title] = "## " + body + "\n"
    return out


HEADER = """# Results

Generated by `python docs/make_results.py` ({stamp}; {seeds} seeds per condition, fewer
for some controls, as the n column says; {wall}). Each condition is a sweep of the
scenario's default configuration with the overrides shown, replicate k of every
condition sharing one seed. Values are means over
seeds with 95 % t intervals in brackets; "start" is the first recording interval (in
survival, the mean over the first 10 % of the run) and "end" the mean over the last
10 %. Internal measures are what the robots evolve on; external ones are computed from
the true geometry and never reach the robots. Sentences starting "At the end" are
written by the script from the intervals;
the paragraphs after them are ours, written after reading these numbers.

Simulated time is `steps x run.dt` (0.1 s). All runs use default scenario sizes (see
[scenarios.md](scenarios.md)); at other sizes the arena scales with the robot count.
"""


SHORTENED = """
> **A shortened regeneration** (`{options}`): its numbers are a smoke test, not results,
> and no setting it ran gets a verdict (a verdict needs the published design: 10 seeds per
> condition, each experiment at its own length). The settings column and the paragraphs
> between the tables describe the published design, not these runs{steps}. The rows taken
> from docs/selection.md, docs/monee.md and docs/odneat.md keep those pages' own verdicts.
"""


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument(
        "--seeds",
        type=int,
        default=10,
        help="replicates per condition (default 10; fewer gives no verdicts)",
    )
    p.add_argument("--workers", type=int, default=None, help="worker processes (default 2)")
    p.add_argument(
        "--work",
        type=Path,
        default=ROOT / "sweeps" / "results",
        help="folder of the sweeps (default sweeps/results; finished runs are not run again)",
    )
    p.add_argument(
        "--only",
        action="append",
        choices=[e.name for e in EXPERIMENTS],
        help="run this experiment only (repeatable); the page keeps the other sections",
    )
    p.add_argument(
        "--report-only", action="store_true", help="run nothing; write the page from --work"
    )
    p.add_argument(
        "--docs",
        type=Path,
        default=DOCS,
        help="where results.md and figures/ go (default docs/; a shortened regeneration "
        "must name another folder)",
    )
    p.add_argument(
        "--steps", type=int, help="override run.steps (quick checks only: gives no verdicts)"
    )
    p.add_argument("--quiet", action="store_true", help="print only the page's path")
    p.add_argument("--no-validation", action="store_true", help="skip validating survival")
    p.add_argument(
        "--reuse",
        type=Path,
        help="copy finished runs found under this folder (e.g. sweeps/energy) that are the "
        "same run (scenario, seed, resolved configuration) instead of running them again",
    )
    a = p.parse_args(argv)
    page_cli.require_plots()
    shortened = a.seeds < 10 or a.steps is not None
    if shortened and a.docs.resolve() == DOCS.resolve():
        print(
            "error: a shortened regeneration (--seeds under 10, or --steps) is a smoke test: "
            "give --docs FOLDER for its page, so that it does not replace the published docs/",
            file=sys.stderr,
        )
        return 2
    chosen = [e for e in EXPERIMENTS if not a.only or e.name in a.only]
    if not a.report_only:
        for exp in chosen:
            run_experiment(exp, a.work, a.seeds, a.workers or 2, a.quiet, a.steps, a.reuse)
    shown = [
        e
        for e in EXPERIMENTS
        if all((a.work / e.name / _slug(c) / "sweep.json").exists() for c in e.conditions)
    ]
    old = _old_sections(a.docs / "results.md")
    results: dict[str, tuple] = {}
    sections = []
    extra: dict[str, Any] = {}
    for e in EXPERIMENTS:
        if e in shown:
            text, st, dv = summarise(e, a.work, a.docs)
            results[e.name] = (st, dv)
            if e.name == "survival" and not a.no_validation:
                short = a.steps and min(a.steps, 300)
                val = validate_survival(a.work, a.quiet, short)
                if val and val["evolved"]:
                    vtext, extra["validation"] = validation_section(val, " with stations")
                    text = text + "\n" + vtext
                val = validate_survival(a.work, a.quiet, short, SURVIVAL_FOOD_LABEL)
                if val and val["evolved"]:
                    vtext, extra["validation_food"] = validation_section(val, " on food")
                    text = text + "\n" + vtext
                val = validate_survival(a.work, a.quiet, short, SURVIVAL_RESERVE_LABEL)
                if val and val["evolved"]:
                    where = " with stations that run empty"
                    vtext, extra["validation_reserve"] = validation_section(val, where)
                    text = (
                        text
                        + "\n"
                        + vtext
                        + "\n"
                        + held_out_line(a.work, SURVIVAL_RESERVE_LABEL, val)
                        + "\n"
                    )
            if e.name == "phototaxis":
                text = text + "\n" + (gap_section(a.work) or _old_gap(old.get(e.title, "")))
            sections.append(text)
        elif e.title in old:
            body, note = old[e.title], KEPT_NOTE
            fresh = gap_section(a.work) if e.name == "phototaxis" else ""
            if fresh:  # docs/validation_gap.py re-ran without the phototaxis runs
                body = body.split(GAP_TITLE)[0].rstrip() + "\n\n" + fresh
                note = KEPT_NOTE_GAP
            sections.append(body + note)
    figures = sorted((a.docs / "figures").glob("*.png"))
    runs = [
        json.loads(f.read_text())
        for e in shown
        for f in (a.work / e.name).glob("*/runs/*/summary.json")
    ]
    cpu = sum(r.get("wall_time_s") or 0.0 for r in runs)
    text = HEADER.format(
        stamp=time.strftime("%Y-%m-%d"),
        seeds=a.seeds,
        wall=f"{len(runs)} runs, {cpu / 60:.0f} CPU-minutes of simulation"
        + (
            f" in this regeneration; {kept} of {len(sections)} sections are kept from "
            "earlier ones, as each says"
            if (kept := sum(e not in shown and e.title in old for e in EXPERIMENTS))
            else ""
        ),
    )
    if shortened:
        text += SHORTENED.format(
            options=" ".join(
                [f"--seeds {a.seeds}"] + ([f"--steps {a.steps}"] if a.steps is not None else [])
            ),
            steps=(
                f"; the commands under each section give these runs with `--set "
                f"run.steps={a.steps}` added"
                if a.steps is not None
                else ""
            ),
        )
    table = reproduction_table(results, extra, _old_rows(a.docs / "results.md"), shortened)
    (a.docs / "results.md").write_text(text + "\n" + table + "\n" + "\n".join(sections))
    print(f"wrote {a.docs / 'results.md'} and {len(figures)} figures")
    return 0


if __name__ == "__main__":
    sys.exit(main())

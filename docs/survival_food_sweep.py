"""Choose survival's food setting by a sweep: ``python docs/survival_food_sweep.py``.

Issue 17, item 2, with energy that is consumed (``task.source = food``): Bredeche &
Montanier (PPSN 2010) fed mEDEA with energy points that a robot consumes and that
reappear after a delay (roborobo's energy items; roborobo3's ``template_medea`` config
has an item give a quarter of a full battery, ``gEnergyItemDefaultInit`` 100 of
``gEnergyMax`` 400, and regrow at a new random place ``gPhysicalObjectDefaultRegrowTimeMax``
= 100 iterations later). With charging stations a random genome that parks on one
survives, because a station never empties; food that is eaten starves a parked robot,
so harvesting has to be sought. mEDEA's rules stay the reference's in every cell; only
the food varies:

* ``task.food_items``: items for 40 robots (each regrows ``task.food_regrow`` s after it
  is eaten, at a new random place);
* ``task.food_energy``: battery an item gives (a battery holds 100);
* ``task.food_regrow``: s an eaten item stays away;
* ``energy.idle_drain``: battery drain per second (10: a full battery lasts 10 s, a
  quarter of a 400-step generation).

Each cell is a sweep of ``SWEEP_STEPS`` steps (half the scenario's run, to fit the CPU of
one session; stated on the page), ``--seeds`` replicates (3 by default; replicate k has
the same seed in every cell and in docs/make_results.py). The rule and the table are in
the page this writes, docs/survival-food-sweep.md.

    nice -n 5 python docs/survival_food_sweep.py --workers 2     # about 40 CPU-minutes
    python docs/survival_food_sweep.py --report-only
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

from sweep_cells import notes_for, pick_note, run_cells, run_steps, slug, tenth_mean

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"
sys.path.insert(0, str(ROOT))

from scenarios.survival import FOOD  # noqa: E402

ITEMS = "task.food_items"
ENERGY = "task.food_energy"
REGROW = "task.food_regrow"
DRAIN = "energy.idle_drain"
SWEEP_STEPS = 20_000

# every cell pins all four keys, so that a cell does not change when the chosen one
# becomes the food condition's setting
CELLS: dict[str, dict[str, Any]] = {
    "2 items per robot": {ITEMS: 80, ENERGY: 25.0, REGROW: 10.0, DRAIN: 10.0},
    "4 items per robot": {ITEMS: 160, ENERGY: 25.0, REGROW: 10.0, DRAIN: 10.0},
    "items worth 50": {ITEMS: 80, ENERGY: 50.0, REGROW: 10.0, DRAIN: 10.0},
    "regrow in 5 s": {ITEMS: 80, ENERGY: 25.0, REGROW: 5.0, DRAIN: 10.0},
    "drain 5": {ITEMS: 80, ENERGY: 25.0, REGROW: 10.0, DRAIN: 5.0},
    # added after the first five: there most populations died out (a robot driving
    # straight at full speed sweeps 0.13 m^2 of floor per 10-s battery, 2.7 items at 2
    # items per robot, so even it hardly breaks even); these give it a surplus
    "4 items per robot, worth 50": {ITEMS: 160, ENERGY: 50.0, REGROW: 10.0, DRAIN: 10.0},
    "4 items per robot, drain 5": {ITEMS: 160, ENERGY: 25.0, REGROW: 10.0, DRAIN: 5.0},
    "8 items per robot": {ITEMS: 320, ENERGY: 25.0, REGROW: 10.0, DRAIN: 10.0},
}

METRICS = {
    "external_harvest_per_robot_min": "items eaten per alive robot per minute",
    "external_time_alive_s": "time alive, all robots (s)",
    "external_alive_fraction": "alive",
    "external_items_present": "food on the floor",
}
RISES = ("external_harvest_per_robot_min", "external_time_alive_s")


def _fmt(m: float, lo: float, hi: float) -> str:
    if math.isnan(m):
        return "n/a"
    return f"{m:.3f} [{lo:.3f}, {hi:.3f}]" if abs(m) < 10 else f"{m:.1f} [{lo:.1f}, {hi:.1f}]"


def cell_stats(folder: Path) -> dict[str, Any] | None:
    """Per metric (first tenth, last tenth) intervals, paired rises, CPU time."""
    from embodied.sweep import mean_ci, read_metrics

    if not (folder / "sweep.json").exists():
        return None
    plan = json.loads((folder / "sweep.json").read_text())
    runs = [r for r in (read_metrics(folder / r["folder"]) for r in plan["runs"]) if r]
    if not runs:
        return None
    cpu = 0.0
    for r in plan["runs"]:
        with contextlib.suppress(OSError, ValueError, KeyError, TypeError):
            cpu += json.loads((folder / r["folder"] / "summary.json").read_text())["wall_time_s"]
    st: dict[str, Any] = {"n": len(runs), "cpu": cpu, "rows": min(len(r) for r in runs)}
    for m in METRICS:
        st[m] = (
            mean_ci([tenth_mean(r, m, last=False) for r in runs]),
            mean_ci([tenth_mean(r, m) for r in runs]),
        )
        st[f"rise {m}"] = mean_ci([tenth_mean(r, m) - tenth_mean(r, m, last=False) for r in runs])
    return st


def bars(st: dict[str, Any]) -> list[bool]:
    """The bars of item 2 this cell meets (food reading): the harvest rate and the time
    alive each rise, first tenth to last, with non-overlapping intervals."""
    if st["n"] < 2:  # one run has no interval
        return [False] * len(RISES)
    return [st[m][1][1] > st[m][0][2] for m in RISES]


def choose(stats: dict[str, dict[str, Any]]) -> str:
    """The cell meeting most bars, ties broken by the larger mean rise of the time alive."""
    return max(stats, key=lambda k: (sum(bars(stats[k])), stats[k][f"rise {RISES[1]}"][0]))


def report(work: Path, docs: Path) -> str | None:
    """Write docs/survival-food-sweep.md; return the chosen cell's label."""
    stats = {label: cell_stats(work / slug(label)) for label in CELLS}
    stats = {k: v for k, v in stats.items() if v}
    if not stats:
        return None
    best = choose(stats)
    seeds = max(st["n"] for st in stats.values())
    cpu = sum(st["cpu"] for st in stats.values())
    steps = run_steps(work)
    lines = [
        HEADER.format(stamp=time.strftime("%Y-%m-%d"), seeds=seeds, last=seeds - 1),
        f"{seeds} seeds per cell, {steps} steps per run, {cpu / 60:.0f} CPU-minutes. Each "
        "cell: first tenth -> last tenth of the run; rises are per run (paired).",
        "",
        "| cell | settings | n | " + " | ".join(f"`{m}` ({t})" for m, t in METRICS.items()),
    ]
    lines[-1] += " | rise of harvest | rise of time alive (s) | bars met |"
    lines.append("|---|---|---|" + "---|" * (len(METRICS) + 3))
    for label, st in stats.items():
        o = CELLS[label]
        sets = f"{o[ITEMS]} items, {o[ENERGY]:g} each, regrow {o[REGROW]:g} s, drain {o[DRAIN]:g}/s"
        vals = [f"{_fmt(*st[m][0])} -> {_fmt(*st[m][1])}" for m in METRICS]
        vals += [_fmt(*st[f"rise {m}"]) for m in RISES]
        vals.append(f"{sum(bars(st))} of {len(RISES)}")
        mark = " **(chosen)**" if label == best else ""
        lines.append(f"| {label}{mark} | {sets} | {st['n']} | " + " | ".join(vals) + " |")
    lines += ["", f"Chosen by the rule: **{best}**.", ""]

    def key(k: str) -> tuple[int, float]:
        return sum(bars(stats[k])), stats[k][f"rise {RISES[1]}"][0]

    tied = sum(key(k) == key(best) for k in stats) > 1
    lines += pick_note(sum(bars(stats[best])), tied, min(st["rows"] for st in stats.values()))
    lines += [notes_for(NOTES, seeds, steps, (3, SWEEP_STEPS)), ""]
    docs.mkdir(parents=True, exist_ok=True)
    (docs / "survival-food-sweep.md").write_text("\n".join(lines))
    return best


HEADER = """# Choosing survival's food (issue 17, item 2)

Generated by `python docs/survival_food_sweep.py` ({stamp}). Each cell is a sweep of the
survival scenario's food condition (`task.source = food`, the robots reading the 8 IR
sensors, a 4-sector food sensor of 0.5 m and their battery) with the settings shown
pinned, all else the scenario's defaults, {seeds} replicates whose seeds are those of
replicates 0 to {last} in [results.md](results.md). mEDEA's rules are the reference's in
every cell (docs/scenarios.md); only the food varies. An item is eaten by the first
robot that touches it, gives its battery units (capped at the capacity, 100) and regrows
at a new random place after the regrow delay. Measures are averaged over every step of
each recording interval: `external_harvest_per_robot_min` is the items eaten per alive
robot per minute (the food reading of item 2's on-station fraction: with food a robot
cannot live by staying anywhere), `external_time_alive_s` the time since each robot last
stopped with stopped robots counting 0, over all robots.

**Rule.** The bars of item 2, read for food, are: the harvest rate and the time alive
both rise from the first to the last tenth of the run with non-overlapping 95 %
intervals. The cell meeting most of the two bars with these {seeds} seeds is chosen, ties
broken by the larger mean paired rise of the time alive; it becomes the food
condition's setting (`FOOD` in scenarios/survival.py) and is then run with 10 seeds and
validated frozen in [results.md](results.md), where the claim is judged. The runs here
are half the length of those (to fit one session's CPU), and not validated.
"""

NOTES = """
## The 10-seed confirmation (results.md, 2026-12-17)

The chosen setting (the `FOOD` keys) with 10 seeds of 40,000 steps met every bar of
item 2 read for food: harvest rate 11.3 [10.3, 12.2] -> 13.8 [13.6, 14.0] items per alive
robot-minute, time alive 30.2 [23.8, 36.5] -> 75.4 [68.0, 82.8] s (both rising in every
run), and frozen the evolved genomes kept robots alive 49.6 [44.3, 54.9] s against 7.3
for random genomes (paired difference 42 [36, 49] s) and 28.5 for the vehicle.

## What the sweep says (2026-12-17)

The first five cells were the first sweep; in all of them the robots hardly break even.
A robot driving straight at full speed (0.14 m/s) sweeps 0.13 m^2 of floor in a 10-s
battery, and finds 2.7 items there at 2 items per robot (20 per m^2): 68 battery units
where it needs 100. Aiming with the food sensor helps, but under a third of the robots
are alive on average (0.29 to 0.33 at 2 items per robot), nearly every robot dies within
each generation and revives only at its boundary, and the time alive over all robots
stays at 2 to 8 s. Halving the drain (a 20-s battery) helps most: 0.62 -> 0.72 alive,
10.5 -> 22.1 s. The three cells added then give a good harvester a surplus: each meets
the time-alive bar (its paired rise 8 to 67 s), none the harvest bar, whose first-tenth
interval is wide (the first five generations differ much between seeds) and whose rise
is 3.5 to 4.3 items per alive robot-minute in all three. The rule picks **4 items per
robot, drain 5** on the tie-break: the time alive rises from 20 to 87 s (a robot that
keeps fed lives through generation boundaries: it adopts a new genome there without
stopping), the alive fraction from 0.72 to 0.86, and the food on the floor falls from
0.72 to 0.50 as more of it is eaten.

The harvest rate is per alive robot, so it does not rise merely because more robots
live; it could rise because fewer do (more food for each): in every cell here the alive
fraction rises with it, so that is not what happens. With 8 items per robot the harvest
rate ends at 30 items per alive robot-minute, 12 battery units per second against a
drain of 10: the best harvesters there live on a surplus of a fifth.
"""


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--seeds", type=int, default=3)
    p.add_argument("--workers", type=int, default=1)
    p.add_argument("--work", type=Path, default=ROOT / "sweeps" / "survival-food")
    p.add_argument("--steps", type=int, default=SWEEP_STEPS, help="run.steps of every run")
    p.add_argument("--report-only", action="store_true")
    p.add_argument("--docs", type=Path, default=DOCS, help="where survival-food-sweep.md goes")
    p.add_argument("--quiet", action="store_true")
    a = p.parse_args(argv)
    if not a.report_only:
        for _ in run_cells(
            "survival", CELLS, a.work, a.seeds, a.workers, a.steps, a.quiet, pinned=FOOD
        ):
            pass
    best = report(a.work, a.docs)
    if best is None:
        print("no finished cells", file=sys.stderr)
        return 1
    print(f"chosen {best}; wrote {a.docs / 'survival-food-sweep.md'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())

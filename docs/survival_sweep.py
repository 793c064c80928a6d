"""Choose the survival environment by a sweep: ``python docs/survival_sweep.py``.

Issue 17, item 2: with mEDEA's rules as the reference has them, survival's alive fraction
rose over evolution but its on-station fraction and time alive did not (docs/results.md,
2026-12-16). A station refilled an empty 10-s battery in 2 s, so a robot needed to touch
one only briefly, and a random genome that parks on a station keeps it alive for ever.
mEDEA's rules stay those of the reference in every cell; only the environment varies:

* ``task.station_rate``: charge per second (a battery drains 10 per second, also while it
  charges, and holds 100): 50 refills an empty battery in 2.5 s, 20 in 10 s (as long as a
  battery lasts), 15 in 20 s;
* ``task.station_capacity``: robots a station charges at once (8 stations);
* ``exchange.medea.lifetime``: the generation, in steps (400 = 40 s = 4 batteries).

Each cell is a sweep of the scenario's default run length, ``--seeds`` replicates (3 by
default; replicate k has the same seed in every cell and in docs/make_results.py), and
each run's final population is validated frozen (``embodied validate``, no exchange, one
trial) beside the same seed's random start genomes. The rule and the table are in the
page this writes, docs/survival-sweep.md.

    nice -n 5 python docs/survival_sweep.py --workers 1      # about 30 CPU-minutes
    python docs/survival_sweep.py --report-only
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

RATE = "task.station_rate"
CAP = "task.station_capacity"
LIFE = "exchange.medea.lifetime"
AS_BEFORE = "as before"

# every cell pins all three keys, so that a cell does not change when the chosen one
# becomes the scenario's default
CELLS: dict[str, dict[str, Any]] = {
    AS_BEFORE: {RATE: 50.0, CAP: 4, LIFE: 400},
    "rate 20": {RATE: 20.0, CAP: 4, LIFE: 400},
    "rate 15": {RATE: 15.0, CAP: 4, LIFE: 400},
    "rate 20, lifetime 800": {RATE: 20.0, CAP: 4, LIFE: 800},
    "rate 20, capacity 2": {RATE: 20.0, CAP: 2, LIFE: 400},
}

METRICS = {
    "external_on_station_fraction": "on a station",
    "external_time_alive_s": "time alive, all robots (s)",
    "external_alive_fraction": "alive",
    "external_mean_lifetime_s": "time alive, alive robots (s)",
}
RISES = ("external_on_station_fraction", "external_time_alive_s")
TRIAL_STEPS = 3000


def validate_cell(folder: Path, steps: int | None, quiet: bool) -> None:
    """Validate each run's final genomes and the same seed's random start genomes."""
    from embodied.config import build_config
    from embodied.runner import RunOptions, run_scenario
    from embodied.scenario import get_scenario
    from embodied.validate import validate

    sc = get_scenario("survival")
    n = steps or TRIAL_STEPS
    plan = json.loads((folder / "sweep.json").read_text())
    for r in plan["runs"]:
        rf = folder / r["folder"]
        rnd = folder / "random-genomes" / r["folder"]
        if not (rnd / "summary.json").exists():
            doc = json.loads((rf / "config.json").read_text())
            cfg = build_config(data=doc["config"], task_type=sc.task).replace(**{"run.steps": 1})
            run_scenario(sc, cfg, RunOptions(out=rnd, force=True, no_rrd=True, quiet=True))
        for src in (rf, rnd):
            cache = src / "validation" / f"sweep-{n}.json"
            if cache.exists():
                continue
            res = validate(
                src, trials=1, steps=n, baseline=False, out=src / "validation", quiet=True
            )
            cache.write_text(json.dumps(res))
            if not quiet:
                print(f"validated {src}", flush=True)


def _fmt(m: float, lo: float, hi: float) -> str:
    if math.isnan(m):
        return "n/a"
    return f"{m:.3f} [{lo:.3f}, {hi:.3f}]" if abs(m) < 10 else f"{m:.1f} [{lo:.1f}, {hi:.1f}]"


def _frozen(folder: Path, run: dict) -> tuple[float, float] | None:
    """(evolved, random) frozen alive fraction of one run, if validated."""
    out = []
    for src in (folder / run["folder"], folder / "random-genomes" / run["folder"]):
        found = sorted((src / "validation").glob("sweep-*.json"))
        if not found:
            return None
        rows = json.loads(found[-1].read_text())
        out.append(rows[0]["external_alive_fraction:f_avg"])
    return out[0], out[1]


def cell_stats(folder: Path, metrics: dict[str, str] | None = None) -> dict[str, Any] | None:
    """Per metric (first tenth, last tenth) intervals, the frozen comparison, CPU time."""
    from embodied.sweep import mean_ci, read_metrics

    if not (folder / "sweep.json").exists():
        return None
    plan = json.loads((folder / "sweep.json").read_text())
    runs = [read_metrics(folder / r["folder"]) for r in plan["runs"]]
    runs = [r for r in runs if r]
    if not runs:
        return None
    cpu = 0.0
    for r in plan["runs"]:
        with contextlib.suppress(OSError, ValueError, KeyError, TypeError):
            cpu += json.loads((folder / r["folder"] / "summary.json").read_text())["wall_time_s"]
    st: dict[str, Any] = {"n": len(runs), "cpu": cpu, "rows": min(len(r) for r in runs)}
    for m in METRICS if metrics is None else metrics:
        st[m] = (
            mean_ci([tenth_mean(r, m, last=False) for r in runs]),
            mean_ci([tenth_mean(r, m) for r in runs]),
        )
    frozen = [f for f in (_frozen(folder, r) for r in plan["runs"]) if f]
    if frozen:
        st["evolved"] = mean_ci([f[0] for f in frozen])
        st["random"] = mean_ci([f[1] for f in frozen])
        st["diff"] = mean_ci([f[0] - f[1] for f in frozen])
    return st


def bars(st: dict[str, Any]) -> list[bool]:
    """The bars of item 2 this cell meets: each of RISES rises with non-overlapping
    intervals, and frozen evolved genomes beat random ones (paired interval above 0)."""
    if st["n"] < 2:  # one run has no interval
        return [False] * (len(RISES) + 1)
    met = [st[m][1][1] > st[m][0][2] for m in RISES]
    met.append("diff" in st and st["diff"][1] > 0)
    return met


def _settings(over: dict[str, Any]) -> str:
    return f"rate {over[RATE]:g}, capacity {over[CAP]}, lifetime {over[LIFE]}"


def report(
    work: Path,
    docs: Path,
    cells: dict[str, dict[str, Any]] | None = None,
    page: str = "survival-sweep.md",
    header: str | None = None,
    notes: str | None = None,
    settings: Any = _settings,
    metrics: dict[str, str] | None = None,
) -> str | None:
    """Write docs/survival-sweep.md (or ``page``, for another set of ``cells``, with its
    own ``header``, ``notes``, settings column and ``metrics``); return the chosen
    cell's label."""
    from embodied.config import flatten
    from embodied.scenario import get_scenario

    cells = CELLS if cells is None else cells
    metrics = METRICS if metrics is None else metrics
    stats = {label: cell_stats(work / slug(label), metrics) for label in cells}
    stats = {k: v for k, v in stats.items() if v}
    if not stats:
        return None

    def key(label: str) -> tuple[int, float]:
        st = stats[label]
        rise = st[RISES[0]][1][0] - st[RISES[0]][0][0]
        return sum(bars(st)), rise

    best = max(stats, key=key)
    seeds = max(st["n"] for st in stats.values())
    cpu = sum(st["cpu"] for st in stats.values())
    steps = run_steps(work)
    trials = sorted(work.glob("*/runs/*/validation/sweep-*.json"))
    trial = int(trials[0].stem.split("-")[1]) if trials else TRIAL_STEPS
    stamp = time.strftime("%Y-%m-%d")
    lines = [
        (header or HEADER).format(stamp=stamp, trial=trial, seeds=seeds, last=seeds - 1),
        f"{seeds} seeds per cell, {steps} steps per run, {cpu / 60:.0f} CPU-minutes of "
        "evolution (validation not counted). Each cell: first tenth -> last tenth of the run.",
        "",
        "| cell | settings | n | " + " | ".join(f"`{m}` ({t})" for m, t in metrics.items()),
    ]
    lines[-1] += " | frozen alive: evolved | random | evolved - random | bars met |"
    lines.append("|---|---|---|" + "---|" * (len(metrics) + 4))
    for label, st in stats.items():
        sets = settings(cells[label])
        vals = [f"{_fmt(*st[m][0])} -> {_fmt(*st[m][1])}" for m in metrics]
        for k in ("evolved", "random", "diff"):
            vals.append(_fmt(*st[k]) if k in st else "n/a")
        vals.append(f"{sum(bars(st))} of 3")
        mark = " **(chosen)**" if label == best else ""
        lines.append(f"| {label}{mark} | {sets} | {st['n']} | " + " | ".join(vals) + " |")
    lines.append("")
    flat = flatten(get_scenario("survival").config({}))
    chosen = cells[best]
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
    lines.append("")
    tied = sum(key(k) == key(best) for k in stats) > 1
    lines += pick_note(sum(bars(stats[best])), tied, min(st["rows"] for st in stats.values()))
    documented = (3, get_scenario("survival").defaults["run.steps"])
    lines.append(notes_for(NOTES if notes is None else notes, seeds, steps, documented))
    lines.append("")
    docs.mkdir(parents=True, exist_ok=True)
    (docs / page).write_text("\n".join(lines))
    return best


HEADER = """# Choosing the survival environment (issue 17, item 2)

Generated by `python docs/survival_sweep.py` ({stamp}). Each cell is a sweep of the
survival scenario with the settings shown pinned (all else the scenario's defaults),
{seeds} replicates whose seeds are those of replicates 0 to {last} in [results.md](results.md).
mEDEA's rules are the reference's in every cell (docs/scenarios.md); only the
environment varies: the charge rate of a station (a battery holds 100 and drains 10 per
second, also while it charges), the robots a station charges at once (8 stations), and
the generation length in steps. Measures are averaged over every step of each recording
interval. `external_time_alive_s` is the time since each robot last stopped (battery
death or inactivity) with stopped robots counting 0, over all robots;
`external_mean_lifetime_s` is the same over the alive robots only. "Frozen alive" is the
alive fraction of the run's final genomes validated frozen (no exchange, one
{trial}-step trial), beside the same seed's random start genomes, and their difference
paired by seed.

**Rule.** The bars of item 2 are: the on-station fraction and the time alive both rise
from the first to the last tenth of the run with non-overlapping 95 % intervals, and
frozen evolved genomes keep more robots alive than random ones (paired interval above
0). The cell meeting most of the three bars with these {seeds} seeds is chosen, ties broken by
the larger mean rise of the on-station fraction; it becomes the scenario's default and
is then run with 10 seeds in [results.md](results.md), where the claim is judged.
"""

NOTES = """
## Food instead of stations (2026-12-17)

A station never empties, so a random genome that parks on one survives; none of the
station settings here met item 2's bars. Food that is eaten and regrows elsewhere (the
original's energy points; `task.source = food`, chosen in
[survival-food-sweep.md](survival-food-sweep.md)) met all of them with 10 seeds
([results.md](results.md)). The station runs below are unchanged.

## The 10-seed confirmation (results.md, 2026-12-17)

Rate 20 with 10 seeds met none of item 2's bars: from the first tenth to the last, alive
0.43 [0.39, 0.48] -> 0.51 [0.44, 0.58], on station 0.20 [0.15, 0.25] -> 0.25 [0.18,
0.32], time alive 12.4 [9.5, 15.3] -> 18.5 [11.7, 25.2] s (every pair of intervals
overlaps; 7 of 10 runs rise in each), and frozen its evolved genomes kept 0.24 [0.18,
0.31] of the robots alive against 0.26 [0.23, 0.30] for random genomes (paired
difference -0.02 [-0.09, 0.05]). At rate 50, the earlier default, the previous
regeneration's 10 seeds had the alive fraction rise clearly and frozen genomes beat
random ones. So the scenario's default went back to rate 50, against this page's rule;
results.md shows both conditions with 10 seeds.

## What the sweep says (2026-12-16)

No cell meets any of the three bars with three seeds: the seeds differ more than the
cells do. The rule picks **rate 20** on the tie-break (the on-station fraction rises by
0.05 on average, in two of its three runs, and falls in every other cell but rate 15).
What the cells show:

- **Charging faster than a battery drains (rate 50, as before)**: the alive fraction
  and the time alive over all robots rise most (two of three runs from 15-21 s to 27-35
  s), but the on-station fraction falls: a 2.5-s touch refills a battery, and what
  evolves is going to a station, charging and leaving.
- **Slower charging (rate 20, 15)**: a robot must stay longer on a station; at 20 the
  on-station fraction rises a little, at 15 nothing rises (a robot that recharges
  spends two thirds of its life on a station).
- **A longer generation (800 steps, eight batteries)**: one of three populations
  collapses to 3 active robots and another falls to 8; a robot that does not recharge
  now sends for an eighth of each generation only, and too few do at the start.
- **Fewer places (capacity 2, 16 places for 40 robots)**: everything falls.

Why the on-station fraction is a weak sign of energy harvesting under mEDEA: a robot
stores one copy per (sender, birth), so a genome spreads by the number of different
robots its carrier meets, not by how long it is sent. A random genome that parks on a
station stays alive but meets few robots; one that charges and drives on meets many,
and the dead and inactive robots it passes, which keep listening, carry its genome into
the next generation (our reading of the rules; the sweep does not measure meetings). So
mEDEA selects charging and moving on over staying; the first
tenth's on-station fraction (about 0.2, twice the stations' 9 % of the floor) is high
because in the first generations the survivors are mostly the parked random genomes.
"""


def main(
    argv: list[str] | None = None,
    work: str = "survival-env",
    description: str | None = None,
    **page: Any,
) -> int:
    """The command line; ``work`` names the default work folder under sweeps/,
    ``description`` the script's first docstring paragraph, and ``page`` holds
    :func:`report`'s keywords for another set of cells."""
    p = argparse.ArgumentParser(description=(description or __doc__).split("\n\n")[0])
    p.add_argument("--seeds", type=int, default=3, help="replicates per cell (default 3)")
    p.add_argument("--workers", type=int, default=1, help="runs at once (default 1)")
    p.add_argument(
        "--work",
        type=Path,
        default=ROOT / "sweeps" / work,
        help=f"folder for the runs (default sweeps/{work})",
    )
    p.add_argument("--steps", type=int, help="override run.steps (quick checks only)")
    p.add_argument("--report-only", action="store_true", help="write the page from runs made")
    p.add_argument(
        "--docs",
        type=Path,
        default=DOCS,
        help="folder the page goes to (default docs/: a quick check should name another)",
    )
    p.add_argument("--quiet", action="store_true", help="print only the pick")
    a = p.parse_args(argv)
    cells = page.get("cells", CELLS)
    if not a.report_only:
        for out in run_cells("survival", cells, a.work, a.seeds, a.workers, a.steps, a.quiet):
            validate_cell(out, a.steps and min(a.steps, 300), a.quiet)
    best = report(a.work, a.docs, **page)
    if best is None:
        print("no finished cells", file=sys.stderr)
        return 1
    print(f"chosen {best}; wrote {a.docs / page.get('page', 'survival-sweep.md')}")
    return 0


if __name__ == "__main__":
    sys.exit(main())

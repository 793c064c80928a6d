"""MONEE on concurrent foraging: ``python docs/make_monee.py`` writes docs/monee.md.

Reproduces the two claims of Haasdijk, Bredeche & Eiben (PLoS ONE 2014, "Combining
environment-driven adaptation and task-driven optimisation in evolutionary robotics"),
abstract: with swarms of 100 simulated e-pucks "MONEE does indeed promote task-driven
behaviour without compromising environmental adaptation", and the "market mechanism ...
can ensure equitable distribution of effort over multiple tasks, a particularly pressing
issue if the environment promotes specialisation in single tasks".

Here: ``scenarios/foraging.py`` with its MONEE setting (``scenarios.foraging.MONEE``: 100
robots, two item types, red scarce (5 per 20 robots) and green plentiful (25), so that
the environment favours green; mEDEA's global clock) in three environments
(:data:`SETTINGS`: ``dense``, the setting as it is; ``sparse``, the arena's side doubled,
where robots that meet nobody in a lifetime drop out, so that viability is tested;
``split``, red items in the left half and green in the right, so that collecting both
costs travel) and three conditions, replicate k of every condition sharing one seed:

- ``monee``: ``exchange.protocol = monee`` (task-driven binary tournament on priced
  per-task counters, the market on);
- ``no_market``: the same with ``exchange.monee.market = false`` (all prices 1);
- ``medea``: ``exchange.protocol = medea`` with random selection (no task selection).

Reported: in the last quarter of each run, items per robot per minute (both types, and
each), the fraction of robots active (viability: mEDEA's environment-driven survival),
and the effort balance ``min(rate) / max(rate)`` over the two types (1: equal effort);
means over seeds with 95 % t intervals, and paired (by seed) differences. Runs go to
``runs/monee-400/`` (``<condition>/sNN`` for the dense setting, ``<setting>/<condition>/sNN``
for the others; an interrupted invocation continues where it stopped); one process.
Task and viability are judged in the sparse setting, the market in the split one.

``--quick`` runs two seeds of short, small runs into a temporary folder (the test suite
uses it) and writes its page to ``runs/monee-quick/`` unless ``--out`` says where;
``--seeds``, ``--steps``, ``--lifetime`` and ``--robots`` change the design. The
defaults (100 robots, 16,000 steps = 26.7 simulated minutes, the setting's 400-step
lifetimes: 40 generations) take about 20 s of one core a run (25 s in the sparse
setting), 90 runs in all.
"""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path
from typing import Any

import numpy as np

from embodied.sweep import mean_ci, read_metrics

sys.path.insert(0, str(Path(__file__).resolve().parent))
import page_cli

DOCS = Path(__file__).resolve().parent
sys.path.insert(0, str(DOCS.parent))
NOTES = page_cli.NOTES
CONDITIONS: dict[str, tuple[str, dict[str, Any]]] = {
    "monee": ("MONEE (market)", {}),
    "no_market": ("MONEE without market", {"exchange.monee.market": False}),
    "medea": ("mEDEA (no task selection)", {"exchange.protocol": "medea"}),
}
#: The environments, each run under every condition: the MONEE setting as it is
#: (``dense``), a sparser swarm where robots that meet nobody in a lifetime drop out
#: (``sparse``: the arena's side doubled for the same robots and items per robot, so a
#: quarter of the density), and the two item types in separate halves of the arena
#: (``split``: collecting both costs travel, so the environment can favour the plentiful
#: green half over the scarce red one).
SETTINGS: dict[str, tuple[str, dict[str, Any]]] = {
    "dense": ("dense (the MONEE setting)", {}),
    "sparse": ("sparse (arena side x 2)", {"task.side": 4.0}),
    "split": ("split (red half, green half)", {"task.layout": "split"}),
}
VIABLE = -0.05  # "without losing viability": active fraction at most 5 points lower


def _done(folder: Path) -> bool:
    try:
        return json.loads((folder / "summary.json").read_text()).get("status") == "completed"
    except (OSError, ValueError):
        return False


def design(robots: int, steps: int, lifetime: int, quick: bool) -> dict[str, Any]:
    from scenarios.foraging import MONEE

    over = {"robots.count": 12, "run.steps": 600, "exchange.medea.lifetime": 100} if quick else {}
    return {
        **MONEE,
        "robots.count": robots,
        "run.steps": steps,
        "exchange.medea.lifetime": lifetime,
        **over,
    }


def folder(work: Path, setting: str, cond: str) -> Path:
    """Where a (setting, condition)'s runs go; the dense setting's at ``work/<cond>`` (the
    layout of the first version of this script, so its runs are reused)."""
    return work / cond if setting == "dense" else work / setting / cond


def run_all(work: Path, seeds: int, fixed: dict[str, Any]) -> None:
    """Every (seed, setting, condition) run, seed by seed; finished runs are skipped."""
    from embodied.runner import RunOptions, run_scenario
    from embodied.scenario import get_scenario

    sc = get_scenario("foraging")
    for seed in range(1, seeds + 1):
        for setting, (_, env) in SETTINGS.items():
            for cond, (_, over) in CONDITIONS.items():
                out = folder(work, setting, cond) / f"s{seed:02d}"
                if _done(out):
                    continue
                cfg = sc.config({**fixed, **env, **over, "run.seed": seed})
                res = run_scenario(
                    sc, cfg, RunOptions(out=out, force=True, no_rrd=True, quiet=True)
                )
                if res.exit_code:
                    raise SystemExit(f"{out} failed: {res.summary.get('error')}")
                print(f"{out}: {res.summary.get('wall_time_s')} s", flush=True)


def measures(rows: list[dict[str, float]], n: int) -> dict[str, float]:
    """End-of-run measures: means over the last quarter of the rows."""
    part = rows[-max(1, len(rows) // 4) :]

    def mean(k: str) -> float:
        v = [x for r in part if (x := r.get(k, math.nan)) == x]
        return float(np.mean(v)) if v else math.nan

    red, green = (
        mean("external_items_per_robot_min_red"),
        mean("external_items_per_robot_min_green"),
    )
    hi = max(red, green)
    return {
        "items": mean("external_items_per_robot_min"),
        "red": red,
        "green": green,
        "active": mean("active_robots") / n,
        "balance": min(red, green) / hi if hi > 0 else math.nan,
        "red_share": red / (red + green) if red + green > 0 else math.nan,
        "price_red": mean("monee_price_red"),
        "price_green": mean("monee_price_green"),
    }


def collect(work: Path, n: int) -> dict[str, dict[str, dict[str, Any]]]:
    """Per setting and condition: its runs (in seed order) and each measure's per-seed
    values."""
    out: dict[str, dict[str, dict[str, Any]]] = {}
    for setting in SETTINGS:
        out[setting] = {}
        for cond in CONDITIONS:
            where = folder(work, setting, cond)
            runs = [m for d in sorted(where.glob("s*")) if _done(d) and (m := read_metrics(d))]
            per = [measures(r, n) for r in runs]
            keys = per[0] if per else {}
            out[setting][cond] = {"runs": runs, **{k: [p[k] for p in per] for k in keys}}
    return out


_fmt = page_cli.fmt
paired = page_cli.paired


def _ran(data: dict[str, dict[str, Any]]) -> bool:
    return all(data[c]["runs"] for c in CONDITIONS)


def verdicts(data: dict[str, dict[str, dict[str, Any]]]) -> dict[str, tuple[str, str]]:
    """Per claim: (short verdict, the numbers behind it).

    Task and viability are judged in the sparse setting, where a robot that meets
    nobody in a lifetime drops out (in the dense one every robot of every condition
    stays active, so viability is not tested there); the market in the split setting,
    where collecting both types costs travel.
    """
    runs = {k: _ran(v) for k, v in data.items()}
    if not runs.get("dense") and not runs.get("sparse"):
        return {k: ("not run", "no runs") for k in ("task", "market")}
    up, kept, why = {}, {}, []
    for setting in ("dense", "sparse"):
        if not runs.get(setting):
            continue
        d = data[setting]
        dt = paired(d["monee"]["items"], d["medea"]["items"])
        dv = paired(d["monee"]["active"], d["medea"]["active"])
        up[setting] = dt[1] > 0
        tested = min(min(d[c]["active"]) for c in CONDITIONS) < 1.0 - 1e-9
        kept[setting] = (dv[1] > VIABLE) if tested else None
        why.append(
            f"{setting}: items per robot per minute, MONEE - mEDEA {_fmt(dt)}; active "
            f"fraction, MONEE - mEDEA {_fmt(dv)}"
            + ("" if tested else " (every robot of every condition active: untested)")
        )
    why_t = "; ".join(why) + f" (viability kept if the lower end is above {VIABLE})"
    sp_up, sp_kept, de_up = up.get("sparse"), kept.get("sparse"), up.get("dense")
    if sp_kept is None and runs.get("sparse"):
        task = "partly: viability is not tested (no robot drops out even in the sparse swarm)"
    elif sp_kept is None:
        task = (
            "partly: MONEE collects more, but viability is not tested here (every robot of "
            "every condition stays active: nothing in this setting can kill it)"
            if de_up
            else "not reproduced: MONEE does not collect more than mEDEA"
        )
    elif sp_up and sp_kept:
        task = "reproduced"
    elif sp_kept and de_up:
        task = (
            "partly: MONEE collects more in the dense swarm; in the sparse one, where robots "
            "drop out, it keeps viability but does not collect clearly more"
        )
    elif sp_kept:
        task = "not reproduced: viability kept, but MONEE does not collect more than mEDEA"
    elif sp_up or de_up:
        task = "partly: MONEE collects more, but loses viability in the sparse swarm"
    else:
        task = "not reproduced"
    where = "split" if runs.get("split") else "dense"
    d = data[where]
    if not runs.get(where):
        return {"task": (task, why_t), "market": ("not run", "no runs")}
    db = paired(d["monee"]["balance"], d["no_market"]["balance"])
    ds = paired(d["monee"]["red"], d["no_market"]["red"])
    dn = paired(d["monee"]["items"], d["no_market"]["items"])
    why_m = (
        f"{where}: balance min/max of the two types' rates, market - no market {_fmt(db)}; "
        f"scarce (red) items per robot per minute, market - no market {_fmt(ds)}; all "
        f"items {_fmt(dn)}"
    )
    if db[1] > 0 and ds[1] > 0:
        market = "reproduced"
    elif db[1] > 0:
        market = (
            "partly: the market evens the items collected by type (balance up), but through "
            "fewer plentiful items, not more scarce ones"
        )
    elif db[0] > 0:
        market = "not shown: balance higher with the market, but the interval includes 0"
    else:
        market = "not reproduced: the market does not raise the balance"
    return {"task": (task, why_t), "market": (market, why_m)}


def figure(data: dict[str, dict[str, dict[str, Any]]], n: int, path: Path) -> None:
    """Mean and 95 % band over seeds, one row of panels per setting: items per robot per
    minute by type, active fraction."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    panels = (
        ("external_items_per_robot_min_red", "red (scarce) items / robot / min", 1.0),
        ("external_items_per_robot_min_green", "green items / robot / min", 1.0),
        ("active_robots", "active fraction", 1.0 / n),
    )
    settings = [k for k in SETTINGS if any(data[k][c]["runs"] for c in CONDITIONS)] or ["dense"]
    fig, axes = plt.subplots(
        len(settings), len(panels), figsize=(13, 3.4 * len(settings)), squeeze=False
    )
    for row, setting in zip(axes, settings, strict=True):
        for ax, (key, label, scale) in zip(row, panels, strict=True):
            for cond, (name, _) in CONDITIONS.items():
                runs = data[setting][cond]["runs"]
                if not runs:
                    continue
                k = min(len(r) for r in runs)
                t = np.array([r["time_s"] for r in runs[0][:k]]) / 60
                vals = np.array([[r.get(key, math.nan) * scale for r in x[:k]] for x in runs])
                ci = np.array([mean_ci(list(vals[:, j])) for j in range(k)])
                ax.plot(t, ci[:, 0], label=f"{name} ({len(runs)})")
                ax.fill_between(t, ci[:, 1], ci[:, 2], alpha=0.2)
            ax.set_xlabel("simulated time (min)")
            ax.set_ylabel(label)
            ax.set_title(SETTINGS[setting][0], fontsize=9)
        row[0].legend(fontsize=8)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=100)
    plt.close(fig)


def page(
    data: dict[str, dict[str, dict[str, Any]]],
    fixed: dict[str, Any],
    seeds: int,
    quick: bool,
    fig_name: str,
) -> str:
    """The markdown of docs/monee.md."""
    v = verdicts(data)
    if quick:
        v = {k: (page_cli.NO_VERDICT, why) for k, (_, why) in v.items()}
    n, steps = fixed["robots.count"], fixed["run.steps"]
    life = fixed.get("exchange.medea.lifetime", 400)
    done = {k: min(len(data[k][c]["runs"]) for c in CONDITIONS) for k in SETTINGS}
    base = (
        f"foraging, {n} robots, red 5 / green 25 items per 20 robots, {steps:,} steps "
        f"({steps // life} lifetimes of {life})"
    )
    m = {
        k: {
            c: {x: mean_ci(data[k][c].get(x, [])) for x in ("items", "active", "balance")}
            for c in CONDITIONS
        }
        for k in SETTINGS
    }
    judge = "sparse" if done["sparse"] else "dense"
    market = "split" if done["split"] else "dense"
    task_number = (
        f"{judge}: items/robot/min MONEE {_fmt(m[judge]['monee']['items'])} vs mEDEA "
        f"{_fmt(m[judge]['medea']['items'])}; active {_fmt(m[judge]['monee']['active'])} "
        f"vs {_fmt(m[judge]['medea']['active'])}"
    )
    if judge == "sparse" and done["dense"]:
        task_number += (
            f"; dense: items MONEE {_fmt(m['dense']['monee']['items'])} vs mEDEA "
            f"{_fmt(m['dense']['medea']['items'])}"
        )
    lines = [
        "# MONEE: task-driven parent selection with a market, on concurrent foraging",
        "",
        f"Generated by `python docs/make_monee.py{' --quick' if quick else ''}` ({seeds} "
        "seeds requested per condition and setting). Values are means over seeds with 95 % "
        "t intervals in brackets, over the last quarter of each run.",
        "",
        "Reproduction-table rows (for docs/results.md):",
        "",
        "| claim (source) | our setting | our number | verdict |",
        "|---|---|---|---|",
        "| MONEE promotes task behaviour without compromising environmental adaptation "
        f"(Haasdijk, Bredeche & Eiben, PLoS ONE 2014) | {base}, {SETTINGS[judge][0]}"
        + (" and dense" if judge == "sparse" and done["dense"] else "")
        + f", {done[judge]} seeds | {task_number} | {v['task'][0]} |",
        f"| the market mechanism spreads effort over tasks (same) | {base}, "
        f"{SETTINGS[market][0]}, MONEE with and without market, {done[market]} seeds | "
        f"balance {_fmt(m[market]['monee']['balance'])} vs "
        f"{_fmt(m[market]['no_market']['balance'])} | {v['market'][0]} |",
        "",
        f"**Task and viability: {v['task'][0]}.** {v['task'][1]}.",
        "",
        f"**Market: {v['market'][0]}.** {v['market'][1]}.",
        "",
    ]
    keys = ("items", "red", "green", "red_share", "active", "balance", "price_red", "price_green")
    for setting, (title, env) in SETTINGS.items():
        if not done[setting]:
            continue
        sets = ", ".join(f"`{k}={_toml(x)}`" for k, x in env.items()) or "the setting as it is"
        lines += [
            f"### {title[0].upper() + title[1:]}",
            "",
            f"Overrides: {sets}.",
            "",
            "| condition | seeds | items / robot / min | red (scarce) | green | red share "
            "| active fraction | balance | mean price red | mean price green |",
            "|---|---|---|---|---|---|---|---|---|---|",
        ]
        for cond, (name, _) in CONDITIONS.items():
            d = data[setting][cond]
            cells = [_fmt(mean_ci(d.get(k, []))) for k in keys]
            lines.append(f"| {name} | {len(d['runs'])} | " + " | ".join(cells) + " |")
        lines.append("")
    lines += [
        "Red share is red / (red + green) items. Prices are the mean over robots of the "
        "prices each used at its last pick (mEDEA and MONEE without market: n/a or 1).",
        "",
        f"![items by type and active fraction over time, per setting](figures/{fig_name})",
        "",
        *FIDELITY,
    ]
    if quick:
        lines.insert(2, page_cli.SMOKE)
    return "\n".join(lines)


def _toml(x: Any) -> str:
    return str(x).lower() if isinstance(x, bool) else str(x)


FIDELITY = [
    "## The setting, and what follows the paper",
    "",
    "MONEE (`embodied/exchange/monee.py`) runs on mEDEA's rules "
    "(`embodied/exchange/medea.py`): every step each alive robot broadcasts its genome and "
    "its per-task counters (items of each colour collected in its current lifetime); a "
    "receiver keeps one copy per (sender, birth) with the counters of the latest hearing. "
    "At the end of each lifetime (one global clock) a robot prices each task from "
    "its own store, p_j = 1 - C_j / sum_t C_t (C_j: items of type j reported by the stored "
    "genomes), scores each stored genome by sum_j p_j c_j, picks the parent by binary "
    "tournament, mutates it (sigma 0.1 of the half-range) and empties its store; a robot "
    "that heard nobody goes inactive and listens (the environment-driven survival).",
    "",
    "Read here: the paper's abstract only; the full text was not available. Written from "
    "the authors' description as remembered, not verified: the price formula, the "
    "binary tournament, the absence of batteries (items give no energy here; "
    "`--set energy.enabled=true --set task.energy=[20.0]` combines them), and that the "
    "store fills during the lifetime instead of during the paper's stationary 'egg' "
    "period. Our robots are this project's Khepera-like bodies in the foraging arena "
    "(items regrow 10 s after pickup at a random place), not roborobo's e-pucks; the "
    "unequal item counts, the sparse arena and the split layout (`task.layout = split`: "
    "each type regrows only in its own strip of the arena) are our ways of making the "
    "environment favour one task, of letting robots drop out, and of making the tasks "
    "compete for a robot's time.",
    "",
]


def main(argv: list[str] | None = None) -> int:
    ap = page_cli.parser(__doc__ or "", "monee", "condition and setting", "runs/monee-400")
    ap.add_argument("--robots", type=int, default=100, help="robots (default 100, the paper's)")
    ap.add_argument("--steps", type=int, default=16_000, help="steps per run (default 16,000)")
    ap.add_argument("--lifetime", type=int, default=400, help="steps per lifetime (default 400)")
    a = ap.parse_args(argv)
    seeds = page_cli.settle(ap, a, "monee")
    fixed = design(a.robots, a.steps, a.lifetime, a.quick)
    with page_cli.work_folder(a, "runs/monee-400") as work:
        if not a.report_only:
            run_all(work, seeds, fixed)
        data = collect(work, fixed["robots.count"])
        fig_name = "monee-quick.png" if a.quick else "monee.png"
        figure(data, fixed["robots.count"], a.out.parent / "figures" / fig_name)
        page_cli.write_page(a.out, page(data, fixed, seeds, a.quick, fig_name))
    return 0


if __name__ == "__main__":
    sys.exit(main())

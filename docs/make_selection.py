"""mEDEA with selection pressure: ``python docs/make_selection.py`` writes docs/selection.md.

Reproduces the comparison of Fernandez Perez, Boumaza & Charpillet (ALIFE 2014, "Comparison
of selection methods in on-line distributed evolutionary robotics", arXiv 1501.01457):
task-driven mEDEA, where each robot broadcasts its genome with its own fitness estimate
and, at the end of a lifetime, selects the genome it adopts from those it stored, by
``random`` (plain mEDEA), ``tournament`` (binary), ``rank`` or ``best``, on a navigation
task with obstacle avoidance and on a collective foraging task. Their claim (abstract):
"the higher the selection pressure, the better the performances obtained, especially for
the more challenging food foraging task".

Here: ``scenarios/navigation.py`` (10 robots) and ``scenarios/foraging.py`` (20 robots)
with ``exchange.protocol = medea`` on its global clock (400-step lifetimes), the fitness
being the task measure averaged over the current genome's life (``performance.measure =
phi_life`` / ``reward_life``), the stored fitness refreshed at every hearing
(``exchange.medea.report = latest``); 10 seeds per selection, replicate k of every
selection sharing one seed. Reported: the tasks' external measures in the first and the
last 10 % of the run, means over seeds with 95 % t intervals, and the paired difference
best - random. Runs go to ``runs/selection/`` (a sweep per task and selection; an
interrupted invocation continues where it stopped); one worker process.

``--quick`` runs two seeds of short, small runs into a temporary folder and writes the
page to ``--out`` (default ``runs/selection-quick/``; the test suite uses it); ``--seeds``
changes the number of seeds.
"""

from __future__ import annotations

import itertools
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
NOTES = page_cli.NOTES
SELECTIONS = ("random", "tournament", "rank", "best")  # roughly increasing pressure
LABEL = {
    "random": "random (mEDEA)",
    "tournament": "binary tournament",
    "rank": "rank",
    "best": "best",
}
COMMON = {
    "exchange.protocol": "medea",
    "exchange.medea.report": "latest",
    "exchange.medea.include_self": False,
    "exchange.medea.tournament_size": 2,
}
TASKS: dict[str, dict[str, Any]] = {
    "navigation": {
        "fixed": {"robots.count": 10, "run.steps": 20_000, "performance.measure": "phi_life"},
        "quick": {"robots.count": 4, "run.steps": 600, "exchange.medea.lifetime": 100},
        "metrics": {
            "external_speed_free": "free-space speed (fraction of top speed)",
            "mean_performance": "mean Phi over the current lives",
        },
        "score": "external_speed_free",
    },
    "foraging": {
        "fixed": {"robots.count": 20, "run.steps": 20_000, "performance.measure": "reward_life"},
        "quick": {"robots.count": 6, "run.steps": 600, "exchange.medea.lifetime": 100},
        "metrics": {"external_items_per_robot_min": "items per robot per minute"},
        "score": "external_items_per_robot_min",
    },
}


def _done(folder: Path) -> bool:
    try:
        return json.loads((folder / "summary.json").read_text()).get("status") == "completed"
    except (OSError, ValueError):
        return False


def run_all(work: Path, seeds: int, quick: bool) -> None:
    """Every (seed, task, selection) run, seed by seed so that an interrupted invocation
    leaves every arm with the same seeds; finished runs are skipped. One process."""
    from embodied.runner import RunOptions, run_scenario
    from embodied.scenario import get_scenario

    for seed in range(1, seeds + 1):
        for task, spec in TASKS.items():
            sc = get_scenario(task)
            fixed = {**COMMON, **spec["fixed"], **(spec["quick"] if quick else {})}
            for sel in SELECTIONS:
                out = work / task / sel / f"s{seed:02d}"
                if _done(out):
                    continue
                cfg = sc.config({**fixed, "exchange.medea.selection": sel, "run.seed": seed})
                res = run_scenario(
                    sc, cfg, RunOptions(out=out, force=True, no_rrd=True, quiet=True)
                )
                if res.exit_code:
                    raise SystemExit(f"{out} failed: {res.summary.get('error')}")
                if not quick:
                    print(f"{out}: {res.summary.get('wall_time_s')} s", flush=True)


def _runs(folder: Path) -> list[list[dict[str, float]]]:
    """Metrics of the completed runs of one arm, in seed order."""
    return [m for d in sorted(folder.glob("s*")) if _done(d) and (m := read_metrics(d))]


def _window(rows: list[dict[str, float]], metric: str, head: bool) -> float:
    """Mean of ``metric`` over the first (``head``) or the last 10 % of the rows."""
    k = max(1, len(rows) // 10)
    part = rows[:k] if head else rows[-k:]
    return float(np.nanmean([r.get(metric, math.nan) for r in part]))


_fmt = page_cli.fmt
paired = page_cli.paired


def collect(work: Path) -> dict[str, dict[str, Any]]:
    """Per task: per selection, per metric, the (start, end) values of every seed."""
    out: dict[str, dict[str, Any]] = {}
    for task, spec in TASKS.items():
        out[task] = {}
        for sel in SELECTIONS:
            runs = _runs(work / task / sel)
            out[task][sel] = {
                "runs": runs,
                **{
                    m: ([_window(r, m, True) for r in runs], [_window(r, m, False) for r in runs])
                    for m in spec["metrics"]
                },
            }
    return out


def _order(means: dict[str, float]) -> str:
    """The selections by end mean, lowest first: ``<`` between means that differ at the
    printed precision, ``=`` between those that do not."""
    ranked = sorted(SELECTIONS, key=lambda s: means[s])
    text = ranked[0]
    for a, b in itertools.pairwise(ranked):
        text += (" = " if f"{means[a]:.3f}" == f"{means[b]:.3f}" else " < ") + b
    return text


def verdict(data: dict[str, dict[str, Any]]) -> tuple[str, str]:
    """(short verdict, reasons) against the paper's claim, from the intervals."""
    gains, reasons, up = {}, [], {}
    for task, spec in TASKS.items():
        m = spec["score"]
        ends = {s: data[task][s][m][1] for s in SELECTIONS}
        means = {s: float(np.nanmean(v)) if v else math.nan for s, v in ends.items()}
        d = paired(ends["best"], ends["random"])
        up[task] = d[1] > 0
        base = abs(means["random"]) or math.nan
        gains[task] = (means["best"] - means["random"]) / base
        where = {"above": " (above 0)", "no interval": ""}.get(page_cli.side(d), " (includes 0)")
        gain = "n/a" if math.isnan(gains[task]) else f"{gains[task]:+.0%}"
        reasons.append(
            f"{task}: best - random {_fmt(d)}{where}, relative gain {gain}; "
            f"end means in order {_order(means)}"
        )
    more_in_foraging = gains["foraging"] > gains["navigation"]
    reasons.append(
        "gain larger in foraging than in navigation"
        if more_in_foraging
        else "gain not larger in foraging than in navigation"
    )
    if all(up.values()) and more_in_foraging:
        short = "reproduced"
    elif all(up.values()):
        short = "partly: best beats random in both tasks, but the gain is not larger in foraging"
    elif any(up.values()):
        short = "partly: best beats random in " + " and ".join(t for t in up if up[t]) + " only"
    else:
        short = "not reproduced: best does not beat random in either task"
    return short, "; ".join(reasons)


SMOOTH = 10  # recording intervals (1,000 steps at record.every = 100) in the figure


def _moving(v: np.ndarray, w: int) -> np.ndarray:
    """Trailing mean over up to ``w`` values, NaNs ignored (NaN where all are)."""
    out = np.full(len(v), math.nan)
    for j in range(len(v)):
        part = v[max(0, j - w + 1) : j + 1]
        part = part[part == part]
        if len(part):
            out[j] = part.mean()
    return out


def figure(data: dict[str, dict[str, Any]], path: Path) -> None:
    """Mean and 95 % band over seeds of each task's score, per selection."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(TASKS), figsize=(11, 4))
    for ax, (task, spec) in zip(axes, TASKS.items(), strict=True):
        m = spec["score"]
        for sel in SELECTIONS:
            runs = data[task][sel]["runs"]
            if not runs:
                continue
            k = min(len(r) for r in runs)
            t = np.array([row["time_s"] for row in runs[0][:k]])
            vals = np.array([[row.get(m, math.nan) for row in r[:k]] for r in runs])
            smooth = np.array([_moving(v, SMOOTH) for v in vals])
            ci = np.array([mean_ci(list(smooth[:, j])) for j in range(k)])
            ax.plot(t / 60, ci[:, 0], label=f"{LABEL[sel]} ({len(runs)})")
            ax.fill_between(t / 60, ci[:, 1], ci[:, 2], alpha=0.2)
        ax.set_title(f"{task} (moving mean over {SMOOTH} recording intervals)")
        ax.set_xlabel("simulated time (min)")
        ax.set_ylabel(spec["metrics"][m])
        ax.legend(fontsize=8)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def page(data: dict[str, dict[str, Any]], seeds: int, quick: bool, fig_name: str) -> str:
    """The markdown of docs/selection.md."""
    short, reasons = verdict(data)
    if quick:
        short = page_cli.NO_VERDICT
    eff = {t: {**s["fixed"], **(s["quick"] if quick else {})} for t, s in TASKS.items()}
    nav, fora = eff["navigation"], eff["foraging"]
    n_done = {t: min(len(data[t][s]["runs"]) for s in SELECTIONS) for t in TASKS}
    ends = {t: {s: mean_ci(data[t][s][TASKS[t]["score"]][1]) for s in SELECTIONS} for t in TASKS}
    number = "; ".join(
        f"{t} {TASKS[t]['score']} best {_fmt(ends[t]['best'])} vs random {_fmt(ends[t]['random'])}"
        for t in TASKS
    )
    setting = (
        f"task-driven mEDEA (lifetime {nav.get('exchange.medea.lifetime', 400)} steps, "
        f"lifetime-mean fitness), navigation {nav['robots.count']} robots x "
        f"{nav['run.steps']:,} steps, foraging {fora['robots.count']} robots x "
        f"{fora['run.steps']:,} "
        f"steps, {n_done['navigation']} / {n_done['foraging']} seeds"
    )
    lines = [
        "# mEDEA with selection pressure",
        "",
        f"Generated by `python docs/make_selection.py`{' --quick' if quick else ''} "
        f"({seeds} seeds requested per selection). Values are means over seeds with 95 % t "
        'intervals in brackets; "start" is the mean over the first 10 % of a run, "end" '
        "over the last 10 %.",
        "",
        "Reproduction-table row (for docs/results.md):",
        "",
        "| claim (source) | our setting | our number | verdict |",
        "|---|---|---|---|",
        "| higher selection pressure in task-driven mEDEA gives better task performance, "
        "most in foraging (Fernandez Perez, Boumaza & Charpillet, ALIFE 2014) "
        f"| {setting} | {number} | {short} |",
        "",
        f"**Verdict: {short.split(':')[0]}.** {reasons}.",
        "",
        "## The algorithm",
        "",
        "Each robot runs mEDEA (Bredeche & Montanier 2010; `embodied/exchange/medea.py`): "
        "every step it broadcasts its genome, here together with its own fitness estimate "
        "(its `performance`); a receiver keeps one copy per (sender, sender's birth) and, "
        "with `exchange.medea.report = latest`, the fitness of the latest hearing. At the "
        f"end of every {nav.get('exchange.medea.lifetime', 400)}-step lifetime (one global "
        "clock) a robot with a non-empty store "
        "selects one stored genome by `exchange.medea.selection`, mutates it (Gaussian, "
        "sigma 0.1 of the half-range) and empties its store; one with an empty store goes "
        "inactive and listens. The fitness is the task measure averaged over the current "
        "genome's life (`performance.measure = phi_life` for navigation, Floreano & "
        "Mondada's Phi; `reward_life` for foraging, items picked up per step). The robot's "
        "own genome does not join the pick (`exchange.medea.include_self = false`).",
        "",
        "Selections: `random` picks uniformly (plain mEDEA); `tournament` (size 2) the "
        "fitter of two drawn with replacement; `rank` with probability proportional to "
        "rank (worst 1, best n; ties at their mean rank); `best` the fittest (ties "
        "uniformly).",
        "",
    ]
    for task, spec in TASKS.items():
        lines += [
            f"## {task.capitalize()}",
            "",
            f"{eff[task]['robots.count']} robots, {eff[task]['run.steps']:,} steps "
            f"({eff[task]['run.steps'] // eff[task].get('exchange.medea.lifetime', 400)} "
            "lifetimes)" + (" (quick mode: smaller and shorter)" if quick else "") + ".",
            "",
            "| selection | seeds | "
            + " | ".join(f"{d} start | end" for d in spec["metrics"].values())
            + " |",
            "|---|---|" + "---|---|" * len(spec["metrics"]),
        ]
        for sel in SELECTIONS:
            row = data[task][sel]
            cells = []
            for m in spec["metrics"]:
                cells += [_fmt(mean_ci(row[m][0])), _fmt(mean_ci(row[m][1]))]
            lines.append(f"| {LABEL[sel]} | {len(row['runs'])} | " + " | ".join(cells) + " |")
        m = spec["score"]
        lines += [""]
        for sel in SELECTIONS[1:]:
            d = paired(data[task][sel][m][1], data[task]["random"][m][1])
            lines.append(f"- end, {LABEL[sel]} - random (paired by seed): {_fmt(d)}")
        lines.append("")
    lines += [f"![score over time per selection](figures/{fig_name})", ""]
    lines += FIDELITY
    if quick:
        lines.insert(2, page_cli.SMOKE)
    return "\n".join(lines)


FIDELITY = [
    "## What follows the paper, and what could not be checked",
    "",
    "Read here: the paper's abstract only (arXiv 1501.01457; its body was not available "
    "to us). It gives the four methods (best, rank-based, binary tournament, random), "
    "the two tasks (multi-robot navigation with obstacle avoidance, collective food "
    "foraging), that a selection operator is added to mEDEA in a task-driven setting, "
    'and the claim: "a small intensity of selection pressure is sufficient to rapidly '
    'obtain good performances", "the higher the selection pressure, the better the '
    'performances obtained, especially for the more challenging food foraging task".',
    "",
    "Taken from public roborobo code of the first author's group (`IncrementController`, "
    "a later project built on the same variant; not the paper's own listing): the fitness "
    "a robot broadcasts with its genome is the running mean of the per-step task score "
    "over its current lifetime (our `phi_life`; for foraging their code counts items, "
    "which on one global clock ranks as our `reward_life`); a repeated hearing overwrites "
    "the stored fitness (our `report = latest`); rank selection sorts the list ascending "
    "and picks position i with probability i / (n (n + 1) / 2) (ours; ties at their mean "
    "rank instead of the sort's arbitrary order); the robot's own genome can be stored "
    "at the end of its life (`gStoreOwn`, our `include_self`, off here).",
    "",
    "Not verified, so chosen here and stated: the robot counts (10 and 20), the lifetime "
    "(400 steps = 40 s, roborobo's mEDEA default), the run lengths, whether the robot's "
    "own genome joins the pick in the 2014 paper, and what a robot with an empty list "
    "does (here: mEDEA's rule, it goes inactive and listens; that code keeps its genome "
    "under best and rank, and draws a new random one under random). Our tasks are this "
    "project's navigation loop (Phi of Floreano & Mondada on Khepera-like robots) and "
    "foraging arena (items regrow elsewhere), not the paper's roborobo arenas.",
    "",
]


def main(argv: list[str] | None = None) -> int:
    ap = page_cli.parser(__doc__ or "", "selection", "selection", "runs/selection")
    a = ap.parse_args(argv)
    seeds = page_cli.settle(ap, a, "selection")
    with page_cli.work_folder(a, "runs/selection") as work:
        if not a.report_only:
            run_all(work, seeds, a.quick)
        data = collect(work)
        fig_name = "selection-quick.png" if a.quick else "selection.png"
        figure(data, a.out.parent / "figures" / fig_name)
        page_cli.write_page(a.out, page(data, seeds, a.quick, fig_name))
    return 0


if __name__ == "__main__":
    sys.exit(main())

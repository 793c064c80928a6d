"""odNEAT on navigation: ``python docs/make_odneat.py`` writes docs/odneat.md.

Checks the claim of Silva, Urbano, Correia & Christensen (Evolutionary Computation 23(3),
2015, "odNEAT: an algorithm for decentralised online evolution of robotic controllers"):
robots running odNEAT evolve controllers for integrated navigation and obstacle avoidance
online (weights and topology), and the networks stay small ("less complex neural
controllers"). Here: ``scenarios/navigation.py`` (10 robots in the looping corridor),
odNEAT (``exchange.protocol = odneat``, ``controller.kind = neat``: every robot starts from
the same perceptron, 8 IR inputs and a bias to 2 wheels, and may grow hidden nodes and
links), beside the two fixed-topology protocols on the same setting and seeds: the
scenario's PGTA and task-driven mEDEA (binary tournament on the lifetime mean of Phi, as
in docs/selection.md). 10 seeds per arm, replicate k of every arm sharing one seed.
Reported: the external free-space speed (fraction of top speed; the scenario's score) in
the first and the last 10 % of the run, means over seeds with 95 % t intervals, odNEAT's
paired rise (end - start), its end minus each other arm's (paired by seed), and odNEAT's
network sizes. Runs go to ``runs/odneat/`` (an interrupted invocation continues where
it stopped); one worker process.

``--quick`` runs two seeds of short, small runs into a temporary folder and writes the
page to ``--out`` (default ``runs/odneat-quick/``; the test suite uses it); ``--seeds``
changes the number of seeds.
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
NOTES = page_cli.NOTES
FIXED = {"robots.count": 10, "run.steps": 20_000}
QUICK = {"robots.count": 4, "run.steps": 600, "exchange.odneat.maturation": 50}
ARMS: dict[str, dict[str, Any]] = {
    "odneat": {"controller.kind": "neat", "exchange.protocol": "odneat"},
    "pgta": {},
    "medea": {
        "exchange.protocol": "medea",
        "exchange.medea.selection": "tournament",
        "exchange.medea.report": "latest",
        "performance.measure": "phi_life",
    },
}
LABEL = {"odneat": "odNEAT", "pgta": "PGTA (scenario default)", "medea": "mEDEA, binary tournament"}
SCORE = "external_speed_free"
SIZES = {"odneat_hidden": "hidden nodes", "odneat_connections": "enabled connections"}
PERCEPTRON = 2 * (8 + 2 + 1)  # the fixed arms' recurrent perceptron: weights per robot


def _done(folder: Path) -> bool:
    try:
        return json.loads((folder / "summary.json").read_text()).get("status") == "completed"
    except (OSError, ValueError):
        return False


def run_all(work: Path, seeds: int, quick: bool) -> None:
    """Every (seed, arm) run, seed by seed; finished runs are skipped. One process."""
    from embodied.runner import RunOptions, run_scenario
    from embodied.scenario import get_scenario

    sc = get_scenario("navigation")
    for seed in range(1, seeds + 1):
        for arm, over in ARMS.items():
            out = work / arm / f"s{seed:02d}"
            if _done(out):
                continue
            size = {**FIXED, **(QUICK if quick else {})}
            if arm != "odneat":
                size = {k: v for k, v in size.items() if not k.startswith("exchange.odneat")}
            cfg = sc.config({**size, **over, "run.seed": seed})
            res = run_scenario(sc, cfg, RunOptions(out=out, force=True, no_rrd=True, quiet=True))
            if res.exit_code:
                raise SystemExit(f"{out} failed: {res.summary.get('error')}")
            if not quick:
                print(f"{out}: {res.summary.get('wall_time_s')} s", flush=True)


def _window(rows: list[dict[str, float]], metric: str, head: bool) -> float:
    """Mean of ``metric`` over the first (``head``) or the last 10 % of the rows (NaN if
    it is undefined throughout, e.g. no robot in free space in a tiny run)."""
    k = max(1, len(rows) // 10)
    vals = np.array([r.get(metric, math.nan) for r in (rows[:k] if head else rows[-k:])])
    vals = vals[vals == vals]
    return float(vals.mean()) if len(vals) else math.nan


def collect(work: Path) -> dict[str, dict[str, Any]]:
    """Per arm: the runs' metrics and, per metric, the (start, end) values of every seed."""
    out: dict[str, dict[str, Any]] = {}
    for arm in ARMS:
        runs = [m for d in sorted((work / arm).glob("s*")) if _done(d) and (m := read_metrics(d))]
        metrics = [SCORE, "mean_performance", *(SIZES if arm == "odneat" else ())]
        out[arm] = {
            "runs": runs,
            **{m: ([_window(r, m, True) for r in runs], [_window(r, m, False) for r in runs])
               for m in metrics},
        }  # fmt: skip
    return out


_fmt = page_cli.fmt
paired = page_cli.paired


def verdict(data: dict[str, dict[str, Any]]) -> tuple[str, str]:
    """(short verdict, reasons): odNEAT's free speed must rise over the run (paired
    interval above 0); the comparison with the other arms is reported, not judged (the
    paper compares with rtNEAT and IM-(mu+1), which this project does not have)."""
    start, end = data["odneat"][SCORE]
    rise = paired(end, start)
    reasons = [f"odNEAT's free speed changes by {_fmt(rise)} (end - start, paired by seed)"]
    for arm in ("pgta", "medea"):
        d = paired(end, data[arm][SCORE][1])
        where = page_cli.side(d)
        reasons.append(
            f"odNEAT end - {LABEL[arm]} end {_fmt(d)}"
            + ("" if where == "no interval" else f" ({where})")
        )
    hid = mean_ci(data["odneat"]["odneat_hidden"][1])
    con = mean_ci(data["odneat"]["odneat_connections"][1])
    reasons.append(
        f"odNEAT networks at the end: {_fmt(hid)} hidden nodes, {_fmt(con)} enabled "
        f"connections (the fixed arms' perceptron: {PERCEPTRON} weights)"
    )
    if math.isnan(rise[0]):
        short = "incomplete runs"
    elif rise[1] > 0:
        short = "reproduced: the free speed rises under odNEAT"
    elif rise[0] > 0:
        short = "partly: the free speed rises on average, but its interval includes 0"
    else:
        short = "not reproduced: the free speed does not rise under odNEAT"
    return short, "; ".join(reasons)


def figure(data: dict[str, dict[str, Any]], path: Path) -> None:
    """Mean and 95 % band over seeds of the free speed per arm, and odNEAT's sizes."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(11, 4))
    for ax, arms, metric, ylabel in (
        (axes[0], ARMS, SCORE, "free-space speed (fraction of top speed)"),
        (axes[1], ("odneat",), "odneat_connections", "odNEAT enabled connections"),
    ):
        for arm in arms:
            runs = data[arm]["runs"]
            if not runs:
                continue
            k = min(len(r) for r in runs)
            t = np.array([row["time_s"] for row in runs[0][:k]])
            vals = np.array([[row.get(metric, math.nan) for row in r[:k]] for r in runs])
            ci = np.array([mean_ci(list(vals[:, j])) for j in range(k)])
            ax.plot(t / 60, ci[:, 0], label=f"{LABEL[arm]} ({len(runs)})")
            ax.fill_between(t / 60, ci[:, 1], ci[:, 2], alpha=0.2)
        ax.set_xlabel("simulated time (min)")
        ax.set_ylabel(ylabel)
        ax.legend(fontsize=8)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def page(data: dict[str, dict[str, Any]], seeds: int, quick: bool, fig_name: str) -> str:
    """The markdown of docs/odneat.md."""
    short, reasons = verdict(data)
    if quick:
        short = page_cli.NO_VERDICT
    size = {**FIXED, **(QUICK if quick else {})}
    n_done = min(len(data[a]["runs"]) for a in ARMS)
    start, end = data["odneat"][SCORE]
    number = (
        f"free speed {_fmt(mean_ci(start))} -> {_fmt(mean_ci(end))}; PGTA end "
        f"{_fmt(mean_ci(data['pgta'][SCORE][1]))}, mEDEA end "
        f"{_fmt(mean_ci(data['medea'][SCORE][1]))}; odNEAT hidden nodes "
        f"{_fmt(mean_ci(data['odneat']['odneat_hidden'][1]))}, enabled connections "
        f"{_fmt(mean_ci(data['odneat']['odneat_connections'][1]))}"
    )
    setting = (
        f"navigation, {size['robots.count']} robots x {size['run.steps']:,} steps, "
        f"odNEAT vs PGTA and task-driven mEDEA on the same seeds, {n_done} seeds"
    )
    lines = [
        "# odNEAT: online, decentralised NEAT",
        "",
        f"Generated by `python docs/make_odneat.py`{' --quick' if quick else ''} "
        f"({seeds} seeds requested per arm). Values are means over seeds with 95 % t "
        'intervals in brackets; "start" is the mean over the first 10 % of a run, "end" '
        "over the last 10 %.",
        "",
        "Reproduction-table row (for docs/results.md):",
        "",
        "| claim (source) | our setting | our number | verdict |",
        "|---|---|---|---|",
        "| odNEAT evolves controllers for navigation with obstacle avoidance online, "
        "weights and topology, with small networks (Silva, Urbano, Correia & Christensen, "
        f"Evolutionary Computation 2015) | {setting} | {number} | {short} |",
        "",
        f"**Verdict: {short.split(':')[0]}.** {reasons}.",
        "",
        "## Setting",
        "",
        "`embodied run navigation --set exchange.protocol=odneat --set "
        "controller.kind=neat`: the scenario's corridor, robots, sensors and Phi "
        "(Floreano & Mondada) unchanged; odNEAT's virtual energy changes by "
        "`2 (Phi - 0.5)` per step (the roborobo port's rule), a genome whose energy reaches "
        "0 is replaced once it has run its maturation period (200 steps); internal "
        "populations of 5 genomes, tabu lists of 8 (`embodied/exchange/odneat.py` gives "
        "every rule and its source). The fixed arms run the scenario's recurrent "
        f"perceptron ({PERCEPTRON} weights)."
        + (" Quick mode: smaller and shorter runs." if quick else ""),
        "",
        "| arm | seeds | free speed start | end | mean performance start | end |",
        "|---|---|---|---|---|---|",
    ]
    for arm in ARMS:
        row = data[arm]
        cells = [_fmt(mean_ci(v)) for m in (SCORE, "mean_performance") for v in row[m]]
        lines.append(f"| {LABEL[arm]} | {len(row['runs'])} | " + " | ".join(cells) + " |")
    lines += [
        "",
        "`mean_performance` is each arm's own robot-local estimate (PGTA and odNEAT: the "
        "scenario's virtual energy from Phi; mEDEA: the lifetime mean of Phi), so compare "
        "the arms on the external free speed.",
        "",
        "| odNEAT network size | start | end |",
        "|---|---|---|",
    ]
    for m, label in SIZES.items():
        s, e = data["odneat"][m]
        lines.append(f"| {label} (mean per robot) | {_fmt(mean_ci(s))} | {_fmt(mean_ci(e))} |")
    caption = "free speed per arm, and the enabled connections of odNEAT's networks"
    lines += ["", f"![{caption}](figures/{fig_name})", ""]
    lines += FIDELITY
    if quick:
        lines.insert(2, page_cli.SMOKE)
    return "\n".join(lines)


FIDELITY = [
    "## What follows the paper, and what could not be checked",
    "",
    "Read here: the paper's abstract (its body was not available to us) and the public "
    "roborobo port of odNEAT (`odNeatController.cpp`, I. Fernandez Perez), from which the "
    "energy rule, the fitness (running mean of the energy), the broadcast probability "
    "(the active species' share of the species' fitness), the reception rules (tabu "
    "list, population replacement), the maturation test and the parent selection "
    "(species roulette, binary tournament within the species) are taken; NEAT's "
    "operators and compatibility distance come from Stanley & Miikkulainen (2002).",
    "",
    "Chosen here and stated: the parameter values that the port reads from a file we did "
    "not have (population 5, tabu list 8 with timeout 10 and threshold 1.0, compatibility "
    "threshold 1.0, maturation 200 steps, energy 100), the innovation stamp (step, robot, "
    "gene: odNEAT's decentralised time stamps in simulated time), one activation pass per "
    "step in dependency order, tanh units, and the task: this project's corridor with "
    "Khepera-like robots, not the paper's e-puck arenas. The paper compares odNEAT with "
    "rtNEAT and IM-(mu+1); this page compares it with the protocols this project has.",
    "",
]


def main(argv: list[str] | None = None) -> int:
    ap = page_cli.parser(__doc__ or "", "odneat", "arm", "runs/odneat")
    a = ap.parse_args(argv)
    seeds = page_cli.settle(ap, a, "odneat")
    with page_cli.work_folder(a, "runs/odneat") as work:
        if not a.report_only:
            run_all(work, seeds, a.quick)
        data = collect(work)
        fig_name = "odneat-quick.png" if a.quick else "odneat.png"
        figure(data, a.out.parent / "figures" / fig_name)
        page_cli.write_page(a.out, page(data, seeds, a.quick, fig_name))
    return 0


if __name__ == "__main__":
    sys.exit(main())

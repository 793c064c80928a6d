"""A central GA on the box lanes, as a control: ``python docs/make_box_central.py``
writes docs/box-central.md.

Every box-pushing row of docs/results.md is "not reproduced", even when each robot is
paid the papers' own measure (``task.fitness = local_external``, results.md's
``box_external``). That leaves two explanations: PGTA's selection (local, noisy,
asynchronous) does not find pushing, or these robots (their sensors, their perceptron,
their bodies against a 0.1-m box) cannot be made to push toward the lit lamp by any
search of that size. This script tells them apart with the search the papers used:
a central generational GA, not embodied evolution, on the same world.

The world is the 24-lane condition of ``box_external`` (one robot and one box per lane,
two lamps lit in turn for 30 s each, boxes that reappear in the middle), with no gene
exchange; this script does the selection. The 24 robots are the population. A
generation is 600 steps (60 s: each lamp lit once); a robot's fitness is the distance
its own box moved toward the lamp lit at the time during the generation (the papers'
local external fitness, summed). The :data:`ELITE` best keep their genomes (and are
measured again in the next generation); each of the others gets a copy of one of them,
picked uniformly, with every gene mutated as PGTA mutates (Gaussian, sd
``mutation.sigma`` of the half range, clipped). 120,000 steps are 200 generations,
4,800 evaluations: the robot time of the PGTA condition, and the order of a small GA's
budget (Sprinkhuizen-Kuyper et al. evaluated 30 genomes for 100 generations). Three modes
(:data:`MODES`): ``continuing`` keeps one world, so robots and boxes stay where they
are between generations as in PGTA's runs (only the selection differs); ``trials``
builds a fresh world each generation, so every genome starts its trial behind its box,
as in the papers' trials; ``trials-f`` is ``trials`` with Sprinkhuizen-Kuyper et al.'s
global fitness f (the box's travel toward the lit lamp minus half the robot's distance
to its box at the end), which also pays a robot for ending near its box. The third
mode was added after the ``continuing`` runs had found nothing, before the ``trials``
runs had ended; its rule is the same.

Measured, over ``--seeds`` seeds (``run.seed`` 1..N; the GA's draws from its own
generator of that seed):

- the population's box travel toward the lit lamp in m per robot-minute, per
  generation, and its mean over the last 10 % of the run (what results.md reports for
  PGTA: 0.006 [-0.003, 0.014] there, no exchange 0.000 [-0.001, 0.001]);
- frozen, in a fresh world of the same layout for :data:`FROZEN` steps: the final
  elites (tiled over the lanes), the fresh world's random genomes, and the light-only
  Braitenberg vehicle.

The same three frozen evaluations again in a world that starts over every 60 s
(``task.episode = 60``, a generation's trial each minute) were added after the runs had
ended; ``--report-only`` does not compute them, a run without ``--report-only`` adds
them to the files that lack them, from their stored genomes.

The rule, stated before the runs, for each mode: the GA **finds pushing** when, over the seeds, the
95 % interval of its last-10 % box travel is above 0 and the frozen elites' interval is
above the random genomes' (intervals apart); it **finds a pusher as good as the
vehicle** when the frozen elites' interval is also not below the light-only vehicle's.

``--quick`` runs two seeds of 3,000 steps (frozen for 600) into a temporary folder
(the test suite's smoke run); a run is a JSON file ``<mode>/s<seed>.json`` in ``--work``
(default runs/box-central), and an interrupted invocation continues where it stopped.
Two worker processes.
"""

from __future__ import annotations

import json
import math
import multiprocessing
import sys
from pathlib import Path
from typing import Any

import numpy as np

from embodied.sweep import mean_ci

sys.path.insert(0, str(Path(__file__).resolve().parent))
import page_cli

GENERATION = 600  # steps: each lamp lit once (task.switch = 30 s at dt = 0.1 s)
EPISODE = 60.0  # s: a generation, as task.episode
FRESH = 10_000  # run.seed offset of the frozen evaluations' fresh worlds
ELITE = 6
FROZEN = 12_000  # steps of each frozen evaluation
STEPS = 120_000
QUICK_STEPS = 3_000
QUICK_FROZEN = 600
WORLD = {
    "task.lamps": "alternate",
    "task.boxes": 1,
    "task.respawn": True,
    "task.width": 0.3,
    "task.lanes": 24,
    "robots.count": 24,
    "task.switch": 30.0,
    "task.fitness": "local_external",
    "exchange.line_of_sight": False,
    "exchange.range": 2.0,
    "exchange.protocol": "none",
}
MODES = {
    "continuing": "one world throughout, as PGTA's runs; robots and boxes stay where they "
    "are between generations",
    "trials": "each generation a fresh world (a new placement from the seed and the "
    "generation): every genome starts its trial between the near wall and its box, "
    "the far lamp lit, as in the papers' trials",
    "trials-f": "as trials, the fitness Sprinkhuizen-Kuyper et al.'s f: the box's travel "
    "toward the lit lamp minus half the robot's distance to its box at the trial's end "
    "(added after the continuing mode had found nothing, before the trials had ended)",
}
TITLE = {
    "continuing": "one world throughout",
    "trials": "a fresh placement each generation",
    "trials-f": "fresh placements, fitness f",
}
VEHICLE = {"controller.kind": "braitenberg", "controller.inputs": ["light"]}


def _lane_travel(world: Any) -> np.ndarray:
    """(lanes,) metres each lane's boxes have moved toward the lit lamp so far."""
    from scenarios.box_pushing import _lamps

    lp = _lamps(world)
    return lp.toward.reshape(lp.lanes, -1).sum(axis=1)


def _lane_gap(world: Any) -> np.ndarray:
    """(lanes,) each robot's centre distance to its lane's nearest box."""
    from scenarios.box_pushing import _lamps

    lp = _lamps(world)
    return lp._distances(world).reshape(lp.lanes, -1).min(axis=1)


def _per_robot_min(metres: float, world: Any, steps: int) -> float:
    return metres / (world.n * steps * world.dt / 60.0)


def _trial_seed(seed: int, generation: int) -> int:
    return int(np.random.SeedSequence([seed, generation]).generate_state(1)[0])


def select(
    genomes: np.ndarray,
    fit: np.ndarray,
    rng: np.random.Generator,
    sd: np.ndarray,
    lo: np.ndarray,
    hi: np.ndarray,
) -> np.ndarray:
    """The next generation: the :data:`ELITE` fittest rows unchanged (ties to the lower
    index), every other row a copy of one of them picked uniformly, each gene plus a
    Gaussian of sd ``sd``, clipped to [lo, hi]."""
    order = np.argsort(-fit, kind="stable")
    elite, rest = order[:ELITE], order[ELITE:]
    out = genomes.copy()
    parents = genomes[rng.choice(elite, size=len(rest))]
    out[rest] = np.clip(parents + sd * rng.standard_normal(parents.shape), lo, hi)
    return out


def evolve(seed: int, steps: int, frozen: int, mode: str) -> dict[str, Any]:
    """One GA run of ``steps`` steps in ``mode`` (:data:`MODES`) and its frozen
    evaluations of ``frozen`` steps (see the module docstring)."""
    from embodied.scenario import get_scenario

    sc = get_scenario("box_pushing")
    cfg = sc.config({**WORLD, "run.seed": seed})
    w = sc.world(cfg)
    rng = np.random.default_rng([seed, 2000])
    lo, hi = w.genome_kind.lower, w.genome_kind.upper
    sd = cfg.mutation.sigma * 0.5 * (hi - lo)
    genomes = w.genome.copy()
    pop_travel, elite_travel = [], []
    for g in range(steps // GENERATION):
        if mode != "continuing":
            w = sc.world(cfg.replace(**{"run.seed": _trial_seed(seed, g)}))
        w.set_genomes(genomes)
        before = _lane_travel(w)
        for _ in range(GENERATION):
            w.step()
        travel = _lane_travel(w) - before
        fit = travel - 0.5 * _lane_gap(w) if mode == "trials-f" else travel
        elite = np.argsort(-fit, kind="stable")[:ELITE]
        pop_travel.append(_per_robot_min(float(travel.sum()), w, GENERATION))
        elite_travel.append(float(travel[elite].mean()) / (GENERATION * w.dt / 60.0))
        final = genomes[elite].copy()
        genomes = select(genomes, fit, rng, sd, lo, hi)
    return {
        "seed": seed,
        "mode": mode,
        "steps": steps,
        "frozen_steps": frozen,
        "dt": w.dt,
        "population": pop_travel,
        "elites": elite_travel,
        **_evaluations("frozen", seed, final, frozen, {}),
        "genomes": final.tolist(),
        **_evaluations("episodic", seed, final, frozen, {"task.episode": EPISODE}),
    }


def _evaluations(
    prefix: str, seed: int, genomes: np.ndarray, steps: int, extra: dict[str, Any]
) -> dict[str, float]:
    """The final elites, the fresh world's random genomes and the light-only vehicle,
    each frozen for ``steps`` steps in a fresh world (seed + :data:`FRESH`) of the layout
    with the ``extra`` keys (``{"task.episode": EPISODE}`` for the episodic ones)."""
    from embodied.scenario import get_scenario

    sc = get_scenario("box_pushing")
    cfg = {**WORLD, "run.seed": seed + FRESH, **extra}
    return {
        f"{prefix}_elites": _frozen(sc.config(cfg), genomes, steps),
        f"{prefix}_random": _frozen(sc.config(cfg), None, steps),
        f"{prefix}_vehicle": _frozen(sc.config({**cfg, **VEHICLE}), None, steps),
    }


def _complete(path: Path) -> None:
    """Add the episodic evaluations (added after the first runs) to a run's file that
    lacks them, from its stored genomes."""
    run = json.loads(path.read_text())
    if "episodic_elites" not in run:
        genomes, steps = np.array(run["genomes"]), run["frozen_steps"]
        run.update(_evaluations("episodic", run["seed"], genomes, steps, {"task.episode": EPISODE}))
        path.write_text(json.dumps(run))


def _frozen(cfg: Any, genomes: np.ndarray | None, steps: int) -> float:
    """Box travel toward the lit lamp (m per robot-minute) over ``steps`` steps of a fresh
    world, with ``genomes`` tiled over its robots (None: its own)."""
    from embodied.scenario import get_scenario

    w = get_scenario("box_pushing").world(cfg)
    if genomes is not None:
        w.set_genomes(genomes[np.arange(w.n) % len(genomes)])
    w.run(steps)
    return _per_robot_min(float(_lane_travel(w).sum()), w, steps)


def _job(args: tuple[int, int, int, str, str]) -> str:
    seed, steps, frozen, mode, path = args
    Path(path).write_text(json.dumps(evolve(seed, steps, frozen, mode)))
    return path


def run_all(work: Path, seeds: int, steps: int, frozen: int) -> None:
    """The missing (mode, seed) runs, two at a time."""
    todo = []
    for mode in MODES:
        (work / mode).mkdir(parents=True, exist_ok=True)
        for s in range(1, seeds + 1):
            path = work / mode / f"s{s:02d}.json"
            if not path.exists():
                todo.append((s, steps, frozen, mode, str(path)))
    old = [p for m in MODES for p in sorted((work / m).glob("s*.json"))]
    with multiprocessing.get_context("spawn").Pool(2) as pool:
        for path in pool.imap_unordered(_job, todo):
            print(f"wrote {path}", flush=True)
        for _ in pool.imap_unordered(_complete, old):
            pass


def collect(work: Path) -> dict[str, list[dict[str, Any]]]:
    return {
        m: [json.loads(p.read_text()) for p in sorted((work / m).glob("s*.json"))] for m in MODES
    }


def _end(values: list[float]) -> float:
    k = max(1, len(values) // 10)
    return float(np.mean(values[-k:]))


_fmt = page_cli.fmt


ROWS = {
    "start": "population, first generation",
    "end": "population, end",
    "elites_end": f"the {ELITE} best of each generation, end",
    "frozen_elites": "final elites, frozen in a fresh world",
    "frozen_random": "random genomes, frozen",
    "frozen_vehicle": "light-only vehicle",
    "episodic_elites": "final elites, frozen in a world of 60-s episodes",
    "episodic_random": "random genomes, frozen, in 60-s episodes",
    "episodic_vehicle": "light-only vehicle, in 60-s episodes",
}


def summary(runs: list[dict[str, Any]]) -> dict[str, tuple[float, float, float]]:
    return {
        "start": mean_ci([r["population"][0] for r in runs]),
        "end": mean_ci([_end(r["population"]) for r in runs]),
        "elites_end": mean_ci([_end(r["elites"]) for r in runs]),
        "frozen_elites": mean_ci([r["frozen_elites"] for r in runs]),
        "frozen_random": mean_ci([r["frozen_random"] for r in runs]),
        "frozen_vehicle": mean_ci([r["frozen_vehicle"] for r in runs]),
        **{k: mean_ci([r.get(k, math.nan) for r in runs]) for k in EPISODIC},
    }


EPISODIC = ("episodic_elites", "episodic_random", "episodic_vehicle")


def verdict(s: dict[str, tuple[float, float, float]]) -> str:
    """The module docstring's rule, from the intervals."""
    if math.isnan(s["end"][0]):
        return "not run"
    found = s["end"][1] > 0 and s["frozen_elites"][1] > s["frozen_random"][2]
    if not found:
        return "the GA does not find pushing"
    where = " (frozen, in a world that runs on)"
    if s["frozen_elites"][2] >= s["frozen_vehicle"][1]:
        return "the GA finds pushing, as good as the light-only vehicle's or better" + where
    return "the GA finds pushing, but less than the light-only vehicle's" + where


def figure(data: dict[str, list[dict[str, Any]]], path: Path) -> None:
    """Population and elite box travel per generation, per mode: mean and 95 % band."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(MODES), figsize=(5 * len(MODES), 4), sharey=True)
    for ax, (mode, runs) in zip(axes, data.items(), strict=True):
        ax.axhline(0.0, color="grey", lw=0.8)
        ax.set_title(f"{mode}: {TITLE[mode]}", fontsize=10)
        ax.set_xlabel("simulated time (min)")
        if not runs:
            continue
        k = min(len(r["population"]) for r in runs)
        minutes = np.arange(1, k + 1) * GENERATION * runs[0]["dt"] / 60.0
        for key, label in (("population", "all 24 robots"), ("elites", f"the {ELITE} best")):
            ci = np.array([mean_ci([r[key][j] for r in runs]) for j in range(k)])
            ax.plot(minutes, ci[:, 0], label=f"{label} ({len(runs)} seeds)")
            ax.fill_between(minutes, ci[:, 1], ci[:, 2], alpha=0.2)
        ax.legend(fontsize=8)
    axes[0].set_ylabel("box travel toward the lit lamp\n(m per robot-minute, per generation)")
    fig.suptitle("central GA on the 24 box lanes (a control, not embodied evolution)")
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def page(data: dict[str, list[dict[str, Any]]], fig_name: str) -> str:
    s = {m: summary(runs) for m, runs in data.items()}
    some = next(runs for runs in data.values() if runs)
    steps, frozen = some[0]["steps"], some[0]["frozen_steps"]
    head = " | ".join(f"{m} ({len(data[m])} seeds)" for m in MODES)
    rule = "|---" * (len(MODES) + 1) + "|"
    table = "\n".join(
        f"| {label} | " + " | ".join(_fmt(s[m][key]) for m in MODES) + " |"
        for key, label in ROWS.items()
    )
    verdicts = "\n".join(f"- **{m}: {verdict(s[m])}.**" for m in MODES)
    seeds = "\n\n".join(
        f"{m}:\n\n| seed | first generation | end | best {ELITE}, end | frozen elites | "
        "frozen random | vehicle | elites, episodes |\n|---|---|---|---|---|---|---|---|\n"
        + "\n".join(
            f"| {r['seed']} | {r['population'][0]:.3f} | {_end(r['population']):.3f} | "
            f"{_end(r['elites']):.3f} | {r['frozen_elites']:.3f} | "
            f"{r['frozen_random']:.3f} | {r['frozen_vehicle']:.3f} | "
            f"{r.get('episodic_elites', math.nan):.3f} |"
            for r in data[m]
        )
        for m in MODES
    )
    modes = "\n".join(f"- **{m}**: {text}." for m, text in MODES.items())
    return f"""# A central GA on the box lanes (a control)

Written by `python docs/make_box_central.py`; the method and the rule, stated before
the runs, are in that script's docstring. This is not embodied evolution: one
selection over all robots, in generations. It asks whether these robots can be made
to push boxes toward the lit lamp at all, by the search the papers used, in the
layout where results.md's `box_external` row (PGTA paid the same measure) failed.

{steps:,} steps a run ({steps // GENERATION} generations of {GENERATION} steps, 24
robots, the {ELITE} best kept), in {len(MODES)} modes:

{modes}

Box travel toward the lit lamp, m per robot-minute; "end" is the mean over the last
10 % of the generations; frozen evaluations run {frozen:,} steps.

| | {head} |
{rule}
{table}

For comparison (docs/results.md, `box_external`, the same layout, 10 seeds): PGTA paid
this measure 0.006 [-0.003, 0.014], no exchange 0.000 [-0.001, 0.001]. The frozen rows
here are this script's own evaluations (fresh worlds of seed + 10,000, the six final
elites tiled over the 24 lanes); results.md's vehicle numbers are its runs' last tenth.

{verdicts}

![{fig_name}](figures/{fig_name})

{seeds}
"""


def main(argv: list[str] | None = None) -> int:
    ap = page_cli.parser(__doc__ or "", "box-central", "run", "runs/box-central")
    a = ap.parse_args(argv)
    seeds = page_cli.settle(ap, a, "box-central")
    with page_cli.work_folder(a, "runs/box-central") as work:
        if not a.report_only:
            run_all(work, seeds, *((QUICK_STEPS, QUICK_FROZEN) if a.quick else (STEPS, FROZEN)))
        runs = collect(work)
        if not runs:
            ap.error(f"no runs in {work}")
        fig_name = "box-central-quick.png" if a.quick else "box-central.png"
        figure(runs, a.out.parent / "figures" / fig_name)
        page_cli.write_page(a.out, page(runs, fig_name))
    return 0


if __name__ == "__main__":
    sys.exit(main())

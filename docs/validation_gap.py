"""Where does the phototaxis validation gap come from? ``python docs/validation_gap.py``.

Evolves phototaxis populations (the scenario's defaults, one run per seed), then evaluates
each final population frozen (no exchange) in fresh worlds under the evolution conditions
(same robot count, arena and noise) and under changed ones, and prints, per condition,
the near fraction averaged over the whole trial (what ``embodied validate`` reports) and
over the trial's last 10 % (what the end of an evolution run reports), next to the
evolution run's own end value. Run folders go to ``--work``.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

from embodied.runner import RunOptions, run_scenario
from embodied.scenario import get_scenario
from embodied.sweep import mean_ci, read_metrics
from embodied.validate import load_run

CONDITIONS = {
    "evolution conditions": {},
    "no noise": {"noise": 0.0},
    "noise x2": {"noise": 2.0},
    "5 robots": {"set": {"robots.count": 5}},
    "alone": {"set": {"robots.count": 1}},
}


def trial(folder: Path, cond: dict, steps: int, seed: int) -> np.ndarray:
    """Near fraction at every recording interval of one frozen trial."""
    from embodied.validate import _condition_cfg

    run = load_run(folder)
    cfg = _condition_cfg(run.cfg, cond).replace(**{"run.seed": seed, "run.steps": steps})
    sc = run.scenario
    world = sc.world(cfg)
    g = run.genomes
    world.set_genomes(g[np.arange(world.n) % len(g)])
    ev = sc.evaluator(cfg)
    out = []
    for t in range(steps):
        world.step()
        ev.step(world)
        if (t + 1) % cfg.record.every == 0:
            out.append(ev.row(world)["external_near_fraction"])
    return np.array(out)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--seeds", type=int, default=5)
    p.add_argument("--steps", type=int, default=3000, help="validation trial length")
    p.add_argument("--trials", type=int, default=2)
    p.add_argument("--work", type=Path, default=Path("sweeps/validation-gap"))
    a = p.parse_args(argv)
    sc = get_scenario("phototaxis")
    rows: dict[str, dict[str, list[float]]] = {}
    ends = []
    for s in range(1, a.seeds + 1):
        folder = a.work / f"s{s}"
        if not (folder / "summary.json").exists():
            cfg = sc.config({"run.seed": s})
            run_scenario(sc, cfg, RunOptions(out=folder, force=True, no_rrd=True, quiet=True))
        m = read_metrics(folder)
        tail = m[-max(1, len(m) // 10) :]
        ends.append(float(np.mean([r["external_near_fraction"] for r in tail])))
        for name, cond in CONDITIONS.items():
            r = rows.setdefault(name, {"whole": [], "last": []})
            for t in range(a.trials):
                x = trial(folder, cond, a.steps, 1000 + t)
                r["whole"].append(float(x.mean()))
                r["last"].append(float(x[-max(1, len(x) // 10) :].mean()))
    fmt = "{:.3f} [{:.3f}, {:.3f}]".format
    print(f"evolution runs, end (last 10 %): {fmt(*mean_ci(ends))}  ({a.seeds} seeds)")
    print(f"| condition | whole {a.steps}-step trial | last 10 % of the trial |")
    print("|---|---|---|")
    for name, r in rows.items():
        print(f"| {name} | {fmt(*mean_ci(r['whole']))} | {fmt(*mean_ci(r['last']))} |")
    (a.work / "gap.json").write_text(json.dumps({"ends": ends, "rows": rows}))
    return 0


if __name__ == "__main__":
    sys.exit(main())

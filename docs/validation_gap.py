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
import pickle
import sys
from pathlib import Path

import numpy as np

from embodied.checkpoint import load_checkpoint
from embodied.exchange.none import NoExchange
from embodied.runner import RunOptions, run_scenario
from embodied.scenario import get_scenario
from embodied.sweep import mean_ci, read_metrics
from embodied.validate import load_run

CONDITIONS = {
    "end state of the run, continued without exchange": {"start": "end state"},
    "fresh world, robots at the run's end poses": {"start": "end poses"},
    "fresh world (embodied validate)": {},
    "no noise": {"noise": 0.0},
    "noise x2": {"noise": 2.0},
    "5 robots": {"set": {"robots.count": 5}},
    "alone": {"set": {"robots.count": 1}},
}


def _end_state(folder: Path) -> dict:
    """The world state at the end of an evolution run (its last sync point)."""
    header, payload = load_checkpoint(folder)
    if payload["sync_step"] != header["step"]:
        raise SystemExit(f"{folder}: the last sync point is not the end of the run")
    return pickle.loads(payload["sync_state"])


def trial(folder: Path, cond: dict, steps: int, seed: int) -> np.ndarray:
    """Near fraction at every recording interval of one frozen trial.

    ``cond["start"]``: ``fresh`` (a new world, as ``embodied validate``), ``end poses``
    (a new world whose robots start where the evolution run left them) or ``end state``
    (the evolution run's own final world, continued without exchange).
    """
    from embodied.validate import _condition_cfg

    run = load_run(folder)
    cfg = _condition_cfg(run.cfg, cond).replace(**{"run.seed": seed, "run.steps": steps})
    sc = run.scenario
    start = cond.get("start", "fresh")
    if start == "fresh":
        world = sc.world(cfg)
    else:
        end = _end_state(folder)
        arrays = end["arrays"]
        if start == "end poses":
            world = sc.world(cfg, pos=arrays["pos"], heading=arrays["heading"])
        else:
            world = sc.world(run.cfg)
            world.load_state_dict(end)
            world.protocol = NoExchange(world)
    if start != "end state":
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
    p.add_argument("--work", type=Path, default=Path("sweeps/results/validation-gap"))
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

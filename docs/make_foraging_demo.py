"""The foraging demonstration in the scenario's docstring: ``python docs/make_foraging_demo.py``.

Runs the ``foraging`` scenario at its defaults (20 robots, 30,000 steps = 50 minutes) for
seeds 1-3 with PGTA, without gene exchange (the random initial controllers, unchanged)
and with the Braitenberg baseline, and prints a Markdown table of the items collected per
robot per minute in the first and the last 5 minutes (mean and range over the seeds).
Runs go to ``runs/foraging-demo/`` (about 20 s each on one core).
"""

from __future__ import annotations

import argparse
import csv
import sys
from pathlib import Path

from embodied.runner import RunOptions, run_scenario
from embodied.scenario import BRAITENBERG, get_scenario

ARMS = {
    "PGTA": {},
    "no exchange": {"exchange.protocol": "none"},
    "Braitenberg baseline": dict(BRAITENBERG),
}
SEEDS = (1, 2, 3)
KEY = "external_items_per_robot_min"


def windows(metrics: Path, minutes: float = 5.0) -> tuple[float, float]:
    """Mean of ``KEY`` over the rows of the first and of the last ``minutes``."""
    rows = list(csv.DictReader(metrics.open()))
    end = float(rows[-1]["time_s"])
    first = [float(r[KEY]) for r in rows if float(r["time_s"]) <= 60 * minutes]
    last = [float(r[KEY]) for r in rows if float(r["time_s"]) > end - 60 * minutes]
    return sum(first) / len(first), sum(last) / len(last)


def main(root: Path = Path("runs/foraging-demo")) -> str:
    sc = get_scenario("foraging")
    lines = ["| controllers | first 5 min | last 5 min |", "|---|---|---|"]
    for arm, keys in ARMS.items():
        got = []
        for seed in SEEDS:
            cfg = sc.config({**keys, "run.seed": seed})
            out = root / f"{arm.split()[0].lower()}-s{seed}"
            res = run_scenario(sc, cfg, RunOptions(out=out, force=True, no_rrd=True, quiet=True))
            if res.exit_code:
                raise SystemExit(f"{arm} seed {seed} failed: {res.summary.get('error')}")
            got.append(windows(out / "metrics.csv"))
        cells = []
        for k in (0, 1):
            v = [g[k] for g in got]
            cells.append(f"{sum(v) / len(v):.2f} ({min(v):.2f}-{max(v):.2f})")
        lines.append(f"| {arm} | {cells[0]} | {cells[1]} |")
    return "\n".join(lines)


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument(
        "--work",
        type=Path,
        default=Path("runs/foraging-demo"),
        help="folder of the runs (default runs/foraging-demo)",
    )
    sys.stdout.write(main(ap.parse_args().work) + "\n")

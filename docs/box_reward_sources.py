"""What a box-pushing population is paid for: ``python docs/box_reward_sources.py RUN...``.

The robot-sensible rewards of scenarios/box_pushing.py read "a box in front" from the
front IR sensors, which see a box, a wall and another robot alike. This script takes
each run folder's final genomes, freezes them (no exchange) in a fresh world of the
run's configuration, and splits the reward the robots earn over ``--steps`` steps by
what is nearest in front of the earning robot when it earns it (true positions, which
the robots do not see): a box, another robot, or neither (a wall, or nothing: the
light-drive reward pays driving in free space). Something is "in front" when its
surface is within ``REACH`` of the robot's front, within 45 degrees of its heading.
With ``task.fitness = local_external`` or ``global_external`` (the arena's measures,
0.5 for a box at rest) the split, and the mean, count the reward above 0.5: what the
box's travel toward the lit lamp (and, for ``global_external``, closing in on the box)
pays.

    python docs/box_reward_sources.py sweeps/box-env/<cell>/runs/*     # one row a run
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

REACH = 0.05  # m beyond the robot's front: about the IR sensors' range
CONE = np.cos(np.pi / 4)


def _ahead(pos: np.ndarray, head: np.ndarray, other: np.ndarray, size: float, r: float):
    """(N,) gap from each robot's front to the nearest of ``other`` lying within 45
    degrees of its heading (inf if none); ``size`` is the others' half width."""
    if not len(other):
        return np.full(len(pos), np.inf)
    d = other[None, :, :] - pos[:, None, :]
    dist = np.linalg.norm(d, axis=2)
    cos = np.einsum("ijk,ik->ij", d, head) / np.maximum(dist, 1e-12)
    gap = np.where((cos >= CONE) & (dist > 1e-9), dist - r - size, np.inf)
    return gap.min(axis=1)


def sources(folder: Path, steps: int) -> dict[str, float]:
    """The shares of the reward earned with a box, a robot or neither in front, and the
    mean reward per robot-step.

    Raises:
        ConfigError: on RUN_DIR when the folder is not a box-pushing run.
    """
    from embodied.config import ConfigError
    from embodied.validate import load_run

    run = load_run(folder)
    if run.scenario.name != "box_pushing":
        raise ConfigError(
            "RUN_DIR", str(folder), f"a box_pushing run (this is {run.scenario.name})"
        )
    cfg = run.cfg.replace(**{"exchange.protocol": "none"})
    w = run.scenario.world(cfg)
    w.set_genomes(run.genomes[np.arange(w.n) % len(run.genomes)])
    r, half = cfg.robot.radius, cfg.task.box_size / 2
    rest = 0.5 if cfg.task.fitness.endswith("_external") else 0.0
    earned = {"box": 0.0, "robot": 0.0, "neither": 0.0}
    for _ in range(steps):
        w.step()
        head = np.stack([np.cos(w.heading), np.sin(w.heading)], axis=1)
        box = _ahead(w.pos, head, w.obj_pos, half, r)
        rob = _ahead(w.pos, head, w.pos, r, r)
        which = np.where((box <= REACH) & (box <= rob), 0, np.where(rob <= REACH, 1, 2))
        for k, name in enumerate(earned):
            earned[name] += float(np.maximum(w.reward[which == k] - rest, 0.0).sum())
    total = sum(earned.values())
    out = {k: v / total if total > 0 else float("nan") for k, v in earned.items()}
    out["reward"] = total / steps / w.n
    return out


def _label(folder: Path) -> str:
    """A run's name in the table: a sweep's runs as <sweep>/<run>, others as given."""
    folder = folder.resolve()
    if folder.parent.name == "runs" and (folder.parent.parent / "sweep.json").exists():
        return f"{folder.parent.parent.name}/{folder.name}"
    return folder.name


def main(argv: list[str] | None = None) -> int:
    from embodied.config import ConfigError

    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("runs", nargs="+", type=Path, help="box_pushing run folders")
    p.add_argument(
        "--steps",
        type=int,
        default=3000,
        help="steps of the frozen trial (default 3000: 300 s at the default 0.1-s step)",
    )
    a = p.parse_args(argv)
    if a.steps < 1:
        print(f"error: --steps = {a.steps}: an integer >= 1", file=sys.stderr)
        return 2
    rows = []
    for folder in a.runs:  # every folder is read before the table starts
        try:
            rows.append((_label(folder), sources(folder, a.steps)))
        except ConfigError as e:
            print(f"error: {e}", file=sys.stderr)
            return 2
    print(
        "| run | mean reward per robot-step (above 0.5 for the arena's measures) | box in "
        "front | robot in front | neither |"
    )
    print("|---|---|---|---|---|")
    for label, s in rows:
        print(
            f"| {label} | {s['reward']:.4f} | {s['box']:.2f} | {s['robot']:.2f} | "
            f"{s['neither']:.2f} |"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""What the environment and energy sweeps of docs/ share: each cell of settings is one
``embodied sweep`` of a scenario into its own folder, and a cell is judged on the mean
of a metric over a tenth of each run.

Used by docs/energy_sweep.py, docs/survival_sweep.py and docs/box_sweep.py (each run as
a script, so this folder is on their import path).
"""

from __future__ import annotations

import contextlib
import json
import math
from collections.abc import Iterator, Mapping
from pathlib import Path
from typing import Any


def slug(label: str) -> str:
    """A cell's label as a folder name."""
    return "".join(c if c.isalnum() else "-" for c in label.lower()).strip("-")


def run_cells(
    scenario: str,
    cells: Mapping[str, dict[str, Any]],
    work: Path,
    seeds: int,
    workers: int,
    steps: int | None,
    quiet: bool,
    pinned: Mapping[str, Any] | None = None,
) -> Iterator[Path]:
    """Sweep every cell (``pinned`` keys, then the cell's, then ``steps`` if given) into
    ``work / slug(label)``, yielding each folder once its runs are done; stop on a failed
    run."""
    from embodied.sweep import make_plan, run_sweep

    for label, over in cells.items():
        fixed = {**(pinned or {}), **over, **({"run.steps": steps} if steps else {})}
        plan = make_plan(scenario, {}, seeds, sweep_seed=0, fixed=fixed)
        out = work / slug(label)
        if not quiet:
            print(f"{scenario} / {label}: {out}", flush=True)
        s = run_sweep(plan, out, workers=workers, quiet=True)
        if s["failed"]:
            raise SystemExit(f"{scenario} / {label}: {s['failed']} runs failed; see {out}")
        yield out


def tenth_mean(rows: list[dict[str, float]], metric: str, last: bool = True) -> float:
    """Mean of ``metric`` over the last (or first) tenth of a run's metrics rows."""
    import numpy as np

    k = max(1, len(rows) // 10)
    part = rows[-k:] if last else rows[:k]
    return float(np.nanmean([r.get(metric, math.nan) for r in part]))


def run_steps(work: Path) -> int | str:
    """``run.steps`` of the first run found under ``work`` ("?" if none)."""
    for cfg in sorted(work.glob("*/runs/*/config.json")):
        with contextlib.suppress(OSError, ValueError, KeyError):
            return json.loads(cfg.read_text())["config"]["run"]["steps"]
    return "?"


def notes_for(notes: str, seeds: int, steps: int | str, documented: tuple[int, int]) -> str:
    """A page's hand-written notes if its runs are the ones the notes describe
    (``documented`` = seeds, steps), else a line saying they are left out."""
    if (seeds, steps) == documented:
        return notes.strip()
    return (
        f"*(The notes written for the documented run, {documented[0]} seeds of "
        f"{documented[1]} steps, are left out: these runs have {seeds} seeds of {steps} "
        "steps.)*"
    )


def pick_note(met: int, tied: bool, rows: int) -> list[str]:
    """Lines that say how little a pick means: no bar met (``met`` of the pick), the
    tie-break tied too (``tied``), runs too short for distinct tenths (``rows`` metrics
    rows in the shortest run)."""
    out = []
    if met == 0:
        out.append(
            "No cell meets any bar with these seeds: "
            + (
                "the tie-break ties too, so the pick is the first such cell in the table."
                if tied
                else "the pick is the tie-break's alone."
            )
        )
    if rows < 10:
        out.append(
            f"These runs have {rows} metrics row(s): their first and last tenth are the "
            "same rows, so no rise can show."
        )
    return [*out, ""] if out else []

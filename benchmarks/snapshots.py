"""Cost of one genome snapshot as a run goes on: the first, middle and last of K.

Builds the benchmark world (``throughput.full_step_config``) with a recorder in a
temporary folder and times the recorder's snapshot call K times in a row, with the world
standing still (only the step counter moves, so only the writing is timed). With
append-only snapshots the last should cost what the first does.

    python benchmarks/snapshots.py --robots 100 --count 500
    python benchmarks/snapshots.py --robots 10000 --count 11
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from throughput import full_step_arena, full_step_config


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--robots", type=int, default=100)
    p.add_argument("--count", type=int, default=500, help="snapshots to take")
    a = p.parse_args(argv)
    if a.robots < 1 or a.count < 1:
        p.error("--robots and --count must be at least 1")
    from embodied.record import Recorder, RunFolder
    from embodied.world import World

    cfg = full_step_config(a.robots, 1000)
    world = World(cfg, full_step_arena(a.robots))
    with tempfile.TemporaryDirectory() as tmp:
        rec = Recorder(RunFolder(Path(tmp) / "run"), cfg)
        rec.on_start(world)
        times = []
        for _ in range(a.count):
            world.step_index += 1
            t = time.perf_counter()
            rec._snapshot(world)
            times.append(time.perf_counter() - t)
        rec.close()
    k = a.count
    picks = sorted({0, k // 2, k - 1})
    parts = ", ".join(f"snapshot {j + 1}: {1e3 * times[j]:.2f} ms" for j in picks)
    print(f"{a.robots} robots, {k} snapshots: {parts}; total {sum(times):.2f} s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

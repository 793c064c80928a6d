"""Soak test: a long run with the full run folder, watching memory, speed and invariants.

Runs a scenario (default phototaxis, 100 robots, every reception recorded) through the
normal runner, so metrics, receptions, genome snapshots and checkpoints all stream to
disk, and every ``--every`` steps samples resident memory and the step rate and checks the
world's invariants (robots in the arena, overlap under 2 mm, batteries, genes and
performance in bounds, station capacity). Memory should stay flat: nothing accumulates
in memory (genome snapshots are appended to genomes.npy).

    python benchmarks/soak.py                      # 10^6 steps, hours
    python benchmarks/soak.py --steps 10000        # the short version CI runs
    python benchmarks/soak.py --json soak.json --scenario survival --robots 100

Exit status 1 if an invariant failed.
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path


def rss_mb() -> float:
    """Resident memory of this process now (Linux /proc), MB."""
    try:
        for line in Path("/proc/self/status").read_text().splitlines():
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024.0
    except OSError:
        pass
    import resource

    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


class Watch:
    """Observer sampling memory and speed and checking invariants every ``every`` steps."""

    def __init__(self, every: int, quiet: bool) -> None:
        self.every, self.quiet = every, quiet
        self.samples: list[dict] = []
        self.failures: list[str] = []
        self._t = time.perf_counter()
        self._s = 0

    def on_start(self, world) -> None:
        self._t, self._s = time.perf_counter(), world.step_index

    def on_step(self, world) -> None:
        from embodied.check import CheckError, check_invariants

        if world.step_index % self.every:
            return
        now = time.perf_counter()
        rate = (world.step_index - self._s) / max(now - self._t, 1e-9)
        self._t, self._s = now, world.step_index
        try:
            check_invariants(world)
            ok = True
        except CheckError as exc:
            ok = False
            self.failures.append(str(exc))
        s = {
            "step": world.step_index,
            "rss_mb": round(rss_mb(), 1),
            "steps_per_s": round(rate, 1),
            "invariants": ok,
            "genes_accepted": world.total_accepted,
        }
        self.samples.append(s)
        if not self.quiet:
            print(
                f"{s['step']:>9} steps  {s['rss_mb']:7.1f} MB  {s['steps_per_s']:8.1f} steps/s"
                f"  invariants {'ok' if ok else 'FAILED'}",
                flush=True,
            )

    def on_end(self, world) -> None:
        pass


def main(argv: list[str] | None = None) -> int:
    from embodied.runner import RunOptions, run_scenario
    from embodied.scenario import get_scenario

    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--steps", type=int, default=1_000_000)
    p.add_argument("--robots", type=int, default=100)
    p.add_argument("--scenario", default="phototaxis")
    p.add_argument("--every", type=int, default=0, help="sample interval (default steps/50)")
    p.add_argument("--out", type=Path, help="run folder (default: a temporary one)")
    p.add_argument("--json", type=Path, help="write the samples here")
    p.add_argument("--quiet", action="store_true")
    a = p.parse_args(argv)
    every = a.every or max(100, a.steps // 50)
    sc = get_scenario(a.scenario)
    cfg = sc.config(
        {
            "run.steps": a.steps,
            "robots.count": a.robots,
            "record.receptions": "all",
            "record.checkpoint_every": max(1000, every * 5),
        }
    )
    out = a.out or Path(tempfile.mkdtemp(prefix="embodied-soak-")) / "run"
    watch = Watch(every, a.quiet)
    t0 = time.perf_counter()
    res = run_scenario(sc, cfg, RunOptions(out=out, no_rrd=True, quiet=True, observers=[watch]))
    wall = time.perf_counter() - t0
    rss = [s["rss_mb"] for s in watch.samples]
    doc = {
        "scenario": a.scenario,
        "robots": a.robots,
        "steps": a.steps,
        "wall_s": round(wall, 1),
        "exit_code": res.exit_code,
        "failures": watch.failures,
        "samples": watch.samples,
        "rss_first_mb": rss[0] if rss else None,
        "rss_last_mb": rss[-1] if rss else None,
        "rss_max_mb": max(rss) if rss else None,
        "files_mb": round(sum(f.stat().st_size for f in out.iterdir()) / 2**20, 1),
        "out": str(out),
    }
    if a.json:
        a.json.write_text(json.dumps(doc, indent=2) + "\n")
    if not a.quiet:
        print(
            f"{a.steps:,} steps in {wall:.0f} s; RSS {doc['rss_first_mb']} -> "
            f"{doc['rss_last_mb']} MB (max {doc['rss_max_mb']}); files {doc['files_mb']} MB; "
            f"invariant failures: {len(watch.failures)}"
        )
    return 1 if watch.failures or res.exit_code else 0


if __name__ == "__main__":
    sys.exit(main())

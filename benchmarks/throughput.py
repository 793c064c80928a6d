"""Throughput of the full step at 20 to 10,000 robots, against the physics floor.

The "full step" (issue 6, DESIGN.md section 8): 8 IR sensors x 3 rays, 2 light sensors,
coupled physics, recurrent perceptron, batteries with a powered floor and a charging
station, PGTA exchange; robots cover 10 % of the floor; the run folder recorder at its
default cadence; rerun off (and, separately, on at its default cadence).

For each robot count, and for each batch of K replicates of N robots stepped as one
world (``--batch N,K``, :mod:`embodied.batch`; one recorder per replicate), in a fresh
process (so peak memory is that count's own):

* ``steps_per_s``: median over repetitions of whole ``World.step`` calls;
* ``physics_share``: the part of that time spent in ``space.step`` (timed inside the
  same run);
* ``pymunk_alone``: steps/s of pymunk stepping the same bodies and joints with commands
  written through ``pymunk.batch`` and nothing else (the physics floor of our layout),
  and ``floor_ratio`` = full step / pymunk alone, the median of interleaved pairs;
* ``issue_floor``: the same floor built as issue 6 describes it, with the control bodies
  in the stepped space (up to 1,000 robots), and ``issue_floor_ratio``;
* ``rss_mb``: peak resident memory; ``rerun_slowdown``: the extra time of rerun logging
  on top of the recorder, and ``recording_slowdown``: of the recorder and rerun
  together over a step that records nothing (issue 20's recording target).

Usage::

    python benchmarks/throughput.py                 # 20, 100, 1000, 10000 robots, 20 x 32
    python benchmarks/throughput.py --robots 20 --batch 20,32 20,8   # batch rows
    python benchmarks/throughput.py --robots 100 1000 --json out.json --plot docs/scaling.png
    python benchmarks/throughput.py --profile 1000  # cProfile top entries at 1000 robots
    python benchmarks/throughput.py --quick         # a few steps each (used by a test)
    python benchmarks/throughput.py --protocol monee --robots 100 1000

``--protocol`` picks the exchange of the measured step: ``pgta`` (the full step above),
``medea`` (the same full step with mEDEA's defaults), or ``monee``, which needs items to
count and so runs the foraging scenario's MONEE setting (``scenarios.foraging.MONEE``:
item sensor, items, mEDEA's clock and store, priced parent selection; no batteries,
lights or stations) with the arena and items scaled to the robot count; ``odneat`` is the
full step with odNEAT and NEAT networks (``controller.kind = neat``) in place of PGTA and
the perceptron.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

STEPS = {10: 1000, 20: 1000, 100: 400, 1000: 60, 10000: 8}


def full_step_config(n: int, steps: int):
    from embodied import build_config

    return build_config(
        {
            "robots.count": n,
            "run.steps": steps,
            "controller.kind": "perceptron",
            "controller.inputs": ["ir", "light"],
            "sensors.ir.model": "ray",
            "sensors.ir.rays": 3,
            "exchange.protocol": "pgta",
            "exchange.rate": 0.2,
            "exchange.range": 0.15,
            "energy.enabled": True,
            "performance.measure": "battery",
        }
    )


def bench_world(n: int, steps: int, protocol: str = "pgta"):
    """The measured world of ``n`` robots for ``protocol`` (see the module docstring)."""
    from embodied.world import World

    if protocol == "monee":
        sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
        from embodied.scenario import get_scenario
        from scenarios.foraging import MONEE

        sc = get_scenario("foraging")
        return sc.world(sc.config({**MONEE, "robots.count": n, "run.steps": steps}))
    cfg = full_step_config(n, steps)
    if protocol != "pgta":
        cfg = cfg.replace(**protocol_keys(protocol))
    return World(cfg, full_step_arena(n))


def protocol_keys(protocol: str) -> dict[str, str]:
    """The keys that switch the full step to ``protocol`` (odNEAT runs NEAT networks)."""
    keys = {"exchange.protocol": protocol}
    if protocol == "odneat":
        keys["controller.kind"] = "neat"
    return keys


def full_step_arena(n: int):
    from embodied import Arena, ChargingStation, Light, PoweredFloor, Rect

    side = math.sqrt(n * math.pi * 0.0275**2 / 0.1)
    return Arena.rectangle(
        side,
        side,
        lights=(Light((side / 2, side / 2), 0.05 * side * side),),
        zones=(
            PoweredFloor(Rect(0, 0, side / 2, side)),
            ChargingStation((0.75 * side, side / 2), 0.1, capacity=2),
        ),
    )


def full_step_scenario(n: int):
    """The full step as a scenario (for batching it)."""
    from embodied.scenario import Scenario

    return Scenario(
        name="full-step", summary="", arena=lambda cfg: full_step_arena(n), reference_robots=n
    )


def _batch_world(n: int, k: int, steps: int, tmp: str, protocol: str = "pgta"):
    """K replicates of the n-robot full step as one batch world, each recorded into its
    own run folder (what ``embodied sweep --batch K`` runs)."""
    from embodied.batch import ReplicateObservers, build_batch
    from embodied.record import Recorder, RunFolder

    cfgs = [
        full_step_config(n, steps).replace(**{"run.seed": seed, **protocol_keys(protocol)})
        for seed in range(k)
    ]
    batch = build_batch(full_step_scenario(n), cfgs)
    recs = [Recorder(RunFolder(Path(tmp) / f"run{q}"), c) for q, c in enumerate(cfgs)]
    obs = ReplicateObservers(batch, [[r] for r in recs])
    batch.world.attach(obs)
    obs.on_start(batch.world)
    return batch.world


def measure(
    n: int,
    reps: int,
    steps: int,
    rerun: bool,
    batch: int = 1,
    protocol: str = "pgta",
    viz_every: int | None = None,
) -> dict:
    """One robot count (or ``batch`` replicates of it as one batch), in this process.

    Blocks of full steps alternate with blocks of pymunk alone on the same bodies, so
    both see the same machine load (these VMs vary up to 3x from minute to minute); the
    floor ratio is the median of the per-pair ratios.
    """
    from embodied.record import Recorder, RunFolder

    tmp = tempfile.mkdtemp(prefix="embodied-bench-")
    if batch > 1:
        world = _batch_world(n, batch, steps * (3 * reps + 2), tmp, protocol)
        rerun = False
    else:
        world = bench_world(n, steps * (3 * reps + 2), protocol)
        cfg = world.cfg
        rec = Recorder(RunFolder(Path(tmp) / "run"), cfg)
        world.attach(rec)
        rec.on_start(world)
    phys = world.physics
    inner = phys.space.step
    spent = [0.0]

    def timed_step(h: float) -> None:
        t = time.perf_counter()
        inner(h)
        spent[0] += time.perf_counter() - t

    for _ in range(max(5, steps // 10)):
        world.step()
    # the issue-layout floor is a second space (about 7 MB at 1,000 robots, counted in
    # rss_mb); its ratio target is at 1,000 robots, so larger counts skip it
    issue_floor = _IssueFloor(world) if world.n <= 1000 else None
    full, alone, shares, issue = [], [], [], []
    for _ in range(reps):
        phys.space.step = timed_step  # type: ignore[method-assign]
        spent[0] = 0.0
        t = time.perf_counter()
        for _ in range(steps):
            world.step()
        el = time.perf_counter() - t
        phys.space.step = inner  # type: ignore[method-assign]
        full.append(el / steps)
        shares.append(spent[0] / el)
        alone.append(_pymunk_alone(world, steps))
        if issue_floor is not None:
            issue.append(issue_floor.time(steps))
    ratios = [f / a for f, a in zip(full, alone, strict=True)]
    issue_ratios = [f / a for f, a in zip(full, issue, strict=False)]
    out = {
        "protocol": protocol,
        "robots": n,
        "batch": batch,
        "steps_per_s": 1.0 / statistics.median(full),
        "best_steps_per_s": 1.0 / min(full),
        "robot_steps_per_s": world.n / statistics.median(full),
        "floor_ratio": statistics.median(ratios),
        "physics_share": statistics.median(shares),
        "pymunk_alone_steps_per_s": 1.0 / statistics.median(alone),
        "issue_floor_ratio": statistics.median(issue_ratios) if issue else None,
        "issue_floor_steps_per_s": 1.0 / statistics.median(issue) if issue else None,
        "rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0,
    }
    if rerun:
        from viz.logger import RerunLogger

        logger = RerunLogger(world, path=Path(tmp) / "bench.rrd", every=viz_every)
        logger.on_start(world)

        def block() -> float:
            t = time.perf_counter()
            for _ in range(steps):
                world.step()
            return time.perf_counter() - t

        # blocks in turn: nothing recorded, the run folder's recorder, recorder and rrd,
        # in a rotating order (the world's step drifts as its robots evolve)
        setups = {"bare": [], "recorded": [rec], "logged": [rec, logger]}
        times: dict[str, list[float]] = {k: [] for k in setups}
        others = [o for o in world.observers if o is not rec]
        for r in range(reps):
            for k in list(setups)[r % 3 :] + list(setups)[: r % 3]:
                world.observers[:] = [*others, *setups[k]]
                times[k].append(block())
        world.observers[:] = [*others, rec]
        logger.close()
        bare, recorded, logged = times["bare"], times["recorded"], times["logged"]
        out["rerun_slowdown"] = statistics.median(
            g / r - 1.0 for g, r in zip(logged, recorded, strict=True)
        )
        out["recording_slowdown"] = statistics.median(
            g / b - 1.0 for g, b in zip(logged, bare, strict=True)
        )
    return out


def _random_commands(world, steps: int):
    """(steps, N) forward speeds v and turn rates w from uniform wheel speeds (seed 0)."""
    import numpy as np

    rng = np.random.default_rng(0)
    top, base = world.cfg.robot.max_speed, world.cfg.robot.wheel_base
    vl = rng.uniform(-1, 1, (steps, world.n)) * top
    vr = rng.uniform(-1, 1, (steps, world.n)) * top
    return 0.5 * (vl + vr), (vr - vl) / base


def _pymunk_alone(world, steps: int) -> float:
    """Seconds per step of pymunk stepping the world's bodies, commands via pymunk.batch."""

    from embodied.physics import pack_drive

    ph = world.physics
    v, w = _random_commands(world, steps)
    t = time.perf_counter()
    for k in range(steps):
        world._read_bodies()
        pack_drive(ph.ctl_vel, ph.control_rows, world.heading_cs, v[k], w[k])
        ph.send()
        ph.space.step(world.dt)
    el = (time.perf_counter() - t) / steps
    world._after_physics()
    return el


class _IssueFloor:
    """Issue 6's physics floor built as the issue describes it, for comparison.

    The same robots, walls and joints, but each kinematic control body in the stepped
    space (as pymunk's tank example has it) and every body's velocity written in one
    batch call per step. ``pymunk_alone`` above is the floor of our own layout, where the
    control bodies sit in an unstepped space of their own.
    """

    def __init__(self, world) -> None:
        import numpy as np
        import pymunk.batch as pb

        from embodied.physics import Physics

        ph = Physics(world.arena, world.cfg.robot, world.pos, world.heading)
        ph.controls.remove(*ph.control_bodies)
        ph.space.add(*ph.control_bodies)
        self.space, self.pb, self.np = ph.space, pb, np
        self.buf = pb.Buffer()
        pb.get_space_bodies(self.space, pb.BodyFields.BODY_ID, self.buf)
        ids = np.frombuffer(self.buf.int_buf(), dtype=np.uintp)
        row = {int(v): i for i, v in enumerate(ids)}
        self.control = np.array([row[b.id] for b in ph.control_bodies], dtype=np.intp)
        self.robot = np.array([row[b.id] for b in ph.robot_bodies], dtype=np.intp)
        self.vel = np.zeros((len(ids), 3))
        self.out = pb.Buffer()
        self.out.set_float_buf(self.vel)
        self.read = pb.BodyFields.ANGLE | pb.BodyFields.VELOCITY | pb.BodyFields.ANGULAR_VELOCITY
        self.write = pb.BodyFields.VELOCITY | pb.BodyFields.ANGULAR_VELOCITY
        self.world, self.dt = world, world.dt

    def time(self, steps: int) -> float:
        """Seconds per step: batch read, commands to every body, batch write, space.step."""
        np, pb = self.np, self.pb
        v, w = _random_commands(self.world, steps)
        t = time.perf_counter()
        for k in range(steps):
            self.buf.clear()
            pb.get_space_bodies(self.space, self.read, self.buf)
            rec = np.frombuffer(self.buf.float_buf(), dtype=np.float64).reshape(-1, 4)
            self.vel[:] = rec[:, 1:4]
            a = rec[self.robot, 0]
            self.vel[self.control, 0] = v[k] * np.cos(a)
            self.vel[self.control, 1] = v[k] * np.sin(a)
            self.vel[self.control, 2] = w[k]
            pb.set_space_bodies(self.space, self.write, self.out)
            self.space.step(self.dt)
        return (time.perf_counter() - t) / steps


def startup(n: int = 100) -> float:
    """Seconds from interpreter start to the end of the first step (warm compile cache)."""
    here = str(Path(__file__).parent)
    code = (
        "import time; t0 = time.perf_counter()\n"
        f"import sys; sys.path.insert(0, {here!r})\n"
        "from throughput import full_step_arena, full_step_config\n"
        "from embodied.world import World\n"
        f"w = World(full_step_config({n}, 10), full_step_arena({n})); w.step()\n"
        "print(time.perf_counter() - t0)\n"
    )
    subprocess.run([sys.executable, "-c", code], check=True, capture_output=True)  # fill cache
    t = time.perf_counter()
    subprocess.run([sys.executable, "-c", code], check=True, capture_output=True)
    return time.perf_counter() - t


def profile(n: int) -> None:
    import cProfile
    import pstats

    from embodied.world import World

    world = World(full_step_config(n, 10_000), full_step_arena(n))
    for _ in range(20):
        world.step()
    pr = cProfile.Profile()
    pr.enable()
    for _ in range(STEPS.get(n, 200)):
        world.step()
    pr.disable()
    pstats.Stats(pr).sort_stats("tottime").print_stats(15)


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--robots", type=int, nargs="+", default=[20, 100, 1000, 10000])
    p.add_argument(
        "--batch",
        metavar="N,K",
        nargs="*",
        default=["20,32"],
        help="rows of K replicates of N robots as one batch (default 20,32; --batch with "
        "no value: none)",
    )
    p.add_argument("--reps", type=int, default=15, help="repetitions (median is reported)")
    p.add_argument("--json", type=Path, help="write the figures to this file")
    p.add_argument("--plot", type=Path, help="write a log-log scaling plot (needs matplotlib)")
    p.add_argument("--profile", type=int, metavar="N", help="print cProfile top entries at N")
    p.add_argument("--quick", action="store_true", help="a few steps each (smoke test)")
    p.add_argument("--no-rerun", action="store_true", help="skip the rerun-logging measurement")
    p.add_argument(
        "--protocol",
        choices=("pgta", "medea", "monee", "odneat"),
        default="pgta",
        help="exchange of the measured step (monee: the foraging MONEE setting, not batched)",
    )
    p.add_argument(
        "--viz-every",
        type=int,
        default=0,
        metavar="K",
        help="the rerun measurement's frame cadence (default viz.every)",
    )
    p.add_argument("--worker", nargs=7, help=argparse.SUPPRESS)
    a = p.parse_args()
    if a.worker:
        n, reps, steps, rerun, k = (int(x) for x in a.worker[:5])
        every = int(a.worker[6]) or None
        print(json.dumps(measure(n, reps, steps, bool(rerun), k, a.worker[5], every)))
        return 0
    if a.profile:
        profile(a.profile)
        return 0
    rows = []
    batches = [tuple(int(x) for x in b.split(",")) for b in a.batch]
    if a.protocol == "monee" and batches:
        print("monee: no batch rows (foraging's regrowing items cannot batch)", flush=True)
        batches = []
    for n, k in [(n, 1) for n in a.robots] + batches:
        steps = 3 if a.quick else STEPS.get(n * k, max(10, 200_000 // (n * k)))
        reps = 2 if a.quick else a.reps
        r = subprocess.run(
            [
                sys.executable,
                __file__,
                "--worker",
                str(n),
                str(reps),
                str(steps),
                str(int(not a.no_rerun)),
                str(k),
                a.protocol,
                str(a.viz_every),
            ],
            capture_output=True,
            text=True,
            check=True,
        )
        row = json.loads(r.stdout.strip().splitlines()[-1])
        rows.append(row)
        print(_fmt_row(row), flush=True)
    up = None if a.quick else startup(100)
    if up is not None:
        print(f"start-up (import, build 100 robots, first step; warm cache): {up:.2f} s")
    doc = {
        "machine": {
            "platform": platform.platform(),
            "python": platform.python_version(),
            "cpu_count": os.cpu_count(),
            "processor": platform.processor(),
        },
        "date": time.strftime("%Y-%m-%d"),
        "rows": rows,
        "startup_s": up,
    }
    if a.json:
        a.json.write_text(json.dumps(doc, indent=2) + "\n")
    if a.plot:
        _plot(rows, a.plot)
    return 0


def _fmt_row(r: dict) -> str:
    k = r.get("batch", 1)
    who = f"{r['robots']} x {k}" if k > 1 else f"{r['robots']}"
    s = (
        f"{r.get('protocol', 'pgta'):>5} {who:>7} robots: {r['steps_per_s']:>9,.0f} steps/s (best "
        f"{r['best_steps_per_s']:,.0f})  {r['robot_steps_per_s']:>11,.0f} robot-steps/s  "
        f"floor ratio {r['floor_ratio']:.2f} (space.step {100 * r['physics_share']:.0f} %)  "
        f"pymunk alone {r['pymunk_alone_steps_per_s']:>8,.0f} steps/s  rss {r['rss_mb']:.0f} MB"
    )
    if r.get("issue_floor_ratio") is not None:
        s += (
            f"  issue-layout floor {r['issue_floor_steps_per_s']:,.0f} steps/s"
            f" (ratio {r['issue_floor_ratio']:.2f})"
        )
    if "rerun_slowdown" in r:
        s += f"  rerun +{100 * r['rerun_slowdown']:.0f} %"
    if "recording_slowdown" in r:
        s += f"  recording (run folder and rrd) +{100 * r['recording_slowdown']:.0f} %"
    return s


def _plot(rows: list[dict], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows = [r for r in rows if r.get("batch", 1) == 1]
    n = [r["robots"] for r in rows]
    fig, ax = plt.subplots(figsize=(5, 3.5))
    ax.loglog(n, [r["robot_steps_per_s"] for r in rows], "o-", label="embodied, full step")
    ax.loglog(
        n,
        [r["pymunk_alone_steps_per_s"] * r["robots"] for r in rows],
        "s--",
        label="pymunk alone (floor)",
    )
    ax.loglog([100, 200, 1000], [360_000, 340_000, 220_000], "^:", label="Roborobo (mEDEA, C++)")
    ax.set_xlabel("robots")
    ax.set_ylabel("robot-steps per second")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=130)


if __name__ == "__main__":
    raise SystemExit(main())

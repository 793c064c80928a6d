"""What a cold run compiles: every numba compilation of a short run, with its own time.

numba compiles a kernel the first time it is called, and compiles the kernels and
library functions (numpy's, numba's own) that kernel calls as part of it. This script
runs a scenario for a few steps with numba's cache pointed at an empty folder and the
second compile process off (``EMBODIED_WARMUP=0``), listens to numba's ``numba:compile``
events, and prints each compilation's self time (its own, without the compilations
nested in it), its total time and who called it, largest first. A library function in
the list (an error path's string formatting, a sort) is often a cheap thing to keep out
of a kernel. The seconds are CPU-bound and scale with the machine's speed in that
minute: compare runs made one after the other, not across days.

    python benchmarks/compile_census.py                       # the quick start's scenario
    python benchmarks/compile_census.py survival --top 30 --set exchange.medea.lifetime=800
    python benchmarks/compile_census.py --stages              # where the seconds go

``--stages`` also times the stages of every compilation (numba's lowering of the typed
code into LLVM IR, LLVM's optimisation and machine-code generation; the rest is typing
and numba's smaller passes) by
wrapping numba's own methods for the run; the names are numba 0.68's, and a stage whose
method a numba release renamed is left out and said so.
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

if "NUMBA_CACHE_DIR" not in os.environ:  # before numba is imported
    os.environ["NUMBA_CACHE_DIR"] = tempfile.mkdtemp(prefix="census-cache-")
os.environ["EMBODIED_WARMUP"] = "0"

import numba.core.event as ev


class Census(ev.Listener):
    """Each compilation as (self seconds, total seconds, name, caller's name)."""

    def __init__(self) -> None:
        self.stack: list[list] = []
        self.rows: list[tuple[float, float, str, str]] = []

    @staticmethod
    def _name(event: ev.Event) -> str:
        f = event.data["dispatcher"].py_func
        return f"{f.__module__ or '?'}.{f.__qualname__}"

    def on_start(self, event: ev.Event) -> None:
        self.stack.append([self._name(event), time.perf_counter(), 0.0])

    def on_end(self, event: ev.Event) -> None:
        name, t0, nested = self.stack.pop()
        total = time.perf_counter() - t0
        if self.stack:
            self.stack[-1][2] += total
        caller = self.stack[-1][0] if self.stack else "(the run)"
        self.rows.append((total - nested, total, name, caller))


# (label, module, class, method): each stage of a compilation, as numba 0.68 names it
STAGES = [
    ("lowering to LLVM IR (numba, in Python)", "numba.core.lowering", "BaseLower", "lower"),
    (
        "adding IR modules (text to LLVM, per-function passes)",
        "numba.core.codegen",
        "CPUCodeLibrary",
        "add_ir_module",
    ),
    (
        "  of which LLVM's per-function optimisation",
        "numba.core.codegen",
        "CPUCodeLibrary",
        "_optimize_functions",
    ),
    (
        "LLVM's optimisation of each linked module",
        "numba.core.codegen",
        "CPUCodeLibrary",
        "_optimize_final_module",
    ),
    (
        "machine code of each linked module",
        "numba.core.codegen",
        "CPUCodeLibrary",
        "_finalize_final_module",
    ),
]


def time_stages() -> dict[str, list[float]]:
    """Wrap each of :data:`STAGES`' methods with a timer; the totals (seconds, calls)."""
    import importlib

    totals: dict[str, list[float]] = {}
    for label, module, cls_name, method in STAGES:
        cls = getattr(importlib.import_module(module), cls_name, None)
        fn = getattr(cls, method, None)
        if fn is None:
            print(f"(not timed: {module}.{cls_name}.{method} is not in this numba)")
            continue
        acc = totals.setdefault(label, [0.0, 0])

        def timed(*args, _fn=fn, _acc=acc, **kw):
            t = time.perf_counter()
            try:
                return _fn(*args, **kw)
            finally:
                _acc[0] += time.perf_counter() - t
                _acc[1] += 1

        setattr(cls, method, timed)
    return totals


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("scenario", nargs="?", default="phototaxis")
    p.add_argument("--steps", type=int, default=300, help="steps of the run (default 300)")
    p.add_argument("--top", type=int, default=25, help="rows to print (default 25)")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
    p.add_argument("--stages", action="store_true", help="also time each compilation stage")
    a = p.parse_args()
    if a.steps < 1 or a.top < 1:
        p.error("--steps and --top must be at least 1")

    from embodied.config import ConfigError, parse_set
    from embodied.runner import RunOptions, run_scenario
    from embodied.scenario import get_scenario

    try:
        sc = get_scenario(a.scenario)
        cfg = sc.config({**parse_set(a.set), "run.steps": a.steps})
    except (ConfigError, KeyError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    census = Census()
    ev.register("numba:compile", census)
    stages = time_stages() if a.stages else {}
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory() as out:
        opts = RunOptions(out=Path(out) / "run", no_rrd=True, quiet=True)
        code = run_scenario(sc, cfg, opts).exit_code
    wall = time.perf_counter() - t0
    rows = sorted(census.rows, reverse=True)
    own = sum(r[0] for r in rows)
    print(
        f"{a.scenario}, {a.steps} steps, cache {os.environ['NUMBA_CACHE_DIR']}: "
        f"{len(rows)} compilations, {own:.1f} s compiling of {wall:.1f} s (exit {code})"
    )
    print(f"{'self s':>7} {'total s':>8}  compiled (called from)")
    for s, t, name, caller in rows[: a.top]:
        print(f"{s:7.2f} {t:8.2f}  {name}  ({caller})")
    if stages:
        print("stages of all compilations:")
        for label, (sec, calls) in stages.items():
            print(f"{sec:7.2f} s {int(calls):5d} calls  {label}")
        timed = sum(v[0] for k, v in stages.items() if not k.startswith(" "))
        print(f"{own - timed:7.2f} s              the rest: typing, numba's other passes, caching")
    return code


if __name__ == "__main__":
    sys.exit(main())

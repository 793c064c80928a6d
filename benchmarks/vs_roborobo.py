"""Robot-steps per second against Roborobo3, in interleaved pairs on one machine.

Issue 20 compares our step with Roborobo3 (C++, the mEDEA template, batch mode, no
display). A figure measured on another machine or another day says little: this VM's
speed changes by up to 3x between minutes, and not by the same factor for Python and
C++. So this script runs the two in turn, ``--pairs`` times: Roborobo with ``--robots``
robots for ``--steps`` steps, then ``benchmarks/throughput.py`` for one world of the same
size and for ``--batch`` of them stepped together (``sweep --batch``). It prints each
pair and the median ratios.

Roborobo is not part of this project: build it yourself from its repository
(github.com/nekonaute/roborobo3) and pass the folder that holds the ``roborobo`` binary
and ``config/template_medea.properties``. On Debian, with ``libsdl2-dev``,
``libsdl2-image-dev``, ``libboost-dev`` and ``libeigen3-dev`` installed::

    make -f Makefile.modular MODULES="TemplateEE TemplateMedea" -j2

The script writes a copy of ``template_medea.properties`` into a temporary file. The copy
has the robot count and step count, batch mode, no display and no logs or snapshots; the
rest (18 proximity rays, ground sensor, landmark inputs, the circular arena) is the
template's own.

Usage::

    python benchmarks/vs_roborobo.py --roborobo ~/roborobo3/roborobo3
    python benchmarks/vs_roborobo.py --roborobo DIR --pairs 3 --robots 100 --batch 1
"""

from __future__ import annotations

import argparse
import json
import re
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent

#: the template's keys this benchmark sets (the rest stay as the template has them)
SETTINGS = {
    "gBatchMode": "true",
    "gDisplayMode": "2",
    "gVerbose": "false",
    "gSnapshots": "false",
    "gLogGenomeSnapshot": "false",
    "gLogGenome": "false",
}


def bench_config(template: str, robots: int, steps: int) -> str:
    """``template`` (a Roborobo properties file's text) with :data:`SETTINGS`, the robot
    count and the step count; a key the template lacks is appended."""
    values = {**SETTINGS, "gInitialNumberOfRobots": str(robots), "gMaxIt": str(steps)}
    out = template
    for key, value in values.items():
        pattern = re.compile(rf"^{key}\s*=.*$", re.M)
        if pattern.search(out):
            out = pattern.sub(f"{key} = {value}", out)
        else:
            out += f"\n{key} = {value}\n"
    return out


def time_roborobo(folder: Path, config: Path) -> float:
    """Wall seconds of one Roborobo run (its start-up, under 0.1 s, included)."""
    t = time.perf_counter()
    subprocess.run(
        ["./roborobo", "-b", "-l", str(config)],
        cwd=folder,
        check=True,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    return time.perf_counter() - t


def ours(robots: int, batch: int) -> dict[int, float]:
    """Robot-steps/s of our full step from throughput.py: {1: one world, K: the batch}."""
    with tempfile.TemporaryDirectory() as tmp:
        js = Path(tmp) / "t.json"
        cmd = [sys.executable, str(HERE / "throughput.py"), "--robots", str(robots)]
        if batch > 1:
            cmd += ["--batch", f"{robots},{batch}"]
        cmd += ["--no-rerun", "--json", str(js)]
        subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL)
        rows = json.loads(js.read_text())["rows"]
    return {int(r["batch"]): float(r["robot_steps_per_s"]) for r in rows}


def _refuse(message: str) -> int:
    print(f"error: {message}", file=sys.stderr)
    return 2


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--roborobo", type=Path, required=True, help="a built roborobo3 folder")
    p.add_argument("--robots", type=int, default=20, help="robots per world (default 20)")
    p.add_argument("--batch", type=int, default=32, help="worlds stepped together (default 32)")
    p.add_argument("--steps", type=int, default=200_000, help="Roborobo's steps (default 200k)")
    p.add_argument("--pairs", type=int, default=5, help="interleaved pairs (default 5)")
    a = p.parse_args()
    for name in ("robots", "batch", "steps", "pairs"):
        if getattr(a, name) < 1:
            return _refuse(f"--{name} = {getattr(a, name)}: at least 1")
    folder = a.roborobo.expanduser().resolve()
    template = folder / "config" / "template_medea.properties"
    if not (folder / "roborobo").is_file() or not template.is_file():
        return _refuse(
            f"--roborobo = {folder}: a built roborobo3 folder (roborobo, config/{template.name})"
        )
    text = bench_config(template.read_text(), a.robots, a.steps)
    with tempfile.NamedTemporaryFile("w", suffix=".properties", delete=False) as f:
        f.write(text)
        config = Path(f.name)
    pairs = []
    try:
        for k in range(a.pairs):
            rr = a.robots * a.steps / time_roborobo(folder, config)
            us = ours(a.robots, a.batch)
            pairs.append((rr, us))
            line = f"pair {k + 1}: Roborobo {rr:,.0f}  ours {us[1]:,.0f} ({us[1] / rr:.2f}x)"
            if a.batch > 1:
                line += f"  ours batched x{a.batch} {us[a.batch]:,.0f} ({us[a.batch] / rr:.2f}x)"
            print(line, flush=True)
    finally:
        config.unlink()
    print(f"robot-steps/s at {a.robots} robots, medians of {a.pairs} pairs:")
    print(f"  one world / Roborobo: {statistics.median(u[1] / r for r, u in pairs):.2f}x")
    if a.batch > 1:
        ratio = statistics.median(u[a.batch] / r for r, u in pairs)
        print(f"  {a.batch} worlds batched / Roborobo: {ratio:.2f}x")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

"""Compiling the gene-exchange kernels in a second process while a run compiles the rest.

numba compiles a run's kernels the first time it calls them, one after the other, on one
core, and caches them on disk. On a machine whose cache is empty (a new machine, a new
version) that is most of the first run's wall time. The exchange kernels (PGTA's
``pgta_step`` with the channel it calls, mEDEA's store) are about two fifths of the
compile work, the world calls them last in a step, and the recorder's CSV formatter is
compiled later still. So :func:`start` launches a second Python process that builds the
same world, runs the small kernels that follow sensing (inputs, controller, drive,
numerical guard), the protocol's step and formats one row: it compiles those kernels
into the shared cache while the run compiles the sensing and physics kernels, and when
the run reaches them numba loads them from the cache instead of compiling them again.

It starts only when it can help: numba's JIT on, at least two CPUs, the cache cold (the
sensing kernel, which every run calls, is not in it), a scenario from the registry (a
scenario script run as ``__main__`` counts as its registered scenario of the same name) and
``EMBODIED_WARMUP`` not set to 0.
Nothing in the run depends on it: if it is slow or fails, the run compiles the kernels
itself, and the compiled code is the same either way, so results are bit for bit the
same. Its output is discarded, and the run stops it before returning, so it never
outlives the run.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:  # pragma: no cover
    from embodied.config import Config
    from embodied.scenario import Scenario

__all__ = ["WarmUp", "cache_is_cold", "start"]


def cache_is_cold() -> bool:
    """Whether numba's cache lacks the sensing kernel (every run calls it first)."""
    from numba.core import config as nb_config

    if nb_config.DISABLE_JIT:
        return False
    from embodied.sensors import sense_kernel

    cache = getattr(sense_kernel, "_cache", None)
    path = getattr(getattr(cache, "_cache_file", None), "_index_path", None)
    return path is not None and not os.path.exists(path)


class WarmUp:
    """The second process; :meth:`close` stops it if it still runs."""

    def __init__(self, proc: subprocess.Popen) -> None:
        self.proc = proc

    def close(self) -> int:
        """Stop it (numba writes each cache file whole, so a kill loses only the kernel
        it was compiling) and return its exit code."""
        if self.proc.poll() is None:
            self.proc.kill()
        return self.proc.wait()


def start(scenario: Scenario, cfg: Config) -> WarmUp | None:
    """Start compiling ``scenario``'s exchange kernels in a second process, if it helps."""
    from embodied.scenario import registry

    if os.environ.get("EMBODIED_WARMUP", "1") == "0":
        return None
    if (os.cpu_count() or 1) < 2 or scenario.name not in registry():
        return None
    if not cache_is_cold():
        return None
    proc = subprocess.Popen(
        [sys.executable, "-m", "embodied.warmup", scenario.name],
        stdin=subprocess.PIPE,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    try:
        assert proc.stdin is not None
        proc.stdin.write(json.dumps(cfg.to_dict(), default=str).encode())
        proc.stdin.close()
    except OSError:  # it died at once: the run compiles everything itself
        pass
    return WarmUp(proc)


def _compile_exchange(name: str, doc: dict) -> None:
    """Build the world of scenario ``name`` for the configuration ``doc`` (plain data:
    a scenario script's task class pickles as ``__main__``'s), run the phases of a step
    that follow sensing (inputs, controller, drive, numerical guard: small kernels the run
    reaches once it has compiled the sensing kernel, which takes longer than all of them
    here), step its protocol once and format one CSV row (the recorder's formatter,
    compiled at the first flush)."""
    from embodied.config import build_config
    from embodied.scenario import get_scenario
    from embodied.textrows import FLOAT, INT, format_rows

    scenario = get_scenario(name)
    world = scenario.world(build_config(data=doc, task_type=scenario.task))
    world._inputs()
    world._decide()
    world._actuate()
    world._guard()
    world.protocol.step(world)
    format_rows(
        np.zeros((1, 1), np.int64), np.zeros((1, 1)), np.array([[INT, 0, 0], [FLOAT, 0, 9]])
    )


if __name__ == "__main__":  # pragma: no cover - run by start()
    _compile_exchange(sys.argv[1], json.load(sys.stdin))

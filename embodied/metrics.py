"""Population metrics for the run folder and the viewer.

All are computed from the world's arrays once per recording interval, never per step.
Diversity is reported two ways: the mean over loci of the population's standard
deviation, in units of the gene's half-range (0: converged, about 0.58 for uniform
genes), and the root-mean-square Euclidean distance between two robots' genomes in the
same units, which equals ``sqrt(2 * sum of per-locus variances)`` exactly and so costs
O(N G) instead of O(N^2 G).
"""

from __future__ import annotations

import math

import numpy as np

from embodied.world import World

__all__ = ["COLUMNS", "diversity", "population_metrics"]

COLUMNS = (
    "step",
    "time_s",
    "mean_performance",
    "min_performance",
    "max_performance",
    "mean_battery",
    "active_robots",
    "genes_sent",
    "genes_heard",
    "genes_accepted",
    "diversity",
    "pairwise_distance",
)


def diversity(genome: np.ndarray, lower: np.ndarray, upper: np.ndarray) -> tuple[float, float]:
    """(mean per-locus sd, RMS pairwise distance), both in units of the gene half-range.

    The variance is ``genome.var(axis=0)`` spelt out in the ufuncs numpy's own ``var``
    calls, in its order (so the same numbers, bit for bit), without the checks around
    them: a row is written after every interval, at a moment when each numpy call
    costs several times what it does in a loop of its own (docs/performance.md).
    """
    m, g = genome.shape
    if g == 0 or m < 2:
        return 0.0, 0.0
    half = np.where(upper > lower, 0.5 * (upper - lower), 1.0)
    z = genome / half
    mean = np.add.reduce(z, axis=0, keepdims=True)
    mean /= m
    z -= mean
    np.multiply(z, z, out=z)
    var = np.add.reduce(z, axis=0)
    var /= m
    sd = float(np.add.reduce(np.sqrt(var))) / g
    return sd, math.sqrt(2.0 * float(np.add.reduce(var)) * m / (m - 1))


def population_metrics(world: World, sent: int, heard: int, accepted: int) -> dict[str, float]:
    """One ``metrics.csv`` row; ``sent``/``heard``/``accepted`` are the interval's counts.

    Means are numpy's (a sum, then a division by the count), written out as such. While
    the world's observers are called after a step (``world.observer_cache``), the
    measures are computed once for all of them: the recorder's row and the viewer's
    series fall on the same steps.
    """
    cache = getattr(world, "observer_cache", None)
    m = cache.get("population") if cache is not None else None
    if m is None:
        m = _measures(world)
        if cache is not None:
            cache["population"] = m
    return {
        "step": world.step_index,
        "time_s": round(world.time, 10),
        "mean_performance": m[0],
        "min_performance": m[1],
        "max_performance": m[2],
        "mean_battery": m[3],
        "active_robots": m[4],
        "genes_sent": sent,
        "genes_heard": heard,
        "genes_accepted": accepted,
        "diversity": m[5],
        "pairwise_distance": m[6],
    }


def _measures(world: World) -> tuple[float, float, float, float, int, float, float]:
    """The row's measures of the population's state (everything but the counts)."""
    perf = world.performance
    n = perf.shape[0]
    div, dist = diversity(world.genome, world.lower, world.upper)
    return (
        float(np.add.reduce(perf)) / n,
        float(np.minimum.reduce(perf)),
        float(np.maximum.reduce(perf)),
        float(np.add.reduce(world.battery)) / n / world.cfg.energy.capacity,
        int(np.count_nonzero(world.alive)),
        div,
        dist,
    )

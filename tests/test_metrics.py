"""metrics.csv's population measures: what they mean, and the same numbers as numpy's
own ``mean``, ``var`` and friends (population_metrics spells those out for speed)."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from embodied.metrics import diversity, population_metrics
from tests.conftest import make_world


def reference_diversity(genome, lower, upper):
    if genome.shape[1] == 0 or genome.shape[0] < 2:
        return 0.0, 0.0
    half = np.where(upper > lower, 0.5 * (upper - lower), 1.0)
    z = genome / half
    var = z.var(axis=0)
    return float(np.sqrt(var).mean()), float(np.sqrt(2.0 * var.sum() * len(z) / (len(z) - 1)))


def reference_row(world, sent, heard, accepted):
    perf = world.performance
    div, dist = reference_diversity(world.genome, world.lower, world.upper)
    return {
        "step": world.step_index,
        "time_s": round(world.time, 10),
        "mean_performance": float(perf.mean()),
        "min_performance": float(perf.min()),
        "max_performance": float(perf.max()),
        "mean_battery": float(world.battery.mean() / world.cfg.energy.capacity),
        "active_robots": int(world.alive.sum()),
        "genes_sent": sent,
        "genes_heard": heard,
        "genes_accepted": accepted,
        "diversity": div,
        "pairwise_distance": dist,
    }


@pytest.mark.parametrize("n, g", [(2, 1), (3, 5), (20, 26), (37, 9), (200, 130), (5, 0), (1, 4)])
def test_diversity_equals_numpys_var_bit_for_bit(n, g):
    rng = np.random.default_rng(n * 1000 + g)
    lower = -rng.uniform(0.5, 3.0, g)
    upper = rng.uniform(0.5, 3.0, g)
    if g > 2:
        upper[1] = lower[1]  # a fixed locus: its half-range counts as 1
    genome = rng.uniform(lower, upper, (n, g)) * rng.choice([1.0, 1e-9, 1e6], size=g)
    keep = genome.copy()
    assert repr(diversity(genome, lower, upper)) == repr(reference_diversity(genome, lower, upper))
    assert np.array_equal(genome, keep)  # the genome is not written


def test_diversity_means_what_it_says():
    rng = np.random.default_rng(0)
    lower, upper = np.full(40, -2.0), np.full(40, 2.0)
    same = np.tile(rng.uniform(-2, 2, 40), (30, 1))
    assert diversity(same, lower, upper) == pytest.approx((0.0, 0.0), abs=1e-12)
    sd, _ = diversity(rng.uniform(-2, 2, (20_000, 40)), lower, upper)
    assert sd == pytest.approx(1 / np.sqrt(3), rel=0.01)  # uniform genes: 0.58 half-ranges
    genome = rng.normal(size=(12, 40))
    _, dist = diversity(genome, lower, upper)
    pairs = [np.sum(((a - b) / 2.0) ** 2) for a, b in itertools.combinations(genome, 2)]
    assert dist == pytest.approx(np.sqrt(np.mean(pairs)), rel=1e-12)


def test_a_row_equals_the_numpy_formulas_over_a_run():
    w = make_world(20, **{"energy.enabled": True})
    for t in range(600):
        w.step()
        if t % 50 == 0:
            w.alive[t % 20] = False  # a dead robot counts out of active_robots
            w.performance[t % 7] = -1.0 - t  # the lowest and highest anywhere in the array
            w.performance[19 - t % 5] = 2.0 + t
            row = population_metrics(w, t, 2 * t, t // 2)
            assert repr(row) == repr(reference_row(w, t, 2 * t, t // 2))
    assert row["active_robots"] < 20 and row["mean_battery"] > 0


def test_observers_of_one_step_share_the_measures_and_nothing_outlives_it(monkeypatch):
    """The recorder and the viewer write the population measures on the same steps: they
    are computed once per step for all observers, and never kept past the step (a
    genome changed between steps is measured anew)."""
    import embodied.metrics as metrics

    calls = []
    real = metrics._measures
    monkeypatch.setattr(metrics, "_measures", lambda w: calls.append(w.step_index) or real(w))
    w = make_world(6, **{"run.seed": 3})
    rows = []

    class Row:
        def on_step(self, world):
            rows.append(population_metrics(world, 1, 2, 3))

    class Fails:
        def on_step(self, world):
            raise RuntimeError("an observer that fails")

    w.attach(Row())
    w.attach(Row())
    w.step()
    assert calls == [1] and rows[0] == rows[1] == reference_row(w, 1, 2, 3)
    assert w.observer_cache is None
    w.genome[:] = w.lower  # between steps: no cached value answers for the new genomes
    assert population_metrics(w, 1, 2, 3) == reference_row(w, 1, 2, 3)
    assert calls == [1, 1]
    w.attach(Fails())
    with pytest.raises(RuntimeError):
        w.step()
    assert w.observer_cache is None

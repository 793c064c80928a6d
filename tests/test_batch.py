"""Batched replicates (:mod:`embodied.batch`): one folder per replicate, determinism,
the unbatched start, no cross-talk between rooms, and bad input refused."""

from __future__ import annotations

import json

import numpy as np
import pytest

from embodied.batch import Replicate, ReplicateObservers, build_batch, run_batch, split_step
from embodied.cli import main
from embodied.config import ConfigError
from embodied.record import Recorder, RunFolder
from embodied.runner import RunOptions, run_scenario
from embodied.scenario import get_scenario
from embodied.snapshots import load_genomes

FILES = ("metrics.csv", "receptions.csv", "genomes.npy")


def _cfgs(name: str, seeds, steps: int = 120, **extra):
    sc = get_scenario(name)
    return sc, [sc.config({"run.seed": s, "run.steps": steps, **extra}) for s in seeds]


def test_batch_of_one_is_the_unbatched_run_bit_for_bit(tmp_path):
    sc, (cfg,) = _cfgs("phototaxis", [7])
    run_scenario(sc, cfg, RunOptions(out=tmp_path / "alone", no_rrd=True, quiet=True))
    res = run_batch(sc, [cfg], [tmp_path / "batch"])
    assert res.exit_code == 0 and res.summaries[0]["status"] == "completed"
    for name in FILES:
        assert (tmp_path / "alone" / name).read_bytes() == (tmp_path / "batch" / name).read_bytes()


def test_batch_is_deterministic_and_each_replicate_starts_as_its_unbatched_run(tmp_path):
    sc, cfgs = _cfgs("phototaxis", [3, 4, 5])
    a = run_batch(sc, cfgs, [tmp_path / f"a{q}" for q in range(3)])
    b = run_batch(sc, cfgs, [tmp_path / f"b{q}" for q in range(3)])
    assert a.exit_code == b.exit_code == 0
    for q, cfg in enumerate(cfgs):
        for name in FILES:
            assert (tmp_path / f"a{q}" / name).read_bytes() == (
                tmp_path / f"b{q}" / name
            ).read_bytes()
        doc = json.loads((tmp_path / f"a{q}" / "config.json").read_text())
        assert doc["seed"] == cfg.run.seed and doc["robots"] == cfg.robots.count
        assert doc["batch"]["index"] == q and doc["batch"]["size"] == 3
        alone = sc.world(cfg)
        hist = load_genomes(tmp_path / f"a{q}")
        assert np.array_equal(hist["genomes"][0], alone.genome)
        assert np.array_equal(hist["founders"][0], alone.gene_founder)  # ids local to the run
        assert hist["sources"].min() >= -1 and hist["sources"].max() < cfg.robots.count
    # replicates differ from one another (their own seeds and draws)
    m = [(tmp_path / f"a{q}" / "metrics.csv").read_text() for q in range(3)]
    assert len(set(m)) == 3


def test_each_replicate_s_metrics_rows_measure_its_own_robots(tmp_path):
    """Every row of a replicate's metrics.csv holds the measures of its own genomes and
    robots (they were once the first replicate's in every folder, through a cache that
    the replicates' views read from the batch world)."""
    import csv

    from embodied.metrics import diversity

    sc, cfgs = _cfgs("phototaxis", [3, 4, 5], steps=90, **{"record.every": 30})
    cfgs = [c.replace(**{"record.genomes_every": 30}) for c in cfgs]
    res = run_batch(sc, cfgs, [tmp_path / f"r{q}" for q in range(3)])
    assert res.exit_code == 0
    seen = set()
    for q, cfg in enumerate(cfgs):
        rows = list(csv.DictReader(open(tmp_path / f"r{q}" / "metrics.csv")))
        hist = load_genomes(tmp_path / f"r{q}")
        world = sc.world(cfg)
        by_step = dict(zip(hist["steps"].tolist(), hist["genomes"], strict=True))
        assert [int(r["step"]) for r in rows] == [30, 60, 90]
        for r in rows:
            div, dist = diversity(by_step[int(r["step"])], world.lower, world.upper)
            assert float(r["diversity"]) == div and float(r["pairwise_distance"]) == dist
            seen.add(r["diversity"])
    assert len(seen) == 9  # three replicates, three rows each: no two alike


def test_rooms_do_not_talk_to_each_other():
    sc, cfgs = _cfgs(
        "phototaxis",
        [1, 2, 3, 4],
        **{"sensors.ir.noise_sd": 0.0, "sensors.light.noise_sd": 0.0, "exchange.rate": 1.0},
    )
    batch = build_batch(sc, cfgs)
    w, n = batch.world, batch.n
    views = [Replicate(batch, q) for q in range(batch.k)]
    x0, y0, x1, y1 = batch.arena.bounds
    pairs = 0
    for _ in range(150):
        w.step()
        split_step(batch)
        ints, _ = w.receptions.rows()
        assert np.array_equal(ints[:, 1] // n, ints[:, 2] // n)  # sender and receiver
        pairs += len(ints)
        assert list(batch.counts.sum(axis=0)) == [w.step_sent, w.step_heard, w.step_accepted]
        for v in views:  # every robot stays in its own room
            p = v.pos
            assert p[:, 0].min() > x0 and p[:, 0].max() < x1
            assert p[:, 1].min() > y0 and p[:, 1].max() < y1
    assert pairs > 0
    assert list(batch.totals.sum(axis=0)) == [w.total_sent, w.total_heard, w.total_accepted]
    # room 0 senses the same whatever the robots of the other rooms do
    rng = np.random.default_rng(0)
    w.sensors.sense(w.robot_arrays, w.scene, rng)
    before = (w.ir[:n].copy(), w.light[:n].copy())
    w.pos[n:] = w.pos[n:][rng.permutation(3 * n)]  # shuffle the other rooms' robots
    w._after_physics()
    w.sensors.sense(w.robot_arrays, w.scene, rng)
    assert np.array_equal(w.ir[:n], before[0]) and np.array_equal(w.light[:n], before[1])
    # and it senses what the unbatched world senses at the same poses (room 0 is at the
    # origin; its walls are static walls of the shared arena, equal to rounding)
    alone = sc.world(cfgs[0])
    alone.pos[:] = w.pos[:n]
    alone.heading[:] = w.heading[:n]
    alone._after_physics()
    alone.sensors.sense(alone.robot_arrays, alone.scene, rng)
    assert np.allclose(alone.ir, before[0], atol=1e-9)
    assert np.allclose(alone.light, before[1], atol=1e-12)


def test_batch_refuses_what_it_cannot_run(tmp_path):
    sc, cfgs = _cfgs("foraging", [1, 2])
    with pytest.raises(ConfigError, match="processes"):
        run_batch(sc, cfgs, [tmp_path / "x", tmp_path / "y"])
    assert not (tmp_path / "x").exists()
    # optional processes: survival on food cannot batch, survival with stations can
    from embodied.batch import check_batchable
    from scenarios.survival import FOOD

    sc, cfgs = _cfgs("survival", [1, 2], **FOOD)
    with pytest.raises(ConfigError, match="processes"):
        check_batchable(sc, cfgs)
    check_batchable(*_cfgs("survival", [1, 2]))
    sc, cfgs = _cfgs("phototaxis", [1, 2])
    other = sc.config({"run.seed": 2, "robots.count": 10})
    with pytest.raises(ConfigError, match="differ only in run.seed"):
        run_batch(sc, [cfgs[0], other], [tmp_path / "x", tmp_path / "y"])


@pytest.mark.parametrize(
    ("args", "field"),
    [
        (["phototaxis", "--seeds", "4", "--batch", "0"], "--batch = 0"),
        (["phototaxis", "--seeds", "4", "--batch", "3"], "a divisor of --seeds"),
        (["foraging", "--seeds", "2", "--batch", "2"], "processes cannot batch"),
        (["phototaxis", "--seeds", "2", "--batch", "2", "--backend", "ray"], "--backend ray"),
    ],
)
def test_sweep_refuses_bad_batch_in_one_line(tmp_path, capsys, args, field):
    out = tmp_path / "sweep"
    assert main(["sweep", *args, "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and field in err[0]
    assert not out.exists()


def test_sweep_batch_writes_one_folder_per_replicate_and_continues(tmp_path, capsys):
    out = tmp_path / "sweep"
    args = ["sweep", "navigation", "--seeds", "4", "--batch", "2", "--steps", "60"]
    assert main([*args, "--out", str(out), "--workers", "1", "--quiet"]) == 0
    plan = json.loads((out / "sweep.json").read_text())
    assert plan["batch"] == 2
    for run in plan["runs"]:
        s = json.loads((out / run["folder"] / "summary.json").read_text())
        assert s["status"] == "completed" and s["robots"] == 10 and s["steps"] == 60
        doc = json.loads((out / run["folder"] / "config.json").read_text())
        seed = get_scenario("navigation").config({"run.seed": run["seed"]}).run.seed
        assert doc["seed"] == seed and doc["batch"]["index"] == run["replicate"] % 2
    before = (out / "runs" / "c000-r000" / "metrics.csv").read_bytes()
    assert main([*args, "--out", str(out), "--workers", "1", "--quiet"]) == 0  # all done
    assert (out / "runs" / "c000-r000" / "metrics.csv").read_bytes() == before


def test_sweep_progress_counts_a_batch_s_replicates_as_running_together(tmp_path, capsys):
    """One worker steps a batch's replicates at once: with two batches of two, two runs
    are running and two queued (it said one running and three queued)."""
    args = ["sweep", "phototaxis", "--seeds", "4", "--batch", "2", "--steps", "30"]
    assert main([*args, "--robots", "4", "--workers", "1", "--out", str(tmp_path / "s")]) == 0
    lines = [ln for ln in capsys.readouterr().err.splitlines() if ln.startswith("sweep: ")]
    assert lines[0].startswith("sweep: 0/4 done, 2 running, 2 queued, 0 failed")
    assert lines[1].startswith("sweep: 2/4 done, 2 running, 0 failed")


def test_recorders_shown_only_due_steps_write_what_they_write_seeing_every_step(tmp_path):
    sc, cfgs = _cfgs("wandering", [1, 2, 3], steps=90, **{"record.every": 7})
    out = {}
    for lazy in (True, False):
        batch = build_batch(sc, cfgs)
        recs = [Recorder(RunFolder(tmp_path / f"{lazy}{q}"), c) for q, c in enumerate(cfgs)]
        obs = ReplicateObservers(batch, [[r] for r in recs])
        obs._lazy = lazy
        batch.world.attach(obs)
        batch.world.run(90)  # on_start, 90 steps, on_end
        for q, r in enumerate(recs):
            r.close()
            out[lazy, q] = [(tmp_path / f"{lazy}{q}" / f).read_bytes() for f in FILES]
    for q in range(3):
        assert out[True, q] == out[False, q]


@pytest.mark.parametrize("clock", ["global", "robot"])
def test_medea_batches_with_its_clock_and_counts_per_room(clock):
    sc, cfgs = _cfgs("survival", [1, 2, 3], **{"exchange.medea.clock": clock})
    batch = build_batch(sc, cfgs)
    w, n = batch.world, batch.n
    for _ in range(500):  # past a generation boundary of the global clock (400 steps)
        w.step()
        split_step(batch)
        ints, _ = w.receptions.rows()
        assert np.array_equal(ints[:, 1] // n, ints[:, 2] // n)
        assert list(batch.counts.sum(axis=0)) == [w.step_sent, w.step_heard, w.step_accepted]
    assert (batch.totals[:, 2] > 0).all()  # every room stored genomes


def test_no_room_senses_another_room_s_stations():
    """The station sensor needs no line of sight: rooms lie further apart than it reaches,
    so every robot anywhere in its room has its own room's stations nearest and no other
    room's within reach (a room whose stations are all dark senses none)."""
    sc, cfgs = _cfgs("survival", [1, 2, 3, 4])
    batch = build_batch(sc, cfgs)
    reach = cfgs[0].sensors.station.range
    centres = batch.world.floor.station_center
    per = len(centres) // len(cfgs)
    side = cfgs[0].task.side
    g = np.linspace(0.0, side, 21)
    floor = np.stack(np.meshgrid(g, g), -1).reshape(-1, 2)
    for q, shift in enumerate(batch.offsets):
        others = np.delete(centres, np.s_[q * per : (q + 1) * per], axis=0)
        d = np.linalg.norm((floor + shift)[:, None, :] - others[None], axis=-1)
        assert d.min() > reach


def test_a_replicate_sees_its_own_stations():
    """Per-station arrays and station numbers of a replicate are its room's: the survival
    evaluator's fraction of stations lit is each room's own (it was every room's mean)."""
    over = {"task.station_reserve": 20.0, "task.station_regrow": 2.0, "energy.initial": 0.3}
    sc, cfgs = _cfgs("survival", [1, 2], **over)
    batch = build_batch(sc, cfgs)
    w = batch.world
    per = w.floor.n_stations // 2
    views = [Replicate(batch, q) for q in range(2)]
    evs = [sc.evaluator(c) for c in cfgs]
    for _ in range(60):
        w.step()
        split_step(batch)
        for v, ev in zip(views, evs, strict=True):
            ev.step(v)
    for q, v in enumerate(views):
        np.testing.assert_array_equal(v.station_reserve, w.station_reserve[q * per : (q + 1) * per])
        assert len(v.station_load) == per
        assert ((v.station >= -1) & (v.station < per)).all()
        assert ((v.charging_slot >= -1) & (v.charging_slot < per)).all()
    rows = [ev.row(v)["external_stations_lit"] for v, ev in zip(views, evs, strict=True)]
    lit = [(w.station_reserve[q * per : (q + 1) * per] > 0).mean() for q in range(2)]
    assert rows[0] != rows[1] and lit[0] != lit[1]

"""The recorder's files: genomes.npz grows one snapshot at a time without keeping earlier
ones in memory; receptions.csv is written in chunks without work for the garbage collector."""

from __future__ import annotations

import csv
import gc
import tracemalloc

import numpy as np
import pytest

from embodied import Arena, build_config, record
from embodied.config import ConfigError
from embodied.record import Recorder, RunFolder, _rewrite_genomes
from embodied.world import World


class _Copies:
    def __init__(self) -> None:
        self.steps: list[int] = []
        self.genomes: list[np.ndarray] = []

    def on_start(self, world: World) -> None:
        self.on_step(world)

    def on_step(self, world: World) -> None:
        self.steps.append(world.step_index)
        self.genomes.append(world.genome.copy())

    def on_end(self, world: World) -> None:
        pass


def _world(n: int, steps: int) -> World:
    cfg = build_config(
        {
            "robots.count": n,
            "run.steps": steps,
            "record.genomes_every": 1,
            "exchange.rate": 1.0,
            "exchange.range": 0.3,
        }
    )
    return World(cfg, Arena.rectangle(1.5, 1.5))


def test_every_snapshot_is_on_disk_in_order(tmp_path):
    world = _world(20, 12)
    rec = Recorder(RunFolder(tmp_path / "run"), world.cfg)
    copies = _Copies()
    world.attach(rec)
    world.attach(copies)
    world.run(12)
    with np.load(tmp_path / "run" / "genomes.npz") as g:
        assert g["steps"].tolist() == copies.steps == list(range(13))
        np.testing.assert_array_equal(g["genomes"], np.stack(copies.genomes))
        assert g["founders"].shape == g["sources"].shape == g["times"].shape
        assert g["founders"].shape == (13, *world.genome.shape)
        np.testing.assert_array_equal(g["sources"][-1], world.gene_source)
        assert (g["sources"][-1] >= 0).any(), "no gene moved; the lineage check is empty"


def test_keep_cuts_back_to_a_prefix_and_refuses_a_short_file(tmp_path):
    world = _world(10, 5)
    rec = Recorder(RunFolder(tmp_path / "run"), world.cfg)
    world.attach(rec)
    world.run(5)
    path = tmp_path / "run" / "genomes.npz"
    with np.load(path) as g:
        full = {k: g[k] for k in g.files}
    _rewrite_genomes(path, 3)
    with np.load(path) as g:
        assert g["steps"].tolist() == [0, 1, 2]
        np.testing.assert_array_equal(g["genomes"], full["genomes"][:3])
        np.testing.assert_array_equal(g["times"], full["times"][:3])
    with pytest.raises(ConfigError, match="genomes.npz"):
        _rewrite_genomes(path, 4)
    with np.load(path) as g:
        assert g["steps"].tolist() == [0, 1, 2], "a refused rewrite must leave the file"
    assert not path.with_name("genomes.tmp.npz").exists()


def test_writing_a_snapshot_holds_one_snapshot_not_all(tmp_path, monkeypatch):
    monkeypatch.setattr(record, "_CHUNK", 4096)
    world = _world(200, 30)
    rec = Recorder(RunFolder(tmp_path / "run"), world.cfg)
    world.attach(rec)
    rec.on_start(world)
    one = world.genome.nbytes * 4
    for _ in range(20):
        world.step()
    tracemalloc.start()
    world.step()
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    assert peak < 3 * one, (peak, one)


class _Logged:
    """Copies of every reception row the world logged, for comparison with the file."""

    def __init__(self) -> None:
        self.ints: list[np.ndarray] = []
        self.floats: list[np.ndarray] = []

    def on_start(self, world: World) -> None:
        pass

    def on_step(self, world: World) -> None:
        ints, floats = world.receptions.rows()
        self.ints.append(ints.copy())
        self.floats.append(floats.copy())

    def on_end(self, world: World) -> None:
        pass


def test_receptions_rows_match_the_log_across_chunks_and_skip_the_collector(tmp_path, monkeypatch):
    monkeypatch.setattr(record, "_ROWS_PER_WRITE", 7)
    world = _world(60, 40)
    rec = Recorder(RunFolder(tmp_path / "run"), world.cfg)
    logged = _Logged()
    world.attach(rec)
    world.attach(logged)
    rec.on_start(world)
    for _ in range(40):
        world.step()
    ints, floats = np.concatenate(logged.ints), np.concatenate(logged.floats)
    assert len(ints) > 3 * 7, "too few receptions to cross chunk boundaries"
    collections = []
    gc.collect()
    gc.callbacks.append(lambda phase, info: collections.append(phase))
    try:
        rec.flush()
    finally:
        gc.callbacks.pop()
    assert collections == [], "formatting the rows set off the garbage collector"
    rec.close()
    lines = (tmp_path / "run" / "receptions.csv").read_text().splitlines()
    expected = [
        record._RECEPTION_ROW.rstrip("\n") % (*i[:4], *f[:3], i[4], *f[3:])
        for i, f in zip(ints.tolist(), floats.tolist(), strict=True)
    ]
    assert lines[1:] == expected


def test_accepted_mode_drops_hearings_a_protocol_logged_as_rejected(tmp_path):
    world = _world(40, 30)
    rec = Recorder(RunFolder(tmp_path / "run"), world.cfg)
    rec.on_start(world)
    kept = []
    rejected = 0
    for _ in range(30):
        world.step()
        ints, _ = world.receptions.rows()
        if len(ints) >= 2:
            # as a protocol that logs every hearing would: one row not accepted
            ints[0, 4] = 0
            world.step_accepted = len(ints) - 1
            rejected += 1
        kept.extend(tuple(r[:3]) for r in ints[ints[:, 4] == 1].tolist())
        rec.on_step(world)
    rec.flush()
    rec.close()
    assert rejected > 3 and kept
    with open(tmp_path / "run" / "receptions.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    assert all(r["accepted"] == "1" for r in rows)
    assert [(int(r["step"]), int(r["sender"]), int(r["receiver"])) for r in rows] == kept

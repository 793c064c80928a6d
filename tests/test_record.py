"""The recorder's files: genomes.npy grows one record per snapshot, never rewriting the
earlier ones or keeping them in memory; receptions.csv is written in chunks without work
for the garbage collector."""

from __future__ import annotations

import csv
import errno
import gc
import os
import tracemalloc

import numpy as np
import pytest

from embodied import Arena, build_config, record
from embodied.config import ConfigError
from embodied.record import Recorder, RunFolder
from embodied.snapshots import SnapshotFile, convert_npz, load_genomes, snapshot_dtype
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
    for g in (np.load(tmp_path / "run" / "genomes.npy"), load_genomes(tmp_path / "run", True)):
        assert g["steps"].tolist() == copies.steps == list(range(13))
        np.testing.assert_array_equal(g["genomes"], np.stack(copies.genomes))
        assert g["founders"].shape == g["sources"].shape == g["times"].shape
        assert g["founders"].shape == (13, *world.genome.shape)
        np.testing.assert_array_equal(g["sources"][-1], world.gene_source)
        assert (g["sources"][-1] >= 0).any(), "no gene moved; the lineage check is empty"


def _recorded(folder, n: int, steps: int) -> World:
    """A finished run of ``steps`` steps recorded into ``folder``, files closed."""
    world = _world(n, steps)
    rec = Recorder(RunFolder(folder), world.cfg)
    world.attach(rec)
    world.run(steps)
    rec.close()
    return world


def test_keep_cuts_back_to_a_prefix_and_refuses_a_short_or_foreign_file(tmp_path):
    _recorded(tmp_path / "run", 10, 5)
    path = tmp_path / "run" / "genomes.npy"
    full = np.load(path)
    snaps = SnapshotFile(path)
    snaps.keep(3, 2)
    snaps.close()
    g = np.load(path)
    assert g["steps"].tolist() == [0, 1, 2]
    np.testing.assert_array_equal(g["genomes"], full["genomes"][:3])
    np.testing.assert_array_equal(g["times"], full["times"][:3])
    assert path.stat().st_size == 256 + 3 * g.dtype.itemsize
    for count, last in ((4, 3), (3, 5)):
        snaps = SnapshotFile(path)
        with pytest.raises(ConfigError, match="genomes.npy"):
            snaps.keep(count, last)
        snaps.close()
        assert np.load(path)["steps"].tolist() == [0, 1, 2], "a refused cut must leave the file"
    np.save(tmp_path / "plain.npy", np.zeros(3))
    with pytest.raises(ConfigError, match="genomes.npy.*a file of genome snapshots"):
        SnapshotFile(tmp_path / "plain.npy")


def test_a_snapshot_writes_one_record_however_many_came_before(tmp_path, monkeypatch):
    dtype = snapshot_dtype(30, 7)
    snaps = SnapshotFile(tmp_path / "genomes.npy", dtype)
    written: list[int] = []
    real = snaps._f

    class Counting:
        def __getattr__(self, name):
            return getattr(real, name)

        def write(self, data):
            written[-1] += memoryview(data).nbytes
            return real.write(data)

    monkeypatch.setattr(snaps, "_f", Counting())
    ones = np.ones((30, 7))
    for k in range(200):
        written.append(0)
        snaps.append(k, ones * k, ones, -ones, ones * k)
    snaps.close()
    # the record, then the header: the same at the 200th snapshot as at the first
    assert set(written) == {dtype.itemsize + 256}
    g = np.load(tmp_path / "genomes.npy", mmap_mode="r")
    assert g["steps"].tolist() == list(range(200))
    assert g["genomes"][150, 0, 0] == 150.0 and g["sources"][7, 3, 2] == -1


def test_a_record_cut_short_by_a_crash_is_ignored_and_then_overwritten(tmp_path):
    path = tmp_path / "genomes.npy"
    snaps = SnapshotFile(path, snapshot_dtype(4, 3))
    z = np.zeros((4, 3))
    for k in range(3):
        snaps.append(k, z + k, z, z, z)
    snaps.close()
    with open(path, "ab") as f:  # a record whose header update never happened
        f.write(b"\x7f" * 100)
    assert np.load(path)["steps"].tolist() == [0, 1, 2]
    snaps = SnapshotFile(path)
    snaps.append(3, z + 3, z, z, z)
    snaps.close()
    g = np.load(path)
    assert g["steps"].tolist() == [0, 1, 2, 3]
    assert (g["genomes"][3] == 3.0).all()
    with open(path, "r+b") as f:  # a header that counts a record the disk never got
        f.truncate(path.stat().st_size - 10)
    assert SnapshotFile(path).count == 3


def test_genomes_npz_of_an_older_run_converts_to_the_same_records(tmp_path):
    _recorded(tmp_path / "run", 10, 6)
    new = np.load(tmp_path / "run" / "genomes.npy")
    old = {name: np.ascontiguousarray(new[name]) for name in new.dtype.names}
    old["founders"] = old["founders"].astype(np.int32)
    np.savez(tmp_path / "genomes.npz", **old)
    convert_npz(tmp_path / "genomes.npz", tmp_path / "converted.npy")
    assert (tmp_path / "converted.npy").read_bytes() == (
        tmp_path / "run" / "genomes.npy"
    ).read_bytes()
    legacy = tmp_path / "legacy"
    legacy.mkdir()
    (tmp_path / "genomes.npz").rename(legacy / "genomes.npz")
    g = load_genomes(legacy)
    np.testing.assert_array_equal(g["genomes"], old["genomes"])
    with pytest.raises(ConfigError, match="genomes"):
        load_genomes(tmp_path / "nowhere")


def test_writing_a_snapshot_holds_one_snapshot_not_all(tmp_path):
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


def _logged_run(tmp_path, n: int, steps: int) -> tuple[Recorder, _Logged]:
    """A recorder and a copy of every reception row, after ``steps`` steps of ``n`` robots
    (no metrics row yet: every reception still waits to be written)."""
    world = _world(n, steps)
    rec = Recorder(RunFolder(tmp_path / "run"), world.cfg)
    logged = _Logged()
    world.attach(rec)
    world.attach(logged)
    rec.on_start(world)
    for _ in range(steps):
        world.step()
    return rec, logged


def _expected_lines(logged: _Logged) -> list[str]:
    """receptions.csv's data lines for the rows ``logged`` copied."""
    ints, floats = np.concatenate(logged.ints), np.concatenate(logged.floats)
    return [
        record._RECEPTION_ROW.rstrip("\n") % (*i[:4], *f[:3], i[4], *f[3:])
        for i, f in zip(ints.tolist(), floats.tolist(), strict=True)
    ]


def test_receptions_rows_match_the_log_across_chunks_and_skip_the_collector(tmp_path, monkeypatch):
    monkeypatch.setattr(record, "_ROWS_PER_WRITE", 7)
    rec, logged = _logged_run(tmp_path, 60, 40)
    expected = _expected_lines(logged)
    assert len(expected) > 3 * 7, "too few receptions to cross chunk boundaries"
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
    assert lines[1:] == expected


def test_receptions_reach_the_file_every_ten_rows_or_once_enough_wait(tmp_path, monkeypatch):
    cfg = _world(20, 400).cfg.replace(**{"record.every": 5})
    world = World(cfg, Arena.rectangle(1.5, 1.5))
    rec = Recorder(RunFolder(tmp_path / "run"), world.cfg)
    path = tmp_path / "run" / "receptions.csv"
    world.attach(rec)
    rec.on_start(world)

    def rows_on_disk() -> int:
        return len(path.read_text().splitlines()) - 1

    for _ in range(45):  # nine metrics rows: every reception still waits
        world.step()
    assert rec._rec_rows > 0 and rows_on_disk() == 0
    assert len((tmp_path / "run" / "metrics.csv").read_text().splitlines()) == 10  # flushed
    for _ in range(5):  # the tenth row writes them all
        world.step()
    assert rec._rec_rows == 0 and rows_on_disk() > 0
    monkeypatch.setattr(record, "_ROWS_PER_WRITE", 3)
    before = rows_on_disk()
    while rows_on_disk() == before:  # three or more wait: written at once, no row needed
        world.step()
    assert world.step_index < 55 and rec._rec_rows == 0 and rows_on_disk() >= before + 3
    monkeypatch.setattr(record, "_ROWS_PER_WRITE", 4096)
    world.step()
    waiting = rec._rec_rows
    rec.sync()  # a checkpoint writes everything first
    assert waiting > 0 and rec._rec_rows == 0 and rows_on_disk() > before + 3 + waiting - 1
    rec.close()


def test_a_row_file_cuts_a_write_the_disk_stopped_back_to_where_it_began(tmp_path, monkeypatch):
    path = tmp_path / "rows.csv"
    f = record.RowFile(path)
    f.write("a,b\n1,2\n")
    real = os.pwrite

    def short(fd, data, offset):  # a part of the block lands, then the limit
        if len(data) > 4:
            return real(fd, bytes(data[:4]), offset)
        raise OSError(errno.EFBIG, "File too large")

    monkeypatch.setattr(os, "pwrite", short)
    with pytest.raises(OSError):
        f.write("3,4\n5,6\n")
    monkeypatch.setattr(os, "pwrite", real)
    assert path.read_bytes() == b"a,b\n1,2\n" and f.size == 8
    f.write("7,8\n")
    f.close()
    assert path.read_bytes() == b"a,b\n1,2\n7,8\n"
    g = record.RowFile(path, keep=8)  # a resume: cut back to a checkpoint's size
    g.write("9,9\n")
    g.close()
    assert path.read_bytes() == b"a,b\n1,2\n9,9\n"


def test_a_failed_write_leaves_whole_rows_and_a_retry_writes_each_row_once(tmp_path, monkeypatch):
    rec, logged = _logged_run(tmp_path, 40, 60)
    assert rec._rec_rows > 3 * 7  # all still waiting
    monkeypatch.setattr(record, "_ROWS_PER_WRITE", 7)  # several chunks for this write
    path = tmp_path / "run" / "receptions.csv"
    before = path.read_bytes()
    real, calls = os.pwrite, []

    def full_disk(fd, data, offset):  # the third chunk gets half way, then the disk is full
        calls.append(len(data))
        if len(calls) == 3:
            real(fd, bytes(data[: len(data) // 2]), offset)
            raise OSError(errno.ENOSPC, "No space left on device")
        return real(fd, data, offset)

    monkeypatch.setattr(os, "pwrite", full_disk)
    with pytest.raises(OSError):
        rec.flush()
    assert path.read_bytes() == before  # all of this write's rows or none
    assert rec._receptions.size == len(before)
    monkeypatch.setattr(os, "pwrite", real)
    rec.flush()  # room again: the rows that waited, each once
    rec.close()
    expected = _expected_lines(logged)
    lines = path.read_text().splitlines()
    assert len(expected) > 3 * 7 and lines[1:] == expected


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


def test_a_checkpoint_does_not_grow_with_the_length_of_the_run(tmp_path):
    """The recorder keeps the first and last rows only, not every row, in memory and in
    each checkpoint (2,000 rows were 272 kB per checkpoint)."""
    from embodied.checkpoint import read_checkpoint
    from embodied.runner import RunOptions, run_scenario
    from embodied.scenario import get_scenario

    sc = get_scenario("phototaxis")
    sizes = {}
    for steps in (200, 2000):
        cfg = sc.config(
            {"run.steps": steps, "robots.count": 6, "record.every": 10, "record.genomes_every": 50}
        )
        out = tmp_path / f"r{steps}"
        res = run_scenario(sc, cfg, RunOptions(out=out, no_rrd=True, quiet=True))
        _, data = read_checkpoint(out / "checkpoint.pkl")
        sizes[steps] = len(data)
        rows = (out / "metrics.csv").read_text().splitlines()
        assert len(rows) == 1 + steps // 10
        # the summary still has the first and last rows
        assert res.summary["first_interval"]["step"] == 10
        assert res.summary["last_interval"]["step"] == steps
    assert abs(sizes[2000] - sizes[200]) < 200, sizes  # ten times the rows and snapshots

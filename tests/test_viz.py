"""The rerun layer: what a recording holds, read back with rerun's own reader."""

from __future__ import annotations

import struct
import subprocess
import sys
import time
from collections import Counter
from pathlib import Path

import numpy as np
import pytest

from embodied.scenario import get_scenario
from tests.conftest import make_world

rr = pytest.importorskip("rerun")

from viz.cli import snapshot, view_main  # noqa: E402
from viz.logger import GREY, RerunLogger, colormap, floor_image, lineage_colors, serve_web  # noqa: E402
from viz.procs import ViewerUnavailable  # noqa: E402


class PositionTap:
    """Keeps the world's robot positions at every step the logger draws a frame."""

    def __init__(self, every: int) -> None:
        self.every = every
        self.pos: dict[int, np.ndarray] = {}

    def on_start(self, world):
        self.pos[world.step_index] = world.pos.copy()

    def on_step(self, world):
        if world.step_index % self.every == 0:
            self.pos[world.step_index] = world.pos.copy()

    def on_end(self, world):
        pass


def _chunks(path: Path):
    return rr.chunk.RrdReader(str(path)).stream().to_chunks()


def test_recording_holds_the_entities_and_the_world_positions(tmp_path):
    w = make_world(
        12,
        **{
            "run.seed": 2,
            "viz.every": 5,
            "record.every": 20,
            "exchange.rate": 0.8,
            "exchange.range": 0.3,
        },
    )
    path = tmp_path / "run.rrd"
    logger = RerunLogger(w, path=path)
    tap = PositionTap(5)
    w.attach(logger)
    w.attach(tap)
    w.run(100)
    chunks = _chunks(path)
    rows = Counter()
    for ch in chunks:
        rows[str(ch.entity_path)] += ch.num_rows
    for entity in (
        "/arena/walls",
        "/arena/robots",
        "/arena/transfers",
        "/metrics/performance/mean",
        "/metrics/genes/accepted",
        "/metrics/diversity",
    ):
        assert entity in rows, entity
    # frames at steps 0, 5, ..., 100 plus the static rows of constant components (the
    # disks' radii and labels, the heading marks' colour)
    assert rows["/arena/robots"] == 21 + 2
    assert "/arena/headings" not in rows  # the marks are on the robots' entity
    assert rows["/metrics/performance/mean"] == 5 + 1  # and its static name and colour
    seen = 0
    for ch in chunks:
        if str(ch.entity_path) != "/arena/robots":
            continue
        d = ch.to_record_batch().to_pydict()
        if "step" not in d or "Points2D:positions" not in d:
            continue
        for step, positions in zip(d["step"], d["Points2D:positions"], strict=True):
            got = np.array(positions, dtype=np.float64)
            expect = tap.pos[step].copy()
            expect[:, 1] *= -1  # the 2D view is y-down
            np.testing.assert_allclose(got, expect, atol=1e-6)
            seen += 1
    assert seen == 21
    assert w.total_accepted > 0


class FrameTap:
    """What a frame at each logged step should draw: positions, heading arrows, colours
    and the gene transfers accepted since the previous frame."""

    def __init__(self, every: int, radius: float) -> None:
        self.every, self.r = every, radius
        self.frames: dict[int, dict] = {}
        self._pairs: list = []

    def _keep(self, world):
        pairs = np.concatenate(self._pairs) if self._pairs else np.zeros((0, 2), int)
        self._pairs = []
        colours = colormap(world.performance)
        colours[~world.alive] = GREY
        self.frames[world.step_index] = {
            "pairs": pairs,
            "pos": world.pos * (1, -1),
            "heading": world.heading_cs * (self.r, -self.r),
            "colours": colours,
            "from": world.pos[pairs[:, 0]] * (1, -1),
            "to": world.pos[pairs[:, 1]] * (1, -1),
        }

    def on_start(self, world):
        self._keep(world)

    def on_step(self, world):
        ints, _ = world.receptions.rows()
        self._pairs.append(ints[ints[:, 4] == 1][:, 1:3].copy())
        if world.step_index % self.every == 0:
            self._keep(world)

    def on_end(self, world):
        if world.step_index % self.every:  # the logger's last frame
            self._keep(world)


def _by_step(path: Path) -> dict[str, dict[int, dict]]:
    """A recording's cells: entity -> step -> component -> value (rerun's row ids left out)."""
    got: dict[str, dict[int, dict]] = {}
    for ch in _chunks(path):
        d = ch.to_record_batch().to_pydict()
        if "step" not in d:
            continue
        for i, step in enumerate(d["step"]):
            row = got.setdefault(str(ch.entity_path), {}).setdefault(step, {})
            row.update(
                {k: v[i] for k, v in d.items() if v[i] is not None and not k.startswith("rerun.")}
            )
    return got


def _arrows(cell: dict) -> tuple[np.ndarray, np.ndarray]:
    origins = np.array(cell.get("Arrows2D:origins", []), dtype=float).reshape(-1, 2)
    vectors = np.array(cell.get("Arrows2D:vectors", []), dtype=float).reshape(-1, 2)
    return origins, origins + vectors


def test_a_live_viewer_gets_a_few_frames_a_second_and_every_transfer(tmp_path, monkeypatch):
    """The live stream is thinned by the wall clock (``LIVE_FPS``), the file keeps every
    frame. A second file stands in for the viewer, and a clock that moves 10 ms a frame
    for the wall: at 30 frames a second every fourth frame goes live, and the last."""
    monkeypatch.setattr(RerunLogger, "LIVE_FPS", 30.0)
    w = make_world(
        10, **{"run.seed": 4, "viz.every": 3, "exchange.rate": 0.9, "exchange.range": 0.4}
    )
    path, live_path = tmp_path / "run.rrd", tmp_path / "live.rrd"
    logger = RerunLogger(w, path=path)
    logger.live = live = rr.RecordingStream("embodied-test", recording_id="live")
    live.set_sinks(rr.FileSink(str(live_path)))
    logger._streams.append(live)
    logger.batch = 7  # kept frames fall at different places in each batch
    logger._buffers(w.n)
    ticks = iter(range(10_000))
    logger._clock = lambda: 0.01 * next(ticks)
    tap = FrameTap(3, w.cfg.robot.radius)
    w.attach(logger)
    w.attach(tap)
    w.run(100)
    live.disconnect()
    steps = sorted(tap.frames)
    kept = [steps[i] for i in range(0, len(steps), 4)] + [steps[-1]]
    assert len(steps) == 35 and kept[-2:] == [96, 100]
    for ch in _chunks(live_path):  # each live frame's disks and marks in one chunk
        if str(ch.entity_path) == "/arena/robots" and "step" in ch.to_record_batch().to_pydict():
            names = set(ch.to_record_batch().schema.names)
            assert {"Points2D:positions", "Arrows2D:vectors"} <= names, names
    file, live = _by_step(path), _by_step(live_path)
    assert sorted(file["/arena/robots"]) == steps
    assert sorted(live["/arena/robots"]) == kept
    for name in ("/metrics/performance/mean", "/metrics/diversity"):
        assert live[name] == file[name]  # every series point
    since, total = [], 0
    for step in steps:
        since.append(tap.frames[step]["pairs"])
        if step not in kept:
            continue
        want = tap.frames[step]
        assert live["/arena/robots"][step] == file["/arena/robots"][step]
        pairs = np.concatenate(since)
        since = []
        origins, ends = _arrows(live["/arena/transfers"][step])
        np.testing.assert_allclose(origins, want["pos"][pairs[:, 0]], atol=1e-6)
        np.testing.assert_allclose(ends, want["pos"][pairs[:, 1]], atol=1e-6)
        total += len(origins)
    assert total == sum(len(_arrows(c)[0]) for c in file["/arena/transfers"].values()) > 10


def test_each_frame_draws_its_own_steps_state_across_sends(tmp_path):
    """Frames are buffered and turned into rerun's columns a batch at a time; each
    frame must still show its own step, whichever batch it fell in (a batch of 7 frames
    and a last, partial one here)."""
    w = make_world(
        10, **{"run.seed": 4, "viz.every": 3, "exchange.rate": 0.9, "exchange.range": 0.4}
    )
    w.alive[2] = False
    path = tmp_path / "run.rrd"
    logger = RerunLogger(w, path=path)
    logger.batch = 7
    logger._buffers(w.n)
    tap = FrameTap(3, w.cfg.robot.radius)
    w.attach(logger)
    w.attach(tap)
    w.run(100)
    got = _by_step(path)
    steps = sorted(tap.frames)
    assert sorted(got["/arena/robots"]) == steps and len(steps) == 35
    transfers = 0
    for step in steps:
        want, robots = tap.frames[step], got["/arena/robots"][step]
        np.testing.assert_allclose(robots["Points2D:positions"], want["pos"], atol=1e-6)
        assert np.array(robots["Points2D:colors"], dtype=np.uint32).tolist() == [
            int.from_bytes(bytes(c), "big") for c in want["colours"]
        ]
        # the heading marks: one chunk with the disks, so a viewer never shows one without
        # the other
        np.testing.assert_allclose(robots["Arrows2D:origins"], want["pos"], atol=1e-6)
        np.testing.assert_allclose(robots["Arrows2D:vectors"], want["heading"], atol=1e-6)
        origins, ends = _arrows(got["/arena/transfers"][step])
        np.testing.assert_allclose(origins, want["from"], atol=1e-6)
        np.testing.assert_allclose(ends, want["to"], atol=1e-6)
        transfers += len(origins)
    assert transfers > 10


def test_colour_modes():
    c = colormap(np.array([0.0, 0.5, 1.0, np.nan]))
    assert c.shape == (4, 4) and c.dtype == np.uint8 and (c[:, 3] == 255).all()
    founders = np.array([[1, 1, 2], [3, 2, 3], [1, 1, 2]])
    lc = lineage_colors(founders)
    assert (lc[0] == lc[2]).all() and not (lc[0] == lc[1]).all()
    for mode in ("battery", "lineage", "performance"):
        w = make_world(6, **{"viz.color_by": mode})
        w.battery[:] = np.linspace(0.0, 1.0, 6) * w.cfg.energy.capacity
        w.performance[:] = np.linspace(0.0, 1.0, 6)[::-1]
        w.alive[5] = False
        c = _frame_colours(RerunLogger(w, path=Path("/dev/null")), w)
        assert c.shape == (6, 4) and (c[5] == GREY).all() and not (c[:5] == GREY).all(axis=1).any()
        if mode == "battery":
            np.testing.assert_array_equal(c[:5], colormap(np.linspace(0.0, 1.0, 6)[:5]))
        elif mode == "performance":
            np.testing.assert_array_equal(c[:5], colormap(np.linspace(0.0, 1.0, 6)[::-1][:5]))


def _frame_colours(logger: RerunLogger, w) -> np.ndarray:
    """The robots' colours in the frame the logger buffers of ``w`` now."""
    logger._frame(w)
    return logger._robot_columns(slice(0, logger._k))[2][-w.n :]


def test_lineage_colours_of_odneat_genomes_follow_their_founder():
    from embodied import Arena, World, build_config

    over = {"robots.count": 4, "controller.kind": "neat", "exchange.protocol": "odneat"}
    cfg = build_config({**over, "controller.inputs": ["ir"], "viz.color_by": "lineage"})
    w = World(cfg, Arena.rectangle(1.5, 1.5))
    w.gene_founder[1] = 0  # robot 1's genome descends from robot 0's (odNEAT fills the row)
    c = _frame_colours(RerunLogger(w, path=Path("/dev/null")), w)
    assert (c[0] == c[1]).all() and not (c[0] == c[2]).all()
    assert w.genome_kind.lineage(w.gene_founder).shape == (4, 1)


def _png_size(path: Path) -> tuple[int, int]:
    data = path.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    return struct.unpack(">II", data[16:24])


def _toast(png: Path) -> bool:
    """Whether rerun's grey notification box covers the top right of a snapshot."""
    image = pytest.importorskip("matplotlib.image")
    a = (image.imread(png)[..., :3] * 255).astype(int)
    corner = a[45:100, a.shape[1] - 300 : a.shape[1] - 20]
    return bool((np.abs(corner - 33).sum(axis=2) < 3).mean() > 0.5)


def test_snapshot_renders_a_png_of_the_requested_size(tmp_path):
    sc = get_scenario("phototaxis")
    from embodied.runner import RunOptions, run_scenario

    run_scenario(
        sc,
        sc.config({"run.steps": 200, "robots.count": 8}),
        RunOptions(out=tmp_path / "run", quiet=True),
    )
    try:
        out = snapshot(tmp_path / "run", tmp_path / "shot.png", step=150, size=(640, 400))
    except ViewerUnavailable as exc:
        pytest.skip(f"no headless renderer here ({exc.reason()})")
    assert _png_size(out) == (640, 400)
    assert out.stat().st_size > 5000
    # rerun's start-up toast, over the top right view in about half of the snapshots
    # before they waited it out: three in a row without it
    assert not _toast(out)
    for k in range(2):
        assert not _toast(snapshot(tmp_path / "run", tmp_path / f"s{k}.png", size=(640, 400)))
    arena = snapshot(tmp_path / "run", tmp_path / "arena.png", size=(640, 400), view="arena")
    w, h = _png_size(arena)
    assert 0 < w < 640 and 0 < h <= 400
    assert (
        view_main([str(tmp_path / "run"), "--png", str(tmp_path / "cli.png"), "--size", "320x200"])
        == 0
    )
    assert _png_size(tmp_path / "cli.png") == (320, 200)


def test_snapshot_refuses_a_step_outside_the_recording(tmp_path, capsys):
    sc = get_scenario("phototaxis")
    from embodied.runner import RunOptions, run_scenario

    run_scenario(
        sc,
        sc.config({"run.steps": 100, "robots.count": 4}),
        RunOptions(out=tmp_path / "run", quiet=True),
    )
    png = tmp_path / "x.png"
    assert view_main([str(tmp_path / "run"), "--png", str(png), "--step", "-1"]) == 2
    assert "--step" in capsys.readouterr().err
    # a target no PNG can be written to is refused before rendering (a traceback after)
    rrd = tmp_path / "run" / "recording.rrd"
    kept = rrd.read_bytes()
    targets = [(tmp_path, "a file name ending in .png"), ("/proc/x.png", "written")]
    targets += [(rrd, "a file name ending in .png")]  # it replaced the recording
    (tmp_path / "dir.png").mkdir()
    targets += [(tmp_path / "dir.png", "a file name, not a folder's")]
    for target, why in targets:
        assert view_main([str(tmp_path / "run"), "--png", str(target)]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and err[0].startswith(f"error: --png = '{target}'") and why in err[0]
    assert not png.exists()
    code = view_main([str(tmp_path / "run"), "--png", str(png), "--step", "999999"])
    err = capsys.readouterr().err
    if code == 2 and "--png:" in err:
        pytest.skip(f"no headless renderer here ({err.strip()})")
    assert code == 2
    assert "--step = 999999: a step of the recording, from 0 to 100" in err
    assert view_main([str(tmp_path / "run"), "--png", str(png), "--view", "nonsense"]) == 2
    err = capsys.readouterr().err  # the views by their titles, quoted
    assert "--view = 'nonsense': all or one of 'active', 'arena', 'battery', " in err
    assert "'genes per step', 'performance'" in err
    assert not png.exists() and rrd.read_bytes() == kept
    assert view_main([str(tmp_path / "run"), "--png", str(png), "--view", "performance"]) == 0
    assert png.stat().st_size > 1000  # the README's example: a view by its title


def _listening(port: int) -> set[str]:
    """Local addresses listening on a TCP port (from /proc/net/tcp and tcp6)."""
    found = set()
    for name in ("/proc/net/tcp", "/proc/net/tcp6"):
        try:
            lines = Path(name).read_text().splitlines()[1:]
        except OSError:
            continue
        for line in lines:
            fields = line.split()
            local, state = fields[1], fields[3]
            addr, p = local.rsplit(":", 1)
            if state == "0A" and int(p, 16) == port:
                found.add(addr)
    return found


@pytest.mark.skipif(not Path("/proc/net/tcp").exists(), reason="needs /proc/net/tcp (Linux)")
def test_serve_binds_only_to_loopback():
    import socket

    def free() -> int:
        with socket.socket() as s:
            s.bind(("127.0.0.1", 0))
            return s.getsockname()[1]

    grpc, web = free(), free()
    proc, url = serve_web(grpc, web, quiet=True)
    assert f":{web}/" in url
    try:
        deadline = time.monotonic() + 20
        while time.monotonic() < deadline and not (_listening(grpc) and _listening(web)):
            time.sleep(0.1)
        addrs = _listening(grpc) | _listening(web)
        assert addrs, "the web viewer server did not listen"
        assert addrs <= {"0100007F"}, addrs  # 127.0.0.1 only, nothing on 0.0.0.0 or ::
    finally:
        proc.stop()
    assert not _listening(grpc) and not _listening(web)


def test_the_core_never_imports_rerun():
    code = (
        "import sys\n"
        "import embodied, embodied.world, embodied.runner, embodied.cli, embodied.record\n"
        "import embodied.scenario, embodied.check, embodied.checkpoint\n"
        "assert 'rerun' not in sys.modules and 'viz' not in sys.modules, 'imported'\n"
    )
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=False)
    assert r.returncode == 0, r.stderr


def test_view_without_recording_is_a_clear_error(tmp_path, capsys):
    assert view_main([str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert "no recording.rrd" in err and "--folder" not in err and "RUN" in err
    assert view_main([str(tmp_path / "nosuch")]) == 2
    err = capsys.readouterr().err
    assert "no such file or folder" in err and "--no-rrd" not in err, err


def test_an_rrd_file_and_its_parts_are_one_run(tmp_path):
    from viz.cli import recordings_of

    for name in ("x.rrd", "x.part2.rrd", "x.part10.rrd", "other.rrd"):
        (tmp_path / name).write_bytes(b"")
    assert [p.name for p in recordings_of(tmp_path / "x.rrd")] == [
        "x.rrd",
        "x.part2.rrd",
        "x.part10.rrd",
    ]


def test_summary_opens_the_recording_given_with_rrd(tmp_path, capsys):
    from embodied.runner import RunOptions, run_scenario

    sc = get_scenario("phototaxis")
    rrd = tmp_path / "elsewhere" / "mine.rrd"
    rrd.parent.mkdir()
    run_scenario(
        sc, sc.config({"run.steps": 20, "robots.count": 4}), RunOptions(out=tmp_path / "r", rrd=rrd)
    )
    out = capsys.readouterr().out
    assert f"open it:    embodied view {rrd}" in out
    from viz.cli import recordings_of

    assert recordings_of(rrd) == [rrd]


def test_gene_series_are_per_step_rates_so_a_short_last_interval_is_no_dip(tmp_path):
    w = make_world(
        n=8, **{"run.seed": 2, "record.every": 20, "exchange.rate": 0.8, "exchange.range": 0.3}
    )

    class Sent:
        def __init__(self):
            self.total, self.marks = 0, []

        def on_step(self, world):
            self.total += world.step_sent
            if world.step_index % 20 == 0 or world.step_index == 50:
                self.marks.append(self.total)

    logger, sent = RerunLogger(w, path=tmp_path / "run.rrd"), Sent()
    w.attach(sent)
    w.attach(logger)
    logger.on_start(w)
    for _ in range(50):
        w.step()
    values = list(logger._series["genes/sent"])  # before on_end: steps 20 and 40
    logger._collect_series(w)  # what on_end adds for the 10-step tail
    values.append(logger._series["genes/sent"][-1])
    logger.close()
    per_interval = np.diff([0, *sent.marks])
    assert per_interval.min() > 0
    np.testing.assert_allclose(values, per_interval / np.array([20, 20, 10]))


def test_the_floor_image_shows_what_the_ground_sensors_read():
    sc = get_scenario("survival")
    w = sc.world(sc.config({"robots.count": 8}))
    img, (x0, y1), cell = floor_image(w, pixels=100)
    h, wd, _ = img.shape
    b = np.asarray(w.arena.boundary)
    assert (x0, y1) == (b[:, 0].min(), b[:, 1].max())
    assert wd == round((b[:, 0].max() - x0) / cell) and h == round((y1 - b[:, 1].min()) / cell)

    def pixel(x, y):
        return img[int((y1 - y) / cell), int((x - x0) / cell)].astype(int)

    sx, sy = w.floor.station_center[0]
    on, off = pixel(sx, sy), pixel(x0 + 2 * cell, y1 - 2 * cell)
    assert on[3] == off[3] == 255
    assert on[2] - on[0] > 30 and abs(int(off[2]) - int(off[0])) < 3  # stations blue
    ph = get_scenario("phototaxis")
    w = ph.world(ph.config({"robots.count": 4}))
    img, _, _ = floor_image(w, pixels=50)
    mid = img[25, 25].astype(int)
    assert mid[3] == 255 and mid[0] - mid[2] > 25  # the whole-arena powered floor is yellow


def test_stations_that_run_empty_show_what_they_hold_and_go_dark(tmp_path):
    from embodied.scenario import get_scenario

    sc = get_scenario("survival")
    over = {"task.station_reserve": 20.0, "task.station_regrow": 2.0, "energy.initial": 0.3}
    w = sc.world(sc.config({**over, "robots.count": 40, "viz.every": 5}))
    path = tmp_path / "run.rrd"
    w.attach(RerunLogger(w, path=path))
    w.run(60)
    labels, dark = set(), []
    for ch in _chunks(path):
        d = ch.to_record_batch().to_pydict()
        if str(ch.entity_path) == "/arena/stations":
            for row in d.get("Points2D:labels", []):
                labels.update(row or [])
        if str(ch.entity_path) == "/arena/stations_dark" and "step" in d:
            dark += [len(p or []) for p in d["Points2D:positions"]]
    assert any(x.endswith("dark") for x in labels), labels
    assert any(x.endswith("%") for x in labels), labels
    assert 0 in dark and max(dark) > 0  # a dark disc over each empty station, per frame


@pytest.mark.parametrize("limited", [False, True])
def test_each_frame_labels_the_stations_with_its_own_steps_loads(tmp_path, limited):
    """The labels are kept between frames while the loads do not change (the logger
    formats them again only when they do): every frame's must still be its step's."""
    from embodied.scenario import get_scenario

    sc = get_scenario("survival")
    over = {"energy.initial": 0.3, "viz.every": 5, "robots.count": 40}
    if limited:
        over |= {"task.station_reserve": 20.0, "task.station_regrow": 2.0}
    w = sc.world(sc.config(over))
    fl = w.floor
    want: dict[int, list[str]] = {}

    class Loads:
        def on_start(self, world):
            pass

        def on_end(self, world):
            pass

        def on_step(self, world):
            if world.step_index % 5 == 0:
                load = [
                    f"{int(k)}/{c}"
                    for k, c in zip(world.station_load, fl.station_capacity, strict=True)
                ]
                if limited:
                    left = world.station_reserve / fl.station_full
                    load = [
                        f"{t} dark" if x <= 0 else f"{t} {100 * x:.0f}%"
                        for t, x in zip(load, left, strict=True)
                    ]
                want[world.step_index] = load

    path = tmp_path / "run.rrd"
    w.attach(Loads())
    w.attach(RerunLogger(w, path=path))
    w.run(300)
    got: dict[int, list[str]] = {}
    for ch in _chunks(path):
        if str(ch.entity_path) == "/arena/stations":
            d = ch.to_record_batch().to_pydict()
            if "step" in d:
                got.update(zip(d["step"], d["Points2D:labels"], strict=True))
    assert len({tuple(v) for v in want.values()}) > 3  # the loads change during the run
    assert {t: got.get(t) for t in want} == want


def test_a_disk_without_room_for_the_next_frames_stops_the_recording_whole(
    tmp_path, monkeypatch, capfd
):
    import os

    from viz.repair import verify_recording

    w = make_world(12, **{"viz.every": 5})
    path = tmp_path / "run.rrd"
    logger = RerunLogger(w, path=path)
    logger.batch = 4  # a batch every 20 steps
    w.attach(logger)
    logger.on_start(w)
    for _ in range(40):
        w.step()
    real = os.statvfs

    class Full:  # the disk as statvfs reports it, with 100 kB free
        def __init__(self, st):
            self.f_frsize, self.f_bavail = 1, 100_000

    monkeypatch.setattr(os, "statvfs", lambda p: Full(real(p)))
    for _ in range(40):
        w.step()  # the run goes on
    err = logger.file_error
    assert err is not None and err.errno == 28 and err.filename == str(path)
    assert "No space left on device" in str(err) and "MB free" in str(err)
    warned = capfd.readouterr().err
    assert warned.count("\n") == 1 and "the recording stops at step 55 " in warned, warned
    assert "(its last frame sent is step 35)" in warned, warned
    assert logger.recording_lost.endswith("its last frame sent is step 35")
    assert verify_recording(path) is None  # closed, with its footer
    size = path.stat().st_size
    for _ in range(40):
        w.step()
    logger.close()
    assert path.stat().st_size == size  # nothing more was sent
    steps = {
        s
        for ch in _chunks(path)
        if str(ch.entity_path) == "/arena/robots"
        for s in ch.to_record_batch().to_pydict().get("step", [])
        if s is not None
    }
    assert steps == set(range(0, 40, 5))  # the batches sent before the one refused (40 to 55)


def test_the_arena_view_names_what_the_robots_colours_mean():
    """Every colouring the configuration offers has a title; the transfer arrows are
    named only when drawn."""
    from embodied.config import VizConfig
    from viz.logger import ARENA_TITLES, blueprint

    choices = VizConfig.__dataclass_fields__["color_by"].metadata["choices"]
    assert set(ARENA_TITLES) == set(choices)
    for mode in choices:
        for transfers in (True, False):
            arena = blueprint((0, 0, 1, 1), 5, mode, transfers).root_container.contents[0]
            assert arena.name.startswith(f"arena: robots by {mode.replace('lineage', 'the')}")
            assert arena.name.endswith(", pink arrows genes accepted") == transfers
    assert "purple empty to yellow full" in ARENA_TITLES["battery"]


def test_a_lamp_is_ringed_above_the_robots_that_crowd_on_it(tmp_path):
    """Evolved phototaxis piles the robots on the lamp, which the disks then hid: a ring
    around each light is drawn above the robots and their heading marks."""
    w = get_scenario("phototaxis").world(get_scenario("phototaxis").config({}))
    path = tmp_path / "r.rrd"
    logger = RerunLogger(w, path=path)
    logger.on_start(w)
    logger.close()
    orders: dict[str, float] = {}
    rings = None
    for ch in _chunks(path):
        batch = ch.to_record_batch()
        for col in batch.schema.names:
            if col.endswith(":draw_order"):
                orders[f"{ch.entity_path}:{col}"] = batch.column(col).to_pylist()[0][0]
        if str(ch.entity_path) == "/arena/lights/rings":
            rings = batch.column("LineStrips2D:strips").to_pylist()[0]
    (light,) = w.arena.lights
    assert rings is not None and len(rings) == 1
    centre = np.mean(np.array(rings[0])[:-1], axis=0)
    assert np.allclose(centre, [light.position[0], -light.position[1]], atol=1e-6)
    top = max(v for k, v in orders.items() if k.startswith("/arena/robots:"))
    assert orders["/arena/lights/rings:LineStrips2D:draw_order"] > top

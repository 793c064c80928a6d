"""The live viewer against real rerun processes and a real browser (no mocks).

A headless rerun viewer (software Vulkan: Mesa's lavapipe) stands in for the native
window; chromium, headless, loads the web viewer. Each test skips, saying why, where its
piece (Vulkan driver, chromium, Linux's /proc) is missing.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import threading
import time
import uuid
from pathlib import Path

import numpy as np
import pytest

from embodied.runner import RunOptions, run_scenario
from embodied.scenario import get_scenario

rr = pytest.importorskip("rerun")

import viz.logger  # noqa: E402
import viz.procs  # noqa: E402
from viz.procs import HOST, ViewerUnavailable  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
LINUX = Path("/proc/net/tcp").exists()
needs_proc = pytest.mark.skipif(not LINUX, reason="reads processes and sockets from /proc")
LOOPBACK = {"0100007F", "00000000000000000000000001000000", "0000000000000000FFFF00000100007F"}


def _tagged(tag: str) -> list[int]:
    """Processes whose environment holds EMBODIED_TEST_TAG=tag (all a test started)."""
    needle = f"EMBODIED_TEST_TAG={tag}".encode()
    found = []
    for d in Path("/proc").iterdir():
        if d.name.isdigit():
            try:
                if needle in (d / "environ").read_bytes().split(b"\0"):
                    found.append(int(d.name))
            except OSError:
                continue
    return found


def _alive(pids: list[int]) -> list[str]:
    """The ones still running (not zombies), with their command lines."""
    out = []
    for pid in pids:
        try:
            stat = Path(f"/proc/{pid}/stat").read_text()
            if stat.rsplit(")", 1)[1].split()[0] != "Z":
                cmd = Path(f"/proc/{pid}/cmdline").read_bytes().replace(b"\0", b" ")
                out.append(f"{pid}: {cmd.decode(errors='replace')[:120]}")
        except OSError:
            continue
    return out


def _listening(pids: list[int]) -> set[tuple[str, int]]:
    """(hex local address, port) of the TCP sockets these processes listen on."""
    inodes = set()
    for pid in pids:
        try:
            for fd in Path(f"/proc/{pid}/fd").iterdir():
                link = os.readlink(fd)
                if link.startswith("socket:["):
                    inodes.add(link[8:-1])
        except OSError:
            continue
    found = set()
    for name in ("/proc/net/tcp", "/proc/net/tcp6"):
        for line in Path(name).read_text().splitlines()[1:]:
            f = line.split()
            if f[3] == "0A" and f[9] in inodes:
                addr, port = f[1].rsplit(":", 1)
                found.add((addr, int(port, 16)))
    return found


class Watch:
    """Samples the sockets of a test's processes in the background."""

    def __init__(self, tag: str) -> None:
        self.tag = tag
        self.seen: set[tuple[str, int]] = set()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _run(self) -> None:
        while not self._stop.is_set():
            self.seen |= _listening(_tagged(self.tag))
            time.sleep(0.1)

    def stop(self) -> set[tuple[str, int]]:
        self._stop.set()
        self._thread.join()
        return self.seen


def _run_cli(args: list[str], env: dict[str, str], **kw) -> subprocess.Popen[str]:
    return subprocess.Popen(
        [sys.executable, *args],
        cwd=ROOT,
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        **kw,
    )


def _wait_for(proc: subprocess.Popen[str], text: str, timeout: float = 240.0) -> str:
    """Read the process's stdout until a line holds ``text``; returns what was read."""
    got: list[str] = []
    deadline = time.monotonic() + timeout
    assert proc.stdout is not None
    while time.monotonic() < deadline:
        line = proc.stdout.readline()
        if not line:
            break
        got.append(line)
        if text in line:
            return "".join(got)
    raise AssertionError(f"never printed {text!r}: {''.join(got)[-2000:]}")


# --------------------------------------------------------------------------- live stream


class ViewerProbe:
    """Observer that, mid-run, asks the viewer what it holds of this recording."""

    def __init__(self, at: int) -> None:
        self.at = at
        self.url: str | None = None
        self.steps: tuple[int, int] | None = None
        self.entities: set[str] = set()

    def on_start(self, world):
        pass

    def on_step(self, world):
        if world.step_index != self.at or self.url is None:
            return
        client = rr.experimental.ViewerClient(self.url)
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline:  # the stream is asynchronous: poll
            state = client.get_state()
            if state.recordings:
                rec = state.recordings[0]
                steps = [t for t in rec.timelines if t.name == "step" and t.end is not None]
                if steps and steps[0].end >= self.at // 2:
                    self.steps = (steps[0].start, steps[0].end)
                    schema = client.get_recording_schema(rec.store_id, paths_only=True)
                    self.entities = {e.entity_path for e in schema.entities}
                    if "/metrics/performance/mean" in self.entities:
                        return
            time.sleep(0.2)

    def on_end(self, world):
        pass


def test_a_live_run_streams_robots_and_series_into_the_viewer(tmp_path, monkeypatch):
    probe = ViewerProbe(at=400)
    started = []

    def headless_viewer(timeout: float = 60.0, headless: bool = False):
        p = spawn(timeout=timeout, headless=True)
        probe.url = f"rerun+http://{HOST}:{p.port}/proxy"
        started.append(p)
        return p

    spawn = viz.logger.spawn_viewer
    monkeypatch.setattr(viz.logger, "spawn_viewer", headless_viewer)
    monkeypatch.setattr(viz.procs, "require_display", lambda *a, **k: None)  # headless: none
    # every frame live: which frames the wall clock picks is test_viz's concern
    monkeypatch.setattr(viz.logger.RerunLogger, "LIVE_FPS", 1e9)

    def close_window_after_run():  # the user closes the window once the run has ended
        while not (tmp_path / "run" / "summary.json").exists():
            time.sleep(0.1)
        time.sleep(0.5)
        started[0].proc.terminate()

    sc = get_scenario("phototaxis")
    closer = threading.Thread(target=close_window_after_run, daemon=True)
    closer.start()
    try:
        result = run_scenario(
            sc,
            sc.config({"run.steps": 600, "robots.count": 10, "record.every": 50}),
            RunOptions(out=tmp_path / "run", viewer=True, quiet=True, observers=[probe]),
        )
    except ViewerUnavailable as exc:
        pytest.skip(f"no headless viewer here ({exc.reason()})")
    assert result.exit_code == 0
    assert probe.steps is not None, "the viewer never got the run's steps while it ran"
    assert probe.steps[0] == 0 and 200 <= probe.steps[1] <= 400
    for entity in ("/arena/robots", "/arena/transfers", "/metrics/performance/mean"):
        assert entity in probe.entities, (entity, sorted(probe.entities))
    # the file got everything, viewer or not
    assert result.summary["status"] == "completed"
    assert (tmp_path / "run" / "recording.rrd").stat().st_size > 10_000
    assert not started[0].alive()


def test_losing_the_viewer_mid_run_is_a_warning(tmp_path, monkeypatch, capsys):
    started = []

    def headless_viewer(timeout: float = 60.0, headless: bool = False):
        started.append(spawn(timeout=timeout, headless=True))
        return started[-1]

    spawn = viz.logger.spawn_viewer
    monkeypatch.setattr(viz.logger, "spawn_viewer", headless_viewer)
    monkeypatch.setattr(viz.procs, "require_display", lambda *a, **k: None)  # headless: none

    class CloseAt:
        def on_start(self, world):
            pass

        def on_step(self, world):
            if world.step_index == 100:
                started[0].proc.kill()  # the window closed, or the viewer crashed
                started[0].proc.wait()

        def on_end(self, world):
            pass

    sc = get_scenario("phototaxis")
    try:
        result = run_scenario(
            sc,
            sc.config({"run.steps": 300, "robots.count": 6}),
            RunOptions(out=tmp_path / "run", viewer=True, quiet=True, observers=[CloseAt()]),
        )
    except ViewerUnavailable as exc:
        pytest.skip(f"no headless viewer here ({exc.reason()})")
    err = capsys.readouterr().err
    assert result.exit_code == 0 and result.summary["status"] == "completed"
    assert "warning: the viewer exited at step 1" in err and "the run goes on" in err
    assert (tmp_path / "run" / "checkpoint.pkl").exists()
    chunks = rr.chunk.RrdReader(str(tmp_path / "run" / "recording.rrd")).stream().to_chunks()
    steps = set()
    for ch in chunks:
        if str(ch.entity_path) == "/arena/robots":
            steps |= set(ch.to_record_batch().to_pydict().get("step", []))
    assert max(s for s in steps if s is not None) == 300  # the file goes on to the end


# --------------------------------------------------------------------------- processes


@needs_proc
def test_no_rerun_process_or_public_port_outlives_its_command(tmp_path):
    """`view --png`, a `--serve` run stopped after it ended, a run stopped by SIGTERM
    mid-run and a `--viewer` run without a display: afterwards no process they started
    is left, and none listened on anything but 127.0.0.1."""
    tag = uuid.uuid4().hex
    tmp = tmp_path / "tmp"  # where rerun's server keeps a folder that a signal left behind
    tmp.mkdir()
    env = {**os.environ, "EMBODIED_TEST_TAG": tag, "PYTHONUNBUFFERED": "1", "TMPDIR": str(tmp)}
    watch = Watch(tag)
    scenario = ["scenarios/phototaxis.py", "--robots", "6"]
    try:
        # a --serve run: it ends, keeps the web viewer up, and is stopped with SIGINT
        p = _run_cli([*scenario, "--steps", "200", "--out", str(tmp_path / "a"), "--serve"], env)
        out = _wait_for(p, "the web viewer stays up")
        assert "web viewer: http://127.0.0.1:" in out
        p.send_signal(signal.SIGINT)
        assert p.wait(timeout=60) == 0, p.stderr.read() if p.stderr else ""
        assert (tmp_path / "a" / "summary.json").exists()
        assert not _alive(_tagged(tag))
        # a long --serve run stopped by SIGTERM mid-run: status 143, files written
        p = _run_cli([*scenario, "--steps", "200000", "--out", str(tmp_path / "b"), "--serve"], env)
        _wait_for(p, "web viewer: http://")
        time.sleep(3)
        p.send_signal(signal.SIGTERM)
        assert p.wait(timeout=60) == 143
        assert (tmp_path / "b" / "summary.json").exists()
        assert (tmp_path / "b" / "checkpoint.pkl").exists()
        assert not _alive(_tagged(tag))
        # view --png, of a finished run, and a failing one (an unknown view)
        for extra, codes in (([], (0, 2)), (["--view", "nosuch"], (2,))):
            r = subprocess.run(
                [sys.executable, "-m", "viz", str(tmp_path / "a"), "--png", str(tmp_path / "s.png")]
                + extra,
                cwd=ROOT,
                env=env,
                capture_output=True,
                text=True,
                timeout=300,
            )
            assert r.returncode in codes, r.stderr
            assert "Traceback" not in r.stderr
            assert not _alive(_tagged(tag))
        # --viewer with no display: one line, exit 2, nothing left
        nodisplay = {k: v for k, v in env.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}
        r = subprocess.run(
            [sys.executable, *scenario, "--steps", "50", "--out", str(tmp_path / "c"), "--viewer"],
            cwd=ROOT,
            env=nodisplay,
            capture_output=True,
            text=True,
            timeout=300,
        )
        assert r.returncode == 2, r.stderr
        assert r.stderr.count("\n") == 1 and r.stderr.startswith("error: --viewer: the viewer")
        assert not (tmp_path / "c").exists()
    finally:
        seen = watch.stop()
        left = _alive(_tagged(tag))
        for pid in _tagged(tag):
            with __import__("contextlib").suppress(ProcessLookupError):
                os.kill(pid, signal.SIGKILL)
    assert not left, left
    assert not [*tmp.glob("rerun-data-*"), *tmp.glob("embodied-rerun-*")]
    assert seen, "the test saw no listening socket: did the servers start?"
    public = {(a, port) for a, port in seen if a not in LOOPBACK}
    assert not public, f"listened beyond 127.0.0.1: {public}"


@needs_proc
def test_a_web_server_killed_mid_run_is_one_warning_line(tmp_path):
    tag = uuid.uuid4().hex
    env = {**os.environ, "EMBODIED_TEST_TAG": tag, "PYTHONUNBUFFERED": "1"}
    env.pop("RUST_LOG", None)
    out = tmp_path / "run"
    cmd = ["scenarios/phototaxis.py", "--robots", "6", "--steps", "60000", "--out", str(out)]
    p = _run_cli([*cmd, "--serve"], env)
    try:
        _wait_for(p, "web viewer: http://")
        time.sleep(2)
        server = [pid for pid in _tagged(tag) if pid != p.pid]
        assert server, "no rerun server among the run's processes"
        for pid in server:
            os.kill(pid, signal.SIGKILL)
        _, err = p.communicate(timeout=300)
    finally:
        p.kill()
    assert p.returncode == 0, err
    ours = ("phototaxis ", "warning: port ")  # progress, and a port taken by another test
    lines = [x for x in err.splitlines() if x.strip() and not x.startswith(ours)]
    assert len(lines) == 1, err  # and ours: rerun's gRPC client is quiet
    assert lines[0].startswith("warning: the web viewer server exited at step "), err
    assert _summary_status(out) == "completed"


def _summary_status(folder: Path) -> str:
    import json

    return json.loads((folder / "summary.json").read_text())["status"]


@needs_proc
def test_a_taken_port_is_said_and_never_shared(tmp_path, capsys):
    import socket

    with socket.socket() as squatter:
        squatter.bind(("0.0.0.0", 0))  # a stranger on every interface
        squatter.listen()
        port = squatter.getsockname()[1]
        proc, url = viz.logger.serve_web(port, 0, quiet=True)
        try:
            assert f"%3A{port}%2F" not in url
            assert f"port {port} for the gRPC is in use; using port {proc.port}" in (
                capsys.readouterr().err
            )
        finally:
            proc.stop()


# --------------------------------------------------------------------------- browser


def _arena_pixels(png: bytes) -> int:
    """Pixels of the robots' colour ramp in the arena's part of a viewer screenshot."""
    import io

    import matplotlib.image

    img = matplotlib.image.imread(io.BytesIO(png), format="png")[..., :3]
    h, w = img.shape[:2]
    arena = (img[int(0.1 * h) : int(0.9 * h), : int(0.55 * w)] * 255).reshape(-1, 3)
    ramp = viz.logger._RAMP[:, :3].astype(float)  # purple to yellow: no theme's grey
    near = np.zeros(len(arena), dtype=bool)
    for c in ramp[::4]:
        near |= np.abs(arena - c).max(axis=1) < 12
    return int(near.sum())


def test_the_web_viewer_shows_the_arena_in_a_real_browser(tmp_path):
    from tests.browser import Browser, chromium

    exe = chromium()
    if exe is None:
        pytest.skip("chromium is not installed (apt-get install chromium)")
    sc = get_scenario("phototaxis")
    run_scenario(
        sc,
        sc.config({"run.steps": 200, "robots.count": 12}),
        RunOptions(out=tmp_path / "run", quiet=True),
    )
    tag = uuid.uuid4().hex
    env = {**os.environ, "EMBODIED_TEST_TAG": tag, "PYTHONUNBUFFERED": "1"}
    server = _run_cli(["-m", "viz", str(tmp_path / "run"), "--serve"], env)
    try:
        url = _wait_for(server, "web viewer: ").split("web viewer: ")[1].split()[0]
        assert url.startswith("http://127.0.0.1:")
        browser = Browser(exe)
        try:
            browser.goto(url + "&renderer=webgl&theme=light")
            deadline = time.monotonic() + 150
            best = 0
            while time.monotonic() < deadline and best < 200:
                time.sleep(3)
                shot = browser.screenshot()
                best = max(best, _arena_pixels(shot))
            (tmp_path / "web.png").write_bytes(shot)
        finally:
            browser.close()
    finally:
        server.send_signal(signal.SIGTERM)
        code = server.wait(timeout=60)
    assert best >= 200, f"the arena never showed its robots (see {tmp_path / 'web.png'})"
    assert code in (0, 130)
    if LINUX:
        assert not _alive(_tagged(tag))


def test_no_display_stops_before_work_or_warns_if_the_viewer_is_optional(
    tmp_path, monkeypatch, capsys
):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    sc = get_scenario("phototaxis")
    cfg = sc.config({"run.steps": 50, "robots.count": 4})
    with pytest.raises(ViewerUnavailable) as info:
        run_scenario(sc, cfg, RunOptions(out=tmp_path / "a", viewer=True, quiet=True))
    if sys.platform.startswith("linux"):
        assert "needs a display" in str(info.value)
    assert not (tmp_path / "a").exists()  # nothing written, no folder left
    result = run_scenario(
        sc, cfg, RunOptions(out=tmp_path / "b", viewer=True, viewer_optional=True, quiet=True)
    )
    assert result.exit_code == 0
    assert "the run goes on, recording to" in capsys.readouterr().err
    assert (tmp_path / "b" / "recording.rrd").exists()

"""Fault injection on real processes: nothing lost, nothing corrupt called completed.

Every test runs the simulator in a child process and hurts it for real: signals sent at
chosen moments (from an observer or a wrapped checkpoint writer inside the child, so the
moment is the same on every machine), SIGKILL, a full disk simulated without root by a
file-size limit (``RLIMIT_FSIZE`` set in the child), read-only files, two processes on
one folder, files cut short or swapped between runs. Each then checks the folder: a run
called ``completed`` equals the uninterrupted run byte for byte, any other outcome says
so with one line and an exit status, leaves no temporary file and keeps its last
checkpoint, and a resume either reproduces the uninterrupted run or is refused.
"""

from __future__ import annotations

import csv
import fcntl
import json
import os
import pickle
import resource
import shutil
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest

from embodied.checkpoint import load_checkpoint, read_checkpoint
from embodied.lock import LOCK_NAME

ROOT = Path(__file__).resolve().parents[1]
EMBODIED = [sys.executable, "-m", "embodied.cli"]

# a small phototaxis run: 12 robots, a row every 50 steps, a checkpoint every 100, a
# sync point every 300 (so checkpoints at 400 and 500 replay steps on resume)
BASE = {
    "robots.count": 12,
    "arena.scale_with_robots": False,
    "record.every": 50,
    "record.checkpoint_every": 100,
    "run.resync_every": 300,
    "record.receptions": "all",
}


def _sets(over: dict) -> list[str]:
    out = []
    for k, v in {**BASE, **over}.items():
        out += ["--set", f"{k}={v}"]
    return out


def _cli(out: Path, steps: int, *extra: str, resume: bool = False, **over) -> list[str]:
    where = ["--resume", str(out)] if resume else ["--out", str(out), *_sets(over)]
    return [*EMBODIED, "run", "phototaxis", "--steps", str(steps), "--quiet", *where, *extra]


def _run(cmd: list[str], **kw) -> subprocess.CompletedProcess[str]:
    return subprocess.run(cmd, capture_output=True, text=True, timeout=600, check=False, **kw)


# a child that runs phototaxis with a fault at a chosen moment; argv[1] is JSON:
# out, steps, config overrides, resume, and the moment ("start", "end", "final-checkpoint",
# "step:<t>", each with a signal and a count, or "kill-at-start")
CHILD = textwrap.dedent(
    """
    import json, os, signal, sys, time
    from pathlib import Path
    from embodied import runner
    from embodied.runner import RunOptions, run_scenario
    from embodied.scenario import get_scenario

    spec = json.loads(sys.argv[1])
    sc = get_scenario("phototaxis")
    cfg = sc.config({**spec["config"], "run.steps": spec["steps"]})
    moment, count = spec["moment"], spec.get("count", 1)
    sig = getattr(signal, spec.get("signal", "SIGTERM"))

    def hit():
        if moment == "kill-at-start":
            os.kill(os.getpid(), signal.SIGKILL)
        for k in range(count):
            os.kill(os.getpid(), sig)
            time.sleep(0.02)  # the second signal 20 ms after the first

    class Trigger:
        def on_start(self, world):
            if moment in ("start", "kill-at-start"):
                hit()
        def on_step(self, world):
            if moment == f"step:{world.step_index}":
                hit()
        def on_end(self, world):
            if moment == "end":
                hit()

    real = runner.save_checkpoint
    def save(folder, payload, step):
        if moment == "final-checkpoint" and step == spec["steps"]:
            hit()
        return real(folder, payload, step)
    runner.save_checkpoint = save

    opts = RunOptions(out=Path(spec["out"]), no_rrd=True, quiet=True, observers=[Trigger()],
                      resume=spec.get("resume", False))
    res = run_scenario(sc, cfg, opts)
    sys.exit(res.exit_code)
    """
)


def _child(out: Path, steps: int, moment: str, **kw) -> subprocess.CompletedProcess[str]:
    spec = {"out": str(out), "steps": steps, "config": BASE, "moment": moment, **kw}
    return _run([sys.executable, "-c", CHILD, json.dumps(spec)], cwd=ROOT)


def _files(folder: Path) -> dict[str, object]:
    g = np.load(folder / "genomes.npy")
    return {
        "metrics": (folder / "metrics.csv").read_bytes(),
        "receptions": (folder / "receptions.csv").read_bytes(),
        "snapshots": g.tobytes(),
    }


def _intact(folder: Path) -> None:
    """No NUL byte, no partial row, no temporary file; rows at every 50 steps."""
    for name in ("metrics.csv", "receptions.csv"):
        raw = (folder / name).read_bytes()
        assert b"\0" not in raw, name
        assert raw.endswith(b"\n"), name
    assert not list(folder.glob("*.tmp")), list(folder.glob("*.tmp"))
    steps = [int(r["step"]) for r in csv.DictReader((folder / "metrics.csv").open())]
    assert steps == sorted(set(steps)), steps
    assert all(s % 50 == 0 for s in steps[:-1]), steps


def _contents(folder: Path) -> dict[str, bytes]:
    """Every file but the lock (whose holder writes its pid in it)."""
    return {p.name: p.read_bytes() for p in sorted(folder.iterdir()) if p.name != LOCK_NAME}


def _summary(folder: Path) -> dict:
    return json.loads((folder / "summary.json").read_text())


@pytest.fixture(scope="module")
def reference(tmp_path_factory) -> dict[int, Path]:
    """Uninterrupted runs to compare against, by length."""
    root = tmp_path_factory.mktemp("reference")
    runs = {}
    for steps in (600, 800):
        out = root / f"r{steps}"
        r = _run(_cli(out, steps, "--no-rrd"))
        assert r.returncode == 0, r.stderr
        runs[steps] = out
    return runs


def _resume(out: Path, steps: int) -> subprocess.CompletedProcess[str]:
    return _run(_cli(out, steps, "--no-rrd", resume=True))


# ----------------------------------------------------------------------------- signals


@pytest.mark.parametrize(
    ("moment", "sig", "code"),
    [("start", "SIGINT", 130), ("step:250", "SIGTERM", 143), ("step:250", "SIGINT", 130)],
)
def test_a_signal_from_the_first_step_on_stops_cleanly_and_resumes_exactly(
    tmp_path, reference, moment, sig, code
):
    out = tmp_path / "run"
    r = _child(out, 600, moment, signal=sig, count=2)  # a second signal 20 ms later
    assert r.returncode == code, r.stderr
    s = _summary(out)
    stopped = 0 if moment == "start" else 250
    assert (s["status"], s["steps"]) == ("interrupted", stopped)
    header, _ = load_checkpoint(out)
    assert header["step"] == stopped
    _intact(out)
    r = _resume(out, 600)
    assert r.returncode == 0, r.stderr
    assert _summary(out)["status"] == "completed"
    assert _files(out) == _files(reference[600])


@pytest.mark.parametrize("moment", ["end", "final-checkpoint"])
@pytest.mark.parametrize("sig", ["SIGTERM", "SIGINT"])
def test_signals_during_the_final_flush_do_not_kill_a_finished_run(
    tmp_path, reference, moment, sig
):
    out = tmp_path / "run"
    r = _child(out, 600, moment, signal=sig, count=2)
    # every step ran: the run is complete, its files are whole, and it says so
    assert r.returncode == 0, r.stderr
    assert _summary(out)["status"] == "completed"
    header, _ = read_checkpoint(out / "checkpoint.pkl")
    assert header["step"] == 600
    assert not (out / "checkpoint.pkl.prev").exists()
    _intact(out)
    assert _files(out) == _files(reference[600])


def test_a_second_signal_during_the_stop_keeps_the_stop_and_its_exit_status(tmp_path, reference):
    out = tmp_path / "run"
    r = _child(out, 600, "step:250", signal="SIGTERM", count=3)
    assert r.returncode == 143  # not -15: no signal killed the process
    assert _summary(out)["status"] == "interrupted"
    assert _resume(out, 600).returncode == 0
    assert _files(out) == _files(reference[600])


def test_a_run_killed_before_its_first_checkpoint_says_how_to_start_again(tmp_path, reference):
    out = tmp_path / "run"
    r = _child(out, 600, "kill-at-start")
    assert r.returncode == -signal.SIGKILL
    r = _resume(out, 600)
    assert r.returncode == 2
    assert len(r.stderr.strip().splitlines()) == 1 and "--force" in r.stderr, r.stderr
    r = _run(_cli(out, 600, "--no-rrd", "--force"))
    assert r.returncode == 0, r.stderr
    assert _files(out) == _files(reference[600])


@pytest.mark.slow
def test_sigkill_at_every_checkpoint_boundary_resumes_exactly(tmp_path, reference):
    """Killed right after each checkpoint's data sync (the worst moment for torn rows)."""
    for t in (100, 300, 400):
        out = tmp_path / f"k{t}"
        r = _child(out, 800, f"step:{t + 1}", signal="SIGKILL")
        assert r.returncode == -signal.SIGKILL
        header, _ = load_checkpoint(out)
        assert header["step"] == t
        r = _resume(out, 800)
        assert r.returncode == 0, r.stderr
        _intact(out)
        assert _files(out) == _files(reference[800]), t


# ----------------------------------------------------------------------------- two processes


def _wait_locked(out: Path, proc: subprocess.Popen) -> None:
    deadline = time.monotonic() + 300
    while time.monotonic() < deadline:
        if (out / "config.json").exists():  # written after the lock is taken
            return
        assert proc.poll() is None, proc.communicate()
        time.sleep(0.02)
    raise AssertionError("the first run never started")


def test_a_second_process_on_a_folder_in_use_is_refused_before_touching_it(tmp_path, reference):
    out = tmp_path / "run"
    first = subprocess.Popen(
        _child_cmd(out, 800, "step:700", signal="SIGSTOP"),  # holds the folder, paused
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        cwd=ROOT,
    )
    try:
        _wait_locked(out, first)
        _wait_stopped(first)
        before = _contents(out)
        plain = _cli(out, 800, "--no-rrd")  # the same command again: no --force to suggest
        for cmd in (
            plain,
            _cli(out, 800, "--no-rrd", "--force"),
            _cli(out, 800, "--no-rrd", resume=True),
        ):
            r = _run(cmd)
            assert r.returncode == 2, r.stderr
            err = r.stderr.strip()
            assert len(err.splitlines()) == 1 and "no other process" in err, err
            assert f"process {first.pid} holds its lock" in err
            assert _contents(out) == before, "the refused process touched the folder"
    finally:
        first.send_signal(signal.SIGCONT)
    assert first.wait(timeout=300) == 0, first.stderr.read()
    _intact(out)
    assert _files(out) == _files(reference[800])


def _child_cmd(out: Path, steps: int, moment: str, **kw) -> list[str]:
    spec = {"out": str(out), "steps": steps, "config": BASE, "moment": moment, **kw}
    return [sys.executable, "-c", CHILD, json.dumps(spec)]


def _wait_stopped(proc: subprocess.Popen) -> None:
    deadline = time.monotonic() + 300
    while time.monotonic() < deadline:
        state = Path(f"/proc/{proc.pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
        if state == "T":
            return
        time.sleep(0.02)
    raise AssertionError("the first run never reached its pause")


def test_a_second_sweep_on_a_sweep_folder_in_use_is_refused(tmp_path):
    from embodied.lock import FolderLock

    out = tmp_path / "sweep"
    out.mkdir()
    with FolderLock(out):  # what a running sweep holds
        r = _run(
            [*EMBODIED, "sweep", "phototaxis", "--seeds", "1", "--steps", "50", "--out", str(out)]
        )
    assert r.returncode == 2
    assert len(r.stderr.strip().splitlines()) == 1 and "no other process" in r.stderr
    assert [p.name for p in out.iterdir()] == [LOCK_NAME]


def test_the_lock_is_released_however_the_holder_ends(tmp_path):
    out = tmp_path / "run"
    r = _child(out, 600, "step:150", signal="SIGKILL")
    assert r.returncode == -signal.SIGKILL
    with open(out / LOCK_NAME, "rb") as f:  # a stale lock file blocks nobody
        fcntl.flock(f, fcntl.LOCK_EX | fcntl.LOCK_NB)
        fcntl.flock(f, fcntl.LOCK_UN)
    assert _resume(out, 600).returncode == 0


# ----------------------------------------------------------------------------- a full disk


def _limited(limit: int):
    def preexec() -> None:
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
        resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit))

    return preexec


def test_a_full_disk_mid_run_fails_in_one_line_and_keeps_the_last_checkpoint(tmp_path, reference):
    out = tmp_path / "run"
    # receptions.csv or genomes.npy outgrows 70 kB (more than the 64 kB write probe)
    r = _run(_cli(out, 800, "--no-rrd"), preexec_fn=_limited(70_000))
    assert r.returncode == 1
    err = r.stderr.strip()
    assert len(err.splitlines()) == 1 and err.startswith("error: run failed at step "), err
    assert "File too large" in err
    s = _summary(out)
    assert s["status"] == "failed" and "File too large" in s["error"]
    assert 0 < s["steps"] < 800 and f"step {s['steps']}" in err
    _intact(out)  # the write that did not fit was cut back: no torn last row
    for name in ("metrics.csv", "receptions.csv"):
        lines = (out / name).read_text().splitlines()
        assert {len(line.split(",")) for line in lines} == {len(lines[0].split(","))}, name
    assert (out / "receptions.csv").stat().st_size > 0
    header, _ = load_checkpoint(out)
    assert 0 <= header["step"] <= s["steps"]
    r = _resume(out, 800)  # room again: resume from the last good checkpoint
    assert r.returncode == 0, r.stderr
    _intact(out)
    assert _files(out) == _files(reference[800])


def test_a_write_that_does_not_fit_is_cut_back_to_the_last_whole_row(tmp_path):
    out = tmp_path / "run"
    # receptions.csv (every hearing logged) is the file that reaches the 200 kB limit
    over = {"record.receptions": "all", "record.genomes_every": 100_000}
    cmd = [c for c in _cli(out, 3000, "--no-rrd", **over) if c != "--quiet"]
    r = _run(cmd, preexec_fn=_limited(200_000))
    assert r.returncode == 1 and "File too large" in r.stderr, r.stderr
    header, _ = load_checkpoint(out)  # the error names the step a resume continues from
    assert r.stderr.strip().endswith(f"continues from its last checkpoint, step {header['step']})")
    raw = (out / "receptions.csv").read_bytes()
    assert 190_000 < len(raw) <= 200_000, len(raw)
    lines = raw.decode().splitlines()
    assert raw.endswith(b"\n") and {len(x.split(",")) for x in lines} == {11}
    assert all(x.split(",")[-1] for x in lines)  # no row cut inside its last value
    _intact(out)
    cmd = [c for c in _cli(out, 3000, "--no-rrd", resume=True) if c != "--quiet"]
    r = _run(cmd)  # room again: the resume says where it continues from
    assert r.returncode == 0, r.stderr
    assert r.stdout.startswith(f"resuming from the checkpoint at step {header['step']:,}")


def test_a_checkpoint_that_does_not_fit_leaves_the_previous_one_whole(tmp_path, reference):
    out = tmp_path / "run"
    # the checkpoint after the sync point at 300 carries the world's state (about
    # 115 kB here) and is the first file over the limit
    r = _run(
        _cli(out, 600, "--no-rrd", **{"record.receptions": "off", "record.genomes_every": 1000}),
        preexec_fn=_limited(90_000),
    )
    assert r.returncode == 1, r.stderr
    assert len(r.stderr.strip().splitlines()) == 1, r.stderr
    s = _summary(out)
    assert (s["status"], s["steps"]) == ("failed", 300)
    assert not list(out.glob("*.tmp"))
    header, _ = read_checkpoint(out / "checkpoint.pkl")
    assert header["step"] == 200


def test_a_folder_without_room_for_the_probe_is_refused_before_work(tmp_path):
    out = tmp_path / "run"
    r = _run(_cli(out, 600, "--no-rrd"), preexec_fn=_limited(10_000))
    assert r.returncode == 2
    assert r.stderr.startswith("error: --out") and "free space" in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1


@pytest.fixture
def read_only():
    """Make a file unwritable even for root (chattr +i), or skip."""
    done = []

    def make(path: Path) -> None:
        if os.geteuid() != 0:
            path.chmod(0o444)
            return
        if shutil.which("chattr") is None:
            pytest.skip("running as root without chattr: cannot make a file read-only")
        r = subprocess.run(["chattr", "+i", str(path)], capture_output=True, check=False)
        if r.returncode != 0:
            pytest.skip(f"chattr +i not supported here: {r.stderr.decode().strip()}")
        done.append(path)

    yield make
    for p in done:
        subprocess.run(["chattr", "-i", str(p)], check=False)


def test_a_read_only_run_file_refuses_the_resume_in_one_line(tmp_path, read_only):
    out = tmp_path / "run"
    assert _child(out, 600, "step:250").returncode == 143
    read_only(out / "metrics.csv")
    before = _contents(out)
    r = _resume(out, 600)
    assert r.returncode == 2
    err = r.stderr.strip()
    assert len(err.splitlines()) == 1 and "metrics.csv" in err and "writable" in err, err
    assert _contents(out) == before


# ----------------------------------------------------------------------------- damaged folders


def _stopped(tmp_path: Path, name: str = "run", seed: int | None = None, at: int = 450) -> Path:
    """A run stopped by SIGTERM at step ``at`` (checkpoints at 400 and 450)."""
    out = tmp_path / name
    config = BASE if seed is None else {**BASE, "run.seed": seed}
    spec = {"out": str(out), "steps": 600, "config": config}
    r = _run([sys.executable, "-c", CHILD, json.dumps({**spec, "moment": f"step:{at}"})], cwd=ROOT)
    assert r.returncode == 143, r.stderr
    return out


def test_a_short_data_file_falls_back_to_the_previous_checkpoint_aloud(tmp_path, reference):
    out = _stopped(tmp_path)
    _, cur = read_checkpoint(out / "checkpoint.pkl")
    size = pickle.loads(cur)["recorder"]["metrics_bytes"]
    with open(out / "metrics.csv", "r+b") as f:  # the tail lost in a power cut
        f.truncate(size - 7)
    r = _resume(out, 600)
    assert r.returncode == 0, r.stderr
    assert "warning:" in r.stderr and "metrics.csv of at least" in r.stderr
    assert "resuming from checkpoint.pkl.prev" in r.stderr
    _intact(out)
    assert _files(out) == _files(reference[600])


def test_a_data_file_shorter_than_every_checkpoint_is_refused_and_never_padded(tmp_path):
    out = _stopped(tmp_path)
    with open(out / "metrics.csv", "r+b") as f:
        f.truncate(300)
    before = _contents(out)
    r = _resume(out, 600)
    assert r.returncode == 2
    assert len(r.stderr.strip().splitlines()) == 1 and "tail was lost" in r.stderr
    assert _contents(out) == before


def test_a_checkpoint_from_another_run_is_refused_naming_the_difference(tmp_path):
    a = _stopped(tmp_path, "a", seed=7)
    b = _stopped(tmp_path, "b", seed=8)
    for name in ("checkpoint.pkl", "checkpoint.pkl.prev"):
        shutil.copy(b / name, a / name)
    before = _contents(a)
    r = _resume(a, 600)
    assert r.returncode == 2
    err = r.stderr.strip()
    assert len(err.splitlines()) == 1 and "seed 8" in err and "seed 7" in err, err
    assert _contents(a) == before


def test_an_edited_config_json_is_detected_on_resume(tmp_path):
    out = _stopped(tmp_path)
    doc = json.loads((out / "config.json").read_text())
    doc["config"]["mutation"]["sigma"] = 0.3
    (out / "config.json").write_text(json.dumps(doc))
    r = _resume(out, 600)
    assert r.returncode == 2
    err = r.stderr.strip()
    assert len(err.splitlines()) == 1 and "mutation.sigma = 0.3" in err and "edited" in err, err


def test_resuming_a_completed_run_does_nothing(tmp_path, reference):
    out = tmp_path / "run"
    shutil.copytree(reference[600], out)
    before = _contents(out)
    r = _run([*EMBODIED, "run", "phototaxis", "--resume", str(out)])
    assert r.returncode == 0, r.stderr
    assert "nothing to do" in r.stdout
    assert _contents(out) == before  # no recording part either: the run made none


def test_a_resume_without_steps_continues_to_the_length_it_was_last_given(tmp_path, reference):
    """--steps on a resume makes that the run's length: a later --resume without it went
    back to config.json's first length and refused the run ("at least the ... steps the
    run has made")."""
    out = tmp_path / "run"
    shutil.copytree(reference[600], out)
    r = _child(out, 800, "step:700", resume=True)  # extended to 800, stopped at 700
    assert r.returncode == 143, r.stderr
    assert json.loads((out / "config.json").read_text())["config"]["run"]["steps"] == 800
    r = _run([*EMBODIED, "run", "phototaxis", "--resume", str(out), "--quiet"])
    assert r.returncode == 0, r.stderr
    assert _summary(out)["status"] == "completed" and _summary(out)["steps"] == 800
    got, ref = _files(out), _files(reference[800])  # (genome snapshots follow the length)
    assert got["metrics"] == ref["metrics"] and got["receptions"] == ref["receptions"]
    r = _run([*EMBODIED, "run", "phototaxis", "--resume", str(out)])
    assert r.returncode == 0 and "completed all its 800 steps" in r.stdout, r.stderr


def test_a_resumed_run_records_only_if_its_run_did(tmp_path, reference):
    out = _stopped(tmp_path)  # a run made with no recording
    r = _run([*EMBODIED, "run", "phototaxis", "--resume", str(out), "--quiet"])
    assert r.returncode == 0, r.stderr
    assert not list(out.glob("*.rrd"))
    assert _files(out) == _files(reference[600])


def test_a_resume_asked_to_record_writes_the_file_it_names(tmp_path):
    out = _stopped(tmp_path)  # a run made with no recording
    rrd = tmp_path / "later.rrd"
    r = _run([*EMBODIED, "run", "phototaxis", "--resume", str(out), "--quiet", "--rrd", str(rrd)])
    assert r.returncode == 0, r.stderr
    assert rrd.is_file() and not list(tmp_path.glob("later.part*.rrd"))  # no part 2 of nothing


# ----------------------------------------------------------------------------- recordings


@pytest.mark.slow
def test_a_recording_cut_by_sigkill_is_repaired_on_resume(tmp_path):
    pytest.importorskip("rerun")
    from viz.repair import verify_recording

    out = tmp_path / "run"
    cmd = [*EMBODIED, "run", "phototaxis", "--steps", "100000", "--out", str(out), "--quiet"]
    # checkpoints more often than the logger's batches of 1,000 frames (5,000 steps)
    over = {"record.checkpoint_every": 3000}
    proc = subprocess.Popen([*cmd, *_sets(over)], stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    deadline = time.monotonic() + 300
    while not (out / "checkpoint.pkl.prev").exists():
        assert time.monotonic() < deadline and proc.poll() is None
        time.sleep(0.05)
    time.sleep(0.5)
    proc.kill()
    proc.wait(timeout=60)
    torn = verify_recording(out / "recording.rrd")
    assert torn is not None and "footer" in torn.lower()  # what rerun's verifier rejects
    header, _ = load_checkpoint(out)
    r = _run(
        [*EMBODIED, "run", "phototaxis", "--resume", str(out), "--steps", str(header["step"] + 100)]
    )
    assert r.returncode == 0, r.stderr
    assert "recording.rrd" in r.stderr and "rewritten" in r.stderr
    assert verify_recording(out / "recording.rrd") is None
    assert verify_recording(out / "recording.part2.rrd") is None
    # no frame missing between the two parts: the killed run's file holds every frame up
    # to the checkpoint its resume recorded from (the logger is synced at checkpoints)
    first, resumed = _frame_steps(out / "recording.rrd"), _frame_steps(out / "recording.part2.rrd")
    assert min(resumed) == header["step"] and max(first) >= header["step"] - 5
    assert set(range(0, header["step"] + 101, 5)) <= first | resumed


def test_a_recording_that_would_not_fit_stops_whole_and_the_run_goes_on(tmp_path):
    """The logger stops recording.rrd, closed with its footer, before rerun's own writer
    meets the limit; the recording is the viewer's copy, so the run warns and goes on."""
    pytest.importorskip("rerun")
    from viz.repair import verify_recording

    out, ref = tmp_path / "run", tmp_path / "reference"
    few = {"record.receptions": "accepted"}
    assert _run(_cli(ref, 3000, "--no-rrd", **few)).returncode == 0
    # recording.rrd (about 750 kB at 3,000 steps) is the file that would not fit in 600 kB
    r = _run(_cli(out, 3000, **few), preexec_fn=_limited(600_000))
    assert r.returncode == 0, r.stderr
    err = r.stderr.strip()
    assert len(err.splitlines()) == 1, err  # ours, and none of rerun's own lines
    assert err.startswith("warning: [Errno 27] File too large (the next frames would pass")
    assert f"size limit, 600,000 bytes): '{out / 'recording.rrd'}'" in err, err
    assert "the recording stops at step" in err and "the run goes on" in err
    s = _summary(out)
    assert s["status"] == "completed" and "recording.rrd" in s["recording_error"]
    assert _files(out) == _files(ref)  # the data are the run's, whole
    assert verify_recording(out / "recording.rrd") is None  # closed, with its footer
    steps = _frame_steps(out / "recording.rrd")
    assert steps == set(range(0, max(steps) + 1, 5)) and 500 < max(steps) < 3000
    assert f"its last frame sent is step {max(steps):,})" in err, err
    stop = int(err.split("the recording stops at step ")[1].split(" ")[0].replace(",", ""))
    series = _frame_steps(out / "recording.rrd", "/metrics/performance/mean")
    assert series == set(range(50, stop + 1, 50))  # the series up to where it stopped
    # the room near the limit is used (the frames go in smaller and smaller parts, each
    # measured on the file): the file fills more than what the limit leaves past the
    # spare the room check keeps (a sixteenth for the footer, and 256 kB)
    assert (out / "recording.rrd").stat().st_size > 0.8 * (600_000 - (256 << 10)) / (1 + 1 / 16)


def test_a_recording_near_its_limit_goes_on_in_smaller_parts(tmp_path):
    """The default run's batches are 1,000 frames: the one that does not fit whole is sent
    in smaller and smaller parts, each measured on the file, where the file stopped after
    its first part (0.73 MB under this 2 MB limit; 1.80 MB now)."""
    pytest.importorskip("rerun")
    from viz.repair import verify_recording

    out = tmp_path / "run"
    cmd = [*EMBODIED, "run", "phototaxis", "--steps", "30000", "--out", str(out), "--quiet"]
    r = _run([*cmd, "--set", "record.receptions=off"], preexec_fn=_limited(2_048_000))
    assert r.returncode == 0 and r.stderr.startswith("warning: [Errno 27]"), r.stderr
    assert verify_recording(out / "recording.rrd") is None
    assert (out / "recording.rrd").stat().st_size > 1_500_000


def test_a_resumed_run_keeps_saying_which_earlier_recording_stopped_short(tmp_path):
    """The summary and the report of every later session name the earlier part that
    stopped (the frames it lacks are not in any part), not only the session's own; and
    the viewer shows the gap as one: no robots after the part's last frame, and a hole
    in every plot, where it showed the last frame and drew lines across."""
    pytest.importorskip("rerun")
    out, few = tmp_path / "run", {"record.receptions": "accepted"}
    r = _run(_cli(out, 2000, **few), preexec_fn=_limited(600_000))
    assert r.returncode == 0, r.stderr
    stop = int(r.stderr.split("the recording stops at step ")[1].split(" ")[0].replace(",", ""))
    first = out / "recording.rrd"
    last = max(_frame_steps(first))
    why = _summary(out)["recording_error"]
    assert why.endswith(f"its last frame sent is step {last:,}") and stop < 2000
    assert _clear_steps(first, "/arena") == [last + 1]
    for steps, part in ((3000, 2), (3500, 3)):
        r = _run([*EMBODIED, "run", "phototaxis", "--resume", str(out), "--steps", str(steps)])
        assert r.returncode == 0, r.stderr
        assert "warning" not in r.stderr, r.stderr
        s = _summary(out)
        assert s["status"] == "completed" and s["steps"] == steps
        assert s["recording"] == str(out / f"recording.part{part}.rrd")
        assert "recording_error" not in s  # this session's part is whole
        assert s["recordings_incomplete"] == {"recording.rrd": {"error": why, "stopped_at": stop}}
        assert f"  earlier:    {first} (incomplete: {why})\n" in r.stdout
        assert _clear_steps(out / f"recording.part{part}.rrd", "/metrics") == [stop + 1]
    assert not _clear_steps(out / "recording.part2.rrd", "/arena")


def _clear_steps(path: Path, entity: str) -> list[int]:
    """The steps of the clears logged at ``entity`` in a recording."""
    import rerun as rr

    steps: list[int] = []
    for ch in rr.chunk.RrdReader(str(path)).stream().to_chunks():
        batch = ch.to_record_batch()
        if str(ch.entity_path) == entity and "Clear:is_recursive" in batch.schema.names:
            steps += batch.column("step").to_pylist()
    return steps


# the child's rerun writer meets the limit itself: the logger's room check is off, and a
# flush waits 5 s (rerun's writer can stop with a flush queued behind the failed write,
# which then never returns: about one run in three here)
UNCHECKED = textwrap.dedent(
    """
    import sys
    from embodied import runner
    from viz.logger import RerunLogger
    RerunLogger._room_for = lambda self, frames: frames
    RerunLogger.FILE_FLUSH_S = 5.0
    runner._check_rrd = lambda path, replace=False: None
    from embodied.cli import main
    sys.exit(main(sys.argv[1:]))
    """
)


def test_a_recording_write_that_fails_in_rerun_is_one_warning_line(tmp_path):
    """The file is left without its footer; the resume of the completed run gives it back."""
    pytest.importorskip("rerun")
    from viz.repair import verify_recording

    for k in range(2):
        out = tmp_path / f"run{k}"
        cmd = [sys.executable, "-c", UNCHECKED, *_cli(out, 800)[3:]]
        r = _run(cmd, preexec_fn=_limited(200_000), cwd=ROOT)  # and no hang at exit
        assert r.returncode == 0, r.stderr
        err = r.stderr.strip()
        assert len(err.splitlines()) == 1, err
        assert err.startswith(f"warning: [Errno 27] File too large: '{out / 'recording.rrd'}'")
        assert "; the file has no footer, which a resume of the run gives back)" in err, err
        assert _summary(out)["status"] == "completed"
        assert verify_recording(out / "recording.rrd") is not None
    r = _run([*EMBODIED, "run", "phototaxis", "--resume", str(out)])  # a completed run
    assert r.returncode == 0 and "nothing to do" in r.stdout, r.stderr
    why = "Missing RRD footer / no RRD manifests (cut short by its run)"
    assert r.stderr == f"warning: recording.rrd: {why}; rewritten with its footer\n"
    assert verify_recording(out / "recording.rrd") is None


def test_a_recording_writer_that_stops_is_left_and_the_process_exits(tmp_path):
    """A writer that takes nothing more (here a pipe nobody reads; a disk that hangs, or
    rerun's writer stopped with a flush queued behind its failed write) makes the flush
    time out; the run warns and goes on, and the process exits, where rerun's exit
    handler would wait on that writer for good."""
    pytest.importorskip("rerun")
    pipe = tmp_path / "pipe.rrd"
    os.mkfifo(pipe)
    child = UNCHECKED.replace("FILE_FLUSH_S = 5.0", "FILE_FLUSH_S = 2.0")
    cmd = [sys.executable, "-c", child, *_cli(tmp_path / "run", 800, "--rrd", str(pipe))[3:]]
    reader = os.open(pipe, os.O_RDONLY | os.O_NONBLOCK)  # never read: the pipe fills at once
    pipes = {"stdout": subprocess.PIPE, "stderr": subprocess.PIPE}
    proc = subprocess.Popen(cmd, text=True, cwd=ROOT, **pipes)
    try:
        _, err = proc.communicate(timeout=300)
    finally:
        proc.kill()
        os.close(reader)
    assert proc.returncode == 0, err
    assert len(err.strip().splitlines()) == 1, err
    assert f"[Errno 110] rerun's writer did not finish within 2 s: '{pipe}'" in err, err


def test_a_copied_run_folder_resumes_with_its_own_recordings(tmp_path):
    pytest.importorskip("rerun")
    from viz.repair import verify_recording

    out = tmp_path / "run"
    cmd = [sys.executable, "-c", UNCHECKED, *_cli(out, 800)[3:]]
    assert _run(cmd, preexec_fn=_limited(200_000), cwd=ROOT).returncode == 0
    assert verify_recording(out / "recording.rrd") is not None  # cut without its footer
    copy = tmp_path / "copy"
    shutil.copytree(out, copy)  # config.json still names run/recording.rrd
    r = _run(_cli(copy, 1000, resume=True))  # extended by 200 steps
    assert r.returncode == 0, r.stderr
    assert "recording.rrd" in r.stderr and "rewritten with its footer" in r.stderr, r.stderr
    assert verify_recording(copy / "recording.rrd") is None  # the copy's own one, repaired
    assert verify_recording(out / "recording.rrd") is not None  # the original untouched
    assert (copy / "recording.part2.rrd").is_file() and not (out / "recording.part2.rrd").exists()


def test_rrd_refuses_an_existing_file_a_pipe_or_a_device_before_work(tmp_path):
    taken = tmp_path / "other.rrd"
    taken.write_bytes(b"another run's recording")
    pipe = tmp_path / "pipe.rrd"
    os.mkfifo(pipe)
    full = tmp_path / "full.rrd"
    full.symlink_to("/dev/full")
    for path, allowed in ((taken, "does not exist yet"), (pipe, "regular"), (full, "regular")):
        out = tmp_path / f"run-{path.stem}"
        r = _run(_cli(out, 100, "--rrd", str(path)))
        assert r.returncode == 2 and r.stderr.startswith("error: --rrd"), r.stderr
        assert allowed in r.stderr and len(r.stderr.strip().splitlines()) == 1, r.stderr
        assert not out.exists()
    proc = tmp_path / "proc.rrd"  # a regular file to stat, that rerun cannot write
    proc.symlink_to("/proc/self/status")
    if Path("/proc/self/status").is_file():
        r = _run(_cli(tmp_path / "run-proc", 100, "--rrd", str(proc), "--force"))
        assert r.returncode == 2 and r.stderr.startswith("error: --rrd"), r.stderr
        assert "a file rerun can write" in r.stderr and "Traceback" not in r.stderr
        assert not (tmp_path / "run-proc").exists()
    assert taken.read_bytes() == b"another run's recording"
    r = _run(_cli(tmp_path / "forced", 100, "--rrd", str(taken), "--force"))
    assert r.returncode == 0, r.stderr


def _frame_steps(path: Path, entity: str = "/arena/robots") -> set[int]:
    import rerun as rr

    steps: set[int] = set()
    for ch in rr.chunk.RrdReader(str(path)).stream().to_chunks():
        if str(ch.entity_path) == entity:
            steps |= {s for s in ch.to_record_batch().to_pydict().get("step", []) if s is not None}
    return steps


def test_bad_recording_path_or_shorter_steps_are_refused_before_work(tmp_path):
    out = tmp_path / "new"
    r = _run(_cli(out, 600, "--rrd", str(tmp_path / "missing" / "x.rrd")))
    assert r.returncode == 2 and r.stderr.startswith("error: --rrd")
    assert r.stderr.rstrip().endswith(": a file in an existing, writable folder")
    assert not out.exists()  # nothing left behind, not even the lock
    (tmp_path / "folder.rrd").mkdir()
    r = _run(_cli(out, 600, "--rrd", str(tmp_path / "folder.rrd")))
    assert r.stderr == f"error: --rrd = '{tmp_path / 'folder.rrd'}': a file name, not a folder's\n"
    assert r.returncode == 2 and not out.exists()
    stopped = _stopped(tmp_path)
    before = _contents(stopped)
    r = _resume(stopped, 300)
    assert r.returncode == 2 and "at least the 450 steps" in r.stderr
    assert _contents(stopped) == before


def test_when_both_checkpoints_fail_the_one_line_names_both(tmp_path):
    from embodied.checkpoint import MAGIC, CheckpointError

    (tmp_path / "checkpoint.pkl").write_bytes(b"not a checkpoint at all")
    (tmp_path / "checkpoint.pkl.prev").write_bytes(MAGIC + b'{"format": 6')
    with pytest.raises(CheckpointError) as exc:
        load_checkpoint(tmp_path)
    msg = str(exc.value)
    assert "\n" not in msg and "checkpoint.pkl'" in msg and "checkpoint.pkl.prev:" in msg
    cur, prev = msg.split("; checkpoint.pkl.prev: ")
    assert "bad magic" in cur and "readable header" in prev, msg
    (tmp_path / "checkpoint.pkl.prev").write_bytes(b"not a checkpoint either")
    with pytest.raises(CheckpointError, match="bad magic.*checkpoint.pkl.prev: the same$"):
        load_checkpoint(tmp_path)

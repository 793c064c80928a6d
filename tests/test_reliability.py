"""Checkpoints and resume, interruption of real processes, damaged files, fuzzed configs."""

from __future__ import annotations

import csv
import json
import pickle
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from embodied.check import robot_gaps
from embodied.checkpoint import MAGIC, load_checkpoint
from embodied.cli import main
from embodied.config import ConfigError
from embodied.runner import RunOptions, run_scenario
from embodied.scenario import get_scenario

ROOT = Path(__file__).resolve().parents[1]
SCRIPT = ROOT / "scenarios" / "phototaxis.py"


def _files(folder: Path) -> dict[str, object]:
    g = np.load(folder / "genomes.npy")
    return {
        "metrics": (folder / "metrics.csv").read_text(),
        "receptions": (folder / "receptions.csv").read_text(),
        "steps": g["steps"].tolist(),
        "genomes": g["genomes"].tobytes(),
        "founders": g["founders"].tobytes(),
        "sources": g["sources"].tobytes(),
        "times": g["times"].tobytes(),
    }


def _phototaxis_40(protocol: str = "pgta", **over):
    sc = get_scenario("phototaxis")
    return sc, sc.config(
        {
            "run.steps": 600,
            "robots.count": 40,
            "arena.scale_with_robots": False,
            "exchange.protocol": protocol,
            "record.every": 50,
            "record.checkpoint_every": 200,
            "run.resync_every": 300,
            "record.receptions": "all",
            "exchange.medea.lifetime": 150,
            **over,
        }
    )


@pytest.mark.parametrize("protocol", ["pgta", "medea"])
def test_resumed_run_equals_uninterrupted_run_bit_for_bit(tmp_path, protocol):
    sc, cfg = _phototaxis_40(protocol)
    whole = run_scenario(sc, cfg, RunOptions(out=tmp_path / "whole", no_rrd=True, quiet=True))
    # stopped between checkpoints (200, 400) and 50 steps after a sync point (300)
    part = run_scenario(
        sc, cfg, RunOptions(out=tmp_path / "part", no_rrd=True, quiet=True, max_steps=350)
    )
    assert part.summary["steps"] == 350
    header, stopped = load_checkpoint(tmp_path / "part")
    assert (header["step"], stopped["sync_step"]) == (350, 300)
    again = run_scenario(
        sc, cfg, RunOptions(out=tmp_path / "part", resume=True, no_rrd=True, quiet=True)
    )
    assert whole.exit_code == part.exit_code == again.exit_code == 0
    assert _files(tmp_path / "whole") == _files(tmp_path / "part")
    _, a = load_checkpoint(tmp_path / "whole")
    _, b = load_checkpoint(tmp_path / "part")
    assert a["state_hash"] == b["state_hash"]
    np.testing.assert_array_equal(a["genome"], b["genome"])
    # contacts were present: the bit-identity is not a contact-free special case
    w = sc.world(cfg)
    w.load_state_dict(pickle.loads(a["sync_state"]))
    assert w.step_index == 600 and robot_gaps(w)[0].min() < 0.0
    assert whole.summary["genes_accepted"] > 0


def test_checkpoint_cadence_does_not_change_the_run(tmp_path):
    sc, every_200 = _phototaxis_40()
    _, end_only = _phototaxis_40(**{"record.checkpoint_every": 0})
    run_scenario(sc, every_200, RunOptions(out=tmp_path / "a", no_rrd=True, quiet=True))
    run_scenario(sc, end_only, RunOptions(out=tmp_path / "b", no_rrd=True, quiet=True))
    assert _files(tmp_path / "a") == _files(tmp_path / "b")


def test_replay_that_misses_the_saved_state_is_refused(tmp_path, capsys):
    from embodied import checkpoint

    sc, cfg = _phototaxis_40(**{"run.steps": 360})
    run_scenario(sc, cfg, RunOptions(out=tmp_path / "r", no_rrd=True, quiet=True, max_steps=350))
    header, payload = load_checkpoint(tmp_path / "r")
    payload["state_hash"] = "0" * 64  # what other code or hardware would replay to
    checkpoint.save_checkpoint(tmp_path / "r", payload, header["step"])
    with pytest.raises(ConfigError, match="replay to the saved state"):
        run_scenario(sc, cfg, RunOptions(out=tmp_path / "r", resume=True, no_rrd=True, quiet=True))


def test_format_4_checkpoint_resumes_from_its_own_step(tmp_path, monkeypatch):
    """A checkpoint of the previous layout (the whole state at its step) still resumes."""
    from embodied import checkpoint

    sc, cfg = _phototaxis_40()
    run_scenario(sc, cfg, RunOptions(out=tmp_path / "r", no_rrd=True, quiet=True, max_steps=350))
    header, new = load_checkpoint(tmp_path / "r")
    world = sc.world(cfg)
    world.load_state_dict(pickle.loads(new["sync_state"]))
    for _ in range(header["step"] - new["sync_step"]):
        world.step()
    old = {"scenario": new["scenario"], "world": world.state_dict(), "recorder": new["recorder"]}
    monkeypatch.setattr(checkpoint, "FORMAT", 4)
    checkpoint.save_checkpoint(tmp_path / "r", old, header["step"])
    monkeypatch.undo()
    again = run_scenario(
        sc, cfg, RunOptions(out=tmp_path / "r", resume=True, no_rrd=True, quiet=True)
    )
    assert again.exit_code == 0 and again.summary["steps"] == 600
    rows = [int(r["step"]) for r in csv.DictReader((tmp_path / "r" / "metrics.csv").open())]
    assert rows == list(range(50, 601, 50))


def test_run_recorded_with_genomes_npz_resumes_into_genomes_npy(tmp_path):
    """A run folder from before genomes.npy (snapshots in genomes.npz) resumes exactly."""
    sc = get_scenario("phototaxis")
    over = {"run.steps": 300, "robots.count": 12, "record.genomes_every": 25}
    cfg = sc.config({**over, "record.checkpoint_every": 100})
    run_scenario(sc, cfg, RunOptions(out=tmp_path / "whole", no_rrd=True, quiet=True))
    opts = {"no_rrd": True, "quiet": True}
    run_scenario(sc, cfg, RunOptions(out=tmp_path / "part", max_steps=200, **opts))
    part = tmp_path / "part"
    g = np.load(part / "genomes.npy")
    np.savez(part / "genomes.npz", **{name: g[name] for name in g.dtype.names})
    (part / "genomes.npy").unlink()
    run_scenario(sc, cfg, RunOptions(out=part, resume=True, **opts))
    assert not (part / "genomes.npz").exists()
    assert _files(tmp_path / "whole") == _files(part)


def test_resume_refuses_missing_or_foreign_genome_snapshots(tmp_path, capsys):
    out = _finished_run(tmp_path)
    snap = (out / "genomes.npy").read_bytes()
    (out / "genomes.npy").unlink()
    code = main(["run", "phototaxis", "--resume", str(out), "--steps", "400", "--no-rrd"])
    assert code == 2 and "genomes.npy" in capsys.readouterr().err
    (out / "genomes.npy").write_bytes(snap[:300])
    code = main(["run", "phototaxis", "--resume", str(out), "--steps", "400", "--no-rrd"])
    assert code == 2 and "genomes.npy" in capsys.readouterr().err
    assert (out / "genomes.npy").read_bytes() == snap[:300], "a refused resume touched it"


def _command(out: Path, steps: int, *extra: str) -> list[str]:
    """The phototaxis script with 10 robots, checkpoints every 300 steps, rows every 100."""
    return [
        sys.executable,
        str(SCRIPT),
        "--steps",
        str(steps),
        "--robots",
        "10",
        "--no-rrd",
        "--out",
        str(out),
        "--set",
        "record.checkpoint_every=300",
        "--set",
        "record.every=100",
        *extra,
    ]


def _start(out: Path, *extra: str) -> subprocess.Popen[str]:
    return subprocess.Popen(
        _command(out, 1_000_000, *extra), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
    )


def _wait_for_checkpoints(out: Path, proc: subprocess.Popen[str], count: int = 2) -> None:
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline:
        if (out / "checkpoint.pkl.prev").exists() and (out / "checkpoint.pkl").exists():
            rows = (out / "metrics.csv").read_text().count("\n") - 1
            if rows >= 3 * count:
                return
        assert proc.poll() is None, proc.stderr.read() if proc.stderr else ""
        time.sleep(0.05)
    raise AssertionError("the run wrote no checkpoints in time")


def _check_rows(out: Path, final: int) -> list[int]:
    """Rows every 100 steps without gaps or repeats, plus the finished run's last row."""
    steps = [int(r["step"]) for r in csv.DictReader((out / "metrics.csv").open())]
    expect = list(range(100, final + 1, 100))
    if final % 100:
        expect.append(final)
    assert steps == expect, steps
    return steps


@pytest.mark.slow
@pytest.mark.parametrize(("sig", "code"), [(signal.SIGTERM, 143), (signal.SIGINT, 130)])
def test_signal_stops_cleanly_and_resumes(tmp_path, sig, code):
    out = tmp_path / "run"
    proc = _start(out)
    _wait_for_checkpoints(out, proc)
    proc.send_signal(sig)
    stdout, _ = proc.communicate(timeout=120)
    assert proc.returncode == code
    assert "--resume" in stdout
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "interrupted"
    stopped = summary["steps"]
    header, _ = load_checkpoint(out)
    assert header["step"] == stopped  # a final checkpoint at the stopping step
    r = subprocess.run(
        [
            sys.executable,
            str(SCRIPT),
            "--resume",
            str(out),
            "--steps",
            str(stopped + 450),
            "--no-rrd",
            "--quiet",
        ],
        capture_output=True,
        text=True,
        timeout=300,
        check=False,
    )
    assert r.returncode == 0, r.stderr
    _check_rows(out, stopped + 450)
    # the same run, never stopped: the signal came at an arbitrary step, between
    # checkpoints, yet the resumed run is this one bit for bit
    whole = tmp_path / "whole"
    cmd = _command(whole, stopped + 450, "--quiet")
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=300, check=False)
    assert r.returncode == 0, r.stderr
    for name in ("metrics.csv", "receptions.csv"):
        assert (whole / name).read_text() == (out / name).read_text(), name


def test_sigkill_resumes_from_last_checkpoint_without_duplicate_rows(tmp_path):
    out = tmp_path / "run"
    proc = _start(out)
    _wait_for_checkpoints(out, proc, count=3)
    proc.kill()
    proc.wait(timeout=60)
    rows_before = (out / "metrics.csv").read_text().count("\n") - 1
    header, _ = load_checkpoint(out)
    target = header["step"] + 600
    r = subprocess.run(
        [
            sys.executable,
            str(SCRIPT),
            "--resume",
            str(out),
            "--steps",
            str(target),
            "--no-rrd",
            "--quiet",
        ],
        capture_output=True,
        text=True,
        timeout=300,
        check=False,
    )
    assert r.returncode == 0, r.stderr
    _check_rows(out, target)
    assert rows_before >= header["step"] // 100  # rows after the checkpoint were cut and redone
    recs = list(csv.DictReader((out / "receptions.csv").open()))
    rsteps = [int(x["step"]) for x in recs]
    assert rsteps == sorted(rsteps)


def _finished_run(tmp_path: Path) -> Path:
    out = tmp_path / "run"
    code = main(
        [
            "run",
            "phototaxis",
            "--steps",
            "200",
            "--robots",
            "6",
            "--no-rrd",
            "--quiet",
            "--out",
            str(out),
        ]
    )
    assert code == 0
    return out


def _snapshot(folder: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in sorted(folder.iterdir())}


@pytest.mark.parametrize("damage", ["flip", "truncate", "version", "format", "magic"])
def test_damaged_or_incompatible_checkpoint_is_rejected_and_nothing_is_touched(
    tmp_path, damage, capsys
):
    out = _finished_run(tmp_path)
    for name in ("checkpoint.pkl", "checkpoint.pkl.prev"):
        p = out / name
        if not p.exists():
            continue
        raw = p.read_bytes()
        if damage == "flip":
            raw = raw[:-100] + bytes([raw[-100] ^ 0xFF]) + raw[-99:]
        elif damage == "truncate":
            raw = raw[: len(raw) // 2]
        elif damage == "version":
            line_end = raw.index(b"\n", len(MAGIC))
            header = json.loads(raw[len(MAGIC) : line_end])
            header["package_version"] = "99.0.0"
            raw = MAGIC + json.dumps(header).encode() + raw[line_end:]
        elif damage == "format":
            line_end = raw.index(b"\n", len(MAGIC))
            header = json.loads(raw[len(MAGIC) : line_end])
            header["format"] = 2
            raw = MAGIC + json.dumps(header).encode() + raw[line_end:]
        else:
            raw = b"not a checkpoint" + raw
        p.write_bytes(raw)
    before = _snapshot(out)
    capsys.readouterr()
    code = main(["run", "phototaxis", "--resume", str(out), "--steps", "400", "--no-rrd"])
    assert code == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("error: checkpoint = ") and "\n" not in err
    assert {
        "flip": "corrupted",
        "truncate": "truncated",
        "version": "99.0.0",
        "format": "checkpoint format 3, 4, 5 or 6 (found 2)",
        "magic": "bad magic",
    }[damage] in err
    assert _snapshot(out) == before


def test_damaged_current_checkpoint_falls_back_to_previous_and_says_so(tmp_path, capsys):
    sc, cfg = _phototaxis_40(**{"record.checkpoint_every": 100})
    whole = tmp_path / "whole"
    run_scenario(sc, cfg, RunOptions(out=whole, no_rrd=True, quiet=True))
    assert not (whole / "checkpoint.pkl.prev").exists()  # a completed run needs one only
    out = tmp_path / "run"
    run_scenario(sc, cfg, RunOptions(out=out, no_rrd=True, quiet=True, max_steps=350))
    (out / "checkpoint.pkl").write_bytes(b"garbage")
    header, _ = load_checkpoint(out)
    assert header["step"] == 300
    capsys.readouterr()
    res = run_scenario(sc, cfg, RunOptions(out=out, resume=True, no_rrd=True, quiet=True))
    err = capsys.readouterr().err
    assert res.exit_code == 0
    assert "warning: checkpoint = " in err and "bad magic" in err
    assert "resuming from checkpoint.pkl.prev (step 300) instead" in err
    assert _files(out) == _files(whole)


def test_resume_refuses_configuration_changes(tmp_path, capsys):
    out = _finished_run(tmp_path)
    code = main(["run", "phototaxis", "--resume", str(out), "--set", "exchange.rate=0.9"])
    assert code == 2
    assert "not changeable when resuming" in capsys.readouterr().err


def test_numerical_error_stops_the_run_with_a_checkpoint_from_before(tmp_path):
    sc = get_scenario("phototaxis")
    base_reward = sc.reward

    def poisoned(cfg):
        inner = base_reward(cfg)

        def f(p):
            r = inner(p)
            return r * np.nan if p.step >= 250 else r

        return f

    bad = type(sc)(**{**sc.__dict__, "reward": poisoned})
    cfg = bad.config({"run.steps": 1000, "robots.count": 6, "record.checkpoint_every": 100})
    res = run_scenario(bad, cfg, RunOptions(out=tmp_path / "r", no_rrd=True, quiet=True))
    assert res.exit_code == 1
    s = res.summary
    assert s["status"] == "failed" and "performance" in s["error"] and "step 251" in s["error"]
    header, _ = load_checkpoint(tmp_path / "r")
    assert header["step"] == 200
    clamp = bad.config({"run.steps": 400, "robots.count": 6, "record.numeric_guard": "clamp"})
    res = run_scenario(bad, clamp, RunOptions(out=tmp_path / "c", no_rrd=True, quiet=True))
    assert res.exit_code == 0 and res.summary["steps"] == 400


KEYS = {
    "exchange.range": st.one_of(st.floats(allow_nan=True), st.text(max_size=4), st.integers()),
    "exchange.rate": st.floats(-2, 3),
    "exchange.protocol": st.sampled_from(["pgta", "medea", "none", "x", ""]),
    "mutation.sigma": st.floats(-1, 2),
    "robots.count": st.integers(-5, 30),
    "run.dt": st.floats(-0.5, 2),
    "controller.kind": st.sampled_from(
        ["perceptron", "mlp", "elman", "rules", "braitenberg", "constant", "lstm"]
    ),
    "sensors.ir.model": st.sampled_from(["ray", "enki", "none", "table", "sonar"]),
    "controller.inputs": st.sampled_from(["[]", '["ir"]', '["light","ground"]', '["x"]']),
    "energy.capacity": st.floats(-10, 100),
    "arena.scale_with_robots": st.sampled_from(["true", "false", "maybe"]),
    "no.such": st.integers(),
}


@settings(
    max_examples=40,
    deadline=None,
    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
)
@given(
    st.dictionaries(st.sampled_from(sorted(KEYS)), st.none(), max_size=4).flatmap(
        lambda d: st.fixed_dictionaries({k: KEYS[k] for k in d})
    )
)
def test_fuzzed_configurations_run_or_fail_cleanly(tmp_path_factory, values):
    out = tmp_path_factory.mktemp("fuzz") / "run"
    sets = []
    for k, v in values.items():
        sets += ["--set", f"{k}={v}"]
    code = main(
        [
            "run",
            "phototaxis",
            "--steps",
            "5",
            "--robots",
            "5",
            "--no-rrd",
            "--quiet",
            "--out",
            str(out),
            *sets,
        ]
    )
    assert code in (0, 2)
    if code == 2:
        assert not out.exists()
    else:
        assert (out / "summary.json").exists()


def test_format_3_checkpoint_without_station_draws_still_loads(tmp_path, monkeypatch):
    from embodied import checkpoint

    sc = get_scenario("survival")
    cfg = sc.config({"run.steps": 50, "robots.count": 8, "arena.scale_with_robots": False})
    world = sc.world(cfg)
    for _ in range(20):
        world.step()
    state = world.state_dict()
    del state["noise_blocks"]["stations"]
    monkeypatch.setattr(checkpoint, "FORMAT", 3)
    checkpoint.save_checkpoint(tmp_path, {"world": state}, world.step_index)
    monkeypatch.undo()
    header, payload = load_checkpoint(tmp_path)
    assert header["format"] == 3
    again = sc.world(cfg)
    again.load_state_dict(payload["world"])
    assert again._station_draws.state()[1] == again._station_draws.k
    again.step()

"""The benchmark and soak scripts run (a few steps each; figures are not asserted)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def _script(name: str, *args: str, timeout: int) -> subprocess.CompletedProcess:
    cmd = [sys.executable, str(ROOT / "benchmarks" / name), *args]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=timeout, check=False)


@pytest.mark.slow
def test_throughput_script_runs_quickly(tmp_path):
    out = tmp_path / "bench.json"
    r = _script(
        "throughput.py",
        *("--quick", "--robots", "10", "100", "--batch", "10,4", "--json", str(out)),
        timeout=600,
    )
    assert r.returncode == 0, r.stderr
    doc = json.loads(out.read_text())
    assert [(row["robots"], row["batch"]) for row in doc["rows"]] == [(10, 1), (100, 1), (10, 4)]
    for row in doc["rows"]:
        # figures, not bounds: timings are for docs/performance.md, never for a test
        assert row["steps_per_s"] > 0 and row["floor_ratio"] > 0 and row["rss_mb"] > 0
        assert ("rerun_slowdown" in row) == (row["batch"] == 1)
        assert ("recording_slowdown" in row) == (row["batch"] == 1)
    assert "10 x 4 robots" in r.stdout and "recording (run folder and rrd) +" in r.stdout


@pytest.mark.slow
def test_throughput_script_reports_the_monee_step(tmp_path):
    out = tmp_path / "bench.json"
    args = ("--quick", "--no-rerun", "--protocol", "monee", "--robots", "20", "--json", str(out))
    r = _script("throughput.py", *args, timeout=600)
    assert r.returncode == 0, r.stderr
    (row,) = json.loads(out.read_text())["rows"]
    assert row["protocol"] == "monee" and row["robots"] == 20 and row["steps_per_s"] > 0
    assert r.stdout.lstrip().startswith("monee")


@pytest.mark.slow
def test_throughput_script_reports_the_odneat_step(tmp_path):
    out = tmp_path / "bench.json"
    args = ("--quick", "--no-rerun", "--protocol", "odneat", "--robots", "20", "--batch", "20,2")
    r = _script("throughput.py", *args, "--json", str(out), timeout=600)
    assert r.returncode == 0, r.stderr
    rows = json.loads(out.read_text())["rows"]
    assert [row["protocol"] for row in rows] == ["odneat", "odneat"]
    assert all(row["steps_per_s"] > 0 for row in rows)


def test_snapshot_script_runs_and_refuses_bad_counts():
    r = _script("snapshots.py", "--robots", "10", "--count", "5", timeout=300)
    assert r.returncode == 0, r.stderr
    assert "10 robots, 5 snapshots: snapshot 1:" in r.stdout and "snapshot 5:" in r.stdout
    r = _script("snapshots.py", "--count", "0", timeout=300)
    assert r.returncode == 2 and "--count" in r.stderr


@pytest.mark.slow
def test_soak_short_version_keeps_invariants_and_memory_flat(tmp_path):
    out = tmp_path / "soak.json"
    args = ["--steps", "10000", "--robots", "100", "--json", str(out)]
    r = _script("soak.py", *args, "--out", str(tmp_path / "run"), "--quiet", timeout=900)
    assert r.returncode == 0, r.stderr + r.stdout
    doc = json.loads(out.read_text())
    assert doc["failures"] == [] and len(doc["samples"]) == 50
    assert doc["rss_last_mb"] - doc["samples"][10]["rss_mb"] < 50  # no growth after warm-up
    assert (tmp_path / "run" / "receptions.csv").stat().st_size > 1_000_000


@pytest.mark.slow
def test_state_hash_script_prints_one_hash_per_case():
    r = _script("state_hashes.py", "--steps", "4", timeout=900)
    assert r.returncode == 0, r.stderr
    lines = r.stdout.splitlines()
    names = [line.split()[0] for line in lines]
    assert len(names) == len(set(names)) >= 30
    assert {n.split(":")[0] for n in names[:31]} == {
        "scenario",
        "phototaxis",
        "navigation",
        "resume",
    }
    assert names[31:] == [
        "navigation:odneat",
        "foraging:monee",
        "foraging:split",
        "survival:food",
        "box_pushing:respawn",
        "box_pushing:two-lamps",
        "survival:stations-run-empty",
        "box_pushing:lanes",
    ]  # appended, never inserted
    for line in lines:
        _, steps, state, extra = line.split()
        assert steps == "4" and len(state) == 32 and len(extra) == 16


@pytest.mark.slow
def test_bundle_call_script_runs():
    r = _script("bundle_calls.py", timeout=600)
    assert r.returncode == 0, r.stderr
    assert "one structref of 40" in r.stdout and "40 positional arrays" in r.stdout


@pytest.mark.slow
def test_compile_census_lists_what_a_cold_run_compiles(tmp_path):
    import os

    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path / "cache")}
    script = str(ROOT / "benchmarks" / "compile_census.py")
    cmd = [sys.executable, script, "--steps", "2", "--top", "1000", "--stages"]
    r = subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=900)
    assert r.returncode == 0, r.stderr
    head, _, *rows = r.stdout.splitlines()
    assert "phototaxis, 2 steps" in head and "compilations" in head
    at = rows.index("stages of all compilations:")
    rows, stages = rows[:at], rows[at + 1 :]
    assert "not timed" not in r.stdout  # every stage's method is in this numba
    own = float(head.split(" compilations, ")[1].split(" s ")[0])
    parts = [float(x.split()[0]) for x in stages if "of which" not in x]
    assert len(parts) == 5 and all(x > 0 for x in parts)
    assert sum(parts) == pytest.approx(own, abs=0.2)  # the stages and the rest make the whole
    names = " ".join(rows)
    assert "embodied.sensors.sense_kernel  ((the run))" in names
    assert "embodied.exchange.pgta.pgta_step  ((the run))" in names
    # the error path of a slice copy and numba's sort stay out of the quick start's kernels
    assert "raise_with_shape_context" not in names and "quicksort" not in names


def test_vs_roborobo_writes_the_template_with_its_settings_and_refuses_a_bare_folder(tmp_path):
    """The Roborobo comparison changes only the keys it names in the template (robot and
    step counts, batch mode, no display, no logs) and appends one the template lacks;
    without a built roborobo3 folder it stops in one line. Roborobo itself is not
    installed here: docs/performance.md has the pairs measured with it."""
    sys.path.insert(0, str(ROOT / "benchmarks"))
    try:
        from vs_roborobo import SETTINGS, bench_config
    finally:
        sys.path.pop(0)
    template = (
        "gInitialNumberOfRobots = 200\ngBatchMode = false\n# gMaxIt = 5 (a comment)\n"
        "gMaxIt = 80400 #-1\ngDisplayMode = 1\ngSensorRange = 16\n"
    )
    out = bench_config(template, 20, 1000)
    lines = [ln.partition("=") for ln in out.splitlines() if ln and not ln.startswith("#")]
    keys = {k.strip(): v.strip() for k, _, v in lines}
    assert keys["gInitialNumberOfRobots"] == "20" and keys["gMaxIt"] == "1000"
    assert keys["gSensorRange"] == "16"  # the template's own
    assert all(keys[k] == v for k, v in SETTINGS.items())  # set or appended
    assert "# gMaxIt = 5 (a comment)" in out
    r = _script("vs_roborobo.py", "--roborobo", str(tmp_path), timeout=60)
    assert r.returncode == 2 and r.stderr == (
        f"error: --roborobo = {tmp_path}: a built roborobo3 folder (roborobo, "
        "config/template_medea.properties)\n"
    )
    r = _script("vs_roborobo.py", "--roborobo", str(tmp_path), "--pairs", "0", timeout=60)
    assert r.returncode == 2 and r.stderr == "error: --pairs = 0: at least 1\n"

"""Sweeps: same numbers on every backend and worker count, resume, failures, report."""

from __future__ import annotations

import csv
import json
import math
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from embodied.scenario import get_scenario
from embodied.sweep import make_plan, report, run_seed, run_sweep, same_plan, sweep_main

FIXED = {"run.steps": 200, "robots.count": 6, "record.every": 50}
GRID = {"exchange.protocol": ["pgta", "none"]}


def _numbers(out: Path) -> list[dict[str, str]]:
    with open(out / "results.csv") as f:
        rows = list(csv.DictReader(f))
    for r in rows:
        r.pop("wall_time_s")
    return rows


def test_seeds_come_from_the_sweep_seed_and_replicate_only():
    assert run_seed(0, 3) == run_seed(0, 3) != run_seed(1, 3)
    plan = make_plan("phototaxis", GRID, 3, 7)
    by_rep = {}
    for run in plan["runs"]:
        by_rep.setdefault(run["replicate"], set()).add(run["seed"])
    assert all(len(s) == 1 for s in by_rep.values())  # paired across conditions
    assert len({next(iter(s)) for s in by_rep.values()}) == 3


def test_run_seeds_are_doubles_and_the_values_runs_always_used():
    """Replicate seeds read back exactly through a double (JSON readers), and are the
    values every sweep has run with: the 63-bit child rounded to the nearest double."""
    seeds = [run["seed"] for run in make_plan("phototaxis", {}, 4, 0)["runs"]]
    assert seeds[0] == 4334430513956379136
    assert all(float(s) == s and 0 <= s < 2**63 for s in seeds)
    sc = get_scenario("phototaxis")
    assert all(sc.config({"run.seed": s}).run.seed == s for s in seeds)


def test_a_plan_written_with_unrounded_seeds_is_the_same_sweep():
    import numpy as np

    plan = make_plan("phototaxis", GRID, 2, 0, FIXED)
    old = json.loads(json.dumps(plan))
    for run in old["runs"]:  # what sweep.json recorded before the seeds were rounded
        ss = np.random.SeedSequence(0).spawn(run["replicate"] + 1)[run["replicate"]]
        run["seed"] = int(ss.generate_state(1, np.uint64)[0] >> np.uint64(1))
    assert old != json.loads(json.dumps(plan))
    assert same_plan(old, plan)
    old["runs"][1]["seed"] += 2**12  # a seed that rounds elsewhere is another sweep
    assert not same_plan(old, plan)
    assert not same_plan({**old, "runs": "nonsense"}, plan)


def test_local_sweep_is_identical_with_one_or_two_workers(tmp_path):
    plan = make_plan("phototaxis", GRID, 2, 0, FIXED)
    a = run_sweep(plan, tmp_path / "w1", workers=1, quiet=True)
    b = run_sweep(plan, tmp_path / "w2", workers=2, quiet=True)
    assert a["completed"] == b["completed"] == 4
    assert _numbers(tmp_path / "w1") == _numbers(tmp_path / "w2")
    rows = _numbers(tmp_path / "w1")
    assert {r["param:exchange.protocol"] for r in rows} == {"pgta", "none"}
    assert all(r["status"] == "completed" and r["steps"] == "200" for r in rows)
    summary = list(csv.DictReader(open(tmp_path / "w1" / "summary.csv")))
    assert len(summary) == 2 and "final:mean_performance:ci_low" in summary[0]
    pytest.importorskip("matplotlib")
    assert (tmp_path / "w1" / "mean_performance.png").stat().st_size > 1000


def test_ray_backend_gives_the_same_numbers(tmp_path):
    ray = pytest.importorskip(
        "ray", reason="Ray is not installed (pip install -e '.[ray]' in the clone)"
    )
    plan = make_plan("phototaxis", GRID, 2, 0, FIXED)
    run_sweep(plan, tmp_path / "local", workers=2, quiet=True)
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    try:
        run_sweep(plan, tmp_path / "ray", backend="ray", quiet=True)
    finally:
        ray.shutdown()
    assert _numbers(tmp_path / "local") == _numbers(tmp_path / "ray")
    assert (tmp_path / "ray" / "runs" / "c000-r000" / "genomes.npy").exists()


def test_summary_averages_only_the_runs_that_completed(tmp_path, capsys):
    """A run stopped early ends at an earlier step than the finished ones: its last row
    is in results.csv but not in its condition's mean, and a condition with no run
    finished says so instead of printing a mean."""
    plan = make_plan("straight_line", {}, 3, 0, {"run.steps": 60, "robots.count": 4})
    out = tmp_path / "s"
    run_sweep(plan, out, workers=1, quiet=True)
    stopped = out / "runs" / "c000-r002" / "summary.json"
    doc = json.loads(stopped.read_text())
    stopped.write_text(json.dumps({**doc, "status": "interrupted"}))
    key = "final:mean_performance"
    finals = {int(r["run"]): float(r[key]) for r in _numbers(out)}
    summary = report(out)
    (row,) = summary["summary"]
    assert row["completed"] == 2 and row[key] == pytest.approx((finals[0] + finals[1]) / 2)
    if summary["plots"]:  # with matplotlib: the curves' n counts the finished runs
        from embodied.sweep import mean_band, read_metrics

        runs = [read_metrics(out / "runs" / f"c000-r00{k}") for k in (0, 1)]
        assert mean_band(runs, "mean_performance")[3] == 2
    from embodied.sweep import _print_summary

    def stop(folder: str) -> None:
        done = out / "runs" / folder / "summary.json"
        done.write_text(json.dumps({**json.loads(done.read_text()), "status": "interrupted"}))

    stop("c000-r001")  # one run left: a mean, and no interval (not one of zero width)
    (row,) = report(out)["summary"]
    assert row[key] == pytest.approx(finals[0])
    assert math.isnan(row[key + ":ci_low"]) and math.isnan(row[key + ":ci_high"])
    _print_summary(report(out), out)
    assert f"final mean performance {finals[0]:.3f} (one run: no interval)\n" in (
        capsys.readouterr().out
    )
    stop("c000-r000")
    summary = report(out)
    assert math.isnan(summary["summary"][0][key])
    assert summary["plots"] == []  # no curve of runs that stopped at different steps
    _print_summary(summary, out)
    assert "condition 0 all runs: no run completed yet" in capsys.readouterr().out


def test_a_sweep_on_a_cold_cache_says_its_runs_compile_first(tmp_path, monkeypatch, capsys):
    """Its runs are quiet: on a machine whose numba cache is empty the sweep says why
    nothing moves for the first half minute; with the cache filled it says nothing."""
    import embodied.warmup
    from embodied.sweep import COLD

    args = ["straight_line", "--seeds", "1", "--steps", "20", "--workers", "1"]
    for cold, out in ((True, "a"), (False, "b")):
        monkeypatch.setattr(embodied.warmup, "cache_is_cold", lambda c=cold: c)
        assert sweep_main([*args, "--out", str(tmp_path / out)]) == 0
        assert (COLD in capsys.readouterr().err) is cold


def test_report_from_folders_alone_matches(tmp_path, capsys):
    plan = make_plan("phototaxis", GRID, 1, 0, FIXED)
    run_sweep(plan, tmp_path / "s", workers=2, quiet=True)
    before = (tmp_path / "s" / "results.csv").read_text()
    (tmp_path / "s" / "results.csv").unlink()
    report(tmp_path / "s")
    assert (tmp_path / "s" / "results.csv").read_text() == before
    from embodied.sweep import report_main

    files = sorted(p.name for p in (tmp_path / "s").iterdir())
    assert report_main([str(tmp_path / "s"), "--metric", "diversty"]) == 2  # misspelt
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error: --metric = 'diversty': a column of")
    assert "diversity" in err[0]
    assert sorted(p.name for p in (tmp_path / "s").iterdir()) == files  # no empty plot


@pytest.mark.slow
def test_killed_sweep_resumes_and_every_run_completes_once(tmp_path):
    out = tmp_path / "s"
    cmd = [
        sys.executable,
        "-m",
        "embodied.cli",
        "sweep",
        "phototaxis",
        "--seeds",
        "3",
        "--grid",
        "exchange.rate=0.2,0.6",
        "--steps",
        "3000",
        "--robots",
        "6",
        "--workers",
        "1",
        "--out",
        str(out),
        "--set",
        "record.checkpoint_every=500",
        "--quiet",
    ]
    proc = subprocess.Popen(cmd, start_new_session=True)
    deadline = time.monotonic() + 240
    first_done = None
    while time.monotonic() < deadline:
        done = [
            p
            for p in out.glob("runs/*/summary.json")
            if json.loads(p.read_text()).get("status") == "completed"
        ]
        if done and any((out / "runs").glob("*/checkpoint.pkl")) and len(done) >= 1:
            first_done = {p: p.stat().st_mtime_ns for p in done}
            running = [p for p in (out / "runs").iterdir() if not (p / "summary.json").exists()]
            if running and any((p / "checkpoint.pkl").exists() for p in running):
                break
        time.sleep(0.1)
    assert first_done, "no run completed in time"
    import os

    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=600, check=False)
    assert r.returncode == 0, r.stderr
    rows = _numbers(out)
    assert len(rows) == 6 and all(x["status"] == "completed" for x in rows)
    for p, mtime in first_done.items():
        assert p.stat().st_mtime_ns == mtime  # finished runs were skipped
    for run_dir in (out / "runs").iterdir():
        steps = [int(x["step"]) for x in csv.DictReader(open(run_dir / "metrics.csv"))]
        assert steps == sorted(set(steps)) and steps[-1] == 3000


def _sweep_processes(out: Path) -> list[int]:
    """Pids of live processes whose command line names ``out`` (the sweep and workers)."""
    import os

    pids = []
    for d in Path("/proc").iterdir():
        try:
            cmd = (d / "cmdline").read_bytes().replace(b"\0", b" ").decode()
            state = (d / "stat").read_text().split(") ")[-1].split()[0]
        except (OSError, ValueError):
            continue
        if str(out) in cmd and d.name.isdigit() and int(d.name) != os.getpid() and state != "Z":
            pids.append(int(d.name))
    return pids


def _wait_for(cond, what: str, limit: float = 240.0) -> None:
    deadline = time.monotonic() + limit
    while not cond():
        assert time.monotonic() < deadline, f"timed out waiting for {what}"
        time.sleep(0.1)


@pytest.mark.skipif(not Path("/proc/self/cmdline").exists(), reason="needs /proc (Linux)")
def test_a_signalled_sweep_stops_its_runs_and_leaves_no_worker_behind(tmp_path):
    """SIGTERM to the sweep's process alone: every running run stops with its checkpoint,
    no queued run starts, the command says so and exits 143, and no worker is left. The
    same with SIGKILL, which the sweep cannot catch: its workers still stop and exit.
    (Before, the workers ran on, orphaned, to the end of their runs.)"""
    import os

    from embodied.lock import busy

    out = tmp_path / "s"
    cmd = [sys.executable, "-m", "embodied.cli", "sweep", "straight_line", "--seeds", "3"]
    cmd += ["--steps", "1000000", "--workers", "2", "--out", str(out)]
    runs = [out / "runs" / f"c000-r{k:03d}" for k in range(3)]

    def started() -> bool:  # both runs hold their folders' locks: inside the runner
        return all(busy(r) is not None for r in runs[:2])

    def statuses() -> list[str | None]:
        return [
            json.loads((r / "summary.json").read_text())["status"]
            if (r / "summary.json").exists()
            else None
            for r in runs
        ]

    err = tmp_path / "err.txt"
    with open(err, "w") as f:
        proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=f, start_new_session=True)
    _wait_for(started, "two runs to start")
    os.kill(proc.pid, signal.SIGTERM)
    assert proc.wait(timeout=180) == 143
    text = err.read_text()
    assert "sweep stopped by SIGTERM: 0 of 3 runs completed; the same command resumes it" in text
    assert "stopping: each running run stops at its next step, with a checkpoint" in text
    assert "failed" not in text.replace("0 failed", "")
    assert statuses() == ["interrupted", "interrupted", None]
    assert all((r / "checkpoint.pkl").exists() for r in runs[:2])
    assert not runs[2].exists()  # queued, never started
    _wait_for(lambda: not _sweep_processes(out), "the workers to exit", 30)

    for r in runs[:2]:
        (r / "summary.json").unlink()  # so that the resumed runs can be told apart
    proc = subprocess.Popen(
        cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True
    )
    _wait_for(started, "the resumed runs to start")
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait(timeout=60)
    _wait_for(lambda: not _sweep_processes(out), "the orphaned workers to stop", 120)
    assert statuses()[:2] == ["interrupted", "interrupted"]


def _explode(cfg):
    base = get_scenario("phototaxis").reward(cfg)

    def reward(p):
        if cfg.exchange.protocol == "none" and p.step >= 50:
            raise RuntimeError("sensor exploded")
        return base(p)

    return reward


BROKEN = type(get_scenario("phototaxis"))(
    **{**get_scenario("phototaxis").__dict__, "reward": _explode}
)


def test_failed_run_is_reported_retried_and_the_sweep_finishes(tmp_path, capsys):
    plan = make_plan("phototaxis", GRID, 1, 0, FIXED)
    summary = run_sweep(plan, tmp_path / "s", scenario=BROKEN, workers=2)
    assert summary["completed"] == 1 and summary["failed"] == 1
    rows = _numbers(tmp_path / "s")
    failed = [r for r in rows if r["status"] == "failed"]
    assert len(failed) == 1 and "sensor exploded" in failed[0]["error"]
    assert "sensor exploded" in capsys.readouterr().err


def test_a_run_its_world_refuses_counts_as_failed_and_the_sweep_exits_1(tmp_path, capsys):
    """A run that fails before its runner writes a summary (here: more robots than the
    arena holds, found when the world places them) is counted as failed, results.csv
    names the error, and the command exits 1; a controller input the scenario lacks is
    refused before anything is written (exit 2)."""
    out = tmp_path / "s"
    args = ["box_pushing", "--seeds", "1", "--steps", "10", "--quiet", "--out", str(out)]
    crowd = ["--set", "robots.count=400", "--set", "arena.scale_with_robots=false"]
    assert sweep_main([*args, *crowd]) == 1
    (row,) = _numbers(out)
    assert row["status"] == "failed" and "robots.count = 400" in row["error"]
    bad = ["--set", "controller.inputs=[light]", "--out", str(tmp_path / "b")]
    assert sweep_main([*args[:-2], *bad]) == 2
    assert "controller.inputs = ('[light]',): groups from" in capsys.readouterr().err
    assert not (tmp_path / "b").exists()


def test_bad_sweep_input_exits_2(tmp_path, capsys):
    assert sweep_main(["phototaxis", "--grid", "exchange.rate", "--out", str(tmp_path / "a")]) == 2
    assert (
        sweep_main(["phototaxis", "--grid", "exchange.rate=2", "--out", str(tmp_path / "b")]) == 2
    )
    assert "exchange.rate = 2" in capsys.readouterr().err
    assert not (tmp_path / "b").exists() or not any((tmp_path / "b").iterdir())
    plan_a = make_plan("phototaxis", GRID, 1, 0, FIXED)
    run_sweep(plan_a, tmp_path / "c", workers=1, quiet=True)
    assert (
        sweep_main(
            [
                "phototaxis",
                "--seeds",
                "2",
                "--steps",
                "200",
                "--out",
                str(tmp_path / "c"),
                "--quiet",
            ]
        )
        == 2
    )
    assert "different sweep" in capsys.readouterr().err


def test_a_folder_a_sweep_refuses_keeps_what_it_held_and_gains_no_lock_file(tmp_path, capsys):
    """A folder of other files, a sweep.json that is not JSON, and one that is JSON but no
    plan: ``sweep`` and ``report`` refuse each in one line, and leave the folder as it
    was (the lock file was made before the check, and a bad plan was a traceback)."""
    from embodied.sweep import report_main

    args = ["phototaxis", "--seeds", "2", "--steps", "20", "--robots", "2", "--quiet"]
    cases = [("notes.txt", "mine", "an empty or new folder, or a sweep folder")]
    cases += [("sweep.json", "garbage", "a readable sweep.json (not JSON")]
    cases += [("sweep.json", "[1]", "whose sweep.json is a sweep's plan (it is not")]
    for k, (name, text, fragment) in enumerate(cases):
        out = tmp_path / f"f{k}"
        out.mkdir()
        (out / name).write_text(text)
        assert sweep_main([*args, "--out", str(out)]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and err[0].startswith(f"error: --out = '{out}'") and fragment in err[0]
        assert [f.name for f in out.iterdir()] == [name]
        assert (out / name).read_text() == text
        if name == "sweep.json":
            assert report_main([str(out)]) == 2
            err = capsys.readouterr().err.strip().splitlines()
            assert len(err) == 1 and err[0].startswith(f"error: FOLDER = '{out}'")
            assert fragment in err[0]
    assert report_main([str(tmp_path / "f0")]) == 2
    assert "a sweep folder (no sweep.json there)" in capsys.readouterr().err
    assert sweep_main([*args, "--out", str(tmp_path / "f2"), "--force"]) == 0
    assert json.loads((tmp_path / "f2" / "sweep.json").read_text())["scenario"] == "phototaxis"


def test_a_sweep_no_run_of_which_could_start_is_refused_before_its_folder(tmp_path, capsys):
    """An IR table that cannot be read failed every run after the sweep folder was made
    (exit 1, a sweep.json, a lock, failed runs); --steps 0 ran empty runs and reported
    nan; --address without --backend ray was ignored. Each is now one line, nothing made."""
    base = ["phototaxis", "--seeds", "1", "--steps", "10", "--quiet"]
    cases = [
        (
            ["--set", "sensors.ir.model=table", "--set", f"sensors.ir.table_file={tmp_path}/no"],
            "error: sensors.ir.table_file = ",
        ),
        (["--steps", "0"], "error: --steps = 0: an integer >= 1"),
        (["--address", "1.2.3.4:1"], "error: --address = '1.2.3.4:1': used with --backend ray"),
        (["--sweep-seed", "-1"], "error: --sweep-seed = -1: an integer >= 0"),  # a traceback
        (["--grid", "run.steps=0,10"], "error: run.steps = 0: at least 1 in a sweep"),
        (["--grid", "exchange.range=0.1,0.1"], "error: --grid = 'exchange.range=0.1,0.1'"),
        # --steps won and the --set was never checked
        (["--set", "run.steps=nan"], "error: run.steps = nan: given also as --steps 10"),
        (["--robots", "4", "--set", "robots.count=5"], "error: robots.count = 5: given also"),
    ]
    for args, start in cases:
        assert sweep_main([*base, *args, "--out", str(tmp_path / "s")]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and err[0].startswith(start), err
        assert not (tmp_path / "s").exists()


def test_a_sweep_of_one_metrics_row_plots_its_interval_as_an_error_bar(tmp_path, monkeypatch):
    """A curve of one point is its mean with the interval as an error bar: as a line it
    drew nothing, and as a lone marker the axes spanned an interval that was not drawn.
    Longer curves are lines with bands."""
    axes = pytest.importorskip("matplotlib.axes")
    calls = []
    plot, errorbar = axes.Axes.plot, axes.Axes.errorbar

    def spy_plot(self, *args, **kwargs):
        calls.append(("plot", len(args[0]) if args else 0, kwargs.get("marker")))
        return plot(self, *args, **kwargs)

    def spy_errorbar(self, *args, **kwargs):
        calls.append(("errorbar", len(args[0]), np.ravel(kwargs["yerr"])))
        return errorbar(self, *args, **kwargs)

    monkeypatch.setattr(axes.Axes, "plot", spy_plot)
    monkeypatch.setattr(axes.Axes, "errorbar", spy_errorbar)
    fixed = {"run.steps": 100, "robots.count": 3, "record.every": 100}
    plan = make_plan("straight_line", {}, 3, 0, {**fixed, "robots.count": 4})
    out = run_sweep(plan, tmp_path / "s", workers=1, quiet=True)
    bars = [c for c in calls if c[0] == "errorbar"]
    assert bars and all(n == 1 for _, n, _ in bars)
    (row,) = out["summary"]
    m, lo, hi = (row[f"final:mean_performance{x}"] for x in ("", ":ci_low", ":ci_high"))
    assert hi > lo and any(np.allclose(e, [m - lo, hi - m]) for _, _, e in bars)
    calls.clear()
    fixed["run.steps"] = 300
    run_sweep(make_plan("phototaxis", {}, 2, 0, fixed), tmp_path / "t", workers=1, quiet=True)
    assert calls and all(c[0] == "plot" and c[2] is None for c in calls)


def test_progress_in_a_log_prints_a_line_only_when_counts_change(capsys):
    from embodied.sweep import _Progress

    prog = _Progress(3, quiet=False)
    prog.tty = False
    prog.slots = 2
    prog.running = 3
    prog.show()
    prog.show()
    prog.running, prog.done = 2, 1
    prog.show()
    prog.show(final=True)
    lines = capsys.readouterr().err.splitlines()
    assert len(lines) == 2
    assert lines[0].startswith("sweep: 0/3 done, 2 running, 1 queued, 0 failed")
    assert lines[1].startswith("sweep: 1/3 done, 2 running, 0 failed")


def test_the_summary_says_how_many_runs_a_mean_is_over(tmp_path):
    """A measure undefined in a completed run (NaN) is left out of its condition's mean:
    ``<column>:n`` counts the runs the mean and its interval are over."""
    plan = make_plan("straight_line", {}, 3, 0, {"run.steps": 60, "robots.count": 4})
    out = tmp_path / "s"
    run_sweep(plan, out, workers=1, quiet=True)
    key = "final:mean_performance"
    (row,) = report(out)["summary"]
    assert row["completed"] == 3 and row[key + ":n"] == 3
    metrics = out / "runs" / "c000-r001" / "metrics.csv"
    lines = metrics.read_text().splitlines()
    head = lines[0].split(",")
    last = lines[-1].split(",")
    last[head.index("mean_performance")] = "nan"
    metrics.write_text("\n".join([*lines[:-1], ",".join(last)]) + "\n")
    finals = {int(r["run"]): float(r[key]) for r in _numbers(out)} | {1: math.nan}
    (row,) = report(out)["summary"]
    assert row["completed"] == 3 and row[key + ":n"] == 2
    assert row[key] == pytest.approx((finals[0] + finals[2]) / 2)
    assert row["mean:mean_performance:n"] == 2  # the run's mean over time is NaN too


def test_a_measure_undefined_in_every_run_gets_no_empty_plot_and_no_warning(tmp_path, capsys):
    """Wandering's coverage needs a whole window: 30-step runs have none. The sweep
    writes no empty PNG for it, says so, and numpy's "Mean of empty slice" warning
    does not reach the user."""
    pytest.importorskip("matplotlib")
    import warnings

    plan = make_plan("wandering", {}, 2, 0, {"run.steps": 30, "robots.count": 4})
    out = tmp_path / "s"
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        summary = run_sweep(plan, out, workers=1, quiet=True)
    assert "external_squares_visited" in summary["unplotted"]
    assert not (out / "external_squares_visited.png").exists()
    assert "mean_performance.png" in summary["plots"]
    assert (out / "mean_performance.png").exists()
    from embodied.sweep import _print_summary

    _print_summary(summary, out)
    text = capsys.readouterr().out
    assert "not plotted, undefined in every run so far" in text
    assert "external_squares_visited" in text.split("not plotted")[1]
    # --quiet prints nothing but what was not written, on stderr
    args = ["wandering", "--seeds", "2", "--steps", "30", "--robots", "4", "--workers", "1"]
    assert sweep_main([*args, "--quiet", "--out", str(tmp_path / "q")]) == 0
    cap = capsys.readouterr()
    assert cap.out == "" and cap.err.startswith("not plotted, undefined in every run so far")
    assert "external_squares_visited" in cap.err and len(cap.err.splitlines()) == 1

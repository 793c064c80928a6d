"""Command line and run folder: exit codes, one-line errors, refusal to overwrite, files."""

from __future__ import annotations

import csv
import itertools
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from embodied import __version__
from embodied.cli import main
from embodied.metrics import COLUMNS
from embodied.scenario import get_scenario

ROOT = Path(__file__).resolve().parents[1]
SCRIPT = ROOT / "scenarios" / "phototaxis.py"


def _run(*args: str, cwd: Path | None = None, timeout: float = 300) -> subprocess.CompletedProcess:
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    return subprocess.run(
        [sys.executable, *args],
        cwd=cwd,
        capture_output=True,
        text=True,
        timeout=timeout,
        env=env,
        check=False,
    )


def test_script_runs_from_any_folder_and_writes_the_run_folder(tmp_path):
    out = tmp_path / "run"
    r = _run(
        str(SCRIPT),
        "--steps",
        "300",
        "--robots",
        "8",
        "--seed",
        "3",
        "--out",
        str(out),
        "--set",
        "record.every=50",
        cwd=tmp_path,
    )
    assert r.returncode == 0, r.stderr
    assert "mean performance" in r.stdout and "embodied view" in r.stdout
    files = {p.name for p in out.iterdir()}
    assert {
        "config.json",
        "metrics.csv",
        "receptions.csv",
        "genomes.npy",
        "summary.json",
        "recording.rrd",
        "checkpoint.pkl",
    } <= files
    cfg = json.loads((out / "config.json").read_text())
    assert cfg["seed"] == 3 and cfg["scenario"] == "phototaxis"
    assert cfg["config"]["robots"]["count"] == 8
    assert cfg["package_version"] and "numpy" in cfg
    import rerun

    assert cfg["rerun_sdk"] == rerun.__version__  # the recording's writer, read from metadata
    rows = list(csv.DictReader((out / "metrics.csv").open()))
    assert [int(r["step"]) for r in rows] == [50, 100, 150, 200, 250, 300]
    assert set(COLUMNS) <= set(rows[0])
    assert "external_mean_lamp_distance" in rows[0]
    g = np.load(out / "genomes.npy")
    assert g["genomes"].shape[1:] == (8, 26)
    assert g["steps"][0] == 0 and g["steps"][-1] == 300
    s = json.loads((out / "summary.json").read_text())
    assert s["status"] == "completed" and s["steps"] == 300 and s["wall_time_s"] > 0
    assert s["steps_per_second"] > 0


def test_embodied_run_console_command_and_list(tmp_path, capsys):
    assert main(["list"]) == 0
    listed = capsys.readouterr().out
    assert "phototaxis" in listed
    code = main(
        [
            "run",
            "phototaxis",
            "--steps",
            "50",
            "--robots",
            "4",
            "--no-rrd",
            "--quiet",
            "--out",
            str(tmp_path / "r"),
        ]
    )
    assert code == 0
    assert not (tmp_path / "r" / "recording.rrd").exists()
    assert capsys.readouterr().out == ""


@pytest.mark.parametrize(
    ("args", "fragment"),
    [
        (["--set", "exchange.range=-1"], "error: exchange.range = -1"),
        (["--set", "exchange.protocol=gossip"], "one of pgta, medea, monee, none"),
        (["--set", "nosuch.key=1"], "unknown key"),
        (["--set", "exchange.range"], "key=value"),
        (["--robots", "0"], "robots.count = 0"),
        (["--robots", "100000"], "robots.count = 100000"),
        (["--seed", "abc"], "run.seed = 'abc': an integer"),
        (["--seed", "2.5"], "run.seed = 2.5: an integer"),
        (["--bogus"], "unrecognized arguments"),
        (["--config", "missing.toml"], "readable TOML"),
        (["--resume", "nowhere"], "--resume"),
        # the option won and the --set was never checked
        (["--set", "run.steps=nan"], "run.steps = nan: given also as --steps 10"),
        (["--seed", "1", "--set", "run.seed=2"], "run.seed = 2: given also as --seed 1"),
    ],
)
def test_bad_input_is_one_line_and_exit_2(tmp_path, args, fragment):
    out = tmp_path / "never"
    r = _run(
        str(SCRIPT),
        "--steps",
        "10",
        "--out",
        str(out),
        "--set",
        "arena.scale_with_robots=false",
        *args,
        cwd=tmp_path,
    )
    assert r.returncode == 2
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error:")
    assert fragment in lines[0]
    assert not out.exists()  # nothing written


@pytest.mark.parametrize(
    "args",
    [
        ["run", "phototaxis", "--out", ""],
        ["run", "phototaxis", "--rrd", ""],
        ["run", "phototaxis", "--resume", ""],
        ["run", "phototaxis", "--config", ""],
        ["sweep", "phototaxis", "--out", "OUT", "--file", ""],
        ["sweep", "phototaxis", "--out", ""],
        ["sweep", "phototaxis", "--out", "OUT", "--bogus"],
        ["report", ""],
        ["validate", ""],
        ["validate", "RUN", "--out", ""],
        ["validate", "RUN", "--bogus"],
        ["export", "", "--robot", "0", "--out", "OUT"],
        ["view", ""],
        ["view", "RUN", "--png", ""],
    ],
)
def test_every_subcommand_refuses_an_empty_name_or_an_unknown_option_in_one_line(
    tmp_path, capsys, args
):
    """An empty name is refused (``Path("")`` would be the current folder, and a run
    would write into it), and every subcommand's parse errors are one line, not the
    usage block and then the error."""
    args = [str(tmp_path / a) if a in ("OUT", "RUN") else a for a in args]
    with pytest.raises(SystemExit) as exc:
        main(args)
    assert exc.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error: ")
    assert ("an empty name" if "" in args else "unrecognized arguments") in err[0]
    assert list(tmp_path.iterdir()) == []


def test_a_run_refused_while_its_world_is_built_leaves_no_folders(tmp_path):
    """An error raised once the run folder exists (the arena's own checks) removes the
    folder and the parent folders the run made for it, and nothing it did not make."""
    out = tmp_path / "made" / "deeper" / "run"
    r = _run(
        str(ROOT / "scenarios" / "box_pushing.py"),
        "--out",
        str(out),
        "--set",
        "task.lanes=3",
        "--set",
        "robots.count=4",
        cwd=tmp_path,
    )
    assert r.returncode == 2 and "equal to task.lanes (3)" in r.stderr
    assert not (tmp_path / "made").exists() and tmp_path.exists()


def test_refuses_to_overwrite_and_force_replaces(tmp_path):
    out = tmp_path / "run"
    out.mkdir()
    (out / "notes.txt").write_text("mine")
    args = [str(SCRIPT), "--steps", "20", "--robots", "4", "--no-rrd", "--out", str(out)]
    r = _run(*args)
    assert r.returncode == 2 and "--force" in r.stderr
    assert [p.name for p in out.iterdir()] == ["notes.txt"]
    r = _run(*args, "--force", "--quiet")
    assert r.returncode == 0
    assert (out / "notes.txt").read_text() == "mine"
    assert (out / "metrics.csv").exists()


def test_unwritable_output_folder_is_detected_before_the_run(tmp_path):
    if os.geteuid() == 0:
        target = Path("/proc/embodied-cannot-write-here")
    else:
        ro = tmp_path / "ro"
        ro.mkdir()
        ro.chmod(0o500)
        target = ro / "run"
    r = _run(str(SCRIPT), "--steps", "10", "--out", str(target))
    assert r.returncode == 2
    assert r.stderr.startswith("error: --out") and len(r.stderr.strip().splitlines()) == 1


def test_list_config_and_help():
    r = _run(str(SCRIPT), "--list-config")
    assert r.returncode == 0
    assert "exchange.range" in r.stdout and "task.reward" in r.stdout
    line = next(ln for ln in r.stdout.splitlines() if ln.startswith("exchange.range"))
    assert "0.35" in line and " m " in line and "[0, 1000]" in line
    r = _run(str(SCRIPT), "--help")
    assert r.returncode == 0 and "--viewer" in r.stdout and "--set" in r.stdout


def test_help_states_the_defaults_and_list_and_version_take_no_stray_options(capsys):
    """``--help`` of a scenario gives its own defaults of the shortcuts; ``list`` refuses an
    option it does not know (it printed the list), and ``--version`` is answered."""
    with pytest.raises(SystemExit):
        main(["run", "survival", "--help"])
    out = capsys.readouterr().out
    cfg = get_scenario("survival").config({})
    assert f"run.steps=T; default {cfg.run.steps:,})" in " ".join(out.split())
    assert f"robots.count=N; default {cfg.robots.count:,})" in " ".join(out.split())
    for sub in ("validate", "export", "sweep", "report", "view"):
        with pytest.raises(SystemExit):
            main([sub, "--help"])
        lines = [*capsys.readouterr().out.splitlines(), ""]
        bare = [
            ln
            for ln, after in itertools.pairwise(lines)
            if ln.startswith("  -")
            and (len(ln.split()) < 2 or ln.split()[-1].isupper())
            and not (after.startswith(" " * 6) and not after.strip().startswith("-"))
        ]
        assert not bare, f"{sub}: options without help: {bare}"
    assert main(["list", "--bogus"]) == 2
    assert capsys.readouterr().err.strip() == (
        "error: embodied list takes no arguments (given --bogus)"
    )
    assert main(["list", "--help"]) == 0
    assert capsys.readouterr().out.startswith("usage: embodied list")
    assert main(["--version"]) == 0
    assert capsys.readouterr().out.strip() == f"embodied {__version__}"
    assert main([]) == 2  # a bare `embodied` is an error: its usage goes to stderr
    out, err = capsys.readouterr()
    assert out == "" and err.startswith("usage: embodied <command>")


def test_rrd_and_no_rrd_together_are_refused_before_work(tmp_path, capsys):
    out = tmp_path / "run"
    args = ["run", "phototaxis", "--steps", "5", "--out", str(out)]
    assert main([*args, "--rrd", str(tmp_path / "x.rrd"), "--no-rrd"]) == 2
    assert capsys.readouterr().err.strip().endswith("absent with --no-rrd (one or the other)")
    assert not out.exists()


def test_run_without_scenario_name_fails_cleanly(capsys):
    assert main(["run"]) == 2
    assert "needs a scenario name" in capsys.readouterr().err
    assert main(["run", "nosuch"]) == 2
    assert main(["frobnicate"]) == 2
    capsys.readouterr()
    assert main(["run", "--help"]) == 0  # help, not an error, and it names the scenarios
    out = capsys.readouterr().out
    assert out.startswith("usage: embodied run SCENARIO") and "box_pushing" in out


def test_keys_the_protocol_never_reads_are_warned_about():
    from embodied.config import build_config, ignored

    cfg = build_config({"exchange.medea.selection": "rank", "performance.measure": "phi_life"})
    lines = ignored(cfg, ["exchange.medea.selection", "performance.measure", "run.steps"])
    assert len(lines) == 2
    assert lines[0].startswith("exchange.medea.selection has no effect") and "pgta" in lines[0]
    assert "phi_life" in lines[1]
    medea = build_config({"exchange.protocol": "medea", "exchange.medea.selection": "rank"})
    assert ignored(medea, ["exchange.medea.selection", "performance.measure"]) == []


@pytest.mark.parametrize("name", ["phototaxis", "wandering", "navigation", "survival"])
def test_an_arena_size_the_scenario_does_not_build_is_warned_about(name, capsys):
    """arena.width and arena.height size no built-in scenario's arena (each builds its
    own from its task keys): a value the built arena does not have gets one line."""
    from embodied.scenario import get_scenario

    sc = get_scenario(name)
    x0, y0, x1, y1 = sc.arena(sc.config({})).bounds
    keys = ["arena.width", "arena.height", "run.steps"]
    lines = sc.warnings(sc.config({"arena.width": 7.5, "arena.height": 0.5}), keys)
    size = f"({x1 - x0:g} x {y1 - y0:g} m before scaling"
    assert [ln.split(" has no effect: ")[0] for ln in lines] == [
        "arena.width = 7.5",
        "arena.height = 0.5",
    ]
    assert all(f"{name} builds its own arena {size}" in ln for ln in lines)
    assert sc.warnings(sc.config({"arena.width": 7.5}), ["run.steps"]) == []  # not set: none
    same = sc.config({"arena.width": x1 - x0, "arena.height": y1 - y0})
    assert sc.warnings(same, keys) == []  # what the arena has: nothing to warn about


def test_survival_task_keys_it_never_reads_are_warned_about(tmp_path, capsys):
    """The stations' keys with food, the food's with stations, and the regrow time of
    stations that never empty each get one warning line before the run; keys it reads
    get none."""
    from embodied.scenario import get_scenario
    from scenarios.survival import FOOD

    sc = get_scenario("survival")
    keys = ["task.station_regrow", "task.food_items", "task.station_rate"]
    lines = sc.ignored(sc.config({}), keys)
    assert lines == [
        "task.station_regrow has no effect: task.station_reserve = 0 (stations never empty)",
        "task.food_items has no effect: task.source = stations (there is no food)",
    ]
    assert sc.ignored(sc.config({"task.station_reserve": 800.0}), keys) == [lines[1]]
    food = sc.config(FOOD)
    got = sc.ignored(food, ["task.station_reserve", "task.food_items"])
    assert got == ["task.station_reserve has no effect: task.source = food (there are no stations)"]
    args = ["run", "survival", "--set", "task.station_regrow=30", "--steps", "2", "--no-rrd"]
    assert main([*args, "--out", str(tmp_path / "run")]) == 0
    err = capsys.readouterr().err
    assert "warning: task.station_regrow has no effect" in err
    # the same from a TOML file, a nested --set and a sweep
    toml = tmp_path / "f.toml"
    toml.write_text("[task]\nstation_regrow = 30\nfood_items = 100\n")
    base = ["--steps", "2", "--no-rrd", "--force"]
    assert (
        main(["run", "survival", "--config", str(toml), *base, "--out", str(tmp_path / "t")]) == 0
    )
    err = capsys.readouterr().err
    assert "task.station_regrow has no effect" in err and "task.food_items has no effect" in err
    nested = ["--set", "task={station_regrow=30}"]
    assert main(["run", "survival", *nested, *base, "--out", str(tmp_path / "n")]) == 0
    assert "task.station_regrow has no effect" in capsys.readouterr().err
    sweep = ["sweep", "survival", "--seeds", "1", "--steps", "2", "--workers", "1"]
    sweep += ["--grid", "task.food_items=10,20", "--out", str(tmp_path / "sw")]
    assert main(sweep) == 0
    err = capsys.readouterr().err
    assert err.count("warning: task.food_items has no effect") == 1


def test_a_refused_configuration_gets_its_error_and_no_warnings(tmp_path, capsys):
    """Lanes with line of sight would be warned about; with a robot count the lanes
    refuse, the user sees the one error line only, from run and sweep alike."""
    lanes = ["--set", "task.lanes=3", "--set", "robots.count=4", "--steps", "2", "--no-rrd"]
    assert main(["run", "box_pushing", *lanes, "--out", str(tmp_path / "run")]) == 2
    err = capsys.readouterr().err
    assert err.strip().splitlines() == [
        "error: robots.count = 4: equal to task.lanes (3): one robot in each lane"
    ]
    sweep = ["sweep", "box_pushing", "--seeds", "1", *lanes[:4], "--steps", "2"]
    assert main([*sweep, "--out", str(tmp_path / "sw")]) == 2
    err = capsys.readouterr().err
    assert "warning" not in err and "robots.count = 4: equal to task.lanes (3)" in err
    assert not (tmp_path / "run").exists() and not (tmp_path / "sw").exists()
    good = ["--set", "task.lanes=3", "--set", "robots.count=3", "--steps", "2", "--no-rrd"]
    assert main(["run", "box_pushing", *good, "--out", str(tmp_path / "ok")]) == 0
    assert "warning: task.lanes = 3 with exchange.line_of_sight = true" in capsys.readouterr().err


def test_run_shortcuts_read_their_value_as_set_does():
    """``--seed 2.0`` is ``--set run.seed=2.0`` (an integral value), for every shortcut."""
    import argparse

    from embodied.cli import _add_run_options, _resolve
    from embodied.scenario import get_scenario

    p = argparse.ArgumentParser()
    _add_run_options(p)
    sc = get_scenario("phototaxis")
    shortcuts = (("--seed", "run.seed"), ("--steps", "run.steps"), ("--robots", "robots.count"))
    for shortcut, key in shortcuts:
        for text in ("3", "3.0", "3e0"):
            by_option = _resolve(sc, p.parse_args([shortcut, text]))
            by_set = _resolve(sc, p.parse_args(["--set", f"{key}={text}"]))
            section, name = key.split(".")
            assert by_option == by_set and getattr(getattr(by_option, section), name) == 3


AFTER_THE_RUN = """
import os, signal, sys, time
sys.argv = {argv!r}
if {console}:
    from embodied.cli import main
    status = main()
else:
    from embodied.cli import scenario_main
    from scenarios.straight_line import SCENARIO
    try:
        scenario_main(SCENARIO)
    except SystemExit as e:
        status = e.code
os.kill(os.getpid(), signal.SIGTERM)
time.sleep(0.3)
sys.exit(status)
"""


@pytest.mark.parametrize("console", [True, False])
def test_a_signal_after_the_run_is_done_leaves_exit_0(tmp_path, console):
    """A SIGTERM that arrives once the command has returned (the interpreter still
    closing down) does not turn a completed run's exit status into 143, for ``embodied
    run`` and for ``python scenarios/<name>.py``."""
    out = tmp_path / "run"
    args = ["--steps", "5", "--no-rrd", "--quiet", "--out", str(out)]
    argv = ["embodied", "run", "straight_line", *args] if console else ["x.py", *args]
    r = subprocess.run(
        [sys.executable, "-c", AFTER_THE_RUN.format(argv=argv, console=console)],
        capture_output=True,
        text=True,
        timeout=300,
        check=False,
        cwd=ROOT,
    )
    assert r.returncode == 0, r.stderr
    assert json.loads((out / "summary.json").read_text())["status"] == "completed"


def test_the_summary_says_where_an_undefined_external_measure_is_explained(tmp_path, capsys):
    """A short wandering run has no complete coverage window: its measures are NaN, and
    the summary says so beside them, pointing to the scenario's description; a defined
    measure gets no note."""
    base = ["--steps", "30", "--robots", "4", "--no-rrd"]
    assert main(["run", "wandering", *base, "--out", str(tmp_path / "w")]) == 0
    out = capsys.readouterr().out
    assert (
        "  external_squares_visited: nan (not defined yet or in the last interval: "
        "docs/scenarios.md, wandering)\n" in out
    )
    assert main(["run", "phototaxis", *base, "--out", str(tmp_path / "p")]) == 0
    lines = [ln for ln in capsys.readouterr().out.splitlines() if "external_" in ln]
    assert lines and not any("nan" in ln or "not defined" in ln for ln in lines)

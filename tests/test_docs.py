"""The scripts that regenerate docs/ run end to end (tiny runs, output in a temporary folder)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

pytest.importorskip("matplotlib")


@pytest.mark.slow
def test_make_results_runs_sweeps_and_writes_tables_and_figures(tmp_path):
    work, docs = tmp_path / "work", tmp_path / "docs"
    cmd = [
        sys.executable,
        str(ROOT / "docs" / "make_results.py"),
        "--only",
        "phototaxis",
        "--seeds",
        "2",
        "--steps",
        "300",
        "--work",
        str(work),
        "--docs",
        str(docs),
        "--quiet",
    ]
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=600, check=False)
    assert r.returncode == 0, r.stderr
    text = (docs / "results.md").read_text()
    assert "## Phototaxis" in text and "8 runs" in text
    assert "| higher selection pressure in task-driven mEDEA" in text  # docs/selection.md's row
    assert "| MONEE promotes task behaviour" in text  # docs/monee.md's two rows
    assert "| the market mechanism spreads effort over tasks" in text
    assert "| odNEAT evolves controllers for navigation" in text  # docs/odneat.md's row
    for label in ("PGTA", "PGTA as published (k 1, floor 0)", "no exchange", "baseline"):
        row = f"| `external_near_fraction` (external: fraction within 0.25 m of the lamp) | {label}"
        assert row + " | 2 |" in text
    assert (docs / "figures" / "phototaxis-mean_performance.png").stat().st_size > 10_000
    assert len(list((work / "phototaxis").glob("*/runs/*/summary.json"))) == 8
    # 2 seeds of 300 steps are a smoke test: the page says so and judges nothing it ran
    assert "> **A shortened regeneration** (`--seeds 2 --steps 300`)" in text
    mr = _make_results()
    rows = [ln for ln in text.splitlines() if ln.startswith("| ") and ln.count(" | ") == 3]
    for claim in mr.CLAIMS:
        verdicts = [ln.rsplit(" | ", 1)[1] for ln in rows if f"| {claim.setting} |" in ln]
        if claim.experiment == "phototaxis":
            assert verdicts and all(v.startswith(mr.NO_VERDICT) for v in verdicts), verdicts
        else:  # not run: no verdict of its own, and not counted as "not reproduced"
            assert all(v.startswith("- ") for v in verdicts), verdicts
    assert "not run in this regeneration" in text
    assert "(the best of 2 settings: 1 not run, 1 no verdict; each in the next table)" in text
    assert "8 not run; each in the next table" in text  # box pushing: not "not reproduced"
    # again: every run is found finished and skipped, and the report is the same
    r2 = subprocess.run(cmd, capture_output=True, text=True, timeout=600, check=False)
    assert r2.returncode == 0, r2.stderr
    again = (docs / "results.md").read_text()
    assert again[again.index("\n## ") :] == text[text.index("\n## ") :]


@pytest.mark.slow
@pytest.mark.parametrize(
    ("script", "page", "cells"),
    [
        ("survival_sweep.py", "survival-sweep.md", 5),
        ("survival_food_sweep.py", "survival-food-sweep.md", 8),
        ("survival_reserve_sweep.py", "survival-reserve-sweep.md", 8),
        ("box_sweep.py", "box-sweep.md", 48),
    ],
)
def test_environment_sweeps_run_and_write_their_page(tmp_path, script, page, cells):
    """docs/survival_sweep.py, survival_food_sweep.py, survival_reserve_sweep.py and
    box_sweep.py: every cell runs,
    the page has one row per cell and names the chosen one (tiny runs: the choice itself
    means nothing here; box_sweep.py has two tables, one lamp and two lamps)."""
    work, docs = tmp_path / "work", tmp_path / "docs"
    cmd = [sys.executable, str(ROOT / "docs" / script), "--seeds", "2", "--steps", "100"]
    cmd += ["--work", str(work), "--docs", str(docs), "--quiet"]
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=900, check=False)
    assert r.returncode == 0, r.stderr
    text = (docs / page).read_text()
    rows = [line for line in text.splitlines() if line.startswith("| ") and "---" not in line]
    tables = 2 if script == "box_sweep.py" else 1
    assert len(rows) == cells + tables  # a header per table and one row per cell
    # 100 steps may leave every box cell ineligible (no energy reaches 0.9): said so
    assert text.count("**(chosen)**") + text.count("No cell is eligible") == tables
    assert len(list(work.glob("*/runs/*/summary.json"))) == 2 * cells


def _make_results():
    sys.path.insert(0, str(ROOT / "docs"))
    import make_results

    return make_results


def test_a_shortened_regeneration_may_not_replace_the_published_page(capsys):
    mr = _make_results()
    before = (ROOT / "docs" / "results.md").read_bytes()
    for args in (["--seeds", "2"], ["--steps", "300"]):
        assert mr.main(["--only", "phototaxis", "--report-only", *args]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and err[0].startswith("error: a shortened regeneration")
        assert "give --docs FOLDER for its page" in err[0]
    assert (ROOT / "docs" / "results.md").read_bytes() == before


def test_survival_food_verdict_follows_the_bars():
    """The food row of the reproduction table: reproduced only when the harvest rate and
    the time alive both rise with intervals apart and frozen genomes outlive random ones
    (paired) and the vehicle; otherwise it names what is missing."""
    mr = _make_results()
    label = mr.SURVIVAL_FOOD_LABEL

    def stats(h, t):
        return {
            label: {
                "external_harvest_per_robot_min": h,
                "external_time_alive_s": t,
                "external_alive_fraction": ((0.3, 0.2, 0.4), (0.5, 0.4, 0.6)),
            }
        }

    up = ((1.0, 0.5, 1.5), (3.0, 2.0, 4.0))
    flat = ((1.0, 0.5, 1.5), (1.2, 0.6, 1.8))
    nan = (float("nan"),) * 3
    val = {
        "evolved": (nan, (30.0, 25.0, 35.0)),
        "random": (nan, (10.0, 8.0, 12.0)),
        "baseline": (nan, (1.0, 1.0, 1.0)),
        "evolved - random": (nan, (20.0, 15.0, 25.0)),
    }
    num, verdict = mr._judge_survival_food(stats(up, up), {}, {"validation_food": val})
    assert verdict.startswith("reproduced") and "frozen time alive 30.0" in num
    _, verdict = mr._judge_survival_food(stats(flat, up), {}, {"validation_food": val})
    assert verdict.startswith("partly") and "harvest rate does not rise clearly" in verdict
    # overlapping start and end intervals, but paired by seed the rise is above 0: the
    # verdict says both, so that it does not read against the paired number beside it
    dv = {f"rise of {mr.SURVIVAL_FOOD_RISES[0]}": {label: (None, (0.2, 0.05, 0.35))}}
    num, verdict = mr._judge_survival_food(stats(flat, up), dv, {"validation_food": val})
    assert "paired rises 0.200 [0.050, 0.350]" not in num  # only one of the two is given
    assert (
        "the harvest rate: start and end intervals overlap, though the paired rise is above 0"
        in verdict
    )
    worse = {**val, "evolved - random": (nan, (2.0, -1.0, 5.0))}
    _, verdict = mr._judge_survival_food(stats(up, up), {}, {"validation_food": worse})
    assert verdict.startswith("partly") and "do not clearly outlive" in verdict


def test_station_verdicts_judge_their_own_condition_and_validation():
    """The two station rows of the reproduction table (unlimited stations, stations that
    run empty) each read their own condition and frozen genomes: reproduced only when the
    on-station fraction and the time alive rise with intervals apart and frozen genomes
    keep more robots alive than random ones (paired) and the vehicle."""
    mr = _make_results()
    label = mr.SURVIVAL_RESERVE_LABEL
    up = ((1.0, 0.5, 1.5), (3.0, 2.0, 4.0))
    flat = ((1.0, 0.5, 1.5), (1.2, 0.6, 1.8))
    nan = (float("nan"),) * 3
    cond = {
        "external_on_station_fraction": up,
        "external_time_alive_s": up,
        "external_alive_fraction": ((0.3, 0.2, 0.4), (0.5, 0.4, 0.6)),
    }
    still = {**cond, "external_on_station_fraction": flat}
    val = {
        "evolved": ((0.2, 0.15, 0.25), nan),
        "random": ((0.1, 0.08, 0.12), nan),
        "baseline": ((0.05, 0.05, 0.05), nan),
        "evolved - random": ((0.1, 0.05, 0.15), nan),
    }
    judge = mr._judge_stations(label, "validation_reserve")
    st = {label: cond, "mEDEA": still}
    ex = {"validation_reserve": val, "validation": {**val, "evolved - random": ((0, -1, 1), nan)}}
    num, verdict = judge(st, {}, ex)
    assert verdict.startswith("reproduced") and "frozen alive 0.200" in num
    _, verdict = mr._judge_survival(st, {}, ex)
    assert verdict.startswith("partly") and "on-station fraction does not rise" in verdict
    assert "frozen genomes not clearly better" in verdict
    _, verdict = judge({label: still}, {}, ex)
    assert verdict.startswith("partly") and "on-station fraction does not rise" in verdict


def test_reuse_gives_task_keys_added_since_a_run_their_default():
    """A survival run recorded before task.source existed is the same run as one of the
    default (station) plan now, and not the same as a food run."""
    mr = _make_results()
    sc = mr.get_scenario("survival")
    doc = sc.config({"run.seed": 5}).to_dict()
    old = {
        **doc,
        "task": {k: v for k, v in doc["task"].items() if not k.startswith(("source", "food"))},
    }
    assert mr._flat_config(old, sc.task) == mr._flat_config(doc, sc.task)
    food = sc.config({**mr.SURVIVAL_FOOD, "run.seed": 5}).to_dict()
    assert mr._flat_config(old, sc.task) != mr._flat_config(food, sc.task)


def test_box_respawn_verdict_compares_deliveries_with_no_exchange():
    """The reappearing-boxes row: "partly" when the better reward delivers more boxes
    than no exchange with intervals apart, "not reproduced" otherwise."""
    mr = _make_results()
    key = "external_delivered_per_robot_min"

    def stats(lee, light, none):
        cells = {
            "PGTA, Lee's reward, boxes reappear": lee,
            "PGTA, light reward, boxes reappear": light,
            "no exchange, boxes reappear": none,
        }
        return {k: {key: ((0.0, 0.0, 0.0), v)} for k, v in cells.items()}

    none = (0.02, 0.01, 0.03)
    num, verdict = mr._judge_box_respawn(stats((0.05, 0.04, 0.06), none, none), {}, {})
    assert verdict.startswith("partly") and "Lee's reward" in verdict and "0.050" in num
    _, verdict = mr._judge_box_respawn(stats(none, (0.03, 0.0, 0.06), none), {}, {})
    assert verdict.startswith("not reproduced")


@pytest.mark.parametrize("tag", ["two lamps", "narrow corridor", "episodes", "one lamp"])
def test_box_lamps_verdict_compares_the_push_rate_with_no_exchange_and_the_vehicle(tag):
    """The two-lamp rows (12 boxes, and the narrow corridor): "reproduced" when the box
    travel toward the lit lamp per robot-minute is above 0 and above no exchange
    (intervals apart), "partly" when only above 0, "not reproduced" otherwise; each says
    where it stands against the vehicle, and a row of several PGTA conditions takes its
    best one's verdict and says which."""
    mr = _make_results()
    key = "external_pushed_per_robot_min"
    name = {
        "two lamps": "box_lamps",
        "narrow corridor": "box_narrow",
        "episodes": "box_episodes",
        "one lamp": "box_trials",
    }[tag]
    judge = next(c.judge for c in mr.CLAIMS if c.experiment == name)
    conditions = next(e.conditions for e in mr.EXPERIMENTS if e.name == name)
    assert {f"PGTA, {tag}", f"no exchange, {tag}", f"baseline, {tag}"} <= set(conditions)

    def stats(pgta, none, vehicle):
        cells = {f"PGTA, {tag}": pgta, f"no exchange, {tag}": none, f"baseline, {tag}": vehicle}
        return {k: {key: ((0.0, 0.0, 0.0), v)} for k, v in cells.items()}

    none, vehicle = (0.01, -0.02, 0.04), (0.2, 0.15, 0.25)
    num, verdict = judge(stats((0.3, 0.1, 0.5), none, vehicle), {}, {})
    assert verdict.startswith("reproduced") and "level with the vehicle" in verdict
    assert "0.300 [0.100, 0.500] m per robot-minute" in num and "vehicle 0.200" in num
    _, verdict = judge(stats((0.06, 0.03, 0.09), (0.05, 0.0, 0.1), vehicle), {}, {})
    assert verdict.startswith("partly") and "below the vehicle" in verdict
    _, verdict = judge(stats((0.05, -0.1, 0.2), none, vehicle), {}, {})
    assert verdict.startswith("not reproduced")
    if tag == "narrow corridor":  # the light and push rewards are shown beside it
        st = stats((0.05, -0.1, 0.2), none, vehicle)
        st["PGTA, narrow corridor, push reward"] = {key: ((0.0, 0.0, 0.0), (0.7, 0.6, 0.8))}
        st["no exchange, narrow corridor, push reward"] = {key: ((0.0,) * 3, none)}
        num, verdict = judge(st, {}, {})
        assert "push reward 0.700 [0.600, 0.800] (no exchange 0.010" in num
        assert "light reward" not in num  # not run: not shown
        # the row's verdict is its best condition's, which it names with the count tried
        assert verdict.startswith("reproduced")
        assert "only with push reward, one of 2 PGTA conditions" in verdict
        st["PGTA, narrow corridor, push reward"][key] = ((0.0,) * 3, (0.05, 0.01, 0.09))
        _, verdict = judge(st, {}, {})
        assert verdict.startswith("partly") and "only with push reward" in verdict


def test_arrival_verdict_asks_for_more_arrivals_than_without_exchange():
    """The arrival setting of the phototaxis claim: the better PGTA condition must arrive
    more often than no exchange (intervals apart) to count, and is "partly" while below
    the vehicle."""
    mr = _make_results()
    key = "external_arrivals_per_min"

    def stats(pgta, floor, none, vehicle):
        cells = {"PGTA": pgta, "PGTA, send floor 0.1": floor, "no exchange": none}
        return {k: {key: ((0.0,) * 3, v)} for k, v in {**cells, "baseline": vehicle}.items()}

    none, low = (0.1, 0.05, 0.15), (0.12, 0.0, 0.3)
    num, verdict = mr._judge_arrival(stats(low, (0.5, 0.3, 0.7), none, (0.6, 0.5, 0.7)), {}, {})
    assert verdict == (
        "reproduced: more arrivals than without exchange; level with the hand-designed vehicle"
    )
    assert "PGTA, send floor 0.1 0.500 [0.300, 0.700]" in num and "vehicle 0.600" in num
    _, verdict = mr._judge_arrival(stats(low, (0.3, 0.2, 0.4), none, (0.6, 0.5, 0.7)), {}, {})
    assert verdict.startswith("partly") and "below the hand-designed vehicle" in verdict
    _, verdict = mr._judge_arrival(stats(low, low, none, (0.6, 0.5, 0.7)), {}, {})
    assert verdict.startswith("not reproduced: no more arrivals")


def test_reproduction_table_gives_each_claim_one_row_and_every_setting_its_own(
    tmp_path, monkeypatch
):
    """One row per published claim: a claim tested in several settings shows the one of
    the highest verdict (the first of equals) and counts the verdicts of all; the table
    of settings lists each with its own verdict; a setting not re-run keeps its number
    and verdict from the previous results.md, without the count."""
    mr = _make_results()
    monkeypatch.setattr(mr, "other_rows", lambda: [])

    def says(verdict):
        return lambda st, dv, ex: (f"n={st['x']}", verdict)

    claims = [
        mr.Claim("one claim (A 2000)", "a", "setting a", says("partly: a")),
        mr.Claim("two claims (B 2001)", "b1", "setting b1", says("not reproduced: b1"), "b one"),
        mr.Claim("two claims (B 2001)", "b2", "setting b2", says("reproduced: b2"), "b two"),
        mr.Claim("two claims (B 2001)", "b3", "setting b3", says("reproduced: b3"), "b three"),
    ]
    monkeypatch.setattr(mr, "CLAIMS", claims)
    results = {k: ({"x": k}, {}) for k in ("a", "b1", "b2", "b3")}
    text = mr.reproduction_table(results, {})
    main, settings = text.split("### Every setting")
    assert main.count("| one claim (A 2000) |") == main.count("| two claims (B 2001) |") == 1
    assert "| two claims (B 2001) | setting b2 | n=b2 | reproduced: b2 (the best of 3 " in main
    assert "settings: 2 reproduced, 1 not reproduced; each in the next table) |" in main
    assert "| one claim (A 2000) | setting a | n=a | partly: a |" in main
    assert "setting a" not in settings
    for k, label in (("b1", "b one"), ("b2", "b two"), ("b3", "b three")):
        assert f"| B 2001: {label} | setting {k} | n={k} |" in settings
    old = tmp_path / "results.md"
    old.write_text(text)
    kept = mr.reproduction_table({"a": results["a"]}, {}, mr._old_rows(old))
    row = "| two claims (B 2001) | setting b2 *(previous regeneration)* | n=b2 | reproduced: b2"
    assert row + " (the best of 3 settings: 2 reproduced" in kept
    assert kept.count("(the best of ") == 1
    assert "| B 2001: b two | setting b2 *(previous regeneration)* | n=b2 | reproduced: b2 |" in (
        kept
    )


def test_held_out_line_reads_only_the_replicates_the_sweep_did_not_use(tmp_path):
    """The line under the reserve condition's validation table: item 2's measures on
    replicates 3 and up only (0 to 2 are the sweep's runs, reused)."""
    mr = _make_results()
    label = mr.SURVIVAL_RESERVE_LABEL
    folder = tmp_path / "survival" / mr._slug(label)
    runs = []
    for k in range(5):
        run = folder / "runs" / f"r{k}"
        run.mkdir(parents=True)
        rise = 100.0 if k < 3 else 1.0  # the sweep's replicates would show a rise of 100
        rows = ["step,time_s,external_on_station_fraction,external_time_alive_s"]
        rows += [f"{i},{i},{0.1 + rise * (i >= 9)},{5 + rise * (i >= 9)}" for i in range(10)]
        (run / "metrics.csv").write_text("\n".join(rows) + "\n")
        runs.append({"folder": f"runs/r{k}"})
    (folder / "sweep.json").write_text(json.dumps({"runs": runs}))
    val = {"evolved": [(0.3, 0.0)] * 3 + [(0.2, 0.0)] * 2, "random": [(0.1, 0.0)] * 5}
    line = mr.held_out_line(tmp_path, label, val)
    assert line.startswith("On the 2 seeds the sweep did not choose with (replicates 3 to 4)")
    assert "on station 0.100 [0.100, 0.100] -> 1.100 [1.100, 1.100]" in line
    assert "time alive 5.000 [5.000, 5.000] -> 6.000 [6.000, 6.000] s" in line
    assert "evolved - random, 0.100 [0.100, 0.100]" in line


def test_box_reward_sources_splits_a_box_run_and_refuses_other_folders(tmp_path, capsys):
    """docs/box_reward_sources.py: one table row per box_pushing run, shares summing to
    1; a folder that is not a box_pushing run is one line and exit 2, before any table."""
    from embodied.runner import RunOptions, run_scenario
    from embodied.scenario import get_scenario

    sys.path.insert(0, str(ROOT / "docs"))
    import box_reward_sources

    runs = {}
    for name in ("box_pushing", "phototaxis"):
        sc = get_scenario(name)
        cfg = sc.config({"run.steps": 60, "run.seed": 3})
        opts = RunOptions(out=tmp_path / name, no_rrd=True, quiet=True)
        assert run_scenario(sc, cfg, opts).exit_code == 0
        runs[name] = tmp_path / name
    assert box_reward_sources.main([str(runs["box_pushing"]), "--steps", "30"]) == 0
    out = capsys.readouterr().out.splitlines()
    assert len(out) == 3 and out[2].startswith("| box_pushing |")
    shares = [float(x) for x in out[2].strip("| ").split(" | ")[2:]]
    assert sum(shares) == pytest.approx(1.0, abs=0.011)  # printed to two decimals
    # the arena's measures (0.5 for a box at rest): only the pay above 0.5 is split
    sc = get_scenario("box_pushing")
    over = {"task.lanes": 3, "robots.count": 3, "task.width": 0.3, "task.boxes": 1}
    for fitness in ("local_external", "global_external"):
        cfg = sc.config({**over, "task.lamps": "alternate", "task.fitness": fitness})
        opts = RunOptions(out=tmp_path / fitness, no_rrd=True, quiet=True)
        assert run_scenario(sc, cfg.replace(**{"run.steps": 60}), opts).exit_code == 0
        s = box_reward_sources.sources(tmp_path / fitness, 30)
        assert 0.0 <= s["reward"] < 0.1  # at rest the reward is 0.5 a robot-step
    # a run in a plain runs/ folder is named as itself; a sweep's run as <sweep>/<run>
    plain = tmp_path / "work" / "runs" / "box_pushing-1"
    plain.mkdir(parents=True)
    assert box_reward_sources._label(plain) == "box_pushing-1"
    (tmp_path / "work" / "sweep.json").write_text("{}")
    assert box_reward_sources._label(plain) == "work/box_pushing-1"
    assert box_reward_sources.main([str(runs["box_pushing"]), "--steps", "0"]) == 2
    assert capsys.readouterr().err == "error: --steps = 0: an integer >= 1\n"
    assert box_reward_sources.main([str(runs["phototaxis"])]) == 2
    captured = capsys.readouterr()
    assert captured.out == ""
    assert captured.err.strip() == (
        f"error: RUN_DIR = '{runs['phototaxis']}': a box_pushing run (this is phototaxis)"
    )


def test_figure_axes_name_the_measure_and_its_unit_not_the_column():
    mr = _make_results()
    assert mr.axis_label(
        "external_mean_lamp_distance", "external: mean distance to the lamp (m)"
    ) == ("mean distance to the lamp (m)")
    assert mr.axis_label("mean_performance", "internal: mean virtual energy") == (
        "mean virtual energy (internal)"
    )
    assert mr.axis_label("x", "") == "x"
    for exp in mr.EXPERIMENTS:  # every plotted measure has a description to label it
        for metric in exp.plots:
            assert exp.metrics.get(metric), (exp.name, metric)

"""Validation under new conditions and export of controllers for real robots."""

from __future__ import annotations

import csv
import importlib.util
import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from embodied.runner import RunOptions, run_scenario
from embodied.scenario import get_scenario
from embodied.validate import export, export_main, validate, validate_main


def _run(tmp_path: Path, name: str = "phototaxis", **over) -> Path:
    sc = get_scenario(name)
    cfg = sc.config({"run.steps": 300, "robots.count": 6, **over})
    out = tmp_path / f"{name}-{len(over)}"
    assert run_scenario(sc, cfg, RunOptions(out=out, no_rrd=True, quiet=True)).exit_code == 0
    return out


def test_validate_writes_rows_summary_and_plot(tmp_path):
    run = _run(tmp_path)
    summary = validate(run, trials=2, noise=(0.0, 2.0), robots=(1,), steps=60, quiet=True)
    rows = list(csv.DictReader(open(run / "validation" / "validation.csv")))
    # (population + baseline) x (2 noise + alone) x 2 trials
    assert len(rows) == 2 * 3 * 2
    assert {r["genomes"] for r in rows} == {"population", "baseline"}
    assert {r["condition"] for r in rows} == {"noise x0", "noise x2", "alone"}
    assert "internal_performance" in rows[0] and "external_near_fraction" in rows[0]
    s = summary[0]
    assert s["external_near_fraction:f_min"] <= s["external_near_fraction:f_avg"]
    pytest.importorskip("matplotlib")
    assert (run / "validation" / "validation.png").stat().st_size > 1000


def test_validate_says_how_long_its_trials_are(tmp_path, capsys):
    """The default length (the run's, at most 3,000 steps) is visible in the output."""
    run = _run(tmp_path)  # 300 steps
    assert validate_main([str(run), "--trials", "1", "--no-baseline"]) == 0
    assert "over trials of 300 steps:" in capsys.readouterr().out


def test_validate_one_robot_lineage_and_table_model(tmp_path, khepera_tables):
    run = _run(tmp_path)
    validate(
        run,
        robot=2,
        trials=1,
        steps=30,
        ir_models=("table",),
        table=str(khepera_tables / "khepera-wall.sample"),
        baseline=False,
        quiet=True,
        out=tmp_path / "v1",
    )
    rows = list(csv.DictReader(open(tmp_path / "v1" / "validation.csv")))
    assert {r["condition"] for r in rows} == {"noise x1", "IR table"}
    assert rows[0]["genomes"] == "robot 2"
    validate(
        run, which="lineage", trials=1, steps=30, baseline=False, quiet=True, out=tmp_path / "v2"
    )
    rows = list(csv.DictReader(open(tmp_path / "v2" / "validation.csv")))
    assert rows[0]["genomes"].startswith("lineage")


def test_frozen_validation_changes_no_genome(tmp_path):
    from embodied.validate import _condition_cfg, load_run

    run = load_run(_run(tmp_path))
    cfg = _condition_cfg(run.cfg, {"noise": 1.0})
    assert cfg.exchange.protocol == "none" and cfg.exchange.mutation_rate == 0.0


def test_load_run_takes_the_last_snapshot_or_the_checkpoint_when_it_is_unreadable(tmp_path):
    from embodied.checkpoint import load_checkpoint
    from embodied.validate import load_run

    folder = _run(tmp_path)
    g = np.load(folder / "genomes.npy")
    run = load_run(folder)
    assert run.step == 300 == int(g["steps"][-1])
    np.testing.assert_array_equal(run.genomes, g["genomes"][-1])
    (folder / "genomes.npy").write_bytes(b"not a snapshot file")
    run = load_run(folder)
    _, payload = load_checkpoint(folder)
    np.testing.assert_array_equal(run.genomes, payload["genome"])


NEAT_GROWN = {  # odNEAT with structural mutations frequent enough to grow hidden nodes
    "controller.kind": "neat",
    "exchange.protocol": "odneat",
    "exchange.odneat.maturation": 10,
    "exchange.odneat.add_node_prob": 0.6,
    "exchange.odneat.add_connection_prob": 0.6,
}


def _load_standalone(path: Path):
    spec = importlib.util.spec_from_file_location("exported_controller", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


@pytest.mark.parametrize(
    ("scenario", "over"),
    [
        ("phototaxis", {}),
        ("phototaxis", {"controller.kind": "mlp"}),
        ("phototaxis", {"controller.kind": "elman"}),
        ("cleaning", {}),
        ("straight_line", {}),
        ("phototaxis", {"controller.kind": "braitenberg"}),
        ("box_pushing", {}),
        ("foraging", {}),
        ("navigation", NEAT_GROWN),
    ],
)
def test_export_gives_the_simulators_wheel_commands(tmp_path, scenario, over):
    run = _run(tmp_path, scenario, **over)
    out = export(run, 1, tmp_path / "export")
    doc = json.loads((out / "controller.json").read_text())
    mod = _load_standalone(out / "controller.py")
    ctrl = mod.load(str(out / "controller.json"))
    # replay the simulator: same genome on every robot, record inputs and commands
    sc = get_scenario(scenario)
    cfg = sc.config({"run.steps": 300, "robots.count": 6, **over})
    w = sc.world(cfg)
    if w.genome.shape[1]:
        w.set_genomes(np.tile(np.array(doc["genes"]), (w.n, 1)))
    scale = np.array(doc["input_scale"])
    for _ in range(80):
        w._sense()
        w._decide()
        raw = (w.inputs[0] * scale).tolist()
        left, right = ctrl.step(raw)
        np.testing.assert_allclose([left, right], w.commands[0] * doc["output_scale"], atol=1e-9)
        w._actuate()
        w._physics()
        w.step_index += 1


def test_exported_controller_runs_in_a_fresh_interpreter_without_the_package(tmp_path):
    run = _run(tmp_path)
    out = export(run, 0, tmp_path / "export")
    n = len(json.loads((out / "controller.json").read_text())["inputs"])
    code = (
        "import sys, json\n"
        f"sys.path[:] = [{str(out)!r}] + [p for p in sys.path if 'site-packages' not in p]\n"
        "try:\n    import embodied\n    raise SystemExit('the package was importable')\n"
        "except ImportError:\n    pass\n"
        "import controller\n"
        f"c = controller.load({str(out / 'controller.json')!r})\n"
        f"a = c.step([500.0] * {n}); b = c.step([0.0] * {n}); c.reset()\n"
        f"assert c.step([500.0] * {n}) == a\n"
        f"f = controller.load({str(out / 'controller.json')!r}, output_scale=1.0)\n"
        f"print(json.dumps([a, f.step([500.0] * {n})]))\n"
    )
    r = subprocess.run(
        [sys.executable, "-I", "-S", "-c", code],
        capture_output=True,
        text=True,
        check=False,
        cwd=tmp_path,
    )
    assert r.returncode == 0, r.stderr
    a, unit = json.loads(r.stdout)
    np.testing.assert_allclose(np.array(a) / 0.14, unit, atol=1e-12)  # rescaled output


def test_an_exported_controller_takes_one_scale_for_every_input_or_one_per_input(tmp_path):
    run = _run(tmp_path)
    out = export(run, 0, tmp_path / "export")
    mod = _load_standalone(out / "controller.py")
    n = len(json.loads((out / "controller.json").read_text())["inputs"])
    raw = [float(v) for v in np.linspace(0, 4000, n)]
    one = mod.load(str(out / "controller.json"), input_scale=4095, input_offset=5.0)
    each = mod.load(str(out / "controller.json"), input_scale=[4095] * n, input_offset=[5.0] * n)
    assert one.step(raw) == each.step(raw)
    assert one.step(raw) != mod.load(str(out / "controller.json")).step(raw)
    with pytest.raises(ValueError, match=f"input_scale needs {n} values, one per input"):
        mod.load(str(out / "controller.json"), input_scale=[1.0] * (n - 1))
    with pytest.raises(ValueError, match="input_scale needs non-zero values"):
        mod.load(str(out / "controller.json"), input_scale=0)
    for bad in ({"input_scale": math.inf}, {"input_offset": math.nan}, {"output_scale": math.nan}):
        with pytest.raises(ValueError, match=f"{next(iter(bad))} needs finite numbers"):
            mod.load(str(out / "controller.json"), **bad)
    with pytest.raises(ValueError, match=r"reading 2 \(.*\) is nan"):
        one.step([*raw[:2], float("nan"), *raw[3:]])  # a sensor fault does not drive
    with pytest.raises(ValueError, match=f"expected a list of {n} readings .*, got int"):
        one.step(5)
    one.reset(), each.reset()
    assert one.step(tuple(raw)) == each.step(raw)


def test_bad_input_exits_2(tmp_path, capsys):
    empty = tmp_path / "empty"
    empty.mkdir()
    assert validate_main([str(empty)]) == 2
    assert "config.json" in capsys.readouterr().err
    run = _run(tmp_path)
    assert export_main([str(run), "--robot", "99", "--out", str(tmp_path / "x")]) == 2
    assert "robot id in [0, 5]" in capsys.readouterr().err
    (run / "genomes.npy").unlink()
    for name in ("checkpoint.pkl", "checkpoint.pkl.prev"):
        (run / name).unlink(missing_ok=True)
    assert validate_main([str(run)]) == 2
    assert "genomes.npy or a checkpoint" in capsys.readouterr().err
    other = _run(tmp_path, "phototaxis", **{"controller.kind": "mlp"})
    doc = json.loads((other / "config.json").read_text())
    doc["config"]["controller"]["kind"] = "perceptron"  # genomes no longer fit
    (other / "config.json").write_text(json.dumps(doc))
    assert validate_main([str(other), "--trials", "1", "--steps", "5"]) == 2
    assert "incompatible" in capsys.readouterr().err


def test_a_refused_condition_or_folder_stops_validate_before_any_trial(tmp_path, capsys):
    """Each refusal is one line, before the first trial prints (a bad IR model or table,
    an unknown variant key were found only by the trials of the condition that used them,
    after every earlier trial had run; an unwritable --out was a traceback after all of
    them; --steps 0 ran the default length), and leaves no validation folder."""
    run = _run(tmp_path)
    base = [str(run), "--trials", "1", "--steps", "10"]
    cases = [
        (["--ir-model", "foo"], "error: sensors.ir.model = 'foo': one of ray, enki, table, none"),
        (["--variant", "exchange.rtae=1"], "error: exchange.rtae = 1: unknown key"),
        (["--ir-model", "table", "--table", str(tmp_path / "no.txt")], "a readable lookup-table"),
        (["--out", "/proc/x/v"], "error: --out = '/proc/x/v': a folder that can be created"),
        (["--out", str(tmp_path / "a" / "b"), "--ir-model", "foo"], "sensors.ir.model = 'foo'"),
        (["--steps", "0"], "error: --steps = 0: an integer >= 1"),
        (["--noise", ""], "error: --noise = '': at least one condition"),  # was a traceback
        (["--noise", "inf"], "error: --noise = 'inf': finite non-negative scales"),
        (["--table", str(run / "config.json")], "error: --table = "),  # silently unused
        (["--variant", "noequals"], "error: --variant = 'noequals': key=value"),  # said --set
        (["--noise", "0,1,0"], "error: --noise = '0,1,0': each scale once"),  # ran twice
        (["--robots", "1,1"], "error: --robots = '1,1': robot counts >= 1, each once"),
    ]
    (run / "validation").mkdir()
    (run / "validation" / "summary.csv").write_text("an earlier validation\n")
    for args, start in cases:  # the real error first, not the --out one (checked last)
        assert validate_main([*base, *args]) == 2
        out, err = capsys.readouterr()
        assert out == ""  # no trial ran
        assert len(err.strip().splitlines()) == 1 and start in err
        assert [p.name for p in (run / "validation").iterdir()] == ["summary.csv"]
        assert not (tmp_path / "a").exists()


def test_a_variant_the_run_never_reads_is_warned_about(tmp_path, capsys):
    run = _run(tmp_path)
    base = [str(run), "--trials", "1", "--steps", "10", "--no-baseline"]
    assert validate_main([*base, "--variant", "arena.width=3", "--out", str(tmp_path / "v")]) == 0
    err = capsys.readouterr().err.splitlines()
    assert err == [
        "warning: variant arena.width=3: arena.width = 3 has no effect: phototaxis builds its "
        "own arena (2 x 2 m before scaling; its task keys set it, see --list-config)"
    ]
    args = ["--variant", "motors.noise_sd=0.1", "--out", str(tmp_path / "w")]
    assert validate_main([*base, *args]) == 0
    assert capsys.readouterr().err == ""
    # a refused --out is the one line a refused command prints (the warning came first)
    assert validate_main([*base, "--variant", "arena.width=3", "--out", str(tmp_path / "v")]) == 2
    err = capsys.readouterr().err.splitlines()
    assert len(err) == 1 and err[0].startswith("error: --out = "), err
    # a long condition name widens its column instead of running into "trial"
    assert (
        validate_main([*base, "--variant", "motors.noise_sd=0.125", "--out", str(tmp_path / "x")])
        == 0
    )
    lines = [ln for ln in capsys.readouterr().out.splitlines() if " trial 0: " in ln]
    assert any("variant motors.noise_sd=0.125 trial 0: " in ln for ln in lines), lines
    assert len({ln.index(" trial 0: ") for ln in lines}) == 1  # one column for all


def test_export_refuses_an_unwritable_folder_and_keeps_an_earlier_export(tmp_path, capsys):
    run = _run(tmp_path)
    assert export_main([str(run), "--robot", "0", "--out", "/proc/x"]) == 2
    assert capsys.readouterr().err.startswith("error: --out = '/proc/x': a folder that can be")
    out = tmp_path / "ctrl"
    assert export_main([str(run), "--robot", "0", "--out", str(out)]) == 0
    first = (out / "controller.json").read_text()
    assert export_main([str(run), "--robot", "1", "--out", str(out)]) == 2
    assert capsys.readouterr().err.strip() == (
        f"error: --out = '{out}': another folder, or --force to replace the controller.json "
        "it holds"
    )
    assert (out / "controller.json").read_text() == first
    assert export_main([str(run), "--robot", "1", "--out", str(out), "--force"]) == 0
    assert json.loads((out / "controller.json").read_text())["run"]["robot"] == 1


def test_a_second_validation_into_the_same_folder_needs_force(tmp_path, capsys):
    """Nothing already written is lost: validate refuses a folder that holds a validation
    in one line naming --out, before any trial, and replaces it with --force."""
    run = _run(tmp_path)
    args = [str(run), "--trials", "1", "--steps", "10", "--no-baseline", "--quiet"]
    assert validate_main(args) == 0
    first = (run / "validation" / "validation.csv").read_text()
    assert validate_main([*args, "--seed", "5"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == [
        f"error: --out = '{run / 'validation'}': another folder, or --force to replace the "
        "validation it already holds (validation.csv)"
    ]
    assert (run / "validation" / "validation.csv").read_text() == first
    assert validate_main([*args, "--seed", "5", "--force"]) == 0
    assert (run / "validation" / "validation.csv").read_text() != first


def test_box_runs_in_episodes_are_validated_by_their_rate_of_box_travel(tmp_path, capsys):
    """With two lamps or episodes the box progress sums the travel toward the lit lamp, so
    its mean over a trial grows with the trial; validation ranks such runs by the travel
    per robot-minute, and the others by the box progress."""
    sc = get_scenario("box_pushing")
    trial = {"task.episode": 6.0}
    assert sc.score_for(sc.config(trial)) == ("external_pushed_per_robot_min", True)
    assert sc.score_for(sc.config({})) == ("external_box_progress", True)
    run = _run(tmp_path, "box_pushing", **{"task.episode": 6.0, "run.steps": 120})
    assert validate_main([str(run), "--trials", "1", "--steps", "60", "--no-baseline"]) == 0
    out = capsys.readouterr().out
    assert "external_pushed_per_robot_min (higher is better)" in out


def test_sd_of_equal_trials_is_exactly_zero():
    from embodied.validate import _sd

    same = np.full(7, 0.1)
    assert np.std(same) > 0  # numpy's rounding residue, which validate must not print
    assert _sd(same) == 0.0
    assert _sd(np.array([1.0, 2.0, np.nan])) == 0.5
    assert np.isnan(_sd(np.array([np.nan])))


@pytest.mark.filterwarnings("ignore:Mean of empty slice", "ignore:All-NaN slice")
def test_export_of_an_odneat_network_lists_its_graph(tmp_path):
    # (short trials of 6 robots can leave an external column all NaN: validate's warnings)
    run = _run(tmp_path, "navigation", **NEAT_GROWN)
    out = export(run, 1, tmp_path / "export")
    doc = json.loads((out / "controller.json").read_text())
    net = doc["network"]
    genes = doc["genes"]
    assert len(net["hidden_nodes"]) == int(genes[0]) and len(net["connections"]) == int(genes[1])
    assert all(c["target"].startswith(("out", "h")) for c in net["connections"])
    assert any(c["source"] == "bias" for c in net["connections"])
    # odNEAT grew this run's networks beyond the initial perceptron
    g = np.load(run / "genomes.npy")["genomes"][-1]
    assert g[:, 0].max() >= 1 and g[:, 1].max() > 18
    # and its genomes validate like any others (population and most common lineage)
    summary = validate(run, trials=1, noise=(0.0,), robots=(), steps=100, quiet=True)
    assert {s["genomes"].split(" ")[0] for s in summary} >= {"population", "baseline"}
    summary = validate(
        run, which="lineage", trials=1, noise=(0.0,), robots=(), steps=40, quiet=True
    )
    assert any(s["genomes"].startswith("lineage") for s in summary)


def test_summary_of_a_metric_undefined_in_every_trial_is_nan_without_a_warning():
    import warnings

    from embodied.validate import _summarise

    rows = [
        {"genomes": "evolved", "condition": "same", "trial": t, "seed": t, "score": s, "m": m}
        for t, (s, m) in enumerate([(1.0, math.nan), (3.0, math.nan), (math.nan, math.nan)])
    ]
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        (row,) = _summarise(rows, "score", higher=True)
    assert row["score:f_avg"] == 2.0 and row["score:f_min"] == 1.0
    assert math.isnan(row["m:f_avg"]) and math.isnan(row["m:f_min"]) and math.isnan(row["m:sd"])


def test_the_validation_plot_keeps_every_marker_whole_and_clear_of_its_legend(
    tmp_path, monkeypatch
):
    """A score at the top of the range (the baseline's, say) was drawn on the axes' edge,
    half cut off, under the legend."""
    plt = pytest.importorskip("matplotlib.pyplot")
    from embodied.validate import _plot

    figs = []
    monkeypatch.setattr(plt, "close", figs.append)
    summary = [
        {"genomes": g, "condition": c, "s:f_avg": v, "s:sd": 0.0}
        for g, v in (("population", 0.0), ("baseline", 0.1667))
        for c in ("noise x1", "variant arena.width=3")
    ]
    assert _plot(tmp_path / "v.png", summary, "s", "population")
    (fig,) = figs
    (ax,) = fig.axes
    lo, hi = ax.get_ylim()
    assert lo < 0.0 and hi > 0.1667 + 0.01  # room above and below the extreme markers
    fig.canvas.draw()
    box, legend = ax.get_window_extent(), ax.get_legend().get_window_extent()
    assert not box.overlaps(legend)

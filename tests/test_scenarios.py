"""Every scenario: registered, documented, runs into a complete run folder, keeps invariants."""

from __future__ import annotations

import csv
import json
import re
from pathlib import Path

import numpy as np
import pytest

from embodied.check import check_world
from embodied.config import ConfigError
from embodied.runner import RunOptions, run_scenario
from embodied.scenario import Scenario, get_scenario, registry
from tests.conftest import make_percepts

ROOT = Path(__file__).resolve().parents[1]
FILES = sorted(p.stem for p in (ROOT / "scenarios").glob("*.py") if not p.stem.startswith("_"))
EXPECTED = {
    "phototaxis",
    "navigation",
    "survival",
    "cleaning",
    "wandering",
    "box_pushing",
    "straight_line",
    "foraging",
}


def test_registry_matches_the_folder():
    reg = registry()
    assert set(reg) == set(FILES) == EXPECTED
    for name, sc in reg.items():
        assert isinstance(sc, Scenario)
        text = (ROOT / "scenarios" / f"{name}.py").read_text()
        assert 'if __name__ == "__main__":' in text and "scenario_main(SCENARIO)" in text
        assert len(sc.doc) > 300, f"{name} is not documented at the top of its file"
        assert "differ" in sc.doc, f"{name} does not say how it differs from the original"
        assert (ROOT / "docs" / "scenarios.md").read_text().count(f"`{name}`") >= 1


@pytest.mark.parametrize("name", sorted(EXPECTED))
def test_smoke_run_writes_a_complete_run_folder(tmp_path, name):
    sc = get_scenario(name)
    cfg = sc.config({"run.steps": 300, "record.every": 100, "run.seed": 1})
    res = run_scenario(sc, cfg, RunOptions(out=tmp_path / name, quiet=True))
    assert res.exit_code == 0
    out = tmp_path / name
    for f in (
        "config.json",
        "metrics.csv",
        "receptions.csv",
        "genomes.npy",
        "summary.json",
        "recording.rrd",
    ):
        assert (out / f).stat().st_size > 0, f
    rows = list(csv.DictReader((out / "metrics.csv").open()))
    assert [r["step"] for r in rows] == ["100", "200", "300"]
    ext = [k for k in rows[0] if k.startswith("external_")]
    assert ext, "every scenario records an external measure"
    for r in rows:
        for k in ext:
            float(r[k])
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "completed"
    g = np.load(out / "genomes.npy")
    assert g["genomes"].shape[1] == cfg.robots.count


@pytest.mark.parametrize("name", sorted(EXPECTED))
def test_scenario_worlds_pass_the_checker(name):
    sc = get_scenario(name)
    cfg = sc.config({"run.seed": 4})
    check_world(lambda: sc.world(cfg), steps=150)


@pytest.mark.parametrize("name", sorted(EXPECTED - {"straight_line"}))
def test_arena_scales_with_robot_count(name):
    sc = get_scenario(name)
    small = sc.config({})
    big = sc.config({"robots.count": 4 * small.robots.count})
    a, b = sc.build_arena(small), sc.build_arena(big)
    assert b.area == pytest.approx(4 * a.area)
    assert len(b.objects) == 4 * len(a.objects)  # the object density is kept too


@pytest.mark.parametrize("fitness", ["local_external", "global_external"])
def test_box_pushing_refuses_external_fitness_where_no_box_is_one_robots(fitness):
    sc = get_scenario("box_pushing")
    for over in ({}, {"task.lamps": "alternate"}):
        cfg = sc.config({**over, "task.fitness": fitness})
        with pytest.raises(ConfigError, match="needs task.lanes >= 2, where each box"):
            sc.world(cfg)
    one_lamp = sc.config({**LANES, "task.lamps": "one", "task.fitness": fitness})
    with pytest.raises(ConfigError, match=r"in lanes needs two lamps .* or episodes"):
        sc.world(one_lamp)
    sc.world(sc.config({**ONE_LAMP_TRIALS, "task.fitness": fitness}))  # episodes: accepted


def test_cleaning_layouts_differ():
    sc = get_scenario("cleaning")
    pos = {
        lay: np.array([o.center for o in sc.build_arena(sc.config({"task.layout": lay})).objects])
        for lay in ("grid", "random", "ring", "cluster")
    }
    assert len({p.tobytes() for p in pos.values()}) == 4


def test_docs_page_is_up_to_date():
    import importlib.util

    spec = importlib.util.spec_from_file_location(
        "make_scenarios", ROOT / "docs" / "make_scenarios.py"
    )
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    assert (ROOT / "docs" / "scenarios.md").read_text() == mod.render(), (
        "docs/scenarios.md is stale: run python docs/make_scenarios.py"
    )


PGTA = sorted(n for n, sc in registry().items() if sc.defaults.get("exchange.protocol") == "pgta")
# foraging keeps PGTA's published send rule (floor 0): an item lifts an energy at 0 at any
# time, so its all-zero state is not absorbing (the test after the next shows it)
PGTA_FLOOR = [n for n in PGTA if n != "foraging"]


@pytest.mark.parametrize("name", PGTA_FLOOR)
def test_pgta_population_with_every_energy_zero_still_sends_and_its_genes_move(name):
    """No absorbing all-zero state by default (issue 17): PGTA sends with rate * e, so a
    population whose energies are all 0 would never send again; the scenarios' send floor
    keeps genes moving."""
    sc = get_scenario(name)
    cfg = sc.config({"run.seed": 2})
    assert cfg.exchange.send_floor > 0
    w = sc.world(cfg)
    w.measure.update = lambda p, perf: perf.fill(0.0)  # every e held at 0
    w.performance[:] = 0.0
    start = w.genome.copy()
    w.run(400)
    assert (w.performance == 0.0).all()
    assert w.total_sent > 0 and w.total_accepted > 0
    assert (w.genome != start).any()


def test_foraging_population_leaves_the_all_zero_state_by_picking_items():
    """Foraging sends with PGTA's rate * e and no floor; from every energy at 0 the random
    initial controllers pick items up by chance, and each item lifts its robot's energy,
    so genes move again."""
    sc = get_scenario("foraging")
    cfg = sc.config({"run.seed": 2, "performance.initial": 0.0})
    assert cfg.exchange.send_floor == 0.0
    w = sc.world(cfg)
    assert (w.performance == 0.0).all()
    w.run(600)
    assert w.performance.max() > 0 and w.total_sent > 0 and w.total_accepted > 0


def test_navigation_population_leaves_the_all_zero_state_when_it_does_the_task():
    """From every energy at 0, robots that move fast and straight away from obstacles
    (Braitenberg-initialised perceptrons) earn energy: the zero state is not absorbing."""
    sc = get_scenario("navigation")
    cfg = sc.config({"run.seed": 2, "controller.init": "braitenberg", "performance.initial": 0.0})
    w = sc.world(cfg)
    assert (w.performance == 0.0).all()
    w.run(600)
    assert w.performance.max() > 0.3


def test_box_pushing_light_reward_pays_pushing_toward_the_lamp_only():
    """local_light = s * v * min(L) / max(L): box in front, moving, lamp ahead."""
    from scenarios.box_pushing import local_light

    ir = np.zeros((5, 8))
    ir[[0, 2, 3, 4], 2] = 0.8  # a box in front of robots 0, 2, 3 and 4
    light = np.array([[0.1, 0.1], [0.1, 0.1], [0.1, 0.0], [0.2, 0.1], [0.0, 0.0]])
    speed = np.array([0.5, 1.0, 0.5, 1.0, 0.5])
    r = local_light(make_percepts(5, ir=ir, light=light, speed=speed))
    # 0: pushing straight at the lamp; 1: driving in free space; 2: lamp 45 degrees or
    # more off the heading; 3: lamp off to one side, half; 4: no light at all
    np.testing.assert_allclose(r, [0.4, 0.0, 0.0, 0.4, 0.0], rtol=0, atol=1e-12)
    stuck = local_light(make_percepts(1, ir=ir[:1], light=light[:1], speed=np.zeros(1)))
    assert stuck[0] == 0.0  # pushing against the far wall: the box no longer moves
    # the lamp behind: both readings are noise; under the floor they pay nothing
    noise = np.array([[0.03, 0.02], [0.2, 0.1]])
    r = local_light(make_percepts(2, ir=ir[[0, 0]], light=noise, speed=np.ones(2)), 0.05)
    np.testing.assert_allclose(r, [0.0, 0.4], rtol=0, atol=1e-12)


def test_box_pushing_light_drive_reward_pays_driving_at_the_lamp_and_doubles_with_a_box():
    """local_light_drive = a * v * (1 + s) / 2: 0.5 driving straight at the lamp, up to 1
    pushing a box at it, 0 away from it, stuck, or with the lamp unseen."""
    from scenarios.box_pushing import local_light_drive

    ir = np.zeros((6, 8))
    ir[[0, 3, 5], 2] = 1.0  # a box in front of robots 0, 3 and 5
    light = np.array([[0.1, 0.1], [0.1, 0.1], [0.2, 0.1], [0.1, 0.0], [0.03, 0.02], [0.1, 0.1]])
    speed = np.array([1.0, 1.0, 0.5, 1.0, 1.0, 0.0])
    r = local_light_drive(make_percepts(6, ir=ir, light=light, speed=speed), 0.05)
    # 0: pushing at the lamp; 1: driving at it; 2: lamp to one side, half speed; 3: lamp
    # 45 degrees or more off; 4: lamp behind (noise under the floor); 5: stuck
    np.testing.assert_allclose(r, [1.0, 0.5, 0.125, 0.0, 0.0, 0.0], rtol=0, atol=1e-12)
    sc = get_scenario("box_pushing")
    cfg = sc.config({"task.fitness": "local_light_drive", "run.steps": 20})
    w = sc.world(cfg)
    w.run(20)
    assert np.all((w.percepts.reward >= 0.0) & (w.percepts.reward <= 1.0))


def test_box_pushing_push_reward_pays_the_light_reward_only_when_touching():
    """local_push = c * local_light: a robot trailing another toward the lamp sees it
    as a box with its front IR, but pushing needs the bumper's contact."""
    from scenarios.box_pushing import local_light, local_push

    ir = np.zeros((3, 8))
    ir[:, 2] = 0.8  # something in front of every robot
    light = np.full((3, 2), 0.1)  # the lamp straight ahead
    speed = np.array([0.5, 0.5, 0.0])
    contact = np.array([1.0, 0.0, 1.0])
    p = make_percepts(3, ir=ir, light=light, speed=speed, contact=contact)
    # 0: pushing a box at the lamp; 1: trailing a robot, not touching; 2: stuck
    np.testing.assert_allclose(local_push(p, 0.05), [0.4, 0.0, 0.0], rtol=0, atol=1e-12)
    assert local_light(p, 0.05)[1] == 0.4  # what local_light paid the trailing robot
    sc = get_scenario("box_pushing")
    w = sc.world(sc.config({"task.fitness": "local_push", "run.steps": 20}))
    w.run(20)
    assert np.all((w.percepts.reward >= 0.0) & (w.percepts.reward <= 1.0))
    assert np.all(w.percepts.reward[w.percepts.contact == 0] == 0.0)


def test_box_pushing_push_ahead_reward_needs_both_front_sensors():
    """local_push_ahead = c * min(s2, s3) * v * a: a box pushed squarely (both front
    sensors) pays, a wall beside a robot sliding along it (one sensor) pays its low
    reading, nothing when not touching."""
    from scenarios.box_pushing import local_push_ahead

    ir = np.zeros((3, 8))
    ir[0, 2:4] = (0.8, 0.6)  # a box ahead
    ir[1, 2:4] = (0.9, 0.0)  # a wall on the left
    ir[2, 2:4] = (0.8, 0.6)
    p = make_percepts(
        3,
        ir=ir,
        light=np.full((3, 2), 0.1),
        speed=np.full(3, 0.5),
        contact=np.array([1.0, 1.0, 0.0]),
    )
    np.testing.assert_allclose(local_push_ahead(p, 0.05), [0.3, 0.0, 0.0], rtol=0, atol=1e-12)


LANES = {
    "robots.count": 3,
    "task.lanes": 3,
    "task.width": 0.3,
    "task.boxes": 1,
    "task.lamps": "alternate",
    "task.respawn": True,
    "exchange.line_of_sight": False,
    "exchange.range": 2.0,
}
ONE_LAMP_TRIALS = {**LANES, "task.lamps": "one", "task.respawn": False, "task.episode": 10.0}


def test_box_pushing_lanes_keep_each_robot_alone_with_its_box_and_lamps():
    """task.lanes: robot k and box k start and stay in lane k, each lane has its near
    and far lamp, genes pass between lanes (no line of sight), and a delivered box
    reappears in its own lane."""
    from scenarios.box_pushing import LANE_WALL, _put

    sc = get_scenario("box_pushing")
    w = sc.world(sc.config({**LANES, "run.steps": 400}))
    pitch = 0.3 + LANE_WALL
    lane = lambda y: np.floor(y / pitch).astype(int)  # noqa: E731
    assert list(lane(w.pos[:, 1])) == [0, 1, 2] and list(lane(w.obj_pos[:, 1])) == [0, 1, 2]
    assert w.arena.bounds[3] == pytest.approx(3 * 0.3 + 2 * LANE_WALL)
    assert len(w.sensors.lights) == 6
    np.testing.assert_allclose(w.sensors.lights[:, 1], np.repeat([0.15, 0.46, 0.77], 2))
    accepted = 0
    for _ in range(400):
        w.step()
        accepted += w.step_accepted
    assert list(lane(w.pos[:, 1])) == [0, 1, 2] and list(lane(w.obj_pos[:, 1])) == [0, 1, 2]
    assert accepted > 0  # one robot a lane: every accepted gene crossed a wall
    lamps = w.processes[0]
    _put(w, 1, w.arena.bounds[2] - 0.1, 0.46)  # box 1 at the far end of its lane
    lamps.step(w)
    assert lamps.delivered[1] + lamps.wrong[1] == 1 and lane(w.obj_pos[1:2, 1])[0] == 1


def test_box_pushing_external_reward_pays_each_robot_its_own_boxs_travel():
    """local_external: robot k's reward is (1 + v) / 2, v how far lane k's box moved
    toward the lit lamp this step over the robot's top-speed stride, clipped to [-1, 1]
    (0.5 at rest, below it moving away); another lane's box pays robot k nothing."""
    sc = get_scenario("box_pushing")
    w = sc.world(sc.config({**LANES, "task.fitness": "local_external"}))
    assert w.reward_fn is None
    lamps = w.processes[0]
    stride = w.cfg.robot.max_speed * w.dt
    assert lamps.sign == 1.0  # the far lamp (x = length) is lit first
    lamps.prev[:] = w.obj_pos[:, 0]
    x = w.obj_pos[:, 0].copy()
    w.obj_pos[:, 0] = x + np.array([0.5, -0.5, 3.0]) * stride
    lamps.step(w)
    np.testing.assert_allclose(w.reward, [0.75, 0.25, 1.0], rtol=0, atol=1e-12)
    w.obj_pos[:, 0] = x
    lamps.prev[:] = x
    lamps._light(0)  # the near lamp lit: motion toward x = 0 pays
    w.obj_pos[0, 0] = x[0] - 0.25 * stride
    lamps.step(w)
    np.testing.assert_allclose(w.reward, [0.625, 0.5, 0.5], rtol=0, atol=1e-12)


def test_box_pushing_global_external_pays_the_increment_of_sk_f():
    """global_external: (1 + v) / 2 with v the box's travel toward the lit lamp minus half
    the change of the robot-box distance, over the stride: closing in pays, backing off
    costs, and a box that reappears is not a robot moving away."""
    sc = get_scenario("box_pushing")
    w = sc.world(sc.config({**LANES, "task.fitness": "global_external"}))
    lamps, stride = w.processes[0], w.cfg.robot.max_speed * w.dt
    lamps.prev[:] = w.obj_pos[:, 0]
    lamps.dist = lamps._distances(w)
    d0 = lamps.dist.copy()
    w.pos[0, 0] += 0.5 * stride  # robot 0 closes in on its box (ahead of it, at larger x)
    w.pos[1, 0] -= 0.5 * stride  # robot 1 backs off
    w.obj_pos[2, 0] += 0.4 * stride  # box 2 goes toward the lit lamp, away from its robot
    lamps.step(w)
    got = lamps._distances(w) - d0
    assert got[0] < 0 < got[1]
    want = 0.5 * (1 + np.clip((np.array([0, 0, 0.4 * stride]) - 0.5 * got) / stride, -1, 1))
    np.testing.assert_allclose(w.reward, want, rtol=0, atol=1e-12)
    assert w.reward[0] > 0.5 > w.reward[1]
    np.testing.assert_allclose(lamps.dist, lamps._distances(w), rtol=0, atol=0)
    # box 1 delivered at the far end: it reappears in the middle, far from its robot;
    # the jump is not charged, and the next step measures from where it reappeared
    from scenarios.box_pushing import _put

    _put(w, 1, w.arena.bounds[2] - 0.1, w.obj_pos[1, 1])
    lamps.prev[:] = w.obj_pos[:, 0]
    lamps.dist = lamps._distances(w)
    lamps.step(w)
    assert lamps.delivered[1] == 1 and w.reward[1] == 0.5
    np.testing.assert_allclose(lamps.dist, lamps._distances(w), rtol=0, atol=0)


def _box_resumes_bit_for_bit(tmp_path: Path, overrides: dict, stop: int) -> None:
    """A box_pushing run stopped at ``stop`` and resumed ends as the run made at once."""
    from embodied.checkpoint import load_checkpoint

    sc = get_scenario("box_pushing")
    cfg = sc.config({**LANES, **overrides})
    opts = {"no_rrd": True, "quiet": True}
    whole = run_scenario(sc, cfg, RunOptions(out=tmp_path / "whole", **opts))
    part = run_scenario(sc, cfg, RunOptions(out=tmp_path / "part", max_steps=stop, **opts))
    again = run_scenario(sc, cfg, RunOptions(out=tmp_path / "part", resume=True, **opts))
    assert whole.exit_code == part.exit_code == again.exit_code == 0
    _, a = load_checkpoint(tmp_path / "whole")
    _, b = load_checkpoint(tmp_path / "part")
    assert a["state_hash"] == b["state_hash"]
    assert (tmp_path / "whole" / "metrics.csv").read_text() == (
        tmp_path / "part" / "metrics.csv"
    ).read_text()


def test_box_pushing_global_external_resumes_bit_for_bit(tmp_path):
    _box_resumes_bit_for_bit(tmp_path, {"task.fitness": "global_external", "run.steps": 240}, 110)


def test_box_pushing_episodes_start_the_arena_over_and_nothing_else():
    """task.episode: at each episode's first step every box is at rest at its start
    place, every robot at rest at a fresh place of its lane's start region, the far lamp
    lit; between episodes nothing is put back; genomes and energies carry on."""
    from scenarios.box_pushing import _lamps

    sc = get_scenario("box_pushing")
    cfg = sc.config({**LANES, "task.switch": 5.0, "task.episode": 10.0, "run.seed": 4})
    w = sc.world(cfg)
    start_pos, start_box = w.pos.copy(), w.obj_pos.copy()
    w.run(99)
    assert np.abs(w.obj_pos - start_box).max() > 1e-3 or np.abs(w.pos - start_pos).max() > 0.05
    assert _lamps(w).lit == 0  # the near lamp for steps 50 to 99
    genome = w.genome.copy()
    w.performance[:] = 0.5
    w.step()
    assert w.step_index == 100 and _lamps(w).lit == 1
    assert np.array_equal(w.obj_pos, start_box) and np.all(w.obj_angle == 0.0)
    assert np.all(w.vel == 0.0) and np.all(w.angvel == 0.0)
    body = np.array([b.position for b in w.physics.robot_bodies])
    assert np.allclose(body, w.pos) and not np.allclose(w.pos, start_pos)
    bands = w.arena.meta["lanes"]
    r = cfg.robot.radius
    for k, (y0, y1) in enumerate(bands):
        assert y0 + r - 1e-9 <= w.pos[k, 1] <= y1 - r + 1e-9
        assert w.pos[k, 0] <= 0.3 * cfg.task.length
    assert np.array_equal(w.genome, genome)
    assert np.all(w.performance > 0.4)  # one step's update, not a reset
    moved = w.obj_pos.copy()
    w.run(50)
    assert not np.array_equal(w.obj_pos, moved) or not np.array_equal(w.pos, body)


def test_box_pushing_episodes_refuse_what_they_cannot_restart():
    sc = get_scenario("box_pushing")
    for bad, allowed in (
        ({"task.switch": 30.0, "task.episode": 45.0}, "whole multiple of 2 x task.switch (60 s,"),
        ({"task.lamps": "one", "task.episode": 60.0}, "task.respawn = true: false with"),
        ({"task.lamps": "one", "task.respawn": False, "task.episode": 0.04}, "at least run.dt"),
    ):
        with pytest.raises(ConfigError, match=re.escape(allowed)):
            sc.world(sc.config({**LANES, **bad}))


def test_box_pushing_episodes_resume_bit_for_bit(tmp_path):
    episodes = {"task.switch": 5.0, "task.episode": 10.0, "run.steps": 260}
    _box_resumes_bit_for_bit(tmp_path, episodes, 150)  # stopped mid-episode


def test_box_pushing_one_lamp_episodes_are_the_papers_trials():
    """One lamp in episodes: each lane's box starts on its centre line ahead of the
    robot, the far lamp never goes dark, the box is back at its start every episode, and
    the papers' measure pays the own box's travel toward that lamp; the rows count the
    travel across episodes, not the jumps back."""
    from scenarios.box_pushing import LAMP_LIT, _lamps

    sc = get_scenario("box_pushing")
    cfg = sc.config({**ONE_LAMP_TRIALS, "task.fitness": "local_external", "run.seed": 3})
    w = sc.world(cfg)
    lamps, bands = _lamps(w), w.arena.meta["lanes"]
    start_box = w.obj_pos.copy()
    for k, (y0, y1) in enumerate(bands):
        assert start_box[k, 1] == pytest.approx((y0 + y1) / 2)
        assert w.pos[k, 0] < start_box[k, 0] - cfg.task.box_size / 2
    level = w.sensors.lights[:, 2].copy()
    assert len(level) == 3 and (level > 0).all()  # one lamp a lane, lit
    assert lamps.draw()["lamps"][2].tolist() == [list(LAMP_LIT)] * 3
    stride = cfg.robot.max_speed * w.dt
    lamps.prev[:] = w.obj_pos[:, 0]
    w.obj_pos[:, 0] += np.array([0.5, -0.5, 0.0]) * stride
    lamps.step(w)
    np.testing.assert_allclose(w.reward, [0.75, 0.25, 0.5], rtol=0, atol=1e-12)
    from scenarios.box_pushing import _put

    w = sc.world(cfg)
    lamps = _lamps(w)
    w.run(99)
    np.testing.assert_array_equal(w.sensors.lights[:, 2], level)
    w.physics.flush()
    _put(w, 0, start_box[0, 0] + 0.5, start_box[0, 1])  # box 0 half a metre on
    lamps.prev[0] = w.obj_pos[0, 0]
    before = lamps.toward.copy()
    w.step()  # step 100 starts the second episode
    assert np.array_equal(w.obj_pos, start_box)
    np.testing.assert_array_equal(w.sensors.lights[:, 2], level)
    assert np.abs(lamps.toward - before).max() < 2 * stride  # the jump back is no travel


def test_box_pushing_one_lamp_episodes_resume_bit_for_bit(tmp_path):
    trials = {**ONE_LAMP_TRIALS, "task.fitness": "local_external", "run.steps": 260}
    _box_resumes_bit_for_bit(tmp_path, trials, 150)


def test_box_pushing_lane_walls_hide_the_other_lanes_lamps():
    """Robots facing the far lamps: each sees its own lane's lamp, and a robot whose
    lamp is dark reads nothing of the lamp of the lane beside it (6 degrees off its
    heading, behind the wall)."""
    sc = get_scenario("box_pushing")
    cfg = sc.config(
        {**LANES, "task.lamps": "one", "sensors.light.noise_sd": 0.0, "sensors.light.gain_sd": 0.0}
    )
    w = sc.world(cfg)
    w.heading[:] = 0.0
    w._after_physics()
    w._sense()
    lit = w.percepts.light.copy()
    assert (lit[:, :2].max(axis=1) > 0.02).all()  # about 0.5 / d^2, d 2.4 to 2.9 m
    w.sensors.lights[[0, 2], 2] = 0.0  # lanes 0 and 2 dark
    w._sense()
    dark = w.percepts.light
    assert dark[0].max() == 0.0 and dark[2].max() == 0.0
    np.testing.assert_array_equal(dark[1], lit[1])
    with pytest.raises(ConfigError, match=r"robots.count = 4: equal to task.lanes \(3\)"):
        sc.world(sc.config({**LANES, "robots.count": 4}))
    # lanes whose walls stop the genes: said, once the user sets task.lanes
    sight = sc.config({**LANES, "exchange.line_of_sight": True})
    (line,) = sc.warnings(sight, ["task.lanes"])
    assert "no genes cross the lane walls" in line
    short = sc.config({**LANES, "exchange.range": 0.3})
    (line,) = sc.warnings(short, ["task.lanes"])
    assert "exchange.range = 0.3 m: the lanes are 0.31 m apart" in line
    assert sc.warnings(sc.config(LANES), ["task.lanes"]) == []
    assert sc.warnings(sc.config({**LANES, "exchange.protocol": "none"}), ["task.lanes"]) == []
    assert sc.warnings(sc.config(LANES), ["task.lanes"]) == []


def test_box_pushing_light_reward_is_a_choice_of_the_scenario():
    sc = get_scenario("box_pushing")
    cfg = sc.config({"task.fitness": "local_light", "run.steps": 20})
    w = sc.world(cfg)
    for _ in range(20):
        w.step()
    assert np.all((w.percepts.reward >= 0.0) & (w.percepts.reward <= 1.0))


def test_survival_measures_average_every_step_and_count_stopped_robots_as_zero():
    """The survival evaluator's row is the mean over the interval's steps; time alive over
    all robots counts a stopped robot 0, over the alive ones it leaves it out."""
    sc = get_scenario("survival")
    cfg = sc.config({"robots.count": 6, "arena.scale_with_robots": True})
    w = sc.world(cfg)
    ev = sc.evaluator(cfg)
    w.battery[:2] = 0.5  # robots 0 and 1 die within the first steps
    since = np.zeros(w.n)
    expect = []
    for _ in range(30):
        w.step()
        ev.step(w)
        alive = w.alive.copy()
        since[~alive] = w.time
        t = np.where(alive, w.time - since, 0.0)
        on = alive & (w.station >= 0)
        life = t[alive].mean() if alive.any() else 0.0
        expect.append([alive.mean(), on.mean(), life, t.mean()])
    assert not w.alive[:2].any() and w.alive[2:].any()
    row = ev.row(w)
    got = [row[k] for k in ev.KEYS]
    np.testing.assert_allclose(got, np.mean(expect, axis=0), rtol=1e-12)
    assert row["external_time_alive_s"] < row["external_mean_lifetime_s"]
    # the next row covers only the steps after this one
    w.step()
    ev.step(w)
    since[~w.alive] = w.time
    t = np.where(w.alive, w.time - since, 0.0)
    assert ev.row(w)["external_time_alive_s"] == pytest.approx(t.mean(), rel=1e-12)


def test_survival_food_harvest_is_items_eaten_per_alive_robot_minute():
    """task.source = food: no stations, food items that the robots eat (battery up by
    task.food_energy, capped) and that regrow; the harvest rate of a row is the items
    eaten over the interval divided by the alive robot-minutes, the food on the floor its
    mean over the steps, and the on-station fraction is not reported."""
    from embodied.items import find_items
    from scenarios.survival import FOOD

    sc = get_scenario("survival")
    over = {**FOOD, "robots.count": 8, "arena.scale_with_robots": True, "run.seed": 3}
    cfg = sc.config({**over, "task.food_items": 200, "task.food_energy": 30.0})
    w = sc.world(cfg)
    assert w.floor.n_stations == 0
    items = find_items(w)
    assert len(items.kind) == 40  # 200 for 40 robots, scaled to 8
    ev = sc.evaluator(cfg)
    eaten = alive_steps = 0
    present = []
    for _ in range(150):
        before = w.battery.copy()
        w.step()
        ev.step(w)
        got = items.picked > 0
        # an eater's battery drained one step, then rose by the item's energy (capped)
        drain = cfg.energy.idle_drain * w.dt
        want = np.minimum(cfg.energy.capacity, before[got] - drain + 30.0 * items.picked[got])
        np.testing.assert_allclose(w.battery[got], want, atol=1e-9)
        eaten += int(items.picked.sum())
        alive_steps += int(w.alive.sum())
        present.append(items.present.mean())
    assert eaten > 0
    row = ev.row(w)
    assert "external_on_station_fraction" not in row
    assert row["external_harvest_per_robot_min"] == pytest.approx(
        eaten / (alive_steps * w.dt / 60.0), rel=1e-12
    )
    assert row["external_items_present"] == pytest.approx(np.mean(present), rel=1e-12)
    # the next row covers only the steps after this one
    w.step()
    ev.step(w)
    minutes = w.alive.sum() * w.dt / 60.0
    expect = items.picked.sum() / minutes if minutes else 0.0
    assert ev.row(w)["external_harvest_per_robot_min"] == pytest.approx(expect, rel=1e-12)


def test_survival_food_keys_are_checked_and_stations_stay_the_default():
    """Bad food keys get one clear error naming the key; without task.source = food the
    scenario has its stations and no items (its runs unchanged)."""
    from embodied.items import find_items
    from scenarios.survival import FOOD

    sc = get_scenario("survival")
    with pytest.raises(ConfigError, match="task.source"):
        sc.config({"task.source": "pellets"})
    with pytest.raises(ConfigError, match="task.food_items"):
        sc.config({"task.source": "food", "task.food_items": 0})
    with pytest.raises(ConfigError, match="controller.inputs.*'items'"):  # blind to food
        sc.build_arena(sc.config({"task.source": "food"}))
    cfg = sc.config({**FOOD, "task.food_items": 5000})
    with pytest.raises(ConfigError, match="task.food_items.*fits on the free floor"):
        sc.build_arena(cfg)  # more food than the floor holds
    w = sc.world(sc.config({"robots.count": 8, "arena.scale_with_robots": True}))
    assert w.floor.n_stations > 0 and not w.processes
    # the fit check is made in the scaled arena: 100 robots get 400 items, no error
    w = sc.world(sc.config({**FOOD, "robots.count": 100}))
    assert len(find_items(w).kind) == 400


def test_box_pushing_delivered_boxes_reappear_at_the_far_end_and_are_counted():
    """task.respawn: a box whose centre comes within task.goal of the lamp end is put
    back, at rest, in the far part of the box area clear of robots and boxes; it is
    counted, its progress toward the light keeps what it was pushed, and the row gives
    the boxes delivered per robot per minute. Without the key nothing is added."""
    from scenarios.box_pushing import _deliveries

    sc = get_scenario("box_pushing")
    assert not sc.world(sc.config({"run.seed": 2})).processes
    cfg = sc.config({"task.respawn": True, "run.seed": 2})
    w = sc.world(cfg)
    ev = sc.evaluator(cfg)
    d = _deliveries(w)
    w.step()
    ev.step(w)
    start = w.obj_pos[0].copy()
    w.physics.flush()
    w.physics.object_bodies[0].position = (2.8, 0.3)  # pushed to the lamp end
    w.physics.object_bodies[0].velocity = (0.2, 0.0)
    w.obj_pos[0] = (2.8, 0.3)
    w.step()
    ev.step(w)
    assert d.delivered.tolist() == [1, 0, 0, 0]
    x, y = w.obj_pos[0]
    assert 0.3 * 3.0 <= x <= 0.4 * 3.0 and 0.05 < y < 0.55
    assert np.hypot(*(w.pos - (x, y)).T).min() > cfg.robot.radius + 0.075
    assert d.carried[0] == pytest.approx(2.8 - x, abs=0.03)  # it moved on for one step
    for _ in range(20):  # it stays where it reappeared (at rest), and is not delivered again
        w.step()
        ev.step(w)
    assert d.delivered.sum() == 1 and np.hypot(*(w.obj_pos[0] - (x, y))) < 0.01
    row = ev.row(w)
    progress = (w.obj_pos[:, 0] + d.carried - w.obj_start[:, 0]).mean()
    assert row["external_box_progress"] == pytest.approx(progress, rel=1e-12)
    assert row["external_box_progress"] > (2.8 - start[0]) / 4 - 0.01
    minutes = w.step_index * w.dt / 60.0
    assert row["external_delivered_per_robot_min"] == pytest.approx(1 / (w.n * minutes))
    # a resumed world continues the same: its state holds the deliveries
    state = w.state_dict()
    w2 = sc.world(cfg)
    w2.load_state_dict(state)
    for _ in range(10):
        w.step()
        w2.step()
    np.testing.assert_array_equal(w.obj_pos, w2.obj_pos)
    np.testing.assert_array_equal(_deliveries(w2).carried, d.carried)


TWO_LAMPS = {
    "task.lamps": "alternate",
    "task.boxes": 12,
    "task.respawn": True,
    "task.switch": 1.0,  # 10 steps per lamp
    "run.seed": 3,
}


def test_box_pushing_two_lamps_light_in_turn_and_the_robots_sense_it():
    """task.lamps = alternate: two lamps, one at each end; the far one is lit for the
    first task.switch seconds, then the near one, and so on; the light sensors read the
    lit one only (robots start at the near end, so its lamp reads far brighter)."""
    from scenarios.box_pushing import _lamps

    sc = get_scenario("box_pushing")
    cfg = sc.config(TWO_LAMPS)
    w = sc.world(cfg)
    lp = _lamps(w)
    assert lp is not None and len(w.processes) == 1 and lp.period == 10
    np.testing.assert_allclose(w.sensors.lights[:, :2], [[0.02, 0.3], [2.98, 0.3]])
    lit, seen = [], []
    for _ in range(40):
        lit.append(int(np.argmax(w.sensors.lights[:, 2])))
        assert sorted(w.sensors.lights[:, 2].tolist()) == [0.0, 0.5]
        w.step()
        seen.append(w.light.sum())
    assert lit == [1] * 10 + [0] * 10 + [1] * 10 + [0] * 10
    xy, _, rgb = lp.draw()["lamps"]  # the viewer shows which lamp is lit (step 40: far)
    np.testing.assert_allclose(xy, w.sensors.lights[:, :2])
    assert rgb.tolist() == [[70, 70, 70], [255, 200, 0]]
    w.run(10)
    assert lp.draw()["lamps"][2].tolist() == [[255, 200, 0], [70, 70, 70]]
    near, far = np.mean(seen[12:20]), np.mean(seen[2:10])
    assert near > 5 * far  # the near lamp, 0.1 to 0.9 m away, against the far one
    # twelve boxes over the middle of the corridor, three staggered rows, none overlapping
    assert w.obj_pos.shape == (12, 2)
    assert (w.obj_start[:, 0] >= 0.9 - 1e-9).all() and (w.obj_start[:, 0] <= 2.1 + 1e-9).all()
    d = np.hypot(*(w.obj_start[:, None, :] - w.obj_start[None, :, :]).transpose(2, 0, 1))
    assert d[~np.eye(12, dtype=bool)].min() > 0.15
    assert sorted(set(np.round(w.obj_start[:, 1], 9))) == [0.1, 0.3, 0.5]  # one on the axis
    # the default scenario keeps its one lamp and its four boxes
    w1 = sc.world(sc.config({"run.seed": 3}))
    assert w1.sensors.lights.shape == (1, 3) and w1.obj_pos.shape == (4, 2)
    assert not w1.processes


def test_box_pushing_two_lamps_count_progress_toward_the_lit_lamp_and_both_ends():
    """Progress is the distance moved toward the lamp lit at the time; a box at the lit
    end is delivered, one at the dark end counts as wrong, and both reappear at rest in
    the middle (0.3 to 0.7 of the length); the row gives the net deliveries and the
    wrong ones per robot per minute, and the speed toward the lit lamp."""
    from scenarios.box_pushing import _lamps

    sc = get_scenario("box_pushing")
    cfg = sc.config({**TWO_LAMPS, "task.switch": 1000.0, "controller.init": "zero"})
    w = sc.world(cfg)
    ev = sc.evaluator(cfg)
    lp = _lamps(w)

    def move(j: int, x: float) -> None:
        w.physics.flush()
        w.physics.object_bodies[j].position = (x, float(w.obj_pos[j, 1]))
        w.obj_pos[j, 0] = x

    w.step()
    ev.step(w)
    x0 = w.obj_pos[3, 0]
    move(3, x0 + 0.2)  # pushed 0.2 m toward the far, lit lamp
    move(4, w.obj_pos[4, 0] - 0.1)  # and one 0.1 m away from it
    w.step()
    assert lp.toward[3] == pytest.approx(0.2, abs=1e-6)
    assert lp.toward[4] == pytest.approx(-0.1, abs=1e-6)
    move(0, 2.85)  # at the lit end: delivered
    move(1, 0.2)  # at the dark end: wrong
    w.step()
    assert lp.delivered.tolist() == [1] + [0] * 11 and lp.wrong.tolist() == [0, 1] + [0] * 10
    for j in (0, 1):
        assert 0.9 - 1e-9 <= w.obj_pos[j, 0] <= 2.1 + 1e-9
        assert np.hypot(*(w.pos - w.obj_pos[j]).T).min() > cfg.robot.radius + 0.075
    # the reappearance is not counted as motion
    assert abs(lp.toward[0] - (2.85 - w.obj_start[0, 0])) < 0.01
    assert abs(lp.toward[1] + (w.obj_start[1, 0] - 0.2)) < 0.01
    row = ev.row(w)
    assert row["external_box_progress"] == pytest.approx(lp.toward.sum() / 12, rel=1e-12)
    minutes = w.step_index * w.dt / 60.0
    assert row["external_delivered_per_robot_min"] == pytest.approx(0.0)  # 1 right - 1 wrong
    assert row["external_wrong_per_robot_min"] == pytest.approx(1 / (w.n * minutes))
    assert row["external_box_speed"] == pytest.approx(
        lp.toward.sum() / (12 * minutes * 60.0), rel=1e-9
    )
    assert row["external_pushed_per_robot_min"] == pytest.approx(
        lp.toward.sum() / (w.n * minutes), rel=1e-9
    )
    # after the switch, the same motion counts the other way
    lp._light(0)
    move(5, w.obj_pos[5, 0] - 0.1)
    before = lp.toward[5]
    w.step()
    assert lp.toward[5] - before == pytest.approx(0.1, abs=1e-6)


def test_box_pushing_two_lamps_refuse_what_does_not_fit():
    sc = get_scenario("box_pushing")
    with pytest.raises(ConfigError, match="task.lamps"):
        sc.config({"task.lamps": "both"})
    with pytest.raises(ConfigError, match="task.switch"):
        sc.config({"task.switch": 0.0})
    with pytest.raises(ConfigError, match=r"task.boxes = 40: at most 24"):
        sc.build_arena(sc.config({**TWO_LAMPS, "task.boxes": 40}))
    with pytest.raises(ConfigError, match=r"task.boxes = 12: at most 9"):
        sc.build_arena(sc.config({"task.boxes": 12}))  # one lamp: two rows of boxes
    with pytest.raises(ConfigError, match="task.goal = 1.0: under 0.9 m"):
        sc.build_arena(sc.config({**TWO_LAMPS, "task.goal": 1.0}))


RESUME_CHILD = """
import json, os, signal, sys
from pathlib import Path
from embodied.runner import RunOptions, run_scenario
from embodied.scenario import get_scenario

spec = json.loads(sys.argv[1])
sc = get_scenario(spec.get("scenario", "box_pushing"))
cfg = sc.config({**spec["config"], "run.steps": spec["steps"]})

class Stop:
    def on_start(self, world):
        pass
    def on_step(self, world):
        if world.step_index == spec["stop"]:
            os.kill(os.getpid(), signal.SIGTERM)
    def on_end(self, world):
        pass

opts = RunOptions(out=Path(spec["out"]), no_rrd=True, quiet=True, observers=[Stop()],
                  resume=spec["resume"])
sys.exit(run_scenario(sc, cfg, opts).exit_code)
"""


def _resume_child(out: Path, stop: int, resume: bool, config: dict, scenario: str) -> int:
    import subprocess
    import sys

    spec = {"out": str(out), "steps": 500, "config": config, "stop": stop, "resume": resume}
    spec["scenario"] = scenario
    r = subprocess.run(
        [sys.executable, "-c", RESUME_CHILD, json.dumps(spec)],
        capture_output=True,
        text=True,
        timeout=600,
        check=False,
        cwd=ROOT,
    )
    return r.returncode


def test_survival_stations_that_run_empty_resume_byte_identical(tmp_path):
    """Stations with a reserve: stopped by SIGTERM and resumed, the run writes what the run
    left alone writes (each station's reserve and dark time are in the checkpoint), and
    the row reports the fraction of stations lit, which falls below 1."""
    config = {
        "task.station_reserve": 60.0,
        "task.station_regrow": 3.0,
        "exchange.medea.lifetime": 100,
        "record.every": 50,
        "record.checkpoint_every": 100,
        "run.resync_every": 150,
    }
    assert _resume_child(tmp_path / "whole", -1, False, config, "survival") == 0
    assert _resume_child(tmp_path / "cut", 260, False, config, "survival") == 143
    assert _resume_child(tmp_path / "cut", -1, True, config, "survival") == 0
    for name in ("metrics.csv", "genomes.npy"):
        assert (tmp_path / "cut" / name).read_bytes() == (tmp_path / "whole" / name).read_bytes()
    rows = list(csv.DictReader((tmp_path / "whole" / "metrics.csv").open()))
    lit = [float(r["external_stations_lit"]) for r in rows]
    assert min(lit) < 1.0 and max(lit) <= 1.0


def test_survival_without_a_reserve_has_unlimited_stations_and_no_lit_column():
    sc = get_scenario("survival")
    cfg = sc.config({"robots.count": 8, "arena.scale_with_robots": True})
    w = sc.world(cfg)
    assert np.isinf(w.station_reserve).all() and not w.floor.stations_limited
    ev = sc.evaluator(cfg)
    w.step()
    ev.step(w)
    assert "external_stations_lit" not in ev.row(w)
    with pytest.raises(ConfigError, match="task.station_reserve"):
        sc.config({"task.station_reserve": -1.0})


def test_box_pushing_two_lamps_run_stopped_and_resumed_is_byte_identical(tmp_path):
    """A run with two lamps and reappearing boxes, stopped by SIGTERM between sync points
    and resumed, writes the same metrics and genomes as the run left alone (the lamp lit
    and the process's counts are in its checkpoint)."""
    config = {
        **TWO_LAMPS,
        "task.switch": 3.0,
        "task.goal": 0.8,  # boxes 0.1 m from the delivery lines: some are delivered
        "record.every": 50,
        "record.checkpoint_every": 100,
        "run.resync_every": 150,
    }

    def child(out: Path, stop: int, resume: bool) -> int:
        return _resume_child(out, stop, resume, config, "box_pushing")

    assert child(tmp_path / "whole", -1, False) == 0
    assert child(tmp_path / "cut", 260, False) == 143
    assert child(tmp_path / "cut", -1, True) == 0
    for name in ("metrics.csv", "genomes.npy"):
        assert (tmp_path / "cut" / name).read_bytes() == (tmp_path / "whole" / name).read_bytes()
    rows = list(csv.DictReader((tmp_path / "whole" / "metrics.csv").open()))
    assert "external_wrong_per_robot_min" in rows[0]

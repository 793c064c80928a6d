"""World: determinism, placement, phase hooks and the shipped checker."""

from __future__ import annotations

import os
import subprocess
import sys

import numpy as np
import pytest

from embodied import Arena, Box, ConfigError, World, build_config
from embodied.check import CheckError, check_invariants, check_world, state_hash
from tests.conftest import arena_for, make_world


def test_same_seed_is_bit_identical_and_different_seeds_differ():
    def run(seed):
        w = make_world(30, **{"run.seed": seed, "exchange.rate": 0.5})
        for _ in range(300):
            w.step()
        return state_hash(w), w.total_accepted

    h1, acc = run(5)
    h2, _ = run(5)
    h3, _ = run(6)
    assert h1 == h2
    assert h1 != h3
    assert acc > 0  # the run exercised gene exchange


def test_check_world_passes_and_detects_divergence():
    check_world(lambda: make_world(15, **{"run.seed": 2}), steps=60)
    seeds = iter([1, 2])
    with pytest.raises(CheckError, match="differ"):
        check_world(lambda: make_world(5, **{"run.seed": next(seeds)}), steps=5)


def test_check_world_takes_a_world_as_the_readme_shows():
    # issue 19: `embodied.check.check_world(world)` raised "'World' object is not callable"
    from embodied.scenario import get_scenario

    sc = get_scenario("phototaxis")
    world = sc.world(sc.config({"robots.count": 8, "run.seed": 3}))
    world.run(20)
    before = state_hash(world)
    check_world(world, steps=30)
    assert state_hash(world) == before  # the world passed in is not stepped
    world.battery[1] = -1.0
    with pytest.raises(CheckError, match="battery"):
        check_world(world, steps=1)
    with pytest.raises(TypeError, match="World or a function"):
        check_world(42)


def test_check_invariants_catches_bad_state():
    w = make_world(5)
    w.battery[2] = -1.0
    with pytest.raises(CheckError, match="battery"):
        check_invariants(w)
    w = make_world(5)
    w.genome[1, 0] = 99.0
    with pytest.raises(CheckError, match="gene"):
        check_invariants(w)


def test_too_many_robots_is_a_config_error_before_anything_is_built():
    cfg = build_config({"robots.count": 400})
    with pytest.raises(ConfigError, match=r"robots.count = 400: at most about"):
        World(cfg, Arena.rectangle(0.5, 0.5))


def test_placement_avoids_obstacles_and_walls():
    arena = Arena.rectangle(1, 1, obstacles=(Box((0.5, 0.5), (0.4, 0.4)),))
    w = World(build_config({"robots.count": 40}), arena)
    inside_box = (np.abs(w.pos - 0.5) < 0.2 + 0.0275).all(axis=1)
    assert not inside_box.any()
    check_invariants(w)


def test_several_start_regions_share_the_robots_out_in_order():
    """Arena.start as a tuple of rects: robots 0-2 start in the first, 3-4 in the second
    (5 robots, the first region takes the odd one); a lattice is refused there."""
    from embodied import Rect

    left, right = Rect(0.0, 0.0, 0.4, 1.0), Rect(0.6, 0.0, 1.0, 1.0)
    arena = Arena.rectangle(1, 1, start=(left, right))
    w = World(build_config({"robots.count": 5}), arena)
    assert left.contains(w.pos[:3]).all() and right.contains(w.pos[3:]).all()
    check_invariants(w)
    assert arena.scaled(2.0).start_regions == (left.scaled(2.0), right.scaled(2.0))
    with pytest.raises(ConfigError, match=r"robots.placement = 'grid': random in an arena"):
        World(build_config({"robots.count": 5, "robots.placement": "grid"}), arena)


def test_grid_placement():
    w = make_world(50, **{"robots.placement": "grid"})
    check_invariants(w)


def test_observers_are_called_after_each_step_and_can_detach():
    w = make_world(5)
    seen = []

    class Obs:
        def on_start(self, world):
            seen.append("start")

        def on_step(self, world):
            seen.append(world.step_index)

        def on_end(self, world):
            seen.append("end")

    o = Obs()
    w.attach(o)
    w.run(3)
    w.detach(o)
    w.step()
    assert seen == ["start", 1, 2, 3, "end"]


def test_numerical_guard_reports_robot_and_step():
    from embodied import NumericalError

    w = make_world(5)
    w.step()
    w.battery[3] = np.nan
    with pytest.raises(NumericalError, match="battery of robot 3 at step 2"):
        w.step()
    w = make_world(5)
    w.step()
    w.genome[1, 0] = np.nan  # e.g. a corrupted genome: propagates through the controller
    with pytest.raises(NumericalError, match="robot 1 at step 2"):
        w.step()


def test_numerical_guard_reports_the_first_robot_and_field_in_robot_order():
    from embodied.kernels import first_nonfinite as _first_nonfinite

    w = make_world(6)
    w.step()
    arrays = (w.pos, w.heading, w.commands, w.battery, w.performance, w.genome)
    assert _first_nonfinite(*[a.copy() for a in arrays]) == (-1, -1)
    pos, heading, commands, battery, performance, genome = (a.copy() for a in arrays)
    genome[4, -1] = np.inf
    heading[5] = np.nan
    assert _first_nonfinite(pos, heading, commands, battery, performance, genome) == (5, 4)
    performance[2] = -np.inf
    assert _first_nonfinite(pos, heading, commands, battery, performance, genome) == (4, 2)
    pos[2, 1] = np.nan
    assert _first_nonfinite(pos, heading, commands, battery, performance, genome) == (0, 2)


def test_state_dict_round_trip_continues_identically():
    a = make_world(20, **{"run.seed": 9})
    for _ in range(50):
        a.step()
    state = a.state_dict()
    b = make_world(20, **{"run.seed": 9})
    b.load_state_dict(state)
    a2 = make_world(20, **{"run.seed": 9})
    a2.load_state_dict(state)
    for _ in range(50):
        b.step()
        a2.step()
    assert state_hash(b) == state_hash(a2)


def test_arena_scales_keep_density():
    from embodied.scenario import scale_for

    cfg = build_config({"robots.count": 400})
    s = scale_for(cfg, 100)
    assert s == pytest.approx(2.0)
    big = arena_for(100).scaled(s)
    assert big.area == pytest.approx(4 * arena_for(100).area)


def test_unknown_input_group_is_a_config_error():
    cfg = build_config({"robots.count": 3, "controller.inputs": ["ir", "sonar"]})
    with pytest.raises(ConfigError, match="controller.inputs.*groups from ir, light"):
        World(cfg, Arena.rectangle(1, 1))


def test_scenario_input_groups_feed_the_controller():
    from embodied.world import InputGroup

    cfg = build_config({"robots.count": 3, "controller.inputs": ["ir", "twice_light"]})
    group = InputGroup(2, lambda p: 0.5 * p.light, ("a", "b"))
    w = World(cfg, Arena.rectangle(1, 1), input_groups={"twice_light": group})
    w.step()
    assert w.input_names[-2:] == ("a", "b")
    np.testing.assert_allclose(w.inputs[:, -2:], 0.5 * w.light)


def test_restored_world_with_stations_continues_as_the_one_it_was_saved_from():
    # survival has charging stations: the state must carry the unused station draws (and
    # noise rows) of the current block, here 37 steps into a block of 64. As the runner
    # does at checkpoints, the saving world continues from its own restored state too
    # (a pymunk space restored from a pickle differs in the last bits once contacts
    # exist; see embodied/runner.py)
    from embodied.scenario import get_scenario

    sc = get_scenario("survival")
    cfg = sc.config({"run.steps": 100, "robots.count": 12, "arena.scale_with_robots": False})
    saved = sc.world(cfg)
    assert saved.floor.n_stations > 0 and cfg.energy.enabled
    for _ in range(37):
        saved.step()
    state = saved.state_dict()
    block, row = saved._station_draws.state()
    assert row == 37
    saved.load_state_dict(state)
    fresh = sc.world(cfg)
    fresh.load_state_dict(state)
    np.testing.assert_array_equal(fresh._station_draws.state()[0], block)
    assert fresh._station_draws.state()[1] == row
    for _ in range(63):
        saved.step()
        fresh.step()
    assert state_hash(fresh) == state_hash(saved)


def test_step_grows_full_neighbour_lists_and_stays_identical():
    """The step's compiled settle phase reports a neighbour list that did not fit; the
    scene then grows it, and the run is the one with room from the start."""
    roomy = make_world(40, arena_for(40, cover=0.3))
    tight = make_world(40, arena_for(40, cover=0.3))
    sc = tight.scene
    used = int(sc.nbr_start[-1])
    sc.nbr = sc.nbr[:used].copy()  # exactly the lists of now: the first new pair overflows
    sc.nbr_pairs = np.zeros((used // 2 + 1, 2), dtype=np.int64)
    sc._pack()
    for _ in range(30):
        roomy.step()
        tight.step()
    assert tight.scene.nbr.size > used
    assert state_hash(tight) == state_hash(roomy)


_HASH_SCRIPT = """
from embodied.check import state_hash
from embodied.scenario import get_scenario
sc = get_scenario("phototaxis")
w = sc.world(sc.config({"robots.count": 8, "run.seed": 3, "exchange.transfer": "genome"}))
for _ in range(30):
    w.step()
print(state_hash(w), w.total_accepted)
"""


def test_kernels_run_as_python_give_the_same_run():
    """Under NUMBA_DISABLE_JIT (for debugging a kernel) the step runs every kernel as
    plain Python, bundles as namespaces and draws from numpy's generators: the same run."""
    out = []
    for disable in ("0", "1"):
        env = dict(os.environ, NUMBA_DISABLE_JIT=disable)
        r = subprocess.run(
            [sys.executable, "-c", _HASH_SCRIPT], env=env, capture_output=True, text=True
        )
        assert r.returncode == 0, r.stderr
        out.append(r.stdout.split())
    assert out[0] == out[1]
    assert int(out[0][1]) > 0

"""mEDEA's rules as roborobo3's TemplateMedea / TemplateEE define them, one test per rule."""

from __future__ import annotations

import numpy as np
import pytest

from embodied import Arena, World, build_config

BASE = {
    "motors.noise_sd": 0.0,
    "energy.enabled": False,
    "controller.kind": "perceptron",
    "controller.weight_bound": 1.0,
    "exchange.protocol": "medea",
    "record.receptions": "all",
}


def _world(pos, genomes=None, **over):
    pos = np.asarray(pos, dtype=float)
    n = len(pos)
    cfg = build_config({"robots.count": n, **BASE, **over})
    return World(cfg, Arena.rectangle(4.0, 4.0), pos=pos, heading=np.zeros(n), genomes=genomes)


def _exchange(w, steps=1):
    """Run only the exchange phase; returns per step (sent, senders heard)."""
    out = []
    for _ in range(steps):
        w.receptions.clear()
        np.logical_and(w.enabled, w.active, out=w.alive)
        w.protocol.step(w)
        w.step_index += 1
        ints, _ = w.receptions.rows()
        out.append((w.sent.copy(), set(ints[:, 1].tolist())))
    return out


def _cluster(n, centre=(2.0, 2.0), r=0.06):
    a = 2 * np.pi * np.arange(n) / n
    return np.column_stack([centre[0] + r * np.cos(a), centre[1] + r * np.sin(a)])


def test_defaults_are_the_reference():
    m = build_config({}).exchange.medea
    assert (m.clock, m.lifetime, m.selection) == ("global", 400, "random")
    assert (m.sigma_init, m.sigma_mutation_prob, m.bounds) == (0.1, 0.0, "reflect")
    assert not m.death_clears_store and m.revive_battery


def test_one_global_clock_and_no_sending_on_the_boundary_step():
    w = _world(_cluster(3), **{"exchange.medea.lifetime": 10})
    log = _exchange(w, 25)
    for t, (sent, _) in enumerate(log):
        assert sent.sum() == (0 if t in (9, 19) else 3), t
    # every robot was born at the same boundaries, whatever happened before
    assert w.protocol.birth.tolist() == [19, 19, 19]


def test_store_is_emptied_at_the_boundary():
    w = _world(_cluster(4), **{"exchange.medea.lifetime": 10})
    _exchange(w, 9)
    assert w.protocol.st_count.tolist() == [3, 3, 3, 3]
    _exchange(w, 1)
    assert w.protocol.st_count.tolist() == [0, 0, 0, 0]
    _exchange(w, 1)  # the new generation's genomes are new (sender, birth) pairs
    assert w.protocol.st_count.tolist() == [3, 3, 3, 3]


def test_sigma_is_fixed_and_is_the_gene_sd_relative_to_the_half_range():
    n = 12
    w = _world(_cluster(n, r=0.05), **{"exchange.medea.lifetime": 5})
    g = w.genome.shape[1]
    w.set_genomes(np.zeros((n, g)))
    _exchange(w, 5)
    # each robot adopted a zero genome plus N(0, 0.1 * half-range), half-range 1
    sd = w.genome.std()
    assert sd == pytest.approx(0.1, rel=0.1), sd
    _exchange(w, 200)
    np.testing.assert_array_equal(w.protocol.robot_sigma, 0.1)
    np.testing.assert_array_equal(w.protocol.st_sigma[w.protocol.st_count > 0, 0], 0.1)


def test_self_adaptive_sigma_is_an_option():
    w = _world(
        np.column_stack([1 + 0.08 * np.arange(10), np.ones(10)]),
        **{"exchange.medea.lifetime": 3, "exchange.medea.sigma_mutation_prob": 1.0},
    )
    _exchange(w, 60)
    s = w.protocol.robot_sigma
    assert np.all(s >= 0.001) and np.all(s <= 0.5)
    assert len(set(np.round(s, 12))) > 1


def test_empty_store_inactive_mute_listening_until_the_next_boundary():
    # robot 2 is alone; 0 and 1 hear each other
    w = _world([[1.0, 1.0], [1.1, 1.0], [3.0, 3.0]], **{"exchange.medea.lifetime": 10})
    _exchange(w, 10)
    assert w.active.tolist() == [True, True, False]
    g2 = w.genome[2].copy()
    w.pos[2] = [1.05, 1.08]  # now it is in range of both
    w.scene.update(w.pos, w.obj_pos, w.obj_angle)
    log = _exchange(w, 9)
    for sent, heard in log:
        assert sent[2] == 0 and 2 not in heard  # mute
    assert w.protocol.st_count[2] == 2  # but it listened
    assert not w.active[2]  # and stays inactive until the boundary
    np.testing.assert_array_equal(w.genome[2], g2)
    _exchange(w, 1)  # step 19 ends the generation
    assert w.active[2] and w.protocol.birth[2] == 19
    sent, heard = _exchange(w, 1)[0]
    assert sent[2] == 1 and 2 in heard


def test_battery_death_keeps_store_listens_and_revives_at_the_boundary():
    cfg = {
        "energy.enabled": True,
        "energy.idle_drain": 0.0,
        "energy.motor_drain": 0.0,
        "energy.initial": 0.7,
        "exchange.medea.lifetime": 10,
    }
    w = _world(_cluster(3), **cfg)
    _exchange(w, 3)
    assert w.protocol.st_count[0] == 2
    w.battery[0] = 0.0
    w.enabled[0] = False
    w.protocol.st_count[0] = 1  # forget one genome, to see it stored again
    _exchange(w, 1)
    assert not w.active[0] and w.protocol.dead[0]
    assert w.protocol.st_count[0] == 1  # a death keeps the store ...
    log = _exchange(w, 1)
    assert w.protocol.st_count[0] == 2  # ... and the robot keeps listening
    assert log[0][0][0] == 0  # mute
    # charged meanwhile (it stands on a station, say): still dead until the boundary
    w.battery[0] = 100.0
    w.enabled[0] = True
    _exchange(w, 4)  # steps 5..8
    assert w.step_index == 9 and not w.active[0]
    _exchange(w, 1)  # step 9 is the boundary
    assert w.active[0] and not w.protocol.dead[0]
    assert w.battery[0] == pytest.approx(0.7 * 100.0)  # restarts at energy.initial
    assert w.protocol.birth[0] == 9


def test_dead_robot_with_an_empty_store_stays_dead_and_listening():
    cfg = {"energy.enabled": True, "exchange.medea.lifetime": 10}
    w = _world([[1.0, 1.0], [3.0, 3.0]], **cfg)
    w.battery[1] = 0.0
    w.enabled[1] = False
    _exchange(w, 10)
    assert not w.active[1] and w.protocol.dead[1] and w.protocol.st_count[1] == 0
    w.pos[1] = [1.1, 1.0]
    w.scene.update(w.pos, w.obj_pos, w.obj_angle)
    _exchange(w, 10)  # 0 is inactive too (nobody heard it): nobody sends, nothing stored
    assert not w.active.any()


def test_death_clears_store_is_an_option():
    cfg = {"energy.enabled": True, "exchange.medea.death_clears_store": True}
    w = _world(_cluster(3), **cfg)
    _exchange(w, 3)
    w.battery[0] = 0.0
    w.enabled[0] = False
    _exchange(w, 1)
    assert w.protocol.st_count[0] == 0


def test_robot_clock_option_revives_as_soon_as_a_genome_is_stored():
    cfg = {"exchange.medea.clock": "robot", "exchange.medea.lifetime": 5}
    w = _world([[1.0, 1.0], [3.0, 3.0]], **cfg)
    _exchange(w, 5)
    assert w.active.tolist() == [False, False]
    w.pos[1] = [1.1, 1.0]
    w.scene.update(w.pos, w.obj_pos, w.obj_angle)
    w.active[1] = True
    _exchange(w, 1)
    assert w.active[0]


def test_random_pick_adopts_each_of_k_stored_genomes_with_frequency_one_over_k():
    k = 4
    pos = np.vstack([[2.0, 2.0], _cluster(k, r=0.1)])
    w = _world(pos, **{"exchange.medea.lifetime": 1000, "exchange.medea.sigma_init": 0.0})
    g0 = w.genome.copy()
    _exchange(w, 1)
    p = w.protocol
    assert p.st_count[0] == k
    saved = p.state_dict()
    draws = 4000
    counts = np.zeros(k + 1, dtype=int)
    for _ in range(draws):
        p.load_state_dict(saved)
        p._adopt(w, np.array([0]))
        src = [j for j in range(k + 1) if np.array_equal(w.genome[0], g0[j])]
        assert len(src) == 1
        counts[src[0]] += 1
    freq = counts[1:] / draws
    # binomial sd sqrt(0.25 * 0.75 / 4000) = 0.0068; 4.4 sd either side
    assert counts[0] == 0
    np.testing.assert_allclose(freq, 1 / k, atol=0.03)


def test_checkpoint_state_carries_the_death_flags():
    w = _world(_cluster(3), **{"energy.enabled": True})
    w.battery[1] = 0.0
    w.enabled[1] = False
    _exchange(w, 2)
    state = w.protocol.state_dict()
    assert state["dead"].tolist() == [False, True, False]
    w2 = _world(_cluster(3), **{"energy.enabled": True})
    w2.protocol.load_state_dict(state)
    np.testing.assert_array_equal(w2.protocol.dead, w.protocol.dead)
    np.testing.assert_array_equal(w2.protocol.st_genome, w.protocol.st_genome)


def test_state_from_before_the_death_flag_loads_with_nobody_dead():
    w = _world(_cluster(3), **{"energy.enabled": True})
    state = w.protocol.state_dict()
    del state["dead"]
    w.protocol.dead[:] = True
    w.protocol.load_state_dict(state)
    assert not w.protocol.dead.any()

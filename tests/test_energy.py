"""Energy accounting: drains, powered floor, charging stations and their capacity."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np

from embodied import Arena, ChargingStation, PoweredFloor, Rect, World, build_config
from embodied.arena import Circle, Patch, Polygon
from embodied.check import check_invariants
from embodied.floor import Floor

BASE = {
    "controller.kind": "constant",
    "motors.noise_sd": 0.0,
    "exchange.protocol": "none",
    "energy.capacity": 10.0,
}


def _world(n, arena, pos, genomes=None, **over):
    cfg = build_config({"robots.count": n, **BASE, **over})
    g = np.zeros((n, 2)) if genomes is None else genomes
    return World(cfg, arena, genomes=g, pos=np.asarray(pos, float), heading=np.zeros(n))


def test_drain_idle_and_motor_effort():
    arena = Arena.rectangle(2, 2)
    w = _world(
        2,
        arena,
        [[0.5, 0.5], [1.5, 1.5]],
        genomes=np.array([[0, 0], [1, -1.0]]),
        **{"energy.idle_drain": 0.1, "energy.motor_drain": 0.4},
    )
    w.step()
    np.testing.assert_allclose(w.battery, [10 - 0.01, 10 - 0.01 - 0.04])


def test_charging_only_inside_zones_and_never_above_capacity():
    arena = Arena.rectangle(2, 1, zones=(PoweredFloor(Rect(0, 0, 1, 1)),))
    w = _world(
        2,
        arena,
        [[0.5, 0.5], [1.5, 0.5]],
        **{"energy.initial": 0.5, "energy.idle_drain": 0.0, "energy.powered_rate": 1.0},
    )
    for _ in range(10):
        w.step()
    np.testing.assert_allclose(w.battery, [6.0, 5.0])
    for _ in range(200):
        w.step()
    np.testing.assert_allclose(w.battery, [10.0, 5.0])


def test_station_never_charges_more_than_its_capacity():
    station = ChargingStation((0.5, 0.5), 0.2, rate=1.0, capacity=2)
    arena = Arena.rectangle(2, 1, zones=(station,))
    pos = [[0.4, 0.5], [0.5, 0.4], [0.6, 0.5], [0.5, 0.6], [1.5, 0.5]]
    w = _world(5, arena, pos, **{"energy.initial": 0.2, "energy.idle_drain": 0.0})
    before = w.battery.copy()
    served = []
    for _ in range(30):
        w.step()
        check_invariants(w)
        assert w.station_load[0] <= 2
        served.append(np.flatnonzero(w.charging_slot == 0))
    gained = w.battery - before
    assert np.count_nonzero(gained > 0) == 2  # the first two keep their slots
    assert gained[4] == 0.0
    assert all(len(s) == 2 for s in served)


def test_empty_battery_disables_until_recharged():
    arena = Arena.rectangle(2, 1, zones=(PoweredFloor(Rect(0, 0, 0.3, 1)),))
    w = _world(
        1,
        arena,
        [[0.2, 0.5]],
        genomes=np.array([[0.0, 0.0]]),
        **{
            "energy.initial": 0.001,
            "energy.idle_drain": 1.0,
            "energy.powered_rate": 0.5,
            "energy.revive_level": 0.1,
        },
    )
    w.step()
    assert not w.enabled[0] and w.battery[0] == 0.0
    steps = 0
    while not w.enabled[0]:
        w.step()
        steps += 1
        assert w.commands[0].tolist() == [0.0, 0.0]
        assert w.battery[0] >= 0
    # +0.05 per step, disabled robots do not drain: 1.0 = revive level after 20 steps
    assert steps == 20
    assert w.battery[0] >= 1.0


def test_disabled_robot_does_not_move_or_send():
    arena = Arena.rectangle(1, 1)
    cfg = build_config(
        {"robots.count": 4, "energy.initial": 0.0, "exchange.rate": 1.0, "performance.initial": 1.0}
    )
    w = World(cfg, arena)
    start = w.pos.copy()
    for _ in range(20):
        w.step()
    assert not w.enabled.any()
    np.testing.assert_allclose(w.pos, start, atol=1e-6)
    assert w.total_sent == 0


def test_floor_under_matches_the_zones_own_tests_in_zone_order():
    zones = [
        PoweredFloor(Rect(-1.0, -1.0, 0.5, 1.0), 0.6),
        Patch(Circle(0.2, 0.1, 0.4), 0.9),
        ChargingStation((0.3, -0.2), 0.3, capacity=2),
        Patch(Polygon(((-0.8, -0.8), (0.9, -0.5), (0.1, 0.9))), 0.4),
        PoweredFloor(Circle(-0.5, 0.5, 0.25), 0.7),
        ChargingStation((-0.4, -0.4), 0.2),
    ]
    floor = Floor(SimpleNamespace(zones=zones, floor_grey=1.0))
    rng = np.random.default_rng(3)
    # points on a grid through zone edges too, and random ones
    g = np.linspace(-1.0, 1.0, 41)
    xy = np.concatenate(
        [np.stack(np.meshgrid(g, g), -1).reshape(-1, 2), rng.uniform(-1, 1, (500, 2))]
    )
    grey, powered, station = np.zeros(len(xy)), np.zeros(len(xy), bool), np.zeros(len(xy), int)
    floor.under(xy, grey, powered, station)
    want_grey, want_powered, want_station = (
        np.ones(len(xy)),
        np.zeros(len(xy), bool),
        np.full(len(xy), -1),
    )
    n_station = 0
    for z in zones:
        inside = z.shape.contains(xy)
        want_grey[inside] = z.grey
        if isinstance(z, PoweredFloor):
            want_powered |= inside
        if isinstance(z, ChargingStation):
            want_station[inside] = n_station
            n_station += 1
    np.testing.assert_array_equal(grey, want_grey)
    np.testing.assert_array_equal(powered, want_powered)
    np.testing.assert_array_equal(station, want_station)


def test_station_with_a_reserve_runs_empty_goes_dark_and_is_full_again():
    """A station gives only the charge it holds; once empty it gives nothing for its
    regrow time, then is full again."""
    station = ChargingStation((0.5, 0.5), 0.2, rate=1.0, capacity=2, reserve=0.5, regrow=0.3)
    arena = Arena.rectangle(2, 1, zones=(station,))
    w = _world(
        2, arena, [[0.4, 0.5], [0.6, 0.5]], **{"energy.initial": 0.2, "energy.idle_drain": 0.0}
    )
    before = w.battery.copy()
    for _ in range(3):  # 0.1 each per step: 0.6 wanted, 0.5 held
        w.step()
        check_invariants(w)
    np.testing.assert_allclose((w.battery - before).sum(), 0.5)
    assert w.station_reserve[0] == 0.0 and w.station_dark[0] > 0.0
    held = w.battery.copy()
    w.step()
    w.step()
    np.testing.assert_array_equal(w.battery, held)  # dark: nothing given
    assert w.station_reserve[0] == 0.0
    for _ in range(3):
        w.step()
        if w.station_reserve[0] > 0:
            break
    np.testing.assert_allclose(w.station_reserve[0], 0.5)
    assert w.station_dark[0] == 0.0
    w.step()
    np.testing.assert_allclose(w.battery - held, [0.1, 0.1])


def test_a_station_loses_only_what_the_battery_takes_up():
    """A full battery on a station takes only its drain: the reserve falls by that, not by
    the station's rate."""
    station = ChargingStation((0.5, 0.5), 0.2, rate=1.0, capacity=1, reserve=5.0, regrow=1.0)
    arena = Arena.rectangle(2, 1, zones=(station,))
    w = _world(1, arena, [[0.5, 0.5]], **{"energy.initial": 1.0, "energy.idle_drain": 0.2})
    for _ in range(10):
        w.step()
    np.testing.assert_allclose(w.battery, [10.0])
    np.testing.assert_allclose(w.station_reserve, [5.0 - 10 * 0.02])


def test_an_unlimited_station_keeps_an_infinite_reserve():
    station = ChargingStation((0.5, 0.5), 0.2, rate=1.0)
    w = _world(1, Arena.rectangle(2, 1, zones=(station,)), [[0.5, 0.5]], **{"energy.initial": 0.5})
    for _ in range(5):
        w.step()
    assert w.station_reserve[0] == np.inf and w.station_dark[0] == 0.0
    assert not w.floor.stations_limited


def test_station_reserve_and_regrow_are_checked():
    import pytest

    from embodied.config import ConfigError

    for bad in ({"reserve": 0.0}, {"reserve": -1.0}, {"regrow": -1.0}, {"regrow": np.inf}):
        arena = Arena.rectangle(2, 1, zones=(ChargingStation((0.5, 0.5), 0.2, **bad),))
        with pytest.raises(ConfigError, match="arena.zones"):
            arena.validate()


def test_a_dark_station_is_not_seen_by_the_station_sensor():
    """The station sensor points at the nearest station holding charge."""
    dark = ChargingStation((0.5, 0.5), 0.1, rate=1.0, reserve=0.01, regrow=10.0)
    lit = ChargingStation((1.2, 0.5), 0.1, rate=1.0)
    arena = Arena.rectangle(2, 1, zones=(dark, lit))
    over = {"energy.initial": 0.5, "controller.inputs": ["station"], "sensors.station.range": 1.0}
    w = _world(
        1,
        arena,
        [[0.5, 0.5]],
        **{**over, "controller.kind": "perceptron"},
        genomes=np.zeros((1, 12)),
    )
    a, _ = w._station_span
    w.step()
    assert w.station_reserve[0] == 0.0
    w.step()  # sensed before this step's energy phase: the station went dark last step
    near, left, ahead = w.inputs[0, a : a + 3]
    np.testing.assert_allclose(near, 1.0 - 0.7, atol=1e-3)
    np.testing.assert_allclose([left, ahead], [0.0, 1.0], atol=1e-2)

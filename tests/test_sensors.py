"""Sensor models: response curves, lookup tables (real Khepera data), light, ground, noise."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

import embodied
from embodied import (
    Arena,
    Box,
    ChargingStation,
    ConfigError,
    Light,
    Patch,
    PoweredFloor,
    Rect,
    World,
    build_config,
)
from embodied.sensors import STATION_COLUMNS, load_table, ray_model_response, station_sensor

QUIET = {
    "sensors.ir.noise_sd": 0.0,
    "sensors.ir.gain_sd": 0.0,
    "sensors.ir.offset_sd": 0.0,
    "sensors.light.noise_sd": 0.0,
    "sensors.light.gain_sd": 0.0,
    "motors.noise_sd": 0.0,
    "energy.enabled": False,
    "exchange.protocol": "none",
}
R = 0.0275


def _one_robot(arena, x, y, heading, **over):
    cfg = build_config({"robots.count": 1, **QUIET, **over})
    w = World(cfg, arena, pos=np.array([[x, y]]), heading=np.array([heading]))
    w._sense()
    return w


def _front_reading(gap, **over):
    # wall surface at x = 0.5, robot facing it; sensors 2 and 3 are the front pair
    w = _one_robot(Arena.rectangle(0.5, 1.0), 0.5 - R - gap, 0.5, 0.0, **over)
    return w.ir[0, 2:4].mean(), w.ir[0]


@pytest.mark.parametrize("model", ["ray", "enki"])
def test_ir_monotone_in_distance_and_zero_beyond_range(model):
    rng_ = 0.04 if model == "ray" else 0.1
    gaps = np.linspace(0.001, rng_ * 1.5, 40)
    vals = np.array(
        [
            _front_reading(g, **{"sensors.ir.model": model, "sensors.ir.range": rng_})[0]
            for g in gaps
        ]
    )
    assert np.all(np.diff(vals) <= 1e-12)
    assert vals[0] > 0.5
    assert np.all(vals[gaps > rng_] == 0.0)


def test_ir_sees_robots_and_cylinders_and_rear_sensors_see_behind():
    arena = Arena.rectangle(1.0, 1.0)
    cfg = build_config({"robots.count": 2, **QUIET})
    w = World(
        cfg,
        arena,
        pos=np.array([[0.5, 0.5], [0.5 - 2 * R - 0.01, 0.5]]),
        heading=np.array([0.0, 0.0]),
    )
    w._sense()
    assert w.ir[0, 6:8].max() > 0.3  # robot 1 is behind robot 0
    assert w.ir[0, :6].max() == 0.0
    assert w.ir[1, 2:4].min() > 0.3  # robot 0 is in front of robot 1


def test_contact_sensor():
    w = _one_robot(Arena.rectangle(0.5, 1.0), 0.5 - R - 0.0005, 0.5, 0.0)
    assert w.contact[0] == 1.0
    w = _one_robot(Arena.rectangle(0.5, 1.0), 0.5 - R - 0.01, 0.5, 0.0)
    assert w.contact[0] == 0.0


def _write_table(path, values, d0=5, step=2):
    s, a, d = values.shape
    lines = [f"{s} {a} {d} {d0} {step}"]
    for di in range(d):
        lines.append(f"TURN {di}")
        lines += [" ".join(f"{v:.6f}" for v in values[:, ai, di]) for ai in range(a)]
    lines.append("END")
    path.write_text("\n".join(lines) + "\n")


def test_table_parser_reads_format_and_rejects_bad_files(tmp_path):
    vals = np.random.default_rng(0).uniform(0, 1, (8, 4, 3))
    p = tmp_path / "t.sample"
    _write_table(p, vals)
    t = load_table(p)
    np.testing.assert_allclose(t.values, vals, atol=1e-6)
    assert (t.d0, t.step) == (0.005, 0.002)
    bad = tmp_path / "bad.sample"
    for text, fragment in [
        ("8 4\n", "header"),
        ("1 1 1 5 2\nTURN 1\n0.5\nEND\n", "TURN 0"),
        ("2 1 1 5 2\nTURN 0\n0.5\nEND\n", "expected 2 readings"),
        ("1 1 1 5 2\nTURN 0\n0.5\n", "END"),
        ("1 1 1 5 2\nTURN 0\n1.5\nEND\n", "[0, 1]"),
    ]:
        bad.write_text(text)
        with pytest.raises(ConfigError, match="sensors.ir.table_file") as err:
            load_table(bad)
        assert fragment in str(err.value)
    with pytest.raises(ConfigError, match="readable"):
        load_table(tmp_path / "missing.sample")


def test_table_model_reproduces_and_interpolates_a_synthetic_table(tmp_path):
    rng = np.random.default_rng(1)
    vals = np.round(rng.uniform(0, 1, (8, 180, 20)), 6)
    p = tmp_path / "wall.sample"
    _write_table(p, vals)
    over = {"sensors.ir.model": "table", "sensors.ir.table_file": str(p)}
    arena = Arena.rectangle(1.0, 1.0)
    for a_idx, d_idx in [(0, 3), (45, 0), (90, 10), (137, 19)]:
        bearing = -math.radians(2 * a_idx)  # the wall (at x = 0) lies at this bearing
        gap = 0.005 + 0.002 * d_idx
        w = _one_robot(arena, R + gap, 0.5, math.pi - bearing, **over)
        np.testing.assert_allclose(w.ir[0], vals[:, a_idx, d_idx], atol=1e-9)
    # halfway between two distances and two bearings: the bilinear mean
    gap = 0.005 + 0.002 * 4.5
    bearing = -math.radians(2 * 10.5)
    w = _one_robot(arena, R + gap, 0.5, math.pi - bearing, **over)
    expect = vals[:, 10:12, 4:6].mean(axis=(1, 2))
    np.testing.assert_allclose(w.ir[0], expect, atol=1e-9)


def test_table_model_with_real_khepera_wall_table(khepera_tables):
    f = khepera_tables / "khepera-wall.sample"
    t = load_table(f)
    over = {"sensors.ir.model": "table", "sensors.ir.table_file": str(f)}
    arena = Arena.rectangle(1.0, 1.0)
    # the README's check: sensor 2, bearing 0, counts by distance index
    expect_counts = [
        1023,
        1023,
        1023,
        1023,
        1023,
        1023,
        1023,
        868,
        594,
        470,
        246,
        203,
        187,
        74,
        6,
        6,
        0,
        0,
        0,
        0,
    ]
    got = []
    for d_idx in range(20):
        w = _one_robot(arena, R + 0.005 + 0.002 * d_idx, 0.5, math.pi, **over)
        got.append(w.ir[0, 2])
        np.testing.assert_allclose(w.ir[0], np.minimum(1.0, t.values[:, 0, d_idx]), atol=1e-9)
    assert np.round(np.array(got) * 1023) == pytest.approx(expect_counts, abs=1)


def test_light_follows_inverse_square_and_is_occluded_by_obstacles():
    lamp = Light((0.9, 0.5), intensity=0.01)
    arena = Arena.rectangle(1.0, 1.0, lights=(lamp,))
    # light sensor 0 points 45 degrees left: turn the robot so it faces the lamp
    h = -math.pi / 4
    readings = []
    for d in (0.2, 0.4):
        w = _one_robot(arena, 0.9 - d - R, 0.5, h)
        readings.append(w.light[0, 0])
    assert readings[0] / readings[1] == pytest.approx((0.4 / 0.2) ** 2, rel=1e-6)
    blocked = Arena.rectangle(1.0, 1.0, lights=(lamp,), obstacles=(Box((0.7, 0.5), (0.02, 0.2)),))
    w = _one_robot(blocked, 0.5 - R, 0.5, h)
    assert w.light[0, 0] == 0.0


def test_ground_sensor_reads_top_zone():
    arena = Arena.rectangle(
        1.0,
        1.0,
        floor_grey=1.0,
        zones=(
            PoweredFloor(Rect(0, 0, 0.5, 1.0), grey=0.6),
            Patch(Rect(0, 0, 0.25, 0.25), 0.0),
            ChargingStation((0.75, 0.75), 0.1, grey=0.2),
        ),
    )
    cfg = build_config({"robots.count": 4, "controller.inputs": ["ground"], **QUIET})
    pos = np.array([[0.1, 0.1], [0.4, 0.6], [0.75, 0.75], [0.8, 0.2]])
    w = World(cfg, arena, pos=pos, heading=np.zeros(4))
    w._sense()
    np.testing.assert_allclose(w.ground, [0.0, 0.6, 0.2, 1.0])
    np.testing.assert_array_equal(w.powered, [True, True, False, False])
    np.testing.assert_array_equal(w.station, [-1, -1, 0, -1])
    np.testing.assert_allclose(w.inputs[:, 0], w.ground)


def test_noise_gains_are_fixed_per_robot_and_recorded_streams_are_separate():
    cfg = build_config({"robots.count": 5, "sensors.ir.gain_sd": 0.2})
    arena = Arena.rectangle(1.0, 1.0)
    a = World(cfg, arena)
    g0 = a.sensors.ir_gain.copy()
    for _ in range(10):
        a.step()
    np.testing.assert_array_equal(a.sensors.ir_gain, g0)
    assert np.std(g0) > 0.05
    # changing motor noise does not change the sensor variation drawn
    b = World(cfg.replace(**{"motors.noise_sd": 0.2}), arena)
    np.testing.assert_array_equal(b.sensors.ir_gain, g0)


def test_table_sensor_count_must_match_robot(tmp_path):
    p = tmp_path / "six.sample"
    _write_table(p, np.zeros((6, 4, 3)))
    cfg = build_config(
        {"robots.count": 1, "sensors.ir.model": "table", "sensors.ir.table_file": str(p)}
    )
    with pytest.raises(ConfigError, match="one column per IR sensor"):
        World(cfg, Arena.rectangle(1, 1))


@pytest.mark.parametrize("name", ["box_pushing", "navigation", "phototaxis"])
def test_ray_response_in_the_caster_equals_the_reference(name):
    from embodied.scenario import get_scenario

    sc = get_scenario(name)
    w = sc.world(sc.config({"run.steps": 60, "sensors.ir.model": "ray"}))
    seen = 0
    for _ in range(60):
        w.step()
        s = w.sensors
        ref = np.zeros_like(s.ir_raw)
        ir = w.cfg.sensors.ir
        ray_model_response(s.ir_dist, s.ray_weights, ir.ray_a, ir.ray_b, s.ir_range, ref)
        np.testing.assert_array_equal(s.ir_raw, ref)
        seen += int((ref > 0).sum())
    assert seen > 50, "too few sensors saw anything for the comparison to mean much"


def test_table_model_without_a_file_uses_the_shipped_khepera_tables(khepera_tables):
    # issue 19: `--ir-model table` from a clone, with no --table and nothing outside it
    assert khepera_tables.is_relative_to(Path(embodied.__file__).parent)
    for name in ("khepera-wall.sample", "khepera-cylinder.sample", "LICENSE", "README.md"):
        assert (khepera_tables / name).is_file(), name
    assert "GNU GENERAL PUBLIC LICENSE" in (khepera_tables / "LICENSE").read_text()[:200]
    assert "evorobotpy2" in (khepera_tables / "README.md").read_text()
    wall = load_table(khepera_tables / "khepera-wall.sample")
    cyl = load_table(khepera_tables / "khepera-cylinder.sample")
    w = _one_robot(
        Arena.rectangle(1.0, 1.0), R + 0.005, 0.5, math.pi, **{"sensors.ir.model": "table"}
    )
    np.testing.assert_array_equal(w.sensors.wall_table.values, wall.values)
    np.testing.assert_array_equal(w.sensors.cyl_table.values, cyl.values)
    np.testing.assert_allclose(w.ir[0], np.minimum(1.0, wall.values[:, 0, 0]), atol=1e-9)
    # a named table_file alone still serves walls and round objects
    f = str(khepera_tables / "khepera-wall.sample")
    w = _one_robot(
        Arena.rectangle(1.0, 1.0),
        0.5,
        0.5,
        0.0,
        **{"sensors.ir.model": "table", "sensors.ir.table_file": f},
    )
    assert w.sensors.cyl_table is w.sensors.wall_table


def _station_reference(pos, heading, centres, reach):
    """Slow, obviously correct station sensor: a loop over robots and stations."""
    out = np.zeros((len(pos), 3))
    for i, (p, h) in enumerate(zip(pos, heading, strict=True)):
        if not len(centres):
            continue
        d = [math.dist(p, c) for c in centres]
        k = int(np.argmin(d))
        if d[k] >= reach:
            continue
        bearing = math.atan2(centres[k][1] - p[1], centres[k][0] - p[0]) - h
        out[i] = (1 - d[k] / reach, math.sin(bearing), math.cos(bearing))
    return out


def test_station_sensor_equals_the_reference_on_random_inputs():
    rng = np.random.default_rng(7)
    for k in (0, 1, 5):
        pos = rng.uniform(0, 3, (50, 2))
        heading = rng.uniform(-math.pi, math.pi, 50)
        centres = rng.uniform(0, 3, (k, 2))
        cs = np.column_stack([np.cos(heading), np.sin(heading)])
        got = station_sensor(pos, cs, centres, 0.8)
        np.testing.assert_allclose(got, _station_reference(pos, heading, centres, 0.8), atol=1e-12)
        if k:
            assert (got[:, 0] > 0).any() and (got[:, 0] == 0).any()


def test_station_sensor_direction_and_range():
    cs = np.array([[1.0, 0.0], [1.0, 0.0], [0.0, 1.0]])
    pos = np.array([[0.0, 0.0], [0.0, 2.0], [0.0, 0.0]])
    got = station_sensor(pos, cs, np.array([[0.0, 0.5], [5.0, 5.0]]), 1.0)
    np.testing.assert_allclose(got[0], [0.5, 1.0, 0.0], atol=1e-12)  # to the left
    np.testing.assert_allclose(got[1], [0.0, 0.0, 0.0])  # out of reach
    np.testing.assert_allclose(got[2], [0.5, 0.0, 1.0], atol=1e-12)  # heading at it


def test_station_input_group_feeds_the_controller():
    arena = Arena.rectangle(2, 2, zones=(ChargingStation((1.5, 1.0), 0.1),))
    cfg = build_config(
        {
            **QUIET,
            "robots.count": 2,
            "controller.inputs": ["ir", "station"],
            "sensors.station.range": 0.8,
        }
    )
    w = World(cfg, arena, pos=np.array([[1.0, 1.0], [0.3, 0.3]]), heading=np.zeros(2))
    assert w.input_names[-3:] == STATION_COLUMNS
    a, b = w.input_spans["station"]
    expected = station_sensor(w.pos, w.heading_cs, w.floor.station_center, 0.8)
    w.step()  # the sense phase reads the poses at the start of the step
    np.testing.assert_array_equal(w.inputs[:, a:b], expected)
    assert w.inputs[0, a] > 0.3 and w.inputs[1, a] == 0.0

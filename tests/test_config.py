"""Configuration: defaults, validation errors that name the key, TOML and --set."""

from __future__ import annotations

import math

import pytest

from embodied.config import (
    Config,
    ConfigError,
    build_config,
    describe,
    flatten,
    load_toml,
    parse_set,
)


def test_defaults_are_valid_and_frozen():
    cfg = build_config()
    assert isinstance(cfg, Config)
    assert cfg.exchange.protocol == "pgta"
    with pytest.raises(AttributeError):
        cfg.run.steps = 3  # type: ignore[misc]


@pytest.mark.parametrize(
    ("key", "value", "fragment"),
    [
        ("exchange.range", -0.1, "exchange.range = -0.1"),
        ("exchange.rate", 1.5, "[0, 1]"),
        ("exchange.protocol", "gossip", "one of pgta, medea, monee, none"),
        ("robots.count", 0, "robots.count = 0"),
        ("run.dt", 0.0, "[1e-06, 1] s"),
        ("run.dt", 5e-324, "run.dt = 5e-324"),  # a minute of it is 0.0: rates divided by 0
        ("run.dt", math.nan, "run.dt"),
        ("run.dt", math.inf, "run.dt"),
        ("robot.radius", -1, "robot.radius"),
        ("run.steps", 2.5, "integer"),
        ("run.steps", "many", "integer"),
        ("exchange.line_of_sight", "maybe", "true or false"),
        ("exchange.colour", 1, "unknown key"),
        ("nosuch.key", 1, "unknown key"),
        ("nosuch.key", 1, "nosuch.key = 1"),  # the key as typed, not {"key": 1}
        ("run.seed", -1, "[0, 9223372036854775807]"),  # integer bounds in full
        ("robot.ir_angles", [0.0, 9.0], "robot.ir_angles"),
        ("controller.inputs", ["ir", "ir"], "at most once"),
        ("robot.wheel_base", 0.5, "body diameter"),
        ("exchange.medea.sigma_min", 0.9, "sigma_max"),
        ("exchange.odneat.energy_initial", 500.0, "<= exchange.odneat.energy_max (100"),
        ("viz.rays_of", [3, 20], "viz.rays_of = [3, 20]: robot ids below 20 (robots.count)"),
        ("viz.rays_of", [0, -1], "viz.rays_of = [0, -1]: a list of integers >= 0 (-1 is not)"),
    ],
)
def test_bad_values_name_the_key(key, value, fragment):
    with pytest.raises(ConfigError) as err:
        build_config({key: value})
    assert fragment in str(err.value)
    assert "\n" not in str(err.value)


def test_ints_are_accepted_for_floats_and_strings_parse():
    cfg = build_config(
        parse_set(
            [
                "exchange.range=1",
                "exchange.protocol=medea",
                "exchange.line_of_sight=false",
                "robot.light_angles=[0.5, -0.5]",
            ]
        )
    )
    assert cfg.exchange.range == 1.0
    assert cfg.exchange.protocol == "medea"
    assert cfg.exchange.line_of_sight is False
    assert cfg.robot.light_angles == (0.5, -0.5)


def test_integers_keep_every_bit():
    """A 63-bit seed is taken exactly (it once passed through a float and lost its low
    bits, so 2**53 + 1 ran as 2**53); integral floats and "2e3" still read as ints."""
    big = 2**53 + 1
    assert build_config({"run.seed": big}).run.seed == big
    assert build_config(parse_set([f"run.seed={big}"])).run.seed == big
    assert build_config({"run.seed": 2**63 - 1}).run.seed == 2**63 - 1
    assert build_config({"run.steps": "2e3"}).run.steps == 2000
    assert build_config({"run.steps": 300.0}).run.steps == 300
    typed = parse_set([f"run.seed={big}.0"])  # decimal text is read exactly, not as a float
    assert build_config(typed).run.seed == big
    with pytest.raises(ConfigError, match="run.seed"):
        build_config(parse_set(["run.seed=1e100000000"]))  # refused, not expanded
    for bad in (2.5, "2.5", "1e400", "nan", float("nan")):
        with pytest.raises(ConfigError, match="run.steps"):
            build_config({"run.steps": bad})


def test_parse_set_rejects_missing_equals():
    with pytest.raises(ConfigError, match="key=value"):
        parse_set(["exchange.range"])


def test_toml_file_and_overrides(tmp_path):
    p = tmp_path / "c.toml"
    p.write_text("[exchange]\nrange = 0.3\nrate = 0.2\n[run]\nsteps = 10\n")
    cfg = build_config({"exchange.rate": 0.5}, data=load_toml(p))
    assert cfg.exchange.range == 0.3
    assert cfg.exchange.rate == 0.5
    assert cfg.run.steps == 10


def test_bad_toml_names_the_file(tmp_path):
    p = tmp_path / "bad.toml"
    p.write_text("[exchange\nrange = ")
    with pytest.raises(ConfigError, match=r"bad\.toml"):
        load_toml(p)
    with pytest.raises(ConfigError, match="readable"):
        load_toml(tmp_path / "missing.toml")


def test_robot_preset_sets_defaults_that_keys_can_override():
    cfg = build_config({"robot.model": "epuck"})
    assert cfg.robot.radius == pytest.approx(0.035)
    cfg = build_config({"robot.model": "epuck", "robot.radius": 0.04})
    assert cfg.robot.radius == 0.04
    back = cfg.replace(**{"robot.model": "khepera"})
    assert back.robot.radius == pytest.approx(0.0275)


def test_replace_keeps_other_values():
    cfg = build_config({"exchange.range": 0.3})
    cfg2 = cfg.replace(**{"run.steps": 7})
    assert cfg2.exchange.range == 0.3 and cfg2.run.steps == 7


def test_describe_lists_every_leaf_with_unit_and_range():
    cfg = build_config()
    rows = describe(cfg)
    keys = [r[0] for r in rows]
    assert keys == list(flatten(cfg))
    byk = {r[0]: r for r in rows}
    assert byk["exchange.range"][2] == "m"
    assert "[0, 1000]" in byk["exchange.range"][3]
    assert "pgta" in byk["exchange.protocol"][3]
    assert byk["energy.enabled"][3] == "true or false"  # not "a finite boolean"
    assert byk["controller.inputs"][3] == "a list of strings"


def test_set_args_survive_a_shell_and_read_back_as_the_same_values():
    """set_args is parse_set's inverse through a POSIX shell: a list of strings keeps
    its quotes, booleans are TOML's, a string that TOML would read as a number stays a
    string."""
    import shlex
    import subprocess

    from embodied.config import parse_set, set_args

    values = {
        "controller.inputs": ["ir", "light"],
        "task.respawn": True,
        "performance.decay": 0.00125,
        "robots.count": 24,
        "task.lamps": "alternate",
        "x.text": "1.5",
    }
    line = set_args(values)
    assert '--set \'controller.inputs=["ir","light"]\'' in line and "=true" in line
    words = subprocess.run(
        ["sh", "-c", f'for w in {line}; do printf "%s\\n" "$w"; done'],
        capture_output=True,
        text=True,
        check=True,
    ).stdout.splitlines()
    assert words == shlex.split(line)
    assert parse_set(words[1::2]) == values

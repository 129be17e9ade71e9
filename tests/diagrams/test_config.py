"""Configuration: defaults, partial files, round trips and errors that name the field; the
``hardware:`` section and ``--config`` given more than once (files merged in order)."""

import dataclasses
import math

import pytest

from redres.diagrams.config import (
    DEFAULT_LCM_URL,
    Config,
    ConfigError,
    dump_config,
    load_config,
    parse_config,
    validate_config,
)


def test_defaults_are_the_papers_values_and_valid():
    c = load_config()
    assert (c.lissajous.a, c.lissajous.b) == (0.1, 0.1)
    assert (c.lissajous.omega_x, c.lissajous.omega_y) == (0.03, 0.02)
    assert (c.lissajous.delta_x, c.lissajous.delta_y) == (0.7853, 0.0)
    assert c.controller.control_rate == 200.0
    assert c.controller.w_alpha == c.controller.w_beta == 200.0
    assert c.controller.b2 == pytest.approx(math.cos(math.pi / 6))
    assert c.controller.feedforward is False
    assert c.arm.tool.xyz == [0.05, 0.0, 0.0]
    assert c.arm.tool.rpy[2] == pytest.approx(math.pi / 12)
    assert c.simulation.duration == 628.3
    assert c.model_path.is_file()


def test_a_partial_file_merges_over_the_defaults(tmp_path):
    f = tmp_path / "partial.yaml"
    f.write_text("controller: {method: 0, feedforward: true}\nsimulation: {duration: 12}\n")
    c = load_config(f)
    assert c.controller.method == 0 and c.controller.feedforward is True
    assert c.simulation.duration == 12.0
    defaults = Config()
    assert c.lissajous == defaults.lissajous and c.plate == defaults.plate
    assert c.controller.k1 == defaults.controller.k1


def test_dump_is_accepted_back_unchanged(tmp_path):
    c = Config()
    c.controller.method = 1
    c.plate.xyz = [0.5, 0.2, 0.6]
    f = tmp_path / "full.yaml"
    f.write_text(dump_config(c))
    assert load_config(f) == c


@pytest.mark.parametrize("name", ["pr2_official.yaml", "panda.yaml", "xarm7.yaml"])
def test_robot_keys_round_trip(tmp_path, name):
    """packages, locked_positions, initial_positions: auto and start_eta0 dump and load
    back unchanged (redres config's output is accepted by --config)."""
    from redres.models import model_path

    c = load_config(model_path(name))
    c.arm.start_eta0 = 0.05
    f = tmp_path / "full.yaml"
    f.write_text(dump_config(c))
    assert load_config(f) == c
    assert "!!" not in f.read_text()  # no YAML tags for a user to puzzle over
    assert c.arm.packages == {"example-robot-data": "pip:example-robot-data"}


def test_empty_file_gives_the_defaults(tmp_path):
    f = tmp_path / "empty.yaml"
    f.write_text("")
    assert load_config(f) == Config()


@pytest.mark.parametrize(
    "text, message",
    [
        ("controller: {gain: 3}", "unknown key 'controller.gain'"),
        ("lissajous: {a: fast}", "lissajous.a = 'fast': must be a number"),
        ("controller: {method: 1.5}", "controller.method = 1.5: must be an integer"),
        ("controller: {feedforward: 1}", "controller.feedforward = 1: must be true or false"),
        ("plate: {xyz: 3}", "plate.xyz = 3: must be a list of a number"),
        ("plate: {xyz: [1, 2]}", "plate.xyz = [1.0, 2.0]: must have 3 entries"),
        ("lissajous: {a: -0.1}", "lissajous.a = -0.1: must be > 0"),
        ("lissajous: {omega_x: .inf}", "lissajous.omega_x = inf: must be a finite number"),
        ("controller: {method: 3}", "controller.method = 3: must be one of 0, 1, 2"),
        ("controller: {b2: 1.5}", "controller.b2 = 1.5: must be in (0, 1]"),
        ("controller: {b2: 0}", "controller.b2 = 0.0: must be in (0, 1]"),
        ("controller: {b0: -1}", "controller.b0 = -1.0: must be >= 0"),
        ("controller: {w1: -5}", "controller.w1 = -5.0: must be > 0"),
        ("controller: {control_rate: 0}", "controller.control_rate = 0.0: must be > 0"),
        ("controller: {formulation: torque}", "controller.formulation = 'torque'"),
        ("simulation: {duration: 0}", "simulation.duration = 0.0: must be > 0"),
        ("simulation: {mode: real}", "simulation.mode = 'real'"),
        (
            "simulation: {mode: dynamic, time_step: 0.003}",
            "simulation.time_step = 0.003: the control period",
        ),
        ("arm: {initial_positions: []}", "arm.initial_positions is empty"),
        ("arm: {initial_positions: [a]}", "arm.initial_positions[0] = 'a': must be a number"),
        ("arm: {initial_positions: 5}", "arm.initial_positions = 5: must be a list of a number"),
        ("arm: {initial_positions: any}", "arm.initial_positions = 'any': must be a list of"),
        ("arm: {packages: {a: 1}}", "arm.packages.a = 1: must be a string"),
        ("arm: {packages: [a]}", "arm.packages = ['a']: must be a mapping of names to a string"),
        ("arm: {locked_positions: {j: up}}", "arm.locked_positions.j = 'up': must be a number"),
        ("arm: {locked_positions: {1: 0.5}}", "arm.locked_positions has the key 1: keys must"),
        ("arm: {locked_positions: {j: .nan}}", "arm.locked_positions.j = nan: must be a finite"),
        ("arm: {start_eta0: 0}", "arm.start_eta0 = 0.0: must be > 0"),
        ("arm: {start_eta0: high}", "arm.start_eta0 = 'high': must be a number or null"),
        ("[1, 2]", "the configuration must be a mapping"),
        ("controller: {method: 0}\ncontroller: {method: 1}", "the key 'controller' is given twice"),
        ("controller: {method: [0", "malformed YAML"),
    ],
)
def test_bad_values_name_the_field(text, message):
    with pytest.raises(ConfigError) as e:
        parse_config(text, "test.yaml")
    assert message in str(e.value)
    assert str(e.value).startswith("test.yaml: ")
    assert "\n" not in str(e.value)


def test_missing_file(tmp_path):
    with pytest.raises(ConfigError, match="configuration file not found"):
        load_config(tmp_path / "nope.yaml")


def test_validate_catches_programmatic_changes():
    c = dataclasses.replace(Config())
    c.controller.k1 = float("nan")
    with pytest.raises(ConfigError, match="controller.k1 = nan: must be a finite number"):
        validate_config(c)


@pytest.mark.parametrize(
    "text, value",
    [("1e8", 1e8), ("1.0e-4", 1e-4), (".5", 0.5), ("-3", -3.0), ("+2.5E3", 2.5e3), ("7", 7.0)],
)
def test_every_float_syntax_a_user_writes_is_a_number(text, value):
    """YAML 1.2 numbers (PyYAML's YAML 1.1 would read ``1e8`` as a string)."""
    c = parse_config(f"lissajous: {{delta_y: {text}}}", "t.yaml")
    assert c.lissajous.delta_y == value
    assert isinstance(c.lissajous.delta_y, float)


def test_the_readme_example_w0_1e8_is_accepted():
    assert parse_config("controller: {w0: 1e8, w1: 1e7}", "t.yaml").controller.w0 == 1e8


def test_integers_stay_integers_and_strings_stay_strings():
    c = parse_config("controller: {method: 1, formulation: force}", "t.yaml")
    assert c.controller.method == 1 and isinstance(c.controller.method, int)
    with pytest.raises(ConfigError, match="controller.method = 1.0: must be an integer"):
        parse_config("controller: {method: 1e0}", "t.yaml")


def test_the_loader_refuses_python_tags():
    """A configuration is data: the safe loader builds no Python object from a tag."""
    with pytest.raises(ConfigError, match="malformed YAML"):
        parse_config("arm: !!python/object/apply:os.system ['echo hacked']", "t.yaml")


# ------------------------------------------------------------------ the hardware section
def test_the_default_bus_stays_on_this_host():
    hardware = load_config().hardware
    assert hardware.lcm_url == DEFAULT_LCM_URL and hardware.lcm_url.endswith("?ttl=0")
    assert (hardware.status_channel, hardware.command_channel) == ("PANDA_STATUS", "PANDA_COMMAND")
    assert hardware.expire_s == 0.05


def test_later_files_merge_over_earlier_ones(tmp_path):
    first = tmp_path / "arm.yaml"
    first.write_text("hardware: {expire_s: 0.02, rate_hz: 500.0}\nplate: {xyz: [0.4, 0.0, 0.2]}\n")
    second = tmp_path / "site.yaml"
    second.write_text('hardware: {lcm_url: "memq://", expire_s: 0.08}\n')
    config = load_config([first, second])
    assert config.hardware.lcm_url == "memq://"
    assert config.hardware.expire_s == 0.08  # the later file's
    assert config.hardware.rate_hz == 500.0  # the earlier file's, not overwritten
    assert config.plate.xyz == [0.4, 0.0, 0.2]
    assert load_config([second, first]).hardware.expire_s == 0.02


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("hardware: {expire_s: 0.0}", "hardware.expire_s = 0.0: must be in (0, 10]"),
        ("hardware: {rate_hz: -5.0}", "hardware.rate_hz = -5.0: must be in (0, 10000]"),
        ('hardware: {driver: "kuka"}', "hardware.driver = 'kuka': must be one of 'panda'"),
        ('hardware: {lcm_url: "tcp://x"}', "hardware.lcm_url = 'tcp://x': must be a udpm://"),
        ('hardware: {status_channel: ""}', "hardware.status_channel is empty"),
    ],
)
def test_bad_hardware_values_name_the_field(tmp_path, text, message):
    path = tmp_path / "bad.yaml"
    path.write_text(text + "\n")
    with pytest.raises(ConfigError, match="bad.yaml") as e:
        load_config([path])
    assert message in str(e.value)

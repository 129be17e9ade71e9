"""Configuration of a run: one scenario dataclass that embeds each system's own
parameter type (``LissajousParameters``, the QP's ``ControllerConfig`` as a run's
``RunControllerConfig``, which may also name a peer) and Drake's ``SimulatorConfig``,
defaults written once, where the parameter is defined.

Loaded from YAML with ``pydrake.common.yaml.yaml_load_typed``: a partial file merges
over the defaults; unknown keys, wrong types and out-of-range values are errors that
name the field, the value and what is allowed (``ConfigError``). Numbers may be written
as YAML 1.2 has them (``1e8``, ``1.0e-4``, ``.5``, ``-3``). ``redres config`` prints the
full effective configuration as YAML that ``--config`` accepts back.

Units are SI and written beside each field: metres [m], radians [rad], seconds [s].

Drake's ``VisualizationConfig`` is not used: ``ApplyVisualizationConfig`` also adds an
LCM ``DrakeVisualizer`` that publishes over UDP multicast, and a batch run needs only
the Meshcat recording (``RecordingConfig``).
"""

import copy
import dataclasses
import math
import re
import types
import typing
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path

import numpy as np
import yaml
from pydrake.common.yaml import yaml_dump_typed, yaml_load_typed
from pydrake.math import RigidTransform, RollPitchYaw
from pydrake.systems.analysis import SimulatorConfig

from redres.diagrams.reference import resolve_reference
from redres.models.descriptions import resolve_model_uri
from redres.systems.checks import (
    check_choice,
    check_finite,
    check_nonnegative,
    check_positive,
    check_range,
    check_vector,
)
from redres.systems.lissajous_reference import LissajousParameters
from redres.systems.obstacles import ObstacleParameters, validate_obstacles
from redres.systems.path_reference import PathParameters
from redres.systems.peers.parameters import RunControllerConfig
from redres.systems.plate_motion import PlateMotionParameters

__all__ = [
    "AUTO",
    "MODES",
    "ArmConfig",
    "Config",
    "ConfigError",
    "ConfigLoader",
    "HardwareConfig",
    "JointControlConfig",
    "PlateConfig",
    "RecordingConfig",
    "SimulationConfig",
    "ToolConfig",
    "config_fields",
    "config_to_dict",
    "dump_config",
    "is_config_schema",
    "dump_config_in_full",
    "config_source",
    "load_config",
    "parse_config",
    "resolve_model_path",
    "validate_config",
]

MODES = ("kinematic", "dynamic")


class ConfigError(ValueError):
    """A configuration that cannot be run; the message names the field."""


# ----------------------------------------------------------------------- sections
@dataclass
class PlateConfig:
    """The working plate P: pose in W and drawn size. Its x-y plane carries the curve."""

    # [m] in front of the PR2's left shoulder, 0.09 m below it: reachable with the
    # gripper level (tool z up) and the elbow bent, away from the stretched-arm singularity.
    xyz: list[float] = field(default_factory=lambda: [0.62, 0.3, 0.65])
    rpy: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.0])  # [rad] normal = z_W
    size: list[float] = field(default_factory=lambda: [0.4, 0.4, 0.01])  # [m] drawn box
    # The plate oscillating about the pose above (systems.plate_motion); zero: at rest.
    motion: PlateMotionParameters = field(default_factory=PlateMotionParameters)

    def validate(self, prefix: str = "plate") -> None:
        check_vector(self.xyz, 3, f"{prefix}.xyz")
        check_vector(self.rpy, 3, f"{prefix}.rpy")
        check_vector(self.size, 3, f"{prefix}.size")
        for i, s in enumerate(self.size):
            check_positive(s, f"{prefix}.size[{i}]")
        self.motion.validate(f"{prefix}.motion")

    @property
    def X_WP(self) -> RigidTransform:
        """The plate's pose in W (at rest; its rest pose when it moves)."""
        return RigidTransform(RollPitchYaw(self.rpy), np.asarray(self.xyz, float))


@dataclass
class ToolConfig:
    """``X_ET``: the tool tip T in the end-effector frame E (paper, Sec. VI-B)."""

    xyz: list[float] = field(default_factory=lambda: [0.05, 0.0, 0.0])  # [m] (paper)
    rpy: list[float] = field(default_factory=lambda: [0.0, 0.0, math.pi / 12])  # [rad] (paper)

    @property
    def X_ET(self) -> RigidTransform:
        return RigidTransform(RollPitchYaw(self.rpy), np.asarray(self.xyz, float))


# [rad] Solved once with Drake's InverseKinematics
# (diagrams.start_configurations.solve_start_configuration)
# for the default plate and curve: the tool tip on the curve's start p_WC(0), z_T within
# 5 deg of the plate normal, nearest the elbow-bent posture [0.3, 0.3, 0, -1.2, 0, -0.8, 0];
# of 60 random seeds (numpy seed 0), the solution farthest from every joint limit (0.83
# rad). Rounded to 1e-6 rad (the tool is then 1e-6 m off the curve). eta0 = 0.109 there.
PR2_INITIAL_POSITIONS = [0.899692, 0.306211, 1.230423, -0.872548, 0.404205, -1.09953, -1.535379]


#: ``arm.initial_positions: auto``: the start posture is solved (diagrams.start_configurations).
AUTO = "auto"


@dataclass
class ArmConfig:
    """The arm: its description, frames, joints held fixed, tool and start posture."""

    # A file path or a package:// URI; a bare file name is looked up in the installed
    # redres.models package.
    model: str = "pr2_left_arm.urdf"
    end_effector_frame: str = "l_gripper_tool_frame"
    # The frame welded to the world, at its origin; empty: the model's root body.
    base_frame: str = ""
    # Package name -> its folder, or "pip:DISTRIBUTION": the folder of the package.xml
    # that the installed Python distribution ships (e.g. pip:example-robot-data).
    packages: dict[str, str] = field(default_factory=dict)
    # Joint name -> position [rad or m] it is held at. Joints that do not lead from the
    # base to end_effector_frame are held fixed anyway (at 0 clamped into their limits
    # unless named here); a joint of the chain named here is held fixed too.
    locked_positions: dict[str, float] = field(default_factory=dict)
    tool: ToolConfig = field(default_factory=ToolConfig)
    # [rad] q at t = 0, in chain order (base to tip); or "auto": solved with Drake's
    # InverseKinematics (tool tip on the curve's start, z_T in the cone, within the
    # limits, the least singular of several seeded solutions).
    initial_positions: list[float] | str = field(
        default_factory=lambda: list(PR2_INITIAL_POSITIONS)
    )
    # [1] When set: the start posture is solved with eta0 = start_eta0 (within 1e-3),
    # the nearest to initial_positions (the paper's Fig. 2 starts at 0.023).
    start_eta0: float | None = None

    def validate(self, prefix: str = "arm") -> None:
        check_vector(self.tool.xyz, 3, f"{prefix}.tool.xyz")
        check_vector(self.tool.rpy, 3, f"{prefix}.tool.rpy")
        if not self.model:
            raise ValueError(f"{prefix}.model is empty: give a URDF/SDF file")
        if not self.end_effector_frame:
            raise ValueError(f"{prefix}.end_effector_frame is empty: name a frame of the model")
        for name, value in self.packages.items():
            if not value:
                raise ValueError(
                    f"{prefix}.packages.{name} is empty: give a folder or pip:DISTRIBUTION"
                )
        for name, value in self.locked_positions.items():
            check_finite(value, f"{prefix}.locked_positions.{name}")
        if isinstance(self.initial_positions, str):
            if self.initial_positions != AUTO:
                raise ValueError(
                    f"{prefix}.initial_positions = {self.initial_positions!r}: must be a "
                    f"list of joint positions [rad] or '{AUTO}'"
                )
        elif not self.initial_positions:
            raise ValueError(
                f"{prefix}.initial_positions is empty: give one position per joint [rad] "
                f"or '{AUTO}'"
            )
        else:
            for i, v in enumerate(self.initial_positions):
                check_finite(v, f"{prefix}.initial_positions[{i}]")
        if self.start_eta0 is not None:
            check_positive(self.start_eta0, f"{prefix}.start_eta0")

    @property
    def auto_start(self) -> bool:
        """True when the start posture is to be solved (``initial_positions: auto``)."""
        return isinstance(self.initial_positions, str)


@dataclass
class JointControlConfig:
    """Joint-level tracking in ``dynamic`` mode: Drake's InverseDynamicsController."""

    kp: float = 400.0  # [1/s^2] 20 rad/s natural frequency, 4x above the 200 Hz loop's needs
    kd: float = 40.0  # [1/s] 2 sqrt(kp): critically damped
    ki: float = 0.0  # [1/s^3] the controller has the exact model: no integral action needed

    def validate(self, prefix: str) -> None:
        check_positive(self.kp, f"{prefix}.kp")
        check_nonnegative(self.kd, f"{prefix}.kd")
        check_nonnegative(self.ki, f"{prefix}.ki")


def _default_simulator() -> SimulatorConfig:
    # The continuous state (the integrator of the command in kinematic mode) sees a
    # command that is constant between ticks: explicit Euler is exact for it, and the
    # periodic events bound every step anyway. No error control is needed.
    return SimulatorConfig(
        integration_scheme="explicit_euler", max_step_size=0.005, use_error_control=False
    )


@dataclass(eq=False)
class SimulationConfig:
    """How long, in which mode, and with which steps."""

    duration: float = 628.3  # [s] one closed Lissajous curve (2 pi / 0.01)
    # "kinematic": ideal velocity tracking (the paper's claims are about the controller);
    # "dynamic": a simulated arm with gravity and a joint-level controller.
    mode: str = "kinematic"
    time_step: float = 0.001  # [s] discrete MultibodyPlant step (dynamic mode)
    settle_time: float = 5.0  # [s] statistics "after settle" start here (25 time constants)
    joint_control: JointControlConfig = field(default_factory=JointControlConfig)
    # Drake's own simulator settings (ApplySimulatorConfig).
    simulator: SimulatorConfig = field(default_factory=_default_simulator)

    def __eq__(self, other) -> bool:
        # Drake's SimulatorConfig compares by identity: compare what YAML would hold.
        if not isinstance(other, SimulationConfig):
            return NotImplemented
        return yaml_dump_typed(self) == yaml_dump_typed(other)

    def __reduce__(self):
        # Drake's SimulatorConfig does not pickle: a SimulationConfig travels as YAML
        # (to worker processes, e.g.).
        return (_simulation_from_yaml, (yaml_dump_typed(self),))

    def __deepcopy__(self, memo) -> "SimulationConfig":
        # Field by field (Drake's SimulatorConfig deep-copies itself): a YAML round trip
        # per copy made planning a reproduction's thousand jobs take seconds.
        return dataclasses.replace(
            self,
            joint_control=copy.deepcopy(self.joint_control, memo),
            simulator=copy.deepcopy(self.simulator, memo),
        )

    def validate(self, control_period: float, prefix: str = "simulation") -> None:
        check_positive(self.duration, f"{prefix}.duration")
        check_choice(self.mode, f"{prefix}.mode", MODES)
        check_positive(self.time_step, f"{prefix}.time_step")
        check_nonnegative(self.settle_time, f"{prefix}.settle_time")
        ratio = control_period / self.time_step
        if self.mode == "dynamic" and abs(ratio - round(ratio)) > 1e-9 * max(1.0, ratio):
            raise ValueError(
                f"{prefix}.time_step = {self.time_step}: the control period "
                f"1/controller.control_rate = {control_period} s must be a whole multiple of it"
            )
        self.joint_control.validate(f"{prefix}.joint_control")
        sim = self.simulator
        check_positive(sim.max_step_size, f"{prefix}.simulator.max_step_size")
        check_nonnegative(sim.target_realtime_rate, f"{prefix}.simulator.target_realtime_rate")
        if sim.start_time != 0.0:
            raise ValueError(
                f"{prefix}.simulator.start_time = {sim.start_time}: runs start at t = 0"
            )


def _simulation_from_yaml(text: str) -> SimulationConfig:
    return yaml_load_typed(schema=SimulationConfig, data=text)


@dataclass
class RecordingConfig:
    """The Meshcat recording (``recording.html``)."""

    # The curve moves at ~3 mm/s: 8 frames/s are smooth and keep a full-length (628.3 s)
    # recording small.
    frames_per_second: float = 8.0
    # [s] The recording covers at most the first max_duration seconds of a run: its frames
    # are kept in memory until the end (a full-length run's recording is about 10 MB), so a
    # longer run stops recording there and its memory stays flat.
    max_duration: float = 1800.0

    def validate(self, prefix: str = "recording") -> None:
        check_positive(self.frames_per_second, f"{prefix}.frames_per_second")
        check_positive(self.max_duration, f"{prefix}.max_duration")


#: ``hardware.lcm_url`` by default: UDP multicast with ``ttl=0``, so that no datagram
#: leaves this host (the loopback rule of the security section).
DEFAULT_LCM_URL = "udpm://239.241.129.92:20185?ttl=0"


@dataclass
class HardwareConfig:
    """The robot on the LCM bus (``redres drive``, ``redres robot-sim``): Drake's Panda
    driver interface (``lcmt_panda_status`` in, ``lcmt_panda_command`` out)."""

    # The driver's message set; only "panda" (drake-franka-driver's) is known.
    driver: str = "panda"
    # The LCM URL. The default is UDP multicast with ttl=0: nothing leaves this host.
    # memq:// is an in-process bus (tests).
    lcm_url: str = DEFAULT_LCM_URL
    # The channel of the robot's lcmt_panda_status messages.
    status_channel: str = "PANDA_STATUS"
    # The channel of our lcmt_panda_command messages (velocity mode).
    command_channel: str = "PANDA_COMMAND"
    # [s] A command expires this long after it was sent (drake-franka-driver's
    # --expire_sec, 0.05 s by default): the robot then holds; and ``drive`` computes no
    # command from a status older than this (its watchdog).
    expire_s: float = 0.05
    # [Hz] ``drive``'s control rate (the controller's control_rate is set to it); each
    # tick waits for a status newer than the last one used. null: controller.control_rate.
    rate_hz: float | None = None
    # [Hz] ``robot-sim``'s status rate (the Panda's driver publishes at 1 kHz).
    status_rate_hz: float = 1000.0

    def validate(self, prefix: str = "hardware") -> None:
        check_choice(self.driver, f"{prefix}.driver", ("panda",))
        if not re.match(r"^(udpm|memq)://", self.lcm_url):
            raise ValueError(
                f"{prefix}.lcm_url = {self.lcm_url!r}: must be a udpm:// or memq:// URL"
            )
        for name in ("status_channel", "command_channel"):
            if not getattr(self, name):
                raise ValueError(f"{prefix}.{name} is empty: give an LCM channel name")
        check_range(self.expire_s, f"{prefix}.expire_s", 0.0, 10.0, low_open=True)
        if self.rate_hz is not None:
            check_range(self.rate_hz, f"{prefix}.rate_hz", 0.0, 10000.0, low_open=True)
        check_range(self.status_rate_hz, f"{prefix}.status_rate_hz", 0.0, 10000.0, low_open=True)


@dataclass
class Config:
    """Everything a run needs (the scenario)."""

    arm: ArmConfig = field(default_factory=ArmConfig)
    lissajous: LissajousParameters = field(default_factory=LissajousParameters)
    # The user's own path (CSV or SVG, systems.path_reference); unset: the Lissajous curve.
    path: PathParameters | None = None
    plate: PlateConfig = field(default_factory=PlateConfig)
    # The QP's section (systems.qp_controller.ControllerConfig) whose method may also
    # name a peer, with the peers' own sections (systems.peers.parameters).
    controller: RunControllerConfig = field(default_factory=RunControllerConfig)
    simulation: SimulationConfig = field(default_factory=SimulationConfig)
    recording: RecordingConfig = field(default_factory=RecordingConfig)
    # Obstacles near the arm (systems.obstacles); none by default.
    obstacles: list[ObstacleParameters] = field(default_factory=list)
    # The robot on the LCM bus (redres drive, redres robot-sim); unused by simulations.
    hardware: HardwareConfig = field(default_factory=HardwareConfig)

    # ----------------------------------------------------------- derived values
    @property
    def control_period(self) -> float:
        """[s]"""
        return self.controller.control_period

    @property
    def X_WP(self) -> RigidTransform:
        return self.plate.X_WP

    @property
    def X_ET(self) -> RigidTransform:
        return self.arm.tool.X_ET

    @property
    def model_path(self) -> Path:
        """The model file (raises KinematicsError for an unknown package)."""
        return resolve_model_path(self.arm.model, self.arm.packages)


def resolve_model_path(model: str, packages: dict[str, str] | None = None) -> Path:
    """A ``package://`` URI resolved through ``packages`` and ``ROS_PACKAGE_PATH``; a
    path as given if it exists, else the file of that name shipped in the
    ``redres.models`` package (found with importlib.resources).

    Raises:
      KinematicsError: a package URI whose package is not known."""
    if model.startswith(("package://", "model://")):
        return resolve_model_uri(model, packages)
    path = Path(model).expanduser()
    if path.exists() or path.is_absolute():
        return path
    shipped = resources.files("redres.models").joinpath(model)
    return Path(str(shipped)) if shipped.is_file() else path


# ------------------------------------------------------------------- loading
class ConfigLoader(yaml.SafeLoader):
    """A safe YAML loader that rejects a key given twice in one mapping and reads
    numbers as YAML 1.2 does (PyYAML's YAML 1.1 reads ``1e8`` as a string)."""


def _construct_mapping(loader, node, deep=False):
    seen = set()
    for key_node, _ in node.value:
        key = loader.construct_object(key_node, deep=deep)
        if key in seen:
            raise ConfigError(
                f"the key '{key}' is given twice (line {key_node.start_mark.line + 1})"
            )
        seen.add(key)
    return yaml.SafeLoader.construct_mapping(loader, node, deep)


ConfigLoader.add_constructor(yaml.resolver.BaseResolver.DEFAULT_MAPPING_TAG, _construct_mapping)
# YAML 1.2's core-schema floats: 1e8, 1.0e-4, .5, -3.0, .inf, .nan (and 1.1's own).
_FLOAT = re.compile(
    r"""^(?:[-+]?(?:\.[0-9]+|[0-9]+(?:\.[0-9]*)?)(?:[eE][-+]?[0-9]+)?
        |[-+]?\.(?:inf|Inf|INF)
        |\.(?:nan|NaN|NAN))$""",
    re.X,
)
_INT = re.compile(r"^[-+]?[0-9]+$")
ConfigLoader.yaml_implicit_resolvers = {
    k: [(tag, rx) for tag, rx in v if tag != "tag:yaml.org,2002:float"]
    for k, v in yaml.SafeLoader.yaml_implicit_resolvers.items()
}
ConfigLoader.add_implicit_resolver("tag:yaml.org,2002:float", _FLOAT, list("-+0123456789."))


def _construct_float(loader, node):
    text = loader.construct_scalar(node)
    if _INT.match(text):  # an integer literal matched by the float pattern
        return int(text)
    lowered = text.lower()
    if lowered.endswith("inf"):
        return -math.inf if lowered.startswith("-") else math.inf
    if lowered == ".nan":
        return math.nan
    return float(text)


ConfigLoader.add_constructor("tag:yaml.org,2002:float", _construct_float)


def config_fields(schema) -> dict[str, object]:
    """Field names and types of a dataclass or of a Drake config struct."""
    if dataclasses.is_dataclass(schema):
        hints = typing.get_type_hints(schema)
        return {f.name: hints[f.name] for f in dataclasses.fields(schema)}
    return {f.name: f.type for f in getattr(schema, "__fields__", ())}


def is_config_schema(tp) -> bool:
    """Whether ``tp`` is a section (a dataclass or a Drake config struct) rather than a
    value."""
    return dataclasses.is_dataclass(tp) or hasattr(tp, "__fields__")


def _describe(tp) -> str:
    origin = typing.get_origin(tp)
    if origin is list:
        return f"a list of {_describe(typing.get_args(tp)[0])}"
    if origin is dict:
        return f"a mapping of names to {_describe(typing.get_args(tp)[1])}"
    if tp is type(None):
        return "null"
    if origin in (typing.Union, types.UnionType):
        return " or ".join(_describe(a) for a in typing.get_args(tp))
    return {float: "a number", int: "an integer", bool: "true or false", str: "a string"}.get(
        tp, getattr(tp, "__name__", str(tp))
    )


def _check_types(data, schema, path: str) -> None:
    """Unknown keys and wrong types, named by their dotted path."""
    if not isinstance(data, dict):
        where = path or "the configuration"
        raise ConfigError(f"{where} must be a mapping of keys to values, got {data!r}")
    fields_ = config_fields(schema)
    for key, value in data.items():
        dotted = f"{path}.{key}" if path else str(key)
        if key not in fields_:
            raise ConfigError(f"unknown key '{dotted}' (allowed here: {', '.join(fields_)})")
        tp = fields_[key]
        schemas = [a for a in typing.get_args(tp) if is_config_schema(a)]
        if value is not None and len(schemas) == 1 and type(None) in typing.get_args(tp):
            tp = schemas[0]  # an optional section (path:) given: checked as its schema
        if is_config_schema(tp):
            _check_types(value, tp, dotted)
        else:
            _check_value(value, tp, dotted)


def _matches(value, tp) -> bool:
    origin = typing.get_origin(tp)
    if origin in (typing.Union, types.UnionType):
        return any(_matches(value, a) for a in typing.get_args(tp))
    if origin is list:
        return isinstance(value, list)
    if origin is dict:
        return isinstance(value, dict)
    if tp is type(None):
        return value is None
    return {
        float: isinstance(value, int | float) and not isinstance(value, bool),
        int: isinstance(value, int) and not isinstance(value, bool),
        bool: isinstance(value, bool),
        str: isinstance(value, str),
    }.get(tp, True)


def _check_value(value, tp, dotted: str) -> None:
    if not _matches(value, tp):
        raise ConfigError(f"{dotted} = {value!r}: must be {_describe(tp)}")
    origin = typing.get_origin(tp)
    if origin in (typing.Union, types.UnionType):
        arm = next(a for a in typing.get_args(tp) if _matches(value, a))
        _check_value(value, arm, dotted)
    elif origin is list:
        for i, item in enumerate(value):
            _check_value(item, typing.get_args(tp)[0], f"{dotted}[{i}]")
    elif origin is dict:
        for key, item in value.items():
            if not isinstance(key, str):
                raise ConfigError(f"{dotted} has the key {key!r}: keys must be names (strings)")
            _check_value(item, typing.get_args(tp)[1], f"{dotted}.{key}")


def parse_data(text: str, source: str = "configuration") -> dict:
    """The YAML text as a mapping (safe loader, YAML 1.2 numbers), types checked."""
    try:
        data = yaml.load(text, Loader=ConfigLoader)
    except ConfigError as e:
        raise ConfigError(f"{source}: {e}") from None
    except yaml.YAMLError as e:
        mark = getattr(e, "problem_mark", None)
        where = f" (line {mark.line + 1}, column {mark.column + 1})" if mark else ""
        problem = getattr(e, "problem", None) or str(e).splitlines()[0]
        raise ConfigError(f"{source}: malformed YAML{where}: {problem}") from None
    if data is None:
        data = {}
    try:
        _check_types(data, Config, "")
    except ConfigError as e:
        raise ConfigError(f"{source}: {e}") from None
    return data


def config_from_data(data: dict, source: str = "configuration") -> Config:
    """A validated ``Config`` from a mapping of overrides, merged over the defaults."""
    try:
        _check_types(data, Config, "")
    except ConfigError as e:
        raise ConfigError(f"{source}: {e}") from None
    data = _rate_limits_as_floats(data)
    config = yaml_load_typed(
        schema=Config,
        data=yaml.safe_dump(data) if data else "{}",
        defaults=Config(),
        allow_schema_with_no_yaml=True,
    )
    validate_config(config, source)
    if config.path is not None:
        # The path's file read and every point checked on the plate here too, so that a
        # bad file is an error of the configuration file that names it; and
        # simulation.duration defaults to one traversal of the path.
        try:
            reference = resolve_reference(config)
        except ValueError as e:
            raise ConfigError(f"{source}: {e}") from None
        if "duration" not in (data.get("simulation") or {}):
            config.simulation.duration = reference.duration()
    return config


def _rate_limits_as_floats(data: dict) -> dict:
    """``controller.joint_acceleration_limit`` and ``joint_jerk_limit`` (a list or a
    number) with their integers written as floats: Drake's YAML reads a union of a list
    and a float only from a float (``15`` would be refused, ``15.0`` is read)."""
    controller = data.get("controller")
    if not isinstance(controller, dict):
        return data
    fixed = dict(controller)
    for key in ("joint_acceleration_limit", "joint_jerk_limit"):
        value = fixed.get(key)
        if isinstance(value, int) and not isinstance(value, bool):
            fixed[key] = float(value)
        elif isinstance(value, list):
            fixed[key] = [
                float(v) if isinstance(v, int) and not isinstance(v, bool) else v for v in value
            ]
    return {**data, "controller": fixed}


def parse_config(text: str, source: str = "configuration") -> Config:
    """A ``Config`` from YAML text, merged over the defaults and validated."""
    return config_from_data(parse_data(text, source), source)


def _read_data(path: Path) -> dict:
    """One configuration file's overrides (``path.file`` relative to its folder)."""
    if not path.is_file():
        raise ConfigError(f"configuration file not found: {path}")
    try:
        text = path.read_text()
    except (OSError, UnicodeDecodeError) as e:
        raise ConfigError(f"cannot read configuration file {path}: {e}") from None
    data = parse_data(text, str(path))
    section = data.get("path")
    if isinstance(section, dict) and isinstance(section.get("file"), str):
        # path.file relative to the configuration file's folder, if it is there.
        beside = path.parent / Path(section["file"]).expanduser()
        if not Path(section["file"]).expanduser().is_absolute() and beside.is_file():
            section["file"] = str(beside)
    return data


def _merge(base: dict, over: dict) -> dict:
    """``over`` merged over ``base``: mappings key by key, anything else replaced."""
    out = dict(base)
    for key, value in over.items():
        if isinstance(value, dict) and isinstance(out.get(key), dict):
            out[key] = _merge(out[key], value)
        else:
            out[key] = value
    return out


def _paths(path: str | Path | list | tuple | None) -> list[Path]:
    if path is None:
        return []
    return [Path(p) for p in path] if isinstance(path, list | tuple) else [Path(path)]


def config_source(path: str | Path | list | tuple | None = None) -> str:
    """Where :func:`load_config` ``(path)`` comes from, as error messages name it: the
    files, comma-separated, or ``default configuration``."""
    paths = _paths(path)
    return ", ".join(str(p) for p in paths) if paths else "default configuration"


def load_config(path: str | Path | list | tuple | None = None) -> Config:
    """The default configuration, or the file at ``path`` merged over it; a list of
    files is merged in order (a later file's keys over an earlier one's)."""
    paths = _paths(path)
    if not paths:
        config = Config()
        validate_config(config, config_source())
        return config
    data: dict = {}
    for p in paths:
        data = _merge(data, _read_data(p))
    return config_from_data(data, config_source(paths))


def dump_config(config: Config) -> str:
    """The full configuration as YAML that :func:`load_config` accepts back."""
    # Drake tags a string that is not the first choice of a union (initial_positions:
    # auto) as !!str, and a number that is not (joint_acceleration_limit: 15.0) as
    # !!float '15.0'; the plain value reads back the same.
    text = yaml_dump_typed(config).replace(": !!str ", ": ")
    return re.sub(r": !!float '([^']*)'", r": \1", text)


def dump_config_in_full(config: Config) -> str:
    """:func:`dump_config` with every field that is unset (None, which Drake's YAML
    leaves out: ``path``, ``arm.start_eta0``) written as ``key: null`` in its section,
    so that a reader sees every key there is (``redres config``)."""
    lines = dump_config(config).splitlines()
    data = config_to_dict(config)
    for dotted in _unset_fields(config, data):
        *sections, leaf = dotted.split(".")
        at, indent = len(lines), 0
        start = 0
        for depth, section in enumerate(sections):
            header = " " * (2 * depth) + f"{section}:"
            at = next(i for i in range(start, len(lines)) if lines[i] == header) + 1
            start, indent = at, 2 * (depth + 1)
        lines.insert(at, " " * indent + f"{leaf}: null")
    return "\n".join(lines) + "\n"


def _unset_fields(obj, data: dict, prefix: str = "") -> list[str]:
    """The dotted names of the fields of ``obj`` that ``data`` (its dump) leaves out."""
    out = []
    for f in dataclasses.fields(obj):
        value = getattr(obj, f.name)
        if f.name not in data:
            out.append(prefix + f.name)
        elif dataclasses.is_dataclass(value) and isinstance(data[f.name], dict):
            out += _unset_fields(value, data[f.name], f"{prefix}{f.name}.")
    return out


def config_to_dict(config: Config) -> dict:
    """The configuration as plain data (for JSON): the mapping :func:`dump_config` writes."""
    return yaml.load(dump_config(config), Loader=ConfigLoader)


# ---------------------------------------------------------------- validation
def validate_config(config: Config, source: str = "configuration") -> None:
    """Range checks of every field; raises ``ConfigError`` naming the first bad one.

    Checks that need the arm model (initial positions within limits, frame names) are
    made where the model is loaded, and a path's file is read and its points checked on
    the plate where the reference is resolved (``diagrams.scenario.resolve_scenario``;
    ``load_config`` too, for the file that names it).
    """
    try:
        config.lissajous.validate("lissajous")
        config.plate.validate("plate")
        if config.path is not None:
            config.path.validate("path")
        config.arm.validate("arm")
        config.controller.validate("controller")
        config.simulation.validate(config.control_period, "simulation")
        config.recording.validate("recording")
        validate_obstacles(config.obstacles, "obstacles")
        config.hardware.validate("hardware")
    except ValueError as e:
        raise ConfigError(f"{source}: {e}") from None

"""Configuration of a run: dataclasses whose defaults are the paper's values and ours.

Loaded from YAML with ``pydrake.common.yaml.yaml_load_typed``: a partial file merges
over the defaults; unknown keys, wrong types and out-of-range values are errors that
name the field, the value and what is allowed (``ConfigError``). ``redres config``
prints the full effective configuration as YAML that ``--config`` accepts back.

Units are SI and written beside each field: metres [m], radians [rad], seconds [s].
Where the paper gives a value, the default is the paper's; where it gives none (gains,
bounds, weights), the comment says why we chose ours.
"""

import dataclasses
import math
import typing
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import yaml
from pydrake.common.yaml import yaml_dump_typed, yaml_load_typed
from pydrake.math import RigidTransform, RollPitchYaw

from models import MODELS_DIR

__all__ = [
    "ArmConfig",
    "Config",
    "ConfigError",
    "ControllerConfig",
    "JointControlConfig",
    "LissajousConfig",
    "PlateConfig",
    "RecordingConfig",
    "SimulationConfig",
    "SolverConfig",
    "ToolConfig",
    "dump_config",
    "load_config",
    "resolve_model_path",
    "validate_config",
]

METHODS = (0, 1, 2)
MODES = ("dynamic", "kinematic")
FORMULATIONS = ("velocity", "force")


class ConfigError(ValueError):
    """A configuration that cannot be run; the message names the field."""


# ----------------------------------------------------------------------- sections
@dataclass
class LissajousConfig:
    """The reference curve on the plate's x-y plane (paper, Sec. VI-B)."""

    a: float = 0.1  # [m] amplitude along x_P (paper)
    b: float = 0.1  # [m] amplitude along y_P (paper)
    omega_x: float = 0.03  # [rad/s] (paper)
    omega_y: float = 0.02  # [rad/s] (paper)
    delta_x: float = 0.7853  # [rad] (paper)
    delta_y: float = 0.0  # [rad] (paper)


@dataclass
class PlateConfig:
    """The working plate P: pose in W and drawn size. Its x-y plane carries the curve."""

    # [m] in front of the PR2's left shoulder, 0.09 m below it: reachable with the
    # gripper level (tool z up) and the elbow bent, away from the stretched-arm singularity.
    xyz: list[float] = field(default_factory=lambda: [0.62, 0.3, 0.65])
    rpy: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.0])  # [rad] normal = z_W
    size: list[float] = field(default_factory=lambda: [0.4, 0.4, 0.01])  # [m] drawn box


@dataclass
class ToolConfig:
    """``X_ET``: the tool tip T in the end-effector frame E (paper, Sec. VI-B)."""

    xyz: list[float] = field(default_factory=lambda: [0.05, 0.0, 0.0])  # [m] (paper)
    rpy: list[float] = field(default_factory=lambda: [0.0, 0.0, math.pi / 12])  # [rad] (paper)


# [rad] Solved once with Drake's InverseKinematics (diagrams.initial.solve_start_configuration)
# for the default plate and curve: the tool tip on the curve's start p_WC(0), z_T within
# 5 deg of the plate normal, nearest the elbow-bent posture [0.3, 0.3, 0, -1.2, 0, -0.8, 0];
# of 60 random seeds (numpy seed 0), the solution farthest from every joint limit (0.83
# rad). Rounded to 1e-6 rad (the tool is then 1e-6 m off the curve). eta0 = 0.109 there.
PR2_INITIAL_POSITIONS = [0.899692, 0.306211, 1.230423, -0.872548, 0.404205, -1.09953, -1.535379]


@dataclass
class ArmConfig:
    """The arm: its model file, end-effector frame, tool and initial positions."""

    # A file path; a bare file name is looked up in the installed models/ folder.
    model: str = "pr2_left_arm.urdf"
    end_effector_frame: str = "l_gripper_tool_frame"
    # The frame welded to the world; empty: the model's root body.
    base_frame: str = ""
    tool: ToolConfig = field(default_factory=ToolConfig)
    initial_positions: list[float] = field(default_factory=lambda: list(PR2_INITIAL_POSITIONS))
    # [rad] q at t = 0, in chain order (base to tip).


@dataclass
class SolverConfig:
    """OSQP settings (through Drake's OsqpSolver)."""

    # Tolerances: with polishing, 1e-4 gives the same command as 1e-10 (measured on 60
    # configurations, docs/benchmarks.md) in 25 OSQP iterations instead of 50.
    eps_abs: float = 1e-4
    eps_rel: float = 1e-4
    max_iter: int = 4000  # OSQP's default; a tick that needs more falls back safely
    polishing: bool = True  # Drake's default: an active-set refinement, exact on active rows


@dataclass
class ControllerConfig:
    """The QP of method.md and its gains, bounds and weights."""

    method: int = 2  # 0: constraints only; 1: + eta3, w_beta fixed; 2: + eta3, w_beta computed
    feedforward: bool = False  # add v_WC to the tracking row (off in the paper)
    formulation: str = "velocity"  # eta3 as velocity ratios (maximised) or force (minimised)
    control_rate: float = 200.0  # [Hz] the paper's rate
    w_alpha: float = 200.0  # weight of alpha_x in eta3 (paper)
    w_beta: float = 200.0  # weight of beta_z in eta3 for method 1 (paper)
    # [s^2/rad^2] the diagonal of Q in qdot^T Q qdot. It sets how fast the posture drifts
    # under the eta3 term: with |grad eta3| ~ 200 x 0.4, |qdot| ~ 80 / (2 x 1000) = 0.04
    # rad/s, i.e. the posture can change by radians over the 628 s run, not per second.
    joint_velocity_weight: float = 1000.0
    k0: float = 1.0  # [1/s] eta0 may approach b0 no faster than with a 1 s time constant
    # Singular-region bound on eta0 (sqrt(det(J J^T)) of the 6 x 7 J, in m^3 per rad^6):
    # about a quarter of the default start's eta0 = 0.109, so the start is well outside.
    b0: float = 0.03
    # Slack weights make the rows nearly hard. Against qdot^T Q qdot, a row
    # g^T qdot + nu >= d leaves the slack nu = d q / (q + w |g|^2): with |grad eta0|^2 ~ 7e-3
    # here, w0 = 1e8 leaves 0.15 % of the demanded rate undone.
    w0: float = 1e8
    # [1/s] tracking gain: a 0.2 s time constant (40 ticks at 200 Hz, far from the one-tick
    # delay limit); without feed-forward the tool lags by |v_WC| / k1 <= 0.7 mm.
    k1: float = 5.0
    # The tracking slack: the tool velocity is damped by q / (q + w1 alpha^2) with
    # alpha^2 ~ 0.1 m^2/rad^2: 0.1 % at w1 = 1e7.
    w1: float = 1e7
    k2: float = 1.0  # [1/s] same time constant as the eta0 row
    b2: float = math.cos(math.pi / 6)  # orientation cone: 30 deg (paper)
    w2: float = 1e7  # |grad eta2|^2 ~ 0.5 near the cone's edge: 0.02 % left undone
    position_limit_margin: float = 0.02  # [rad] stay this far inside each position limit
    velocity_limit_scale: float = 1.0  # fraction of the model's velocity limits allowed
    active_tolerance: float = 1e-6  # a row within this of its bound is reported active
    solver: SolverConfig = field(default_factory=SolverConfig)


@dataclass
class JointControlConfig:
    """Joint-level tracking in ``dynamic`` mode: Drake's InverseDynamicsController."""

    kp: float = 400.0  # [1/s^2] 20 rad/s natural frequency, 4x above the 200 Hz loop's needs
    kd: float = 40.0  # [1/s] 2 sqrt(kp): critically damped
    ki: float = 0.0  # [1/s^3] the controller has the exact model: no integral action needed


@dataclass
class RecordingConfig:
    """The Meshcat recording (``recording.html``)."""

    frames_per_second: float = 8.0  # the curve moves at ~3 mm/s: 8 frames/s are smooth
    # and keep a full-length (628.3 s) recording small


@dataclass
class SimulationConfig:
    """How long, in which mode, and with which steps."""

    duration: float = 628.3  # [s] one closed Lissajous curve (2 pi / 0.01)
    # "kinematic": ideal velocity tracking (the paper's claims are about the controller);
    # "dynamic": a simulated arm with gravity and a joint-level controller.
    mode: str = "kinematic"
    time_step: float = 0.001  # [s] discrete MultibodyPlant step (dynamic mode)
    settle_time: float = 5.0  # [s] statistics "after settle" start here (25 time constants)
    joint_control: JointControlConfig = field(default_factory=JointControlConfig)


@dataclass
class Config:
    """Everything a run needs."""

    arm: ArmConfig = field(default_factory=ArmConfig)
    lissajous: LissajousConfig = field(default_factory=LissajousConfig)
    plate: PlateConfig = field(default_factory=PlateConfig)
    controller: ControllerConfig = field(default_factory=ControllerConfig)
    simulation: SimulationConfig = field(default_factory=SimulationConfig)
    recording: RecordingConfig = field(default_factory=RecordingConfig)

    # ----------------------------------------------------------- derived values
    @property
    def control_period(self) -> float:
        """[s]"""
        return 1.0 / self.controller.control_rate

    @property
    def X_WP(self) -> RigidTransform:
        return RigidTransform(RollPitchYaw(self.plate.rpy), np.asarray(self.plate.xyz, float))

    @property
    def X_ET(self) -> RigidTransform:
        tool = self.arm.tool
        return RigidTransform(RollPitchYaw(tool.rpy), np.asarray(tool.xyz, float))

    @property
    def model_path(self) -> Path:
        return resolve_model_path(self.arm.model)


def resolve_model_path(model: str) -> Path:
    """A path as given if it exists, else the installed ``models/`` file of that name."""
    path = Path(model).expanduser()
    if path.exists() or path.is_absolute():
        return path
    shipped = MODELS_DIR / model
    return shipped if shipped.exists() else path


# ------------------------------------------------------------------- loading
class _UniqueKeyLoader(yaml.SafeLoader):
    """A YAML loader that rejects a key given twice in one mapping."""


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


_UniqueKeyLoader.add_constructor(yaml.resolver.BaseResolver.DEFAULT_MAPPING_TAG, _construct_mapping)


def _describe(tp) -> str:
    origin = typing.get_origin(tp)
    if origin is list:
        return f"a list of {_describe(typing.get_args(tp)[0])}"
    return {float: "a number", int: "an integer", bool: "true or false", str: "a string"}.get(
        tp, getattr(tp, "__name__", str(tp))
    )


def _check_types(data, schema, path: str) -> None:
    """Unknown keys and wrong types, named by their dotted path."""
    if not isinstance(data, dict):
        where = path or "the configuration"
        raise ConfigError(f"{where} must be a mapping of keys to values, got {data!r}")
    hints = typing.get_type_hints(schema)
    names = [f.name for f in dataclasses.fields(schema)]
    for key, value in data.items():
        dotted = f"{path}.{key}" if path else str(key)
        if key not in names:
            raise ConfigError(f"unknown key '{dotted}' (allowed here: {', '.join(names)})")
        tp = hints[key]
        if dataclasses.is_dataclass(tp):
            _check_types(value, tp, dotted)
        else:
            _check_value(value, tp, dotted)


def _check_value(value, tp, dotted: str) -> None:
    origin = typing.get_origin(tp)
    if origin is list:
        if not isinstance(value, list):
            raise ConfigError(f"{dotted} = {value!r}: must be {_describe(tp)}")
        for i, item in enumerate(value):
            _check_value(item, typing.get_args(tp)[0], f"{dotted}[{i}]")
        return
    ok = {
        float: isinstance(value, int | float) and not isinstance(value, bool),
        int: isinstance(value, int) and not isinstance(value, bool),
        bool: isinstance(value, bool),
        str: isinstance(value, str),
    }[tp]
    if not ok:
        raise ConfigError(f"{dotted} = {value!r}: must be {_describe(tp)}")


def parse_config(text: str, source: str = "configuration") -> Config:
    """A ``Config`` from YAML text, merged over the defaults and validated."""
    try:
        data = yaml.load(text, Loader=_UniqueKeyLoader)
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
    config = yaml_load_typed(
        schema=Config,
        data=text if data else "{}",
        defaults=Config(),
        allow_schema_with_no_yaml=True,
    )
    validate_config(config, source)
    return config


def load_config(path: str | Path | None = None) -> Config:
    """The default configuration, or the file at ``path`` merged over it."""
    if path is None:
        config = Config()
        validate_config(config, "default configuration")
        return config
    path = Path(path)
    if not path.is_file():
        raise ConfigError(f"configuration file not found: {path}")
    try:
        text = path.read_text()
    except (OSError, UnicodeDecodeError) as e:
        raise ConfigError(f"cannot read configuration file {path}: {e}") from None
    return parse_config(text, str(path))


def dump_config(config: Config) -> str:
    """The full configuration as YAML that :func:`load_config` accepts back."""
    return yaml_dump_typed(config)


def config_to_dict(config: Config) -> dict:
    return dataclasses.asdict(config)


# ---------------------------------------------------------------- validation
def _finite(value: float, name: str) -> None:
    if not math.isfinite(value):
        raise ConfigError(f"{name} = {value}: must be a finite number")


def _positive(value: float, name: str) -> None:
    _finite(value, name)
    if not value > 0:
        raise ConfigError(f"{name} = {value}: must be > 0")


def _nonnegative(value: float, name: str) -> None:
    _finite(value, name)
    if not value >= 0:
        raise ConfigError(f"{name} = {value}: must be >= 0")


def _vector(values: list[float], length: int, name: str) -> None:
    if len(values) != length:
        raise ConfigError(f"{name} = {values}: must have {length} entries, got {len(values)}")
    for i, v in enumerate(values):
        _finite(v, f"{name}[{i}]")


def validate_config(config: Config, source: str = "configuration") -> None:
    """Range checks of every field; raises ``ConfigError`` naming the first bad one.

    Checks that need the arm model (initial positions within limits, frame names) are
    made where the model is loaded (``diagrams.tracing``).
    """
    try:
        _validate(config)
    except ConfigError as e:
        raise ConfigError(f"{source}: {e}") from None


def _validate(c: Config) -> None:
    li = c.lissajous
    _positive(li.a, "lissajous.a")
    _positive(li.b, "lissajous.b")
    for name in ("omega_x", "omega_y", "delta_x", "delta_y"):
        _finite(getattr(li, name), f"lissajous.{name}")
    if li.omega_x == 0 and li.omega_y == 0:
        raise ConfigError("lissajous.omega_x = lissajous.omega_y = 0: the curve would not move")

    _vector(c.plate.xyz, 3, "plate.xyz")
    _vector(c.plate.rpy, 3, "plate.rpy")
    _vector(c.plate.size, 3, "plate.size")
    for i, s in enumerate(c.plate.size):
        _positive(s, f"plate.size[{i}]")

    _vector(c.arm.tool.xyz, 3, "arm.tool.xyz")
    _vector(c.arm.tool.rpy, 3, "arm.tool.rpy")
    if not c.arm.model:
        raise ConfigError("arm.model is empty: give a URDF/SDF file")
    if not c.arm.end_effector_frame:
        raise ConfigError("arm.end_effector_frame is empty: name a frame of the model")
    if not c.arm.initial_positions:
        raise ConfigError("arm.initial_positions is empty: give one position per joint [rad]")
    for i, v in enumerate(c.arm.initial_positions):
        _finite(v, f"arm.initial_positions[{i}]")

    ct = c.controller
    if ct.method not in METHODS:
        raise ConfigError(f"controller.method = {ct.method}: must be 0, 1 or 2")
    if ct.formulation not in FORMULATIONS:
        raise ConfigError(
            f"controller.formulation = {ct.formulation!r}: must be 'velocity' or 'force'"
        )
    _positive(ct.control_rate, "controller.control_rate")
    for name in ("w_alpha", "w_beta", "k0", "b0", "w0", "k1", "w1", "k2", "w2"):
        _nonnegative(getattr(ct, name), f"controller.{name}")
    _positive(ct.joint_velocity_weight, "controller.joint_velocity_weight")
    for name in ("w0", "w1", "w2"):
        _positive(getattr(ct, name), f"controller.{name}")
    _finite(ct.b2, "controller.b2")
    if not 0 < ct.b2 <= 1:
        raise ConfigError(f"controller.b2 = {ct.b2}: must be in (0, 1] (the cosine of the cone)")
    _nonnegative(ct.position_limit_margin, "controller.position_limit_margin")
    _positive(ct.velocity_limit_scale, "controller.velocity_limit_scale")
    if ct.velocity_limit_scale > 1:
        raise ConfigError(
            f"controller.velocity_limit_scale = {ct.velocity_limit_scale}: must be in (0, 1]"
        )
    _nonnegative(ct.active_tolerance, "controller.active_tolerance")
    _positive(ct.solver.eps_abs, "controller.solver.eps_abs")
    _positive(ct.solver.eps_rel, "controller.solver.eps_rel")
    if ct.solver.max_iter < 1:
        raise ConfigError(f"controller.solver.max_iter = {ct.solver.max_iter}: must be >= 1")

    sim = c.simulation
    _positive(sim.duration, "simulation.duration")
    if sim.mode not in MODES:
        raise ConfigError(f"simulation.mode = {sim.mode!r}: must be 'dynamic' or 'kinematic'")
    _positive(sim.time_step, "simulation.time_step")
    _nonnegative(sim.settle_time, "simulation.settle_time")
    ratio = c.control_period / sim.time_step
    if sim.mode == "dynamic" and abs(ratio - round(ratio)) > 1e-9 * max(1.0, ratio):
        raise ConfigError(
            f"simulation.time_step = {sim.time_step}: the control period "
            f"1/controller.control_rate = {c.control_period} s must be a whole multiple of it"
        )
    jc = sim.joint_control
    _positive(jc.kp, "simulation.joint_control.kp")
    _nonnegative(jc.kd, "simulation.joint_control.kd")
    _nonnegative(jc.ki, "simulation.joint_control.ki")
    _positive(c.recording.frames_per_second, "recording.frames_per_second")

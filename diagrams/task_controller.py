"""Our controller on a user's own ``MultibodyPlant``, in the user's own diagram, behind
ports shaped like Drake's ``DifferentialInverseKinematicsSystem``'s.

Notation (Drake monogram, SI units): W the world frame, F the tool frame the user names
(a frame of the plant, e.g. the Panda's ``panda_hand``), T the tool tip, ``X_FT`` T's pose
in F; P the plate (``X_WP``), C the task frame. Positions [m], joint positions [rad],
velocities [rad/s], time [s].

``AddTaskController(builder, plant, tool_frame=..., X_FT=..., task=..., controller=...)``
adds one subsystem, a :class:`TaskController` (a ``Diagram``), that holds the measure
evaluator and our QP (``controller.method`` 0, 1 or 2; the recipe ``recipe`` or the
task's, ``task_recipe(controller, task)``) on the task ``task`` (``systems.tasks``: the
paper's ``PlateTask`` by default, ``PoseTask``, ``PointTask``), for the joints on the chain from
the world to ``tool_frame`` of a finalized plant the user made: other models in it (a
table, objects, a gripper's fingers off the chain) are left to the user. Its kinematics
are read from that plant (its frames and joint axes, ``systems.kinematics.ArmKinematics``),
not from a file::

    position (the plant's whole q [rad])        --> +----------------+ --> commanded_velocity
    the task's inputs (PlateTask: reference;    --> | TaskController | --> status
      PoseTask: desired_pose, desired_velocity)     |                | --> measures
    query_object, V_WO, X_WO, V_WP (optional)   --> +----------------+ --> task_state,
                                                                           collision, ...

``commanded_velocity`` holds the active DoFs' velocities (``active_dof``, the chain's
joints) in the plant's order; :func:`AddActiveDofScatter` spreads them into a
whole-plant velocity with Drake's ``Selector``. ``AddLissajousReference`` and
``AddPathReference`` add the plate task's reference on a plate at rest (a
``RigidTransform``) or on a moving one (its ``X_WP``/``V_WP`` ports); our own
``BuildTracingDiagram`` is built from these. The peers (Drake's differential IK, Drake's
system, pink) have ``Add...`` functions of their own, with the same ports
(``systems.peers``).
"""

from __future__ import annotations

from pydrake.math import RigidTransform
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import Frame, ModelInstanceIndex
from pydrake.planning import DofMask
from pydrake.systems.framework import DiagramBuilder, OutputPort
from pydrake.systems.primitives import ConstantVectorSource, Selector, SelectorParams

from redres.systems.controller_diagram import ControllerDiagram, add_controller_diagram
from redres.systems.ingredients import Recipe
from redres.systems.lissajous_reference import LissajousParameters, LissajousReference
from redres.systems.obstacles import ObstacleSource
from redres.systems.path_reference import PathParameters, PathReference, PathTimeLaw
from redres.systems.plate_motion import PlateMotion
from redres.systems.qp_controller import ControllerConfig, TaskQpController
from redres.systems.tasks import PlateTask, Task

__all__ = [
    "AddActiveDofScatter",
    "AddLissajousReference",
    "AddPathReference",
    "AddTaskController",
    "TaskController",
]


class TaskController(ControllerDiagram):
    """The measure evaluator and our QP on a task, as one subsystem on a user's plant.

    .. pydrake_system::

        name: TaskController
        input_ports:
        - position
        - reference (PlateTask) / desired_pose, desired_velocity (PoseTask)
        - query_object (optional)
        - V_WO (optional)
        - X_WO (optional)
        - V_WP (optional)
        output_ports:
        - commanded_velocity
        - status
        - measures
        - task_state
        - collision_state
        - collision

    ``position``: the plant's whole q (``plant.num_positions()``) [rad, m]; the chain's
    q is read at ``position_indices``. The task's inputs (``task.inputs``): the plate
    task's ``reference`` (15, ``ContactReference.to_vector``, by name ``ReferenceView``),
    e.g. ``AddLissajousReference``'s output; the pose task's ``desired_pose`` (an
    abstract ``RigidTransform``) and ``desired_velocity`` (an abstract
    ``SpatialVelocity`` in W; zero when unconnected); the point task's
    ``desired_position`` and ``desired_velocity`` (3 each). ``commanded_velocity``: the
    active DoFs' velocities [rad/s] (``active_dof``: the chain's joints), in the plant's
    order, held between the control ticks. ``status``: ``STATUS_NAMES``, by name
    ``StatusView(status).fallback_count``. ``measures``: ``MEASURE_NAMES``, by name
    ``MeasuresView``. The collision ports are always there; their rows and distances are
    on when the controller section asks (``has_collision``): ``query_object`` is
    SceneGraph's, ``V_WO``/``X_WO`` the obstacles' velocities and poses, ``V_WP`` the
    plate's (unconnected: at rest). ``collision_state`` and ``collision`` say no pair is
    near when nothing is checked.

    Attributes:
      kinematics: the chain's ``ArmKinematics``, read from the user's plant.
      task: the task.
      active_dof: the ``DofMask`` of ``commanded_velocity``.
      position_indices: where the chain's q sits in the plant's positions (n,).
      velocity_indices: where its qdot sits in the plant's velocities (n,).
      measure_evaluator, controller: the two systems inside (``controller`` is the
        ``TaskQpController``; ``controller.qp`` its ``TaskQp``).
      collision_evaluator: the ``CollisionEvaluator`` inside (None without collision).
      has_collision: whether the distances are checked.
    """


def AddTaskController(
    builder: DiagramBuilder,
    plant: MultibodyPlant,
    *,
    tool_frame: Frame | str,
    X_FT: RigidTransform | None = None,
    task: Task | None = None,
    controller: ControllerConfig | None = None,
    active_dof: DofMask | None = None,
    recipe: Recipe | None = None,
    model_instance: ModelInstanceIndex | None = None,
    obstacles: ObstacleSource | None = None,
    plate: PlateMotion | None = None,
    plant_contact: bool | None = None,
    name: str = "task_controller",
) -> TaskController:
    """Adds our controller for the chain from the world to ``tool_frame`` of ``plant``.

    Args:
      builder: the user's builder; the returned subsystem is added to it (``name``).
      plant: a finalized ``MultibodyPlant``; the chain's moving joints must be revolute
        (a gripper's fingers and other models off the chain are left alone).
      tool_frame: F, the frame the tool is fixed to (a ``Frame`` or its name).
      X_FT: the tool tip T's pose in F (default: identity).
      task: what is tracked (``systems.tasks``; default: the paper's ``PlateTask``).
      controller: the ``controller`` section: methods 0, 1 and 2 (default: the paper's).
      active_dof: the commanded DoFs, a ``pydrake.planning.DofMask`` over the plant's
        velocities; only the chain's joints are supported (the default): another mask
        is a ValueError.
      recipe: the QP's ingredients (``systems.ingredients.Recipe``; default:
        ``task_recipe(controller, task)``: ``controller.recipe()``, the paper's, with
        the pose and point tasks' own singular-region slack weight).
      model_instance: where ``tool_frame`` (a name) is looked up; checked when it is a
        Frame.
      obstacles: an ``ObstacleSource`` in ``builder`` whose shapes the collision rows
        keep clear of; ``plate``: a ``PlateMotion`` whose box (a proximity geometry) the
        rows keep clear of with ``controller.collision.plate``.
      plant_contact: ``plant`` computes contact from its SceneGraph (default: it is a
        system of ``builder`` with a time step).

    The distances are checked when the section asks (obstacles given,
    ``collision.self_collision``, ``collision.plate``); they need ``plant`` registered
    with a SceneGraph in ``builder`` (with proximity geometry). Every pair involving a
    chain link is checked: the plant's bodies welded to the world (a table) count as
    the robot's own (``self_collision``). The subsystem's collision inputs are connected
    here; ``position`` and the task's inputs are the user's to connect.

    Raises:
      ValueError: the plant is not finalized, the frame is unknown, ``controller.method``
        is not 0, 1 or 2, ``active_dof`` is not the chain's, a setting is out of range,
        or collision rows lack a SceneGraph.
      KinematicsError: a chain joint is not revolute.
    """
    controller = ControllerConfig() if controller is None else controller
    if controller.method not in ControllerConfig.METHODS:
        raise ValueError(
            f"controller.method = {controller.method!r}: AddTaskController builds our QP, "
            f"methods {', '.join(map(str, ControllerConfig.METHODS))}"
        )
    controller.validate("controller")
    task = PlateTask() if task is None else task
    task.validate()
    weights, formulation = controller.measure_weights(), controller.formulation
    if recipe is not None:
        transmission = recipe.transmission()
        if transmission is not None:
            weights, formulation = transmission.weights, transmission.config.formulation

    def make(kinematics, collision: bool):
        qp = TaskQpController(kinematics, controller, collision=collision, task=task,
                              recipe=recipe)  # fmt: skip
        return "task_qp_controller", qp

    return add_controller_diagram(
        builder, plant, make, tool_frame=tool_frame, X_FT=X_FT, task=task,
        collision=controller.collision, weights=weights, formulation=formulation,
        measure_point=controller.measure_point, model_instance=model_instance,
        active_dof=active_dof, obstacles=obstacles, plate=plate, plant_contact=plant_contact,
        name=name, diagram_type=TaskController, method=controller.method,
    )  # fmt: skip


def AddActiveDofScatter(
    builder: DiagramBuilder,
    active_dof: DofMask,
    source: OutputPort,
    others: OutputPort | None = None,
    name: str = "active_dof_scatter",
) -> Selector:
    """A Drake ``Selector`` that spreads ``source`` (the active DoFs' values, in the
    plant's order: a controller's ``commanded_velocity``) into a whole-plant vector
    (``active_dof.size()``): entry ``active_dof.GetSelectedToFullIndex()[k]`` is
    ``source[k]``, every other entry ``others``' (a whole-plant vector port) or zero.
    Returns the Selector (its output port: ``get_output_port()``)."""
    full = list(active_dof.GetSelectedToFullIndex())
    size = active_dof.size()
    given = others is not None
    params = SelectorParams()
    active = SelectorParams.InputPortParams()
    active.name, active.size = "active", len(full)
    rest = SelectorParams.InputPortParams()
    rest.name, rest.size = "others", size if given else 1
    output = SelectorParams.OutputPortParams()
    output.name = "full"
    where = {index: k for k, index in enumerate(full)}
    selections = []
    for i in range(size):
        selection = SelectorParams.OutputSelection()
        if i in where:
            selection.input_port_index, selection.input_offset = 0, where[i]
        else:
            selection.input_port_index, selection.input_offset = 1, i if given else 0
        selections.append(selection)
    output.selections = selections
    params.inputs, params.outputs = [active, rest], [output]
    selector = builder.AddNamedSystem(name, Selector(params))
    builder.Connect(source, selector.GetInputPort("active"))
    if not given:
        zero = builder.AddNamedSystem(f"{name}_zero", ConstantVectorSource([0.0]))
        others = zero.get_output_port()
    builder.Connect(others, selector.GetInputPort("others"))
    return selector


# ------------------------------------------------------------------- references
def _plate_ports(builder: DiagramBuilder, reference, X_WP, V_WP) -> None:
    """Connects the plate's pose and velocity to ``reference``'s inputs: a
    ``PlateMotion``'s ports, or the given ports (``V_WP`` optional)."""
    if isinstance(X_WP, PlateMotion):
        builder.Connect(X_WP.GetOutputPort("X_WP"), reference.GetInputPort("X_WP"))
        builder.Connect(X_WP.GetOutputPort("V_WP"), reference.GetInputPort("V_WP"))
        return
    if isinstance(X_WP, OutputPort):
        builder.Connect(X_WP, reference.GetInputPort("X_WP"))
    if V_WP is not None:
        builder.Connect(V_WP, reference.GetInputPort("V_WP"))


def _rest_pose(X_WP) -> RigidTransform:
    if isinstance(X_WP, PlateMotion):
        return X_WP.rest_pose
    if isinstance(X_WP, RigidTransform):
        return X_WP
    if isinstance(X_WP, OutputPort):
        return RigidTransform()  # never read: the input is connected
    raise TypeError(
        f"X_WP must be a RigidTransform, a PlateMotion or an OutputPort, not {type(X_WP)}"
    )


def AddLissajousReference(
    builder: DiagramBuilder,
    lissajous: LissajousParameters,
    X_WP: RigidTransform | PlateMotion | OutputPort,
    V_WP: OutputPort | None = None,
    name: str = "lissajous_reference",
) -> LissajousReference:
    """The Lissajous curve (the configuration's ``lissajous`` section) on a plate: at
    rest at ``X_WP`` (a ``RigidTransform``), or moving as a ``PlateMotion`` or the
    ports ``X_WP`` (RigidTransform) and ``V_WP`` (SpatialVelocity in W) say. Output
    ``reference`` (``ContactReference``, 15)."""
    reference = builder.AddNamedSystem(name, LissajousReference(lissajous, _rest_pose(X_WP)))
    _plate_ports(builder, reference, X_WP, V_WP)
    return reference


def AddPathReference(
    builder: DiagramBuilder,
    path: PathParameters,
    X_WP: RigidTransform | PlateMotion | OutputPort,
    V_WP: OutputPort | None = None,
    law: PathTimeLaw | None = None,
    name: str = "path_reference",
) -> PathReference:
    """The user's path (the configuration's ``path`` section) on a plate, as
    :func:`AddLissajousReference` takes it; ``law``: its time law if already computed
    (``PathTimeLaw(path)``)."""
    reference = builder.AddNamedSystem(name, PathReference(path, _rest_pose(X_WP), law=law))
    _plate_ports(builder, reference, X_WP, V_WP)
    return reference

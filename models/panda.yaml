# The paper's task on the Franka Emika Panda (panda_description, as shipped by the
# example-robot-data package: pip install -e '.[robots]'), by configuration alone.
#   redres trace --config models/panda.yaml
# The fingers are held fixed (at 0 m, their lower limit); the start posture is solved.
# (Any key not given here keeps its default; see `redres config`.)
arm:
  model: package://example-robot-data/robots/panda_description/urdf/panda.urdf
  packages: {example-robot-data: "pip:example-robot-data"}
  end_effector_frame: panda_hand_tcp  # between the fingertips, z along the approach
  # A 0.05 m stylus along the approach; z_T points back out of the hand, so that z_T
  # along the plate normal means the hand points down at the plate.
  tool: {xyz: [0.0, 0.0, 0.05], rpy: [3.141592653589793, 0.0, 0.0]}
  initial_positions: auto
plate:
  xyz: [0.5, 0.0, 0.2]  # [m] in front of the arm, 0.13 m below its shoulder (z = 0.333 m)
  rpy: [0.0, 0.0, 0.0]

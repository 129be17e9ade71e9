# The paper's task on the UFactory xArm7 (xarm_description, as shipped by the
# example-robot-data package: pip install -e '.[robots]'), by configuration alone.
#   redres trace --config models/xarm7.yaml
# The file welds link_base to the world itself; the start posture is solved.
# (Any key not given here keeps its default; see `redres config`.)
arm:
  model: package://example-robot-data/robots/xarm_description/urdf/xarm7.urdf
  packages: {example-robot-data: "pip:example-robot-data"}
  end_effector_frame: link_eef  # the flange, z out of it
  # A 0.1 m stylus out of the flange; z_T points back along it, so that z_T along the
  # plate normal means the stylus points down at the plate.
  tool: {xyz: [0.0, 0.0, 0.1], rpy: [3.141592653589793, 0.0, 0.0]}
  initial_positions: auto
plate:
  xyz: [0.4, 0.0, 0.15]  # [m] in front of the arm, 0.12 m below its shoulder (z = 0.267 m)
  rpy: [0.0, 0.0, 0.0]

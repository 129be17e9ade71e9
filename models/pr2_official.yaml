# The paper's task on the official PR2 description (pr2_description, as shipped by the
# example-robot-data package: pip install -e '.[robots]'), with its meshes.
#   redres trace --config models/pr2_official.yaml
# W is base_link, as in our own model (pr2_left_arm.urdf); the torso lift is held at
# 0.0 m and every other joint off the left arm (head, right arm, grippers, casters) at 0,
# so the plate, the tool and the start posture are our default's, unchanged.
# (Any key not given here keeps its default; see `redres config`.)
arm:
  model: package://example-robot-data/robots/pr2_description/urdf/pr2.urdf
  # The description's URIs say example-robot-data; its package.xml says
  # example_robot_descriptions: only this map resolves them.
  packages: {example-robot-data: "pip:example-robot-data"}
  base_frame: base_link
  end_effector_frame: l_gripper_tool_frame
  locked_positions: {torso_lift_joint: 0.0}  # [m] torso fully down, as in our model

# The Panda on Drake's LCM driver interface (drake-franka-driver's messages):
#   redres robot-sim --config models/panda_lcm.yaml      (a simulated Panda on the bus)
#   redres drive --config models/panda_lcm.yaml --duration 20 --out results/drive
# The arm, its tool and its acceleration and jerk limits as in models/panda.yaml (the
# panda_description of example-robot-data: pip install -e '.[robots]').
arm:
  model: package://example-robot-data/robots/panda_description/urdf/panda.urdf
  packages: {example-robot-data: "pip:example-robot-data"}
  end_effector_frame: panda_hand_tcp
  tool: {xyz: [0.0, 0.0, 0.05], rpy: [3.141592653589793, 0.0, 0.0]}
  initial_positions: auto  # robot-sim's start; drive starts where the robot is
plate:
  xyz: [0.5, 0.0, 0.2]
  rpy: [0.0, 0.0, 0.0]
controller:
  # Franka's published limits, joints 1 to 7 (see models/panda.yaml) [rad/s^2], [rad/s^3]
  joint_acceleration_limit: [15.0, 7.5, 10.0, 12.5, 15.0, 20.0, 20.0]
  joint_jerk_limit: [7500.0, 3750.0, 5000.0, 6250.0, 7500.0, 10000.0, 10000.0]
hardware:
  driver: panda
  lcm_url: "udpm://239.241.129.92:20185?ttl=0"  # ttl=0: nothing leaves this host
  status_channel: PANDA_STATUS
  command_channel: PANDA_COMMAND
  expire_s: 0.05  # stricter than drake-franka-driver's --expire_sec default, 0.1 s; start it with --expire_sec=0.05 to match
  rate_hz: 200.0

# A ball sweeps down through the elbow's path while the tool traces the curve
# (feed-forward on): the redundancy dodges it, the tool keeps tracing.
#   redres trace --config models/obstacle_demo.yaml
# The PR2 model and the paper's task of the defaults; the elbow sits near
# (0.25, 0.565, 0.62) m in W at the start. The ball (radius 0.05 m) oscillates about
# (0.25, 0.565, 0.82) m with an amplitude of 0.12 m along -z at 1.5 rad/s: its lowest
# point, 0.70 m, overlaps the elbow's cylinder (radius 0.055 m) by 2.5 cm when the arm
# does not move out of the way.
obstacles:
  - name: ball
    shape: sphere
    size: [0.05]                # [m] radius
    xyz: [0.25, 0.565, 0.82]    # [m] rest pose in W
    rpy: [0.0, 0.0, 0.0]
    motion: {xyz: [0.0, 0.0, -0.12], rpy: [0.0, 0.0, 0.0], omega: 1.5}
controller:
  feedforward: true
  collision:
    enabled: true
    influence_distance: 0.10    # [m]
    safety_distance: 0.02       # [m]
    gain: 5.0                   # [1/s] (a 0.2 s time constant: it closes in to within 1 mm)
    self_collision: false
simulation:
  duration: 10.0
  settle_time: 1.0

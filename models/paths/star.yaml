# A five-pointed star, traced twice round (models/paths/star.svg, element "star"):
#   redres trace --config models/paths/star.yaml
path:
  file: star.svg
  element: star
  scale: 0.001
  speed: 0.01             # [m/s]
  max_acceleration: 0.05  # [m/s^2]
  closed: true
  laps: 2
arm:
  initial_positions: auto
controller:
  feedforward: true       # v_WC added to the tracking row: no lag of speed / k1 (2 mm)

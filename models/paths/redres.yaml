# The project's name traced in single strokes on the plate (models/paths/redres.svg):
#   redres trace --config models/paths/redres.yaml
# The run lasts one traversal of the path (simulation.duration unset: 49.1 s).
path:
  file: redres.svg        # beside this file (or the installed copy)
  scale: 0.001            # the SVG is in mm
  speed: 0.01             # [m/s]
  max_acceleration: 0.05  # [m/s^2]
  center: true            # the word's bounding box centred on the plate's origin
arm:
  initial_positions: auto # the tool starts on the path's first point
controller:
  feedforward: true       # v_WC added to the tracking row: no lag of speed / k1 (2 mm)

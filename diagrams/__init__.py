"""Drake diagrams wiring the systems with a MultibodyPlant arm, and the ``redres`` CLI."""

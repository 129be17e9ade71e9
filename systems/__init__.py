"""Pure numpy kinematics and measures, and the Drake LeafSystems built on them."""

"""Arm descriptions and run configurations shipped with redres (``redres.models``).

Files (found with ``importlib.resources``, so a regular wheel install works too):
  * ``pr2_left_arm.urdf`` -- the PR2 left arm of the paper (torso fixed at 0.0 m lift).
  * ``iiwa14_like.urdf``, ``iiwa14_like.yaml`` -- a KUKA LBR iiwa 14-like arm, built
    differently on purpose, and its run configuration.
"""

from importlib import resources
from pathlib import Path

__all__ = ["IIWA14_LIKE", "PR2_LEFT_ARM", "model_path"]


def model_path(name: str) -> Path:
    """The path of the file ``name`` shipped in this package."""
    return Path(str(resources.files(__name__).joinpath(name)))


PR2_LEFT_ARM = model_path("pr2_left_arm.urdf")
IIWA14_LIKE = model_path("iiwa14_like.urdf")

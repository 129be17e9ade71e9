"""Arm descriptions written for this project (URDF), installed with the package.

Files:
  * ``pr2_left_arm.urdf`` -- the PR2 left arm of the paper (torso fixed at 0.0 m lift).
  * ``iiwa14_like.urdf`` -- a KUKA LBR iiwa 14-like arm, built differently on purpose.
"""

from pathlib import Path

MODELS_DIR = Path(__file__).resolve().parent


def model_path(name: str) -> Path:
    """Returns the absolute path of the model file ``name`` shipped in this package."""
    return MODELS_DIR / name


PR2_LEFT_ARM = model_path("pr2_left_arm.urdf")
IIWA14_LIKE = model_path("iiwa14_like.urdf")

"""Camera calibration for trackkit: camera model, boards, intrinsics, extrinsics, drone ground map, files.

Heavier modules are imported on use: ``calibration.intrinsics``, ``calibration.extrinsics``,
``calibration.drone``, ``calibration.files``, ``calibration.session``, ``calibration.synthetic``.
"""

from calibration.board import Board, BoardDetection
from calibration.camera import Camera, rodrigues, rotation_matrix

__all__ = ["Board", "BoardDetection", "Camera", "rodrigues", "rotation_matrix"]

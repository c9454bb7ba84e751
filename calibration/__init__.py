"""Camera calibration for trackkit: camera model, boards, intrinsics, extrinsics, drone ground map."""

from calibration.camera import Camera, rodrigues, rotation_matrix

__all__ = ["Camera", "rodrigues", "rotation_matrix"]

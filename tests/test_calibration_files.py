"""cameras.toml: exact round trip, aniposelib compatibility, OpenCV YAML import."""

import numpy as np
import pytest
from aniposelib.cameras import CameraGroup

from calibration import Camera
from calibration.files import CameraRecord, load_camera_records, load_cameras, load_opencv_yaml, save_cameras

K = np.array([[812.3456789, 0.0, 481.25], [0.0, 809.1, 270.7], [0.0, 0.0, 1.0]])


def cameras():
    rng = np.random.default_rng(4)
    std = Camera.look_at("side", "side", (960, 540), K, rng.normal(0, 0.05, 5), False, (0.6, -2.0, 1.5), (0.4, 0.3, 0.0),
                         model='GoPro "11" 2.7K linear')
    fish = Camera.look_at("ground", "ground", (960, 540), K, rng.normal(0, 0.02, 4), True, (-1.0, 1.0, 0.2), (1.0, 0.0, 1.0))
    return std, fish


def test_round_trip_is_exact_and_keeps_extras(tmp_path):
    std, fish = cameras()
    path = save_cameras(tmp_path / "cameras.toml", [CameraRecord(std, {"rms_px": 0.123456789, "per_view_errors": [0.1, 0.2],
                                                                       "skipped": float("nan")}), fish], {"session": "s1"})
    records, metadata = load_camera_records(path)
    assert metadata["session"] == "s1"
    for original in (std, fish):
        loaded = records[original.name].camera
        for attr in ("K", "dist", "rvec", "tvec"):
            assert np.array_equal(getattr(loaded, attr), getattr(original, attr))
        assert (loaded.size, loaded.fisheye, loaded.role, loaded.model) == (original.size, original.fisheye, original.role, original.model)
    assert records["side"].extras["rms_px"] == 0.123456789
    assert "skipped" not in records["side"].extras
    text = path.read_text()
    assert "matrix = [[812.3456789, 0.0, 481.25]" in text  # one line per key: readable


def test_aniposelib_loads_and_projects_the_same(tmp_path):
    std, fish = cameras()
    path = save_cameras(tmp_path / "cameras.toml", [std, fish])
    group = CameraGroup.load(str(path))
    ours = load_cameras(path)
    points = np.random.default_rng(1).uniform([-0.5, 0.0, 0.2], [1.5, 1.0, 1.5], size=(50, 3))
    assert sorted(c.get_name() for c in group.cameras) == ["ground", "side"]
    for camera in group.cameras:
        mine = ours[camera.get_name()]
        assert type(camera).__name__ == ("FisheyeCamera" if mine.fisheye else "Camera")
        np.testing.assert_allclose(camera.project(points).reshape(-1, 2), mine.project(points), atol=1e-9)


def test_bad_files_name_file_and_key(tmp_path):
    path = tmp_path / "cameras.toml"
    path.write_text('[side]\nname = "side"\nsize = [10, 10]\n')
    with pytest.raises(ValueError, match=r"cameras.toml \[side\]: missing key 'matrix'"):
        load_cameras(path)
    with pytest.raises(ValueError, match="reserved"):
        save_cameras(tmp_path / "x.toml", [Camera("metadata", "side", (10, 10), K)])


def test_opencv_yaml_import(tmp_path):
    import cv2

    std, _ = cameras()
    path = tmp_path / "calib.yaml"
    fs = cv2.FileStorage(str(path), cv2.FILE_STORAGE_WRITE)
    fs.write("image_width", 960)
    fs.write("image_height", 540)
    fs.write("camera_matrix", std.K)
    fs.write("distortion_coefficients", std.dist.reshape(1, 5))
    fs.release()
    camera = load_opencv_yaml(path, name="side", role="side")
    assert camera.size == (960, 540) and not camera.fisheye
    np.testing.assert_allclose(camera.K, std.K)
    np.testing.assert_allclose(camera.dist, std.dist)
    path.write_text("%YAML:1.0\n---\nimage_width: 10\n")
    with pytest.raises(ValueError, match="no camera matrix"):
        load_opencv_yaml(path)

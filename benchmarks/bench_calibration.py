"""Calibration accuracy at the real cameras' sizes, on rendered footage; prints JSON.

Targets (issue "calibration: cameras that share no view"):
- intrinsics: focal length and principal point within 0.5 %, RMS reprojection <= 0.3 px;
- near camera pose from a board on the ground: position within 1 cm, orientation within 0.2 deg;
- drone ground mapping within 5 cm at the field's edges over a 10 s drifting clip;
- a board video with no board gives a clear error.

Usage: python benchmarks/bench_calibration.py [--quick] [--out DIR]
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from calibration import Camera  # noqa: E402
from calibration import synthetic as syn  # noqa: E402
from calibration.board import Board  # noqa: E402
from calibration.drone import GroundControlPoint, drone_ground_map  # noqa: E402
from calibration.extrinsics import extrinsics_from_board, orientation_error_deg  # noqa: E402
from calibration.intrinsics import calibrate_intrinsics  # noqa: E402


def near_camera(lens: str, size: tuple[int, int]) -> Camera:
    w, h = size
    s = w / 2704
    if lens == "fisheye":
        K = np.array([[1180.0 * s, 0, w / 2 + 6.0 * s], [0, 1183.0 * s, h / 2 - 4.0 * s], [0, 0, 1]])
        dist = [0.045, -0.012, 0.004, -0.0008]
    else:
        K = np.array([[1650.0 * s, 0, w / 2 + 9.0 * s], [0, 1655.0 * s, h / 2 - 5.0 * s], [0, 0, 1]])
        dist = [-0.26, 0.09, 0.0008, -0.0004, -0.014]
    return Camera("side", "side", size, K, dist, lens == "fisheye")


def bench_intrinsics(work: Path, lens: str, size: tuple[int, int], rng: np.random.Generator, views: int) -> tuple[dict, Camera]:
    truth = near_camera(lens, size)
    board = Board("charuco", 11, 8, 0.06, 0.045, "5X5_100")
    poses = syn.random_board_poses(truth, board, views, rng)
    path = work / f"intrinsics_{lens}.mp4"
    t0 = time.perf_counter()
    syn.render_board_video(truth, board, syn.hold_poses(poses, 3), path, fps=240, rng=rng, noise=2.0, blur=0.8,
                           bitrate=60_000_000 * size[0] // 2704, crf=None)
    t1 = time.perf_counter()
    result = calibrate_intrinsics(path, board, name="side", role="side", lens=lens)
    t2 = time.perf_counter()
    out = {"lens": lens, "size": list(size), "frames": 3 * views, "status": result.status, "reason": result.reason,
           "render_s": round(t1 - t0, 1), "calibrate_s": round(t2 - t1, 1)}
    if result.ok:
        got, want = result.camera.K, truth.K
        out.update(
            rms_px=round(result.rms_px, 4), views_used=result.views_used, coverage=result.coverage,
            fx_err_pct=round(100 * (got[0, 0] / want[0, 0] - 1), 4), fy_err_pct=round(100 * (got[1, 1] / want[1, 1] - 1), 4),
            cx_err_pct=round(100 * (got[0, 2] / want[0, 2] - 1), 4), cy_err_pct=round(100 * (got[1, 2] / want[1, 2] - 1), 4),
            warnings=list(result.warnings),
        )
        errs = [abs(out[k]) for k in ("fx_err_pct", "fy_err_pct", "cx_err_pct", "cy_err_pct")]
        out["meets_target"] = bool(max(errs) <= 0.5 and result.rms_px <= 0.3)
    return out, (result.camera if result.ok else truth)


def bench_extrinsics(work: Path, calibrated: Camera, truth_lens: Camera, rng: np.random.Generator) -> dict:
    board = Board("charuco", 7, 5, 0.15, 0.11, "4X4_50")  # 1.05 m x 0.75 m, large markers for a grazing view
    # side camera 3.5 m from the throw line, 1.6 m high, looking at the release area; the board lies
    # flat on the ground at the release point aligned with the field axes
    truth = Camera.look_at("side", "side", truth_lens.size, truth_lens.K, truth_lens.dist, truth_lens.fisheye,
                           position=(0.6, -3.5, 1.6), target=(0.5, 0.4, 0.3))
    pose = syn.board_pose_in_field(truth, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
    path = work / "extrinsics.mp4"
    syn.render_board_video(truth, board, [pose] * 24, path, fps=240, rng=rng, noise=2.0, blur=0.8, bitrate=40_000_000, crf=None)
    out: dict = {}
    for label, camera in (("calibrated_intrinsics", calibrated), ("true_intrinsics", truth_lens)):
        result = extrinsics_from_board(camera.with_pose(np.zeros(3), np.zeros(3)), path, board, (0, 0, 0), (0, 0, 0))
        if not result.ok:
            out[label] = {"status": result.status, "reason": result.reason}
            continue
        position_err = float(np.linalg.norm(np.array(result.position) - truth.center))
        angle_err = orientation_error_deg(result.camera, truth)
        out[label] = {"status": "ok", "distance_to_board_m": round(float(np.linalg.norm(truth.center - [0.525, 0.375, 0])), 2),
                      "position_err_m": round(position_err, 4), "orientation_err_deg": round(angle_err, 4),
                      "rms_px": round(result.rms_px, 3), "corners": result.points_used,
                      "meets_target": bool(position_err <= 0.01 and angle_err <= 0.2)}
    return out


def bench_drone(work: Path, rng: np.random.Generator, size: tuple[int, int], seconds: float, fps: float) -> dict:
    w, h = size
    fx = 2800.0 * w / 3840
    K = np.array([[fx, 0, w / 2 + 5], [0, fx, h / 2 - 3], [0, 0, 1]])
    altitude = 100.0
    drone = Camera.look_at("drone", "drone", size, K, [-0.04, 0.008, 0, 0, 0], False, (50.0, 0.0, altitude), (50.0, 0.0, 0.0),
                           up=(1, 0, 0))
    half_x, half_y = h / fx * altitude / 2, w / fx * altitude / 2  # image up = field +x
    spots = [(50 + fx_ * 0.85 * half_x, fy_ * 0.85 * half_y) for fx_ in (-1, 0, 1) for fy_ in (-1, 1)]
    spots += [(50 + 0.3 * half_x, 0.35 * half_y), (0.0, 0.0)]
    cones = [syn.Cone(f"cone{i}", float(x), float(y), radius=0.15) for i, (x, y) in enumerate(spots)]
    t0 = time.perf_counter()
    scene = syn.make_ground_scene(cones, (50 - 1.4 * half_y, -1.4 * half_y, 2.8 * half_y), rng, meters_per_px=0.04)
    frames = int(round(seconds * fps))
    poses = syn.drifting_drone_cameras(drone, frames, fps, rng, drift_mps=0.5, yaw_dps=1.0, tilt_deg=0.5)
    path = work / "drone.mp4"
    syn.write_video(syn.render_drone_frames(poses, scene, rng=rng), path, fps=fps, bitrate=40_000_000, crf=None)
    t1 = time.perf_counter()
    gcps = [GroundControlPoint(c.name, c.x, c.y) for c in cones]
    result = drone_ground_map(path, gcps, camera=drone.with_pose(np.zeros(3), np.zeros(3)), height=altitude)
    t2 = time.perf_counter()
    out = {"size": list(size), "frames": frames, "fps": fps, "altitude_m": altitude, "ground_m_per_px": round(altitude / fx, 4),
           "status": result.status, "reason": result.reason, "render_s": round(t1 - t0, 1), "map_s": round(t2 - t1, 1)}
    if not result.ok:
        return out
    # "edges": pixels within 3 % of the image border, every 10th frame, on the ground and 1.5 m up
    u = np.linspace(0.01 * w, 0.99 * w, 25)
    v = np.linspace(0.01 * h, 0.99 * h, 15)
    border = np.array([(x, y) for x in u for y in v if min(x, w - x) < 0.03 * w or min(y, h - y) < 0.03 * h])
    errors = {0.0: [], 1.5: []}
    for k in range(0, frames, 10):
        for height in errors:
            truth = poses[k].intersect_plane(border, (0, 0, height), (0, 0, 1))[:, :2]
            errors[height].append(np.linalg.norm(result.ground_map.pixel_to_field(k, border, height=height) - truth, axis=1))
    e0, e15 = np.concatenate(errors[0.0]), np.concatenate(errors[1.5])
    out.update(
        gcp_used=len(result.gcp_used), gcp_rms_m=round(result.gcp_rms_m, 4),
        edge_err_max_m=round(float(e0.max()), 4), edge_err_p95_m=round(float(np.percentile(e0, 95)), 4),
        edge_err_max_h1p5_m=round(float(e15.max()), 4), registered_frames=int(result.registration.registered.sum()),
        min_inliers=int(result.registration.inliers[1:].min()),
        drift_m=round(float(np.linalg.norm(poses[-1].center - poses[0].center)), 2),
        meets_target=bool(e0.max() <= 0.05 and e15.max() <= 0.05), warnings=list(result.warnings),
    )
    return out


def bench_no_board(work: Path, rng: np.random.Generator) -> dict:
    path = work / "no_board.mp4"
    syn.write_video([np.clip(rng.normal(110, 15, (540, 960)), 0, 255).astype(np.uint8)] * 20, path)
    result = calibrate_intrinsics(path, Board())
    corrupt = work / "corrupt.mp4"
    corrupt.write_bytes(b"\x00" * 4096)
    broken = calibrate_intrinsics(corrupt, Board())
    return {"no_board": {"status": result.status, "reason": result.reason},
            "corrupt": {"status": broken.status, "reason": broken.reason}}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="half-size frames and a 3 s drone clip")
    parser.add_argument("--out", type=Path, default=None, help="keep the rendered footage in this folder")
    args = parser.parse_args()
    rng = np.random.default_rng(2024)
    near = (1352, 760) if args.quick else (2704, 1520)
    drone_size = (1920, 1080) if args.quick else (3840, 2160)
    seconds = 3.0 if args.quick else 10.0
    with tempfile.TemporaryDirectory() as tmp:
        work = args.out or Path(tmp)
        work.mkdir(parents=True, exist_ok=True)
        report: dict = {"benchmark": "calibration", "quick": args.quick}
        standard, calibrated = bench_intrinsics(work, "standard", near, rng, 40)
        report["intrinsics_standard"] = standard
        report["intrinsics_fisheye"], _ = bench_intrinsics(work, "fisheye", near, rng, 40)
        report["extrinsics_board_on_ground"] = bench_extrinsics(work, calibrated, near_camera("standard", near), rng)
        report["drone"] = bench_drone(work, rng, drone_size, seconds, 30.0)
        report["failures"] = bench_no_board(work, rng)
    print(json.dumps(report, indent=2))


if __name__ == "__main__":
    main()

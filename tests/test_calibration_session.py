"""End to end: a rendered session folder -> calibrate_session -> cameras.toml and the report."""

import numpy as np
import pytest

from calibration import Camera
from calibration.board import Board
from calibration.files import load_cameras, save_cameras
from calibration.session import load_calibration_config
from calibration import synthetic as syn
from trackkit.calibrate import calibrate_session, format_report, main_calibrate

BOARD = Board("charuco", 9, 6, 0.1, 0.075, "5X5_100")
K = np.array([[800.0, 0.0, 482.0], [0.0, 803.0, 268.0], [0.0, 0.0, 1.0]])
DIST = [-0.25, 0.08, 0.001, -0.0005, -0.01]

BOARD_TOML = """
[board]
type = "charuco"
squares_x = 9
squares_y = 6
square_length = 0.1
marker_length = 0.075
dictionary = "5X5_100"
"""


def write(path, text):
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text)


@pytest.mark.slow
def test_session_calibrates_writes_cameras_toml_and_reports(tmp_path):
    rng = np.random.default_rng(5)
    session = tmp_path / "session01"
    back = Camera.look_at("back", "back", (960, 540), K, DIST, False, position=(0.6, -2.0, 1.5), target=(0.45, 0.3, 0.0))
    side = Camera.look_at("side", "side", (960, 540), K, DIST, False, position=(2.0, -6.0, 1.2), target=(2.0, 0.0, 1.0))
    syn.render_board_video(back, BOARD, syn.hold_poses(syn.random_board_poses(back, BOARD, 24, rng), 2),
                           session / "calibration/back_intrinsics.mp4", rng=rng)
    syn.render_board_video(back, BOARD, [syn.board_pose_in_field(back, (0, 0, 0))] * 5,
                           session / "calibration/back_extrinsics.mp4", rng=rng)
    # side: intrinsics reused from an earlier file, pose from surveyed points
    drone = Camera.look_at("drone", "drone", (960, 540), K, DIST, False, (30.0, 0.0, 40.0), (30.0, 0.0, 0.0), up=(1, 0, 0))
    save_cameras(tmp_path / "earlier.toml", [side.with_pose(np.zeros(3), np.zeros(3)).replace(model="cam A"),
                                             drone.with_pose(np.zeros(3), np.zeros(3))])
    spots = [(20.0, -20.0), (20.0, 20.0), (30.0, -20.0), (30.0, 20.0), (40.0, -18.0), (40.0, 21.0), (34.0, 5.0)]
    cones = [syn.Cone(f"c{i}", x, y, radius=0.3) for i, (x, y) in enumerate(spots)]
    ground = syn.make_ground_scene(cones, (0.0, -30.0, 60.0), rng, meters_per_px=0.05)
    syn.write_video([syn.render_ground_frame(drone, ground, rng=rng)], session / "calibration/drone_ground.mp4")
    gcp_toml = "".join(f"\n[[ground_control]]\nname = '{c.name}'\nx = {c.x}\ny = {c.y}\n" for c in cones)
    field = [[1, 0, 0], [3, 0, 0], [3, 1.5, 0], [1, 1.5, 2.0], [2, 0.5, 1.0]]
    pixels = side.project(np.array(field, float))
    points = ", ".join(f"{{field = {f}, pixel = [{float(p[0])!r}, {float(p[1])!r}]}}" for f, p in zip(field, pixels))
    write(session / "session.toml", BOARD_TOML + f"""
[cameras.back]
role = "back"
lens = "standard"
intrinsics = "calibration/back_intrinsics.mp4"
extrinsics = {{board = "calibration/back_extrinsics.mp4", board_origin = [0.0, 0.0, 0.0], board_rotation_deg = [0.0, 0.0, 0.0]}}

[cameras.side]
role = "side"
model = "cam A"
reuse = "{tmp_path / 'earlier.toml'}"
scene_points = [{points}]

[cameras.drone]
role = "drone"
reuse = "{tmp_path / 'earlier.toml'}"
height = 40.0
""" + gcp_toml)
    config = load_calibration_config(session)
    assert set(config.cameras) == {"back", "side", "drone"} and config.board == BOARD and len(config.ground_control) == 7
    report = calibrate_session(session)
    assert report.ok, format_report(report)
    cameras = load_cameras(session / "calibration/cameras.toml")
    assert np.linalg.norm(cameras["back"].center - back.center) < 0.01
    assert np.linalg.norm(cameras["side"].center - side.center) < 0.01
    assert np.linalg.norm(cameras["drone"].center - drone.center) < 0.3
    table = format_report(report)
    assert "back" in table and "side" in table and "wrote" in table
    # the lens terms fitted: back's from its footage; side's reused from a file that does not say
    terms = {c.name: c.distortion_terms for c in report.cameras}
    assert terms["back"] in (4, 5) and terms["side"] == 0 and "lens terms" in table
    assert main_calibrate(session) == 0


def test_session_with_a_bad_video_fails_and_writes_nothing(tmp_path):
    session = tmp_path / "s"
    rng = np.random.default_rng(0)
    syn.write_video([np.clip(rng.normal(100, 10, (240, 320)), 0, 255).astype(np.uint8)] * 4,
                    session / "calibration/back_intrinsics.mp4")
    write(session / "calibration/side_intrinsics.mp4", "not a video")
    write(session / "session.toml", BOARD_TOML + """
[cameras.back]
intrinsics = "calibration/back_intrinsics.mp4"
scene_points = []

[cameras.side]
intrinsics = "calibration/side_intrinsics.mp4"
""")
    report = calibrate_session(session)
    assert not report.ok and report.output is None
    assert not (session / "calibration/cameras.toml").exists()
    reasons = {c.name: c.reason for c in report.failed}
    assert "board never found" in reasons["back"]
    assert "cannot read the footage" in reasons["side"]
    text = format_report(report)
    assert "FAILED back" in text and "FAILED side" in text
    assert main_calibrate(session) == 1


@pytest.mark.parametrize(
    "body, message",
    [
        ("[cameras.back]\nrole = 'top'\n", r"cameras.back.role"),
        ("[cameras.back]\nlens = 'wide'\n", r"cameras.back.lens"),
        ("[cameras.back]\ndistortion = 'k3'\n", r"cameras.back.distortion: expected one of \('auto', 'full'\)"),
        ("[board]\ntype = 'charuco'\nsquares_x = 9\n", r"board.squares_y"),
        ("[cameras.back]\nintrinsics = 'a.mp4'\n", r"board: missing"),
        ("[[ground_control]]\nname = 'c1'\nx = 1.0\n", r"ground_control\[0\].y"),
        ("[cameras.side]\nscene_points = [{field = [1, 2], pixel = [3, 4]}]\n", r"scene_points\[0\].field"),
    ],
)
def test_config_errors_name_the_key(tmp_path, body, message):
    write(tmp_path / "session.toml", body)
    with pytest.raises(ValueError, match=message):
        load_calibration_config(tmp_path)


def test_distortion_setting_is_read_per_camera(tmp_path):
    write(tmp_path / "session.toml", "[cameras.back]\ndistortion = 'full'\n[cameras.side]\n")
    config = load_calibration_config(tmp_path)
    assert config.cameras["back"].distortion == "full" and config.cameras["side"].distortion == "auto"


def test_calibrate_session_passes_the_distortion_setting(tmp_path, monkeypatch):
    import trackkit.calibrate
    from calibration.intrinsics import IntrinsicsResult

    write(tmp_path / "calibration/back_intrinsics.mp4", "not read: calibrate_intrinsics is replaced")
    write(tmp_path / "session.toml", BOARD_TOML + "[cameras.back]\nintrinsics = 'calibration/back_intrinsics.mp4'\n"
          "distortion = 'full'\nscene_points = []\n")
    seen = {}

    def recorder(source, board, **kwargs):
        seen.update(kwargs)
        return IntrinsicsResult(status="failed", reason="recorded")

    monkeypatch.setattr(trackkit.calibrate, "calibrate_intrinsics", recorder)
    report = calibrate_session(tmp_path)
    assert seen["distortion"] == "full"
    assert report.cameras[0].status == "failed" and "recorded" in report.cameras[0].reason

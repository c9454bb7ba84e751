"""trackkit.drone_path against synthetic drone clips whose disc path is known.

The clip: a textured ground with cones seen by a slowly drifting, yawing drone 100 m up (the
ground is a plane, so every frame is an exact homography warp of one orthographic ground image),
a simulated throw drawn as a small coloured disc with its shadow, a moving "thrower" blob at the
release point as a distractor, and the disc resting on the grass after landing.
"""

from __future__ import annotations

import math
import os

import cv2
import numpy as np
import pytest

from calibration.camera import Camera
from calibration.drone import DroneGroundMap
from calibration.synthetic import drifting_drone_cameras, grass_texture
from simcore import ReleaseParameters, Wind, load_disc, simulate
from trackkit.drone_path import (DroneTrackSettings, _ArrayPicture, _DiscTracker, _along_curve, _landing_curve,
                                 ShapeNuisance, detect_blobs, release_from_shape, release_from_track, residual_score,
                                 track_drone_path)

W, H = 1280, 720
FOCAL = 1430.0  # ~7 cm per pixel on the ground from 100 m: the disc is ~3 px wide
FPS = 30.0
EXTENT = (-25.0, -45.0, 130.0)  # x_min, y_min, size of the ground texture, m
TEXTURE_MPP = 0.05


def _ground_to_pixel(camera: Camera) -> np.ndarray:
    """Homography field (x, y, 1) on z = 0 -> pixel (no distortion)."""
    R, t = camera.R, camera.tvec
    return camera.K @ np.column_stack([R[:, 0], R[:, 1], t])


def _blend_circle(image: np.ndarray, centre, radius: float, colour, *, darken: float = 0.45) -> None:
    """Anti-aliased filled circle (pixels) blended into a uint8 image in place; ``colour=None`` darkens (a shadow)."""
    reach = int(math.ceil(radius + 2))
    x0, y0 = int(centre[0]) - reach, int(centre[1]) - reach
    x1, y1 = x0 + 2 * reach + 2, y0 + 2 * reach + 2
    if x1 <= 0 or y1 <= 0 or x0 >= image.shape[1] or y0 >= image.shape[0]:
        return
    cx0, cy0, cx1, cy1 = max(x0, 0), max(y0, 0), min(x1, image.shape[1]), min(y1, image.shape[0])
    yy, xx = np.mgrid[cy0:cy1, cx0:cx1]
    # coverage of each pixel by the circle, 4x4 supersampled
    offsets = (np.arange(4) + 0.5) / 4 - 0.5
    cover = np.zeros(yy.shape, np.float32)
    for dy in offsets:
        for dx in offsets:
            cover += ((xx + dx - centre[0]) ** 2 + (yy + dy - centre[1]) ** 2 <= radius**2)
    alpha = (cover / 16.0)[..., None]
    patch = image[cy0:cy1, cx0:cx1].astype(np.float32)
    if colour is None:
        blended = patch * (1 - darken * alpha)
    else:
        blended = patch * (1 - alpha) + np.array(colour, np.float32) * alpha
    image[cy0:cy1, cx0:cx1] = np.clip(np.round(blended), 0, 255).astype(image.dtype)


def make_clip(seed: int = 0, *, frames: int = 150, release_time: float = 0.71, disc_colour=(40, 70, 235),
              hide: tuple[int, int] | None = None, speed: float = 21.0, yaw_deg: float = 4.0,
              ghost: tuple[int, int] | None = None, b_frames: frozenset[int] = frozenset(), b_shift_px: float = 0.0):
    """Render a drone clip of a throw.

    ``ghost = (g, n)`` draws the disc's picture of frame ``g`` in frames ``g .. g + n`` at its
    frame-``g`` position, hidden or not (a low-bitrate encoder's copy of a keyframe's block while
    the disc flies on). In ``b_frames`` the flying disc is drawn ``b_shift_px`` px off along x (the
    encoder moved it with a reference block); the landed disc is not moved.

    Returns
    -------
    images : list of (H, W, 3) uint8 BGR
    pts : (F,) s
    cameras : list of Camera (one per frame)
    truth : simcore.Trajectory (s since release)
    release_time : float, s on the clip's clock
    """
    rng = np.random.default_rng(seed)
    x_min, y_min, size = EXTENT
    n = int(round(size / TEXTURE_MPP))
    texture = grass_texture(n, rng)
    tex_to_field = np.array([[TEXTURE_MPP, 0, x_min + 0.5 * TEXTURE_MPP],
                             [0, -TEXTURE_MPP, y_min + size - 0.5 * TEXTURE_MPP], [0, 0, 1]])
    for cx, cy in ((0.0, 12.0), (70.0, 18.0), (70.0, -18.0), (5.0, -14.0), (40.0, 22.0)):
        u, v = np.linalg.solve(tex_to_field, [cx, cy, 1.0])[:2]
        cv2.circle(texture, (int(round(u * 16)), int(round(v * 16))), int(0.15 / TEXTURE_MPP * 16), (0, 110, 250), -1,
                   cv2.LINE_AA, shift=4)
    K = np.array([[FOCAL, 0, (W - 1) / 2], [0, FOCAL, (H - 1) / 2], [0, 0, 1]])
    base = Camera.look_at("drone", "drone", (W, H), K, np.zeros(5), False, position=(38.0, 1.0, 100.0),
                          target=(38.0, 1.0, 0.0), up=(0.0, 1.0, 0.0))
    cameras = drifting_drone_cameras(base, frames, FPS, rng, drift_mps=0.3, yaw_dps=0.8, tilt_deg=0.3)
    release = ReleaseParameters.from_degrees(speed=speed, spin=110, pitch=12, roll=15, nose=0, yaw=yaw_deg,
                                             release_height=1.5)
    truth = simulate(load_disc("dd2"), release, Wind.from_degrees(2.0, 10.0), output_dt=1 / 480)
    sun = np.array([0.5, -0.4, 0.77])
    sun /= np.linalg.norm(sun)
    pts = np.arange(frames) / FPS
    # the lens: a light blur of the ground texture (a real lens does not resolve 5 cm grass blades)
    texture = cv2.GaussianBlur(texture, (0, 0), 0.8)
    # sensor noise: a few fixed patterns cycled (7 is prime to the tracker's reference offsets)
    noise = [np.round(rng.normal(0, 1.5, (H, W, 3))).astype(np.int16) for _ in range(7)]
    images = []
    for k, (camera, t) in enumerate(zip(cameras, pts)):
        P = _ground_to_pixel(camera) @ tex_to_field
        image = cv2.warpPerspective(texture, P, (W, H), flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_REFLECT)
        tau = t - release_time
        # the thrower: a grey body and a swinging arm at the release point
        arm = 0.8 * np.array([math.cos(6 * t), math.sin(6 * t)])
        for point, radius, colour in (((-0.2, 0.1, 1.2), 0.35, (90, 90, 100)), ((arm[0], arm[1], 1.3), 0.15, (60, 80, 140))):
            _blend_circle(image, camera.project(np.array([point]))[0], radius * FOCAL / 100, colour)
        if tau < 0:
            disc = np.array([arm[0], arm[1], 1.4])
        elif tau <= truth.flight_time:
            disc = truth.sample([tau]).position[0]
        else:
            disc = np.array([*truth.landing_point, 0.0])
        visible = not (hide is not None and hide[0] <= k < hide[1])
        # shadow: the disc projected along the sun onto the ground, darkening the grass
        shadow = disc - sun * disc[2] / sun[2]
        shadow[2] = 0.0
        for point, colour in ((shadow, None), (disc, disc_colour)):
            depth = camera.to_camera(point[None])[0, 2]
            if colour is not None and not visible:
                continue
            centre = camera.project(point[None])[0]
            if colour is not None and k in b_frames and tau <= truth.flight_time:
                centre = centre + [b_shift_px, 0.0]
            _blend_circle(image, centre, 0.105 * FOCAL / depth, colour, darken=0.45)
        if ghost is not None and ghost[0] <= k <= ghost[0] + ghost[1]:
            g_disc = truth.sample([ghost[0] / FPS - release_time]).position[0]
            g_camera = cameras[ghost[0]]
            depth = g_camera.to_camera(g_disc[None])[0, 2]
            _blend_circle(image, g_camera.project(g_disc[None])[0], 0.105 * FOCAL / depth, disc_colour)
        images.append(np.clip(image.astype(np.int16) + noise[k % len(noise)], 0, 255).astype(np.uint8))
    return images, pts, cameras, truth, release_time


def ground_map_of(cameras) -> DroneGroundMap:
    """The exact ground map of the rendered clip (what calibration's registration estimates)."""
    P0 = _ground_to_pixel(cameras[0])
    G = np.linalg.inv(P0)
    stack = np.array([P0 @ np.linalg.inv(_ground_to_pixel(c)) for c in cameras])
    stack /= stack[:, 2:3, 2:3]
    return DroneGroundMap.from_registration(G / G[2, 2], stack, camera=cameras[0])


@pytest.fixture(scope="module")
def clip():
    return make_clip(0)


def _truth_at(truth, tau):
    inside = np.clip(tau, 0.0, truth.flight_time)
    return truth.sample(inside).position


def test_residual_score_ignores_shadows_and_sees_colour():
    rng = np.random.default_rng(1)
    background = rng.uniform(40, 140, (20, 20, 3)).astype(np.float32)
    shadow = background * 0.55
    disc = np.broadcast_to(np.array([40, 70, 235], np.float32), background.shape)
    assert residual_score(shadow, background).max() < 1.5
    assert residual_score(disc, background).min() > 40
    with pytest.raises(ValueError, match="shapes"):
        residual_score(shadow[:, :10], background)


def test_residual_score_is_the_distance_from_the_shadow_model():
    # any image is a + b away from some darkening of the background: the score is the distance
    # of the pixel from the nearest a B + b (a in [0.25, 1], b in [-90, 0]), never more
    rng = np.random.default_rng(4)
    background = rng.uniform(20, 200, (30, 30, 3)).astype(np.float32)
    image = rng.uniform(0, 255, (30, 30, 3)).astype(np.float32)
    score = residual_score(image, background)
    assert score.dtype == np.float32 and score.shape == (30, 30)
    B = background + 1.0
    a_grid, b_grid = np.meshgrid(np.linspace(0.25, 1.0, 61), np.linspace(-90.0, 0.0, 91), indexing="ij")
    model = a_grid[..., None, None, None] * B + b_grid[..., None, None, None]
    nearest = np.sqrt(((image - model) ** 2).sum(axis=-1)).min(axis=(0, 1))
    assert np.all(score <= nearest + 1e-3)
    assert np.all(score >= 0.0) and np.median(nearest - score) < 0.5
    # uint8 input gives the same score as float
    np.testing.assert_allclose(residual_score(image.astype(np.uint8), background.astype(np.uint8)),
                               residual_score(image.astype(np.uint8).astype(np.float32),
                                              background.astype(np.uint8).astype(np.float32)), rtol=1e-6, atol=1e-4)


def test_plane_picture_matches_the_decoders_bgr_in_the_box_it_converts(tmp_path, clip):
    import av

    from trackkit.drone_path import _PlanePicture
    from trackkit.video import VideoWriter, read_frames

    images = clip[0][:3]
    video = tmp_path / "planes.mp4"
    with VideoWriter(video, FPS, crf=18, gop=30) as writer:
        for image in images:
            writer.write(image)
    with read_frames(video, raw=True) as reader:
        frame = next(reader).image
        assert isinstance(frame, av.VideoFrame)
        whole = frame.to_ndarray(format="bgr24").astype(np.float32)
        picture = _PlanePicture(frame)
        box = (101, 57, 340, 203)  # odd corners: the chroma samples of the 2x2 blocks still line up
        part = picture.bgr(box)
        grey = picture.grey()
        reference_grey = cv2.cvtColor(frame.to_ndarray(format="bgr24"), cv2.COLOR_BGR2GRAY).astype(np.float32)
    assert part.shape == (203 - 57, 340 - 101, 3) and part.dtype == np.float32
    difference = np.abs(part - whole[57:203, 101:340])
    # the decoder's own conversion rounds down (about a level darker); colour stays within a few levels
    assert np.median(difference) <= 2.0 and difference.max() <= 6.0
    assert grey.shape == reference_grey.shape and np.abs(grey - reference_grey).mean() < 2.5


def _exp_golomb(data: bytes, bit: int) -> tuple[int, int]:
    """Unsigned exp-Golomb code at ``bit`` of ``data``: (value, next bit)."""
    zeros = 0
    while bit < len(data) * 8 and not (data[bit >> 3] >> (7 - (bit & 7))) & 1:
        zeros += 1
        bit += 1
    bit += 1
    value = 0
    for _ in range(zeros):
        if bit >= len(data) * 8:
            raise ValueError("truncated exp-Golomb code")
        value = (value << 1) | ((data[bit >> 3] >> (7 - (bit & 7))) & 1)
        bit += 1
    return (1 << zeros) - 1 + value, bit


def _slice_header_types(path: str | os.PathLike) -> dict[int, str]:
    """Picture type (``"I"``, ``"P"``, ``"B"``) of every frame of an H.264 video, by frame index,
    read from the packets' slice headers (demuxing only): an oracle independent of the decoder's
    ``pict_type``, which the tracker uses. Other codecs give an empty dict.
    """
    import av

    try:
        container = av.open(str(path))
    except (av.error.FFmpegError, OSError):
        return {}
    try:
        stream = container.streams.video[0]
        if stream.codec_context.name != "h264":
            return {}
        extradata = stream.codec_context.extradata or b""
        length_size = (extradata[4] & 3) + 1 if len(extradata) > 4 and extradata[0] == 1 else None
        if length_size is None:
            return {}
        types: dict[int, str] = {}
        for packet in container.demux(stream):
            if packet.size == 0 or packet.pts is None:
                continue
            data = bytes(packet)
            offset, kind = 0, None
            while offset + length_size < len(data) and kind is None:
                size = int.from_bytes(data[offset:offset + length_size], "big")
                nal = data[offset + length_size:offset + length_size + size]
                offset += length_size + size
                if nal and (nal[0] & 0x1F) in (1, 5):
                    header = nal[1:16].replace(b"\x00\x00\x03", b"\x00\x00")
                    try:
                        _, bit = _exp_golomb(header, 0)
                        slice_type, _ = _exp_golomb(header, bit)
                    except ValueError:
                        break
                    kind = "PBI"[slice_type % 5] if slice_type % 5 < 3 else "?"
            types[int(packet.pts)] = kind or "?"
    except av.error.FFmpegError:
        return {}
    finally:
        container.close()
    return {index: types[pts] for index, pts in enumerate(sorted(types))}


def test_b_frames_known_from_the_decoded_pictures(tmp_path, clip):
    # the tracker takes the picture type from the decoder as the frames pass: the same B-frames
    # as the slice headers say (read by an independent parser in a separate pass over the file)
    from trackkit.drone_path import _is_b_frame, _picture
    from trackkit.video import VideoWriter, read_frames

    video = tmp_path / "types.mp4"
    with VideoWriter(video, FPS, crf=23, gop=30) as writer:
        for image in clip[0][:16]:
            writer.write(image)
    types = _slice_header_types(video)
    with read_frames(video, raw=True) as reader:
        decoded = {f.index: (_is_b_frame(f.image), _picture(f.image).b_frame) for f in reader}
    assert sorted(decoded) == sorted(types) and any(kind == "B" for kind in types.values())
    assert all(decoded[k] == (kind == "B", kind == "B") for k, kind in types.items())


def test_warped_patch_samples_only_a_box_of_the_reference(clip):
    # the reference is converted and sampled in a box around the warped region only: the patch
    # equals a warp of the whole picture, also where the region runs off the image
    from trackkit.drone_path import _ArrayPicture, _Warp

    images, pts, cameras, truth, release_time = clip
    ground_map = ground_map_of(cameras)
    warp = _Warp(ground_map)
    reference = images[10]
    for roi in ((400, 300, 480, 370), (0, 0, 60, 50), (W - 70, H - 40, W, H)):
        x0, y0, x1, y1 = roi
        patch = warp.patch(_ArrayPicture(reference), 18, 10, roi)
        corners = np.array([[x0, y0], [x1, y0], [x1, y1], [x0, y1]], dtype=np.float64)
        in_ref = ground_map.field_to_pixel(10, ground_map.pixel_to_field(18, corners, 0.0))
        M = cv2.getPerspectiveTransform((corners - [x0, y0]).astype(np.float32), in_ref.astype(np.float32))
        whole = cv2.warpPerspective(reference, M, (x1 - x0, y1 - y0), flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP,
                                    borderMode=cv2.BORDER_REPLICATE)
        assert patch.shape == whole.shape
        assert np.abs(patch.astype(int) - whole.astype(int)).max() <= 1


def test_detect_blobs_subpixel_centre():
    score = np.zeros((40, 40), np.float32)
    cv2.circle(score, (int(17.3 * 16), int(21.6 * 16)), int(2.5 * 16), 100.0, -1, cv2.LINE_AA, shift=4)
    score[5, 5] = 100.0  # a single hot pixel
    blobs = detect_blobs(score, 20.0, origin=(100, 200), min_area=3)
    assert len(blobs) == 1
    np.testing.assert_allclose(blobs[0].centre, [117.3, 221.6], atol=0.15)


def test_release_from_track_recovers_time_and_heading():
    rng = np.random.default_rng(2)
    t = 3.0 + np.arange(3, 20) / 30.0
    tau = t - 3.0
    heading = math.radians(-12.0)
    v = 24.0 * (1 - 0.25 * tau)
    xy = np.column_stack([np.cos(heading) * 24 * (tau - 0.125 * tau**2),
                          np.sin(heading) * 24 * (tau - 0.125 * tau**2)]) + rng.normal(0, 0.02, (len(t), 2))
    del v
    rt, rt_unc, h, h_unc, speed = release_from_track(t, xy, np.zeros(2))
    assert rt == pytest.approx(3.0, abs=0.004)
    assert math.degrees(h) == pytest.approx(-12.0, abs=0.3)
    assert speed == pytest.approx(24.0, rel=0.03)
    assert 0 < rt_unc < 0.01 and 0 < h_unc < math.radians(1)
    with pytest.raises(ValueError, match="at least 4"):
        release_from_track(t[:3], xy[:3], np.zeros(2))


def _early_track(truth, release_time, rng, noise=0.05):
    """Drone-like samples (30 fps, first 1.5 s, first frame 0.1 s after release) of a flight."""
    tau = 0.1 + np.arange(45) / FPS
    xy = np.column_stack([np.interp(tau, truth.t, truth.position[:, c]) for c in range(2)])
    return release_time + tau, xy + rng.normal(0, noise, xy.shape)


def test_release_from_shape_removes_the_curvature_bias():
    # a strongly hyzer-curving flight: the quadratic's velocity at release is pulled by the
    # curvature; aligning the simulated shape (simulated at a wrong heading) is not
    rng = np.random.default_rng(5)
    disc, wind = load_disc("dd2"), Wind.from_degrees(3.0, 40.0)
    release = ReleaseParameters.from_degrees(speed=24.0, spin=130.0, pitch=8.0, roll=22.0, nose=1.0, yaw=-7.0)
    truth = simulate(disc, release, wind)
    t, xy = _early_track(truth, 4.2, rng)
    shape_release = ReleaseParameters.from_degrees(speed=24.0, spin=130.0, pitch=8.0, roll=22.0, nose=1.0, yaw=-5.0)
    shape_flight = simulate(disc, shape_release, wind)
    shape = (shape_flight.t, shape_flight.position[:, :2], shape_release.yaw)
    rt, rt_unc, heading, heading_unc, speed = release_from_shape(t, xy, np.zeros(2), shape, window=1.2)
    errors = []
    for _ in range(20):
        t_n, xy_n = _early_track(truth, 4.2, rng)
        errors.append(math.degrees(release_from_shape(t_n, xy_n, np.zeros(2), shape, window=1.2)[2]) + 7.0)
    quadratic = math.degrees(release_from_track(t, xy, np.zeros(2), window=1.0)[2]) + 7.0
    assert abs(math.degrees(heading) + 7.0) < 0.15
    assert rt == pytest.approx(4.2, abs=0.005)
    assert speed == pytest.approx(24.0 * math.cos(math.radians(8.0)), rel=0.02)
    assert abs(quadratic) > 3 * abs(math.degrees(heading) + 7.0)
    # the fit's sigma describes the scatter over noise draws
    assert 0.5 < float(np.std(errors)) / math.degrees(heading_unc) < 2.0
    assert 0 < rt_unc < 0.01
    with pytest.raises(ValueError, match="at least 4"):
        release_from_shape(t[:3], xy[:3], np.zeros(2), shape)
    with pytest.raises(ValueError, match="shape"):
        release_from_shape(t, xy, np.zeros(2), (shape[0][::-1], shape[1], 0.0))


def test_release_from_shape_fits_the_nuisances_of_a_wrong_release():
    # the shape simulated with the nose 3 deg off (the near cameras' error, 2 deg sigma): the
    # plain alignment turns the heading by about 1 deg and claims a few hundredths of a degree;
    # with the nose as a nuisance under its prior the heading is unbiased and its sigma honest
    from dataclasses import replace

    rng = np.random.default_rng(5)
    disc, wind = load_disc("dd2"), Wind.from_degrees(3.0, 40.0)
    true_release = ReleaseParameters.from_degrees(speed=24.0, spin=130.0, pitch=8.0, roll=22.0, nose=3.0, yaw=-7.0)
    truth = simulate(disc, true_release, wind)
    shape_release = replace(true_release, nose=0.0, yaw=math.radians(-5.0))
    flight = simulate(disc, shape_release, wind)
    sigma = math.radians(2.0)
    ends = [simulate(disc, replace(shape_release, nose=sign * sigma), wind) for sign in (1.0, -1.0)]
    ends = [np.column_stack([np.interp(flight.t, f.t, f.position[:, c]) for c in range(3)]) for f in ends]
    change = (ends[0] - ends[1]) / 2
    nuisance = ShapeNuisance(xy=change[:, :2, None], z=change[:, 2:], names=("nose",))
    shape = (flight.t, flight.position[:, :2], shape_release.yaw)
    plain, joint = [], []
    for _ in range(20):
        t, xy = _early_track(truth, 4.2, rng, noise=0.03)
        for out, kwargs in ((plain, {}), (joint, {"nuisance": nuisance})):
            rt, _, heading, heading_unc, _ = release_from_shape(t, xy, np.zeros(2), shape, window=0.8, **kwargs)
            out.append((math.degrees(heading) + 7.0, math.degrees(heading_unc), rt - 4.2))
    plain, joint = np.array(plain), np.array(joint)
    assert abs(plain[:, 0].mean()) > 0.7 and abs(plain[:, 0].mean()) > 10 * plain[:, 1].mean()
    assert abs(joint[:, 0].mean()) < 0.2
    assert 0.5 < float(np.std(joint[:, 0])) / joint[:, 1].mean() < 2.0
    assert np.all(np.abs(joint[:, 0]) < 3 * joint[:, 1])
    assert np.all(np.abs(joint[:, 2]) < 0.01)
    # a constant offset of the detections across the track widens the heading's sigma
    t, xy = _early_track(truth, 4.2, rng, noise=0.03)
    without = release_from_shape(t, xy, np.zeros(2), shape, window=0.8, nuisance=nuisance)[3]
    with_offset = release_from_shape(t, xy, np.zeros(2), shape, window=0.8, nuisance=nuisance, offset_sigma=0.05)[3]
    assert with_offset > without
    with pytest.raises(ValueError, match="nuisance"):
        release_from_shape(t, xy, np.zeros(2), (flight.t[:-1], flight.position[:-1, :2], 0.0), nuisance=nuisance)
    with pytest.raises(ValueError, match="ShapeNuisance.z"):
        ShapeNuisance(xy=change[:, :2, None], z=change[:-1, 2:])

def test_release_from_shape_time_scale_prior_steadies_the_heading():
    # a fast hyzer flight (sample_102/02's kind) with nose, roll and both wind components as
    # nuisances: left free, the time scale trades with them and the heading through the
    # curvature (run faster, the shape turns more in the window). Its prior from the measured
    # speed (0.75 %) makes the heading steadier over noise draws, and its sigma stays honest
    from dataclasses import replace

    rng = np.random.default_rng(3)
    disc, wind = load_disc("cd5"), Wind.from_degrees(6.0, -120.0)
    true_release = ReleaseParameters.from_degrees(speed=25.0, spin=126.0, pitch=2.0, roll=21.0, nose=2.3, yaw=16.5)
    truth = simulate(disc, true_release, wind)
    shape_release = replace(true_release, yaw=math.radians(15.0))
    flight = simulate(disc, shape_release, wind)

    def change(release_step, wind_step=(0.0, 0.0)):
        ends = []
        for sign in (1.0, -1.0):
            moved = replace(shape_release, **{k: getattr(shape_release, k) + sign * v for k, v in release_step.items()})
            vector = wind.speed * np.array([math.cos(wind.direction), math.sin(wind.direction)]) + sign * np.array(wind_step)
            gust = replace(wind, speed=float(np.hypot(*vector)), direction=float(math.atan2(vector[1], vector[0])))
            f = simulate(disc, moved, gust)
            ends.append(np.column_stack([np.interp(flight.t, f.t, f.position[:, c]) for c in range(3)]))
        return (ends[0] - ends[1]) / 2

    columns = np.stack([change({"nose": math.radians(2.4)}), change({"roll": math.radians(2.7)}),
                        change({}, (1.0, 0.0)), change({}, (0.0, 1.0))], axis=2)
    shape = (flight.t, flight.position[:, :2], shape_release.yaw)
    speed = 25.0 * math.cos(math.radians(2.0))
    errors = {0.0: [], 0.0075: []}
    for _ in range(30):
        t, xy = _early_track(truth, 4.2, rng, noise=0.035)
        for time_scale_sigma, out in errors.items():
            nuisance = ShapeNuisance(xy=columns[:, :2], z=columns[:, 2], names=("nose", "roll", "wind_x", "wind_y"),
                                     time_scale_sigma=time_scale_sigma)
            _, _, heading, heading_unc, fitted_speed = release_from_shape(
                t, xy, np.zeros(2), shape, window=0.8, nuisance=nuisance, offset_sigma=0.05,
                time_scale_sigma=nuisance.time_scale_sigma)
            out.append((math.degrees(heading) - 16.5, math.degrees(heading_unc), fitted_speed / speed - 1.0))
    free, prior = np.array(errors[0.0]), np.array(errors[0.0075])
    rms = {name: float(np.sqrt(np.mean(e[:, 0] ** 2))) for name, e in (("free", free), ("prior", prior))}
    assert rms["prior"] < 0.9 * rms["free"]
    assert float(np.std(prior[:, 2])) < 0.7 * float(np.std(free[:, 2]))
    assert 0.5 < float(np.std(prior[:, 0])) / prior[:, 1].mean() < 2.0
    assert prior[:, 1].mean() < free[:, 1].mean()
    with pytest.raises(ValueError, match="time_scale_sigma"):
        release_from_shape(t, xy, np.zeros(2), shape, time_scale_sigma=float("nan"))
    with pytest.raises(ValueError, match="ShapeNuisance.time_scale_sigma"):
        ShapeNuisance(xy=columns[:, :2], time_scale_sigma=-0.01)
    with pytest.raises(ValueError, match="shape_time_scale_floor"):
        DroneTrackSettings(shape_time_scale_floor=-0.01)


def _seen_from_the_drone(truth, release_time: float, drone_xy=(38.0, 1.0)):
    """A :class:`DronePath` of exact pixels of ``truth`` seen by a hovering drone 100 m up
    (30 fps from 0.1 s after release to the landing; not yet mapped) and its ground map."""
    from trackkit.drone_path import DronePath

    K = np.array([[FOCAL, 0, (W - 1) / 2], [0, FOCAL, (H - 1) / 2], [0, 0, 1]])
    camera = Camera.look_at("drone", "drone", (W, H), K, np.zeros(5), False, position=(*drone_xy, 100.0),
                            target=(*drone_xy, 0.0), up=(0.0, 1.0, 0.0))
    tau = 0.1 + np.arange(int((truth.flight_time - 0.1) * FPS)) / FPS
    ground_map = ground_map_of([camera] * len(tau))
    position = truth.sample(tau).position
    pixels = np.array([ground_map.field_to_pixel(k, p[None])[0] for k, p in enumerate(position)])
    n = len(tau)
    path = DronePath(t=tau.copy(), xy=np.zeros((n, 2)), pixels=pixels, frames=np.arange(n), pts=release_time + tau,
                     found=np.ones(n, bool), release_time=release_time, status="ok", heights=np.zeros(n),
                     heading=math.atan2(truth.velocity[0, 1], truth.velocity[0, 0]), heading_unc=0.005, landed=True)
    return path, ground_map


def _nose_nuisance(disc, release, wind, flight, sigma):
    """The flight's change per ``sigma`` of its nose (central differences), as a ShapeNuisance."""
    from dataclasses import replace

    flights = [simulate(disc, replace(release, nose=release.nose + sign * sigma), wind) for sign in (1.0, -1.0)]
    ends = [np.column_stack([np.interp(flight.t, f.t, f.position[:, c]) for c in range(3)]) for f in flights]
    change = (ends[0] - ends[1]) / 2
    return ShapeNuisance(xy=change[:, :2, None], z=change[:, 2:], names=("nose",),
                         flight_time=[(flights[0].t[-1] - flights[1].t[-1]) / 2])


def test_fit_flight_nuisance_corrects_the_heights_of_a_wrong_nose():
    # the measured release's nose is 3 deg low (1.5 sigma): its simulated heights are off by up
    # to 0.8 m and the parallax moves the mapped path. Fitted to the whole mapped
    # path with its parallax, the nose comes back, and the heights of the release re-simulated
    # with it map the path close to the truth
    from dataclasses import replace

    from trackkit.drone_path import detection_parallax, fit_flight_nuisance

    disc, wind = load_disc("dd2"), Wind.from_degrees(2.0, 10.0)
    true_release = ReleaseParameters.from_degrees(speed=21.0, spin=110, pitch=12, roll=15, nose=3.0, yaw=4.0,
                                                  release_height=1.5)
    truth = simulate(disc, true_release, wind)
    measured = replace(true_release, nose=0.0)
    flight = simulate(disc, measured, wind)
    sigma = math.radians(2.0)
    path, ground_map = _seen_from_the_drone(truth, 2.3)

    def mapped(release_flight):
        return path.remapped(ground_map, (release_flight.t, release_flight.position[:, 2]))

    def rms(p):
        return float(np.sqrt(np.mean(np.sum((p.xy_raw - _truth_at(truth, p.t)[:, :2]) ** 2, axis=1))))

    before = mapped(flight)
    nuisance = _nose_nuisance(disc, measured, wind, flight, sigma)
    theta, _ = fit_flight_nuisance(before.t, before.xy_raw, before.heights, detection_parallax(before, ground_map),
                                before.release_point, (flight.t, flight.position), nuisance)
    assert theta.shape == (1,)
    assert math.degrees(theta[0] * sigma) == pytest.approx(3.0, abs=0.6)
    # the linearised heights are closer to the true ones, the re-simulated ones closer still
    true_z = _truth_at(truth, before.t)[:, 2]
    linear_z = np.interp(before.t, flight.t, flight.position[:, 2] + nuisance.z @ theta)
    refit = simulate(disc, replace(measured, nose=measured.nose + theta[0] * sigma), wind)
    after = mapped(refit)
    error_before = np.abs(before.heights - true_z).max()
    assert error_before > 0.5
    assert np.abs(linear_z - true_z).max() < 0.5 * error_before
    assert np.abs(after.heights - true_z).max() < 0.25 * error_before
    # the drone hovers over the middle of the flight: ~0.2 m of parallax per m of height at its end
    assert rms(before) > 0.05 and rms(after) < 0.2 * rms(before)
    # the release time and heading stay those of the path being remapped
    assert (after.release_time, after.heading, after.heading_unc) == (path.release_time, path.heading, path.heading_unc)
    # the landing time the drone saw is a datum: the true one keeps the nose; a late or early
    # one moves it the way that lengthens or shortens the flight (here more nose flies
    # shorter), a little only: the ground path pins the time scale
    args = (before.t, before.xy_raw, before.heights, detection_parallax(before, ground_map), before.release_point,
            (flight.t, flight.position), nuisance)
    landed, _ = fit_flight_nuisance(*args, landing_time=truth.flight_time)
    late, _ = fit_flight_nuisance(*args, landing_time=truth.flight_time + 1.0)
    early, _ = fit_flight_nuisance(*args, landing_time=truth.flight_time - 1.0)
    assert math.degrees(landed[0] * sigma) == pytest.approx(3.0, abs=0.6)
    assert nuisance.flight_time[0] < 0 and late[0] < landed[0] < early[0]
    with pytest.raises(ValueError, match="flight_time"):
        ShapeNuisance(xy=nuisance.xy, z=nuisance.z, flight_time=[0.1, 0.2])
    with pytest.raises(ValueError, match="at least 8"):
        fit_flight_nuisance(before.t[:7], before.xy_raw[:7], before.heights[:7], np.zeros((7, 2)),
                            before.release_point, (flight.t, flight.position), nuisance)
    with pytest.raises(ValueError, match="height columns"):
        fit_flight_nuisance(before.t, before.xy_raw, before.heights, np.zeros_like(before.xy_raw),
                            before.release_point, (flight.t, flight.position), replace(nuisance, z=None))


def _check_path(path, truth, release_time, *, rms_max, landing_max, yaw_max_deg):
    assert path.ok, path.message
    assert path.landed
    assert path.release_time == pytest.approx(release_time, abs=0.01)
    tau = path.pts - release_time
    true_xy = _truth_at(truth, tau)[:, :2]
    error = np.linalg.norm(path.xy - true_xy, axis=1)
    rms = float(np.sqrt(np.mean(error**2)))
    landing = float(np.linalg.norm(path.landing_point - truth.landing_point))
    true_heading = math.degrees(math.atan2(truth.velocity[0, 1], truth.velocity[0, 0]))
    yaw_error = abs(math.degrees(path.heading) - true_heading)
    assert rms < rms_max, f"path RMS {rms:.3f} m"
    assert landing < landing_max, f"landing error {landing:.3f} m"
    assert yaw_error < yaw_max_deg, f"heading error {yaw_error:.2f} deg"
    return rms, landing, yaw_error


def test_tracks_the_disc_to_landing_with_exact_map(clip):
    images, pts, cameras, truth, release_time = clip
    ground_map = ground_map_of(cameras)
    path = track_drone_path((images, pts), ground_map, height=(truth.t, truth.position[:, 2]))
    _check_path(path, truth, release_time, rms_max=0.15, landing_max=0.3, yaw_max_deg=0.7)
    # it starts shortly after release and never jumps (frame to frame < max speed)
    assert path.t[0] < 0.35
    steps = np.linalg.norm(np.diff(path.xy, axis=0), axis=1) / np.diff(path.pts)
    assert steps.max() < 30.0
    # without the height the early path is off by the parallax; with_height repairs it
    flat = track_drone_path((images, pts), ground_map)
    repaired = flat.with_height(ground_map, (truth.t, truth.position[:, 2]))
    np.testing.assert_allclose(repaired.xy, path.xy, atol=1e-6)
    assert np.nanmax(np.abs(flat.heights - 1.5)) == 0.0


def test_bridges_frames_where_the_disc_is_hidden():
    images, pts, cameras, truth, release_time = make_clip(3, hide=(60, 66))
    ground_map = ground_map_of(cameras)
    path = track_drone_path((images, pts), ground_map, height=(truth.t, truth.position[:, 2]))
    hidden = (path.frames >= 60) & (path.frames < 66)
    assert hidden.sum() == 6 and not path.found[hidden].any()
    _check_path(path, truth, release_time, rms_max=0.2, landing_max=0.3, yaw_max_deg=0.7)


def test_no_disc_is_a_value_not_an_exception(clip):
    images, pts, cameras, truth, release_time = clip
    ground_map = ground_map_of(cameras)
    before = pts < release_time - 0.1
    path = track_drone_path(([im for im, b in zip(images, before) if b], pts[before]), ground_map)
    assert path.status == "not found" and "no disc" in path.message and len(path) == 0
    with pytest.raises(TypeError, match="video"):
        track_drone_path(42, ground_map)
    with pytest.raises(ValueError, match="reference_offsets"):
        DroneTrackSettings(reference_offsets=())


def test_unreadable_video_is_reported(tmp_path, clip):
    _, _, cameras, _, _ = clip
    bad = tmp_path / "drone.mp4"
    bad.write_text("not a video")
    path = track_drone_path(bad, ground_map_of(cameras))
    assert path.status == "unreadable" and "drone.mp4" in path.message


def test_single_pass_equals_two_passes_and_tees_a_review_copy(tmp_path, clip):
    from calibration.drone import GroundControlPoint
    from trackkit.drone_path import ReviewCopyRequest, clip_ground_map, track_drone_clip
    from trackkit.video import VideoWriter, probe, read_timestamps

    images, pts, cameras, truth, release_time = clip
    video = tmp_path / "drone.mp4"
    with VideoWriter(video, FPS, crf=12, gop=30) as writer:
        for image in images:
            writer.write(image)
    gcps = [GroundControlPoint(f"c{i}", x, y) for i, (x, y) in
            enumerate(((0.0, 12.0), (70.0, 18.0), (70.0, -18.0), (5.0, -14.0), (40.0, 22.0)))]
    ground = clip_ground_map(video, gcps, camera=cameras[0], height=100.0, min_inliers=15)
    assert ground.ok, ground.reason
    two = track_drone_path(video, ground.ground_map)
    copy = tmp_path / "copy.mp4"
    single = track_drone_clip(video, gcps, camera=cameras[0], height=100.0, min_inliers=15,
                              review_copy=ReviewCopyRequest(copy, max_width=320))
    assert single.ground.ok and single.path.ok and two.ok
    # the same frames, the same homographies where the disc flew, the same path
    np.testing.assert_array_equal(single.path.frames, two.frames)
    np.testing.assert_array_equal(single.ground.ground_map.frame_to_field[two.frames],
                                  ground.ground_map.frame_to_field[two.frames])
    np.testing.assert_array_equal(single.path.xy, two.xy)
    assert single.path.heading == two.heading and single.path.release_time == two.release_time
    # decoding stopped after the landing plus the copy's tail, not at the end of the clip
    assert single.frames_decoded <= two.frames[-1] + 2 + FPS * 1.0 + 1
    info = probe(copy)
    assert single.review_copy == copy and info.codec == "av1" and info.width == 320
    copied = read_timestamps(copy) + info.start_time
    assert copied[0] <= max(two.pts[0] - 1.1, 0.0) + 1e-6 and copied[-1] >= min(two.pts[-1] + 1.0 - 1 / FPS, pts[-1]) - 1e-6
    np.testing.assert_allclose(np.diff(copied), 1 / FPS, atol=1e-6)


def _landing_frame(truth, release_time, pts) -> int:
    return int(np.searchsorted(pts, release_time + truth.flight_time))


def test_finds_the_landing_of_a_disc_lost_late_in_the_flight(clip):
    # the disc is invisible over the last 0.6 s of its flight (longer than max_missed) and
    # plain again on the grass: the landing is found against the frames of the last detection
    _, pts, _, truth, release_time = clip
    landing = _landing_frame(truth, release_time, pts)
    hide = (landing - 18, landing)
    images, pts, cameras, truth, release_time = make_clip(0, hide=hide)
    ground_map = ground_map_of(cameras)
    path = track_drone_path((images, pts), ground_map, height=(truth.t, truth.position[:, 2]))
    assert path.landed and "lost in flight" in path.message
    assert abs(int(path.frames[-1]) - landing) <= 1
    assert path.t[-1] == pytest.approx(truth.flight_time, abs=1.5 / FPS)
    assert np.linalg.norm(path.landing_point - truth.landing_point) < 0.3
    # the unseen stretch is not bridged by a straight line
    gap = (path.frames >= hide[0]) & (path.frames < landing - 1)
    assert gap.sum() >= 15 and not path.found[gap].any() and np.isnan(path.xy[gap]).all()
    seen = np.isfinite(path.xy[:, 0])
    error = np.linalg.norm(path.xy[seen] - _truth_at(truth, path.t[seen])[:, :2], axis=1)
    assert float(np.sqrt(np.mean(error**2))) < 0.2


def test_a_keyframe_ghost_of_the_flying_disc_is_not_its_landing(clip):
    # lost in flight (hidden 20 frames), then seen again, with the disc's picture of its first
    # frame back copied into the next 7 frames: a stationary blob on the flight line, as a
    # low-bitrate encoder leaves behind a keyframe's disc. The disc flies on from it, so it is
    # not the landing; the real one is found
    _, pts, _, truth, release_time = clip
    landing = _landing_frame(truth, release_time, pts)
    back = landing - 24
    images, pts, cameras, truth, release_time = make_clip(0, hide=(back - 20, back), ghost=(back, 7))
    ground_map = ground_map_of(cameras)
    path = track_drone_path((images, pts), ground_map, height=(truth.t, truth.position[:, 2]))
    assert path.landed, path.message
    assert abs(int(path.frames[-1]) - landing) <= 1, path.message
    assert np.linalg.norm(path.landing_point - truth.landing_point) < 0.3


def test_a_disc_seen_in_one_keyframe_only_is_not_its_landing(clip):
    # lost in flight until it lies on the grass, except in one keyframe whose picture of the
    # flying disc the next 7 frames copy (a faint disc that only keyframes code): a stationary
    # blob that no later keyframe shows is not the landing
    _, pts, _, truth, release_time = clip
    landing = _landing_frame(truth, release_time, pts)
    keyframes = frozenset(range(0, len(pts), 30))
    back = max(k for k in keyframes if k < landing - 15)
    images, pts, cameras, truth, release_time = make_clip(0, hide=(back - 20, landing), ghost=(back, 7))
    pictures = [_ArrayPicture(image, key_frame=k in keyframes) for k, image in enumerate(images)]
    path = track_drone_path((pictures, pts), ground_map_of(cameras), height=(truth.t, truth.position[:, 2]))
    assert path.landed and abs(int(path.frames[-1]) - landing) <= 1, path.message
    assert np.linalg.norm(path.landing_point - truth.landing_point) < 0.3


def test_a_landing_in_a_b_frame_survives_the_b_frame_judgement(clip):
    # the encoder moved the flying disc 2 px in B-frames, so the B-frame detections are all
    # dropped; the landing, found in a B-frame after the disc was lost, stays the path's end
    _, pts, _, truth, release_time = clip
    landing = _landing_frame(truth, release_time, pts)
    b_frames = frozenset(k for k in range(len(pts)) if k % 3 != 1) | {landing - 1, landing, landing + 1}
    images, pts, cameras, truth, release_time = make_clip(0, hide=(landing - 18, landing), b_frames=b_frames,
                                                          b_shift_px=2.0)
    pictures = [_ArrayPicture(image, b_frame=k in b_frames) for k, image in enumerate(images)]
    ground_map = ground_map_of(cameras)
    path = track_drone_path((pictures, pts), ground_map, height=(truth.t, truth.position[:, 2]))
    assert "B-frame detections dropped" in path.message
    assert path.landed and abs(int(path.frames[-1]) - landing) <= 1, path.message
    assert np.linalg.norm(path.landing_point - truth.landing_point) < 0.3


def test_a_landing_not_seen_is_reported_not_invented(clip):
    # the disc vanishes for good 0.6 s before landing (never seen on the grass either)
    _, pts, _, truth, release_time = clip
    landing = _landing_frame(truth, release_time, pts)
    images, pts, cameras, truth, release_time = make_clip(0, hide=(landing - 18, len(pts)))
    ground_map = ground_map_of(cameras)
    path = track_drone_path((images, pts), ground_map, height=(truth.t, truth.position[:, 2]))
    assert path.ok and not path.landed
    assert "landing not seen" in path.message and "lost after frame" in path.message
    assert np.isnan(path.landing_point).all()
    # the path is cut at the last detection, which is on the true path
    assert path.found[-1] and int(path.frames[-1]) < landing - 17
    last = np.linalg.norm(path.xy[-1] - _truth_at(truth, path.t[-1:])[0, :2])
    assert last < 0.3


def test_no_landing_on_a_ground_marker(clip):
    # the landed disc of the lost-late clip, declared a ground control marker (a cone): a blob
    # that close to a marker is never the landing, so the landing is reported as not seen
    _, pts, _, truth, release_time = clip
    landing = _landing_frame(truth, release_time, pts)
    images, pts, cameras, truth, release_time = make_clip(0, hide=(landing - 18, landing))
    path = track_drone_path((images, pts), ground_map_of(cameras), height=(truth.t, truth.position[:, 2]),
                            markers=[truth.landing_point])
    assert path.ok and not path.landed and "landing not seen" in path.message


def _turning_track(t: np.ndarray) -> np.ndarray:
    """(N, 2) px of a disc flying at 120 px/s along +u and accelerating sideways (+v) at 80 px/s^2."""
    return np.column_stack([100.0 + 120.0 * t, 300.0 + 40.0 * t**2])


def test_landing_corridor_bends_with_the_tracks_curvature():
    # a disc lost while it keeps turning (the fade): 2 s after its last detection it is 0.39 of
    # the way along the straight extrapolation off it (the benchmark's lost throws: 0.33-0.56,
    # outside the former 0.3 corridor); the bent corridor's axis passes within 0.2 of the way
    settings = DroneTrackSettings()
    t = np.arange(0.0, 1.5, 1 / 30)
    found = [(i, float(ti), px) for i, (ti, px) in enumerate(zip(t, _turning_track(t)))]
    # the velocity as the landing search fits it: a line through the last detections
    velocity = np.polyfit(t[-7:] - t[-1], _turning_track(t)[-7:], 1)[0]
    later = _turning_track(np.array([t[-1] + 2.0]))[0]
    straight = found[-1][2] + np.outer([0.0, 1.0], 1.15 * 2.0 * velocity)
    straight_along, straight_across = _along_curve(later, straight)
    along, across = _along_curve(later, _landing_curve(found, velocity, 2.0, settings))
    assert straight_across / straight_along > 0.35
    assert across / along < 0.2 and across < 0.55 * straight_across
    # too short a stretch of detections to measure the curvature: the corridor stays straight
    short = _landing_curve(found[-4:], velocity, 2.0, settings)
    assert np.allclose(short, straight[0] + np.linspace(0.0, 1.0, len(short))[:, None] * (straight[1] - straight[0]))


def test_along_curve_before_the_start_is_negative():
    curve = np.array([[0.0, 0.0], [10.0, 0.0], [20.0, 0.0]])
    assert _along_curve(np.array([15.0, 3.0]), curve) == pytest.approx((15.0, 3.0))
    assert _along_curve(np.array([-4.0, 2.0]), curve) == pytest.approx((-4.0, 2.0))


class _ScaledGround:
    """A ground map of a still drone: field m = pixel * 0.08 in every frame."""

    frame_count = 1000

    def pixel_to_field(self, k, pixels, height=0.0):
        return np.asarray(pixels, dtype=np.float64) * 0.08

    def field_to_pixel(self, k, xy):
        return np.asarray(xy, dtype=np.float64)[..., :2] / 0.08


def _lost_tracker(flying):
    """A tracker whose flight track (20 px/frame along +u up to frame 9) was lost, with the
    landing search's corridor blobs ``flying`` ((frame, pixel) pairs) of frames 10-12."""
    tracker = _DiscTracker(_ScaledGround(), release_xy=np.zeros(2), release_height=1.5,
                           settings=DroneTrackSettings(), label="test")
    tracker.size = (1280, 720)
    tracker.track = [(k, k / 30, np.array([100.0 + 20 * k, 300.0])) for k in range(10)]
    tracker.track += [(k, k / 30, None) for k in range(10, 13)]
    tracker.missed, tracker.lost = 3, True
    tracker.flying = [(k, k / 30, np.asarray(px, float), np.asarray(px, float) * 0.08) for k, px in flying]
    return tracker


def test_the_flight_track_is_taken_up_again_from_the_landing_search():
    # the disc (other_304: a dull disc the rolling background loses) seen flying on in the
    # corridor in three frames in a row, beside a stationary blob it flies past
    on = [(k, (100.0 + 19 * k, 301.0)) for k in (10, 11, 12)]
    still = [(k, (330.0, 300.0)) for k in (10, 11, 12)]
    tracker = _lost_tracker(on + still)
    last_xy = np.array([280.0, 300.0]) * 0.08
    assert tracker._resume_flight(12, None, last_xy, 20 * 30 * 0.08, 0.08)
    assert not tracker.lost and tracker.missed == 0 and tracker.resumed == [10]
    assert [f for f, _, px in tracker.track if px is not None] == list(range(13))
    assert np.allclose(tracker.track[-1][2], on[-1][1])


def test_a_stationary_or_too_fast_blob_does_not_take_up_the_track():
    last_xy = np.array([280.0, 300.0]) * 0.08
    still = [(k, (330.0, 300.0)) for k in (10, 11, 12)]
    assert not _lost_tracker(still)._resume_flight(12, None, last_xy, 20 * 30 * 0.08, 0.08)
    # three times the disc's last speed: not the disc
    fast = [(k, (280.0 + 60 * (k - 9), 300.0)) for k in (10, 11, 12)]
    assert not _lost_tracker(fast)._resume_flight(12, None, last_xy, 20 * 30 * 0.08, 0.08)
    # moving back towards the last detection: not the disc flying on
    back = [(k, (400.0 - 19 * (k - 9), 300.0)) for k in (10, 11, 12)]
    assert not _lost_tracker(back)._resume_flight(12, None, last_xy, 20 * 30 * 0.08, 0.08)


class _RisingGround(_ScaledGround):
    """A drone drifting so that the ground moves up the picture by 1 px per frame: frame r sees
    at v what frame k sees at v + (k - r)."""

    def pixel_to_field(self, k, pixels, height=0.0):
        return (np.asarray(pixels, dtype=np.float64) + [0.0, k]) * 0.08

    def field_to_pixel(self, k, xy):
        return np.asarray(xy, dtype=np.float64)[..., :2] / 0.08 - [0.0, k]


def test_a_landing_candidate_must_be_seen_by_the_anchor_frames():
    # other_305: ground that came in at the bottom edge after the anchor frames (the frames of the
    # last detection) scored against their replicated border and was taken for the landing
    tracker = _DiscTracker(_RisingGround(), release_xy=np.zeros(2), release_height=1.5,
                           settings=DroneTrackSettings(), label="test")
    tracker.size = (1280, 720)
    tracker.anchor = {12: None, 8: None, 4: None}
    k = 20

    def check(pixel):
        pixel = np.asarray(pixel, dtype=np.float64)
        return tracker._inside_anchor(k, pixel, tracker.ground_map.pixel_to_field(k, pixel[None])[0])

    assert check((600.0, 690.0))  # anchor frame 4 saw it at v = 706
    assert not check((600.0, 703.0))  # frame 4 saw it at v = 719, at its edge
    assert not check((600.0, 717.0))  # at the edge of frame k itself
    assert not check((2.0, 300.0))

"""Estimator cores against synthetic ground truth (no video): geometry, motion, attitude, spin."""

from __future__ import annotations

import math

import numpy as np
import pytest

from calibration import Camera
import simcore
from trackkit.estimators.attitude import AttitudeData, fit_attitude, normal_rotations, rotation_between
from trackkit.estimators.geometry import (moments_to_ellipse, normal_from_release, plane_basis, polygon_moments,
                                          projection_jacobian, roll_nose_from_normal, silhouette_moments)
from trackkit.estimators.motion import GRAVITY, CameraTrackData, fit_motion
from trackkit.estimators.spin import fit_spin


def _camera(role, position, target, size=(960, 540), up=(0, 0, 1)):
    f = 0.49 * size[0]
    K = np.array([[f, 0, (size[0] - 1) / 2], [0, f, (size[1] - 1) / 2], [0, 0, 1.0]])
    return Camera.look_at(role, role, size, K, np.array([0.045, -0.012, 0.004, -0.0008]), True, position, target, up=up)


def _rig():
    return {"back": _camera("back", (-6.0, 0.4, 1.5), (15.0, 0.2, 1.8)),
            "side": _camera("side", (1.0, 8.0, 1.4), (1.0, 0.0, 1.7)),
            "ground": _camera("ground", (0.35, 0.1, 0.04), (0.35, 0.1, 1.0), up=(1, 0, 0))}


def test_roll_nose_inversion_round_trip():
    rng = np.random.default_rng(1)
    for _ in range(20):
        roll, nose, pitch, yaw = np.radians([rng.uniform(-50, 50), rng.uniform(-20, 20), rng.uniform(-5, 25),
                                             rng.uniform(-60, 60)])
        r, n, res = roll_nose_from_normal(normal_from_release(roll, nose, pitch, yaw), pitch, yaw)
        assert abs(r - roll) < 1e-8 and abs(n - nose) < 1e-8 and res < 1e-6


def test_polygon_moments_of_a_sampled_ellipse():
    t = np.linspace(0, 2 * np.pi, 2000, endpoint=False)
    a, b, ang = 7.0, 3.0, 0.4
    pts = np.column_stack([a * np.cos(t), b * np.sin(t)]) @ np.array([[math.cos(ang), math.sin(ang)],
                                                                       [-math.sin(ang), math.cos(ang)]])
    centre, cov = polygon_moments(pts[None] + [5.0, -2.0])
    axes, angle = moments_to_ellipse(cov)
    assert np.allclose(centre[0], [5.0, -2.0], atol=1e-6)
    assert np.allclose(axes[0], [a, b], rtol=1e-4)
    assert abs(angle[0] - ang) < 1e-4


def test_silhouette_face_on_is_a_circle_of_the_disc_size():
    cam = _rig()["ground"]
    pos = np.array([[0.35, 0.1, 1.5]])
    _, cov = silhouette_moments(projection_jacobian(cam, pos), np.array([0.0, 0.0, 1.0]), 0.211)
    axes, _ = moments_to_ellipse(cov)
    expected = 0.1055 * cam.K[0, 0] / 1.46
    assert axes[0, 0] == pytest.approx(expected, rel=0.02)
    assert axes[0, 1] == pytest.approx(axes[0, 0], rel=0.01)


def test_silhouette_moments_match_the_projected_sampled_hull():
    """The compiled support-point outline against an independent reference: the exact convex
    hull of densely sampled 3D outline points through the full lens model (no linearisation),
    for tilted discs seen by every camera of the rig, edge-on included."""
    from scipy.spatial import ConvexHull

    from trackkit.estimators.geometry import outline_offsets
    rig = _rig()
    pos = np.array([[0.4, 0.1, 1.55], [1.5, 0.3, 1.7]])
    offsets = outline_offsets(0.211, 720)
    for cam in rig.values():
        for roll, nose in [(0.0, 0.0), (0.4, 0.1), (-0.9, -0.3), (1.45, 0.0)]:
            normal = normal_from_release(roll, nose, 0.1, 0.2)
            _, cov = silhouette_moments(projection_jacobian(cam, pos), normal, 0.211)
            basis = plane_basis(normal)
            for p, c in zip(pos, cov):
                px = cam.project(p + offsets @ basis) - cam.project(p[None])[0]
                hull = px[ConvexHull(px).vertices]
                _, ref = polygon_moments(hull[None])
                assert np.allclose(c, ref[0], rtol=0.01, atol=0.01 * np.trace(ref[0]))


def test_silhouette_centroid_offsets_through_the_full_lens_model():
    """Centroid of the disc's image minus the image of its centre: against the exact hull of a
    dense outline; the linearised silhouette agrees far from the lens's bending (the back camera
    6 m away) but not for the ground camera seeing the disc 1.5 m away, off axis."""
    from scipy.spatial import ConvexHull

    from trackkit.estimators.geometry import outline_offsets, silhouette_centroid_offsets
    rig = _rig()
    normal = normal_from_release(0.3, 0.05, 0.15, 0.1)
    pos = np.array([[0.9, 0.5, 1.5], [1.4, 0.6, 1.7]])
    dense = outline_offsets(0.211, 720) @ plane_basis(normal)
    for role, cam in rig.items():
        got = silhouette_centroid_offsets(cam, pos, normal, 0.211)
        for p, g in zip(pos, got):
            px = cam.project(p + dense) - cam.project(p[None])[0]
            ref, _ = polygon_moments(px[ConvexHull(px).vertices][None])
            assert np.allclose(g, ref[0], atol=0.02)
        linear, _ = silhouette_moments(projection_jacobian(cam, pos), normal, 0.211)
        if role == "back":
            assert np.allclose(got, linear, atol=0.05)
        if role == "ground":
            assert np.max(np.abs(got - linear)) > 0.3


def _synthetic_tracks(rig, p0, v0, a, taus, rng, noise=0.2):
    tracks = []
    for role, cam in rig.items():
        t = np.arange(3, 30) / 240.0
        pos = p0 + v0 * t[:, None] + 0.5 * a * t[:, None] ** 2
        px = cam.project(pos)
        ok = np.all(np.isfinite(px), axis=1) & cam.in_image(px)
        px = px + rng.normal(0, noise, px.shape)
        tracks.append(CameraTrackData(cam, t[ok] + taus[role], px[ok], np.full(ok.sum(), noise),
                                      np.full(ok.sum(), np.nan), taus[role] + rng.normal(0, 2 / 240), 4 / 240))
    return tracks


def test_joint_motion_fit_recovers_speed_pitch_yaw_and_offsets():
    rng = np.random.default_rng(7)
    rig = _rig()
    speed, pitch, yaw = 24.0, math.radians(9.0), math.radians(-15.0)
    v0 = speed * np.array([math.cos(pitch) * math.cos(yaw), math.cos(pitch) * math.sin(yaw), math.sin(pitch)])
    p0 = np.array([0.0, 0.02, 1.5])
    taus = {"back": 0.53, "side": 0.61, "ground": 0.47}
    fit = fit_motion(_synthetic_tracks(rig, p0, v0, GRAVITY + [-5.0, 0, 6.0], taus, rng))
    values, cov = fit.derived()
    assert fit.ok
    assert abs(values[0] - speed) < 0.1
    assert abs(math.degrees(values[1] - pitch)) < 0.3
    assert abs(math.degrees(values[2] - yaw)) < 0.3
    for role, tau in taus.items():
        assert abs(fit.tau[role] - tau) < 1.0 / 240
    # the reported 1-sigma is neither absurdly small nor large
    assert 1e-3 < math.sqrt(cov[0, 0]) < 0.3



def test_ground_camera_alone_gets_depth_and_speed_from_the_true_silhouette_size():
    """Single camera: depth comes from the apparent size only. Sizes from the real outline seen
    off axis through the fisheye (the ground camera sees the disc 40-65 deg off axis, where the
    image scale across the ray exceeds ``f / distance``) must not bias the speed."""
    rng = np.random.default_rng(8)
    # as in the renders: just behind and beside the release, looking straight up, image width downrange
    cam = _camera("ground", (-0.24, 0.27, 0.04), (-0.24, 0.27, 1.0), up=(0, 1, 0))
    speed, pitch, yaw = 22.0, math.radians(7.0), math.radians(-8.0)
    v0 = speed * np.array([math.cos(pitch) * math.cos(yaw), math.cos(pitch) * math.sin(yaw), math.sin(pitch)])
    p0 = np.array([0.0, 0.05, 1.5])
    t = np.arange(3, 36) / 240.0
    pos = p0 + v0 * t[:, None] + 0.5 * GRAVITY * t[:, None] ** 2
    px = cam.project(pos)
    ok = np.all(np.isfinite(px), axis=1) & cam.in_image(px, margin=20)
    normal = normal_from_release(math.radians(10.0), 0.0, pitch, yaw)
    _, cov = silhouette_moments(projection_jacobian(cam, pos[ok]), normal, 0.211)
    major = moments_to_ellipse(cov)[0][:, 0] * (1 + rng.normal(0, 0.01, ok.sum()))
    track = CameraTrackData(cam, t[ok] + 0.5, px[ok] + rng.normal(0, 0.2, (ok.sum(), 2)), np.full(ok.sum(), 0.2),
                            major, 0.5 + rng.normal(0, 1 / 240), 4 / 240)
    fit = fit_motion([track])
    values, cov_fit = fit.derived()
    assert fit.ok
    assert abs(values[0] - speed) < 0.03 * speed


def test_attitude_fit_from_predicted_silhouettes():
    rng = np.random.default_rng(3)
    rig = _rig()
    roll, nose, pitch, yaw = np.radians([18.0, -3.0, 8.0, -12.0])
    normal = normal_from_release(roll, nose, pitch, yaw)
    v = 24 * np.array([math.cos(pitch) * math.cos(yaw), math.cos(pitch) * math.sin(yaw), math.sin(pitch)])
    data = []
    for cam in rig.values():
        t = np.arange(3, 20) / 240.0
        pos = np.array([0, 0, 1.5]) + v * t[:, None]
        px = cam.project(pos)
        ok = np.all(np.isfinite(px), axis=1) & cam.in_image(px, margin=20)
        _, cov = silhouette_moments(projection_jacobian(cam, pos[ok]), normal, 0.211)
        cov = cov + rng.normal(0, 0.05, cov.shape) * np.sqrt(np.trace(cov, axis1=1, axis2=2))[:, None, None] * 0.05
        cov = 0.5 * (cov + np.transpose(cov, (0, 2, 1)))
        data.append(AttitudeData(cam, pos[ok], np.zeros((ok.sum(), 2)), cov))
    fit = fit_attitude(data, pitch, yaw, starts=((0.0, 0.0), (-0.6, 0.1)))
    assert fit.ok
    assert abs(math.degrees(fit.roll - roll)) < 1.0
    assert abs(math.degrees(fit.nose - nose)) < 1.0


def _silhouette_data(cameras, roll, nose, pitch, yaw, rng, speed=24.0, noise=0.003):
    """Predicted silhouettes of a disc flying from (0, 0, 1.5) m, per camera, with relative noise."""
    from trackkit.estimators.attitude import AttitudeData
    from trackkit.estimators.geometry import normal_from_release, projection_jacobian, silhouette_moments
    normal = normal_from_release(roll, nose, pitch, yaw)
    v = speed * np.array([math.cos(pitch) * math.cos(yaw), math.cos(pitch) * math.sin(yaw), math.sin(pitch)])
    data = []
    for cam in cameras:
        t = np.arange(3, 30) / 240.0
        pos = np.array([0, 0, 1.5]) + v * t[:, None]
        px = cam.project(pos)
        ok = np.all(np.isfinite(px), axis=1) & cam.in_image(px, margin=20)
        _, cov = silhouette_moments(projection_jacobian(cam, pos[ok]), normal, 0.211)
        cov = cov * (1 + rng.normal(0, noise, (ok.sum(), 1, 1)))
        data.append(AttitudeData(cam, pos[ok], np.zeros((ok.sum(), 2)), cov))
    return data


def test_attitude_fit_leaves_out_silhouettes_the_solution_cannot_explain():
    """A disc half hidden by the hand in a few frames (the tracker not flagging the contact)
    gives blobs far from any disc silhouette: the robust fit leaves them out and recovers the
    attitude; without it they pull the normal."""
    rng = np.random.default_rng(5)
    rig = _rig()
    roll, nose, pitch, yaw = np.radians([-6.0, 2.0, 6.0, 8.0])
    data = _silhouette_data(list(rig.values()), roll, nose, pitch, yaw, rng, speed=22.0, noise=0.005)
    back = data[list(rig).index("back")]
    # the first five: the disc partly hidden and merged with the hand, as on the renders
    # (measured 11.6 x 4.2 px semi-axes where the disc alone is 8.1 x 1.0)
    axes, angle = moments_to_ellipse(back.covariance[:5])
    c, s_ = np.cos(angle + 0.3), np.sin(angle + 0.3)
    rot = np.stack([np.stack([c, -s_], -1), np.stack([s_, c], -1)], -2)
    lam = np.stack([(1.4 * axes[:, 0]) ** 2 / 4, (axes[:, 1] + 3.0) ** 2 / 4], -1)
    back.covariance[:5] = np.einsum("nij,nj,nkj->nik", rot, lam, rot)
    starts = ((roll + 0.05, nose - 0.05),)
    naive = fit_attitude(data, pitch, yaw, starts=starts, robust=False)
    fit = fit_attitude(data, pitch, yaw, starts=starts)
    assert fit.ok and fit.rejected == {"back": 5}
    assert fit.used["back"] == len(data[0].positions) - 5
    assert abs(math.degrees(fit.roll - roll)) < 0.2 and abs(math.degrees(fit.nose - nose)) < 0.2
    assert math.degrees(math.hypot(naive.roll - roll, naive.nose - nose)) > 2 * math.degrees(
        math.hypot(fit.roll - roll, fit.nose - nose))


def test_rotation_between_takes_a_to_b():
    rng = np.random.default_rng(11)
    a = rng.normal(size=3)
    a /= np.linalg.norm(a)
    b = rng.normal(size=(6, 3))
    b /= np.linalg.norm(b, axis=1, keepdims=True)
    rot = rotation_between(a, np.vstack([b, a]))
    assert np.allclose(rot[:-1] @ a, b, atol=1e-12)
    assert np.allclose(rot @ np.transpose(rot, (0, 2, 1)), np.eye(3), atol=1e-12)
    assert np.allclose(np.linalg.det(rot), 1.0)
    assert np.allclose(rot[-1], np.eye(3))
    # smallest rotation: the axis a x b is left in place
    axis = np.cross(a, b[0])
    assert np.allclose(rot[0] @ axis, axis, atol=1e-12)


@pytest.mark.parametrize("spin_direction", [1, -1])
def test_attitude_fit_corrects_the_precession_after_release(spin_direction):
    """Silhouettes of a simulated flight 0.05-0.15 s after release: the constant-normal fit is
    biased in roll by the precession; with the model's per-detection rotations the release roll
    comes back."""
    rig = _rig()
    disc = simcore.load_disc("dd2")
    release = simcore.ReleaseParameters.from_degrees(speed=20.0, spin=100.0, pitch=8.0, roll=12.0, nose=1.0,
                                                     yaw=-10.0, release_height=1.5, spin_direction=spin_direction)
    flight = simcore.simulate(disc, release)
    t = np.arange(12, 37) / 240.0
    state = flight.sample(t)
    normals = simcore.frames.body_axes(state.attitude)[..., 2, :]
    constant, corrected = [], []
    for cam in rig.values():
        px = cam.project(state.position)
        ok = np.all(np.isfinite(px), axis=1) & cam.in_image(px, margin=20)
        _, cov = silhouette_moments(projection_jacobian(cam, state.position[ok]), normals[ok], 0.211)
        constant.append(AttitudeData(cam, state.position[ok], np.zeros((ok.sum(), 2)), cov))
        # the correction from a slightly wrong release (the first fit's), as measure_release does
        guess = simcore.ReleaseParameters(release.speed, release.spin, release.pitch, release.roll - 0.03,
                                          release.nose, release.yaw, 1.5, spin_direction)
        corrected.append(AttitudeData(cam, state.position[ok], np.zeros((ok.sum(), 2)), cov,
                                      rotations=normal_rotations(disc, guess, t[ok])))
    start = ((0.2, 0.0),)
    biased = fit_attitude(constant, release.pitch, release.yaw, starts=start)
    fit = fit_attitude(corrected, release.pitch, release.yaw, starts=start)
    assert biased.ok and fit.ok
    # the model turns the roll by some 15-25 deg/s: the constant-normal fit is off by > 1 deg
    assert abs(math.degrees(biased.roll - release.roll)) > 1.0
    assert abs(math.degrees(fit.roll - release.roll)) < 0.1
    assert abs(math.degrees(fit.nose - release.nose)) < 0.1


def test_normal_rotations_identity_before_release():
    disc = simcore.load_disc("dd2")
    release = simcore.ReleaseParameters.from_degrees(speed=20.0, spin=100.0, pitch=8.0, roll=12.0)
    rot = normal_rotations(disc, release, np.array([-0.02, 0.0, 0.1]))
    assert np.allclose(rot[:2], np.eye(3))
    assert not np.allclose(rot[2], np.eye(3), atol=1e-3)


@pytest.mark.parametrize("rate", [-150.0, 95.0, 300.0])
def test_spin_fit_unwraps_half_turn_ambiguity(rate):
    rng = np.random.default_rng(5)
    pts = np.sort(rng.choice(np.arange(40), 14, replace=False)) / 240.0  # dropped frames
    angle = (0.7 + rate * pts + rng.normal(0, 0.01, pts.size)) % np.pi
    fit = fit_spin(pts, angle, 1 / 240)
    assert fit.ok
    assert fit.rate == pytest.approx(abs(rate), rel=0.01)
    assert fit.direction == (-1 if rate > 0 else 1)
    assert abs(fit.spectral_rate - abs(rate)) < 0.1 * abs(rate)


def _rendered_ground_frames(spin_direction):
    """Ground-camera frames of the renderer's spinning disc: (camera, images, centroids, centres,
    axes, t, release, disc), the centroids (N, 2) px those of the rendered silhouettes (alpha)."""
    from trackkit.synthetic.disc import DiscModel, DiscTrack, render_disc

    disc = simcore.load_disc("dd2")
    release = simcore.ReleaseParameters.from_degrees(speed=20.0, spin=105.0, pitch=8.0, roll=14.0, nose=1.0,
                                                     yaw=-6.0, release_height=1.5, spin_direction=spin_direction)
    track = DiscTrack(simcore.simulate(disc, release), thrower=None, spin0=0.4)
    camera = _rig()["ground"]
    model = DiscModel.build(float(disc.diameter), "orange")
    sun = np.array([0.3, 0.2, 0.93])
    sun /= np.linalg.norm(sun)
    t = np.arange(2, 14) / 240.0  # while the whole plate is in the image
    centres, axes, _ = track.state(t)
    width, height = camera.size
    rng = np.random.default_rng(11)
    images = np.empty((t.size, height, width, 3), np.uint8)
    centroids = np.empty((t.size, 2))
    for i in range(t.size):
        sky = np.full((height, width, 3), 190.0, np.float32)
        sprite = render_disc(camera, model, centres[i:i + 1], axes[i:i + 1], sun)
        assert sprite is not None
        h, w = sprite.alpha.shape
        region = sky[sprite.y0:sprite.y0 + h, sprite.x0:sprite.x0 + w]
        # premultiplied RGB over the background, stored BGR like decoded frames
        region[:] = sprite.rgb[..., ::-1] + (1 - sprite.alpha[..., None]) * region
        images[i] = np.clip(sky + rng.normal(0, 2.0, sky.shape), 0, 255).astype(np.uint8)
        yy, xx = np.mgrid[0:h, 0:w]
        centroids[i] = (np.sum(sprite.alpha * xx) / sprite.alpha.sum() + sprite.x0,
                        np.sum(sprite.alpha * yy) / sprite.alpha.sum() + sprite.y0)
    return camera, images, centroids, centres, axes, t, release, disc


def _plate_line_truth(axes, normal):
    """The line's angle (rad mod pi) in the plane basis of ``normal``: along the body x axis."""
    basis = plane_basis(normal)
    line = axes[:, 0]
    return np.arctan2(line @ basis[1], line @ basis[0]) % np.pi


@pytest.mark.parametrize("spin_direction", [1, -1])
def test_plate_line_spin_direction_from_rendered_ground_frames(spin_direction):
    """The renderer's disc (clockwise seen from above for +1, right backhand; counter-clockwise
    for -1, e.g. left backhand) seen by the ground camera looking up: the plate-line angle in the
    plane basis of the top normal, its rate and its direction agree with the rendered truth."""
    from trackkit.estimators.spin import line_angles, plate_shift

    camera, images, centroids, centres, axes, t, release, disc = _rendered_ground_frames(spin_direction)
    # the normal the spin sampling uses: the mean over the frames (what the attitude fit gives)
    normal = axes[:, 2].mean(axis=0)
    normal /= np.linalg.norm(normal)
    truth = _plate_line_truth(axes, normal)
    for shift in (None, plate_shift(camera, centres, normal, float(disc.diameter), centroids)):
        angle, strength = line_angles(images, (0, 0), 1.0, camera, centres, normal, float(disc.diameter),
                                      shift=shift)
        assert np.all(np.isfinite(angle))
        off = (angle - truth + np.pi / 2) % np.pi - np.pi / 2
        assert np.max(np.abs(np.degrees(off))) < 4.0
        fit = fit_spin(t, angle, 1 / 240)
        assert fit.ok
        assert fit.direction == spin_direction
        assert fit.rate == pytest.approx(release.spin, rel=0.03)


class _DriftingCamera:
    """A camera model whose projection drifts off the true one once the disc has flown past
    ``x0`` (``rate`` px per m downrange, along the image's u axis): like a fisheye whose
    distortion was extrapolated beyond the calibration views, right where the plate is mapped
    well and wrong towards the image's edge."""

    def __init__(self, camera, x0: float, rate: float):
        self.camera, self.x0, self.rate = camera, x0, rate

    def project(self, points):
        points = np.asarray(points, dtype=float)
        px = self.camera.project(points)
        px[..., 0] += self.rate * np.maximum(points[..., 0] - self.x0, 0.0)
        return px


def test_plate_shift_puts_the_annulus_back_on_the_plate_of_a_miscalibrated_camera():
    """A calibrated camera whose projection error grows as the disc crosses the image (here 0 to
    ~7 px over the second half of the frames, on a plate ~65 px across; sample_105's ground fisheye, extrapolating its
    distortion beyond the calibration views, moved a plate 10-20 px across by 4-5 px at 57-59
    deg off axis): the annulus sampled where the model projects it leaves the plate and the line
    angles are wrong; shifted by the drift of the observed silhouette centroid against the
    predicted one it is back on the plate. A constant offset (the detector's own, seen with
    the true cameras too) and the centroid's scatter are left alone: with the true camera there
    is no shift."""
    from trackkit.estimators.spin import SHIFT_DEADBAND_PX, line_angles, plate_shift

    camera, images, centroids, centres, axes, t, release, disc = _rendered_ground_frames(1)
    wrong = _DriftingCamera(camera, float(np.median(centres[:, 0])), 15.0)
    normal = axes[:, 2].mean(axis=0)
    normal /= np.linalg.norm(normal)
    truth = _plate_line_truth(axes, normal)
    shift = plate_shift(wrong, centres, normal, float(disc.diameter), centroids)
    # what the shift should undo: the model's error (its median is ~0 here), less the deadband
    error = camera.project(centres) - wrong.project(centres)
    assert np.max(np.abs(error)) > 6.0
    assert np.max(np.abs(shift - error)) < 0.6 + SHIFT_DEADBAND_PX
    # with the true camera the drift is the centroid's scatter: no shift
    assert np.all(plate_shift(camera, centres, normal, float(disc.diameter), centroids) == 0.0)

    def worst(angle):
        return np.max(np.abs(np.degrees((angle - truth + np.pi / 2) % np.pi - np.pi / 2)))

    unshifted, _ = line_angles(images, (0, 0), 1.0, wrong, centres, normal, float(disc.diameter))
    shifted, _ = line_angles(images, (0, 0), 1.0, wrong, centres, normal, float(disc.diameter), shift=shift)
    assert worst(unshifted) > 10.0
    assert worst(shifted) < 4.0
    fit = fit_spin(t, shifted, 1 / 240)
    assert fit.ok and fit.rate == pytest.approx(release.spin, rel=0.03)


def test_plate_shift_and_line_angles_reject_misshapen_inputs():
    from trackkit.estimators.spin import line_angles, plate_shift

    camera = _rig()["ground"]
    centres = np.array([[0.35, 0.1, 1.3], [0.4, 0.1, 1.3]])
    with pytest.raises(ValueError, match="observed"):
        plate_shift(camera, centres, np.array([0, 0, 1.0]), 0.211, np.zeros((3, 2)))
    images = np.zeros((2, 540, 960), np.uint8)
    with pytest.raises(ValueError, match="shift"):
        line_angles(images, (0, 0), 1.0, camera, centres, np.array([0, 0, 1.0]), 0.211, shift=np.zeros(2))


def test_search_weighs_candidate_tracks_by_the_image_speed_of_a_flying_disc():
    """The search pass's physics weight: a disc flown through the side and ground cameras at
    15-30 m/s moves inside the fan's image-speed range (weight 1); a blob moving at a tenth of
    the slow end (the body, a shadow) is down-weighted enough that a track 10x longer loses."""
    from trackkit.estimators.tracking import _fan_speed_range, _speed_plausibility, _track_speed
    rig = _rig()
    fps = 240.0
    t = np.arange(0.0, 0.1, 1 / fps)
    for role in ("side", "ground"):
        cam = rig[role]
        slow, fast = _fan_speed_range(cam, 1.5)
        assert 0 < slow < fast
        for speed in (15.0, 30.0):
            pos = np.column_stack([speed * t, np.zeros_like(t), 1.5 + 0.0 * t])
            px = cam.project(pos)
            ok = np.all(np.isfinite(px), axis=1) & cam.in_image(px)
            cands = [np.array([[x, y, 100.0]]) for x, y in px[ok]]
            track = [(k, 0) for k in range(len(cands))]
            measured = _track_speed(track, cands, t[ok])
            assert _speed_plausibility(measured, slow, fast) > 0.9, (role, speed, measured, slow)
        assert 10 * _speed_plausibility(0.1 * slow, slow, fast) < 1.0 * 0.2
        assert _speed_plausibility(0.0, slow, fast) > 0.0
    # a constant-velocity track's speed is its velocity's norm
    cands = [np.array([[10.0 + 3.0 * k, 5.0 - 4.0 * k, 50.0]]) for k in range(8)]
    assert _track_speed([(k, 0) for k in range(8)], cands, np.arange(8) / fps) == pytest.approx(5.0 * fps)


def test_attitude_fit_with_the_projection_correction_recovers_exact_outline_silhouettes():
    """Ground camera alone, silhouettes of the exact projected outline (full lens model, no
    linearisation): the linearised model turns the lens's second-order terms into a nose error;
    the correction, evaluated 1.5 deg away from the truth, removes it."""
    from scipy.spatial import ConvexHull

    from trackkit.estimators.geometry import outline_offsets, silhouette_projection_correction
    cam = _rig()["ground"]
    roll, nose, pitch, yaw = np.radians([12.0, 3.0, 6.0, 4.0])
    normal = normal_from_release(roll, nose, pitch, yaw)
    v = 24 * np.array([math.cos(pitch) * math.cos(yaw), math.cos(pitch) * math.sin(yaw), math.sin(pitch)])
    pos = np.array([0.0, 0.0, 1.5]) + v * (np.arange(2, 16) / 240.0)[:, None]
    dense = outline_offsets(0.211, 720) @ plane_basis(normal)
    cov = []
    for p in pos:
        px = cam.project(p + dense) - cam.project(p[None])[0]
        cov.append(polygon_moments(px[ConvexHull(px).vertices][None])[1][0])
    cov = np.array(cov)
    near = normal_from_release(roll + math.radians(1.5), nose - math.radians(1.5), pitch, yaw)
    correction = silhouette_projection_correction(cam, pos, np.broadcast_to(near, pos.shape), 0.211)
    errors = {}
    for name, corr in (("linearised", None), ("corrected", correction)):
        data = [AttitudeData(cam, pos, np.zeros((len(pos), 2)), cov, correction=corr)]
        fit = fit_attitude(data, pitch, yaw, starts=((roll, nose),), robust=False)
        assert fit.ok
        errors[name] = (math.degrees(fit.roll - roll), math.degrees(fit.nose - nose))
    assert abs(errors["linearised"][1]) > 0.08
    assert abs(errors["corrected"][0]) < 0.02 and abs(errors["corrected"][1]) < 0.02


def test_attitude_data_rejects_a_correction_of_the_wrong_shape():
    cam = _rig()["ground"]
    with pytest.raises(ValueError, match="correction"):
        AttitudeData(cam, np.zeros((3, 3)), np.zeros((3, 2)), np.zeros((3, 2, 2)), correction=np.zeros((2, 2, 2)))


def test_plate_line_angles_accept_one_normal_per_frame():
    from trackkit.estimators.spin import line_angles
    rng = np.random.default_rng(5)
    camera = _rig()["ground"]
    images = rng.integers(0, 255, (4, 540, 960), dtype=np.uint8)
    centres = np.array([[0.35 + 0.05 * i, 0.1, 1.5] for i in range(4)])
    normal = np.array([0.1, -0.05, 1.0]) / np.linalg.norm([0.1, -0.05, 1.0])
    one, _ = line_angles(images, (0, 0), 1.0, camera, centres, normal, 0.211)
    each, _ = line_angles(images, (0, 0), 1.0, camera, centres, np.tile(normal, (4, 1)), 0.211)
    assert np.all(np.isfinite(one))
    assert np.array_equal(one, each)
    with pytest.raises(ValueError, match="normal must have shape"):
        line_angles(images, (0, 0), 1.0, camera, centres, np.tile(normal, (3, 1)), 0.211)

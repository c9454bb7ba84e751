"""Release parameters of a throw, measured automatically from its near cameras.

>>> from trackkit.release import measure_release
>>> m = measure_release(session / "throws" / "01", cameras, release_height=1.5)  # doctest: +SKIP
>>> m.parameters["speed_mps"].value, m.parameters["speed_mps"].uncertainty        # doctest: +SKIP
>>> m.row()                                    # a row of release.csv           # doctest: +SKIP

How (details in ``docs/estimators.md``):

1. per camera (``back``, ``side``, ``ground``): find the disc's flight (search pass over every
   frame, luma, reduced region), then measure the disc's silhouette moments in colour around
   the release only (:mod:`trackkit.estimators.tracking`);
2. one motion fit over all cameras' centroids (3D ballistic-with-drag over the first 0.15 s,
   per-camera clock offsets, release at the field origin): speed, pitch, yaw, release point and
   each camera's release instant (:mod:`trackkit.estimators.motion`);
3. one attitude fit over all cameras' silhouettes (real disc outline, perspective, lens):
   roll and nose by inverting ``simcore.release_attitude`` (:mod:`trackkit.estimators.attitude`);
4. spin from the plate line in the ground camera, sampled in the disc's plane
   (:mod:`trackkit.estimators.spin`).

Each value carries a 1-sigma uncertainty (fit covariance scaled by the residuals, times a
coverage factor calibrated on rendered throws, :data:`COVERAGE_FACTORS`) and its provenance.
Anything expected to fail (disc not found, too few frames, poor fit, missing camera or
calibration, unreadable video) leaves that value NaN with a reason and never stops the others.
"""

from __future__ import annotations

import dataclasses
import itertools
import logging
import math
import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

import simcore
from trackkit.columns import MESSAGE, RELEASE_PARAMETERS, STATUS, THROW, uncertainty_column
from trackkit.estimators.attitude import AttitudeData, fit_attitude, normal_rotations
from trackkit.estimators.geometry import (plane_basis, roll_nose_from_normal, silhouette_centroid_offsets,
                                         silhouette_projection_correction)
from trackkit.estimators.motion import CameraTrackData, apparent_major, fit_motion
from trackkit.estimators.spin import fit_spin, line_angles, plate_shift
from trackkit.estimators.tracking import DiscObservations, measure_disc, search_flight
from trackkit.video import VideoError, read_timestamps

__all__ = ["measure_release", "ReleaseMeasurement", "Measured", "CameraTrack", "NEAR_ROLES",
           "COVERAGE_FACTORS", "MODEL_ERROR_FLOORS", "FIT_WINDOW", "reported_uncertainty"]

log = logging.getLogger(__name__)

#: Cameras the release is measured from.
NEAR_ROLES = ("back", "side", "ground")
#: Seconds of flight after the first clean detection used by the fits.
FIT_WINDOW = 0.15
#: Factor applied to each fitted 1-sigma uncertainty (with :data:`MODEL_ERROR_FLOORS` in
#: quadrature) so that the reported uncertainty (``*_unc``) covers the true error in >= 90 % of
#: throws of sessions the calibration never saw. The fitted sigmas are the fits' covariances
#: scaled by their reduced chi-square; factors well above 2 (pitch, roll, spin) measure model
#: errors the covariances do not carry.
#:
#: Rule (``bench_release.py --no-render --calibrate 69 --measured /tmp/cov/measured``, which prints
#: these values under "constants"): training renders only, seeds never benchmarked: train_501..516
#: (4 sample-size throws each; right backhand, left and right forehand, left backhand) and
#: train_601, train_602 (2 and 3 throws at the real cameras' 2704x1520; a third, 603, was not
#: rendered in time). A session shares one disc, colour, scene and camera set, so its throws
#: share an offset, and the unit a new measurement resembles is a session: the floor and factor
#: are the narrowest (smallest median uncertainty) that cover *every* throw of every training
#: session (``_session_rule``). By the split-conformal
#: argument at the session level, a new session exchangeable with the S training sessions then
#: has all its throws covered with probability >= S / (S + 1), each throw at least as often.
#: Earlier rules (a 95th percentile of the training ratios; session 5: widened to cover 95 % of
#: leave-one-session-out throws) covered only 0.6-0.85 of some benchmark groups' pitch, yaw and
#: spin. See docs/estimators.md ("Coverage of every training session").
COVERAGE_FACTORS = {
    "speed_mps": 3.55,
    "pitch_deg": 5.999,
    "nose_deg": 2.865,
    "roll_deg": 5.17,
    "yaw_deg": 3.927,
    "spin_radps": 3.188,
    "spin_frames_per_rev": 3.178,
}
#: Model error (1-sigma, CSV units) added in quadrature to a fit's sigma before the coverage
#: factor: the error the fits' covariances do not carry (the speed's shading bias; nose carries
#: the ground camera's silhouette bias), calibrated with the factor by the rule above (69
#: training throws of 18 sessions; recalibrated in session 7, code key 2c2e57f61236d391). Pitch, roll and yaw came out narrowest with no
#: floor (all factor); none for the spin (its floor would be relative).
MODEL_ERROR_FLOORS = {"speed_mps": 0.059, "nose_deg": 0.5016}


@dataclass(frozen=True)
class Measured:
    """One measured release parameter.

    Attributes
    ----------
    name : str
        Column name (``trackkit.columns.RELEASE_PARAMETERS``).
    value : float
        In CSV units (m/s, degrees, rad/s, frames); NaN when not measured.
    uncertainty : float
        Same units; a bound expected to cover the true error in >= 90 % of throws (the fit's
        1-sigma with :data:`MODEL_ERROR_FLOORS` added in quadrature, times
        :data:`COVERAGE_FACTORS`); NaN when not measured.
    provenance : str
        Cameras, frames and method.
    reason : str
        Why the value is missing ("" when measured).
    """

    name: str
    value: float
    uncertainty: float = math.nan
    provenance: str = ""
    reason: str = ""

    @property
    def ok(self) -> bool:
        return math.isfinite(self.value) and not self.reason


@dataclass(frozen=True)
class CameraTrack:
    """What one camera contributed.

    Attributes
    ----------
    camera : str
        Role / name.
    video : str
        Path of the video ("" if missing).
    frames : ndarray, shape (N,), int
    pts : ndarray, shape (N,), s, video time
    centre : ndarray, shape (N, 2), px
    axes : ndarray, shape (N, 2), px, semi-axes of the area-moment ellipse
    angle : ndarray, shape (N,), rad, major-axis direction
    found : ndarray, shape (N,), bool (clean detections: found and not touching the hand)
    release_time : float
        Video time of the release, s (NaN if unknown).
    release_frame : int
        Frame index nearest to the release, -1 if unknown.
    status : str
        ``"ok"`` or the reason this camera gave nothing.
    decoded : str
        How much of the video the search pass decoded: ``""`` for all of it, else where it
        stopped once the flight was found and gone (``SearchResult.stopped_early``).
    overlays : dict
        Pixel geometry for review (``trackkit.review.CameraReview`` fields): ``"velocity_line"``
        (2, 2) px (5 cm of the fitted velocity from the release point), ``"roll_line"`` (2, 2) px
        (the rim's diameter across the flight at release: its tilt seen from behind is the roll),
        ground camera ``"plate_line"`` (N, 2, 2) px per frame (the measured bottom-plate line,
        NaN where not measured), ``"model_centre"`` (N, 2) px.
    """

    camera: str
    video: str
    frames: NDArray[np.int64] = field(default_factory=lambda: np.zeros(0, np.int64))
    pts: NDArray[np.float64] = field(default_factory=lambda: np.zeros(0))
    centre: NDArray[np.float64] = field(default_factory=lambda: np.zeros((0, 2)))
    axes: NDArray[np.float64] = field(default_factory=lambda: np.zeros((0, 2)))
    angle: NDArray[np.float64] = field(default_factory=lambda: np.zeros(0))
    found: NDArray[np.bool_] = field(default_factory=lambda: np.zeros(0, bool))
    release_time: float = math.nan
    release_frame: int = -1
    status: str = "ok"
    overlays: dict = field(default_factory=dict, repr=False)
    decoded: str = ""


@dataclass(frozen=True)
class ReleaseMeasurement:
    """Release parameters of one throw with uncertainties, provenance and per-camera tracks.

    Attributes
    ----------
    throw : str
    parameters : dict of str to Measured
        Keys :data:`trackkit.columns.RELEASE_PARAMETERS`.
    cameras : dict of str to CameraTrack
    release_position : ndarray, shape (3,), field m (NaN if unknown)
    spin_direction : int
        +1 clockwise seen from above, -1 counter-clockwise, 0 unknown.
    release_height : float
        Measured release height, m (NaN if unknown).
    """

    throw: str
    parameters: dict
    cameras: dict
    release_position: NDArray[np.float64]
    spin_direction: int = 0
    release_height: float = math.nan

    @property
    def status(self) -> str:
        missing = [n for n in RELEASE_PARAMETERS if not self.parameters[n].ok]
        if not missing:
            return "ok"
        return "partial" if len(missing) < len(RELEASE_PARAMETERS) else "failed"

    @property
    def message(self) -> str:
        reasons = [f"{n}: {self.parameters[n].reason}" for n in RELEASE_PARAMETERS if self.parameters[n].reason]
        cams = [f"{c.camera}: {c.status}" for c in self.cameras.values() if c.status != "ok"]
        return "; ".join(dict.fromkeys(cams + reasons))

    def row(self) -> dict:
        """One row of ``release.csv`` (``trackkit.columns.RELEASE_COLUMNS``)."""
        out: dict = {THROW: self.throw}
        for name in RELEASE_PARAMETERS:
            m = self.parameters[name]
            out[name] = m.value
            out[uncertainty_column(name)] = m.uncertainty
        out[STATUS] = self.status
        out[MESSAGE] = self.message
        return out

    def to_release_parameters(self, release_height: float | None = None) -> simcore.ReleaseParameters | None:
        """The measured release for simcore, or None when a parameter is missing."""
        p = self.parameters
        needed = ("speed_mps", "pitch_deg", "nose_deg", "roll_deg", "yaw_deg", "spin_radps")
        if not all(p[n].ok for n in needed):
            return None
        height = release_height if release_height is not None else self.release_height
        if not (height and math.isfinite(height) and height > 0):
            height = simcore.DEFAULT_RELEASE_HEIGHT
        pos = self.release_position
        xy = (float(pos[0]), float(pos[1])) if np.all(np.isfinite(pos[:2])) else (0.0, 0.0)
        try:
            return simcore.ReleaseParameters.from_degrees(
                speed=p["speed_mps"].value, spin=p["spin_radps"].value, pitch=p["pitch_deg"].value,
                roll=p["roll_deg"].value, nose=p["nose_deg"].value, yaw=p["yaw_deg"].value,
                release_height=height, spin_direction=self.spin_direction or 1, release_position=xy)
        except ValueError as exc:
            log.warning("throw %s: measured release not usable: %s", self.throw, exc)
            return None


def _missing(name: str, reason: str) -> Measured:
    return Measured(name, math.nan, math.nan, "", reason)


def reported_uncertainty(name: str, sigma: float) -> float:
    """The uncertainty reported for a fit's 1-sigma ``sigma`` of parameter ``name`` (CSV units):
    :data:`MODEL_ERROR_FLOORS` added in quadrature, times :data:`COVERAGE_FACTORS`."""
    return math.hypot(float(sigma), MODEL_ERROR_FLOORS.get(name, 0.0)) * COVERAGE_FACTORS[name]


def _measured(name: str, value: float, sigma: float, provenance: str) -> Measured:
    if not (math.isfinite(value) and math.isfinite(sigma)):
        return _missing(name, f"fit gave no finite value ({provenance})")
    return Measured(name, float(value), reported_uncertainty(name, sigma), provenance, "")


def _clean_window(obs: DiscObservations) -> NDArray[np.int64]:
    good = np.flatnonzero(obs.found & ~obs.contact)
    if good.size == 0:
        return good
    return good[(obs.pts[good] - obs.pts[good[0]]) <= FIT_WINDOW]


#: Stretch of a camera's decoded frames a review collector keeps, s around the first detection
#: of the disc's track. The fitted release came 0.005-0.29 s before that detection on 52
#: camera tracks of the benchmark's sample throws, and review copies hold 0.1 s before the
#: release to 0.25 s after it (:class:`trackkit.recording.RecordingSettings`; with the release
#: unknown, the video's first 0.35 s); a copy the kept frames do not cover is transcoded from
#: the video instead.
REVIEW_KEEP = (-0.5, 0.35)


def _camera_pass(role: str, video: Path, camera, release_height: float, diameter: float, review=None):
    """Search and measure one camera; returns (observations or None, status, decoded).

    ``decoded`` says where the search pass stopped decoding when it stopped early (the flight
    found and gone), "" when it decoded the whole video or did not run.

    ``review`` (a :class:`trackkit.video.ReviewFrames` or None) is teed the search pass's
    frames and trimmed to :data:`REVIEW_KEEP` around the track; without a track, to the video's
    first ``REVIEW_KEEP[1] - REVIEW_KEEP[0]`` s; emptied when the video cannot be read.
    """
    if camera is None:
        return None, f"no calibration for camera {role!r} (video {video})", ""
    if not video.exists():
        return None, f"no video ({video} does not exist)", ""
    decoded = ""
    try:
        # a search that stops early has still decoded the stretch a review copy keeps
        search = search_flight(video, camera, release_height=release_height, diameter=diameter, tap=review,
                               decode_after_first=0.0 if review is None else REVIEW_KEEP[1])
        if review is not None:
            if search.status == "ok" and len(search.pts):
                first = float(search.pts[0])
                review.keep(first + REVIEW_KEEP[0], first + REVIEW_KEEP[1])
            else:  # no release to centre on: a review copy then shows the video from its start
                review.keep(0.0, REVIEW_KEEP[1] - REVIEW_KEEP[0])
        if search.stopped_early is not None:
            decoded = (f"frames 0-{search.stopped_early} of {len(search.all_pts)} (the search stopped once the "
                       "flight was found and gone)")
        if search.status != "ok":
            return None, f"{search.status} ({video})", decoded
        obs = measure_disc(video, camera, search, diameter=diameter)
    except VideoError as exc:
        if review is not None:
            review.keep(math.nan, math.nan)  # a part of a bad video is no review copy
        return None, str(exc), decoded
    if obs.status != "ok":
        return None, f"{obs.status} ({video})", decoded
    if search.truncated:
        log.warning("%s", search.truncated)
    return obs, "ok", decoded


#: Physically plausible ranges of a release (CSV units). A fit outside them comes from a wrong
#: track (another blob, the hand, a shadow) and is reported missing, never as a value.
PLAUSIBLE = {"speed_mps": (5.0, 40.0), "pitch_deg": (-25.0, 45.0), "roll_deg": (-80.0, 80.0),
             "nose_deg": (-30.0, 30.0), "yaw_deg": (-60.0, 60.0), "spin_radps": (10.0, 400.0)}
#: Release point box, field m: |y| (across) and z (height) of the fitted release position.
RELEASE_BOX = {"abs_y": 1.2, "z": (0.3, 2.6)}
#: Largest RMS of a camera's reprojection residuals over their expected noise in the joint fit.
MAX_NORMALIZED_RMS = 3.0
#: Largest shift of a camera's release instant from its prior, in prior standard deviations.
MAX_TAU_SHIFT = 5.0
#: Fewest clean frames a camera must contribute to the fits.
MIN_FRAMES = 5


def _implausible_motion(motion, values) -> str:
    """Reason the motion fit is physically implausible, or ""."""
    speed, pitch, yaw = values[0], math.degrees(values[1]), math.degrees(values[2])
    for name, value in (("speed_mps", speed), ("pitch_deg", pitch), ("yaw_deg", yaw)):
        lo, hi = PLAUSIBLE[name]
        if not lo <= value <= hi:
            return (f"implausible motion fit ({name} {value:.1f} outside {lo:g}..{hi:g}): "
                    "the tracks are not the disc's flight")
    y, z = float(motion.p0[1]), float(motion.p0[2])
    zlo, zhi = RELEASE_BOX["z"]
    if abs(y) > RELEASE_BOX["abs_y"] or not zlo <= z <= zhi:
        return (f"implausible release point (y {y:.2f} m, z {z:.2f} m; expected |y| <= "
                f"{RELEASE_BOX['abs_y']} m, z {zlo}..{zhi} m): the tracks are not the disc's flight")
    return ""


def _camera_badness(motion) -> dict:
    """Per camera: max(normalised rms / gate, |tau shift| / gate); > 1 fails the consistency gate."""
    return {n: max(motion.normalized_rms.get(n, 0.0) / MAX_NORMALIZED_RMS,
                   abs(motion.tau_shift.get(n, 0.0)) / MAX_TAU_SHIFT) for n in motion.used}


def _rescan_clock(track: CameraTrackData, motion) -> CameraTrackData | None:
    """Give a camera inconsistent with the others a second chance with a free clock offset.

    Scans the release video time over the 0.5 s before the camera's first detection with the
    other cameras' motion held fixed (a camera whose view of the release is hidden starts its
    track late, so its prior is wrong); returns the track with the best offset as a tight prior
    (None if no offset projects). Whether the camera is then consistent is decided by the joint
    refit.
    """
    taus = track.pts[0] - np.arange(0.0, 0.5, 5e-4)
    t = track.pts[None, :] - taus[:, None]  # (T, N)
    pos = motion.p0 + motion.v0 * t[..., None] + 0.5 * motion.a * t[..., None] ** 2
    px = track.camera.project(pos.reshape(-1, 3)).reshape(t.shape + (2,))
    res = (px - track.centre[None]) / track.sigma[None, :, None]
    with np.errstate(invalid="ignore"):
        score = np.sqrt(np.mean(np.sum(res ** 2, axis=2) / 2, axis=1))
    score = np.where(np.isfinite(score), score, np.inf)
    k = int(np.argmin(score))
    if not math.isfinite(score[k]):
        return None
    return dataclasses.replace(track, tau0=float(taus[k]), tau_sigma=1e-3)


def _gated_motion(tracks: list, release_height: float, diameter: float):
    """Joint motion fit with the cross-camera consistency gate.

    A camera whose residuals or clock offset disagree with the others (wrong blob, late track)
    is left out and the rest refitted; it comes back with a rescanned clock offset if that makes
    it consistent (then for the attitude only, with that clock offset in ``MotionFit.tau``).
    Returns (MotionFit or None, {camera name: reason left out}, [cameras re-admitted]).
    """
    dropped: dict[str, str] = {}
    readmitted: list[str] = []
    tracks = list(tracks)
    if not tracks:
        return None, dropped, readmitted
    motion = fit_motion(tracks, release_height=release_height, diameter=diameter)
    if not motion.ok and len(tracks) > 1:
        # a wrong track (another blob) can make the joint fit itself fail: the largest subset of
        # cameras whose fit succeeds, is physically plausible and consistent wins (ties: the
        # least inconsistent); the cameras left out are reported
        options = []
        for size in range(len(tracks) - 1, 0, -1):
            for subset in itertools.combinations(tracks, size):
                fit = fit_motion(list(subset), release_height=release_height, diameter=diameter)
                if not fit.ok or _implausible_motion(fit, fit.derived()[0]):
                    continue
                worst = max(_camera_badness(fit).values()) if size > 1 else (
                    fit.normalized_rms[subset[0].camera.name] / MAX_NORMALIZED_RMS)
                if worst <= 1.0:
                    options.append((-size, worst, list(subset), fit))
            if options:
                break
        if options:
            options.sort(key=lambda o: o[:2])
            _, _, kept, fit = options[0]
            for tr in tracks:
                if all(tr is not k for k in kept):
                    dropped[tr.camera.name] = (f"the joint motion fit failed with it ({motion.message}) and "
                                               "succeeds without it: a wrong track")
                    log.info("motion fit: camera %s left out: %s", tr.camera.name, dropped[tr.camera.name])
            tracks, motion = kept, fit
    while motion.ok and len(tracks) > 1:
        bad = _camera_badness(motion)
        failing = [n for n in bad if bad[n] > 1.0]
        if not failing:
            break
        # which camera to leave out: the one whose removal leaves the others consistent; among
        # equals the least informative about the motion (back, then ground, then side)
        options = []
        for name in failing:
            rest = [tr for tr in tracks if tr.camera.name != name]
            fit = fit_motion(rest, release_height=release_height, diameter=diameter)
            worst_rest = max(_camera_badness(fit).values()) if fit.ok else math.inf
            role = next(getattr(tr.camera, "role", "") for tr in tracks if tr.camera.name == name)
            rank = {"back": 0, "ground": 1, "side": 2}.get(role, 3)
            options.append((max(worst_rest, 1.0), rank, -bad[name], name, fit))
        options.sort(key=lambda o: o[:3])
        _, _, _, worst, base = options[0]
        track = next(tr for tr in tracks if tr.camera.name == worst)
        why = (f"inconsistent with the other cameras (residuals {motion.normalized_rms[worst]:.1f}x the "
               f"expected noise, clock shift {motion.tau_shift[worst]:+.1f} sigma)")
        rest = [tr for tr in tracks if tr is not track]
        if not base.ok:
            break
        retry = _rescan_clock(track, base)
        if retry is not None:
            again = fit_motion(rest + [retry], release_height=release_height, diameter=diameter)
            if again.ok and _camera_badness(again)[worst] <= 1.0:
                # consistent with its own clock: its silhouettes serve the attitude, but the
                # motion stays that of the others (its late stretch would lean on extrapolation)
                tau = dict(base.tau)
                tau[worst] = again.tau[worst]
                motion = dataclasses.replace(base, tau=tau)
                readmitted.append(worst)
                break
        tracks = rest
        motion = base
        dropped[worst] = why
        log.info("motion fit: camera %s left out: %s", worst, why)
    if motion.ok and len(tracks) == 1:
        name = tracks[0].camera.name
        if motion.normalized_rms[name] > MAX_NORMALIZED_RMS:
            motion = dataclasses.replace(motion, ok=False, message=(
                f"motion fit poor: {name} residuals {motion.normalized_rms[name]:.1f}x the expected "
                "noise (a wrong track?)"))
    return motion, dropped, readmitted

#: The attitude's two-fold ambiguity counts as resolved when the other minimum of the cost fits
#: worse by at least this much (delta chi-square, residuals scaled by the fit's reduced chi-square
#: when above 1). One camera seen alone cannot tell a normal tilted toward it from one tilted away
#: (delta chi-square 0.3-0.4 on the rendered throws, the two nose values 20 deg apart); a parameter
#: whose two solutions differ by more than its uncertainty is then missing, not a guess.
AMBIGUITY_DELTA_CHI2 = 9.0

#: Spin per release speed assumed for the precession correction when the spin is not measured,
#: rad/s per m/s (the middle of the study's 4.5-6; the roll rate scales as 1 / spin).
NOMINAL_SPIN_PER_SPEED = 5.25
#: Refits of the attitude with the precession predicted from the previous fit.
PRECESSION_ITERATIONS = 2


def _plausible_attitude(attitude):
    """The fit, or the fit marked failed when its roll or nose is physically implausible."""
    if not attitude.ok:
        return attitude
    for name, value in (("roll_deg", math.degrees(attitude.roll)), ("nose_deg", math.degrees(attitude.nose))):
        lo, hi = PLAUSIBLE[name]
        if not lo <= value <= hi:
            return dataclasses.replace(attitude, ok=False, message=(
                f"implausible attitude fit ({name} {value:.1f} outside {lo:g}..{hi:g})"))
    return attitude


def _ambiguity_reasons(params: dict, alternative, used: dict) -> dict:
    """Reasons to leave out roll/nose when the attitude's two-fold ambiguity is not resolved.

    Parameters
    ----------
    params : dict of str to Measured
        With the measured ``roll_deg`` and ``nose_deg``.
    alternative : tuple (roll, nose, delta_chi2) or None
        :attr:`trackkit.estimators.attitude.AttitudeFit.alternative` of the grid-started fit, rad.
    used : dict of str to int
        Cameras and detections of the fit.

    Returns
    -------
    dict of str to str
        Parameter name -> reason, for each parameter whose other solution fits almost as well
        (:data:`AMBIGUITY_DELTA_CHI2`) and lies outside its uncertainty.
    """
    if alternative is None or not alternative[2] < AMBIGUITY_DELTA_CHI2:
        return {}
    alt = {"roll_deg": math.degrees(alternative[0]), "nose_deg": math.degrees(alternative[1])}
    out = {}
    for name, value in alt.items():
        m = params[name]
        if m.ok and abs(value - m.value) > m.uncertainty:
            out[name] = (f"two-fold attitude ambiguity not resolved ({', '.join(used)} only): "
                         f"{name} {m.value:.1f} and {value:.1f} fit alike (delta chi2 {alternative[2]:.2f} < "
                         f"{AMBIGUITY_DELTA_CHI2:g})")
    return out


def _fitted_release(values, spin_rate: float, attitude, height: float, spin_direction: int,
                    purpose: str) -> simcore.ReleaseParameters | None:
    """The release the fits describe, for the flight model; None (logged) if the model rejects it.

    Parameters
    ----------
    values : ndarray, shape (3,)
        Speed (m/s), pitch (rad), yaw (rad) of the motion fit.
    spin_rate : float, rad/s
    attitude : AttitudeFit
        Its ``roll`` and ``nose``, rad.
    height : float, m
        Release height (at least 0.3 m is used).
    spin_direction : int
    purpose : str
        What the release is for, named in the log message.
    """
    try:
        return simcore.ReleaseParameters(
            speed=float(values[0]), spin=float(spin_rate), pitch=float(values[1]), roll=attitude.roll,
            nose=attitude.nose, yaw=float(values[2]), release_height=max(height, 0.3),
            spin_direction=int(spin_direction))
    except (TypeError, ValueError) as exc:
        log.warning("%s skipped: release not valid for the model (%s)", purpose, exc)
        return None


def _precession_refit(data, times, attitude, values, spin_rate, spin_direction, release_position, diameter,
                      disc, wind, iterations: int = PRECESSION_ITERATIONS):
    """Refit the attitude with each detection's normal turned as the model predicts after release.

    The constant-normal fit sees the disc 0.05-0.15 s after release on average and so measures a
    roll a couple of degrees off (the precession, see
    :func:`trackkit.estimators.attitude.normal_rotations`). The fitted release is simulated, the
    normal's rotation from release to each detection applied to the candidate normals and the
    attitude refitted from the previous solution; repeated ``iterations`` times (default
    :data:`PRECESSION_ITERATIONS`; the correction depends weakly on the release, so this
    converges in one or two).

    Returns the corrected fit, or ``attitude`` unchanged if a refit fails (logged).
    """
    height = float(release_position[2]) if np.all(np.isfinite(release_position)) else simcore.DEFAULT_RELEASE_HEIGHT
    current = attitude
    for _ in range(iterations):
        release = _fitted_release(values, spin_rate, current, height, spin_direction, "precession correction")
        if release is None:
            return current
        corrected = []
        for d, t in zip(data, times):
            rotations = normal_rotations(disc, release, t, wind)
            # the lens's second-order terms across the disc, at the previous solution's normals
            normals = np.einsum("nij,j->ni", rotations, current.normal)
            corrected.append(dataclasses.replace(
                d, rotations=rotations,
                correction=silhouette_projection_correction(d.camera, d.positions, normals, diameter)))
        fit = _plausible_attitude(fit_attitude(corrected, values[1], values[2], diameter=diameter,
                                               starts=((current.roll, current.nose),)))
        if not fit.ok:
            log.warning("precession-corrected attitude fit failed (%s): constant-normal fit kept", fit.message)
            return current
        current = fit
    return current


def _motion_parameters(motion, values, cov, readmitted, dropped, curved: bool = False) -> dict:
    """speed, pitch and yaw as :class:`Measured` from a motion fit, with their provenance."""
    used = ", ".join(f"{n} {motion.used[n]} frames (rms {motion.rms[n]:.2f} px)" for n in motion.used)
    prov = f"joint 3D motion fit over {used}"
    if curved:
        prov += " with the flight model's curvature"
    if readmitted:
        prov += f"; {', '.join(readmitted)}: late track, clock rescanned, attitude only"
    if len(motion.used) > 1:
        prov += "; cameras combined"
    if dropped:
        prov += "; left out: " + "; ".join(f"{n} ({w})" for n, w in dropped.items())
    return {"speed_mps": _measured("speed_mps", values[0], math.sqrt(cov[0, 0]), prov),
            "pitch_deg": _measured("pitch_deg", math.degrees(values[1]), math.degrees(math.sqrt(cov[1, 1])), prov),
            "yaw_deg": _measured("yaw_deg", math.degrees(values[2]), math.degrees(math.sqrt(cov[2, 2])), prov)}


def _plate_line_spin(obs, sel, camera, t, centres, normals, diameter):
    """The spin from the ground camera's plate line, sampled in the plane of ``normals``.

    Parameters
    ----------
    obs : DiscObservations
        The ground camera's.
    sel : ndarray, shape (N,), int
        Its clean frames (indices into ``obs``).
    camera : calibration.Camera
    t : ndarray, shape (N,), s
        The frames' times since release.
    centres : ndarray, shape (N, 3), field m
        The disc's centres at those times (the motion fit's).
    normals : ndarray, shape (3,) or (N, 3)
        The disc's top normal, one or one per frame.
    diameter : float, m

    Returns
    -------
    spin : SpinFit
        Marked failed when its rate is outside the plausible range.
    angle : ndarray, shape (N,), rad
        The line angles in each frame's plane basis.
    period : float, s
        The camera's median frame period.
    """
    crops = obs.crops
    # the annulus placed on the observed plate, not only where the camera model projects it
    # (docs/estimators.md, "Spin with calibrated cameras")
    shift = plate_shift(camera, centres, normals, diameter, obs.centre[sel])
    angle, _ = line_angles(crops["images"][sel], crops["origin"], crops["scale"], camera, centres, normals,
                           diameter, shift=shift)
    period = float(np.median(np.diff(obs.pts)))
    spin = fit_spin(t, angle, period)
    lo, hi = PLAUSIBLE["spin_radps"]
    if spin.ok and not lo <= spin.rate <= hi:
        spin = dataclasses.replace(spin, ok=False, message=f"implausible spin {spin.rate:.0f} rad/s "
                                   f"(outside {lo:g}..{hi:g})")
    return spin, angle, period


def _spin_parameters(spin, period: float, method: str) -> dict[str, Measured]:
    """``spin_radps`` and ``spin_frames_per_rev`` from a plate-line fit (``period``: s per frame)."""
    prov = (f"{method}, {spin.frames} frames, line fit vs time (rms {math.degrees(spin.rms):.1f} deg), "
            f"periodogram {spin.spectral_rate:.1f} rad/s")
    fpr = 2 * math.pi / spin.rate / period
    return {"spin_radps": _measured("spin_radps", spin.rate, spin.rate_sigma, prov),
            "spin_frames_per_rev": _measured("spin_frames_per_rev", fpr, fpr * spin.rate_sigma / spin.rate, prov)}


def _precessed_spin(obs, sel, camera, motion, attitude, values, spin_rate, spin_direction, diameter, disc, wind):
    """The spin refitted from the plate line sampled in the disc's predicted plane at each frame.

    Parameters
    ----------
    obs : DiscObservations
        The ground camera's.
    sel : ndarray, shape (N,), int
        Its clean frames (indices into ``obs``).
    camera : calibration.Camera
    motion : MotionFit
        The final motion fit (positions and the camera's clock).
    attitude : AttitudeFit
        The precession-corrected attitude: its ``normal`` is the release normal.
    values : ndarray, shape (3,)
        Speed (m/s), pitch and yaw (rad) of ``motion``.
    spin_rate : float
        The first pass's rate, rad/s (for the precession, which depends on it weakly).
    spin_direction : int
        The first pass's direction (+1, -1).
    diameter : float, m
    disc : simcore.Disc
    wind : simcore.Wind or None

    Returns
    -------
    (SpinFit, ndarray of shape (N,), ndarray of shape (N, 3), float) or None
        The refit, its line angles (rad, each in its frame's plane basis), those frames'
        normals and the frame period (s); None (logged) when the release cannot be simulated or
        the refit fails or disagrees in direction with the first pass (that one is then kept).
    """
    height = float(motion.p0[2]) if np.all(np.isfinite(motion.p0)) else simcore.DEFAULT_RELEASE_HEIGHT
    release = _fitted_release(values, spin_rate, attitude, height, spin_direction, "precessing-plane spin refit")
    if release is None:
        return None
    t = obs.pts[sel] - motion.tau[camera.name]
    normals = np.einsum("nij,j->ni", normal_rotations(disc, release, t, wind), attitude.normal)
    spin, angle, period = _plate_line_spin(obs, sel, camera, t, motion.position(t), normals, diameter)
    if not (spin.ok and spin.direction == spin_direction):
        log.warning("precessing-plane spin refit rejected (%s; rate %.1f rad/s, direction %+d): first pass kept",
                    spin.message or "reversed", spin.rate, spin.direction)
        return None
    return spin, angle, normals, period


def _attitude_data(tracks, observations, windows, role_of, motion):
    """Per camera the clean detections after the release with the motion fit's positions.

    Returns (list of AttitudeData, list of field-time arrays, s). Detections before the fitted
    release are left out: the disc is still in the hand (partly hidden by it on the back
    camera, where the tracker does not always flag the contact: on sample_104/04 seven such
    silhouettes, 40-50 % visible, pulled the normal ~2 deg).
    """
    data, times = [], []
    for tr in tracks:
        role = role_of[tr.camera.name]
        obs = observations[role]
        sel = windows[role]
        t = obs.pts[sel] - motion.tau[tr.camera.name]
        sel, t = sel[t > 0], t[t > 0]
        pos = motion.position(t)
        px = tr.camera.project(pos)
        px2 = tr.camera.project(motion.position(t + 1e-3))
        data.append(AttitudeData(tr.camera, pos, (px2 - px) / 1e-3, obs.covariance[sel], obs.scale))
        times.append(t)
    return data, times


def _flight_curvature(disc, release, wind):
    """The flight model's displacement beyond its quadratic expansion at release.

    Returns ``c(t) -> (N, 3)`` m (``fit_motion``'s ``curvature``): simulated position minus
    ``p0 + v0 t + a0 t^2 / 2`` with the simulated velocity and acceleration at release; zero
    before release. None if the release cannot be simulated.
    """
    try:
        traj = simcore.simulate(disc, release, wind, output_dt=None)
    except (ValueError, simcore.FlightError) as exc:
        log.warning("flight curvature not simulated (%s)", exc)
        return None
    h = 1e-4
    grid = np.concatenate([[0.0, h], np.arange(2e-3, CURVATURE_SPAN + 1e-9, 2e-3)])
    s = traj.sample(np.minimum(grid, float(traj.t[-1])))
    a0 = (s.velocity[1] - s.velocity[0]) / h
    tt = grid[:, None]
    dev = s.position - (s.position[0] + s.velocity[0] * tt + 0.5 * a0 * tt ** 2)
    dev[:2] = 0.0
    grid = np.concatenate([[0.0], grid[2:]])
    dev = np.concatenate([dev[:1], dev[2:]])

    def curvature(t):
        t = np.clip(np.asarray(t, dtype=float), 0.0, grid[-1])
        return np.stack([np.interp(t, grid, dev[:, i]) for i in range(3)], axis=-1)

    return curvature


#: Seconds after release over which the flight model's curvature is tabulated (covers the fit window).
CURVATURE_SPAN = 0.4


def _curved_motion(tracks, motion, values, attitude, spin_rate, spin_direction, release_height, diameter, disc,
                   wind):
    """The joint motion refitted with the flight model's curvature (``fit_motion(curvature=)``).

    The same cameras as ``motion`` (a camera used for the attitude only keeps its clock), their
    detections after the first fit's release only, centroids corrected for the silhouette's
    predicted offset from the disc centre. Returns
    ``(motion, values, covariance)``, or None (logged) when the release cannot be simulated or
    the refit fails, is implausible or inconsistent (the first fit is then kept).
    """
    height = float(motion.p0[2]) if np.all(np.isfinite(motion.p0)) else simcore.DEFAULT_RELEASE_HEIGHT
    release = _fitted_release(values, spin_rate, attitude, height, spin_direction, "curved-flight motion refit")
    if release is None:
        return None
    curvature = _flight_curvature(disc, release, wind)
    if curvature is None:
        return None
    # only the flight: detections before the fitted release are the disc in the hand (the pull
    # is no ballistic motion, and the hand may hide part of the disc). The silhouette's centroid
    # is not the projected disc centre (the lens bends the image across the disc: 0.5-1 px on the
    # ground camera's fisheye, drifting as the disc flies away): with the attitude known the
    # predicted shift is taken off the measured centroids.
    used = []
    for tr in tracks:
        if tr.camera.name in motion.used:
            after = tr.pts > motion.tau[tr.camera.name]
            pos = motion.position(tr.pts[after] - motion.tau[tr.camera.name])
            shift = silhouette_centroid_offsets(tr.camera, pos, attitude.normal, diameter)
            shift = np.where(np.isfinite(shift), shift, 0.0)
            used.append(dataclasses.replace(tr, pts=tr.pts[after], centre=tr.centre[after] - shift,
                                            sigma=tr.sigma[after], major=tr.major[after]))
    fit = fit_motion(used, release_height=release_height, diameter=diameter, curvature=curvature)
    if not fit.ok:
        log.warning("curved-flight motion refit failed (%s): first fit kept", fit.message)
        return None
    new_values, new_cov = fit.derived()
    bad = _camera_badness(fit)
    if _implausible_motion(fit, new_values) or (len(used) > 1 and max(bad.values()) > 1.0):
        log.warning("curved-flight motion refit implausible or inconsistent: first fit kept")
        return None
    tau = dict(motion.tau)
    tau.update(fit.tau)
    return dataclasses.replace(fit, tau=tau), new_values, new_cov



def measure_release(throw_dir, cameras: dict, *, release_height: float = 1.5, handedness: str = "right",
                    style: str = "backhand", diameter: float = 0.211, throw: str | None = None,
                    videos: dict | None = None, disc: simcore.Disc | None = None,
                    wind: simcore.Wind | None = None, review: dict | None = None) -> ReleaseMeasurement:
    """Measure the release parameters of one throw from its near cameras.

    Parameters
    ----------
    throw_dir : path-like
        ``throws/NN`` with ``back.mp4``, ``side.mp4``, ``ground.mp4`` (any may be missing).
    cameras : dict of str to calibration.Camera
        By role; a missing role makes only its parameters missing.
    release_height : float
        Nominal release height, m (search region and starting point; the measured height is
        reported in ``release_position``).
    handedness, style : str
        ``right``/``left``, ``backhand``/``forehand`` (the spin direction for the precession
        correction when the plate line gives none, and a check of the measured one).
    diameter : float
        Disc diameter, m.
    throw : str, optional
        Throw id (default: the folder name).
    videos : dict of str to path, optional
        Video per role overriding ``throw_dir / f"{role}.mp4"``.
    disc : simcore.Disc, optional
        The disc thrown, for the flight model that predicts how the attitude changes after
        release (default ``simcore.load_disc("dd2")``); ``diameter`` stays the outline's size.
    wind : simcore.Wind, optional
        Wind for that prediction (default still air).
    review : dict of str to trackkit.video.ReviewFrames, optional
        By role: collectors the search pass tees its decoded frames into, so that review copies
        need no second decode; each keeps :data:`REVIEW_KEEP` around its camera's track.

    Returns
    -------
    ReleaseMeasurement
    """
    if not isinstance(throw_dir, (str, os.PathLike)):
        raise TypeError(f"throw_dir must be a path, got {type(throw_dir).__name__}")
    throw_dir = Path(throw_dir)
    if not throw_dir.is_dir():
        raise ValueError(f"throw folder {throw_dir} does not exist")
    if not isinstance(cameras, dict):
        raise TypeError(f"cameras must be a dict role -> calibration.Camera, got {type(cameras).__name__}")
    if handedness not in ("right", "left") or style not in ("backhand", "forehand"):
        raise ValueError(f"handedness must be right/left and style backhand/forehand, got {handedness!r}, {style!r}")
    if disc is None:
        disc = simcore.load_disc("dd2")
    elif not isinstance(disc, simcore.Disc):
        raise TypeError(f"disc must be a simcore.Disc, got {type(disc).__name__}")
    if wind is not None and not isinstance(wind, simcore.Wind):
        raise TypeError(f"wind must be a simcore.Wind or None, got {type(wind).__name__}")
    throw = throw or throw_dir.name
    videos = dict(videos or {})
    observations: dict[str, DiscObservations] = {}
    statuses: dict[str, str] = {}
    decoded: dict[str, str] = {}
    paths: dict[str, Path] = {}
    for role in NEAR_ROLES:
        video = Path(videos.get(role, throw_dir / f"{role}.mp4"))
        paths[role] = video
        obs, status, decoded[role] = _camera_pass(role, video, cameras.get(role), release_height, diameter,
                                                  review=(review or {}).get(role))
        statuses[role] = status
        if obs is not None:
            observations[role] = obs
        else:
            log.info("throw %s, %s camera: %s", throw, role, status)

    # ------------------------------------------------------------------ motion
    tracks = []
    windows = {}
    for role, obs in observations.items():
        sel = _clean_window(obs)
        if sel.size < MIN_FRAMES:
            statuses[role] = f"disc seen clearly in only {sel.size} frames after the release ({paths[role]})"
            continue
        windows[role] = sel
        period = float(np.median(np.diff(obs.pts))) if obs.pts.size > 1 else 1 / 240
        sigma = np.maximum(obs.sigma[sel], 0.3 / obs.scale)
        tracks.append(CameraTrackData(cameras[role], obs.pts[sel], obs.centre[sel], sigma,
                                      apparent_major(obs.covariance[sel]), float(obs.pts[sel[0]] - 3 * period),
                                      4 * period))
    params: dict[str, Measured] = {}
    role_of = {cameras[r].name: r for r in observations}
    motion, dropped, readmitted = _gated_motion(tracks, release_height, diameter)
    for name, why in dropped.items():
        role = role_of[name]
        statuses[role] = f"{why} ({paths[role]})"
        windows.pop(role, None)
    tracks = [tr for tr in tracks if tr.camera.name not in dropped]
    if readmitted:
        log.info("throw %s: %s used for the attitude with a rescanned clock", throw, ", ".join(readmitted))
    release_position = np.full(3, np.nan)
    values = cov = None
    if motion is not None and motion.ok:
        values, cov = motion.derived()
        implausible = _implausible_motion(motion, values)
        if implausible:
            motion = dataclasses.replace(motion, ok=False, message=implausible)
    if motion is None or not motion.ok:
        reason = "no camera saw the disc fly clearly" if motion is None else motion.message
        for name in ("speed_mps", "pitch_deg", "yaw_deg"):
            params[name] = _missing(name, reason)
    else:
        params.update(_motion_parameters(motion, values, cov, readmitted, dropped))
        release_position = motion.p0.copy()

    # ------------------------------------------------------------------ attitude
    attitude = None
    alternative = None  # the other minimum of the first (grid-started) attitude fit
    if motion is not None and motion.ok:
        data, times = _attitude_data(tracks, observations, windows, role_of, motion)
        # first with the normal held at its release value (the spin fit needs a plane; the
        # silhouettes' mean normal serves it), then corrected for the precession after the spin
        attitude = _plausible_attitude(fit_attitude(data, values[1], values[2], diameter=diameter))
        alternative = attitude.alternative

    # ------------------------------------------------------------------ spin
    spin_direction = 0
    plate = None  # (frames of the ground observations, line angle, (N, 3) normal of its plane basis)
    if "ground" in windows and attitude is not None and attitude.ok:
        obs = observations["ground"]
        sel = windows["ground"]
        cam = cameras["ground"]
        t = obs.pts[sel] - motion.tau[cam.name]
        spin, angle, period = _plate_line_spin(obs, sel, cam, t, motion.position(t), attitude.normal, diameter)
        if spin.ok:
            params.update(_spin_parameters(spin, period, "ground camera plate line"))
            spin_direction = spin.direction
            plate = (obs.frames[sel], angle, np.tile(attitude.normal, (sel.size, 1)))
        else:
            for name in ("spin_radps", "spin_frames_per_rev"):
                params[name] = _missing(name, spin.message)
    for name in ("spin_radps", "spin_frames_per_rev"):
        if name not in params:
            reason = (statuses.get("ground", "") if "ground" not in windows else
                      "needs the disc attitude and positions")
            params[name] = _missing(name, f"ground camera: {reason}")

    # ------------------------------------------------------------------ attitude after release
    if attitude is not None and attitude.ok:
        spin_rate = (params["spin_radps"].value if params["spin_radps"].ok
                     else NOMINAL_SPIN_PER_SPEED * values[0])
        # the spin direction decides the sign of the precession: the plate line's when measured
        # (what to_release_parameters passes on), else the declared style's (right backhand and
        # left forehand spin clockwise seen from above)
        declared = 1 if (handedness, style) in (("right", "backhand"), ("left", "forehand")) else -1
        direction = spin_direction or declared
        if spin_direction and spin_direction != declared:
            log.warning("throw %s: plate-line spin direction %+d disagrees with a %s-handed %s (%+d); the "
                        "measured direction is used", throw, spin_direction, handedness, style, declared)
        constant = attitude
        attitude = _precession_refit(data, times, attitude, values, spin_rate, direction, release_position,
                                     diameter, disc, wind)
        log.info("throw %s: precession-corrected attitude roll %.2f -> %.2f deg, nose %.2f -> %.2f deg", throw,
                 math.degrees(constant.roll), math.degrees(attitude.roll), math.degrees(constant.nose),
                 math.degrees(attitude.nose))
        # the motion again with the flight model's departure from a constant acceleration, then
        # the attitude with the refined positions and velocity (nose is relative to it)
        curved = _curved_motion(tracks, motion, values, attitude, spin_rate, direction, release_height, diameter,
                                disc, wind)
        if curved is not None:
            log.info("throw %s: curved-flight motion refit: speed %.3f -> %.3f m/s, pitch %.2f -> %.2f deg, "
                     "yaw %.2f -> %.2f deg", throw, values[0], curved[1][0], math.degrees(values[1]),
                     math.degrees(curved[1][1]), math.degrees(values[2]), math.degrees(curved[1][2]))
            motion, values, cov = curved
            params.update(_motion_parameters(motion, values, cov, readmitted, dropped, curved=True))
            release_position = motion.p0.copy()
            data, times = _attitude_data(tracks, observations, windows, role_of, motion)
            attitude = _precession_refit(data, times, attitude, values, spin_rate, direction, release_position,
                                         diameter, disc, wind, iterations=1)
    if attitude is not None:
        attitude = _plausible_attitude(attitude)
        if attitude.ok and plate is not None:
            # the plate line again, sampled in the plane of the disc as it precesses (the first
            # pass held the silhouettes' mean normal over the window: full_201/05 spun 0.61 %
            # slow so, 0.18 % with the true normal per frame)
            again = _precessed_spin(observations["ground"], windows["ground"], cameras["ground"], motion, attitude,
                                    values, params["spin_radps"].value, spin_direction, diameter, disc, wind)
            if again is not None:
                spin, angle, normals, period = again
                params.update(_spin_parameters(spin, period, "ground camera plate line in the precessing disc plane"))
                plate = (plate[0], angle, normals)
        if attitude.ok:
            # nose is relative to the velocity: the launch angle's uncertainty adds to it
            h = 1e-4
            r_p, n_p, _ = roll_nose_from_normal(attitude.normal, values[1] + h, values[2])
            r_y, n_y, _ = roll_nose_from_normal(attitude.normal, values[1], values[2] + h)
            jac = np.array([[(r_p - attitude.roll) / h, (r_y - attitude.roll) / h],
                            [(n_p - attitude.nose) / h, (n_y - attitude.nose) / h]])
            total = attitude.covariance + jac @ cov[1:3, 1:3] @ jac.T
            used = ", ".join(f"{n} {k} frames" for n, k in attitude.used.items())
            prov = (f"silhouette-moment attitude fit over {used} (chi2 {attitude.chi2:.2f}); normal turned "
                    "per detection by the simulated precession")
            if len(attitude.used) > 1:
                prov += "; cameras combined"
            params["roll_deg"] = _measured("roll_deg", math.degrees(attitude.roll), math.degrees(math.sqrt(total[0, 0])), prov)
            params["nose_deg"] = _measured("nose_deg", math.degrees(attitude.nose), math.degrees(math.sqrt(total[1, 1])), prov)
            for name, reason in _ambiguity_reasons(params, alternative, attitude.used).items():
                log.info("throw %s: %s %s", throw, name, reason)
                params[name] = _missing(name, reason)
    for name in ("roll_deg", "nose_deg"):
        if name not in params:
            reason = ("needs the motion fit (pitch, yaw, disc positions)" if motion is None or not motion.ok
                      else attitude.message if attitude is not None else "no silhouettes")
            params[name] = _missing(name, reason)

    # ------------------------------------------------------------------ per-camera tracks
    tracks_out = {}
    for role in NEAR_ROLES:
        obs = observations.get(role)
        video = str(paths[role]) if paths[role].exists() else ""
        if obs is None:
            tracks_out[role] = CameraTrack(role, video, status=statuses[role], decoded=decoded[role])
            continue
        from trackkit.estimators.geometry import moments_to_ellipse
        axes, ang = moments_to_ellipse(np.nan_to_num(obs.covariance))
        tau = motion.tau.get(cameras[role].name, math.nan) if motion is not None and motion.ok else math.nan
        frame = -1
        if math.isfinite(tau):
            # the frame nearest the release among all the video's frames (the release can lie
            # before the first measured frame when the disc was hidden at first)
            try:
                every_pts = read_timestamps(paths[role], strict=False)
            except VideoError:
                every_pts = np.zeros(0)
            if every_pts.size:
                frame = int(np.argmin(np.abs(every_pts - tau)))
            else:
                frame = int(obs.frames[int(np.argmin(np.abs(obs.pts - tau)))])
        overlays = {}
        if motion is not None and motion.ok:
            t = obs.pts - tau
            pos = motion.position(t)
            overlays["model_centre"] = cameras[role].project(pos)
            overlays["velocity_line"] = cameras[role].project(np.stack([motion.p0, motion.p0 + 0.05 * motion.v0]))
            if attitude is not None and attitude.ok:
                # the rim plane's line across the flight (its tilt seen from behind is the roll)
                across = np.cross(attitude.normal, motion.v0)
                across *= diameter / 2 / max(float(np.linalg.norm(across)), 1e-12)
                overlays["roll_line"] = cameras[role].project(np.stack([motion.p0 - across, motion.p0 + across]))
                if role == "ground" and plate is not None:
                    lines = np.full((obs.frames.size, 2, 2), np.nan)
                    index = {int(f): i for i, f in enumerate(obs.frames)}
                    # each angle in the plane basis it was measured in
                    for f, line_angle, basis, p in zip(plate[0], plate[1], plane_basis(plate[2]),
                                                       pos[np.isin(obs.frames, plate[0])]):
                        if math.isfinite(line_angle):
                            d = 0.8 * diameter / 2 * (math.cos(line_angle) * basis[0] + math.sin(line_angle) * basis[1])
                            lines[index[int(f)]] = cameras[role].project(np.stack([p - d, p + d]))
                    overlays["plate_line"] = lines
        clean = np.zeros(obs.found.size, bool)
        clean[windows.get(role, np.zeros(0, int))] = True
        tracks_out[role] = CameraTrack(role, video, obs.frames, obs.pts, obs.centre, axes, ang, clean, tau, frame,
                                       statuses[role], overlays, decoded[role])
    height = float(release_position[2]) if np.all(np.isfinite(release_position)) else math.nan
    params = {name: params[name] for name in RELEASE_PARAMETERS}
    return ReleaseMeasurement(throw, params, tracks_out, release_position, spin_direction, height)

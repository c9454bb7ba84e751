"""``trackkit process``: measure, simulate and compare every throw of a session folder.

Per throw (:func:`process_throw`):

1. release parameters from the near cameras (:func:`trackkit.release.measure_release`); values a
   throw's ``release = {...}`` table in session.toml gives fill parameters the cameras could not
   measure (hand-measured, as in the study);
2. the drone path (:func:`trackkit.drone_path.track_drone_clip`: one decoding pass for the calibration package's
   per-frame ground map of the throw's drone clip and the tracking, run in a thread beside step 1),
   or the throw's ``tracker.txt`` (a Tracker export) when there is no drone video;
3. the yaw: the near cameras' yaw and the drone path's initial heading, combined by inverse
   variance (the provenance says which and how);
4. the simulation (simcore) with the session's wind, iterated with the drone path's parallax
   correction (the path is re-mapped with the simulated heights, the release time and heading
   re-fitted, the throw simulated again);
5. a Monte Carlo over the measured uncertainties (landing points, landing area polygon, m^2);
6. the comparison (simcore.compare_paths, paths aligned at release).

A throw that fails at any step gets a row whose ``status`` and ``message`` say why; the session
goes on. Outputs (docs/process.md): ``release.csv``, ``comparison.csv``, ``paths/``,
``summary.png``, ``manifest.json``, ``<throw>.rrd`` and ``session.rrd``; every file is written
atomically. Per-throw results are cached under ``OUT/.cache/<throw>/`` by a key of the input
hashes, the calibration, the settings and the toolkit version (:mod:`trackkit.manifest`).
"""

from __future__ import annotations

import concurrent.futures as futures
import json
import logging
import functools
import math
import multiprocessing
import os
import time
import traceback
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np
import pandas as pd

from trackkit.columns import (COMPARISON_COLUMNS, MEASURED_PATH_COLUMNS, MESSAGE, RELEASE_COLUMNS,
                              RELEASE_PARAMETERS, SIMULATED_PATH_COLUMNS, STATUS, THROW, uncertainty_column)
from trackkit.drone_path import (REGISTRATION_WORK_WIDTH, DronePath, DroneTrackSettings, ShapeNuisance,
                                  release_from_track)
from trackkit.io import atomic_write_text
from trackkit.manifest import cache_key, hash_files, jsonable, toolkit_version, write_manifest
from trackkit.session import Session, Throw, load_session, select_throws

logger = logging.getLogger(__name__)

__all__ = ["ProcessSettings", "ProcessResult", "ThrowResult", "process_session", "process_throw",
           "combine_estimates", "COMPARISON_EXTRA_COLUMNS"]

NEAR_ROLES = ("back", "side", "ground")
#: Columns of comparison.csv after the contract's :data:`trackkit.columns.COMPARISON_COLUMNS`.
COMPARISON_EXTRA_COLUMNS: tuple[str, ...] = (
    "landing_distance_m", "measured_landing_x", "measured_landing_y", "simulated_landing_x", "simulated_landing_y",
    "flight_time_s", "path_points", "release_time_drone_s", "drone_yaw_deg", "drone_yaw_unc_deg", "measured_source",
)
_CACHE_FORMAT = 1
#: comparison.csv columns measured at the landing: NaN when the drone did not see the disc land
_LANDING_COLUMNS = ("measured_length_m", "length_error_m", "lateral_error_m", "landing_distance_m",
                    "measured_landing_x", "measured_landing_y")
_DRONE_YAW_FLOOR_DEG = 0.3  # systematic floor of the drone heading (registration, parallax)
#: rad/s per m/s: spin of a nominal throw (an advance ratio of the study's throws, ~5 rad/s per m/s)
_NOMINAL_SPIN_PER_SPEED = 5.2
#: Uncertainty of hand-measured parameters without one: the study's measurement intervals (CSV units).
_STUDY_INTERVALS = {"speed_mps": 0.6, "spin_radps": 2.0, "pitch_deg": 2.0, "roll_deg": 5.0, "nose_deg": 2.0,
                    "yaw_deg": 2.0}


# ------------------------------------------------------------------------------------ settings
@dataclass(frozen=True)
class ProcessSettings:
    """How ``trackkit process`` runs.

    Attributes
    ----------
    jobs : int
        Throws processed in parallel (worker processes).
    monte_carlo_samples : int
        Monte Carlo throws per throw (>= 3; 0 skips the Monte Carlo).
    recording : bool
        Write the rerun recordings (``<throw>.rrd``, ``session.rrd``).
    connect : str or None
        Stream the recordings to a running viewer (``""``: rerun's default address).
    serve : bool
        Serve the recordings to a web viewer.
    force : bool
        Recompute every throw even when its cached results match.
    seed : int
        Seed of the Monte Carlo samples (throw ``i`` uses ``seed + i``).
    parallax_iterations : int
        Rounds of (simulate -> re-map the drone path with the simulated heights).
    fit_parallax_heights : bool
        Map the drone path with the heights of the measured release whose nose, roll and wind
        are fitted to the whole drone path (``_height_flight``), not of the measured release
        itself; the reported simulation is the measured release's either way.
    drone : DroneTrackSettings
    registration_min_inliers : int
        Feature matches a drone frame needs to be registered on its own (calibration's
        ``register_drone_video``; fewer are interpolated). A hovering drone over mown grass in
        compressed video gives 30-50 matches per frame, which register to well under a pixel.
    registration_stride : int
        Register every n-th drone frame and interpolate the others
        (:func:`trackkit.drone_path.clip_ground_map`).
    registration_work_width : int
        px: drone frames wider than this are registered on a copy of this width (the feature
        matching's cost grows with the pixels). 1280 px is the sample preset's own width, where
        the benchmark throws meet the drone targets with margin; a 4K frame is registered at a
        third of its width (full_201 throw 01: path RMS 0.040 -> 0.045 m, landing 0.031 ->
        0.033 m against 1920 px, the drone pass 27 % faster; docs/process.md).
    progress : bool
        tqdm progress bars (per throw and camera).
    """

    jobs: int = 1
    monte_carlo_samples: int = 500
    recording: bool = True
    connect: str | None = None
    serve: bool = False
    force: bool = False
    seed: int = 0
    parallax_iterations: int = 2
    fit_parallax_heights: bool = True
    drone: DroneTrackSettings = field(default_factory=DroneTrackSettings)
    registration_min_inliers: int = 15
    registration_stride: int = 3
    registration_work_width: int = REGISTRATION_WORK_WIDTH
    progress: bool = True

    def __post_init__(self) -> None:
        if isinstance(self.jobs, bool) or not isinstance(self.jobs, int) or self.jobs < 1:
            raise ValueError(f"jobs: expected an integer >= 1, got {self.jobs!r}")
        samples = self.monte_carlo_samples
        if isinstance(samples, bool) or not isinstance(samples, int) or (samples != 0 and samples < 3):
            raise ValueError(f"monte_carlo_samples: expected 0 (no Monte Carlo) or an integer >= 3, got {samples!r}")
        if self.parallax_iterations < 0:
            raise ValueError(f"parallax_iterations: expected >= 0, got {self.parallax_iterations}")
        width = self.registration_work_width
        if isinstance(width, bool) or not isinstance(width, int) or width < 64:
            raise ValueError(f"registration_work_width: expected an integer >= 64 (px), got {width!r}")

    def key_fields(self) -> dict[str, Any]:
        """The settings that change a throw's results (part of the cache key)."""
        return {"monte_carlo_samples": self.monte_carlo_samples, "seed": self.seed,
                "parallax_iterations": self.parallax_iterations, "fit_parallax_heights": self.fit_parallax_heights,
                "drone": asdict(self.drone),
                "registration_min_inliers": self.registration_min_inliers,
                "registration_stride": self.registration_stride,
                "registration_work_width": self.registration_work_width,
                "recording": self.recording}


# ------------------------------------------------------------------------------------ results
@dataclass(frozen=True, eq=False)
class ThrowResult:
    """Everything ``trackkit process`` found for one throw.

    Attributes
    ----------
    throw : str
    status : str
        ``"ok"``, ``"partial"`` (some parameter or the comparison is missing) or ``"failed"``.
    message : str
        What is missing and why.
    release_row : dict
        ``release.csv`` row (:data:`trackkit.columns.RELEASE_COLUMNS`).
    comparison_row : dict
        ``comparison.csv`` row (contract columns + :data:`COMPARISON_EXTRA_COLUMNS`).
    provenance : dict
        Parameter name -> where its value came from.
    measured : pandas.DataFrame or None
        ``t, x, y`` (s since release, field m).
    drone_track : pandas.DataFrame or None
        Per-frame drone track (:meth:`DronePath.to_frame`).
    simulated : pandas.DataFrame or None
        Simulated path (:data:`trackkit.columns.SIMULATED_PATH_COLUMNS`).
    landing : ndarray, shape (L, 2), or None
        Monte Carlo landing points, field m.
    landing_area : ndarray, shape (P, 2), or None
        Landing-area outline (closed ring), field m.
    timings : dict
        Seconds per step.
    key : str
        Cache key.
    cached : bool
        Reused from the cache.
    recording : str
        Path of the throw's .rrd, or why there is none.
    """

    throw: str
    status: str
    message: str
    release_row: dict
    comparison_row: dict
    provenance: dict = field(default_factory=dict)
    measured: pd.DataFrame | None = None
    drone_track: pd.DataFrame | None = None
    simulated: pd.DataFrame | None = None
    landing: np.ndarray | None = None
    landing_area: np.ndarray | None = None
    timings: dict = field(default_factory=dict)
    key: str = ""
    cached: bool = False
    recording: str = ""

    @property
    def ok(self) -> bool:
        return self.status == "ok"


@dataclass(frozen=True, eq=False)
class ProcessResult:
    """Outcome of :func:`process_session`.

    Attributes
    ----------
    session : pathlib.Path
    out_dir : pathlib.Path
    throws : tuple of ThrowResult
    outputs : dict of str to pathlib.Path
        Name -> written file (``release.csv``, ``comparison.csv``, ``summary.png``, ...).
    calibration : str
        ``"ok"``, ``"reused"`` or what went wrong.
    seconds : float
    """

    session: Path
    out_dir: Path
    throws: tuple[ThrowResult, ...]
    outputs: Mapping[str, Path]
    calibration: str = "ok"
    seconds: float = 0.0

    @property
    def all_ok(self) -> bool:
        """Every throw fully measured, simulated and compared."""
        return bool(self.throws) and all(t.ok for t in self.throws)

    def describe(self) -> str:
        """A short report: one line per throw and where the results are."""
        lines = [f"processed {len(self.throws)} throw(s) of {self.session} in {self.seconds:.1f} s "
                 f"(calibration: {self.calibration})"]
        for t in self.throws:
            row = t.release_row
            comp = t.comparison_row

            def fmt(value, digits=1):
                return "-" if value is None or not np.isfinite(value) else f"{value:.{digits}f}"

            lines.append(
                f"  throw {t.throw}: {t.status}{' (cached)' if t.cached else ''}; speed {fmt(row.get('speed_mps'))} m/s, "
                f"yaw {fmt(row.get('yaw_deg'))} deg; measured {fmt(comp.get('measured_length_m'))} m, "
                f"simulated {fmt(comp.get('simulated_length_m'))} m, path RMS {fmt(comp.get('path_rms_m'), 2)} m"
                + (f" - {t.message}" if t.message else ""))
        lines.append(f"results in {self.out_dir}:")
        for name, path in self.outputs.items():
            lines.append(f"  {name}: {path}")
        return "\n".join(lines)


# ------------------------------------------------------------------------------------ helpers
def combine_estimates(estimates: Sequence[tuple[float, float, str]]) -> tuple[float, float, str]:
    """Inverse-variance weighted mean of independent estimates of one angle or quantity.

    Parameters
    ----------
    estimates : sequence of (value, sigma, label)
        NaN values are skipped; a NaN or non-positive sigma makes the estimate unusable unless
        it is the only one.

    Returns
    -------
    value, sigma, provenance : float, float, str
    """
    usable = [(v, s, label) for v, s, label in estimates if np.isfinite(v) and np.isfinite(s) and s > 0]
    if not usable:
        finite = [(v, s, label) for v, s, label in estimates if np.isfinite(v)]
        if finite:
            return finite[0][0], float("nan"), finite[0][2]
        return float("nan"), float("nan"), ""
    if len(usable) == 1:
        return usable[0][0], usable[0][1], usable[0][2]
    weights = np.array([1 / s**2 for _, s, _ in usable])
    values = np.array([v for v, _, _ in usable])
    value = float(np.sum(weights * values) / weights.sum())
    sigma = float(math.sqrt(1 / weights.sum()))
    parts = [f"{label}: {v:.2f} +- {s:.2f} (weight {w / weights.sum():.2f})" for (v, s, label), w in zip(usable, weights)]
    return value, sigma, "inverse-variance mean of " + "; ".join(parts)


def _spin_direction(handedness: str, style: str) -> int:
    """+1 (clockwise from above) for right backhand / left forehand, else -1."""
    return 1 if (handedness == "right") == (style == "backhand") else -1


def _empty_release_row(throw: str) -> dict:
    row = {c: float("nan") for c in RELEASE_COLUMNS}
    row[THROW] = throw
    row[STATUS] = ""
    row[MESSAGE] = ""
    return row


def _empty_comparison_row(throw: str) -> dict:
    row = {c: float("nan") for c in COMPARISON_COLUMNS + COMPARISON_EXTRA_COLUMNS}
    row[THROW] = throw
    row[STATUS] = ""
    row[MESSAGE] = ""
    row["measured_source"] = ""
    row["path_points"] = 0
    return row


@dataclass
class _Parameter:
    value: float = float("nan")
    uncertainty: float = float("nan")
    provenance: str = ""
    reason: str = ""


def _session_release(session_doc: Mapping[str, Any], throw: Throw) -> dict[str, float]:
    """The throw's ``release = {...}`` table of session.toml (CSV names and units), if any."""
    for entry in session_doc.get("throws", []) or []:
        if isinstance(entry, Mapping) and str(entry.get("id")) == throw.id and isinstance(entry.get("release"), Mapping):
            table = entry["release"]
            out = {}
            for name in RELEASE_PARAMETERS:
                if name in table:
                    value = table[name]
                    if isinstance(value, bool) or not isinstance(value, (int, float)):
                        raise ValueError(f"session.toml: throws[id={throw.id}].release.{name}: expected a number, got {value!r}")
                    out[name] = float(value)
                unc = uncertainty_column(name)
                if unc in table:
                    out[unc] = float(table[unc])
            return out
    return {}


# ------------------------------------------------------------------------------------ one throw
@dataclass(frozen=True)
class _Context:
    """What a worker needs to process a throw (picklable)."""

    session_dir: Path
    out_dir: Path
    cameras_toml: Path | None
    settings: ProcessSettings
    index: int


def _load_cameras(path: Path | None) -> tuple[dict, dict, str]:
    """cameras.toml -> ({role: Camera}, {role: extras}, problem)."""
    if path is None or not path.is_file():
        return {}, {}, "no calibration (calibration/cameras.toml missing)"
    from calibration.files import load_camera_records

    try:
        records, _ = load_camera_records(path)
    except ValueError as exc:
        return {}, {}, str(exc)
    cameras, extras = {}, {}
    for record in records.values():
        cameras.setdefault(record.camera.role, record.camera)
        extras.setdefault(record.camera.role, dict(record.extras))
    return cameras, extras, ""


def _measure_release(session: Session, throw: Throw, disc, cameras: dict, calibration_problem: str, settings,
                     review: dict | None = None) -> tuple:
    """(parameters {name: _Parameter}, release_position (3,), measurement or None).

    ``disc`` is the throw's :class:`simcore.Disc` (its outline's size and its flight model, which
    predicts the attitude's change and the path's curvature after release). ``review`` goes to
    :func:`trackkit.release.measure_release` (the review copies' pictures).
    """
    params = {name: _Parameter() for name in RELEASE_PARAMETERS}
    position = np.full(3, np.nan)
    measurement = None
    near = {role: cameras[role] for role in NEAR_ROLES if role in cameras}
    try:
        from trackkit.release import measure_release
    except ImportError as exc:
        reason = f"near-camera release measurement not available ({exc})"
        for p in params.values():
            p.reason = reason
        return params, position, None
    if not near:
        reason = f"no calibrated near camera: {calibration_problem or 'cameras.toml has no back/side/ground camera'}"
        for p in params.values():
            p.reason = reason
        return params, position, None
    try:
        measurement = measure_release(throw.folder, near, release_height=throw.release_height,
                                      handedness=session.handedness, style=session.style,
                                      diameter=float(disc.diameter), disc=disc, wind=throw.wind, review=review)
    except Exception as exc:  # one bad throw never stops the session
        logger.exception("throw %s: release measurement failed", throw.id)
        reason = f"release measurement failed: {type(exc).__name__}: {exc}"
        for p in params.values():
            p.reason = reason
        return params, position, None
    for name in RELEASE_PARAMETERS:
        measured = measurement.parameters.get(name)
        if measured is None:
            params[name].reason = "not reported by trackkit.release"
            continue
        params[name] = _Parameter(float(measured.value), float(measured.uncertainty), str(measured.provenance),
                                  str(measured.reason))
    position = np.asarray(getattr(measurement, "release_position", position), dtype=float).reshape(-1)[:3]
    return params, position, measurement


def _drone_path(session: Session, throw: Throw, cameras: dict, extras: dict, release_xy, settings: ProcessSettings,
                notes: list[str], review_copy: Path | None = None) -> tuple[DronePath | None, Any, str, Any]:
    """(DronePath or None, ground map result or None, why not, teed review copy or None).

    One decoding pass of the drone clip (:func:`trackkit.drone_path.track_drone_clip`): the
    ground control in frame 0, the registration and the tracking on the same decoded frames,
    and, with ``review_copy``, the recording's AV1 copy encoded from them by the review encoder
    process (a Future of its path; the path itself when the pass encoded it; :func:`_review_copy`
    takes either).
    """
    video = throw.videos.get("drone")
    if video is None:
        return None, None, throw.missing.get("drone", "no drone video"), None
    from calibration.session import load_calibration_config
    from trackkit.drone_path import ReviewCopyRequest, track_drone_clip

    try:
        gcps = load_calibration_config(session.folder).ground_control
    except ValueError as exc:
        return None, None, f"ground control points: {exc}", None
    camera = cameras.get("drone")
    entry = session.camera_for_role("drone")
    height = entry.height if entry is not None and entry.height else extras.get("drone", {}).get("height")
    request = None
    if review_copy is not None:
        from trackkit.recording import RecordingSettings

        recording = RecordingSettings()
        # the copy starts before the first detection by the recording's margin plus the largest
        # gap the release may have before it, and ends the recording's margin after the landing
        from trackkit.review_encoder import shared_encoder

        request = ReviewCopyRequest(review_copy, max_width=recording.drone_max_width,
                                    lead=recording.drone_margin[0] + settings.drone.max_release_gap,
                                    tail=recording.drone_margin[1], crf=recording.crf, preset=recording.preset,
                                    encoder=shared_encoder(recording.jobs))

    def run(points):
        return track_drone_clip(video, points, camera=camera, height=height, release_xy=release_xy,
                                release_height=throw.release_height, settings=settings.drone,
                                stride=settings.registration_stride, min_inliers=settings.registration_min_inliers,
                                work_width=settings.registration_work_width,
                                review_copy=request, progress=f"throw {throw.id} drone" if settings.progress else False)

    clip = run(gcps)
    ground = clip.ground
    if not ground.ok and clip.frames_decoded <= 1 and camera is not None and gcps and all(g.pixel is None for g in gcps):
        # cones not found in this clip (frame 0 only was decoded): look where the calibrated drone saw them
        from dataclasses import replace as _replace

        hints = camera.project(np.array([[g.x, g.y, 0.0] for g in gcps]))
        hinted = [_replace(g, pixel=(float(u), float(v))) for g, (u, v) in zip(gcps, hints)]
        retry = run(hinted)
        if retry.ground.ok:
            notes.append("drone: ground control from the calibrated drone pose (cones not found in this clip: "
                         f"{ground.reason})")
            clip, ground = retry, retry.ground
    if not ground.ok:
        return None, ground, f"drone ground map: {ground.reason}", None
    notes.extend(f"drone: {w}" for w in ground.warnings)
    path = clip.path
    if path is None or not path.ok:
        why = "no path" if path is None else f"{path.status}: {path.message}"
        return None, ground, f"drone path: {why}", clip.review_job or clip.review_copy
    return path, ground, "", clip.review_job or clip.review_copy


def _timed(function, *args, **kwargs) -> tuple[Any, float]:
    """(function's result, seconds it took) - for a step run in another thread."""
    clock = time.perf_counter()
    return function(*args, **kwargs), time.perf_counter() - clock


class _NearReviewCopies:
    """The near cameras' AV1 review copies, encoded in the background while the throw goes on.

    A copy holds ``RecordingSettings.near_copy_window`` around its camera's measured release, or
    the video's start when the release is unknown. It is encoded from the frames the release's
    search pass teed into :attr:`collectors` (a :class:`trackkit.video.ReviewFrames` per camera:
    no second decode) where they cover that stretch, else transcoded from the video, by the
    process's review encoder (:func:`trackkit.review_encoder.shared_encoder`: a spawned process,
    outside this process's GIL) while the throw goes on. (Starting each copy from the first
    motion fit's release time, while the attitude and spin fits run, was not faster: 0.1-0.2 s
    slower on two sample_102 throws, within the runs' spread.)
    """

    def __init__(self, throw: Throw, folder: Path) -> None:
        from trackkit.recording import RecordingSettings
        from trackkit.review_encoder import shared_encoder
        from trackkit.video import ReviewFrames, VideoError

        self.throw, self.folder = throw, folder
        self.settings = RecordingSettings()
        self.encoder = shared_encoder(self.settings.jobs)
        self.collectors: dict = {}
        for role in NEAR_ROLES:
            video = throw.videos.get(role)
            if video is None:
                continue
            try:
                self.collectors[role] = ReviewFrames(video, max_width=self.settings.near_max_width)
            except (VideoError, OSError) as exc:  # the release pass reports the video's problem
                logger.debug("throw %s: no review frames for %s: %s", throw.id, role, exc)
        self.jobs: dict[str, futures.Future] = {}

    def _start(self, role: str, release_time: float) -> None:
        """Encode ``role``'s copy around ``release_time`` (s, its clock; NaN: unknown)."""
        video = self.throw.videos.get(role)
        if video is None or role in self.jobs:
            return
        start, stop = self.settings.near_copy_window(release_time)
        self.folder.mkdir(parents=True, exist_ok=True)
        target = self.folder / f"{self.throw.id}_{role}_review.mp4"
        frames = self.collectors.pop(role, None)
        settings = self.settings
        try:
            if frames is not None and frames.covers(0.0 if start is None else start, stop):
                self.jobs[role] = self.encoder.write(frames, target, start=start, stop=stop, codec="av1",
                                                     crf=settings.crf, preset=settings.preset)
            else:
                self.jobs[role] = self.encoder.transcode(video, target, max_width=settings.near_max_width,
                                                         codec="av1", start=start, stop=stop, crf=settings.crf,
                                                         preset=settings.preset, strict=False)
        except (ValueError, OSError) as exc:  # one camera's copy, not the throw
            logger.warning("throw %s: %s review copy not started: %s", self.throw.id, role, exc)
        finally:
            if frames is not None:
                frames.release()  # the encoder has its own copy: the next tee reuses the pictures

    def start_all(self, measurement) -> None:
        """Start every camera's copy: around its measured release where there is one, else (a
        camera with footage but no release) the video from its start."""
        tracks = {} if measurement is None else (getattr(measurement, "cameras", {}) or {})
        for role in NEAR_ROLES:
            track = tracks.get(role)
            release = float(getattr(track, "release_time", math.nan)) if track is not None else math.nan
            if math.isfinite(release) or role in self.collectors:
                self._start(role, release)
        self.collectors = {}  # the encoder has its own copy of the pictures

    def results(self) -> dict[str, Path]:
        """Wait for the copies; {role: copy}. A failed copy is logged and left out (the
        recording then makes its own or says why not)."""
        copies = {}
        for role, job in self.jobs.items():
            copy = _review_copy(self.throw.id, role, job, self.encoder)
            if copy is not None:
                copies[role] = copy
        return copies


#: s a throw waits at most for one review copy (one takes well under 1 s at the sample preset):
#: an encoder process that hangs is killed then, and started again for the next copy.
REVIEW_COPY_TIMEOUT = 300.0


def _review_copy(throw_id: str, role: str, job, encoder=None) -> Path | None:
    """The copy a review encoder request made (waiting for it), or None, logged, if it failed:
    a bad copy or a failed encoder process loses that copy only (the recording then transcodes
    the camera itself or says why not)."""
    if not isinstance(job, futures.Future):
        return job
    try:
        return job.result(timeout=REVIEW_COPY_TIMEOUT)
    except futures.TimeoutError:
        logger.warning("throw %s: %s review copy not done in %.0f s: encoder process killed", throw_id, role,
                       REVIEW_COPY_TIMEOUT)
        if encoder is not None:
            encoder.kill()
        return None
    except (ValueError, OSError) as exc:  # trackkit.review_encoder.EncoderError is an OSError
        logger.warning("throw %s: %s review copy failed: %s", throw_id, role, exc)
        return None


def _tracker_path(throw: Throw, release_xy) -> tuple[pd.DataFrame | None, float, float, float, str]:
    """(t, x, y frame with t since release, heading, heading unc, release time, why not) from tracker.txt."""
    from trackkit.tracker_io import read_tracker

    track = read_tracker(throw.tracker)
    valid = np.isfinite(track.t) & np.isfinite(track.x) & np.isfinite(track.y)
    t, xy = track.t[valid], track.xy[valid]
    try:
        release_time, _, heading, heading_unc, _ = release_from_track(t, xy, np.asarray(release_xy, float))
    except ValueError as exc:
        return None, float("nan"), float("nan"), float("nan"), f"{throw.tracker}: {exc}"
    frame = pd.DataFrame({"t": t - release_time, "x": xy[:, 0], "y": xy[:, 1]})
    return frame, heading, heading_unc, release_time, ""


def _grouped_reasons(reasons: Mapping[str, str]) -> str:
    """``"a, b: why; c: other"`` from ``{name: why}`` (names with the same reason share it)."""
    groups: dict[str, list[str]] = {}
    for name, reason in reasons.items():
        groups.setdefault(reason, []).append(name)
    return "; ".join(f"{', '.join(names)}: {reason}" for reason, names in groups.items())


def _release_parameters(params: dict, throw: Throw, session: Session, release_xy) -> tuple[Any, str]:
    from simcore import ReleaseParameters

    needed = ("speed_mps", "spin_radps", "pitch_deg", "roll_deg", "nose_deg", "yaw_deg")
    missing = [n for n in needed if not np.isfinite(params[n].value)]
    if missing:
        return None, "not simulated (missing " + _grouped_reasons(
            {n: params[n].reason or "not measured" for n in missing}) + ")"
    try:
        release = ReleaseParameters.from_degrees(
            speed=params["speed_mps"].value, spin=params["spin_radps"].value, pitch=params["pitch_deg"].value,
            roll=params["roll_deg"].value, nose=params["nose_deg"].value, yaw=params["yaw_deg"].value,
            release_height=throw.release_height, spin_direction=_spin_direction(session.handedness, session.style),
            release_position=(float(release_xy[0]), float(release_xy[1])))
    except ValueError as exc:
        return None, f"not simulated: {exc}"
    return release, ""


def _nominal_heights(path: DronePath, throw: Throw, session: Session, disc, wind) -> tuple[np.ndarray, np.ndarray] | None:
    """A height profile without release parameters: a throw with the drone's speed and heading
    whose launch angle is chosen so that it stays in the air as long as the drone saw it fly."""
    from scipy.optimize import brentq

    from simcore import ReleaseParameters, simulate

    if not (np.isfinite(path.speed) and np.isfinite(path.heading)):
        return None
    spin_direction = _spin_direction(session.handedness, session.style)

    # brentq evaluates the bracket's ends again and the root is simulated once more: each
    # launch angle is simulated once
    @functools.lru_cache(maxsize=None)
    def flight(pitch):
        release = ReleaseParameters(speed=max(path.speed / math.cos(pitch), 1.0),
                                    spin=_NOMINAL_SPIN_PER_SPEED * max(path.speed, 1.0),
                                    pitch=pitch, roll=math.radians(5.0), nose=0.0, yaw=path.heading,
                                    release_height=throw.release_height, spin_direction=spin_direction)
        return simulate(disc, release, wind)

    try:
        pitch = math.radians(10.0)
        if path.landed and len(path) and np.isfinite(path.t[-1]):
            measured = float(path.t[-1])
            low, high = math.radians(-5.0), math.radians(35.0)
            f_low, f_high = flight(low).flight_time - measured, flight(high).flight_time - measured
            if f_low < 0 < f_high:
                pitch = brentq(lambda p: flight(p).flight_time - measured, low, high, xtol=1e-3)
        traj = flight(pitch)
    except Exception:  # a failed nominal simulation only loses the parallax correction
        return None
    return _parallax_heights(traj, path)


def _shape_release(params: dict, throw: Throw, session: Session, release_xy, yaw: float) -> tuple[Any, str]:
    """The release whose simulated early flight shapes the drone heading fit when the release is
    incomplete: the measured speed, pitch, roll and nose with a nominal spin
    (``_NOMINAL_SPIN_PER_SPEED`` times the speed) and ``yaw`` (deg) where the yaw is missing.

    The spin barely changes the first second of the ground path (on the 20 sample throws the
    heading fitted with the measured spin and with the true one differ by at most 0.02 deg), the
    other four make its curvature; without one of them there is no shape (None, why).
    """
    from simcore import ReleaseParameters

    needed = ("speed_mps", "pitch_deg", "roll_deg", "nose_deg")
    missing = [n for n in needed if not np.isfinite(params[n].value)]
    if missing or not np.isfinite(yaw):
        return None, "no shape for the drone heading (missing " + ", ".join(missing or ["yaw"]) + ")"
    spin = params["spin_radps"].value
    notes = []
    if not np.isfinite(spin):
        spin = _NOMINAL_SPIN_PER_SPEED * params["speed_mps"].value
        notes.append(f"nominal spin {spin:.0f} rad/s")
    yaw_value = params["yaw_deg"].value if np.isfinite(params["yaw_deg"].value) else yaw
    try:
        release = ReleaseParameters.from_degrees(
            speed=params["speed_mps"].value, spin=spin, pitch=params["pitch_deg"].value,
            roll=params["roll_deg"].value, nose=params["nose_deg"].value, yaw=yaw_value,
            release_height=throw.release_height, spin_direction=_spin_direction(session.handedness, session.style),
            release_position=(float(release_xy[0]), float(release_xy[1])))
    except ValueError as exc:
        return None, f"no shape for the drone heading: {exc}"
    return release, "; ".join(notes)


#: the simulated release's inputs whose errors bend the early ground path sideways: the nose
#: (the lift), the roll (the lift's horizontal part) and the wind's two horizontal components
_SHAPE_NUISANCES = ("nose", "roll", "wind_x", "wind_y")
#: the inputs fitted to the whole drone path for the parallax heights: the shape's. With the
#: pitch too, or the pitch and the speed, more throws got worse than better (sample_104/04
#: 0.04 -> 0.33 m and 0.17 m; the speed ran to its 4 sigma bound against the fitted time scale)
_HEIGHT_NUISANCES = _SHAPE_NUISANCES
#: rounds of (fit the nuisances to the whole drone path -> re-simulate) for the parallax heights
_HEIGHT_FIT_ROUNDS = 3
#: s, 1 sigma of the drone's landing time in that fit (1.5 frames at 30 fps). Without it the
#: fit traded nose for roll on train_507/03 (path RMS 0.11 -> 0.37 m, 0.20 m with it); 0.02 s
#: and 0.1 s did worse on the 57 benchmark throws (docs/process.md)
_LANDING_TIME_SIGMA = 0.05


def _parameter_sigma(params: dict, column: str) -> float:
    """1 sigma of the measured parameter ``column`` (rad for angles, else CSV units): its measured
    uncertainty, the study's interval when not measured (or not among ``params``: a caller that
    fits only some parameters need not carry the others)."""
    unc = params[column].uncertainty if column in params else float("nan")
    value = unc if np.isfinite(unc) and unc > 0 else _STUDY_INTERVALS[column]
    return math.radians(value) if column.endswith("_deg") else float(value)


def _nuisance_sigmas(wind, params: dict, throw: Throw, names: Sequence[str] = _SHAPE_NUISANCES) -> np.ndarray:
    """1 sigma of each nuisance in ``names`` (angles in rad, speeds in m/s).

    The sigmas of the release parameters are their measured uncertainties (the study's
    intervals when not measured, :func:`_parameter_sigma`) and, for each wind component, the
    session's wind speed uncertainty or its direction uncertainty times the speed, whichever is
    larger: a throw's gust turns the wind as well as changing its speed (the renderer's gusts
    turn it by up to 15 deg, far more than the default 2 deg direction uncertainty says).
    """
    speed_unc, direction_unc = throw.wind_unc
    wind_sigma = max(float(speed_unc), wind.speed * float(direction_unc))
    columns = {"nose": "nose_deg", "roll": "roll_deg"}
    return np.array([wind_sigma if name.startswith("wind_") else _parameter_sigma(params, columns[name])
                     for name in names])


def _time_scale_sigma(release, params: dict) -> float:
    """Relative 1 sigma of ``release``'s horizontal speed, ``speed cos(pitch)``, from the measured
    speed's and pitch's uncertainties (:func:`_parameter_sigma`): the prior of the time scale the
    drone heading fit aligns the simulated flight with
    (:attr:`trackkit.drone_path.ShapeNuisance.time_scale_sigma`)."""
    speed = _parameter_sigma(params, "speed_mps") / max(float(release.speed), 1.0)
    pitch = abs(math.tan(float(release.pitch))) * _parameter_sigma(params, "pitch_deg")
    return float(math.hypot(speed, pitch))


def _with_nuisance(release, wind, sigmas: np.ndarray, theta: np.ndarray, names: Sequence[str] = _SHAPE_NUISANCES):
    """(release, wind) with the nuisances ``names`` (release attributes, ``wind_x``, ``wind_y``)
    moved by ``theta`` (in units of ``sigmas``)."""
    step = dict(zip(names, np.asarray(theta, dtype=float) * sigmas))
    moved = replace(release, **{name: getattr(release, name) + float(value)
                                for name, value in step.items() if not name.startswith("wind_") and value})
    dv = np.array([step.get("wind_x", 0.0), step.get("wind_y", 0.0)])
    if not dv.any():
        return moved, wind
    vector = wind.speed * np.array([math.cos(wind.direction), math.sin(wind.direction)]) + dv
    return moved, replace(wind, speed=float(np.hypot(*vector)), direction=float(math.atan2(vector[1], vector[0])))


def _shape_nuisance(disc, release, wind, trajectory, params: dict, throw: Throw, sigmas: np.ndarray | None = None,
                    names: Sequence[str] = _SHAPE_NUISANCES) -> ShapeNuisance:
    """How the simulated flight ``trajectory`` of ``release`` changes per 1 sigma of each of
    ``names`` (by default its nose, roll and horizontal wind; central differences of
    simulations, on ``trajectory.t``; the sigmas: :func:`_nuisance_sigmas` of ``wind`` unless
    given), and its speed's uncertainty (:func:`_time_scale_sigma`)."""
    from simcore import simulate

    sigmas = _nuisance_sigmas(wind, params, throw, names) if sigmas is None else sigmas
    t = trajectory.t
    xy_columns, z_columns, times = [], [], []
    for j in range(len(names)):
        ends, flight_times = [], []
        for sign in (1.0, -1.0):
            flight = simulate(disc, *_with_nuisance(release, wind, sigmas, sign * np.eye(len(names))[j], names))
            ends.append(np.column_stack([np.interp(t, flight.t, flight.position[:, c]) for c in range(3)]))
            flight_times.append(flight.t[-1])
        change = (ends[0] - ends[1]) / 2.0
        xy_columns.append(change[:, :2])
        z_columns.append(change[:, 2])
        times.append((flight_times[0] - flight_times[1]) / 2.0)
    return ShapeNuisance(xy=np.stack(xy_columns, axis=2), z=np.stack(z_columns, axis=1), names=tuple(names),
                         flight_time=np.array(times), time_scale_sigma=_time_scale_sigma(release, params))


def _height_flight(disc, release, wind, trajectory, path: DronePath, ground_map: Any, params: dict, throw: Throw,
                   rounds: int = _HEIGHT_FIT_ROUNDS, names: Sequence[str] = _HEIGHT_NUISANCES,
                   nuisance: ShapeNuisance | None = None):
    """The simulated flight whose heights map the drone path's detections: the measured release
    with its inputs ``names`` fitted to the WHOLE drone path (with their parallax).

    The measured release's errors (a nose that changes the lift) change the heights over the
    whole flight, and the parallax turns a height error into a ground error of ~0.5 m
    per m at 50 m from the drone's nadir (sample_102/01: nose +2.3 deg, path RMS 0.59 m). The
    ground path shows the same errors (:func:`trackkit.drone_path.fit_flight_nuisance`): the
    nuisances are fitted under their priors (the measured uncertainties), the release
    re-simulated with them and the fit repeated about the new flight (``rounds`` times; a
    linearisation at +-1 sigma is not faithful 2-3 sigma away). Only the parallax heights use
    this flight: the reported simulation stays the measured release's.

    The drone's landing time is a datum of the fit (``_LANDING_TIME_SIGMA``): the flight time is
    what the lift does to the heights, and without it the fit could trade the nose for the roll.

    ``nuisance``, when given, is :func:`_shape_nuisance` of ``release`` on ``trajectory`` for
    ``names`` (the heading fit's, made just before): the first round's, not simulated again.

    Returns
    -------
    (trajectory, theta)
        The flight (``trajectory`` itself when the fit fails) and the nuisances in sigma.
    """
    from simcore import simulate

    from trackkit.drone_path import detection_parallax, fit_flight_nuisance

    sigmas = _nuisance_sigmas(wind, params, throw, names)
    theta = np.zeros(len(sigmas))
    flight = trajectory
    parallax = detection_parallax(path, ground_map)
    for round_ in range(rounds):
        if round_ or nuisance is None or tuple(nuisance.names) != tuple(names):
            nuisance = _shape_nuisance(disc, *_with_nuisance(release, wind, sigmas, theta, names), flight, params,
                                       throw, sigmas=sigmas, names=names)
        try:
            step, _ = fit_flight_nuisance(path.t, path.xy_raw, path.heights, parallax, path.release_point,
                                          (flight.t, flight.position), nuisance, prior_offset=theta,
                                          landing_time=float(path.t[-1]) if path.landed else None,
                                          landing_sigma=_LANDING_TIME_SIGMA)
        except ValueError as exc:
            logger.debug("throw %s: no height fit: %s", throw.id, exc)
            break
        theta = theta + step
        flight = simulate(disc, *_with_nuisance(release, wind, sigmas, theta, names))
        if np.max(np.abs(step)) < 0.05:
            break
    logger.debug("throw %s: parallax heights from the release with %s", throw.id,
                 ", ".join(f"{n} {v:+.2f} sigma" for n, v in zip(names, theta)))
    return flight, theta


def _parallax_heights(trajectory, path: DronePath) -> tuple[np.ndarray, np.ndarray]:
    """The simulated height profile (t, z) for the drone path's parallax correction.

    When the drone saw the landing, the simulated time axis is stretched to the measured
    flight time, so the disc is on the ground when the drone sees it land: an error of the
    measured release (pitch, speed) then changes the heights' amplitude, not their timing
    (benchmarks/bench_drone.py measures the effect).
    """
    stretch = _landing_stretch(trajectory, path)
    return trajectory.t * stretch, trajectory.position[:, 2]


def _landing_stretch(trajectory, path: DronePath) -> float:
    """Factor on the simulated time axis that puts its landing at the drone's (1: not landed)."""
    if path.landed and len(path) and np.isfinite(path.t[-1]) and path.t[-1] > 0.5:
        return float(np.clip(path.t[-1] / trajectory.t[-1], 0.5, 2.0))
    return 1.0


def _shaped_path(path: DronePath, ground_map: Any, trajectory, *, settings: DroneTrackSettings,
                 release_height: float, nuisance: ShapeNuisance | None, heights_from=None) -> DronePath:
    """``path`` mapped with the simulated ``trajectory``'s parallax heights and its heading aligned
    with the simulated flight's shape (:meth:`DronePath.with_height`).

    When the heights' time axis was stretched to the drone's landing (:func:`_parallax_heights`),
    the heading is fitted with the simulated time axis too, and the two headings' difference is
    added in quadrature to its uncertainty (rad): the stretch trusts the landing's time, and a
    wrong landing (a ghost taken for the landed disc, a path cut short yet "landed") moved the
    early track by its parallax and turned the heading by ~2 deg on sample_105/02 and other_304
    (docs/process.md), while the fit's own uncertainty said 0.5-0.6 deg.

    ``heights_from``, a simulated flight, gives the heights instead of ``trajectory`` (which
    still gives the shape): :func:`_height_flight`.
    """
    heights_from = trajectory if heights_from is None else heights_from
    heights = _parallax_heights(heights_from, path)
    shape = (trajectory.t, trajectory.position[:, :2], trajectory.release.yaw)
    fitted = path.with_height(ground_map, heights, settings=settings, release_height=release_height, shape=shape,
                              nuisance=nuisance)
    if _landing_stretch(heights_from, path) == 1.0 or not np.isfinite(fitted.heading):
        return fitted
    plain = path.with_height(ground_map, (heights_from.t, heights_from.position[:, 2]), settings=settings,
                             release_height=release_height, shape=shape, nuisance=nuisance)
    if not np.isfinite(plain.heading):
        return fitted
    turn = (fitted.heading - plain.heading + math.pi) % (2 * math.pi) - math.pi
    return replace(fitted, heading_unc=float(math.hypot(fitted.heading_unc, turn)))


def _uncertainty(params: dict, throw: Throw):
    from simcore import Uncertainty

    defaults = Uncertainty()
    names = {"speed": "speed_mps", "spin": "spin_radps", "pitch": "pitch_deg", "roll": "roll_deg", "nose": "nose_deg",
             "yaw": "yaw_deg"}
    values = {}
    for field_name, column in names.items():
        unc = params[column].uncertainty
        if np.isfinite(unc) and unc >= 0:
            values[field_name] = math.radians(unc) if column.endswith("_deg") else float(unc)
        else:
            values[field_name] = getattr(defaults, field_name)
    values["wind_speed"], values["wind_direction"] = throw.wind_unc
    return Uncertainty(**values)


def _camera_reviews(throw: Throw, cameras: dict, measurement, path: DronePath | None, drone_reason: str, ground,
                    copies: Mapping[str, Path] | None = None):
    from trackkit.review import CameraReview

    copies = copies or {}
    reviews = []
    for role in NEAR_ROLES:
        video = throw.videos.get(role)
        track = None if measurement is None else getattr(measurement, "cameras", {}).get(role)
        if video is None:
            reviews.append(CameraReview(role=role, camera=cameras.get(role), missing=throw.missing.get(role, "no video")))
        elif track is not None:
            try:
                reviews.append(CameraReview.from_track(role, track, camera=cameras.get(role), video=video,
                                                       review_video=copies.get(role)))
            except (TypeError, ValueError) as exc:
                reviews.append(CameraReview(role=role, camera=cameras.get(role), video=video, status=f"overlay: {exc}"))
        else:
            reviews.append(CameraReview(role=role, camera=cameras.get(role), video=video,
                                        status="not measured"))
    video = throw.videos.get("drone")
    if video is None:
        reviews.append(CameraReview(role="drone", missing=throw.missing.get("drone", "no video")))
    elif path is None:
        reviews.append(CameraReview(role="drone", camera=cameras.get("drone"), video=video, status=drone_reason))
    else:
        n = len(path)
        reviews.append(CameraReview(
            role="drone", camera=cameras.get("drone"), video=video, release_time=float(path.release_time),
            frames=path.frames, pts=path.pts, centre=path.pixels, axes=np.full((n, 2), 2.0), angle=np.zeros(n),
            found=path.found, path_pixels=np.where(np.isfinite(path.pixels), path.pixels, np.nan),
            path_pts=path.pts, review_video=copies.get("drone")))
    return reviews


def _fail(throw_id: str, message: str, key: str = "", timings=None) -> ThrowResult:
    release = _empty_release_row(throw_id)
    release[STATUS], release[MESSAGE] = "failed", message
    comparison = _empty_comparison_row(throw_id)
    comparison[STATUS], comparison[MESSAGE] = "failed", message
    return ThrowResult(throw=throw_id, status="failed", message=message, release_row=release,
                       comparison_row=comparison, key=key, timings=timings or {})


def process_throw(session: Session, throw: Throw, context: _Context) -> ThrowResult:
    """Measure, simulate and compare one throw; never raises for a bad throw (the result says why)."""
    settings = context.settings
    timings: dict[str, float] = {}
    notes: list[str] = []
    started = time.perf_counter()
    cameras, extras, calibration_problem = _load_cameras(context.cameras_toml)
    if calibration_problem and throw.videos:
        notes.append(calibration_problem)

    # ---- 1. the drone pass, in a thread beside the near cameras (decoding, OpenCV and the
    # numba kernels release the GIL). Its release point is the field origin (the field frame's
    # definition); the path is re-mapped below if the near cameras measured another one.
    review_folder = context.out_dir / ".cache" / throw.id / "review"
    drone_job = drone_pool = None
    drone_notes: list[str] = []
    nominal_xy = np.zeros(2)
    if "drone" in throw.videos:
        if settings.recording:
            review_folder.mkdir(parents=True, exist_ok=True)
        drone_pool = futures.ThreadPoolExecutor(max_workers=1, thread_name_prefix=f"drone-{throw.id}")
        drone_job = drone_pool.submit(
            _timed, _drone_path, session, throw, cameras, extras, nominal_xy, settings, drone_notes,
            review_copy=review_folder / f"{throw.id}_drone_review.mp4" if settings.recording else None)

    # ---- 2. release parameters
    clock = time.perf_counter()
    near_copies = _NearReviewCopies(throw, review_folder) if settings.recording else None
    # one disc for the measurement and the simulation; session loading has checked the file
    disc = throw.load_disc()
    params, position, measurement = _measure_release(
        session, throw, disc, cameras, calibration_problem, settings,
        review=near_copies.collectors if near_copies is not None else None)
    timings["release_s"] = time.perf_counter() - clock
    table = _session_release(session.document, throw)
    for name in RELEASE_PARAMETERS:
        if name in table and not np.isfinite(params[name].value):
            unc = table.get(uncertainty_column(name), _STUDY_INTERVALS.get(name, float("nan")))
            given = uncertainty_column(name) in table
            params[name] = _Parameter(table[name], unc, "session.toml release table (hand-measured"
                                      + ("" if given else ", uncertainty: the study's measurement interval") + ")", "")
    release_xy = position[:2] if np.all(np.isfinite(position[:2])) else np.zeros(2)
    if near_copies is not None:
        near_copies.start_all(measurement)
    drone_copy = None

    # ---- 3. measured path
    clock = time.perf_counter()
    path, ground, drone_reason = None, None, ""
    measured = None
    source = ""
    drone_heading = drone_heading_unc = float("nan")
    release_time_drone = float("nan")
    if drone_job is not None:
        try:
            (path, ground, drone_reason, drone_copy), timings["drone_s"] = drone_job.result()
        except Exception as exc:
            logger.error("throw %s: drone path failed: %s", throw.id, exc, exc_info=exc)
            drone_reason = f"drone path failed: {type(exc).__name__}: {exc}"
        finally:
            drone_pool.shutdown()
        notes.extend(drone_notes)
        if path is not None and not np.allclose(release_xy, nominal_xy, rtol=0.0, atol=1e-6):
            # the release time and heading are fitted towards the measured release point
            path = replace(path, release_point=np.asarray(release_xy, dtype=float)).with_height(
                ground.ground_map, None, settings=settings.drone, release_height=throw.release_height)
        if path is not None:
            source = "drone"
    if path is None and throw.tracker is not None:
        try:
            measured, drone_heading, drone_heading_unc, release_time_drone, why = _tracker_path(throw, release_xy)
        except ValueError as exc:
            measured, why = None, str(exc)
        if measured is not None:
            source = f"tracker ({throw.tracker.name})"
            if drone_reason:
                notes.append(f"{drone_reason}; measured path from {throw.tracker.name}")
            drone_reason = ""
        else:
            drone_reason = "; ".join(x for x in (drone_reason, why) if x)
    elif path is None and not drone_reason:
        drone_reason = throw.missing.get("drone", "no drone video and no tracker.txt")
    # what the drone pass added to the throw's time after the near cameras were measured
    timings["drone_wait_s"] = time.perf_counter() - clock

    # ---- 4. simulation, iterated with the drone path's parallax
    from simcore import Wind, compare_paths, monte_carlo, simulate

    wind = throw.wind
    near_yaw = (params["yaw_deg"].value, params["yaw_deg"].uncertainty, params["yaw_deg"].provenance or "near cameras")
    near_yaw_reason = params["yaw_deg"].reason

    def update_yaw(heading, heading_unc, label):
        if not np.isfinite(heading):
            return
        drone_unc = max(math.degrees(heading_unc) if np.isfinite(heading_unc) else _DRONE_YAW_FLOOR_DEG,
                        _DRONE_YAW_FLOOR_DEG)
        value, sigma, provenance = combine_estimates([near_yaw, (math.degrees(heading), drone_unc, label)])
        if not np.isfinite(near_yaw[0]):
            provenance = f"{label} only (near cameras: {near_yaw_reason or 'no yaw'})"
        params["yaw_deg"] = _Parameter(value, sigma, provenance, "")

    clock = time.perf_counter()
    trajectory = None
    sim_reason = ""
    if path is not None:
        update_yaw(path.heading, path.heading_unc, "drone path initial heading")
    elif measured is not None:
        update_yaw(drone_heading, drone_heading_unc, "Tracker path initial heading")
    release, sim_reason = _release_parameters(params, throw, session, release_xy)
    iterations = settings.parallax_iterations if path is not None else 0
    if release is not None:
        try:
            trajectory = simulate(disc, release, wind)
            for _ in range(iterations):
                # the simulated early flight's shape (curvature, slowing) fixes the heading fit;
                # the release's nose, roll and the wind are fitted with it under their priors
                nuisance = _shape_nuisance(disc, release, wind, trajectory, params, throw)
                path = _shaped_path(path, ground.ground_map, trajectory, settings=settings.drone,
                                    release_height=throw.release_height, nuisance=nuisance)
                if settings.fit_parallax_heights and path.landed:
                    # the heights come from the release corrected by the whole drone path; the
                    # path is mapped with them (the reported simulation stays the measured one).
                    # Not for a path that left the image or was lost: a part of the flight without
                    # its landing time did not tell the lift (3 of the 6 such benchmark throws
                    # got worse, docs/process.md)
                    try:
                        heights_from, _ = _height_flight(disc, release, wind, trajectory, path, ground.ground_map,
                                                         params, throw, nuisance=nuisance)
                    except Exception as exc:  # a failed height fit only loses the correction
                        logger.warning("throw %s: parallax heights of the measured release (height fit failed: "
                                       "%s: %s)", throw.id, type(exc).__name__, exc)
                    else:
                        path = path.remapped(ground.ground_map, _parallax_heights(heights_from, path),
                                             settings=settings.drone, release_height=throw.release_height)
                update_yaw(path.heading, path.heading_unc, "drone path heading aligned with the simulated flight")
                release, sim_reason = _release_parameters(params, throw, session, release_xy)
                trajectory = simulate(disc, release, wind)
        except Exception as exc:
            logger.exception("throw %s: simulation failed", throw.id)
            trajectory, sim_reason = None, f"simulation failed: {type(exc).__name__}: {exc}"
    elif path is not None and (partial := _shape_release(params, throw, session, release_xy,
                                                         math.degrees(path.heading)))[0] is not None:
        # an incomplete release (no spin): no simulation is reported, but its measured part
        # with a nominal spin shapes the heading fit and gives the parallax heights
        shape_release, shape_note = partial
        label = "drone path heading aligned with a simulated flight" + (f" ({shape_note})" if shape_note else "")
        try:
            for _ in range(max(iterations, 1)):
                if not np.isfinite(params["yaw_deg"].value):  # the heading follows the drone's fit
                    shape_release = replace(shape_release, yaw=path.heading)
                flight = simulate(disc, shape_release, wind)
                path = _shaped_path(path, ground.ground_map, flight, settings=settings.drone,
                                    release_height=throw.release_height,
                                    nuisance=_shape_nuisance(disc, shape_release, wind, flight, params, throw))
                update_yaw(path.heading, path.heading_unc, label)
            notes.append("drone heading and parallax from a simulated flight of the measured release"
                         + (f" ({shape_note})" if shape_note else ""))
        except Exception as exc:  # a failed shape simulation only loses the shape (the path keeps its last fit)
            logger.warning("throw %s: shape simulation of the incomplete release failed: %s", throw.id, exc)
            notes.append(f"drone heading without a simulated shape ({type(exc).__name__}: {exc})")
    elif path is not None:
        # no simulation of the measured release: a nominal throw with the drone's own speed and
        # heading gives the heights for the parallax correction (iterated like the real one)
        for _ in range(max(iterations, 1)):
            heights = _nominal_heights(path, throw, session, disc, wind)
            if heights is None:
                break
            path = path.with_height(ground.ground_map, heights, settings=settings.drone,
                                    release_height=throw.release_height)
            update_yaw(path.heading, path.heading_unc, "drone path initial heading")
        else:
            notes.append("drone parallax from a nominal height profile (release parameters missing)")
    if path is not None:
        release_time_drone = path.release_time
        drone_heading, drone_heading_unc = path.heading, path.heading_unc
        measured = pd.DataFrame({"t": path.t, "x": path.xy[:, 0], "y": path.xy[:, 1]})
    timings["simulate_s"] = time.perf_counter() - clock

    # ---- 5. Monte Carlo
    clock = time.perf_counter()
    mc = None
    mc_reason = ""
    if release is not None and settings.monte_carlo_samples:
        try:
            mc = monte_carlo(disc, release, wind, uncertainty=_uncertainty(params, throw),
                             samples=settings.monte_carlo_samples, rng=settings.seed + context.index)
        except Exception as exc:
            logger.exception("throw %s: Monte Carlo failed", throw.id)
            mc_reason = f"Monte Carlo failed: {type(exc).__name__}: {exc}"
    timings["monte_carlo_s"] = time.perf_counter() - clock

    # ---- 6. comparison
    clock = time.perf_counter()
    comparison = _empty_comparison_row(throw.id)
    comparison["measured_source"] = source
    comparison["release_time_drone_s"] = release_time_drone
    comparison["drone_yaw_deg"] = math.degrees(drone_heading) if np.isfinite(drone_heading) else float("nan")
    comparison["drone_yaw_unc_deg"] = math.degrees(drone_heading_unc) if np.isfinite(drone_heading_unc) else float("nan")
    compare_reason = ""
    if trajectory is not None:
        comparison["simulated_length_m"] = float(np.linalg.norm(trajectory.landing_point - trajectory.position[0, :2]))
        comparison["simulated_landing_x"], comparison["simulated_landing_y"] = map(float, trajectory.landing_point)
        comparison["flight_time_s"] = float(trajectory.flight_time)
    if mc is not None:
        comparison["landing_area_m2"] = mc.area_m2
    if measured is not None and trajectory is not None:
        try:
            result = compare_paths(measured["t"].to_numpy(), measured[["x", "y"]].to_numpy(), trajectory.t,
                                   trajectory.position[:, :2], release_time_measured=0.0)
            comparison.update(result.to_dict())
            comparison["landing_distance_m"] = result.landing_distance
            comparison["measured_landing_x"], comparison["measured_landing_y"] = result.measured_landing
            comparison["path_points"] = result.n_points
        except ValueError as exc:
            compare_reason = f"comparison failed: {exc}"
    elif measured is not None:
        last = measured[["x", "y"]].to_numpy()[-1]
        comparison["measured_length_m"] = float(np.linalg.norm(last - release_xy))
        comparison["measured_landing_x"], comparison["measured_landing_y"] = map(float, last)
        compare_reason = f"no comparison: {sim_reason}"
    else:
        compare_reason = f"no measured path: {drone_reason}"
        if trajectory is None:
            compare_reason += f"; {sim_reason}"
    landing_reason = ""
    if source == "drone" and path is not None and not path.landed:
        # the drone did not see the disc land (lost, left the image, the clip ended): the path's
        # last point is where the track ended, not a landing, so nothing measured at the landing
        # is reported (the path RMS over the tracked stretch stands)
        for name in _LANDING_COLUMNS:
            comparison[name] = float("nan")
        landing_reason = f"landing not measured: {path.message or 'the drone did not see the disc land'}"
    timings["compare_s"] = time.perf_counter() - clock

    # ---- rows and status
    release_row = _empty_release_row(throw.id)
    for name, p in params.items():
        release_row[name] = p.value
        release_row[uncertainty_column(name)] = p.uncertainty
    # spin_frames_per_rev is a by-product of the spin measurement (frames of one camera), not an
    # input of the simulation: its absence alone does not make a throw partial
    core = [n for n in RELEASE_PARAMETERS if n != "spin_frames_per_rev"]
    missing_core = [n for n in core if not np.isfinite(params[n].value)]
    release_row[STATUS] = "ok" if not missing_core else ("failed" if len(missing_core) == len(core) else "partial")
    release_row[MESSAGE] = _grouped_reasons({n: params[n].reason or "not measured"
                                             for n in RELEASE_PARAMETERS if not np.isfinite(params[n].value)})
    problems = [r for r in (compare_reason, landing_reason, mc_reason) if r]
    comparison[STATUS] = "ok" if not problems else ("failed" if measured is None and trajectory is None else "partial")
    comparison[MESSAGE] = "; ".join(problems + notes)
    status = "ok" if release_row[STATUS] == "ok" and comparison[STATUS] == "ok" else (
        "failed" if release_row[STATUS] == "failed" and comparison[STATUS] == "failed" else "partial")
    message = "; ".join(m for m in (release_row[MESSAGE], comparison[MESSAGE]) if m)
    provenance = {name: p.provenance for name, p in params.items() if p.provenance}
    provenance["measured_path"] = source or drone_reason
    # a near camera whose search stopped decoding early: its footage after that was never read
    stopped = {role: track.decoded for role, track in (getattr(measurement, "cameras", None) or {}).items()
               if getattr(track, "decoded", "")}
    if stopped:
        provenance["near_decoding"] = "; ".join(f"{role}: {text}" for role, text in stopped.items())

    landing = mc.landing[mc.landed] if mc is not None else None
    area = None
    if mc is not None and not mc.area.is_empty and mc.area.geom_type == "Polygon":
        area = np.asarray(mc.area.exterior.coords)[:, :2]
    result = ThrowResult(
        throw=throw.id, status=status, message=message, release_row=release_row, comparison_row=comparison,
        provenance=provenance, measured=measured, drone_track=path.to_frame() if path is not None else None,
        simulated=trajectory.to_frame() if trajectory is not None else None, landing=landing, landing_area=area,
        timings=timings)

    # ---- the throw's recording
    if settings.recording:
        clock = time.perf_counter()
        drone_copy = _review_copy(throw.id, "drone", drone_copy, near_copies.encoder)
        copies = {"drone": drone_copy} if drone_copy is not None else {}
        copies.update(near_copies.results())
        timings["review_copies_wait_s"] = time.perf_counter() - clock
        recording = _write_throw_recording(context, throw, session, cameras, measurement, path, drone_reason, ground,
                                           params, trajectory, measured, mc, status, message, disc, copies)
        timings["recording_s"] = time.perf_counter() - clock
        result = replace(result, recording=recording)
    timings["total_s"] = time.perf_counter() - started
    timings["pid"] = os.getpid()  # which process ran the throw (--jobs)
    return result


def _write_throw_recording(context, throw, session, cameras, measurement, path, drone_reason, ground, params,
                           trajectory, measured, mc, status, message, disc, copies=None) -> str:
    try:
        from trackkit.recording import write_throw_recording
        from trackkit.review import ThrowReview
    except ImportError as exc:
        logger.info("throw %s: no recording (%s)", throw.id, exc)
        return f"not written: {exc}"
    try:
        review = ThrowReview(
            throw=throw.id, cameras=_camera_reviews(throw, cameras, measurement, path, drone_reason, ground, copies),
            parameters={name: (p.value, p.uncertainty, p.provenance, p.reason) for name, p in params.items()},
            simulated=trajectory,
            measured_t=None if measured is None else measured["t"].to_numpy(),
            measured_xy=None if measured is None else measured[["x", "y"]].to_numpy(),
            landing=None if mc is None else mc.landing[mc.landed], landing_area=None if mc is None else mc.area,
            wind_speed=throw.wind.speed, wind_direction=throw.wind.direction, disc_diameter=disc.diameter,
            disc_name=disc.name, status=status, message=message[:2000])
        target = context.out_dir / f"{throw.id}.rrd"
        write_throw_recording(review, target, connect=context.settings.connect, serve=context.settings.serve)
        return str(target)
    except Exception as exc:  # a recording problem must not lose the throw's results
        logger.warning("throw %s: recording not written: %s: %s", throw.id, type(exc).__name__, exc)
        return f"not written: {type(exc).__name__}: {exc}"


# ------------------------------------------------------------------------------------ cache
def _cache_dir(out_dir: Path, throw_id: str) -> Path:
    return out_dir / ".cache" / throw_id


def _throw_key(session: Session, throw: Throw, cameras_toml: Path | None, settings: ProcessSettings) -> tuple[str, dict]:
    parts = {
        "format": _CACHE_FORMAT,
        "toolkit": toolkit_version(),
        "throw": throw.id,
        "inputs": hash_files(throw.input_files(), session.folder),
        "calibration": hash_files([cameras_toml], session.folder) if cameras_toml is not None else {},
        "session_toml": hash_files([session.toml], session.folder),
        "settings": settings.key_fields(),
    }
    return cache_key(parts), parts


def _frame_to_csv(frame: pd.DataFrame | None) -> str | None:
    return None if frame is None else frame.to_csv(index=False, float_format="%.9g")


def _save_cache(out_dir: Path, result: ThrowResult, parts: dict) -> None:
    folder = _cache_dir(out_dir, result.throw)
    folder.mkdir(parents=True, exist_ok=True)
    for name, frame in (("measured", result.measured), ("drone_track", result.drone_track),
                        ("simulated", result.simulated)):
        target = folder / f"{name}.csv"
        if frame is not None:
            atomic_write_text(target, _frame_to_csv(frame))
        else:
            target.unlink(missing_ok=True)
    document = {
        "format": _CACHE_FORMAT, "throw": result.throw, "status": result.status, "message": result.message,
        "release_row": result.release_row, "comparison_row": result.comparison_row, "provenance": result.provenance,
        "landing": result.landing, "landing_area": result.landing_area, "timings": result.timings,
        "recording": result.recording, "key_parts": parts,
    }
    # the key goes in last, so a crash half way leaves a cache that does not match
    atomic_write_text(folder / "result.json", json.dumps(jsonable(document)))
    atomic_write_text(folder / "key.txt", result.key + "\n")


def _load_cache(out_dir: Path, throw_id: str, key: str, settings: ProcessSettings) -> ThrowResult | None:
    folder = _cache_dir(out_dir, throw_id)
    try:
        if (folder / "key.txt").read_text().strip() != key:
            return None
        document = json.loads((folder / "result.json").read_text())
    except (OSError, ValueError):
        return None
    if document.get("format") != _CACHE_FORMAT:
        return None
    if settings.recording and not Path(str(document.get("recording", ""))).is_file():
        return None

    def frame(name):
        path = folder / f"{name}.csv"
        return pd.read_csv(path) if path.is_file() else None

    def row(values):
        return {k: (float("nan") if v is None else v) for k, v in values.items()}

    landing = document.get("landing")
    area = document.get("landing_area")
    return ThrowResult(
        throw=throw_id, status=document["status"], message=document["message"],
        release_row=row(document["release_row"]), comparison_row=row(document["comparison_row"]),
        provenance=document.get("provenance", {}), measured=frame("measured"), drone_track=frame("drone_track"),
        simulated=frame("simulated"), landing=None if landing is None else np.asarray(landing, float),
        landing_area=None if area is None else np.asarray(area, float), timings=document.get("timings", {}),
        key=key, cached=True, recording=document.get("recording", ""))


# ------------------------------------------------------------------------------------ calibration
def _calibration(session: Session, out_dir: Path) -> tuple[Path | None, str]:
    """cameras.toml to use (calibrating first when missing or stale) and what happened."""
    target = session.cameras_toml
    record_path = out_dir / ".cache" / "calibration.json"
    if not session.document.get("cameras"):
        return (target if target.is_file() else None), "not needed (session.toml lists no cameras)"
    calibration_dir = session.folder / "calibration"
    footage = sorted(p for p in calibration_dir.glob("*") if p.is_file() and p.name != target.name
                     and not p.name.startswith(".")) if calibration_dir.is_dir() else []
    inputs = hash_files([session.toml, *footage], session.folder)
    stale_reason = ""
    if not target.is_file():
        stale_reason = "calibration/cameras.toml missing"
    else:
        try:
            record = json.loads(record_path.read_text())
        except (OSError, ValueError):
            record = None
        current = hash_files([target], session.folder)
        if record is not None and record.get("cameras") == current and record.get("inputs") != inputs:
            stale_reason = "session.toml or calibration footage changed since calibration/cameras.toml was written"
        elif record is None and target.stat().st_mtime + 1.0 < max([session.toml.stat().st_mtime]
                                                                    + [p.stat().st_mtime for p in footage]):
            stale_reason = "calibration/cameras.toml is older than session.toml or the calibration footage"
    status = "reused"
    if stale_reason:
        try:
            from trackkit.calibrate import calibrate_session
        except ImportError as exc:
            return (target if target.is_file() else None), f"{stale_reason}; cannot calibrate ({exc})"
        logger.info("calibrating %s: %s", session.folder, stale_reason)
        try:
            report = calibrate_session(session.folder, write_partial=True)
        except ValueError as exc:
            return (target if target.is_file() else None), f"{stale_reason}; calibration failed: {exc}"
        failed = [f"{c.name}: {c.reason}" for c in report.cameras if c.status != "ok"]
        status = "calibrated" + (f" (failed: {'; '.join(failed)})" if failed else "")
        if report.output is None:
            return None, f"calibration failed: {'; '.join(failed) or 'no camera calibrated'}"
    if target.is_file():
        record_path.parent.mkdir(parents=True, exist_ok=True)
        atomic_write_text(record_path, json.dumps({"inputs": inputs, "cameras": hash_files([target], session.folder)}))
        return target, status
    return None, "no calibration"


# ------------------------------------------------------------------------------------ session
def _worker(session_dir: Path, throw_id: str, context: _Context) -> ThrowResult:
    session = load_session(session_dir)
    throw = session.throw(throw_id)
    return _run_throw(session, throw, context)


def _run_throw(session: Session, throw: Throw, context: _Context) -> ThrowResult:
    try:
        return process_throw(session, throw, context)
    except Exception as exc:  # the session goes on; the row says why
        logger.error("throw %s failed: %s\n%s", throw.id, exc, traceback.format_exc())
        return _fail(throw.id, f"processing failed: {type(exc).__name__}: {exc}")


def _write_outputs(out_dir: Path, results: list[ThrowResult]) -> dict[str, Path]:
    from trackkit.tracker_io import write_tracker

    outputs: dict[str, Path] = {}
    paths_dir = out_dir / "paths"
    paths_dir.mkdir(parents=True, exist_ok=True)
    release = pd.DataFrame([r.release_row for r in results], columns=list(RELEASE_COLUMNS))
    outputs["release.csv"] = atomic_write_text(out_dir / "release.csv", release.to_csv(index=False, float_format="%.6g"))
    comparison = pd.DataFrame([r.comparison_row for r in results],
                              columns=list(COMPARISON_COLUMNS + COMPARISON_EXTRA_COLUMNS))
    outputs["comparison.csv"] = atomic_write_text(out_dir / "comparison.csv",
                                                  comparison.to_csv(index=False, float_format="%.6g"))
    for r in results:
        if r.measured is not None:
            atomic_write_text(paths_dir / f"{r.throw}_measured.csv",
                              r.measured[list(MEASURED_PATH_COLUMNS)].to_csv(index=False, float_format="%.6f"))
            m = r.measured.dropna()
            if len(m):
                write_tracker(paths_dir / f"{r.throw}_measured_tracker.txt", m["t"].to_numpy(), m["x"].to_numpy(),
                              m["y"].to_numpy(), name=f"throw_{r.throw}")
        if r.drone_track is not None:
            atomic_write_text(paths_dir / f"{r.throw}_drone_track.csv", r.drone_track.to_csv(index=False, float_format="%.6f"))
        if r.simulated is not None:
            atomic_write_text(paths_dir / f"{r.throw}_simulated.csv",
                              r.simulated[list(SIMULATED_PATH_COLUMNS)].to_csv(index=False, float_format="%.6g"))
        if r.landing is not None:
            atomic_write_text(paths_dir / f"{r.throw}_landing.csv",
                              pd.DataFrame(r.landing, columns=["x", "y"]).to_csv(index=False, float_format="%.4f"))
        if r.landing_area is not None:
            atomic_write_text(paths_dir / f"{r.throw}_landing_area.csv",
                              pd.DataFrame(r.landing_area, columns=["x", "y"]).to_csv(index=False, float_format="%.4f"))
    outputs["paths"] = paths_dir
    return outputs


def _session_recording(out_dir: Path, session: Session, results: list[ThrowResult], settings: ProcessSettings) -> str:
    try:
        from trackkit.recording import write_session_recording
        from trackkit.review import ThrowReview
    except ImportError as exc:
        logger.info("no session recording (%s)", exc)
        return ""
    reviews = []
    for r in results:
        simulated = None
        try:
            from trackkit.review import SimulatedPath

            if r.simulated is not None:
                frame = r.simulated
                n = len(frame)
                simulated = SimulatedPath(
                    t=frame["t"], position=frame[["x", "y", "z"]], velocity=frame[["vx", "vy", "vz"]],
                    body_axes=np.broadcast_to(np.eye(3), (n, 3, 3)), alpha=frame["alpha"], roll=frame["phi"],
                    roll_rate=frame["roll_rate"], lift=frame["lift"], drag=frame["drag"])
            m = r.measured.dropna() if r.measured is not None else None
            reviews.append(ThrowReview(
                throw=r.throw, parameters={name: (float(r.release_row[name]), float(r.release_row[uncertainty_column(name)]),
                                                  r.provenance.get(name, ""), "") for name in RELEASE_PARAMETERS},
                simulated=simulated, measured_t=None if m is None else m["t"].to_numpy(),
                measured_xy=None if m is None else m[["x", "y"]].to_numpy(), landing=r.landing,
                landing_area=r.landing_area, wind_speed=session.wind.speed, wind_direction=session.wind.direction,
                status=r.status, message=r.message[:2000]))
        except (TypeError, ValueError) as exc:
            logger.warning("throw %s left out of the session recording: %s", r.throw, exc)
    if not reviews:
        return ""
    try:
        target = out_dir / "session.rrd"
        write_session_recording(reviews, target, connect=settings.connect, serve=settings.serve)
        return str(target)
    except Exception as exc:
        logger.warning("session recording not written: %s: %s", type(exc).__name__, exc)
        return ""


def process_session(session_dir: str | Path, out_dir: str | Path, *, throws: Sequence[str] | None = None,
                    settings: ProcessSettings = ProcessSettings()) -> ProcessResult:
    """Process every throw (or ``throws``) of a session folder into ``out_dir``.

    Parameters
    ----------
    session_dir : str or os.PathLike
        Session folder (``session.toml``, ``calibration/``, ``throws/``); calibrated first when
        ``calibration/cameras.toml`` is missing or stale.
    out_dir : str or os.PathLike
        Output folder (created).
    throws : sequence of str, optional
        Throw ids (``["1", "3"]`` matches ``01`` and ``03``); all when None.
    settings : ProcessSettings

    Returns
    -------
    ProcessResult

    Raises
    ------
    ValueError
        A missing or malformed session.toml, or an unknown throw id. Problems with one throw or
        one camera do not raise: that throw's rows say why.
    """
    started = time.perf_counter()
    if not isinstance(settings, ProcessSettings):
        raise TypeError(f"settings: expected ProcessSettings, got {type(settings).__name__}")
    session_dir = Path(session_dir)
    out_dir = Path(out_dir)
    session = load_session(session_dir)
    selected = select_throws(session, list(throws) if throws is not None else None)
    out_dir.mkdir(parents=True, exist_ok=True)
    cameras_toml, calibration = _calibration(session, out_dir)
    logger.info("session %s: %d throws, calibration %s", session.name, len(selected), calibration)

    keys = {}
    results: dict[str, ThrowResult] = {}
    todo = []
    for index, throw in enumerate(selected):
        key, parts = _throw_key(session, throw, cameras_toml, settings)
        keys[throw.id] = (key, parts)
        cached = None if settings.force else _load_cache(out_dir, throw.id, key, settings)
        if cached is not None:
            logger.info("throw %s: reusing cached results (key %s)", throw.id, key[:12])
            results[throw.id] = cached
        else:
            todo.append((session.throws.index(throw), throw))

    if settings.recording and todo and not (settings.jobs > 1 and len(todo) > 1):
        # the review-copy encoder process starts now, while the interpreter it spawns imports
        # (a --jobs worker starts its own at its first throw)
        from trackkit.recording import RecordingSettings
        from trackkit.review_encoder import shared_encoder

        shared_encoder(RecordingSettings().jobs)

    from tqdm import tqdm

    bar = tqdm(total=len(todo), desc="throws", unit="throw", disable=None if settings.progress else True)
    contexts = {throw.id: _Context(session.folder, out_dir, cameras_toml, settings, index) for index, throw in todo}
    try:
        if settings.jobs > 1 and len(todo) > 1:
            # spawn: the parent has run PyAV/OpenCV threads (calibration), which fork does not survive
            pool = futures.ProcessPoolExecutor(max_workers=min(settings.jobs, len(todo)),
                                               mp_context=multiprocessing.get_context("spawn"))
            with pool:
                jobs = {pool.submit(_worker, session.folder, throw.id, contexts[throw.id]): throw for _, throw in todo}
                for job in futures.as_completed(jobs):
                    throw = jobs[job]
                    try:
                        result = job.result()
                    except Exception as exc:  # a crashed worker loses only its throw
                        result = _fail(throw.id, f"worker failed: {type(exc).__name__}: {exc}")
                    results[throw.id] = _finish(out_dir, result, keys[throw.id])
                    bar.update(1)
        else:
            for _, throw in todo:
                results[throw.id] = _finish(out_dir, _run_throw(session, throw, contexts[throw.id]), keys[throw.id])
                bar.update(1)
    finally:
        bar.close()

    ordered = [results[t.id] for t in selected]
    outputs = _write_outputs(out_dir, ordered)
    try:
        from trackkit.summary import write_summary

        outputs["summary.png"] = write_summary(out_dir / "summary.png", ordered, session=session)
    except Exception as exc:  # the figure is a convenience; the tables are written
        logger.warning("summary.png not written: %s: %s", type(exc).__name__, exc)
    if settings.recording:
        for r in ordered:
            if r.recording and Path(r.recording).is_file():
                outputs[f"{r.throw}.rrd"] = Path(r.recording)
        session_rrd = _session_recording(out_dir, session, ordered, settings)
        if session_rrd:
            outputs["session.rrd"] = Path(session_rrd)
    seconds = time.perf_counter() - started
    manifest = {
        "command": "trackkit process",
        "session": str(session.folder), "session_name": session.name, "out": str(out_dir),
        "calibration": {"status": calibration, "file": str(cameras_toml) if cameras_toml else None,
                        "sha256": hash_files([cameras_toml], session.folder) if cameras_toml else {}},
        "settings": {**settings.key_fields(), "jobs": settings.jobs, "force": settings.force},
        "throws": [{"throw": r.throw, "status": r.status, "message": r.message, "cached": r.cached, "key": r.key,
                    "inputs": keys[r.throw][1]["inputs"], "provenance": r.provenance, "timings": r.timings,
                    "recording": r.recording} for r in ordered],
        "outputs": {name: str(path) for name, path in outputs.items()},
        "seconds": seconds,
    }
    outputs["manifest.json"] = write_manifest(out_dir, manifest)
    return ProcessResult(session=session.folder, out_dir=out_dir, throws=tuple(ordered), outputs=outputs,
                         calibration=calibration, seconds=seconds)


def _finish(out_dir: Path, result: ThrowResult, key_parts: tuple[str, dict]) -> ThrowResult:
    key, parts = key_parts
    result = replace(result, key=key)
    if result.status != "failed" or "processing failed" not in result.message:
        try:
            _save_cache(out_dir, result, parts)
        except OSError as exc:
            logger.warning("throw %s: cache not written: %s", result.throw, exc)
    return result


# ------------------------------------------------------------------------------------ scoring
def score_against_truth(session_dir: str | Path, out_dir: str | Path) -> dict[str, dict[str, float]]:
    """Errors of a run against a synthetic session's truth (``trackkit sample`` sessions).

    Parameters
    ----------
    session_dir : the synthetic session (``truth.csv``, ``throws/NN/truth/``)
    out_dir : the output folder of ``trackkit process``

    Returns
    -------
    dict
        Throw -> ``{<parameter>_error: measured - true (CSV units), <parameter>_uncertainty: the
        run's reported uncertainty (CSV units; the error is covered when within it), path_rms_m: RMS distance of
        the measured path from the true one at the same time since release (each on its own
        release estimate, over the measured points), landing_error_m (NaN when the run measured no
        landing: ``measured_landing_x`` empty in comparison.csv), drone_yaw_error_deg,
        release_time_error_s (drone clock)}``; NaN where not measured.

    Raises
    ------
    ValueError
        When the session has no truth or the run has no release.csv.
    """
    import tomllib

    session_dir, out_dir = Path(session_dir), Path(out_dir)
    truth_csv = session_dir / "truth.csv"
    if not truth_csv.is_file():
        raise ValueError(f"{truth_csv}: no truth (not a synthetic session)")
    if not (out_dir / "release.csv").is_file():
        raise ValueError(f"{out_dir / 'release.csv'}: not found (run trackkit process first)")
    truth = pd.read_csv(truth_csv, dtype={THROW: str}).set_index(THROW)
    release = pd.read_csv(out_dir / "release.csv", dtype={THROW: str}).set_index(THROW)
    comparison = pd.read_csv(out_dir / "comparison.csv", dtype={THROW: str}).set_index(THROW)
    scores: dict[str, dict[str, float]] = {}
    for throw in release.index:
        if throw not in truth.index:
            continue
        row: dict[str, float] = {}
        for name in RELEASE_PARAMETERS:
            error = float(release.loc[throw, name]) - float(truth.loc[throw, name])
            if name == "yaw_deg":
                error = (error + 180.0) % 360.0 - 180.0
            row[f"{name}_error"] = error
            unc = uncertainty_column(name)
            row[f"{name}_uncertainty"] = float(release.loc[throw, unc]) if unc in release.columns else float("nan")
        folder = session_dir / "throws" / throw / "truth"
        path_file, measured_file = folder / "path.csv", out_dir / "paths" / f"{throw}_measured.csv"
        row.update(path_rms_m=float("nan"), landing_error_m=float("nan"), drone_yaw_error_deg=float("nan"),
                   release_time_error_s=float("nan"))
        if path_file.is_file() and measured_file.is_file():
            true_path = pd.read_csv(path_file)
            measured = pd.read_csv(measured_file).dropna()
            if len(measured):
                tau = np.clip(measured["t"].to_numpy(), 0.0, float(true_path["t"].iloc[-1]))
                tx = np.interp(tau, true_path["t"], true_path["x"])
                ty = np.interp(tau, true_path["t"], true_path["y"])
                distance = np.hypot(measured["x"].to_numpy() - tx, measured["y"].to_numpy() - ty)
                row["path_rms_m"] = float(np.sqrt(np.mean(distance**2)))
                # only a measured landing is scored: a path that did not reach the landing (no
                # measured_landing_x in comparison.csv) ends where the track ended
                landed = throw in comparison.index and np.isfinite(comparison.loc[throw, "measured_landing_x"])
                if landed:
                    landing = true_path[["x", "y"]].to_numpy()[-1]
                    row["landing_error_m"] = float(np.hypot(*(measured[["x", "y"]].to_numpy()[-1] - landing)))
        if throw in comparison.index and np.isfinite(comparison.loc[throw, "drone_yaw_deg"]):
            error = float(comparison.loc[throw, "drone_yaw_deg"]) - float(truth.loc[throw, "yaw_deg"])
            row["drone_yaw_error_deg"] = (error + 180.0) % 360.0 - 180.0
        times = folder / "release_times.toml"
        if times.is_file() and throw in comparison.index:
            drone = tomllib.loads(times.read_text()).get("drone", {})
            if "release_time" in drone:
                row["release_time_error_s"] = float(comparison.loc[throw, "release_time_drone_s"]) - float(drone["release_time"])
        scores[throw] = row
    return scores

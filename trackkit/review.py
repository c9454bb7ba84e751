"""What a throw's rerun recording shows, as plain data the pipeline fills.

:class:`ThrowReview` and :class:`CameraReview` are frozen dataclasses of numpy arrays, paths,
floats and strings. They know nothing about rerun (only :mod:`trackkit.recording` imports it), so
the pipeline, the tests and any other producer can build one without a viewer installed.

Units and frames follow the project's conventions: seconds, metres, radians; pixels are the
*source* video's pixels (the recording scales them to the downscaled review copy itself); field
coordinates are the field frame (x downrange, y left, z up).

Examples
--------
>>> review = ThrowReview(throw="01", cameras=[CameraReview(role="back", missing="no back.mp4")])
>>> review.camera("back").missing
'no back.mp4'
>>> review.camera("drone").missing      # a role that was not given at all
'no camera data was given for this throw'
"""

from __future__ import annotations

import logging
import math
import types
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np

__all__ = [
    "ROLES",
    "CameraReview",
    "Parameter",
    "SimulatedPath",
    "ThrowReview",
]

log = logging.getLogger(__name__)

#: Camera roles in the order the recording lays them out.
ROLES: tuple[str, ...] = ("back", "side", "ground", "drone")

_NOT_GIVEN = "no camera data was given for this throw"


class Parameter(NamedTuple):
    """One release parameter as the recording shows it (CSV units: deg, m/s, rad/s).

    Attributes
    ----------
    value : float
        NaN when not measured.
    uncertainty : float
        Same units as `value` (NaN when unknown).
    provenance : str
        Camera, frames and method the value comes from.
    reason : str
        Why it is missing; ``""`` when measured.
    """

    value: float
    uncertainty: float
    provenance: str = ""
    reason: str = ""


def _float(value: Any, name: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise TypeError(f"{name}: expected a number, got {type(value).__name__}")
    return float(value)


def _array(value: Any, name: str, shape: tuple[int | None, ...], dtype=np.float64,
           *, optional: bool = False) -> np.ndarray | None:
    """``value`` as a read-only array whose shape matches ``shape`` (None = any length)."""
    if value is None:
        if optional:
            return None
        if shape and shape[0] not in (None, 0):
            raise ValueError(f"{name}: required (shape {_shape_text(shape)}), got None")
        return np.zeros(tuple(0 if n is None else n for n in shape), dtype=dtype)
    try:
        array = np.array(value, dtype=dtype)
    except (TypeError, ValueError) as exc:
        raise TypeError(f"{name}: expected an array of shape {_shape_text(shape)}, got "
                        f"{type(value).__name__} ({exc})") from None
    if array.ndim != len(shape) or any(n is not None and n != m for n, m in zip(shape, array.shape)):
        raise ValueError(f"{name}: expected shape {_shape_text(shape)}, got {array.shape}")
    array.setflags(write=False)
    return array


def _shape_text(shape: tuple[int | None, ...]) -> str:
    return "(" + ", ".join("N" if n is None else str(n) for n in shape) + ("," if len(shape) == 1 else "") + ")"


def _line_array(value: Any, name: str, frames: int) -> np.ndarray | None:
    """A line overlay: one segment (2, 2) for the whole clip or one per frame (N, 2, 2), px."""
    if value is None:
        return None
    array = np.array(value, dtype=np.float64)
    if array.shape == (2, 2):
        array = array[None]
    elif array.shape == (1, 2, 2):
        pass
    elif array.ndim != 3 or array.shape[1:] != (2, 2) or array.shape[0] != frames:
        raise ValueError(f"{name}: expected the two end points (2, 2) px or one segment per "
                         f"detection frame ({frames}, 2, 2), got shape {array.shape}")
    array.setflags(write=False)
    return array


@dataclass(frozen=True, eq=False)
class CameraReview:
    """One camera of a throw: its footage, calibration, detections and overlays.

    Parameters
    ----------
    role : {"back", "side", "ground", "drone"}
    camera : calibration.Camera, optional
        Calibrated camera (intrinsics and pose in the field frame); ``None`` when the camera is
        not calibrated (no frustum in the 3D view).
    video : str or os.PathLike, optional
        The source video; ``None`` when there is no footage.
    missing : str, default ""
        Why this camera has no footage or no track (shown in the recording in place of the
        video); ``""`` when the footage is there. A missing `video` without a reason gets
        ``"no video"``.
    status : str, default ""
        The tracker's message when something went wrong although the footage is there
        (``"disc not found in any frame"``); ``""`` or ``"ok"`` when fine.
    release_time : float, default NaN
        Release time on this video's own clock (the ``pts`` clock of :mod:`trackkit.video`), s.
        The recording puts this instant at time 0; NaN when unknown (the video is then shown
        from its first frame at time 0 and the recording says so).
    release_frame : int, default -1
        Index of the release frame (``-1`` unknown).
    frames : array_like of int, shape (N,)
        Frame indices of the detections.
    pts : array_like, shape (N,)
        Their times on the video clock, s.
    centre : array_like, shape (N, 2)
        Detected disc centre, px (NaN where not found).
    axes : array_like, shape (N, 2)
        Semi-axes (major, minor) of the fitted ellipse, px.
    angle : array_like, shape (N,)
        Orientation of the major axis, rad, from image +x toward image +y (OpenCV convention).
    found : array_like of bool, shape (N,)
        Whether the disc was found in that frame.
    velocity_line : array_like, shape (2, 2) or (N, 2, 2), optional
        Side view: the fitted velocity line, two end points in px (one for the clip or one per
        detection frame). Stored as (1, 2, 2) or (N, 2, 2).
    roll_line : array_like, shape (2, 2) or (N, 2, 2), optional
        Back view: the line along the disc's rim plane whose tilt is the roll angle, px.
    plate_angle : array_like, shape (N,), optional
        Ground view: the bottom-plate line angle per detection frame, rad (same convention as
        `angle`); drawn through the disc centre.
    plate_line : array_like, shape (2, 2) or (N, 2, 2), optional
        Ground view: the plate line as end points instead of an angle, px.
    path_pixels : array_like, shape (M, 2), optional
        Drone view: the tracked ground path, px.
    path_pts : array_like, shape (M,), optional
        Times of `path_pixels` on the drone video clock, s (the path then grows with time).
    control_points : array_like, shape (K, 2), optional
        Drone view: the ground control points as seen in the image, px.
    control_point_labels : sequence of str, optional
        Their names (K of them) or empty.
    review_video : str or os.PathLike, optional
        An AV1 review copy of `video` made already (for instance by the pipeline while it
        decodes the footage anyway), with the source's media timestamps kept as
        :func:`trackkit.video.transcode_review_copy` keeps them. The recording then logs it as it
        is instead of transcoding the source (which is most of a recording's cost).
    """

    role: str
    camera: Any = None
    video: Path | None = None
    missing: str = ""
    status: str = ""
    release_time: float = math.nan
    release_frame: int = -1
    frames: np.ndarray = field(default=None)  # type: ignore[assignment]
    pts: np.ndarray = field(default=None)  # type: ignore[assignment]
    centre: np.ndarray = field(default=None)  # type: ignore[assignment]
    axes: np.ndarray = field(default=None)  # type: ignore[assignment]
    angle: np.ndarray = field(default=None)  # type: ignore[assignment]
    found: np.ndarray = field(default=None)  # type: ignore[assignment]
    velocity_line: np.ndarray | None = None
    roll_line: np.ndarray | None = None
    plate_angle: np.ndarray | None = None
    plate_line: np.ndarray | None = None
    path_pixels: np.ndarray | None = None
    path_pts: np.ndarray | None = None
    control_points: np.ndarray | None = None
    control_point_labels: tuple[str, ...] = ()
    review_video: Path | None = None

    def __post_init__(self) -> None:
        set_ = lambda name, value: object.__setattr__(self, name, value)  # noqa: E731
        if self.role not in ROLES:
            raise ValueError(f"CameraReview.role: expected one of {ROLES}, got {self.role!r}")
        where = f"CameraReview[{self.role}]"
        if self.camera is not None:
            for attribute in ("K", "size", "R", "center"):
                if not hasattr(self.camera, attribute):
                    raise TypeError(f"{where}.camera: expected a calibration.Camera (with "
                                    f"{attribute}), got {type(self.camera).__name__}")
        if self.video is not None:
            if not isinstance(self.video, (str, Path)) and not hasattr(self.video, "__fspath__"):
                raise TypeError(f"{where}.video: expected a path, got {type(self.video).__name__}")
            set_("video", Path(self.video))
        if self.review_video is not None:
            if not isinstance(self.review_video, (str, Path)) and not hasattr(self.review_video, "__fspath__"):
                raise TypeError(f"{where}.review_video: expected a path, got {type(self.review_video).__name__}")
            set_("review_video", Path(self.review_video))
        for name in ("missing", "status"):
            if not isinstance(getattr(self, name), str):
                raise TypeError(f"{where}.{name}: expected a string, got "
                                f"{type(getattr(self, name)).__name__}")
        if self.video is None and not self.missing:
            set_("missing", "no video")
        set_("release_time", _float(self.release_time, f"{where}.release_time"))
        if isinstance(self.release_frame, bool) or not isinstance(self.release_frame, (int, np.integer)):
            raise TypeError(f"{where}.release_frame: expected an int, got {self.release_frame!r}")
        set_("release_frame", int(self.release_frame))

        frames = _array(self.frames, f"{where}.frames", (None,), np.int64)
        n = len(frames)
        set_("frames", frames)
        set_("pts", _array(self.pts, f"{where}.pts", (n,)))
        set_("centre", _array(self.centre, f"{where}.centre", (n, 2)))
        set_("axes", _array(self.axes, f"{where}.axes", (n, 2)))
        set_("angle", _array(self.angle, f"{where}.angle", (n,)))
        set_("found", _array(self.found, f"{where}.found", (n,), bool))
        if n and np.any(np.diff(self.pts) <= 0):
            raise ValueError(f"{where}.pts: detection times must strictly increase")
        for name in ("velocity_line", "roll_line", "plate_line"):
            set_(name, _line_array(getattr(self, name), f"{where}.{name}", n))
        set_("plate_angle", _array(self.plate_angle, f"{where}.plate_angle", (n,), optional=True))
        path = _array(self.path_pixels, f"{where}.path_pixels", (None, 2), optional=True)
        set_("path_pixels", path)
        set_("path_pts", _array(self.path_pts, f"{where}.path_pts",
                                (0 if path is None else len(path),), optional=True))
        points = _array(self.control_points, f"{where}.control_points", (None, 2), optional=True)
        set_("control_points", points)
        labels = tuple(str(label) for label in self.control_point_labels)
        if labels and (points is None or len(labels) != len(points)):
            raise ValueError(f"{where}.control_point_labels: expected one label per control point "
                             f"({0 if points is None else len(points)}), got {len(labels)}")
        set_("control_point_labels", labels)

    @property
    def present(self) -> bool:
        """True when there is footage to show."""
        return self.video is not None and not self.missing

    @property
    def size(self) -> tuple[int, int] | None:
        """Source image (width, height) in px from the calibration, or None."""
        return None if self.camera is None else tuple(int(v) for v in self.camera.size)

    @classmethod
    def from_track(cls, role: str, track: Any, *, camera: Any = None, video: Any = None,
                   **overlays: Any) -> CameraReview:
        """Build from a ``trackkit.release.CameraTrack``-like object (duck-typed).

        Parameters
        ----------
        role : str
        track : object
            With ``frames, pts, centre, axes, angle, found, release_time`` and optionally
            ``release_frame, status, video, camera, overlays`` (a dict with ``"velocity_line"``,
            ``"roll_line"``, ``"plate_line"`` (angles (N,) or segments), ``"path_pixels"``,
            ``"control_points"``...).
        camera, video : optional
            Override the track's own.
        **overlays
            Override or add overlay fields of :class:`CameraReview`.
        """
        given = dict(getattr(track, "overlays", None) or {})
        fields_ = {}
        for key in ("velocity_line", "roll_line", "plate_angle", "path_pixels", "path_pts",
                    "control_points", "control_point_labels"):
            if key in given:
                fields_[key] = given[key]
        if "plate_line" in given and given["plate_line"] is not None:
            plate = np.asarray(given["plate_line"], dtype=float)
            fields_["plate_angle" if plate.ndim == 1 else "plate_line"] = plate
        fields_.update(overlays)
        status = str(getattr(track, "status", "") or "")
        status = "" if status == "ok" else status
        frames = np.asarray(track.frames)
        angle = np.asarray(track.angle, dtype=float)
        if angle.shape != frames.shape:
            # A track whose per-frame ellipse angles are not one per frame (a producer bug): keep
            # its detections and release, draw no ellipses, and say so in the camera's status.
            log.warning("%s camera: the track's angle has shape %s, not one per frame %s; ellipses "
                         "are not drawn", role, angle.shape, frames.shape)
            note = f"ellipse angles not given per frame (shape {angle.shape}); ellipses not drawn"
            status = f"{status}; {note}" if status else note
            angle = np.full(frames.shape, np.nan)
        return cls(
            role=role,
            camera=camera if camera is not None else getattr(track, "camera", None),
            video=video if video is not None else getattr(track, "video", None),
            status=status,
            release_time=float(getattr(track, "release_time", math.nan)),
            release_frame=int(getattr(track, "release_frame", -1)),
            frames=frames, pts=track.pts, centre=track.centre, axes=track.axes,
            angle=angle, found=track.found, **fields_,
        )


@dataclass(frozen=True, eq=False)
class SimulatedPath:
    """The arrays of a simulated flight the recording draws (from a ``simcore.Trajectory``).

    Parameters
    ----------
    t : array_like, shape (N,)
        s since release.
    position, velocity : array_like, shape (N, 3)
        m, m/s, field frame.
    body_axes : array_like, shape (N, 3, 3)
        Rows: disc body x, y, z (z = top normal) in the field frame.
    alpha : array_like, shape (N,)
        Angle of attack, rad.
    roll : array_like, shape (N,)
        Roll angle (phi of the heading-frame Euler angles, the study's plot), rad.
    roll_rate : array_like, shape (N,)
        rad/s.
    lift, drag : array_like, shape (N,)
        N.
    """

    t: np.ndarray
    position: np.ndarray
    velocity: np.ndarray
    body_axes: np.ndarray
    alpha: np.ndarray
    roll: np.ndarray
    roll_rate: np.ndarray
    lift: np.ndarray
    drag: np.ndarray

    def __post_init__(self) -> None:
        t = _array(self.t, "SimulatedPath.t", (None,))
        n = len(t)
        if n < 2 or np.any(np.diff(t) <= 0):
            raise ValueError("SimulatedPath.t: expected at least two strictly increasing times")
        object.__setattr__(self, "t", t)
        for name, shape in (("position", (n, 3)), ("velocity", (n, 3)), ("body_axes", (n, 3, 3)),
                            ("alpha", (n,)), ("roll", (n,)), ("roll_rate", (n,)), ("lift", (n,)),
                            ("drag", (n,))):
            object.__setattr__(self, name, _array(getattr(self, name), f"SimulatedPath.{name}", shape))

    @classmethod
    def from_trajectory(cls, trajectory: Any) -> SimulatedPath:
        """Take the arrays of a ``simcore.Trajectory`` (roll = ``attitude_heading[:, 0]``)."""
        return cls(t=trajectory.t, position=trajectory.position, velocity=trajectory.velocity,
                   body_axes=trajectory.body_axes, alpha=trajectory.alpha,
                   roll=np.asarray(trajectory.attitude_heading)[:, 0],
                   roll_rate=trajectory.roll_rate, lift=trajectory.lift, drag=trajectory.drag)

    @property
    def speed(self) -> np.ndarray:
        """(N,) m/s."""
        return np.linalg.norm(self.velocity, axis=1)

    @property
    def flight_time(self) -> float:
        """s from release to landing."""
        return float(self.t[-1])


def _parameter(name: str, value: Any) -> Parameter:
    if isinstance(value, Parameter):
        raw = tuple(value)
    elif all(hasattr(value, a) for a in ("value", "uncertainty")):
        raw = (value.value, value.uncertainty, getattr(value, "provenance", ""),
               getattr(value, "reason", ""))
    elif isinstance(value, (tuple, list)) and 2 <= len(value) <= 4:
        raw = tuple(value) + ("",) * (4 - len(value))
    else:
        raise TypeError(f"ThrowReview.parameters[{name!r}]: expected (value, uncertainty, "
                        f"provenance, reason) or an object with those attributes, got "
                        f"{type(value).__name__}")
    number, uncertainty, provenance, reason = raw
    return Parameter(_float(number, f"parameters[{name!r}].value"),
                     _float(uncertainty, f"parameters[{name!r}].uncertainty"),
                     str(provenance or ""), str(reason or ""))


def _polygon(value: Any) -> np.ndarray | None:
    """Landing area outline as a closed (P, 2) ring (exterior only)."""
    if value is None:
        return None
    if hasattr(value, "geom_type"):          # shapely geometry, duck-typed
        if value.is_empty:
            return None
        geometry = value
        if value.geom_type == "MultiPolygon":
            geometry = max(value.geoms, key=lambda g: g.area)
        if geometry.geom_type == "Polygon":
            ring = np.asarray(geometry.exterior.coords, dtype=float)[:, :2]
        else:                                 # a line or point when samples are degenerate
            ring = np.asarray(geometry.coords, dtype=float)[:, :2]
    else:
        ring = _array(value, "ThrowReview.landing_area", (None, 2))
    ring = np.array(ring, dtype=float)
    if len(ring) and not np.array_equal(ring[0], ring[-1]):
        ring = np.vstack([ring, ring[:1]])
    ring.setflags(write=False)
    return ring


@dataclass(frozen=True, eq=False)
class ThrowReview:
    """Everything a throw's recording shows.

    Parameters
    ----------
    throw : str
        Throw id (the recording is ``OUT/<throw>.rrd``).
    cameras : mapping role -> CameraReview, or iterable of CameraReview
        A role that is not given is shown as missing.
    parameters : mapping name -> Parameter-like, optional
        Release parameters by CSV name (``speed_mps``, ``roll_deg``...), each a
        :class:`Parameter`, a ``(value, uncertainty, provenance, reason)`` tuple or an object
        with those attributes (``trackkit.release.Measured``). CSV units.
    simulated : simcore.Trajectory or SimulatedPath, optional
        The simulation of the throw; a Trajectory is reduced to a :class:`SimulatedPath`.
    measured_t : array_like, shape (M,), optional
        s since release of the measured (drone) path.
    measured_xy : array_like, shape (M, 2), optional
        Measured ground path, field m.
    landing : array_like, shape (L, 2), optional
        Monte Carlo landing points, field m.
    landing_area : shapely geometry or array_like (P, 2), optional
        Monte Carlo landing area (outline).
    wind_speed : float, default 0
        m/s at the reference height.
    wind_direction : float, default 0
        Direction the wind blows toward, rad, counter-clockwise from field +x.
    disc_diameter : float, default 0.211
        m, for the disc mesh.
    disc_name : str, default ""
    control_points_field : array_like, shape (K, 2), optional
        Ground control points in the field frame, m.
    status : str, default "ok"
    message : str, default ""
        Why something is missing for this throw.
    """

    throw: str
    cameras: Mapping[str, CameraReview] = field(default_factory=dict)
    parameters: Mapping[str, Parameter] = field(default_factory=dict)
    simulated: Any = None
    measured_t: np.ndarray | None = None
    measured_xy: np.ndarray | None = None
    landing: np.ndarray | None = None
    landing_area: Any = None
    wind_speed: float = 0.0
    wind_direction: float = 0.0
    disc_diameter: float = 0.211
    disc_name: str = ""
    control_points_field: np.ndarray | None = None
    status: str = "ok"
    message: str = ""

    def __post_init__(self) -> None:
        set_ = lambda name, value: object.__setattr__(self, name, value)  # noqa: E731
        if not isinstance(self.throw, str) or not self.throw or "/" in self.throw:
            raise ValueError(f"ThrowReview.throw: expected a non-empty id without '/', got {self.throw!r}")
        given = self.cameras.values() if isinstance(self.cameras, Mapping) else self.cameras
        if not isinstance(given, Iterable):
            raise TypeError("ThrowReview.cameras: expected a mapping role -> CameraReview or a list")
        cameras: dict[str, CameraReview] = {}
        for camera in given:
            if not isinstance(camera, CameraReview):
                raise TypeError(f"ThrowReview.cameras: expected CameraReview, got {type(camera).__name__}")
            if camera.role in cameras:
                raise ValueError(f"ThrowReview.cameras: role {camera.role!r} given twice")
            cameras[camera.role] = camera
        if isinstance(self.cameras, Mapping):
            for key, camera in self.cameras.items():
                if key != camera.role:
                    raise ValueError(f"ThrowReview.cameras[{key!r}] has role {camera.role!r}")
        set_("cameras", types.MappingProxyType(cameras))
        if not isinstance(self.parameters, Mapping):
            raise TypeError("ThrowReview.parameters: expected a mapping name -> parameter")
        set_("parameters", types.MappingProxyType(
            {str(name): _parameter(str(name), value) for name, value in self.parameters.items()}))
        simulated = self.simulated
        if simulated is not None and not isinstance(simulated, SimulatedPath):
            if not hasattr(simulated, "attitude_heading"):
                raise TypeError("ThrowReview.simulated: expected a simcore.Trajectory or "
                                f"SimulatedPath, got {type(simulated).__name__}")
            simulated = SimulatedPath.from_trajectory(simulated)
        set_("simulated", simulated)
        if (self.measured_t is None) != (self.measured_xy is None):
            raise ValueError("ThrowReview: give measured_t and measured_xy together")
        xy = _array(self.measured_xy, "ThrowReview.measured_xy", (None, 2), optional=True)
        set_("measured_xy", xy)
        set_("measured_t", _array(self.measured_t, "ThrowReview.measured_t",
                                  (0 if xy is None else len(xy),), optional=True))
        set_("landing", _array(self.landing, "ThrowReview.landing", (None, 2), optional=True))
        set_("landing_area", _polygon(self.landing_area))
        set_("control_points_field", _array(self.control_points_field,
                                            "ThrowReview.control_points_field", (None, 2), optional=True))
        for name in ("wind_speed", "wind_direction", "disc_diameter"):
            set_(name, _float(getattr(self, name), f"ThrowReview.{name}"))
        if not (self.wind_speed >= 0 and math.isfinite(self.wind_speed)):
            raise ValueError(f"ThrowReview.wind_speed: expected >= 0 m/s, got {self.wind_speed}")
        if not (self.disc_diameter > 0 and math.isfinite(self.disc_diameter)):
            raise ValueError(f"ThrowReview.disc_diameter: expected > 0 m, got {self.disc_diameter}")
        for name in ("disc_name", "status", "message"):
            if not isinstance(getattr(self, name), str):
                raise TypeError(f"ThrowReview.{name}: expected a string")

    def camera(self, role: str) -> CameraReview:
        """The camera of ``role``; a placeholder that says it is missing if none was given."""
        if role not in ROLES:
            raise ValueError(f"role: expected one of {ROLES}, got {role!r}")
        return self.cameras.get(role) or CameraReview(role=role, missing=_NOT_GIVEN)

    @property
    def missing_cameras(self) -> dict[str, str]:
        """Role -> reason for every camera without footage."""
        return {role: self.camera(role).missing for role in ROLES if not self.camera(role).present}

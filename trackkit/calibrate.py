"""Session-level calibration: every camera of a session -> ``SESSION/calibration/cameras.toml``.

``trackkit calibrate SESSION`` (wired in trackkit/cli.py) calls :func:`main_calibrate`, or
:func:`calibrate_session` and :func:`format_report` directly.
"""

from __future__ import annotations

import datetime as _dt
import logging
import math
from dataclasses import dataclass
from pathlib import Path

from calibration.camera import Camera
from calibration.drone import drone_ground_map
from calibration.extrinsics import ExtrinsicsResult, extrinsics_from_board, extrinsics_from_points
from calibration.files import CameraRecord, load_camera_records, save_cameras
from calibration.intrinsics import IntrinsicsResult, calibrate_intrinsics
from calibration.session import CalibrationConfig, CameraConfig, load_calibration_config

logger = logging.getLogger(__name__)

OUTPUT = Path("calibration") / "cameras.toml"


@dataclass(frozen=True)
class CameraReport:
    """One camera's calibration outcome (``status`` is ``"ok"`` or ``"failed"``)."""

    name: str
    role: str
    status: str
    reason: str = ""
    rms_px: float = float("nan")
    views_used: int = 0
    position: tuple[float, float, float] | None = None
    extrinsics_rms_px: float = float("nan")
    intrinsics_from: str = ""
    warnings: tuple[str, ...] = ()
    distortion_terms: int = 0  # lens distortion coefficients fitted (0: not known, e.g. reused from an older file)


@dataclass(frozen=True)
class SessionCalibrationReport:
    """Outcome of :func:`calibrate_session`; ``output`` is None when no cameras.toml was written."""

    session_dir: Path
    cameras: tuple[CameraReport, ...]
    output: Path | None = None

    @property
    def ok(self) -> bool:
        return bool(self.cameras) and all(c.status == "ok" for c in self.cameras)

    @property
    def failed(self) -> tuple[CameraReport, ...]:
        return tuple(c for c in self.cameras if c.status != "ok")


def _reused_intrinsics(config: CameraConfig, reuse: Path) -> tuple[Camera | None, str, dict]:
    try:
        records, _ = load_camera_records(reuse)
    except ValueError as exc:
        return None, f"cannot reuse intrinsics: {exc}", {}
    key = config.reuse_camera or config.name
    record = records.get(key)
    if record is None:
        return None, f"cannot reuse intrinsics: {reuse} has no camera {key!r} (has {sorted(records)})", {}
    camera = record.camera
    if config.model and camera.model and config.model != camera.model:
        return None, (f"cannot reuse intrinsics: {reuse} [{key}] is model {camera.model!r}, "
                      f"session.toml says {config.model!r} (same camera and mode needed)"), {}
    if camera.lens != config.lens:
        return None, f"cannot reuse intrinsics: {reuse} [{key}] has a {camera.lens} lens, session.toml says {config.lens}", {}
    extras = {k: record.extras[k] for k in ("rms_px", "views_used", "per_view_errors") if k in record.extras}
    return camera.replace(name=config.name, role=config.role, model=config.model or camera.model,
                          rvec=camera.rvec * 0, tvec=camera.tvec * 0), "", extras


def _calibrate_camera(cfg: CalibrationConfig, cam: CameraConfig, reuse: Path | None) -> tuple[CameraReport, CameraRecord | None]:
    session = cfg.session_dir

    def rel(path: Path) -> str:
        try:
            return str(path.relative_to(session))
        except ValueError:
            return str(path)

    def failed(reason: str, **kw) -> tuple[CameraReport, None]:
        logger.warning("camera %s: %s", cam.name, reason)
        return CameraReport(cam.name, cam.role, "failed", reason, **kw), None

    extras: dict = {"date": _dt.date.today().isoformat()}
    warnings: list[str] = []
    # ---- intrinsics
    intrinsics: IntrinsicsResult | None = None
    reuse_path = cam.reuse or (reuse if cam.intrinsics is None else None)
    if cam.intrinsics is not None and cam.reuse is None:
        if not cam.intrinsics.exists():
            return failed(f"intrinsics footage {rel(cam.intrinsics)} not found")
        intrinsics = calibrate_intrinsics(cam.intrinsics, cfg.board, name=cam.name, role=cam.role, lens=cam.lens, model=cam.model,
                                          distortion=cam.distortion)
        if not intrinsics.ok:
            return failed(f"intrinsics: {intrinsics.reason}")
        camera = intrinsics.camera
        warnings += list(intrinsics.warnings)
        rms, views, source = intrinsics.rms_px, intrinsics.views_used, rel(cam.intrinsics)
        extras.update(rms_px=rms, views_used=views, per_view_errors=list(intrinsics.per_view_errors),
                      coverage=intrinsics.coverage, intrinsics_source=source,
                      distortion_terms=intrinsics.distortion_terms)
    elif reuse_path is not None:
        camera, reason, reused = _reused_intrinsics(cam, reuse_path)
        if camera is None:
            return failed(reason)
        rms, views, source = float(reused.get("rms_px", math.nan)), int(reused.get("views_used", 0)), f"reused {reuse_path}"
        extras.update(reused)
        extras["intrinsics_source"] = source
    else:
        return failed("no intrinsics: give intrinsics = \"calibration/<name>_intrinsics.mp4\" or reuse = \"cameras.toml\"")
    # ---- pose
    pose: ExtrinsicsResult | None = None
    if cam.role == "drone":
        if not cfg.ground_control:
            return failed("drone: no [[ground_control]] points in session.toml", rms_px=rms, views_used=views)
        if cam.ground_video is None or not cam.ground_video.exists():
            where = rel(cam.ground_video) if cam.ground_video is not None else "?"
            return failed(f"drone: ground footage {where} not found (set ground_video)", rms_px=rms, views_used=views)
        ground = drone_ground_map(cam.ground_video, cfg.ground_control, camera=camera, height=cam.height, register=False)
        if not ground.ok:
            return failed(f"drone ground control: {ground.reason}", rms_px=rms, views_used=views)
        camera = ground.camera
        warnings += list(ground.warnings)
        extras.update(gcp_rms_m=ground.gcp_rms_m, gcp_used=list(ground.gcp_used), ground_homography=ground.ground_h.tolist(),
                      extrinsics_source=rel(cam.ground_video), height=cam.height)
        ext_rms = math.nan
    elif cam.extrinsics is not None:
        if not cam.extrinsics.footage.exists():
            return failed(f"extrinsics footage {rel(cam.extrinsics.footage)} not found", rms_px=rms, views_used=views)
        pose = extrinsics_from_board(camera, cam.extrinsics.footage, cfg.board, cam.extrinsics.origin, cam.extrinsics.rotation_deg)
        extras.update(extrinsics_source=rel(cam.extrinsics.footage), board_origin=list(cam.extrinsics.origin),
                      board_rotation_deg=list(cam.extrinsics.rotation_deg))
    elif cam.scene_points:
        pose = extrinsics_from_points(camera, [p.field for p in cam.scene_points], [p.pixel for p in cam.scene_points])
        extras.update(extrinsics_source="scene_points")
    else:
        return failed("no pose: give extrinsics = {board = ..., board_origin = [...]} or scene_points", rms_px=rms, views_used=views)
    if pose is not None:
        if not pose.ok:
            return failed(f"extrinsics: {pose.reason}", rms_px=rms, views_used=views)
        camera = pose.camera
        warnings += list(pose.warnings)
        ext_rms = pose.rms_px
        extras.update(extrinsics_rms_px=ext_rms, extrinsics_points=pose.points_used)
    if warnings:
        extras["warnings"] = warnings
    position = tuple(float(v) for v in camera.center)
    report = CameraReport(cam.name, cam.role, "ok", "", rms, views, position, ext_rms, source, tuple(warnings),
                          distortion_terms=int(extras.get("distortion_terms", 0)))
    return report, CameraRecord(camera, extras)


def calibrate_session(
    session_dir: str | Path, *, reuse: str | Path | None = None, write_partial: bool = False
) -> SessionCalibrationReport:
    """Calibrate every camera of a session and write ``SESSION/calibration/cameras.toml``.

    Parameters
    ----------
    reuse : cameras.toml whose intrinsics are used for cameras without intrinsics footage
    write_partial : write the cameras that succeeded even when some failed (default: the file is
        written only when every camera is calibrated, so a broken session leaves no cameras.toml)

    Raises
    ------
    ValueError
        When session.toml is missing or malformed (the message names the key).
    """
    session_dir = Path(session_dir)
    config = load_calibration_config(session_dir)
    reuse_path = Path(reuse) if reuse is not None else None
    reports: list[CameraReport] = []
    records: list[CameraRecord] = []
    if not config.cameras:
        return SessionCalibrationReport(session_dir, (CameraReport("-", "-", "failed", "session.toml has no [cameras.<name>] tables"),))
    for cam in config.cameras.values():
        logger.info("calibrating %s (%s)", cam.name, cam.role)
        report, record = _calibrate_camera(config, cam, reuse_path)
        reports.append(report)
        if record is not None:
            records.append(record)
    output = None
    if records and (write_partial or len(records) == len(reports)):
        output = save_cameras(session_dir / OUTPUT, records, {"session": session_dir.name})
    return SessionCalibrationReport(session_dir, tuple(reports), output)


def _fmt(value: float, digits: int) -> str:
    return "-" if value is None or not math.isfinite(value) else f"{value:.{digits}f}"


def format_report(report: SessionCalibrationReport) -> str:
    """Table: camera, role, status, RMS px, views used, lens distortion terms, pose RMS, position
    (field m); then the failures and warnings."""
    header = (f"{'camera':<10} {'role':<7} {'status':<7} {'RMS px':>7} {'views':>5} {'lens terms':>10} {'pose RMS px':>11}"
              "  position (x, y, z) m")
    lines = [header, "-" * len(header)]
    for c in report.cameras:
        position = "-" if c.position is None else "({:.3f}, {:.3f}, {:.3f})".format(*c.position)
        terms = str(c.distortion_terms) if c.distortion_terms else "-"
        lines.append(f"{c.name:<10} {c.role:<7} {c.status:<7} {_fmt(c.rms_px, 3):>7} {c.views_used:>5} {terms:>10} "
                     f"{_fmt(c.extrinsics_rms_px, 3):>11}  {position}")
    for c in report.failed:
        lines.append(f"FAILED {c.name}: {c.reason}")
    for c in report.cameras:
        for warning in c.warnings:
            lines.append(f"warning {c.name}: {warning}")
    lines.append(f"wrote {report.output}" if report.output is not None else "no cameras.toml written")
    return "\n".join(lines)


def main_calibrate(session_dir: str | Path, *, reuse: str | Path | None = None) -> int:
    """Run :func:`calibrate_session`, log the table; 0 when every camera is calibrated, else 1 (2: bad session.toml)."""
    try:
        report = calibrate_session(session_dir, reuse=reuse)
    except ValueError as exc:
        logger.error("%s", exc)
        return 2
    text = format_report(report)
    (logger.info if report.ok else logger.error)("\n%s", text)
    return 0 if report.ok else 1

"""Render presets of synthetic sessions: image sizes, frame rates, exposures, bitrates, clip lengths.

``full`` is the study's setup (2.7K at 240 fps near cameras, a 4K 30 fps drone, bitrates of
such cameras); ``sample`` is the small session committed in ``sample_videos/`` (near-camera
bitrate scaled from ``full`` by the pixel rate); ``tiny`` is for tests.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

__all__ = ["CameraMode", "RenderPreset", "PRESETS", "get_preset"]


@dataclass(frozen=True)
class CameraMode:
    """How one kind of camera records.

    Attributes
    ----------
    size : (int, int)
        Image (width, height), pixels (even).
    fps : float
        Frames per second.
    bitrate : int
        H.264 target bitrate, bit/s.
    exposure : float
        Exposure (shutter) time, s.
    readout : float or None
        Rolling-shutter readout time (first to last row), s; None for a global shutter.
    lead : (float, float)
        Range of the time the recording starts before the release, s.
    tail : (float, float)
        Range of the time the recording goes on after the release (near cameras) or after
        the landing (drone), s.
    noise : float
        Standard deviation of the sensor noise, 8-bit grey levels.
    """

    size: tuple[int, int]
    fps: float
    bitrate: int
    exposure: float
    readout: float | None
    lead: tuple[float, float]
    tail: tuple[float, float]
    noise: float = 2.0

    def __post_init__(self) -> None:
        w, h = self.size
        if w % 2 or h % 2 or w < 16 or h < 16:
            raise ValueError(f"CameraMode.size: expected even width and height >= 16, got {self.size}")
        if not self.fps > 0:
            raise ValueError(f"CameraMode.fps: expected > 0, got {self.fps}")
        if not 0 < self.exposure <= 1.0 / self.fps:
            raise ValueError(f"CameraMode.exposure: expected 0 < exposure <= 1/fps = {1 / self.fps:.4g} s, got {self.exposure}")
        if self.readout is not None and not 0 < self.readout <= 1.0 / self.fps:
            raise ValueError(f"CameraMode.readout: expected None or 0 < readout <= 1/fps, got {self.readout}")
        for name in ("lead", "tail"):
            lo, hi = getattr(self, name)
            if not 0 <= lo <= hi:
                raise ValueError(f"CameraMode.{name}: expected 0 <= min <= max, got {(lo, hi)}")


@dataclass(frozen=True)
class RenderPreset:
    """Everything that sets the size and cost of a synthetic session.

    Attributes
    ----------
    name : str
    near : CameraMode
        The back, side and ground cameras.
    drone : CameraMode
    supersample : int
        Disc samples per pixel along each axis (anti-aliasing).
    motion_samples : int
        Sub-frame poses averaged over the exposure of a near-camera frame (motion blur).
    x264_preset : str
        libx264 speed preset.
    calibration_poses : int
        Board poses in each camera's intrinsics footage.
    calibration_hold : int
        Frames each board pose is held for.
    """

    name: str
    near: CameraMode
    drone: CameraMode
    supersample: int = 3
    motion_samples: int = 4
    x264_preset: str = "veryfast"
    calibration_poses: int = 30
    calibration_hold: int = 2

    def with_rolling_shutter(self, near_readout: float | None, drone_readout: float | None = None) -> "RenderPreset":
        """The same preset with rolling-shutter readout times (s; None for a global shutter)."""
        return replace(self, near=replace(self.near, readout=near_readout),
                       drone=replace(self.drone, readout=drone_readout))


_FULL_NEAR_PIXEL_RATE = 2704 * 1520 * 240
_FULL_NEAR_BITRATE = 60_000_000


def _scaled(size: tuple[int, int], fps: float) -> int:
    return int(round(_FULL_NEAR_BITRATE * size[0] * size[1] * fps / _FULL_NEAR_PIXEL_RATE, -3))


PRESETS: dict[str, RenderPreset] = {
    "full": RenderPreset(
        name="full",
        near=CameraMode(size=(2704, 1520), fps=240.0, bitrate=_FULL_NEAR_BITRATE, exposure=1 / 1600,
                        readout=None, lead=(1.5, 3.0), tail=(1.5, 2.5), noise=2.0),
        drone=CameraMode(size=(3840, 2160), fps=30.0, bitrate=60_000_000, exposure=1 / 500,
                         readout=None, lead=(1.5, 3.0), tail=(1.5, 3.0), noise=1.5),
        supersample=3, motion_samples=5, x264_preset="veryfast", calibration_poses=40, calibration_hold=3,
    ),
    "sample": RenderPreset(
        name="sample",
        near=CameraMode(size=(960, 540), fps=240.0, bitrate=_scaled((960, 540), 240.0), exposure=1 / 1600,
                        readout=None, lead=(0.5, 0.65), tail=(0.4, 0.5), noise=2.0),
        drone=CameraMode(size=(1280, 720), fps=30.0, bitrate=3_000_000, exposure=1 / 500,
                         readout=None, lead=(0.4, 0.8), tail=(0.4, 0.7), noise=1.5),
        supersample=3, motion_samples=4, x264_preset="superfast", calibration_poses=20, calibration_hold=1,
    ),
    "tiny": RenderPreset(
        name="tiny",
        near=CameraMode(size=(320, 180), fps=240.0, bitrate=_scaled((320, 180), 240.0), exposure=1 / 1600,
                        readout=None, lead=(0.35, 0.4), tail=(0.15, 0.2), noise=2.0),
        drone=CameraMode(size=(480, 270), fps=30.0, bitrate=1_000_000, exposure=1 / 500,
                         readout=None, lead=(0.2, 0.3), tail=(0.1, 0.2), noise=1.5),
        supersample=2, motion_samples=2, x264_preset="superfast", calibration_poses=12, calibration_hold=1,
    ),
}


def get_preset(preset: str | RenderPreset) -> RenderPreset:
    """A preset by name (``full``, ``sample``, ``tiny``) or the preset itself."""
    if isinstance(preset, RenderPreset):
        return preset
    if not isinstance(preset, str) or preset not in PRESETS:
        raise ValueError(f"preset: expected one of {sorted(PRESETS)} or a RenderPreset, got {preset!r}")
    return PRESETS[preset]

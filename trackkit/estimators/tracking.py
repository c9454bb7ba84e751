"""Finding and following the disc in one near camera's video.

Two passes over the video, both through :mod:`trackkit.video` (real timestamps):

1. **Search** (every frame decoded from the start, luma only, a region of interest at reduced
   resolution): the region is where a disc released near the field origin can fly in the first
   0.2 s (calibrated camera + a fan of plausible releases); a temporal-median background,
   frame-wise foreground blobs of a disc's size, and greedy constant-velocity linking give the
   flight track: the longest fast track that starts near the predicted release pixel. On large
   frames decoding stops once that track is a convincing flight that has left the view
   (checkpoints, :func:`search_flight`); the rest of the video is not decoded.
2. **Measure** (colour, only the frames around the release, only the rectangle the disc crosses,
   at a working scale that keeps the disc around 50 px): median background of that stack, the
   disc's chromaticity learned from the clean search detections, a mask of disc-coloured
   foreground around the predicted position, and its area moments (centroid, covariance, area)
   with sub-pixel boundaries (soft alpha on the boundary band). A detection touching other
   foreground (the hand, the arm) is flagged ``contact``.

All pixel coordinates are full-resolution distorted pixels of the camera.
"""

from __future__ import annotations

import dataclasses
import logging
import math
from dataclasses import dataclass, field

import cv2
import numpy as np
from numpy.typing import NDArray

from trackkit.video import VideoError, frame_array, probe, read_frames, read_timestamps

__all__ = ["SearchResult", "DiscObservations", "search_flight", "measure_disc", "flight_fan"]

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class SearchResult:
    """Coarse flight track of the search pass.

    Attributes
    ----------
    frames : ndarray, shape (N,), int
        Frame indices of the track.
    pts : ndarray, shape (N,), s
    centre : ndarray, shape (N, 2), full-resolution pixels
    area : ndarray, shape (N,), full-resolution pixels^2
    status : str
        ``"ok"`` or why no track was found.
    all_pts : ndarray, shape (M,), s
        Timestamps of every frame of the video.
    truncated : str
        Why the video ended early ("" if it did not).
    stack : dict
        When the search ran at full resolution: ``{"origin": (x0, y0), "frames": (M,) int,
        "pts": (M,) s, "images": (M, h, w) uint8 luma}``, the decoded region of every frame, so
        that the measure pass need not decode the video a second time; else empty.
    stopped_early : int or None
        Index of the last frame decoded when the search stopped early, the flight found and
        gone (:func:`search_flight`); None when it decoded the whole video. The frames after it
        were not decoded: not in ``stack``, not seen by a ``tap``, their problems unseen.
    """

    frames: NDArray[np.int64]
    pts: NDArray[np.float64]
    centre: NDArray[np.float64]
    area: NDArray[np.float64]
    status: str
    all_pts: NDArray[np.float64]
    truncated: str = ""
    stack: dict = field(default_factory=dict, repr=False)
    stopped_early: int | None = None


@dataclass(frozen=True)
class DiscObservations:
    """Per-frame measurements of the disc in one camera (measure pass).

    Attributes
    ----------
    frames : ndarray, shape (N,), int
    pts : ndarray, shape (N,), s, video time
    found : ndarray, shape (N,), bool
    centre : ndarray, shape (N, 2), pixels (NaN where not found)
    covariance : ndarray, shape (N, 2, 2), pixels^2, area covariance of the silhouette
    area : ndarray, shape (N,), pixels^2
    contact : ndarray, shape (N,), bool
        The disc blob touches other foreground (hand/arm) or is clipped by the ROI/image.
    sigma : ndarray, shape (N,), pixels
        Expected centroid noise of each detection.
    scale : float
        Working scale of the measurement pass (1 = full resolution).
    crops : dict
        ``{"origin": (x0, y0) full-res px, "scale": s, "images": (N, h, w, 3) or (N, h, w) uint8 (luma when reused from the search pass),
        "background": (h, w, 3) uint8}``: the working stack, kept for the spin estimator and
        overlays.
    """

    frames: NDArray[np.int64]
    pts: NDArray[np.float64]
    found: NDArray[np.bool_]
    centre: NDArray[np.float64]
    covariance: NDArray[np.float64]
    area: NDArray[np.float64]
    contact: NDArray[np.bool_]
    sigma: NDArray[np.float64]
    scale: float
    crops: dict = field(default_factory=dict, repr=False)
    status: str = "ok"


# ------------------------------------------------------------------------------ fan prediction
def _release_fan(release_height: float, n: int = 400) -> tuple[NDArray, NDArray]:
    """A fixed, seeded fan of plausible releases near the field origin.

    12-36 m/s, yaw +-45 deg, pitch -10..30 deg, release point within +-0.5 m downrange,
    +-0.6 m across and +-0.4 m of ``release_height``.

    Returns
    -------
    p0 : ndarray, shape (n, 3), field m
    v : ndarray, shape (n, 3), field m/s
    """
    rng = np.random.default_rng(0)
    yaw = np.radians(rng.uniform(-45, 45, n))
    pitch = np.radians(rng.uniform(-10, 30, n))
    speed = rng.uniform(12, 36, n)
    p0 = np.column_stack([rng.uniform(-0.5, 0.5, n), rng.uniform(-0.6, 0.6, n),
                          release_height + rng.uniform(-0.4, 0.4, n)])
    v = speed[:, None] * np.column_stack([np.cos(pitch) * np.cos(yaw), np.cos(pitch) * np.sin(yaw), np.sin(pitch)])
    return p0, v


def flight_fan(camera, release_height: float, diameter: float, *, times=None) -> tuple[NDArray, NDArray, NDArray]:
    """Pixels and sizes where a disc released near the field origin can be.

    Parameters
    ----------
    camera : calibration.Camera
    release_height : float, m
    diameter : float, m
    times : ndarray, optional
        Field times after release to sample, s (default 0..0.2 s).

    Returns
    -------
    pixels : ndarray, shape (N, 2)
        Distorted pixels of sampled positions inside the image.
    diam_px : ndarray, shape (N,)
        Expected apparent disc diameter (px) at those positions.
    t : ndarray, shape (N,)
        Field time of each sample.
    """
    times = np.linspace(0.0, 0.2, 9) if times is None else np.asarray(times, float)
    p0, v = _release_fan(release_height)
    pos = p0[None] + v[None] * times[:, None, None] + 0.5 * np.array([0, 0, -9.81]) * times[:, None, None] ** 2
    pos = pos.reshape(-1, 3)
    t = np.repeat(times, len(p0))
    px = camera.project(pos)
    ok = np.all(np.isfinite(px), axis=1) & camera.in_image(px)
    dist = np.linalg.norm(pos - camera.center, axis=1)
    f = float(camera.K[0, 0])
    # the fisheye compresses off-axis: local scale from the projection of a small offset
    off = camera.project(pos + 0.01 * np.array([0.0, 0.0, 1.0]))
    local = np.linalg.norm(off - px, axis=1) / 0.01 * dist
    local = np.where(np.isfinite(local), local, f)
    diam = diameter * np.maximum(local, 0.3 * f) / np.maximum(dist, 0.1)
    return px[ok], diam[ok], t[ok]


# ------------------------------------------------------------------------------ search pass
def _roi_from(pixels: NDArray, size: tuple[int, int], margin: float) -> tuple[int, int, int, int]:
    w, h = size
    x0 = int(max(0, math.floor(pixels[:, 0].min() - margin)))
    y0 = int(max(0, math.floor(pixels[:, 1].min() - margin)))
    x1 = int(min(w, math.ceil(pixels[:, 0].max() + margin)))
    y1 = int(min(h, math.ceil(pixels[:, 1].max() + margin)))
    return x0, y0, x1, y1


class _Linker:
    """Greedy constant-velocity linking that can be extended with more frames.

    The same tracks as :func:`_link` on all the frames added so far (the search's checkpoints
    link a growing list of candidates). The greedy pass goes through the start frames in order;
    a track that stopped on its misses before the last frame added so far, and every start
    frame before the first track that reached that last frame, cannot change with more frames,
    so :meth:`tracks` links again only from that start frame on.
    """

    def __init__(self, frame_gap_max: int = 2, min_step: float = 0.5, max_step: float = 200.0) -> None:
        self.frame_gap_max, self.min_step, self.max_step = frame_gap_max, min_step, max_step
        self.cands: list[NDArray] = []
        self._used: list[NDArray] = []  # candidates taken by the settled tracks
        self._settled: list[list[tuple[int, int]]] = []
        self._resume = 0  # first start frame not settled

    def add(self, cands: list[NDArray]) -> None:
        """Append the candidates of the next frames."""
        self.cands.extend(cands)
        self._used.extend(np.zeros(len(c), bool) for c in cands)

    def tracks(self) -> list[list[tuple[int, int]]]:
        """Tracks (lists of ``(frame_position, candidate_index)``) through the frames added so far."""
        cands, n = self.cands, len(self.cands)
        used = {k: self._used[k].copy() for k in range(self._resume, n)}
        fresh: list[list[tuple[int, int]]] = []
        open_from = None  # first start frame of a track that reached the last frame
        for k in range(self._resume, n - 1):
            for i in range(len(cands[k])):
                if used[k][i]:
                    continue
                best = None
                for j in range(len(cands[k + 1])):
                    d = np.linalg.norm(cands[k + 1][j, :2] - cands[k][i, :2])
                    ratio = cands[k + 1][j, 2] / max(cands[k][i, 2], 1.0)
                    if self.min_step <= d <= self.max_step and 0.4 < ratio < 2.5 and (best is None or d < best[0]):
                        best = (d, j)
                if best is None:
                    continue
                track = [(k, i), (k + 1, best[1])]
                pos = [cands[k][i, :2], cands[k + 1][best[1], :2]]
                kk = k + 1
                misses = 0
                while kk + 1 < n and misses <= self.frame_gap_max:
                    vel = pos[-1] - pos[-2] if len(pos) >= 2 else np.zeros(2)
                    steps = (kk + 1) - track[-1][0]
                    pred = pos[-1] + vel / max(track[-1][0] - track[-2][0], 1) * steps
                    gate = max(3.0, 0.35 * np.linalg.norm(vel)) * steps
                    c = cands[kk + 1]
                    if len(c):
                        d = np.linalg.norm(c[:, :2] - pred, axis=1)
                        j = int(np.argmin(d))
                        ratio = c[j, 2] / max(cands[track[-1][0]][track[-1][1], 2], 1.0)
                        if d[j] < gate and 0.33 < ratio < 3.0:
                            track.append((kk + 1, j))
                            pos.append(c[j, :2])
                            misses = 0
                            kk += 1
                            continue
                    misses += 1
                    kk += 1
                if misses <= self.frame_gap_max and open_from is None:
                    open_from = k  # more frames could extend this track (or make it one)
                if len(track) >= 4:
                    for (a, b) in track:
                        used[a][b] = True
                    fresh.append(track)
        settle = n - 1 if open_from is None else open_from
        for track in fresh:
            if track[0][0] < settle:
                self._settled.append(track)
                for (a, b) in track:
                    self._used[a][b] = True
        self._resume = max(self._resume, settle)
        return self._settled + [t for t in fresh if t[0][0] >= settle]


def _link(cands: list[NDArray], frame_gap_max: int = 2, min_step: float = 0.5, max_step: float = 200.0
          ) -> list[list[tuple[int, int]]]:
    """Greedy constant-velocity tracks through per-frame candidates.

    cands[k]: (M_k, 3) rows (x, y, area) in working pixels. Returns tracks as lists of
    (frame_position, candidate_index).
    """
    linker = _Linker(frame_gap_max, min_step, max_step)
    linker.add(cands)
    return linker.tracks()


#: Percentiles of the fan's image speeds that bound a flying disc's (slow end, fast end).
FAN_SPEED_PERCENTILES = (5.0, 99.0)
#: Slow end of the fan's image step per frame, in expected disc diameters, below which image
#: speed is not used to choose the track (the back camera: ~0.04; side ~0.2, ground ~0.14).
MIN_SLOW_STEP = 0.1


def _fan_image_motion(camera, release_height: float) -> tuple[NDArray, NDArray]:
    """Image positions and velocities of a disc released near the field origin.

    The same fan of releases as :func:`flight_fan` (12-36 m/s, yaw +-45 deg, pitch -10..30
    deg), each position 0-0.15 s after release moved on by 1 ms along its velocity.

    Returns
    -------
    pixels : ndarray, shape (N, 2), full-resolution pixels
        Sampled positions inside the image.
    velocity : ndarray, shape (N, 2), full-resolution pixels per second
    """
    p0, v = _release_fan(release_height)
    dt = 1e-3
    pixels, velocity = [], []
    for t in np.linspace(0.0, 0.15, 7):
        a = camera.project(p0 + v * t)
        b = camera.project(p0 + v * (t + dt))
        ok = np.all(np.isfinite(a), axis=1) & np.all(np.isfinite(b), axis=1) & camera.in_image(a)
        pixels.append(a[ok])
        velocity.append((b[ok] - a[ok]) / dt)
    return np.concatenate(pixels), np.concatenate(velocity)


def _fan_speed_range(camera, release_height: float) -> tuple[float, float]:
    """Image speeds of a disc released near the field origin, px/s.

    Returns
    -------
    slow, fast : float, full-resolution pixels per second
        The `FAN_SPEED_PERCENTILES` of the speeds of :func:`_fan_image_motion` (NaN if the
        release is not in view).
    """
    _, velocity = _fan_image_motion(camera, release_height)
    speeds = np.linalg.norm(velocity, axis=1)
    if speeds.size < 10:
        return math.nan, math.nan
    slow, fast = np.percentile(speeds, FAN_SPEED_PERCENTILES)
    return float(slow), float(fast)


#: Weight of a track that moves against every plausible flight through its first position
#: (the disc carried back in the backswing, the arm swinging through): cosine of the angle
#: between its image velocity and the closest fan direction, floored here.
MIN_DIRECTION_WEIGHT = 0.05
#: Weight of a track whose first position no plausible flight passes near.
OFF_FAN_WEIGHT = 0.3


def _direction_plausibility(start: NDArray, velocity: NDArray, fan_pixels: NDArray, fan_velocity: NDArray,
                            radius: float) -> float:
    """Weight in (0, 1] of a track starting at ``start`` with image ``velocity``.

    1 when some plausible flight passes within ``radius`` of the start moving the same way
    (cosine >= 0.7); else the best cosine, floored at :data:`MIN_DIRECTION_WEIGHT`;
    :data:`OFF_FAN_WEIGHT` when no plausible flight passes near the start at all. Returns 1
    when the track does not move (other weights judge that).
    """
    near = np.linalg.norm(fan_pixels - start, axis=1) < radius
    speed = float(np.linalg.norm(velocity))
    if speed <= 0:
        return 1.0
    if not near.any():
        return OFF_FAN_WEIGHT
    fan = fan_velocity[near]
    fan_speed = np.linalg.norm(fan, axis=1)
    ok = fan_speed > 0
    if not ok.any():
        return 1.0
    cosine = float(np.max(fan[ok] @ velocity / (fan_speed[ok] * speed)))
    return 1.0 if cosine >= 0.7 else max(cosine, MIN_DIRECTION_WEIGHT)


#: Longest time a flying disc's track counts for in the search's choice, s (it stays in a
#: near camera's view for well under this).
MAX_TRACK_SECONDS = 0.5
#: Weight of a track that ends nearer the projected release point than it starts (by half a
#: disc): the disc carried to the release in the pull, not flying away from it.
APPROACHING_WEIGHT = 0.3
#: Weight of a track that does not shrink like a disc flying away from a camera that looks
#: along the flight (the run-up, the body, a static blob's jitter).
NOT_RECEDING_WEIGHT = 0.3
#: Fraction of the expected shrink rate of the apparent area a receding track must show.
RECESSION_FRACTION = 0.2


def _expected_recession(camera, release_height: float) -> float:
    """Median d(ln apparent area)/dt, 1/s, of the fan's flights over their first 0.1 s.

    Negative when the flights move away from the camera (area ~ 1 / distance^2).
    """
    p0, v = _release_fan(release_height)
    rates = []
    for t in (0.0, 0.05, 0.1):
        ray = p0 + v * t - camera.center
        r = np.linalg.norm(ray, axis=1)
        rates.append(-2.0 * np.einsum("ij,ij->i", ray, v) / r ** 2)
    return float(np.median(np.concatenate(rates)))


def _recession_plausibility(track: list[tuple[int, int]], cands: list[NDArray], pts: NDArray, expected: float,
                            longest: int) -> float:
    """Weight in (0, 1] of a track from how fast its apparent area shrinks.

    The rate is ln(median area of the last quarter / of the first quarter) over the time
    between the quarters' middles, on the track's first ``longest`` detections (robust to the
    area's frame-to-frame noise). 1 when it is at least :data:`RECESSION_FRACTION` of
    ``expected`` (negative: receding) or the track is too short to tell; else
    :data:`NOT_RECEDING_WEIGHT`.
    """
    track = track[:longest]
    if len(track) < 8:
        return 1.0
    t = pts[[a for a, _ in track]]
    area = np.maximum(np.array([cands[a][b, 2] for a, b in track]), 1.0)
    k = len(track) // 4
    dt = float(np.median(t[-k:]) - np.median(t[:k]))
    if dt <= 0:
        return 1.0
    rate = math.log(float(np.median(area[-k:])) / float(np.median(area[:k]))) / dt
    return 1.0 if rate <= RECESSION_FRACTION * expected else NOT_RECEDING_WEIGHT


def _track_velocity(track: list[tuple[int, int]], cands: list[NDArray], pts: NDArray) -> NDArray:
    """Mean image velocity of a linked track (least squares), working px/s, shape (2,)."""
    t = pts[[a for a, _ in track]]
    xy = np.array([cands[a][b, :2] for a, b in track])
    tc = t - t.mean()
    denom = float(np.sum(tc ** 2))
    if denom <= 0:
        return np.zeros(2)
    return (tc[:, None] * (xy - xy.mean(axis=0))).sum(axis=0) / denom


def _track_speed(track: list[tuple[int, int]], cands: list[NDArray], pts: NDArray) -> float:
    """Mean image speed of a linked track (least-squares velocity), working px/s."""
    return float(np.linalg.norm(_track_velocity(track, cands, pts)))


def _speed_plausibility(speed: float, slow: float, fast: float) -> float:
    """Weight in (0, 1] of a track moving at ``speed`` px/s against a flying disc's range.

    A track slower than the slow end of the fan (the body, a shadow, the arm turning round in
    the follow-through) or faster than twice its fast end is down-weighted quadratically with
    the ratio; inside the range the weight is 1.
    """
    if not (math.isfinite(slow) and math.isfinite(fast)) or slow <= 0:
        return 1.0
    if speed < slow:
        return max((speed / slow) ** 2, 1e-6)
    if speed > 2.0 * fast:
        return max((2.0 * fast / speed) ** 2, 1e-6)
    return 1.0


#: Most candidate blobs kept per frame (the largest).
MAX_CANDIDATES = 25
#: Smallest ratio of a blob's area to the ellipse of its second moments (1 for a filled
#: ellipse: a disc seen at any angle; an arm or a body is far from it).
MIN_ELLIPSE_FILL = 0.7


def _frame_candidates(image: NDArray, background: NDArray, area_min: float, area_max: float,
                      scaled: dict | None = None) -> NDArray:
    """Disc-like foreground blobs of one search frame.

    Parameters
    ----------
    image : ndarray, shape (H, W), uint8
        Luma of the search region at working scale.
    background : ndarray, shape (H, W), float32
        Temporal median of the region.
    area_min, area_max : float
        Accepted blob areas, working pixels^2.
    scaled : dict, optional
        Cache of the background scaled to exposure gains (rounded to 0.001) and of its level,
        shared by the frames of one search: most frames share a handful of gains.

    Returns
    -------
    ndarray, shape (M, 3)
        ``(x, y, area)`` per candidate, working pixels (centre of the top-left pixel = 0, 0).

    Notes
    -----
    Blobs are found as the outer contours of the thresholded difference, an order of magnitude
    faster than labelling every pixel of the region; each blob's moments are then those of
    its own pixels (holes filled).
    """
    # exposure gain changes from frame to frame: compare with the background scaled to it
    scaled = {} if scaled is None else scaled
    if "level" not in scaled:  # the background's level, once per search
        scaled["level"] = float(np.median(background[::8, ::8])) + 1e-3
    level = scaled["level"]
    gain = round(float(np.median(image[::8, ::8])) / level, 3)
    if gain not in scaled:
        if len(scaled) > 64:  # exposure drifting through many gains: keep the memory bounded
            scaled.clear()
            scaled["level"] = level
        scaled[gain] = cv2.convertScaleAbs(background, alpha=gain)
    diff = cv2.absdiff(image, scaled[gain])
    noise = 1.48 * float(np.median(diff[::8, ::8])) + 1.0
    _, mask = cv2.threshold(diff, max(10.0, 4.0 * noise), 1, cv2.THRESH_BINARY)
    mask = cv2.morphologyEx(mask, cv2.MORPH_CLOSE, _KERNEL3)
    contours, _ = cv2.findContours(mask, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)
    h, w = mask.shape
    rows = []
    for contour in contours:
        bx, by, bw, bh = cv2.boundingRect(contour)
        if bx <= 0 or by <= 0 or bx + bw >= w or by + bh >= h:
            continue  # cut by the region's edge: its shape and centre are not the blob's
        if bw * bh < area_min or cv2.contourArea(contour) > area_max:
            continue  # too small to hold area_min pixels / the polygon alone is too big
        # the blob's own pixels (a small patch, holes filled): pixel moments, as a labelling
        # would give, which stay right for blobs only a pixel or two thick
        patch = np.zeros((bh, bw), np.uint8)
        cv2.drawContours(patch, [contour], -1, 1, thickness=-1, offset=(-bx, -by))
        m = cv2.moments(patch, binaryImage=True)
        area = m["m00"]
        if not area_min <= area <= area_max:
            continue
        det = (m["mu20"] * m["mu02"] - m["mu11"] ** 2) / area ** 2
        fill = area / (4 * math.pi * math.sqrt(max(det, 1e-9)))
        if fill > MIN_ELLIPSE_FILL:
            rows.append((bx + m["m10"] / area, by + m["m01"] / area, area))
    if not rows:
        return np.zeros((0, 3))
    out = np.asarray(rows, float)
    if len(out) > MAX_CANDIDATES:
        out = out[np.argsort(out[:, 2])[::-1][:MAX_CANDIDATES]]
    return out


_KERNEL3 = np.ones((3, 3), np.uint8)


#: Video time between the search's checkpoints, s: at each the frames decoded since the last one
#: get their (provisional) candidates and the tracks are linked again; a flight leaves a near
#: camera's view in well under a second, so checking 4 times a second stops within a quarter of
#: a second of the earliest moment the flight could be called found.
EARLY_STOP_CHECK_SECONDS = 0.1
#: Fewest pixels of a frame per pixel of the searched region (after the shrink q) for the early
#: stop to be checked by default. The checkpoints search every decoded frame once more (their
#: provisional candidates), about 5 ns per region pixel against about 1.2 ns per frame pixel to
#: decode (full_201/01 side, 2704x1520, region 728x512 at q = 2): they pay where the decode
#: costs several times the search. The 2704x1520 cameras have ratios 11-37; the 960x540 sample
#: preset's 1.4-4.8, where the clips of ~1 s end soon after the flight and the checkpoints made
#: the benchmark's measure pass 55 % slower (2.05 -> 3.16 s per throw).
EARLY_STOP_MIN_PIXEL_RATIO = 8.0
#: Least video before the track's first detection for an early stop, s. Recordings start well
#: before the throw; a track in the clip's first frames has few frames before it in the
#: background, and with the checks forced on the 960x540 clips a side camera stopped on one (the
#: disc in the hand, frames 8-30 of train_508/02, the release at 141): the full search judges it.
EARLY_STOP_MIN_LEAD_SECONDS = 0.25
#: Most times the search runs on the frames decoded so far, at checkpoints whose provisional
#: choice passes: each costs what the search costs on them, so a camera whose provisional and
#: final choices disagree goes on decoding to the end after that many.
EARLY_STOP_MAX_TRIALS = 2
#: Growth of the decoded frames at which the checkpoints take their provisional background
#: again: their candidates only decide when to run the search on the frames decoded so far.
EARLY_STOP_BACKGROUND_GROWTH = 1.5
#: Fewest detections of a track that stops the search early, s of video: the side and ground
#: cameras see a flying disc for 0.15-0.3 s and the back camera longer (benchmark throws); a
#: track this long with every weight at its maximum is no fragment of the flight or of the body.
EARLY_STOP_MIN_TRACK_SECONDS = 0.06
#: Video after the chosen track's last detection with nothing continuing it, s, before the
#: search stops: 24 frames at 240 fps, eight times the linking's gap, so a disc missed for a few
#: frames (a bright background, the hand in front) is not taken to have left the view.
EARLY_STOP_AFTER_END_SECONDS = 0.1


#: Frames of the search's temporal-median background (spread over the decoded frames).
BACKGROUND_FRAMES = 31


def _median_network(n: int, rank: int) -> list[tuple[int, int]]:
    """Compare-exchange pairs that put the ``rank``-th smallest of ``n`` values at ``rank``.

    Batcher's odd-even merge sort of the next power of two (inputs past ``n`` padded with the
    largest value, so the ranks below ``n`` are those of the ``n`` values), keeping only the
    comparators the output at ``rank`` depends on.
    """
    size = 1 << max(n - 1, 1).bit_length()
    pairs = []
    p = 1
    while p < size:
        k = p
        while k >= 1:
            for j in range(k % p, size - k, 2 * k):
                for i in range(min(k, size - j - k)):
                    if (i + j) // (2 * p) == (i + j + k) // (2 * p):
                        pairs.append((i + j, i + j + k))
            k //= 2
        p *= 2
    need, kept = {rank}, []
    for a, b in reversed(pairs):
        if a in need or b in need:
            kept.append((a, b))
            need |= {a, b}
    return kept[::-1]


_MEDIAN_PAIRS = _median_network(BACKGROUND_FRAMES, BACKGROUND_FRAMES // 2)


def _background(stack: NDArray) -> NDArray:
    """Temporal median of :data:`BACKGROUND_FRAMES` frames spread over ``stack`` (float32).

    With that many (odd) frames the median is their middle value, found with a selection
    network of per-pixel min/max (OpenCV) on strips of rows that stay in cache: the same values
    as ``np.median`` 20-50 times faster (the search takes it at every checkpoint).
    """
    sample = stack[np.linspace(0, len(stack) - 1, min(len(stack), BACKGROUND_FRAMES)).astype(int)]
    if len(sample) < BACKGROUND_FRAMES or BACKGROUND_FRAMES % 2 == 0:
        return np.median(sample, axis=0).astype(np.float32)
    out = np.empty(sample.shape[1:], np.float32)
    for r0 in range(0, sample.shape[1], 64):
        v = [np.ascontiguousarray(sample[i, r0:r0 + 64]) for i in range(len(sample))]
        v += [np.full_like(v[0], 255)] * (max(max(_MEDIAN_PAIRS)) + 1 - len(v))
        for a, b in _MEDIAN_PAIRS:
            v[a], v[b] = cv2.min(v[a], v[b]), cv2.max(v[a], v[b])
        out[r0:r0 + 64] = v[BACKGROUND_FRAMES // 2]
    return out


@dataclass
class _Choice:
    """The weights of the search's track choice for one camera (fan geometry computed once)."""

    camera: object
    release_height: float
    d_med: float
    q: int
    origin: tuple[int, int]
    near: float
    release_px: NDArray
    fan_pixels: NDArray
    fan_velocity: NDArray
    slow: float
    fast: float

    @staticmethod
    def longest(frame_dt: float) -> int:
        """Detections in :data:`MAX_TRACK_SECONDS` (at least 8): the most a track's count weighs."""
        return max(8, int(round(MAX_TRACK_SECONDS / frame_dt)))

    def weights(self, track, cands, pts_arr: NDArray, frame_dt: float) -> dict[str, float]:
        """The factors of a track's score (their product); ``count`` in detections, the rest in (0, 1]."""
        q, (x0, y0) = self.q, self.origin
        longest = self.longest(frame_dt)
        slow, fast, receding = self.slow, self.fast, math.nan
        if self.along_flight(frame_dt):
            # a camera looking along the flight (behind the thrower) sees the disc's motion as a
            # change of size, not of place: its image speed cannot tell the disc from a still
            # blob, but the disc's apparent area shrinks fast as it flies away
            slow = fast = math.nan
            receding = _expected_recession(self.camera, self.release_height)
        release_px = self.release_px
        start = cands[track[0][0]][track[0][1], :2] * q + (x0, y0)
        dist = np.linalg.norm(start - release_px) if np.all(np.isfinite(release_px)) else 0.0
        path_len = np.linalg.norm(cands[track[-1][0]][track[-1][1], :2] - cands[track[0][0]][track[0][1], :2])
        velocity = _track_velocity(track, cands, pts_arr) * q
        speed = float(np.linalg.norm(velocity))
        direction = (1.0 if math.isnan(slow) else
                     _direction_plausibility(start, velocity, self.fan_pixels, self.fan_velocity, 2.0 * self.d_med))
        recession = (_recession_plausibility(track, cands, pts_arr, receding, longest) if receding < 0 else 1.0)
        # the flight leaves the release point; the hand brings the disc to it (the pull)
        end = cands[track[-1][0]][track[-1][1], :2] * q + (x0, y0)
        end_dist = np.linalg.norm(end - release_px) if np.all(np.isfinite(release_px)) else 0.0
        leaving = 1.0 if end_dist >= dist - 0.5 * self.d_med else APPROACHING_WEIGHT
        # beyond a flight's time in view, more detections are not more evidence (a long clip
        # holds long tracks of the run-up or of a jittering still blob)
        return {"count": float(min(len(track), longest)), "start": 1.0 if dist < self.near else 0.3,
                "path": 1.0 if path_len > 3 else 0.2, "speed": _speed_plausibility(speed, slow, fast),
                "direction": direction, "recession": recession, "leaving": leaving}

    def along_flight(self, frame_dt: float) -> bool:
        """Whether the camera looks along the flight: the fan's slow image step is too small to judge speed."""
        return not self.slow * frame_dt >= MIN_SLOW_STEP * self.d_med

    def best(self, tracks, cands, pts_arr: NDArray, label=""):
        """The best-scoring track (the first of equals) and its weights."""
        frame_dt = float(np.median(np.diff(pts_arr)))
        weights = [self.weights(t, cands, pts_arr, frame_dt) for t in tracks]
        scores = [math.prod(w.values()) for w in weights]
        k = int(np.argmax(scores))
        if label and log.isEnabledFor(logging.DEBUG):
            for j in np.argsort(scores, kind="stable")[::-1][:5]:
                log.debug("%s: track frame positions %d-%d (%d detections): score %.1f", label, tracks[j][0][0],
                          tracks[j][-1][0], len(tracks[j]), scores[j])
        return tracks[k], weights[k], scores[k]


def _flight_done(track, weights: dict, tracks, n: int, pts_arr: NDArray, choice: _Choice,
                 cands, after_first: tuple[int, float]) -> bool:
    """Whether the search may stop at ``n`` decoded frames with ``track`` as its choice.

    The track must be a convincing flight (every weight but the count at 1: it starts near the
    release point and leaves it, at a flying disc's image speed and direction, receding where
    the camera looks along the flight; at least :data:`EARLY_STOP_MIN_TRACK_SECONDS` of
    detections, starting at least :data:`EARLY_STOP_MIN_LEAD_SECONDS` into the video, and
    where the camera looks along the flight the longest count,
    :data:`MAX_TRACK_SECONDS`: with the checks forced on the 960x540 benchmark and training
    clips, 10 of 57 back cameras stopped on a track before the release, 9 of them where the
    full search chose one after it), must have ended :data:`EARLY_STOP_AFTER_END_SECONDS` before the last decoded
    frame, the decoded video must reach ``after_first`` (frames, s) past its first detection,
    and no track still open at the last frame may look like a flight so far (start near the
    release point, a flying disc's image speed and direction, receding where that is judged):
    it may be the flight after a convincing pre-release track, and outgrow it. A still or
    jittering blob near the release point (the thrower, clutter linked across still blobs) moves
    too slowly or too fast, or does not recede, and does not hold the search up; an open track
    starting elsewhere could only outscore a convincing flight with several times its
    detections (start weight 0.3), when the full search would choose the wrong track.
    """
    frame_dt = float(np.median(np.diff(pts_arr[:n])))
    if any(v != 1.0 for name, v in weights.items() if name != "count"):
        return False
    if weights["count"] < EARLY_STOP_MIN_TRACK_SECONDS / frame_dt - 1e-9:
        return False
    if choice.along_flight(frame_dt) and weights["count"] < choice.longest(frame_dt):
        # neither speed nor direction is judged there, and the run-up carries the disc away from
        # the camera too: only a track with the longest count cannot be outscored by the flight
        return False
    first, last = track[0][0], track[-1][0]
    if pts_arr[first] - pts_arr[0] < EARLY_STOP_MIN_LEAD_SECONDS - 1e-9:
        return False
    if pts_arr[n - 1] - pts_arr[last] < EARLY_STOP_AFTER_END_SECONDS - 1e-9:
        return False
    if n - 1 - first < after_first[0] or pts_arr[n - 1] - pts_arr[first] < after_first[1] - 1e-9:
        return False
    for other in tracks:
        if other is track or other[-1][0] < n - 3:
            continue  # ended (the linking's gap is 2 frames): its score is final, below the choice's
        w = choice.weights(other, cands, pts_arr[:n], frame_dt)
        if all(w[name] == 1.0 for name in ("start", "speed", "direction", "recession")):
            return False  # it may yet outgrow the choice: a flight after a convincing pre-release track
    return True


def search_flight(path, camera, *, release_height: float = 1.5, diameter: float = 0.211,
                  strict: bool = False, tap=None, early_stop: bool | None = None,
                  decode_after_first: float = 0.0) -> SearchResult:
    """Search pass: find the disc's flight in a near camera's video.

    Parameters
    ----------
    path : path-like
        Video file.
    camera : calibration.Camera
    release_height, diameter : float, m
    tap : callable, optional
        ``tap(frame, index, pts)`` sees every decoded frame (:func:`trackkit.video.read_frames`),
        e.g. a :class:`trackkit.video.ReviewFrames` keeping a review copy's pictures.
    early_stop : bool, optional
        Stop decoding once the flight is found and has left the view (Notes): True checks for
        it, False decodes the whole video; by default it is checked where it pays, when the
        frame has at least :data:`EARLY_STOP_MIN_PIXEL_RATIO` times the pixels of the searched
        region.
    decode_after_first : float, s
        With ``early_stop``, video decoded at least this long after the chosen track's first
        detection (e.g. the stretch a review ``tap`` must keep); the measure pass's
        :data:`MEASURE_AFTER` frames are always decoded.

    Returns
    -------
    SearchResult
        ``status`` says why no track was found; ``stopped_early`` the last frame decoded when
        the search stopped early. Video problems raise :class:`trackkit.video.VideoError`
        (naming the file); a problem after the frame the search stopped at goes unseen.

    Notes
    -----
    Every :data:`EARLY_STOP_CHECK_SECONDS` of decoded video the new frames get candidates against
    the median background of the frames decoded so far and the tracks are linked again
    (:class:`_Linker`, only from the first track still open). When the best of them passes
    :func:`_flight_done`, the search is run as it would be on the video cut there (background
    of the decoded frames, every frame's candidates against it, linking, choice); if its choice
    passes too, decoding stops and that is the result, else decoding goes on.
    """
    info = probe(path)
    if (info.width, info.height) != tuple(camera.size):
        raise VideoError(info.path, f"frame size {info.width}x{info.height} does not match the "
                         f"calibration of camera {camera.name!r} ({camera.size[0]}x{camera.size[1]})")
    all_pts = read_timestamps(path, strict=False)
    fan_px, fan_d, _ = flight_fan(camera, release_height, diameter)
    empty = SearchResult(np.zeros(0, np.int64), np.zeros(0), np.zeros((0, 2)), np.zeros(0), "", all_pts)
    if fan_px.shape[0] < 10:
        return dataclasses.replace(empty, status="the release region is not in this camera's view")
    d_med = float(np.median(fan_d))
    roi = _roi_from(fan_px, camera.size, margin=1.5 * float(fan_d.max()))
    q = max(1, int(d_med // 14))
    x0, y0, x1, y1 = roi
    # whole blocks of q x q pixels (an exact integer shrink is the fast one)
    x1, y1 = x0 + (x1 - x0) // q * q, y0 + (y1 - y0) // q * q
    area_max = 2.5 * math.pi / 4 * (float(fan_d.max()) / q) ** 2
    area_min = max(3.0, 0.02 * math.pi / 4 * (float(fan_d.min()) / q) ** 2)
    max_step = 2.5 * float(fan_d.max()) / q + 60.0 / q
    fan_pixels, fan_velocity = _fan_image_motion(camera, release_height)
    slow, fast = _fan_speed_range(camera, release_height)
    choice = _Choice(camera, release_height, d_med, q, (x0, y0), 1.2 * float(np.max(fan_d)) * 4,  # ~1 m
                     camera.project(np.array([[0.0, 0.0, release_height]]))[0], fan_pixels, fan_velocity,
                     slow, fast)

    def search(images, pts_arr, label=""):
        """The search on these frames: (cands, tracks, best, weights, score) or None (no track)."""
        background = _background(images)
        scaled: dict = {}
        cands = [_frame_candidates(img, background, area_min, area_max, scaled) for img in images]
        tracks = _link(cands, max_step=max_step)
        if not tracks:
            return None
        return (cands, tracks) + choice.best(tracks, cands, pts_arr, label)

    # one array for the whole stretch (the file's frame count; a longer file grows it)
    stack = np.empty((max(len(all_pts), 8), (y1 - y0) // q, (x1 - x0) // q), np.uint8)
    frames = []
    pts = []
    if early_stop is None:
        early_stop = info.width * info.height >= EARLY_STOP_MIN_PIXEL_RATIO * stack[0].size
    period = float(np.median(np.diff(all_pts))) if len(all_pts) > 1 else 1 / 240
    step = max(8, int(round(EARLY_STOP_CHECK_SECONDS / period)))
    after_first = (MEASURE_AFTER, float(decode_after_first))
    linker = _Linker(max_step=max_step)
    background, background_n, scaled = None, 0, {}  # the checkpoints' provisional background
    trials = 0  # searches run on the frames decoded so far
    found = None  # the search's result on the frames decoded when it stopped early
    # only the region is converted (luma straight from the decoded planes, shrunk first)
    reader = read_frames(path, raw=True, strict=False, tap=tap)
    with reader:
        for frame in reader:
            n = len(frames)
            if n == len(stack):
                stack = np.concatenate([stack, np.empty_like(stack)])
            stack[n] = frame_array(frame.image, gray=True, roi=(x0, y0, x1, y1), shrink=q)
            frames.append(frame.index)
            pts.append(frame.pts)
            n += 1
            if not early_stop or trials >= EARLY_STOP_MAX_TRIALS or n % step:
                continue  # (after its last trial the search decodes to the end: no more checkpoints)
            # checkpoint: provisional candidates of the new frames against the background so far
            pts_arr = np.asarray(pts, float)
            if n >= EARLY_STOP_BACKGROUND_GROWTH * background_n:
                background, background_n, scaled = _background(stack[:n]), n, {}
            linker.add([_frame_candidates(img, background, area_min, area_max, scaled)
                        for img in stack[len(linker.cands):n]])
            tracks = linker.tracks()
            if not tracks:
                continue
            track, weights, _ = choice.best(tracks, linker.cands, pts_arr)
            if not _flight_done(track, weights, tracks, n, pts_arr, choice, linker.cands, after_first):
                continue
            trials += 1
            # the search as it would run on the video cut here, and stop if its choice is done too
            result = search(stack[:n], pts_arr, label=str(path))
            if result is not None and _flight_done(result[2], result[3], result[1], n, pts_arr,
                                                   choice, result[0], after_first):
                found = result
                break
            log.debug("%s: at frame %d the checkpoint's flight (frame positions %d-%d) is not the search's "
                      "(%s)", path, frames[-1], track[0][0], track[-1][0],
                      "no track" if result is None else f"{result[2][0][0]}-{result[2][-1][0]}, {result[3]}")
    truncated = str(reader.error) if reader.truncated else ""
    if len(frames) < 8:
        return dataclasses.replace(empty, status=f"only {len(frames)} frames decoded", truncated=truncated)
    stack = stack[:len(frames)]
    kept = {}
    if q == 1:
        kept = {"origin": (x0, y0), "frames": np.asarray(frames, np.int64), "pts": np.asarray(pts, float),
                "images": stack}
    stopped = None
    if found is not None:
        stopped = int(frames[-1])
        log.debug("%s: flight found, decoding stopped early at frame %d of %d", path, stopped, len(all_pts))
    else:
        found = search(stack, np.asarray(pts, float), label=str(path))
    if found is None:
        return dataclasses.replace(empty, status="disc not found: no moving disc-sized blob in the release region",
                                   truncated=truncated)
    cands, _, best, _, _ = found
    idx = np.array([a for a, _ in best])
    cen = np.array([cands[a][b, :2] for a, b in best]) * q + (x0, y0) + (q - 1) / 2.0
    area = np.array([cands[a][b, 2] for a, b in best]) * q * q
    return SearchResult(np.asarray(frames)[idx], np.asarray(pts)[idx], cen, area, "ok", all_pts, truncated, kept,
                        stopped)


# ------------------------------------------------------------------------------ measure pass
def _predict(search: SearchResult, pts: NDArray) -> NDArray:
    """Search-track position at times ``pts`` (linear interpolation, linear extrapolation)."""
    t = search.pts
    out = np.column_stack([np.interp(pts, t, search.centre[:, i]) for i in range(2)])
    k = min(4, len(t) - 1)
    if k >= 1:
        v0 = (search.centre[k] - search.centre[0]) / (t[k] - t[0])
        early = pts < t[0]
        out[early] = search.centre[0] + (pts[early] - t[0])[:, None] * v0
        v1 = (search.centre[-1] - search.centre[-1 - k]) / (t[-1] - t[-1 - k])
        late = pts > t[-1]
        out[late] = search.centre[-1] + (pts[late] - t[-1])[:, None] * v1
    return out


#: Frames the measure pass takes before and after the search track's first detection.
MEASURE_BEFORE, MEASURE_AFTER = 12, 44
#: Apparent disc diameter the measure pass works at, px: the working scale is 1/k, the
#: smallest integer k that brings the disc to this size or below (integer factors keep the
#: working pixel grid of every crop aligned with that of the whole region).
MEASURE_DISC_PX = 56.0
#: Background frames of the measure pass (spread over its stretch).
MEASURE_BACKGROUND_FRAMES = 15


def _local_window(centre, half: int, size: tuple[int, int]) -> tuple[int, int, int, int] | None:
    """Working-pixel window ``(u0, v0, u1, v1)`` of half-size ``half`` around ``centre``, clipped."""
    if not np.all(np.isfinite(centre)):
        return None
    w, h = size
    cu, cv = int(round(float(centre[0]))), int(round(float(centre[1])))
    u0, v0, u1, v1 = max(0, cu - half), max(0, cv - half), min(w, cu + half + 1), min(h, cv + half + 1)
    if u1 - u0 < 4 or v1 - v0 < 4:
        return None
    return u0, v0, u1, v1


def _measure_windows(patches: list, windows: list, background: NDArray, noise_ref: float, pred_w: NDArray,
                     d_px: float, scale: float, origin: tuple[int, int]):
    """Area moments of the disc in each frame's window (the measure pass's per-frame part).

    Parameters
    ----------
    patches : list of ndarray or None, length N
        Each frame's window, working pixels, (h, w, 3) or (h, w) uint8; None where not decoded.
    windows : list of tuple or None, length N
        ``(u0, v0, u1, v1)`` working pixels of each patch in the region.
    background : ndarray, shape (H, W[, 3]), float32
        Median background of the region, working pixels.
    noise_ref : float
        The stretch's noise level (grey levels) from the background frames.
    pred_w : ndarray, shape (N, 2)
        Predicted disc centre per frame, working pixels of the region.
    d_px : float
        Apparent disc diameter, full-resolution px.
    scale : float
        Working scale (working px per full-resolution px).
    origin : tuple of int
        ``(x0, y0)`` full-resolution px of the region's corner.

    Returns
    -------
    found, contact : ndarray, shape (N,), bool
    centre : ndarray, shape (N, 2), full-resolution px
    cov : ndarray, shape (N, 2, 2), px^2
    area : ndarray, shape (N,), px^2
    sigma : ndarray, shape (N,), px
    """
    x0, y0 = origin
    n = len(patches)
    found = np.zeros(n, bool)
    contact = np.zeros(n, bool)
    centre = np.full((n, 2), np.nan)
    cov = np.full((n, 2, 2), np.nan)
    area = np.full(n, np.nan)
    sigma = np.full(n, np.nan)
    # first pass (working pixels): each frame's blob weights, centroid, moments and mass
    alphas: list = [None] * n
    centre_w = np.full((n, 2), np.nan)
    cov_w = np.full((n, 2, 2), np.nan)
    area_w = np.full(n, np.nan)
    k3 = _KERNEL3
    for i in range(n):
        if windows[i] is None or patches[i] is None:
            continue
        u0, v0, u1, v1 = windows[i]
        img = patches[i].astype(np.float32)
        bg = background[v0:v1, u0:u1]
        gain = float(np.median(patches[i][::3, ::3])) / (float(np.median(bg[::3, ::3])) + 1e-3)
        diff = np.abs(img - gain * bg)
        if diff.ndim == 3:
            diff = diff.max(axis=2)
        noise = min(1.48 * float(np.median(diff[::2, ::2])), max(gain, 0.1) * noise_ref) + 1.0
        thr = max(10.0, 4.0 * noise)
        mask = (diff > thr).astype(np.uint8)
        mask = cv2.morphologyEx(mask, cv2.MORPH_CLOSE, k3)
        count, labels, stats, cents = cv2.connectedComponentsWithStats(mask, connectivity=8)
        if count <= 1:
            continue
        local = pred_w[i] - (u0, v0)
        gate = max(0.8 * d_px * scale, 6.0)
        dist = np.linalg.norm(cents[1:] - local, axis=1)
        inside = np.zeros(count - 1, bool)
        ix, iy = int(round(local[0])), int(round(local[1]))
        if 0 <= iy < mask.shape[0] and 0 <= ix < mask.shape[1] and labels[iy, ix] > 0:
            inside[labels[iy, ix] - 1] = True
        cand = np.flatnonzero((dist < gate) | inside)
        if cand.size == 0:
            continue
        j = int(cand[np.argmin(dist[cand])]) + 1
        comp = (labels == j).astype(np.uint8)
        # fill holes (the dark line on the bottom plate, highlights)
        contours, _ = cv2.findContours(comp, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
        filled = np.zeros_like(comp)
        cv2.drawContours(filled, contours, -1, 1, thickness=-1)
        interior = cv2.erode(filled, k3)
        band = cv2.dilate(filled, k3) - interior
        core = diff[interior > 0]
        contrast = float(np.median(core)) if core.size >= 4 else float(diff[filled > 0].max())
        alpha = interior.astype(np.float32)
        bmask = band > 0
        alpha[bmask] = np.clip((diff[bmask] - 0.5 * noise) / max(contrast - 0.5 * noise, 1.0), 0.0, 1.0)
        m = cv2.moments(alpha)
        if m["m00"] <= 1.0:
            continue
        cx, cy = m["m10"] / m["m00"] + u0, m["m01"] / m["m00"] + v0
        c = np.array([[m["mu20"], m["mu11"]], [m["mu11"], m["mu02"]]]) / m["m00"]
        sx, sy, bw_, bh_ = stats[j, 0], stats[j, 1], stats[j, 2], stats[j, 3]
        # touching the window's edge: part of the blob may lie outside it
        clipped = sx <= 0 or sy <= 0 or sx + bw_ >= mask.shape[1] or sy + bh_ >= mask.shape[0]
        # other foreground components reaching within 2 px of the disc (the hand, the arm)
        zone = cv2.dilate(filled, k3, iterations=2) > 0
        near_labels = np.unique(labels[zone & (labels != j) & (labels > 0)])
        touching = bool(near_labels.size and
                        stats[near_labels, cv2.CC_STAT_AREA].max() > max(6.0, 0.3 * m["m00"]))
        found[i] = True
        contact[i] = bool(clipped or touching)
        alphas[i] = (alpha, u0, v0, noise, contrast)
        centre_w[i] = cx, cy
        cov_w[i] = c
        area_w[i] = m["m00"]
    # a detection much larger than the clean ones that follow it is the disc merged with the hand
    clean = np.flatnonzero(found & ~contact)
    for i in np.flatnonzero(found):
        later = clean[clean > i][:6]
        if later.size >= 2 and not 0.5 < area_w[i] / float(np.median(area_w[later])) < 1.5:
            contact[i] = True  # merged with the hand (too big) or a fragment (too small)
    # faint foreground joined to the blob (an arm's blur below the disc) pulls the centroid
    # without meeting the contact test: each blob is trimmed to the ellipse of its clean
    # neighbours' shape, and where the trimming takes off much more than off its neighbours
    # (at every size clean blobs lose a few per cent: pixel edges, noise), the blob was
    # contaminated: it takes the trimmed centroid, and its sigma grows by the shift
    clean = np.flatnonzero(found & ~contact)
    trims: dict = {}
    neighbours: dict = {}
    removed = np.full(n, np.nan)
    for i in np.flatnonzero(found) if TRIM_MARGIN > 0 else []:
        others = clean[clean != i]
        if others.size < 2 or area_w[i] < TRIM_MIN_AREA:
            continue
        alpha, u0, v0 = alphas[i][:3]
        neighbours[i] = others[np.argsort(np.abs(others - i), kind="stable")[:TRIM_NEIGHBOURS]]
        trimmed = _trim_to_ellipse(alpha, centre_w[i] - (u0, v0), np.median(cov_w[neighbours[i]], axis=0),
                                   TRIM_MARGIN)
        if trimmed is not None:
            trims[i] = trimmed
            removed[i] = 1.0 - trimmed[0] / area_w[i]
    # against the neighbours' share: the clean share drifts along a track as the disc's
    # apparent size changes (pixel edges weigh more on a small disc)
    excess = np.full(n, np.nan)
    for i, near in neighbours.items():
        ok = near[np.isfinite(removed[near])]
        if ok.size >= 2 and np.isfinite(removed[i]):
            excess[i] = removed[i] - float(np.median(removed[ok]))
    ref = excess[clean][np.isfinite(excess[clean])]
    contaminated = np.zeros(n, bool)
    if ref.size >= 4:
        spread = max(1.4826 * float(np.median(np.abs(ref - np.median(ref)))), TRIM_SPREAD_MIN)
        # (a blob touching the hand is no measurement at all: flagged, not trimmed)
        contaminated = np.isfinite(excess) & (excess > TRIM_OUTLIER * spread) & ~contact
    for i in np.flatnonzero(found):
        alpha, u0, v0, noise, contrast = alphas[i]
        m00, cw, c = area_w[i], centre_w[i], cov_w[i]
        shift = 0.0
        if contaminated[i]:
            # the centroid only: the trimmed moments are those of an ellipse cut at the
            # neighbours' size, smaller than the silhouette's (the attitude fit reads them)
            local = trims[i][1]
            moved = float(np.hypot(*(local + (u0, v0) - cw)))
            # a pull below the motion fit's centroid floor (0.3 working px) is left alone: the
            # fit tolerates it, and moving large blobs by a few hundredths flipped two sample
            # throws' attitude fits to another solution
            if moved >= TRIM_MIN_SHIFT:
                shift, cw = moved, local + (u0, v0)
        # back to full-resolution pixels: working pixel centre u_w = (u - x0 + 0.5) * s - 0.5
        centre[i] = (cw + 0.5) / scale - 0.5 + (x0, y0)
        cov[i] = c / scale ** 2
        area[i] = m00 / scale ** 2
        # centroid noise: boundary noise over the perimeter, plus compression (~0.1 px)
        perim = max(2 * math.pi * math.sqrt(m00 / math.pi), 4.0)
        sigma[i] = (math.sqrt(perim) * noise / max(contrast, 1.0) / math.sqrt(m00) * 1.5 + 0.05) / scale
        # what the trimming took off moved the centroid by ``shift``: what it left may still
        # pull it by as much
        sigma[i] = math.hypot(sigma[i], TRIM_SIGMA * shift / scale)
    return found, contact, centre, cov, area, sigma


#: Radius of the trimming ellipse (:func:`_trim_to_ellipse`) in units of the boundary of a
#: filled ellipse with the neighbours' second moments; 0 disables the trimming.
TRIM_MARGIN = 1.1
#: Smallest blob trimmed, working px^2: on fewer pixels (the sample preset's side camera, 10-15
#: px) the neighbours' shape is no template and the trimming moved centroids away from the truth.
TRIM_MIN_AREA = 40.0
#: Smallest centroid shift (working px) the trimming applies: the motion fit's floor on a
#: detection's sigma (``release``: 0.3 / scale full-resolution px).
TRIM_MIN_SHIFT = 0.3
#: Clean detections nearest in frame order whose median second moments give the trimming shape.
TRIM_NEIGHBOURS = 6
#: A blob is contaminated where the trimming takes off more of its weight than off its clean
#: neighbours' (their median share) by this many robust standard deviations of that excess over
#: the track's clean blobs (median absolute deviation x 1.48, at least :data:`TRIM_SPREAD_MIN`).
TRIM_OUTLIER = 4.0
TRIM_SPREAD_MIN = 0.01
#: Share of the trimming's centroid shift added (in quadrature) to the detection's sigma.
TRIM_SIGMA = 1.0


def _trim_to_ellipse(alpha: NDArray, start: NDArray, shape: NDArray, margin: float, iterations: int = 10):
    """Weight and centroid of the part of a blob inside an ellipse of a given shape, centred on it.

    Mean shift with a flat elliptical window: the window is centred on the weighted centroid of
    the pixels inside it until it stops moving, so that pixels joined to the blob outside the
    window (faint foreground beside the disc) no longer pull the centroid.

    Parameters
    ----------
    alpha : ndarray, shape (h, w), float
        Pixel weights of the blob (0 outside it).
    start : ndarray, shape (2,)
        Starting centre, pixels of ``alpha`` (x, y).
    shape : ndarray, shape (2, 2)
        Second moments (px^2) of the expected silhouette: a filled ellipse with these moments
        has its boundary at Mahalanobis distance 2.
    margin : float
        Window boundary at Mahalanobis distance ``2 * margin``.

    Returns
    -------
    (m00, centre (2,)) of the pixels inside the final window, or None when the shape is
    singular or the window holds too little of the blob.
    """
    det = float(np.linalg.det(shape))
    if not (np.all(np.isfinite(shape)) and det > 1e-9):
        return None
    inv = np.linalg.inv(shape)
    ys, xs = np.nonzero(alpha > 0)
    w = alpha[ys, xs].astype(float)
    xs, ys = xs.astype(float), ys.astype(float)
    c = np.asarray(start, float)
    r2 = (2.0 * margin) ** 2
    moved = math.inf
    # one window more than moves: the centroid returned is that of the window the last move
    # placed
    for step in range(iterations + 1):
        dx, dy = xs - c[0], ys - c[1]
        keep = inv[0, 0] * dx * dx + 2 * inv[0, 1] * dx * dy + inv[1, 1] * dy * dy <= r2
        m00 = float(w[keep].sum())
        if m00 <= 1.0:
            return None
        new = np.array([np.dot(w[keep], xs[keep]), np.dot(w[keep], ys[keep])]) / m00
        if moved < 1e-3 or step == iterations:
            return m00, new
        moved = float(np.hypot(*(new - c)))
        c = new


def measure_disc(path, camera, search: SearchResult, *, before: int = MEASURE_BEFORE, after: int = MEASURE_AFTER,
                 diameter: float = 0.211) -> DiscObservations:
    """Measure pass: colour moments of the disc in the frames around its release.

    Parameters
    ----------
    path : path-like
    camera : calibration.Camera
    search : SearchResult
        From :func:`search_flight` (status ``"ok"``).
    before, after : int
        Frames decoded before the first search detection and after it.

    Returns
    -------
    DiscObservations

    Notes
    -----
    The region the disc crosses in those frames is converted whole only in the
    :data:`MEASURE_BACKGROUND_FRAMES` frames that make the background; in every frame only a
    window around the disc's predicted position is converted and measured. Where the search
    already holds the region (luma at full resolution), nothing is decoded again.
    """
    all_pts = search.all_pts
    first = int(np.searchsorted(all_pts, search.pts[0] - 1e-6))
    lo = max(0, first - before)
    hi = min(len(all_pts) - 1, first + after)
    period = float(np.median(np.diff(all_pts))) if len(all_pts) > 1 else 1 / 240
    want_pts = all_pts[lo:hi + 1]
    pred = _predict(search, want_pts)
    ref_area = float(np.median(search.area[len(search.area) // 3:]))
    d_px = 2 * math.sqrt(max(ref_area, 4.0) / math.pi)
    k = max(1, math.ceil(d_px / MEASURE_DISC_PX - 1e-9))
    scale = 1.0 / k
    w, h = camera.size
    ok = np.all(np.isfinite(pred), axis=1)
    margin = 1.6 * max(d_px, 12.0) + 8
    x0 = int(max(0, np.floor(pred[ok, 0].min() - margin)))
    y0 = int(max(0, np.floor(pred[ok, 1].min() - margin)))
    x1 = int(min(w, np.ceil(pred[ok, 0].max() + margin)))
    y1 = int(min(h, np.ceil(pred[ok, 1].max() + margin)))
    kept = search.stack
    reuse = bool(kept) and k == 1
    if reuse:
        kx0, ky0 = kept["origin"]
        kh, kw = kept["images"].shape[1:3]
        x0, y0, x1, y1 = max(x0, kx0), max(y0, ky0), min(x1, kx0 + kw), min(y1, ky0 + kh)
    # whole working pixels only: the region's size a multiple of k
    x1, y1 = x0 + (x1 - x0) // k * k, y0 + (y1 - y0) // k * k
    sw, sh = (x1 - x0) // k, (y1 - y0) // k
    # per-frame window: the search's prediction can be off by about a disc before the first
    # detection (extrapolated), hence a disc more than the region's margin
    half = int(math.ceil((margin + d_px) * scale))

    def to_working(points):
        return (np.asarray(points, float) - (x0, y0) + 0.5) * scale - 0.5

    frames, pts, patches, windows, centres_w = [], [], [], [], []
    samples: list[NDArray] = []
    if reuse:
        # the search decoded this region of every frame already (luma): no second decode
        sel = np.flatnonzero((kept["pts"] >= want_pts[0] - 1e-9) & (kept["pts"] < want_pts[-1] + 0.5 * period))
        region = kept["images"][sel, y0 - ky0:y1 - ky0, x0 - kx0:x1 - kx0]
        frames = [int(f) for f in kept["frames"][sel]]
        pts = [float(t) for t in kept["pts"][sel]]
        take = np.linspace(0, len(sel) - 1, min(len(sel), MEASURE_BACKGROUND_FRAMES)).astype(int) if len(sel) else []
        samples = [region[i] for i in take]
        centres_w = list(to_working(_predict(search, np.asarray(pts))))
        for i, centre_w in enumerate(centres_w):
            win = _local_window(centre_w, half, (sw, sh))
            windows.append(win)
            patches.append(None if win is None else region[i, win[1]:win[3], win[0]:win[2]])
    else:
        take = set(np.linspace(0, len(want_pts) - 1, min(len(want_pts), MEASURE_BACKGROUND_FRAMES)).astype(int).tolist())
        reader = read_frames(path, start=float(want_pts[0]), stop=float(want_pts[-1]) + 0.5 * period,
                             raw=True, strict=False)
        with reader:
            for frame in reader:
                position = len(frames)
                centre_w = to_working(_predict(search, np.array([frame.pts]))[0])
                win = _local_window(centre_w, half, (sw, sh))
                if position in take:
                    # a background frame: the whole region, colour converted only there
                    whole = frame_array(frame.image, roi=(x0, y0, x1, y1))
                    if k > 1:
                        whole = cv2.resize(whole, (sw, sh), interpolation=cv2.INTER_AREA)
                    samples.append(whole)
                    patch = None if win is None else whole[win[1]:win[3], win[0]:win[2]]
                elif win is not None:
                    u0, v0, u1, v1 = win
                    patch = frame_array(frame.image, roi=(x0 + u0 * k, y0 + v0 * k, x0 + u1 * k, y0 + v1 * k))
                    if k > 1:
                        patch = cv2.resize(patch, (u1 - u0, v1 - v0), interpolation=cv2.INTER_AREA)
                else:
                    patch = None
                frames.append(frame.index)
                pts.append(frame.pts)
                windows.append(win)
                centres_w.append(centre_w)
                patches.append(patch)
    n = len(frames)
    nan2 = np.full((n, 2), np.nan)
    if n < 4 or len(samples) < 3:
        return DiscObservations(np.asarray(frames, np.int64), np.asarray(pts), np.zeros(n, bool), nan2,
                                np.full((n, 2, 2), np.nan), np.full(n, np.nan), np.zeros(n, bool),
                                np.full(n, np.nan), scale, {}, status="too few frames around the release")
    pts = np.asarray(pts)
    samples = np.stack(samples)
    background = np.median(samples, axis=0).astype(np.float32)
    background_u8 = background.astype(np.uint8)
    # the stretch's noise level, from the background frames' whole region (mostly scene): a
    # window around the disc can be mostly hand and arm, which would inflate its own estimate
    residual = np.abs(samples[:, ::2, ::2].astype(np.float32) - background[::2, ::2])
    if residual.ndim == 4:
        residual = residual.max(axis=3)
    noise_ref = 1.48 * float(np.median(residual))
    pred_w = np.asarray(centres_w, float).reshape(-1, 2)
    # the working stack for the spin estimator and overlays: each frame's window on the background
    stack = np.repeat(background_u8[None], n, axis=0)
    for i in range(n):
        if windows[i] is not None and patches[i] is not None:
            u0, v0, u1, v1 = windows[i]
            stack[i, v0:v1, u0:u1] = patches[i]
    found, contact, centre, cov, area, sigma = _measure_windows(patches, windows, background, noise_ref, pred_w,
                                                                d_px, scale, (x0, y0))
    crops = {"origin": (x0, y0), "scale": scale, "images": stack, "background": background.astype(np.uint8)}
    status = "ok" if found.sum() >= 4 else "disc not found in the measurement frames"
    return DiscObservations(np.asarray(frames, np.int64), pts, found, centre, cov, area, contact, sigma,
                            scale, crops, status)

"""trackkit.estimators.tracking: the search pass's early stop, its resumable linking and its median;
the measure pass's trimming of faint foreground joined to the disc.

The early-stop tests run on re-encodings of the committed sample session's throw 02 side video
(960x540, 240 fps; the disc flies through frames ~134-193 of 250): with a still tail of 1.5 s
(its last frame repeated), and cut 5 frames after the flight's last search detection.
"""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest

import trackkit.estimators.tracking as tracking
from calibration.files import load_cameras
from trackkit.estimators.tracking import (EARLY_STOP_AFTER_END_SECONDS, MEASURE_AFTER, _background, _link,
                                          _Linker, _measure_windows, _trim_to_ellipse, search_flight)
from trackkit.video import VideoWriter, read_frames

SESSION = Path(__file__).resolve().parents[1] / "sample_videos" / "session01"
SIDE = SESSION / "throws" / "02" / "side.mp4"
FPS = 240
TAIL = 360  # frames of still scene appended (1.5 s)


@pytest.fixture(scope="module")
def clips(tmp_path_factory):
    if not SIDE.is_file():
        pytest.skip("sample session not present")
    root = tmp_path_factory.mktemp("tracking")
    camera = load_cameras(SESSION / "truth" / "cameras.toml")["side"]
    images = [f.image for f in read_frames(SIDE)]
    tail = root / "tail.mp4"
    with VideoWriter(tail, FPS, crf=10) as writer:
        for image in images + [images[-1]] * TAIL:
            writer.write(image)
    # the whole search on the original video: where the flight is (on the clip with the tail the
    # whole search's median background is mostly the still last frame, and it chooses a track
    # of the run-up at frame 36)
    whole = search_flight(SIDE, camera, early_stop=False)
    assert whole.status == "ok" and whole.stopped_early is None
    cut = root / "cut.mp4"
    with VideoWriter(cut, FPS, crf=10) as writer:
        for image in images[:int(whole.frames[-1]) + 6]:
            writer.write(image)
    return {"camera": camera, "tail": tail, "cut": cut, "whole": whole, "frames": len(images) + TAIL}


class _Count:
    """A tap counting the frames it sees."""

    def __init__(self):
        self.indices = []

    def __call__(self, frame, index, pts):
        self.indices.append(index)


def test_the_search_stops_once_the_flight_has_left_the_view_and_says_where(clips):
    whole, camera = clips["whole"], clips["camera"]
    tap = _Count()
    early = search_flight(clips["tail"], camera, tap=tap, early_stop=True)
    assert early.status == "ok"
    stop = early.stopped_early
    assert stop is not None
    # after the flight's last detection by the rule's margin and the measure pass's frames after
    # its first, and by less than a second (the checkpoints come every 0.1 s)
    assert stop - early.frames[-1] >= EARLY_STOP_AFTER_END_SECONDS * FPS
    assert stop - early.frames[0] >= MEASURE_AFTER
    assert stop < early.frames[-1] + FPS
    assert stop < clips["frames"] - TAIL // 2, (stop, clips["frames"])
    # only the frames up to the stop were decoded (the tap saw them, the stack holds them)
    assert tap.indices == list(range(stop + 1))
    assert early.stack["frames"][-1] == stop and len(early.stack["images"]) == stop + 1
    assert len(early.all_pts) == clips["frames"]  # the measure pass still knows every frame's time
    # the same flight as the search of the original video
    # (the re-encoded clip and a background of other frames move the centres by up to ~1 px and
    # find a few more detections; another blob would be a disc, ~14 px, or more away)
    assert early.frames[0] == whole.frames[0]
    common, i, j = np.intersect1d(whole.frames, early.frames, return_indices=True)
    assert len(common) >= 0.9 * len(whole.frames) and early.frames[-1] >= whole.frames[-1]
    offset = np.linalg.norm(whole.centre[i] - early.centre[j], axis=1)
    assert np.median(offset) < 0.5 and offset.max() < 1.5, offset


def test_the_search_decodes_everything_without_the_early_stop(clips):
    tap = _Count()
    full = search_flight(clips["tail"], clips["camera"], early_stop=False, tap=tap)
    assert full.stopped_early is None
    assert tap.indices == list(range(clips["frames"]))
    assert len(full.stack["images"]) == clips["frames"]


def test_by_default_the_early_stop_is_checked_only_where_decoding_dominates(clips):
    # 960x540 frames, a 581x416 region searched at full resolution: the checkpoints would cost
    # about what they save, so the default decodes everything (and chooses as it always did)
    tap = _Count()
    default = search_flight(SIDE, clips["camera"], tap=tap)
    assert default.stopped_early is None and len(tap.indices) == len(default.all_pts)
    np.testing.assert_array_equal(default.frames, clips["whole"].frames)
    np.testing.assert_array_equal(default.centre, clips["whole"].centre)


def test_the_search_waits_for_the_stretch_asked_after_the_first_detection(clips):
    early = search_flight(clips["tail"], clips["camera"], decode_after_first=0.5, early_stop=True)
    assert early.stopped_early is not None
    assert early.frames[0] == clips["whole"].frames[0]
    assert early.stopped_early - early.frames[0] >= 0.5 * FPS - 1


def test_a_flight_at_the_end_of_the_clip_is_found_and_the_clip_decoded_to_its_end(clips):
    camera = clips["camera"]
    end = search_flight(clips["cut"], camera, early_stop=True)
    full = search_flight(clips["cut"], camera, early_stop=False)
    # too little video after the flight to call it gone: decoded to the end, the same result
    assert end.status == "ok" and end.stopped_early is None
    np.testing.assert_array_equal(end.frames, full.frames)
    # the flight (the cut clip's own background, of its 199 frames, first finds it a frame later)
    whole = clips["whole"]
    assert abs(int(end.frames[0]) - int(whole.frames[0])) <= 1
    assert len(np.intersect1d(end.frames, whole.frames)) >= 0.8 * len(whole.frames)
    np.testing.assert_array_equal(end.centre, full.centre)


def _moving_blobs(rng, n_frames: int) -> list[np.ndarray]:
    """Candidates of a few blobs moving at constant velocity (some frames missed) and clutter."""
    blobs = [(rng.uniform(0, 200, 2), rng.uniform(-6, 6, 2), int(rng.integers(0, n_frames - 10)),
              int(rng.integers(8, 60)), rng.uniform(20, 80)) for _ in range(12)]
    cands = []
    for k in range(n_frames):
        rows = [(p + v * (k - t0), a) for p, v, t0, life, a in blobs if t0 <= k < t0 + life and rng.random() > 0.1]
        rows += [(rng.uniform(0, 200, 2), rng.uniform(5, 50)) for _ in range(int(rng.integers(0, 4)))]
        cands.append(np.array([[x, y, a] for (x, y), a in rows]).reshape(-1, 3))
    return cands


@pytest.mark.parametrize("seed", range(6))
def test_the_resumable_linking_gives_the_tracks_of_linking_everything_at_once(seed):
    rng = np.random.default_rng(seed)
    cands = _moving_blobs(rng, 150)
    expected = _link(cands, max_step=40.0)
    assert len(expected) >= 5  # blobs were linked (the comparison means something)
    linker = _Linker(max_step=40.0)
    cuts = np.sort(rng.choice(np.arange(1, 150), 9, replace=False))
    for a, b in zip(np.r_[0, cuts], np.r_[cuts, 150]):
        linker.add(cands[a:b])
        # at every checkpoint: what linking the frames so far at once gives
        assert linker.tracks() == _link(cands[:b], max_step=40.0)
    assert linker.tracks() == expected


@pytest.mark.parametrize("count", [31, 45, 200, 12])
def test_the_background_is_the_median_of_the_sampled_frames(count):
    rng = np.random.default_rng(count)
    stack = rng.integers(0, 256, (count, 70, 90), dtype=np.uint8)
    stack[:, :10] = 7  # ties
    sample = stack[np.linspace(0, count - 1, min(count, 31)).astype(int)]
    np.testing.assert_array_equal(_background(stack), np.median(sample, axis=0).astype(np.float32))


def test_a_camera_pass_says_how_much_of_its_video_it_decoded(clips, monkeypatch):
    import functools

    import trackkit.release as release

    camera, tail = clips["camera"], clips["tail"]
    obs, status, decoded = release._camera_pass("side", SIDE, camera, 1.5, 0.211)
    assert status == "ok" and decoded == ""  # 960x540: the default does not check the early stop
    monkeypatch.setattr(release, "search_flight", functools.partial(search_flight, early_stop=True))
    obs, status, decoded = release._camera_pass("side", tail, camera, 1.5, 0.211)
    stopped = search_flight(tail, camera, early_stop=True).stopped_early
    assert stopped is not None and stopped < clips["frames"] - 1
    assert status == "ok" and obs is not None
    assert decoded.startswith(f"frames 0-{stopped} of {clips['frames']} ") and "found and gone" in decoded


def _measure_inputs(n: int = 12, faint: tuple[int, ...] = (0, 1), seed: int = 3):
    """Inputs of ``_measure_windows`` for a thin bright ellipse (a disc seen nearly edge-on,
    20 x 4 px semi-axes) crossing a flat background, with faint pixels joined to its lower-left
    edge in the frames ``faint`` (an arm's blur: above the mask's threshold, far below the
    disc's contrast). Returns the inputs and the true centres, px."""
    rng = np.random.default_rng(seed)
    h, w, ss = 80, 240, 16
    background = np.full((h, w, 3), 100.0, np.float32)
    patches, centres = [], []
    for i in range(n):
        cx, cy = 40.3 + 7.1 * i, 40.6 + 0.4 * i
        disc = np.zeros((h, w), np.uint8)
        # sub-pixel centre (``shift`` bits); pixel centres at integers
        cv2.ellipse(disc, (round(cx * ss), round(cy * ss)), (20 * ss, 4 * ss), 8, 0, 360, 255, -1,
                    lineType=cv2.LINE_AA, shift=4)
        cover = disc.astype(np.float32) / 255
        image = 100 + 80 * cover
        if i in faint:
            rows, cols = slice(int(cy) + 3, int(cy) + 10), slice(int(cx) - 16, int(cx) - 4)
            image[rows, cols] += 16 * (cover[rows, cols] < 0.5)
        image = image[..., None] + rng.normal(0, 1.5, (h, w, 3))
        patches.append(np.clip(image, 0, 255).astype(np.uint8))
        centres.append((cx, cy))
    centres = np.array(centres)
    return (patches, [(0, 0, w, h)] * n, background, 1.5, centres, 41.0, 1.0, (0, 0)), centres


def test_faint_pixels_joined_to_the_disc_are_trimmed_off_its_centroid(monkeypatch):
    args, truth = _measure_inputs()
    found, contact, centre, cov, area, sigma = _measure_windows(*args)
    assert found.all() and not contact.any()  # joined to the blob: neither touching nor merged
    err = np.hypot(*(centre - truth).T)
    # untrimmed (below) the faint patch pulls the centroid by 2.0-2.2 px; what the trimming
    # leaves is a few tenths, and the detection's sigma says it may be off by as much as it moved
    assert err[:2].max() < 0.5
    assert np.all(sigma[:2] > 1.0) and np.all(sigma[:2] > err[:2])
    monkeypatch.setattr(tracking, "TRIM_MARGIN", 0.0)
    _, _, old_centre, old_cov, old_area, old_sigma = _measure_windows(*args)
    old_err = np.hypot(*(old_centre - truth).T)
    assert old_err[:2].min() > 1.5 and np.all(old_sigma[:2] < 0.2)
    # the clean frames are left exactly as they were (error of the antialiased drawing only)
    np.testing.assert_array_equal(centre[2:], old_centre[2:])
    np.testing.assert_array_equal(sigma[2:], old_sigma[2:])
    assert err[2:].max() < 0.15
    # the moments and the area stay the silhouette's (the attitude fit reads them)
    np.testing.assert_array_equal(cov, old_cov)
    np.testing.assert_array_equal(area, old_area)


def test_a_clean_track_is_not_trimmed(monkeypatch):
    args, truth = _measure_inputs(faint=())
    found, _, centre, _, _, sigma = _measure_windows(*args)
    monkeypatch.setattr(tracking, "TRIM_MARGIN", 0.0)
    _, _, old_centre, _, _, old_sigma = _measure_windows(*args)
    np.testing.assert_array_equal(centre, old_centre)
    np.testing.assert_array_equal(sigma, old_sigma)


def test_trimming_a_clean_ellipse_keeps_it_whole():
    yy, xx = np.mgrid[0:60, 0:90].astype(float)
    shape = np.array([[60.0, 8.0], [8.0, 6.0]])  # px^2: the moments of a filled ellipse
    inv = np.linalg.inv(shape)
    d = np.stack([xx - 44.3, yy - 29.6], -1)
    alpha = (np.einsum("...i,ij,...j->...", d, inv, d) <= 4.0).astype(np.float32)
    m00, centre = _trim_to_ellipse(alpha, np.array([42.0, 31.0]), shape, 1.1)
    # the window (10 % beyond the boundary) holds every pixel: the blob's own weight and centroid
    m = cv2.moments(alpha)
    assert m00 == pytest.approx(m["m00"])
    np.testing.assert_allclose(centre, (m["m10"] / m["m00"], m["m01"] / m["m00"]), atol=1e-9)
    assert _trim_to_ellipse(alpha, np.array([42.0, 31.0]), np.zeros((2, 2)), 1.1) is None

"""trackkit.video against synthetic clips whose frame numbers and timestamps are known.

Every test clip carries its frame number as a 10-bit barcode along the top edge, so a test can
check that the frame handed back under `index` really is that frame of the stream, and a moving
square so the encoder has motion to code.
"""

from __future__ import annotations

import logging
from fractions import Fraction

import av
import cv2
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from trackkit.video import (
    Frame,
    ReviewFrames,
    VideoError,
    VideoTimestampError,
    VideoTruncatedError,
    VideoWriter,
    find_gaps,
    probe,
    read_frames,
    read_timestamps,
    transcode_review_copy,
)

W, H = 320, 180
FPS = 240
BITS = 10
BLOCK = 16


def synthetic_image(number: int, width: int = W, height: int = H) -> np.ndarray:
    """BGR frame with `number` as a barcode (blocks of 16 px on the top row) and a square."""
    image = np.full((height, width, 3), 40, np.uint8)
    for bit in range(BITS):
        if (number >> bit) & 1:
            image[:BLOCK, bit * BLOCK:(bit + 1) * BLOCK] = 230
    x = 20 + (3 * number) % (width - 60)
    image[80:110, x:x + 30] = (0, 180, 255)
    return image


def barcode(image: np.ndarray) -> int:
    """Frame number read back from a decoded (BGR or gray) image."""
    luma = image if image.ndim == 2 else image.mean(axis=2)
    bits = [luma[4:BLOCK - 4, b * BLOCK + 4:(b + 1) * BLOCK - 4].mean() > 135 for b in range(BITS)]
    return sum(1 << b for b, on in enumerate(bits) if on)


def write_clip(path, count, *, fps=FPS, pts=None, **kwargs):
    with VideoWriter(path, fps, **kwargs) as writer:
        for i in range(count):
            writer.write(synthetic_image(i), pts=None if pts is None else pts[i])
    return path


@pytest.fixture(scope="module")
def clips(tmp_path_factory):
    folder = tmp_path_factory.mktemp("clips")
    cfr = write_clip(folder / "cfr.mp4", 480, gop=24)  # 2 s at 240 fps, keyframe every 0.1 s
    # Variable rate with one dropped frame: ticks of 1/90000 s (375 ticks = 1/240 s).
    ticks = [0, 375, 750, 1500, 1875, 2000, 2500, 2875, 3250, 3625]
    ticks += [3625 + 375 * k for k in range(1, 31)]
    del ticks[20]  # a dropped frame in the regular stretch
    vfr_pts = [Fraction(t, 90000) for t in ticks]
    vfr = write_clip(folder / "vfr.mp4", len(vfr_pts), pts=vfr_pts, gop=8)
    return {"cfr": cfr, "vfr": vfr, "vfr_ticks": ticks}


# ----------------------------------------------------------------------------- probe/errors
def test_probe_reports_stream(clips):
    info = probe(clips["cfr"], keyframes=True)
    assert (info.width, info.height, info.codec, info.pix_fmt) == (W, H, "h264", "yuv420p")
    assert info.fps == FPS and info.frame_count == 480
    assert info.duration == pytest.approx(2.0)
    assert info.start_time == 0.0 and not info.truncated
    assert info.frame_period == pytest.approx(1 / FPS)
    # A keyframe at least every gop (x264 may add scene-cut keyframes, restarting the count).
    keys = np.array(info.keyframe_times) * FPS
    np.testing.assert_allclose(keys, np.round(keys), atol=1e-9)
    assert keys[0] == 0 and np.diff(keys).max() <= 24 and 480 - keys[-1] <= 24
    assert probe(clips["cfr"]).keyframe_times is None


def test_missing_empty_text_and_folder_errors_name_the_file(tmp_path):
    missing = tmp_path / "ghost_cam.mp4"
    empty = tmp_path / "empty_cam.mp4"
    empty.write_bytes(b"")
    text = tmp_path / "notes_cam.mp4"
    text.write_text("this is not a video\n" * 50)
    toml = tmp_path / "session.toml"
    toml.write_text('[camera]\nrole = "side"\n')
    for path, words in [(missing, "no such file"), (empty, "empty file"),
                        (text, "not a readable video"), (tmp_path, "folder")]:
        with pytest.raises(VideoError, match=words) as caught:
            probe(path)
        assert str(path) in str(caught.value)
        assert isinstance(caught.value, ValueError)
    # FFmpeg opens some text as a subtitle "container": still not a video.
    with pytest.raises(VideoError, match="no video stream") as caught:
        read_frames(toml)
    assert "session.toml" in str(caught.value)
    with pytest.raises(VideoError, match="ghost_cam.mp4"):
        read_timestamps(missing)


def test_argument_validation(clips):
    with pytest.raises(ValueError, match="roi"):
        read_frames(clips["cfr"], roi=(0, 0, W + 1, 10))
    with pytest.raises(TypeError, match="roi"):
        read_frames(clips["cfr"], roi=(0, 0, 10.5, 10))
    with pytest.raises(ValueError, match="stop"):
        read_frames(clips["cfr"], start=1.0, stop=0.5)
    with pytest.raises(ValueError, match="start"):
        read_frames(clips["cfr"], start=-1.0)
    with pytest.raises(ValueError, match="every"):
        read_frames(clips["cfr"], every=0)
    with pytest.raises(ValueError, match="on_backwards"):
        read_frames(clips["cfr"], on_backwards="ignore")


# ---------------------------------------------------------------------------- timestamps
def test_cfr_full_read_indices_pts_and_content(clips):
    frames = list(read_frames(clips["cfr"]))
    assert [f.index for f in frames] == list(range(480))
    ticks = np.array([f.pts for f in frames]) * FPS
    np.testing.assert_allclose(ticks, np.arange(480), atol=1e-9)
    assert [barcode(f.image) for f in frames] == list(range(480))
    assert frames[0].image.shape == (H, W, 3) and frames[0].image.dtype == np.uint8
    assert isinstance(frames[0], Frame)


def test_vfr_pts_equal_written_to_the_tick(clips):
    info = probe(clips["vfr"])
    written = np.array(clips["vfr_ticks"], dtype=np.int64)
    frames = list(read_frames(clips["vfr"]))
    # Written in 1/90000 s ticks; the file's own time base must represent them exactly.
    read_ticks = np.array([f.pts for f in frames]) * 90000
    np.testing.assert_allclose(read_ticks, written, atol=1e-6)
    in_file_ticks = np.array([f.pts for f in frames]) / float(info.time_base)
    np.testing.assert_allclose(in_file_ticks, np.round(in_file_ticks), atol=1e-6)
    assert [f.index for f in frames] == list(range(len(written)))
    assert [barcode(f.image) for f in frames] == list(range(len(written)))
    np.testing.assert_allclose(read_timestamps(clips["vfr"]) * 90000, written, atol=1e-6)


def test_dropped_frame_is_exposed(clips, tmp_path):
    times = read_timestamps(clips["vfr"])
    gaps = find_gaps(times, FPS)
    # The irregular opening (two 2-period steps) and the deleted frame at position 20.
    dropped = [g for g in gaps if g.index >= 10]
    assert len(dropped) == 1 and dropped[0].index == 19 and dropped[0].missing == 1
    # A 240 fps camera that lost frame 30 of 60.
    slots = [k for k in range(60) if k != 30]
    path = tmp_path / "drop.mp4"
    with VideoWriter(path, FPS, gop=12) as writer:
        for k in slots:
            writer.write(synthetic_image(k), pts=Fraction(k, FPS))
    assert probe(path).fps == FPS
    ordinal = list(read_frames(path, start=20 / FPS))
    assert [f.index for f in ordinal] == list(range(20, 59))
    assert [barcode(f.image) for f in ordinal] == slots[20:]
    # index="frame_rate" counts frame slots: the drop leaves index 30 unused.
    by_rate = [f.index for f in read_frames(path, start=20 / FPS, index="frame_rate")]
    assert by_rate == slots[20:]
    assert [(g.index, g.missing) for g in find_gaps(read_timestamps(path))] == [(29, 1)]


def test_read_timestamps_matches_decoded_pts(clips):
    decoded = np.array([f.pts for f in read_frames(clips["cfr"], every=7)])
    table = read_timestamps(clips["cfr"])
    assert table.shape == (480,)
    np.testing.assert_array_equal(table[::7], decoded)
    assert np.all(np.diff(table) > 0)


# ---------------------------------------------------------------------------------- seeking
def test_seek_late_stretch_true_indices_and_cost(clips):
    reader = read_frames(clips["cfr"], start=1.5, stop=1.6)
    frames = list(reader)
    assert [f.index for f in frames] == list(range(360, 384))
    assert [barcode(f.image) for f in frames] == list(range(360, 384))
    np.testing.assert_allclose([f.pts for f in frames], np.arange(360, 384) / FPS)
    # Sought to the keyframe at 1.5 s: nowhere near the 360 frames before the stretch.
    assert reader.frames_decoded < 24 + 24 + 16


def test_seek_between_keyframes_and_start_at_a_frames_own_pts(clips):
    start = 1037 / 4 / FPS * 2 / 2  # not on a keyframe, not on a frame: 1.0802... s
    frames = list(read_frames(clips["cfr"], start=start, stop=start + 0.02))
    first = int(np.ceil(start * FPS))
    assert [f.index for f in frames] == list(range(first, first + len(frames)))
    assert [barcode(f.image) for f in frames] == [f.index for f in frames]
    own = frames[2].pts
    again = list(read_frames(clips["cfr"], start=own, stop=own + 1e-3))
    assert again[0].index == frames[2].index


def test_seek_vfr_index_follows_pts_order(clips):
    times = read_timestamps(clips["vfr"])
    frames = list(read_frames(clips["vfr"], start=times[25]))
    assert [f.index for f in frames] == list(range(25, len(times)))
    assert [barcode(f.image) for f in frames] == [f.index for f in frames]


def test_start_beyond_end_yields_nothing(clips):
    assert list(read_frames(clips["cfr"], start=5.0)) == []


# --------------------------------------------------------------------------- pixel options
def test_roi_gray_and_every(clips):
    roi = (10, 20, 110, 70)
    bgr = next(read_frames(clips["cfr"], start=0.5))
    cropped = next(read_frames(clips["cfr"], start=0.5, roi=roi))
    gray = next(read_frames(clips["cfr"], start=0.5, gray=True))
    gray_roi = next(read_frames(clips["cfr"], start=0.5, gray=True, roi=roi))
    assert cropped.image.shape == (50, 100, 3) and cropped.image.flags.c_contiguous
    assert gray.image.shape == (H, W) and gray_roi.image.shape == (50, 100)
    np.testing.assert_array_equal(cropped.image, bgr.image[20:70, 10:110])
    np.testing.assert_array_equal(gray_roi.image, gray.image[20:70, 10:110])
    expected = cv2.cvtColor(bgr.image, cv2.COLOR_BGR2GRAY).astype(int)
    assert np.abs(gray.image.astype(int) - expected).max() <= 4
    assert barcode(gray.image) == gray.index == 120
    picked = [f.index for f in read_frames(clips["cfr"], start=0.5, stop=0.6, every=5)]
    assert picked == list(range(120, 144, 5))


# -------------------------------------------------------------------------------- truncation
def _cut(src, dst, fraction):
    data = src.read_bytes()
    dst.write_bytes(data[: int(len(data) * fraction)])
    return dst


@pytest.fixture(scope="module")
def truncated(tmp_path_factory):
    folder = tmp_path_factory.mktemp("cut")
    faststart = write_clip(folder / "full_fs.mp4", 96, gop=24,
                           container_options={"movflags": "+faststart"})
    plain = write_clip(folder / "full.mp4", 96, gop=24)
    mkv = write_clip(folder / "full.mkv", 96, gop=24)
    return {
        "mp4": _cut(faststart, folder / "cut_cam.mp4", 0.6),
        "mp4_no_index": _cut(plain, folder / "cut_noindex.mp4", 0.6),
        "mkv": _cut(mkv, folder / "cut_cam.mkv", 0.6),
    }


@pytest.mark.parametrize("kind", ["mp4", "mkv"])
def test_truncated_strict_yields_good_frames_then_raises(truncated, kind):
    path = truncated[kind]
    got = []
    with pytest.raises(VideoTruncatedError) as caught:
        for frame in read_frames(path):
            got.append(frame)
    error = caught.value
    assert 10 < len(got) < 96
    assert [barcode(f.image) for f in got] == [f.index for f in got] == list(range(len(got)))
    assert error.path == path and str(path) in str(error)
    assert error.last_good.index == got[-1].index == error.frame_index
    assert f"last good frame index {got[-1].index}" in str(error)


@pytest.mark.parametrize("kind", ["mp4", "mkv"])
def test_truncated_lenient_records_the_problem(truncated, kind, caplog):
    path = truncated[kind]
    with caplog.at_level(logging.WARNING, logger="trackkit.video"):
        reader = read_frames(path, strict=False)
        frames = list(reader)
    assert reader.truncated and isinstance(reader.error, VideoTruncatedError)
    assert reader.last_good.index == frames[-1].index
    assert any(str(path) in r.getMessage() for r in caplog.records)
    with pytest.raises(VideoTruncatedError, match="cut_cam"):
        read_timestamps(path)
    with caplog.at_level(logging.ERROR, logger="trackkit.video"):
        partial = read_timestamps(path, strict=False)
    assert len(frames) <= len(partial) < 96


def test_truncated_seek_past_the_cut_reports_nothing_decoded(truncated):
    with pytest.raises(VideoTruncatedError, match="no frame in the requested range"):
        list(read_frames(truncated["mp4"], start=0.35))
    assert probe(truncated["mp4"]).truncated


def test_truncated_mp4_without_index_is_a_clear_error(truncated):
    with pytest.raises(VideoError, match="cut_noindex.mp4.*not a readable video"):
        read_frames(truncated["mp4_no_index"])


def test_complete_files_are_not_flagged(clips):
    for name in ("cfr", "vfr"):
        reader = read_frames(clips[name], strict=False, every=50)
        list(reader)
        assert not reader.truncated and reader.error is None


# ----------------------------------------------------------------------- backwards timestamps
@pytest.fixture(scope="module")
def backwards(tmp_path_factory):
    """An H.264 MP4 (no B-frames) whose 11th and 12th packets carry swapped timestamps."""
    folder = tmp_path_factory.mktemp("back")
    clean = folder / "clean.mp4"
    with av.open(str(clean), "w") as out:
        stream = out.add_stream("libx264", rate=FPS)
        stream.width, stream.height, stream.pix_fmt = W, H, "yuv420p"
        stream.codec_context.max_b_frames = 0
        stream.options = {"preset": "ultrafast"}
        for i in range(30):
            frame = av.VideoFrame.from_ndarray(synthetic_image(i), format="bgr24")
            frame.pts = i
            for packet in stream.encode(frame):
                out.mux(packet)
        for packet in stream.encode(None):
            out.mux(packet)
    broken = folder / "backwards_cam.mp4"
    with av.open(str(clean)) as src, av.open(str(broken), "w") as out:
        in_stream = src.streams.video[0]
        out_stream = out.add_stream_from_template(in_stream)
        step = int(round(1 / (FPS * in_stream.time_base)))
        packets = [p for p in src.demux(in_stream) if p.size]
        for i, packet in enumerate(packets):
            shown = {10: 11, 11: 10}.get(i, i)
            packet.pts = shown * step
            packet.dts = (i - 2) * step
            packet.stream = out_stream
            out.mux(packet)
    return broken


def test_backwards_timestamps_raise_naming_file_and_frame(backwards):
    got = []
    with pytest.raises(VideoTimestampError, match="backwards_cam.mp4.*backwards") as caught:
        for frame in read_frames(backwards):
            got.append(frame.index)
    assert got == list(range(12)) or got[-1] == 11
    assert caught.value.frame_index == got[-1] + 1


def test_backwards_timestamps_can_be_dropped(backwards, caplog):
    with caplog.at_level(logging.ERROR, logger="trackkit.video"):
        reader = read_frames(backwards, on_backwards="drop")
        frames = list(reader)
    pts = [f.pts for f in frames]
    assert np.all(np.diff(pts) > 0)
    assert reader.dropped_pts == [pytest.approx(10 / FPS)]
    assert len(frames) == 29


# ------------------------------------------------------------------------------------ writing
def test_writer_is_atomic_on_exception(tmp_path):
    target = tmp_path / "clip.mp4"
    with pytest.raises(RuntimeError, match="camera unplugged"):
        with VideoWriter(target, FPS) as writer:
            for i in range(5):
                writer.write(synthetic_image(i))
            raise RuntimeError("camera unplugged")
    assert list(tmp_path.iterdir()) == []
    target.write_bytes(b"previous")
    with pytest.raises(ValueError, match="odd|even"):
        with VideoWriter(target, FPS) as writer:
            writer.write(np.zeros((H + 1, W, 3), np.uint8))
    assert target.read_bytes() == b"previous"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["clip.mp4"]


def test_writer_validation_names_the_file(tmp_path):
    path = tmp_path / "val.mp4"
    with pytest.raises(ValueError, match="val.mp4.*no frames"):
        with VideoWriter(path, FPS):
            pass
    writer = VideoWriter(path, FPS)
    writer.write(synthetic_image(0), pts=0.0)
    with pytest.raises(ValueError, match="val.mp4: frame 1 .*does not come after"):
        writer.write(synthetic_image(1), pts=0.0)
    with pytest.raises(ValueError, match="val.mp4: frame 1: give pts for every frame"):
        writer.write(synthetic_image(1))
    with pytest.raises(ValueError, match="val.mp4: frame 1 is 160x90"):
        writer.write(np.zeros((90, 160, 3), np.uint8), pts=0.1)
    with pytest.raises(ValueError, match="uint8"):
        writer.write(np.zeros((H, W, 3), np.float32), pts=0.1)
    writer.abort()
    assert not path.exists()
    with pytest.raises(ValueError, match="crf or bitrate"):
        VideoWriter(path, FPS, crf=20, bitrate=10**6)
    with pytest.raises(ValueError, match="codec"):
        VideoWriter(path, FPS, codec="vp9")
    assert list(tmp_path.iterdir()) == []


def test_writer_gray_input_fraction_fps_start_offset_and_bitrate(tmp_path):
    path = tmp_path / "ntsc.mp4"
    fps = Fraction(30000, 1001)
    with VideoWriter(path, fps, start_time=12.5, bitrate=400_000, gop=6) as writer:
        for i in range(12):
            writer.write(cv2.cvtColor(synthetic_image(i), cv2.COLOR_BGR2GRAY))
    info = probe(path)
    assert info.fps == fps and info.frame_count == 12
    # The offset is quantised to the writer's tick (1001/30000 s) like every timestamp:
    # 375 ticks, kept exactly (not rounded to the MP4 default 1 ms movie timescale).
    assert info.start_time == pytest.approx(375 * 1001 / 30000, abs=1e-9)
    frames = list(read_frames(path, gray=True))
    np.testing.assert_allclose([f.pts for f in frames], np.arange(12) * 1001 / 30000, atol=1e-9)
    assert [barcode(f.image) for f in frames] == list(range(12))
    late = list(read_frames(path, start=frames[7].pts))
    assert [f.index for f in late] == list(range(7, 12))


def test_av1_round_trip_vfr(tmp_path):
    path = tmp_path / "review.mp4"
    ticks = [0, 1, 2, 4, 5, 6, 9, 10, 11, 12, 13, 14]
    pts = [Fraction(t, FPS) for t in ticks]
    source = [synthetic_image(i) for i in range(len(ticks))]
    with VideoWriter(path, FPS, codec="av1", gop=8) as writer:
        for image, t in zip(source, pts):
            writer.write(image, pts=t)
    info = probe(path)
    assert info.codec == "av1" and (info.width, info.height) == (W, H)
    frames = list(read_frames(path))
    np.testing.assert_allclose([f.pts * FPS for f in frames], ticks, atol=1e-6)
    assert [barcode(f.image) for f in frames] == list(range(len(ticks)))
    error = np.abs(frames[5].image.astype(int) - source[5].astype(int)).mean()
    assert error < 6


def test_av1_downscale_makes_even_size(tmp_path):
    path = tmp_path / "small.mp4"
    with VideoWriter(path, 30, codec="av1", max_width=101) as writer:
        for i in range(3):
            writer.write(synthetic_image(i))
    info = probe(path)
    assert info.width == 100 and info.height % 2 == 0
    assert info.height == pytest.approx(100 * H / W, abs=2)


def test_transcode_review_copy_keeps_source_timestamps(clips, tmp_path):
    dst = tmp_path / "review_side.mp4"
    info = transcode_review_copy(clips["vfr"], dst, max_width=160, start=0.02, stop=0.05)
    src_info = probe(clips["vfr"])
    assert info.codec == "av1" and info.width == 160 and info.height == 90
    source = [f for f in read_frames(clips["vfr"]) if 0.02 - 1e-9 <= f.pts < 0.05]
    copy = list(read_frames(dst))
    assert len(copy) == len(source) > 5
    np.testing.assert_allclose(
        [info.start_time + f.pts for f in copy],
        [src_info.start_time + f.pts for f in source], atol=1e-9)
    big = [barcode(cv2.resize(f.image, (W, H), interpolation=cv2.INTER_NEAREST)) for f in copy]
    assert big == [f.index for f in source]
    with pytest.raises(ValueError, match="overwrite its source"):
        transcode_review_copy(clips["vfr"], clips["vfr"])


def test_review_frames_make_the_transcoded_copy_without_a_second_decode(clips, tmp_path):
    src = clips["vfr"]
    frames = ReviewFrames(src, max_width=160)
    with read_frames(src, tap=frames) as reader:
        decoded = [(f.index, f.pts) for f in reader]
    assert len(frames) == len(decoded) and frames.size == (160, 90)
    np.testing.assert_array_equal(frames.pts, [t for _, t in decoded])
    teed = frames.write(tmp_path / "teed.mp4", start=0.02, stop=0.05)
    transcoded = transcode_review_copy(src, tmp_path / "transcoded.mp4", max_width=160, start=0.02, stop=0.05)
    assert (teed.codec, teed.width, teed.height) == (transcoded.codec, transcoded.width, transcoded.height)
    teed_frames, transcoded_frames = list(read_frames(tmp_path / "teed.mp4")), list(read_frames(tmp_path / "transcoded.mp4"))
    # the same source frames at the same media times, tick for tick
    np.testing.assert_array_equal([teed.start_time + f.pts for f in teed_frames],
                                  [transcoded.start_time + f.pts for f in transcoded_frames])
    numbers = [barcode(cv2.resize(f.image, (W, H), interpolation=cv2.INTER_NEAREST)) for f in teed_frames]
    source_index = [i for i, t in decoded if 0.02 - 1e-9 <= t < 0.05]
    assert numbers == source_index and len(numbers) > 5


def test_review_frames_halve_yuv420p_planes_to_their_two_by_two_means():
    from trackkit.video import _halve_yuv420p

    rng = np.random.default_rng(7)
    planes = rng.integers(0, 256, size=(H * 3 // 2, W), dtype=np.uint8)
    frame = av.VideoFrame.from_ndarray(planes, format="yuv420p")
    half = _halve_yuv420p(frame)
    assert half.shape == (H * 3 // 4, W // 2) and half.dtype == np.uint8

    def means(plane):  # the oracle: each output sample is the mean of its 2 x 2 block
        h, w = plane.shape
        return plane.reshape(h // 2, 2, w // 2, 2).astype(float).mean(axis=(1, 3))

    y, u, v = planes[:H], planes[H:H + H // 4].reshape(H // 2, W // 2), planes[H + H // 4:].reshape(H // 2, W // 2)
    chroma = half[H // 2:].reshape(2, H // 4, W // 4)
    for got, source in ((half[:H // 2], y), (chroma[0], u), (chroma[1], v)):
        assert np.abs(got - means(source)).max() <= 0.5 + 1e-9  # rounded, never further
    # and it decodes as the same picture PyAV's own area downscale makes, to within rounding
    reference = frame.reformat(width=W // 2, height=H // 2, format="yuv420p", interpolation="AREA").to_ndarray()
    assert np.abs(half.astype(int) - reference).max() <= 2


def test_review_frames_reuse_the_pictures_they_drop_and_make_the_same_copy(clips, tmp_path, monkeypatch):
    import trackkit.video as video

    src = clips["cfr"]
    fresh = ReviewFrames(src, max_width=W // 2)
    monkeypatch.setattr(video, "_PICTURES", video._PicturePool(0))  # nothing kept: every picture new
    with read_frames(src, start=0.5, stop=0.7, tap=fresh) as reader:
        for _ in reader:
            pass
    fresh.write(tmp_path / "fresh.mp4")

    pool = video._PicturePool(2**30)
    monkeypatch.setattr(video, "_PICTURES", pool)
    first = ReviewFrames(src, max_width=W // 2)
    with read_frames(src, start=0.3, stop=0.7, tap=first) as reader:  # other frames: other pictures
        for _ in reader:
            pass
    n = len(first)
    first.keep(0.4, 0.5)  # the dropped pictures are free for the next tee
    dropped = n - len(first)
    assert dropped > 0 and pool._bytes == dropped * (H * 3 // 4) * (W // 2)
    first.release()
    assert len(first) == 0 and pool._bytes == n * (H * 3 // 4) * (W // 2)
    reused = {id(p) for p in pool._free[(H * 3 // 4, W // 2)]}
    again = ReviewFrames(src, max_width=W // 2)
    with read_frames(src, start=0.5, stop=0.7, tap=again) as reader:
        for _ in reader:
            pass
    assert {id(p) for p in again._pictures} <= reused  # every picture a reused array, overwritten in full
    again.write(tmp_path / "again.mp4")
    assert (tmp_path / "again.mp4").read_bytes() == (tmp_path / "fresh.mp4").read_bytes()
    # a pool gives back no more than its capacity, and never an array another one views
    small = video._PicturePool(3 * (H * 3 // 4) * (W // 2))
    pictures = [np.zeros((H * 3 // 4, W // 2), np.uint8) for _ in range(5)]
    small.give(pictures + [pictures[0][:10]])
    assert sum(len(v) for v in small._free.values()) == 3
    with pytest.raises(ValueError, match="C-contiguous uint8 array of shape"):
        video._halve_yuv420p(av.VideoFrame.from_ndarray(np.zeros((H * 3 // 2, W), np.uint8), format="yuv420p"),
                             np.zeros((H, W), np.uint8))


def test_review_frames_keep_and_cover_a_stretch(clips, tmp_path):
    frames = ReviewFrames(clips["cfr"], max_width=100)
    with read_frames(clips["cfr"], start=0.5, stop=0.8, tap=frames) as reader:
        for _ in reader:
            pass
    assert frames.covers(0.55, 0.75) and not frames.covers(0.4, 0.75) and not frames.covers(0.55, 0.9)
    frames.keep(0.6, 0.7)
    assert frames.pts.min() >= 0.6 - 1e-9 and frames.pts.max() < 0.7 and frames.covers(0.6, 0.7)
    assert not frames.covers(0.55, 0.7)
    with pytest.raises(ValueError, match="teed_empty.mp4.*no kept frame"):
        frames.write(tmp_path / "teed_empty.mp4", start=0.9, stop=1.0)
    assert not (tmp_path / "teed_empty.mp4").exists()
    frames.keep(float("nan"), float("nan"))
    assert len(frames) == 0 and not frames.covers(0.6, 0.7)
    with pytest.raises(ValueError, match="max_width"):
        ReviewFrames(clips["cfr"], max_width=0)


def test_tap_sees_every_frame_and_raw_frames_tee_into_a_writer(clips, tmp_path):
    seen = []
    with read_frames(clips["cfr"], start=0.5, stop=0.6, every=5,
                     tap=lambda frame, index, pts: seen.append((index, pts, frame.width))) as reader:
        yielded = [f.index for f in reader]
    # the tap gets every frame of the range, the iterator every 5th
    assert [i for i, _, _ in seen] == list(range(120, 144))
    assert yielded == list(range(120, 144, 5)) and {w for _, _, w in seen} == {W}
    with pytest.raises(TypeError, match="tap"):
        read_frames(clips["cfr"], tap=42)
    # raw decoded pictures straight into the encoder: same frames, same times, downscaled
    dst = tmp_path / "teed.mp4"
    with VideoWriter(dst, FPS, codec="av1", max_width=160, time_base=probe(clips["cfr"]).time_base) as writer:
        with read_frames(clips["cfr"], stop=0.1, raw=True) as frames:
            for frame in frames:
                assert isinstance(frame.image, av.VideoFrame)
                writer.write(frame.image, pts=frame.pts)
    copy = list(read_frames(dst))
    assert [barcode(cv2.resize(f.image, (W, H), interpolation=cv2.INTER_NEAREST)) for f in copy] == list(range(24))
    np.testing.assert_allclose([f.pts for f in copy], np.arange(24) / FPS, atol=1e-9)
    # a frame of the output size and format is copied, not re-used (its type is reset)
    same = tmp_path / "same.mp4"
    with VideoWriter(same, FPS, codec="h264") as writer:
        for frame in read_frames(clips["cfr"], stop=0.05, raw=True):
            writer.write(frame.image)
    assert [barcode(f.image) for f in read_frames(same)] == list(range(12))


# --------------------------------------------------------------------------------- invariants
@settings(max_examples=60, deadline=None)
@given(drops=st.sets(st.integers(min_value=1, max_value=198), max_size=40),
       jitter=st.floats(min_value=0.0, max_value=0.2))
def test_find_gaps_counts_every_dropped_frame(drops, jitter):
    rng = np.random.default_rng(len(drops))
    slots = np.array([k for k in range(200) if k not in drops], dtype=float)
    times = (slots + rng.uniform(-jitter, jitter, slots.size) * 0.5) / FPS
    gaps = find_gaps(times, FPS)
    assert sum(g.missing for g in gaps) == len(drops)
    assert all(times[g.index] == g.pts_before for g in gaps)

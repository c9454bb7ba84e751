"""trackkit.review_encoder: review copies encoded in a spawned process make the same files as in
this process, a failed or dead child fails only its requests, and nothing outlives its parent."""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

from trackkit.review_encoder import MAX_STARTS, EncoderError, ReviewEncoder
from trackkit.video import ReviewFrames, VideoWriter, read_frames, transcode_review_copy

from test_video import synthetic_image

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def clip(tmp_path_factory):
    path = tmp_path_factory.mktemp("encoder") / "clip.mp4"
    with VideoWriter(path, 240, gop=24) as writer:
        for i in range(120):
            writer.write(synthetic_image(i))
    return path


@pytest.fixture(scope="module")
def encoder():
    with ReviewEncoder() as enc:
        yield enc


def teed(clip, max_width):
    frames = ReviewFrames(clip, max_width=max_width)
    with read_frames(clip, raw=True, tap=frames) as reader:
        for _ in reader:
            pass
    return frames


@pytest.mark.parametrize("max_width", [160, 100])  # the 2 x 2 tee's arrays; swscale's frames
def test_encoder_writes_the_same_file_as_review_frames(clip, encoder, tmp_path, max_width):
    frames = teed(clip, max_width)
    here = frames.write(tmp_path / "here.mp4", start=0.1, stop=0.3, crf=38, preset="13")
    job = encoder.write(frames, tmp_path / "there.mp4", start=0.1, stop=0.3, crf=38, preset="13")
    assert job.result(timeout=60) == tmp_path / "there.mp4"
    assert here.frame_count == 48
    assert (tmp_path / "there.mp4").read_bytes() == (tmp_path / "here.mp4").read_bytes()
    # the pictures were copied at the request: the frames may be dropped meanwhile
    again = encoder.write(frames, tmp_path / "again.mp4", crf=38, preset="13")
    frames.keep(float("nan"), float("nan"))
    assert again.result(timeout=60).read_bytes() == frames_write_all(clip, max_width, tmp_path)


def frames_write_all(clip, max_width, tmp_path):
    teed(clip, max_width).write(tmp_path / "all.mp4", crf=38, preset="13")
    return (tmp_path / "all.mp4").read_bytes()


def test_encoder_transcodes_and_reports_bad_requests(clip, encoder, tmp_path):
    job = encoder.transcode(clip, tmp_path / "t.mp4", max_width=160, start=0.2, stop=0.4)
    transcode_review_copy(clip, tmp_path / "t0.mp4", max_width=160, start=0.2, stop=0.4)
    assert job.result(timeout=60).read_bytes() == (tmp_path / "t0.mp4").read_bytes()
    empty = encoder.write(teed(clip, 160), tmp_path / "none.mp4", start=5.0, stop=6.0)
    with pytest.raises(ValueError, match="none.mp4.*no kept frame"):
        empty.result(timeout=60)
    missing = encoder.transcode(tmp_path / "nothing.mp4", tmp_path / "n.mp4", max_width=160)
    with pytest.raises((ValueError, OSError), match="nothing.mp4"):
        missing.result(timeout=60)
    assert encoder.running  # a bad request fails only itself
    assert not (tmp_path / "none.mp4").exists() and not (tmp_path / "n.mp4").exists()


def wait_for(condition, seconds=10.0):
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline:
        if condition():
            return True
        time.sleep(0.05)
    return False


def test_a_dead_encoder_fails_its_requests_is_restarted_then_replaced_by_a_thread(clip, tmp_path):
    frames = teed(clip, 160)
    with ReviewEncoder() as enc:
        enc.start()
        first = enc._process
        first.kill()
        assert wait_for(lambda: enc._process is None)  # the reply reader saw it go
        # the next request starts another child
        assert enc.write(frames, tmp_path / "a.mp4").result(timeout=60) == tmp_path / "a.mp4"
        assert enc.running and enc._process is not first
        # a request in flight when the child dies fails with EncoderError, an OSError
        enc._process.send_signal(19)  # SIGSTOP: the request waits in the child (a hung encoder)
        job = enc.write(frames, tmp_path / "b.mp4")
        enc.kill()
        with pytest.raises(EncoderError, match="exited"):
            job.result(timeout=60)
        assert isinstance(job.exception(), OSError)
        # once MAX_STARTS children have been started, the copies are encoded in this process
        while enc._starts < MAX_STARTS:
            assert wait_for(lambda: not enc.running)
            enc.start()
            enc._process.kill()
        assert wait_for(lambda: not enc.running)
        assert enc.write(frames, tmp_path / "c.mp4").result(timeout=60).read_bytes() == (
            tmp_path / "a.mp4").read_bytes()
        assert not enc.running


def test_close_frees_shared_memory_and_stops_the_child(clip, tmp_path):
    enc = ReviewEncoder()
    enc.write(teed(clip, 160), tmp_path / "a.mp4").result(timeout=60)
    names = [b.name for b in enc._free]
    process = enc._process
    assert names and all(Path("/dev/shm", n.lstrip("/")).exists() for n in names)
    enc.close()
    assert process.poll() == 0
    assert not any(Path("/dev/shm", n.lstrip("/")).exists() for n in names)
    with pytest.raises(ValueError, match="closed"):
        enc.write(teed(clip, 160), tmp_path / "b.mp4")


def test_the_child_ends_with_its_parent_however_it_ends(clip, tmp_path):
    # a parent that dies without any clean-up (os._exit: no atexit, no close)
    script = textwrap.dedent(f"""
        import os, sys
        from trackkit.review_encoder import shared_encoder
        enc = shared_encoder()
        print(enc._process.pid, flush=True)
        os._exit(0)
    """)
    out = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=60,
                         env={**os.environ, "PYTHONPATH": str(ROOT)}, check=True)
    pid = int(out.stdout.split()[0])

    def gone():
        try:
            os.kill(pid, 0)
        except ProcessLookupError:
            return True
        # a zombie of init's counts as gone
        with open(f"/proc/{pid}/stat") as stat:
            return stat.read().split(")")[1].split()[0] == "Z"

    assert wait_for(gone, 10.0)


def test_without_room_in_shared_memory_the_copy_is_encoded_here(clip, tmp_path, monkeypatch):
    from trackkit import review_encoder

    frames = teed(clip, 160)
    frames.write(tmp_path / "here.mp4")
    monkeypatch.setattr(review_encoder, "_shm_room", lambda: 0)  # a full /dev/shm: writing would SIGBUS
    with ReviewEncoder() as enc:
        job = enc.write(frames, tmp_path / "fallback.mp4")
        # the caller releases the tee's pictures at once and the next tee overwrites them (they
        # are reused): the copy encoded here is made from its own copy of them
        frames.release()
        teed(clip, 160)
        assert job.result(timeout=60).read_bytes() == (tmp_path / "here.mp4").read_bytes()
        assert not enc._free and not enc.running  # no block made, no child needed

"""Review copies encoded in a separate process, outside the pipeline's GIL.

The recording's AV1 review copies (:class:`trackkit.video.ReviewFrames`) used to be encoded in
threads of the process that measures and simulates the throw. PyAV releases the GIL inside each
encoder call but takes it back after it, and beside a thread running Python (the simulation, the
drone pass) each take waits for that thread's switch interval: an 84-frame copy that costs 65 ms
of CPU took 0.3-0.8 s, and the simulation beside it ran 0.2-0.35 s longer (docs/recordings.md).

:class:`ReviewEncoder` is one persistent child process, *spawned* (a fresh interpreter: forking a
process whose PyAV, OpenCV, numba and rerun threads have run is unsafe), started once per process
that runs throws and kept for its lifetime (:func:`shared_encoder`). The pictures of a copy are
copied once into a shared-memory block (no pickling of pictures; blocks are reused from copy to
copy, so their pages are not faulted in again), the child encodes them with the same code
(:func:`trackkit.video.encode_review_pictures`) and writes the same file, atomically. Each
request returns a :class:`concurrent.futures.Future` of the copy's path.

Failure and clean-up: a request the child could not encode fails its future with the child's
error (``ValueError``/``OSError`` as raised there, others as :class:`EncoderError`); a child that
dies fails its pending futures with :class:`EncoderError` (an ``OSError``) and is started again
for the next request (up to :data:`MAX_STARTS` times a process; after that, or when it cannot
start, the copies are encoded in a thread of this process as before; so is a copy for which
``/dev/shm`` has no room). :meth:`ReviewEncoder.kill` ends a hung child (the pipeline waits
``trackkit.pipeline.REVIEW_COPY_TIMEOUT`` for a copy). The child ignores SIGINT
(the parent decides), exits when its request pipe closes (the parent ended, however) and checks
that its parent is alive; its shared-memory blocks are unlinked by the parent on close, or by
multiprocessing's resource tracker if the parent is killed.
"""

from __future__ import annotations

import atexit
import concurrent.futures as futures
import logging
import math
import os
import pickle
import signal
import subprocess
import sys
import threading
from multiprocessing.connection import Connection
from pathlib import Path
from typing import Any, Literal

import numpy as np

__all__ = ["EncoderError", "MAX_STARTS", "ReviewEncoder", "shared_encoder"]

logger = logging.getLogger(__name__)

#: Child processes one :class:`ReviewEncoder` starts at most (the first and two restarts after a
#: crash); then its copies are encoded in a thread of the calling process.
MAX_STARTS = 3
#: Free shared memory a :class:`ReviewEncoder` keeps for later copies, bytes (a throw's copies at
#: the sample preset: three 16 MB near copies and a 20-60 MB drone copy).
KEEP_FREE_BYTES = 160 * 2**20
#: Shared-memory blocks are sized in these steps, bytes (so that a block fits later copies).
BLOCK_STEP = 8 * 2**20


#: Niceness the encoder process adds to its own: while the throw's two threads keep both cores
#: busy (the near cameras, the drone pass) it takes what they leave, and encodes in full beside
#: the simulation, which runs in one thread.
NICENESS = 10


class EncoderError(OSError):
    """The review-copy encoder process failed (did not start, died, or raised an unexpected error)."""


# ------------------------------------------------------------------------------ wire format
# Both pipes carry pickled messages as multiprocessing.connection.Connection frames them (a length
# prefix, then the pickle); each end wraps its raw pipe descriptor in one.
def _receive(connection: Connection) -> Any:
    """One message from `connection`; None when the other end closed (or sent garbage)."""
    try:
        return connection.recv()
    except (EOFError, OSError, pickle.UnpicklingError):
        return None


def _encode(job: dict, buffer=None, pictures=None) -> str:
    """Encode one request (in the child, or in this process when there is none); the copy's path.

    A "frames" request's pictures are in `buffer` (its shared-memory block) or, in this process
    without one, given as `pictures`.
    """
    from trackkit.video import encode_review_pictures, transcode_review_copy

    if job["kind"] == "transcode":
        transcode_review_copy(job["src"], job["dst"], max_width=job["max_width"], codec=job["codec"],
                              start=job["start"], stop=job["stop"], crf=job["crf"], preset=job["preset"],
                              strict=job["strict"])
    else:
        if pictures is None:
            rows, width = job["shape"]
            pictures = np.ndarray((len(job["pts"]), rows, width), dtype=np.uint8, buffer=buffer)
        encode_review_pictures(job["info"], job["dst"], pictures, job["pts"], max_width=job["max_width"],
                               codec=job["codec"], crf=job["crf"], preset=job["preset"])
    return job["dst"]


# ------------------------------------------------------------------------------------- child
def _child_main(requests_fd: int, replies_fd: int, jobs: int) -> int:
    """The encoder process: encode each request, `jobs` at a time, until the request pipe closes."""
    from multiprocessing import resource_tracker, shared_memory

    requests, replies = Connection(requests_fd, writable=False), Connection(replies_fd, readable=False)

    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C reaches the whole group: the parent decides
    if NICENESS:
        os.nice(NICENESS)
    # the parent owns (and unlinks) every block; attaching must not register it with a tracker of
    # this process, which would unlink it when this process ends (Python < 3.13 registers always)
    resource_tracker.register = lambda name, rtype: None
    parent = os.getppid()
    lock = threading.Lock()
    attached: dict[str, Any] = {}

    def watch_parent() -> None:
        # a killed parent closes the pipe too, unless a process it forked still holds it open
        while True:
            threading.Event().wait(1.0)
            if os.getppid() != parent:
                os._exit(3)

    threading.Thread(target=watch_parent, daemon=True).start()

    def run(job_id: int, job: dict) -> None:
        try:
            buffer = None
            if job["kind"] == "frames":
                if job["shm"] not in attached:
                    attached[job["shm"]] = shared_memory.SharedMemory(job["shm"])
                buffer = attached[job["shm"]].buf
            _encode(job, buffer)
            reply = (job_id, None)
        except BaseException as exc:  # every failure goes back to the request's future
            # the caller tells a bad copy (ValueError: the footage, OSError: the files) from the rest
            kind = "ValueError" if isinstance(exc, ValueError) else "OSError" if isinstance(exc, OSError) else ""
            reply = (job_id, (kind, str(exc) if kind else f"{type(exc).__name__}: {exc}"))
        with lock:
            replies.send(reply)

    pool = futures.ThreadPoolExecutor(max_workers=jobs, thread_name_prefix="review-encoder")
    while True:
        message = _receive(requests)
        if message is None or message[0] == "stop":
            break
        if message[0] == "forget":
            block = attached.pop(message[1], None)
            if block is not None:
                try:
                    block.close()
                except BufferError:  # still viewed (it cannot be: the parent forgets free blocks only)
                    pass
            continue
        _, job_id, job = message
        pool.submit(run, job_id, job)
    pool.shutdown(wait=True)
    return 0


# ------------------------------------------------------------------------------------ parent
def _shm_room() -> int | None:
    """Bytes free in POSIX shared memory (``/dev/shm``), None where that is not a directory."""
    try:
        stat = os.statvfs("/dev/shm")
    except OSError:
        return None
    return stat.f_bavail * stat.f_frsize


class _Block:
    """A shared-memory block of the parent (created, reused and unlinked here)."""

    def __init__(self, size: int) -> None:
        from multiprocessing import shared_memory

        self.shm = shared_memory.SharedMemory(create=True, size=size)
        self.size = size

    @property
    def name(self) -> str:
        return self.shm.name

    def destroy(self) -> None:
        try:
            self.shm.close()
        except BufferError:  # an array still views it (a fallback encode): leave the mapping
            pass
        try:
            self.shm.unlink()
        except FileNotFoundError:
            pass


class ReviewEncoder:
    """A spawned process that encodes review copies (see the module's docstring).

    Parameters
    ----------
    jobs : int, default 1
        Copies the child encodes at a time (``trackkit.recording.RecordingSettings.jobs``).

    Notes
    -----
    Thread-safe: the drone thread and the main thread of a throw submit to the same encoder. Use
    :func:`shared_encoder` for the process's own (started once, closed at exit).
    """

    def __init__(self, jobs: int = 1) -> None:
        if isinstance(jobs, bool) or not isinstance(jobs, int) or jobs < 1:
            raise ValueError(f"jobs must be an integer >= 1, got {jobs!r}")
        self.jobs = jobs
        self._lock = threading.RLock()
        # request id -> (its future, its block, the copy's path, the child it was sent to)
        self._pending: dict[int, tuple[futures.Future, _Block | None, Path, subprocess.Popen]] = {}
        self._free: list[_Block] = []
        self._next_id = 0
        self._starts = 0
        self._process: subprocess.Popen | None = None
        self._requests: Connection | None = None
        self._reader: threading.Thread | None = None
        self._fallback: futures.ThreadPoolExecutor | None = None
        self._closed = False

    # -------------------------------------------------------------------- life cycle
    @property
    def running(self) -> bool:
        """Whether the child process is up."""
        return self._process is not None and self._process.poll() is None

    def start(self) -> bool:
        """Start the child if it is not running (and may still be started); whether it runs."""
        with self._lock:
            if self._closed:
                raise ValueError("the review encoder is closed")
            if self.running:
                return True
            if self._process is not None:  # died, and its reply reader has not seen it yet
                self._requests.close()
                self._process, self._requests = None, None
            if self._starts >= MAX_STARTS:
                return False
            self._starts += 1
            requests_read, requests_write = os.pipe()
            replies_read, replies_write = os.pipe()
            import trackkit

            # the child imports trackkit from where this process did, and nothing of its __main__
            root = str(Path(trackkit.__file__).resolve().parents[1])
            env = dict(os.environ)
            env["PYTHONPATH"] = os.pathsep.join(p for p in (root, env.get("PYTHONPATH", "")) if p)
            try:
                process = subprocess.Popen(
                    [sys.executable, "-c", "import sys; from trackkit.review_encoder import _child_main; "
                     f"sys.exit(_child_main({requests_read}, {replies_write}, {self.jobs}))"],
                    pass_fds=(requests_read, replies_write), env=env, stdin=subprocess.DEVNULL, close_fds=True)
            except OSError as exc:
                for fd in (requests_read, requests_write, replies_read, replies_write):
                    os.close(fd)
                logger.warning("review encoder not started (%s): copies are encoded in this process", exc)
                return False
            os.close(requests_read)
            os.close(replies_write)
            self._process, self._requests = process, Connection(requests_write, readable=False)
            replies = Connection(replies_read, writable=False)
            self._reader = threading.Thread(target=self._read_replies, args=(process, replies), daemon=True,
                                            name="review-encoder-replies")
            self._reader.start()
            logger.debug("review encoder started (pid %d)", process.pid)
            return True

    def kill(self) -> None:
        """Kill the child (a hung one): its pending copies fail, the next request starts another."""
        with self._lock:
            process = self._process
        if process is not None and process.poll() is None:
            process.kill()

    def close(self, timeout: float = 10.0) -> None:
        """Let the child finish its requests and exit (killed after `timeout` s); free the memory."""
        with self._lock:
            if self._closed:
                return
            self._closed = True
            process, requests = self._process, self._requests
            self._process, self._requests = None, None
        if process is not None:
            try:
                requests.send(("stop",))
            except OSError:
                pass
            requests.close()
            try:
                process.wait(timeout)
            except subprocess.TimeoutExpired:
                logger.warning("review encoder (pid %d) did not stop in %.0f s: killed", process.pid, timeout)
                process.kill()
                process.wait()
            if self._reader is not None:
                self._reader.join(timeout)
        with self._lock:
            self._fail_pending(None, "the review encoder was closed")
            for block in self._free:
                block.destroy()
            self._free = []
        if self._fallback is not None:
            self._fallback.shutdown(wait=True)

    def __enter__(self) -> ReviewEncoder:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    # -------------------------------------------------------------------- requests
    def write(self, frames, dst, *, start: float | None = None, stop: float | None = None,
              codec: Literal["av1", "h264"] = "av1", crf: int | None = None,
              preset: str | None = None) -> futures.Future:
        """Encode the kept frames of `frames` in ``start <= pts < stop`` as ``dst``.

        What :meth:`trackkit.video.ReviewFrames.write` makes, the same file. The pictures are
        copied now (`frames` may be trimmed, dropped or released once this returns).

        Parameters
        ----------
        frames : trackkit.video.ReviewFrames
        dst : str or os.PathLike
            Output (``.mp4``), written atomically.
        start, stop : float, optional
            Stretch, s on the source's clock.
        codec, crf, preset
            As in :func:`trackkit.video.transcode_review_copy`.

        Returns
        -------
        concurrent.futures.Future
            Of ``Path(dst)``; its ``result()`` raises ``ValueError`` when no kept frame lies in
            the stretch, the encoder's error otherwise (:class:`EncoderError` when it died).
        """
        if self._closed:
            raise ValueError("the review encoder is closed")
        future: futures.Future = futures.Future()
        try:
            pts, pictures = frames.select(dst, start=start, stop=stop)
        except ValueError as exc:
            future.set_exception(exc)
            return future
        width, height = frames.size
        rows = height * 3 // 2
        job = {"kind": "frames", "info": frames.info, "dst": str(dst), "shape": (rows, width), "pts": pts,
               "max_width": width, "codec": codec, "crf": crf, "preset": preset}
        block = self._block(len(pictures) * rows * width)
        if block is None:  # no room in shared memory: this copy is encoded here, from its own
            # pictures (the caller may release the tee's once this returns: the next tee reuses them)
            pictures = [p.copy() if isinstance(p, np.ndarray) else p for p in pictures]
            return self._in_process(job, None, future, pictures)
        target = np.ndarray((len(pictures), rows, width), dtype=np.uint8, buffer=block.shm.buf)
        for k, picture in enumerate(pictures):
            # the tee's 2 x 2 pictures are I420 arrays already; swscale's are frames (copied out once)
            target[k] = picture if isinstance(picture, np.ndarray) else picture.to_ndarray()
        del target
        job["shm"] = block.name
        return self._submit(job, block, future)

    def transcode(self, src, dst, *, max_width: int, codec: Literal["av1", "h264"] = "av1",
                  start: float | None = None, stop: float | None = None, crf: int | None = None,
                  preset: str | None = None, strict: bool = True) -> futures.Future:
        """:func:`trackkit.video.transcode_review_copy` in the encoder; a Future of ``Path(dst)``."""
        job = {"kind": "transcode", "src": str(src), "dst": str(dst), "max_width": max_width, "codec": codec,
               "start": start, "stop": stop, "crf": crf, "preset": preset, "strict": strict}
        return self._submit(job, None, futures.Future())

    def _submit(self, job: dict, block: _Block | None, future: futures.Future) -> futures.Future:
        with self._lock:
            if self._closed:
                if block is not None:
                    block.destroy()
                raise ValueError("the review encoder is closed")
            job_id = self._next_id
            self._next_id += 1
            if self.start():
                self._pending[job_id] = (future, block, Path(job["dst"]), self._process)
                try:
                    self._requests.send(("job", job_id, job))
                    return future
                except OSError as exc:  # the child is gone; the reader fails what it had
                    self._pending.pop(job_id, None)
                    logger.warning("review encoder unreachable (%s): this copy is encoded in this process", exc)
            else:
                logger.debug("no review encoder process: %s is encoded in this process", job["dst"])
        return self._in_process(job, block, future)

    def _in_process(self, job: dict, block: _Block | None, future: futures.Future, pictures=None) -> futures.Future:
        """Encode `job` in a thread of this process (no child, or no shared memory for it)."""
        with self._lock:
            if self._fallback is None:
                logger.warning("review copies encoded in this process (no encoder process or no shared memory)")
                self._fallback = futures.ThreadPoolExecutor(max_workers=self.jobs,
                                                            thread_name_prefix="review-encoder-fallback")

        def run() -> None:
            try:
                future.set_result(Path(_encode(job, None if block is None else block.shm.buf, pictures)))
            except BaseException as exc:
                future.set_exception(exc)
            finally:
                self._release(block)

        self._fallback.submit(run)
        return future

    # -------------------------------------------------------------------- memory
    def _block(self, size: int) -> _Block | None:
        """A free block of at least `size` bytes (the smallest that fits), a new one, or None
        when shared memory has no room for it."""
        with self._lock:
            fits = [b for b in self._free if b.size >= size]
            if fits:
                block = min(fits, key=lambda b: b.size)
                self._free.remove(block)
                return block
        size = max(BLOCK_STEP, math.ceil(size / BLOCK_STEP) * BLOCK_STEP)
        # a block is sparse until written: writing past a full /dev/shm (a container's default
        # 64 MB) would kill this process with SIGBUS, so check the room first
        room = _shm_room()
        if room is not None and room < size + BLOCK_STEP:
            logger.warning("shared memory has %.0f MB free, a review copy needs %.0f MB", room / 2**20, size / 2**20)
            return None
        try:
            return _Block(size)
        except OSError as exc:
            logger.warning("no shared memory for a review copy: %s", exc)
            return None

    def _release(self, block: _Block | None) -> None:
        """Return `block` to the free list, unlinking the oldest blocks beyond :data:`KEEP_FREE_BYTES`."""
        if block is None:
            return
        with self._lock:
            if self._closed:
                block.destroy()
                return
            self._free.append(block)
            while sum(b.size for b in self._free) > KEEP_FREE_BYTES:
                old = self._free.pop(0)
                if self.running:
                    try:
                        self._requests.send(("forget", old.name))
                    except OSError:
                        pass
                old.destroy()

    # -------------------------------------------------------------------- replies
    def _read_replies(self, process: subprocess.Popen, replies: Connection) -> None:
        """Resolve the futures as the child's replies come (a thread; blocked in ``read`` between)."""
        try:
            while True:
                message = _receive(replies)
                if message is None:
                    break
                job_id, error = message
                with self._lock:
                    future, block, dst, _ = self._pending.pop(job_id, (None, None, None, None))
                if future is None:
                    continue
                self._release(block)
                if error is None:
                    future.set_result(dst)
                else:
                    kind, text = error
                    future.set_exception({"ValueError": ValueError, "OSError": OSError}.get(kind, EncoderError)(text))
        finally:
            replies.close()
            code = process.wait()
            with self._lock:
                if self._process is process:
                    self._process = None
                    if self._requests is not None:
                        self._requests.close()
                        self._requests = None
                    if code != 0:
                        logger.warning("review encoder (pid %d) exited with code %s", process.pid, code)
                self._fail_pending(process, f"the review encoder (pid {process.pid}) exited with code {code}")

    def _fail_pending(self, process, why: str) -> None:
        """Fail every request sent to `process` that has no reply (lock held)."""
        for job_id, (future, block, _, sent_to) in list(self._pending.items()):
            if process is None or sent_to is process:
                self._pending.pop(job_id)
                if not future.done():
                    future.set_exception(EncoderError(why))
                if block is not None:
                    block.destroy()


_SHARED: tuple[int, ReviewEncoder] | None = None
_SHARED_LOCK = threading.Lock()


def shared_encoder(jobs: int = 1) -> ReviewEncoder:
    """This process's encoder: started at the first call, closed when the process exits.

    Parameters
    ----------
    jobs : int, default 1
        Copies encoded at a time (taken at the first call).
    """
    global _SHARED
    with _SHARED_LOCK:
        if _SHARED is None or _SHARED[0] != os.getpid():
            encoder = ReviewEncoder(jobs)
            encoder.start()
            atexit.register(encoder.close)
            _SHARED = (os.getpid(), encoder)
        return _SHARED[1]

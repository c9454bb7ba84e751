"""Compiled kernels of :mod:`trackkit.video` (imported on first use: the review encoder process,
which imports :mod:`trackkit.video`, never needs numba).

The review copies' tee (:func:`trackkit.video._halve_yuv420p`) runs on the thread that decodes
the near cameras' search pass, beside the drone thread. OpenCV releases the GIL around each of a
frame's three plane resizes and then waits for it again, up to the interpreter's switch interval
(5 ms) when the drone thread runs Python: in the pipeline a frame's tee took 0.13-1.05 ms of wall
time for 0.12-0.30 ms of CPU (sample_102, session 8). These kernels keep the GIL (numba's default,
no ``nogil``) for the 0.13 ms a 960x540 frame takes, so the tee costs its CPU time and no waits.

The 2 x 2 means are computed eight source samples at a time in a 64-bit word (SIMD within a
register): a plain per-sample loop ran at 420-450 us a frame on decoded (padded, uncached)
planes, the 16-bit-pair one at 180-235 us, this one at 128 us, OpenCV's at 107-122 us.
"""

from __future__ import annotations

import numpy as np
from numba import njit

_LOW = np.uint64(0x00FF00FF00FF00FF)  # the even samples of eight, one per 16-bit lane
_ROUND = np.uint64(0x0002000200020002)  # +2 per lane: the mean rounded half up, as OpenCV's
_PAIRS = np.uint64(0x0000FFFF0000FFFF)
_WORD = np.uint64(0xFFFFFFFF)
_EIGHT, _TWO, _SIXTEEN = np.uint64(8), np.uint64(2), np.uint64(16)


@njit(cache=True)
def _halve_plane(src, dst):  # pragma: no cover - compiled
    """2 x 2 means of one plane: ``src`` (2 H, >= W / 8) uint64 rows (eight samples a word,
    little endian; words past W / 8, the padding, unread), ``dst`` (H, W / 8) uint32 rows (four
    output samples a word)."""
    for i in range(dst.shape[0]):
        top, bottom, out = src[2 * i], src[2 * i + 1], dst[i]
        for j in range(dst.shape[1]):
            a, b = top[j], bottom[j]
            # four 16-bit lanes, each the sum of a 2 x 2 block (at most 1022: no carry between lanes)
            s = (a & _LOW) + ((a >> _EIGHT) & _LOW) + (b & _LOW) + ((b >> _EIGHT) & _LOW) + _ROUND
            s = (s >> _TWO) & _LOW
            # pack the lanes' low bytes into four consecutive bytes
            s = (s | (s >> _EIGHT)) & _PAIRS
            out[j] = np.uint32((s | (s >> _SIXTEEN)) & _WORD)


@njit(cache=True)
def halve_planes(y, u, v, out_y, out_u, out_v):  # pragma: no cover - compiled
    """The three planes of a yuv420p picture at half size, in one call (one GIL hold).

    Parameters
    ----------
    y, u, v : ndarray, shape (2 H_k, >= W_k / 8), uint64, C-contiguous
        Each plane's rows viewed as words of eight samples (little endian), padding included
        (contiguous rows let the compiler vectorise the loop; the padding is not read).
    out_y, out_u, out_v : ndarray, shape (H_k, W_k / 8), uint32
        The half-size planes' rows viewed as words of four samples; written.
    """
    _halve_plane(y, out_y)
    _halve_plane(u, out_u)
    _halve_plane(v, out_v)

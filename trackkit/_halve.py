"""The review tee's 2 x 2 downscale as one numba kernel that keeps the GIL (see
:func:`trackkit.video._halve_yuv420p`).

OpenCV's area resize computes the same samples (``(a + b + c + d + 2) >> 2``) but releases the GIL
for each of a frame's three planes; beside another thread running Python (the drone pass beside
the near cameras' search) each release can cost a wait of up to the switch interval (5 ms) to get
it back. At 23 us a 960x540 frame, holding the GIL instead is cheaper for everybody.
"""

from __future__ import annotations

import numpy as np
from numba import njit

__all__ = ["halve_planes"]


@njit(cache=True)
def _halve_plane(src: np.ndarray, dst: np.ndarray) -> None:
    """dst[i, j] = the rounded mean of src's 2 x 2 block at (2i, 2j); src (2H, 2W), dst (H, W) uint8."""
    h, w = dst.shape
    for i in range(h):
        top = src[2 * i]
        bottom = src[2 * i + 1]
        for j in range(w):
            total = (np.int32(top[2 * j]) + np.int32(top[2 * j + 1]) + np.int32(bottom[2 * j])
                     + np.int32(bottom[2 * j + 1]) + 2)
            dst[i, j] = total >> 2


@njit(cache=True)
def halve_planes(y: np.ndarray, u: np.ndarray, v: np.ndarray, out_y: np.ndarray, out_u: np.ndarray,
                 out_v: np.ndarray) -> None:
    """Halve three uint8 planes into their outputs (each output exactly half its plane's size)."""
    _halve_plane(y, out_y)
    _halve_plane(u, out_u)
    _halve_plane(v, out_v)

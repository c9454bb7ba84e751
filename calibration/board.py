"""Calibration boards (ChArUco and checkerboard): geometry, printable image and detection.

Board frame (ours, used everywhere in trackkit): origin at the bottom-left outer corner of the
printed board, x along the bottom edge to the right (``squares_x`` squares), y up the printed
image (``squares_y`` squares), z out of the printed face. A board lying face up on the ground with
``board_rotation_deg = [0, 0, 0]`` therefore has its x along field x, y along field y, z up.
OpenCV's board frame (origin top-left, y down, z into the board) is converted on the way in.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass
from functools import cached_property
from typing import Any

import cv2
import numpy as np

logger = logging.getLogger(__name__)

BOARD_TYPES = ("charuco", "checkerboard")
DICTIONARIES = {name[5:]: getattr(cv2.aruco, name) for name in dir(cv2.aruco) if name.startswith("DICT_")}


@dataclass(frozen=True)
class BoardDetection:
    """Board corners found in one image.

    Attributes
    ----------
    ids : ndarray, shape (N,), int
        Corner indices into ``Board.corners``.
    pixels : ndarray, shape (N, 2), pixels
        Sub-pixel corner positions in the image.
    object_points : ndarray, shape (N, 3), m
        The same corners in the board frame (z = 0).
    """

    ids: np.ndarray
    pixels: np.ndarray
    object_points: np.ndarray

    @property
    def count(self) -> int:
        return int(self.ids.size)


@dataclass(frozen=True)
class Board:
    """A planar calibration board.

    Parameters
    ----------
    type : str
        ``"charuco"`` or ``"checkerboard"``.
    squares_x, squares_y : int
        Number of squares along the board's x (width) and y (height).
    square_length : float
        Side of a square, m.
    marker_length : float
        Side of an ArUco marker, m (ChArUco only; must be smaller than ``square_length``).
    dictionary : str
        ArUco dictionary name without the ``DICT_`` prefix, e.g. ``"5X5_100"`` (ChArUco only).
    legacy_pattern : bool
        ChArUco boards with an even number of rows printed by OpenCV < 4.6 or calib.io.
    """

    type: str = "charuco"
    squares_x: int = 7
    squares_y: int = 5
    square_length: float = 0.04
    marker_length: float = 0.03
    dictionary: str = "5X5_100"
    legacy_pattern: bool = False

    def __post_init__(self) -> None:
        if self.type not in BOARD_TYPES:
            raise ValueError(f"board type: expected one of {BOARD_TYPES}, got {self.type!r}")
        for key in ("squares_x", "squares_y"):
            value = getattr(self, key)
            if not isinstance(value, (int, np.integer)) or value < 3:
                raise ValueError(f"board {key}: expected an integer >= 3, got {value!r}")
        if not (self.square_length > 0):
            raise ValueError(f"board square_length: expected > 0 m, got {self.square_length!r}")
        if self.type == "charuco":
            if not (0 < self.marker_length < self.square_length):
                raise ValueError(
                    f"board marker_length: expected 0 < marker_length < square_length ({self.square_length}), "
                    f"got {self.marker_length!r}"
                )
            if self.dictionary.upper() not in DICTIONARIES:
                raise ValueError(f"board dictionary: unknown ArUco dictionary {self.dictionary!r}; e.g. '5X5_100', '4X4_50'")
            n_markers = (self.squares_x * self.squares_y) // 2
            capacity = int(self.dictionary.upper().split("_")[-1]) if self.dictionary.upper()[0].isdigit() else 10**6
            if n_markers > capacity:
                raise ValueError(f"board dictionary: {self.dictionary!r} has {capacity} markers, the board needs {n_markers}")

    # ------------------------------------------------------------------ geometry
    @property
    def width(self) -> float:
        """Board width along x, m."""
        return self.squares_x * self.square_length

    @property
    def height(self) -> float:
        """Board height along y, m."""
        return self.squares_y * self.square_length

    @property
    def inner_shape(self) -> tuple[int, int]:
        """(columns, rows) of inner corners."""
        return self.squares_x - 1, self.squares_y - 1

    @cached_property
    def _cv_board(self) -> Any:
        dictionary = cv2.aruco.getPredefinedDictionary(DICTIONARIES[self.dictionary.upper()])
        board = cv2.aruco.CharucoBoard((self.squares_x, self.squares_y), self.square_length, self.marker_length, dictionary)
        board.setLegacyPattern(self.legacy_pattern)
        return board

    @cached_property
    def _cv_corners(self) -> np.ndarray:
        """Inner corners in OpenCV's board frame, (N, 3), row-major from the top-left."""
        if self.type == "charuco":
            return np.asarray(self._cv_board.getChessboardCorners(), dtype=np.float64).reshape(-1, 3)
        cols, rows = self.inner_shape
        gx, gy = np.meshgrid(np.arange(1, cols + 1), np.arange(1, rows + 1))
        return np.stack([gx.ravel(), gy.ravel(), np.zeros(gx.size)], axis=1) * self.square_length

    @cached_property
    def corners(self) -> np.ndarray:
        """(N, 3) inner corners in our board frame, m (z = 0)."""
        return cv_to_board(self._cv_corners, self.height)

    # ------------------------------------------------------------------ image
    def image(self, pixels_per_square: int = 100, margin_squares: float = 0.5) -> tuple[np.ndarray, float]:
        """Printable grey image of the board with a white margin.

        Returns
        -------
        image : ndarray, shape (H, W), uint8
        margin_px : float
            Width of the white margin, pixels; the board's OpenCV origin (top-left outer corner)
            is at image coordinate ``(margin_px - 0.5, margin_px - 0.5)`` (pixel-centre convention).
        """
        pps = int(pixels_per_square)
        if pps < 10:
            raise ValueError(f"pixels_per_square: expected >= 10, got {pixels_per_square}")
        w, h = self.squares_x * pps, self.squares_y * pps
        if self.type == "charuco":
            board = self._cv_board.generateImage((w, h), marginSize=0, borderBits=1)
        else:
            iy, ix = np.mgrid[0:h, 0:w] // pps
            board = np.where((ix + iy) % 2 == 0, 0, 255).astype(np.uint8)
        margin = int(round(margin_squares * pps))
        image = cv2.copyMakeBorder(board, margin, margin, margin, margin, cv2.BORDER_CONSTANT, value=255)
        return image, float(margin)

    # ------------------------------------------------------------------ detection
    def detect(self, image: np.ndarray, min_corners: int = 6) -> BoardDetection | None:
        """Find the board's inner corners in a grey (or BGR) image.

        Returns
        -------
        BoardDetection or None
            None when fewer than ``min_corners`` corners are found (ChArUco) or the full
            checkerboard is not found.
        """
        gray = _to_gray(image)
        if self.type == "charuco":
            detector = _charuco_detector(self)
            corners, ids, _, _ = detector.detectBoard(gray)
            if ids is None or corners is None or len(ids) < min_corners:
                return None
            ids = np.asarray(ids, dtype=np.int64).ravel()
            pixels = np.asarray(corners, dtype=np.float64).reshape(-1, 2)
        else:
            found, corners = cv2.findChessboardCornersSB(
                gray, self.inner_shape, flags=cv2.CALIB_CB_EXHAUSTIVE | cv2.CALIB_CB_ACCURACY
            )
            if not found or corners is None:
                return None
            pixels = np.asarray(corners, dtype=np.float64).reshape(-1, 2)
            ids = _checkerboard_ids(pixels, self.inner_shape)
        return BoardDetection(ids=ids, pixels=pixels, object_points=self.corners[ids])


def cv_to_board(points: np.ndarray, board_height: float) -> np.ndarray:
    """OpenCV board coordinates (x right, y down, z into the board) -> ours (y up, z out), (N, 3) m."""
    points = np.asarray(points, dtype=np.float64)
    return np.stack([points[:, 0], board_height - points[:, 1], -points[:, 2]], axis=1)


def board_to_cv(points: np.ndarray, board_height: float) -> np.ndarray:
    """Inverse of :func:`cv_to_board` (the map is its own inverse up to the offset)."""
    return cv_to_board(points, board_height)


def _to_gray(image: np.ndarray) -> np.ndarray:
    image = np.asarray(image)
    if image.ndim == 3:
        return cv2.cvtColor(image, cv2.COLOR_BGR2GRAY)
    if image.ndim != 2:
        raise ValueError(f"image: expected (H, W) or (H, W, 3), got shape {image.shape}")
    return image if image.dtype == np.uint8 else np.clip(image, 0, 255).astype(np.uint8)


_DETECTORS: dict[Board, Any] = {}


def _charuco_detector(board: Board) -> Any:
    detector = _DETECTORS.get(board)
    if detector is None:
        params = cv2.aruco.DetectorParameters()
        params.cornerRefinementMethod = cv2.aruco.CORNER_REFINE_SUBPIX
        charuco_params = cv2.aruco.CharucoParameters()
        charuco_params.minMarkers = 1
        detector = cv2.aruco.CharucoDetector(board._cv_board, charuco_params, params)
        _DETECTORS[board] = detector
    return detector


def _checkerboard_ids(pixels: np.ndarray, inner_shape: tuple[int, int]) -> np.ndarray:
    """Corner ids of a full checkerboard detection.

    A checkerboard is symmetric: OpenCV may return the corners starting from either end. The
    ordering is fixed so that the first corner is the one nearest the image's top-left, which
    makes the board frame consistent between views of a camera (not between cameras).
    """
    n = inner_shape[0] * inner_shape[1]
    ids = np.arange(n)
    if np.sum(pixels[0]) > np.sum(pixels[-1]):
        ids = ids[::-1]
    return ids

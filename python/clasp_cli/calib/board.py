"""ChArUco boards (OpenCV's current API): what a board is, its printable image, and finding
its corners in a camera image.

Board frame (OpenCV's): origin at the chessboard's outer corner at the image's top left, x
along the image columns, y down the rows, z into the board (away from a viewer facing it).
Corner k lies at `board.getChessboardCorners()[k]`.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from ..config import fail, number, read_yaml_mapping, text, unknown_keys
from ..errors import InputError

DICTIONARIES = ("DICT_4X4_50", "DICT_4X4_100", "DICT_5X5_50", "DICT_5X5_100", "DICT_6X6_250", "DICT_ARUCO_ORIGINAL")


@dataclass(frozen=True)
class BoardSpec:
    squares_x: int
    squares_y: int
    square_mm: float
    marker_mm: float
    dictionary: str = "DICT_5X5_100"
    legacy_pattern: bool = False  # boards with an even number of rows printed before OpenCV 4.6

    @property
    def square_m(self) -> float:
        return self.square_mm / 1000

    @property
    def size_m(self) -> tuple[float, float]:
        return self.squares_x * self.square_m, self.squares_y * self.square_m

    @property
    def n_corners(self) -> int:
        return (self.squares_x - 1) * (self.squares_y - 1)

    def cv_board(self):
        import cv2

        aruco = cv2.aruco
        board = aruco.CharucoBoard(
            (self.squares_x, self.squares_y),
            self.square_m,
            self.marker_mm / 1000,
            aruco.getPredefinedDictionary(getattr(aruco, self.dictionary)),
        )
        board.setLegacyPattern(self.legacy_pattern)
        return board

    def corners_board(self) -> np.ndarray:
        """(n_corners, 3) chessboard corners in the board frame, metres."""
        return np.asarray(self.cv_board().getChessboardCorners(), float).reshape(-1, 3)

    def image(self, px_per_square: int, margin_squares: float = 0.5) -> np.ndarray:
        """The printable board (grey, uint8) with a white margin; the board's outer edge lies
        `margin_squares` squares inside the image on every side."""
        margin = int(round(margin_squares * px_per_square))
        w, h = self.squares_x * px_per_square + 2 * margin, self.squares_y * px_per_square + 2 * margin
        return self.cv_board().generateImage((w, h), marginSize=margin, borderBits=1)


BOARD_KEYS = ("squares_x", "squares_y", "square_mm", "marker_mm", "dictionary", "legacy_pattern")


def board_from_mapping(path: Path, where: str, doc: dict) -> BoardSpec:
    """A board from its keys (a board file's top level, or a `board:` entry elsewhere)."""
    unknown_keys(path, where, doc, BOARD_KEYS)
    sx, sy = (int(number(path, where, doc, k, low=3, high=64)) for k in ("squares_x", "squares_y"))
    square = number(path, where, doc, "square_mm", low=1)
    marker = number(path, where, doc, "marker_mm", low=0.5)
    if marker >= square:
        raise fail(path, where, "marker_mm must be smaller than square_mm")
    legacy = doc.get("legacy_pattern", False)
    if not isinstance(legacy, bool):
        raise fail(path, where, "'legacy_pattern' must be true or false")
    return BoardSpec(sx, sy, square, marker, text(path, where, doc, "dictionary", DICTIONARIES), legacy)


def load_board(path: Path) -> BoardSpec:
    return board_from_mapping(path, "top level", read_yaml_mapping(path, "board file"))


def board_doc(board: BoardSpec) -> dict:
    return asdict(board)


@dataclass(frozen=True)
class BoardView:
    ids: np.ndarray  # (n,) corner indices
    corners_px: np.ndarray  # (n, 2) subpixel image positions (OpenCV: pixel centres at integers)


class BoardDetector:
    def __init__(self, board: BoardSpec):
        import cv2

        self.board = board
        markers = cv2.aruco.DetectorParameters()
        # small, oblique markers (a board on the gripper seen from the platform, 1-2 m away):
        # accept short perimeters, try fine thresholding windows, read bits from more pixels
        markers.minMarkerPerimeterRate = 0.01
        markers.adaptiveThreshWinSizeMin, markers.adaptiveThreshWinSizeMax, markers.adaptiveThreshWinSizeStep = 3, 23, 4
        markers.perspectiveRemovePixelPerCell, markers.perspectiveRemoveIgnoredMarginPerCell = 8, 0.2
        self._detector = cv2.aruco.CharucoDetector(board.cv_board(), cv2.aruco.CharucoParameters(), markers)

    def detect(self, image: np.ndarray) -> BoardView:
        import cv2

        if image.ndim == 3:
            image = cv2.cvtColor(image, cv2.COLOR_RGB2GRAY)
        if image.dtype != np.uint8:
            raise InputError("board detection needs an 8-bit image")
        corners, ids, _, _ = self._detector.detectBoard(image)
        if ids is None or len(ids) == 0:
            return BoardView(np.zeros(0, int), np.zeros((0, 2)))
        return BoardView(ids.reshape(-1).astype(int), corners.reshape(-1, 2).astype(float))

"""Calibration boards: a ChArUco board or a plain checkerboard, as JSON, as OpenCV's board, as a
printed image, and found in a camera image.

The board's frame is OpenCV's: the origin at the board's top-left outer corner, x along its
columns, y along its rows (down the printed page), z into the board; the inner corners lie at
z = 0, ``square_mm`` apart, first along x. A ChArUco corner's id is OpenCV's (row-major over the
inner corners); a checkerboard's corners are numbered the same way, and seen all at once or not.

JSON::

    {"kind": "charuco" | "checkerboard", "squares": [columns, rows], "square_mm": 25.0,
     "marker_mm": 18.0, "dictionary": "DICT_5X5_100", "legacy": false}
    (marker_mm, dictionary and legacy: ChArUco only; legacy: the layout OpenCV before 4.6 printed,
    whose first square is white where the rows are even)
"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass
from pathlib import Path

import cv2
import numpy as np

KINDS = ("charuco", "checkerboard")


class BoardError(ValueError):
    pass


def _is_number(value, kinds) -> bool:
    """Whether a JSON value is a number of ``kinds`` (not text, not true or false)."""
    return isinstance(value, kinds) and not isinstance(value, bool)


@dataclass(frozen=True)
class Board:
    kind: str = "charuco"
    squares: tuple[int, int] = (8, 6)           # columns, rows of squares
    square_mm: float = 25.0
    marker_mm: float = 18.0
    dictionary: str = "DICT_5X5_100"
    legacy: bool = False

    def __post_init__(self):
        if self.kind not in KINDS:
            raise BoardError(f"board kind '{self.kind}' is not one of {', '.join(KINDS)}")
        cols, rows = self.squares
        if cols < 3 or rows < 3:
            raise BoardError(f"a board of {cols}x{rows} squares has too few inner corners (at least 3x3 squares)")
        if not self.square_mm > 0:
            raise BoardError(f"square_mm {self.square_mm} must be positive")
        if self.kind == "checkerboard" and cols == rows:
            raise BoardError(f"a checkerboard of {cols}x{rows} squares reads the same turned a quarter turn: "
                             "give it a different number of columns and rows")
        if self.kind == "charuco":
            if not 0 < self.marker_mm < self.square_mm:
                raise BoardError(f"marker_mm {self.marker_mm} must lie between 0 and square_mm {self.square_mm}")
            if not hasattr(cv2.aruco, self.dictionary):
                raise BoardError(f"'{self.dictionary}' is not an ArUco dictionary of OpenCV (e.g. DICT_5X5_100)")
            needed = cols * rows // 2
            size = int(self.dictionary.rsplit("_", 1)[-1]) if self.dictionary.rsplit("_", 1)[-1].isdigit() else needed
            if size < needed:
                raise BoardError(f"{self.dictionary} has {size} markers, a {cols}x{rows} board needs {needed}")

    @property
    def size_mm(self) -> tuple[float, float]:
        return self.squares[0] * self.square_mm, self.squares[1] * self.square_mm

    @property
    def corner_count(self) -> int:
        return (self.squares[0] - 1) * (self.squares[1] - 1)

    def corners(self) -> np.ndarray:
        """The inner corners [N, 3] (mm, board frame), by id."""
        cols, rows = self.squares
        ys, xs = np.mgrid[1:rows, 1:cols]
        xy = np.stack([xs.ravel(), ys.ravel()], axis=1) * self.square_mm
        return np.concatenate([xy, np.zeros((len(xy), 1))], axis=1)

    def to_json(self) -> dict:
        out = asdict(self)
        out["squares"] = list(self.squares)
        if self.kind == "checkerboard":
            del out["marker_mm"], out["dictionary"], out["legacy"]
        return out

    @classmethod
    def from_json(cls, d: dict, where: str = "board") -> "Board":
        if not isinstance(d, dict):
            raise BoardError(f"{where}: a board is a JSON object, not {type(d).__name__}")
        unknown = set(d) - {"kind", "squares", "square_mm", "marker_mm", "dictionary", "legacy"}
        if unknown:
            raise BoardError(f"{where}: unknown board fields {sorted(unknown)}")
        try:
            squares = tuple(d.get("squares", (8, 6)))
            if len(squares) != 2 or not all(_is_number(v, int) for v in squares):
                raise ValueError(f"squares is [columns, rows], two whole numbers, not {d['squares']!r}")
            for key in ("square_mm", "marker_mm"):
                if key in d and not _is_number(d[key], (int, float)):
                    raise ValueError(f"{key} {d[key]!r} is not a number")
            legacy = d.get("legacy", False)
            if not isinstance(legacy, bool):
                raise ValueError(f"legacy is true or false, not {legacy!r}")
            return cls(str(d.get("kind", "charuco")), squares, float(d.get("square_mm", 25.0)),
                       float(d.get("marker_mm", 18.0)), str(d.get("dictionary", "DICT_5X5_100")), legacy)
        except BoardError as e:
            raise BoardError(f"{where}: {e}") from None
        except (TypeError, ValueError) as e:
            raise BoardError(f"{where}: {e}") from None

    @classmethod
    def read(cls, path) -> "Board":
        path = Path(path)
        try:
            return cls.from_json(json.loads(path.read_text()), str(path))
        except OSError as e:
            raise BoardError(f"{path}: cannot read the board file: {e}") from None
        except json.JSONDecodeError as e:
            raise BoardError(f"{path}: line {e.lineno}: not JSON: {e.msg}") from None

    # ------------------------------------------------------------------ OpenCV

    def charuco(self):
        d = cv2.aruco.getPredefinedDictionary(getattr(cv2.aruco, self.dictionary))
        board = cv2.aruco.CharucoBoard(self.squares, self.square_mm, self.marker_mm, d)
        board.setLegacyPattern(self.legacy)
        return board

    def image(self, px_per_mm: float) -> np.ndarray:
        """The printed board, uint8, [rows * square, columns * square] pixels at this resolution."""
        w, h = (int(round(s * px_per_mm)) for s in self.size_mm)
        if self.kind == "charuco":
            return self.charuco().generateImage((w, h), marginSize=0, borderBits=1)
        cols, rows = self.squares
        cells = ((np.add.outer(np.arange(rows), np.arange(cols)) % 2) * 255).astype(np.uint8)
        return cv2.resize(255 - cells, (w, h), interpolation=cv2.INTER_NEAREST)

    @property
    def margin_mm(self) -> float:
        """The white margin round a printed board: half a square."""
        return self.square_mm / 2

    def printed(self, px_per_mm: float) -> np.ndarray:
        """The board as printed: ``image`` inside its white margin."""
        pad = int(round(self.margin_mm * px_per_mm))
        return cv2.copyMakeBorder(self.image(px_per_mm), pad, pad, pad, pad, cv2.BORDER_CONSTANT, value=255)

    def detect(self, image: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The board's inner corners found in a grey image: (ids [n] int, pixels [n, 2] float64),
        sub-pixel; empty where it is not seen."""
        grey = image if image.ndim == 2 else cv2.cvtColor(image, cv2.COLOR_RGB2GRAY)
        if self.kind == "charuco":
            corners, ids, _, _ = cv2.aruco.CharucoDetector(self.charuco()).detectBoard(grey)
            if ids is None or len(ids) == 0:
                return np.zeros(0, int), np.zeros((0, 2))
            return ids.ravel().astype(int), corners.reshape(-1, 2).astype(np.float64)
        cols, rows = self.squares
        found, corners = cv2.findChessboardCornersSB(grey, (cols - 1, rows - 1), flags=cv2.CALIB_CB_ACCURACY)
        if not found:
            return np.zeros(0, int), np.zeros((0, 2))
        px = corners.reshape(-1, 2).astype(np.float64)
        # a checkerboard reads the same turned half a turn: number its corners from the one at the
        # top left of the image, as every camera of an upright rig sees it
        if (px[-1] - px[0]).sum() < 0:
            px = px[::-1].copy()
        return np.arange(self.corner_count), px

"""The ChArUco board: its geometry (shared by detection, calibration and rendering) and its
printable image.

OpenCV's board frame (>= 4.7): origin at the outer corner of the top-left square, x along the
``squares_x`` columns, y along the ``squares_y`` rows (down the printed page), z = x cross y,
into the board. ChArUco corner ``id`` sits where the four squares of inner row
``id // (squares_x - 1)`` and column ``id % (squares_x - 1)`` meet, so corner 0 is at
(square, square, 0), not at the origin.
"""

from __future__ import annotations

import math
import struct
import zlib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

# OpenCV's predefined ArUco dictionaries by name (``cv2.aruco.DICT_<name>``); checked against
# cv2 only when the board is made, so the spec stays importable without OpenCV.
DICTIONARY_PREFIXES = ("DICT_4X4_", "DICT_5X5_", "DICT_6X6_", "DICT_7X7_")
DICTIONARY_SIZES = ("50", "100", "250", "1000")
SPECIAL_DICTIONARIES = ("DICT_ARUCO_ORIGINAL", "DICT_ARUCO_MIP_36H12") + tuple(
    f"DICT_APRILTAG_{name}" for name in ("16H5", "25H9", "36H10", "36H11")
)


@dataclass(frozen=True)
class CharucoBoardSpec:
    """A ChArUco board: squares across and down, their sides in metres, the marker dictionary.

    The default (7 x 5 squares of 40 mm, 30 mm markers, 0.28 x 0.20 m) fits on A4 landscape.
    """

    squares_x: int = 7
    squares_y: int = 5
    square_length: float = 0.04  # metres, as printed (measure the print)
    marker_length: float = 0.03  # metres
    dictionary: str = "DICT_5X5_100"

    def __post_init__(self) -> None:
        for name in ("squares_x", "squares_y"):
            value = getattr(self, name)
            if not isinstance(value, int) or isinstance(value, bool) or value < 3:
                raise ValueError(f"board.{name} must be an integer >= 3, got {value!r}")
        for name in ("square_length", "marker_length"):
            value = getattr(self, name)
            if not (isinstance(value, int | float) and math.isfinite(value) and value > 0):
                raise ValueError(f"board.{name} must be a positive number of metres, got {value!r}")
            object.__setattr__(self, name, float(value))
        if not self.marker_length < self.square_length:
            raise ValueError(
                f"board.marker_length ({self.marker_length}) must be smaller than "
                f"board.square_length ({self.square_length})"
            )
        if not _known_dictionary(self.dictionary):
            raise ValueError(
                f"board.dictionary {self.dictionary!r} is not an OpenCV ArUco dictionary "
                f"(e.g. DICT_5X5_100, DICT_4X4_50, DICT_APRILTAG_36H11)"
            )
        markers = (self.squares_x * self.squares_y) // 2
        capacity = _dictionary_capacity(self.dictionary)
        if capacity is not None and markers > capacity:
            raise ValueError(
                f"board: {self.squares_x} x {self.squares_y} squares need {markers} markers, "
                f"more than {self.dictionary} has ({capacity})"
            )

    @property
    def size(self) -> tuple[float, float]:
        """(width along x, height along y) of the squares area in metres."""
        return self.squares_x * self.square_length, self.squares_y * self.square_length

    @property
    def corner_count(self) -> int:
        return (self.squares_x - 1) * (self.squares_y - 1)

    def corner_positions(self, ids: np.ndarray | None = None) -> np.ndarray:
        """(n, 3) board-frame positions (metres) of ChArUco corners ``ids`` (default: all)."""
        ids = np.arange(self.corner_count) if ids is None else np.asarray(ids, dtype=np.int64)
        if ids.size and (ids.min() < 0 or ids.max() >= self.corner_count):
            bad = ids[(ids < 0) | (ids >= self.corner_count)]
            raise ValueError(
                f"ChArUco corner id {int(bad[0])} is not on this board (ids 0 to "
                f"{self.corner_count - 1})"
            )
        columns, rows = ids % (self.squares_x - 1), ids // (self.squares_x - 1)
        xy = np.stack([columns + 1, rows + 1], axis=-1) * self.square_length
        return np.concatenate([xy, np.zeros((len(ids), 1))], axis=-1)

    def make_board(self) -> Any:
        """The ``cv2.aruco.CharucoBoard`` (imports OpenCV)."""
        import cv2

        dictionary = cv2.aruco.getPredefinedDictionary(getattr(cv2.aruco, self.dictionary))
        return cv2.aruco.CharucoBoard(
            (self.squares_x, self.squares_y), self.square_length, self.marker_length, dictionary
        )

    @classmethod
    def from_toml(cls, path: str | Path) -> CharucoBoardSpec:
        """Load from a TOML file: the keys at top level or in a ``[board]`` table."""
        import tomllib

        from forehand.settings import SettingsError, from_mapping

        path = Path(path)
        try:
            document = tomllib.loads(path.read_text(encoding="utf-8"))
        except FileNotFoundError:
            raise FileNotFoundError(f"{path}: board file not found") from None
        except tomllib.TOMLDecodeError as error:
            raise SettingsError(f"{path}: {error}") from None
        table = document.get("board", document)
        try:
            return from_mapping(cls, table, "board.")
        except SettingsError as error:
            raise SettingsError(f"{path}: {error}") from None


def _known_dictionary(name: object) -> bool:
    if not isinstance(name, str):
        return False
    if name in SPECIAL_DICTIONARIES:
        return True
    return any(name == prefix + size for prefix in DICTIONARY_PREFIXES for size in DICTIONARY_SIZES)


def _dictionary_capacity(name: str) -> int | None:
    if name.startswith(DICTIONARY_PREFIXES):
        return int(name.rsplit("_", 1)[1])
    return None  # the special dictionaries: OpenCV checks when the board is made


def board_image(spec: CharucoBoardSpec, dpi: float = 300.0, margin: float = 0.01) -> np.ndarray:
    """(H, W) uint8 image of the board at ``dpi`` with a white ``margin`` (metres) around the
    squares, so that printed at that resolution the squares have ``spec.square_length``."""
    if not (math.isfinite(dpi) and 50 <= dpi <= 2400):
        raise ValueError(f"dpi must be in [50, 2400], got {dpi}")
    if not (math.isfinite(margin) and margin >= 0):
        raise ValueError(f"margin must be a non-negative number of metres, got {margin}")
    pixels_per_metre = dpi / 0.0254
    width, height = spec.size
    margin_px = int(round(margin * pixels_per_metre))
    size = (
        int(round(width * pixels_per_metre)) + 2 * margin_px,
        int(round(height * pixels_per_metre)) + 2 * margin_px,
    )
    return spec.make_board().generateImage(size, marginSize=margin_px, borderBits=1)


def png_with_dpi(image: np.ndarray, dpi: float) -> bytes:
    """PNG bytes of ``image`` with a pHYs chunk, so printing software keeps the scale."""
    import cv2

    ok, encoded = cv2.imencode(".png", image)
    if not ok:
        raise ValueError("could not encode the board image as PNG")
    data = encoded.tobytes()
    per_metre = int(round(dpi / 0.0254))
    payload = struct.pack(">IIB", per_metre, per_metre, 1)  # unit 1: metre
    chunk = struct.pack(">I", len(payload)) + b"pHYs" + payload
    chunk += struct.pack(">I", zlib.crc32(b"pHYs" + payload) & 0xFFFFFFFF)
    header_end = 8 + 8 + 13 + 4  # signature, then the IHDR chunk (length, type, 13 bytes, CRC)
    return data[:header_end] + chunk + data[header_end:]

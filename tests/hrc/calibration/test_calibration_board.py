"""The ChArUco board spec, its printable image and sub-pixel corner detection."""

from __future__ import annotations

import io

import numpy as np
import pytest

cv2 = pytest.importorskip("cv2")

from forehand.hrc.calibration.board import CharucoBoardSpec, board_image, png_with_dpi  # noqa: E402
from forehand.hrc.calibration.detect import detect_corners  # noqa: E402
from forehand.settings import SettingsError  # noqa: E402


def test_corner_positions_match_opencv():
    """corner_positions (pure numpy) equals OpenCV's getChessboardCorners, id for id."""
    spec = CharucoBoardSpec(squares_x=6, squares_y=4, square_length=0.05, marker_length=0.035)
    expected = spec.make_board().getChessboardCorners()
    np.testing.assert_allclose(spec.corner_positions(), expected, atol=1e-7)
    np.testing.assert_allclose(spec.corner_positions([0])[0], [0.05, 0.05, 0.0])


@pytest.mark.parametrize(
    ("changes", "message"),
    [
        ({"squares_x": 2}, "board.squares_x must be an integer >= 3"),
        ({"square_length": -0.01}, "board.square_length must be a positive"),
        ({"marker_length": 0.05}, "board.marker_length (0.05) must be smaller"),
        ({"dictionary": "DICT_5X5_99"}, "board.dictionary 'DICT_5X5_99' is not"),
        ({"squares_x": 12, "squares_y": 10}, "need 60 markers, more than DICT_4X4_50 has (50)"),
    ],
)
def test_bad_spec_names_the_field(changes, message):
    """An invalid board spec is refused with the field and the reason."""
    values = {"dictionary": "DICT_4X4_50", **changes}
    with pytest.raises(ValueError) as error:
        CharucoBoardSpec(**values)
    assert message in str(error.value)


def test_unknown_corner_id_is_refused():
    """A corner id beyond the board's is refused, naming the valid range."""
    with pytest.raises(ValueError, match="corner id 24 is not on this board \\(ids 0 to 23\\)"):
        CharucoBoardSpec().corner_positions([3, 24])


def test_spec_from_toml(tmp_path):
    """A [board] table loads; an unknown key is refused by its dotted name and the file."""
    good = tmp_path / "board.toml"
    good.write_text("[board]\nsquares_x = 9\nsquare_length = 0.03\nmarker_length = 0.022\n")
    assert CharucoBoardSpec.from_toml(good) == CharucoBoardSpec(9, 5, 0.03, 0.022)
    bad = tmp_path / "bad.toml"
    bad.write_text("squares = 9\n")
    with pytest.raises(SettingsError, match=r"bad.toml: board.squares: unknown key"):
        CharucoBoardSpec.from_toml(bad)


def test_board_image_prints_to_scale():
    """At 300 dpi the squares area plus margins has the board's size in pixels, and every
    corner is detected (after refinement) where the geometry puts it."""
    spec = CharucoBoardSpec()
    image = board_image(spec, dpi=300, margin=0.01)
    ppm = 300 / 0.0254
    assert image.shape == (
        round(0.20 * ppm) + 2 * round(0.01 * ppm),
        round(0.28 * ppm) + 2 * round(0.01 * ppm),
    )
    small = cv2.resize(image, None, fx=0.25, fy=0.25, interpolation=cv2.INTER_AREA)
    detection = detect_corners(small, spec)
    assert detection.count == spec.corner_count
    expected = (spec.corner_positions(detection.ids)[:, :2] + 0.01) * ppm * 0.25 - 0.5
    assert np.abs(detection.pixels - expected).max() < 0.3


def test_png_carries_the_dpi():
    """The PNG's pHYs chunk gives the print resolution (read back by Pillow)."""
    PIL = pytest.importorskip("PIL.Image")
    data = png_with_dpi(np.full((20, 30), 255, np.uint8), 300)
    with PIL.open(io.BytesIO(data)) as png:
        assert png.size == (30, 20)
        assert png.info["dpi"] == pytest.approx((300, 300), abs=0.05)


def test_blank_image_has_no_corners():
    """Detection on an image without a board returns zero corners rather than failing."""
    detection = detect_corners(np.full((48, 64), 128, np.uint8), CharucoBoardSpec(), "blank.png")
    assert detection.count == 0 and detection.pixels.shape == (0, 2)
    assert detection.image_size == (64, 48)

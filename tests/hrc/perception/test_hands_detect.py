"""``forehand hands detect`` on two real photographs (labelled by hand), a render, and bad input.

The photographs come out of the ultralytics wheel (``real_photos``). What is in them, read off
the images by eye (pixel boxes x0, y0, x1, y1 around each visible hand, fingers included):

* ``zidane.jpg`` (1280 x 720): one hand, Zidane's pointing hand, x 945-1160, y 400-495. His
  left: his body faces right, the arm comes from behind his chest (the far shoulder; his right
  arm hangs at the image's left edge) and we see the hand's palm side. Ancelotti's hands are
  out of the frame.
* ``bus.jpg`` (810 x 1080): three hands. The man in the black coat: his left hand on his
  right shoulder (x 232-290, y 498-545; the arm crosses from the image's right) and his right
  hand holding a phone (x 252-292, y 638-690); the person cut off at the left edge: one hand
  hanging (x 40-85, y 730-820), whose side is not labelled (which way that person faces cannot
  be told). Not counted: the man in the beige coat (arms crossed, hands inside the sleeves)
  and the fingertips of the person at the right edge (x 720-745, y 540-565, the hand in the
  sleeve).
"""

from __future__ import annotations

import contextlib
import io
import json

import numpy as np
import pytest
from real_photos import sample_photos

from forehand.cli.main import main
from forehand.hrc.perception.hand_models import model_status

cv2 = pytest.importorskip("cv2", reason="forehand hands detect needs OpenCV (the cell extra)")
needs_models = pytest.mark.skipif(
    not all(s.verified for s in model_status()),
    reason="hand models not installed: run forehand models install",
)
ZIDANE_HAND = (945, 400, 1160, 495)
CHEST_HAND, PHONE_HAND, EDGE_HAND = (232, 498, 290, 545), (252, 638, 292, 690), (40, 730, 85, 820)


def detect(*args: str) -> tuple[int, str, str]:
    """Exit status, stdout and stderr of ``forehand hands detect ARGS``."""
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main(["hands", "detect", *args])
    return code, out.getvalue(), err.getvalue()


def inside(points, box) -> bool:
    points = np.asarray(points, dtype=float).reshape(-1, 2)
    x0, y0, x1, y1 = box
    return bool(((points >= [x0, y0]) & (points <= [x1, y1])).all())


@pytest.fixture(scope="module")
def photos():
    return sample_photos()


@pytest.fixture(scope="module")
def found(photos):
    """The JSON document for both photos with 3 x 3 tiles, by image name."""
    if not all(s.verified for s in model_status()):
        pytest.skip("hand models not installed: run forehand models install")
    code, out, err = detect(str(photos["zidane.jpg"]), str(photos["bus.jpg"]), "--tiles", "3x3",
                            "--json")  # fmt: skip
    assert code == 0, err
    document = json.loads(out)
    assert document["tiles"] == [3, 3] and document["workcell"] is None
    return {r["image"].rsplit("/", 1)[-1]: r for r in document["images"]}


def test_zidane_one_pointing_left_hand(found):
    """One hand, every landmark on it, the index fingertip at its tip, his left hand."""
    result = found["zidane.jpg"]
    assert (result["width"], result["height"]) == (1280, 720)
    (hand,) = result["hands"]
    assert inside(hand["landmarks"], ZIDANE_HAND) and inside(hand["palm_box"], ZIDANE_HAND)
    assert np.linalg.norm(np.subtract(hand["landmarks"][8], (1147, 414))) < 15  # index tip
    assert hand["hand"] == "left" and hand["mediapipe_label"] == "Right"
    assert hand["hand_score"] > 0.8 and hand["presence"] > 0.9
    assert len(hand["landmarks"]) == 21 and all(len(p) == 2 for p in hand["landmarks"])


def test_bus_three_hands_where_they_are_no_other(found):
    """Exactly the three visible hands, each whole inside its box; the black coat's left hand
    on his shoulder and right hand with the phone told apart."""
    hands = found["bus.jpg"]["hands"]
    assert len(hands) == 3
    by_box = {}
    for box in (CHEST_HAND, PHONE_HAND, EDGE_HAND):
        (hand,) = [h for h in hands if inside(h["palm_centre"], box)]
        assert inside(hand["landmarks"], box), (box, hand["landmarks"])
        by_box[box] = hand
    assert by_box[CHEST_HAND]["hand"] == "left" and by_box[PHONE_HAND]["hand"] == "right"
    assert all(h["presence"] >= 0.5 and h["palm_score"] >= 0.5 for h in hands)


@needs_models
def test_bus_needs_tiles_and_says_so(photos):
    """The whole image alone (MediaPipe's one 192 x 192 view) finds none of bus.jpg's hands of
    about 30 pixels; the text says to tile."""
    code, out, _ = detect(str(photos["bus.jpg"]))
    assert code == 0
    assert "bus.jpg (810x1080): 0 hands" in out and "try --tiles 3x3" in out


@needs_models
def test_draw_writes_a_png_and_never_overwrites_without_asking(photos, tmp_path):
    """The PNG is the photo with drawing on the hand only; a second run is refused (one line,
    exit 2, the file kept) until --overwrite."""
    drawing = tmp_path / "zidane-hands.png"
    code, out, _ = detect(str(photos["zidane.jpg"]), "--draw", str(drawing))
    assert code == 0 and f"drawn: {drawing}" in out
    drawn = cv2.imread(str(drawing))
    original = cv2.imread(str(photos["zidane.jpg"]))
    assert drawn.shape == original.shape
    changed = np.argwhere(np.abs(drawn.astype(int) - original).max(axis=2) > 60)
    assert len(changed) > 200
    x0, y0, x1, y1 = ZIDANE_HAND
    assert inside(changed[:, ::-1], (x0, y0 - 40, x1, y1))  # the label goes above the box
    stamp = drawing.stat().st_mtime_ns
    code, _, err = detect(str(photos["zidane.jpg"]), "--draw", str(drawing))
    assert code == 2 and drawing.stat().st_mtime_ns == stamp
    assert err.strip() == (f"forehand hands: error: --draw {drawing}: exists; pass --overwrite "
                           "to replace it")  # fmt: skip
    assert detect(str(photos["zidane.jpg"]), "--draw", str(drawing), "--overwrite")[0] == 0


def _workcell_toml(tmp_path, width: int, height: int):
    from forehand.hrc.cell.camera import CameraConfig
    from forehand.hrc.cell.workcell import Workcell

    workcell = Workcell(camera=CameraConfig(width=width, height=height))
    path = tmp_path / f"cell_{width}x{height}.toml"
    path.write_text(workcell.to_toml())
    return workcell, path


@needs_models
def test_workcell_positions_lie_on_the_palm_ray(photos, tmp_path):
    """With a workcell whose camera is the photo's size, each palm gets a table position that
    the camera projects back onto the palm centre, at or above the table."""
    workcell, toml = _workcell_toml(tmp_path, 1280, 720)
    code, out, err = detect(str(photos["zidane.jpg"]), "--workcell", str(toml), "--json")
    assert code == 0, err
    document = json.loads(out)
    assert document["workcell"]["path"] == str(toml)
    assert document["workcell"]["calibrated"] is False
    (hand,) = document["images"][0]["hands"]
    table = hand["table"]
    xyz = np.array([table["x"], table["y"], table["z"]])
    pixel = workcell.make_camera().project(xyz)
    assert np.linalg.norm(pixel - hand["palm_centre"]) < 0.5
    assert table["height"] == table["z"] and table["z"] >= 0.03 - 1e-9
    if table["method"] == "table plane":
        assert table["z"] == pytest.approx(0.03)


@needs_models
def test_workcell_of_another_size_is_refused(photos, tmp_path):
    _, toml = _workcell_toml(tmp_path, 640, 480)
    code, _, err = detect(str(photos["zidane.jpg"]), "--workcell", str(toml))
    assert code == 2
    assert err.strip() == (f"forehand hands: error: {photos['zidane.jpg']}: 1280x720 but the "
                           f"camera of {toml} is 640x480: calibrate at this resolution or "
                           "capture at that one")  # fmt: skip


@needs_models
def test_a_rendered_cell_gives_both_hands_on_the_table(tmp_path):
    """A render of the simulated cell (both palms on the table, 640 x 480) through its own
    workcell: the tiles come from the camera (3 x 3), the person's left and right hand are
    told apart and each lies within 3 cm of its true palm centre."""
    pytest.importorskip("mujoco")
    from forehand.hrc.sim.scene import HandPose, SimScene

    workcell, toml = _workcell_toml(tmp_path, 640, 480)
    truth = np.array([[-0.25, -0.15, 0.03], [0.2, -0.1, 0.03]])  # left, right palm centres
    with SimScene(workcell) as scene:
        scene.set_hands(HandPose(tuple(truth[0])), HandPose(tuple(truth[1])))
        frame = scene.render()
    image = tmp_path / "cell.png"
    cv2.imwrite(str(image), frame[:, :, ::-1])
    code, out, err = detect(str(image), "--workcell", str(toml), "--json")
    assert code == 0, err
    document = json.loads(out)
    assert document["tiles"] == [3, 3]
    hands = sorted(document["images"][0]["hands"], key=lambda h: h["hand"])
    assert [h["hand"] for h in hands] == ["left", "right"]
    for hand, true in zip(hands, truth):
        where = np.array([hand["table"]["x"], hand["table"]["y"], hand["table"]["z"]])
        assert np.linalg.norm(where[:2] - true[:2]) < 0.03, (hand["table"], true)


# Bad input: one line naming the problem, exit status 2, before any model is loaded.


def test_a_missing_image_is_named(tmp_path):
    code, out, err = detect(str(tmp_path / "none.jpg"))
    assert (code, out) == (2, "")
    assert err.strip() == f"forehand hands: error: {tmp_path / 'none.jpg'}: no such image file"


def test_a_file_that_does_not_decode_is_named(tmp_path):
    broken = tmp_path / "broken.jpg"
    broken.write_bytes(b"\xff\xd8 this is not a JPEG")
    empty = tmp_path / "empty.png"
    empty.write_bytes(b"")
    for path in (broken, empty):
        code, _, err = detect(str(path))
        assert code == 2
        assert err.strip() == f"forehand hands: error: {path}: not an image OpenCV can decode"


@pytest.mark.parametrize("tiles", ["0x3", "3", "3x", "axb", "3x3x3", "-1x2"])
def test_bad_tiles_are_refused(tiles, tmp_path):
    code, _, err = detect(str(tmp_path / "any.jpg"), f"--tiles={tiles}")
    assert code == 2
    assert err.strip() == ("forehand hands: error: --tiles: expected RxC, rows x columns of at "
                           f"least 1 each such as 3x3, got {tiles!r}")  # fmt: skip


def test_draw_for_several_images_needs_a_stem_placeholder(tmp_path):
    code, _, err = detect("a.jpg", "b.jpg", "--draw", str(tmp_path / "out.png"))
    assert code == 2 and "with 2 images put {stem} in the name" in err
    code, _, err = detect("a.jpg", "--draw", str(tmp_path / "out.jpg"))
    assert code == 2 and "writes a PNG, name it .png" in err
    code, _, err = detect("a.jpg", "--draw", str(tmp_path / "no" / "out.png"))
    assert code == 2 and f"no folder {tmp_path / 'no'}" in err
    code, _, err = detect("x/a.jpg", "y/a.jpg", "--draw", str(tmp_path / "out-{stem}.png"))
    assert code == 2 and "two images have the same stem" in err


def test_max_hands_must_be_positive(tmp_path):
    code, _, err = detect(str(tmp_path / "a.jpg"), "--max-hands", "0")
    assert code == 2
    assert err.strip() == "forehand hands: error: --max-hands must be at least 1, got 0"

"""Label-consistent transforms and their geometry: pixels and hand labels move with one matrix."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from forehand.forecasting import geometry as geo
from forehand.forecasting import transforms as tf
from forehand.forecasting.fhp_format import coordinate_index
from forehand.forecasting.transforms import TransformConfig, labels_to_source

H, W = 120, 200  # source frame (rows, columns)
DOT = (100, 43)  # pixel column, row of the dot's centre pixel (seen by all 3 test crops)
DOT_LABEL = (DOT[0] + 0.5, DOT[1] + 0.5)  # its label: pixel centres at integer + 0.5


def dot_video(frames: int = 2) -> np.ndarray:
    """A black clip with a bright 3x3 dot centred on pixel DOT."""
    video = np.zeros((frames, H, W, 3), np.uint8)
    video[:, DOT[1] - 1 : DOT[1] + 2, DOT[0] - 1 : DOT[0] + 2] = 255
    return video


def centroid(image: torch.Tensor) -> tuple[float, float]:
    """Intensity-weighted centre of an (h, w) image, in the pixel-centre convention."""
    weights = image.double().clamp(min=0).numpy()
    rows, cols = np.mgrid[: weights.shape[0], : weights.shape[1]]
    total = weights.sum()
    assert total > 0, "the dot left the frame"
    return (weights * (cols + 0.5)).sum() / total, (weights * (rows + 0.5)).sum() / total


def quiet(**changes) -> TransformConfig:
    """A small-input config without random erasing, with ``changes``."""
    return TransformConfig(**{"erase_prob": 0.0, "input_size": 64, "short_side": 64, **changes})


def unnormalise(video: torch.Tensor, config: TransformConfig) -> torch.Tensor:
    mean = torch.tensor(config.mean).view(3, 1, 1, 1)
    std = torch.tensor(config.std).view(3, 1, 1, 1)
    return video * std + mean


def dot_sample(hand: int = 0) -> dict:
    """The dot clip with hand ``hand`` of keyframe 0 labelled at the dot, plus a contact delay."""
    target = np.zeros(21, np.float32)
    mask = np.zeros(21, np.float32)
    ix = coordinate_index(0, hand, 0)
    target[ix : ix + 2], mask[ix : ix + 2] = DOT_LABEL, 1.0
    target[20], mask[20] = 52.0, 1.0
    return {"video": dot_video(), "target": target, "mask": mask, "sample_id": "1_2"}


def full_labels(rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """All 20 coordinates valid, inside the source frame, and a contact delay."""
    target = np.empty(21, np.float32)
    target[0:20:2] = rng.uniform(0, W, 10)
    target[1:20:2] = rng.uniform(0, H, 10)
    target[20] = 61.0
    return target, np.ones(21, np.float32)


MATRICES = {
    "downscale": geo.scale_matrix(0.2, 0.25),
    "upscale_crop": geo.crop_resize_matrix((50, 20, 60, 40), (64, 64)),
    "flip": geo.flip_matrix(64) @ geo.scale_matrix(0.4, 0.5),
    "rotate_shear": geo.random_geometric_matrix(64, 30, 10, 0.1, np.random.default_rng(1))
    @ geo.scale_matrix(0.5, 0.5),
    "left_crop": geo.short_side_crop_matrix((H, W), 64, 64, 0),
    "centre_crop": geo.short_side_crop_matrix((H, W), 80, 64, 1),
    "right_crop": geo.short_side_crop_matrix((H, W), 64, 64, 2),
}


@pytest.mark.parametrize("name", list(MATRICES))
def test_dot_lands_on_transformed_label(name: str):
    """A dot at a known source pixel ends where the matrix maps its label (within 0.5 px)."""
    matrix = MATRICES[name]
    out = geo.warp_video(dot_video(), matrix, (64, 64))
    assert out.shape == (3, 2, 64, 64) and out.dtype == torch.float32
    expected = (matrix @ [*DOT_LABEL, 1.0])[:2]
    assert np.allclose(centroid(out[0, 0]), expected, atol=0.5)
    assert np.allclose(centroid(out[1, 1]), expected, atol=0.5)


@pytest.mark.parametrize("crop_index", [0, 1, 2])
def test_dot_follows_label_in_test_crops(crop_index: int):
    """Left/centre/right test crops: the transformed label sits on the dot."""
    config = quiet(test_crops=3)
    sample = dot_sample()
    out = tf.test_transform(config, crop_index)(sample)
    image = unnormalise(out["video"], config)[0, 0]
    assert np.allclose(centroid(image), out["target"][0:2].numpy(), atol=0.5)


def test_dot_follows_label_through_train_flip_and_rotation():
    """Random crop + flip + rotation + shear + shift: the label (now the right hand) is on the dot."""
    config = quiet(flip_prob=1.0, rotate_degrees=20.0, shear_degrees=8.0, translate_fraction=0.05)
    transform = tf.train_transform(config)
    for seed in range(4):
        out = transform(dot_sample(hand=0), np.random.default_rng(seed))
        assert out["flipped"] is True
        assert out["mask"][0:2].tolist() == [0, 0] and out["mask"][2:4].tolist() == [1, 1]
        image = unnormalise(out["video"], config)[0, 1]
        assert np.allclose(centroid(image), out["target"][2:4].numpy(), atol=0.5)
        assert out["target"][20] == 52.0 and out["mask"][20] == 1.0


def test_flip_swaps_hands_and_masks():
    """A flip moves the left-hand entries to the right-hand slots, masks too."""
    target = np.zeros(21, np.float32)
    mask = np.zeros(21, np.float32)
    target[coordinate_index(3, 0, 0) : coordinate_index(3, 0, 0) + 2] = (10.0, 20.0)
    mask[coordinate_index(3, 0, 0) : coordinate_index(3, 0, 0) + 2] = 1.0
    new_target, new_mask = geo.transform_labels(target, mask, geo.flip_matrix(100), True, (50, 100))
    right = coordinate_index(3, 1, 0)
    assert new_target[right : right + 2].tolist() == [90.0, 20.0]
    assert new_mask[right : right + 2].tolist() == [1.0, 1.0]
    assert not new_mask[coordinate_index(3, 0, 0)] and not new_target[coordinate_index(3, 0, 0)]


def test_missing_labels_and_contact_delay_unchanged():
    """Mask-0 entries stay 0 and entry 20 never moves, whatever the matrix."""
    target = np.zeros(21, np.float32)
    mask = np.zeros(21, np.float32)
    target[0:2], mask[0:2], target[20], mask[20] = (5.0, 6.0), 1.0, 47.0, 1.0
    matrix = geo.translate_matrix(30, 40) @ geo.scale_matrix(2.0, 3.0)
    new_target, new_mask = geo.transform_labels(target, mask, matrix, False, (64, 64))
    assert new_target[0:2].tolist() == [40.0, 58.0]
    assert not new_target[2:20].any() and not new_mask[2:20].any()
    assert new_target[20] == 47.0 and new_mask[20] == 1.0


def test_outside_labels_kept_unless_drop_outside():
    """A label mapped outside the frame keeps value and mask, or is dropped with drop_outside."""
    target = np.zeros(21, np.float32)
    mask = np.zeros(21, np.float32)
    target[0:4], mask[0:4] = (150.0, 10.0, 10.0, 10.0), 1.0
    kept, kept_mask = geo.transform_labels(target, mask, np.eye(3), False, (64, 64))
    assert kept[0] == 150.0 and kept_mask[0:4].all()
    dropped, dropped_mask = geo.transform_labels(target, mask, np.eye(3), False, (64, 64), True)
    assert dropped[0:2].tolist() == [0, 0] and dropped_mask[0:2].tolist() == [0, 0]
    assert dropped[2:4].tolist() == [10, 10] and dropped_mask[2:4].all()


def test_quirk_mode_labels_stay_in_source_pixels():
    """labels_follow_pixels=False moves pixels only; the recorded mapping is the identity."""
    config = quiet(flip_prob=1.0, labels_follow_pixels=False)
    sample = dot_sample()
    out = tf.train_transform(config)(sample, np.random.default_rng(0))
    assert np.array_equal(out["target"].numpy(), sample["target"])
    assert np.array_equal(out["mask"].numpy(), sample["mask"])
    assert out["flipped"] is False
    assert np.array_equal(out["affine"].numpy(), np.eye(3)[:2])
    assert out["video"].shape == (3, 2, 64, 64)  # while the pixels were resampled


def test_round_trip_to_source_numpy():
    """labels_to_source undoes the train transform (crop, flip, rotation) to 1e-4 px."""
    config = quiet(flip_prob=0.5, rotate_degrees=15.0, shear_degrees=5.0)
    transform = tf.train_transform(config)
    rng = np.random.default_rng(3)
    for seed in range(6):
        target, mask = full_labels(rng)
        out = transform(
            {**dot_sample(), "target": target, "mask": mask}, np.random.default_rng(seed)
        )
        back = labels_to_source(out["target"].numpy(), out["affine"].numpy(), out["flipped"])
        assert isinstance(back, np.ndarray) and back.dtype == np.float32 and back.shape == (21,)
        assert np.allclose(back, target, atol=1e-4)


def test_round_trip_to_source_batched_torch():
    """A collated batch (B, 21) with (B, 2, 3) affines and (B,) flips maps back per row."""
    config = quiet(flip_prob=0.5, translate_fraction=0.1)
    transform = tf.train_transform(config)
    rng = np.random.default_rng(4)
    originals, outs = [], []
    for seed in range(5):
        target, mask = full_labels(rng)
        originals.append(target)
        outs.append(
            transform({**dot_sample(), "target": target, "mask": mask}, np.random.default_rng(seed))
        )
    batch = torch.utils.data.default_collate(outs)
    assert batch["affine"].dtype == torch.float64 and batch["flipped"].dtype == torch.bool
    back = labels_to_source(batch["target"], batch["affine"], batch["flipped"])
    assert back.shape == (5, 21) and back.dtype == torch.float32
    assert torch.allclose(back, torch.from_numpy(np.stack(originals)), atol=1e-4)
    assert batch["flipped"].any() and not batch["flipped"].all()


def test_test_crops_differ_along_long_side():
    """The three test crops of a wide frame are shifted horizontally only."""
    config = quiet(test_crops=3)
    shifts = [tf.test_transform(config, i)(dot_sample())["affine"][:, 2].tolist() for i in range(3)]
    assert shifts[0][0] == 0 and shifts[1][0] < 0 and shifts[2][0] < shifts[1][0]
    assert shifts[0][1] == shifts[1][1] == shifts[2][1] == 0
    assert len(tf.test_transforms(config)) == 3


def test_antialiased_downscale_does_not_alias():
    """A 1-px checkerboard shrunk 8x averages to grey instead of aliasing into stripes."""
    rows, cols = np.mgrid[:256, :256]
    board = (((rows + cols) % 2) * 255).astype(np.uint8)
    video = np.repeat(board[None, :, :, None], 3, axis=3)
    out = geo.warp_video(video, geo.scale_matrix(1 / 8, 1 / 8), (32, 32))
    assert abs(out.mean().item() - 0.5) < 0.02 and out.std().item() < 0.02


def test_random_erase_and_jitter_are_seeded():
    """Erasing (p=1) and colour jitter change the clip, identically for the same seed."""
    config = quiet(erase_prob=1.0, color_jitter=0.4)
    transform = tf.train_transform(config)
    sample = {**dot_sample(), "video": np.full((2, H, W, 3), 128, np.uint8)}
    first = transform(sample, np.random.default_rng(9))["video"]
    again = transform(sample, np.random.default_rng(9))["video"]
    plain = tf.train_transform(quiet())(sample, np.random.default_rng(9))["video"]
    assert torch.equal(first, again)
    assert not torch.allclose(first, plain)
    assert first.std() > plain.std()


def test_output_keys_and_types():
    """A transformed sample has the documented keys, dtypes and shapes; others pass through."""
    out = tf.train_transform(quiet())(dot_sample(), np.random.default_rng(0))
    assert out["video"].shape == (3, 2, 64, 64) and out["video"].dtype == torch.float32
    assert out["target"].dtype == torch.float32 and out["mask"].shape == (21,)
    assert out["affine"].shape == (2, 3) and out["affine"].dtype == torch.float64
    assert out["sample_id"] == "1_2"


@pytest.mark.parametrize(
    ("values", "field"),
    [
        ({"input_size": 0}, "input_size"),
        ({"short_side": 256}, "short_side"),
        ({"train_scale": (0.0, 1.0)}, "train_scale"),
        ({"train_scale": (0.9, 1.2)}, "train_scale"),
        ({"train_ratio": (2.0, 1.0)}, "train_ratio"),
        ({"flip_prob": 1.5}, "flip_prob"),
        ({"rotate_degrees": -1.0}, "rotate_degrees"),
        ({"shear_degrees": 60.0}, "shear_degrees"),
        ({"translate_fraction": 0.9}, "translate_fraction"),
        ({"color_jitter": 2.0}, "color_jitter"),
        ({"erase_prob": -0.1}, "erase_prob"),
        ({"test_crops": 2}, "test_crops"),
        ({"std": (0.2, 0.0, 0.2)}, "std"),
    ],
)
def test_config_validation_names_field(values: dict, field: str):
    """Invalid settings raise ValueError naming the field."""
    with pytest.raises(ValueError, match=field):
        TransformConfig(**values)


def test_config_from_dict():
    """from_dict turns lists into tuples and rejects unknown keys by name."""
    config = TransformConfig.from_dict({"train_scale": [0.8, 1.0], "flip_prob": 0.5})
    assert config.train_scale == (0.8, 1.0) and config.flip_prob == 0.5
    assert TransformConfig.from_dict(config.to_dict()) == config
    with pytest.raises(ValueError, match="flip_probability"):
        TransformConfig.from_dict({"flip_probability": 0.5})


def test_config_loads_through_settings():
    """The run settings loader builds a TransformConfig from a TOML-like table."""
    from forehand.settings import from_mapping

    config = from_mapping(
        TransformConfig, {"input_size": 224, "short_side": 256, "mean": [0, 0, 0]}
    )
    assert config.input_size == 224 and config.mean == (0, 0, 0)


def test_crop_index_validated():
    """A crop index outside the configured test crops is rejected."""
    with pytest.raises(ValueError, match="crop_index"):
        tf.test_transform(TransformConfig(), 1)

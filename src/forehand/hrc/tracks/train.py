"""``forehand tracks train``: the track forecaster trained on recorded development shifts.

The shift files of ``data`` are split by seed: every tenth shift (seed % 10 == 9) validates
(picks the best epoch), the rest train. Held-out seeds (>= 1 000 000) are refused: they are for
reporting only (:func:`~forehand.hrc.scenario.splits.check_purpose`).
"""

from __future__ import annotations

from pathlib import Path

from forehand.hrc.cell.layouts import LayoutFamily, make_layout
from forehand.hrc.runtime.specs import track_checkpoint
from forehand.hrc.scenario.splits import check_purpose
from forehand.hrc.tracks.labels import shift_files

VALIDATION_EVERY = 10


def train_from_folder(data, out, config=None, resume: bool = False, progress: bool = True,
                      family: LayoutFamily | None = None, workcell=None,
                      init: str | Path | None = None) -> dict:  # fmt: skip
    """Train on the shift files of ``data`` into run folder ``out``; the best epoch's record.

    ``workcell``: the cell the shifts were recorded in (a real cell's, for shift files made by
    ``forehand fhp from-recording``); default: the simulated layout of the first shift.
    ``init``: a track checkpoint (or ``"track"``, the shipped one) to fine-tune; the run takes
    its model settings."""
    from forehand.forecasting.track_data import load_records, training_tensors
    from forehand.forecasting.track_train import TrackTrainConfig, cell_record, train_tracks
    from forehand.hrc.tracks.forecaster import camera_record, table_size

    config = config or TrackTrainConfig()
    files = shift_files(data)
    check_purpose(files, "tune")
    val = [files[s] for s in files if s % VALIDATION_EVERY == VALIDATION_EVERY - 1]
    train = [files[s] for s in files if s % VALIDATION_EVERY != VALIDATION_EVERY - 1]
    if not val or not train:
        raise ValueError(
            f"{data}: need shifts for training and validation (seed % 10 == 9 "
            f"validates); got {len(train)} and {len(val)}"
        )
    start = None
    if init is not None:
        import dataclasses

        from forehand.forecasting.track_model import TrackModelConfig
        from forehand.forecasting.track_train import load_track_checkpoint

        _, start = load_track_checkpoint(track_checkpoint(str(init)))
        config = dataclasses.replace(config, model=TrackModelConfig(**start["model_config"]))
    workcell = workcell or make_layout(min(files), family or LayoutFamily())
    cell = cell_record(table_size(workcell), camera_record(workcell))
    train_t = training_tensors(load_records(train, config.model))
    val_t = training_tensors(load_records(val, config.model))
    if progress:
        print(
            f"{len(train)} training shifts ({len(train_t['history'])} samples), {len(val)} "
            f"validation shifts ({len(val_t['history'])} samples)"
        )
    return train_tracks(config, train_t, val_t, out, cell, resume=resume, progress=progress,
                        init=start)  # fmt: skip

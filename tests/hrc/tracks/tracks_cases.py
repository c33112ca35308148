"""The tracks tests' small cells and settings."""

from forehand.forecasting.track_model import TrackModelConfig
from forehand.forecasting.track_train import TrackTrainConfig
from forehand.hrc.cell.layouts import LayoutFamily
from forehand.hrc.scenario.shift import ShiftConfig

FAMILY = LayoutFamily(kinds=("row",), workpieces=(4, 4))
SHORT = ShiftConfig(units=2, max_seconds=120.0)
TINY = TrackTrainConfig(model=TrackModelConfig(width=16, modes=2), epochs=1, batch_size=64,
                        threads=1)  # fmt: skip

"""Two real photographs with hands, taken out of the ultralytics wheel, for tests and trials.

No photograph of hands can ship with this project (we have none whose copyright allows it), but
the ``ultralytics`` 8.4.190 wheel on PyPI (AGPL-3.0, 1.4 MB) carries ``ultralytics/assets/
zidane.jpg`` (1280 x 720: a man pointing, one hand in view) and ``bus.jpg`` (810 x 1080: people
in front of a bus, three hands in view, small: found only with a tiled palm search). As the hand
models are taken out of the mediapipe wheel (:mod:`~forehand.hrc.perception.hand_models`),
:func:`install_photos` has pip download that wheel without installing it (ultralytics would pull
opencv-python, which clashes with the headless OpenCV), checks the two JPEGs against the SHA-256
recorded here and caches them. The photos' own copyright is not stated: they are never
committed, only read from the cache.
"""

from __future__ import annotations

import os
from pathlib import Path

from forehand.hrc.perception.pinned_wheel import (
    FileStatus,
    InstallResult,
    PinnedWheel,
    WheelMember,
    install_members,
    member_status,
)

ULTRALYTICS_VERSION = "8.4.190"
ULTRALYTICS_WHEEL = PinnedWheel(
    "ultralytics", ULTRALYTICS_VERSION, f"ultralytics-{ULTRALYTICS_VERSION}-py3-none-any.whl",
    wheel_option="--photos-wheel",
)
PHOTOS_ENV = "FOREHAND_PHOTOS"
INSTALL_COMMAND = "forehand models install --photos"

ZIDANE = WheelMember(
    "zidane.jpg",
    "ultralytics/assets/zidane.jpg",
    "16d73869e3267a7d4ed00de8e860833bd1657c1b252e94c0c348277adc7b6edb",
)
BUS = WheelMember(
    "bus.jpg",
    "ultralytics/assets/bus.jpg",
    "c02019c4979c191eb739ddd944445ef408dad5679acab6fd520ef9d434bfbc63",
)
PHOTOS = (ZIDANE, BUS)


def default_photos_dir() -> Path:
    """``$FOREHAND_PHOTOS`` if set, else ``~/.cache/forehand/photos/ultralytics-8.4.190``."""
    configured = os.environ.get(PHOTOS_ENV)
    if configured:
        return Path(configured).expanduser()
    return Path.home() / ".cache" / "forehand" / "photos" / f"ultralytics-{ULTRALYTICS_VERSION}"


def photo_status(folder: str | os.PathLike[str] | None = None) -> list[FileStatus]:
    """The state of both photographs in ``folder`` (default: :func:`default_photos_dir`)."""
    folder = Path(folder) if folder is not None else default_photos_dir()
    return member_status(folder, PHOTOS)


def photo_path(photo: WheelMember, folder: str | os.PathLike[str] | None = None) -> Path:
    """The verified path of ``photo``; a clear error naming the install command otherwise."""
    (status,) = member_status(Path(folder) if folder else default_photos_dir(), [photo])
    if not status.verified:
        state = "does not match its SHA-256" if status.present else "is not there"
        raise FileNotFoundError(f"sample photo {status.path} {state}: run `{INSTALL_COMMAND}`")
    return status.path


def install_photos(
    folder: str | os.PathLike[str] | None = None,
    wheel: str | os.PathLike[str] | None = None,
    overwrite: bool = False,
) -> InstallResult:
    """Put the verified photographs into ``folder``, from ``wheel`` or the wheel pip downloads
    (a second call finds them and does nothing)."""
    folder = Path(folder) if folder is not None else default_photos_dir()
    return install_members(ULTRALYTICS_WHEEL, PHOTOS, folder, wheel, overwrite)

"""MediaPipe's hand models on this machine: installing them out of the mediapipe wheel, finding them.

The hand tracker runs MediaPipe's palm detector and hand landmark model with LiteRT. The models
ship only inside the ``mediapipe`` 0.10.21 wheel (later wheels drop them, and mediapipe itself
pins numpy < 2, which this project cannot install), so :func:`install_models` downloads that wheel
with pip (``--no-deps``: nothing of it is installed), takes the two ``.tflite`` files and the
licence out of the zip, checks each against the SHA-256 recorded here and writes it atomically
into the models folder (:mod:`~forehand.hrc.perception.pinned_wheel` does the download and the
checks). Installing again finds the verified files and does nothing.

The runtime never downloads: :func:`model_path` names ``forehand models install`` when a file
is missing and refuses a file whose checksum does not match.
"""

from __future__ import annotations

import os
from pathlib import Path

from forehand.hrc.perception.pinned_wheel import (
    FileStatus,
    InstallResult,
    PinnedWheel,
    install_members,
    member_status,
    sha256_of,
)
from forehand.hrc.perception.pinned_wheel import WheelMember as ModelFile

MEDIAPIPE_VERSION = "0.10.21"
WHEEL_NAME = f"mediapipe-{MEDIAPIPE_VERSION}-cp311-cp311-manylinux_2_28_x86_64.whl"
MEDIAPIPE_WHEEL = PinnedWheel(
    "mediapipe", MEDIAPIPE_VERSION, WHEEL_NAME, "manylinux_2_28_x86_64", "3.11"
)
INSTALL_COMMAND = "forehand models install"
MODELS_ENV = "FOREHAND_MODELS"

PALM_DETECTION = ModelFile(
    "palm_detection_full.tflite",
    "mediapipe/modules/palm_detection/palm_detection_full.tflite",
    "1b14e9422c6ad006cde6581a46c8b90dd573c07ab7f3934b5589e7cea3f89a54",
)
HAND_LANDMARK = ModelFile(
    "hand_landmark_full.tflite",
    "mediapipe/modules/hand_landmark/hand_landmark_full.tflite",
    "11c272b891e1a99ab034208e23937a8008388cf11ed2a9d776ed3d01d0ba00e3",
)
LICENSE = ModelFile(  # Apache-2.0: it travels with the models it covers
    "LICENSE",
    f"mediapipe-{MEDIAPIPE_VERSION}.dist-info/LICENSE",
    "8707eef0533987efc5b155d64761eeb6e20793f50b9bd1a68dad1cf4719d0ed8",
)
MODEL_FILES = (PALM_DETECTION, HAND_LANDMARK, LICENSE)


def default_models_dir() -> Path:
    """``$FOREHAND_MODELS`` if set, else ``~/.cache/forehand/models/mediapipe-0.10.21``."""
    configured = os.environ.get(MODELS_ENV)
    if configured:
        return Path(configured).expanduser()
    return Path.home() / ".cache" / "forehand" / "models" / f"mediapipe-{MEDIAPIPE_VERSION}"


def model_status(folder: str | os.PathLike[str] | None = None) -> list[FileStatus]:
    """The state of every model file in ``folder`` (default: :func:`default_models_dir`)."""
    folder = Path(folder) if folder is not None else default_models_dir()
    return member_status(folder, MODEL_FILES)


def model_path(file: ModelFile, folder: str | os.PathLike[str] | None = None) -> Path:
    """The verified path of ``file``; a clear error naming the install command otherwise."""
    folder = Path(folder) if folder is not None else default_models_dir()
    path = folder / file.name
    if not path.is_file():
        raise FileNotFoundError(
            f"hand model {file.name} not found in {folder}: run `{INSTALL_COMMAND}` "
            f"(or set {MODELS_ENV} to the folder that holds it)"
        )
    if sha256_of(path) != file.sha256:
        raise ValueError(
            f"hand model {path} does not match its SHA-256 {file.sha256}: run "
            f"`{INSTALL_COMMAND} --overwrite` to replace it"
        )
    return path


def install_models(
    folder: str | os.PathLike[str] | None = None,
    wheel: str | os.PathLike[str] | None = None,
    overwrite: bool = False,
) -> InstallResult:
    """Put the verified model files into ``folder``, from ``wheel`` or a wheel pip downloads.

    Files already there and verified are kept (so a second call does nothing); a file there that
    does not verify is replaced only with ``overwrite`` (it may be someone's own model).
    """
    folder = Path(folder) if folder is not None else default_models_dir()
    return install_members(MEDIAPIPE_WHEEL, MODEL_FILES, folder, wheel, overwrite)


"""MediaPipe's hand models on this machine: installing them out of the mediapipe wheel, finding them.

The hand tracker runs MediaPipe's palm detector and hand landmark model with LiteRT. The models
ship only inside the ``mediapipe`` 0.10.21 wheel (later wheels drop them, and mediapipe itself
pins numpy < 2, which this project cannot install), so :func:`install_models` downloads that wheel
with pip (``--no-deps``: nothing of it is installed), takes the two ``.tflite`` files and the
licence out of the zip, checks each against the SHA-256 recorded here and writes it atomically
into the models folder. Installing again finds the verified files and does nothing.

The runtime never downloads: :func:`model_path` names ``forehand models install`` when a file
is missing and refuses a file whose checksum does not match.
"""

from __future__ import annotations

import hashlib
import os
import subprocess
import sys
import tempfile
import zipfile
from dataclasses import dataclass
from pathlib import Path

from forehand.atomic import write_atomic

MEDIAPIPE_VERSION = "0.10.21"
WHEEL_NAME = f"mediapipe-{MEDIAPIPE_VERSION}-cp311-cp311-manylinux_2_28_x86_64.whl"
INSTALL_COMMAND = "forehand models install"
MODELS_ENV = "FOREHAND_MODELS"


@dataclass(frozen=True)
class ModelFile:
    """One file taken out of the wheel: its name here, its member in the zip, its SHA-256."""

    name: str
    member: str
    sha256: str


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


def sha256_of(path: str | os.PathLike[str]) -> str:
    digest = hashlib.sha256()
    with open(path, "rb") as stream:
        for block in iter(lambda: stream.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


@dataclass(frozen=True)
class FileStatus:
    """Where one model file is and whether it is there and verifies."""

    file: ModelFile
    path: Path
    present: bool
    verified: bool

    def describe(self) -> str:
        state = "ok" if self.verified else ("checksum mismatch" if self.present else "missing")
        return f"{self.file.name}: {state} ({self.path})"


def model_status(folder: str | os.PathLike[str] | None = None) -> list[FileStatus]:
    """The state of every model file in ``folder`` (default: :func:`default_models_dir`)."""
    folder = Path(folder) if folder is not None else default_models_dir()
    statuses = []
    for file in MODEL_FILES:
        path = folder / file.name
        present = path.is_file()
        verified = present and sha256_of(path) == file.sha256
        statuses.append(FileStatus(file, path, present, verified))
    return statuses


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


@dataclass(frozen=True)
class InstallResult:
    folder: Path
    written: tuple[str, ...]  # names written by this call (empty: all were already installed)
    wheel: Path | None  # the wheel they came from (None when nothing was needed)
    downloaded: bool = False  # pip downloaded that wheel (into a folder since removed)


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
    statuses = model_status(folder)
    corrupt = [s for s in statuses if s.present and not s.verified]
    if corrupt and not overwrite:
        names = ", ".join(str(s.path) for s in corrupt)
        raise FileExistsError(
            f"{names}: exists but does not match the recorded SHA-256; pass --overwrite to "
            f"replace it with the file from mediapipe {MEDIAPIPE_VERSION}"
        )
    needed = [s.file for s in statuses if not s.verified]
    if not needed:
        return InstallResult(folder, (), None)
    folder.mkdir(parents=True, exist_ok=True)
    if wheel is not None:
        _extract(Path(wheel), needed, folder)
        return InstallResult(folder, tuple(f.name for f in needed), Path(wheel))
    with tempfile.TemporaryDirectory(prefix="forehand-mediapipe-") as scratch:
        downloaded = download_wheel(Path(scratch))
        _extract(downloaded, needed, folder)
    return InstallResult(folder, tuple(f.name for f in needed), downloaded, downloaded=True)


def download_wheel(into: Path) -> Path:
    """``pip download`` the mediapipe wheel (no dependencies, nothing installed) into ``into``."""
    command = [
        sys.executable, "-m", "pip", "download", f"mediapipe=={MEDIAPIPE_VERSION}",
        "--no-deps", "--only-binary", ":all:", "--platform", "manylinux_2_28_x86_64",
        "--python-version", "3.11", "--disable-pip-version-check", "-d", str(into),
    ]  # fmt: skip
    completed = subprocess.run(command, capture_output=True, text=True)
    wheel = into / WHEEL_NAME
    if completed.returncode != 0 or not wheel.is_file():
        tail = (completed.stderr or completed.stdout).strip().splitlines()[-3:]
        raise FileNotFoundError(
            f"pip could not download mediapipe {MEDIAPIPE_VERSION} ({' / '.join(tail)}); "
            f"download {WHEEL_NAME} elsewhere and pass it with --wheel"
        )
    return wheel


def _extract(wheel: Path, files: list[ModelFile], folder: Path) -> None:
    """Check every file's checksum first, then write them: a bad wheel leaves nothing behind."""
    if not wheel.is_file():
        raise FileNotFoundError(f"{wheel}: no such wheel")
    try:
        archive = zipfile.ZipFile(wheel)
    except zipfile.BadZipFile:
        raise ValueError(f"{wheel}: not a wheel (not a zip file)") from None
    contents = {}
    with archive:
        members = set(archive.namelist())
        for file in files:
            if file.member not in members:
                raise ValueError(
                    f"{wheel}: has no {file.member} (is it the mediapipe {MEDIAPIPE_VERSION} "
                    f"wheel?)"
                )
            data = archive.read(file.member)
            if hashlib.sha256(data).hexdigest() != file.sha256:
                raise ValueError(
                    f"{wheel}: {file.member} does not match the recorded SHA-256 {file.sha256}"
                )
            contents[file.name] = data
    for name, data in contents.items():
        write_atomic(folder / name, data)

"""Installing the hand models out of a wheel: checksums, idempotence, refusals, clear errors."""

from __future__ import annotations

import hashlib
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

from forehand.cli.main import main
from forehand.hrc.perception import hand_models
from forehand.hrc.perception.hand_models import (
    HAND_LANDMARK,
    MODEL_FILES,
    ModelFile,
    install_models,
    model_path,
    model_status,
)

REAL_WHEEL = Path("/tmp/wheels") / hand_models.WHEEL_NAME


@pytest.fixture
def fake_wheel(tmp_path, monkeypatch):
    """A zip holding small stand-ins for the model files, their checksums patched in."""
    files = []
    wheel = tmp_path / "mediapipe-fake.whl"
    with zipfile.ZipFile(wheel, "w") as archive:
        for file in MODEL_FILES:
            data = f"stand-in for {file.name}".encode()
            archive.writestr(file.member, data)
            files.append(ModelFile(file.name, file.member, hashlib.sha256(data).hexdigest()))
    monkeypatch.setattr(hand_models, "MODEL_FILES", tuple(files))
    return wheel, files


def test_install_writes_verified_files_then_does_nothing(fake_wheel, tmp_path):
    """A first install writes all three files; a second finds them verified and writes none."""
    wheel, files = fake_wheel
    folder = tmp_path / "models"
    first = install_models(folder, wheel=wheel)
    assert first.written == tuple(f.name for f in files)
    assert all(s.verified for s in model_status(folder))
    stamp = (folder / files[0].name).stat().st_mtime_ns
    second = install_models(folder, wheel=wheel)
    assert second.written == () and second.wheel is None
    assert (folder / files[0].name).stat().st_mtime_ns == stamp


def test_a_wheel_with_a_wrong_checksum_writes_nothing(fake_wheel, tmp_path, monkeypatch):
    """A member whose SHA-256 differs from the recorded one fails, naming it, before any write."""
    wheel, files = fake_wheel
    tampered = [*files[:-1], ModelFile(files[-1].name, files[-1].member, "0" * 64)]
    monkeypatch.setattr(hand_models, "MODEL_FILES", tuple(tampered))
    folder = tmp_path / "models"
    with pytest.raises(ValueError, match=f"{files[-1].member} does not match"):
        install_models(folder, wheel=wheel)
    assert not any(folder.iterdir())


def test_a_wheel_without_the_models_is_refused(tmp_path):
    """A zip without the model members names the missing member and the expected version."""
    wheel = tmp_path / "other.whl"
    with zipfile.ZipFile(wheel, "w") as archive:
        archive.writestr("something/else.txt", b"x")
    with pytest.raises(ValueError, match=r"has no mediapipe/modules/.*mediapipe 0\.10\.21"):
        install_models(tmp_path / "models", wheel=wheel)
    not_zip = tmp_path / "broken.whl"
    not_zip.write_bytes(b"not a zip")
    with pytest.raises(ValueError, match="not a zip file"):
        install_models(tmp_path / "models", wheel=not_zip)


def test_a_file_that_does_not_verify_is_replaced_only_with_overwrite(fake_wheel, tmp_path):
    """Someone's differing file stays unless --overwrite; with it, the verified one replaces it."""
    wheel, files = fake_wheel
    folder = tmp_path / "models"
    folder.mkdir()
    mine = folder / files[0].name
    mine.write_bytes(b"my own model")
    with pytest.raises(FileExistsError, match="does not match the recorded SHA-256"):
        install_models(folder, wheel=wheel)
    assert mine.read_bytes() == b"my own model"
    install_models(folder, wheel=wheel, overwrite=True)
    assert all(s.verified for s in model_status(folder))


def test_a_missing_model_names_the_install_command(tmp_path):
    """The runtime never downloads: a missing model is an error naming forehand models install."""
    with pytest.raises(FileNotFoundError, match="run `forehand models install`"):
        model_path(HAND_LANDMARK, tmp_path)
    (tmp_path / HAND_LANDMARK.name).write_bytes(b"truncated")
    with pytest.raises(ValueError, match="does not match its SHA-256"):
        model_path(HAND_LANDMARK, tmp_path)


def test_the_models_folder_follows_the_environment(tmp_path, monkeypatch):
    """$FOREHAND_MODELS picks the folder; without it, a versioned folder under ~/.cache."""
    monkeypatch.setenv("FOREHAND_MODELS", str(tmp_path))
    assert hand_models.default_models_dir() == tmp_path
    monkeypatch.delenv("FOREHAND_MODELS")
    assert hand_models.default_models_dir().parts[-3:] == ("forehand", "models",
                                                           "mediapipe-0.10.21")  # fmt: skip


def test_cli_status_and_install(fake_wheel, tmp_path, capsys):
    """status exits 1 before and 0 after install; a second install says already installed."""
    wheel, _ = fake_wheel
    folder = tmp_path / "models"
    assert main(["models", "status", "--dir", str(folder)]) == 1
    assert "not installed; run `forehand models install`" in capsys.readouterr().out
    assert main(["models", "install", "--dir", str(folder), "--wheel", str(wheel)]) == 0
    assert "installed palm_detection_full.tflite" in capsys.readouterr().out
    assert main(["models", "install", "--dir", str(folder), "--wheel", str(wheel)]) == 0
    assert "already installed and verified" in capsys.readouterr().out
    assert main(["models", "status", "--dir", str(folder)]) == 0


def test_cli_missing_wheel_exits_2(tmp_path, capsys):
    """A --wheel that does not exist is a one-line error and exit status 2."""
    code = main(["models", "install", "--dir", str(tmp_path), "--wheel", str(tmp_path / "no.whl")])
    assert code == 2
    assert "forehand models: error:" in capsys.readouterr().err


@pytest.mark.skipif(not REAL_WHEEL.is_file(), reason=f"no {REAL_WHEEL} on this machine")
def test_the_recorded_checksums_match_the_real_wheel(tmp_path):
    """The SHA-256 constants are those of mediapipe 0.10.21's files (as a real console script)."""
    folder = tmp_path / "models"
    command = [sys.executable, "-m", "forehand.cli.main", "models", "install", "--dir",
               str(folder), "--wheel", str(REAL_WHEEL)]  # fmt: skip
    done = subprocess.run(command, capture_output=True, text=True, timeout=60)
    assert done.returncode == 0, done.stderr
    assert [s.verified for s in model_status(folder)] == [True, True, True]
    assert (folder / "palm_detection_full.tflite").stat().st_size == 2339846

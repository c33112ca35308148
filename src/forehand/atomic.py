"""Atomic file writes: a reader sees the old file or the finished new one, never half a file.

Everything forehand writes that a crash or a kill must not truncate (annotations, clips,
episodes, checkpoints, instance and solution files) is written to a temporary file in the
target's folder (the same file system, so the final rename is atomic), flushed to disk, and only
then renamed over the target. If the writer raises, the temporary file is removed and the old
file, if there was one, is left as it was.

Standard library only: ``forehand.sequencing``, ``forehand.forecasting`` and ``forehand.hrc``
all use it, so it must not pull any of them (or torch, numba, mujoco) in.
"""

from __future__ import annotations

import errno
import os
import secrets
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path


@contextmanager
def atomic_path(path: str | os.PathLike[str], *, overwrite: bool = True) -> Iterator[Path]:
    """Yield a new empty temporary file next to ``path``; on success it becomes ``path``.

    Write the content to the yielded path (by name: ``torch.save``, ``av.open``, ``open``).
    The temporary name ends in ``path``'s suffix, so writers that choose a format or append an
    extension by the name (PyAV, ``numpy.savez``) treat it as they would ``path``, and it
    starts with a dot, so globs for ``*.mp4`` do not see it. It is created with the permissions
    an ordinary ``open()`` gives (``0o666`` less the umask). The parent folder must exist.

    With ``overwrite=False`` an existing ``path`` is never replaced: :class:`FileExistsError`
    naming it, also when the file appeared while the content was being written.
    """
    path = Path(path)
    temporary = _create_temporary(path)
    try:
        yield temporary
        _flush_to_disk(temporary)
        if overwrite:
            os.replace(temporary, path)
        else:
            _publish_exclusive(temporary, path)
    finally:
        temporary.unlink(missing_ok=True)  # after a failure; after os.replace it is gone


def write_atomic(
    path: str | os.PathLike[str], data: bytes | str, *, overwrite: bool = True
) -> Path:
    """Write ``data`` (text as UTF-8) to ``path`` atomically; see :func:`atomic_path`."""
    path = Path(path)
    payload = data.encode("utf-8") if isinstance(data, str) else bytes(data)
    with atomic_path(path, overwrite=overwrite) as temporary:
        temporary.write_bytes(payload)
    return path


def file_exists_error(path: str | os.PathLike[str]) -> FileExistsError:
    """The error a refused overwrite raises: ``[Errno 17] file exists; ...: '<path>'``."""
    return FileExistsError(
        errno.EEXIST, "file exists; pass overwrite=True to replace it", str(path)
    )


def _create_temporary(path: Path) -> Path:
    # os.open with O_EXCL rather than tempfile.mkstemp: mkstemp creates the file 0o600, and
    # reading the umask to undo that means changing it, which is not thread safe.
    for _ in range(100):
        temporary = path.with_name(f".{path.name}.{secrets.token_hex(4)}.tmp{path.suffix}")
        try:
            os.close(os.open(temporary, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666))
        except FileExistsError:
            continue
        return temporary
    raise FileExistsError(errno.EEXIST, "no free temporary name next to the file", str(path))


def _flush_to_disk(temporary: Path) -> None:
    descriptor = os.open(temporary, os.O_RDONLY)
    try:
        os.fsync(descriptor)
    finally:
        os.close(descriptor)


def _publish_exclusive(temporary: Path, path: Path) -> None:
    """Move the finished file into place unless ``path`` exists (or appeared meanwhile)."""
    try:
        # A hard link fails atomically if the target exists: no window between check and move.
        os.link(temporary, path)
    except FileExistsError:
        raise file_exists_error(path) from None
    except OSError:  # a file system without hard links: fall back to a (racy) check
        if path.exists():
            raise file_exists_error(path) from None
        os.replace(temporary, path)

"""Writing a calibration into the workcell TOML: read, change, validate, write atomically.

The change is a function ``Workcell -> Workcell`` (built with ``dataclasses.replace``), so the
result is validated by the workcell's own ``__post_init__`` before anything is written. In place
(the default), the previous file is first copied to ``<name>.bak`` (replacing an older backup:
one level of undo); with ``out`` the result goes to another file, which is not replaced unless
``overwrite``. A workcell file that does not exist is an error unless ``new``: then the change
starts from the default (paper's) workcell.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from forehand.atomic import write_atomic
from forehand.hrc.cell.workcell import Workcell


@dataclass(frozen=True)
class WriteReport:
    path: Path  # the file written
    backup: Path | None  # where the previous content was kept, if anywhere
    workcell: Workcell  # what was written


def load_workcell(path: Path, new: bool = False) -> Workcell:
    """The workcell in ``path``; the default one for a missing file when ``new``."""
    if not path.exists():
        if new:
            return Workcell()
        raise FileNotFoundError(
            f"{path}: workcell file not found (pass --new to start from the default workcell)"
        )
    return Workcell.from_toml(path)


def update_workcell(
    path: str | Path,
    change: Callable[[Workcell], Workcell],
    out: str | Path | None = None,
    new: bool = False,
    overwrite: bool = False,
) -> WriteReport:
    """Apply ``change`` to the workcell in ``path`` and write it (see the module docstring)."""
    path = Path(path)
    workcell = change(load_workcell(path, new))
    text = workcell.to_toml()
    if out is not None and Path(out) != path:
        target = write_atomic(Path(out), text, overwrite=overwrite)
        return WriteReport(target, None, workcell)
    backup = None
    if path.exists():
        backup = path.with_name(path.name + ".bak")
        write_atomic(backup, path.read_bytes())
    write_atomic(path, text)
    return WriteReport(path, backup, workcell)

"""The two sample photographs for the tests, fetched out of the ultralytics wheel when not cached.

``forehand models install --photos`` caches them; a test run without them downloads the wheel
once (pip, 1.4 MB, nothing installed) into the same cache. Where the wheel cannot be had (no
PyPI, no cache) the tests that need them are skipped, saying so.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from forehand.hrc.perception.sample_photos import (
    PHOTOS,
    ULTRALYTICS_VERSION,
    install_photos,
    photo_path,
    photo_status,
)


def sample_photos() -> dict[str, Path]:
    """{"zidane.jpg": path, "bus.jpg": path}, verified; skips the calling test otherwise."""
    if not all(s.verified for s in photo_status()):
        try:
            install_photos()
        except (FileNotFoundError, FileExistsError, ValueError, OSError) as error:
            pytest.skip(
                f"the sample photographs (out of the ultralytics {ULTRALYTICS_VERSION} wheel) "
                f"cannot be had here: {error}"
            )
    return {photo.name: photo_path(photo) for photo in PHOTOS}

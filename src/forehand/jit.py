"""numba's ``njit`` with its on-disk cache where one can be written, and without it elsewhere.

Every kernel in forehand is compiled with ``cache=True`` so that a command loads it in
milliseconds instead of compiling it for seconds (``forehand warmup`` and ``./install.sh``
fill the cache). numba finds a cache folder by trying, in order, ``NUMBA_CACHE_DIR``, the
``__pycache__`` beside the source, and the user's cache folder; where none of them can be
written (a read-only install with no writable home) ``numba.njit(cache=True)`` raises while
the module is imported, so forehand would not start at all. This decorator asks numba's own
locators first and, where none answers, compiles without the cache (on first use, as numba
does without ``cache=True``) and says so once.

The module imports numba: only kernel modules import it (``forehand --help`` never does).
"""

from __future__ import annotations

import functools
import sys
from collections.abc import Callable
from typing import Any

import numba
from numba.core.caching import FunctionCache


def _probe() -> None:  # a function in forehand's own tree, for the locators to place
    pass


@functools.lru_cache(maxsize=1)
def cache_folder() -> str | None:
    """Where numba caches forehand's kernels, or None where it cannot cache them."""
    try:
        return FunctionCache(_probe)._cache_path
    except RuntimeError:  # numba: "cannot cache function ...: no locator available"
        return None


_told = False


def _say_uncached() -> None:
    global _told
    if not _told:
        _told = True
        print(
            "forehand: numba cannot write a kernel cache here (the install is read-only and "
            "neither NUMBA_CACHE_DIR nor the user's cache folder is writable): kernels compile "
            "on first use in every process. Set NUMBA_CACHE_DIR to a writable folder to keep them.",
            file=sys.stderr,
        )


def njit(**options: Any) -> Callable[[Callable], Callable]:
    """``numba.njit(**options)``; ``cache=True`` only where a cache can be written."""
    if options.get("cache") and cache_folder() is None:
        _say_uncached()
        options = {**options, "cache": False}
    return numba.njit(**options)

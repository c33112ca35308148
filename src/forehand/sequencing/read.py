"""Readers for the TSPTW benchmark formats of shared/tsptw.

Two formats (see shared/tsptw/README.md): the López-Ibáñez & Blum matrix files, and
da Silva & Urrutia's coordinate files whose matrix is rebuilt exactly as their code does.
Every error names the file and the line.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from forehand.jit import njit

from .problem import ProblemData


class InstanceFormatError(ValueError):
    """A malformed instance file; the message names the file and line."""


def read(path: str | Path) -> ProblemData:
    """Read an instance, choosing the format from the file's first meaningful line."""
    path = Path(path)
    if path.suffix == ".json":
        from .io_json import read_instance_json

        return read_instance_json(path)
    text = _read_text(path)
    first = next((line for line in text.splitlines() if line.strip()), "")
    if first.lstrip().startswith("#NUM") or first.lstrip().upper().startswith("CUST"):
        return read_dasilva(path, text)
    return read_lib(path, text)


def _read_text(path: Path) -> str:
    if not path.exists():
        raise FileNotFoundError(f"{path}: no such instance file")
    if path.is_dir():
        raise InstanceFormatError(f"{path}: is a directory, expected an instance file")
    try:
        return path.read_text()
    except UnicodeDecodeError as error:
        raise InstanceFormatError(f"{path}: not a text file ({error})") from None


def _tokens(path: Path, text: str) -> list[tuple[str, int]]:
    """Whitespace tokens with their 1-based line numbers; ``#`` starts a comment."""
    tokens = []
    for number, line in enumerate(text.splitlines(), start=1):
        for token in line.split("#", 1)[0].split():
            tokens.append((token, number))
    return tokens


def _number(path: Path, token: str, line: int, what: str) -> float:
    try:
        value = float(token)
    except ValueError:
        raise InstanceFormatError(f"{path}:{line}: {what}: {token!r} is not a number") from None
    if math.isnan(value):
        raise InstanceFormatError(f"{path}:{line}: {what} is NaN")
    return value


def read_lib(path: str | Path, text: str | None = None) -> ProblemData:
    """A LIB matrix file: ``N``, then an N x N matrix (row = from), then N ``ready due`` rows."""
    path = Path(path)
    text = _read_text(path) if text is None else text
    tokens = _tokens(path, text)
    if not tokens:
        raise InstanceFormatError(f"{path}: empty file, expected the number of nodes")
    head, line = tokens[0]
    try:
        n = int(head)
    except ValueError:
        raise InstanceFormatError(
            f"{path}:{line}: expected the number of nodes, got {head!r}"
        ) from None
    if n < 1:
        raise InstanceFormatError(f"{path}:{line}: number of nodes must be >= 1, got {n}")
    needed = 1 + n * n + 2 * n
    if len(tokens) < needed:
        last = tokens[-1][1]
        if len(tokens) < 1 + n * n:
            got = len(tokens) - 1
            raise InstanceFormatError(
                f"{path}:{last}: matrix for {n} nodes needs {n * n} numbers, file ends after {got}"
            )
        got = (len(tokens) - 1 - n * n) // 2
        raise InstanceFormatError(
            f"{path}:{last}: expected {n} time-window rows after the matrix, found {got}"
        )
    if len(tokens) > needed:
        token, extra_line = tokens[needed]
        raise InstanceFormatError(
            f"{path}:{extra_line}: unexpected {token!r} after the {n} time windows "
            f"(wrong node count {n}?)"
        )
    values = np.empty(needed - 1)
    for k, (token, tline) in enumerate(tokens[1:]):
        if k < n * n:
            what = f"matrix entry ({k // n}, {k % n})"
        else:
            node, side = divmod(k - n * n, 2)
            what = f"{'due' if side else 'ready'} time of node {node}"
        values[k] = _number(path, token, tline, what)
    _check_values(path, tokens, values, n)
    matrix = values[: n * n].reshape(n, n)
    windows = values[n * n :].reshape(n, 2)
    _check_matrix_row_lengths(path, text, n)
    return _build(path, matrix, windows[:, 0], windows[:, 1])


def _check_values(path: Path, tokens: list[tuple[str, int]], values: np.ndarray, n: int) -> None:
    """Negative travel times and bad windows, reported at their own line."""
    negative = np.flatnonzero(values[: n * n] < 0)
    if negative.size:
        k = int(negative[0])
        raise InstanceFormatError(
            f"{path}:{tokens[1 + k][1]}: durations[{k // n}][{k % n}] = {values[k]:g} is negative"
        )
    for node in range(n):
        k = n * n + 2 * node
        a, b = values[k], values[k + 1]
        line = tokens[1 + k][1]
        if a < 0:
            raise InstanceFormatError(f"{path}:{line}: node {node}: ready time {a:g} is negative")
        if a > b:
            raise InstanceFormatError(
                f"{path}:{line}: node {node}: ready time {a:g} is after due time {b:g}"
            )


def _check_matrix_row_lengths(path: Path, text: str, n: int) -> None:
    """A matrix row with the wrong number of entries usually means a wrong node count."""
    rows = [
        (number, line.split("#", 1)[0].split())
        for number, line in enumerate(text.splitlines(), start=1)
        if line.split("#", 1)[0].strip()
    ]
    for number, fields in rows[1 : 1 + n]:
        if len(fields) != n:
            raise InstanceFormatError(
                f"{path}:{number}: matrix row has {len(fields)} entries, expected {n}"
            )


def _build(path: Path, matrix: np.ndarray, ready: np.ndarray, due: np.ndarray) -> ProblemData:
    try:
        return ProblemData.from_windows(matrix, ready, due, name=path.name)
    except ValueError as error:
        raise InstanceFormatError(f"{path}: {error}") from None


def read_dasilva(path: str | Path, text: str | None = None) -> ProblemData:
    """A da Silva & Urrutia coordinate file, matrix built with their one triangle pass."""
    path = Path(path)
    text = _read_text(path) if text is None else text
    rows: list[list[float]] = []
    for number, line in enumerate(text.splitlines(), start=1):
        stripped = line.strip()
        if not stripped or stripped.startswith("#"):
            continue
        fields = stripped.split()
        if len(fields) != 7:
            raise InstanceFormatError(
                f"{path}:{number}: expected 7 columns (NUM X Y DEMAND READY DUE SERVICE), "
                f"got {len(fields)}"
            )
        names = ("node number", "x", "y", "demand", "ready time", "due date", "service time")
        values = [_number(path, f, number, name) for f, name in zip(fields, names)]
        if values[0] == 999:  # Dumas-style end marker
            break
        rows.append(values)
    if not rows:
        raise InstanceFormatError(f"{path}: no node rows after the header")
    table = np.array(rows)
    matrix = dasilva_matrix(table[:, 1], table[:, 2], table[:, 6])
    data = _build(path, matrix, table[:, 4], table[:, 5])
    return ProblemData(data.durations, data.windows, data.name, table[:, 6])


def dasilva_matrix(x: np.ndarray, y: np.ndarray, service: np.ndarray) -> np.ndarray:
    """``floor(euclid) + service_i``, then one i-j-k triangle pass (not Floyd-Warshall)."""
    dx = x[:, None] - x[None, :]
    dy = y[:, None] - y[None, :]
    matrix = np.floor(np.sqrt(dx * dx + dy * dy)) + service[:, None]
    np.fill_diagonal(matrix, 0.0)
    return _triangle_pass(matrix)


@njit(cache=True)
def _triangle_pass(c: np.ndarray) -> np.ndarray:  # pragma: no cover - compiled
    n = c.shape[0]
    for i in range(n):
        for j in range(n):
            for k in range(n):
                if c[i, j] > c[i, k] + c[k, j]:
                    c[i, j] = c[i, k] + c[k, j]
    return c

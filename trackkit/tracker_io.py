"""Reading and writing the text exports of the Tracker video-analysis tool.

The format (as exported by Tracker's "Export Data" with tab delimiters)::

    mass_A                 <- the track name
    t   x   y   v          <- column names
    0.400   -0.128  0.09238 0.0
    0.433   0.529   -0.230  21.57
    ...

Cells are separated by tabs; values written by hand or by other tools may also be separated by
spaces, so a tab-delimited cell holding several space-separated numbers is split into several
cells. An empty tab-delimited cell, and missing cells at the end of a row, are undefined values
(Tracker leaves them blank, e.g. a velocity at the first frame) and read as NaN. A UTF-8 byte
order mark may lead and blank lines may trail. Units are whatever the Tracker project used (the
study's drone tracks: s, m, m, m/s).
"""

from __future__ import annotations

import logging
import math
import os
import re
import tempfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Mapping

import numpy as np
import pandas as pd

logger = logging.getLogger(__name__)

__all__ = ["TrackerTrack", "read_tracker", "write_tracker"]

_REQUIRED = ("t", "x", "y")
_COLUMN_NAME = re.compile(r"^\S+$")


@dataclass(frozen=True, eq=False)
class TrackerTrack:
    """One track read from a Tracker export.

    Attributes
    ----------
    name : str
        Track name (the file's first line), e.g. ``"mass_A"``.
    t : ndarray, shape (N,)
        Time column (s in the study's exports); NaN where the cell was blank.
    x, y : ndarray, shape (N,)
        Position columns (m); NaN where blank.
    extra : dict of str to ndarray, shape (N,)
        Every other column by its header name, in file order (e.g. ``"v"``).
    """

    name: str
    t: np.ndarray
    x: np.ndarray
    y: np.ndarray
    extra: dict[str, np.ndarray] = field(default_factory=dict)

    @property
    def xy(self) -> np.ndarray:
        """Positions, shape (N, 2)."""
        return np.column_stack([self.x, self.y])

    def __len__(self) -> int:
        return len(self.t)

    def to_frame(self) -> pd.DataFrame:
        """Columns ``t, x, y`` followed by the extra columns."""
        return pd.DataFrame({"t": self.t, "x": self.x, "y": self.y, **self.extra})


def _cells(line: str) -> list[str]:
    """Split a data row into cells: tabs delimit, spaces inside a tab cell separate values too."""
    cells: list[str] = []
    for chunk in line.split("\t"):
        tokens = chunk.split()
        cells.extend(tokens if tokens else [""])
    return cells


def _parse_number(cell: str, path: Path, lineno: int, column: str) -> float:
    if cell == "":
        return math.nan
    try:
        return float(cell)
    except ValueError:
        raise ValueError(f"{path}:{lineno}: column {column!r}: cannot read {cell!r} as a number") from None


def read_tracker(path) -> TrackerTrack:
    """Read a Tracker text export.

    Parameters
    ----------
    path : str or os.PathLike
        The exported ``.txt`` file.

    Returns
    -------
    TrackerTrack
        Its name and columns; blank cells are NaN. A file without a name line (starting with the
        column names) gets the file's stem as the name.

    Raises
    ------
    ValueError
        If the file is missing or not UTF-8, the header lacks ``t``, ``x`` or ``y`` or repeats a
        name, or a row has more cells than the header or a cell that is not a number; the
        message names the file and line number.
    """
    path = Path(path)
    if not path.is_file():
        raise ValueError(f"Tracker file {path}: no such file")
    try:
        text = path.read_bytes().decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise ValueError(f"Tracker file {path}: not UTF-8 text ({exc})") from None
    numbered = [(i + 1, line) for i, line in enumerate(text.splitlines()) if line.strip()]
    if not numbered:
        raise ValueError(f"Tracker file {path}: empty")

    lineno, first = numbered[0]
    if set(_REQUIRED) <= set(first.split()):
        name, header_at = path.stem, 0
    else:
        name, header_at = first.strip(), 1
    if header_at >= len(numbered):
        raise ValueError(f"Tracker file {path}:{lineno}: a track name but no column names follow")
    header_lineno, header_line = numbered[header_at]
    columns = header_line.split()
    missing = [c for c in _REQUIRED if c not in columns]
    if missing:
        raise ValueError(
            f"{path}:{header_lineno}: the column names {columns} lack {missing}; "
            "expected a header like 't x y v'"
        )
    repeated = sorted({c for c in columns if columns.count(c) > 1})
    if repeated:
        raise ValueError(f"{path}:{header_lineno}: repeated column names {repeated}")

    rows = numbered[header_at + 1:]
    values = np.full((len(rows), len(columns)), np.nan)
    for row, (lineno, line) in enumerate(rows):
        cells = _cells(line)
        # Trailing blanks of a tab-delimited row (an undefined last value) are not extra cells.
        while len(cells) > len(columns) and cells[-1] == "":
            cells.pop()
        if len(cells) > len(columns):
            raise ValueError(
                f"{path}:{lineno}: {len(cells)} cells but {len(columns)} columns {columns}: {line!r}"
            )
        for column, cell in enumerate(cells):
            values[row, column] = _parse_number(cell, path, lineno, columns[column])

    data = {c: values[:, i].copy() for i, c in enumerate(columns)}
    logger.debug("read %d rows of track %r from %s", len(rows), name, path)
    return TrackerTrack(
        name=name,
        t=data.pop("t"),
        x=data.pop("x"),
        y=data.pop("y"),
        extra=data,
    )


def _column(values, name: str, length: int | None) -> np.ndarray:
    try:
        array = np.asarray(values, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"{name}: expected numbers") from None
    if array.ndim != 1:
        raise ValueError(f"{name}: expected shape (N,), got shape {array.shape}")
    if length is not None and len(array) != length:
        raise ValueError(f"{name}: expected {length} values (the length of t), got {len(array)}")
    if np.any(np.isinf(array)):
        raise ValueError(f"{name}: infinite values cannot be written (NaN is written as a blank cell)")
    return array


def _format(value: float) -> str:
    # repr gives the shortest text that reads back as the same float.
    return "" if math.isnan(value) else repr(float(value))


def write_tracker(path, t, x, y, *, name: str = "mass_A", extra: Mapping[str, object] | None = None) -> Path:
    """Write a track in Tracker's tab-delimited text export format.

    Parameters
    ----------
    path : str or os.PathLike
        Output file; its folder must exist. Written atomically (a temporary file in the same
        folder, then ``os.replace``).
    t, x, y : array_like, shape (N,)
        Columns ``t`` (finite), ``x``, ``y``; NaN in ``x``, ``y`` is written as a blank cell.
    name : str
        Track name, the first line; one line, not blank.
    extra : mapping of str to array_like, shape (N,), optional
        Further columns after ``y`` in the mapping's order; names without whitespace, not
        ``t``, ``x`` or ``y``.

    Returns
    -------
    pathlib.Path
        The written file.

    Raises
    ------
    ValueError
        On a bad name, column name or column length, infinite values, or a missing folder.
    """
    path = Path(path)
    if not isinstance(name, str) or not name.strip() or name.splitlines() != [name]:
        raise ValueError(f"name: expected a one-line, non-blank track name, got {name!r}")
    if name.strip() != name:
        raise ValueError(f"name: leading or trailing whitespace would not survive a read, got {name!r}")
    if set(_REQUIRED) <= set(name.split()):
        raise ValueError(f"name: {name!r} would be read as a header line")
    t = _column(t, "t", None)
    if np.any(np.isnan(t)):
        raise ValueError("t: times must be defined (a row of blanks would be read as a blank line)")
    columns = {"t": t, "x": _column(x, "x", len(t)), "y": _column(y, "y", len(t))}
    for key, values in (extra or {}).items():
        if not isinstance(key, str) or not _COLUMN_NAME.match(key):
            raise ValueError(f"extra: column name {key!r} must be a non-empty string without whitespace")
        if key in columns:
            raise ValueError(f"extra: column name {key!r} clashes with a standard column")
        columns[key] = _column(values, f"extra[{key!r}]", len(t))
    if not path.parent.is_dir():
        raise ValueError(f"path: folder {path.parent} does not exist")

    table = np.column_stack(list(columns.values())) if len(t) else np.empty((0, len(columns)))
    lines = [name, "\t".join(columns)]
    lines += ["\t".join(_format(v) for v in row) for row in table]
    text = "\n".join(lines) + "\n"

    handle = tempfile.NamedTemporaryFile(
        "w", encoding="utf-8", newline="\n", dir=path.parent, prefix=f".{path.name}.", suffix=".tmp", delete=False
    )
    try:
        with handle:
            handle.write(text)
            handle.flush()
            os.fsync(handle.fileno())
        os.replace(handle.name, path)
    except BaseException:
        Path(handle.name).unlink(missing_ok=True)
        raise
    logger.debug("wrote %d rows of track %r to %s", len(t), name, path)
    return path

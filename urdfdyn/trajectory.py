"""Trajectory CSV files: reading, streaming, differentiation, writing.

The input format (the contract the ``urdfdyn inverse`` command documents):

* A header row, then one row per sample. Columns may come in any order; whitespace
  around cells and CRLF line ends are accepted; the file is UTF-8 (a BOM is allowed).
  Fields may be quoted (``"..."``) as in RFC 4180, but a field cannot span lines.
* ``t``: optional, time in seconds.
* ``q_J`` for every coordinate ``J`` of the model (``model.joint_names``): required,
  rad (revolute, continuous; continuous joints are a plain angle, any value) or m
  (prismatic).
* ``qd_J`` and ``qdd_J``: optional; each group is all-or-none across the joints. A missing
  group is derived by differentiating the previous level with respect to ``t``
  (:func:`gradient`: second order accurate on non-uniform spacing, central differences
  inside, second order one-sided differences at the ends), which needs ``t`` strictly
  increasing and at least 3 rows.
* A column ``q_X``/``qd_X``/``qdd_X`` whose ``X`` is no joint, a fixed joint or a coupled
  mimic joint is an error. A column name is ``(level, J)`` when it equals ``prefix + J``;
  the prefixes ``q_``, ``qd_``, ``qdd_`` differ at their second or third character, so a
  name has exactly one reading (``qd_x`` is qd of ``x``; q of joint ``d_x`` is ``q_d_x``).
* Every other column is ignored (:attr:`Layout.ignored`); its cells are not checked.
* Blank lines at the very end of the file are ignored; anywhere else they are an error.

The input may be a regular file or anything readable once that is not a directory (a pipe
such as ``<(cmd)`` or ``/dev/stdin``, a character device); ``-`` is standard input, named
``<stdin>`` in messages. Such an input is copied to an anonymous temporary file as it is read
(memory stays bounded).

Every problem raises :class:`urdfdyn.errors.TrajectoryError` with a one-line message naming the
file and the line (1 = the header) and column, e.g.::

    traj.csv: line 17, column 'q_elbow': 'abc' is not a number

Files are read in chunks (:func:`iter_chunks`), so memory does not grow with the file's
length; the result of the differentiation does not depend on the chunk size (bit for bit).

Torque tables (the input of ``urdfdyn forward``, :func:`read_torques`) follow the same cell
rules with other columns: ``t`` (required, strictly increasing, uniform or not) and ``tau_J``
for every coordinate ``J`` (N*m or N), at least 2 rows; a ``tau_X`` column whose ``X`` is no
coordinate is an error, every other column is ignored. :func:`trajectory_header` and
:func:`format_rows` write a trajectory (t, q_J, qd_J, qdd_J) in the input format above.
"""

from __future__ import annotations

import csv
import difflib
import io
import itertools
import os
import shutil
import stat
import sys
import tempfile
from collections.abc import Iterable, Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass, field, replace
from typing import Any, Protocol, TextIO

import numpy as np

from urdfdyn.errors import TrajectoryError

__all__ = [
    "DEFAULT_CHUNK_ROWS",
    "Chunk",
    "Layout",
    "TorqueLayout",
    "Torques",
    "Trajectory",
    "atomic_output",
    "format_rows",
    "gradient",
    "iter_chunks",
    "output_header",
    "read_columns",
    "read_torque_columns",
    "read_torques",
    "read_trajectory",
    "trajectory_header",
    "write_csv",
]

DEFAULT_CHUNK_ROWS = 16384
"""Rows parsed (and handed to one batched dynamics call) at a time."""

_PREFIXES = (("qdd_", 2), ("qd_", 1), ("q_", 0))
_LEVEL_PREFIX = ("q_", "qd_", "qdd_")
# Rows of look-ahead and look-behind the chunked differentiation keeps (see _Differentiator).
_LAG = 3


class ModelLike(Protocol):
    """What this module needs of a model: :class:`urdfdyn.Model` satisfies it.

    ``joint_names`` is required; ``joints`` (with ``name``, ``coordinate``, ``mimic``) and
    ``urdf_joints`` (``(name, type, parent_link, child_link)``) are used, when present, to
    explain why a column naming a fixed or coupled mimic joint is rejected;
    ``rejected_columns`` (``{joint name: reason}``), when present, names further joints whose
    columns are refused with that reason.
    """

    joint_names: Sequence[str]


# --------------------------------------------------------------------------------------------
# Header


@dataclass(frozen=True)
class Layout:
    """How the columns of a trajectory CSV map onto a model (the result of the header).

    Column indices are 0-based positions in a row. ``qd``/``qdd`` are ``None`` when the group
    is absent and will be derived.
    """

    path: str
    """The file name, as given (used in messages)."""
    header: tuple[str, ...]
    """The column names, whitespace stripped."""
    joint_names: tuple[str, ...]
    """The model's coordinates, the order of the q/qd/qdd arrays."""
    t: int | None
    q: tuple[int, ...]
    qd: tuple[int, ...] | None
    qdd: tuple[int, ...] | None
    ignored: tuple[str, ...]
    """Names of the columns that are not used, in file order."""
    header_bytes: int
    """Size of the header line in bytes (where the data starts)."""
    spool: _Spool | None = field(default=None, repr=False, compare=False)
    """For an input that can be read only once (a pipe, ``-``): the copy of it that
    :func:`iter_chunks` reads the rows from."""

    @property
    def ncols(self) -> int:
        """Number of fields every row must have."""
        return len(self.header)

    @property
    def derives(self) -> bool:
        """True when qd or qdd has to be derived from ``t``."""
        return self.qd is None or self.qdd is None

    @property
    def used(self) -> tuple[int, ...]:
        """The parsed columns in array order: t (if any), q, qd (if any), qdd (if any)."""
        cols: list[int] = [] if self.t is None else [self.t]
        cols += self.q
        cols += self.qd or ()
        cols += self.qdd or ()
        return tuple(cols)

    def describe(self, col: int) -> str:
        """``column 'name'`` for messages."""
        return f"column {self.header[col]!r}"


def _fixed_and_mimic(model: Any) -> tuple[set[str], dict[str, str], set[str]]:
    """(fixed joint names, {coupled mimic joint: description}, every URDF joint name)."""
    fixed: set[str] = set()
    every: set[str] = set(model.joint_names)
    for j in getattr(model, "urdf_joints", ()) or ():
        name, jtype = j[0], j[1]
        every.add(name)
        if jtype == "fixed":
            fixed.add(name)
    mimic: dict[str, str] = {}
    # A model may name further joints whose columns are refused, with the reason (e.g. the
    # dependent coordinates of a closed chain).
    for name, why in (getattr(model, "rejected_columns", None) or {}).items():
        every.add(name)
        mimic[name] = why
    for j in getattr(model, "joints", ()) or ():
        every.add(j.name)
        m = getattr(j, "mimic", None)
        if m is not None and getattr(j, "coordinate", 0) < 0 and j.name not in mimic:
            mimic[j.name] = (
                f"joint {j.name!r} is a coupled mimic of {m.joint!r} "
                f"(multiplier {m.multiplier:g}, offset {m.offset:g}); "
                f"give only the columns of {m.joint!r}"
            )
    return fixed, mimic, every


def _split_header(path: str, raw: bytes) -> list[str]:
    if raw.startswith(b"\xef\xbb\xbf"):
        raw = raw[3:]
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as e:
        raise TrajectoryError(f"{path}: line 1: not valid UTF-8 ({e.reason})") from None
    text = text.rstrip("\r\n")
    if not text.strip():
        raise TrajectoryError(f"{path}: line 1: the header row is empty")
    try:
        fields = next(csv.reader([text], strict=True))
    except csv.Error as e:
        raise TrajectoryError(f"{path}: line 1: malformed header ({e})") from None
    return [f.strip() for f in fields]


def _check_names(path: str, names: list[str]) -> None:
    """No empty and no duplicate column names."""
    seen: dict[str, int] = {}
    for i, name in enumerate(names):
        if name == "":
            raise TrajectoryError(f"{path}: line 1, column {i + 1}: empty column name")
        if name in seen:
            raise TrajectoryError(
                f"{path}: line 1: duplicate column {name!r} (columns {seen[name] + 1} and {i + 1})"
            )
        seen[name] = i


def _unknown_joint(
    where: str, prefix: str, joint: str, joint_names: Sequence[str]
) -> TrajectoryError:
    """The error for a column ``prefix + joint`` that names no joint, with the closest."""
    guess = difflib.get_close_matches(joint, joint_names, n=1)
    hint = f" (did you mean {prefix + guess[0]!r}?)" if guess else ""
    return TrajectoryError(f"{where}: no joint named {joint!r}{hint}")


def _coordinate_of(
    where: str, joint: str, fixed: set[str], mimic: dict[str, str], coord: dict[str, int]
) -> int:
    """The coordinate that a column of URDF joint ``joint`` names; otherwise why not (a
    fixed joint, a coupled mimic joint)."""
    if joint in fixed:
        raise TrajectoryError(f"{where}: joint {joint!r} is fixed and has no coordinate")
    if joint in mimic:
        raise TrajectoryError(f"{where}: {mimic[joint]}")
    if joint not in coord:  # pragma: no cover - a joint neither moving, fixed nor mimic
        raise TrajectoryError(f"{where}: joint {joint!r} is not a coordinate of the model")
    return coord[joint]


def _parse_header(path: str, names: list[str], model: ModelLike, header_bytes: int) -> Layout:
    joint_names = tuple(model.joint_names)
    fixed, mimic, every = _fixed_and_mimic(model)
    coord = {n: i for i, n in enumerate(joint_names)}

    _check_names(path, names)

    t_col: int | None = None
    groups: list[dict[int, int]] = [{}, {}, {}]  # level -> {coordinate: column}
    ignored: list[str] = []
    for i, name in enumerate(names):
        if name == "t":
            t_col = i
            continue
        readings = [
            (level, name[len(p):])
            for p, level in _PREFIXES
            if name.startswith(p) and name[len(p):] in every
        ]
        where = f"{path}: line 1, column {name!r}"
        if len(readings) > 1:  # pragma: no cover - impossible: no prefix is another's start
            alts = " and ".join(
                f"{_LEVEL_PREFIX[lv][:-1]} of joint {j!r}" for lv, j in readings
            )
            raise TrajectoryError(f"{where}: ambiguous, it can mean {alts}")
        if not readings:
            if any(name.startswith(p) for p, _ in _PREFIXES):
                prefix = next(p for p, _ in _PREFIXES if name.startswith(p))
                raise _unknown_joint(where, prefix, name[len(prefix):], joint_names)
            ignored.append(name)
            continue
        level, joint = readings[0]
        groups[level][_coordinate_of(where, joint, fixed, mimic, coord)] = i

    def missing(level: int) -> list[str]:
        return [
            f"{_LEVEL_PREFIX[level] + j!r}" for k, j in enumerate(joint_names)
            if k not in groups[level]
        ]

    gone = missing(0)
    if gone:
        s = "s" if len(gone) > 1 else ""
        raise TrajectoryError(f"{path}: line 1: missing column{s} {', '.join(gone)}")
    cols: list[tuple[int, ...] | None] = [tuple(groups[0][k] for k in range(len(joint_names)))]
    for level in (1, 2):
        if not groups[level]:
            cols.append(None)
            continue
        gone = missing(level)
        if gone:
            p = _LEVEL_PREFIX[level]
            raise TrajectoryError(
                f"{path}: line 1: {p}* columns must be given for every joint or none; "
                f"missing {', '.join(gone)}"
            )
        cols.append(tuple(groups[level][k] for k in range(len(joint_names))))

    layout = Layout(
        path=path, header=tuple(names), joint_names=joint_names, t=t_col, q=cols[0],
        qd=cols[1], qdd=cols[2], ignored=tuple(ignored), header_bytes=header_bytes,
    )
    if layout.derives and t_col is None and joint_names:
        need = " and ".join(
            _LEVEL_PREFIX[lv] + "*" for lv, c in ((1, layout.qd), (2, layout.qdd)) if c is None
        )
        raise TrajectoryError(
            f"{path}: line 1: no 't' column, so {need} cannot be derived "
            f"(add a 't' column or the {need} columns)"
        )
    return layout


STDIN = "-"
"""The input name that means standard input (named ``<stdin>`` in messages)."""


def _label(name: str) -> str:
    """The name of the input ``name`` in messages."""
    return "<stdin>" if name == STDIN else name


class _Spool:
    """An anonymous temporary copy of an input that can be read only once (a pipe, a
    character device, standard input), so that its header and its rows can be read apart
    (memory stays bounded: the copy is on disk)."""

    def __init__(self, source: Any) -> None:
        self.file = tempfile.TemporaryFile()
        shutil.copyfileobj(source, self.file, 1 << 20)
        self.file.flush()

    def reopen(self) -> io.BufferedReader:
        """A new reader of the copy, at its start (the callers close it)."""
        fb = open(os.dup(self.file.fileno()), "rb")
        fb.seek(0)
        return fb

    def __del__(self) -> None:
        self.file.close()


def _open_spool(name: str) -> tuple[io.BufferedReader, _Spool | None]:
    """Open the input ``name`` (a path or :data:`STDIN`) for reading bytes.

    A regular file is opened as is; anything else that is readable and not a directory
    (a pipe such as ``<(cmd)`` or ``/dev/stdin``, a character device, ``-``) is copied once
    into a :class:`_Spool`, returned with the reader so that later reads reuse it.
    """
    label = _label(name)
    try:
        if name == STDIN:
            spool = _Spool(sys.stdin.buffer)
            return spool.reopen(), spool
        fb = open(name, "rb")  # the callers close it
    except FileNotFoundError:
        raise TrajectoryError(f"{label}: no such file") from None
    except IsADirectoryError:
        raise TrajectoryError(f"{label}: is a directory, not a CSV file") from None
    except OSError as e:
        raise TrajectoryError(f"{label}: cannot read ({e.strerror or e})") from None
    if stat.S_ISREG(os.fstat(fb.fileno()).st_mode):
        return fb, None
    try:
        with fb:
            spool = _Spool(fb)
    except IsADirectoryError:
        raise TrajectoryError(f"{label}: is a directory, not a CSV file") from None
    except OSError as e:
        raise TrajectoryError(f"{label}: cannot read ({e.strerror or e})") from None
    return spool.reopen(), spool


def _open(name: str) -> io.BufferedReader:
    """:func:`_open_spool` without the spool (for inputs read once from start to end)."""
    return _open_spool(name)[0]


def _header_names(path: str, fb: io.BufferedReader) -> tuple[list[str], int]:
    """(column names, size of the header line in bytes) of the open file ``fb``."""
    try:
        raw = fb.readline()
    except OSError as e:  # e.g. EISDIR on some platforms
        raise TrajectoryError(f"{path}: cannot read ({e.strerror or e})") from None
    if not raw:
        raise TrajectoryError(f"{path}: the file is empty")
    if not raw.strip() and not any(line.strip() for line in fb):
        raise TrajectoryError(f"{path}: the file is empty (only blank lines)")
    return _split_header(path, raw), len(raw)


def _read_header(path: str, fb: io.BufferedReader, model: ModelLike) -> Layout:
    names, header_bytes = _header_names(path, fb)
    return _parse_header(path, names, model, header_bytes)


def read_columns(path: str | os.PathLike[str], model: ModelLike) -> Layout:
    """Read and check the header of the trajectory CSV ``path`` against ``model``.

    Returns the :class:`Layout` (which column is t, q_J, qd_J, qdd_J; which are ignored).
    Raises :class:`~urdfdyn.errors.TrajectoryError` for a missing or empty file, duplicate
    columns, a ``q_``/``qd_``/``qdd_`` column naming no coordinate, a missing ``q_`` column,
    a partial ``qd_``/``qdd_`` group, or derivatives to derive without a ``t`` column.
    """
    name = os.fspath(path)
    fb, spool = _open_spool(name)
    with fb:
        layout = _read_header(_label(name), fb, model)
    return layout if spool is None else replace(layout, spool=spool)


# --------------------------------------------------------------------------------------------
# Cells


def _cell_value(cell: str) -> float | None:
    """The number in ``cell`` or None; accepts exactly what numpy.loadtxt accepts."""
    s = cell.strip()
    if not s or not s.isascii() or "_" in s:
        return None
    try:
        return float(s)
    except ValueError:
        return None


def _cell_problem(cell: str) -> str | None:
    s = cell.strip()
    if not s:
        return "empty cell"
    v = _cell_value(s)
    if v is None:
        return f"{s!r} is not a number"
    if not np.isfinite(v):
        return f"{s!r} is not a finite number"
    return None


@dataclass
class _Raw:
    first_line: int
    values: np.ndarray  # (n, len(layout.used))
    t_text: list[str] | None
    bytes_done: int


class _Reader:
    """Parses the data rows of one file chunk by chunk (after the header)."""

    def __init__(
        self, layout: Layout | TorqueLayout, fb: io.BufferedReader, chunk_rows: int
    ) -> None:
        self.layout = layout
        self.fb = fb
        self.chunk_rows = chunk_rows
        self.path = layout.path
        self.used = layout.used
        self.next_line = 2
        self.blank_line: int | None = None  # first of trailing blank lines seen so far

    def _decode(self, raw: list[bytes], first: int) -> list[str]:
        try:
            return [b.decode("utf-8") for b in raw]
        except UnicodeDecodeError:
            for i, b in enumerate(raw):
                try:
                    b.decode("utf-8")
                except UnicodeDecodeError as e:
                    raise TrajectoryError(
                        f"{self.path}: line {first + i}: not valid UTF-8 ({e.reason})"
                    ) from None
            raise  # pragma: no cover

    def _fields(self, line: str, quoted: bool) -> list[str]:
        if not quoted:
            return line.split(",")
        try:
            return next(csv.reader([line.rstrip("\r\n")], strict=True), [""])
        except csv.Error as e:
            raise TrajectoryError(f"{self.path}: line ?: malformed quoting ({e})") from None

    def _bad_row(self, lines: list[str], first: int, quoted: bool) -> int:
        """Index of the first line whose field count is wrong (-1 if none)."""
        ncols = self.layout.ncols
        for i, line in enumerate(lines):
            try:
                n = len(self._fields(line, quoted))
            except TrajectoryError as e:
                raise TrajectoryError(str(e).replace("line ?", f"line {first + i}")) from None
            if n != ncols or not line.strip():
                return i
        return -1

    def _trim_blank_tail(self, lines: list[str], first: int, quoted: bool) -> list[str]:
        """Check field counts; return ``lines`` without trailing blank lines (remembered)."""
        if self.blank_line is not None:
            if any(line.strip() for line in lines):
                raise TrajectoryError(f"{self.path}: line {self.blank_line}: empty line")
            return []
        ncols = self.layout.ncols
        if quoted:
            bad = self._bad_row(lines, first, quoted)
        else:
            counts = [line.count(",") for line in lines]
            ok = counts.count(ncols - 1) == len(counts)
            if ok and ncols == 1:
                ok = all(line.strip() for line in lines)
            bad = -1 if ok else self._bad_row(lines, first, quoted)
        if bad < 0:
            return lines
        if not lines[bad].strip():
            rest = lines[bad:]
            if not any(line.strip() for line in rest):
                self.blank_line = first + bad
                return lines[:bad]
            raise TrajectoryError(f"{self.path}: line {first + bad}: empty line")
        n = len(self._fields(lines[bad], quoted))
        raise TrajectoryError(
            f"{self.path}: line {first + bad}: {n} field{'s' if n != 1 else ''}, "
            f"expected {ncols} like the header"
        )

    def _locate(self, lines: list[str], first: int, quoted: bool) -> TrajectoryError:
        """The error for the first bad cell (in file order) of ``lines``."""
        used = sorted(self.used)
        for i, line in enumerate(lines):
            cells = self._fields(line, quoted)
            for c in used:
                problem = _cell_problem(cells[c])
                if problem:
                    return TrajectoryError(
                        f"{self.path}: line {first + i}, {self.layout.describe(c)}: {problem}"
                    )
        return TrajectoryError(  # pragma: no cover - loadtxt and _cell_value disagree
            f"{self.path}: lines {first}-{first + len(lines) - 1}: unreadable numbers"
        )

    def _parse(self, lines: list[str], first: int, quoted: bool) -> tuple[np.ndarray, list | None]:
        used = self.used
        n = len(lines)
        if not quoted:
            try:
                values = np.loadtxt(
                    lines, delimiter=",", usecols=used, dtype=np.float64, comments=None,
                    ndmin=2,
                ) if used else np.empty((n, 0))
            except ValueError:
                raise self._locate(lines, first, quoted) from None
            if values.shape != (n, len(used)):  # pragma: no cover - defensive
                raise self._locate(lines, first, quoted)
            ti = self.layout.t
            t_text = None if ti is None else [ln.split(",", ti + 1)[ti].strip() for ln in lines]
        else:
            rows = [self._fields(line, quoted) for line in lines]
            values = np.empty((n, len(used)))
            for i, cells in enumerate(rows):
                for k, c in enumerate(used):
                    v = _cell_value(cells[c])
                    if v is None:
                        raise self._locate(lines[i:i + 1], first + i, quoted)
                    values[i, k] = v
            ti = self.layout.t
            t_text = None if ti is None else [cells[ti].strip() for cells in rows]
        if not np.isfinite(values).all():
            i = int(np.argwhere(~np.isfinite(values))[0][0])
            raise self._locate(lines[i:i + 1], first + i, quoted)
        return values, t_text

    def __iter__(self) -> Iterator[_Raw]:
        fb = self.fb
        while True:
            raw = list(itertools.islice(fb, self.chunk_rows))
            if not raw:
                return
            first = self.next_line
            self.next_line += len(raw)
            lines = self._decode(raw, first)
            quoted = any('"' in line for line in lines)
            lines = self._trim_blank_tail(lines, first, quoted)
            if not lines:
                continue
            values, t_text = self._parse(lines, first, quoted)
            yield _Raw(first, values, t_text, fb.tell())


# --------------------------------------------------------------------------------------------
# Differentiation


def gradient(f: np.ndarray, t: np.ndarray) -> np.ndarray:
    """d f / d t along axis 0, second order accurate on non-uniform spacing.

    Central differences inside and second order one-sided differences at both ends: the
    formulas of ``numpy.gradient(f, t, axis=0, edge_order=2)`` for non-uniform ``t``. (For
    exactly uniform ``t`` numpy switches to the algebraically equal uniform formula, so the
    two can differ in the last bits; this function always uses the general one, which makes
    the result of every row depend only on the rows around it, hence chunk-independent.)

    ``f``: (N, ...) with N >= 3; ``t``: (N,) strictly increasing.

    >>> t = np.array([0.0, 0.5, 1.5, 3.0])
    >>> gradient(t**2, t)
    array([0., 1., 3., 6.])
    """
    f = np.asarray(f, dtype=np.float64)
    t = np.asarray(t, dtype=np.float64)
    n = f.shape[0]
    if n < 3 or t.shape != (n,):
        raise TrajectoryError(f"gradient needs at least 3 samples and t of shape ({n},)")
    shape = (-1,) + (1,) * (f.ndim - 1)
    dx = np.diff(t)
    out = np.empty_like(f)
    dx1 = dx[:-1]
    dx2 = dx[1:]
    a = (-(dx2) / (dx1 * (dx1 + dx2))).reshape(shape)
    b = ((dx2 - dx1) / (dx1 * dx2)).reshape(shape)
    c = (dx1 / (dx2 * (dx1 + dx2))).reshape(shape)
    out[1:-1] = a * f[:-2] + b * f[1:-1] + c * f[2:]
    dx1, dx2 = dx[0], dx[1]
    a0 = -(2.0 * dx1 + dx2) / (dx1 * (dx1 + dx2))
    b0 = (dx1 + dx2) / (dx1 * dx2)
    c0 = -dx1 / (dx2 * (dx1 + dx2))
    out[0] = a0 * f[0] + b0 * f[1] + c0 * f[2]
    dx1, dx2 = dx[-2], dx[-1]
    a1 = (dx2) / (dx1 * (dx1 + dx2))
    b1 = -(dx2 + dx1) / (dx1 * dx2)
    c1 = (2.0 * dx2 + dx1) / (dx2 * (dx1 + dx2))
    out[-1] = a1 * f[-3] + b1 * f[-2] + c1 * f[-1]
    return out


@dataclass(frozen=True)
class Chunk:
    """Consecutive rows of a trajectory, every array in model coordinate order.

    Iterating gives ``(t, q, qd, qdd)``, so ``for t, q, qd, qdd in iter_chunks(...)`` works.
    """

    t: np.ndarray | None
    """(N,) seconds, or None if the file has no t column."""
    q: np.ndarray
    """(N, nq) positions."""
    qd: np.ndarray
    """(N, nq) velocities (read or derived)."""
    qdd: np.ndarray
    """(N, nq) accelerations (read or derived)."""
    t_text: list[str] | None
    """The t cells exactly as written in the file (whitespace stripped), or None."""
    first_line: int
    """Line number of the first row (the header is line 1)."""
    bytes_done: int
    """Bytes of the file read so far (for progress reports)."""

    def __iter__(self) -> Iterator[np.ndarray | None]:
        return iter((self.t, self.q, self.qd, self.qdd))

    @property
    def n_rows(self) -> int:
        """Number of rows N."""
        return int(self.q.shape[0])


class _Differentiator:
    """Turns raw chunks into chunks with qd/qdd filled, derived where needed.

    Row i of a derivative of a derivative depends on rows i-2..i+2 (i-3..i+3 near the file's
    ends, through the one-sided formulas), so each window holds _LAG already-emitted rows of
    context before the rows to emit and rows are emitted _LAG rows behind what has been read;
    every value is then computed by the same arithmetic as on the whole file.
    """

    def __init__(self, layout: Layout) -> None:
        self.layout = layout
        nq = len(layout.joint_names)
        it = 0 if layout.t is None else 1
        self.sl_q = slice(it, it + nq)
        k = it + nq
        self.sl_qd: slice | None = None
        if layout.qd is not None:
            self.sl_qd = slice(k, k + nq)
            k += nq
        self.sl_qdd: slice | None = None if layout.qdd is None else slice(k, k + nq)

    def split(self, raw: _Raw) -> Chunk:
        v = raw.values
        t = v[:, 0].copy() if self.layout.t is not None else None
        q = v[:, self.sl_q]
        assert self.sl_qd is not None and self.sl_qdd is not None
        return Chunk(t, q, v[:, self.sl_qd], v[:, self.sl_qdd], raw.t_text, raw.first_line,
                     raw.bytes_done)

    def _check_t(self, t: np.ndarray, t_text: list[str], first_line: int) -> None:
        bad = np.flatnonzero(np.diff(t) <= 0)
        if bad.size:
            i = int(bad[0]) + 1
            path = self.layout.path
            raise TrajectoryError(
                f"{path}: line {first_line + i}, column 't': t = {t_text[i]} is not greater "
                f"than t = {t_text[i - 1]} on line {first_line + i - 1} (t must be strictly "
                f"increasing to derive the missing qd_*/qdd_* columns)"
            )

    def _derive(self, t: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        q = v[:, self.sl_q]
        # Huge finite cells can overflow: reported by _check_derived, not as numpy warnings.
        with np.errstate(over="ignore", invalid="ignore"):
            qd = v[:, self.sl_qd] if self.sl_qd is not None else gradient(q, t)
            qdd = v[:, self.sl_qdd] if self.sl_qdd is not None else gradient(qd, t)
        return qd, qdd

    def _check_derived(self, qd: np.ndarray, qdd: np.ndarray, first_line: int) -> None:
        """A derived qd/qdd that overflowed (cells too large) is an error naming the first
        such row's line."""
        first: tuple[int, int, np.ndarray] | None = None  # (row, level, values)
        for level, values, given in ((1, qd, self.sl_qd), (2, qdd, self.sl_qdd)):
            if given is not None:
                continue
            rows = np.flatnonzero(~np.isfinite(values).all(axis=1))
            if rows.size and (first is None or rows[0] < first[0]):
                first = (int(rows[0]), level, values)
        if first is not None:
            i, level, values = first
            k = int(np.flatnonzero(~np.isfinite(values[i]))[0])
            col = _LEVEL_PREFIX[level] + self.layout.joint_names[k]
            raise TrajectoryError(
                f"{self.layout.path}: line {first_line + i}: the derived {col} is not "
                f"finite (the values it is derived from are too large)"
            )

    def run(self, raws: Iterable[_Raw]) -> Iterator[Chunk]:
        path = self.layout.path
        # The window: consecutive rows of the file, the first on line win_first.
        win_v: np.ndarray | None = None
        win_text: list[str] = []
        win_first = 2  # line of the window's first row
        emitted = 0  # rows of the window already emitted (its first `emitted` rows)
        total = 0
        bytes_done = 0
        it = iter(raws)
        nxt = next(it, None)
        while nxt is not None:
            raw, nxt = nxt, next(it, None)
            last = nxt is None
            total += raw.values.shape[0]
            bytes_done = raw.bytes_done
            assert raw.t_text is not None
            if win_v is None:
                win_v, win_text, win_first = raw.values, list(raw.t_text), raw.first_line
            else:
                win_v = np.concatenate([win_v, raw.values])
                win_text = win_text + raw.t_text
            n = win_v.shape[0]
            t = win_v[:, 0]
            self._check_t(t, win_text, win_first)
            if last and total < 3:
                raise TrajectoryError(
                    f"{path}: {total} data row{'s' if total != 1 else ''}; deriving the "
                    f"missing qd_*/qdd_* columns from t needs at least 3"
                )
            end = n if last else n - _LAG  # window rows [emitted, end) are final now
            if end > emitted and n >= 3:
                qd, qdd = self._derive(t, win_v)
                sl = slice(emitted, end)
                self._check_derived(qd[sl], qdd[sl], win_first + emitted)
                yield Chunk(
                    t[sl].copy(), win_v[sl, self.sl_q].copy(), qd[sl].copy(), qdd[sl].copy(),
                    win_text[sl], win_first + emitted, bytes_done,
                )
                emitted = end
            # Keep _LAG rows of context before the first row not yet emitted.
            keep = max(0, emitted - _LAG)
            if keep:
                win_v = win_v[keep:].copy()
                win_text = win_text[keep:]
                win_first += keep
                emitted -= keep


def _check_chunk_rows(chunk_rows: int) -> int:
    chunk_rows = int(chunk_rows)
    if chunk_rows < 1:
        raise ValueError("chunk_rows must be >= 1")
    return chunk_rows


def iter_chunks(
    path: str | os.PathLike[str],
    model: ModelLike,
    chunk_rows: int = DEFAULT_CHUNK_ROWS,
    layout: Layout | None = None,
) -> Iterator[Chunk]:
    """Stream the trajectory CSV ``path`` for ``model`` as :class:`Chunk` objects.

    Each chunk holds up to about ``chunk_rows`` consecutive rows with ``t`` (or None), ``q``,
    ``qd``, ``qdd`` as (N,) / (N, nq) float arrays in ``model.joint_names`` order; missing
    ``qd``/``qdd`` groups are derived with :func:`gradient` (identically for every
    ``chunk_rows``). Only a chunk (plus a few rows of overlap) is in memory at a time.

    ``layout``: the result of :func:`read_columns` for the same file and model, if already
    computed. Raises :class:`~urdfdyn.errors.TrajectoryError` (one-line message naming file,
    line and column) for every problem in the file, when the offending row is reached.
    """
    chunk_rows = _check_chunk_rows(chunk_rows)
    name = os.fspath(path)
    # A layout read from a pipe carries the pipe's copy: the rows are read from it.
    fb = layout.spool.reopen() if layout is not None and layout.spool else _open(name)
    with fb:
        if layout is None:
            layout = _read_header(_label(name), fb, model)
        else:
            fb.seek(layout.header_bytes)
        reader = _Reader(layout, fb, chunk_rows)
        diff = _Differentiator(layout)
        chunks = diff.run(reader) if layout.derives and layout.joint_names else (
            _with_zero_derivatives(diff, reader) if layout.derives else map(diff.split, reader)
        )
        rows = 0
        for chunk in chunks:
            rows += chunk.n_rows
            yield chunk
        if rows == 0:
            raise TrajectoryError(f"{_label(name)}: no data rows after the header")


def _with_zero_derivatives(diff: _Differentiator, reader: _Reader) -> Iterator[Chunk]:
    """A model without coordinates: nothing to derive."""
    for raw in reader:
        n = raw.values.shape[0]
        t = raw.values[:, 0].copy() if diff.layout.t is not None else None
        z = np.empty((n, 0))
        yield Chunk(t, z, z, z, raw.t_text, raw.first_line, raw.bytes_done)


@dataclass(frozen=True)
class Trajectory:
    """A whole trajectory in memory (see :func:`read_trajectory`)."""

    layout: Layout
    t: np.ndarray | None
    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray
    t_text: list[str] | None


def read_trajectory(
    path: str | os.PathLike[str], model: ModelLike, chunk_rows: int = DEFAULT_CHUNK_ROWS
) -> Trajectory:
    """Read the whole trajectory CSV ``path`` into memory (derivatives filled).

    Same rules and errors as :func:`iter_chunks`; use that for big files.
    """
    name = os.fspath(path)
    layout = read_columns(name, model)
    chunks = list(iter_chunks(name, model, chunk_rows, layout=layout))
    t = None if layout.t is None else np.concatenate([c.t for c in chunks])  # type: ignore[misc]
    t_text = None if layout.t is None else [s for c in chunks for s in c.t_text or ()]
    return Trajectory(
        replace(layout, spool=None), t, np.concatenate([c.q for c in chunks]),
        np.concatenate([c.qd for c in chunks]),
        np.concatenate([c.qdd for c in chunks]), t_text,
    )


# --------------------------------------------------------------------------------------------
# Torque tables (the input of ``urdfdyn forward``)


@dataclass(frozen=True)
class TorqueLayout:
    """How the columns of a torque CSV map onto a model: ``t`` and one ``tau_J`` per coordinate.

    Column indices are 0-based positions in a row.
    """

    path: str
    """The file name, as given (used in messages)."""
    header: tuple[str, ...]
    """The column names, whitespace stripped."""
    joint_names: tuple[str, ...]
    """The model's coordinates, the order of the tau array."""
    t: int
    tau: tuple[int, ...]
    """Column of ``tau_J`` for every coordinate J, in model order."""
    ignored: tuple[str, ...]
    """Names of the columns that are not used, in file order."""
    header_bytes: int
    """Size of the header line in bytes (where the data starts)."""

    @property
    def ncols(self) -> int:
        """Number of fields every row must have."""
        return len(self.header)

    @property
    def used(self) -> tuple[int, ...]:
        """The parsed columns in array order: t, then tau in model order."""
        return (self.t, *self.tau)

    def describe(self, col: int) -> str:
        """``column 'name'`` for messages."""
        return f"column {self.header[col]!r}"


@dataclass(frozen=True)
class Torques:
    """A torque table in memory (see :func:`read_torques`)."""

    layout: TorqueLayout
    t: np.ndarray
    """(N,) sample times, s, strictly increasing (N >= 2)."""
    tau: np.ndarray
    """(N, nq) joint forces in ``model.joint_names`` order (N*m or N)."""
    t_text: list[str]
    """The t cells exactly as written (whitespace stripped)."""

    @property
    def n_rows(self) -> int:
        """Number of rows N."""
        return int(self.t.shape[0])


_TAU = "tau_"


def _parse_torque_header(
    path: str, names: list[str], model: ModelLike, header_bytes: int
) -> TorqueLayout:
    joint_names = tuple(model.joint_names)
    fixed, mimic, every = _fixed_and_mimic(model)
    coord = {n: i for i, n in enumerate(joint_names)}
    _check_names(path, names)

    t_col: int | None = None
    tau_col: dict[int, int] = {}  # coordinate -> column
    ignored: list[str] = []
    for i, name in enumerate(names):
        if name == "t":
            t_col = i
            continue
        if not name.startswith(_TAU):
            ignored.append(name)
            continue
        joint = name[len(_TAU):]
        where = f"{path}: line 1, column {name!r}"
        if joint not in every:
            raise _unknown_joint(where, _TAU, joint, joint_names)
        tau_col[_coordinate_of(where, joint, fixed, mimic, coord)] = i

    if t_col is None:
        raise TrajectoryError(
            f"{path}: line 1: missing column 't' (the sample times; step k is t[k+1] - t[k])"
        )
    gone = [f"{_TAU + j!r}" for k, j in enumerate(joint_names) if k not in tau_col]
    if gone:
        s = "s" if len(gone) > 1 else ""
        raise TrajectoryError(f"{path}: line 1: missing column{s} {', '.join(gone)}")
    return TorqueLayout(
        path=path, header=tuple(names), joint_names=joint_names, t=t_col,
        tau=tuple(tau_col[k] for k in range(len(joint_names))), ignored=tuple(ignored),
        header_bytes=header_bytes,
    )


def read_torque_columns(path: str | os.PathLike[str], model: ModelLike) -> TorqueLayout:
    """Read and check the header of the torque CSV ``path`` against ``model``.

    Raises :class:`~urdfdyn.errors.TrajectoryError` for a missing or empty file, duplicate
    columns, no ``t`` column, a ``tau_`` column naming no coordinate (unknown, fixed or
    coupled mimic joint), or a missing ``tau_`` column.
    """
    name = _label(os.fspath(path))
    with _open(os.fspath(path)) as fb:
        names, header_bytes = _header_names(name, fb)
        return _parse_torque_header(name, names, model, header_bytes)


def read_torques(
    path: str | os.PathLike[str], model: ModelLike, chunk_rows: int = DEFAULT_CHUNK_ROWS
) -> Torques:
    """Read the torque CSV ``path`` (a ``t`` column and ``tau_J`` for every coordinate J of
    ``model``, any column order, other columns ignored) into memory.

    The cells obey the rules of :func:`iter_chunks` (finite numbers, quoting, blank lines only
    at the end); ``t`` must be strictly increasing (uniform or not) and there must be at least
    2 rows (one step). Only the used columns are kept in memory, parsed ``chunk_rows`` at a
    time. Raises :class:`~urdfdyn.errors.TrajectoryError` with a one-line message naming the
    file, the line (1 = the header) and the column.
    """
    chunk_rows = _check_chunk_rows(chunk_rows)
    name = _label(os.fspath(path))
    with _open(os.fspath(path)) as fb:
        names, header_bytes = _header_names(name, fb)
        layout = _parse_torque_header(name, names, model, header_bytes)
        blocks: list[np.ndarray] = []
        t_text: list[str] = []
        for raw in _Reader(layout, fb, chunk_rows):
            assert raw.t_text is not None
            # t strictly increasing, across the chunk boundary too.
            t = raw.values[:, 0]
            if blocks:
                t = np.concatenate([blocks[-1][-1:, 0], t])
            bad = np.flatnonzero(np.diff(t) <= 0)
            if bad.size:
                i = int(bad[0]) + (0 if blocks else 1)  # row of the chunk that is not greater
                line = raw.first_line + i
                before = raw.t_text[i - 1] if i > 0 else t_text[-1]
                raise TrajectoryError(
                    f"{name}: line {line}, column 't': t = {raw.t_text[i]} is not greater "
                    f"than t = {before} on line {line - 1} (t must be strictly increasing)"
                )
            blocks.append(raw.values)
            t_text += raw.t_text
    values = np.concatenate(blocks) if blocks else np.empty((0, len(layout.used)))
    n = values.shape[0]
    if n == 0:
        raise TrajectoryError(f"{name}: no data rows after the header")
    if n < 2:
        raise TrajectoryError(
            f"{name}: 1 data row; integrating needs at least 2 (a step is t[k+1] - t[k])"
        )
    return Torques(layout, values[:, 0].copy(), values[:, 1:].copy(), t_text)


# --------------------------------------------------------------------------------------------
# Output


def output_header(joint_names: Sequence[str], with_t: bool) -> str:
    """The header line of a torque CSV: ``t`` (if ``with_t``) then ``tau_J`` per coordinate.

    Names are quoted CSV-style only when they need it (a comma, quote or line break).

    >>> output_header(["a", "b,c"], True)
    't,tau_a,"tau_b,c"\\n'
    """
    buf = io.StringIO()
    cols = (["t"] if with_t else []) + [f"tau_{j}" for j in joint_names]
    csv.writer(buf, lineterminator="\n").writerow(cols)
    return buf.getvalue()


def trajectory_header(joint_names: Sequence[str], with_t: bool = True) -> str:
    """The header line of a trajectory CSV as ``urdfdyn inverse`` reads it: ``t`` (if
    ``with_t``), then ``q_J``, ``qd_J``, ``qdd_J`` for every coordinate, each group in model
    order. Names are quoted CSV-style only when they need it.

    >>> trajectory_header(["a", "b"])
    't,q_a,q_b,qd_a,qd_b,qdd_a,qdd_b\\n'
    """
    buf = io.StringIO()
    cols = (["t"] if with_t else []) + [p + j for p in _LEVEL_PREFIX for j in joint_names]
    csv.writer(buf, lineterminator="\n").writerow(cols)
    return buf.getvalue()


def format_rows(values: np.ndarray, t_text: Sequence[str] | None = None) -> str:
    """CSV text of the rows of ``values`` (N, m), each number as ``repr(float)`` (the shortest
    string that reads back to the same double), preceded by ``t_text[i]`` if given.

    >>> format_rows(np.array([[0.1, -2.0]]), ["0.50"])
    '0.50,0.1,-2.0\\n'
    """
    values = np.asarray(values, dtype=np.float64)
    n, m = values.shape
    if n == 0:
        return ""
    if t_text is not None and len(t_text) != n:
        raise ValueError("t_text must have one entry per row")
    if m == 0:
        return "\n" * n if t_text is None else "\n".join(t_text) + "\n"
    if t_text is None:
        fmt = ",".join(["%r"] * m) + "\n"
        return (fmt * n) % tuple(values.ravel().tolist())
    cells = np.empty((n, m + 1), dtype=object)
    cells[:, 0] = t_text
    cells[:, 1:] = values.tolist()
    fmt = "%s," + ",".join(["%r"] * m) + "\n"
    return (fmt * n) % tuple(cells.ravel().tolist())


def _output_target(name: str) -> tuple[str, bool]:
    """(the path to write, whether to write it atomically) for the output path ``name``.

    A regular file or a path that does not exist yet is written atomically; a symlink is
    followed to its target (which is then replaced, in the target's directory); anything else
    (a character device such as /dev/null, a FIFO, a /proc/self/fd link such as /dev/stdout
    that does not resolve to a real path) is written directly.
    """
    try:
        st: os.stat_result | None = os.stat(name)  # follows symlinks
    except FileNotFoundError:
        st = None
    except OSError as e:
        raise TrajectoryError(f"{name}: cannot write ({e.strerror or e})") from None
    if st is not None and stat.S_ISDIR(st.st_mode):
        raise TrajectoryError(f"{name}: is a directory")
    if st is not None and not stat.S_ISREG(st.st_mode):
        return name, False
    if not os.path.islink(name):
        return name, True
    target = os.path.realpath(name)
    if st is None:  # a dangling symlink: create its target
        return target, True
    try:
        same = os.path.samestat(os.stat(target), st)
    except OSError:
        same = False
    # A magic link (/proc/self/fd/N, /dev/stdout to a deleted file) has no real path.
    return (target, True) if same else (name, False)


@contextmanager
def atomic_output(path: str | os.PathLike[str]) -> Iterator[TextIO]:
    """Open ``path`` for writing text so that it appears only complete.

    For a regular file or a path that does not exist yet, writes go to a temporary file in
    the same directory, renamed over ``path`` when the ``with`` block ends normally; on an
    exception the temporary file is removed and an existing ``path`` is left untouched. A new
    file gets the permissions of a normally created one (0666 minus the umask), an existing
    one keeps its permissions. A symlink is followed: its target is replaced the same way
    (the link stays). Anything else that exists (a character device such as /dev/null, a
    FIFO, /dev/stdout on a pipe) is opened and written directly: there a partial output on
    an error is unavoidable. An empty name, a directory or a missing directory raises
    TrajectoryError.
    """
    name = os.fspath(path)
    if name == "":
        raise TrajectoryError("output file name is empty")
    target, atomic = _output_target(name)
    if not atomic:
        try:
            f = open(target, "w", encoding="utf-8", newline="\n")
        except OSError as e:
            raise TrajectoryError(f"{name}: cannot write ({e.strerror or e})") from None
        with f:
            yield f
        return
    directory = os.path.dirname(target) or "."
    if not os.path.isdir(directory):
        raise TrajectoryError(f"{name}: output directory {directory!r} does not exist")
    try:
        mode = stat.S_IMODE(os.stat(target).st_mode)
    except FileNotFoundError:
        umask = os.umask(0)
        os.umask(umask)
        mode = 0o666 & ~umask
    try:
        fd, tmp = tempfile.mkstemp(
            dir=directory, prefix="." + os.path.basename(target) + ".", suffix=".tmp"
        )
    except OSError as e:
        raise TrajectoryError(f"{name}: cannot write ({e.strerror or e})") from None
    try:
        os.chmod(tmp, mode)
        with open(fd, "w", encoding="utf-8", newline="\n") as f:
            yield f
        os.replace(tmp, target)
    except BaseException:
        try:
            os.unlink(tmp)
        except OSError:
            pass
        raise


def write_csv(
    out: str | os.PathLike[str] | TextIO,
    joint_names: Sequence[str],
    blocks: Iterable[tuple[Sequence[str] | None, np.ndarray]],
    with_t: bool,
) -> int:
    """Write a torque CSV: :func:`output_header`, then each block ``(t_text, tau)`` formatted
    by :func:`format_rows`. ``out`` is a path (written atomically via :func:`atomic_output`)
    or an open text file. Returns the number of rows written.
    """
    def emit(f: TextIO) -> int:
        f.write(output_header(joint_names, with_t))
        rows = 0
        for t_text, tau in blocks:
            f.write(format_rows(tau, t_text if with_t else None))
            rows += len(tau)
        return rows

    if isinstance(out, (str, os.PathLike)):
        with atomic_output(out) as f:
            return emit(f)
    return emit(out)

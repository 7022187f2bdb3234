"""Shared pieces of the urdfdyn command line: errors, model loading, progress, output."""

from __future__ import annotations

import math
import os
import sys
import time
import warnings
from collections.abc import Iterator
from contextlib import AbstractContextManager, contextmanager, nullcontext
from typing import Any, TextIO


class CliError(Exception):
    """An input problem: printed as one line on stderr, exit status 2."""


def _progress_clear() -> None:
    p = Progress.active
    if p is not None:
        p.close()


def error_line(message: str) -> None:
    """Print ``urdfdyn: error: <message>`` as one line on stderr."""
    _progress_clear()
    one_line = " ".join(str(message).split("\n")).strip()
    print(f"urdfdyn: error: {one_line}", file=sys.stderr, flush=True)


def note(message: str) -> None:
    """Print ``urdfdyn: <message>`` as one line on stderr."""
    print(f"urdfdyn: {message}", file=sys.stderr, flush=True)


def use_utf8(stream: TextIO) -> None:
    """CSV and JSON output are UTF-8 whatever the locale (joint names may be non-ASCII)."""
    try:
        stream.reconfigure(encoding="utf-8")  # type: ignore[attr-defined]
    except (AttributeError, ValueError):  # pragma: no cover - not a TextIOWrapper
        pass


def finite_vector(values: list[float] | None, what: str) -> tuple[float, ...] | None:
    if values is None:
        return None
    if not all(math.isfinite(v) for v in values):
        raise CliError(f"{what}: every component must be a finite number, got {values}")
    return tuple(values)


def input_size(path: str) -> int:
    """Size in bytes of the input ``path`` for the progress bar (0 for ``-`` or a pipe)."""
    try:
        return 0 if path == "-" else os.path.getsize(path)
    except OSError:
        return 0


def output_option(path: str | None) -> str | None:
    """The value of ``-o``/``--output``, refused when it is an empty name."""
    if path is not None and path.strip() == "":
        raise CliError("-o/--output: the file name is empty")
    return path


def note_ignored(layout: Any) -> None:
    """One line on stderr naming the CSV columns the command does not use, if any."""
    if layout.ignored:
        names = ", ".join(repr(c) for c in layout.ignored)
        s = "s" if len(layout.ignored) > 1 else ""
        note(f"{layout.path}: ignoring column{s} {names}")


def output_sink(output: str | None) -> AbstractContextManager[TextIO]:
    """Where the rows go: stdout (as UTF-8), or ``output`` written so that it appears only
    complete (:func:`urdfdyn.trajectory.atomic_output`)."""
    if output is None:
        use_utf8(sys.stdout)
        return nullcontext(sys.stdout)
    from urdfdyn import trajectory

    return trajectory.atomic_output(output)


@contextmanager
def reported_errors(output: str | None) -> Iterator[None]:
    """Library and file errors inside the block become one-line :class:`CliError`s naming
    the file (``output``, or stdout, when the error names none); a broken pipe passes."""
    from urdfdyn.errors import UrdfdynError

    try:
        yield
    except UrdfdynError as e:
        raise CliError(str(e)) from None
    except BrokenPipeError:
        raise
    except OSError as e:
        where = output if output is not None else "<stdout>"
        raise CliError(f"{e.filename or where}: {e.strerror or e}") from None


def first_non_finite(values: Any) -> int | None:
    """Index of the first row of the (N, m) array ``values`` with a non-finite cell, or None."""
    import numpy as np

    bad = np.flatnonzero(~np.isfinite(values).all(axis=1))
    return int(bad[0]) if bad.size else None


def load_model(path: str, *, mimic: bool = True, show_warnings: bool = True) -> Any:
    """urdfdyn.load(path) with every problem turned into a one-line CliError.

    The loader's UrdfWarnings are not printed by the warnings machinery (two lines each);
    they are in model.warnings, printed here one line each when ``show_warnings``.
    """
    import urdfdyn
    from urdfdyn.errors import UrdfdynError

    if os.path.isdir(path):
        raise CliError(f"{path}: is a directory, not a URDF file")
    if not os.path.exists(path):
        raise CliError(f"{path}: no such file")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", urdfdyn.UrdfWarning)
        try:
            model = urdfdyn.load(path, mimic=mimic)
        except UrdfdynError as e:
            raise CliError(str(e)) from None
        except OSError as e:
            raise CliError(f"{path}: cannot read ({e.strerror or e})") from None
    if show_warnings:
        for w in model.warnings:
            note(f"warning: {w}")
    return model


class Progress:
    """A one-line progress report on stderr (only constructed when stderr is a terminal)."""

    active: Progress | None = None

    def __init__(self, total_bytes: int, stream: TextIO | None = None,
                 interval: float = 0.2) -> None:
        self.total = max(int(total_bytes), 1)
        self.stream = stream or sys.stderr
        self.interval = interval
        self.last = 0.0
        self.start = time.monotonic()
        self.shown = False
        Progress.active = self

    @staticmethod
    def wanted(stream: TextIO | None = None) -> bool:
        s = stream or sys.stderr
        try:
            return s.isatty()
        except (AttributeError, ValueError):
            return False

    def update(self, rows: int, bytes_done: int, force: bool = False) -> None:
        now = time.monotonic()
        if not force and now - self.last < self.interval:
            return
        self.last = now
        frac = min(bytes_done / self.total, 1.0)
        width = 24
        bar = "#" * int(frac * width) + "-" * (width - int(frac * width))
        rate = rows / max(now - self.start, 1e-9)
        self.stream.write(
            f"\r[{bar}] {frac * 100:5.1f}%  {rows:,} rows  "
            f"{bytes_done / 1e6:.1f}/{self.total / 1e6:.1f} MB  {rate:,.0f} rows/s\x1b[K"
        )
        self.stream.flush()
        self.shown = True

    def close(self) -> None:
        if self.shown:
            self.stream.write("\r\x1b[K")
            self.stream.flush()
            self.shown = False
        Progress.active = None

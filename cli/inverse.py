"""``urdfdyn inverse ROBOT.urdf TRAJ.csv [-o OUT.csv] [--gravity GX GY GZ]
[--constraints FILE.json [--with-motion]]``."""

from __future__ import annotations

import argparse
import csv
import io
from collections.abc import Callable
from typing import Any

from ._common import (
    CliError,
    Progress,
    finite_vector,
    first_non_finite,
    input_size,
    load_model,
    note_ignored,
    output_option,
    output_sink,
    reported_errors,
)

NON_FINITE = "torques are not finite (inputs too large?)"


def run(args: argparse.Namespace) -> int:
    import numpy as np

    import urdfdyn
    from urdfdyn import trajectory

    gravity = finite_vector(args.gravity, "--gravity")
    output_option(args.output)
    chunk_rows = (
        trajectory.DEFAULT_CHUNK_ROWS if args.chunk_rows is None else args.chunk_rows
    )
    if chunk_rows < 1:
        raise CliError(f"--chunk-rows: must be at least 1, got {chunk_rows}")
    kwargs = {} if gravity is None else {"gravity": gravity}

    model = load_model(args.robot)
    if args.constraints is not None:
        return _run_closed_chain(args, model, chunk_rows, kwargs)
    if args.with_motion:
        raise CliError("--with-motion: only with --constraints")
    with reported_errors(args.output):
        layout = trajectory.read_columns(args.traj, model)
        header = trajectory.output_header(model.joint_names, layout.t is not None)

        def torques(chunk: Any) -> Any:
            # Huge finite inputs overflow to inf/nan: reported by _stream as one line.
            with np.errstate(all="ignore"):
                return urdfdyn.inverse_dynamics(model, chunk.q, chunk.qd, chunk.qdd, **kwargs)

        return _stream(args, model, layout, chunk_rows, header, torques)


def _stream(
    args: argparse.Namespace,
    reader: Any,
    layout: Any,
    chunk_rows: int,
    header: str,
    values_of: Callable[[Any], Any],
) -> int:
    """Write ``values_of(chunk)`` for every chunk of TRAJ.csv (as ``reader`` reads its
    columns), after ``header``, to stdout or -o; a non-finite value is an error naming its
    line."""
    from urdfdyn import trajectory

    note_ignored(layout)
    sink = output_sink(args.output)
    progress = Progress(input_size(args.traj)) if Progress.wanted() else None
    rows = 0
    with sink as out:
        for chunk in trajectory.iter_chunks(args.traj, reader, chunk_rows, layout=layout):
            values = values_of(chunk)
            bad = first_non_finite(values)
            if bad is not None:
                raise CliError(f"{layout.path}: line {chunk.first_line + bad}: {NON_FINITE}")
            # The header goes out with the first rows: an error in the first chunk
            # leaves stdout empty.
            out.write(header + trajectory.format_rows(values, chunk.t_text))
            header = ""
            rows += chunk.n_rows
            if progress is not None:
                progress.update(rows, chunk.bytes_done)
        if args.output is None:
            out.flush()
    if progress is not None:
        progress.close()
    return 0


class _IndependentColumns:
    """The model as the trajectory reader sees it with --constraints: the coordinates are the
    independent ones; a column of a dependent one is refused with the reason."""

    def __init__(self, model: Any, chain: Any, source: str) -> None:
        self.joint_names = chain.independent
        self.joints = model.joints
        self.urdf_joints = model.urdf_joints
        names = ", ".join(repr(j) for j in chain.independent)
        self.rejected_columns = {
            j: (
                f"joint {j!r} is a dependent coordinate of the closed chain of {source} "
                f"(solved from its loop closures); give only the independent ones ({names})"
            )
            for j in chain.dependent
        }


def _csv_line(names: list[str]) -> str:
    buf = io.StringIO()
    csv.writer(buf, lineterminator="\n").writerow(names)
    return buf.getvalue()


def _run_closed_chain(
    args: argparse.Namespace, model: Any, chunk_rows: int, kwargs: dict[str, Any]
) -> int:
    """Closed-chain inverse dynamics: the CSV gives the independent coordinates; the output
    has the actuated joints' forces (and, with --with-motion, the solved motion)."""
    import numpy as np

    from urdfdyn import closed_chain, trajectory
    from urdfdyn.errors import UrdfdynError

    try:
        chain = closed_chain.load_closed_chain(args.constraints, model)
    except UrdfdynError as e:
        raise CliError(str(e)) from None
    with reported_errors(args.output):
        view = _IndependentColumns(model, chain, args.constraints)
        layout = trajectory.read_columns(args.traj, view)
        columns = (["t"] if layout.t is not None else []) + [f"tau_{j}" for j in chain.actuated]
        if args.with_motion:
            for prefix in ("q_", "qd_", "qdd_"):
                columns += [prefix + j for j in model.joint_names]
        q_last = None  # the last solved configuration: the next chunk continues from it

        def forces(chunk: Any) -> Any:
            nonlocal q_last
            try:
                with np.errstate(all="ignore"):
                    sol = closed_chain.closed_chain_inverse_dynamics(
                        chain, chunk.q, chunk.qd, chunk.qdd, q_guess=q_last, **kwargs
                    )
            except closed_chain.ClosedChainError as e:
                raise CliError(_at_line(layout.path, chunk.first_line, e)) from None
            q_last = sol.q[-1]
            if args.with_motion:
                return np.concatenate([sol.u, sol.q, sol.qd, sol.qdd], axis=1)
            return sol.u

        return _stream(args, view, layout, chunk_rows, _csv_line(columns), forces)


def _at_line(path: str, first_line: int, e: Any) -> str:
    """The message of a ClosedChainError, its sample turned into the CSV line."""
    msg = str(e)
    if e.sample is None:
        return f"{path}: {msg}"
    prefix = f"sample {e.sample}: "
    if msg.startswith(prefix):
        msg = msg[len(prefix):]
    return f"{path}: line {first_line + e.sample}: {msg}"

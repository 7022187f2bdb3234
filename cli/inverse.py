"""``urdfdyn inverse ROBOT.urdf TRAJ.csv [-o OUT.csv] [--gravity GX GY GZ]``."""

from __future__ import annotations

import argparse
import contextlib
import os
import sys

from ._common import CliError, Progress, finite_vector, load_model, note, use_utf8


def run(args: argparse.Namespace) -> int:
    import urdfdyn
    from urdfdyn import trajectory
    from urdfdyn.errors import UrdfdynError

    gravity = finite_vector(args.gravity, "--gravity")
    chunk_rows = args.chunk_rows or trajectory.DEFAULT_CHUNK_ROWS
    if chunk_rows < 1:
        raise CliError(f"--chunk-rows: must be at least 1, got {chunk_rows}")
    kwargs = {} if gravity is None else {"gravity": gravity}

    model = load_model(args.robot)
    try:
        layout = trajectory.read_columns(args.traj, model)
        if layout.ignored:
            names = ", ".join(repr(c) for c in layout.ignored)
            note(f"{args.traj}: ignoring column{'s' if len(layout.ignored) > 1 else ''} {names}")
        if args.output is None:
            use_utf8(sys.stdout)
            sink: contextlib.AbstractContextManager = contextlib.nullcontext(sys.stdout)
        else:
            sink = trajectory.atomic_output(args.output)
        progress = None
        if Progress.wanted():
            progress = Progress(os.path.getsize(args.traj))
        rows = 0
        header = trajectory.output_header(model.joint_names, layout.t is not None)
        with sink as out:
            for chunk in trajectory.iter_chunks(args.traj, model, chunk_rows, layout=layout):
                tau = urdfdyn.inverse_dynamics(model, chunk.q, chunk.qd, chunk.qdd, **kwargs)
                # The header goes out with the first rows: an error in the first chunk
                # leaves stdout empty.
                out.write(header + trajectory.format_rows(tau, chunk.t_text))
                header = ""
                rows += chunk.n_rows
                if progress is not None:
                    progress.update(rows, chunk.bytes_done)
            if args.output is None:
                out.flush()
    except UrdfdynError as e:
        raise CliError(str(e)) from None
    except BrokenPipeError:
        raise
    except OSError as e:
        where = args.output if args.output is not None else "<stdout>"
        raise CliError(f"{e.filename or where}: {e.strerror or e}") from None
    if progress is not None:
        progress.close()
    return 0

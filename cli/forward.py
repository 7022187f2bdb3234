"""``urdfdyn forward ROBOT.urdf TORQUES.csv --q0 ... [--qd0 ...] [-o OUT.csv]``: integrate a
torque table from an initial state and write t, q, qd, qdd as ``urdfdyn inverse`` reads them."""

from __future__ import annotations

import argparse
import math
from collections.abc import Sequence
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

BLOCK_ROWS = 1024
"""Rows integrated (and written) per call of urdfdyn.simulate.simulate_sampled."""


def parse_state(tokens: Sequence[str] | None, model: Any, option: str) -> list[float] | None:
    """The values of ``--q0``/``--qd0`` in model.joint_names order (None if not given).

    ``tokens``: the option's arguments, each split further at commas. Either nq plain numbers
    (q order) or NAME=VALUE for every coordinate exactly once (any order, split at the last
    '='); a mix, a wrong count, an unknown, repeated or missing name, or a value that is not a
    finite number is a CliError naming the option.
    """
    if tokens is None:
        return None
    items = [item.strip() for token in tokens for item in token.split(",")]
    names = tuple(model.joint_names)
    order = f"({', '.join(names)})" if names else "(the model has no coordinates)"
    if any(item == "" for item in items):
        raise CliError(f"{option}: empty value in {' '.join(tokens)!r}")
    named = ["=" in item for item in items]

    def number(text: str, what: str) -> float:
        try:
            v = float(text)
        except ValueError:
            raise CliError(f"{option}: {what}: {text!r} is not a number") from None
        if not math.isfinite(v):
            raise CliError(f"{option}: {what}: {text!r} is not a finite number")
        return v

    if not any(named):
        if len(items) != len(names):
            raise CliError(
                f"{option}: expected {len(names)} value{'s' if len(names) != 1 else ''}, one "
                f"per coordinate in q order {order}, got {len(items)}"
            )
        return [number(v, f"value {k + 1} ({names[k]!r})") for k, v in enumerate(items)]
    if not all(named):
        raise CliError(
            f"{option}: give either {len(names)} plain values in q order or NAME=VALUE for "
            f"every coordinate, not a mix"
        )
    coord = {n: k for k, n in enumerate(names)}
    values: dict[int, float] = {}
    for item in items:
        name, text = (s.strip() for s in item.rsplit("=", 1))
        if name not in coord:
            mimic = next(
                (j for j in getattr(model, "joints", ()) if j.name == name and j.mimic), None
            )
            why = (
                f"joint {name!r} is a coupled mimic of {mimic.mimic.joint!r}"
                if mimic is not None else f"no coordinate named {name!r}"
            )
            raise CliError(f"{option}: {why} (coordinates: {', '.join(names)})")
        if coord[name] in values:
            raise CliError(f"{option}: {name!r} given twice")
        values[coord[name]] = number(text, repr(name))
    gone = [repr(n) for k, n in enumerate(names) if k not in values]
    if gone:
        raise CliError(f"{option}: missing {', '.join(gone)} (every coordinate needs a value)")
    return [values[k] for k in range(len(names))]


def run(args: argparse.Namespace) -> int:
    import numpy as np

    from urdfdyn import trajectory
    from urdfdyn.errors import SingularMassMatrixError, UrdfdynError
    from urdfdyn.simulate import simulate_sampled

    output_option(args.output)
    gravity = finite_vector(args.gravity, "--gravity")
    kwargs = {} if gravity is None else {"gravity": gravity}
    if args.substeps < 1:
        raise CliError(f"--substeps: must be at least 1, got {args.substeps}")

    model = load_model(args.robot)
    q0 = parse_state(args.q0, model, "--q0")
    qd0 = parse_state(args.qd0, model, "--qd0")
    q0_arr = np.asarray(q0, dtype=float)
    qd0_arr = np.zeros(model.nq) if qd0 is None else np.asarray(qd0, dtype=float)
    with reported_errors(args.output):
        # The whole table is read (and checked) before anything is integrated or written.
        torques = trajectory.read_torques(args.torques, model)
        layout = torques.layout
        note_ignored(layout)
        sink = output_sink(args.output)
        size = input_size(args.torques)
        progress = Progress(size) if Progress.wanted() else None
        n = torques.n_rows
        header = trajectory.trajectory_header(model.joint_names)
        with sink as out:
            q, qd = q0_arr, qd0_arr
            for a in range(0, n, BLOCK_ROWS):
                # Rows a..b (b included: the next block's first state); the last block ends at n-1.
                b = min(a + BLOCK_ROWS, n - 1)
                try:
                    with np.errstate(all="ignore"):
                        sim = simulate_sampled(
                            model, q, qd, torques.t[a:b + 1], torques.tau[a:b + 1],
                            method=args.method, substeps=args.substeps, **kwargs,
                        )
                except SingularMassMatrixError as e:
                    raise CliError(f"{args.robot}: {e}") from None
                except UrdfdynError as e:
                    msg = str(e).replace("try more substeps", "try --substeps")
                    raise CliError(f"{layout.path}: {msg}") from None
                end = b + 1 if b == n - 1 else b  # rows [a, end) are final
                rows = np.hstack([sim.q, sim.qd, sim.qdd])[: end - a]
                bad = first_non_finite(rows)
                if bad is not None:
                    raise CliError(
                        f"{layout.path}: line {a + bad + 2}: the state became non-finite at "
                        f"t = {torques.t_text[a + bad]} (the torque or the state is too large, "
                        f"or the step is: try --substeps)"
                    )
                out.write(header + trajectory.format_rows(rows, torques.t_text[a:end]))
                header = ""
                q, qd = sim.q[-1], sim.qd[-1]
                if progress is not None:
                    progress.update(end, size * end // n)
                if end == n:
                    break
            if args.output is None:
                out.flush()
    if progress is not None:
        progress.close()
    return 0

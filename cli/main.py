"""``urdfdyn``: inverse dynamics of URDF robots along CSV trajectories, forward simulation of
torque tables, model summaries, and the comparison with Pinocchio.

Exit status: 0 success, 1 ``validate`` found a difference, 2 bad input (one line on stderr),
130 interrupted, 141 stdout closed early (broken pipe).
"""

from __future__ import annotations

import argparse
import os
import sys
import textwrap
from collections.abc import Sequence

from ._common import CliError, Progress, error_line

CSV_CONTRACT = """\
TRAJ.csv (comma-separated, UTF-8):
  * One header row. Columns in any order; whitespace around cells and CRLF
    line ends are accepted; fields may be "quoted" (not across lines).
  * t            optional: time [s].
  * q_J          required for every coordinate J of the model (listed by
                 `urdfdyn info`, in q order): position [rad] for revolute and
                 continuous joints (a plain angle, any value, no wrapping),
                 [m] for prismatic joints.
  * qd_J, qdd_J  optional velocities / accelerations; each group is
                 all-or-none across the joints. A missing group is derived by
                 differentiating the previous level with respect to t: second
                 order accurate on non-uniform spacing (central differences
                 inside, second order one-sided at the ends, the formulas of
                 numpy.gradient(edge_order=2)). That needs a t column, strictly
                 increasing, and at least 3 rows.
  * A column name is read as prefix (q_, qd_, qdd_) + the exact name of a
    joint (any characters; a name with a comma must be "quoted"): q_d_1 is q of
    joint d_1, qd_x is qd of joint x (q of a joint d_x would be q_d_x). A
    q_/qd_/qdd_ column that names no joint, a fixed joint or a coupled mimic
    joint is an error (typos do not pass silently).
  * Every other column is ignored (listed once on stderr); its cells are not
    read. Every used cell must be a finite number. Blank lines are allowed
    only at the end of the file.
Output CSV (stdout, or OUT.csv written atomically with -o): header t (if the
  input has a t column; its cells are copied exactly as written), then tau_J
  for every coordinate in model order: N*m for revolute and continuous joints,
  N for prismatic ones, each printed as Python's repr(float) (the shortest text
  that reads back to the same double).
TRAJ.csv may be - (standard input) or a pipe such as <(cmd).
-o: a regular file (or a new one) is written atomically; a symlink's target is
  replaced; a device or FIFO (/dev/null, /dev/stdout) is written directly.
Errors (exit status 2) are one line on stderr naming the file, the line (the
  header is line 1) and the column or joint at fault, also for torques that
  overflow on huge inputs; with -o nothing is written (an existing OUT.csv
  stays untouched; a device or FIFO may get part of the output)."""


FORWARD_CONTRACT = """\
TORQUES.csv (comma-separated, UTF-8; header, column order, whitespace, CRLF,
  "quoting", blank lines and cells as for `urdfdyn inverse`):
  * t            required: sample times [s], strictly increasing, uniform or
                 not; at least 2 rows. Step k is [t_k, t_k+1), of length
                 t_k+1 - t_k.
  * tau_J        required for every coordinate J of the model (listed by
                 `urdfdyn info`, in q order), matched by name: N*m for
                 revolute and continuous joints, N for prismatic ones.
                 Zero-order hold: row k acts over the whole step k; the last
                 row only sets qdd on the last output row. A tau_ column that
                 names no joint, a fixed joint or a coupled mimic joint is an
                 error. (The output of `urdfdyn inverse` with a t column is
                 such a file.)
  * Every other column is ignored (listed once on stderr). Every used cell
    must be a finite number.
Initial state at t_0: --q0 is required, --qd0 defaults to zeros. Each takes
  either nq numbers in q order, separated by spaces or commas, or NAME=VALUE
  for every coordinate (any order). Write --q0=-1e-3,0.5 when the first value
  is negative and not a plain decimal like -0.5.
Integration: fixed steps, the sample intervals themselves, each split into
  --substeps K equal substeps (default 1) of --method rk4 (classical 4th order
  Runge-Kutta, 4 forward-dynamics calls per substep; default) or
  semi_implicit_euler (1st order, qd first then q, 1 call per substep), the
  torque held. Forward dynamics solves M(q) qdd = tau - C(q,qd) qd - N(q) by
  Cholesky. A state that becomes non-finite is an error (the step is too
  large: use more substeps; or the torque or the state is too large).
Output CSV (stdout, or OUT.csv written atomically with -o): the input format
  of `urdfdyn inverse`, one row per input row: t (its cells copied exactly as
  written), then q_J, qd_J, qdd_J for every coordinate in model order, each
  printed as Python's repr(float). Row 0 is the initial state; qdd_J on row k
  is the forward dynamics FD(q_k, qd_k, tau_k), so
    urdfdyn inverse ROBOT.urdf OUT.csv
  (same --gravity) gives back the torques of TORQUES.csv up to rounding.
Errors (exit status 2) are one line on stderr naming the file, the line (the
  header is line 1) and the column at fault; the whole TORQUES.csv is checked
  before anything is written, and with -o nothing is written on any error (an
  existing OUT.csv stays untouched)."""

CLOSED_CHAIN_CONTRACT = """\
Closed chains (--constraints FILE.json): ROBOT.urdf is the mechanism cut open
  into a tree; FILE.json (see README, "Closed chains") lists its loop closures,
  the actuated joints and the independent (prescribed) ones.
  * TRAJ.csv has q_J (and optionally qd_J, qdd_J, derived from t otherwise) for
    the independent joints only; a column of a dependent joint is an error.
  * The dependent coordinates are solved at every row (Newton's method from
    FILE.json's initial_guess at the first row, then from the previous row);
    the output has t (if given) and tau_J of the actuated joints in FILE.json
    order (minimum-norm forces when redundantly actuated), then with
    --with-motion q_J, qd_J, qdd_J of every coordinate. The solved values may
    differ in the last bits with --chunk-rows.
  * Errors (exit status 2): a malformed FILE.json (one line naming the key), and
    a row where the mechanism cannot be solved (no convergence, a singular
    configuration, an actuation singularity), named by its line."""

class _Formatter(argparse.RawDescriptionHelpFormatter):
    """Keeps the epilog's layout; descriptions are wrapped by :func:`_wrap`."""


def _wrap(text: str) -> str:
    return textwrap.fill(text, width=78)


def _version() -> str:
    try:
        from importlib.metadata import version

        return version("urdfdyn")
    except Exception:  # pragma: no cover - not installed as a distribution
        import urdfdyn

        return urdfdyn.__version__


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="urdfdyn",
        description="Rigid-body dynamics of URDF robots (product of exponentials).",
        formatter_class=_Formatter,
        epilog=(
            "commands:\n"
            "  urdfdyn inverse ROBOT.urdf TRAJ.csv [-o OUT.csv]  torques along a trajectory\n"
            "  urdfdyn forward ROBOT.urdf TORQUES.csv --q0 Q..   simulate a torque table\n"
            "  urdfdyn info ROBOT.urdf [--json]                  joints, links, masses, tree\n"
            "  urdfdyn validate ROBOT.urdf [TRAJ.csv]            compare with Pinocchio\n\n"
            + CSV_CONTRACT + "\n\n"
            "Exit status: 0 success, 1 validate found a difference, 2 bad input,\n"
            "130 interrupted, 141 stdout closed early (broken pipe)."
        ),
    )
    p.add_argument("--version", action="version", version=f"urdfdyn {_version()}")
    sub = p.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True

    inv = sub.add_parser(
        "inverse",
        help="inverse dynamics: joint torques along a CSV trajectory",
        description=_wrap(
            "Inverse dynamics tau(q, qd, qdd) of ROBOT.urdf at every row of TRAJ.csv, "
            "streamed in chunks (memory does not grow with the file), one batched "
            "computation per chunk. A progress bar is shown on stderr when it is a terminal."
        ),
        formatter_class=_Formatter,
        epilog=CSV_CONTRACT + "\n\n" + CLOSED_CHAIN_CONTRACT,
    )
    inv.add_argument("robot", metavar="ROBOT.urdf")
    inv.add_argument("traj", metavar="TRAJ.csv")
    inv.add_argument("-o", "--output", metavar="OUT.csv",
                     help="write here (atomically) instead of stdout")
    inv.add_argument("--gravity", nargs=3, type=float, metavar=("GX", "GY", "GZ"),
                     default=None, help="gravity in the base frame [m/s^2] (default 0 0 -9.81)")
    inv.add_argument("--chunk-rows", type=int, default=None, metavar="N",
                     help="rows per chunk (default 16384); the output does not depend on it")
    inv.add_argument("--constraints", metavar="FILE.json", default=None,
                     help="a closed chain: ROBOT.urdf is its tree, FILE.json its loop "
                          "closures, actuated and independent joints; TRAJ.csv then gives "
                          "only the independent coordinates and the output the actuated "
                          "joints' forces tau_J (see below)")
    inv.add_argument("--with-motion", action="store_true",
                     help="with --constraints: append the solved motion, q_J, qd_J, qdd_J of "
                          "every coordinate")

    fwd = sub.add_parser(
        "forward",
        help="forward simulation: integrate a CSV torque table from an initial state",
        description=_wrap(
            "Integrate the equations of motion of ROBOT.urdf from the initial state (--q0, "
            "--qd0) at the first time of TORQUES.csv, the torque of each row held until the "
            "next row, and write t, q, qd, qdd at every row in the CSV format that "
            "`urdfdyn inverse` reads. A progress bar is shown on stderr when it is a terminal."
        ),
        formatter_class=_Formatter,
        epilog=FORWARD_CONTRACT,
    )
    fwd.add_argument("robot", metavar="ROBOT.urdf")
    fwd.add_argument("torques", metavar="TORQUES.csv")
    fwd.add_argument("--q0", nargs="+", required=True, metavar="Q",
                     help="initial positions: nq values in q order, or NAME=VALUE for every "
                          "coordinate [rad or m]")
    fwd.add_argument("--qd0", nargs="+", default=None, metavar="QD",
                     help="initial velocities, same forms [rad/s or m/s] (default zeros)")
    fwd.add_argument("-o", "--output", metavar="OUT.csv",
                     help="write here (atomically) instead of stdout")
    fwd.add_argument("--method", choices=("rk4", "semi_implicit_euler"), default="rk4",
                     help="integrator (default rk4)")
    fwd.add_argument("--substeps", type=int, default=1, metavar="K",
                     help="equal substeps per sample interval, torque held (default 1)")
    fwd.add_argument("--gravity", nargs=3, type=float, metavar=("GX", "GY", "GZ"),
                     default=None, help="gravity in the base frame [m/s^2] (default 0 0 -9.81)")

    info = sub.add_parser(
        "info",
        help="summary of a URDF model",
        description=_wrap(
            "Joints in q order (type, axis, parent link, limits), coupled mimic joints, "
            "links with masses, total mass, degrees of freedom, the kinematic tree "
            "(fixed joints included) and the warnings raised while loading."
        ),
        formatter_class=_Formatter,
    )
    info.add_argument("robot", metavar="ROBOT.urdf")
    info.add_argument("--json", action="store_true", help="machine-readable JSON on stdout")
    info.add_argument("--no-mimic", action="store_true",
                      help="load mimic joints as independent coordinates")

    val = sub.add_parser(
        "validate",
        help="compare urdfdyn with Pinocchio (needs pip install 'urdfdyn[pin]')",
        description=_wrap(
            "Compare urdfdyn with Pinocchio on ROBOT.urdf: every quantity of "
            "urdfdyn.compare (inverse dynamics first) on the states of TRAJ.csv if given "
            "(read as for `urdfdyn inverse`; missing qd/qdd derived the same way), else on "
            "--states random states (positions within the limits). Prints the largest "
            "absolute and relative difference (|ours - pinocchio| / (1 + |pinocchio|)) per "
            "quantity and PASS/FAIL against the tolerance. Exit status 0 if everything "
            "passes, 1 if anything fails, 2 on bad input or when Pinocchio is not installed."
        ) + "\n\nNeeds Pinocchio: pip install 'urdfdyn[pin]'",
        formatter_class=_Formatter,
        epilog=CSV_CONTRACT,
    )
    val.add_argument("robot", metavar="ROBOT.urdf")
    val.add_argument("traj", metavar="TRAJ.csv", nargs="?", default=None)
    val.add_argument("--states", type=int, default=50, metavar="N",
                     help="number of random states without TRAJ.csv (default 50)")
    val.add_argument("--seed", type=int, default=0, metavar="S",
                     help="seed of the random states (default 0)")
    val.add_argument("--no-mimic", action="store_true",
                     help="load mimic joints as independent coordinates in both libraries")
    val.add_argument("--gravity", nargs=3, type=float, metavar=("GX", "GY", "GZ"),
                     default=None, help="gravity [m/s^2] (default 0 0 -9.81)")
    val.add_argument("--tolerance", type=float, default=1e-9, metavar="TOL",
                     help="largest relative difference that passes (default 1e-9)")
    val.add_argument("--oracle-urdf", metavar="OTHER.urdf", default=None,
                     help="let Pinocchio load this file instead of ROBOT.urdf (to check that "
                          "a difference is detected, e.g. a copy with one mass changed)")
    val.add_argument("--json", action="store_true", help="machine-readable JSON on stdout")
    return p


def _run(argv: Sequence[str] | None) -> int:
    args = build_parser().parse_args(argv)
    if args.command == "inverse":
        from .inverse import run
    elif args.command == "forward":
        from .forward import run
    elif args.command == "info":
        from .info import run
    else:
        from .validate import run
    return run(args)


def _silence_stdout() -> None:
    """After EPIPE: point stdout at /dev/null so the interpreter's final flush is quiet."""
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        os.close(devnull)
    except (OSError, ValueError):  # pragma: no cover
        pass


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``urdfdyn`` executable; returns the exit status."""
    try:
        try:
            return _run(argv)
        finally:
            p = Progress.active
            if p is not None:
                p.close()
    except CliError as e:
        error_line(str(e))
        return 2
    except BrokenPipeError:
        _silence_stdout()
        return 141
    except KeyboardInterrupt:
        error_line("interrupted")
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())

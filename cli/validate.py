"""``urdfdyn validate ROBOT.urdf [TRAJ.csv] [--states N] [--seed S] [--no-mimic] [--json]``."""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
from typing import Any

from ._common import CliError, finite_vector, load_model, use_utf8

INSTALL_HINT = "pip install 'urdfdyn[pin]'"


def _report_text(report: Any, oracle: str | None) -> str:
    lines = [
        f"{report.source}: nq = {report.nq}, {report.n_states} states, mimic "
        f"{'coupled' if report.mimic else 'independent'}, tolerance {report.tolerance:g}"
        + (f", Pinocchio loads {oracle}" if oracle else ""),
        *report.table(),
    ]
    lines.append("PASS" if report.passed else "FAIL")
    return "\n".join(lines) + "\n"


def run(args: argparse.Namespace) -> int:
    from urdfdyn.errors import UrdfdynError

    gravity = finite_vector(args.gravity, "--gravity")
    if not (math.isfinite(args.tolerance) and args.tolerance >= 0):
        raise CliError(f"--tolerance: must be a finite number >= 0, got {args.tolerance}")
    if args.traj is None and args.states < 1:
        raise CliError(f"--states: must be at least 1, got {args.states}")
    if args.oracle_urdf is not None and not os.path.isfile(args.oracle_urdf):
        raise CliError(f"{args.oracle_urdf}: no such file")
    try:
        from urdfdyn.compare import PinocchioUnavailable, compare_with_pinocchio, import_pinocchio
    except ImportError:  # pragma: no cover - compare itself imports only numpy and urdfdyn
        raise CliError(f"the comparison needs Pinocchio: {INSTALL_HINT}") from None
    try:
        import_pinocchio()
    except PinocchioUnavailable:
        raise CliError(f"the comparison needs Pinocchio, which is not installed: "
                       f"{INSTALL_HINT}") from None

    mimic = not args.no_mimic
    model = load_model(args.robot, mimic=mimic)
    kwargs: dict[str, Any] = {"mimic": mimic, "tolerance": args.tolerance,
                              "oracle_path": args.oracle_urdf}
    if gravity is not None:
        kwargs["gravity"] = gravity
    try:
        if args.traj is not None:
            from urdfdyn.trajectory import read_trajectory

            traj = read_trajectory(args.traj, model)
            kwargs.update(q=traj.q, qd=traj.qd, qdd=traj.qdd)
        else:
            kwargs.update(n_states=args.states, seed=args.seed)
        report = compare_with_pinocchio(args.robot, **kwargs)
    except PinocchioUnavailable:  # pragma: no cover - checked above
        raise CliError(f"the comparison needs Pinocchio: {INSTALL_HINT}") from None
    except UrdfdynError as e:
        raise CliError(str(e)) from None
    except (AssertionError, RuntimeError, ValueError) as e:
        # Pinocchio refusing a file urdfdyn accepts, or the two models' joints differing.
        raise CliError(f"{args.oracle_urdf or args.robot}: Pinocchio: {e}") from None

    use_utf8(sys.stdout)
    if args.json:
        d = report.to_dict()
        if args.oracle_urdf:
            d["oracle_path"] = args.oracle_urdf
        if args.traj is not None:
            d["trajectory"] = args.traj
        # Strict JSON: a quantity that does not apply has null diffs (to_dict), never NaN.
        sys.stdout.write(json.dumps(d, indent=2, ensure_ascii=False, allow_nan=False) + "\n")
    else:
        sys.stdout.write(_report_text(report, args.oracle_urdf))
    sys.stdout.flush()
    return 0 if report.passed else 1

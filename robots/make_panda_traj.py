#!/usr/bin/env python3
"""Generate the Panda demo trajectories robots/panda_traj.csv and robots/panda_traj_q_only.csv.

Usage::

    python robots/make_panda_traj.py              # (re)write both files next to this script
    python robots/make_panda_traj.py --check      # exit 1 if the files on disk differ
    python robots/make_panda_traj.py --out-dir D  # write them into D instead

The trajectory is in the 8 coordinates of robots/panda.urdf loaded with mimic=True
(panda_finger_joint2 mimics panda_finger_joint1 and is not a coordinate):
panda_joint1 ... panda_joint7, panda_finger_joint1 (the order of ``COORDINATES``, which is the
depth-first order of the URDF tree).

Each coordinate is an analytic sum of three sines around the Panda's "ready" pose::

    q_j(t)   = c_j + sum_k a_jk sin(w_jk t + p_jk),      w_jk = 2 pi f_jk
    qd_j(t)  =       sum_k a_jk w_jk cos(w_jk t + p_jk)
    qdd_j(t) =     - sum_k a_jk w_jk^2 sin(w_jk t + p_jk)

so qd and qdd are the exact derivatives of q (no finite differences). Samples: N = 200 at
1 kHz, t_i = i / 1000 s. The script checks that q stays inside the URDF position limits with a
margin (5% of each range) and that |qd| and |qdd| stay below 60% of the Panda's velocity
limits (from the URDF) and acceleration limits (Franka's datasheet: 15, 7.5, 10, 12.5, 15, 20,
20 rad/s^2), for all t, from the worst-case bounds sum |a|, sum |a| w, sum |a| w^2.

Files (comma-separated, one header line, every number printed with repr(): the shortest
text that reads back to the same float64):

- panda_traj.csv: t, q_<name> x 8, qd_<name> x 8, qdd_<name> x 8
- panda_traj_q_only.csv: t, q_<name> x 8 (the same q), for the numerical-differentiation path.
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent

COORDINATES = (
    "panda_joint1",
    "panda_joint2",
    "panda_joint3",
    "panda_joint4",
    "panda_joint5",
    "panda_joint6",
    "panda_joint7",
    "panda_finger_joint1",
)

# Position and velocity limits as in robots/panda.urdf; acceleration limits from Franka's
# datasheet (the URDF has none; the finger value is a conservative guess).
LOWER = (-2.8973, -1.7628, -2.8973, -3.0718, -2.8973, -0.0175, -2.8973, 0.0)
UPPER = (2.8973, 1.7628, 2.8973, -0.0698, 2.8973, 3.7525, 2.8973, 0.04)
VELOCITY = (2.175, 2.175, 2.175, 2.175, 2.61, 2.61, 2.61, 0.2)
ACCELERATION = (15.0, 7.5, 10.0, 12.5, 15.0, 20.0, 20.0, 1.0)

# Centre of each coordinate: the "ready" pose, fingers half open.
CENTRE = (0.0, -0.785398, 0.0, -2.356194, 0.0, 1.570796, 0.785398, 0.02)

# (amplitude [rad or m], frequency [Hz], phase [rad]) per coordinate, three terms each.
# Frequencies are multiples of 0.1 Hz, so the motion is periodic with period 10 s.
TERMS = (
    ((0.41, 0.3, 0.37), (0.083, 0.7, -1.21), (0.019, 1.3, 2.05)),
    ((0.29, 0.2, -0.52), (0.061, 0.6, 0.84), (0.014, 1.1, -2.47)),
    ((0.37, 0.3, 1.13), (0.077, 0.8, -0.29), (0.021, 1.4, 0.61)),
    ((0.33, 0.4, -1.47), (0.069, 0.7, 2.31), (0.016, 1.2, -0.73)),
    ((0.41, 0.3, 2.63), (0.081, 0.9, -1.86), (0.024, 1.6, 1.38)),
    ((0.31, 0.5, 0.19), (0.073, 0.8, 1.72), (0.018, 1.5, -1.09)),
    ((0.43, 0.3, -2.18), (0.087, 0.8, 0.93), (0.023, 1.7, -0.42)),
    ((0.0093, 0.6, 0.26), (0.0031, 1.1, -1.57), (0.0011, 1.9, 2.89)),
)

N_SAMPLES = 200
RATE_HZ = 1000


def sample(t: float) -> tuple[list[float], list[float], list[float]]:
    """(q, qd, qdd) at time t, in the order of COORDINATES."""
    q, qd, qdd = [], [], []
    for c, terms in zip(CENTRE, TERMS, strict=True):
        x, v, a = c, 0.0, 0.0
        for amp, freq, phase in terms:
            w = 2.0 * math.pi * freq
            s, co = math.sin(w * t + phase), math.cos(w * t + phase)
            x += amp * s
            v += amp * w * co
            a -= amp * w * w * s
        q.append(x)
        qd.append(v)
        qdd.append(a)
    return q, qd, qdd


def times(n: int = N_SAMPLES, rate: int = RATE_HZ) -> list[float]:
    return [i / rate for i in range(n)]


def check_limits(margin: float = 0.05, fraction: float = 0.6) -> None:
    """Raise ValueError unless the trajectory provably stays inside the Panda's limits.

    Worst-case bounds over all t: |q_j - c_j| <= sum a, |qd_j| <= sum a w, |qdd_j| <= sum a w^2.
    q must stay ``margin`` (a fraction of the joint's range) inside the position limits, and
    the velocity and acceleration bounds below ``fraction`` of the limits.
    """
    for j, name in enumerate(COORDINATES):
        terms = TERMS[j]
        amp = sum(a for a, _, _ in terms)
        vel = sum(a * 2 * math.pi * f for a, f, _ in terms)
        acc = sum(a * (2 * math.pi * f) ** 2 for a, f, _ in terms)
        room = margin * (UPPER[j] - LOWER[j])
        if not (LOWER[j] + room <= CENTRE[j] - amp and CENTRE[j] + amp <= UPPER[j] - room):
            raise ValueError(f"{name}: q may come within {margin:.0%} of the range of a limit")
        if vel > fraction * VELOCITY[j]:
            raise ValueError(f"{name}: |qd| bound {vel} exceeds {fraction:.0%} of the limit")
        if acc > fraction * ACCELERATION[j]:
            raise ValueError(f"{name}: |qdd| bound {acc} exceeds {fraction:.0%} of the limit")


def csv_texts() -> tuple[str, str]:
    """Contents of panda_traj.csv and panda_traj_q_only.csv."""
    full = ["t"] + [f"{p}_{n}" for p in ("q", "qd", "qdd") for n in COORDINATES]
    q_only = ["t"] + [f"q_{n}" for n in COORDINATES]
    full_rows, q_rows = [",".join(full)], [",".join(q_only)]
    for t in times():
        q, qd, qdd = sample(t)
        full_rows.append(",".join(repr(float(x)) for x in [t, *q, *qd, *qdd]))
        q_rows.append(",".join(repr(float(x)) for x in [t, *q]))
    return "\n".join(full_rows) + "\n", "\n".join(q_rows) + "\n"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out-dir", type=Path, default=HERE, help="output directory")
    ap.add_argument("--check", action="store_true", help="compare with the files, do not write")
    args = ap.parse_args(argv)
    check_limits()
    full, q_only = csv_texts()
    bad = 0
    for name, text in (("panda_traj.csv", full), ("panda_traj_q_only.csv", q_only)):
        path = args.out_dir / name
        if args.check:
            same = path.exists() and path.read_text(encoding="utf-8") == text
            print(f"{path}: {'up to date' if same else 'DIFFERS'}")
            bad += not same
        else:
            path.write_text(text, encoding="utf-8")
            print(f"wrote {path} ({N_SAMPLES} rows)")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())

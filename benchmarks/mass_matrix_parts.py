"""Where the time of a batched mass matrix goes, against the pin.crba loop (issue 6).

    python benchmarks/mass_matrix_parts.py            # Talos reduced, N = 1e4
    python benchmarks/mass_matrix_parts.py --robot panda

Times, interleaved in one process (medians, µs per sample): the whole ``urdfdyn.mass_matrix``
call; the CRBA recursion alone (the chunks of ``fast_crba``, results dropped); the recursion
and the transposing copy into a result already touched (no fresh pages); writing a fresh
(N, nq, nq) result alone; the ``pin.crba`` loop as the target's row times it (each sample's M
dropped) and a ``pin.crba`` loop that keeps every M. The difference of the rows gives the
copy into the (N, nq, nq) layout and the cost of its fresh pages.
"""

from __future__ import annotations

import argparse

import numpy as np
import run

import urdfdyn
from urdfdyn import fast_crba

ROBOTS = {
    "talos": ("Talos reduced", "talos_data/robots/talos_reduced.urdf"),
    "panda": ("Panda (mimic coupled)", "panda_description/urdf/panda.urdf"),
}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--robot", choices=sorted(ROBOTS), default="talos")
    parser.add_argument("-n", type=int, default=10_000, help="samples (default 1e4)")
    parser.add_argument("--reps", type=int, default=9, help="interleaved repetitions")
    args = parser.parse_args()
    import pinocchio as pin

    name, relative = ROBOTS[args.robot]
    rob = run.Robot(name, run.example_robot_data_dir() / relative, mimic=True)
    N, nq = args.n, rob.model.nq
    (q, _, _), (Q, _, _) = rob.states(N)
    Q_rows = run.rows(Q)
    blocks = fast_crba.crba_model(rob.model).nonzero_blocks
    touched = np.zeros((N, nq, nq))

    def whole() -> None:
        urdfdyn.mass_matrix(rob.model, q)

    def recursion() -> None:
        for _ in fast_crba._mass_matrix_chunks(rob.model, q):
            pass

    def recursion_and_copy() -> None:
        # the copy of mass_matrix_aligned, into a result whose pages are touched already
        for rows, M in fast_crba._mass_matrix_chunks(rob.model, q):
            fast_crba.samples_first(M, blocks, touched[rows])

    def fresh_result() -> None:
        np.empty((N, nq, nq)).fill(1.0)

    def pin_loop() -> None:
        crba, pm, pd = pin.crba, rob.pm, rob.pd
        for x in Q_rows:
            crba(pm, pd, x)

    def pin_loop_keeping() -> None:
        crba, pm, pd = pin.crba, rob.pm, rob.pd
        out = np.empty((N, nq, nq))
        for k, x in enumerate(Q_rows):
            out[k] = crba(pm, pd, x)

    parts = {
        "urdfdyn.mass_matrix": whole,
        "  the recursion alone": recursion,
        "  recursion + copy into touched pages": recursion_and_copy,
        "a fresh (N, nq, nq) result alone": fresh_result,
        "pin.crba loop (the target's row)": pin_loop,
        "pin.crba loop keeping every M": pin_loop_keeping,
    }
    times = run.interleaved(parts, args.reps)
    us = {k: run.med(v) / N * 1e6 for k, v in times.items()}
    print(f"{name}, N = {N}, nq = {nq}: medians of {args.reps} interleaved repetitions")
    for k, v in us.items():
        print(f"  {k:40s} {v:7.2f} us/sample")
    pin_us, ours = us["pin.crba loop (the target's row)"], us["urdfdyn.mass_matrix"]
    print(f"  ratio {pin_us / ours:.3f} (target 1.5: budget {pin_us / 1.5:.2f} us/sample)")
    print(f"  ratio to the loop keeping every M {us['pin.crba loop keeping every M'] / ours:.3f}")


if __name__ == "__main__":
    main()

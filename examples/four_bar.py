"""Inverse dynamics of a closed chain: the four-bar crank-rocker of robots/four_bar.urdf.

The linkage is a tree (base -> crank -> coupler, base -> rocker) closed at the pin joining
the coupler's end to the rocker's end (robots/four_bar.json: a point closure, x and z rows,
the crank actuated and prescribed). The crank turns at 60 rpm in a vertical plane; the
script solves the coupler and rocker angles at every sample, the crank torque that drives
the motion, and checks it three ways: the loop closes, the torque fed to the constrained
forward dynamics gives back the prescribed motion, and the crank's power equals the rate of
change of the linkage's energy. Run::

    python examples/four_bar.py
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

import urdfdyn
from urdfdyn.closed_chain import closed_chain_inverse_dynamics, closure_residual, load_closed_chain
from urdfdyn.constraints import constrained_forward_dynamics
from urdfdyn.lagrangian import kinetic_energy, mass_matrix_derivative, potential_energy

ROBOTS = Path(__file__).resolve().parent.parent / "robots"


def main(rpm: float = 60.0, samples: int = 361) -> None:
    model = urdfdyn.load(ROBOTS / "four_bar.urdf")
    chain = load_closed_chain(ROBOTS / "four_bar.json", model)
    omega = 2 * np.pi * rpm / 60
    t = np.linspace(0.0, 2 * np.pi / omega, samples)  # one turn of the crank
    crank = (omega * t)[:, None]
    sol = closed_chain_inverse_dynamics(
        chain, crank, np.full_like(crank, omega), np.zeros_like(crank)
    )
    u = sol.u[:, 0]

    print(f"four-bar crank-rocker, crank at {rpm:g} rpm, {samples} samples over one turn")
    print("  crank [deg]  rocker [deg]  crank torque [N m]")
    for i in range(0, samples, samples // 8):
        print(f"  {np.degrees(sol.q[i, 0]):11.1f}  {np.degrees(sol.q[i, 2]):12.2f}  {u[i]:18.5f}")
    rocker = np.degrees(sol.q[:, 2])
    print(f"  rocker swings between {rocker.min():.2f} and {rocker.max():.2f} deg")
    print(f"  crank torque between {u.min():.5f} and {u.max():.5f} N m")

    h, _ = closure_residual(chain, sol.q)
    print(f"  max closure residual |h(q)|       {np.max(np.abs(h)):.1e} m")
    qdd, _ = constrained_forward_dynamics(model, sol.q, sol.qd, sol.tau, chain.constraint)
    print(f"  max |qdd - prescribed| (forward)  {np.max(np.abs(qdd - sol.qdd)):.1e} rad/s^2")
    # Power balance: u θ̇1 = d/dt (T + V) = q̇ᵀ M q̈ + ½ q̇ᵀ Ṁ q̇ + ∂V/∂q q̇
    M = urdfdyn.mass_matrix(model, sol.q)
    Mdot = np.einsum("nijk,nk->nij", mass_matrix_derivative(model, sol.q), sol.qd)
    dT = np.einsum("ni,nij,nj->n", sol.qd, M, sol.qdd) + 0.5 * np.einsum(
        "ni,nij,nj->n", sol.qd, Mdot, sol.qd
    )
    dV = np.einsum("ni,ni->n", urdfdyn.gravity_forces(model, sol.q), sol.qd)
    print(f"  max |u w - d(T+V)/dt|             {np.max(np.abs(u * omega - dT - dV)):.1e} W")
    E = kinetic_energy(model, sol.q, sol.qd) + potential_energy(model, sol.q)
    work = np.sum(0.5 * (u[1:] + u[:-1]) * np.diff(sol.q[:, 0]))
    print(f"  work over the turn {work:.2e} J (energy back to {E[-1] - E[0]:.1e} J)")


if __name__ == "__main__":
    main()

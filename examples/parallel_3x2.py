"""The notes' redundantly actuated parallel manipulator (robots/parallel_3x2.urdf): three
two-link chains from the base meeting at one end point, θ1, θ3, θ5 actuated at the base.

The end point traces a circle of radius 5 cm once a second in the vertical plane. Chain 1's
angles (θ1, θ2, the independent coordinates of robots/parallel_3x2.json) follow from its
closed-form inverse kinematics; urdfdyn solves chains 2 and 3 from the loop closures and the
three base torques: with 3 actuators for 2 degrees of freedom the minimum-norm torques, plus
any internal preload (torques the closed loops absorb, moving nothing). Run::

    python examples/parallel_3x2.py
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

import urdfdyn
from urdfdyn.closed_chain import (
    actuator_forces,
    closed_chain_inverse_dynamics,
    closure_residual,
    load_closed_chain,
)
from urdfdyn.constraints import constrained_forward_dynamics

ROBOTS = Path(__file__).resolve().parent.parent / "robots"
L = 0.25  # link length [m]
BASE_1 = np.array([0.0, -0.30])  # chain 1's base pivot (x, z) [m]


def chain1_inverse_kinematics(p, pd, pdd):
    """(θ1, θ2), their rates and accelerations (N, 2) putting chain 1's end at p (N, 2) (x, z)
    with velocity pd and acceleration pdd, elbow turned counter-clockwise (θ2 > 0)."""
    r = p - BASE_1
    dist = np.linalg.norm(r, axis=1)
    half = np.arccos(dist / (2 * L))
    q = np.stack([np.arctan2(r[:, 1], r[:, 0]) - half, 2 * half], axis=1)
    c1, s1 = np.cos(q[:, 0]), np.sin(q[:, 0])
    c12, s12 = np.cos(q.sum(1)), np.sin(q.sum(1))
    # ṗ = J θ̇ with x = l c1 + l c12, z = l s1 + l s12
    J = L * np.array([[-s1 - s12, -s12], [c1 + c12, c12]]).transpose(2, 0, 1)
    qd = np.linalg.solve(J, pd[..., None])[..., 0]
    w1, w12 = qd[:, 0], qd.sum(1)
    # p̈ = J θ̈ + J̇ θ̇
    Jdot_qd = -L * np.stack([c1 * w1**2 + c12 * w12**2, s1 * w1**2 + s12 * w12**2], axis=1)
    qdd = np.linalg.solve(J, (pdd - Jdot_qd)[..., None])[..., 0]
    return q, qd, qdd


def main(radius: float = 0.05, hz: float = 1.0, samples: int = 201) -> None:
    model = urdfdyn.load(ROBOTS / "parallel_3x2.urdf")
    chain = load_closed_chain(ROBOTS / "parallel_3x2.json", model)
    w = 2 * np.pi * hz
    t = np.linspace(0.0, 1.0 / hz, samples)
    cs, sn = np.cos(w * t), np.sin(w * t)
    p = radius * np.stack([cs, sn], 1)
    pd = radius * w * np.stack([-sn, cs], 1)
    pdd = -(w**2) * p
    sol = closed_chain_inverse_dynamics(chain, *chain1_inverse_kinematics(p, pd, pdd))

    print(f"parallel 3x2 manipulator: end point on a {radius * 100:g} cm circle at {hz:g} Hz, "
          f"{samples} samples")
    print("  t [s]   tau_theta1  tau_theta3  tau_theta5 [N m]  (minimum norm)")
    for i in range(0, samples, samples // 5):
        print(f"  {t[i]:5.2f}  " + "  ".join(f"{x:10.5f}" for x in sol.u[i]))
    h, _ = closure_residual(chain, sol.q)
    print(f"  max closure residual |h(q)|         {np.max(np.abs(h)):.1e} m")
    qdd, _ = constrained_forward_dynamics(model, sol.q, sol.qd, sol.tau, chain.constraint)
    print(f"  max |qdd - prescribed| (forward)    {np.max(np.abs(qdd - sol.qdd)):.1e} rad/s^2")

    # A preload: every base motor pushes +1 N m more; only its internal part is kept.
    pre = actuator_forces(chain, sol.q, sol.qd, sol.qdd, internal=[1.0, 1.0, 1.0])
    n = pre.internal_basis[0, :, 0]
    print(f"  internal-force direction at t = 0   {np.array2string(n, precision=4)}")
    print(f"  preloaded torques at t = 0          {np.array2string(pre.u[0], precision=5)}")
    print(f"  |u| minimum norm / preloaded         {np.linalg.norm(sol.u[0]):.5f} / "
          f"{np.linalg.norm(pre.u[0]):.5f} N m")
    qdd_pre, _ = constrained_forward_dynamics(model, sol.q, sol.qd, pre.tau, chain.constraint)
    print(f"  max |qdd - prescribed| (preloaded)  {np.max(np.abs(qdd_pre - sol.qdd)):.1e} "
          f"rad/s^2: the preload moves nothing")
    dlam = np.array2string(pre.lam[0] - sol.lam[0], precision=4)
    print(f"  closure force change at t = 0       {dlam} N (world x, z at tip1: tip2, tip3)")


if __name__ == "__main__":
    main()

"""The notes' planar pendulum in Cartesian coordinates (SPEC §6), simulated with urdfdyn.

A point mass m on two prismatic joints (x, y), gravity along −y, held on the circle
h(q) = ½ (x² + y² − l²) = 0 by a Holonomic constraint. With SPEC §6's sign
(M q̈ + N + Aᵀλ = τ, A = ∂h/∂q = (x, y)) the multiplier is

    λ = (m / l²) (ẋ² + ẏ² − g y),

the rod tension divided by l. (The notes' −(m/l²)(g y + ẋ² + ẏ²) is the same quantity with
y pointing down and the opposite sign of λ.) Run::

    python examples/planar_pendulum.py
"""

from __future__ import annotations

import numpy as np

import urdfdyn
from urdfdyn.constraints import Holonomic, simulate_constrained

URDF = """<robot name="cartesian_pendulum">
  <link name="world"/>
  <link name="slider_x"/>
  <link name="bob"><inertial><mass value="{m}"/>
    <inertia ixx="0" iyy="0" izz="0" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <joint name="x" type="prismatic"><parent link="world"/><child link="slider_x"/>
    <axis xyz="1 0 0"/><limit lower="-10" upper="10" effort="0" velocity="0"/></joint>
  <joint name="y" type="prismatic"><parent link="slider_x"/><child link="bob"/>
    <axis xyz="0 1 0"/><limit lower="-10" upper="10" effort="0" velocity="0"/></joint>
</robot>"""


def main(m: float = 1.0, l: float = 1.0, g: float = 9.81, phi0: float = 1.0) -> None:
    model = urdfdyn.load_string(URDF.format(m=m))
    circle = Holonomic(
        lambda q: 0.5 * (np.sum(q**2, axis=-1, keepdims=True) - l**2),  # h(q)
        jacobian=lambda q: q[..., None, :],  # A = ∂h/∂q = (x, y)
        drift=lambda q, qd: np.sum(qd**2, axis=-1, keepdims=True),  # Ȧ q̇ = ẋ² + ẏ²
    )
    q0 = np.array([l * np.sin(phi0), -l * np.cos(phi0)])
    traj = simulate_constrained(
        model, q0, [0.0, 0.0], circle, duration=10.0, dt=1e-2, gravity=(0, -g, 0)
    )
    x, y = traj.q.T
    v2 = np.sum(traj.qd**2, axis=-1)
    lam_closed = m / l**2 * (v2 - g * y)
    energy = 0.5 * m * v2 + m * g * y
    print(f"pendulum m={m} l={l} g={g}, released at {phi0} rad, 10 s, RK4 dt=10 ms, Baumgarte")
    print(f"  max |x²+y²−l²|            {np.max(np.abs(x**2 + y**2 - l**2)):.2e}")
    print(f"  max |λ − closed form|     {np.max(np.abs(traj.lam[:, 0] - lam_closed)):.2e}")
    print(f"  max |E − E0|              {np.max(np.abs(energy - energy[0])):.2e}")
    print(f"  tension at the bottom λl  {np.max(traj.lam[:, 0]) * l:.4f} N "
          f"(m g (3 − 2 cos φ0) = {m * g * (3 - 2 * np.cos(phi0)):.4f} N)")


if __name__ == "__main__":
    main()

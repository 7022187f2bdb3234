"""The notes' spherical pendulum in Cartesian coordinates (SPEC §6), against the URDF one.

A point mass m at x ∈ ℝ³ (three prismatic joints, the pivot at the origin), M = m I₃,
gravity g⃗ (V = −m g⃗·x, N = −m g⃗), held on the sphere by the holonomic constraint

    h(x) = ½ (|x|² − l²) = 0,   A = ∂h/∂x = xᵀ,   Ȧ ẋ = |ẋ|².

Projections (SPEC §6): A M⁻¹ Aᵀ = l²/m, so P_ω = I − Aᵀ(A M⁻¹Aᵀ)⁻¹A M⁻¹ = I − x xᵀ/l²
(the notes' (1/r²)[[y² + z², −xy, −xz], ...]) and P_T = P_ωᵀ = P_ω.

Multiplier, derived with SPEC §6's sign (M ẍ + N + Aᵀλ = τ, here τ = 0):

    λ = (A M⁻¹Aᵀ)⁻¹ (A M⁻¹ (τ − N) + Ȧ ẋ) = (m/l²) (g⃗·x + |ẋ|²),

= (m/l²)(|ẋ|² − g z) for g⃗ = (0, 0, −g). λ is the force the bob exerts on the rod along
∂h/∂x = x, per unit length: the rod pulls the bob with −Aᵀλ = −λ x (towards the pivot when
λ > 0) and the tension is l λ. With the opposite sign convention — h = ½(l² − |x|²), or
Pinocchio's multiplier λ_pin = −λ — the same quantity reads −(m/l²)(g⃗·x + |ẋ|²).

The bob's acceleration is checked against robots/spherical_pendulum.urdf (the same m and l,
in joint coordinates (φ, θ), unconstrained), and the reduction to the free coordinates
(x, y) (z dependent, A₂ = z) against its closed form M_r = m (I₂ + (x, y)(x, y)ᵀ / z²).
Run::

    python examples/spherical_pendulum.py
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

import urdfdyn
from urdfdyn.constraints import (
    Holonomic,
    PointContact,
    constrained_forward_dynamics,
    projections,
    simulate_constrained,
)
from urdfdyn.reduction import lagrange_dalembert_residual, reduced_dynamics

ROBOTS = Path(__file__).resolve().parent.parent / "robots"
# robots/spherical_pendulum.urdf: bob mass and pivot-to-bob length (checked in main()).
M_BOB, L_ROD = 0.947, 0.8263
GRAVITY = np.array([0.0, 0.0, -9.81])

URDF = """<robot name="cartesian_spherical_pendulum">
  <link name="world"/>
  <link name="slider_x"/>
  <link name="slider_y"/>
  <link name="bob"><inertial><mass value="{m}"/>
    <inertia ixx="0" iyy="0" izz="0" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <joint name="x" type="prismatic"><parent link="world"/><child link="slider_x"/>
    <axis xyz="1 0 0"/><limit lower="-10" upper="10" effort="0" velocity="0"/></joint>
  <joint name="y" type="prismatic"><parent link="slider_x"/><child link="slider_y"/>
    <axis xyz="0 1 0"/><limit lower="-10" upper="10" effort="0" velocity="0"/></joint>
  <joint name="z" type="prismatic"><parent link="slider_y"/><child link="bob"/>
    <axis xyz="0 0 1"/><limit lower="-10" upper="10" effort="0" velocity="0"/></joint>
</robot>"""


def cartesian(m: float = M_BOB, l: float = L_ROD, sign: float = 1.0):
    """(model, sphere constraint sign·½(|x|² − l²))."""
    model = urdfdyn.load_string(URDF.format(m=m))
    sphere = Holonomic(
        lambda q: sign * 0.5 * (np.sum(q**2, axis=-1, keepdims=True) - l**2),  # h(x)
        jacobian=lambda q: sign * q[..., None, :],  # A = sign xᵀ
        drift=lambda q, qd: sign * np.sum(qd**2, axis=-1, keepdims=True),  # Ȧ ẋ = sign |ẋ|²
    )
    return model, sphere


def joint_states(n: int, seed: int = 0):
    """Random (φ, θ) states of the URDF pendulum, θ away from the poles."""
    rng = np.random.default_rng(seed)
    q = np.stack([rng.uniform(-np.pi, np.pi, n), rng.uniform(0.2, np.pi - 0.2, n)], -1)
    return q, rng.normal(size=(n, 2))


def main() -> None:
    m, l = M_BOB, L_ROD
    urdf_model = urdfdyn.load(ROBOTS / "spherical_pendulum.urdf")  # q = (φ, θ)
    bob = PointContact(urdf_model, "bob", (0.0, 0.0, -l))  # the bob, l below the pivot
    model, sphere = cartesian(m, l)
    n = 16

    # States of the URDF pendulum mapped to the Cartesian bob: x = p(q) − pivot, ẋ = J q̇
    q_j, qd_j = joint_states(n)
    pivot = bob.position(np.zeros(2)) + np.array([0.0, 0.0, l])
    x = bob.position(q_j) - pivot
    J, Jd_qd = bob.A_and_drift(q_j, qd_j)
    xd = (J @ qd_j[..., None])[..., 0]
    assert np.allclose(np.linalg.norm(x, axis=-1), l, rtol=1e-14), "bob off the sphere"
    M_j = urdfdyn.mass_matrix(urdf_model, q_j)
    assert np.allclose(M_j[:, 1, 1], m * l**2, rtol=1e-12), "URDF pendulum: m l^2 differs"

    # Projections: P_ω = I − x xᵀ/l² and the identities of SPEC §6
    P_omega, P_T = projections(model, x, sphere)
    P_closed = np.eye(3) - x[:, :, None] * x[:, None, :] / l**2
    A = sphere.A(x)
    M = urdfdyn.mass_matrix(model, x)
    err_P = np.max(np.abs(P_omega - P_closed))
    ident = {
        "P_w M - M P_T": np.max(np.abs(P_omega @ M - M @ P_T)),
        "P_w A^T": np.max(np.abs(P_omega @ np.swapaxes(A, -1, -2))),
        "A P_T": np.max(np.abs(A @ P_T)),
        "P_T - P_w^T": np.max(np.abs(P_T - np.swapaxes(P_omega, -1, -2))),
    }
    assert err_P < 1e-14, f"P_omega differs from I - x x^T / l^2 by {err_P}"
    for name, value in ident.items():
        assert value < 1e-14, f"{name} = {value}"

    # λ against the closed form, both sign conventions
    qdd, lam = constrained_forward_dynamics(model, x, xd, np.zeros(3), sphere, GRAVITY)
    lam_closed = m / l**2 * (x @ GRAVITY + np.sum(xd**2, -1))
    err_lam = np.max(np.abs(lam[:, 0] - lam_closed)) / np.max(np.abs(lam_closed))
    assert err_lam < 1e-13, f"lambda differs from (m/l^2)(g.x + |x'|^2) by {err_lam}"
    model_neg, sphere_neg = cartesian(m, l, sign=-1.0)
    _, lam_neg = constrained_forward_dynamics(model_neg, x, xd, np.zeros(3), sphere_neg, GRAVITY)
    assert np.allclose(lam_neg[:, 0], -lam_closed, rtol=1e-13), "h -> -h must flip lambda"

    # The Cartesian bob accelerates like the URDF pendulum's: ẍ = J q̈ + J̇ q̇
    qdd_j = urdfdyn.forward_dynamics(urdf_model, q_j, qd_j, np.zeros(2), GRAVITY)
    xdd_urdf = (J @ qdd_j[..., None])[..., 0] + Jd_qd
    err_xdd = np.max(np.abs(qdd - xdd_urdf)) / np.max(np.abs(xdd_urdf))
    assert err_xdd < 1e-12, f"Cartesian x'' differs from the URDF pendulum's by {err_xdd}"

    # Reduction to (x, y): M_r = m (I + (x, y)(x, y)ᵀ / z²); same q̈; zero d'Alembert residual
    red = reduced_dynamics(model, x, xd, np.zeros(3), sphere, free=(0, 1), gravity=GRAVITY)
    xy, z = x[:, :2], x[:, 2]
    M_r_closed = m * (np.eye(2) + xy[:, :, None] * xy[:, None, :] / z[:, None, None] ** 2)
    err_Mr = np.max(np.abs(red.M_r - M_r_closed)) / np.max(np.abs(M_r_closed))
    err_red = np.max(np.abs(red.qdd - qdd)) / np.max(np.abs(qdd))
    res = lagrange_dalembert_residual(
        model, x, xd, red.qdd, np.zeros(3), sphere, free=(0, 1), gravity=GRAVITY
    )
    assert err_Mr < 1e-12, f"reduced inertia differs from m (I + xy xy^T / z^2) by {err_Mr}"
    assert err_red < 1e-12, f"reduced q'' differs from the multiplier form by {err_red}"
    assert np.max(np.abs(res)) < 1e-12 * m * 9.81, "Lagrange-d'Alembert residual not zero"

    print(f"spherical pendulum m={m} l={l}, {n} random states of robots/spherical_pendulum.urdf")
    print(f"  P_omega vs I - x x^T/l^2          {err_P:.1e}")
    for name, value in ident.items():
        print(f"  {name:33s} {value:.1e}")
    print(f"  lambda vs (m/l^2)(g.x + |x'|^2)   {err_lam:.1e} (relative)")
    print(f"  x'' vs the URDF pendulum          {err_xdd:.1e} (relative)")
    print(
        f"  reduced M_r vs closed form        {err_Mr:.1e}, q'' {err_red:.1e}, "
        f"d'Alembert residual {np.max(np.abs(res)):.1e}"
    )

    # 10 s of Baumgarte-stabilized simulation from a tilted, swirling start
    th0, ph_rate = 1.0, 2.0
    x0 = l * np.array([np.sin(th0), 0.0, -np.cos(th0)])
    xd0 = np.array([0.0, l * np.sin(th0) * ph_rate, 0.0])
    traj = simulate_constrained(model, x0, xd0, sphere, 10.0, 1e-2, gravity=GRAVITY)
    h = np.abs(sphere.h(traj.q)[:, 0])
    energy = 0.5 * m * np.sum(traj.qd**2, -1) - m * traj.q @ GRAVITY
    err_E = np.max(np.abs(energy - energy[0])) / np.abs(energy[0])
    # angular momentum about the vertical is conserved (gravity and the rod have no moment)
    Lz = m * (traj.q[:, 0] * traj.qd[:, 1] - traj.q[:, 1] * traj.qd[:, 0])
    err_L = np.max(np.abs(Lz - Lz[0])) / np.abs(Lz[0])
    assert np.max(h) < 1e-6, f"|h| reached {np.max(h)}"
    assert err_E < 1e-5 and err_L < 1e-5, f"energy {err_E} / momentum {err_L} drifted"
    print("  10 s, RK4 dt = 10 ms, Baumgarte alpha = beta = 10:")
    print(f"    max |h| = max |(|x|^2 - l^2)/2|  {np.max(h):.1e}")
    print(f"    max |E - E0| / |E0|              {err_E:.1e}")
    print(f"    max |Lz - Lz0| / |Lz0|           {err_L:.1e}")


if __name__ == "__main__":
    main()

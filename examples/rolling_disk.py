"""The notes' rolling disk (SPEC §6): a nonholonomic Pfaffian constraint, reduced.

A disk of mass m and radius ρ rolls upright without slipping on the plane. Coordinates
q = (x, y, θ, φ) as in the notes: (x, y) the contact point (= the centre's projection), θ
the heading, φ the rolling angle. As a URDF: prismatic x, prismatic y, a continuous joint
about z (θ) and one about the disk's axle, the heading frame's y (φ); the disk's inertia in
its frame is diag(I₁, I₂, I₁) (I₂ about the axle), so the Lagrangian is the notes'

    L = ½ m (ẋ² + ẏ²) + ½ I₁ θ̇² + ½ I₂ φ̇²      (M = diag(m, m, I₁, I₂), N = 0).

Rolling: the contact point has zero velocity, ẋ = ρ cos θ φ̇, ẏ = ρ sin θ φ̇, i.e.

    A(q) q̇ = [[1, 0, 0, −ρ cos θ], [0, 1, 0, −ρ sin θ]] q̇ = 0,   Ȧ q̇ = ρ θ̇ φ̇ (sin θ, −cos θ).

With the free coordinates q₁ = (θ, φ) (A₂ = I for (x, y)) the Lagrange–d'Alembert reduction
gives the notes' diag(I₁, I₂ + m ρ²) θ̈, φ̈ = (τ_θ, τ_φ). The constraint is not holonomic:
for the adapted basis S_θ = ∂/∂θ, S_φ = ρ cos θ ∂/∂x + ρ sin θ ∂/∂y + ∂/∂φ of the admissible
velocities, [S_θ, S_φ] = −ρ sin θ ∂/∂x + ρ cos θ ∂/∂y, and A [S_θ, S_φ] = ρ (−sin θ, cos θ)
≠ 0: the bracket leaves the distribution (it is not involutive). Run::

    python examples/rolling_disk.py
"""

from __future__ import annotations

import numpy as np

import urdfdyn
from urdfdyn.constraints import Pfaffian, constrained_forward_dynamics, simulate_constrained
from urdfdyn.reduction import distribution_brackets, reduced_dynamics

URDF = """<robot name="rolling_disk">
  <link name="world"/>
  <link name="slider_x"/>
  <link name="slider_y"/>
  <link name="heading"/>
  <link name="disk"><inertial><mass value="{m}"/>
    <inertia ixx="{I1}" iyy="{I2}" izz="{I1}" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <joint name="x" type="prismatic"><parent link="world"/><child link="slider_x"/>
    <axis xyz="1 0 0"/><limit lower="-100" upper="100" effort="0" velocity="0"/></joint>
  <joint name="y" type="prismatic"><parent link="slider_x"/><child link="slider_y"/>
    <axis xyz="0 1 0"/><limit lower="-100" upper="100" effort="0" velocity="0"/></joint>
  <joint name="theta" type="continuous"><parent link="slider_y"/><child link="heading"/>
    <origin xyz="0 0 {rho}"/><axis xyz="0 0 1"/></joint>
  <joint name="phi" type="continuous"><parent link="heading"/><child link="disk"/>
    <axis xyz="0 1 0"/></joint>
</robot>"""

# A uniform disk: I₂ = ½ m ρ² about its axle, I₁ = ¼ m ρ² about a diameter.
M_DISK, RHO = 2.0, 0.3
I1, I2 = 0.25 * M_DISK * RHO**2, 0.5 * M_DISK * RHO**2
FREE = (2, 3)  # q₁ = (θ, φ); q₂ = (x, y)


def disk(m: float = M_DISK, rho: float = RHO, I1: float = I1, I2: float = I2):
    """(model, rolling constraint) for the given parameters."""
    model = urdfdyn.load_string(URDF.format(m=m, rho=rho, I1=I1, I2=I2))

    def A(q):
        c, s = np.cos(q[..., 2]), np.sin(q[..., 2])
        one, zero = np.ones_like(c), np.zeros_like(c)
        return np.stack(
            [np.stack([one, zero, zero, -rho * c], -1), np.stack([zero, one, zero, -rho * s], -1)],
            axis=-2,
        )

    def drift(q, qd):
        # Ȧ q̇ = ρ θ̇ φ̇ (sin θ, −cos θ)
        w = rho * qd[..., 2] * qd[..., 3]
        return np.stack([w * np.sin(q[..., 2]), -w * np.cos(q[..., 2])], axis=-1)

    return model, Pfaffian(A, drift)


def admissible_state(theta: float, theta_rate: float, phi_rate: float, rho: float = RHO):
    """q, q̇ with (ẋ, ẏ) = ρ φ̇ (cos θ, sin θ)."""
    q = np.array([0.0, 0.0, theta, 0.0])
    qd = np.array(
        [rho * np.cos(theta) * phi_rate, rho * np.sin(theta) * phi_rate, theta_rate, phi_rate]
    )
    return q, qd


def main() -> None:
    model, rolling = disk()
    rng = np.random.default_rng(0)

    # Constraint rows and reduction at random states
    theta = rng.uniform(-np.pi, np.pi, 8)
    q = np.stack([rng.normal(size=8), rng.normal(size=8), theta, rng.normal(size=8)], -1)
    qd = np.stack([admissible_state(t, *rng.normal(size=2))[1] for t in theta])
    tau = np.concatenate([np.zeros((8, 2)), rng.normal(size=(8, 2))], axis=-1)
    red = reduced_dynamics(model, q, qd, tau, rolling, free=FREE)
    M_r_closed = np.diag([I1, I2 + M_DISK * RHO**2])
    err_Mr = np.max(np.abs(red.M_r - M_r_closed))
    assert err_Mr < 1e-14, f"reduced inertia differs from diag(I1, I2 + m rho^2) by {err_Mr}"
    qdd, _ = constrained_forward_dynamics(model, q, qd, tau, rolling)
    err_qdd = np.max(np.abs(red.qdd - qdd)) / np.max(np.abs(qdd))
    assert err_qdd < 1e-12, f"reduced q'' differs from the multiplier form by {err_qdd}"
    # θ̈ = τ_θ / I₁, φ̈ = τ_φ / (I₂ + m ρ²)
    assert np.allclose(red.qdd_free, tau[:, 2:] / np.diag(M_r_closed), rtol=1e-12)
    print(f"rolling disk m={M_DISK} rho={RHO} I1={I1} I2={I2}")
    print(
        f"  reduced inertia M_r = diag({red.M_r[0, 0, 0]:.6f}, {red.M_r[0, 1, 1]:.6f})"
        f" = diag(I1, I2 + m rho^2), |error| {err_Mr:.1e}"
    )
    print(f"  reduced vs multiplier form q''   {err_qdd:.1e} (relative)")

    # Not holonomic: A [S_θ, S_φ] = ρ (−sin θ, cos θ) ≠ 0
    brackets = distribution_brackets(model, q, rolling, free=FREE)[..., :, 0, 1]
    closed = RHO * np.stack([-np.sin(theta), np.cos(theta)], -1)
    err_br = np.max(np.abs(brackets - closed))
    assert err_br < 1e-9, f"A [S_theta, S_phi] differs from rho (-sin, cos) by {err_br}"
    print(
        f"  |A [S_theta, S_phi]| = {np.linalg.norm(brackets[0]):.6f} = rho: "
        "the distribution is not involutive (nonholonomic)"
    )

    # Free rolling: θ̇, φ̇ constant, the contact point runs on a circle of radius ρ φ̇ / θ̇
    q0, qd0 = admissible_state(0.3, 0.8, 5.0)
    R = RHO * qd0[3] / qd0[2]
    print("  5 s of free rolling (RK4, dt = 10 ms), contact path against the closed-form circle")
    print(f"  of radius {R:.4f} m:")
    print("    Baumgarte alpha   max |A q'|   max |T - T0|/T0   max distance to circle")
    # Baumgarte's velocity term 2 alpha A q' acts inside the RK4 stages, where A q' is not
    # zero: it costs accuracy here (the constraint has no position-level error to correct).
    for alpha, tol in [(10.0, 1e-6), (0.0, 1e-10)]:
        traj = simulate_constrained(model, q0, qd0, rolling, duration=5.0, dt=1e-2, alpha=alpha)
        Aqd = np.einsum("tkn,tn->tk", rolling.A(traj.q), traj.qd)
        energy = urdfdyn.kinetic_energy(model, traj.q, traj.qd)
        th = q0[2] + qd0[2] * traj.t
        x_closed = R * (np.sin(th) - np.sin(q0[2]))
        y_closed = -R * (np.cos(th) - np.cos(q0[2]))
        err_path = np.max(np.hypot(traj.q[:, 0] - x_closed, traj.q[:, 1] - y_closed))
        err_E = np.max(np.abs(energy - energy[0])) / energy[0]
        err_A = np.max(np.abs(Aqd))
        assert err_A < tol, f"alpha={alpha}: rolling constraint |A q'| reached {err_A}"
        assert err_E < tol, f"alpha={alpha}: kinetic energy drifted by {err_E} (relative)"
        assert err_path < tol, f"alpha={alpha}: contact path left the circle by {err_path} m"
        print(f"    {alpha:15.1f}   {err_A:10.1e}   {err_E:15.1e}   {err_path:10.1e} m")


if __name__ == "__main__":
    main()

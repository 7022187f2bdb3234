"""Hybrid position/force control of the notes (SPEC §6) on a 2-link arm touching a wall.

The planar arm of robots/planar_2dof.urdf (gravity (0, −g, 0) in its plane) holds its tip
on the wall x = X_WALL: one holonomic constraint h(q) = x_tip(q) − X_WALL, A = ∂h/∂q the
x row of the tip's Jacobian (world axes), λ the force the tip exerts on the wall along +x
(SPEC §6 sign: M q̈ + C q̇ + N + Aᵀλ = τ). The constraint manifold Q is parametrized by the
tip's height y on the wall, q = ψ(y), q̇ = J ẏ with J = J_tip⁻¹ (0, 1)ᵀ, and q̈ = J ÿ + J̇ ẏ
with J̇ ẏ = −J_tip⁻¹ (J̇_tip q̇) (J_tip the 2×2 in-plane tip Jacobian).

The notes' control law, τ = M J (q̃̈_d − K_v ė − K_p e) + C₁ + N + Aᵀ(−μ_d + K_I ∫(μ − μ_d)),
is written for the multiplier μ of the force the wall exerts *on the arm*, μ = −λ
(Pinocchio's sign); C₁ = C q̇ + M J̇ ẏ. In urdfdyn's λ it reads

    τ = M J (ÿ_d − K_v ė − K_p e) + M J̇ ẏ + C q̇ + N + Aᵀ (λ_d − K_I ∫ (λ − λ_d)),

e = y − y_d. (Taken literally with SPEC's λ, the law would drive λ to −λ_d and its integral
would be unstable.) Closed loop, with an unmodelled constant force δ on the tip normal to
the wall (τ_dist = Aᵀδ): Jᵀ(...) gives JᵀMJ (ë + K_v ė + K_p e) = 0 (AJ = 0), and the
normal part gives λ − λ_d = δ − K_I w, ẇ = λ − λ_d with w = ∫(λ − λ_d): the force error
decays as δ e^{−K_I t} — the integral rejects δ — and the position error like a critically
damped second-order system (K_v² = 4 K_p).

The plant is urdfdyn's constrained dynamics with Baumgarte stabilization (α = β = 10, the
defaults of simulate_constrained), integrated by RK4 together with the controller's
integrator state w; the force sensor reads the exact λ. Run::

    python examples/hybrid_force_control.py            # prints, checks, writes the PNG
    python examples/hybrid_force_control.py --no-plot  # without matplotlib
"""

from __future__ import annotations

import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np

import urdfdyn
from urdfdyn.constraints import Constraint, PointContact, constrained_forward_dynamics

HERE = Path(__file__).resolve().parent
GRAVITY = np.array([0.0, -9.81, 0.0])
X_WALL = 0.55  # m, the wall's x in the base frame


class Wall(Constraint):
    """The arm's tip on the wall x = x_wall: 1 row, h(q) = x_tip(q) − x_wall."""

    def __init__(self, model: urdfdyn.Model, x_wall: float = X_WALL):
        self.tip = PointContact(model, "tool0")
        self.x_wall, self.dim = x_wall, 1

    def A_and_drift(self, q, qd):
        A, drift = self.tip.A_and_drift(q, qd)
        return A[..., :1, :], drift[..., :1]

    def error(self, q):
        return self.tip.position(q)[..., :1] - self.x_wall


@dataclass(frozen=True)
class Gains:
    """K_p, K_v on the wall coordinate, K_I on the force, desired force λ_d (N, on the wall)."""

    k_p: float = 100.0
    k_v: float = 20.0
    k_i: float = 10.0
    lam_d: float = 10.0


def path(t: float) -> tuple[float, float, float]:
    """Desired tip height on the wall y_d(t) and its first two derivatives."""
    y0, amp, w = 0.1, 0.1, 2.0
    return y0 + amp * np.sin(w * t), amp * w * np.cos(w * t), -amp * w**2 * np.sin(w * t)


def inverse_kinematics(model: urdfdyn.Model, x: float, y: float) -> np.ndarray:
    """Joint angles putting the tip at (x, y), elbow bent negatively (closed form)."""
    home = PointContact(model, "tool0").position(np.zeros(2))
    elbow = PointContact(model, "link2").position(np.zeros(2))
    l1, l2 = elbow[0], home[0] - elbow[0]
    c2 = (x**2 + y**2 - l1**2 - l2**2) / (2 * l1 * l2)
    q2 = -np.arccos(c2)
    q1 = np.arctan2(y, x) - np.arctan2(l2 * np.sin(q2), l1 + l2 * np.cos(q2))
    return np.array([q1, q2])


def control(
    model: urdfdyn.Model,
    gains: Gains,
    t: float,
    q: np.ndarray,
    qd: np.ndarray,
    w: float,
    tip: tuple[np.ndarray, np.ndarray, np.ndarray],
) -> np.ndarray:
    """The hybrid law τ(t, q, q̇, w), w = ∫(λ − λ_d) the controller's integrator state;
    ``tip`` = (position (3,), Jacobian rows (3, 2), J̇ q̇ (3,)) of the tip, world axes."""
    position, J_tip, tip_drift = tip[0], tip[1][:2], tip[2][:2]  # in-plane rows (x, y)
    A = J_tip[:1]
    y_d, yd_d, ydd_d = path(t)
    # e = y − y_d on the wall, ė = ẏ − ẏ_d
    e = position[1] - y_d
    e_dot = J_tip[1] @ qd - yd_d
    v = ydd_d - gains.k_v * e_dot - gains.k_p * e
    # q̈_des = J v + J̇ ẏ = J_tip⁻¹ ((0, v) − J̇_tip q̇)
    qdd_des = np.linalg.solve(J_tip, np.array([0.0, v]) - tip_drift)
    M = urdfdyn.mass_matrix(model, q)
    bias = urdfdyn.nonlinear_effects(model, q, qd, GRAVITY)  # C q̇ + N
    # τ = M q̈_des + C q̇ + N + Aᵀ (λ_d − K_I w)
    return M @ qdd_des + bias + A[0] * (gains.lam_d - gains.k_i * w)


@dataclass(frozen=True)
class Run:
    """Samples at t (N,): q (N, 2), position error e (N,), force error λ − λ_d (N,),
    constraint error h (N,), torques τ (N, 2)."""

    t: np.ndarray
    q: np.ndarray
    e: np.ndarray
    force_error: np.ndarray
    h: np.ndarray
    tau: np.ndarray


def run(
    duration: float = 3.0,
    dt: float = 1e-2,
    gains: Gains = Gains(),  # frozen, so a safe default
    disturbance: float = -3.0,
    y_offset: float = 0.05,
    alpha: float = 10.0,
    beta: float = 10.0,
) -> Run:
    """Simulate the closed loop from rest at y_d(0) + ``y_offset`` on the wall, with the
    unmodelled normal force ``disturbance`` (N, along +x) on the tip."""
    model = urdfdyn.load(HERE.parent / "robots" / "planar_2dof.urdf")
    wall = Wall(model)

    def deriv(t, q, qd, w):
        tip = (wall.tip.position(q), *wall.tip.A_and_drift(q, qd))
        tau = control(model, gains, t, q, qd, w, tip)
        A, h = tip[1][:1], tip[0][:1] - wall.x_wall
        # Baumgarte: A q̈ + Ȧ q̇ + 2α A q̇ + β² h = 0 (as simulate_constrained)
        offset = 2 * alpha * (A @ qd) + beta**2 * h
        # the plant: M q̈ + C q̇ + N + Aᵀλ = τ + Aᵀδ
        qdd, lam = constrained_forward_dynamics(
            model, q, qd, tau + A[0] * disturbance, wall, GRAVITY, drift_offset=offset
        )
        return qdd, lam[0] - gains.lam_d, tau, tip[0][1] - path(t)[0], h[0]

    q = inverse_kinematics(model, X_WALL, path(0.0)[0] + y_offset)
    qd, w = np.zeros(2), 0.0
    n_steps = round(duration / dt)
    rows = []
    for step in range(n_steps + 1):
        t = step * dt
        a1, f1, tau, e, h_err = deriv(t, q, qd, w)
        rows.append((t, q.copy(), e, f1, h_err, tau))
        if step == n_steps:
            break
        # RK4 on (q, q̇, w)' = (q̇, q̈, λ − λ_d)
        half = 0.5 * dt
        a2, f2, *_ = deriv(t + half, q + half * qd, qd + half * a1, w + half * f1)
        v2 = qd + half * a1
        a3, f3, *_ = deriv(t + half, q + half * v2, qd + half * a2, w + half * f2)
        v3 = qd + half * a2
        a4, f4, *_ = deriv(t + dt, q + dt * v3, qd + dt * a3, w + dt * f3)
        v4 = qd + dt * a3
        q = q + dt / 6 * (qd + 2 * v2 + 2 * v3 + v4)
        qd = qd + dt / 6 * (a1 + 2 * a2 + 2 * a3 + a4)
        w = w + dt / 6 * (f1 + 2 * f2 + 2 * f3 + f4)
    t, qs, e, f, hs, taus = zip(*rows, strict=True)
    return Run(np.array(t), np.array(qs), np.array(e), np.array(f), np.array(hs), np.array(taus))


def plot(result: Run, path_png: Path) -> None:
    """Position and force errors over time (log scale) to ``path_png``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(7, 5.5), sharex=True)
    ax1.semilogy(result.t, np.abs(result.e), label="|e| = |y − y_d| (m)")
    ax1.semilogy(result.t, np.abs(result.h), label="|h| = |x_tip − x_wall| (m)", lw=0.8)
    ax1.set_ylabel("position")
    ax1.legend(loc="upper right")
    ax1.grid(True, which="both", alpha=0.3)
    ax1.set_title("2-link arm on a wall: hybrid position/force control (notes, SPEC §6)")
    ax2.semilogy(
        result.t,
        np.abs(result.force_error),
        color="C3",
        label="|λ − λ_d| (N), λ_d = 10 N, 3 N unmodelled pull",
    )
    ax2.set_ylabel("force")
    ax2.set_xlabel("t (s)")
    ax2.legend(loc="upper right")
    ax2.grid(True, which="both", alpha=0.3)
    fig.tight_layout()
    fig.savefig(path_png, dpi=110)
    plt.close(fig)


def main(argv: list[str] | None = None) -> None:
    argv = sys.argv[1:] if argv is None else argv
    result = run()
    late = result.t >= 2.0
    e_late = np.max(np.abs(result.e[late]))
    f_late = np.max(np.abs(result.force_error[late]))
    h_max = np.max(np.abs(result.h))
    print(
        f"hybrid force control, planar_2dof on the wall x = {X_WALL} m, "
        f"{result.t[-1]:.0f} s, RK4 dt = {result.t[1] * 1e3:.0f} ms"
    )
    print(
        f"  position error |y - y_d|  at t=0: {abs(result.e[0]):.3f} m, "
        f"max after 2 s: {e_late:.1e} m"
    )
    print(
        f"  force error |lambda - lambda_d| at t=0: {abs(result.force_error[0]):.3f} N, "
        f"max after 2 s: {f_late:.1e} N"
    )
    print(f"  constraint error max |h|: {h_max:.1e} m")
    assert e_late < 1e-3, f"position error after 2 s is {e_late} m"
    assert f_late < 1e-3, f"force error after 2 s is {f_late} N"
    if "--no-plot" not in argv:
        out = HERE / "hybrid_force_control.png"
        plot(result, out)
        print(f"  wrote {out.relative_to(HERE.parent)}")


if __name__ == "__main__":
    main()

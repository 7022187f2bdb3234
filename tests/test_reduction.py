"""Lagrange–d'Alembert reduction (SPEC §6) against the multiplier form.

``constrained_forward_dynamics`` (tested against Pinocchio in test_constraints.py) is the
reference: the reduced q̈ = S q̈₁ + s and the recovered λ must agree with it at 1e-9 relative,
and the Lagrange–d'Alembert residual (evaluated by the Newton–Euler inverse dynamics, not by
the reduction) must vanish there — and not at another admissible q̈.
"""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import numpy as np
import pytest

import urdfdyn
from urdfdyn.compare import random_states
from urdfdyn.constraints import (
    Holonomic,
    Pfaffian,
    PointContact,
    SingularConstraintError,
    constrained_forward_dynamics,
    projections,
    stack,
)
from urdfdyn.reduction import distribution_brackets, lagrange_dalembert_residual, reduced_dynamics

TOL = 1e-9
POINT = np.array([0.05, -0.02, 0.1])
EXAMPLES = Path(__file__).resolve().parent.parent / "examples"


def load_example(name: str):
    spec = importlib.util.spec_from_file_location(f"example_{name}", EXAMPLES / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # dataclasses look their module up there
    spec.loader.exec_module(module)
    return module


def rel(ours, ref) -> float:
    ours, ref = np.asarray(ours), np.asarray(ref)
    return float(np.max(np.abs(ours - ref)) / max(np.max(np.abs(ref)), 1e-300))


@pytest.fixture(scope="module")
def panda(erd_dir):
    return urdfdyn.load(erd_dir / "panda_description/urdf/panda.urdf", mimic=False)


@pytest.fixture(scope="module")
def ur5(erd_dir):
    return urdfdyn.load(erd_dir / "ur_description/urdf/ur5_robot.urdf", mimic=False)


def ur5_pfaffian() -> Pfaffian:
    """Two smooth, non-integrable rows on the UR5's six coordinates (drift by differences)."""

    def A(q):
        c0, s0, s2, c1 = np.cos(q[..., 0]), np.sin(q[..., 0]), np.sin(q[..., 2]), np.cos(q[..., 1])
        one, zero = np.ones_like(c0), np.zeros_like(c0)
        row1 = np.stack([c0, s0, zero, one, zero, 0.3 * s2], -1)
        row2 = np.stack([zero, s2, c1, zero, one, 0.5 * q[..., 3]], -1)
        return np.stack([row1, row2], -2)

    return Pfaffian(A)


def cases(panda, ur5):
    """name -> (model, constraint, free coordinates), holonomic and not, on real robots."""
    hand = PointContact(panda, "panda_hand", POINT)
    return {
        # holonomic, from the kinematics: the hand point fixed; q₂ = joints 1, 2, 4
        "panda point": (panda, hand, (2, 4, 5, 6, 7, 8)),
        # holonomic, user h(q) = (x, z) of the hand point, A and drift by differences
        "panda holonomic": (
            panda,
            Holonomic(lambda q: hand.position(q)[..., [0, 2]]),
            (0, 2, 4, 5, 6, 7, 8),
        ),
        # two points (6 rows), three free coordinates
        "panda stack": (
            panda,
            stack([PointContact(panda, "panda_link4", POINT), hand]),
            (2, 7, 8),
        ),
        # nonholonomic Pfaffian on the UR5, default free = the first four coordinates
        "ur5 pfaffian": (ur5, ur5_pfaffian(), None),
    }


CASES = ["panda point", "panda holonomic", "panda stack", "ur5 pfaffian"]


def admissible(model, constraint, n, seed):
    """Random q, τ and a velocity with A q̇ = 0 (P_T applied to a random one)."""
    q, qd, tau = random_states(model, n, seed=seed)
    _, P_T = projections(model, q, constraint)
    return q, (P_T @ qd[..., None])[..., 0], tau


@pytest.mark.parametrize("name", CASES)
def test_reduction_equals_multiplier_form(panda, ur5, name):
    model, c, free = cases(panda, ur5)[name]
    q, qd, tau = admissible(model, c, 12, seed=21)
    red = reduced_dynamics(model, q, qd, tau, c, free=free)
    qdd, lam = constrained_forward_dynamics(model, q, qd, tau, c)
    assert rel(red.qdd, qdd) < TOL, f"{name}: reduced q'' vs the multiplier form"
    assert rel(red.lam, lam) < TOL, f"{name}: recovered lambda vs the multiplier form"
    # the reduced equations themselves: M_r q̈₁ + b_r = τ_r with q̈₁ = q̈[free]
    k = lam.shape[-1]
    m = model.nq - k
    assert red.M_r.shape == (12, m, m) and red.qdd_free.shape == (12, m)
    assert rel(red.qdd_free, qdd[..., list(red.free)]) < TOL, f"{name}: q''_1"
    lhs = (red.M_r @ qdd[..., list(red.free), None])[..., 0] + red.bias_r
    assert rel(lhs, red.tau_r) < TOL, f"{name}: M_r q''_1 + b_r = tau_r at the solution"
    # M_r symmetric positive definite; S spans ker A; q̇ = S q̇₁ for admissible q̇
    assert np.allclose(
        red.M_r, np.swapaxes(red.M_r, -1, -2), rtol=0, atol=1e-12 * np.abs(red.M_r).max()
    )
    assert np.all(np.linalg.eigvalsh(red.M_r) > 0), f"{name}: M_r not positive definite"
    A = c.A(q)
    assert np.max(np.abs(A @ red.basis)) < 1e-9 * np.max(np.abs(A)), f"{name}: A S != 0"
    qd_from_free = (red.basis @ qd[..., list(red.free), None])[..., 0]
    assert rel(qd_from_free, qd) < TOL, f"{name}: q' = S q'_1"
    assert rel(red.Phi @ qd[..., list(red.free), None], qd[..., list(red.dependent), None]) < TOL


@pytest.mark.parametrize("name", CASES)
def test_lagrange_dalembert_residual(panda, ur5, name):
    """SPEC §6: (E₁) − A₁ᵀ A₂⁻ᵀ (E₂) = 0, E = d/dt ∂L/∂q̇ − ∂L/∂q − τ = RNEA(q, q̇, q̈) − τ,
    at the constrained q̈ (either form); at an admissible q̈ shifted by S δ it is M_r δ."""
    model, c, free = cases(panda, ur5)[name]
    q, qd, tau = admissible(model, c, 8, seed=22)
    red = reduced_dynamics(model, q, qd, tau, c, free=free)
    qdd, _ = constrained_forward_dynamics(model, q, qd, tau, c)
    scale = np.max(np.abs(tau)) + np.max(np.abs(urdfdyn.nonlinear_effects(model, q, qd)))
    for label, a in [("reduced", red.qdd), ("multiplier", qdd)]:
        res = lagrange_dalembert_residual(model, q, qd, a, tau, c, free=free)
        assert res.shape == (8, len(red.free))
        assert np.max(np.abs(res)) < TOL * scale, f"{name}: residual at the {label} q''"
    # an admissible but wrong q̈ (shifted along the free directions by δ): residual M_r δ
    delta = np.random.default_rng(26).normal(size=red.qdd_free.shape)
    wrong = red.qdd + (red.basis @ delta[..., None])[..., 0]
    res = lagrange_dalembert_residual(model, q, qd, wrong, tau, c, free=free)
    assert rel(res, (red.M_r @ delta[..., None])[..., 0]) < TOL, f"{name}: residual != M_r delta"


@pytest.mark.parametrize("name", ["ur5 pfaffian", "rolling disk"])
def test_dynamics_in_cotangent_of_Q_nonholonomic(panda, ur5, name):
    """SPEC §6 for Pfaffian (nonholonomic) rows too: P_ω (M q̈ + C q̇ + N) = P_ω τ at the
    solution, and the rest is the constraint force, (I − P_ω)(τ − M q̈ − C q̇ − N) = Aᵀλ.
    (test_constraints.py checks the first on the Panda's frame constraints.)"""
    if name == "rolling disk":
        disk = load_example("rolling_disk")
        model, c = disk.disk()
        q, qd, tau = random_states(model, 10, seed=27)
    else:
        model, c, _ = cases(panda, ur5)[name]
        q, qd, tau = admissible(model, c, 10, seed=27)
    qdd, lam = constrained_forward_dynamics(model, q, qd, tau, c)
    P_omega, _ = projections(model, q, c)
    M = urdfdyn.mass_matrix(model, q)
    E = (M @ qdd[..., None])[..., 0] + urdfdyn.nonlinear_effects(model, q, qd) - tau
    scale = np.max(np.abs(tau)) + np.max(np.abs(E))
    assert np.max(np.abs(P_omega @ E[..., None])) < TOL * scale, f"{name}: P_w (M q'' + b - tau)"
    At_lam = (np.swapaxes(c.A(q), -1, -2) @ lam[..., None])[..., 0]
    rest = ((np.eye(model.nq) - P_omega) @ -E[..., None])[..., 0]
    assert rel(rest, At_lam) < TOL, f"{name}: (I - P_w)(tau - M q'' - b) = A^T lambda"


def test_reduction_batched_equals_per_sample(panda, ur5):
    model, c, free = cases(panda, ur5)["panda stack"]
    q, qd, tau = admissible(model, c, 6, seed=23)
    red = reduced_dynamics(
        model, q.reshape(2, 3, -1), qd.reshape(2, 3, -1), tau.reshape(2, 3, -1), c, free=free
    )
    assert red.qdd.shape == (2, 3, model.nq) and red.M_r.shape == (2, 3, 3, 3)
    for i in range(6):
        one = reduced_dynamics(model, q[i], qd[i], tau[i], c, free=free)
        assert np.allclose(red.qdd.reshape(6, -1)[i], one.qdd, rtol=1e-12, atol=1e-12)
        assert np.allclose(red.M_r.reshape(6, 3, 3)[i], one.M_r, rtol=1e-12, atol=1e-12)


def test_singular_A2_names_the_sample():
    """Rolling disk with (x, φ) dependent: A₂ = [[1, −ρ cos θ], [0, −ρ sin θ]] is singular
    where sin θ = 0 — here only at sample 2."""
    disk = load_example("rolling_disk")
    model, rolling = disk.disk()
    theta = np.array([0.4, 1.0, np.pi, -2.0])
    q = np.stack([np.zeros(4), np.zeros(4), theta, np.zeros(4)], -1)
    qd = np.stack([disk.admissible_state(t, 0.5, 1.0)[1] for t in theta])
    with pytest.raises(SingularConstraintError, match=r"at sample \(2,\)") as info:
        reduced_dynamics(model, q, qd, np.zeros(4), rolling, free=(1, 2))
    msg = str(info.value)
    assert "\n" not in msg and "x, phi" in msg and "free" in msg
    assert isinstance(info.value, urdfdyn.UrdfdynError)
    with pytest.raises(SingularConstraintError, match="singular"):
        lagrange_dalembert_residual(model, q, qd, qd, np.zeros(4), rolling, free=(1, 2))
    # the other samples reduce fine
    red = reduced_dynamics(model, q[[0, 1, 3]], qd[[0, 1, 3]], np.zeros(4), rolling, free=(1, 2))
    qdd, _ = constrained_forward_dynamics(model, q[[0, 1, 3]], qd[[0, 1, 3]], np.zeros(4), rolling)
    assert rel(red.qdd, qdd) < TOL
    # a bad split of the coordinates
    with pytest.raises(ValueError, match="expected 2 distinct"):
        reduced_dynamics(model, q, qd, np.zeros(4), rolling, free=(2,))
    with pytest.raises(ValueError, match=r"0\.\.3"):
        reduced_dynamics(model, q, qd, np.zeros(4), rolling, free=(2, 7))


def test_rolling_disk_reduced_inertia_exact():
    """The notes: with q₁ = (θ, φ), M_r = diag(I₁, I₂ + m ρ²), b_r = 0, so
    (I₁ θ̈, (I₂ + m ρ²) φ̈) = (τ_θ, τ_φ) — for random parameters and states."""
    disk = load_example("rolling_disk")
    rng = np.random.default_rng(24)
    for _ in range(3):
        m, rho, I1 = rng.uniform(0.5, 3.0), rng.uniform(0.1, 0.6), rng.uniform(0.01, 0.3)
        I2 = rng.uniform(0.2, 1.9) * I1  # diag(I1, I2, I1) physical: I2 <= 2 I1
        model, rolling = disk.disk(m, rho, I1, I2)
        theta, rates = rng.uniform(-np.pi, np.pi, 10), rng.normal(size=(10, 2))
        q = np.stack([*rng.normal(size=(2, 10)), theta, rng.normal(size=10)], -1)
        qd = np.stack(
            [disk.admissible_state(t, *r, rho=rho)[1] for t, r in zip(theta, rates, strict=True)]
        )
        tau = rng.normal(size=(10, 4))
        red = reduced_dynamics(model, q, qd, tau, rolling, free=(2, 3))
        M_r = np.diag([I1, I2 + m * rho**2])
        assert np.max(np.abs(red.M_r - M_r)) < 1e-14 * np.max(M_r), "M_r = diag(I1, I2+m rho^2)"
        assert np.max(np.abs(red.bias_r)) < 1e-13, "reduced bias of the rolling disk is zero"
        # τ_r = (τ_θ + 0, τ_φ + ρ (cos θ τ_x + sin θ τ_y)): the (x, y) forces enter through Φ
        tau_r = np.stack(
            [tau[:, 2], tau[:, 3] + rho * (np.cos(theta) * tau[:, 0] + np.sin(theta) * tau[:, 1])],
            -1,
        )
        assert rel(red.tau_r, tau_r) < 1e-14
        assert rel(red.qdd_free, tau_r / np.diag(M_r)) < 1e-13
        # Φ = −A₂⁻¹ A₁ = [[0, ρ cos θ], [0, ρ sin θ]]
        Phi = np.zeros((10, 2, 2))
        Phi[:, 0, 1], Phi[:, 1, 1] = rho * np.cos(theta), rho * np.sin(theta)
        assert np.max(np.abs(red.Phi - Phi)) < 1e-15


def test_involutivity_holonomic_vs_not(panda, ur5):
    """Frobenius: A [S_i, S_j] vanishes for holonomic constraints (to the differences'
    accuracy) and not for the rolling disk (exactly ρ (−sin θ, cos θ)) or the UR5 Pfaffian."""
    disk = load_example("rolling_disk")
    model, rolling = disk.disk()
    theta = np.linspace(-3, 3, 7)
    q = np.stack([np.zeros(7), np.ones(7), theta, np.zeros(7)], -1)
    br = distribution_brackets(model, q, rolling, free=(2, 3))
    assert br.shape == (7, 2, 2, 2)
    expected = disk.RHO * np.stack([-np.sin(theta), np.cos(theta)], -1)
    assert np.max(np.abs(br[..., 0, 1] - expected)) < 1e-10, "disk: A [S_theta, S_phi]"
    assert np.allclose(br[..., 1, 0], -br[..., 0, 1]) and np.allclose(br[..., 0, 0], 0)
    cs = cases(panda, ur5)
    for name in ["panda point", "panda stack"]:
        model, c, free = cs[name]
        q, _, _ = random_states(model, 4, seed=25)
        A_scale = np.max(np.abs(c.A(q)))
        br = distribution_brackets(model, q, c, free=free)
        assert np.max(np.abs(br)) < 1e-6 * A_scale, f"{name}: holonomic but brackets {br.max()}"
    model, c, free = cs["ur5 pfaffian"]
    q, _, _ = random_states(model, 4, seed=25)
    assert np.min(np.max(np.abs(distribution_brackets(model, q, c)), axis=(-1, -2, -3))) > 1e-2


# --- The examples ---------------------------------------------------------------------------


def test_hybrid_force_control_converges():
    """The notes' hybrid law on the 2-link arm at the wall (headless): position and force
    errors below 1e-3 after 2 s, the tip on the wall throughout; without the force integral
    the unmodelled 3 N pull stays in the force error."""
    hybrid = load_example("hybrid_force_control")
    result = hybrid.run(duration=2.5)
    late = result.t >= 2.0
    assert abs(result.e[0]) == pytest.approx(0.05) and abs(result.force_error[0]) > 1.0
    assert np.max(np.abs(result.e[late])) < 1e-3, "position error after 2 s"
    assert np.max(np.abs(result.force_error[late])) < 1e-3, "force error after 2 s"
    assert np.max(np.abs(result.h)) < 1e-6, "tip left the wall"
    # the errors decay (not merely small at the end): monotone envelope over the first 1.5 s
    assert np.max(np.abs(result.e[(result.t > 1.0) & (result.t < 1.5)])) < 1e-2 * abs(result.e[0])
    no_integral = hybrid.run(duration=2.5, gains=hybrid.Gains(k_i=0.0))
    assert np.min(np.abs(no_integral.force_error[late])) > 2.9, "K_I = 0 should leave 3 N"
    assert np.max(np.abs(no_integral.e[late])) < 1e-3  # the position loop is unaffected

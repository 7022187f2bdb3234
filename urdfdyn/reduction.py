"""Lagrange–d'Alembert reduction of constrained dynamics to free coordinates (SPEC §6).

Split the coordinates q into free ones q₁ (m = nq − k of them) and dependent ones q₂ (k),
so that the constraint rows read A = [A₁ A₂] with A₂ (k × k) invertible. Admissible
velocities and accelerations are then parametrized by the free ones::

    q̇₂ = −A₂⁻¹ A₁ q̇₁ =: Φ q̇₁,            q̇ = S q̇₁,  S = [I; Φ]  (rows in q's order),
    q̈₂ = Φ q̈₁ − A₂⁻¹ Ȧ q̇,               q̈ = S q̈₁ + s,  s = [0; −A₂⁻¹ Ȧ q̇],

the second line being A q̈ + Ȧ q̇ = 0 solved for q̈₂. Since A S = A₁ + A₂ Φ = 0, the
constraint forces Aᵀλ do no work on S (d'Alembert), and Sᵀ applied to
M q̈ + C q̇ + N + Aᵀλ = τ leaves the reduced equations in q₁ alone::

    M_r q̈₁ + b_r = τ_r,    M_r = Sᵀ M S,   b_r = Sᵀ (M s + C q̇ + N),   τ_r = Sᵀ τ.

Sᵀ E = E₁ + Φᵀ E₂ = E₁ − A₁ᵀ A₂⁻ᵀ E₂ with E = d/dt ∂L/∂q̇ − ∂L/∂q − τ = M q̈ + C q̇ + N − τ,
which is the notes' Lagrange–d'Alembert equation; :func:`lagrange_dalembert_residual`
evaluates it for any q̈ (through the Newton–Euler inverse dynamics, independently of the
reduction). The multipliers follow from the dependent rows: A₂ᵀ λ = τ₂ − (M q̈ + C q̇ + N)₂.

:func:`distribution_brackets` tests whether the distribution Δ_q = ker A(q) is involutive
(Frobenius: a Pfaffian constraint is holonomic iff it is), by the Lie brackets of the
adapted basis S.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .constraints import Constraint, SingularConstraintError
from .dynamics import GRAVITY, batch_states, cholesky_solve, inverse_dynamics, nonlinear_effects
from .lagrangian import mass_matrix
from .model import Model

Array = NDArray[np.float64]


@dataclass(frozen=True)
class ReducedDynamics:
    """The reduced equations M_r q̈₁ + b_r = τ_r at one (batch of) state(s).

    ``free`` (m,) and ``dependent`` (k,) are indices into q; ``Phi`` (..., k, m) maps q̇₁ to
    q̇₂; ``basis`` S (..., nq, m) with q̇ = S q̇₁ (its columns span ker A); ``offset`` s
    (..., nq) with q̈ = S q̈₁ + s; ``M_r`` (..., m, m); ``bias_r`` (..., m) = Sᵀ(M s + C q̇ +
    N); ``tau_r`` (..., m) = Sᵀ τ; ``qdd_free`` q̈₁ (..., m); ``qdd`` the full q̈ (..., nq);
    ``lam`` (..., k) the multipliers in the constraint's rows (SPEC §6 sign, as
    :func:`~urdfdyn.constraints.constrained_forward_dynamics`)."""

    free: tuple[int, ...]
    dependent: tuple[int, ...]
    Phi: Array
    basis: Array
    offset: Array
    M_r: Array
    bias_r: Array
    tau_r: Array
    qdd_free: Array
    qdd: Array
    lam: Array


def _split(model: Model, k: int, free: Sequence[int] | None) -> tuple[list[int], list[int]]:
    """(free, dependent) index lists; default: the first nq − k coordinates are free."""
    nq = model.nq
    if free is None:
        free = range(nq - k)
    free_idx = [int(i) for i in free]
    if len(free_idx) != nq - k or len(set(free_idx)) != len(free_idx):
        raise ValueError(
            f"free: expected {nq - k} distinct coordinates (nq = {nq}, k = {k} constraint "
            f"rows), got {list(free)}"
        )
    if any(not 0 <= i < nq for i in free_idx):
        raise ValueError(f"free: indices must lie in 0..{nq - 1}, got {free_idx}")
    dependent = [i for i in range(nq) if i not in free_idx]
    return free_idx, dependent


def _check_A2(model: Model, A2: Array, dependent: list[int], rcond: float) -> None:
    """Raise SingularConstraintError naming the first sample where A₂ is (near) singular."""
    sv = np.linalg.svd(A2, compute_uv=False)  # (..., k), descending
    ok = sv[..., -1] > rcond * sv[..., 0]
    if np.all(ok):
        return
    bad = np.argwhere(~ok)[0] if ok.ndim else ()
    where = f" at sample {tuple(int(i) for i in bad)}" if ok.ndim else ""
    names = ", ".join(model.joint_names[i] for i in dependent)
    cond = sv[(*bad, 0)] / sv[(*bad, -1)] if sv[(*bad, -1)] > 0 else np.inf
    raise SingularConstraintError(
        f"A2 (the constraint columns of the dependent coordinates {names}) is singular{where} "
        f"(condition number {cond:.3g}); choose other free coordinates"
    )


def _basis(
    model: Model, A: Array, free: list[int], dependent: list[int], rcond: float
) -> tuple[Array, Array]:
    """(Φ (..., k, m), S (..., nq, m)) from A (..., k, nq)."""
    A1, A2 = A[..., free], A[..., dependent]
    _check_A2(model, A2, dependent, rcond)
    # Φ = −A₂⁻¹ A₁
    Phi = -np.linalg.solve(A2, A1)
    # S = [I; Φ] with its rows placed at q's free and dependent indices
    S = np.zeros((*A.shape[:-2], model.nq, len(free)))
    S[..., free, :] = np.eye(len(free))
    S[..., dependent, :] = Phi
    return Phi, S


def reduced_dynamics(
    model: Model,
    q: ArrayLike,
    qd: ArrayLike,
    tau: ArrayLike,
    constraint: Constraint,
    *,
    free: Sequence[int] | None = None,
    gravity: ArrayLike = GRAVITY,
    rcond: float = 1e-12,
) -> ReducedDynamics:
    """The Lagrange–d'Alembert reduction of M q̈ + C q̇ + N + Aᵀλ = τ, A q̈ + Ȧ q̇ = 0 to the
    free coordinates q₁ = q[free] (default: the first nq − k), batched over leading axes:

        M_r = Sᵀ M S,  b_r = Sᵀ (M s + C q̇ + N),  τ_r = Sᵀ τ,  q̈₁ = M_r⁻¹ (τ_r − b_r),

    S = [I; Φ], Φ = −A₂⁻¹A₁, s = [0; −A₂⁻¹ Ȧ q̇] (module docstring). q (..., nq), q̇ should
    satisfy A q̇ = 0 (the result equals the multiplier form for any q̇, but q̇₂ = Φ q̇₁ only
    for admissible ones). Raises :class:`~urdfdyn.constraints.SingularConstraintError` naming
    the sample where A₂ is singular (σ_min ≤ rcond σ_max), and ValueError for a bad ``free``.
    """
    q, qd, tau = batch_states(model, q=q, qd=qd, tau=tau)
    A, drift = constraint.A_and_drift(q, qd)
    free_idx, dependent = _split(model, A.shape[-2], free)
    Phi, S = _basis(model, A, free_idx, dependent, rcond)
    St = np.swapaxes(S, -1, -2)
    # s = [0; −A₂⁻¹ Ȧ q̇]: the part of q̈ that keeps A q̈ + Ȧ q̇ = 0 at q̈₁ = 0
    s = np.zeros(q.shape)
    s[..., dependent] = -np.linalg.solve(A[..., dependent], drift[..., None])[..., 0]
    M = mass_matrix(model, q)
    bias = nonlinear_effects(model, q, qd, gravity)  # C q̇ + N
    # M_r = Sᵀ M S, b_r = Sᵀ (M s + C q̇ + N), τ_r = Sᵀ τ
    M_r = St @ M @ S
    bias_r = (St @ ((M @ s[..., None])[..., 0] + bias)[..., None])[..., 0]
    tau_r = (St @ tau[..., None])[..., 0]
    # q̈₁ = M_r⁻¹ (τ_r − b_r) (M_r is positive definite: S has full column rank)
    qdd_free = cholesky_solve(np.linalg.cholesky(M_r), tau_r - bias_r)
    # q̈ = S q̈₁ + s
    qdd = (S @ qdd_free[..., None])[..., 0] + s
    # A₂ᵀ λ = τ₂ − (M q̈ + C q̇ + N)₂
    rest = tau - (M @ qdd[..., None])[..., 0] - bias
    lam = np.linalg.solve(np.swapaxes(A[..., dependent], -1, -2), rest[..., dependent, None])[
        ..., 0
    ]
    return ReducedDynamics(
        tuple(free_idx), tuple(dependent), Phi, S, s, M_r, bias_r, tau_r, qdd_free, qdd, lam
    )


def lagrange_dalembert_residual(
    model: Model,
    q: ArrayLike,
    qd: ArrayLike,
    qdd: ArrayLike,
    tau: ArrayLike,
    constraint: Constraint,
    *,
    free: Sequence[int] | None = None,
    gravity: ArrayLike = GRAVITY,
    rcond: float = 1e-12,
) -> Array:
    """The left side of SPEC §6's Lagrange–d'Alembert equation (..., m):

        (d/dt ∂L/∂q̇₁ − ∂L/∂q₁ − τ₁) − A₁ᵀ A₂⁻ᵀ (d/dt ∂L/∂q̇₂ − ∂L/∂q₂ − τ₂),

    with d/dt ∂L/∂q̇ − ∂L/∂q = M q̈ + C q̇ + N evaluated by the Newton–Euler inverse dynamics
    at the given q̈. Zero (with A q̈ + Ȧ q̇ = 0) exactly at the constrained motion."""
    q, qd, qdd, tau = batch_states(model, q=q, qd=qd, qdd=qdd, tau=tau)
    A = constraint.A(q)
    free_idx, dependent = _split(model, A.shape[-2], free)
    A1, A2 = A[..., free_idx], A[..., dependent]
    _check_A2(model, A2, dependent, rcond)
    # E = d/dt ∂L/∂q̇ − ∂L/∂q − τ
    E = inverse_dynamics(model, q, qd, qdd, gravity=gravity) - tau
    # E₁ − A₁ᵀ A₂⁻ᵀ E₂
    A2t_inv_E2 = np.linalg.solve(np.swapaxes(A2, -1, -2), E[..., dependent, None])
    return E[..., free_idx] - (np.swapaxes(A1, -1, -2) @ A2t_inv_E2)[..., 0]


def distribution_brackets(
    model: Model,
    q: ArrayLike,
    constraint: Constraint,
    *,
    free: Sequence[int] | None = None,
    eps: float = 1e-4,
    rcond: float = 1e-12,
) -> Array:
    """A(q) [S_i, S_j](q) (..., k, m, m) for the adapted basis S = [I; Φ] of Δ_q = ker A(q).

    The Lie bracket [X, Y] = (∂Y/∂q) X − (∂X/∂q) Y is taken by central differences of S
    along its columns, Richardson-extrapolated from steps ``eps`` and ``eps``/2 (error
    ~eps⁴ relative to the fourth derivatives of S, plus roundoff ~1e-16/eps). Δ is
    involutive — the constraint holonomic (Frobenius) — iff this vanishes at every q; a
    non-zero entry (i, j) means the bracket of the i-th and j-th free directions leaves the
    admissible velocities."""
    (q,) = batch_states(model, q=q)
    k = constraint.A(q).shape[-2]
    free_idx, dependent = _split(model, k, free)

    def basis(qs: Array) -> Array:
        return _basis(model, constraint.A(qs), free_idx, dependent, rcond)[1]

    S = basis(q)
    m = len(free_idx)
    # DS[..., i] = (∂S/∂q) S_i: the derivative of every column along column i
    DS = []
    for i in range(m):
        step = eps * S[..., :, i]
        # central differences at steps eps and eps/2, Richardson-extrapolated (error ~eps⁴)
        d1 = (basis(q + step) - basis(q - step)) / (2 * eps)
        d2 = (basis(q + step / 2) - basis(q - step / 2)) / eps
        DS.append((4 * d2 - d1) / 3)
    DS = np.stack(DS, axis=-3)  # (..., i, nq, j): derivative of S_j along S_i
    # [S_i, S_j] = (∂S_j/∂q) S_i − (∂S_i/∂q) S_j
    brackets = DS - np.swapaxes(DS, -3, -1)  # (..., i, nq, j)
    brackets = np.moveaxis(brackets, -2, -1)  # (..., i, j, nq)
    A = constraint.A(q)
    return np.einsum("...kn,...ijn->...kij", A, brackets)

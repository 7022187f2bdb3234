"""Constrained dynamics: holonomic and Pfaffian constraints on a URDF tree (SPEC §6).

A constraint is k rows A(q) q̇ = 0 (velocity level). Every constraint object has the same
interface, batched over leading axes like the rest of urdfdyn:

- ``A(q)`` (..., k, nq): the constraint matrix;
- ``drift(q, qd)`` (..., k): Ȧ(q, q̇) q̇, so that the acceleration-level constraint reads
  A q̈ + Ȧ q̇ = 0;
- ``A_and_drift(q, qd)``: both at once (the frame constraints share one kinematic pass);
- ``error(q)`` (..., k) or ``None``: the position-level residual h(q) when the constraint is
  holonomic and its target is known (used by Baumgarte stabilization only).

Kinds and the axes their rows (and so their multipliers λ) live in:

- :class:`PointContact` — a point p of a link frame held fixed in the world; 3 rows, the
  point's linear velocity in **world (root) axes**, A = R_{0f} (J^b_v − p̂ J^b_ω);
- :class:`Weld` — a link frame welded to the world; 6 rows, the frame's **body twist**
  V^b = (v, ω) in its own axes (Pinocchio's ``LOCAL``), A = J^b;
- :class:`LoopClosure` — two frames a, b of the tree held together: ``dims=3`` keeps a point
  of b on a point of a, rows ẋ_b − ẋ_a in **world axes**; ``dims=6`` keeps the relative pose
  g_ab = g_{0a}⁻¹ g_{0b} constant, rows the twist of b relative to a **in frame a's axes**,
  Ad_{g_ab} V^b_b − V^b_a;
- :class:`Pfaffian` — user callables A(q) and (optionally) the drift;
- :class:`Holonomic` — a user function h(q) (..., k), A = ∂h/∂q by central differences
  unless the jacobian is given, the drift by differences along q̇ unless given;
- :func:`stack` — several constraints, rows concatenated in order.

Sign of the multipliers. urdfdyn follows SPEC §6::

    M q̈ + C q̇ + N + Aᵀ λ = τ,      A q̈ + Ȧ q̇ = 0,

so λ is the force the constrained system exerts **on its environment** in the constraint's
rows, and −Aᵀλ the constraint force acting on the joints (a point mass resting on a
PointContact, gravity −z, has λ = (0, 0, −m g): it pushes down on its support).
Pinocchio writes M q̈ + b = τ + Jᵀ λ_pin with J q̈ + γ = 0: with the same rows (J = A,
γ = Ȧ q̇), **λ_pin = −λ**. Against ``pinocchio.constraintDynamics`` with
``RigidConstraintModel(..., ReferenceFrame.LOCAL)`` (its own rows, tested): CONTACT_6D to
the world gives λ_pin = −λ (Weld); CONTACT_3D to the world λ_pin = −R_{0f}ᵀ λ
(PointContact); between frames a and b (rows J_a − J_b in a's axes) CONTACT_3D gives
λ_pin = R_{0a}ᵀ λ and CONTACT_6D λ_pin = λ (LoopClosure).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .dynamics import (
    GRAVITY,
    batch_states,
    cholesky_solve,
    nonlinear_effects,
    solve_mass_batch,
    solve_mass_one,
)
from .errors import UrdfdynError
from .fast_kinematics import frame_state_batch
from .kinematics import forward_pass, frame_poses, jacobians
from .lagrangian import mass_matrix
from .model import Model
from .spatial import Ad_inv_twist, adjoint, bracket, hat, inverse

Array = NDArray[np.float64]


class SingularConstraintError(UrdfdynError):
    """A M⁻¹ Aᵀ is singular: the constraints are redundant (or degenerate at this q)."""


class Constraint:
    """Base class: k velocity-level constraint rows A(q) q̇ = 0 on the coordinates q."""

    def A(self, q: ArrayLike) -> Array:
        """Constraint matrix A(q) (..., k, nq)."""
        return self.A_and_drift(q, np.zeros_like(np.asarray(q, dtype=float)))[0]

    def drift(self, q: ArrayLike, qd: ArrayLike) -> Array:
        """Ȧ(q, q̇) q̇ (..., k): the constraint acceleration at q̈ = 0."""
        return self.A_and_drift(q, qd)[1]

    def A_and_drift(self, q: ArrayLike, qd: ArrayLike) -> tuple[Array, Array]:
        """(A (..., k, nq), Ȧ q̇ (..., k)) at once."""
        raise NotImplementedError

    def error(self, q: ArrayLike) -> Array | None:
        """Position-level residual h(q) (..., k) with ∂h/∂q = A, or None if unknown."""
        return None


def _states(*arrays: ArrayLike) -> list[Array]:
    out = [np.asarray(a, dtype=float) for a in arrays]
    shape = np.broadcast_shapes(*(a.shape for a in out))
    return [np.broadcast_to(a, shape) for a in out]


@dataclass(frozen=True)
class _FrameMotion:
    """Per frame (axis -3/-2 = frame index): pose g_{0f} (..., F, 4, 4), body Jacobian J^b
    (..., F, 6, nq), body twist V^b (..., F, 6) and dV^b/dt at q̈ = 0 (..., F, 6)."""

    g: Array
    Jb: Array
    V: Array
    Vd: Array


def _frame_motion(model: Model, q: Array, qd: Array, frames: Sequence[str]) -> _FrameMotion:
    q, qd = batch_states(model, q=q, qd=qd)
    if q.ndim >= 2 and model.n_joints:
        # a batch: poses, body Jacobians, twists and their derivatives at q̈ = 0 from one
        # pass over the poses of the carrying joints (urdfdyn.fast_kinematics)
        body = [model.link(name).body for name in frames]
        offset = np.array([model.link(name).pose for name in frames]).reshape(-1, 4, 4)
        flat = q.reshape(-1, model.nq), qd.reshape(-1, model.nq)
        g, Jb, V, Vd = frame_state_batch(model, *flat, body, offset)
        batch, F = q.shape[:-1], len(frames)
        return _FrameMotion(
            g.reshape(*batch, F, 4, 4),
            Jb.reshape(*batch, F, 6, model.nq),  # type: ignore[union-attr]
            V.reshape(*batch, F, 6),
            Vd.reshape(*batch, F, 6),
        )
    g = frame_poses(model, q, frames)
    Jb = jacobians(model, q, frames, body=True)
    # One forward pass with q̈ = 0 and no gravity: V̇ is then the velocity-product term only.
    fp = forward_pass(model, model.joint_positions(q), model.joint_rates(qd))
    V = np.zeros((*q.shape[:-1], len(frames), 6))
    Vd = np.zeros_like(V)
    for k, name in enumerate(frames):
        link = model.link(name)
        if link.body >= 0:
            # V_f = Ad_{h⁻¹} V_body for a frame rigidly attached at h; likewise V̇.
            V[..., k, :] = Ad_inv_twist(link.pose, fp.V[link.body])
            Vd[..., k, :] = Ad_inv_twist(link.pose, fp.Vd[link.body])
    return _FrameMotion(g, Jb, V, Vd)


def _point_rows(m: _FrameMotion, k: int, p: Array) -> tuple[Array, Array, Array]:
    """World position (..., 3), velocity rows (..., 3, nq) and classical acceleration at
    q̈ = 0 (..., 3) of the point p (3,) of frame k, all in world axes."""
    R, o = m.g[..., k, :3, :3], m.g[..., k, :3, 3]
    Jv, Jw = m.Jb[..., k, :3, :], m.Jb[..., k, 3:, :]
    v, w = m.V[..., k, :3], m.V[..., k, 3:]
    vd, wd = m.Vd[..., k, :3], m.Vd[..., k, 3:]
    # ẋ = R (v + ω × p) = R (J_v − p̂ J_ω) q̇
    A = R @ (Jv - hat(p) @ Jw)
    # ẍ = R (v̇ + ω̇ × p + ω × (v + ω × p))   (d/dt R = R ω̂)
    a = np.cross(w, v + np.cross(w, p))
    a = (R @ (vd + np.cross(wd, p) + a)[..., None])[..., 0]
    return o + (R @ p), A, a


class PointContact(Constraint):
    """The point ``point`` (3,) of link frame ``frame`` (in that frame's coordinates) held
    fixed in the world: 3 rows, the point's velocity in **world (root) axes**.

    A(q) = R_{0f} (J^b_v − p̂ J^b_ω) (..., 3, nq); drift = the point's classical acceleration
    at q̈ = 0, R (v̇ + ω̇ × p + ω × (v + ω × p)), in world axes; λ (..., 3) is the force the
    point exerts on the world, in world axes. ``anchor`` (3,), the world position the point is
    held at, makes ``error(q)`` = x(q) − anchor available (Baumgarte stabilization).
    """

    def __init__(
        self,
        model: Model,
        frame: str,
        point: ArrayLike = (0.0, 0.0, 0.0),
        anchor: ArrayLike | None = None,
    ):
        model.link(frame)  # UnknownFrameError naming it if absent
        self.model, self.frame, self.dim = model, frame, 3
        self.point = np.asarray(point, dtype=float).reshape(3)
        self.anchor = None if anchor is None else np.asarray(anchor, dtype=float).reshape(3)

    def A_and_drift(self, q: ArrayLike, qd: ArrayLike) -> tuple[Array, Array]:
        m = _frame_motion(self.model, *_states(q, qd), [self.frame])
        _, A, a = _point_rows(m, 0, self.point)
        return A, a

    def position(self, q: ArrayLike) -> Array:
        """World position of the point (..., 3)."""
        g = frame_poses(self.model, q, [self.frame])[..., 0, :, :]
        return g[..., :3, 3] + g[..., :3, :3] @ self.point

    def error(self, q: ArrayLike) -> Array | None:
        return None if self.anchor is None else self.position(q) - self.anchor


def _pose_error(g: Array, target: Array) -> Array:
    """A first-order pose error (..., 6) of g against target, in g's axes: (R^T (p − p*),
    ½ vee(R*ᵀR − RᵀR*)) — zero at g = target, derivative V^b there."""
    R, p = g[..., :3, :3], g[..., :3, 3]
    Rt, pt = target[..., :3, :3], target[..., :3, 3]
    e_p = (np.swapaxes(R, -1, -2) @ (p - pt)[..., None])[..., 0]
    S = np.swapaxes(Rt, -1, -2) @ R
    S = 0.5 * (S - np.swapaxes(S, -1, -2))
    e_w = np.stack([S[..., 2, 1], S[..., 0, 2], S[..., 1, 0]], axis=-1)
    return np.concatenate([e_p, e_w], axis=-1)


class Weld(Constraint):
    """Link frame ``frame`` welded to the world: 6 rows, its **body twist** V^b = (v, ω) in
    its own axes (Pinocchio's ``LOCAL``).

    A(q) = J^b (..., 6, nq); drift = dV^b/dt at q̈ = 0 (..., 6) — the derivative of the
    body-twist coordinates (Pinocchio's LOCAL spatial acceleration, *not* the classical
    one); λ = (f, m) (..., 6) is the wrench the frame exerts on the world, in the frame's
    axes, about its origin. ``target`` (4, 4), the pose it is welded at, enables ``error``.
    """

    def __init__(self, model: Model, frame: str, target: ArrayLike | None = None):
        model.link(frame)
        self.model, self.frame, self.dim = model, frame, 6
        self.target = None if target is None else np.asarray(target, dtype=float)

    def A_and_drift(self, q: ArrayLike, qd: ArrayLike) -> tuple[Array, Array]:
        m = _frame_motion(self.model, *_states(q, qd), [self.frame])
        return m.Jb[..., 0, :, :], m.Vd[..., 0, :]

    def error(self, q: ArrayLike) -> Array | None:
        if self.target is None:
            return None
        return _pose_error(frame_poses(self.model, q, [self.frame])[..., 0, :, :], self.target)


class LoopClosure(Constraint):
    """Two frames of the tree held together — how a closed chain is described on a tree.

    ``dims=3``: the point ``point_b`` of ``frame_b`` stays on the point ``point_a`` of
    ``frame_a``; rows ẋ_b − ẋ_a (..., 3, nq) in **world axes**, drift the difference of the
    classical accelerations; this is exactly h(q) = x_b − x_a, so ``error`` is available.
    λ (3,) in world axes: Aᵀλ = J_bᵀλ − J_aᵀλ, i.e. the constraint applies −λ at point b
    and +λ at point a.

    ``dims=6``: the relative pose g_ab = g_{0a}⁻¹ g_{0b} stays constant; rows the twist of b
    relative to a **in frame a's axes**, ġ_ab g_ab⁻¹ = Ad_{g_ab} V^b_b − V^b_a (..., 6, nq);
    drift = Ad_{g_ab} V̇^b_b − V̇^b_a + [Ad_{g_ab} V^b_b, V^b_a] at q̈ = 0. λ (6,) is a
    wrench in frame a's axes about a's origin. ``target`` (4, 4), the g_ab to keep, enables
    ``error`` (a first-order pose error in b's axes; default: none).
    """

    def __init__(
        self,
        model: Model,
        frame_a: str,
        frame_b: str,
        dims: int = 3,
        *,
        point_a: ArrayLike = (0.0, 0.0, 0.0),
        point_b: ArrayLike = (0.0, 0.0, 0.0),
        target: ArrayLike | None = None,
    ):
        if dims not in (3, 6):
            raise ValueError(f"LoopClosure: dims must be 3 or 6, got {dims!r}")
        model.link(frame_a)
        model.link(frame_b)
        self.model, self.frame_a, self.frame_b, self.dim = model, frame_a, frame_b, dims
        self.point_a = np.asarray(point_a, dtype=float).reshape(3)
        self.point_b = np.asarray(point_b, dtype=float).reshape(3)
        self.target = None if target is None else np.asarray(target, dtype=float)

    def A_and_drift(self, q: ArrayLike, qd: ArrayLike) -> tuple[Array, Array]:
        m = _frame_motion(self.model, *_states(q, qd), [self.frame_a, self.frame_b])
        if self.dim == 3:
            _, A_a, a_a = _point_rows(m, 0, self.point_a)
            _, A_b, a_b = _point_rows(m, 1, self.point_b)
            return A_b - A_a, a_b - a_a  # d/dt (x_b − x_a)
        g_ab = inverse(m.g[..., 0, :, :]) @ m.g[..., 1, :, :]
        Ad = adjoint(g_ab)
        # ġ_ab g_ab⁻¹ = Ad_{g_ab} V_b − V_a
        A = Ad @ m.Jb[..., 1, :, :] - m.Jb[..., 0, :, :]
        W_b = (Ad @ m.V[..., 1, :, None])[..., 0]  # b's twist in a's axes
        # d/dt(Ad_{g_ab} V_b) = Ad_{g_ab}(V̇_b + ad_{V_ab} V_b) = Ad V̇_b + [W_b, V_a]
        Vd_b = (Ad @ m.Vd[..., 1, :, None])[..., 0]
        return A, Vd_b - m.Vd[..., 0, :] + bracket(W_b, m.V[..., 0, :])

    def error(self, q: ArrayLike) -> Array | None:
        g = frame_poses(self.model, q, [self.frame_a, self.frame_b])
        if self.dim == 3:
            p = np.stack([self.point_a, self.point_b])[..., None]
            x = g[..., :3, 3] + (g[..., :3, :3] @ p)[..., 0]
            return x[..., 1, :] - x[..., 0, :]
        if self.target is None:
            return None
        return _pose_error(inverse(g[..., 0, :, :]) @ g[..., 1, :, :], self.target)


def _directional_second(f: Callable[[Array], Array], q: Array, qd: Array, eps: float) -> Array:
    """d²/ds² f(q + s q̇) at s = 0 by central differences, step eps/|q̇|∞ (..., k)."""
    n = np.max(np.abs(qd), axis=-1, keepdims=True)
    s = np.where(n > 0, n, 1.0)
    u = qd / s  # |u|∞ = 1 (or u = 0)
    d2 = (f(q + eps * u) - 2.0 * f(q) + f(q - eps * u)) / eps**2
    return d2 * (s**2)


class Pfaffian(Constraint):
    """User-given Pfaffian constraint A(q) q̇ = 0.

    ``A(q)`` maps q (..., nq) to (..., k, nq) (must accept leading batch axes). ``drift(q,
    qd)`` -> (..., k) gives Ȧ q̇; if omitted it is (A(q + ε u) − A(q − ε u))/(2ε) q̇ |q̇|∞
    with u = q̇/|q̇|∞ (central differences along q̇, ε = 1e-6; error ~1e-10 relative).
    """

    def __init__(
        self,
        A: Callable[[Array], ArrayLike],
        drift: Callable[[Array, Array], ArrayLike] | None = None,
        *,
        eps: float = 1e-6,
    ):
        self._A, self._drift, self.eps = A, drift, eps

    def A(self, q: ArrayLike) -> Array:
        return np.asarray(self._A(np.asarray(q, dtype=float)), dtype=float)

    def A_and_drift(self, q: ArrayLike, qd: ArrayLike) -> tuple[Array, Array]:
        q, qd = _states(q, qd)
        A = self.A(q)
        if self._drift is not None:
            return A, np.asarray(self._drift(q, qd), dtype=float)
        n = np.max(np.abs(qd), axis=-1, keepdims=True)
        s = np.where(n > 0, n, 1.0)
        u = qd / s
        # Ȧ q̇ = (∂A/∂q · q̇) q̇, the directional derivative by central differences
        dA = (self.A(q + self.eps * u) - self.A(q - self.eps * u)) / (2 * self.eps)
        return A, (dA @ qd[..., None])[..., 0] * s


class Holonomic(Constraint):
    """User-given holonomic constraint h(q) = 0, h: (..., nq) -> (..., k), batched.

    A = ∂h/∂q: ``jacobian(q)`` (..., k, nq) if given, else **central differences** of h with
    step ``eps`` = 1e-6 per coordinate (error ~1e-10 relative). Drift Ȧ q̇ = d²/ds² h(q +
    s q̇): ``drift(q, qd)`` if given; else central differences of the jacobian along q̇ (step
    1e-6) when ``jacobian`` is given, or second differences of h along q̇ (step 1e-4, error
    ~1e-8 relative) when it is not.
    """

    def __init__(
        self,
        h: Callable[[Array], ArrayLike],
        jacobian: Callable[[Array], ArrayLike] | None = None,
        drift: Callable[[Array, Array], ArrayLike] | None = None,
        *,
        eps: float = 1e-6,
    ):
        self._h, self._jacobian, self._drift, self.eps = h, jacobian, drift, eps

    def h(self, q: ArrayLike) -> Array:
        return np.asarray(self._h(np.asarray(q, dtype=float)), dtype=float)

    def error(self, q: ArrayLike) -> Array:
        return self.h(q)

    def A(self, q: ArrayLike) -> Array:
        q = np.asarray(q, dtype=float)
        if self._jacobian is not None:
            return np.asarray(self._jacobian(q), dtype=float)
        E = self.eps * np.eye(q.shape[-1])
        # ∂h/∂q_j ≈ (h(q + ε e_j) − h(q − ε e_j)) / 2ε, all j in one batched call
        D = (self.h(q[..., None, :] + E) - self.h(q[..., None, :] - E)) / (2 * self.eps)
        return np.swapaxes(D, -1, -2)  # (..., nq, k) -> (..., k, nq)

    def A_and_drift(self, q: ArrayLike, qd: ArrayLike) -> tuple[Array, Array]:
        q, qd = _states(q, qd)
        A = self.A(q)
        if self._drift is not None:
            return A, np.asarray(self._drift(q, qd), dtype=float)
        if self._jacobian is not None:
            return A, Pfaffian(self.A, eps=self.eps).A_and_drift(q, qd)[1]
        return A, _directional_second(self.h, q, qd, 1e-4)


class Stack(Constraint):
    """Several constraints, their rows concatenated in the given order (λ likewise)."""

    def __init__(self, constraints: Sequence[Constraint]):
        if not constraints:
            raise ValueError("stack: no constraints")
        self.constraints = tuple(constraints)

    def A_and_drift(self, q: ArrayLike, qd: ArrayLike) -> tuple[Array, Array]:
        parts = [c.A_and_drift(q, qd) for c in self.constraints]
        return (
            np.concatenate([np.asarray(A) for A, _ in parts], axis=-2),
            np.concatenate([np.asarray(d) for _, d in parts], axis=-1),
        )

    def error(self, q: ArrayLike) -> Array | None:
        errors = [c.error(q) for c in self.constraints]
        if any(e is None for e in errors):
            return None
        return np.concatenate(errors, axis=-1)  # type: ignore[arg-type]


def stack(constraints: Sequence[Constraint]) -> Stack:
    """One constraint from several: rows (and multipliers) concatenated in order."""
    return Stack(constraints)


# --- Solves -----------------------------------------------------------------------------


def _triangular_solve(L: Array, B: Array) -> Array:
    """X (..., n, m) with L X = B, L (..., n, n) lower triangular (forward substitution)."""
    n = L.shape[-1]
    X = np.empty(np.broadcast_shapes((*L.shape[:-2], n, 1), B.shape))
    for i in range(n):
        X[..., i, :] = (B[..., i, :] - np.sum(L[..., i, :i, None] * X[..., :i, :], axis=-2)) / L[
            ..., i, i, None
        ]
    return X


def _back_solve(L: Array, B: Array) -> Array:
    """X (..., n, m) with Lᵀ X = B, L (..., n, n) lower triangular (back substitution)."""
    n = L.shape[-1]
    X = np.empty(np.broadcast_shapes((*L.shape[:-2], n, 1), B.shape))
    for i in reversed(range(n)):
        X[..., i, :] = (
            B[..., i, :] - np.sum(L[..., i + 1 :, i, None] * X[..., i + 1 :, :], axis=-2)
        ) / L[..., i, i, None]
    return X


def _factor_operational(
    L: Array, A: Array, damping: float | None, rcond: float
) -> tuple[Array, Array]:
    """Y = L⁻¹ Aᵀ (..., nq, k) and the Cholesky factor L_G of G = A M⁻¹ Aᵀ (+ ε I) = Yᵀ Y.

    Raises SingularConstraintError when G is singular: a pivot of its Cholesky factor with
    L_G[i, i]² ≤ rcond · G[i, i] means row i depends on the rows before it."""
    Y = _triangular_solve(L, np.swapaxes(A, -1, -2))
    G = np.swapaxes(Y, -1, -2) @ Y  # A M⁻¹ Aᵀ = (L⁻¹Aᵀ)ᵀ (L⁻¹Aᵀ)
    return Y, _factor_checked(G, damping, rcond)


def _factor_checked(G: Array, damping: float | None, rcond: float) -> Array:
    """L_G (..., k, k), the Cholesky factor of G = A M⁻¹ Aᵀ, or of G + ε I with
    ``damping=ε`` (its lower triangle read). Raises SingularConstraintError when it is
    singular, or (undamped) when a pivot has L_G[i, i]² ≤ rcond · G[i, i]: row i depends on
    the rows before it."""
    k = G.shape[-1]
    if damping is not None:
        G = G + float(damping) * np.eye(k)  # (A M⁻¹ Aᵀ + ε I)
    hint = "redundant constraints? pass damping=eps for a damped solve"
    try:
        LG = np.linalg.cholesky(G)
    except np.linalg.LinAlgError:
        raise SingularConstraintError(f"A M^-1 A^T ({k}x{k}) is singular ({hint})") from None
    if damping is None:
        ratio = np.diagonal(LG, axis1=-2, axis2=-1) ** 2 / np.diagonal(G, axis1=-2, axis2=-1)
        if not np.all(ratio > rcond):
            bad = np.argwhere(~(ratio > rcond))[0]
            where = f" at sample {tuple(int(i) for i in bad[:-1])}" if ratio.ndim > 1 else ""
            raise SingularConstraintError(
                f"A M^-1 A^T ({k}x{k}) is singular{where}: constraint row {int(bad[-1])} "
                f"depends on the rows before it ({hint})"
            )
    return LG


def _solve_mass(model: Model, q: Array, rhs: Array) -> Array:
    """M(q)⁻¹ rhs (..., nq, m) for q (..., nq), as forward dynamics solves (a batch by the
    chunked CRBA's row Cholesky, one state by one LAPACK solve)."""
    if q.ndim >= 2 and model.nq:
        return solve_mass_batch(model, q, rhs)
    return solve_mass_one(model, mass_matrix(model, q), rhs)


def constrained_forward_dynamics(
    model: Model,
    q: ArrayLike,
    qd: ArrayLike,
    tau: ArrayLike,
    constraint: Constraint,
    gravity: ArrayLike = GRAVITY,
    damping: float | None = None,
    *,
    rcond: float = 1e-12,
    drift_offset: ArrayLike | None = None,
) -> tuple[Array, Array]:
    """q̈ (..., nq) and λ (..., k) of M q̈ + C q̇ + N + Aᵀ λ = τ, A q̈ + Ȧ q̇ = 0 (SPEC §6):

        λ = (A M⁻¹ Aᵀ)⁻¹ (A M⁻¹ (τ − C q̇ − N) + Ȧ q̇),   q̈ = M⁻¹ (τ − C q̇ − N − Aᵀ λ),

    by one factorization of M per sample (a batch: the chunked CRBA's row Cholesky) for the
    unconstrained q̈ and M⁻¹ Aᵀ together, and a Cholesky factorization of A M⁻¹ Aᵀ, no
    inverses, batched. λ lives in the
    constraint's rows (see each kind for axes); Pinocchio's multipliers are −λ. Raises
    :class:`SingularConstraintError` if A M⁻¹ Aᵀ is singular (redundant rows) unless
    ``damping=ε`` is given, which solves with (A M⁻¹ Aᵀ + ε I) instead (then A q̈ + Ȧ q̇ =
    −ε λ, not 0). ``drift_offset`` (..., k) is added to Ȧ q̇ (Baumgarte stabilization).
    """
    q, qd, tau = batch_states(model, q=q, qd=qd, tau=tau)
    A, drift = constraint.A_and_drift(q, qd)
    if drift_offset is not None:
        drift = drift + np.asarray(drift_offset, dtype=float)
    bias = nonlinear_effects(model, q, qd, gravity)  # C q̇ + N
    # M⁻¹ [τ − C q̇ − N | Aᵀ] (..., nq, 1 + k): the unconstrained q̈ and M⁻¹ Aᵀ from one
    # factorization of M per sample
    X = _solve_mass(model, q, np.concatenate([(tau - bias)[..., None], np.swapaxes(A, -1, -2)], -1))
    a0, W = X[..., 0], X[..., 1:]
    LG = _factor_checked(A @ W, damping, rcond)  # of A M⁻¹ Aᵀ (+ ε I)
    # λ = (A M⁻¹ Aᵀ)⁻¹ (A M⁻¹ (τ − C q̇ − N) + Ȧ q̇)
    lam = cholesky_solve(LG, (A @ a0[..., None])[..., 0] + drift)
    # q̈ = M⁻¹ (τ − C q̇ − N) − M⁻¹ Aᵀ λ
    qdd = a0 - (W @ lam[..., None])[..., 0]
    return qdd, lam


def projections(
    model: Model, q: ArrayLike, constraint: Constraint, *, rcond: float = 1e-12
) -> tuple[Array, Array]:
    """(P_ω, P_T), each (..., nq, nq), at q (SPEC §6):

        P_ω = I − Aᵀ (A M⁻¹ Aᵀ)⁻¹ A M⁻¹   (on forces: annihilates constraint forces Aᵀλ),
        P_T = I − M⁻¹ Aᵀ (A M⁻¹ Aᵀ)⁻¹ A   (on velocities: onto the admissible ones, A P_T = 0).

    Both are computed from their formulas (factorizations of M and A M⁻¹ Aᵀ); they satisfy
    P_ω M = M P_T, P_ω Aᵀ = 0, A P_T = 0 and P_T = P_ωᵀ (M and A M⁻¹ Aᵀ are symmetric)."""
    (q,) = batch_states(model, q=q)
    A = constraint.A(q)
    M = mass_matrix(model, q)
    L = np.linalg.cholesky(M)
    Y, LG = _factor_operational(L, A, None, rcond)
    W = _back_solve(L, Y)  # M⁻¹ Aᵀ = L⁻ᵀ L⁻¹ Aᵀ (..., nq, k)
    GA = _back_solve(LG, _triangular_solve(LG, A))  # (A M⁻¹ Aᵀ)⁻¹ A (..., k, nq)
    GWt = _back_solve(LG, _triangular_solve(LG, np.swapaxes(W, -1, -2)))  # (AM⁻¹Aᵀ)⁻¹AM⁻¹
    eye = np.eye(model.nq)
    P_omega = eye - np.swapaxes(A, -1, -2) @ GWt
    P_T = eye - W @ GA
    return P_omega, P_T


# --- Simulation -------------------------------------------------------------------------


@dataclass(frozen=True)
class ConstrainedTrajectory:
    """Samples of a constrained simulation: t (N,), q, qd, qdd (N, nq), lam (N, k)."""

    t: Array
    q: Array
    qd: Array
    qdd: Array
    lam: Array


def simulate_constrained(
    model: Model,
    q0: ArrayLike,
    qd0: ArrayLike,
    constraint: Constraint,
    duration: float,
    dt: float,
    tau: Callable[[float, Array, Array], ArrayLike] | ArrayLike | None = None,
    *,
    gravity: ArrayLike = GRAVITY,
    alpha: float = 10.0,
    beta: float = 10.0,
    damping: float | None = None,
) -> ConstrainedTrajectory:
    """Integrate the constrained dynamics by classical RK4 with step ``dt``, with Baumgarte
    stabilization: the acceleration constraint solved is

        A q̈ + Ȧ q̇ + 2 α (A q̇) + β² e(q) = 0,

    e(q) the constraint's ``error`` (the β term is dropped if it has none), so the constraint
    errors obey ë + 2α ė + β² e = 0 and stay bounded. ``tau`` is a constant (nq,), a function
    ``tau(t, q, qd)``, or None (zero). Returns the states at t = 0, dt, ..., duration.
    """
    q = np.array(q0, dtype=float)
    qd = np.array(qd0, dtype=float)
    n_steps = round(duration / dt)

    def tau_at(t: float, q_: Array, qd_: Array) -> Array:
        if tau is None:
            return np.zeros(model.nq)
        if callable(tau):
            return np.asarray(tau(t, q_, qd_), dtype=float)
        return np.asarray(tau, dtype=float)

    def accel(t: float, q_: Array, qd_: Array) -> tuple[Array, Array]:
        A = constraint.A(q_)
        offset = 2.0 * alpha * (A @ qd_)  # 2α A q̇
        e = constraint.error(q_)
        if e is not None:
            offset = offset + beta**2 * e  # + β² e(q)
        return constrained_forward_dynamics(
            model,
            q_,
            qd_,
            tau_at(t, q_, qd_),
            constraint,
            gravity,
            damping,
            drift_offset=offset,
        )

    ts, qs, qds, qdds, lams = [], [], [], [], []
    for step in range(n_steps + 1):
        t = step * dt
        a1, lam = accel(t, q, qd)
        ts.append(t)
        qs.append(q.copy())
        qds.append(qd.copy())
        qdds.append(a1)
        lams.append(lam)
        if step == n_steps:
            break
        # RK4 on (q, q̇)' = (q̇, q̈)
        h = 0.5 * dt
        k1q, k1v = qd, a1
        k2q, k2v = qd + h * k1v, accel(t + h, q + h * k1q, qd + h * k1v)[0]
        k3q, k3v = qd + h * k2v, accel(t + h, q + h * k2q, qd + h * k2v)[0]
        k4q, k4v = qd + dt * k3v, accel(t + dt, q + dt * k3q, qd + dt * k3v)[0]
        q = q + dt / 6 * (k1q + 2 * k2q + 2 * k3q + k4q)
        qd = qd + dt / 6 * (k1v + 2 * k2v + 2 * k3v + k4v)
    return ConstrainedTrajectory(
        np.array(ts), np.array(qs), np.array(qds), np.array(qdds), np.array(lams)
    )

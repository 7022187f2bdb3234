"""Inverse dynamics of closed kinematic chains: a URDF tree closed by loop closures (SPEC §6).

A closed-chain mechanism is described by

- a **tree** (a URDF :class:`~urdfdyn.Model`, coordinates q (nq,) in ``model.joint_names``
  order): the mechanism with each loop cut open at one joint or link;
- **loop closures** (:class:`ClosureRows`): pairs of link frames (a, b) of the tree that the
  cut joints hold together, giving m rows h(q) = 0, A(q) = ∂h/∂q;
- the **actuated** coordinates (n_a of them, the joints with a motor; every other joint's
  torque is zero);
- the **independent** coordinates (k of them, the prescribed motion; k is the mechanism's
  number of degrees of freedom), the other d = nq − k being **dependent** (solved).

Given the independent motion (q_i, q̇_i, q̈_i) (N, k), the dependent motion follows from the
closures (:func:`solve_motion`):

- positions: Newton's method on h(q_i, q_d) = 0 over q_d, from the previous sample's solution
  (first-order predicted along the mechanism) or a user's guess;
- velocities: A_d q̇_d = −A_i q̇_i;
- accelerations: A_d q̈_d = −A_i q̈_i − Ȧ q̇,

A_i, A_d being the columns of A at the independent and dependent coordinates. Then the
actuator forces u (N, n_a) solve (:func:`actuator_forces`)

    M q̈ + C q̇ + N + Aᵀ λ = S_aᵀ u,

S_a (n_a, nq) selecting the actuated coordinates, λ (N, m) the closure multipliers with the
sign of :mod:`urdfdyn.constraints` (the force the mechanism exerts through the cut, in the
closure's rows: world axes for a point closure, frame a's axes for a 6-D one). Projected on
the admissible motions q̇ = Z q̇_i, Z = [I; −A_d⁺ A_i] (the notes' J of the embedding
θ = ψ(θ̃)), the multipliers drop out:

    Zᵀ S_aᵀ u = Zᵀ (M q̈ + C q̇ + N),

k equations for n_a unknowns. Exactly actuated (n_a = k, Zᵀ S_aᵀ invertible): one solution.
Redundantly actuated (n_a > k): the minimum-norm u plus, optionally, a user's internal-force
term projected on the null space of Zᵀ S_aᵀ (actuator forces that only load the structure,
moving nothing). Under-actuated (rank Zᵀ S_aᵀ < k): an error. All solves are SVDs of the
small per-sample systems, batched over the samples.

**Redundant closure rows.** A 3-D point closure of a *planar* mechanism has an out-of-plane
row that vanishes identically; keep only the in-plane rows with ``axes`` (world axes, e.g.
``("x", "z")``) so that the rows are independent — needed to feed the result to
:func:`urdfdyn.constraints.constrained_forward_dynamics`, whose A M⁻¹ Aᵀ must be regular. The
solves here use SVDs and accept redundant (consistent) rows too: λ is then the minimum-norm
multiplier.

The constraint file (JSON) that describes a mechanism for a URDF is read by
:func:`load_closed_chain`; see :data:`FILE_FORMAT`.
"""

from __future__ import annotations

import difflib
import json
import math
import os
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .constraints import Constraint, LoopClosure, Stack, _pose_error
from .dynamics import GRAVITY, inverse_dynamics
from .errors import ClosedChainError, ConstraintFileError
from .kinematics import ancestry, joint_poses, spatial_joint_twists
from .model import Model
from .spatial import adjoint, hat, inverse, rpy_to_matrix

Array = NDArray[np.float64]

__all__ = [
    "FILE_FORMAT",
    "ActuatorForces",
    "ClosedChain",
    "ClosedChainError",
    "ClosedChainSolution",
    "ClosureRows",
    "ConstraintFileError",
    "actuator_forces",
    "closed_chain_inverse_dynamics",
    "closure_residual",
    "internal_force_basis",
    "load_closed_chain",
    "parse_closed_chain",
    "solve_accelerations",
    "solve_motion",
    "solve_positions",
    "solve_velocities",
]


_AXES = {"x": 0, "y": 1, "z": 2}


class ClosureRows(Constraint):
    """A :class:`~urdfdyn.constraints.LoopClosure`, optionally restricted to some of its rows.

    ``rows``: for ``dims=3`` a subset of the world axes (0, 1, 2 = x, y, z) of x_b − x_a; all
    rows when None. (``dims=6`` closures keep their 6 rows: a subset of the rows of a relative
    twist is not the derivative of a position-level function.) A, the drift and the error are
    the closure's, rows selected; λ lives in the same rows.

    Beside the :class:`~urdfdyn.constraints.Constraint` interface it has
    :meth:`residual_and_jacobian`, used by the position solve.
    """

    def __init__(self, closure: LoopClosure, rows: Sequence[int] | None = None):
        if rows is not None and closure.dim != 3:
            raise ValueError("ClosureRows: rows can only be selected on a dims=3 closure")
        if closure.dim == 6 and closure.target is None:
            raise ValueError("ClosureRows: a dims=6 closure needs its target pose g_ab")
        self.closure = closure
        self.rows = tuple(range(closure.dim)) if rows is None else tuple(int(r) for r in rows)
        if not self.rows or len(set(self.rows)) != len(self.rows):
            raise ValueError(f"ClosureRows: rows must be distinct, got {rows!r}")
        if any(not 0 <= r < closure.dim for r in self.rows):
            raise ValueError(f"ClosureRows: rows must be in 0..{closure.dim - 1}, got {rows!r}")
        self.dim = len(self.rows)

    def A_and_drift(self, q: ArrayLike, qd: ArrayLike) -> tuple[Array, Array]:
        A, drift = self.closure.A_and_drift(q, qd)
        rows = list(self.rows)
        return A[..., rows, :], drift[..., rows]

    def error(self, q: ArrayLike) -> Array | None:
        e = self.closure.error(q)
        return None if e is None else e[..., list(self.rows)]

    def residual_and_jacobian(self, q: Array) -> tuple[Array, Array]:
        """(h (..., dim), ∂h/∂q (..., dim, nq)) for Newton's method.

        dims=3: h = x_b − x_a (selected world axes), ∂h/∂q = A exactly. dims=6: h is the
        closure's pose error in frame b's axes (zero iff g_ab = target) and the Jacobian
        Ad_{g_b}⁻¹ (J^s_b − J^s_a), exact at h = 0 (an O(h) error away from it keeps Newton's
        quadratic convergence)."""
        c = self.closure
        g, Js = _poses_and_jacobians(c.model, np.asarray(q, dtype=float), [c.frame_a, c.frame_b])
        return self._residual(g, Js)

    def _residual(self, g: Array, Js: Array) -> tuple[Array, Array]:
        """residual_and_jacobian from the poses g_{0a}, g_{0b} (..., 2, 4, 4) and the spatial
        Jacobians J^s_a, J^s_b (..., 2, 6, nq) of the two frames."""
        c = self.closure
        if c.dim == 3:
            # x = g p and ẋ = v_s + ω_s × x = (J^s_v − x̂ J^s_ω) q̇ for each frame's point
            p = np.stack([c.point_a, c.point_b])[..., None]  # (2, 3, 1)
            x = g[..., :3, 3] + (g[..., :3, :3] @ p)[..., 0]  # (..., 2, 3)
            J = Js[..., :3, :] - hat(x) @ Js[..., 3:, :]
            rows = list(self.rows)
            h = x[..., 1, :] - x[..., 0, :]
            return h[..., rows], (J[..., 1, :, :] - J[..., 0, :, :])[..., rows, :]
        assert c.target is not None
        # The pose error of g_ab = g_{0a}⁻¹ g_{0b} against the target, in b's axes
        e = _pose_error(inverse(g[..., 0, :, :]) @ g[..., 1, :, :], c.target)
        # The twist of b relative to a, in b's body axes: Ad_{g_0b}⁻¹ (J^s_b − J^s_a)
        J = adjoint(inverse(g[..., 1, :, :])) @ (Js[..., 1, :, :] - Js[..., 0, :, :])
        return e, J


def _poses_and_jacobians(model: Model, q: Array, frames: Sequence[str]) -> tuple[Array, Array]:
    """Poses g_{0f} (..., F, 4, 4) and spatial Jacobians J^s (..., F, 6, nq) of the link
    frames, from one pass over the joints (as kinematics.frame_poses and .jacobians)."""
    links = [model.link(f) for f in frames]
    body = np.array([link.body for link in links], dtype=np.int64)
    h = np.array([link.pose for link in links]).reshape(len(links), 4, 4)
    g0 = joint_poses(model, q)
    # Frames on the fixed base (body −1) sit at their constant pose and move with no joint.
    g0_base = np.concatenate([g0, np.broadcast_to(np.eye(4), (*g0.shape[:-3], 1, 4, 4))], -3)
    g = g0_base[..., body, :, :] @ h
    S = spatial_joint_twists(model, g0)  # (..., n, 6): Sᵢ = Ad_{g_0i} ξᵢ
    carries = np.concatenate([ancestry(model), np.zeros((model.n_joints, 1), bool)], axis=1)
    mask = carries[:, body].T  # (F, n): joint i carries frame f
    J = (np.swapaxes(S, -1, -2)[..., None, :, :] * mask[:, None, :]) @ model.coordinate_matrix
    return g, J


@dataclass(frozen=True)
class ClosedChain:
    """A closed-chain mechanism: a tree ``model``, its ``closures``, the ``actuated`` and the
    ``independent`` coordinates (names from ``model.joint_names``).

    ``q_guess`` (nq,): the configuration the position solve starts from at the first sample
    (it selects the assembly mode); zeros by default. ``source``: where the description came
    from (a file name, used in messages).

    The closure rows, in order, are those of ``closures``; :attr:`constraint` stacks them for
    :func:`urdfdyn.constraints.constrained_forward_dynamics`.
    """

    model: Model
    closures: tuple[ClosureRows, ...]
    actuated: tuple[str, ...]
    independent: tuple[str, ...]
    q_guess: Array = field(default=None)  # type: ignore[assignment]
    source: str = "<closed chain>"

    def __post_init__(self) -> None:
        names = tuple(self.model.joint_names)
        closures = tuple(
            c if isinstance(c, ClosureRows) else ClosureRows(c) for c in self.closures
        )
        object.__setattr__(self, "closures", closures)
        object.__setattr__(self, "actuated", tuple(self.actuated))
        object.__setattr__(self, "independent", tuple(self.independent))
        for what, group in (("actuated", self.actuated), ("independent", self.independent)):
            for j in group:
                if j not in names:
                    raise ClosedChainError(f"{self.source}: {what}: no coordinate named {j!r}")
            if len(set(group)) != len(group):
                raise ClosedChainError(f"{self.source}: {what}: a joint is listed twice")
        if not closures:
            raise ClosedChainError(f"{self.source}: no loop closures")
        q_guess = np.zeros(len(names)) if self.q_guess is None else self.q_guess
        object.__setattr__(self, "q_guess", np.asarray(q_guess, dtype=float).reshape(len(names)))
        k, d, m = len(self.independent), len(names) - len(self.independent), self.n_rows
        if m < d:
            raise ClosedChainError(
                f"{self.source}: {m} closure row{'s' if m != 1 else ''} cannot determine "
                f"{d} dependent coordinates (declare more independent coordinates)"
            )
        if len(self.actuated) < k:
            raise ClosedChainError(
                f"{self.source}: under-actuated: {len(self.actuated)} actuated joint"
                f"{'s' if len(self.actuated) != 1 else ''} for {k} degrees of freedom "
                f"({k} independent coordinates)"
            )

    @property
    def n_rows(self) -> int:
        """m, the number of closure rows (and multipliers)."""
        return sum(c.dim for c in self.closures)

    @property
    def dof(self) -> int:
        """k, the number of independent coordinates (the mechanism's degrees of freedom)."""
        return len(self.independent)

    @property
    def independent_index(self) -> NDArray[np.int64]:
        """Positions in q of the independent coordinates (k,), in ``independent`` order."""
        names = list(self.model.joint_names)
        return np.array([names.index(j) for j in self.independent], dtype=np.int64)

    @property
    def dependent_index(self) -> NDArray[np.int64]:
        """Positions in q of the dependent coordinates (d,), in model order."""
        ind = set(self.independent)
        return np.array(
            [i for i, j in enumerate(self.model.joint_names) if j not in ind], dtype=np.int64
        )

    @property
    def dependent(self) -> tuple[str, ...]:
        """Names of the dependent coordinates, in model order."""
        return tuple(self.model.joint_names[i] for i in self.dependent_index)

    @property
    def actuated_index(self) -> NDArray[np.int64]:
        """Positions in q of the actuated coordinates (n_a,), in ``actuated`` order."""
        names = list(self.model.joint_names)
        return np.array([names.index(j) for j in self.actuated], dtype=np.int64)

    @property
    def constraint(self) -> Stack:
        """The closures as one :class:`~urdfdyn.constraints.Constraint` (rows in order)."""
        return Stack(self.closures)


# --- Small batched linear algebra -----------------------------------------------------------


def _pinv_solve(
    A: Array, B: Array, rcond: float, scale: Array | None = None
) -> tuple[Array, Array, Array]:
    """Minimum-norm least-squares X (..., n, r) of A X = B, A (..., m, n), B (..., m, r), by
    an SVD; singular values below rcond · scale are treated as zero, ``scale`` (...,) being
    σ_max of A unless given (a larger matrix A is part of). Also returns the rank (...,) and
    σ_min/scale (...,) of A (over its min(m, n) singular values)."""
    U, s, Vt = np.linalg.svd(A, full_matrices=False)
    ref = s[..., 0] if scale is None else np.asarray(scale, dtype=float)
    ref = np.where(ref > 0, ref, 1.0)
    keep = s > rcond * ref[..., None]
    s_inv = np.where(keep, 1.0 / np.where(keep, s, 1.0), 0.0)
    # X = V Σ⁺ Uᵀ B
    X = np.swapaxes(Vt, -1, -2) @ (s_inv[..., None] * (np.swapaxes(U, -1, -2) @ B))
    return X, np.sum(keep, axis=-1), s[..., -1] / ref


def _scale(A: Array) -> Array:
    """The size of each matrix of A (..., m, n): its largest entry (...,)."""
    return np.max(np.abs(A), axis=(-1, -2))


def _samples(chain: ClosedChain, x: ArrayLike, what: str, width: int) -> tuple[Array, bool]:
    """x as (N, width) and whether it was a single sample (width,)."""
    a = np.asarray(x, dtype=float)
    single = a.ndim == 1
    a = np.atleast_2d(a)
    if a.ndim != 2 or a.shape[-1] != width:
        raise ClosedChainError(
            f"{what}: expected shape (N, {width}) or ({width},), got {np.shape(x)}"
        )
    if not np.all(np.isfinite(a)):
        i = int(np.argwhere(~np.isfinite(a))[0, 0])
        raise ClosedChainError(f"sample {i}: {what} is not finite", sample=i)
    return a, single


def _same_samples(q: Array, x: Array, what: str) -> None:
    if q.ndim != 2 or q.shape[0] != x.shape[0]:
        raise ClosedChainError(
            f"{what}: {x.shape[0]} samples for configurations of shape {q.shape}"
        )


def closure_residual(chain: ClosedChain, q: ArrayLike) -> tuple[Array, Array]:
    """(h (..., m), ∂h/∂q (..., m, nq)): every closure's residual and Jacobian, stacked."""
    q = np.asarray(q, dtype=float)
    # One kinematic pass for the frames of every closure
    frames = [f for c in chain.closures for f in (c.closure.frame_a, c.closure.frame_b)]
    g, Js = _poses_and_jacobians(chain.model, q, frames)
    parts = [
        c._residual(g[..., 2 * i : 2 * i + 2, :, :], Js[..., 2 * i : 2 * i + 2, :, :])
        for i, c in enumerate(chain.closures)
    ]
    return np.concatenate([h for h, _ in parts], -1), np.concatenate([J for _, J in parts], -2)


def _singular(chain: ClosedChain, sample: int, ratio: float, what: str) -> ClosedChainError:
    dep = ", ".join(repr(j) for j in chain.dependent)
    return ClosedChainError(
        f"sample {sample}: {what}: the Jacobian of the closures with respect to the dependent "
        f"coordinates ({dep}) is singular (smallest singular value {ratio:.1e} × its largest "
        f"entry): a "
        f"singular configuration of the mechanism, or independent coordinates that do not "
        f"determine it",
        sample=sample,
    )


# --- Position, velocity, acceleration -------------------------------------------------------


def _newton(
    chain: ClosedChain, q: Array, first: int, tol: float, max_iter: int, rcond: float
) -> tuple[Array, Array]:
    """Newton on h(q) = 0 over the dependent coordinates of the samples q (n, nq), in place
    of a copy; returns (q, ∂h/∂q at the solution). ``first``: index of q[0] (messages)."""
    q = q.copy()
    dep = chain.dependent_index
    h, J = closure_residual(chain, q)
    for _ in range(max_iter):
        err = np.max(np.abs(h), axis=-1)
        if np.all(err <= tol):
            return q, J
        # A_d Δq_d = −h (least squares, minimum norm)
        step, rank, ratio = _pinv_solve(J[..., :, dep], -h[..., None], rcond, _scale(J))
        bad = rank < dep.size
        if np.any(bad):
            i = int(np.argmax(bad))
            raise _singular(chain, first + i, float(ratio[i]), "position solve")
        q[:, dep] += step[..., 0]
        h, J = closure_residual(chain, q)
    err = np.max(np.abs(h), axis=-1)
    if np.all(err <= tol):
        return q, J
    i = int(np.argmax(err > tol))
    raise ClosedChainError(
        f"sample {first + i}: the position solve (Newton's method on the loop closures) did "
        f"not converge in {max_iter} iterations (largest residual {err[i]:.3g}): the "
        f"independent coordinates may be outside the workspace, or the initial guess too far",
        sample=first + i,
    )


def _tangent(J: Array, ind: NDArray[np.int64], dep: NDArray[np.int64], rcond: float) -> Array:
    """−A_d⁺ A_i (..., d, k): dependent displacement per independent one, to first order."""
    return _pinv_solve(J[..., :, dep], -J[..., :, ind], rcond, _scale(J))[0]


def _continuation(
    chain: ClosedChain,
    qi: Array,
    start: Array,
    tol: float,
    max_iter: int,
    rcond: float,
    max_batch: int,
) -> Array:
    """Solve the samples in order, each from the previous solution moved along the tangent.

    Sample 0 starts from ``start``. The others are solved in batches: every sample of a batch
    starts from the last accepted solution q_p, predicted to first order, q_d ≈ q_p,d −
    A_d⁺ A_i (q_i − q_p,i). A batch is accepted up to the first sample whose solution is not
    what the sequential method would have found from its predecessor — its correction from
    the predecessor's tangent prediction exceeding a quarter of the predicted step (the
    prediction then is outside its linear range, where another assembly branch could be
    reached) — and the batch length doubles after a full success and shrinks otherwise. A
    batch of one sample is the plain sequential method.
    """
    ind, dep = chain.independent_index, chain.dependent_index
    n = qi.shape[0]
    q = np.empty((n, start.size))
    sol, J = _newton(chain, start[None], 0, tol, max_iter, rcond)
    q[0], J_last = sol[0], J[0]
    s, batch = 1, min(4, max_batch)
    while s < n:
        e = min(n, s + batch)
        prev = q[s - 1]
        # Every sample of the batch predicted from the last accepted solution
        guess = np.tile(prev, (e - s, 1))
        guess[:, ind] = qi[s:e]
        guess[:, dep] += (qi[s:e] - prev[ind]) @ _tangent(J_last, ind, dep, rcond).T
        try:
            sol, J = _newton(chain, guess, s, tol, max_iter if e - s == 1 else 8, rcond)
        except ClosedChainError as err:
            if e - s == 1:
                raise
            # Retry up to the sample that failed (it gets a batch of its own in time)
            failed = s if err.sample is None else err.sample
            batch = failed - s if failed > s else max(1, batch // 4)
            continue
        if e - s == 1:
            accepted = 1
        else:
            # Each solution against the tangent prediction from its predecessor's solution
            q_pred = np.concatenate([prev[None], sol[:-1]])
            J_pred = np.concatenate([J_last[None], J[:-1]])
            dqi = qi[s:e] - q_pred[:, ind]
            step = (_tangent(J_pred, ind, dep, rcond) @ dqi[..., None])[..., 0]
            miss = sol[:, dep] - q_pred[:, dep] - step
            ok = np.max(np.abs(miss), -1) <= 0.25 * np.max(np.abs(step), -1) + 1e-10
            accepted = e - s if np.all(ok) else int(np.argmin(ok))
        if accepted == 0:
            batch = max(1, batch // 4)
            continue
        full = accepted == e - s
        q[s : s + accepted] = sol[:accepted]
        J_last = J[accepted - 1]
        s += accepted
        batch = min(2 * batch, max_batch) if full else max(1, batch // 4)
    return q


def solve_positions(
    chain: ClosedChain,
    q_independent: ArrayLike,
    q_guess: ArrayLike | None = None,
    *,
    tol: float = 1e-13,
    max_iter: int = 50,
    rcond: float = 1e-10,
    max_batch: int = 256,
) -> Array:
    """The full configuration q (N, nq) (or (nq,)) with h(q) = 0 and the independent
    coordinates q_independent (N, k) (or (k,), in ``chain.independent`` order).

    Newton's method on the dependent coordinates, A_d Δq_d = −h (SVD, minimum norm), until
    max |h| ≤ ``tol`` (metres for point closures). Initial guesses:

    - ``q_guess`` (N, nq): one per sample (solved all at once, batched);
    - ``q_guess`` (nq,) or None (then ``chain.q_guess``): the guess of the first sample; each
      later sample starts from the previous solution, moved to first order along the
      mechanism (Δq_d = −A_d⁺ A_i Δq_i), which keeps the assembly mode along a trajectory.
      For speed the samples are solved in batches of up to ``max_batch`` that give the same
      solutions (see :func:`_continuation`); ``max_batch=1`` is the plain sample-by-sample
      method.

    The independent entries of a guess are ignored. Raises :class:`ClosedChainError` naming
    the sample if Newton does not converge in ``max_iter`` iterations or the dependent part of
    the Jacobian is singular (σ_min < ``rcond`` σ_max).
    """
    model = chain.model
    qi, single = _samples(chain, q_independent, "q_independent", chain.dof)
    n = qi.shape[0]
    ind = chain.independent_index
    guess = chain.q_guess if q_guess is None else np.asarray(q_guess, dtype=float)
    if guess.shape == (n, model.nq) and guess.ndim == 2:
        q0 = guess.copy()
        q0[:, ind] = qi
        q, _ = _newton(chain, q0, 0, tol, max_iter, rcond)
        return q[0] if single else q
    if guess.shape != (model.nq,):
        raise ClosedChainError(
            f"q_guess: expected shape ({model.nq},) or ({n}, {model.nq}), got {guess.shape}"
        )
    start = guess.copy()
    start[ind] = qi[0]
    q = _continuation(chain, qi, start, tol, max_iter, rcond, max(1, int(max_batch)))
    return q[0] if single else q


def _dependent_solve(
    chain: ClosedChain, A: Array, rhs: Array, what: str, rcond: float
) -> Array:
    """x_d (N, d) with A_d x_d = rhs (N, m), least squares; checks rank and consistency."""
    dep = chain.dependent_index
    x, rank, ratio = _pinv_solve(A[..., :, dep], rhs[..., None], rcond, _scale(A))
    bad = rank < dep.size
    if np.any(bad):
        i = int(np.argmax(bad))
        raise _singular(chain, i, float(ratio[i]), what)
    x = x[..., 0]
    # The rows must be consistent: the independent coordinates are free only if A_i's columns
    # lie in the range of A_d.
    resid = np.max(np.abs((A[..., :, dep] @ x[..., None])[..., 0] - rhs), axis=-1)
    scale = np.max(np.abs(rhs), axis=-1) + np.max(np.abs(A), axis=(-1, -2)) * np.max(
        np.abs(x), axis=-1, initial=0.0
    )
    bad = resid > 1e-8 * np.where(scale > 0, scale, 1.0)
    if np.any(bad):
        i = int(np.argmax(bad))
        names = ", ".join(repr(j) for j in chain.independent)
        raise ClosedChainError(
            f"sample {i}: {what}: the closures constrain the independent coordinates ({names})"
            f" themselves (residual {resid[i]:.3g}): they are not independent",
            sample=i,
        )
    return x


def solve_velocities(
    chain: ClosedChain, q: ArrayLike, qd_independent: ArrayLike, *, rcond: float = 1e-10
) -> Array:
    """q̇ (N, nq) with A(q) q̇ = 0 and the given independent velocities (N, k):
    A_d q̇_d = −A_i q̇_i at the solved configurations q (N, nq)."""
    q = np.atleast_2d(np.asarray(q, dtype=float))
    qdi, single = _samples(chain, qd_independent, "qd_independent", chain.dof)
    _same_samples(q, qdi, "qd_independent")
    ind = chain.independent_index
    _, A = closure_residual(chain, q)
    qd = np.zeros(np.broadcast_shapes(q.shape, (qdi.shape[0], q.shape[-1])))
    qd[:, ind] = qdi
    rhs = -(A[..., :, ind] @ qdi[..., None])[..., 0]
    qd[:, chain.dependent_index] = _dependent_solve(chain, A, rhs, "velocity solve", rcond)
    return qd[0] if single else qd


def solve_accelerations(
    chain: ClosedChain,
    q: ArrayLike,
    qd: ArrayLike,
    qdd_independent: ArrayLike,
    *,
    rcond: float = 1e-10,
) -> Array:
    """q̈ (N, nq) with A q̈ + Ȧ q̇ = 0 and the given independent accelerations (N, k):
    A_d q̈_d = −A_i q̈_i − Ȧ q̇ at the solved states (q, q̇) (N, nq)."""
    q = np.atleast_2d(np.asarray(q, dtype=float))
    qd = np.atleast_2d(np.asarray(qd, dtype=float))
    qddi, single = _samples(chain, qdd_independent, "qdd_independent", chain.dof)
    _same_samples(q, qddi, "qdd_independent")
    _same_samples(qd, qddi, "qdd_independent")
    ind = chain.independent_index
    A, drift = chain.constraint.A_and_drift(q, qd)
    qdd = np.zeros(np.broadcast_shapes(q.shape, (qddi.shape[0], q.shape[-1])))
    qdd[:, ind] = qddi
    rhs = -(A[..., :, ind] @ qddi[..., None])[..., 0] - drift
    qdd[:, chain.dependent_index] = _dependent_solve(chain, A, rhs, "acceleration solve", rcond)
    return qdd[0] if single else qdd


def solve_motion(
    chain: ClosedChain,
    q_independent: ArrayLike,
    qd_independent: ArrayLike,
    qdd_independent: ArrayLike,
    q_guess: ArrayLike | None = None,
    *,
    tol: float = 1e-13,
    max_iter: int = 50,
) -> tuple[Array, Array, Array]:
    """(q, q̇, q̈), each (N, nq) (or (nq,)), of the mechanism from the independent motion
    (N, k) (or (k,)): :func:`solve_positions`, :func:`solve_velocities`,
    :func:`solve_accelerations` in turn."""
    single = np.ndim(q_independent) == 1
    q = np.atleast_2d(
        solve_positions(chain, q_independent, q_guess, tol=tol, max_iter=max_iter)
    )
    qd = solve_velocities(chain, q, np.atleast_2d(np.asarray(qd_independent, dtype=float)))
    qdd = solve_accelerations(
        chain, q, qd, np.atleast_2d(np.asarray(qdd_independent, dtype=float))
    )
    if single:
        return q[0], qd[0], qdd[0]
    return q, qd, qdd


# --- Actuator forces ------------------------------------------------------------------------


@dataclass(frozen=True)
class ActuatorForces:
    """The solution of M q̈ + C q̇ + N + Aᵀ λ = S_aᵀ u at N samples.

    u (N, n_a): actuator forces in ``chain.actuated`` order (N·m or N); tau (N, nq): the
    joint forces S_aᵀ u in model order, zero at the unactuated joints; lam (N, m): the closure
    multipliers (rows of ``chain.constraint``: world axes for point closures, frame a's axes
    for 6-D ones; the sign of :mod:`urdfdyn.constraints`, Pinocchio's is opposite);
    internal_basis (N, n_a, n_a − k): an orthonormal basis of the actuator forces that move
    nothing (empty when exactly actuated)."""

    u: Array
    tau: Array
    lam: Array
    internal_basis: Array


def _reduced_actuation(
    chain: ClosedChain, A: Array, rcond: float
) -> tuple[Array, Array, Array]:
    """Z (N, nq, k), W = Zᵀ S_aᵀ (N, k, n_a) and Vᵀ (N, n_a, n_a) of the SVD of W; raises
    if rank W < k."""
    ind, dep = chain.independent_index, chain.dependent_index
    n, nq, k = A.shape[0], A.shape[-1], chain.dof
    # Z = ∂q/∂q_i: the identity on the independent rows, −A_d⁺ A_i on the dependent ones
    Z = np.zeros((n, nq, k))
    Z[:, ind, :] = np.eye(k)
    Z[:, dep, :] = _pinv_solve(A[..., :, dep], -A[..., :, ind], rcond, _scale(A))[0]
    W = np.swapaxes(Z[:, chain.actuated_index, :], -1, -2)
    _, s, Vt = np.linalg.svd(W, full_matrices=True)
    # Singular values of W against the size of Z (at least 1: Z holds an identity)
    rank = np.sum(s > rcond * _scale(Z)[:, None], axis=-1)
    bad = rank < k
    if np.any(bad):
        i = int(np.argmax(bad))
        act = ", ".join(repr(j) for j in chain.actuated)
        raise ClosedChainError(
            f"sample {i}: under-actuated here: the actuated joints ({act}) span only {rank[i]} "
            f"of the {k} degrees of freedom (an actuation singularity)",
            sample=i,
        )
    return Z, W, Vt


def internal_force_basis(chain: ClosedChain, q: ArrayLike, *, rcond: float = 1e-10) -> Array:
    """An orthonormal basis (N, n_a, n_a − k) of the internal actuator forces at the
    configurations q (N, nq): the u with Zᵀ S_aᵀ u = 0, which the closures absorb (they change
    λ, not the motion)."""
    q = np.atleast_2d(np.asarray(q, dtype=float))
    _, A = closure_residual(chain, q)
    _, _, Vt = _reduced_actuation(chain, A, rcond)
    return np.swapaxes(Vt[:, chain.dof :, :], -1, -2)


def actuator_forces(
    chain: ClosedChain,
    q: ArrayLike,
    qd: ArrayLike,
    qdd: ArrayLike,
    internal: ArrayLike | None = None,
    *,
    gravity: ArrayLike = GRAVITY,
    rcond: float = 1e-10,
) -> ActuatorForces:
    """Actuator forces u and multipliers λ of M q̈ + C q̇ + N + Aᵀ λ = S_aᵀ u along a motion
    (q, q̇, q̈) (N, nq) of the mechanism (from :func:`solve_motion`).

    With b = M q̈ + C q̇ + N (the tree's inverse dynamics) and the admissible directions Z:

    - u = W⁺ Zᵀ b + P (internal), W = Zᵀ S_aᵀ (k, n_a), P = I − W⁺ W the projector on the
      internal forces; ``internal`` (n_a,) or (N, n_a) is any actuator-force vector, of which
      only the internal part counts (the minimum-norm solution without it);
    - λ = minimum-norm solution of Aᵀ λ = S_aᵀ u − b.

    Raises :class:`ClosedChainError` naming the sample when rank W < k (under-actuated).
    ``gravity`` (3,) in the root frame."""
    q = np.atleast_2d(np.asarray(q, dtype=float))
    qd = np.atleast_2d(np.asarray(qd, dtype=float))
    qdd = np.atleast_2d(np.asarray(qdd, dtype=float))
    act = chain.actuated_index
    n_a, k = act.size, chain.dof
    # b = M q̈ + C q̇ + N: the tree's joint forces for this motion (Newton–Euler)
    b = inverse_dynamics(chain.model, q, qd, qdd, gravity=gravity)
    _, A = closure_residual(chain, q)
    Z, W, Vt = _reduced_actuation(chain, A, rcond)
    # Minimum-norm u of W u = Zᵀ b: u = V Σ⁻¹ Uᵀ Zᵀ b over the k nonzero singular values
    rhs = (np.swapaxes(Z, -1, -2) @ b[..., None])[..., 0]
    u = _pinv_solve(W, rhs[..., None], rcond, _scale(Z))[0][..., 0]
    basis = np.swapaxes(Vt[:, k:, :], -1, -2)  # (N, n_a, n_a − k)
    if internal is not None:
        w = np.broadcast_to(np.asarray(internal, dtype=float), (q.shape[0], n_a))
        # + P w, P = N Nᵀ the orthogonal projector on null(W)
        u = u + (basis @ (np.swapaxes(basis, -1, -2) @ w[..., None]))[..., 0]
    tau = np.zeros_like(b)
    tau[:, act] = u
    # Aᵀ λ = S_aᵀ u − b (consistent by construction; minimum norm with redundant rows)
    lam = _pinv_solve(np.swapaxes(A, -1, -2), (tau - b)[..., None], rcond)[0][..., 0]
    return ActuatorForces(u, tau, lam, basis)


@dataclass(frozen=True)
class ClosedChainSolution:
    """The result of :func:`closed_chain_inverse_dynamics` at N samples (without the N axis
    for a single sample given as (k,)): the solved motion q, qd, qdd (N, nq) in model order,
    the actuator forces u (N, n_a) in ``chain.actuated`` order, the joint forces tau (N, nq)
    (zero at unactuated joints) and the closure multipliers lam (N, m) (see
    :class:`ActuatorForces`)."""

    q: Array
    qd: Array
    qdd: Array
    u: Array
    tau: Array
    lam: Array


def closed_chain_inverse_dynamics(
    chain: ClosedChain,
    q_independent: ArrayLike,
    qd_independent: ArrayLike,
    qdd_independent: ArrayLike,
    *,
    internal: ArrayLike | None = None,
    q_guess: ArrayLike | None = None,
    gravity: ArrayLike = GRAVITY,
) -> ClosedChainSolution:
    """Inverse dynamics of a closed chain: from the independent motion (N, k) (in
    ``chain.independent`` order) to the solved motion and the actuator forces.

    :func:`solve_motion` then :func:`actuator_forces` (see them for ``q_guess``,
    ``internal``, the errors). Exactly actuated mechanisms get the unique u, redundantly
    actuated ones the minimum-norm u plus the internal part of ``internal``."""
    q, qd, qdd = solve_motion(
        chain,
        np.atleast_2d(np.asarray(q_independent, dtype=float)),
        np.atleast_2d(np.asarray(qd_independent, dtype=float)),
        np.atleast_2d(np.asarray(qdd_independent, dtype=float)),
        q_guess,
    )
    f = actuator_forces(chain, q, qd, qdd, internal, gravity=gravity)
    if np.ndim(q_independent) == 1:  # one sample in, one sample out
        return ClosedChainSolution(q[0], qd[0], qdd[0], f.u[0], f.tau[0], f.lam[0])
    return ClosedChainSolution(q, qd, qdd, f.u, f.tau, f.lam)


# --- The constraint file --------------------------------------------------------------------

FILE_FORMAT = """\
A closed-chain constraint file is one JSON object (UTF-8) with the keys

  "loop_closures"  required, a non-empty list of objects, each
      "frame_a", "frame_b"  required: link names of the URDF (any link frame, fixed ones
                            included);
      "dims"                required: 3 (a point of b kept on a point of a: a pin, a ball
                            joint) or 6 (frame b kept at a fixed pose relative to frame a:
                            the tree cut inside a rigid link);
      "point_a", "point_b"  dims 3 only, optional: the two points, [x, y, z] in metres in
                            their frame's axes (default [0, 0, 0], the frame origins);
      "axes"                dims 3 only, optional: the rows kept, a subset of
                            ["x", "y", "z"] (world axes); e.g. ["x", "z"] for a mechanism
                            in the x-z plane, whose y row vanishes identically (default all);
      "origin"              dims 6 only, optional: {"xyz": [..], "rpy": [..]}, the pose of
                            frame b in frame a to keep (URDF conventions; default identity);
      "name"                optional: a label (a string).
  "actuated"       required: list of joint names (coordinates) with an actuator.
  "independent"    required: list of joint names whose motion is prescribed (as many as the
                   mechanism's degrees of freedom); the others are solved from the closures.
  "initial_guess"  optional: {joint name: value}, the configuration (rad, m) the position
                   solve starts from at the first sample; it selects the assembly mode
                   (default 0 for every joint; independent entries are ignored).
  "description"    optional: a string.

Any other key is an error. The closure rows, in file order (each closure's rows in the
order x, y, z or v, w), are the rows of A and of the multipliers."""

_TOP_KEYS = {"loop_closures", "actuated", "independent", "initial_guess", "description"}
_CLOSURE_KEYS = {"frame_a", "frame_b", "dims", "point_a", "point_b", "axes", "origin", "name"}


def _suggest(name: str, choices: Sequence[str]) -> str:
    guess = difflib.get_close_matches(name, list(choices), n=1)
    return f" (did you mean {guess[0]!r}?)" if guess else ""


def _vector3(src: str, where: str, value: Any) -> Array:
    ok = (
        isinstance(value, list)
        and len(value) == 3
        and all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in value)
        and all(math.isfinite(v) for v in value)
    )
    if not ok:
        raise ConstraintFileError(f"{src}: {where}: must be a list of 3 finite numbers, got "
                                  f"{json.dumps(value)}")
    return np.asarray(value, dtype=float)


def _joint_list(src: str, key: str, value: Any, model: Model) -> tuple[str, ...]:
    if not isinstance(value, list) or not all(isinstance(v, str) for v in value):
        raise ConstraintFileError(f"{src}: {key!r}: must be a list of joint names")
    return tuple(_coordinate(src, f"{key!r}", v, model) for v in value)


def _coordinate(src: str, where: str, name: str, model: Model) -> str:
    if name in model.joint_names:
        return name
    for jname, jtype, *_ in model.urdf_joints:
        if jname == name and jtype == "fixed":
            raise ConstraintFileError(f"{src}: {where}: joint {name!r} is fixed and has no "
                                      "coordinate")
    for j in model.joints:
        if j.name == name and j.coordinate < 0 and j.mimic is not None:
            raise ConstraintFileError(f"{src}: {where}: joint {name!r} is a coupled mimic of "
                                      f"{j.mimic.joint!r}; name {j.mimic.joint!r} instead")
    raise ConstraintFileError(
        f"{src}: {where}: no joint named {name!r}{_suggest(name, model.joint_names)}"
    )


def _closure(src: str, i: int, c: Any, model: Model) -> ClosureRows:
    where = f"loop_closures[{i}]"
    if not isinstance(c, dict):
        raise ConstraintFileError(f"{src}: {where}: must be an object")
    unknown = sorted(set(c) - _CLOSURE_KEYS)
    if unknown:
        raise ConstraintFileError(
            f"{src}: {where}: unknown key {unknown[0]!r}"
            f"{_suggest(unknown[0], sorted(_CLOSURE_KEYS))}"
        )
    for key in ("frame_a", "frame_b", "dims"):
        if key not in c:
            raise ConstraintFileError(f"{src}: {where}: missing key {key!r}")
    links = [link.name for link in model.links]
    for key in ("frame_a", "frame_b"):
        if not isinstance(c[key], str):
            raise ConstraintFileError(f"{src}: {where}.{key}: must be a link name (a string)")
        if c[key] not in links:
            raise ConstraintFileError(
                f"{src}: {where}.{key}: no link named {c[key]!r}{_suggest(c[key], links)}"
            )
    if c["frame_a"] == c["frame_b"]:
        raise ConstraintFileError(f"{src}: {where}: frame_a and frame_b are the same link")
    dims = c["dims"]
    if isinstance(dims, bool) or dims not in (3, 6):
        raise ConstraintFileError(f"{src}: {where}.dims: must be 3 or 6, got {json.dumps(dims)}")
    if "name" in c and not isinstance(c["name"], str):
        raise ConstraintFileError(f"{src}: {where}.name: must be a string")
    dims = int(dims)
    if dims == 3:
        if "origin" in c:
            raise ConstraintFileError(f"{src}: {where}.origin: only for dims 6 (use point_a, "
                                      "point_b for dims 3)")
        pa = _vector3(src, f"{where}.point_a", c.get("point_a", [0, 0, 0]))
        pb = _vector3(src, f"{where}.point_b", c.get("point_b", [0, 0, 0]))
        rows = None
        if "axes" in c:
            axes = c["axes"]
            if (
                not isinstance(axes, list) or not axes
                or not all(isinstance(a, str) and a in _AXES for a in axes)
                or len(set(axes)) != len(axes)
            ):
                raise ConstraintFileError(
                    f"{src}: {where}.axes: must be a non-empty list of distinct axes among "
                    f'"x", "y", "z", got {json.dumps(axes)}'
                )
            rows = [_AXES[a] for a in axes]
        return ClosureRows(
            LoopClosure(model, c["frame_a"], c["frame_b"], 3, point_a=pa, point_b=pb), rows
        )
    for key in ("point_a", "point_b", "axes"):
        if key in c:
            raise ConstraintFileError(f"{src}: {where}.{key}: only for dims 3")
    origin = c.get("origin", {})
    if not isinstance(origin, dict) or not set(origin) <= {"xyz", "rpy"}:
        raise ConstraintFileError(
            f'{src}: {where}.origin: must be an object with keys "xyz" and/or "rpy"'
        )
    g = np.eye(4)
    g[:3, :3] = rpy_to_matrix(_vector3(src, f"{where}.origin.rpy", origin.get("rpy", [0, 0, 0])))
    g[:3, 3] = _vector3(src, f"{where}.origin.xyz", origin.get("xyz", [0, 0, 0]))
    return ClosureRows(LoopClosure(model, c["frame_a"], c["frame_b"], 6, target=g))


def parse_closed_chain(data: Any, model: Model, source: str = "<constraints>") -> ClosedChain:
    """The :class:`ClosedChain` described by ``data`` (the decoded JSON of a constraint file,
    :data:`FILE_FORMAT`) for ``model``. Raises :class:`ConstraintFileError` (one line naming
    ``source`` and the key) for a missing or unknown key, an unknown link or joint, a fixed or
    mimic joint, wrong dims, offsets or axes, or an inconsistent count (fewer closure rows than
    dependent coordinates, fewer actuated joints than independent ones)."""
    src = source
    if not isinstance(data, dict):
        raise ConstraintFileError(f"{src}: the top level must be a JSON object")
    unknown = sorted(set(data) - _TOP_KEYS)
    if unknown:
        raise ConstraintFileError(
            f"{src}: unknown key {unknown[0]!r}{_suggest(unknown[0], sorted(_TOP_KEYS))}"
        )
    for key in ("loop_closures", "actuated", "independent"):
        if key not in data:
            raise ConstraintFileError(f"{src}: missing key {key!r}")
    if "description" in data and not isinstance(data["description"], str):
        raise ConstraintFileError(f"{src}: 'description': must be a string")
    closures_data = data["loop_closures"]
    if not isinstance(closures_data, list) or not closures_data:
        raise ConstraintFileError(f"{src}: 'loop_closures': must be a non-empty list")
    closures = tuple(_closure(src, i, c, model) for i, c in enumerate(closures_data))
    actuated = _joint_list(src, "actuated", data["actuated"], model)
    independent = _joint_list(src, "independent", data["independent"], model)
    for key, group in (("actuated", actuated), ("independent", independent)):
        dup = next((j for i, j in enumerate(group) if j in group[:i]), None)
        if dup is not None:
            raise ConstraintFileError(f"{src}: {key!r}: joint {dup!r} is listed twice")
    if not independent:
        raise ConstraintFileError(f"{src}: 'independent': must name at least one joint")
    q_guess = np.zeros(model.nq)
    guess = data.get("initial_guess", {})
    if not isinstance(guess, dict):
        raise ConstraintFileError(f"{src}: 'initial_guess': must be an object "
                                  "{joint name: value}")
    names = list(model.joint_names)
    for j, v in guess.items():
        _coordinate(src, "'initial_guess'", j, model)
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            raise ConstraintFileError(f"{src}: 'initial_guess'.{j}: must be a finite number, "
                                      f"got {json.dumps(v)}")
        q_guess[names.index(j)] = float(v)
    try:
        return ClosedChain(model, closures, actuated, independent, q_guess, source=src)
    except ClosedChainError as e:
        raise ConstraintFileError(str(e)) from None


def load_closed_chain(path: str | os.PathLike[str], model: Model) -> ClosedChain:
    """Read the constraint file ``path`` (JSON, :data:`FILE_FORMAT`) for ``model``.

    Raises :class:`ConstraintFileError` with a one-line message naming the file and the key:
    a missing file, invalid JSON (with its line and column), and every error of
    :func:`parse_closed_chain`."""
    src = os.fspath(path)
    try:
        with open(src, "rb") as f:
            raw = f.read()
    except FileNotFoundError:
        raise ConstraintFileError(f"{src}: no such file") from None
    except IsADirectoryError:
        raise ConstraintFileError(f"{src}: is a directory, not a constraint file") from None
    except OSError as e:
        raise ConstraintFileError(f"{src}: cannot read ({e.strerror or e})") from None
    try:
        text = raw.decode("utf-8-sig")
    except UnicodeDecodeError as e:
        raise ConstraintFileError(f"{src}: not valid UTF-8 ({e.reason})") from None
    try:
        data = json.loads(text)
    except json.JSONDecodeError as e:
        raise ConstraintFileError(
            f"{src}: line {e.lineno}, column {e.colno}: not valid JSON ({e.msg})"
        ) from None
    return parse_closed_chain(data, model, src)


# The file format belongs to the loader's documentation (help(load_closed_chain)).
load_closed_chain.__doc__ = (load_closed_chain.__doc__ or "") + "\n\n" + "\n".join(
    "    " + line if line else "" for line in FILE_FORMAT.splitlines()
)

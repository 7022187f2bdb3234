"""The Newton–Euler recursion of SPEC §3, arranged for throughput on long trajectories.

Same equations as :func:`urdfdyn.dynamics.joint_forces`, three changes of arrangement:

1. **Aligned joint frames.** Each joint frame Cᵢ is turned by a constant rotation Rᵢ with
   Rᵢ e_z = aᵢ, so every joint axis is z: exp(ξ̂ᵢ θᵢ) is a planar rotation Rz(θᵢ) (or a
   translation along z) and the joint force is one component of the wrench. The constant
   parts, Ad_{H⁻¹} with H = R_λᵀ g_{λ(i),i}(0) Rᵢ and the inertias Adᵀ_R Mᵢ Ad_R, are 6×6
   matrices applied to the whole batch at once (one matrix product).
2. **Components first.** Twists and wrenches are stored (6, N): each component is one
   contiguous row, so the planar rotations and cross products are a few vector operations.
3. **Chunks.** Samples are processed in chunks of ``CHUNK`` so that the working set stays in
   cache and memory stays flat whatever N is.

Joint forces are invariant under the change of frame (τᵢ = ξᵢᵀ Fᵢ in any frame), so the
result equals the plain recursion to rounding; tests check that on every robot.
"""

from __future__ import annotations

from dataclasses import dataclass
from weakref import WeakKeyDictionary

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .model import Model
from .spatial import adjoint, inverse, pose

Array = NDArray[np.float64]

CHUNK = 2048
"""Samples per chunk (a few thousand keep the (6, CHUNK) rows in cache)."""


@dataclass(frozen=True)
class AlignedModel:
    """Constants of the aligned recursion: ``X`` (n, 6, 6) = Ad_{H⁻¹}, ``M`` (n, 6, 6) the
    inertias in the aligned frames, ``revolute`` (n,) bool, ``parent`` (n,) int."""

    X: Array
    M: Array
    revolute: NDArray[np.bool_]
    parent: NDArray[np.int64]


_ALIGNED: WeakKeyDictionary[Model, AlignedModel] = WeakKeyDictionary()


def _rotation_taking_z_to(a: Array) -> Array:
    """A rotation R with R e_z = a (a unit)."""
    z = np.array([0.0, 0.0, 1.0])
    helper = np.array([1.0, 0.0, 0.0]) if abs(a[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    x = np.cross(helper, a)
    x /= np.linalg.norm(x)
    R = np.column_stack([x, np.cross(a, x), a])
    assert np.allclose(R @ z, a)
    return R


def aligned(model: Model) -> AlignedModel:
    """The aligned constants of ``model`` (computed once per model, then cached)."""
    if model in _ALIGNED:
        return _ALIGNED[model]
    n = model.n_joints
    R = [_rotation_taking_z_to(j.axis) for j in model.joints]
    X = np.empty((n, 6, 6))
    M = np.empty((n, 6, 6))
    for i, joint in enumerate(model.joints):
        p = joint.parent
        R_parent = np.eye(3) if p < 0 else R[p]
        # H = R_λᵀ g_{λ(i),i}(0) Rᵢ: home pose between the aligned frames.
        H = pose(R_parent.T, np.zeros(3)) @ model.joint_home[i] @ pose(R[i], np.zeros(3))
        X[i] = adjoint(inverse(H))
        # Inertia in the aligned frame C'ᵢ (pose (Rᵢ, 0) in Cᵢ): Adᵀ Mᵢ Ad.
        Ad_R = adjoint(pose(R[i], np.zeros(3)))
        M[i] = Ad_R.T @ model.body_inertia[i] @ Ad_R
    result = AlignedModel(
        X, M, np.array([j.type != "prismatic" for j in model.joints]), model.joint_parent
    )
    _ALIGNED[model] = result
    return result


def joint_forces_aligned(
    model: Model,
    theta: Array,
    theta_d: Array,
    theta_dd: Array,
    base_acceleration: ArrayLike,
) -> Array:
    """τ (N, n) of every moving joint, for theta, theta_d, theta_dd (N, n) and V̇₀ (6,)
    (V₀ = 0), chunk by chunk."""
    N, n = theta.shape
    tau = np.empty((N, n))
    for start in range(0, N, CHUNK):
        stop = min(start + CHUNK, N)
        tau[start:stop] = _chunk(
            aligned(model),
            np.ascontiguousarray(theta[start:stop].T),
            np.ascontiguousarray(theta_d[start:stop].T),
            np.ascontiguousarray(theta_dd[start:stop].T),
            np.asarray(base_acceleration, dtype=float),
        ).T
    return tau


def inverse_dynamics_aligned(
    model: Model, q: Array, qd: Array, qdd: Array, base_acceleration: ArrayLike
) -> Array:
    """τ (N, nq) in coordinates for q, qd, qdd (N, nq), chunk by chunk from the coordinates
    on, so that the extra memory is a few chunks whatever N is."""
    N = q.shape[0]
    tau = np.empty((N, model.nq))
    for start in range(0, N, CHUNK):
        rows = slice(start, min(start + CHUNK, N))
        theta = model.joint_positions(q[rows])
        theta_d, theta_dd = model.joint_rates(qd[rows]), model.joint_rates(qdd[rows])
        tau[rows] = model.coordinate_forces(
            joint_forces_aligned(model, theta, theta_d, theta_dd, base_acceleration)
        )
    return tau


def _chunk(am: AlignedModel, theta: Array, theta_d: Array, theta_dd: Array, Vd0: Array) -> Array:
    """The recursion on one chunk. Every array is (components, samples); the twist and its
    derivative travel together as W (6, 2, B) = (V, V̇), so that one matrix product moves
    both."""
    n, B = theta.shape
    c, s = np.cos(theta), np.sin(theta)
    W_all: list[Array] = [np.empty(0)] * n
    F: list[Array] = [np.empty(0)] * n
    tau = np.empty((n, B))

    # Forward recursion: Vᵢ = Ad_{g⁻¹} V_λ + ξ θ̇, V̇ᵢ = ξ θ̈ + Ad_{g⁻¹} V̇_λ − ad_{ξθ̇} Ad_{g⁻¹} V_λ,
    # with Ad_{g⁻¹} = Ad_{exp(ξθ)⁻¹} Ad_{H⁻¹}.
    for i in range(n):
        p = am.parent[i]
        W = np.empty((6, 2, B))
        if p < 0:
            W[:, 0] = 0.0  # V₀ = 0
            W[:, 1] = (am.X[i] @ Vd0)[:, None]
        else:
            np.matmul(am.X[i], W_all[p].reshape(6, 2 * B), out=W.reshape(6, 2 * B))
        if am.revolute[i]:
            _rotate_minus(W, c[i], s[i])
        else:
            _translate_minus(W, theta[i])
        V, Vd = W[:, 0], W[:, 1]
        td = theta_d[i]
        # − ad_{e_k θ̇} Ad_{g⁻¹} V_λ: for ω-type e_z, −θ̇ (e_z × v, e_z × ω); v-type, −θ̇ (e_z × ω, 0).
        if am.revolute[i]:
            Vd[0] += td * V[1]
            Vd[1] -= td * V[0]
            Vd[3] += td * V[4]
            Vd[4] -= td * V[3]
            k = 5
        else:
            Vd[0] += td * V[4]
            Vd[1] -= td * V[3]
            k = 2
        Vd[k] += theta_dd[i]
        V[k] += td
        W_all[i] = W
        # Fᵢ = Mᵢ V̇ᵢ − adᵀ_{Vᵢ} Mᵢ Vᵢ, with −adᵀ_V (f, m) = (ω × f, v × f + ω × m).
        MW = (am.M[i] @ W.reshape(6, 2 * B)).reshape(6, 2, B)
        h, Fi = MW[:, 0], np.ascontiguousarray(MW[:, 1])
        Fi[0:3] += _cross(V[3:6], h[0:3])
        Fi[3:6] += _cross(V[0:3], h[0:3]) + _cross(V[3:6], h[3:6])
        F[i] = Fi

    # Backward recursion: τᵢ = ξᵢᵀ Fᵢ; F_λ += Adᵀ_{H⁻¹} Adᵀ_{exp(ξθ)⁻¹} Fᵢ.
    for i in reversed(range(n)):
        Fi = F[i]
        tau[i] = Fi[5] if am.revolute[i] else Fi[2]
        p = am.parent[i]
        if p >= 0:
            if am.revolute[i]:
                _rotate_plus(Fi, c[i], s[i])
            else:
                _translate_plus_wrench(Fi, theta[i])
            F[p] += am.X[i].T @ Fi
    return tau


def _cross(a: Array, b: Array) -> Array:
    """a × b for (3, B) component rows."""
    return np.stack(
        [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]
    )


def _rotate_minus(W: Array, c: Array, s: Array) -> None:
    """W ← Ad_{Rz(θ)⁻¹} W in place: both 3-vectors turned by Rz(−θ)."""
    for k in (0, 3):
        x, y = W[k].copy(), W[k + 1]
        W[k] = c * x + s * y
        W[k + 1] = c * y - s * x


def _rotate_plus(F: Array, c: Array, s: Array) -> None:
    """F ← Adᵀ_{Rz(θ)⁻¹} F in place: both 3-vectors turned by Rz(θ)."""
    for k in (0, 3):
        x, y = F[k].copy(), F[k + 1]
        F[k] = c * x - s * y
        F[k + 1] = s * x + c * y


def _translate_minus(W: Array, d: Array) -> None:
    """W ← Ad_{Tz(d)⁻¹} W in place: v ← v − (d e_z) × ω."""
    W[0] += d * W[4]
    W[1] -= d * W[3]


def _translate_plus_wrench(F: Array, d: Array) -> None:
    """F ← Adᵀ_{Tz(d)⁻¹} F in place: m ← m + (d e_z) × f."""
    F[3] -= d * F[1]
    F[4] += d * F[0]

"""Inverse dynamics of one state (or a few) with few numpy calls: the Newton–Euler equations
of SPEC §3 over all joints at once, in the root frame, so that the number of numpy calls does
not grow with the number of joints (only the pose chain does, as log₂ of the tree depth).
:func:`urdfdyn.inverse_dynamics` takes it for a single state, q of shape (nq,).

For one state the recursion of :mod:`urdfdyn.fast` costs a few hundred small numpy calls;
here the same equations are sums over the ancestry, which are matrix products with the
ancestry matrix A (A[j, i] = 1 when j is i or an ancestor of i, :func:`kinematics.ancestry`):

- Pᵢ = Ad_{g_{0i}} = P_λ(i) Ad_{g_{λ(i),i}(θᵢ)} (a doubling scan over the ancestry), and the
  spatial joint twists Sᵢ = Pᵢ ξᵢ;
- spatial twists V^s = Aᵀ (S θ̇) and their derivatives V̇^s = V̇₀ + Aᵀ (S θ̈ + ad_{V^s} S θ̇)
  (Ṡⱼ = ad_{V^s_j} Sⱼ);
- body twists Vᵢ = Pᵢ⁻¹ V^s_i, V̇ᵢ = Pᵢ⁻¹ V̇^s_i, body wrenches Fᵢ = Mᵢ V̇ᵢ − adᵀ_{Vᵢ} Mᵢ Vᵢ;
- root-frame wrenches F^s = Pᵢ⁻ᵀ Fᵢ, carried to every ancestor: F^s_tot = A F^s;
- τᵢ = Sᵢᵀ F^s_tot,i (= ξᵢᵀ of the body wrench of the subtree).

Pᵢ⁻¹ is never formed: Ad_g⁻¹ = Π Ad_gᵀ Π with Π the swap of the (v, ω) halves, so with twists
and wrenches written in swapped rows (ω, v) and (m, f), Ṽ = Pᵀ Ṽ^s and F̃^s = P F̃.
"""

from __future__ import annotations

from dataclasses import dataclass
from weakref import WeakKeyDictionary

import numpy as np
from numpy.typing import NDArray

from .fast import aligned
from .kinematics import ancestry
from .model import Model
from .spatial import ad, hat

Array = NDArray[np.float64]

SWAP = np.array([3, 4, 5, 0, 1, 2])
"""Π: (v, ω) -> (ω, v), and (f, m) -> (m, f)."""

_IDENTITY = np.eye(6)


@dataclass(frozen=True)
class SmallModel:
    """Constants, in the aligned joint frames of :func:`urdfdyn.fast.aligned` (every joint
    axis is z, so Sᵢ is a column of Pᵢ): ``local`` (n, 4, 36) with
    Ad_{g_{λ(i),i}(θ)} = Σ_k b_k local[i, k] for b = (1, cos θ, sin θ, θ); ``jumps`` the
    ancestor index arrays of the doubling scan (index n: the root, identity);
    ``twist_entries`` (6n,) the entries of the flattened P that are S̃ = Π Pᵢ ξᵢ;
    ``ancestry`` A and ``descent`` Aᵀ (n, n) as floats, ``descent_base`` [Aᵀ | 1] (n, n+1);
    ``ad_table`` (36, 6) with Π ad_{ΠṼ} ΠX̃ = vec(Ṽ X̃ᵀ) ad_table; ``force`` (n, 6, 42) with
    F̃ = Π (M V̇ − adᵀ_V M V) = force [Ṽ̇; vec(Ṽ Ṽᵀ)]; ``coordinates`` Sᵀ (nq, n) and
    ``offset`` (n,) of θ = q Sᵀ + offset; ``state_map`` (3 nq, 6n) and ``state_offset``
    (n, 6) with (q, q̇, q̈) state_map + state_offset = (1, θ, θ, θ, θ̇, θ̈) of every joint."""

    local: Array
    jumps: tuple[NDArray[np.int64], ...]
    twist_entries: NDArray[np.int64]
    ancestry: Array
    descent_base: Array
    descent: Array
    ad_table: Array
    force: Array
    coordinates: Array
    state_map: Array
    state_offset: Array
    offset: Array


_SMALL: WeakKeyDictionary[Model, SmallModel] = WeakKeyDictionary()


def small_model(model: Model) -> SmallModel:
    """The constants of ``model`` for this path (computed once per model, then cached)."""
    try:
        return _SMALL[model]
    except KeyError:
        pass
    am = aligned(model)
    n = model.n_joints
    # Ad_{g_{λ(i),i}(θ)} = Ad_H Ad_{exp(e_z θ)}, Ad_{exp} = E₀ + cos θ E₁ + sin θ E₂ + θ E₃:
    # blockdiag(Rz(θ), Rz(θ)) for a rotation, [[I, θ ẑ], [0, I]] for a translation.
    z_hat = hat([0.0, 0.0, 1.0])
    rotation = np.zeros((4, 6, 6))
    rotation[0] = np.diag([0.0, 0, 1, 0, 0, 1])
    rotation[1] = np.diag([1.0, 1, 0, 1, 1, 0])
    rotation[2, :3, :3] = rotation[2, 3:, 3:] = z_hat
    translation = np.zeros((4, 6, 6))
    translation[0] = np.eye(6)
    translation[3, :3, 3:] = z_hat
    local = np.zeros((n, 4, 36))
    for i in range(n):
        Ad_H = np.linalg.inv(am.X[i])
        local[i] = (Ad_H @ (rotation if am.revolute[i] else translation)).reshape(4, 36)
    # Doubling scan: after step k every Pᵢ is the product over its 2ᵏ nearest ancestors.
    ancestor = np.append(np.where(model.joint_parent < 0, n, model.joint_parent), n)
    depth = np.zeros(n, np.int64)
    for i in range(n):
        p = model.joint_parent[i]
        depth[i] = 1 if p < 0 else depth[p] + 1
    jumps, reach = [], 1
    while reach < depth.max(initial=0):
        jumps.append(ancestor[:n].copy())
        ancestor = ancestor[ancestor]
        reach *= 2
    # (q, q̇, q̈) -> (1, θ, θ, θ, θ̇, θ̈) per joint: θ = q Sᵀ + offset, θ̇ = q̇ Sᵀ, θ̈ = q̈ Sᵀ
    S_T, nq = model.coordinate_matrix.T, model.nq
    state_map = np.zeros((3, nq, n, 6))
    state_map[0, :, :, 1] = state_map[0, :, :, 2] = state_map[0, :, :, 3] = S_T
    state_map[1, :, :, 4] = S_T
    state_map[2, :, :, 5] = S_T
    state_offset = np.zeros((n, 6))
    state_offset[:, 0] = 1.0
    state_offset[:, 1:4] = model.joint_offset[:, None]
    A = ancestry(model).astype(float)
    # S̃ᵢ = Π Pᵢ ξᵢ: entries (SWAP[r], 5) (ξ = (0, e_z)) or (SWAP[r], 2) (ξ = (e_z, 0)) of Pᵢ
    column = np.where(am.revolute, 5, 2)
    twist_entries = (36 * np.arange(n)[:, None] + 6 * SWAP + column[:, None]).ravel()
    e = np.eye(6)
    ad_table = np.stack([ad(e[a])[SWAP][:, b] for a in SWAP for b in SWAP])
    force = np.zeros((n, 6, 42))
    for i in range(n):
        M = am.M[i]
        Q = np.stack([-ad(e[a]).T @ M @ e[b] for a in SWAP for b in SWAP], axis=1)
        force[i] = np.hstack([M[SWAP][:, SWAP], Q[SWAP]])
    result = SmallModel(
        local=local,
        jumps=tuple(jumps),
        twist_entries=twist_entries,
        ancestry=A,
        descent_base=np.hstack([A.T, np.ones((n, 1))]),
        descent=A.T.copy(),
        ad_table=ad_table,
        force=force,
        coordinates=model.coordinate_matrix.T.copy(),
        state_map=state_map.reshape(3 * model.nq, 6 * n),
        state_offset=state_offset,
        offset=model.joint_offset.copy(),
    )
    _SMALL[model] = result
    return result


def inverse_dynamics_small(
    model: Model, q: Array, qd: Array, qdd: Array, base_acceleration: Array
) -> Array:
    """τ (B, nq) for q, qd, qdd (B, nq) and V̇₀ (6,): coordinates in and out."""
    sm = small_model(model)
    B, n = q.shape[0], len(sm.offset)
    # (1, θ, θ, θ, θ̇, θ̈) of every joint, θ = q Sᵀ + offset, θ̇ = q̇ Sᵀ, θ̈ = q̈ Sᵀ; then
    # b = (1, cos θ, sin θ, θ) and (θ̇, θ̈) are views of it
    joint = (np.concatenate((q, qd, qdd), axis=1) @ sm.state_map).reshape(B, n, 6)
    joint += sm.state_offset
    np.cos(joint[..., 1], out=joint[..., 1])
    np.sin(joint[..., 2], out=joint[..., 2])
    basis, rates = joint[..., None, 0:4], joint[..., 4:6, None]
    return _forces(sm, basis, rates, base_acceleration) @ sm.coordinates.T


def joint_forces_small(
    model: Model, theta: Array, theta_d: Array, theta_dd: Array, base_acceleration: Array
) -> Array:
    """τ (B, n) of every moving joint for theta, theta_d, theta_dd (B, n) and V̇₀ (6,)."""
    sm = small_model(model)
    basis = np.stack([np.ones_like(theta), np.cos(theta), np.sin(theta), theta], -1)
    rates = np.stack([theta_d, theta_dd], -1)[..., None]
    return _forces(sm, basis[..., None, :], rates, base_acceleration)


def _forces(sm: SmallModel, basis: Array, rates: Array, base_acceleration: Array) -> Array:
    """τ (B, n) from b (B, n, 1, 4) and (θ̇, θ̈) (B, n, 2, 1)."""
    B, n = basis.shape[:2]
    # Ad_{g_{λ(i),i}} = Σ_k b_k local_k, and the root's identity at index n (two buffers
    # for the scan)
    P2 = np.empty((2, B, n + 1, 6, 6))
    P2[:, :, n] = _IDENTITY
    np.matmul(basis, sm.local, out=P2[0, :, :n].reshape(B, n, 1, 36))
    # Pᵢ = Ad_{g_{0i}} = P_λ(i) Ad_{g_{λ(i),i}}, by doubling over the ancestry
    for step, ancestor in enumerate(sm.jumps):
        old, new = P2[step % 2], P2[1 - step % 2]
        np.matmul(old.take(ancestor, axis=1), old[:, :n], out=new[:, :n])
    P = P2[len(sm.jumps) % 2, :, :n]
    # S̃ᵢ = Π Pᵢ ξᵢ, a column of Pᵢ; (S̃ θ̇, S̃ θ̈)
    S = P.reshape(B, n * 36).take(sm.twist_entries, axis=1).reshape(B, n, 6)
    S_rates = S[..., None, :] * rates
    # Ṽ^s = Aᵀ (S̃ θ̇); Ṽ̇^s = [Aᵀ | 1] (S̃ θ̈ + ad_{V^s} S̃ θ̇; V̇₀) (rows 0 and 1 of X)
    X = np.empty((B, n, 2, 6))
    np.matmul(sm.descent, S_rates[..., 0, :], out=X[..., 0, :])
    Vd_terms = np.empty((B, n + 1, 6))
    Vd_terms[:, n] = base_acceleration[SWAP]
    products = (X[..., 0, :, None] * S_rates[..., 0, None, :]).reshape(B, n, 36)
    np.matmul(products, sm.ad_table, out=Vd_terms[:, :n])
    np.add(Vd_terms[:, :n], S_rates[..., 1, :], out=Vd_terms[:, :n])
    np.matmul(sm.descent_base, Vd_terms, out=X[..., 1, :])
    # body twists Ṽᵀ = Ṽ^sᵀ P (and Ṽ̇), then z = [Ṽ̇; vec(Ṽ Ṽᵀ)] (from another array than z:
    # numpy copies operands that share memory with the output)
    Xb = X @ P
    z = np.empty((B, n, 42))
    np.copyto(z[..., :6], Xb[..., 1, :])
    np.multiply(Xb[..., 0, :, None], Xb[..., 0, None, :], out=z[..., 6:].reshape(B, n, 6, 6))
    # F̃ = force z; F̃^s = P F̃, carried to every ancestor: F̃^s_tot = A F̃^s
    F_tot = sm.ancestry @ (P @ (sm.force @ z[..., None]))[..., 0]
    # τᵢ = S̃ᵢᵀ F̃^s_tot,i
    return (S[..., None, :] @ F_tot[..., None])[..., 0, 0]

"""Inverse dynamics, the mass matrix and the Coriolis matrix of one state with few numpy
calls: the Newton–Euler equations of SPEC §3 (Property 2 with composite inertias,
:func:`mass_matrix_one`; the composite Christoffel formulas of :mod:`urdfdyn.coriolis`,
:func:`coriolis_matrix_one`) over all joints at once, in the root frame, so that the number
of numpy calls does not grow with the number of joints (only the pose chain does, as log₂
of the tree depth). :func:`urdfdyn.inverse_dynamics`, :func:`urdfdyn.mass_matrix` and
:func:`urdfdyn.coriolis_matrix` take it for a single state, q of shape (nq,); forward
dynamics of one state takes the first two on one set of poses
(:func:`bias_and_mass_matrix_one`).

For one state the recursion of :mod:`urdfdyn.fast` costs a few hundred small numpy calls;
here the same equations are sums over the ancestry, which are matrix products with the
ancestry matrix A (A[j, i] = 1 when j is i or an ancestor of i, :func:`kinematics.ancestry`):

- Pᵢ = Ad_{g_{0i}} = P_λ(i) Ad_{g_{λ(i),i}(θᵢ)}: the products over a joint and its parent from
  the products of their bases (cos θ, sin θ, 1, θ), then a doubling scan over the ancestry;
  the spatial joint twists Sᵢ = Pᵢ ξᵢ;
- spatial twists V^s = Aᵀ (S θ̇) and their derivatives V̇^s = V̇₀ + Aᵀ (S θ̈ + ad_{V^s} S θ̇)
  (Ṡⱼ = ad_{V^s_j} Sⱼ);
- body twists Vᵢ = Pᵢ⁻¹ V^s_i, V̇ᵢ = Pᵢ⁻¹ V̇^s_i, body wrenches Fᵢ = Mᵢ V̇ᵢ − adᵀ_{Vᵢ} Mᵢ Vᵢ;
- root-frame wrenches F^s = Pᵢ⁻ᵀ Fᵢ, carried to every ancestor: F^s_tot = A F^s;
- τᵢ = Sᵢᵀ F^s_tot,i (= ξᵢᵀ of the body wrench of the subtree), i.e. τᵢ = Σ_j A_ij Y_ij with
  Y = S F^sᵀ, and with the mimic projection τ_q = vec(Y) K, K[(i, j), k] = A_ij S_ik.

Pᵢ⁻¹ is never formed: Ad_g⁻¹ = Π Ad_gᵀ Π with Π the swap of the (v, ω) halves, so with twists
and wrenches written in swapped rows (ω, v) and (m, f), Ṽ = Pᵀ Ṽ^s and F̃^s = P F̃.

Arranged for the cost per numpy call (about 0.3 to 1 µs each here, far above the arithmetic):
the state (q, q̇, q̈, V̇₀) enters through one matrix product whose floats, read as complex
numbers, have entries iθ that give cos θ and sin θ by one exp (e^{iθ} = cos θ + i sin θ);
products of entries of two vectors per joint are taken on equal-shape gathers (``take``,
one gather from one array for both factors) of the entries that are used, not by outer
products (a stacked matmul, or a broadcast multiply, costs about three times a multiply of
contiguous operands); 2-D products by ``ndarray.dot``, which costs less per call than the
matmul ufunc; every step writes into arrays made once per thread and model, and is bound to
its views once, as a ``functools.partial`` (:class:`_Work`): a call through one costs less
than the attribute look-ups it replaces (the Panda's τ 1.2 times as fast).
"""

from __future__ import annotations

import threading
import weakref
from collections.abc import Callable
from dataclasses import dataclass, field
from functools import partial

import numpy as np
from numpy.typing import NDArray

from .fast import aligned
from .kinematics import ancestry
from .model import Model
from .spatial import ad, hat

Array = NDArray[np.float64]

SWAP = np.array([3, 4, 5, 0, 1, 2])
"""Π: (v, ω) -> (ω, v), and (f, m) -> (m, f)."""


@dataclass(frozen=True)
class SmallModel:
    """Constants, in the aligned joint frames of :func:`urdfdyn.fast.aligned` (every joint
    axis is z, so Sᵢ is a column of Pᵢ); index n stands for the root (Ad = 1), m = n + 1.

    ``state_map`` (3 nq + 7, 20 m): x = (q, q̇, q̈, V̇₀, 1) -> y, whose floats read as complex
    numbers are per joint (iθ_λ, 1 + iθ_λ, iθ, 1 + iθ) (θ_λ(i) the parent's angle, 0 for the
    root); after e^{iθ} = cos θ + i sin θ, y's floats are the bases b = (cos θ, sin θ, 1, θ)
    of the parent and of the joint (m, 2, 4). Then the rates R (2, m, 6): θ̇ᵢ six times, then
    θ̈ᵢ six times, with 0 and Ṽ̇₀ = Π V̇₀ for the root. ``pair_entries`` (2, 16 m): the floats
    of y that are b_k(θ_λ(i)) and b_l(θᵢ), (i, k, l) in order. ``pair`` (m, 16, 36):
    P¹ᵢ = Ad_{g_{λ(λ(i)),i}} = Σ_kl b_k(θ_λ(i)) b_l(θᵢ) pair[i, 4k + l] where
    Ad_{g_{λ(i),i}(θ)} = Σ_k b_k E_k (the root's E = (0, 0, 1, 0), and its P¹ = 1).
    ``jumps`` (m,) the ancestor index arrays of the rest of the doubling scan;
    ``twist_entries`` (2, m, 6) the entries of the flattened P that are S̃ᵢ = Π Pᵢ ξᵢ, twice
    (for the root the diagonal of 1: S̃ = 1, so that S̃ ∘ R is (0, Ṽ̇₀) there); ``descent``
    [Aᵀ | 1 | Aᵀ] (n, m + n) and ``descent_joints`` Aᵀ (n, n) (A the ancestry as floats);
    ``ad_table`` (k, 6) with Π ad_{ΠṼ} ΠX̃ = Σ_t Ṽ_a X̃_b ad_table[t] over the k products
    t = (a, b) it reads, and ``ad_entries`` (2, n k) their factors' entries in
    ``_Work.vectors`` (joint by joint); ``force`` (n, 6, 12 + k') with
    F̃ = Π (M V̇ − adᵀ_V M V) = force z, z = [Ṽ; Ṽ̇; (Ṽ_a Ṽ_b)] over the k' products a ≤ b
    that the gyroscopic term reads, and ``z_entries`` (2, n (12 + k')) the factors of z in
    ``_Work.body_source`` (Ṽ, Ṽ̇ times its last entry, 1); ``coordinate_ancestry`` K
    (n², nq) with K[(i, j), k] = A_ij S_ik: τ_q = vec(Y) K for Y_ij = S̃ᵢᵀ F̃^s_j.

    For the mass matrix: ``position_map`` (nq + 1, 8 m), the rows of ``state_map`` that
    (q, 1) reads, and only its columns of the bases; ``inertia`` (n, 6, 6) the body
    inertias Π Mᵢ Π in the aligned frames; ``joint_twist_entries`` (6 n,) the entries of the
    flattened P[:n] that are S̃ᵢ; ``coordinate`` the coordinate matrix S (n, nq), None when
    it is the identity. For the Coriolis matrix, linear maps of the swapped rows:
    ``ad_matrix`` (6, 36) with vec(ad̃(x)) = x ad_matrix (ad̃(x) = Π ad_{Πx} Π), and
    ``momentum_matrix`` (6, 36) with vec(X̃(h)) = h momentum_matrix, X̃(h) s = −ad̃(s)ᵀ h."""

    nq: int
    n: int
    state_map: Array
    pair: Array
    jumps: tuple[NDArray[np.int64], ...]
    twist_entries: NDArray[np.int64]
    pair_entries: NDArray[np.int64]
    ancestry: Array
    descent: Array
    descent_joints: Array
    ad_table: Array
    ad_entries: NDArray[np.int64]
    force: Array
    z_entries: NDArray[np.int64]
    coordinate_ancestry: Array
    position_map: Array
    inertia: Array
    joint_twist_entries: NDArray[np.int64]
    coordinate: Array | None
    ad_matrix: Array
    momentum_matrix: Array
    per_thread: threading.local = field(default_factory=threading.local, compare=False, repr=False)
    """Each thread's :class:`_Work` for this model (it goes with the model)."""


_SMALL: dict[int, tuple[weakref.ref[Model], SmallModel]] = {}
"""id(model) -> (a weak reference to it, its constants); the entry goes with the model. (A
dict by id, not a WeakKeyDictionary: its look-up makes a weak reference each time.)"""


def small_model(model: Model) -> SmallModel:
    """The constants of ``model`` for this path (computed once per model, then cached)."""
    entry = _SMALL.get(id(model))
    if entry is not None and entry[0]() is model:
        return entry[1]
    am = aligned(model)
    n, nq = model.n_joints, model.nq
    m = n + 1
    # Ad_{g_{λ(i),i}(θ)} = Ad_H Ad_{exp(e_z θ)}, Ad_{exp} = cos θ E_c + sin θ E_s + E_1 + θ E_θ:
    # blockdiag(Rz(θ), Rz(θ)) for a rotation, [[I, θ ẑ], [0, I]] for a translation.
    z_hat = hat([0.0, 0.0, 1.0])
    rotation = np.zeros((4, 6, 6))
    rotation[0] = np.diag([1.0, 1, 0, 1, 1, 0])
    rotation[1, :3, :3] = rotation[1, 3:, 3:] = z_hat
    rotation[2] = np.diag([0.0, 0, 1, 0, 0, 1])
    translation = np.zeros((4, 6, 6))
    translation[2] = np.eye(6)
    translation[3, :3, 3:] = z_hat
    local = np.zeros((m, 4, 6, 6))
    local[n, 2] = np.eye(6)  # the root: Ad = 1 whatever its basis
    for i in range(n):
        local[i] = np.linalg.inv(am.X[i]) @ (rotation if am.revolute[i] else translation)
    # P¹ᵢ = Ad_{g_{λ(i)}} Ad_{g_i} = Σ_kl b_k(θ_λ(i)) b_l(θᵢ) E^λ(i)_k E^i_l (the root's
    # P¹ = 1: its basis is (1, 0, 1, 0), so only the term 1·1 is kept)
    parent = np.append(np.where(model.joint_parent < 0, n, model.joint_parent), n)
    pair = np.einsum("ikab,ilbc->iklac", local[parent], local).reshape(m, 16, 36)
    pair[n] = 0.0
    pair[n, 4 * 2 + 2] = np.eye(6).ravel()
    # Doubling scan from P¹: after step k every Pᵢ is the product over its 2ᵏ⁺¹ nearest
    # ancestors (ancestor[i]: the 2ᵏ⁺¹-th ancestor, n past the root)
    ancestor = parent[parent]
    depth = np.zeros(n, np.int64)
    for i in range(n):
        p = model.joint_parent[i]
        depth[i] = 1 if p < 0 else depth[p] + 1
    jumps, reach = [], 2
    while reach < depth.max(initial=0):
        jumps.append(ancestor.copy())
        ancestor = ancestor[ancestor]
        reach *= 2
    # x = (q, q̇, q̈, V̇₀, 1) -> the floats (0, θ_λ, 1, θ_λ, 0, θ, 1, θ) of every joint, then
    # the rates R: θ = q Sᵀ + offset, θ̇ = q̇ Sᵀ, θ̈ = q̈ Sᵀ (θ_λ = 0 for the root),
    # R[n] = (0, Ṽ̇₀) (floats 2k and 2k + 1 of y are the parts of its complex entry k)
    theta = np.zeros((nq + 1, m))  # θ = (q, 1) theta
    theta[:nq, :n] = model.coordinate_matrix.T
    theta[nq, :n] = model.joint_offset
    theta_parent = theta[:, parent]
    theta_parent[:, parent == n] = 0.0
    rows = 3 * nq + 7
    blocks = np.zeros((rows, m, 8))
    q_rows = [*range(nq), rows - 1]
    for column in (1, 3):
        blocks[q_rows, :, column] = theta_parent
        blocks[q_rows, :, column + 4] = theta
    blocks[-1, :, 2] = blocks[-1, :, 6] = 1.0
    rates = np.zeros((rows, 2, m, 6))
    rates[nq : 2 * nq, 0, :n] = model.coordinate_matrix.T[:, :, None]
    rates[2 * nq : 3 * nq, 1, :n] = model.coordinate_matrix.T[:, :, None]
    rates[3 * nq + SWAP, 1, n, np.arange(6)] = 1.0
    state_map = np.hstack([blocks.reshape(rows, 8 * m), rates.reshape(rows, 12 * m)])
    A = ancestry(model).astype(float)
    # S̃ᵢ = Π Pᵢ ξᵢ: entries (SWAP[r], 5) (ξ = (0, e_z)) or (SWAP[r], 2) (ξ = (e_z, 0)) of Pᵢ
    column = np.where(am.revolute, 5, 2)
    twist_entries = (36 * np.arange(n)[:, None] + 6 * SWAP + column[:, None]).ravel()
    twist_entries = np.append(twist_entries, 36 * n + 7 * np.arange(6)).reshape(m, 6)
    e = np.eye(6)
    # Π ad_{ΠṼ} ΠX̃ = Σ_ab Ṽ_a X̃_b ad_table[6 a + b]: only the products (a, b) of its
    # nonzero rows are formed, gathered from the rows of _Work.vectors (Ṽ^s of joint i at
    # row 2 m + n + i, X̃ = S̃ᵢ θ̇ᵢ at row i)
    ad_table = np.stack([ad(e[a])[SWAP][:, b] for a in SWAP for b in SWAP])
    ad_pairs = np.flatnonzero(ad_table.any(axis=1))
    first, second = np.divmod(ad_pairs, 6)
    joint_rows = 6 * np.arange(n)[:, None]
    ad_entries = np.stack(
        [(6 * (2 * m + n) + joint_rows + first).ravel(), (joint_rows + second).ravel()]
    )
    # F̃ = force [Ṽ; Ṽ̇; (Ṽ_a Ṽ_b)] with the products of the body twist's entries a ≤ b that
    # the gyroscopic term −adᵀ_V M V reads (ṼṼᵀ is symmetric: its (a, b) and (b, a) columns
    # are added)
    quadratic = np.zeros((n, 6, 6, 6))
    for i in range(n):
        M = am.M[i]
        Q = np.stack([-ad(e[a]).T @ M @ e[b] for a in SWAP for b in SWAP], axis=1)
        quadratic[i] = Q[SWAP].reshape(6, 6, 6)
    quadratic = quadratic + quadratic.transpose(0, 1, 3, 2)
    upper_a, upper_b = np.triu_indices(6)
    quadratic = quadratic[:, :, upper_a, upper_b]
    kept = np.flatnonzero(quadratic.any(axis=(0, 1)))
    diagonal = upper_a[kept] == upper_b[kept]
    quadratic[:, :, kept[diagonal]] *= 0.5
    k = len(kept)
    force = np.zeros((n, 6, 12 + k))
    for i in range(n):
        force[i, :, 6:12] = am.M[i][SWAP][:, SWAP]
    force[:, :, 12:] = quadratic[:, :, kept]
    # z's factors in the body twists Ṽ, Ṽ̇ (n, 12) and a 1 after them (entry 12 n): Ṽ and Ṽ̇
    # times 1, then the pairs (a, b)
    body_rows = 12 * np.arange(n)[:, None]
    z_entries = np.stack(
        [
            np.hstack([body_rows + np.arange(12), body_rows + upper_a[kept]]).ravel(),
            np.hstack([np.full((n, 12), 12 * n), body_rows + upper_b[kept]]).ravel(),
        ]
    )
    result = SmallModel(
        nq=nq,
        n=n,
        state_map=state_map,
        pair=pair,
        jumps=tuple(jumps),
        twist_entries=np.stack([twist_entries, twist_entries]),
        pair_entries=np.stack(
            [
                (8 * np.arange(m)[:, None, None] + np.arange(4)[:, None] + 0 * np.arange(4)),
                (8 * np.arange(m)[:, None, None] + 4 + 0 * np.arange(4)[:, None] + np.arange(4)),
            ]
        ).reshape(2, 16 * m),
        ancestry=A,
        descent=np.hstack([A.T, np.ones((n, 1)), A.T]),
        descent_joints=A.T.copy(),
        ad_table=ad_table[ad_pairs].copy(),
        ad_entries=ad_entries,
        force=force,
        z_entries=z_entries,
        coordinate_ancestry=(A[:, :, None] * model.coordinate_matrix[:, None, :]).reshape(
            n * n, nq
        ),
        position_map=state_map[[*range(nq), rows - 1], : 8 * m].copy(),
        inertia=am.M[:, SWAP][:, :, SWAP].copy(),
        joint_twist_entries=twist_entries[:n].ravel().copy(),
        coordinate=None
        if n == nq and np.array_equal(model.coordinate_matrix, np.eye(n))
        else model.coordinate_matrix.copy(),
        ad_matrix=np.stack([ad(e[k])[SWAP][:, SWAP].ravel() for k in SWAP]),
        momentum_matrix=np.stack(
            [
                -np.stack([ad(e[k])[SWAP][:, SWAP][r] for k in SWAP], axis=1).ravel()
                for r in range(6)
            ]
        ),
    )
    key = id(model)
    _SMALL[key] = (weakref.ref(model, lambda _, key=key: _SMALL.pop(key, None)), result)
    return result


_ONE = np.ones(1)
_FLOAT64 = np.dtype(np.float64)


class _Work:
    """The arrays of one state's computation for a :class:`SmallModel`, with the views that
    the steps read and write bound once: making a view or a fresh array costs about as much
    as a small numpy call, and the few-call path is nothing but such calls (the Panda: one
    state 1.4 times as fast as with fresh arrays). One per thread and model
    (:func:`_work`); what the functions return is always a fresh array."""

    def __init__(self, sm: SmallModel) -> None:
        n, m, nq = sm.n, sm.n + 1, sm.nq
        # x = (q, q̇, q̈, V̇₀, 1) -> y: the bases' complex entries (turns), then the rates;
        # its parts written by slice assignment (which costs less than np.concatenate)
        self.x = np.empty(3 * nq + 7)
        self.x_q, self.x_qd, self.x_qdd = self.x[:nq], self.x[nq : 2 * nq], self.x[2 * nq : 3 * nq]
        self.x_base = self.x[3 * nq : 3 * nq + 6]
        self.x[-1] = 1.0
        self.finite = np.empty(3 * nq + 7, dtype=bool)
        self.no_acceleration = np.zeros(nq)
        self.y = np.empty(20 * m)
        self.y_bases = self.y[: 8 * m]
        self.turns = self.y.view(np.complex128)[0 : 4 * m : 2]
        self.rates = self.y[8 * m :].reshape(2, m, 6)
        # _pose_steps: the gathered bases (2, 16 m), their products (m, 1, 16), P¹ (m, 6, 6) and
        # per jump the ancestors' poses and the product
        self.bases = np.empty((2, 16 * m))
        self.parent_bases, self.joint_bases = self.bases
        self.products = np.empty((m, 1, 16))
        self.products_flat = self.products.reshape(16 * m)
        self.poses = [np.empty((m, 6, 6)) for _ in range(len(sm.jumps) + 1)]
        self.first_poses = self.poses[0].reshape(m, 1, 36)
        self.ancestor_poses = [np.empty((m, 6, 6)) for _ in sm.jumps]
        P = self.poses[-1]
        self.P_flat = P.reshape(36 * m)
        self.P_joints = P[:n]
        # _force_steps: S̃ twice (2, m, 6); the rows ``vectors`` (2 m + 3 n, 6): S̃ θ̇, S̃ θ̈ (the
        # root's: 0, Ṽ̇₀), the ad terms, Ṽ^s, Ṽ̇^s, so that S̃ ∘ R writes the first 2 m, the
        # rows summed for Ṽ̇^s are one block, and the ad terms' factors are one gather; its
        # gathered factors (2, k n) and products (n, k); z = [Ṽ; Ṽ̇; (Ṽ_a Ṽ_b)] (n, 12 + k', 1)
        # and its gathered factors (2, k' n); F̃, F̃^s; Y
        self.S = np.empty((2, m, 6))
        self.S_joints = self.S[0, :n]
        self.vectors = np.empty((2 * m + 3 * n, 6))
        self.vectors_flat = self.vectors.reshape(6 * (2 * m + 3 * n))
        self.S_rates = self.vectors[: 2 * m].reshape(2, m, 6)
        self.S_rate_joints = self.vectors[:n]
        self.accelerations = self.vectors[m : 2 * m + n]
        self.ad_terms = self.vectors[2 * m : 2 * m + n]
        self.X = self.vectors[2 * m + n :].reshape(2, n, 6)
        self.V, self.Vd = self.X
        self.X_joints = self.X.transpose(1, 0, 2)
        k = len(sm.ad_table)
        self.ad_factors = np.empty((2, n * k))
        self.ad_products = np.empty((n, k))
        self.ad_products_flat = self.ad_products.reshape(n * k)
        width = sm.force.shape[2]
        self.body_source = np.empty(12 * n + 1)
        self.body_source[-1] = 1.0
        self.body = self.body_source[: 12 * n].reshape(n, 2, 6)
        self.z = np.empty((n, width, 1))
        self.z_flat = self.z.reshape(n * width)
        self.z_factors = np.empty((2, n * width))
        self.F_body = np.empty((n, 6, 1))
        self.F = np.empty((n, 6, 1))
        self.F_rows = self.F.reshape(n, 6).T
        self.Y = np.empty((n, n))
        self.Y_flat = self.Y.reshape(n * n)
        # _twists_and_inertias and _mass_matrix: S̃ (n, 6), P M̃ and Ĩ = P M̃ Pᵀ (n, 6, 6), the
        # composites Ĩc (n, 6, 6), Fⱼ = Ĩcⱼ S̃ⱼ (n, 6, 1), S̃ Fᵀ and U (n, n)
        self.P_joints_T = self.P_joints.transpose(0, 2, 1)
        self.P_joints_flat = self.P_joints.reshape(36 * n)
        self.twists = np.empty((n, 6))
        self.twists_flat = self.twists.reshape(6 * n)
        self.twist_rows = self.twists.reshape(n, 1, 6)
        self.twist_columns = self.twists.reshape(n, 6, 1)
        self.P_inertia = np.empty((n, 6, 6))
        self.inertia = np.empty((n, 6, 6))
        self.inertia_flat = self.inertia.reshape(n, 36)
        self.composite = np.empty((n, 6, 6))
        self.composite_flat = self.composite.reshape(n, 36)
        self.F_columns = np.empty((n, 6, 1))
        self.F_columns_T = self.F_columns.reshape(n, 6).T
        self.SF = np.empty((n, n))
        self.U = np.empty((n, n))
        self.coriolis: _CoriolisWork | None = None
        """The Coriolis matrix's arrays, made on its first call (:func:`_coriolis_work`)."""
        # The steps bound to these arrays: the poses; the forces after them; for a state x,
        # y = x state_map and e^{iθ} = cos θ + i sin θ in place (per joint
        # (iθ_λ, 1 + iθ_λ, iθ, 1 + iθ) as complex numbers), then the poses and the forces
        self.pose_steps = _pose_steps(sm, self)
        self.force_steps = _force_steps(sm, self)
        self.state_steps = [
            partial(self.x.dot, sm.state_map, self.y),
            partial(np.exp, self.turns, self.turns),
            *self.pose_steps,
            *self.force_steps,
        ]


class _CoriolisWork:
    """The arrays of :func:`coriolis_matrix_one` beyond those of :class:`_Work` (made only
    for callers of the Coriolis matrix), with their views bound once."""

    def __init__(self, sm: SmallModel) -> None:
        n, nq = sm.n, sm.nq
        # x = (q, 1, q̇) and whether its entries are finite
        self.x = np.empty(2 * nq + 1)
        self.finite = np.empty(2 * nq + 1, dtype=bool)
        self.q_one = self.x[: nq + 1]
        self.qd = self.x[nq + 1 :]
        # S̃ θ̇ and V (n, 6); ad̃_V (n, 6, 6); [Ṡ, S̃] (n, 6, 2); per body
        # [Ĩ ad̃_V | Ĩ | h] (n, 78) and their composites; Bc (n, 6, 6); Ic [Ṡ, S̃], Bc S̃ (n, 6, 1),
        # S̃ᵀ Bc (n, 1, 6), F (n, 6); the products of twists with F, P and G (n, n)
        self.S_rate = np.empty((n, 6))
        self.V = np.empty((n, 6))
        self.V_columns = self.V.reshape(n, 6, 1)
        self.ad_V = np.empty((n, 6, 6))
        self.ad_V_flat = self.ad_V.reshape(n, 36)
        self.twist_pairs = np.empty((n, 6, 2))
        self.S_d_columns = self.twist_pairs[:, :, 0:1]
        self.S_d = self.twist_pairs[:, :, 0]
        self.S_copy = self.twist_pairs[:, :, 1]
        self.body_terms = np.empty((n, 78))
        self.I_ad_body = self.body_terms[:, :36].reshape(n, 6, 6)
        self.I_body = self.body_terms[:, 36:72]
        self.h_body = self.body_terms[:, 72:].reshape(n, 6, 1)
        self.body_composites = np.empty((n, 78))
        self.I_ad = self.body_composites[:, :36].reshape(n, 6, 6)
        self.I_ad_T = self.I_ad.transpose(0, 2, 1)
        self.Ic = self.body_composites[:, 36:72].reshape(n, 6, 6)
        self.hc = self.body_composites[:, 72:]
        self.Bc = np.empty((n, 6, 6))
        self.Bc_flat = self.Bc.reshape(n, 36)
        self.IcS = np.empty((n, 6, 2))
        self.IcS_d = self.IcS[:, :, 0]
        self.IcS_rows = self.IcS[:, :, 1].T
        self.BcS = np.empty((n, 6, 1))
        self.BcS_flat = self.BcS.reshape(n, 6)
        self.G = np.empty((n, 1, 6))
        self.G_rows = self.G.reshape(n, 6).T
        self.F = np.empty((n, 6))
        self.F_rows = self.F.T
        self.U = np.empty((n, n))
        self.W_P = np.empty((n, n))
        self.W_G = np.empty((n, n))


def _work(sm: SmallModel) -> _Work:
    """This thread's :class:`_Work` for ``sm`` (made on first use)."""
    work = getattr(sm.per_thread, "work", None)
    if work is None:
        work = sm.per_thread.work = _Work(sm)
    return work


def _coriolis_work(sm: SmallModel, w: _Work) -> _CoriolisWork:
    """The :class:`_CoriolisWork` that goes with ``w`` (made on first use)."""
    if w.coriolis is None:
        w.coriolis = _CoriolisWork(sm)
    return w.coriolis


def inverse_dynamics_one(
    model: Model, q: object, qd: object, qdd: object, base_acceleration: Array
) -> Array | None:
    """τ (nq,) for one state q, qd, qdd: float64 arrays (nq,), and V̇₀ (6,). None when the
    state is not that or an entry is not finite: the caller's batch_states then converts it
    or names the bad entry."""
    sm = small_model(model)
    if not _is_one_state(sm, q, qd, qdd):
        return None
    w = _work(sm)
    if not _state_forces(w, q, qd, qdd, base_acceleration):  # type: ignore[arg-type]
        return None
    # τ_q = Σ_ij A_ij S_ik Y_ij
    return w.Y_flat.dot(sm.coordinate_ancestry)


def _is_one_state(sm: SmallModel, q: object, qd: object, qdd: object) -> bool:
    """Whether q, qd, qdd are float64 arrays (nq,): a state of the few-call paths."""
    one = (sm.nq,)
    return (
        type(q) is type(qd) is type(qdd) is np.ndarray
        and q.shape == qd.shape == qdd.shape == one  # type: ignore[attr-defined]
        # (numpy's own float64 dtype object first: an identity costs less than ==)
        and (
            q.dtype is qd.dtype is qdd.dtype is _FLOAT64  # type: ignore[attr-defined]
            or q.dtype == qd.dtype == qdd.dtype == _FLOAT64  # type: ignore[attr-defined]
        )
    )


def _state_forces(w: _Work, q: Array, qd: Array, qdd: Array, base_acceleration: Array) -> bool:
    """Y (``w.Y``, see :func:`_force_steps`) at the state q, qd, qdd (nq,) and V̇₀ (6,), the
    poses in ``w`` with it; False (and nothing computed) when an entry is not finite."""
    w.x_q[...] = q
    w.x_qd[...] = qd
    w.x_qdd[...] = qdd
    w.x_base[...] = base_acceleration
    x = w.x
    if np.count_nonzero(np.isfinite(x, w.finite)) < len(x):
        return False
    for step in w.state_steps:
        step()
    return True


def joint_forces_small(
    model: Model, theta: Array, theta_d: Array, theta_dd: Array, base_acceleration: Array
) -> Array:
    """τ (n,) of every moving joint for one state theta, theta_d, theta_dd (n,) and V̇₀ (6,)."""
    sm = small_model(model)
    n = sm.n
    # θ_λ(i) from θ (0 for the root), then the bases and rates of inverse_dynamics_one
    theta_parent = np.append(theta, 0.0)[model.joint_parent]
    theta_parent[model.joint_parent < 0] = 0.0
    bases = np.zeros((n + 1, 2, 4))
    bases[:, :, 0], bases[:, :, 2] = 1.0, 1.0
    for who, angle in enumerate((theta_parent, theta)):
        bases[:n, who] = np.stack([np.cos(angle), np.sin(angle), np.ones(n), angle], axis=-1)
    rates = np.zeros((2, n + 1, 6))
    rates[0, :n], rates[1, :n] = theta_d[:, None], theta_dd[:, None]
    rates[1, n] = np.asarray(base_acceleration, float)[SWAP]
    w = _work(sm)
    np.concatenate([bases.ravel(), rates.ravel()], out=w.y)
    for step in w.pose_steps + w.force_steps:
        step()
    return (sm.ancestry * w.Y).sum(axis=1)


def mass_matrix_one(model: Model, q: object) -> Array | None:
    """M (nq, nq) for one state q, a float64 array (nq,); None when q is not that or an
    entry is not finite (the caller's batch_states then converts it or names the entry).

    The same quantity as the batched CRBA (Property 2 with composite inertias), with sums
    over the ancestry as matrix products, in the root frame: Ĩᵢ = Pᵢ M̃ᵢ Pᵢᵀ (the body
    inertias, in the swapped rows of this module), Ĩcᵢ = Σ_k A_ik Ĩ_k, Fⱼ = Ĩcⱼ S̃ⱼ,
    U_ij = A_ij S̃ᵢᵀ Fⱼ and M_θ = U + Uᵀ − diag(U), M_q = Sᵀ M_θ S."""
    sm = small_model(model)
    if not (type(q) is np.ndarray and q.shape == (sm.nq,) and q.dtype == np.float64):
        return None
    if np.count_nonzero(np.isfinite(q)) < sm.nq:  # type: ignore[arg-type]
        return None
    w = _work(sm)
    _poses_at(sm, w, np.concatenate((q, _ONE)))  # type: ignore[arg-type]
    return _mass_matrix(sm, w)


def bias_and_mass_matrix_one(
    model: Model, q: object, qd: object, base_acceleration: Array
) -> tuple[Array, Array] | None:
    """(τ(q, q̇, 0) (nq,), M(q) (nq, nq)) for one state q, qd, float64 arrays (nq,), and V̇₀
    (6,), the two terms of forward dynamics, on one set of poses; each equal to the bit to
    :func:`inverse_dynamics_one` at q̈ = 0 and :func:`mass_matrix_one`. None as they."""
    sm = small_model(model)
    if not _is_one_state(sm, q, qd, qd):
        return None
    w = _work(sm)
    if not _state_forces(w, q, qd, w.no_acceleration, base_acceleration):  # type: ignore[arg-type]
        return None
    return w.Y_flat.dot(sm.coordinate_ancestry), _mass_matrix(sm, w)


def coriolis_matrix_one(model: Model, q: object, qd: object) -> Array | None:
    """C(q, q̇) (nq, nq) for one state q, qd, float64 arrays (nq,); None when the state is not
    that or an entry is not finite (the caller's batch_states then converts it or names it).

    The composite formulas of :mod:`urdfdyn.coriolis` with sums over the ancestry as matrix
    products, in the root frame (swapped rows): V = Aᵀ (S̃ θ̇), Ṡⱼ = ad̃_{Vⱼ} S̃ⱼ; per body
    Ĩ = P M̃ Pᵀ, İ = −(Ĩ ad̃_V + (Ĩ ad̃_V)ᵀ), h = Ĩ V, summed over each subtree (Ic, İc, hc);
    Bc = ½ (İc + X̃(hc)); Fⱼ = Icⱼ Ṡⱼ + Bcⱼ S̃ⱼ, Pⱼ = Icⱼ S̃ⱼ, Gⱼ = Bcⱼᵀ S̃ⱼ; for i carrying j
    C_ij = S̃ᵢ · Fⱼ and C_ji = Ṡᵢ · Pⱼ + S̃ᵢ · Gⱼ; C_q = Sᵀ C_θ S."""
    sm = small_model(model)
    if not _is_one_state(sm, q, qd, qd):
        return None
    n = sm.n
    w = _work(sm)
    c = _coriolis_work(sm, w)
    x = np.concatenate((q, _ONE, qd), out=c.x)  # type: ignore[arg-type]
    if np.count_nonzero(np.isfinite(x, c.finite)) < len(x):
        return None
    _poses_at(sm, w, c.q_one)
    S, inertia = _twists_and_inertias(sm, w)
    theta_d = c.qd if sm.coordinate is None else sm.coordinate.dot(c.qd)
    # body twists V = Aᵀ (S̃ θ̇), their ad̃ and Ṡⱼ = ad̃_{Vⱼ} S̃ⱼ
    np.multiply(S, theta_d.reshape(n, 1), c.S_rate)
    sm.descent_joints.dot(c.S_rate, c.V)
    c.V.dot(sm.ad_matrix, c.ad_V_flat)
    np.matmul(c.ad_V, w.twist_columns, c.S_d_columns)
    np.copyto(c.S_copy, S)
    # per body Ĩ, Ĩ ad̃_V, h = Ĩ V, then their sums over each subtree
    np.matmul(inertia, c.ad_V, c.I_ad_body)
    np.copyto(c.I_body, w.inertia_flat)
    np.matmul(inertia, c.V_columns, c.h_body)
    sm.ancestry.dot(c.body_terms, c.body_composites)
    # Bc = ½ (İc + X̃(hc)), İc = −(Ic ad + (Ic ad)ᵀ) summed
    c.hc.dot(sm.momentum_matrix, c.Bc_flat)
    Bc = c.Bc
    np.subtract(Bc, c.I_ad, Bc)
    np.subtract(Bc, c.I_ad_T, Bc)
    np.multiply(Bc, 0.5, Bc)
    # F = Ic Ṡ + Bc S̃, P = Ic S̃, G = Bcᵀ S̃
    np.matmul(c.Ic, c.twist_pairs, c.IcS)
    np.matmul(Bc, w.twist_columns, c.BcS)
    np.add(c.IcS_d, c.BcS_flat, c.F)
    np.matmul(w.twist_rows, Bc, c.G)
    # U_ij = S̃ᵢ · Fⱼ (C_ij), W_ij = Ṡᵢ · Pⱼ + S̃ᵢ · Gⱼ (C_ji), for i carrying j
    S.dot(c.F_rows, c.U)
    U = np.multiply(sm.ancestry, c.U, c.U)
    c.S_d.dot(c.IcS_rows, c.W_P)
    S.dot(c.G_rows, c.W_G)
    np.add(c.W_P, c.W_G, c.W_P)
    W = np.multiply(sm.ancestry, c.W_P, c.W_P)
    C = U + W.T
    C.reshape(n * n)[:: n + 1] -= U.reshape(n * n)[:: n + 1]
    if sm.coordinate is None:
        return C
    return sm.coordinate.T.dot(C).dot(sm.coordinate)


def _mass_matrix(sm: SmallModel, w: _Work) -> Array:
    """M_q (nq, nq) from the poses in ``w`` (see :func:`mass_matrix_one`); a fresh array."""
    n = sm.n
    S, _ = _twists_and_inertias(sm, w)
    # the composites: a sum over each subtree; Fⱼ = Ĩcⱼ S̃ⱼ and U_ij = A_ij S̃ᵢᵀ Fⱼ (i carrying j)
    sm.ancestry.dot(w.inertia_flat, w.composite_flat)
    np.matmul(w.composite, w.twist_columns, w.F_columns)
    S.dot(w.F_columns_T, w.SF)
    U = np.multiply(sm.ancestry, w.SF, w.U)
    # M_θ = U + Uᵀ − diag(U): the diagonal of U + Uᵀ is 2 U_ii, halved exactly
    M = U + U.T
    M.reshape(n * n)[:: n + 1] *= 0.5
    if sm.coordinate is None:
        return M
    # M_q = Sᵀ M_θ S, symmetric to the bit
    M = sm.coordinate.T.dot(M).dot(sm.coordinate)
    return 0.5 * (M + M.T)


def _twists_and_inertias(sm: SmallModel, w: _Work) -> tuple[Array, Array]:
    """S̃ (n, 6) the joint twists and Ĩ = P M̃ Pᵀ (n, 6, 6) the body inertias in the root frame
    (swapped rows), from the poses in ``w``; the arrays are ``w``'s."""
    w.P_joints_flat.take(sm.joint_twist_entries, out=w.twists_flat, mode="wrap")
    np.matmul(w.P_joints, sm.inertia, w.P_inertia)
    np.matmul(w.P_inertia, w.P_joints_T, w.inertia)
    return w.twists, w.inertia


def _poses_at(sm: SmallModel, w: _Work, q_one: Array) -> None:
    """The poses of :func:`_pose_steps` in ``w`` at q_one = (q, 1) (nq + 1,): the bases
    (cos θ, sin θ, 1, θ) of every joint and its parent from q alone."""
    q_one.dot(sm.position_map, w.y_bases)
    np.exp(w.turns, w.turns)
    for step in w.pose_steps:
        step()


def _pose_steps(sm: SmallModel, w: _Work) -> list[Callable[[], object]]:
    """The steps, bound to ``w``'s arrays, that write Pᵢ = Ad_{g_{0i}} (m, 6, 6), in the
    swapped rows, to ``w.poses[-1]`` from the bases in ``w.y`` (the first 8 m floats, after
    e^{iθ}: (cos θ, sin θ, 1, θ) of the parent and of the joint). (``take`` into an ``out``
    with mode "wrap": "raise" would buffer it; the indices are in range.)"""
    steps: list[Callable[[], object]] = [
        # b_k(θ_λ(i)) b_l(θᵢ) (m, 1, 16) and P¹ᵢ = Ad_{g_{λ(λ(i)),i}} from them
        partial(w.y.take, sm.pair_entries, None, w.bases, "wrap"),
        partial(np.multiply, w.parent_bases, w.joint_bases, w.products_flat),
        partial(np.matmul, w.products, sm.pair, w.first_poses),
    ]
    # Pᵢ = Ad_{g_{0i}} = P_λ(i) Ad_{g_{λ(i),i}}, by doubling over the ancestry
    for k, ancestor in enumerate(sm.jumps):
        steps.append(partial(w.poses[k].take, ancestor, 0, w.ancestor_poses[k], "wrap"))
        steps.append(partial(np.matmul, w.ancestor_poses[k], w.poses[k], w.poses[k + 1]))
    return steps


def _force_steps(sm: SmallModel, w: _Work) -> list[Callable[[], object]]:
    """The steps, bound to ``w``'s arrays, that write Y (n, n), Y_ij = S̃ᵢᵀ F̃^s_j
    (τᵢ = Σ_j A_ij Y_ij), to ``w.Y`` from the poses and the rates R (2, m, 6) of
    :class:`SmallModel` in ``w``."""
    return [
        # S̃ᵢ = Π Pᵢ ξᵢ, a column of Pᵢ (1 for the root); S̃ θ̇ and S̃ θ̈ ((0, Ṽ̇₀) for the root)
        partial(w.P_flat.take, sm.twist_entries, None, w.S, "wrap"),
        partial(np.multiply, w.S, w.rates, w.S_rates),
        # Ṽ^s = Aᵀ (S̃ θ̇)
        partial(sm.descent_joints.dot, w.S_rate_joints, w.V),
        # the ad terms ad_{V^s} S̃ θ̇ from the products of the entries of Ṽ^s and S̃ θ̇ they read
        partial(w.vectors_flat.take, sm.ad_entries, None, w.ad_factors, "wrap"),
        partial(np.multiply, w.ad_factors[0], w.ad_factors[1], w.ad_products_flat),
        partial(w.ad_products.dot, sm.ad_table, w.ad_terms),
        # Ṽ̇^s = Aᵀ (S̃ θ̈ + ad_{V^s} S̃ θ̇) + Ṽ̇₀
        partial(sm.descent.dot, w.accelerations, w.Vd),
        # the body twists Ṽᵀ = Ṽ^sᵀ P (and Ṽ̇), then z = [Ṽ; Ṽ̇; (Ṽ_a Ṽ_b)] as products of
        # their entries (Ṽ and Ṽ̇ times 1)
        partial(np.matmul, w.X_joints, w.P_joints, w.body),
        partial(w.body_source.take, sm.z_entries, None, w.z_factors, "wrap"),
        partial(np.multiply, w.z_factors[0], w.z_factors[1], w.z_flat),
        # F̃ = force z; F̃^s = P F̃; Y_ij = S̃ᵢᵀ F̃^s_j (τᵢ = Σ_j A_ij Y_ij: F̃^s carried to
        # every ancestor)
        partial(np.matmul, sm.force, w.z, w.F_body),
        partial(np.matmul, w.P_joints, w.F_body, w.F),
        partial(w.S_joints.dot, w.F_rows, w.Y),
    ]

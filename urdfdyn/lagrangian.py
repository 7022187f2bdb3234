"""The Lagrangian view (SPEC §5): mass matrix, its derivative, Christoffel symbols, Coriolis
matrix and energies, computed in the root (spatial) frame.

With g_{0i} the pose of joint frame C_i, the spatial joint twists Sᵢ = Ad_{g_{0i}} ξᵢ and the
composite spatial inertias Icᵢ = Σ_{l in subtree(i)} Ad⁻ᵀ_{g_{0l}} M_l Ad⁻¹_{g_{0l}}
(accumulated from the leaves) give Property 2 as

    M_ij = Sᵢᵀ Ic_j S_j          for i = j or i an ancestor of j (zero between branches),

and its derivative follows from ∂Sᵢ/∂θ_k = [S_k, Sᵢ] and ∂M^s_l/∂θ_k = −ad_{S_k}ᵀ M^s_l −
M^s_l ad_{S_k} (k carrying i, resp. l): for i carrying j,

    ∂M_ij/∂θ_k = [Sᵢ, S_k]ᵀ Ic_j S_j                          (k after i, k carrying j)
               + [Sᵢ, S_k]ᵀ Ic_k S_j + Sᵢᵀ Ic_k [S_j, S_k]     (k strictly below j)

and zero otherwise — analytic, no finite differences. All of it is in joint space (θ, n
joints) and mapped to coordinates q by the coupling S: M_q = Sᵀ M S, ∂M_q/∂q = Sᵀ(∂M/∂θ S)S.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .coriolis import coriolis_matrix_chunked, mass_matrix_chunked, root_frame_mass_matrix_pays
from .dynamics import GRAVITY, batch_states, inverse_dynamics
from .fast_crba import mass_matrix_aligned
from .fast_kinematics import potential_energy_batch
from .fast_small import coriolis_matrix_one, mass_matrix_one
from .kinematics import ancestry, forward_pass, joint_poses, spatial_joint_twists
from .model import Model
from .spatial import adjoint, bracket, first_moment, inverse

Array = NDArray[np.float64]


def _spatial_terms(model: Model, q: Array) -> tuple[Array, Array]:
    """S (..., n, 6) spatial joint twists and Ic (..., n, 6, 6) composite spatial inertias."""
    g0 = joint_poses(model, q)
    S = spatial_joint_twists(model, g0)
    X = adjoint(inverse(g0))  # Ad_{g_{0i}⁻¹}
    # M^s_i = Ad_{g_{0i}⁻¹}ᵀ Mᵢ Ad_{g_{0i}⁻¹}: each body's inertia in the root frame.
    Ic = np.swapaxes(X, -1, -2) @ model.body_inertia @ X
    # Composite inertias, from the leaves inward: Ic_λ(i) += Icᵢ.
    for i in reversed(range(model.n_joints)):
        p = model.joint_parent[i]
        if p >= 0:
            Ic[..., p, :, :] += Ic[..., i, :, :]
    return S, Ic


def mass_matrix(model: Model, q: ArrayLike) -> Array:
    """M(q) (..., nq, nq), symmetric positive definite, by Property 2 with composite
    inertias: O(n²) per sample, zero blocks between branches of the tree.

    Computed by the composite-rigid-body algorithm in the aligned joint frames, chunk by
    chunk (:mod:`urdfdyn.fast_crba`), or on long chains from root-frame pair products
    (:func:`urdfdyn.coriolis.mass_matrix_chunked`); one state (shape (nq,)) takes a
    low-latency path in the root frame (:func:`urdfdyn.fast_small.mass_matrix_one`) that
    agrees with it to rounding. :func:`_mass_matrix_property2` is the same quantity in the
    root frame, kept as the reference."""
    M = mass_matrix_one(model, q)
    if M is not None:
        return M
    (q,) = batch_states(model, q=q)
    if q.ndim == 1:
        # a converted one state (lists, other dtypes): the small path
        return mass_matrix_one(model, q)  # type: ignore[return-value]
    shape = q.shape
    n_samples = int(np.prod(shape[:-1], dtype=np.int64))
    q_flat = np.reshape(q, (n_samples, model.nq))
    if root_frame_mass_matrix_pays(model):
        # long chains: root-frame pairs Sᵢ · Icⱼ Sⱼ, samples first (urdfdyn.coriolis)
        M = mass_matrix_chunked(model, q_flat)
    else:
        M = mass_matrix_aligned(model, q_flat)
    return M.reshape(*shape, model.nq)


def _mass_matrix_property2(model: Model, q: ArrayLike) -> Array:
    """M(q) (..., nq, nq) by Property 2 in the root frame, U_ij = Sᵢᵀ Ic_j S_j (the
    reference for :func:`mass_matrix`)."""
    (q,) = batch_states(model, q=q)
    S, Ic = _spatial_terms(model, q)
    carries = ancestry(model)
    # U_ij = Sᵢᵀ Ic_j S_j where i carries j; M = U + Uᵀ − diag(U).
    P = (Ic @ S[..., None])[..., 0]
    U = np.where(carries, S @ np.swapaxes(P, -1, -2), 0.0)
    M_theta = U + np.swapaxes(U, -1, -2) - U * np.eye(model.n_joints)
    C = model.coordinate_matrix
    return C.T @ M_theta @ C


def mass_matrix_derivative(model: Model, q: ArrayLike) -> Array:
    """dM (..., nq, nq, nq) with dM[..., i, j, k] = ∂M_ij/∂q_k (analytic)."""
    (q,) = batch_states(model, q=q)
    n = model.n_joints
    S, Ic = _spatial_terms(model, q)
    A = ancestry(model)  # A[a, b]: a carries b
    not_same = ~np.eye(n, dtype=bool)
    # Brackets B[i, k] = [Sᵢ, S_k]; P_j = Ic_j S_j; Q[k, j] = Ic_k S_j.
    B = bracket(S[..., :, None, :], S[..., None, :, :])
    P = (Ic @ S[..., None])[..., 0]
    Q = np.einsum("...kxy,...jy->...kjx", Ic, S)
    # Term 1: [Sᵢ, S_k]ᵀ Ic_j S_j, for i carrying k (k ≠ i) and k carrying j.
    T1 = np.einsum("...ikx,...jx->...ijk", B, P)
    mask1 = A[:, :, None] & A[:, None, :] & np.swapaxes(A, 0, 1)[None, :, :] & not_same[:, None, :]
    # Term 2: [Sᵢ, S_k]ᵀ Ic_k S_j + Sᵢᵀ Ic_k [S_j, S_k], for k strictly below j.
    T2a = np.einsum("...ikx,...kjx->...ijk", B, Q)
    T2 = T2a + np.swapaxes(T2a, -3, -2)
    mask2 = A[:, :, None] & (A & not_same)[None, :, :]
    # Only i carrying j was computed; the rest follows by symmetry of M.
    dU = np.where(mask1, T1, 0.0) + np.where(mask2, T2, 0.0)
    dM = dU + np.swapaxes(dU, -3, -2) - dU * np.eye(n)[:, :, None]
    C = model.coordinate_matrix
    return np.einsum("ia,jb,kc,...ijk->...abc", C, C, C, dM, optimize=True)


def christoffel_symbols(model: Model, q: ArrayLike) -> Array:
    """Γ (..., nq, nq, nq): Γ_ijk = ½ (∂M_ij/∂q_k + ∂M_ik/∂q_j − ∂M_kj/∂q_i)."""
    dM = mass_matrix_derivative(model, q)
    # dM[i, j, k] + dM[i, k, j] − dM[j, k, i]
    return 0.5 * (dM + np.swapaxes(dM, -1, -2) - np.moveaxis(dM, -1, -3))


def coriolis_matrix(model: Model, q: ArrayLike, qd: ArrayLike) -> Array:
    """C(q, qd) (..., nq, nq), C_ij = Σ_k Γ_ijk qd_k: the Christoffel Coriolis matrix, for
    which Ṁ − 2C is skew-symmetric (Pinocchio's ``computeCoriolisMatrix``).

    Computed in O(n²) per sample from composite inertias (:mod:`urdfdyn.coriolis`); equal to
    Γ·qd from :func:`christoffel_symbols` to rounding. One state (shapes (nq,)) takes a
    low-latency path with the same formulas in few numpy calls
    (:func:`urdfdyn.fast_small.coriolis_matrix_one`)."""
    C = coriolis_matrix_one(model, q, qd)
    if C is not None:
        return C
    q, qd = batch_states(model, q=q, qd=qd)
    if q.ndim == 1:
        # a converted one state (lists, other dtypes): the small path
        return coriolis_matrix_one(model, q, qd)  # type: ignore[return-value]
    batch, nq = q.shape[:-1], model.nq
    N = int(np.prod(batch))
    C = coriolis_matrix_chunked(model, q.reshape(N, nq), qd.reshape(N, nq))
    return C.reshape(*batch, model.nq, model.nq)


def kinetic_energy(model: Model, q: ArrayLike, qd: ArrayLike) -> Array:
    """T = ½ qdᵀ M(q) qd (...) for q, qd (..., nq).

    M qd is the inverse dynamics at zero velocity and zero gravity with qdd = qd (the
    Coriolis and gravity terms vanish there), so T takes one inverse-dynamics call, batched or
    one-state, and no M is formed. Equal to rounding to Σᵢ ½ Vᵢᵀ Mᵢ Vᵢ over the body twists
    (:func:`kinetic_energy_of_bodies`)."""
    q, qd = batch_states(model, q=q, qd=qd)
    M_qd = inverse_dynamics(model, q, np.zeros_like(qd), qd, gravity=_NO_GRAVITY)
    return 0.5 * np.sum(qd * M_qd, axis=-1)


_NO_GRAVITY = np.zeros(3)


def kinetic_energy_of_bodies(model: Model, q: ArrayLike, qd: ArrayLike) -> Array:
    """T = Σᵢ ½ Vᵢᵀ Mᵢ Vᵢ (...), from the body twists of the forward recursion (SPEC §3): the
    definition, which :func:`kinetic_energy` equals to rounding."""
    q, qd = batch_states(model, q=q, qd=qd)
    fp = forward_pass(model, model.joint_positions(q), model.joint_rates(qd))
    T = np.zeros(q.shape[:-1])
    for i in range(model.n_joints):
        T += 0.5 * np.sum(fp.V[i] * (model.body_inertia[i] @ fp.V[i][..., None])[..., 0], -1)
    return T


def potential_energy(model: Model, q: ArrayLike, gravity: ArrayLike = GRAVITY) -> Array:
    """V = Σᵢ mᵢ g hᵢ = −Σᵢ mᵢ gᵀ cᵢ (...), cᵢ the centre of mass of body i in the root frame
    (bodies of the fixed base excluded, as in Pinocchio)."""
    (q,) = batch_states(model, q=q)
    g = np.asarray(gravity, dtype=float)
    if q.ndim >= 2 and model.n_joints:
        # a batch: linear in the rows of the poses, chunk by chunk
        V = potential_energy_batch(model, q.reshape(-1, model.nq), g)
        return V.reshape(q.shape[:-1])
    mass = model.body_inertia[:, 0, 0]
    # The first moment m r of each body in its joint frame.
    moment = first_moment(model.body_inertia)
    g0 = joint_poses(model, q)
    moment_root = (g0[..., :3, :3] @ moment[:, :, None])[..., 0] + mass[:, None] * g0[
        ..., :3, 3
    ]
    return -np.sum(moment_root @ g, axis=-1)

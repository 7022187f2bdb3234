"""Kinematics of the POE model: poses, twists and Jacobians of every frame (SPEC §2, §3, §5).

States are batched like everywhere in urdfdyn: ``q`` (..., nq). Frames are named by link
(every link, moving or attached by fixed joints, has one). Conventions:

- a pose ``g_{0f}`` (..., 4, 4) is the frame's pose in the root link frame;
- the **spatial** Jacobian ``J^s`` (..., 6, nq) gives the frame's spatial twist
  ``V^s = (v_s, w)`` — the velocity of the point at the root origin, in root axes
  (Pinocchio's ``WORLD``);
- the **body** Jacobian ``J^b = Ad_{g_{0f}^-1} J^s`` gives its body twist ``V^b`` — the
  velocity of the frame origin in the frame's own axes (Pinocchio's ``LOCAL``).

The functions below are the plain products of 4 × 4 and 6 × 6 matrices, joint after joint;
for a batch (q of more than one axis) poses, Jacobians and frame motion take the chunked
rows of :mod:`urdfdyn.fast_kinematics`, equal to them to rounding.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from . import fast_kinematics
from .model import Model
from .spatial import Ad_inv_twist, adjoint, bracket, exp_twist, inverse

Array = NDArray[np.float64]


@dataclass(frozen=True)
class ForwardPass:
    """The forward (kinematic) recursion of SPEC §3 over the n moving joints, lists of n
    batched arrays: ``g[i]`` (..., 4, 4) = g_{λ(i),i}(θ_i); ``V[i]``, ``Vd[i]`` (..., 6) the
    body twist of C_i and its derivative."""

    g: list[Array]
    V: list[Array]
    Vd: list[Array]


def forward_pass(
    model: Model,
    theta: Array,
    theta_d: Array | None = None,
    theta_dd: Array | None = None,
    base_velocity: ArrayLike = (0.0,) * 6,
    base_acceleration: ArrayLike = (0.0,) * 6,
) -> ForwardPass:
    """Joint poses, body twists and their derivatives, i = 1..n (theta (..., n))."""
    xi, parent = model.joint_twist, model.joint_parent
    n, batch = model.n_joints, theta.shape[:-1]
    theta_d = np.zeros_like(theta) if theta_d is None else theta_d
    theta_dd = np.zeros_like(theta) if theta_dd is None else theta_dd
    V0 = np.broadcast_to(np.asarray(base_velocity, dtype=float), (*batch, 6))
    Vd0 = np.broadcast_to(np.asarray(base_acceleration, dtype=float), (*batch, 6))
    g: list[Array] = [V0] * n
    V: list[Array] = [V0] * n
    Vd: list[Array] = [Vd0] * n
    for i in range(n):
        p = parent[i]
        V_p, Vd_p = (V0, Vd0) if p < 0 else (V[p], Vd[p])
        xi_theta_d = xi[i] * theta_d[..., i, None]
        # g_{λ(i),i} = g_{λ(i),i}(0) exp(ξ̂ᵢ θᵢ)
        g[i] = model.joint_home[i] @ exp_twist(xi[i], theta[..., i])
        # Vᵢ = Ad_{g⁻¹} V_λ(i) + ξᵢ θ̇ᵢ
        V_carried = Ad_inv_twist(g[i], V_p)
        V[i] = V_carried + xi_theta_d
        # V̇ᵢ = ξᵢ θ̈ᵢ + Ad_{g⁻¹} V̇_λ(i) − ad_{ξᵢθ̇ᵢ} (Ad_{g⁻¹} V_λ(i))
        Vd[i] = xi[i] * theta_dd[..., i, None] + Ad_inv_twist(g[i], Vd_p)
        Vd[i] = Vd[i] - bracket(xi_theta_d, V_carried)
    return ForwardPass(g, V, Vd)


def _batch(model: Model, q: Array) -> Array | None:
    """q as (N, nq) when it is a batch (..., nq) of more than one axis (the chunked paths of
    :mod:`urdfdyn.fast_kinematics`), else None (one state: the plain products below, a few
    dozen small calls)."""
    if q.ndim < 2 or q.shape[-1] != model.nq or model.n_joints == 0:
        return None
    return q.reshape(-1, model.nq)


def joint_poses(model: Model, q: ArrayLike) -> Array:
    """g_{0i} (..., n, 4, 4): pose of every moving joint frame C_i in the root frame,
    g_{0i} = g_{0λ(i)} g_{λ(i)i}(0) exp(ξ̂ᵢ θᵢ) (product of exponentials). A batch (q of
    more than one axis) is computed in the aligned frames, chunk by chunk
    (:func:`urdfdyn.fast_kinematics.joint_poses_batch`), equal to these products to rounding."""
    q = np.asarray(q, dtype=float)
    batch = _batch(model, q)
    if batch is not None:
        poses = fast_kinematics.joint_poses_batch(model, batch)
        return poses.reshape(*q.shape[:-1], model.n_joints, 4, 4)
    return _joint_poses_plain(model, q)


def _joint_poses_plain(model: Model, q: Array) -> Array:
    """:func:`joint_poses` as the product of 4 × 4 matrices, joint after joint."""
    theta = model.joint_positions(q)
    g0 = np.empty((*theta.shape[:-1], model.n_joints, 4, 4))
    for i in range(model.n_joints):
        g_local = model.joint_home[i] @ exp_twist(model.joint_twist[i], theta[..., i])
        p = model.joint_parent[i]
        g0[..., i, :, :] = g_local if p < 0 else g0[..., p, :, :] @ g_local
    return g0


def _frames(model: Model, frames: Sequence[str]) -> tuple[NDArray[np.int64], Array]:
    links = [model.link(f) for f in frames]
    body = np.array([link.body for link in links], dtype=np.int64)
    pose = np.array([link.pose for link in links]).reshape(len(links), 4, 4)
    return body, pose


def frame_poses(model: Model, q: ArrayLike, frames: Sequence[str]) -> Array:
    """g_{0f} (..., F, 4, 4): poses of the link frames ``frames`` in the root frame (a batch:
    only the joints carrying them, :func:`urdfdyn.fast_kinematics.frame_poses_batch`)."""
    q = np.asarray(q, dtype=float)
    body, h = _frames(model, frames)
    batch = _batch(model, q)
    if batch is not None:
        poses = fast_kinematics.frame_poses_batch(model, batch, body, h)
        return poses.reshape(*q.shape[:-1], len(body), 4, 4)
    g0 = _joint_poses_plain(model, q)
    # Frames on the fixed base (body -1) sit at their constant pose.
    g0_base = np.concatenate([g0, np.broadcast_to(np.eye(4), (*g0.shape[:-3], 1, 4, 4))], -3)
    return g0_base[..., body, :, :] @ h


def frame_pose(model: Model, q: ArrayLike, frame: str) -> Array:
    """g_{0f} (..., 4, 4): pose of the link frame ``frame`` in the root frame."""
    return frame_poses(model, q, [frame])[..., 0, :, :]


def spatial_joint_twists(model: Model, g0: Array) -> Array:
    """S (..., n, 6): every joint twist in the root frame, Sᵢ = Ad_{g_{0i}} ξᵢ."""
    return (adjoint(g0) @ model.joint_twist[..., None])[..., 0]


def ancestry(model: Model) -> NDArray[np.bool_]:
    """A (n, n) with A[j, i] true when joint j is i or an ancestor of i (j carries i)."""
    n = model.n_joints
    A = np.eye(n, dtype=bool)
    for i in range(n):
        p = model.joint_parent[i]
        if p >= 0:
            A[:, i] |= A[:, p]
    return A


def jacobians(
    model: Model, q: ArrayLike, frames: Sequence[str], *, body: bool = False
) -> Array:
    """J (..., F, 6, nq) of the link frames ``frames``: spatial J^s, or body J^b with
    ``body=True``. Column k of J^s is the spatial twist of the joints moved by coordinate k
    that carry the frame, zero for the others."""
    q = np.asarray(q, dtype=float)
    frame_body, offset = _frames(model, frames)
    batch = _batch(model, q)
    if batch is not None:
        # a batch: the twists of the joints carrying the frames, chunk by chunk
        J = fast_kinematics.jacobians_batch(model, batch, frame_body, offset, local=body)
        return J.reshape(*q.shape[:-1], len(frame_body), 6, model.nq)
    g0 = _joint_poses_plain(model, q)
    S = spatial_joint_twists(model, g0)  # (..., n, 6)
    carries = np.concatenate([ancestry(model), np.zeros((model.n_joints, 1), bool)], axis=1)
    mask = carries[:, frame_body].T  # (F, n): joint carries frame
    J_theta = np.swapaxes(S, -1, -2)[..., None, :, :] * mask[:, None, :]
    J = J_theta @ model.coordinate_matrix
    if body:
        J = adjoint(inverse(frame_poses(model, q, frames))) @ J
    return J


def spatial_jacobian(model: Model, q: ArrayLike, frame: str) -> Array:
    """J^s (..., 6, nq) of link frame ``frame``: V^s = J^s qd."""
    return jacobians(model, q, [frame])[..., 0, :, :]


def body_jacobian(model: Model, q: ArrayLike, frame: str) -> Array:
    """J^b = Ad_{g_{0f}^-1} J^s (..., 6, nq): maps qd to the body twist of ``frame``."""
    return jacobians(model, q, [frame], body=True)[..., 0, :, :]


def frame_velocity(model: Model, q: ArrayLike, qd: ArrayLike, frame: str) -> Array:
    """Body twist V^b (..., 6) of link frame ``frame``: J^b qd (a batch: the chunked body
    Jacobian of :mod:`urdfdyn.fast_kinematics`; one state: the forward recursion)."""
    q, qd = np.asarray(q, dtype=float), np.asarray(qd, dtype=float)
    if _batch(model, q) is not None and qd.shape == q.shape:
        return np.einsum("...ij,...j->...i", body_jacobian(model, q, frame), qd)
    return frame_acceleration(model, q, qd, np.zeros_like(qd), frame)[0]


def frame_acceleration(
    model: Model, q: ArrayLike, qd: ArrayLike, qdd: ArrayLike, frame: str
) -> tuple[Array, Array]:
    """(V^b, dV^b/dt) (..., 6) each: body twist of ``frame`` and its time derivative (the
    derivative of the body-twist coordinates; Pinocchio's ``LOCAL`` frame acceleration)."""
    q, qd, qdd = (np.asarray(a, dtype=float) for a in (q, qd, qdd))
    link = model.link(frame)
    body, h = link.body, link.pose
    if _batch(model, q) is not None and qd.shape == qdd.shape == q.shape:
        # a batch: the root-frame sums over the carrying joints (urdfdyn.fast_kinematics)
        flat = [x.reshape(-1, model.nq) for x in (q, qd, qdd)]
        V, Vd = fast_kinematics.frame_motion_batch(model, *flat, [body], h[None])
        return V.reshape(*q.shape[:-1], 6), Vd.reshape(*q.shape[:-1], 6)
    if body < 0:
        zero = np.zeros((*q.shape[:-1], 6))
        return zero, zero.copy()
    fp = forward_pass(
        model, model.joint_positions(q), model.joint_rates(qd), model.joint_rates(qdd)
    )
    # The frame is rigidly attached at h in C_body: V_f = Ad_{h⁻¹} V_body, likewise V̇.
    return Ad_inv_twist(h, fp.V[body]), Ad_inv_twist(h, fp.Vd[body])

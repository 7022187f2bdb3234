"""Spatial algebra on SE(3) and se(3), vectorized over leading batch axes (SPEC §1).

Conventions (Murray–Li–Sastry, same ordering as Pinocchio):

- a twist is ``xi = (v, w)``, linear part first, shape ``(..., 6)``;
- a wrench is ``F = (f, tau)``, force first, shape ``(..., 6)``;
- a rigid motion ``g = (R, p)`` is a homogeneous matrix, shape ``(..., 4, 4)``;
- ``Ad_g = [[R, p^ R], [0, R]]`` maps twists of the moved frame to the fixed frame.

Every function accepts any number of leading batch axes and broadcasts them.

>>> import numpy as np
>>> g = exp_twist(np.array([0., 0, 0, 0, 0, 1]), np.pi / 2)
>>> np.round(g[:3, :3] @ [1., 0, 0], 12).tolist()
[0.0, 1.0, 0.0]
>>> bool(np.allclose(compose(g, inverse(g)), np.eye(4)))
True
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

Array = NDArray[np.float64]


def hat(w: ArrayLike) -> Array:
    """Skew matrix of ``w`` (..., 3) -> (..., 3, 3), with ``hat(w) @ x == cross(w, x)``."""
    w = np.asarray(w, dtype=float)
    W = np.zeros((*w.shape[:-1], 3, 3))
    W[..., 0, 1], W[..., 0, 2] = -w[..., 2], w[..., 1]
    W[..., 1, 0], W[..., 1, 2] = w[..., 2], -w[..., 0]
    W[..., 2, 0], W[..., 2, 1] = -w[..., 1], w[..., 0]
    return W


def vee(W: ArrayLike) -> Array:
    """Inverse of :func:`hat` for a skew matrix (..., 3, 3) -> (..., 3)."""
    W = np.asarray(W, dtype=float)
    return np.stack([W[..., 2, 1], W[..., 0, 2], W[..., 1, 0]], axis=-1)


def twist_hat(xi: ArrayLike) -> Array:
    """``xi^ = [[w^, v], [0, 0]]`` in se(3): (..., 6) -> (..., 4, 4)."""
    xi = np.asarray(xi, dtype=float)
    X = np.zeros((*xi.shape[:-1], 4, 4))
    X[..., :3, :3] = hat(xi[..., 3:])
    X[..., :3, 3] = xi[..., :3]
    return X


def twist_vee(X: ArrayLike) -> Array:
    """Inverse of :func:`twist_hat`: (..., 4, 4) -> (..., 6)."""
    X = np.asarray(X, dtype=float)
    return np.concatenate([X[..., :3, 3], vee(X[..., :3, :3])], axis=-1)


def rotation_about(axis: ArrayLike, theta: ArrayLike) -> Array:
    """Rodrigues' formula ``exp(a^ theta)``: unit axis (..., 3), angle (...) -> (..., 3, 3)."""
    a = np.asarray(axis, dtype=float)
    theta = np.asarray(theta, dtype=float)[..., None, None]
    A = hat(a)
    return np.eye(3) + np.sin(theta) * A + (1.0 - np.cos(theta)) * (A @ A)


def exp_twist(xi: ArrayLike, theta: ArrayLike) -> Array:
    """``exp(xi^ theta)`` for a joint twist: (..., 6), (...) -> (..., 4, 4).

    Exact for revolute twists ``(v, w)`` with unit ``w`` and for prismatic ones ``(v, 0)``
    (MLS eq. 2.36): ``R = exp(w^ theta)``, ``p = (I - R)(w x v) + w w^T v theta``.
    """
    xi = np.asarray(xi, dtype=float)
    theta = np.asarray(theta, dtype=float)
    v, w = xi[..., :3], xi[..., 3:]
    shape = np.broadcast_shapes(xi.shape[:-1], theta.shape)
    g = np.zeros((*shape, 4, 4))
    g[..., 3, 3] = 1.0
    is_revolute = np.linalg.norm(w, axis=-1) > 0.5
    R = np.where(is_revolute[..., None, None], rotation_about(w, theta), np.eye(3))
    wv = np.cross(w, v)
    p_revolute = ((np.eye(3) - R) @ wv[..., None])[..., 0] + w * (
        np.sum(w * v, axis=-1) * theta
    )[..., None]
    p_prismatic = v * theta[..., None]
    g[..., :3, :3] = R
    g[..., :3, 3] = np.where(is_revolute[..., None], p_revolute, p_prismatic)
    return g


def pose(R: ArrayLike, p: ArrayLike) -> Array:
    """Homogeneous matrix from rotation (..., 3, 3) and translation (..., 3)."""
    R = np.asarray(R, dtype=float)
    p = np.asarray(p, dtype=float)
    shape = np.broadcast_shapes(R.shape[:-2], p.shape[:-1])
    g = np.zeros((*shape, 4, 4))
    g[..., :3, :3] = R
    g[..., :3, 3] = p
    g[..., 3, 3] = 1.0
    return g


def rpy_to_matrix(rpy: ArrayLike) -> Array:
    """URDF roll-pitch-yaw, ``R = Rz(yaw) Ry(pitch) Rx(roll)``: (..., 3) -> (..., 3, 3)."""
    rpy = np.asarray(rpy, dtype=float)
    e = np.eye(3)
    return (
        rotation_about(e[2], rpy[..., 2])
        @ rotation_about(e[1], rpy[..., 1])
        @ rotation_about(e[0], rpy[..., 0])
    )


def inverse(g: ArrayLike) -> Array:
    """``g^-1 = (R^T, -R^T p)``: (..., 4, 4) -> (..., 4, 4)."""
    g = np.asarray(g, dtype=float)
    Rt = np.swapaxes(g[..., :3, :3], -1, -2)
    return pose(Rt, -(Rt @ g[..., :3, 3:])[..., 0])


def compose(*gs: ArrayLike) -> Array:
    """Product ``g1 g2 ... gk`` of rigid motions (broadcast over batch axes)."""
    out = np.asarray(gs[0], dtype=float)
    for g in gs[1:]:
        out = out @ np.asarray(g, dtype=float)
    return out


def adjoint(g: ArrayLike) -> Array:
    """``Ad_g = [[R, p^ R], [0, R]]``: (..., 4, 4) -> (..., 6, 6)."""
    g = np.asarray(g, dtype=float)
    R, p = g[..., :3, :3], g[..., :3, 3]
    Ad = np.zeros((*g.shape[:-2], 6, 6))
    Ad[..., :3, :3] = R
    Ad[..., :3, 3:] = hat(p) @ R
    Ad[..., 3:, 3:] = R
    return Ad


def ad(xi: ArrayLike) -> Array:
    """``ad_xi = [[w^, v^], [0, w^]]`` (Lie bracket as a matrix): (..., 6) -> (..., 6, 6)."""
    xi = np.asarray(xi, dtype=float)
    W, V = hat(xi[..., 3:]), hat(xi[..., :3])
    out = np.zeros((*xi.shape[:-1], 6, 6))
    out[..., :3, :3] = W
    out[..., :3, 3:] = V
    out[..., 3:, 3:] = W
    return out


# --- The same operators applied to vectors, without forming 6x6 matrices (the recursions'
# --- hot path). Each equals the matrix form above; tests check that.


def Ad_inv_twist(g: Array, V: Array) -> Array:
    """``Ad_{g^-1} V = (R^T (v - p x w), R^T w)``: twist seen from the moved frame."""
    R, p = g[..., :3, :3], g[..., :3, 3]
    v, w = V[..., :3], V[..., 3:]
    Rt = np.swapaxes(R, -1, -2)
    return np.concatenate(
        [(Rt @ (v - np.cross(p, w))[..., None])[..., 0], (Rt @ w[..., None])[..., 0]], axis=-1
    )


def Ad_inv_T_wrench(g: Array, F: Array) -> Array:
    """``Ad_{g^-1}^T F = (R f, p x R f + R tau)``: a wrench of the moved frame seen from the
    fixed frame (used to carry a child's wrench to its parent)."""
    R, p = g[..., :3, :3], g[..., :3, 3]
    f = (R @ F[..., :3, None])[..., 0]
    tau = (R @ F[..., 3:, None])[..., 0]
    return np.concatenate([f, np.cross(p, f) + tau], axis=-1)


def bracket(xi1: Array, xi2: Array) -> Array:
    """``ad_{xi1} xi2 = [xi1, xi2] = (w1 x v2 + v1 x w2, w1 x w2)``."""
    v1, w1 = xi1[..., :3], xi1[..., 3:]
    v2, w2 = xi2[..., :3], xi2[..., 3:]
    return np.concatenate([np.cross(w1, v2) + np.cross(v1, w2), np.cross(w1, w2)], axis=-1)


def ad_T(V: Array, F: Array) -> Array:
    """``ad_V^T F = (-w x f, -v x f - w x tau)``: the coadjoint action on a wrench."""
    v, w = V[..., :3], V[..., 3:]
    f, tau = F[..., :3], F[..., 3:]
    return np.concatenate([-np.cross(w, f), -np.cross(v, f) - np.cross(w, tau)], axis=-1)


def first_moment(M: ArrayLike) -> Array:
    """h = m r (..., 3), the first moment of a spatial inertia M (..., 6, 6), read off its
    block m r̂ (r the centre of mass in M's frame).

    >>> first_moment(spatial_inertia(2.0, [0.0, 0.0, 3.0], np.eye(3))).tolist()
    [0.0, 0.0, 6.0]
    """
    M = np.asarray(M, dtype=float)
    return np.stack([M[..., 5, 1], M[..., 3, 2], M[..., 4, 0]], axis=-1)


def spatial_inertia(mass: ArrayLike, com: ArrayLike, inertia: ArrayLike) -> Array:
    """``M = [[m I, -m r^], [m r^, I_c - m r^ r^]]`` in a frame where the centre of mass is at
    ``com`` and ``inertia`` (3, 3) is about the centre of mass, in that frame's axes."""
    m = np.asarray(mass, dtype=float)[..., None, None]
    r = hat(com)
    M = np.zeros((*np.shape(mass), 6, 6))
    M[..., :3, :3] = m * np.eye(3)
    M[..., :3, 3:] = -m * r
    M[..., 3:, :3] = m * r
    M[..., 3:, 3:] = np.asarray(inertia, dtype=float) - m * (r @ r)
    return M


def inertia_in_frame(M: ArrayLike, g: ArrayLike) -> Array:
    """Spatial inertia ``M`` of a body in frame B, re-expressed in frame A, where ``g`` is the
    pose of B in A: ``M_A = Ad_{g^-1}^T M_B Ad_{g^-1}`` (SPEC §1, change of frame)."""
    Ad_g_inv = adjoint(inverse(g))
    return np.swapaxes(Ad_g_inv, -1, -2) @ np.asarray(M, dtype=float) @ Ad_g_inv

"""Poses, spatial joint twists, frame Jacobians and the potential energy of many states,
arranged for throughput.

The product of exponentials of :func:`urdfdyn.kinematics.joint_poses`,
g_{0i} = g_{0λ(i)} g_{λ(i),i}(0) exp(ξ̂ᵢ θᵢ), in the aligned joint frames C'ᵢ of
:mod:`urdfdyn.fast` (every joint axis is z: g_{0i} = g_{0λ(i)} Hᵢ Rz(θᵢ), or Tz(θᵢ) for a slide),
with the samples as columns:

- a pose g (4, 4) is stored as its first three rows, row-major, then the constant last row:
  16 rows over the batch, ``POSE_ROWS`` (so that a pose is 16 contiguous floats per sample
  when transposed back);
- a right factor g ↦ g K by a constant K (4, 4) is each of the three varying rows of g times
  K: one product of Kᵀ with the (3, 4, B) rows over the chunk. That is the home pose Hᵢ, the
  joint frame Cᵢ = C'ᵢ (Rᵢᵀ, 0) and a link frame's fixed offset;
- the joint's motion is then a planar rotation of the first two columns of R by cos θ, sin θ
  (from :func:`urdfdyn.fast.cos_sin`), or a slide p += θ R e_z: two or three vector
  operations on rows;
- what else is read off a pose is linear in its rows too: the potential energy
  V = −Σᵢ mᵢ gᵀ cᵢ, cᵢ = Rᵢ c'ᵢ + pᵢ, is one dot product of every joint's rows with constant
  weights; the spatial joint twist is Sᵢ = (pᵢ × ωᵢ, ωᵢ) with ωᵢ = Rᵢ e_z (a slide: (ωᵢ, 0));
- a frame's Jacobian columns, twist and acceleration are sums of these twists over the joints
  carrying it, in the root frame (V^s = Σ S θ̇, V̇^s = Σ (S θ̈ + [V^s_j, Sⱼ] θ̇)), taken to the
  frame's own axes at the end (Ad_{g⁻¹}); only the joints carrying a requested frame are
  computed.

Samples go in equal chunks of at most ``CHUNK`` (the rows of a chunk stay near the cache),
computed at one width that is a multiple of ``fast.LANES`` (:func:`fast.chunk_bounds`), so
that a sample's result does not depend on the batch it is in, to the bit. The results equal
:mod:`urdfdyn.kinematics`' plain products of 4 × 4 matrices to rounding; tests check that on
every robot.
"""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from itertools import pairwise
from weakref import WeakKeyDictionary

import numpy as np
from numpy.typing import ArrayLike, NDArray

from . import fast, spatial
from .model import Model

Array = NDArray[np.float64]

CHUNK = 1024
"""Most samples per chunk: a joint's step reads and writes 2 × 16 rows of this many floats (256
KiB), about the size of the L2 cache."""

POSE_ROWS = 16
"""Rows of a pose: g[0, 0..3], g[1, 0..3], g[2, 0..3] (the varying ones), then 0, 0, 0, 1."""

_COLUMN = {k: slice(k, 12, 4) for k in range(4)}
"""The rows of column k of a pose (R e_x, R e_y, R e_z, p): rows k, k + 4, k + 8."""


def times(K_T: Array, X: Array, out: Array) -> Array:
    """out = rows of g K for X the rows of poses g (…, 16, B) and K_T = Kᵀ (…, 4, 4) (a
    constant right factor): each of the three varying rows of g times K, as one (4, 4)
    product per row over the batch (a third of the multiply-adds of a (12, 12) one, and
    1.6 times as fast). Rows 12..15 of ``out`` are left as they are.

    >>> K = np.eye(4); K[:3, 3] = 1.0, 2.0, 3.0  # a translation
    >>> X = np.eye(4).reshape(16, 1); out = X.copy()
    >>> times(K.T, X, out)[[3, 7, 11], 0].tolist()
    [1.0, 2.0, 3.0]
    """
    shape = (*X.shape[:-2], 3, 4, X.shape[-1])
    np.matmul(K_T[..., None, :, :], X[..., :12, :].reshape(shape), out[..., :12, :].reshape(shape))
    return out


def cross_rows(a: Array, b: Array) -> Array:
    """a × b (…, 3, B) for vectors stored as 3 rows over the samples (…, 3, B), broadcast:
    each component a product pair of rows (np.cross moves the axis last and loops over
    triples: 5 times as slow here).

    >>> cross_rows(np.array([[1.0], [0.0], [0.0]]), np.array([[0.0], [1.0], [0.0]]))[:, 0]
    array([0., 0., 1.])
    """
    shape = np.broadcast_shapes(a.shape, b.shape)
    out, t = np.empty(shape), np.empty((*shape[:-2], shape[-1]))
    for i, (j, k) in enumerate(((1, 2), (2, 0), (0, 1))):
        np.multiply(a[..., j, :], b[..., k, :], out[..., i, :])
        np.multiply(a[..., k, :], b[..., j, :], t)
        np.subtract(out[..., i, :], t, out[..., i, :])
    return out


@dataclass(frozen=True)
class PoseModel:
    """Constants of the chunked poses (n moving joints).

    ``home_t`` (n, 4, 4): Hᵢᵀ, g_{0λ} ↦ g_{0λ} Hᵢ (:func:`times`); ``root_home`` (n, 12, 1):
    rows of Hᵢ itself (a root's g_{0λ} is 1); ``joint_frame_t`` (n, 4, 4): the right factor
    (Rᵢᵀ, 0)ᵀ from C'ᵢ to the joint frame Cᵢ; ``revolute``, ``parent`` (n,);
    ``first_moment`` (n, 4):
    (mᵢ c'ᵢ, mᵢ), the centre of mass c'ᵢ in C'ᵢ; ``ancestry`` (n, n) as floats, A[j, i] = 1
    when j is i or an ancestor of i."""

    home_t: Array
    root_home: Array
    joint_frame_t: Array
    revolute: NDArray[np.bool_]
    parent: NDArray[np.int64]
    first_moment: Array
    ancestry: Array


_POSES: WeakKeyDictionary[Model, PoseModel] = WeakKeyDictionary()


def pose_model(model: Model) -> PoseModel:
    """The constants of ``model`` for this module (computed once per model, then cached)."""
    if model in _POSES:
        return _POSES[model]
    from .kinematics import ancestry  # (kinematics dispatches its batches here)

    am = fast.aligned(model)
    n = model.n_joints
    root_home = am.H[:, :3, :].reshape(n, 12, 1).copy()
    # The first moment m c' of each body in C'ᵢ, from the inertia's block m ĉ (Adᵀ form).
    first_moment = np.zeros((n, 4))
    first_moment[:, 0:3] = spatial.first_moment(am.M)
    first_moment[:, 3] = am.M[:, 0, 0]
    result = PoseModel(
        home_t=np.swapaxes(am.H, -1, -2).copy(),
        root_home=root_home,
        joint_frame_t=_frame_factors(model, range(n), np.broadcast_to(np.eye(4), (n, 4, 4))),
        revolute=np.asarray(am.revolute, dtype=bool).reshape(n),
        parent=np.asarray(am.parent, dtype=np.int64).reshape(n),
        first_moment=first_moment,
        ancestry=ancestry(model).astype(float),
    )
    _POSES[model] = result
    return result


def pose_rows(pm: PoseModel, joints: NDArray[np.int64], theta: Array, X: Array) -> Array:
    """X (k, 16, B): the rows of g_{0i} in the aligned frames C'ᵢ of the joints ``joints``
    (k,) (increasing, with every ancestor of each), for their positions theta (k, B); X's
    rows 12..15 must hold 0, 0, 0, 1. Returns X."""
    k, B = theta.shape
    local = {int(i): r for r, i in enumerate(joints)}
    # cos θ and (sin θ, −sin θ) of the turns, on the rows lo..hi−1 that cover them
    c, s_j = np.empty((k, B)), np.empty((k, 2, B))
    lo, hi = fast.covering(pm.revolute[joints])
    fast.cos_sin(theta[lo:hi], c[lo:hi], s_j[lo:hi, 0])
    np.negative(s_j[lo:hi, 0], s_j[lo:hi, 1])
    turned = np.empty((3, 2, B))
    for r, i in enumerate(joints):
        p, g = pm.parent[i], X[r, :12]
        # g_{0λ} Hᵢ (Hᵢ itself below the root)
        if p < 0:
            np.copyto(g, pm.root_home[i])
        else:
            times(pm.home_t[i], X[local[int(p)]], X[r])
        if pm.revolute[i]:
            # · Rz(θ): (R e_x, R e_y) ← c (R e_x, R e_y) + s (R e_y, −R e_x)
            xy = g.reshape(3, 4, B)[:, 0:2]
            np.multiply(xy[:, ::-1], s_j[r], turned)
            np.multiply(xy, c[r], xy)
            np.add(xy, turned, xy)
        else:
            # · Tz(d): p ← p + d R e_z
            np.multiply(g[_COLUMN[2]], theta[r], turned[:, 0])
            np.add(g[_COLUMN[3]], turned[:, 0], g[_COLUMN[3]])
    return X


def carrying(model: Model, bodies: Sequence[int]) -> NDArray[np.int64]:
    """The joints (increasing) that carry any of the joint frames ``bodies`` (−1: none)."""
    pm = pose_model(model)
    wanted = [b for b in bodies if b >= 0]
    if not wanted:
        return np.zeros(0, dtype=np.int64)
    return np.flatnonzero(pm.ancestry[:, wanted].any(axis=1))


def _pose_rows_of(
    model: Model, q: Array, joints: NDArray[np.int64]
) -> Iterator[tuple[slice, Array]]:
    """(rows, X (k, 16, B)) chunk by chunk for q (N, nq): the aligned-frame pose rows of
    ``joints`` (k,) (θ = 0 past the chunk's samples), in one reused array (valid until the
    next chunk)."""
    pm = pose_model(model)
    N = q.shape[0]
    S, offset = model.coordinate_matrix[joints], model.joint_offset[joints, None]
    bounds, B = fast.chunk_bounds(N, CHUNK)
    X = np.zeros((len(joints), POSE_ROWS, B))
    X[:, 15] = 1.0
    theta = np.zeros((len(joints), B))
    for start, stop in pairwise(bounds):
        theta[:, : stop - start] = S @ q[start:stop].T + offset
        theta[:, stop - start :] = 0.0
        yield slice(start, stop), pose_rows(pm, joints, theta, X)


def joint_poses_batch(model: Model, q: Array) -> Array:
    """g_{0i} (N, n, 4, 4) of every joint frame Cᵢ for q (N, nq)."""
    pm, N, n = pose_model(model), q.shape[0], model.n_joints
    out = np.empty((N, n, 4, 4))
    flat = out.reshape(N, n, POSE_ROWS)
    Y: Array | None = None
    for rows, X in _pose_rows_of(model, q, np.arange(n)):
        if Y is None:
            # the products' rows, as wide as the chunks' (made once)
            Y = np.zeros_like(X)
            Y[:, 15] = 1.0
        times(pm.joint_frame_t, X, Y)
        flat[rows] = Y[..., : rows.stop - rows.start].transpose(2, 0, 1)
    return out


def _frame_factors(model: Model, body: Sequence[int], offset: Array) -> Array:
    """Kᵀ (F, 4, 4) of g_{0f} = g_{0C'} K for the frames with pose ``offset`` (F, 4, 4) in the
    joint frame of joint ``body`` (F,) (≥ 0): K = (R_bodyᵀ, 0) offset."""
    R = fast.aligned(model).R
    K = np.zeros((len(body), 4, 4))
    K[:, :3, :3] = np.swapaxes(R[list(body)], -1, -2)
    K[:, 3, 3] = 1.0
    return np.swapaxes(K @ offset, -1, -2).copy()


def frame_poses_batch(model: Model, q: Array, body: Sequence[int], offset: Array) -> Array:
    """g_{0f} (N, F, 4, 4) for q (N, nq) of the frames with pose ``offset`` (F, 4, 4) in the
    joint frame of joint ``body`` (F,) (−1: the root link frame)."""
    N, F = q.shape[0], len(body)
    out = np.empty((N, F, 4, 4))
    out[:] = offset  # the frames on the root link (the others are overwritten)
    fr = _Frames(model, body, offset)
    if not fr.moving or N == 0:
        return out
    flat = out.reshape(N, F, POSE_ROWS)
    for rows, X in _pose_rows_of(model, q, fr.joints):
        flat[rows, fr.moving] = fr.poses(X)[..., : rows.stop - rows.start].transpose(2, 0, 1)
    return out


def potential_energy_batch(model: Model, q: Array, gravity: ArrayLike) -> Array:
    """V (N,) = −Σᵢ mᵢ gᵀ cᵢ for q (N, nq): each body's term is linear in the rows of its
    pose, −mᵢ Σ_r g_r (R[r] c'ᵢ + p_r), one dot product of all rows with constant weights."""
    pm, N, n = pose_model(model), q.shape[0], model.n_joints
    g = np.asarray(gravity, dtype=float)
    # weight of row 4r + k of joint i: −g_r (m c')_k for k < 3, −g_r m for k = 3
    weights = np.zeros((n, POSE_ROWS))
    weights[:, :12] = -(g[None, :, None] * pm.first_moment[:, None, :]).reshape(n, 12)
    w = weights.reshape(1, n * POSE_ROWS)
    V = np.empty(N)
    for rows, X in _pose_rows_of(model, q, np.arange(n)):
        V[rows] = (w @ X.reshape(n * POSE_ROWS, X.shape[-1]))[0, : rows.stop - rows.start]
    return V


class _Frames:
    """The constants of a call for the frames with pose ``offset`` (F, 4, 4) in the joint
    frame of joint ``body`` (F,) (−1: on the root link): ``moving`` the frames that move,
    ``joints`` (k,) the joints carrying them, ``carry`` (F', k) whether each carries each
    moving frame and ``columns`` (F', nq, k) the same weighted by the coordinate matrix (the
    frame's Jacobian columns from the joint twists), ``ancestry`` (k, k) among the joints,
    ``revolute`` (k, 1, 1), ``factor_t`` (F', 4, 4) the right factors C'_body -> frame,
    ``source`` (F',) the row of each moving frame's body among ``joints``."""

    def __init__(self, model: Model, body: Sequence[int], offset: Array) -> None:
        pm = pose_model(model)
        self.moving = [f for f in range(len(body)) if body[f] >= 0]
        bodies = [body[f] for f in self.moving]
        self.joints = carrying(model, body)
        self.carry = pm.ancestry[self.joints][:, bodies].T.copy()
        S_coord = model.coordinate_matrix[self.joints]
        self.columns = self.carry[:, None, :] * S_coord.T[None, :, :]
        self.ancestry = pm.ancestry[np.ix_(self.joints, self.joints)]
        self.revolute = pm.revolute[self.joints, None, None]
        self.coordinate = S_coord
        self.factor_t = _frame_factors(model, bodies, offset[self.moving]) if bodies else None
        self.source = np.searchsorted(self.joints, bodies)

    def twists(self, X: Array) -> Array:
        """Sᵢ (k, 6, B) in the root frame from the pose rows X (k, 16, B): (p × ω, ω), or
        (ω, 0) for a slide, ω = R e_z."""
        return self._twists(X[:, _COLUMN[2]], X[:, _COLUMN[3]])

    def _twists(self, omega: Array, d: Array) -> Array:
        """The joint twists (k, 6, B) with axes ω (k, 3, B) through points d (k, 3, B):
        (d × ω, ω), or (ω, 0) for a slide."""
        S = np.empty((len(self.joints), 6, omega.shape[-1]))
        np.copyto(S[:, 3:], np.where(self.revolute, omega, 0.0))
        np.copyto(S[:, :3], np.where(self.revolute, cross_rows(d, omega), omega))
        return S

    def poses(self, X: Array) -> Array:
        """The pose rows (F', 16, B) of the moving frames."""
        out = np.zeros((len(self.moving), POSE_ROWS, X.shape[-1]))
        out[:, 15] = 1.0
        return times(self.factor_t, X[self.source], out)

    def twists_seen_from(self, Y: Array, X: Array) -> Array:
        """The joint twists (k, 6, B) in the axes of the frame with pose rows Y (16, B),
        (R_f, p_f), about its origin: (d' × ω', ω') with ω' = R_fᵀ ω, d' = R_fᵀ (p − p_f)
        (a slide: (ω', 0))."""
        B = X.shape[-1]
        R_f, p_f = Y[:12].reshape(3, 4, B)[:, :3], Y[_COLUMN[3]]
        pair = np.empty((len(self.joints), 2, 3, B))
        np.copyto(pair[:, 0], X[:, _COLUMN[2]])
        np.subtract(X[:, _COLUMN[3]], p_f, pair[:, 1])
        turned = np.einsum("mrb,kjmb->kjrb", R_f, pair)
        return self._twists(turned[:, 0], turned[:, 1])

    def motion(self, S: Array, theta_d: Array, theta_dd: Array) -> tuple[Array, Array]:
        """(V^s_f, V̇^s_f) (F', 6, B) of the moving frames from the joint twists S (k, 6, B)
        and rates θ̇, θ̈ (k, B): Σⱼ Sⱼ θ̇ⱼ and Σⱼ (Sⱼ θ̈ⱼ + [V^s_j, Sⱼ] θ̇ⱼ) over the joints
        carrying each, V^s_j = Σ_{i carrying j} Sᵢ θ̇ᵢ the twist of body j (Ṡⱼ = ad_{V^s_j} Sⱼ),
        [V, S] = (ω_V × v_S + v_V × ω_S, ω_V × ω_S)."""
        k, _, B = S.shape
        W = S * theta_d[:, None, :]
        V = (self.ancestry.T @ W.reshape(k, 6 * B)).reshape(k, 6, B)
        bracket = np.empty((k, 6, B))
        np.add(cross_rows(V[:, 3:], S[:, :3]), cross_rows(V[:, :3], S[:, 3:]), bracket[:, :3])
        bracket[:, 3:] = cross_rows(V[:, 3:], S[:, 3:])
        Z = S * theta_dd[:, None, :] + bracket * theta_d[:, None, :]
        F = len(self.moving)
        Vs = (self.carry @ W.reshape(k, 6 * B)).reshape(F, 6, B)
        Vds = (self.carry @ Z.reshape(k, 6 * B)).reshape(F, 6, B)
        return Vs, Vds

    def rates(self, rows: slice, B: int, *qs: Array) -> list[Array]:
        """θ̇-like rows (k, B) of each (N, nq) array in qs for the chunk's samples (0 past)."""
        out = []
        for x in qs:
            r = np.zeros((len(self.joints), B))
            r[:, : rows.stop - rows.start] = self.coordinate @ x[rows].T
            out.append(r)
        return out


def jacobians_batch(
    model: Model, q: Array, body: Sequence[int], offset: Array, local: bool = False
) -> Array:
    """J (N, F, 6, nq) for q (N, nq) of the frames with pose ``offset`` (F, 4, 4) in the joint
    frame of joint ``body`` (F,) (−1: the root link, J = 0): the spatial J^s, column k
    Σᵢ Sᵢ S_coord[i, k] over the joints i carrying the frame, Sᵢ = (pᵢ × ωᵢ, ωᵢ) (a slide:
    (ωᵢ, 0)), ωᵢ = Rᵢ e_z in C'ᵢ; with ``local`` the body J^b = Ad_{g_{0f}⁻¹} J^s, each
    joint's twist seen from the frame (:meth:`_Frames.twists_seen_from`)."""
    N, nq, F = q.shape[0], model.nq, len(body)
    out = np.zeros((N, F, 6, nq))
    fr = _Frames(model, body, offset)
    if not fr.moving or N == 0:
        return out
    k = len(fr.joints)
    for rows, X in _pose_rows_of(model, q, fr.joints):
        b, B = rows.stop - rows.start, X.shape[-1]
        if not local:
            S = fr.twists(X).reshape(k, 6 * B)
            J = np.matmul(fr.columns, S).reshape(len(fr.moving), nq, 6, B)
        else:
            Y = fr.poses(X)
            J = np.empty((len(fr.moving), nq, 6, B))
            for r in range(len(fr.moving)):
                S_f = fr.twists_seen_from(Y[r], X).reshape(k, 6 * B)
                np.matmul(fr.columns[r], S_f, J[r].reshape(nq, 6 * B))
        out[rows, fr.moving] = J[..., :b].transpose(3, 0, 2, 1)
    return out


def _to_frame(Y: Array, twist: Array) -> Array:
    """Ad_{g⁻¹} twist (…, 6, B) for the pose rows Y (16, B) of g = (R, p): ω ↦ Rᵀ ω,
    v ↦ Rᵀ (v + ω × p)."""
    B = Y.shape[-1]
    R, p = Y[:12].reshape(3, 4, B)[:, :3], Y[_COLUMN[3]]
    moved = twist.copy()
    moved[..., :3, :] += cross_rows(twist[..., 3:, :], p)
    shape = (*twist.shape[:-2], 2, 3, B)
    return np.einsum("mrb,...jmb->...jrb", R, moved.reshape(shape)).reshape(twist.shape)


def frame_motion_batch(
    model: Model, q: Array, qd: Array, qdd: Array, body: Sequence[int], offset: Array
) -> tuple[Array, Array]:
    """(V^b, V̇^b) (N, F, 6) each for q, qd, qdd (N, nq): the body twists of the frames with
    pose ``offset`` (F, 4, 4) in the joint frame of joint ``body`` (F,) (−1: the root link,
    0) and their derivatives: V^s_f and V̇^s_f in the root frame (:meth:`_Frames.motion`),
    then V^b = Ad_{g_{0f}⁻¹} V^s_f and, since d/dt Ad_{g⁻¹} V^s = −ad_{V^b} V^b = 0 for the
    rest, V̇^b = Ad_{g_{0f}⁻¹} V̇^s_f."""
    state = frame_state_batch(model, q, qd, body, offset, qdd=qdd, jacobians=False)
    return state[2], state[3]


def frame_state_batch(
    model: Model,
    q: Array,
    qd: Array,
    body: Sequence[int],
    offset: Array,
    qdd: Array | None = None,
    jacobians: bool = True,
) -> tuple[Array, Array | None, Array, Array]:
    """(g_{0f} (N, F, 4, 4), J^b (N, F, 6, nq) or None, V^b (N, F, 6), V̇^b (N, F, 6)) of the
    frames with pose ``offset`` (F, 4, 4) in the joint frame of joint ``body`` (F,), for q, qd
    (and qdd, else 0) (N, nq), from one pass over the poses (what a frame constraint reads)."""
    N, nq, F = q.shape[0], model.nq, len(body)
    g = np.empty((N, F, 4, 4))
    g[:] = offset  # the frames on the root link (the others are overwritten)
    Jb = np.zeros((N, F, 6, nq)) if jacobians else None
    V_out, Vd_out = np.zeros((N, F, 6)), np.zeros((N, F, 6))
    fr = _Frames(model, body, offset)
    if not fr.moving or N == 0:
        return g, Jb, V_out, Vd_out
    k, flat = len(fr.joints), g.reshape(N, F, POSE_ROWS)
    qdd = np.zeros_like(qd) if qdd is None else qdd
    for rows, X in _pose_rows_of(model, q, fr.joints):
        b, B = rows.stop - rows.start, X.shape[-1]
        theta_d, theta_dd = fr.rates(rows, B, qd, qdd)
        Y = fr.poses(X)
        flat[rows, fr.moving] = Y[..., :b].transpose(2, 0, 1)
        Vs, Vds = fr.motion(fr.twists(X), theta_d, theta_dd)
        for r, f in enumerate(fr.moving):
            both = _to_frame(Y[r], np.stack([Vs[r], Vds[r]]))
            V_out[rows, f] = both[0, :, :b].T
            Vd_out[rows, f] = both[1, :, :b].T
            if Jb is not None:
                S_f = fr.twists_seen_from(Y[r], X).reshape(k, 6 * B)
                J = (fr.columns[r] @ S_f).reshape(nq, 6, B)
                Jb[rows, f] = J[..., :b].transpose(2, 1, 0)
    return g, Jb, V_out, Vd_out

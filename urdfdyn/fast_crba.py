"""The composite-rigid-body algorithm (SPEC §5, Property 2) and forward dynamics, arranged
for throughput on long trajectories, in the aligned joint frames of :mod:`urdfdyn.fast`.

Same quantities as :func:`urdfdyn.lagrangian.mass_matrix` (there in the root frame), computed
by the CRBA in the aligned joint frames C'ᵢ, where every joint axis is z:

1. **Composite inertias as 10 parameters.** A spatial inertia [[m I, −ĥ], [ĥ, I_O]] is
   stored as p = (m, h, I_O) — mass, first moment h = m c and the rotational inertia about
   the frame origin (6 of the symmetric 3×3) — one (10, B) block of component rows per
   joint. Moving it to the parent frame, Ic ↦ Ad_{g⁻¹}ᵀ Ic Ad_{g⁻¹} with g = H exp(ξθ), is
   the joint motion (Rz(θ): h ↦ Rz h, I_O ↦ Rz I_O Rzᵀ, a few elementwise operations; Tz(d)
   for a prismatic joint) followed by a constant linear 10×10 map (the congruence by
   Ad_{H⁻¹}), one matrix product over the batch. From the leaves: Ic_λ(i) += T_i(Icᵢ).
2. **Joint-space columns by subtree.** Fⱼ = Icⱼ ξⱼ (a column of Icⱼ, read off p because
   ξⱼ = e_z) is carried up through the ancestors i of j (Fᵢ-frame ← Adᵀ_{g⁻¹} F) and
   M_ij = ξᵢᵀ F. The joints are in depth-first order, so the columns of the subtree of i are
   the contiguous block i..end(i)−1 of one (6, n, B) array: each joint moves its whole
   subtree with one rotation and one 6×6 matrix product. Entries between branches stay 0.
3. **Components first, chunks.** Everything is (components, samples) rows over chunks of
   ``CHUNK`` samples; forward dynamics factors the (nq, nq, B) block by a column-by-column
   Cholesky of elementwise operations in the same layout.

M_ij is a coordinate-free quantity (ξᵢᵀ Ic_j ξⱼ in any common frame), so the result equals
the root-frame Property 2 to rounding; tests check that on every robot. Coupled mimic joints
map to coordinates by M_q = Sᵀ M_θ S, with S = ``model.coordinate_matrix`` identity-with-
merges: each mimic joint's row and column are added (× multiplier) to its coordinate's.
"""

from __future__ import annotations

from dataclasses import dataclass
from weakref import WeakKeyDictionary

import numpy as np
from numpy.typing import NDArray

from . import fast
from .model import Model

Array = NDArray[np.float64]

CHUNK = 1024
"""Samples per chunk (the (n, n, CHUNK) block of M and the (6, n, CHUNK) columns stay in
cache)."""

_PAD = 8
"""Extra samples per row of the chunk buffers: a row length that is not a power of two keeps
the transposed copy to (B, nq, nq) from hitting one cache set."""

# Rows of the 10 inertia parameters. The pairs (HX, HY) and (IXZ, IYZ) turn like vectors
# under Rz; they sit 3 rows apart so that p[1:5:3] / p[2:6:3] view both pairs at once.
M_, HX, HY, HZ, IXZ, IYZ, IXX, IYY, IXY, IZZ = range(10)


@dataclass(frozen=True)
class CrbaModel:
    """Constants of the aligned CRBA (n moving joints, nq coordinates).

    ``inertia`` (n, 10): body inertia parameters in the aligned frames; ``P`` (n, 10, 10):
    the congruence by Ad_{H⁻¹} on the parameters; ``XT`` (n, 6, 6): Ad_{H⁻¹}ᵀ on wrenches;
    ``revolute`` (n,); ``parent`` (n,); ``end`` (n,): the subtree of i is i..end[i]−1;
    ``primary`` (nq,): the joint of each coordinate; ``mimic`` (joint, coordinate's joint,
    multiplier) of every coupled mimic joint."""

    inertia: Array
    P: Array
    XT: Array
    revolute: NDArray[np.bool_]
    parent: NDArray[np.int64]
    end: NDArray[np.int64]
    primary: NDArray[np.int64]
    mimic: tuple[tuple[int, int, float], ...]


_CRBA: WeakKeyDictionary[Model, CrbaModel] = WeakKeyDictionary()


def inertia_parameters(M: Array) -> Array:
    """p (10,) of a spatial inertia M (6, 6) = [[m I, −ĥ], [ĥ, I_O]]."""
    p = np.empty(10)
    p[M_] = M[0, 0]
    p[[HX, HY, HZ]] = M[5, 1], M[3, 2], M[4, 0]
    p[[IXX, IYY, IZZ, IXY, IXZ, IYZ]] = M[3, 3], M[4, 4], M[5, 5], M[3, 4], M[3, 5], M[4, 5]
    return p


def spatial_inertia_of(p: Array) -> Array:
    """M (6, 6) = [[m I, −ĥ], [ĥ, I_O]] of the parameters p (10,)."""
    h_hat = np.array([[0.0, -p[HZ], p[HY]], [p[HZ], 0.0, -p[HX]], [-p[HY], p[HX], 0.0]])
    I_O = np.array(
        [[p[IXX], p[IXY], p[IXZ]], [p[IXY], p[IYY], p[IYZ]], [p[IXZ], p[IYZ], p[IZZ]]]
    )
    return np.block([[p[M_] * np.eye(3), -h_hat], [h_hat, I_O]])


def crba_model(model: Model) -> CrbaModel:
    """The CRBA constants of ``model`` (computed once per model, then cached)."""
    if model in _CRBA:
        return _CRBA[model]
    am = fast.aligned(model)
    n = model.n_joints
    inertia = np.array([inertia_parameters(am.M[i]) for i in range(n)]).reshape(n, 10)
    # P_i e_k = p(Xᵀ M(e_k) X), X = Ad_{H⁻¹}: congruence is linear in the parameters.
    P = np.empty((n, 10, 10))
    basis = np.eye(10)
    for i in range(n):
        for k in range(10):
            moved = am.X[i].T @ spatial_inertia_of(basis[k]) @ am.X[i]
            P[i, :, k] = inertia_parameters(moved)
            assert np.allclose(spatial_inertia_of(P[i, :, k]), moved, atol=1e-12)
    # Depth-first order: the subtree of i is i..end[i]-1.
    end = np.arange(1, n + 1)
    for i in reversed(range(n)):
        p = am.parent[i]
        if p >= 0:
            end[p] = max(end[p], end[i])
    for i in range(n):
        inside = end[i]
        for j in range(i + 1, inside):
            k = j
            while k > i:
                k = am.parent[k]
            assert k == i, "joints must be in depth-first order (contiguous subtrees)"
    coordinate = model.joint_coordinate
    own = np.array([j.coordinate >= 0 for j in model.joints], dtype=bool)
    primary = np.flatnonzero(own)
    assert np.array_equal(coordinate[primary], np.arange(model.nq))
    mimic = tuple(
        (int(j), int(primary[coordinate[j]]), float(model.joint_multiplier[j]))
        for j in np.flatnonzero(~own)
    )
    result = CrbaModel(
        inertia=inertia,
        P=P,
        XT=np.ascontiguousarray(np.swapaxes(am.X, -1, -2)),
        revolute=am.revolute,
        parent=am.parent,
        end=end,
        primary=primary,
        mimic=mimic,
    )
    _CRBA[model] = result
    return result


def mass_matrix_aligned(model: Model, q: Array) -> Array:
    """M(q) (N, nq, nq) for q (N, nq), chunk by chunk."""
    K = crba_model(model)
    N, nq = q.shape
    out = np.empty((N, nq, nq))
    buffer = _Buffer(model.n_joints)
    for start in range(0, N, CHUNK):
        stop = min(start + CHUNK, N)
        theta = np.ascontiguousarray(model.joint_positions(q[start:stop]).T)
        M = coordinate_mass_matrix(K, joint_mass_matrix(K, theta, buffer.zeros(stop - start)))
        # (nq, nq, B) component rows -> (B, nq, nq) samples.
        out[start:stop].reshape(stop - start, nq * nq)[...] = M.reshape(nq * nq, stop - start).T
    return out


def forward_dynamics_aligned(model: Model, q: Array, rhs: Array) -> Array | None:
    """qdd (N, nq) solving M(q) qdd = rhs for q, rhs (N, nq), chunk by chunk; None when M is
    not positive definite at some sample."""
    K = crba_model(model)
    N, nq = q.shape
    qdd = np.empty((N, nq))
    for start in range(0, N, CHUNK):
        stop = min(start + CHUNK, N)
        theta = np.ascontiguousarray(model.joint_positions(q[start:stop]).T)
        # A fresh block: the factorization overwrites it (the entries between branches too).
        M = coordinate_mass_matrix(K, joint_mass_matrix(K, theta, _Buffer.fresh(K, stop - start)))
        x = cholesky_solve_rows(M, np.ascontiguousarray(rhs[start:stop].T))
        if x is None:
            return None
        qdd[start:stop] = x.T
    return qdd


class _Buffer:
    """A zeroed (n, n, B) block per chunk size. ``joint_mass_matrix`` writes only the tree's
    entries, always the same ones, so the zeros between branches survive reuse."""

    def __init__(self, n: int) -> None:
        self.n = n
        self.blocks: dict[int, Array] = {}

    def zeros(self, B: int) -> Array:
        if B not in self.blocks:
            self.blocks[B] = np.zeros((self.n, self.n, B + _PAD))[:, :, :B]
        return self.blocks[B]

    @staticmethod
    def fresh(K: CrbaModel, B: int) -> Array:
        n = len(K.parent)
        return np.zeros((n, n, B + _PAD))[:, :, :B]


def joint_mass_matrix(K: CrbaModel, theta: Array, M: Array) -> Array:
    """Fill M (n, n, B) (zero off the tree) with M_θ at the joint positions theta (n, B), by
    the CRBA in the aligned frames; returns M."""
    n, B = theta.shape
    c, s = np.cos(theta), np.sin(theta)
    # Double-angle terms for the rotational inertia: cos 2θ, sin 2θ.
    c2, s2 = c * c - s * s, 2.0 * c * s
    # Ic[i] (10, B): composite inertia parameters, starting from each body's own.
    Ic = np.empty((n, 10, B))
    Ic[...] = K.inertia[:, :, None]
    # F[:, j] (6, B): Fⱼ = Icⱼ ξⱼ, expressed in the frame of the joint being processed.
    F = np.empty((6, n, B))
    moved = np.empty((10, B))
    for i in reversed(range(n)):
        p, e, k = K.parent[i], K.end[i], i + 1
        Ici = Ic[i]
        # Fᵢ = Icᵢ ξᵢ: (e_z × h, I_O e_z) for rotation about z, (m e_z, h × e_z) for sliding.
        if K.revolute[i]:
            F[0, i], F[1, i], F[2, i] = -Ici[HY], Ici[HX], 0.0
            F[3, i], F[4, i], F[5, i] = Ici[IXZ], Ici[IYZ], Ici[IZZ]
        else:
            F[0, i], F[1, i], F[2, i] = 0.0, 0.0, Ici[M_]
            F[3, i], F[4, i], F[5, i] = Ici[HY], -Ici[HX], 0.0
        # M_ij = ξᵢᵀ F_j for j in the subtree of i (F_j now in the frame of i).
        row = F[5 if K.revolute[i] else 2, i:e]
        M[i, i:e] = row
        M[k:e, i] = row[1:]
        if p < 0:
            continue
        # The subtree's columns to the parent frame: F ← Ad_{H⁻¹}ᵀ Adᵀ_{exp(ξθ)⁻¹} F.
        Fs = F[:, i:e]
        if K.revolute[i]:
            _rotate(Fs[0:4:3], Fs[1:5:3], c[i], s[i])
        else:
            # m ← m + (d e_z) × f
            Fs[3] -= theta[i] * Fs[1]
            Fs[4] += theta[i] * Fs[0]
        Fs.reshape(6, -1)[...] = K.XT[i] @ Fs.reshape(6, -1)
        # Ic_λ += P_i · (joint motion of Icᵢ).
        if K.revolute[i]:
            _rotate_inertia(Ici, c[i], s[i], c2[i], s2[i])
        else:
            _translate_inertia(Ici, theta[i])
        np.matmul(K.P[i], Ici, out=moved)
        Ic[p] += moved
    return M


def coordinate_mass_matrix(K: CrbaModel, M: Array) -> Array:
    """M_q = Sᵀ M_θ S (nq, nq, B) from M_θ (n, n, B) (merged in place, then the coordinates'
    rows and columns; M itself when there are no coupled mimic joints)."""
    if not K.mimic:
        return M
    for j, a, multiplier in K.mimic:
        M[a] += multiplier * M[j]
    for j, a, multiplier in K.mimic:
        M[:, a] += multiplier * M[:, j]
    return M[np.ix_(K.primary, K.primary)]


def cholesky_solve_rows(A: Array, b: Array) -> Array | None:
    """x (n, B) with A x = b for A (n, n, B) symmetric (lower triangle read; A overwritten
    by L of A = L Lᵀ) and b (n, B); None when A is not positive definite at some sample.
    Right-looking: column j of L, then the trailing block − l lᵀ, elementwise over B."""
    n, B = b.shape
    inv_diag = np.empty((n, B))
    with np.errstate(invalid="ignore", divide="ignore"):
        for j in range(n):
            # L_jj = √(A_jj); column below it scaled by 1 / L_jj.
            np.sqrt(A[j, j], out=inv_diag[j])
            np.divide(1.0, inv_diag[j], out=inv_diag[j])
            col = A[j + 1 :, j]
            col *= inv_diag[j]
            # Trailing block: A ← A − l lᵀ.
            A[j + 1 :, j + 1 :] -= col[:, None, :] * col[None, :, :]
        if not np.all(inv_diag > 0.0):
            return None
    x = b.copy()
    # L y = b, column by column.
    for j in range(n):
        x[j] *= inv_diag[j]
        x[j + 1 :] -= A[j + 1 :, j] * x[j]
    # Lᵀ x = y, column by column of Lᵀ (row j of L).
    for j in reversed(range(n)):
        x[j] *= inv_diag[j]
        x[:j] -= A[j, :j] * x[j]
    return x


def _rotate(x: Array, y: Array, c: Array, s: Array) -> None:
    """(x, y) ← Rz(θ) (x, y) in place, for rows x, y of any shape ending in B."""
    x0 = x.copy()
    x *= c
    x -= s * y
    y *= c
    y += s * x0


def _rotate_inertia(p: Array, c: Array, s: Array, c2: Array, s2: Array) -> None:
    """p ← parameters of the inertia turned by Rz(θ), in place: h ← Rz h, I_O ← Rz I_O Rzᵀ."""
    # h and (Ixz, Iyz) turn like vectors; m, hz, Izz stay.
    _rotate(p[HX:IXZ + 1:3], p[HY:IYZ + 1:3], c, s)
    # With a = (Ixx + Iyy)/2, d = (Ixx − Iyy)/2: (d, Ixy) turns by 2θ, a stays.
    a = 0.5 * (p[IXX] + p[IYY])
    d = 0.5 * (p[IXX] - p[IYY])
    d_new = c2 * d - s2 * p[IXY]
    p[IXY] *= c2
    p[IXY] += s2 * d
    np.add(a, d_new, out=p[IXX])
    np.subtract(a, d_new, out=p[IYY])


def _translate_inertia(p: Array, d: Array) -> None:
    """p ← parameters of the inertia moved by Tz(d), in place: h ← h + m d e_z,
    I_O ← I_O − (d e_z) hᵀ − h (d e_z)ᵀ + 2 d h_z I + m d² (I − e_z e_zᵀ)."""
    extra = d * (2.0 * p[HZ] + p[M_] * d)
    p[IXX] += extra
    p[IYY] += extra
    p[IXZ] -= d * p[HX]
    p[IYZ] -= d * p[HY]
    p[HZ] += p[M_] * d

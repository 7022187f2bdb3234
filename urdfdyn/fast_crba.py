"""The composite-rigid-body algorithm (SPEC §5, Property 2) and forward dynamics, arranged
for throughput on long trajectories, in the aligned joint frames of :mod:`urdfdyn.fast`.

Same quantities as :func:`urdfdyn.lagrangian.mass_matrix` (there in the root frame), computed
by the CRBA in the aligned joint frames C'ᵢ, where every joint axis is z:

1. **Composite inertias as 10 parameters.** A spatial inertia [[m I, −ĥ], [ĥ, I_O]] is
   stored as p = (h, Ixz, Iyz, Ixx, Iyy, Ixy, m, hz, Izz) with h = m c the first moment and
   I_O the rotational inertia about the frame origin: one (10, B) block of component rows
   per joint. Moving it to the parent frame, Ic ↦ Ad_{g⁻¹}ᵀ Ic Ad_{g⁻¹} with g = H exp(ξθ),
   is the joint's turn Rz(θ) (h ↦ Rz h, I_O ↦ Rz I_O Rzᵀ: (hx, hy), (Ixz, Iyz) turn by θ,
   ((Ixx − Iyy)/2, Ixy) by 2θ) followed by the constant congruence by Ad_{H⁻¹}, linear in p.
   The turn is linear in the extended rows Y = (p, cos θ · p[0:4], sin θ · p[0:4],
   cos 2θ · p[4:7], sin 2θ · p[4:7], 1), so the whole step is 14 elementwise products and
   one constant (10, 25) matrix product over the batch (the 1 adds the parent's own body).
   The products are taken with sin² θ and cos θ sin θ instead (cos 2θ = 1 − 2 sin² θ,
   sin 2θ = 2 cos θ sin θ folded into the constant matrices), and cos θ, sin θ only for the
   joints below another joint: a root's own turn does not change M.
   From the leaves: Ic_λ(i) += T_i(Icᵢ). A prismatic joint slides its inertia elementwise.
   A leaf's Icᵢ is its constant body inertia, so its extended rows are a constant (25, 5)
   matrix times z = (cos θ, sin θ, sin² θ, cos θ sin θ, 1) (a slide by d: (d, d², 0, 0, 1)), and
   its share of Ic_λ(i) and its column Fᵢ are one (10, 5) and one (6, 5) product.
2. **Joint-space columns by subtree.** Fⱼ = Icⱼ ξⱼ (a column of Icⱼ, linear in p because
   ξⱼ = e_z, so written straight into the parent frame from the extended rows of Icⱼ; M_jj
   is Izz, or m) is carried up through the ancestors i of j (F ← Adᵀ_{g⁻¹} F, likewise the
   products with cos θ, sin θ and one constant (6, 14) matrix per column) and
   M_ij = ξᵢᵀ F. The joints are in depth-first order, so the columns of the subtree of i are
   the contiguous block i..end(i)−1 of a (14, n, B) array: each joint moves its whole
   subtree with one product call and one batched matrix call (two buffers, by the parity of
   the depth, hold the frames of a joint and of its parent). Entries between branches stay
   exactly 0. Into the frame of a root λ only M_λj = ξ_λᵀ F_j is read, and its θ_λ does not
   matter: a joint below a root writes only that row of its Fᵢ and of Ic_λ, and takes
   M_λj = c (a₀ · F_j) + s (a₁ · F_j) + a₂ · F_j for its columns (one (3, 6) product per
   column, 3 elementwise passes, instead of the 8 products and the (6, 14) one).
3. **Components first, chunks.** Everything is (components, samples) rows over chunks of at
   most ``CHUNK`` samples, the working arrays reused from chunk to chunk (the composite
   inertias share a few blocks, by liveness; all are kept for the next call in the thread,
   up to ``WORKING_BYTES``, with the recursion's steps bound to their views once); forward
   dynamics factors the (nq, nq, B) block by a left-looking Cholesky of elementwise
   operations in the same layout.

M_ij is a coordinate-free quantity (ξᵢᵀ Ic_j ξⱼ in any common frame), so the result equals
the root-frame Property 2 to rounding; tests check that on every robot. Coupled mimic joints
map to coordinates by M_q = Sᵀ M_θ S, with S = ``model.coordinate_matrix`` identity-with-
merges: each mimic joint's row and column are added (× multiplier) to its coordinate's.
When every mimic joint is a leaf beside its coordinate's leaf (grippers' fingers), the merge
is done on the columns instead, F_a += m F_j in the parent frame, before they are carried:
the mimic's pairs are never formed (the Panda: 28 carried pairs instead of 35). When the
mimic leaf's z is linear in its coordinate leaf's (a slide, or a turn by ±θ + β: the
Panda's second finger), that merge is folded into the leaf's constant matrices
(``folded``), and the mimic leaf is skipped.
"""

from __future__ import annotations

import threading
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from functools import partial
from itertools import pairwise
from weakref import WeakKeyDictionary

import numpy as np
from numpy.typing import NDArray

from . import fast
from .kinematics import ancestry
from .model import Model
from .spatial import first_moment

Array = NDArray[np.float64]

CHUNK = 1024
"""Most samples per chunk: every matrix product (at most 10 × 25 × CHUNK multiply-adds)
stays below OpenBLAS's threading threshold (2.6e5), so no threads are started."""

CHUNK_ENTRIES = 24576
"""Joints × samples per chunk: trees beyond 24 joints take smaller chunks, so that the
(14, n, B) column buffers and the (n, n, B) block stay near the cache (Talos: 768, measured
5 % faster than 512 and 1024)."""

_PAD = 8
"""Extra samples per row of the chunk buffers (:func:`fast.row_length`). (Rows of exactly B
floats when B / 8 is odd were not faster on the Panda or Talos, in a noisy A/B.)"""

_BUFSIZE = 256
"""The ufunc buffer size (elements) while the recursion, the mimic merges and the Cholesky
solve run. The rows of the chunk buffers are padded and most steps read a block of them, so
numpy's iterator cannot fuse them into one inner loop; with its default buffer (8192)
NumPy ≥ 2.3 then copies the operands through the buffer to make longer inner loops
(numpy/numpy#27883), which made the elementwise steps about twice as slow per element as on
the rows themselves (N = 1e4, µs per sample: the Panda's recursion 0.64 → 0.50, Talos's
2.73 → 2.22; with the Cholesky solve 0.98 → 0.87 and 6.97 → 6.09). A buffer no longer than a
row (B ≥ 256 but in the last chunk) leaves nothing to gain from copying; the arithmetic is the
same (results bit-identical)."""

# Rows of the 10 inertia parameters. The pairs (HX, HY) and (IXZ, IYZ) turn like vectors
# under Rz, (IXX, IYY, IXY) with the double angle; M_, HZ, IZZ stay.
HX, HY, IXZ, IYZ, IXX, IYY, IXY, M_, HZ, IZZ = range(10)

# Rows of a wrench (f, τ) in the CRBA: the components that Rz turns first.
FX, FY, TX, TY, FZ, TZ = range(6)
_WRENCH_ORDER = [0, 1, 3, 4, 2, 5]
"""_WRENCH_ORDER[k]: the row of the usual (f, τ) order that is row k here."""

# A turn by Rz(θ) is linear in the extended rows Y = (p, c p[0:4], s p[0:4], c2 p[4:7],
# s2 p[4:7]) (24 rows; c2, s2 = cos 2θ, sin 2θ): Rz·p = _TURN_INERTIA @ Y.
_TURN_INERTIA = np.zeros((10, 24))
for _x, _y in ((HX, HY), (IXZ, IYZ)):
    # x' = c x − s y, y' = s x + c y
    _TURN_INERTIA[_x, 10 + _x], _TURN_INERTIA[_x, 14 + _y] = 1.0, -1.0
    _TURN_INERTIA[_y, 14 + _x], _TURN_INERTIA[_y, 10 + _y] = 1.0, 1.0
# a = (Ixx + Iyy)/2 stays, (d, Ixy) = ((Ixx − Iyy)/2, Ixy) turns by 2θ.
for _row, _sign in ((IXX, 1.0), (IYY, -1.0)):
    _TURN_INERTIA[_row, [IXX, IYY]] = 0.5
    _TURN_INERTIA[_row, [18 + 0, 18 + 1]] = 0.5 * _sign, -0.5 * _sign
    _TURN_INERTIA[_row, 21 + 2] = -_sign
_TURN_INERTIA[IXY, [21 + 0, 21 + 1]] = 0.5, -0.5
_TURN_INERTIA[IXY, 18 + 2] = 1.0
for _row in (M_, HZ, IZZ):
    _TURN_INERTIA[_row, _row] = 1.0
_TURN_INERTIA_24 = np.zeros((24, 24))
_TURN_INERTIA_24[:10] = _TURN_INERTIA

# The rows computed per joint are z = (c, s, s², c s, 1): cos 2θ = 1 − 2 s², sin 2θ = 2 c s
# are folded into the constant matrices. _DOUBLE_ANGLE_Z maps these z to (c, s, cos 2θ,
# sin 2θ, 1), _DOUBLE_ANGLE_Y the extended rows (p, c p[0:4], s p[0:4], s² p[4:7],
# c s p[4:7], 1) to (p, c p[0:4], s p[0:4], cos 2θ p[4:7], sin 2θ p[4:7], 1).
_DOUBLE_ANGLE_Z = np.eye(5)
_DOUBLE_ANGLE_Z[2, [2, 4]] = -2.0, 1.0
_DOUBLE_ANGLE_Z[3, 3] = 2.0
_DOUBLE_ANGLE_Y = np.eye(25)
for _k in range(3):
    _DOUBLE_ANGLE_Y[18 + _k, [18 + _k, 4 + _k]] = -2.0, 1.0
    _DOUBLE_ANGLE_Y[21 + _k, 21 + _k] = 2.0

# Wrenches likewise with Y = (F, c F[0:4], s F[0:4]) (14 rows): Rz·F = _TURN_WRENCH @ Y; a
# slide Tz(d) (τ ← τ + d e_z × f) with Y = (F, d F[0:4], 0): _SLIDE_WRENCH @ Y.
_TURN_WRENCH = np.zeros((6, 14))
for _x, _y in ((FX, FY), (TX, TY)):
    _TURN_WRENCH[_x, 6 + _x], _TURN_WRENCH[_x, 10 + _y] = 1.0, -1.0
    _TURN_WRENCH[_y, 10 + _x], _TURN_WRENCH[_y, 6 + _y] = 1.0, 1.0
_TURN_WRENCH[[FZ, TZ], [FZ, TZ]] = 1.0
_SLIDE_WRENCH = np.zeros((6, 14))
_SLIDE_WRENCH[range(6), range(6)] = 1.0
_SLIDE_WRENCH[TX, 6 + FY], _SLIDE_WRENCH[TY, 6 + FX] = -1.0, 1.0

# Fᵢ = Icᵢ ξᵢ from the parameters: (e_z × h, I_O e_z) = (−hy, hx, Ixz, Iyz, 0, Izz) for a
# turn about z, (m e_z, h × e_z) = (0, 0, hy, −hx, m, 0) for a slide along z.
_F_TURN = np.zeros((6, 10))
_F_TURN[[FX, FY, TX, TY, TZ], [HY, HX, IXZ, IYZ, IZZ]] = -1.0, 1.0, 1.0, 1.0, 1.0
_F_SLIDE = np.zeros((6, 10))
_F_SLIDE[[TX, TY, FZ], [HY, HX, M_]] = 1.0, -1.0, 1.0
# The extended wrench rows of Fᵢ (F, c F[0:4], s F[0:4]) from the extended inertia rows Y of
# a revolute joint: F[0:4] reads p[0:4] only, so its products are Y's.
_F_TURN_EXTENDED = np.zeros((14, 25))
_F_TURN_EXTENDED[:6, :10] = _F_TURN
_F_TURN_EXTENDED[6:10, 10:14] = _F_TURN[:4, :4]
_F_TURN_EXTENDED[10:14, 14:18] = _F_TURN[:4, :4]
assert not _F_TURN[:4, 4:].any()


@dataclass(frozen=True)
class CrbaModel:
    """Constants of the aligned CRBA (n moving joints, nq coordinates).

    ``inertia`` (n, 10): body inertia parameters in the aligned frames. ``W_inertia``
    (n, 10, 25): Ic_λ(i) (+)= W_inertia[i] @ Y, Y the 25 extended rows of Icᵢ (p, the turn
    products, 1): the congruence by Ad_{H⁻¹} after the joint's turn (for a slide, after the
    elementwise slide, on p only), plus the parent's own body inertia in the constant column
    when i is the first child processed (``first``). ``W_wrench`` (n, 6, 14): Ad_{H⁻¹}ᵀ
    after the turn or slide, on the extended wrench rows. ``W_own`` (n, 6, 25): Fᵢ = Icᵢ ξᵢ
    in the parent frame, from the extended rows Y of Icᵢ (a slide: from p, columns 0..9,
    before it slides; it leaves Fᵢ = (m e_z, ·) as it is).
    ``W_leaf_inertia`` (n, 10, 5), ``W_leaf_own`` (n, 6, 5): the same two for a leaf, whose
    Icᵢ is its constant body inertia, so that its extended rows are linear in the 5 rows
    z = (cos θ, sin θ, sin² θ, cos θ sin θ, 1) (a slide: z = (d, d², 0, 0, 1)). The turn
    products of p[4:7] in Y are with sin² θ and cos θ sin θ (rows 18..20, 21..23): the
    double angle is folded into W_inertia, W_own, W_leaf_*.
    ``revolute``, ``parent``, ``end`` (the subtree of i is i..end[i]−1), ``depth``, ``leaf``
    (no children) (n,); ``carried`` (n,): the column runs (start, stop) below each joint,
    i+1..end[i]−1 without the merged leaves;
    ``primary`` (nq,): the joint of each coordinate; ``merged``: per joint a, the
    (mimic joint, multiplier) merged into its column before it is carried, when every
    coupled mimic joint is a leaf beside its coordinate's joint (a leaf too) and the
    coordinates' joints come first (the Panda's fingers); ``leaf_diagonal`` (n,): M_aa of a
    leaf, ξᵀ I ξ plus multiplier² × that of each joint merged into it; ``mimic``: (joint,
    coordinate's joint, multiplier) of every other coupled mimic joint, merged at the end;
    ``wrench_rows``, ``inertia_rows`` (n,): the rows of Fᵢ (and of the carried columns) and of
    Ic_λ(i) that are written in the parent frame (below a root only ξ_λᵀ: TZ and IZZ, or FZ
    and M_ for a prismatic root); ``root_carry`` (n,): a turn below a root, whose columns
    are carried by ``W_root`` (n, 3, 6): rows a₀, a₁, a₂ with ξ_λᵀ F in the parent frame =
    c (a₀ · F) + s (a₁ · F) + a₂ · F for F in the joint's frame;
    ``slot`` (n,), ``n_slots``: the working block of each joint's composite inertia (−1 for
    a leaf), shared by those that are not live at once (Ic_λ lives from its first child's
    step to its own: a chain needs two);
    ``folded`` (n,): merged mimic leaves whose z = A z_a is linear in their coordinate
    leaf's, folded into its W_leaf_* (W_a += m W_j A) and skipped (``first`` moved to a);
    ``turned``: (lo, hi), the joints lo..hi−1 cover every turn below another joint (those
    whose cos θ, sin θ are computed); ``theta_is_q``: θ = q (no coupling, no offsets),
    else θ = ``coordinate`` q + ``offset`` ((n, nq), (n, 1) or None); ``sliding_leaves``:
    the prismatic leaves (not folded); ``between_lower``,
    ``between_merged``: (rows, columns) between branches, in the lower triangle, in the rows
    and columns that mimic joints merge into; ``nonzero_blocks``: rectangles (r0, r1, c0, c1)
    of M_q (rows r0..r1−1, columns c0..c1−1) that cover every entry not 0 by the tree (M_q =
    Sᵀ M_θ S is 0 where no coupled joints of the two coordinates are on one branch)."""

    inertia: Array
    W_inertia: Array
    W_wrench: Array
    W_own: Array
    W_leaf_inertia: Array
    W_leaf_own: Array
    revolute: NDArray[np.bool_]
    parent: NDArray[np.int64]
    end: NDArray[np.int64]
    depth: NDArray[np.int64]
    first: NDArray[np.bool_]
    leaf: NDArray[np.bool_]
    carried: tuple[tuple[tuple[int, int], ...], ...]
    primary: NDArray[np.int64]
    merged: tuple[tuple[tuple[int, float], ...], ...]
    leaf_diagonal: NDArray[np.float64]
    mimic: tuple[tuple[int, int, float], ...]
    theta_is_q: bool
    coordinate: Array
    offset: Array | None
    sliding_leaves: NDArray[np.int64]
    folded: NDArray[np.bool_]
    slot: NDArray[np.int64]
    n_slots: int
    wrench_rows: tuple[slice, ...]
    inertia_rows: tuple[slice, ...]
    root_carry: NDArray[np.bool_]
    W_root: Array
    turned: tuple[int, int]
    between_lower: tuple[NDArray[np.int64], NDArray[np.int64]]
    between_merged: tuple[NDArray[np.int64], NDArray[np.int64]]
    nonzero_blocks: tuple[tuple[int, int, int, int], ...]


_CRBA: WeakKeyDictionary[Model, CrbaModel] = WeakKeyDictionary()


def inertia_parameters(M: Array) -> Array:
    """p (10,) of a spatial inertia M (6, 6) = [[m I, −ĥ], [ĥ, I_O]]."""
    p = np.empty(10)
    p[M_] = M[0, 0]
    p[[HX, HY, HZ]] = first_moment(M)
    p[[IXX, IYY, IZZ, IXY, IXZ, IYZ]] = M[3, 3], M[4, 4], M[5, 5], M[3, 4], M[3, 5], M[4, 5]
    return p


def spatial_inertia_of(p: Array) -> Array:
    """M (6, 6) = [[m I, −ĥ], [ĥ, I_O]] of the parameters p (10,)."""
    h_hat = np.array([[0.0, -p[HZ], p[HY]], [p[HZ], 0.0, -p[HX]], [-p[HY], p[HX], 0.0]])
    I_O = np.array([[p[IXX], p[IXY], p[IXZ]], [p[IXY], p[IYY], p[IYZ]], [p[IXZ], p[IYZ], p[IZZ]]])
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
    primary, mimic = model.coordinate_joint_indices, model.coupled_mimics
    # Ad_{H⁻¹}ᵀ on wrenches, in the row order of the CRBA, after the joint's own motion.
    XT = np.swapaxes(am.X, -1, -2)[:, _WRENCH_ORDER][:, :, _WRENCH_ORDER]
    revolute = np.asarray(am.revolute, dtype=bool).reshape(n)
    W_wrench = XT @ np.where(revolute[:, None, None], _TURN_WRENCH, _SLIDE_WRENCH)
    # The joint's own motion on the extended rows: the turn (Y rows 10..23) or, for a slide,
    # the parameters as they are (the slide is applied to them elementwise before).
    motion = np.zeros((n, 25, 25))
    motion[:, :24, :24] = np.where(revolute[:, None, None], _TURN_INERTIA_24, 0.0)
    motion[~revolute, :10, :10] = np.eye(10)
    motion[:, 24, 24] = 1.0
    parent = am.parent
    # The first child processed (the last in index order) writes Ic_λ with the parent's own
    # body inertia (constant column), the others add to it.
    first = np.zeros(n, dtype=bool)
    seen: set[int] = set()
    for i in reversed(range(n)):
        if parent[i] >= 0 and parent[i] not in seen:
            first[i] = True
            seen.add(int(parent[i]))
    P25 = np.zeros((n, 10, 25))
    P25[:, :, :10] = P
    for i in np.flatnonzero(first):
        P25[i, :, 24] = inertia[parent[i]]
    depth = np.zeros(n, dtype=np.int64)
    for i in range(n):
        depth[i] = 0 if parent[i] < 0 else depth[parent[i]] + 1
    leaf = np.array([i not in seen for i in range(n)], dtype=bool)
    # Mimic leaves beside their coordinate's leaf, the coordinates' joints first: each is
    # merged into its coordinate's column in the parent frame (F_a += m F_j), so that it is
    # carried once (M_q = Sᵀ M_θ S there: M_θ[a, j] = 0 between siblings).
    leaf_merge = bool(mimic) and np.array_equal(primary, np.arange(model.nq))
    leaf_merge = leaf_merge and all(
        leaf[j] and leaf[a] and parent[j] == parent[a] for j, a, _ in mimic
    )
    merged_into: list[list[tuple[int, float]]] = [[] for _ in range(n)]
    own_diagonal = inertia[np.arange(n), np.where(revolute, IZZ, M_)]
    leaf_diagonal = own_diagonal.copy()
    if leaf_merge:
        for j, a, multiplier in mimic:
            merged_into[a].append((j, multiplier))
            leaf_diagonal[a] += multiplier**2 * own_diagonal[j]
        mimic = ()
    skipped = {j for joints in merged_into for j, _ in joints}
    carried = []
    for i in range(n):
        columns = [j for j in range(i + 1, int(end[i])) if j not in skipped]
        runs: list[tuple[int, int]] = []
        for j in columns:
            if runs and runs[-1][1] == j:
                runs[-1] = (runs[-1][0], j + 1)
            else:
                runs.append((j, j + 1))
        carried.append(tuple(runs))
    # (i, j), i > j, on different branches: M_ij = 0.
    carries = ancestry(model)  # carries[a, b]: a is b or an ancestor of b
    related = carries | carries.T
    between_lower = np.nonzero(np.tril(~related, -1))
    # ... and those in the rows and columns that mimic joints are merged into.
    merged = np.zeros((n, n), dtype=bool)
    for _, a, _ in mimic:
        merged[a] = merged[:, a] = True
    between_merged = np.nonzero(merged & ~related)
    # The entries of M_q on the tree, covered by rectangles: runs of rows with the same runs
    # of such columns.
    S = np.abs(model.coordinate_matrix)
    on_tree = (S.T @ related.astype(float) @ S) > 0.0
    nonzero_blocks: list[tuple[int, int, int, int]] = []
    r0 = 0
    while r0 < model.nq:
        r1 = r0 + 1
        while r1 < model.nq and np.array_equal(on_tree[r1], on_tree[r0]):
            r1 += 1
        columns = np.flatnonzero(on_tree[r0])
        breaks = np.flatnonzero(np.diff(columns) > 1)
        starts, stops = columns[np.r_[0, breaks + 1]], columns[np.r_[breaks, -1]] + 1
        for c0, c1 in zip(starts, stops, strict=True):
            nonzero_blocks.append((r0, r1, int(c0), int(c1)))
        r0 = r1
    W_own = np.zeros((n, 6, 25))
    W_own[revolute] = W_wrench[revolute] @ _F_TURN_EXTENDED
    W_own[~revolute, :, :10] = XT[~revolute] @ _F_SLIDE
    # A leaf's extended rows Y = E z from its constant body inertia p: (p, c p[0:4], s p[0:4],
    # c2 p[4:7], s2 p[4:7], 1) for a turn; for a slide by d, (p + d a + d² b, 0, 1) (a, b: the
    # coefficients of _translate_inertia).
    E = np.zeros((n, 25, 5))
    for i in range(n):
        p_i = inertia[i]
        E[i, :10, 4] = p_i
        E[i, 24, 4] = 1.0
        if revolute[i]:
            E[i, 10:14, 0], E[i, 14:18, 1] = p_i[0:4], p_i[0:4]
            E[i, 18:21, 2], E[i, 21:24, 3] = p_i[4:7], p_i[4:7]
        else:
            linear = (2.0 * p_i[HZ], 2.0 * p_i[HZ], -p_i[HX], -p_i[HY], p_i[M_])
            E[i, [IXX, IYY, IXZ, IYZ, HZ], 0] = linear
            E[i, [IXX, IYY], 1] = p_i[M_]
    # A slide's Fᵢ reads p before it slides: the constant column only.
    E_own = np.where(revolute[:, None, None], E, 0.0)
    E_own[~revolute, :10, 4] = inertia[~revolute]
    # The turns read the rows (c, s, s², c s) (a slide: E has no columns 2, 3).
    z_basis = np.where(revolute[:, None, None], _DOUBLE_ANGLE_Z, np.eye(5))
    W_leaf_inertia = P25 @ motion @ E @ z_basis
    W_leaf_own = W_own @ E_own @ z_basis
    # A merged mimic leaf j whose z is linear in its coordinate leaf's (z_j = A z_a: a slide,
    # or a turn by ±θ_a + β) is folded into the constants of a: W_a += (m) W_j A, and is
    # skipped in the recursion (a writes Ic_λ first if j did).
    folded = np.zeros(n, dtype=bool)
    first = first.copy()
    for a, joints in enumerate(merged_into):
        for j, multiplier in joints:
            A = _mimic_z_map(model, j, a, bool(revolute[j]))
            if A is None:
                continue
            W_leaf_own[a] += multiplier * W_leaf_own[j] @ A
            W_leaf_inertia[a] += W_leaf_inertia[j] @ A
            folded[j], first[a] = True, first[a] or first[j]
    # The joints whose cos θ, sin θ rows are needed: turns below another joint (a root's own
    # turn does not change M), but for the folded leaves.
    turned = revolute & (parent >= 0) & ~folded
    # Ic_λ is live from its first child's write to λ's own step: the composite inertias share
    # ``slot``s (a chain: two), so that few working rows are touched per chunk.
    slot = np.full(n, -1, dtype=np.int64)
    free: list[int] = []
    n_slots = 0
    for i in reversed(range(n)):
        if folded[i]:
            continue
        if parent[i] >= 0 and first[i]:
            if free:
                slot[parent[i]] = free.pop()
            else:
                slot[parent[i]], n_slots = n_slots, n_slots + 1
        if not leaf[i]:
            free.append(int(slot[i]))
    # Below a root λ only ξ_λᵀ of the parent-frame quantities is read (M_λλ, M_λj): the rows
    # TZ of the wrenches and IZZ of the inertia (FZ and M_ for a slide).
    below_root = np.array([parent[i] >= 0 and parent[parent[i]] < 0 for i in range(n)], bool)
    wrench_rows = [slice(0, 6)] * n
    inertia_rows = [slice(0, 10)] * n
    W_root = np.zeros((n, 3, 6))
    for i in np.flatnonzero(below_root):
        r = TZ if revolute[parent[i]] else FZ
        wrench_rows[i] = slice(r, r + 1)
        r_inertia = IZZ if revolute[parent[i]] else M_
        inertia_rows[i] = slice(r_inertia, r_inertia + 1)
        # ξ_λᵀ F in the parent frame = w · (F, c F[0:4], s F[0:4]), w = W_wrench[i][r]:
        # c (a₀ · F) + s (a₁ · F) + a₂ · F.
        w = W_wrench[i, r]
        W_root[i, 0, :4], W_root[i, 1, :4], W_root[i, 2] = w[6:10], w[10:14], w[0:6]
    result = CrbaModel(
        inertia=inertia,
        W_inertia=P25 @ motion @ _DOUBLE_ANGLE_Y,
        W_wrench=W_wrench,
        W_own=W_own @ _DOUBLE_ANGLE_Y,
        W_leaf_inertia=W_leaf_inertia,
        W_leaf_own=W_leaf_own,
        revolute=revolute,
        parent=parent,
        end=end,
        depth=depth,
        first=first,
        leaf=leaf,
        carried=tuple(carried),
        primary=primary,
        merged=tuple(tuple(joints) for joints in merged_into),
        leaf_diagonal=leaf_diagonal,
        mimic=mimic,
        between_lower=between_lower,
        between_merged=between_merged,
        nonzero_blocks=tuple(nonzero_blocks),
        coordinate=model.coordinate_matrix.copy(),
        offset=model.joint_offset[:, None].copy() if np.any(model.joint_offset) else None,
        sliding_leaves=np.flatnonzero(leaf & ~revolute & ~folded),
        folded=folded,
        slot=slot,
        n_slots=n_slots,
        wrench_rows=tuple(wrench_rows),
        inertia_rows=tuple(inertia_rows),
        root_carry=below_root & revolute,
        W_root=W_root,
        turned=fast.covering(turned),
        theta_is_q=bool(
            np.array_equal(model.joint_coordinate, np.arange(n))
            and np.all(model.joint_multiplier == 1.0)
            and np.all(model.joint_offset == 0.0)
        ),
    )
    _CRBA[model] = result
    return result


def _mimic_z_map(model: Model, j: int, a: int, revolute: bool) -> Array | None:
    """A (5, 5) with z_j = A z_a for a mimic joint j of the coordinate of joint a (θ_j =
    α θ_a + β), z = (cos θ, sin θ, sin² θ, cos θ sin θ, 1) or (d, d², 0, 0, 1) for a slide;
    None when z_j is not linear in z_a (a turn with α ≠ ±1). Fitted on sample angles and
    checked there."""
    alpha = model.joint_multiplier[j] / model.joint_multiplier[a]
    beta = model.joint_offset[j] - alpha * model.joint_offset[a]
    if revolute and abs(abs(alpha) - 1.0) > 1e-15:
        return None

    def z(theta: Array) -> Array:
        if revolute:
            c, s = np.cos(theta), np.sin(theta)
            return np.array([c, s, s * s, c * s, np.ones_like(theta)])
        return np.array([theta, theta * theta, 0 * theta, 0 * theta, np.ones_like(theta)])

    theta_a = np.linspace(-3.0, 3.0, 13)
    z_a, z_j = z(theta_a), z(alpha * theta_a + beta)
    A = np.linalg.lstsq(z_a.T, z_j.T, rcond=None)[0].T
    scale = max(1.0, float(np.max(np.abs(z_j))))
    assert np.max(np.abs(A @ z_a - z_j)) <= 1e-12 * scale, "mimic z map is not linear"
    return A


def mass_matrix_aligned(model: Model, q: Array) -> Array:
    """M(q) (N, nq, nq) for q (N, nq), chunk by chunk."""
    N, nq = q.shape
    # Only the entries on the tree are copied (Talos: 27 %) into zeros from fresh pages.
    blocks = crba_model(model).nonzero_blocks
    out = np.empty((N, nq, nq)) if blocks == ((0, nq, 0, nq),) else np.zeros((N, nq, nq))
    for rows, M in _mass_matrix_chunks(model, q):
        samples_first(M, blocks, out[rows])
    return out


def samples_first(M: Array, blocks: tuple[tuple[int, int, int, int], ...], out: Array) -> None:
    """out (b, nq, nq) ← M (nq, nq, B ≥ b) as samples, on the entries of ``blocks`` (rows
    r0..r1−1, columns c0..c1−1 each), block by block; a block of more than ``TILED_BLOCK``
    entries ``ROW_TILE`` rows at a time."""
    b = out.shape[0]
    for r0, r1, c0, c1 in blocks:
        step = ROW_TILE if (r1 - r0) * (c1 - c0) > TILED_BLOCK else r1 - r0
        for r in range(r0, r1, step):
            top = min(r + step, r1)
            out[:, r:top, c0:c1] = M[r:top, c0:c1, :b].transpose(2, 0, 1)


ROW_TILE = 8
TILED_BLOCK = 2048
"""The transposing copy of a block with more entries than ``TILED_BLOCK`` goes ``ROW_TILE``
rows at a time: numpy copies sample by sample, reading one cache line (and, rows B apart, one
page) per entry, and a whole (n, n) block's lines then stop fitting the caches and the TLB
(80-joint chain, N = 2000, prefaulted output: 9.1 instead of 20.5 µs per sample; 40 joints
2.7 instead of 2.9; 20 joints, untiled, 0.39 where 8 rows at a time cost 0.49)."""


def forward_dynamics_aligned(model: Model, q: Array, rhs: Array) -> Array | None:
    """X (N, nq) or (N, nq, m) solving M(q) X = rhs for q (N, nq), rhs (N, nq) or
    (N, nq, m) (m right-hand sides per sample), chunk by chunk; None when M is not positive
    definite at some sample."""
    out = np.empty(rhs.shape)
    # The factorization reads the lower triangle and overwrites it (between branches too).
    for rows, M in _mass_matrix_chunks(model, q, for_cholesky=True):
        # The whole working width (the samples beyond the chunk's solve for 0), as rows
        # (nq, [m,] B).
        b = np.zeros((*rhs.shape[1:], M.shape[-1]))
        B = rows.stop - rows.start
        b[..., :B] = np.moveaxis(rhs[rows], 0, -1)
        x, definite = cholesky_solve_rows(M, b)
        if not np.all(definite[:B]):
            return None
        out[rows] = np.moveaxis(x[..., :B], -1, 0)
    return out


def _mass_matrix_chunks(
    model: Model, q: Array, for_cholesky: bool = False
) -> Iterator[tuple[slice, Array]]:
    """(rows, M_q (nq, nq, B)) for the chunks of q (N, nq), in one reused block (valid until
    the next chunk); B ≥ the chunk's samples is the working width, a multiple of fast.LANES.
    ``for_cholesky``: only the lower triangle (without coupled mimic joints), and the block
    may be overwritten."""
    K = crba_model(model)
    blocks, scratch = _take_working_arrays(K, for_cholesky)
    try:
        yield from _chunks(model, K, q, for_cholesky, blocks, scratch)
    finally:
        _keep_working_arrays(K, for_cholesky, blocks, scratch)


def _chunks(
    model: Model,
    K: CrbaModel,
    q: Array,
    for_cholesky: bool,
    blocks: dict[int, Array],
    scratch: dict[int, tuple[Array, ...]],
) -> Iterator[tuple[slice, Array]]:
    """The body of :func:`_mass_matrix_chunks`, with its working arrays."""
    n, N = model.n_joints, q.shape[0]
    lower_only = for_cholesky and not K.mimic
    # equal chunks at one width (Talos, N = 1e4: 14 chunks of 714 or 715 at width 720)
    bounds, B = fast.chunk_bounds(N, _chunk_size(n))
    for start, stop in pairwise(bounds):
        # joint_mass_matrix writes the tree's entries, the same ones every time, so a zeroed
        # block is reused (cheaper than fresh pages); what else was written is zeroed again:
        # the lower triangle between branches after a factorization, the merged mimic rows.
        if B not in blocks:
            blocks[B] = np.zeros((n, n, fast.row_length(B, _PAD)))[:, :, :B]
        elif K.mimic and for_cholesky:
            blocks[B].fill(0.0)
        elif K.mimic:
            blocks[B][K.between_merged] = 0.0
        elif for_cholesky:
            blocks[B][K.between_lower] = 0.0
        # θ (n, B) = S q + offset as rows, θ = 0 past the samples (S q is exact: one
        # nonzero term per row).
        theta = np.zeros((n, B))
        if K.theta_is_q:
            theta[:, : stop - start] = q[start:stop].T
        else:
            np.matmul(K.coordinate, q[start:stop].T, out=theta[:, : stop - start])
            if K.offset is not None:
                theta[:, : stop - start] += K.offset
        M = joint_mass_matrix(K, theta, blocks[B], scratch, upper=not lower_only)
        yield slice(start, stop), coordinate_mass_matrix(K, M)


_WORKING = threading.local()
"""Per thread, for each mode (for_cholesky), the working arrays of the last call:
(CrbaModel, blocks, scratch). Fresh pages cost more than the arithmetic on them (a quarter
of the time on the Panda), so consecutive calls for a model reuse them."""

WORKING_BYTES = 32 * 2**20
"""Working arrays up to this size are kept for the next call in the thread."""


def _take_working_arrays(
    K: CrbaModel, for_cholesky: bool
) -> tuple[dict[int, Array], dict[int, tuple[Array, ...]]]:
    """The kept working arrays for K in this mode, taken out (a nested call gets fresh ones),
    or fresh ones."""
    kept = getattr(_WORKING, "arrays", {})
    entry = kept.pop(for_cholesky, None)
    if entry is not None and entry[0] is K:
        return entry[1], entry[2]
    return {}, {}


def _keep_working_arrays(
    K: CrbaModel,
    for_cholesky: bool,
    blocks: dict[int, Array],
    scratch: dict[int, tuple[Array, ...]],
) -> None:
    """Keep the working arrays of this call for the next one in the thread (if small)."""
    size = sum(b.base.nbytes for b in blocks.values())
    size += sum(
        a.base.nbytes for work in scratch.values() for a in work if isinstance(a, np.ndarray)
    )
    if size <= WORKING_BYTES:
        if not hasattr(_WORKING, "arrays"):
            _WORKING.arrays = {}
        _WORKING.arrays[for_cholesky] = (K, blocks, scratch)


def joint_mass_matrix(
    K: CrbaModel,
    theta: Array,
    M: Array,
    scratch: dict[int, tuple] | None = None,
    upper: bool = True,
) -> Array:
    """Fill M (n, n, B) (zero off the tree) with M_θ at the joint positions theta (n, B), by
    the CRBA in the aligned frames (the merged mimic leaves already in their coordinates'
    rows and columns, their own left out); returns M. ``scratch`` keeps the working arrays
    between calls (fresh pages cost more than the arithmetic on them), and with them the
    recursion's steps bound to their views (slicing costs as much as a short step);
    ``upper=False`` leaves the upper triangle alone."""
    with _small_ufunc_buffer():
        return _joint_mass_matrix(K, theta, M, scratch, upper)


def _joint_mass_matrix(
    K: CrbaModel,
    theta: Array,
    M: Array,
    scratch: dict[int, tuple] | None,
    upper: bool,
) -> Array:
    """The body of :func:`joint_mass_matrix`."""
    n, B = theta.shape
    if scratch is None or B not in scratch:
        work = (
            _rows((5,), n * B),
            _rows((K.n_slots, 25), B),
            _rows((2, 14), n * B),
            _rows((n, 3), B),
            _rows((n,), B),
            {},
        )
        # The constant rows: z[4] = 1 and Ic[:, 24] = 1 (the parent's own body).
        work[0][4] = 1.0
        work[1][:, 24] = 1.0
        if scratch is not None:
            scratch[B] = work
    else:
        work = scratch[B]
    trig_rows, Ic, F_rows, R, theta_rows, steps = work
    # trig[:, i] (5, B): z = (cos θ, sin θ, sin² θ, cos θ sin θ, 1) of joint i (the double
    # angle's products are folded into the constant matrices), for the turns below another
    # joint (rows lo..hi−1, contiguous per component); a sliding leaf's z = (d, d², 0, 0, 1).
    trig = trig_rows.reshape(5, n, B)
    lo, hi = K.turned
    # cos θ, sin θ from t = tan(θ/2) (fast.cos_sin: one transcendental instead of two).
    c, s, s_s, c_s = trig[0, lo:hi], trig[1, lo:hi], trig[2, lo:hi], trig[3, lo:hi]
    fast.cos_sin(theta[lo:hi], c, s)
    # sin² θ and cos θ sin θ for the rotational inertias.
    np.multiply(s, s, out=s_s)
    np.multiply(c, s, out=c_s)
    # A sliding leaf's z = (d, d², 0, 0, 1).
    if len(K.sliding_leaves):
        d = theta[K.sliding_leaves]
        trig[0, K.sliding_leaves] = d
        trig[1, K.sliding_leaves] = d * d
        trig[2:4, K.sliding_leaves] = 0.0
    # The slides of the joints with children read θ from the working rows.
    if not np.all(K.revolute | K.leaf):
        np.copyto(theta_rows, theta)
    # The recursion's steps, bound once to the views of this M and these working arrays
    # (one set per ``upper``, rebound when M is another block).
    if upper not in steps or steps[upper][0] is not M:
        steps[upper] = (M, _recursion_steps(K, trig, Ic, F_rows, R, theta_rows, M, upper))
    for step in steps[upper][1]:
        step()
    return M


def _recursion_steps(
    K: CrbaModel,
    trig: Array,
    Ic: Array,
    F_rows: Array,
    R: Array,
    theta: Array,
    M: Array,
    upper: bool,
) -> list[Callable[[], object]]:
    """The steps of the CRBA from the leaves (see :func:`joint_mass_matrix`), each a numpy
    call bound to its views of the working arrays: trig (5, n, B), Ic (slots, 25, B),
    F_rows (2, 14, n B), R (n, 3, B), theta (n, B), M (n, n, B); the output last and
    positional (a keyword would be a dict copy per call of the partial)."""
    n, B = theta.shape
    steps: list[Callable[[], object]] = []
    # Ic[i] (25, B): extended rows of the composite inertia: parameters (0..9), turn products
    # (10..23), 1 (24). Parents are written by a child; leaves are their constant body.
    # F[d % 2][:, j] (14, B): Fⱼ = Icⱼ ξⱼ (rows 0..5) in the frame of the joint being processed
    # (at depth d), and the turn products (6..13); the parent's frame is the other buffer.
    F = F_rows.reshape(2, 14, n, B)
    for i in reversed(range(n)):
        p = K.parent[i]
        Fd = F[K.depth[i] % 2]
        # M_ii = ξᵢᵀ Icᵢ ξᵢ (Izz, or m for a slide); M_ij = ξᵢᵀ F_j for j below i in its
        # subtree (every F_j now in the frame of i).
        if K.leaf[i]:
            # A folded mimic leaf is in its coordinate leaf's constants (M_θ[j, j] unused).
            if K.folded[i]:
                continue
            steps.append(partial(np.copyto, M[i, i], K.leaf_diagonal[i]))
            if p < 0:
                continue
            # A leaf's Fᵢ in the parent frame and its Ic_λ share, linear in z; the mimic
            # leaves merged into it (computed before it, their index is higher).
            Fp, own, shared = F[1 - K.depth[i] % 2], K.wrench_rows[i], K.inertia_rows[i]
            steps.append(_trimmed_product_step(K.W_leaf_own[i, own], trig[:, i], Fp[own, i]))
            for j, multiplier in K.merged[i]:
                if not K.folded[j]:
                    steps.append(partial(_add_scaled, Fp[own, i], multiplier, Fp[own, j]))
            steps.append(
                _trimmed_product_step(
                    K.W_leaf_inertia[i, shared], trig[:, i], Ic[K.slot[p], shared], K.first[i]
                )
            )
            continue
        Ici = Ic[K.slot[i]]
        steps.append(partial(np.copyto, M[i, i], Ici[IZZ if K.revolute[i] else M_]))
        for start, stop in K.carried[i]:
            row = Fd[TZ if K.revolute[i] else FZ, start:stop]
            steps.append(partial(np.copyto, M[start:stop, i], row))
            if upper:
                steps.append(partial(np.copyto, M[i, start:stop], row))
        if p < 0:
            continue
        # Below a root, only the rows ξ_λᵀ of Fᵢ, the F_j and Ic_λ (``own``, ``shared``).
        Fp, own, shared = F[1 - K.depth[i] % 2], K.wrench_rows[i], K.inertia_rows[i]
        # Fᵢ = Icᵢ ξᵢ straight to the parent frame, from the turn products of Icᵢ.
        if K.revolute[i]:
            steps.append(
                partial(
                    np.multiply,
                    Ici[None, 0:4],
                    trig[0:2, i, None, :],
                    Ici[10:18].reshape(2, 4, B),
                )
            )
            steps.append(
                partial(
                    np.multiply,
                    Ici[None, 4:7],
                    trig[2:4, i, None, :],
                    Ici[18:24].reshape(2, 3, B),
                )
            )
            steps.append(_trimmed_product_step(K.W_own[i, own], Ici, Fp[own, i]))
        else:
            steps.append(_trimmed_product_step(K.W_own[i, own, :10], Ici[:10], Fp[own, i]))
            steps.append(partial(_translate_inertia, Ici, theta[i]))
            steps.append(partial(np.copyto, Ici[10:24], 0.0))
        # The columns below i to the parent frame: F ← Ad_{H⁻¹}ᵀ Adᵀ_{exp(ξθ)⁻¹} F.
        for start, stop in K.carried[i]:
            Fs = Fd[:, start:stop]
            if K.root_carry[i]:
                # Into a root's frame, only M_λj = ξ_λᵀ F_j: c (a₀ · F_j) + s (a₁ · F_j) +
                # a₂ · F_j, the three dot products by one (3, 6) product per column.
                Rs = R[: stop - start]
                steps.append(_trimmed_product_step(K.W_root[i], Fs[:6].transpose(1, 0, 2), Rs))
                steps.append(partial(np.multiply, Rs[:, 0:2], trig[0:2, i], Rs[:, 0:2]))
                steps.append(partial(np.add, Rs[:, 0], Rs[:, 1], Rs[:, 0]))
                steps.append(partial(np.add, Rs[:, 0], Rs[:, 2], Fp[own.start, start:stop]))
                continue
            if K.revolute[i]:
                cs = trig[0:2, i, None, None, :]
                steps.append(
                    partial(np.multiply, Fs[None, :4], cs, Fs[6:14].reshape(2, 4, stop - start, B))
                )
            else:
                steps.append(partial(np.multiply, Fs[:4], theta[i], Fs[6:10]))
                steps.append(partial(np.copyto, Fs[10:14], 0.0))
            # One (6, 14) @ (14, B) product per column, batched in one call: each stays
            # below OpenBLAS's threading threshold (threads only contend on a loaded machine).
            steps.append(
                _trimmed_product_step(
                    K.W_wrench[i], Fs.transpose(1, 0, 2), Fp[:6, start:stop].transpose(1, 0, 2)
                )
            )
        # Ic_λ (+)= P_i · (joint motion of Icᵢ).
        steps.append(
            _trimmed_product_step(K.W_inertia[i, shared], Ici, Ic[K.slot[p], shared], K.first[i])
        )
    return steps


def _trimmed_product_step(
    W: Array, X: Array, out: Array, first: bool = True
) -> Callable[[], object]:
    """The step out = W @ X (or out += W @ X when not ``first``) for a constant W (m, k) and
    X (..., k, B), without the columns of W that are 0 before its first nonzero column and
    after its last (and X's rows there): a turn's products replace the rows it turns
    (Panda: the matrix products' multiply-adds −30 %)."""
    used = np.flatnonzero(np.any(W != 0.0, axis=0))
    used_rows = slice(int(used[0]), int(used[-1]) + 1) if len(used) else slice(0, 1)
    W_used, X_used = W[:, used_rows].copy(), X[..., used_rows, :]
    if first:
        return partial(np.matmul, W_used, X_used, out)
    return partial(_add_product, out, W_used, X_used)


def _add_scaled(out: Array, multiplier: float, x: Array) -> None:
    """out += multiplier x."""
    out += multiplier * x


def _add_product(out: Array, A: Array, x: Array) -> None:
    """out += A @ x."""
    out += A @ x


def coordinate_mass_matrix(K: CrbaModel, M: Array) -> Array:
    """M_q = Sᵀ M_θ S (nq, nq, B) from M_θ (n, n, B), merged in place: each coupled mimic
    joint's row, then column, added (× multiplier) to its coordinate's; then the
    coordinates' rows and columns (a view when they come first). Mimic leaves merged in
    the recursion (``K.merged``) are already in their coordinates' rows and columns."""
    nq = len(K.primary)
    if not K.mimic:
        return M if M.shape[0] == nq else M[:nq, :nq]
    with _small_ufunc_buffer():
        for j, a, multiplier in K.mimic:
            M[a] += multiplier * M[j]
        for j, a, multiplier in K.mimic:
            M[:, a] += multiplier * M[:, j]
    if np.array_equal(K.primary, np.arange(nq)):
        return M[:nq, :nq]
    return M[np.ix_(K.primary, K.primary)]


def cholesky_solve_rows(A: Array, b: Array) -> tuple[Array, NDArray[np.bool_]]:
    """x (n, B) or (n, m, B) with A x = b for A (n, n, B) symmetric (lower triangle read and
    overwritten by L of A = L Lᵀ, but for its diagonal) and b (n, B), or (n, m, B) for m
    right-hand sides, and ``definite`` (B,): whether A is positive definite at each sample (x
    is meaningless where not). Left-looking, column by column, elementwise over B:
    L_jj = √(A_jj − Σ_k L_jk²) and L_ij = (A_ij − Σ_k L_ik L_jk) / L_jj for i > j (k < j)."""
    n, B = b.shape[0], b.shape[-1]
    # a column of L against the rows of x: (rows, B), or (rows, 1, B) for m right-hand sides
    per_rhs = (slice(None),) + (None,) * (b.ndim - 2)
    inv_diag = np.ones((n, B))
    with np.errstate(invalid="ignore", divide="ignore", over="ignore"), _small_ufunc_buffer():
        for j in range(n):
            # Column j (on and below the diagonal) less the columns before it.
            if j:
                A[j:, j] -= np.einsum("ikb,kb->ib", A[j:, :j], A[j, :j])
            # 1 / L_jj, and the column below it scaled by it.
            np.sqrt(A[j, j], out=inv_diag[j])
            np.divide(1.0, inv_diag[j], out=inv_diag[j])
            A[j + 1 :, j] *= inv_diag[j]
        # A pivot ≤ 0 (or NaN after one) leaves a 1 / L_jj that is not finite and > 0.
        definite = np.all((inv_diag > 0.0) & (inv_diag < np.inf), axis=0)
        x = b.copy()
        # L y = b, column by column.
        for j in range(n):
            x[j] *= inv_diag[j]
            x[j + 1 :] -= A[j + 1 :, j][per_rhs] * x[j]
        # Lᵀ x = y, column by column of Lᵀ (row j of L).
        for j in reversed(range(n)):
            x[j] *= inv_diag[j]
            x[:j] -= A[j, :j][per_rhs] * x[j]
    return x, definite


@contextmanager
def _small_ufunc_buffer() -> Iterator[None]:
    """numpy's ufunc buffer at _BUFSIZE elements inside the block, restored after."""
    previous = np.setbufsize(_BUFSIZE)
    try:
        yield
    finally:
        np.setbufsize(previous)


def _chunk_size(n: int) -> int:
    """Samples per chunk for a tree of n joints."""
    return min(CHUNK, max(128, CHUNK_ENTRIES // max(n, 1)))


def _rows(shape: tuple[int, ...], B: int) -> Array:
    """An uninitialized (*shape, B) array whose rows are padded to :func:`fast.row_length`
    (B, _PAD), spread over the cache sets."""
    return np.empty((*shape, fast.row_length(B, _PAD)))[..., :B]


def _translate_inertia(p: Array, d: Array) -> None:
    """p ← parameters of the inertia moved by Tz(d), in place: h ← h + m d e_z,
    I_O ← I_O − (d e_z) hᵀ − h (d e_z)ᵀ + 2 d h_z I + m d² (I − e_z e_zᵀ)."""
    extra = d * (2.0 * p[HZ] + p[M_] * d)
    p[IXX] += extra
    p[IYY] += extra
    p[IXZ] -= d * p[HX]
    p[IYZ] -= d * p[HY]
    p[HZ] += p[M_] * d

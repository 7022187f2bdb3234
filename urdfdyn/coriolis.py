"""The Christoffel Coriolis matrix in O(n²) per sample, vectorized over the batch (issue 6).

Everything is in the root (spatial) frame. With Sⱼ the spatial twist of joint j, Vₗ the
spatial twist of body l, Iₗ its spatial inertia and hₗ = Iₗ Vₗ its momentum, the body
Jacobian columns are the Sⱼ of the joints carrying l, Ṡⱼ = [Vⱼ, Sⱼ] and
İₗ = −ad_{Vₗ}ᵀ Iₗ − Iₗ ad_{Vₗ}. Then

    C = Σₗ Jₗᵀ (Iₗ J̇ₗ + Bₗ Jₗ),    Bₗ = ½ (İₗ + X(hₗ)),    X(h) s = −ad_sᵀ h,

is the Christoffel matrix: C + Cᵀ = Ṁ (B + Bᵀ = İ, X skew), C q̇ = Σ Jᵀ(I J̇ q̇ − ad_Vᵀ h)
(the velocity terms of Newton–Euler), and C(q, x) y = C(q, y) x (the difference
Σₗ Jₗᵀ(Iₗ(J̇ₗ(x) y − J̇ₗ(y) x) − Iₗ [Vₗ(x), Vₗ(y)]) vanishes), which together fix Γ uniquely.
Every term is linear in the body, so composites summed from the leaves, Icⱼ = Σ_{l ⊒ j} Iₗ and
Bcⱼ = ½ (İcⱼ + X(hcⱼ)), give for i carrying j (i = j included)

    C_ij = Sᵢᵀ (Icⱼ Ṡⱼ + Bcⱼ Sⱼ) = Sᵢ · Fⱼ,
    C_ji = Sⱼᵀ (Icⱼ Ṡᵢ + Bcⱼ Sᵢ) = Ṡᵢ · Pⱼ + Sᵢ · Gⱼ,    Pⱼ = Icⱼ Sⱼ, Gⱼ = Bcⱼᵀ Sⱼ,

and zero between branches: O(n) per joint plus a 6-vector dot product per pair.

An inertia in the root frame is stored by its mass m, first moment c = Σ m r and rotational
inertia J = Σ m (|r|² I − r rᵀ) about the root origin, I = [[m I₃, −ĉ], [ĉ, J]]; with
V = (v, ω) its motion gives ċ = m v + ω × c (which is also the linear momentum) and
J̇ = ω̂ J − J ω̂ + 2 (c·v) I₃ − v cᵀ − c vᵀ. For a twist s = (u, w) this makes

    Fⱼ = (m u' + w' × c + w × ċ,  c × u' + J w' + ½ J̇ w + ½ w × τ)
    Gⱼ = (0,                      ċ × u + ½ J̇ w − ½ w × τ)
    Pⱼ = (m u + w × c,            c × u + J w)

with (u, w) = Sⱼ, (u', w') = Ṡⱼ, τ the angular part of hcⱼ and (m, c, J, ċ, J̇) composite.
J̇ and τ enter only through N = ½ J̇ − ½ τ̂ (½ J̇ w + ½ w × τ = N w and ½ J̇ w − ½ w × τ = Nᵀ w,
J̇ symmetric, τ̂ skew), and with E = ½ tr(J) I − J (so that J = tr(E) I − E, E = Σ m r rᵀ for
point masses), N = −ω̂ E + (c·v) I − v cᵀ = ω̂ J' + (c·v) I − v cᵀ, J' = J − ½ tr(J) I (for a
point mass m at r moving at ṙ = v + ω × r: ½ J̇ − ½ τ̂ = m ((r·ṙ) I − ṙ rᵀ)). N and J' are
linear in the body like J, so each body stores (c, ċ, J', N), J' = R J'_com Rᵀ − c cᵀ/m
(J'_com = J_com − ½ tr(J_com) I in the body's axes: a rotation keeps the trace), the composites
are their sums, J = J' − tr(J') I, and

    Fⱼ = (m u' + w' × c + w × ċ, c × u' + J w' + N w),    Gⱼ = (0, ċ × u + Nᵀ w).

Coupled mimic joints map to coordinates by C_q = Kᵀ C_θ K (K the coordinate matrix). When
every mimic joint j is a leaf beside its coordinate's joint a (a leaf too, as the Panda's
fingers), the merge is done on the vectors instead: for x carrying both,
C_xa + m C_xj = Sₓ · (Fₐ + m Fⱼ) and C_ax + m C_jx = Ṡₓ · (Pₐ + m Pⱼ) + Sₓ · (Gₐ + m Gⱼ), and
C_aa + m² C_jj on the diagonal (a and j are unrelated), so the pairs are taken over nq joints.

Arrangement for throughput (as in :mod:`urdfdyn.fast`):

1. joint frames turned so that every axis is z: the joint motion turns two columns of the
   root rotation in the pose recursion (cos θ, sin θ from tan(θ/2), :func:`fast.cos_sin`:
   one transcendental instead of two), the only step that runs joint by joint besides
   the sums over parents; the constant parts R_H, p_H and R J'_com, R c' are one matrix
   product per joint; the sums over the ancestors (body twists) and over the subtrees
   (composites) are one product per component with a constant 0/1 matrix (in-place sums
   between joints of one array would make numpy copy its operand: their extents
   interleave);
2. everything else on (component, joint, sample) arrays, one contiguous row per component
   (numpy's operations on strided or broadcast rows cost about twice as much), so that each
   formula above is a few vector operations over all joints and samples; the terms in w
   only over the joints up to the last revolute one (w = 0 for a prismatic joint), Ṡᵢ not
   for root joints (Ṡᵢ = [Sᵢ θ̇ᵢ, Sᵢ] = 0), Pⱼ and Gⱼ not for them either (no ancestor: not
   read); products go to one kept buffer rather than a fresh array each, and the results
   Fⱼ, Pⱼ, Gⱼ to the memory of the body inertias (dead once the composites are summed);
3. the pair products as B small (k × 6)(6 × k) and (k × 9)(9 × k) matrix products, which
   leave the result samples-first;
4. chunks of equal width, a multiple of ``fast.LANES`` samples, near ``CHUNK_ROWS // n`` (or
   fewer, to keep the working arrays within ``CHUNK_BYTES``), whose arrays are kept from
   chunk to chunk and for the next call in the thread (fresh pages cost a fault each).

The same terms without the velocity give the mass matrix, M_ij = Sᵢ · Pⱼ for i carrying j
(:func:`mass_matrix_chunked`): one 6-vector dot product per pair, the result samples-first.
The CRBA of :mod:`urdfdyn.fast_crba` carries each column through every joint between the
two, and is faster on short branches; this is the path of long chains
(:func:`root_frame_mass_matrix_pays`).
"""

from __future__ import annotations

import threading
from collections.abc import Iterator
from dataclasses import dataclass
from itertools import pairwise
from weakref import WeakKeyDictionary

import numpy as np
from numpy.typing import NDArray

from .fast import LANES, chunk_bounds, cos_sin, rotation_taking_z_to
from .kinematics import ancestry
from .model import Model
from .spatial import adjoint, first_moment, pose

Array = NDArray[np.float64]

CHUNK_ROWS = 12000
"""Joint-samples per chunk: a chunk holds at most ``CHUNK_ROWS // n`` samples, so that each
component row has about this many entries whatever the robot; long enough to amortize each
vector operation's call (measured: the Panda, n = 9, is faster at 1000 to 1300 samples than
at 800)."""

CHUNK_BYTES = 10 * 2**20
"""... and at most this many bytes of working arrays, so that larger trees take shorter
chunks (measured: Talos reduced, n = 32, is fastest near 220 samples: 10 MiB)."""


@dataclass(frozen=True)
class CoriolisConstants:
    """Per-joint constants in the aligned joint frames C'ᵢ (Cᵢ turned so that the axis is z):
    ``home`` (n, 4, 3) the pose (R, p) of C'ᵢ in C'_λ(i) at θ = 0, as Rᵀ over p;
    ``inertia_moment`` (n, 4, 3): J_com − ½ tr(J_com) I over the first moment m r, with J_com
    the rotational inertia about the centre of mass in the axes of C'ᵢ; ``mass`` (n,),
    ``inverse_mass`` (n,) (0 for a massless body); ``revolute`` (n,), ``prismatic`` the indices
    of the prismatic joints, ``turning`` one past the last revolute joint (the joints from it on
    have w = 0), ``subtree`` (n, n): 1 where the row's joint carries the column's (itself
    included), ``carried_by`` its transpose, ``rates`` the span (first, one past the last) of
    the joints with a parent (Ṡᵢ = 0 on the others), ``carriers`` that of the joints that carry
    another joint (wᵢ read in the pairs C_ji), ``carried`` the first joint with a parent (Pⱼ, Gⱼ
    from it on), ``composite_mass`` (n,) the mass of each subtree, ``parent`` (n,);
    ``lower_runs`` the entries (i, j) of an n × n matrix where j strictly carries i
    (:func:`~urdfdyn.kinematics.ancestry`), ``unrelated_runs`` those where neither carries the
    other, as runs (row, first column, one past the last) along the rows; ``primary`` (nq,) the
    joint of each coordinate (``primary_first``: 0..nq−1), ``mimic`` (joint, its coordinate's
    joint, multiplier) of every coupled mimic joint; ``leaf_mimic``: every mimic joint a leaf
    beside its coordinate's joint (a leaf too), the coordinates' joints first with multiplier 1,
    so the pairs are taken on the merged joints ``merged_joints`` (``merged_span``: the span of
    them and their mimic joints) with the runs ``merged_lower_runs``, ``merged_unrelated_runs``
    of an nq × nq matrix; θ = K q + ``offset`` (n,) (None if zero) with K the
    ``coordinate_matrix`` (n, nq)."""

    home: Array
    inertia_moment: Array
    mass: Array
    inverse_mass: Array
    revolute: NDArray[np.bool_]
    prismatic: NDArray[np.int64]
    composite_mass: Array
    parent: NDArray[np.int64]
    lower_runs: tuple[tuple[int, int, int], ...]
    unrelated_runs: tuple[tuple[int, int, int], ...]
    primary: NDArray[np.int64]
    primary_first: bool
    mimic: tuple[tuple[int, int, float], ...]
    turning: int
    subtree: Array
    carried_by: Array
    rates: tuple[int, int]
    carriers: tuple[int, int]
    carried: int
    leaf_mimic: bool
    merged_joints: tuple[int, ...]
    merged_span: tuple[int, int]
    merged_lower_runs: tuple[tuple[int, int, int], ...]
    merged_unrelated_runs: tuple[tuple[int, int, int], ...]
    coordinate_matrix: Array
    offset: Array | None


_CONSTANTS: WeakKeyDictionary[Model, CoriolisConstants] = WeakKeyDictionary()


def _runs(mask: NDArray[np.bool_]) -> tuple[tuple[int, int, int], ...]:
    """The true entries of a square mask as runs (row, first column, one past the last)."""
    runs = []
    for row, entries in enumerate(mask):
        # Edges of the runs: where the row turns true (starts) and false (stops).
        edges = np.flatnonzero(np.diff(np.concatenate([[False], entries, [False]]).astype(int)))
        runs += [(row, int(a), int(b)) for a, b in zip(edges[::2], edges[1::2], strict=True)]
    return tuple(runs)


def _span(mask: NDArray[np.bool_]) -> tuple[int, int]:
    """(first, one past the last) true entry of mask, (0, 0) if none."""
    true = np.flatnonzero(mask)
    return (int(true[0]), int(true[-1]) + 1) if true.size else (0, 0)


def constants(model: Model) -> CoriolisConstants:
    """The aligned constants of ``model`` (computed once per model, then cached)."""
    if model in _CONSTANTS:
        return _CONSTANTS[model]
    n = model.n_joints
    revolute = np.array([j.type != "prismatic" for j in model.joints], dtype=bool)
    # The joint's axis a: ξ = (0, a) revolute, (a, 0) prismatic (through the frame origin).
    axes = np.where(revolute[:, None], model.joint_twist[:, 3:], model.joint_twist[:, :3])
    R = [rotation_taking_z_to(a / np.linalg.norm(a)) for a in axes]
    R_home, p_home = np.empty((n, 3, 3)), np.empty((n, 3))
    mass, moment, inertia = np.empty(n), np.empty((n, 3)), np.empty((n, 3, 3))
    inverse_mass = np.empty(n)
    for i in range(n):
        p = model.joint_parent[i]
        R_parent = np.eye(3) if p < 0 else R[p]
        # H = R_λᵀ g_{λ(i),i}(0) Rᵢ: home pose between the aligned frames.
        H = pose(R_parent.T, np.zeros(3)) @ model.joint_home[i] @ pose(R[i], np.zeros(3))
        R_home[i], p_home[i] = H[:3, :3], H[:3, 3]
        # Inertia in C'ᵢ: Adᵀ_R Mᵢ Ad_R = [[m I, −ĉ], [ĉ, J]].
        Ad_R = adjoint(pose(R[i], np.zeros(3)))
        M = Ad_R.T @ model.body_inertia[i] @ Ad_R
        mass[i] = M[0, 0]
        moment[i] = first_moment(M)
        # Rotational inertia about the centre of mass: J − (|c|² I − c cᵀ)/m.
        inverse_mass[i] = 1.0 / mass[i] if mass[i] > 0 else 0.0
        c = moment[i]
        inertia[i] = M[3:, 3:] - inverse_mass[i] * (c @ c * np.eye(3) - np.outer(c, c))
    # J_com − ½ tr(J_com) I (the body's J' = J − ½ tr(J) I is R (this) Rᵀ − c cᵀ/m).
    inertia_shifted = inertia - 0.5 * np.trace(inertia, axis1=1, axis2=2)[:, None, None] * np.eye(3)
    carries = ancestry(model)
    composite_mass = carries.astype(float) @ mass  # Σ over the subtree of each joint
    strict_below = (carries & ~np.eye(n, dtype=bool)).T
    # The joint of each coordinate, and (joint, its coordinate's joint, multiplier) of every
    # coupled mimic joint.
    primary, mimic = model.coordinate_joint_indices, model.coupled_mimics
    # Every coupled mimic joint a leaf beside its coordinate's joint (itself a leaf, the
    # coordinates' joints first with multiplier 1): the pairs are taken on the merged joints.
    parent = model.joint_parent
    leaf = ~np.any(carries & ~np.eye(n, dtype=bool), axis=1)
    leaf_mimic = (
        bool(mimic)
        and np.array_equal(primary, np.arange(model.nq))
        and bool(np.all(model.joint_multiplier[primary] == 1.0))
        and all(leaf[j] and leaf[a] and parent[j] == parent[a] for j, a, _ in mimic)
    )
    carries_q = carries[: model.nq, : model.nq]
    result = CoriolisConstants(
        np.concatenate([np.swapaxes(R_home, 1, 2), p_home[:, None, :]], axis=1),
        np.concatenate([inertia_shifted, moment[:, None, :]], axis=1),
        mass,
        inverse_mass,
        revolute,
        np.flatnonzero(~revolute),
        composite_mass,
        model.joint_parent,
        _runs(strict_below),
        _runs(~(carries | carries.T)),
        primary,
        bool(np.array_equal(primary, np.arange(model.nq))),
        mimic,
        int(np.flatnonzero(revolute)[-1]) + 1 if revolute.any() else 0,
        carries.astype(float),
        carries.T.astype(float),
        _span(parent >= 0),
        _span(~leaf),
        int(np.argmax(parent >= 0)) if np.any(parent >= 0) else n,
        leaf_mimic,
        tuple(sorted({a for _, a, _ in mimic})),
        _span(np.isin(np.arange(n), [x for j, a, _ in mimic for x in (j, a)])),
        _runs((carries_q & ~np.eye(model.nq, dtype=bool)).T),
        _runs(~(carries_q | carries_q.T)),
        model.coordinate_matrix,
        model.joint_offset.copy() if np.any(model.joint_offset) else None,
    )
    _CONSTANTS[model] = result
    return result


def coriolis_matrix_chunked(model: Model, q: Array, qd: Array) -> Array:
    """C (N, nq, nq) for q, qd (N, nq), chunk by chunk; C_q = Sᵀ C_θ S with S the coupling
    :attr:`~urdfdyn.model.Model.coordinate_matrix`."""
    cc = constants(model)
    C = np.empty((q.shape[0], model.nq, model.nq))
    for rows, work in _chunks(cc, q.shape[0]):
        b = rows.stop - rows.start
        _joint_rows(cc, q[rows], work["theta"], offset=True)
        _joint_rows(cc, qd[rows], work["theta_d"])
        _chunk(cc, work["theta"], work["theta_d"], work)
        if cc.mimic and not cc.leaf_mimic:
            C_theta = _pairs(cc, work, b, cc.lower_runs, cc.unrelated_runs, work["C"][:b])
            _to_coordinates(cc, C_theta, C[rows])
        elif cc.mimic:
            _leaf_mimic_pairs(cc, work, b, C[rows])
        else:
            _pairs(cc, work, b, cc.lower_runs, cc.unrelated_runs, C[rows])
    return C


ROOT_FRAME_DEPTH = 16
"""The mass matrix takes :func:`mass_matrix_chunked` when the joints carry on average at least
this many joints (themselves included; a chain of n: (n + 1) / 2), else the CRBA of
:mod:`urdfdyn.fast_crba`. Measured on 2026-12-20 (generated chains, N = 2000, three runs, each
in its own process): the root-frame pairs 1.25–1.65 times as fast on a 40-joint chain and
1.13–1.32 on an 80-joint one, 0.8–1.4 on a 20-joint one; 0.4–0.55 times on binary trees of
15 to 63 joints, Talos and the Panda (the CRBA is faster on short branches)."""


def root_frame_mass_matrix_pays(model: Model) -> bool:
    """Whether the mass matrix of ``model`` is faster by :func:`mass_matrix_chunked`
    (long chains: see ``ROOT_FRAME_DEPTH``); decided once per model."""
    pays = _ROOT_FRAME_PAYS.get(model)
    if pays is None:
        n = model.n_joints
        pays = n > 0 and bool(ancestry(model).sum() >= ROOT_FRAME_DEPTH * n)
        _ROOT_FRAME_PAYS[model] = pays
    return pays


_ROOT_FRAME_PAYS: WeakKeyDictionary[Model, bool] = WeakKeyDictionary()


def mass_matrix_chunked(model: Model, q: Array) -> Array:
    """M (N, nq, nq) for q (N, nq), chunk by chunk, from the root-frame terms of the Coriolis
    matrix above: M_ij = Sᵢ · Pⱼ for i carrying j (Pⱼ = Icⱼ Sⱼ), M_ji = M_ij, zero between
    branches; M_q = Kᵀ M_θ K. The pairs are B small (n × 6)(6 × n) products that leave the
    samples first: a 6-vector dot product per pair and no transposing copy, where
    :mod:`urdfdyn.fast_crba` carries a column through every joint between the two, so this
    is the faster one on long chains (:func:`root_frame_mass_matrix_pays`)."""
    cc = constants(model)
    M = np.empty((q.shape[0], model.nq, model.nq))
    for rows, work in _chunks(cc, q.shape[0]):
        b = rows.stop - rows.start
        _joint_rows(cc, q[rows], work["theta"], offset=True)
        _mass_chunk(cc, work["theta"], work)
        if not cc.mimic:
            _mass_pairs(cc, work, b, M[rows])
            continue
        _to_coordinates(cc, _mass_pairs(cc, work, b, work["C"][:b]), M[rows])
    return M


def _chunks(cc: CoriolisConstants, N: int) -> Iterator[tuple[slice, dict[str, Array]]]:
    """(rows, working arrays) for each chunk of N samples (:func:`_chunk_bounds`): the arrays
    taken for the call and kept for the next one in the thread after the last chunk (or an
    error)."""
    bounds, W = _chunk_bounds(N, len(cc.parent))
    work = _take_working_arrays(cc, W)
    try:
        for start, stop in pairwise(bounds):
            yield slice(start, stop), work
    finally:
        _keep_working_arrays(cc, W, work)


def _chunk_bounds(N: int, n: int) -> tuple[list[int], int]:
    """The chunks of N samples for n joints: equal, at one working width W, a multiple of
    ``fast.LANES`` (θ = θ̇ = 0 beyond the samples: a sample's products then do not depend on
    where it sits in the batch), near ``CHUNK_ROWS // n`` samples or fewer, to keep the
    working arrays within ``CHUNK_BYTES``."""
    per_chunk = min(CHUNK_ROWS // max(n, 1), CHUNK_BYTES // (8 * _doubles_per_sample(n)))
    return chunk_bounds(N, max(1, per_chunk), LANES)


def _joint_rows(cc: CoriolisConstants, x_q: Array, out: Array, offset: bool = False) -> None:
    """θ = K q (+ offset) (or θ̇ = K q̇) into the rows out (n, W) for the chunk's x_q (b, nq),
    as one product, joints first (K's entries multiply exactly: 0, 1, multipliers;
    :meth:`~urdfdyn.model.Model.joint_positions`), 0 beyond the b samples."""
    b = x_q.shape[0]
    np.matmul(cc.coordinate_matrix, x_q.T, out=out[:, :b])
    if offset and cc.offset is not None:
        out[:, :b] += cc.offset[:, None]
    out[:, b:] = 0.0


def _to_coordinates(cc: CoriolisConstants, X_theta: Array, out: Array) -> None:
    """Kᵀ X_θ K (b, nq, nq) into ``out`` from X_θ (b, n, n) (overwritten): each mimic joint's
    row, then column, added (× multiplier) to its coordinate's; then the coordinates' rows
    and columns."""
    nq = len(cc.primary)
    for j, a, multiplier in cc.mimic:
        X_theta[:, a] += multiplier * X_theta[:, j]
    for j, a, multiplier in cc.mimic:
        X_theta[:, :, a] += multiplier * X_theta[:, :, j]
    if cc.primary_first:
        out[...] = X_theta[:, :nq, :nq]
    else:
        out[...] = X_theta[:, cc.primary][:, :, cc.primary]


def _mass_pairs(cc: CoriolisConstants, work: dict[str, Array], b: int, out: Array) -> Array:
    """M_θ (b, n, n) of the first b samples of a chunk (:func:`_mass_chunk` done) into
    ``out``: Sᵢ · Pⱼ by b (n × 6)(6 × n) products, correct where i carries j; where j
    strictly carries i (``lower_runs``) the entry (j, i) copied across (exactly symmetric),
    zero between branches, a run of columns of a row at a time."""
    S, P = work["S"][:, :, :b], work["F"][:, :, :b]
    M = np.matmul(S.transpose(2, 1, 0), P.transpose(2, 0, 1), out=out)
    for row, first, stop in cc.lower_runs:
        M[:, row, first:stop] = M[:, first:stop, row]
    for row, first, stop in cc.unrelated_runs:
        M[:, row, first:stop] = 0.0
    return M


_WORKING = threading.local()
"""Per thread, the working arrays of the last call: (constants, width, arrays). Fresh pages
cost a fault each on first touch, so consecutive calls for a model reuse them."""

WORKING_BYTES = 32 * 2**20
"""Working arrays up to this size are kept for the next call in the thread."""


def _take_working_arrays(cc: CoriolisConstants, W: int) -> dict[str, Array]:
    """The kept working arrays for cc and width W, taken out (a nested call gets fresh ones),
    or fresh ones."""
    entry = getattr(_WORKING, "arrays", None)
    _WORKING.arrays = None
    if entry is not None and entry[0] is cc and entry[1] == W:
        return entry[2]
    work = _scratch(len(cc.parent), W)
    # Ṡᵢ and wᵢ are written on cc.rates and cc.carriers only: 0 on the other joints.
    work["Sd"][...] = 0.0
    for name in ("mass", "inverse_mass", "composite_mass"):
        work[name][...] = getattr(cc, name)[:, None]
    return work


def _keep_working_arrays(cc: CoriolisConstants, W: int, work: dict[str, Array]) -> None:
    """Keep the working arrays of this call for the next one in the thread (if small)."""
    if work["C"].base.nbytes <= WORKING_BYTES:
        _WORKING.arrays = (cc, W, work)


# Symmetric 3×3 matrices are stored by the rows xx, yy, zz, xy, xz, yz; ENTRY[a][b] is the row
# of entry (a, b).
SYM = ((0, 0), (1, 1), (2, 2), (0, 1), (0, 2), (1, 2))
ENTRY = ((0, 3, 4), (3, 1, 5), (4, 5, 2))

# The arrays of one chunk, by name: joint-major ones for the pose recursion (pose, and the
# products TD over joints, read after it through component-major views), component-major
# ones after it.
_SHAPES = {
    "theta": ("n", "B"),
    "theta_d": ("n", "B"),
    "c": ("n", "B"),
    "s": ("n", "B"),
    "pose": ("n", 4, 3, "B"),
    "xy_s": (2, 3, "B"),
    "TD": ("n", 4, 3, "B"),
    "S": (6, "n", "B"),
    "V": (6, "n", "B"),
    "Sd": (9, "n", "B"),
    "Q": (21, "n", "B"),
    "Qc": (21, "n", "B"),
    "tmp": ("n", "B"),
    "a3": (3, "n", "B"),
    "diagonal": ("n", "B"),
    "p": (3, "n", "B"),
    "mass": ("n", "B"),
    "inverse_mass": ("n", "B"),
    "composite_mass": ("n", "B"),
    "C": ("B", "n", "n"),
    "lower": ("B", "n", "n"),
}


def _doubles_per_sample(n: int) -> int:
    """The size of the working arrays per sample of a chunk (:func:`_scratch`), in doubles."""
    size = {"n": n, "B": 1, "3B": 3}
    return sum(int(np.prod([size.get(x, x) for x in shape])) for shape in _SHAPES.values())


def _scratch(n: int, B: int) -> dict[str, Array]:
    """The arrays of one chunk of width B, as views of one block, reused from chunk to chunk
    and kept for the next call in the thread (:func:`_keep_working_arrays`)."""
    size = {"n": n, "B": B, "3B": 3 * B}
    shapes = {k: tuple(size.get(x, x) for x in shape) for k, shape in _SHAPES.items()}
    block = np.empty(sum(int(np.prod(shape)) for shape in shapes.values()))
    views, at = {}, 0
    for k, shape in shapes.items():
        views[k] = block[at : at + int(np.prod(shape))].reshape(shape)
        at += views[k].size
    # The body inertias Q are read only by the composites: before them Q holds the products
    # Sᵢ θ̇ᵢ of the body twists, after them Fⱼ and (Pⱼ, Gⱼ) (a smaller working set).
    views["S_rate"] = views["Q"][0:6]
    views["F"], views["PG"] = views["Q"][0:6], views["Q"][6:15]
    return views


def _temporary(tmp: Array, like: Array) -> Array:
    """A view of the flat buffer tmp shaped like ``like`` (the products of the helpers below
    go there instead of a fresh array each)."""
    return tmp[: like.size].reshape(like.shape)


def _cross(a: Array, b: Array, out: Array, tmp: Array) -> Array:
    """out = a × b for (3, n, B) component rows (tmp: a flat buffer of n B)."""
    t = _temporary(tmp, out[0])
    for k in range(3):
        k1, k2 = (k + 1) % 3, (k + 2) % 3
        np.multiply(a[k1], b[k2], out=out[k])
        out[k] -= np.multiply(a[k2], b[k1], out=t)
    return out


def _cross_add(a: Array, b: Array, out: Array, tmp: Array) -> Array:
    """out += a × b for (3, n, B) component rows."""
    t = _temporary(tmp, out[0])
    for k in range(3):
        k1, k2 = (k + 1) % 3, (k + 2) % 3
        out[k] += np.multiply(a[k1], b[k2], out=t)
        out[k] -= np.multiply(a[k2], b[k1], out=t)
    return out


def _sym_matvec_add(J: Array, w: Array, out: Array, tmp: Array) -> Array:
    """out += J w for J (6, n, B) symmetric (rows SYM) and w (3, n, B)."""
    t = _temporary(tmp, out[0])
    for a in range(3):
        for b, row in enumerate(ENTRY[a]):
            out[a] += np.multiply(J[row], w[b], out=t)
    return out


def _matvec_add(N: Array, w: Array, out: Array, tmp: Array) -> Array:
    """out += N w for N (3, 3, n, B) and w (3, n, B)."""
    t = _temporary(tmp, out[0])
    for a in range(3):
        out[a] += np.einsum("knb,knb->nb", N[a], w, out=t)
    return out


def _chunk(cc: CoriolisConstants, theta: Array, theta_d: Array, work: dict[str, Array]) -> None:
    """Sᵢ, Ṡᵢ and Fⱼ, Pⱼ, Gⱼ (work["S"], ["Sd"], ["F"], ["PG"]) for theta, theta_d (n, B);
    ``work`` holds the intermediate arrays (see :func:`_scratch`). The
    pose recursion runs joint by joint on (joint, component, sample) arrays; everything after
    it on (component, joint, sample) arrays, one contiguous row per component. A rotation is
    stored by its columns."""
    n, B = theta.shape
    tmp = work["tmp"]  # (n, B) for products, also as a flat buffer
    flat = tmp.reshape(-1)
    r = cc.turning
    R, T, d = _poses_and_twists(cc, theta, work)
    S = work["S"]
    u, w = S[:3], S[3:]

    # Body twists Vᵢ = Σ Sₗ θ̇ₗ over the joints l carrying i: one product with the constant
    # ancestry matrix per component.
    V, S_rate = work["V"], work["S_rate"]
    for k in range(6):
        np.multiply(S[k], theta_d, out=S_rate[k])
    np.matmul(cc.carried_by, S_rate, out=V)
    v, omega = V[:3], V[3:]

    # Ṡᵢ = [Vᵢ, Sᵢ] = (ω × u + v × w, ω × w), with wᵢ beside it, for the pair products C_ji
    # (i strictly carrying j) and Fⱼ: on the joints cc.rates only (the others are roots, with
    # Ṡᵢ = [Sᵢ θ̇ᵢ, Sᵢ] = 0: their rows stay 0 from _take_working_arrays), wᵢ on cc.carriers
    # (those that carry another joint). (w = 0 for the prismatic joints from cc.turning on:
    # their terms in w are left out.)
    Sd = work["Sd"]
    lo, hi = cc.rates
    rw = max(lo, min(hi, r))
    _cross(omega[:, lo:hi], u[:, lo:hi], out=Sd[:3, lo:hi], tmp=flat)
    _cross_add(v[:, lo:rw], w[:, lo:rw], out=Sd[:3, lo:rw], tmp=flat)
    _cross(omega[:, lo:rw], w[:, lo:rw], out=Sd[3:6, lo:rw], tmp=flat)
    Sd[6:, slice(*cc.carriers)] = w[:, slice(*cc.carriers)]

    # Body inertias in the root frame, stored with their motion in Q (21, n, B) as
    # c (0:3), ċ (3:6), J' (6:12), N (12:21, N[a, b] at 12 + 3a + b).
    Q = work["Q"]
    m = work["mass"]
    _body_moments(cc, work, R, T, d)
    moment, J_shifted = Q[0:3], Q[6:12]

    # Their motion: ċ = m v + ω × c (the linear momentum), and N = ½J̇ − ½τ̂ (τ the angular
    # momentum), which is ω̂J' + (c·v)I − v cᵀ (module docstring).
    moment_d = Q[3:6]
    _cross(omega, moment, out=moment_d, tmp=flat)
    for k in range(3):
        moment_d[k] += np.multiply(m, v[k], out=tmp)
    N = Q[12:21].reshape(3, 3, n, B)
    cv = np.multiply(moment, v, out=work["a3"])  # cv[k] = c_k v_k
    for a in range(3):
        a1, a2 = (a + 1) % 3, (a + 2) % 3
        for b in range(3):
            # (ω̂J')_ab = ω_{a+1} J'_{a+2,b} − ω_{a+2} J'_{a+1,b}; on the diagonal
            # (c·v − v_a c_a) = c_{a+1} v_{a+1} + c_{a+2} v_{a+2}, off it − v_a c_b.
            np.multiply(omega[a1], J_shifted[ENTRY[a2][b]], out=N[a, b])
            N[a, b] -= np.multiply(omega[a2], J_shifted[ENTRY[a1][b]], out=tmp)
            if a == b:
                N[a, a] += cv[a1]
                N[a, a] += cv[a2]
            else:
                N[a, b] -= np.multiply(v[a], moment[b], out=tmp)

    # Composites: (c, ċ, J', N) summed over each subtree, one product with the constant
    # subtree matrix per component; J' and N only on the joints before cc.turning (read in
    # the terms in w only); then J = J' − tr(J') I on its diagonal rows.
    Qc = work["Qc"]
    np.matmul(cc.subtree, Q[:6], out=Qc[:6])
    np.matmul(cc.subtree[:r], Q[6:], out=Qc[6:, :r])
    moment, moment_d, J = Qc[0:3], Qc[3:6], Qc[6:12]
    _trace_off(J, r, tmp)
    N = Qc[12:21].reshape(3, 3, n, B)
    mc = work["composite_mass"]

    # Fⱼ = Icⱼ Ṡⱼ + Bcⱼ Sⱼ = (m u' + w' × c + w × ċ, c × u' + J w' + N w),
    # Pⱼ = Icⱼ Sⱼ = (m u + w × c, c × u + J w), Gⱼ = Bcⱼᵀ Sⱼ = (0, ċ × u + Nᵀ w); their terms
    # in w on the joints before cc.turning only (w = 0 beyond), Pⱼ and Gⱼ on the joints
    # from cc.carried on (the others have no ancestor: unused).
    # (Fⱼ's terms in Ṡⱼ on cc.rates, in w' on cc.rates before cc.turning: lo, hi, rw above.)
    ud, wd = Sd[:3], Sd[3:6]
    F = work["F"]
    F[:, :lo] = 0.0
    F[:, hi:] = 0.0
    for k in range(3):
        np.multiply(mc[lo:hi], ud[k, lo:hi], out=F[k, lo:hi])
    _cross_add(wd[:, lo:rw], moment[:, lo:rw], out=F[:3, lo:rw], tmp=flat)
    _cross_add(w[:, :r], moment_d[:, :r], out=F[:3, :r], tmp=flat)
    _cross(moment[:, lo:hi], ud[:, lo:hi], out=F[3:, lo:hi], tmp=flat)
    _sym_matvec_add(J[:, lo:rw], wd[:, lo:rw], out=F[3:, lo:rw], tmp=flat)
    _matvec_add(N[:, :, :r], w[:, :r], out=F[3:, :r], tmp=flat)
    lo = cc.carried
    PG = work["PG"][:, lo:]
    _momenta(cc, work, lo, PG[:6])
    rl = max(lo, r)
    u, w, moment_d = u[:, lo:], w[:, lo:], moment_d[:, lo:]
    _cross(moment_d, u, out=PG[6:], tmp=flat)
    N_transposed = N[:, :, lo:rl].transpose(1, 0, 2, 3)
    _matvec_add(N_transposed, w[:, : rl - lo], out=PG[6:, : rl - lo], tmp=flat)


def _mass_chunk(cc: CoriolisConstants, theta: Array, work: dict[str, Array]) -> None:
    """Sᵢ and Pⱼ = Icⱼ Sⱼ (work["S"], and work["F"] for P) for theta (n, B), for the mass
    matrix M_ij = Sᵢ · Pⱼ (i carrying j): the part of :func:`_chunk` without the velocity."""
    r = cc.turning
    R, T, d = _poses_and_twists(cc, theta, work)
    Q, Qc = work["Q"], work["Qc"]
    _body_moments(cc, work, R, T, d)
    # Composites of c and J' (the latter on the joints before cc.turning), J = J' − tr(J') I.
    np.matmul(cc.subtree, Q[0:3], out=Qc[0:3])
    np.matmul(cc.subtree[:r], Q[6:12], out=Qc[6:12, :r])
    _trace_off(Qc[6:12], r, work["tmp"])
    _momenta(cc, work, 0, work["F"])


def _poses_and_twists(
    cc: CoriolisConstants, theta: Array, work: dict[str, Array]
) -> tuple[Array, Array, Array]:
    """The poses g_{0i} (work["pose"]), positions p (work["p"]) and joint twists Sᵢ
    (work["S"]) for theta (n, B); returns the views (R, T, d) that :func:`_body_moments`
    reads: R[k, a] = (Rᵢ e_k)_a, T = R J'_com by columns, d = R c'."""
    n, B = theta.shape
    tmp = work["tmp"]  # (n, B) for products, also as a flat buffer
    flat = tmp.reshape(-1)
    # cos θ, sin θ (fast.cos_sin: from tan(θ/2)) on the joints before cc.turning (the others
    # slide).
    r = cc.turning
    c, s = work["c"][:r], work["s"][:r]
    cos_sin(theta[:r], c, s)
    # A pose is stored as 4 rows of 3 components: the columns of the rotation, the position.
    pose = work["pose"]
    Rj, pj = pose[:, :3], pose[:, 3]  # Rj[i, k] = Rᵢ e_k

    # Poses g_{0i} = g_{0λ} H exp(e_z θ): columns R_λ R_H and position p_λ + R_λ p_H (one
    # product), then the joint turns columns 0, 1 or slides along column 2.
    for i in range(n):
        par = cc.parent[i]
        if par < 0:
            pose[i] = cc.home[i][:, :, None]
        else:
            # (R_λ R_H) e_k = Σ_m R_H[m, k] R_λ e_m, R_λ p_H = Σ_m p_H[m] R_λ e_m
            np.matmul(cc.home[i], Rj[par].reshape(3, 3 * B), out=pose[i].reshape(4, 3 * B))
            pj[i] += pj[par]
        if cc.revolute[i]:
            # (x, y) <- (c x + s y, c y − s x)
            xy = Rj[i, :2]
            xy_s = np.multiply(xy, s[i], out=work["xy_s"])
            xy *= c[i]
            xy[0] += xy_s[1]
            xy[1] -= xy_s[0]
        else:
            pj[i] += theta[i] * Rj[i, 2]
    # T[l] = R J'_com e_l and R c' (the first moment about the joint origin), as one product
    # per joint.
    TD = work["TD"]
    np.matmul(cc.inertia_moment, Rj.reshape(n, 3, 3 * B), out=TD.reshape(n, 4, 3 * B))
    # Then component-major copies (numpy's elementwise operations on strided or broadcast
    # rows cost about twice as much as on contiguous ones).
    # The columns R e₀, R e₁ are read only by einsum below: strided views.
    R = Rj.transpose(1, 2, 0, 3)  # R[k, a] = (Rᵢ e_k)_a
    T = TD[:, :3].transpose(1, 2, 0, 3)  # read once, by einsum: a strided view
    p = work["p"]
    np.copyto(p, pj.transpose(1, 0, 2))
    d = TD[:, 3].transpose(1, 0, 2)  # read once: a strided view

    # Joint twists Sᵢ = (u, w) with the axis a = R e_z: revolute (p × a, a), prismatic (a, 0)
    # (all of them from cc.turning on); the axes copied straight into their places.
    S = work["S"]
    u, w = S[:3], S[3:]
    np.copyto(w[:, :r], R[2][:, :r])
    np.copyto(u[:, r:], R[2][:, r:])
    w[:, r:] = 0.0
    _cross(p[:, :r], w[:, :r], out=u[:, :r], tmp=flat)
    if cc.prismatic.size:
        u[:, cc.prismatic] = R[2][:, cc.prismatic]
        w[:, cc.prismatic] = 0.0
    return R, T, d


def _body_moments(
    cc: CoriolisConstants, work: dict[str, Array], R: Array, T: Array, d: Array
) -> None:
    """Each body's first moment c (work["Q"][0:3]) and J' (["Q"][6:12]) in the root frame,
    from the views (R, T, d) of :func:`_poses_and_twists`."""
    Q, p, m, tmp = work["Q"], work["p"], work["mass"], work["tmp"]
    # c = m p + R c' (first moment about the root origin)
    moment = Q[0:3]
    np.multiply(m, p, out=moment)
    moment += d
    # J' = J − ½ tr(J) I of J = R J_com Rᵀ + (|c|² I − c cᵀ)/m (the rotational inertia about
    # the root origin) is R J'_com Rᵀ − c cᵀ/m, J'_com = J_com − ½ tr(J_com) I (a rotation
    # keeps the trace); J = J' − tr(J') I.
    J_shifted = Q[6:12]
    com = np.multiply(moment, work["inverse_mass"], out=work["a3"])
    for row, (a, b) in enumerate(SYM):
        # (R J'_com Rᵀ)_ab = Σ_k (R J'_com)_ak R_bk
        np.einsum("knb,knb->nb", T[:, a], R[:, b], out=J_shifted[row])
        J_shifted[row] -= np.multiply(com[a], moment[b], out=tmp)


def _trace_off(J: Array, r: int, tmp: Array) -> None:
    """J = J' − tr(J') I in place on its diagonal rows, on the joints before r."""
    trace = np.add(J[0, :r], J[1, :r], out=tmp[:r])
    trace += J[2, :r]
    J[:3, :r] -= trace


def _momenta(cc: CoriolisConstants, work: dict[str, Array], lo: int, P: Array) -> None:
    """Pⱼ = Icⱼ Sⱼ = (m u + w × c, c × u + J w) (6, n − lo, B) of the joints from lo on, from
    the composites in work["Qc"] (m, c, and J on the joints before cc.turning: w = 0 beyond)."""
    r, flat = cc.turning, work["tmp"].reshape(-1)
    S, Qc, mc = work["S"][:, lo:], work["Qc"], work["composite_mass"][lo:]
    u, w = S[:3], S[3:]
    moment, J = Qc[0:3, lo:], Qc[6:12]
    rl = max(lo, r)
    for k in range(3):
        np.multiply(mc, u[k], out=P[k])
    _cross_add(w[:, : rl - lo], moment[:, : rl - lo], out=P[:3, : rl - lo], tmp=flat)
    _cross(moment, u, out=P[3:6], tmp=flat)
    _sym_matvec_add(J[:, lo:rl], w[:, : rl - lo], out=P[3:6, : rl - lo], tmp=flat)


def _pairs(
    cc: CoriolisConstants,
    work: dict[str, Array],
    b: int,
    lower_runs: tuple[tuple[int, int, int], ...],
    unrelated_runs: tuple[tuple[int, int, int], ...],
    out: Array,
    k: int | None = None,
) -> Array:
    """The pairs of the first b samples of a chunk (:func:`_chunk` done) into ``out`` (b, k, k),
    over the first k joints (all by default), entries by runs along the rows (k × k): i carrying j:
    C_ij = Sᵢ·Fⱼ and C_ji = (Pⱼ, Gⱼ)·(Ṡᵢ, wᵢ) (``lower_runs``: (j, i)); zero between
    branches (``unrelated_runs``)."""
    k = len(cc.parent) if k is None else k
    S, F, Sd, PG = (work[name][:, :k, :b] for name in ("S", "F", "Sd", "PG"))
    # As b products of (k × 6)(6 × k) and (k × 9)(9 × k) matrices, which leave the samples
    # first.
    C = np.matmul(S.transpose(2, 1, 0), F.transpose(2, 0, 1), out=out)
    lower = work["lower"].reshape(-1)[: b * k * k].reshape(b, k, k)
    np.matmul(PG.transpose(2, 1, 0), Sd.transpose(2, 0, 1), out=lower)
    # Entries taken from the lower products, then zeros between branches, a run of columns
    # of a row at a time (half the cost of a masked copy, a quarter of a gather and scatter).
    for row, first, stop in lower_runs:
        C[:, row, first:stop] = lower[:, row, first:stop]
    for row, first, stop in unrelated_runs:
        C[:, row, first:stop] = 0.0
    return C


def _leaf_mimic_pairs(cc: CoriolisConstants, work: dict[str, Array], b: int, out: Array) -> Array:
    """C_q (b, nq, nq) straight from the pairs when every coupled mimic joint is a leaf beside
    its coordinate's joint (the coordinates' joints first): C_q = Sᵀ C_θ S merges columns j
    into a, and for x carrying both, C_xa + m C_xj = Sₓ·(F_a + m F_j) and
    C_ax + m C_jx = (P_a + m P_j, G_a + m G_j)·(Ṡₓ, wₓ); the diagonal entry (a, a) is
    C_aa + m² C_jj (a and j are unrelated)."""
    nq = len(cc.primary)
    S, F, PG = work["S"], work["F"], work["PG"]
    # C_aa + Σ m² C_jj over the joints j merged into a, before the merge (C_xx = Sₓ·Fₓ on
    # the span of those joints, cc.merged_span).
    first, stop = cc.merged_span
    diagonal = work["diagonal"][: stop - first, :b]
    np.einsum("knb,knb->nb", S[:, first:stop, :b], F[:, first:stop, :b], out=diagonal)
    for j, a, multiplier in cc.mimic:
        diagonal[a - first] += multiplier**2 * diagonal[j - first]
    # Fₐ + m Fⱼ and (Pₐ + m Pⱼ, Gₐ + m Gⱼ).
    for j, a, multiplier in cc.mimic:
        F[:, a] += multiplier * F[:, j]
        PG[:, a] += multiplier * PG[:, j]
    C = _pairs(cc, work, b, cc.merged_lower_runs, cc.merged_unrelated_runs, out, nq)
    for a in cc.merged_joints:
        C[:, a, a] = diagonal[a - first]
    return C

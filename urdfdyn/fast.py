"""The Newton–Euler recursion of SPEC §3, arranged for throughput on long trajectories.

Same equations as :func:`urdfdyn.dynamics.joint_forces`, four changes of arrangement:

1. **Aligned joint frames.** Each joint frame Cᵢ is turned by a constant rotation Rᵢ with
   Rᵢ e_z = aᵢ, so every joint axis is z: exp(ξ̂ᵢ θᵢ) is a planar rotation Rz(θᵢ) (or a
   translation along z) and the joint force is one component of the wrench. The constant
   parts, Ad_{H⁻¹} with H = R_λᵀ g_{λ(i),i}(0) Rᵢ and the inertias Adᵀ_R Mᵢ Ad_R, are 6×6
   matrices applied to the whole batch at once (one matrix product).
2. **Components first.** Twists and wrenches are stored as component rows (6, B), so the
   planar rotations are a few vector operations on whole rows.
3. **Constants folded into matrix products.** A rotation by θ is c·P + s·J P on the xy rows P
   (J: (x, y) → (y, −x), a swap of two row ranges times the rows (s, −s)); the bias
   wrench −adᵀ_V M V is a constant (6 × 15) matrix times the products ω_k V_j, stacked over
   V̇ so that Fᵢ = [Cᵢ | Mᵢ] [ωV; V̇ᵢ] is one product; the backward step Adᵀ of every child
   is one product per joint. cos θ and sin θ come from tan(θ/2): one transcendental instead
   of two (:func:`cos_sin`).
4. **Chunks.** Samples are processed in chunks of at most ``CHUNK`` (N split into equal
   chunks at one width, :func:`chunk_bounds`, which the other chunked paths use too) so that
   the working set stays in cache and memory stays flat whatever N is.

Joint forces are invariant under the change of frame (τᵢ = ξᵢᵀ Fᵢ in any frame), so the
result equals the plain recursion to rounding; tests check that on every robot.

Row orders inside the recursion (``V_ROWS``, ``WRENCH_ROWS``): twists as
(ωx, vx, ωy, vy, ωz, vz), so that the rows a z-rotation turns are the first four and the ω rows
are every other one; wrenches as (fx, fy, mx, my, fz, mz), so that the rows a z-rotation turns
come first and the joint force is row 4 (prismatic) or 5 (revolute). Each step of the
recursion is then one numpy call on a range of rows (about 17 calls per joint and chunk),
bound once to its views of the working arrays (``_chunk_steps``) and kept with them.
"""

from __future__ import annotations

import math
import threading
from collections.abc import Callable
from dataclasses import dataclass
from functools import partial
from itertools import pairwise
from weakref import WeakKeyDictionary

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .model import Model
from .spatial import ad, adjoint, inverse, pose

Array = NDArray[np.float64]

CHUNK = 10240
"""Most samples per chunk: a chunk costs a fixed ~130 µs of numpy calls (about 17 per joint)
plus its samples, so wider chunks amortize that, while the working set leaves L2 for L3
without a measurable loss (Panda, N = 1e4 and 1e5: 4096 to 5000 samples 10 to 15 % faster
per sample than 1400; Talos reduced, 32 joints: 4096 about 8 % faster than 1400). Measured
on 2026-12-20, each interleaved with a pin.rnea loop that evicts the caches: N = 1e4 in
two chunks of 5000 5 to 10 % faster than in three of 3334, and one chunk of 10000 4 to 7 %
faster again; N = 1e5 in chunks of 10000 as fast as or faster than in chunks of 5883
(0.89–0.93 vs 0.91–1.14 µs per sample)."""

SINGLE_THREAD_PRODUCT = 65536 * 4
"""OpenBLAS computes a matrix product m×k by k×n on one thread while m·n·k is at most this
(its SMP threshold); above, it starts threads, which on a busy machine wait for a core and
cost more than they save on products this small (10 to 40 rows). Products that would exceed
it are split by columns (:func:`_blocked_product_steps`)."""

LANES = 8
"""Chunks are computed on a multiple of 8 samples (zero padded), the width of OpenBLAS's
kernels here: then a sample's τ does not depend on the batch around it, to the bit (the
command line's output does not depend on --chunk-rows)."""

# Rows of a joint's forward block Z (27, B), by (twist, standard (v, ω) index, sign):
#   0..14  products ω_k V_j (``PRODUCTS``), then the 21 rows (products; V̇) are contiguous
#   15..20 V̇ as (ω_x, v_x, ω_y, v_y, ω_z, v_z): its xy rows P (first four) are the x pair
#          (ω_x, v_x) and the y pair (ω_y, v_y)
#   21..26 V, the same rows
# so that every step works on a range of rows (or two, 6 apart).
V_ROWS = ((3, 1), (0, 1), (4, 1), (1, 1), (5, 1), (2, 1))
PRODUCTS = (
    *((k, j) for k in (0, 2, 4) for j in (1, 3, 5)),
    *((0, 0), (2, 2), (4, 4)),
    *((0, 2), (2, 4), (0, 4)),
)
"""Products V_k V_j (indices into V's rows, k an ω row) that the bias wrench is linear in, in
the block's rows: ω v (9), ω ω (6; the products v v drop out: v × (m v) = 0)."""
VD_ROW = len(PRODUCTS)
"""First row of V̇ in a forward block (V follows at ``VD_ROW + 6``)."""
WRENCH_ROWS = np.array([0, 1, 3, 4, 2, 5])
"""Wrench rows in the backward pass: (f_x, f_y, m_x, m_y, f_z, m_z)."""


@dataclass(frozen=True)
class AlignedModel:
    """Constants of the aligned recursion.

    ``X`` (n, 6, 6) = Ad_{H⁻¹}, ``M`` (n, 6, 6) the inertias in the aligned frames (both in
    the standard (v, ω) orders), ``revolute`` (n,) bool, ``parent`` (n,) int; ``H`` (n, 4, 4)
    the home poses between the aligned frames and ``R`` (n, 3, 3) the rotations Rᵢ (the
    aligned frame C'ᵢ is (Rᵢ, 0) in Cᵢ). The rest are the
    matrices of the chunked recursion in its row orders: ``forward`` (n, 6, 6) = X
    (for V̇ and V alike), ``inputs`` (6, 6) the standard components -> twist rows,
    ``force`` (n, 6, 21) = [C | M] (bias coefficients of ``PRODUCTS``, inertia),
    ``backward`` (n arrays (6, 6 + 6 k)) = [I | Xᵀ of the k children], and the
    layout of the wrench rows: ``own_row``, ``slot_row``, ``tau_row`` (n,), ``n_rows``;
    ``buffer`` (n,) the forward block each joint uses, ``n_buffers``."""

    X: Array
    M: Array
    revolute: NDArray[np.bool_]
    parent: NDArray[np.int64]
    forward: Array
    inputs: Array
    force: Array
    backward: tuple[Array, ...]
    own_row: NDArray[np.int64]
    slot_row: NDArray[np.int64]
    tau_row: NDArray[np.int64]
    n_rows: int
    buffer: NDArray[np.int64]
    n_buffers: int
    H: Array
    R: Array


@dataclass(frozen=True)
class CoordinateRows:
    """How a model's coordinates map to the joint rows of the aligned recursion, for
    :func:`inverse_dynamics_aligned` (computed once per model: a dozen small numpy calls).

    ``coordinate`` (n,) the coordinate of each joint; ``own_first``: the first nq joints are
    the coordinates in q order (then a chunk's inputs are one transposing copy), with
    ``mimic_rows`` the (joint, its coordinate) row pairs after them; ``multiplier`` and
    ``offset`` (n, 1) of θ = m q + offset, None when all 1 and all 0; ``own_rows`` (nq,) the
    wrench row of each coordinate's own τ, and ``mimics`` (coordinate, multiplier, wrench row)
    of every coupled mimic joint (τ_q = Sᵀ τ)."""

    coordinate: NDArray[np.int64]
    own_first: bool
    mimic_rows: tuple[tuple[int, int], ...]
    multiplier: Array | None
    offset: Array | None
    own_rows: NDArray[np.int64]
    mimics: tuple[tuple[int, float, int], ...]


_ALIGNED: WeakKeyDictionary[Model, AlignedModel] = WeakKeyDictionary()
_COORDINATES: WeakKeyDictionary[Model, CoordinateRows] = WeakKeyDictionary()


def rotation_taking_z_to(a: Array) -> Array:
    """A rotation R with R e_z = a (a unit)."""
    z = np.array([0.0, 0.0, 1.0])
    helper = np.array([1.0, 0.0, 0.0]) if abs(a[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    x = np.cross(helper, a)
    x /= np.linalg.norm(x)
    R = np.column_stack([x, np.cross(a, x), a])
    assert np.allclose(R @ z, a)
    return R


def _bias_coefficients(M: Array) -> Array:
    """C (6, 15): −adᵀ_V M V = C [V_k V_j] (``PRODUCTS``), in wrench rows."""
    V_index = [k for k, _ in V_ROWS]

    def bias(*rows: int) -> Array:
        V = np.zeros(6)
        V[[V_index[r] for r in rows]] = 1.0
        return (-ad(V).T @ M @ V)[WRENCH_ROWS]

    def pair(k: int, j: int) -> Array:
        # the coefficient of V_k V_j in a quadratic form
        return bias(k) if k == j else bias(k, j) - bias(k) - bias(j)

    C = np.zeros((6, len(PRODUCTS)))
    seen = set()
    for col, (k, j) in enumerate(PRODUCTS):
        if frozenset((k, j)) not in seen:
            seen.add(frozenset((k, j)))
            C[:, col] = pair(k, j)
    # The products left out, v_j v_k, have zero coefficients for a rigid-body inertia.
    v_rows = [r for r, (index, _) in enumerate(V_ROWS) if index < 3]
    vv = max(np.abs(pair(k, j)).max() for k in v_rows for j in v_rows)
    assert vv <= 1e-12 * (1.0 + np.abs(M).max()), "inertia without an m·I mass block"
    return C


def _row_matrix(rows: tuple[tuple[int, int], ...]) -> Array:
    """The (len(rows), 6) matrix picking (and signing) standard components."""
    S = np.zeros((len(rows), 6))
    for r, (index, sign) in enumerate(rows):
        S[r, index] = sign
    return S


def aligned(model: Model) -> AlignedModel:
    """The aligned constants of ``model`` (computed once per model, then cached)."""
    if model in _ALIGNED:
        return _ALIGNED[model]
    n = model.n_joints
    parent = model.joint_parent
    revolute = np.array([j.type != "prismatic" for j in model.joints])
    R = [rotation_taking_z_to(j.axis) for j in model.joints]
    X = np.empty((n, 6, 6))
    M = np.empty((n, 6, 6))
    H = np.empty((n, 4, 4))
    for i in range(n):
        p = parent[i]
        R_parent = np.eye(3) if p < 0 else R[p]
        # H = R_λᵀ g_{λ(i),i}(0) Rᵢ: home pose between the aligned frames.
        H[i] = pose(R_parent.T, np.zeros(3)) @ model.joint_home[i] @ pose(R[i], np.zeros(3))
        X[i] = adjoint(inverse(H[i]))
        # Inertia in the aligned frame C'ᵢ (pose (Rᵢ, 0) in Cᵢ): Adᵀ Mᵢ Ad.
        Ad_R = adjoint(pose(R[i], np.zeros(3)))
        M[i] = Ad_R.T @ model.body_inertia[i] @ Ad_R

    wr = WRENCH_ROWS
    # Forward: X in the block's rows, for V̇ and V alike.
    V_in = _row_matrix(V_ROWS)
    forward = np.zeros((n, 6, 6))
    for i in range(n):
        forward[i] = V_in @ X[i] @ V_in.T
    # F = [C | M] [ω_k V_j; V̇]: wrench rows.
    force = np.zeros((n, 6, len(PRODUCTS) + 6))
    for i in range(n):
        force[i] = np.hstack([_bias_coefficients(M[i]), M[i][wr] @ V_in.T])

    # Wrench rows: each joint's own F (6), then a slot of 6 per child, holding the child's
    # Adᵀ_{exp(ξθ)⁻¹} F; one slot per tree root after everything.
    children = [[c for c in range(n) if parent[c] == i] for i in range(n)]
    own_row, slot_row = np.zeros(n, np.int64), np.zeros(n, np.int64)
    row = 0
    for i in range(n):
        own_row[i] = row
        row += 6
        for c in children[i]:
            slot_row[c] = row
            row += 6
    for i in np.flatnonzero(parent < 0):
        slot_row[i] = row
        row += 6
    tau_row = slot_row + np.where(revolute, 5, 4)
    # Backward: slot of i in λ(i) = [I | X̃ᵀ_c ...] (stack of i: own F, children's slots).
    backward = []
    for i in range(n):
        backward.append(np.hstack([np.eye(6)] + [X[c].T[wr][:, wr] for c in children[i]]))

    # Forward blocks: a joint's block lives until its last child has read it.
    buffer, free, n_buffers = np.zeros(n, np.int64), [], 0
    for i in range(n):
        if free:
            buffer[i] = free.pop()
        else:
            buffer[i], n_buffers = n_buffers, n_buffers + 1
        p = parent[i]
        if p >= 0 and children[p][-1] == i:
            free.append(int(buffer[p]))
        if not children[i]:
            free.append(int(buffer[i]))

    result = AlignedModel(
        X, M, revolute, parent, forward, V_in, force, tuple(backward),
        own_row, slot_row, tau_row, row, buffer, n_buffers, H, np.array(R).reshape(n, 3, 3),
    )
    _ALIGNED[model] = result
    return result


def coordinate_rows(model: Model) -> CoordinateRows:
    """The coordinate layout of ``model`` in the aligned recursion (computed once per model,
    then cached)."""
    if model in _COORDINATES:
        return _COORDINATES[model]
    am = aligned(model)
    coordinate, nq = model.joint_coordinate, model.nq
    multiplier, offset = model.joint_multiplier[:, None], model.joint_offset[:, None]
    result = CoordinateRows(
        coordinate=coordinate,
        own_first=bool(np.array_equal(coordinate[:nq], np.arange(nq))),
        mimic_rows=tuple((j, int(coordinate[j])) for j in range(nq, len(coordinate))),
        multiplier=None if np.all(multiplier == 1.0) else multiplier,
        offset=None if not np.any(offset) else offset,
        own_rows=am.tau_row[model.coordinate_joint_indices],
        mimics=tuple(
            (int(coordinate[j]), multiplier_j, int(am.tau_row[j]))
            for j, _, multiplier_j in model.coupled_mimics
        ),
    )
    _COORDINATES[model] = result
    return result


class _Rows:
    """The arrays of one call, (…, B) each, reused chunk after chunk (a partial last chunk
    is computed at the full width, zeros after its b samples): the inputs θ (n, B) and
    (θ̈, θ̇, −θ̇) (n, 3, B) (the rows (θ̈, θ̇) and (θ̇, −θ̇) overlap), then cos θ, (sin θ, −sin θ),
    the forward blocks, the wrench rows and two scratch blocks; ``base`` (n, 6, 1) the V̇ a
    root joint's block starts from; ``steps`` the recursion's numpy calls bound to views of
    these arrays, by chunk width."""

    def __init__(self, am: AlignedModel, B: int):
        n = len(am.parent)
        B = row_length(B)
        self.theta = np.empty((n, B))
        self.rates = np.empty((n, 3, B))
        self.c = np.empty((n, B))
        self.s_j = np.empty((n, 2, 1, B))
        self.blocks = np.zeros((am.n_buffers, VD_ROW + 12, B))
        self.F = np.zeros((am.n_rows, B))
        self.t = np.empty((2, 2, B))
        self.r = np.empty((2, 2, 2, B))
        self.base = np.zeros((n, 6, 1))
        self.steps: dict[int, list[Callable[[], object]]] = {}


_LAST_ROWS = threading.local()


def _rows(am: AlignedModel, size: int) -> _Rows:
    """Arrays for chunks of up to ``size`` samples of ``am``: the last ones this thread used if
    they are wide enough (touching fresh pages costs about as much as computing a chunk), else
    new ones (kept for the next call)."""
    last = getattr(_LAST_ROWS, "value", None)
    if last is not None and last[0] is am and last[1] >= size:
        return last[2]
    rows = _Rows(am, size)
    _LAST_ROWS.value = (am, size, rows)
    return rows


def chunk_bounds(N: int, most: int, multiple: int = LANES) -> tuple[list[int], int]:
    """The chunks of N samples, at most ``most`` each (about): (bounds, B), chunk k being
    samples bounds[k]..bounds[k+1]−1. N is split into ceil(N / most) chunks of equal size
    (they differ by at most one), all computed at one working width B, the largest rounded up
    to ``multiple`` (θ = 0 past a chunk's samples): one set of working arrays and bound steps
    per call, and no narrow last chunk paying the fixed cost of a full one (a few hundred
    numpy calls). With B a multiple of the width of OpenBLAS's kernels (``LANES``), a sample's
    products do not depend on where it sits in its chunk, so results do not depend on the
    chunks, to the bit.

    >>> chunk_bounds(10, 4)
    ([0, 3, 6, 10], 8)
    >>> chunk_bounds(0, 4)
    ([0], 8)
    """
    chunks = -(-N // most)
    largest = -(-N // chunks) if chunks else 0
    B = max(multiple, -(-largest // multiple) * multiple)
    bounds = [N * k // chunks for k in range(chunks + 1)] if chunks else [0]
    return bounds, B


def row_length(B: int, extra: int = 0) -> int:
    """Floats to allocate per row of B samples (multiples of ``LANES``; the rows' first B
    floats are used): B + ``extra``, and ``LANES`` more when that is a multiple of 512, whose
    rows, 4 KiB apart, all fall into the same cache sets (the recursion of this module at
    B = 4096 ~15 % slower; the CRBA's transposing copy out of rows of 512 floats, a 40-joint
    chain at N = 2000, 13 µs per sample instead of 3).

    >>> row_length(504), row_length(504, 8), row_length(512), row_length(720, 8)
    (504, 520, 520, 728)
    """
    length = B + extra
    return length + LANES if length % 512 == 0 else length


def _padded(b: int) -> int:
    """Columns a chunk of b samples is computed on: b rounded up to ``LANES``."""
    return -(-b // LANES) * LANES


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
    am = aligned(model)
    bounds, B = chunk_bounds(N, CHUNK)
    ws = _rows(am, B)
    _set_base(am, ws, base_acceleration)
    tau = np.empty((N, n))
    for start, stop in pairwise(bounds):
        rows = slice(start, stop)
        b = stop - start
        ws.theta[:, :b] = theta[rows].T
        ws.rates[:, 0, :b] = theta_dd[rows].T
        ws.rates[:, 1, :b] = theta_d[rows].T
        F = _chunk(am, ws, b, B)
        tau[rows] = F[am.tau_row, :b].T
    return tau


def inverse_dynamics_aligned(
    model: Model,
    q: Array,
    qd: Array,
    qdd: Array,
    base_acceleration: ArrayLike,
    check: Callable[[], object] | None = None,
) -> Array:
    """τ (N, nq) in coordinates for q, qd, qdd (N, nq), chunk by chunk from the coordinates
    on, so that the extra memory is a few chunks whatever N is.

    ``check``, if given, is called when a chunk's inputs are not all finite (the sum of its
    rows is not finite): it raises the error, or returns when the sum merely overflowed."""
    N = q.shape[0]
    am, cr = aligned(model), coordinate_rows(model)
    nq = model.nq
    bounds, B = chunk_bounds(N, CHUNK)
    ws = _rows(am, B)
    _set_base(am, ws, base_acceleration)
    tau = np.empty((N, nq))
    for start, stop in pairwise(bounds):
        rows = slice(start, stop)
        b = stop - start
        # θ = m q + offset, θ̇ = m q̇, θ̈ = m q̈, as (n, b) rows.
        theta, theta_dd, theta_d = ws.theta[:, :b], ws.rates[:, 0, :b], ws.rates[:, 1, :b]
        for x, x_q in ((theta, q), (theta_d, qd), (theta_dd, qdd)):
            if cr.own_first:
                # the coordinates' rows one transposing copy, the mimic rows copies of rows
                # already in cache (a gather from the transposed input costs twice as much;
                # np.take with out= about 10 µs a call whatever the rows)
                np.copyto(x[:nq], x_q[rows].T)
                for j, k in cr.mimic_rows:
                    np.copyto(x[j], x[k])
            else:
                np.take(x_q[rows].T, cr.coordinate, axis=0, out=x)
        # The inputs are finite when the sums of their rows are (or when a sum overflowed),
        # summed where they are contiguous.
        if check is not None:
            with np.errstate(over="ignore", invalid="ignore"):
                total = sum(float(np.add.reduce(x_q[rows], axis=None)) for x_q in (q, qd, qdd))
            if not math.isfinite(total):
                check()
        if cr.multiplier is not None:
            for x in (theta, theta_d, theta_dd):
                np.multiply(x, cr.multiplier, out=x)
        if cr.offset is not None:
            np.add(theta, cr.offset, out=theta)
        F = _chunk(am, ws, b, B)
        # τ_q = Sᵀ τ: each coordinate's own joint force (rows), plus multiplier × the force of
        # every joint that mimics it.
        tau_q = F[cr.own_rows, :b]
        for k, m, row in cr.mimics:
            tau_q[k] += m * F[row, :b]
        tau[rows] = tau_q.T
    return tau


def covering(mask: NDArray[np.bool_]) -> tuple[int, int]:
    """(lo, hi): the rows lo..hi−1 from the first true entry of ``mask`` to the last
    ((0, 0) when none), where the turns' cos θ, sin θ are computed.

    >>> covering(np.array([False, True, False, True, False]))
    (1, 4)
    """
    rows = np.flatnonzero(mask)
    return (int(rows[0]), int(rows[-1]) + 1) if len(rows) else (0, 0)


def cos_sin(theta: Array, c: Array, s: Array) -> None:
    """c, s = cos θ, sin θ (arrays of theta's shape, written in place) from t = tan(θ/2), one
    transcendental instead of two: w = 2 / (1 + t²), sin θ = t w, cos θ = w − 1 (t and w in
    place in s and c). (numpy's float64 tan, sin and cos are scalar libm calls here: measured
    on 2026-12-20, 21–25, 15–17 and 17–24 ns per element; sin and cos together 32–39.)

    >>> c, s = np.empty(2), np.empty(2)
    >>> cos_sin(np.array([0.0, np.pi / 2]), c, s)
    >>> np.round(c, 12).tolist(), np.round(s, 12).tolist()
    ([1.0, 0.0], [0.0, 1.0])
    """
    np.multiply(theta, 0.5, s)
    np.tan(s, s)
    np.multiply(s, s, c)
    np.add(c, 1.0, c)
    np.divide(2.0, c, c)
    np.multiply(s, c, s)
    np.subtract(c, 1.0, c)


def _blocked_product_steps(A: Array, X: Array, out: Array) -> list[Callable[[], object]]:
    """The steps out = A X (X (…, k, B)), by column blocks that OpenBLAS computes on one
    thread, of equal widths (multiples of ``LANES``; a narrow last block costs more per
    column: 6 × 21 by 5000 columns 15 % faster as 3 × 1672 than as 2080 + 2080 + 840)."""
    step = max(LANES, SINGLE_THREAD_PRODUCT // (A.shape[0] * A.shape[1]) // LANES * LANES)
    B = X.shape[-1]
    if B <= step:
        return [partial(np.matmul, A, X, out)]
    width = _padded(-(-B // -(-B // step)))
    return [
        partial(np.matmul, A, X[..., j : j + width], out[..., j : j + width])
        for j in range(0, B, width)
    ]


_KEPT_STEPS = 4
"""Chunk widths whose bound steps a ``_Rows`` keeps (a call uses one)."""


def _set_base(am: AlignedModel, ws: _Rows, base_acceleration: ArrayLike) -> None:
    """Set ``ws.base`` for V̇₀ (6,) (V₀ = 0): X V̇₀ for each root joint, in the block's rows."""
    Vd0 = np.asarray(base_acceleration, dtype=float)
    base = am.inputs @ Vd0
    for i in np.flatnonzero(am.parent < 0):
        ws.base[i, :, 0] = am.forward[i] @ base


def _chunk(am: AlignedModel, ws: _Rows, b: int, B: int) -> Array:
    """The recursion on the first B columns of ``ws`` (B ≥ b a multiple of ``LANES``; θ and
    rows (θ̈, θ̇) filled in for the first b samples, the rest set to θ = θ̇ = θ̈ = 0; ``base``
    set by :func:`_set_base`) -> the wrench rows F (n_rows, B), in which row ``tau_row[i]``
    is τᵢ."""
    ws.theta[:, b:B] = 0.0
    ws.rates[..., b:B] = 0.0
    steps = ws.steps.get(B)
    if steps is None:
        if len(ws.steps) >= _KEPT_STEPS:
            ws.steps.clear()
        steps = ws.steps[B] = _chunk_steps(am, ws, B)
    for step in steps:
        step()
    return ws.F[:, :B]


def _chunk_steps(am: AlignedModel, ws: _Rows, B: int) -> list[Callable[[], object]]:
    """The steps of the recursion on the first B columns of ``ws`` (see :func:`_chunk`), each
    a numpy call bound to its views (slicing a view costs about as much as a short step), the
    output last and positional (a keyword would be a dict copy per call of the partial).

    Joint i's forward block Z (27, B) holds the rows listed at ``V_ROWS`` (module top)."""
    n = len(am.parent)
    steps: list[Callable[[], object]] = []
    theta, rates = ws.theta[:, :B], ws.rates[..., :B]
    # cos θ, sin θ (cos_sin: from tan(θ/2)) on the rows lo..hi−1 from the first revolute
    # joint to the last (only turns read them)
    lo, hi = covering(am.revolute)
    s_j, c = ws.s_j[..., :B], ws.c[:, :B]
    s, c_turns = s_j[lo:hi, 0, 0], c[lo:hi]
    steps.append(partial(cos_sin, theta[lo:hi], c_turns, s))
    # (s, −s) for the rotations' J P terms, (θ̇, −θ̇) for the bias term
    steps.append(partial(np.negative, s, s_j[lo:hi, 1, 0]))
    steps.append(partial(np.negative, rates[:, 1], rates[:, 2]))
    rates_j = rates[:, 1:3, None]
    blocks, F, t, r = ws.blocks[..., :B], ws.F[:, :B], ws.t[..., :B], ws.r[..., :B]
    # the per-joint layout as Python ints (indexing numpy arrays by joint costs more)
    parent, buffer, revolute = am.parent.tolist(), am.buffer.tolist(), am.revolute.tolist()
    own_row, slot_row = am.own_row.tolist(), am.slot_row.tolist()

    # Forward recursion: Vᵢ = Ad_{g⁻¹} V_λ + ξ θ̇, V̇ᵢ = ξ θ̈ + Ad_{g⁻¹} V̇_λ − ad_{ξθ̇} Ad_{g⁻¹} V_λ,
    # with Ad_{g⁻¹} = Ad_{exp(ξθ)⁻¹} Ad_{H⁻¹}; then Fᵢ = Mᵢ V̇ᵢ − adᵀ_{Vᵢ} Mᵢ Vᵢ.
    for i in range(n):
        p = parent[i]
        Z = blocks[buffer[i]]
        W = Z[VD_ROW:].reshape(2, 6, B)  # (V̇, V) × twist rows
        # X (V̇_λ, V_λ), with V₀ = 0 (a root's X V̇₀ is ws.base, set per call by _set_base).
        if p < 0:
            steps.append(partial(np.copyto, W[0], ws.base[i]))
            steps.append(partial(np.copyto, W[1], 0.0))
        else:
            steps += _blocked_product_steps(
                am.forward[i], blocks[buffer[p]][VD_ROW:].reshape(2, 6, B), W
            )
        if revolute[i]:
            # Ad_{Rz(θ)⁻¹}: (x, y) ← c (x, y) + s (y, −x) on the xy rows P of V̇ and V
            # (the x pair and the y pair swapped, times (s, −s)); of V̇ alone below a root
            # (V_λ = 0).
            P = W[:, 0:4].reshape(2, 2, 2, B)[: 1 if p < 0 else 2]
            steps.append(partial(np.multiply, P[:, ::-1], s_j[i], r[: len(P)]))
            steps.append(partial(np.multiply, P, c[i], P))
            steps.append(partial(np.add, P, r[: len(P)], P))
            # + ξ (θ̈, θ̇) on the ω_z rows.
            steps.append(partial(np.add, W[:, 4], rates[i, 0:2], W[:, 4]))
            # − ad_{e_z θ̇} V = θ̇ (y, −x) on both 3-vectors: (V̇_x, V̇_y) += θ̇ (V_y, −V_x)
            # (zero below a root).
            if p >= 0:
                Vd_xy = W[0, 0:4].reshape(2, 2, B)
                steps.append(
                    partial(np.multiply, W[1, 0:4].reshape(2, 2, B)[::-1], rates_j[i], t)
                )
                steps.append(partial(np.add, Vd_xy, t, Vd_xy))
        else:
            # Ad_{Tz(d)⁻¹}: v ← v − d e_z × ω, (v_x, v_y) += d (ω_y, −ω_x), on V̇ and V.
            steps.append(partial(np.multiply, W[:, 2::-2], theta[i], r[0]))
            steps.append(partial(np.add, W[:, 1], r[0, :, 0], W[:, 1]))
            steps.append(partial(np.subtract, W[:, 3], r[0, :, 1], W[:, 3]))
            # + ξ (θ̈, θ̇) on the v_z rows.
            steps.append(partial(np.add, W[:, 5], rates[i, 0:2], W[:, 5]))
            # − ad_{e_z θ̇} V = −θ̇ (e_z × ω, 0): (v̇_x, v̇_y) += θ̇ (ω_y, −ω_x) (zero below a
            # root).
            if p >= 0:
                steps.append(partial(np.multiply, W[1, 2::-2], rates_j[i, :, 0], t[0]))
                steps.append(partial(np.add, W[0, 1:4:2], t[0], W[0, 1:4:2]))
        # Products ω_k v_j, ω_k ω_k, ω_k ω_(k+1), ω_x ω_z (rows 0..14, ``PRODUCTS``), then
        # Fᵢ = [Cᵢ | Mᵢ] [ω_k V_j; V̇ᵢ], a leaf's straight into its slot in λ(i) (its
        # backward step, [I] Fᵢ, would be a copy).
        leaf = am.backward[i].shape[1] == 6
        F_i = F[slot_row[i] : slot_row[i] + 6] if leaf else F[own_row[i] : own_row[i] + 6]
        omega, V = W[1, 0:5:2], W[1]
        steps.append(partial(np.multiply, omega[:, None], V[1:6:2], Z[0:9].reshape(3, 3, B)))
        steps.append(partial(np.multiply, omega, omega, Z[9:12]))
        steps.append(partial(np.multiply, omega[0:2], omega[1:3], Z[12:14]))
        steps.append(partial(np.multiply, omega[0], omega[2], Z[14]))
        steps += _blocked_product_steps(am.force[i], Z[: VD_ROW + 6], F_i)

    # Backward recursion: τᵢ = ξᵢᵀ Fᵢ, F_λ += Adᵀ_{H⁻¹} Adᵀ_{exp(ξθ)⁻¹} Fᵢ. The slot of i in λ(i)
    # gets Fᵢ = [I | X̃ᵀ_c ...] (own F; children's slots), then the rotation.
    for i in reversed(range(n)):
        K = am.backward[i]
        stack = F[own_row[i] : own_row[i] + K.shape[1]]
        Y = F[slot_row[i] : slot_row[i] + K.shape[0]]
        if K.shape[1] > 6:  # a leaf's Fᵢ is in its slot already
            steps += _blocked_product_steps(K, stack, Y)
        if parent[i] < 0:
            continue  # only τ (a z row, which the rotation leaves alone) is needed
        if revolute[i]:
            # Adᵀ_{Rz(θ)⁻¹}: (x, y) ← c (x, y) + s (−y, x) on f and m (x and y swapped, times
            # (−s, s)).
            P = Y[0:4].reshape(2, 2, B)
            steps.append(partial(np.multiply, P[:, ::-1], s_j[i, ::-1, 0], t))
            steps.append(partial(np.multiply, P, c[i], P))
            steps.append(partial(np.add, P, t, P))
        else:
            # Adᵀ_{Tz(d)⁻¹}: m ← m + d e_z × f, i.e. (m_x, m_y) += d (−f_y, f_x).
            steps.append(partial(np.multiply, Y[1::-1], theta[i], t[0]))
            steps.append(partial(np.subtract, Y[2], t[0, 0], Y[2]))
            steps.append(partial(np.add, Y[3], t[0, 1], Y[3]))
    # τᵢ is the m_z (revolute) or f_z (prismatic) row am.tau_row[i] of F.
    return steps

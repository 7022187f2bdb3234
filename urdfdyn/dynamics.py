"""Inverse dynamics by the coordinate-invariant Newton–Euler recursion (SPEC §3).

All functions take the model and batched states: ``q``, ``qd``, ``qdd`` of shape ``(nq,)``
for one state or ``(N, nq)`` for N states (any leading batch shape works), in the order of
``model.joint_names``. One call handles the whole batch; the only Python loops run over the
joints of the tree.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from functools import partial

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .errors import SingularMassMatrixError, TrajectoryError
from .fast import inverse_dynamics_aligned
from .fast_small import bias_and_mass_matrix_one, inverse_dynamics_one
from .kinematics import forward_pass
from .model import Model
from .spatial import Ad_inv_T_wrench, ad_T

Array = NDArray[np.float64]

GRAVITY = (0.0, 0.0, -9.81)
"""Default gravity in the root link frame, m/s²."""


def inverse_dynamics(
    model: Model,
    q: ArrayLike,
    qd: ArrayLike,
    qdd: ArrayLike,
    gravity: ArrayLike = GRAVITY,
    tool_wrenches: Mapping[str, ArrayLike] | None = None,
) -> Array:
    """Joint forces ``tau`` that produce accelerations ``qdd`` at state ``(q, qd)``.

    Shapes: ``q, qd, qdd`` (..., nq) -> ``tau`` (..., nq), in ``model.joint_names`` order;
    N·m for revolute and continuous joints, N for prismatic ones. ``gravity`` (3,) is in the
    root link frame. With coupled mimic joints each mimic joint's force is projected onto its
    driving coordinate (``tau_ref += multiplier * tau_mimic``). One state (shape (nq,)) takes
    a low-latency path that agrees with the batched one to rounding; in a batch, a sample's
    tau does not depend on the rest of the batch, to the bit.

    ``tool_wrenches`` maps link frame names to the wrench F_t = (f, m) (6,) or (..., 6) that
    the frame **exerts on its environment**, in the frame's own axes, about its origin; it
    adds J_tᵀ F_t to tau. Pinocchio's ``fext`` is the opposite sign: the wrench applied *on*
    a body (by the environment), in the joint frame.

    >>> import urdfdyn, numpy as np
    >>> m = urdfdyn.load_string('''<robot name="p"><link name="base"/>
    ...   <link name="bob"><inertial><origin xyz="0 0 -2"/><mass value="3"/>
    ...     <inertia ixx="0" iyy="0" izz="0" ixy="0" ixz="0" iyz="0"/></inertial></link>
    ...   <joint name="swing" type="continuous"><parent link="base"/><child link="bob"/>
    ...     <axis xyz="1 0 0"/></joint></robot>''')
    >>> float(inverse_dynamics(m, [np.pi / 2], [0.0], [1.0])[0])   # m l² θ̈ + m g l sin θ
    70.86
    """
    Vd0 = base_acceleration(gravity)
    if tool_wrenches is None:
        # One state, float64 arrays (nq,): the same equations over all joints at once, in the
        # root frame, a fixed few dozen numpy calls (urdfdyn.fast_small). It agrees with the
        # chunked recursion to rounding; batches never take it, so that a sample's τ does not
        # depend, to the bit, on the batch it is computed in. (None for other inputs or a
        # non-finite entry: batch_states below converts them or names the entry.)
        tau = inverse_dynamics_one(model, q, qd, qdd, Vd0)
        if tau is not None:
            return tau
        # float64 arrays (..., nq) of one shape: the finite check is done chunk by chunk on
        # the rows the recursion reads (urdfdyn.fast), which calls batch_states' full check
        # (the error naming the first bad entry) only when a chunk's sum is not finite.
        states = _plain_batch(model, q=q, qd=qd, qdd=qdd)
        check: Callable[[], object] | None = None
        if states is not None:
            check = partial(_checked_states, model, {"q": q, "qd": qd, "qdd": qdd})
        else:
            states = batch_states(model, q=q, qd=qd, qdd=qdd)
            if states[0].ndim == 1:
                # a converted one state (lists, other dtypes, array subclasses): the small path
                tau = inverse_dynamics_one(model, *states, Vd0)
                if tau is not None:
                    return tau
        # The same recursion arranged for throughput, chunk by chunk (urdfdyn.fast).
        shape = states[0].shape
        flat = [a.reshape(math.prod(shape[:-1]), model.nq) for a in states]
        return inverse_dynamics_aligned(model, *flat, Vd0, check=check).reshape(shape)
    q, qd, qdd = batch_states(model, q=q, qd=qd, qdd=qdd)
    tau = joint_forces(
        model,
        model.joint_positions(q),
        model.joint_rates(qd),
        model.joint_rates(qdd),
        base_acceleration=Vd0,
        tool_wrenches=tool_wrenches,
    )
    return model.coordinate_forces(tau)


def base_acceleration(gravity: ArrayLike) -> Array:
    """V̇₀ = (−g, 0): the base accelerating upward at g stands in for gravity (SPEC §3).
    (For the default ``GRAVITY`` a shared read-only array.)"""
    if gravity is GRAVITY:
        return _BASE_ACCELERATION
    try:
        g = np.asarray(_real_array("gravity", gravity), dtype=float)
    except (TypeError, ValueError):
        g = np.full(0, np.nan)
    if g.shape != (3,) or not np.all(np.isfinite(g)):
        raise TrajectoryError(f"gravity must be 3 finite numbers, got {gravity!r}")
    return np.concatenate([-g, np.zeros(3)])


_BASE_ACCELERATION = np.array([0.0, 0.0, 9.81, 0.0, 0.0, 0.0])
_BASE_ACCELERATION.flags.writeable = False


def joint_forces(
    model: Model,
    theta: Array,
    theta_d: Array,
    theta_dd: Array,
    *,
    base_velocity: ArrayLike = (0.0,) * 6,
    base_acceleration: ArrayLike = (0.0,) * 6,
    tool_wrenches: Mapping[str, ArrayLike] | None = None,
) -> Array:
    """The Newton–Euler recursion over the moving joints of the tree.

    ``theta, theta_d, theta_dd`` (..., n) are positions, velocities and accelerations of
    every moving joint (coupled mimic joints included). ``base_velocity`` V₀ and
    ``base_acceleration`` V̇₀ are body twists of the root frame (6,) or (..., 6).
    ``tool_wrenches`` maps link frames to the wrench (..., 6) that frame exerts on its
    environment, in that frame's axes about its origin. Returns τᵢ = ξᵢᵀ Fᵢ (..., n).
    """
    xi, M, parent = model.joint_twist, model.body_inertia, model.joint_parent
    fp = forward_pass(model, theta, theta_d, theta_dd, base_velocity, base_acceleration)
    g, V, Vd = fp.g, fp.V, fp.Vd

    # Fᵢ = Mᵢ V̇ᵢ − adᵀ_{Vᵢ} Mᵢ Vᵢ, the wrench of link λ(i) on link i in Cᵢ, before children.
    F = [
        (M[i] @ Vd[i][..., None])[..., 0] - ad_T(V[i], (M[i] @ V[i][..., None])[..., 0])
        for i in range(model.n_joints)
    ]
    # A tool wrench is one more child of its link's body: F_b += Adᵀ_{h⁻¹} F_t.
    for frame, F_t in (tool_wrenches or {}).items():
        link = model.link(frame)
        F_t = _tool_wrench(frame, F_t, theta.shape[:-1])
        if link.body >= 0:
            F[link.body] = F[link.body] + Ad_inv_T_wrench(link.pose, F_t)

    # Backward recursion, i = n..1: τᵢ = ξᵢᵀ Fᵢ, and F_λ(i) += Adᵀ_{g⁻¹_{λ(i),i}} Fᵢ.
    tau = np.empty((*theta.shape[:-1], model.n_joints))
    for i in reversed(range(model.n_joints)):
        tau[..., i] = F[i] @ xi[i]
        if parent[i] >= 0:
            F[parent[i]] = F[parent[i]] + Ad_inv_T_wrench(g[i], F[i])
    return tau


def gravity_forces(model: Model, q: ArrayLike, gravity: ArrayLike = GRAVITY) -> Array:
    """N(θ) = ∂V/∂θ (..., nq): the joint forces that hold the robot still against gravity."""
    (q,) = batch_states(model, q=q)
    zero = np.zeros_like(q)
    return inverse_dynamics(model, q, zero, zero, gravity=gravity)


def nonlinear_effects(
    model: Model, q: ArrayLike, qd: ArrayLike, gravity: ArrayLike = GRAVITY
) -> Array:
    """The bias C(q, qd) qd + N(q) (..., nq) (Pinocchio's ``nonLinearEffects``)."""
    q, qd = batch_states(model, q=q, qd=qd)
    return inverse_dynamics(model, q, qd, np.zeros_like(q), gravity=gravity)


def forward_dynamics(
    model: Model,
    q: ArrayLike,
    qd: ArrayLike,
    tau: ArrayLike,
    gravity: ArrayLike = GRAVITY,
    tool_wrenches: Mapping[str, ArrayLike] | None = None,
) -> Array:
    """qdd (..., nq) solving M(q) qdd = tau − C(q, qd) qd − N(q) (− J_tᵀ F_t), by Cholesky.

    The bias is inverse dynamics at qdd = 0; M and its factorization come from the
    composite-rigid-body algorithm chunk by chunk (:mod:`urdfdyn.fast_crba`). Raises
    :class:`~urdfdyn.errors.SingularMassMatrixError` when M is not positive definite."""
    if tool_wrenches is None:
        # One state, float64 arrays (nq,) (a simulator's stage): the bias and M from the
        # low-latency paths. (None for other inputs or a non-finite entry: batch_states below
        # converts them or names the entry.)
        qdd = _forward_dynamics_one_state(model, q, qd, tau, gravity)
        if qdd is not None:
            return qdd
    q, qd, tau = batch_states(model, q=q, qd=qd, tau=tau)
    if q.ndim == 1 and tool_wrenches is None:
        if model.nq == 0:
            return np.zeros(0)
        qdd = _forward_dynamics_one_state(model, q, qd, tau, gravity)
        assert qdd is not None, "a checked float64 state"
        return qdd
    bias = inverse_dynamics(
        model, q, qd, np.zeros_like(q), gravity=gravity, tool_wrenches=tool_wrenches
    )
    return solve_mass_batch(model, q, tau - bias)


def solve_mass_batch(model: Model, q: Array, rhs: Array) -> Array:
    """M(q)⁻¹ rhs for a batch q (..., nq) (more than one axis) and rhs (..., nq) or
    (..., nq, m): the chunked CRBA and its row Cholesky
    (:func:`urdfdyn.fast_crba.forward_dynamics_aligned`). Raises
    :class:`~urdfdyn.errors.SingularMassMatrixError` when M is not positive definite."""
    from .fast_crba import forward_dynamics_aligned

    n_samples = int(np.prod(q.shape[:-1], dtype=np.int64))
    X = forward_dynamics_aligned(
        model,
        np.reshape(q, (n_samples, model.nq)),
        np.reshape(rhs, (n_samples, *rhs.shape[q.ndim - 1 :])),
    )
    if X is None:
        from .lagrangian import mass_matrix

        raise _singular(model, mass_matrix(model, q))
    return X.reshape(rhs.shape)


def solve_mass_one(model: Model, M: Array, rhs: Array) -> Array:
    """M⁻¹ rhs for one state's M (nq, nq) and rhs (nq,) or (nq, m). Cholesky only tells M
    positive definite (else :class:`~urdfdyn.errors.SingularMassMatrixError`): numpy has no
    Cholesky solve (its triangular solves are LU solves), and one LU solve of M costs half of
    the two."""
    try:
        np.linalg.cholesky(M)
    except np.linalg.LinAlgError:
        raise _singular(model, M) from None
    return np.linalg.solve(M, rhs)


def _forward_dynamics_one_state(
    model: Model, q: object, qd: object, tau: object, gravity: ArrayLike
) -> Array | None:
    """qdd (nq,) for one state q, qd, tau: float64 arrays (nq,), nq > 0; None when the state
    is not that or an entry is not finite. The bias ID(q, qd, 0) and M on one set of poses,
    from the low-latency paths (:mod:`urdfdyn.fast_small`), then one LAPACK solve (on one
    small matrix numpy beats the batched row layout here)."""
    if not (
        model.nq
        and type(tau) is np.ndarray
        and tau.shape == (model.nq,)  # type: ignore[attr-defined]
        and tau.dtype == np.float64  # type: ignore[attr-defined]
        and np.count_nonzero(np.isfinite(tau)) == model.nq  # type: ignore[call-overload]
    ):
        return None
    terms = bias_and_mass_matrix_one(model, q, qd, base_acceleration(gravity))
    if terms is None:
        return None
    bias, M = terms
    return solve_mass_one(model, M, tau - bias)  # type: ignore[operator]


def _forward_dynamics_reference(
    model: Model,
    q: ArrayLike,
    qd: ArrayLike,
    tau: ArrayLike,
    gravity: ArrayLike = GRAVITY,
    tool_wrenches: Mapping[str, ArrayLike] | None = None,
) -> Array:
    """:func:`forward_dynamics` with the root-frame Property-2 mass matrix and
    ``np.linalg.cholesky`` (the reference for the throughput path)."""
    from .lagrangian import _mass_matrix_property2

    q, qd, tau = batch_states(model, q=q, qd=qd, tau=tau)
    bias = inverse_dynamics(
        model, q, qd, np.zeros_like(q), gravity=gravity, tool_wrenches=tool_wrenches
    )
    M = _mass_matrix_property2(model, q)
    try:
        L = np.linalg.cholesky(M)
    except np.linalg.LinAlgError:
        raise _singular(model, M) from None
    return cholesky_solve(L, tau - bias)


def _singular(model: Model, M: Array) -> SingularMassMatrixError:
    """The error for a mass matrix M (..., nq, nq) that is not positive definite, naming the
    joints whose diagonal entry is not positive at some sample."""
    massless = [
        n
        for n, d in zip(
            model.joint_names,
            np.min(np.diagonal(M, 0, -2, -1).reshape(-1, model.nq), axis=0),
            strict=True,
        )
        if d <= 0.0
    ]
    return SingularMassMatrixError(
        f"model '{model.name}': the mass matrix is not positive definite, forward dynamics "
        f"is undefined (joints moving no mass: {', '.join(massless[:6]) or 'none'}"
        f"{', ...' if len(massless) > 6 else ''})"
    )


def cholesky_solve(L: Array, b: Array) -> Array:
    """x (..., n) with L Lᵀ x = b, L (..., n, n) lower triangular: forward then back
    substitution, batched (an O(n²) loop over rows, vectorized over the batch)."""
    n = L.shape[-1]
    y = np.empty(np.broadcast_shapes(L.shape[:-1], b.shape))
    for i in range(n):
        y[..., i] = (b[..., i] - np.sum(L[..., i, :i] * y[..., :i], axis=-1)) / L[..., i, i]
    x = y
    for i in reversed(range(n)):
        x[..., i] = (y[..., i] - np.sum(L[..., i + 1 :, i] * x[..., i + 1 :], axis=-1)) / L[
            ..., i, i
        ]
    return x


def batch_states(model: Model, **arrays: ArrayLike) -> list[Array]:
    """Check and broadcast state arrays to a common shape (..., nq) of finite float64.

    Raises :class:`~urdfdyn.errors.TrajectoryError` naming the argument for a wrong last
    dimension or a non-finite value (and the first bad sample of a batch).
    """
    out = [_real_array(name, value) for name, value in arrays.items()]
    shape = out[0].shape
    if shape and shape[-1] == model.nq and all(a.shape == shape for a in out):
        # The usual case, one shape, checked at once: small inputs joined, large ones by a
        # sum each (finite when every entry is, or when it overflows; no isfinite array);
        # only otherwise are the entries looked at.
        if out[0].size <= 4096:
            if np.isfinite(np.concatenate(out, axis=None)).all():
                return out
        else:
            with np.errstate(over="ignore", invalid="ignore"):
                total = sum(float(np.add.reduce(a, axis=None)) for a in out)
            if math.isfinite(total):
                return out
    return _checked_states(model, arrays)


def _plain_batch(model: Model, **arrays: ArrayLike) -> list[Array] | None:
    """The arrays themselves when all are float64 ndarrays of one shape (..., nq) with at least
    one batch axis (their values not checked), else None."""
    out = list(arrays.values())
    shape = getattr(out[0], "shape", ())
    if len(shape) < 2 or shape[-1] != model.nq:
        return None
    for a in out:
        if type(a) is not np.ndarray or a.dtype != np.float64 or a.shape != shape:
            return None
    return out


def _real_array(name: str, value: ArrayLike) -> Array:
    """``value`` as a float64 array; complex, boolean and object (e.g. None) entries are a
    TrajectoryError naming ``name`` (integers and other float types are converted)."""
    if type(value) is np.ndarray and value.dtype == np.float64:
        return value
    a = np.asarray(value)
    if a.dtype.kind not in "fiu":
        raise TrajectoryError(
            f"{name}: expected real numbers (float or integer), got an array of dtype {a.dtype}"
        )
    return a.astype(np.float64, copy=False)


def _tool_wrench(frame: str, value: ArrayLike, batch: tuple[int, ...]) -> Array:
    """The tool wrench of ``frame`` as a float array (6,) or (..., 6) that broadcasts against
    the batch shape ``batch``; otherwise a TrajectoryError naming the frame."""
    F_t = _real_array(f"tool_wrenches[{frame!r}]", value)
    try:
        ok = F_t.ndim >= 1 and F_t.shape[-1] == 6
        if ok:
            np.broadcast_shapes(F_t.shape[:-1], batch)
    except ValueError:
        ok = False
    if not ok:
        raise TrajectoryError(
            f"tool_wrenches[{frame!r}]: expected a wrench (f, tau) of shape (6,) or (..., 6) "
            f"matching the batch shape {batch}, got {F_t.shape}"
        )
    if not np.all(np.isfinite(F_t)):
        raise TrajectoryError(f"tool_wrenches[{frame!r}]: non-finite value")
    return F_t


def _checked_states(model: Model, arrays: Mapping[str, ArrayLike]) -> list[Array]:
    """batch_states, array by array, with the error for the first bad one."""
    out = []
    for name, value in arrays.items():
        a = _real_array(name, value)
        if a.ndim == 0 or a.shape[-1] != model.nq:
            raise TrajectoryError(
                f"{name}: expected shape (nq,) or (..., nq) with nq = {model.nq} "
                f"({', '.join(model.joint_names[:4])}{', ...' if model.nq > 4 else ''}), "
                f"got {a.shape}"
            )
        if not np.all(np.isfinite(a)):
            bad = np.argwhere(~np.isfinite(a))[0]
            where = f" at sample {tuple(int(k) for k in bad[:-1])}" if a.ndim > 1 else ""
            raise TrajectoryError(
                f"{name}: non-finite value {a[tuple(bad)]} for joint "
                f"'{model.joint_names[bad[-1]]}'{where}"
            )
        out.append(a)
    try:
        shape = np.broadcast_shapes(*(a.shape for a in out))
    except ValueError:
        shapes = ", ".join(f"{name} {a.shape}" for name, a in zip(arrays, out, strict=True))
        raise TrajectoryError(
            f"{', '.join(arrays)}: the batch shapes do not match ({shapes}); expected the "
            f"same shape (..., nq) or shapes that broadcast"
        ) from None
    return [np.broadcast_to(a, shape) for a in out]

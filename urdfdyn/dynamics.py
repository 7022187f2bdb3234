"""Inverse dynamics by the coordinate-invariant Newton–Euler recursion (SPEC §3).

All functions take the model and batched states: ``q``, ``qd``, ``qdd`` of shape ``(nq,)``
for one state or ``(N, nq)`` for N states (any leading batch shape works), in the order of
``model.joint_names``. One call handles the whole batch; the only Python loops run over the
joints of the tree.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .errors import TrajectoryError
from .model import Model
from .spatial import Ad_inv_T_wrench, Ad_inv_twist, ad_T, bracket, exp_twist

Array = NDArray[np.float64]

GRAVITY = (0.0, 0.0, -9.81)
"""Default gravity in the root link frame, m/s²."""


def inverse_dynamics(
    model: Model,
    q: ArrayLike,
    qd: ArrayLike,
    qdd: ArrayLike,
    gravity: ArrayLike = GRAVITY,
) -> Array:
    """Joint forces ``tau`` that produce accelerations ``qdd`` at state ``(q, qd)``.

    Shapes: ``q, qd, qdd`` (..., nq) -> ``tau`` (..., nq), in ``model.joint_names`` order;
    N·m for revolute and continuous joints, N for prismatic ones. ``gravity`` (3,) is in the
    root link frame. With coupled mimic joints each mimic joint's force is projected onto its
    driving coordinate (``tau_ref += multiplier * tau_mimic``).

    >>> import urdfdyn, numpy as np
    >>> m = urdfdyn.load_string('''<robot name="p"><link name="base"/>
    ...   <link name="bob"><inertial><origin xyz="0 0 -2"/><mass value="3"/>
    ...     <inertia ixx="0" iyy="0" izz="0" ixy="0" ixz="0" iyz="0"/></inertial></link>
    ...   <joint name="swing" type="continuous"><parent link="base"/><child link="bob"/>
    ...     <axis xyz="1 0 0"/></joint></robot>''')
    >>> float(inverse_dynamics(m, [np.pi / 2], [0.0], [1.0])[0])   # m l² θ̈ + m g l sin θ
    70.86
    """
    q, qd, qdd = batch_states(model, q=q, qd=qd, qdd=qdd)
    tau = joint_forces(
        model,
        model.joint_positions(q),
        model.joint_rates(qd),
        model.joint_rates(qdd),
        base_acceleration=base_acceleration(gravity),
    )
    return model.coordinate_forces(tau)


def base_acceleration(gravity: ArrayLike) -> Array:
    """V̇₀ = (−g, 0): the base accelerating upward at g stands in for gravity (SPEC §3)."""
    g = np.asarray(gravity, dtype=float)
    if g.shape != (3,) or not np.all(np.isfinite(g)):
        raise ValueError(f"gravity must be 3 finite numbers, got {gravity!r}")
    return np.concatenate([-g, np.zeros(3)])


def joint_forces(
    model: Model,
    theta: Array,
    theta_d: Array,
    theta_dd: Array,
    *,
    base_velocity: ArrayLike = (0.0,) * 6,
    base_acceleration: ArrayLike = (0.0,) * 6,
) -> Array:
    """The Newton–Euler recursion over the moving joints of the tree.

    ``theta, theta_d, theta_dd`` (..., n) are positions, velocities and accelerations of
    every moving joint (coupled mimic joints included). ``base_velocity`` V₀ and
    ``base_acceleration`` V̇₀ are body twists of the root frame (6,) or (..., 6). Returns the
    joint forces τᵢ = ξᵢᵀ Fᵢ (..., n).
    """
    xi, M, parent = model.joint_twist, model.body_inertia, model.joint_parent
    n = model.n_joints
    batch = theta.shape[:-1]
    V0 = np.broadcast_to(np.asarray(base_velocity, dtype=float), (*batch, 6))
    Vd0 = np.broadcast_to(np.asarray(base_acceleration, dtype=float), (*batch, 6))

    g: list[Array] = [np.empty(0)] * n  # g_{λ(i),i}(θᵢ), pose of Cᵢ in C_λ(i)
    V: list[Array] = [np.empty(0)] * n  # body twist of Cᵢ
    Vd: list[Array] = [np.empty(0)] * n  # its derivative
    F: list[Array] = [np.empty(0)] * n  # wrench of link λ(i) on link i, in Cᵢ

    # Forward recursion, i = 1..n.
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
        # Fᵢ starts as Mᵢ V̇ᵢ − adᵀ_{Vᵢ} Mᵢ Vᵢ; the children's wrenches are added below.
        F[i] = (M[i] @ Vd[i][..., None])[..., 0] - ad_T(V[i], (M[i] @ V[i][..., None])[..., 0])

    # Backward recursion, i = n..1: τᵢ = ξᵢᵀ Fᵢ, and F_λ(i) += Adᵀ_{g⁻¹_{λ(i),i}} Fᵢ.
    tau = np.empty((*batch, n))
    for i in reversed(range(n)):
        tau[..., i] = F[i] @ xi[i]
        if parent[i] >= 0:
            F[parent[i]] = F[parent[i]] + Ad_inv_T_wrench(g[i], F[i])
    return tau


def batch_states(model: Model, **arrays: ArrayLike) -> list[Array]:
    """Check and broadcast state arrays to a common shape (..., nq) of finite float64.

    Raises :class:`~urdfdyn.errors.TrajectoryError` naming the argument for a wrong last
    dimension or a non-finite value (and the first bad sample of a batch).
    """
    out = []
    for name, value in arrays.items():
        a = np.asarray(value, dtype=float)
        if a.ndim == 0 or a.shape[-1] != model.nq:
            raise TrajectoryError(
                f"{name}: expected shape (nq,) or (N, nq) with nq = {model.nq} "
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
    shape = np.broadcast_shapes(*(a.shape for a in out))
    return [np.broadcast_to(a, shape) for a in out]

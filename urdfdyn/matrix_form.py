"""The matrix form of the dynamics: the closed-form operators of the notes (SPEC §4).

This module is the notes' exposition in code, and a cross-check of the recursions. For ONE
state of a tree robot it builds the stacked operators over the ``n`` moving joints

- ``xi``    (6n, n)   blockdiag(ξ₁..ξ_n), the joint twists;
- ``M``     (6n, 6n)  blockdiag(M₁..M_n), the body inertias;
- ``Gamma`` (6n, 6n)  block (i, λ(i)) = Ad_{g⁻¹_{λ(i),i}}, strictly lower triangular, nilpotent;
- ``G``     (6n, 6n)  (I − Γ)⁻¹, block (i, j) = Ad_{g⁻¹_{j,i}} when j is i or an ancestor of i;
- ``P0``    (6n, 6)   block i = Ad_{g⁻¹_{0,i}} for the root's children, zero otherwise;
- ``ad_xi_thetad`` (6n, 6n) blockdiag(−ad_{ξᵢθ̇ᵢ}), ``adT_V`` (6n, 6n) blockdiag(−adᵀ_{Vᵢ})
  (the minus signs are part of the definitions, as in SPEC §4);

and from them, with V = G ξ θ̇ and V̇₀ = (−g, 0),

    τ = M(θ) θ̈ + C(θ, θ̇) θ̇ + φ(θ) + J_tᵀ(θ) F_t
    M(θ)    = ξᵀ Gᵀ M G ξ
    C(θ,θ̇)  = ξᵀ Gᵀ (M G ad_{ξθ̇} Γ + adᵀ_V M) G ξ
    φ(θ)    = ξᵀ Gᵀ M G P₀ V̇₀
    J_t(θ)  = P_t G ξ

Stacking the Newton–Euler recursion of SPEC §3 gives exactly these: V = Γ V + ξ θ̇ (+ P₀ V₀),
V̇ = Γ V̇ + ξ θ̈ + ad_{ξθ̇} Γ V + P₀ V̇₀, F = Γᵀ F + M V̇ + adᵀ_V M V + P_tᵀ F_t, τ = ξᵀ F.

``C`` here is the Newton–Euler factorization: it gives the right product C θ̇, but it is not,
in general, the Christoffel matrix of SPEC §5 (for which Ṁ − 2C is skew), hence the name
:meth:`MatrixForm.coriolis_newton_euler`.

Every result is returned in the coordinates q (length nq) through the coordinate matrix S
(n, nq) of the model: vectors as Sᵀ x, matrices as Sᵀ X S, Jacobians as J S, so coupled mimic
joints are handled. The cost is O(n³) (dense 6n×6n products): this is for exposition and
cross-checking, not for speed; use :func:`urdfdyn.inverse_dynamics` for that.

>>> import urdfdyn, numpy as np
>>> m = urdfdyn.load_string('''<robot name="p"><link name="base"/>
...   <link name="bob"><inertial><origin xyz="0 0 -2"/><mass value="3"/>
...     <inertia ixx="0" iyy="0" izz="0" ixy="0" ixz="0" iyz="0"/></inertial></link>
...   <joint name="swing" type="continuous"><parent link="base"/><child link="bob"/>
...     <axis xyz="1 0 0"/></joint></robot>''')
>>> mf = operators(m, [np.pi / 2])
>>> mf.mass_matrix().tolist(), round(float(mf.gravity()[0]), 10)   # m l², m g l sin θ
([[12.0]], 58.86)
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .dynamics import GRAVITY, base_acceleration, batch_states
from .model import Model
from .spatial import ad, adjoint, exp_twist, inverse

Array = NDArray[np.float64]


@dataclass(frozen=True, eq=False)
class MatrixForm:
    """The stacked operators of SPEC §4 at one state (n moving joints, nq coordinates).

    Fields (all read-only arrays):

    - ``xi`` (6n, n), ``M`` (6n, 6n), ``Gamma`` (6n, 6n), ``G`` (6n, 6n), ``P0`` (6n, 6),
      ``ad_xi_thetad`` (6n, 6n), ``adT_V`` (6n, 6n): as in the module docstring;
    - ``V`` (6n,): stacked body twists, V = G ξ θ̇; ``Vdot0`` (6,): (−g, 0);
    - ``q``, ``qd`` (nq,): the state; ``theta``, ``theta_d`` (n,): joint positions and rates;
    - ``S`` (n, nq): the coordinate matrix; ``g_parent`` (n, 4, 4): g_{λ(i),i}(θᵢ);
      ``model``: the model.
    """

    model: Model
    q: Array
    qd: Array
    theta: Array
    theta_d: Array
    S: Array
    g_parent: Array
    xi: Array
    M: Array
    Gamma: Array
    G: Array
    P0: Array
    ad_xi_thetad: Array
    adT_V: Array  # noqa: N815 (SPEC §4's name for blockdiag(−adᵀ_{Vᵢ}))
    V: Array
    Vdot0: Array

    @property
    def n(self) -> int:
        """Number of moving joints (the block count)."""
        return self.theta.shape[0]

    def _Gxi(self) -> Array:
        """(6n, n) G ξ: column i is joint i's twist carried to every body it moves."""
        return self.G @ self.xi

    def mass_matrix(self) -> Array:
        """(nq, nq) mass matrix Sᵀ (ξᵀ Gᵀ M G ξ) S."""
        Gxi = self._Gxi()
        M_joint = Gxi.T @ self.M @ Gxi  # M(θ) = ξᵀ Gᵀ M G ξ
        return self.S.T @ M_joint @ self.S  # coupled coordinates: Sᵀ M S

    def coriolis_newton_euler(self) -> Array:
        """(nq, nq) Newton–Euler Coriolis factor Sᵀ C S, with
        C = ξᵀ Gᵀ (M G ad_{ξθ̇} Γ + adᵀ_V M) G ξ.

        Only the product C q̇ is meaningful: this C is not the Christoffel matrix (SPEC §5),
        and Ṁ − 2C is not skew-symmetric in general.
        """
        Gxi = self._Gxi()
        inner = self.M @ self.G @ self.ad_xi_thetad @ self.Gamma  # M G ad_{ξθ̇} Γ
        inner = inner + self.adT_V @ self.M  # + adᵀ_V M
        C_joint = Gxi.T @ inner @ Gxi  # C = ξᵀ Gᵀ (…) G ξ
        return self.S.T @ C_joint @ self.S

    def gravity(self) -> Array:
        """(nq,) gravity forces Sᵀ (ξᵀ Gᵀ M G P₀ V̇₀)."""
        phi = self._Gxi().T @ self.M @ self.G @ self.P0 @ self.Vdot0  # φ = ξᵀ Gᵀ M G P₀ V̇₀
        return self.S.T @ phi

    def tool_projection(self, frame: str) -> Array:
        """(6, 6n) P_t of link frame ``frame``: Ad_{g⁻¹_{b,t}} on the block of the body b the
        frame is attached to (g_{b,t} = its pose in C_b), zero elsewhere (all zero for a link
        of the fixed base). P_t V is the body twist of the frame."""
        link = self.model.link(frame)
        P_t = np.zeros((6, 6 * self.n))
        if link.body >= 0:
            b = link.body
            P_t[:, 6 * b : 6 * b + 6] = adjoint(inverse(link.pose))  # Ad_{g⁻¹_{b,t}}
        return P_t

    def tool_jacobian(self, frame: str) -> Array:
        """(6, nq) body Jacobian J_t S = P_t G ξ S of link frame ``frame``: J_t q̇ is the
        frame's body twist (v, ω) in its own axes (Pinocchio's LOCAL frame Jacobian)."""
        return self.tool_projection(frame) @ self._Gxi() @ self.S  # J_t = P_t G ξ

    def inverse_dynamics(
        self, qdd: ArrayLike, tool_wrenches: Mapping[str, ArrayLike] | None = None
    ) -> Array:
        """(nq,) τ = M q̈ + C q̇ + φ + Σ_t J_tᵀ F_t at this state.

        ``qdd`` (nq,). ``tool_wrenches`` maps link frame names to the wrench (f, τ) (6,) that
        the frame exerts on its environment, in that frame's axes (SPEC §3; the opposite of
        Pinocchio's ``fext``).
        """
        (qdd,) = batch_states(self.model, qdd=qdd)
        if qdd.ndim != 1:
            raise ValueError(f"qdd: one state (nq,) expected, got shape {qdd.shape}")
        tau = self.mass_matrix() @ qdd  # M q̈
        tau = tau + self.coriolis_newton_euler() @ self.qd  # + C q̇
        tau = tau + self.gravity()  # + φ
        for frame, F_t in (tool_wrenches or {}).items():
            F_t = np.asarray(F_t, dtype=float)
            if F_t.shape != (6,) or not np.all(np.isfinite(F_t)):
                raise ValueError(f"tool wrench of '{frame}': 6 finite numbers expected")
            tau = tau + self.tool_jacobian(frame).T @ F_t  # + J_tᵀ F_t
        return tau


def _blockdiag(blocks: Array) -> Array:
    """(n, r, c) blocks -> (n r, n c) block-diagonal matrix."""
    n, r, c = blocks.shape
    out = np.zeros((n * r, n * c))
    for i in range(n):
        out[i * r : (i + 1) * r, i * c : (i + 1) * c] = blocks[i]
    return out


def _readonly(a: Array) -> Array:
    a = np.ascontiguousarray(a, dtype=float)
    a.setflags(write=False)
    return a


def operators(
    model: Model,
    q: ArrayLike,
    qd: ArrayLike | None = None,
    gravity: ArrayLike = GRAVITY,
) -> MatrixForm:
    """The stacked operators of SPEC §4 at one state ``q`` (nq,), ``qd`` (nq,) (zero if
    omitted), with ``gravity`` (3,) in the root link frame. See :class:`MatrixForm`."""
    if qd is None:
        qd = np.zeros(model.nq)
    q, qd = batch_states(model, q=q, qd=qd)
    if q.ndim != 1:
        raise ValueError(f"q, qd: one state (nq,) expected, got shape {q.shape}")
    n, parent = model.n_joints, model.joint_parent
    theta = model.joint_positions(q)  # θ = S q + offset
    theta_d = model.joint_rates(qd)  # θ̇ = S q̇
    S = model.coordinate_matrix  # (n, nq)

    g = model.joint_home @ exp_twist(model.joint_twist, theta)  # g_{λ(i),i}(0) exp(ξ̂ᵢ θᵢ)
    Ad_inv = adjoint(inverse(g))  # (n, 6, 6) Ad_{g⁻¹_{λ(i),i}}

    xi = _blockdiag(model.joint_twist[:, :, None])  # ξ = blockdiag(ξᵢ), (6n, n)
    M = _blockdiag(np.asarray(model.body_inertia))  # M = blockdiag(Mᵢ)

    Gamma = np.zeros((6 * n, 6 * n))
    P0 = np.zeros((6 * n, 6))
    for i in range(n):
        rows = slice(6 * i, 6 * i + 6)
        if parent[i] >= 0:
            p = parent[i]
            Gamma[rows, 6 * p : 6 * p + 6] = Ad_inv[i]  # Γ_{i,λ(i)} = Ad_{g⁻¹_{λ(i),i}}
        else:
            P0[rows] = Ad_inv[i]  # P₀ block i = Ad_{g⁻¹_{0,i}} when λ(i) = 0

    # G by the ancestry formula: G_ii = I, G_ij = Ad_{g⁻¹_{λ(i),i}} G_{λ(i),j} for j ≤ λ(i).
    G = np.zeros((6 * n, 6 * n))
    for i in range(n):
        rows = slice(6 * i, 6 * i + 6)
        G[rows, rows] = np.eye(6)  # G_ii = Ad_{g⁻¹_{i,i}} = I
        if parent[i] >= 0:
            p = parent[i]
            G[rows, : 6 * p + 6] = Ad_inv[i] @ G[6 * p : 6 * p + 6, : 6 * p + 6]  # g_{j,i}

    V = G @ xi @ theta_d  # V = G ξ θ̇ (base at rest)
    ad_xi_thetad = _blockdiag(-ad(model.joint_twist * theta_d[:, None]))  # −ad_{ξᵢθ̇ᵢ}
    adT_V = _blockdiag(-np.swapaxes(ad(V.reshape(n, 6)), -1, -2))  # −adᵀ_{Vᵢ}

    return MatrixForm(
        model=model,
        q=_readonly(q),
        qd=_readonly(qd),
        theta=_readonly(theta),
        theta_d=_readonly(theta_d),
        S=_readonly(S),
        g_parent=_readonly(g),
        xi=_readonly(xi),
        M=_readonly(M),
        Gamma=_readonly(Gamma),
        G=_readonly(G),
        P0=_readonly(P0),
        ad_xi_thetad=_readonly(ad_xi_thetad),
        adT_V=_readonly(adT_V),
        V=_readonly(V),
        Vdot0=_readonly(base_acceleration(gravity)),  # V̇₀ = (−g, 0)
    )


def mass_matrix(model: Model, q: ArrayLike) -> Array:
    """(nq, nq) M(q) by the matrix form (see :meth:`MatrixForm.mass_matrix`)."""
    return operators(model, q).mass_matrix()


def coriolis_newton_euler(model: Model, q: ArrayLike, qd: ArrayLike) -> Array:
    """(nq, nq) Newton–Euler Coriolis factor (see :meth:`MatrixForm.coriolis_newton_euler`)."""
    return operators(model, q, qd).coriolis_newton_euler()


def gravity(model: Model, q: ArrayLike, gravity: ArrayLike = GRAVITY) -> Array:
    """(nq,) gravity forces φ(q) by the matrix form."""
    return operators(model, q, gravity=gravity).gravity()


def tool_jacobian(model: Model, q: ArrayLike, frame: str) -> Array:
    """(6, nq) body Jacobian of link frame ``frame`` by the matrix form."""
    return operators(model, q).tool_jacobian(frame)


def inverse_dynamics(
    model: Model,
    q: ArrayLike,
    qd: ArrayLike,
    qdd: ArrayLike,
    gravity: ArrayLike = GRAVITY,
    tool_wrenches: Mapping[str, ArrayLike] | None = None,
) -> Array:
    """(nq,) τ = M q̈ + C q̇ + φ + Σ J_tᵀ F_t for one state, by the matrix form."""
    return operators(model, q, qd, gravity).inverse_dynamics(qdd, tool_wrenches)

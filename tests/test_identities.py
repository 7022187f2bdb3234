"""Identities of the dynamics that need no oracle (issue 4), on example-robot-data robots:
the Panda (a coupled mimic finger), the UR5, Talos reduced (a 32-DoF tree whose two legs,
torso, arms and head are separate branches) and the continuous double pendulum, at random
states from ``urdfdyn.compare.random_states``.

- M four ways: Property 2 (``lagrangian.mass_matrix``) = the matrix form ξᵀGᵀMGξ =
  Σᵢ Jᵢᵀ Mᵢ Jᵢ (body Jacobians of the joint frames) = columns of ID(q, 0, eᵢ) − ID(q, 0, 0);
- C q̇ three ways: Christoffel C = the Newton–Euler matrix-form C = ID(q, q̇, 0) − ID(q, 0, 0);
- ∂M/∂q (analytic) against central differences of M; Ṁ − 2C skew with Ṁ = Σₖ ∂M/∂qₖ q̇ₖ;
- FD(ID(q̈)) = q̈; gravity_forces = ID(q, 0, 0); nonlinear_effects = C q̇ + N;
- N = ∂V/∂q (central differences of the potential energy); T = ½ q̇ᵀ M q̇;
- M symmetric positive definite, with exact zero blocks between Talos's branches;
- batching: one (N, nq) call (and one (2, 2, nq) call) equals N single calls, for every
  function.

Errors are max |ours − ref| / max(1, max |ref|) (relative to the scale of the quantity);
the tolerance is 1e-10 except where finite differences are involved (stated there).
"""

from __future__ import annotations

import warnings
from functools import cache

import numpy as np
import pytest
from robotdata import example_robot_data_dir

import urdfdyn
from urdfdyn import dynamics, kinematics, lagrangian, matrix_form
from urdfdyn.compare import random_states

TOL = 1e-10
N_STATES = 3
ZERO_G = (0.0, 0.0, 0.0)
ROBOTS = {
    "panda": "panda_description/urdf/panda.urdf",
    "ur5": "ur_description/urdf/ur5_robot.urdf",
    "talos": "talos_data/robots/talos_reduced.urdf",
    "double_pendulum": "double_pendulum_description/urdf/double_pendulum_continuous.urdf",
}
robots = pytest.mark.parametrize("robot", list(ROBOTS))

# Central differences with step h: truncation error ~ h² |f'''| / 6 ≈ 1e-13 and round-off
# ~ eps |f| / h ≈ 2e-10 (relative to the scale of f), so 1e-6 leaves a wide margin while
# still catching any real error in an analytic derivative (those are O(1)).
FD_STEP = 1e-6
FD_TOL = 1e-6


@cache
def _model(robot: str) -> urdfdyn.Model:
    d = example_robot_data_dir()
    if d is None:
        pytest.fail("example-robot-data is not installed: pip install '.[test]'")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", urdfdyn.UrdfWarning)
        return urdfdyn.load(d / ROBOTS[robot])


def _states(robot: str, seed: int = 11):
    """(q, qd, qdd) each (N_STATES, nq)."""
    return random_states(_model(robot), N_STATES, seed)


def _rel(ours, ref) -> float:
    """max |ours − ref| / max(1, max |ref|)."""
    ours, ref = np.asarray(ours, dtype=float), np.asarray(ref, dtype=float)
    assert ours.shape == ref.shape, (ours.shape, ref.shape)
    return float(np.abs(ours - ref).max() / max(1.0, np.abs(ref).max()))


def _check(robot: str, quantity: str, ours, ref, tol: float = TOL) -> None:
    err = _rel(ours, ref)
    assert err <= tol, f"{robot}: {quantity}: relative error {err:.3g} > {tol:g}"


def _ID(model, q, qd, qdd, gravity=urdfdyn.GRAVITY):
    return dynamics.inverse_dynamics(model, q, qd, qdd, gravity=gravity)


# --------------------------------------------------------------------------- mass matrix


@robots
def test_mass_matrix_four_ways(robot):
    model = _model(robot)
    q, _, _ = _states(robot)
    M = lagrangian.mass_matrix(model, q)  # Property 2, batched
    frames = [j.child_link for j in model.joints]  # the joint frame C_i of each moving body
    bodies = [model.link(f).body for f in frames]
    assert bodies == list(range(model.n_joints))
    assert all(np.array_equal(model.link(f).pose, np.eye(4)) for f in frames)
    for s in range(N_STATES):
        # The matrix form, one state.
        M_mf = matrix_form.operators(model, q[s]).mass_matrix()
        _check(robot, f"M Property 2 vs matrix form (state {s})", M[s], M_mf)
        # Σᵢ Jᵢᵀ Mᵢ Jᵢ with the body Jacobians of the joint frames.
        J = kinematics.jacobians(model, q[s], frames, body=True)  # (n, 6, nq)
        M_J = np.einsum("iak,iab,ibl->kl", J, model.body_inertia, J)
        _check(robot, f"M Property 2 vs Σ Jᵢᵀ Mᵢ Jᵢ (state {s})", M[s], M_J)
        # Columns of ID(q, 0, eᵢ) − ID(q, 0, 0), gravity off, in one batched call.
        qdd = np.vstack([np.zeros(model.nq), np.eye(model.nq)])
        tau = _ID(model, np.broadcast_to(q[s], qdd.shape), np.zeros_like(qdd), qdd, ZERO_G)
        _check(robot, f"M Property 2 vs ID columns (state {s})", M[s], (tau[1:] - tau[0]).T)


@robots
def test_mass_matrix_symmetric_positive_definite(robot):
    model = _model(robot)
    q, _, _ = _states(robot)
    M = lagrangian.mass_matrix(model, q)
    asym = np.abs(M - np.swapaxes(M, -1, -2)).max() / np.abs(M).max()
    assert asym <= 1e-15, f"{robot}: M not symmetric: max |M − Mᵀ| / max |M| = {asym:.3g}"
    lam = np.linalg.eigvalsh(M)
    assert lam.min() > 0, f"{robot}: M not positive definite: min eigenvalue {lam.min():.3g}"


def test_talos_branches_decouple():
    """M_ij = 0 exactly (and ∂M_ij/∂q = 0) when joints i, j lie on different branches."""
    model = _model("talos")
    q, _, _ = _states("talos")
    names = model.joint_names
    left = [k for k, n in enumerate(names) if n.startswith("leg_left")]
    right = [k for k, n in enumerate(names) if n.startswith("leg_right")]
    upper = [k for k, n in enumerate(names) if not n.startswith("leg_")]
    assert len(left) == len(right) == 6 and len(upper) == 20
    M = lagrangian.mass_matrix(model, q)
    dM = lagrangian.mass_matrix_derivative(model, q)
    for a, b, what in [(left, right, "left leg / right leg"), (left, upper, "left leg / upper"),
                       (right, upper, "right leg / upper")]:
        block = M[:, a][:, :, b]
        assert np.all(block == 0.0), f"talos: M block {what} not zero: {np.abs(block).max()}"
        dblock = dM[:, a][:, :, b]
        assert np.all(dblock == 0.0), f"talos: ∂M block {what} not zero: {np.abs(dblock).max()}"
        for s in range(N_STATES):
            M_mf = matrix_form.operators(model, q[s]).mass_matrix()
            err = np.abs(M_mf[np.ix_(a, b)]).max() / np.abs(M_mf).max()
            assert err <= TOL, f"talos: matrix-form M block {what} not zero: {err:.3g}"
    # Within a branch the blocks are not zero (the test would be vacuous otherwise).
    assert np.all(np.abs(M[:, left][:, :, left]).max(axis=(1, 2)) > 0)


# --------------------------------------------------------------------------- Coriolis


@robots
def test_coriolis_product_three_ways(robot):
    model = _model(robot)
    q, qd, _ = _states(robot)
    zero = np.zeros_like(q)
    C = lagrangian.coriolis_matrix(model, q, qd)  # Christoffel, batched
    Cqd = np.einsum("...ij,...j->...i", C, qd)
    Cqd_id = _ID(model, q, qd, zero) - _ID(model, q, zero, zero)
    _check(robot, "C qd Christoffel vs ID(q, qd, 0) − ID(q, 0, 0)", Cqd, Cqd_id)
    for s in range(N_STATES):
        C_ne = matrix_form.operators(model, q[s], qd[s]).coriolis_newton_euler()
        _check(robot, f"C qd Christoffel vs Newton–Euler matrix form (state {s})",
               Cqd[s], C_ne @ qd[s])


@robots
def test_mass_matrix_derivative_central_differences(robot):
    model = _model(robot)
    q, _, _ = _states(robot)
    dM = lagrangian.mass_matrix_derivative(model, q)  # (S, nq, nq, nq), [.., i, j, k]
    h = FD_STEP
    for s in range(N_STATES):
        E = h * np.eye(model.nq)
        M_plus = lagrangian.mass_matrix(model, q[s] + E)  # (nq: k, nq, nq)
        M_minus = lagrangian.mass_matrix(model, q[s] - E)
        dM_fd = np.moveaxis((M_plus - M_minus) / (2 * h), 0, -1)  # [i, j, k]
        _check(robot, f"∂M/∂q analytic vs central differences (state {s})",
               dM[s], dM_fd, FD_TOL)


@robots
def test_mdot_minus_2c_skew(robot):
    model = _model(robot)
    q, qd, _ = _states(robot)
    Mdot = np.einsum("...ijk,...k->...ij", lagrangian.mass_matrix_derivative(model, q), qd)
    C = lagrangian.coriolis_matrix(model, q, qd)
    N = Mdot - 2 * C
    _check(robot, "Ṁ − 2C + (Ṁ − 2C)ᵀ (skew)", N + np.swapaxes(N, -1, -2),
           np.zeros_like(N))
    scale = max(1.0, np.abs(Mdot).max())
    assert np.abs(N + np.swapaxes(N, -1, -2)).max() <= TOL * scale, (
        f"{robot}: Ṁ − 2C not skew relative to |Ṁ| = {scale:.3g}"
    )


# --------------------------------------------------------------------------- forces


@robots
def test_forward_inverts_inverse(robot):
    model = _model(robot)
    q, qd, qdd = _states(robot)
    tau = _ID(model, q, qd, qdd)
    _check(robot, "FD(ID(qdd)) vs qdd", dynamics.forward_dynamics(model, q, qd, tau), qdd)


@robots
def test_gravity_and_bias(robot):
    model = _model(robot)
    q, qd, _ = _states(robot)
    zero = np.zeros_like(q)
    N = dynamics.gravity_forces(model, q)
    _check(robot, "gravity_forces vs ID(q, 0, 0)", N, _ID(model, q, zero, zero))
    for s in range(N_STATES):
        _check(robot, f"gravity_forces vs matrix-form φ (state {s})", N[s],
               matrix_form.operators(model, q[s]).gravity())
    Cqd = np.einsum("...ij,...j->...i", lagrangian.coriolis_matrix(model, q, qd), qd)
    _check(robot, "nonlinear_effects vs C qd + N", dynamics.nonlinear_effects(model, q, qd),
           Cqd + N)


@robots
def test_energies(robot):
    model = _model(robot)
    q, qd, _ = _states(robot)
    M = lagrangian.mass_matrix(model, q)
    T = lagrangian.kinetic_energy(model, q, qd)
    _check(robot, "kinetic energy vs ½ qdᵀ M qd", T,
           0.5 * np.einsum("...i,...ij,...j->...", qd, M, qd))
    _check(robot, "kinetic energy vs Σ ½ Vᵀ M V over the bodies", T,
           lagrangian.kinetic_energy_of_bodies(model, q, qd))
    # N = ∂V/∂q by central differences (FD_TOL: see FD_STEP).
    h = FD_STEP
    N = dynamics.gravity_forces(model, q)
    for s in range(N_STATES):
        E = h * np.eye(model.nq)
        dV = (lagrangian.potential_energy(model, q[s] + E)
              - lagrangian.potential_energy(model, q[s] - E)) / (2 * h)
        _check(robot, f"∂V/∂q central differences vs gravity_forces (state {s})",
               dV, N[s], FD_TOL)


# --------------------------------------------------------------------------- batching


def _functions(model):
    frames = [model.links[0].name, *(j.child_link for j in model.joints[-2:])]
    return {
        "inverse_dynamics": lambda q, qd, qdd: dynamics.inverse_dynamics(model, q, qd, qdd),
        "gravity_forces": lambda q, qd, qdd: dynamics.gravity_forces(model, q),
        "nonlinear_effects": lambda q, qd, qdd: dynamics.nonlinear_effects(model, q, qd),
        "forward_dynamics": lambda q, qd, qdd: dynamics.forward_dynamics(model, q, qd, qdd),
        "mass_matrix": lambda q, qd, qdd: lagrangian.mass_matrix(model, q),
        "mass_matrix_derivative": lambda q, qd, qdd: lagrangian.mass_matrix_derivative(model, q),
        "christoffel_symbols": lambda q, qd, qdd: lagrangian.christoffel_symbols(model, q),
        "coriolis_matrix": lambda q, qd, qdd: lagrangian.coriolis_matrix(model, q, qd),
        "kinetic_energy": lambda q, qd, qdd: lagrangian.kinetic_energy(model, q, qd),
        "potential_energy": lambda q, qd, qdd: lagrangian.potential_energy(model, q),
        "joint_poses": lambda q, qd, qdd: kinematics.joint_poses(model, q),
        "frame_poses": lambda q, qd, qdd: kinematics.frame_poses(model, q, frames),
        "jacobians (spatial)": lambda q, qd, qdd: kinematics.jacobians(model, q, frames),
        "jacobians (body)": lambda q, qd, qdd: kinematics.jacobians(model, q, frames, body=True),
        "frame_acceleration": lambda q, qd, qdd: np.stack(
            kinematics.frame_acceleration(model, q, qd, qdd, frames[-1]), axis=-2
        ),
    }


@robots
def test_batched_equals_single_calls(robot):
    model = _model(robot)
    n = 4
    q, qd, qdd = random_states(model, n, seed=5)
    for name, f in _functions(model).items():
        batched = np.asarray(f(q, qd, qdd))
        singles = np.array([f(q[s], qd[s], qdd[s]) for s in range(n)])
        assert batched.shape == singles.shape, (
            f"{robot}: {name}: batched shape {batched.shape} vs stacked singles {singles.shape}"
        )
        _check(robot, f"{name}: (N, nq) call vs N single calls", batched, singles)
        # Any leading batch shape: (2, 2, nq).
        nested = np.asarray(f(*(a.reshape(2, 2, model.nq) for a in (q, qd, qdd))))
        _check(robot, f"{name}: (2, 2, nq) call vs N single calls",
               nested.reshape(singles.shape), singles)

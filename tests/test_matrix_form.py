"""The matrix form of SPEC §4 (``urdfdyn.matrix_form``) against the Newton–Euler recursion and
against Pinocchio, on example-robot-data robots: the Panda (a coupled mimic finger), the UR5,
Talos (a 32-DoF tree with several root children) and the continuous double pendulum.

Probed through ``urdfdyn.inverse_dynamics`` (the recursion) only:

- M(q) column i = ID(q, 0, e_i) − ID(q, 0, 0) with zero gravity;
- C(q, qd) qd = ID(q, qd, 0) − ID(q, 0, 0) with zero gravity (C itself is the Newton–Euler
  factor, not the Christoffel matrix: a test shows Ṁ − 2C is not skew for it);
- φ(q) = ID(q, 0, 0) with gravity, and the full τ = ID(q, qd, qdd).

Structure: G = (I − Γ)⁻¹ = I + Γ + … + Γ^{n−1}, Γ nilpotent, G's blocks follow the ancestry
(zero between the branches of Talos), G's blocks and V = G ξ θ̇ against Pinocchio's joint
placements and velocities. Against Pinocchio directly: the mass matrix (``crba``), the tool
Jacobian of the Panda's hand (``computeFrameJacobian``, LOCAL) and a tool wrench (``rnea``
with ``fext``, which is the opposite sign).

Errors are measured as max |ours − ref| / max(1, max |ref|) (relative to the scale of the
compared quantity); the tolerance is 1e-10 (the errors achieved are near 1e-15).
"""

from __future__ import annotations

import warnings
from functools import cache

import numpy as np
import pytest
from robotdata import example_robot_data_dir

import urdfdyn
from urdfdyn import matrix_form
from urdfdyn.compare import PinocchioOracle, random_states
from urdfdyn.spatial import adjoint, inverse

TOL = 1e-10
N_STATES = 4
ROBOTS = {
    "panda": "panda_description/urdf/panda.urdf",
    "ur5": "ur_description/urdf/ur5_robot.urdf",
    "talos": "talos_data/robots/talos_reduced.urdf",
    "double_pendulum": "double_pendulum_description/urdf/double_pendulum_continuous.urdf",
}
ZERO_G = (0.0, 0.0, 0.0)


def _path(robot: str):
    d = example_robot_data_dir()
    if d is None:
        pytest.fail("example-robot-data is not installed: pip install '.[test]'")
    return d / ROBOTS[robot]


@cache
def _model(robot: str) -> urdfdyn.Model:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", urdfdyn.UrdfWarning)
        return urdfdyn.load(_path(robot))


@cache
def _oracle(robot: str) -> PinocchioOracle:
    pytest.importorskip("pinocchio")
    return PinocchioOracle(_model(robot), _path(robot), mimic=True)


def _states(robot: str, seed: int = 3):
    q, qd, qdd = random_states(_model(robot), N_STATES, seed)
    return list(zip(q, qd, qdd, strict=True))


def _rel(ours, ref) -> float:
    """max |ours − ref| / max(1, max |ref|)."""
    ours, ref = np.asarray(ours), np.asarray(ref)
    assert ours.shape == ref.shape, (ours.shape, ref.shape)
    return float(np.abs(ours - ref).max() / max(1.0, np.abs(ref).max()))


def _ID(model, q, qd, qdd, gravity=urdfdyn.GRAVITY):
    return urdfdyn.inverse_dynamics(model, q, qd, qdd, gravity=gravity)


def _block(X, i, j):
    return X[6 * i : 6 * i + 6, 6 * j : 6 * j + 6]


def _ancestors(model, i):
    """Joint i and its moving ancestors."""
    out = []
    while i >= 0:
        out.append(i)
        i = int(model.joint_parent[i])
    return out


robots = pytest.mark.parametrize("robot", list(ROBOTS))


# --------------------------------------------------------------------------- the recursion


@robots
def test_mass_matrix_equals_recursion_columns(robot):
    model = _model(robot)
    zero = np.zeros(model.nq)
    for q, _, _ in _states(robot):
        M = matrix_form.operators(model, q).mass_matrix()
        bias = _ID(model, q, zero, zero, ZERO_G)
        columns = [_ID(model, q, zero, e, ZERO_G) - bias for e in np.eye(model.nq)]
        assert M.shape == (model.nq, model.nq)
        assert _rel(M, np.array(columns).T) < TOL
        assert np.allclose(M, M.T, rtol=0, atol=1e-12 * np.abs(M).max())
        assert np.linalg.eigvalsh(M).min() > 0


@robots
def test_coriolis_product_equals_recursion(robot):
    model = _model(robot)
    zero = np.zeros(model.nq)
    for q, qd, _ in _states(robot):
        C = matrix_form.operators(model, q, qd).coriolis_newton_euler()
        ref = _ID(model, q, qd, zero, ZERO_G) - _ID(model, q, zero, zero, ZERO_G)
        assert C.shape == (model.nq, model.nq)
        assert _rel(C @ qd, ref) < TOL


@robots
def test_gravity_equals_recursion(robot):
    model = _model(robot)
    zero = np.zeros(model.nq)
    rng = np.random.default_rng(0)
    for q, _, _ in _states(robot):
        assert _rel(matrix_form.operators(model, q).gravity(), _ID(model, q, zero, zero)) < TOL
        g = rng.normal(size=3) * 9.81  # any direction of gravity in the root frame
        phi = matrix_form.operators(model, q, gravity=g).gravity()
        assert _rel(phi, _ID(model, q, zero, zero, g)) < TOL


@robots
def test_inverse_dynamics_equals_recursion(robot):
    model = _model(robot)
    for q, qd, qdd in _states(robot):
        ours = matrix_form.operators(model, q, qd).inverse_dynamics(qdd)
        assert _rel(ours, _ID(model, q, qd, qdd)) < TOL
        same = matrix_form.inverse_dynamics(model, q, qd, qdd)
        assert np.array_equal(ours, same)


def test_coriolis_is_not_the_christoffel_matrix():
    # Ṁ − 2C is skew for the Christoffel matrix (SPEC §5), so C + Cᵀ = Ṁ; the Newton–Euler
    # factor gives the same C q̇ but not that. Ṁ = dM/dt along q̇ by central differences.
    model = _model("ur5")
    q, qd, _ = _states("ur5")[0]
    h = 1e-6
    M_dot = (
        matrix_form.mass_matrix(model, q + h * qd) - matrix_form.mass_matrix(model, q - h * qd)
    ) / (2 * h)
    C = matrix_form.coriolis_newton_euler(model, q, qd)
    assert np.abs(C + C.T - M_dot).max() > 1e-2 * np.abs(M_dot).max()
    assert np.abs(M_dot).max() > 1e-3


# --------------------------------------------------------------------------- the operators


@robots
def test_operator_shapes(robot):
    model = _model(robot)
    n = model.n_joints
    q, qd, _ = _states(robot)[0]
    op = matrix_form.operators(model, q, qd)
    shapes = {
        "xi": (6 * n, n),
        "M": (6 * n, 6 * n),
        "Gamma": (6 * n, 6 * n),
        "G": (6 * n, 6 * n),
        "P0": (6 * n, 6),
        "ad_xi_thetad": (6 * n, 6 * n),
        "adT_V": (6 * n, 6 * n),
        "V": (6 * n,),
        "Vdot0": (6,),
    }
    for name, shape in shapes.items():
        a = getattr(op, name)
        assert a.shape == shape, name
        assert not a.flags.writeable, name
    assert np.array_equal(op.Vdot0, [0, 0, 9.81, 0, 0, 0])
    assert op.tool_jacobian(model.links[-1].name).shape == (6, model.nq)


@robots
def test_G_is_inverse_of_I_minus_Gamma_and_Gamma_is_nilpotent(robot):
    model = _model(robot)
    n = model.n_joints
    I = np.eye(6 * n)
    depth = max(len(_ancestors(model, i)) for i in range(n))  # longest chain of joints
    for q, qd, _ in _states(robot)[:2]:
        op = matrix_form.operators(model, q, qd)
        assert _rel(op.G, np.linalg.inv(I - op.Gamma)) < TOL
        assert _rel(op.G @ (I - op.Gamma), I) < TOL
        series, power = I.copy(), I.copy()
        for _ in range(n - 1):
            power = power @ op.Gamma
            series += power
        assert _rel(op.G, series) < TOL  # G = I + Γ + … + Γ^{n−1}
        assert np.array_equal(np.triu(op.Gamma), np.zeros_like(op.Gamma))  # strictly lower
        Gamma_depth = np.linalg.matrix_power(op.Gamma, depth)
        assert np.abs(Gamma_depth).max() == 0  # Γ^depth = 0, so Γ^n = 0
        assert np.abs(np.linalg.matrix_power(op.Gamma, depth - 1)).max() > 0.5


@robots
def test_G_blocks_follow_the_ancestry(robot):
    model = _model(robot)
    n = model.n_joints
    q, qd, _ = _states(robot)[0]
    op = matrix_form.operators(model, q, qd)
    for i in range(n):
        ancestors = _ancestors(model, i)
        for j in range(n):
            block = _block(op.G, i, j)
            if j in ancestors:  # an adjoint [[R, p^ R], [0, R]], never zero
                R = block[3:, 3:]
                assert np.abs(R @ R.T - np.eye(3)).max() < 1e-12, (i, j)
                assert np.array_equal(block[:3, :3], R), (i, j)
                assert np.abs(block[3:, :3]).max() == 0, (i, j)
            else:
                assert np.abs(block).max() == 0, (i, j)
    if robot == "talos":  # a tree: whole branches are decoupled
        root_children = [i for i in range(n) if model.joint_parent[i] < 0]
        assert len(root_children) >= 3
        left_leg = model.joint_names.index("leg_left_6_joint")
        right_leg = model.joint_names.index("leg_right_1_joint")
        assert np.abs(_block(op.G, left_leg, right_leg)).max() == 0
        assert np.abs(_block(op.G, right_leg, left_leg)).max() == 0
        P0_rows = [np.abs(op.P0[6 * i : 6 * i + 6]).max() > 0 for i in range(n)]
        assert P0_rows == [model.joint_parent[i] < 0 for i in range(n)]


@robots
def test_G_P0_and_V_against_pinocchio_placements(robot):
    # Block (i, j) of G is Ad_{g⁻¹_{j,i}}, g_{j,i} = g_{0,j}⁻¹ g_{0,i}, with Pinocchio's joint
    # placements oMi (its joint frames are the URDF child link frames, as C_i); the body
    # twists V = G ξ θ̇ are its LOCAL joint velocities.
    pin = pytest.importorskip("pinocchio")
    model, oracle = _model(robot), _oracle(robot)
    pm, pd = oracle.pin_model, oracle.pin_data
    ids = [pm.getJointId(j.name) for j in model.joints]
    for q, qd, _ in _states(robot)[:2]:
        pin.forwardKinematics(pm, pd, oracle.q(q), oracle.v(qd))
        g0 = [pd.oMi[k].homogeneous for k in ids]
        op = matrix_form.operators(model, q, qd)
        for i in range(model.n_joints):
            for j in _ancestors(model, i):
                expected = adjoint(inverse(inverse(g0[j]) @ g0[i]))
                assert _rel(_block(op.G, i, j), expected) < TOL
            P0_i = op.P0[6 * i : 6 * i + 6]
            if model.joint_parent[i] < 0:
                assert _rel(P0_i, adjoint(inverse(g0[i]))) < TOL
            assert _rel(op.V[6 * i : 6 * i + 6], pd.v[ids[i]].vector) < TOL


# --------------------------------------------------------------------------- Pinocchio


@robots
def test_mass_matrix_against_pinocchio_crba(robot):
    pin = pytest.importorskip("pinocchio")
    model, oracle = _model(robot), _oracle(robot)
    for q, _, _ in _states(robot):
        M_pin = np.array(pin.crba(oracle.pin_model, oracle.pin_data, oracle.q(q)))
        # The Python binding of crba returns the full symmetric matrix (C++ fills the upper
        # triangle only): check, rather than symmetrize blindly.
        assert np.array_equal(M_pin, M_pin.T)
        assert _rel(matrix_form.mass_matrix(model, q), oracle.matrix(M_pin)) < TOL


def _panda_hand():
    pin = pytest.importorskip("pinocchio")
    model, oracle = _model("panda"), _oracle("panda")
    frame_id = oracle.pin_model.getFrameId("panda_hand")
    assert frame_id < oracle.pin_model.nframes
    return pin, model, oracle, frame_id


def test_tool_jacobian_against_pinocchio_frame_jacobian():
    pin, model, oracle, frame_id = _panda_hand()
    pm, pd = oracle.pin_model, oracle.pin_data
    for q, qd, _ in _states("panda"):
        Q, v = oracle.q(q), oracle.v(qd)
        pin.computeJointJacobians(pm, pd, Q)
        pin.framesForwardKinematics(pm, pd, Q)
        J_pin = pin.computeFrameJacobian(pm, pd, Q, frame_id, pin.LOCAL)
        op = matrix_form.operators(model, q, qd)
        J = op.tool_jacobian("panda_hand")
        assert _rel(J, J_pin[:, oracle.idx_v] @ oracle.S) < TOL
        # J_t θ̇ is the body twist of the tool frame: Pinocchio's LOCAL frame velocity, and
        # P_t V of the stacked body twists.
        pin.forwardKinematics(pm, pd, Q, v)
        twist = pin.getFrameVelocity(pm, pd, frame_id, pin.LOCAL).vector
        assert _rel(J @ qd, twist) < TOL
        assert _rel(op.tool_projection("panda_hand") @ op.V, twist) < TOL


@robots
def test_tool_jacobian_is_the_body_velocity_of_every_link(robot):
    # Finite differences of the frame pose: (g⁻¹ ġ)∨ along q̇, independent of Pinocchio.
    pin = pytest.importorskip("pinocchio")
    model, oracle = _model(robot), _oracle(robot)
    pm, pd = oracle.pin_model, oracle.pin_data
    q, qd, _ = _states(robot)[0]
    h = 1e-6

    def pose(q, name):
        pin.framesForwardKinematics(pm, pd, oracle.q(q))
        return pd.oMf[pm.getFrameId(name, pin.BODY)].homogeneous

    op = matrix_form.operators(model, q, qd)
    for link in model.links[:: max(1, len(model.links) // 8)]:
        g = pose(q, link.name)
        g_dot = (pose(q + h * qd, link.name) - pose(q - h * qd, link.name)) / (2 * h)
        body = np.linalg.solve(g, g_dot)  # g⁻¹ ġ = V̂ (body twist)
        twist = np.concatenate([body[:3, 3], [body[2, 1], body[0, 2], body[1, 0]]])
        J = op.tool_jacobian(link.name)
        if link.body < 0:
            assert np.array_equal(J, np.zeros((6, model.nq)))
        assert np.abs(J @ qd - twist).max() < 1e-7 * max(1.0, np.abs(twist).max()), link.name


def test_tool_wrench_against_pinocchio_fext():
    # F_t is the wrench the tool exerts on its environment (SPEC §3); Pinocchio's fext is the
    # wrench applied on the body, in its joint frame: fext = −Adᵀ_{g⁻¹_{b,t}} F_t.
    pin, model, oracle, _ = _panda_hand()
    pm, pd = oracle.pin_model, oracle.pin_data
    link = model.link("panda_hand")
    body_joint = pm.getJointId(model.joints[link.body].name)
    rng = np.random.default_rng(5)
    for q, qd, qdd in _states("panda"):
        F_t = rng.normal(size=6) * 20
        fext = [pin.Force.Zero() for _ in range(pm.njoints)]
        fext[body_joint] = pin.Force(-adjoint(inverse(link.pose)).T @ F_t)
        tau_pin = pin.rnea(pm, pd, oracle.q(q), oracle.v(qd), oracle.v(qdd), fext)
        op = matrix_form.operators(model, q, qd)
        tau = op.inverse_dynamics(qdd, {"panda_hand": F_t})
        assert _rel(tau, oracle.vector(tau_pin)) < TOL
        J = op.tool_jacobian("panda_hand")
        assert _rel(tau - op.inverse_dynamics(qdd), J.T @ F_t) < TOL
        # a wrench on a link of the fixed base does no work on the joints
        base = op.inverse_dynamics(qdd, {"panda_link0": F_t})
        assert np.array_equal(base, op.inverse_dynamics(qdd))


# --------------------------------------------------------------------------- misc


def test_one_state_only_and_bad_input():
    model = _model("double_pendulum")
    with pytest.raises(ValueError, match="one state"):
        matrix_form.operators(model, np.zeros((3, model.nq)))
    with pytest.raises(urdfdyn.TrajectoryError, match="q: expected shape"):
        matrix_form.operators(model, np.zeros(model.nq + 1))
    op = matrix_form.operators(model, np.zeros(model.nq))
    with pytest.raises(ValueError, match="tool wrench"):
        op.inverse_dynamics(np.zeros(model.nq), {"link2": [1.0, 2.0]})
    with pytest.raises(KeyError, match="no link 'nope'"):
        op.tool_jacobian("nope")
    assert np.array_equal(op.V, np.zeros(6 * model.n_joints))  # qd omitted: at rest

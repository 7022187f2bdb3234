"""Constrained dynamics (SPEC §6) against Pinocchio and the notes' closed forms.

Pinocchio is the oracle in two independent ways:

- ``pinocchio.forwardDynamics(model, data, q, v, tau, J, gamma)`` with J and gamma built
  from Pinocchio's own frame Jacobians and accelerations (forward kinematics at zero
  acceleration) — checks our A, drift, q̈ and λ (λ_pin = −λ with the same rows);
- ``pinocchio.constraintDynamics`` with ``RigidConstraintModel`` (Pinocchio builds its own
  constraint rows and drift) — checks q̈ and λ up to the change of rows.

Relative errors: ‖ours − pin‖∞ / ‖pin‖∞ per state, ≤ 1e-9.
"""

from __future__ import annotations

import numpy as np
import pytest

import urdfdyn
from urdfdyn.compare import PinocchioOracle, random_states
from urdfdyn.constraints import (
    Holonomic,
    LoopClosure,
    Pfaffian,
    PointContact,
    SingularConstraintError,
    Weld,
    constrained_forward_dynamics,
    projections,
    simulate_constrained,
    stack,
)
from urdfdyn.dynamics import nonlinear_effects
from urdfdyn.kinematics import frame_pose
from urdfdyn.lagrangian import mass_matrix

pin = pytest.importorskip("pinocchio")

TOL = 1e-9
N_STATES = 10
POINT = np.array([0.05, -0.02, 0.1])  # an offset point in the contact frame

ROBOTS = {
    "panda": ("panda_description/urdf/panda.urdf", ["panda_hand"]),
    "ur5": ("ur_description/urdf/ur5_robot.urdf", ["tool0"]),
    "talos": ("talos_data/robots/talos_reduced.urdf", ["left_sole_link", "right_sole_link"]),
}


def rel(ours, ref) -> float:
    ours, ref = np.asarray(ours), np.asarray(ref)
    return float(np.max(np.abs(ours - ref)) / max(np.max(np.abs(ref)), 1e-300))


@pytest.fixture(scope="module", params=sorted(ROBOTS))
def robot(request, erd_dir):
    path = erd_dir / ROBOTS[request.param][0]
    model = urdfdyn.load(path, mimic=False)
    oracle = PinocchioOracle(model, path, mimic=False)
    return request.param, model, oracle, ROBOTS[request.param][1]


def _pin_kinematics(oracle, q, qd):
    pm, pd = oracle.pin_model, oracle.pin_data
    Q, V = oracle.q(q), oracle.v(qd)
    pin.forwardKinematics(pm, pd, Q, V, np.zeros(pm.nv))  # zero acceleration: drift terms
    pin.updateFramePlacements(pm, pd)
    pin.computeJointJacobians(pm, pd, Q)
    return Q, V


def _pin_rows(oracle, frame, kind):
    """Pinocchio's J (k, nv) and gamma (k,) for our rows: 3-D world-axes point velocity
    (LOCAL_WORLD_ALIGNED, classical acceleration) or 6-D LOCAL twist (spatial acceleration)."""
    pm, pd = oracle.pin_model, oracle.pin_data
    fid = pm.getFrameId(frame)
    if kind == "point":
        J = pin.getFrameJacobian(pm, pd, fid, pin.LOCAL_WORLD_ALIGNED)[:3]
        gamma = pin.getFrameClassicalAcceleration(pm, pd, fid, pin.LOCAL_WORLD_ALIGNED).linear
    else:
        J = pin.getFrameJacobian(pm, pd, fid, pin.LOCAL)
        gamma = pin.getFrameAcceleration(pm, pd, fid, pin.LOCAL).vector
    return J, gamma


def _add_probe_frame(oracle, frame, point):
    """A Pinocchio frame at ``point`` of ``frame`` (same axes), for offset point contacts."""
    pm = oracle.pin_model
    name = f"{frame}_probe"
    if not pm.existFrame(name):
        f = pm.frames[pm.getFrameId(frame)]
        placement = f.placement * pin.SE3(np.eye(3), point)
        pm.addFrame(
            pin.Frame(name, f.parentJoint, pm.getFrameId(frame), placement, pin.FrameType.OP_FRAME)
        )
        oracle.pin_data = pm.createData()
    return name


@pytest.mark.parametrize("kind", ["point", "point_offset", "weld"])
def test_frame_constraints_vs_pinocchio_forward_dynamics(robot, kind):
    name, model, oracle, frames = robot
    point = POINT if kind == "point_offset" else np.zeros(3)
    if kind == "weld":
        constraint = stack([Weld(model, f) for f in frames])
    else:
        constraint = stack([PointContact(model, f, point) for f in frames])
    pin_frames = [
        _add_probe_frame(oracle, f, point) if kind == "point_offset" else f for f in frames
    ]
    q, qd, tau = random_states(model, N_STATES, seed=5)
    qdd, lam = constrained_forward_dynamics(model, q, qd, tau, constraint)  # batched
    A, drift = constraint.A_and_drift(q, qd)
    errs = {"A": 0.0, "drift": 0.0, "qdd": 0.0, "lam": 0.0}
    for i in range(N_STATES):
        Q, V = _pin_kinematics(oracle, q[i], qd[i])
        rows = [_pin_rows(oracle, f, "weld" if kind == "weld" else "point") for f in pin_frames]
        J = np.concatenate([r[0] for r in rows])
        gamma = np.concatenate([r[1] for r in rows])
        a = pin.forwardDynamics(oracle.pin_model, oracle.pin_data, Q, V, oracle.v(tau[i]), J, gamma)
        errs["A"] = max(errs["A"], rel(A[i], J[:, oracle.idx_v]))
        errs["drift"] = max(errs["drift"], rel(drift[i], gamma))
        errs["qdd"] = max(errs["qdd"], rel(qdd[i], oracle.vector(a)))
        # Pinocchio: M a + b = τ + Jᵀ λ_pin, so λ_pin = −λ
        errs["lam"] = max(errs["lam"], rel(lam[i], -oracle.pin_data.lambda_c))
    assert max(errs.values()) <= TOL, f"{name} {kind}: {errs}"


def _constraint_dynamics(oracle, q, qd, tau, specs):
    """Pinocchio's constraintDynamics; specs: (ContactType, frame_a, frame_b or None)."""
    pm, pd = oracle.pin_model, oracle.pin_data
    Q, V = oracle.q(q), oracle.v(qd)
    pin.framesForwardKinematics(pm, pd, Q)
    models, datas = pin.StdVec_RigidConstraintModel(), pin.StdVec_RigidConstraintData()
    for ctype, fa, fb in specs:
        Fa = pm.frames[pm.getFrameId(fa)]
        if fb is None:  # frame a attached to the world where it is now
            j2, p2 = 0, pd.oMf[pm.getFrameId(fa)]
        else:
            Fb = pm.frames[pm.getFrameId(fb)]
            j2, p2 = Fb.parentJoint, Fb.placement
        cm = pin.RigidConstraintModel(
            ctype, pm, Fa.parentJoint, Fa.placement, j2, p2, pin.ReferenceFrame.LOCAL
        )
        models.append(cm)
        datas.append(cm.createData())
    pin.initConstraintDynamics(pm, pd, models, datas)
    prox = pin.ProximalSettings(1e-14, 0.0, 1)  # exact solve (no proximal regularization)
    a = pin.constraintDynamics(pm, pd, Q, V, oracle.v(tau), models, datas, prox)
    return oracle.vector(a), pd.lambda_c.copy()


def test_weld_and_contact_vs_pinocchio_constraint_dynamics(robot):
    """Pinocchio's own rows: CONTACT_6D LOCAL to the world is our Weld, λ_pin = −λ;
    CONTACT_3D LOCAL is our PointContact in the frame's axes, λ_pin = −Rᵀλ."""
    name, model, oracle, frames = robot
    q, qd, tau = random_states(model, N_STATES, seed=6)
    for ctype, make in [
        (pin.ContactType.CONTACT_6D, Weld),
        (pin.ContactType.CONTACT_3D, PointContact),
    ]:
        qdd, lam = constrained_forward_dynamics(
            model, q, qd, tau, stack([make(model, f) for f in frames])
        )
        e_qdd = e_lam = 0.0
        for i in range(N_STATES):
            a, lam_pin = _constraint_dynamics(
                oracle, q[i], qd[i], tau[i], [(ctype, f, None) for f in frames]
            )
            if make is PointContact:
                R = [frame_pose(model, q[i], f)[:3, :3] for f in frames]
                mine = np.concatenate(
                    [-R[k].T @ lam[i, 3 * k : 3 * k + 3] for k in range(len(frames))]
                )
            else:
                mine = -lam[i]
            e_qdd, e_lam = max(e_qdd, rel(qdd[i], a)), max(e_lam, rel(mine, lam_pin))
        assert max(e_qdd, e_lam) <= TOL, f"{name} {make.__name__}: qdd {e_qdd}, lam {e_lam}"


@pytest.mark.parametrize("dims", [3, 6])
def test_loop_closure_vs_pinocchio_constraint_dynamics(erd_dir, dims):
    """Talos with its two soles tied together (a closed chain through the pelvis): our
    LoopClosure against CONTACT_3D/6D between two joints. Pinocchio's rows are J_a − J_b in
    a's LOCAL axes: 3-D, λ_pin = R_aᵀ λ (ours in world axes); 6-D, λ_pin = λ."""
    path = erd_dir / ROBOTS["talos"][0]
    model = urdfdyn.load(path, mimic=False)
    oracle = PinocchioOracle(model, path, mimic=False)
    fa, fb = ROBOTS["talos"][1]
    q, qd, tau = random_states(model, N_STATES, seed=7)
    qdd, lam = constrained_forward_dynamics(model, q, qd, tau, LoopClosure(model, fa, fb, dims))
    ctype = pin.ContactType.CONTACT_3D if dims == 3 else pin.ContactType.CONTACT_6D
    e_qdd = e_lam = 0.0
    for i in range(N_STATES):
        a, lam_pin = _constraint_dynamics(oracle, q[i], qd[i], tau[i], [(ctype, fa, fb)])
        mine = frame_pose(model, q[i], fa)[:3, :3].T @ lam[i] if dims == 3 else lam[i]
        e_qdd, e_lam = max(e_qdd, rel(qdd[i], a)), max(e_lam, rel(mine, lam_pin))
    assert max(e_qdd, e_lam) <= TOL, f"qdd {e_qdd}, lam {e_lam}"


# --- Identities ---------------------------------------------------------------------------


@pytest.fixture(scope="module")
def panda(erd_dir):
    return urdfdyn.load(erd_dir / ROBOTS["panda"][0], mimic=False)


def _constraints(model):
    return {
        "point": PointContact(model, "panda_hand", POINT),
        "weld": Weld(model, "panda_link7"),
        "loop3": LoopClosure(model, "panda_link2", "panda_hand", 3, point_b=POINT),
        "loop6": LoopClosure(model, "panda_link1", "panda_leftfinger", 6),
        "stack": stack(
            [PointContact(model, "panda_link4", POINT), PointContact(model, "panda_hand")]
        ),
    }


@pytest.mark.parametrize("kind", ["point", "weld", "loop3", "loop6", "stack"])
def test_identities(panda, kind):
    constraint = _constraints(panda)[kind]
    q, qd, tau = random_states(panda, N_STATES, seed=8)
    qdd, lam = constrained_forward_dynamics(panda, q, qd, tau, constraint)
    A, drift = constraint.A_and_drift(q, qd)
    M = mass_matrix(panda, q)
    b = nonlinear_effects(panda, q, qd)
    At = np.swapaxes(A, -1, -2)
    scale = np.max(np.abs(A), axis=(-1, -2), keepdims=True)
    # A q̈ + Ȧ q̇ = 0
    res = (A @ qdd[..., None])[..., 0] + drift
    assert np.max(np.abs(res) / (scale[..., 0] * np.max(np.abs(qdd), -1, keepdims=True))) < 1e-12
    # M q̈ + C q̇ + N + Aᵀ λ = τ
    res = (M @ qdd[..., None])[..., 0] + b + (At @ lam[..., None])[..., 0] - tau
    assert np.max(np.abs(res)) < 1e-9 * np.max(np.abs(tau) + np.abs(b))
    P_omega, P_T = projections(panda, q, constraint)
    assert np.max(np.abs(P_omega @ M - M @ P_T)) < 1e-12 * np.max(np.abs(M))  # P_ω M = M P_T
    assert np.max(np.abs(P_omega @ At)) < 1e-12 * np.max(np.abs(At))  # P_ω Aᵀ = 0
    assert np.max(np.abs(A @ P_T)) < 1e-12 * np.max(np.abs(A))  # A P_T = 0
    # P_T = P_ωᵀ holds exactly (not only M-weighted): (M⁻¹AᵀG⁻¹A)ᵀ = AᵀG⁻¹AM⁻¹
    assert np.max(np.abs(P_T - np.swapaxes(P_omega, -1, -2))) < 1e-10
    assert np.allclose(P_T @ P_T, P_T, atol=1e-9) and np.allclose(
        P_omega @ P_omega, P_omega, atol=1e-9
    )
    k = A.shape[-2]
    assert np.allclose(np.trace(P_T, axis1=-2, axis2=-1), panda.nq - k)  # rank n − k
    # Dynamics in T*Q: P_ω (M q̈ + C q̇ + N) = P_ω τ
    lhs = (P_omega @ ((M @ qdd[..., None])[..., 0] + b - tau)[..., None])[..., 0]
    assert np.max(np.abs(lhs)) < 1e-9 * np.max(np.abs(tau) + np.abs(b))
    # Admissible velocities are untouched: P_T q̇ = q̇ iff A q̇ = 0
    qd_adm = (P_T @ qd[..., None])[..., 0]
    assert np.allclose(P_T @ qd_adm[..., None], qd_adm[..., None], atol=1e-10)


@pytest.mark.parametrize("kind", ["point", "weld", "loop3", "loop6", "stack"])
def test_drift_against_finite_differences(panda, kind):
    """Along q(t) = q0 + q̇0 t + ½ q̈0 t² + q⃛0 t³/6: d/dt (A(q(t)) q̇(t)) = A q̈ + Ȧ q̇, so the
    drift is d/dt(A q̇) − A q̈ (central differences, h = 1e-5)."""
    constraint = _constraints(panda)[kind]
    rng = np.random.default_rng(9)
    q0, qd0, qdd0, jerk = (rng.normal(size=panda.nq) for _ in range(4))

    def state(t):
        q = q0 + qd0 * t + qdd0 * t**2 / 2 + jerk * t**3 / 6
        return q, qd0 + qdd0 * t + jerk * t**2 / 2, qdd0 + jerk * t

    def Aqd(t):
        q, qd, _ = state(t)
        return constraint.A(q) @ qd

    h = 1e-5
    for t in (0.0, 0.3, 0.7):
        q, qd, qdd = state(t)
        fd = (Aqd(t + h) - Aqd(t - h)) / (2 * h) - constraint.A(q) @ qdd
        drift = constraint.drift(q, qd)
        assert np.max(np.abs(drift - fd)) < 1e-7 * max(1.0, np.max(np.abs(drift)))


def test_position_errors_differentiate_to_A(panda):
    """error(q) is the holonomic h(q) (or first-order pose error) whose jacobian is A."""
    rng = np.random.default_rng(10)
    q, qd = rng.normal(size=panda.nq), rng.normal(size=panda.nq)
    g_hand = frame_pose(panda, q, "panda_hand")
    for c in [
        PointContact(panda, "panda_hand", POINT, anchor=[0.3, 0.1, 0.5]),
        LoopClosure(panda, "panda_link2", "panda_hand", 3, point_b=POINT),
        Weld(panda, "panda_hand", target=g_hand),
    ]:
        h = 1e-6
        fd = (c.error(q + h * qd) - c.error(q - h * qd)) / (2 * h)
        assert np.allclose(fd, c.A(q) @ qd, atol=1e-7)


def test_batched_equals_per_sample(panda):
    c = _constraints(panda)["stack"]
    q, qd, tau = random_states(panda, 6, seed=11)
    qdd, lam = constrained_forward_dynamics(
        panda, q.reshape(2, 3, -1), qd.reshape(2, 3, -1), tau.reshape(2, 3, -1), c
    )
    assert qdd.shape == (2, 3, panda.nq) and lam.shape == (2, 3, 6)
    # One state takes the low-latency paths (urdfdyn.fast_small), a batch the chunked ones:
    # the same equations, so equal to rounding relative to each quantity's scale, which the
    # solves amplify by up to the condition number of M (as in test_fast_crba).
    cond = float(np.max(np.linalg.cond(urdfdyn.mass_matrix(panda, q))))
    bound = max(1e-10, 1e-15 * cond)
    for i in range(6):
        qdd_i, lam_i = constrained_forward_dynamics(panda, q[i], qd[i], tau[i], c)
        for name, batched, single in (("qdd", qdd, qdd_i), ("lambda", lam, lam_i)):
            err = np.abs(batched.reshape(6, -1)[i] - single).max() / np.abs(single).max()
            assert err < bound, f"{name}, sample {i}: batched vs one state, rel. error {err:.1e}"


def test_redundant_constraints_raise_or_damp(panda):
    c = stack([PointContact(panda, "panda_hand"), PointContact(panda, "panda_hand")])
    q, qd, tau = random_states(panda, 3, seed=12)
    with pytest.raises(SingularConstraintError, match="singular") as info:
        constrained_forward_dynamics(panda, q, qd, tau, c)
    assert "\n" not in str(info.value) and "damping" in str(info.value)
    assert isinstance(info.value, urdfdyn.UrdfdynError)
    with pytest.raises(SingularConstraintError):
        projections(panda, q, c)
    # Damped: the duplicated rows share the force; q̈ approaches the single-contact one.
    qdd, lam = constrained_forward_dynamics(panda, q, qd, tau, c, damping=1e-10)
    qdd1, lam1 = constrained_forward_dynamics(panda, q, qd, tau, PointContact(panda, "panda_hand"))
    assert np.allclose(qdd, qdd1, rtol=1e-6, atol=1e-6 * np.max(np.abs(qdd1)))
    assert np.allclose(
        lam[..., :3] + lam[..., 3:], lam1, rtol=1e-6, atol=1e-6 * np.max(np.abs(lam1))
    )


def test_pfaffian_and_holonomic_match_frame_constraint(panda):
    """The same point contact given as a user Pfaffian (A only, drift by differences) and as
    a holonomic h(q) = x(q) (A and drift both by differences)."""
    pc = PointContact(panda, "panda_hand", POINT)
    q, qd, tau = random_states(panda, 4, seed=13)
    qdd, lam = constrained_forward_dynamics(panda, q, qd, tau, pc)
    for c, tol in [
        (Pfaffian(pc.A), 1e-7),
        (Pfaffian(pc.A, pc.drift), 1e-12),
        (Holonomic(pc.position), 1e-5),
        (Holonomic(pc.position, pc.A), 1e-7),
    ]:
        qdd_c, lam_c = constrained_forward_dynamics(panda, q, qd, tau, c)
        assert rel(qdd_c, qdd) < tol and rel(lam_c, lam) < tol


# --- The notes' planar pendulum in Cartesian coordinates -----------------------------------

PENDULUM = """<robot name="cartesian_pendulum">
  <link name="world"/>
  <link name="slider_x"/>
  <link name="bob"><inertial><mass value="{m}"/>
    <inertia ixx="0" iyy="0" izz="0" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <joint name="x" type="prismatic"><parent link="world"/><child link="slider_x"/>
    <axis xyz="1 0 0"/><limit lower="-10" upper="10" effort="0" velocity="0"/></joint>
  <joint name="y" type="prismatic"><parent link="slider_x"/><child link="bob"/>
    <axis xyz="0 1 0"/><limit lower="-10" upper="10" effort="0" velocity="0"/></joint>
</robot>"""


def pendulum(m: float = 1.5, l: float = 0.8, sign: float = 1.0) -> tuple:
    model = urdfdyn.load_string(PENDULUM.format(m=m))
    # h = ½ (x² + y² − l²) (times ``sign``): A = sign (x, y), Ȧ q̇ = sign (ẋ² + ẏ²)
    c = Holonomic(
        lambda q: sign * 0.5 * (np.sum(q**2, axis=-1, keepdims=True) - l**2),
        jacobian=lambda q: sign * q[..., None, :],
        drift=lambda q, qd: sign * np.sum(qd**2, axis=-1, keepdims=True),
    )
    return model, c


def _pendulum_states(l: float, n: int = 20):
    rng = np.random.default_rng(14)
    phi = rng.uniform(-np.pi, np.pi, n)
    rate = rng.normal(size=n)
    q = l * np.stack([np.sin(phi), -np.cos(phi)], axis=-1)
    qd = l * rate[:, None] * np.stack([np.cos(phi), np.sin(phi)], axis=-1)  # tangent
    return q, qd


def test_pendulum_multiplier_closed_form():
    """With SPEC §6's sign (M q̈ + N + Aᵀλ = 0), h = ½(x² + y² − l²) and gravity along −y,
    λ = (m/l²)(ẋ² + ẏ² − g y): the rod tension over l (m g/l + m v²/l² at the bottom)."""
    m, l, g = 1.5, 0.8, 9.81
    model, c = pendulum(m, l)
    q, qd = _pendulum_states(l)
    _, lam = constrained_forward_dynamics(model, q, qd, np.zeros_like(q), c, gravity=(0, -g, 0))
    v2 = np.sum(qd**2, -1)
    assert np.allclose(lam[:, 0], m / l**2 * (v2 - g * q[:, 1]), rtol=1e-12)
    # the physical tension T = λ l: m g cos φ + m v²/l, positive at the bottom
    bottom_q, bottom_qd = np.array([0.0, -l]), np.array([1.2, 0.0])
    _, lam_b = constrained_forward_dynamics(
        model, bottom_q, bottom_qd, [0, 0], c, gravity=(0, -g, 0)
    )
    assert np.isclose(lam_b[0] * l, m * g + m * 1.2**2 / l)
    # finite-difference A and drift: same λ to ~1e-6
    c_fd = Holonomic(lambda q: 0.5 * (np.sum(q**2, axis=-1, keepdims=True) - l**2))
    _, lam_fd = constrained_forward_dynamics(
        model, q, qd, np.zeros_like(q), c_fd, gravity=(0, -g, 0)
    )
    assert rel(lam_fd, lam) < 1e-6


def test_pendulum_notes_formula():
    """The notes' λ = −(m/l²)(g y + ẋ² + ẏ²) is reproduced with y pointing *down* (gravity
    along +y) and the multiplier of the opposite sign convention, i.e. h = −½(x² + y² − l²)
    here (equivalently Pinocchio's sign). With y up it would disagree in the v² term."""
    m, l, g = 1.5, 0.8, 9.81
    model, c = pendulum(m, l, sign=-1.0)
    q, qd = _pendulum_states(l)
    _, lam = constrained_forward_dynamics(model, q, qd, np.zeros_like(q), c, gravity=(0, g, 0))
    assert np.allclose(lam[:, 0], -m / l**2 * (g * q[:, 1] + np.sum(qd**2, -1)), rtol=1e-12)


def test_pendulum_simulation_drift_bounded():
    """10 s of Baumgarte-stabilized RK4 (dt = 10 ms) keep |x² + y² − l²| bounded and small
    (~1e-7, against ~2e-5 and growing without stabilization); energy is conserved to ~1e-6."""
    m, l, g = 1.0, 1.0, 9.81
    model, c = pendulum(m, l)
    q0 = np.array([l * np.sin(1.0), -l * np.cos(1.0)])
    runs = {}
    for gain in (5.0, 0.0):
        traj = simulate_constrained(
            model,
            q0,
            [0.0, 0.0],
            c,
            duration=10.0,
            dt=1e-2,
            gravity=(0, -g, 0),
            alpha=gain,
            beta=gain,
        )
        runs[gain] = np.abs(np.sum(traj.q**2, -1) - l**2)
        if gain:
            assert traj.t[-1] == pytest.approx(10.0) and traj.q.shape == (1001, 2)
            energy = 0.5 * m * np.sum(traj.qd**2, -1) + m * g * traj.q[:, 1]
            assert np.max(np.abs(energy - energy[0])) < 1e-5
    assert np.max(runs[5.0]) < 1e-6
    # bounded: the last second is no worse than the first ten
    assert np.max(runs[5.0][-100:]) < 2 * np.max(runs[5.0][:1000]) + 1e-12
    assert np.max(runs[0.0]) > 10 * np.max(runs[5.0])

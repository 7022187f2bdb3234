"""The aligned CRBA (urdfdyn.fast_crba) against the root-frame Property 2 and the Cholesky
forward dynamics it replaces (kept as lagrangian._mass_matrix_property2 and
dynamics._forward_dynamics_reference)."""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
import pytest
from measure import relative_error as _relative_error
from notes_robots import ROBOTS_DIR
from reuse import check_alone_then_in_two_threads
from robotdata import example_robot_urdfs

import urdfdyn
from urdfdyn import dynamics, fast_crba, fast_small, lagrangian
from urdfdyn.compare import random_states
from urdfdyn.kinematics import ancestry
from urdfdyn.spatial import adjoint, pose

TOLERANCE = 1e-12
MIMIC_GRIPPER = Path(__file__).parent / "urdfs" / "mimic_gripper.urdf"
NOTES_ROBOTS = ["pendulum", "planar_2dof", "elbow_3dof", "spherical_pendulum"]


def _loadable():
    models = []
    for path in example_robot_urdfs():
        for mimic in (True, False):
            try:
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore", urdfdyn.UrdfWarning)
                    model = urdfdyn.load(path, mimic=mimic)
            except urdfdyn.UrdfError:
                continue  # the refused URDFs are asserted in test_pinocchio_oracle
            if mimic or any(j.mimic is not None for j in model.joints):
                tag = "coupled" if mimic else "independent"
                name = f"{path.parent.parent.name}/{path.name}-{tag}"
                models.append(pytest.param(model, id=name))
    for name in NOTES_ROBOTS:
        models.append(pytest.param(urdfdyn.load(ROBOTS_DIR / f"{name}.urdf"), id=name))
    models.append(pytest.param(urdfdyn.load(MIMIC_GRIPPER), id="mimic_gripper"))
    return models


MODELS = _loadable()


@pytest.mark.parametrize("model", MODELS)
def test_mass_matrix_equals_property2(model, monkeypatch):
    # A chunk size that does not divide N exercises the chunk boundaries.
    monkeypatch.setattr(fast_crba, "CHUNK", 7)
    q, _, _ = random_states(model, 30, seed=11)
    reference = lagrangian._mass_matrix_property2(model, q)
    M = lagrangian.mass_matrix(model, q)
    assert M.shape == (30, model.nq, model.nq), f"{model.name}: mass matrix shape {M.shape}"
    err = _relative_error(M, reference)
    assert err <= TOLERANCE, f"{model.name}: aligned CRBA mass matrix differs by {err:.2e}"
    assert np.array_equal(M, np.swapaxes(M, -1, -2)), f"{model.name}: M not symmetric"
    # Exact zeros between the branches of the tree (in joint space; coordinates merge).
    carries = ancestry(model)
    if not any(j.coordinate < 0 for j in model.joints):
        between = ~(carries | carries.T)
        assert np.all(M[:, between] == 0.0), f"{model.name}: M nonzero between branches"


@pytest.mark.parametrize("model", MODELS)
def test_forward_dynamics_equals_cholesky_reference(model, monkeypatch):
    monkeypatch.setattr(fast_crba, "CHUNK", 7)
    q, qd, tau = random_states(model, 30, seed=12)
    try:
        reference = dynamics._forward_dynamics_reference(model, q, qd, tau)
    except urdfdyn.SingularMassMatrixError as e:
        with pytest.raises(urdfdyn.SingularMassMatrixError) as info:
            urdfdyn.forward_dynamics(model, q, qd, tau)
        assert str(info.value) == str(e), "forward dynamics: singular-M message changed"
        return
    qdd = urdfdyn.forward_dynamics(model, q, qd, tau)
    assert qdd.shape == q.shape, f"{model.name}: qdd shape {qdd.shape}"
    # Two backward-stable solves differ by up to ~ cond(M) · eps relative to qdd: 1e-10,
    # or 1e-15 · cond(M) for the few robots with cond(M) > 1e5 (icub: 4e11).
    M = lagrangian._mass_matrix_property2(model, q)
    cond = float(np.max(np.linalg.cond(M))) if model.nq else 1.0
    err = _relative_error(qdd, reference)
    assert err <= max(1e-10, 1e-15 * cond), (
        f"{model.name}: forward dynamics differs by {err:.2e} (cond M {cond:.1e})"
    )


@pytest.mark.parametrize("model", MODELS)
def test_mass_matrix_of_one_state(model):
    """One state takes the root-frame path of urdfdyn.fast_small: equal to Property 2 to
    rounding, symmetric to the bit, exact zeros between branches; other inputs are
    converted or refused as for a batch."""
    q, _, _ = random_states(model, 4, seed=14)
    reference = lagrangian._mass_matrix_property2(model, q)
    carries = ancestry(model)
    between = ~(carries | carries.T)
    for k in range(len(q)):
        M = lagrangian.mass_matrix(model, q[k])
        assert M.shape == (model.nq, model.nq), f"{model.name}: one-state M shape {M.shape}"
        err = _relative_error(M, reference[k])
        assert err <= TOLERANCE, f"{model.name}: one-state mass matrix differs by {err:.2e}"
        assert np.array_equal(M, M.T), f"{model.name}: one-state M not symmetric"
        if not any(j.coordinate < 0 for j in model.joints):
            assert np.all(M[between] == 0.0), f"{model.name}: one-state M nonzero off the tree"
    np.testing.assert_array_equal(
        lagrangian.mass_matrix(model, q[0].tolist()), lagrangian.mass_matrix(model, q[0])
    )
    if model.nq:
        bad = q[0].copy()
        bad[-1] = np.nan
        with pytest.raises(urdfdyn.TrajectoryError, match="q: non-finite"):
            lagrangian.mass_matrix(model, bad)


@pytest.mark.parametrize("model", MODELS)
def test_forward_dynamics_of_one_state(model):
    """One state takes its own path (the bias and M from the low-latency paths of
    urdfdyn.fast_small): equal to the batched path, sample by sample, to rounding."""
    q, qd, tau = random_states(model, 4, seed=13)
    try:
        batched = urdfdyn.forward_dynamics(model, q, qd, tau)
    except urdfdyn.SingularMassMatrixError as e:
        with pytest.raises(urdfdyn.SingularMassMatrixError) as info:
            urdfdyn.forward_dynamics(model, q[0], qd[0], tau[0])
        assert str(info.value) == str(e), "forward dynamics of one state: message differs"
        return
    M = lagrangian._mass_matrix_property2(model, q)
    cond = float(np.max(np.linalg.cond(M))) if model.nq else 1.0
    for k in range(len(q)):
        one = urdfdyn.forward_dynamics(model, q[k], qd[k], tau[k])
        assert one.shape == (model.nq,), f"{model.name}: one-state qdd shape {one.shape}"
        err = _relative_error(one, batched[k])
        assert err <= max(1e-10, 1e-15 * cond), (
            f"{model.name}: one-state forward dynamics differs by {err:.2e} at sample {k}"
        )


@pytest.mark.parametrize("model", MODELS)
def test_one_state_bias_and_mass_matrix_share_the_poses(model):
    """Forward dynamics of one state takes τ(q, q̇, 0) and M on one set of poses: each equal,
    to the bit, to inverse dynamics at q̈ = 0 and to the mass matrix of that state."""
    Vd0 = dynamics.base_acceleration(dynamics.GRAVITY)
    q, qd, _ = random_states(model, 3, seed=14)
    for k in range(len(q)):
        bias, M = fast_small.bias_and_mass_matrix_one(model, q[k], qd[k], Vd0)
        zero = np.zeros(model.nq)
        assert np.array_equal(bias, urdfdyn.inverse_dynamics(model, q[k], qd[k], zero)), (
            f"{model.name}: the bias of one state differs from inverse dynamics at qdd = 0"
        )
        assert np.array_equal(M, urdfdyn.mass_matrix(model, q[k])), (
            f"{model.name}: M of one state differs from mass_matrix"
        )


def test_mimic_leaves_are_merged_into_their_coordinates_column(erd_dir):
    # The Panda's second finger and the gripper's two mimic fingers (multipliers -0.5 and 2,
    # an offset, a revolute one) are merged before carrying; the mass matrix, forward
    # dynamics and the Cholesky rows agree with Property 2 (every robot: tests above).
    # The slides (and turns by ±θ) are folded into their coordinate's leaf constants.
    for model, merged, folded in [
        (_model(erd_dir, "panda_description/urdf/panda.urdf"), {7: [8]}, [8]),
        (urdfdyn.load(MIMIC_GRIPPER), {3: [4, 5]}, [4]),
    ]:
        K = fast_crba.crba_model(model)
        got = {a: [j for j, _ in joints] for a, joints in enumerate(K.merged) if joints}
        assert got == merged, f"{model.name}: merged mimic leaves {got}"
        got_folded = list(np.flatnonzero(K.folded))
        assert got_folded == folded, f"{model.name}: folded mimic leaves {got_folded}"
        assert K.mimic == (), f"{model.name}: mimic joints left to merge at the end"
        _check_against_references(model, *random_states(model, 50, seed=21), "merged")
    # A mimic joint that is not a leaf beside a leaf keeps the merge at the end.
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", urdfdyn.UrdfWarning)
        arm = urdfdyn.load(Path(__file__).parent / "urdfs" / "mimic_arm.urdf")
    K = fast_crba.crba_model(arm)
    assert K.mimic and not any(K.merged), "mimic_arm: a non-leaf mimic joint was merged"


def _check_against_references(model, q, qd, tau, what):
    """M against Property 2 (TOLERANCE) and forward dynamics against the Cholesky reference
    (1e-10), for the batch q, qd, tau; ``what`` names the case in the messages."""
    err = _relative_error(
        lagrangian.mass_matrix(model, q), lagrangian._mass_matrix_property2(model, q)
    )
    assert err <= TOLERANCE, f"{model.name}: mass matrix ({what}) differs by {err:.2e}"
    err = _relative_error(
        urdfdyn.forward_dynamics(model, q, qd, tau),
        dynamics._forward_dynamics_reference(model, q, qd, tau),
    )
    assert err <= 1e-10, f"{model.name}: forward dynamics ({what}) differs by {err:.2e}"


def _model(erd_dir, relative, mimic=True):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", urdfdyn.UrdfWarning)
        return urdfdyn.load(erd_dir / relative, mimic=mimic)


@pytest.mark.parametrize("n_states", [1, 1023, 1024, 1025, 2049])
def test_chunk_boundaries_at_default_chunk(erd_dir, n_states):
    model = _model(erd_dir, "panda_description/urdf/panda.urdf")
    q, qd, tau = random_states(model, n_states, seed=n_states)
    M = lagrangian.mass_matrix(model, q)
    err = _relative_error(M, lagrangian._mass_matrix_property2(model, q))
    assert err <= TOLERANCE, f"mass matrix at N = {n_states} differs by {err:.2e}"
    qdd = urdfdyn.forward_dynamics(model, q, qd, tau)
    err = _relative_error(qdd, dynamics._forward_dynamics_reference(model, q, qd, tau))
    assert err <= 1e-10, f"forward dynamics at N = {n_states} differs by {err:.2e}"


def test_batch_shapes(erd_dir):
    model = _model(erd_dir, "talos_data/robots/talos_reduced.urdf")
    q, qd, tau = random_states(model, 24, seed=3)
    # One state, a flat batch, and a (4, 6) batch give the same numbers.
    M_flat = lagrangian.mass_matrix(model, q)
    M_grid = lagrangian.mass_matrix(model, q.reshape(4, 6, model.nq))
    assert M_grid.shape == (4, 6, model.nq, model.nq), f"mass matrix shape {M_grid.shape}"
    np.testing.assert_array_equal(M_grid.reshape(M_flat.shape), M_flat, "mass matrix (4, 6)")
    M_one = lagrangian.mass_matrix(model, q[5])
    assert M_one.shape == (model.nq, model.nq), f"mass matrix shape {M_one.shape}"
    np.testing.assert_allclose(M_one, M_flat[5], rtol=0, atol=1e-13, err_msg="mass matrix, one")
    qdd_flat = urdfdyn.forward_dynamics(model, q, qd, tau)
    qdd_grid = urdfdyn.forward_dynamics(
        model, q.reshape(4, 6, -1), qd.reshape(4, 6, -1), tau.reshape(4, 6, -1)
    )
    assert qdd_grid.shape == (4, 6, model.nq), f"qdd shape {qdd_grid.shape}"
    np.testing.assert_allclose(qdd_grid.reshape(qdd_flat.shape), qdd_flat, rtol=0, atol=1e-12)
    # Broadcasting one q against a batch of velocities.
    qdd_b = urdfdyn.forward_dynamics(model, q[0], qd, tau)
    qdd_r = dynamics._forward_dynamics_reference(model, q[0], qd, tau)
    err = _relative_error(qdd_b, qdd_r)
    assert err <= 1e-10, f"broadcast forward dynamics differs by {err:.2e}"


def test_tree_zeros_between_branches(erd_dir):
    model = _model(erd_dir, "talos_data/robots/talos_reduced.urdf")
    q, _, _ = random_states(model, 5, seed=4)
    M = lagrangian.mass_matrix(model, q)
    carries = ancestry(model)
    related = carries | carries.T
    assert np.all(M[:, ~related] == 0.0), "mass matrix: nonzero entries between branches"
    assert np.all(M[:, related] != 0.0), "mass matrix: zero entry on the tree"


def test_tool_wrenches_in_forward_dynamics(erd_dir):
    model = _model(erd_dir, "panda_description/urdf/panda.urdf", mimic=False)
    q, qd, tau = random_states(model, 9, seed=6)
    wrench = np.random.default_rng(6).normal(size=(9, 6))
    tools = {"panda_hand": wrench}
    qdd = urdfdyn.forward_dynamics(model, q, qd, tau, tool_wrenches=tools)
    reference = dynamics._forward_dynamics_reference(model, q, qd, tau, tool_wrenches=tools)
    err = _relative_error(qdd, reference)
    assert err <= 1e-10, f"forward dynamics with a tool wrench differs by {err:.2e}"
    # The wrench matters: without it the accelerations differ.
    assert _relative_error(urdfdyn.forward_dynamics(model, q, qd, tau), qdd) > 1e-6


def test_singular_mass_matrix_is_refused(erd_dir):
    # romeo's hands move no mass.
    model = _model(erd_dir, "romeo_description/urdf/romeo.urdf")
    q, qd, tau = random_states(model, 3, seed=7)
    with pytest.raises(urdfdyn.SingularMassMatrixError, match="not positive definite") as fast:
        urdfdyn.forward_dynamics(model, q, qd, tau)
    with pytest.raises(urdfdyn.SingularMassMatrixError) as reference:
        dynamics._forward_dynamics_reference(model, q, qd, tau)
    assert str(fast.value) == str(reference.value), "singular-M message differs"
    assert "joints moving no mass: " in str(fast.value)


def test_inertia_parameters_round_trip_and_motions():
    rng = np.random.default_rng(8)
    A = rng.normal(size=(3, 3))
    p = fast_crba.inertia_parameters(
        urdfdyn.spatial.spatial_inertia(2.5, rng.normal(size=3), A @ A.T + np.eye(3))
    )
    M6 = fast_crba.spatial_inertia_of(p)
    np.testing.assert_array_equal(fast_crba.inertia_parameters(M6), p)
    theta = rng.normal(size=5)
    # A turn Rz(θ): the extended rows Y through _TURN_INERTIA equal Adᵀ M Ad.
    for t in theta:
        c, s = np.cos(t), np.sin(t)
        Rz = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
        Ad = adjoint(np.linalg.inv(pose(Rz, np.zeros(3))))
        expected = fast_crba.inertia_parameters(Ad.T @ M6 @ Ad)
        Y = np.concatenate(
            [p, c * p[0:4], s * p[0:4], np.cos(2 * t) * p[4:7], np.sin(2 * t) * p[4:7]]
        )
        np.testing.assert_allclose(fast_crba._TURN_INERTIA @ Y, expected, atol=1e-14)
        # A slide Tz(d) by the elementwise formulas.
        Ad = adjoint(np.linalg.inv(pose(np.eye(3), np.array([0.0, 0.0, t]))))
        expected = fast_crba.inertia_parameters(Ad.T @ M6 @ Ad)
        moved = p.copy()
        fast_crba._translate_inertia(moved, t)
        np.testing.assert_allclose(moved, expected, atol=1e-14)


def test_cholesky_rows_equals_numpy():
    rng = np.random.default_rng(9)
    n, B = 6, 13
    A = rng.normal(size=(B, n, n))
    M = A @ np.swapaxes(A, -1, -2) + n * np.eye(n)
    b = rng.normal(size=(B, n))
    x, definite = fast_crba.cholesky_solve_rows(M.transpose(1, 2, 0).copy(), b.T.copy())
    np.testing.assert_allclose(x.T, np.linalg.solve(M, b[..., None])[..., 0], rtol=1e-12)
    assert definite.all(), "positive definite matrices reported as not"
    # Not positive definite at one sample.
    negative = M.copy()
    negative[4] = -negative[4]
    _, definite = fast_crba.cholesky_solve_rows(negative.transpose(1, 2, 0).copy(), b.T)
    assert list(np.flatnonzero(~definite)) == [4], "negative definite sample not found"
    # Semidefinite, a zero last pivot (a massless last joint).
    singular = M.copy()
    singular[7, -1, :] = singular[7, :, -1] = 0.0
    _, definite = fast_crba.cholesky_solve_rows(singular.transpose(1, 2, 0).copy(), b.T)
    assert list(np.flatnonzero(~definite)) == [7], "zero pivot not found"


@pytest.mark.parametrize(
    "relative", ["panda_description/urdf/panda.urdf", "talos_data/robots/talos_reduced.urdf"]
)
def test_result_does_not_depend_on_the_batch(erd_dir, relative):
    # Bit for bit: a state gives the same M and qdd in a batch of one, in a short batch, in a
    # long one. (Shape (nq,) takes the one-state path, equal to rounding: tested above.)
    model = _model(erd_dir, relative)
    q, _, rhs = random_states(model, 1500, seed=13)
    M = lagrangian.mass_matrix(model, q)
    qdd = fast_crba.forward_dynamics_aligned(model, q, rhs)
    for k in (0, 5, 1029, 1499):
        np.testing.assert_array_equal(
            lagrangian.mass_matrix(model, q[k : k + 1])[0], M[k], "M, a batch of one"
        )
        np.testing.assert_array_equal(
            fast_crba.forward_dynamics_aligned(model, q[k : k + 1], rhs[k : k + 1])[0],
            qdd[k],
            "qdd, one state",
        )
    np.testing.assert_array_equal(lagrangian.mass_matrix(model, q[3:20]), M[3:20], "M, 17")


def test_working_arrays_kept_between_calls(erd_dir):
    # Consecutive calls reuse the working arrays of the previous one (per thread and mode):
    # alternate robots, modes and sizes, with mimic joints and trees, and two threads.
    panda = _model(erd_dir, "panda_description/urdf/panda.urdf")
    talos = _model(erd_dir, "talos_data/robots/talos_reduced.urdf")
    baxter = _model(erd_dir, "baxter_description/urdf/baxter.urdf")
    calls = []
    for model, n_states in [(panda, 40), (talos, 1100), (panda, 9), (baxter, 30), (talos, 3)]:
        q, qd, tau = random_states(model, n_states, seed=n_states)
        calls.append((model, q, qd, tau))

    def check(model, q, qd, tau):
        _check_against_references(model, q, qd, tau, "after reuse")

    check_alone_then_in_two_threads(check, calls, repeats=2)


@pytest.mark.parametrize("model", MODELS)
def test_bound_steps_follow_the_block_they_write(model):
    # One scratch, two blocks and both triangle modes: the steps bound to the views of one
    # block must not write into the other (they are rebound when the block changes).
    K = fast_crba.crba_model(model)
    n, B = model.n_joints, 16
    theta = np.random.default_rng(5).uniform(-2.0, 2.0, (n, B))
    scratch: dict = {}
    first = fast_crba.joint_mass_matrix(K, theta, np.zeros((n, n, B)), scratch).copy()
    for upper in (False, True, True):
        block = np.zeros((n, n, B))
        M = fast_crba.joint_mass_matrix(K, theta, block, scratch, upper=upper)
        assert M is block, f"{model.name}: joint_mass_matrix returned another block"
        lower = np.tril(np.ones((n, n), dtype=bool))
        kept = np.ones((n, n), dtype=bool) if upper else lower
        assert np.array_equal(M[kept], first[kept]), (
            f"{model.name}: M_theta (upper={upper}) differs with a new block and kept steps"
        )
        if not upper:
            assert np.all(M[~lower] == 0.0), f"{model.name}: upper triangle written"


def test_ufunc_buffer_is_restored_and_does_not_change_results(erd_dir, monkeypatch):
    # The recursion and the Cholesky solve run with a small ufunc buffer: the caller's comes
    # back (also after a refused singular M, and between chunks), and the results are those
    # of numpy's default buffer, bit for bit.
    model = _model(erd_dir, "talos_data/robots/talos_reduced.urdf")
    romeo = _model(erd_dir, "romeo_description/urdf/romeo.urdf")
    q, qd, tau = random_states(model, 1100, seed=8)
    previous = np.setbufsize(4096)
    try:
        M = urdfdyn.mass_matrix(model, q)
        qdd = urdfdyn.forward_dynamics(model, q, qd, tau)
        assert np.getbufsize() == 4096, f"ufunc buffer left at {np.getbufsize()}"
        with pytest.raises(urdfdyn.SingularMassMatrixError):
            urdfdyn.forward_dynamics(romeo, *random_states(romeo, 3, seed=7))
        assert np.getbufsize() == 4096, f"ufunc buffer left at {np.getbufsize()} after an error"
        for _ in fast_crba._mass_matrix_chunks(model, q):
            assert np.getbufsize() == 4096, "ufunc buffer changed while iterating the chunks"
    finally:
        np.setbufsize(previous)
    monkeypatch.setattr(fast_crba, "_BUFSIZE", 8192)
    np.testing.assert_array_equal(urdfdyn.mass_matrix(model, q), M, "mass matrix")
    qdd_default = urdfdyn.forward_dynamics(model, q, qd, tau)
    np.testing.assert_array_equal(qdd_default, qdd, "forward dynamics")


@pytest.mark.parametrize("model", MODELS)
def test_nonzero_blocks_cover_the_mass_matrix(model):
    # mass_matrix copies only these rectangles of M_q: disjoint, and every entry that the
    # reference makes nonzero is in one.
    K = fast_crba.crba_model(model)
    covered = np.zeros((model.nq, model.nq), dtype=int)
    for r0, r1, c0, c1 in K.nonzero_blocks:
        covered[r0:r1, c0:c1] += 1
    assert covered.max(initial=0) <= 1, f"{model.name}: nonzero blocks overlap"
    q, _, _ = random_states(model, 4, seed=9)
    M = lagrangian._mass_matrix_property2(model, q)
    outside = np.abs(M[:, covered == 0]).max(initial=0.0)
    assert outside == 0.0, f"{model.name}: mass matrix entry {outside:.2e} outside the blocks"


def test_several_right_hand_sides_at_once(erd_dir):
    # forward_dynamics_aligned with rhs (N, nq, m) solves each column as a single rhs would,
    # to the bit (the constrained dynamics solve for [τ − b | Aᵀ] at once).
    for relative in ("panda_description/urdf/panda.urdf", "talos_data/robots/talos_reduced.urdf"):
        model = _model(erd_dir, relative)
        q, _, _ = random_states(model, 37, seed=14)
        rhs = np.random.default_rng(15).normal(size=(37, model.nq, 3))
        X = fast_crba.forward_dynamics_aligned(model, q, rhs)
        for c in range(3):
            alone = fast_crba.forward_dynamics_aligned(model, q, rhs[:, :, c].copy())
            np.testing.assert_array_equal(X[:, :, c], alone, f"{model.name}: column {c}")

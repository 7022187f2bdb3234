"""The O(n²) Coriolis matrix (urdfdyn.coriolis, behind lagrangian.coriolis_matrix) against the
Christoffel reference Γ·q̇ of lagrangian.christoffel_symbols (analytic ∂M/∂q), on every
loadable example-robot-data URDF and on the notes' robots; plus the identities that define
the Christoffel matrix: Ṁ − 2C skew and C q̇ = ID(q, q̇, 0) − ID(q, 0, 0) (zero gravity).

Errors are max |ours − ref| / max(1, max |ref|).
"""

from __future__ import annotations

import dataclasses
import warnings
from pathlib import Path

import notes_robots as nr
import numpy as np
import pytest
from measure import relative_error
from robotdata import loadable_example_robots

import urdfdyn
from urdfdyn import coriolis, dynamics, lagrangian
from urdfdyn.compare import random_states

TOL = 1e-12
ZERO_G = (0.0, 0.0, 0.0)
ROBOTS = Path(__file__).resolve().parent.parent / "robots"


def _planar_params() -> nr.Planar2Params:
    return nr.Planar2Params(
        l1=0.7, l2=0.5, r1=0.3, r2=0.2, m1=2.0, m2=1.3, Iz1=0.04, Iz2=0.02,
        Ix1=0.03, Iy1=0.02, Ix2=0.012, Iy2=0.015,
    )  # fmt: skip


def _notes_robots():
    rng = np.random.default_rng(3)
    params = [
        pytest.param(urdfdyn.load(path), id=path.name) for path in sorted(ROBOTS.glob("*.urdf"))
    ]
    # the planar arm in a random variant: rotated link and inertial frames, random mount
    p = _planar_params()
    variant = nr.random_variant(rng, ["link1", "link2", "tool0"])
    xml = nr.planar_2dof_urdf(p, variant)
    params.append(pytest.param(urdfdyn.load_string(xml, source="planar.urdf"), id="planar_v"))
    elbow = nr.ElbowParams(
        l0=0.5, l1=0.4, l2=0.3, r0=0.2, r1=0.25, r2=0.1, m1=4.0, m2=3.0, m3=1.5,
        Ix=(0.03, 0.02, 0.01), Iy=(0.025, 0.03, 0.012), Iz=(0.02, 0.015, 0.008),
    )  # fmt: skip
    xml = nr.elbow_3dof_urdf(elbow, nr.random_variant(rng, ["link1", "link2", "link3"]))
    params.append(pytest.param(urdfdyn.load_string(xml, source="elbow.urdf"), id="elbow_v"))
    return params


def _rel(ours, ref) -> float:
    """relative_error of ours against ref, which must have its shape."""
    ours, ref = np.asarray(ours, dtype=float), np.asarray(ref, dtype=float)
    assert ours.shape == ref.shape, (ours.shape, ref.shape)
    return relative_error(ours, ref)


def _reference(model, q, qd):
    """Γ(q)·q̇ from the analytic Christoffel symbols (O(n³), the reference)."""
    return np.einsum("...ijk,...k->...ij", lagrangian.christoffel_symbols(model, q), qd)


@pytest.mark.parametrize("model", loadable_example_robots() + _notes_robots())
def test_equals_christoffel_reference(model, monkeypatch):
    # 5 states in chunks of 2: two full chunks and a partial one.
    monkeypatch.setattr(coriolis, "CHUNK_ROWS", 2 * max(model.n_joints, 1))
    q, qd, _ = random_states(model, 5, seed=7)
    C = lagrangian.coriolis_matrix(model, q, qd)
    err = _rel(C, _reference(model, q, qd))
    assert err <= TOL, f"{model.name}: Coriolis matrix vs Γ·q̇: relative error {err:.2e}"


@pytest.mark.parametrize(
    "model",
    loadable_example_robots()
    + _notes_robots()
    + [
        pytest.param(urdfdyn.load(Path(__file__).parent / "urdfs" / name), id=name)
        for name in ("mimic_arm.urdf", "mimic_gripper.urdf")
    ],
)
def test_one_state_equals_christoffel_reference(model):
    # One state (shapes (nq,)) takes the root-frame path of urdfdyn.fast_small.
    q, qd, _ = random_states(model, 3, seed=9)
    reference = _reference(model, q, qd)
    for k in range(len(q)):
        C = lagrangian.coriolis_matrix(model, q[k], qd[k])
        assert C.shape == (model.nq, model.nq), f"{model.name}: one-state C shape {C.shape}"
        err = _rel(C, reference[k])
        assert err <= TOL, f"{model.name}: one-state Coriolis matrix vs Γ·q̇: {err:.2e}"
    np.testing.assert_array_equal(
        lagrangian.coriolis_matrix(model, q[0].tolist(), qd[0].tolist()),
        lagrangian.coriolis_matrix(model, q[0], qd[0]),
    )
    if model.nq:
        bad = qd[0].copy()
        bad[0] = np.inf
        with pytest.raises(urdfdyn.TrajectoryError, match="qd: non-finite"):
            lagrangian.coriolis_matrix(model, q[0], bad)


def test_planar_closed_form():
    # SPEC §7: C = [[−β s₂ q̇₂, −β s₂ (q̇₁ + q̇₂)], [β s₂ q̇₁, 0]], the Christoffel matrix.
    rng = np.random.default_rng(8)
    p = _planar_params()
    model = urdfdyn.load_string(
        nr.planar_2dof_urdf(p, nr.random_variant(rng, ["link1", "link2", "tool0"])),
        source="planar.urdf",
    )
    q, qd, _ = random_states(model, 6, seed=1)
    err = _rel(lagrangian.coriolis_matrix(model, q, qd), nr.planar_2dof_C(p, q, qd))
    assert err <= TOL, f"planar C vs closed form: relative error {err:.2e}"


@pytest.fixture(scope="module")
def panda(erd_dir):
    return urdfdyn.load(erd_dir / "panda_description/urdf/panda.urdf")  # mimic coupled


def test_single_state_and_batch_shapes(panda):
    q, qd, _ = random_states(panda, 6, seed=4)
    ref = _reference(panda, q, qd)
    # N = 1 as a single state (nq,) -> (nq, nq)
    single = lagrangian.coriolis_matrix(panda, q[0], qd[0])
    assert single.shape == (panda.nq, panda.nq)
    assert _rel(single, ref[0]) <= TOL, "Coriolis matrix of a single state"
    # (2, 3, nq) batches -> (2, 3, nq, nq)
    C = lagrangian.coriolis_matrix(panda, q.reshape(2, 3, -1), qd.reshape(2, 3, -1))
    assert C.shape == (2, 3, panda.nq, panda.nq)
    assert _rel(C, ref.reshape(2, 3, panda.nq, panda.nq)) <= TOL, "Coriolis matrix (2, 3) batch"
    # one qd broadcast against a batch of q
    C = lagrangian.coriolis_matrix(panda, q, qd[2])
    assert C.shape == (6, panda.nq, panda.nq)
    ref_b = _reference(panda, q, np.broadcast_to(qd[2], q.shape))
    assert _rel(C, ref_b) <= TOL, "Coriolis matrix with a broadcast qd"


def test_chunk_boundaries(panda, monkeypatch):
    q, qd, _ = random_states(panda, 9, seed=5)
    whole = lagrangian.coriolis_matrix(panda, q, qd)
    for chunk in (1, 4, 8, 9):
        monkeypatch.setattr(coriolis, "CHUNK_ROWS", chunk * panda.n_joints)
        err = _rel(lagrangian.coriolis_matrix(panda, q, qd), whole)
        assert err <= 1e-14, f"Coriolis matrix in chunks of {chunk}: relative error {err:.2e}"


def test_not_symmetric_in_general(panda):
    # A guard against a vacuous comparison: C is neither zero nor symmetric.
    q, qd, _ = random_states(panda, 1, seed=6)
    C = lagrangian.coriolis_matrix(panda, q, qd)[0]
    assert np.abs(C - C.T).max() > 1e-3 * np.abs(C).max() > 0


@pytest.mark.parametrize(
    "urdf",
    [
        "panda_description/urdf/panda.urdf",
        "talos_data/robots/talos_reduced.urdf",
        "pr2_description/urdf/pr2.urdf",
        "double_pendulum_description/urdf/double_pendulum_continuous.urdf",
    ],
)
def test_identities(erd_dir, urdf):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", urdfdyn.UrdfWarning)
        model = urdfdyn.load(erd_dir / urdf)
    q, qd, _ = random_states(model, 4, seed=9)
    C = lagrangian.coriolis_matrix(model, q, qd)
    # Ṁ − 2C skew, Ṁ = Σₖ ∂M/∂qₖ q̇ₖ
    Mdot = np.einsum("...ijk,...k->...ij", lagrangian.mass_matrix_derivative(model, q), qd)
    N = Mdot - 2 * C
    err = _rel(N + np.swapaxes(N, -1, -2), np.zeros_like(N)) / max(1.0, np.abs(Mdot).max())
    assert err <= TOL, f"{model.name}: Ṁ − 2C not skew: {err:.2e}"
    # C q̇ = ID(q, q̇, 0) − ID(q, 0, 0) with zero gravity
    zero = np.zeros_like(q)
    bias = dynamics.inverse_dynamics(model, q, qd, zero, gravity=ZERO_G)
    Cqd = np.einsum("...ij,...j->...i", C, qd)
    err = _rel(Cqd, bias - dynamics.inverse_dynamics(model, q, zero, zero, gravity=ZERO_G))
    assert err <= TOL, f"{model.name}: C q̇ vs ID(q, q̇, 0) − ID(q, 0, 0): {err:.2e}"


def test_leaf_mimic_merge_equals_row_and_column_merge(panda, monkeypatch):
    # The Panda's mimic finger is a leaf beside its coordinate's joint: its Coriolis matrix
    # merges F, P, G before the pairs; the general path merges the rows and columns of C_θ.
    cc = coriolis.constants(panda)
    assert cc.leaf_mimic, "the Panda's fingers take the leaf-mimic path"
    q, qd, _ = random_states(panda, 11, seed=12)
    merged = lagrangian.coriolis_matrix(panda, q, qd)
    monkeypatch.setitem(coriolis._CONSTANTS, panda, dataclasses.replace(cc, leaf_mimic=False))
    general = lagrangian.coriolis_matrix(panda, q, qd)
    err = _rel(merged, general)
    assert err <= 1e-14, f"Coriolis matrix, leaf-mimic vs general merge: {err:.2e}"
    assert _rel(general, _reference(panda, q, qd)) <= TOL, "Coriolis matrix, general merge"


def test_result_independent_of_batch(panda):
    # Chunks are padded to a multiple of fast.LANES: a sample's C does not depend on the
    # batch around it.
    q, qd, _ = random_states(panda, 13, seed=14)
    whole = lagrangian.coriolis_matrix(panda, q, qd)
    for k in (0, 5, 12):
        single = lagrangian.coriolis_matrix(panda, q[k : k + 1], qd[k : k + 1])
        assert np.array_equal(single[0], whole[k]), f"Coriolis matrix of sample {k} alone"

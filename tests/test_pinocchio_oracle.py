"""urdfdyn against Pinocchio on every URDF that example-robot-data ships.

Each robot is loaded with mimic joints coupled and independent; for each, 50 random states
(positions within limits, continuous joints past ±π, nonzero velocities and accelerations)
and every quantity of ``urdfdyn.compare.QUANTITIES`` (inverse dynamics with and without tool
wrenches, mass matrix, Coriolis matrix, gravity, bias, forward dynamics, frame placements,
LOCAL and WORLD frame Jacobians of every link, kinetic and potential energy) must agree to
|ours − pin| ≤ 1e-9 (1 + |pin|) elementwise, joints matched by name.

A URDF urdfdyn refuses is not skipped: it is listed in ``REFUSED`` with the error class, the
reason, and whether Pinocchio loads it, and the test asserts exactly that.
"""

from __future__ import annotations

import warnings
from pathlib import Path

import pytest
from robotdata import example_robot_urdfs

import urdfdyn
from urdfdyn.compare import QUANTITIES, TOLERANCE, compare_with_pinocchio, import_pinocchio

URDFS = example_robot_urdfs()
N_EXAMPLE_ROBOT_URDFS = 69  # example-robot-data 6.0.0

# (relative path, mimic) -> (error class, message fragment, does Pinocchio load it?)
REFUSED = {
    ("ur_description/urdf/ur3.urdf", True): (
        urdfdyn.UrdfSyntaxError, "<robot> has no 'name' attribute", False),
    ("ur_description/urdf/ur3.urdf", False): (
        urdfdyn.UrdfSyntaxError, "<robot> has no 'name' attribute", False),
    ("alex_description/urdf/alex_psyonic_hands.urdf", True): (
        urdfdyn.UrdfStructureError, "mimicked joint 'index_q1' does not exist", False),
    ("romeo_description/urdf/romeo_laas_small.urdf", True): (
        urdfdyn.UrdfValueError, "link 'body': <inertia> is not positive semidefinite", True),
    ("romeo_description/urdf/romeo_laas_small.urdf", False): (
        urdfdyn.UrdfValueError, "link 'body': <inertia> is not positive semidefinite", True),
    **{
        (f"tiago_description/robots/{name}.urdf", mimic): (
            urdfdyn.UrdfValueError,
            "link 'base_antenna_left_link': <inertia> is not positive semidefinite",
            True,
        )
        for name in ("tiago", "tiago_dual", "tiago_no_hand")
        for mimic in (True, False)
    },
}


# (relative path, mimic, quantity) -> note fragment, for a quantity that does not apply.
NOT_APPLICABLE = {
    ("romeo_description/urdf/romeo.urdf", mimic, "forward_dynamics"): (
        "mass matrix is not positive definite"
    )
    for mimic in (True, False)
}


def _relative(path):
    return path.relative_to(path.parents[2]).as_posix()


def test_every_example_robot_is_found():
    assert len(URDFS) == N_EXAMPLE_ROBOT_URDFS, (
        f"found {len(URDFS)} example-robot-data URDFs, expected {N_EXAMPLE_ROBOT_URDFS}"
    )
    found = {_relative(p) for p in URDFS}
    assert {path for path, _ in REFUSED} <= found


@pytest.mark.parametrize("mimic", [True, False], ids=["coupled", "independent"])
@pytest.mark.parametrize("path", URDFS, ids=[_relative(p) for p in URDFS])
def test_agrees_with_pinocchio(path, mimic):
    refused = REFUSED.get((_relative(path), mimic))
    if refused is not None:
        error, reason, pinocchio_loads = refused
        with pytest.raises(error, match=f"^{path}: .*") as info:
            urdfdyn.load(path, mimic=mimic)
        assert reason in str(info.value)
        pin = import_pinocchio()
        if pinocchio_loads:
            pin.buildModelFromUrdf(str(path), mimic=mimic)
        else:
            with pytest.raises((ValueError, RuntimeError)):
                pin.buildModelFromUrdf(str(path), mimic=mimic)
        return
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", urdfdyn.UrdfWarning)
        report = compare_with_pinocchio(path, mimic=mimic, n_states=50, seed=7)
    assert [r.name.split(" ")[0] for r in report.quantities] == list(QUANTITIES)
    for r in report.quantities:
        expected_note = NOT_APPLICABLE.get((_relative(path), mimic, r.name))
        if expected_note or r.note:
            assert expected_note and expected_note in r.note, f"{r.name}: {r.note!r}"
            continue
        assert r.max_rel <= TOLERANCE, (
            f"{_relative(path)} ({'coupled' if mimic else 'independent'}): {r.name} differs "
            f"from Pinocchio by {r.max_rel:.3e} (relative), {r.max_abs:.3e} (absolute)"
        )


def test_coupled_panda_finger_is_the_sum_of_both_fingers(erd_dir):
    """The issue's check: coupled Panda has nq = 8 and the finger torque is the sum of the two
    independent finger torques (multiplier 1)."""
    import numpy as np

    path = erd_dir / "panda_description/urdf/panda.urdf"
    coupled, independent = urdfdyn.load(path), urdfdyn.load(path, mimic=False)
    assert coupled.nq == 8 and independent.nq == 9
    rng = np.random.default_rng(3)
    q, qd, qdd = (rng.uniform(0, 0.04, (20, 8)) for _ in range(3))
    expand = [independent.joint_names.index(n) for n in coupled.joint_names]
    finger1 = independent.joint_names.index("panda_finger_joint1")
    finger2 = independent.joint_names.index("panda_finger_joint2")
    Q, QD, QDD = (np.zeros((20, 9)) for _ in range(3))
    for X, x in ((Q, q), (QD, qd), (QDD, qdd)):
        X[:, expand] = x
        X[:, finger2] = X[:, finger1]
    tau_i = urdfdyn.inverse_dynamics(independent, Q, QD, QDD)
    tau_c = urdfdyn.inverse_dynamics(coupled, q, qd, qdd)
    k = coupled.joint_names.index("panda_finger_joint1")
    np.testing.assert_allclose(tau_c[:, k], tau_i[:, finger1] + tau_i[:, finger2], rtol=1e-12)


SHIPPED = sorted((Path(__file__).resolve().parent.parent / "robots").glob("*.urdf"))


@pytest.mark.parametrize("path", SHIPPED, ids=[p.name for p in SHIPPED])
def test_shipped_robots_agree_with_pinocchio(path):
    report = compare_with_pinocchio(path, n_states=50, seed=11)
    assert report.passed, str(report)

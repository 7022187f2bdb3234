"""The shipped Panda demo files: robots/panda.urdf, panda_traj.csv, panda_traj_q_only.csv."""

from __future__ import annotations

import numpy as np
import pytest
from robotdata import ROBOTS, example_robot_data_dir, panda_traj_generator

import urdfdyn

N_COMMENT_LINES = 21  # the provenance comment inserted after the XML declaration




@pytest.fixture(scope="module")
def panda():
    return urdfdyn.load(ROBOTS / "panda.urdf", mimic=True)


def read_csv(path):
    with open(path, encoding="utf-8") as f:
        header = f.readline().strip().split(",")
    return header, np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)


def test_panda_urdf_is_upstream_plus_comment():
    erd = example_robot_data_dir()
    if erd is None:
        pytest.skip("example-robot-data is not installed")
    upstream = (erd / "panda_description" / "urdf" / "panda.urdf").read_text(encoding="utf-8")
    shipped = (ROBOTS / "panda.urdf").read_text(encoding="utf-8").split("\n")
    comment = shipped[1 : 1 + N_COMMENT_LINES]
    assert comment[0] == "<!--" and comment[-1] == "-->"
    assert "Apache License 2.0" in "\n".join(comment)
    assert "\n".join(shipped[:1] + shipped[1 + N_COMMENT_LINES :]) == upstream
    assert (ROBOTS / "LICENSE.panda").read_text(encoding="utf-8") == (
        erd / "panda_description" / "LICENSE"
    ).read_text(encoding="utf-8")


def test_panda_coordinates(panda):
    gen = panda_traj_generator()
    assert panda.nq == 8
    assert tuple(panda.joint_names) == gen.COORDINATES
    np.testing.assert_array_equal(panda.lower, gen.LOWER)
    np.testing.assert_array_equal(panda.upper, gen.UPPER)


def test_csv_files_are_generator_output():
    full, q_only = panda_traj_generator().csv_texts()
    assert (ROBOTS / "panda_traj.csv").read_text(encoding="utf-8") == full
    assert (ROBOTS / "panda_traj_q_only.csv").read_text(encoding="utf-8") == q_only


def test_trajectory_contents(panda):
    names = list(panda.joint_names)
    header, data = read_csv(ROBOTS / "panda_traj.csv")
    assert header == ["t"] + [f"{p}_{n}" for p in ("q", "qd", "qdd") for n in names]
    assert data.shape == (200, 25)
    t, q, qd, qdd = data[:, 0], data[:, 1:9], data[:, 9:17], data[:, 17:25]
    np.testing.assert_array_equal(t, np.arange(200) / 1000)
    assert np.all(q >= panda.lower) and np.all(q <= panda.upper)

    header_q, data_q = read_csv(ROBOTS / "panda_traj_q_only.csv")
    assert header_q == header[:9]
    np.testing.assert_array_equal(data_q, data[:, :9])

    # qd, qdd are the exact derivatives: central differences agree to O(h^2)
    h = 1e-3
    np.testing.assert_allclose((q[2:] - q[:-2]) / (2 * h), qd[1:-1], rtol=0, atol=1e-5)
    np.testing.assert_allclose((qd[2:] - qd[:-2]) / (2 * h), qdd[1:-1], rtol=0, atol=1e-4)

    tau = urdfdyn.inverse_dynamics(panda, q, qd, qdd)
    assert tau.shape == (200, 8) and np.all(np.isfinite(tau))

"""The throughput path (urdfdyn.fast) against the plain recursion (urdfdyn.dynamics)."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from robotdata import example_robot_urdfs

import urdfdyn
from urdfdyn import dynamics, fast
from urdfdyn.compare import random_states

TOLERANCE = 1e-12


def _loadable():
    models = []
    for path in example_robot_urdfs():
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", urdfdyn.UrdfWarning)
                models.append(pytest.param(urdfdyn.load(path), id=path.name))
        except urdfdyn.UrdfError:
            continue  # the refused URDFs are asserted in test_pinocchio_oracle
    return models


@pytest.mark.parametrize("model", _loadable())
def test_aligned_recursion_equals_plain(model, monkeypatch):
    # A chunk size that does not divide N exercises the chunk boundaries.
    monkeypatch.setattr(fast, "CHUNK", 7)
    q, qd, qdd = random_states(model, 30, seed=5)
    theta, theta_d, theta_dd = (
        model.joint_positions(q),
        model.joint_rates(qd),
        model.joint_rates(qdd),
    )
    Vd0 = dynamics.base_acceleration((0.3, -1.0, -9.81))
    plain = dynamics.joint_forces(model, theta, theta_d, theta_dd, base_acceleration=Vd0)
    aligned = fast.joint_forces_aligned(model, theta, theta_d, theta_dd, Vd0)
    err = np.max(np.abs(aligned - plain) / (1 + np.abs(plain)), initial=0.0)
    assert err <= TOLERANCE, f"{model.name}: aligned joint forces differ by {err:.2e}"


def test_single_state_and_batch_paths_agree(erd_dir):
    model = urdfdyn.load(erd_dir / "panda_description/urdf/panda.urdf")
    q, qd, qdd = random_states(model, 5, seed=2)
    batch = urdfdyn.inverse_dynamics(model, q, qd, qdd)  # fast path
    single = np.array([urdfdyn.inverse_dynamics(model, *s) for s in zip(q, qd, qdd, strict=True)])
    np.testing.assert_allclose(batch, single, rtol=1e-13, atol=1e-13)

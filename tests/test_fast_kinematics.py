"""The chunked kinematics (urdfdyn.fast_kinematics) against the plain products of 4 × 4
matrices of urdfdyn.kinematics, on every robot: joint and link-frame poses, spatial and body
Jacobians, the potential energy; the dispatch of batches; a sample's result does not depend on
the batch it is in."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from measure import relative_error as _relative_error
from robotdata import loadable_example_robots

import urdfdyn
from urdfdyn import fast_kinematics, kinematics, lagrangian
from urdfdyn.compare import random_states

TOLERANCE = 1e-13
MIMIC_ARM = Path(__file__).parent / "urdfs" / "mimic_arm.urdf"  # multiplier 2, offset 0.1


MODELS = [
    pytest.param(urdfdyn.load(MIMIC_ARM, mimic=True), id="mimic_arm"),
    *loadable_example_robots(),
]


def _deepest(model):
    """The link frame on the moving joint of highest index (a leaf: the most ancestors)."""
    return max(model.links, key=lambda link: link.body).name


def _plain(model, q, qd, qdd, frames):
    """The plain products, one state at a time (the one-state path of urdfdyn.kinematics)."""
    deepest = _deepest(model)
    return {
        "joint poses": np.array([kinematics.joint_poses(model, x) for x in q]),
        "frame poses": np.array([kinematics.frame_poses(model, x, frames) for x in q]),
        "spatial Jacobians": np.array([kinematics.jacobians(model, x, frames) for x in q]),
        "body Jacobians": np.array(
            [kinematics.jacobians(model, x, frames, body=True) for x in q]
        ),
        "potential energy": np.array([lagrangian.potential_energy(model, x) for x in q]),
        "frame velocity": np.array(
            [kinematics.frame_velocity(model, x, y, deepest) for x, y in zip(q, qd, strict=True)]
        ),
        "frame acceleration": np.array(
            [
                np.stack(kinematics.frame_acceleration(model, x, y, z, deepest))
                for x, y, z in zip(q, qd, qdd, strict=True)
            ]
        ),
    }


def _batched(model, q, qd, qdd, frames):
    deepest = _deepest(model)
    return {
        "joint poses": kinematics.joint_poses(model, q),
        "frame poses": kinematics.frame_poses(model, q, frames),
        "spatial Jacobians": kinematics.jacobians(model, q, frames),
        "body Jacobians": kinematics.jacobians(model, q, frames, body=True),
        "potential energy": lagrangian.potential_energy(model, q),
        "frame velocity": kinematics.frame_velocity(model, q, qd, deepest),
        "frame acceleration": np.stack(
            kinematics.frame_acceleration(model, q, qd, qdd, deepest), axis=-2
        ),
    }


@pytest.mark.parametrize("model", MODELS)
def test_batches_equal_the_plain_products(model):
    # Every link frame (on the base, on fixed joints, on mimic joints), 11 samples: two
    # chunks (5 and 6 samples at width 8) when CHUNK is small (below).
    frames = [link.name for link in model.links]
    q, qd, qdd = random_states(model, 11, seed=5)
    plain = _plain(model, q, qd, qdd, frames)
    for name, batched in _batched(model, q, qd, qdd, frames).items():
        assert batched.shape == plain[name].shape, f"{model.name}: {name} shape"
        err = _relative_error(batched, plain[name])
        assert err <= TOLERANCE, f"{model.name}: batched {name} differ by {err:.2e}"


@pytest.mark.parametrize("model", MODELS[:12])
def test_chunk_boundaries(model, monkeypatch):
    monkeypatch.setattr(fast_kinematics, "CHUNK", 8)
    test_batches_equal_the_plain_products(model)


def test_a_sample_does_not_depend_on_the_batch():
    # To the bit: a state in a batch of one, in a short batch and in a long one (several
    # chunks), and under two batch axes.
    model = urdfdyn.load(MIMIC_ARM, mimic=True)
    frames = [link.name for link in model.links]
    q, qd, qdd = random_states(model, 2500, seed=6)
    whole = _batched(model, q, qd, qdd, frames)
    for k in (0, 7, 1030, 2499):
        alone = _batched(model, q[k : k + 1], qd[k : k + 1], qdd[k : k + 1], frames)
        for name in whole:
            assert np.array_equal(alone[name][0], whole[name][k]), f"{name}, sample {k} alone"
    grid = _batched(model, *(x[:20].reshape(4, 5, model.nq) for x in (q, qd, qdd)), frames)
    for name in whole:
        shape = (4, 5, *whole[name].shape[1:])
        assert np.array_equal(grid[name], whole[name][:20].reshape(shape)), f"{name}, (4, 5)"


def test_empty_batches_and_frames_on_the_base():
    model = urdfdyn.load(MIMIC_ARM, mimic=True)
    base = model.links[0].name
    empty = np.zeros((0, model.nq))
    assert kinematics.joint_poses(model, empty).shape == (0, model.n_joints, 4, 4)
    assert kinematics.jacobians(model, empty, [base]).shape == (0, 1, 6, model.nq)
    assert lagrangian.potential_energy(model, empty).shape == (0,)
    q, _, _ = random_states(model, 3, seed=7)
    on_base = kinematics.frame_poses(model, q, [base])
    assert np.array_equal(on_base, np.tile(np.eye(4), (3, 1, 1, 1))), "a base frame's pose"
    assert not kinematics.jacobians(model, q, [base]).any(), "a base frame's Jacobian is 0"


@pytest.mark.parametrize("model", MODELS)
def test_frame_state_is_poses_jacobians_and_motion(model):
    # fast_kinematics.frame_state_batch (the frame constraints' one pass) against the plain
    # pose, body Jacobian and frame motion (q̈ = 0) of about seven link frames.
    links = model.links[:: max(1, len(model.links) // 6)]  # about six, the root link first
    links = [*links, model.link(_deepest(model))]
    frames = [link.name for link in links]
    body = [link.body for link in links]
    offset = np.array([link.pose for link in links]).reshape(-1, 4, 4)
    q, qd, _ = random_states(model, 3, seed=8)
    g, Jb, V, Vd = fast_kinematics.frame_state_batch(model, q, qd, body, offset)
    plain = _plain(model, q, qd, np.zeros_like(q), frames)
    motion = np.array(
        [
            [np.stack(kinematics.frame_acceleration(model, x, y, 0 * y, f)) for f in frames]
            for x, y in zip(q, qd, strict=True)
        ]
    )
    for name, ours, reference in [
        ("poses", g, plain["frame poses"]),
        ("body Jacobians", Jb, plain["body Jacobians"]),
        ("twists", V, motion[:, :, 0]),
        ("twist derivatives at qdd = 0", Vd, motion[:, :, 1]),
    ]:
        err = _relative_error(ours, reference)
        assert err <= TOLERANCE, f"{model.name}: frame state {name} differ by {err:.2e}"

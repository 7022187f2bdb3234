"""The library's input errors stay inside the urdfdyn.errors contract: unknown frames,
mismatched batch shapes, wrong tool-wrench shapes, bad gravity and non-real dtypes raise a
UrdfdynError subclass with a one-line message naming the argument."""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
import pytest

import urdfdyn
from urdfdyn import constraints, kinematics
from urdfdyn.errors import TrajectoryError, UnknownFrameError, UrdfdynError

ROBOTS = Path(__file__).resolve().parent.parent / "robots"


@pytest.fixture(scope="module")
def planar():
    return urdfdyn.load(ROBOTS / "planar_2dof.urdf")  # joints joint1, joint2; link link2


def _one_line(e: pytest.ExceptionInfo) -> str:
    msg = str(e.value)
    assert "\n" not in msg, msg
    return msg


@pytest.mark.parametrize("call", [
    lambda m: kinematics.frame_pose(m, np.zeros(2), "link_2"),
    lambda m: kinematics.body_jacobian(m, np.zeros(2), "link_2"),
    lambda m: constraints.PointContact(m, "link_2"),
    lambda m: urdfdyn.inverse_dynamics(m, np.zeros(2), np.zeros(2), np.zeros(2),
                                       tool_wrenches={"link_2": np.zeros(6)}),
])
def test_unknown_frame_is_a_urdfdyn_error_with_a_suggestion(planar, call):
    with pytest.raises(UnknownFrameError) as e:
        call(planar)
    msg = _one_line(e)
    assert "'link_2'" in msg and "did you mean 'link2'?" in msg, msg
    assert isinstance(e.value, UrdfdynError) and isinstance(e.value, KeyError)
    assert not msg.startswith('"'), "the message is not quoted like a bare KeyError's"


def test_unknown_frame_is_still_a_key_error(planar):
    with pytest.raises(KeyError):
        planar.link("nowhere")


def test_mismatched_batch_shapes_name_the_arguments(planar):
    with pytest.raises(TrajectoryError) as e:
        urdfdyn.inverse_dynamics(planar, np.zeros((5, 2)), np.zeros((4, 2)), np.zeros((5, 2)))
    msg = _one_line(e)
    assert "q (5, 2)" in msg and "qd (4, 2)" in msg, msg


def test_broadcastable_batch_shapes_still_work(planar):
    q = np.random.default_rng(0).normal(size=(4, 2))
    a = urdfdyn.inverse_dynamics(planar, q, np.zeros(2), np.zeros((1, 2)))
    b = urdfdyn.inverse_dynamics(planar, q, np.zeros((4, 2)), np.zeros((4, 2)))
    assert np.array_equal(a, b), "broadcast qd, qdd vs full arrays"


@pytest.mark.parametrize("shape", [(3,), (2, 3), (5, 6)])
def test_tool_wrench_of_the_wrong_shape(planar, shape):
    q = np.zeros((4, 2))
    with pytest.raises(TrajectoryError) as e:
        urdfdyn.inverse_dynamics(planar, q, q, q, tool_wrenches={"tool0": np.zeros(shape)})
    msg = _one_line(e)
    assert "'tool0'" in msg and "(6,) or (..., 6)" in msg and str(shape) in msg, msg


def test_tool_wrench_of_the_right_shapes_still_work(planar):
    q = np.random.default_rng(1).normal(size=(3, 2))
    F = np.array([1.0, -2.0, 0.5, 0.1, 0.2, -0.3])
    a = urdfdyn.inverse_dynamics(planar, q, q, q, tool_wrenches={"tool0": F})
    b = urdfdyn.inverse_dynamics(planar, q, q, q, tool_wrenches={"tool0": np.tile(F, (3, 1))})
    assert np.array_equal(a, b), "a (6,) tool wrench vs the same (N, 6)"


@pytest.mark.parametrize("gravity", [(0.0, 0.0), (0.0, 0.0, np.nan), "down", (1j, 0, 0)])
def test_bad_gravity_is_a_urdfdyn_error(planar, gravity):
    with pytest.raises(TrajectoryError, match="gravity must be 3 finite numbers"):
        urdfdyn.inverse_dynamics(planar, np.zeros(2), np.zeros(2), np.zeros(2), gravity=gravity)


@pytest.mark.parametrize("q", [np.array([0.1 + 1j, 0.0]), np.array([True, False]),
                               np.array([0.1, None], dtype=object), [None, 0.0]])
def test_non_real_dtypes_are_refused(planar, q):
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no ComplexWarning: an error instead
        with pytest.raises(TrajectoryError) as e:
            urdfdyn.inverse_dynamics(planar, q, np.zeros(2), np.zeros(2))
    msg = _one_line(e)
    assert msg.startswith("q: ") and "dtype" in msg, msg


def test_int_and_float32_are_accepted(planar):
    ref = urdfdyn.inverse_dynamics(planar, np.array([1.0, 2.0]), np.zeros(2), np.zeros(2))
    a = urdfdyn.inverse_dynamics(planar, [1, 2], np.zeros(2, np.float32), np.zeros(2, int))
    assert np.array_equal(a, ref), "ints and float32 as float64"


def test_wrong_nq_message_says_any_batch_shape(planar):
    with pytest.raises(TrajectoryError, match=r"expected shape \(nq,\) or \(\.\.\., nq\)"):
        urdfdyn.inverse_dynamics(planar, np.zeros(3), np.zeros(3), np.zeros(3))

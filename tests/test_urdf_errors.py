"""Bad URDF input: every broken file in tests/urdfs raises the right error with a useful message.

Each broken file starts with a one-line comment saying what is wrong with it. The contract
(CONTRACT.md) asks for one-line messages "<file>: <element>: <problem>" from a ValueError
subclass in urdfdyn.errors.
"""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
import pytest

import urdfdyn
from urdfdyn import errors
from urdfdyn.errors import (
    UnsupportedUrdfError,
    UrdfdynError,
    UrdfError,
    UrdfStructureError,
    UrdfSyntaxError,
    UrdfValueError,
    UrdfWarning,
)

URDFS = Path(__file__).parent / "urdfs"

# file name -> (error class, names the message must all contain, names of which it needs one)
CASES = {
    # XML / file-level problems
    "malformed_unclosed_tag.urdf": (UrdfSyntaxError, (), ()),
    "truncated.urdf": (UrdfSyntaxError, (), ()),
    "empty.urdf": (UrdfSyntaxError, (), ()),
    "comment_only.urdf": (UrdfSyntaxError, (), ()),
    "root_not_robot.urdf": (UrdfSyntaxError, ("sdf",), ()),
    "xacro_elements.urdf": (UrdfSyntaxError, ("xacro",), ()),
    "xacro_substitution.urdf": (UrdfSyntaxError, (), ("xacro", "${")),
    # the kinematic tree
    "missing_parent_link.urdf": (UrdfStructureError, ("elbow", "humerus"), ()),
    "missing_child_link.urdf": (UrdfStructureError, ("elbow", "wrist"), ()),
    "cycle.urdf": (
        UrdfStructureError, (), ("upper_arm", "forearm", "hand", "elbow", "wrist", "loop")),
    "cycle_beside_tree.urdf": (
        UrdfStructureError, (), ("ring_a", "ring_b", "ring_c", "ring_ab", "ring_bc", "ring_ca")),
    "two_parents.urdf": (UrdfStructureError, ("forearm",), ()),
    "two_roots.urdf": (UrdfStructureError, ("base", "stray"), ()),
    "duplicate_joint_name.urdf": (UrdfStructureError, ("shoulder",), ()),
    "duplicate_link_name.urdf": (UrdfStructureError, ("forearm",), ()),
    "mimic_missing_joint.urdf": (UrdfStructureError, ("elbow", "wrist"), ()),
    # joint types
    "unknown_joint_type.urdf": (UrdfValueError, ("elbow",), ()),
    "floating_joint.urdf": (UnsupportedUrdfError, ("shoulder",), ()),
    "planar_joint.urdf": (UnsupportedUrdfError, ("elbow",), ()),
    # numbers
    "nan_origin_xyz.urdf": (UrdfValueError, ("elbow",), ()),
    "inf_mass.urdf": (UrdfValueError, ("forearm",), ()),
    "unparsable_number.urdf": (UrdfValueError, ("elbow",), ()),
    "nan_inertia.urdf": (UrdfValueError, ("upper_arm",), ()),
    "nan_axis.urdf": (UrdfValueError, ("elbow",), ()),
    "nan_limit.urdf": (UrdfValueError, ("shoulder",), ()),
    "negative_mass.urdf": (UrdfValueError, ("forearm",), ()),
    "inertia_negative_diagonal.urdf": (UrdfValueError, ("upper_arm",), ()),
    "inertia_not_psd.urdf": (UrdfValueError, ("forearm",), ()),
    "zero_axis.urdf": (UrdfValueError, ("elbow",), ()),
}

# Files that must load (each with nq coordinates) and emit no UrdfWarning.
VALID = {
    "valid_arm.urdf": 3,
    "fixed_chain.urdf": 4,
    "mimic_arm.urdf": 2,
    "mimic_gripper.urdf": 4,
    "xacro_namespace_ok.urdf": 2,
    "missing_meshes.urdf": 2,
    "single_link.urdf": 0,
    "fixed_only.urdf": 0,
}


def _check_message(err, name, cls, all_of, one_of):
    assert type(err) is cls, f"{name}: expected {cls.__name__}, got {type(err).__name__}: {err}"
    assert isinstance(err, UrdfdynError)
    assert isinstance(err, ValueError)
    msg = str(err)
    assert msg.strip(), "empty message"
    assert "\n" not in msg, f"message is not one line: {msg!r}"
    assert name in msg, f"message does not name the file {name!r}: {msg!r}"
    for word in all_of:
        assert word in msg, f"message does not name {word!r}: {msg!r}"
    if one_of:
        assert any(w in msg for w in one_of), f"message names none of {one_of}: {msg!r}"


@pytest.mark.parametrize("name", sorted(CASES))
def test_broken_file_raises(name):
    cls, all_of, one_of = CASES[name]
    with pytest.raises(cls) as info:
        urdfdyn.load(URDFS / name)
    _check_message(info.value, name, cls, all_of, one_of)


@pytest.mark.parametrize("name", sorted(CASES))
def test_broken_string_raises(name):
    """load_string reports the given source name the same way load() reports the file name."""
    cls, all_of, one_of = CASES[name]
    xml = (URDFS / name).read_text()
    with pytest.raises(cls) as info:
        urdfdyn.load_string(xml, source=name)
    _check_message(info.value, name, cls, all_of, one_of)


@pytest.mark.parametrize("name", sorted(CASES))
def test_broken_file_accepts_str_path(name):
    cls = CASES[name][0]
    with pytest.raises(cls):
        urdfdyn.load(str(URDFS / name))


def test_every_case_file_exists_and_is_documented():
    listed = set(CASES) | set(VALID) | {"triangle_violation.urdf"}
    on_disk = {p.name for p in URDFS.glob("*.urdf")}
    assert listed <= on_disk
    assert on_disk - listed <= {"valid_arm_shuffled.urdf"}, on_disk - listed
    for name in on_disk - {"empty.urdf"}:
        first = (URDFS / name).read_text().lstrip().splitlines()
        if first[0].startswith("<?xml"):
            first = first[1:]
        assert first[0].startswith("<!--") and first[0].endswith("-->"), name


def test_xacro_message_mentions_xacro():
    with pytest.raises(UrdfSyntaxError, match=r"(?i)xacro"):
        urdfdyn.load(URDFS / "xacro_elements.urdf")


def test_missing_file():
    path = URDFS / "no_such_robot.urdf"
    with pytest.raises((FileNotFoundError, UrdfError)) as info:
        urdfdyn.load(path)
    msg = str(info.value)
    assert "no_such_robot.urdf" in msg
    assert "\n" not in msg


def test_missing_file_in_missing_directory(tmp_path):
    path = tmp_path / "nowhere" / "robot.urdf"
    with pytest.raises((FileNotFoundError, UrdfError)) as info:
        urdfdyn.load(path)
    assert "robot.urdf" in str(info.value)


def test_error_family():
    for cls in (UrdfError, UrdfSyntaxError, UrdfStructureError, UrdfValueError,
                UnsupportedUrdfError, errors.TrajectoryError):
        assert issubclass(cls, UrdfdynError)
        assert issubclass(cls, ValueError)
    for cls in (UrdfSyntaxError, UrdfStructureError, UrdfValueError, UnsupportedUrdfError):
        assert issubclass(cls, UrdfError)
    assert issubclass(UrdfWarning, UserWarning)


def test_broken_input_is_caught_as_value_error():
    with pytest.raises(ValueError):
        urdfdyn.load(URDFS / "negative_mass.urdf")


@pytest.mark.parametrize("name", sorted(VALID))
def test_valid_file_loads_without_warnings(name):
    with warnings.catch_warnings():
        warnings.simplefilter("error", UrdfWarning)
        model = urdfdyn.load(URDFS / name)
    assert model.nq == VALID[name]
    assert len(model.joint_names) == model.nq
    assert tuple(model.warnings) == ()


def test_xacro_namespace_and_comment_are_harmless():
    model = urdfdyn.load(URDFS / "xacro_namespace_ok.urdf")
    assert model.joint_names == ("shoulder", "elbow")
    assert model.total_mass == pytest.approx(3.5)


def test_missing_meshes_do_not_matter():
    model = urdfdyn.load(URDFS / "missing_meshes.urdf")
    plain = urdfdyn.load_string(
        (URDFS / "xacro_namespace_ok.urdf").read_text(), source="plain.urdf")
    assert model.joint_names == plain.joint_names
    rng = np.random.default_rng(1)
    q, qd, qdd = rng.uniform(-1, 1, (3, 4, 2))
    np.testing.assert_allclose(urdfdyn.inverse_dynamics(model, q, qd, qdd),
                               urdfdyn.inverse_dynamics(plain, q, qd, qdd), atol=1e-12)


def test_missing_meshes_from_string():
    """Relative mesh paths resolve against nothing when loading from a string: still fine."""
    xml = (URDFS / "missing_meshes.urdf").read_text()
    model = urdfdyn.load_string(xml, source="meshes.urdf")
    assert model.nq == 2


@pytest.mark.parametrize("name", ["single_link.urdf", "fixed_only.urdf"])
def test_no_moving_joints(name):
    model = urdfdyn.load(URDFS / name)
    assert model.nq == 0
    assert model.joint_names == ()
    assert len(model.joints) == 0
    assert np.shape(model.lower) == (0,)
    assert np.shape(model.upper) == (0,)
    tau = urdfdyn.inverse_dynamics(model, np.zeros(0), np.zeros(0), np.zeros(0))
    assert np.shape(tau) == (0,)
    tau = urdfdyn.inverse_dynamics(model, np.zeros((5, 0)), np.zeros((5, 0)), np.zeros((5, 0)))
    assert np.shape(tau) == (5, 0)


def test_no_moving_joints_masses():
    assert urdfdyn.load(URDFS / "single_link.urdf").total_mass == pytest.approx(1.5)
    model = urdfdyn.load(URDFS / "fixed_only.urdf")
    assert model.total_mass == pytest.approx(4.0)
    assert model.root_link == "base"
    assert {link.name for link in model.links} == {"base", "post", "plate"}
    assert all(link.body == -1 for link in model.links)


def test_triangle_violation_warns():
    path = URDFS / "triangle_violation.urdf"
    with pytest.warns(UrdfWarning, match="forearm") as record:
        model = urdfdyn.load(path)
    messages = [str(w.message) for w in record if issubclass(w.category, UrdfWarning)]
    assert messages
    for msg in messages:
        assert "\n" not in msg
        assert msg in model.warnings
    assert any("forearm" in w for w in model.warnings)
    assert model.nq == 2


def test_triangle_violation_warns_from_string():
    xml = (URDFS / "triangle_violation.urdf").read_text()
    with pytest.warns(UrdfWarning, match="forearm"):
        model = urdfdyn.load_string(xml, source="tri.urdf")
    assert any("forearm" in w for w in model.warnings)

"""Loading a URDF into a :class:`~urdfdyn.model.Model` (SPEC §2).

The file is read twice, on purpose: first strictly with the standard library's XML parser,
which checks every element and number urdfdyn uses and reports the first problem as a
one-line error naming the file and the element; then with yourdfpy (no scene graph, no
meshes: dynamics need neither, so missing mesh files and ``package://`` URIs do not
matter), whose records are turned into the model. yourdfpy alone recovers from malformed XML
and fills in defaults for missing numbers; the first pass makes sure it never has to.
"""

from __future__ import annotations

import io
import math
import os
import re
import xml.etree.ElementTree as ET
from pathlib import Path
from typing import Any

import numpy as np

from .errors import UnsupportedUrdfError, UrdfStructureError, UrdfSyntaxError, UrdfValueError
from .model import MOVING_TYPES, JointSpec, LinkSpec, Mimic, Model, build_model

JOINT_TYPES = (*MOVING_TYPES, "fixed", "floating", "planar")
UNSUPPORTED_TYPES = ("floating", "planar")
INERTIA_KEYS = ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")

_COMMENT = re.compile(r"<!--.*?-->", re.DOTALL)


def load(path: str | os.PathLike[str], *, mimic: bool = True) -> Model:
    """Load the URDF file at ``path``.

    ``mimic=True`` (default) couples ``<mimic>`` joints as URDF defines them (they follow
    the joint they mimic and are not coordinates of q); ``mimic=False`` makes them
    independent joints. Raises a :class:`~urdfdyn.errors.UrdfError` subclass with a one-line
    message naming the file and the element on any invalid input, FileNotFoundError if the
    file does not exist.
    """
    path = Path(path)
    if path.is_dir():
        raise IsADirectoryError(f"{path}: is a directory, not a URDF file")
    if not path.exists():
        raise FileNotFoundError(f"{path}: no such file")
    # Any readable non-directory works: a regular file, a pipe (/dev/fd/N), a device.
    return load_string(path.read_bytes(), source=str(path), mimic=mimic)


def load_string(xml: str | bytes, *, source: str = "<string>", mimic: bool = True) -> Model:
    """Load a URDF from its text; ``source`` names it in error messages."""
    data = xml.encode() if isinstance(xml, str) else xml
    root = _parse_xml(data, source)
    warnings_ = _check(root, source)
    import yourdfpy  # here, not at import: it pulls in trimesh and scipy (≈ 0.5 s)

    robot = yourdfpy.URDF.load(
        io.BytesIO(data),
        build_scene_graph=False,
        build_collision_scene_graph=False,
        load_meshes=False,
        load_collision_meshes=False,
    ).robot
    links = [_link_spec(link) for link in robot.links]
    joints = [_joint_spec(joint) for joint in robot.joints]
    return build_model(robot.name, source, links, joints, mimic=mimic, warnings_=warnings_)


# --- Conversion of yourdfpy's records (already checked by _check) ---------------------------


def _link_spec(link: Any) -> LinkSpec:  # a yourdfpy.Link
    inertial = link.inertial
    if inertial is None:
        return LinkSpec(link.name)
    origin = np.eye(4) if inertial.origin is None else inertial.origin
    R = origin[:3, :3]
    return LinkSpec(
        name=link.name,
        mass=float(inertial.mass),
        com=origin[:3, 3].copy(),
        inertia=R @ inertial.inertia @ R.T,
    )


def _joint_spec(joint: Any) -> JointSpec:  # a yourdfpy.Joint
    limit = joint.limit
    lower, upper, effort, velocity = -np.inf, np.inf, np.inf, np.inf
    if limit is not None:
        effort = _or(limit.effort, np.inf)
        velocity = _or(limit.velocity, np.inf)
        if joint.type in ("revolute", "prismatic"):
            lower, upper = _or(limit.lower, 0.0), _or(limit.upper, 0.0)
    axis = np.asarray(joint.axis, dtype=float)
    if joint.type in MOVING_TYPES:
        axis = axis / np.linalg.norm(axis)
    mimic = joint.mimic
    return JointSpec(
        name=joint.name,
        type=joint.type,
        parent=joint.parent,
        child=joint.child,
        origin=np.eye(4) if joint.origin is None else np.asarray(joint.origin, dtype=float),
        axis=axis,
        lower=lower,
        upper=upper,
        effort=effort,
        velocity=velocity,
        mimic=None if mimic is None else Mimic(mimic.joint, mimic.multiplier, mimic.offset),
    )


def _or(value: float | None, default: float) -> float:
    return default if value is None else float(value)


# --- The strict first pass ----------------------------------------------------------------


def _parse_xml(data: bytes, source: str) -> ET.Element:
    text = data.decode("utf-8", errors="replace")
    uncommented = _COMMENT.sub("", text)
    if "<xacro:" in uncommented or "${" in uncommented:
        construct = "<xacro:...> elements" if "<xacro:" in uncommented else "'${...}' expressions"
        raise UrdfSyntaxError(
            f"{source}: this is a xacro source, not a URDF (it has {construct}); "
            "expand it first: xacro robot.urdf.xacro > robot.urdf"
        )
    try:
        root = ET.fromstring(data)
    except ET.ParseError as e:
        line, column = e.position
        reason = str(e).split(":")[0]
        if not text.strip():
            reason = "the file is empty"
        raise UrdfSyntaxError(
            f"{source}: line {line}, column {column}: malformed XML ({reason})"
        ) from None
    if root.tag != "robot":
        raise UrdfSyntaxError(f"{source}: the root element is <{root.tag}>, not <robot>")
    if not root.get("name"):
        raise UrdfSyntaxError(f"{source}: <robot> has no 'name' attribute")
    return root


def _check(root: ET.Element, source: str) -> tuple[str, ...]:
    """Check every element and number the model uses; return the warnings."""
    warnings_: list[str] = []
    links = root.findall("link")
    if not links:
        raise UrdfStructureError(f"{source}: <robot name='{root.get('name')}'> has no <link>")
    for link in links:
        name = link.get("name")
        if not name:
            raise UrdfSyntaxError(f"{source}: a <link> has no 'name' attribute")
        where = f"{source}: link '{name}'"
        inertial = link.find("inertial")
        if inertial is not None:
            warnings_ += _check_inertial(inertial, where)
    for joint in root.findall("joint"):
        _check_joint(joint, source)
    return tuple(warnings_)


def _check_inertial(inertial: ET.Element, where: str) -> list[str]:
    _origin(inertial.find("origin"), f"{where}: <inertial><origin>")
    mass_element = inertial.find("mass")
    if mass_element is None:
        raise UrdfValueError(f"{where}: <inertial> has no <mass>")
    (mass,) = _numbers(mass_element, "value", 1, f"{where}: <mass>")
    if mass < 0:
        raise UrdfValueError(f"{where}: <mass value='{mass_element.get('value')}'> is negative")
    inertia_element = inertial.find("inertia")
    if inertia_element is None:
        raise UrdfValueError(f"{where}: <inertial> has no <inertia>")
    ixx, ixy, ixz, iyy, iyz, izz = (
        _numbers(inertia_element, key, 1, f"{where}: <inertia>")[0] for key in INERTIA_KEYS
    )
    inertia = np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])
    return check_rotational_inertia(inertia, where)


def check_rotational_inertia(inertia: np.ndarray, where: str) -> list[str]:
    """Raise if a rotational inertia (3, 3) is not positive semidefinite; return a warning if
    its principal moments violate the triangle inequality (real robots ship such links)."""
    moments = np.linalg.eigvalsh(inertia)
    # Rounding in the file's decimal digits: relative 1e-9, and 1e-12 kg m² absolute.
    tolerance = float(np.max(np.abs(moments))) * 1e-9 + 1e-12
    if moments[0] < -tolerance:
        raise UrdfValueError(
            f"{where}: <inertia> is not positive semidefinite "
            f"(principal moments {', '.join(f'{m:.6g}' for m in moments)})"
        )
    a, b, c = moments
    if a + b < c - tolerance:
        return [
            f"{where}: <inertia> violates the triangle inequality (principal moments "
            f"{a:.6g} + {b:.6g} < {c:.6g}): physically impossible for a rigid body"
        ]
    return []


def _check_joint(joint: ET.Element, source: str) -> None:
    name = joint.get("name")
    if not name:
        raise UrdfSyntaxError(f"{source}: a <joint> has no 'name' attribute")
    where = f"{source}: joint '{name}'"
    kind = joint.get("type")
    if kind not in JOINT_TYPES:
        raise UrdfValueError(
            f"{where}: unknown joint type {kind!r} (expected one of {', '.join(JOINT_TYPES)})"
        )
    if kind in UNSUPPORTED_TYPES:
        raise UnsupportedUrdfError(
            f"{where}: {kind} joints are not supported yet (urdfdyn models fixed-base trees of "
            "revolute, continuous, prismatic and fixed joints)"
        )
    for role in ("parent", "child"):
        element = joint.find(role)
        if element is None or not element.get("link"):
            raise UrdfSyntaxError(f"{where}: missing <{role} link='...'>")
    _origin(joint.find("origin"), f"{where}: <origin>")
    if kind == "fixed":
        return
    axis_element = joint.find("axis")
    if axis_element is not None:
        axis = _numbers(axis_element, "xyz", 3, f"{where}: <axis>", default="1 0 0")
        if not any(axis):
            raise UrdfValueError(f"{where}: <axis xyz='{axis_element.get('xyz')}'> is zero")
    limit = joint.find("limit")
    if limit is None and kind in ("revolute", "prismatic"):
        raise UrdfValueError(f"{where}: a {kind} joint needs a <limit>")
    if limit is not None:
        values = {
            key: _numbers(limit, key, 1, f"{where}: <limit>")[0]
            for key in ("lower", "upper", "effort", "velocity")
            if limit.get(key) is not None
        }
        if kind != "continuous" and values.get("lower", 0.0) > values.get("upper", 0.0):
            raise UrdfValueError(
                f"{where}: <limit> lower {values.get('lower', 0.0)} exceeds upper "
                f"{values.get('upper', 0.0)}"
            )
    mimic = joint.find("mimic")
    if mimic is not None:
        if not mimic.get("joint"):
            raise UrdfSyntaxError(f"{where}: <mimic> has no 'joint' attribute")
        for key in ("multiplier", "offset"):
            if mimic.get(key) is not None:
                _numbers(mimic, key, 1, f"{where}: <mimic>")


def _origin(element: ET.Element | None, where: str) -> None:
    if element is not None:
        _numbers(element, "xyz", 3, where, default="0 0 0")
        _numbers(element, "rpy", 3, where, default="0 0 0")


def _numbers(
    element: ET.Element, key: str, count: int, where: str, default: str | None = None
) -> list[float]:
    """The ``count`` finite numbers of attribute ``key``, or a UrdfValueError naming it."""
    text = element.get(key, default)
    if text is None:
        raise UrdfValueError(f"{where}: missing attribute '{key}'")
    fields = text.split()
    try:
        values = [float(f) for f in fields]
    except ValueError:
        raise UrdfValueError(f"{where}: {key}='{text}' is not a number") from None
    if len(values) != count:
        raise UrdfValueError(f"{where}: {key}='{text}' must have {count} number(s)")
    if not all(math.isfinite(v) for v in values):
        raise UrdfValueError(f"{where}: {key}='{text}' is not finite")
    return values

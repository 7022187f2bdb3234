"""The product-of-exponentials model of a fixed-base tree robot (SPEC §2).

A :class:`Model` is built once, checked once and never mutated. It is independent of the
description format: :func:`build_model` takes neutral :class:`LinkSpec` / :class:`JointSpec`
records (``urdfdyn.urdf`` produces them from a URDF).

Indexing. The tree has ``n`` moving joints ``0..n-1`` in depth-first order from the root
(children visited in order of joint name, so the order does not depend on the order of
elements in the file); ``joint_parent[i] < i`` is the moving joint carrying joint ``i``
(``-1`` is the fixed base). Joint ``i``'s frame C_i is its child link's frame. The
coordinates ``q`` (length ``nq <= n``) are the moving joints that are not coupled mimic
joints; joint positions follow from them affinely::

    theta[i] = joint_multiplier[i] * q[joint_coordinate[i]] + joint_offset[i]

(multiplier 1 and offset 0 for a joint that is its own coordinate).
"""

from __future__ import annotations

import difflib
import warnings
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from . import spatial
from .errors import UnknownFrameError, UrdfStructureError, UrdfWarning

MOVING_TYPES = ("revolute", "continuous", "prismatic")


@dataclass(frozen=True)
class Mimic:
    """``theta = multiplier * theta_joint + offset`` (URDF ``<mimic>``)."""

    joint: str
    multiplier: float = 1.0
    offset: float = 0.0


@dataclass(frozen=True)
class LinkSpec:
    """A link as described: mass, centre of mass ``com`` (3,) and rotational inertia (3, 3)
    about the centre of mass, both in the link frame's axes."""

    name: str
    mass: float = 0.0
    com: NDArray[np.float64] = field(default_factory=lambda: np.zeros(3))
    inertia: NDArray[np.float64] = field(default_factory=lambda: np.zeros((3, 3)))


@dataclass(frozen=True)
class JointSpec:
    """A joint as described. ``origin`` (4, 4) is the child link frame in the parent link
    frame at zero position; ``axis`` (3,) is in the child (joint) frame."""

    name: str
    type: str
    parent: str
    child: str
    origin: NDArray[np.float64] = field(default_factory=lambda: np.eye(4))
    axis: NDArray[np.float64] = field(default_factory=lambda: np.array([1.0, 0.0, 0.0]))
    lower: float = -np.inf
    upper: float = np.inf
    effort: float = np.inf
    velocity: float = np.inf
    mimic: Mimic | None = None


@dataclass(frozen=True)
class Joint:
    """A moving joint of the model (see the module docstring for the indexing)."""

    name: str
    type: str
    parent: int
    parent_link: str
    child_link: str
    axis: NDArray[np.float64]
    lower: float
    upper: float
    effort: float
    velocity: float
    mimic: Mimic | None
    coordinate: int  # index into q, or -1 for a coupled mimic joint


@dataclass(frozen=True)
class Link:
    """A link and where it sits: rigidly attached to moving joint ``body`` (-1: the fixed
    base) with its frame at ``pose`` (4, 4) in that joint's frame."""

    name: str
    mass: float
    com: NDArray[np.float64]
    inertia: NDArray[np.float64]
    parent_joint: str | None
    body: int
    pose: NDArray[np.float64]


@dataclass(frozen=True, eq=False)
class Model:
    """An immutable POE model. Arrays (n = number of moving joints):

    - ``joint_parent`` (n,) int: parent moving joint, -1 for the fixed base;
    - ``joint_twist`` (n, 6): xi_i in C_i, ``(0, a)`` revolute, ``(a, 0)`` prismatic;
    - ``joint_home`` (n, 4, 4): g_{lambda(i), i}(0), pose of C_i in C_{lambda(i)} at theta_i = 0
      (fixed joints in between composed in);
    - ``body_inertia`` (n, 6, 6): spatial inertia of the body moved by joint i (its link plus
      every link attached to it through fixed joints), in C_i;
    - ``joint_coordinate`` (n,) int, ``joint_multiplier`` (n,), ``joint_offset`` (n,): the
      affine map from q to joint positions; ``coordinate_matrix`` (n, nq) is its linear part.
    """

    name: str
    source: str
    root_link: str
    joints: tuple[Joint, ...]
    links: tuple[Link, ...]
    urdf_joints: tuple[tuple[str, str, str, str], ...]
    joint_names: tuple[str, ...]
    joint_parent: NDArray[np.int64]
    joint_twist: NDArray[np.float64]
    joint_home: NDArray[np.float64]
    body_inertia: NDArray[np.float64]
    joint_coordinate: NDArray[np.int64]
    joint_multiplier: NDArray[np.float64]
    joint_offset: NDArray[np.float64]
    warnings: tuple[str, ...] = ()

    @property
    def nq(self) -> int:
        """Number of coordinates (length of q, qd, qdd, tau)."""
        return len(self.joint_names)

    @property
    def n_joints(self) -> int:
        """Number of moving joints in the tree (coupled mimic joints included)."""
        return len(self.joints)

    @property
    def coordinate_joints(self) -> tuple[Joint, ...]:
        """The joints that are coordinates, in q order."""
        return tuple(j for j in self.joints if j.coordinate >= 0)

    @property
    def joint_types(self) -> tuple[str, ...]:
        return tuple(j.type for j in self.coordinate_joints)

    @property
    def lower(self) -> NDArray[np.float64]:
        """(nq,) lower position limits (-inf for continuous joints)."""
        return np.array([j.lower for j in self.coordinate_joints], dtype=float)

    @property
    def upper(self) -> NDArray[np.float64]:
        """(nq,) upper position limits (+inf for continuous joints)."""
        return np.array([j.upper for j in self.coordinate_joints], dtype=float)

    @property
    def coordinate_matrix(self) -> NDArray[np.float64]:
        """(n, nq) S with theta = q S^T + offset, so joint forces map back as tau_q = tau S."""
        S = np.zeros((self.n_joints, self.nq))
        S[np.arange(self.n_joints), self.joint_coordinate] = self.joint_multiplier
        return S

    @property
    def coordinate_joint_indices(self) -> NDArray[np.int64]:
        """(nq,) the index of each coordinate's own joint (in q order)."""
        return np.flatnonzero([j.coordinate >= 0 for j in self.joints])

    @property
    def coupled_mimics(self) -> tuple[tuple[int, int, float], ...]:
        """(joint, the joint of the coordinate it follows, multiplier) of every coupled mimic
        joint: θ_joint = multiplier · θ_that + offset."""
        own = self.coordinate_joint_indices
        return tuple(
            (int(j), int(own[self.joint_coordinate[j]]), float(self.joint_multiplier[j]))
            for j, joint in enumerate(self.joints)
            if joint.coordinate < 0
        )

    @property
    def total_mass(self) -> float:
        """Mass of every link, the fixed base included."""
        return float(sum(link.mass for link in self.links))

    def link(self, name: str) -> Link:
        """The link called ``name``; otherwise :class:`~urdfdyn.errors.UnknownFrameError`
        (a ``KeyError``) naming it and the closest link name."""
        for link in self.links:
            if link.name == name:
                return link
        names = [link.name for link in self.links]
        guess = difflib.get_close_matches(str(name), names, n=1)
        hint = f" (did you mean '{guess[0]}'?)" if guess else ""
        raise UnknownFrameError(f"model '{self.name}' has no link {name!r}{hint}")

    def joint_positions(self, q: NDArray[np.float64]) -> NDArray[np.float64]:
        """theta (..., n) of every moving joint from the coordinates q (..., nq)."""
        return self.joint_multiplier * q[..., self.joint_coordinate] + self.joint_offset

    def joint_rates(self, qd: NDArray[np.float64]) -> NDArray[np.float64]:
        """theta-dot (or theta-ddot) (..., n) from qd (or qdd) (..., nq): the linear part only."""
        return self.joint_multiplier * qd[..., self.joint_coordinate]

    def coordinate_forces(self, tau_joint: NDArray[np.float64]) -> NDArray[np.float64]:
        """Project joint forces (..., n) onto the coordinates (..., nq): tau_q = tau S, i.e.
        each coordinate's own joint force plus multiplier × the force of every joint that
        mimics it."""
        tau_q = tau_joint[..., self.coordinate_joint_indices]
        for joint, _, multiplier in self.coupled_mimics:
            tau_q[..., self.joint_coordinate[joint]] += multiplier * tau_joint[..., joint]
        return tau_q

    def __repr__(self) -> str:
        return (
            f"Model(name={self.name!r}, nq={self.nq}, moving joints={self.n_joints}, "
            f"links={len(self.links)})"
        )


def build_model(
    name: str,
    source: str,
    links: list[LinkSpec],
    joints: list[JointSpec],
    *,
    mimic: bool = True,
    warnings_: tuple[str, ...] = (),
) -> Model:
    """Build the POE model of a fixed-base tree from neutral link and joint records.

    The records must already be individually valid (finite numbers, unit axes, PSD
    inertias); this checks the tree: unique names, existing links, one root, no cycles,
    mimic joints that exist. ``mimic=True`` couples mimic joints (they are not coordinates);
    ``mimic=False`` makes every moving joint a coordinate.
    """
    link_by_name = _unique({link.name: link for link in links}, links, "link", source)
    _unique({j.name: j for j in joints}, joints, "joint", source)

    # The tree: each link's parent joint, each link's child joints (ordered by name).
    parent_joint: dict[str, JointSpec] = {}
    children: dict[str, list[JointSpec]] = {name_: [] for name_ in link_by_name}
    for j in joints:
        for role, link_name in (("parent", j.parent), ("child", j.child)):
            if link_name not in link_by_name:
                raise UrdfStructureError(
                    f"{source}: joint '{j.name}': {role} link '{link_name}' does not exist"
                )
        if j.child in parent_joint:
            raise UrdfStructureError(
                f"{source}: link '{j.child}' has two parents (joints "
                f"'{parent_joint[j.child].name}' and '{j.name}')"
            )
        parent_joint[j.child] = j
        children[j.parent].append(j)
    for kids in children.values():
        kids.sort(key=lambda j: j.name)

    roots = [link.name for link in links if link.name not in parent_joint]
    if not roots:
        cycle = ", ".join(f"'{link.name}'" for link in links[:6])
        raise UrdfStructureError(
            f"{source}: the joints form a cycle: every link has a parent, so none is the root "
            f"(links {cycle}{', ...' if len(links) > 6 else ''})"
        )
    if len(roots) > 1:
        raise UrdfStructureError(
            f"{source}: more than one root link ({', '.join(repr(r) for r in roots[:5])}): "
            "every link but one must be the child of a joint"
        )
    root = roots[0]

    # Depth-first (preorder) walk from the root, joint by joint. Each link is attached to a
    # body (moving joint, or -1 for the fixed base) at a pose in that body's frame; a moving
    # joint starts a new body.
    moving: list[JointSpec] = []
    joint_parent: list[int] = []
    joint_home: list[np.ndarray] = []
    link_body: dict[str, int] = {root: -1}
    link_pose: dict[str, np.ndarray] = {root: np.eye(4)}
    stack = list(reversed(children[root]))
    while stack:
        j = stack.pop()
        body, pose_child = link_body[j.parent], link_pose[j.parent] @ j.origin
        if j.type in MOVING_TYPES:
            joint_parent.append(body)
            joint_home.append(pose_child)
            moving.append(j)
            link_body[j.child], link_pose[j.child] = len(moving) - 1, np.eye(4)
        else:
            link_body[j.child], link_pose[j.child] = body, pose_child
        stack.extend(reversed(children[j.child]))
    unreached = [name_ for name_ in link_by_name if name_ not in link_body]
    if unreached:
        raise UrdfStructureError(
            f"{source}: link '{unreached[0]}' is on a cycle of joints not connected to the "
            f"root '{root}'"
        )

    n = len(moving)
    index = {j.name: i for i, j in enumerate(moving)}
    parents = np.array(joint_parent, dtype=np.int64).reshape(n)
    assert np.all(parents < np.arange(n)), "depth-first order must give parents[i] < i"

    # Joint twists in their own frames: (0, a) for rotation, (a, 0) for translation.
    twist = np.zeros((n, 6))
    for i, j in enumerate(moving):
        if j.type == "prismatic":
            twist[i, :3] = j.axis
        else:
            twist[i, 3:] = j.axis

    # Body inertias in the joint frames, fixed-joint children lumped in (the base's mass is
    # part of the fixed base and contributes nothing).
    body_inertia = np.zeros((n, 6, 6))
    for link in links:
        b = link_body[link.name]
        if b >= 0:
            M_link = spatial.spatial_inertia(link.mass, link.com, link.inertia)
            body_inertia[b] += spatial.inertia_in_frame(M_link, link_pose[link.name])
    body_inertia = 0.5 * (body_inertia + np.swapaxes(body_inertia, -1, -2))

    # Coordinates: with coupling, a mimic joint follows (transitively) the joint it mimics.
    coordinate = np.full(n, -1, dtype=np.int64)
    multiplier = np.ones(n)
    offset = np.zeros(n)
    coupled = {j.name for j in moving if mimic and j.mimic is not None}
    coordinate_names = [j.name for j in moving if j.name not in coupled]
    coordinate_index = {name_: k for k, name_ in enumerate(coordinate_names)}
    for i, j in enumerate(moving):
        if j.name not in coupled:
            coordinate[i] = coordinate_index[j.name]
            continue
        m, o, seen, current = 1.0, 0.0, [j.name], j
        while current.name in coupled:
            assert current.mimic is not None
            target = current.mimic.joint
            if target not in index:
                what = "is fixed" if target in {x.name for x in joints} else "does not exist"
                raise UrdfStructureError(
                    f"{source}: joint '{current.name}': mimicked joint '{target}' {what}"
                    " (it must be a moving joint)"
                )
            if target in seen:
                raise UrdfStructureError(
                    f"{source}: joint '{j.name}': mimic joints form a cycle ({' -> '.join(seen)})"
                )
            m, o = m * current.mimic.multiplier, o + m * current.mimic.offset
            seen.append(target)
            current = moving[index[target]]
        coordinate[i], multiplier[i], offset[i] = coordinate_index[current.name], m, o
    for w in warnings_:
        warnings.warn(w, UrdfWarning, stacklevel=3)

    frozen = [np.asarray(a) for a in (parents, twist, joint_home, body_inertia)]
    for a in (*frozen, coordinate, multiplier, offset):
        a.setflags(write=False)
    return Model(
        name=name,
        source=source,
        root_link=root,
        joints=tuple(
            Joint(
                name=j.name,
                type=j.type,
                parent=int(parents[i]),
                parent_link=j.parent,
                child_link=j.child,
                axis=np.array(j.axis, dtype=float),
                lower=j.lower,
                upper=j.upper,
                effort=j.effort,
                velocity=j.velocity,
                mimic=j.mimic,
                coordinate=-1 if j.name in coupled else int(coordinate[i]),
            )
            for i, j in enumerate(moving)
        ),
        links=tuple(
            Link(
                name=link.name,
                mass=float(link.mass),
                com=np.array(link.com, dtype=float),
                inertia=np.array(link.inertia, dtype=float),
                parent_joint=parent_joint[link.name].name if link.name in parent_joint else None,
                body=link_body[link.name],
                pose=link_pose[link.name],
            )
            for link in links
        ),
        urdf_joints=tuple((j.name, j.type, j.parent, j.child) for j in joints),
        joint_names=tuple(coordinate_names),
        joint_parent=frozen[0],
        joint_twist=frozen[1],
        joint_home=frozen[2],
        body_inertia=frozen[3],
        joint_coordinate=coordinate,
        joint_multiplier=multiplier,
        joint_offset=offset,
        warnings=tuple(warnings_),
    )


def _unique(by_name: dict, items: list, what: str, source: str) -> dict:
    if len(by_name) != len(items):
        seen: set[str] = set()
        for item in items:
            if item.name in seen:
                raise UrdfStructureError(f"{source}: {what} '{item.name}' is defined twice")
            seen.add(item.name)
    return by_name

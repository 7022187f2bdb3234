"""URDF templates for the example robots of the lecture notes (SPEC.md section 7).

Each ``*_urdf`` function turns a set of physical parameters into URDF text; the closed-form
dynamics of SPEC section 7 for those parameters are in the matching ``*_closed_form``
functions. The tests (``test_closed_forms.py``) draw random parameters, build the URDF with
these templates and compare urdfdyn against the closed forms. The robots shipped in
``robots/`` are these same templates evaluated at the fixed parameters in ``SHIPPED``;
regenerate (or check) them with::

    python tests/notes_robots.py            # rewrite robots/{pendulum,planar_2dof,...}.urdf
    python tests/notes_robots.py --check    # exit 1 if a shipped file differs from the template

Geometry is described "canonically": every position, axis and inertia is given in the base
link's frame with all joints at zero (the POE picture of the notes: g_sl_i(0), xi_i, M_i).
``chain_urdf`` converts that into URDF's parent-relative joint origins. Optionally each link
frame can be rotated (``frame_rot``) and the whole robot mounted on a ``world`` link through a
fixed joint with an arbitrary pose (``mount``): the dynamics in joint space do not change, only
the way the URDF writes them, which is what the randomized tests exploit.

Sign conventions (also stated in each generated file):

- pendulum: theta = 0 hanging straight down, bob at (l sin theta, 0, -l cos theta) about the
  pivot (joint axis -y), so V = m g l (1 - cos theta) with gravity (0, 0, -g).
- spherical pendulum: coordinates (phi, theta) in URDF (depth-first) order, the notes' (theta,
  phi) reversed; theta from the downward vertical, bob at
  (l s_theta c_phi, l s_theta s_phi, -l c_theta).
- planar arm: both axes +z, arm along +x at zero; in-plane gravity, when used, is along -y.
- elbow arm: exactly SPEC section 7 (axes z, -x, -x; the arm points along +y at zero).
"""

from __future__ import annotations

import argparse
import math
import sys
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

ROBOTS_DIR = Path(__file__).resolve().parent.parent / "robots"

I3 = np.eye(3)


# --------------------------------------------------------------------------- small helpers


def fmt(x: float) -> str:
    """Shortest round-trip text for a float; integral values without a trailing '.0'.

    >>> fmt(0.5), fmt(-1.0), fmt(-0.0), fmt(0.1 + 0.2)
    ('0.5', '-1', '0', '0.30000000000000004')
    """
    x = float(x)
    if x == 0.0:
        return "0"
    if x.is_integer() and abs(x) < 1e15:
        return str(int(x))
    return repr(x)


def fmt3(v: Sequence[float]) -> str:
    return " ".join(fmt(x) for x in v)


def rot_x(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def rot_y(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def rot_z(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def rpy_to_matrix(rpy: Sequence[float]) -> np.ndarray:
    """URDF fixed-axis roll-pitch-yaw: R = Rz(yaw) Ry(pitch) Rx(roll)."""
    r, p, y = rpy
    return rot_z(y) @ rot_y(p) @ rot_x(r)


def matrix_to_rpy(R: np.ndarray) -> tuple[float, float, float]:
    """Inverse of ``rpy_to_matrix`` (pitch in [-pi/2, pi/2])."""
    pitch = math.atan2(-R[2, 0], math.hypot(R[2, 1], R[2, 2]))
    roll = math.atan2(R[2, 1], R[2, 2])
    yaw = math.atan2(R[1, 0], R[0, 0])
    return roll, pitch, yaw


def random_rotation(rng: np.random.Generator) -> np.ndarray:
    """Uniformly distributed rotation matrix (from a random unit quaternion)."""
    w, x, y, z = rng.normal(size=4)
    n = math.sqrt(w * w + x * x + y * y + z * z)
    w, x, y, z = w / n, x / n, y / n, z / n
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )


def random_principal_moments(rng: np.random.Generator, lo: float, hi: float) -> np.ndarray:
    """(Ix, Iy, Iz) of some physical body: b+c, a+c, a+b with a, b, c > 0 (triangle inequality)."""
    a, b, c = rng.uniform(lo, hi, size=3)
    return np.array([b + c, a + c, a + b])


# --------------------------------------------------------------------------- generic chain


@dataclass
class Body:
    """One link and the joint that carries it, described at q = 0 in base-link coordinates.

    offset: position of the link frame (= joint frame) relative to the parent link's frame
        origin, in base-frame axes at q = 0.
    axis: joint axis in the base frame at q = 0 (None for fixed joints).
    com: centre of mass relative to this link's frame origin, in base-frame axes at q = 0.
    inertia: 3x3 rotational inertia about the centre of mass, in base-frame axes at q = 0.
    frame_rot: orientation of the link frame in the base frame at q = 0.
    inertial_rot: orientation of the <inertial> frame in the base frame (default: frame_rot).
    """

    name: str
    joint: str
    joint_type: str
    parent: str
    offset: Sequence[float]
    axis: Sequence[float] | None = None
    mass: float | None = None
    com: Sequence[float] = (0.0, 0.0, 0.0)
    inertia: np.ndarray = field(default_factory=lambda: np.zeros((3, 3)))
    frame_rot: np.ndarray | None = None
    inertial_rot: np.ndarray | None = None
    limit: tuple[float, float, float, float] | None = None  # lower, upper, effort, velocity
    effort_velocity: tuple[float, float] = (50.0, 5.0)  # for continuous joints


def inertial_xml(mass: float, xyz, rpy, inertia: np.ndarray, indent: str = "    ") -> str:
    I = inertia
    return (
        f"{indent}<inertial>\n"
        f'{indent}  <origin xyz="{fmt3(xyz)}" rpy="{fmt3(rpy)}"/>\n'
        f'{indent}  <mass value="{fmt(mass)}"/>\n'
        f'{indent}  <inertia ixx="{fmt(I[0, 0])}" ixy="{fmt(I[0, 1])}" ixz="{fmt(I[0, 2])}"'
        f' iyy="{fmt(I[1, 1])}" iyz="{fmt(I[1, 2])}" izz="{fmt(I[2, 2])}"/>\n'
        f"{indent}</inertial>\n"
    )


def _rpy_text(R: np.ndarray) -> tuple[float, float, float]:
    if np.array_equal(R, I3):
        return (0.0, 0.0, 0.0)
    return matrix_to_rpy(R)


def chain_urdf(
    name: str,
    comment: str,
    bodies: Sequence[Body],
    *,
    base_mass: float | None = None,
    base_inertia: Sequence[float] = (0.0, 0.0, 0.0),
    base_com: Sequence[float] = (0.0, 0.0, 0.0),
    mount: tuple[Sequence[float], Sequence[float]] | None = None,
) -> str:
    """URDF text of a tree whose root is ``base_link`` (or ``world`` when ``mount`` is given).

    mount = (xyz, rpy): pose of base_link in a massless root link ``world``.
    """
    rots: dict[str, np.ndarray] = {"base_link": I3}
    out = ['<?xml version="1.0"?>\n', "<!--\n", comment.rstrip("\n") + "\n", "-->\n"]
    out.append(f'<robot name="{name}">\n')
    if mount is not None:
        out.append('  <link name="world"/>\n')
        out.append('  <joint name="world_to_base" type="fixed">\n')
        out.append('    <parent link="world"/>\n    <child link="base_link"/>\n')
        out.append(f'    <origin xyz="{fmt3(mount[0])}" rpy="{fmt3(mount[1])}"/>\n')
        out.append("  </joint>\n")
    if base_mass is None:
        out.append('  <link name="base_link"/>\n')
    else:
        out.append('  <link name="base_link">\n')
        out.append(inertial_xml(base_mass, base_com, (0, 0, 0), np.diag(base_inertia)))
        out.append("  </link>\n")
    for b in bodies:
        R_P = rots[b.parent]
        R_C = I3 if b.frame_rot is None else np.asarray(b.frame_rot, dtype=float)
        rots[b.name] = R_C
        # the link
        if b.mass is None:
            out.append(f'  <link name="{b.name}"/>\n')
        else:
            R_in = R_C if b.inertial_rot is None else np.asarray(b.inertial_rot, dtype=float)
            xyz = R_C.T @ np.asarray(b.com, dtype=float)
            rpy = _rpy_text(R_C.T @ R_in)
            I_in = R_in.T @ np.asarray(b.inertia, dtype=float) @ R_in
            I_in = 0.5 * (I_in + I_in.T)
            out.append(f'  <link name="{b.name}">\n')
            out.append(inertial_xml(b.mass, xyz, rpy, I_in))
            out.append("  </link>\n")
        # the joint
        xyz = R_P.T @ np.asarray(b.offset, dtype=float)
        rpy = _rpy_text(R_P.T @ R_C)
        out.append(f'  <joint name="{b.joint}" type="{b.joint_type}">\n')
        out.append(f'    <parent link="{b.parent}"/>\n    <child link="{b.name}"/>\n')
        out.append(f'    <origin xyz="{fmt3(xyz)}" rpy="{fmt3(rpy)}"/>\n')
        if b.joint_type != "fixed":
            axis = R_C.T @ np.asarray(b.axis, dtype=float)
            out.append(f'    <axis xyz="{fmt3(axis)}"/>\n')
            if b.joint_type == "continuous":
                eff, vel = b.effort_velocity
                out.append(f'    <limit effort="{fmt(eff)}" velocity="{fmt(vel)}"/>\n')
            else:
                lo, hi, eff, vel = b.limit
                out.append(
                    f'    <limit lower="{fmt(lo)}" upper="{fmt(hi)}" effort="{fmt(eff)}"'
                    f' velocity="{fmt(vel)}"/>\n'
                )
        out.append("  </joint>\n")
    out.append("</robot>\n")
    return "".join(out)


@dataclass
class Variant:
    """Ways of writing the same robot differently (all default to the plain form).

    frame_rots: per moving/fixed body name, a rotation of its link frame.
    mount: (xyz, rpy) of base_link in a root link 'world'.
    """

    frame_rots: dict[str, np.ndarray] = field(default_factory=dict)
    inertial_rots: dict[str, np.ndarray] = field(default_factory=dict)
    mount: tuple[Sequence[float], Sequence[float]] | None = None

    def mount_rotation(self) -> np.ndarray:
        return I3 if self.mount is None else rpy_to_matrix(self.mount[1])

    def apply(self, bodies: list[Body]) -> list[Body]:
        for b in bodies:
            if b.name in self.frame_rots:
                b.frame_rot = self.frame_rots[b.name]
            if b.name in self.inertial_rots:
                b.inertial_rot = self.inertial_rots[b.name]
        return bodies


def random_variant(rng: np.random.Generator, link_names: Sequence[str]) -> Variant:
    """Random link-frame rotations, inertial-frame rotations and mounting pose."""
    mount_rpy = (rng.uniform(-math.pi, math.pi), rng.uniform(-1.5, 1.5), rng.uniform(-3, 3))
    return Variant(
        frame_rots={n: random_rotation(rng) for n in link_names},
        inertial_rots={n: random_rotation(rng) for n in link_names},
        mount=(tuple(rng.uniform(-1.0, 1.0, size=3)), mount_rpy),
    )


# --------------------------------------------------------------------------- simple pendulum


@dataclass
class PendulumParams:
    m: float  # bob mass [kg]
    l: float  # pivot to centre of mass [m]
    Ic: float = 0.0  # bob's rotational inertia about the axis through its com [kg m^2]
    pivot_height: float = 1.0  # height of the pivot above base_link (irrelevant to dynamics)


def pendulum_urdf(p: PendulumParams, variant: Variant | None = None) -> str:
    v = variant or Variant()
    comment = f"""\
  Simple pendulum of the notes (SPEC.md section 7; notes: "Example: Pendulum equation").
  Generated by tests/notes_robots.py (pendulum_urdf); do not edit by hand.

  Parameters (SI units):
    m  = {fmt(p.m)} kg      mass of the bob (link 'bob')
    l  = {fmt(p.l)} m       distance from the pivot to the bob's centre of mass
    Ic = {fmt(p.Ic)} kg m^2  bob's rotational inertia about its centre of mass (0: point mass)
    pivot at height {fmt(p.pivot_height)} m above base_link (does not enter the dynamics)

  Coordinate: theta = joint 'theta' (continuous). theta = 0 hangs straight down; the axis is
  -y, so the bob is at (l sin(theta), 0, -l cos(theta)) relative to the pivot: the notes'
  (x, y) plane is this file's (x, z) plane. With gravity (0, 0, -g) in base_link:
    (m l^2 + Ic) theta'' + m g l sin(theta) = tau."""
    bodies = [
        Body(
            "bob",
            "theta",
            "continuous",
            "base_link",
            offset=(0.0, 0.0, p.pivot_height),
            axis=(0.0, -1.0, 0.0),
            mass=p.m,
            com=(0.0, 0.0, -p.l),
            inertia=np.diag([p.Ic, p.Ic, p.Ic]),
            effort_velocity=(25.0, 12.0),
        )
    ]
    return chain_urdf(
        "pendulum",
        comment,
        v.apply(bodies),
        base_mass=3.5,
        base_inertia=(0.031, 0.031, 0.052),
        base_com=(0.0, 0.0, 0.05),
        mount=v.mount,
    )


def pendulum_closed_form(p: PendulumParams, q, qd, qdd, g: float):
    """tau for q, qd, qdd of shape (N, 1)."""
    del qd
    return (p.m * p.l**2 + p.Ic) * qdd + p.m * g * p.l * np.sin(q)


# --------------------------------------------------------------------------- planar 2-DoF arm


@dataclass
class Planar2Params:
    l1: float
    l2: float
    r1: float
    r2: float
    m1: float
    m2: float
    Iz1: float
    Iz2: float
    Ix1: float = 0.0  # out-of-plane inertia entries: they do not enter the joint torques
    Iy1: float = 0.0
    Ix2: float = 0.0
    Iy2: float = 0.0


def planar_2dof_urdf(
    p: Planar2Params,
    variant: Variant | None = None,
    *,
    extra_inertia: dict[str, np.ndarray] | None = None,
    com_z: tuple[float, float] = (0.0, 0.0),
    tool: tuple[float, float] | None = None,
) -> str:
    """The arm of Figure 4.8.

    extra_inertia: per link name, a 3x3 symmetric matrix with zero (2, 2) entry added to the
    diagonal inertia: in-plane products and out-of-plane moments that leave tau unchanged.
    com_z: out-of-plane offsets of the centres of mass (also leave tau unchanged).
    tool: (mass, Iz) of a body rigidly fixed at the tip (l1 + l2 along link 2) through a fixed
    joint; the closed form then uses the composite link 2 (``planar_2dof_with_tool``).
    """
    v = variant or Variant()
    extra = extra_inertia or {}
    comment = f"""\
  Planar 2-DoF arm of the notes, Figure 4.8 (SPEC.md section 7).
  Generated by tests/notes_robots.py (planar_2dof_urdf); do not edit by hand.

  Parameters (SI units), notes' symbols:
    l1  = {fmt(p.l1)} m     length of link 1 (joint1 to joint2)
    l2  = {fmt(p.l2)} m     length of link 2 (joint2 to the tip, frame 'tool0')
    r1  = {fmt(p.r1)} m     joint1 to the centre of mass of link 1
    r2  = {fmt(p.r2)} m     joint2 to the centre of mass of link 2
    m1  = {fmt(p.m1)} kg    mass of link 1
    m2  = {fmt(p.m2)} kg    mass of link 2
    Iz1 = {fmt(p.Iz1)} kg m^2   inertia of link 1 about the z axis through its com
    Iz2 = {fmt(p.Iz2)} kg m^2   inertia of link 2 about the z axis through its com
  (ixx, iyy of the links are out-of-plane and do not enter the joint torques.)

  Coordinates (theta1, theta2) = joints 'joint1', 'joint2', both about +z; the arm lies along
  +x at zero and moves in the xy plane. With alpha = Iz1 + Iz2 + m1 r1^2 + m2 (l1^2 + r2^2),
  beta = m2 l1 r2, delta = Iz2 + m2 r2^2:
    M = [[alpha + 2 beta c2, delta + beta c2], [delta + beta c2, delta]]
    C = [[-beta s2 theta2', -beta s2 (theta1' + theta2')], [beta s2 theta1', 0]]
  Gravity (0, 0, -g) is perpendicular to the plane and gives no joint torque; gravity
  (0, -g, 0) in the plane gives
    N = g [(m1 r1 + m2 l1) c1 + m2 r2 c12, m2 r2 c12]."""
    lim = (-3.05, 3.05)
    bodies = [
        Body(
            "link1",
            "joint1",
            "revolute",
            "base_link",
            offset=(0.0, 0.0, 0.0),
            axis=(0.0, 0.0, 1.0),
            mass=p.m1,
            com=(p.r1, 0.0, com_z[0]),
            inertia=np.diag([p.Ix1, p.Iy1, p.Iz1]) + extra.get("link1", 0.0),
            limit=(*lim, 60.0, 3.2),
        ),
        Body(
            "link2",
            "joint2",
            "revolute",
            "link1",
            offset=(p.l1, 0.0, 0.0),
            axis=(0.0, 0.0, 1.0),
            mass=p.m2,
            com=(p.r2, 0.0, com_z[1]),
            inertia=np.diag([p.Ix2, p.Iy2, p.Iz2]) + extra.get("link2", 0.0),
            limit=(*lim, 30.0, 3.9),
        ),
    ]
    tip = (p.l2, 0.0, 0.0)
    if tool is None:
        bodies.append(Body("tool0", "tool0_joint", "fixed", "link2", offset=tip))
    else:
        mt, Izt = tool
        bodies.append(
            Body(
                "tool0",
                "tool0_joint",
                "fixed",
                "link2",
                offset=tip,
                mass=mt,
                com=(0.0, 0.0, 0.0),
                inertia=np.diag([Izt, Izt, Izt]),
            )
        )
    return chain_urdf(
        "planar_2dof",
        comment,
        v.apply(bodies),
        base_mass=2.85,
        base_inertia=(0.0121, 0.0121, 0.0184),
        base_com=(0.0, 0.0, -0.04),
        mount=v.mount,
    )


def planar_2dof_with_tool(p: Planar2Params, mt: float, Izt: float) -> Planar2Params:
    """Link 2 and a tip body of mass mt, inertia Izt lumped into one equivalent link 2."""
    m2 = p.m2 + mt
    r2 = (p.m2 * p.r2 + mt * p.l2) / m2
    Iz2 = p.Iz2 + Izt + p.m2 * (p.r2 - r2) ** 2 + mt * (p.l2 - r2) ** 2
    return Planar2Params(p.l1, p.l2, p.r1, r2, p.m1, m2, p.Iz1, Iz2)


def planar_2dof_M(p: Planar2Params, q):
    """(N, 2, 2) mass matrices."""
    alpha = p.Iz1 + p.Iz2 + p.m1 * p.r1**2 + p.m2 * (p.l1**2 + p.r2**2)
    beta = p.m2 * p.l1 * p.r2
    delta = p.Iz2 + p.m2 * p.r2**2
    c2 = np.cos(q[:, 1])
    M = np.empty((len(q), 2, 2))
    M[:, 0, 0] = alpha + 2 * beta * c2
    M[:, 0, 1] = M[:, 1, 0] = delta + beta * c2
    M[:, 1, 1] = delta
    return M


def planar_2dof_C(p: Planar2Params, q, qd):
    """(N, 2, 2) Coriolis matrices of SPEC section 7."""
    beta = p.m2 * p.l1 * p.r2
    s2 = np.sin(q[:, 1])
    C = np.zeros((len(q), 2, 2))
    C[:, 0, 0] = -beta * s2 * qd[:, 1]
    C[:, 0, 1] = -beta * s2 * (qd[:, 0] + qd[:, 1])
    C[:, 1, 0] = beta * s2 * qd[:, 0]
    return C


def planar_2dof_N_inplane(p: Planar2Params, q, g: float):
    """Gravity torque for gravity (0, -g, 0) in the base frame (in the arm's plane)."""
    c1, c12 = np.cos(q[:, 0]), np.cos(q[:, 0] + q[:, 1])
    return g * np.stack(
        [(p.m1 * p.r1 + p.m2 * p.l1) * c1 + p.m2 * p.r2 * c12, p.m2 * p.r2 * c12], 1
    )


# --------------------------------------------------------------------------- 3-DoF elbow arm


@dataclass
class ElbowParams:
    l0: float
    l1: float
    l2: float
    r0: float
    r1: float
    r2: float
    m1: float
    m2: float
    m3: float
    Ix: tuple[float, float, float]
    Iy: tuple[float, float, float]
    Iz: tuple[float, float, float]


def elbow_3dof_urdf(p: ElbowParams, variant: Variant | None = None) -> str:
    v = variant or Variant()
    comment = f"""\
  Three-DoF elbow manipulator of the notes, Figure 4.9 (SPEC.md section 7).
  Generated by tests/notes_robots.py (elbow_3dof_urdf); do not edit by hand.

  Parameters (SI units), notes' symbols:
    l0 = {fmt(p.l0)} m   height of the shoulder axis (joint2) above the base
    l1 = {fmt(p.l1)} m   upper-arm length (joint2 axis to joint3 axis)
    l2 = {fmt(p.l2)} m   forearm length (joint3 axis to the tip, frame 'tool0')
    r0 = {fmt(p.r0)} m   height of the centre of mass of link 1
    r1 = {fmt(p.r1)} m   joint2 axis to the centre of mass of link 2
    r2 = {fmt(p.r2)} m   joint3 axis to the centre of mass of link 3
    m1, m2, m3 = {fmt(p.m1)}, {fmt(p.m2)}, {fmt(p.m3)} kg
    Ix1, Iy1, Iz1 = {fmt3((p.Ix[0], p.Iy[0], p.Iz[0]))} kg m^2  (link1, about its com)
    Ix2, Iy2, Iz2 = {fmt3((p.Ix[1], p.Iy[1], p.Iz[1]))} kg m^2  (link2)
    Ix3, Iy3, Iz3 = {fmt3((p.Ix[2], p.Iy[2], p.Iz[2]))} kg m^2  (link3)

  Coordinates (theta1, theta2, theta3) = joints 'joint1', 'joint2', 'joint3'. Link frames sit on
  the joint axes, aligned with base_link at zero; centres of mass via <inertial><origin>:
    xi1 = (0,0,0, 0,0,1)        joint1 about +z through the origin
    xi2 = (0,-l0,0, -1,0,0)     joint2 about -x through (0, 0, l0)
    xi3 = (0,-l0,l1, -1,0,0)    joint3 about -x through (0, l1, l0)
    g_sl1(0) = (I, (0, 0, r0)), g_sl2(0) = (I, (0, r1, l0)), g_sl3(0) = (I, (0, l1 + r2, l0))
  The arm points along +y at zero; positive theta2, theta3 lower it (heights
  h1 = r0, h2 = l0 - r1 s2, h3 = l0 - l1 s2 - r2 s23 with gravity (0, 0, -g))."""
    Ix, Iy, Iz = p.Ix, p.Iy, p.Iz
    bodies = [
        Body(
            "link1",
            "joint1",
            "revolute",
            "base_link",
            offset=(0.0, 0.0, 0.0),
            axis=(0.0, 0.0, 1.0),
            mass=p.m1,
            com=(0.0, 0.0, p.r0),
            inertia=np.diag([Ix[0], Iy[0], Iz[0]]),
            limit=(-3.1, 3.1, 150.0, 2.3),
        ),
        Body(
            "link2",
            "joint2",
            "revolute",
            "link1",
            offset=(0.0, 0.0, p.l0),
            axis=(-1.0, 0.0, 0.0),
            mass=p.m2,
            com=(0.0, p.r1, 0.0),
            inertia=np.diag([Ix[1], Iy[1], Iz[1]]),
            limit=(-3.1, 3.1, 150.0, 2.3),
        ),
        Body(
            "link3",
            "joint3",
            "revolute",
            "link2",
            offset=(0.0, p.l1, 0.0),
            axis=(-1.0, 0.0, 0.0),
            mass=p.m3,
            com=(0.0, p.r2, 0.0),
            inertia=np.diag([Ix[2], Iy[2], Iz[2]]),
            limit=(-3.1, 3.1, 80.0, 2.9),
        ),
        Body("tool0", "tool0_joint", "fixed", "link3", offset=(0.0, p.l2, 0.0)),
    ]
    return chain_urdf(
        "elbow_3dof",
        comment,
        v.apply(bodies),
        base_mass=6.2,
        base_inertia=(0.0412, 0.0412, 0.0693),
        base_com=(0.0, 0.0, -0.06),
        mount=v.mount,
    )


def elbow_M(p: ElbowParams, q):
    """(N, 3, 3) mass matrices (SPEC section 7)."""
    Ix, Iy, Iz = p.Ix, p.Iy, p.Iz
    s2, c2 = np.sin(q[:, 1]), np.cos(q[:, 1])
    s23, c23 = np.sin(q[:, 1] + q[:, 2]), np.cos(q[:, 1] + q[:, 2])
    c3 = np.cos(q[:, 2])
    M = np.zeros((len(q), 3, 3))
    M[:, 0, 0] = (
        Iy[1] * s2**2
        + Iy[2] * s23**2
        + Iz[0]
        + Iz[1] * c2**2
        + Iz[2] * c23**2
        + p.m2 * p.r1**2 * c2**2
        + p.m3 * (p.l1 * c2 + p.r2 * c23) ** 2
    )
    M[:, 1, 1] = (
        Ix[1]
        + Ix[2]
        + p.m3 * p.l1**2
        + p.m2 * p.r1**2
        + p.m3 * p.r2**2
        + 2 * p.m3 * p.l1 * p.r2 * c3
    )
    M[:, 1, 2] = M[:, 2, 1] = Ix[2] + p.m3 * p.r2**2 + p.m3 * p.l1 * p.r2 * c3
    M[:, 2, 2] = Ix[2] + p.m3 * p.r2**2
    return M


def elbow_dM(p: ElbowParams, q):
    """(N, 3, 3, 3) derivatives dM[:, i, j, k] = d M_ij / d theta_k of ``elbow_M``."""
    Iy, Iz = p.Iy, p.Iz
    s2, c2 = np.sin(q[:, 1]), np.cos(q[:, 1])
    s23, c23 = np.sin(q[:, 1] + q[:, 2]), np.cos(q[:, 1] + q[:, 2])
    s3 = np.sin(q[:, 2])
    a = p.l1 * c2 + p.r2 * c23  # horizontal reach of m3's com
    dM = np.zeros((len(q), 3, 3, 3))
    common3 = 2 * (Iy[2] - Iz[2]) * s23 * c23 - 2 * p.m3 * a * p.r2 * s23
    dM[:, 0, 0, 1] = (
        2 * (Iy[1] - Iz[1]) * s2 * c2
        - 2 * p.m2 * p.r1**2 * c2 * s2
        - 2 * p.m3 * a * p.l1 * s2
        + common3
    )
    dM[:, 0, 0, 2] = common3
    dM[:, 1, 1, 2] = -2 * p.m3 * p.l1 * p.r2 * s3
    dM[:, 1, 2, 2] = dM[:, 2, 1, 2] = -p.m3 * p.l1 * p.r2 * s3
    return dM


def elbow_N(p: ElbowParams, q, g: float):
    """Gravity torque dV/dtheta, V = g (m1 h1 + m2 h2 + m3 h3), gravity (0, 0, -g)."""
    c2, c23 = np.cos(q[:, 1]), np.cos(q[:, 1] + q[:, 2])
    # h1 = r0, h2 = l0 - r1 s2, h3 = l0 - l1 s2 - r2 s23
    dV2 = -g * (p.m2 * p.r1 * c2 + p.m3 * (p.l1 * c2 + p.r2 * c23))
    dV3 = -g * p.m3 * p.r2 * c23
    return np.stack([np.zeros(len(q)), dV2, dV3], 1)


def christoffel_coriolis(dM, qd):
    """Coriolis/centrifugal vector c_i = sum_jk Gamma_ijk qd_j qd_k from dM[:, i, j, k]."""
    # Gamma_ijk = 1/2 (dM_ij/dq_k + dM_ik/dq_j - dM_jk/dq_i)
    G = 0.5 * (dM + np.swapaxes(dM, 2, 3) - np.transpose(dM, (0, 3, 1, 2)))
    return np.einsum("nijk,nj,nk->ni", G, qd, qd)


# --------------------------------------------------------------------------- spherical pendulum


@dataclass
class SphericalParams:
    m: float
    l: float
    pivot_height: float = 1.0


def spherical_pendulum_urdf(p: SphericalParams, variant: Variant | None = None) -> str:
    v = variant or Variant()
    comment = f"""\
  Spherical pendulum of the notes (SPEC.md section 7; notes: "Example: Dynamics of a
  Spherical Pendulum"). Generated by tests/notes_robots.py (spherical_pendulum_urdf); do not
  edit by hand.

  Parameters (SI units):
    m = {fmt(p.m)} kg   point mass of the bob (zero rotational inertia)
    l = {fmt(p.l)} m    distance from the pivot to the bob
    pivot at height {fmt(p.pivot_height)} m above base_link (does not enter the dynamics)

  Two revolute joints with intersecting axes at the pivot, through a massless link 'gimbal':
    joint 'phi'   about +z (azimuth), then
    joint 'theta' about -y of the gimbal (polar angle from the DOWNWARD vertical).
  Bob position relative to the pivot: (l s_theta c_phi, l s_theta s_phi, -l c_theta), as in
  the notes. NOTE the coordinate order: q = (phi, theta) (depth-first URDF order), the
  notes' (theta, phi) reversed. In the notes' order, with gravity (0, 0, -g):
    M = diag(m l^2, m l^2 s_theta^2)
    Coriolis (-m l^2 s_theta c_theta phi'^2, 2 m l^2 s_theta c_theta theta' phi')
    gravity (m g l s_theta, 0)   (V = -m g l c_theta)."""
    bodies = [
        Body(
            "gimbal",
            "phi",
            "continuous",
            "base_link",
            offset=(0.0, 0.0, p.pivot_height),
            axis=(0.0, 0.0, 1.0),
            effort_velocity=(20.0, 10.0),
        ),
        Body(
            "bob",
            "theta",
            "revolute",
            "gimbal",
            offset=(0.0, 0.0, 0.0),
            axis=(0.0, -1.0, 0.0),
            mass=p.m,
            com=(0.0, 0.0, -p.l),
            inertia=np.zeros((3, 3)),
            limit=(-3.1416, 3.1416, 20.0, 10.0),
        ),
    ]
    return chain_urdf(
        "spherical_pendulum",
        comment,
        v.apply(bodies),
        base_mass=4.1,
        base_inertia=(0.036, 0.036, 0.061),
        base_com=(0.0, 0.0, 0.05),
        mount=v.mount,
    )


def spherical_closed_form(p: SphericalParams, th, ph, thd, phd, thdd, phdd, g: float):
    """(tau_theta, tau_phi) in the notes' order; arrays of shape (N,)."""
    ml2 = p.m * p.l**2
    s, c = np.sin(th), np.cos(th)
    tau_th = ml2 * thdd - ml2 * s * c * phd**2 + p.m * g * p.l * s
    tau_ph = ml2 * s**2 * phdd + 2 * ml2 * s * c * thd * phd
    return tau_th, tau_ph


# --------------------------------------------------------------------------- shipped files

SHIPPED = {
    "pendulum": PendulumParams(m=1.283, l=0.742, Ic=0.0, pivot_height=1.135),
    "planar_2dof": Planar2Params(
        l1=0.453,
        l2=0.386,
        r1=0.2115,
        r2=0.1747,
        m1=2.317,
        m2=1.482,
        Iz1=0.04213,
        Iz2=0.01987,
        Ix1=0.00213,
        Iy1=0.04187,
        Ix2=0.00124,
        Iy2=0.01942,
    ),
    "elbow_3dof": ElbowParams(
        l0=0.3175,
        l1=0.4318,
        l2=0.4331,
        r0=0.1542,
        r1=0.2034,
        r2=0.1917,
        m1=4.213,
        m2=3.127,
        m3=1.846,
        Ix=(0.03124, 0.05318, 0.02875),
        Iy=(0.03087, 0.00742, 0.00391),
        Iz=(0.01453, 0.05106, 0.02736),
    ),
    "spherical_pendulum": SphericalParams(m=0.947, l=0.8263, pivot_height=1.212),
}

TEMPLATES = {
    "pendulum": pendulum_urdf,
    "planar_2dof": planar_2dof_urdf,
    "elbow_3dof": elbow_3dof_urdf,
    "spherical_pendulum": spherical_pendulum_urdf,
}


def shipped_text(name: str) -> str:
    return TEMPLATES[name](SHIPPED[name])


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--check", action="store_true", help="only compare, do not write")
    ap.add_argument("--dir", type=Path, default=ROBOTS_DIR, help="output directory")
    args = ap.parse_args(argv)
    bad = 0
    for name in TEMPLATES:
        path = args.dir / f"{name}.urdf"
        text = shipped_text(name)
        if args.check:
            same = path.exists() and path.read_text(encoding="utf-8") == text
            print(f"{path}: {'up to date' if same else 'DIFFERS'}")
            bad += not same
        else:
            path.write_text(text, encoding="utf-8")
            print(f"wrote {path}")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())

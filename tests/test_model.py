"""Model invariants: fixed-link lumping, element order, tree order, axis scaling, mimic joints.

The expectations are computed here by hand from the URDF numbers (SPEC §1-2), with a tiny
parser and spatial-inertia helpers of this file's own; where pinocchio is installed it is used
as an independent check of those helpers and of urdfdyn.
"""

from __future__ import annotations

import copy
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest

import urdfdyn

URDFS = Path(__file__).parent / "urdfs"
VALID_ARM = URDFS / "valid_arm.urdf"
FIXED_CHAIN = URDFS / "fixed_chain.urdf"
MIMIC_ARM = URDFS / "mimic_arm.urdf"
MODELS = ["valid_arm.urdf", "fixed_chain.urdf", "mimic_arm.urdf"]
MOVING = ("revolute", "continuous", "prismatic")


# --------------------------------------------------------------------------- SE(3) helpers


def hat(w):
    return np.array([[0.0, -w[2], w[1]], [w[2], 0.0, -w[0]], [-w[1], w[0], 0.0]])


def rpy_matrix(rpy):
    """URDF fixed-axis roll-pitch-yaw: R = Rz(yaw) Ry(pitch) Rx(roll)."""
    r, p, y = rpy
    cr, sr, cp, sp, cy, sy = np.cos(r), np.sin(r), np.cos(p), np.sin(p), np.cos(y), np.sin(y)
    rx = np.array([[1, 0, 0], [0, cr, -sr], [0, sr, cr]])
    ry = np.array([[cp, 0, sp], [0, 1, 0], [-sp, 0, cp]])
    rz = np.array([[cy, -sy, 0], [sy, cy, 0], [0, 0, 1]])
    return rz @ ry @ rx


def matrix_rpy(R):
    """Inverse of rpy_matrix away from pitch = ±pi/2."""
    return np.array([np.arctan2(R[2, 1], R[2, 2]), -np.arcsin(R[2, 0]),
                     np.arctan2(R[1, 0], R[0, 0])])


def pose(xyz=(0, 0, 0), rpy=(0, 0, 0)):
    g = np.eye(4)
    g[:3, :3] = rpy_matrix(rpy)
    g[:3, 3] = xyz
    return g


def inv(g):
    out = np.eye(4)
    out[:3, :3] = g[:3, :3].T
    out[:3, 3] = -g[:3, :3].T @ g[:3, 3]
    return out


def adjoint(g):
    """Ad_g = [[R, p̂R], [0, R]] for twists (v, ω)."""
    R, p = g[:3, :3], g[:3, 3]
    ad = np.zeros((6, 6))
    ad[:3, :3] = R
    ad[:3, 3:] = hat(p) @ R
    ad[3:, 3:] = R
    return ad


def spatial_inertia(m, com, Ic):
    """M = [[m I, −m r̂], [m r̂, I_c − m r̂ r̂]] in a frame with the centre of mass at r."""
    rh = hat(com)
    M = np.zeros((6, 6))
    M[:3, :3] = m * np.eye(3)
    M[:3, 3:] = -m * rh
    M[3:, :3] = m * rh
    M[3:, 3:] = Ic - m * rh @ rh
    return M


def move_inertia(M_child, h):
    """Spatial inertia of a child frame, re-expressed in a frame where the child's pose is h."""
    A = adjoint(inv(h))
    return A.T @ M_child @ A


# --------------------------------------------------------------------------- a tiny URDF reader


def _floats(el, attr, default):
    if el is None or el.get(attr) is None:
        return np.array(default, dtype=float)
    return np.array([float(s) for s in el.get(attr).split()])


def _origin(el):
    o = el.find("origin")
    return pose(_floats(o, "xyz", (0, 0, 0)), _floats(o, "rpy", (0, 0, 0)))


def read_urdf(text):
    """(links, joints): links name -> (mass, com, Ic in link axes); joints name -> dict."""
    root = ET.fromstring(text)
    links = {}
    for link in root.findall("link"):
        inertial = link.find("inertial")
        if inertial is None:
            links[link.get("name")] = (0.0, np.zeros(3), np.zeros((3, 3)))
            continue
        g = _origin(inertial)
        m = float(inertial.find("mass").get("value"))
        i = {k: float(v) for k, v in inertial.find("inertia").attrib.items()}
        I = np.array([[i["ixx"], i["ixy"], i["ixz"]],
                      [i["ixy"], i["iyy"], i["iyz"]],
                      [i["ixz"], i["iyz"], i["izz"]]])
        R = g[:3, :3]
        links[link.get("name")] = (m, g[:3, 3].copy(), R @ I @ R.T)
    joints = {}
    for j in root.findall("joint"):
        joints[j.get("name")] = {
            "type": j.get("type"),
            "parent": j.find("parent").get("link"),
            "child": j.find("child").get("link"),
            "origin": _origin(j),
            "element": j,
        }
    return links, joints


def link_spatial_inertia(link):
    m, com, Ic = link
    return spatial_inertia(m, com, Ic)


def rigid_groups(text):
    """For every link, (moving joint name or None for the base, pose in that joint's frame).

    The joint frame of a moving joint is its child link's frame; links hanging below it by
    fixed joints keep the product of the fixed origins.
    """
    links, joints = read_urdf(text)
    by_child = {j["child"]: (name, j) for name, j in joints.items()}
    out = {}

    def resolve(link):
        if link in out:
            return out[link]
        if link not in by_child:
            out[link] = (None, np.eye(4))
        else:
            name, j = by_child[link]
            if j["type"] in MOVING:
                out[link] = (name, np.eye(4))
            else:
                body, g = resolve(j["parent"])
                out[link] = (body, g @ j["origin"])
        return out[link]

    for link in links:
        resolve(link)
    return out


def hand_body_inertia(text):
    """Moving joint name -> spatial inertia of its body (fixed children lumped) in its frame."""
    links, joints = read_urdf(text)
    bodies = {name: np.zeros((6, 6)) for name, j in joints.items() if j["type"] in MOVING}
    for link, (body, h) in rigid_groups(text).items():
        if body is not None:
            bodies[body] += move_inertia(link_spatial_inertia(links[link]), h)
    return bodies


def _numbers(values):
    return " ".join(repr(float(v)) for v in values)


def collapse_fixed_joints(text):
    """The same robot written without fixed joints: every link hanging by fixed joints is
    merged by hand into its nearest moving ancestor's <inertial> (or into the root link), and
    the moving joints below it are re-attached with the composed origin."""
    links, joints = read_urdf(text)
    groups = rigid_groups(text)
    root = ET.fromstring(text)
    body_link = {None: next(lk for lk, (b, _) in groups.items()
                            if b is None and lk not in {j["child"] for j in joints.values()})}
    body_link.update({name: j["child"] for name, j in joints.items() if j["type"] in MOVING})
    merged = {lk: np.zeros((6, 6)) for lk in body_link.values()}
    for link, (body, h) in groups.items():
        merged[body_link[body]] += move_inertia(link_spatial_inertia(links[link]), h)

    out = ET.Element("robot", name=root.get("name") + "_collapsed")
    for link, M in merged.items():
        el = ET.SubElement(out, "link", name=link)
        m = M[0, 0]
        if m == 0:
            continue
        com = np.array([M[5, 1], M[3, 2], M[4, 0]]) / m  # m r̂ sits in the lower-left block
        Ic = M[3:, 3:] + m * hat(com) @ hat(com)
        inertial = ET.SubElement(el, "inertial")
        ET.SubElement(inertial, "origin", xyz=_numbers(com), rpy="0 0 0")
        ET.SubElement(inertial, "mass", value=_numbers([m]))
        ET.SubElement(inertial, "inertia", {
            f"i{'xyz'[a]}{'xyz'[b]}": _numbers([Ic[a, b]])
            for a, b in ((0, 0), (0, 1), (0, 2), (1, 1), (1, 2), (2, 2))})
    for j in joints.values():
        if j["type"] not in MOVING:
            continue
        body, h = groups[j["parent"]]
        g = h @ j["origin"]
        el = copy.deepcopy(j["element"])
        for o in el.findall("origin"):
            el.remove(o)
        el.find("parent").set("link", body_link[body])
        ET.SubElement(el, "origin", xyz=_numbers(g[:3, 3]),
                      rpy=_numbers(matrix_rpy(g[:3, :3])))
        out.append(el)
    return ET.tostring(out, encoding="unicode")


def shuffled_urdf(text, seed):
    """Same robot, element order shuffled: top level, inside joints/links/inertials, attrs."""
    rng = np.random.default_rng(seed)

    def shuffle(el):
        kids = list(el)
        for k in kids:
            el.remove(k)
        for i in rng.permutation(len(kids)):
            el.append(kids[i])
        items = list(el.attrib.items())
        el.attrib.clear()
        for i in rng.permutation(len(items)):
            el.set(*items[i])
        for k in el:
            shuffle(k)

    root = ET.fromstring(text)
    shuffle(root)
    return ET.tostring(root, encoding="unicode")


# --------------------------------------------------------------------------- evaluation helpers


def random_states(nq, n=6, seed=0):
    rng = np.random.default_rng(seed)
    return rng.uniform(-1.0, 1.0, (3, n, nq)) * np.array([0.8, 1.5, 3.0])[:, None, None]


def tau_by_name(model, q, qd, qdd, **kw):
    """urdfdyn τ as a dict name -> (N,) given states as dicts name -> (N,)."""
    names = model.joint_names

    def stack(d):
        return np.stack([d[n] for n in names], axis=-1)

    tau = urdfdyn.inverse_dynamics(model, stack(q), stack(qd), stack(qdd), **kw)
    return {n: tau[:, i] for i, n in enumerate(names)}


def as_dicts(names, q, qd, qdd):
    return tuple({n: a[:, i] for i, n in enumerate(names)} for a in (q, qd, qdd))


def pin_tau(text, q, qd, qdd, mimic=False):
    """Pinocchio's τ (dict by joint name) for states given as dicts name -> (N,)."""
    pin = pytest.importorskip("pinocchio")
    model = pin.buildModelFromXML(text, mimic)
    data = model.createData()
    names = [n for n in list(model.names)[1:] if n in q]
    n_states = len(next(iter(q.values())))
    out = {n: np.zeros(n_states) for n in names}
    for k in range(n_states):
        qp, vp, ap = pin.neutral(model), np.zeros(model.nv), np.zeros(model.nv)
        for n in names:
            jm = model.joints[model.getJointId(n)]
            if jm.nq == 2:
                qp[jm.idx_q:jm.idx_q + 2] = np.cos(q[n][k]), np.sin(q[n][k])
            else:
                qp[jm.idx_q] = q[n][k]
            vp[jm.idx_v], ap[jm.idx_v] = qd[n][k], qdd[n][k]
        tau = pin.rnea(model, data, qp, vp, ap)
        for n in names:
            out[n][k] = tau[model.joints[model.getJointId(n)].idx_v]
    return out


def assert_same_tau(a, b, atol=1e-9):
    assert set(a) == set(b)
    for n in a:
        np.testing.assert_allclose(a[n], b[n], atol=atol, rtol=1e-9, err_msg=n)


def moving_joint_names(text):
    _, joints = read_urdf(text)
    return [n for n, j in joints.items() if j["type"] in MOVING]


# --------------------------------------------------------------------------- helpers vs pinocchio


@pytest.mark.parametrize("name", MODELS)
def test_hand_collapse_agrees_with_pinocchio(name):
    """Checks this file's own lumping helper, independently of urdfdyn."""
    text = (URDFS / name).read_text()
    names = moving_joint_names(text)
    states = as_dicts(names, *random_states(len(names)))
    assert_same_tau(pin_tau(text, *states), pin_tau(collapse_fixed_joints(text), *states))


@pytest.mark.parametrize("name", MODELS)
def test_tau_matches_pinocchio(name):
    text = (URDFS / name).read_text()
    model = urdfdyn.load(URDFS / name, mimic=False)
    states = as_dicts(model.joint_names, *random_states(model.nq))
    assert_same_tau(tau_by_name(model, *states), pin_tau(text, *states))


# --------------------------------------------------------------------------- (a) lumping


@pytest.mark.parametrize("name", MODELS)
def test_total_mass(name):
    links, _ = read_urdf((URDFS / name).read_text())
    model = urdfdyn.load(URDFS / name)
    assert model.total_mass == pytest.approx(sum(m for m, _, _ in links.values()), rel=1e-12)
    assert {link.name: link.mass for link in model.links} == pytest.approx(
        {n: m for n, (m, _, _) in links.items()})


@pytest.mark.parametrize("name", MODELS)
def test_links_know_their_body_and_pose(name):
    text = (URDFS / name).read_text()
    model = urdfdyn.load(URDFS / name, mimic=False)
    index = {j.name: i for i, j in enumerate(model.joints)}
    groups = rigid_groups(text)
    links, joints = read_urdf(text)
    assert {link.name for link in model.links} == set(groups)
    parent_joint = {j["child"]: n for n, j in joints.items()}
    for link in model.links:
        body, h = groups[link.name]
        assert link.body == (-1 if body is None else index[body]), link.name
        np.testing.assert_allclose(link.pose, h, atol=1e-12, err_msg=link.name)
        assert link.parent_joint == parent_joint.get(link.name)
        m, com, Ic = links[link.name]
        assert link.mass == pytest.approx(m)
        if m > 0:
            np.testing.assert_allclose(link.com, com, atol=1e-12, err_msg=link.name)
            np.testing.assert_allclose(link.inertia, Ic, atol=1e-12, err_msg=link.name)


@pytest.mark.parametrize("name", MODELS)
def test_body_inertia_is_hand_lumped(name):
    text = (URDFS / name).read_text()
    model = urdfdyn.load(URDFS / name, mimic=False)
    if not hasattr(model, "body_inertia"):
        pytest.skip("Model.body_inertia is not exposed; test_lumping_matches_hand_merge covers it")
    expected = hand_body_inertia(text)
    got = np.asarray(model.body_inertia)
    assert got.shape == (len(model.joints), 6, 6)
    for i, joint in enumerate(model.joints):
        np.testing.assert_allclose(got[i], expected[joint.name], atol=1e-12, err_msg=joint.name)
    # mass is preserved: the bodies carry everything except what is fixed to the base
    links, _ = read_urdf(text)
    base_mass = sum(links[lk][0] for lk, (b, _) in rigid_groups(text).items() if b is None)
    assert got[:, 0, 0].sum() == pytest.approx(model.total_mass - base_mass, rel=1e-12)


def test_fixed_chain_body_inertia_by_hand():
    """The composite of link1 + sensor + camera in link1's frame, written out explicitly."""
    links, joints = read_urdf(FIXED_CHAIN.read_text())
    h_sensor = joints["f_sensor"]["origin"]
    h_camera = h_sensor @ joints["f_camera"]["origin"]
    expected = (link_spatial_inertia(links["link1"])
                + adjoint(inv(h_sensor)).T @ link_spatial_inertia(links["sensor"])
                @ adjoint(inv(h_sensor))
                + adjoint(inv(h_camera)).T @ link_spatial_inertia(links["camera"])
                @ adjoint(inv(h_camera)))
    np.testing.assert_allclose(hand_body_inertia(FIXED_CHAIN.read_text())["j1"], expected,
                               atol=1e-15)
    assert expected[0, 0] == pytest.approx(1.2 + 0.3 + 0.15)
    model = urdfdyn.load(FIXED_CHAIN)
    if hasattr(model, "body_inertia"):
        i = [j.name for j in model.joints].index("j1")
        np.testing.assert_allclose(model.body_inertia[i], expected, atol=1e-12)


@pytest.mark.parametrize("name", ["valid_arm.urdf", "fixed_chain.urdf"])
def test_lumping_matches_hand_merge(name):
    """Fixed children lumped by urdfdyn give the same τ as merging them by hand in the URDF."""
    text = (URDFS / name).read_text()
    model = urdfdyn.load(URDFS / name)
    merged = urdfdyn.load_string(collapse_fixed_joints(text), source="merged.urdf")
    assert sorted(merged.joint_names) == sorted(model.joint_names)
    assert merged.total_mass == pytest.approx(model.total_mass, rel=1e-12)
    states = as_dicts(model.joint_names, *random_states(model.nq, seed=3))
    assert_same_tau(tau_by_name(model, *states), tau_by_name(merged, *states))
    g = (0.3, -1.0, -9.0)
    assert_same_tau(tau_by_name(model, *states, gravity=g), tau_by_name(merged, *states, gravity=g))


def test_root_fixed_mass_contributes_nothing():
    """Changing the mass of links fixed to the base does not change τ."""
    text = FIXED_CHAIN.read_text()
    heavier = text.replace('<mass value="2.0"/>', '<mass value="20.0"/>').replace(
        '<mass value="4.0"/>', '<mass value="40.0"/>')
    assert heavier != text
    a = urdfdyn.load(FIXED_CHAIN)
    b = urdfdyn.load_string(heavier, source="heavier.urdf")
    assert b.total_mass == pytest.approx(a.total_mass + 54.0)
    states = as_dicts(a.joint_names, *random_states(a.nq, seed=4))
    assert_same_tau(tau_by_name(a, *states), tau_by_name(b, *states))


# --------------------------------------------------------------------------- (b) element order


def _same_model(a, b, ordered):
    if ordered:
        assert a.joint_names == b.joint_names
    else:
        assert sorted(a.joint_names) == sorted(b.joint_names)
    assert a.nq == b.nq
    assert a.root_link == b.root_link
    assert a.total_mass == pytest.approx(b.total_mass, rel=1e-12)
    assert {lk.name for lk in a.links} == {lk.name for lk in b.links}
    assert set(a.urdf_joints) == set(b.urdf_joints)
    types_a = dict(zip(a.joint_names, a.joint_types, strict=True))
    types_b = dict(zip(b.joint_names, b.joint_types, strict=True))
    assert types_a == types_b
    for lim in ("lower", "upper"):
        la = dict(zip(a.joint_names, np.asarray(getattr(a, lim)), strict=True))
        lb = dict(zip(b.joint_names, np.asarray(getattr(b, lim)), strict=True))
        assert la == lb
    states = as_dicts(a.joint_names, *random_states(a.nq, seed=5))
    assert_same_tau(tau_by_name(a, *states), tau_by_name(b, *states))


def test_hand_shuffled_file_gives_same_model():
    """valid_arm_shuffled.urdf: joints before links, links out of order, children reordered."""
    a = urdfdyn.load(VALID_ARM)
    b = urdfdyn.load(URDFS / "valid_arm_shuffled.urdf")
    _same_model(a, b, ordered=True)  # a serial chain has only one depth-first order


@pytest.mark.parametrize("seed", range(4))
@pytest.mark.parametrize("name", MODELS)
def test_shuffled_element_order_gives_same_model(name, seed):
    text = (URDFS / name).read_text()
    a = urdfdyn.load(URDFS / name)
    b = urdfdyn.load_string(shuffled_urdf(text, seed), source=f"shuffled_{seed}.urdf")
    # fixed_chain branches at link1, so sibling order (hence joint_names) may follow the file
    _same_model(a, b, ordered=name != "fixed_chain.urdf")


# --------------------------------------------------------------------------- (c) tree order


@pytest.mark.parametrize("mimic", [True, False])
@pytest.mark.parametrize("name", [*MODELS, "valid_arm_shuffled.urdf"])
def test_joints_are_depth_first(name, mimic):
    model = urdfdyn.load(URDFS / name, mimic=mimic)
    joints = model.joints
    links = {lk.name: lk for lk in model.links}
    for i, j in enumerate(joints):
        assert -1 <= j.parent < i, (j.name, j.parent, i)
        assert links[j.child_link].body == i
        assert links[j.parent_link].body == j.parent
        assert links[j.child_link].parent_joint == j.name
    # preorder: the descendants of every joint are the joints right after it
    for i in range(len(joints)):
        desc = [k for k in range(len(joints)) if _is_ancestor(joints, i, k)]
        assert desc == list(range(i + 1, i + 1 + len(desc))), (joints[i].name, desc)
    coords = [j for j in joints if j.coordinate >= 0]
    assert [j.coordinate for j in coords] == list(range(model.nq))
    assert model.joint_names == tuple(j.name for j in coords)
    assert model.joint_types == tuple(j.type for j in coords)
    assert links[model.root_link].body == -1
    assert links[model.root_link].parent_joint is None


def _is_ancestor(joints, i, k):
    k = joints[k].parent
    while k >= 0:
        if k == i:
            return True
        k = joints[k].parent
    return False


def test_fixed_chain_parents():
    model = urdfdyn.load(FIXED_CHAIN)
    parent = {j.name: (model.joints[j.parent].name if j.parent >= 0 else None)
              for j in model.joints}
    assert parent == {"j1": None, "j3": "j1", "j2": "j1", "j4": "j2"}


# --------------------------------------------------------------------------- (d) axis scaling


def test_non_unit_axes_are_normalized():
    text = VALID_ARM.read_text()
    scaled = (text.replace('<axis xyz="0 0 1"/>', '<axis xyz="0 0 2"/>')
              .replace('<axis xyz="0 1 0"/>', '<axis xyz="0 0.25 0"/>')
              .replace('<axis xyz="1 0 0"/>', '<axis xyz="3 0 0"/>'))
    assert scaled.count("axis xyz") == 3 and "0 0 2" in scaled and "3 0 0" in scaled
    a = urdfdyn.load(VALID_ARM)
    b = urdfdyn.load_string(scaled, source="scaled.urdf")
    for j in b.joints:
        assert np.linalg.norm(j.axis) == pytest.approx(1.0)
    np.testing.assert_allclose([j.axis for j in a.joints], [j.axis for j in b.joints],
                               atol=1e-15)
    q, qd, qdd = random_states(a.nq, seed=6)
    np.testing.assert_allclose(urdfdyn.inverse_dynamics(a, q, qd, qdd),
                               urdfdyn.inverse_dynamics(b, q, qd, qdd), atol=1e-12)


def test_oblique_axis_is_normalized():
    text = VALID_ARM.read_text()
    a = urdfdyn.load_string(text.replace('<axis xyz="0 0 1"/>', '<axis xyz="1 1 0"/>'),
                            source="oblique.urdf")
    b = urdfdyn.load_string(text.replace('<axis xyz="0 0 1"/>', '<axis xyz="0.7 0.7 0"/>'),
                            source="oblique_small.urdf")
    np.testing.assert_allclose(a.joints[0].axis, [2 ** -0.5, 2 ** -0.5, 0], atol=1e-15)
    q, qd, qdd = random_states(a.nq, seed=7)
    np.testing.assert_allclose(urdfdyn.inverse_dynamics(a, q, qd, qdd),
                               urdfdyn.inverse_dynamics(b, q, qd, qdd), atol=1e-12)


# --------------------------------------------------------------------------- (e) mimic


def test_mimic_model_fields():
    coupled = urdfdyn.load(MIMIC_ARM, mimic=True)
    indep = urdfdyn.load(MIMIC_ARM, mimic=False)
    assert coupled.nq == 2 and coupled.joint_names == ("leader", "extend")
    assert indep.nq == 3 and indep.joint_names == ("leader", "follower", "extend")
    follower = {j.name: j for j in coupled.joints}["follower"]
    assert follower.coordinate == -1
    assert follower.mimic.joint == "leader"
    assert follower.mimic.multiplier == pytest.approx(2.0)
    assert follower.mimic.offset == pytest.approx(0.1)
    assert len(coupled.joints) == 3
    assert coupled.joint_types == ("revolute", "prismatic")
    np.testing.assert_allclose(coupled.lower, [-2, 0])
    np.testing.assert_allclose(coupled.upper, [2, 0.1])
    assert all(j.coordinate >= 0 for j in indep.joints)


def test_mimic_tau_is_projected_independent_tau():
    coupled = urdfdyn.load(MIMIC_ARM, mimic=True)
    indep = urdfdyn.load(MIMIC_ARM, mimic=False)
    q, qd, qdd = random_states(2, n=8, seed=8)  # columns: leader, extend

    def expand(x, offset):
        return np.stack([x[:, 0], 2.0 * x[:, 0] + offset, x[:, 1]], axis=-1)

    tau_i = urdfdyn.inverse_dynamics(indep, expand(q, 0.1), expand(qd, 0.0), expand(qdd, 0.0))
    tau_c = urdfdyn.inverse_dynamics(coupled, q, qd, qdd)
    assert tau_c.shape == (8, 2)
    np.testing.assert_allclose(tau_c[:, 0], tau_i[:, 0] + 2.0 * tau_i[:, 1], atol=1e-10)
    np.testing.assert_allclose(tau_c[:, 1], tau_i[:, 2], atol=1e-10)
    # and one state at a time (1-D input) gives the same rows
    for k in range(2):
        np.testing.assert_allclose(
            urdfdyn.inverse_dynamics(coupled, q[k], qd[k], qdd[k]), tau_c[k], atol=1e-12)


def test_mimic_independent_matches_pinocchio():
    """The independent model at the coupled positions, checked against pinocchio."""
    indep = urdfdyn.load(MIMIC_ARM, mimic=False)
    q, qd, qdd = random_states(2, n=4, seed=9)
    names = ("leader", "follower", "extend")
    full = [np.stack([x[:, 0], 2.0 * x[:, 0] + off, x[:, 1]], axis=-1)
            for x, off in ((q, 0.1), (qd, 0.0), (qdd, 0.0))]
    states = as_dicts(names, *full)
    assert_same_tau(tau_by_name(indep, *states), pin_tau(MIMIC_ARM.read_text(), *states))

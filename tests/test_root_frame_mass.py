"""The mass matrix from root-frame pair products (urdfdyn.coriolis.mass_matrix_chunked), the
path of long chains: against the Property-2 reference on every robot (called directly, as
no robot of example-robot-data is long enough to be sent there), and against Pinocchio on a
generated 40-joint chain that the dispatch sends there."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from measure import relative_error
from robotdata import loadable_example_robots

import urdfdyn
from urdfdyn import coriolis, fast_crba, lagrangian
from urdfdyn.compare import PinocchioOracle, random_states

TOL = 1e-12
PIN_TOL = 1e-9
URDFS = Path(__file__).resolve().parent / "urdfs"


def _inertial(rng: np.random.Generator) -> str:
    # a box of random sides (a valid inertia), its centre and axes off the link frame
    m = rng.uniform(0.5, 3.0)
    a, b, c = rng.uniform(0.02, 0.2, size=3)
    ixx, iyy, izz = m * (b * b + c * c) / 12, m * (a * a + c * c) / 12, m * (a * a + b * b) / 12
    x, y, z = rng.uniform(-0.05, 0.05, size=3)
    r, p, w = rng.uniform(-1.0, 1.0, size=3)
    return (
        f'<inertial><origin xyz="{x} {y} {z}" rpy="{r} {p} {w}"/><mass value="{m}"/>'
        f'<inertia ixx="{ixx}" iyy="{iyy}" izz="{izz}" ixy="0" ixz="0" iyz="0"/></inertial>'
    )


def long_chain_urdf(n: int, seed: int) -> str:
    """A chain of n joints (random axes, one prismatic joint at n // 2) with a side branch of
    three joints on joint n − 5, and a fixed tool link at the tip."""
    rng = np.random.default_rng(seed)
    parents = [i - 1 for i in range(n)] + [n - 5, n, n + 1]
    parts = [f'<robot name="chain_{n}">', f'<link name="l0">{_inertial(rng)}</link>']
    for i, p in enumerate(parents):
        axis = rng.normal(size=3)
        axis /= np.linalg.norm(axis)
        kind = "prismatic" if i == n // 2 else "revolute"
        x, y, z = rng.uniform(-0.05, 0.05, size=3) + np.array([0.0, 0.0, 0.1])
        r, pitch, w = rng.uniform(-0.5, 0.5, size=3)
        parts.append(f'<link name="l{i + 1}">{_inertial(rng)}</link>')
        parts.append(
            f'<joint name="j{i + 1}" type="{kind}"><parent link="l{p + 1}"/>'
            f'<child link="l{i + 1}"/><origin xyz="{x} {y} {z}" rpy="{r} {pitch} {w}"/>'
            f'<axis xyz="{axis[0]} {axis[1]} {axis[2]}"/>'
            '<limit lower="-3" upper="3" effort="100" velocity="10"/></joint>'
        )
    parts.append('<link name="tool"/><joint name="tool_joint" type="fixed">')
    parts.append(f'<parent link="l{n}"/><child link="tool"/></joint></robot>')
    return "\n".join(parts)


def _robots():
    params = loadable_example_robots()
    for name in ("mimic_arm.urdf", "mimic_gripper.urdf"):
        params.append(pytest.param(urdfdyn.load(URDFS / name), id=name))
    params.append(pytest.param(urdfdyn.load_string(long_chain_urdf(40, seed=1)), id="chain_40"))
    return params


@pytest.mark.parametrize("model", _robots())
def test_equals_property2_reference(model, monkeypatch):
    # 5 states in chunks of 2 (two full chunks and a partial one), mimic joints merged by
    # rows and columns; M exactly symmetric.
    monkeypatch.setattr(coriolis, "CHUNK_ROWS", 2 * max(model.n_joints, 1))
    q = random_states(model, 5, seed=4)[0]
    M = coriolis.mass_matrix_chunked(model, q)
    err = relative_error(M, lagrangian._mass_matrix_property2(model, q))
    assert err <= TOL, f"{model.name}: root-frame mass matrix vs Property 2: {err:.2e}"
    assert np.array_equal(M, M.transpose(0, 2, 1)), f"{model.name}: M not exactly symmetric"


def test_long_chain_takes_it_and_agrees_with_pinocchio(tmp_path, erd_dir):
    path = tmp_path / "chain_40.urdf"
    path.write_text(long_chain_urdf(40, seed=2))
    model = urdfdyn.load(path)
    assert coriolis.root_frame_mass_matrix_pays(model), "a 40-joint chain takes the root frame"
    for name in ("panda_description/urdf/panda.urdf", "talos_data/robots/talos_reduced.urdf"):
        other = urdfdyn.load(erd_dir / name)
        assert not coriolis.root_frame_mass_matrix_pays(other), f"{name} keeps the CRBA"
    q = random_states(model, 30, seed=3)[0]
    M = urdfdyn.mass_matrix(model, q)
    oracle = PinocchioOracle(model, path)
    pm, pd = oracle.pin_model, oracle.pin_data
    pin = oracle.pin
    M_pin = np.array([oracle.matrix(pin.crba(pm, pd, oracle.q(x))) for x in q])
    err = relative_error(M, M_pin)
    assert err <= PIN_TOL, f"chain_40: mass matrix vs pin.crba: {err:.2e}"
    err = relative_error(M, fast_crba.mass_matrix_aligned(model, q))
    assert err <= TOL, f"chain_40: root-frame vs CRBA mass matrix: {err:.2e}"


def test_result_independent_of_batch():
    # Chunks are padded to a multiple of fast.LANES: a sample's M does not depend on the
    # batch around it, to the bit.
    model = urdfdyn.load_string(long_chain_urdf(40, seed=5))
    q = random_states(model, 13, seed=6)[0]
    whole = urdfdyn.mass_matrix(model, q)
    for k in (0, 5, 12):
        single = urdfdyn.mass_matrix(model, q[k : k + 1])
        assert np.array_equal(single[0], whole[k]), f"mass matrix of sample {k} alone"
